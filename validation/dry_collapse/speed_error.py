#!/usr/bin/env python3
"""Convergence and speed-against-error tables of the dry collapses, jackson2d beside Gerris.

    python3 validation/dry_collapse/speed_error.py OUT [--gerris RESULTS_JSONL] [--png FILE]

OUT holds the jackson2d run directories of run_convergence.sh, named
<coupling>_a<a>_r<refine> (each with summary.json; GNU time's <dir>.time beside it is read for
the peak RSS when present). RESULTS_JSONL is the Gerris summary file (default
gerris/results.jsonl next to this script). Prints markdown tables on stdout:

1. every run: cells per H_i, cells, steps, wall and CPU seconds, us per cell-step, Krylov
   iterations per solve, peak RSS, r, H_f/L_i, t_stop, t95 and the run-out error;
2. per aspect ratio and code: the CPU time of the cheapest run whose run-out is within 1 % of the
   reference, and the ratio Gerris / jackson2d;
3. the same against each code's own finest usable run (self-convergence), a resolution counting
   only if every finer one is within 1 % too.

The reference run-out of an aspect ratio is the jackson2d value at the finest resolution present
with the coupled viscous step (the split step is compared with it, not used for it); its own
uncertainty is the change over the last refinement, printed with it. Every error is |r - r_ref| / r_ref. A run counts as "within 1 %" when that error
is at most 1 %. Gerris runs flagged as re-mobilised after t_stop, or that lost more than 1 % of
their mass, are listed but not counted.

With --png, the plot of CPU time against run-out error (one panel per aspect ratio, both codes).
"""
import argparse
import json
import math
import pathlib
import re
import sys

HERE = pathlib.Path(__file__).resolve().parent


def peak_rss_from_time(path):
    try:
        for line in path.read_text().splitlines():
            if "Maximum resident set size" in line:
                return float(line.split(":")[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def jackson_runs(out):
    runs = []
    pat = re.compile(r"^(coupled|split)_a([0-9.]+)_r([0-9]+)$")
    for d in sorted(out.iterdir()):
        m = pat.match(d.name)
        if not m or not (d / "summary.json").is_file():
            continue
        s = json.loads((d / "summary.json").read_text())
        c = s.get("collapse") or {}
        a, refine = float(m.group(2)), int(m.group(3))
        rss = s.get("peak_rss_mb", math.nan)
        t_rss = peak_rss_from_time(out / f"{d.name}.time")
        if not math.isnan(t_rss):
            rss = t_rss
        nsolve_m = s.get("momentum_iters_per_solve", math.nan)
        nsolve_p = s.get("pressure_iters_per_solve", math.nan)
        runs.append(
            dict(
                code="jackson2d",
                setting=m.group(1),
                a=a,
                per_h=16 * refine,
                cells=s["cells"],
                steps=s["steps"],
                wall=s["wall_time_s"],
                cpu=s["cpu_time_s"],
                us=s["us_per_cell_step"],
                iters=f"{nsolve_m:.2f} / {nsolve_p:.2f}",
                rss=rss,
                r=c.get("runout", math.nan),
                hf=c.get("final_height", math.nan),
                t_stop=c.get("t_stop", math.nan),
                t95=c.get("t95", math.nan),
                usable=bool(s.get("completed")),
                note="" if s.get("completed") else "not completed",
            )
        )
    return runs


def gerris_runs(path):
    runs = []
    if not path.is_file():
        return runs
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        g = json.loads(line)
        bad = g.get("remobilised_after_tstop") or abs(g.get("mass_loss_rel", 0.0)) > 0.01
        note = []
        if g.get("remobilised_after_tstop"):
            note.append("re-mobilised after t_stop")
        if abs(g.get("mass_loss_rel", 0.0)) > 0.01:
            note.append(f"mass loss {100 * g['mass_loss_rel']:.1f} %")
        runs.append(
            dict(
                code="Gerris",
                setting=f"adaptive, level {g['level']}",
                a=float(g["a"]),
                per_h=int(g["cells_per_Hi"]),
                cells=g["avg_cells"],
                steps=g["steps"],
                wall=g["wall_s"],
                cpu=g["user_s"] + g.get("sys_s", 0.0),
                us=g["us_per_cell_step"],
                iters="-",
                rss=g["maxrss_MB"],
                r=g["runout_r_one_grain_interp"],
                hf=g["H_f"],
                t_stop=g["t_stop"],
                t95=g["t95"],
                usable=not bad,
                note=", ".join(note),
            )
        )
    return runs


def references(runs):
    """r_ref per aspect ratio: the finest jackson2d run with the coupled viscous step (the safe
    setting; the split step can go wrong at fine grids, README finding 4), and its last change."""
    refs = {}
    for a in sorted({r["a"] for r in runs}):
        js = sorted(
            (r for r in runs if r["code"] == "jackson2d" and r["a"] == a and r["setting"] == "coupled" and r["usable"]),
            key=lambda r: r["per_h"],
        )
        if js:
            change = abs(js[-1]["r"] - js[-2]["r"]) / js[-1]["r"] if len(js) > 1 else math.nan
            refs[a] = (js[-1]["r"], js[-1]["per_h"], "coupled", change)
    return refs


def fmt(v, spec):
    return "-" if isinstance(v, float) and math.isnan(v) else format(v, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--gerris", type=pathlib.Path, default=HERE / "gerris" / "results.jsonl")
    ap.add_argument("--png", type=pathlib.Path)
    args = ap.parse_args()
    if not args.out.is_dir():
        sys.exit(f"{args.out}: not a directory (the OUT of run_convergence.sh)")
    runs = jackson_runs(args.out) + gerris_runs(args.gerris)
    # a split run that needed more than twice the steps of the coupled run at the same
    # resolution had its time step cut by spurious velocities (README finding 4): not counted
    for r in runs:
        if r["code"] == "jackson2d" and r["setting"] == "split":
            twin = [c for c in runs if c["code"] == "jackson2d" and c["setting"] == "coupled"
                    and c["a"] == r["a"] and c["per_h"] == r["per_h"]]
            if twin and r["steps"] > 2 * twin[0]["steps"]:
                r["usable"] = False
                r["note"] = f"{r['steps']} steps against {twin[0]['steps']} coupled: spurious velocities, not counted"
    refs = references(runs)
    for r in runs:
        ref = refs.get(r["a"])
        r["err"] = abs(r["r"] - ref[0]) / ref[0] if ref else math.nan

    print("Reference run-out per aspect ratio (finest jackson2d run; change over its last refinement):\n")
    print("| a | r_ref | from | last change |")
    print("|---|---|---|---|")
    for a, (v, ph, st, ch) in refs.items():
        print(f"| {a:g} | {v:.4f} | jackson2d {ph}/H_i {st} | {fmt(100 * ch, '.2f')} % |")

    print("\nAll runs:\n")
    print("| a | code | setting | cells/H_i | cells | steps | wall s | CPU s | us/cell-step | iters/solve (mom / p) | peak RSS MB | r | H_f/L_i | t_stop | t95 | error in r | note |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(runs, key=lambda r: (r["a"], r["code"], r["setting"], r["per_h"])):
        print(
            f"| {r['a']:g} | {r['code']} | {r['setting']} | {r['per_h']} | {r['cells']} | {r['steps']} | "
            f"{r['wall']:.1f} | {r['cpu']:.1f} | {r['us']:.2f} | {r['iters']} | {fmt(r['rss'], '.0f')} | "
            f"{r['r']:.4f} | {r['hf']:.4f} | {r['t_stop']:.3f} | {r['t95']:.3f} | {fmt(100 * r['err'], '.2f')} % | {r['note']} |"
        )

    print("\nCPU time to a run-out within 1 % of r_ref (the cheapest run that is):\n")
    print("| a | jackson2d run | jackson2d CPU s | Gerris run | Gerris CPU s | Gerris / jackson2d |")
    print("|---|---|---|---|---|---|")
    for a in refs:
        best = {}
        for code in ("jackson2d", "Gerris"):
            ok = [r for r in runs if r["a"] == a and r["code"] == code and r["usable"] and r["err"] <= 0.01]
            best[code] = min(ok, key=lambda r: r["cpu"]) if ok else None
        j, g = best["jackson2d"], best["Gerris"]
        desc = lambda r: f"{r['per_h']}/H_i {r['setting']}" if r else "none"
        ratio = f"{g['cpu'] / j['cpu']:.1f}" if j and g else "-"
        print(
            f"| {a:g} | {desc(j)} | {fmt(j['cpu'] if j else math.nan, '.1f')} | {desc(g)} | "
            f"{fmt(g['cpu'] if g else math.nan, '.1f')} | {ratio} |"
        )

    print("\nSelf-convergence: CPU time to a run-out within 1 % of the code's own finest usable run,")
    print("counting a resolution only if every finer run of the code and setting is within 1 % too:\n")
    print("| a | code | setting | own finest (cells/H_i: r) | cheapest resolved run | its error | CPU s |")
    print("|---|---|---|---|---|---|---|")
    for a in refs:
        for code, setting in (("jackson2d", "coupled"), ("Gerris", None)):
            sel = sorted(
                (r for r in runs if r["a"] == a and r["code"] == code and r["usable"]
                 and (setting is None or r["setting"] == setting)),
                key=lambda r: r["per_h"],
            )
            if len(sel) < 2:
                continue
            fin = sel[-1]
            errs = [abs(r["r"] - fin["r"]) / fin["r"] for r in sel[:-1]]
            pick = None
            for k in range(len(errs)):
                if all(e <= 0.01 for e in errs[k:]):
                    pick = k
                    break
            name = setting or "adaptive"
            if pick is None:
                print(f"| {a:g} | {code} | {name} | {fin['per_h']}: {fin['r']:.4f} | none coarser | - | > {sel[-2]['cpu']:.1f} |")
            else:
                r = sel[pick]
                print(f"| {a:g} | {code} | {name} | {fin['per_h']}: {fin['r']:.4f} | {r['per_h']}/H_i | {100 * errs[pick]:.2f} % | {r['cpu']:.1f} |")

    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        aspects = list(refs)
        fig, axes = plt.subplots(2, len(aspects), figsize=(4.2 * len(aspects), 7.2), squeeze=False)
        style = {
            ("jackson2d", "coupled"): dict(marker="o", color="C0", label="jackson2d, coupled viscous step"),
            ("jackson2d", "split"): dict(marker="s", color="C2", label="jackson2d, split viscous step"),
            ("Gerris", None): dict(marker="^", color="C3", label="Gerris (adaptive quadtree)"),
        }
        for k, a in enumerate(aspects):
            for key, st in style.items():
                sel = sorted(
                    (r for r in runs
                     if r["a"] == a and r["code"] == key[0] and (key[1] is None or r["setting"] == key[1]) and r["usable"]),
                    key=lambda r: r["per_h"],
                )
                if not sel:
                    continue
                own = sel[-1]["r"]
                for row, pts in (
                    (0, [(r, r["err"]) for r in sel]),
                    (1, [(r, abs(r["r"] - own) / own) for r in sel[:-1]]),
                ):
                    if row == 1 and key == ("jackson2d", "split"):
                        continue  # its own finest can be wrong (README finding 4)
                    pts = [(r, e) for r, e in pts if e > 0]
                    if not pts:
                        continue
                    ax = axes[row][k]
                    ax.loglog([r["cpu"] for r, _ in pts], [100 * e for _, e in pts], **st)
                    for r, e in pts:
                        ax.annotate(str(r["per_h"]), (r["cpu"], 100 * e), fontsize=7,
                                    xytext=(3, 3), textcoords="offset points")
            for row in (0, 1):
                ax = axes[row][k]
                ax.axhline(1.0, color="0.5", lw=0.8, ls="--")
                ax.set_xlabel("CPU seconds (one core)")
            axes[0][k].set_title(f"a = {a:g}: against r_ref = {refs[a][0]:.4f} (finest jackson2d)", fontsize=9)
            axes[0][k].set_ylabel("|r - r_ref| / r_ref  [%]")
            axes[1][k].set_title(f"a = {a:g}: against each code's own finest run", fontsize=9)
            axes[1][k].set_ylabel("|r - r_finest| / r_finest  [%]")
        # one legend of every series drawn in any panel (a series may be missing from the first)
        seen = {}
        for ax in axes.flat:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                seen.setdefault(lab, h)
        axes[0][0].legend(list(seen.values()), list(seen), fontsize=7)
        fig.suptitle("Dry column collapse: cost against run-out error (labels: cells over H_i)", fontsize=10)
        fig.tight_layout()
        fig.savefig(args.png, dpi=130)
        print(f"\nplot: {args.png}", file=sys.stderr)


if __name__ == "__main__":
    main()
