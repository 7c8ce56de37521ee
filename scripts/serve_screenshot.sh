#!/usr/bin/env bash
# The README's picture of carf_serve: tests/serve/browser_test.py (headless
# Chromium through Selenium) against a trained workspace, a phrase never
# trained on typed into the page, one drag of the free camera; the screenshot
# goes to docs/images/serve.png (shrunk to 1200 px wide when ImageMagick is
# installed).
#
#   scripts/serve_screenshot.sh [WS] [PHRASE]     (defaults: ws_sample, "the striped yellow cone")
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ws="${1:-$root/ws_sample}"
phrase="${2:-the striped yellow cone}"
[[ -f "$ws/field/config.json" ]] || { echo "serve_screenshot.sh: $ws has no trained field; run scripts/run_sample.sh" >&2; exit 2; }
python=/usr/bin/python3
[[ -x "$python" ]] || python=python3
mkdir -p "$root/docs/images"
"$python" "$root/tests/serve/browser_test.py" --serve "$root/build/bin/carf_serve" --workspace "$ws" \
  --phrase "$phrase" --screenshot "$root/docs/images/serve.jpg"
