#!/usr/bin/env python3
"""BimanDexGraspBench's own verdicts beside a run's `force6`, grasp by grasp.

    python3 scripts/bench_agreement.py RUN [--protocol force6]

RUN/benchmark/<variant>.csv holds the benchmark's verdict on each grasp of that variant
(columns object, grasp, bench, bench_delta_pos_m, bench_delta_angle_deg, bench_ho_pene_m,
bench_contact_num), as its own code gave them on the run's `pipeline export --format
dexgraspbench` (docs/validation.md says how they were made; this script only reads them).
Each is joined with RUN/<variant>/<object>/tests.<protocol>.csv at its first density
(`force6` has one object mass at every ρ) and the table printed in Markdown: success in
each, the four cells of agreement, the benchmark's own hand–object penetration at the
grasp pose (mean), the grasps it fails at once for a pregrasp deeper than 1 cm into the
object or the other hand (it marks them with a motion of 100), and the median motion the
benchmark saw in the grasps only ours held. Plain Python, no packages.
"""
import argparse
import csv
import glob
import os
import statistics
import sys

# The benchmark's motion for a grasp it gates at the pregrasp (`return False, 100, 100`).
GATED_MOTION = 100.0


def ours(run, variant, obj, protocol):
    """{grasp: held} at the file's first density."""
    cell = os.path.join(run, variant, obj)
    path = os.path.join(cell, f"tests.{protocol}.csv")
    if not os.path.exists(path):
        path = os.path.join(cell, "tests.csv")
    out, first = {}, None
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            first = r["density"] if first is None else first
            if r["density"] == first:
                out[int(r["grasp"])] = r["grasp_success"] == "true"
    return out


def table(run, protocol):
    files = sorted(glob.glob(os.path.join(run, "benchmark", "*.csv")))
    if not files:
        sys.exit(f"{run}/benchmark/ holds no <variant>.csv of the benchmark's verdicts")
    lines = [
        f"| variant | grasps | benchmark holds | `{protocol}` holds | both | neither | `{protocol}` only | benchmark only | agreement | benchmark penetration at the grasp, mean | gated by the benchmark (pregrasp > 1 cm) | motion the benchmark saw where only `{protocol}` held (median) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for path in files:
        variant = os.path.splitext(os.path.basename(path))[0]
        with open(path, newline="") as f:
            bench = list(csv.DictReader(f))
        cache, rows = {}, []
        for b in bench:
            if b["object"] not in cache:
                cache[b["object"]] = ours(run, variant, b["object"], protocol)
            rows.append((b, cache[b["object"]][int(b["grasp"])]))
        n = len(rows)
        held_b = [b["bench"] == "True" for b, _ in rows]
        both = sum(hb and o for hb, (_, o) in zip(held_b, rows))
        neither = sum(not hb and not o for hb, (_, o) in zip(held_b, rows))
        ours_only = [b for hb, (b, o) in zip(held_b, rows) if o and not hb]
        bench_only = sum(hb and not o for hb, (_, o) in zip(held_b, rows))
        pene = [float(b["bench_ho_pene_m"]) for b, _ in rows]
        gated = sum(float(b["bench_delta_pos_m"]) >= GATED_MOTION for b, _ in rows)
        moved = [(float(b["bench_delta_pos_m"]), float(b["bench_delta_angle_deg"])) for b in ours_only if float(b["bench_delta_pos_m"]) < GATED_MOTION]
        motion = f"{100 * statistics.median(m[0] for m in moved):.1f} cm, {statistics.median(m[1] for m in moved):.0f}°" if moved else "–"
        pct = lambda k: f"{k} ({100 * k / n:.1f} %)"
        lines.append(
            f"| `{variant}` | {n} | {pct(sum(held_b))} | {pct(both + len(ours_only))} | {both} | {neither} | {len(ours_only)} | {bench_only} "
            f"| {pct(both + neither)} | {1000 * statistics.mean(pene):.2f} mm | {pct(gated)} | {motion} |"
        )
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--protocol", default="force6")
    a = ap.parse_args()
    print(table(a.run, a.protocol))


if __name__ == "__main__":
    main()
