//! Pore-pressure diffusion in a saturated packing that is loaded (Terzaghi consolidation), against
//! the series solution of the linearised equations of the model (validation/terzaghi/README.md).
//!
//! A layer of glass beads (Pailha & Pouliquen's: d = 160 um, rho_s = 2500 kg/m3, in a water-Ucon
//! mixture of rho_f = 1041 kg/m3, eta_f = 0.096 Pa s), h = 4.9 mm thick, on an impermeable bottom,
//! drained at its top: the top of the domain is an outlet at p = 0 with a `load` on the grains
//! (a porous piston in its own frame: the grains cross it at the fraction inside, the solid
//! pressure beyond it is the load). The packing is placed at its jamming fraction phi_c = 0.6 with
//! no contact stress, and loaded at t = 0 by
//!
//! * `Loaded`: a surcharge q = 50 Pa on the piston, without gravity (Terzaghi 1923);
//! * `SelfWeight`: its own buoyant weight, gravity switched on, no surcharge (Gibson 1958, small
//!   strain);
//! * `Released`: compressed at t < 0 by a 50 Pa load (on the contact branch at p_s = 50 Pa) that
//!   is taken off at t = 0: it swells, sucking fluid in (a negative excess pore pressure), no
//!   gravity.
//!
//! The closure is the critical-pressure one, `div v = K_p gammadot (p_c(phi) - p_s)`, with the
//! linear contact branch `p_c = p_contact (phi - phi_c) / (phi_max - phi)` past phi_c (slope
//! `M_c = p_contact / (phi_max - phi_c)` there) and frictionless grains (mu = 0: the oedometric
//! test of the pressure closure, the drag and the projection alone; with friction the uniaxial
//! deviator adds `(2 / sqrt 3) mu p_s` to the vertical stress).
//!
//! # The linearised equations and their series solution
//!
//! One-dimensional, quasi-static (the grains' relaxation time `rho_s d^2 / (18 eta_f) = 3.7e-5 s`
//! is 2700 times below the consolidation time), small strain `e = int div v dt` (phi = phi_c (1 -
//! e)), excess pore pressure `p' = p_f - p_hydrostatic`:
//!
//! ```text
//!   mixture flux  phi v + (1 - phi) u = 0                          (impermeable bottom)
//!   fluid         0 = -(1 - phi) dp'/dy - beta (u - v) + d/dy(4/3 eta_f (1 - phi) du/dy)
//!   total stress  p_s + p' = q + Delta rho g phi (h - y) =: W(y)   (constant in time)
//!   closure       p_s = -M e - lambda de/dt,   M = phi_c M_c,   lambda = 1 / (K_p gammadot_reg)
//! ```
//!
//! With `beta = 18 eta_f phi / (d^2 (1 - phi)^xi)` (Richardson-Zaki, Re_p -> 0) the first two give
//! `v - l^2 v'' = kappa dp'/dy`, `kappa = (1 - phi)^2 / beta`, `l^2 = 4/3 eta_f phi kappa / (1 - phi)`
//! (a Brinkman length, 0.11 d here), and the last two
//!
//! ```text
//!   dp'/dt = M de/dt + lambda d2e/dt2,   de/dt = dv/dy,
//! ```
//!
//! a pseudo-parabolic equation with `p'(h) = 0` (drained top) and `dp'/dy(0) = 0` (no flux at the
//! bottom). Its modes `cos(k_n y)`, `k_n = (2n + 1) pi / (2h)`, decay at
//!
//! ```text
//!   c_n = M kappa_n k_n^2 / (1 + lambda kappa_n k_n^2),   kappa_n = kappa / (1 + l^2 k_n^2),
//! ```
//!
//! and with `e = 0` at t = 0 (the fluid cannot leave at once: undrained, the load on the pore
//! pressure) `(1 - lambda kappa d2/dy2) p'(0) = W`, so
//!
//! ```text
//!   p'(y, t) = sum_n w_n / (1 + Lambda_n) cos(k_n y) exp(-c_n t),   Lambda_n = lambda kappa_n k_n^2,
//!   w_n = 2 q (-1)^n / (h k_n) + 2 Delta rho g phi / (h k_n^2),
//! ```
//!
//! with q the change of the surcharge at t = 0 (-50 Pa for `Released`, whose modulus at phi_0 =
//! phi_c + 2.0e-4 is that at phi_c to 0.13 %).
//!
//! Here `Lambda_0 = 1.6e-5` and `l^2 k_0^2 = 3e-5`; `c_v = M kappa` sets `T_v = h^2 / c_v = 0.1 s`.
//! The I-number law keeps the rate-dependent part of `p_c` (`rho_s (gammadot d)^2 / I_eq^2`, 0.01
//! Pa at the join with `margin = 0.05`) 4000 times below the load, and `gammadot_reg = 1` 1/s
//! keeps `lambda` near its constant value (the compaction's own shear rate, `2/sqrt(3) |de/dt|`,
//! reaches a few tenths of 1/s near the drained top in the first 0.01 T_v; lambda then changes by
//! some per cent, in a term that is 1.6e-5 of the modulus's).

use jackson2d::boundary::{Boundaries, Wall};
use jackson2d::field::CellField;
use jackson2d::grid::Grid;
use jackson2d::model::Numerics;
use jackson2d::physics::closures::{
    DragLaw, FluidStress, FrictionCurve, GranularRheology, Jamming, Number, Onset, PackingCurve,
};
use jackson2d::twophase::stepper::{TwoPhaseState, TwoPhaseStepper};
use jackson2d::twophase::{Closure, TwoPhase, TwoPhaseModel};
use std::f64::consts::PI;

const G: f64 = 9.81;
/// layer thickness (m)
const H: f64 = 4.9e-3;
/// jamming fraction, the initial packing
const PHI_C: f64 = 0.6;
/// phi_max - phi_c of the contact law
const SPAN: f64 = 0.3;
/// oedometric modulus phi_c M_c (Pa): T_v = 0.1 s
const M: f64 = 1.52e5;
const K_P: f64 = 10.0;
const GAMMADOT_REG: f64 = 1.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Case {
    Loaded,
    SelfWeight,
    Released,
}

impl Case {
    /// (surcharge q in Pa during the run, gravity in m/s2)
    fn load(self) -> (f64, f64) {
        match self {
            Case::Loaded => (50.0, 0.0),
            Case::SelfWeight => (0.0, G),
            Case::Released => (0.0, 0.0),
        }
    }
    /// the solid pressure (Pa) the packing carries at t = 0: `Released` starts compressed by a
    /// 50 Pa load that is taken off at t = 0 (it swells, sucking fluid in)
    fn prestress(self) -> f64 {
        match self {
            Case::Released => 50.0,
            _ => 0.0,
        }
    }
    /// the initial packing: on the contact branch at the prestress,
    /// `p_contact (phi - phi_c) / (phi_max - phi) = p0`
    fn phi0(self) -> f64 {
        let (p0, pc) = (self.prestress(), M / PHI_C * SPAN);
        (p0 * (PHI_C + SPAN) + pc * PHI_C) / (pc + p0)
    }
}

fn physics() -> TwoPhase {
    TwoPhase {
        rho_s: 2500.0,
        d: 160e-6,
        phi_max: 0.9,
        rho_f: 1041.0,
        eta_f: 0.096,
        drag: DragLaw::RichardsonZaki { xi: 1.0 },
        fluid_stress: FluidStress::Jackson,
        rheology: GranularRheology {
            number: Number::I,
            friction: FrictionCurve::Jop {
                mu_1: 0.0,
                mu_2: 0.0,
                x_0: 0.3,
            },
            packing: PackingCurve::Linear {
                phi_c: PHI_C,
                a: 0.18,
            },
            dilatancy: None,
            out_of_equilibrium: None,
        },
        closure: Closure::CriticalPressure {
            k_p: K_P,
            tan_psi_max: None,
        },
        jamming: Jamming {
            p_contact: M / PHI_C * SPAN,
            phi_max: PHI_C + SPAN,
            margin: 0.05,
            onset: Onset::Linear,
            ..Jamming::default()
        },
        gammadot_reg: GAMMADOT_REG,
        eta_max: 1e12,
        phi_contact: 0.5,
        phi_empty: 1e-6,
        layer_friction: true,
        layer_faces: true,
        tilted_tank: false,
    }
}

/// The series solution of the linearised equations (module doc).
struct Series {
    q: f64,
    gw: f64,
    kappa: f64,
    ell2: f64,
    lambda: f64,
}

impl Series {
    fn new(case: Case) -> Self {
        let ph = physics();
        let (q, g) = case.load();
        let kappa = ph.d.powi(2) * (1.0 - PHI_C).powi(3) / (18.0 * ph.eta_f * PHI_C);
        Self {
            // the change of the total stress at t = 0
            q: q - case.prestress(),
            gw: (ph.rho_s - ph.rho_f) * g * PHI_C,
            kappa,
            ell2: 4.0 / 3.0 * ph.eta_f * PHI_C * kappa / (1.0 - PHI_C),
            lambda: 1.0 / (K_P * GAMMADOT_REG),
        }
    }
    /// consolidation time h^2 / c_v (s)
    fn t_v(&self) -> f64 {
        H * H / (M * self.kappa)
    }
    /// the total stress at the bottom, q + Delta rho g phi h (Pa): the scale of the errors
    fn w0(&self) -> f64 {
        self.q.abs() + self.gw * H
    }
    /// `(p'(y, t), mean of p' over the layer)`
    fn eval(&self, y: f64, t: f64) -> (f64, f64) {
        let (mut p, mut mean) = (0.0, 0.0);
        for n in 0..4000 {
            let k = (2 * n + 1) as f64 * PI / (2.0 * H);
            let kap = self.kappa / (1.0 + self.ell2 * k * k);
            let lk = self.lambda * kap * k * k;
            let c = M * kap * k * k / (1.0 + lk);
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            let w = 2.0 * self.q * sign / (H * k) + 2.0 * self.gw / (H * k * k);
            let a = w / (1.0 + lk) * (-c * t).exp();
            p += a * (k * y).cos();
            mean += a * sign / (k * H);
        }
        (p, mean)
    }
}

/// What one run measured, as fractions of the bottom's total stress `W(0)`.
#[derive(Debug)]
struct Measured {
    /// largest |p' - series| at the bottom cell's centre over `t` in [0.05, 2] T_v
    base: f64,
    /// the same over [0.5, 2] T_v, after the step load's start-up: the error that the time
    /// step's order shows in (validation/terzaghi/README.md finding 2)
    base_late: f64,
    /// largest |p' - series| over all cells at t = 0.1, 0.3 and 1 T_v
    profile: f64,
    /// largest |mean p' - series mean| over [0.05, 2] T_v (the degree of consolidation)
    mean: f64,
    /// largest |p_s + p' - W| over the cells at the end (equilibrium of the total stress)
    total: f64,
    /// grain volume: |change - inflow through the piston| / volume
    mass: f64,
    /// change of the energy budget (E_kin + E_pot + dissipation + critical, outlet and load
    /// work) over the run, as a fraction of the energy the drag dissipated
    energy: f64,
    steps: u64,
    cpu_s: f64,
}

fn consolidate(case: Case, n: usize, dt_frac: f64, passes: usize) -> Measured {
    let ph = physics();
    let (q, g) = case.load();
    let mut num = Numerics {
        picard_max_iters: passes,
        picard_tol: 1e-10,
        ..Numerics::default()
    };
    num.momentum_solver.rel_tol = 1e-12;
    num.pressure_solver.rel_tol = 1e-12;
    let grid = Grid::uniform(2.0 * H / n as f64, H, 2, n, false).unwrap();
    let mut bc = Boundaries::closed_box();
    bc.left = Wall::FreeSlip;
    bc.right = Wall::FreeSlip;
    bc.top = Wall::Outlet {
        pressure: 0.0,
        load: Some(q),
    };
    let mut fluid_bc = bc;
    fluid_bc.top = Wall::Outlet {
        pressure: 0.0,
        load: None,
    };
    let model = TwoPhaseModel::new(grid.clone(), bc, fluid_bc, [0.0, -g], ph).unwrap();
    let mut st = TwoPhaseStepper::new(model, num).unwrap();
    let phi = CellField::constant(&grid, case.phi0());
    let (pf0, _) = st.rest_pressures(&phi, 0.0);
    let ps0 = CellField::constant(&grid, case.prestress());
    let mut s = TwoPhaseState::at_rest(&grid, phi, pf0.clone(), ps0);
    let series = Series::new(case);
    let (tv, w0) = (series.t_v(), series.w0());
    let vol0 = s.phi.integral(&grid);
    let mut inflow = 0.0;
    let dt = dt_frac * tv;
    let excess = |s: &TwoPhaseState, j: usize| s.p_f.at(0, j) - pf0.at(0, j);
    let mut m = Measured {
        base: 0.0,
        base_late: 0.0,
        profile: 0.0,
        mean: 0.0,
        total: 0.0,
        mass: 0.0,
        energy: 0.0,
        steps: 0,
        cpu_s: 0.0,
    };
    let mut profile_times = vec![1.0, 0.3, 0.1];
    let budget0 = st.energy(&s).budget;
    let cpu0 = cpu_time();
    while s.t < 2.0 * tv - 1e-9 * tv {
        let rep = st.advance(&mut s, dt).unwrap();
        inflow -= rep.grain_outflow;
        let tt = s.t / tv;
        if tt >= 0.05 - 1e-9 {
            let (pb, _) = series.eval(grid.y.c(0), s.t);
            m.base = m.base.max((excess(&s, 0) - pb).abs() / w0);
            if tt >= 0.5 - 1e-9 {
                m.base_late = m.base_late.max((excess(&s, 0) - pb).abs() / w0);
            }
            let num_mean = (0..n).map(|j| excess(&s, j)).sum::<f64>() / n as f64;
            let (_, sm) = series.eval(0.0, s.t);
            m.mean = m.mean.max((num_mean - sm).abs() / w0);
        }
        if profile_times.last().is_some_and(|&t| tt >= t - 1e-9) {
            profile_times.pop();
            for j in 0..n {
                let (p, _) = series.eval(grid.y.c(j), s.t);
                m.profile = m.profile.max((excess(&s, j) - p).abs() / w0);
            }
        }
        assert!(s.phi.min() >= 0.0 && s.phi.max() <= ph.phi_max);
    }
    m.cpu_s = cpu_time() - cpu0;
    m.energy = (st.energy(&s).budget - budget0) / s.energy.drag;
    m.steps = s.step;
    for j in 0..n {
        let w = q + (ph.rho_s - ph.rho_f) * g * PHI_C * (H - grid.y.c(j));
        m.total = m.total.max((s.p_s.at(0, j) + excess(&s, j) - w).abs() / w0);
    }
    m.mass = ((s.phi.integral(&grid) - vol0) - inflow).abs() / vol0;
    m
}

/// CPU seconds of this process (user + system).
fn cpu_time() -> f64 {
    jackson2d::simulation::cpu_and_rss().0
}

fn check(case: Case, m: &Measured) {
    println!("{case:?}, 16 cells, dt = 0.004 T_v: {m:?}");
    for (what, value, tol) in [
        ("bottom pore pressure off the series (of W)", m.base, 1e-2),
        ("profile off the series (of W)", m.profile, 1e-2),
        ("mean excess off the series (of W)", m.mean, 5e-3),
        ("p_s + p' off the total stress (of W)", m.total, 1e-3),
        ("grain volume off (relative)", m.mass, 1e-13),
    ] {
        assert!(value < tol, "{case:?}: {what}: {value:.2e} >= {tol:.0e}");
    }
    // the budget may fall (the backward-Euler elastic part of the closure dissipates), not rise
    assert!(
        m.energy < 1e-4 && m.energy > -1e-2,
        "{case:?}: energy budget moved by {:.2e} of the drag's dissipation",
        m.energy
    );
}

#[test]
fn a_loaded_layer_consolidates_as_terzaghi_says() {
    check(Case::Loaded, &consolidate(Case::Loaded, 16, 0.004, 4));
}

#[test]
fn a_layer_under_its_own_weight_consolidates_as_gibson_says() {
    check(
        Case::SelfWeight,
        &consolidate(Case::SelfWeight, 16, 0.004, 4),
    );
}

#[test]
fn a_released_layer_swells_as_terzaghi_says() {
    check(Case::Released, &consolidate(Case::Released, 16, 0.004, 4));
}

/// The convergence tables of validation/terzaghi/README.md: in space at dt = 5e-4 T_v, in time
/// with 32 cells, both cases.
#[test]
#[ignore]
fn terzaghi_convergence() {
    let order = |a: f64, b: f64| (a / b).log2();
    for case in [Case::Loaded, Case::SelfWeight, Case::Released] {
        println!("{case:?}, space (dt = 5e-4 T_v): cells | base | profile | mean | steps | CPU s");
        let runs: Vec<(usize, Measured)> = [8, 16, 32]
            .into_iter()
            .map(|n| (n, consolidate(case, n, 5e-4, 4)))
            .collect();
        for (k, (n, m)) in runs.iter().enumerate() {
            let o = (k > 0).then(|| order(runs[k - 1].1.mean, m.mean));
            println!(
                "  {n:3} | {:.2e} | {:.2e} | {:.2e} (order {}) | {} | {:.1}",
                m.base,
                m.profile,
                m.mean,
                o.map_or("-".into(), |o| format!("{o:.2}")),
                m.steps,
                m.cpu_s
            );
        }
        let (m8, m32) = (&runs[0].1, &runs[2].1);
        match case {
            // second order in space until the time error (about 1e-3 W at the bottom) is reached
            Case::Loaded => assert!(
                order(m8.mean, m32.mean) / 2.0 > 1.8,
                "{case:?}: mean error not second order in space"
            ),
            // a floor of 8e-4 W in the mean at every resolution (validation/terzaghi/README.md)
            Case::SelfWeight | Case::Released => assert!(m32.mean < 2e-3 && m32.base < 2e-3),
        }
        println!(
            "{case:?}, time (32 cells): dt/T_v | base | base after 0.5 T_v | profile | mean | steps | CPU s"
        );
        let runs: Vec<(f64, Measured)> = [8e-3, 4e-3, 2e-3, 1e-3]
            .into_iter()
            .map(|f| (f, consolidate(case, 32, f, 4)))
            .collect();
        for (k, (f, m)) in runs.iter().enumerate() {
            let o = (k > 0).then(|| order(runs[k - 1].1.base, m.base));
            let o_late = (k > 0).then(|| order(runs[k - 1].1.base_late, m.base_late));
            println!(
                "  {f:.0e} | {:.2e} (order {}) | {:.2e} (order {}) | {:.2e} | {:.2e} | {} | {:.1}",
                m.base,
                o.map_or("-".into(), |o| format!("{o:.2}")),
                m.base_late,
                o_late.map_or("-".into(), |o| format!("{o:.2}")),
                m.profile,
                m.mean,
                m.steps,
                m.cpu_s
            );
        }
        // first order in time (the closure's elastic part is backward Euler: terzaghi/README.md
        // finding 2), seen in the bottom error after the load's start-up; the last halving
        // reaches the space error of 32 cells in the released case (8e-4 of W). Measured
        // (2026-12-25): loaded 0.85, 0.95, 0.94; self weight 1.07, 1.38, 1.86; released 0.91,
        // 0.85, 0.74
        for k in 1..3 {
            let o = order(runs[k - 1].1.base_late, runs[k].1.base_late);
            assert!(
                o > 0.8,
                "{case:?}: order {o:.2} in time from dt/T_v = {:.0e} to {:.0e}",
                runs[k - 1].0,
                runs[k].0
            );
        }
    }
}
