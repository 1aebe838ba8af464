//! The implicit momentum operator, assembled as a sparse SPD matrix.
//!
//! The viscous stress is written through its dissipation potential. With the strain-rate rows
//! `r_k` of [`crate::strain`] (each a linear combination of face velocities plus a wall constant
//! `c_k`), the discrete potential is
//!
//! ```text
//!   Psi(u) = 1/2 sum_k w_k (r_k . u + c_k)^2
//!   normal, per cell:  w = 2 eta_c A_c   on D_xx and D_yy                      (stress 2 eta D)
//!          deviatoric: w = 2 eta_c A_c   on D_xx - t/3, D_yy - t/3, t/3       (stress 2 eta D')
//!   shear, per node:   w = 4 eta_n A_n   on D_xy
//!   bulk, per cell:    w = lambda_c A_c  on t = D_xx + D_yy                   (stress lambda tr D I)
//! ```
//!
//! so that `Psi` is the viscous power `int tau : D dA / 2 * 2`... precisely `int eta D:D` (resp.
//! `eta D':D' + lambda t^2 / 2`), and the discrete viscous force is `-dPsi/du = -K u - sum w c r`,
//! with `K = sum_k w_k r_k r_k^T`: symmetric positive semi-definite on any grid, stretched or not,
//! with any positive viscosity field. The theta-scheme for the step `dt` (theta = 1 backward Euler,
//! theta = 1/2 Crank-Nicolson) is
//!
//! ```text
//!   (M/dt + theta K) u* = M u^n / dt - (1 - theta) K u^n - sum_k w_k c_k r_k + F
//! ```
//!
//! with `M = diag(m_d)` the face masses and `F` the explicit forces (gravity, old pressure, advection).
//! The matrix is SPD, so it is solved by CG ([`crate::linsolve`]). Its pattern is fixed for a grid
//! and its boundaries: the value slots of every term are computed once (as places in their
//! columns, a byte each), and refilling the values each step is one pass over the terms.

use crate::field::{CellField, NodeField};
use crate::grid::Grid;
use crate::linsolve::SpdMatrix;
use crate::operators::FaceDofs;
use crate::strain::{Row, StrainOperator};
use std::sync::Arc;

/// Which stress the viscous operator carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StressForm {
    /// `2 eta D'` (deviator in plane strain) instead of `2 eta D`
    pub deviatoric: bool,
    /// a bulk-viscosity term `lambda tr(D) I`
    pub bulk: bool,
}

impl StressForm {
    /// The incompressible mixture: `2 eta D`.
    pub const FULL: Self = Self {
        deviatoric: false,
        bulk: false,
    };
}

/// The coefficient fields of the one-phase operator, in the order of the slice
/// `[eta_c, eta_n, lambda]`.
pub const FIELD_ETA_CELL: u8 = 0;
pub const FIELD_ETA_NODE: u8 = 1;
pub const FIELD_BULK: u8 = 2;

/// Which row a term carries: a strain-rate row of its strain operator or a combination of two
/// (computed again where it is used, so that a term costs 24 bytes instead of a copy of its row,
/// 64), or a pair or single term of its own.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowKind {
    /// `D_xx` of cell `at`
    Dxx,
    /// `D_yy` of cell `at`
    Dyy,
    /// `D_xy` of node `at`
    Dxy,
    /// `D_xx - t/3`, `t = D_xx + D_yy` of cell `at`
    DevXx,
    /// `D_yy - t/3`
    DevYy,
    /// `t/3`
    Third,
    /// `t`
    Trace,
    /// `x_at - x_shift`
    Pair,
    /// `x_at`
    Single,
}

/// A term `w_k (r_k . x + c_k)^2 / 2`: its row (by [`RowKind`], stress block `strain` of its
/// set's [`Strains`] (a strain operator and the shift of its phase's unknowns), cell or node
/// `at`; a `Pair` finds its second unknown in [`Strains::partner`]), and its weight
/// `W(kind, at) * fields[field][at]`, `W` from its set's [`Weights`]. 8 bytes: with its weight
/// and a coefficient index of its own (always `at`) it took 24, 24 MB of the two-phase operator
/// at 89,856 cells; with its shift, 12 (15 MB at 115,200 cells).
#[derive(Clone, Copy, Debug)]
struct Term {
    kind: RowKind,
    strain: u8,
    field: u8,
    /// where its products' slots are ([`SlotRef`]; set by [`ViscousOperator::from_terms`], in
    /// the byte the other fields leave: a start per term, `u32`, was 5 MB of the two-phase
    /// operator at 115,200 cells)
    slots: u8,
    at: u32,
}

const _: () = assert!(std::mem::size_of::<Term>() == 8);

/// What a term set's terms name besides their cell or node: the stress blocks (a strain
/// operator, shared, and the first of its phase's unknowns) by a term's `strain` byte, and the
/// second unknown of each pair term, by its first.
#[derive(Clone, Debug, Default)]
struct Strains {
    blocks: Vec<(Arc<StrainOperator>, u32)>,
    /// `u32::MAX` where no pair term starts
    partner: Vec<u32>,
}

/// A term's [`Term::slots`]: `SHARED | k` for a term whose products' slots are those of the term
/// `k` places before it (1 to [`LOOKBACK`]), else the count of its own products (1 or more),
/// which start where the previous own term's end.
const SHARED: u8 = 0x80;

/// How far back a term looks for one on the same unknowns whose slots it shares.
const LOOKBACK: usize = 4;

/// The start of each term's slots in [`ViscousOperator`]'s `slots`, in the order of the terms:
/// made from their [`Term::slots`] as they are visited, all of them in order.
#[derive(Default)]
struct SlotRef {
    next: u32,
    recent: [u32; LOOKBACK],
}

impl SlotRef {
    /// The start of term `k`'s slots (`k` one more than at the last call, from 0).
    #[inline]
    fn start(&mut self, k: usize, t: &Term) -> usize {
        let p = if t.slots & SHARED != 0 {
            self.recent[(k - (t.slots & !SHARED) as usize) % LOOKBACK]
        } else {
            let p = self.next;
            self.next += t.slots as u32;
            p
        };
        self.recent[k % LOOKBACK] = p;
        p as usize
    }
}

/// The factors that weigh a term set's terms, by kind and `at`: the control areas of its grid's
/// cells and nodes (a stress term weighs `2 A_c` on a normal or deviatoric rate, `A_c` on the
/// trace, `4 A_n` on the shear rate, as [`TermSet::push_stress`] says) and the weight of each
/// pair or single term, by its first unknown (one such term an unknown).
#[derive(Clone, Debug, Default)]
struct Weights {
    cell_area: Vec<f64>,
    node_area: Vec<f64>,
    /// NaN where no pair or single term starts
    pair: Vec<f64>,
}

impl Weights {
    /// The factor of `t` (times control area; the products of the stored weights to the bit).
    #[inline]
    fn of(&self, t: &Term) -> f64 {
        let at = t.at as usize;
        match t.kind {
            RowKind::Dxx | RowKind::Dyy | RowKind::DevXx | RowKind::DevYy | RowKind::Third => {
                2.0 * self.cell_area[at]
            }
            RowKind::Trace => self.cell_area[at],
            RowKind::Dxy => 4.0 * self.node_area[at],
            RowKind::Pair | RowKind::Single => self.pair[at],
        }
    }

    /// The areas of `grid` (the same grid for every stress term of a set).
    fn set_grid(&mut self, grid: &Grid) {
        let cells: Vec<f64> = (0..grid.ny())
            .flat_map(|j| (0..grid.nx()).map(move |i| (i, j)))
            .map(|(i, j)| grid.area(i, j))
            .collect();
        let nodes: Vec<f64> = (0..=grid.ny())
            .flat_map(|j| (0..grid.nfx()).map(move |i| (i, j)))
            .map(|(i, j)| grid.node_area(i, j))
            .collect();
        if self.cell_area.is_empty() {
            self.cell_area = cells;
            self.node_area = nodes;
        } else {
            assert!(
                self.cell_area == cells && self.node_area == nodes,
                "the stress terms of a term set are on one grid"
            );
        }
    }

    fn set_pair(&mut self, a: usize, weight: f64) {
        if self.pair.len() <= a {
            self.pair.resize(a + 1, f64::NAN);
        }
        assert!(
            self.pair[a].is_nan(),
            "one pair or single term an unknown (unknown {a})"
        );
        self.pair[a] = weight;
    }
}

/// The products of a row's entries that the matrix stores (its upper triangle): each unordered
/// pair of entries once, as `(r, c, coef_r, coef_c)` with `r <= c` (a row's unknowns are
/// distinct: [`Row`] merges duplicates), in the order of the entries' pairs `(ka, kb)`,
/// `ka <= kb`. The value `(w coef_r) coef_c` of a term is that of the entry `(r, c)` when both
/// triangles were stored, to the bit.
#[inline]
fn upper_products(row: Row) -> impl Iterator<Item = (usize, usize, f64, f64)> {
    let len = row.len as usize;
    (0..len).flat_map(move |ka| {
        (ka..len).map(move |kb| {
            let (a, ca) = (row.dofs[ka] as usize, row.coefs[ka]);
            let (b, cb) = (row.dofs[kb] as usize, row.coefs[kb]);
            if a <= b {
                (a, b, ca, cb)
            } else {
                (b, a, cb, ca)
            }
        })
    })
}

/// The products a row of `len` entries stores ([`upper_products`]).
#[inline]
fn upper_count(len: u32) -> u32 {
    len * (len + 1) / 2
}

/// The row of a term.
#[inline]
fn row_of(strains: &Strains, t: &Term) -> Row {
    let c = t.at as usize;
    let (s, shift) = match t.kind {
        RowKind::Pair => return Row::pair(t.at, strains.partner[c]),
        RowKind::Single => return Row::single(t.at),
        _ => {
            let (s, shift) = &strains.blocks[t.strain as usize];
            (s, *shift)
        }
    };
    let r = match t.kind {
        RowKind::Pair | RowKind::Single => unreachable!("returned above"),
        RowKind::Dxx => s.dxx(c),
        RowKind::Dyy => s.dyy(c),
        RowKind::Dxy => s.dxy(c).expect("a term on a zero shear row"),
        RowKind::Trace => Row::combine(1.0, &s.dxx(c), 1.0, &s.dyy(c)),
        RowKind::DevXx | RowKind::DevYy | RowKind::Third => {
            let (a, b) = (&s.dxx(c), &s.dyy(c));
            let third = Row::combine(1.0 / 3.0, a, 1.0 / 3.0, b);
            match t.kind {
                RowKind::DevXx => Row::combine(1.0, a, -1.0, &third),
                RowKind::DevYy => Row::combine(1.0, b, -1.0, &third),
                _ => third,
            }
        }
    };
    r.shifted(shift)
}

/// The rows of one cell's terms, made once for the three or four consecutive terms on it (the
/// deviatoric and bulk terms of a cell are rows combined from its `D_xx`, `D_yy` and `t/3`):
/// the rows of [`row_of`] to the bit. An assembly pass spent about 5 % of the dense Rondon
/// column's step making rows again (perf, 88 steps at 300 x 96).
#[derive(Default)]
struct CellRows {
    key: Option<(u8, u32)>,
    dxx: Row,
    dyy: Row,
    third: Option<Row>,
}

impl CellRows {
    #[inline]
    fn row(&mut self, strains: &Strains, t: &Term) -> Row {
        use RowKind::*;
        if !matches!(t.kind, Dxx | Dyy | DevXx | DevYy | Third | Trace) {
            return row_of(strains, t);
        }
        let key = (t.strain, t.at);
        let (s, shift) = &strains.blocks[t.strain as usize];
        if self.key != Some(key) {
            let c = t.at as usize;
            self.dxx = s.dxx(c);
            self.dyy = s.dyy(c);
            self.third = None;
            self.key = Some(key);
        }
        let (a, b) = (&self.dxx, &self.dyy);
        let r = match t.kind {
            Dxx => *a,
            Dyy => *b,
            Trace => Row::combine(1.0, a, 1.0, b),
            _ => {
                let third = *self
                    .third
                    .get_or_insert_with(|| Row::combine(1.0 / 3.0, a, 1.0 / 3.0, b));
                match t.kind {
                    DevXx => Row::combine(1.0, a, -1.0, &third),
                    DevYy => Row::combine(1.0, b, -1.0, &third),
                    _ => third,
                }
            }
        };
        r.shifted(*shift)
    }
}

/// The quadratic terms `w_k (r_k . x + c_k)^2 / 2` of a dissipation potential, before the pattern is
/// built: the stress terms of one or more phases (each with its own unknowns, strain operator and
/// coefficient fields), and pair or single terms (the drag `beta V (v - u)^2 / 2`, a wall
/// friction).
#[derive(Clone, Debug, Default)]
pub struct TermSet {
    strains: Strains,
    terms: Vec<Term>,
    weights: Weights,
}

impl TermSet {
    /// The stress terms of one phase whose unknowns start at `shift`: `2 eta D` (or `2 eta D'`) and
    /// optionally `lambda tr(D) I`, weighed by the fields `[cell viscosity, node viscosity, bulk,
    /// node viscosity on the friction walls]` (the last a field of its own so that the walls'
    /// dissipation can be told from the bulk's; it may be the node field itself). The set keeps
    /// a reference to `strain`, whose rows its terms are.
    pub fn push_stress(
        &mut self,
        grid: &Grid,
        strain: &Arc<StrainOperator>,
        form: StressForm,
        shift: u32,
        fields: [u8; 4],
    ) {
        let blocks = &mut self.strains.blocks;
        let id = match blocks
            .iter()
            .position(|(s, k)| Arc::ptr_eq(s, strain) && *k == shift)
        {
            Some(k) => k,
            None => {
                blocks.push((Arc::clone(strain), shift));
                blocks.len() - 1
            }
        };
        let id = u8::try_from(id).expect("at most 256 stress blocks in a term set");
        let per_cell = if form.deviatoric { 3 } else { 2 } + form.bulk as usize;
        self.terms
            .reserve_exact(per_cell * grid.ncells() + strain.n_shear_rows());
        self.weights.set_grid(grid);
        let strains = &self.strains;
        let terms = &mut self.terms;
        // (weighed by `Weights::of`: 2 A_c, A_c for the trace, 4 A_n)
        let mut push = |kind: RowKind, field: u8, at: usize| {
            let t = Term {
                kind,
                strain: id,
                field,
                slots: 0,
                at: at as u32,
            };
            if row_of(strains, &t).len > 0 {
                terms.push(t);
            }
        };
        for j in 0..grid.ny() {
            for i in 0..grid.nx() {
                let c = grid.cell(i, j);
                let kinds: &[RowKind] = if form.deviatoric {
                    &[RowKind::DevXx, RowKind::DevYy, RowKind::Third]
                } else {
                    &[RowKind::Dxx, RowKind::Dyy]
                };
                for &k in kinds {
                    push(k, fields[0], c);
                }
                if form.bulk {
                    push(RowKind::Trace, fields[2], c);
                }
            }
        }
        for j in 0..=grid.ny() {
            for i in 0..grid.nfx() {
                let n = grid.node(i, j);
                if strain.dxy(n).is_some() {
                    let field = if strain.friction[n] {
                        fields[3]
                    } else {
                        fields[1]
                    };
                    push(RowKind::Dxy, field, n);
                }
            }
        }
    }

    /// A term `w coef_field[a] (x_a - x_b)^2 / 2` (a drag between two unknowns; at most one
    /// pair or single term an unknown `a`).
    pub fn push_pair(&mut self, a: usize, b: usize, field: u8, weight: f64) {
        self.weights.set_pair(a, weight);
        let partner = &mut self.strains.partner;
        if partner.len() <= a {
            partner.resize(a + 1, u32::MAX);
        }
        let b = u32::try_from(b).expect("an unknown below 2^32");
        // the partner is found by the first unknown: one pair term an unknown (as its weight)
        assert!(
            partner[a] == u32::MAX || partner[a] == b,
            "a second pair term on unknown {a}"
        );
        partner[a] = b;
        self.terms.push(Term {
            kind: RowKind::Pair,
            strain: 0,
            field,
            slots: 0,
            at: a as u32,
        });
    }

    /// A term `w coef_field[a] x_a^2 / 2` (a wall friction on a tangential unknown; at most one
    /// pair or single term an unknown `a`).
    pub fn push_single(&mut self, a: usize, field: u8, weight: f64) {
        self.weights.set_pair(a, weight);
        self.terms.push(Term {
            kind: RowKind::Single,
            strain: 0,
            field,
            slots: 0,
            at: a as u32,
        });
    }

    /// Room for `extra` more terms (a set built in several parts is then allocated once, not
    /// grown by doubling: 43 MB against 24 MB for the two-phase operator at 89,856 cells).
    pub fn reserve(&mut self, extra: usize) {
        self.terms.reserve_exact(extra);
    }

    pub fn len(&self) -> usize {
        self.terms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }
}

/// An assembly of a [`ViscousOperator`]'s matrix as the terms that change within a time step
/// see it (the two-phase Picard passes add the grains' stress and the drag to the masses and
/// the fluid's stress, assembled once a step): the slots those terms write, as runs, and those
/// of the slots whose captured value is not zero, with the values. The other slots are not
/// written between the capture and a restore, so they need no copy. For the two-phase operator
/// at 89,856 cells: the grains' columns are written whole (one run), of the fluid's only the
/// diagonal (the drag): 7.2 MB (heaptrack: 2.9 MB of runs, 4.3 MB of slots and values), where
/// a copy of every value was 28.5 MB.
#[derive(Clone, Debug, Default)]
pub struct Restore {
    /// the fields (by index) whose terms it was made for
    fields: Vec<bool>,
    runs: Vec<[u32; 2]>,
    slots: Vec<u32>,
    values: Vec<f64>,
}

/// The viscous operator of one grid (pattern, slots, values).
#[derive(Clone, Debug)]
pub struct ViscousOperator {
    strains: Strains,
    terms: Vec<Term>,
    weights: Weights,
    /// per product of a term with slots of its own: the place of its entry in its column
    slots: Vec<u8>,
    /// (the masses' slots are the diagonal's, the last of each column: [`SpdMatrix`])
    pub matrix: SpdMatrix,
    pub form: StressForm,
    /// with a split: unknowns below this index form the first block; pairs across the blocks are
    /// not in the matrix (their slot is `CROSS`) and go to the right-hand side
    split: Option<usize>,
    /// the terms whose row has a constant (a wall's known velocity): without a split and with
    /// `theta = 1` the only ones [`Self::add_rhs_fields`] needs
    constant_terms: Vec<u32>,
}

const CROSS: u8 = u8::MAX;

impl ViscousOperator {
    /// The operator on the strain rows. With `split = Some(k)` the couplings between the unknowns
    /// `< k` (x-velocities) and `>= k` (y-velocities) are left out of the matrix and treated
    /// explicitly ([`Self::add_rhs`]): the matrix is then two independent scalar blocks (40 %
    /// of the coupled factor's fill on the collapse grids) and stays symmetric positive definite,
    /// since every cross term `2 w ca cb xa xb` it drops is bounded by the diagonal ones it keeps,
    /// `|2 ab| <= a^2 + b^2` (the split of Gerris: implicit `div(eta grad u)`, explicit
    /// `div(eta grad u^T)`). The explicit cross terms are *not* unconditionally stable: where
    /// `eta dt / dx^2` is large they feed spurious velocities (measured on the collapse a = 0.5 at
    /// 128 cells over H_i: air jets with u_max 1.0-1.3 against 0.5 with the coupled operator,
    /// 3.7 times the steps and a run-out 12 % short; validation/dry_collapse/README.md). Picard
    /// iterations converge the split to the coupled solution.
    pub fn new(
        grid: &Grid,
        dofs: &FaceDofs,
        strain: &Arc<StrainOperator>,
        form: StressForm,
        split: Option<usize>,
    ) -> Self {
        let mut set = TermSet::default();
        set.push_stress(
            grid,
            strain,
            form,
            0,
            [FIELD_ETA_CELL, FIELD_ETA_NODE, FIELD_BULK, FIELD_ETA_NODE],
        );
        Self::from_terms(dofs.n(), set, form, split)
    }

    /// The operator `diag(m) + sum_k w_k r_k r_k^T` of any term set on `ndof` unknowns.
    pub fn from_terms(ndof: usize, set: TermSet, form: StressForm, split: Option<usize>) -> Self {
        let TermSet {
            mut strains,
            mut terms,
            mut weights,
        } = set;
        // (the pair weights and partners grew by doubling, one unknown at a time)
        weights.pair.shrink_to_fit();
        strains.partner.shrink_to_fit();
        let cross = |a: usize, b: usize| split.is_some_and(|k| (a < k) != (b < k));
        // the slots of a term's products: a term on the same unknowns, in the same order, as one
        // of the few before it shares its slots (the deviatoric and bulk terms of a cell are four
        // rows on the cell's four face unknowns: 10 slots instead of 40); each term keeps which
        // in its `slots` byte
        let mut unique = Vec::with_capacity(terms.len());
        let mut k = 0u32;
        for ti in 0..terms.len() {
            let row = row_of(&strains, &terms[ti]);
            let len = row.len as usize;
            let shared = (ti.saturating_sub(LOOKBACK)..ti).rev().find(|&u| {
                let r = row_of(&strains, &terms[u]);
                r.len == row.len && r.dofs[..len] == row.dofs[..len]
            });
            terms[ti].slots = match shared {
                Some(u) => SHARED | (ti - u) as u8,
                None => {
                    let count = upper_count(len as u32);
                    k += count;
                    u8::try_from(count)
                        .ok()
                        .filter(|&c| c > 0 && c < SHARED)
                        .expect("a row of 1 to 15 entries")
                }
            };
            unique.push(shared.is_none());
        }
        // every stored (a, b) product (`a <= b`) of every term with slots of its own, in order
        let products = || {
            terms
                .iter()
                .zip(&unique)
                .filter(|(_, u)| **u)
                .flat_map(|(t, _)| upper_products(row_of(&strains, t)).map(|(a, b, _, _)| (a, b)))
        };
        // the pattern: the diagonal (mass) pairs, then the products inside the blocks
        let matrix = SpdMatrix::pattern(ndof, || {
            (0..ndof)
                .map(|d| (d, d))
                .chain(products().filter(|&(a, b)| !cross(a, b)))
        });
        assert!(
            (0..ndof).all(|d| matrix.slot(d, d) == Some(matrix.col_range(d).end - 1)),
            "the diagonal is in the pattern, last in its column"
        );
        // a product's slot as its place in its column (a byte: a column of the MAC stencils
        // holds a few tens of entries), not its place in the values (4 bytes: 14 MB more at
        // 94,080 cells)
        // (allocated at its length: collected from the products, of unknown length, it grew by
        // doubling to 16.8 MB at 89,856 cells)
        let mut slots = Vec::with_capacity(k as usize);
        slots.extend(products().map(|(a, b)| {
            if cross(a, b) {
                CROSS
            } else {
                // (never CROSS: `offset` is below u8::MAX)
                matrix.offset(a, b)
            }
        }));
        let constant_terms = (0..terms.len())
            .filter(|&k| row_of(&strains, &terms[k]).constant != 0.0)
            .map(|k| k as u32)
            .collect();
        Self {
            strains,
            terms,
            weights,
            slots,
            matrix,
            form,
            split,
            constant_terms,
        }
    }

    /// The diagonal of the assembled matrix.
    pub fn diagonal(&self) -> Vec<f64> {
        let vals = self.matrix.values();
        let col_ptr = self.matrix.col_ptr();
        (0..self.matrix.n())
            .map(|d| vals[col_ptr[d + 1] as usize - 1])
            .collect()
    }

    #[inline]
    fn weight(w: &Weights, t: &Term, fields: &[&[f64]]) -> f64 {
        let f = fields[t.field as usize];
        if f.is_empty() {
            0.0
        } else {
            w.of(t) * f[t.at as usize]
        }
    }

    fn one_phase<'a>(
        eta_c: &'a CellField,
        eta_n: &'a NodeField,
        lambda: Option<&'a CellField>,
    ) -> [&'a [f64]; 3] {
        [
            eta_c.as_slice(),
            eta_n.as_slice(),
            lambda.map_or(&[][..], |l| l.as_slice()),
        ]
    }

    /// Fill the matrix `diag(mass_over_dt) + theta K(eta)`.
    pub fn assemble(
        &mut self,
        mass_over_dt: &[f64],
        eta_c: &CellField,
        eta_n: &NodeField,
        lambda: Option<&CellField>,
        theta: f64,
    ) {
        self.assemble_fields(mass_over_dt, &Self::one_phase(eta_c, eta_n, lambda), theta);
    }

    /// Fill the matrix `diag(mass_over_dt) + theta K(fields)`.
    pub fn assemble_fields(&mut self, mass_over_dt: &[f64], fields: &[&[f64]], theta: f64) {
        let (col_ptr, _, vals) = self.matrix.parts_mut();
        vals.iter_mut().for_each(|v| *v = 0.0);
        for d in 0..col_ptr.len() - 1 {
            vals[col_ptr[d + 1] as usize - 1] += mass_over_dt[d];
        }
        self.add_fields(fields, theta);
    }

    /// The slots that the terms on the fields `changing` (by field index) write, for a
    /// [`Restore`] of the assembly that the other fields make.
    pub fn restore_for(&self, changing: &[bool]) -> Restore {
        let col_ptr = self.matrix.col_ptr();
        let mut written = vec![false; self.matrix.nnz()];
        let mut slots = SlotRef::default();
        for (k, t) in self.terms.iter().enumerate() {
            let p0 = slots.start(k, t);
            if !changing.get(t.field as usize).copied().unwrap_or(false) {
                continue;
            }
            let row = row_of(&self.strains, t);
            for (p, (_, b, _, _)) in upper_products(row).enumerate() {
                let slot = self.slots[p0 + p];
                if slot != CROSS {
                    written[SpdMatrix::at(col_ptr, b, slot)] = true;
                }
            }
        }
        let mut runs: Vec<[u32; 2]> = Vec::new();
        for (s, _) in written.iter().enumerate().filter(|(_, w)| **w) {
            let s = s as u32;
            match runs.last_mut() {
                Some(r) if r[1] == s => r[1] = s + 1,
                _ => runs.push([s, s + 1]),
            }
        }
        runs.shrink_to_fit();
        Restore {
            fields: changing.to_vec(),
            runs,
            slots: Vec::new(),
            values: Vec::new(),
        }
    }

    /// Keep the matrix's present values at the slots of `r`, for [`Self::assemble_restored`].
    pub fn capture(&self, r: &mut Restore) {
        let vals = self.matrix.values();
        let kept = |s: &u32| vals[*s as usize].to_bits() != 0;
        let count = r
            .runs
            .iter()
            .map(|&[a, b]| (a..b).filter(kept).count())
            .sum();
        r.slots.clear();
        r.values.clear();
        r.slots.reserve_exact(count);
        r.values.reserve_exact(count);
        for &[a, b] in &r.runs {
            for s in (a..b).filter(kept) {
                r.slots.push(s);
                r.values.push(vals[s as usize]);
            }
        }
    }

    /// Set the matrix back to the assembly that `r` captured ([`Self::capture`]) and add
    /// `theta K(fields)`: as [`Self::assemble_onto`] with that assembly's values, to the bit,
    /// `fields` holding only fields that `r` was made for ([`Self::restore_for`]; checked): the
    /// slots no such term writes still hold the captured assembly.
    pub fn assemble_restored(&mut self, r: &Restore, fields: &[&[f64]], theta: f64) {
        assert!(
            fields
                .iter()
                .enumerate()
                .all(|(i, f)| f.is_empty() || r.fields.get(i).copied().unwrap_or(false)),
            "a field whose terms the restore does not cover"
        );
        let vals = self.matrix.values_mut();
        for &[a, b] in &r.runs {
            vals[a as usize..b as usize].fill(0.0);
        }
        for (&s, &v) in r.slots.iter().zip(&r.values) {
            vals[s as usize] = v;
        }
        self.add_fields(fields, theta);
    }

    /// Add `theta K(fields)` to the matrix.
    fn add_fields(&mut self, fields: &[&[f64]], theta: f64) {
        let (col_ptr, _, vals) = self.matrix.parts_mut();
        let mut rows = CellRows::default();
        let mut slots = SlotRef::default();
        for (k, t) in self.terms.iter().enumerate() {
            let p0 = slots.start(k, t);
            let w = theta * Self::weight(&self.weights, t, fields);
            if w == 0.0 {
                continue;
            }
            let row = rows.row(&self.strains, t);
            for (p, (_, b, ca, cb)) in upper_products(row).enumerate() {
                let slot = self.slots[p0 + p];
                if slot != CROSS {
                    vals[SpdMatrix::at(col_ptr, b, slot)] += w * ca * cb;
                }
            }
        }
    }

    /// Add the viscous part of the right-hand side, `-sum_k w_k ((1-theta) r_k . x_old + c_k) r_k`,
    /// and with a split the cross couplings evaluated at `x_cross` (the extrapolated velocity or
    /// the last Picard iterate).
    #[allow(clippy::too_many_arguments)]
    pub fn add_rhs(
        &self,
        x_old: &[f64],
        x_cross: &[f64],
        eta_c: &CellField,
        eta_n: &NodeField,
        lambda: Option<&CellField>,
        theta: f64,
        rhs: &mut [f64],
    ) {
        self.add_rhs_fields(
            x_old,
            x_cross,
            &Self::one_phase(eta_c, eta_n, lambda),
            theta,
            rhs,
        );
    }

    /// [`Self::add_rhs`] with any coefficient fields.
    pub fn add_rhs_fields(
        &self,
        x_old: &[f64],
        x_cross: &[f64],
        fields: &[&[f64]],
        theta: f64,
        rhs: &mut [f64],
    ) {
        if self.split.is_none() && theta == 1.0 {
            // only the rows' constants contribute
            for &k in &self.constant_terms {
                let t = &self.terms[k as usize];
                let w = Self::weight(&self.weights, t, fields);
                if w == 0.0 {
                    continue;
                }
                let row = row_of(&self.strains, t);
                for (d, c) in row.entries() {
                    rhs[d] -= w * row.constant * c;
                }
            }
            return;
        }
        for t in &self.terms {
            let w = Self::weight(&self.weights, t, fields);
            if w == 0.0 {
                continue;
            }
            let row = row_of(&self.strains, t);
            if let Some(split) = self.split {
                // (every ordered pair across the blocks, in the order of the entries)
                for (a, ca) in row.entries() {
                    for (b, cb) in row.entries() {
                        if (a < split) != (b < split) {
                            rhs[a] -= w * ca * cb * x_cross[b];
                        }
                    }
                }
            }
            let mut s = row.constant;
            if theta < 1.0 {
                s += (1.0 - theta) * (row.eval(x_old) - row.constant);
            }
            if s == 0.0 {
                continue;
            }
            for (d, c) in row.entries() {
                rhs[d] -= w * s * c;
            }
        }
    }

    /// The viscous force `-dPsi/du` at `x` (for tests and diagnostics).
    pub fn force(
        &self,
        x: &[f64],
        eta_c: &CellField,
        eta_n: &NodeField,
        lambda: Option<&CellField>,
    ) -> Vec<f64> {
        self.force_fields(x, &Self::one_phase(eta_c, eta_n, lambda))
    }

    /// [`Self::force`] with any coefficient fields.
    pub fn force_fields(&self, x: &[f64], fields: &[&[f64]]) -> Vec<f64> {
        let mut f = vec![0.0; self.matrix.n()];
        for t in &self.terms {
            let w = Self::weight(&self.weights, t, fields);
            let row = row_of(&self.strains, t);
            let s = row.eval(x);
            for (d, c) in row.entries() {
                f[d] -= w * s * c;
            }
        }
        f
    }

    /// Viscous dissipation rate `2 Psi = sum_k w_k (r_k . x + c_k)^2` (power per unit depth).
    pub fn dissipation(
        &self,
        x: &[f64],
        eta_c: &CellField,
        eta_n: &NodeField,
        lambda: Option<&CellField>,
    ) -> f64 {
        self.dissipation_by_field(x, &Self::one_phase(eta_c, eta_n, lambda))
            .iter()
            .sum()
    }

    /// The dissipation rate `sum_k w_k (r_k . x + c_k)^2` split by coefficient field (one entry
    /// per field of the slice).
    pub fn dissipation_by_field(&self, x: &[f64], fields: &[&[f64]]) -> Vec<f64> {
        let mut out = vec![0.0; fields.len()];
        for t in &self.terms {
            let w = Self::weight(&self.weights, t, fields);
            if w == 0.0 {
                continue;
            }
            let s = row_of(&self.strains, t).eval(x);
            out[t.field as usize] += w * s * s;
        }
        out
    }

    /// The work rate `x^T K_field y` per field: the power of the viscous force of `y` on the
    /// velocity `x` (a projection scheme applies the force of its predictor `y = x*` to the
    /// corrected velocity `x`; `x = y` gives [`Self::dissipation_by_field`]).
    pub fn work_by_field(&self, x: &[f64], y: &[f64], fields: &[&[f64]]) -> Vec<f64> {
        let mut out = vec![0.0; fields.len()];
        let mut rows = CellRows::default();
        for t in &self.terms {
            // (a term without weight, such as the grains' outside contact, adds nothing)
            let w = Self::weight(&self.weights, t, fields);
            if w == 0.0 {
                continue;
            }
            let row = rows.row(&self.strains, t);
            out[t.field as usize] += w * row.eval(x) * row.eval(y);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{Boundaries, Wall};
    use crate::field::{FaceVelocity, XFaceField, YFaceField};
    use crate::operators::DofFace;

    fn setup(n: usize, bc: Boundaries, stretched: bool) -> (Grid, FaceDofs, Arc<StrainOperator>) {
        let nodes = |n: usize, p: bool| {
            let v: Vec<f64> = (0..=n)
                .map(|k| {
                    let s = k as f64 / n as f64;
                    if stretched && !p {
                        s + 0.15 * (std::f64::consts::PI * s).sin() / std::f64::consts::PI
                            * 2.0
                            * 0.5
                    } else {
                        s
                    }
                })
                .collect();
            crate::grid::Axis::from_nodes(v, p).unwrap()
        };
        let g = Grid::new(nodes(n, bc.periodic_x()), nodes(n, false)).unwrap();
        let dofs = FaceDofs::new(&g, &bc);
        let s = Arc::new(StrainOperator::new(&g, &bc, &dofs));
        (g, dofs, s)
    }

    /// Manufactured solution on a closed no-slip box with variable viscosity eta = 1 + x y:
    /// returns (max operator error on faces at least two cells from a wall, max error of the
    /// solution of (alpha M + K) u = f).
    fn manufactured(n: usize, stretched: bool) -> (f64, f64) {
        use std::f64::consts::PI;
        let bc = Boundaries::closed_box();
        let (g, dofs, s) = setup(n, bc, stretched);
        let mut op = ViscousOperator::new(&g, &dofs, &s, StressForm::FULL, None);
        let eta = |x: f64, y: f64| 1.0 + x * y;
        let eta_c = CellField::from_fn(&g, eta);
        let eta_n = NodeField::from_fn(&g, eta);
        let ux = |x: f64, y: f64| (PI * x).sin() * (PI * y).sin().powi(2);
        let uy = |x: f64, y: f64| (PI * x).sin().powi(2) * (PI * y).sin() * 0.5;
        let u = FaceVelocity {
            x: XFaceField::from_fn(&g, ux),
            y: YFaceField::from_fn(&g, uy),
        };
        let x = dofs.gather(&g, &u);
        let f = op.force(&x, &eta_c, &eta_n, None);
        let h = 1e-4;
        let d = |f: &dyn Fn(f64, f64) -> f64, x: f64, y: f64, dx: f64, dy: f64| {
            (f(x + dx, y + dy) - f(x - dx, y - dy)) / (2.0 * (dx + dy))
        };
        let sxx = |x: f64, y: f64| 2.0 * eta(x, y) * d(&ux, x, y, h, 0.0);
        let syy = |x: f64, y: f64| 2.0 * eta(x, y) * d(&uy, x, y, 0.0, h);
        let sxy = |x: f64, y: f64| eta(x, y) * (d(&ux, x, y, 0.0, h) + d(&uy, x, y, h, 0.0));
        let geo = crate::operators::FaceGeometry::new(&g, &bc, &dofs);
        let alpha = 1.0;
        let mut op_err: f64 = 0.0;
        let mut rhs = vec![0.0; dofs.n()];
        for (k, face) in dofs.faces().enumerate() {
            let (interior, exact, uex) = match face {
                DofFace::X { i, j } => {
                    let (px, py) = (g.x.node(i), g.y.c(j));
                    let inner = i >= 2 && i + 2 <= g.nx() && j >= 2 && j + 2 < g.ny();
                    (
                        inner,
                        d(&sxx, px, py, h, 0.0) + d(&sxy, px, py, 0.0, h),
                        ux(px, py),
                    )
                }
                DofFace::Y { i, j } => {
                    let (px, py) = (g.x.c(i), g.y.node(j));
                    let inner = i >= 2 && i + 2 < g.nx() && j >= 2 && j + 2 <= g.ny();
                    (
                        inner,
                        d(&sxy, px, py, h, 0.0) + d(&syy, px, py, 0.0, h),
                        uy(px, py),
                    )
                }
            };
            if interior {
                op_err = op_err.max((f[k] / geo.volume[k] - exact).abs());
            }
            rhs[k] = geo.volume[k] * (alpha * uex - exact);
        }
        let m: Vec<f64> = geo.volume.iter().map(|v| alpha * v).collect();
        op.assemble(&m, &eta_c, &eta_n, None, 1.0);
        let mut sol = vec![0.0; dofs.n()];
        let mut solver = crate::linsolve::SpdSolver::new("test", Default::default());
        solver.solve(&op.matrix, &rhs, &mut sol).unwrap();
        let sol_err = sol
            .iter()
            .zip(&x)
            .fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
        (op_err, sol_err)
    }

    #[test]
    fn viscous_operator_converges_on_a_manufactured_solution() {
        for stretched in [false, true] {
            let r: Vec<(f64, f64)> = [16, 32, 64]
                .iter()
                .map(|&n| manufactured(n, stretched))
                .collect();
            let order = |a: f64, b: f64| (a / b).log2();
            let op_p = order(r[1].0, r[2].0);
            let sol_p = order(r[1].1, r[2].1);
            eprintln!(
                "stretched={stretched}: (operator, solution) errors at 16, 32, 64: {r:?}; orders {op_p:.2} {sol_p:.2}"
            );
            assert!(
                op_p > 1.8,
                "stretched={stretched}: operator errors {r:?}, order {op_p:.2}"
            );
            assert!(
                sol_p > 1.8,
                "stretched={stretched}: solution errors {r:?}, order {sol_p:.2}"
            );
        }
    }

    /// The floating plug of the solver tests on an `n x n` box with an open top: the viscous
    /// operator with viscosity `contrast` times that around it in a disc and a mass term 1e-4 of
    /// the viscous one, its load (gravity and a torque), and a solver of the given parameters
    /// that knows the operator's near-null space.
    struct Plug {
        dofs: FaceDofs,
        op: ViscousOperator,
        rhs: Vec<f64>,
        near_null: crate::amg::NearNull,
    }

    impl Plug {
        fn new(n: usize, contrast: f64) -> Self {
            let mut bc = Boundaries::closed_box();
            bc.top = Wall::Outlet {
                pressure: 0.0,
                load: None,
            };
            let (g, dofs, s) = setup(n, bc, false);
            let mut op = ViscousOperator::new(&g, &dofs, &s, StressForm::FULL, None);
            let eta_c = CellField::from_fn(&g, |x, y| {
                if (x - 0.5).powi(2) + (y - 0.4).powi(2) < 0.09 {
                    contrast
                } else {
                    1.0
                }
            });
            let eta_n = crate::operators::interp_c2n(&g, &eta_c);
            let h = 1.0 / n as f64;
            let m: Vec<f64> = vec![1e-4 * h * h; dofs.n()];
            op.assemble(&m, &eta_c, &eta_n, None, 1.0);
            let rhs: Vec<f64> = dofs
                .faces()
                .map(|f| match f {
                    DofFace::X { j, .. } => h * h * (g.y.c(j) - 0.4),
                    DofFace::Y { i, .. } => -h * h * (1.0 + g.x.c(i) - 0.5),
                })
                .collect();
            let near_null = dofs.near_null(&g, 1);
            Self {
                dofs,
                op,
                rhs,
                near_null,
            }
        }

        fn solver(&self, params: crate::linsolve::SolverParams) -> crate::linsolve::SpdSolver {
            let mut solver = crate::linsolve::SpdSolver::new("plug", params);
            let nn = self.near_null.clone();
            solver.set_near_null(move || nn.clone());
            solver
        }

        /// The largest difference of `x` to `reference`, relative to `reference`'s largest value.
        fn difference(x: &[f64], reference: &[f64]) -> f64 {
            let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            x.iter()
                .zip(reference)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale
        }
    }

    /// The multigrid preconditioner on the viscous operator of a floating plug (viscosity `c`
    /// times that around it in a disc, a mass term 1e-4 of the viscous one) in a box with an
    /// open top, loaded by gravity and a torque, to a true relative residual of 1e-8. At
    /// contrasts 1 and 100 the CG iterations (12-19) barely grow with the grid; at 1e4 they are
    /// 72-99 and grow; at 1e6 the true residual stalls at 1.5e-8 (validation/benchmarks/README.md,
    /// the multigrid findings): why `amg` is an option and `cholesky` the default. The solution
    /// is the direct factor's.
    #[test]
    fn multigrid_on_a_stiff_plug_matches_the_direct_solve() {
        use crate::linsolve::{Precond, SolverParams};
        for contrast in [1.0, 1e2, 1e4] {
            let mut table = Vec::new();
            for n in [32, 64, 128] {
                let plug = Plug::new(n, contrast);
                let solve = |precond| {
                    let mut solver = plug.solver(SolverParams {
                        precond,
                        rel_tol: 1e-8,
                        ..Default::default()
                    });
                    let mut x = vec![0.0; plug.dofs.n()];
                    let info = solver.solve(&plug.op.matrix, &plug.rhs, &mut x).unwrap();
                    (x, info.iterations, solver.amg_shape())
                };
                let (xd, _, _) = solve(Precond::Direct);
                let (xa, it, shape) = solve(Precond::Amg);
                let err = Plug::difference(&xa, &xd);
                eprintln!(
                    "plug contrast {contrast:.0e}, {n}^2: {it} iterations, (depth, complexity) {shape:?}, difference {err:.1e}"
                );
                assert!(
                    err < 1e-6,
                    "contrast {contrast:e}, {n}^2: relative difference {err:e} to the direct solve"
                );
                table.push(it);
            }
            if contrast <= 1e2 {
                assert!(table.iter().all(|&it| it <= 25), "iterations {table:?}");
                assert!(table[2] <= table[0] + 4, "iterations grow: {table:?}");
            } else {
                assert!(table.iter().all(|&it| it <= 150), "iterations {table:?}");
            }
        }
    }

    /// `precond = "auto"` on the floating plug: with a limit above the factor's size it takes
    /// the factor, below it the multigrid; at a contrast of 1e6, where the multigrid's CG stalls
    /// above the tolerance, it switches to the factor within the solve and gives the direct
    /// solution, and stays with the factor, also after a restart that resumes its choice.
    #[test]
    fn auto_takes_the_factor_or_the_multigrid_and_falls_back_on_a_stiff_plug() {
        use crate::linsolve::{Precond, SolverParams};
        for (contrast, limit, chosen, switches) in [
            (1.0, 1e3, Precond::Cholesky, 0),
            (1.0, 0.0, Precond::Amg, 0),
            (1e6, 0.0, Precond::Cholesky, 1),
        ] {
            let plug = Plug::new(48, contrast);
            let (dofs, op, rhs) = (&plug.dofs, &plug.op, &plug.rhs);
            let solver = |precond| {
                plug.solver(SolverParams {
                    precond,
                    rel_tol: 1e-8,
                    max_iters: 400,
                    factor_limit_mb: limit,
                    ..Default::default()
                })
            };
            let mut direct = solver(Precond::Direct);
            let mut xd = vec![0.0; dofs.n()];
            direct.solve(&op.matrix, rhs, &mut xd).unwrap();
            let mut auto = solver(Precond::Auto);
            assert_eq!(auto.precond(), Precond::Auto);
            let mut x = vec![0.0; dofs.n()];
            let info = auto.solve(&op.matrix, rhs, &mut x).unwrap();
            assert!(info.rel_residual <= 1e-8 || info.roundoff, "{info:?}");
            assert_eq!(
                auto.precond(),
                chosen,
                "contrast {contrast:e}, limit {limit}"
            );
            assert_eq!(auto.stats.precond_switches, switches);
            assert_eq!(info.multigrid, chosen == Precond::Amg);
            let err = Plug::difference(&x, &xd);
            assert!(err < 1e-6, "contrast {contrast:e}: difference {err:e}");
            // the next solve keeps the choice
            let info = auto.solve(&op.matrix, rhs, &mut x).unwrap();
            assert_eq!(auto.precond(), chosen);
            assert_eq!(auto.stats.precond_switches, switches);
            assert!(info.rel_residual <= 1e-8 || info.roundoff);
            // and so does a restarted run's solver, given the choice from the checkpoint: no
            // second failed multigrid solve and switch
            let mut resumed = solver(Precond::Auto);
            resumed.resume_auto_choice(auto.auto_choice());
            let mut x = vec![0.0; dofs.n()];
            let info = resumed.solve(&op.matrix, rhs, &mut x).unwrap();
            assert_eq!(resumed.precond(), chosen);
            assert_eq!(resumed.stats.precond_switches, 0);
            assert_eq!(info.multigrid, chosen == Precond::Amg);
            assert!(Plug::difference(&x, &xd) < 1e-6);
        }
        // a choice given to a solver that is not `auto` changes nothing
        let plug = Plug::new(16, 1.0);
        let mut amg = plug.solver(SolverParams {
            precond: Precond::Amg,
            ..Default::default()
        });
        amg.resume_auto_choice(Some(Precond::Cholesky));
        assert_eq!(amg.precond(), Precond::Amg);
    }

    #[test]
    fn a_restored_assembly_is_the_one_it_captured_to_the_bit() {
        // two phases on one grid and a drag between them, as the two-phase stepper builds them
        let (g, dofs, s) = setup(6, Boundaries::closed_box(), true);
        let n = dofs.n();
        let form = StressForm {
            deviatoric: true,
            bulk: true,
        };
        let mut set = TermSet::default();
        set.push_stress(&g, &s, form, 0, [0, 1, 2, 7]);
        let fluid = StressForm {
            deviatoric: true,
            bulk: false,
        };
        set.push_stress(&g, &s, fluid, n as u32, [3, 4, 5, 8]);
        for d in 0..n {
            set.push_pair(d, d + n, 6, 1.0 + d as f64);
        }
        let mut op = ViscousOperator::from_terms(2 * n, set, form, None);
        let changing = [true, true, true, false, false, true, true, true, false];
        let mut r = op.restore_for(&changing);
        let cells = |a: f64| CellField::from_fn(&g, |x, y| 10f64.powf(a * x * y) + a);
        let m: Vec<f64> = (0..2 * n).map(|d| 1.0 + d as f64 * 1e-3).collect();
        let (fc, fnode) = (cells(0.5), crate::operators::interp_c2n(&g, &cells(0.5)));
        let fixed: [&[f64]; 9] = [
            &[],
            &[],
            &[],
            fc.as_slice(),
            fnode.as_slice(),
            &[],
            &[],
            &[],
            fnode.as_slice(),
        ];
        op.assemble_fields(&m, &fixed, 1.0);
        let base = op.matrix.values().to_vec();
        op.capture(&mut r);
        for pass in 1..4 {
            let a = 2.0 * pass as f64;
            let (sc, sn, lam) = (
                cells(a),
                crate::operators::interp_c2n(&g, &cells(a)),
                cells(-a),
            );
            let drag: Vec<f64> = (0..n).map(|d| a * (1.0 + d as f64)).collect();
            let ch: [&[f64]; 9] = [
                sc.as_slice(),
                sn.as_slice(),
                lam.as_slice(),
                &[],
                &[],
                &[],
                &drag,
                sn.as_slice(),
                &[],
            ];
            op.assemble_restored(&r, &ch, 1.0);
            let mut reference = op.clone();
            reference.matrix.values_mut().copy_from_slice(&base);
            reference.add_fields(&ch, 1.0);
            let same = op
                .matrix
                .values()
                .iter()
                .zip(reference.matrix.values())
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "pass {pass}: the restored assembly differs");
        }
        // it keeps the fluid block's diagonal and the grains' masses, not a copy of the matrix
        let kept = r.slots.len() * 12 + r.runs.len() * 8;
        assert!(
            kept < op.matrix.nnz() * 8 / 2,
            "{kept} bytes for {} values",
            op.matrix.nnz()
        );
    }

    #[test]
    fn a_cells_rows_made_once_are_the_terms_rows_to_the_bit() {
        // every form on a stretched grid with walls, two phases and a drag, so that the terms
        // of a cell follow each other, cells repeat across phases, and pairs come between
        let (g, dofs, s) = setup(5, Boundaries::closed_box(), true);
        let n = dofs.n();
        let mut set = TermSet::default();
        let forms = [
            StressForm::FULL,
            StressForm {
                deviatoric: true,
                bulk: true,
            },
            StressForm {
                deviatoric: false,
                bulk: true,
            },
        ];
        for (p, form) in forms.iter().enumerate() {
            set.push_stress(&g, &s, *form, (p * n) as u32, [0, 1, 2, 1]);
        }
        for d in 0..n {
            set.push_pair(d, d + n, 3, 1.0);
        }
        let mut rows = CellRows::default();
        let mut cellwise = 0;
        for t in &set.terms {
            let (a, b) = (rows.row(&set.strains, t), row_of(&set.strains, t));
            let bits = |r: &Row| {
                (
                    r.dofs,
                    r.len,
                    r.coefs.map(f64::to_bits),
                    r.constant.to_bits(),
                )
            };
            assert_eq!(bits(&a), bits(&b), "{t:?}");
            cellwise += matches!(t.kind, RowKind::DevXx | RowKind::Trace) as usize;
        }
        assert!(cellwise > 2 * g.ncells(), "{cellwise} combined rows");
    }

    #[test]
    fn operator_is_symmetric_positive_for_every_form() {
        let mut bc = Boundaries::closed_box();
        bc.top = Wall::Outlet {
            pressure: 0.0,
            load: None,
        };
        bc.left = Wall::FreeSlip;
        for form in [
            StressForm::FULL,
            StressForm {
                deviatoric: true,
                bulk: true,
            },
        ] {
            let (g, dofs, s) = setup(8, bc, true);
            let mut op = ViscousOperator::new(&g, &dofs, &s, form, None);
            let eta_c = CellField::from_fn(&g, |x, y| 10f64.powf(6.0 * x * y));
            let eta_n = crate::operators::interp_c2n(&g, &eta_c);
            let lam = CellField::constant(&g, 3.0);
            let m = vec![1e-3; dofs.n()];
            op.assemble(&m, &eta_c, &eta_n, Some(&lam), 1.0);
            // x^T K x = dissipation (x with c = 0 walls)
            let x: Vec<f64> = (0..dofs.n()).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
            let mut kx = vec![0.0; dofs.n()];
            op.matrix.apply(&x, &mut kx);
            let xkx: f64 = x.iter().zip(&kx).map(|(a, b)| a * b).sum::<f64>()
                - x.iter().map(|v| v * v * 1e-3).sum::<f64>();
            let diss = op.dissipation(&x, &eta_c, &eta_n, Some(&lam));
            assert!(diss > 0.0, "dissipation {diss} of a nonzero velocity");
            assert!(((xkx - diss) / diss).abs() < 1e-10, "{xkx} vs {diss}");
            // the stored triangle's action is the operator's: K y = m y - f(y), with the force
            // f summed term by term (another path than the matrix's slots), on two vectors;
            // and y^T K x = x^T K y computed that way (the operator itself is symmetric, not
            // only its storage)
            let y: Vec<f64> = (0..dofs.n()).map(|k| ((k * 13) % 7) as f64 - 3.0).collect();
            let by_terms = |v: &[f64]| -> Vec<f64> {
                let f = op.force(v, &eta_c, &eta_n, Some(&lam));
                v.iter().zip(&f).map(|(a, fa)| 1e-3 * a - fa).collect()
            };
            let (kx_t, ky_t) = (by_terms(&x), by_terms(&y));
            let mut ky = vec![0.0; dofs.n()];
            op.matrix.apply(&y, &mut ky);
            let scale = kx.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, b) in kx.iter().zip(&kx_t).chain(ky.iter().zip(&ky_t)) {
                assert!(
                    (a - b).abs() <= 1e-12 * scale,
                    "matrix {a} against terms {b}"
                );
            }
            let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
            let (ykx, xky) = (dot(&y, &kx_t), dot(&x, &ky_t));
            assert!(
                (ykx - xky).abs() <= 1e-12 * ykx.abs().max(xky.abs()),
                "{ykx} vs {xky}"
            );
        }
    }

    #[test]
    fn couette_force_vanishes_for_the_linear_profile() {
        let bc = Boundaries {
            left: Wall::Periodic,
            right: Wall::Periodic,
            bottom: Wall::NoSlip { velocity: 0.0 },
            top: Wall::NoSlip { velocity: 1.0 },
        };
        let (g, dofs, s) = setup(8, bc, true);
        let op = ViscousOperator::new(&g, &dofs, &s, StressForm::FULL, None);
        let eta_c = CellField::constant(&g, 2.0);
        let eta_n = NodeField::constant(&g, 2.0);
        let u = FaceVelocity {
            x: XFaceField::from_fn(&g, |_, y| y),
            y: YFaceField::zeros(&g),
        };
        let x = dofs.gather(&g, &u);
        let f = op.force(&x, &eta_c, &eta_n, None);
        assert!(
            f.iter().all(|v| v.abs() < 1e-12),
            "{:?}",
            f.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        );
    }
}
