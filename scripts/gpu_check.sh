#!/usr/bin/env bash
# The GPU check, in one run on a machine with an NVIDIA GPU: device info, a
# CUDA build, the GPU-labelled tests, CPU-vs-CUDA parity tests and the
# benchmarks that have a CUDA variant. Output is also written to $OUT (or
# docs/bench/gpu_check.log) so it can be recorded under docs/bench/.
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build-gpu}"
LOG="${OUT:-$ROOT/docs/bench}/gpu_check.log"
mkdir -p "$(dirname "$LOG")"
exec > >(tee "$LOG") 2>&1

echo "== device"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv || echo "nvidia-smi unavailable"
echo "== build (CUDA on)"
GEN=()
if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DCARF_WITH_CUDA=ON || exit 1
cmake --build "$BUILD" -j "$(nproc)" || exit 1
echo "== device selection"
ctest --test-dir "$BUILD" -R '^core$' --output-on-failure
echo "== GPU tests and CPU-vs-CUDA parity (label gpu)"
ctest --test-dir "$BUILD" -L gpu --output-on-failure || echo "gpu tests: failures above"
echo "== benchmarks with a CUDA variant"
for bench in "$ROOT"/scripts/bench_*.sh; do
  if grep -q -- "--device" "$bench"; then
    echo "-- $(basename "$bench")"
    CARF_DEVICE=cuda bash "$bench" "$BUILD" || echo "$(basename "$bench") failed"
  fi
done
echo "== done"
