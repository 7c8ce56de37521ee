#!/usr/bin/env bash
# The paper's Table 4 on our synthetic benchmark: the referring field's
# variants over several seeded carf_synth scenes and training seeds, scored by
# carf_eval on each scene's test views; writes docs/bench/ablation.md (a
# Markdown table, mean ± standard deviation over scenes x seeds) and
# docs/bench/ablation.json (every run). A benchmark, not a test.
#
#   scripts/ablation.sh [BUILD_DIR]                      (default: build)
#   SCENES="11 12 13" SEEDS="0 1 2" VARIANTS="lift default no_ema" scripts/ablation.sh
#   APPEND=1 VARIANTS="post lang" SEEDS=0 scripts/ablation.sh   # add runs to the last table (same WORK)
#
# Variants: carf_train flags on top of --preset quick (and --steps $STEPS when given).
#   vote        --method lift --lift-revote 0 --lift-pool query   FlashSplat's single vote (no training, no seed)
#   lift        --method lift                      the default lift (no training, no seed)
#   The paper's losses ($PAPER below: zero features, lambda_con 1, no average, raw words, no guard,
#   every view weighing the same):
#   refersplat  $PAPER --no-cam --views 1 --selection lerf    the ReferSplat setting (the paper's baseline row)
#   gcla        $PAPER --no-cam --views 2 --selection lerf    + GCLA
#   cam         $PAPER --views 1 --selection lerf             + CAM
#   carf        $PAPER --views 2                              both, cosine selection: the paper's CaRF
#   The quick preset and each of its levers taken away:
#   default     (nothing)
#   no_vote_init --init-features zero;  no_pool_votes --pool-votes false;  full_con --lambda-con 1;
#   no_ema --ema 0;  raw_words --text-standardise false;  no_guard --lift-guard false;
#   no_view_agreement --view-agreement false
#   post, lang  --cam-fusion post|lang             the other fusions
#   views1, views3, views4   --views N             1-4 GCLA views
#   lerf        --selection lerf                   the LERF selection
# The scenes are small on purpose (24 views at 240x180, 5 objects, pretraining
# capped at 30k Gaussians) so that a CPU finishes the table in hours, not days;
# SYNTH_ARGS / PRETRAIN_ARGS / TRAIN_ARGS change that.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bin="$build/bin"
scenes="${SCENES:-11 12 13}"
seeds="${SEEDS:-0 1 2}"
variants="${VARIANTS:-vote lift refersplat carf default no_vote_init no_pool_votes full_con no_ema raw_words no_guard no_view_agreement}"
steps="${STEPS:-}"
work="${WORK:-/tmp/carf_ablation}"
out_md="${OUT:-$root/docs/bench/ablation.md}"
out_json="${out_md%.md}.json"
# shellcheck source=synth_scene.sh
source "$root/scripts/synth_scene.sh"
synth_args="${SYNTH_ARGS:-$SYNTH_BENCH_ARGS}"
pretrain_args="${PRETRAIN_ARGS:-$SYNTH_BENCH_PRETRAIN_ARGS}"
train_args="${TRAIN_ARGS:-}"
require_exes ablation.sh "$bin" carf_synth carf_sfm carf_mine_pairs carf_import_masks carf_pretrain carf_train carf_eval
mkdir -p "$work"
results="$work/results.jsonl"
[[ "${APPEND:-0}" == 1 ]] || : > "$results"
elapsed_before=0
[[ "${APPEND:-0}" == 1 && -f "$work/elapsed" ]] && elapsed_before="$(cat "$work/elapsed")"

PAPER="--init-features zero --pool-votes false --lambda-con 1 --ema 0 --text-standardise false --lift-guard false --view-agreement false"
flags_of() {
  case "$1" in
    vote) echo "--method lift --lift-revote 0 --lift-pool query" ;;
    lift) echo "--method lift" ;;
    refersplat) echo "$PAPER --no-cam --views 1 --selection lerf" ;;
    gcla) echo "$PAPER --no-cam --views 2 --selection lerf" ;;
    cam) echo "$PAPER --views 1 --selection lerf" ;;
    carf) echo "$PAPER --views 2" ;;
    default) echo "" ;;
    no_vote_init) echo "--init-features zero" ;;
    no_pool_votes) echo "--pool-votes false" ;;
    full_con) echo "--lambda-con 1" ;;
    no_ema) echo "--ema 0" ;;
    raw_words) echo "--text-standardise false" ;;
    no_guard) echo "--lift-guard false" ;;
    no_view_agreement) echo "--view-agreement false" ;;
    post) echo "--cam-fusion post" ;;
    lang) echo "--cam-fusion lang" ;;
    views1) echo "--views 1" ;;
    views3) echo "--views 3" ;;
    views4) echo "--views 4" ;;
    lerf) echo "--selection lerf" ;;
    *) echo "ablation.sh: unknown variant '$1'" >&2; exit 2 ;;
  esac
}

start=$(date +%s)
for scene in $scenes; do
  data="$work/scene_$scene"
  ws="$work/ws_$scene"
  prepare_synth_scene "$bin" "$scene" "$data" "$ws" "$synth_args" "$pretrain_args"
  for variant in $variants; do
    run_seeds="$seeds"
    training="--seed"
    case "$variant" in vote|lift) run_seeds="${seeds%% *}"; training="" ;; esac  # a lift has no seed
    for seed in $run_seeds; do
      t0=$(date +%s)
      # shellcheck disable=SC2046,SC2086
      "$bin/carf_train" --workspace "$ws" --preset quick ${training:+${steps:+--steps $steps}} ${training:+--seed $seed} --force -q \
        $(flags_of "$variant") $train_args > "$work/train_${scene}_${variant}_${seed}.log"
      t1=$(date +%s)
      eval_dir="$work/eval_${scene}_${variant}_${seed}"
      "$bin/carf_eval" --workspace "$ws" --ground-truth "$data/ground_truth" --out "$eval_dir" --max-pairs 8 -q > /dev/null
      python3 - "$eval_dir/summary.json" "$scene" "$variant" "$seed" "$((t1 - t0))" >> "$results" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(json.dumps({"scene": int(sys.argv[2]), "variant": sys.argv[3], "seed": int(sys.argv[4]),
                  "train_seconds": int(sys.argv[5]), "miou": s["field"]["miou_queries"],
                  "miou_objects": s["field"]["miou_objects"], "by_level": s["field"]["miou_by_level"],
                  "pseudo_miou": s["pseudo_masks"]["miou_queries"], "gv_iou": s["cross_view"]["gv_iou"],
                  "pearson": s["cross_view"]["pearson"],
                  "selection_3d": {k: s.get("selection_3d", {}).get(k) for k in ("precision", "recall", "iou")}}))
PY
      tail -n 1 "$results"
    done
  done
done
elapsed=$(( $(date +%s) - start + elapsed_before ))
echo "$elapsed" > "$work/elapsed"

python3 - "$results" "$out_md" "$out_json" "$elapsed" "$steps" "$synth_args" "$pretrain_args" "$(nproc)" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
out_md, out_json, elapsed, steps, synth, pretrain, cores = sys.argv[2:9]
def ms(v):
    v = [x for x in v if x is not None]
    if not v: return "–"
    return f"{statistics.mean(v):.3f} ± {statistics.stdev(v):.3f}" if len(v) > 1 else f"{v[0]:.3f}"
order, seen = [], set()
for r in rows:
    if r["variant"] not in seen: seen.add(r["variant"]); order.append(r["variant"])
scenes = sorted({r["scene"] for r in rows})
lines = ["# Ablation on synthetic scenes (scripts/ablation.sh)", "",
         f"carf_synth seeds {', '.join(map(str, scenes))} ({synth}); carf_pretrain {pretrain}; "
         f"carf_train --preset quick{' --steps ' + steps if steps else ''} (variants: scripts/ablation.sh); test-view mIoU over queries (carf_eval, logit >= 0) and the 3D selection's precision / recall against the solids (carf_eval selection_3d), "
         f"mean ± standard deviation over scenes x training seeds; {len(rows)} runs in {int(elapsed) / 3600:.2f} h on {cores} cores.", "",
         "| variant | runs | mIoU | mIoU noun | mIoU attribute | mIoU spatial | GV-IoU | Pearson | 3D precision | 3D recall | " +
         " | ".join(f"scene {s}" for s in scenes) + " |",
         "|---" * (10 + len(scenes)) + "|"]
for v in order:
    rs = [r for r in rows if r["variant"] == v]
    lvl = lambda k: ms([r["by_level"].get(k) for r in rs])
    per_scene = [ms([r["miou"] for r in rs if r["scene"] == s]) for s in scenes]
    lines.append(f"| {v} | {len(rs)} | {ms([r['miou'] for r in rs])} | {lvl('noun')} | {lvl('attribute')} | {lvl('spatial')} | "
                 f"{ms([r['gv_iou'] for r in rs])} | {ms([r['pearson'] for r in rs])} | "
                 f"{ms([r.get('selection_3d', {}).get('precision') for r in rs])} | "
                 f"{ms([r.get('selection_3d', {}).get('recall') for r in rs])} | " + " | ".join(per_scene) + " |")
pseudo = ms([r["pseudo_miou"] for r in rows if r["variant"] == order[0]])
lines += ["", f"Pseudo masks on the training views against the same ground truth: {pseudo}."]
mean_of = lambda v: statistics.mean([r["miou"] for r in rows if r["variant"] == v])
if "default" in seen and "lift" in seen:
    lines.append(f"The default against the lift: {mean_of('default') - mean_of('lift'):+.3f} on the mean; against the pseudo "
                 f"masks: {mean_of('default') - statistics.mean([r['pseudo_miou'] for r in rows]):+.3f}.")
lines.append("")
open(out_md, "w").write("\n".join(lines))
json.dump({"runs": rows, "elapsed_s": int(elapsed), "steps": int(steps) if steps else None, "synth_args": synth,
           "pretrain_args": pretrain}, open(out_json, "w"), indent=1)
print("\n".join(lines))
print("wrote", out_md, "and", out_json)
PY
