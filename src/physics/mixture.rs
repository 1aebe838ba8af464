//! The dry granular phase in its one-velocity limit (Lagree, Staron & Popinet 2011; MODEL.md
//! section 3 with one velocity): grains and the ambient fluid move together with the mixture
//! velocity `u`, `div u = 0`, density `rho = rho_s phi + rho_f (1 - phi)`.
//!
//! The granular pressure is the mixture pressure above the ambient (hydrostatic) one,
//! `p_s = max(p - p_amb(y), 0)`, `p_amb(y) = p_top + rho_f |g_y| (y_top - y)` (`p_top` the outlet's
//! pressure; in a closed domain, where the projection leaves the level free, the level that makes
//! `p - p_amb` vanish on average over the pure ambient, [`gauge_to_ambient`]), and the cell
//! viscosity blends the granular and the fluid ones by the granular fraction
//! `c = min(phi / phi_max, 1)`:
//!
//! ```text
//!   gammadot = sqrt(2 D':D'),   I = gammadot d / sqrt(p_s / rho_s),   mu = mu(I)
//!   eta_s = reg(mu p_s, gammadot)  (>= eta_f)
//!   stress (default):      eta = clamp(mu p_s / sqrt(gammadot^2 + gammadot_reg^2), c eta_min, c eta_max)
//!                                + (1 - c) eta_f
//!   arithmetic:            eta = c eta_s + (1 - c) eta_f
//!   harmonic:              1/eta = c/eta_s + (1 - c)/eta_f
//! ```
//!
//! The arithmetic rule is the one-velocity limit of Jackson's equations, where the solid and the
//! fluid stresses add at a point. The harmonic rule is the VOF choice of the Gerris set-up of
//! Lagree et al. (stresses in series across a sharp interface cell); with a transported volume
//! fraction that spreads a thin layer over two or three cells it leaves such a layer with almost
//! the fluid's viscosity, and the layer slides on without friction (validation/dry_collapse shows
//! the difference). Both tend to the same sharp-interface limit under refinement.
//!
//! The rheology is evaluated on the previous iterate (lagged) or by Picard iterations within the
//! step (see [`crate::timestepper`]).

use super::dimensionless::inertial_number;
use super::rheology::{Bingham, JopMuI, Regularisation};
use crate::field::CellField;
use crate::grid::Grid;

/// The ambient (or only) fluid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fluid {
    /// density (kg/m3)
    pub rho: f64,
    /// dynamic viscosity (Pa s); the plastic viscosity of a Bingham fluid
    pub eta: f64,
    /// a yield stress makes it a Bingham fluid
    pub bingham: Option<Bingham>,
}

impl Fluid {
    #[inline]
    pub fn viscosity(&self, gammadot: f64) -> f64 {
        match &self.bingham {
            Some(b) => b.viscosity(gammadot),
            None => self.eta,
        }
    }
}

/// A friction law of the granular phase, chosen by the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrictionLaw {
    /// mu(I) of Jop, Forterre & Pouliquen (2006)
    MuI(JopMuI),
}

/// How the granular and the fluid viscosities combine in a cell that holds both.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mixing {
    /// `eta = clamp(mu p_s / sqrt(gammadot^2 + gammadot_reg^2), c eta_min, c eta_max) + (1 - c) eta_f`:
    /// the frictional stress mu p_s counts in full wherever grains carry pressure, the
    /// regularisation bounds in proportion to the grains present
    #[default]
    Stress,
    /// `eta = c eta_s + (1 - c) eta_f`
    Arithmetic,
    /// `1/eta = c/eta_s + (1 - c)/eta_f` (stresses in series: the VOF rule of Gerris)
    Harmonic,
}

/// The granular phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grains {
    /// grain material density (kg/m3)
    pub rho_s: f64,
    /// grain diameter (m)
    pub d: f64,
    /// maximum volume fraction
    pub phi_max: f64,
    pub law: FrictionLaw,
    pub reg: Regularisation,
    pub mixing: Mixing,
}

/// The ambient hydrostatic pressure `p_amb(y) = p_top + rho_f |g_y| (y_top - y)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ambient {
    pub p_top: f64,
    pub y_top: f64,
    pub rho: f64,
    /// magnitude of the vertical gravity component (m/s2)
    pub g_y: f64,
}

impl Ambient {
    #[inline]
    pub fn pressure(&self, y: f64) -> f64 {
        self.p_top + self.rho * self.g_y * (self.y_top - y)
    }
}

/// Granular fraction below which a cell is pure ambient for [`gauge_to_ambient`].
pub const AMBIENT_FRACTION: f64 = 1e-6;

/// The level of the pressure in a closed domain. Without an outlet the projection fixes the
/// pressure only up to a constant (it pins the increment of cell 0, [`crate::pressure`]), while
/// the granular pressure `p - p_amb(y)` is measured from the ambient's hydrostatic pressure with
/// `p_top` at the top: left pinned, the level drifts with whatever happens at cell 0 (the bottom
/// corner of a column) and the grains' friction with it (the 003 column in its closed box ran
/// out 25 % short). The level is the one that makes the mean of `p - p_amb(y)` over the pure
/// ambient zero: `p <- p - mean_{phi < AMBIENT_FRACTION phi_max} (p - p_amb)`. A constant changes
/// no pressure gradient, so only the rheology sees it. Returns the shift (0 without an ambient
/// cell: a domain full of grains keeps its pinned level).
pub fn gauge_to_ambient(
    grid: &Grid,
    ambient: &Ambient,
    phi: &CellField,
    phi_max: f64,
    p: &mut CellField,
) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for j in 0..grid.ny() {
        let p_amb = ambient.pressure(grid.y.c(j));
        for i in 0..grid.nx() {
            let k = grid.cell(i, j);
            if phi[k] < AMBIENT_FRACTION * phi_max {
                sum += p[k] - p_amb;
                n += 1;
            }
        }
    }
    if n == 0 {
        return 0.0;
    }
    let shift = sum / n as f64;
    for v in p.as_mut_slice() {
        *v -= shift;
    }
    shift
}

/// The rheological state of every cell.
#[derive(Clone, Debug)]
pub struct RheologyFields {
    /// mixture viscosity (Pa s)
    pub eta: CellField,
    /// granular pressure (Pa)
    pub p_s: CellField,
    /// inertial number (capped at 1e6 where p_s = 0)
    pub inertial: CellField,
    /// friction coefficient mu(I) (0 outside the grains)
    pub mu: CellField,
    /// cells with grains (c > 1/2, p_s > 0) that flow (gammadot above 1 % of the largest shear
    /// rate in the grains) outside the well-posed range of mu(I), and all such flowing cells
    pub ill_posed_cells: usize,
    pub flowing_cells: usize,
}

impl RheologyFields {
    pub fn new(grid: &Grid) -> Self {
        Self {
            eta: CellField::zeros(grid),
            p_s: CellField::zeros(grid),
            inertial: CellField::zeros(grid),
            mu: CellField::zeros(grid),
            ill_posed_cells: 0,
            flowing_cells: 0,
        }
    }
}

/// Cap of the reported inertial number where the grains carry no pressure.
pub const I_CAP: f64 = 1e6;

/// Evaluate the mixture viscosity and the granular state from phi, the pressure and the shear rate.
pub fn evaluate(
    grid: &Grid,
    fluid: &Fluid,
    grains: Option<&Grains>,
    ambient: &Ambient,
    phi: &CellField,
    p: &CellField,
    gammadot: &CellField,
    out: &mut RheologyFields,
) {
    out.ill_posed_cells = 0;
    out.flowing_cells = 0;
    let mut gd_max: f64 = 0.0;
    if let Some(gr) = grains {
        for k in 0..phi.len() {
            if phi[k] > 0.5 * gr.phi_max {
                gd_max = gd_max.max(gammadot[k]);
            }
        }
    }
    let gd_flow = 1e-2 * gd_max;
    for j in 0..grid.ny() {
        let y = grid.y.c(j);
        let p_amb = ambient.pressure(y);
        for i in 0..grid.nx() {
            let k = grid.cell(i, j);
            let gd = gammadot[k];
            let eta_f = fluid.viscosity(gd);
            let Some(gr) = grains else {
                out.eta[k] = eta_f;
                continue;
            };
            let c = (phi[k] / gr.phi_max).clamp(0.0, 1.0);
            let ps = (p[k] - p_amb).max(0.0);
            out.p_s[k] = ps;
            if c <= 0.0 {
                out.eta[k] = eta_f;
                out.inertial[k] = 0.0;
                out.mu[k] = 0.0;
                continue;
            }
            let inum = inertial_number(gd, gr.d, ps, gr.rho_s);
            let (mu, well) = match gr.law {
                FrictionLaw::MuI(law) => (law.mu(inum), law.well_posed(inum)),
            };
            let eta_s = gr.reg.viscosity(mu * ps, gd).max(eta_f);
            out.eta[k] = match gr.mixing {
                Mixing::Stress => gr.reg.viscosity_scaled(mu * ps, gd, c) + (1.0 - c) * eta_f,
                Mixing::Arithmetic => c * eta_s + (1.0 - c) * eta_f,
                Mixing::Harmonic => 1.0 / (c / eta_s + (1.0 - c) / eta_f),
            };
            out.inertial[k] = inum.min(I_CAP);
            out.mu[k] = mu;
            if c > 0.5 && gd > gd_flow && ps > 0.0 {
                out.flowing_cells += 1;
                if !well {
                    out.ill_posed_cells += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gauge_takes_the_level_from_the_ambient_cells_only() {
        let g = Grid::uniform(1.0, 1.0, 4, 5, false).unwrap();
        let amb = Ambient {
            p_top: 0.0,
            y_top: 1.0,
            rho: 2.0,
            g_y: 3.0,
        };
        // grains in the lower two rows (whatever their pressure), ambient above it, all offset
        let phi = CellField::from_vec(&g, (0..20).map(|k| if k < 8 { 0.6 } else { 0.0 }).collect());
        let mut p = CellField::zeros(&g);
        for j in 0..5 {
            for i in 0..4 {
                let k = g.cell(i, j);
                p[k] = amb.pressure(g.y.c(j)) + 7.5 + if k < 8 { 100.0 * k as f64 } else { 0.0 };
            }
        }
        let before = p.clone();
        let shift = gauge_to_ambient(&g, &amb, &phi, 0.6, &mut p);
        assert!((shift - 7.5).abs() < 1e-12, "{shift}");
        for k in 0..20 {
            assert!((before[k] - p[k] - 7.5).abs() < 1e-12);
        }
        // no ambient cell: the level is kept
        let full = CellField::constant(&g, 0.6);
        assert_eq!(gauge_to_ambient(&g, &amb, &full, 0.6, &mut p), 0.0);
    }

    #[test]
    fn granular_viscosity_is_mu_p_over_gammadot_in_the_pile_and_fluid_outside() {
        let g = Grid::uniform(1.0, 1.0, 2, 2, false).unwrap();
        let fluid = Fluid {
            rho: 1e-3,
            eta: 1e-4,
            bingham: None,
        };
        let law = JopMuI {
            mu_s: 0.32,
            mu_2: 0.6,
            i_0: 0.4,
        };
        let gr = Grains {
            rho_s: 1.0,
            d: 0.05,
            phi_max: 1.0,
            law: FrictionLaw::MuI(law),
            reg: Regularisation {
                gammadot_reg: 0.0,
                eta_max: 10.0,
                eta_min: 0.0,
            },
            mixing: Mixing::Harmonic,
        };
        let amb = Ambient {
            p_top: 0.0,
            y_top: 1.0,
            rho: 0.0,
            g_y: 1.0,
        };
        let phi = CellField::from_vec(&g, vec![1.0, 0.0, 1.0, 0.0]);
        let p = CellField::constant(&g, 0.5);
        let gd = CellField::constant(&g, 2.0);
        let mut out = RheologyFields::new(&g);
        evaluate(&g, &fluid, Some(&gr), &amb, &phi, &p, &gd, &mut out);
        let i = 2.0 * 0.05 / 0.5f64.sqrt();
        assert!((out.eta[0] - law.mu(i) * 0.5 / 2.0).abs() < 1e-14);
        assert!((out.eta[1] - 1e-4).abs() < 1e-18);
        assert!((out.inertial[0] - i).abs() < 1e-14);
    }
}
