#!/usr/bin/env python3
"""What a hold test's object does over time, from `pipeline validate --motion` output.

    pipeline validate --grasps RUN/baseline --protocol P --motion --out OUT [object options]
    scripts/hold_motion.py OUT

Reads OUT/validation.json (the config), OUT/<object>/tests.csv (the outcomes) and
OUT/<object>/motion.csv (the object every 10 steps of every hold), and prints:

1. creep: the object's speed and angular speed one second into the holds that pass
   (10th / 50th / 90th percentile);
2. a shorter hold: the grasp x density outcomes if every hold were judged at 0.5, 1 or
   1.5 s by the same criteria (the last sample at or before that time), against the full
   hold, and how much less hold time that would simulate;
3. an early pass by extrapolated creep: a hold passes at the first sample from 0.4 s on
   where displacement + k * speed * time left stays under the displacement limit, the same
   for rotation, and a hand touches (speed: the largest of the last 10 samples); for k = 2
   and 5, the holds it would pass that fail at the end, and the hold time it would save.
   Protocols without pose limits (bimangrasp) are tried with the 5 cm / 15 degree limits.

    scripts/hold_motion.py OUT... --svg FILE

also draws, per folder, the object's displacement through the holds: the 10th, 50th and
90th percentile over the holds that pass, and every hold that is still within the limits
at 1 s but fails by the end (at most 60 of them, the first in file order), against the
displacement limit.

Only the standard library; the validation must be run without --fail-fast (every test to
its end), else the comparison would be biased, and the script refuses.
"""
import csv
import json
import os
import sys
from collections import defaultdict

LOST_WITHOUT_LIMITS = 1.0  # m, as the validator's `LOST_WITHOUT_LIMITS`


def load(out):
    config = json.load(open(os.path.join(out, "validation.json")))
    if config["criteria"].get("stop_at_first_failure"):
        sys.exit(f"{out} was validated with --fail-fast: run it again without (every test to its end)")
    holds = []  # (object, grasp, density, test, passed, seconds, samples)
    objects = sorted(d for d in os.listdir(out) if os.path.isfile(os.path.join(out, d, "tests.csv")))
    if not objects:
        sys.exit(f"no <object>/tests.csv under {out}: is it a `pipeline validate` output folder?")
    for obj in objects:
        motion_path = os.path.join(out, obj, "motion.csv")
        if not os.path.isfile(motion_path):
            sys.exit(f"{motion_path} is missing: validate with --motion")
        samples = defaultdict(list)
        with open(motion_path, newline="") as f:
            for r in csv.DictReader(f):
                samples[(r["grasp"], r["density"], r["test"])].append(
                    (float(r["seconds"]), float(r["displacement_m"]), float(r["rotation_deg"]), float(r["speed_m_s"]), float(r["angular_speed_deg_s"]), int(r["contacts"]))
                )
        with open(os.path.join(out, obj, "tests.csv"), newline="") as f:
            for r in csv.DictReader(f):
                if r["test"] == "-":  # gated: never simulated
                    continue
                key = (r["grasp"], r["density"], r["test"])
                holds.append((obj, r["grasp"], r["density"], r["test"], r["passed"] == "true", float(r["seconds"]), samples[key]))
    return config, holds


def quantiles(values, ps=(0.1, 0.5, 0.9)):
    v = sorted(values)
    return [v[int(p * (len(v) - 1))] for p in ps] if v else [float("nan")] * len(ps)


def main():
    args = sys.argv[1:]
    svg = None
    if "--svg" in args:
        i = args.index("--svg")
        if i + 1 >= len(args):
            sys.exit("--svg needs a file name")
        svg = args[i + 1]
        del args[i : i + 2]
    if not args:
        sys.exit(__doc__)
    panels = []
    for out in args:
        config, holds = load(out)
        report(out, config, holds)
        panels.append((out, config, holds))
    if svg:
        with open(svg, "w") as f:
            f.write(draw(panels))
        print(f"wrote {svg}")


def passes_at(config, sample):
    """Whether the pass criteria hold at this sample (as at the end of a hold)."""
    crit = config["criteria"]
    _, d, r, _, _, c = sample
    within = (d < crit["max_displacement"] and r < crit["max_rotation_deg"]) if crit["pose_limits"] else d < LOST_WITHOUT_LIMITS
    return within and (c > 0 or not crit["require_contact"])


def draw(panels):
    """An SVG with one panel per folder: displacement (mm) against time in the hold (s)."""
    w, h, left, top, bottom = 500, 300, 56, 34, 44
    plot_w, plot_h = w - left - 16, h - top - bottom
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w * len(panels)}" height="{h}" font-family="sans-serif" font-size="11">',
             f'<rect width="{w * len(panels)}" height="{h}" fill="white"/>']
    for k, (out, config, holds) in enumerate(panels):
        x0 = k * w + left
        hold = config["stages"]["hold_seconds"]
        limit_mm = config["criteria"]["max_displacement"] * 1e3
        y_max = 1.2 * limit_mm
        X = lambda t: x0 + plot_w * t / hold
        Y = lambda mm: top + plot_h * (1 - min(mm, y_max) / y_max)
        passing = [hd for hd in holds if hd[4] and hd[6]]
        late = [hd for hd in holds if not hd[4] and hd[5] > 1.0 and any(abs(s[0] - 1.0) < 1e-6 and passes_at(config, s) for s in hd[6])]
        # Percentile curves over the passing holds, at each sample time they share.
        times = sorted({s[0] for hd in passing for s in hd[6]})
        by_time = defaultdict(list)
        for hd in passing:
            for s in hd[6]:
                by_time[s[0]].append(s[1] * 1e3)
        curves = {p: [(t, quantiles(by_time[t], (p,))[0]) for t in times] for p in (0.1, 0.5, 0.9)}
        line = lambda pts: " ".join(f"{X(t):.1f},{Y(v):.1f}" for t, v in pts)
        parts.append(f'<text x="{x0}" y="16" font-size="12" font-weight="bold">{config["protocol"]}: {len(passing)} holds pass; {len(late)} that met the criteria at 1 s fail by {hold:g} s</text>')
        # Axes, grid and the limit.
        for mm in range(0, int(y_max) + 1, 10):
            parts.append(f'<line x1="{x0}" y1="{Y(mm):.1f}" x2="{x0 + plot_w}" y2="{Y(mm):.1f}" stroke="#eee"/>')
            parts.append(f'<text x="{x0 - 6}" y="{Y(mm) + 4:.1f}" text-anchor="end">{mm}</text>')
        for i in range(0, int(hold / 0.5) + 1):
            t = 0.5 * i
            parts.append(f'<text x="{X(t):.1f}" y="{top + plot_h + 16}" text-anchor="middle">{t:g}</text>')
        parts.append(f'<rect x="{x0}" y="{top}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#888"/>')
        parts.append(f'<text x="{x0 + plot_w / 2}" y="{h - 8}" text-anchor="middle">time into the hold (s)</text>')
        parts.append(f'<text transform="translate({x0 - 40},{top + plot_h / 2}) rotate(-90)" text-anchor="middle">object displacement (mm)</text>')
        if config["criteria"]["pose_limits"]:
            parts.append(f'<line x1="{x0}" y1="{Y(limit_mm):.1f}" x2="{x0 + plot_w}" y2="{Y(limit_mm):.1f}" stroke="#444" stroke-dasharray="5,3"/>')
            parts.append(f'<text x="{x0 + plot_w - 4}" y="{Y(limit_mm) - 4:.1f}" text-anchor="end">limit {limit_mm:g} mm</text>')
        for hd in late[:60]:
            parts.append(f'<polyline points="{line([(s[0], s[1] * 1e3) for s in hd[6]])}" fill="none" stroke="#d62728" stroke-opacity="0.45" stroke-width="1"/>')
        band = curves[0.1] + list(reversed(curves[0.9]))
        if band:
            parts.append(f'<polygon points="{line(band)}" fill="#2ca02c" fill-opacity="0.25" stroke="none"/>')
            parts.append(f'<polyline points="{line(curves[0.5])}" fill="none" stroke="#1a7f1a" stroke-width="2"/>')
        legend_y = top + 14
        parts.append(f'<rect x="{x0 + 4}" y="{legend_y - 12}" width="250" height="32" fill="white" fill-opacity="0.85" stroke="#ccc"/>')
        parts.append(f'<rect x="{x0 + 8}" y="{legend_y - 9}" width="14" height="9" fill="#2ca02c" fill-opacity="0.25"/><text x="{x0 + 26}" y="{legend_y}">holds that pass: 10th-90th percentile, median</text>')
        parts.append(f'<line x1="{x0 + 8}" y1="{legend_y + 11}" x2="{x0 + 22}" y2="{legend_y + 11}" stroke="#d62728"/><text x="{x0 + 26}" y="{legend_y + 15}">met the criteria at 1 s, failed by the end ({min(len(late), 60)} drawn)</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def report(out, config, holds):
    crit, hold = config["criteria"], config["stages"]["hold_seconds"]
    max_d, max_r = crit["max_displacement"], crit["max_rotation_deg"]
    need_contact = crit["require_contact"]
    print(f"{out}: protocol {config['protocol']}, {len(holds)} simulated holds of {hold} s, {sum(h[4] for h in holds)} passed")

    at_one = [s for h in holds if h[4] for s in h[6] if abs(s[0] - 1.0) < 1e-6]
    v = quantiles([s[3] * 1e3 for s in at_one])
    w = quantiles([s[4] for s in at_one])
    print(f"creep at 1 s in the {len(at_one)} passing holds sampled there: speed {v[0]:.2f} / {v[1]:.2f} / {v[2]:.2f} mm/s, "
          f"angular {w[0]:.2f} / {w[1]:.2f} / {w[2]:.2f} deg/s (10th / 50th / 90th percentile)")

    def passes(s):
        return passes_at(config, s)

    total = sum(h[5] for h in holds)
    full = defaultdict(lambda: True)
    for h in holds:
        full[h[:3]] &= h[4]
    for t_end in (0.5, 1.0, 1.5):
        short, simulated = defaultdict(lambda: True), 0.0
        for h in holds:
            before = [s for s in h[6] if s[0] <= t_end + 1e-9]
            if h[5] < t_end - 1e-9 or not before:  # lost or unstable before t_end
                short[h[:3]] &= False
                simulated += h[5]
            else:
                short[h[:3]] &= passes(before[-1])
                simulated += before[-1][0]
        up = sum(1 for k in full if short[k] and not full[k])
        down = sum(1 for k in full if full[k] and not short[k])
        print(f"hold judged at {t_end:.1f} s: {up + down} of {len(full)} grasp x density outcomes change ({up} to held, {down} to failed); "
              f"held {sum(full.values())} -> {sum(short.values())}; {total / simulated:.2f}x less hold time")

    for k in (2.0, 5.0):
        stops, wrong, saved = 0, 0, 0.0
        for h in holds:
            s = h[6]
            for i, (t, d, r, _, _, c) in enumerate(s):
                if t < 0.4 - 1e-9 or i < 9:
                    continue
                vmax = max(x[3] for x in s[i - 9 : i + 1])
                wmax = max(x[4] for x in s[i - 9 : i + 1])
                left = hold - t
                if d + k * vmax * left < max_d and r + k * wmax * left < max_r and (c > 0 or not need_contact):
                    stops += 1
                    saved += h[5] - t
                    wrong += not h[4]
                    break
        print(f"early pass by extrapolated creep, k = {k:g}: {stops} holds passed early, {wrong} of them fail at the end; "
              f"{100 * saved / total:.0f} % of the hold time saved")


if __name__ == "__main__":
    main()
