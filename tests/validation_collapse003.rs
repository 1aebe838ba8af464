//! The energy of the 003 immersed collapse (validation/collapse003/collapse003.toml) at St = 60,
//! phi_i = 0.59, on 48 x 13 cells over its first 0.3 s (3 T_i; about a second to run): the fast,
//! inertial end of the 003 sweep, where the momentum advection of the grains matters.
//!
//! * The discrete energy identity holds to the solvers' tolerance: on every step the power of the
//!   inertia terms on the accepted velocities equals that of all the forces (gravity, advection,
//!   pore and solid pressure, viscous stresses, drag), `R_identity` of diagnostics.csv.
//! * The budget of the momentum equations, `E_budget_work` (kinetic energy, minus gravity's work,
//!   plus every dissipation and the work of the solid pressure), does not rise beyond 1 % of the
//!   work gravity has done. The advection of each phase weighted by its own fraction keeps it
//!   falling; the single-phase advection of stop 9, which advected the grains at a packing's
//!   surface by the velocity of the massless solid phase above it, raised it by 5.5 % of
//!   gravity's work here and by 0.18 J/m over the full run at 96 x 26
//!   (validation/twophase/README.md, finding 13).

mod common;

use common::{Series, run_two_phase_scene_in};

#[test]
fn st60_collapse_keeps_its_energy_identity_and_budget() {
    // (the invariants: grain mass, phi bounds, solves, no NaN)
    let (_scene, _s, dir) = run_two_phase_scene_in(
        "validation/collapse003/collapse003.toml",
        &[
            "fluid.eta=1.29592e-4",
            "mesh.x.cells=48",
            "mesh.y.cells=13",
            "time.t_end=0.3",
        ],
    );
    let d = Series::read(&dir.path().join("diagnostics.csv"));
    let wg = d.last("W_gravity");
    assert!(
        wg > 0.05,
        "the column hardly moved: gravity's work {wg:.3e} J/m"
    );
    let r = d.col("R_identity");
    let r_max = r.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(
        r_max < 1e-7 * wg,
        "the energy identity is off by {r_max:.3e} J/m (gravity's work {wg:.3e})"
    );
    let e = d.col("E_budget_work");
    let rise = common::largest_rise(&e);
    let adv = d.last("W_advection") + d.last("E_kin_mass");
    eprintln!(
        "003 St = 60 at 48 x 13, 0.3 s: {} steps, gravity's work {wg:.4e} J/m, budget rise \
         {rise:.3e} J/m, net advection {adv:.3e} J/m, identity residual {r_max:.2e} J/m",
        d.t.len()
    );
    assert!(
        rise <= 1e-2 * wg,
        "the energy budget rose by {rise:.3e} J/m (gravity's work {wg:.3e})"
    );
    // the advection of the momentum, net of the kinetic energy the moving masses carry, only
    // dissipates (upwinding), up to 1 % of gravity's work
    assert!(
        adv <= 1e-2 * wg,
        "the momentum advection supplied {adv:.3e} J/m (gravity's work {wg:.3e})"
    );
}

/// The out-of-equilibrium law of 003 (eq. 4.7, `phi_ref = phi_i`) acts in a run: the dense column
/// at St = 6e-3 (48 x 13, its first 5 s of creep) keeps its base compact, where the equilibrium
/// law dilates it (the closures follow the law's curve: validation/collapse003/README.md, "The
/// out-of-equilibrium law"). Before, the law changed the friction only, where it cancels, and
/// the two runs agreed to round-off.
#[test]
fn the_out_of_equilibrium_law_keeps_a_dense_column_compact_while_it_creeps() {
    let base = |oeq: bool| {
        let mut ov: Vec<String> = vec![
            "fluid.eta=1.29592".into(),
            "mesh.x.cells=48".into(),
            "mesh.y.cells=13".into(),
            "time.t_end=5".into(),
            "time.dt_max=0.29266".into(),
            "output.vtk=false".into(),
            "initial.phi=[{ x = [0.0, 0.064], y = [0.0, 0.032], value = 0.63 }]".into(),
        ];
        if oeq {
            ov.push("two_phase.rheology.out_of_equilibrium={ phi_ref = 0.63 }".into());
        }
        let ov: Vec<&str> = ov.iter().map(String::as_str).collect();
        let (_scene, _s, dir) =
            run_two_phase_scene_in("validation/collapse003/collapse003.toml", &ov);
        let p = Series::read(&dir.path().join("probes.csv"));
        // the base probe at x = L_i / 2 (0.032 m, 1.5 mm)
        p.col("phi_0").into_iter().fold(f64::INFINITY, f64::min)
    };
    let (eq, oeq) = (base(false), base(true));
    eprintln!(
        "dense 003 column, St = 6e-3, 5 s: base phi down to {eq:.4} (equilibrium), {oeq:.4} (out of equilibrium)"
    );
    // the dilations from phi_i = 0.63: measured 3.1e-3 with the equilibrium law, 0.3e-3 with
    // this one (before the law entered the closures, 3.1e-3 for both)
    let (d_eq, d_oeq) = (0.63 - eq, 0.63 - oeq);
    assert!(
        d_eq > 1.5e-3,
        "the equilibrium law's base dilated by {d_eq} only"
    );
    assert!(
        d_oeq < 0.3 * d_eq,
        "the law's base dilated by {d_oeq} against {d_eq} with the equilibrium law"
    );
}
