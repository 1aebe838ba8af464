#!/usr/bin/env python3
"""Front x_f(t) and wall height h_wall(t) of the three dry collapses, jackson2d beside Gerris.

    python3 validation/dry_collapse/plot_fronts.py OUT [--refine 4] [--coupling coupled] [--png FILE]

OUT is the output root of run_convergence.sh (run directories <coupling>_a<a>_r<refine>); the
Gerris series are gerris/data/a<a>_L<level>_front.csv next to this script at the same number of
cells over H_i (16 * refine), read with the same definitions (front: the farthest point where the
layer is one grain thick, interpolated between cell centres; wall height: h of the first column).
Units L_i = g = 1: t in sqrt(L_i/g), lengths in L_i.
"""
import argparse
import csv
import math
import pathlib
import sys

HERE = pathlib.Path(__file__).resolve().parent
# Gerris level at 16 cells over H_i: a = 0.5 and 1 in a box of 4, a = 2 in a box of 8
LEVEL16 = {"0.5": 7, "1": 6, "2": 6}


def read_csv(path, cols):
    with open(path) as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return [[float(r[c]) for r in rows] for c in cols]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--refine", type=int, default=4)
    ap.add_argument("--coupling", default="coupled")
    ap.add_argument("--png", type=pathlib.Path, default=HERE / "fronts.png")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    level_up = int(round(math.log2(args.refine)))
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex="col")
    for k, a in enumerate(["0.5", "1", "2"]):
        run = args.out / f"{args.coupling}_a{a}_r{args.refine}"
        diag = run / "diagnostics.csv"
        if not diag.is_file():
            sys.exit(f"{diag}: missing (run run_convergence.sh first)")
        t, xf, hw = read_csv(diag, ["t", "x_f", "h_wall"])
        label = f"jackson2d {16 * args.refine}/H_i {args.coupling}"
        axes[0][k].plot(t, [x - 1.0 for x in xf], color="C0", label=label)
        axes[1][k].plot(t, hw, color="C0", label=label)
        g = HERE / "gerris" / "data" / f"a{a}_L{LEVEL16[a] + level_up}_front.csv"
        if g.is_file():
            tg, xg, hg = read_csv(g, ["t_sqrt_Li_over_g", "x_f_one_grain_interp", "h_wall_over_Li"])
            lab = f"Gerris {16 * args.refine}/H_i (adaptive)"
            axes[0][k].plot(tg, [x - 1.0 for x in xg], "--", color="C3", label=lab)
            axes[1][k].plot(tg, hg, "--", color="C3", label=lab)
        axes[0][k].set_title(f"a = {a}")
        axes[0][k].set_ylabel("(x_f - L_i) / L_i")
        axes[1][k].set_ylabel("h_wall / L_i")
        axes[1][k].set_xlabel("t / sqrt(L_i/g)")
    axes[0][0].legend(fontsize=8)
    fig.suptitle("Dry column collapse: front and wall height", fontsize=11)
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)
    print(f"plot: {args.png}")


if __name__ == "__main__":
    main()
