#!/usr/bin/env bash
# Unseen phrasings on the sample scene (docs/eval.md "Unseen phrasings"):
# every HOLD_EVERY-th query of queries.json (file order; default 4, one per
# object on the sample; HOLD_OFFSET=1..HOLD_EVERY-1 shifts which) is held out of training (carf_train
# --hold-out-queries) and scored as unseen text by carf_eval, beside the
# trained queries, for the single vote, the lift and the quick field at each
# of SEEDS (unseen text answered as a phrasing of the object it refers to, the
# default; "_words": of the object whose phrasings it is closest to, the words
# alone; "_own": through the field's own text branch). Prints a table and
# writes docs/bench/unseen.json. SEEDS="" scores the lifts alone; GT is the
# scene's ground truth (a carf_synth scene's DATA/ground_truth).
#
#   scripts/bench_unseen.sh [BUILD_DIR]                 (default: build)
#   WS=ws_sample SEEDS="0 1 2" QUICK_ARGS="..." scripts/bench_unseen.sh
#
# WS must hold a pretrained sample workspace (scripts/run_sample.sh makes
# one); it is copied, never modified.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$root/build}"
bin="$build/bin"
src_ws="${WS:-$root/ws_sample}"
gt="${GT:-$root/sample_data/tabletop/ground_truth}"
every="${HOLD_EVERY:-4}"
offset="${HOLD_OFFSET:-0}"  # 0..HOLD_EVERY-1: which of the interleaved held-out sets
seeds="${SEEDS-0}"
out="${OUT:-$root/docs/bench/unseen.json}"
for exe in carf_train carf_eval; do
  [[ -x "$bin/$exe" ]] || { echo "bench_unseen.sh: $bin/$exe not found; build first" >&2; exit 2; }
done
[[ -f "$src_ws/gaussians/point_cloud.ply" ]] || { echo "bench_unseen.sh: $src_ws has no Gaussians; run scripts/run_sample.sh" >&2; exit 2; }
work="$(mktemp -d /tmp/carf_bench_unseen.XXXXXX)"
trap 'rm -rf "$work"' EXIT
cp -r "$src_ws" "$work/ws"
rm -rf "$work/ws/field" "$work/ws/eval"
python3 -c "
import json
qs = json.load(open('$work/ws/queries.json'))['queries']
print('\n'.join(q['id'] for k, q in enumerate(qs) if (k + 1 + $offset) % $every == 0))" > "$work/held.txt"
[[ -s "$work/held.txt" ]] || { echo "bench_unseen.sh: fewer than $every queries: none to hold out" >&2; exit 2; }

rows=()
score() {  # name seconds [carf_eval args]: evaluate the field now in WS, keep "name seconds trained unseen"
  local name="$1" secs="$2"; shift 2
  "$bin/carf_eval" -w "$work/ws" --ground-truth "$gt" --out "$work/eval_$name" -q "$@" > /dev/null
  cp "$work/eval_$name/summary.json" "$work/$name.json"
  rows+=("$name $secs $(python3 -c "
import json; s = json.load(open('$work/$name.json'))
print(round(s['field']['miou_queries'], 4), round(s['unseen']['miou_queries'], 4))")")
}
train() {  # name args...: train with the held-out list; prints the seconds
  local name="$1"; shift
  /usr/bin/time -f "%e" -o "$work/$name.time" "$bin/carf_train" -w "$work/ws" --force -q --hold-out-queries "$work/held.txt" "$@" > "$work/$name.out"
  cat "$work/$name.time"
}
score vote "$(train vote --method lift --lift-revote 0 --lift-pool query)"
secs="$(train lift --method lift)"
score lift "$secs"                                              # unseen text: the object it refers to
score lift_words "$secs" --unseen-text words                    # the object whose phrasings it is closest to
for seed in $seeds; do
  secs="$(train "quick_seed$seed" --preset quick --seed "$seed" ${QUICK_ARGS:-})"
  score "quick_seed$seed" "$secs"                               # unseen text: the object it refers to
  score "quick_seed${seed}_words" "$secs" --unseen-text words   # by the words alone
  score "quick_seed${seed}_own" "$secs" --unseen-text field     # through the field's own text branch
done

printf '%-20s %9s %14s %14s\n' run seconds "trained mIoU" "unseen mIoU"
for r in "${rows[@]}"; do read -r n s t u <<< "$r"; printf '%-20s %9s %14s %14s\n' "$n" "$s" "$t" "$u"; done
python3 - "$out" "$work" "${rows[@]}" <<PY
import json, sys
out, work, rows = sys.argv[1], sys.argv[2], sys.argv[3:]
doc = {"scene": "$src_ws", "hold_every": $every, "hold_offset": $offset, "held_out": open(work + "/held.txt").read().split(),
       "quick_args": "${QUICK_ARGS:-}", "runs": {}}
for r in rows:
    name, secs, trained, unseen = r.split()
    s = json.load(open(f"{work}/{name}.json"))
    doc["runs"][name] = {"seconds": float(secs), "trained_miou": float(trained), "unseen_miou": float(unseen),
                         "unseen_per_query": {q["id"]: {"text": q["text"], "object": q["object"], "miou": round(q["miou"], 4)}
                                              for q in s["unseen"]["per_query"]}}
json.dump(doc, open(out, "w"), indent=2)
print("wrote", out)
PY
