//! A deposit thinner than a cell (validation/resting_layer/layer.toml): one row of cells at
//! phi = 0.3, below phi_contact = 0.5, on a rough bed under water at rest, periodic in x in a
//! tilted tank. Without the resting layers of src/twophase/stepper.rs (`layer_friction`,
//! `layer_faces`) these grains are a frictionless suspension; with them:
//!
//! * below the friction angle (8 deg: tan = 0.14 < mu_c = 0.24) the layer stays at rest (it
//!   creeps at the rate the regularisation `gammadot_reg` allows, 7e-7 m/s) and the water above
//!   it too;
//! * above it (20 deg: 0.36) it slides at the rate where its base friction, `mu_eq(K) p_b` with
//!   `p_b = (rho_s - rho_f) g cos(theta) phi dy` and K from the base node's shear rate, balances
//!   its buoyant weight downslope less the drag: `tan(theta) - mu_eq(K)` is the drag's small
//!   share, not the 0.5 that a frictionless or a wrongly loaded layer would leave;
//! * with the two keys off, the same layer at 8 deg slides and drags the water along.

mod common;

use common::{Series, run_two_phase_state};
use jackson2d::scene::Scene;
use jackson2d::twophase::TwoPhaseModel;
use jackson2d::twophase::stepper::{TwoPhaseState, TwoPhaseStepper};

const SCENE: &str = "validation/resting_layer/layer.toml";

struct Layer {
    scene: Scene,
    model: TwoPhaseModel,
    state: TwoPhaseState,
    diag: Series,
}

fn run(slope_deg: f64, layers: bool) -> Layer {
    let (scene, model, state, _, dir) = run_two_phase_state(
        SCENE,
        &[
            &format!("gravity.slope_deg={slope_deg}"),
            &format!("two_phase.layer_friction={layers}"),
            &format!("two_phase.layer_faces={layers}"),
        ],
    );
    let diag = Series::read(&dir.path().join("diagnostics.csv"));
    Layer {
        scene,
        model,
        state,
        diag,
    }
}

/// The layer's downslope velocity (its x-faces) and the largest fluid speed on any face.
fn speeds(l: &Layer) -> (f64, f64) {
    let g = &l.model.grid;
    let v = l.state.v.x[g.xface(0, 0)];
    let u = l
        .state
        .u
        .x
        .as_slice()
        .iter()
        .chain(l.state.u.y.as_slice())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    (v, u)
}

#[test]
fn a_thin_deposit_rests_below_its_friction_angle_and_slides_without_the_layers() {
    let on = run(8.0, true);
    let (v, u) = speeds(&on);
    // at rest up to the creep of the regularised friction: `tau = mu p gd / sqrt(gd^2 + reg^2)`
    // carries `tan(theta) p` at `gd = reg t / sqrt(1 - t^2)`, `t = tan(theta) / mu_c`, and the
    // layer's faces (at dy/2 above the no-slip bed) move at `gd dy / 2`
    let ph = on.model.phys;
    let t = 8f64.to_radians().tan() / ph.rheology.friction.mu_eq(0.0);
    let creep = ph.gammadot_reg * t / (1.0 - t * t).sqrt() * 0.5 * on.model.grid.y.w(0);
    eprintln!(
        "8 deg, resting layers: layer {v:.3e} m/s (the regularisation's creep {creep:.3e}), fluid \
         {u:.3e} m/s"
    );
    assert!(
        (v - creep).abs() < 0.05 * creep,
        "the layer moves at {v:.3e} m/s, not at the creep {creep:.3e} m/s"
    );
    assert!(u < 1e-5, "the water moves at {u:.3e} m/s");
    assert!(
        on.diag.last("E_kin_solid") < 1e-12,
        "grains' kinetic energy {:.3e} J/m",
        on.diag.last("E_kin_solid")
    );
    let off = run(8.0, false);
    let (v, u) = speeds(&off);
    eprintln!("8 deg, without: layer {v:.3e} m/s, fluid {u:.3e} m/s");
    assert!(v > 1e-2, "without the layers it should slide: {v:.3e} m/s");
    assert!(u > 1e-2, "and drive the water: {u:.3e} m/s");
}

#[test]
fn above_it_the_layer_slides_at_the_rate_of_its_base_friction() {
    let slope = 20.0f64;
    let l = run(slope, true);
    let (v, _) = speeds(&l);
    // steady: the grains' kinetic energy over the last fifth of the run
    let e = l.diag.col("E_kin_solid");
    let (a, b) = (e[4 * e.len() / 5], e[e.len() - 1]);
    assert!(
        (b - a).abs() < 0.01 * b,
        "not steady: {a:.4e} -> {b:.4e} J/m"
    );
    let ph = l.model.phys;
    let g = &l.model.grid;
    let num = l.scene.spec.numerics;
    let st = TwoPhaseStepper::new(l.model.clone(), num).unwrap();
    let xv = st.dofs.gather(g, &l.state.v);
    let (_, _, dxy) = st.strain_s.rates(g, &xv);
    let gd = 2.0 * dxy[g.node(0, 0)].abs();
    let gd = (gd * gd + ph.gammadot_reg * ph.gammadot_reg).sqrt();
    let th = slope.to_radians();
    let phi = l.state.phi[0];
    let p_b = (ph.rho_s - ph.rho_f) * 9.81 * th.cos() * phi * g.y.w(0);
    let k = ph.rheology.number.number(gd, p_b, ph.d, ph.rho_s, ph.eta_f);
    let mu = ph.rheology.friction.mu_eq(k);
    let gap = (th.tan() - mu) / th.tan();
    eprintln!(
        "20 deg: layer {v:.4e} m/s, base shear rate {gd:.3} 1/s, p_b {p_b:.3} Pa, K {k:.3e}, \
         mu_eq {mu:.4} against tan {:.4}: {:.2} % left to the drag",
        th.tan(),
        100.0 * gap
    );
    assert!(v > 1e-4, "the layer should slide: {v:.3e} m/s");
    assert!(
        (0.0..0.08).contains(&gap),
        "mu_eq(K) = {mu:.4} against tan(theta) = {:.4}",
        th.tan()
    );
}
