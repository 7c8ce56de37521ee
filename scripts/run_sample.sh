#!/usr/bin/env bash
# The main job on the committed sample scene: builds the toolkit, runs
# carf_pipeline on sample_data/tabletop (sfm, pretrain, masks, pairs, the
# quick referring field, the evaluation report) into ws_sample/ (or $1), then
# queries the field with three texts, one it never saw, and exports one
# query's Gaussians. A second run finds every stage up to date.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build}"
WS="${1:-$ROOT/ws_sample}"
SCENE="$ROOT/sample_data/tabletop"
bash "$ROOT/scripts/build.sh"
"$BUILD/bin/carf_pipeline" "$SCENE/images" "$SCENE/queries.txt" --workspace "$WS" --single-camera \
  --ground-truth "$SCENE/ground_truth" --preset quick
"$BUILD/bin/carf_query" --workspace "$WS" --text "the yellow cone" --text "the ball" --text "a blue cube" \
  --export-ply "$WS/query/selected.ply"
echo "sample: results in $WS (report: $WS/eval/report.html)"
