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
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    config, holds = load(sys.argv[1])
    crit, hold = config["criteria"], config["stages"]["hold_seconds"]
    limits = crit["pose_limits"]
    max_d, max_r = crit["max_displacement"], crit["max_rotation_deg"]
    need_contact = crit["require_contact"]
    print(f"{sys.argv[1]}: protocol {config['protocol']}, {len(holds)} simulated holds of {hold} s, {sum(h[4] for h in holds)} passed")

    at_one = [s for h in holds if h[4] for s in h[6] if abs(s[0] - 1.0) < 1e-6]
    v = quantiles([s[3] * 1e3 for s in at_one])
    w = quantiles([s[4] for s in at_one])
    print(f"creep at 1 s in the {len(at_one)} passing holds sampled there: speed {v[0]:.2f} / {v[1]:.2f} / {v[2]:.2f} mm/s, "
          f"angular {w[0]:.2f} / {w[1]:.2f} / {w[2]:.2f} deg/s (10th / 50th / 90th percentile)")

    def passes(s):
        _, d, r, _, _, c = s
        within = (d < max_d and r < max_r) if limits else d < LOST_WITHOUT_LIMITS
        return within and (c > 0 or not need_contact)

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
