#!/usr/bin/env bash
# Benchmark of view-pair mining (libs/pairs): covisibility index + shared-point
# counts + pair selection on a synthetic 10,000-image, 2-million-point model.
# Prints a table and writes docs/bench/pairs.json.
#
#   scripts/bench_pairs.sh [BUILD_DIR]        (default: build)
#   RUNS=3 IMAGES=10000 POINTS=2000000 THREADS="1 2" INPUTS="tracks model file" NOTE="..." \
#     scripts/bench_pairs.sh
#
# Each run is its own process so that its peak RSS is its own. Target:
# under 5 s and under 2 GB with 2 threads.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bench="$build/bin/carf_bench_pairs"
if [[ ! -x "$bench" ]]; then
  echo "bench_pairs.sh: $bench not found; build it with: cmake --build $build --target carf_bench_pairs" >&2
  exit 2
fi

runs="${RUNS:-3}"
images="${IMAGES:-10000}"
points="${POINTS:-2000000}"
threads_list="${THREADS:-1 2}"
inputs="${INPUTS:-tracks model file}"
out="${OUT:-$root/docs/bench/pairs.json}"

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

files=()
for input in $inputs; do
  for threads in $threads_list; do
    for ((i = 1; i <= runs; ++i)); do
      f="$tmp/${input}_t${threads}_$i.json"
      CARF_NUM_THREADS="$threads" "$bench" run --input "$input" --images "$images" --points "$points" \
        --scratch "$tmp" --json "$f" >&2
      files+=("$f")
    done
  done
done

mkdir -p "$(dirname "$out")"
"$bench" summarize --out "$out" --note "${NOTE:-}" "${files[@]}"
echo "wrote $out" >&2
