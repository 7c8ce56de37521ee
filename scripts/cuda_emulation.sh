#!/usr/bin/env bash
# Runs the GPU tests on this machine's CPU: the CUDA sources compiled as C++
# against tests/cuda_emulation (CARF_WITH_CUDA=EMULATE, own build folder),
# so that every kernel -- its thread mapping, shared memory, barriers, warp
# shuffles, atomics and CUB calls -- executes and is compared with the CPU
# backend by the same tests that scripts/gpu_check.sh runs on a GPU. What it
# cannot show: a GPU's memory model, races between blocks, timings.
#
#   scripts/cuda_emulation.sh [GTEST_FILTER]     build-emu/ (or $CARF_EMU_BUILD_DIR)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_EMU_BUILD_DIR:-$ROOT/build-emu}"
GEN=()
if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DCARF_WITH_CUDA=EMULATE
fi
cmake --build "$BUILD" -j "$(nproc)" --target test_cuda_parity test_cuda_pretrain test_cuda_field test_cuda_trainer
filter=("--gtest_filter=${1:-*}")
"$BUILD/bin/test_cuda_parity" "${filter[@]}"
"$BUILD/bin/test_cuda_pretrain" "${filter[@]}"
"$BUILD/bin/test_cuda_field" "${filter[@]}"
"$BUILD/bin/test_cuda_trainer" "${filter[@]}"
