#!/usr/bin/env bash
# Queries and the scene's pseudo masks into the workspace (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_import_masks" --workspace "$3" --queries "$2/queries.txt" --masks "$2/masks"
