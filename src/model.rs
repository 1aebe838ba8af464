//! The resolved model: grid, walls, gravity, materials and numerical parameters, built from a
//! scene ([`crate::scene`]) or directly in code (tests, benchmarks).
//!
//! Physics that a scene does not name is `None` and costs nothing: without `grains` the solver is
//! a variable-viscosity Navier-Stokes solver for the fluid alone.

use crate::advection::{Limiter, PhiFlux};
use crate::boundary::{Boundaries, Wall};
use crate::field::CellField;
use crate::grid::Grid;
use crate::linsolve::{Precond, SolverParams};
use crate::physics::mixture::{Ambient, Fluid, Grains};

/// The time integration of the momentum equation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimeScheme {
    /// variable-step BDF2, implicit viscous stress, explicit advection and rheology extrapolated
    /// to the new time (second order)
    #[default]
    Bdf2,
    /// the theta-scheme (`theta`) with backward Euler / Crank-Nicolson viscous terms and
    /// Lax-Wendroff advection (first order, second with theta = 1/2 for linear problems)
    Euler,
}

/// How the two velocity components are coupled in the implicit viscous solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViscousCoupling {
    /// the whole stress implicit, one coupled SPD system
    #[default]
    Coupled,
    /// the u-v cross couplings explicit (two scalar SPD systems: less factor memory; not
    /// unconditionally stable where eta dt / dx^2 is large, see `ViscousOperator::new`)
    Split,
}

/// Numerical parameters of the time stepping.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Numerics {
    /// advective Courant number: `dt * max_cell(|u|/dx + |v|/dy) <= cfl`
    pub cfl: f64,
    /// a step whose end velocity gives a Courant number above `cfl_reject` is redone with a smaller dt
    pub cfl_reject: f64,
    /// growth factor of dt between steps
    pub dt_growth: f64,
    /// smallest dt before the run is stopped as failed (s)
    pub dt_min: f64,
    /// the time scheme of the momentum equation
    pub time_scheme: TimeScheme,
    /// with `euler`: theta of the viscous term, 1 backward Euler (L-stable), 0.5 Crank-Nicolson
    pub theta: f64,
    /// coupling of the velocity components in the viscous solve
    pub viscous_coupling: ViscousCoupling,
    /// slope limiter of the momentum advection
    pub limiter: Limiter,
    /// high-order flux of the volume-fraction transport (FCT)
    pub phi_flux: PhiFlux,
    pub momentum_solver: SolverParams,
    pub pressure_solver: SolverParams,
    /// Picard iterations of the rheology within a step (1: coefficients lagged from the last step)
    pub picard_max_iters: usize,
    /// relative change of the velocity that ends the Picard iterations
    pub picard_tol: f64,
    /// two-phase: passes beyond `picard_max_iters` while the solid-pressure active set changes
    /// (a cell released from contact by a tension, or re-engaged)
    pub tension_passes: usize,
    /// two-phase: depth of the Anderson acceleration of the Picard passes (0: plain passes)
    pub picard_anderson: usize,
    /// two-phase: the passes of a step in which the grains' viscosity follows the iterate's
    /// shear rate; the later ones keep the rate of the last of them (0: every pass follows it)
    pub rate_passes: usize,
    /// two-phase: a step whose passes end with a relative change above this is redone with a
    /// smaller dt (0: never)
    pub picard_reject: f64,
    /// two-phase: the forcing of the inexact passes: a pass between the first and the last
    /// solves the momentum until its residual is `picard_forcing` times the one its iterate
    /// leaves (within `[rel_tol, PASS_TOL_MAX]`) instead of to `rel_tol` (0: every pass to
    /// `rel_tol`)
    pub picard_forcing: f64,
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            cfl: 0.5,
            cfl_reject: 1.0,
            dt_growth: 1.25,
            dt_min: 1e-12,
            time_scheme: TimeScheme::Bdf2,
            theta: 1.0,
            viscous_coupling: ViscousCoupling::Coupled,
            limiter: Limiter::VanLeer,
            phi_flux: PhiFlux::LaxWendroff,
            // `auto`: the factor where it fits in `factor_limit_mb` (every shipped scene), the
            // multigrid above (a run of 10^5 cells in memory linear in its unknowns;
            // validation/benchmarks/README.md, "auto as the default")
            momentum_solver: SolverParams {
                precond: Precond::Auto,
                ..SolverParams::default()
            },
            pressure_solver: SolverParams {
                precond: Precond::Auto,
                rel_tol: 1e-10,
                // `auto`'s budget for the factors of a run, 80 MB, a quarter of it for the
                // pressure's (a fifth of the momentum's factor on the collapses: both switch at
                // about 50,000 cells of the dry collapse)
                factor_limit_mb: crate::linsolve::DEFAULT_FACTOR_LIMIT_MB / 4.0,
                ..SolverParams::default()
            },
            picard_max_iters: 1,
            picard_tol: 1e-4,
            tension_passes: 2,
            picard_anderson: 0,
            rate_passes: 0,
            picard_reject: 0.0,
            picard_forcing: 1e-3,
        }
    }
}

/// Everything the stepper needs to know about the physics.
#[derive(Clone, Debug)]
pub struct Model {
    pub grid: Grid,
    pub bc: Boundaries,
    /// gravity vector (m/s2)
    pub gravity: [f64; 2],
    pub fluid: Fluid,
    pub grains: Option<Grains>,
}

impl Model {
    /// Mixture density at cell centres.
    pub fn density(&self, phi: &CellField) -> CellField {
        let mut rho = CellField::constant(&self.grid, self.fluid.rho);
        if let Some(g) = &self.grains {
            for k in 0..rho.len() {
                rho[k] = g.rho_s * phi[k] + self.fluid.rho * (1.0 - phi[k]);
            }
        }
        rho
    }
    /// The ambient hydrostatic pressure of the fluid, referred to the top (outlet) pressure.
    pub fn ambient(&self) -> Ambient {
        let p_top = match self.bc.top {
            Wall::Outlet { pressure, .. } => pressure,
            _ => 0.0,
        };
        Ambient {
            p_top,
            y_top: self.grid.y.range().1,
            rho: self.fluid.rho,
            g_y: -self.gravity[1],
        }
    }
    /// Hydrostatic pressure of the density field, integrated down from the top of each column:
    /// `p(top) = p_top`, `dp/dy = rho g_y` (the initial pressure of a scene at rest).
    pub fn hydrostatic_pressure(&self, phi: &CellField) -> CellField {
        let g = &self.grid;
        let rho = self.density(phi);
        let amb = self.ambient();
        let gy = -self.gravity[1];
        let mut p = CellField::zeros(g);
        for i in 0..g.nx() {
            let mut acc = amb.p_top;
            let mut prev: Option<usize> = None;
            for j in (0..g.ny()).rev() {
                let k = g.cell(i, j);
                acc += match prev {
                    None => rho[k] * gy * 0.5 * g.y.w(j),
                    Some(kp) => 0.5 * (rho[k] * g.y.w(j) + rho[kp] * g.y.w(j + 1)) * gy,
                };
                p[k] = acc;
                prev = Some(k);
            }
        }
        p
    }
    /// A velocity scale for the first time step: the fastest wall or sqrt(|g| L).
    pub fn velocity_scale(&self) -> f64 {
        let mut u: f64 = 0.0;
        for (_, w) in self.bc.iter() {
            if let Wall::NoSlip { velocity } = w {
                u = u.max(velocity.abs());
            }
        }
        let gmag = (self.gravity[0].powi(2) + self.gravity[1].powi(2)).sqrt();
        let l = self.grid.x.length().max(self.grid.y.length());
        u.max((gmag * l).sqrt()).max(1e-30)
    }
}
