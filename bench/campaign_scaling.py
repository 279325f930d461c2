#!/usr/bin/env python3
"""Campaign throughput against threads and lanes (issue 13's scaling plot).

Runs `cayley campaign SCENARIO --samples N --threads T --lanes L` for every T in --threads and
L in --lanes (each configuration --repeat times, the best kept: on a shared machine preemption
only adds time), reads `samples_per_second` from each run's summary.json, prints a Markdown
table with the speed-up against (1 thread, 1 lane) and writes an SVG plot of samples/s against
lanes, one line per thread count.

    cargo build --release
    python3 bench/campaign_scaling.py --svg bench/campaign_scaling.svg

Only the Python standard library is used. Measure on an otherwise idle machine.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile


def run(binary, scenario, samples, threads, lanes):
    """samples/s of one campaign run (summary.json's own wall-time figure)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "out")
        cmd = [binary, "campaign", scenario, "--samples", str(samples),
               "--threads", str(threads), "--lanes", str(lanes), "--out", out]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(os.path.join(out, "summary.json")) as fh:
            summary = json.load(fh)
    rate = summary.get("samples_per_second")
    if not isinstance(rate, (int, float)) or rate <= 0:
        sys.exit(f"no samples_per_second in the summary of {' '.join(cmd)}")
    return float(rate)


def svg_plot(results, threads, lanes, path):
    """samples/s against lanes (log2 axis positions), one polyline per thread count."""
    w, h, left, right, top, bottom = 640, 400, 70, 120, 30, 50
    vmax = max(results.values()) * 1.1
    xs = {l: left + i * (w - left - right) / max(1, len(lanes) - 1) for i, l in enumerate(lanes)}

    def sy(v):
        return top + (h - top - bottom) * (1.0 - v / vmax)

    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"]
    p = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
         f'viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">',
         f'<rect width="{w}" height="{h}" fill="white"/>',
         f'<text x="{w / 2:.1f}" y="18" text-anchor="middle" font-size="14">'
         'Campaign throughput: samples/s against lanes and threads</text>']
    x0, x1, y0, y1 = left, w - right, sy(0), sy(vmax)
    p.append(f'<line x1="{x0}" y1="{y0:.1f}" x2="{x1}" y2="{y0:.1f}" stroke="black"/>')
    p.append(f'<line x1="{x0}" y1="{y0:.1f}" x2="{x0}" y2="{y1:.1f}" stroke="black"/>')
    step = 10 ** max(0, len(str(int(vmax))) - 1)
    while vmax / step > 8:
        step *= 2
    v = 0.0
    while v <= vmax:
        y = sy(v)
        p.append(f'<line x1="{x0 - 4}" y1="{y:.1f}" x2="{x1}" y2="{y:.1f}" stroke="#ddd"/>')
        p.append(f'<text x="{x0 - 8}" y="{y + 4:.1f}" text-anchor="end">{v:g}</text>')
        v += step
    for l in lanes:
        p.append(f'<text x="{xs[l]:.1f}" y="{y0 + 18:.1f}" text-anchor="middle">{l}</text>')
    p.append(f'<text x="{(x0 + x1) / 2:.1f}" y="{h - 10}" text-anchor="middle">lanes</text>')
    p.append(f'<text x="16" y="{(y0 + y1) / 2:.1f}" text-anchor="middle" '
             f'transform="rotate(-90 16 {(y0 + y1) / 2:.1f})">samples/s</text>')
    for i, t in enumerate(threads):
        c = colors[i % len(colors)]
        pts = " ".join(f"{xs[l]:.1f},{sy(results[(t, l)]):.1f}" for l in lanes)
        p.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2"/>')
        for l in lanes:
            p.append(f'<circle cx="{xs[l]:.1f}" cy="{sy(results[(t, l)]):.1f}" r="3" fill="{c}"/>')
        ly = top + 20 + 18 * i
        p.append(f'<line x1="{x1 + 15}" y1="{ly}" x2="{x1 + 35}" y2="{ly}" stroke="{c}" '
                 'stroke-width="2"/>')
        p.append(f'<text x="{x1 + 40}" y="{ly + 4}">{t} thread{"s" if t > 1 else ""}</text>')
    p.append("</svg>")
    with open(path, "w") as fh:
        fh.write("\n".join(p) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--binary", default="target/release/cayley")
    ap.add_argument("--scenario", default="models/scenarios/spacecraft-dispersed.toml")
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--lanes", default="1,4,8")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--svg")
    a = ap.parse_args()
    threads = [int(x) for x in a.threads.split(",")]
    lanes = [int(x) for x in a.lanes.split(",")]
    results = {}
    for t in threads:
        for l in lanes:
            results[(t, l)] = max(run(a.binary, a.scenario, a.samples, t, l)
                                  for _ in range(a.repeat))
    base = results.get((1, 1)) or min(results.values())
    print(f"| threads | lanes | samples/s | ÷ (1 thread, 1 lane) |")
    print("|---:|---:|---:|---:|")
    for t in threads:
        for l in lanes:
            r = results[(t, l)]
            print(f"| {t} | {l} | {r:,.0f} | {r / base:.2f} |".replace(",", " "))
    if a.svg:
        svg_plot(results, threads, lanes, a.svg)
        print(f"(plot written to {a.svg})")


if __name__ == "__main__":
    main()
