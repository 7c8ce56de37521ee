#!/usr/bin/env bash
# Benchmark of the CPU Gaussian rasterizer (libs/splat): forward and
# forward+backward for seeded scenes of 10k / 100k / 1M Gaussians at 256^2,
# 512^2 and 1024^2, C = 1 and 3, plus the naive per-pixel reference on the
# smallest case, in one run. Prints a table and writes docs/bench/raster.json.
#
#   scripts/bench_raster.sh [BUILD_DIR]        (default: build)
#   RUNS=5 GAUSSIANS=10000,100000,1000000 SIZES=256,512,1024 CHANNELS=1,3 THREADS=2 \
#     SKIP_SLOW=1 scripts/bench_raster.sh
#
# A trained model instead (a fixed scene, e.g. the fern Gaussians of scripts/bench_pretrain.sh):
#   build/bin/carf_bench_raster --ply WS/gaussians/point_cloud.ply --workspace WS [--runs 5] [--json F]
#
# Targets (2 cores): 100k Gaussians at 512x512 RGB forward+backward
# under 150 ms; C = 1 at most 70% of the RGB time. Times on shared machines
# are noisy: compare rows of one run, not across runs.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bench="$build/bin/carf_bench_raster"
if [[ ! -x "$bench" ]]; then
  echo "bench_raster.sh: $bench not found; build it with: cmake --build $build --target carf_bench_raster" >&2
  exit 2
fi
out="${OUT:-$root/docs/bench/raster.json}"
args=(--runs "${RUNS:-5}" --gaussians "${GAUSSIANS:-10000,100000,1000000}" --sizes "${SIZES:-256,512,1024}"
      --channels "${CHANNELS:-1,3}" --json "$out")
if [[ "${SKIP_SLOW:-1}" == "1" ]]; then args+=(--skip-slow); fi
mkdir -p "$(dirname "$out")"
CARF_NUM_THREADS="${THREADS:-2}" "$bench" "${args[@]}"
echo "wrote $out"
