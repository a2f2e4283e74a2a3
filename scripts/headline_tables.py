#!/usr/bin/env python3
"""Prints the success table of a committed run under one protocol, in the form README and
docs/ use for their marked tables (tests/it/docs.rs checks those against summary.json):

    scripts/headline_tables.py results/ycb_dexycb bimangrasp [--paper]

--paper adds the BimanGrasp paper's columns (and its diffusion row when the run has none).
"""
import json
import sys

PAPER = {
    "baseline": [41.02, 54.03, 71.42],
    "uni2bim": [32.87, 45.26, 56.69],
    "left": [23.38, 41.48, 68.42],
    "right": [21.85, 41.95, 68.48],
    "diffusion": [42.39, 54.06, 69.87],
}
LABELS = {
    "baseline": "Both Hands",
    "sep": "Both Hands + contact separation",
    "gravity": "Both Hands + gravity support + vertical stability",
    "all": "Both Hands + all new terms",
    "stability": "Both Hands + vertical stability",
    "wrench_qp": "Both Hands + force-closure QP, BODex's",
    "uni2bim": "Uni2Bim",
    "left": "Left Hand Only",
    "right": "Right Hand Only",
    "diffusion": "Both Hands (Diffusion)",
}
ORDER = ["baseline", "sep", "gravity", "all", "stability", "wrench_qp", "uni2bim", "left", "right", "diffusion"]


def cell(rate):
    lo, hi = rate["ci95_pct"]
    return f"{100 * rate['count'] / rate['total']:.1f} [{lo:.1f}, {hi:.1f}]"


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    paper = "--paper" in sys.argv
    if len(args) != 2:
        sys.exit(__doc__)
    folder, protocol = args
    s = json.load(open(f"{folder}/summary.json"))
    found = [s] + s.get("protocols", [])
    summary = next((x for x in found if x.get("protocol") == protocol), None)
    if summary is None:
        sys.exit(f"{folder} has no tables under {protocol} (it has {[x.get('protocol') for x in found]})")
    dens = [int(d) for d in summary["densities"]]
    variants = {v["key"]: v for v in summary["variants"]}
    kind = "headline" if paper or folder.endswith("embedded") else "checked"
    print(f"<!-- {kind}: {folder} {protocol} -->")
    head = ["method (our variant)"]
    if paper:
        head += [f"paper ρ = {d}" for d in dens]
    head += [f"ours ρ = {d}" for d in dens]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for key in ORDER + [k for k in variants if k not in ORDER]:
        if key not in variants:
            continue
        v = variants[key]
        row = [f"{LABELS.get(key, v['label'])} (`{key}`)"]
        if paper:
            row += [f"{p:.2f}" for p in PAPER[key]] if key in PAPER else ["—"] * len(dens)
        row += [cell(r) for r in v["success"]]
        print("| " + " | ".join(row) + " |")
    if paper and "diffusion" not in variants:
        print("| Both Hands (Diffusion) | " + " | ".join(f"{p:.2f}" for p in PAPER["diffusion"]) + " | " + " | ".join(["—"] * len(dens)) + " |")


if __name__ == "__main__":
    main()
