#!/usr/bin/env bash
# Masks, heat maps and overlays of three queries on the test views, one of
# them text the field never saw, and the selected Gaussians of one as a PLY
# (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_query" --workspace "$3" --text "the yellow cone" --text "the ball" --text "a blue cube" \
  --export-ply "$3/query/selected.ply"
