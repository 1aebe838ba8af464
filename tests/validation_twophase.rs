//! Two-phase validation on problems with known answers (validation/twophase/README.md):
//!
//! * Kynch settling of a uniform suspension in a closed box: the clear-fluid front falls at the
//!   hindered-settling speed of the drag law, `v_s = v_St (1 - phi)^(2 + xi) / (1 + Re_p/60)`
//!   (zero mixture flux), within 2 %; grain volume conserved to round-off;
//! * a packed bed at rest under clear fluid stays at rest: pore pressure hydrostatic, the solid
//!   pressure carries the buoyant weight, velocities below 1e-6 sqrt(g d) after 10^4 steps.

use jackson2d::boundary::{Boundaries, Wall};
use jackson2d::field::CellField;
use jackson2d::grid::Grid;
use jackson2d::model::Numerics;
use jackson2d::physics::closures::{DragLaw, FluidStress, GranularRheology, Jamming};
use jackson2d::twophase::stepper::{TwoPhaseState, TwoPhaseStepper};
use jackson2d::twophase::{Closure, TwoPhase, TwoPhaseModel};

const G: f64 = 9.81;

/// Glass beads of 100 um in water (003's rheology constants, the critical-pressure closure).
fn beads(k_p: f64, gammadot_reg: f64) -> TwoPhase {
    TwoPhase {
        rho_s: 2500.0,
        d: 1e-4,
        phi_max: 0.64,
        rho_f: 1000.0,
        eta_f: 1e-3,
        drag: DragLaw::RichardsonZaki { xi: 1.0 },
        fluid_stress: FluidStress::Jackson,
        rheology: GranularRheology::bougouin_2021_viscous(),
        closure: Closure::CriticalPressure {
            k_p,
            tan_psi_max: None,
        },
        jamming: Jamming {
            p_contact: 10.0,
            phi_max: 0.65,
            ..Jamming::default()
        },
        gammadot_reg,
        eta_max: 1e12,
        phi_contact: 0.5,
        phi_empty: 1e-6,
        layer_friction: true,
        layer_faces: true,
        tilted_tank: false,
    }
}

/// Picard passes converge the contact set and the splitting of the projection (one pass leaves
/// the bed surface oscillating and fails at the Courant check; validation/twophase/README.md).
fn numerics() -> Numerics {
    Numerics {
        picard_max_iters: 4,
        picard_tol: 1e-6,
        ..Numerics::default()
    }
}

fn column(h: f64, ny: usize, phys: TwoPhase, num: Numerics) -> (Grid, TwoPhaseStepper) {
    let grid = Grid::uniform(2.0 * h / ny as f64, h, 2, ny, false).unwrap();
    let mut bc = Boundaries::closed_box();
    bc.left = Wall::FreeSlip;
    bc.right = Wall::FreeSlip;
    let model = TwoPhaseModel::new(grid.clone(), bc, bc, [0.0, -G], phys).unwrap();
    (grid.clone(), TwoPhaseStepper::new(model, num).unwrap())
}

/// Height where phi crosses `level` coming down from the top of column 0 (linear between centres).
fn front(grid: &Grid, phi: &CellField, level: f64) -> f64 {
    let ny = grid.ny();
    for j in (0..ny).rev() {
        if phi.at(0, j) >= level {
            if j + 1 == ny {
                return grid.y.range().1;
            }
            let (pa, pb) = (phi.at(0, j + 1), phi.at(0, j));
            let (ya, yb) = (grid.y.c(j + 1), grid.y.c(j));
            return yb + (ya - yb) * (pb - level) / (pb - pa);
        }
    }
    grid.y.range().0
}

/// Settle a suspension of `phi0`; return (measured front speed, Kynch speed, worst relative
/// change of the grain volume, steps).
fn settle(phi0: f64, ny: usize) -> (f64, f64, f64, u64) {
    let h = 0.02;
    let phys = beads(1e-3, 1e-4);
    let (grid, mut st) = column(h, ny, phys, numerics());
    let phi = CellField::constant(&grid, phi0);
    let (pf, ps) = st.rest_pressures(&phi, 0.0);
    let mut s = TwoPhaseState::at_rest(&grid, phi, pf, ps);
    let vs = phys
        .drag
        .hindered_settling_velocity(phi0, phys.rho_s, phys.rho_f, phys.eta_f, phys.d, G);
    let m0 = s.phi.integral(&grid);
    // the bed rises at phi0 vs / (phi_bed - phi0): measure the front between 10 % and 60 % of the
    // time at which it would meet a bed at phi_max
    let t_meet = h / (vs + phi0 * vs / (phys.phi_max - phi0));
    let (t1, t2) = (0.1 * t_meet, 0.6 * t_meet);
    let mut samples = Vec::new();
    let mut worst: f64 = 0.0;
    while s.t < t2 {
        let dt = st.propose_dt(&s, 0.02 * t_meet, 1e-4);
        st.advance(&mut s, dt).unwrap();
        worst = worst.max((s.phi.integral(&grid) / m0 - 1.0).abs());
        if s.t >= t1 {
            samples.push((s.t, front(&grid, &s.phi, 0.5 * phi0)));
        }
        assert!(s.phi.min() >= -1e-12 && s.phi.max() <= phys.phi_max + 1e-12);
    }
    // least-squares slope of the front height against time
    let n = samples.len() as f64;
    let (mt, my) = samples
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let (num, den) = samples.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt) * (p.1 - my), a.1 + (p.0 - mt).powi(2))
    });
    (-num / den, vs, worst, s.step)
}

#[test]
fn kynch_front_falls_at_the_hindered_settling_speed() {
    for phi0 in [0.1, 0.3] {
        let (speed, vs, mass, steps) = settle(phi0, 100);
        let err = (speed / vs - 1.0).abs();
        println!(
            "phi0 = {phi0}: front speed {speed:.6e}, Kynch {vs:.6e}, error {:.3} %, grain volume {mass:.1e}, {steps} steps",
            100.0 * err
        );
        assert!(err < 0.02, "phi0 = {phi0}: front speed off by {err:.4}");
        assert!(mass < 1e-13, "grain volume changed by {mass:.2e}");
    }
}

#[test]
fn a_packed_bed_under_clear_fluid_stays_at_rest() {
    // a bed of phi = 0.6 in the lower half of a 1 cm column of water; creep set by K_p and
    // gammadot_reg: div v = -K_p gammadot_reg p_s
    let h = 0.01;
    let ny = 40;
    let phys = beads(1e-3, 1e-6);
    let mut num = numerics();
    num.momentum_solver.rel_tol = 1e-12;
    num.pressure_solver.rel_tol = 1e-12;
    let (grid, mut st) = column(h, ny, phys, num);
    let phi = CellField::from_fn(&grid, |_, y| if y < 0.5 * h { 0.6 } else { 0.0 });
    let (pf, ps) = st.rest_pressures(&phi, 0.0);
    let mut s = TwoPhaseState::at_rest(&grid, phi, pf.clone(), ps.clone());
    let m0 = s.phi.integral(&grid);
    let scale = (G * phys.d).sqrt();
    let dt = 1e-3;
    let mut vmax: f64 = 0.0;
    for _ in 0..10_000 {
        st.advance(&mut s, dt).unwrap();
        // the fluid everywhere, the grains where there are grains (above the bed the solid velocity
        // is that of a test grain settling through clear water)
        let phi_d = st.face_phi(&s.phi);
        let xv = st.dofs.gather(&grid, &s.v);
        let xu = st.dofs.gather(&grid, &s.u);
        // (the largest over every step, not the last step's)
        vmax = (0..xv.len()).fold(vmax, |m, d| {
            let vs = if phi_d[d] > 1e-3 { xv[d].abs() } else { 0.0 };
            m.max(vs).max(xu[d].abs())
        });
    }
    let weight = (phys.rho_s - phys.rho_f) * G * 0.6 * 0.5 * h;
    let ps_bottom = s.p_s.at(0, 0);
    // the pore pressure relative to the bottom cell: hydrostatic
    let mut dev: f64 = 0.0;
    for j in 0..ny {
        let dp = (s.p_f.at(0, j) - s.p_f.at(0, 0)) - (pf.at(0, j) - pf.at(0, 0));
        dev = dev.max(dp.abs());
    }
    println!(
        "after 10^4 steps (t = {:.1} s): max |velocity| {vmax:.3e} m/s = {:.3e} sqrt(g d); p_s(bottom) {ps_bottom:.4} Pa (lithostatic {:.4}, buoyant weight {weight:.4}); pore pressure off hydrostatic by {dev:.3e} Pa; grain volume {:.1e}",
        s.t,
        vmax / scale,
        ps.at(0, 0),
        (s.phi.integral(&grid) / m0 - 1.0).abs()
    );
    assert!(vmax < 1e-6 * scale, "spurious velocity {vmax:.3e} m/s");
    assert!((ps_bottom / ps.at(0, 0) - 1.0).abs() < 0.02);
    // p_s carries the buoyant weight of the bed above the bottom cell's centre, half a cell of
    // the bed's ny/2 up (computed here, not by the stepper's rest state; measured 1.6 % below)
    let litho = weight * (1.0 - 0.5 / (ny as f64 / 2.0));
    assert!(
        (ps_bottom / litho - 1.0).abs() < 0.02,
        "p_s(bottom) {ps_bottom:.4} Pa against the buoyant weight above it {litho:.4} Pa"
    );
    assert!(dev < 1e-3 * weight);
}

/// Exploration of the Rondon et al. (2011) loose column (ignored: not yet a validation case):
/// 6 cm x 4.8 cm at phi = 0.55 (or 4.2 cm at 0.60 with PHI_I=0.6) in a 25 cm x 8 cm tank of water-glycerol, 75 x 24 cells, rough
/// (no-slip) bottom, open top; the 003 rheology with the critical-pressure closure. Reports the
/// front and the base excess pore pressure over the first `t_end` seconds. Environment: T_END, NX,
/// K_P, CLOSURE=tan_psi, MARGIN, TAN_PSI_MAX (the dilation bound of the critical-pressure closure),
/// PHI_I, EVERY.
#[test]
#[ignore]
fn rondon_loose_column_explore() {
    let t_end: f64 = std::env::var("T_END").map_or(0.2, |v| v.parse().unwrap());
    let nx: usize = std::env::var("NX").map_or(75, |v| v.parse().unwrap());
    let (lx, ly, ny) = (0.25, 0.08, nx * 24 / 75);
    let grid = Grid::uniform(lx, ly, nx, ny, false).unwrap();
    let mut bc = Boundaries::closed_box();
    bc.top = Wall::Outlet {
        pressure: 0.0,
        load: None,
    };
    let k_p: f64 = std::env::var("K_P").map_or(1e-3, |v| v.parse().unwrap());
    let mut phys = beads(k_p, 1e-4);
    if std::env::var("CLOSURE").is_ok_and(|c| c == "tan_psi") {
        phys.closure = Closure::TanPsi;
    }
    if let Ok(m) = std::env::var("MARGIN") {
        phys.jamming.margin = m.parse().unwrap();
    }
    if let (Ok(m), Closure::CriticalPressure { k_p, .. }) =
        (std::env::var("TAN_PSI_MAX"), phys.closure)
    {
        phys.closure = Closure::CriticalPressure {
            k_p,
            tan_psi_max: Some(m.parse().unwrap()),
        };
    }
    phys.d = 225e-6;
    phys.rho_f = 1010.0;
    phys.eta_f = 1010.0 * 1.2e-5;
    let mut fluid_bc = bc;
    fluid_bc.left = Wall::FreeSlip;
    fluid_bc.right = Wall::FreeSlip;
    let model = TwoPhaseModel::new(grid.clone(), bc, fluid_bc, [0.0, -G], phys).unwrap();
    let mut st = TwoPhaseStepper::new(model, numerics()).unwrap();
    // PHI_I = 0.55 (loose, 4.8 cm high) or 0.60 (dense, 4.2 cm high)
    let phi_i: f64 = std::env::var("PHI_I").map_or(0.55, |v| v.parse().unwrap());
    let h_i = if phi_i > 0.575 { 0.042 } else { 0.048 };
    let phi = CellField::from_fn(&grid, |x, y| if x < 0.06 && y < h_i { phi_i } else { 0.0 });
    let (pf, ps) = st.rest_pressures(&phi, 0.0);
    let pf_hyd = pf.clone();
    let mut s = TwoPhaseState::at_rest(&grid, phi, pf, ps);
    let m0 = s.phi.integral(&grid);
    let wall = std::time::Instant::now();
    let mut next = 0.0;
    while s.t < t_end {
        let dt = st.propose_dt(&s, 1e-2, 1e-5);
        let rep = st.advance(&mut s, dt).unwrap();
        if s.t >= next {
            next += std::env::var("EVERY").map_or(t_end / 10.0, |v| v.parse().unwrap());
            // front: the farthest column holding more than one grain of material
            let mut xf = 0.0;
            for i in 0..nx {
                let h: f64 = (0..ny).map(|j| s.phi.at(i, j) * grid.y.w(j)).sum::<f64>() / phi_i;
                if h >= phys.d {
                    xf = grid.x.node(i + 1);
                }
            }
            let ib = grid.x.locate(0.025);
            println!(
                "t {:.4} steps {} dt {:.2e} front {:.4} m  base excess p_f(x=2.5 cm) {:.2} Pa  p_s max {:.1}  phi [{:.3e}, {:.4}]  vmax {:.3e}  picard {} contact {} mass {:.1e}  wall {:.1} s",
                s.t,
                s.step,
                rep.dt,
                xf,
                s.p_f.at(ib, 0) - pf_hyd.at(ib, 0),
                s.p_s.max(),
                s.phi.min(),
                s.phi.max(),
                s.v.x.max_abs().max(s.v.y.max_abs()),
                rep.picard_iters,
                rep.contact_cells,
                (s.phi.integral(&grid) / m0 - 1.0).abs(),
                wall.elapsed().as_secs_f64()
            );
        }
    }
}
