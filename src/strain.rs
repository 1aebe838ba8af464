//! The discrete strain rate `D = (grad u + grad u^T)/2` on the MAC grid, with the walls built in.
//!
//! Normal rates live at cell centres, the shear rate at nodes:
//!
//! ```text
//!   D_xx(i,j) = (u(i+1,j) - u(i,j)) / dx_i            D_yy(i,j) = (v(i,j+1) - v(i,j)) / dy_j
//!   D_xy(i,j) = ( (u(i,j) - u(i,j-1)) / dyc_j + (v(i,j) - v(i-1,j)) / dxc_i ) / 2      at node (i,j)
//! ```
//!
//! with `dxc_i`, `dyc_j` the distances between the centres on either side of the node. On a
//! no-slip wall the tangential velocity is the wall's and the one-sided difference spans half a
//! cell (`(u(i,0) - U_wall) / (dy_0/2)`); on a free-slip wall or an outlet the shear rate is zero
//! (no row); a node where two walls meet carries no unknown and has no row. On a friction wall
//! (Navier, Coulomb) the node takes the no-slip row of a wall at rest, `u(i,0) / (dy_0/2)`: the
//! rate across the half cell if the grains did not slip; [`crate::wall_friction`] eliminates the
//! slip `u_w` into the node's viscosity, and the true rate, `(u(i,0) - u_w) / (dy_0/2)`, is the
//! row's value times the node's scale `1 - u_w / u(i,0)` ([`StrainOperator::shear_rate_scaled`]).
//!
//! Every rate is a *row*: a short linear combination of velocity unknowns plus a constant (from a
//! moving wall). The momentum operator is built from these rows as `sum_k w_k r_k r_k^T`
//! ([`crate::momentum`]), and the shear rate that feeds the rheology is evaluated from the same
//! rows, so the boundary treatment exists in one place only.

use crate::boundary::{Boundaries, Wall};
use crate::field::{CellField, NodeField};
use crate::grid::Grid;
use crate::operators::{FaceDofs, NO_DOF};

/// A strain-rate row: `sum_k coef_k x[dof_k] + constant`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    pub dofs: [u32; 4],
    pub coefs: [f64; 4],
    pub len: u8,
    pub constant: f64,
}

impl Row {
    fn push(&mut self, dof: u32, coef: f64, known: f64) {
        if dof == NO_DOF {
            self.constant += coef * known;
        } else {
            // merge duplicates (a one-cell periodic axis maps both faces to one unknown)
            for k in 0..self.len as usize {
                if self.dofs[k] == dof {
                    self.coefs[k] += coef;
                    return;
                }
            }
            self.dofs[self.len as usize] = dof;
            self.coefs[self.len as usize] = coef;
            self.len += 1;
        }
    }
    /// Value of the row for the unknowns `x`.
    #[inline]
    pub fn eval(&self, x: &[f64]) -> f64 {
        let mut s = self.constant;
        for k in 0..self.len as usize {
            s += self.coefs[k] * x[self.dofs[k] as usize];
        }
        s
    }
    /// `a * self + b * other` (for the deviatoric combinations).
    pub fn combine(a: f64, r: &Row, b: f64, s: &Row) -> Row {
        let mut out = Row::default();
        for k in 0..r.len as usize {
            out.push(r.dofs[k], a * r.coefs[k], 0.0);
        }
        for k in 0..s.len as usize {
            out.push(s.dofs[k], b * s.coefs[k], 0.0);
        }
        out.constant = a * r.constant + b * s.constant;
        out.dofs[out.len as usize..]
            .iter_mut()
            .for_each(|d| *d = NO_DOF);
        out
    }
    /// The row with every unknown index moved by `shift` (the unknowns of a second phase).
    pub fn shifted(&self, shift: u32) -> Row {
        let mut r = *self;
        for k in 0..r.len as usize {
            r.dofs[k] += shift;
        }
        r
    }
    /// `x_a - x_b`.
    pub fn pair(a: u32, b: u32) -> Row {
        Row {
            dofs: [a, b, NO_DOF, NO_DOF],
            coefs: [1.0, -1.0, 0.0, 0.0],
            len: 2,
            constant: 0.0,
        }
    }
    /// `x_a`.
    pub fn single(a: u32) -> Row {
        Row {
            dofs: [a, NO_DOF, NO_DOF, NO_DOF],
            coefs: [1.0, 0.0, 0.0, 0.0],
            len: 1,
            constant: 0.0,
        }
    }
    pub fn entries(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len as usize).map(move |k| (self.dofs[k] as usize, self.coefs[k]))
    }
}

/// A row stored without its length: absent entries carry `NO_DOF` (a normal rate has at most two
/// entries and no constant: 24 bytes where a [`Row`] takes 64; at 94,080 cells the two normal
/// rows of every cell took 12 MB).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Packed<const N: usize> {
    dofs: [u32; N],
    coefs: [f64; N],
}

impl<const N: usize> Packed<N> {
    /// `r` packed (its constant is dropped: the caller keeps it if it has one).
    fn pack(r: &Row) -> Self {
        assert!(
            r.len as usize <= N,
            "a row of {} entries packed into {N}",
            r.len
        );
        let mut p = Self {
            dofs: [NO_DOF; N],
            coefs: [0.0; N],
        };
        let n = r.len as usize;
        p.dofs[..n].copy_from_slice(&r.dofs[..n]);
        p.coefs[..n].copy_from_slice(&r.coefs[..n]);
        p
    }
    #[inline]
    fn unpack(&self, constant: f64) -> Row {
        let mut r = Row {
            constant,
            dofs: [NO_DOF; 4],
            ..Row::default()
        };
        for k in 0..N {
            if self.dofs[k] != NO_DOF {
                r.dofs[r.len as usize] = self.dofs[k];
                r.coefs[r.len as usize] = self.coefs[k];
                r.len += 1;
            }
        }
        r
    }
}

/// A shear row and its wall constant (56 bytes where an `Option<Row>` takes 72); no entries and
/// a zero constant where the rate is zero by the boundary condition.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Shear {
    row: Packed<4>,
    constant: f64,
}

/// The strain-rate rows of a grid with its boundaries.
#[derive(Clone, Debug)]
pub struct StrainOperator {
    /// D_xx per cell
    dxx: Vec<Packed<2>>,
    /// D_yy per cell
    dyy: Vec<Packed<2>>,
    /// D_xy per node
    dxy: Vec<Shear>,
    /// the nodes on a friction wall (Navier, Coulomb), whose rows are those of a wall at rest
    pub friction: Vec<bool>,
}

impl StrainOperator {
    pub fn new(grid: &Grid, bc: &Boundaries, dofs: &FaceDofs) -> Self {
        let (nx, ny) = (grid.nx(), grid.ny());
        let mut dxx = Vec::with_capacity(grid.ncells());
        let mut dyy = Vec::with_capacity(grid.ncells());
        for j in 0..ny {
            for i in 0..nx {
                let mut r = Row::default();
                let h = grid.x.w(i);
                r.push(dofs.xdof[grid.xface(i + 1, j)], 1.0 / h, 0.0);
                r.push(dofs.xdof[grid.xface(i, j)], -1.0 / h, 0.0);
                dxx.push(Packed::pack(&r));
                let mut r = Row::default();
                let h = grid.y.w(j);
                r.push(dofs.ydof[grid.yface(i, j + 1)], 1.0 / h, 0.0);
                r.push(dofs.ydof[grid.yface(i, j)], -1.0 / h, 0.0);
                dyy.push(Packed::pack(&r));
            }
        }
        let none = Shear {
            row: Packed::pack(&Row::default()),
            constant: 0.0,
        };
        let mut dxy = vec![none; grid.n_nodes()];
        let mut friction = vec![false; grid.n_nodes()];
        let tangential = |w: Wall| w.tangential_velocity();
        for j in 0..=ny {
            for i in 0..grid.nfx() {
                let on_left = !grid.x.periodic() && i == 0;
                let on_right = !grid.x.periodic() && i == nx;
                let on_bottom = j == 0;
                let on_top = j == ny;
                let x_edge = on_left || on_right;
                let y_edge = on_bottom || on_top;
                if x_edge && y_edge {
                    continue;
                }
                let mut r = Row::default();
                if y_edge {
                    // a node on the bottom or top boundary: du/dy one-sided to the wall velocity
                    let wall = if on_bottom { bc.bottom } else { bc.top };
                    let Some(uw) = tangential(wall) else { continue };
                    friction[grid.node(i, j)] = wall.is_friction();
                    let (jc, sign) = if on_bottom { (0, 1.0) } else { (ny - 1, -1.0) };
                    let h = 0.5 * grid.y.w(jc);
                    // du/dy = sign * (u_inner - U_wall) / h
                    r.push(dofs.xdof[grid.xface(i, jc)], 0.5 * sign / h, 0.0);
                    r.push(NO_DOF, -0.5 * sign / h, uw);
                    // dv/dx along an impermeable wall is zero
                } else if x_edge {
                    let wall = if on_left { bc.left } else { bc.right };
                    let Some(vw) = tangential(wall) else { continue };
                    friction[grid.node(i, j)] = wall.is_friction();
                    let (ic, sign) = if on_left { (0, 1.0) } else { (nx - 1, -1.0) };
                    let h = 0.5 * grid.x.w(ic);
                    r.push(dofs.ydof[grid.yface(ic, j)], 0.5 * sign / h, 0.0);
                    r.push(NO_DOF, -0.5 * sign / h, vw);
                } else {
                    let hy = grid.y.dc(j);
                    r.push(dofs.xdof[grid.xface(i, j)], 0.5 / hy, 0.0);
                    r.push(dofs.xdof[grid.xface(i, j - 1)], -0.5 / hy, 0.0);
                    let hx = grid.x.dc(i);
                    let il = grid.x.cell_below_face(i).expect("interior node");
                    let ir = grid.x.cell_above_face(i).expect("interior node");
                    r.push(dofs.ydof[grid.yface(ir, j)], 0.5 / hx, 0.0);
                    r.push(dofs.ydof[grid.yface(il, j)], -0.5 / hx, 0.0);
                }
                if r.len == 0 && r.constant == 0.0 {
                    continue;
                }
                dxy[grid.node(i, j)] = Shear {
                    row: Packed::pack(&r),
                    constant: r.constant,
                };
            }
        }
        Self {
            dxx,
            dyy,
            dxy,
            friction,
        }
    }

    /// The row of `D_xx` of cell `c`.
    #[inline]
    pub fn dxx(&self, c: usize) -> Row {
        self.dxx[c].unpack(0.0)
    }
    /// The row of `D_yy` of cell `c`.
    #[inline]
    pub fn dyy(&self, c: usize) -> Row {
        self.dyy[c].unpack(0.0)
    }
    /// The row of `D_xy` of node `n`, `None` where the rate is zero by the boundary condition.
    #[inline]
    pub fn dxy(&self, n: usize) -> Option<Row> {
        let s = &self.dxy[n];
        (s.row.dofs.iter().any(|&d| d != NO_DOF) || s.constant != 0.0)
            .then(|| s.row.unpack(s.constant))
    }
    /// The number of nodes with a shear row.
    pub fn n_shear_rows(&self) -> usize {
        (0..self.dxy.len())
            .filter(|&n| self.dxy(n).is_some())
            .count()
    }

    /// The rates for the unknowns `x`: (D_xx, D_yy) at cells, D_xy at nodes.
    pub fn rates(&self, grid: &Grid, x: &[f64]) -> (CellField, CellField, NodeField) {
        let dxx = CellField::from_vec(
            grid,
            (0..self.dxx.len()).map(|c| self.dxx(c).eval(x)).collect(),
        );
        let dyy = CellField::from_vec(
            grid,
            (0..self.dyy.len()).map(|c| self.dyy(c).eval(x)).collect(),
        );
        let dxy = NodeField::from_vec(
            grid,
            (0..self.dxy.len())
                .map(|n| self.dxy(n).map_or(0.0, |r| r.eval(x)))
                .collect(),
        );
        (dxx, dyy, dxy)
    }

    /// The shear rate `gammadot = sqrt(2 D':D')` at cell centres, `D'` the deviator in plane strain
    /// (out-of-plane rate zero), with `D_xy^2` the mean of the cell's four corners.
    /// Simple shear `u = g y` gives `gammadot = g`.
    pub fn shear_rate(&self, grid: &Grid, x: &[f64]) -> CellField {
        self.shear_rate_scaled(grid, x, &[])
    }

    /// [`Self::shear_rate`] with the rates of some nodes multiplied by a factor, `(node, factor)`:
    /// the friction walls' `1 - u_w / u` ([`crate::wall_friction::WallFriction::rate_scale`]).
    pub fn shear_rate_scaled(&self, grid: &Grid, x: &[f64], scale: &[(usize, f64)]) -> CellField {
        let (dxx, dyy, mut dxy) = self.rates(grid, x);
        for &(n, f) in scale {
            dxy[n] *= f;
        }
        let mut sq = NodeField::zeros(grid);
        for k in 0..sq.len() {
            sq[k] = dxy[k] * dxy[k];
        }
        let dxy2 = crate::operators::interp_n2c(grid, &sq);
        let mut out = CellField::zeros(grid);
        for c in 0..out.len() {
            let (a, b) = (dxx[c], dyy[c]);
            let t = (a + b) / 3.0;
            let dd = (a - t).powi(2) + (b - t).powi(2) + t * t + 2.0 * dxy2[c];
            out[c] = (2.0 * dd).sqrt();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FaceVelocity;
    use crate::field::{XFaceField, YFaceField};

    #[test]
    fn simple_shear_gives_its_rate_inside_and_at_a_no_slip_wall() {
        let g = Grid::uniform(1.0, 1.0, 6, 5, true).unwrap();
        let bc = Boundaries {
            left: Wall::Periodic,
            right: Wall::Periodic,
            bottom: Wall::NoSlip { velocity: 0.0 },
            top: Wall::NoSlip { velocity: 2.0 },
        };
        let dofs = FaceDofs::new(&g, &bc);
        let s = StrainOperator::new(&g, &bc, &dofs);
        let u = FaceVelocity {
            x: XFaceField::from_fn(&g, |_, y| 2.0 * y),
            y: YFaceField::zeros(&g),
        };
        let x = dofs.gather(&g, &u);
        let gd = s.shear_rate(&g, &x);
        for c in 0..gd.len() {
            assert!((gd[c] - 2.0).abs() < 1e-12, "cell {c}: {}", gd[c]);
        }
    }

    #[test]
    fn linear_fields_have_exact_rates_on_a_stretched_grid() {
        let xa =
            crate::grid::Axis::from_nodes(vec![0.0, 0.1, 0.25, 0.45, 0.7, 1.0], false).unwrap();
        let ya = crate::grid::Axis::from_nodes(vec![0.0, 0.2, 0.3, 0.5, 0.9], false).unwrap();
        let g = Grid::new(xa, ya).unwrap();
        let mut bc = Boundaries::closed_box();
        bc.top = Wall::Outlet {
            pressure: 0.0,
            load: None,
        };
        let dofs = FaceDofs::new(&g, &bc);
        let s = StrainOperator::new(&g, &bc, &dofs);
        // u = 0.3 x y-ish fields vanish on walls only approximately; test interior rates
        let u = FaceVelocity {
            x: XFaceField::from_fn(&g, |x, y| 1.5 * x + 0.5 * y),
            y: YFaceField::from_fn(&g, |x, y| -1.5 * y + 0.25 * x),
        };
        let x = dofs.gather(&g, &u);
        let (dxx, dyy, dxy) = s.rates(&g, &x);
        for j in 0..g.ny() {
            for i in 1..g.nx() - 1 {
                assert!((dxx.at(i, j) - 1.5).abs() < 1e-12);
            }
        }
        for j in 1..g.ny() - 1 {
            for i in 0..g.nx() {
                assert!((dyy.at(i, j) + 1.5).abs() < 1e-12);
            }
        }
        for j in 1..g.ny() {
            for i in 1..g.nx() {
                assert!(
                    (dxy.at(i, j) - 0.375).abs() < 1e-12,
                    "{i},{j}: {}",
                    dxy.at(i, j)
                );
            }
        }
    }
}
