#!/usr/bin/env python3
"""The coarse-grained rheology of a whole 003 sweep (003 figure 7 across every (St, phi_i)).

    for d in SWEEP_DIR/run_*; do jackson2d analyse $d --dem validation/collapse003/dem_fit_003.csv; done
    python3 validation/tools/sweep_rheology.py SWEEP_DIR [--out PREFIX] [--svg] [--table]

Reads every SWEEP_DIR/run_NNNN whose `analysis/` holds analysis.json and rheology_binned.csv (what
`jackson2d analyse` writes), with St and phi_i from the run's scene (plot_sweep.read_run), and

  PREFIX_rheology.png  the log-binned phi(K) and mu(K) of the moving region of every run
                       (colour: log St; line style: phi_i; 003 samples ten times in [0, T_95],
                       analyse does the same), over 003 eq. 4.3 (viscous and free-fall plateaus,
                       model_curves.csv of the first run), and the distance to the DEM curve of
                       the analysis (report.json: weighted RMS of phi and mu over the bins in
                       the DEM curve's range) against St per phi_i;

--table prints one markdown row per run: St, phi_i, samples (moving), bins compared, rms phi,
rms mu, the K range sampled. PREFIX defaults to SWEEP_DIR/sweep. Exit status 2 when no run has
an analysis.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plot_analysis import num, read_csv  # noqa: E402
from plot_sweep import colour, read_run, save, sweep_args  # noqa: E402

STYLES = {0.57: "-", 0.59: "--", 0.63: ":"}


def style(phi: float) -> str:
    return min(STYLES.items(), key=lambda kv: abs(kv[0] - phi))[1]


def read_analysis(d: Path) -> dict | None:
    run = read_run(d)
    a = d / "analysis"
    if run is None or not (a / "analysis.json").is_file():
        return None
    j = json.loads((a / "analysis.json").read_text())
    b = read_csv(a / "rheology_binned.csv")
    sel = [i for i, n in enumerate(b["number"]) if n == "K"]
    run["bins"] = {q: num([b[q][i] for i in sel]) for q in ("x", "count", "phi", "mu")}
    rh = j.get("rheology") or {}
    run["samples"] = rh.get("samples")
    run["samples_moving"] = rh.get("samples_moving")
    dem = j.get("dem") or {}
    nan = float("nan")
    run["rms_phi"] = nan if dem.get("rms_phi") is None else dem["rms_phi"]
    run["rms_mu"] = nan if dem.get("rms_mu") is None else dem["rms_mu"]
    run["bins_compared"] = dem.get("bins_compared")
    run["model"] = a / "model_curves.csv"
    return run


def figure(runs: list[dict], prefix: Path, svg: bool):
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    lst = np.log10([r["st"] for r in runs])
    lo, hi = lst.min(), lst.max()
    if hi - lo < 1.0:
        lo, hi = 0.5 * (lo + hi) - 0.5, 0.5 * (lo + hi) + 0.5
    norm = plt.Normalize(lo, hi)
    cmap = plt.get_cmap("viridis")
    for r in runs:
        b = r["bins"]
        if len(b["x"]) == 0:
            continue
        c = cmap(norm(math.log10(r["st"])))
        for a, q in zip(ax[:2], ("phi", "mu")):
            a.plot(b["x"], b[q], style(r["phi_i"]), color=c, lw=1, marker=".", ms=3)
    m = read_csv(runs[0]["model"])
    for curve, ls, lab in [("eq4.3_viscous", "-", "003 eq. 4.3, viscous plateau"),
                           ("eq4.3_free_fall", "--", "003 eq. 4.3, free-fall plateau")]:
        sel = [i for i, cv in enumerate(m["curve"]) if cv == curve]
        for a, q in zip(ax[:2], ("phi", "mu")):
            a.plot(num([m["x"][i] for i in sel]), num([m[q][i] for i in sel]), "r" + ls, lw=1.5,
                   label=lab)
    for a, yl in zip(ax[:2], [r"$\phi$", r"$\mu = |\tau_s| / p_s$"]):
        a.set_xscale("log")
        a.set_xlabel("K (log bins of the moving region)")
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
    for phi, ls in STYLES.items():
        ax[0].plot([], [], ls, color="k", label=f"phi_i = {phi}")
    ax[0].legend(fontsize=7)
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax[1], label="log10 St")
    groups: dict[float, list[dict]] = {}
    for r in runs:
        groups.setdefault(round(r["phi_i"], 3), []).append(r)
    for phi, g in sorted(groups.items()):
        g.sort(key=lambda r: r["st"])
        st = [r["st"] for r in g]
        ax[2].plot(st, [r["rms_phi"] for r in g], "o-", color=colour(phi), label=f"phi, phi_i = {phi}")
        ax[2].plot(st, [r["rms_mu"] for r in g], "s--", color=colour(phi), mfc="none",
                   label=f"mu, phi_i = {phi}")
    ax[2].set_xscale("log")
    ax[2].set_yscale("log")
    ax[2].set_xlabel("St")
    ax[2].set_ylabel("weighted RMS distance to the DEM CSV")
    ax[2].grid(alpha=0.3)
    ax[2].legend(fontsize=7)
    fig.suptitle("003 figure 7 from a jackson2d sweep: coarse-grained phi(K), mu(K) of every run")
    fig.tight_layout()
    save(fig, prefix.with_name(prefix.name + "_rheology"), svg)


def table(runs: list[dict]):
    print("| run | St | phi_i | samples (moving) | bins compared | rms phi | rms mu | K range of the bins |")
    print("|---|---|---|---|---|---|---|---|")
    for r in sorted(runs, key=lambda r: (r["phi_i"], r["st"])):
        x = r["bins"]["x"]
        kr = f"{x.min():.1e} - {x.max():.1e}" if len(x) else "-"
        print(
            f"| {r['dir']} | {r['st']:.3g} | {r['phi_i']} | {r['samples']} ({r['samples_moving']}) | "
            f"{r['bins_compared']} | {r['rms_phi']:.2e} | {r['rms_mu']:.2e} | {kr} |"
        )


def main(argv=None) -> int:
    a = sweep_args(__doc__, argv)
    runs = [r for d in sorted(a.sweep.glob("run_*")) if (r := read_analysis(d))]
    if not runs:
        print(f"{a.sweep}: no run with an analysis (run_*/analysis/analysis.json)", file=sys.stderr)
        return 2
    figure(runs, a.out or a.sweep / "sweep", a.svg)
    if a.table:
        table(runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
