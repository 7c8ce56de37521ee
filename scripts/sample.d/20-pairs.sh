#!/usr/bin/env bash
# View pairs with >= 30% covisibility overlap (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_mine_pairs" --workspace "$3"
