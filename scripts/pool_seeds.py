#!/usr/bin/env python3
"""Pool two runs of the same objects and settings but different seeds: each two-hand
variant against the baseline, per density, with McNemar's exact test on the discordant
pairs of both runs (grasps pair within a run by object and index, so pairs from the two
seeds add up). Reads only the runs' summary.json. No bootstrap over objects here: the two
runs share their objects.

    python3 scripts/pool_seeds.py RUN_A RUN_B [--protocol NAME]
"""
import argparse
import json
import math
import sys


def exact_two_sided(a, n):
    """McNemar's exact p: two-sided binomial test of a of n discordant pairs at 1/2."""
    if n == 0:
        return 1.0
    k = min(a, n - a)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2**n)


def tables(path, protocol):
    s = json.load(open(f"{path}/summary.json"))
    for t in [s] + s.get("protocols", []):
        if protocol is None or t.get("protocol") == protocol:
            return t
    sys.exit(f"pool_seeds: {path} has no tables for protocol {protocol}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs=2)
    ap.add_argument("--protocol", help="the run's first protocol if left out")
    args = ap.parse_args()
    a, b = (tables(r, args.protocol) for r in args.runs)
    if a["densities"] != b["densities"]:
        sys.exit("pool_seeds: the runs have other densities")
    by_key = lambda t: {v["key"]: v for v in t["variants"]}
    va, vb = by_key(a), by_key(b)
    print(f"protocol {a.get('protocol')}; {args.runs[0]} + {args.runs[1]}")
    print("variant | ρ | success (both runs) | baseline | difference, pp | only variant / only baseline | McNemar p")
    for key, v in va.items():
        w = vb.get(key)
        if key == "baseline" or w is None or not v["versus_baseline"] or not w["versus_baseline"]:
            continue
        for k, d in enumerate(a["densities"]):
            ca, cb = v["versus_baseline"][k], w["versus_baseline"][k]
            if ca["mcnemar"] is None or cb["mcnemar"] is None:
                continue
            held = v["success"][k]["count"] + w["success"][k]["count"]
            base = va["baseline"]["success"][k]["count"] + vb["baseline"]["success"][k]["count"]
            n = v["success"][k]["total"] + w["success"][k]["total"]
            only_v = ca["mcnemar"]["only_variant"] + cb["mcnemar"]["only_variant"]
            only_b = ca["mcnemar"]["only_baseline"] + cb["mcnemar"]["only_baseline"]
            print(f"{key} | {d:g} | {100 * held / n:.1f} % ({held}/{n}) | {100 * base / n:.1f} % | {100 * (held - base) / n:+.1f} | {only_v} / {only_b} | {exact_two_sided(only_v, only_v + only_b):.4f}")


if __name__ == "__main__":
    main()
