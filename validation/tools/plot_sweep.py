#!/usr/bin/env python3
"""Figures and a table of a 003 collapse sweep (003 figures 5 and 12 re-made from jackson2d runs).

    python3 validation/tools/plot_sweep.py SWEEP_DIR [--out PREFIX] [--svg] [--table]

Reads every SWEEP_DIR/run_NNNN that holds a summary.json, with its scene.resolved.toml, and
computes for each run, from the scene alone (the sweep's own numbers are not trusted):

  St   = sqrt(rho_p (rho_p - rho_f) g d^3) / (18 sqrt(2) eta_f)      (003 section 2.3)
  T_i  = sqrt(2 rho_p H_i / ((rho_p - rho_f) g)),  T_v = 18 eta_f H_i / ((rho_p - rho_f) g d^2)
  phi_i the value of the scene's first [[initial.phi]] region, a = H_i / L_i;

and from summary.json (`collapse`): r and the deposit slope at t_stop (the run at rest by the 1 %
rule), T_95, and r at the end. Writes

  PREFIX_fig5.png   r, tan(alpha) and T_95 / T_c against St per phi_i (003 figure 5: filled
                    T_c = T_i, open T_c = T_v); runs not at rest by their end are drawn hollow at
                    their end values;
  PREFIX_fig12.png  tan(alpha) and r against St with the deposit model of 003 eq. 5.1-5.3,
                    mu = mu_c + b (phi_i - phi_c) / (1 + beta St sqrt(H_i / d)), tan(alpha) = mu,
                    r = a / (2 mu), b = 5.5, phi_c = 0.592, beta = 0.65, mu_c = 0.24 (solid) and
                    0.29 (dashed);

  PREFIX_fig4.png   the centre-of-mass trajectories (2 Y_g - H_i)/H_i against (2 X_g - L_i)/L_i
                    for t in [0, t_stop] (003 figure 4; X_g from the domain's left end, from
                    diagnostics.csv), every run a thin line in its phi_i colour, the runs nearest
                    St = 6e-2 (squares) and 6e-1 (circles) marked; the models of 003 eq. 3.1 with
                    their geometric constants, trapezoid eta = -sqrt(xi / 3) (dashed) and
                    triangle (1 + eta)(1 + xi) = 8/9 (solid from xi = 1/3 where they meet,
                    dotted below, where a triangle of the column's area is taller than H_i), the
                    range of eta over the runs at each xi that they all reach (grey; printed:
                    003's universal curve measured as that range);
                    inset: -eta against xi, log-log;

PREFIX defaults to SWEEP_DIR/sweep. --table prints one markdown row per run. Exit status 2 when
SWEEP_DIR holds no finished run.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

COLOURS = {0.57: "tab:green", 0.59: "tab:red", 0.63: "tab:blue"}
B, PHI_C, BETA = 5.5, 0.592, 0.65


def colour(phi: float) -> str:
    return min(COLOURS.items(), key=lambda kv: abs(kv[0] - phi))[1]


def read_run(d: Path) -> dict | None:
    try:
        s = json.loads((d / "summary.json").read_text())
        sc = tomllib.loads((d / "scene.resolved.toml").read_text())
    except (OSError, ValueError):
        return None
    c = s.get("collapse") or {}
    rho_p, d_g = sc["grains"]["rho_s"], sc["grains"]["d"]
    rho_f, eta = sc["fluid"]["rho"], sc["fluid"]["eta"]
    g = sc["gravity"]["g"]
    h_i, l_i = sc["collapse"]["h_i"], sc["collapse"]["l_i"]
    drho = rho_p - rho_f
    f = lambda k: float("nan") if c.get(k) is None else float(c[k])  # noqa: E731
    return {
        "dir": d.name,
        "st": math.sqrt(rho_p * drho * g * d_g**3) / (18.0 * math.sqrt(2.0) * eta),
        "phi_i": sc["initial"]["phi"][0]["value"],
        "a": h_i / l_i,
        "h_over_d": h_i / d_g,
        "t_i": math.sqrt(2.0 * rho_p * h_i / (drho * g)),
        "t_v": 18.0 * eta * h_i / (drho * g * d_g**2),
        "r": f("runout"),
        "slope": f("deposit_slope"),
        "t95": f("t95"),
        "t_stop": f("t_stop"),
        "r_end": f("runout_end"),
        "slope_end": f("deposit_slope_end"),
        "steps": s.get("steps"),
        "cpu": s.get("cpu_time_s"),
        "cells": s.get("cells"),
        "completed": s.get("completed"),
        "x0": sc["mesh"]["x"]["range"][0],
        "h_i": h_i,
        "l_i": l_i,
    }


def trajectory(run: dict, root: Path) -> tuple[np.ndarray, np.ndarray]:
    """xi = (2 X_g - L_i)/L_i, eta = (2 Y_g - H_i)/H_i from diagnostics.csv, t <= t_stop (the
    whole run when it is not at rest), from the first row (after the first step)."""
    path = root / run["dir"] / "diagnostics.csv"
    with path.open() as f:
        head = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    col = {k: i for i, k in enumerate(head)}
    t, xg, yg = data[:, col["t"]], data[:, col["X_g"]] - run["x0"], data[:, col["Y_g"]]
    keep = t <= run["t_stop"] if math.isfinite(run["t_stop"]) else np.ones_like(t, bool)
    return 2.0 * xg[keep] / run["l_i"] - 1.0, 2.0 * yg[keep] / run["h_i"] - 1.0


def com_trapezoid(xi: np.ndarray) -> np.ndarray:
    return np.where((xi >= 0) & (xi <= 1.0 / 3.0), -np.sqrt(np.clip(xi, 0, None) / 3.0), np.nan)


def com_triangle(xi: np.ndarray) -> np.ndarray:
    return 8.0 / 9.0 / (1.0 + xi) - 1.0


def com_spread(groups, root: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """003's universal trajectory, measured: at each xi of a grid over the range that every
    run's trajectory covers, the range (max - min) of eta over the runs, each run's eta taken at
    its first passage through that xi. Returns (xi, eta_min, eta_max, runs)."""
    tr = []
    for runs in groups.values():
        for r in runs:
            try:
                xi, eta = trajectory(r, root)
            except (OSError, ValueError, KeyError):
                continue
            if len(xi) > 1:
                # first passage: the running maximum of xi, where it rises
                keep = np.concatenate([[True], xi[1:] > np.maximum.accumulate(xi)[:-1]])
                tr.append((xi[keep], eta[keep]))
    if not tr:
        return np.array([]), np.array([]), np.array([]), 0
    lo = max(0.02, max(x.min() for x, _ in tr))
    hi = min(x.max() for x, _ in tr)
    grid = np.linspace(lo, hi, 50) if hi > lo else np.array([])
    e = np.array([np.interp(grid, x, y) for x, y in tr]) if len(grid) else np.zeros((0, 0))
    if len(grid) == 0:
        return grid, grid, grid, len(tr)
    return grid, e.min(axis=0), e.max(axis=0), len(tr)


def fig4(groups, root: Path, prefix: Path, svg: bool):
    fig, ax = plt.subplots(figsize=(7, 5))
    ins = ax.inset_axes([0.55, 0.52, 0.42, 0.43])
    xmax = 0.0
    for phi, runs in groups.items():
        c = colour(phi)
        marked = {}
        for target, marker in [(6e-2, "s"), (6e-1, "o")]:
            best = min(runs, key=lambda r: abs(math.log(r["st"] / target)))
            if abs(math.log(best["st"] / target)) < 0.5:
                marked[best["dir"]] = marker
        for r in runs:
            try:
                xi, eta = trajectory(r, root)
            except (OSError, ValueError, KeyError):
                continue
            xmax = max(xmax, float(np.nanmax(xi)))
            ax.plot(xi, eta, "-", color=c, lw=0.6, alpha=0.5)
            pos = (xi > 0) & (eta < 0)
            ins.loglog(xi[pos], -eta[pos], "-", color=c, lw=0.6, alpha=0.5)
            if r["dir"] in marked:
                step = max(1, len(xi) // 25)
                lab = f"phi_i = {phi}, St = {r['st']:.2g}"
                ax.plot(xi[::step], eta[::step], marked[r["dir"]], color=c, ms=4, label=lab)
                ins.loglog(xi[pos][::step], -eta[pos][::step], marked[r["dir"]], color=c, ms=2)
    grid = np.linspace(0.0, max(xmax, 0.4) * 1.05, 400)
    ax.plot(grid, com_trapezoid(grid), "k--", lw=1, label="trapezoid, 003 eq. 3.1a")
    tri = grid >= 1.0 / 3.0
    ax.plot(grid[tri], com_triangle(grid[tri]), "k-", lw=1, label="triangle, 003 eq. 3.1b")
    ax.plot(grid[~tri], com_triangle(grid[~tri]), "k:", lw=0.8)
    lg = np.logspace(-3, math.log10(max(xmax, 0.4) * 1.05), 200)
    ins.loglog(lg, -com_trapezoid(lg), "k--", lw=0.8)
    ins.loglog(lg[lg >= 1.0 / 3.0], -com_triangle(lg[lg >= 1.0 / 3.0]), "k-", lw=0.8)
    ins.set_xlabel("xi", fontsize=7)
    ins.set_ylabel("-eta", fontsize=7)
    ins.tick_params(labelsize=6)
    grid_s, lo_s, hi_s, n_s = com_spread(groups, root)
    if len(grid_s):
        ax.fill_between(grid_s, lo_s, hi_s, color="0.6", alpha=0.4, lw=0,
                        label=f"range over the {n_s} runs")
        print(f"centre of mass: over xi in [{grid_s[0]:.3f}, {grid_s[-1]:.3f}] the {n_s} "
              f"trajectories span at most {np.max(hi_s - lo_s):.4f} in eta (mean "
              f"{np.mean(hi_s - lo_s):.4f}); eta there from {lo_s.min():.3f} to {hi_s.max():.3f}")
    ax.set_xlabel("xi = (2 X_g - L_i) / L_i")
    ax.set_ylabel("eta = (2 Y_g - H_i) / H_i")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    fig.suptitle("003 figure 4 from jackson2d runs: centre of mass, t in [0, t_stop]")
    fig.tight_layout()
    save(fig, prefix.with_name(prefix.name + "_fig4"), svg)


def model_mu(st: np.ndarray, phi_i: float, mu_c: float, h_over_d: float) -> np.ndarray:
    return mu_c + B * (phi_i - PHI_C) / (1.0 + BETA * st * math.sqrt(h_over_d))


def by_phi(runs: list[dict]) -> dict[float, list[dict]]:
    out: dict[float, list[dict]] = {}
    for r in runs:
        out.setdefault(round(r["phi_i"], 3), []).append(r)
    for v in out.values():
        v.sort(key=lambda r: r["st"])
    return out


def scatter(ax, runs, key, end_key=None, filled=True, label=None):
    for i, r in enumerate(runs):
        at_rest = math.isfinite(r[key])
        y = r[key] if at_rest else (r[end_key] if end_key else float("nan"))
        ax.plot(
            r["st"],
            y,
            "o" if at_rest else "s",
            color=colour(r["phi_i"]),
            mfc=colour(r["phi_i"]) if (filled and at_rest) else "none",
            label=label if i == 0 else None,
        )


def fig5(groups, prefix: Path, svg: bool):
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for phi, runs in groups.items():
        lab = f"phi_i = {phi}"
        scatter(ax[0], runs, "r", "r_end", label=lab)
        scatter(ax[1], runs, "slope", "slope_end", label=lab)
        for r in runs:
            c = colour(phi)
            if math.isfinite(r["t95"]):
                ax[2].plot(r["st"], r["t95"] / r["t_i"], "o", color=c)
                ax[2].plot(r["st"], r["t95"] / r["t_v"], "o", color=c, mfc="none")
    for a, yl in zip(ax, ["r = (L_f - L_i) / L_i", "tan(alpha)", "T_95 / T_c"]):
        a.set_xscale("log")
        a.set_xlabel("St")
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
    if any(math.isfinite(r["t95"]) for runs in groups.values() for r in runs):
        ax[2].set_yscale("log")
    ax[0].legend(fontsize=8, title="filled: at rest; hollow squares: end", title_fontsize=7)
    ax[2].set_title("filled T_c = T_i, open T_c = T_v", fontsize=9)
    fig.suptitle("003 figure 5 from jackson2d runs")
    fig.tight_layout()
    save(fig, prefix.with_name(prefix.name + "_fig5"), svg)


def fig12(groups, prefix: Path, svg: bool):
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    sts = [r["st"] for runs in groups.values() for r in runs]
    grid = np.logspace(math.log10(min(sts)) - 0.2, math.log10(max(sts)) + 0.2, 200)
    for phi, runs in groups.items():
        c = colour(phi)
        a, hd = runs[0]["a"], runs[0]["h_over_d"]
        for mu_c, ls in [(0.24, "-"), (0.29, "--")]:
            mu = model_mu(grid, phi, mu_c, hd)
            ax[0].plot(grid, mu, ls, color=c, lw=1)
            ax[1].plot(grid, a / (2.0 * mu), ls, color=c, lw=1)
        scatter(ax[0], runs, "slope", "slope_end", label=f"phi_i = {phi}")
        scatter(ax[1], runs, "r", "r_end")
    for a, yl in zip(ax, ["tan(alpha)", "r"]):
        a.set_xscale("log")
        a.set_xlabel("St")
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
    ax[1].set_ylim(0, 3)
    ax[0].set_ylim(0, 1)
    ax[0].legend(fontsize=8)
    fig.suptitle("003 figure 12: deposit model 5.3 (mu_c 0.24 solid, 0.29 dashed) and runs")
    fig.tight_layout()
    save(fig, prefix.with_name(prefix.name + "_fig12"), svg)


def save(fig, stem: Path, svg: bool):
    fig.savefig(stem.with_suffix(".png"), dpi=110)
    if svg:
        fig.savefig(stem.with_suffix(".svg"))
    plt.close(fig)
    print(f"wrote {stem.with_suffix('.png')}")


def table(runs: list[dict]):
    print(
        "| run | St | phi_i | t_stop (s) | r at t_stop | tan alpha | T_95 / T_i | T_95 / T_v | "
        "r at the end | model 5.3 r (mu_c 0.24 / 0.29) | steps | CPU s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(runs, key=lambda r: (r["phi_i"], r["st"])):
        m = [
            r["a"] / (2.0 * model_mu(np.array(r["st"]), r["phi_i"], mc, r["h_over_d"]))
            for mc in (0.24, 0.29)
        ]
        print(
            f"| {r['dir']} | {r['st']:.3g} | {r['phi_i']} | {r['t_stop']:.3g} | {r['r']:.3f} | "
            f"{r['slope']:.3f} | {r['t95'] / r['t_i']:.2f} | {r['t95'] / r['t_v']:.3g} | "
            f"{r['r_end']:.3f} | {m[0]:.2f} / {m[1]:.2f} | {r['steps']} | {r['cpu']:.0f} |"
        )


def sweep_args(doc: str, argv=None) -> argparse.Namespace:
    """The command line of the sweep tools: SWEEP_DIR [--out PREFIX] [--svg] [--table]."""
    p = argparse.ArgumentParser(description=doc.split("\n")[0])
    p.add_argument("sweep", type=Path)
    p.add_argument("--out", type=Path)
    p.add_argument("--svg", action="store_true")
    p.add_argument("--table", action="store_true")
    return p.parse_args(argv)


def main(argv=None) -> int:
    a = sweep_args(__doc__, argv)
    runs = [r for d in sorted(a.sweep.glob("run_*")) if (r := read_run(d))]
    if not runs:
        print(f"{a.sweep}: no finished run (run_*/summary.json)", file=sys.stderr)
        return 2
    groups = by_phi(runs)
    prefix = a.out or a.sweep / "sweep"
    fig4(groups, a.sweep, prefix, a.svg)
    fig5(groups, prefix, a.svg)
    fig12(groups, prefix, a.svg)
    if a.table:
        table(runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
