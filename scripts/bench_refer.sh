#!/usr/bin/env bash
# Benchmark of the referring field (carf_train / carf_query, docs/refer.md) on
# the sample scene: prints a table and writes docs/bench/refer.json.
#
# First carf_pretrain --quick on a copy of the workspace: the time target's
# yardstick, measured in the same run (machines differ ~2x). Then:
#   0. the vote (carf_train --method lift --lift-revote 0 --lift-pool query:
#      FlashSplat's single vote per query) and the lift with its defaults (the
#      re-vote weighted by each mask's agreement, phrasings of one object
#      pooled): the training-free baselines every table carries; wall time and
#      test-view mIoU;
#   1. the --preset quick field: wall time, peak RSS, steps/s, and its test-view
#      mIoU beside the lift's and the pseudo masks' on the training views (all
#      against the scene's ground truth, carf_eval);
#      the 3D selection of each (--export-ply's Gaussians) scored against the
#      scene's solids (carf_eval, selection_3d: precision, recall, IoU);
#   2. steps/s and peak RSS of the same short run rendering from captured
#      compositing weights and from re-rasterising (--cache-mb 0), side by side.
#
#   scripts/bench_refer.sh [BUILD_DIR]          (default: build)
#   WS=ws_sample STEPS=20 QUICK_ARGS="..." scripts/bench_refer.sh
#
# WS must hold a pretrained sample workspace (scripts/run_sample.sh makes one);
# it is copied, never modified. Targets (2 cores): a quick field within 2x the
# wall time of carf_pretrain --quick, test-view mIoU >= 0.90 and >= the lift's + 0.02.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bin="$build/bin"
src_ws="${WS:-$root/ws_sample}"
gt="$root/sample_data/tabletop/ground_truth"
steps="${STEPS:-20}"
out="${OUT:-$root/docs/bench/refer.json}"
for exe in carf_pretrain carf_train carf_query carf_eval; do
  [[ -x "$bin/$exe" ]] || { echo "bench_refer.sh: $bin/$exe not found; build first" >&2; exit 2; }
done
[[ -f "$src_ws/gaussians/point_cloud.ply" ]] || { echo "bench_refer.sh: $src_ws has no Gaussians; run scripts/run_sample.sh" >&2; exit 2; }
work="$(mktemp -d /tmp/carf_bench_refer.XXXXXX)"
trap 'rm -rf "$work"' EXIT
cp -r "$src_ws" "$work/ws"
rm -rf "$work/ws/field"

run() {  # name args... -> "seconds rss_mb" of one carf_train run
  local name="$1"; shift
  /usr/bin/time -f "%e %M" -o "$work/$name.time" "$bin/carf_train" -w "$work/ws" --force -q "$@" > "$work/$name.out"
  read -r secs kb < "$work/$name.time"
  echo "$secs $((kb / 1024))"
}
rate() {  # the last row's steps_per_s, found by the header's name
  awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) if ($i == "steps_per_s") c = i } END { print $c }' "$work/ws/field/log.csv"
}

miou() { python3 -c "import json; print(round(json.load(open('$1/summary.json'))['field']['miou_queries'], 4))"; }
sel3d() {  # "precision recall iou" of the 3D selection (scene.json), means over queries
  python3 -c "import json; g = json.load(open('$1/summary.json'))['selection_3d']; print(*(round(g[k], 4) for k in ('precision', 'recall', 'iou')))"
}
# The yardstick of the time target, on this machine in this run: carf_pretrain
# --quick into a copy of the workspace (its own Gaussians; the field below
# trains on the source workspace's).
cp -r "$src_ws" "$work/pre"
rm -rf "$work/pre/field"
/usr/bin/time -f "%e %M" -o "$work/pretrain.time" "$bin/carf_pretrain" -w "$work/pre" --quick --force -q > "$work/pretrain.out"
read -r p_secs p_kb < "$work/pretrain.time"
rm -rf "$work/pre"
read -r v_secs v_rss <<< "$(run vote --method lift --lift-revote 0 --lift-pool query)"
"$bin/carf_eval" -w "$work/ws" --ground-truth "$gt" --out "$work/eval_vote" -q > /dev/null
vote_miou="$(miou "$work/eval_vote")"
read -r v_p v_r v_iou <<< "$(sel3d "$work/eval_vote")"
read -r l_secs l_rss <<< "$(run lift --method lift)"
"$bin/carf_eval" -w "$work/ws" --ground-truth "$gt" --out "$work/eval_lift" -q > /dev/null
lift_miou="$(miou "$work/eval_lift")"
read -r l_p l_r l_iou <<< "$(sel3d "$work/eval_lift")"
read -r q_secs q_rss <<< "$(run quick --preset quick ${QUICK_ARGS:-})"
q_rate="$(rate)"
q_steps="$(tail -n 1 "$work/ws/field/log.csv" | cut -d, -f1)"
"$bin/carf_eval" -w "$work/ws" --ground-truth "$gt" --out "$work/eval" -q > "$work/scores.txt"
field_miou="$(python3 -c "import json; print(round(json.load(open('$work/eval/summary.json'))['field']['miou_queries'], 4))")"
read -r q_p q_r q_iou <<< "$(sel3d "$work/eval")"
pseudo_miou="$(python3 -c "import json; print(round(json.load(open('$work/eval/summary.json'))['pseudo_masks']['miou_queries'], 4))")"

read -r c_secs c_rss <<< "$(run cached --preset quick --steps "$steps")"
c_rate="$(rate)"
read -r r_secs r_rss <<< "$(run raster --preset quick --steps "$steps" --cache-mb 0)"
r_rate="$(rate)"
gaussians="$(python3 -c "import json; print(json.load(open('$work/ws/field/config.json'))['num_gaussians'])")"

printf '%-34s %10s %10s %10s %10s\n' run steps seconds "steps/s" "RSS MB"
printf '%-34s %10s %10s %10s %10s\n' "carf_pretrain --quick" "-" "$p_secs" "-" "$((p_kb / 1024))"
printf '%-34s %10s %10s %10s %10s\n' "vote (revote 0, per query)" "-" "$v_secs" "-" "$v_rss"
printf '%-34s %10s %10s %10s %10s\n' "lift (--method lift)" "-" "$l_secs" "-" "$l_rss"
printf '%-34s %10s %10s %10s %10s\n' "quick preset" "$q_steps" "$q_secs" "$q_rate" "$q_rss"
printf '%-34s %10s %10s %10s %10s\n' "captured weights" "$steps" "$c_secs" "$c_rate" "$c_rss"
printf '%-34s %10s %10s %10s %10s\n' "re-rasterising (--cache-mb 0)" "$steps" "$r_secs" "$r_rate" "$r_rss"
profile="$(grep -h "time per step" "$work/quick.out" | sed 's/^ *time per step: //' || true)"
echo "quick preset, time per step: $profile"
ratio="$(python3 -c "print(round($q_secs / $p_secs, 2))")"
echo "quick field / carf_pretrain --quick wall time: $ratio (target <= 2)"
echo "test-view mIoU: vote $vote_miou, lift $lift_miou, quick field $field_miou, pseudo masks $pseudo_miou"
echo "3D selection precision / recall / IoU: vote $v_p / $v_r / $v_iou, lift $l_p / $l_r / $l_iou, quick field $q_p / $q_r / $q_iou"
echo
cat "$work/scores.txt"
python3 - "$out" <<PY
import csv, json, sys
doc = {
  "scene": "sample_data/tabletop", "gaussians": $gaussians, "machine_cores": $(nproc),
  "pretrain_quick": {"seconds": $p_secs, "peak_rss_mb": $((p_kb / 1024))},
  "vote": {"seconds": $v_secs, "peak_rss_mb": $v_rss, "test_miou": $vote_miou,
           "selection_3d": {"precision": $v_p, "recall": $v_r, "iou": $v_iou}, "args": "--method lift --lift-revote 0 --lift-pool query"},
  "lift": {"seconds": $l_secs, "peak_rss_mb": $l_rss, "test_miou": $lift_miou,
           "selection_3d": {"precision": $l_p, "recall": $l_r, "iou": $l_iou}},
  "quick": {"steps": $q_steps, "seconds": $q_secs, "steps_per_s": $q_rate, "peak_rss_mb": $q_rss,
            "args": "${QUICK_ARGS:-}", "step_profile": "$profile", "field_test_miou": $field_miou, "pseudo_train_miou": $pseudo_miou,
            "selection_3d": {"precision": $q_p, "recall": $q_r, "iou": $q_iou}},
  "renders": {"steps": $steps,
              "captured_weights": {"seconds": $c_secs, "steps_per_s": $c_rate, "peak_rss_mb": $c_rss},
              "rerasterising": {"seconds": $r_secs, "steps_per_s": $r_rate, "peak_rss_mb": $r_rss}},
  "quick_over_pretrain": $ratio,
  "targets": {"field_within_2x_pretrain": $ratio <= 2.0, "miou_at_least_0.90": $field_miou >= 0.90, "field_above_lift_plus_0.02": $field_miou >= $lift_miou + 0.02,
              "field_above_vote_plus_0.02": $field_miou >= $vote_miou + 0.02,
              "field_above_pseudo": $field_miou > $pseudo_miou},
  "per_query": {r["query"]: {"object": r["object"], "miou": float(r["miou"]), "views": int(r["views"])}
                for r in csv.DictReader(open("$work/eval/per_query.csv")) if r["miou"]},
}
json.dump(doc, open(sys.argv[1], "w"), indent=2)
print("wrote", sys.argv[1])
PY
