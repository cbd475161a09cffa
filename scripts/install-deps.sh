#!/usr/bin/env bash
# Installs the Debian packages 3dgh-cpp needs. Idempotent: returns at once when all are present.
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build pkg-config clang-format
  libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev libopenmesh-dev libopenimageio-dev
  libcli11-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libtorch-dev libgloo-dev libopenblas0-pthread libopenblas-dev
  zlib1g-dev  # snapshots: LibTorch deflates some records; we inflate them to check them
  slurm-wlm munge  # the farm test starts a one-node Slurm cluster (tests/farm)
  chromium
)
# chromium: the viewer page's browser tests (headless, driven by playwright-core from npm).
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# The viewer page is bundled at build time with npm (viewer/package-lock.json; CMake runs `npm ci`).
# Machines of this project come with Node.js 20 and npm; elsewhere Debian's are installed (Node 18
# there is too old for Vite: CMake then builds without the page and says so).
if ! command -v node >/dev/null 2>&1; then missing+=(nodejs); fi
if ! command -v npm >/dev/null 2>&1; then missing+=(npm); fi
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "== Installing: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
