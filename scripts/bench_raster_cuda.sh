#!/usr/bin/env bash
# Benchmark of the CUDA rasterizer on a machine with an NVIDIA GPU: forward
# and forward+backward of the device-resident API and of the host API (with
# its copies), RGB (SH degree 3) and one channel (full and channel-only
# backward), 100k Gaussians at 512^2 and 1M at 1920x1080, with the device
# memory each holds. Prints a table and writes docs/bench/raster_cuda.json
# (or $OUT/raster_cuda.json when OUT is set). scripts/gpu_check.sh runs it.
#
#   scripts/bench_raster_cuda.sh [BUILD_DIR]     (default: build)
#   RUNS=10 QUICK=1 scripts/bench_raster_cuda.sh
#
# Targets (H100): 1M Gaussians at 1920x1080 RGB forward+backward
# <= 10 ms; C = 1 with channel-only gradients <= 50 % of that.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bench="$build/bin/carf_bench_raster_cuda"
if [[ ! -x "$bench" ]]; then
  echo "bench_raster_cuda.sh: $bench not found (the CUDA backend is built only where nvcc is found)" >&2
  exit 2
fi
out="${OUT:-$root/docs/bench}/raster_cuda.json"
args=(--runs "${RUNS:-10}" --json "$out")
if [[ "${QUICK:-0}" == "1" ]]; then args+=(--quick); fi
mkdir -p "$(dirname "$out")"
"$bench" "${args[@]}"
echo "wrote $out"
