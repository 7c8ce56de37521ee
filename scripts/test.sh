#!/usr/bin/env bash
# Builds and runs the whole test suite (ctest). Real-data integration tests
# use ../shared/data/real when present and skip otherwise. Then the GPU tests
# once more with the CUDA sources emulated on the CPU (scripts/cuda_emulation.sh,
# its own build folder), so that the kernels run even where no GPU exists;
# left out when ctest arguments are given (a selection) or with
# CARF_NO_CUDA_EMULATION=1.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build}"
bash "$ROOT/scripts/build.sh"
ctest --test-dir "$BUILD" --output-on-failure --timeout 1500 "$@"
if [[ $# -eq 0 && "${CARF_NO_CUDA_EMULATION:-0}" != "1" ]]; then
  echo "== GPU tests under the CUDA emulation (scripts/cuda_emulation.sh)"
  bash "$ROOT/scripts/cuda_emulation.sh"
fi
