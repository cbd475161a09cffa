#!/usr/bin/env bash
# One stage of the pipeline as a Slurm job; an array task per target where the stage has several.
# It runs `make -f Makefile.pipeline job JOB_STAGE=<stage> JOB_INDEX=<task>` in the project, so the
# Makefile's recipes, outputs and markers are the farm's too. scripts/slurm/submit.sh submits it
# with the resources of the profile and exports what it needs:
#   GH_REPO   the project (else the folder sbatch was called from, SLURM_SUBMIT_DIR)
#   GH_STAGE  the stage; PROFILE, OUT, BUILD as for the Makefile; GH_MAKE_OVERRIDES extra NAME=VALUE
# Slurm runs a copy of this file from its spool folder, so nothing here is found from $0.
#
# train: one process per task (srun), one process group, rendezvous at the first host of the job's
# nodes on a port derived from the job id. Before the time limit (sbatch --signal=B:USR1@T) the
# training snapshots and stops, and the job requeues itself; a requeued or resubmitted job resumes
# from the newest snapshot. If a rank dies, srun ends the others and the job fails.
set -euo pipefail

die() {
  echo "3dgh ${GH_STAGE:-job}: $*" >&2
  exit 2
}
repo="${GH_REPO:-${SLURM_SUBMIT_DIR:-}}"
[ -n "$repo" ] || die "GH_REPO is not set and this is not a Slurm job (no SLURM_SUBMIT_DIR)"
[ -f "$repo/Makefile.pipeline" ] ||
  die "GH_REPO=$repo holds no Makefile.pipeline (export GH_REPO=/path/to/3dgh-cpp)"
[ -n "${GH_STAGE:-}" ] || die "GH_STAGE is not set (submit with scripts/slurm/submit.sh)"
[ -n "${PROFILE:-}" ] || die "PROFILE is not set"
"$repo/scripts/pipeline-profile.sh" "$PROFILE" >/dev/null || die "PROFILE=$PROFILE: unknown profile"
[ -n "${OUT:-}" ] || die "OUT is not set"
[ -n "${BUILD:-}" ] || die "BUILD is not set"
[ -x "$BUILD/tools/train" ] || die "BUILD=$BUILD holds no built tools (make -f Makefile.pipeline build)"
index="${SLURM_ARRAY_TASK_ID:-0}"
read -r -a overrides <<<"${GH_MAKE_OVERRIDES:-}"
cd "$repo"
echo "== 3dgh stage $GH_STAGE [$index] job ${SLURM_JOB_ID:-?} on $(hostname), profile $PROFILE," \
  "out $OUT, started $(date -u +%FT%TZ)"

args=(-f Makefile.pipeline PROFILE="$PROFILE" OUT="$OUT" BUILD="$BUILD" SKIP_BUILD=1
  "${overrides[@]}" JOB_STAGE="$GH_STAGE" JOB_INDEX="$index")
if [ "$GH_STAGE" != train ]; then
  exec make "${args[@]}" job
fi

# --- train -----------------------------------------------------------------------------------------
nodes="${SLURM_JOB_NODELIST:?train must run as a Slurm job}"
export MASTER_ADDR="$(scontrol show hostnames "$nodes" | head -n 1)"
# One port per job, below Linux's ephemeral range: jobs sharing a node do not collide, and a
# requeued job (same id) meets on the same port.
export MASTER_PORT="${GH_MASTER_PORT:-$((10000 + ${SLURM_JOB_ID:?} % 20000))}"
echo "== train: ${SLURM_NTASKS:-1} ranks x ${SLURM_CPUS_PER_TASK:-1} CPUs, rendezvous" \
  "$MASTER_ADDR:$MASTER_PORT, restart ${SLURM_RESTART_COUNT:-0}"
launch="srun --label --kill-on-bad-exit=1 --ntasks=${SLURM_NTASKS:-1}"
launch+=" --cpus-per-task=${SLURM_CPUS_PER_TASK:-1}"

requeue=0
on_time_limit() {
  requeue=1
  echo "== train: time limit near; asking every rank to snapshot and stop"
  scancel --signal=USR1 "$SLURM_JOB_ID" || true  # the job's steps, not this batch shell
}
trap on_time_limit USR1
make "${args[@]}" TRAIN_LAUNCH="$launch" TRAIN_THREADS="${SLURM_CPUS_PER_TASK:-1}" job &
pid=$!
# `wait` returns early when the trap runs; wait again until make itself has ended.
rc=0
while :; do
  wait "$pid" && rc=0 || rc=$?
  kill -0 "$pid" 2>/dev/null || break
done
if [ "$requeue" = 1 ]; then
  echo "== train: stopped for the time limit (exit $rc); requeueing job $SLURM_JOB_ID to resume"
  scontrol requeue "$SLURM_JOB_ID"
  exit 0
fi
if [ "$rc" != 0 ]; then
  echo "== train failed (exit $rc): a rank failed or was killed and srun ended the others." \
    "Snapshots are kept in $OUT/run; submit again to resume from the newest." >&2
fi
exit "$rc"
