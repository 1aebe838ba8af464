//! The static and the moving regions of a collapse (003 sections 4.1-4.2: `h_s`, the domains
//! A_D and A_Dt), averages over the moving region and the split of the collapse into the
//! stages (.0), (.i), (.ii). Definitions and thresholds: [`crate::analysis`].

use super::rheology::local;
use super::run_dir::{Constants, Fields, GRAIN_CELL_FRACTION};
use crate::diagnostics::first_crossing;
use crate::grid::Grid;

/// Change of `<phi>` (absolute) below which it counts as constant in the stage split.
pub const PHI_TOL: f64 = 1e-3;

/// Fraction of the largest `<K>` whose first crossing ends the stage (.0).
pub const STAGE_0_FRACTION: f64 = 0.1;

/// A cell holds grains: `phi >= GRAIN_CELL_FRACTION phi_deposit`.
#[inline]
pub fn is_grain(phi: f64, phi_deposit: f64) -> bool {
    phi >= GRAIN_CELL_FRACTION * phi_deposit
}

/// The static cells of a snapshot: grain cells slower than `v_thr`.
pub fn static_cells(phi: &[f64], speed: &[f64], phi_deposit: f64, v_thr: f64) -> Vec<bool> {
    phi.iter()
        .zip(speed)
        .map(|(&p, &s)| is_grain(p, phi_deposit) && s < v_thr)
        .collect()
}

/// `h_s` per column: the top of the static cells that stand on the bed without a gap
/// (measured from the bottom of the domain).
pub fn static_height(grid: &Grid, stat: &[bool]) -> Vec<f64> {
    let y0 = grid.y.node(0);
    (0..grid.nx())
        .map(|i| {
            let top = (0..grid.ny())
                .find(|&j| !stat[grid.cell(i, j)])
                .unwrap_or(grid.ny());
            grid.y.node(top) - y0
        })
        .collect()
}

/// A cell away from the boundaries: not next to the left, right or bottom wall, its centre more
/// than `2 d` from each of them, and at least `max(d, dy_j)` below the free surface `y_0 + h_i`.
pub fn interior(grid: &Grid, i: usize, j: usize, h: &[f64], d: f64) -> bool {
    let (nx, _) = (grid.nx(), grid.ny());
    if i == 0 || j == 0 || i + 1 >= nx {
        return false;
    }
    let (x0, x1) = grid.x.range();
    let y0 = grid.y.node(0);
    let (xc, yc) = (grid.x.c(i), grid.y.c(j));
    xc - x0 > 2.0 * d
        && x1 - xc > 2.0 * d
        && yc - y0 > 2.0 * d
        && yc - y0 <= h[i] - d.max(grid.y.w(j))
}

/// The cells of the moving region above `h_s`: interior grain cells whose centre lies above
/// `y_0 + h_s(x_i)` (003's A_D with the static height of [0, T_95], A_Dt with that of the
/// snapshot).
pub fn region(
    grid: &Grid,
    phi: &[f64],
    h: &[f64],
    h_s: &[f64],
    d: f64,
    phi_dep: f64,
) -> Vec<usize> {
    let y0 = grid.y.node(0);
    let mut out = Vec::new();
    for j in 0..grid.ny() {
        for (i, &hs) in h_s.iter().enumerate() {
            let k = grid.cell(i, j);
            if is_grain(phi[k], phi_dep) && grid.y.c(j) - y0 > hs && interior(grid, i, j, h, d) {
                out.push(k);
            }
        }
    }
    out
}

/// Area-weighted averages over a region of one snapshot; the numbers and mu over the cells where
/// they are defined (p_s > 0, gammadot > 0), phi over all. NaN over an empty region (the numbers:
/// 0, nothing flows).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Averages {
    pub t: f64,
    pub area: f64,
    pub cells: usize,
    pub phi: f64,
    pub mu: f64,
    pub i: f64,
    pub j: f64,
    pub k: f64,
}

pub fn averages(grid: &Grid, f: &Fields, cells: &[usize], c: &Constants) -> Averages {
    let (mut a, mut aphi) = (0.0, 0.0);
    let (mut an, mut mu, mut ii, mut jj, mut kk) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let nx = grid.nx();
    for &k in cells {
        let da = grid.area(k % nx, k / nx);
        a += da;
        aphi += da * f.phi[k];
        if let Some(l) = local(f, k, c) {
            an += da;
            mu += da * l.mu;
            ii += da * l.i;
            jj += da * l.j;
            kk += da * l.k;
        }
    }
    let num = |s: f64| if an > 0.0 { s / an } else { 0.0 };
    Averages {
        t: f.t,
        area: a,
        cells: cells.len(),
        phi: if a > 0.0 { aphi / a } else { f64::NAN },
        mu: if an > 0.0 { mu / an } else { f64::NAN },
        i: num(ii),
        j: num(jj),
        k: num(kk),
    }
}

/// The stages of 003 section 4.2 from `<K>(t)` and `<phi>(t)` over the moving region.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Stages {
    /// largest `<K>` and its time
    pub k_peak: f64,
    pub t_k_peak: f64,
    /// end of (.0): the first time `<K>` reaches `STAGE_0_FRACTION` of its peak
    pub t_0: f64,
    /// whether (.0) is a stage of its own: `t_0 > t_k_peak / 2` (a delay before a sudden rise),
    /// with a sample before `t_0`
    pub stage_0: bool,
    /// start of the resting stage (.ii)
    pub t_ii: f64,
    /// which criterion gave `t_ii`
    pub criterion: String,
}

impl Stages {
    /// "0", "i" or "ii" at time `t` ("" when undefined).
    pub fn label(&self, t: f64) -> &'static str {
        if !self.t_ii.is_finite() {
            ""
        } else if self.stage_0 && t < self.t_0 {
            "0"
        } else if t < self.t_ii {
            "i"
        } else {
            "ii"
        }
    }
}

/// Split the series `t`, `<K>` (0 where the region is empty) and `<phi>` (NaN there). Without
/// `compressible` grains (a dry run, where phi is a marker and its changes are numerical) the
/// criteria on `<phi>` are not used.
pub fn stages(t: &[f64], k: &[f64], phi: &[f64], compressible: bool) -> Stages {
    let mut s = Stages {
        k_peak: f64::NAN,
        t_k_peak: f64::NAN,
        t_0: f64::NAN,
        stage_0: false,
        t_ii: f64::NAN,
        criterion: "no flow: <K> is never positive".into(),
    };
    let Some(m) = (0..k.len())
        .filter(|&i| k[i].is_finite())
        .max_by(|&a, &b| k[a].total_cmp(&k[b]))
    else {
        return s;
    };
    if k[m].is_nan() || k[m] <= 0.0 {
        return s;
    }
    s.k_peak = k[m];
    s.t_k_peak = t[m];
    s.t_0 = first_crossing(t, k, STAGE_0_FRACTION * k[m]);
    s.stage_0 = s.t_0 > 0.5 * s.t_k_peak && s.t_0 > t[0];
    let start = if s.stage_0 { s.t_0 } else { f64::NEG_INFINITY };
    let idx: Vec<usize> = (0..t.len())
        .filter(|&i| t[i] >= start && phi[i].is_finite())
        .collect();
    let p: Vec<f64> = idx.iter().map(|&i| phi[i]).collect();
    let n = p.len();
    let range = p.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - p.iter().copied().fold(f64::INFINITY, f64::min);
    let by_peak = |s: &mut Stages, why: &str| {
        s.t_ii = s.t_k_peak;
        s.criterion = format!(
            "peak of <K> (003 section 4.1: the resting stage is the interval of decreasing <K>); {why}"
        );
    };
    if !compressible {
        by_peak(&mut s, "incompressible grains (a dry run)");
        return s;
    }
    if n < 3 || range.is_nan() || range < PHI_TOL {
        by_peak(&mut s, &format!("<phi> varies by less than {PHI_TOL}"));
        return s;
    }
    let im = (0..n).min_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap_or(0);
    if im > 0 && im + 1 < n && p[0] - p[im] >= PHI_TOL && p[n - 1] - p[im] >= PHI_TOL {
        s.t_ii = t[idx[im]];
        s.criterion = "minimum of <phi> (003 section 4.2, dense: <phi> falls during (.i) and rises during (.ii))".into();
        return s;
    }
    let (lx, ly): (Vec<f64>, Vec<f64>) = idx
        .iter()
        .filter(|&&i| t[i] > 0.0)
        .map(|&i| (t[i].ln(), phi[i]))
        .unzip();
    match slope_break(&lx, &ly) {
        Some(b) => {
            s.t_ii = b.exp();
            s.criterion = "break of slope of <phi> against ln t, two-segment continuous least-squares fit (003 section 4.2, loose)".into();
        }
        None => by_peak(&mut s, "too few samples for the slope break of <phi>"),
    }
    s
}

/// The break `x_b` (one of the `x`, at least two points on each side) of the continuous
/// two-segment linear least-squares fit of `y(x)`; None with fewer than 5 points.
pub fn slope_break(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 5 {
        return None;
    }
    let mut best: Option<(f64, f64)> = None;
    for b in 2..n - 2 {
        let xb = x[b];
        let basis = |xv: f64| [1.0, (xv - xb).min(0.0), (xv - xb).max(0.0)];
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut r = nalgebra::Vector3::<f64>::zeros();
        for k in 0..n {
            let f = basis(x[k]);
            for p in 0..3 {
                r[p] += f[p] * y[k];
                for q in 0..3 {
                    a[(p, q)] += f[p] * f[q];
                }
            }
        }
        let Some(c) = a.lu().solve(&r) else { continue };
        let sse: f64 = (0..n)
            .map(|k| {
                let f = basis(x[k]);
                (c[0] * f[0] + c[1] * f[1] + c[2] * f[2] - y[k]).powi(2)
            })
            .sum();
        if best.is_none_or(|(s, _)| sse < s) {
            best = Some((sse, xb));
        }
    }
    best.map(|(_, xb)| xb)
}
