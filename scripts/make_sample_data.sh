#!/usr/bin/env bash
# Regenerates sample_data/tabletop with carf_synth and, with --check, verifies
# that COLMAP (CPU SIFT, exhaustive matching, mapper) registers every view.
#   scripts/make_sample_data.sh [BUILD_DIR] [--check]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
check="${2:-}"
out="$root/sample_data/tabletop"
overwrite=""
[ -d "$out" ] && overwrite="--overwrite"
"$build/bin/carf_synth" --seed 7 --out "$out" $overwrite

if [ "$check" = "--check" ]; then
  work="$(mktemp -d)"
  trap 'rm -rf "$work"' EXIT
  export QT_QPA_PLATFORM=offscreen
  mkdir -p "$work/sparse"
  colmap feature_extractor --database_path "$work/db.db" --image_path "$out/images" \
    --SiftExtraction.use_gpu 0 --ImageReader.single_camera 1 --ImageReader.camera_model PINHOLE > "$work/log" 2>&1
  colmap exhaustive_matcher --database_path "$work/db.db" --SiftMatching.use_gpu 0 >> "$work/log" 2>&1
  colmap mapper --database_path "$work/db.db" --image_path "$out/images" --output_path "$work/sparse" >> "$work/log" 2>&1
  registered=$(colmap model_analyzer --path "$work/sparse/0" 2>&1 | sed -n 's/.*Registered images: *//p')
  total=$(ls "$out/images" | wc -l)
  echo "COLMAP registered $registered of $total views"
  [ "$registered" = "$total" ]
fi
