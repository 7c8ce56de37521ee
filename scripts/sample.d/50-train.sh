#!/usr/bin/env bash
# The referring field on the sample scene with the quick preset (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_train" --workspace "$3" --preset quick
