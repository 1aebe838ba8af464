//! Stencils on the MAC grid, named by where their result lives (`_c`: cells, `_xf`/`_yf`: faces,
//! `_n`: nodes); see the staggering diagram in [`crate::grid`].
//!
//! The velocity unknowns are the face values that are not fixed by a wall: [`FaceDofs`] numbers
//! them (interior faces, periodic faces, and the normal faces of an outlet). With `A_d` the length
//! of face `d` and `m_d` the mass of its control volume, the discrete pressure force and divergence
//! are an adjoint pair:
//!
//! ```text
//!   (G p)_d = A_d (p_R - p_L)                  pressure force on face d, per unit -dt/m_d
//!   (D u)_c = sum_{d in faces(c)} A_d u_d n_d  net outflow of cell c;   D = -G^T
//! ```
//!
//! so the projection operator `G^T diag(a) G` is symmetric positive (semi-)definite for any
//! positive face coefficients `a` (dt/m_d for one velocity; the drag-eliminated mobilities for two).
//! At an outlet the boundary value of p enters G as a known value.

use crate::boundary::{Boundaries, Wall};
use crate::field::{CellField, FaceVelocity, NodeField, XFaceField, YFaceField};
use crate::grid::Grid;

/// Sentinel of a face that is not an unknown (a wall).
pub const NO_DOF: u32 = u32::MAX;

/// Which face a velocity unknown lives on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DofFace {
    X { i: usize, j: usize },
    Y { i: usize, j: usize },
}

/// Numbering of the velocity unknowns: the x-face unknowns first, then the y-face ones, each in
/// row-major order of their faces.
#[derive(Clone, Debug, PartialEq)]
pub struct FaceDofs {
    pub xdof: Vec<u32>,
    pub ydof: Vec<u32>,
    /// the face indices `(i, j)` of each unknown (8 bytes, not the 24 of a [`DofFace`])
    ij: Vec<[u32; 2]>,
    /// the number of x-face unknowns
    n_x: usize,
}

/// The centres of the cells of an `nx`-wide grid in cell units, each repeated `per_cell` times
/// (the unknowns of a cell numbered together): the nested-dissection ordering's input.
pub fn cell_positions(nx: usize, ncells: usize, per_cell: usize) -> Vec<[f64; 2]> {
    (0..ncells * per_cell)
        .map(|k| {
            let c = k / per_cell;
            [(c % nx) as f64 + 0.5, (c / nx) as f64 + 0.5]
        })
        .collect()
}

impl FaceDofs {
    /// The near-null space of a viscous operator on these unknowns for the multigrid
    /// ([`crate::amg::NearNull::velocity`]), for `phases` copies of them numbered one after the
    /// other (the grains' then the fluid's velocities): each unknown belongs to the node of its
    /// cell and phase (a face on the high boundary to the last cell), phases coarsened apart.
    pub fn near_null(&self, grid: &Grid, phases: usize) -> crate::amg::NearNull {
        let (nx, ny) = (grid.nx(), grid.ny());
        let nc = (nx * ny) as u32;
        let mut cell = Vec::with_capacity(phases * self.n());
        let mut pos = Vec::with_capacity(phases * self.n());
        let mut comp = Vec::with_capacity(phases * self.n());
        for ph in 0..phases as u32 {
            for f in self.faces() {
                let (c, p, k) = match f {
                    DofFace::X { i, j } => {
                        (j * nx + i.min(nx - 1), [grid.x.node(i), grid.y.c(j)], 0)
                    }
                    DofFace::Y { i, j } => {
                        (j.min(ny - 1) * nx + i, [grid.x.c(i), grid.y.node(j)], 1)
                    }
                };
                cell.push(c as u32 + ph * nc);
                pos.push(p);
                comp.push(k);
            }
        }
        let labels = (0..phases as u8)
            .flat_map(|ph| std::iter::repeat_n(ph, nc as usize))
            .collect();
        crate::amg::NearNull::velocity(cell, labels, &pos, &comp)
    }

    pub fn new(grid: &Grid, bc: &Boundaries) -> Self {
        let (nx, ny, nfx) = (grid.nx(), grid.ny(), grid.nfx());
        let mut xdof = vec![NO_DOF; grid.n_xfaces()];
        let mut ydof = vec![NO_DOF; grid.n_yfaces()];
        let mut ij = Vec::new();
        for j in 0..ny {
            for i in 0..nfx {
                let unknown = if grid.x.periodic() {
                    true
                } else if i == 0 {
                    bc.left.is_outlet()
                } else if i == nx {
                    bc.right.is_outlet()
                } else {
                    true
                };
                if unknown {
                    xdof[grid.xface(i, j)] = ij.len() as u32;
                    ij.push([i as u32, j as u32]);
                }
            }
        }
        let n_x = ij.len();
        for j in 0..=ny {
            for i in 0..nx {
                let unknown = if j == 0 {
                    bc.bottom.is_outlet()
                } else if j == ny {
                    bc.top.is_outlet()
                } else {
                    true
                };
                if unknown {
                    ydof[grid.yface(i, j)] = ij.len() as u32;
                    ij.push([i as u32, j as u32]);
                }
            }
        }
        Self {
            xdof,
            ydof,
            ij,
            n_x,
        }
    }
    #[inline]
    pub fn n(&self) -> usize {
        self.ij.len()
    }
    /// The number of x-face unknowns (numbered `0..n_x()`).
    #[inline]
    pub fn n_x(&self) -> usize {
        self.n_x
    }
    /// The face of unknown `d`.
    #[inline]
    pub fn face(&self, d: usize) -> DofFace {
        let [i, j] = self.ij[d];
        let (i, j) = (i as usize, j as usize);
        if d < self.n_x {
            DofFace::X { i, j }
        } else {
            DofFace::Y { i, j }
        }
    }
    /// The faces of the unknowns, in their order.
    pub fn faces(&self) -> impl ExactSizeIterator<Item = DofFace> + '_ {
        (0..self.n()).map(|d| self.face(d))
    }
    /// The positions of the unknowns in cell units (face `i` of column `i`, mid-height of row
    /// `j` for an x-face), once per phase: the geometric nested-dissection ordering's input.
    pub fn positions(&self, phases: usize) -> Vec<[f64; 2]> {
        let one = self.faces().map(|f| match f {
            DofFace::X { i, j } => [i as f64, j as f64 + 0.5],
            DofFace::Y { i, j } => [i as f64 + 0.5, j as f64],
        });
        let one: Vec<[f64; 2]> = one.collect();
        one.repeat(phases)
    }
    /// Gather the unknowns from a face velocity.
    pub fn gather(&self, grid: &Grid, u: &FaceVelocity) -> Vec<f64> {
        self.faces()
            .map(|f| match f {
                DofFace::X { i, j } => u.x[grid.xface(i, j)],
                DofFace::Y { i, j } => u.y[grid.yface(i, j)],
            })
            .collect()
    }
    /// Unknown `d` of a face velocity (entry `d` of [`Self::gather`]).
    #[inline]
    pub fn value(&self, grid: &Grid, u: &FaceVelocity, d: usize) -> f64 {
        match self.face(d) {
            DofFace::X { i, j } => u.x[grid.xface(i, j)],
            DofFace::Y { i, j } => u.y[grid.yface(i, j)],
        }
    }
    /// Scatter unknowns into a face velocity (walls keep their values).
    pub fn scatter(&self, grid: &Grid, vals: &[f64], u: &mut FaceVelocity) {
        for (d, f) in self.faces().enumerate() {
            match f {
                DofFace::X { i, j } => u.x[grid.xface(i, j)] = vals[d],
                DofFace::Y { i, j } => u.y[grid.yface(i, j)] = vals[d],
            }
        }
    }
    /// Gather two face fields into the unknown ordering.
    pub fn gather_fields(&self, grid: &Grid, x: &XFaceField, y: &YFaceField) -> Vec<f64> {
        self.faces()
            .map(|f| match f {
                DofFace::X { i, j } => x[grid.xface(i, j)],
                DofFace::Y { i, j } => y[grid.yface(i, j)],
            })
            .collect()
    }
}

/// Geometry of each velocity unknown: its face length `A_d`, its control area `V_d`, and the cells on
/// its low (`L`) and high (`R`) sides (`None` beyond an outlet). 25 bytes an unknown (the cells as
/// `u32`, the boundary side as a byte) where `Option<usize>` cells and per-unknown outlet values
/// took 64.
#[derive(Clone, Debug)]
pub struct FaceGeometry {
    pub length: Vec<f64>,
    pub volume: Vec<f64>,
    low: Vec<u32>,
    high: Vec<u32>,
    /// the boundary beyond the unknown: 0 inside, else 1 + the index into `outlets`
    side: Vec<u8>,
    /// per side (left, right, bottom, top): the outlet pressure beyond it (0 if it is no outlet)
    /// and the solid pressure, the outlet's load on the grains (else 0)
    outlets: [[f64; 2]; 4],
}

const NO_CELL: u32 = u32::MAX;

impl FaceGeometry {
    pub fn new(grid: &Grid, bc: &Boundaries, dofs: &FaceDofs) -> Self {
        let n = dofs.n();
        assert!(
            u32::try_from(grid.ncells()).is_ok_and(|c| c < NO_CELL),
            "fewer than 2^32 - 1 cells"
        );
        let outlet = |w: Wall| {
            let p = match w {
                Wall::Outlet { pressure, .. } => pressure,
                _ => 0.0,
            };
            [p, w.load().unwrap_or(0.0)]
        };
        let mut g = Self {
            length: vec![0.0; n],
            volume: vec![0.0; n],
            low: vec![NO_CELL; n],
            high: vec![NO_CELL; n],
            side: vec![0; n],
            outlets: [
                outlet(bc.left),
                outlet(bc.right),
                outlet(bc.bottom),
                outlet(bc.top),
            ],
        };
        let cell = |c: Option<usize>| c.map_or(NO_CELL, |c| c as u32);
        for (d, f) in dofs.faces().enumerate() {
            match f {
                DofFace::X { i, j } => {
                    g.length[d] = grid.y.w(j);
                    g.volume[d] = grid.xface_area(i, j);
                    g.low[d] = cell(grid.x.cell_below_face(i).map(|ic| grid.cell(ic, j)));
                    g.high[d] = cell(grid.x.cell_above_face(i).map(|ic| grid.cell(ic, j)));
                    if g.low[d] == NO_CELL {
                        g.side[d] = 1;
                    }
                    if g.high[d] == NO_CELL {
                        g.side[d] = 2;
                    }
                }
                DofFace::Y { i, j } => {
                    g.length[d] = grid.x.w(i);
                    g.volume[d] = grid.yface_area(i, j);
                    g.low[d] = cell((j > 0).then(|| grid.cell(i, j - 1)));
                    g.high[d] = cell((j < grid.ny()).then(|| grid.cell(i, j)));
                    if j == 0 {
                        g.side[d] = 3;
                    }
                    if j == grid.ny() {
                        g.side[d] = 4;
                    }
                }
            }
        }
        g
    }

    /// The cell on the low side of unknown `d` (`None` beyond a boundary).
    #[inline]
    pub fn low(&self, d: usize) -> Option<usize> {
        let c = self.low[d];
        (c != NO_CELL).then_some(c as usize)
    }
    /// The cell on the high side of unknown `d` (`None` beyond a boundary).
    #[inline]
    pub fn high(&self, d: usize) -> Option<usize> {
        let c = self.high[d];
        (c != NO_CELL).then_some(c as usize)
    }
    /// The outlet pressure beyond a boundary unknown (0 inside or beyond a wall).
    #[inline]
    pub fn outlet_pressure(&self, d: usize) -> f64 {
        match self.side[d] {
            0 => 0.0,
            s => self.outlets[s as usize - 1][0],
        }
    }
    /// The solid pressure beyond a boundary unknown: the outlet's load on the grains, else 0.
    #[inline]
    pub fn outlet_load(&self, d: usize) -> f64 {
        match self.side[d] {
            0 => 0.0,
            s => self.outlets[s as usize - 1][1],
        }
    }

    /// `(G p)_d = A_d (p_R - p_L)` with the outlet pressure beyond a boundary unknown.
    pub fn grad_p(&self, p: &CellField, out: &mut [f64]) {
        for d in 0..self.length.len() {
            let pl = self.low(d).map_or(self.outlet_pressure(d), |c| p[c]);
            let pr = self.high(d).map_or(self.outlet_pressure(d), |c| p[c]);
            out[d] = self.length[d] * (pr - pl);
        }
    }
    /// `(G p)_d` of a solid pressure: the outlet's load beyond a boundary unknown (0 without one:
    /// a free surface of the grains).
    pub fn grad_solid(&self, p: &[f64], out: &mut [f64]) {
        for d in 0..self.length.len() {
            let pl = self.low(d).map_or(self.outlet_load(d), |c| p[c]);
            let pr = self.high(d).map_or(self.outlet_load(d), |c| p[c]);
            out[d] = self.length[d] * (pr - pl);
        }
    }
    /// `(G phi)_d` for an increment (zero beyond an outlet).
    pub fn grad_increment(&self, phi: &[f64], out: &mut [f64]) {
        for d in 0..self.length.len() {
            let pl = self.low(d).map_or(0.0, |c| phi[c]);
            let pr = self.high(d).map_or(0.0, |c| phi[c]);
            out[d] = self.length[d] * (pr - pl);
        }
    }
    /// `-(G^T u)_c = (D u)_c`: net outflow of each cell (area per unit time).
    pub fn div(&self, u: &[f64], ncells: usize) -> Vec<f64> {
        let mut out = vec![0.0; ncells];
        for d in 0..self.length.len() {
            let f = self.length[d] * u[d];
            if let Some(c) = self.low(d) {
                out[c] += f;
            }
            if let Some(c) = self.high(d) {
                out[c] -= f;
            }
        }
        out
    }
    /// Mass of each control volume for a cell density field: the two half cells on either side,
    /// `m_d = rho_L V_L/2 + rho_R V_R/2` (one half cell at an outlet).
    pub fn masses(&self, grid: &Grid, rho: &CellField) -> Vec<f64> {
        (0..self.length.len())
            .map(|d| {
                let mut m = 0.0;
                let mut v = 0.0;
                for c in [self.low(d), self.high(d)].into_iter().flatten() {
                    let (i, j) = (c % grid.nx(), c / grid.nx());
                    m += rho[c] * 0.5 * grid.area(i, j);
                    v += 0.5 * grid.area(i, j);
                }
                // the control area of a periodic or interior face is the two half cells
                m * self.volume[d] / v
            })
            .collect()
    }
}

/// Net outflow per unit area of every cell, `div u` at cell centres (walls included).
pub fn div_c(grid: &Grid, u: &FaceVelocity) -> CellField {
    let mut out = CellField::zeros(grid);
    for j in 0..grid.ny() {
        for i in 0..grid.nx() {
            let ue = u.x[grid.xface(i + 1, j)];
            let uw = u.x[grid.xface(i, j)];
            let vn = u.y[grid.yface(i, j + 1)];
            let vs = u.y[grid.yface(i, j)];
            out[grid.cell(i, j)] = (ue - uw) / grid.x.w(i) + (vn - vs) / grid.y.w(j);
        }
    }
    out
}

/// Velocity interpolated to cell centres (each component the mean of its two faces).
pub fn velocity_c(grid: &Grid, u: &FaceVelocity) -> (CellField, CellField) {
    let mut ux = CellField::zeros(grid);
    let mut uy = CellField::zeros(grid);
    for j in 0..grid.ny() {
        for i in 0..grid.nx() {
            let c = grid.cell(i, j);
            (ux[c], uy[c]) = velocity_at(grid, u, i, j);
        }
    }
    (ux, uy)
}

/// The velocity at the centre of cell (i, j): the mean of its two faces in each direction.
pub fn velocity_at(grid: &Grid, u: &FaceVelocity, i: usize, j: usize) -> (f64, f64) {
    (
        0.5 * (u.x[grid.xface(i, j)] + u.x[grid.xface(i + 1, j)]),
        0.5 * (u.y[grid.yface(i, j)] + u.y[grid.yface(i, j + 1)]),
    )
}

/// Average of the (up to four) cells around each node.
pub fn interp_c2n(grid: &Grid, f: &CellField) -> NodeField {
    let mut out = NodeField::zeros(grid);
    let (nx, ny) = (grid.nx(), grid.ny());
    for j in 0..=ny {
        for i in 0..grid.nfx() {
            let mut s = 0.0;
            let mut n = 0.0;
            for jc in [j.checked_sub(1), (j < ny).then_some(j)]
                .into_iter()
                .flatten()
            {
                let left = grid.x.cell_below_face(i);
                let right = grid.x.cell_above_face(i);
                for ic in [left, right].into_iter().flatten() {
                    s += f[grid.cell(ic, jc)];
                    n += 1.0;
                }
            }
            let _ = nx;
            out[grid.node(i, j)] = s / n;
        }
    }
    out
}

/// Average of the four nodes of each cell.
pub fn interp_n2c(grid: &Grid, f: &NodeField) -> CellField {
    let mut out = CellField::zeros(grid);
    for j in 0..grid.ny() {
        for i in 0..grid.nx() {
            out[grid.cell(i, j)] = 0.25
                * (f[grid.node(i, j)]
                    + f[grid.node(i + 1, j)]
                    + f[grid.node(i, j + 1)]
                    + f[grid.node(i + 1, j + 1)]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_top() -> Boundaries {
        let mut b = Boundaries::closed_box();
        b.top = Wall::Outlet {
            pressure: 0.0,
            load: None,
        };
        b
    }

    #[test]
    fn divergence_is_minus_the_adjoint_of_the_gradient() {
        let x = crate::grid::Axis::from_nodes(vec![0.0, 0.1, 0.25, 0.45, 0.7, 1.0], false).unwrap();
        let y = crate::grid::Axis::from_nodes(vec![0.0, 0.2, 0.3, 0.5, 0.9], false).unwrap();
        let g = Grid::new(x, y).unwrap();
        for bc in [open_top(), Boundaries::closed_box()] {
            let dofs = FaceDofs::new(&g, &bc);
            let geo = FaceGeometry::new(&g, &bc, &dofs);
            let p: Vec<f64> = (0..g.ncells()).map(|k| (k as f64 * 0.37).sin()).collect();
            let u: Vec<f64> = (0..dofs.n()).map(|k| (k as f64 * 0.71).cos()).collect();
            let mut gp = vec![0.0; dofs.n()];
            geo.grad_increment(&p, &mut gp);
            let du = geo.div(&u, g.ncells());
            let lhs: f64 = gp.iter().zip(&u).map(|(a, b)| a * b).sum();
            let rhs: f64 = -du.iter().zip(&p).map(|(a, b)| a * b).sum::<f64>();
            assert!((lhs - rhs).abs() < 1e-13, "{lhs} vs {rhs}");
        }
    }

    #[test]
    fn divergence_of_a_linear_field_is_exact_on_a_stretched_grid() {
        let xn = vec![0.0, 0.1, 0.25, 0.45, 0.7, 1.0];
        let yn = vec![0.0, 0.2, 0.3, 0.5, 0.9];
        // both axes stretched (walls in x: a field linear in x is not periodic)
        let g = Grid::new(
            crate::grid::Axis::from_nodes(xn.clone(), false).unwrap(),
            crate::grid::Axis::from_nodes(yn.clone(), false).unwrap(),
        )
        .unwrap();
        let u = FaceVelocity {
            x: XFaceField::from_fn(&g, |x, y| 2.0 * x + y),
            y: YFaceField::from_fn(&g, |x, y| x + 3.0 * y),
        };
        let d = div_c(&g, &u);
        assert!(d.as_slice().iter().all(|v| (v - 5.0).abs() < 1e-13));
        let x = crate::grid::Axis::from_nodes(xn, true).unwrap();
        let y = crate::grid::Axis::from_nodes(yn, false).unwrap();
        let g = Grid::new(x, y).unwrap();
        // FaceDofs: periodic x has all nx faces per row as unknowns, the walls in y none
        let bc = Boundaries {
            left: Wall::Periodic,
            right: Wall::Periodic,
            bottom: Wall::NoSlip { velocity: 0.0 },
            top: Wall::FreeSlip,
        };
        let dofs = FaceDofs::new(&g, &bc);
        assert_eq!(dofs.n(), 5 * 4 + 5 * 3);
    }

    #[test]
    fn face_masses_are_the_density_times_their_volumes() {
        let g = Grid::uniform(1.0, 1.0, 4, 4, false).unwrap();
        let bc = open_top();
        let dofs = FaceDofs::new(&g, &bc);
        let geo = FaceGeometry::new(&g, &bc, &dofs);
        let rho = CellField::constant(&g, 2.0);
        let m = geo.masses(&g, &rho);
        for d in 0..dofs.n() {
            assert!((m[d] - 2.0 * geo.volume[d]).abs() < 1e-14);
        }
    }
}
