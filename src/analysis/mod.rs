//! `jackson2d analyse RUN_DIR`: the analysis of 003 (Bougouin, Lacaze & Bonometti 2021, J. Fluid
//! Mech., ../shared/papers/003) done on the fields of a finished or killed run, dry
//! ([`crate::simulation`]) or two-phase ([`crate::twophase::run`]).
//!
//! It reads `scene.resolved.toml` (through [`crate::scene::Scene`]), `series.pvd` and the
//! snapshots (vtkio's XML import), `diagnostics.csv` and, when present, `summary.json`, and writes
//! into `RUN_DIR/analysis/` (or `--out`), every file atomically:
//!
//! ```text
//!   analysis.json          every scalar below, the thresholds used and the consistency checks
//!   report.md              the same for reading, with the DEM comparison
//!   profiles.csv           t, x, h(x, t), h_s(x, t)                    (long format, per snapshot)
//!   static.csv             x, h_s(x) over [0, T_95], the deposit h(x)
//!   front.csv              t, x_f, x_trace, h_wall, h_max, r(t), and x_f of diagnostics.csv
//!   com.csv                t, X_g, Y_g, xi, eta and the two models of 003 eq. 3.1
//!   moving.csv             t, area and cells of the moving region, <phi>, <mu>, <I>, <J>, <K>, stage
//!   rheology_scatter.csv   the coarse-grained samples
//!   rheology_binned.csv    log-binned averages in I, J and K (count, mean, standard deviation)
//!   model_curves.csv       003 eq. 4.3, 4.5, 4.7 with 003's fitted constants
//!   dem_distance.csv       with --dem: the distance to the DEM curve per bin
//!   report.json            with --dem: the DEM comparison in full (totals and every bin)
//! ```
//!
//! Lengths are measured from the left wall `x_0` and the bed `y_0` of the grid; times in seconds
//! (the scene's unit).
//!
//! # Definitions
//!
//! **Layer thickness, front, wall height** ([`crate::diagnostics`], reused): `h(x) = int phi dy /
//! phi_deposit` per column; the front `x_f` the farthest point with `h >= d`; the outermost trace
//! the extent of the best-filled row; the wall height `h` of the first column. `phi_deposit` is
//! the run's own ([`run_dir::Constants::phi_deposit`]). A cell is a *grain cell* when
//! `phi >= phi_deposit / 2` ([`run_dir::GRAIN_CELL_FRACTION`]).
//!
//! **Column.** `L_i`, `H_i` from `[collapse]`; without it, from the first snapshot (`L_i` its
//! trace extent, `H_i` its largest `h`). `phi_i = int phi dA / (L_i H_i)` of the first snapshot
//! (003 eq. 2.10); `a = H_i / L_i`.
//!
//! **Arrest, run-out, T_95** ([`deposit::arrest`]), from the per-step rows of diagnostics.csv with
//! the run loop's definitions (so equal to summary.json's for a dry run): `t_stop` the first time
//! after the kinetic-energy peak with `E_kin` (`E_kin_solid`, of the face masses, for a two-phase
//! run) below 1 % of it; `r = (L_f - L_i)/L_i` with
//! `L_f = x_f(t_stop) - x_0`; `T_95` the first time the front covers 95 % of that run-out (003
//! section 3.3).
//!
//! **Deposit** ([`deposit::deposit`]) of the first snapshot at or after `t_stop` (the last one if
//! the run did not stop): `H_f` the largest `h`; `L_f` its one-grain front; `tan alpha_t`
//! (003's "maximum deposit slope close to the top", figure 5b) the steepest least-squares slope of
//! `h` over windows `max(4 d, 4 dx)` wide lying in the upper half of the deposit (`h >= H_f/2`)
//! (our choice: 003 gives the quantity only as a sketch; a window, not a chord, because the
//! surface of a transported-phi pile carries a one-cell odd-even ripple); `L_b` the end of the flat top: the slope line of
//! `tan alpha_t` through the first column below `0.98 H_f` (the band of
//! [`crate::diagnostics::plateau_end`]) meets `h = H_f` there. The deposit is *triangular* if
//! `L_b <= 0.05 L_f + dx_0` ([`deposit::TRIANGLE_MAX_TOP`]), *trapezoidal* otherwise, and
//! `tan alpha = H_f / L_f` (triangular, `L_b` is then the first column centre) or
//! `H_f / (L_f - L_b)` (trapezoidal). NOTE: 003's text (section 3.3) writes `tan alpha = L_f / H_f`
//! and `(L_f - L_b)/H_f`, the inverse of a slope; its figure 5b values (0.3-0.6) and eq. 5.1
//! (`tan alpha = mu`, `r = a / (2 mu)`, which holds for `H_f/(L_f - L_b)`) show the slope is meant.
//! For an exact triangle or trapezoid `tan alpha = tan alpha_t`. summary.json's `deposit_slope`
//! takes `L_b` at the plateau end itself, about 2 % of the slope length further out.
//!
//! **Centre of mass** ([`crate::diagnostics::grain_moments`], reused): `(X_g, Y_g)` of `phi` per
//! snapshot, `xi = (2 X_g - L_i)/L_i`, `eta = (2 Y_g - H_i)/H_i`. 003 eq. 3.1 gives the models as
//! proportionalities; with their geometric constants ([`deposit::com_trapezoid`],
//! [`deposit::com_triangle`]): trapezoid of height `H_i` `eta = -sqrt(xi / 3)` for
//! `xi in [0, 1/3]`, triangle of the column's area `(1 + eta)(1 + xi) = 8/9`; they meet at
//! `xi = 1/3`.
//!
//! **Time scales** (003 section 3.3; [`deposit::TimeScales`]): `T_i = sqrt(2 rho_p H_i /
//! (Delta_rho g))`, `T_v = 18 eta H_i / (Delta_rho g d^2)` and `St` (003 eq. 2.9) with
//! `Delta_rho = rho_s - rho_f`, `g = |g|`; `T_v` and `St` only for a two-phase run (the ambient
//! air of a dry run exerts no drag).
//!
//! **Static and moving regions** ([`regions`]). 003 shows static and moving grains (figure 10)
//! without giving the threshold; ours: a grain cell is *static* when its grain speed (the mixture
//! velocity of a dry run, the solid velocity of a two-phase run, cell-centred) is below
//! `v_thr = f v_ref`, `v_ref = sqrt(2 max_t E_kin / M)` the root-mean-square grain speed at the
//! kinetic-energy peak (diagnostics.csv), `f = 0.05` by default (`--moving-fraction`). In the dry
//! collapse a = 0.5 at 16 cells over H_i, `v_ref = 0.15 sqrt(g L_i)`, the creep of the
//! regularised static core is about 1e-3 and the flowing layer 0.03-0.5: `f = 0.01` would count
//! the core as moving. `h_s(x, t)` is the top of the static cells standing on the bed without a
//! gap, per column and snapshot; `h_s(x)` the same for the cells static in every snapshot of
//! [0, T_95] (the whole run if T_95 is undefined). A cell is *interior* when it is not next to
//! the left, right or bottom wall, its centre is more than `2 d` from each and at least
//! `max(d, dy)` below the free surface `y_0 + h(x)` (003: `x > 2d`, `y > 2d`, `y < h`).
//! The moving region at `t`, A_Dt of 003, is the interior grain cells above `h_s(x, t)`; the
//! region of the coarse-graining, A_D of 003, the interior grain cells above `h_s(x)`.
//!
//! **Averages over the moving region** ([`regions::averages`]), per snapshot over A_Dt,
//! area-weighted: `<phi>` over all its cells, `<mu>`, `<I>`, `<J>`, `<K>` over the cells where they
//! are defined; `<K> = 0` (and `<phi>` undefined) when the region is empty.
//!
//! **Stages** ([`regions::stages`]; 003 section 4.2 names them from the curves of figure 10,
//! the criteria are ours). `<K>` is the flow indicator (`K = J` in 003's viscous case):
//! (.0) ends at `t_0`, the first time `<K>` reaches 10 % of its peak; (.0) is a stage of its own
//! only if `t_0 > t_peak / 2` (a delay, then a sudden rise: the dense case). The resting stage
//! (.ii) starts at `t_ii`: where `<phi>` after (.0) has an interior minimum at least 1e-3 below
//! its first and last values, at that minimum (003 dense: `<phi>` falls in (.i), rises in (.ii));
//! else, where `<phi>` varies by at least 1e-3, at the break of a continuous two-segment linear
//! least-squares fit of `<phi>` against `ln t` (003 loose: the slope of `<phi>(log t)` changes
//! suddenly); else, and always in a dry run (incompressible grains: phi is a marker whose
//! changes are numerical mixing at the surface), at the peak of `<K>` (003 section 4.1: the
//! resting stage is the interval of decreasing `<K>`).
//!
//! **Coarse-grained rheology** ([`rheology`]). 003 coarse-grains the DEM on a 2d grid with a
//! Gaussian of width d; the continuum fields are already averages, so the cells are the samples.
//! Sampling times: the snapshots nearest to `k T_95 / 10`, k = 1..10 (003: ten times in
//! [0, T_95]; distinct snapshots only, so fewer when the output interval exceeds T_95/10; the
//! whole run if T_95 is undefined). Samples: the cells of A_D at those times where
//! `p_s > 0`, `gammadot > 0` and, in a two-phase run, the `contact` flag is set (outside it the
//! grains are a suspension without friction). Per sample: phi; `mu = |tau_s| / p_s` (003 eq. 4.1); tan psi;
//! `I = gammadot d / sqrt(p_s / rho_s)`, `J = eta gammadot / p_s`, `K = J + alpha I^2`
//! (003 eq. 4.2; [`crate::physics::dimensionless`]) recomputed from `shear_rate`, the granular
//! pressure and the scene's constants, alpha from the scene's two-phase rheology when written in
//! K, else 0.65.
//!
//! The stress norm: the code's shear rate is `gammadot = sqrt(2 D':D')` ([`crate::strain`]) and
//! its stress `tau = 2 eta D'` ([`crate::momentum`]), so `|tau| = sqrt(tau:tau / 2) = eta gammadot`
//! (`tau_xy` in simple shear, the second invariant of 003). Two-phase: `|tau_s| = eta_s gammadot`
//! with `eta_s = solid_viscosity` (regularised and capped: in a plug `mu` falls below the law's
//! value). Dry: the snapshot's `viscosity` is the mixture's; the grains' stress is
//! `(eta - (1 - c) eta_f) gammadot`, `c = phi/phi_max`, for the `stress` and `arithmetic`
//! mixing rules (the fluid's share taken out), `eta gammadot` for `harmonic` (no split); the
//! granular pressure is `granular_pressure`. tan psi is the snapshot's `tan_psi` (two-phase) or
//! 0 (dry: incompressible grains). The numbers use the raw `shear_rate`, not the regularised
//! `sqrt(gammadot^2 + gammadot_reg^2)` of the two-phase closures (whose `number` field differs
//! where the solid barely moves).
//!
//! **Binning** ([`rheology::log_bins`]): 4 bins per decade, edges `10^(k/4)`; per bin the count,
//! the geometric mean of the numbers and the mean and population standard deviation of phi, mu,
//! tan psi and mu - tan psi; in I, J and K.
//!
//! **Model curves** ([`rheology::model_curves`]): 003 eq. 4.3 at the viscous and the free-fall
//! plateaus, 4.5 and 4.7 with 003's constants (MODEL.md section 4), from
//! [`crate::physics::closures`].
//!
//! **DEM comparison**: [`dem`].

pub mod dem;
pub mod deposit;
pub mod regions;
mod report;
pub mod rheology;
pub mod run_dir;

use crate::diagnostics::{grain_moments, layer_thickness, trace_extent};
use crate::error::{Error, Result};
use crate::field::{CellField, FaceVelocity};
use deposit::{Arrest, Deposit, TimeScales};
use regions::{Averages, Stages};
use rheology::{Bin, NumberKind, Sample};
use run_dir::{RunDir, RunKind};
use std::path::{Path, PathBuf};

/// Default of `--moving-fraction`: the static threshold as a fraction of the peak rms grain speed.
pub const MOVING_FRACTION: f64 = 0.05;

/// What `analyse` is asked to do.
#[derive(Clone, Debug)]
pub struct Options {
    /// output directory (default `RUN_DIR/analysis`)
    pub out: Option<PathBuf>,
    /// a DEM curve to compare with
    pub dem: Option<PathBuf>,
    /// the number of the DEM curve when its file does not say
    pub dem_number: Option<NumberKind>,
    /// `f` of the static threshold `f v_ref`
    pub moving_fraction: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            out: None,
            dem: None,
            dem_number: None,
            moving_fraction: MOVING_FRACTION,
        }
    }
}

/// The column of the collapse.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Column {
    pub l_i: f64,
    pub h_i: f64,
    /// `"scene [collapse]"` or `"first snapshot"`
    pub source: &'static str,
    pub a: f64,
    pub phi_i: f64,
}

/// One snapshot's collapse numbers.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct SnapshotRow {
    pub t: f64,
    pub x_f: f64,
    pub x_trace: f64,
    pub h_wall: f64,
    pub h_max: f64,
    pub x_g: f64,
    pub y_g: f64,
    /// x_f of diagnostics.csv at the same time (NaN if no row has it)
    pub x_f_diagnostics: f64,
}

/// Everything the analysis computes (analysis.json holds the scalars).
pub struct Analysis {
    pub out_dir: PathBuf,
    pub run: RunDir,
    pub column: Column,
    pub time_scales: TimeScales,
    pub arrest: Arrest,
    /// (time of the snapshot, its deposit)
    pub deposit: (f64, Deposit),
    pub v_ref: f64,
    pub v_thr: f64,
    pub rows: Vec<SnapshotRow>,
    /// per snapshot: h and h_s(x, t)
    pub profiles: Vec<(f64, Vec<f64>, Vec<f64>)>,
    /// h_s(x) over [0, T_95]
    pub h_static: Vec<f64>,
    pub moving: Vec<Averages>,
    pub stages: Stages,
    pub sample_times: Vec<f64>,
    pub samples: Vec<Sample>,
    /// binned in I, J, K
    pub bins: Vec<(NumberKind, Vec<Bin>)>,
    pub dem: Option<dem::DemDistance>,
}

impl Analysis {
    /// The bins in number `n`.
    pub fn bins_in(&self, n: NumberKind) -> &[Bin] {
        self.bins
            .iter()
            .find(|(k, _)| *k == n)
            .map_or(&[], |(_, b)| b.as_slice())
    }
}

/// The centre of mass of the grains `(X_g, Y_g)`, from the left wall and the bed
/// ([`crate::diagnostics::grain_moments`]).
pub fn centre_of_mass(grid: &crate::grid::Grid, phi: &[f64]) -> (f64, f64) {
    let phi = CellField::from_vec(grid, phi.to_vec());
    let m = grain_moments(grid, &phi, &FaceVelocity::zeros(grid), 1.0, 0.0);
    (m.x_g - grid.x.node(0), m.y_g - grid.y.node(0))
}

/// A sample before the static region is known: cell, height, local rheology, moving.
type Candidate = (usize, f64, rheology::LocalRheology, bool);

/// Analyse a run directory and write the results.
pub fn analyse(run_dir: &Path, opts: &Options) -> Result<Analysis> {
    if !(opts.moving_fraction >= 0.0 && opts.moving_fraction.is_finite()) {
        return Err(Error::Input {
            file: run_dir.to_path_buf(),
            message: format!(
                "--moving-fraction {}: must be a finite number >= 0",
                opts.moving_fraction
            ),
        });
    }
    // read the DEM curve first: a bad file fails before any work
    let dem_curve = match &opts.dem {
        Some(p) => Some(dem::read_dem(p, opts.dem_number)?),
        None => None,
    };
    let run = RunDir::open(run_dir)?;
    let g = &run.grid;
    let c = run.constants.clone();
    let (x0, y0) = (g.x.node(0), g.y.node(0));
    let first = run.fields(0)?;
    let grains = CellField::from_vec(g, first.phi.clone()).integral(g);
    let column = match &run.scene.spec.collapse {
        Some(cs) => Column {
            l_i: cs.l_i,
            h_i: cs.h_i,
            source: "scene [collapse]",
            a: cs.h_i / cs.l_i,
            phi_i: grains / (cs.l_i * cs.h_i),
        },
        None => {
            let phi0 = CellField::from_vec(g, first.phi.clone());
            let h0 = layer_thickness(g, &phi0, c.phi_deposit);
            let l_i = trace_extent(g, &phi0, c.phi_deposit) - x0;
            let h_i = h0.iter().copied().fold(0.0, f64::max);
            Column {
                l_i,
                h_i,
                source: "first snapshot",
                a: h_i / l_i,
                phi_i: grains / (l_i * h_i),
            }
        }
    };
    let time_scales = TimeScales::new(
        c.rho_s,
        c.rho_f,
        c.eta_f,
        c.d,
        c.g,
        column.h_i,
        run.kind == RunKind::TwoPhase,
    );
    let d = &run.diagnostics;
    let col = |n: &str| d.column(n).unwrap_or_default();
    let (dt, dxf, dhm, dek, dmass) = (
        col("t"),
        col("x_f"),
        col("h_max"),
        col(if run.kind == RunKind::TwoPhase {
            "E_kin_solid"
        } else {
            "E_kin"
        }),
        col("grain_mass"),
    );
    let n_diag = [dxf.len(), dhm.len(), dek.len()]
        .into_iter()
        .min()
        .unwrap_or(0)
        .min(dt.len());
    let arrest = deposit::arrest(
        &dt[..n_diag],
        &dxf[..n_diag],
        &dhm[..n_diag],
        &dek[..n_diag],
        x0,
        column.l_i,
    );
    let mass = dmass.first().copied().unwrap_or(f64::NAN);
    let v_ref = (2.0 * arrest.e_kin_peak / mass).sqrt();
    let v_thr = if v_ref.is_finite() {
        opts.moving_fraction * v_ref
    } else {
        0.0
    };
    let t95 = arrest.t95;
    let t_last = run.snapshots.last().map_or(0.0, |s| s.0);
    let t_window = if t95.is_finite() { t95 } else { t_last };
    // the sampling snapshots: nearest to k T_95 / 10
    let times: Vec<f64> = run.snapshots.iter().map(|s| s.0).collect();
    let mut sample_idx: Vec<usize> = (1..=10)
        .map(|k| {
            let target = k as f64 * t_window / 10.0;
            (0..times.len())
                .min_by(|&a, &b| {
                    (times[a] - target)
                        .abs()
                        .total_cmp(&(times[b] - target).abs())
                })
                .unwrap_or(0)
        })
        .collect();
    sample_idx.dedup();
    sample_idx.retain(|&k| times[k] > 0.0 || times.len() == 1);
    let deposit_idx = if arrest.t_stop.is_finite() {
        times
            .iter()
            .position(|&t| t >= arrest.t_stop * (1.0 - 1e-12))
            .unwrap_or(times.len() - 1)
    } else {
        times.len() - 1
    };
    let eps_t = 1e-9 * t_last.max(1e-300);
    let mut rows = Vec::with_capacity(times.len());
    let mut profiles = Vec::with_capacity(times.len());
    let mut moving = Vec::with_capacity(times.len());
    let mut static_all: Vec<bool> = vec![true; g.ncells()];
    let mut deposit = None;
    let mut candidates: Vec<(usize, Vec<Candidate>)> = Vec::new();
    for k in 0..times.len() {
        let f = if k == 0 {
            first.clone()
        } else {
            run.fields(k)?
        };
        let phi = CellField::from_vec(g, f.phi.clone());
        let h = layer_thickness(g, &phi, c.phi_deposit);
        let stat = regions::static_cells(&f.phi, &f.speed, c.phi_deposit, v_thr);
        if f.t <= t_window + eps_t {
            for (a, s) in static_all.iter_mut().zip(&stat) {
                *a &= *s;
            }
        }
        let h_s = regions::static_height(g, &stat);
        let region = regions::region(g, &f.phi, &h, &h_s, c.d, c.phi_deposit);
        moving.push(regions::averages(g, &f, &region, &c));
        let (x_g, y_g) = centre_of_mass(g, &f.phi);
        let x_f_diag = (0..n_diag)
            .find(|&r| (dt[r] - f.t).abs() <= eps_t)
            .map_or(f64::NAN, |r| dxf[r]);
        rows.push(SnapshotRow {
            t: f.t,
            x_f: crate::diagnostics::front_one_grain(g, &h, c.d),
            x_trace: trace_extent(g, &phi, c.phi_deposit),
            h_wall: h[0],
            h_max: h.iter().copied().fold(0.0, f64::max),
            x_g,
            y_g,
            x_f_diagnostics: x_f_diag,
        });
        if k == deposit_idx {
            deposit = Some((f.t, deposit::deposit(g, &h, c.d)));
        }
        if sample_idx.contains(&k) {
            // candidate samples: interior grain cells, filtered by h_s(x) once it is known
            let mut cand = Vec::new();
            for j in 0..g.ny() {
                for i in 0..g.nx() {
                    let cell = g.cell(i, j);
                    if !regions::is_grain(f.phi[cell], c.phi_deposit)
                        || !regions::interior(g, i, j, &h, c.d)
                    {
                        continue;
                    }
                    if let Some(l) = rheology::local(&f, cell, &c) {
                        cand.push((cell, g.y.c(j) - y0, l, f.speed[cell] >= v_thr));
                    }
                }
            }
            candidates.push((k, cand));
        }
        profiles.push((f.t, h, h_s));
    }
    let deposit = deposit.ok_or_else(|| Error::Other("no deposit snapshot".into()))?;
    let h_static = regions::static_height(g, &static_all);
    let mk: Vec<f64> = moving.iter().map(|m| m.k).collect();
    let mp: Vec<f64> = moving.iter().map(|m| m.phi).collect();
    let stages = regions::stages(&times, &mk, &mp, run.kind == RunKind::TwoPhase);
    let mut samples = Vec::new();
    for (k, cand) in candidates {
        for (cell, y, l, mov) in cand {
            let i = cell % g.nx();
            if y > h_static[i] {
                samples.push(Sample {
                    t: times[k],
                    x: g.x.c(i) - x0,
                    y,
                    moving: mov,
                    local: l,
                });
            }
        }
    }
    let sample_times = sample_idx.iter().map(|&k| times[k]).collect();
    let bins: Vec<(NumberKind, Vec<Bin>)> = NumberKind::ALL
        .iter()
        .map(|&n| {
            (
                n,
                rheology::bin_samples(&samples, n, rheology::BINS_PER_DECADE),
            )
        })
        .collect();
    let out_dir = opts.out.clone().unwrap_or_else(|| run_dir.join("analysis"));
    let mut a = Analysis {
        out_dir,
        column,
        time_scales,
        arrest,
        deposit,
        v_ref,
        v_thr,
        rows,
        profiles,
        h_static,
        moving,
        stages,
        sample_times,
        samples,
        bins,
        dem: None,
        run,
    };
    if let Some(curve) = dem_curve {
        a.dem = Some(dem::distance(a.bins_in(curve.number), &curve));
    }
    report::write(&a)?;
    Ok(a)
}
