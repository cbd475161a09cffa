#!/usr/bin/env bash
# Installs the Debian packages 3dgh-cpp needs. Idempotent: returns at once when all are present.
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build pkg-config clang-format
  libeigen3-dev libcgal-dev libgmp-dev libmpfr-dev libopenmesh-dev libopenimageio-dev
  libcli11-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
  libtorch-dev libgloo-dev libopenblas0-pthread libopenblas-dev
  slurm-wlm munge  # the farm test starts a one-node Slurm cluster (tests/farm)
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "== Installing: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
