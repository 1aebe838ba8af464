//! Friction walls: Navier slip and regularised Coulomb friction, by elimination of the slip.
//!
//! On a wall the tangential unknown nearest to it, `u_1`, sits half a cell `h` from it (the
//! x-face velocities of the first row above a bottom wall). A no-slip wall holds the velocity at
//! the wall to 0 and the node's strain row is `D_xy = u_1 / (2 h)` ([`crate::strain`]); its
//! shear stress `tau = eta u_1 / h` (`eta` the node's viscosity). A friction wall lets the
//! velocity at the wall, `u_w`, slip: the half cell carries `tau = eta (u_1 - u_w) / h`, and the
//! wall's law (Bouchut et al. 2016, source 000) gives the same stress from the slip,
//!
//! ```text
//!   Navier:   tau = k u_w,  k = eta / l_s                      (000's k_b u, slip length l_s)
//!   Coulomb:  tau = mu_w p u_w / sqrt(u_w^2 + u_r^2)            (000's -tan(delta) p v/|v|, regularised)
//! ```
//!
//! with `p` the normal stress of the grains on the wall and `u_r` the slip that regularises
//! `v / |v|`. The slip is eliminated node by node: `u_w` is the root in `[0, u_1]` of
//! `tau_law(u_w) = eta (u_1 - u_w) / h` (one for each `u_1`: the left side rises with `u_w`, the
//! right falls), and the node takes the viscosity of the half cell and the wall in series,
//!
//! ```text
//!   eta_w = h tau / u_1              (the secant: the no-slip row's stress is then tau)
//!         = 1 / (1 / eta + 1 / (h k))                  for a linear law k (Navier: eta h / (h + l_s))
//! ```
//!
//! so that the momentum operator keeps its no-slip rows and its symmetric positive pattern, and
//! its dissipation on the node, `eta_w u_1^2 / h` per unit length, is that of the half cell plus
//! the wall's, `tau (u_1 - u_w) + tau u_w`. A Navier wall is linear and exact in one pass; a
//! Coulomb wall's `eta_w` depends on the iterate's `u_1` and `p`, and the Picard passes of a step
//! converge it as they converge the bulk's viscosity. Where `eta = 0` (no grains at the node) or
//! `p <= 0` the wall carries no stress. The true shear rate of the node is the row's value times
//! `1 - u_w / u_1 = eta_w / eta` ([`WallFriction::rate_scale`]), so that a sliding plug does not
//! shear its first cell.
//!
//! The normal stress on a wall is the first cell's normal stress along the wall's normal,
//! `sigma_nn = p - 2 eta D'_nn` (`D'` the deviator of the phase's stress form; the deviatoric
//! part is not small in a packing at rest: 11 of 48 Pa at the base of the immersed layer of
//! validation/wall_friction, where the regularised creep carries normal stresses), on a bottom
//! wall carried down the cell's lower half by the grains' weight (`+ w_n phi h`, `w_n` the
//! weight per volume along the normal); a node between two cells takes their mean.
//! Regularisation: `u_r` is the wall's `slip_reg`, by default `gammadot_reg h` (the bulk's
//! regularisation across the half cell), so the wall creeps below its friction angle as the bulk
//! does below its yield.

use crate::boundary::{Boundaries, Side, Wall};
use crate::field::NodeField;
use crate::grid::Grid;
use crate::operators::{FaceDofs, NO_DOF};

/// The law of one friction node.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law {
    /// `tau = eta u_w / slip_length`
    Navier { slip_length: f64 },
    /// `tau = friction p u_w / sqrt(u_w^2 + slip_reg^2)`
    Coulomb { friction: f64, slip_reg: f64 },
}

/// One node on a friction wall.
#[derive(Clone, Copy, Debug)]
pub struct WallNode {
    /// the node (index of a [`NodeField`])
    pub node: usize,
    /// the tangential unknown next to the wall
    pub dof: usize,
    /// the distance from the wall to that unknown (half the wall cell)
    pub h: f64,
    /// the one or two cells along the wall that share the node
    pub cells: [Option<usize>; 2],
    pub side: Side,
    pub law: Law,
}

/// The friction nodes of one phase's walls.
#[derive(Clone, Debug, Default)]
pub struct WallFriction {
    pub nodes: Vec<WallNode>,
    /// per node: the factor `1 - u_w / u_1` of the last [`Self::apply`] (1 before it)
    scale: Vec<f64>,
    /// per node: the slip velocity `u_w` (signed as `u_1`) and the wall's shear stress of the
    /// last [`Self::apply`]
    pub slip: Vec<f64>,
    pub stress: Vec<f64>,
    /// per node: the tangential velocity next to the wall and the normal stress (Coulomb walls;
    /// 0 on Navier walls) of the last [`Self::apply`]
    pub u1: Vec<f64>,
    pub normal: Vec<f64>,
}

/// The header of `walls.csv`: one row per friction node at every output time.
pub const WALL_COLUMNS: &[&str] = &[
    "t",
    "x",
    "y",
    "u_1",
    "slip",
    "shear_stress",
    "normal_stress",
    "side",
];

impl WallFriction {
    /// The friction nodes of `bc` (none without a Navier or Coulomb wall); `gammadot_reg` sets
    /// the Coulomb walls' default `slip_reg` (times the half cell).
    pub fn new(grid: &Grid, bc: &Boundaries, dofs: &FaceDofs, gammadot_reg: f64) -> Self {
        let mut nodes = Vec::new();
        let (nx, ny) = (grid.nx(), grid.ny());
        let law = |w: Wall, h: f64| match w {
            Wall::Navier { slip_length } => Some(Law::Navier { slip_length }),
            Wall::Coulomb { friction, slip_reg } => Some(Law::Coulomb {
                friction,
                slip_reg: slip_reg.unwrap_or(gammadot_reg * h).max(f64::MIN_POSITIVE),
            }),
            _ => None,
        };
        let periodic = grid.x.periodic();
        for (side, j, jc) in [(Side::Bottom, 0, 0), (Side::Top, ny, ny - 1)] {
            let h = 0.5 * grid.y.w(jc);
            let Some(l) = law(bc.get(side), h) else {
                continue;
            };
            for i in 0..grid.nfx() {
                if !periodic && (i == 0 || i == nx) {
                    continue; // a corner: no unknown
                }
                let dof = dofs.xdof[grid.xface(i, jc)];
                if dof == NO_DOF {
                    continue;
                }
                let cells = [grid.x.cell_below_face(i), grid.x.cell_above_face(i)]
                    .map(|c| c.map(|ic| grid.cell(ic, jc)));
                nodes.push(WallNode {
                    node: grid.node(i, j),
                    dof: dof as usize,
                    h,
                    cells,
                    side,
                    law: l,
                });
            }
        }
        if !periodic {
            for (side, i, ic) in [(Side::Left, 0, 0), (Side::Right, nx, nx - 1)] {
                let h = 0.5 * grid.x.w(ic);
                let Some(l) = law(bc.get(side), h) else {
                    continue;
                };
                for j in 1..ny {
                    let dof = dofs.ydof[grid.yface(ic, j)];
                    if dof == NO_DOF {
                        continue;
                    }
                    nodes.push(WallNode {
                        node: grid.node(i, j),
                        dof: dof as usize,
                        h,
                        cells: [Some(grid.cell(ic, j - 1)), Some(grid.cell(ic, j))],
                        side,
                        law: l,
                    });
                }
            }
        }
        let n = nodes.len();
        Self {
            nodes,
            scale: vec![1.0; n],
            slip: vec![0.0; n],
            stress: vec![0.0; n],
            u1: vec![0.0; n],
            normal: vec![0.0; n],
        }
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// True when some node's viscosity depends on the iterate (a Coulomb wall).
    pub fn nonlinear(&self) -> bool {
        self.nodes
            .iter()
            .any(|n| matches!(n.law, Law::Coulomb { .. }))
    }

    /// The rate factors that the next iterate will use: an output that evaluates the walls at
    /// a state (and so overwrites them) puts them back with [`Self::restore_scale`], so that a
    /// run does not depend on how often it writes.
    pub fn saved_scale(&self) -> Vec<f64> {
        self.scale.clone()
    }
    pub fn restore_scale(&mut self, scale: Vec<f64>) {
        debug_assert_eq!(scale.len(), self.scale.len());
        self.scale = scale;
    }

    /// The factors of the friction nodes' shear rates, for
    /// [`crate::strain::StrainOperator::shear_rate_scaled`].
    pub fn rate_scale(&self) -> Vec<(usize, f64)> {
        self.nodes
            .iter()
            .zip(&self.scale)
            .map(|(n, &s)| (n.node, s))
            .collect()
    }

    /// Replace the viscosity of every friction node of `eta_n` (the half cell's, from the cells)
    /// by the series viscosity of the half cell and the wall, for the tangential unknowns of `x`
    /// (the unknowns of this phase start at `shift`) and the normal stress `p_wall(node)` (only
    /// a Coulomb wall reads it). Records the slip, the stress and the rate factors.
    pub fn apply(
        &mut self,
        x: &[f64],
        shift: usize,
        eta_n: &mut NodeField,
        p_wall: impl Fn(&WallNode) -> f64,
    ) {
        for (k, wn) in self.nodes.iter().enumerate() {
            let eta = eta_n[wn.node];
            let u1 = x[shift + wn.dof];
            let p = match wn.law {
                Law::Coulomb { .. } => p_wall(wn),
                Law::Navier { .. } => 0.0,
            };
            let (eta_w, slip) = series_viscosity(wn.law, eta, wn.h, u1, p);
            eta_n[wn.node] = eta_w;
            self.scale[k] = if eta > 0.0 { eta_w / eta } else { 1.0 };
            self.slip[k] = slip;
            self.stress[k] = eta_w * u1 / wn.h;
            self.u1[k] = u1;
            self.normal[k] = p;
        }
    }

    /// Rows of `walls.csv` ([`WALL_COLUMNS`]) at time `t`: the node's position, the tangential
    /// velocity next to the wall, the slip, the shear stress and the normal stress of the last
    /// [`Self::apply`], and the side.
    pub fn write_rows(
        &self,
        grid: &Grid,
        t: f64,
        csv: &mut crate::writers::csv::CsvSeries,
    ) -> crate::error::Result<()> {
        for (k, wn) in self.nodes.iter().enumerate() {
            let (i, j) = (wn.node % (grid.nfx()), wn.node / grid.nfx());
            let (x, y) = (grid.x.node(i), grid.y.node(j));
            csv.row_text(
                &[
                    t,
                    x,
                    y,
                    self.u1[k],
                    self.slip[k],
                    self.stress[k],
                    self.normal[k],
                ],
                wn.side.key(),
            )?;
        }
        Ok(())
    }

    /// The normal stress of the grains on a wall node (Pa, compressive positive): the mean over
    /// the node's cells of `sigma(cell, side)` (the cell's normal stress along the wall's normal,
    /// `p - 2 eta D'_nn`), on a bottom wall carried down the cell's lower half by the grains'
    /// weight `w_n phi h` where it is positive (`w_n` the weight per volume of the packed grains
    /// along the wall's normal, e.g. `(rho_s - rho_f) g cos(theta)`).
    pub fn normal_stress(
        wn: &WallNode,
        sigma: impl Fn(usize, Side) -> f64,
        phi: &[f64],
        w_n: f64,
    ) -> f64 {
        let (mut s, mut m) = (0.0, 0.0);
        for c in wn.cells.into_iter().flatten() {
            let mut q = sigma(c, wn.side).max(0.0);
            if wn.side == Side::Bottom && q > 0.0 {
                q += w_n.max(0.0) * phi[c] * wn.h;
            }
            s += q;
            m += 1.0;
        }
        if m > 0.0 { s / m } else { 0.0 }
    }
}

/// The normal rate of a cell along a wall's normal: `D_yy` on the bottom and top, `D_xx` on the
/// sides.
#[inline]
pub fn normal_rate(side: Side, dxx: f64, dyy: f64) -> f64 {
    match side {
        Side::Bottom | Side::Top => dyy,
        Side::Left | Side::Right => dxx,
    }
}

/// The series viscosity `eta_w` of a half cell of viscosity `eta` and height `h` and the wall's
/// law, for the tangential velocity `u1` next to the wall and the normal stress `p`; and the
/// slip velocity `u_w` (signed as `u1`). Module doc.
pub fn series_viscosity(law: Law, eta: f64, h: f64, u1: f64, p: f64) -> (f64, f64) {
    if !(eta > 0.0) {
        return (0.0, u1);
    }
    let a = eta / h; // the half cell's stiffness, tau = a (u1 - u_w)
    match law {
        Law::Navier { slip_length } => {
            let eta_w = eta * h / (h + slip_length);
            (eta_w, u1 * slip_length / (h + slip_length))
        }
        Law::Coulomb { friction, slip_reg } => {
            let m = friction * p.max(0.0);
            if !(m > 0.0) {
                return (0.0, u1);
            }
            let r = slip_reg;
            let big_u = u1.abs();
            // the linear limit (u1 -> 0): k0 = m / r
            let k0 = m / r;
            let linear = 1.0 / (1.0 / eta + 1.0 / (h * k0));
            if big_u <= 1e-12 * r {
                return (linear, u1 * a / (a + k0));
            }
            // g(s) = m s / sqrt(s^2 + r^2) - a (U - s) = 0 on [0, U], g increasing: Newton
            // safeguarded by bisection
            let g = |s: f64| m * s / (s * s + r * r).sqrt() - a * (big_u - s);
            let dg = |s: f64| m * r * r / (s * s + r * r).powf(1.5) + a;
            let (mut lo, mut hi) = (0.0, big_u);
            // start from the smaller of the two asymptotes: the linear law's root and the slip
            // at full friction
            let mut s = (big_u * a / (a + k0)).max((big_u - m / a).max(0.0));
            for _ in 0..100 {
                let gs = g(s);
                if gs > 0.0 {
                    hi = s;
                } else {
                    lo = s;
                }
                let mut next = s - gs / dg(s);
                if !(next > lo && next < hi) {
                    next = 0.5 * (lo + hi);
                }
                if (next - s).abs() <= 1e-15 * big_u.max(r) {
                    s = next;
                    break;
                }
                s = next;
            }
            let tau = a * (big_u - s);
            (h * tau / big_u, s * u1.signum())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn navier_is_the_slip_length_profile() {
        // linear shear with slip length l: u(y) = s (1 + y / l), tau = eta s / l
        let (eta, h, l) = (2.0, 0.1, 0.3);
        let s = 0.7;
        let u1 = s * (1.0 + h / l);
        let (eta_w, slip) = series_viscosity(Law::Navier { slip_length: l }, eta, h, u1, 0.0);
        assert!((slip - s).abs() < 1e-14);
        assert!((eta_w * u1 / h - eta * s / l).abs() < 1e-13);
        // no slip length: no slip
        let (eta_w, slip) = series_viscosity(Law::Navier { slip_length: 0.0 }, eta, h, u1, 0.0);
        assert_eq!((eta_w, slip), (eta, 0.0));
    }

    #[test]
    fn coulomb_slides_at_its_friction_and_sticks_below_it() {
        let (eta, h, mu, p, r) = (5.0, 0.05, 0.3, 10.0, 1e-8);
        let law = Law::Coulomb {
            friction: mu,
            slip_reg: r,
        };
        for u1 in [1e-3, 0.02, 1.0, -0.4] {
            let (eta_w, slip) = series_viscosity(law, eta, h, u1, p);
            let tau = eta_w * u1 / h;
            // stress: the law of the slip, and the half cell's rate
            let law_tau = mu * p * slip / (slip * slip + r * r).sqrt();
            assert!(
                (tau - law_tau).abs() < 1e-10 * mu * p,
                "u1 {u1}: {tau} {law_tau}"
            );
            assert!((tau - eta * (u1 - slip) / h).abs() < 1e-10 * mu * p);
            // the half cell cannot carry more than mu p: the wall slides when eta u1 / h > mu p
            if eta * u1.abs() / h > mu * p {
                assert!((tau.abs() - mu * p).abs() < 1e-6 * mu * p);
                assert!((slip - (u1 - u1.signum() * mu * p * h / eta)).abs() < 1e-9);
            }
        }
        // below the friction the slip is the regularisation's creep: tau = a (u1 - s) < mu p
        let u1 = 0.5 * mu * p * h / eta;
        let (_, slip) = series_viscosity(law, eta, h, u1, p);
        assert!(slip.abs() < 2.0 * r, "creep {slip}");
        // no grains, no pressure: no stress
        assert_eq!(series_viscosity(law, 0.0, h, 1.0, p).0, 0.0);
        assert_eq!(series_viscosity(law, eta, h, 1.0, 0.0).0, 0.0);
        // at rest: the linear limit, continuous with a small velocity
        let (e0, _) = series_viscosity(law, eta, h, 0.0, p);
        let (e1, _) = series_viscosity(law, eta, h, 1e-14, p);
        assert!((e0 - e1).abs() < 1e-6 * e0, "{e0} {e1}");
    }
}
