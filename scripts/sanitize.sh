#!/usr/bin/env bash
# Builds the toolkit with AddressSanitizer and UndefinedBehaviorSanitizer into
# build-sanitize/ (or $CARF_SANITIZE_DIR) and runs the unit tests there (the
# integration tests on real photo sets are left out: they take long and test
# the same code paths). Any sanitizer report fails the run.
#
#   scripts/sanitize.sh                 all unit tests
#   scripts/sanitize.sh test_refer ...  only these test executables (built and run)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_SANITIZE_DIR:-$ROOT/build-sanitize}"
GEN=()
if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCARF_SANITIZE=address,undefined \
    -DCARF_WITH_CUDA=OFF
fi
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
export CARF_BIN_DIR="$BUILD/bin"
if [ "$#" -gt 0 ]; then
  cmake --build "$BUILD" -j "$(nproc)" --target "$@"
  for t in "$@"; do "$BUILD/bin/$t"; done
else
  cmake --build "$BUILD" -j "$(nproc)"
  ctest --test-dir "$BUILD" -LE integration --output-on-failure
fi
