//! The immersed incline of Pailha & Pouliquen (validation/pailha/dense.toml, loose.toml): a layer
//! of beads 4.9 mm thick under a viscous liquid, inclined at 25 degrees, one column periodic in x.
//!
//! The reference is the steady uniform flow of the scene's rheology. In it the grains have
//! stopped dilating (phi = phi_eq(J), tan psi = 0), the pore pressure is hydrostatic, so
//! p_s = phi (rho_s - rho_f) g cos(theta) (h - y); the fluid moves with the grains and adds
//! (1 - phi) J p_s to the shear stress (its stress is 2 eta_f (1 - phi) D'(u)). The buoyant
//! weight along the slope balances the shear stress at every depth when
//!
//!     mu_eq(J) + (1 - phi_eq(J)) J = tan(theta),   J = eta_f gammadot / p_s,
//!
//! so J is the same at every depth, gammadot = C (h - y) with C = J phi (rho_s - rho_f) g cos(theta)
//! / eta_f, u(y) = C (h y - y^2 / 2), and h = h_0 phi_0 / phi_eq(J) (the grain volume is kept).
//! With the scene's Boyer law: J = 1.497e-3, phi_eq = 0.5632, 1.497 mm/s at the surface probe.
//!
//! * the loose layer (phi_0 = 0.562, just looser than phi_eq) flows at once, with a positive
//!   excess pore pressure at the base (it contracts slowly towards phi_eq): the pressure unloads
//!   the grains, so it runs faster than its steady flow, by about 9 % over its first 3 s;
//! * the dense layer (phi_0 = 0.592) creeps over its first 20 s, two orders of magnitude slower,
//!   with a negative excess pore pressure at the base, where it dilates;
//! * ignored (about 70 CPU s): the dense layer to 600 s triggers and reaches the same steady
//!   flow, within 1 %.
//!
//! The triggering time and its sensitivity to K_dil: validation/pailha/README.md.

mod common;

use common::{Series, repo, run_two_phase_scene_in};

/// The steady uniform flow of a scene: (J, phi_eq, the velocity at height `y`).
fn steady_flow(scene: &jackson2d::scene::Scene, y: f64) -> (f64, f64, f64) {
    let model = scene.two_phase_model().unwrap().unwrap();
    let ph = model.phys;
    let spec = &scene.spec;
    let theta = spec.gravity.slope_deg.to_radians();
    let g = spec.gravity.g;
    let init = &spec.initial.phi[0];
    let (phi0, h0) = (init.value, init.y.unwrap()[1]);
    let r = &ph.rheology;
    let f = |j: f64| r.friction.mu_eq(j) + (1.0 - r.packing.phi_eq(j)) * j - theta.tan();
    let (mut lo, mut hi) = (1e-12f64, 1.0f64);
    assert!(f(lo) < 0.0 && f(hi) > 0.0);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let j = (lo * hi).sqrt();
    let phi = r.packing.phi_eq(j);
    let h = h0 * phi0 / phi;
    let c = j * phi * (ph.rho_s - ph.rho_f) * g * theta.cos() / ph.eta_f;
    (j, phi, c * (h * y - 0.5 * y * y))
}

struct Outcome {
    probes: Series,
    u_ss: f64,
}

fn run(scene: &str, t_end: f64) -> Outcome {
    let (sc, s, dir) = run_two_phase_scene_in(scene, &[&format!("time.t_end={t_end}")]);
    // every step accepted at its first dt (the round-off floor of the pore-pressure solve,
    // linsolve::BACKWARD_ERROR_FLOOR, used to reject most of them)
    assert_eq!(s.rejected_steps, 0, "{scene}");
    let tp = sc.spec.two_phase.as_ref().unwrap();
    let y_probe = tp.probes[2][1];
    let (j, phi, u_ss) = steady_flow(&sc, y_probe);
    eprintln!(
        "{scene}: {} steps, {:.1} CPU s; steady flow J = {j:.4e}, phi_eq = {phi:.4}, u = {:.4e} m/s at y = {y_probe}",
        s.steps, s.cpu_time_s, u_ss
    );
    let probes = Series::read(&dir.path().join("probes.csv"));
    Outcome { probes, u_ss }
}

#[test]
fn loose_layer_flows_at_once_with_positive_pressure() {
    let o = run(
        &repo("validation/pailha/loose.toml").display().to_string(),
        3.0,
    );
    for (a, b) in [(0.05, 0.2), (1.0, 1.2), (2.8, 3.0)] {
        let v = o.probes.mean("v_x_2", a, b);
        eprintln!("loose: v / u_ss = {:.4} over [{a}, {b}] s", v / o.u_ss);
        assert!(v > o.u_ss && v < 1.12 * o.u_ss, "{v} against {}", o.u_ss);
    }
    let p = o.probes.mean("p_f_excess_0", 0.05, 3.0);
    eprintln!("loose: base excess pore pressure {p:.3} Pa");
    assert!(p > 0.2, "base excess pore pressure {p} Pa");
}

#[test]
fn dense_layer_creeps_with_suction_and_dilates_at_its_base() {
    let o = run(
        &repo("validation/pailha/dense.toml").display().to_string(),
        20.0,
    );
    let v = o.probes.mean("v_x_2", 2.0, 20.0);
    let p = o.probes.mean("p_f_excess_0", 2.0, 20.0);
    let phi = o.probes.col("phi_0");
    let dphi = phi[0] - phi.last().unwrap();
    eprintln!(
        "dense: v / u_ss = {:.3e}, base excess {p:.2} Pa, base dilation {dphi:.2e} over 20 s",
        v / o.u_ss
    );
    assert!(v > 1e-3 * o.u_ss && v < 0.05 * o.u_ss, "creep {v}");
    assert!(p < -3.0, "base excess pore pressure {p} Pa");
    assert!(dphi > 1e-3, "base dilation {dphi}");
}

#[test]
#[ignore = "about 70 CPU s: cargo test --release --test validation_pailha -- --ignored"]
fn dense_layer_triggers_and_reaches_the_steady_flow() {
    let o = run(
        &repo("validation/pailha/dense.toml").display().to_string(),
        600.0,
    );
    let v = o.probes.col("v_x_2");
    let t = &o.probes.t;
    let k = v
        .iter()
        .position(|x| *x >= 0.5 * o.u_ss)
        .expect("never triggered");
    eprintln!("dense: v reaches u_ss / 2 at t = {:.1} s", t[k]);
    let late = o.probes.mean("v_x_2", 550.0, 600.0);
    eprintln!("dense: v / u_ss = {:.5} over [550, 600] s", late / o.u_ss);
    assert!((late / o.u_ss - 1.0).abs() < 0.01);
    assert!(t[k] > 20.0, "triggered at {}", t[k]);
}

/// The inexact passes (`numerics.picard_forcing`, src/twophase/stepper.rs step 6) converge the
/// dense layer's twelve passes as the exact ones do: over its first 30 s the same passes per
/// step and unconverged steps, the same creep, and fewer factorisations (the reused factor holds
/// for the looser solves). A forcing relative to the right-hand side alone stalled them (a solve
/// near convergence returned the iterate unchanged: 11.4 against 9.4 passes a step, 594 against
/// 386 unconverged steps of 660); measured with the forcing of the residual the iterate leaves:
/// 9.41 passes a step both, 386 unconverged both, 1343 against 5854 factorisations.
#[test]
fn inexact_passes_converge_the_dense_layer_as_the_exact_ones() {
    let run = |forcing: &str| {
        let (_scene, s, dir) = run_two_phase_scene_in(
            "validation/pailha/dense.toml",
            &[
                "time.t_end=30",
                &format!("numerics.picard_forcing={forcing}"),
            ],
        );
        let probes = Series::read(&dir.path().join("probes.csv"));
        (s, probes)
    };
    let (exact, pe) = run("0");
    let (forced, pf) = run("1e-3");
    eprintln!(
        "passes a step {:.4} / {:.4}, unconverged {} / {}, forced {}, factorisations {} / {}",
        forced.picard_iters_per_step,
        exact.picard_iters_per_step,
        forced.picard_unconverged_steps,
        exact.picard_unconverged_steps,
        forced.picard_forced_passes,
        forced.momentum_factorisations,
        exact.momentum_factorisations
    );
    assert!(forced.picard_forced_passes > 0);
    assert!(forced.picard_iters_per_step <= 1.01 * exact.picard_iters_per_step);
    assert!(
        forced.picard_unconverged_steps as f64
            <= 1.01 * exact.picard_unconverged_steps as f64 + 1.0
    );
    assert!(forced.momentum_factorisations < exact.momentum_factorisations);
    // the surface probe's creep (mm/s-scale over 2-30 s)
    let (a, b) = (pe.mean("v_x_2", 2.0, 30.0), pf.mean("v_x_2", 2.0, 30.0));
    eprintln!("surface creep {a:.6e} against {b:.6e} m/s");
    assert!((a - b).abs() <= 1e-4 * a.abs(), "{a:.6e} against {b:.6e}");
}
