#!/usr/bin/env bash
# What the labels allow: the lift and the quick field on each carf_synth scene's pseudo masks, and the
# same on the ground-truth masks of the same training views (scripts/oracle_masks.py), on the same
# Gaussians. Prints a table of test-view mIoU and writes docs/bench/ceiling.json (docs/refer.md, "The
# field on the true masks").
#   scripts/bench_ceiling.sh [BUILD_DIR]            SCENES="11 12 13" WORK=/tmp/carf_ceiling OUT=...
# The scenes are scripts/ablation.sh's (same sizes and pretraining; WORK may be shared with it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${1:-$root/build}/bin"
scenes="${SCENES:-11 12 13}"
work="${WORK:-/tmp/carf_ceiling}"
out="${OUT:-$root/docs/bench/ceiling.json}"
# shellcheck source=synth_scene.sh
source "$root/scripts/synth_scene.sh"
require_exes bench_ceiling.sh "$bin" carf_synth carf_sfm carf_mine_pairs carf_import_masks carf_pretrain carf_train carf_eval
mkdir -p "$work"
rows="$work/ceiling.jsonl"
: > "$rows"
run() {  # masks scene ws gt variant flags...
  local masks="$1" scene="$2" ws="$3" gt="$4" variant="$5"; shift 5
  "$bin/carf_train" --workspace "$ws" --force -q "$@" > "$work/train_${masks}_${scene}_${variant}.log"
  local ev="$work/eval_${masks}_${scene}_${variant}"
  "$bin/carf_eval" --workspace "$ws" --ground-truth "$gt" --out "$ev" --max-pairs 8 -q > /dev/null
  python3 - "$ev/summary.json" "$masks" "$scene" "$variant" >> "$rows" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
sel = s.get("selection_3d", {})
print(json.dumps({"masks": sys.argv[2], "scene": sys.argv[3], "variant": sys.argv[4],
                  "miou": s["field"]["miou_queries"], "pseudo_miou": s["pseudo_masks"]["miou_queries"],
                  "selection_3d": {k: sel[k] for k in ("precision", "recall", "iou") if k in sel}}))
PY
}
for scene in $scenes; do
  data="$work/scene_$scene" ws="$work/ws_$scene" wsg="$work/ws_true_$scene"
  if [[ ! -f "$ws/gaussians/point_cloud.ply" ]]; then
    rm -rf "$wsg"  # new Gaussians: the true-mask copy is rebuilt from them
  fi
  prepare_synth_scene "$bin" "$scene" "$data" "$ws" "$SYNTH_BENCH_ARGS" "$SYNTH_BENCH_PRETRAIN_ARGS"
  if [[ ! -d "$wsg" ]]; then  # the same Gaussians, the true masks in place of the pseudo masks
    cp -r "$ws" "$wsg"
    rm -rf "$wsg/field" "$wsg/eval" "$work/true_masks_$scene"
    python3 "$root/scripts/oracle_masks.py" "$data" "$work/true_masks_$scene" > /dev/null
    "$bin/carf_import_masks" --workspace "$wsg" --queries "$data/queries.txt" --masks "$work/true_masks_$scene" \
      --force -q > /dev/null
  fi
  gt="$data/ground_truth"
  for pair in "pseudo $ws" "true $wsg"; do
    read -r masks w <<< "$pair"
    run "$masks" "$scene" "$w" "$gt" lift --method lift
    run "$masks" "$scene" "$w" "$gt" quick --preset quick
    run "$masks" "$scene" "$w" "$gt" quick_no_view_agreement --preset quick --view-agreement false
  done
done
python3 - "$rows" "$out" "$(nproc)" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
scenes = sorted({r["scene"] for r in rows}, key=int)
get = lambda m, v, s: next(r["miou"] for r in rows if r["masks"] == m and r["variant"] == v and r["scene"] == s)
print(f"{'masks':8} {'variant':26} " + " ".join(f"{'scene ' + s:>9}" for s in scenes) + f" {'mean':>7}")
table = {}
for m in ("pseudo", "true"):
    for v in ("lift", "quick", "quick_no_view_agreement"):
        vals = [get(m, v, s) for s in scenes]
        table[f"{m}/{v}"] = {"per_scene": dict(zip(scenes, vals)), "mean": statistics.mean(vals)}
        print(f"{m:8} {v:26} " + " ".join(f"{x:9.3f}" for x in vals) + f" {statistics.mean(vals):7.3f}")
# The 3D selection (carf_eval's selection_3d: precision / recall of the Gaussians kept, against the
# scene's solids), where the ground truth has geometry.
sel3d = {}
sel_of = lambda m, v, s: next(r.get("selection_3d", {}) for r in rows if r["masks"] == m and r["variant"] == v and r["scene"] == s)
if all(sel_of(m, v, s) for m in ("pseudo", "true") for v in ("lift", "quick") for s in scenes):
    print(f"\n3D selection, precision / recall per scene")
    for m in ("pseudo", "true"):
        for v in ("lift", "quick", "quick_no_view_agreement"):
            per = {s: sel_of(m, v, s) for s in scenes}
            sel3d[f"{m}/{v}"] = per
            print(f"{m:8} {v:26} " + " ".join(f"{per[s]['precision']:.3f}/{per[s]['recall']:.3f}" for s in scenes))
pseudo = {s: next(r["pseudo_miou"] for r in rows if r["masks"] == "pseudo" and r["scene"] == s) for s in scenes}
json.dump({"scenes": scenes, "machine_cores": int(sys.argv[3]), "pseudo_masks_miou": pseudo, "miou": table,
           "selection_3d": sel3d},
          open(sys.argv[2], "w"), indent=1)
print("wrote", sys.argv[2])
PY
