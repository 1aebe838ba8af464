//! One time step of the two-phase model.
//!
//! Unknowns: the solid face velocities `v` and the fluid ones `u`, numbered `x = [v; u]` on the same
//! faces ([`FaceDofs`]: both phases share the normal wall conditions); `p_f`, `p_s`, `phi` at cell
//! centres. Per face `d` (control area `V_d`, length `A_d`, `phi_d` the area-weighted mean of its two
//! cells, `phi_e = max(phi_d, phi_empty)`):
//!
//! ```text
//!   m_s = rho_s phi_e V_d,   m_f = rho_f (1 - phi_d) V_d,   b_d = beta(phi_e, |u - v|) V_d
//! ```
//!
//! With the variable-step BDF2 coefficients `a0, a1, a2` of [`crate::timestepper`] (backward Euler on
//! the first step), `G` the pressure force of [`crate::operators`] (`(G p)_d = A_d (p_R - p_L)`) and
//! `K_s`, `K_f` the viscous operators of the strain rows of each phase's walls ([`crate::momentum`]):
//!
//! 1. the coefficients of the step are those of `phi^n` (phi is transported last, step 6);
//! 2. coefficients from the iterate `(x_k, p_s,k)` (first the extrapolation to `t^{n+1}`): per cell
//!    `gammadot_e`, `X`, `mu = mu_eq + tan psi`, `eta_s = min(mu p_s / gammadot_e, eta_max)`, and
//!    the closure in one form for both laws, linearised about the iterate,
//!
//!    ```text
//!      p_s = P - lambda (div v - T)
//!    ```
//!
//!    * critical pressure: `P = p_c(phi^n, gammadot_e)`, `T = 0`, `lambda = 1 / (K_p gammadot_e) +
//!      lambda_c`, with the implicit part of the critical pressure `lambda_c = dt phi p_c'` (the
//!      change of `p_c` through the change of `phi` that the new `div v` makes in step 6,
//!      `dphi = -dt phi div v`); with the dilation bound `tan_psi_max = m`, where the rate at
//!      the iterate's pressure `(p_c - p_s,k) / lambda` exceeds `m gammadot_e`: `T = m
//!      gammadot_e`, `lambda = eta_max` (the rate imposed, `p_s` its multiplier, as at the
//!      tan-psi form's clip), `P = p_c` kept for the energy's split;
//!    * tan psi: `div v = gammadot_e K_dil clip(phi - phi_eq(X(p_s)))` as a monotone graph
//!      between `div v` and `p_s` ([`tan_psi_closure`]), linearised about the iterate's
//!      pressure: `P = p_s,k`, `T` the law's rate at `p_s,k` (on the graph), `lambda` the chord
//!      to the graph's point at the iterate's rate (else the tangent); where the graph is
//!      vertical (the clip, or no pressure yet) the rate is fixed and `p_s` is its multiplier
//!      (`lambda = eta_max`, the cap of every lambda);
//!
//!    a cell is in contact when `phi >= phi_contact` and either its iterate carries a pressure or
//!    the closure gives one at the iterate's rate (`div v_k < T + P / lambda`), else its `p_s` and
//!    closure are zero; a cell at `phi_max` gets `lambda = eta_max`, `T >= 0` (it cannot compact);
//! 3. the closure as an augmented Lagrangian of its target rate: with `r = min(lambda, max(eta_s,
//!    eta_f, r_i, lambda_c))` (`r_i` = 10 times the grains' inertial stiffness in the projection, `A_c /
//!    (G^T A_vv G)_cc`, so that a packing whose p_s fell to zero is not left with `r = eta_f`;
//!    `lambda_c` the implicit elastic part of the critical pressure, so that a contact branch is
//!    imposed in one pass: without it a frictionless packing on the contact branch, where `eta_s
//!    = 0`, needed 20-40 passes and with 4 its Terzaghi consolidation was 4-98 % off,
//!    validation/terzaghi)
//!    and `T' = T + (P - p_s,k) / lambda` (the rate the closure gives at the iterate's
//!    pressure; `T' = T` where `lambda` is the cap), both the predictor and the projection impose
//!
//!    ```text
//!      p_s = p_s,k - r (div v - T')
//!    ```
//!
//!    and the Picard passes update `p_s,k` (the augmented-Lagrangian/Uzawa iteration of Fortin &
//!    Glowinski 1983 for a constraint on div v; `r` is a numerical weight, not a regularisation:
//!    a converged pass has `div v = T'`, the closure itself, whatever `r`, and exactly in one
//!    pass where `lambda <= r`). The coupled predictor, one SPD system in
//!    `x* = [v*; u*]`, implicit in the viscous, bulk (`r`) and drag terms (the drag pair
//!    `b (v - u)^2 / 2` is positive semi-definite), with the iterate's pore pressure:
//!
//!    ```text
//!      (a0 m_s/dt) v* + K_s(eta_s, r) v* + b (v* - u*) =
//!          -m_s (a1 v^n + a2 v^{n-1})/dt + m_s (g - A_s) - phi_e G p_f,k - G (p_s,k + r T')
//!      (a0 m_f/dt) u* + K_f(eta_f (1 - phi)) u* + b (u* - v*) =
//!          -m_f (a1 u^n + a2 u^{n-1})/dt + m_f (g - A_f) - (1 - phi_d) G p_f,k
//!    ```
//!
//!    `A_s`, `A_f` the explicit advection of each phase (extrapolated in time with BDF2), each
//!    weighted by the phase's own fraction ([`crate::advection::momentum_advection_of_phase`]:
//!    its momentum flux per unit of its mass; finding 13 of validation/twophase/README.md). Why not
//!    the whole `lambda` (up to `eta_max` = 1e9 Pa s for a clipped tan psi or a packing at
//!    phi_max): in `p_s = P - lambda div v` it loses the pressure to cancellation (the dense
//!    Rondon column, tan psi clipped everywhere, carried 1e5 Pa after one step and blew up); and
//!    imposing it in the projection alone (whose velocity correction sees the masses and the drag
//!    but not the solid viscosity, 1e6 times stiffer in a static core) leaves a splitting error
//!    that the passes do not remove: the same column dilated at a growing rate after 2 s, with
//!    -7000 Pa of pore pressure and a budget out by 1 J/m. A larger `r` (10 or 1e3 times eta_s)
//!    failed sooner (validation/twophase/README.md);
//! 4. projection on the mixture constraint *and* the closure together
//!    ([`super::projection`]): the increments of the pore pressure and of the solid pressure move
//!    each face through the 2x2 elimination of the drag, so that after the correction
//!    `D(phi_d v + (1 - phi_d) u) = 0` and the relation of step 3 hold exactly, with
//!    `p_s = p_s* + dp_s`, `p_s* = p_s,k - r (div v* - T')`. (The sketch of MODEL.md corrects the
//!    pore pressure alone; that correction splits between the phases by their masses and drag
//!    only and compacts a packing against its bulk stiffness: a settled bed then carried
//!    10^3-10^4 times its weight in p_s. Departure recorded in validation/twophase/README.md.)
//!    `p_f = p_f,k + dp_f`;
//! 5. solid pressure: `p_s = p_s* + dp_s` in the contact cells (the multiplier itself, not
//!    `P - lambda div v`); a cell where it comes out negative (a tension: no cohesion) is released
//!    from contact for the rest of the step and the pass is repeated without it (at most
//!    `numerics.tension_passes`, default 2, passes beyond `picard_max_iters`). Where that cap
//!    ends the passes with tensions, the last pass's projection is repeated with those cells'
//!    increments known, `dp_s = -p_s*` (their pressure zero, the closure left out): with
//!    `z = z_0 + z'`, `z_0` the known increments, the predictor is corrected by `z_0` through the
//!    faces' mobilities (`v_c = v* + dv(z_0)`, which moves the mixture rows' right-hand side) and
//!    the other contact cells' closure rows take `-(G^T A G)_v z_0 = G^T dv(z_0)` (their `p_s*`
//!    stays the momentum predictor's, the pressure its velocity felt); a cell the repeat puts
//!    in tension is cut in turn, at most `CUT_REPEATS` times (what remains is clipped, its work
//!    in `W_tension`). So the accepted velocity never feels a tension and the discrete energy
//!    identity holds with the accepted `p_s` (until 2026-12-25 the cap's tensions were clipped
//!    after the velocity had felt them: on the Rondon loose column at 75 x 24, `W_tension` 2.2 %
//!    of gravity's work over the first 20 steps; validation/twophase/README.md finding 19);
//! 6. Picard: repeat 2-5 with the new iterate (and its pore pressure in the predictor) until the
//!    relative change of `x` is below `picard_tol` or `picard_max_iters` is reached. The passes
//!    are inexact (`numerics.picard_forcing = f`, the forcing term of an inexact Newton method,
//!    Eisenstat & Walker 1996): a pass after the first and before the last that
//!    `picard_max_iters` schedules, following a pass whose change was not below `picard_tol`,
//!    solves the momentum only until its residual is `f` times the residual the iterate leaves
//!    in the pass's system, `r_0 = |b - A x_k| / |b|`: to `clamp(f r_0, rel_tol, PASS_TOL_MAX)`
//!    instead of `rel_tol` (the pass's own error is of the order of its change, 1e-4-1e-3 on the
//!    dense Rondon column: a residual far below it buys nothing). Relative to `r_0`, not to `b`
//!    alone, so that a pass near convergence still improves on the iterate (a tolerance fixed
//!    relative to `b` let such a solve return the iterate unchanged, and the Pailha layer's
//!    passes stalled). The first pass, the last and those beyond it (`tension_passes`) solve to
//!    `rel_tol`; the step's `momentum_residual` is that of those passes (a forced solve is held to
//!    its own tolerance by the solver, which fails the step otherwise), and a step whose passes
//!    converge at a forced pass accepts it. On the dense Rondon column at 300 x 96 (4 passes,
//!    `r_0` above 1e-3: the cap sets the tolerance) the momentum's CG takes 0.85x the time and
//!    the state moves by 1e-7-1e-6 in 88 steps until a contact release falls at another step
//!    (the creep's chaos); on the Pailha layer its reused factor then holds for more passes (a
//!    fifth of the factorisations, 0.8x the CPU to 200 s). Then
//!    transport `phi^{n+1}` by FCT with the new solid velocity (bounded, conservative;
//!    [`crate::advection::transport_fct_counted`]: a compressing velocity cannot pack a cell
//!    beyond `phi_max`, the packing limiter keeps the excess grains in their donor cells).
//!    Several passes are needed where cells enter or leave contact: with one pass the surface of
//!    a forming bed oscillates and the step fails (the settling case). With
//!    `numerics.picard_anderson = m` the passes are Anderson-accelerated ([`crate::anderson`],
//!    AA(m) on `[v; u; p_s; p_f]`, the least squares on the velocities; the history is cleared
//!    when the active set moves), and the accepted state is the last pass's own image.
//!    With `numerics.rate_passes = m` (0: off) the grains' viscosity follows the iterate's shear
//!    rate in the first `m` passes only: from pass `m + 1` on, `eta_s = mu p_s,k / gammadot_e,h`
//!    with the regularised rate `gammadot_e,h` of the iterate that pass `m` started from (its
//!    `mu`, pressure, closure and drag still follow the iterate). Where it follows every pass,
//!    the passes of a dense column stall (near-yield cells at a few `gammadot_reg`, whose
//!    viscosity the projection's correction, blind to that viscosity, changes by factors of
//!    1.4-5 at every pass); with the rate held they converge, and the result no longer depends
//!    on the number of passes (validation/rondon/README.md finding 11). `m = 1` would hold the
//!    extrapolated iterate's rate, an explicit viscosity: rejected.
//!
//! **Resting layers** (finding 14 of validation/twophase/README.md). The mean phi of a cell cannot
//! tell grains in suspension from a deposit thinner than the cell, and below `phi_contact` the
//! closure gives the latter neither pressure nor friction. A cell is a resting layer when
//! `phi_empty < phi < phi_contact`, it is not in contact, and it rests on a no-slip bottom wall
//! or on a cell in contact (the iterate's flags). Three terms, each on a switch of the scene:
//!
//! * `layer_faces`: the vertical faces take the grains of a surface cell (fraction `a`, denser
//!   below, sparser above) at its base, [`TwoPhaseStepper::half_fractions`]: its lower and upper
//!   halves hold `lo = a + theta (min(2a, p) - a)` and `hi = 2a - lo`, `p = max(a, phi_below)`
//!   (the jamming fraction at a wall), `theta = clamp(1 - phi_above / a, 0, 1)`; a face's
//!   `phi_d` is the area-weighted mean of the upper half below it and the lower half above it
//!   (the plain mean where `theta = 0`, and on the x-faces);
//! * `layer_friction`: the layer's base carries the Coulomb friction of its grains' buoyant
//!   weight `p_b = (rho_s - rho_f) g_n phi dy`, as a node viscosity on its base nodes,
//!   `eta_b = mu_eq(X(gammadot_n, p_b)) p_b / sqrt(gammadot_n^2 + gammadot_reg^2)` with the node's
//!   own rate `gammadot_n = 2 |D_xy|` (so `tau_xy = mu_eq p_b` when it slides), added to the
//!   mean of the cells' viscosities there ([`CellCoefficients::node_viscosity`]); the cells'
//!   normal stresses keep `eta_s = 0`, so a settling suspension still fills the cell;
//! * and the grains of the layer above its centre (the deposit's share of the upper half,
//!   `held = theta max(0, 2a - p)`) rest on it: an explicit solid pressure
//!   `p_hold = (rho_s - rho_f) g_n held dy / 2` in the layer holds the weight of the face above
//!   (it enters the predictor as `-G p_hold` and the energy as the solid pressure's work).
//!
//! Without them the face above a partly filled surface cell held half its grains as a mass the
//! transport never moves (its donor, the cell above, is empty); they settled at the terminal
//! velocity through it, the mixture constraint made the fluid flow up to compensate, and the
//! layer along the bed ran out without friction: the 003 collapse at St = 60 never stopped and
//! reached the box's end (r = 2.00 for every packing); with them it stops at r = 0.89-0.94.
//!
//! The step is rejected and retried with a smaller dt when a solve fails, a value is not finite,
//! phi leaves `[0, phi_max]`, or the end velocities give a Courant number above `cfl_reject`.
//! With `numerics.picard_reject = r > 0` a step (after the first) whose passes end with a
//! relative change above `r` is retried as well: with converged passes (`rate_passes`) the
//! dense column's creep otherwise meets release cascades (tens to hundreds of contact cells let
//! go in one step, a change of order one) whose times a perturbation of 1e-10 moves by seconds;
//! a smaller step through them keeps the run reproducible (validation/rondon/README.md finding
//! 11). At most [`PICARD_REJECT_HALVINGS`] such retries a step; if none converges, the first
//! attempt is accepted and the rule rests until a step converges again (that rest is not in
//! the checkpoint: a restarted run re-arms it). Off by default: with unconverged passes
//! (1e-4-1e-3) it would only shrink the step.
//!
//! Energy (per unit depth): kinetic `sum m v^2/2` of both phases, potential `-sum rho g.x A` (on
//! a grid periodic in x, the x-component's part is minus the work that component has done,
//! `-int sum m g_x v_x dt`: `-rho g_x x` has no periodic form), the
//! dissipation rates of the solid shear stress, the drag `b (u - v)^2` and the fluid stress, and
//! the work of the solid pressure `-p_s div v`, split for the critical-pressure closure into the
//! work of the critical pressure `-(P - lambda_c div v) div v` (the reversible storage of paper
//! 000's `e_c`) and the bulk dissipation (the rest, `(lambda - lambda_c) (div v)^2` where the
//! closure holds), in the budget `E = E_kin + E_pot + int (dissipation + critical work) dt`. With
//! the tan-psi closure all of `-p_s div v` is "bulk": negative where the packing dilates (the work
//! of dilatancy against p_s), paid by the tan psi part of the friction in the shear dissipation.
//! The energy identity of the discrete momentum equations is recorded term by term (the power of
//! the inertia terms on the accepted velocity against that of gravity, advection, the pore and
//! solid pressures, the viscous stresses and the drag: `R_identity` of diagnostics.csv, zero to
//! the solvers' tolerance), with the advection's work and the kinetic energy that the change of
//! the masses carries (`W_advection`, `E_kin_mass`: their sum is what the explicit advection
//! adds, zero in the continuum and negative with upwinding), the pore pressure's work (zero
//! where the mixture constraint holds) and that of a tension cut on a final pass (`W_tension`).
//! Paper 000's inequality (E can only fall) assumes `p_c(phi)`; with the rate-dependent
//! `p_c(phi, gammadot)` of MODEL.md the critical work is not a stored energy, and the budget is a
//! check only where `p_c` is small against `p_s` (measured: validation/twophase/README.md).

use super::projection::TwoFieldProjection;
use super::{Closure, TwoPhaseModel};
use crate::advection::{max_courant, momentum_advection_of_phase, transport_fct_counted};
use crate::error::{Error, Result};
use crate::field::{CellField, FaceVelocity, NodeField};
use crate::linsolve::{SolveInfo, SpdSolver};
use crate::model::{Numerics, TimeScheme};
use crate::momentum::{Restore, StressForm, TermSet, ViscousOperator};
use crate::operators::{DofFace, FaceDofs, FaceGeometry, interp_c2n, velocity_c};
use crate::physics::closures;
use crate::pressure;
use crate::strain::StrainOperator;
use crate::timestepper::{
    Attempt, Reject, Rejection, advance_with_retries, bdf2_coefficients, next_dt,
};
use crate::wall_friction::{self, WallFriction};
use std::sync::Arc;

/// The repeats of a final pass's projection that cut its tensions (module doc, step 5).
const CUT_REPEATS: usize = 8;

/// The loosest tolerance (true residual relative to the right-hand side) an inexact pass solves
/// the momentum to (`numerics.picard_forcing`).
pub const PASS_TOL_MAX: f64 = 1e-6;

/// The coefficient fields of the coupled operator, in the slice passed to its assembly.
const F_S_CELL: u8 = 0;
const F_S_NODE: u8 = 1;
const F_S_BULK: u8 = 2;
const F_F_CELL: u8 = 3;
const F_F_NODE: u8 = 4;
const F_F_BULK: u8 = 5;
const F_DRAG: u8 = 6;
/// the node viscosities on the friction walls (the node fields themselves, with the walls' series
/// viscosity: [`crate::wall_friction`]), fields of their own for the walls' dissipation
const F_S_WALL: u8 = 7;
const F_F_WALL: u8 = 8;
/// The fields whose terms change within a time step (the grains' stress and bulk term, the
/// drag; the fluid's bulk field is empty), by field index: the passes add them to the masses and
/// the fluid's stress, assembled once a step.
const CHANGING: [bool; 9] = {
    let mut c = [false; 9];
    let changing = [F_S_CELL, F_S_NODE, F_S_BULK, F_F_BULK, F_DRAG, F_S_WALL];
    let mut k = 0;
    while k < changing.len() {
        c[changing[k] as usize] = true;
        k += 1;
    }
    c
};

/// Width of the band below phi_max where a packing counts as full.
const PHI_MAX_BAND: f64 = 1e-6;

/// Floor of the augmented-Lagrangian weight, in units of the grains' inertial stiffness in the
/// projection (`A_c / (G^T A_vv G)_cc`).
const AL_FLOOR: f64 = 10.0;

/// One cell's data for [`tan_psi_closure`].
struct TanPsiCell<'a> {
    rheo: &'a closures::GranularRheology,
    k_dil: f64,
    tan_max: Option<f64>,
    phi: f64,
    /// regularised shear rate (1/s)
    gde: f64,
    /// the iterate's divergence of the solid velocity (1/s) and solid pressure (Pa)
    div: f64,
    p_k: f64,
    /// dt phi (s): the change of phi that `div v` makes in the step, `-dt phi div v`
    dt_phi: f64,
    d: f64,
    rho_s: f64,
    eta_f: f64,
    eta_max: f64,
}

/// The tan-psi closure `div v = gammadot K_dil clip(phi' - phi_eq(X(p_s)))` (critical-state
/// dilatancy, Roux & Radjai 1998, Pailha & Pouliquen 2009, 003 eq. 4.5; the volume form of
/// MODEL.md section 3; `phi' = phi - dt phi div v` the packing at the end of the step) as `(P, T,
/// lambda, lambda_c)` of `p_s = P - lambda (div v - T)`, linearised about the iterate's pressure.
///
/// The law is a monotone graph between `div v` and `p_s`: the rate at a pressure is
///
/// ```text
///   T(p) = clip(kappa (phi - phi_eq(X(p)))),   kappa = gammadot K_dil / (1 + c),  c = gammadot K_dil dt phi
/// ```
///
/// (the clip `+-gammadot tan_max`, none without one), decreasing in `p` from its value at `p -> 0`
/// (`X -> inf`, `phi_eq -> 0`: a packing without pressure dilates) to `kappa (phi - phi_j)` at
/// `p -> inf`, the rate a packing keeps at infinite pressure. So it is linearised at `p_k`:
/// `P = p_k`, `T = T(p_k)`, and `lambda` the chord of the graph from `(T(p_k), p_k)` to its
/// point at the iterate's rate, `(div v_k, p_c(phi - div v_k / kappa))`, where that point exists
/// (a secant through two points of a monotone graph: it does not overshoot the way the tangent
/// at a small `p_k` does, and it becomes the tangent as the passes converge); else the tangent
/// `-dp/dT = p_c'(phi_eq(p_k)) / kappa` (from the slope of the critical pressure, the inverse of
/// phi_eq; `lambda_c = dt phi p_c'`). Where the graph is vertical at `p_k` (the clip active, or
/// `phi_eq` clamped at 0) `lambda = eta_max`: the rate is imposed and `p_s` is its multiplier. A
/// cell without pressure that separates faster than the dilation clip is not in contact (all
/// zero).
///
/// Why about the pressure and not about the rate: the rate a packing reaches at the iterate's
/// pressure is then on the graph, `T >= kappa (phi - phi_j)` whatever `p_k`. Linearised about the
/// iterate's rate instead (`P = p_c(phi - div v_k / kappa)`, `lambda = p_c' / kappa`), the tangent
/// is nearly flat where `p_c` is small and the augmented Lagrangian's target `T + (P - p_k) /
/// lambda` (the rate at which the tangent reaches `p_k`) came out as a compaction of -2e4 1/s for a
/// cell at `phi = 0.61 > phi_c`: the 003 collapse packed to `phi_max` = 0.64 everywhere within
/// 0.1 s and crept without arresting (validation/twophase/README.md, finding 12).
fn tan_psi_closure(q: TanPsiCell) -> (f64, f64, f64, f64) {
    let gd = q.gde;
    let m = q.tan_max.unwrap_or(f64::INFINITY);
    let c = gd * q.k_dil * q.dt_phi;
    let kappa = gd * q.k_dil / (1.0 + c);
    let div_hi = gd * m;
    let p_k = q.p_k.max(0.0);
    if p_k <= 0.0 && q.div >= div_hi {
        return (0.0, 0.0, 0.0, 0.0);
    }
    // (with the out-of-equilibrium law, its fraction: the graph and its inverse below are those
    // of the law's curve)
    let phi_eq = q.rheo.equilibrium_fraction(gd, p_k, q.d, q.rho_s, q.eta_f);
    let free = kappa * (q.phi - phi_eq);
    let rate = free.clamp(-div_hi, div_hi);
    if rate != free || phi_eq <= 0.0 || p_k <= 0.0 {
        return (p_k, rate, q.eta_max, 0.0);
    }
    let pc = |phi_eff: f64| -> Option<(f64, f64)> {
        q.rheo
            .critical_pressure_and_slope(phi_eff, gd, q.d, q.rho_s, q.eta_f)
            .filter(|(p, s)| p.is_finite() && s.is_finite())
    };
    let Some((_, dpc)) = pc(phi_eq).filter(|(_, s)| *s > 0.0) else {
        return (p_k, rate, q.eta_max, 0.0);
    };
    // the chord to the graph's point at the iterate's rate, where there is one (the secant
    // through two points of the monotone graph: it cannot overshoot the way the tangent at a
    // small p_k does), else the tangent at p_k
    let tangent = dpc / kappa;
    let chord = pc(q.phi - q.div / kappa)
        .map(|(p_div, _)| (p_div - p_k) / (rate - q.div))
        .filter(|c| c.is_finite() && *c > 0.0 && (rate - q.div).abs() > 1e-9 * rate.abs().max(gd));
    let lambda = chord.unwrap_or(tangent).min(q.eta_max);
    (p_k, rate, lambda, (q.dt_phi * dpc).min(lambda))
}

/// The state of a two-phase run.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoPhaseState {
    pub t: f64,
    pub step: u64,
    pub dt: f64,
    pub phi: CellField,
    /// solid velocity (m/s)
    pub v: FaceVelocity,
    /// fluid velocity (m/s)
    pub u: FaceVelocity,
    /// pore (fluid) pressure (Pa)
    pub p_f: CellField,
    /// solid (granular) pressure (Pa)
    pub p_s: CellField,
    /// one step back (BDF2): v, u, p_f
    pub prev: Option<Box<(FaceVelocity, FaceVelocity, CellField)>>,
    /// the last pressure increment (initial guess of the next projection)
    pub dp: CellField,
    /// accumulated energy terms (J per unit depth)
    pub energy: EnergyAccount,
}

/// Time integrals of the dissipation rates and of the critical-pressure work.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyAccount {
    pub solid_shear: f64,
    pub solid_bulk: f64,
    pub drag: f64,
    pub fluid_viscous: f64,
    /// the friction walls' (Navier, Coulomb) dissipation, both phases, with that of the half
    /// cell between the wall and its first tangential unknown ([`crate::wall_friction`])
    #[serde(default)]
    pub wall_friction: f64,
    /// `-int int p_c div v`: the energy stored in (or released from) the critical state
    pub critical_work: f64,
    /// work of the outlet pressure on the mixture flux leaving the domain, and of an outlet's
    /// load on the grains crossing it
    pub outlet_work: f64,
    /// work done by gravity on both phases, `int sum m g.v dt` (with the potential energy from the
    /// transported phi, the difference measures the mismatch of momentum and transport)
    #[serde(default)]
    pub gravity_work: f64,
    /// the part of `gravity_work` done by gravity's x-component (on the x-faces): on a grid
    /// periodic in x it stands in the potential energy for that component, whose `-rho g_x x`
    /// has no periodic form (a tilted layer flowing round would never lose it)
    #[serde(default)]
    pub gravity_work_x: f64,
    /// the power of the explicit momentum advection on the accepted velocity, `-int sum m A.x dt`
    #[serde(default)]
    pub advection_work: f64,
    /// the kinetic energy that the change of the masses over a step carries, `sum (m^{n+1} -
    /// m^n) x^2 / 2` (in the continuum it cancels the advection's work)
    #[serde(default)]
    pub mass_kinetic: f64,
    /// the power of the pore pressure on both phases (zero where the mixture constraint holds)
    #[serde(default)]
    pub pore_work: f64,
    /// the discrete energy identity's residual: the power of the inertia terms on the accepted
    /// velocity minus that of all the forces (zero up to the solvers' tolerance)
    #[serde(default)]
    pub identity_residual: f64,
    /// the work of the tensions that the active set cut to zero on the final pass
    #[serde(default)]
    pub tension_work: f64,
}

impl EnergyAccount {
    pub fn total_dissipated(&self) -> f64 {
        self.solid_shear + self.solid_bulk + self.drag + self.fluid_viscous + self.wall_friction
    }
}

/// The energy of a state (J per unit depth).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Energy {
    pub kinetic_solid: f64,
    pub kinetic_fluid: f64,
    pub potential: f64,
    /// kinetic + potential + dissipated + critical work + outlet work: non-increasing
    pub budget: f64,
}

impl TwoPhaseState {
    /// A state at rest.
    pub fn at_rest(
        grid: &crate::grid::Grid,
        phi: CellField,
        p_f: CellField,
        p_s: CellField,
    ) -> Self {
        Self {
            t: 0.0,
            step: 0,
            dt: 0.0,
            phi,
            v: FaceVelocity::zeros(grid),
            u: FaceVelocity::zeros(grid),
            p_f,
            p_s,
            prev: None,
            dp: CellField::zeros(grid),
            energy: EnergyAccount::default(),
        }
    }

    pub fn all_finite(&self) -> bool {
        self.phi.all_finite()
            && self.v.all_finite()
            && self.u.all_finite()
            && self.p_f.all_finite()
            && self.p_s.all_finite()
    }
}

/// What one accepted step did.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct TwoPhaseReport {
    pub dt: f64,
    pub momentum: SolveInfo,
    pub pressure: SolveInfo,
    pub momentum_iters: usize,
    pub pressure_iters: usize,
    /// the largest true relative residual of the momentum solves held to `rel_tol` (not the
    /// inexact passes', each held to its own tolerance)
    pub momentum_residual: f64,
    pub pressure_residual: f64,
    pub picard_iters: usize,
    /// the inexact passes (`numerics.picard_forcing`)
    pub forced_passes: usize,
    pub picard_change: f64,
    pub retries: usize,
    pub courant: f64,
    pub grain_outflow: f64,
    /// cells in enduring contact (p_s from the closure)
    pub contact_cells: usize,
    /// cells whose incoming grain fluxes the packing limiter cut
    pub packing_limited: usize,
    /// cells released from contact during the step (their multiplier came out as a tension)
    pub released: usize,
    /// projections repeated on the final pass to cut its tensions (module doc, step 5)
    pub cut_projections: usize,
}

/// Per-cell closure coefficients of one iterate.
#[derive(Clone, Debug)]
pub struct CellCoefficients {
    pub gammadot: CellField,
    /// friction coefficient mu (0 outside contact), the number X, tan psi, phi_eq
    pub mu: CellField,
    pub number: CellField,
    pub tan_psi: CellField,
    pub phi_eq: CellField,
    /// solid shear viscosity, bulk viscosity lambda, its critical-pressure part lambda_c
    pub eta_s: CellField,
    pub lambda: CellField,
    pub lambda_c: CellField,
    /// the closure's reference pressure P (the critical pressure, or the tan-psi iterate's p_s;
    /// 0 outside contact) and target divergence T: `p_s = P - lambda (div v - T)`
    pub p_c: CellField,
    pub target: CellField,
    /// contact flag (1 or 0)
    pub contact: Vec<bool>,
    /// the normal stress at the base of a resting layer (Pa; 0 elsewhere): the buoyant weight of
    /// the grains of a cell below `phi_contact` on a no-slip wall or on a cell in contact
    pub p_layer: CellField,
    /// the resting layers' Coulomb friction at their base, as a viscosity at the nodes (Pa s)
    pub eta_base: NodeField,
    /// the solid pressure that holds a resting layer's grains above its centre (Pa; explicit)
    pub p_hold: CellField,
    /// the friction walls' nodes and their series viscosity (Pa s; [`crate::wall_friction`])
    pub wall_eta: Vec<(usize, f64)>,
}

impl CellCoefficients {
    fn new(g: &crate::grid::Grid) -> Self {
        let z = CellField::zeros(g);
        Self {
            gammadot: z.clone(),
            mu: z.clone(),
            number: z.clone(),
            tan_psi: z.clone(),
            phi_eq: z.clone(),
            eta_s: z.clone(),
            lambda: z.clone(),
            lambda_c: z.clone(),
            target: z.clone(),
            p_layer: z.clone(),
            p_hold: z.clone(),
            p_c: z,
            contact: vec![false; g.ncells()],
            eta_base: NodeField::zeros(g),
            wall_eta: Vec::new(),
        }
    }

    /// The solid shear viscosity at the nodes: the cells' mean plus the resting layers' base
    /// friction, and on a friction wall the series viscosity of the half cell and the wall.
    pub fn node_viscosity(&self, g: &crate::grid::Grid) -> NodeField {
        let mut n = self.bulk_node_viscosity(g);
        for &(node, eta) in &self.wall_eta {
            n[node] = eta;
        }
        n
    }

    /// [`Self::node_viscosity`] without the friction walls.
    fn bulk_node_viscosity(&self, g: &crate::grid::Grid) -> NodeField {
        let mut n = interp_c2n(g, &self.eta_s);
        for (a, b) in n.as_mut_slice().iter_mut().zip(self.eta_base.as_slice()) {
            *a += b;
        }
        n
    }
}

/// Gravity per unknown, `[solid, fluid]`: one pair for the x-face unknowns (the first `n_x`),
/// one for the y-face ones.
#[derive(Clone, Copy, Debug)]
struct GravityOfDofs {
    n_x: usize,
    x: [f64; 2],
    y: [f64; 2],
}

impl GravityOfDofs {
    #[inline]
    fn of(&self, d: usize) -> [f64; 2] {
        if d < self.n_x { self.x } else { self.y }
    }
}

/// The two-phase solver: operators, factorisations, workspace.
pub struct TwoPhaseStepper {
    pub model: TwoPhaseModel,
    pub num: Numerics,
    pub dofs: Arc<FaceDofs>,
    pub geo: FaceGeometry,
    pub strain_s: Arc<StrainOperator>,
    pub strain_f: Arc<StrainOperator>,
    op: ViscousOperator,
    /// the momentum matrix as the Picard passes start it (the masses and the fluid's stress of
    /// the step), at the slots the passes' terms write ([`CHANGING`])
    restore: Restore,
    press: TwoFieldProjection,
    pub mom_solver: SpdSolver,
    pub p_solver: SpdSolver,
    /// gravity per unknown, `[solid, fluid]` (m/s2): along x in a tilted tank (`tilted_tank`)
    /// the fluid's hydrostatic pressure gradient `rho_f g_x` takes the fluid's weight and the
    /// grains' buoyancy, `[g_x (1 - rho_f / rho_s), 0]`
    /// (one pair for the x-face unknowns, one for the y-face ones: a pair per unknown was 3.7 MB
    /// at 115,200 cells)
    g_dof: GravityOfDofs,
    /// the coefficients of the last iterate (for output)
    pub coef: CellCoefficients,
    cell_area: Vec<f64>,
    /// cell-centre heights (for the potential energy)
    cell_y: Vec<f64>,
    /// the reference point of the potential energy: on the outlet (fluid that enters or leaves
    /// there carries no potential energy with it, so the budget needs no flux term for it)
    pot_ref: [f64; 2],
    /// the rejected attempts since the caller last drained this list
    pub rejections: Vec<Rejection>,
    /// the friction walls (Navier, Coulomb) of the grains and of the fluid (Navier only)
    pub walls_s: WallFriction,
    pub walls_f: WallFriction,
    /// the attempts of this step redone for `numerics.picard_reject`, and the first of them
    pass_rejections: usize,
    first_unconverged: Option<Box<(TwoPhaseState, TwoPhaseReport)>>,
    /// after a step that no halving converged, until a step converges again: no such retries
    reject_suspended: bool,
    /// the attempts of this step so far, and the index among them of the first attempt that
    /// `picard_reject` redid (attempts before it may have been rejected for other reasons)
    attempts: usize,
    first_redone: usize,
    /// the step's first redone attempt stood after its halvings: the last halving's dt and its
    /// passes' change (the attempt discarded in its favour, for rejections.csv)
    first_stood: Option<(f64, f64)>,
}

/// The halvings of a step that `numerics.picard_reject` asks for at most: if none of them ends
/// its passes below the threshold, the first attempt is accepted, at its own dt, and the rule
/// rests until a step's passes end below it again (a run is not stopped for them, its step does
/// not shrink from one such step to the next, and a stretch of steps that no step size
/// converges is not paid seven times: capping the halvings alone let the next step start at
/// dt / 64 and halve again, and a 16 s run of the dense Rondon column reached dt_min at 9.52 s;
/// with the cap and the first attempt kept, each of its steps from 9.52 s on took 7 attempts).
/// A release cascade of that column needed 4 (validation/rondon/README.md finding 11).
const PICARD_REJECT_HALVINGS: usize = 6;

impl TwoPhaseStepper {
    pub fn new(model: TwoPhaseModel, num: Numerics) -> Result<Self> {
        let g = &model.grid;
        let dofs = Arc::new(FaceDofs::new(g, &model.solid_bc));
        let dofs_f = FaceDofs::new(g, &model.fluid_bc);
        if dofs_f != *dofs {
            return Err(Error::Other(
                "walls: the solid and fluid walls number different velocity unknowns".into(),
            ));
        }
        let geo = FaceGeometry::new(g, &model.solid_bc, &dofs);
        let walls_s = WallFriction::new(g, &model.solid_bc, &dofs, model.phys.gammadot_reg);
        let walls_f = WallFriction::new(g, &model.fluid_bc, &dofs, model.phys.gammadot_reg);
        if walls_f.nonlinear() {
            return Err(Error::Other(
                "walls: Coulomb friction is a law of the grains' walls, not of the fluid's".into(),
            ));
        }
        let strain_s = Arc::new(StrainOperator::new(g, &model.solid_bc, &dofs));
        // (one operator for both phases where their walls are the same: 9.5 MB at 89,856 cells)
        let strain_f = if model.fluid_bc == model.solid_bc {
            Arc::clone(&strain_s)
        } else {
            Arc::new(StrainOperator::new(g, &model.fluid_bc, &dofs))
        };
        let n = dofs.n();
        let mut set = TermSet::default();
        set.push_stress(
            g,
            &strain_s,
            StressForm {
                deviatoric: true,
                bulk: true,
            },
            0,
            [F_S_CELL, F_S_NODE, F_S_BULK, F_S_WALL],
        );
        set.push_stress(
            g,
            &strain_f,
            StressForm {
                deviatoric: true,
                bulk: false,
            },
            n as u32,
            [F_F_CELL, F_F_NODE, F_F_BULK, F_F_WALL],
        );
        set.reserve(n);
        for d in 0..n {
            set.push_pair(d, d + n, F_DRAG, geo.volume[d]);
        }
        let op = ViscousOperator::from_terms(
            2 * n,
            set,
            StressForm {
                deviatoric: true,
                bulk: true,
            },
            None,
        );
        let restore = op.restore_for(&CHANGING);
        let press = TwoFieldProjection::new(&geo, g.ncells(), model.solid_bc.has_outlet());
        let ph = &model.phys;
        let g_dof = GravityOfDofs {
            n_x: dofs.n_x(),
            x: if ph.tilted_tank {
                [model.gravity[0] * (1.0 - ph.rho_f / ph.rho_s), 0.0]
            } else {
                [model.gravity[0]; 2]
            },
            y: [model.gravity[1]; 2],
        };
        let cell_area = (0..g.ncells())
            .map(|c| g.area(c % g.nx(), c / g.nx()))
            .collect();
        let cell_y = (0..g.ncells()).map(|c| g.y.c(c / g.nx())).collect();
        let bc = &model.solid_bc;
        let pick = |lo: bool, hi: bool, a: f64, b: f64| match (lo, hi) {
            (true, false) => a,
            (false, true) => b,
            (true, true) => 0.5 * (a + b),
            _ => 0.0,
        };
        let pot_ref = [
            pick(
                bc.left.is_outlet(),
                bc.right.is_outlet(),
                g.x.node(0),
                g.x.node(g.nx()),
            ),
            pick(
                bc.bottom.is_outlet(),
                bc.top.is_outlet(),
                g.y.node(0),
                g.y.node(g.ny()),
            ),
        ];
        let mut mom_solver = SpdSolver::new("two-phase momentum", num.momentum_solver);
        {
            let (d, grid) = (Arc::clone(&dofs), g.clone());
            mom_solver.set_near_null(move || d.near_null(&grid, 2));
        }
        // the fluid's unknowns couple to the grains' only through the drag of their own face:
        // the factor may eliminate them by their diagonal (linsolve::Elimination)
        mom_solver.set_split(dofs.n());
        // and the grains' unknowns outside contact are decoupled in the Schur complement of
        // that elimination (no solid stress there), the solid pressures outside contact in the
        // projection (held at zero): the factors leave them out (linsolve::Core)
        mom_solver.set_reducible((0..2 * dofs.n()).map(|i| i < dofs.n()).collect());
        let mut p_solver = SpdSolver::new("pore pressure", num.pressure_solver);
        let ncells = g.ncells();
        p_solver.set_reducible((0..2 * ncells).map(|i| i % 2 == 1).collect());
        p_solver.set_near_null(move || crate::amg::NearNull::interleaved(ncells, 2));
        // the unknowns' positions, for the factors' nested dissection (linsolve::FillOrdering)
        {
            let d = Arc::clone(&dofs);
            mom_solver.set_coordinates(move || d.positions(2));
            let nx = g.nx();
            p_solver.set_coordinates(move || crate::operators::cell_positions(nx, ncells, 2));
        }
        Ok(Self {
            mom_solver,
            p_solver,
            coef: CellCoefficients::new(g),
            dofs,
            geo,
            strain_s,
            strain_f,
            op,
            restore,
            press,
            g_dof,
            cell_area,
            cell_y,
            pot_ref,
            model,
            num,
            rejections: Vec::new(),
            walls_s,
            walls_f,
            pass_rejections: 0,
            first_unconverged: None,
            reject_suspended: false,
            attempts: 0,
            first_redone: 0,
            first_stood: None,
        })
    }

    pub fn phi_max(&self) -> f64 {
        self.model.phys.phi_max
    }

    /// The area-weighted mean of a cell field on the faces (of the two half cells).
    pub fn face_phi(&self, phi: &CellField) -> Vec<f64> {
        let m = self.geo.masses(&self.model.grid, phi);
        m.iter().zip(&self.geo.volume).map(|(a, v)| a / v).collect()
    }

    /// The grain fraction `phi_d` of each face's control volume: the area-weighted mean of the
    /// two half cells' fractions, with a vertical face taking the upper half of the cell below
    /// and the lower half of the cell above from [`Self::half_fractions`] (resting layers), the
    /// plain mean without them.
    pub fn face_grains(&self, phi: &CellField) -> Vec<f64> {
        let Some((lo, hi)) = self.half_fractions(phi) else {
            return self.face_phi(phi);
        };
        let g = &self.model.grid;
        (0..self.dofs.n())
            .map(|d| {
                let (mut m, mut v) = (0.0, 0.0);
                let y_face = matches!(self.dofs.face(d), DofFace::Y { .. });
                for (c, upper) in [(self.geo.low(d), true), (self.geo.high(d), false)] {
                    let Some(c) = c else { continue };
                    let a = 0.5 * g.area(c % g.nx(), c / g.nx());
                    let f = match (y_face, upper) {
                        (false, _) => phi[c],
                        (true, true) => hi[c],
                        (true, false) => lo[c],
                    };
                    m += f * a;
                    v += a;
                }
                m / v
            })
            .collect()
    }

    /// The grain fractions of the lower and upper halves of each cell where the grains of a
    /// surface cell rest on what is below it (None with `layer_faces = false`, or gravity not
    /// towards -y). A cell of fraction `a` under a sparser cell (`phi_up`) and over a denser one
    /// (`phi_dn`; at an impermeable bottom the deposit's fraction, the jamming fraction `phi_c`)
    /// holds, in the limit of a sharp surface, a deposit of fraction `p = max(a, phi_dn)` and
    /// thickness `a dy / p` at its base:
    ///
    /// ```text
    ///   lo = a + theta (min(2a, p) - a),   hi = 2a - lo,   theta = clamp(1 - phi_up / a, 0, 1)
    /// ```
    ///
    /// (`theta` = 1 under an empty cell, 0 in a uniform column, where `lo = hi = a`; continuous in
    /// every fraction; `lo + hi = 2a`, so the grains of the faces' control volumes are those of
    /// the cells). Without it, the face above a partly filled surface cell holds half the cell's
    /// grains as a mass that the transport never moves (its donor, the cell above, is empty):
    /// they settle at the terminal velocity through the face, and the mixture constraint makes
    /// the fluid flow up through it to compensate, a forced circulation that did not decay
    /// (validation/twophase/README.md, finding 14).
    pub fn half_fractions(&self, phi: &CellField) -> Option<(Vec<f64>, Vec<f64>)> {
        if !self.model.phys.layer_faces || self.model.gravity[1] >= 0.0 {
            return None;
        }
        let mut lo = phi.as_slice().to_vec();
        let mut hi = lo.clone();
        for c in 0..phi.len() {
            if let Some((l, h, _)) = self.half_split(phi, c) {
                lo[c] = l;
                hi[c] = h;
            }
        }
        Some((lo, hi))
    }

    /// `(lo, hi, held)` of one cell for [`Self::half_fractions`] (None where the cell has no
    /// support below or is in the top row): `held = theta max(0, 2a - p)`, the deposit's share of
    /// the upper half (the rest of `hi`, `(1 - theta) a`, is the share of a suspension).
    fn half_split(&self, phi: &CellField, c: usize) -> Option<(f64, f64, f64)> {
        let g = &self.model.grid;
        let (nx, ny) = (g.nx(), g.ny());
        let (a, j) = (phi[c], c / nx);
        if a <= 0.0 || j + 1 >= ny {
            return None;
        }
        let dn = match j {
            0 if self.model.solid_bc.bottom.is_wall() => self.model.phys.rheology.phi_jam(),
            0 => return None,
            _ => phi[c - nx],
        };
        let p = a.max(dn);
        let theta = (1.0 - phi[c + nx] / a).clamp(0.0, 1.0);
        let lo = a + theta * ((2.0 * a).min(p) - a);
        Some((lo, 2.0 * a - lo, theta * (2.0 * a - p).max(0.0)))
    }

    /// Courant rate of both velocities.
    pub fn courant_rate(&self, s: &TwoPhaseState) -> f64 {
        let g = &self.model.grid;
        max_courant(g, &s.v).max(max_courant(g, &s.u))
    }

    /// The dt for the next step: `cfl / C`, the growth limit and `dt_max`.
    pub fn propose_dt(&self, s: &TwoPhaseState, dt_max: f64, dt_init: f64) -> f64 {
        self.propose_dt_from(s, s.dt, dt_max, dt_init)
    }

    /// [`Self::propose_dt`] grown from `dt_prev` instead of the last step
    /// ([`crate::timestepper::dt_to_grow_from`]).
    pub fn propose_dt_from(
        &self,
        s: &TwoPhaseState,
        dt_prev: f64,
        dt_max: f64,
        dt_init: f64,
    ) -> f64 {
        next_dt(&self.num, self.courant_rate(s), dt_prev, dt_max, dt_init)
    }

    /// Divergence of the solid velocity per cell (1/s).
    pub fn div_cells(&self, xv: &[f64]) -> Vec<f64> {
        let mut d = self.geo.div(xv, self.model.grid.ncells());
        for (v, a) in d.iter_mut().zip(&self.cell_area) {
            *v /= a;
        }
        d
    }

    /// Closure coefficients of every cell for `phi`, the solid velocity `xv`, the solid pressure
    /// `p_s` and the implicit weight `dt_a0`: the length of the transport's step over which phi
    /// moves, the step's `dt` (a forward step of the transport; 0: no implicit critical-pressure
    /// part).
    pub fn coefficients(&mut self, phi: &CellField, xv: &[f64], p_s: &CellField, dt_a0: f64) {
        self.coefficients_excluding(phi, xv, p_s, dt_a0, &[], None);
    }

    /// [`Self::coefficients`] with the cells flagged in `released` (if not empty) out of contact,
    /// and with `held` (if given) the regularised rate `gammadot_e` of each cell that the grains'
    /// viscosity `mu p_s / gammadot_e` takes instead of the iterate's (`numerics.rate_passes`).
    fn coefficients_excluding(
        &mut self,
        phi: &CellField,
        xv: &[f64],
        p_s: &CellField,
        dt_a0: f64,
        released: &[bool],
        held: Option<&[f64]>,
    ) {
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let gd = self
            .strain_s
            .shear_rate_scaled(g, xv, &self.walls_s.rate_scale());
        let div = self.div_cells(xv);
        let c = &mut self.coef;
        let k_dil = ph.rheology.dilatancy.map_or(0.0, |d| d.k_dil);
        for k in 0..phi.len() {
            let gde = (gd[k] * gd[k] + ph.gammadot_reg * ph.gammadot_reg).sqrt();
            c.gammadot[k] = gd[k];
            // every closure in the form p_s = P - lambda (div v - T) about the iterate
            let (p_ref, target, lambda, lambda_c) = match ph.closure {
                Closure::CriticalPressure { k_p, tan_psi_max } if phi[k] >= ph.phi_contact => {
                    let (p_c, dpc) = closures::critical_pressure_with_slope(
                        &ph.rheology,
                        &ph.jamming,
                        phi[k],
                        gde,
                        ph.d,
                        ph.rho_s,
                        ph.eta_f,
                    );
                    let lambda_c = dt_a0 * phi[k] * dpc.max(0.0);
                    let lambda = 1.0 / (k_p * gde) + lambda_c;
                    match tan_psi_max {
                        // the dilation bound: where the closure at the iterate's pressure dilates
                        // faster than gammadot_e tan_psi_max, that rate is imposed and p_s is its
                        // multiplier (the graph's vertical end, as the tan-psi form's clip); P
                        // stays p_c for the energy's split and the output
                        Some(m) if (p_c - p_s[k].max(0.0)) / lambda > m * gde => {
                            (p_c, m * gde, ph.eta_max, 0.0)
                        }
                        _ => (p_c, 0.0, lambda, lambda_c),
                    }
                }
                Closure::TanPsi if phi[k] >= ph.phi_contact => tan_psi_closure(TanPsiCell {
                    rheo: &ph.rheology,
                    k_dil,
                    tan_max: ph.rheology.dilatancy.and_then(|dl| dl.tan_psi_max),
                    phi: phi[k],
                    gde,
                    div: div[k],
                    p_k: p_s[k],
                    dt_phi: dt_a0 * phi[k],
                    d: ph.d,
                    rho_s: ph.rho_s,
                    eta_f: ph.eta_f,
                    eta_max: ph.eta_max,
                }),
                _ => (0.0, 0.0, 0.0, 0.0),
            };
            // a packing at phi_max cannot compact further: its bulk viscosity is the cap (the
            // transport's packing limiter holds phi there; the momentum has to agree with it)
            let (lambda, target) = if phi[k] >= ph.phi_max - PHI_MAX_BAND {
                (ph.eta_max, target.max(0.0))
            } else {
                (lambda.min(ph.eta_max), target)
            };
            // enduring contact: the iterate carries a pressure, or the closure gives one at the
            // iterate's rate
            let contact = phi[k] >= ph.phi_contact
                && !released.get(k).copied().unwrap_or(false)
                && (p_s[k] > 0.0 || (lambda > 0.0 && div[k] < target + p_ref / lambda));
            c.contact[k] = contact;
            let loc = ph
                .rheology
                .local(phi[k], gde, p_s[k], ph.d, ph.rho_s, ph.eta_f);
            c.number[k] = loc.x.min(1e6);
            c.phi_eq[k] = loc.phi_eq;
            if contact {
                c.p_c[k] = p_ref;
                c.target[k] = target;
                c.lambda[k] = lambda;
                c.lambda_c[k] = lambda_c.min(lambda);
                c.mu[k] = loc.mu.max(0.0);
                c.tan_psi[k] = loc.tan_psi;
                let gde_eta = held.map_or(gde, |h| h[k]);
                c.eta_s[k] = (c.mu[k] * p_s[k].max(0.0) / gde_eta).min(ph.eta_max);
            } else {
                c.p_c[k] = 0.0;
                c.target[k] = 0.0;
                c.lambda[k] = 0.0;
                c.lambda_c[k] = 0.0;
                c.mu[k] = 0.0;
                c.tan_psi[k] = 0.0;
                c.eta_s[k] = 0.0;
            }
        }
        self.resting_layers(phi, xv);
        self.friction_walls(phi, xv, p_s);
    }

    /// The series viscosity of the grains' friction walls for the iterate `xv` (its tangential
    /// velocity) and the normal stress of the grains on the wall: a contact cell's `p_s` carried
    /// down its lower half by the buoyant weight, a resting layer's `p_layer` (the weight of its
    /// grains) ([`crate::wall_friction`]).
    fn friction_walls(&mut self, phi: &CellField, xv: &[f64], p_s: &CellField) {
        if self.walls_s.is_empty() {
            return;
        }
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let c = &mut self.coef;
        let w_n = (ph.rho_s - ph.rho_f) * -self.model.gravity[1];
        // per cell the stress that `normal_stress` carries to the wall (it adds w_n phi h, the
        // lower half's weight, where the stress is positive): in contact the normal stress
        // p_s - 2 eta_s D'_nn (the grains' stress is deviatoric, the bulk part is in p_s), in a
        // resting layer half its weight (p_layer is the weight of its whole cell)
        let (dxx, dyy, _) = self.strain_s.rates(g, xv);
        let sigma = |k: usize, side| {
            if c.contact[k] {
                let t = (dxx[k] + dyy[k]) / 3.0;
                let d_nn = wall_friction::normal_rate(side, dxx[k], dyy[k]) - t;
                p_s[k] - 2.0 * c.eta_s[k] * d_nn
            } else {
                0.5 * c.p_layer[k]
            }
        };
        let mut n = c.bulk_node_viscosity(g);
        self.walls_s.apply(xv, 0, &mut n, |wn| {
            WallFriction::normal_stress(wn, sigma, phi.as_slice(), w_n)
        });
        c.wall_eta.clear();
        c.wall_eta
            .extend(self.walls_s.nodes.iter().map(|wn| (wn.node, n[wn.node])));
    }

    /// The resting layers of an iterate (the contact flags set): a cell below `phi_contact` that
    /// holds grains and rests on a no-slip bottom wall or on a cell in contact holds, in the
    /// mean of a cell, a deposit thinner than the cell (`phi dy / phi_c` at its base), whose
    /// grains rest on what is below; the closure cannot see it (its mean phi is that of a
    /// suspension), so without this it slides without friction. Its base carries the Coulomb
    /// friction of the grains' buoyant weight, `p_b = (rho_s - rho_f) g_n phi dy`, as a node
    /// viscosity on the base nodes (the mean of `p_b` over the node's two cells, or its one
    /// at a wall, `p_b = 0` in a cell that is not a layer: half the layer's at its side edge):
    ///
    /// ```text
    ///   eta_b = min(mu_eq(X(gammadot_n, p_b)) p_b / sqrt(gammadot_n^2 + gammadot_reg^2), eta_max),
    ///   gammadot_n = 2 |D_xy|   (the node's own shear rate: tau_xy = mu_eq p_b when it slides)
    /// ```
    ///
    /// added to the node viscosity of the cells ([`CellCoefficients::node_viscosity`]), so that
    /// only the shear along the base is resisted, not the layer's compaction (a settling
    /// suspension still fills the cell) nor its top. Off with `layer_friction = false`.
    fn resting_layers(&mut self, phi: &CellField, xv: &[f64]) {
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let splits: Vec<Option<(f64, f64, f64)>> = if ph.layer_friction {
            (0..phi.len()).map(|k| self.half_split(phi, k)).collect()
        } else {
            Vec::new()
        };
        let c = &mut self.coef;
        c.p_layer.as_mut_slice().fill(0.0);
        c.p_hold.as_mut_slice().fill(0.0);
        c.eta_base.as_mut_slice().fill(0.0);
        let g_n = -self.model.gravity[1];
        let weight = (ph.rho_s - ph.rho_f) * g_n;
        if !ph.layer_friction || weight <= 0.0 {
            return;
        }
        let nx = g.nx();
        let on_wall = self.model.solid_bc.bottom.tangential_velocity().is_some();
        let mut any = false;
        for k in 0..phi.len() {
            let j = k / nx;
            let supported = if j == 0 { on_wall } else { c.contact[k - nx] };
            if supported && !c.contact[k] && phi[k] > ph.phi_empty && phi[k] < ph.phi_contact {
                c.p_layer[k] = weight * phi[k] * g.y.w(j);
                any = true;
            }
        }
        // the grains of a layer above its centre rest on it: they belong to the face above,
        // whose weight a solid pressure in the layer holds, `p_hold = (rho_s - rho_f) g_n held
        // dy / 2` (`held` the deposit's share of the upper half; the standard share `theta a`
        // with `layer_faces = false`)
        for k in 0..phi.len() {
            if c.p_layer[k] > 0.0 {
                let Some((_, _, held)) = splits[k] else {
                    continue;
                };
                let held = if ph.layer_faces {
                    held
                } else {
                    let up = phi[k + nx];
                    (1.0 - up / phi[k]).clamp(0.0, 1.0) * phi[k]
                };
                c.p_hold[k] = 0.5 * weight * held * g.y.w(k / nx);
            }
        }
        if !any {
            return;
        }
        let (_, _, mut dxy) = self.strain_s.rates(g, xv);
        for (node, f) in self.walls_s.rate_scale() {
            dxy[node] *= f;
        }
        for j in 0..g.ny() {
            for i in 0..g.nfx() {
                let cells = [g.x.cell_below_face(i), g.x.cell_above_face(i)];
                let (mut p, mut n) = (0.0, 0.0);
                for ic in cells.into_iter().flatten() {
                    p += c.p_layer[g.cell(ic, j)];
                    n += 1.0;
                }
                if p <= 0.0 {
                    continue;
                }
                let p = p / n;
                let node = g.node(i, j);
                let gd = 2.0 * dxy[node].abs();
                let gde = (gd * gd + ph.gammadot_reg * ph.gammadot_reg).sqrt();
                let x = ph.rheology.number.number(gde, p, ph.d, ph.rho_s, ph.eta_f);
                let mu = ph.rheology.friction.mu_eq(x).max(0.0);
                c.eta_base[node] = (mu * p / gde).min(ph.eta_max);
            }
        }
    }

    /// Drag coefficients `beta` on every face (kg m^-3 s^-1) for face fractions `phi_e` and the
    /// slip of the iterate (cell-centred magnitude averaged to the faces).
    /// The drag coefficient of each unknown's face at the grains' fraction `phi_d` (at least
    /// `phi_empty`) and the slip of the face velocities `v`, `u`.
    fn face_drag(&self, phi_d: &[f64], v: &FaceVelocity, u: &FaceVelocity) -> Vec<f64> {
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let (vx, vy) = velocity_c(g, v);
        let (ux, uy) = velocity_c(g, u);
        let mut slip = CellField::zeros(g);
        for k in 0..slip.len() {
            slip[k] = ((ux[k] - vx[k]).powi(2) + (uy[k] - vy[k]).powi(2)).sqrt();
        }
        let sf = self.face_phi(&slip);
        (0..phi_d.len())
            .map(|d| {
                let phi_e = phi_d[d].max(ph.phi_empty);
                ph.drag.beta(phi_e, sf[d], ph.eta_f, ph.rho_f, ph.d)
            })
            .collect()
    }

    /// Energy of a state.
    pub fn energy(&self, s: &TwoPhaseState) -> Energy {
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let phi_d = self.face_grains(&s.phi);
        let xv = self.dofs.gather(g, &s.v);
        let xu = self.dofs.gather(g, &s.u);
        let mut e = Energy::default();
        for d in 0..xv.len() {
            let vol = self.geo.volume[d];
            e.kinetic_solid += 0.5 * ph.rho_s * phi_d[d] * vol * xv[d] * xv[d];
            e.kinetic_fluid += 0.5 * ph.rho_f * (1.0 - phi_d[d]) * vol * xu[d] * xu[d];
        }
        // (periodic in x: the x-component's potential is minus its work, `gravity_work_x`)
        let periodic = g.x.periodic();
        let gx = if periodic { 0.0 } else { self.model.gravity[0] };
        for c in 0..s.phi.len() {
            let rho = ph.rho_s * s.phi[c] + ph.rho_f * (1.0 - s.phi[c]);
            let x = g.x.c(c % g.nx()) - self.pot_ref[0];
            let y = self.cell_y[c] - self.pot_ref[1];
            e.potential -= rho * (gx * x + self.model.gravity[1] * y) * self.cell_area[c];
        }
        if periodic {
            e.potential -= s.energy.gravity_work_x;
        }
        e.budget = e.kinetic_solid
            + e.kinetic_fluid
            + e.potential
            + s.energy.total_dissipated()
            + s.energy.critical_work
            + s.energy.outlet_work;
        e
    }

    fn attempt(
        &mut self,
        state: &TwoPhaseState,
        dt: f64,
    ) -> std::result::Result<(TwoPhaseState, TwoPhaseReport), Reject> {
        let grid = self.model.grid.clone();
        let g = &grid;
        let ph = self.model.phys;
        let n = self.dofs.n();
        let nc = g.ncells();
        let prev = match (self.num.time_scheme, &state.prev) {
            (TimeScheme::Bdf2, Some(p)) if state.dt > 0.0 => Some(p.as_ref()),
            _ => None,
        };
        let (a0, a1, a2, w) = bdf2_coefficients(prev.is_some(), dt, state.dt);
        let extrapolate = |x: f64, y: f64, c: f64| x + c * (x - y);
        // the coefficients of the step are those of phi^n; phi is transported last, with the new
        // solid velocity, so that the implicit critical-pressure term sees the compaction it makes
        let phi = &state.phi;
        let phi_d = self.face_grains(phi);
        // the grains' fraction of the drag and of their mass, and the phases' masses: made where
        // they are used from `phi_d` and the volumes, the same values to the bit (vectors of
        // them, kept through the step, were 5.5 MB of the projection's peak at 115,200 cells;
        // the volumes are passed in, as the rest of `self` is borrowed mutably in between)
        let phi_e = |d: usize| phi_d[d].max(ph.phi_empty);
        let m_s = |vol: &[f64], d: usize| ph.rho_s * phi_e(d) * vol[d];
        let m_f = |vol: &[f64], d: usize| ph.rho_f * (1.0 - phi_d[d]) * vol[d];
        // the masses over the step, a0 m / dt (made where they are used: a vector of both phases
        // kept through the step was 2.9 MB of the momentum solve's peak at 89,856 cells)
        let mass_dt = |vol: &[f64], d: usize| {
            if d < n {
                a0 * m_s(vol, d) / dt
            } else {
                a0 * m_f(vol, d - n) / dt
            }
        };
        // explicit parts: history, gravity, advection, old pore pressure
        // each phase's advection weighted by its own fraction (its momentum flux per unit of its
        // mass): the grains at the surface of a packing are not advected by the velocity of the
        // (massless) solid phase above it (finding 13)
        let adv_f = {
            let mut frac_f = CellField::zeros(g);
            for k in 0..nc {
                frac_f[k] = 1.0 - phi[k];
            }
            frac_f
        };
        let adv = |vel: &FaceVelocity, bc, vp: Option<&FaceVelocity>, f: &CellField| -> Vec<f64> {
            let lim = self.num.limiter;
            let a = |v: &FaceVelocity, dt: f64| {
                momentum_advection_of_phase(g, bc, &self.dofs, v, dt, lim, Some(f))
            };
            match vp {
                None => a(vel, dt),
                Some(p) => {
                    let an = a(vel, 0.0);
                    let ap = a(p, 0.0);
                    an.iter()
                        .zip(&ap)
                        .map(|(x, y)| (1.0 + w) * x - w * y)
                        .collect()
                }
            }
        };
        let adv_s = adv(&state.v, &self.model.solid_bc, prev.map(|p| &p.0), phi);
        let adv_f = adv(&state.u, &self.model.fluid_bc, prev.map(|p| &p.1), &adv_f);
        // the unknowns of the old levels, read from their face velocities where they are used
        // (gathered, four vectors of 1.8 MB each at 115,200 cells were held through the step)
        let dofs_arc = Arc::clone(&self.dofs);
        let dofs: &FaceDofs = &dofs_arc;
        let xv_n = |d: usize| dofs.value(g, &state.v, d);
        let xu_n = |d: usize| dofs.value(g, &state.u, d);
        let xv_p = prev.map(|p| move |d: usize| dofs.value(g, &p.0, d));
        let xu_p = prev.map(|p| move |d: usize| dofs.value(g, &p.1, d));
        // the pass's right-hand side before its pressures and stresses: history, gravity and
        // advection (made again at each pass from the step's vectors, which stay for its energy
        // budget: a kept copy was 2.9 MB of the momentum solve's peak at 89,856 cells)
        let rhs_base = |g_dof: GravityOfDofs, vol: &[f64]| {
            let mut rhs = vec![0.0; 2 * n];
            for d in 0..n {
                let hs = -a1 * xv_n(d) - xv_p.as_ref().map_or(0.0, |x| a2 * x(d));
                let hf = -a1 * xu_n(d) - xu_p.as_ref().map_or(0.0, |x| a2 * x(d));
                let (ms, mf) = (m_s(vol, d), m_f(vol, d));
                let [gs, gf] = g_dof.of(d);
                rhs[d] = ms * hs / dt + ms * (gs - adv_s[d]);
                rhs[n + d] = mf * hf / dt + mf * (gf - adv_f[d]);
            }
            rhs
        };
        // the fluid stress coefficients (Jackson's form)
        let mut eta_fc = CellField::zeros(g);
        for k in 0..nc {
            eta_fc[k] = ph.eta_f * ph.fluid_stress.eta_eff_ratio(phi[k]) * (1.0 - phi[k]);
        }
        let mut eta_fn = interp_c2n(g, &eta_fc);
        // a Navier wall's series viscosity (linear: the old velocity only records the slip)
        {
            let xu: Vec<f64> = (0..n).map(xu_n).collect();
            self.walls_f.apply(&xu, 0, &mut eta_fn, |_| 0.0);
        }

        // the masses and the fluid's stress do not change within the step: assembled once, and
        // each pass adds the grains' stress and the drag to them
        {
            let fluid: [&[f64]; 9] = [
                &[],
                &[],
                &[],
                eta_fc.as_slice(),
                eta_fn.as_slice(),
                &[],
                &[],
                &[],
                eta_fn.as_slice(),
            ];
            let masses: Vec<f64> = (0..2 * n).map(|d| mass_dt(&self.geo.volume, d)).collect();
            self.op.assemble_fields(&masses, &fluid, 1.0);
            self.op.capture(&mut self.restore);
        }
        let mut report = TwoPhaseReport {
            dt,
            ..Default::default()
        };
        // the first iterate: extrapolated to t^{n+1}
        let (mut xv_k, mut xu_k): (Vec<f64>, Vec<f64>) = match (&xv_p, &xu_p) {
            (Some(vp), Some(up)) => (
                (0..n).map(|d| extrapolate(xv_n(d), vp(d), w)).collect(),
                (0..n).map(|d| extrapolate(xu_n(d), up(d), w)).collect(),
            ),
            _ => ((0..n).map(xv_n).collect(), (0..n).map(xu_n).collect()),
        };
        let mut ps_k = state.p_s.clone();
        let mut pf_k = state.p_f.clone();
        let mut last_dp = state.dp.as_slice().to_vec();
        let mut beta;
        // (the closure's weight `r` of a pass is `lam_pred`, for the predictor and the projection)
        let mut lam_pred = CellField::zeros(g);
        let mut pred_t = vec![0.0; nc];
        let mut ps_raw = vec![0.0; nc];
        // the active set: a contact cell whose multiplier comes out as a tension is released (no
        // cohesion) for the rest of the step, and the pass is repeated without it, so that the
        // accepted velocity never felt a tension; at most `tension_passes` (2) passes beyond
        // picard_max_iters
        let mut released = vec![false; nc];
        // numerics.rate_passes: the rate the viscosity keeps after the first rate_passes passes
        let rate_passes = self.num.rate_passes;
        let mut held_rate = vec![0.0; if rate_passes > 0 { nc } else { 0 }];
        let mut x_star: Vec<f64>;
        let max_passes = self.num.picard_max_iters.max(1);
        let mut anderson = (self.num.picard_anderson > 0)
            .then(|| crate::anderson::Anderson::new(self.num.picard_anderson, 2 * n));
        let mut it = 0;
        loop {
            let hold = rate_passes > 0 && it >= rate_passes;
            self.coefficients_excluding(
                &phi,
                &xv_k,
                &ps_k,
                dt,
                &released,
                hold.then_some(&held_rate[..]),
            );
            if rate_passes > 0 && it + 1 == rate_passes {
                let reg2 = self.model.phys.gammadot_reg.powi(2);
                for (h, gd) in held_rate.iter_mut().zip(self.coef.gammadot.as_slice()) {
                    *h = (gd * gd + reg2).sqrt();
                }
            }
            // (the iterate's face velocities, the walls' from the old level, made for the drag
            // alone: kept through the pass they were 3.7 MB of its peak at 115,200 cells)
            beta = {
                let mut vel_v = state.v.clone();
                let mut vel_u = state.u.clone();
                self.dofs.scatter(g, &xv_k, &mut vel_v);
                self.dofs.scatter(g, &xu_k, &mut vel_u);
                self.face_drag(&phi_d, &vel_v, &vel_u)
            };
            // the per-face mobility of the projection (the drag eliminated), and per cell the
            // grains' response to its solid pressure, kappa_v = (G^T A_vv G)_cc
            // (the mobility itself is made after the momentum solve, the peak of memory)
            let mobility = |d: usize| {
                let b = beta[d] * self.geo.volume[d];
                let ms = mass_dt(&self.geo.volume, d);
                let mf = mass_dt(&self.geo.volume, n + d);
                let det = ms * mf + b * (ms + mf);
                let ph_d = phi_d[d];
                [
                    (ph_d * ph_d * mf + (1.0 - ph_d).powi(2) * ms + b) / det,
                    (ph_d * mf + b) / det,
                    (mf + b) / det,
                ]
            };
            let mut kappa_v = vec![0.0; nc];
            for d in 0..n {
                let a2 = self.geo.length[d] * self.geo.length[d] * mobility(d)[2];
                for c in [self.geo.low(d), self.geo.high(d)].into_iter().flatten() {
                    kappa_v[c] += a2;
                }
            }
            // (the pressure that the predictor's solid-stress gradient carries: made for its
            // right-hand side and dropped with it)
            let mut p_eff = CellField::zeros(g);
            let c = &self.coef;
            for k in 0..nc {
                // incremental in the solid pressure, as in the pore pressure: the predictor
                // carries the iterate's p_s,k and a bulk term on the change of div v,
                // p_s* = p_s,k - lambda_pred (div v* - div v_k), with lambda_pred up to the scale
                // of the shear viscosity (a stiffer one only adds round-off to p_s*); the
                // projection then imposes the closure with its whole lambda
                if !c.contact[k] {
                    lam_pred[k] = 0.0;
                    // a resting layer's explicit pressure (0 elsewhere)
                    p_eff[k] = c.p_hold[k];
                    continue;
                }
                // the closure p_s = P - lambda (div v - T) as the augmented Lagrangian of its
                // target rate: with r = min(lambda, max(eta_s, eta_f, r_i, lambda_c)) and the rate the closure
                // gives at the iterate's pressure, T' = T + (P - p_s,k) / lambda, both the
                // predictor and the projection impose p_s = p_s,k - r (div v - T'); the passes
                // update p_s,k, and a converged one has div v = T' (the closure itself). Where
                // lambda <= r this is the closure in one pass.
                // the weight r is at least AL_FLOOR times the grains' inertial stiffness, so
                // that the penalty outweighs the grains' inertia even where the shear viscosity
                // is small (a packing whose p_s fell to zero); a numerical weight, not a
                // regularisation: the converged closure does not depend on it (finding 12)
                let r_inertia = AL_FLOOR * self.cell_area[k] / kappa_v[k].max(f64::MIN_POSITIVE);
                let r = c.lambda[k].min(c.eta_s[k].max(ph.eta_f).max(r_inertia).max(c.lambda_c[k]));
                // (at an end of the graph, lambda is the cap and the rate itself is imposed)
                let t_al = if c.lambda[k] >= ph.eta_max {
                    c.target[k]
                } else {
                    c.target[k] + (c.p_c[k] - ps_k[k]) / c.lambda[k]
                };
                lam_pred[k] = r;
                pred_t[k] = t_al;
                p_eff[k] = ps_k[k] + r * t_al;
            }
            let eta_sn = c.node_viscosity(g);
            let fields: [&[f64]; 9] = [
                c.eta_s.as_slice(),
                eta_sn.as_slice(),
                lam_pred.as_slice(),
                eta_fc.as_slice(),
                eta_fn.as_slice(),
                &[],
                &beta,
                eta_sn.as_slice(),
                eta_fn.as_slice(),
            ];
            {
                let changing: [&[f64]; 9] =
                    std::array::from_fn(|i| if CHANGING[i] { fields[i] } else { &[] });
                self.op.assemble_restored(&self.restore, &changing, 1.0);
            }
            // the pore pressure of the iterate (p_f^n on the first pass): later passes converge
            // the splitting of the projection
            let mut rhs = rhs_base(self.g_dof, &self.geo.volume);
            {
                let mut gp = vec![0.0; n];
                self.geo.grad_p(&pf_k, &mut gp);
                let mut gpc = vec![0.0; n];
                self.geo.grad_solid(p_eff.as_slice(), &mut gpc);
                for d in 0..n {
                    rhs[d] -= gpc[d] + phi_e(d) * gp[d];
                    rhs[n + d] -= (1.0 - phi_d[d]) * gp[d];
                }
            }
            let x_k: Vec<f64> = xv_k.iter().chain(&xu_k).copied().collect();
            self.op.add_rhs_fields(&x_k, &x_k, &fields, 1.0, &mut rhs);
            // (what the solves do not need is dropped before them: the solves' factorisations
            // are the peak of memory)
            drop((eta_sn, kappa_v, p_eff));
            x_star = x_k;
            // an inexact pass (module doc, step 6): between the first and the last, after a
            // pass that did not converge
            let tight = self.mom_solver.params.rel_tol;
            let inexact = self.num.picard_forcing > 0.0
                && it >= 1
                && it + 1 < max_passes
                && report.picard_change >= self.num.picard_tol;
            let tol = if inexact {
                // relative to the residual the iterate leaves (one product): a pass near
                // convergence still improves on it (a tolerance relative to b alone let such a
                // solve return the iterate unchanged, and the passes stalled: the Pailha layer)
                let r0 = SpdSolver::true_residual(&self.op.matrix, &rhs, &x_star);
                let t = self.num.picard_forcing * r0;
                if t.is_finite() {
                    t.max(tight).min(PASS_TOL_MAX.max(tight))
                } else {
                    tight
                }
            } else {
                tight
            };
            // (a pass whose forced tolerance is the solver's own is an exact one)
            let forced = tol > tight;
            // (a pass that ends the passes whatever its active set does: the cap)
            let cap_pass = it + 1 >= max_passes + self.num.tension_passes;
            let mi = self
                .mom_solver
                .solve_to(&self.op.matrix, &rhs, &mut x_star, tol)
                .map_err(Reject::Solve)?;
            drop(rhs);
            // (a factor made again at its next solve is storage for the other system's)
            self.mom_solver.lend_storage(&mut self.p_solver);
            // the projection's predictor: the momentum's, less the pressure of the tensions cut
            // on a final pass (below; `None` while there are none: the predictor itself)
            let mut x_cut: Option<Vec<f64>> = None;
            // the contact cells whose tension the projection cut on this pass (their p_s zero)
            let mut cut = vec![false; if cap_pass { nc } else { 0 }];
            let mut cut_repeats = 0;
            // the closure row: after the correction p_s* + dp_s = p_s,k - r (D v / A_c - T'); the
            // predictor satisfies the same relation with v*, so its right-hand side is zero (but
            // for the cut cells' part, below: p_s* is the momentum predictor's, the same in every
            // repeat)
            let div_star: Vec<f64> = pressure::rhs(&self.geo, &x_star[..n], nc)
                .iter()
                .zip(&self.cell_area)
                .map(|(b, a)| -b / a)
                .collect();
            let (mut xv_new, mut xu_new, mut pf_new, mut ps_new, newly_released, pi, dp) = loop {
                let x_p: &[f64] = x_cut.as_deref().unwrap_or(&x_star);
                let is_cut = |k: usize| cut.get(k).copied().unwrap_or(false);
                // the two-field projection (pore and solid pressure) with the drag eliminated per
                // face: its matrix from the mobilities, made again for the correction (a vector of
                // them was 5.5 MB of the projection's peak at 115,200 cells)
                {
                    let closure_w: Vec<Option<f64>> = (0..nc)
                        .map(|k| {
                            (self.coef.contact[k] && lam_pred[k] > 0.0 && !is_cut(k))
                                .then(|| self.cell_area[k] / lam_pred[k])
                        })
                        .collect();
                    self.press.assemble_with(&self.geo, &mobility, &closure_w);
                }
                let mut rhs_p = vec![0.0; 2 * nc];
                let mut z = vec![0.0; 2 * nc];
                {
                    let mut w_star = vec![0.0; n];
                    for d in 0..n {
                        w_star[d] = phi_d[d] * x_p[d] + (1.0 - phi_d[d]) * x_p[n + d];
                    }
                    let bw = pressure::rhs(&self.geo, &w_star, nc);
                    for k in 0..nc {
                        rhs_p[2 * k] = bw[k];
                        z[2 * k] = last_dp[k];
                    }
                    // the cut cells' increments are known, `dp_s = -p_s*`: the rows of the other
                    // contact cells' closure take their part, `-(G^T A G)_v z_0 = G^T dv_0`, with
                    // `dv_0` the solid's correction that made the predictor less their pressure
                    // (the mixture rows took theirs through `w` above)
                    if x_cut.is_some() {
                        let dv0: Vec<f64> = (0..n).map(|d| x_p[d] - x_star[d]).collect();
                        let bv = pressure::rhs(&self.geo, &dv0, nc);
                        for k in 0..nc {
                            if self.coef.contact[k] && lam_pred[k] > 0.0 && !is_cut(k) {
                                rhs_p[2 * k + 1] = bv[k];
                            }
                        }
                    }
                }
                let pi = self
                    .p_solver
                    .solve(&self.press.matrix, &rhs_p, &mut z)
                    .map_err(Reject::Solve)?;
                drop(rhs_p);
                let dp: Vec<f64> = (0..nc).map(|k| z[2 * k]).collect();
                let dps: Vec<f64> = (0..nc).map(|k| z[2 * k + 1]).collect();
                drop(z);
                let mut gdp = vec![0.0; n];
                let mut gdps = vec![0.0; n];
                self.geo.grad_increment(&dp, &mut gdp);
                self.geo.grad_increment(&dps, &mut gdps);
                let mut xv_new = vec![0.0; n];
                let mut xu_new = vec![0.0; n];
                for d in 0..n {
                    let mob = mobility(d);
                    let dw = -(mob[0] * gdp[d] + mob[1] * gdps[d]);
                    let dv = -(mob[1] * gdp[d] + mob[2] * gdps[d]);
                    xv_new[d] = x_p[d] + dv;
                    xu_new[d] = x_p[n + d] + (dw - phi_d[d] * dv) / (1.0 - phi_d[d]);
                }
                let mut pf_new = pf_k.clone();
                for k in 0..nc {
                    pf_new[k] += dp[k];
                }
                // solid pressure: the predictor's plus the correction (not P - lambda div v, whose
                // cancellation loses the pressure where lambda is large)
                let mut ps_new = CellField::zeros(g);
                ps_raw.iter_mut().for_each(|p| *p = 0.0);
                let mut newly_released = 0;
                let mut tensions = Vec::new();
                for k in 0..nc {
                    if self.coef.contact[k] && !is_cut(k) {
                        let ps_star = ps_k[k] - lam_pred[k] * (div_star[k] - pred_t[k]);
                        let p = ps_star + dps[k];
                        ps_raw[k] = p;
                        if p < 0.0 {
                            released[k] = true;
                            newly_released += 1;
                            if cap_pass {
                                tensions.push((k, ps_star));
                            }
                        }
                        ps_new[k] = p.max(0.0);
                    } else if self.coef.p_hold[k] > 0.0 {
                        ps_raw[k] = self.coef.p_hold[k];
                        ps_new[k] = self.coef.p_hold[k];
                    }
                }
                report.released += newly_released;
                // a pass that the cap ends with tensions (no pass follows to repeat it without
                // them): the projection is repeated with those cells' increments known, dp_s =
                // -p_s* (module doc, step 5), so that the accepted velocity does not feel a tension
                // either; a cell the repeat puts in tension is cut in turn, at most CUT_REPEATS
                // times (what remains is clipped, its work in `W_tension`)
                if tensions.is_empty() || cut_repeats >= CUT_REPEATS {
                    break (xv_new, xu_new, pf_new, ps_new, newly_released, pi, dp);
                }
                cut_repeats += 1;
                report.cut_projections += 1;
                // (the repeated solves count as the pass's: their iterations and residuals)
                report.pressure_iters += pi.iterations;
                report.pressure_residual = report.pressure_residual.max(pi.tolerance_residual());
                let mut dps0 = vec![0.0; nc];
                for &(k, ps_star) in &tensions {
                    dps0[k] = -ps_star;
                    cut[k] = true;
                    ps_raw[k] = 0.0;
                }
                let mut g0 = vec![0.0; n];
                self.geo.grad_increment(&dps0, &mut g0);
                let mut xc = x_p.to_vec();
                for d in 0..n {
                    let mob = mobility(d);
                    let dw = -mob[1] * g0[d];
                    let dv = -mob[2] * g0[d];
                    xc[d] += dv;
                    xc[n + d] += (dw - phi_d[d] * dv) / (1.0 - phi_d[d]);
                }
                x_cut = Some(xc);
            };
            // (after the repeats, whose factors are made in the same storage: lent within the
            // loop, a repeat's factor took a second buffer, +37 MB at 115,200 cells)
            self.p_solver.lend_storage(&mut self.mom_solver);
            // and a released cell that the pass compacts is not separating: back in contact
            let mut re_engaged = 0;
            if released.iter().any(|r| *r) {
                let dn = self.div_cells(&xv_new);
                for k in 0..nc {
                    if released[k] && dn[k] < 0.0 {
                        released[k] = false;
                        re_engaged += 1;
                    }
                }
            }
            let (mut num, mut den) = (0.0, 0.0);
            for d in 0..n {
                num += (xv_new[d] - xv_k[d]).powi(2) + (xu_new[d] - xu_k[d]).powi(2);
                den += xv_new[d].powi(2) + xu_new[d].powi(2);
            }
            report.picard_change = if den > 0.0 { (num / den).sqrt() } else { 0.0 };
            report.picard_iters = it + 1;
            report.momentum = mi;
            report.pressure = pi;
            report.momentum_iters += mi.iterations;
            report.pressure_iters += pi.iterations;
            if !forced {
                report.momentum_residual = report.momentum_residual.max(mi.tolerance_residual());
            }
            report.forced_passes += forced as usize;
            report.pressure_residual = report.pressure_residual.max(pi.tolerance_residual());
            it += 1;
            let set_settled = newly_released == 0 && re_engaged == 0;
            let done = (set_settled
                && (report.picard_change < self.num.picard_tol || it >= max_passes))
                || it >= max_passes + self.num.tension_passes;
            // Anderson acceleration of the passes (numerics.picard_anderson): the next iterate
            // mixes this pass's image with the last ones', by the velocities' residuals; the
            // accepted state is always a pass's own image (the projection's relations exact)
            if let Some(aa) = anderson.as_mut().filter(|_| !done) {
                if set_settled {
                    let z: Vec<f64> = [&xv_k[..], &xu_k, ps_k.as_slice(), pf_k.as_slice()].concat();
                    let mut gz: Vec<f64> =
                        [&xv_new[..], &xu_new, ps_new.as_slice(), pf_new.as_slice()].concat();
                    aa.next(&z, &mut gz);
                    xv_new.copy_from_slice(&gz[..n]);
                    xu_new.copy_from_slice(&gz[n..2 * n]);
                    for k in 0..nc {
                        // no cohesion in a mixed iterate either
                        ps_new[k] = if self.coef.contact[k] || ps_new[k] > 0.0 {
                            gz[2 * n + k].max(0.0)
                        } else {
                            0.0
                        };
                        pf_new[k] = gz[2 * n + nc + k];
                    }
                } else {
                    // the active set moved: the map is another one
                    aa.reset();
                }
            }
            xv_k = xv_new;
            xu_k = xu_new;
            ps_k = ps_new;
            pf_k = pf_new;
            last_dp = dp;
            if done {
                break;
            }
        }
        report.contact_cells = self.coef.contact.iter().filter(|c| **c).count();
        let mut v = state.v.clone();
        let mut u = state.u.clone();
        self.dofs.scatter(g, &xv_k, &mut v);
        self.dofs.scatter(g, &xu_k, &mut u);
        // transport with the new solid velocity (bounded, conservative)
        let (phi_new, outflow, limited) = transport_fct_counted(
            g,
            &self.model.solid_bc,
            &state.phi,
            &v,
            dt,
            ph.phi_max,
            self.num.phi_flux,
            ph.phi_contact,
        );
        report.grain_outflow = outflow;
        report.packing_limited = limited;
        if !phi_new.all_finite() {
            return Err(Reject::Invalid("phi is not finite".into()));
        }
        let tol = 1e-12;
        let (lo, hi) = (phi_new.min(), phi_new.max());
        if lo < -tol || hi > ph.phi_max + tol {
            return Err(Reject::Invalid(format!(
                "phi left [0, {}]: min {lo:.3e}, max {hi:.6}",
                ph.phi_max
            )));
        }
        // energy: dissipation rates at the new level (the implicit terms' own rates)
        let mut energy = state.energy;
        {
            let c = &self.coef;
            let eta_sn = c.node_viscosity(g);
            // the solid pressure's work is taken from p_s itself below, not from the bulk term,
            // and the drag's from the accepted slip
            let fields: [&[f64]; 9] = [
                c.eta_s.as_slice(),
                eta_sn.as_slice(),
                &[],
                eta_fc.as_slice(),
                eta_fn.as_slice(),
                &[],
                &[],
                eta_sn.as_slice(),
                eta_fn.as_slice(),
            ];
            // the power of the viscous forces the step applied (those of the predictor's
            // velocity) on the accepted velocity
            let x: Vec<f64> = xv_k.iter().chain(&xu_k).copied().collect();
            let r = self.op.work_by_field(&x, &x_star, &fields);
            energy.solid_shear += dt * (r[F_S_CELL as usize] + r[F_S_NODE as usize]);
            energy.fluid_viscous += dt * (r[F_F_CELL as usize] + r[F_F_NODE as usize]);
            energy.wall_friction += dt * (r[F_S_WALL as usize] + r[F_F_WALL as usize]);
            // the drag is in the projection's correction too (the 2x2 elimination per face):
            // the force it applied is that of the accepted slip, b (u - v), so its power is
            // b (u - v)^2, not the predictor's x^T B x* (measured: the two differ by under 1 %
            // on the 003 collapse, whose budget rise is elsewhere: twophase/README.md finding 12)
            let mut pd = 0.0;
            for d in 0..n {
                let slip = xu_k[d] - xv_k[d];
                pd += beta[d] * self.geo.volume[d] * slip * slip;
            }
            energy.drag += dt * pd;
            // -p_s div v splits into the critical work -(P - lambda_c div v) div v (the critical
            // pressure closure; the elastic part lambda_c acts with p_c) and the bulk
            // dissipation (lambda - lambda_c) (div v)^2; with the tan-psi closure it is all bulk
            // (negative where the packing dilates: the work of dilatancy against p_s, taken from
            // the tan psi part of the friction)
            let div = self.div_cells(&xv_k);
            let critical = matches!(ph.closure, Closure::CriticalPressure { .. });
            let (mut wc, mut wp) = (0.0, 0.0);
            for k in 0..nc {
                wp -= ps_k[k] * div[k] * self.cell_area[k];
                if critical && c.contact[k] {
                    wc -= (c.p_c[k] - c.lambda_c[k] * div[k]) * div[k] * self.cell_area[k];
                }
            }
            energy.solid_bulk += dt * (wp - wc);
            energy.critical_work += dt * wc;
            // outlet: power of the outlet pressure on the outgoing mixture flux
            let mut pw = 0.0;
            for d in 0..n {
                let outl = self.geo.low(d).is_none() as i32 as f64
                    - self.geo.high(d).is_none() as i32 as f64;
                if outl != 0.0 {
                    let wflux = phi_d[d] * xv_k[d] + (1.0 - phi_d[d]) * xu_k[d];
                    pw -= outl * self.geo.outlet_pressure(d) * self.geo.length[d] * wflux;
                    // and the load's on the grains (their phase velocity: p_s is a phase stress)
                    pw -= outl * self.geo.outlet_load(d) * self.geo.length[d] * xv_k[d];
                }
            }
            energy.outlet_work += dt * pw;
            let (mut gw, mut gw_x) = (0.0, 0.0);
            for d in 0..n {
                let [gs, gf] = self.g_dof.of(d);
                let w = (gs * ph.rho_s * phi_d[d] * xv_k[d]
                    + gf * ph.rho_f * (1.0 - phi_d[d]) * xu_k[d])
                    * self.geo.volume[d];
                gw += w;
                if d < self.dofs.n_x() {
                    gw_x += w;
                }
            }
            energy.gravity_work += dt * gw;
            energy.gravity_work_x += dt * gw_x;
            // the discrete identity: each force's power on the accepted velocity
            let mut gpf = vec![0.0; n];
            self.geo.grad_p(&pf_k, &mut gpf);
            let (mut p_in, mut w_g, mut w_adv, mut w_pf) = (0.0, 0.0, 0.0, 0.0);
            let mut ke_mass = 0.0;
            let phd_new_all = self.face_grains(&phi_new);
            for d in 0..n {
                let (hv, hu) = (
                    a1 * xv_n(d) + xv_p.as_ref().map_or(0.0, |x| a2 * x(d)),
                    a1 * xu_n(d) + xu_p.as_ref().map_or(0.0, |x| a2 * x(d)),
                );
                let (ms, mf) = (m_s(&self.geo.volume, d), m_f(&self.geo.volume, d));
                p_in += ms * (a0 * xv_k[d] + hv) / dt * xv_k[d]
                    + mf * (a0 * xu_k[d] + hu) / dt * xu_k[d];
                let [gs, gf] = self.g_dof.of(d);
                w_g += gs * ms * xv_k[d] + gf * mf * xu_k[d];
                w_adv -= ms * adv_s[d] * xv_k[d] + mf * adv_f[d] * xu_k[d];
                w_pf -= gpf[d] * (phi_e(d) * xv_k[d] + (1.0 - phi_d[d]) * xu_k[d]);
                let phd_new = phd_new_all[d];
                ke_mass += 0.5
                    * self.geo.volume[d]
                    * (ph.rho_s * (phd_new - phi_d[d]) * xv_k[d] * xv_k[d]
                        - ph.rho_f * (phd_new - phi_d[d]) * xu_k[d] * xu_k[d]);
            }
            let mut w_raw = 0.0;
            for k in 0..nc {
                w_raw += ps_raw[k] * div[k] * self.cell_area[k];
            }
            // the power of a load beyond an outlet, -(G p_s)_d v_d of its boundary faces
            let mut w_load = 0.0;
            for d in 0..n {
                let outl = self.geo.low(d).is_none() as i32 as f64
                    - self.geo.high(d).is_none() as i32 as f64;
                w_load += outl * self.geo.outlet_load(d) * self.geo.length[d] * xv_k[d];
            }
            let w_visc = -(r[F_S_CELL as usize]
                + r[F_S_NODE as usize]
                + r[F_F_CELL as usize]
                + r[F_F_NODE as usize]
                + r[F_S_WALL as usize]
                + r[F_F_WALL as usize]);
            energy.advection_work += dt * w_adv;
            energy.mass_kinetic += ke_mass;
            energy.pore_work += dt * w_pf;
            energy.tension_work += dt * (w_raw + wp);
            energy.identity_residual +=
                dt * (p_in - (w_g + w_adv + w_pf + w_raw + w_load + w_visc - pd));
        }
        let keep_prev = self.num.time_scheme == TimeScheme::Bdf2;
        let next = TwoPhaseState {
            t: state.t + dt,
            step: state.step + 1,
            dt,
            phi: phi_new,
            v,
            u,
            p_f: pf_k,
            p_s: ps_k,
            prev: keep_prev
                .then(|| Box::new((state.v.clone(), state.u.clone(), state.p_f.clone()))),
            dp: CellField::from_vec(g, last_dp),
            energy,
        };
        if !next.all_finite() {
            return Err(Reject::Invalid("a field is not finite".into()));
        }
        report.courant = dt * self.courant_rate(&next);
        if report.courant > self.num.cfl_reject {
            return Err(Reject::Courant(report.courant));
        }
        let reject = self.num.picard_reject;
        if report.picard_change <= reject {
            self.reject_suspended = false;
        }
        // (not the first step: from rest, the relative change of velocities that start at zero
        // does not fall with dt)
        if reject > 0.0
            && self.num.picard_max_iters > 1
            && state.step > 0
            && report.picard_change > reject
            && !self.reject_suspended
        {
            if self.pass_rejections == PICARD_REJECT_HALVINGS {
                // no smaller step converged them: the first attempt stands (its dt, its passes),
                // and the rule rests until a step's passes end below the threshold again
                self.reject_suspended = true;
                if let Some(first) = self.first_unconverged.take() {
                    self.first_stood = Some((dt, report.picard_change));
                    return Ok(*first);
                }
                return Ok((next, report));
            }
            if self.pass_rejections == 0 {
                self.first_unconverged = Some(Box::new((next.clone(), report)));
                self.first_redone = self.attempts.saturating_sub(1);
            }
            self.pass_rejections += 1;
            return Err(Reject::Invalid(format!(
                "the passes ended at a relative change of {:.3e}, above numerics.picard_reject",
                report.picard_change
            )));
        }
        Ok((next, report))
    }

    /// Advance by one accepted step, halving dt (or cutting it to the Courant limit) until accepted.
    pub fn advance(&mut self, state: &mut TwoPhaseState, dt: f64) -> Result<TwoPhaseReport> {
        let (step, t) = (state.step, state.t);
        self.pass_rejections = 0;
        self.first_unconverged = None;
        self.first_stood = None;
        self.attempts = 0;
        let mut log = std::mem::take(&mut self.rejections);
        let logged = log.len();
        let out = advance_with_retries(self, state, step, t, dt, &mut log);
        // where the first attempt stood, it was not rejected: its entry goes, and the last
        // halving, discarded in its favour, is logged instead (the count of discarded attempts
        // is the same)
        if let (Some((dt_last, change)), true) = (self.first_stood.take(), out.is_ok()) {
            if logged + self.first_redone < log.len() {
                log.remove(logged + self.first_redone);
            }
            log.push(Rejection {
                step: step + 1,
                t,
                dt: dt_last,
                reason: format!(
                    "the passes ended at a relative change of {change:.3e}, above \
                     numerics.picard_reject, as at every halving: the step's first attempt stands"
                ),
            });
        }
        self.rejections = log;
        let (mut rep, retries) = out?;
        rep.retries = retries;
        Ok(rep)
    }

    /// Hydrostatic pore pressure of the fluid and the lithostatic solid pressure (the buoyant
    /// weight of the grains above, in the contact cells): the initial state of a packing at rest.
    pub fn rest_pressures(&self, phi: &CellField, p_top: f64) -> (CellField, CellField) {
        let g = &self.model.grid;
        let ph = &self.model.phys;
        let gy = -self.model.gravity[1];
        let mut p_f = CellField::zeros(g);
        let mut p_s = CellField::zeros(g);
        for i in 0..g.nx() {
            // integrated down from the top, trapezoidal between cell centres
            let (mut pf, mut ws) = (p_top, 0.0);
            for j in (0..g.ny()).rev() {
                let k = g.cell(i, j);
                let h = g.y.w(j);
                let (df, ds) = if j + 1 == g.ny() {
                    (0.5 * h, 0.5 * h * phi[k])
                } else {
                    let ka = g.cell(i, j + 1);
                    let ha = g.y.w(j + 1);
                    (0.5 * (h + ha), 0.5 * (h * phi[k] + ha * phi[ka]))
                };
                pf += gy * ph.rho_f * df;
                ws += gy * (ph.rho_s - ph.rho_f) * ds;
                p_f[k] = pf;
                p_s[k] = if phi[k] >= ph.phi_contact { ws } else { 0.0 };
            }
        }
        (p_f, p_s)
    }
}

impl Attempt for TwoPhaseStepper {
    type State = TwoPhaseState;
    type Report = TwoPhaseReport;
    fn attempt(
        &mut self,
        state: &TwoPhaseState,
        dt: f64,
    ) -> std::result::Result<(TwoPhaseState, TwoPhaseReport), Reject> {
        self.attempts += 1;
        TwoPhaseStepper::attempt(self, state, dt)
    }
    fn on_reject(&mut self) {
        self.mom_solver.invalidate();
        self.p_solver.invalidate();
    }
    fn numerics(&self) -> &Numerics {
        &self.num
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::closures::GranularRheology;

    fn layer_stepper(layer_faces: bool) -> TwoPhaseStepper {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation/resting_layer/layer.toml");
        let ov = [format!("two_phase.layer_faces={layer_faces}")];
        let scene = crate::scene::Scene::load(&path, &ov).unwrap();
        let model = scene.two_phase_model().unwrap().unwrap();
        TwoPhaseStepper::new(model, scene.spec.numerics).unwrap()
    }

    /// The dilation bound of the critical-pressure closure, cell by cell: in a dense packing
    /// (phi = 0.60 everywhere, dense_kp.toml's closure and jamming) sheared at 1 1/s, with a
    /// solid pressure that rises with depth, a cell whose rate at its pressure `K_p gammadot_e
    /// (p_c - p_s)` exceeds `tan_psi_max gammadot_e` has that rate as its target and the cap as
    /// its bulk viscosity (the rate imposed, p_s its multiplier); the others keep the closure,
    /// `T = 0`, `lambda = 1 / (K_p gammadot_e)`; without the bound no cell is capped.
    #[test]
    fn the_dilation_bound_imposes_the_rate_where_the_closure_exceeds_it() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("validation/rondon/dense_kp.toml");
        for bounded in [true, false] {
            let ov: Vec<String> = if bounded {
                vec![]
            } else {
                vec!["two_phase.closure={ law = \"critical_pressure\", k_p = 2e-3 }".into()]
            };
            let scene = crate::scene::Scene::load(&path, &ov).unwrap();
            let model = scene.two_phase_model().unwrap().unwrap();
            let (k_p, m) = match model.phys.closure {
                Closure::CriticalPressure { k_p, tan_psi_max } => (k_p, tan_psi_max),
                _ => unreachable!(),
            };
            assert_eq!(m.is_some(), bounded);
            let mut st = TwoPhaseStepper::new(model, scene.spec.numerics).unwrap();
            let g = st.model.grid.clone();
            let ph = st.model.phys;
            let phi = CellField::constant(&g, 0.60);
            // p_s from 0 at the top to 1000 Pa at the bottom: p_c (about 650 Pa) - p_s spans
            // both sides of tan_psi_max / K_p = 200 Pa
            let h = g.y.range().1;
            let p_s = CellField::from_fn(&g, |_, y| 1000.0 * (1.0 - y / h));
            let mut vel = FaceVelocity::zeros(&g);
            vel.x = crate::field::XFaceField::from_fn(&g, |_, y| y);
            let xv = st.dofs.gather(&g, &vel);
            st.coefficients(&phi, &xv, &p_s, 0.0);
            let c = &st.coef;
            let (mut capped, mut free) = (0, 0);
            for k in 0..g.ncells() {
                assert!(c.contact[k], "cell {k} not in contact");
                let gde = (c.gammadot[k].powi(2) + ph.gammadot_reg.powi(2)).sqrt();
                let rate = k_p * gde * (c.p_c[k] - p_s[k]);
                match m {
                    Some(m) if rate > m * gde => {
                        capped += 1;
                        assert!((c.target[k] - m * gde).abs() <= 1e-12 * gde, "cell {k}");
                        assert_eq!(c.lambda[k], ph.eta_max, "cell {k}");
                        assert_eq!(c.lambda_c[k], 0.0);
                    }
                    _ => {
                        free += 1;
                        assert_eq!(c.target[k], 0.0, "cell {k}");
                        let lam = 1.0 / (k_p * gde);
                        assert!((c.lambda[k] - lam).abs() <= 1e-12 * lam, "cell {k}");
                    }
                }
            }
            // the case has both kinds of cells when bounded
            assert!(
                !bounded || (capped > 0 && free > 0),
                "capped {capped}, free {free}"
            );
            assert!(bounded || capped == 0);
        }
    }

    /// The resting layers' half fractions: a uniform column and the top row are left alone, a
    /// partly filled cell under an empty one puts its grains in its lower half up to the
    /// deposit's fraction, the halves always hold the cell's grains (`lo + hi = 2 phi`), they
    /// are continuous in phi, and without `layer_faces` the faces take the plain mean.
    #[test]
    fn half_fractions_rest_a_surface_cell_on_its_support() {
        let st = layer_stepper(true);
        let g = st.model.grid.clone();
        let phi_c = st.model.phys.rheology.phi_jam();
        let (nx, ny) = (g.nx(), g.ny());
        let uniform = CellField::from_vec(&g, vec![0.3; g.ncells()]);
        let (lo, hi) = st.half_fractions(&uniform).unwrap();
        assert!(lo.iter().chain(&hi).all(|f| (f - 0.3).abs() < 1e-15));
        // one row at 0.3 on the bed, water above
        let mut layer = CellField::zeros(&g);
        for i in 0..nx {
            layer[g.cell(i, 0)] = 0.3;
        }
        let (lo, hi) = st.half_fractions(&layer).unwrap();
        assert!((lo[0] - phi_c).abs() < 1e-15 && (hi[0] - (0.6 - phi_c)).abs() < 1e-15);
        let faces = st.face_grains(&layer);
        let plain = st.face_phi(&layer);
        for (d, f) in st.dofs.faces().enumerate() {
            if let DofFace::Y { j: 1, .. } = f {
                assert!(
                    (faces[d] - 0.5 * (0.6 - phi_c)).abs() < 1e-15,
                    "{}",
                    faces[d]
                );
                assert!((plain[d] - 0.15).abs() < 1e-15);
            }
        }
        // a rough profile: the halves hold the grains; a small change of phi moves them little
        let mut rough = CellField::zeros(&g);
        for k in 0..g.ncells() {
            let j = k / nx;
            rough[k] = (0.6 - 0.07 * j as f64 + 0.03 * ((k * 7) % 5) as f64).clamp(0.0, 0.63);
        }
        let (lo, hi) = st.half_fractions(&rough).unwrap();
        for k in 0..g.ncells() {
            assert!((lo[k] + hi[k] - 2.0 * rough[k]).abs() < 1e-14);
            assert!(lo[k] >= 0.0 && hi[k] >= 0.0);
        }
        let mut moved = rough.clone();
        for k in 0..g.ncells() {
            moved[k] += 1e-9 * ((k % 3) as f64 - 1.0);
        }
        let (lo2, hi2) = st.half_fractions(&moved).unwrap();
        for k in 0..g.ncells() {
            assert!((lo2[k] - lo[k]).abs() < 1e-7 && (hi2[k] - hi[k]).abs() < 1e-7);
        }
        assert!(
            (0..nx).all(|i| lo[g.cell(i, ny - 1)] == rough[g.cell(i, ny - 1)]),
            "the top row has no cell above to tell its surface"
        );
        let off = layer_stepper(false);
        assert!(off.half_fractions(&layer).is_none());
        assert_eq!(off.face_grains(&layer), off.face_phi(&layer));
    }

    fn cell(rheo: &GranularRheology, phi: f64, div: f64, p_k: f64) -> TanPsiCell<'_> {
        let dl = rheo.dilatancy.unwrap();
        TanPsiCell {
            rheo,
            k_dil: dl.k_dil,
            tan_max: dl.tan_psi_max,
            phi,
            gde: 2.0,
            div,
            p_k,
            dt_phi: 1e-3 * phi,
            d: 225e-6,
            rho_s: 2500.0,
            eta_f: 0.01212,
            eta_max: 1e9,
        }
    }

    fn q_max(rheo: &GranularRheology) -> f64 {
        rheo.dilatancy.unwrap().tan_psi_max.unwrap_or(f64::INFINITY)
    }

    /// On the smooth part of the graph the linearisation's point is on the law itself: the rate
    /// T it returns at the iterate's pressure satisfies `T = gammadot K_dil (phi' - phi_eq(X(p_k)))`,
    /// `phi' = phi - dt phi T` (003 eq. 4.5, MODEL.md section 3), it never compacts faster than
    /// the packing at infinite pressure, and lambda is the chord to the graph's point at the
    /// iterate's rate, the slope `-dp/dT` of the graph (finite differences in the pressure) at
    /// the iterate's own rate. The same with the out-of-equilibrium law (003 eq. 4.7), whose
    /// curve the graph and its inverse follow (the law is that of [`GranularRheology::local`]).
    #[test]
    fn tan_psi_graph_inverts_the_law_and_has_its_slope() {
        let shifted = |mut r: GranularRheology, phi_ref| {
            r.out_of_equilibrium = Some(closures::OutOfEquilibrium::new(phi_ref));
            r
        };
        for rheo in [
            GranularRheology::bougouin_2021_viscous(),
            GranularRheology::rondon_two_fluid(),
            shifted(GranularRheology::bougouin_2021_viscous(), 0.63),
            shifted(GranularRheology::rondon_two_fluid(), 0.6),
        ] {
            let k = rheo.dilatancy.unwrap().k_dil;
            let phi_j = rheo.phi_limit();
            let mut checked = 0;
            for (phi, p_k) in [
                (0.55, 50.0),
                (0.56, 5.0),
                (0.5, 200.0),
                (0.58, 1e4),
                (0.57, 1e3),
                (0.585, 1e2),
                (0.59, 1e3),
            ] {
                let q = cell(&rheo, phi, 0.0, p_k);
                let (gd, dtp) = (q.gde, q.dt_phi);
                let kappa = gd * k / (1.0 + gd * k * dtp);
                let (p, t, lam, _) = tan_psi_closure(q);
                assert_eq!(p, p_k);
                let clip = gd * q_max(&rheo);
                assert!(
                    t >= (kappa * (phi - phi_j)).min(clip) - 1e-12,
                    "phi {phi}: rate {t}"
                );
                if lam >= 1e9 {
                    continue; // an end of the graph (tested below)
                }
                let phi_end = phi - dtp * t;
                let law =
                    gd * k * (phi_end - rheo.local(phi, gd, p, 225e-6, 2500.0, 0.01212).phi_eq);
                assert!(
                    (law - t).abs() < 1e-9 * t.abs().max(1e-3),
                    "phi {phi}: p {p} -> rate {t}, law {law}"
                );
                // the chord: the linear model passes through the graph's point at the
                // iterate's rate (0 here)
                // (none where that point is beyond jamming: then the tangent)
                let (_, _, tangent, _) = tan_psi_closure(cell(&rheo, phi, t, p_k));
                if phi < phi_j {
                    let p0 = p_k - lam * (0.0 - t);
                    let (_, t0, ..) = tan_psi_closure(cell(&rheo, phi, 0.0, p0));
                    assert!(
                        t0.abs() < 1e-9 * t.abs().max(1e-3),
                        "phi {phi}: chord lands at {t0}"
                    );
                } else {
                    assert_eq!(lam, tangent);
                }
                // at the iterate's own rate it is the tangent
                let h = 1e-6 * p_k;
                let (_, tp, ..) = tan_psi_closure(cell(&rheo, phi, 0.0, p_k + h));
                let (_, tm, ..) = tan_psi_closure(cell(&rheo, phi, 0.0, p_k - h));
                let slope = -(2.0 * h) / (tp - tm);
                assert!(
                    (slope - tangent).abs() < 1e-4 * tangent,
                    "tangent {tangent} against {slope}"
                );
                checked += 1;
            }
            assert!(checked >= 2, "only {checked} points on the smooth part");
        }
    }

    /// The ends: a packing denser than phi_j + tan_max / K_dil dilates at the clip whatever its
    /// pressure (a multiplier, lambda = eta_max, P the iterate's pressure); a cell without
    /// pressure that separates faster than the clip is not in contact; one without pressure that
    /// is compacted is held at the rate of a packing without pressure (the dilation clip), with
    /// a multiplier.
    #[test]
    fn tan_psi_graph_ends() {
        let rheo = GranularRheology::rondon_two_fluid();
        let (p, t, lam, _) = tan_psi_closure(cell(&rheo, 0.60, -0.3, 300.0));
        assert_eq!((p, t, lam), (300.0, 2.0 * 0.4, 1e9));
        assert_eq!(
            tan_psi_closure(cell(&rheo, 0.55, 5.0, 0.0)),
            (0.0, 0.0, 0.0, 0.0)
        );
        let (p, t, lam, _) = tan_psi_closure(cell(&rheo, 0.50, -5.0, 0.0));
        assert_eq!((p, t, lam), (0.0, 2.0 * 0.4, 1e9));
        // a loose packing at a large pressure compacts at the clip
        let (p, t, lam, _) = tan_psi_closure(cell(&rheo, 0.40, 0.0, 1e7));
        assert_eq!((p, t, lam), (1e7, -2.0 * 0.4, 1e9));
    }
}
