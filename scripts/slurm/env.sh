#!/usr/bin/env bash
# Shared by the job scripts: the pipeline's sizes for $PROFILE come from the same place as the
# Makefile's (configs/pipeline/$PROFILE.mk), read through `make print-vars`.
set -euo pipefail
: "${PROFILE:=quick}"
: "${REPO:=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)}"
: "${OUT:=$REPO/out/$PROFILE}"
: "${BUILD:=$REPO/build}"
cd "$REPO"
eval "$(make -s -f Makefile.pipeline PROFILE="$PROFILE" OUT="$OUT" BUILD="$BUILD" print-vars)"
TOOLS="$BUILD/tools"
export PROFILE REPO OUT BUILD TOOLS
