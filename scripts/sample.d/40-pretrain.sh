#!/usr/bin/env bash
# RGB 3DGS pretraining of the sample scene with the --quick preset (about
# 4 minutes on 2 cores) into WS/gaussians (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_pretrain" --workspace "$3" --quick
