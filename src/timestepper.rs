//! One time step of the one-velocity mixture model, and the adaptive choice of dt.
//!
//! With `x` the velocity unknowns, `m_d` the face masses of the *new* density, `G` the pressure
//! force, `A(u)` the momentum advection ([`crate::advection`]) and, for the variable-step BDF2
//! scheme (default; `w = dt_n / dt_{n-1}`),
//! `a0 = (1 + 2w)/(1 + w)`, `a1 = -(1 + w)`, `a2 = w^2/(1 + w)` (`1, -1, 0`: backward Euler,
//! used for the first step and with `time_scheme = "euler"`):
//!
//! 1. transport phi by FCT with the divergence-free mid-step velocity
//!    `u^{n+1/2} = u^n + w/2 (u^n - u^{n-1})` (`u^n` with Euler);
//!    the density follows, `rho = rho_s phi + rho_f (1 - phi)`;
//! 2. rheology from the current iterate, first the extrapolation `u^n + w (u^n - u^{n-1})`,
//!    `p^n + w (p^n - p^{n-1})` (`u^n`, `p^n` with Euler): the cell viscosity `eta_c`, averaged to
//!    nodes for the shear terms ([`crate::physics::mixture`]);
//! 3. momentum predictor, implicit in the whole viscous stress ([`crate::momentum`]):
//!    `(a0 M/dt + K) u* = -M (a1 u^n + a2 u^{n-1})/dt - G p^n + M g - M A* (+ wall terms)`,
//!    `A* = (1 + w) A(u^n) - w A(u^{n-1})` (spatial TVD fluxes); with Euler the theta-scheme
//!    `(M/dt + theta K) u* = M u^n/dt - (1 - theta) K u^n - ...` and the Lax-Wendroff space-time
//!    fluxes in `A(u^n)`;
//! 4. incremental projection ([`crate::pressure`]) with `a_d = dt/(a0 m_d)`:
//!    `L phi = G^T u*`, `u^{n+1} = u* - a G phi`, `p^{n+1} = p^n + phi`;
//! 5. Picard: repeat 2-4 with the new iterate until the relative velocity change is below
//!    `picard_tol` (or once: coefficients extrapolated, the default; the splitting error is
//!    measured in validation/dry_collapse).
//!
//! The step is rejected and retried with a smaller dt when a solve fails, a value is not finite,
//! phi leaves its bounds, or the end velocity gives a Courant number above `cfl_reject`.
//! The next dt is `min(cfl / C(u), dt_growth * dt_prev, dt_max, time to the next output)`.

use crate::advection::{max_courant, momentum_advection, transport_fct};
use crate::error::{Error, Result};
use crate::field::NodeField;
use crate::field::{CellField, FaceVelocity};
use crate::linsolve::{SolveInfo, SpdSolver};
use crate::model::{Model, Numerics, TimeScheme, ViscousCoupling};
use crate::momentum::{StressForm, ViscousOperator};
use crate::operators::{DofFace, FaceDofs, FaceGeometry, interp_c2n};
use crate::physics::mixture::{Ambient, RheologyFields, evaluate};
use crate::pressure::{self, PressureOperator};
use crate::state::{Previous, State};
use crate::strain::StrainOperator;
use crate::wall_friction::{self, WallFriction};
use std::sync::Arc;

/// What one accepted step did.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct StepReport {
    pub dt: f64,
    /// the last momentum and pressure solves of the step
    pub momentum: SolveInfo,
    pub pressure: SolveInfo,
    /// iterations summed over the Picard passes
    pub momentum_iters: usize,
    pub pressure_iters: usize,
    /// worst true residuals over the passes
    pub momentum_residual: f64,
    pub pressure_residual: f64,
    pub picard_iters: usize,
    /// relative velocity change of the last Picard pass
    pub picard_change: f64,
    /// rejected attempts before this step was accepted
    pub retries: usize,
    /// Courant number of the end velocity with this dt
    pub courant: f64,
    /// grain volume (per unit depth) that left through outlets during the step
    pub grain_outflow: f64,
}

/// A rejected attempt: the step it was for, its start time, the dt tried and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    pub step: u64,
    pub t: f64,
    pub dt: f64,
    pub reason: String,
}

/// Why an attempt was not accepted.
pub(crate) enum Reject {
    Solve(Error),
    Courant(f64),
    Invalid(String),
}

/// The variable-step BDF2 coefficients `(a0, a1, a2, w)` for the step `dt` after the step
/// `dt_prev` (`w = dt / dt_prev`); backward Euler `(1, -1, 0, 0)` without a previous level.
pub(crate) fn bdf2_coefficients(has_prev: bool, dt: f64, dt_prev: f64) -> (f64, f64, f64, f64) {
    if has_prev {
        let w = dt / dt_prev;
        (
            (1.0 + 2.0 * w) / (1.0 + w),
            -(1.0 + w),
            w * w / (1.0 + w),
            w,
        )
    } else {
        (1.0, -1.0, 0.0, 0.0)
    }
}

/// A stepper that can attempt a step and recover from a rejected one.
pub(crate) trait Attempt {
    type State;
    type Report;
    fn attempt(
        &mut self,
        state: &Self::State,
        dt: f64,
    ) -> std::result::Result<(Self::State, Self::Report), Reject>;
    /// after a rejection: the factorisations are no longer to be trusted
    fn on_reject(&mut self);
    fn numerics(&self) -> &Numerics;
}

/// Try `a.attempt(dt)` until it is accepted, halving dt (or cutting it to the Courant limit of
/// the rejected end velocity); fails below `dt_min` or after 30 retries. Replaces the state and
/// returns the report and the number of retries; each rejected attempt is appended to `log`.
pub(crate) fn advance_with_retries<A: Attempt>(
    a: &mut A,
    state: &mut A::State,
    step: u64,
    t: f64,
    mut dt: f64,
    log: &mut Vec<Rejection>,
) -> Result<(A::Report, usize)> {
    let mut retries = 0;
    loop {
        match a.attempt(state, dt) {
            Ok((next, rep)) => {
                *state = next;
                return Ok((rep, retries));
            }
            Err(why) => {
                let message = match &why {
                    Reject::Solve(e) => e.to_string(),
                    Reject::Courant(c) => format!("Courant number {c:.3} above cfl_reject"),
                    Reject::Invalid(m) => m.clone(),
                };
                let num = a.numerics();
                let new_dt = match why {
                    Reject::Courant(c) => dt * num.cfl / c,
                    _ => 0.5 * dt,
                };
                let dt_min = num.dt_min;
                retries += 1;
                log.push(Rejection {
                    step: step + 1,
                    t,
                    dt,
                    reason: message.clone(),
                });
                a.on_reject();
                if new_dt < dt_min || retries > 30 {
                    return Err(Error::Step {
                        step: step + 1,
                        t,
                        message: format!("{message}; dt reduced to {new_dt:.3e} without success"),
                    });
                }
                dt = new_dt;
            }
        }
    }
}

/// The step `dt` shortened to land on the output time `t_target` (within `eps`) without leaving a
/// sliver: a step that would pass it ends on it, and one that would leave less than a step to go
/// takes half the way, so the landing step is at least half the one before it. (Clipping alone
/// left remainders down to 1e-5 of the step, and the growth cap `dt_growth` then took up to 20
/// steps to recover; with [`dt_to_grow_from`]: the dense column at small St of the hard cases in
/// 256 steps instead of 1064, validation/rondon/README.md finding 9.)
pub(crate) fn land_on(t: f64, dt: f64, t_target: f64, eps: f64) -> f64 {
    if t + dt > t_target - eps {
        t_target - t
    } else if t + 2.0 * dt > t_target {
        0.5 * (t_target - t)
    } else {
        dt
    }
}

/// The step to grow the next dt from (by `dt_growth`): the last one, or after a step that landed
/// on an output time (shortened by [`land_on`] to at least half the step it replaced) twice it
/// over `dt_growth`, so that the next step may be up to twice the landing one: back at the
/// step's own size at once instead of regrowing by 1.25 a step (about three steps at each
/// output time of the loose Rondon column). The step ratio stays below BDF2's bound of zero
/// stability, `1 + sqrt 2`.
pub(crate) fn dt_to_grow_from(num: &Numerics, dt_last: f64, landed: bool) -> f64 {
    if landed {
        (2.0 * dt_last / num.dt_growth).max(dt_last)
    } else {
        dt_last
    }
}

/// The next dt: `cfl / rate`, at most `dt_growth` times the last step (`dt_init` for the first)
/// and `dt_max`.
pub(crate) fn next_dt(num: &Numerics, rate: f64, dt_prev: f64, dt_max: f64, dt_init: f64) -> f64 {
    let mut dt = if rate > 0.0 {
        num.cfl / rate
    } else {
        f64::INFINITY
    };
    dt = if dt_prev > 0.0 {
        dt.min(num.dt_growth * dt_prev)
    } else {
        dt.min(dt_init)
    };
    dt.min(dt_max)
}

/// The solver of a model: operators, their factorisations and workspace.
pub struct Stepper {
    pub model: Model,
    pub num: Numerics,
    pub dofs: Arc<FaceDofs>,
    pub geo: FaceGeometry,
    pub strain: Arc<StrainOperator>,
    visc: ViscousOperator,
    press: PressureOperator,
    pub mom_solver: SpdSolver,
    pub p_solver: SpdSolver,
    ambient: Ambient,
    /// set the pressure's level from the ambient after each projection (a closed domain with
    /// grains: [`crate::physics::mixture::gauge_to_ambient`])
    gauge: bool,
    phi_max: f64,
    /// gravity component on each velocity unknown
    g_dof: Vec<f64>,
    pub rheo: RheologyFields,
    pub gammadot: CellField,
    /// the friction walls (Navier, Coulomb) of the mixture, if any
    pub walls: WallFriction,
    /// the grains' weight per volume along the normal of a bottom wall, `(rho_s - rho_f) g_y`
    /// (the Coulomb walls' normal stress)
    wall_weight: f64,
    /// the rejected attempts since the caller last drained this list
    pub rejections: Vec<Rejection>,
}

impl Stepper {
    pub fn new(model: Model, num: Numerics) -> Self {
        let g = &model.grid;
        let dofs = Arc::new(FaceDofs::new(g, &model.bc));
        let geo = FaceGeometry::new(g, &model.bc, &dofs);
        let strain = Arc::new(StrainOperator::new(g, &model.bc, &dofs));
        let nxd = dofs.n_x();
        let split = (num.viscous_coupling == ViscousCoupling::Split).then_some(nxd);
        let visc = ViscousOperator::new(g, &dofs, &strain, StressForm::FULL, split);
        let press = PressureOperator::new(&geo, g.ncells(), model.bc.has_outlet());
        let g_dof = dofs
            .faces()
            .map(|f| match f {
                DofFace::X { .. } => model.gravity[0],
                DofFace::Y { .. } => model.gravity[1],
            })
            .collect();
        let ambient = model.ambient();
        let phi_max = model.grains.map_or(1.0, |g| g.phi_max);
        // a closed domain with grains: the pressure's level from the ambient (gauge_to_ambient)
        let gauge = model.grains.is_some() && !model.bc.has_outlet();
        let walls = WallFriction::new(
            g,
            &model.bc,
            &dofs,
            model.grains.map_or(0.0, |gr| gr.reg.gammadot_reg),
        );
        let wall_weight =
            model.grains.map_or(0.0, |gr| gr.rho_s - model.fluid.rho) * -model.gravity[1];
        let mut mom_solver = SpdSolver::new("momentum", num.momentum_solver);
        let mut p_solver = SpdSolver::new("pressure", num.pressure_solver);
        // the x- and y-velocity unknowns (numbered in that order) as the diagonal blocks of the
        // block-Cholesky preconditioner
        mom_solver.set_blocks(vec![(0, nxd), (nxd, dofs.n())]);
        {
            let (d, grid) = (Arc::clone(&dofs), g.clone());
            mom_solver.set_near_null(move || d.near_null(&grid, 1));
        }
        // the unknowns' positions, for the factors' nested dissection (linsolve::FillOrdering)
        {
            let d = Arc::clone(&dofs);
            mom_solver.set_coordinates(move || d.positions(1));
            let (nx, ncells) = (g.nx(), g.ncells());
            p_solver.set_coordinates(move || crate::operators::cell_positions(nx, ncells, 1));
        }
        Self {
            mom_solver,
            p_solver,
            rheo: RheologyFields::new(g),
            gammadot: CellField::zeros(g),
            walls,
            wall_weight,
            dofs,
            geo,
            strain,
            visc,
            press,
            ambient,
            phi_max,
            gauge,
            g_dof,
            model,
            num,
            rejections: Vec::new(),
        }
    }

    pub fn phi_max(&self) -> f64 {
        self.phi_max
    }

    /// Shear rate and rheology of a state (for output and diagnostics), and its friction walls'
    /// slip and stresses.
    pub fn evaluate_fields(&mut self, state: &State) {
        let x = self.dofs.gather(&self.model.grid, &state.u);
        self.update_rheology(&state.phi, &x, &state.p);
        if !self.walls.is_empty() {
            // record the walls at this state without touching the iterate's rate factors
            let scale = self.walls.saved_scale();
            self.node_viscosity(&state.phi, &x);
            self.walls.restore_scale(scale);
        }
    }

    /// The node viscosity of the rheology's cell viscosities, with the friction walls' series
    /// viscosity for the velocity `x` (whose slip and stresses they record).
    fn node_viscosity(&mut self, phi: &CellField, x: &[f64]) -> NodeField {
        let g = &self.model.grid;
        let eta_c = &self.rheo.eta;
        let mut eta_n = interp_c2n(g, eta_c);
        if !self.walls.is_empty() {
            // the grains' normal stress on the wall, p_s - 2 eta D_nn (the stress 2 eta D)
            let (dxx, dyy, _) = self.strain.rates(g, x);
            let (p_s, w_n) = (self.rheo.p_s.as_slice(), self.wall_weight);
            let sigma = |c: usize, side| {
                p_s[c] - 2.0 * eta_c[c] * wall_friction::normal_rate(side, dxx[c], dyy[c])
            };
            self.walls.apply(x, 0, &mut eta_n, |wn| {
                WallFriction::normal_stress(wn, sigma, phi.as_slice(), w_n)
            });
        }
        eta_n
    }

    fn update_rheology(&mut self, phi: &CellField, x: &[f64], p: &CellField) {
        let g = &self.model.grid;
        self.gammadot = self
            .strain
            .shear_rate_scaled(g, x, &self.walls.rate_scale());
        evaluate(
            g,
            &self.model.fluid,
            self.model.grains.as_ref(),
            &self.ambient,
            phi,
            p,
            &self.gammadot,
            &mut self.rheo,
        );
    }

    /// Courant rate of a velocity (`dt * rate` is the Courant number).
    pub fn courant_rate(&self, u: &FaceVelocity) -> f64 {
        max_courant(&self.model.grid, u)
    }

    /// The dt for the next step, before the limits of output times and the end time.
    pub fn propose_dt(&self, state: &State, dt_max: f64, dt_init: f64) -> f64 {
        self.propose_dt_from(state, state.dt, dt_max, dt_init)
    }

    /// [`Self::propose_dt`] grown from `dt_prev` instead of the last step ([`dt_to_grow_from`]).
    pub fn propose_dt_from(&self, state: &State, dt_prev: f64, dt_max: f64, dt_init: f64) -> f64 {
        next_dt(
            &self.num,
            self.courant_rate(&state.u),
            dt_prev,
            dt_max,
            dt_init,
        )
    }

    /// One attempt at a step of size `dt`; the state is untouched unless it is accepted.
    fn attempt(
        &mut self,
        state: &State,
        dt: f64,
    ) -> std::result::Result<(State, StepReport), Reject> {
        let grid = self.model.grid.clone();
        let g = &grid;
        let bc = self.model.bc;
        let n = self.dofs.n();
        let prev = match (self.num.time_scheme, &state.prev) {
            (TimeScheme::Bdf2, Some(p)) if state.dt > 0.0 => Some(p.as_ref()),
            _ => None,
        };
        // BDF2 with variable steps (w = dt_n / dt_{n-1}); backward Euler on the first step
        let (a0, a1, a2, w) = bdf2_coefficients(prev.is_some(), dt, state.dt);
        let theta = if prev.is_some() { 1.0 } else { self.num.theta };
        // the transport velocity: u^n, or the extrapolated mid-step u^{n+1/2} (divergence free)
        let extrapolate = |a: &[f64], b: &[f64], c: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + c * (x - y)).collect()
        };
        // the step's vectors that the Picard loop does not need are dropped before it (the
        // loop's solves are the peak of memory)
        let (phi, outflow) = {
            let u_tr = match prev {
                Some(p) => FaceVelocity {
                    x: crate::field::XFaceField::from_vec(
                        g,
                        extrapolate(state.u.x.as_slice(), p.u.x.as_slice(), 0.5 * w),
                    ),
                    y: crate::field::YFaceField::from_vec(
                        g,
                        extrapolate(state.u.y.as_slice(), p.u.y.as_slice(), 0.5 * w),
                    ),
                },
                None => state.u.clone(),
            };
            transport_fct(
                g,
                &bc,
                &state.phi,
                &u_tr,
                dt,
                self.phi_max,
                self.num.phi_flux,
            )
        };
        if !phi.all_finite() {
            return Err(Reject::Invalid("phi is not finite".into()));
        }
        let x_n = self.dofs.gather(g, &state.u);
        let x_p = prev.map(|p| self.dofs.gather(g, &p.u));
        let (m_dt, a, rhs_base) = {
            let rho = self.model.density(&phi);
            let m = self.geo.masses(g, &rho);
            drop(rho);
            let m_dt: Vec<f64> = m.iter().map(|v| a0 * v / dt).collect();
            // explicit advection: the Lax-Wendroff space-time flux with Euler, the spatial flux
            // extrapolated in time with BDF2
            let adv = match prev {
                None => momentum_advection(g, &bc, &self.dofs, &state.u, dt, self.num.limiter),
                Some(p) => {
                    let an =
                        momentum_advection(g, &bc, &self.dofs, &state.u, 0.0, self.num.limiter);
                    let ap = momentum_advection(g, &bc, &self.dofs, &p.u, 0.0, self.num.limiter);
                    an.iter()
                        .zip(&ap)
                        .map(|(x, y)| (1.0 + w) * x - w * y)
                        .collect()
                }
            };
            let mut gp = vec![0.0; n];
            self.geo.grad_p(&state.p, &mut gp);
            let rhs_base: Vec<f64> = (0..n)
                .map(|d| {
                    let hist = -a1 * x_n[d] - x_p.as_ref().map_or(0.0, |x| a2 * x[d]);
                    m[d] * hist / dt + m[d] * (self.g_dof[d] - adv[d]) - gp[d]
                })
                .collect();
            let a: Vec<f64> = m.iter().map(|v| dt / (a0 * v)).collect();
            (m_dt, a, rhs_base)
        };
        self.press.assemble(&self.geo, &a);

        let mut report = StepReport {
            dt,
            grain_outflow: outflow,
            ..Default::default()
        };
        // the first rheology iterate: extrapolated to the new time level with BDF2
        let (mut x_k, mut p_k) = match (prev, &x_p) {
            (Some(p), Some(xp)) => {
                let pe = CellField::from_vec(g, extrapolate(state.p.as_slice(), p.p.as_slice(), w));
                (extrapolate(&x_n, xp, w), pe)
            }
            _ => (x_n.clone(), state.p.clone()),
        };
        drop(x_p);
        let mut last_dp = state.dp.as_slice().to_vec();
        for it in 0..self.num.picard_max_iters.max(1) {
            self.update_rheology(&phi, &x_k, &p_k);
            let eta_n = self.node_viscosity(&phi, &x_k);
            let eta_c = &self.rheo.eta;
            self.visc.assemble(&m_dt, eta_c, &eta_n, None, theta);
            let mut rhs = rhs_base.clone();
            self.visc
                .add_rhs(&x_n, &x_k, eta_c, &eta_n, None, theta, &mut rhs);
            let mut x_star = x_k.clone();
            let mi = self
                .mom_solver
                .solve(&self.visc.matrix, &rhs, &mut x_star)
                .map_err(Reject::Solve)?;
            let b = pressure::rhs(&self.geo, &x_star, g.ncells());
            let mut dp = last_dp.clone();
            let pi = self
                .p_solver
                .solve(&self.press.matrix, &b, &mut dp)
                .map_err(Reject::Solve)?;
            // made after the solves (the peak of memory), not before the loop
            let mut gphi = vec![0.0; n];
            self.geo.grad_increment(&dp, &mut gphi);
            let x_new: Vec<f64> = (0..n).map(|d| x_star[d] - a[d] * gphi[d]).collect();
            let mut p_new = state.p.clone();
            for c in 0..p_new.len() {
                p_new[c] += dp[c];
            }
            if self.gauge {
                crate::physics::mixture::gauge_to_ambient(
                    g,
                    &self.ambient,
                    &phi,
                    self.phi_max,
                    &mut p_new,
                );
            }
            let (mut num, mut den) = (0.0, 0.0);
            for d in 0..n {
                num += (x_new[d] - x_k[d]).powi(2);
                den += x_new[d].powi(2);
            }
            report.picard_change = if den > 0.0 { (num / den).sqrt() } else { 0.0 };
            report.picard_iters = it + 1;
            report.momentum = mi;
            report.pressure = pi;
            report.momentum_iters += mi.iterations;
            report.pressure_iters += pi.iterations;
            report.momentum_residual = report.momentum_residual.max(mi.tolerance_residual());
            report.pressure_residual = report.pressure_residual.max(pi.tolerance_residual());
            x_k = x_new;
            p_k = p_new;
            last_dp = dp;
            if report.picard_change < self.num.picard_tol {
                break;
            }
        }
        let mut u = state.u.clone();
        self.dofs.scatter(g, &x_k, &mut u);
        let keep_prev = self.num.time_scheme == TimeScheme::Bdf2;
        let next = State {
            t: state.t + dt,
            step: state.step + 1,
            dt,
            phi,
            u,
            p: p_k,
            prev: keep_prev.then(|| {
                Box::new(Previous {
                    u: state.u.clone(),
                    p: state.p.clone(),
                })
            }),
            dp: CellField::from_vec(g, last_dp),
        };
        if !next.all_finite() {
            return Err(Reject::Invalid("a field is not finite".into()));
        }
        let tol = 1e-12;
        let (lo, hi) = (next.phi.min(), next.phi.max());
        if lo < -tol || hi > self.phi_max + tol {
            return Err(Reject::Invalid(format!(
                "phi left [0, {}]: min {lo:.3e}, max {hi:.6}",
                self.phi_max
            )));
        }
        report.courant = dt * self.courant_rate(&next.u);
        if report.courant > self.num.cfl_reject {
            return Err(Reject::Courant(report.courant));
        }
        Ok((next, report))
    }

    /// Advance by one accepted step, starting from `dt` and halving it (or cutting it to the
    /// Courant limit of the rejected end velocity) until the step is accepted.
    pub fn advance(&mut self, state: &mut State, dt: f64) -> Result<StepReport> {
        let (step, t) = (state.step, state.t);
        let mut log = std::mem::take(&mut self.rejections);
        let out = advance_with_retries(self, state, step, t, dt, &mut log);
        self.rejections = log;
        let (mut rep, retries) = out?;
        rep.retries = retries;
        Ok(rep)
    }
}

impl Attempt for Stepper {
    type State = State;
    type Report = StepReport;
    fn attempt(
        &mut self,
        state: &State,
        dt: f64,
    ) -> std::result::Result<(State, StepReport), Reject> {
        Stepper::attempt(self, state, dt)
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

    #[test]
    fn a_step_lands_on_the_output_time_without_a_sliver() {
        // far from the target: unchanged; within two steps: half the way; within one: the rest
        assert_eq!(land_on(0.0, 0.1, 1.0, 0.0), 0.1);
        assert_eq!(land_on(0.0, 0.6, 1.0, 0.0), 0.5);
        assert_eq!(land_on(0.5, 0.6, 1.0, 0.0), 0.5);
        // march with a fixed proposal: the steps before the target never fall below half of it
        for dt0 in [0.07, 0.1, 0.13, 0.3, 0.49, 0.51] {
            let (mut t, mut n) = (0.0, 0);
            while t < 1.0 - 1e-12 {
                let dt = land_on(t, dt0, 1.0, 1e-12);
                assert!(
                    dt >= 0.5 * dt0.min(1.0) - 1e-12,
                    "dt0 {dt0}: step {dt} at t {t}"
                );
                t += dt;
                n += 1;
                assert!(n < 100);
            }
            assert!((t - 1.0).abs() < 1e-12, "dt0 {dt0}: ends at {t}");
        }
    }
}
