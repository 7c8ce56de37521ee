#!/usr/bin/env python3
"""Writes the ground-truth masks of a carf_synth scene's training views in the folder layout that
carf_import_masks reads (OUT/<query_id>/<image_stem>.png): each query's object mask from
ground_truth/instance_masks/<object>/, every view not in ground_truth/test_views.txt.

Usage: oracle_masks.py SCENE_DIR OUT_DIR   (the masks behind scripts/bench_ceiling.sh)
"""
import os
import shutil
import sys


def main(scene, out):
    gt = os.path.join(scene, "ground_truth")
    with open(os.path.join(gt, "test_views.txt")) as f:
        test = {os.path.splitext(line.strip())[0] for line in f if line.strip()}
    written = 0
    with open(os.path.join(scene, "queries.txt")) as f:
        for line in f:
            if not line.strip() or line.startswith("#"):
                continue
            fields = line.rstrip("\n").split("\t")
            if len(fields) < 3 or not fields[2]:
                sys.exit(f"oracle_masks.py: {scene}/queries.txt: query {fields[0]} names no object")
            qid, obj = fields[0], fields[2]
            src = os.path.join(gt, "instance_masks", obj)
            if not os.path.isdir(src):
                sys.exit(f"oracle_masks.py: {src}: no instance masks for object {obj}")
            os.makedirs(os.path.join(out, qid), exist_ok=True)
            for name in sorted(os.listdir(src)):
                if os.path.splitext(name)[0] in test:
                    continue
                shutil.copy(os.path.join(src, name), os.path.join(out, qid, name))
                written += 1
    print(f"{written} ground-truth masks in {out}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__.strip().splitlines()[-1])
    main(sys.argv[1], sys.argv[2])
