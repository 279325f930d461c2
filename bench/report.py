#!/usr/bin/env python3
"""Collects the measurements behind BENCHMARKS.md into Markdown tables and an SVG plot.

Inputs (all produced by the commands in BENCHMARKS.md):
  --criterion DIR   criterion's output directory (default: $CARGO_TARGET_DIR/criterion, else
                    target/criterion): groups spacecraft_rhs, wheels_rhs,
                    spacecraft_one_orbit_ode45, generate_model (models/benches) and the
                    kinematics groups of cayley-codegen/benches; cayley_op_counts.json in it.
  --baselines FILE  the JSON written by `bench/baselines/run.py --json FILE`.
  --kin-runtime P   criterion path of the kinematics run time per N, {n} replaced by N
                    (default a_omega_N={n}: examples/kinematics-n4/benches/a_omega.rs);
  --kin-generation P  likewise for the generation time (default kinematics_render_rust/{n}:
                    cayley-codegen/benches/generation.rs).
  --svg FILE        writes the scaling plot (op count, generation time, run time against N).

Only the Python standard library is used.
"""

import argparse
import json
import math
import os
import sys


def estimate(crit, *path):
    """Median point estimate (ns) of a criterion benchmark, or None."""
    f = os.path.join(crit, *path, "new", "estimates.json")
    try:
        with open(f) as fh:
            return json.load(fh)["median"]["point_estimate"]
    except (OSError, KeyError, ValueError):
        return None


def fastest(crit, *path):
    """Fastest criterion sample (ns per iteration), or None: on a shared machine preemption only
    adds time, so this is the cost of the code itself."""
    f = os.path.join(crit, *path, "new", "sample.json")
    try:
        with open(f) as fh:
            d = json.load(fh)
        return min(t / i for t, i in zip(d["times"], d["iters"]))
    except (OSError, KeyError, ValueError):
        return None


def fmt_ns(ns):
    if ns is None:
        return "n/a"
    if ns >= 1e6:
        return f"{ns / 1e6:.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:.2f} µs"
    return f"{ns:.0f} ns" if ns >= 100 else f"{ns:.1f} ns"


def rhs_table(crit, ops, model, base):
    """Median and fastest ns per evaluation; the ratio column compares the fastest samples."""
    g = f"{model}_rhs"
    gen_min = fastest(crit, g, "generated")
    rows = [("generated `rhs` (fast route)", "generated", ops.get("rhs")),
            ("generated `rhs_table2` (faithful Table 2)", "generated_table2", ops.get("rhs_table2")),
            ("generic (runtime N, num-dual AD)", "generic", None),
            ("traditional (hand-written, other state)", "traditional", None)]
    out = ["| implementation | median | fastest | fastest ÷ generated | flops |",
           "|---|---:|---:|---:|---:|"]

    def row(name, med, mn, fl):
        ratio = f"{mn / gen_min:.2f}" if (mn is not None and gen_min) else "n/a"
        out.append(f"| {name} | {fmt_ns(med)} | {fmt_ns(mn)} | {ratio} | "
                   f"{fl if fl is not None else '—'} |")

    for name, key, fl in rows:
        row(name, estimate(crit, g, key), fastest(crit, g, key), fl)
    mb = (base or {}).get("models", {}).get(model)
    if mb:
        v = base["versions"]
        for key, r in mb.get("casadi", {}).items():
            row(f"CasADi {v['casadi']} SX → C ({key})", r["ns_per_eval"], r["min_ns"],
                r["flops"]["flops"])
        cb = mb.get("cayley_bench")
        if cb:
            out.append(f"| generated `rhs`, `cayley bench` run alternately with the C baselines "
                       f"(median of rounds) | {fmt_ns(cb['ns_per_eval']['generated'])} | | | |")
            out.append(f"| generic, `cayley bench` (same rounds) | "
                       f"{fmt_ns(cb['ns_per_eval']['generic'])} | | | |")
        r = mb.get("sympy")
        if r:
            row(f"SymPy {v['sympy']} cse → C + numeric Cholesky", r["ns_per_eval"], r["min_ns"],
                r["flops"]["flops"])
        r = mb.get("numpy_generic")
        if r:
            row(f"numpy {v['numpy']} generic (complex step)", r["ns_per_eval"], r["min_ns"], None)
    return "\n".join(out)


def orbit_table(crit):
    g = "spacecraft_one_orbit_ode45"
    rows = [(k, estimate(crit, g, k, "1e-10"), fastest(crit, g, k, "1e-10"))
            for k in ("traditional", "generated", "generic")]
    trad = rows[0][2]
    out = ["| right-hand side | median | fastest | fastest ÷ traditional |", "|---|---:|---:|---:|"]
    for k, med, mn in rows:
        ratio = f"{mn / trad:.1f}" if (mn and trad) else "n/a"
        out.append(f"| {k} | {fmt_ns(med)} | {fmt_ns(mn)} | {ratio} |")
    return "\n".join(out)


def generation_table(crit, base):
    out = ["| model | tool | generation (model → code) |", "|---|---|---:|"]
    for m in ("spacecraft", "wheels"):
        med, mn = estimate(crit, "generate_model", m), fastest(crit, "generate_model", m)
        out.append(f"| {m} | cayley (release; median, fastest) | {fmt_ns(med)}, {fmt_ns(mn)} |")
        mb = (base or {}).get("models", {}).get(m, {})
        for key, r in mb.get("casadi", {}).items():
            out.append(f"| {m} | CasADi {key} (SX build + AD + codegen; one run) | "
                       f"{r['generation_s'] * 1e3:.0f} ms |")
        r = mb.get("sympy")
        if r:
            out.append(f"| {m} | SymPy (derive + cse + print; one run) | "
                       f"{r['generation_s'] * 1e3:.0f} ms |")
    return "\n".join(out)


def scaling(crit, ops, rt_group, gen_group):
    kin = ops.get("kinematics", {})
    ns = sorted(int(n) for n in kin)
    rows = []
    for n in ns:
        k = kin[str(n)]
        rows.append(dict(n=n, m=n * (n - 1) // 2, qdot=k.get("qdot_from_omega"),
                         a=k.get("a_matrix"), winv=k.get("omega_from_qdot"),
                         gen=estimate(crit, *gen_group.format(n=n).split("/")),
                         run=estimate(crit, *rt_group.format(n=n).split("/"), "generated"),
                         ref=estimate(crit, *rt_group.format(n=n).split("/"), "reference")))
    out = ["| N | M | flops A(q)·ω | flops A(q) | flops A⁻¹q̇ | generation (all items) | "
           "run time A(q)·ω | generic reference |", "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        out.append(f"| {r['n']} | {r['m']} | {r['qdot']} | {r['a']} | {r['winv']} | "
                   f"{fmt_ns(r['gen'])} | {fmt_ns(r['run'])} | {fmt_ns(r['ref'])} |")
    return "\n".join(out), rows


def svg_plot(rows, path):
    """Three log-scale panels against N: flops, generation time (ms), run time (ns)."""
    panels = [("flops", [("A(q)·ω", "qdot", "#1f77b4"), ("A⁻¹ q̇", "winv", "#d62728")], 1.0),
              ("generation time, ms", [("all kinematics items", "gen", "#2ca02c")], 1e-6),
              ("run time, ns", [("generated A(q)·ω", "run", "#1f77b4"),
                               ("generic reference", "ref", "#ff7f0e")], 1.0)]
    w, h, pad_l, pad_r, pad_t, pad_b = 300, 260, 60, 15, 30, 45
    total_w = w * len(panels)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{total_w}" height="{h}" '
             f'viewBox="0 0 {total_w} {h}" font-family="sans-serif" font-size="11">',
             f'<rect width="{total_w}" height="{h}" fill="white"/>']
    for pi, (title, series, scale) in enumerate(panels):
        x0 = pi * w
        pts = [(r["n"], r[key] * scale) for _, key, _ in series for r in rows
               if r.get(key) is not None and r[key] > 0]
        if not pts:
            continue
        nmin, nmax = min(r["n"] for r in rows), max(r["n"] for r in rows)
        lo = math.floor(math.log10(min(p[1] for p in pts)))
        hi = math.ceil(math.log10(max(p[1] for p in pts)))
        if hi == lo:
            hi += 1
        pw, ph = w - pad_l - pad_r, h - pad_t - pad_b

        def sx(n):
            return x0 + pad_l + (n - nmin) / max(nmax - nmin, 1) * pw

        def sy(v):
            return pad_t + ph - (math.log10(v) - lo) / (hi - lo) * ph

        parts.append(f'<text x="{x0 + pad_l + pw / 2}" y="16" text-anchor="middle" '
                     f'font-size="12">{title}</text>')
        parts.append(f'<rect x="{x0 + pad_l}" y="{pad_t}" width="{pw}" height="{ph}" '
                     'fill="none" stroke="#444"/>')
        for e in range(lo, hi + 1):
            y = sy(10.0**e)
            parts.append(f'<line x1="{x0 + pad_l}" x2="{x0 + pad_l + pw}" y1="{y}" y2="{y}" '
                         'stroke="#ddd"/>')
            parts.append(f'<text x="{x0 + pad_l - 4}" y="{y + 4}" text-anchor="end">1e{e}</text>')
        for n in range(nmin, nmax + 1):
            parts.append(f'<text x="{sx(n)}" y="{pad_t + ph + 14}" text-anchor="middle">{n}</text>')
        parts.append(f'<text x="{x0 + pad_l + pw / 2}" y="{h - 8}" text-anchor="middle">N</text>')
        for si, (label, key, color) in enumerate(series):
            sp = [(r["n"], r[key] * scale) for r in rows if r.get(key) is not None and r[key] > 0]
            if not sp:
                continue
            d = " ".join(f"{'M' if i == 0 else 'L'}{sx(n):.1f},{sy(v):.1f}"
                         for i, (n, v) in enumerate(sp))
            parts.append(f'<path d="{d}" fill="none" stroke="{color}" stroke-width="1.8"/>')
            for n, v in sp:
                parts.append(f'<circle cx="{sx(n):.1f}" cy="{sy(v):.1f}" r="2.5" fill="{color}"/>')
            # Legend at the bottom right, where the (increasing) curves are not.
            ly = pad_t + ph - 8 - 13 * (len(series) - 1 - si)
            parts.append(f'<text x="{x0 + pad_l + pw - 6}" y="{ly}" text-anchor="end" '
                         f'fill="{color}">{label}</text>')
    parts.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(parts) + "\n")


def main():
    ap = argparse.ArgumentParser(description="BENCHMARKS.md tables from criterion and baselines")
    target = os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--criterion", default=os.path.join(target, "criterion"))
    ap.add_argument("--baselines")
    ap.add_argument("--kin-runtime", default="a_omega_N={n}")
    ap.add_argument("--kin-generation", default="kinematics_render_rust/{n}")
    ap.add_argument("--svg")
    a = ap.parse_args()
    try:
        with open(os.path.join(a.criterion, "cayley_op_counts.json")) as f:
            ops = json.load(f)
    except OSError:
        sys.exit("no cayley_op_counts.json: run `cargo bench -p cayley-models --bench generation`")
    base = None
    if a.baselines:
        with open(a.baselines) as f:
            base = json.load(f)
    for model in ("spacecraft", "wheels"):
        print(f"### {model} RHS\n")
        print(rhs_table(a.criterion, ops["models"].get(model, {}), model, base) + "\n")
    print("### one orbit, ode45 RelTol = AbsTol = 1e-10, Refine 4\n")
    print(orbit_table(a.criterion) + "\n")
    print("### generation\n")
    print(generation_table(a.criterion, base) + "\n")
    table, rows = scaling(a.criterion, ops, a.kin_runtime, a.kin_generation)
    print("### scaling with N (kinematics)\n")
    print(table + "\n")
    if a.svg:
        svg_plot(rows, a.svg)
        print(f"(plot written to {a.svg})")


if __name__ == "__main__":
    main()
