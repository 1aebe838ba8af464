//! Comparison of the continuum's binned curves with a DEM coarse-grained curve supplied as CSV.
//!
//! # The DEM file
//!
//! ```text
//! # free text (lines starting with # are comments)
//! #number=K
//! number,phi,mu,weight,phi_err,mu_err
//! 1e-4,0.590,0.26,1,0.004,0.02
//! ...
//! ```
//!
//! * one header line of column names, in any order: `number` (the dimensionless number, I, J or
//!   K), `phi`, `mu` (required), `weight` (>= 0, default 1), `phi_err`, `mu_err` (the one-sigma
//!   uncertainties of phi and mu, > 0); any other name is an error;
//! * which number `number` is: a comment line `#number=K` (or `I`, `J`) or `--dem-number`; when
//!   both are given they must agree;
//! * one row per point of the curve, every column filled: number > 0, phi in [0, 1], mu >= 0,
//!   all finite; the rows are sorted by the number on reading, and two rows with the same number
//!   are an error.
//!
//! Errors name the file, the line and the column.
//!
//! # The distance
//!
//! Over the bins of the continuum ([`super::rheology::Bin`], binned in the DEM's number) whose
//! abscissa `X_b` (the geometric mean of the bin's samples) lies in the DEM curve's range, the
//! DEM values are interpolated linearly in `log10 X` at `X_b`, and per bin
//! `dphi = phi_b - phi_DEM(X_b)`, `dmu = mu_b - mu_DEM(X_b)`. With weights
//! `w_b = n_b weight_DEM(X_b)` (n_b the bin's count):
//!
//! ```text
//!   rms_phi = sqrt( sum w_b dphi_b^2 / sum w_b )                                  (same for mu)
//!   chi_phi = sqrt( sum w_b (dphi_b / sigma_b)^2 / sum w_b ),
//!             sigma_b^2 = phi_err_DEM(X_b)^2 + phi_std_b^2 / n_b       (only with phi_err given)
//! ```
//!
//! `sigma_b` combines the DEM uncertainty with the standard error of the bin's mean.

use super::rheology::{Bin, NumberKind};
use crate::error::{Error, Result};
use crate::physics::closures::GranularRheology;
use std::path::{Path, PathBuf};

/// A DEM curve read from CSV.
#[derive(Clone, Debug)]
pub struct DemCurve {
    pub file: PathBuf,
    pub number: NumberKind,
    /// increasing
    pub x: Vec<f64>,
    pub phi: Vec<f64>,
    pub mu: Vec<f64>,
    pub weight: Option<Vec<f64>>,
    pub phi_err: Option<Vec<f64>>,
    pub mu_err: Option<Vec<f64>>,
    /// the comment lines (without `#`)
    pub comments: Vec<String>,
}

const COLUMNS: [&str; 6] = ["number", "phi", "mu", "weight", "phi_err", "mu_err"];

fn err(file: &Path, message: String) -> Error {
    Error::Input {
        file: file.to_path_buf(),
        message,
    }
}

/// Read a DEM curve; `number` (from `--dem-number`) names its number if the file does not.
pub fn read_dem(path: &Path, number: Option<NumberKind>) -> Result<DemCurve> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| err(path, format!("cannot read the DEM curve: {e}")))?;
    parse_dem(&text, path, number)
}

/// Parse the text of a DEM curve (see the module documentation).
pub fn parse_dem(text: &str, file: &Path, number: Option<NumberKind>) -> Result<DemCurve> {
    let mut comments = Vec::new();
    let mut from_file: Option<(NumberKind, usize)> = None;
    let mut header: Option<(Vec<String>, usize)> = None;
    let mut cols: Vec<Vec<f64>> = Vec::new();
    let mut lines_of_rows: Vec<usize> = Vec::new();
    for (ln0, raw) in text.lines().enumerate() {
        let ln = ln0 + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if let Some(c) = line.strip_prefix('#') {
            let c = c.trim();
            if let Some(v) = c.strip_prefix("number")
                && let Some(v) = v.trim_start().strip_prefix('=')
            {
                let k = NumberKind::parse(v).ok_or_else(|| {
                    err(
                        file,
                        format!(
                            "line {ln}: `#number={}`: the number must be I, J or K",
                            v.trim()
                        ),
                    )
                })?;
                from_file = Some((k, ln));
            }
            comments.push(c.to_string());
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        match &header {
            None => {
                let names: Vec<String> = fields.iter().map(|s| s.to_string()).collect();
                for (c, name) in names.iter().enumerate() {
                    if !COLUMNS.contains(&name.as_str()) {
                        return Err(err(
                            file,
                            format!(
                                "line {ln}, column {}: unknown column `{name}`, expected one of {}",
                                c + 1,
                                COLUMNS.map(|c| format!("`{c}`")).join(", ")
                            ),
                        ));
                    }
                    if names[..c].contains(name) {
                        return Err(err(
                            file,
                            format!("line {ln}, column {}: column `{name}` given twice", c + 1),
                        ));
                    }
                }
                for req in ["number", "phi", "mu"] {
                    if !names.iter().any(|n| n == req) {
                        return Err(err(
                            file,
                            format!(
                                "line {ln}: the header has no column `{req}` (required: `number`, `phi`, `mu`)"
                            ),
                        ));
                    }
                }
                cols = vec![Vec::new(); names.len()];
                header = Some((names, ln));
            }
            Some((names, _)) => {
                if fields.len() != names.len() {
                    return Err(err(
                        file,
                        format!(
                            "line {ln}: {} values, the header names {} columns",
                            fields.len(),
                            names.len()
                        ),
                    ));
                }
                for (c, (v, name)) in fields.iter().zip(names).enumerate() {
                    let x: f64 = v.parse().map_err(|_| {
                        err(
                            file,
                            format!(
                                "line {ln}, column {} (`{name}`): `{v}` is not a number",
                                c + 1
                            ),
                        )
                    })?;
                    let ok = x.is_finite()
                        && match name.as_str() {
                            "number" | "phi_err" | "mu_err" => x > 0.0,
                            "phi" => (0.0..=1.0).contains(&x),
                            _ => x >= 0.0,
                        };
                    if !ok {
                        let allowed = match name.as_str() {
                            "number" | "phi_err" | "mu_err" => "a finite number > 0",
                            "phi" => "in [0, 1]",
                            _ => "a finite number >= 0",
                        };
                        return Err(err(
                            file,
                            format!(
                                "line {ln}, column {} (`{name}`): {v}: must be {allowed}",
                                c + 1
                            ),
                        ));
                    }
                    cols[c].push(x);
                }
                lines_of_rows.push(ln);
            }
        }
    }
    let Some((names, _)) = header else {
        return Err(err(
            file,
            "no header line (expected `number,phi,mu[,weight,phi_err,mu_err]`)".into(),
        ));
    };
    if lines_of_rows.len() < 2 {
        return Err(err(
            file,
            format!(
                "{} data rows: a curve needs at least 2",
                lines_of_rows.len()
            ),
        ));
    }
    let number = match (from_file, number) {
        (Some((a, ln)), Some(b)) if a != b => {
            return Err(err(
                file,
                format!(
                    "line {ln}: `#number={}` disagrees with --dem-number {}",
                    a.name(),
                    b.name()
                ),
            ));
        }
        (Some((a, _)), _) => a,
        (None, Some(b)) => b,
        (None, None) => {
            return Err(err(
                file,
                "which number is `number`? add a comment line `#number=K` (or I, J) or pass --dem-number".into(),
            ));
        }
    };
    let col = |name: &str| {
        names
            .iter()
            .position(|n| n == name)
            .map(|c| cols[c].clone())
    };
    let mut order: Vec<usize> = (0..lines_of_rows.len()).collect();
    let x = col("number").unwrap_or_default();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    for w in order.windows(2) {
        if x[w[0]] == x[w[1]] {
            return Err(err(
                file,
                format!(
                    "lines {} and {}: the same number {} twice (a curve needs one value per number)",
                    lines_of_rows[w[0]], lines_of_rows[w[1]], x[w[0]]
                ),
            ));
        }
    }
    let sorted = |v: Vec<f64>| -> Vec<f64> { order.iter().map(|&i| v[i]).collect() };
    Ok(DemCurve {
        file: file.to_path_buf(),
        number,
        x: sorted(x.clone()),
        phi: sorted(col("phi").unwrap_or_default()),
        mu: sorted(col("mu").unwrap_or_default()),
        weight: col("weight").map(sorted),
        phi_err: col("phi_err").map(sorted),
        mu_err: col("mu_err").map(sorted),
        comments,
    })
}

impl DemCurve {
    /// Linear interpolation of `v` in log10 X at `x` (inside the curve's range).
    fn at(&self, v: &[f64], x: f64) -> f64 {
        let k = self
            .x
            .partition_point(|&a| a <= x)
            .clamp(1, self.x.len() - 1);
        let (a, b) = (self.x[k - 1].log10(), self.x[k].log10());
        let s = (x.log10() - a) / (b - a);
        v[k - 1] + s * (v[k] - v[k - 1])
    }
}

/// The comparison of one bin.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct BinDistance {
    pub x: f64,
    pub count: usize,
    pub phi: f64,
    pub phi_dem: f64,
    pub dphi: f64,
    pub mu: f64,
    pub mu_dem: f64,
    pub dmu: f64,
    pub weight: f64,
    /// NaN without `phi_err` / `mu_err`
    pub phi_sigma: f64,
    pub mu_sigma: f64,
}

/// The distance between the continuum and the DEM curve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DemDistance {
    pub file: String,
    pub number: NumberKind,
    /// the DEM curve's range of the number
    pub dem_range: [f64; 2],
    /// bins compared (inside the DEM range) and bins outside it
    pub bins_compared: usize,
    pub bins_outside: usize,
    pub rms_phi: f64,
    pub rms_mu: f64,
    /// normalised by the uncertainty (None without phi_err / mu_err)
    pub chi_phi: Option<f64>,
    pub chi_mu: Option<f64>,
    pub bins: Vec<BinDistance>,
}

/// The distance of `bins` (binned in `dem.number`) from `dem`.
pub fn distance(bins: &[Bin], dem: &DemCurve) -> DemDistance {
    let (lo, hi) = (dem.x[0], dem.x[dem.x.len() - 1]);
    let mut out = Vec::new();
    let mut outside = 0;
    for b in bins {
        if !(b.x >= lo * (1.0 - 1e-12) && b.x <= hi * (1.0 + 1e-12)) {
            outside += 1;
            continue;
        }
        let x = b.x.clamp(lo, hi);
        let n = b.count as f64;
        let w = n * dem.weight.as_ref().map_or(1.0, |w| dem.at(w, x));
        let sig = |e: &Option<Vec<f64>>, std: f64| {
            e.as_ref()
                .map_or(f64::NAN, |e| (dem.at(e, x).powi(2) + std * std / n).sqrt())
        };
        let (phi_dem, mu_dem) = (dem.at(&dem.phi, x), dem.at(&dem.mu, x));
        out.push(BinDistance {
            x: b.x,
            count: b.count,
            phi: b.phi,
            phi_dem,
            dphi: b.phi - phi_dem,
            mu: b.mu,
            mu_dem,
            dmu: b.mu - mu_dem,
            weight: w,
            phi_sigma: sig(&dem.phi_err, b.phi_std),
            mu_sigma: sig(&dem.mu_err, b.mu_std),
        });
    }
    let wsum: f64 = out.iter().map(|b| b.weight).sum();
    let mean = |f: &dyn Fn(&BinDistance) -> f64| {
        if wsum > 0.0 {
            (out.iter().map(|b| b.weight * f(b)).sum::<f64>() / wsum).sqrt()
        } else {
            f64::NAN
        }
    };
    DemDistance {
        file: dem.file.display().to_string(),
        number: dem.number,
        dem_range: [lo, hi],
        bins_compared: out.len(),
        bins_outside: outside,
        rms_phi: mean(&|b| b.dphi * b.dphi),
        rms_mu: mean(&|b| b.dmu * b.dmu),
        chi_phi: dem
            .phi_err
            .is_some()
            .then(|| mean(&|b| (b.dphi / b.phi_sigma).powi(2))),
        chi_mu: dem
            .mu_err
            .is_some()
            .then(|| mean(&|b| (b.dmu / b.mu_sigma).powi(2))),
        bins: out,
    }
}

/// The text of validation/collapse003/dem_fit_003.csv: 003's fitted equilibrium curves
/// (eq. 4.3, viscous plateau, [`GranularRheology::bougouin_2021_viscous`]) at
/// K = 10^(k/10), k = -60..0. A fit to DEM, not DEM data.
pub fn fit_003_csv() -> String {
    let r = GranularRheology::bougouin_2021_viscous();
    let mut s = String::from(
        "# A FIT TO DEM, NOT DEM DATA. The equilibrium rheology of Bougouin, Lacaze & Bonometti (2021,\n\
         # J. Fluid Mech.; paper 003) eq. 4.3 with the constants they fitted to their VANS/DEM collapses\n\
         # at St = 6e-3, phi_i = 0.57 (figure 7; MODEL.md section 4): phi = 0.592 - 0.18 sqrt(K),\n\
         # mu = 0.24 + 0.6 / (0.2 / sqrt(K) + 1), K = J + 0.65 I^2. No uncertainty is given (003 gives\n\
         # none as numbers). Written by jackson2d::analysis::dem::fit_003_csv; regenerate with\n\
         # JACKSON2D_WRITE_DEM_FIT=1 cargo test --release --test analysis dem_fit_file\n\
         #number=K\n\
         number,phi,mu\n",
    );
    for k in -60..=0 {
        let x = 10f64.powf(k as f64 / 10.0);
        let mut line = String::new();
        for (c, v) in [x, r.packing.phi_eq(x), r.friction.mu_eq(x)]
            .into_iter()
            .enumerate()
        {
            if c > 0 {
                line.push(',');
            }
            line.push_str(&format!("{v:.6e}"));
        }
        s.push_str(&line);
        s.push('\n');
    }
    s
}
