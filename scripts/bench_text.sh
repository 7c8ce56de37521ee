#!/usr/bin/env bash
# Text encoder speed: model load and one query of ~8, ~20 and ~50 tokens
# through the default model (or $CARF_TEXT_MODEL), single thread.
# Prints a table and writes docs/bench/text.json.
#
# Usage: scripts/bench_text.sh [BUILD_DIR] [REPEAT]   (defaults: build, 50)
# Reports wall and process-CPU milliseconds: on a shared machine the CPU
# figure is the cost on one core, the wall figure includes waiting for it.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
repeat="${2:-50}"
bin="$build/bin/carf_embed"
[[ -x "$bin" ]] || { echo "bench_text.sh: $bin not built" >&2; exit 2; }
out="$root/docs/bench/text.json"
mkdir -p "$(dirname "$out")"

q8="the red chair on the left"
q20="the small wooden chair on the left side of the table next to the big window in the room"
q60="$q20 and the tall lamp behind it that stands in the corner near the bookshelf with the blue books and the plant on the floor beside the door"

loads=()
for _ in 1 2 3 4 5; do
  loads+=("$("$bin" -q --json --text x | python3 -c 'import json,sys; print(json.load(sys.stdin)["load_seconds"])')")
done
"$bin" -q --json --repeat "$repeat" --text "$q8" --text "$q20" --text "$q60" > "$out.tmp"
python3 - "$out.tmp" "$out" "${loads[@]}" <<'PY'
import json, platform, sys
src, dst, loads = sys.argv[1], sys.argv[2], [float(x) for x in sys.argv[3:]]
run = json.load(open(src))
rows = [{"tokens": len(q["ids"]), "wall_ms": round(q["mean_ms"], 2), "cpu_ms": round(q["cpu_ms"], 2)}
        for q in run["queries"]]
result = {"benchmark": "text_encoder", "model": run["model"].rstrip("/").split("/")[-1], "layers": run["layers"],
          "hidden_size": run["hidden_size"], "machine": platform.processor() or platform.machine(),
          "load_seconds_min": round(min(loads), 4), "load_seconds_all": loads, "queries": rows}
json.dump(result, open(dst, "w"), indent=2)
print(f"model load: min {min(loads) * 1e3:.1f} ms over {len(loads)} runs")
print(f"{'tokens':>7} {'wall ms':>9} {'cpu ms':>8}")
for r in rows:
    print(f"{r['tokens']:>7} {r['wall_ms']:>9.2f} {r['cpu_ms']:>8.2f}")
PY
rm -f "$out.tmp"
echo "wrote $out"
