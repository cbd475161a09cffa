#!/usr/bin/env bash
# The batch-farm scripts against a real one-node Slurm cluster (started here, stopped by process
# id at the end whatever happens). CTest runs it with the build folder and the snapshot_diff tool:
#   slurm_pipeline_test.sh SOURCE_DIR BUILD_DIR SNAPSHOT_DIFF
# 1. The tiny profile submitted with scripts/slurm/submit.sh exactly as the README says: every
#    job completes in dependency order, the outputs are the Makefile's (same files, same bytes
#    where the stages are deterministic), `make -n` has nothing left to do, train ran 2 ranks.
# 2. A request larger than the cluster is refused before anything is submitted.
# 3. A failing job cancels its dependents and submit.sh exits non-zero naming it.
# 4. `scontrol requeue` of a running training: the job resumes from the snapshot its ranks wrote
#    on SIGTERM; then kill -9 of one rank ends the job at once with a clear message; submitted
#    again, it resumes from the newest snapshot and ends with the same parameters as an unbroken
#    run (one thread per rank: bit for bit).
# Exit 77 (CTest: skipped) with the reason where the machine cannot run Slurm.
set -euo pipefail
src="$(cd "$1" && pwd)"
build="$(cd "$2" && pwd)"
snapshot_diff="$3"
tmp="$(mktemp -d /tmp/gh-farm-test.XXXXXX)"
chmod 0755 "$tmp"  # the munge user must reach its socket folder inside
source "$src/tests/farm/slurm_cluster.sh"
finish() {
  local rc=$?
  cluster_stop
  if [ "$rc" = 0 ] || [ "$rc" = 77 ]; then rm -rf "$tmp"; else echo "kept for a look: $tmp" >&2; fi
  exit "$rc"
}
trap finish EXIT
fail() {
  echo "FAILED: $*" >&2
  exit 1
}
step() { echo "== $(date -u +%T) $*"; }

rc=0
cluster_start "$tmp/cluster" || rc=$?
[ "$rc" = 0 ] || exit "$rc"

# --- 1. the tiny profile, by make and by Slurm ------------------------------------------------------
step "the Makefile's run of the tiny profile"
make --no-print-directory -C "$src" -f Makefile.pipeline PROFILE=tiny OUT="$tmp/make" \
  BUILD="$build" SKIP_BUILD=1 >"$tmp/make.log" 2>&1 || { tail -n 30 "$tmp/make.log"; fail "make run"; }

step "submit.sh (README: PROFILE=tiny OUT=... scripts/slurm/submit.sh --wait)"
(cd "$src" && PROFILE=tiny OUT="$tmp/slurm" BUILD="$build" scripts/slurm/submit.sh --wait) \
  >"$tmp/submit.log" 2>&1 || { cat "$tmp/submit.log"; tail -n 40 "$tmp"/slurm/logs/*; fail "submit.sh --wait"; }
cat "$tmp/submit.log"
grep -q "all 11 stages completed" "$tmp/submit.log" || fail "not every stage completed"

# Dependency order from the job completion records: a job starts after its dependencies ended.
declare -A start end
while read -r line; do
  name="$(grep -o 'Name=3dgh-[a-z]*' <<<"$line" | cut -d- -f2)"
  s="$(grep -o 'StartTime=[^ ]*' <<<"$line" | cut -d= -f2)"
  e="$(grep -o 'EndTime=[^ ]*' <<<"$line" | cut -d= -f2)"
  [ -n "$name" ] || continue
  grep -q 'JobState=COMPLETED' <<<"$line" || fail "job record not completed: $line"
  s="$(date -d "$s" +%s)"; e="$(date -d "$e" +%s)"
  [ -z "${start[$name]:-}" ] || [ "$s" -lt "${start[$name]}" ] && start[$name]="$s"
  [ -z "${end[$name]:-}" ] || [ "$e" -gt "${end[$name]}" ] && end[$name]="$e"
done <"$tmp/cluster/logs/jobcomp.txt"
while read -r line; do
  s="$(sed 's/stage=\([a-z]*\) .*/\1/' <<<"$line")"
  after="$(grep -o 'after=[a-z,]*' <<<"$line" | cut -d= -f2)"
  [ -n "${start[$s]:-}" ] || fail "no completed job of stage $s in the job records"
  for a in ${after//,/ }; do
    [ "${start[$s]}" -ge "${end[$a]}" ] || fail "stage $s started before $a ended"
  done
done < <(make -s -C "$src" -f Makefile.pipeline PROFILE=tiny OUT="$tmp/slurm" print-stages)
echo "dependency order holds for every stage"

# The same files as the Makefile's run; the same bytes for the deterministic stages.
(cd "$tmp/make" && find . -type f | sort) >"$tmp/files.make"
(cd "$tmp/slurm" && find . -type f -not -path './logs/*' | sort) >"$tmp/files.slurm"
diff "$tmp/files.make" "$tmp/files.slurm" || fail "the Slurm run's files differ from the Makefile's"
differ=0
for d in templates captures fits pca teacher-shards dataset; do
  while read -r f; do
    case "$f" in
      *.run.json) continue ;;  # the command line and time of the run
      *.fit.json)  # a fit's report names its input paths and time: compare its figures
        key='"\(mean_iou_[a-z]*\|flipped_faces\)": *[-0-9.e]*'
        [ "$(grep -o "$key" "$tmp/make/$f")" = "$(grep -o "$key" "$tmp/slurm/$f")" ] ||
          { echo "figures differ: $f"; differ=1; }
        continue ;;
    esac
    cmp -s "$tmp/make/$f" "$tmp/slurm/$f" || { echo "bytes differ: $f"; differ=1; }
  done < <(cd "$tmp/make" && find "$d" -type f)
done
[ "$differ" = 0 ] || fail "deterministic stages wrote different bytes"
echo "$(wc -l <"$tmp/files.make") files, the same as the Makefile's; deterministic stages byte-equal"

make -n --no-print-directory -C "$src" -f Makefile.pipeline PROFILE=tiny OUT="$tmp/slurm" \
  BUILD="$build" SKIP_BUILD=1 >"$tmp/make-n.log" 2>&1
grep -q "Nothing to be done" "$tmp/make-n.log" && ! grep -q "tools/" "$tmp/make-n.log" ||
  { cat "$tmp/make-n.log"; fail "make -n on the Slurm run has work left"; }
echo "make -n: nothing to do"

train_log="$(ls "$tmp"/slurm/logs/3dgh-train-*.log)"
grep -q "^0: .*rank 0 of 2" "$train_log" && grep -q "^1: .*rank 1 of 2" "$train_log" ||
  { cat "$train_log"; fail "train did not run 2 ranks"; }
grep -q '"world_size": 2' "$tmp/slurm/run/train.run.json" || fail "train.run.json: world_size not 2"
grep -q "data parallel: 2 processes" "$tmp/slurm/run/log.txt" || fail "no process group in log.txt"
echo "train: 2 ranks in one process group"

# --- 2. a request the cluster cannot satisfy ------------------------------------------------------
step "a request larger than the cluster"
jobs_before="$(wc -l <"$tmp/cluster/logs/jobcomp.txt")"
set +e
(cd "$src" && PROFILE=tiny OUT="$tmp/big" BUILD="$build" scripts/slurm/submit.sh \
  SLURM_CPUS_train=64) >"$tmp/big.log" 2>&1
rc=$?
set -e
cat "$tmp/big.log"
[ "$rc" = 2 ] || fail "oversized request: exit $rc, expected 2"
grep -q "stage train asks for" "$tmp/big.log" || fail "the refusal does not name the stage"
[ -z "$(squeue -h -o %i)" ] || fail "jobs were submitted despite the refusal"
[ ! -e "$tmp/big" ] || fail "the refused submission created its output folder"

# --- 3. a failing job -------------------------------------------------------------------------------
step "a failing stage cancels its dependents"
set +e
(cd "$src" && PROFILE=tiny OUT="$tmp/failing" BUILD="$build" scripts/slurm/submit.sh --wait \
  --only=templates,captures,fits,pca,train FIT_ITERATIONS=-1) >"$tmp/failing.log" 2>&1
rc=$?
set -e
cat "$tmp/failing.log"
[ "$rc" = 1 ] || fail "a failed pipeline: submit.sh exit $rc, expected 1"
grep -q "failed: fits (FAILED" "$tmp/failing.log" || fail "submit.sh does not name the failed stage"
grep -q "cancelled: pca train" "$tmp/failing.log" || fail "the dependents were not cancelled"
grep -q "option 'iterations'" "$tmp"/failing/logs/3dgh-fits-*_0.log || fail "the fit's log lacks its error"

# --- 4. requeue, then kill -9 of a rank, then resubmission, against an unbroken training ---------
# Two copies of the inputs; a longer training (80 steps, a snapshot every 16) than the profile's,
# 2 ranks of 1 thread.
longer="TRAIN_ARGS=--total-kimg=0.16"
for run in unbroken interrupted; do
  mkdir -p "$tmp/$run"
  cp -a "$tmp"/slurm/{templates,captures,fits,pca,teacher-shards,dataset} "$tmp/$run/"
done
step "an unbroken training"
(cd "$src" && PROFILE=tiny OUT="$tmp/unbroken" BUILD="$build" scripts/slurm/submit.sh --wait \
  --only=train "$longer") >"$tmp/unbroken.log" 2>&1 || { cat "$tmp/unbroken.log"; fail "unbroken"; }
log="$tmp/interrupted/run/log.txt"
wait_for() {  # wait_for SECONDS COMMAND...: until the command succeeds
  local limit=$(( $(date +%s) + $1 )); shift
  until "$@"; do [ "$(date +%s)" -lt "$limit" ] || return 1; sleep 0.2; done
}
job_gone() { [ -z "$(squeue -h -j "$1" -o %i 2>/dev/null)" ]; }
job_pending() { squeue -h -j "$1" -o %T 2>/dev/null | grep -qx PENDING; }
ticks_after_resume() { [ "$(sed -n '/resumed from/,$p' "$log" 2>/dev/null | grep -c '^tick ')" -ge "$1" ]; }
step "a training requeued while it runs (scontrol requeue)"
(cd "$src" && PROFILE=tiny OUT="$tmp/interrupted" BUILD="$build" scripts/slurm/submit.sh \
  --only=train "$longer") >"$tmp/interrupted.log" 2>&1 || { cat "$tmp/interrupted.log"; fail "submit"; }
job="$(grep -o 'train *job [0-9]*' "$tmp/interrupted.log" | awk '{print $3}')"
wait_for 240 grep -qs "^tick 1 " "$log" || fail "the training did not start"
scontrol requeue "$job"
echo "requeued job $job"
# Slurm holds a requeued job for a while (its begin time); start it as soon as it is pending again.
wait_for 60 job_pending "$job" || fail "the requeued job is not pending"
scontrol update JobId="$job" StartTime=now
wait_for 240 grep -qs "resumed from .* at step" "$log" ||
  { cat "$log"; tail -n 30 "$tmp"/interrupted/logs/*; fail "the requeued job did not resume"; }
grep "stopped by SIGTERM at step" "$log" || { cat "$log"; fail "the ranks did not stop on SIGTERM"; }
grep "resumed from" "$log"

step "kill -9 of rank 1 after the resumed run wrote a snapshot"
wait_for 240 ticks_after_resume 2 || fail "the resumed training did not go on"
killed=""
for pid in $(pgrep -f "tools/train .*$tmp/interrupted/run" || true); do
  [ "$(readlink "/proc/$pid/exe" 2>/dev/null)" = "$build/tools/train" ] || continue
  tr '\0' '\n' <"/proc/$pid/environ" | grep -qx SLURM_PROCID=1 && kill -9 "$pid" && killed="$pid"
done
[ -n "$killed" ] || fail "no rank 1 process found to kill"
killed_at="$(date +%s)"
wait_for 90 job_gone "$job" || fail "the job hangs after a rank was killed"
echo "job ended $(( $(date +%s) - killed_at )) s after kill -9 of rank 1 (pid $killed)"
scontrol show job -o "$job" | grep -q "JobState=FAILED" || { scontrol show job "$job"; fail "not FAILED"; }
grep -h "train failed" "$tmp"/interrupted/logs/3dgh-train-*.log || fail "no clear message"
grep -q "^tick .* kimg 0.16 " "$log" && fail "the training had finished before the kill"

step "resubmitted: resumes from the newest snapshot"
(cd "$src" && PROFILE=tiny OUT="$tmp/interrupted" BUILD="$build" scripts/slurm/submit.sh --wait \
  --only=train "$longer") >"$tmp/resubmitted.log" 2>&1 || { cat "$tmp/resubmitted.log"; fail "resubmit"; }
[ "$(grep -c "resumed from" "$log")" = 2 ] || { cat "$log"; fail "the resubmitted job did not resume"; }
grep "resumed from" "$log" | tail -n 1
last="$(ls "$tmp"/unbroken/run/network-snapshot-*.pt | tail -n 1)"
"$snapshot_diff" "$last" "$tmp/interrupted/run/$(basename "$last")" ||
  fail "the interrupted training ended with other parameters than the unbroken one"
echo "PASSED"
