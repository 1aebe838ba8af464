//! Smoothed-aggregation algebraic multigrid (Vanek, Mandel & Brezina 1996) as a preconditioner
//! of conjugate gradients ([`crate::linsolve`], `precond = "amg"`): a solve whose memory and
//! work grow linearly with the unknowns, where a sparse Cholesky factor of the 2D operators grows
//! as `N log N` in memory and `N^1.5` in work.
//!
//! Set-up, level `l` with matrix `A` (SPD, `n` unknowns, each with a label: the velocity
//! component and phase of a momentum unknown, so that the x- and y-velocities or the two phases
//! are coarsened apart, the "unknown approach" of systems AMG):
//!
//! ```text
//!   strong(i, j)  <=>  label_i = label_j  and  |a_ij| >= theta sqrt(a_ii a_jj)
//!   aggregates:   1. every unknown whose strong neighbours are all free starts an aggregate
//!                    with them;  2. a free unknown joins the aggregate of its strongest
//!                    aggregated neighbour;  3. the rest form aggregates with their free strong
//!                    neighbours.  An unknown without strong neighbours (a row dominated by its
//!                    diagonal: the mass of a face in the ambient fluid) stays out of the coarse
//!                    space: the smoother alone resolves it.
//!   T:            T_ia = 1 / sqrt(|a|) for i in aggregate a (the constants, the near-null space
//!                 of a viscous or a diffusion operator, per label)
//!   A_F:          the strong entries of A, the weak ones added to the diagonal (row sums kept)
//!   P = (I - omega D_F^-1 A_F) T,  omega = 4 / (3 rho(D_F^-1 A_F))  (rho by power iteration)
//!   A_c = P^T A P  (symmetrised to round-off)
//! ```
//!
//! The set-up reads the finest matrix in the operator's own storage (no copy), sizes every
//! product by a symbolic pass before it fills it, and forms `A_c` by coarse rows (`row c =
//! sum_j (sum_i P_ic a_ij) P_j`) without the product `A P`, the largest array of the
//! textbook order (1.8 times the finest matrix on the collapse operators): its memory is the
//! prolongator, its transpose and `A_c`.
//!
//! until at most `max_coarse` unknowns are left (dense Cholesky there) or the coarsening stalls.
//! The preconditioner is one V-cycle: `sweeps` forward Gauss-Seidel sweeps before the coarse
//! correction and as many backward sweeps after it, so that the cycle is a symmetric positive
//! definite operator and CG stays CG. Gauss-Seidel is invariant under a diagonal scaling of the
//! system, which matters at viscosity contrasts of many decades.
//!
//! The work counts ([`Amg::setup_work`], [`Amg::cycle_work`], multiply-adds) drive the same
//! deterministic reuse policy as the Cholesky factor: a hierarchy is kept over time steps while
//! CG converges fast with it.

use crate::error::{Error, Result};

/// Parameters of the smoothed-aggregation hierarchy.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AmgParams {
    /// strength threshold theta of the aggregation, in [0, 1)
    pub strength: f64,
    /// Gauss-Seidel sweeps before (forward) and after (backward) the coarse correction, >= 1
    pub sweeps: usize,
    /// the coarsest level is solved by a dense Cholesky factor once it has at most this many
    /// unknowns
    pub max_coarse: usize,
}

impl Default for AmgParams {
    fn default() -> Self {
        Self {
            strength: 0.08,
            sweeps: 2,
            max_coarse: 400,
        }
    }
}

impl AmgParams {
    /// The first parameter out of range, as `(key, what is allowed)`.
    pub fn invalid(&self) -> Option<(&'static str, &'static str)> {
        if !(self.strength >= 0.0 && self.strength < 1.0) {
            Some(("strength", "a number in [0, 1)"))
        } else if self.sweeps == 0 || self.sweeps > 16 {
            Some(("sweeps", "an integer in [1, 16]"))
        } else if self.max_coarse == 0 || self.max_coarse > 5000 {
            Some(("max_coarse", "an integer in [1, 5000]"))
        } else {
            None
        }
    }
}

/// A borrowed symmetric matrix read as rows: the operator of [`crate::linsolve::SpdMatrix`],
/// its upper triangle in compressed columns (`ptr`, `idx`, `val`: column `i` is row `i`'s
/// entries in the columns `j <= i`), and a transposed index of it
/// ([`crate::linsolve::UpperRows`]: `tptr`, `tcol`, `tslot`, row `i`'s entries in the columns
/// `j > i` and their slots in `val`), so that each row is read in ascending columns.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CsrView<'a> {
    pub(crate) ptr: &'a [u32],
    pub(crate) idx: &'a [u32],
    pub(crate) val: &'a [f64],
    pub(crate) tptr: &'a [u32],
    pub(crate) tcol: &'a [u32],
    pub(crate) tslot: &'a [u32],
}

impl CsrView<'_> {
    #[inline]
    fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.ptr[i] as usize..self.ptr[i + 1] as usize
    }
    #[inline]
    fn trange(&self, i: usize) -> std::ops::Range<usize> {
        self.tptr[i] as usize..self.tptr[i + 1] as usize
    }
}

/// The row access that the set-up, the smoother and the residual need, on owned matrices (the
/// coarse levels) and borrowed ones (the finest level: the operator's own storage, its upper
/// triangle read as rows through a transposed index, so that the set-up copies none of its
/// values).
pub(crate) trait Rows {
    fn n(&self) -> usize;
    /// stored entries
    fn nnz(&self) -> usize;
    /// `sum_j a_ij x_j`
    fn dot_row(&self, i: usize, x: &[f64]) -> f64;
    /// `f(j, a_ij)` for the stored entries of row `i`, in storage order
    fn for_row(&self, i: usize, f: impl FnMut(usize, f64));
    /// The diagonal (0 where not stored).
    fn diagonal(&self) -> Vec<f64> {
        (0..self.n())
            .map(|i| {
                let mut d = 0.0;
                self.for_row(i, |j, a| {
                    if j == i {
                        d = a;
                    }
                });
                d
            })
            .collect()
    }
    /// One Gauss-Seidel sweep on `A x = b`, forward or backward, `x_i += (b - A x)_i d_i`
    /// with the current `x`.
    fn gauss_seidel(&self, inv_diag: &[f64], b: &[f64], x: &mut [f64], forward: bool) {
        let mut step = |i: usize| {
            let s = b[i] - self.dot_row(i, x);
            x[i] += s * inv_diag[i];
        };
        if forward {
            (0..self.n()).for_each(&mut step);
        } else {
            (0..self.n()).rev().for_each(&mut step);
        }
    }
    /// `b - A x`.
    fn residual(&self, b: &[f64], x: &[f64]) -> Vec<f64> {
        (0..self.n()).map(|i| b[i] - self.dot_row(i, x)).collect()
    }
    /// An owned copy (a hierarchy whose coarsening stops at the finest level keeps it).
    fn to_csr(&self) -> Csr {
        let n = self.n();
        let mut ptr = Vec::with_capacity(n + 1);
        let mut idx = Vec::with_capacity(self.nnz());
        let mut val = Vec::with_capacity(self.nnz());
        ptr.push(0);
        for i in 0..n {
            self.for_row(i, |j, a| {
                idx.push(j as u32);
                val.push(a);
            });
            ptr.push(idx.len());
        }
        Csr {
            nrows: n,
            ncols: n,
            ptr,
            idx,
            val,
        }
    }
}

impl<T: Copy + Default + Into<f64>> Rows for Csr<T> {
    fn n(&self) -> usize {
        self.nrows
    }
    fn nnz(&self) -> usize {
        self.val.len()
    }
    #[inline]
    fn dot_row(&self, i: usize, x: &[f64]) -> f64 {
        let (c, v) = self.row(i);
        c.iter()
            .zip(v)
            .map(|(&j, &a)| a.into() * x[j as usize])
            .sum()
    }
    #[inline]
    fn for_row(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let (c, v) = self.row(i);
        c.iter().zip(v).for_each(|(&j, &a)| f(j as usize, a.into()));
    }
}

impl CsrView<'_> {
    /// `y = A x` from the stored upper triangle, as the operator's own product computes it
    /// (`SpdMatrix::apply`), so that this CG's true residual is the caller's. (Before the upper
    /// triangle the operator was symmetric only to round-off, and a CG on its rows stalled at
    /// the difference, 1e-8 of the right-hand side at a viscosity contrast of 1e6.)
    fn apply_columns(&self, x: &[f64], y: &mut [f64]) {
        crate::linsolve::upper_product(self.ptr, self.idx, self.val, x, y);
    }

    /// The diagonal entry of row `i` (0 if not stored): its column's last.
    fn diag(&self, i: usize) -> f64 {
        let r = self.range(i);
        match r.end.checked_sub(1) {
            Some(k) if k >= r.start && self.idx[k] as usize == i => self.val[k],
            _ => 0.0,
        }
    }
}

impl Rows for CsrView<'_> {
    fn n(&self) -> usize {
        self.ptr.len() - 1
    }
    /// (both triangles: the rows' entries)
    fn nnz(&self) -> usize {
        self.val.len() + self.tcol.len()
    }
    #[inline]
    fn dot_row(&self, i: usize, x: &[f64]) -> f64 {
        let r = self.range(i);
        let lower: f64 = self.idx[r.clone()]
            .iter()
            .zip(&self.val[r])
            .map(|(&j, &a)| a * x[j as usize])
            .sum();
        let t = self.trange(i);
        lower
            + self.tcol[t.clone()]
                .iter()
                .zip(&self.tslot[t])
                .map(|(&j, &k)| self.val[k as usize] * x[j as usize])
                .sum::<f64>()
    }
    /// The sweep on the stored columns, each read once or twice and none through the
    /// transposed index (the multigrid's finest level spends its cycles here: through the
    /// rows, which read half their entries through the index, the dry collapse at 94,080 cells
    /// took about 1.13x the CPU of the full storage). Row `i` is column `i`'s entries (`k <= i`)
    /// and the later columns' entries in row `i`: forward, those are the old values, summed
    /// first by one pass over the columns (`u = U x`); backward, the new ones, scattered from
    /// each column once its unknown is updated.
    fn gauss_seidel(&self, inv_diag: &[f64], b: &[f64], x: &mut [f64], forward: bool) {
        let n = self.n();
        let mut u = vec![0.0; n];
        let column = |c: usize| {
            let r = self.range(c);
            self.idx[r.clone()].iter().zip(&self.val[r])
        };
        if forward {
            for c in 0..n {
                let xc = x[c];
                for (&k, &a) in column(c) {
                    if k as usize != c {
                        u[k as usize] += a * xc;
                    }
                }
            }
            for i in 0..n {
                let g: f64 = column(i).map(|(&k, &a)| a * x[k as usize]).sum();
                x[i] += (b[i] - g - u[i]) * inv_diag[i];
            }
        } else {
            for i in (0..n).rev() {
                let g: f64 = column(i).map(|(&k, &a)| a * x[k as usize]).sum();
                x[i] += (b[i] - g - u[i]) * inv_diag[i];
                let xi = x[i];
                for (&k, &a) in column(i) {
                    if k as usize != i {
                        u[k as usize] += a * xi;
                    }
                }
            }
        }
    }
    fn residual(&self, b: &[f64], x: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; b.len()];
        self.apply_columns(x, &mut r);
        r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = bi - *ri);
        r
    }
    #[inline]
    fn for_row(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let r = self.range(i);
        self.idx[r.clone()]
            .iter()
            .zip(&self.val[r])
            .for_each(|(&j, &a)| f(j as usize, a));
        let t = self.trange(i);
        self.tcol[t.clone()]
            .iter()
            .zip(&self.tslot[t])
            .for_each(|(&j, &k)| f(j as usize, self.val[k as usize]));
    }
}

/// Compressed sparse rows with `u32` column indices and values of type `T`: `f64` for the
/// matrices, `f32` for the prolongators (see [`smooth_prolongator`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct Csr<T = f64> {
    nrows: usize,
    ncols: usize,
    ptr: Vec<usize>,
    idx: Vec<u32>,
    val: Vec<T>,
}

impl<T: Copy + Default + Into<f64>> Csr<T> {
    #[inline]
    fn row(&self, i: usize) -> (&[u32], &[T]) {
        let r = self.ptr[i]..self.ptr[i + 1];
        (&self.idx[r.clone()], &self.val[r])
    }

    /// `y = A x` (`acc`: add instead of replace, with factor `alpha`).
    fn apply(&self, x: &[f64], y: &mut [f64], alpha: f64, acc: bool) {
        for (i, yi) in y.iter_mut().enumerate() {
            let (c, v) = self.row(i);
            let s: f64 = c
                .iter()
                .zip(v)
                .map(|(&j, &a)| a.into() * x[j as usize])
                .sum();
            if acc {
                *yi += alpha * s;
            } else {
                *yi = alpha * s;
            }
        }
    }

    #[cfg(test)]
    fn transpose(&self) -> Csr<T> {
        let mut count = vec![0usize; self.ncols + 1];
        for &j in &self.idx {
            count[j as usize + 1] += 1;
        }
        for j in 0..self.ncols {
            count[j + 1] += count[j];
        }
        let mut fill = count.clone();
        let mut idx = vec![0u32; self.nnz()];
        let mut val = vec![T::default(); self.nnz()];
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (&j, &a) in c.iter().zip(v) {
                let p = &mut fill[j as usize];
                idx[*p] = i as u32;
                val[*p] = a;
                *p += 1;
            }
        }
        Csr {
            nrows: self.ncols,
            ncols: self.nrows,
            ptr: count,
            idx,
            val,
        }
    }
}

impl Csr {
    /// The same matrix with its values rounded to `f32`.
    fn into_single(self) -> Csr<f32> {
        let val = self.val.iter().map(|&v| v as f32).collect();
        Csr {
            nrows: self.nrows,
            ncols: self.ncols,
            ptr: self.ptr,
            idx: self.idx,
            val,
        }
    }

    /// `(A + A^T) / 2` of a structurally symmetric square matrix, in place (each pair of
    /// off-diagonal entries found by a binary search in the other's row: no copy).
    fn symmetrise(&mut self) {
        for i in 0..self.nrows {
            for q in self.ptr[i]..self.ptr[i + 1] {
                let j = self.idx[q] as usize;
                if j <= i {
                    continue;
                }
                let r = self.ptr[j]..self.ptr[j + 1];
                let t = self.idx[r.clone()]
                    .binary_search(&(i as u32))
                    .map(|k| r.start + k);
                debug_assert!(t.is_ok(), "a Galerkin product of a symmetric pattern");
                if let Ok(t) = t {
                    let m = 0.5 * (self.val[q] + self.val[t]);
                    self.val[q] = m;
                    self.val[t] = m;
                }
            }
        }
    }
}

/// `A B` by rows (Gustavson), a symbolic pass first so that the product is allocated once at its
/// size (a growing vector holds up to three times it while it is copied); the multiply-adds are
/// added to `work`.
fn product<A: Rows>(a: &A, b: &Csr, work: &mut f64) -> Csr {
    let n = a.n();
    let mut marker = vec![usize::MAX; b.ncols];
    let mut ptr = vec![0usize; n + 1];
    for i in 0..n {
        let mut count = 0;
        a.for_row(i, |k, _| {
            for &j in b.row(k).0 {
                if marker[j as usize] != i {
                    marker[j as usize] = i;
                    count += 1;
                }
            }
        });
        ptr[i + 1] = ptr[i] + count;
    }
    let mut idx = vec![0u32; ptr[n]];
    let mut val = vec![0.0; ptr[n]];
    marker.iter_mut().for_each(|m| *m = usize::MAX);
    let mut acc = vec![0.0; b.ncols];
    let mut ops = 0usize;
    for i in 0..n {
        let mut q = ptr[i];
        a.for_row(i, |k, aik| {
            let (cb, vb) = b.row(k);
            ops += cb.len();
            for (&j, &bkj) in cb.iter().zip(vb) {
                let ju = j as usize;
                if marker[ju] != i {
                    marker[ju] = i;
                    idx[q] = j;
                    q += 1;
                    acc[ju] = aik * bkj;
                } else {
                    acc[ju] += aik * bkj;
                }
            }
        });
        let r = ptr[i]..ptr[i + 1];
        idx[r.clone()].sort_unstable();
        for q in r {
            val[q] = acc[idx[q] as usize];
        }
    }
    *work += ops as f64;
    Csr {
        nrows: n,
        ncols: b.ncols,
        ptr,
        idx,
        val,
    }
}

/// Where the Galerkin product finds the fine rows `i` of a column `c` of `P` (a row of `P^T`).
enum Columns<'a> {
    /// `P^T`, built for the product (any `P`; the tests' reference)
    #[cfg(test)]
    Transposed(Csr<f32>),
    /// the smoothed aggregation's `P`: column `c` belongs to aggregate `coarse_agg[c]`, and its
    /// fine rows are among the aggregate's unknowns (`ptr`, `list`, as [`members`] gives them) and
    /// their neighbours in `A`, each `P_ic` found by a binary search in row `i` of `P` (no copy of
    /// `P`: the transpose was 15 MB of the set-up's peak at 94,080 cells)
    Aggregates {
        coarse_agg: &'a [u32],
        ptr: &'a [usize],
        list: &'a [u32],
    },
}

/// The Galerkin operator `A_c = P^T A P`, symmetrised, by coarse rows without forming `A P`
/// (the "row-wise triple product"): row `c` is `sum_j w_j P_j` with `w = sum_i P_ic A_i`, the
/// fine rows `i` of column `c` of `P` found as `columns` says. The product `A P` would be the
/// largest array of the set-up (1.8 times the finest matrix on the collapse operators); a
/// symbolic pass sizes `A_c` exactly. The coarse rows are independent: both passes run on the
/// rayon pool, each chunk of rows with its own scratch, every row computed the same way whatever
/// the thread (bit-reproducible), and the same way for both kinds of `columns` (the fine rows of
/// a column in increasing order). Multiply-adds added to `work`.
fn galerkin<A: Rows + Sync>(a: &A, p: &Csr<f32>, columns: &Columns<'_>, work: &mut f64) -> Csr {
    use rayon::prelude::*;
    let (n, nc) = (a.n(), p.ncols);
    // chunks of coarse rows: several per thread, for balance
    let chunk = nc.div_ceil(8 * rayon::current_num_threads()).max(64);
    struct Scratch {
        fmark: Vec<usize>,
        cmark: Vec<usize>,
        facc: Vec<f64>,
        cacc: Vec<f64>,
        fine: Vec<u32>,
        /// the fine rows of the current column and their `P_ic`
        column: Vec<(u32, f64)>,
        /// the aggregate whose unknowns and neighbours are in `support`
        group: usize,
        support: Vec<u32>,
        smark: Vec<usize>,
    }
    let scratch = || Scratch {
        fmark: vec![usize::MAX; n],
        cmark: vec![usize::MAX; nc],
        facc: vec![0.0; n],
        cacc: vec![0.0; nc],
        fine: Vec::new(),
        column: Vec::new(),
        group: usize::MAX,
        support: Vec::new(),
        smark: match columns {
            #[cfg(test)]
            Columns::Transposed(_) => Vec::new(),
            Columns::Aggregates { .. } => vec![usize::MAX; n],
        },
    };
    // the fine rows of column `c` of `P`, with their values, in `s.column`
    let column = |s: &mut Scratch, c: usize| {
        s.column.clear();
        match columns {
            #[cfg(test)]
            Columns::Transposed(pt) => {
                let (ri, rv) = pt.row(c);
                s.column
                    .extend(ri.iter().copied().zip(rv.iter().map(|&v| v as f64)));
            }
            Columns::Aggregates {
                coarse_agg,
                ptr,
                list,
            } => {
                let g = coarse_agg[c] as usize;
                if s.group != g {
                    s.group = g;
                    s.support.clear();
                    for &i0 in &list[ptr[g]..ptr[g + 1]] {
                        a.for_row(i0 as usize, |i, _| {
                            if s.smark[i] != g {
                                s.smark[i] = g;
                                s.support.push(i as u32);
                            }
                        });
                    }
                    s.support.sort_unstable();
                }
                for &i in &s.support {
                    let (pc, pv) = p.row(i as usize);
                    if let Ok(k) = pc.binary_search(&(c as u32)) {
                        s.column.push((i, pv[k] as f64));
                    }
                }
            }
        }
    };
    // the fine columns of row `c` of `P^T A`, in `s.fine`, with their values in `s.facc` if
    // `numeric`; the multiply-adds
    let fine_row = |s: &mut Scratch, c: usize, numeric: bool| -> usize {
        column(s, c);
        s.fine.clear();
        let mut ops = 0;
        for k in 0..s.column.len() {
            let (i, pic) = s.column[k];
            a.for_row(i as usize, |j, aij| {
                ops += 1;
                if s.fmark[j] != c {
                    s.fmark[j] = c;
                    s.fine.push(j as u32);
                    s.facc[j] = if numeric { pic * aij } else { 0.0 };
                } else if numeric {
                    s.facc[j] += pic * aij;
                }
            });
        }
        ops
    };
    let mut ptr = vec![0usize; nc + 1];
    ptr[1..]
        .par_chunks_mut(chunk)
        .enumerate()
        .for_each_init(scratch, |s, (k, counts)| {
            for (r, count) in counts.iter_mut().enumerate() {
                let c = k * chunk + r;
                fine_row(s, c, false);
                let mut m = 0;
                for &j in &s.fine {
                    for &d in p.row(j as usize).0 {
                        if s.cmark[d as usize] != c {
                            s.cmark[d as usize] = c;
                            m += 1;
                        }
                    }
                }
                *count = m;
            }
        });
    for c in 0..nc {
        ptr[c + 1] += ptr[c];
    }
    let mut idx = vec![0u32; ptr[nc]];
    let mut val = vec![0.0; ptr[nc]];
    // the output of each chunk of rows
    let mut parts = Vec::new();
    let (mut idx_rest, mut val_rest) = (&mut idx[..], &mut val[..]);
    for first in (0..nc).step_by(chunk) {
        let last = (first + chunk).min(nc);
        let len = ptr[last] - ptr[first];
        let (ih, it) = std::mem::take(&mut idx_rest).split_at_mut(len);
        let (vh, vt) = std::mem::take(&mut val_rest).split_at_mut(len);
        parts.push((first, last, ih, vh));
        idx_rest = it;
        val_rest = vt;
    }
    let ops: usize = parts
        .into_par_iter()
        .map_init(scratch, |s, (first, last, idx, val)| {
            let mut ops = 0;
            let base = ptr[first];
            for c in first..last {
                ops += fine_row(s, c, true);
                let mut q = ptr[c] - base;
                for &j in &s.fine {
                    let w = s.facc[j as usize];
                    let (cp, vp) = p.row(j as usize);
                    ops += cp.len();
                    for (&d, &pjd) in cp.iter().zip(vp) {
                        let du = d as usize;
                        if s.cmark[du] != c {
                            s.cmark[du] = c;
                            idx[q] = d;
                            q += 1;
                            s.cacc[du] = w * pjd as f64;
                        } else {
                            s.cacc[du] += w * pjd as f64;
                        }
                    }
                }
                let r = ptr[c] - base..ptr[c + 1] - base;
                idx[r.clone()].sort_unstable();
                for q in r {
                    val[q] = s.cacc[idx[q] as usize];
                }
            }
            ops
        })
        .sum();
    *work += ops as f64;
    let mut ac = Csr {
        nrows: nc,
        ncols: nc,
        ptr,
        idx,
        val,
    };
    ac.symmetrise();
    ac
}

/// One level of the hierarchy: its matrix and the inverse of its diagonal (both empty on the
/// finest level, whose matrix is the operator itself, passed to every cycle), and the
/// prolongation to it from the next coarser level (its transpose, the restriction, is applied
/// as a scatter over its rows).
#[derive(Debug)]
struct Level {
    a: Csr,
    inv_diag: Vec<f64>,
    p: Csr<f32>,
}

#[derive(Debug)]
enum Coarsest {
    /// lower Cholesky factor, dense, row-major
    Dense { n: usize, l: Vec<f64> },
    /// the coarsening stalled above `max_coarse`: symmetric Gauss-Seidel sweeps
    Smooth { a: Csr, inv_diag: Vec<f64> },
}

/// The multigrid hierarchy of one matrix.
#[derive(Debug)]
pub struct Amg {
    /// stored values of the finest matrix (the operator's, not stored here)
    fine_nnz: usize,
    levels: Vec<Level>,
    coarsest: Coarsest,
    sweeps: usize,
    setup_work: f64,
}

/// What the coarsening needs to know of the finest level's unknowns: the node of each unknown
/// (the unknowns of one node are aggregated together: the velocity components of one cell and
/// phase), a label per node (its phase; nodes of different labels are not aggregated together)
/// and `m` candidate vectors of the near-null space (row-major, `m` per unknown: for a viscous
/// operator the two translations and the rotation `(-y, x)`, the zero-energy modes of a rigid
/// plug; for a diffusion operator the constant).
#[derive(Clone, Debug, Default)]
pub struct NearNull {
    pub node: Vec<u32>,
    pub node_label: Vec<u8>,
    pub candidates: Vec<f64>,
    pub m: usize,
}

impl NearNull {
    /// Every unknown its own node, with the constant vector; `labels` per unknown (empty: one).
    pub fn scalar(n: usize, labels: &[u8]) -> Self {
        Self {
            node: (0..n as u32).collect(),
            node_label: if labels.is_empty() {
                vec![0; n]
            } else {
                labels.to_vec()
            },
            candidates: vec![1.0; n],
            m: 1,
        }
    }

    /// `k` fields interleaved per cell (unknown `k c + f` is field `f` of cell `c`): each cell a
    /// node, the candidates the constants of each field (the pore and solid pressures of the
    /// two-field projection).
    pub fn interleaved(ncells: usize, k: usize) -> Self {
        let mut candidates = vec![0.0; ncells * k * k];
        for d in 0..ncells * k {
            candidates[d * k + d % k] = 1.0;
        }
        Self {
            node: (0..ncells * k).map(|d| (d / k) as u32).collect(),
            node_label: vec![0; ncells],
            candidates,
            m: k,
        }
    }

    /// The velocity unknowns of a MAC grid: `cell[d]` the node (cell, and phase) of unknown `d`,
    /// `pos[d]` its position and `comp[d]` its component (0: x, 1: y); the candidates are the
    /// translations and the rotation about the origin (`(-y, x)`).
    pub fn velocity(cell: Vec<u32>, node_label: Vec<u8>, pos: &[[f64; 2]], comp: &[u8]) -> Self {
        let mut candidates = Vec::with_capacity(3 * pos.len());
        for (p, &c) in pos.iter().zip(comp) {
            if c == 0 {
                candidates.extend_from_slice(&[1.0, 0.0, -p[1]]);
            } else {
                candidates.extend_from_slice(&[0.0, 1.0, p[0]]);
            }
        }
        Self {
            node: cell,
            node_label,
            candidates,
            m: 3,
        }
    }
}

/// The strong node graph: nodes `u != v` of one label are strongly connected when some unknown
/// pair `(i in u, j in v)` has `|a_ij| >= theta sqrt(a_ii a_jj)`; the weight of the edge is the
/// largest such ratio. CSR pattern (sorted) and weights.
fn node_graph<A: Rows>(
    a: &A,
    diag: &[f64],
    node: &[u32],
    node_label: &[u8],
    theta: f64,
) -> (Vec<usize>, Vec<u32>, Vec<f64>) {
    let nn = node_label.len();
    let (dptr, dofs) = members(node, nn);
    let mut marker = vec![usize::MAX; nn];
    let mut wloc = vec![0.0f64; nn];
    let mut ptr = Vec::with_capacity(nn + 1);
    let mut idx: Vec<u32> = Vec::new();
    let mut w = Vec::new();
    ptr.push(0);
    for u in 0..nn {
        let start = idx.len();
        for &i in &dofs[dptr[u]..dptr[u + 1]] {
            let i = i as usize;
            a.for_row(i, |j, aij| {
                let nv = node[j] as usize;
                if nv == u || node_label[nv] != node_label[u] || aij == 0.0 {
                    return;
                }
                let r = aij.abs() / (diag[i] * diag[j]).sqrt();
                if r < theta {
                    return;
                }
                if marker[nv] != u {
                    marker[nv] = u;
                    idx.push(nv as u32);
                    wloc[nv] = r;
                } else {
                    wloc[nv] = wloc[nv].max(r);
                }
            });
        }
        idx[start..].sort_unstable();
        w.extend(idx[start..].iter().map(|&v| wloc[v as usize]));
        ptr.push(idx.len());
    }
    (ptr, idx, w)
}

/// The members of every group: `(ptr, list)` with the members of group `g` at
/// `list[ptr[g]..ptr[g + 1]]`, in increasing order (groups `>= ngroups` are left out).
fn members(group: &[u32], ngroups: usize) -> (Vec<usize>, Vec<u32>) {
    let mut ptr = vec![0usize; ngroups + 1];
    for &g in group {
        if (g as usize) < ngroups {
            ptr[g as usize + 1] += 1;
        }
    }
    for g in 0..ngroups {
        ptr[g + 1] += ptr[g];
    }
    let mut fill = ptr.clone();
    let mut list = vec![0u32; ptr[ngroups]];
    for (i, &g) in group.iter().enumerate() {
        if (g as usize) < ngroups {
            list[fill[g as usize]] = i as u32;
            fill[g as usize] += 1;
        }
    }
    (ptr, list)
}

/// A candidate whose part orthogonal to the others inside an aggregate is below this fraction
/// of its norm is dropped there.
const DROP: f64 = 1e-10;

const FREE: u32 = u32::MAX;
const OUT: u32 = u32::MAX - 1;

/// Aggregates of the strong node graph: `agg[u]` is the aggregate of node `u`, or `OUT` for a
/// node without strong neighbours. Returns the number of aggregates.
fn aggregate(sptr: &[usize], sidx: &[u32], sw: &[f64], agg: &mut [u32]) -> usize {
    let n = agg.len();
    agg.iter_mut().for_each(|g| *g = FREE);
    let nb = |i: usize| &sidx[sptr[i]..sptr[i + 1]];
    let mut count = 0u32;
    for i in 0..n {
        if nb(i).is_empty() {
            agg[i] = OUT;
        }
    }
    // 1: nodes whose strong neighbourhood is all free
    for i in 0..n {
        if agg[i] != FREE || nb(i).iter().any(|&j| agg[j as usize] != FREE) {
            continue;
        }
        agg[i] = count;
        for &j in nb(i) {
            agg[j as usize] = count;
        }
        count += 1;
    }
    // 2: join the aggregate of the strongest aggregated neighbour (decided on the first pass's
    // aggregates, so that the result does not depend on the order within the pass)
    let first = agg.to_vec();
    for i in 0..n {
        if first[i] != FREE {
            continue;
        }
        let mut best = (0.0f64, FREE);
        for (k, &j) in nb(i).iter().enumerate() {
            let g = first[j as usize];
            if g < OUT && sw[sptr[i] + k] > best.0 {
                best = (sw[sptr[i] + k], g);
            }
        }
        if best.1 != FREE {
            agg[i] = best.1;
        }
    }
    // 3: what is left forms aggregates with its free strong neighbours
    for i in 0..n {
        if agg[i] != FREE {
            continue;
        }
        agg[i] = count;
        for &j in nb(i) {
            if agg[j as usize] == FREE {
                agg[j as usize] = count;
            }
        }
        count += 1;
    }
    count as usize
}

/// Largest eigenvalue of `D^-1 A` (similar to the symmetric `D^-1/2 A D^-1/2`), by power
/// iteration from a fixed start, times a small safety factor.
fn spectral_radius<A: Rows + Sync>(a: &A, inv_diag: &[f64]) -> f64 {
    use rayon::prelude::*;
    let n = a.n();
    let s: Vec<f64> = inv_diag.iter().map(|d| d.sqrt()).collect();
    // deterministic, not aligned with the constants
    let mut x: Vec<f64> = (0..n)
        .map(|i| 1.0 + 0.5 * (((i * 7919) % 101) as f64 / 101.0 - 0.5))
        .collect();
    let mut y = vec![0.0; n];
    let mut lambda = 1.0;
    for _ in 0..15 {
        let nx = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if nx == 0.0 {
            break;
        }
        x.iter_mut().for_each(|v| *v /= nx);
        let xs: Vec<f64> = x.iter().zip(&s).map(|(a, b)| a * b).collect();
        y.par_iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = a.dot_row(i, &xs) * s[i]);
        lambda = x.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        std::mem::swap(&mut x, &mut y);
    }
    1.05 * lambda.max(f64::MIN_POSITIVE)
}

/// The tentative prolongator: per aggregate, the thin QR factorisation `B_agg = Q R` of the
/// candidates restricted to its unknowns (modified Gram-Schmidt, twice; a candidate that is
/// dependent on the others inside the aggregate, e.g. a rotation on an aggregate of one
/// component, is dropped); `Q` gives the aggregate's columns of `T`, `R` the coarse candidates.
/// Returns `T`, the coarse unknowns' aggregates and the coarse candidates (`m` per unknown).
fn tentative(dof_agg: &[u32], nagg: usize, b: &[f64], m: usize) -> (Csr, Vec<u32>, Vec<f64>) {
    let n = dof_agg.len();
    let (aptr, adofs) = members(dof_agg, nagg);
    // the entries of T by aggregate: (fine row, coarse column, value)
    let mut entries: Vec<(u32, u32, f64)> = Vec::new();
    let mut coarse_agg = Vec::new();
    let mut coarse_b = Vec::new();
    for g in 0..nagg {
        let rows = &adofs[aptr[g]..aptr[g + 1]];
        let k = rows.len();
        let mut q: Vec<Vec<f64>> = Vec::with_capacity(m);
        let mut r = vec![vec![0.0; m]; m];
        for c in 0..m {
            let mut v: Vec<f64> = rows.iter().map(|&i| b[i as usize * m + c]).collect();
            let norm0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            for _ in 0..2 {
                for (qi, qv) in q.iter().enumerate() {
                    let d: f64 = qv.iter().zip(&v).map(|(a, b)| a * b).sum();
                    r[qi][c] += d;
                    v.iter_mut().zip(qv).for_each(|(x, y)| *x -= d * y);
                }
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > DROP * norm0 && norm > 0.0 {
                r[q.len()][c] = norm;
                v.iter_mut().for_each(|x| *x /= norm);
                q.push(v);
            }
        }
        let first = coarse_agg.len() as u32;
        for (qi, qv) in q.iter().enumerate() {
            for (t, &i) in rows.iter().enumerate() {
                if qv[t] != 0.0 {
                    entries.push((i, first + qi as u32, qv[t]));
                }
            }
            coarse_agg.push(g as u32);
            coarse_b.extend_from_slice(&r[qi]);
        }
        debug_assert!(k >= q.len());
    }
    let nc = coarse_agg.len();
    entries.sort_unstable_by_key(|e| (e.0, e.1));
    let mut ptr = vec![0usize; n + 1];
    for e in &entries {
        ptr[e.0 as usize + 1] += 1;
    }
    for i in 0..n {
        ptr[i + 1] += ptr[i];
    }
    let t = Csr {
        nrows: n,
        ncols: nc,
        ptr,
        idx: entries.iter().map(|e| e.1).collect(),
        val: entries.iter().map(|e| e.2).collect(),
    };
    (t, coarse_agg, coarse_b)
}

/// The smoothed prolongator `P = (I - omega D^-1 A) T`, `omega = 4 / (3 rho(D^-1 A))`, computed
/// in `f64` and kept in `f32`: it is the largest array of the hierarchy (26 MB of the 150 MB
/// peak heap at 94,080 cells, with 64-bit values), and an interpolation needs no more digits. The
/// Galerkin product and the cycle both use the rounded `P`, so `A_c = P^T A P` holds exactly for
/// the `P` the cycle applies (the coarse correction stays an `A`-orthogonal projection and the
/// preconditioner symmetric). Rounding moved no mean iteration count by more than a few percent
/// on the collapses (validation/benchmarks/README.md, multigrid).
fn smooth_prolongator<A: Rows + Sync>(
    a: &A,
    inv_diag: &[f64],
    t: &Csr,
    work: &mut f64,
) -> Csr<f32> {
    let n = a.n();
    let omega = 4.0 / 3.0 / spectral_radius(a, inv_diag);
    *work += 15.0 * a.nnz() as f64;
    let mut at = product(a, t, work);
    for i in 0..n {
        let s = -omega * inv_diag[i];
        let r = at.ptr[i]..at.ptr[i + 1];
        for v in &mut at.val[r.clone()] {
            *v *= s;
        }
        let (tc, tv) = t.row(i);
        for (&g, &tg) in tc.iter().zip(tv) {
            // T's pattern is inside (A T)'s: A has its diagonal
            let p = at.idx[r.clone()]
                .binary_search(&g)
                .expect("the tentative prolongator inside A T");
            at.val[at.ptr[i] + p] += tg;
        }
    }
    at.into_single()
}

/// Dense lower Cholesky factor (row-major) of a symmetric matrix; a matrix that is positive
/// definite only to round-off gets a relative shift of its diagonal.
fn dense_cholesky<A: Rows>(a: &A) -> Option<Vec<f64>> {
    let n = a.n();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        a.for_row(i, |j, x| m[i * n + j] = x);
    }
    let dmax = (0..n).map(|i| m[i * n + i]).fold(0.0f64, f64::max);
    for shift in [0.0, 1e-14, 1e-10] {
        let mut l = m.clone();
        let mut ok = true;
        for j in 0..n {
            let mut d = l[j * n + j] + shift * dmax;
            for k in 0..j {
                d -= l[j * n + k] * l[j * n + k];
            }
            if !(d > 0.0) {
                ok = false;
                break;
            }
            let d = d.sqrt();
            l[j * n + j] = d;
            for i in j + 1..n {
                let mut s = l[i * n + j];
                for k in 0..j {
                    s -= l[i * n + k] * l[j * n + k];
                }
                l[i * n + j] = s / d;
            }
        }
        if ok {
            for i in 0..n {
                for j in i + 1..n {
                    l[i * n + j] = 0.0;
                }
            }
            return Some(l);
        }
    }
    None
}

fn gauss_seidel<A: Rows>(a: &A, inv_diag: &[f64], b: &[f64], x: &mut [f64], forward: bool) {
    a.gauss_seidel(inv_diag, b, x, forward);
}

/// What [`coarsen`] made of a level.
enum Coarsened {
    /// the level is small enough: its dense factor
    Dense { n: usize, l: Vec<f64> },
    /// the coarsening stalled (or the dense factor failed): the level is smoothed
    Stop { inv_diag: Vec<f64> },
    /// the prolongator to the next level and its matrix
    Next {
        inv_diag: Vec<f64>,
        p: Csr<f32>,
        ac: Csr,
    },
}

/// One level of the set-up: aggregates, prolongator and Galerkin matrix of `a` (level `level`),
/// with `near` (nodes, labels, candidates) replaced by the next level's.
fn coarsen<A: Rows + Sync>(
    a: &A,
    level: usize,
    near: &mut NearNull,
    params: &AmgParams,
    work: &mut f64,
) -> Result<Coarsened> {
    let diag = a.diagonal();
    if let Some(i) = diag.iter().position(|&d| !(d > 0.0)) {
        return Err(Error::Solve {
            system: "amg",
            message: format!(
                "non-positive diagonal {:e} at row {i} of level {level}",
                diag[i]
            ),
        });
    }
    let inv_diag: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
    let n = a.n();
    if n <= params.max_coarse {
        *work += (n as f64).powi(3) / 3.0;
        return Ok(match dense_cholesky(a) {
            Some(l) => Coarsened::Dense { n, l },
            None => Coarsened::Stop { inv_diag },
        });
    }
    let (sptr, sidx, sw) = node_graph(a, &diag, &near.node, &near.node_label, params.strength);
    drop(diag);
    let mut agg = vec![0u32; near.node_label.len()];
    let nagg = aggregate(&sptr, &sidx, &sw, &mut agg);
    drop((sptr, sidx, sw));
    let dof_agg: Vec<u32> = near.node.iter().map(|&u| agg[u as usize]).collect();
    let (t, coarse_agg, coarse_b) = tentative(&dof_agg, nagg, &near.candidates, near.m);
    let nc = coarse_agg.len();
    if nc == 0 || nc as f64 > 0.85 * n as f64 || level >= 24 {
        return Ok(Coarsened::Stop { inv_diag });
    }
    let p = smooth_prolongator(a, &inv_diag, &t, work);
    drop(t);
    let (ptr, list) = members(&dof_agg, nagg);
    drop(dof_agg);
    let columns = Columns::Aggregates {
        coarse_agg: &coarse_agg,
        ptr: &ptr,
        list: &list,
    };
    let ac = galerkin(a, &p, &columns, work);
    drop((ptr, list));
    let mut coarse_label = vec![0u8; nagg];
    for (u, &g) in agg.iter().enumerate() {
        if (g as usize) < nagg {
            coarse_label[g as usize] = near.node_label[u];
        }
    }
    near.node = coarse_agg;
    near.node_label = coarse_label;
    near.candidates = coarse_b;
    Ok(Coarsened::Next { inv_diag, p, ac })
}

impl Amg {
    /// The hierarchy of the symmetric matrix `a0` with the near-null space `nn` of its
    /// unknowns (empty `nn.node`: [`NearNull::scalar`] with one label).
    pub(crate) fn new<A: Rows + Sync>(a0: &A, nn: &NearNull, params: &AmgParams) -> Result<Self> {
        let n = a0.n();
        let scalar;
        let nn = if nn.node.is_empty() {
            scalar = NearNull::scalar(n, &[]);
            &scalar
        } else {
            nn
        };
        assert_eq!(nn.node.len(), n);
        assert_eq!(nn.candidates.len(), n * nn.m);
        let mut near = NearNull {
            node: nn.node.clone(),
            node_label: nn.node_label.clone(),
            candidates: nn.candidates.clone(),
            m: nn.m,
        };
        let mut work = 0.0;
        let mut levels: Vec<Level> = Vec::new();
        // the current level's matrix; `None` on the finest level, which is `a0` itself
        let mut current: Option<Csr> = None;
        let coarsest = loop {
            let k = levels.len();
            let step = match &current {
                None => coarsen(a0, k, &mut near, params, &mut work)?,
                Some(a) => coarsen(a, k, &mut near, params, &mut work)?,
            };
            match step {
                Coarsened::Dense { n, l } => break Coarsest::Dense { n, l },
                Coarsened::Stop { inv_diag } => {
                    let a = current.take().unwrap_or_else(|| a0.to_csr());
                    break Coarsest::Smooth { a, inv_diag };
                }
                Coarsened::Next { inv_diag, p, ac } => {
                    // the finest matrix and its diagonal are the operator's, passed to every
                    // cycle ([`Fine`])
                    let level = match current.replace(ac) {
                        Some(a) => Level { a, inv_diag, p },
                        None => Level {
                            a: Csr::default(),
                            inv_diag: Vec::new(),
                            p,
                        },
                    };
                    levels.push(level);
                }
            }
        };
        Ok(Self {
            fine_nnz: a0.nnz(),
            levels,
            coarsest,
            sweeps: params.sweeps,
            setup_work: work,
        })
    }

    /// Multiply-adds of the set-up (products, power iterations, the dense factor).
    pub fn setup_work(&self) -> f64 {
        self.setup_work
    }

    fn level_nnz(&self, k: usize) -> usize {
        if k == 0 {
            self.fine_nnz
        } else {
            self.levels[k].a.nnz()
        }
    }

    /// Multiply-adds of one V-cycle.
    pub fn cycle_work(&self) -> f64 {
        let mut w = 0.0;
        for (k, l) in self.levels.iter().enumerate() {
            // 2 sweeps of `sweeps` Gauss-Seidel, one residual, restriction and prolongation
            w += ((2 * self.sweeps + 1) * self.level_nnz(k) + 2 * l.p.nnz()) as f64;
        }
        w + match &self.coarsest {
            Coarsest::Dense { n, .. } => (n * n) as f64,
            Coarsest::Smooth { a, .. } => (2 * self.sweeps * a.nnz()) as f64,
        }
    }

    /// Stored values of the hierarchy (the coarse matrices and the prolongators).
    pub fn stored(&self) -> usize {
        let lv: usize = self.levels.iter().map(|l| l.a.nnz() + l.p.nnz()).sum();
        lv + match &self.coarsest {
            Coarsest::Dense { n, .. } => n * n,
            Coarsest::Smooth { a, .. } => a.nnz(),
        }
    }

    /// Number of levels, the coarsest included.
    pub fn depth(&self) -> usize {
        self.levels.len() + 1
    }

    /// Operator complexity: stored matrix entries of all levels over those of the finest.
    pub fn complexity(&self) -> f64 {
        let fine = self.fine_nnz.max(1) as f64;
        let all: usize = (0..self.levels.len())
            .map(|k| self.level_nnz(k))
            .sum::<usize>()
            + match &self.coarsest {
                Coarsest::Dense { n, .. } => n * (n + 1) / 2,
                Coarsest::Smooth { a, .. } => a.nnz(),
            };
        all as f64 / fine
    }

    fn coarsest_solve(&self, b: &[f64], x: &mut [f64]) {
        match &self.coarsest {
            Coarsest::Dense { n, l } => {
                let n = *n;
                for i in 0..n {
                    let mut s = b[i];
                    for k in 0..i {
                        s -= l[i * n + k] * x[k];
                    }
                    x[i] = s / l[i * n + i];
                }
                for i in (0..n).rev() {
                    let mut s = x[i];
                    for k in i + 1..n {
                        s -= l[k * n + i] * x[k];
                    }
                    x[i] = s / l[i * n + i];
                }
            }
            Coarsest::Smooth { a, inv_diag } => {
                x.iter_mut().for_each(|v| *v = 0.0);
                for _ in 0..self.sweeps {
                    gauss_seidel(a, inv_diag, b, x, true);
                }
                for _ in 0..self.sweeps {
                    gauss_seidel(a, inv_diag, b, x, false);
                }
            }
        }
    }

    fn cycle(&self, fine: &Fine<'_>, level: usize, b: &[f64], x: &mut [f64]) {
        if level == self.levels.len() {
            self.coarsest_solve(b, x);
        } else if level == 0 {
            self.smooth_and_correct(&fine.a, &fine.inv_diag, fine, level, b, x);
        } else {
            let lv = &self.levels[level];
            self.smooth_and_correct(&lv.a, &lv.inv_diag, fine, level, b, x);
        }
    }

    fn smooth_and_correct<A: Rows>(
        &self,
        a: &A,
        inv_diag: &[f64],
        fine: &Fine<'_>,
        level: usize,
        b: &[f64],
        x: &mut [f64],
    ) {
        let lv = &self.levels[level];
        x.iter_mut().for_each(|v| *v = 0.0);
        for _ in 0..self.sweeps {
            gauss_seidel(a, inv_diag, b, x, true);
        }
        let nc = lv.p.ncols;
        let r = a.residual(b, x);
        let mut bc = vec![0.0; nc];
        // restriction by P^T, a scatter over P's rows (P^T is not stored)
        for (i, &ri) in r.iter().enumerate() {
            let (c, v) = lv.p.row(i);
            for (&g, &pv) in c.iter().zip(v) {
                bc[g as usize] += pv as f64 * ri;
            }
        }
        drop(r);
        let mut xc = vec![0.0; nc];
        self.cycle(fine, level + 1, &bc, &mut xc);
        lv.p.apply(&xc, x, 1.0, true);
        for _ in 0..self.sweeps {
            gauss_seidel(a, inv_diag, b, x, false);
        }
    }

    /// One V-cycle applied to `b`, on the hierarchy of the operator `a0` (the matrix it was
    /// built from, or one with the same pattern: a reused hierarchy smooths with the current
    /// operator and its current diagonal). The tests' entry; [`pcg`] makes its [`Fine`] once.
    #[cfg(test)]
    pub(crate) fn apply_to(&self, a0: CsrView<'_>, b: &[f64], x: &mut [f64]) {
        self.apply_fine(&Fine::new(a0), b, x);
    }

    fn apply_fine(&self, fine: &Fine<'_>, b: &[f64], x: &mut [f64]) {
        if self.levels.is_empty() {
            self.coarsest_solve(b, x);
        } else {
            self.cycle(fine, 0, b, x);
        }
    }
}

/// The finest level as the cycles see it: the current operator and the inverse of its current
/// diagonal. A hierarchy reused over solves must smooth with the current diagonal: Gauss-Seidel
/// with an old diagonal `D_0` is a symmetric positive definite smoother only while
/// `2 D_0 - D > 0`, and a time step or a drag that grew by more than 2x since the set-up broke
/// it (measured: the V-cycle's `r^T M r` at -1e5 on the Rondon column).
pub(crate) struct Fine<'a> {
    a: CsrView<'a>,
    inv_diag: Vec<f64>,
}

impl<'a> Fine<'a> {
    pub(crate) fn new(a: CsrView<'a>) -> Self {
        let inv_diag = (0..a.n())
            .map(|i| {
                let d = a.diag(i);
                if d > 0.0 { 1.0 / d } else { 0.0 }
            })
            .collect();
        Self { a, inv_diag }
    }
}

/// Why [`pcg`] stopped without converging.
#[derive(Debug)]
pub(crate) enum PcgFailure {
    /// the iteration budget ran out
    NoConvergence,
    /// `p^T A p <= 0` or `r^T M r <= 0`: the operator or the preconditioner is not positive
    /// definite (to round-off)
    Breakdown(&'static str),
}

/// Conjugate gradients preconditioned by one V-cycle of `m` on `A x = b` from the initial `x`,
/// to `||r|| <= tol ||b||` (the recursive residual; the caller checks the true one). Returns the
/// iterations.
pub(crate) fn pcg(
    a: CsrView<'_>,
    m: &Amg,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iters: usize,
) -> std::result::Result<usize, PcgFailure> {
    let n = b.len();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let mut r = vec![0.0; n];
    a.apply_columns(x, &mut r);
    r.iter_mut().zip(b).for_each(|(ri, bi)| *ri = bi - *ri);
    let bn = dot(b, b).sqrt();
    if dot(&r, &r).sqrt() <= tol * bn {
        return Ok(0);
    }
    // a V-cycle whose coarse levels lost their definiteness to round-off (Galerkin products at
    // viscosity contrasts of twelve decades) can give r^T M r <= 0: the step then restarts
    // along the Jacobi-preconditioned residual (a steepest-descent step, beta = 0), at most
    // `MAX_RESTARTS` times
    const MAX_RESTARTS: usize = 8;
    let mut restarts = 0;
    // the finest level's current inverse diagonal, once per solve (made at every iteration it
    // was 4 % of a multigrid run: a search for the diagonal in every row)
    let fine = Fine::new(a);
    let precondition =
        |r: &[f64], z: &mut [f64], restarts: &mut usize| -> std::result::Result<f64, PcgFailure> {
            m.apply_fine(&fine, r, z);
            let rz = dot(r, z);
            if rz > 0.0 {
                return Ok(rz);
            }
            *restarts += 1;
            if *restarts > MAX_RESTARTS {
                return Err(PcgFailure::Breakdown("preconditioner"));
            }
            for (i, zi) in z.iter_mut().enumerate() {
                let d = fine.inv_diag[i];
                *zi = if d > 0.0 { r[i] * d } else { r[i] };
            }
            Ok(-dot(r, z))
        };
    let mut z = vec![0.0; n];
    // a negative value marks a restart
    let mut rz = precondition(&r, &mut z, &mut restarts)?.abs();
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut dr = vec![0.0; n];
    for it in 1..=max_iters {
        a.apply_columns(&p, &mut q);
        let pq = dot(&p, &q);
        if !(pq > 0.0) {
            return Err(PcgFailure::Breakdown("operator"));
        }
        let alpha = rz / pq;
        // the flexible (Polak-Ribiere) update: beta = z_new . (r_new - r_old) / (z_old . r_old),
        // robust to a preconditioner that is symmetric only to round-off (the V-cycle at a
        // viscosity contrast of 1e6 and more: its coarse rigid-body modes carry eigenvalues of
        // 1e-16 of the plug's, and the rounding of the rest is relative to them)
        for i in 0..n {
            x[i] += alpha * p[i];
            dr[i] = -alpha * q[i];
            r[i] += dr[i];
        }
        if dot(&r, &r).sqrt() <= tol * bn {
            return Ok(it);
        }
        let rz1 = precondition(&r, &mut z, &mut restarts)?;
        let beta = if rz1 > 0.0 {
            (dot(&z, &dr) / rz).max(0.0)
        } else {
            0.0
        };
        rz = rz1.abs();
        if !(rz > 0.0) {
            return Err(PcgFailure::Breakdown("preconditioner"));
        }
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    Err(PcgFailure::NoConvergence)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::{SpdMatrix, UpperRows};

    /// Variable-coefficient 5-point Poisson operator plus a mass term on an `n x n` grid,
    /// coefficient `contrast` in a checkerboard of blocks.
    fn poisson(n: usize, contrast: f64, mass: f64) -> Csr {
        let id = |i: usize, j: usize| j * n + i;
        let k = |i: usize, j: usize| {
            if ((i * 4 / n) + (j * 4 / n)) % 2 == 0 {
                contrast
            } else {
                1.0
            }
        };
        let mut ptr = vec![0];
        let mut idx = Vec::new();
        let mut val = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let mut row = Vec::new();
                let mut diag = mass;
                for (di, dj) in [(0i64, -1i64), (-1, 0), (1, 0), (0, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii < 0 || jj < 0 || ii >= n as i64 || jj >= n as i64 {
                        diag += 2.0 * k(i, j);
                        continue;
                    }
                    let (ii, jj) = (ii as usize, jj as usize);
                    let kf = 2.0 / (1.0 / k(i, j) + 1.0 / k(ii, jj));
                    diag += kf;
                    row.push((id(ii, jj) as u32, -kf));
                }
                row.push((id(i, j) as u32, diag));
                row.sort_by_key(|p| p.0);
                for (c, v) in row {
                    idx.push(c);
                    val.push(v);
                }
                ptr.push(idx.len());
            }
        }
        Csr {
            nrows: n * n,
            ncols: n * n,
            ptr,
            idx,
            val,
        }
    }

    /// The symmetric `a` as the operator stores it (its upper triangle, the values of `a`'s
    /// entries `(i, j)`, `i <= j`) and its rows' index, for a [`CsrView`].
    fn upper(a: &Csr) -> (SpdMatrix, UpperRows) {
        let pairs: Vec<(usize, usize)> = (0..a.nrows)
            .flat_map(|i| a.row(i).0.iter().map(move |&j| (i, j as usize)))
            .collect();
        let (mut m, slots) = SpdMatrix::from_pairs(a.nrows, &pairs);
        let vals: Vec<f64> = (0..a.nrows).flat_map(|i| a.row(i).1.to_vec()).collect();
        for ((&(i, j), &s), &v) in pairs.iter().zip(&slots).zip(&vals) {
            if i <= j {
                m.values_mut()[s] = v;
            }
        }
        let rows = UpperRows::new(&m);
        (m, rows)
    }

    /// Iterations of [`super::pcg`] to a relative residual of 1e-8.
    fn pcg(a: &Csr, m: &Amg, b: &[f64]) -> usize {
        let (op, rows) = upper(a);
        let v = rows.view(&op);
        let mut x = vec![0.0; b.len()];
        super::pcg(v, m, b, &mut x, 1e-8, 500).unwrap_or(usize::MAX)
    }

    /// The row-wise Galerkin product against the dense `P^T A P`, on the finest matrix read
    /// both as an owned `Csr` and through the operator's storage (`CsrView`), and the symbolic
    /// product `A T` against the dense one.
    #[test]
    fn galerkin_and_product_match_the_dense_products() {
        let a = poisson(12, 100.0, 0.1);
        let n = a.nrows;
        // a prolongator with overlapping columns of varied values, 2 to 3 entries a row
        let nc = 20;
        let mut ptr = vec![0usize];
        let (mut idx, mut val) = (Vec::new(), Vec::new());
        for i in 0..n {
            let mut cols = vec![(i * 7) % nc, (i * 3 + 1) % nc, (i / 8) % nc];
            cols.sort_unstable();
            cols.dedup();
            for (k, &c) in cols.iter().enumerate() {
                idx.push(c as u32);
                val.push(1.0 + 0.125 * ((i + 3 * k) % 5) as f64);
            }
            ptr.push(idx.len());
        }
        let p = Csr {
            nrows: n,
            ncols: nc,
            ptr,
            idx,
            val,
        };
        let dense = |m: &Csr| {
            let mut d = vec![0.0; m.nrows * m.ncols];
            for i in 0..m.nrows {
                m.for_row(i, |j, v| d[i * m.ncols + j] += v);
            }
            d
        };
        let (da, dp) = (dense(&a), dense(&p));
        let mut ap = vec![0.0; n * nc];
        for i in 0..n {
            for k in 0..n {
                for c in 0..nc {
                    ap[i * nc + c] += da[i * n + k] * dp[k * nc + c];
                }
            }
        }
        let mut reference = vec![0.0; nc * nc];
        for c in 0..nc {
            for d in 0..nc {
                for i in 0..n {
                    reference[c * nc + d] += dp[i * nc + c] * ap[i * nc + d];
                }
            }
        }
        let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (op, rows) = upper(&a);
        let view = rows.view(&op);
        let mut work = 0.0;
        // the values of `p` are exact in `f32`
        let p32 = p.clone().into_single();
        let columns = Columns::Transposed(p32.transpose());
        let owned = galerkin(&a, &p32, &columns, &mut work);
        let borrowed = galerkin(&view, &p32, &columns, &mut work);
        assert_eq!(owned.val, borrowed.val);
        let got = dense(&owned);
        for (g, r) in got.iter().zip(&reference) {
            assert!((g - r).abs() <= 1e-13 * scale, "{g} {r}");
        }
        let prod = dense(&product(&view, &p, &mut work));
        for (g, r) in prod.iter().zip(&ap) {
            assert!((g - r).abs() <= 1e-13 * scale, "{g} {r}");
        }
        assert!(work > 0.0);
    }

    /// The Galerkin product with the fine rows of `P`'s columns found from the aggregates, as the
    /// set-up forms it, against the one through `P^T` (bit-equal) and the dense `P^T A P`, on a
    /// smoothed prolongator of aggregates of four unknowns (and a few of one).
    #[test]
    fn galerkin_by_aggregates_matches_the_transposed_one() {
        let a = poisson(10, 10.0, 0.2);
        let n = a.nrows;
        let dof_agg: Vec<u32> = (0..n)
            .map(|i| {
                if i % 17 == 0 {
                    (n / 4 + i / 17) as u32
                } else {
                    (i / 4) as u32
                }
            })
            .collect();
        let nagg = n / 4 + n / 17 + 1;
        let used: std::collections::BTreeSet<u32> = dof_agg.iter().copied().collect();
        assert_eq!(used.len(), nagg);
        let b = vec![1.0; n];
        let (t, coarse_agg, _) = tentative(&dof_agg, nagg, &b, 1);
        let inv_diag: Vec<f64> = a.diagonal().iter().map(|d| 1.0 / d).collect();
        let mut work = 0.0;
        let p = smooth_prolongator(&a, &inv_diag, &t, &mut work);
        let (ptr, list) = members(&dof_agg, nagg);
        let by_agg = galerkin(
            &a,
            &p,
            &Columns::Aggregates {
                coarse_agg: &coarse_agg,
                ptr: &ptr,
                list: &list,
            },
            &mut work,
        );
        let by_pt = galerkin(&a, &p, &Columns::Transposed(p.transpose()), &mut work);
        assert_eq!(by_agg.ptr, by_pt.ptr);
        assert_eq!(by_agg.idx, by_pt.idx);
        assert_eq!(by_agg.val, by_pt.val);
        // against the dense product
        let nc = p.ncols;
        let mut reference = vec![0.0; nc * nc];
        for i in 0..n {
            a.for_row(i, |j, aij| {
                p.for_row(i, |c, pic| {
                    p.for_row(j, |d, pjd| reference[c * nc + d] += pic * aij * pjd);
                });
            });
        }
        let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for c in 0..nc {
            by_agg.for_row(c, |d, v| {
                assert!((v - reference[c * nc + d]).abs() <= 1e-13 * scale);
                reference[c * nc + d] = 0.0;
            });
        }
        assert!(
            reference.iter().all(|v| v.abs() <= 1e-13 * scale),
            "entries missing"
        );
    }

    #[test]
    fn the_v_cycle_is_symmetric() {
        let a = poisson(20, 1e3, 0.0);
        let params = AmgParams {
            max_coarse: 40,
            ..Default::default()
        };
        let m = Amg::new(&a, &NearNull::default(), &params).unwrap();
        assert!(m.depth() >= 2);
        let n = a.nrows;
        let u: Vec<f64> = (0..n).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
        let v: Vec<f64> = (0..n).map(|k| ((k * 5) % 9) as f64 - 4.0).collect();
        let (mut mu, mut mv) = (vec![0.0; n], vec![0.0; n]);
        let (op, rows) = upper(&a);
        let view = rows.view(&op);
        m.apply_to(view, &u, &mut mu);
        m.apply_to(view, &v, &mut mv);
        let a1: f64 = v.iter().zip(&mu).map(|(a, b)| a * b).sum();
        let a2: f64 = u.iter().zip(&mv).map(|(a, b)| a * b).sum();
        assert!(
            (a1 - a2).abs() <= 1e-12 * a1.abs().max(a2.abs()),
            "{a1} {a2}"
        );
        let uu: f64 = u.iter().zip(&mu).map(|(a, b)| a * b).sum();
        assert!(uu > 0.0);
    }

    /// The iterations do not grow with the grid (the point of multigrid) nor with the contrast
    /// of the coefficient.
    #[test]
    fn iterations_independent_of_grid_and_contrast() {
        let mut table = Vec::new();
        for &contrast in &[1.0, 1e4, 1e8] {
            for &n in &[32, 64, 128] {
                let a = poisson(n, contrast, 0.0);
                let m = Amg::new(&a, &NearNull::default(), &AmgParams::default()).unwrap();
                let b: Vec<f64> = (0..n * n).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
                let it = pcg(&a, &m, &b);
                eprintln!(
                    "contrast {contrast:.0e} n {n}: {it} iterations, {} levels, complexity {:.2}",
                    m.depth(),
                    m.complexity()
                );
                table.push((contrast, n, it));
            }
        }
        for &(c, n, it) in &table {
            assert!(it <= 30, "contrast {c:e}, {n}^2: {it} iterations");
        }
        for c in [1.0, 1e4, 1e8] {
            let its: Vec<usize> = table.iter().filter(|t| t.0 == c).map(|t| t.2).collect();
            assert!(
                its[2] <= its[0] + 8,
                "contrast {c:e}: iterations grow with the grid: {its:?}"
            );
        }
    }
}
