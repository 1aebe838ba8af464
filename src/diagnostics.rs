//! Diagnostics of a run: per-step quantities and the collapse metrics.
//!
//! Definitions (MODEL.md section 4; 003 section 3):
//! * layer thickness `h(x) = int phi dy / phi_deposit`, column by column;
//! * front `x_f`: the farthest point where the layer is at least one grain thick (`h >= d`), the
//!   crossing located by linear interpolation of `h` between cell centres; a continuum says
//!   nothing reliable below one grain;
//! * outermost trace `x_trace`: the extent of the best-filled row, `max_j sum_i phi dx / phi_deposit`
//!   (the definition of the Gerris post-processing), reported beside `x_f`;
//! * height at the wall: `h` of the first column; `H` the largest `h`;
//! * centre of mass `(X_g, Y_g)` of the grains, kinetic energy `E = sum rho_s phi |u|^2/2 dA`;
//! * run-out `r = (L_f - L_i)/L_i` with `L_f = x_f - x_0`; `t_stop` the first time after the
//!   kinetic-energy peak at which `E` falls below 1 % of the peak (a two-phase run: the grains'
//!   kinetic energy of its face masses, `E_kin_solid`); `t95` the first time the front
//!   covers 95 % of the run-out at `t_stop`; the deposit slope `tan(alpha) = H_f / (L_f - L_b)`,
//!   `L_b` the end of the flat top (the largest x with `h >= 0.98 H_f`; near 0 for a triangle).

use crate::field::{CellField, FaceVelocity};
use crate::grid::Grid;
use crate::operators::velocity_c;

/// Layer thickness per column.
pub fn layer_thickness(grid: &Grid, phi: &CellField, phi_deposit: f64) -> Vec<f64> {
    (0..grid.nx())
        .map(|i| {
            (0..grid.ny())
                .map(|j| phi.at(i, j) * grid.y.w(j))
                .sum::<f64>()
                / phi_deposit
        })
        .collect()
}

/// The farthest x where `h >= d` (linear interpolation between cell centres); NaN if nowhere.
pub fn front_one_grain(grid: &Grid, h: &[f64], d: f64) -> f64 {
    let Some(i) = h.iter().rposition(|&v| v >= d) else {
        return f64::NAN;
    };
    if i + 1 < h.len() {
        let (h0, h1) = (h[i], h[i + 1]);
        let (x0, x1) = (grid.x.c(i), grid.x.c(i + 1));
        x0 + (h0 - d) / (h0 - h1) * (x1 - x0)
    } else {
        grid.x.node(grid.nx())
    }
}

/// Extent of the best-filled row (the outermost trace of grains).
pub fn trace_extent(grid: &Grid, phi: &CellField, phi_deposit: f64) -> f64 {
    let x0 = grid.x.node(0);
    (0..grid.ny())
        .map(|j| {
            (0..grid.nx())
                .map(|i| phi.at(i, j) * grid.x.w(i))
                .sum::<f64>()
                / phi_deposit
        })
        .fold(0.0, f64::max)
        + x0
}

/// End of the flat top of a deposit: the largest x (cell centre) where `h >= 0.98 max h`.
pub fn plateau_end(grid: &Grid, h: &[f64]) -> f64 {
    let hmax = h.iter().copied().fold(0.0, f64::max);
    match h.iter().rposition(|&v| v >= 0.98 * hmax) {
        Some(i) => grid.x.c(i),
        None => grid.x.node(0),
    }
}

/// Integral quantities of the grains.
#[derive(Clone, Copy, Debug, Default)]
pub struct GrainMoments {
    /// grain mass per unit depth (kg/m)
    pub mass: f64,
    pub x_g: f64,
    pub y_g: f64,
    /// kinetic energy of the grains per unit depth (J/m)
    pub e_kin: f64,
    /// potential energy rho_s phi |g| y (J/m) relative to y = 0
    pub e_pot: f64,
}

pub fn grain_moments(
    grid: &Grid,
    phi: &CellField,
    u: &FaceVelocity,
    rho_s: f64,
    g: f64,
) -> GrainMoments {
    let (ux, uy) = velocity_c(grid, u);
    let mut m = GrainMoments::default();
    let (mut sx, mut sy) = (0.0, 0.0);
    for j in 0..grid.ny() {
        let y = grid.y.c(j);
        for i in 0..grid.nx() {
            let k = grid.cell(i, j);
            let dm = rho_s * phi[k] * grid.area(i, j);
            m.mass += dm;
            sx += dm * grid.x.c(i);
            sy += dm * y;
            m.e_kin += 0.5 * dm * (ux[k] * ux[k] + uy[k] * uy[k]);
            m.e_pot += dm * g * y;
        }
    }
    if m.mass > 0.0 {
        m.x_g = sx / m.mass;
        m.y_g = sy / m.mass;
    }
    m
}

/// The Picard passes' convergence over a run, as restart-safe totals: the steps counted, those
/// whose passes ended with their last relative change at or above `numerics.picard_tol`, the
/// largest last change and the sum of the logarithms of the last changes (for their geometric
/// mean). Only steps that may take more than one pass count: one pass claims no convergence.
/// In summary.json as `picard_unconverged_steps`, `picard_change_max`, `picard_change_geomean`.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PicardStats {
    pub steps: u64,
    pub unconverged: u64,
    pub change_max: f64,
    pub log_change_sum: f64,
    /// the inexact passes (`numerics.picard_forcing`; `picard_forced_passes` in summary.json)
    #[serde(default)]
    pub forced: u64,
    /// the projections repeated on a capped final pass to cut its tensions
    /// (`picard_cut_projections` in summary.json)
    #[serde(default)]
    pub cut: u64,
}

impl PicardStats {
    /// One accepted step whose passes ended with the relative change `change`.
    pub fn add(&mut self, change: f64, max_iters: usize, tol: f64) {
        if max_iters <= 1 || !change.is_finite() {
            return;
        }
        self.steps += 1;
        if change >= tol {
            self.unconverged += 1;
        }
        self.change_max = self.change_max.max(change);
        // an exactly converged pass (change 0) counts as the smallest positive number
        self.log_change_sum += change.max(f64::MIN_POSITIVE).ln();
    }

    /// The geometric mean of the last changes (0 without a counted step).
    pub fn geomean(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            (self.log_change_sum / self.steps as f64).exp()
        }
    }
}

/// The arrest of a collapse, tracked online: the first time after the kinetic-energy peak at
/// which the energy falls below `fraction` of the peak, with the state's numbers at that time.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ArrestTracker {
    pub fraction: f64,
    pub peak: f64,
    pub t_peak: f64,
    /// (t, x_f, H, h profile) at the candidate arrest time
    pub arrest: Option<(f64, f64, f64, Vec<f64>)>,
    /// the start of the present span below `fraction` of the peak (None while above it): for
    /// `collapse.stop_after_rest`, stricter than `arrest`, which a rise that stays below the
    /// peak does not clear
    #[serde(default)]
    pub rest_since: Option<f64>,
}

impl ArrestTracker {
    pub fn new(fraction: f64) -> Self {
        Self {
            fraction,
            ..Default::default()
        }
    }
    pub fn update(&mut self, t: f64, e: f64, x_f: f64, h: &[f64]) {
        if e > self.peak {
            self.peak = e;
            self.t_peak = t;
            self.arrest = None;
        } else if self.arrest.is_none() && e < self.fraction * self.peak {
            let hmax = h.iter().copied().fold(0.0, f64::max);
            self.arrest = Some((t, x_f, hmax, h.to_vec()));
        }
        if self.peak > 0.0 && e < self.fraction * self.peak {
            self.rest_since.get_or_insert(t);
        } else {
            self.rest_since = None;
        }
    }

    /// How long the run has been below `fraction` of the peak without a break, at time `t`.
    pub fn at_rest_for(&self, t: f64) -> f64 {
        self.rest_since.map_or(0.0, |t0| t - t0)
    }
}

/// First time at which the series `x(t) - x0` reaches `target`, linearly interpolated; NaN if never.
pub fn first_crossing(t: &[f64], x: &[f64], target: f64) -> f64 {
    for k in 0..x.len() {
        if x[k] >= target {
            if k == 0 {
                return t[0];
            }
            let (x0, x1) = (x[k - 1], x[k]);
            return t[k - 1] + (target - x0) / (x1 - x0) * (t[k] - t[k - 1]);
        }
    }
    f64::NAN
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picard_stats_count_the_unconverged_steps_and_their_geometric_mean() {
        let mut p = PicardStats::default();
        // one pass allowed: no claim of convergence, not counted
        p.add(0.5, 1, 1e-6);
        assert_eq!(p, PicardStats::default());
        assert_eq!(p.geomean(), 0.0);
        p.add(1e-4, 4, 1e-6);
        p.add(1e-8, 4, 1e-6);
        p.add(1e-6, 4, 1e-6); // at the tolerance: not below it
        p.add(f64::NAN, 4, 1e-6);
        assert_eq!((p.steps, p.unconverged), (3, 2));
        assert_eq!(p.change_max, 1e-4);
        assert!((p.geomean() / 1e-6 - 1.0).abs() < 1e-12, "{}", p.geomean());
        // an exact pass pulls the mean to the floor, not to NaN
        p.add(0.0, 4, 1e-6);
        assert!(p.geomean() > 0.0 && p.geomean() < 1e-70);
    }

    #[test]
    fn front_and_thickness_of_a_wedge() {
        // a triangle h = 1 - x on [0, 1], resolved by 100 cells in x and 200 in y
        let g = Grid::uniform(2.0, 1.0, 100, 200, false).unwrap();
        let phi = CellField::from_fn(&g, |x, y| if y < 1.0 - x { 0.6 } else { 0.0 });
        let h = layer_thickness(&g, &phi, 0.6);
        let xf = front_one_grain(&g, &h, 0.1);
        assert!((xf - 0.9).abs() < 0.01, "front {xf}");
        let tr = trace_extent(&g, &phi, 0.6);
        assert!((tr - 1.0).abs() < 0.02, "trace {tr}");
        assert!(front_one_grain(&g, &h, 5.0).is_nan());
    }

    #[test]
    fn arrest_is_after_the_peak() {
        let mut a = ArrestTracker::new(0.01);
        let es = [0.0, 0.5, 1.0, 0.5, 0.2, 0.009, 0.001];
        for (k, e) in es.iter().enumerate() {
            a.update(k as f64, *e, k as f64, &[1.0]);
        }
        assert_eq!(a.arrest.as_ref().unwrap().0, 5.0);
        assert!((first_crossing(&[0.0, 1.0, 2.0], &[0.0, 1.0, 2.0], 1.5) - 1.5).abs() < 1e-15);
    }
}
