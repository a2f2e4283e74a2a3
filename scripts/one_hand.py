#!/usr/bin/env python3
"""What one hand holds in a validated run: success by the grasp's force-closure energy
and by object, with each object's thinnest extent.

    python3 scripts/one_hand.py RUN [--objects DIR] [--variants left,right] [--protocol P]

RUN is a `pipeline run --validate` folder; DIR holds the run's meshes (`<object>.stl` or
`.obj`), read only for the extents (skipped without it). The objects are sized as the
run's `run.json` says (`normalized`: the largest distance from the bounding box's centre
scaled to scale/1.03 m, as BimanGrasp; the program's own centre may differ slightly, so
the extents are approximate). The protocol is the run's first unless given.
"""
import argparse
import json
import math
import os
import struct
import sys
from collections import defaultdict

FC_BINS = [(0.0, 0.1), (0.1, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, math.inf)]


def read_vertices(path):
    data = open(path, "rb").read()
    if path.endswith(".obj"):
        return [tuple(map(float, l.split()[1:4])) for l in data.decode(errors="replace").splitlines() if l.startswith("v ")]
    if data[:5] == b"solid" and b"facet" in data[:400]:
        return [tuple(map(float, l.split()[1:4])) for l in data.decode(errors="replace").splitlines() if l.strip().startswith("vertex")]
    n = struct.unpack("<I", data[80:84])[0]
    out = []
    for i in range(n):
        f = struct.unpack("<12f", data[84 + 50 * i : 84 + 50 * i + 48])
        out += [f[3:6], f[6:9], f[9:12]]
    return out


def thinnest_extent(path, scaling, scale):
    v = read_vertices(path)
    lo = [min(p[k] for p in v) for k in range(3)]
    hi = [max(p[k] for p in v) for k in range(3)]
    s = 1.0
    if scaling == "normalized":
        c = [(a + b) / 2 for a, b in zip(lo, hi)]
        s = scale / 1.03 / max(math.dist(p, c) for p in v)
    elif scaling == "factor":
        s = scale
    return min(b - a for a, b in zip(lo, hi)) * s


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--objects")
    ap.add_argument("--variants", default="left,right")
    ap.add_argument("--protocol")
    a = ap.parse_args()
    spec = json.load(open(os.path.join(a.run, "run.json")))
    protocols = [spec["validation"]["protocol"]] + [v["protocol"] for v in spec.get("more_validations", [])]
    protocol = a.protocol or protocols[0]
    if protocol not in protocols:
        sys.exit(f"{a.run} was not validated under {protocol} (its protocols: {', '.join(protocols)})")
    suffix = "" if protocol == protocols[0] else "." + protocol
    rhos = spec["densities"]
    # run.json writes the sizing as "Metric" or {"Normalized": {"scale": s}} / {"Factor": ...}.
    sizing = spec.get("scaling", "Metric")
    scaling, scale = (sizing.lower(), 1.0) if isinstance(sizing, str) else (next(iter(sizing)).lower(), next(iter(sizing.values()))["scale"])
    rows, per_object, masses = [], defaultdict(lambda: [0, 0]), {}
    for variant in a.variants.split(","):
        folder = os.path.join(a.run, variant)
        if not os.path.isdir(folder):
            sys.exit(f"{a.run} has no variant {variant}")
        for obj in sorted(os.listdir(folder)):
            vpath = os.path.join(folder, obj, f"validation{suffix}.json")
            gpath = os.path.join(folder, obj, "grasps.json")
            if not (os.path.isfile(vpath) and os.path.isfile(gpath)):
                continue
            v, g = json.load(open(vpath)), json.load(open(gpath))
            masses[obj] = v.get("masses", [None])[-1]
            for val, grasp in zip(v["grasps"], g["grasps"]):
                held = [(not val["gated"]) and d["success"] for d in val["densities"]]
                rows.append((grasp["energy"]["fc"], held))
                per_object[obj][0] += held[-1]
                per_object[obj][1] += 1
    if not rows:
        sys.exit(f"no validated grasps of {a.variants} in {a.run}")
    print(f"# One hand in {a.run} ({a.variants}, {protocol}, {len(rows)} grasps)\n")
    print("| E_fc at the grasp | grasps | " + " | ".join(f"held at ρ = {r:g}" for r in rhos) + " |")
    print("|---|---|" + "---|" * len(rhos))
    for lo, hi in FC_BINS:
        r = [h for fc, h in rows if lo <= fc < hi]
        if not r:
            continue
        cells = " | ".join(f"{100 * sum(x[k] for x in r) / len(r):.1f} %" for k in range(len(rhos)))
        name = f"≥ {lo:g}" if hi == math.inf else f"{lo:g} – {hi:g}"
        print(f"| {name} | {len(r)} | {cells} |")
    totals = " / ".join(str(sum(h[k] for _, h in rows)) for k in range(len(rhos)))
    print(f"\nheld at ρ = {' / '.join(f'{r:g}' for r in rhos)}: {totals} of {len(rows)}")
    print(f"\n| object | thinnest extent | mass at ρ = {rhos[-1]:g} | held at ρ = {rhos[-1]:g} |")
    print("|---|---|---|---|")
    for obj, (held, n) in sorted(per_object.items()):
        ext = "–"
        if a.objects:
            for ending in (".stl", ".obj"):
                p = os.path.join(a.objects, obj + ending)
                if os.path.isfile(p):
                    ext = f"{100 * thinnest_extent(p, scaling, scale):.1f} cm"
                    break
        mass = "–" if masses.get(obj) is None else f"{masses[obj]:.2f} kg"
        print(f"| {obj} | {ext} | {mass} | {held} / {n} |")


if __name__ == "__main__":
    main()
