//! The coarse-grained rheology of the continuum fields (003 section 4): the local phi,
//! `mu = |tau_s| / p_s` (003 eq. 4.1), tan psi and the numbers I, J, K (003 eq. 4.2) per cell,
//! their log-binned averages, and the model curves of 003 eq. 4.3, 4.5 and 4.7 with the
//! constants fitted in 003 (MODEL.md section 4). Definitions: [`crate::analysis`].

use super::run_dir::{Constants, Fields};
use crate::physics::closures::{FrictionCurve, GranularRheology, OutOfEquilibrium, PackingCurve};
use crate::physics::dimensionless::{inertial_number, k_number, viscous_number};

/// Bins per decade of the number in the binned averages.
pub const BINS_PER_DECADE: usize = 4;

/// Which dimensionless number a curve is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum NumberKind {
    I,
    J,
    K,
}

impl NumberKind {
    pub const ALL: [NumberKind; 3] = [NumberKind::I, NumberKind::J, NumberKind::K];

    /// `I`, `J` or `K` (either case).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "I" | "i" => Some(Self::I),
            "J" | "j" => Some(Self::J),
            "K" | "k" => Some(Self::K),
            _ => None,
        }
    }
    pub fn name(&self) -> &'static str {
        match self {
            Self::I => "I",
            Self::J => "J",
            Self::K => "K",
        }
    }
}

/// The local rheology of one cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalRheology {
    pub phi: f64,
    /// `|tau_s| / p_s`
    pub mu: f64,
    pub tan_psi: f64,
    pub i: f64,
    pub j: f64,
    pub k: f64,
}

impl LocalRheology {
    pub fn number(&self, n: NumberKind) -> f64 {
        match n {
            NumberKind::I => self.i,
            NumberKind::J => self.j,
            NumberKind::K => self.k,
        }
    }
}

/// The local rheology of cell `k`; None where it is undefined (no contact, `p_s <= 0` or
/// `gammadot <= 0`, or a value that is not finite). The numbers are recomputed from `shear_rate`, the granular
/// pressure and the scene's constants ([`crate::physics::dimensionless`]).
pub fn local(f: &Fields, k: usize, c: &Constants) -> Option<LocalRheology> {
    let (gd, p) = (f.gammadot[k], f.p_s[k]);
    if !(f.contact[k] && p > 0.0 && gd > 0.0) {
        return None;
    }
    let i = inertial_number(gd, c.d, p, c.rho_s);
    let j = viscous_number(gd, c.eta_f, p);
    let l = LocalRheology {
        phi: f.phi[k],
        mu: f.tau[k] / p,
        tan_psi: f.tan_psi[k],
        i,
        j,
        k: k_number(j, i, c.alpha),
    };
    [l.phi, l.mu, l.tan_psi, l.i, l.j, l.k]
        .iter()
        .all(|v| v.is_finite())
        .then_some(l)
}

/// One coarse-grained sample: a cell of the moving region at a sampling time.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    /// faster than the moving threshold at that time
    pub moving: bool,
    pub local: LocalRheology,
}

/// Averages of the samples whose number falls in `[lo, hi)`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Bin {
    pub lo: f64,
    pub hi: f64,
    /// geometric mean of the samples' numbers (where the bin's averages are placed)
    pub x: f64,
    pub count: usize,
    pub phi: f64,
    pub phi_std: f64,
    pub mu: f64,
    pub mu_std: f64,
    pub tan_psi: f64,
    pub tan_psi_std: f64,
    /// `mu - tan psi` (003 eq. 4.5)
    pub mu_minus_tan_psi: f64,
    pub mu_minus_tan_psi_std: f64,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Log bins of `per_decade` per decade, edges `10^(k / per_decade)`: the count, the mean and the
/// (population) standard deviation of phi, mu, tan psi and mu - tan psi of the samples of each
/// non-empty bin, in increasing X. Samples with a number <= 0 are left out.
pub fn log_bins(xs: &[f64], locals: &[LocalRheology], per_decade: usize) -> Vec<Bin> {
    let n = per_decade as f64;
    let mut groups: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (s, &x) in xs.iter().enumerate() {
        if x > 0.0 && x.is_finite() {
            // a tiny tolerance so that a sample on an edge falls in the bin above it
            let b = (x.log10() * n + 1e-9).floor() as i64;
            groups.entry(b).or_default().push(s);
        }
    }
    groups
        .into_iter()
        .map(|(b, idx)| {
            let pick = |f: &dyn Fn(&LocalRheology) -> f64| -> (f64, f64) {
                mean_std(&idx.iter().map(|&s| f(&locals[s])).collect::<Vec<_>>())
            };
            let (phi, phi_std) = pick(&|l| l.phi);
            let (mu, mu_std) = pick(&|l| l.mu);
            let (tp, tp_std) = pick(&|l| l.tan_psi);
            let (mm, mm_std) = pick(&|l| l.mu - l.tan_psi);
            let lx = idx.iter().map(|&s| xs[s].log10()).sum::<f64>() / idx.len() as f64;
            Bin {
                lo: 10f64.powf(b as f64 / n),
                hi: 10f64.powf((b + 1) as f64 / n),
                x: 10f64.powf(lx),
                count: idx.len(),
                phi,
                phi_std,
                mu,
                mu_std,
                tan_psi: tp,
                tan_psi_std: tp_std,
                mu_minus_tan_psi: mm,
                mu_minus_tan_psi_std: mm_std,
            }
        })
        .collect()
}

/// Bin samples in the number `n`.
pub fn bin_samples(samples: &[Sample], n: NumberKind, per_decade: usize) -> Vec<Bin> {
    let xs: Vec<f64> = samples.iter().map(|s| s.local.number(n)).collect();
    let ls: Vec<LocalRheology> = samples.iter().map(|s| s.local).collect();
    log_bins(&xs, &ls, per_decade)
}

/// 003's fit at the free-fall plateau (figure 7 caption, dashed lines): the viscous-plateau
/// constants of [`GranularRheology::bougouin_2021_viscous`] with phi_c = 0.6 and mu_c = 0.29.
pub fn bougouin_2021_free_fall() -> GranularRheology {
    let mut r = GranularRheology::bougouin_2021_viscous();
    if let FrictionCurve::Sqrt { mu_c, .. } = &mut r.friction {
        *mu_c = 0.29;
    }
    if let PackingCurve::Linear { phi_c, .. } = &mut r.packing {
        *phi_c = 0.6;
    }
    r
}

/// One point of a model curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvePoint {
    /// the curve's name, e.g. `eq4.3_viscous`, `eq4.7_phi_ref=0.630`
    pub curve: String,
    /// the abscissa: `K`, `J` or `phi`
    pub number: &'static str,
    pub x: f64,
    pub phi: f64,
    pub mu: f64,
    pub tan_psi: f64,
}

/// The model curves, with 003's constants (MODEL.md section 4):
///
/// * `eq4.3_viscous`, `eq4.3_free_fall`: `phi_eq(K) = phi_c - a sqrt(K)`,
///   `mu_eq(K) = mu_c + Delta_mu / (sqrt(K_0 / K) + 1)` (phi_c, mu_c = 0.592, 0.24 and 0.6, 0.29);
/// * `eq4.5_mu_minus_tan_psi`: `mu - tan psi = mu_eq(J)` (figure 9c), with `phi = phi_c`;
/// * `eq4.5_tan_psi`: `tan psi = b (phi - phi_c)` against phi (inset of figure 9a), b = 5.5;
/// * `eq4.7_phi_ref=P`: `phi_oeq(J)`, `mu_oeq(J)` for `{phi_i; phi_c}` = P in
///   {0.57, 0.58, ..., 0.63} (figure 11) and the run's `phi_i`; `P = phi_c` is the equilibrium.
///
/// X runs over [1e-7, 10], 20 points per decade.
pub fn model_curves(phi_i: f64) -> Vec<CurvePoint> {
    let visc = GranularRheology::bougouin_2021_viscous();
    let ff = bougouin_2021_free_fall();
    let b = visc.dilatancy.map_or(0.0, |d| d.k_dil);
    let phi_c = visc.phi_jam();
    let xs: Vec<f64> = (-140..=20).map(|k| 10f64.powf(k as f64 / 20.0)).collect();
    let mut out = Vec::new();
    for (name, r) in [("eq4.3_viscous", &visc), ("eq4.3_free_fall", &ff)] {
        for &x in &xs {
            out.push(CurvePoint {
                curve: name.into(),
                number: "K",
                x,
                phi: r.packing.phi_eq(x),
                mu: r.friction.mu_eq(x),
                tan_psi: f64::NAN,
            });
        }
    }
    for &x in &xs {
        out.push(CurvePoint {
            curve: "eq4.5_mu_minus_tan_psi".into(),
            number: "J",
            x,
            phi: phi_c,
            mu: visc.friction.mu_eq(x),
            tan_psi: f64::NAN,
        });
    }
    let dil = visc
        .dilatancy
        .unwrap_or(crate::physics::closures::Dilatancy {
            k_dil: b,
            tan_psi_max: None,
        });
    for k in 0..=40 {
        let phi = 0.54 + 0.0025 * k as f64;
        out.push(CurvePoint {
            curve: "eq4.5_tan_psi".into(),
            number: "phi",
            x: phi,
            phi,
            mu: f64::NAN,
            tan_psi: dil.tan_psi(phi, phi_c),
        });
    }
    let mut refs: Vec<f64> = (57..=63).map(|p| p as f64 / 100.0).collect();
    refs.push(phi_c);
    if phi_i.is_finite() && !refs.iter().any(|r| (r - phi_i).abs() < 5e-4) {
        refs.push(phi_i);
    }
    for p in refs {
        let oeq = OutOfEquilibrium::new(p);
        for &x in &xs {
            out.push(CurvePoint {
                curve: format!("eq4.7_phi_ref={p:.3}"),
                number: "J",
                x,
                phi: oeq.phi_oeq(visc.packing.phi_eq(x), phi_c, x),
                mu: oeq.mu_oeq(visc.friction.mu_eq(x), b, phi_c, x),
                tan_psi: f64::NAN,
            });
        }
    }
    out
}
