//! The run loop of a two-phase scene: adaptive dt, output times, diagnostics and probes rows
//! every step, VTK snapshots, summary.
//!
//! Output directory:
//!
//! * `snapshots/snap_NNNNN.vtu` + `series.pvd`: phi, both velocities, the pore pressure and its
//!   excess over the hydrostatic pressure of the fluid, the solid and critical pressures, the shear
//!   rate, mu, the number X of the rheology, tan psi, phi_eq, the solid shear and bulk viscosities
//!   and the contact flag (each file written atomically: a kill leaves every finished one readable);
//! * `diagnostics.csv`: one row per step ([`COLUMNS`]): grain volume and its error, phi bounds, both
//!   kinetic energies, the potential energy, the time integrals of each dissipation term and of the
//!   critical-pressure work, the energy budget, solver iterations and true residuals, Picard passes,
//!   and the grains' columns of the one-velocity runs (grain mass and outflow, one-grain front,
//!   trace, wall and largest heights, centre of mass, kinetic and potential energy of the grains
//!   with the cell-centred solid velocity), which validation/tools/check_run.py recomputes;
//! * `rejections.csv`: every rejected attempt of a step (start time, step, the dt tried, why);
//! * `wellposed.csv` (with `output.well_posedness`, the default): one row per output time
//!   ([`WELLPOSED_COLUMNS`]) from [`super::wellposed`], whose per-cell `wp_index` and `wp_growth`
//!   the snapshots carry;
//! * `probes.csv`: p_f, its excess, p_s, phi and both cell-centred velocities (`v_x`, `v_y` of the
//!   grains, `u_x`, `u_y` of the fluid) in the cell of each probe point of the scene, every step;
//! * `summary.json` and `scene.resolved.toml` (every closure and constant that produced the run);
//! * `checkpoint.bin` ([`super::checkpoint`]): written at every output time, every
//!   `output.checkpoint_every_s` wall seconds, at the end and when a step fails; `jackson2d run
//!   --restart` continues from it, keeping the snapshots and rows up to its time. Restarted with
//!   the same scene and `precond = "direct"`, a run goes on bit for bit as the uninterrupted one
//!   would; with the default factor reuse (its state is not checkpointed) the solves after the
//!   restart differ at round-off (SCENES.md, `[two_phase]`).

use super::stepper::{TwoPhaseReport, TwoPhaseState, TwoPhaseStepper};
use super::wellposed;
use crate::diagnostics::{
    ArrestTracker, PicardStats, front_one_grain, grain_moments, layer_thickness, trace_extent,
};
use crate::error::{Error, Result};
use crate::field::CellField;
use crate::linsolve::SolverStats;
use crate::operators::{velocity_at, velocity_c};
use crate::scene::Scene;
use crate::simulation::{
    CollapseSummary, RunOptions, Summary, collapse_summary, cpu_and_rss, front_series, nan_if_null,
};
use crate::writers::checkpoint;
use crate::writers::csv::{CsvSeries, walls_csv};
use crate::writers::vtk::{CellArray, write_vtu};
use crate::writers::{PvdSeries, atomic_write};
use std::time::Instant;

/// The columns of `wellposed.csv`, one row per output time ([`super::wellposed`]): the contact
/// cells analysed (with a pressure and a viscosity), those ill-posed (`wp_index` above
/// [`wellposed::ILL_POSED_INDEX`]) and their fraction, the largest index, the
/// largest growth rate of the grid's shortest wave (1/s) and that rate times the last step's dt.
pub const WELLPOSED_COLUMNS: &[&str] = &[
    "t",
    "dt",
    "analysed_cells",
    "ill_posed_cells",
    "ill_posed_fraction",
    "index_max",
    "growth_max",
    "growth_max_dt",
];

/// The columns of diagnostics.csv.
pub const COLUMNS: &[&str] = &[
    "t",
    "dt",
    "step",
    "grain_volume",
    "mass_error",
    "phi_min",
    "phi_max",
    "v_max",
    "u_max",
    "courant",
    "grain_mass",
    "grain_outflow",
    "x_f",
    "x_trace",
    "h_wall",
    "h_max",
    "X_g",
    "Y_g",
    "E_kin",
    "E_pot",
    "E_kin_solid",
    "E_kin_fluid",
    "E_pot_mixture",
    "D_solid_shear",
    "D_solid_bulk",
    "D_drag",
    "D_fluid_viscous",
    "D_wall_friction",
    "W_critical",
    "W_outlet",
    "E_budget",
    "W_gravity",
    "E_budget_work",
    "W_advection",
    "E_kin_mass",
    "W_pore",
    "W_tension",
    "R_identity",
    "contact_cells",
    "packing_limited",
    "released",
    "momentum_iters",
    "momentum_residual",
    "pressure_iters",
    "pressure_residual",
    "picard_iters",
    "picard_change",
    "retries",
    "cut_projections",
    "wall_s",
];

/// What a two-phase run carries across a restart, in its checkpoint's header.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Carry {
    /// grain volume that left through outlets (m2 per unit depth)
    #[serde(deserialize_with = "nan_if_null")]
    outflow_vol: f64,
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
    /// momentum and pressure iterations, Picard passes, retried steps
    reports: (usize, usize, usize, u64),
    /// the passes' convergence
    #[serde(default)]
    picard: PicardStats,
    arrest: ArrestTracker,
    momentum: SolverStats,
    pressure: SolverStats,
    #[serde(deserialize_with = "nan_if_null")]
    cpu_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    wall_s: f64,
    /// the next output time (accumulated, so that a restart lands on the same times)
    #[serde(deserialize_with = "nan_if_null")]
    next_out: f64,
    /// the grains' friction walls' rate factors of the last iterate (a restart goes on with them)
    #[serde(default)]
    wall_scale: Vec<f64>,
    /// `precond = "auto"`'s choice for the momentum and the pressure (a restart goes on with it)
    #[serde(default)]
    auto_choice: [Option<crate::linsolve::Precond>; 2],
    /// the factors' cores (momentum, pressure; [`crate::linsolve::CoreState`]): a restart
    /// factorises the same unknowns in the same order
    #[serde(default)]
    cores: [Vec<crate::linsolve::CoreState>; 2],
    /// the momentum's measured elimination ([`crate::linsolve::SpdSolver::elim_iters`]): a
    /// restart chooses the elimination as the uninterrupted run would
    #[serde(default)]
    elim_iters: Option<u32>,
}

/// Run a scene with `[two_phase]`; with `opts.restart`, continue the run in `opts.out_dir` from
/// its checkpoint (written at every output time, every `output.checkpoint_every_s` wall seconds,
/// at the end and when a step fails), keeping its snapshots and diagnostics up to that time.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Summary> {
    let out = opts.out_dir.clone();
    let snap_dir = out.join("snapshots");
    let model = scene
        .two_phase_model()?
        .ok_or_else(|| Error::Other("the scene has no [two_phase] table".into()))?;
    let grid = model.grid.clone();
    let p_top = match model.fluid_bc.top {
        crate::boundary::Wall::Outlet { pressure, .. } => pressure,
        _ => 0.0,
    };
    let mut st = TwoPhaseStepper::new(model, scene.spec.numerics)?;
    crate::run_dir::open(opts)?;
    let ckpt_path = out.join("checkpoint.bin");
    let phi0 = scene.initial_phi(&grid);
    let p_hyd = st.rest_pressures(&CellField::zeros(&grid), p_top).0;
    let phi_deposit = scene
        .spec
        .collapse
        .as_ref()
        .and_then(|c| c.phi_deposit)
        .unwrap_or_else(|| phi0.max())
        .max(1e-12);
    // the collapse numbers of summary.json, as the one-velocity runs compute them (the grains'
    // kinetic energy for the arrest)
    let geom = scene
        .spec
        .collapse
        .as_ref()
        .map(|c| (c.l_i, c.h_i, st.model.phys.d, phi_deposit));
    let restarting = opts.restart;
    let (mut s, before) = if restarting {
        let (s, carry) = TwoPhaseState::read_checkpoint(&grid, &ckpt_path)?;
        let c: Carry = serde_json::from_value(carry).map_err(|e| {
            checkpoint::bad(&ckpt_path, &format!("its run statistics do not read: {e}"))
        })?;
        (s, c)
    } else {
        let (p_f, p_s) = st.rest_pressures(&phi0, p_top);
        let c = Carry {
            phi_min: f64::INFINITY,
            phi_max: f64::NEG_INFINITY,
            arrest: ArrestTracker::new(0.01),
            next_out: f64::NAN,
            ..Default::default()
        };
        (TwoPhaseState::at_rest(&grid, phi0.clone(), p_f, p_s), c)
    };
    let mut arrest = before.arrest.clone();
    if restarting && before.wall_scale.len() == st.walls_s.nodes.len() {
        st.walls_s.restore_scale(before.wall_scale.clone());
    }
    st.mom_solver.resume_auto_choice(before.auto_choice[0]);
    st.p_solver.resume_auto_choice(before.auto_choice[1]);
    st.mom_solver.resume_cores(before.cores[0].clone());
    st.p_solver.resume_cores(before.cores[1].clone());
    st.mom_solver.resume_elim_iters(before.elim_iters);
    let (mut front_t, mut front_x) = (Vec::new(), Vec::new());
    let resolved = scene.resolved_toml();
    atomic_write(&out.join("scene.resolved.toml"), resolved.as_bytes())?;
    let probes = scene
        .spec
        .two_phase
        .as_ref()
        .map_or(Vec::new(), |t| t.probes.clone());
    let probe_cells: Vec<(usize, usize)> = probes
        .iter()
        .map(|p| (grid.x.locate(p[0]), grid.y.locate(p[1])))
        .collect();
    let mut probe_header = vec!["t".to_string()];
    for k in 0..probes.len() {
        for q in [
            "p_f",
            "p_f_excess",
            "p_s",
            "phi",
            "v_x",
            "v_y",
            "u_x",
            "u_y",
        ] {
            probe_header.push(format!("{q}_{k}"));
        }
    }
    let ph: Vec<&str> = probe_header.iter().map(|s| s.as_str()).collect();
    let diag_path = out.join("diagnostics.csv");
    let probes_path = out.join("probes.csv");
    // a restart keeps the rows and snapshots up to the checkpoint's time
    let (mut csv, mut probe_csv, mut series) = if restarting {
        let mut series = PvdSeries::read(&out.join("series.pvd")).unwrap_or_default();
        series.entries.retain(|(t, _)| *t <= s.t * (1.0 + 1e-12));
        let csv = CsvSeries::resume(&diag_path, COLUMNS, s.t)?;
        if let Some((l_i, ..)) = geom {
            (front_t, front_x) = front_series(&diag_path, COLUMNS, grid.x.node(0) + l_i);
        }
        (csv, CsvSeries::resume(&probes_path, &ph, s.t)?, series)
    } else {
        (
            CsvSeries::create(&diag_path, COLUMNS)?,
            CsvSeries::create(&probes_path, &ph)?,
            PvdSeries::default(),
        )
    };
    let mut rejected_csv =
        CsvSeries::rejections(&out.join("rejections.csv"), restarting.then_some(s.t))?;
    let mut snap = series.entries.len();
    let t0 = Instant::now();
    let cpu0 = cpu_and_rss().0;
    let v0 = phi0.integral(&grid);
    let mut outflow_vol = before.outflow_vol;
    let rho_s = st.model.phys.rho_s;
    let gmag = (st.model.gravity[0].powi(2) + st.model.gravity[1].powi(2)).sqrt();
    let mut summary = Summary {
        scene: scene.file.display().to_string(),
        name: scene.spec.scene.name.clone(),
        cells: grid.ncells(),
        nx: grid.nx(),
        ny: grid.ny(),
        phi_min: before.phi_min,
        phi_max: before.phi_max,
        max_mass_error: before.max_mass_error,
        max_momentum_residual: before.max_momentum_residual,
        max_pressure_residual: before.max_pressure_residual,
        grain_outflow: rho_s * before.outflow_vol,
        warnings: scene.warnings(),
        ..Default::default()
    };
    let mut walls = walls_csv(
        &out.join("walls.csv"),
        !st.walls_s.is_empty(),
        restarting.then_some(s.t),
    )?;
    // the well-posedness at each output time (wellposed.rs), and its largest ill-posed fraction
    let wp_path = out.join("wellposed.csv");
    let well_posed = scene.spec.output.well_posedness;
    let mut wp_csv = match (well_posed, restarting) {
        (false, _) => None,
        (true, false) => Some(CsvSeries::create(&wp_path, WELLPOSED_COLUMNS)?),
        (true, true) if wp_path.exists() => {
            Some(CsvSeries::resume(&wp_path, WELLPOSED_COLUMNS, s.t)?)
        }
        (true, true) => Some(CsvSeries::create(&wp_path, WELLPOSED_COLUMNS)?),
    };
    // a restart keeps the rows up to its time, and their largest fraction
    let kept_max = if restarting && wp_csv.is_some() {
        std::fs::read_to_string(&wp_path)
            .ok()
            .map_or(0.0, |text| column_max(&text, "ill_posed_fraction"))
    } else {
        0.0
    };
    let ill_max = std::cell::Cell::new(kept_max);
    let mut write_snapshot_at = |st: &mut TwoPhaseStepper, s: &TwoPhaseState| -> Result<()> {
        // this state is a snapshot already (series.pvd, read back on a restart, holds 10 digits)
        if series
            .entries
            .last()
            .is_some_and(|e| (e.0 - s.t).abs() <= 1e-9 * s.t.abs())
        {
            return Ok(());
        }
        let xv = st.dofs.gather(&grid, &s.v);
        if let Some((csv, last)) = walls.as_mut().filter(|(_, t)| *t != s.t) {
            // the grains' friction walls at this state (coefficients() eliminates their slip)
            st.coefficients(&s.phi, &xv, &s.p_s, 0.0);
            st.walls_s.write_rows(&grid, s.t, csv)?;
            *last = s.t;
        }
        let wp = if let Some(csv) = wp_csv.as_mut() {
            st.coefficients(&s.phi, &xv, &s.p_s, 0.0);
            let wp = wellposed::fields(st, s, &xv);
            let (index, growth, analysed, ill) = (&wp.0, &wp.1, wp.2, wp.3);
            let fraction = if analysed > 0 {
                ill as f64 / analysed as f64
            } else {
                0.0
            };
            let max = |v: &[f64]| v.iter().copied().fold(0.0f64, f64::max);
            csv.row(&[
                s.t,
                s.dt,
                analysed as f64,
                ill as f64,
                fraction,
                max(index),
                max(growth),
                max(growth) * s.dt,
            ])?;
            ill_max.set(ill_max.get().max(fraction));
            Some(wp)
        } else {
            None
        };
        if !scene.spec.output.vtk {
            return Ok(());
        }
        if wp.is_none() {
            st.coefficients(&s.phi, &xv, &s.p_s, 0.0);
        }
        let (vx, vy) = velocity_c(&grid, &s.v);
        let (ux, uy) = velocity_c(&grid, &s.u);
        let c = &st.coef;
        let excess: Vec<f64> = (0..grid.ncells()).map(|k| s.p_f[k] - p_hyd[k]).collect();
        let contact: Vec<f64> = c.contact.iter().map(|&b| b as u8 as f64).collect();
        let div = st.div_cells(&xv);
        let arrays = [
            CellArray::scalar("phi", s.phi.as_slice()),
            CellArray::vector2("solid_velocity", vx.as_slice(), vy.as_slice()),
            CellArray::vector2("fluid_velocity", ux.as_slice(), uy.as_slice()),
            CellArray::scalar("pore_pressure", s.p_f.as_slice()),
            CellArray::scalar("excess_pore_pressure", &excess),
            CellArray::scalar("solid_pressure", s.p_s.as_slice()),
            CellArray::scalar("critical_pressure", c.p_c.as_slice()),
            CellArray::scalar("solid_divergence", &div),
            CellArray::scalar("closure_target", c.target.as_slice()),
            CellArray::scalar("shear_rate", c.gammadot.as_slice()),
            CellArray::scalar("friction", c.mu.as_slice()),
            CellArray::scalar("number", c.number.as_slice()),
            CellArray::scalar("tan_psi", c.tan_psi.as_slice()),
            CellArray::scalar("phi_eq", c.phi_eq.as_slice()),
            CellArray::scalar("solid_viscosity", c.eta_s.as_slice()),
            CellArray::scalar("bulk_viscosity", c.lambda.as_slice()),
            CellArray::scalar("contact", &contact),
        ];
        let wp_arrays = wp.as_ref().map(|wp| {
            [
                CellArray::scalar("wp_index", &wp.0),
                CellArray::scalar("wp_growth", &wp.1),
            ]
        });
        let arrays: Vec<CellArray> = arrays
            .into_iter()
            .chain(wp_arrays.into_iter().flatten())
            .collect();
        let name = format!("snap_{snap:05}.vtu");
        write_vtu(
            &snap_dir.join(&name),
            &grid,
            &arrays,
            &format!("t = {:.9e}", s.t),
            scene.spec.output.vtk_options,
        )?;
        series.entries.push((s.t, format!("snapshots/{name}")));
        series.write(&out.join("series.pvd"))?;
        snap += 1;
        Ok(())
    };
    // the snapshot evaluates the coefficients (and the friction walls) at the state: the walls'
    // rate factors of the iterate are put back after it, so that a run does not depend on how
    // often it writes
    let mut write_snapshot = |st: &mut TwoPhaseStepper, s: &TwoPhaseState| -> Result<()> {
        let scale = st.walls_s.saved_scale();
        let r = write_snapshot_at(st, s);
        st.walls_s.restore_scale(scale);
        r
    };
    if !restarting {
        write_snapshot(&mut st, &s)?;
    }
    let time = &scene.spec.time;
    let output = &scene.spec.output;
    let mut next_out = if restarting && before.next_out.is_finite() && before.next_out > s.t {
        before.next_out
    } else {
        output.next_output_after(time.t_end, s.t * (1.0 + 1e-12))
    };
    // the last step landed on an output time (a restart from the checkpoint written there, too)
    let mut landed = restarting && output.land && output.is_output_time(time.t_end, s.t);
    let dt_init = time
        .dt_init
        .unwrap_or(crate::scene::two_phase_default_dt_init(&st.model.phys));
    let mut reports = before.reports;
    let mut picard = before.picard;
    // write the checkpoint: the state and the run's totals so far
    let save = |s: &TwoPhaseState,
                summary: &Summary,
                st: &TwoPhaseStepper,
                outflow_vol: f64,
                (reports, picard): ((usize, usize, usize, u64), PicardStats),
                arrest: &ArrestTracker,
                next_out: f64|
     -> Result<()> {
        let c = Carry {
            outflow_vol,
            max_mass_error: summary.max_mass_error,
            phi_min: summary.phi_min,
            phi_max: summary.phi_max,
            max_momentum_residual: summary.max_momentum_residual,
            max_pressure_residual: summary.max_pressure_residual,
            reports,
            picard,
            arrest: arrest.clone(),
            momentum: before.momentum.merged(&st.mom_solver.stats),
            pressure: before.pressure.merged(&st.p_solver.stats),
            cpu_s: before.cpu_s + cpu_and_rss().0 - cpu0,
            wall_s: before.wall_s + t0.elapsed().as_secs_f64(),
            next_out,
            wall_scale: st.walls_s.saved_scale(),
            auto_choice: [st.mom_solver.auto_choice(), st.p_solver.auto_choice()],
            cores: [st.mom_solver.core_states(), st.p_solver.core_states()],
            elim_iters: st.mom_solver.elim_iters(),
        };
        let c = serde_json::to_value(c).unwrap_or(serde_json::Value::Null);
        s.write_checkpoint(&grid, &ckpt_path, c, Some(&resolved))
    };
    let mut last_ckpt = Instant::now();
    let stop_after_rest = scene.spec.collapse.as_ref().and_then(|c| c.stop_after_rest);
    let stop_reason;
    loop {
        if s.t >= time.t_end * (1.0 - 1e-12) {
            stop_reason = "t_end reached".to_string();
            break;
        }
        if time.max_steps.is_some_and(|m| s.step >= m) {
            stop_reason = "max_steps reached".to_string();
            break;
        }
        if let Some(hold) = stop_after_rest.filter(|&h| arrest.at_rest_for(s.t) >= h) {
            stop_reason = format!(
                "at rest: E_kin_solid below 1 % of its peak for {:.4e} s (collapse.stop_after_rest = {hold})",
                arrest.at_rest_for(s.t)
            );
            write_snapshot(&mut st, &s)?;
            break;
        }
        let dt_prev = crate::timestepper::dt_to_grow_from(&st.num, s.dt, landed);
        let dt = crate::timestepper::land_on(
            s.t,
            st.propose_dt_from(&s, dt_prev, time.dt_max, dt_init),
            output.landing_target(time.t_end, next_out),
            1e-12 * time.t_end,
        );
        let advanced = st.advance(&mut s, dt);
        rejected_csv.rejected(&mut st.rejections)?;
        let rep: TwoPhaseReport = match advanced {
            Ok(r) => r,
            Err(e) => {
                summary.completed = false;
                summary.stop_reason = e.to_string();
                write_snapshot(&mut st, &s)?;
                let _ = save(
                    &s,
                    &summary,
                    &st,
                    outflow_vol,
                    (reports, picard),
                    &arrest,
                    next_out,
                );
                let collapse =
                    geom.map(|gm| collapse_summary(&grid, &s.phi, gm, &arrest, &front_t, &front_x));
                finish(
                    &mut summary,
                    &s,
                    &st,
                    &before,
                    (t0, cpu0),
                    (reports, picard),
                    (well_posed.then(|| ill_max.get()), collapse),
                    &out,
                )?;
                return Err(e);
            }
        };
        reports.0 += rep.momentum_iters;
        reports.1 += rep.pressure_iters;
        reports.2 += rep.picard_iters;
        reports.3 += rep.retries as u64;
        picard.add(
            rep.picard_change,
            st.num.picard_max_iters,
            st.num.picard_tol,
        );
        picard.forced += rep.forced_passes as u64;
        picard.cut += rep.cut_projections as u64;
        let vol = s.phi.integral(&grid);
        outflow_vol += rep.grain_outflow;
        let mass_error = (vol + outflow_vol - v0).abs() / v0.max(1e-300);
        summary.grain_outflow = rho_s * outflow_vol;
        summary.max_mass_error = summary.max_mass_error.max(mass_error);
        summary.phi_min = summary.phi_min.min(s.phi.min());
        summary.phi_max = summary.phi_max.max(s.phi.max());
        summary.max_momentum_residual = summary.max_momentum_residual.max(rep.momentum_residual);
        summary.max_pressure_residual = summary.max_pressure_residual.max(rep.pressure_residual);
        let e = st.energy(&s);
        let h = layer_thickness(&grid, &s.phi, phi_deposit);
        let xf = front_one_grain(&grid, &h, st.model.phys.d);
        // the grains' moments as the one-velocity runs write them (cell-centred solid velocity,
        // potential energy rho_s phi |g| y): the Python checks recompute them from the snapshots
        let mo = grain_moments(&grid, &s.phi, &s.v, rho_s, gmag);
        if let Some((l_i, ..)) = geom {
            // the arrest from the model's own kinetic energy of the grains (the face masses,
            // `E_kin_solid`): the cell-centred one (`E_kin`) averages into a surface cell the
            // velocity of the face above it, whose control volume holds none of its grains
            // (`layer_faces`), and stays above 1 % of the peak at rest
            arrest.update(s.t, e.kinetic_solid, xf, &h);
            front_t.push(s.t);
            front_x.push(xf - grid.x.node(0) - l_i);
        }
        let a = &s.energy;
        csv.row(&[
            s.t,
            rep.dt,
            s.step as f64,
            vol,
            mass_error,
            s.phi.min(),
            s.phi.max(),
            s.v.x.max_abs().max(s.v.y.max_abs()),
            s.u.x.max_abs().max(s.u.y.max_abs()),
            rep.courant,
            mo.mass,
            rho_s * outflow_vol,
            xf,
            trace_extent(&grid, &s.phi, phi_deposit),
            h[0],
            h.iter().copied().fold(0.0, f64::max),
            mo.x_g,
            mo.y_g,
            mo.e_kin,
            mo.e_pot,
            e.kinetic_solid,
            e.kinetic_fluid,
            e.potential,
            a.solid_shear,
            a.solid_bulk,
            a.drag,
            a.fluid_viscous,
            a.wall_friction,
            a.critical_work,
            a.outlet_work,
            e.budget,
            a.gravity_work,
            e.budget - e.potential - a.gravity_work,
            a.advection_work,
            a.mass_kinetic,
            a.pore_work,
            a.tension_work,
            a.identity_residual,
            rep.contact_cells as f64,
            rep.packing_limited as f64,
            rep.released as f64,
            rep.momentum_iters as f64,
            rep.momentum_residual,
            rep.pressure_iters as f64,
            rep.pressure_residual,
            rep.picard_iters as f64,
            rep.picard_change,
            rep.retries as f64,
            rep.cut_projections as f64,
            t0.elapsed().as_secs_f64(),
        ])?;
        let mut row = vec![s.t];
        for &(i, j) in &probe_cells {
            let c = grid.cell(i, j);
            let (vx, vy) = velocity_at(&grid, &s.v, i, j);
            let (ux, uy) = velocity_at(&grid, &s.u, i, j);
            row.extend_from_slice(&[
                s.p_f[c],
                s.p_f[c] - p_hyd[c],
                s.p_s[c],
                s.phi[c],
                vx,
                vy,
                ux,
                uy,
            ]);
        }
        probe_csv.row(&row)?;
        let at_output = s.t >= next_out * (1.0 - 1e-12);
        // the steps grow back from a landing step (not from one that only passed the time)
        landed = at_output && output.land;
        if at_output {
            write_snapshot(&mut st, &s)?;
            next_out = output.next_output_after(time.t_end, s.t * (1.0 + 1e-12));
            save(
                &s,
                &summary,
                &st,
                outflow_vol,
                (reports, picard),
                &arrest,
                next_out,
            )?;
            last_ckpt = Instant::now();
        } else if last_ckpt.elapsed().as_secs_f64() > scene.spec.output.checkpoint_every_s {
            save(
                &s,
                &summary,
                &st,
                outflow_vol,
                (reports, picard),
                &arrest,
                next_out,
            )?;
            last_ckpt = Instant::now();
        }
    }
    save(
        &s,
        &summary,
        &st,
        outflow_vol,
        (reports, picard),
        &arrest,
        next_out,
    )?;
    summary.completed = true;
    summary.stop_reason = stop_reason;
    let collapse = geom.map(|gm| collapse_summary(&grid, &s.phi, gm, &arrest, &front_t, &front_x));
    finish(
        &mut summary,
        &s,
        &st,
        &before,
        (t0, cpu0),
        (reports, picard),
        (well_posed.then(|| ill_max.get()), collapse),
        &out,
    )?;
    Ok(summary)
}

/// Fill in the run's totals (all segments of a restarted run), its largest ill-posed fraction
/// (with the check on) and its collapse numbers, and write summary.json.
#[allow(clippy::too_many_arguments)]
fn finish(
    summary: &mut Summary,
    s: &TwoPhaseState,
    st: &TwoPhaseStepper,
    before: &Carry,
    (t0, cpu0): (Instant, f64),
    ((mom, press, picard, retries), passes): ((usize, usize, usize, u64), PicardStats),
    (ill_max, collapse): (Option<f64>, Option<CollapseSummary>),
    out: &std::path::Path,
) -> Result<()> {
    if let Some(f) = ill_max {
        summary.max_ill_posed_fraction = f;
    }
    summary.collapse = collapse;
    let (cpu, rss) = cpu_and_rss();
    let ms = before.momentum.merged(&st.mom_solver.stats);
    let ps = before.pressure.merged(&st.p_solver.stats);
    summary.momentum_factorisations = ms.factorisations;
    summary.pressure_factorisations = ps.factorisations;
    summary.set_preconds(&st.mom_solver, &st.p_solver, &ms, &ps);
    summary.momentum_solve_s = ms.solve_seconds;
    summary.momentum_factor_s = ms.factor_seconds;
    summary.pressure_solve_s = ps.solve_seconds;
    summary.pressure_factor_s = ps.factor_seconds;
    summary.set_roundoff(&ms, &ps);
    summary.steps = s.step;
    summary.t_end = s.t;
    summary.wall_time_s = before.wall_s + t0.elapsed().as_secs_f64();
    summary.cpu_time_s = before.cpu_s + cpu - cpu0;
    summary.peak_rss_mb = rss;
    let steps = s.step.max(1) as f64;
    summary.us_per_cell_step = 1e6 * summary.cpu_time_s / (steps * summary.cells.max(1) as f64);
    summary.picard_iters_per_step = picard as f64 / steps;
    summary.set_picard(&passes);
    summary.momentum_iters_per_solve = mom as f64 / picard.max(1) as f64;
    summary.pressure_iters_per_solve = press as f64 / picard.max(1) as f64;
    summary.rejected_steps = retries;
    let text = serde_json::to_string_pretty(summary)
        .map_err(|e| Error::output(out.join("summary.json"), e))?;
    atomic_write(&out.join("summary.json"), text.as_bytes())
}

/// The largest value of a column of a CSV text (0 if the column or its rows are missing).
fn column_max(text: &str, column: &str) -> f64 {
    let mut lines = text.lines();
    let Some(k) = lines
        .next()
        .and_then(|h| h.split(',').position(|c| c == column))
    else {
        return 0.0;
    };
    lines
        .filter_map(|l| l.split(',').nth(k)?.parse::<f64>().ok())
        .fold(0.0, f64::max)
}
