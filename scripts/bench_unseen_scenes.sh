#!/usr/bin/env bash
# Unseen phrasings on carf_synth scenes (docs/refer.md, "Unseen text"): on each
# of SCENES (made once by synth_scene.sh, shared with ablation.sh under WORK),
# every phrasing is held out once — HOLD_EVERY interleaved sets, each trained
# without it by the lift and scored as unseen text by carf_eval
# (bench_unseen.sh) — answered as the object it refers to (the default) and by
# the words alone (--unseen-text words). Prints a table and writes
# docs/bench/unseen_scenes.json.
#
#   WORK=/tmp/carf_ablation SCENES="11 12 13 14 15" scripts/bench_unseen_scenes.sh [BUILD_DIR]
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bin="$build/bin"
work="${WORK:-/tmp/carf_ablation}"
scenes="${SCENES:-11 12 13 14 15}"
every="${HOLD_EVERY:-4}"
out="${OUT:-$root/docs/bench/unseen_scenes.json}"
# shellcheck source=synth_scene.sh
source "$root/scripts/synth_scene.sh"
require_exes bench_unseen_scenes.sh "$bin" carf_synth carf_sfm carf_mine_pairs carf_import_masks carf_pretrain carf_train carf_eval
mkdir -p "$work/unseen"
for scene in $scenes; do
  prepare_synth_scene "$bin" "$scene" "$work/data$scene" "$work/ws$scene" "$SYNTH_BENCH_ARGS" "$SYNTH_BENCH_PRETRAIN_ARGS"
  for ((offset = 0; offset < every; ++offset)); do
    WS="$work/ws$scene" GT="$work/data$scene/ground_truth" SEEDS="" HOLD_EVERY="$every" HOLD_OFFSET="$offset" \
      OUT="$work/unseen/scene${scene}_$offset.json" bash "$root/scripts/bench_unseen.sh" "$build" > /dev/null
  done
done
python3 - "$out" "$work/unseen" "$every" $scenes <<'PY'
import json, sys
out, folder, every, scenes = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
rules = {"lift": "the object it refers to", "lift_words": "the words alone"}
doc = {"hold_every": every, "scenes": {}, "rules": rules}
print(f"{'scene':>6} {'phrasings':>9} " + " ".join(f"{r:>14}" for r in rules) + "   (unseen mIoU; share found)")
total = {r: [] for r in rules}
for s in scenes:
    per = {r: [] for r in rules}
    for o in range(every):
        d = json.load(open(f"{folder}/scene{s}_{o}.json"))
        for r in rules:
            per[r] += [(q, v["text"], v["object"], v["miou"]) for q, v in d["runs"][r]["unseen_per_query"].items()]
    doc["scenes"][s] = {r: {"miou": sum(x[3] for x in per[r]) / len(per[r]),
                            "found": sum(x[3] > 0.5 for x in per[r]) / len(per[r]),
                            "per_query": {x[0]: {"text": x[1], "object": x[2], "miou": x[3]} for x in per[r]}} for r in rules}
    for r in rules: total[r] += per[r]
    print(f"{s:>6} {len(per['lift']):>9} " + " ".join(f"{doc['scenes'][s][r]['miou']:>7.3f} {doc['scenes'][s][r]['found']:>5.2f} " for r in rules))
doc["all"] = {r: {"phrasings": len(total[r]), "miou": sum(x[3] for x in total[r]) / len(total[r]),
                  "found": sum(x[3] > 0.5 for x in total[r]) / len(total[r])} for r in rules}
print(f"{'all':>6} {len(total['lift']):>9} " + " ".join(f"{doc['all'][r]['miou']:>7.3f} {doc['all'][r]['found']:>5.2f} " for r in rules))
json.dump(doc, open(out, "w"), indent=1)
print("wrote", out)
PY
