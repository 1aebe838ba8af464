#!/usr/bin/env python3
"""Figures of `jackson2d analyse RUN_DIR` (the 003 analysis of a collapse run).

    python3 validation/tools/plot_analysis.py RUN_DIR [--analysis DIR] [--dem CSV] [--out PREFIX]
        [--svg] [--only profiles|front|com|rheology|moving|energy ...]

Reads the CSVs and analysis.json that `jackson2d analyse` writes into RUN_DIR/analysis (or
--analysis DIR) and RUN_DIR/diagnostics.csv, and writes

  PREFIX_profiles.png  deposit profiles h(x, t) at up to nine snapshot times, the static region
                       h_s(x) over [0, T_95] and the deposit;
  PREFIX_front.png     the one-grain front x_f, the outermost trace and the wall height against t,
                       with t_stop and T_95;
  PREFIX_com.png       the centre-of-mass trajectory (2Y_g - H_i)/H_i against (2X_g - L_i)/L_i with
                       the trapezoidal and triangular models of 003 eq. 3.1 (the com.csv columns);
  PREFIX_rheology.png  phi(K) and mu(K): the coarse-grained samples (by stage), the log-binned
                       averages with their standard deviations, 003 eq. 4.3 at both plateaus
                       (model_curves.csv) and the DEM curve (--dem, default the one the analysis
                       compared with);
  PREFIX_moving.png    <J>, <K> and <phi> over the moving region against t (003 figure 10), with
                       the stage boundaries;
  PREFIX_energy.png    the energy budget from diagnostics.csv: kinetic and potential energy and,
                       for a two-phase run, every dissipation term and the budget.
Lengths in units of L_i, times in units of T_i (analysis.json). PREFIX defaults to
ANALYSIS_DIR/fig. --svg writes an SVG beside each PNG. Exit status 2: an unreadable input.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

DPI = 110
FIGURES = ["profiles", "front", "com", "rheology", "moving", "energy"]
STAGE_COLOURS = {"0": "tab:grey", "i": "tab:red", "ii": "tab:green", "": "tab:blue"}


class InputError(Exception):
    pass


def read_csv(path: Path) -> dict[str, list[str]]:
    """Columns of a CSV (comment lines starting with # skipped), as lists of strings."""
    if not path.is_file():
        raise InputError(f"{path}: missing")
    with path.open() as f:
        rows = [r for r in csv.reader(line for line in f if not line.startswith("#")) if r]
    if not rows:
        raise InputError(f"{path}: empty")
    head = rows[0]
    cols: dict[str, list[str]] = {h: [] for h in head}
    for k, r in enumerate(rows[1:], start=2):
        if len(r) != len(head):
            raise InputError(f"{path}: line {k}: {len(r)} values, {len(head)} columns")
        for h, v in zip(head, r):
            cols[h].append(v)
    return cols


def num(col: list[str]) -> np.ndarray:
    return np.array([float(v) for v in col])


class Analysis:
    def __init__(self, run: Path, adir: Path):
        self.run, self.dir = run, adir
        p = adir / "analysis.json"
        if not p.is_file():
            raise InputError(f"{p}: missing (run `jackson2d analyse {run}` first)")
        self.j = json.loads(p.read_text())
        c = self.j["column"]
        self.l_i, self.h_i = c["l_i"], c["h_i"]
        ts = self.j["time_scales"]
        self.t_i = ts["T_i"] or 1.0
        self.t_v = ts["T_v"]

    def csv(self, name: str) -> dict[str, list[str]]:
        return read_csv(self.dir / name)

    def tline(self, ax, scale: float):
        """Vertical lines at t_stop and T_95."""
        a = self.j["arrest"]
        for key, ls in [("t_stop", ":"), ("T_95", "--")]:
            if a.get(key) is not None:
                ax.axvline(a[key] / scale, color="k", ls=ls, lw=0.8, label=key.replace("_", " "))


def fig_profiles(a: Analysis):
    p = a.csv("profiles.csv")
    t, x, h = num(p["t"]), num(p["x"]), num(p["h"])
    times = np.unique(t)
    pick = times[np.unique(np.linspace(0, len(times) - 1, min(9, len(times))).round().astype(int))]
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    cmap = plt.get_cmap("viridis")
    for k, tk in enumerate(pick):
        m = t == tk
        ax.plot(x[m] / a.l_i, h[m] / a.l_i, color=cmap(k / max(1, len(pick) - 1)), lw=1.2,
                label=f"t/T_i = {tk / a.t_i:.2f}")
    s = a.csv("static.csv")
    ax.fill_between(num(s["x"]) / a.l_i, 0, num(s["h_static"]) / a.l_i, color="0.8",
                    label=r"static over $[0, T_{95}]$")
    d = a.j["deposit"]
    ax.set_title(f"deposit ({d['shape']}): r = {fmt(d['runout'])}, tan α = {fmt(d['tan_alpha'])}, "
                 f"tan α_t = {fmt(d['tan_alpha_t'])}", fontsize=9)
    ax.set_xlabel("$x/L_i$")
    ax.set_ylabel("$h/L_i$")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, ncol=2)
    return fig


def fmt(v) -> str:
    return "—" if v is None else f"{v:.3f}"


def fig_front(a: Analysis):
    f = a.csv("front.csv")
    t = num(f["t"]) / a.t_i
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.5, 5), sharex=True)
    ax1.plot(t, num(f["x_f"]) / a.l_i, "-", label="one-grain front $x_f$")
    ax1.plot(t, num(f["x_trace"]) / a.l_i, "--", label="outermost trace")
    ax1.set_ylabel("$x/L_i$")
    a.tline(ax1, a.t_i)
    ax1.legend(fontsize=8)
    ax2.plot(t, num(f["h_wall"]) / a.l_i, "-", label="wall height")
    ax2.plot(t, num(f["h_max"]) / a.l_i, ":", label="largest height")
    ax2.set_ylabel("$h/L_i$")
    ax2.set_xlabel("$t/T_i$")
    a.tline(ax2, a.t_i)
    ax2.legend(fontsize=8)
    return fig


def fig_com(a: Analysis):
    c = a.csv("com.csv")
    xi, eta = num(c["xi"]), num(c["eta"])
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.plot(xi, eta, "o-", ms=3, label="jackson2d")
    o = np.argsort(xi)
    for col, ls, lab in [("eta_trapezoid", "--", "trapezoid, 003 eq. 3.1a"),
                         ("eta_triangle", "-", "triangle, 003 eq. 3.1b")]:
        v = num(c[col])[o]
        ok = np.isfinite(v)
        ax.plot(xi[o][ok], v[ok], "k" + ls, lw=1, label=lab)
    ax.set_xlabel("$(2X_g - L_i)/L_i$")
    ax.set_ylabel("$(2Y_g - H_i)/H_i$")
    ax.legend(fontsize=8)
    return fig


def read_dem(path: Path):
    d = read_csv(path)
    for c in ("number", "phi", "mu"):
        if c not in d:
            raise InputError(f"{path}: no column `{c}`")
    return {k: num(v) for k, v in d.items()}


def fig_rheology(a: Analysis, dem: Path | None):
    s = a.csv("rheology_scatter.csv")
    b = a.csv("rheology_binned.csv")
    m = a.csv("model_curves.csv")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    k = num(s["K"])
    stage = s["stage"]
    bk = [i for i, n in enumerate(b["number"]) if n == "K"]
    for ax, q in zip(axes, ["phi", "mu"]):
        v = num(s[q])
        for lab in sorted(set(stage)):
            sel = np.array([st == lab for st in stage])
            ax.scatter(k[sel], v[sel], s=4, alpha=0.35, color=STAGE_COLOURS.get(lab, "tab:blue"),
                       label=f"cells, stage ({lab})" if lab else "cells")
        bx = num([b["x"][i] for i in bk])
        bv = num([b[q][i] for i in bk])
        bs = num([b[q + "_std"][i] for i in bk])
        ax.errorbar(bx, bv, yerr=bs, fmt="s", color="k", ms=4, capsize=2, label="log bins ± sd")
        for curve, ls, lab in [("eq4.3_viscous", "-", "003 eq. 4.3 (viscous plateau)"),
                               ("eq4.3_free_fall", "--", "003 eq. 4.3 (free-fall plateau)")]:
            sel = [i for i, c in enumerate(m["curve"]) if c == curve]
            ax.plot(num([m["x"][i] for i in sel]), num([m[q][i] for i in sel]), "b" + ls, lw=1,
                    label=lab)
        if dem is not None:
            d = read_dem(dem)
            err = d.get(q + "_err")
            ax.errorbar(d["number"], d[q], yerr=err, fmt="^-", color="tab:orange", ms=3, lw=0.8,
                        label=f"DEM CSV ({dem.name})")
        ax.set_xscale("log")
        ax.set_xlabel("K")
        ax.set_ylabel(r"$\phi$" if q == "phi" else r"$\mu = |\tau_s|/p_s$")
        if len(k):
            ax.set_xlim(max(k.min() / 3, 1e-8), k.max() * 3)
    axes[1].legend(fontsize=7)
    d = a.j.get("dem")
    if d:
        fig.suptitle(f"DEM distance (weighted RMS): phi {fmt(d['rms_phi'])}, mu {fmt(d['rms_mu'])}",
                     fontsize=9)
    return fig


def fig_moving(a: Analysis):
    mv = a.csv("moving.csv")
    t = num(mv["t"])
    use_tv = a.t_v is not None
    scale = a.t_v if use_tv else a.t_i
    ts = t / scale
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for q, ls in [("J", "-"), ("K", "--")]:
        ax.plot(ts, num(mv[q]), "k" + ls, marker="o", ms=3, label=f"<{q}>")
    ax.set_yscale("log")
    ax.set_xlabel("$t/T_v$" if use_tv else "$t/T_i$")
    ax.set_ylabel("<J>, <K> over the moving region")
    ax2 = ax.twinx()
    ax2.plot(ts, num(mv["phi"]), color="0.5", marker="s", ms=3, label=r"<$\phi$>")
    ax2.set_ylabel(r"<$\phi$>", color="0.4")
    st = a.j["stages"]
    for key, lab in [("t_0", "end of (.0)"), ("t_ii", "start of (.ii)")]:
        if st.get(key) is not None and (key != "t_0" or st.get("stage_0")):
            ax.axvline(st[key] / scale, color="tab:red", ls=":", lw=1)
            ax.text(st[key] / scale, ax.get_ylim()[1], lab, fontsize=7, rotation=90, va="top")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower right")
    return fig


def fig_energy(a: Analysis):
    d = read_csv(a.run / "diagnostics.csv")
    t = num(d["t"]) / a.t_i
    fig, ax = plt.subplots(figsize=(6.5, 4))
    if "E_budget" in d:
        ek = num(d["E_kin_solid"]) + num(d["E_kin_fluid"])
        ep = num(d["E_pot_mixture"])
        ax.plot(t, ek, label="kinetic (both phases)")
        ax.plot(t, ep - ep[0], label="potential - initial")
        for col in ["D_solid_shear", "D_solid_bulk", "D_drag", "D_fluid_viscous",
                    "D_wall_friction", "W_critical", "W_outlet"]:
            if col in d:  # D_wall_friction: runs since 2026-12-18
                ax.plot(t, num(d[col]), lw=1, label=col.replace("_", " ") + " (time integral)")
        eb = num(d["E_budget"])
        ax.plot(t, eb - eb[0], "k", lw=1.5, label="budget - initial (should not rise)")
    else:
        ek, ep = num(d["E_kin"]), num(d["E_pot"])
        ax.plot(t, ek, label="kinetic (grains)")
        ax.plot(t, ep - ep[0], label="potential - initial (grains)")
        ax.plot(t, -(ek + ep - ep[0]), "k", lw=1.5, label="dissipated = -(ΔE_kin + ΔE_pot)")
        ax.set_title("dry run: no dissipation terms in diagnostics.csv", fontsize=8)
    ax.set_xlabel("$t/T_i$")
    ax.set_ylabel("energy per unit depth")
    ax.legend(fontsize=7)
    return fig


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--analysis", type=Path, help="the analysis directory (default RUN_DIR/analysis)")
    ap.add_argument("--dem", type=Path, help="DEM curve CSV (default: the one analysis.json names)")
    ap.add_argument("--out", type=Path, help="prefix of the figures (default ANALYSIS_DIR/fig)")
    ap.add_argument("--svg", action="store_true", help="also write SVGs")
    ap.add_argument("--only", action="append", choices=FIGURES)
    args = ap.parse_args(argv)
    adir = args.analysis or args.run_dir / "analysis"
    out = args.out or adir / "fig"
    try:
        a = Analysis(args.run_dir, adir)
        dem = args.dem
        if dem is None and a.j.get("dem"):
            dem = Path(a.j["dem"]["file"])
        for w in args.only or FIGURES:
            fig = {
                "profiles": lambda: fig_profiles(a),
                "front": lambda: fig_front(a),
                "com": lambda: fig_com(a),
                "rheology": lambda: fig_rheology(a, dem),
                "moving": lambda: fig_moving(a),
                "energy": lambda: fig_energy(a),
            }[w]()
            fig.tight_layout()
            path = Path(f"{out}_{w}.png")
            path.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, dpi=DPI)
            if args.svg:
                fig.savefig(path.with_suffix(".svg"))
            plt.close(fig)
            print(path)
    except (InputError, KeyError, ValueError) as e:
        print(f"plot_analysis: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
