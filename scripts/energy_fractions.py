#!/usr/bin/env python3
"""Fractions of the grasps of a `pipeline optimize` run meeting energy thresholds.

    python3 scripts/energy_fractions.py runs/optimize

Prints, over all objects of the run: E_dis < 0.02 m and E_pen < 0.005 m (hands touching,
little penetration), the strict estimate of summary.csv (E_dis < 0.01, E_pen < 0.001,
E_fc < 0.5) and E_bimpen < 0.001 (hands not inside each other).
"""
import glob
import json
import os
import sys

run = sys.argv[1] if len(sys.argv) > 1 else "runs/optimize"
grasps = []
for path in sorted(glob.glob(os.path.join(run, "*", "grasps.json"))):
    with open(path) as f:
        grasps += [g["energy"] for g in json.load(f)["grasps"]]
if not grasps:
    sys.exit(f"energy_fractions: no */grasps.json under {run}")


def share(test):
    return 100.0 * sum(1 for e in grasps if test(e)) / len(grasps)


print(f"{run}: {len(grasps)} grasps")
print(f"  touching (E_dis < 0.02, E_pen < 0.005): {share(lambda e: e['dis'] < 0.02 and e['pen'] < 0.005):.0f}%")
print(f"  strict estimate (E_dis < 0.01, E_pen < 0.001, E_fc < 0.5): {share(lambda e: e['dis'] < 0.01 and e['pen'] < 0.001 and e['fc'] < 0.5):.0f}%")
print(f"  hands apart (E_bimpen < 0.001): {share(lambda e: e['bimpen'] < 0.001):.0f}%")
