#!/usr/bin/env bash
# Latency of carf_serve (docs/serve.md) on a trained workspace: prints a table
# and writes docs/bench/serve.json. Targets (2 cores, the sample): a new
# phrase's first mask on screen <= 1 s (text embedding, logits of every
# Gaussian under every view, one render), an orbit frame <= 150 ms at 640x480.
#
#   scripts/bench_serve.sh [BUILD_DIR]        WS=ws_sample OUT=docs/bench/serve.json
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
ws="${WS:-$root/ws_sample}"
out="${OUT:-$root/docs/bench/serve.json}"
[[ -x "$build/bin/carf_serve" ]] || { echo "bench_serve.sh: $build/bin/carf_serve not found; build first" >&2; exit 2; }
[[ -f "$ws/field/config.json" ]] || { echo "bench_serve.sh: $ws has no trained field; run scripts/run_sample.sh" >&2; exit 2; }
python3 - "$build/bin/carf_serve" "$ws" "$out" <<'PY'
import json, os, statistics, subprocess, sys, time, urllib.parse, urllib.request

serve, ws, out = sys.argv[1:4]
t0 = time.time()
proc = subprocess.Popen([serve, "--workspace", ws, "--port", "0", "-q"], stdout=subprocess.PIPE, text=True)
line = proc.stdout.readline()
if not line.startswith("carf_serve: http://"):
    sys.exit("bench_serve.sh: carf_serve did not start: " + line)
load_s = time.time() - t0
url = line.split()[1].rstrip("/")

def timed(path):
    t = time.perf_counter()
    with urllib.request.urlopen(url + path) as r:
        body = r.read()
    return 1000 * (time.perf_counter() - t), body

def q(**params):
    return urllib.parse.urlencode(params)

try:
    views = json.loads(timed("/api/views")[1])["views"]
    test = next(v["index"] for v in views if v["split"] == "test")
    # Phrases never trained on: each one's first request computes its logits.
    phrases = ["a cone with yellow stripes", "the round yellow thing", "the big green cube with dots",
               "the small purple box on the left", "a blue block"]
    first_mask, strip, cold_query, cached_query = [], [], [], []
    for i, p in enumerate(phrases):
        if i % 2 == 0:  # as the page does: the chosen view first, then the strip
            ms, _ = timed("/api/view.png?" + q(view=test, kind="overlay", text=p))
            first_mask.append(ms)
            strip.append(timed("/api/query?" + q(text=p))[0])
        else:
            cold_query.append(timed("/api/query?" + q(text=p))[0])
        cached_query.append(timed("/api/query?" + q(text=p))[0])
    orbit_plain, orbit_text = [], []
    for k in range(6):
        orbit_plain.append(timed("/api/render?" + q(az=15 * k, el=20, zoom=1, w=640, h=480))[0])
        orbit_text.append(timed("/api/render?" + q(az=15 * k, el=20, zoom=1, w=640, h=480, text=phrases[0]))[0])
    ply_ms, ply = timed("/api/ply?" + q(text=phrases[0]))
finally:
    proc.terminate()
    proc.wait(timeout=30)

med = statistics.median
rows = [
    ("load (field, Gaussians, views, strip weights)", 1000 * load_s, "-"),
    ("new phrase: first mask (view.png, full size)", med(first_mask), "<= 1000"),
    ("  then the strip (query, logits cached)", med(strip), "-"),
    ("new phrase: /api/query (logits + every view)", med(cold_query), "-"),
    ("cached phrase: /api/query", med(cached_query), "-"),
    ("orbit frame 640x480", med(orbit_plain), "<= 150"),
    ("orbit frame 640x480, selection tinted", med(orbit_text), "<= 150"),
    ("selection PLY (%d bytes)" % len(ply), ply_ms, "-"),
]
print("%-50s %10s %10s" % ("request", "ms", "target"))
for name, ms, target in rows:
    print("%-50s %10.0f %10s" % (name, ms, target))
doc = {"workspace": os.path.abspath(ws), "machine_cores": os.cpu_count(), "views": len(views),
       "ms": {name.strip(): round(ms, 1) for name, ms, _ in rows},
       "samples": {"first_mask": first_mask, "strip": strip, "cold_query": cold_query, "cached_query": cached_query,
                   "orbit_plain": orbit_plain, "orbit_text": orbit_text},
       "targets": {"first_mask_at_most_1000_ms": med(first_mask) <= 1000,
                   "orbit_at_most_150_ms": max(med(orbit_plain), med(orbit_text)) <= 150}}
os.makedirs(os.path.dirname(out), exist_ok=True)
json.dump(doc, open(out, "w"), indent=2)
print("wrote", out)
PY
