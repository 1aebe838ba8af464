#!/usr/bin/env python3
"""Plot the lid-driven cavity centreline velocities against Ghia, Ghia & Shin (1982).

Reads the profiles that tests/validation_cavity.rs writes when CAVITY_PROFILE_DIR is set
(profile_re{100,1000}_{n}.csv: u(y) on x = 0.5 and v(x) on y = 0.5 from the final face
velocities) and ghia1982_centrelines.csv beside this script; writes centrelines.png.

    CAVITY_PROFILE_DIR=validation/cavity/profiles \
      cargo test --release --test validation_cavity -- --ignored --nocapture --test-threads=1
    python3 validation/cavity/plot_centrelines.py [--profiles DIR] [--n 128] [--out PNG]

Needs numpy and matplotlib only.
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def read_rows(path):
    """Rows of a `line,coord,values...` CSV with # comments, grouped by line ('u' or 'v')."""
    out = {"u": [], "v": []}
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#") or line.startswith("line,"):
                continue
            parts = line.split(",")
            out[parts[0]].append([float(p) for p in parts[1:]])
    return {k: np.array(v) for k, v in out.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--profiles", default=os.path.join(HERE, "profiles"))
    ap.add_argument("--n", type=int, default=128, help="resolution to plot (cells per side)")
    ap.add_argument("--out", default=os.path.join(HERE, "centrelines.png"))
    a = ap.parse_args()

    ghia = read_rows(os.path.join(HERE, "ghia1982_centrelines.csv"))
    fig, (ax_u, ax_v) = plt.subplots(1, 2, figsize=(7.5, 3.6), dpi=100)
    colours = {100: "tab:blue", 1000: "tab:red"}
    for k, re in enumerate((100, 1000)):
        path = os.path.join(a.profiles, f"profile_re{re}_{a.n}.csv")
        sim = read_rows(path)
        c = colours[re]
        ax_u.plot(sim["u"][:, 1], sim["u"][:, 0], "-", color=c, lw=1.2,
                  label=f"jackson2d Re {re}")
        ax_u.plot(ghia["u"][:, 1 + k], ghia["u"][:, 0], "o", mfc="none", color=c, ms=4,
                  label=f"Ghia Re {re}")
        ax_v.plot(sim["v"][:, 0], sim["v"][:, 1], "-", color=c, lw=1.2,
                  label=f"jackson2d Re {re}")
        ax_v.plot(ghia["v"][:, 0], ghia["v"][:, 1 + k], "o", mfc="none", color=c, ms=4,
                  label=f"Ghia Re {re}")
    ax_u.set_xlabel("u(0.5, y)")
    ax_u.set_ylabel("y")
    ax_u.set_title("vertical centreline", fontsize=10)
    ax_v.set_xlabel("x")
    ax_v.set_ylabel("v(x, 0.5)")
    ax_v.set_title("horizontal centreline", fontsize=10)
    for ax in (ax_u, ax_v):
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=8)
    ax_v.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Lid-driven cavity, {a.n}x{a.n} cells, vs Ghia, Ghia & Shin (1982)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"wrote {a.out} ({os.path.getsize(a.out) / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
