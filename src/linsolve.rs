//! The one wrapper over faer's sparse solvers: symmetric positive definite systems `A x = b`
//! assembled on a fixed sparsity pattern, solved by preconditioned conjugate gradients
//! (`faer::matrix_free::conjugate_gradient`) with a typed result.
//!
//! Preconditioners ([`Precond`]):
//! * `Cholesky` (default): a sparse Cholesky factor of the operator (faer supernodal, AMD ordering,
//!   symbolic analysis done once per pattern) *reused over time steps* as the preconditioner.
//!   The refresh is amortised: with `F` the cost of the last factorisation and `S` that of the
//!   `n` solves since (costs in operations counted from the factor's structure, not in measured
//!   seconds, so that a run is bit-reproducible: [`factor_work`]), the factor is refreshed as soon as one solve costs more than the mean
//!   `(F + S)/n` (the rule that minimises the cost per solve for a slowly drifting operator), or
//!   when a solve needs more than `refactor_iters` iterations, or when CG fails; a solve with a
//!   reused factor is cut off (and redone after a refresh) once its iterations have cost as much
//!   as the last factorisation (at least 4, at most `refactor_iters`); when the first
//!   reuse after a factorisation already costs more than a factorisation plus a solve, or is cut
//!   off, the next 16 solves factorise directly before reuse is tried again (32, 64, up to 256
//!   if the next tries are cut off too). A slowly
//!   changing operator keeps one factor for many steps; one whose coefficients jump by orders of
//!   magnitude from step to step (a viscoplastic flow starting or stopping) is refactorised at
//!   nearly every step, which is then the cheapest choice.
//!   Measured on the real operators (see `benches/step.rs` and the README), this is the fastest
//!   option by one to two orders of magnitude at the viscosity contrasts of granular flows
//!   (1e5 and more), where Jacobi and IC(0) need hundreds to thousands of iterations.
//! * With `Cholesky` (or `Direct`) on a *split* operator ([`SpdSolver::set_split`]: the
//!   two-phase momentum, whose fluid unknowns couple to the grains' only through the drag of
//!   their own face), the factor may be that of the first half's Schur complement with the
//!   second half's diagonal ([`Elimination`]): a quarter of the values, CG iterating on the
//!   fluid's viscous coupling; chosen at every factorisation by counted work.
//! * With `Cholesky` (or `Direct`) and unknowns declared *reducible*
//!   ([`SpdSolver::set_reducible`], `reduce = true`: the two-phase grains' velocities and solid
//!   pressures), the factor is that of the *core* ([`Core`]): the unknowns whose rows couple to
//!   others, with a halo; the rest, whose rows hold their diagonal alone (grains outside
//!   contact), are solved by that diagonal, exactly. The same preconditioner as the whole
//!   factor; on the Rondon column a sixth of the grains' velocities and half the projection's
//!   unknowns are kept.
//! * `Amg`: smoothed-aggregation algebraic multigrid ([`crate::amg`]), one symmetric V-cycle
//!   per iteration of a CG of this module's own (faer's CG calls a dense product whose kernel
//!   keeps a 64 MiB per-thread buffer, which the multigrid path exists to avoid); the hierarchy
//!   is kept and refreshed by the same amortised rule on counted work, with two differences: a
//!   reused hierarchy is cut off once its iterations cost as much as a set-up *and* a fresh
//!   solve (a fresh hierarchy takes its 10-60 iterations too), and `refactor_iters` does not
//!   apply; the set-up's counted work is weighed by its measured speed per operation
//!   (`AMG_SETUP_SPEED_RATIO`). The near-null space of
//!   the operator ([`crate::amg::NearNull`]: translations and rotation of each phase for the
//!   momentum, the two pressures' constants for the two-field projection) is set by the caller.
//!   Memory linear in the unknowns; measured against `Cholesky` in validation/benchmarks.
//! * `Ic0`: incomplete Cholesky with zero fill (an ILU(0) of the symmetric matrix).
//! * `Jacobi`: the inverse diagonal.
//! * `Direct`: factorise at every solve (then CG converges in one or two iterations).
//!
//! Two faer 0.24.4 traps are avoided here (../shared/RUST-NOTES.md): the initial guess is always
//! passed as `MaybeNonZero` (with `Zero`, the residual is left uninitialised), and the *true*
//! relative residual `||b - A x|| / ||b||` is computed after every solve and must be below the
//! tolerance (CG's recursive residual can read 1e-10 when the true one is 5e-6); if it is not, CG
//! is restarted from the current iterate.

use crate::amg::{Amg, AmgParams, NearNull};
use crate::error::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::matrix_free::conjugate_gradient::{
    CgError, CgParams, conjugate_gradient, conjugate_gradient_scratch,
};
use faer::matrix_free::{InitialGuessStatus, LinOp, Precond as FaerPrecond};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par, Side};
use std::time::Instant;

/// A symmetric sparse matrix stored as its upper triangle in compressed columns: column `c`
/// holds the entries `(r, c)` with `r <= c`, rows ascending, so that its diagonal (every SPD
/// operator stores it) comes last. An entry off the diagonal is one value for `a_rc` and
/// `a_cr`, so the operator is symmetric to the bit and costs 12 bytes a pair of entries where
/// both triangles took 24 (the two-phase momentum at 89,856 cells: 24 MB against 44). Its
/// products read each stored value once for both of its entries ([`Self::apply`]); faer's
/// factorisations read it as `Side::Upper`; the multigrid's rows go through a transposed index
/// ([`UpperRows`]). Assemblies keep each entry's slot, so that refilling the values on the fixed
/// pattern costs one scatter per contribution.
#[derive(Clone, Debug)]
pub struct SpdMatrix {
    n: usize,
    /// 32-bit indices (faer takes them): 4 bytes an entry less than `usize` (a matrix has fewer
    /// than 2^32 entries, checked when the pattern is built)
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    values: Vec<f64>,
}

impl SpdMatrix {
    /// Build the pattern from `(row, col)` pairs (duplicates allowed; a pair and its mirror are
    /// one entry, so either or both may be listed). Returns the matrix (values zero) and, for
    /// each pair, its slot in `values` (a pair and its mirror share it).
    pub fn from_pairs(n: usize, pairs: &[(usize, usize)]) -> (Self, Vec<usize>) {
        let (m, slots) = Self::from_pattern(n, || pairs.iter().copied());
        (m, slots.into_iter().map(|s| s as usize).collect())
    }

    /// The pattern of the `(row, col)` pairs of `pairs()` (duplicates allowed; a pair and its
    /// mirror are one entry, stored in the upper triangle), values zero. `pairs()` is called twice and must give the same sequence
    /// each time, so that a pair list too large to hold is never stored: memory besides the
    /// matrix is 4 bytes per pair (a column-bucketed row list, dropped on return), where a list
    /// of `(usize, usize)` pairs and per-column vectors took 40 (at 10^5 cells the viscous
    /// operator lists 5 10^6 pairs).
    pub fn pattern<I: Iterator<Item = (usize, usize)>>(n: usize, pairs: impl Fn() -> I) -> Self {
        // counting sort of the pairs by column
        let mut start = vec![0usize; n + 1];
        for (r, c) in pairs() {
            debug_assert!(r < n && c < n);
            start[r.max(c) + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let total = start[n];
        assert!(
            u32::try_from(total).is_ok() && u32::try_from(n).is_ok(),
            "pattern too large"
        );
        let mut bucket = vec![0u32; total];
        let mut fill = start.clone();
        for (r, c) in pairs() {
            let (r, c) = (r.min(c), r.max(c));
            bucket[fill[c]] = r as u32;
            fill[c] += 1;
        }
        drop(fill);
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx: Vec<u32> = Vec::new();
        col_ptr.push(0u32);
        for c in 0..n {
            let col = &mut bucket[start[c]..start[c + 1]];
            col.sort_unstable();
            let mut last = None;
            for &r in col.iter() {
                if last != Some(r) {
                    row_idx.push(r);
                    last = Some(r);
                }
            }
            col_ptr.push(u32::try_from(row_idx.len()).expect("fewer than 2^32 matrix entries"));
        }
        drop(bucket);
        drop(start);
        row_idx.shrink_to_fit();
        let nnz = row_idx.len();
        Self {
            n,
            col_ptr,
            row_idx,
            values: vec![0.0; nnz],
        }
    }

    /// [`Self::pattern`] and, for each pair, its slot in `values` (4 more bytes per pair).
    pub fn from_pattern<I: Iterator<Item = (usize, usize)>>(
        n: usize,
        pairs: impl Fn() -> I,
    ) -> (Self, Vec<u32>) {
        let m = Self::pattern(n, &pairs);
        let slots = pairs()
            .map(|(r, c)| m.slot(r, c).expect("pair in pattern") as u32)
            .collect();
        (m, slots)
    }

    /// The matrix of a symmetric list of entries (both triangles listed, or the upper one): the
    /// pattern of all the pairs, the sum of the values of those on or above the diagonal.
    pub fn from_triplets(n: usize, pairs: &[(usize, usize)], vals: &[f64]) -> Self {
        assert_eq!(pairs.len(), vals.len());
        let (mut m, slots) = Self::from_pairs(n, pairs);
        for ((&(r, c), &s), &v) in pairs.iter().zip(&slots).zip(vals) {
            if r <= c {
                m.values[s] += v;
            }
        }
        m
    }

    /// The place of the entry `(r, c)` in its stored column, `max(r, c)`, as a byte (an
    /// assembly keeps it instead of a 4-byte slot: the columns of the MAC operators hold a few
    /// tens of entries); [`Self::at`] turns it back into a slot. Panics if the entry is not in
    /// the pattern or its column holds 255 entries or more.
    pub fn offset(&self, r: usize, c: usize) -> u8 {
        let s = self.slot(r, c).expect("entry in pattern");
        u8::try_from(s - self.col_range(r.max(c)).start)
            .ok()
            .filter(|&o| o != u8::MAX)
            .expect("a matrix column of fewer than 255 entries")
    }

    /// The slot in `values` of the entry `(r, c)` (and of its mirror `(c, r)`), if it is in
    /// the pattern (a binary search in column `max(r, c)`).
    #[inline]
    pub fn slot(&self, r: usize, c: usize) -> Option<usize> {
        let (r, c) = (r.min(c), r.max(c));
        let range = self.col_range(c);
        let rows = &self.row_idx[range.clone()];
        rows.binary_search(&(r as u32))
            .ok()
            .map(|p| range.start + p)
    }
    #[inline]
    pub fn n(&self) -> usize {
        self.n
    }
    /// The stored entries (the upper triangle's).
    #[inline]
    pub fn nnz(&self) -> usize {
        self.values.len()
    }
    /// The entries of both triangles: those a product reads and the work counts weigh
    /// ([`iteration_work`]).
    pub fn nnz_full(&self) -> usize {
        let diagonal = (0..self.n)
            .filter(|&c| {
                let r = self.col_range(c);
                !r.is_empty() && self.row_idx[r.end - 1] as usize == c
            })
            .count();
        2 * self.values.len() - diagonal
    }
    /// The slot of the entry whose place in column `col` is `offset` ([`Self::offset`]: `col`
    /// is the larger of its row and column).
    #[inline]
    pub fn at(col_ptr: &[u32], col: usize, offset: u8) -> usize {
        col_ptr[col] as usize + offset as usize
    }
    #[inline]
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }
    /// The column pointers, the row indices and the values, to write.
    #[inline]
    pub fn parts_mut(&mut self) -> (&[u32], &[u32], &mut [f64]) {
        (&self.col_ptr, &self.row_idx, &mut self.values)
    }
    #[inline]
    pub fn values(&self) -> &[f64] {
        &self.values
    }
    pub fn col_ptr(&self) -> &[u32] {
        &self.col_ptr
    }
    pub fn row_idx(&self) -> &[u32] {
        &self.row_idx
    }
    /// The stored entries of column `c`: their range in [`Self::values`].
    #[inline]
    pub fn col_range(&self, c: usize) -> std::ops::Range<usize> {
        self.col_ptr[c] as usize..self.col_ptr[c + 1] as usize
    }
    /// A faer view of the stored upper triangle (for faer's factorisations, `Side::Upper`).
    pub fn as_faer(&self) -> SparseColMatRef<'_, u32, f64> {
        // SAFETY: the pattern is built by `from_pairs`: column pointers increase, row indices
        // are sorted, unique and below n in every column (checked once in debug builds)
        debug_assert!(self.col_ptr.windows(2).all(|w| w[0] <= w[1]));
        let sym = unsafe {
            SymbolicSparseColMatRef::new_unchecked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            )
        };
        SparseColMatRef::new(sym, &self.values)
    }
    /// `y = A x`: each stored value once, for its column's dot product and, off the diagonal,
    /// its mirror's scatter into `y` (one pass over the upper triangle, half the bytes that a
    /// product by both triangles read).
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert!(x.len() == self.n && y.len() == self.n);
        upper_product(&self.col_ptr, &self.row_idx, &self.values, x, y);
    }
    /// `s_i += sum_j |a_ij| |x_j|` (the scale of a componentwise backward error).
    fn add_abs_apply(&self, x: &[f64], s: &mut [f64]) {
        for c in 0..self.n {
            let range = self.col_range(c);
            let xc = x[c].abs();
            for (&r, &v) in self.row_idx[range.clone()].iter().zip(&self.values[range]) {
                let r = r as usize;
                s[r] += v.abs() * xc;
                if r != c {
                    s[c] += v.abs() * x[r].abs();
                }
            }
        }
    }
    /// The diagonal (0 where not stored).
    pub fn diagonal(&self) -> Vec<f64> {
        (0..self.n)
            .map(|c| {
                let r = self.col_range(c);
                match r.end.checked_sub(1) {
                    Some(k) if k >= r.start && self.row_idx[k] as usize == c => self.values[k],
                    _ => 0.0,
                }
            })
            .collect()
    }
}

/// `y = A x` for the symmetric `A` stored as its upper triangle in compressed columns (`ptr`,
/// `idx`, `val`: [`SpdMatrix`]): each stored value once, for its column's dot product and, off
/// the diagonal, its mirror's scatter.
pub(crate) fn upper_product(ptr: &[u32], idx: &[u32], val: &[f64], x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    for (c, &xc) in x.iter().enumerate() {
        let range = ptr[c] as usize..ptr[c + 1] as usize;
        let mut s = 0.0;
        for (&r, &v) in idx[range.clone()].iter().zip(&val[range]) {
            let r = r as usize;
            if r == c {
                s += v * xc;
            } else {
                s += v * x[r];
                y[r] += v * xc;
            }
        }
        y[c] += s;
    }
}

/// The operator as faer's CG applies it ([`SpdMatrix::apply`]).
#[derive(Debug, Clone, Copy)]
struct Upper<'a>(&'a SpdMatrix);

impl LinOp<f64> for Upper<'_> {
    fn apply_scratch(&self, _: usize, _: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.0.n
    }
    fn ncols(&self) -> usize {
        self.0.n
    }
    fn apply(&self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _: Par, _: &mut MemStack) {
        for j in 0..rhs.ncols() {
            // (faer's CG passes contiguous columns)
            let x = rhs.col(j).try_as_col_major().expect("a contiguous column");
            let y = faer::reborrow::ReborrowMut::rb_mut(&mut out)
                .col_mut(j)
                .try_as_col_major_mut()
                .expect("a contiguous column");
            self.0.apply(x.as_slice(), y.as_slice_mut());
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, s: &mut MemStack) {
        self.apply(out, rhs, par, s);
    }
}

/// The rows of an upper-triangle matrix, for the multigrid: row `i` is column `i`'s stored
/// entries (the columns `j <= i`) and then, through this index, the entries `(i, j)`, `j > i`,
/// of the later columns (their columns and slots; 8 bytes a stored entry off the diagonal, made
/// once for a pattern), so that every row is read in ascending columns.
#[derive(Debug)]
pub(crate) struct UpperRows {
    ptr: Vec<u32>,
    col: Vec<u32>,
    slot: Vec<u32>,
    /// the pattern it was made for: its size and stored entries
    shape: (usize, usize),
}

impl UpperRows {
    pub(crate) fn new(a: &SpdMatrix) -> Self {
        let n = a.n;
        let mut ptr = vec![0u32; n + 1];
        for c in 0..n {
            for k in a.col_range(c) {
                let r = a.row_idx[k] as usize;
                if r != c {
                    ptr[r + 1] += 1;
                }
            }
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        let total = ptr[n] as usize;
        let mut col = vec![0u32; total];
        let mut slot = vec![0u32; total];
        let mut fill: Vec<u32> = ptr[..n].to_vec();
        // (columns ascending: each row's later columns come out ascending)
        for c in 0..n {
            for k in a.col_range(c) {
                let r = a.row_idx[k] as usize;
                if r != c {
                    let p = fill[r] as usize;
                    col[p] = c as u32;
                    slot[p] = k as u32;
                    fill[r] += 1;
                }
            }
        }
        Self {
            ptr,
            col,
            slot,
            shape: (n, a.nnz()),
        }
    }
    /// `f(j, a_ij)` for the entries of row `i` of `a`, columns ascending.
    pub(crate) fn for_row(&self, a: &SpdMatrix, i: usize, mut f: impl FnMut(usize, f64)) {
        for k in a.col_range(i) {
            f(a.row_idx[k] as usize, a.values[k]);
        }
        for p in self.ptr[i] as usize..self.ptr[i + 1] as usize {
            f(self.col[p] as usize, a.values[self.slot[p] as usize]);
        }
    }
    /// Made for the pattern of `a` (its size and stored entries).
    pub(crate) fn fits(&self, a: &SpdMatrix) -> bool {
        self.shape == (a.n, a.nnz())
    }
    pub(crate) fn view<'a>(&'a self, a: &'a SpdMatrix) -> crate::amg::CsrView<'a> {
        debug_assert!(self.fits(a));
        crate::amg::CsrView {
            ptr: &a.col_ptr,
            idx: &a.row_idx,
            val: &a.values,
            tptr: &self.ptr,
            tcol: &self.col,
            tslot: &self.slot,
        }
    }
}

/// Fill-reducing ordering by geometric nested dissection: the unknowns, with a position each, are
/// split at the median of their longer extent; the unknowns of the high side that touch the low
/// side (in the matrix graph) form the separator, numbered after both halves, recursively. On a
/// 2D grid this gives the O(N log N) fill of nested dissection (George 1973), below what the
/// minimum-degree ordering reaches on the MAC operators (measured in benches/step.rs).
/// Returns the elimination order (`order[new] = old`).
pub fn nested_dissection(a: &SpdMatrix, coords: &[[f64; 2]]) -> Vec<usize> {
    assert_eq!(coords.len(), a.n());
    let mut order = Vec::with_capacity(a.n());
    let mut side = vec![0u8; a.n()];
    let all: Vec<usize> = (0..a.n()).collect();
    nd_recurse(a, coords, all, &mut order, &mut side);
    order
}

fn nd_recurse(
    a: &SpdMatrix,
    coords: &[[f64; 2]],
    set: Vec<usize>,
    order: &mut Vec<usize>,
    side: &mut [u8],
) {
    const LEAF: usize = 48;
    if set.len() <= LEAF {
        order.extend_from_slice(&set);
        return;
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &v in &set {
        for d in 0..2 {
            lo[d] = lo[d].min(coords[v][d]);
            hi[d] = hi[d].max(coords[v][d]);
        }
    }
    let axis = if hi[0] - lo[0] >= hi[1] - lo[1] { 0 } else { 1 };
    let mut keys: Vec<f64> = set.iter().map(|&v| coords[v][axis]).collect();
    let mid = keys.len() / 2;
    keys.select_nth_unstable_by(mid, |a, b| a.partial_cmp(b).unwrap());
    let cut = keys[mid];
    // 1: low side, 2: high side, 3: separator; 0: outside this set
    for &v in &set {
        side[v] = if coords[v][axis] < cut { 1 } else { 2 };
    }
    // the separator: the high unknowns with a low neighbour (each stored entry `(w, v)`,
    // `w <= v`, is an edge of both: the upper triangle holds every edge once)
    let (cp, ri) = (a.col_ptr(), a.row_idx());
    for &v in &set {
        for &w in &ri[cp[v] as usize..cp[v + 1] as usize] {
            let w = w as usize;
            match (side[v], side[w]) {
                (2, 1) => side[v] = 3,
                (1, 2) => side[w] = 3,
                _ => {}
            }
        }
    }
    let mut low = Vec::new();
    let mut high = Vec::new();
    let mut sep = Vec::new();
    for &v in &set {
        match side[v] {
            1 => low.push(v),
            2 => high.push(v),
            3 => sep.push(v),
            _ => {}
        }
        side[v] = 0;
    }
    if low.is_empty() || high.is_empty() {
        // degenerate split (all positions equal along the axis): stop here
        order.extend(low);
        order.extend(high);
        order.extend(sep);
        return;
    }
    nd_recurse(a, coords, low, order, side);
    nd_recurse(a, coords, high, order, side);
    order.extend(sep);
}

/// The preconditioner of a CG solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precond {
    /// Sparse Cholesky factor reused over steps; refreshed when CG needs more than `refactor_iters`.
    Cholesky,
    /// Factorise at every solve.
    Direct,
    /// Cholesky factors of the diagonal blocks given by `SpdSolver::set_blocks` (block Jacobi:
    /// for the momentum, the x- and y-velocity blocks), reused like `cholesky`
    BlockCholesky,
    /// Incomplete Cholesky, zero fill.
    Ic0,
    /// Inverse diagonal.
    Jacobi,
    /// Smoothed-aggregation algebraic multigrid, one symmetric V-cycle per iteration
    /// ([`crate::amg`]); the hierarchy is reused over solves like `cholesky`'s factor. Memory and
    /// work linear in the unknowns.
    Amg,
    /// `cholesky` while the factor it would make (its core's where the operator has one) fits in
    /// `factor_limit_mb` (decided from the symbolic analysis at the first solve, before any
    /// numeric work), `amg` above; a multigrid solve that
    /// fails with a fresh hierarchy (a floating plug at a viscosity contrast of 1e6, where its CG
    /// stalls above the tolerance), or a failed set-up, switches the solver to the factor for the
    /// rest of the run.
    Auto,
}

impl Precond {
    /// A preconditioner kept over solves by the amortised refresh rule.
    fn reusable(self) -> bool {
        matches!(
            self,
            Precond::Cholesky | Precond::BlockCholesky | Precond::Amg
        )
    }

    /// The name a scene gives it.
    pub fn name(self) -> &'static str {
        match self {
            Precond::Cholesky => "cholesky",
            Precond::Direct => "direct",
            Precond::BlockCholesky => "block_cholesky",
            Precond::Ic0 => "ic0",
            Precond::Jacobi => "jacobi",
            Precond::Amg => "amg",
            Precond::Auto => "auto",
        }
    }
}

/// The speed of the multigrid set-up (sparse products: indirect, with markers) per counted
/// multiply-add over that of a V-cycle, measured on the dry collapse at 122,880 cells (one
/// thread, 12 set-ups and 185 iterations of the momentum system: 2.1e8 against 4.3e8 counted
/// operations per second; validation/benchmarks/README.md, multigrid).
const AMG_SETUP_SPEED_RATIO: f64 = 0.5;

/// The default `factor_limit_mb` of `auto`: see [`Precond::Auto`] and
/// validation/benchmarks/README.md ("precond = auto").
pub const DEFAULT_FACTOR_LIMIT_MB: f64 = 64.0;

/// The fill-reducing ordering of a Cholesky factor's symbolic analysis.
///
/// Neither ordering is the faster everywhere. Nested dissection makes fewer and larger
/// supernodes and more values; a factorisation's time is mostly its supernodes and its values
/// ([`FACTOR_RATE`]). On the Rondon dense column at 300 x 96 the two-field projection factorises
/// in 0.79x AMD's time with nested dissection (1.6x the values; the ratio of its factorisation
/// seconds to the momentum's is 1.97-2.08 against 2.46-2.64 over 36 runs of 88 steps on a noisy
/// machine), the momentum's core in the same time; on the 003 collapse at 576 x 156 nested dissection cost 4 %
/// more CPU and 7 % more memory (validation/benchmarks/README.md, "The ordering chosen by a model
/// of its time"). `auto` takes the one that a model of the time makes clearly faster.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FillOrdering {
    /// approximate minimum degree (faer's)
    Amd,
    /// geometric nested dissection ([`nested_dissection`]) where the solver knows the
    /// unknowns' positions ([`SpdSolver::set_coordinates`]), AMD where it does not
    NestedDissection,
    /// both analyses, and the one whose factorisation and solve the cost model
    /// [`ordering_cost`] makes faster by more than its error ([`ORDERING_TIE`]; AMD otherwise,
    /// where the positions are not known, where either analysis is simplicial, and with
    /// `precond = "auto"` where only AMD's factor is within `factor_limit_mb`)
    #[default]
    Auto,
}

impl FillOrdering {
    pub fn name(self) -> &'static str {
        match self {
            FillOrdering::Amd => "amd",
            FillOrdering::NestedDissection => "nested_dissection",
            FillOrdering::Auto => "auto",
        }
    }
}

/// Parameters of one family of solves.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverParams {
    /// preconditioner
    pub precond: Precond,
    /// true relative residual ||b - A x|| / ||b|| to reach
    pub rel_tol: f64,
    /// CG iterations allowed per solve (summed over restarts)
    pub max_iters: usize,
    /// with `cholesky`: refresh the factor when a solve needs more iterations than this (besides
    /// the amortised rule)
    pub refactor_iters: usize,
    /// with `cholesky`: cut a solve with a reused factor off (refactorise and solve again) once
    /// its iterations have cost as much as the last factorisation (at least 4 iterations)
    pub cost_cutoff: bool,
    /// the sparse Cholesky kernel: "auto" (faer's flop-ratio rule), "supernodal" or "simplicial"
    pub factorisation: Factorisation,
    /// with `amg`: the hierarchy's parameters
    pub amg: AmgParams,
    /// with `auto`: the largest Cholesky factor (its values, MB) kept; a larger one means `amg`
    pub factor_limit_mb: f64,
    /// with `cholesky` on a system whose second half couples to the first only on the diagonal
    /// (the two-phase momentum: fluid to grains through the drag, [`SpdSolver::set_split`]):
    /// factorise the first half's Schur complement with the second half's diagonal instead of
    /// the whole operator ([`Elimination`])
    pub elimination: Elimination,
    /// with `cholesky` on an operator with unknowns declared reducible
    /// ([`SpdSolver::set_reducible`]: the two-phase grains' velocities and solid pressures):
    /// factorise only the *core*, the unknowns that couple to others (and a halo of
    /// [`CORE_HALO`] layers of reducible ones around them), and solve the decoupled rest by
    /// their diagonal, which is exact for them ([`Core`])
    pub reduce: bool,
    /// the factors' fill-reducing ordering ([`FillOrdering`])
    pub ordering: FillOrdering,
    /// with a Cholesky factor (`cholesky`, `block_cholesky`, `auto` on the factor): keep it
    /// for reuse over solves by the amortised rule (true), or make it at every solve, as
    /// `direct` does (false: the two-phase systems' default, whose operators change at every
    /// pass, so that a kept factor is storage held through the other system's solve; it is
    /// lent to that system instead, [`SpdSolver::lend_storage`]). No effect on the multigrid.
    pub reuse_factor: bool,
}

/// Whether a split operator ([`SpdSolver::set_split`]) is factorised whole or through the
/// elimination of its second half by that half's diagonal.
///
/// With `A = [[A_11, C], [C, A_22]]`, `C` diagonal, and `D = diag(A_22)`, the preconditioner is
/// the exact inverse of `P = [[A_11, C], [C, D]]`, through the Cholesky factor of
/// `S = A_11 - C D^-1 C` (the pattern of `A_11`: for the two-phase momentum about a quarter of
/// the whole factor's values and 3.5-4.6x less time to factorise, measured at 28,800 and 89,856
/// cells, since the whole operator's separators hold both phases' unknowns):
///
/// ```text
///   P^-1 r:  S y_1 = r_1 - C D^-1 r_2,   y_2 = D^-1 (r_2 - C y_1)
/// ```
///
/// `P` is SPD when `D > 0` and `S` is; for the two-phase momentum `A_11 = M_s + K_s + B`,
/// `C = -B`, `D = M_f + B + diag(K_f) > B` (masses over dt, viscous operators, drag per face),
/// so `S = M_s + K_s + B (1 - B / D)` is (a factorisation that fails falls back to the whole
/// operator). `A - P = [[0, 0], [0, A_22 - D]]`: CG converges at the rate of the off-diagonal
/// part of `A_22` against its diagonal. With `g` the largest row sum of `|A_22 - D|` scaled
/// symmetrically by `D`, the condition number is about `(1 + g) / (1 - g)` (measured on the
/// Rondon column at 300 x 96: `g` = 0.23, 8-11 iterations for a residual reduction of 1e-10, a
/// rate of 0.1 per iteration, where that bound predicts 0.12). The bound is a Gershgorin bound
/// and says nothing once `g >= 1`, where the fluid's viscous rows outweigh their diagonals
/// somewhere: the elimination may still converge fast (the loose 003 column at 192 x 52, most
/// of its steps with `g >= 1`: 19 iterations a solve) or slowly (the dense one at St = 6e-3, a
/// clear fluid of 1.3 Pa s above the column: 138), so `auto` also weighs the iterations it
/// measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Elimination {
    /// at every factorisation, whichever costs fewer counted operations for a fresh factor's
    /// solve: the whole factor and one iteration, or the eliminated factor and its iterations,
    /// the fewer of the bound on `g` and those its last fresh factor took (measured); with
    /// `precond = "auto"`, the whole factor only within `factor_limit_mb`
    #[default]
    Auto,
    /// always the whole operator
    Off,
    /// always eliminated (where the operator is split and its `D` is positive)
    On,
}

/// Which sparse Cholesky kernel faer uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Factorisation {
    /// supernodal (dense blocks; measured 2-3x faster than simplicial on the MAC operators from
    /// 5,000 unknowns up, benches/step.rs)
    #[default]
    Supernodal,
    Simplicial,
    /// faer's choice by flop ratio
    Auto,
}

impl SolverParams {
    fn supernodal_threshold(&self) -> faer::sparse::linalg::SupernodalThreshold {
        use faer::sparse::linalg::SupernodalThreshold as T;
        match self.factorisation {
            Factorisation::Supernodal => T::FORCE_SUPERNODAL,
            Factorisation::Simplicial => T::FORCE_SIMPLICIAL,
            Factorisation::Auto => T::AUTO,
        }
    }
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            precond: Precond::Cholesky,
            rel_tol: 1e-9,
            max_iters: 2000,
            refactor_iters: 40,
            cost_cutoff: true,
            factorisation: Factorisation::Supernodal,
            amg: AmgParams::default(),
            factor_limit_mb: DEFAULT_FACTOR_LIMIT_MB,
            elimination: Elimination::Auto,
            reduce: true,
            ordering: FillOrdering::Auto,
            reuse_factor: true,
        }
    }
}

/// What a solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SolveInfo {
    /// CG iterations (all restarts)
    pub iterations: usize,
    /// true relative residual ||b - A x|| / ||b|| at exit
    pub rel_residual: f64,
    /// accepted at the round-off floor: the relative residual is above the tolerance but the
    /// componentwise backward error is at most [`BACKWARD_ERROR_FLOOR`] (a badly scaled system
    /// whose relative residual cannot reach the tolerance in floating point)
    pub roundoff: bool,
    /// the componentwise backward error of a solve accepted at the round-off floor (else 0)
    pub backward_error: f64,
    /// a numeric factorisation was computed for this solve
    pub factorised: bool,
    /// preconditioned by the multigrid
    pub multigrid: bool,
    /// wall seconds in factorisation and in the Krylov iterations
    pub factor_seconds: f64,
    pub solve_seconds: f64,
}

/// The componentwise backward error below which a solve is accepted whatever its relative
/// residual: 64 units of round-off, a solution exact to the precision of the data (measured on
/// the two-field projection of a creeping packing, validation/pailha: relative residual 1.6e-10
/// at a backward error of 1.1e-16, where CG restarted to its iteration limit and the step was
/// rejected).
pub const BACKWARD_ERROR_FLOOR: f64 = 64.0 * f64::EPSILON;

impl SolveInfo {
    /// The relative residual of a solve accepted on its tolerance; 0 for one accepted at the
    /// round-off floor (counted in [`SolverStats::roundoff`] with its own maximum).
    pub fn tolerance_residual(&self) -> f64 {
        if self.roundoff {
            0.0
        } else {
            self.rel_residual
        }
    }
}

/// Cumulative statistics of a solver over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverStats {
    pub solves: u64,
    pub iterations: u64,
    pub factorisations: u64,
    pub factor_seconds: f64,
    pub solve_seconds: f64,
    /// the largest true relative residual of the solves accepted on their tolerance
    pub max_rel_residual: f64,
    #[serde(flatten)]
    pub roundoff: RoundoffStats,
    /// solves preconditioned by the multigrid
    #[serde(default)]
    pub multigrid_solves: u64,
    /// with `auto`: switches from the multigrid to the factor after a failed solve
    #[serde(default)]
    pub precond_switches: u64,
    /// factorisations of a split operator through its eliminated half ([`Elimination`])
    #[serde(default)]
    pub eliminated_factorisations: u64,
    /// factorisations of a core ([`Core`]), the symbolic analyses of a new core, and over the
    /// core factorisations the unknowns kept and the unknowns of the matrices factorised
    #[serde(default)]
    pub core_factorisations: u64,
    #[serde(default)]
    pub core_rebuilds: u64,
    #[serde(default)]
    pub core_kept: u64,
    #[serde(default)]
    pub core_unknowns: u64,
    /// the largest Cholesky factor (its values, MB) held over the run: what `auto` compares with
    /// `factor_limit_mb` (0 on the multigrid)
    #[serde(default)]
    pub factor_mb_max: f64,
    /// symbolic analyses (each of them one analysis whether `auto` made one ordering or both;
    /// `auto`'s sizing of a factor and the split path's costing of the whole operator count as
    /// analyses too), and those that took nested dissection ([`FillOrdering`])
    #[serde(default)]
    pub analyses: u64,
    #[serde(default)]
    pub nested_analyses: u64,
}

/// The solves accepted at the round-off floor ([`SolveInfo::roundoff`]): how many, their largest
/// true relative residual and their largest componentwise backward error (in summary.json as
/// `roundoff_solves`, `max_roundoff_residual`, `max_backward_error`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoundoffStats {
    #[serde(default, rename = "roundoff_solves")]
    pub solves: u64,
    #[serde(default, rename = "max_roundoff_residual")]
    pub max_residual: f64,
    #[serde(default)]
    pub max_backward_error: f64,
}

impl RoundoffStats {
    pub fn merged(&self, o: &RoundoffStats) -> RoundoffStats {
        RoundoffStats {
            solves: self.solves + o.solves,
            max_residual: self.max_residual.max(o.max_residual),
            max_backward_error: self.max_backward_error.max(o.max_backward_error),
        }
    }
}

impl SolverStats {
    /// The statistics of two runs (or two segments of one) together.
    pub fn merged(&self, o: &SolverStats) -> SolverStats {
        SolverStats {
            solves: self.solves + o.solves,
            iterations: self.iterations + o.iterations,
            factorisations: self.factorisations + o.factorisations,
            factor_seconds: self.factor_seconds + o.factor_seconds,
            solve_seconds: self.solve_seconds + o.solve_seconds,
            max_rel_residual: self.max_rel_residual.max(o.max_rel_residual),
            roundoff: self.roundoff.merged(&o.roundoff),
            multigrid_solves: self.multigrid_solves + o.multigrid_solves,
            precond_switches: self.precond_switches + o.precond_switches,
            eliminated_factorisations: self.eliminated_factorisations + o.eliminated_factorisations,
            core_factorisations: self.core_factorisations + o.core_factorisations,
            core_rebuilds: self.core_rebuilds + o.core_rebuilds,
            core_kept: self.core_kept + o.core_kept,
            core_unknowns: self.core_unknowns + o.core_unknowns,
            factor_mb_max: self.factor_mb_max.max(o.factor_mb_max),
            analyses: self.analyses + o.analyses,
            nested_analyses: self.nested_analyses + o.nested_analyses,
        }
    }
    fn add(&mut self, info: &SolveInfo) {
        self.solves += 1;
        self.multigrid_solves += info.multigrid as u64;
        self.iterations += info.iterations as u64;
        self.factorisations += info.factorised as u64;
        self.factor_seconds += info.factor_seconds;
        self.solve_seconds += info.solve_seconds;
        if info.roundoff {
            self.roundoff = self.roundoff.merged(&RoundoffStats {
                solves: 1,
                max_residual: info.rel_residual,
                max_backward_error: info.backward_error,
            });
        } else {
            self.max_rel_residual = self.max_rel_residual.max(info.rel_residual);
        }
    }
    /// The mean fraction of its matrix's unknowns that a core factorisation kept (1 without
    /// one).
    pub fn core_fraction(&self) -> f64 {
        if self.core_unknowns == 0 {
            1.0
        } else {
            self.core_kept as f64 / self.core_unknowns as f64
        }
    }
    pub fn mean_iterations(&self) -> f64 {
        if self.solves == 0 {
            0.0
        } else {
            self.iterations as f64 / self.solves as f64
        }
    }
}

/// The factor of one diagonal block (a principal submatrix of the operator).
#[derive(Debug)]
struct BlockFactor {
    start: usize,
    n: usize,
    /// the block's matrix and the slot in the full matrix's values of each of its values; none
    /// for a block that is the whole matrix, factorised from the operator itself (a copy and its
    /// map were 12 + 8 bytes a stored entry: 35 MB beside the factor at 94,080 cells)
    sub: Option<(SpdMatrix, Vec<u32>)>,
    symbolic: std::sync::Arc<SymbolicCholesky<u32>>,
    values: Vec<f64>,
    /// the block factorised through its core ([`Core`]): `symbolic` and `values` are the core's
    core: Option<CoreMap>,
}

/// How a block factorised through its core is applied: the kept unknowns (positions in the
/// block, ascending; the core's own list, shared) and the inverse diagonal of each decoupled
/// one, the others in ascending order (their positions are those `keep` leaves out: stored
/// with them, as `(u32, f64)` pairs of 16 bytes collected at a doubling capacity, they were
/// 6.3 MB at the peak of the Rondon column at 600 x 192).
#[derive(Debug)]
struct CoreMap {
    keep: std::sync::Arc<[u32]>,
    outside: Vec<f64>,
}

impl BlockFactor {
    /// `rows <- M^-1 rows` for the block's matrix `M`.
    fn solve_rows(&self, mut rows: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        let llt = faer::sparse::linalg::cholesky::LltRef::new(&self.symbolic, &self.values);
        let Some(c) = &self.core else {
            llt.solve_in_place_with_conj(Conj::No, rows, par, stack);
            return;
        };
        let mut t = faer::Mat::<f64>::zeros(c.keep.len(), rows.ncols());
        for j in 0..rows.ncols() {
            for (p, &i) in c.keep.iter().enumerate() {
                t[(p, j)] = rows[(i as usize, j)];
            }
        }
        llt.solve_in_place_with_conj(Conj::No, t.as_mut(), par, stack);
        for j in 0..rows.ncols() {
            for (p, &i) in c.keep.iter().enumerate() {
                rows[(i as usize, j)] = t[(p, j)];
            }
            let mut kept = c.keep.iter().copied().peekable();
            let mut inv = c.outside.iter();
            for i in 0..rows.nrows() {
                if kept.next_if_eq(&(i as u32)).is_none() {
                    rows[(i, j)] *= inv
                        .next()
                        .expect("an inverse diagonal per decoupled unknown");
                }
            }
        }
    }
}

/// A reusable Cholesky factor, of the whole operator or of each of its diagonal blocks (block
/// Jacobi), as a faer preconditioner.
#[derive(Debug)]
struct CholFactor {
    n: usize,
    blocks: Vec<BlockFactor>,
    /// the second half eliminated by its diagonal ([`Elimination`]): the one block is the
    /// factor of the first half's Schur complement
    elim: Option<Eliminated>,
}

/// The eliminated half of a split operator: `C` and `D^-1` per unknown of the second half.
#[derive(Debug)]
struct Eliminated {
    split: usize,
    c: Vec<f64>,
    dinv: Vec<f64>,
}

impl CholFactor {
    fn solve_in_place(&self, mut rhs: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        if let Some(e) = &self.elim {
            // P^-1 r: S y_1 = r_1 - C D^-1 r_2, y_2 = D^-1 (r_2 - C y_1)
            let b = &self.blocks[0];
            for j in 0..rhs.ncols() {
                for d in 0..e.c.len() {
                    let r2 = rhs[(e.split + d, j)];
                    rhs[(d, j)] -= e.c[d] * e.dinv[d] * r2;
                }
            }
            {
                let top = faer::reborrow::ReborrowMut::rb_mut(&mut rhs).subrows_mut(0, e.split);
                b.solve_rows(top, par, stack);
            }
            for j in 0..rhs.ncols() {
                for d in 0..e.c.len() {
                    let y1 = rhs[(d, j)];
                    let r2 = rhs[(e.split + d, j)];
                    rhs[(e.split + d, j)] = e.dinv[d] * (r2 - e.c[d] * y1);
                }
            }
            return;
        }
        for b in &self.blocks {
            let part = faer::reborrow::ReborrowMut::rb_mut(&mut rhs).subrows_mut(b.start, b.n);
            b.solve_rows(part, par, stack);
        }
    }
    fn scratch(&self, rhs_ncols: usize, par: Par) -> StackReq {
        StackReq::any_of(
            &self
                .blocks
                .iter()
                .map(|b| b.symbolic.solve_in_place_scratch::<f64>(rhs_ncols, par))
                .collect::<Vec<_>>(),
        )
    }
    /// The stored values of the factor (from its analyses: also once its values are lent,
    /// [`SpdSolver::lend_storage`]).
    fn nnz(&self) -> usize {
        self.blocks.iter().map(|b| b.symbolic.len_val()).sum()
    }
}

/// Storage for a factor's `len` values: the first of `candidates` whose capacity holds them,
/// its length set to `len` (the values are left as they are: a numeric factorisation writes
/// every one, as it does over the old factor's), the others freed before; a new allocation if
/// none holds them. The candidates are the solver's old factor's values and the storage another
/// solver lent it ([`SpdSolver::lend_storage`]).
fn factor_storage(candidates: [Option<Vec<f64>>; 2], len: usize) -> Vec<f64> {
    let mut pick = None;
    for v in candidates.into_iter().flatten() {
        if pick.is_none() && v.capacity() >= len {
            pick = Some(v);
        }
    }
    match pick {
        Some(mut v) => {
            if v.len() >= len {
                v.truncate(len);
            } else {
                v.resize(len, 0.0);
            }
            v
        }
        None => vec![0.0; len],
    }
}

/// The speed of faer's supernodal factorisation per counted operation over that of a
/// preconditioned CG iteration (two triangular solves and a product, memory-bound) per counted
/// operation: the ratio of a CG iteration's seconds per counted operation to a factorisation's,
/// medians over the solves of a run, one thread, measured on 2026-12-17: 003 collapse at 96 x 26,
/// two-phase momentum (9,740 unknowns) 5.2 and pore pressure (4,992) 3.5; dry collapse a = 0.5
/// at refine 2, momentum (61,344) 8.9 and pressure (30,720) 4.4. Their geometric mean, rounded.
const FACTOR_SPEED_RATIO: f64 = 5.0;

/// The work of a sparse Cholesky factorisation with this structure, in the units of
/// [`iteration_work`]: its multiply-adds (per supernode of `w` columns and `r` rows below
/// them, `w^3/3 + w^2 r + w r^2`: the diagonal block, the panel and the update; per column of a
/// simplicial factor with `c` entries, `c^2`), divided by [`FACTOR_SPEED_RATIO`]. A count, not
/// a measured time, so that the decisions it drives are the same in every run.
fn factor_work(sym: &SymbolicCholesky<u32>) -> f64 {
    let ops: f64 = match sym.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            let cp = s.col_ptr();
            (0..s.ncols())
                .map(|j| ((cp[j + 1] - cp[j]) as f64).powi(2))
                .sum()
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let (begin, end) = (s.supernode_begin(), s.supernode_end());
            let rows = s.col_ptr_for_row_idx();
            (0..s.n_supernodes())
                .map(|k| {
                    let w = (end[k] - begin[k]) as f64;
                    let r = (rows[k + 1] - rows[k]) as f64;
                    w * w * w / 3.0 + w * w * r + w * r * r
                })
                .sum()
        }
    };
    ops / FACTOR_SPEED_RATIO
}

/// The modelled time of a factorisation and of the solve it is made for, `t = ops / R + n_s C_s
/// + n_v (C_v + C_t)`, for [`FillOrdering::Auto`]'s choice ([`ordering_cost`]): `ops` its
/// multiply-adds, `n_s` its supernodes, `n_v` its stored values, `C_t` the time per value of one
/// preconditioned solve (the two triangular solves). Measured by the test
/// `factorisation_time_against_its_counts` on grid operators of 7,200 to 115,200 cells
/// (2026-12-24): R = 3.3-4.4e10 multiply-adds per second, C_s = 1.0-1.1 us, C_v = 10-11 ns fit
/// every factorisation within 13 % (two runs with faer's default two threads: these constants);
/// on one thread, as the runs factorise, R = 3.1e10, C_s = 0.97 us, C_v = 6.3 ns within 8 %, a
/// solve 2.4 ns per value. The constants weigh a factor's values about 1.3x more than one thread
/// costs them, which favours AMD (the smaller factor); either set makes the same choice on the
/// six cases. A factorisation's time is mostly its supernodes and its values, not its
/// multiply-adds (on the 300 x 96 grid AMD makes 7.5x the supernodes of nested dissection and
/// factorises 1.4x slower with 0.57x the multiply-adds).
const FACTOR_RATE: f64 = 3.8e10;
const SUPERNODE_SECONDS: f64 = 1.05e-6;
const VALUE_SECONDS: f64 = 10.3e-9;
const SOLVE_VALUE_SECONDS: f64 = 2.0e-9;

/// [`FillOrdering::Auto`] takes nested dissection only where its modelled cost is below this
/// fraction of AMD's. On the six cases of `factorisation_time_against_its_counts` the modelled
/// ratio of the two orderings' costs is within 0.13 of the measured one (it overstates nested
/// dissection's cost in four of them) and picks the faster in all six; on the 003 collapse at
/// 576 x 156 the model gave 0.99 and 1.00 for the projection and the momentum's core, where
/// nested dissection cost 4 % more CPU and 7 % more memory: within the band AMD, the smaller
/// factor, is kept.
const ORDERING_TIE: f64 = 0.95;

/// The modelled seconds of a fresh factor of `sym` and one solve with it (see [`FACTOR_RATE`]):
/// what [`FillOrdering::Auto`] compares. Not [`factor_work`], which the reuse policy weighs
/// against iterations and is kept as that policy was measured with.
fn ordering_cost(sym: &SymbolicCholesky<u32>) -> f64 {
    let supernodes = match sym.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => 0.0,
        SymbolicCholeskyRaw::Supernodal(s) => s.n_supernodes() as f64,
    };
    factor_work(sym) * FACTOR_SPEED_RATIO / FACTOR_RATE
        + SUPERNODE_SECONDS * supernodes
        + (VALUE_SECONDS + SOLVE_VALUE_SECONDS) * sym.len_val() as f64
}

/// The work of one CG iteration preconditioned by a factor of `factor_nnz` stored values: the
/// two triangular solves, the product with `a` (both triangles' entries: the counts, and the
/// decisions they drive, are those of the full storage that preceded the upper triangle) and the
/// vector updates, in multiply-adds.
fn iteration_work(a: &SpdMatrix, factor_nnz: usize) -> f64 {
    (2 * factor_nnz + a.nnz_full() + 5 * a.n()) as f64
}

impl LinOp<f64> for CholFactor {
    fn apply_scratch(&self, rhs_ncols: usize, par: Par) -> StackReq {
        self.scratch(rhs_ncols, par)
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        out.copy_from(rhs);
        self.solve_in_place(out, par, stack);
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack);
    }
}
impl FaerPrecond<f64> for CholFactor {
    fn apply_in_place_scratch(&self, rhs_ncols: usize, par: Par) -> StackReq {
        self.scratch(rhs_ncols, par)
    }
    fn apply_in_place(&self, rhs: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        self.solve_in_place(rhs, par, stack);
    }
    fn conj_apply_in_place(&self, rhs: MatMut<'_, f64>, par: Par, stack: &mut MemStack) {
        self.solve_in_place(rhs, par, stack);
    }
}

/// The numeric Cholesky factorisation of `m` into `values` (one thread or the global setting).
fn llt_numeric(
    name: &'static str,
    symbolic: &SymbolicCholesky<u32>,
    values: &mut [f64],
    m: &SpdMatrix,
) -> Result<()> {
    let par = SpdSolver::par();
    let req = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
    let mut buf = MemBuffer::new(req);
    symbolic
        .factorize_numeric_llt(
            values,
            m.as_faer(),
            Side::Upper,
            LltRegularization::default(),
            par,
            MemStack::new(&mut buf),
            Default::default(),
        )
        .map(|_| ())
        .map_err(|e| Error::Solve {
            system: name,
            message: format!(
                "Cholesky factorisation failed ({e:?}): the operator is not positive definite"
            ),
        })
}

/// The principal submatrix on rows and columns `start..end`, and the slots of its values in `a`.
fn principal_block(a: &SpdMatrix, start: usize, end: usize) -> (SpdMatrix, Vec<u32>) {
    let keep: Vec<u32> = (start as u32..end as u32).collect();
    principal_subset(a, &keep)
}

/// Layers of reducible unknowns (neighbours in the operator's pattern) that a core keeps around
/// its coupled unknowns, so that the coupled set can move by that much (a grain front by two
/// cells) before the core is analysed again.
pub const CORE_HALO: usize = 2;

/// A core is analysed again (smaller) once its coupled unknowns with their halo fill less than
/// this fraction of its reducible unknowns.
const CORE_SHRINK: f64 = 0.7;

/// The largest fraction of a matrix's unknowns that a core keeps; above it the whole matrix is
/// factorised (a core copies its values, and saves little there).
const CORE_MAX_FRACTION: f64 = 0.85;

/// The core of a matrix `M` whose unknowns split into the *coupled* ones (a non-zero value off
/// the diagonal of their row, or not declared reducible: [`SpdSolver::set_reducible`]) and the
/// *decoupled* rest, whose rows hold their diagonal only. Ordering the decoupled ones last,
///
/// ```text
///   M = [[M_kk, 0], [0, D_oo]],   M^-1 r = [M_kk^-1 r_k; D_oo^-1 r_o]
/// ```
///
/// exactly, for any kept set `k` that contains the coupled unknowns: the core factorises `M_kk`
/// alone (its own symbolic analysis, made again only when a coupled unknown leaves the kept set
/// or the kept set has become too large, [`CORE_HALO`], [`CORE_SHRINK`]). For the two-phase
/// model the decoupled unknowns are the grains' velocities outside contact in the momentum's
/// Schur complement (no solid stress there: `eta_s = 0`, no bulk term) and the solid pressures
/// outside contact in the two-field projection (held at zero, [`crate::twophase::projection`]):
/// on the Rondon column about three quarters of the grains' unknowns.
struct Core {
    /// the kept unknowns (ascending) and a flag per unknown of `M`
    keep: std::sync::Arc<[u32]>,
    in_keep: Vec<bool>,
    /// `M_kk` and the slot in `M`'s values of each of its values
    sub: SpdMatrix,
    map: Vec<u32>,
    symbolic: std::sync::Arc<SymbolicCholesky<u32>>,
    /// factorisations since the core was made (its size is checked every
    /// [`CORE_SHRINK_EVERY`]th)
    uses: u32,
}

/// How often (in factorisations) a core that still holds its coupled unknowns is checked for
/// having become too large for them ([`CORE_SHRINK`]): the check grows the coupled set by the
/// halo, a pass over the matrix per layer.
const CORE_SHRINK_EVERY: u32 = 8;

/// A core as a checkpoint keeps it ([`SpdSolver::core_states`]), so that a restarted run
/// factorises the same kept unknowns in the same order as the run it continues (bit for bit):
/// the size of the matrix, the kept unknowns as runs `[first, count]`, and the factorisations
/// since the core was made.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CoreState {
    pub n: usize,
    pub runs: Vec<[u32; 2]>,
    pub uses: u32,
}

/// The principal submatrix on the ascending unknowns `keep` of `a`, and the slots of its values
/// in `a` (4 bytes each: a matrix has fewer than 2^32 entries). Built in place: the kept rows of
/// a kept column are its rows in `a` (ascending) renumbered by an ascending map, so they stay
/// ascending, and the submatrix costs its own storage and its map only (through a list of pairs
/// and `from_pairs` it took 40 bytes an entry more while it was made: 80 MB at 90,000 cells).
fn principal_subset(a: &SpdMatrix, keep: &[u32]) -> (SpdMatrix, Vec<u32>) {
    let mut pos = vec![u32::MAX; a.n()];
    for (p, &i) in keep.iter().enumerate() {
        pos[i as usize] = p as u32;
    }
    let kept = |c: u32| {
        a.col_range(c as usize)
            .filter(|&k| pos[a.row_idx[k] as usize] != u32::MAX)
    };
    let total: usize = keep.iter().map(|&c| kept(c).count()).sum();
    let mut col_ptr = Vec::with_capacity(keep.len() + 1);
    let mut row_idx = Vec::with_capacity(total);
    let mut map = Vec::with_capacity(total);
    col_ptr.push(0u32);
    for &c in keep {
        for k in kept(c) {
            row_idx.push(pos[a.row_idx[k] as usize]);
            map.push(k as u32);
        }
        col_ptr.push(row_idx.len() as u32);
    }
    let sub = SpdMatrix {
        n: keep.len(),
        col_ptr,
        row_idx,
        values: vec![0.0; total],
    };
    (sub, map)
}

/// The leading principal block `M = A[..n, ..n] - diag(shift)` of an operator `A`, read in place:
/// the operator itself (`n = A.n()`, no shift), or the first half of a split operator with the
/// second eliminated by its diagonal, the Schur complement `A_11 - C D^-1 C` ([`Elimination`]),
/// whose core ([`Core`]) is then made and filled from `A`'s values without a copy of the block
/// (26 MB at 90,000 cells, kept between factorisations).
#[derive(Clone, Copy)]
struct Leading<'a> {
    a: &'a SpdMatrix,
    n: usize,
    shift: Option<&'a [f64]>,
}

impl<'a> Leading<'a> {
    fn whole(a: &'a SpdMatrix) -> Self {
        Self {
            a,
            n: a.n(),
            shift: None,
        }
    }
    /// The Schur complement `A_11 - C D^-1 C` of a split operator whose first `shift.len()`
    /// unknowns are the first half ([`schur_shift`]).
    fn schur(a: &'a SpdMatrix, shift: &'a [f64]) -> Self {
        Self {
            a,
            n: shift.len(),
            shift: Some(shift),
        }
    }
    fn n(&self) -> usize {
        self.n
    }
    /// The rows (below `n`) and slots in `A` of column `j`'s entries.
    fn column(&self, j: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.a
            .col_range(j)
            .map(|k| (self.a.row_idx[k] as usize, k))
            .filter(|&(i, _)| i < self.n)
    }
    /// The value of `M` in column `j` at slot `k` of `A` (on the diagonal or not).
    fn value(&self, on_diagonal: bool, j: usize, k: usize) -> f64 {
        let v = self.a.values[k];
        match self.shift {
            Some(s) if on_diagonal => v - s[j],
            _ => v,
        }
    }
    fn diagonal(&self, j: usize) -> f64 {
        let k = self
            .a
            .slot(j, j)
            .expect("an SPD operator stores its diagonal");
        self.value(true, j, k)
    }
}

/// The diagonal shift `C D^-1 C` of the Schur complement of a split operator whose second half
/// is eliminated by its diagonal `d`, `c` the coupling of each first-half unknown to its partner
/// ([`split_coupling`]).
fn schur_shift(c: &[f64], d: &[f64]) -> Vec<f64> {
    c.iter().zip(d).map(|(c, d)| c * c / d).collect()
}

/// The unknowns of `m` that couple: not reducible (`mask`), a non-zero value off the diagonal,
/// or a diagonal that is not positive (left to the factorisation to report).
///
/// (A pass over the leading block's values at every factorisation, read as slices of its
/// columns, which hold the block's rows only, each entry off the diagonal coupling both its
/// unknowns; through [`Leading::column`]'s filtered entries of both triangles it took 3.4 % of
/// the dense Rondon column's step.)
fn coupled_unknowns(m: Leading, mask: &[bool]) -> Vec<bool> {
    let n = m.n();
    let mut coupled: Vec<bool> = mask[..n].iter().map(|&r| !r).collect();
    // (the block's columns `j < n` hold rows `i <= j` only: the upper triangle)
    for j in 0..n {
        let range = m.a.col_range(j);
        let rows = &m.a.row_idx[range.clone()];
        let vals = &m.a.values[range];
        for (&i, &v) in rows.iter().zip(vals) {
            let i = i as usize;
            if i == j {
                let d = match m.shift {
                    Some(s) => v - s[j],
                    None => v,
                };
                if !(d > 0.0 && d.is_finite()) {
                    coupled[j] = true;
                }
            } else if v != 0.0 {
                coupled[i] = true;
                coupled[j] = true;
            }
        }
    }
    coupled
}

/// `set` grown by `layers` layers of reducible unknowns through the pattern of `m` (from a
/// reducible member to a reducible neighbour only, so that a non-reducible unknown, coupled to
/// everything around it, does not take the whole matrix in).
fn grow(m: Leading, mask: &[bool], set: &mut [bool], layers: usize) {
    let n = m.n();
    let mut front: Vec<bool> = (0..n).map(|j| set[j] && mask[j]).collect();
    for _ in 0..layers {
        // a pass over the block's stored entries a layer: each is an edge both ways
        let mut next = vec![false; n];
        for c in 0..n {
            for (i, _) in m.column(c) {
                if i == c {
                    continue;
                }
                for (from, to) in [(c, i), (i, c)] {
                    if front[from] && mask[to] && !set[to] {
                        set[to] = true;
                        next[to] = true;
                    }
                }
            }
        }
        front = next;
    }
}

/// Inverse-diagonal preconditioner.
#[derive(Debug)]
struct Jacobi {
    inv_diag: Vec<f64>,
}
impl LinOp<f64> for Jacobi {
    fn apply_scratch(&self, _: usize, _: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.inv_diag.len()
    }
    fn ncols(&self) -> usize {
        self.inv_diag.len()
    }
    fn apply(&self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _: Par, _: &mut MemStack) {
        for k in 0..rhs.ncols() {
            for i in 0..self.inv_diag.len() {
                out[(i, k)] = rhs[(i, k)] * self.inv_diag[i];
            }
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, s: &mut MemStack) {
        self.apply(out, rhs, par, s);
    }
}
impl FaerPrecond<f64> for Jacobi {}

/// Incomplete Cholesky with zero fill, stored as the ILU(0) factors of the symmetric matrix in
/// row-compressed form (both triangles, expanded from the stored upper one).
#[derive(Debug)]
struct Ic0 {
    n: usize,
    ptr: Vec<usize>,
    idx: Vec<usize>,
    /// position of the diagonal in each row
    diag: Vec<usize>,
    lu: Vec<f64>,
}

impl Ic0 {
    fn new(a: &SpdMatrix) -> Result<Self> {
        let n = a.n();
        let t = UpperRows::new(a);
        let mut ptr = Vec::with_capacity(n + 1);
        let mut idx = Vec::with_capacity(a.nnz_full());
        let mut lu = Vec::with_capacity(a.nnz_full());
        ptr.push(0);
        for i in 0..n {
            t.for_row(a, i, |j, v| {
                idx.push(j);
                lu.push(v);
            });
            ptr.push(idx.len());
        }
        let mut diag = vec![usize::MAX; n];
        for i in 0..n {
            for k in ptr[i]..ptr[i + 1] {
                if idx[k] == i {
                    diag[i] = k;
                }
            }
            if diag[i] == usize::MAX {
                return Err(Error::Solve {
                    system: "ic0",
                    message: format!("row {i} has no diagonal"),
                });
            }
        }
        let mut pos = vec![usize::MAX; n];
        for i in 0..n {
            for k in ptr[i]..ptr[i + 1] {
                pos[idx[k]] = k;
            }
            for k in ptr[i]..diag[i] {
                let col = idx[k];
                let piv = lu[diag[col]];
                if piv <= 0.0 {
                    return Err(Error::Solve {
                        system: "ic0",
                        message: format!("non-positive pivot at row {col}"),
                    });
                }
                let l = lu[k] / piv;
                lu[k] = l;
                for m in diag[col] + 1..ptr[col + 1] {
                    let p = pos[idx[m]];
                    if p != usize::MAX && idx[m] > col {
                        lu[p] -= l * lu[m];
                    }
                }
            }
            for k in ptr[i]..ptr[i + 1] {
                pos[idx[k]] = usize::MAX;
            }
        }
        Ok(Self {
            n,
            ptr,
            idx,
            diag,
            lu,
        })
    }
    fn solve(&self, x: &mut [f64]) {
        for i in 0..self.n {
            let mut s = x[i];
            for k in self.ptr[i]..self.diag[i] {
                s -= self.lu[k] * x[self.idx[k]];
            }
            x[i] = s;
        }
        for i in (0..self.n).rev() {
            let mut s = x[i];
            for k in self.diag[i] + 1..self.ptr[i + 1] {
                s -= self.lu[k] * x[self.idx[k]];
            }
            x[i] = s / self.lu[self.diag[i]];
        }
    }
}
impl LinOp<f64> for Ic0 {
    fn apply_scratch(&self, _: usize, _: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.n
    }
    fn ncols(&self) -> usize {
        self.n
    }
    fn apply(&self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _: Par, _: &mut MemStack) {
        let mut x = vec![0.0; self.n];
        for k in 0..rhs.ncols() {
            for i in 0..self.n {
                x[i] = rhs[(i, k)];
            }
            self.solve(&mut x);
            for i in 0..self.n {
                out[(i, k)] = x[i];
            }
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, s: &mut MemStack) {
        self.apply(out, rhs, par, s);
    }
}
impl FaerPrecond<f64> for Ic0 {}

enum PrecondState {
    None,
    Chol(CholFactor),
    Amg(Amg),
    Ic0(Ic0),
    Jacobi(Jacobi),
}

/// Something a solver makes when it needs it rather than keeps.
type Source<T> = Box<dyn Fn() -> T + Send + Sync>;

/// A solver for one family of SPD systems sharing a sparsity pattern (e.g. the momentum operator
/// of every time step). Keeps the symbolic analysis and the reusable factor between solves.
pub struct SpdSolver {
    name: &'static str,
    pub params: SolverParams,
    /// the symbolic analysis of the whole operator that `auto`'s decision made, kept for the
    /// first factorisation when it chose the factor (so the analysis is not done twice)
    symbolic: Option<std::sync::Arc<SymbolicCholesky<u32>>>,
    precond: PrecondState,
    stale: bool,
    /// positions of the unknowns, for nested dissection ([`FillOrdering`]; made when an
    /// analysis needs them, not kept: 16 bytes an unknown)
    coords: Option<Source<Vec<[f64; 2]>>>,
    /// diagonal blocks (contiguous ranges) factorised separately with `block_cholesky`
    blocks: Vec<(usize, usize)>,
    /// the near-null space of the operator and the nodes of its unknowns, for `amg` (none:
    /// every unknown a node, the constant vector); made for each set-up and dropped after it
    /// (at 94,080 cells the velocity candidates and nodes are 5.4 MB)
    near_null: Option<Source<NearNull>>,
    /// the operator's rows for the multigrid ([`UpperRows`]), made at its first set-up
    upper_rows: Option<UpperRows>,
    /// (work, solves) since the last factorisation, for the amortised refresh (work in the
    /// units of [`factor_work`])
    cycle: (f64, u64),
    /// solves so far, and the solve count before which every solve refactorises
    solves_done: u64,
    direct_until: u64,
    /// length of the current run of direct factorisations
    direct_span: u64,
    /// work of a factorisation and of one preconditioned CG iteration, counted from the factor's
    /// structure ([`factor_work`], [`iteration_work`]): deterministic, unlike measured seconds
    factor_w: f64,
    iter_w: f64,
    /// work of the first solve after the last refresh: a multigrid solve takes its iterations
    /// (10-60) even with a fresh hierarchy, and a reused one is judged against that
    fresh_w: f64,
    /// with `auto`: the preconditioner chosen (`cholesky` or `amg`), once decided
    auto_choice: Option<Precond>,
    /// the first unknown of an operator's second half that couples to the first only on the
    /// diagonal ([`Elimination`]), and what its factorisations keep
    split: Option<usize>,
    split_cache: SplitCache,
    /// the CG iterations of the last solve to `rel_tol` that began with a fresh eliminated
    /// factor: what the elimination costs, measured, against the bound of its `g`
    elim_iters: Option<u32>,
    /// the unknowns that may be left out of a factor where their rows are decoupled
    /// ([`SpdSolver::set_reducible`]), and the cores made so far (one per size of matrix
    /// factorised: the whole operator, a split operator's Schur complement)
    reducible: Option<Vec<bool>>,
    cores: Vec<Core>,
    /// the cores of the run a restart continues, made again at their first use
    resumed_cores: Vec<CoreState>,
    /// a core made by `auto` to size the factor, not yet used by a factorisation (its next
    /// [`Self::core_of`] does not count a use, so that `auto` factorises as `cholesky` does)
    fresh_core: bool,
    /// symbolic analyses since the last [`Self::note_factor`], and those that took nested
    /// dissection (moved into `stats` there: an analysis is made behind `&self`)
    analysed: std::cell::Cell<(u64, u64)>,
    /// storage for the next factorisation's values that another solver lent
    /// ([`Self::lend_storage`])
    lent: Option<Vec<f64>>,
    pub stats: SolverStats,
}

/// What the factorisations of a split operator keep: the work and length of the whole
/// operator's factor (the elimination is weighed against it), the symbolic analyses of the whole
/// operator and of the first half's Schur complement (which has the first half's pattern), each
/// only once a factorisation has used it (where the Schur complement's core is factorised they
/// are not: 34 and 9 MB at 90,000 cells), and the first half's block with its slots in the
/// whole operator and the slot of each of its diagonal values, only while the Schur complement
/// is factorised without a core (a core reads it in place: [`Leading`]; 26 MB at 90,000 cells).
#[derive(Default)]
struct SplitCache {
    whole_cost: Option<(f64, usize)>,
    whole: Option<std::sync::Arc<SymbolicCholesky<u32>>>,
    schur: Option<std::sync::Arc<SymbolicCholesky<u32>>>,
    sub: Option<(SpdMatrix, Vec<u32>, Vec<u32>)>,
}

/// The coupling `C` and diagonal `D` of the second half of `a` from `split` on, and `g`, the
/// largest row sum of the second half's off-diagonal values scaled by `D` symmetrically
/// (`sum_j |a_ij| / sqrt(d_i d_j)`); `None` unless `a` is split there as [`Elimination`] needs
/// (two halves of one size, each unknown of the second coupled to the first only through its
/// own counterpart, a positive `D`).
fn split_coupling(a: &SpdMatrix, split: usize) -> Option<(Vec<f64>, Vec<f64>, f64)> {
    let n = a.n();
    if n != 2 * split || split == 0 {
        return None;
    }
    // the diagonal first (a search per column), then one pass over the second half's columns
    // for the coupling and the row sums (two passes took 1.6 % of the dense Rondon column's step)
    let d: Vec<f64> = (split..n)
        .map(|j| a.slot(j, j).map_or(0.0, |k| a.values[k]))
        .collect();
    if !d.iter().all(|&x| x > 0.0 && x.is_finite()) {
        return None;
    }
    let isd: Vec<f64> = d.iter().map(|x| 1.0 / x.sqrt()).collect();
    let mut c = vec![0.0; split];
    // (the second half's columns hold all its rows' entries in the first half, and each of its
    // own entries off the diagonal once, for both rows)
    let mut row = vec![0.0; split];
    for j in split..n {
        for k in a.col_range(j) {
            let i = a.row_idx[k] as usize;
            if i < split {
                if i != j - split {
                    return None;
                }
                c[i] = a.values[k];
            } else if i != j {
                let v = a.values[k].abs();
                row[j - split] += v * isd[i - split];
                row[i - split] += v * isd[j - split];
            }
        }
    }
    let g = row.iter().zip(&isd).fold(0.0f64, |g, (r, s)| g.max(r * s));
    Some((c, d, g))
}

/// The CG iterations that a relative residual reduction `tol` takes at the condition number
/// `(1 + g) / (1 - g)` of an eliminated factor ([`Elimination`]); `None` for `g >= 1`.
fn eliminated_iterations(g: f64, tol: f64) -> Option<f64> {
    if !(g < 1.0) {
        return None;
    }
    let kappa = (1.0 + g) / (1.0 - g);
    let rho = (kappa.sqrt() - 1.0) / (kappa.sqrt() + 1.0);
    if rho <= f64::EPSILON {
        return Some(1.0);
    }
    Some((tol.ln() / rho.ln()).ceil().max(1.0))
}

impl SpdSolver {
    pub fn new(name: &'static str, params: SolverParams) -> Self {
        Self {
            name,
            params,
            symbolic: None,
            precond: PrecondState::None,
            stale: true,
            coords: None,
            blocks: Vec::new(),
            near_null: None,
            cycle: (0.0, 1),
            solves_done: 0,
            direct_until: 0,
            direct_span: 0,
            factor_w: 0.0,
            iter_w: 0.0,
            fresh_w: 0.0,
            auto_choice: None,
            split: None,
            split_cache: SplitCache::default(),
            elim_iters: None,
            upper_rows: None,
            reducible: None,
            cores: Vec::new(),
            resumed_cores: Vec::new(),
            fresh_core: false,
            analysed: std::cell::Cell::new((0, 0)),
            lent: None,
            stats: SolverStats::default(),
        }
    }

    /// The preconditioner in use: the configured one, or what `auto` chose (`auto` itself
    /// before the first solve).
    pub fn precond(&self) -> Precond {
        match (self.params.precond, self.auto_choice) {
            (Precond::Auto, Some(p)) => p,
            (p, _) => p,
        }
    }

    /// The symbolic Cholesky factorisation of the block `sub` in the ordering of
    /// `params.ordering` ([`FillOrdering`]), with the positions `coords` of its unknowns (from
    /// `start` on) or else those of [`Self::set_coordinates`] for nested dissection.
    fn symbolic_factor(
        &self,
        sub: &SpdMatrix,
        coords: Option<(&[[f64; 2]], usize)>,
    ) -> Result<SymbolicCholesky<u32>> {
        let owned;
        let coords = match (self.params.ordering, coords, &self.coords) {
            (FillOrdering::Amd, ..) => None,
            (_, Some(c), _) => Some(c),
            (_, None, Some(make)) => {
                owned = make();
                Some((&owned[..], 0))
            }
            (_, None, None) => None,
        };
        let threshold = self.params.supernodal_threshold();
        let name = self.name;
        let analyse = |ordering: SymmetricOrdering<'_, u32>| {
            factorize_symbolic_cholesky(
                sub.as_faer().symbolic(),
                Side::Upper,
                ordering,
                CholeskySymbolicParams {
                    supernodal_flop_ratio_threshold: threshold,
                    ..Default::default()
                },
            )
            .map_err(|e| Error::Solve {
                system: name,
                message: format!("{e:?}"),
            })
        };
        // nested dissection's permutation (forward and inverse), where the positions are known
        let nested_perm = coords.map(|(c, start)| {
            let fwd: Vec<u32> = nested_dissection(sub, &c[start..start + sub.n()])
                .into_iter()
                .map(|v| v as u32)
                .collect();
            let mut inv = vec![0u32; fwd.len()];
            for (new, &old) in fwd.iter().enumerate() {
                inv[old as usize] = new as u32;
            }
            (fwd, inv)
        });
        let analyse_nested = |(fwd, inv): &(Vec<u32>, Vec<u32>)| {
            analyse(SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(
                fwd,
                inv,
                sub.n(),
            )))
        };
        let (count, taken) = self.analysed.get();
        let supernodal =
            |x: &SymbolicCholesky<u32>| matches!(x.raw(), SymbolicCholeskyRaw::Supernodal(_));
        let chosen = match &nested_perm {
            Some(perm) if self.params.ordering == FillOrdering::NestedDissection => {
                analyse_nested(perm)?
            }
            Some(perm) => {
                // with `auto`, a factor above the limit means the multigrid: nested
                // dissection's more values must not push a factor that AMD keeps within it
                let limit = self.params.factor_limit_mb * 1e6 / 8.0;
                let fits = |x: &SymbolicCholesky<u32>| {
                    self.params.precond != Precond::Auto || x.len_val() as f64 <= limit
                };
                // the two analyses one after the other, each summarised and the first dropped
                // before the second is made, and the winner made again if it was the first: held
                // together beside the solver's live data, they set the resident peak of a core's
                // rebuild (the Rondon loose column at 600 x 192, 5 steps: 297 MB, 273.5 with AMD
                // alone, which `auto` chose there)
                let (nd_super, nd_cost, nd_fits) = {
                    let nd = analyse_nested(perm)?;
                    (supernodal(&nd), ordering_cost(&nd), fits(&nd))
                };
                let amd = analyse(SymmetricOrdering::Amd)?;
                // (the model is of the supernodal factorisation: a simplicial one keeps AMD)
                if nd_super
                    && supernodal(&amd)
                    && nd_cost < ORDERING_TIE * ordering_cost(&amd)
                    && (nd_fits || !fits(&amd))
                {
                    drop(amd);
                    analyse_nested(perm)?
                } else {
                    self.analysed.set((count + 1, taken));
                    return Ok(amd);
                }
            }
            None => {
                let amd = analyse(SymmetricOrdering::Amd)?;
                self.analysed.set((count + 1, taken));
                return Ok(amd);
            }
        };
        self.analysed.set((count + 1, taken + 1));
        Ok(chosen)
    }

    /// Give the positions of the unknowns (a function that makes them), so that an analysis
    /// may order them by nested dissection (`ordering`: `nested_dissection` or `auto`).
    pub fn set_coordinates(&mut self, coords: impl Fn() -> Vec<[f64; 2]> + Send + Sync + 'static) {
        self.coords = Some(Box::new(coords));
        self.symbolic = None;
        self.split_cache = SplitCache::default();
        self.cores.clear();
        self.stale = true;
    }

    /// Declare the operator split at `split` (of `2 split` unknowns): each unknown `split + d`
    /// of the second half couples to the first half only through unknown `d`, so that
    /// `cholesky` may eliminate the second half by its diagonal ([`Elimination`]). Checked at
    /// every factorisation: an operator that is not split so is factorised whole.
    pub fn set_split(&mut self, split: usize) {
        self.split = Some(split);
        self.split_cache = SplitCache::default();
        self.stale = true;
    }

    /// Factorise a split operator ([`SpdSolver::set_split`]) whole or eliminated, as
    /// `params.elimination` says ([`Elimination`]).
    fn factorise_split(&mut self, a: &SpdMatrix, split: usize) -> Result<()> {
        use std::sync::Arc;
        // the old factor's values, reused as storage when the new factor has their length
        let mut old = match std::mem::replace(&mut self.precond, PrecondState::None) {
            PrecondState::Chol(f) => f.blocks.into_iter().next().map(|b| b.values),
            _ => None,
        };
        // (storage that does not hold the new values is freed before they are allocated:
        // `factor_storage`, `core_factor`)
        let coupling = split_coupling(a, split);
        // the whole operator's analysis: its cost is kept, the analysis itself only once the
        // whole operator is factorised (made again then: the same ordering, deterministic)
        let mut whole = self.split_cache.whole.clone();
        if self.split_cache.whole_cost.is_none() {
            let sym = match self.symbolic.take() {
                Some(s) => s,
                None => Arc::new(self.symbolic_factor(a, None)?),
            };
            self.split_cache.whole_cost = Some((factor_work(&sym), sym.len_val()));
            whole = Some(sym);
        }
        let (whole_work, whole_len) = self.split_cache.whole_cost.expect("made above");
        let mut eliminated = None;
        if let Some((c, d, g)) = coupling {
            // S = A_11 - C D^-1 C, and its core (the grains' unknowns that couple), which reads
            // S in place from `a`
            let shift = schur_shift(&c, &d);
            let view = Leading::schur(a, &shift);
            let core = self
                .core_of(view, &mut old)?
                .map(|c| Arc::clone(&c.symbolic));
            // S itself only where it has no core: its block, kept while it is factorised
            // (taken out of the cache while the core borrows the solver)
            let m = match core {
                Some(_) => {
                    self.split_cache.sub = None;
                    None
                }
                None => {
                    if self.split_cache.sub.is_none() {
                        let (m, map) = principal_block(a, 0, split);
                        let diag = (0..split)
                            .map(|j| {
                                m.slot(j, j).expect("an SPD operator stores its diagonal") as u32
                            })
                            .collect();
                        self.split_cache.sub = Some((m, map, diag));
                    }
                    let (mut m, map, diag) = self.split_cache.sub.take().expect("made above");
                    for (k, &s) in map.iter().enumerate() {
                        m.values[k] = a.values[s as usize];
                    }
                    for j in 0..split {
                        m.values[diag[j] as usize] -= shift[j];
                    }
                    Some((m, map, diag))
                }
            };
            // the Schur complement's own analysis only where it has no core
            let schur = match (&core, &self.split_cache.schur) {
                (Some(_), _) => None,
                (None, Some(s)) => Some(Arc::clone(s)),
                (None, None) => {
                    let block = &m.as_ref().expect("made without a core").0;
                    let s = Arc::new(self.symbolic_factor(block, None)?);
                    self.split_cache.schur = Some(Arc::clone(&s));
                    Some(s)
                }
            };
            let (s_work, s_nnz) = match (&core, &schur) {
                (Some(sym), _) | (None, Some(sym)) => (factor_work(sym), sym.len_val()),
                (None, None) => unreachable!("made above"),
            };
            let w_whole = whole_work + iteration_work(a, whole_len);
            let it_s = iteration_work(a, s_nnz) + 4.0 * split as f64;
            // with `auto` on the factor, the whole one only within its limit: `auto` chose the
            // factor on the size of this one (also where `g >= 1` bounds no iterations: the
            // whole factor of the dense 003 collapse at 384 x 104 is 201 MB against the
            // eliminated core's 8.8, a peak of 385 MB against 184)
            let over_limit = self.params.precond == Precond::Auto
                && whole_len as f64 * 8.0 / 1e6 > self.params.factor_limit_mb;
            // the iterations: the bound of `g` (an upper bound, none where `g >= 1`) or those the
            // elimination took at its last fresh factor, whichever is fewer. The bound alone
            // kept the whole factor where the elimination converges fast: on the loose 003
            // column at 192 x 52 (St = 0.06) 1.8x the CPU and 1.7x the memory
            let measured = self.elim_iters.map(|m| m as f64);
            let iterations = match (
                eliminated_iterations(g, 0.5 * self.params.rel_tol),
                measured,
            ) {
                (Some(b), Some(m)) => Some(b.min(m)),
                (b, m) => b.or(m),
            };
            let take = match (self.params.elimination, iterations) {
                (Elimination::Off, _) => false,
                (Elimination::On, _) => true,
                (Elimination::Auto, Some(k)) => s_work + k * it_s < w_whole || over_limit,
                (Elimination::Auto, None) => over_limit,
            };
            if take {
                // (an analysis of the whole operator made for its cost is not kept)
                if self.split_cache.whole.is_none() {
                    whole = None;
                }
                let block = match core {
                    Some(sym) => {
                        let old = factor_storage([old.take(), self.lent.take()], sym.len_val());
                        self.core_factor(view, Some(old))
                            .ok()
                            .flatten()
                            .map(|(b, _)| b)
                    }
                    None => {
                        let schur = schur.expect("made above without a core");
                        let mut values =
                            factor_storage([old.take(), self.lent.take()], schur.len_val());
                        let block = &m.as_ref().expect("made without a core").0;
                        llt_numeric(self.name, &schur, &mut values, block)
                            .ok()
                            .map(|_| BlockFactor {
                                start: 0,
                                n: split,
                                sub: None,
                                symbolic: schur,
                                values,
                                core: None,
                            })
                    }
                };
                if let Some(block) = block {
                    self.factor_w = s_work;
                    self.iter_w = it_s;
                    let dinv = d.iter().map(|x| 1.0 / x).collect();
                    eliminated = Some(CholFactor {
                        n: a.n(),
                        blocks: vec![block],
                        elim: Some(Eliminated { split, c, dinv }),
                    });
                }
            }
            // (none where the core serves: dropped above)
            self.split_cache.sub = m;
        }
        let f = match eliminated {
            Some(f) => {
                self.stats.eliminated_factorisations += 1;
                f
            }
            None => {
                let whole = match whole {
                    Some(s) => s,
                    None => Arc::new(self.symbolic_factor(a, None)?),
                };
                self.split_cache.whole = Some(Arc::clone(&whole));
                let mut values = factor_storage([old.take(), self.lent.take()], whole.len_val());
                llt_numeric(self.name, &whole, &mut values, a)?;
                self.factor_w = factor_work(&whole);
                self.iter_w = iteration_work(a, whole.len_val());
                CholFactor {
                    n: a.n(),
                    blocks: vec![BlockFactor {
                        start: 0,
                        n: a.n(),
                        sub: None,
                        symbolic: whole,
                        values,
                        core: None,
                    }],
                    elim: None,
                }
            }
        };
        self.precond = PrecondState::Chol(f);
        Ok(())
    }

    /// Declare which unknowns may be left out of a Cholesky factor (`mask[i]`), as the core of
    /// [`Core`] does wherever such an unknown's row is decoupled (its diagonal alone); with
    /// `reduce`. For a split operator the mask's first half applies to the Schur complement.
    pub fn set_reducible(&mut self, mask: Vec<bool>) {
        self.reducible = Some(mask);
        self.cores.clear();
        self.stale = true;
    }

    /// The cores in use, for a checkpoint ([`CoreState`]).
    pub fn core_states(&self) -> Vec<CoreState> {
        self.cores
            .iter()
            .map(|c| {
                let mut runs: Vec<[u32; 2]> = Vec::new();
                for &j in c.keep.iter() {
                    match runs.last_mut() {
                        Some(r) if r[0] + r[1] == j => r[1] += 1,
                        _ => runs.push([j, 1]),
                    }
                }
                CoreState {
                    n: c.in_keep.len(),
                    runs,
                    uses: c.uses,
                }
            })
            .collect()
    }

    /// Go on with the cores of an earlier segment of the run (a restart): each is made again,
    /// with its kept unknowns, at the first factorisation of its size.
    pub fn resume_cores(&mut self, cores: Vec<CoreState>) {
        self.resumed_cores = cores;
    }

    /// Make the core of the given kept unknowns of `m`.
    fn make_core(&self, m: Leading, in_keep: Vec<bool>, uses: u32) -> Result<Core> {
        // (a slice at its length: collected from a filter, a vector grew by doubling)
        let keep: std::sync::Arc<[u32]> = (0..m.n())
            .filter(|&j| in_keep[j])
            .map(|j| j as u32)
            .collect();
        // (the kept rows of `A` are below `n`: the block's submatrix, its slots in `A`)
        let (sub, map) = principal_subset(m.a, &keep);
        let ordered = self.params.ordering != FillOrdering::Amd;
        let pos = self.coords.as_ref().filter(|_| ordered).map(|make| {
            let all = make();
            keep.iter().map(|&j| all[j as usize]).collect::<Vec<_>>()
        });
        let symbolic =
            std::sync::Arc::new(self.symbolic_factor(&sub, pos.as_deref().map(|c| (c, 0)))?);
        Ok(Core {
            keep,
            in_keep,
            sub,
            map,
            symbolic,
            uses,
        })
    }

    /// The core of `m` ([`Core`]; `m` the operator or its first unknowns, as the mask's first
    /// `m.n()` entries say), analysed again if its coupled unknowns left it or it is too large
    /// for them; `None` without a mask, with `reduce` off, or where the core would keep more
    /// than [`CORE_MAX_FRACTION`] of the unknowns.
    ///
    /// `spare`: the values of the factor being replaced, kept as storage for the next; a core
    /// made again frees them before its analysis (held through it they were a second factor at
    /// the peak of a long run: 48 MB of the Rondon column's projection at 600 x 192).
    fn core_of(&mut self, m: Leading, spare: &mut Option<Vec<f64>>) -> Result<Option<&Core>> {
        let n = m.n();
        let Some(mask) = self
            .reducible
            .as_ref()
            .filter(|mask| self.params.reduce && mask.len() >= n)
            .map(|mask| mask[..n].to_vec())
        else {
            return Ok(None);
        };
        let mask = &mask[..];
        if let Some(i) = self.resumed_cores.iter().position(|c| c.n == n) {
            let r = self.resumed_cores.swap_remove(i);
            let mut in_keep = vec![false; n];
            for [first, count] in r.runs {
                for j in first..first + count {
                    if let Some(k) = in_keep.get_mut(j as usize) {
                        *k = true;
                    }
                }
            }
            *spare = None;
            let core = self.make_core(m, in_keep, r.uses)?;
            self.cores.retain(|c| c.in_keep.len() != n);
            self.cores.push(core);
        }
        let mut need = coupled_unknowns(m, mask);
        let limit = (CORE_MAX_FRACTION * n as f64) as usize;
        if need.iter().filter(|&&c| c).count() > limit {
            self.cores.retain(|c| c.in_keep.len() != n);
            return Ok(None);
        }
        let at = self.cores.iter().position(|c| c.in_keep.len() == n);
        if let Some(p) = at.filter(|_| std::mem::take(&mut self.fresh_core)) {
            return Ok(Some(&self.cores[p]));
        }
        if let Some(p) = at {
            let c = &mut self.cores[p];
            if (0..n).all(|j| !need[j] || c.in_keep[j]) {
                c.uses += 1;
                if c.uses % CORE_SHRINK_EVERY != 0 {
                    return Ok(Some(&self.cores[p]));
                }
                // (of the reducible unknowns: the others are always kept)
                let mut grown = need.clone();
                grow(m, mask, &mut grown, CORE_HALO);
                let count = |set: &[bool]| (0..n).filter(|&j| set[j] && mask[j]).count();
                if count(&grown) as f64 >= CORE_SHRINK * count(&c.in_keep) as f64 {
                    return Ok(Some(&self.cores[p]));
                }
            }
        }
        grow(m, mask, &mut need, CORE_HALO);
        let wanted = need.iter().filter(|&&c| c).count();
        if let Some(p) = at {
            self.cores.swap_remove(p);
        }
        if wanted > limit {
            return Ok(None);
        }
        *spare = None;
        let core = self.make_core(m, need, 0)?;
        self.stats.core_rebuilds += 1;
        self.cores.push(core);
        Ok(self.cores.last())
    }

    /// Factorise `m` through the core that [`Self::core_of`] made for it (called first): the
    /// block factor (unknowns `0..m.n()`) and its counted work; `None` without a core. `old`:
    /// the values of the factor it replaces, reused as storage (as is storage another solver
    /// lent, [`Self::lend_storage`]) when they hold the new values.
    fn core_factor(
        &mut self,
        m: Leading,
        old: Option<Vec<f64>>,
    ) -> Result<Option<(BlockFactor, f64)>> {
        let name = self.name;
        let n = m.n();
        let Some(core) = self.cores.iter_mut().find(|c| c.in_keep.len() == n) else {
            return Ok(None);
        };
        // (the kept unknowns ascending: the sub-block's diagonal is where its row is its column)
        for p in 0..core.keep.len() {
            let j = core.keep[p] as usize;
            for k in core.sub.col_range(p) {
                let on_diagonal = core.sub.row_idx[k] as usize == p;
                core.sub.values[k] = m.value(on_diagonal, j, core.map[k] as usize);
            }
        }
        let len = core.symbolic.len_val();
        // the old values of another length are freed before the new are allocated: kept to the
        // end of the factorisation, they held two factors at once at every rebuild of a core
        // (the peak of a long run beyond its first steps': on the Rondon loose column at 300 x 96
        // the projection's 15 MB factor twice, 119 MB after 100 steps against 92 after 5)
        let mut values = factor_storage([old, self.lent.take()], len);
        llt_numeric(name, &core.symbolic, &mut values, &core.sub)?;
        let mut outside = Vec::with_capacity(n - core.keep.len());
        outside.extend(
            (0..n)
                .filter(|&j| !core.in_keep[j])
                .map(|j| 1.0 / m.diagonal(j)),
        );
        let work = factor_work(&core.symbolic);
        self.stats.core_factorisations += 1;
        self.stats.core_kept += core.keep.len() as u64;
        self.stats.core_unknowns += n as u64;
        Ok(Some((
            BlockFactor {
                start: 0,
                n,
                sub: None,
                symbolic: std::sync::Arc::clone(&core.symbolic),
                values,
                core: Some(CoreMap {
                    keep: std::sync::Arc::clone(&core.keep),
                    outside,
                }),
            },
            work,
        )))
    }

    /// Split the unknowns into contiguous diagonal blocks for the `block_cholesky` preconditioner
    /// (e.g. the x- and y-velocity unknowns).
    pub fn set_blocks(&mut self, blocks: Vec<(usize, usize)>) {
        self.blocks = blocks;
        self.symbolic = None;
        self.stale = true;
    }

    /// The near-null space and the nodes of the unknowns (a function that makes them), for the
    /// `amg` preconditioner.
    pub fn set_near_null(&mut self, near_null: impl Fn() -> NearNull + Send + Sync + 'static) {
        self.near_null = Some(Box::new(near_null));
        self.stale = true;
    }

    /// Whether this solver's next solve makes a new Cholesky factor before it uses one (its
    /// factor is stale, or it factorises at every solve, or it has none yet), with a factor
    /// (not the multigrid) as its preconditioner, or `auto` still to choose (storage lent to it
    /// and not taken by its first factorisation is freed there: [`Self::factorise`]).
    fn factorises_next(&self) -> bool {
        matches!(
            self.precond(),
            Precond::Cholesky | Precond::Direct | Precond::BlockCholesky | Precond::Auto
        ) && (self.stale
            || self.precond() == Precond::Direct
            || matches!(self.precond, PrecondState::None)
            || self.factor_made_each_solve())
    }

    /// A reusable factor made at every solve all the same (`reuse_factor = false`).
    fn factor_made_each_solve(&self) -> bool {
        !self.params.reuse_factor
            && matches!(self.precond(), Precond::Cholesky | Precond::BlockCholesky)
    }

    /// Lend the values of this solver's factor to `to` as storage for its next factorisation,
    /// where this factor is made again before it is next used and `to` makes one at its next
    /// solve ([`Self::factorises_next`] of both); otherwise nothing. For two systems solved in
    /// turn, each factorised at nearly every solve (the two-phase momentum and projection), one
    /// buffer then holds each factor in turn: the larger factor's storage instead of both
    /// (glibc keeps freed heap blocks below its moving mmap threshold resident, so freeing a
    /// factor after its solve did not lower the peak; a buffer passed on is not freed). The
    /// lent values are this solver's factor's: it must not solve with them (it does not: it
    /// factorises first).
    pub fn lend_storage(&mut self, to: &mut SpdSolver) {
        if !(self.factorises_next() && to.factorises_next()) {
            return;
        }
        let PrecondState::Chol(f) = &mut self.precond else {
            return;
        };
        let [block] = f.blocks.as_mut_slice() else {
            return;
        };
        let v = std::mem::take(&mut block.values);
        // (of two buffers the larger is kept: the other is freed now)
        if to.lent.as_ref().is_none_or(|w| w.capacity() < v.capacity()) {
            to.lent = Some(v);
        }
    }

    /// Number of stored values of the Cholesky factor(s), or of the multigrid hierarchy (0
    /// before the first factorisation).
    pub fn factor_nnz(&self) -> usize {
        match &self.precond {
            PrecondState::Chol(f) => f.nnz(),
            PrecondState::Amg(m) => m.stored(),
            _ => 0,
        }
    }

    /// The multigrid hierarchy's depth and operator complexity (with `amg`, after a solve).
    pub fn amg_shape(&self) -> Option<(usize, f64)> {
        match &self.precond {
            PrecondState::Amg(m) => Some((m.depth(), m.complexity())),
            _ => None,
        }
    }

    /// With `auto`: the preconditioner chosen so far (none before the first solve; `cholesky`
    /// after a switch from the multigrid), for a checkpoint.
    pub fn auto_choice(&self) -> Option<Precond> {
        self.auto_choice
    }

    /// With `auto`: go on with the choice of an earlier segment of the run (a restart) instead
    /// of deciding again, so that a system switched to the factor after a failed multigrid solve
    /// does not fail once more; ignored for another preconditioner or choice.
    pub fn resume_auto_choice(&mut self, choice: Option<Precond>) {
        if self.params.precond == Precond::Auto
            && matches!(choice, Some(Precond::Cholesky | Precond::Amg))
        {
            self.auto_choice = choice;
            self.symbolic = None;
            self.stale = true;
        }
    }

    /// The iterations of the last fresh eliminated solve ([`Elimination`]), for a checkpoint.
    pub fn elim_iters(&self) -> Option<u32> {
        self.elim_iters
    }

    /// Go on with the iterations an earlier segment of the run measured (a restart), so that
    /// the choice of the elimination is the one the uninterrupted run makes.
    pub fn resume_elim_iters(&mut self, iters: Option<u32>) {
        self.elim_iters = iters;
    }

    /// Ask for a fresh preconditioner at the next solve (e.g. after dt changed a lot).
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    fn par() -> Par {
        faer::get_global_parallelism()
    }

    /// `auto`'s choice at the first factorisation: `cholesky` if the factor it would make fits
    /// in `factor_limit_mb`, else `amg`. The factor that decides is the core's where the
    /// operator has one ([`Core`]; with the fluid eliminated, the core of the grains' Schur
    /// complement, and the split path then takes the whole factor only within the limit), else
    /// the whole operator's: on the Rondon dense column at 300 x 96 the whole momentum factor
    /// is above the limit and its core well below it. A core grows as the grains spread; the
    /// choice is made once.
    fn choose_auto(&mut self, a: &SpdMatrix, eliminated: bool) -> Result<()> {
        // (a core analysed here to size the factor counts as a rebuild only if it is used)
        let rebuilds = self.stats.core_rebuilds;
        // (with the elimination, its factor decides: the split path makes the whole one only
        // within the limit, also where the fluid's coupling is strong, g >= 1)
        let split = self.split.filter(|_| eliminated);
        let coupling = split.map(|k| (k, split_coupling(a, k)));
        let core_len = match (self.reducible.is_some(), coupling) {
            // (an operator not split as declared is factorised whole)
            (false, None) | (_, Some((_, None))) => None,
            (true, None) => self
                .core_of(Leading::whole(a), &mut None)?
                .map(|c| c.symbolic.len_val()),
            (true, Some((_, Some((c, d, _))))) => {
                let shift = schur_shift(&c, &d);
                self.core_of(Leading::schur(a, &shift), &mut None)?
                    .map(|c| c.symbolic.len_val())
            }
            // (no core: the Schur complement has the first half's pattern; its analysis is
            // kept for the split path's first factorisation)
            (false, Some((k, Some(_)))) => {
                let (m, _) = principal_block(a, 0, k);
                let sym = std::sync::Arc::new(self.symbolic_factor(&m, None)?);
                let len = sym.len_val();
                self.split_cache.schur = Some(sym);
                Some(len)
            }
        };
        let (len, sym) = match core_len {
            Some(len) => (len, None),
            None => {
                let sym = self.symbolic_factor(a, None)?;
                (sym.len_val(), Some(sym))
            }
        };
        if len as f64 * 8.0 / 1e6 <= self.params.factor_limit_mb {
            self.auto_choice = Some(Precond::Cholesky);
            self.symbolic = sym.map(std::sync::Arc::new);
            self.fresh_core = core_len.is_some();
        } else {
            self.auto_choice = Some(Precond::Amg);
            self.cores.clear();
            self.split_cache.schur = None;
            self.stats.core_rebuilds = rebuilds;
        }
        Ok(())
    }

    /// The factor's size in the statistics ([`SolverStats::factor_mb_max`]).
    /// Record the symbolic analyses made since the last call ([`SolverStats::analyses`]).
    fn take_analyses(&mut self) {
        let (count, taken) = self.analysed.take();
        self.stats.analyses += count;
        self.stats.nested_analyses += taken;
    }

    /// Record the analyses made and the size of the factor held ([`SolverStats`]).
    fn note_factor(&mut self) {
        self.take_analyses();
        if let PrecondState::Chol(f) = &self.precond {
            let mb = f.nnz() as f64 * 8.0 / 1e6;
            self.stats.factor_mb_max = self.stats.factor_mb_max.max(mb);
        }
    }

    fn factorise(&mut self, a: &SpdMatrix) -> Result<()> {
        let out = self.factorise_with(a);
        // (storage lent for this factorisation and not taken, by a multigrid or a failure)
        self.lent = None;
        // (also on a failure: the analyses it made are counted)
        self.take_analyses();
        // (a core made by `auto` serves the factorisation it was made for, and no later one)
        self.fresh_core = false;
        out
    }

    fn factorise_with(&mut self, a: &SpdMatrix) -> Result<()> {
        let eliminated = self.params.elimination != Elimination::Off && self.split.is_some();
        if self.params.precond == Precond::Auto && self.auto_choice.is_none() {
            self.choose_auto(a, eliminated)?;
        }
        // one factor of the whole operator: through its core where it has one ([`Core`])
        let whole_factor = match self.precond() {
            Precond::Cholesky | Precond::Direct => true,
            Precond::BlockCholesky => self.blocks.is_empty(),
            _ => false,
        } && !eliminated;
        if whole_factor && self.reducible.is_some() {
            // the old factor is out while its successor is made (and back for the whole
            // operator's factorisation, which reuses its analysis); its values are kept apart,
            // as storage for the new ones, which a rebuilt core frees first (a core's factor
            // keeps only them; a whole factor its analysis too, for the whole path)
            let old = std::mem::replace(&mut self.precond, PrecondState::None);
            let (mut spare, old) = match old {
                PrecondState::Chol(f)
                    if f.elim.is_none() && f.blocks.len() == 1 && f.blocks[0].core.is_some() =>
                {
                    (f.blocks.into_iter().next().map(|b| b.values), None)
                }
                PrecondState::Chol(mut f) if f.elim.is_none() && f.blocks.len() == 1 => {
                    let values = std::mem::take(&mut f.blocks[0].values);
                    (Some(values), Some(PrecondState::Chol(f)))
                }
                other => (None, Some(other)),
            };
            let mut storage = None;
            if self.core_of(Leading::whole(a), &mut spare)?.is_none() {
                if let Some(mut old) = old {
                    // (no core made: `spare` holds the whole factor's values still)
                    if let (PrecondState::Chol(f), Some(values)) = (&mut old, spare.take()) {
                        f.blocks[0].values = values;
                    }
                    self.precond = old;
                }
            } else {
                storage = spare.or(match old {
                    Some(PrecondState::Chol(f)) => f.blocks.into_iter().next().map(|b| b.values),
                    _ => None,
                });
            }
            if let Some((block, work)) = self.core_factor(Leading::whole(a), storage)? {
                self.factor_w = work;
                self.iter_w = iteration_work(a, block.values.len());
                self.precond = PrecondState::Chol(CholFactor {
                    n: a.n(),
                    blocks: vec![block],
                    elim: None,
                });
                self.stale = false;
                return Ok(());
            }
        }
        match self.precond() {
            Precond::Auto => unreachable!("auto is resolved above"),
            Precond::Cholesky | Precond::Direct
                if self.params.elimination != Elimination::Off && self.split.is_some() =>
            {
                let split = self.split.expect("matched");
                self.factorise_split(a, split)?;
            }
            Precond::Cholesky | Precond::Direct | Precond::BlockCholesky => {
                let ranges: Vec<(usize, usize)> =
                    if self.precond() == Precond::BlockCholesky && !self.blocks.is_empty() {
                        self.blocks.clone()
                    } else {
                        vec![(0, a.n())]
                    };
                let old = match std::mem::replace(&mut self.precond, PrecondState::None) {
                    PrecondState::Chol(f)
                        if f.blocks.len() == ranges.len()
                            && f.elim.is_none()
                            && f.blocks.iter().all(|b| b.core.is_none()) =>
                    {
                        Some(f)
                    }
                    _ => None,
                };
                let mut blocks = Vec::with_capacity(ranges.len());
                let mut old_blocks = old.map(|f| f.blocks.into_iter());
                // the positions, made once for all the blocks that need a new ordering
                let mut coords: Option<Vec<[f64; 2]>> = None;
                for &(start, end) in &ranges {
                    let prev = old_blocks.as_mut().and_then(|it| it.next());
                    let whole = start == 0 && end == a.n();
                    let (mut sub, symbolic, mut values) = match prev {
                        Some(b) => {
                            let len = b.symbolic.len_val();
                            let values = factor_storage([Some(b.values), self.lent.take()], len);
                            (b.sub, b.symbolic, values)
                        }
                        None => {
                            let sub = (!whole).then(|| principal_block(a, start, end));
                            let sym = match self.symbolic.take().filter(|_| whole) {
                                Some(sym) => sym,
                                None => {
                                    if let Some(make) = self
                                        .coords
                                        .as_ref()
                                        .filter(|_| self.params.ordering != FillOrdering::Amd)
                                    {
                                        coords.get_or_insert_with(|| make());
                                    }
                                    std::sync::Arc::new(self.symbolic_factor(
                                        sub.as_ref().map_or(a, |s| &s.0),
                                        coords.as_deref().map(|c| (c, start)),
                                    )?)
                                }
                            };
                            let len = sym.len_val();
                            (sub, sym, factor_storage([None, self.lent.take()], len))
                        }
                    };
                    if let Some((m, map)) = &mut sub {
                        for (k, &s) in map.iter().enumerate() {
                            m.values[k] = a.values[s as usize];
                        }
                    }
                    let block = sub.as_ref().map_or(a, |s| &s.0);
                    llt_numeric(self.name, &symbolic, &mut values, block)?;
                    blocks.push(BlockFactor {
                        start,
                        n: end - start,
                        sub,
                        symbolic,
                        values,
                        core: None,
                    });
                }
                self.factor_w = blocks.iter().map(|b| factor_work(&b.symbolic)).sum();
                self.iter_w =
                    iteration_work(a, blocks.iter().map(|b| b.values.len()).sum::<usize>());
                self.precond = PrecondState::Chol(CholFactor {
                    n: a.n(),
                    blocks,
                    elim: None,
                });
            }
            Precond::Ic0 => self.precond = PrecondState::Ic0(Ic0::new(a)?),
            Precond::Amg => {
                // the old hierarchy is dropped before the new one is built
                self.precond = PrecondState::None;
                // the operator's own storage, read as rows through a transposed index: no copy
                // of its values
                if !self.upper_rows.as_ref().is_some_and(|t| t.fits(a)) {
                    self.upper_rows = Some(UpperRows::new(a));
                }
                let view = self.upper_rows.as_ref().expect("made above").view(a);
                let near_null = self
                    .near_null
                    .as_ref()
                    .map_or_else(NearNull::default, |f| f());
                let m = match Amg::new(&view, &near_null, &self.params.amg) {
                    Ok(m) => m,
                    Err(_) if self.auto_choice == Some(Precond::Amg) => {
                        // `auto`: the factor instead, from now on (the multigrid's index too
                        // goes: 4 bytes a column and 8 an entry beside the factor)
                        drop(near_null);
                        self.upper_rows = None;
                        self.auto_choice = Some(Precond::Cholesky);
                        self.stats.precond_switches += 1;
                        return self.factorise(a);
                    }
                    Err(Error::Solve { message, .. }) => {
                        return Err(Error::Solve {
                            system: self.name,
                            message: format!("multigrid set-up: {message}"),
                        });
                    }
                    Err(e) => return Err(e),
                };
                self.factor_w = m.setup_work() / AMG_SETUP_SPEED_RATIO;
                self.iter_w = m.cycle_work() + (a.nnz_full() + 5 * a.n()) as f64;
                self.precond = PrecondState::Amg(m);
            }
            Precond::Jacobi => {
                let d = a.diagonal();
                if d.iter().any(|&x| x <= 0.0) {
                    return Err(Error::Solve {
                        system: self.name,
                        message: "non-positive diagonal".into(),
                    });
                }
                self.precond = PrecondState::Jacobi(Jacobi {
                    inv_diag: d.iter().map(|x| 1.0 / x).collect(),
                });
            }
        }
        self.stale = false;
        Ok(())
    }

    fn cg(
        &self,
        a: &SpdMatrix,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iters: usize,
    ) -> std::result::Result<usize, CgError<f64>> {
        let n = a.n();
        let par = Self::par();
        let params = CgParams {
            initial_guess: InitialGuessStatus::MaybeNonZero,
            abs_tolerance: 0.0,
            rel_tolerance: tol,
            max_iters,
            ..Default::default()
        };
        let am = Upper(a);
        let bm = MatRef::from_column_major_slice(b, n, 1);
        let xm = MatMut::from_column_major_slice_mut(x, n, 1);
        macro_rules! run {
            ($p:expr) => {{
                let req = conjugate_gradient_scratch($p, am, 1, par);
                let mut buf = MemBuffer::new(req);
                conjugate_gradient(xm, $p, am, bm, params, |_| {}, par, MemStack::new(&mut buf))
                    .map(|info| info.iter_count)
            }};
        }
        match &self.precond {
            PrecondState::Chol(f) => run!(f),
            PrecondState::Ic0(f) => run!(f),
            PrecondState::Jacobi(f) => run!(f),
            PrecondState::Amg(m) => {
                let view = self
                    .upper_rows
                    .as_ref()
                    .filter(|t| t.fits(a))
                    .expect("the rows made at the set-up")
                    .view(a);
                crate::amg::pcg(view, m, b, x, tol, max_iters).map_err(|e| match e {
                    crate::amg::PcgFailure::NoConvergence => CgError::NoConvergence {
                        abs_residual: f64::NAN,
                        rel_residual: f64::NAN,
                    },
                    crate::amg::PcgFailure::Breakdown("operator") => {
                        CgError::NonPositiveDefiniteOperator
                    }
                    crate::amg::PcgFailure::Breakdown(_) => {
                        CgError::NonPositiveDefinitePreconditioner
                    }
                })
            }
            PrecondState::None => unreachable!("preconditioner built before CG"),
        }
    }

    /// True relative residual ||b - A x|| / ||b|| (0 for b = 0 and x = 0).
    pub fn true_residual(a: &SpdMatrix, b: &[f64], x: &[f64]) -> f64 {
        let mut r = vec![0.0; a.n()];
        a.apply(x, &mut r);
        let mut rr = 0.0;
        let mut bb = 0.0;
        for i in 0..a.n() {
            let d = b[i] - r[i];
            rr += d * d;
            bb += b[i] * b[i];
        }
        if bb == 0.0 {
            rr.sqrt()
        } else {
            (rr / bb).sqrt()
        }
    }

    /// Componentwise backward error (Oettli & Prager 1964) `max_i |b - A x|_i / (|A| |x| + |b|)_i`:
    /// the smallest relative change of the entries of A and b of which x is the exact solution.
    /// A backward-stable solve reaches a small multiple of the unit round-off, whatever the
    /// scaling of the rows; the relative residual of a badly scaled system cannot.
    pub fn backward_error(a: &SpdMatrix, b: &[f64], x: &[f64]) -> f64 {
        let n = a.n();
        let mut r = vec![0.0; n];
        a.apply(x, &mut r);
        let mut s: Vec<f64> = b.iter().map(|v| v.abs()).collect();
        a.add_abs_apply(x, &mut s);
        let mut w: f64 = 0.0;
        for i in 0..n {
            let d = (b[i] - r[i]).abs();
            if d > 0.0 {
                w = w.max(if s[i] > 0.0 { d / s[i] } else { f64::INFINITY });
            }
        }
        w
    }

    /// Solve `A x = b` to the solver's `rel_tol`; `x` holds the initial guess (e.g. the
    /// previous step's solution).
    pub fn solve(&mut self, a: &SpdMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo> {
        self.solve_to(a, b, x, self.params.rel_tol)
    }

    /// [`Self::solve`] to the true relative residual `tol` instead of `rel_tol` (an inexact
    /// Picard pass; the solver's choices, such as the elimination, stay those of `rel_tol`).
    pub fn solve_to(
        &mut self,
        a: &SpdMatrix,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
    ) -> Result<SolveInfo> {
        assert_eq!(b.len(), a.n());
        assert_eq!(x.len(), a.n());
        let mut info = SolveInfo::default();
        if b.iter().all(|&v| v == 0.0) {
            x.iter_mut().for_each(|v| *v = 0.0);
            self.note_factor();
            self.stats.add(&info);
            return Ok(info);
        }
        // a right-hand side near the end of the exponent range (the pressure increment of a flow
        // that has all but stopped changing: 1e-150 and falling) makes CG's inner products
        // underflow to 0, which faer reports as a non-positive operator; the system is solved
        // scaled by a power of two, which is exact (measured on the Navier-slip channel,
        // validation/wall_friction: step 57 failed at t = 17.8 before)
        let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if bmax.is_finite() && !(1e-100..=1e100).contains(&bmax) {
            let e = (bmax.log2().floor() as i32).clamp(-1000, 1000);
            let s = 2f64.powi(-e);
            let bs: Vec<f64> = b.iter().map(|v| v * s).collect();
            x.iter_mut().for_each(|v| *v *= s);
            let out = self.solve_to(a, &bs, x, tol);
            x.iter_mut().for_each(|v| *v /= s);
            return out;
        }
        if !x.iter().all(|v| v.is_finite()) {
            x.iter_mut().for_each(|v| *v = 0.0);
        }
        let mut refreshed = false;
        if self.stale
            || self.precond() == Precond::Direct
            || matches!(self.precond, PrecondState::None)
            || self.factor_made_each_solve()
        {
            let t0 = Instant::now();
            self.factorise(a)?;
            info.factor_seconds += t0.elapsed().as_secs_f64();
            info.factorised = true;
            refreshed = true;
        }
        let x0: Vec<f64> = x.to_vec();
        let mut refactor_in_loop = 0.0;
        // iterations spent by a multigrid that `auto` then replaced by the factor
        let mut before_switch = 0;
        let t0 = Instant::now();
        loop {
            // a reused factor gets at most `refactor_iters` iterations: past that, refactorising
            // and solving again is cheaper than iterating on (measured: a stale factor at a
            // moving pile surface can need 800 iterations, each one a pair of triangular solves)
            let reused = !refreshed && self.precond().reusable();
            let cap = if reused && self.precond() == Precond::Amg {
                // a reused hierarchy may take the iterations of a set-up and a fresh solve
                let even = if self.params.cost_cutoff && self.iter_w > 0.0 {
                    ((self.factor_w + self.fresh_w) / self.iter_w).ceil() as usize
                } else {
                    usize::MAX
                };
                even.max(4).min(self.params.max_iters)
            } else if reused {
                // iterations that cost as much as a factorisation (at least 4)
                let even = if self.params.cost_cutoff && self.iter_w > 0.0 {
                    (self.factor_w / self.iter_w).ceil() as usize
                } else {
                    usize::MAX
                };
                even.max(4)
                    .min(self.params.refactor_iters)
                    .min(self.params.max_iters)
            } else {
                self.params.max_iters
            };
            let budget = cap.saturating_sub(info.iterations - before_switch).max(1);
            let res = self.cg(a, b, x, 0.5 * tol, budget);
            let (iters, failed) = match res {
                Ok(k) => (k, false),
                Err(CgError::NoConvergence { .. }) => (budget, true),
                Err(e) => {
                    return Err(Error::Solve {
                        system: self.name,
                        message: format!("{e:?}"),
                    });
                }
            };
            info.iterations += iters;
            info.rel_residual = Self::true_residual(a, b, x);
            let finite = x.iter().all(|v| v.is_finite());
            if info.rel_residual <= tol && finite {
                break;
            }
            if finite && info.rel_residual.is_finite() {
                // the relative residual of a badly scaled system stalls above the tolerance
                // while x is already exact to round-off: restarting CG cannot improve it
                let w = Self::backward_error(a, b, x);
                if w <= BACKWARD_ERROR_FLOOR {
                    info.roundoff = true;
                    info.backward_error = w;
                    break;
                }
            }
            let out_of_budget = failed || info.iterations - before_switch >= cap;
            if out_of_budget || !x.iter().all(|v| v.is_finite()) {
                if refreshed && self.auto_choice == Some(Precond::Amg) {
                    // `auto`: a fresh hierarchy failed; the factor from now on
                    self.auto_choice = Some(Precond::Cholesky);
                    self.stats.precond_switches += 1;
                    self.precond = PrecondState::None;
                    self.upper_rows = None;
                    let tf = Instant::now();
                    self.factorise(a)?;
                    let f = tf.elapsed().as_secs_f64();
                    info.factor_seconds += f;
                    refactor_in_loop += f;
                    before_switch = info.iterations;
                    x.copy_from_slice(&x0);
                    continue;
                }
                if refreshed {
                    info.solve_seconds += t0.elapsed().as_secs_f64() - refactor_in_loop;
                    self.note_factor();
                    self.stats.add(&info);
                    return Err(Error::Solve {
                        system: self.name,
                        message: format!(
                            "no convergence: true relative residual {:.3e} > {:.1e} after {} iterations (backward error {:.2e})",
                            info.rel_residual,
                            tol,
                            info.iterations,
                            Self::backward_error(a, b, x)
                        ),
                    });
                }
                // the reused preconditioner went stale: refresh it and start over
                let tf = Instant::now();
                self.factorise(a)?;
                let f = tf.elapsed().as_secs_f64();
                info.factor_seconds += f;
                refactor_in_loop += f;
                info.factorised = true;
                refreshed = true;
                if !x.iter().all(|v| v.is_finite()) {
                    x.copy_from_slice(&x0);
                }
                continue;
            }
            // CG's recursive residual converged but the true one did not: restart from x
        }
        info.solve_seconds += t0.elapsed().as_secs_f64() - refactor_in_loop;
        info.multigrid = self.precond() == Precond::Amg;
        // what a fresh eliminated factor took, for the next choice of the elimination
        let eliminated = matches!(&self.precond, PrecondState::Chol(f) if f.elim.is_some());
        if eliminated
            && info.factorised
            && refactor_in_loop == 0.0
            && before_switch == 0
            && tol >= self.params.rel_tol
        {
            self.elim_iters = Some(info.iterations as u32);
        }
        // the work of this solve's iterations (with the preconditioner that converged)
        let solve_w = (info.iterations - before_switch) as f64 * self.iter_w;
        if self.precond().reusable() {
            self.solves_done += 1;
            // amortised refresh: the cost per solve since the last factorisation, (F + S) / n, is
            // smallest when the factor is refreshed as soon as one solve costs more than that mean
            if info.factorised {
                if refactor_in_loop > 0.0 && before_switch == 0 {
                    // the reused factor was cut off: the operator drifts fast, so factorise
                    // directly for a while (16, 32, 64, ... solves while reuse keeps failing)
                    self.direct_span = (2 * self.direct_span).clamp(16, 256);
                    self.direct_until = self.solves_done + self.direct_span;
                }
                self.cycle = (self.factor_w + solve_w, 1);
                // (a fresh solve's work at the solver's own tolerance: a looser one, an inexact
                // Picard pass's, would shrink a reused hierarchy's cap for the exact solves)
                if (refactor_in_loop == 0.0 || before_switch > 0) && tol >= self.params.rel_tol {
                    self.fresh_w = solve_w;
                }
                self.stale = self.solves_done < self.direct_until;
            } else {
                // a reuse that worked: the doubling starts again at 16
                self.direct_span = 0;
                let (cost, n) = self.cycle;
                let mean = cost / n as f64;
                self.cycle = (cost + solve_w, n + 1);
                if solve_w > mean {
                    self.stale = true;
                    if n == 1 {
                        // the first reuse already cost more than a factorisation and a solve
                        self.direct_span = 16;
                        self.direct_until = self.solves_done + 16;
                    }
                }
            }
            // (a multigrid solve is judged by its cost alone: it takes its iterations even fresh)
            if info.iterations > self.params.refactor_iters && self.precond() != Precond::Amg {
                self.stale = true;
            }
        }
        self.note_factor();
        self.stats.add(&info);
        Ok(info)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 5-point variable-coefficient Poisson operator with a Dirichlet boundary, contrast `c`.
    fn poisson(n: usize, contrast: f64) -> SpdMatrix {
        let id = |i: usize, j: usize| j * n + i;
        let k = |i: usize, j: usize| {
            if (i < n / 2) ^ (j < n / 3) {
                contrast
            } else {
                1.0
            }
        };
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let c = id(i, j);
                let mut diag = 0.0;
                for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    let kc = k(i, j);
                    if ii < 0 || jj < 0 || ii >= n as i64 || jj >= n as i64 {
                        diag += 2.0 * kc;
                        continue;
                    }
                    let (ii, jj) = (ii as usize, jj as usize);
                    let kf = 2.0 / (1.0 / kc + 1.0 / k(ii, jj));
                    diag += kf;
                    pairs.push((c, id(ii, jj)));
                    vals.push(-kf);
                }
                pairs.push((c, c));
                vals.push(diag);
            }
        }
        let a = SpdMatrix::from_triplets(n * n, &pairs, &vals);
        a
    }

    /// A 5-point operator on an `nx x ny` grid with `comps` unknowns per cell coupled by the
    /// SPD block `[[2, 1], [1, 2]]` (the two-field projection's structure for `comps = 2`),
    /// and the unknowns' positions.
    fn grid_operator(nx: usize, ny: usize, comps: usize) -> (SpdMatrix, Vec<[f64; 2]>) {
        let id = |i: usize, j: usize, c: usize| comps * (j * nx + i) + c;
        let block = |a: usize, b: usize| if a == b { 2.0 } else { 1.0 };
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let mut nb = vec![(i, j)];
                if i > 0 {
                    nb.push((i - 1, j));
                }
                if i + 1 < nx {
                    nb.push((i + 1, j));
                }
                if j > 0 {
                    nb.push((i, j - 1));
                }
                if j + 1 < ny {
                    nb.push((i, j + 1));
                }
                for &(ii, jj) in &nb {
                    let w = if (ii, jj) == (i, j) { 4.0 + 1e-3 } else { -1.0 };
                    for a in 0..comps {
                        for b in 0..comps {
                            pairs.push((id(i, j, a), id(ii, jj, b)));
                            vals.push(w * block(a, b));
                        }
                    }
                }
            }
        }
        let m = SpdMatrix::from_triplets(comps * nx * ny, &pairs, &vals);
        let pos = (0..comps * nx * ny)
            .map(|k| [((k / comps) % nx) as f64, ((k / comps) / nx) as f64])
            .collect();
        (m, pos)
    }

    /// `ordering = "auto"` takes nested dissection where the cost model makes it clearly
    /// cheaper (the 200 x 200 Laplacian: 0.80 of AMD's modelled cost, and 1.25x faster measured,
    /// `factorisation_time_against_its_counts`), AMD where it does not (two unknowns per cell on
    /// 150 x 48: 1.15), AMD where only AMD's factor fits `auto`'s limit, and the orderings asked
    /// for; the summary's counts record what was taken.
    #[test]
    fn auto_ordering_takes_the_cheaper_analysis_within_the_limit() {
        let analyse = |a: &SpdMatrix, pos: &[[f64; 2]], params: SolverParams| {
            let mut solver = SpdSolver::new("ordering", params);
            let p = pos.to_vec();
            solver.set_coordinates(move || p.clone());
            let sym = solver.symbolic_factor(a, None).unwrap();
            solver.note_factor();
            (sym, solver.stats)
        };
        let with = |ordering, precond, factor_limit_mb| SolverParams {
            ordering,
            precond,
            factor_limit_mb,
            ..Default::default()
        };
        let (a, pos) = grid_operator(200, 200, 1);
        let (nd, st) = analyse(
            &a,
            &pos,
            with(FillOrdering::NestedDissection, Precond::Cholesky, 64.0),
        );
        assert_eq!((st.analyses, st.nested_analyses), (1, 1));
        let (amd, st) = analyse(&a, &pos, with(FillOrdering::Amd, Precond::Cholesky, 64.0));
        assert_eq!((st.analyses, st.nested_analyses), (1, 0));
        assert!(ordering_cost(&nd) < ORDERING_TIE * ordering_cost(&amd));
        let (auto, st) = analyse(&a, &pos, with(FillOrdering::Auto, Precond::Cholesky, 64.0));
        assert_eq!((st.analyses, st.nested_analyses), (1, 1));
        assert_eq!(auto.len_val(), nd.len_val());
        // a limit between the two factors' sizes: `auto`'s preconditioner keeps AMD's factor
        let mb = |x: &SymbolicCholesky<u32>| x.len_val() as f64 * 8.0 / 1e6;
        assert!(mb(&amd) < mb(&nd));
        let limit = 0.5 * (mb(&amd) + mb(&nd));
        let (_, st) = analyse(&a, &pos, with(FillOrdering::Auto, Precond::Auto, limit));
        assert_eq!((st.analyses, st.nested_analyses), (1, 0));
        // (with `cholesky` no limit applies, and where neither fits, the cheaper)
        let (_, st) = analyse(&a, &pos, with(FillOrdering::Auto, Precond::Cholesky, limit));
        assert_eq!(st.nested_analyses, 1);
        let below = 0.5 * mb(&amd);
        let (_, st) = analyse(&a, &pos, with(FillOrdering::Auto, Precond::Auto, below));
        assert_eq!(st.nested_analyses, 1);
        // two unknowns per cell on a small grid: AMD is the cheaper
        let (b, pos) = grid_operator(150, 48, 2);
        let (_, st) = analyse(&b, &pos, with(FillOrdering::Auto, Precond::Cholesky, 64.0));
        assert_eq!((st.analyses, st.nested_analyses), (1, 0));
        // without the unknowns' positions, AMD
        let mut solver = SpdSolver::new(
            "ordering",
            with(FillOrdering::NestedDissection, Precond::Cholesky, 64.0),
        );
        solver.symbolic_factor(&a, None).unwrap();
        solver.note_factor();
        assert_eq!(
            (solver.stats.analyses, solver.stats.nested_analyses),
            (1, 0)
        );
    }

    /// The measurement behind [`FACTOR_RATE`] and the constants after it: the numeric
    /// factorisation's time against its counted multiply-adds, supernodes and values, and the
    /// time of one solve with the factor against its values, AMD and nested dissection on grid
    /// operators of the sizes the scenes factorise (one thread, the fastest of 15, the two
    /// orderings alternated), the least-squares fit `t = ops / R + n_s C_s + n_v C_v`, and what
    /// `auto` would take against the faster measured. Ignored (a timing, not a check): `cargo
    /// test --release --lib -- --ignored --nocapture factorisation_time_against_its_counts`.
    #[test]
    #[ignore]
    fn factorisation_time_against_its_counts() {
        // one thread, as the runs factorise (`--threads 1`)
        faer::set_global_parallelism(Par::Seq);
        struct Row {
            case: (usize, usize, usize),
            ordering: FillOrdering,
            ops: f64,
            supernodes: f64,
            values: usize,
            factor_s: f64,
            solve_s: f64,
            cost: f64,
        }
        let mut rows: Vec<Row> = Vec::new();
        for &(nx, ny, comps) in &[
            (150, 48, 2),
            (300, 96, 1),
            (300, 96, 2),
            (200, 200, 1),
            (600, 192, 1),
            (400, 128, 2),
        ] {
            let (a, pos) = grid_operator(nx, ny, comps);
            let mut pair = Vec::new();
            for ordering in [FillOrdering::Amd, FillOrdering::NestedDissection] {
                let mut solver = SpdSolver::new(
                    "calibration",
                    SolverParams {
                        ordering,
                        ..Default::default()
                    },
                );
                let p = pos.clone();
                solver.set_coordinates(move || p.clone());
                let t0 = Instant::now();
                let sym = solver.symbolic_factor(&a, None).unwrap();
                let analysis = t0.elapsed().as_secs_f64();
                println!(
                    "{:?} {:>17}: analysis {:.2} ms",
                    (nx, ny, comps),
                    ordering.name(),
                    analysis * 1e3
                );
                let values = vec![0.0; sym.len_val()];
                pair.push((ordering, sym, values));
            }
            // the two alternated, the fastest of 15 each (the machine is shared)
            let mut best = [[f64::INFINITY; 2]; 2];
            let req = pair[0]
                .1
                .solve_in_place_scratch::<f64>(1, Par::Seq)
                .or(pair[1].1.solve_in_place_scratch::<f64>(1, Par::Seq));
            let mut buf = MemBuffer::new(req);
            let b: Vec<f64> = (0..a.n()).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
            for _ in 0..15 {
                for (k, (_, sym, values)) in pair.iter_mut().enumerate() {
                    let t0 = Instant::now();
                    llt_numeric("calibration", sym, values, &a).unwrap();
                    best[k][0] = best[k][0].min(t0.elapsed().as_secs_f64());
                    let mut x = faer::Mat::<f64>::from_fn(a.n(), 1, |i, _| b[i]);
                    let llt = faer::sparse::linalg::cholesky::LltRef::new(sym, values);
                    let t0 = Instant::now();
                    llt.solve_in_place_with_conj(
                        Conj::No,
                        x.as_mut(),
                        Par::Seq,
                        MemStack::new(&mut buf),
                    );
                    best[k][1] = best[k][1].min(t0.elapsed().as_secs_f64());
                }
            }
            for (k, (ordering, sym, _)) in pair.into_iter().enumerate() {
                let SymbolicCholeskyRaw::Supernodal(sn) = sym.raw() else {
                    panic!("supernodal")
                };
                rows.push(Row {
                    case: (nx, ny, comps),
                    ordering,
                    ops: factor_work(&sym) * FACTOR_SPEED_RATIO,
                    supernodes: sn.n_supernodes() as f64,
                    values: sym.len_val(),
                    factor_s: best[k][0],
                    solve_s: best[k][1],
                    cost: ordering_cost(&sym),
                });
            }
        }
        // least squares for t = x0 ops + x1 ns + x2 values, relative errors weighted equally
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Vector3::<f64>::zeros();
        let mut solve = (0.0, 0.0);
        for r in &rows {
            let f = nalgebra::Vector3::new(r.ops, r.supernodes, r.values as f64) / r.factor_s;
            m += f * f.transpose();
            rhs += f;
            solve.0 += r.solve_s;
            solve.1 += r.values as f64;
        }
        let x = m.lu().solve(&rhs).unwrap();
        println!(
            "fit: {:.2e} multiply-adds per second, {:.2} us per supernode, {:.2} ns per value; \
             a solve {:.2} ns per value",
            1.0 / x[0],
            x[1] * 1e6,
            x[2] * 1e9,
            1e9 * solve.0 / solve.1
        );
        for r in &rows {
            let model = x[0] * r.ops + x[1] * r.supernodes + x[2] * r.values as f64;
            println!(
                "{:?} {:>17}: ops {:.3e} supernodes {:>6} values {:>8} factor {:.2} ms \
                 (fit {:+.0} %), solve {:.2} ms, modelled factor and solve {:.2} ms",
                r.case,
                r.ordering.name(),
                r.ops,
                r.supernodes,
                r.values,
                r.factor_s * 1e3,
                100.0 * (model / r.factor_s - 1.0),
                r.solve_s * 1e3,
                r.cost * 1e3
            );
        }
        for p in rows.chunks(2) {
            let chosen = usize::from(p[1].cost < p[0].cost);
            let t = |r: &Row| r.factor_s + r.solve_s;
            let faster = usize::from(t(&p[1]) < t(&p[0]));
            println!(
                "{:?}: auto takes {}, the faster measured (factor and solve) {} ({:.2} against \
                 {:.2} ms)",
                p[0].case,
                p[chosen].ordering.name(),
                p[faster].ordering.name(),
                t(&p[faster]) * 1e3,
                t(&p[1 - faster]) * 1e3
            );
        }
    }

    /// The counted work of a factorisation: a dense SPD matrix is one supernode, `n^3/3`
    /// multiply-adds; the count is the same on every call (it drives the reuse policy), and on a
    /// 2D grid it grows faster with the unknowns than an iteration's.
    #[test]
    fn factor_work_counts_the_dense_case_and_is_deterministic() {
        let n = 12;
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        for j in 0..n {
            for i in 0..n {
                pairs.push((i, j));
                vals.push(if i == j { n as f64 + 1.0 } else { 1.0 });
            }
        }
        let a = SpdMatrix::from_triplets(n, &pairs, &vals);
        let mut solver = SpdSolver::new("dense", SolverParams::default());
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        solver.solve(&a, &b, &mut x).unwrap();
        let dense = (n * n * n) as f64 / 3.0 / FACTOR_SPEED_RATIO;
        assert!(
            (solver.factor_w - dense).abs() < 1e-12 * dense,
            "{} against {dense}",
            solver.factor_w
        );
        let p = poisson(24, 1.0);
        let mut s1 = SpdSolver::new("poisson", SolverParams::default());
        let mut s2 = SpdSolver::new("poisson", SolverParams::default());
        let (b, mut x1, mut x2) = (vec![1.0; p.n()], vec![0.0; p.n()], vec![0.0; p.n()]);
        s1.solve(&p, &b, &mut x1).unwrap();
        s2.solve(&p, &b, &mut x2).unwrap();
        assert_eq!(s1.factor_w.to_bits(), s2.factor_w.to_bits());
        assert_eq!(x1, x2);
        // on a 2D grid the factorisation's work grows faster than an iteration's (about n^1.5
        // against n log n): four times the unknowns
        let q = poisson(48, 1.0);
        let mut s4 = SpdSolver::new("poisson", SolverParams::default());
        let (b, mut x4) = (vec![1.0; q.n()], vec![0.0; q.n()]);
        s4.solve(&q, &b, &mut x4).unwrap();
        let (rf, ri) = (s4.factor_w / s1.factor_w, s4.iter_w / s1.iter_w);
        eprintln!("work ratios from 24^2 to 48^2: factorisation {rf:.2}, iteration {ri:.2}");
        assert!(
            rf > 1.4 * ri && ri > 4.0,
            "work ratios from 24^2 to 48^2: factorisation {rf:.2}, iteration {ri:.2}"
        );
    }

    /// A split operator as the two-phase momentum makes it: `[[A_1 + B, -B], [-B, A_2 + B]]`
    /// with `A_1` the Poisson operator of contrast 1e6 (a stiff grain viscosity) plus a mass,
    /// `A_2 = M + nu L` (a fluid: mass over dt and a weak viscosity `nu`), `B` a drag per unknown
    /// (strong on one half of the grid, weak on the other); `coupling` adds one off-diagonal
    /// value between the halves (an operator that is not split).
    fn split_operator(m: usize, nu: f64, coupling: bool) -> SpdMatrix {
        let p = poisson(m, 1e6);
        let l = poisson(m, 1.0);
        let n = p.n();
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        let drag = |k: usize| if k < n / 2 { 1e3 } else { 1e-2 };
        for c in 0..n {
            for k in p.col_range(c) {
                let r = p.row_idx[k] as usize;
                pairs.push((r, c));
                vals.push(p.values[k] + if r == c { 1.0 + drag(c) } else { 0.0 });
            }
            for k in l.col_range(c) {
                let r = l.row_idx[k] as usize;
                pairs.push((n + r, n + c));
                vals.push(nu * l.values[k] + if r == c { 1.0 + drag(c) } else { 0.0 });
            }
            pairs.push((c, n + c));
            vals.push(-drag(c));
            pairs.push((n + c, c));
            vals.push(-drag(c));
        }
        if coupling {
            pairs.push((0, n + 1));
            vals.push(-0.1);
            pairs.push((n + 1, 0));
            vals.push(-0.1);
        }
        let a = SpdMatrix::from_triplets(2 * n, &pairs, &vals);
        a
    }

    /// The eliminated factor of a split operator ([`Elimination`]) preconditions it to the
    /// tolerance within the iterations its bound predicts and gives the whole factor's solution;
    /// `auto` eliminates where the second half's off-diagonal part is weak (`g` small), factorises
    /// whole where it is strong or where the operator is not split as declared.
    #[test]
    fn an_eliminated_factor_solves_a_split_operator() {
        let params = |e| SolverParams {
            rel_tol: 1e-10,
            elimination: e,
            ..Default::default()
        };
        let solve = |a: &SpdMatrix, e| {
            let xs: Vec<f64> = (0..a.n()).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
            let mut b = vec![0.0; a.n()];
            a.apply(&xs, &mut b);
            let mut s = SpdSolver::new("split", params(e));
            s.set_split(a.n() / 2);
            let mut x = vec![0.0; a.n()];
            let info = s.solve(a, &b, &mut x).unwrap();
            assert!(info.rel_residual <= 1e-10, "{e:?}: {info:?}");
            let err = x
                .iter()
                .zip(&xs)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            (info, s.stats.eliminated_factorisations, err)
        };
        for nu in [0.02, 0.05] {
            let a = split_operator(40, nu, false);
            let (_, _, g) = split_coupling(&a, a.n() / 2).expect("split");
            let bound = eliminated_iterations(g, 0.5e-10).expect("g < 1");
            let (on, k_on, e_on) = solve(&a, Elimination::On);
            let (off, k_off, e_off) = solve(&a, Elimination::Off);
            eprintln!(
                "nu {nu}: g {g:.3}, eliminated {} iterations (bound {bound}), whole {}; errors {e_on:.1e} {e_off:.1e}",
                on.iterations, off.iterations
            );
            assert_eq!((k_on, k_off), (1, 0));
            assert!(on.iterations as f64 <= bound && on.iterations > off.iterations);
            assert!(off.iterations <= 2);
            assert!(e_on < 1e-3 && e_off < 1e-3, "{e_on} {e_off}");
        }
        // auto: eliminated at a weak fluid viscosity (a factor of a quarter of the values),
        // whole at a strong one (g near 1: the bound's iterations cost more than the whole
        // factor) and for an operator not split as declared
        let (_, k, _) = solve(&split_operator(40, 0.02, false), Elimination::Auto);
        assert_eq!(k, 1);
        let strong = split_operator(40, 10.0, false);
        assert!(split_coupling(&strong, strong.n() / 2).unwrap().2 > 0.9);
        assert!(eliminated_iterations(1.0, 1e-10).is_none());
        let (info, k, _) = solve(&strong, Elimination::Auto);
        assert_eq!(k, 0);
        assert!(info.iterations <= 2);
        let coupled = split_operator(40, 0.02, true);
        assert!(split_coupling(&coupled, coupled.n() / 2).is_none());
        let (_, k, _) = solve(&coupled, Elimination::On);
        assert_eq!(k, 0);
    }

    /// [`split_operator`] with the second half's viscous part `nu L^2` (a squared Poisson
    /// operator: SPD but not diagonally dominant, as the fluid's deviatoric stress is not), so
    /// that its `g` reaches 1 at a modest `nu` and the bound predicts nothing.
    fn split_operator_squared(m: usize, nu: f64) -> SpdMatrix {
        let a = split_operator(m, 0.0, false);
        let l = poisson(m, 1.0);
        let n = l.n();
        // L^2 column by column (dense products of a small operator)
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        for c in 0..a.n() {
            for k in a.col_range(c) {
                pairs.push((a.row_idx[k] as usize, c));
                vals.push(a.values[k]);
            }
        }
        let (mut e, mut lc, mut l2c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for c in 0..n {
            e[c] = 1.0;
            l.apply(&e, &mut lc);
            l.apply(&lc, &mut l2c);
            e[c] = 0.0;
            for (r, &v) in l2c.iter().enumerate().filter(|(_, v)| **v != 0.0) {
                pairs.push((n + r, n + c));
                vals.push(nu * v);
            }
        }
        let b = SpdMatrix::from_triplets(2 * n, &pairs, &vals);
        b
    }

    /// `auto`'s elimination keeps to `factor_limit_mb` where `g >= 1` gives no bound (the whole
    /// momentum factor of the 003 collapse at 384 x 104 was 201 MB, beyond the limit of 64), and
    /// keeps eliminating where the elimination it measured converged in few iterations though
    /// `g` has reached 1 (the loose 003 column at 192 x 52: 1.8x the CPU with the whole factor).
    #[test]
    fn the_elimination_keeps_to_its_limit_and_to_the_iterations_it_measured() {
        let m = 40;
        let rhs = |a: &SpdMatrix| {
            let xs: Vec<f64> = (0..a.n()).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
            let mut b = vec![0.0; a.n()];
            a.apply(&xs, &mut b);
            b
        };
        let run = |s: &mut SpdSolver, a: &SpdMatrix| {
            let mut x = vec![0.0; a.n()];
            let info = s.solve(a, &rhs(a), &mut x).unwrap();
            assert!(info.rel_residual <= 1e-10, "{info:?}");
            info
        };
        let weak = split_operator_squared(m, 0.002);
        let strong = split_operator_squared(m, 0.05);
        let g = |a: &SpdMatrix| split_coupling(a, a.n() / 2).expect("split").2;
        assert!(g(&weak) < 0.5, "{}", g(&weak));
        assert!(g(&strong) >= 1.0, "{}", g(&strong));
        let params = |precond, limit| SolverParams {
            rel_tol: 1e-10,
            precond,
            factor_limit_mb: limit,
            ..Default::default()
        };
        // the factors' sizes, whole and eliminated
        let size = |e| {
            let mut s = SpdSolver::new(
                "split",
                SolverParams {
                    elimination: e,
                    ..params(Precond::Cholesky, 64.0)
                },
            );
            s.set_split(strong.n() / 2);
            let info = run(&mut s, &strong);
            (s.stats.factor_mb_max, info.iterations)
        };
        let ((whole_mb, _), (elim_mb, elim_iters)) =
            (size(Elimination::Off), size(Elimination::On));
        eprintln!(
            "whole factor {whole_mb:.3} MB, eliminated {elim_mb:.3} MB ({elim_iters} iterations)"
        );
        assert!(elim_mb < 0.5 * whole_mb);
        // the limit: with no bound and nothing measured, the whole factor within it and the
        // elimination beyond it
        for (limit, eliminated) in [(10.0 * whole_mb, 0), ((elim_mb * whole_mb).sqrt(), 1)] {
            let mut s = SpdSolver::new("split", params(Precond::Auto, limit));
            s.set_split(strong.n() / 2);
            run(&mut s, &strong);
            assert_eq!(
                s.stats.eliminated_factorisations, eliminated,
                "limit {limit} MB"
            );
            assert!(s.stats.factor_mb_max <= limit);
        }
        // measured: eliminated on the weak operator (the bound), then still on the strong one
        // (the iterations it took), and its iterations are measured again there
        let mut s = SpdSolver::new("split", params(Precond::Direct, 64.0));
        s.set_split(strong.n() / 2);
        let first = run(&mut s, &weak);
        assert_eq!(s.stats.eliminated_factorisations, 1);
        assert_eq!(s.elim_iters(), Some(first.iterations as u32));
        let second = run(&mut s, &strong);
        assert_eq!(s.stats.eliminated_factorisations, 2, "{second:?}");
        assert_eq!(s.elim_iters(), Some(second.iterations as u32));
        assert_eq!(second.iterations, elim_iters);
        // and without the measurement (a fresh solver), the whole factor
        let mut s = SpdSolver::new("split", params(Precond::Direct, 64.0));
        s.set_split(strong.n() / 2);
        run(&mut s, &strong);
        assert_eq!(s.stats.eliminated_factorisations, 0);
    }

    /// `a` with the off-diagonal values of its first `n1` unknowns zeroed wherever one of the
    /// pair is not `inside` (those unknowns' rows keep their diagonal: decoupled).
    fn decouple(mut a: SpdMatrix, n1: usize, inside: impl Fn(usize) -> bool) -> SpdMatrix {
        for c in 0..a.n() {
            for k in a.col_range(c) {
                let r = a.row_idx[k] as usize;
                let first = r < n1 && c < n1;
                if first && r != c && !(inside(r) && inside(c)) {
                    a.values[k] = 0.0;
                }
            }
        }
        a
    }

    /// A factor through its core ([`Core`]) solves an operator whose rows outside a region
    /// hold their diagonal alone as the whole factor does (one iteration, the same solution),
    /// keeps the region and its halo only, is analysed again only when the coupled region
    /// leaves its halo or shrinks, and is not used where nearly everything couples; and on a
    /// split operator the eliminated factor's Schur complement goes through its core.
    #[test]
    fn a_core_factor_solves_an_operator_with_decoupled_rows() {
        let m = 30;
        let n = m * m;
        let band = |w: usize| move |k: usize| k % m < w;
        let solve = |s: &mut SpdSolver, a: &SpdMatrix| {
            let xs: Vec<f64> = (0..a.n()).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
            let mut b = vec![0.0; a.n()];
            a.apply(&xs, &mut b);
            let mut x = vec![0.0; a.n()];
            let info = s.solve(a, &b, &mut x).unwrap();
            assert!(info.rel_residual <= 1e-10, "{info:?}");
            let scale = xs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let err = x
                .iter()
                .zip(&xs)
                .fold(0.0f64, |e, (p, q)| e.max((p - q).abs()));
            (info, x, err / scale)
        };
        let params = |reduce| SolverParams {
            precond: Precond::Direct,
            rel_tol: 1e-10,
            reduce,
            ..Default::default()
        };
        let mut on = SpdSolver::new("core", params(true));
        on.set_reducible(vec![true; n]);
        let mut off = SpdSolver::new("whole", params(false));
        off.set_reducible(vec![true; n]);
        let a = decouple(poisson(m, 1e4), n, band(8));
        let (i_on, x_on, e_on) = solve(&mut on, &a);
        let (i_off, x_off, e_off) = solve(&mut off, &a);
        let diff = x_on
            .iter()
            .zip(&x_off)
            .fold(0.0f64, |e, (p, q)| e.max((p - q).abs()));
        eprintln!(
            "core: {} it, error {e_on:.1e}; whole: {} it, error {e_off:.1e}; kept {} of {n}",
            i_on.iterations, i_off.iterations, on.stats.core_kept
        );
        assert_eq!((i_on.iterations, i_off.iterations), (1, 1));
        assert!(e_on < 1e-9 && diff < 1e-9 * 5.0, "{e_on} {diff}");
        // the band of 8 columns and two more of halo
        assert_eq!(on.stats.core_kept, (10 * m) as u64);
        assert_eq!(
            (on.stats.core_factorisations, on.stats.core_rebuilds),
            (1, 1)
        );
        assert_eq!(off.stats.core_factorisations, 0);
        assert!(on.factor_nnz() < off.factor_nnz() / 2);
        // the band moves by a column (within the halo): the same analysis; by three: a new one
        solve(&mut on, &decouple(poisson(m, 1e4), n, band(9)));
        assert_eq!(on.stats.core_rebuilds, 1);
        let (info, _, err) = solve(&mut on, &decouple(poisson(m, 1e4), n, band(12)));
        assert_eq!((on.stats.core_rebuilds, info.iterations), (2, 1));
        assert!(err < 1e-9);
        // it shrinks to two columns: a smaller core, at the next check of its size
        for k in 1..=CORE_SHRINK_EVERY {
            solve(&mut on, &decouple(poisson(m, 1e4), n, band(2)));
            let expected = if k < CORE_SHRINK_EVERY { 2 } else { 3 };
            assert_eq!(on.stats.core_rebuilds, expected, "after {k} solves");
        }
        // everything couples: the whole factor
        let f = on.stats.core_factorisations;
        let (info, _, err) = solve(&mut on, &poisson(m, 1e4));
        assert_eq!((on.stats.core_factorisations, info.iterations), (f, 1));
        assert!(err < 1e-9);
        // a split operator: the grains' half decoupled outside the band, the Schur complement
        // factorised through its core, the same iterations and solution as without it
        let split = |reduce| {
            let a = decouple(split_operator(m, 0.02, false), n, band(8));
            let mut s = SpdSolver::new(
                "split",
                SolverParams {
                    precond: Precond::Direct,
                    rel_tol: 1e-10,
                    elimination: Elimination::On,
                    reduce,
                    ..Default::default()
                },
            );
            s.set_split(n);
            s.set_reducible((0..2 * n).map(|i| i < n).collect());
            let (info, x, err) = solve(&mut s, &a);
            (info.iterations, x, err, s.stats)
        };
        let (k1, x1, e1, st1) = split(true);
        let (k0, x0, e0, st0) = split(false);
        let diff = x1
            .iter()
            .zip(&x0)
            .fold(0.0f64, |e, (p, q)| e.max((p - q).abs()));
        eprintln!(
            "split: {k1} / {k0} iterations, errors {e1:.1e} / {e0:.1e}, difference {diff:.1e}"
        );
        assert_eq!(
            (st1.eliminated_factorisations, st1.core_factorisations),
            (1, 1)
        );
        assert_eq!(
            (st0.eliminated_factorisations, st0.core_factorisations),
            (1, 0)
        );
        assert_eq!(st1.core_kept, (10 * m) as u64);
        assert_eq!(k1, k0);
        // (the operator is ill-conditioned, contrast 1e6: the error of either solve is 3e-5)
        assert!(e1 < 1e-3 && diff < 1e-10, "{e1} {diff}");
    }

    #[test]
    fn auto_sizes_the_factor_it_would_make_the_core_where_there_is_one() {
        // a limit between the core's factor and the whole operator's: `auto` keeps the factor
        // where the operator has a core, and factorises as `cholesky` does, solve for solve
        // (the core's use count and its shrink included); without a core it takes the multigrid
        let m = 30;
        let n = m * m;
        let band = |w: usize| move |k: usize| k % m < w;
        let run = |precond, limit: f64, reducible: bool, split: bool| {
            let mut s = SpdSolver::new(
                "auto",
                SolverParams {
                    precond,
                    rel_tol: 1e-10,
                    factor_limit_mb: limit,
                    elimination: if split {
                        Elimination::On
                    } else {
                        Elimination::Off
                    },
                    ..Default::default()
                },
            );
            let size = if split { 2 * n } else { n };
            if split {
                s.set_split(n);
            }
            if reducible {
                s.set_reducible((0..size).map(|i| i < n).collect());
            }
            let mut out = Vec::new();
            for k in 0..=CORE_SHRINK_EVERY + 1 {
                let w = if k == 0 { 8 } else { 2 };
                let a = match split {
                    true => decouple(split_operator(m, 0.02, false), n, band(w)),
                    false => decouple(poisson(m, 1e4), n, band(w)),
                };
                let b: Vec<f64> = (0..size).map(|j| ((j * 37) % 11) as f64 - 5.0).collect();
                let mut x = vec![0.0; size];
                let info = s.solve(&a, &b, &mut x).unwrap();
                out.push((info.iterations, x, s.stats.core_rebuilds));
            }
            (s.precond(), s.factor_nnz(), out)
        };
        for split in [false, true] {
            let (_, core_nnz, _) = run(Precond::Cholesky, 0.0, true, split);
            let (_, whole_nnz, _) = run(Precond::Cholesky, 0.0, false, split);
            // (the last factor is that of the two-column band; the first core, of ten columns,
            // is larger: the limit sits between the ten-column core and the whole factor)
            let core_mb = 5.0 * core_nnz as f64 * 8.0 / 1e6;
            let whole_mb = whole_nnz as f64 * 8.0 / 1e6;
            assert!(core_mb < whole_mb, "{core_mb} {whole_mb}");
            let limit = 0.5 * (core_mb + whole_mb);
            let (p_chol, _, chol) = run(Precond::Cholesky, limit, true, split);
            let (p_auto, _, auto) = run(Precond::Auto, limit, true, split);
            assert_eq!((p_chol, p_auto), (Precond::Cholesky, Precond::Cholesky));
            assert_eq!(
                chol, auto,
                "split {split}: auto must factorise as cholesky does"
            );
            assert!(auto.last().unwrap().2 >= 2, "the core shrank");
            let (p_whole, _, _) = run(Precond::Auto, limit, false, split);
            assert_eq!(p_whole, Precond::Amg, "split {split}");
            // a limit below the core's factor: the multigrid, and the core analysed to size the
            // factor is not counted as a rebuild (it is never used)
            let (p_small, _, small) = run(Precond::Auto, 1e-3 * core_mb, true, split);
            assert_eq!(p_small, Precond::Amg, "split {split}");
            assert!(
                small.iter().all(|o| o.2 == 0),
                "split {split}: no core rebuilt"
            );
        }
    }

    #[test]
    fn every_preconditioner_reaches_the_true_residual() {
        let a = poisson(24, 1e4);
        let xs: Vec<f64> = (0..a.n()).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
        let mut b = vec![0.0; a.n()];
        a.apply(&xs, &mut b);
        for p in [
            Precond::Cholesky,
            Precond::Direct,
            Precond::Ic0,
            Precond::Jacobi,
            Precond::BlockCholesky,
            Precond::Amg,
        ] {
            let mut s = SpdSolver::new(
                "test",
                SolverParams {
                    precond: p,
                    rel_tol: 1e-10,
                    max_iters: 20000,
                    refactor_iters: 5,
                    ..Default::default()
                },
            );
            if p == Precond::BlockCholesky {
                s.set_blocks(vec![(0, a.n() / 3), (a.n() / 3, a.n())]);
            }
            let mut x = vec![0.0; a.n()];
            let info = s.solve(&a, &b, &mut x).unwrap();
            assert!(info.rel_residual <= 1e-10, "{p:?}: {info:?}");
            let err = x
                .iter()
                .zip(&xs)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(err < 1e-4, "{p:?}: error {err}");
            if matches!(p, Precond::Cholesky | Precond::Direct) {
                assert!(info.iterations <= 2, "{p:?}: {info:?}");
            }
        }
    }

    #[test]
    fn reused_factor_preconditions_a_perturbed_operator() {
        let a = poisson(20, 1e3);
        // without the cost cutoff: on 400 unknowns a factorisation costs less than 4 iterations
        let mut s = SpdSolver::new(
            "test",
            SolverParams {
                cost_cutoff: false,
                ..Default::default()
            },
        );
        let b = vec![1.0; a.n()];
        let mut x = vec![0.0; a.n()];
        let first = s.solve(&a, &b, &mut x).unwrap();
        assert!(first.factorised);
        // perturb the values by 5 % (a slowly changing operator)
        let mut a2 = a.clone();
        let d = a2.diagonal();
        let nn = a2.n();
        for c in 0..nn {
            for k in a2.col_range(c) {
                if a2.row_idx()[k] as usize == c {
                    a2.values_mut()[k] = d[c] * 1.05;
                }
            }
        }
        let second = s.solve(&a2, &b, &mut x).unwrap();
        assert!(!second.factorised);
        assert!(second.rel_residual <= 1e-9);
        assert!(second.iterations < 30, "{second:?}");
    }

    #[test]
    fn auto_switches_to_the_factor_after_a_failed_multigrid_solve() {
        // a factor beyond `auto`'s limit takes the multigrid; one iteration allowed, its fresh
        // solve fails at a contrast of 1e6, and the factor (exact: one iteration) takes over,
        // without the multigrid's row index beside it
        let a = poisson(24, 1e6);
        let mut s = SpdSolver::new(
            "switch",
            SolverParams {
                precond: Precond::Auto,
                factor_limit_mb: 1e-9,
                max_iters: 1,
                rel_tol: 1e-8,
                ..Default::default()
            },
        );
        let b: Vec<f64> = (0..a.n()).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
        let mut x = vec![0.0; a.n()];
        let info = s.solve(&a, &b, &mut x).unwrap();
        assert_eq!(s.auto_choice(), Some(Precond::Cholesky));
        assert_eq!(s.stats.precond_switches, 1);
        assert!(s.upper_rows.is_none(), "the multigrid's index kept");
        assert!(info.rel_residual <= 1e-8, "{}", info.rel_residual);
        assert!(SpdSolver::true_residual(&a, &b, &x) <= 1e-8);
    }

    /// Two solvers that make their factors at every solve (`reuse_factor = false`, the two-phase
    /// systems) and lend each other the storage give the results of two that do not, to the
    /// bit, and one buffer holds each factor in turn: the larger system's, allocated once. A
    /// solver that keeps its factor for reuse lends nothing (its factor is needed).
    #[test]
    fn lent_storage_serves_both_systems_in_turn_and_changes_no_result() {
        let (a, b) = (poisson(12, 1e3), poisson(9, 10.0));
        let params = SolverParams {
            reuse_factor: false,
            ..Default::default()
        };
        let solve = |s: &mut SpdSolver, m: &SpdMatrix, k: usize| {
            let rhs: Vec<f64> = (0..m.n()).map(|i| ((i + k) % 7) as f64 - 3.0).collect();
            let mut x = vec![0.0; m.n()];
            s.solve(m, &rhs, &mut x).unwrap();
            x
        };
        let values_ptr = |s: &SpdSolver| match &s.precond {
            PrecondState::Chol(f) => f.blocks[0].values.as_ptr(),
            _ => panic!("a factor"),
        };
        let (mut sa, mut sb) = (SpdSolver::new("a", params), SpdSolver::new("b", params));
        let (mut ra, mut rb) = (SpdSolver::new("a", params), SpdSolver::new("b", params));
        let mut buffer = None;
        for k in 0..4 {
            if let (Some(p), true) = (buffer, k > 0) {
                // the one buffer (made by a's first factorisation, the larger) comes back to a
                assert_eq!(sa.lent.as_ref().map(|v| v.as_ptr()), Some(p));
            }
            let xa = solve(&mut sa, &a, k);
            if let (Some(p), true) = (buffer, k > 0) {
                assert_eq!(values_ptr(&sa), p);
            }
            sa.lend_storage(&mut sb);
            assert!(sb.lent.is_some(), "a lent its factor's storage");
            let xb = solve(&mut sb, &b, k);
            // (b's factor is made in a's storage from the first solve on)
            buffer.get_or_insert(values_ptr(&sb));
            assert_eq!(values_ptr(&sb), buffer.unwrap(), "b's factor moved");
            sb.lend_storage(&mut sa);
            assert_eq!(xa, solve(&mut ra, &a, k));
            assert_eq!(xb, solve(&mut rb, &b, k));
        }
        let len = |m: &SpdMatrix| {
            SpdSolver::new("n", params)
                .symbolic_factor(m, None)
                .unwrap()
                .len_val()
        };
        assert!(len(&a) > len(&b), "a's factor is the larger");
        // a solver that keeps its factor for reuse lends nothing
        let keep = SolverParams::default();
        let (mut ka, mut kb) = (SpdSolver::new("a", keep), SpdSolver::new("b", params));
        solve(&mut ka, &a, 0);
        ka.lend_storage(&mut kb);
        assert!(kb.lent.is_none());
        assert!(matches!(&ka.precond, PrecondState::Chol(f) if !f.blocks[0].values.is_empty()));
    }

    /// A reused factor of a very different operator is abandoned after `refactor_iters`
    /// iterations: the solve refactorises and still converges, in a few more iterations.
    #[test]
    fn a_stale_factor_is_cut_off_and_refreshed() {
        let a = poisson(24, 1.0);
        let a2 = poisson(24, 1e6);
        let mut s = SpdSolver::new(
            "test",
            SolverParams {
                cost_cutoff: false,
                refactor_iters: 6,
                ..Default::default()
            },
        );
        let b = vec![1.0; a.n()];
        let mut x = vec![0.0; a.n()];
        assert!(s.solve(&a, &b, &mut x).unwrap().factorised);
        let second = s.solve(&a2, &b, &mut x).unwrap();
        assert!(second.factorised, "{second:?}");
        assert!(second.rel_residual <= 1e-9);
        assert!(
            second.iterations > 6 && second.iterations <= 6 + 3,
            "{second:?}"
        );
        assert_eq!(s.stats.factorisations, 2);
        // after a cut-off the solver factorises directly for the next 16 solves
        for _ in 0..16 {
            let x_old = x.clone();
            let info = s.solve(&a2, &b, &mut x).unwrap();
            assert!(info.factorised && info.iterations <= 2, "{info:?}");
            x.copy_from_slice(&x_old);
        }
        assert_eq!(s.stats.factorisations, 18);
        // then reuse is tried again: the same operator, so the old factor is exact
        let info = s.solve(&a2, &b, &mut x).unwrap();
        assert!(!info.factorised, "{info:?}");
    }

    #[test]
    fn an_indefinite_operator_is_a_typed_error() {
        let a = SpdMatrix::from_triplets(
            2,
            &[(0, 0), (1, 1), (0, 1), (1, 0)],
            &[1.0f64, 1.0, 2.0, 2.0],
        );
        let mut s = SpdSolver::new(
            "test",
            SolverParams {
                precond: Precond::Direct,
                ..Default::default()
            },
        );
        let mut x = vec![0.0; 2];
        assert!(s.solve(&a, &[1.0, 0.0], &mut x).is_err());
    }

    /// The names summary.json reports are the names a scene gives.
    #[test]
    fn a_preconditioners_name_is_its_scene_name() {
        use Precond::*;
        for p in [Cholesky, Direct, BlockCholesky, Ic0, Jacobi, Amg, Auto] {
            assert_eq!(
                serde_json::to_string(&p).unwrap(),
                format!("\"{}\"", p.name())
            );
        }
    }

    /// A system whose rows carry scales ten decades apart (as the pore-pressure and closure rows
    /// of the two-field projection do): a chain of 40 unknowns whose links alternate between
    /// conductances 1e10 and 1, plus 1e-2 on the diagonal. The relative residual of its exact
    /// solution rounded to f64 is about eps |A| |x| / |b| = 6e-6 (LAPACK's Cholesky gives 5.8e-6),
    /// far above any tolerance, while its backward error is 1e-16. The solve is accepted at the
    /// round-off floor (before: CG restarted to its iteration limit and the solve failed), says
    /// so, and counts it.
    /// `solve_to` stops at its own tolerance, also through the rescaling of a right-hand side
    /// near the end of the exponent range, and the solver's `rel_tol` is not touched by it.
    #[test]
    fn a_solve_to_a_looser_tolerance_stops_there() {
        let a = poisson(24, 1e3);
        let n = a.n();
        for scale in [1.0, 1e-120] {
            let b: Vec<f64> = (0..n)
                .map(|k| scale * (((k * 37) % 11) as f64 - 5.0))
                .collect();
            let mut s = SpdSolver::new(
                "test",
                SolverParams {
                    precond: Precond::Ic0,
                    rel_tol: 1e-10,
                    max_iters: 500,
                    ..Default::default()
                },
            );
            let mut x = vec![0.0; n];
            let loose = s.solve_to(&a, &b, &mut x, 1e-4).unwrap();
            assert!(loose.rel_residual <= 1e-4, "{scale:e}: {loose:?}");
            assert!(
                loose.rel_residual > 1e-10,
                "{scale:e}: went on to rel_tol: {loose:?}"
            );
            let mut y = vec![0.0; n];
            let tight = s.solve(&a, &b, &mut y).unwrap();
            assert!(tight.rel_residual <= 1e-10, "{scale:e}: {tight:?}");
            assert!(
                loose.iterations < tight.iterations,
                "{loose:?} against {tight:?}"
            );
            assert_eq!(s.params.rel_tol, 1e-10);
        }
    }

    #[test]
    fn a_badly_scaled_system_is_accepted_at_the_round_off_floor() {
        let n = 40;
        let mut pairs = Vec::new();
        let mut vals = Vec::new();
        for i in 0..n {
            pairs.push((i, i));
            vals.push(1e-2);
        }
        for i in 0..n - 1 {
            let c = if i % 2 == 0 { 1e10 } else { 1.0 };
            for (r, q, v) in [(i, i, c), (i + 1, i + 1, c), (i, i + 1, -c), (i + 1, i, -c)] {
                pairs.push((r, q));
                vals.push(v);
            }
        }
        let a = SpdMatrix::from_triplets(n, &pairs, &vals);
        let b: Vec<f64> = (0..n).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
        for p in [Precond::Cholesky, Precond::Direct] {
            let mut s = SpdSolver::new(
                "test",
                SolverParams {
                    precond: p,
                    rel_tol: 1e-10,
                    max_iters: 200,
                    ..Default::default()
                },
            );
            let mut x = vec![0.0; n];
            let info = s.solve(&a, &b, &mut x).unwrap();
            let berr = SpdSolver::backward_error(&a, &b, &x);
            assert!(info.roundoff, "{p:?}: {info:?}");
            assert!(info.rel_residual > 1e-8, "{p:?}: {info:?}");
            assert!(berr <= BACKWARD_ERROR_FLOOR && info.backward_error == berr);
            assert!(info.iterations < 20, "{p:?}: {info:?}");
            assert_eq!(info.tolerance_residual(), 0.0);
            assert_eq!(s.stats.roundoff.solves, 1);
            assert_eq!(s.stats.roundoff.max_residual, info.rel_residual);
            assert_eq!(s.stats.max_rel_residual, 0.0);
        }
        // a well-scaled system converges on its tolerance, not on the floor
        let a = poisson(12, 1.0);
        let b = vec![1.0; a.n()];
        let mut x = vec![0.0; a.n()];
        let mut s = SpdSolver::new("test", SolverParams::default());
        let info = s.solve(&a, &b, &mut x).unwrap();
        assert!(!info.roundoff && info.rel_residual <= s.params.rel_tol);
        assert_eq!(s.stats.roundoff.solves, 0);
    }
}
