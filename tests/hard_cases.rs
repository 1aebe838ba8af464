//! The hard cases of the two-phase solver (validation/hard_cases/README.md): each runs a short
//! stretch of a shipped scene where the solver is pushed, and must keep what every run keeps:
//! no NaN, the run completed, 0 <= phi <= phi_max, the grain volume to round-off, the discrete
//! energy identity to the solvers' tolerance, and an energy budget (`E_budget_work` of
//! diagnostics.csv: kinetic energy minus gravity's work plus every dissipation) that does not rise
//! over any stretch of the run beyond a stated fraction of gravity's work. Each also checks that the case is what it claims
//! to be (the column moved; the viscosity contrast was reached).
//!
//! * the dense column phi_i = 0.63 at St = 6e-3 (003, the slowest, most viscous end of the sweep)
//! * a near-jammed packing: phi_i = 0.6392, 8e-4 below phi_max = 0.64 (003 at St = 1)
//! * stiff drag: Rondon's loose column with d = 50 um grains in water (Stokes time 0.35 ms
//!   against a time step of up to 10 ms)
//! * a viscosity contrast of 1e8 and more between the grains' regularised viscosity and the fluid
//!   (Rondon's dense column), measured on the written fields
//! * the fast dry collapse a = 6.26 with the two-phase model in air (density ratio 2080)

mod common;

use common::{Series, load_and_run};
use jackson2d::scene::Scene;
use jackson2d::simulation::Summary;
use std::path::Path;
use vtkio::model::{Attribute, DataSet, Vtk};

/// The checks every hard case makes; `budget_tol` is the allowed rise of the budget as a fraction
/// of gravity's work. Returns gravity's work (J/m).
fn check(name: &str, scene: &Scene, s: &Summary, dir: &Path, phi_max: f64, budget_tol: f64) -> f64 {
    assert!(s.completed, "{name}: {}", s.stop_reason);
    // every solve below its tolerance (these scenes push the solvers hardest)
    common::assert_solves(scene, s);
    assert!(
        s.max_mass_error < 1e-12,
        "{name}: grain volume off by {:.2e}",
        s.max_mass_error
    );
    assert!(
        s.phi_min >= -1e-12 && s.phi_max <= phi_max + 1e-12,
        "{name}: phi in [{:.3e}, {:.6}], allowed [0, {phi_max}]",
        s.phi_min,
        s.phi_max
    );
    let d = Series::read(&dir.join("diagnostics.csv"));
    for col in [
        "E_kin",
        "v_max",
        "u_max",
        "phi_max",
        "W_gravity",
        "E_budget_work",
        "R_identity",
    ] {
        let v = d.col(col);
        assert!(
            v.iter().all(|x| x.is_finite()),
            "{name}: a non-finite {col} in diagnostics.csv"
        );
    }
    let w_g = d.last("W_gravity");
    let r_max = d
        .col("R_identity")
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let e = d.col("E_budget_work");
    // the largest rise over any stretch of the run
    let rise = common::largest_rise(&e);
    eprintln!(
        "{name}: {} steps, {:.1} s CPU, gravity's work {w_g:.4e} J/m, budget rise {rise:.3e} J/m \
         ({:.2} %), net advection {:.3e} J/m, identity residual {r_max:.2e} J/m, phi in \
         [{:.1e}, {:.6}], grain volume to {:.1e}, rejected steps {}",
        d.t.len(),
        s.cpu_time_s,
        100.0 * rise / w_g,
        d.last("W_advection") + d.last("E_kin_mass"),
        s.phi_min,
        s.phi_max,
        s.max_mass_error,
        s.rejected_steps
    );
    assert!(
        r_max < 1e-7 * w_g.abs().max(1e-12),
        "{name}: the energy identity is off by {r_max:.3e} J/m (gravity's work {w_g:.3e})"
    );
    assert!(
        rise <= budget_tol * w_g,
        "{name}: the energy budget rose by {rise:.3e} J/m, more than {budget_tol} of gravity's \
         work {w_g:.3e}"
    );
    w_g
}

fn front_advance(dir: &Path) -> f64 {
    let d = Series::read(&dir.join("diagnostics.csv"));
    let x = d.col("x_trace");
    x[x.len() - 1] - x[0]
}

/// The largest value of a cell array over every snapshot of a run.
fn max_over_snapshots(dir: &Path, array: &str) -> f64 {
    let mut m = f64::NEG_INFINITY;
    let snaps = dir.join("snapshots");
    let mut files: Vec<_> = std::fs::read_dir(&snaps)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "vtu"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no snapshot in {}", snaps.display());
    for f in files {
        let vtk = Vtk::import(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("{}: not a .vtu", f.display())
        };
        let piece = pieces
            .into_iter()
            .next()
            .unwrap()
            .load_piece_data(None)
            .unwrap();
        let values = piece
            .data
            .cell
            .into_iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == array => d.data.cast_into::<f64>(),
                _ => None,
            })
            .unwrap_or_else(|| panic!("{}: no cell array {array}", f.display()));
        m = values.into_iter().fold(m, f64::max);
    }
    m
}

const COLUMN_003_063: &str = "initial.phi=[{x=[0.0,0.064],y=[0.0,0.032],value=0.63}]";

#[test]
fn dense_column_at_small_stokes_number() {
    // St = 6e-3: eta_f = 1.296 Pa s, T_v = 48.7 s; the first 10 s (0.2 T_v), the sweep's time step
    let (scene, s, dir) = load_and_run(
        "validation/collapse003/collapse003.toml",
        vec![
            "fluid.eta=1.29592".into(),
            "time.dt_max=0.29266".into(),
            "time.t_end=10".into(),
            COLUMN_003_063.into(),
            "mesh.x.cells=48".into(),
            "mesh.y.cells=13".into(),
            "output.vtk=false".into(),
        ],
    );
    let w_g = check("dense, St = 6e-3", &scene, &s, dir.path(), 0.64, 1e-2);
    let adv = front_advance(dir.path());
    assert!(
        adv > 0.01 && w_g > 0.0,
        "the dense column did not creep: front +{adv:.4} m, gravity's work {w_g:.3e} J/m"
    );
}

#[test]
fn near_jammed_packing() {
    // phi_i = 0.6392 against phi_max = 0.64 of the transport (jamming at 0.645), 003 at St = 1
    let (scene, s, dir) = load_and_run(
        "validation/collapse003/collapse003.toml",
        vec![
            "time.t_end=0.5".into(),
            "initial.phi=[{x=[0.0,0.064],y=[0.0,0.032],value=0.6392}]".into(),
            "mesh.x.cells=48".into(),
            "mesh.y.cells=13".into(),
            "output.vtk=false".into(),
        ],
    );
    check(
        "near-jammed, phi_i = 0.6392",
        &scene,
        &s,
        dir.path(),
        0.64,
        1e-2,
    );
    let adv = front_advance(dir.path());
    assert!(
        adv > 0.02,
        "the near-jammed column did not fail: front +{adv:.4} m"
    );
}

#[test]
fn stiff_drag_of_fine_grains_in_water() {
    // d = 50 um in water: drag relaxation time rho_s d^2 / (18 eta_f) = 0.35 ms
    let (scene, s, dir) = load_and_run(
        "validation/rondon/loose.toml",
        vec![
            "grains.d=5e-5".into(),
            "fluid.rho=1000".into(),
            "fluid.eta=1e-3".into(),
            "time.t_end=0.1".into(),
            "output.vtk=false".into(),
        ],
    );
    check(
        "stiff drag, d = 50 um in water",
        &scene,
        &s,
        dir.path(),
        0.625,
        1e-2,
    );
    let adv = front_advance(dir.path());
    assert!(
        adv > 0.01,
        "the fine-grained column did not collapse: front +{adv:.4} m"
    );
}

#[test]
fn viscosity_contrast_of_eight_decades_and_more() {
    // Rondon's dense column: regularised solid viscosity mu p_s / gammadot_reg with
    // gammadot_reg = 1e-6 1/s, capped at 1e9 Pa s, against eta_f = 0.012 Pa s
    let (scene, s, dir) = load_and_run(
        "validation/rondon/dense.toml",
        vec!["time.t_end=0.05".into(), "output.every=0.025".into()],
    );
    check(
        "viscosity contrast, Rondon dense",
        &scene,
        &s,
        dir.path(),
        0.625,
        1e-2,
    );
    let eta_f = scene.spec.fluid.eta;
    let eta_s = max_over_snapshots(dir.path(), "solid_viscosity");
    let lambda = max_over_snapshots(dir.path(), "bulk_viscosity");
    eprintln!(
        "viscosity contrast: shear {:.2e}, bulk {:.2e} (eta_s <= {eta_s:.3e}, lambda <= \
         {lambda:.3e}, eta_f = {eta_f} Pa s)",
        eta_s / eta_f,
        lambda / eta_f
    );
    assert!(
        eta_s / eta_f >= 1e8,
        "the solid viscosity reached only {eta_s:.3e} Pa s, {:.2e} times the fluid's",
        eta_s / eta_f
    );
}

#[test]
fn fast_dry_collapse_in_air() {
    // a = 6.26 in air, the first 0.15 s (about two fall times sqrt(H_i/g)); late in this stretch
    // the momentum advection at the fast front supplied energy and the budget rose (finding 15
    // of validation/twophase/README.md): by 2.6 % of gravity's work at these 50 x 35 cells
    // before the resting layers (finding 14), 0.96 % with them, and the bound here was 2 %;
    // measured 2026-12-25: 0.19 %, and the bound is the other cases' 1 %
    let (scene, s, dir) = load_and_run(
        "validation/hard_cases/dry_a626_air.toml",
        vec!["time.t_end=0.15".into(), "output.vtk=false".into()],
    );
    check("dry a = 6.26 in air", &scene, &s, dir.path(), 0.64, 1e-2);
    let adv = front_advance(dir.path());
    assert!(
        adv > 0.03,
        "the tall column did not spread: front +{adv:.4} m"
    );
}
