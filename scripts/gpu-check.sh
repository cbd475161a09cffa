#!/usr/bin/env bash
# The CUDA backend's checks on a GPU machine, in one run (issue 19): finds the machine's PyTorch
# LibTorch, configures a separate build (build-gpu, GH_CUDA=ON, the GPU's architecture only),
# builds with all cores, runs the CUDA tests, the benchmark and a few steps of the paper profile.
# Phases run in order of importance, each under its own time limit, so a slow machine still
# returns the kernel tests and the benchmark; a failing phase is logged and the next one runs.
# Rerun it on the same (still warm) machine to go on: build-gpu is kept and ninja continues.
#
#   scripts/gpu-check.sh            (from the repository root; logs under $OUT, default ./gpu-logs)
#   GH_GPU_BUDGET_S=480             total seconds (default 480: about 8 minutes)
#   GH_GPU_SKIP_PROFILE=1           skip the paper-profile phase
#   GH_GPU_CMAKE_ARGS="..."         extra configure arguments (e.g. -DCMAKE_CXX_STANDARD=20)
#
# Logs (at most 8 files, for the device tool): summary.txt (one line per phase, figures),
# gpu-check.log (everything), build.log, tests.log, bench.log, profile.log, stats.jsonl,
# gpu-memory.csv.
set -uo pipefail

OUT="${OUT:-./gpu-logs}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="$ROOT/build-gpu"
BUDGET="${GH_GPU_BUDGET_S:-480}"
START=$(date +%s)
SUMMARY="$OUT/summary.txt"
: >"$SUMMARY"
exec > >(tee -a "$OUT/gpu-check.log") 2>&1

elapsed() { echo $(($(date +%s) - START)); }
left() { echo $((BUDGET - $(elapsed))); }
note() { echo "[$(elapsed)s] $*"; }
record() { echo "$*" | tee -a "$SUMMARY"; }
# run_phase NAME SECONDS LOG COMMAND...: runs under `timeout`, never past the budget.
run_phase() {
  local name="$1" limit="$2" log="$3"
  shift 3
  local remaining
  remaining=$(left)
  if [ "$remaining" -lt 20 ]; then
    record "$name: SKIPPED (budget spent at $(elapsed)s)"
    return 99
  fi
  [ "$limit" -gt "$remaining" ] && limit=$remaining
  note "== $name (limit ${limit}s)"
  local t0 rc
  t0=$(date +%s)
  timeout --kill-after=10 "$limit" "$@" >>"$log" 2>&1
  rc=$?
  local status="ok"
  [ $rc -ne 0 ] && status="FAILED rc=$rc"
  [ $rc -eq 124 ] && status="TIMED OUT after ${limit}s"
  record "$name: $status ($(($(date +%s) - t0)) s)"
  return $rc
}

note "gpu-check in $ROOT, logs in $OUT, budget ${BUDGET}s"
{
  echo "host: $(hostname)  date: $(date -u)  cores: $(nproc)"
  echo "commit: $(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)"
  nvidia-smi --query-gpu=name,driver_version,memory.total,compute_cap --format=csv 2>&1
} | tee -a "$SUMMARY"

# --- The machine's PyTorch LibTorch --------------------------------------------------------
PY="${PYTHON:-python3}"
TORCH_INFO="$("$PY" - <<'EOF' 2>&1
import torch
print(torch.utils.cmake_prefix_path)
print(torch.__version__)
print(torch.version.cuda)
print(int(torch._C._GLIBCXX_USE_CXX11_ABI))
print(int(torch.cuda.is_available()))
EOF
)"
if [ $? -ne 0 ]; then
  record "torch: NOT FOUND ($PY cannot import torch): cannot build against a CUDA LibTorch"
  echo "$TORCH_INFO"
  exit 3
fi
TORCH_PREFIX="$(sed -n 1p <<<"$TORCH_INFO")"
TORCH_VERSION="$(sed -n 2p <<<"$TORCH_INFO")"
TORCH_CUDA="$(sed -n 3p <<<"$TORCH_INFO")"
TORCH_ABI="$(sed -n 4p <<<"$TORCH_INFO")"
record "torch: $TORCH_VERSION, CUDA $TORCH_CUDA, cxx11 ABI $TORCH_ABI, prefix $TORCH_PREFIX," \
  "cuda available $(sed -n 5p <<<"$TORCH_INFO")"
if [ "$TORCH_CUDA" = "None" ]; then
  record "torch: this PyTorch has no CUDA: the CUDA build needs a CUDA wheel"
  exit 3
fi
if [ "$TORCH_ABI" != "1" ]; then
  # The other libraries (OpenImageIO, CGAL, OpenMesh, GoogleTest, Debian's builds) use the C++11
  # ABI of libstdc++ (std::string, std::list): linking them with a pre-cxx11 LibTorch fails with
  # undefined references to std::__cxx11 symbols, or breaks at run time. Not worked around here.
  record "ABI: this wheel is built with _GLIBCXX_USE_CXX11_ABI=0 (pre-cxx11); the project's other" \
    "C++ libraries use the new ABI, so it cannot link: use a cxx11-ABI LibTorch (torch >= 2.7" \
    "wheels, or the cxx11-abi LibTorch zip) and point CMAKE_PREFIX_PATH at it"
  exit 3
fi

# --- CUDA compiler --------------------------------------------------------------------------
NVCC="${CUDACXX:-}"
for c in "$NVCC" /usr/local/cuda/bin/nvcc "$(command -v nvcc 2>/dev/null)" \
  "$TORCH_PREFIX/../../nvidia/cuda_nvcc/bin/nvcc"; do
  if [ -n "$c" ] && [ -x "$c" ]; then NVCC="$c"; break; fi
done
if [ -z "$NVCC" ] || [ ! -x "$NVCC" ]; then
  record "nvcc: NOT FOUND (/usr/local/cuda/bin/nvcc, PATH, the nvidia-cuda-nvcc wheel)"
  exit 3
fi
NVCC_VERSION="$("$NVCC" --version | sed -n 's/.*release \([0-9.]*\).*/\1/p')"
record "nvcc: $NVCC ($NVCC_VERSION; torch built with CUDA $TORCH_CUDA)"
ARCH="$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2>/dev/null | head -1 | tr -d ' .')"
[ -z "$ARCH" ] && ARCH="80;90"
for tool in cmake ninja; do
  command -v $tool >/dev/null || { record "$tool: NOT FOUND"; exit 3; }
done
# The Debian development packages the build needs (scripts/install-deps.sh); names what is
# missing, since nothing can be installed on a machine without network.
missing=""
for h in eigen3/Eigen/Core CGAL/version.h OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh \
  OpenImageIO/imageio.h CLI/CLI.hpp nlohmann/json.hpp gtest/gtest.h; do
  [ -e "/usr/include/$h" ] || missing="$missing $h"
done
[ -n "$missing" ] && record "deps: missing headers under /usr/include:$missing (configure will fail)"

# --- Configure and build --------------------------------------------------------------------
J=$(nproc)
run_phase configure 120 "$OUT/build.log" \
  env CUDACXX="$NVCC" cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$TORCH_PREFIX" -DTorch_DIR="$TORCH_PREFIX/Torch" -DGH_CUDA=ON \
  -DCMAKE_CUDA_ARCHITECTURES="$ARCH" -DCUDAToolkit_ROOT="$(dirname "$(dirname "$NVCC")")" \
  ${GH_GPU_CMAKE_ARGS:-} || { grep -E "CUDA:|Error|error" "$OUT/build.log" | tail -20; exit 4; }
grep -E "^-- CUDA:" "$OUT/build.log" | tee -a "$SUMMARY"
# Kernels and their tests first, then what the training profile needs.
# (test_splat and test_geom link their modules' archives only; splat_bench links all of libcore.)
run_phase build-kernels 200 "$OUT/build.log" ninja -C "$BUILD" -j"$J" test_splat test_geom \
  || tail -30 "$OUT/build.log"

# --- CUDA tests -----------------------------------------------------------------------------
TESTS="$OUT/tests.log"
for t in splat geom; do
  [ -x "$BUILD/tests/test_$t" ] || continue
  run_phase "test_$t (Cuda*)" 120 "$TESTS" "$BUILD/tests/test_$t" --gtest_filter='Cuda*' \
    --gtest_color=no
  grep -E "^\[  (PASSED|FAILED|SKIPPED) |^\[  FAILED  \]|tests? ran" "$TESTS" | tail -4
done
# The CPU tests of the same executables, short (the dispatch must not have changed them).
[ -x "$BUILD/tests/test_splat" ] && run_phase "test_splat (CPU)" 90 "$TESTS" \
  "$BUILD/tests/test_splat" --gtest_filter='-Cuda*' --gtest_color=no

# --- Benchmark ------------------------------------------------------------------------------
run_phase build-bench 200 "$OUT/build.log" ninja -C "$BUILD" -j"$J" splat_bench \
  || tail -30 "$OUT/build.log"
if [ -x "$BUILD/bench/splat_bench" ]; then
  run_phase "splat_bench --device cuda" 90 "$OUT/bench.log" "$BUILD/bench/splat_bench" \
    --device cuda 1
  grep -E "^(8k|131k)" "$OUT/bench.log" | sed 's/^/bench: /' | tee -a "$SUMMARY"
fi

# --- Training: the CUDA tests of model and app, then the paper profile -----------------------
run_phase build-train 150 "$OUT/build.log" ninja -C "$BUILD" -j"$J" test_model test_app train \
  make-dataset fit-hair build-pca || tail -30 "$OUT/build.log"
for t in model app; do
  [ -x "$BUILD/tests/test_$t" ] || continue
  run_phase "test_$t (Cuda*)" 150 "$TESTS" "$BUILD/tests/test_$t" --gtest_filter='Cuda*' \
    --gtest_color=no
done
grep -E "^\[  FAILED  \]|^\[  SKIPPED \]" "$TESTS" | sort -u | sed 's/^/tests: /' | tee -a "$SUMMARY"

if [ -z "${GH_GPU_SKIP_PROFILE:-}" ] && [ -x "$BUILD/tools/train" ]; then
  # Small inputs at the paper's 512 px: procedural templates, 3 fitted hair meshes for a 2-component
  # PCA, 64 teacher images; then the paper profile at batch 32 for 3 ticks of one step each.
  P="$BUILD/gpu-profile"
  T="$BUILD/tools"
  rm -rf "$P"
  PROFILE="$OUT/profile.log"
  prep() {
    set -e
    "$T/make-dataset" templates --out "$P/templates"
    "$T/make-dataset" capture --out "$P/captures" --subjects 3 --cameras 16 --res 96 --seed 1000
    for s in 0 1 2; do
      "$T/fit-hair" --capture "$P/captures/subject_00$s" --template "$P/templates/hair.obj" \
        --out "$P/fits/subject_00$s.ply" --iterations 30 --render-size 96 --device cuda \
        --threads "$J"
    done
    "$T/build-pca" --fits "$P/fits" --template "$P/templates/hair.obj" --out "$P/pca" \
      --components 2
    "$T/make-dataset" teacher --out "$P/shard" --subjects 64 --views 1 --res 512 --shard 0/1
    "$T/make-dataset" merge --inputs "$P/shard" --out "$P/dataset"
  }
  export -f prep
  export T P J
  run_phase profile-inputs 150 "$PROFILE" bash -c prep
  nvidia-smi --query-gpu=timestamp,memory.used --format=csv,noheader,nounits -lms 200 \
    >"$OUT/gpu-memory.csv" 2>/dev/null &
  SMI=$!
  run_phase "paper profile (batch 32, 3 steps)" 240 "$PROFILE" "$T/train" --profile paper \
    --device cuda --data "$P/dataset" --templates "$P/templates" --pca "$P/pca" \
    --out "$P/run" --total-kimg 0.096 --kimg-per-tick 0.032 --snapshot-ticks 1000 \
    --loader-threads 8
  kill "$SMI" 2>/dev/null
  if [ -f "$P/run/stats.jsonl" ]; then
    cp "$P/run/stats.jsonl" "$OUT/stats.jsonl"
    "$PY" - "$OUT/stats.jsonl" "$OUT/gpu-memory.csv" <<'EOF' | tee -a "$SUMMARY"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
for i, s in enumerate(lines):
    print("profile tick %d: sec_per_step %s img_per_sec %s peak_rss_mb %s" %
          (i, s.get("sec_per_step"), s.get("img_per_sec"), s.get("peak_rss_mb")))
try:
    used = [float(l.split(",")[1]) for l in open(sys.argv[2]) if "," in l]
    print("profile: peak GPU memory used %.0f MiB (nvidia-smi, every 200 ms, whole GPU)" % max(used))
except (OSError, ValueError, IndexError):
    print("profile: no GPU memory samples")
EOF
  fi
fi
record "done in $(elapsed)s"
