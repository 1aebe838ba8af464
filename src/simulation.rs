//! A run: from a scene to a run directory (see [`crate::writers`] for its layout).
//!
//! The loop takes adaptive steps ([`crate::timestepper`]), lands exactly on the output times,
//! writes one diagnostics row per step, a snapshot and a checkpoint at every output time, a
//! checkpoint every `output.checkpoint_every_s` wall seconds, and `summary.json` at the end.
//! `restart` continues from the run directory's checkpoint, keeping the snapshots and the
//! diagnostics rows up to the checkpoint time. The checks of [`crate::run_dir`] come first: a
//! restart's scene is the checkpoint's, up to the keys a continuation may change, and a fresh run
//! does not write into a directory that holds a run unless told to replace it (`overwrite`).

use crate::diagnostics::{self, ArrestTracker};
use crate::error::{Error, Result};
use crate::linsolve::SolverStats;
use crate::operators::velocity_c;
use crate::scene::{InitialPressure, Scene};
use crate::state::State;
use crate::timestepper::{StepReport, Stepper};
use crate::writers::csv::{CsvSeries, walls_csv};
use crate::writers::vtk::{CellArray, write_vtu};
use crate::writers::{PvdSeries, atomic_write};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// a progress bar on a terminal, plain lines otherwise
    Auto,
    /// plain lines every few seconds
    Lines,
    Quiet,
}

#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    /// continue the run in `out_dir` from its checkpoint
    pub restart: bool,
    /// replace the run `out_dir` holds (remove the files a run writes first:
    /// [`crate::run_dir::remove_run`]); without it a fresh run refuses a directory holding one
    pub overwrite: bool,
    pub progress: Progress,
}

/// The numbers of a finished run (written as summary.json).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub scene: String,
    pub name: String,
    pub cells: usize,
    pub nx: usize,
    pub ny: usize,
    pub steps: u64,
    #[serde(deserialize_with = "nan_if_null")]
    pub t_end: f64,
    pub completed: bool,
    pub stop_reason: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub wall_time_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub cpu_time_s: f64,
    /// peak resident set size, MiB ([`cpu_and_rss`])
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_rss_mb: f64,
    /// CPU microseconds per cell and step
    #[serde(deserialize_with = "nan_if_null")]
    pub us_per_cell_step: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub max_mass_error: f64,
    /// grain mass that left through outlets (kg per unit depth)
    #[serde(deserialize_with = "nan_if_null")]
    pub grain_outflow: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub phi_min: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub phi_max: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub max_momentum_residual: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub max_pressure_residual: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub momentum_iters_per_solve: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub pressure_iters_per_solve: f64,
    pub momentum_factorisations: u64,
    pub pressure_factorisations: u64,
    /// the preconditioner of each system at the end of the run (what `precond = "auto"` chose)
    #[serde(default)]
    pub momentum_precond: String,
    #[serde(default)]
    pub pressure_precond: String,
    /// solves preconditioned by the multigrid (both systems)
    #[serde(default)]
    pub multigrid_solves: u64,
    /// `auto`'s switches from the multigrid to the factor after a failed solve (both systems)
    #[serde(default)]
    pub precond_switches: u64,
    /// momentum factorisations through the eliminated fluid block (two-phase;
    /// [`crate::linsolve::Elimination`])
    #[serde(default)]
    pub momentum_eliminated: u64,
    /// the mean fraction of its matrix's unknowns that a factorisation through a core kept
    /// (two-phase: the grains' unknowns that couple; 1 without a core,
    /// [`crate::linsolve::SpdSolver::set_reducible`]), and the cores' symbolic analyses (both
    /// systems)
    #[serde(default = "one")]
    pub momentum_core_fraction: f64,
    #[serde(default = "one")]
    pub pressure_core_fraction: f64,
    #[serde(default)]
    pub core_rebuilds: u64,
    /// the largest Cholesky factor of each system over the run (its values, MB; 0 on the
    /// multigrid): what `precond = "auto"` compares with `factor_limit_mb`
    #[serde(default)]
    pub momentum_factor_mb: f64,
    #[serde(default)]
    pub pressure_factor_mb: f64,
    /// each system's symbolic analyses, and those that took nested dissection
    /// ([`crate::linsolve::FillOrdering`])
    #[serde(default)]
    pub momentum_analyses: u64,
    #[serde(default)]
    pub momentum_nested_analyses: u64,
    #[serde(default)]
    pub pressure_analyses: u64,
    #[serde(default)]
    pub pressure_nested_analyses: u64,
    #[serde(deserialize_with = "nan_if_null")]
    pub momentum_solve_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub momentum_factor_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub pressure_solve_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub pressure_factor_s: f64,
    pub rejected_steps: u64,
    /// solves (momentum and pressure together) accepted at the round-off floor rather than on
    /// their tolerance ([`crate::linsolve::BACKWARD_ERROR_FLOOR`])
    #[serde(flatten)]
    pub roundoff: crate::linsolve::RoundoffStats,
    #[serde(deserialize_with = "nan_if_null")]
    pub picard_iters_per_step: f64,
    /// steps whose Picard passes ended above `numerics.picard_tol` (counted where
    /// `picard_max_iters > 1`), and the largest and the geometric mean of the passes' last
    /// relative change ([`crate::diagnostics::PicardStats`]): the iteration error a result carries
    #[serde(default)]
    pub picard_unconverged_steps: u64,
    #[serde(default, deserialize_with = "nan_if_null")]
    pub picard_change_max: f64,
    #[serde(default, deserialize_with = "nan_if_null")]
    pub picard_change_geomean: f64,
    /// two-phase: the passes that solved the momentum to a forced tolerance
    /// (`numerics.picard_forcing`) rather than its `rel_tol`
    #[serde(default)]
    pub picard_forced_passes: u64,
    /// two-phase: the projections repeated on a final pass that the cap ended with tensions,
    /// to cut them (src/twophase/stepper.rs, step 5)
    #[serde(default)]
    pub picard_cut_projections: u64,
    /// largest fraction of flowing grain cells outside the well-posed range of mu(I)
    #[serde(deserialize_with = "nan_if_null")]
    pub max_ill_posed_fraction: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collapse: Option<CollapseSummary>,
    /// the scene's warnings ([`crate::scene::Scene::warnings`])
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl Summary {
    /// The passes' convergence of the run ([`crate::diagnostics::PicardStats`]).
    pub fn set_picard(&mut self, p: &crate::diagnostics::PicardStats) {
        self.picard_unconverged_steps = p.unconverged;
        self.picard_change_max = p.change_max;
        self.picard_change_geomean = p.geomean();
        self.picard_forced_passes = p.forced;
        self.picard_cut_projections = p.cut;
    }

    /// The round-off-accepted solves of the momentum and pressure solvers together.
    pub fn set_roundoff(&mut self, ms: &SolverStats, ps: &SolverStats) {
        self.roundoff = ms.roundoff.merged(&ps.roundoff);
    }

    /// The preconditioners in use at the end (with `auto`, what it chose) and, over the whole
    /// run, the multigrid's solves, `auto`'s switches and the eliminated momentum factorisations.
    pub fn set_preconds(
        &mut self,
        mom: &crate::linsolve::SpdSolver,
        press: &crate::linsolve::SpdSolver,
        ms: &SolverStats,
        ps: &SolverStats,
    ) {
        self.momentum_precond = mom.precond().name().into();
        self.pressure_precond = press.precond().name().into();
        self.multigrid_solves = ms.multigrid_solves + ps.multigrid_solves;
        self.precond_switches = ms.precond_switches + ps.precond_switches;
        self.momentum_eliminated = ms.eliminated_factorisations;
        self.momentum_core_fraction = ms.core_fraction();
        self.pressure_core_fraction = ps.core_fraction();
        self.core_rebuilds = ms.core_rebuilds + ps.core_rebuilds;
        self.momentum_factor_mb = ms.factor_mb_max;
        self.pressure_factor_mb = ps.factor_mb_max;
        self.momentum_analyses = ms.analyses;
        self.momentum_nested_analyses = ms.nested_analyses;
        self.pressure_analyses = ps.analyses;
        self.pressure_nested_analyses = ps.nested_analyses;
    }
}

/// Collapse numbers (lengths in units of the scene, times in seconds).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct CollapseSummary {
    #[serde(deserialize_with = "nan_if_null")]
    pub l_i: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub h_i: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub d: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub phi_deposit: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub e_kin_peak: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub t_e_kin_peak: f64,
    /// first time after the kinetic-energy peak with E < 1 % of the peak (NaN if not reached)
    #[serde(deserialize_with = "nan_if_null")]
    pub t_stop: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub runout: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub final_height: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub runout_trace: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub h_wall: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub deposit_slope: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub t95: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub runout_end: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub final_height_end: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub runout_trace_end: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub h_wall_end: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub deposit_slope_end: f64,
    /// the grains' centre of mass (m) at t_stop and at the end: a measure that converges where
    /// the fronts do not (a deposit a few cells thick: validation/rondon/README.md finding 6)
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub x_g: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub x_g_end: f64,
    #[serde(default = "nan", deserialize_with = "nan_if_null")]
    pub y_g_end: f64,
}

/// The default of a number that a summary written before it existed did not record.
fn nan() -> f64 {
    f64::NAN
}

/// The default of a fraction that a summary written before it existed did not record.
fn one() -> f64 {
    1.0
}

/// `null` (how serde_json writes NaN) reads back as NaN.
pub(crate) fn nan_if_null<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<f64, D::Error> {
    use serde::Deserialize;
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

const COLUMNS: &[&str] = &[
    "t",
    "dt",
    "step",
    "x_f",
    "x_trace",
    "h_wall",
    "h_max",
    "X_g",
    "Y_g",
    "E_kin",
    "E_pot",
    "grain_mass",
    "mass_error",
    "grain_outflow",
    "phi_min",
    "phi_max",
    "u_max",
    "courant",
    "momentum_iters",
    "momentum_residual",
    "pressure_iters",
    "pressure_residual",
    "momentum_factorised",
    "pressure_factorised",
    "picard_iters",
    "picard_change",
    "retries",
    "ill_posed_fraction",
    "wall_s",
];

/// CPU seconds (user + system) of this process so far and its peak RSS in MiB, from getrusage
/// (`ru_maxrss`, KiB on Linux, / 1024: the count that `/usr/bin/time`'s `%M` prints in KiB; the
/// records in validation/ quote that count / 1000 as MB, 2.4 % above this one).
pub fn cpu_and_rss() -> (f64, f64) {
    // SAFETY: getrusage writes into the struct we pass.
    unsafe {
        let mut r: libc::rusage = std::mem::zeroed();
        if libc::getrusage(libc::RUSAGE_SELF, &mut r) != 0 {
            return (f64::NAN, f64::NAN);
        }
        let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
        (t(r.ru_utime) + t(r.ru_stime), r.ru_maxrss as f64 / 1024.0)
    }
}

/// What a run carries across a restart, stored in the checkpoint header.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Carry {
    #[serde(deserialize_with = "nan_if_null")]
    outflow_mass: f64,
    #[serde(deserialize_with = "nan_if_null")]
    max_mass_error: f64,
    #[serde(deserialize_with = "nan_if_null")]
    phi_min: f64,
    #[serde(deserialize_with = "nan_if_null")]
    phi_max: f64,
    #[serde(deserialize_with = "nan_if_null")]
    max_momentum_residual: f64,
    #[serde(deserialize_with = "nan_if_null")]
    max_pressure_residual: f64,
    rejected_steps: u64,
    #[serde(deserialize_with = "nan_if_null")]
    max_ill_posed_fraction: f64,
    picard_total: u64,
    #[serde(default)]
    picard: crate::diagnostics::PicardStats,
    momentum: SolverStats,
    pressure: SolverStats,
    #[serde(deserialize_with = "nan_if_null")]
    cpu_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    wall_s: f64,
    arrest: ArrestTracker,
    /// the next output time (accumulated, so that a restart lands on the same times)
    #[serde(default, deserialize_with = "nan_if_null")]
    next_out: f64,
    /// the friction walls' rate factors of the last iterate (a restart goes on with them)
    #[serde(default)]
    wall_scale: Vec<f64>,
    /// `precond = "auto"`'s choice for the momentum and the pressure (a restart goes on with it)
    #[serde(default)]
    auto_choice: [Option<crate::linsolve::Precond>; 2],
}

/// The front series of a collapse summary rebuilt from the rows of a diagnostics.csv with the
/// columns `columns` (its `t` and `x_f`): the times and the front's distance beyond `x_col`, the
/// column's edge (shared by the restarts of both run kinds). Rows that do not read are skipped.
pub(crate) fn front_series(path: &Path, columns: &[&str], x_col: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut t, mut x) = (Vec::new(), Vec::new());
    let k_xf = columns.iter().position(|c| *c == "x_f").unwrap_or(0);
    if let Ok(text) = std::fs::read_to_string(path) {
        for line in text.lines().skip(1) {
            let v: Vec<f64> = line
                .split(',')
                .map(|s| s.parse().unwrap_or(f64::NAN))
                .collect();
            if v.len() == columns.len() {
                t.push(v[0]);
                x.push(v[k_xf] - x_col);
            }
        }
    }
    (t, x)
}

/// The collapse numbers of a run from its last phi, the arrest tracker and the front series
/// (`front_x` the front's distance beyond the column, x_f - x_0 - L_i); `geom` = (L_i, H_i, d,
/// phi_deposit). Shared by the one-velocity and the two-phase run loops.
pub(crate) fn collapse_summary(
    g: &crate::grid::Grid,
    phi: &crate::field::CellField,
    geom: (f64, f64, f64, f64),
    arrest: &ArrestTracker,
    front_t: &[f64],
    front_x: &[f64],
) -> CollapseSummary {
    let (l_i, h_i, d, phi_dep) = geom;
    let x0 = g.x.node(0);
    let h_end = diagnostics::layer_thickness(g, phi, phi_dep);
    let xf_end = diagnostics::front_one_grain(g, &h_end, d);
    let hmax_end = h_end.iter().copied().fold(0.0, f64::max);
    let slope = |xf: f64, hmax: f64, h: &[f64]| hmax / (xf - diagnostics::plateau_end(g, h));
    let moments =
        diagnostics::grain_moments(g, phi, &crate::field::FaceVelocity::zeros(g), 1.0, 0.0);
    // the centre of mass of a layer-thickness profile (h is the column integral of phi)
    let x_g_of = |h: &[f64]| {
        let (mut m, mut mx) = (0.0, 0.0);
        for (i, &hi) in h.iter().enumerate() {
            m += hi * g.x.w(i);
            mx += hi * g.x.w(i) * g.x.c(i);
        }
        mx / m
    };
    let mut c = CollapseSummary {
        l_i,
        h_i,
        d,
        phi_deposit: phi_dep,
        e_kin_peak: arrest.peak,
        t_e_kin_peak: arrest.t_peak,
        runout_end: (xf_end - x0 - l_i) / l_i,
        final_height_end: hmax_end / l_i,
        runout_trace_end: (diagnostics::trace_extent(g, phi, phi_dep) - x0 - l_i) / l_i,
        h_wall_end: h_end[0] / l_i,
        deposit_slope_end: slope(xf_end, hmax_end, &h_end),
        x_g: f64::NAN,
        x_g_end: moments.x_g,
        y_g_end: moments.y_g,
        t_stop: f64::NAN,
        runout: f64::NAN,
        final_height: f64::NAN,
        runout_trace: f64::NAN,
        h_wall: f64::NAN,
        deposit_slope: f64::NAN,
        t95: f64::NAN,
    };
    if let Some((t, xf, hmax, h)) = &arrest.arrest {
        c.t_stop = *t;
        c.runout = (xf - x0 - l_i) / l_i;
        c.final_height = hmax / l_i;
        c.h_wall = h[0] / l_i;
        c.deposit_slope = slope(*xf, *hmax, h);
        c.x_g = x_g_of(h);
        // the trace at t_stop is not kept; the end value is reported
        c.runout_trace = f64::NAN;
        c.t95 = diagnostics::first_crossing(front_t, front_x, 0.95 * (xf - x0 - l_i));
    }
    c
}

struct Snapshots {
    dir: PathBuf,
    series: PvdSeries,
    next_index: usize,
}

struct Runner<'a> {
    scene: &'a Scene,
    /// the resolved scene (scene.resolved.toml), recorded in every checkpoint
    resolved: String,
    stepper: Stepper,
    out: PathBuf,
    snaps: Snapshots,
    csv: CsvSeries,
    rejected_csv: CsvSeries,
    /// `walls.csv` and the time of its last rows (scenes with a friction wall)
    walls_csv: Option<(CsvSeries, f64)>,
    mass0: f64,
    outflow_mass: f64,
    collapse: Option<(f64, f64, f64, f64)>, // l_i, h_i, d, phi_dep
    arrest: ArrestTracker,
    front_t: Vec<f64>,
    front_x: Vec<f64>,
    t0: Instant,
    summary: Summary,
    picard_total: u64,
    picard: crate::diagnostics::PicardStats,
    /// statistics of the segments before a restart
    before: Carry,
    next_out: f64,
    cpu0: f64,
}

impl Runner<'_> {
    /// The run's totals so far (all segments).
    fn carry(&self) -> Carry {
        let s = &self.summary;
        let (cpu, _) = cpu_and_rss();
        Carry {
            outflow_mass: self.outflow_mass,
            max_mass_error: s.max_mass_error,
            phi_min: s.phi_min,
            phi_max: s.phi_max,
            max_momentum_residual: s.max_momentum_residual,
            max_pressure_residual: s.max_pressure_residual,
            rejected_steps: s.rejected_steps,
            max_ill_posed_fraction: s.max_ill_posed_fraction,
            picard_total: self.picard_total,
            picard: self.picard,
            momentum: self.before.momentum.merged(&self.stepper.mom_solver.stats),
            pressure: self.before.pressure.merged(&self.stepper.p_solver.stats),
            cpu_s: self.before.cpu_s + cpu - self.cpu0,
            wall_s: self.before.wall_s + self.t0.elapsed().as_secs_f64(),
            arrest: self.arrest.clone(),
            next_out: self.next_out,
            wall_scale: self.stepper.walls.saved_scale(),
            auto_choice: [
                self.stepper.mom_solver.auto_choice(),
                self.stepper.p_solver.auto_choice(),
            ],
        }
    }

    fn checkpoint(&self, state: &State, path: &Path) -> Result<()> {
        let carry = serde_json::to_value(self.carry()).unwrap_or(serde_json::Value::Null);
        state.write_checkpoint_with(&self.stepper.model.grid, path, carry, Some(&self.resolved))
    }

    fn write_snapshot(&mut self, state: &State) -> Result<()> {
        if let Some((csv, last)) = self.walls_csv.as_mut().filter(|(_, t)| *t != state.t) {
            self.stepper.evaluate_fields(state);
            self.stepper
                .walls
                .write_rows(&self.stepper.model.grid, state.t, csv)?;
            *last = state.t;
        }
        if !self.scene.spec.output.vtk {
            return Ok(());
        }
        self.stepper.evaluate_fields(state);
        let g = &self.stepper.model.grid;
        let (ux, uy) = velocity_c(g, &state.u);
        let r = &self.stepper.rheo;
        let rho = self.stepper.model.density(&state.phi);
        let arrays = [
            CellArray::scalar("phi", state.phi.as_slice()),
            CellArray::vector2("velocity", ux.as_slice(), uy.as_slice()),
            CellArray::scalar("pressure", state.p.as_slice()),
            CellArray::scalar("granular_pressure", r.p_s.as_slice()),
            CellArray::scalar("viscosity", r.eta.as_slice()),
            CellArray::scalar("shear_rate", self.stepper.gammadot.as_slice()),
            CellArray::scalar("inertial_number", r.inertial.as_slice()),
            CellArray::scalar("friction", r.mu.as_slice()),
            CellArray::scalar("density", rho.as_slice()),
        ];
        let name = format!("snap_{:05}.vtu", self.snaps.next_index);
        let path = self.snaps.dir.join(&name);
        write_vtu(
            &path,
            g,
            &arrays,
            &format!("t = {:.9e}", state.t),
            self.scene.spec.output.vtk_options,
        )?;
        self.snaps
            .series
            .entries
            .push((state.t, format!("snapshots/{name}")));
        self.snaps.series.write(&self.out.join("series.pvd"))?;
        self.snaps.next_index += 1;
        Ok(())
    }

    fn record(&mut self, state: &State, rep: &StepReport) -> Result<()> {
        let g = &self.stepper.model.grid;
        let gmag =
            (self.stepper.model.gravity[0].powi(2) + self.stepper.model.gravity[1].powi(2)).sqrt();
        let rho_s = self.stepper.model.grains.map_or(0.0, |gr| gr.rho_s);
        let mo = diagnostics::grain_moments(g, &state.phi, &state.u, rho_s, gmag);
        self.outflow_mass += rho_s * rep.grain_outflow;
        // grains that left through an outlet are accounted for: the rest is the conservation error
        let mass_err = if self.mass0 > 0.0 {
            (mo.mass + self.outflow_mass - self.mass0).abs() / self.mass0
        } else {
            0.0
        };
        let (mut xf, mut xt, mut hw, mut hm) = (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
        if let Some((l_i, _, d, phi_dep)) = self.collapse {
            let h = diagnostics::layer_thickness(g, &state.phi, phi_dep);
            xf = diagnostics::front_one_grain(g, &h, d);
            xt = diagnostics::trace_extent(g, &state.phi, phi_dep);
            hw = h[0];
            hm = h.iter().copied().fold(0.0, f64::max);
            self.arrest.update(state.t, mo.e_kin, xf, &h);
            self.front_t.push(state.t);
            self.front_x.push(xf - g.x.node(0) - l_i);
        }
        let ill = if self.stepper.rheo.flowing_cells > 0 {
            self.stepper.rheo.ill_posed_cells as f64 / self.stepper.rheo.flowing_cells as f64
        } else {
            0.0
        };
        let s = &mut self.summary;
        s.max_mass_error = s.max_mass_error.max(mass_err);
        s.grain_outflow = self.outflow_mass;
        s.phi_min = s.phi_min.min(state.phi.min());
        s.phi_max = s.phi_max.max(state.phi.max());
        s.max_momentum_residual = s.max_momentum_residual.max(rep.momentum_residual);
        s.max_pressure_residual = s.max_pressure_residual.max(rep.pressure_residual);
        s.rejected_steps += rep.retries as u64;
        s.max_ill_posed_fraction = s.max_ill_posed_fraction.max(ill);
        self.picard_total += rep.picard_iters as u64;
        self.picard.add(
            rep.picard_change,
            self.stepper.num.picard_max_iters,
            self.stepper.num.picard_tol,
        );
        let row = [
            state.t,
            rep.dt,
            state.step as f64,
            xf,
            xt,
            hw,
            hm,
            mo.x_g,
            mo.y_g,
            mo.e_kin,
            mo.e_pot,
            mo.mass,
            mass_err,
            self.outflow_mass,
            state.phi.min(),
            state.phi.max(),
            state.u.max_abs(),
            rep.courant,
            rep.momentum_iters as f64,
            rep.momentum_residual,
            rep.pressure_iters as f64,
            rep.pressure_residual,
            rep.momentum.factorised as u8 as f64,
            rep.pressure.factorised as u8 as f64,
            rep.picard_iters as f64,
            rep.picard_change,
            rep.retries as f64,
            ill,
            self.t0.elapsed().as_secs_f64(),
        ];
        self.csv.row(&row)
    }

    fn finish(&mut self, state: &State, completed: bool, reason: &str) -> Result<Summary> {
        let (_, rss) = cpu_and_rss();
        let total = self.carry();
        let cpu = total.cpu_s;
        let g = &self.stepper.model.grid;
        let ms: SolverStats = total.momentum;
        let ps: SolverStats = total.pressure;
        let s = &mut self.summary;
        s.steps = state.step;
        s.t_end = state.t;
        s.completed = completed;
        s.stop_reason = reason.to_string();
        s.wall_time_s = total.wall_s;
        s.cpu_time_s = cpu;
        s.peak_rss_mb = rss;
        s.us_per_cell_step = if state.step > 0 {
            cpu * 1e6 / (state.step as f64 * g.ncells() as f64)
        } else {
            0.0
        };
        s.momentum_iters_per_solve = ms.mean_iterations();
        s.pressure_iters_per_solve = ps.mean_iterations();
        s.momentum_factorisations = ms.factorisations;
        s.pressure_factorisations = ps.factorisations;
        s.set_preconds(&self.stepper.mom_solver, &self.stepper.p_solver, &ms, &ps);
        s.momentum_solve_s = ms.solve_seconds;
        s.momentum_factor_s = ms.factor_seconds;
        s.pressure_solve_s = ps.solve_seconds;
        s.pressure_factor_s = ps.factor_seconds;
        s.set_roundoff(&ms, &ps);
        s.set_picard(&self.picard);
        s.picard_iters_per_step = if state.step > 0 {
            self.picard_total as f64 / state.step as f64
        } else {
            0.0
        };
        if let Some(geom) = self.collapse {
            s.collapse = Some(collapse_summary(
                g,
                &state.phi,
                geom,
                &self.arrest,
                &self.front_t,
                &self.front_x,
            ));
        }
        let json = serde_json::to_string_pretty(&*s)
            .map_err(|e| Error::output(self.out.join("summary.json"), e))?;
        atomic_write(&self.out.join("summary.json"), json.as_bytes())?;
        Ok(s.clone())
    }
}

/// Run a scene into `opts.out_dir`.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Summary> {
    crate::run_dir::check(scene, opts)?;
    if scene.spec.two_phase.is_some() {
        return crate::twophase::run::run(scene, opts);
    }
    let out = opts.out_dir.clone();
    let model = scene.model()?;
    let grid = model.grid.clone();
    let mut stepper = Stepper::new(model, scene.spec.numerics);
    crate::run_dir::open(opts)?;
    let ckpt_path = out.join("checkpoint.bin");
    let mut state;
    let restarting = opts.restart;
    let mut before = Carry::default();
    if restarting {
        let (s, carry) = State::read_checkpoint_with(&grid, &ckpt_path)?;
        state = s;
        if let Ok(c) = serde_json::from_value::<Carry>(carry) {
            before = c;
        }
        if before.wall_scale.len() == stepper.walls.nodes.len() {
            stepper.walls.restore_scale(before.wall_scale.clone());
        }
        stepper.mom_solver.resume_auto_choice(before.auto_choice[0]);
        stepper.p_solver.resume_auto_choice(before.auto_choice[1]);
    } else {
        let phi = scene.initial_phi(&grid);
        let p = match scene.spec.initial.pressure {
            InitialPressure::Hydrostatic => stepper.model.hydrostatic_pressure(&phi),
            InitialPressure::Zero => crate::field::CellField::zeros(&grid),
        };
        state = State::new(&grid, phi, p);
    }
    let resolved = scene.resolved_toml();
    atomic_write(&out.join("scene.resolved.toml"), resolved.as_bytes())?;
    let init_phi = scene.initial_phi(&grid);
    let rho_s = stepper.model.grains.map_or(0.0, |g| g.rho_s);
    let mass0 = diagnostics::grain_moments(
        &grid,
        &init_phi,
        &crate::field::FaceVelocity::zeros(&grid),
        rho_s,
        0.0,
    )
    .mass;
    let collapse = scene.spec.collapse.as_ref().map(|c| {
        let d = stepper.model.grains.map_or(0.0, |g| g.d);
        (
            c.l_i,
            c.h_i,
            d,
            c.phi_deposit.unwrap_or_else(|| init_phi.max()),
        )
    });
    let (series, csv) = if restarting {
        let mut series = PvdSeries::read(&out.join("series.pvd")).unwrap_or_default();
        series
            .entries
            .retain(|(t, _)| *t <= state.t * (1.0 + 1e-12));
        (
            series,
            CsvSeries::resume(&out.join("diagnostics.csv"), COLUMNS, state.t)?,
        )
    } else {
        (
            PvdSeries::default(),
            CsvSeries::create(&out.join("diagnostics.csv"), COLUMNS)?,
        )
    };
    let next_index = series.entries.len();
    let stepper_walls_empty = stepper.walls.is_empty();
    let mut runner = Runner {
        scene,
        resolved,
        stepper,
        out: out.clone(),
        snaps: Snapshots {
            dir: out.join("snapshots"),
            series,
            next_index,
        },
        csv,
        rejected_csv: CsvSeries::rejections(
            &out.join("rejections.csv"),
            restarting.then_some(state.t),
        )?,
        walls_csv: walls_csv(
            &out.join("walls.csv"),
            !stepper_walls_empty,
            restarting.then_some(state.t),
        )?,
        mass0,
        outflow_mass: 0.0,
        collapse,
        arrest: ArrestTracker::new(0.01),
        front_t: Vec::new(),
        front_x: Vec::new(),
        t0: Instant::now(),
        summary: Summary {
            scene: scene.file.display().to_string(),
            name: scene.spec.scene.name.clone(),
            cells: grid.ncells(),
            nx: grid.nx(),
            ny: grid.ny(),
            phi_min: f64::INFINITY,
            phi_max: f64::NEG_INFINITY,
            warnings: scene.warnings(),
            ..Default::default()
        },
        picard_total: 0,
        picard: Default::default(),
        before: Carry::default(),
        next_out: 0.0,
        cpu0: cpu_and_rss().0,
    };
    if restarting {
        let s = &mut runner.summary;
        s.max_mass_error = before.max_mass_error;
        s.phi_min = before.phi_min;
        s.phi_max = before.phi_max;
        s.max_momentum_residual = before.max_momentum_residual;
        s.max_pressure_residual = before.max_pressure_residual;
        s.rejected_steps = before.rejected_steps;
        s.max_ill_posed_fraction = before.max_ill_posed_fraction;
        s.grain_outflow = before.outflow_mass;
        runner.outflow_mass = before.outflow_mass;
        runner.picard_total = before.picard_total;
        runner.picard = before.picard;
        runner.arrest = before.arrest.clone();
        runner.before = before;
        if let Some((l_i, ..)) = runner.collapse {
            (runner.front_t, runner.front_x) =
                front_series(&out.join("diagnostics.csv"), COLUMNS, grid.x.node(0) + l_i);
        }
    } else {
        runner.write_snapshot(&state)?;
    }
    let time = &scene.spec.time;
    let output = &scene.spec.output;
    let resume_out = runner.before.next_out;
    let mut next_out = if restarting && resume_out.is_finite() && resume_out > state.t {
        resume_out
    } else {
        output.next_output_after(time.t_end, state.t + 1e-12 * time.t_end)
    };
    runner.next_out = next_out;
    // the last step landed on an output time (a restart from the checkpoint written there, too)
    let mut landed = restarting && output.land && output.is_output_time(time.t_end, state.t);
    let dt_init = time.dt_init.unwrap_or(crate::scene::dry_default_dt_init(
        scene.spec.numerics.cfl,
        &runner.stepper.model,
    ));
    let mut last_ckpt = Instant::now();
    let bar = make_bar(opts.progress, time.t_end);
    let mut last_line = Instant::now();
    let mut reason = String::from("t_end reached");
    let mut completed = true;
    let eps = 1e-12 * time.t_end;
    let stop_after_rest = scene.spec.collapse.as_ref().and_then(|c| c.stop_after_rest);
    while state.t < time.t_end - eps {
        if let Some(m) = time.max_steps {
            if state.step >= m {
                reason = format!("max_steps = {m} reached");
                break;
            }
        }
        let dt_prev = crate::timestepper::dt_to_grow_from(&runner.stepper.num, state.dt, landed);
        let dt = crate::timestepper::land_on(
            state.t,
            runner
                .stepper
                .propose_dt_from(&state, dt_prev, time.dt_max, dt_init),
            output.landing_target(time.t_end, next_out),
            eps,
        );
        let u_old = state.u.clone();
        let advanced = runner.stepper.advance(&mut state, dt);
        runner
            .rejected_csv
            .rejected(&mut runner.stepper.rejections)?;
        let rep = match advanced {
            Ok(r) => r,
            Err(e) => {
                if let Some(b) = &bar {
                    b.abandon();
                }
                let _ = runner.finish(&state, false, &e.to_string());
                let _ = runner.checkpoint(&state, &ckpt_path);
                return Err(e);
            }
        };
        runner.record(&state, &rep)?;
        let at_output = state.t >= next_out - eps;
        // the steps grow back from a landing step (not from one that only passed the time)
        landed = at_output && output.land;
        if at_output {
            runner.write_snapshot(&state)?;
            runner.checkpoint(&state, &ckpt_path)?;
            last_ckpt = Instant::now();
            // past every output time the step reached (more than one when it does not land)
            next_out = output.next_output_after(time.t_end, next_out.max(state.t));
            runner.next_out = next_out;
        } else if last_ckpt.elapsed().as_secs_f64() > scene.spec.output.checkpoint_every_s {
            runner.checkpoint(&state, &ckpt_path)?;
            last_ckpt = Instant::now();
        }
        if let Some(b) = &bar {
            b.set_position(((state.t / time.t_end) * 1e6) as u64);
            b.set_message(format!(
                "t = {:.4e}  dt = {:.3e}  step {}",
                state.t, rep.dt, state.step
            ));
        } else if opts.progress != Progress::Quiet && last_line.elapsed().as_secs_f64() > 5.0 {
            eprintln!(
                "t = {:.5e} / {:.5e}  dt = {:.3e}  step {}  wall {:.1} s",
                state.t,
                time.t_end,
                rep.dt,
                state.step,
                runner.t0.elapsed().as_secs_f64()
            );
            last_line = Instant::now();
        }
        if let Some(tol) = time.steady_tol {
            let mut du: f64 = 0.0;
            for k in 0..u_old.x.len() {
                du = du.max((state.u.x[k] - u_old.x[k]).abs());
            }
            for k in 0..u_old.y.len() {
                du = du.max((state.u.y[k] - u_old.y[k]).abs());
            }
            let umax = state.u.max_abs();
            if umax > 0.0 && du / (rep.dt * umax) < tol {
                reason = format!(
                    "steady: max|du|/(dt max|u|) = {:.3e} < {tol:.1e}",
                    du / (rep.dt * umax)
                );
                break;
            }
        }
        if let Some(hold) = stop_after_rest.filter(|&h| runner.arrest.at_rest_for(state.t) >= h) {
            reason = format!(
                "at rest: E_kin below 1 % of its peak for {:.4e} s (collapse.stop_after_rest = {hold})",
                runner.arrest.at_rest_for(state.t)
            );
            break;
        }
    }
    if let Some(b) = &bar {
        b.finish();
    }
    if runner.snaps.series.entries.last().map(|e| e.0) != Some(state.t) {
        runner.write_snapshot(&state)?;
    }
    runner.checkpoint(&state, &ckpt_path)?;
    if !state.all_finite() {
        completed = false;
    }
    runner.finish(&state, completed, &reason)
}

fn make_bar(p: Progress, t_end: f64) -> Option<indicatif::ProgressBar> {
    if p != Progress::Auto || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(1_000_000);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {percent:>3}%  {msg}  [{elapsed_precise} < {eta_precise}]",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let _ = t_end;
    Some(b)
}

/// Read a finished run's summary.
pub fn read_summary(dir: &Path) -> Result<Summary> {
    let p = dir.join("summary.json");
    let text = std::fs::read_to_string(&p).map_err(|e| Error::output(&p, e))?;
    serde_json::from_str(&text).map_err(|e| Error::output(&p, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::CellField;
    use crate::grid::{Axis, Grid};

    /// The summary's centres of mass: from the field at the end and from the arrest's
    /// layer-thickness profile, the same number on a stretched grid; NaN before an arrest.
    #[test]
    fn the_collapse_summary_centres_of_mass_agree_with_the_grain_moments() {
        let nodes: Vec<f64> = (0..=12)
            .map(|k| (k as f64 / 12.0).powf(1.3) * 3.0)
            .collect();
        let g = Grid::new(
            Axis::from_nodes(nodes, false).unwrap(),
            Axis::uniform(0.0, 1.0, 5, false).unwrap(),
        )
        .unwrap();
        let phi = CellField::from_fn(&g, |x, y| {
            if x < 1.7 && y < 0.6 {
                0.6 - 0.1 * x
            } else {
                0.0
            }
        });
        let m =
            diagnostics::grain_moments(&g, &phi, &crate::field::FaceVelocity::zeros(&g), 1.0, 0.0);
        let mut arrest = ArrestTracker::new(0.01);
        let geom = (1.0, 0.5, 0.01, 0.6);
        let before = collapse_summary(&g, &phi, geom, &arrest, &[], &[]);
        assert!((before.x_g_end - m.x_g).abs() < 1e-15 && (before.y_g_end - m.y_g).abs() < 1e-15);
        assert!(before.x_g.is_nan());
        let h = diagnostics::layer_thickness(&g, &phi, 0.6);
        arrest.arrest = Some((2.0, 1.7, 0.6, h));
        let after = collapse_summary(&g, &phi, geom, &arrest, &[], &[]);
        assert!(
            (after.x_g - m.x_g).abs() < 1e-12,
            "{} against {}",
            after.x_g,
            m.x_g
        );
        assert!(m.x_g > 0.5 && m.x_g < 1.0, "{}", m.x_g);
    }
}
