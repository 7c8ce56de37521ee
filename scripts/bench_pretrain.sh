#!/usr/bin/env bash
# Benchmark of RGB 3DGS pretraining (carf_pretrain, docs/gs_train.md): the
# --quick preset on sample_data/tabletop and on the fern scene, a 600-step fern
# run capped at 6k Gaussians (per-step time against OpenSplat's), optionally the
# full 30k-step schedule on fern (held-out PSNR at 7k and 30k). Prints a table
# and writes docs/bench/pretrain.json: per scene steps, seconds, steps/s, peak
# RSS, number of Gaussians, held-out PSNR/SSIM.
#
#   scripts/bench_pretrain.sh [BUILD_DIR]        (default: build)
#   SCENES=tabletop,fern FULL=0 THREADS=2 SHARED_DATA=../shared/data WORK=/tmp/x CARF_SFM=build/bin/carf_sfm \
#     scripts/bench_pretrain.sh build-pretrain
#
# ABLATION=1 instead compares schedules on fern (docs/gs_train.md, "The quick
# preset: ablation on fern"): SFM_RUNS (3) separate carf_sfm runs of fern
# (COLMAP differs run to run), then every variant of VARIANTS on a copy of each
# SfM workspace (SFM_SELECT=2,3: only those), JOBS (1) trainings at a time; prints per variant the held-out
# PSNR of each SfM run, mean, worst, Gaussians, peak RSS, seconds and writes
# docs/bench/pretrain_ablation.json (OUT). VARIANTS: "label=flags;label=flags"
# (flags after --quick); the default is the ablation's list below. Rows collect
# in WORK/ablation.jsonl across invocations with the same WORK.
#
#   ABLATION=1 SFM_RUNS=3 JOBS=3 VARIANTS="quick=;noreset=--opacity-reset-interval 3000" \
#     scripts/bench_pretrain.sh build-pretrain
#
# Targets (2 cores): fern --quick held-out PSNR >= 25 dB in under
# 5 minutes; tabletop --quick under 5 minutes. Both need carf_sfm (COLMAP)
# first; the script runs it once per work folder (reuse WORK to skip it). Times on shared machines
# are noisy.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bin="$build/bin"
sfm="${CARF_SFM:-$bin/carf_sfm}"
for exe in "$bin/carf_pretrain" "$sfm"; do
  if [[ ! -x "$exe" ]]; then
    echo "bench_pretrain.sh: $exe not found; build it first" >&2
    exit 2
  fi
done
shared="${SHARED_DATA:-$root/../shared/data}"
work="${WORK:-$(mktemp -d /tmp/carf_bench_pretrain.XXXXXX)}"
if [[ "${ABLATION:-0}" == "1" ]]; then
  out="${OUT:-$root/docs/bench/pretrain_ablation.json}"
else
  out="${OUT:-$root/docs/bench/pretrain.json}"
fi
threads="${THREADS:-2}"
IFS=',' read -r -a scenes <<< "${SCENES:-tabletop,fern}"
mkdir -p "$work" "$(dirname "$out")"
results="$work/results.jsonl"
if [[ "${ABLATION:-0}" == "1" ]]; then
  # Kept across invocations with the same WORK, so variants can be added later;
  # a rerun of a (SfM run, variant) replaces its row.
  results="$work/ablation.jsonl"
  touch "$results"
else
  : > "$results"
fi

prepare() {  # scene [workspace] -> workspace with colmap/undistorted
  local scene="$1" ws="${2:-$work/$1}"
  if [[ -d "$ws/colmap/undistorted/sparse" ]]; then return; fi
  case "$scene" in
    tabletop)
      "$sfm" -q -w "$ws" --images "$root/sample_data/tabletop/images" --single-camera --threads "$threads" ;;
    fern)
      "$sfm" -q -w "$ws" --images "$shared/real/fern/images" --single-camera --threads "$threads" ;;
    *) echo "bench_pretrain.sh: unknown scene $scene" >&2; exit 2 ;;
  esac
}

run() {  # scene label extra-flags...  (workspace $work/$scene, or $RUN_WS)
  local scene="$1" label="$2"; shift 2
  local ws="${RUN_WS:-$work/$scene}"
  local tlog="$work/$scene.$label.time"
  CARF_NUM_THREADS="$threads" /usr/bin/time -v -o "$tlog" \
    "$bin/carf_pretrain" -q -w "$ws" --device cpu --force "$@" > "$work/$scene.$label.log"
  python3 - "$ws" "$tlog" "$scene" "$label" "$threads" "$*" >> "$results" <<'PY'
import json, re, sys
ws, tlog, scene, label, threads, flags = sys.argv[1:]
m = json.load(open(f"{ws}/gaussians/metrics.json"))
rec = json.load(open(f"{ws}/workspace.json"))["stages"]["pretrain"]
t = open(tlog).read()
rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
steps, secs = m["step"], rec["seconds"]
evals = {str(e["step"]): {"mean_psnr": e["mean_psnr"], "mean_ssim": e["mean_ssim"]} for e in m["evaluations"]}
# Median seconds per step over the second half of the run (log rows every 10 steps).
rows = [l.split(",") for l in open(f"{ws}/gaussians/checkpoint/log.csv").read().splitlines()[1:] if l]
pts = [(int(r[0]), float(r[6])) for r in rows]
half = [(b[1] - a[1]) / (b[0] - a[0]) for a, b in zip(pts, pts[1:]) if a[0] >= steps // 2 and b[0] > a[0]]
half.sort()
median_step = half[len(half) // 2] if half else None
print(json.dumps({"scene": scene, "run": label, "flags": flags, "threads": int(threads), "steps": steps,
                  "seconds": secs, "steps_per_s": steps / secs if secs > 0 else None,
                  "median_step_s_second_half": median_step, "peak_rss_mb": rss_kb / 1024.0, "num_gaussians": m["num_gaussians"],
                  "num_train_views": m["num_train_views"], "num_test_views": m["num_test_views"],
                  "held_out_psnr": m["final"]["mean_psnr"], "held_out_ssim": m["final"]["mean_ssim"],
                  "per_view": m["final"]["views"], "evaluations": evals}))
PY
}

if [[ "${ABLATION:-0}" == "1" ]]; then
  # The issue-24 ablation in terms of today's --quick (no reset, position rate
  # on the 30k decay); old_quick is the preset before it (reset at 1000, rate
  # decayed over the 2000 steps). pretrain_ablation.json names them relative
  # to the old preset: noreset = lr2000, nr_lr30k = quick.
  local_old="--opacity-reset-interval 1000 --position-lr-steps 2000"
  default_variants="quick=;old_quick=$local_old;lr2000=--position-lr-steps 2000"
  default_variants+=";lr2000_d1000=--position-lr-steps 2000 --densify-until 1000"
  default_variants+=";reset700_lr2000=--opacity-reset-interval 700 --position-lr-steps 2000"
  default_variants+=";lr2000_d1000_noc2f=--position-lr-steps 2000 --densify-until 1000 --num-downscales 0"
  default_variants+=";lr2000_f500_d1000=--position-lr-steps 2000 --densify-from 500 --densify-until 1000"
  default_variants+=";lrfinal16e-6=--position-lr-steps 2000 --position-lr-final 1.6e-5"
  IFS=';' read -r -a variants <<< "${VARIANTS:-$default_variants}"
  sfm_runs="${SFM_RUNS:-3}" jobs="${JOBS:-1}"
  for ((k = 1; k <= sfm_runs; k++)); do prepare fern "$work/fern.sfm$k"; done
  IFS=',' read -r -a train_on <<< "${SFM_SELECT:-$(seq -s, 1 "$sfm_runs")}"
  for k in "${train_on[@]}"; do
    for v in "${variants[@]}"; do
      label="${v%%=*}" flags="${v#*=}"
      ws="$work/fern.sfm$k.$label"
      rm -rf "$ws" && cp -r "$work/fern.sfm$k" "$ws"
      # shellcheck disable=SC2086  # flags split on purpose
      (RUN_WS="$ws" run "fern.sfm$k" "$label" --quick $flags) &
      while (( $(jobs -rp | wc -l) >= jobs )); do wait -n; done
    done
  done
  wait
  python3 - "$results" "$out" <<'PY'
import json, platform, statistics, sys, time
rows = list({(r["scene"], r["run"]): r for r in (json.loads(l) for l in open(sys.argv[1]) if l.strip())}.values())
by = {}
for r in rows:
    by.setdefault(r["run"], []).append(r)
summary = []
print(f"{'variant':14} {'PSNR per SfM run':24} {'mean':>6} {'worst':>6} {'#G':>14} {'RSS MB':>10} {'sec':>12}")
for label, rs in by.items():
    rs.sort(key=lambda r: r["scene"])
    p = [r["held_out_psnr"] for r in rs]
    g = [r["num_gaussians"] for r in rs]
    m = [r["peak_rss_mb"] for r in rs]
    t = [r["seconds"] for r in rs]
    summary.append({"variant": label, "flags": rs[0]["flags"], "sfm_runs": [r["scene"] for r in rs], "psnr": p,
                    "mean_psnr": statistics.mean(p), "worst_psnr": min(p), "num_gaussians": g,
                    "peak_rss_mb": m, "seconds": t})
    print(f"{label:14} {' / '.join(f'{x:.2f}' for x in p):24} {statistics.mean(p):6.2f} {min(p):6.2f} "
          f"{min(g) // 1000:5d}k-{max(g) // 1000:4d}k {min(m):4.0f}-{max(m):4.0f} {min(t):5.0f}-{max(t):5.0f}")
json.dump({"benchmark": "pretrain_ablation", "scene": "fern",
           "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "machine": platform.processor() or platform.machine(), "summary": summary, "results": rows},
          open(sys.argv[2], "w"), indent=2)
print(f"wrote {sys.argv[2]}")
PY
  exit 0
fi

for scene in "${scenes[@]}"; do
  prepare "$scene"
  run "$scene" quick --quick
  if [[ "$scene" == "fern" ]]; then
    # A whole training step at 504x378 with about 6k Gaussians, the size of
    # OpenSplat's default run on fern (median 0.34 s/step on this machine).
    run "$scene" step6k --quick --steps 600 --max-gaussians 6000 --num-downscales 0 --no-renders
  fi
  if [[ "${FULL:-0}" == "1" && "$scene" == "fern" ]]; then
    run "$scene" full --checkpoint-every 5000
  fi
done

python3 - "$results" "$out" <<'PY'
import json, platform, sys, time
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
print(f"{'scene':10} {'run':6} {'steps':>6} {'sec':>8} {'steps/s':>8} {'s/step*':>8} {'RSS MB':>8} {'#G':>8} {'PSNR':>7} {'SSIM':>7}")
for r in rows:
    print(f"{r['scene']:10} {r['run']:6} {r['steps']:6d} {r['seconds']:8.1f} {r['steps_per_s']:8.2f} "
          f"{r['median_step_s_second_half'] or 0:8.3f} "
          f"{r['peak_rss_mb']:8.0f} {r['num_gaussians']:8d} {r['held_out_psnr']:7.2f} {r['held_out_ssim']:7.4f}")
print("* median seconds per step over the second half of the run")
json.dump({"benchmark": "pretrain", "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "machine": platform.processor() or platform.machine(), "results": rows},
          open(sys.argv[2], "w"), indent=2)
print(f"wrote {sys.argv[2]}")
PY
