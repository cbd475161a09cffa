# Slurm resources per stage, for scripts/slurm/submit.sh (`make print-stages`). A profile sets its
# own before this file is read (these are defaults, `?=`); `submit.sh NAME=VALUE` overrides any of
# them for one submission, e.g. `submit.sh SLURM_CPUS_train=4 SLURM_TASKS_train=2`.
#   SLURM_CPUS_<stage>    CPUs per task
#   SLURM_TASKS_<stage>   tasks per node (processes; only train runs several, as one process group)
#   SLURM_NODES_<stage>   nodes
#   SLURM_MEM_<stage>     memory per node, MB
#   SLURM_TIME_<stage>    time limit, [days-]hours:minutes:seconds
# train also asks for SLURM_SIGNAL_train (signal@seconds before the time limit): the training
# snapshots, stops and the job requeues itself.
SLURM_STAGE_NAMES := templates captures fits pca teacher dataset train render swap evaluate finish
define gh_slurm_default
SLURM_CPUS_$(1) ?= 1
SLURM_TASKS_$(1) ?= 1
SLURM_NODES_$(1) ?= 1
SLURM_MEM_$(1) ?= 2000
SLURM_TIME_$(1) ?= 01:00:00
endef
$(foreach s,$(SLURM_STAGE_NAMES),$(eval $(call gh_slurm_default,$(s))))
SLURM_SIGNAL_train ?= USR1@300
