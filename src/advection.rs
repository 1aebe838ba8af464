//! Advection: bounded conservative transport of the volume fraction, and the momentum advection.
//!
//! ## Volume fraction: flux-corrected transport (Zalesak 1979)
//!
//! Over a step `dt`, the volume of grains crossing face `f` (length `A_f`, normal velocity `U_f`,
//! Courant number `c_f = U_f dt / dc_f`) is, with `phi_up`/`phi_dn` the upwind/downwind cells,
//!
//! ```text
//!   low order (donor cell):   F^L_f = dt U_f A_f phi_up
//!   high order (Lax-Wendroff): F^H_f = dt U_f A_f (phi_up + (1 - |c_f|)/2 (phi_dn - phi_up))
//! ```
//!
//! The donor-cell update `phi^td` is bounded by the neighbouring values when the outgoing Courant
//! numbers of a cell sum to at most one. The antidiffusive fluxes `F^H - F^L` are then limited
//! (Zalesak's `R+`, `R-` factors) so that the final value stays within the local extrema of
//! `phi^n` and `phi^td`, themselves clipped to `[0, phi_max]`. Fluxes are antisymmetric across a
//! face, so the grain volume is conserved to round-off; second order where the field is smooth,
//! a front two to three cells wide where it is not. With [`PhiFlux::Compressive`] the high-order
//! flux is the downwind one (`F^H = dt U A phi_dn`), which FCT limits to the same bounds: a front
//! stays one to two cells wide, for a phi that is a sharp marker of the granular medium. At an outlet the ghost value is the inner one
//! on outflow and zero (ambient without grains) on inflow.
//!
//! ### The surface of a packing
//!
//! [`PhiFlux::Surface`] takes the Lax-Wendroff flux on the faces inside a packing (both cells at
//! or above a threshold `phi_pile`, where phi varies smoothly by dilatancy and compaction) and
//! the compressive one on every other face (the packing's surface and the suspension beyond):
//!
//! ```text
//!   F^H_f = F^L_f + dt U_f A_f (phi_dn - phi_up) * ((1 - |c_f|)/2  if min(phi_L, phi_R) >= phi_pile,
//!                                                   1             otherwise)
//! ```
//!
//! The two-phase model takes `phi_pile = phi_contact`: a cell below it is a suspension without
//! stress, so a surface smeared over three or four cells by the Lax-Wendroff flux turns the
//! grains of its outer cells into a frictionless suspension that falls and runs as a current.
//! On the Rondon and 003 collapses that numerical suspension set the dense columns' run-out:
//! they ran out as far as the loose ones. The flux is downwind-biased on every face below the
//! threshold, so it also sharpens a smooth dilute front into steps: on the 003 loose column at
//! small St its run-out is the farther from converged of the two at 003's resolution
//! (validation/rondon/README.md finding 15, with the grid study of both).
//!
//! ### Geometric flux
//!
//! [`PhiFlux::Plic`] takes the high-order flux from a piecewise-linear interface reconstruction
//! (PLIC) of the donor cell, in the cell's unit square `(x', y') = ((x - x_w)/dx, (y - y_s)/dy)`
//! with `c = phi / phi_max`: the material is `n . x' <= alpha`, the normal `n = -grad c` by
//! Youngs' 1-2-1 differences of the 3 x 3 neighbourhood (beyond a wall or an outlet the nearest
//! cell's value: no gradient across the boundary) scaled to the square (`n = (m_x dx, m_y dy)`), and
//! `alpha` such that the area below the line is `c` (the closed forms of Scardovelli & Zaleski
//! 2000 for the unit square). Through a face whose velocity sweeps the strip of relative width
//! `s = |u| dt / dx_donor` next to it, the flux is
//!
//! ```text
//!   F^H_f = dt U_f A_f phi_max c_strip,   c_strip = the material's fraction of that strip
//! ```
//!
//! (`c_strip = c` in a full, empty or uniform neighbourhood). The faces are fluxed at once from
//! the step's reconstruction (unsplit, without the corner transport), and FCT limits the
//! antidiffusive part `F^H - F^L` to the local bounds as for the other fluxes, so the transport
//! stays conservative to round-off and bounded; the surface is carried at its sub-cell position
//! (Zalesak's slotted disk turned once at 100^2: an L1 error a third of the compressive flux's;
//! validation/dry_collapse/README.md finding 9 for the collapses).
//!
//! ## Momentum
//!
//! `(u . grad) u` on each velocity unknown's control volume, in flux form with the divergence
//! correction, `A(u) = (1/V) sum_s U_s A_s (u_s - u_d)`, where `U_s` is the advecting velocity on
//! a side `s` of the control volume and `u_s` the advected component there, reconstructed upwind
//! with a TVD limiter and the Lax-Wendroff factor `(1 - |c|)` (second order in space and time
//! where smooth, bounded at extrema; a space-time scheme stable with forward Euler for the CFL of
//! [`max_courant`]).
//!
//! For one phase of a mixture, whose momentum per control volume is `rho f_d V_d u_d` (`f` its
//! volume fraction, `f_d` the control volume's), the flux through a side carries the phase's mass
//! there, `rho f_s U_s A_s`, with `f_s` the fraction on the side's donor: the cell's own on a
//! side through a cell centre, the upwind control volume's on a side through a node. So
//!
//! ```text
//!   A(u) = (1/V) sum_s w_s U_s A_s (u_s - u_d),   w_s = min(1, f_s / f_d)
//! ```
//!
//! ([`momentum_advection_of_phase`]): the momentum flux per unit of the phase's own mass (the
//! non-conservative form of `d(m u)/dt + div(F_m u)` with the mass fluxes `F_m = rho f_s U_s A_s`),
//! capped at the volume-flux form where the donor is denser than the control volume (so that a
//! nearly empty control volume next to a packing keeps the Courant limit of the single phase).
//! With central values its power is `-sum u^2/2 D(F_m)`, the kinetic energy the moving mass
//! carries, as in the continuum. The volume-flux form (`w_s = 1`) lets a phase's nearly massless
//! part drive its dense part: the grains at a packing's surface were advected by the settling
//! velocity of the (massless) solid phase in the fluid above, at `U / dy`, about 100 1/s in the
//! 003 collapse at St = 60, and that explicit term did 35 % of gravity's work there
//! (validation/twophase/README.md, finding 13).

use crate::boundary::Boundaries;
#[cfg(test)]
use crate::boundary::Wall;
use crate::field::{CellField, FaceVelocity};
use crate::grid::Grid;
use crate::operators::{DofFace, FaceDofs};

/// The high-order flux of the volume-fraction FCT.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhiFlux {
    /// Lax-Wendroff: second order where phi is smooth (a front spreads over 2-4 cells)
    #[default]
    LaxWendroff,
    /// downwind, limited by FCT: maximally compressive, a front stays 1-2 cells wide; for a
    /// volume fraction that is a sharp marker (the dry one-velocity model, phi = 0 or phi_max),
    /// not for a field that varies smoothly inside the pile
    Compressive,
    /// Lax-Wendroff inside a packing (a face both of whose cells hold at least the packing
    /// threshold: the two-phase model's `phi_contact`, a dry scene's `phi_max`), compressive
    /// elsewhere: at the packing's surface and in the suspension beyond it, where phi marks
    /// where grains are. A pile's surface is a contact discontinuity of the transport (carried
    /// at the grains' velocity on both sides), which the Lax-Wendroff flux smears over more
    /// cells as the steps accumulate, and in the two-phase model a cell below `phi_contact`
    /// carries no stress: see the module doc, "The surface of a packing"
    Surface,
    /// geometric (PLIC): the flux of a face is the material that a piecewise-linear interface
    /// reconstruction of the donor cell (Youngs' normal) puts in the strip the face's velocity
    /// sweeps over the step, limited by FCT; for a sharp marker (the dry one-velocity model), not
    /// for a phi that varies smoothly inside a packing: see the module doc, "Geometric flux"
    Plic,
}

/// Slope limiter of the momentum advection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limiter {
    /// first-order upwind
    Upwind,
    Minmod,
    VanLeer,
    /// monotonised central
    Mc,
    Superbee,
    /// unlimited (Lax-Wendroff): second order, not bounded
    LaxWendroff,
}

impl Limiter {
    #[inline]
    pub fn psi(self, r: f64) -> f64 {
        match self {
            Limiter::Upwind => 0.0,
            Limiter::Minmod => r.clamp(0.0, 1.0),
            Limiter::VanLeer => {
                if r > 0.0 {
                    2.0 * r / (1.0 + r)
                } else {
                    0.0
                }
            }
            Limiter::Mc => (2.0 * r).min(0.5 * (1.0 + r)).min(2.0).max(0.0),
            Limiter::Superbee => (2.0 * r).min(1.0).max(r.min(2.0)).max(0.0),
            Limiter::LaxWendroff => 1.0,
        }
    }
}

/// Limited upwind value on a side: `up` the upwind value, `dn` the downwind one, `upup` the value
/// upwind of `up` (if any), `c` the Courant number.
#[inline]
fn side_value(up: f64, dn: f64, upup: Option<f64>, c: f64, lim: Limiter) -> f64 {
    let delta = dn - up;
    let psi = match upup {
        None => {
            if lim == Limiter::LaxWendroff {
                1.0
            } else {
                0.0
            }
        }
        Some(uu) => {
            if delta == 0.0 {
                0.0
            } else {
                lim.psi((up - uu) / delta)
            }
        }
    };
    up + 0.5 * psi * (1.0 - c.abs().min(1.0)) * delta
}

/// Largest `dt`-free Courant rate: `max_c (max(|u_w|,|u_e|)/dx + max(|v_s|,|v_n|)/dy)`, so that
/// `dt * max_courant <= cfl` keeps the sum of outgoing Courant numbers of every cell below `cfl`.
pub fn max_courant(grid: &Grid, u: &FaceVelocity) -> f64 {
    let mut m: f64 = 0.0;
    for j in 0..grid.ny() {
        for i in 0..grid.nx() {
            let ux = u.x[grid.xface(i, j)]
                .abs()
                .max(u.x[grid.xface(i + 1, j)].abs());
            let vy = u.y[grid.yface(i, j)]
                .abs()
                .max(u.y[grid.yface(i, j + 1)].abs());
            m = m.max(ux / grid.x.w(i) + vy / grid.y.w(j));
        }
    }
    m
}

/// One face of the transport over a step `dt`: the cells on either side ([`NO_CELL`] beyond an
/// outlet, [`PASS`] beyond an outlet with a load, through which grains enter at the inner
/// fraction), the volume `q = dt u len` that it carries per unit of `phi` (its sign that of the
/// velocity `u`) and its Courant number `c = min(|u dt / dc|, 1)` (`dc` the centre distance).
/// 24 bytes a face: with the velocity, length and centre distance and two `Option<usize>` it
/// took 64, 11.5 MB at the peak of the 003 collapse at 89,856 cells.
struct TFace {
    q: f64,
    c: f64,
    low: u32,
    high: u32,
}

/// No cell beyond the face (an outlet).
const NO_CELL: u32 = u32::MAX;
/// No cell beyond the face, an outlet with a load.
const PASS: u32 = u32::MAX - 1;

impl TFace {
    #[inline]
    fn low(&self) -> Option<usize> {
        (self.low < PASS).then_some(self.low as usize)
    }
    #[inline]
    fn high(&self) -> Option<usize> {
        (self.high < PASS).then_some(self.high as usize)
    }
    /// an outlet with a load
    #[inline]
    fn pass(&self) -> bool {
        self.low == PASS || self.high == PASS
    }
}

/// The open faces of the transport, the x-faces first, and how many x-faces there are.
fn transport_faces(grid: &Grid, bc: &Boundaries, u: &FaceVelocity, dt: f64) -> (Vec<TFace>, usize) {
    assert!(
        grid.ncells() < PASS as usize,
        "fewer than 2^32 - 2 cells in a transport"
    );
    let side = |c: Option<usize>, pass: bool| match c {
        Some(c) => c as u32,
        None if pass => PASS,
        None => NO_CELL,
    };
    let face = |low: Option<usize>, high: Option<usize>, pass: bool, u: f64, len: f64, dc: f64| {
        // (the expressions of the transport before the faces were packed, to the bit)
        TFace {
            q: dt * u * len,
            c: (u * dt / dc).abs().min(1.0),
            low: side(low, pass),
            high: side(high, pass),
        }
    };
    let mut faces = Vec::with_capacity(grid.n_xfaces() + grid.n_yfaces());
    for j in 0..grid.ny() {
        for i in 0..grid.nfx() {
            let low = grid.x.cell_below_face(i).map(|c| grid.cell(c, j));
            let high = grid.x.cell_above_face(i).map(|c| grid.cell(c, j));
            let open = (low.is_some() && high.is_some())
                || (i == 0 && bc.left.is_outlet())
                || (i == grid.nx() && bc.right.is_outlet());
            if open {
                let pass = (i == 0 && bc.left.load().is_some())
                    || (i == grid.nx() && bc.right.load().is_some());
                faces.push(face(
                    low,
                    high,
                    pass,
                    u.x[grid.xface(i, j)],
                    grid.y.w(j),
                    grid.x.dc(i),
                ));
            }
        }
    }
    let n_xfaces = faces.len();
    for j in 0..=grid.ny() {
        for i in 0..grid.nx() {
            let low = (j > 0).then(|| grid.cell(i, j - 1));
            let high = (j < grid.ny()).then(|| grid.cell(i, j));
            let open = (low.is_some() && high.is_some())
                || (j == 0 && bc.bottom.is_outlet())
                || (j == grid.ny() && bc.top.is_outlet());
            if open {
                let pass = (j == 0 && bc.bottom.load().is_some())
                    || (j == grid.ny() && bc.top.load().is_some());
                faces.push(face(
                    low,
                    high,
                    pass,
                    u.y[grid.yface(i, j)],
                    grid.x.w(i),
                    grid.y.dc(j),
                ));
            }
        }
    }
    (faces, n_xfaces)
}

/// The packing limiter of the donor-cell fluxes: a compressing velocity (the solid velocity of the
/// two-phase model, not divergence free) can carry more grains into a cell than `phi_max` allows.
/// The incoming fluxes of such a cell are scaled down until it is exactly full (the grains stay in
/// their donor cells), repeated until no cell overflows; fluxes stay antisymmetric, so the grain
/// volume is conserved to round-off. A divergence-free velocity never triggers it (the donor-cell
/// update is then a convex combination). Returns the number of limited cells.
fn limit_packing(
    faces: &[TFace],
    low_flux: &mut [f64],
    phi: &CellField,
    vol: &[f64],
    phi_max: f64,
) -> usize {
    let n = vol.len();
    let mut limited = 0;
    for _pass in 0..n.max(1) {
        let mut net = vec![0.0; n];
        let mut incoming = vec![0.0; n];
        for (k, f) in faces.iter().enumerate() {
            let q = low_flux[k];
            if let Some(c) = f.low() {
                net[c] -= q;
                if q < 0.0 {
                    incoming[c] -= q;
                }
            }
            if let Some(c) = f.high() {
                net[c] += q;
                if q > 0.0 {
                    incoming[c] += q;
                }
            }
        }
        let mut scale = vec![1.0; n];
        let mut any = false;
        for c in 0..n {
            let excess = phi[c] * vol[c] + net[c] - phi_max * vol[c];
            if excess > 1e-14 * phi_max * vol[c] && incoming[c] > 0.0 {
                scale[c] = ((incoming[c] - excess) / incoming[c]).clamp(0.0, 1.0);
                any = true;
                limited += 1;
            }
        }
        if !any {
            break;
        }
        for (k, f) in faces.iter().enumerate() {
            let q = low_flux[k];
            let receiver = if q > 0.0 { f.high() } else { f.low() };
            if let Some(c) = receiver {
                low_flux[k] = q * scale[c];
            }
        }
    }
    limited
}

/// Fraction of the unit square where `c1 x + c2 y <= beta`, for any signs of `c1`, `c2`
/// (Scardovelli & Zaleski 2000: reflected to a normal in the first quadrant, normalised to
/// `m1 + m2 = 1`).
fn square_fraction(c1: f64, c2: f64, beta: f64) -> f64 {
    let (sum, p, q) = square_normal(c1, c2);
    if sum == 0.0 {
        return if beta >= 0.0 { 1.0 } else { 0.0 };
    }
    let a = (beta - c1.min(0.0) - c2.min(0.0)) / sum;
    if a <= 0.0 {
        0.0
    } else if a >= 1.0 {
        1.0
    } else if p < 1e-12 {
        a
    } else if a < p {
        a * a / (2.0 * p * q)
    } else if a <= q {
        (a - 0.5 * p) / q
    } else {
        1.0 - (1.0 - a) * (1.0 - a) / (2.0 * p * q)
    }
}

/// The normal `(c1, c2)` reflected into the first quadrant and normalised: `|c1| + |c2|` and
/// the smaller and larger of `|c1|`, `|c2|` over it (`p + q = 1`; both 0 for a zero normal).
fn square_normal(c1: f64, c2: f64) -> (f64, f64, f64) {
    let (m1, m2) = (c1.abs(), c2.abs());
    let sum = m1 + m2;
    if sum == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    (sum, m1.min(m2) / sum, m1.max(m2) / sum)
}

/// The line constant `beta` of [`square_fraction`]: the line of normal `(c1, c2)` below which
/// the unit square holds the fraction `v` in (0, 1).
fn square_line(c1: f64, c2: f64, v: f64) -> f64 {
    let (sum, p, q) = square_normal(c1, c2);
    let v1 = 0.5 * p / q;
    let a = if p < 1e-12 {
        v
    } else if v < v1 {
        (2.0 * p * q * v).sqrt()
    } else if v <= 1.0 - v1 {
        q * v + 0.5 * p
    } else {
        1.0 - (2.0 * p * q * (1.0 - v)).sqrt()
    };
    a * sum + c1.min(0.0) + c2.min(0.0)
}

/// The PLIC reconstruction of a step (module doc, "Geometric flux"): per cell the material
/// fraction `c = phi / phi_max` and, in an interface cell, the normal scaled to the cell's unit
/// square and the line constant.
struct Plic {
    /// `(c, n1, n2, beta)`; `n1 = n2 = 0` where the strip takes the cell's mean
    cells: Vec<[f64; 4]>,
}

/// Below this fraction a cell is empty, above one minus it full (no interface to reconstruct).
const PLIC_EPS: f64 = 1e-10;

impl Plic {
    fn reconstruct(grid: &Grid, phi: &CellField, phi_max: f64) -> Self {
        let (nx, ny) = (grid.nx(), grid.ny());
        let periodic = grid.x.periodic();
        // beyond a wall or an outlet the nearest cell's value (the mirror image: no gradient
        // across the boundary)
        let c = |i: isize, j: isize| -> f64 {
            let i = if periodic {
                i.rem_euclid(nx as isize)
            } else {
                i.clamp(0, nx as isize - 1)
            };
            let j = j.clamp(0, ny as isize - 1);
            (phi.at(i as usize, j as usize) / phi_max).clamp(0.0, 1.0)
        };
        let mut cells = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let own = (phi.at(i, j) / phi_max).clamp(0.0, 1.0);
                if own <= PLIC_EPS || own >= 1.0 - PLIC_EPS {
                    cells.push([own, 0.0, 0.0, 0.0]);
                    continue;
                }
                let (ii, jj) = (i as isize, j as isize);
                let v = |di: isize, dj: isize| c(ii + di, jj + dj);
                // Youngs: 1-2-1 weighted central differences over the 3 x 3 block, per unit
                // of the cell's own width, then in its unit square (times the width)
                let gx =
                    (v(1, 1) + 2.0 * v(1, 0) + v(1, -1)) - (v(-1, 1) + 2.0 * v(-1, 0) + v(-1, -1));
                let gy =
                    (v(1, 1) + 2.0 * v(0, 1) + v(-1, 1)) - (v(1, -1) + 2.0 * v(0, -1) + v(-1, -1));
                let (dx, dy) = (grid.x.w(i), grid.y.w(j));
                // the distance between the neighbours' centres (at a wall or an outlet the
                // difference is one-sided, over the centre distance that exists)
                let span_x = if periodic {
                    grid.x.dc(i) + grid.x.dc((i + 1) % nx)
                } else {
                    (if i > 0 { grid.x.dc(i) } else { 0.0 })
                        + (if i + 1 < nx { grid.x.dc(i + 1) } else { 0.0 })
                };
                let span_y = (if j > 0 { grid.y.dc(j) } else { 0.0 })
                    + (if j + 1 < ny { grid.y.dc(j + 1) } else { 0.0 });
                let n1 = if span_x > 0.0 { -gx / span_x * dx } else { 0.0 };
                let n2 = if span_y > 0.0 { -gy / span_y * dy } else { 0.0 };
                if n1 == 0.0 && n2 == 0.0 {
                    cells.push([own, 0.0, 0.0, 0.0]);
                } else {
                    cells.push([own, n1, n2, square_line(n1, n2, own)]);
                }
            }
        }
        Plic { cells }
    }

    /// The material's fraction of the strip of relative width `s` of cell `cell` next to its
    /// high side (`at_high`: x' or y' in [1 - s, 1]) or its low side ([0, s]), across x
    /// (`x_face`) or y.
    fn strip(&self, cell: usize, x_face: bool, at_high: bool, s: f64) -> f64 {
        let [c, n1, n2, beta] = self.cells[cell];
        if (n1 == 0.0 && n2 == 0.0) || s <= 0.0 {
            return c;
        }
        // the strip [a, a + s] along the face's normal direction, mapped to a unit square
        let a = if at_high { 1.0 - s } else { 0.0 };
        if x_face {
            square_fraction(n1 * s, n2, beta - n1 * a)
        } else {
            square_fraction(n1, n2 * s, beta - n2 * a)
        }
    }
}

/// Transport `phi` over `dt` with the face velocity `u` by FCT, keeping `0 <= phi <= phi_max`.
/// Returns the new field and the volume of grains (per unit depth) that left through outlets
/// (negative for an inflow): the grain volume changes by nothing else.
pub fn transport_fct(
    grid: &Grid,
    bc: &Boundaries,
    phi: &CellField,
    u: &FaceVelocity,
    dt: f64,
    phi_max: f64,
    flux: PhiFlux,
) -> (CellField, f64) {
    let (out, outflow, _) = transport_fct_counted(grid, bc, phi, u, dt, phi_max, flux, phi_max);
    (out, outflow)
}

/// [`transport_fct`], also returning the number of cells whose incoming donor-cell fluxes the
/// packing limiter cut ([`limit_packing`]; always 0 for a divergence-free velocity). `phi_pile`
/// is the packing threshold of [`PhiFlux::Surface`] (unused by the other fluxes; a dry scene's
/// [`transport_fct`] passes `phi_max`).
#[allow(clippy::too_many_arguments)]
pub fn transport_fct_counted(
    grid: &Grid,
    bc: &Boundaries,
    phi: &CellField,
    u: &FaceVelocity,
    dt: f64,
    phi_max: f64,
    flux: PhiFlux,
    phi_pile: f64,
) -> (CellField, f64, usize) {
    let (faces, n_xfaces) = transport_faces(grid, bc, u, dt);
    let n = grid.ncells();
    let vol: Vec<f64> = (0..n)
        .map(|c| grid.area(c % grid.nx(), c / grid.nx()))
        .collect();
    let ghost = |f: &TFace, side: Option<usize>, other: Option<usize>| -> f64 {
        // value beyond an outlet: the inner value on outflow, none on inflow (the inner value
        // through a loaded outlet, a cut through a packing that continues beyond it)
        match side {
            Some(c) => phi[c],
            None => {
                let inner = other.map_or(0.0, |c| phi[c]);
                let outflow = (f.low().is_some() && f.q > 0.0) || (f.high().is_some() && f.q < 0.0);
                if outflow || f.pass() { inner } else { 0.0 }
            }
        }
    };
    let mut low_flux = vec![0.0; faces.len()];
    let mut anti = vec![0.0; faces.len()];
    let plic = (flux == PhiFlux::Plic).then(|| Plic::reconstruct(grid, phi, phi_max));
    for (k, f) in faces.iter().enumerate() {
        if f.q == 0.0 {
            continue;
        }
        let (low, high) = (f.low(), f.high());
        let pl = ghost(f, low, high);
        let pr = ghost(f, high, low);
        let (up, dn) = if f.q > 0.0 { (pl, pr) } else { (pr, pl) };
        let (q, c) = (f.q, f.c);
        low_flux[k] = q * up;
        if let (Some(l), Some(h)) = (low, high) {
            if let Some(rec) = &plic {
                // the donor's strip next to the face: at its high side (x' or y' near 1) when
                // the flow goes from low to high
                let (donor, at_high) = if q > 0.0 { (l, true) } else { (h, false) };
                // relative width of the strip: |u| dt / dx_donor = |q| / V_donor
                let s = (q.abs() / vol[donor]).min(1.0);
                let strip = rec.strip(donor, k < n_xfaces, at_high, s);
                anti[k] = q * (phi_max * strip - up);
                continue;
            }
            let lax_wendroff = match flux {
                PhiFlux::LaxWendroff => true,
                PhiFlux::Compressive | PhiFlux::Plic => false,
                PhiFlux::Surface => pl.min(pr) >= phi_pile,
            };
            let weight = if lax_wendroff { 0.5 * (1.0 - c) } else { 1.0 };
            anti[k] = q * weight * (dn - up);
        }
    }
    let limited = limit_packing(&faces, &mut low_flux, phi, &vol, phi_max);
    let mut outflow = 0.0;
    for (k, f) in faces.iter().enumerate() {
        match (f.low(), f.high()) {
            (Some(_), None) => outflow += low_flux[k],
            (None, Some(_)) => outflow -= low_flux[k],
            _ => {}
        }
    }
    // donor-cell update
    let mut td = phi.clone();
    for (k, f) in faces.iter().enumerate() {
        if let Some(c) = f.low() {
            td[c] -= low_flux[k] / vol[c];
        }
        if let Some(c) = f.high() {
            td[c] += low_flux[k] / vol[c];
        }
    }
    // local bounds from phi^n and phi^td of the cell and its face neighbours
    let mut hi = vec![f64::NEG_INFINITY; n];
    let mut lo = vec![f64::INFINITY; n];
    for c in 0..n {
        hi[c] = phi[c].max(td[c]);
        lo[c] = phi[c].min(td[c]);
    }
    for f in &faces {
        if let (Some(l), Some(r)) = (f.low(), f.high()) {
            let (ml, mr) = (phi[l].max(td[l]), phi[r].max(td[r]));
            let (nl, nr) = (phi[l].min(td[l]), phi[r].min(td[r]));
            hi[l] = hi[l].max(mr);
            hi[r] = hi[r].max(ml);
            lo[l] = lo[l].min(nr);
            lo[r] = lo[r].min(nl);
        }
    }
    // prelimiting and the sums of incoming/outgoing antidiffusion per cell
    let mut p_plus = vec![0.0; n];
    let mut p_minus = vec![0.0; n];
    for (k, f) in faces.iter().enumerate() {
        let (Some(l), Some(r)) = (f.low(), f.high()) else {
            continue;
        };
        let a = anti[k];
        if a * (td[r] - td[l]) < 0.0 {
            anti[k] = 0.0;
            continue;
        }
        // a > 0 moves phi from l to r
        if a > 0.0 {
            p_plus[r] += a;
            p_minus[l] -= a;
        } else {
            p_plus[l] -= a;
            p_minus[r] += a;
        }
    }
    // (the bounds' storage holds the ratios: a cell's ratios need its own bounds only)
    let (mut r_plus, mut r_minus) = (hi, lo);
    for c in 0..n {
        let hmax = r_plus[c].min(phi_max);
        let hmin = r_minus[c].max(0.0);
        let q_plus = ((hmax - td[c]) * vol[c]).max(0.0);
        let q_minus = ((hmin - td[c]) * vol[c]).min(0.0);
        r_plus[c] = if p_plus[c] > 0.0 {
            (q_plus / p_plus[c]).min(1.0)
        } else {
            0.0
        };
        r_minus[c] = if p_minus[c] < 0.0 {
            (q_minus / p_minus[c]).min(1.0)
        } else {
            0.0
        };
    }
    let mut out = td;
    for (k, f) in faces.iter().enumerate() {
        let (Some(l), Some(r)) = (f.low(), f.high()) else {
            continue;
        };
        let a = anti[k];
        if a == 0.0 {
            continue;
        }
        let cf = if a > 0.0 {
            r_plus[r].min(r_minus[l])
        } else {
            r_plus[l].min(r_minus[r])
        };
        let flux = cf * a;
        out[l] -= flux / vol[l];
        out[r] += flux / vol[r];
    }
    (out, outflow, limited)
}

/// The momentum advection `(u . grad) u` on every velocity unknown (ordering of `dofs`).
pub fn momentum_advection(
    grid: &Grid,
    bc: &Boundaries,
    dofs: &FaceDofs,
    u: &FaceVelocity,
    dt: f64,
    lim: Limiter,
) -> Vec<f64> {
    momentum_advection_of_phase(grid, bc, dofs, u, dt, lim, None)
}

/// [`momentum_advection`] of one phase of a mixture, whose volume fraction per cell is `frac`:
/// each side's flux is weighted by `w_s = min(1, f_s / f_d)`, the donor fraction on the side
/// against the control volume's own, so that the term is the phase's momentum flux per unit of
/// its mass (see the module doc). `None`: a single phase (`w_s = 1`).
pub fn momentum_advection_of_phase(
    grid: &Grid,
    bc: &Boundaries,
    dofs: &FaceDofs,
    u: &FaceVelocity,
    dt: f64,
    lim: Limiter,
    frac: Option<&CellField>,
) -> Vec<f64> {
    let (nx, ny) = (grid.nx(), grid.ny());
    let per = grid.x.periodic();
    // the phase fraction of a cell (wrapped in a periodic x), of the control volume of an x
    // face and of a y face (width-weighted mean of the cells on either side), and the weight of
    // a side with donor fraction f_s on a control volume of fraction f_d
    let wrap = |i: i64| -> Option<usize> {
        if per {
            Some(i.rem_euclid(nx as i64) as usize)
        } else {
            (i >= 0 && i < nx as i64).then_some(i as usize)
        }
    };
    let cell_f = |i: i64, j: i64| -> Option<(f64, f64, f64)> {
        let f = frac?;
        let ii = wrap(i)?;
        (j >= 0 && j < ny as i64).then(|| {
            (
                f[grid.cell(ii, j as usize)],
                grid.x.w(ii),
                grid.y.w(j as usize),
            )
        })
    };
    let mean2 = |a: Option<(f64, f64)>, b: Option<(f64, f64)>| -> f64 {
        match (a, b) {
            (Some((fa, wa)), Some((fb, wb))) => (fa * wa + fb * wb) / (wa + wb),
            (Some((f, _)), None) | (None, Some((f, _))) => f,
            (None, None) => 0.0,
        }
    };
    // the control volumes' fractions, tabulated once per face (each is the donor of up to
    // three sides); an x face's by its index (i wrapped), a y face's likewise
    let nfx = grid.nfx() as i64;
    let (fx_tab, fy_tab): (Vec<f64>, Vec<f64>) = if frac.is_some() {
        let mut tx = vec![0.0; grid.n_xfaces()];
        for j in 0..ny as i64 {
            for i in 0..nfx {
                tx[grid.xface(i as usize, j as usize)] = mean2(
                    cell_f(i - 1, j).map(|(f, w, _)| (f, w)),
                    cell_f(i, j).map(|(f, w, _)| (f, w)),
                );
            }
        }
        let mut ty = vec![0.0; grid.n_yfaces()];
        for j in 0..=ny as i64 {
            for i in 0..nx as i64 {
                ty[grid.yface(i as usize, j as usize)] = mean2(
                    cell_f(i, j - 1).map(|(f, _, h)| (f, h)),
                    cell_f(i, j).map(|(f, _, h)| (f, h)),
                );
            }
        }
        (tx, ty)
    } else {
        (Vec::new(), Vec::new())
    };
    // (called on faces inside the domain, i wrapped when periodic; without fractions unused)
    let fx = |i: i64, j: i64| -> f64 {
        if frac.is_none() {
            return 0.0;
        }
        let i = if per { i.rem_euclid(nx as i64) } else { i };
        fx_tab[grid.xface(i as usize, j as usize)]
    };
    let fy = |i: i64, j: i64| -> f64 {
        if frac.is_none() {
            return 0.0;
        }
        let i = if per { i.rem_euclid(nx as i64) } else { i };
        fy_tab[grid.yface(i as usize, j as usize)]
    };
    let weight = |f_s: f64, f_d: f64| -> f64 {
        if frac.is_none() || f_s >= f_d || f_d <= 0.0 {
            1.0
        } else {
            (f_s / f_d).max(0.0)
        }
    };
    let cf = |i: i64, j: i64| cell_f(i, j).map_or(0.0, |(f, _, _)| f);
    // x-face value with wrapping; None outside the domain
    let ux = |i: i64, j: i64| -> Option<f64> {
        if j < 0 || j >= ny as i64 {
            return None;
        }
        let i = if per { i.rem_euclid(nx as i64) } else { i };
        if i < 0 || i > nx as i64 {
            return None;
        }
        Some(u.x[grid.xface(i as usize, j as usize)])
    };
    let vy = |i: i64, j: i64| -> Option<f64> {
        if j < 0 || j > ny as i64 {
            return None;
        }
        let i = if per { i.rem_euclid(nx as i64) } else { i };
        if i < 0 || i >= nx as i64 {
            return None;
        }
        Some(u.y[grid.yface(i as usize, j as usize)])
    };
    // beyond an outlet the advected value is taken equal to the inner one (zero gradient), so a
    // side on an outlet adds nothing to the flux-form-minus-divergence expression
    let _ = bc;
    let xw = |i: i64| {
        grid.x.w(if per {
            i.rem_euclid(nx as i64) as usize
        } else {
            i as usize
        })
    };
    // advected value on a side between the values at `a` (low) and `b` (high), given the two
    // further neighbours, the advecting velocity and the distance between a and b
    let recon = |vel: f64, aa: Option<f64>, a: f64, b: f64, bb: Option<f64>, dist: f64| -> f64 {
        let c = vel * dt / dist;
        if vel >= 0.0 {
            side_value(a, b, aa, c, lim)
        } else {
            side_value(b, a, bb, c, lim)
        }
    };
    // a side is shared by the two control volumes it separates, which take the same advecting
    // velocity and advected value on it: each is computed once, kept for the neighbour that
    // comes later in the unknowns' row-major order (the next face of the row: `east`, the face
    // of the next row: `north[i]`) under the key of its cell or node, and recomputed on a miss
    type Side = Option<(i64, i64, f64, f64)>;
    let mut east: Side = None;
    let mut north: Vec<Side> = vec![None; grid.nfx() + 1];
    // (the y faces' own: an x face's keys name other sides)
    let mut east_y: Side = None;
    let mut north_y: Vec<Side> = vec![None; nx];
    let shared = |s: Side, i: i64, j: i64| -> Option<(f64, f64)> {
        s.and_then(|(si, sj, vel, val)| (si == i && sj == j).then_some((vel, val)))
    };
    let mut out = vec![0.0; dofs.n()];
    for (d, face) in dofs.faces().enumerate() {
        match face {
            DofFace::X { i, j } => {
                let (i, j) = (i as i64, j as i64);
                let ud = ux(i, j).unwrap();
                let vol_h = grid.y.w(j as usize);
                let f_d = fx(i, j);
                let mut acc = 0.0;
                // the side at the centre of cell c (between the faces c and c + 1 of the row):
                // its velocity and advected value
                let centre = |c: i64| {
                    let (a, b) = (ux(c, j).unwrap(), ux(c + 1, j).unwrap());
                    let vel = 0.5 * (a + b);
                    (vel, recon(vel, ux(c - 1, j), a, b, ux(c + 2, j), xw(c)))
                };
                // east side: the centre of cell i
                let cell_e_exists = per || (i as usize) < nx;
                // (the west side may be the east side of the face before)
                let before = east;
                if cell_e_exists {
                    let (vel, val) = centre(i);
                    acc += weight(cf(i, j), f_d) * vel * vol_h * (val - ud);
                    east = Some((i, j, vel, val));
                }
                // west side: the centre of cell i - 1
                let cell_w_exists = per || i > 0;
                if cell_w_exists {
                    let (vel, val) = shared(before, i - 1, j).unwrap_or_else(|| centre(i - 1));
                    acc -= weight(cf(i - 1, j), f_d) * vel * vol_h * (val - ud);
                }
                // north and south sides: nodes (i, j+1) and (i, j)
                let vnode = |jj: i64| -> f64 {
                    // v interpolated in x to the node (i, jj)
                    let wl = if per || i > 0 { Some(xw(i - 1)) } else { None };
                    let wr = if per || (i as usize) < nx {
                        Some(xw(i))
                    } else {
                        None
                    };
                    match (wl, wr) {
                        (Some(wl), Some(wr)) => {
                            (vy(i - 1, jj).unwrap() * wr + vy(i, jj).unwrap() * wl) / (wl + wr)
                        }
                        (Some(_), None) => vy(i - 1, jj).unwrap(),
                        (None, Some(_)) => vy(i, jj).unwrap(),
                        (None, None) => 0.0,
                    }
                };
                // the side at node row jj (between the faces (i, jj - 1) and (i, jj))
                let node = |jj: i64| {
                    let vel = vnode(jj);
                    let (a, b) = (ux(i, jj - 1).unwrap(), ux(i, jj).unwrap());
                    let dist = grid.y.dc(jj as usize);
                    (vel, recon(vel, ux(i, jj - 2), a, b, ux(i, jj + 1), dist))
                };
                let len_x = grid.x.dc(i as usize);
                // north
                let slot = i as usize;
                let below = north[slot];
                if (j as usize) + 1 < ny {
                    let (vel, val) = node(j + 1);
                    let f_s = if vel >= 0.0 { f_d } else { fx(i, j + 1) };
                    acc += weight(f_s, f_d) * vel * len_x * (val - ud);
                    north[slot] = Some((i, j + 1, vel, val));
                }
                // south
                if j > 0 {
                    let (vel, val) = shared(below, i, j).unwrap_or_else(|| node(j));
                    let f_s = if vel >= 0.0 { fx(i, j - 1) } else { f_d };
                    acc -= weight(f_s, f_d) * vel * len_x * (val - ud);
                }
                out[d] = acc / grid.xface_area(i as usize, j as usize);
            }
            DofFace::Y { i, j } => {
                let (i, j) = (i as i64, j as i64);
                let vd = vy(i, j).unwrap();
                let w = grid.x.w(i as usize);
                let f_d = fy(i, j);
                let mut acc = 0.0;
                // the side at the centre of cell row c (between the faces (i, c) and (i, c + 1))
                let centre = |c: i64| {
                    let (a, b) = (vy(i, c).unwrap(), vy(i, c + 1).unwrap());
                    let vel = 0.5 * (a + b);
                    let dist = grid.y.w(c as usize);
                    (vel, recon(vel, vy(i, c - 1), a, b, vy(i, c + 2), dist))
                };
                // north side: centre of cell j (exists if j < ny)
                let slot = i as usize;
                let below = north_y[slot];
                if (j as usize) < ny {
                    let (vel, val) = centre(j);
                    acc += weight(cf(i, j), f_d) * vel * w * (val - vd);
                    north_y[slot] = Some((i, j, vel, val));
                }
                if j > 0 {
                    let (vel, val) = shared(below, i, j - 1).unwrap_or_else(|| centre(j - 1));
                    acc -= weight(cf(i, j - 1), f_d) * vel * w * (val - vd);
                }
                // east and west sides: nodes (i+1, j) and (i, j); u interpolated in y
                let unode = |ii: i64| -> f64 {
                    let hs = (j > 0).then(|| grid.y.w(j as usize - 1));
                    let hn = ((j as usize) < ny).then(|| grid.y.w(j as usize));
                    match (hs, hn) {
                        (Some(hs), Some(hn)) => {
                            (ux(ii, j - 1).unwrap() * hn + ux(ii, j).unwrap() * hs) / (hs + hn)
                        }
                        (Some(_), None) => ux(ii, j - 1).unwrap(),
                        (None, Some(_)) => ux(ii, j).unwrap(),
                        (None, None) => 0.0,
                    }
                };
                // the side at node column ii (between the faces (ii - 1, j) and (ii, j))
                let node = |ii: i64| {
                    let vel = unode(ii);
                    let (a, b) = (vy(ii - 1, j).unwrap(), vy(ii, j).unwrap());
                    let dist = grid.x.dc(ii as usize);
                    (vel, recon(vel, vy(ii - 2, j), a, b, vy(ii + 1, j), dist))
                };
                let len_y = grid.y.dc(j as usize);
                let east_exists = per || (i as usize) + 1 < nx;
                let before = east_y;
                if east_exists {
                    let (vel, val) = node(i + 1);
                    let f_s = if vel >= 0.0 { f_d } else { fy(i + 1, j) };
                    acc += weight(f_s, f_d) * vel * len_y * (val - vd);
                    east_y = Some((i + 1, j, vel, val));
                }
                let west_exists = per || i > 0;
                if west_exists {
                    let (vel, val) = shared(before, i, j).unwrap_or_else(|| node(i));
                    let f_s = if vel >= 0.0 { fy(i - 1, j) } else { f_d };
                    acc -= weight(f_s, f_d) * vel * len_y * (val - vd);
                }
                out[d] = acc / grid.yface_area(i as usize, j as usize);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{XFaceField, YFaceField};

    /// Periodic in x, free-slip top and bottom.
    fn periodic_x() -> Boundaries {
        Boundaries {
            left: Wall::Periodic,
            right: Wall::Periodic,
            bottom: Wall::FreeSlip,
            top: Wall::FreeSlip,
        }
    }

    fn periodic_box(n: usize) -> (Grid, Boundaries) {
        (Grid::uniform(1.0, 1.0, n, n, true).unwrap(), periodic_x())
    }

    /// Solid-body rotation about the box centre (discretely divergence free: from a stream function).
    fn rotation(g: &Grid) -> FaceVelocity {
        let psi = |x: f64, y: f64| -0.5 * ((x - 0.5).powi(2) + (y - 0.5).powi(2));
        let mut u = FaceVelocity::zeros(g);
        for j in 0..g.ny() {
            for i in 0..g.nfx() {
                let x = g.x.node(i);
                u.x[g.xface(i, j)] = (psi(x, g.y.node(j + 1)) - psi(x, g.y.node(j))) / g.y.w(j);
            }
        }
        for j in 0..=g.ny() {
            for i in 0..g.nx() {
                let y = g.y.node(j);
                u.y[g.yface(i, j)] = -(psi(g.x.node(i + 1), y) - psi(g.x.node(i), y)) / g.x.w(i);
            }
        }
        // impermeable top/bottom
        for i in 0..g.nx() {
            u.y[g.yface(i, 0)] = 0.0;
            u.y[g.yface(i, g.ny())] = 0.0;
        }
        u
    }

    #[test]
    fn fct_is_bounded_and_conservative_for_a_rotating_slotted_block() {
        let (g, bc) = periodic_box(64);
        let mut u = rotation(&g);
        // keep the rotation away from the free-slip walls
        let mut phi = CellField::from_fn(&g, |x, y| {
            let inside = (x - 0.5).abs() < 0.15
                && (y - 0.7).abs() < 0.12
                && !((x - 0.5).abs() < 0.03 && y < 0.75);
            if inside { 0.6 } else { 0.0 }
        });
        // the divergence of the stream-function field is zero except at the walls, where we zeroed v
        for j in [0usize, g.ny() - 1] {
            for i in 0..g.nfx() {
                u.x[g.xface(i, j)] = 0.0;
            }
        }
        let mass0 = phi.integral(&g);
        let dt = 0.4 / max_courant(&g, &u);
        for _ in 0..200 {
            phi = transport_fct(&g, &bc, &phi, &u, dt, 0.6, PhiFlux::LaxWendroff).0;
            assert!(
                phi.min() >= -1e-14 && phi.max() <= 0.6 + 1e-14,
                "bounds {} {}",
                phi.min(),
                phi.max()
            );
        }
        let mass = phi.integral(&g);
        assert!(
            ((mass - mass0) / mass0).abs() < 1e-13,
            "mass {mass} vs {mass0}"
        );
    }

    #[test]
    fn fct_converges_on_a_smooth_profile() {
        // uniform translation in periodic x of a smooth bump, one period
        let f = |x: f64| 0.3 + 0.2 * (2.0 * std::f64::consts::PI * x).sin();
        let err = |n: usize| {
            let phi = translate(n, f, PhiFlux::LaxWendroff, 0.0, 1.0);
            let g = Grid::uniform(1.0, 1.0, n, 2, true).unwrap();
            (0..n).map(|i| (phi[i] - f(g.x.c(i))).abs()).sum::<f64>() / n as f64
        };
        let (e1, e2) = (err(64), err(128));
        let p = (e1 / e2).log2();
        assert!(p > 1.7, "L1 errors {e1:.3e} {e2:.3e}, order {p:.2}");
    }

    /// A smooth bump carried one full turn by the solid-body rotation (both directions, every
    /// face orientation and sign of the velocity): bounded, conservative, and converging in L1
    /// at close to second order on the 2-D field (the limiter clips the bump's peak). The bump
    /// sits on a zero background: the rotation's field is not divergence free in the rows at the
    /// walls, where its normal component is cut to zero.
    #[test]
    fn fct_converges_in_two_dimensions_on_a_rotating_bump() {
        let bump = |x: f64, y: f64| {
            0.3 * (-((x - 0.5).powi(2) + (y - 0.72).powi(2)) / (2.0 * 0.07f64.powi(2))).exp()
        };
        let err = |n: usize| {
            let (g, bc) = periodic_box(n);
            let u = rotation(&g);
            let mut phi = CellField::from_fn(&g, bump);
            let mass0 = phi.integral(&g);
            // one turn (angular speed 1) in whole steps at Courant 0.4 or less
            let turn = 2.0 * std::f64::consts::PI;
            let steps = (turn * max_courant(&g, &u) / 0.4).ceil() as usize;
            let dt = turn / steps as f64;
            for _ in 0..steps {
                phi = transport_fct(&g, &bc, &phi, &u, dt, 0.6, PhiFlux::LaxWendroff).0;
                assert!(phi.min() >= -1e-14 && phi.max() <= 0.6 + 1e-14);
            }
            let mass = phi.integral(&g);
            assert!(
                ((mass - mass0) / mass0).abs() < 1e-13,
                "mass {mass} vs {mass0}"
            );
            let exact = CellField::from_fn(&g, bump);
            let mut e = 0.0;
            for j in 0..g.ny() {
                for i in 0..g.nx() {
                    e += (phi.at(i, j) - exact.at(i, j)).abs() * g.area(i, j);
                }
            }
            e
        };
        let e: Vec<f64> = [32, 64, 128].iter().map(|&n| err(n)).collect();
        let p: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("L1 errors {e:?}, orders {p:.2?}");
        // measured: L1 4.4e-3, 2.1e-3, 6.4e-4 at 32, 64, 128 cells; orders 1.09, 1.69 (the bump,
        // sigma = 0.07, is two cells wide at 32)
        assert!(p[1] > 1.5, "L1 errors {e:?}, orders {p:.2?}");
    }

    /// The unit square's closed forms: the fraction below a line and its inverse agree, for
    /// normals in every quadrant, on and off the axes.
    #[test]
    fn the_square_fraction_and_its_line_are_inverse() {
        assert_eq!(square_fraction(1.0, 0.0, 0.25), 0.25);
        assert_eq!(square_fraction(-1.0, 0.0, -0.75), 0.25);
        // a diagonal: x + y <= 1 holds half, x + y <= 0.5 an eighth
        assert!((square_fraction(1.0, 1.0, 1.0) - 0.5).abs() < 1e-15);
        assert!((square_fraction(1.0, 1.0, 0.5) - 0.125).abs() < 1e-15);
        for &(c1, c2) in &[
            (0.3, 0.7),
            (-0.3, 0.7),
            (0.9, -0.1),
            (-0.5, -0.5),
            (1.0, 1e-14),
            (2.0, -3.0),
        ] {
            for k in 1..20 {
                let v = k as f64 / 20.0;
                let b = square_line(c1, c2, v);
                let back = square_fraction(c1, c2, b);
                assert!((back - v).abs() < 1e-12, "({c1}, {c2}) at {v}: {back}");
            }
        }
    }

    /// A packed block translated over half a period by the geometric flux keeps both surfaces
    /// within one cell each, and its grain volume; the compressive flux, the dry scenes' choice,
    /// for comparison.
    #[test]
    fn the_geometric_flux_keeps_a_translated_block_sharp() {
        let n = 100;
        let block = |x: f64| if (0.2..0.6).contains(&x) { 0.6 } else { 0.0 };
        let width = |p: &[f64]| p.iter().filter(|&&v| v > 1e-6 && v < 0.6 - 1e-6).count();
        let plic = translate(n, block, PhiFlux::Plic, 0.6, 0.5);
        let comp = translate(n, block, PhiFlux::Compressive, 0.6, 0.5);
        println!(
            "partial cells: plic {}, compressive {}",
            width(&plic),
            width(&comp)
        );
        assert!(width(&plic) <= 2, "{:?}", plic);
        // the block is where it should be: [0.7, 1.1) modulo 1, 40 cells of material
        let total: f64 = plic.iter().sum::<f64>() / 0.6;
        assert!((total - 40.0).abs() < 1e-9, "{total}");
    }

    /// Zalesak's slotted disk turned once by the solid-body rotation: bounded and conservative
    /// with the geometric flux, and closer to the exact (initial) shape in L1 than the
    /// compressive and the Lax-Wendroff fluxes.
    #[test]
    fn the_geometric_flux_turns_a_slotted_disk_closest_to_its_shape() {
        let n = 100;
        let (g, bc) = periodic_box(n);
        let u = rotation(&g);
        let disk = |x: f64, y: f64| {
            let inside = (x - 0.5).powi(2) + (y - 0.75).powi(2) < 0.15f64.powi(2)
                && !((x - 0.5).abs() < 0.025 && y < 0.85);
            if inside { 1.0 } else { 0.0 }
        };
        let turn = 2.0 * std::f64::consts::PI;
        let steps = (turn * max_courant(&g, &u) / 0.4).ceil() as usize;
        let dt = turn / steps as f64;
        let exact = CellField::from_fn(&g, disk);
        let mut errors = Vec::new();
        for flux in [PhiFlux::Plic, PhiFlux::Compressive, PhiFlux::LaxWendroff] {
            let mut phi = exact.clone();
            let mass0 = phi.integral(&g);
            for _ in 0..steps {
                phi = transport_fct(&g, &bc, &phi, &u, dt, 1.0, flux).0;
                assert!(phi.min() >= -1e-14 && phi.max() <= 1.0 + 1e-14, "{flux:?}");
            }
            let mass = phi.integral(&g);
            assert!(
                ((mass - mass0) / mass0).abs() < 1e-13,
                "{flux:?}: {mass} vs {mass0}"
            );
            let mut e = 0.0;
            for j in 0..g.ny() {
                for i in 0..g.nx() {
                    e += (phi.at(i, j) - exact.at(i, j)).abs() * g.area(i, j);
                }
            }
            errors.push(e / mass0);
        }
        println!(
            "L1 error / area, one turn at 100^2: plic {:.4}, compressive {:.4}, lax-wendroff {:.4}",
            errors[0], errors[1], errors[2]
        );
        // measured (2026-12-25): 0.0665, 0.2126, 0.5492
        assert!(errors[0] < errors[1] && errors[0] < errors[2], "{errors:?}");
    }

    /// Uniform translation at unit speed in periodic x on a unit n x 2 grid over the fraction
    /// `frac` of a period, at Courant 0.4, with the surface threshold `pile` and phi_max = 0.6;
    /// checks the bounds at every step and the mass at the end; returns the bottom row.
    fn translate(
        n: usize,
        phi0: impl Fn(f64) -> f64,
        flux: PhiFlux,
        pile: f64,
        frac: f64,
    ) -> Vec<f64> {
        let g = Grid::uniform(1.0, 1.0, n, 2, true).unwrap();
        let bc = periodic_x();
        let u = FaceVelocity {
            x: XFaceField::constant(&g, 1.0),
            y: YFaceField::zeros(&g),
        };
        let mut phi = CellField::from_fn(&g, |x, _| phi0(x));
        let mass0 = phi.integral(&g);
        let steps = (2.5 * n as f64 * frac).round() as usize;
        let dt = frac / steps as f64;
        for _ in 0..steps {
            phi = transport_fct_counted(&g, &bc, &phi, &u, dt, 0.6, flux, pile).0;
            assert!(
                phi.min() >= -1e-14 && phi.max() <= 0.6 + 1e-14,
                "{flux:?} bounds"
            );
        }
        let mass = phi.integral(&g);
        assert!(
            ((mass - mass0) / mass0).abs() < 1e-13,
            "{flux:?} mass {mass} vs {mass0}"
        );
        (0..n).map(|i| phi.at(i, 0)).collect()
    }

    /// Inside a packing (every cell at or above the threshold) the surface flux is the
    /// Lax-Wendroff one, to the bit.
    #[test]
    fn the_surface_flux_is_lax_wendroff_inside_a_packing() {
        let f = |x: f64| 0.57 + 0.025 * (2.0 * std::f64::consts::PI * x).sin();
        let lw = translate(64, f, PhiFlux::LaxWendroff, 0.5, 1.0);
        let surf = translate(64, f, PhiFlux::Surface, 0.5, 1.0);
        assert_eq!(lw, surf);
        // and with a threshold above part of the profile, it is not
        let part = translate(64, f, PhiFlux::Surface, 0.57, 1.0);
        assert_ne!(lw, part);
    }

    /// A packed block (phi = 0.6, with a smooth compaction inside it) translated over half a
    /// period: the surface flux keeps both of its surfaces two cells wide or less, where the
    /// Lax-Wendroff flux spreads them over more; inside the block it is the Lax-Wendroff
    /// profile, away from the surfaces.
    #[test]
    fn the_surface_flux_keeps_the_surface_of_a_packing_sharp() {
        let n = 100;
        let block = |x: f64| {
            if (0.2..0.6).contains(&x) {
                0.58 + 0.02 * (std::f64::consts::PI * (x - 0.2) / 0.4).sin()
            } else {
                0.0
            }
        };
        // cells strictly inside (0.05, 0.95) of the packed fraction: the surfaces' width
        let width = |p: &[f64]| p.iter().filter(|&&v| v > 0.03 && v < 0.55).count();
        let lw = translate(n, block, PhiFlux::LaxWendroff, 0.5, 0.5);
        let surf = translate(n, block, PhiFlux::Surface, 0.5, 0.5);
        let (w_lw, w_surf) = (width(&lw), width(&surf));
        assert!(
            w_surf <= 4,
            "surface flux: {w_surf} surface cells (two surfaces)"
        );
        assert!(
            w_lw >= w_surf + 3,
            "Lax-Wendroff {w_lw} vs surface {w_surf} surface cells"
        );
        // the block's interior, now at (0.7, 1.1), five cells in from its surfaces: within a
        // tenth of the profile's variation (0.02) of the exact profile translated by 0.5, where
        // the Lax-Wendroff surfaces have spread into it (measured 1.3e-3 and 1.3e-2)
        let err = |p: &[f64]| {
            (75..105)
                .map(|i| (p[i % n] - block((i as f64 + 0.5) / n as f64 - 0.5)).abs())
                .fold(0.0, f64::max)
        };
        let (e_lw, e_surf) = (err(&lw), err(&surf));
        assert!(
            e_surf < 2e-3 && e_lw > 3.0 * e_surf,
            "interior error {e_surf:.2e} (Lax-Wendroff {e_lw:.2e})"
        );
    }

    #[test]
    fn uniform_flow_has_no_momentum_advection() {
        let (g, bc) = periodic_box(8);
        let dofs = FaceDofs::new(&g, &bc);
        let u = FaceVelocity {
            x: XFaceField::constant(&g, 1.3),
            y: YFaceField::zeros(&g),
        };
        let a = momentum_advection(&g, &bc, &dofs, &u, 0.01, Limiter::VanLeer);
        assert!(a.iter().all(|v| v.abs() < 1e-13));
    }

    #[test]
    fn momentum_advection_converges_for_a_smooth_field() {
        // u = sin(2 pi x) (periodic), v = 0: (u.grad)u = u du/dx
        let err = |n: usize| {
            let g = Grid::uniform(1.0, 1.0, n, 4, true).unwrap();
            let bc = periodic_x();
            let dofs = FaceDofs::new(&g, &bc);
            let tp = 2.0 * std::f64::consts::PI;
            let u = FaceVelocity {
                x: XFaceField::from_fn(&g, |x, _| 0.2 + (tp * x).sin()),
                y: YFaceField::zeros(&g),
            };
            let a = momentum_advection(&g, &bc, &dofs, &u, 0.0, Limiter::LaxWendroff);
            let mut e: f64 = 0.0;
            for (d, f) in dofs.faces().enumerate() {
                if let DofFace::X { i, .. } = f {
                    let x = g.x.node(i);
                    e = e.max((a[d] - (0.2 + (tp * x).sin()) * tp * (tp * x).cos()).abs());
                }
            }
            e
        };
        let (e1, e2) = (err(32), err(64));
        let p = (e1 / e2).log2();
        assert!(p > 1.8, "errors {e1:.3e} {e2:.3e} order {p:.2}");
    }

    /// `(u . grad) u` of a 2-D field with both components varying in both directions, against
    /// the exact value on every unknown (x-faces: `u u_x + v u_y`; y-faces: `u v_x + v v_y`),
    /// periodic in x between free-slip walls (u even and v zero at them): second order.
    #[test]
    fn momentum_advection_converges_in_two_dimensions() {
        use std::f64::consts::PI;
        let (tp, p) = (2.0 * PI, PI);
        let u = |x: f64, y: f64| 0.2 + (tp * x).sin() * (p * y).cos();
        let v = |x: f64, y: f64| 0.3 * (tp * x).cos() * (p * y).sin();
        let ax = |x: f64, y: f64| {
            u(x, y) * tp * (tp * x).cos() * (p * y).cos()
                - v(x, y) * p * (tp * x).sin() * (p * y).sin()
        };
        let ay = |x: f64, y: f64| {
            -u(x, y) * 0.3 * tp * (tp * x).sin() * (p * y).sin()
                + v(x, y) * 0.3 * p * (tp * x).cos() * (p * y).cos()
        };
        let err = |n: usize| {
            let g = Grid::uniform(1.0, 1.0, n, n, true).unwrap();
            let bc = periodic_x();
            let dofs = FaceDofs::new(&g, &bc);
            let vel = FaceVelocity {
                x: XFaceField::from_fn(&g, u),
                y: YFaceField::from_fn(&g, v),
            };
            let a = momentum_advection(&g, &bc, &dofs, &vel, 0.0, Limiter::LaxWendroff);
            let (mut ex, mut ey) = (0.0f64, 0.0f64);
            for (d, f) in dofs.faces().enumerate() {
                match f {
                    DofFace::X { i, j } => ex = ex.max((a[d] - ax(g.x.node(i), g.y.c(j))).abs()),
                    DofFace::Y { i, j } => ey = ey.max((a[d] - ay(g.x.c(i), g.y.node(j))).abs()),
                }
            }
            (ex, ey)
        };
        let e: Vec<(f64, f64)> = [16, 32, 64].iter().map(|&n| err(n)).collect();
        let order = |a: f64, b: f64| (a / b).log2();
        let px: Vec<f64> = e.windows(2).map(|w| order(w[0].0, w[1].0)).collect();
        let py: Vec<f64> = e.windows(2).map(|w| order(w[0].1, w[1].1)).collect();
        println!("max errors {e:?}, orders x {px:.2?}, y {py:.2?}");
        assert!(
            px[1] > 1.8 && py[1] > 1.8,
            "errors {e:?}, orders {px:.2?} {py:.2?}"
        );
    }

    /// A packing (fraction 0.6, rows 0-3) under an empty region (rows 4-7) into which the
    /// (massless) solid phase above falls: with the phase's fraction, the advection of the
    /// packing's own velocity unknowns does not see the velocity of the phase above it (its
    /// momentum flux carries no mass); without it, the top row of the packing is driven toward it.
    /// First-order upwind, so that no limiter reaches across the interface through an outflow side.
    #[test]
    fn a_packing_is_not_advected_by_the_empty_phase_above_it() {
        let (g, bc) = periodic_box(8);
        let dofs = FaceDofs::new(&g, &bc);
        let frac = CellField::from_fn(&g, |_, y| if y < 0.5 { 0.6 } else { 0.0 });
        let base = |g: &Grid| {
            let mut u = FaceVelocity {
                x: XFaceField::from_fn(g, |x, y| 0.1 * (6.0 * x).sin() + 0.05 * y),
                y: YFaceField::from_fn(g, |x, y| -0.02 - 0.01 * (6.0 * x).cos() * y),
            };
            for i in 0..g.nx() {
                u.y[g.yface(i, 0)] = 0.0;
                u.y[g.yface(i, g.ny())] = 0.0;
            }
            u
        };
        let u_a = base(&g);
        // the same field with other velocities in the empty region (the interface faces kept)
        let mut u_b = u_a.clone();
        for j in 4..g.ny() {
            for i in 0..g.nfx() {
                u_b.x[g.xface(i, j)] = 0.7 * ((i * j) as f64).sin();
            }
        }
        for j in 5..g.ny() {
            for i in 0..g.nx() {
                u_b.y[g.yface(i, j)] = -0.3 - 0.1 * (i as f64).cos();
            }
        }
        let heavy = |f: &DofFace| match *f {
            DofFace::X { j, .. } => j <= 3,
            DofFace::Y { j, .. } => j <= 3,
        };
        for (weighted, should_match) in [(true, true), (false, false)] {
            let fr = weighted.then_some(&frac);
            let a = momentum_advection_of_phase(&g, &bc, &dofs, &u_a, 0.0, Limiter::Upwind, fr);
            let b = momentum_advection_of_phase(&g, &bc, &dofs, &u_b, 0.0, Limiter::Upwind, fr);
            let diff = dofs
                .faces()
                .enumerate()
                .filter(|(_, f)| heavy(f))
                .map(|(d, _)| (a[d] - b[d]).abs())
                .fold(0.0, f64::max);
            if should_match {
                assert!(
                    diff < 1e-15,
                    "weighted: the packing felt the empty phase ({diff:.3e})"
                );
            } else {
                assert!(diff > 1e-3, "unweighted: expected the leak, got {diff:.3e}");
            }
        }
    }

    /// A uniform fraction changes nothing: the weights are all one.
    #[test]
    fn a_uniform_fraction_gives_the_single_phase_advection() {
        let (g, bc) = periodic_box(8);
        let dofs = FaceDofs::new(&g, &bc);
        let mut u = rotation(&g);
        u.x.as_mut_slice()
            .iter_mut()
            .enumerate()
            .for_each(|(k, v)| *v += 0.01 * k as f64);
        let frac = CellField::from_fn(&g, |_, _| 0.4);
        let a = momentum_advection(&g, &bc, &dofs, &u, 0.01, Limiter::VanLeer);
        let b =
            momentum_advection_of_phase(&g, &bc, &dofs, &u, 0.01, Limiter::VanLeer, Some(&frac));
        assert_eq!(a, b);
    }
}
