//! The projection: the variable-coefficient Poisson problem of the mixture constraint.
//!
//! With the pressure force `G` and divergence `D = -G^T` of [`crate::operators`] and positive face
//! mobilities `a_d` (`dt / m_d` for one velocity: the face mass `m_d` of the mixture; the
//! drag-eliminated `phi a_s + (1 - phi) a_f` for two velocities), the velocity
//! `u = u* - a G phi` is discretely divergence free when
//!
//! ```text
//!   L phi = G^T u*,      L = G^T diag(a) G      (symmetric positive definite)
//! ```
//!
//! An outlet fixes the level of `phi` (the increment is zero on it). Without an outlet `L` is
//! singular with the constants as null space; the right-hand side is then consistent (sum zero up
//! to round-off, the walls being impermeable) and cell 0 is pinned by adding `L_00` to its
//! diagonal, which selects the solution with `phi_0 = 0` and leaves `L phi = G^T u*` exact.

use crate::linsolve::SpdMatrix;
use crate::operators::FaceGeometry;

#[derive(Clone, Debug)]
pub struct PressureOperator {
    /// per velocity unknown: the places in their columns (a byte each, [`SpdMatrix::offset`]) of
    /// (L,L), (R,R) and (L,R) (stored once for both triangles, in column max(L, R)); a one-sided
    /// unknown has the first only
    slots: Vec<[u8; 3]>,
    pin: Option<u32>,
    pub matrix: SpdMatrix,
}

const NONE: u8 = u8::MAX;

impl PressureOperator {
    pub fn new(geo: &FaceGeometry, ncells: usize, has_outlet: bool) -> Self {
        let pairs = || {
            (0..geo.length.len())
                .flat_map(|d| {
                    let p: [Option<(usize, usize)>; 4] = match (geo.low(d), geo.high(d)) {
                        (Some(l), Some(r)) => {
                            [Some((l, l)), Some((r, r)), Some((l, r)), Some((r, l))]
                        }
                        (Some(c), None) | (None, Some(c)) => [Some((c, c)), None, None, None],
                        (None, None) => [None; 4],
                    };
                    p.into_iter().flatten()
                })
                // every cell gets a diagonal (a cell closed on all sides would otherwise be
                // missing)
                .chain((0..ncells).map(|c| (c, c)))
        };
        let matrix = SpdMatrix::pattern(ncells, pairs);
        let slots = (0..geo.length.len())
            .map(|d| match (geo.low(d), geo.high(d)) {
                // the periodic seam of a domain one cell wide joins a cell to itself: its
                // gradient is zero, it adds nothing (its four entries summed to 0 in full storage)
                (Some(l), Some(r)) if l == r => [NONE; 3],
                // (the upper triangle: one entry off the diagonal, in column max(l, r))
                (Some(l), Some(r)) => [
                    matrix.offset(l, l),
                    matrix.offset(r, r),
                    matrix.offset(l, r),
                ],
                (Some(c), None) | (None, Some(c)) => [matrix.offset(c, c), NONE, NONE],
                (None, None) => [NONE; 3],
            })
            .collect();
        let pin = (!has_outlet).then(|| matrix.slot(0, 0).expect("the diagonal") as u32);
        Self { slots, pin, matrix }
    }

    /// Fill `L = G^T diag(a) G`.
    pub fn assemble(&mut self, geo: &FaceGeometry, a: &[f64]) {
        let (col_ptr, _, vals) = self.matrix.parts_mut();
        vals.iter_mut().for_each(|v| *v = 0.0);
        let at = |c: usize, o: u8| col_ptr[c] as usize + o as usize;
        for (d, s) in self.slots.iter().enumerate() {
            let w = a[d] * geo.length[d] * geo.length[d];
            match (geo.low(d), geo.high(d)) {
                (Some(l), Some(r)) if l == r => {}
                (Some(l), Some(r)) => {
                    vals[at(l, s[0])] += w;
                    vals[at(r, s[1])] += w;
                    vals[at(l.max(r), s[2])] -= w;
                }
                (Some(c), None) | (None, Some(c)) => vals[at(c, s[0])] += w,
                (None, None) => {}
            }
        }
        if let Some(p) = self.pin {
            let d = vals[p as usize];
            vals[p as usize] += if d > 0.0 { d } else { 1.0 };
        }
    }

    /// True when the level of the pressure is fixed by pinning (no outlet).
    pub fn pinned(&self) -> bool {
        self.pin.is_some()
    }
}

/// `G^T u*` (the right-hand side of the projection).
pub fn rhs(geo: &FaceGeometry, u_star: &[f64], ncells: usize) -> Vec<f64> {
    let mut r = geo.div(u_star, ncells);
    r.iter_mut().for_each(|v| *v = -*v);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{Boundaries, Wall};
    use crate::grid::Grid;
    use crate::linsolve::{SolverParams, SpdSolver};
    use crate::operators::FaceDofs;

    #[test]
    fn projection_leaves_a_discretely_divergence_free_field() {
        // (closed and open; walls on both sides, periodic in x, and periodic one cell wide,
        // whose seam joins each cell to itself)
        for (outlet, nx, periodic) in [
            (false, 12, false),
            (true, 12, false),
            (true, 12, true),
            (true, 1, true),
            (false, 1, true),
        ] {
            let mut bc = Boundaries::closed_box();
            if outlet {
                bc.top = Wall::Outlet {
                    pressure: 0.0,
                    load: None,
                };
            }
            if periodic {
                bc.left = Wall::Periodic;
                bc.right = Wall::Periodic;
            }
            let g = Grid::uniform(1.0, 0.5, nx, 7, periodic).unwrap();
            let dofs = FaceDofs::new(&g, &bc);
            let geo = FaceGeometry::new(&g, &bc, &dofs);
            let mut op = PressureOperator::new(&geo, g.ncells(), bc.has_outlet());
            // a density contrast of 1e3 across a diagonal interface
            let a: Vec<f64> = (0..dofs.n())
                .map(|d| if d % 3 == 0 { 1e-3 } else { 1.0 })
                .collect();
            op.assemble(&geo, &a);
            let u_star: Vec<f64> = (0..dofs.n()).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
            let b = rhs(&geo, &u_star, g.ncells());
            let mut phi = vec![0.0; g.ncells()];
            let mut s = SpdSolver::new(
                "p",
                SolverParams {
                    rel_tol: 1e-12,
                    ..Default::default()
                },
            );
            s.solve(&op.matrix, &b, &mut phi).unwrap();
            let mut gp = vec![0.0; dofs.n()];
            geo.grad_increment(&phi, &mut gp);
            let u: Vec<f64> = (0..dofs.n()).map(|d| u_star[d] - a[d] * gp[d]).collect();
            let div = geo.div(&u, g.ncells());
            let m = div.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                m < 1e-10,
                "outlet={outlet}, nx={nx}, periodic={periodic}: max |div| = {m}"
            );
            // L is G^T A G: a constant pressure has no gradient, so L 1 = 0 away from the
            // outlet's row and the pinned cell
            let mut l1 = vec![0.0; g.ncells()];
            op.matrix.apply(&vec![1.0; g.ncells()], &mut l1);
            for j in 0..g.ny() - 1 {
                for i in 0..g.nx() {
                    let c = g.cell(i, j);
                    if c != 0 {
                        assert!(
                            l1[c].abs() < 1e-12,
                            "outlet={outlet}, nx={nx}, periodic={periodic}: (L 1)[{c}] = {}",
                            l1[c]
                        );
                    }
                }
            }
        }
    }
}
