//! Shape quantities of a collapse: the deposit (003 section 3.3, figure 5b), the centre-of-mass
//! models (003 eq. 3.1), the time scales T_i and T_v and the arrest numbers of the run's own
//! diagnostics (run-out r and T_95, as summary.json has them). Definitions: [`crate::analysis`].

use crate::diagnostics::{ArrestTracker, first_crossing, front_one_grain, plateau_end};
use crate::grid::Grid;

/// Largest flat top of a deposit called triangular, as a fraction of its length L_f (plus the
/// first column's width).
pub const TRIANGLE_MAX_TOP: f64 = 0.05;

/// Lowest height, as a fraction of H_f, of the part of the deposit where the top slope
/// tan(alpha_t) is measured (the upper half).
pub const TOP_SLOPE_FROM: f64 = 0.5;

/// The shape 003 sketches in figure 5b.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// the highest point at the wall (L_b = 0)
    Triangular,
    /// a flat top from the wall to L_b, then a slope to the front
    Trapezoidal,
}

/// The deposit of a profile h(x) (lengths from the left wall, in the scene's units).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Deposit {
    pub shape: Shape,
    /// L_f: the one-grain front (h = d) from the left wall
    pub l_f: f64,
    /// H_f: the largest h
    pub h_f: f64,
    /// L_b: end of the flat top, the kink where the slope line through the first column below
    /// the flat top (h < 0.98 H_f) meets h = H_f, with that line's slope tan(alpha_t)
    pub l_b: f64,
    /// the mean slope H_f / (L_f - L_b) (L_b about 0 for a triangle)
    pub tan_alpha: f64,
    /// the largest slope of the upper half of the deposit (h >= H_f/2), least-squares over
    /// windows of max(4 d, 4 dx) ([`top_slope`])
    pub tan_alpha_t: f64,
    /// h at the wall (the first column)
    pub h_wall: f64,
}

/// Width of the windows of [`top_slope`], in grain diameters and in columns (the larger).
pub const TOP_SLOPE_WINDOW_D: f64 = 4.0;
pub const TOP_SLOPE_WINDOW_CELLS: f64 = 4.0;

/// The largest slope of the upper part of `h` (h >= `TOP_SLOPE_FROM` max h): the steepest
/// least-squares slope `-dh/dx` over windows of columns `[x_i, x_i + w]`,
/// `w = max(4 d, 4 dx_i)`, lying wholly in that part (at least 3 columns); NaN without one. A
/// window rather than a chord: the surface of a transported-phi pile carries a one-cell
/// odd-even ripple that a two-column chord would take for slope.
pub fn top_slope(grid: &Grid, h: &[f64], d: f64) -> f64 {
    let hmax = h.iter().copied().fold(0.0, f64::max);
    let lo = TOP_SLOPE_FROM * hmax;
    let mut best = f64::NAN;
    for i in 0..h.len() {
        if h[i] < lo {
            continue;
        }
        let w = (TOP_SLOPE_WINDOW_D * d).max(TOP_SLOPE_WINDOW_CELLS * grid.x.w(i));
        let end = (i..h.len())
            .take_while(|&k| grid.x.c(k) - grid.x.c(i) <= w * (1.0 + 1e-12))
            .last()
            .unwrap_or(i);
        if end < i + 2 || (i..=end).any(|k| h[k] < lo) {
            continue;
        }
        let n = (end - i + 1) as f64;
        let mx = (i..=end).map(|k| grid.x.c(k)).sum::<f64>() / n;
        let my = (i..=end).map(|k| h[k]).sum::<f64>() / n;
        let sxy: f64 = (i..=end).map(|k| (grid.x.c(k) - mx) * (h[k] - my)).sum();
        let sxx: f64 = (i..=end).map(|k| (grid.x.c(k) - mx).powi(2)).sum();
        let s = -sxy / sxx;
        if best.is_nan() || s > best {
            best = s;
        }
    }
    best
}

/// The deposit of the profile `h` (per column, [`crate::diagnostics::layer_thickness`]) for
/// grains of diameter `d`.
pub fn deposit(grid: &Grid, h: &[f64], d: f64) -> Deposit {
    let x0 = grid.x.node(0);
    let l_f = front_one_grain(grid, h, d) - x0;
    let h_f = h.iter().copied().fold(0.0, f64::max);
    let tan_alpha_t = top_slope(grid, h, d);
    // the first column below the flat top of diagnostics::plateau_end (h < 0.98 H_f)
    let top_end = plateau_end(grid, h);
    let below = (0..h.len()).find(|&i| grid.x.c(i) > top_end);
    let c0 = grid.x.c(0) - x0;
    let l_b = match below {
        Some(k) if tan_alpha_t > 0.0 => {
            (grid.x.c(k) - x0 - (h_f - h[k]) / tan_alpha_t).clamp(c0, grid.x.c(k) - x0)
        }
        _ => top_end - x0,
    };
    let shape = if l_b <= TRIANGLE_MAX_TOP * l_f + grid.x.w(0) {
        Shape::Triangular
    } else {
        Shape::Trapezoidal
    };
    Deposit {
        shape,
        l_f,
        h_f,
        l_b,
        tan_alpha: h_f / (l_f - l_b),
        tan_alpha_t,
        h_wall: h.first().copied().unwrap_or(f64::NAN),
    }
}

/// The trapezoidal model of 003 eq. 3.1a with its constant: a column that keeps its height H_i
/// and area, a flat top to L_b and a straight slope to L, `L_b + L = 2 L_i`, has
/// `(2 Y_g - H_i)/H_i = -sqrt(xi / 3)` with `xi = (2 X_g - L_i)/L_i` in [0, 1/3] (NaN outside:
/// at xi = 1/3 the flat top is gone and the shape is the triangle of height H_i and base 2 L_i).
pub fn com_trapezoid(xi: f64) -> f64 {
    if (0.0..=1.0 / 3.0).contains(&xi) {
        -(xi / 3.0).sqrt()
    } else {
        f64::NAN
    }
}

/// The triangular model of 003 eq. 3.1b with its constant: a right triangle of height H at the
/// wall and base L with the column's area, `H L = 2 H_i L_i`, has `X_g = L/3`, `Y_g = H/3`, so
/// `(2 Y_g / H_i)(2 X_g / L_i) = 8/9`, i.e. `(2 Y_g - H_i)/H_i = (8/9) / (1 + xi) - 1`
/// (NaN for xi <= -1). It meets the trapezoidal model at xi = 1/3.
pub fn com_triangle(xi: f64) -> f64 {
    if xi > -1.0 {
        8.0 / 9.0 / (1.0 + xi) - 1.0
    } else {
        f64::NAN
    }
}

/// Time scales of 003 section 3.3: `T_i = sqrt(2 rho_p H_i / (Delta_rho g))` and, with a fluid,
/// `T_v = 18 eta H_i / (Delta_rho g d^2)`; `St` of 003 eq. 2.9.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct TimeScales {
    pub t_i: f64,
    /// NaN for a dry run (the ambient air of the one-velocity model exerts no drag)
    pub t_v: f64,
    /// `St = (rho_p Delta_rho g d^3)^(1/2) / (18 sqrt(2) eta)`; NaN for a dry run
    pub st: f64,
}

impl TimeScales {
    pub fn new(rho_s: f64, rho_f: f64, eta: f64, d: f64, g: f64, h_i: f64, fluid: bool) -> Self {
        let drho = rho_s - rho_f;
        let t_i = (2.0 * rho_s * h_i / (drho * g)).sqrt();
        let (t_v, st) = if fluid {
            (
                18.0 * eta * h_i / (drho * g * d * d),
                (rho_s * drho * g * d.powi(3)).sqrt() / (18.0 * 2f64.sqrt() * eta),
            )
        } else {
            (f64::NAN, f64::NAN)
        };
        Self { t_i, t_v, st }
    }
}

/// The arrest of the run from its per-step diagnostics, with the definitions of summary.json
/// ([`crate::diagnostics`]): `t_stop` the first time after the kinetic-energy peak with E below
/// 1 % of the peak, `r = (x_f(t_stop) - x_0 - L_i)/L_i`, `T_95` the first time the front covers
/// 95 % of that run-out.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Arrest {
    pub e_kin_peak: f64,
    pub t_e_kin_peak: f64,
    /// NaN when the run did not stop
    pub t_stop: f64,
    pub runout: f64,
    /// H_f / L_i at t_stop
    pub h_f_over_l_i: f64,
    pub t95: f64,
}

/// Fraction of the kinetic-energy peak below which the collapse has stopped (as the run loop).
pub const ARREST_FRACTION: f64 = 0.01;

/// [`Arrest`] from the series t, x_f (absolute), h_max and E_kin of diagnostics.csv.
pub fn arrest(t: &[f64], x_f: &[f64], h_max: &[f64], e_kin: &[f64], x0: f64, l_i: f64) -> Arrest {
    let mut tr = ArrestTracker::new(ARREST_FRACTION);
    for k in 0..t.len() {
        tr.update(t[k], e_kin[k], x_f[k], &[h_max[k]]);
    }
    let mut a = Arrest {
        e_kin_peak: tr.peak,
        t_e_kin_peak: tr.t_peak,
        t_stop: f64::NAN,
        runout: f64::NAN,
        h_f_over_l_i: f64::NAN,
        t95: f64::NAN,
    };
    if let Some((ts, xf, hmax, _)) = tr.arrest {
        let front: Vec<f64> = x_f.iter().map(|x| x - x0 - l_i).collect();
        a.t_stop = ts;
        a.runout = (xf - x0 - l_i) / l_i;
        a.h_f_over_l_i = hmax / l_i;
        a.t95 = first_crossing(t, &front, 0.95 * (xf - x0 - l_i));
    }
    a
}
