#!/usr/bin/env python3
"""Diversity of a run's grasps, per variant: the BimanGrasp paper's H (the entropy of each
joint's angle histogram over an object's grasps, 100 bins spanning the angles the compared
variants reach on that joint, in nats; mean and std over the 44 joints and the objects) and
the mean distance between two grasps' wrists (both hands, cm) over the pairs of an object's
grasps, averaged over the objects. With n grasps an object's entropy is at most ln n
(2.77 for 16), so H is comparable between rows of one run, not with the paper's 500
grasps per object.

    scripts/diversity.py RUN_DIR VARIANT [VARIANT ...] [--markdown]
"""
import json
import math
import os
import sys


def grasps(run, variant, obj):
    path = os.path.join(run, variant, obj, "grasps.json")
    with open(path) as f:
        return [g["left"] + g["right"] for g in json.load(f)["grasps"]]


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    markdown = "--markdown" in sys.argv
    if len(args) < 2:
        sys.exit(__doc__)
    run, variants = args[0], args[1:]
    with open(os.path.join(run, "run.json")) as f:
        objects = [o["name"] for o in json.load(f)["objects"]]
    joints = [h * 31 + 9 + j for h in range(2) for j in range(22)]
    rows = {}
    for v in variants:
        rows[v] = {"h": [], "d": []}
    for obj in objects:
        data = {}
        for v in variants:
            try:
                data[v] = grasps(run, v, obj)
            except FileNotFoundError:
                pass
        if len(data) < len(variants):
            continue
        for j in joints:
            lo = min(g[j] for gs in data.values() for g in gs)
            hi = max(g[j] for gs in data.values() for g in gs)
            width = (hi - lo) / 100 or 1.0
            for v, gs in data.items():
                counts = {}
                for g in gs:
                    b = min(int((g[j] - lo) / width), 99)
                    counts[b] = counts.get(b, 0) + 1
                n = len(gs)
                rows[v]["h"].append(-sum(c / n * math.log(c / n) for c in counts.values()))
        for v, gs in data.items():
            pairs = [(a, b) for i, a in enumerate(gs) for b in gs[i + 1:]]
            if pairs:
                d = sum(0.5 * (math.dist(a[0:3], b[0:3]) + math.dist(a[31:34], b[31:34])) for a, b in pairs) / len(pairs)
                rows[v]["d"].append(100 * d)
    if markdown:
        print("| variant | H mean | H std | wrist distance (cm) |")
        print("|---|---|---|---|")
    for v in variants:
        h, d = rows[v]["h"], rows[v]["d"]
        if not h:
            print(f"{v}: no objects with grasps of every variant", file=sys.stderr)
            continue
        mean = sum(h) / len(h)
        std = math.sqrt(sum((x - mean) ** 2 for x in h) / len(h))
        dist = sum(d) / len(d)
        if markdown:
            print(f"| `{v}` | {mean:.2f} | {std:.2f} | {dist:.1f} |")
        else:
            print(f"{v}: H mean {mean:.2f}, H std {std:.2f}, mean wrist distance {dist:.1f} cm ({len(d)} objects)")


if __name__ == "__main__":
    main()
