#!/usr/bin/env bash
# The main job on the committed sample scene: builds the toolkit and runs the
# stages that exist on sample_data/tabletop into the workspace ws_sample/ (or $1).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build}"
WS="${1:-$ROOT/ws_sample}"
SCENE="$ROOT/sample_data/tabletop"
bash "$ROOT/scripts/build.sh"
"$BUILD/bin/carf_sfm" --images "$SCENE/images" --workspace "$WS" --single-camera
for extra in "$ROOT"/scripts/sample.d/*.sh; do
  [ -e "$extra" ] || continue
  bash "$extra" "$BUILD" "$SCENE" "$WS"
done
echo "sample: results in $WS"
