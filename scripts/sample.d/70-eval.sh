#!/usr/bin/env bash
# The field against the sample's ground truth: WS/eval/summary.json, the CSVs
# and report.html (args: BUILD SCENE WS).
set -euo pipefail
"$1/bin/carf_eval" --workspace "$3" --ground-truth "$2/ground_truth"
