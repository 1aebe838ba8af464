//! Anderson acceleration of a fixed-point iteration `z = G(z)` (Anderson 1965; Walker & Ni 2011,
//! "type II", AA(m)).
//!
//! With the residual `f_k = G(z_k) - z_k` and the differences of the last `m` residuals and
//! outputs, `dF_i = f_{i+1} - f_i`, `dG_i = G(z_{i+1}) - G(z_i)` (columns of `dF`, `dG`):
//!
//! ```text
//!   gamma   = argmin || f_k - dF gamma ||_2      (over the measured entries)
//!   z_{k+1} = G(z_k) - dG gamma
//! ```
//!
//! `m = 0` is the plain iteration `z_{k+1} = G(z_k)`. For a linear map `G(z) = M z + b` AA(m) is
//! a Krylov method in disguise (GMRES on `(I - M) z = b` for `m = inf`): a contraction of factor
//! 0.9 a pass reaches 1e-8 in 34 passes with AA(3) instead of 163 (the unit test). On the
//! two-phase Picard passes it does less: the dense Rondon column's passes stall in the
//! viscoplastic friction `mu p_s / gammadot_e`, a map that is not smooth, and AA(3) halves the
//! stalled change at 16 passes (validation/rondon/README.md finding 9).
//!
//! The least squares is solved by its `m x m` normal equations with a pseudo-inverse (singular
//! values below `1e-12` of the largest dropped); with `m <= 8` and columns that differ by a
//! pass each, the squared condition number stays far from round-off. Only the first `measured`
//! entries of a vector enter the least squares (the quantity whose change ends the passes, e.g.
//! the velocities), the rest (e.g. pressures, in other units) are mixed with the same `gamma`.
//! A pass whose residual grew (`||f_k|| > ||f_{k-1}||`) clears the history: the next iterate is
//! the plain one.

use std::collections::VecDeque;

/// The history of an Anderson-accelerated fixed-point iteration.
#[derive(Debug, Clone)]
pub struct Anderson {
    depth: usize,
    measured: usize,
    /// the last pass's residual and output, `f_{k-1}`, `G(z_{k-1})`
    last: Option<(Vec<f64>, Vec<f64>)>,
    df: VecDeque<Vec<f64>>,
    dg: VecDeque<Vec<f64>>,
    /// passes mixed, and resets by a growing residual, since construction
    pub mixed: usize,
    pub resets: usize,
}

impl Anderson {
    /// AA(`depth`) on vectors whose first `measured` entries enter the least squares.
    pub fn new(depth: usize, measured: usize) -> Self {
        Self {
            depth,
            measured,
            last: None,
            df: VecDeque::with_capacity(depth),
            dg: VecDeque::with_capacity(depth),
            mixed: 0,
            resets: 0,
        }
    }

    /// Forget the history (the map changed: a new step, or the passes' active set moved).
    pub fn reset(&mut self) {
        self.last = None;
        self.df.clear();
        self.dg.clear();
    }

    /// Given the iterate `z` and its image `g = G(z)`, overwrite `g` with the next iterate.
    pub fn next(&mut self, z: &[f64], g: &mut [f64]) {
        assert_eq!(z.len(), g.len());
        if self.depth == 0 {
            return;
        }
        let nm = self.measured.min(z.len());
        let f: Vec<f64> = g.iter().zip(z).map(|(a, b)| a - b).collect();
        let norm = |v: &[f64]| v[..nm].iter().map(|x| x * x).sum::<f64>().sqrt();
        if let Some((f_last, g_last)) = self.last.take() {
            if norm(&f) > norm(&f_last) {
                self.df.clear();
                self.dg.clear();
                self.resets += 1;
            } else {
                if self.df.len() == self.depth {
                    self.df.pop_front();
                    self.dg.pop_front();
                }
                self.df
                    .push_back(f.iter().zip(&f_last).map(|(a, b)| a - b).collect());
                self.dg
                    .push_back(g.iter().zip(&g_last).map(|(a, b)| a - b).collect());
            }
        }
        self.last = Some((f.clone(), g.to_vec()));
        let m = self.df.len();
        if m == 0 {
            return;
        }
        let dot = |a: &[f64], b: &[f64]| {
            a[..nm]
                .iter()
                .zip(&b[..nm])
                .map(|(x, y)| x * y)
                .sum::<f64>()
        };
        let a = nalgebra::DMatrix::from_fn(m, m, |i, j| dot(&self.df[i], &self.df[j]));
        let b = nalgebra::DVector::from_fn(m, |i, _| dot(&self.df[i], &f));
        let svd = a.svd(true, true);
        let cut = 1e-12 * svd.singular_values.max();
        let Ok(gamma) = svd.solve(&b, cut) else {
            return;
        };
        if !gamma.iter().all(|x| x.is_finite()) {
            return;
        }
        for (i, dg) in self.dg.iter().enumerate() {
            let c = gamma[i];
            for (x, d) in g.iter_mut().zip(dg) {
                *x -= c * d;
            }
        }
        self.mixed += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `G(z) = M z + b` with M symmetric, eigenvalues in [0.5, 0.9] (Picard's factor 0.9 a pass)
    fn linear_map(n: usize) -> (impl Fn(&[f64]) -> Vec<f64>, Vec<f64>) {
        let lam: Vec<f64> = (0..n)
            .map(|i| 0.5 + 0.4 * i as f64 / (n - 1) as f64)
            .collect();
        // M = Q^T diag(lam) Q, Q a product of Givens rotations (applied in reverse with the
        // opposite angle, Q^T)
        let rot = move |v: &mut [f64], inv: bool| {
            let th: f64 = if inv { -0.7 } else { 0.7 };
            let (c, s) = (th.cos(), th.sin());
            let mut step = |i: usize| {
                let (a, b) = (v[i], v[i + 1]);
                v[i] = c * a - s * b;
                v[i + 1] = s * a + c * b;
            };
            if inv {
                (0..n - 1).rev().for_each(&mut step);
            } else {
                (0..n - 1).for_each(&mut step);
            }
        };
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let lam2 = lam.clone();
        let g = move |z: &[f64]| {
            let mut w = z.to_vec();
            rot(&mut w, false);
            for (x, l) in w.iter_mut().zip(&lam2) {
                *x *= l;
            }
            rot(&mut w, true);
            w.iter().zip(&b).map(|(x, y)| x + y).collect::<Vec<f64>>()
        };
        (g, lam)
    }

    fn passes_to(depth: usize, tol: f64) -> usize {
        let n = 40;
        let (g, _) = linear_map(n);
        // the fixed point by many plain passes
        let mut zs = vec![0.0; n];
        for _ in 0..2000 {
            zs = g(&zs);
        }
        let mut aa = Anderson::new(depth, n);
        let mut z = vec![0.0; n];
        let err = |z: &[f64]| {
            z.iter()
                .zip(&zs)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let e0 = err(&z);
        for k in 1..500 {
            let mut gz = g(&z);
            aa.next(&z, &mut gz);
            z = gz;
            if err(&z) < tol * e0 {
                return k;
            }
        }
        500
    }

    #[test]
    fn anderson_accelerates_a_slow_linear_contraction() {
        let plain = passes_to(0, 1e-8);
        let aa3 = passes_to(3, 1e-8);
        let aa8 = passes_to(8, 1e-8);
        eprintln!("passes to 1e-8: plain {plain}, AA(3) {aa3}, AA(8) {aa8}");
        // plain: 0.9^k = 1e-8 -> about 175 passes
        assert!(plain > 150, "plain {plain}");
        assert!(aa3 < plain / 3, "AA(3) {aa3} against plain {plain}");
        assert!(aa8 <= aa3, "AA(8) {aa8} against AA(3) {aa3}");
    }

    #[test]
    fn the_unmeasured_entries_follow_the_measured_mixing() {
        // z = (a, p) with p = 2 a: the same gamma keeps the relation in the mixed iterate
        let g = |z: &[f64]| {
            let a = [0.9 * z[0] + 1.0, 0.8 * z[1] - 0.1 * z[0] + 0.5];
            vec![a[0], a[1], 2.0 * a[0], 2.0 * a[1]]
        };
        let mut aa = Anderson::new(2, 2);
        let mut z = vec![0.0; 4];
        for _ in 0..6 {
            let mut gz = g(&z);
            aa.next(&z, &mut gz);
            z = gz;
            assert!((z[2] - 2.0 * z[0]).abs() < 1e-12 && (z[3] - 2.0 * z[1]).abs() < 1e-12);
        }
        // and a linear 2 x 2 map is solved exactly after depth + 1 passes
        let zs0 = 10.0;
        let zs1 = (0.5 - 0.1 * zs0) / 0.2;
        assert!(
            (z[0] - zs0).abs() < 1e-9 && (z[1] - zs1).abs() < 1e-9,
            "{z:?}"
        );
    }
}
