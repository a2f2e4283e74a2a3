#!/usr/bin/env python3
"""The diffusion variant's success against its polish length: one run folder per length
(`<dir>/k<K>/`, each `pipeline run --variants diffusion --polish K`), its summary.json's
diffusion row per density. Prints a markdown table and writes an SVG plot.

    scripts/polish_curve.py CURVE_DIR OUT.svg [TITLE] [--reference RUN_DIR:VARIANT]

--reference draws that run's variant as dashed lines, one per density (e.g. the
optimiser's baseline at its default length).
"""
import json
import os
import sys


def rows(curve):
    out = []
    for name in os.listdir(curve):
        if not name.startswith("k"):
            continue
        path = os.path.join(curve, name, "summary.json")
        if not os.path.isfile(path):
            continue
        with open(path) as f:
            s = json.load(f)
        v = next(v for v in s["variants"] if v["variant"] == "diffusion")
        rates = [100 * r["count"] / r["total"] if r["total"] else 0 for r in v["success"]]
        out.append((int(name[1:]), s["densities"], rates, v["success"]))
    return sorted(out)


def reference(spec):
    run, variant = spec.rsplit(":", 1)
    with open(os.path.join(run, "summary.json")) as f:
        s = json.load(f)
    v = next(v for v in s["variants"] if v["variant"] == variant)
    return (variant, os.path.basename(run.rstrip("/"))), [100 * r["count"] / r["total"] for r in v["success"]]


def svg(data, title, ref=None):
    w, h, l, r, t, b = 560, 320, 60, 130, 36, 46
    ks = [d[0] for d in data]
    xs = {k: l + (w - l - r) * i / max(len(ks) - 1, 1) for i, k in enumerate(ks)}
    y = lambda p: t + (h - t - b) * (1 - p / 100)
    colours = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"]
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
             f'<rect width="{w}" height="{h}" fill="white"/>',
             f'<text x="{l}" y="20" font-size="14">{title}</text>']
    for p in range(0, 101, 20):
        parts.append(f'<line x1="{l}" x2="{w - r}" y1="{y(p):.1f}" y2="{y(p):.1f}" stroke="#ddd"/>')
        parts.append(f'<text x="{l - 8}" y="{y(p) + 4:.1f}" text-anchor="end">{p}</text>')
    for k in ks:
        parts.append(f'<text x="{xs[k]:.1f}" y="{h - b + 18}" text-anchor="middle">{k}</text>')
    parts.append(f'<text x="{(l + w - r) / 2:.0f}" y="{h - 8}" text-anchor="middle">polish iterations K (evenly spaced)</text>')
    parts.append(f'<text x="16" y="{(t + h - b) / 2:.0f}" transform="rotate(-90 16 {(t + h - b) / 2:.0f})" text-anchor="middle">success %</text>')
    densities = data[0][1]
    for j, rho in enumerate(densities):
        c = colours[j % len(colours)]
        pts = " ".join(f"{xs[k]:.1f},{y(rates[j]):.1f}" for k, _, rates, _ in data)
        parts.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2"/>')
        for k, _, rates, _ in data:
            parts.append(f'<circle cx="{xs[k]:.1f}" cy="{y(rates[j]):.1f}" r="3" fill="{c}"/>')
        parts.append(f'<text x="{w - r + 10}" y="{t + 16 * j + 10}" fill="{c}">ρ = {rho:g}</text>')
    if ref:
        label, rates = ref
        for j, p in enumerate(rates):
            c = colours[j % len(colours)]
            parts.append(f'<line x1="{l}" x2="{w - r}" y1="{y(p):.1f}" y2="{y(p):.1f}" stroke="{c}" stroke-dasharray="5,4"/>')
        parts.append(f'<text x="{w - r + 10}" y="{t + 16 * len(densities) + 18}" font-size="11">dashed:</text>')
        for i, line in enumerate(label):
            parts.append(f'<text x="{w - r + 10}" y="{t + 16 * len(densities) + 32 + 14 * i}" font-size="11">{line}</text>')
    parts.append("</svg>")
    return "\n".join(parts) + "\n"


def main():
    argv = sys.argv[1:]
    ref = None
    if "--reference" in argv:
        i = argv.index("--reference")
        ref = reference(argv[i + 1])
        del argv[i:i + 2]
    if len(argv) < 2:
        sys.exit(__doc__)
    data = rows(argv[0])
    if not data:
        sys.exit(f"no k<K>/summary.json in {argv[0]}")
    title = argv[2] if len(argv) > 2 else "diffusion: success against polish length"
    with open(argv[1], "w") as f:
        f.write(svg(data, title, ref))
    print("| K | " + " | ".join(f"ρ = {r:g}" for r in data[0][1]) + " |")
    print("|---|" + "---|" * len(data[0][1]))
    for k, _, rates, raw in data:
        print(f"| {k} | " + " | ".join(f"{p:.1f} ({x['count']}/{x['total']})" for p, x in zip(rates, raw)) + " |")


if __name__ == "__main__":
    main()
