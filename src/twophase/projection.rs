//! The two-field projection: pore pressure and solid pressure corrected together.
//!
//! After the predictor `(v*, u*)` (implicit in the viscous, bulk and drag terms) the corrections of
//! the pore pressure `dp_f` and of the solid pressure `dp_s` move each face by the per-face
//! elimination of the drag. On a face the forces of the increments are
//!
//! ```text
//!   solid: -(phi g_f + g_s),   fluid: -(1 - phi) g_f,      g_f = G dp_f,  g_s = G dp_s
//! ```
//!
//! and with `B = [[M_s + b, -b], [-b, M_f + b]]^-1` (`M = a0 m / dt`, `b` the face drag) the
//! velocity corrections are `(dv, du) = -B C^T (g_f, g_s)` with `C = [[phi, 1 - phi], [1, 0]]`
//! mapping `(v, u)` to the mixture flux `w = phi v + (1 - phi) u` and the solid velocity. So the
//! constrained quantities move by `(dw, dv) = -A (g_f, g_s)`, `A = C B C^T` (symmetric positive
//! definite per face):
//!
//! ```text
//!   det  = M_s M_f + b (M_s + M_f)
//!   A_ww = (phi^2 M_f + (1 - phi)^2 M_s + b) / det,   A_wv = (phi M_f + b) / det,   A_vv = (M_f + b) / det
//! ```
//!
//! The two conditions per cell `c` (area `A_c`; `r` the closure's augmented-Lagrangian weight
//! and `T'` its target rate, [`super::stepper`] step 3, where the predictor's
//! `p_s* = p_s,k - r (D v* / A_c - T')`):
//!
//! ```text
//!   mixture:  D w = 0                                      -> (G^T A G)_w z = G^T w*
//!   closure:  p_s* + dp_s = p_s,k - r (D v / A_c - T')     -> (G^T A G)_v z + A_c dp_s / r = 0
//! ```
//!
//! (the closure's right-hand side is zero: the predictor satisfies the same relation with `v*`;
//! the matrix's closure weight is the caller's `A_c / r`)
//!
//! with `z = (dp_f, dp_s)` interleaved per cell. The matrix `G^T A G + diag(0, A_c / lambda)` is
//! symmetric positive definite (the pore pressure pinned in one cell when no outlet fixes its
//! level). In a packing that cannot compact (`lambda -> inf`) the correction then keeps `D v`
//! unchanged and moves the fluid through the grains (Darcy), which a correction of the pore
//! pressure alone cannot do: it would split the correction between the phases by their masses and
//! drag only, and compact the grains against their bulk stiffness. Outside contact the solid
//! pressure is zero: its increment's row and column keep their diagonal alone (so `dp_s = 0`
//! exactly; until 2026-12-22 a diagonal `1e6` times the cell's coupling held it near zero), which
//! lets the factor leave these unknowns out ([`crate::linsolve::SpdSolver::set_reducible`]).

use crate::linsolve::SpdMatrix;
use crate::operators::FaceGeometry;

/// The four entries of a 2x2 block `(a, b)` of cells: `(2a + fa, 2b + fb)` for `[ff, fs, sf, ss]`
/// (the pore pressure first, `f` = 0, then the solid pressure, `s` = 1).
const BLOCK: [(usize, usize); 4] = [(0, 0), (0, 1), (1, 0), (1, 1)];

/// The slot of a block's entry that the matrix does not store (below its diagonal).
const SKIP: u8 = u8::MAX;

/// The cells `(row, column)` of the blocks (L,L), (R,R), (L,R), (R,L) of a face, the first only
/// where the face has one cell.
fn blocks(low: Option<usize>, high: Option<usize>) -> [Option<(usize, usize)>; 4] {
    match (low, high) {
        (Some(l), Some(r)) => [Some((l, l)), Some((r, r)), Some((l, r)), Some((r, l))],
        (Some(c), None) | (None, Some(c)) => [Some((c, c)), None, None, None],
        (None, None) => [None; 4],
    }
}

/// The two-field projection operator of one grid.
#[derive(Clone, Debug)]
pub struct TwoFieldProjection {
    /// per face and block ([`blocks`]): the places of the block's four entries in their columns
    /// (a byte each, [`SpdMatrix::offset`]: 16 bytes a face where 32-bit slots took 64), `SKIP`
    /// for an entry below the diagonal (the matrix stores the upper triangle: its mirror above
    /// holds the value)
    slots: Vec<[[u8; 4]; 4]>,
    /// per cell: slot of the (s, s) diagonal and of the (f, f) diagonal
    diag_s: Vec<u32>,
    diag_f: Vec<u32>,
    pin: bool,
    pub matrix: SpdMatrix,
}

impl TwoFieldProjection {
    pub fn new(geo: &FaceGeometry, ncells: usize, has_outlet: bool) -> Self {
        let nf = geo.length.len();
        let pairs = || {
            (0..nf)
                .flat_map(|d| blocks(geo.low(d), geo.high(d)).into_iter().flatten())
                .flat_map(|(a, b)| BLOCK.map(|(fa, fb)| (2 * a + fa, 2 * b + fb)))
                .chain((0..ncells).flat_map(|c| [(2 * c, 2 * c), (2 * c + 1, 2 * c + 1)]))
        };
        let matrix = SpdMatrix::pattern(2 * ncells, pairs);
        let slots = (0..nf)
            .map(|d| {
                blocks(geo.low(d), geo.high(d)).map(|blk| match blk {
                    Some((a, b)) => BLOCK.map(|(fa, fb)| {
                        let (r, c) = (2 * a + fa, 2 * b + fb);
                        if r <= c { matrix.offset(r, c) } else { SKIP }
                    }),
                    None => [SKIP; 4],
                })
            })
            .collect();
        let diag = |r: usize| matrix.slot(r, r).expect("the diagonal") as u32;
        let diag_f = (0..ncells).map(|c| diag(2 * c)).collect();
        let diag_s = (0..ncells).map(|c| diag(2 * c + 1)).collect();
        Self {
            slots,
            diag_s,
            diag_f,
            pin: !has_outlet,
            matrix,
        }
    }

    /// Fill `G^T A G + diag(0, A_c / lambda)`; `a[d] = [A_ww, A_wv, A_vv]`, `closure[c] =
    /// Some(A_c / lambda)` in contact cells, `None` where the solid pressure is zero.
    pub fn assemble(&mut self, geo: &FaceGeometry, a: &[[f64; 3]], closure: &[Option<f64>]) {
        self.assemble_with(geo, |d| a[d], closure);
    }

    /// [`Self::assemble`] with the mobilities of each face made by `a` (not stored).
    pub fn assemble_with(
        &mut self,
        geo: &FaceGeometry,
        a: impl Fn(usize) -> [f64; 3],
        closure: &[Option<f64>],
    ) {
        let (col_ptr, row_idx, vals) = self.matrix.parts_mut();
        vals.iter_mut().for_each(|v| *v = 0.0);
        for (d, s) in self.slots.iter().enumerate() {
            let l2 = geo.length[d] * geo.length[d];
            let a = a(d);
            let e = [a[0] * l2, a[1] * l2, a[1] * l2, a[2] * l2];
            let cells = blocks(geo.low(d), geo.high(d));
            for (b, sign) in [(0, 1.0), (1, 1.0), (2, -1.0), (3, -1.0)] {
                let Some((_, cb)) = cells[b] else {
                    continue;
                };
                for k in 0..4 {
                    if s[b][k] != SKIP {
                        let col = 2 * cb + BLOCK[k].1;
                        vals[SpdMatrix::at(col_ptr, col, s[b][k])] += sign * e[k];
                    }
                }
            }
        }
        for (c, cl) in closure.iter().enumerate() {
            let ds = self.diag_s[c] as usize;
            match cl {
                Some(w) => vals[ds] += w,
                // (a cell without faces has no coupling: any positive diagonal holds it)
                None if !(vals[ds] > 0.0) => vals[ds] = 1.0,
                None => {}
            }
        }
        // outside contact the increment of the solid pressure is zero: its row and column keep
        // their diagonal alone (with the zero right-hand side of every closure row, dp_s = 0
        // exactly, and the pore pressure's rows do not see it), so that a factor may leave these
        // unknowns out (linsolve::Core)
        let free = |r: usize| r % 2 == 1 && closure[r / 2].is_none();
        for col in 0..col_ptr.len() - 1 {
            for k in col_ptr[col] as usize..col_ptr[col + 1] as usize {
                let row = row_idx[k] as usize;
                if row != col && (free(row) || free(col)) {
                    vals[k] = 0.0;
                }
            }
        }
        if self.pin {
            let p = self.diag_f[0] as usize;
            let d = vals[p];
            vals[p] += if d > 0.0 { d } else { 1.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{Boundaries, Wall};
    use crate::grid::Grid;
    use crate::linsolve::{SolverParams, SpdSolver};
    use crate::operators::FaceDofs;

    /// After the correction the mixture flux is discretely divergence free and the closure holds
    /// for the increments, `D (v - v*) = -A_c dp_s / lambda`, in the contact cells (the predictor
    /// satisfies it with `p_s*`), `dp_s = 0` exactly elsewhere (also through a factor that
    /// leaves those unknowns out); with an
    /// incompressible packing (`lambda -> inf`) the correction leaves `D v` unchanged.
    #[test]
    fn correction_satisfies_the_constraint_and_the_closure() {
        for outlet in [false, true] {
            let mut bc = Boundaries::closed_box();
            if outlet {
                bc.top = Wall::Outlet {
                    pressure: 0.0,
                    load: None,
                };
            }
            let g = Grid::uniform(1.0, 1.2, 10, 12, false).unwrap();
            let dofs = FaceDofs::new(&g, &bc);
            let geo = FaceGeometry::new(&g, &bc, &dofs);
            let n = dofs.n();
            let nc = g.ncells();
            let mut op = TwoFieldProjection::new(&geo, nc, bc.has_outlet());
            // phi, masses, drag varying over decades
            let phi: Vec<f64> = (0..n)
                .map(|d| 0.05 + 0.55 * ((d * 7) % 11) as f64 / 10.0)
                .collect();
            let (ms, mf): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|d| (2500.0 * phi[d], 1000.0 * (1.0 - phi[d])))
                .unzip();
            let b: Vec<f64> = (0..n).map(|d| 10f64.powi((d % 7) as i32 - 2)).collect();
            let mob: Vec<[f64; 3]> = (0..n)
                .map(|d| {
                    let det = ms[d] * mf[d] + b[d] * (ms[d] + mf[d]);
                    [
                        (phi[d] * phi[d] * mf[d] + (1.0 - phi[d]).powi(2) * ms[d] + b[d]) / det,
                        (phi[d] * mf[d] + b[d]) / det,
                        (mf[d] + b[d]) / det,
                    ]
                })
                .collect();
            // contact in the lower quarter: lambda 1 there, 1e12 in one cell, none above
            let lambda: Vec<Option<f64>> = (0..nc)
                .map(|c| match c {
                    3 => Some(1e12),
                    c if c < nc / 4 => Some(1.0),
                    _ => None,
                })
                .collect();
            let closure: Vec<Option<f64>> = lambda
                .iter()
                .enumerate()
                .map(|(c, l)| l.map(|l| g.area(c % 10, c / 10) / l))
                .collect();
            op.assemble(&geo, &mob, &closure);
            let v: Vec<f64> = (0..n).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
            let u: Vec<f64> = (0..n).map(|k| ((k * 5) % 9) as f64 - 4.0).collect();
            let w: Vec<f64> = (0..n)
                .map(|d| phi[d] * v[d] + (1.0 - phi[d]) * u[d])
                .collect();
            let bw = crate::pressure::rhs(&geo, &w, nc);
            let mut rhs = vec![0.0; 2 * nc];
            for c in 0..nc {
                rhs[2 * c] = bw[c];
            }
            let mut z = vec![0.0; 2 * nc];
            let mut s = SpdSolver::new(
                "p",
                SolverParams {
                    rel_tol: 1e-13,
                    ..Default::default()
                },
            );
            s.solve(&op.matrix, &rhs, &mut z).unwrap();
            // and through the factor of the unknowns that couple (the solid pressures outside
            // contact left out): the same increments
            let mut core = SpdSolver::new(
                "core",
                SolverParams {
                    rel_tol: 1e-13,
                    ..Default::default()
                },
            );
            core.set_reducible((0..2 * nc).map(|i| i % 2 == 1).collect());
            let mut zc = vec![0.0; 2 * nc];
            core.solve(&op.matrix, &rhs, &mut zc).unwrap();
            assert_eq!(core.stats.core_factorisations, 1);
            let zmax = z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (p, q) in z.iter().zip(&zc) {
                assert!((p - q).abs() <= 1e-10 * zmax, "{p} {q}");
            }
            let dpf: Vec<f64> = (0..nc).map(|c| z[2 * c]).collect();
            let dps: Vec<f64> = (0..nc).map(|c| z[2 * c + 1]).collect();
            let (mut gf, mut gs) = (vec![0.0; n], vec![0.0; n]);
            geo.grad_increment(&dpf, &mut gf);
            geo.grad_increment(&dps, &mut gs);
            let w1: Vec<f64> = (0..n)
                .map(|d| w[d] - mob[d][0] * gf[d] - mob[d][1] * gs[d])
                .collect();
            let v1: Vec<f64> = (0..n)
                .map(|d| v[d] - mob[d][1] * gf[d] - mob[d][2] * gs[d])
                .collect();
            let div_w = geo.div(&w1, nc);
            let div_v0 = geo.div(&v, nc);
            let div_v = geo.div(&v1, nc);
            let m = div_w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(m < 1e-9, "outlet={outlet}: max |D w| = {m:.2e}");
            for c in 0..nc {
                match lambda[c] {
                    Some(l) if l < 1e6 => {
                        let r = div_v[c] - div_v0[c] + g.area(c % 10, c / 10) * dps[c] / l;
                        assert!(r.abs() < 1e-8, "closure residual {r:.2e} in cell {c}");
                    }
                    Some(_) => assert!(
                        (div_v[c] - div_v0[c]).abs() < 1e-8,
                        "an incompressible packing compacted"
                    ),
                    None => assert_eq!(dps[c], 0.0, "cell {c} outside contact"),
                }
            }
        }
    }
}
