#!/usr/bin/env python3
"""An independent check of the energy estimate's hold models (docs/estimate.md), written
apart from the Rust code with numpy: the same inputs and fit, judged on held-out runs,
optionally also holding out objects.

    pip install numpy
    python3 scripts/estimate_crosscheck.py --train results/calibration/dexycb_seed1 \
        results/calibration/embedded_seed1 --test results/ycb_dexycb [--object-folds 3]

Reads runs whole or lean (per cell grasps.json and tests*.csv; an object's simulated mass
from any validation*.json of it). With --object-folds K the test run's objects are split
into K folds (sorted names, every K-th), and each fold is predicted by models fitted
without its objects. Prints predicted / simulated success per protocol, variant (and all
variants pooled) and density.
"""
import argparse
import csv
import glob
import json
import math
import os

import numpy as np


def load(run):
    """Rows (protocol, variant, object, energy, density, mass, held) of a run."""
    spec = json.load(open(os.path.join(run, "run.json")))
    protocols = [spec["validation"]["protocol"]] + [m["protocol"] for m in spec.get("more_validations", [])]
    masses = {}
    for path in glob.glob(os.path.join(run, "*", "*", "validation*.json")):
        v = json.load(open(path))
        masses.setdefault(v["object"], dict(zip(v["densities"], v["masses"])))
    rows = []
    for variant in spec["variants"]:
        for o in spec["objects"]:
            cell = os.path.join(run, variant, o["name"])
            if not os.path.exists(os.path.join(cell, "grasps.json")):
                continue
            energy = {g["index"]: g["energy"] for g in json.load(open(os.path.join(cell, "grasps.json")))["grasps"]}
            for k, p in enumerate(protocols):
                tests = os.path.join(cell, "tests.csv" if k == 0 else f"tests.{p}.csv")
                held = {}
                for r in csv.DictReader(open(tests)):
                    held[(int(r["grasp"]), float(r["density"]))] = r["grasp_success"] == "true"
                for (index, density), ok in sorted(held.items()):
                    rows.append((p, variant, o["name"], energy[index], density, masses[o["name"]][density], ok))
    return rows


def features(e, variant, density, mass):
    ln = lambda v, off: math.log(max(v, 0.0) + off)
    return [
        ln(e["dis"], 1e-4), ln(e["fc"], 1e-2), ln(e["pen"], 1e-4), ln(e["spen"], 1e-4), ln(e["bimpen"], 1e-4),
        1.0 if variant in ("left", "right") else 0.0,
        math.log(density / 1000.0), math.log(mass / density * 1000.0),
        ln(e["vew"], 1e-2), e["div"], ln(e["gravity_support"], 1e-2), ln(e["vertical_stability"], 1e-2), ln(e["sep"], 1e-4),
    ]


def fit(x, y, ridge=1.0):
    mean, scale = x.mean(0), x.std(0)
    scale[scale < 1e-12] = 1.0
    z = np.hstack([np.ones((len(x), 1)), (x - mean) / scale])
    b = np.zeros(z.shape[1])
    penalty = np.eye(len(b)) * ridge
    penalty[0, 0] = 0.0
    for _ in range(100):
        p = 1 / (1 + np.exp(-z @ b))
        step = np.linalg.solve((z * np.maximum(p * (1 - p), 1e-12)[:, None]).T @ z + penalty, z.T @ (p - y) + penalty @ b)
        b -= step
        if abs(step).max() < 1e-10:
            break
    return lambda xt: 1 / (1 + np.exp(-np.hstack([np.ones((len(xt), 1)), (xt - mean) / scale]) @ b))


def matrix(rows):
    return np.array([features(r[3], r[1], r[4], r[5]) for r in rows]), np.array([r[6] for r in rows], float)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--test", required=True)
    ap.add_argument("--object-folds", type=int, default=1)
    args = ap.parse_args()
    train = [r for run in args.train for r in load(run)]
    test = load(args.test)
    objects = sorted({r[2] for r in test})
    folds = [objects[i :: args.object_folds] for i in range(args.object_folds)] if args.object_folds > 1 else [[]]
    for protocol in sorted({r[0] for r in test}):
        sums = {}
        for fold in folds:
            x, y = matrix([r for r in train if r[0] == protocol and r[2] not in fold])
            predict = fit(x, y)
            rows = [r for r in test if r[0] == protocol and (not fold or r[2] in fold)]
            for r, p in zip(rows, predict(matrix(rows)[0])):
                for key in ((r[1], r[4]), ("all variants", r[4])):
                    s = sums.setdefault(key, [0.0, 0, 0])
                    s[0] += p
                    s[1] += r[6]
                    s[2] += 1
        densities = sorted({k[1] for k in sums}, reverse=True)
        print(f"{protocol}: predicted / simulated success, % at ρ = {' / '.join(f'{d:g}' for d in densities)}")
        for variant in ["all variants"] + sorted({k[0] for k in sums} - {"all variants"}):
            cells = [f"{100 * sums[(variant, d)][0] / sums[(variant, d)][2]:.1f} / {100 * sums[(variant, d)][1] / sums[(variant, d)][2]:.1f}" for d in densities]
            print(f"  {variant:13s} " + " | ".join(cells))


if __name__ == "__main__":
    main()
