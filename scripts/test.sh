#!/usr/bin/env bash
# Builds and runs the whole test suite (ctest). Real-data integration tests
# use ../shared/data/real when present and skip otherwise.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_BUILD_DIR:-$ROOT/build}"
bash "$ROOT/scripts/build.sh"
ctest --test-dir "$BUILD" --output-on-failure --timeout 1500 "$@"
