#!/usr/bin/env bash
# Submits the whole pipeline to Slurm: one job per stage of the Makefile's job graph (`make -f
# Makefile.pipeline print-stages`), an array job where a stage has several targets, each after the
# jobs whose outputs it reads. Every job runs scripts/slurm/stage.sbatch, which runs the Makefile's
# own recipe for its target, so a Slurm run leaves what `make -f Makefile.pipeline` leaves.
#
#   cd 3dgh-cpp && make -f Makefile.pipeline build
#   PROFILE=tiny OUT=/scratch/3dgh scripts/slurm/submit.sh [--wait] [NAME=VALUE ...] [sbatch options]
#
#   PROFILE        a column of configs/pipeline/profiles.tsv (default quick); OUT (default
#                  out/$PROFILE) and BUILD (default build) as for the Makefile, on a file system
#                  every node sees
#   GH_REPO        the project (default: the current folder)
#   --wait         wait for every job; exit non-zero naming the stages that failed
#   --only=A,B     submit only these stages (the outputs of the others must be there already)
#   NAME=VALUE     overrides a Makefile variable for every job, e.g. SLURM_CPUS_train=4
#                  SLURM_TASKS_train=2 (resources, configs/pipeline/slurm.mk) or sizes of the profile
#   other options  go to every sbatch call (--partition=gpu, --account=..., --qos=...)
# Requests that no node of the partition can satisfy are refused before anything is submitted.
# Logs: $OUT/logs/3dgh-<stage>-<job>[_<task>].log.
set -euo pipefail

die() {
  echo "submit.sh: $*" >&2
  exit 2
}
repo="${GH_REPO:-$PWD}"
[ -f "$repo/Makefile.pipeline" ] ||
  die "$repo is not the 3dgh-cpp project (no Makefile.pipeline): run from it or export GH_REPO"
repo="$(cd "$repo" && pwd)"
PROFILE="${PROFILE:-quick}"
"$repo/scripts/pipeline-profile.sh" "$PROFILE" >/dev/null || die "PROFILE=$PROFILE: unknown profile"
abspath() { case "$1" in /*) echo "$1" ;; *) echo "$repo/$1" ;; esac; }
OUT="$(abspath "${OUT:-out/$PROFILE}")"
BUILD="$(abspath "${BUILD:-build}")"
for tool in make-dataset fit-hair build-pca train render swap; do
  [ -x "$BUILD/tools/$tool" ] ||
    die "BUILD=$BUILD lacks tools/$tool: build first (make -f Makefile.pipeline build)"
done
for cmd in sbatch squeue scontrol sinfo scancel; do
  command -v "$cmd" >/dev/null || die "'$cmd' not found: this machine is no Slurm submit host"
done

wait_for_jobs=0
only=""
overrides=()
sbatch_opts=()
partition=""
while [ $# -gt 0 ]; do
  case "$1" in
    --wait) wait_for_jobs=1 ;;
    --only=*) only=",${1#--only=}," ;;
    -p) partition="$2"; sbatch_opts+=("$1" "$2"); shift ;;
    --partition) partition="$2"; sbatch_opts+=("$1" "$2"); shift ;;
    --partition=*) partition="${1#--partition=}"; sbatch_opts+=("$1") ;;
    [A-Za-z_]*=*)
      [[ "$1" =~ ^[A-Za-z_][A-Za-z0-9_]*=[^[:space:]]*$ ]] ||
        die "override '$1' must be NAME=VALUE without spaces"
      overrides+=("$1") ;;
    *) sbatch_opts+=("$1") ;;
  esac
  shift
done

# The job graph and each stage's resources, from the Makefile and the profile.
mapfile -t stage_lines < <(make -s --no-print-directory -C "$repo" -f Makefile.pipeline \
  PROFILE="$PROFILE" OUT="$OUT" BUILD="$BUILD" "${overrides[@]}" print-stages)
[ ${#stage_lines[@]} -gt 0 ] || die "make print-stages listed no stage"
if [ -n "$only" ]; then
  for s in ${only//,/ }; do
    printf '%s\n' "${stage_lines[@]}" | grep -q "^stage=$s " ||
      die "--only: '$s' is not a stage ($(printf '%s\n' "${stage_lines[@]}" | sed 's/ .*//;s/stage=//' | paste -sd' ' -))"
  done
fi

# --- What the cluster can give: refuse a request no node could ever satisfy --------------------------
if [ -z "$partition" ]; then
  partition="$(sinfo -h -o '%P' | sed -n 's/\*$//p' | head -n 1)"
  [ -n "$partition" ] || die "no default partition: pass --partition=NAME"
fi
mapfile -t nodes < <(sinfo -h -N -p "$partition" -o '%N %c %m' | sort -u)
[ ${#nodes[@]} -gt 0 ] || die "partition '$partition' has no nodes (sinfo -p $partition)"
limit="$(sinfo -h -p "$partition" -o '%l' | head -n 1)"
minutes() {  # [days-]hh:mm:ss, hh:mm:ss, mm:ss, mm -> minutes; infinite -> a large number
  local t="$1" d=0 h=0 m=0 s=0
  case "$t" in infinite | UNLIMITED | NONE | "") echo 999999999; return ;; esac
  if [[ "$t" == *-* ]]; then d="${t%%-*}"; t="${t#*-}"; fi
  IFS=: read -r -a f <<<"$t"
  case ${#f[@]} in
    3) h=${f[0]}; m=${f[1]}; s=${f[2]} ;;
    2) if [ "$d" != 0 ]; then h=${f[0]}; m=${f[1]}; else m=${f[0]}; s=${f[1]}; fi ;;
    1) if [ "$d" != 0 ]; then h=${f[0]}; else m=${f[0]}; fi ;;
  esac
  echo $(( ((10#$d * 24 + 10#$h) * 60 + 10#$m) + (10#$s > 0 ? 1 : 0) ))
}
limit_min="$(minutes "$limit")"
declare -A st_tasks st_after st_cpus st_ntasks st_nodes st_mem st_time st_signal
stages=()
problems=()
for line in "${stage_lines[@]}"; do
  declare -A f=()
  for kv in $line; do f["${kv%%=*}"]="${kv#*=}"; done
  s="${f[stage]}"
  if [ -n "$only" ] && [[ "$only" != *",$s,"* ]]; then unset f; continue; fi
  stages+=("$s")
  st_tasks[$s]="${f[tasks]}"; st_after[$s]="${f[after]}"; st_cpus[$s]="${f[cpus]}"
  st_ntasks[$s]="${f[ntasks]}"; st_nodes[$s]="${f[nodes]}"; st_mem[$s]="${f[mem]}"
  st_time[$s]="${f[time]}"; st_signal[$s]="${f[signal]:-}"
  unset f
  for v in "${st_cpus[$s]}" "${st_ntasks[$s]}" "${st_nodes[$s]}" "${st_mem[$s]}"; do
    [[ "$v" =~ ^[1-9][0-9]*$ ]] || die "stage $s: resource value '$v' is not a positive integer"
  done
  need_cpus=$(( st_cpus[$s] * st_ntasks[$s] ))
  fit=0
  for n in "${nodes[@]}"; do
    read -r _ cpus mem <<<"$n"
    mem="${mem%%+*}"
    if [ "${cpus%%+*}" -ge "$need_cpus" ] && [ "$mem" -ge "${st_mem[$s]}" ]; then
      fit=$((fit + 1))
    fi
  done
  if [ "$fit" -lt "${st_nodes[$s]}" ]; then
    problems+=("stage $s asks for ${st_nodes[$s]} node(s) of ${st_ntasks[$s]} task(s) x \
${st_cpus[$s]} CPUs and ${st_mem[$s]} MB; partition '$partition' has $fit such node(s) \
(nodes: ${nodes[*]}) - lower SLURM_CPUS_$s / SLURM_TASKS_$s / SLURM_MEM_$s / SLURM_NODES_$s")
  fi
  if [ "$(minutes "${st_time[$s]}")" -gt "$limit_min" ]; then
    problems+=("stage $s asks for ${st_time[$s]}; partition '$partition' allows $limit \
- lower SLURM_TIME_$s")
  fi
done
if [ ${#problems[@]} -gt 0 ]; then
  printf 'submit.sh: the cluster cannot run this pipeline as asked; nothing was submitted:\n' >&2
  printf '  %s\n' "${problems[@]}" >&2
  exit 2
fi

# --- Submit, in order -------------------------------------------------------------------------------
mkdir -p "$OUT/logs"
export GH_REPO="$repo" PROFILE OUT BUILD GH_MAKE_OVERRIDES="${overrides[*]}"
declare -A job_of
submitted=()
cancel_submitted() {
  [ ${#submitted[@]} -gt 0 ] && scancel "${submitted[@]}" 2>/dev/null || true
}
for s in "${stages[@]}"; do
  opts=(--parsable --export=ALL,GH_STAGE="$s" --job-name="3dgh-$s" --chdir="$repo"
    --nodes="${st_nodes[$s]}" --ntasks-per-node="${st_ntasks[$s]}" --cpus-per-task="${st_cpus[$s]}"
    --mem="${st_mem[$s]}" --time="${st_time[$s]}" --open-mode=append)
  if [ "${st_tasks[$s]}" -gt 1 ]; then
    opts+=(--array="0-$((st_tasks[$s] - 1))" --output="$OUT/logs/3dgh-$s-%A_%a.log")
  else
    opts+=(--output="$OUT/logs/3dgh-$s-%j.log")
  fi
  deps=()
  for a in ${st_after[$s]//,/ }; do
    if [ -z "${job_of[$a]:-}" ]; then
      [ -n "$only" ] || die "stage $s runs after '$a', which is not an earlier stage"
      continue  # not submitted (--only): its outputs are there
    fi
    deps+=("${job_of[$a]}")
  done
  if [ ${#deps[@]} -gt 0 ]; then
    opts+=(--dependency="afterok:$(IFS=:; echo "${deps[*]}")" --kill-on-invalid-dep=yes)
  fi
  if [ -n "${st_signal[$s]}" ]; then
    opts+=(--signal="B:${st_signal[$s]}" --requeue)
  fi
  if ! id="$(sbatch "${opts[@]}" "${sbatch_opts[@]}" "$repo/scripts/slurm/stage.sbatch")"; then
    cancel_submitted
    die "sbatch refused stage $s; the jobs submitted before it were cancelled"
  fi
  id="${id%%;*}"
  job_of[$s]="$id"
  submitted+=("$id")
  printf '  %-9s job %-8s %s%s\n' "$s" "$id" \
    "$([ "${st_tasks[$s]}" -gt 1 ] && echo "array of ${st_tasks[$s]} " || true)" \
    "$([ -n "${st_after[$s]}" ] && echo "after ${st_after[$s]}" || true)"
done
echo "submitted ${#submitted[@]} jobs (profile $PROFILE, out $OUT): ${submitted[*]}"
echo "watch: squeue -j $(IFS=,; echo "${submitted[*]}")    logs: $OUT/logs/"
[ "$wait_for_jobs" = 1 ] || exit 0

# --- --wait: until every job has ended, then each stage's state ------------------------------------
ids="$(IFS=,; echo "${submitted[*]}")"
while [ -n "$(squeue -h -j "$ids" -o '%i' 2>/dev/null)" ]; do sleep 3; done
state_of() {  # the worst state of a job (of all its array tasks)
  local states
  states="$(scontrol show job -o "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 |
    sort -u || true)"
  if [ -z "$states" ] && command -v sacct >/dev/null; then
    states="$(sacct -n -X -j "$1" -o State 2>/dev/null | awk '{print $1}' | sort -u || true)"
  fi
  if [ -z "$states" ]; then echo UNKNOWN
  elif [ "$states" = COMPLETED ]; then echo COMPLETED
  else echo "$states" | grep -v '^COMPLETED$' | paste -sd/ -
  fi
}
failed=()
cancelled=()
for s in "${stages[@]}"; do
  state="$(state_of "${job_of[$s]}")"
  printf '  %-9s job %-8s %s\n' "$s" "${job_of[$s]}" "$state"
  case "$state" in
    COMPLETED) ;;
    CANCELLED) cancelled+=("$s") ;;
    *) failed+=("$s ($state, job ${job_of[$s]})") ;;
  esac
done
if [ ${#failed[@]} -gt 0 ] || [ ${#cancelled[@]} -gt 0 ]; then
  [ ${#failed[@]} -gt 0 ] && echo "submit.sh: failed: ${failed[*]}; see $OUT/logs/" >&2
  [ ${#cancelled[@]} -gt 0 ] && echo "submit.sh: cancelled: ${cancelled[*]}" >&2
  exit 1
fi
echo "all ${#stages[@]} stages completed"
