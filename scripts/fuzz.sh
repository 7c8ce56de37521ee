#!/usr/bin/env bash
# Fuzzes the parsers of user files (tests/fuzz, docs/reliability.md): builds
# the libFuzzer targets with clang, ASan and UBSan into build-fuzz/, runs each
# target for SECONDS (default 60) from its seed corpus, copies every crash,
# leak, out-of-memory or timeout input into tests/fuzz/regressions/<target>/
# (replayed by the ordinary ctest test fuzz_replay), prints a table and
# writes docs/bench/fuzz.json (with each target's seconds fuzzed so far, over
# all runs).
#
#   scripts/fuzz.sh [SECONDS] [TARGET ...]      (CARF_FUZZ_JOBS targets at once; default: nproc)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BUILD="${CARF_FUZZ_BUILD_DIR:-$ROOT/build-fuzz}"
SECONDS_EACH="${1:-60}"
shift || true
JOBS="${CARF_FUZZ_JOBS:-$(nproc)}"

if ! command -v clang++ > /dev/null; then
  if [ "$(id -u)" = 0 ]; then
    apt-get install -y clang > /dev/null
  else
    echo "fuzz.sh: clang++ not found (apt-get install clang)" >&2
    exit 2
  fi
fi
GEN=()
if command -v ninja > /dev/null; then GEN=(-G Ninja); fi
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  cmake -S "$ROOT" -B "$BUILD" "${GEN[@]}" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCARF_FUZZ=ON -DCARF_SANITIZE=address,undefined -DCARF_WITH_CUDA=OFF \
    > /tmp/carf_fuzz_configure.log 2>&1 || { cat /tmp/carf_fuzz_configure.log >&2; exit 1; }
fi
cmake --build "$BUILD" -j "$(nproc)" --target fuzz_targets

if [ "$#" -gt 0 ]; then
  TARGETS=("$@")
else
  IFS=";" read -r -a TARGETS < "$BUILD/fuzz_targets.txt" || true  # one line without a newline
fi

export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
RUN="$BUILD/fuzz-runs"
mkdir -p "$RUN"

fuzz_one() {
  local t="$1" work="$BUILD/fuzz-corpus/$1" art="$RUN/$1/artifacts"
  rm -rf "$RUN/$t"
  mkdir -p "$work" "$art"
  cp -n "$ROOT/tests/fuzz/corpus/$t"/* "$work"/  # the seeds; the committed corpus is never written to
  # -rss_limit_mb: an input that makes a parser allocate more than 2 GB is a
  # finding (a count in a header trusted before the file's size was checked).
  local start
  start=$(date +%s)
  "$BUILD/bin/fuzz_$t" -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -timeout=20 \
    -print_final_stats=1 -artifact_prefix="$art/" "$work" \
    > "$RUN/$t/log" 2>&1 || true
  echo $(( $(date +%s) - start )) > "$RUN/$t/seconds"  # less than asked when it stopped at a crash
}
export -f fuzz_one
export BUILD RUN ROOT SECONDS_EACH
printf '%s\n' "${TARGETS[@]}" | xargs -P "$JOBS" -I{} bash -c 'fuzz_one {}'

python3 - "$RUN" "$ROOT" "$SECONDS_EACH" "${TARGETS[@]}" <<'PY'
import json, os, re, shutil, sys, datetime
run, root, asked, targets = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
out = os.path.join(root, "docs", "bench", "fuzz.json")
previous = {}
if os.path.exists(out):
    previous = {t["target"]: t for t in json.load(open(out)).get("targets", [])}
rows, open_crashes = [], 0
for t in targets:
    log = open(os.path.join(run, t, "log"), errors="replace").read()
    execs = re.findall(r"stat::number_of_executed_units:\s*(\d+)", log)
    cov = re.findall(r"\bcov: (\d+)", log)
    art = os.path.join(run, t, "artifacts")
    found = sorted(f for f in os.listdir(art)) if os.path.isdir(art) else []
    regress = os.path.join(root, "tests", "fuzz", "regressions", t)
    for f in found:
        os.makedirs(regress, exist_ok=True)
        shutil.copy(os.path.join(art, f), os.path.join(regress, f))
    open_crashes += len(found)
    prev = previous.get(t, {})
    seconds = int(open(os.path.join(run, t, "seconds")).read())
    rows.append({"target": t, "seconds": seconds, "executions": int(execs[-1]) if execs else 0,
                 "coverage": int(cov[-1]) if cov else 0, "crashes": len(found), "inputs": found,
                 "seconds_total": prev.get("seconds_total", 0) + seconds,
                 "executions_total": prev.get("executions_total", 0) + (int(execs[-1]) if execs else 0)})
for t, prev in previous.items():
    if t not in targets:
        rows.append(prev)
rows.sort(key=lambda r: r["target"])
json.dump({"date": datetime.date.today().isoformat(), "seconds_per_target": asked, "targets": rows},
          open(out, "w"), indent=1)
print(f"{'target':26} {'seconds':>7} {'executions':>11} {'coverage':>8} {'crashes':>7} {'total s':>8}")
for r in rows:
    if r["target"] in targets:
        print(f"{r['target']:26} {r['seconds']:7d} {r['executions']:11d} {r['coverage']:8d} {r['crashes']:7d} {r['seconds_total']:8d}")
print(f"fuzz.sh: {len(targets)} targets, {open_crashes} crash inputs (copied to tests/fuzz/regressions/); {out}")
sys.exit(1 if open_crashes else 0)
PY
