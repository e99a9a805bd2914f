//! The O(M) Newton step (§V): block elimination of the block-arrow KKT system, shared by the
//! barrier method and the primal–dual method.
//!
//! Both methods solve, at every iteration,
//!
//! ```text
//!   H_i dx_i + q_i ds + A_iᵀ dν = b_i        (one block per contact, i = 1…M)
//!   Σ q_iᵀ dx_i + h_ss ds       = b_s        (the shared scalar s, if the objective has one)
//!   Σ A_i dx_i                  = b_p        (the 6 equilibrium rows)
//! ```
//!
//! where H_i is small (D×D, D = 3 or 4) and positive definite: the barrier Hessian of the
//! contact's terms, or the Nesterov–Todd-scaled Gᵀ W⁻² G of its cones. A contact may also own
//! a local scalar u_i (the epigraph of ‖f_i‖), coupled only to its own block; it is
//! eliminated first by a rank-one update inside the block.
//!
//! With L_i the Cholesky factor of H_i, Y_i = A_i L_i⁻ᵀ, z_i = L_i⁻¹ q_i and ρ_i = L_i⁻¹ b_i,
//! eliminating the blocks leaves the 7×7 system
//!
//! ```text
//!   s11 ds − s21ᵀ dν            = b_s − Σ z_iᵀρ_i         s11 = h_ss − Σ ‖z_i‖²
//!   s21 ds + S22 dν             = Σ Y_i ρ_i − b_p          s21 = Σ Y_i z_i,  S22 = Σ Y_i Y_iᵀ
//! ```
//!
//! and eliminating ds leaves (S22 + s21 s21ᵀ/s11) dν = Σ Y_iρ_i − b_p − s21 (b_s − Σz_iᵀρ_i)/s11,
//! positive definite: a 6×6 Cholesky without pivoting. Then ds, and dx_i = L_i⁻ᵀ(ρ_i − z_i ds
//! − Y_iᵀ dν). Equilibrium rows that no contact can act on (two-contact grasps) are zero rows
//! of A in the solver's internal frame; a unit diagonal keeps the 6×6 matrix definite there
//! and their dν stays zero.
//!
//! The factorisation is computed once per iteration; each right-hand side then costs a
//! forward solve, two 6-vector sums, a 6×6 back substitution and a backward solve per block,
//! so the primal–dual method's three solves per iteration are cheap.

// Lanes and coordinates are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix6, SMatrix, SVector, Vector6};

use crate::dense::{cholesky, cholesky_regularised};
use crate::lanes::{F, Isa, Kernel, Mask, W};

/// Sums over the blocks that form the reduced 7×7 matrix.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ReducedSums {
    /// Σ Y_i Y_iᵀ = Σ A_i H_i⁻¹ A_iᵀ.
    pub s22: Matrix6<f64>,
    /// Σ Y_i z_i = Σ A_i H_i⁻¹ q_i.
    pub s21: Vector6<f64>,
    /// Σ of the blocks' Schur complements h_ss,i − q_iᵀ H_i⁻¹ q_i (shared scalar).
    pub sigma: f64,
}

impl ReducedSums {
    pub fn zero() -> Self {
        Self {
            s22: Matrix6::zeros(),
            s21: Vector6::zeros(),
            sigma: 0.0,
        }
    }
}

/// Sums over the blocks of one right-hand side's forward solves.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RhsSums {
    /// Σ Y_i ρ_i.
    pub yrho: Vector6<f64>,
    /// Σ z_iᵀ ρ_i.
    pub zrho: f64,
}

impl RhsSums {
    pub fn zero() -> Self {
        Self {
            yrho: Vector6::zeros(),
            zrho: 0.0,
        }
    }
}

/// The local scalar's part of a block: coupling h_fu and diagonal h_uu (before elimination).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Local<const D: usize> {
    pub hfu: SVector<f64, D>,
    pub huu: f64,
}

/// The blocks of W contacts in structure-of-arrays form: every per-contact quantity is a
/// lane vector, so the factorisation, the forward and the back substitution run on W
/// contacts at once (`lanes.rs`). Index [j] is a force component, [r] an equilibrium row.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockChunk<const D: usize> {
    /// Input: the block H_i (local scalar eliminated), symmetric, lower triangle used.
    pub h: [[F; D]; D],
    /// The contact matrix A_i in internal rows: a[r][j].
    pub a: [[F; D]; 6],
    /// Input (shared scalar): the coupling q_i and this block's Schur complement
    /// contribution (or h_ss,i, when `schur_given` is off, to compute it as h_ss − ‖z‖²).
    pub q: [F; D],
    pub hss: F,
    pub schur_given: Mask,
    /// Input (local scalar): the coupling h_fu and diagonal h_uu.
    pub hfu: [F; D],
    pub huu: F,
    /// The Cholesky factor L of H_i, lower triangle.
    pub l: [[F; D]; D],
    /// Y = A_i L⁻ᵀ by columns: y[j][r].
    pub y: [[F; 6]; D],
    /// L⁻¹ q_i.
    pub z: [F; D],
    /// 1/h_uu.
    pub inv_huu: F,
    /// The current right-hand side: b_i, then L⁻¹ b_i; the local scalar's b_u.
    pub rho: [F; D],
    pub bu: F,
    /// The solution: the block step dx_i and the local step du_i.
    pub dx: [F; D],
    pub du: F,
}

impl<const D: usize> Default for BlockChunk<D> {
    fn default() -> Self {
        let mut eye = [[F::zero(); D]; D];
        for (k, row) in eye.iter_mut().enumerate() {
            row[k] = F::splat(1.0);
        }
        Self {
            h: eye,
            a: [[F::zero(); D]; 6],
            q: [F::zero(); D],
            hss: F::splat(1.0),
            schur_given: Mask::default(),
            hfu: [F::zero(); D],
            huu: F::splat(1.0),
            l: eye,
            y: [[F::zero(); 6]; D],
            z: [F::zero(); D],
            inv_huu: F::splat(1.0),
            rho: [F::zero(); D],
            bu: F::zero(),
            dx: [F::zero(); D],
            du: F::zero(),
        }
    }
}

/// Every contact block of one model, W to a chunk; the last chunk's unused lanes hold
/// harmless values and are left out of every sum.
#[derive(Clone, Debug, Default)]
pub(crate) struct Blocks<const D: usize> {
    pub chunks: Vec<BlockChunk<D>>,
    len: usize,
}

/// Chunk and lane of contact `i`.
#[inline(always)]
fn at(i: usize) -> (usize, usize) {
    (i / W, i % W)
}

impl<const D: usize> Blocks<D> {
    /// No blocks, capacity kept.
    pub fn clear(&mut self) {
        self.chunks.clear();
        self.len = 0;
    }

    /// Adds a block (a fresh chunk every W blocks).
    pub fn push(&mut self) {
        if self.len.is_multiple_of(W) {
            self.chunks.push(BlockChunk::default());
        }
        self.len += 1;
    }

    /// Sets contact `i`'s internal contact matrix.
    pub fn set_a(&mut self, i: usize, a: &SMatrix<f64, 6, D>) {
        let (c, l) = at(i);
        let ch = &mut self.chunks[c];
        for r in 0..6 {
            for j in 0..D {
                ch.a[r][j].0[l] = a[(r, j)];
            }
        }
    }

    /// Sets contact `i`'s block: `h` with any local scalar eliminated, the local scalar's
    /// terms, and for a shared scalar (q_i, h_ss,i, an optional stable Schur contribution).
    pub fn set_block(
        &mut self,
        i: usize,
        h: &SMatrix<f64, D, D>,
        local: Option<Local<D>>,
        shared: Option<(&SVector<f64, D>, f64, Option<f64>)>,
    ) {
        let (c, l) = at(i);
        let ch = &mut self.chunks[c];
        for a in 0..D {
            for b in 0..D {
                ch.h[a][b].0[l] = h[(a, b)];
            }
        }
        if let Some(loc) = local {
            for j in 0..D {
                ch.hfu[j].0[l] = loc.hfu[j];
            }
            ch.huu.0[l] = loc.huu;
        }
        if let Some((q, hss, schur)) = shared {
            for j in 0..D {
                ch.q[j].0[l] = q[j];
            }
            ch.hss.0[l] = schur.unwrap_or(hss);
            ch.schur_given.set(l, schur.is_some());
        }
    }

    /// Sets contact `i`'s right-hand side (b_i, and b_u for a local scalar).
    pub fn set_rhs(&mut self, i: usize, b: &SVector<f64, D>, bu: f64) {
        let (c, l) = at(i);
        let ch = &mut self.chunks[c];
        for j in 0..D {
            ch.rho[j].0[l] = b[j];
        }
        ch.bu.0[l] = bu;
    }

    /// Contact `i`'s block step dx_i.
    pub fn dx(&self, i: usize) -> SVector<f64, D> {
        let (c, l) = at(i);
        SVector::from_fn(|j, _| self.chunks[c].dx[j].0[l])
    }

    /// Contact `i`'s local step du_i.
    pub fn du(&self, i: usize) -> f64 {
        let (c, l) = at(i);
        self.chunks[c].du.0[l]
    }

    /// Factors every block set with [`Blocks::set_block`] (Cholesky, with a regularised
    /// scalar factorisation for a lane whose block roundoff made indefinite), then forms the
    /// sums of the reduced system. False if a block cannot be factored.
    pub fn factor(&mut self, isa: Isa, shared: bool, local: bool, sums: &mut ReducedSums) -> bool {
        isa.run(FactorKernel {
            blocks: self,
            shared,
            local,
            from_h: true,
            sums,
        })
    }

    /// Forward solves of the right-hand sides set with [`Blocks::set_rhs`].
    pub fn forward(&mut self, isa: Isa, shared: bool, local: bool, sums: &mut RhsSums) {
        isa.run(ForwardKernel {
            blocks: self,
            shared,
            local,
            sums,
        });
    }

    /// Back substitution of every block's step from (ds, dν).
    pub fn back(&mut self, isa: Isa, ds: f64, dnu: &Vector6<f64>, shared: bool, local: bool) {
        isa.run(BackKernel {
            blocks: self,
            ds,
            dnu,
            shared,
            local,
        });
    }
}

/// Cholesky of every lane's block; failing lanes flagged.
#[inline(always)]
fn cholesky_lanes<const D: usize>(h: &[[F; D]; D]) -> ([[F; D]; D], Mask) {
    let mut l = [[F::zero(); D]; D];
    let mut bad = Mask::default();
    for j in 0..D {
        let mut d = h[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        // Also catches NaN pivots.
        bad = bad.or(d.gt(F::zero()).not());
        let d = d.sqrt();
        l[j][j] = d;
        let inv = 1.0 / d;
        for i in j + 1..D {
            let mut s = h[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv;
        }
    }
    (l, bad)
}

/// Y = A L⁻ᵀ column by column: y_i = (a_i − Σ_{k<i} l_ik y_k)/l_ii.
#[inline(always)]
fn y_columns<const D: usize>(l: &[[F; D]; D], a: &[[F; D]; 6]) -> [[F; 6]; D] {
    let mut y = [[F::zero(); 6]; D];
    for i in 0..D {
        let mut col: [F; 6] = std::array::from_fn(|r| a[r][i]);
        for k in 0..i {
            let lik = l[i][k];
            for r in 0..6 {
                col[r] -= lik * y[k][r];
            }
        }
        let inv = 1.0 / l[i][i];
        for c in col.iter_mut() {
            *c *= inv;
        }
        y[i] = col;
    }
    y
}

/// Solves L x = b in place.
#[inline(always)]
fn forward_lanes<const D: usize>(l: &[[F; D]; D], b: &mut [F; D]) {
    for i in 0..D {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

/// Solves Lᵀ x = b in place.
#[inline(always)]
fn backward_lanes<const D: usize>(l: &[[F; D]; D], b: &mut [F; D]) {
    for i in (0..D).rev() {
        let mut s = b[i];
        for k in i + 1..D {
            s -= l[k][i] * b[k];
        }
        b[i] = s / l[i][i];
    }
}

struct FactorKernel<'a, const D: usize> {
    blocks: &'a mut Blocks<D>,
    shared: bool,
    local: bool,
    from_h: bool,
    sums: &'a mut ReducedSums,
}

impl<const D: usize> Kernel for FactorKernel<'_, D> {
    type Output = bool;

    #[inline(always)]
    fn run(self) -> bool {
        let len = self.blocks.len;
        // Sums kept lane by lane over all chunks and reduced once: a lane past the last
        // contact has A = 0 and q = 0, so it adds nothing but its Schur term (masked).

        let mut s21 = [F::zero(); 6];
        let mut sigma = F::zero();
        for (c, ch) in self.blocks.chunks.iter_mut().enumerate() {
            let n = (len - c * W).min(W);
            if self.from_h {
                let (l, bad) = cholesky_lanes(&ch.h);
                ch.l = l;
                if bad.any(n) {
                    for lane in 0..n {
                        if !bad.lane(lane) {
                            continue;
                        }
                        let h = SMatrix::<f64, D, D>::from_fn(|a, b| ch.h[a][b].0[lane]);
                        let Some(lf) = cholesky_regularised(&h) else {
                            return false;
                        };
                        for a in 0..D {
                            for b in 0..D {
                                ch.l[a][b].0[lane] = lf[(a, b)];
                            }
                        }
                    }
                }
            }
            let y = y_columns(&ch.l, &ch.a);
            for r in 0..6 {
                for q in r..6 {
                    let mut g = F::zero();
                    for yj in &y {
                        g += yj[r] * yj[q];
                    }
                    let v = g.sum(n);
                    self.sums.s22[(r, q)] += v;
                    if q != r {
                        self.sums.s22[(q, r)] += v;
                    }
                }
            }
            if self.shared {
                if self.from_h {
                    let mut z = ch.q;
                    forward_lanes(&ch.l, &mut z);
                    ch.z = z;
                }
                let mut ztz = F::zero();
                for zj in &ch.z {
                    ztz += *zj * *zj;
                }
                for r in 0..6 {
                    for (yj, zj) in y.iter().zip(&ch.z) {
                        s21[r] += yj[r] * *zj;
                    }
                }
                let schur = F::select(ch.schur_given, ch.hss, ch.hss - ztz);
                let active = Mask::first(n);
                sigma += F::select(active, schur, F::zero());
            }
            if self.local {
                ch.inv_huu = 1.0 / ch.huu;
            }
            ch.y = y;
        }
        for r in 0..6 {
            self.sums.s21[r] += s21[r].sum(W);
        }
        self.sums.sigma += sigma.sum(W);
        true
    }
}

struct ForwardKernel<'a, const D: usize> {
    blocks: &'a mut Blocks<D>,
    shared: bool,
    local: bool,
    sums: &'a mut RhsSums,
}

impl<const D: usize> Kernel for ForwardKernel<'_, D> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let len = self.blocks.len;
        for (c, ch) in self.blocks.chunks.iter_mut().enumerate() {
            let n = (len - c * W).min(W);
            let mut r = ch.rho;
            if self.local {
                let k = ch.bu * ch.inv_huu;
                for j in 0..D {
                    r[j] -= ch.hfu[j] * k;
                }
            }
            forward_lanes(&ch.l, &mut r);
            for row in 0..6 {
                let mut s = F::zero();
                for (yj, rj) in ch.y.iter().zip(&r) {
                    s += yj[row] * *rj;
                }
                self.sums.yrho[row] += s.sum(n);
            }
            if self.shared {
                let mut s = F::zero();
                for (zj, rj) in ch.z.iter().zip(&r) {
                    s += *zj * *rj;
                }
                self.sums.zrho += s.sum(n);
            }
            ch.rho = r;
        }
    }
}

struct BackKernel<'a, const D: usize> {
    blocks: &'a mut Blocks<D>,
    ds: f64,
    dnu: &'a Vector6<f64>,
    shared: bool,
    local: bool,
}

impl<const D: usize> Kernel for BackKernel<'_, D> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let dnu: [f64; 6] = std::array::from_fn(|r| self.dnu[r]);
        for ch in self.blocks.chunks.iter_mut() {
            let mut v = ch.rho;
            for (j, vj) in v.iter_mut().enumerate() {
                let mut t = F::zero();
                for (r, &d) in dnu.iter().enumerate() {
                    t += ch.y[j][r] * d;
                }
                *vj -= t;
                if self.shared {
                    *vj -= ch.z[j] * self.ds;
                }
            }
            backward_lanes(&ch.l, &mut v);
            ch.dx = v;
            if self.local {
                let mut t = F::zero();
                for (h, x) in ch.hfu.iter().zip(&v) {
                    t += *h * *x;
                }
                ch.du = (ch.bu - t) / ch.huu;
            }
        }
    }
}

/// A factor L (lower triangular) with L Lᵀ equal to the reduced 6×6 matrix: from a Cholesky
/// factorisation of the formed matrix, or from a QR factorisation of rows whose Gram the
/// matrix is (L = Rᵀ).
#[derive(Clone, Debug)]
struct Factor6 {
    l: Matrix6<f64>,
    /// L by rows (for the triangular solves) and 1 / L's diagonal.
    rows: [[f64; 6]; 6],
    inv_diag: [f64; 6],
    /// Whether it came from the formed matrix (its pivots then tell whether it lost
    /// accuracy).
    formed: bool,
}

impl Factor6 {
    fn new(l: Matrix6<f64>, formed: bool) -> Self {
        Self {
            rows: std::array::from_fn(|i| std::array::from_fn(|k| l[(i, k)])),
            inv_diag: std::array::from_fn(|k| 1.0 / l[(k, k)]),
            l,
            formed,
        }
    }
}

/// An upper-triangular R with RᵀR = Σ vvᵀ over the rows v added, built by Givens rotations
/// without forming the sum, so that directions with singular values down to 1e-16 of the
/// largest keep their accuracy.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RowTriangle {
    pub r: Matrix6<f64>,
}

impl Default for RowTriangle {
    fn default() -> Self {
        Self {
            r: Matrix6::zeros(),
        }
    }
}

impl RowTriangle {
    /// Rotates the row `v` into R.
    pub fn add(&mut self, mut v: Vector6<f64>) {
        let r = &mut self.r;
        for k in 0..6 {
            if v[k] == 0.0 {
                continue;
            }
            let (a, b) = (r[(k, k)], v[k]);
            let h = a.hypot(b);
            let (c, s) = (a / h, b / h);
            r[(k, k)] = h;
            for j in k + 1..6 {
                let (x, y) = (r[(k, j)], v[j]);
                r[(k, j)] = c * x + s * y;
                v[j] = c * y - s * x;
            }
        }
    }

    /// Adds a unit row (scaled by the mask's root) for each null direction of `null_mask`.
    pub fn add_null_rows(&mut self, null_mask: &Vector6<f64>) {
        for k in 0..6 {
            if null_mask[k] != 0.0 {
                let mut e = Vector6::zeros();
                e[k] = null_mask[k].sqrt();
                self.add(e);
            }
        }
    }

    /// An x with RᵀR x = b, taking x_i = 0 where the pivot r_ii is at most `min_pivot`
    /// times the largest (a direction no row reaches, up to roundoff: the part of b along it
    /// is left unsolved, not blown up); None if the result is not finite.
    pub fn solve(&self, b: &Vector6<f64>, min_pivot: f64) -> Option<Vector6<f64>> {
        let r = &self.r;
        let largest = (0..6).fold(0.0_f64, |m, i| m.max(r[(i, i)].abs()));
        let kept: [bool; 6] = std::array::from_fn(|i| r[(i, i)].abs() > min_pivot * largest);
        let mut x = *b;
        for i in 0..6 {
            let mut s = x[i];
            for k in 0..i {
                s -= r[(k, i)] * x[k];
            }
            x[i] = if kept[i] { s / r[(i, i)] } else { 0.0 };
        }
        for i in (0..6).rev() {
            let mut s = x[i];
            for k in i + 1..6 {
                s -= r[(i, k)] * x[k];
            }
            x[i] = if kept[i] { s / r[(i, i)] } else { 0.0 };
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// The factorised reduced system: a factor of S22 + s21 s21ᵀ/s11 and the shared scalar's
/// Schur complement s11.
#[derive(Clone, Debug)]
pub(crate) struct ReducedFactor {
    factor: Factor6,
    s11: f64,
    s21: Vector6<f64>,
}

/// A Cholesky factor whose pivots span more than this ratio has lost the small ones to
/// roundoff (the formed matrix has condition number beyond 1e16).
pub(crate) const PIVOT_RATIO_MIN: f64 = 1e-6;

impl ReducedFactor {
    /// The shared scalar's Schur complement s11 from the block sums and `shared_own`, the
    /// shared scalar's own diagonal term (None when there is no shared scalar).
    fn s11(sums: &ReducedSums, shared_own: Option<f64>) -> Option<f64> {
        let s11 = match shared_own {
            Some(own) => own + sums.sigma,
            None => 1.0,
        };
        (!s11.is_nan() && s11 > 0.0).then_some(s11)
    }

    /// Factors the reduced system from the block sums. `shared_own` is the shared scalar's own
    /// diagonal term (its terms outside every block), None when there is no shared scalar;
    /// `null_mask` is 1 on equilibrium rows no contact acts on. None if the reduced matrix is
    /// not positive definite (or not finite).
    pub fn new(
        sums: &ReducedSums,
        shared_own: Option<f64>,
        null_mask: &Vector6<f64>,
    ) -> Option<Self> {
        let s11 = Self::s11(sums, shared_own)?;
        let mut m = sums.s22 + sums.s21 * sums.s21.transpose() / s11;
        for k in 0..6 {
            m[(k, k)] += null_mask[k];
        }
        let l = cholesky6_regularised(m)?;
        Some(Self {
            factor: Factor6::new(l, true),
            s11,
            s21: sums.s21,
        })
    }

    /// Whether the factor's pivots say the formed matrix was too ill-conditioned for its
    /// small directions to survive (then [`ReducedFactor::from_rows`] is the accurate way).
    pub fn lost_accuracy(&self) -> bool {
        if !self.factor.formed {
            return false;
        }
        let l = &self.factor.l;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for k in 0..6 {
            lo = lo.min(l[(k, k)].abs());
            hi = hi.max(l[(k, k)].abs());
        }
        lo.is_nan() || lo < PIVOT_RATIO_MIN * hi
    }

    /// Factors the reduced system from rows whose Gram matrix it is: every block's columns
    /// of Y_i = A_i L_i⁻ᵀ (`rows`), the shared scalar's row s21/√s11 and a unit row per null
    /// direction, by Givens rotations into a triangular R — without forming the matrix, so
    /// directions with singular values down to 1e-16 of the largest keep their accuracy.
    pub fn from_rows(
        sums: &ReducedSums,
        shared_own: Option<f64>,
        null_mask: &Vector6<f64>,
        rows: impl Iterator<Item = Vector6<f64>>,
    ) -> Option<Self> {
        let s11 = Self::s11(sums, shared_own)?;
        let mut tri = RowTriangle::default();
        for row in rows {
            tri.add(row);
        }
        if shared_own.is_some() {
            tri.add(sums.s21 / s11.sqrt());
        }
        tri.add_null_rows(null_mask);
        let r = tri.r;
        if (0..6).any(|k| !(r[(k, k)] > 0.0 && r[(k, k)].is_finite())) {
            return None;
        }
        Some(Self {
            factor: Factor6::new(r.transpose(), false),
            s11,
            s21: sums.s21,
        })
    }

    /// The factor's parts for a lane of the problem-per-lane engine: L by rows, 1 / L's
    /// diagonal, s11 and s21.
    pub fn parts(&self) -> (&[[f64; 6]; 6], &[f64; 6], f64, &Vector6<f64>) {
        (
            &self.factor.rows,
            &self.factor.inv_diag,
            self.s11,
            &self.s21,
        )
    }

    /// Solves (L Lᵀ) x = b.
    fn solve6(&self, b: &Vector6<f64>) -> Vector6<f64> {
        let (l, inv) = (&self.factor.rows, &self.factor.inv_diag);
        let mut x: [f64; 6] = (*b).into();
        for i in 0..6 {
            let mut s = x[i];
            for k in 0..i {
                s -= l[i][k] * x[k];
            }
            x[i] = s * inv[i];
        }
        for i in (0..6).rev() {
            let mut s = x[i];
            for k in i + 1..6 {
                s -= l[k][i] * x[k];
            }
            x[i] = s * inv[i];
        }
        x.into()
    }

    /// The shared step ds and the multiplier step dν for a right-hand side whose block parts
    /// are summed in `rhs`, with shared part `b_s` and equilibrium part `b_p`. None if the
    /// result is not finite.
    pub fn solve(
        &self,
        rhs: &RhsSums,
        b_s: f64,
        b_p: &Vector6<f64>,
        shared: bool,
    ) -> Option<(f64, Vector6<f64>)> {
        let b1 = b_s - rhs.zrho;
        let r = (rhs.yrho - b_p) - self.s21 * (b1 / self.s11);
        let dnu = self.solve6(&r);
        let ds = if shared {
            (b1 + self.s21.dot(&dnu)) / self.s11
        } else {
            0.0
        };
        (ds.is_finite() && dnu.iter().all(|x| x.is_finite())).then_some((ds, dnu))
    }
}

/// First relative diagonal shift [`cholesky6_regularised`] tries, and how many times it grows
/// tenfold.
const REDUCED_SHIFT: f64 = 1e-15;
const REDUCED_RETRIES: usize = 8;

/// Cholesky of the 6×6 reduced matrix, or, when roundoff has made it numerically indefinite
/// (its condition number beyond 1e16, as at the very end of an interior-point solve), of the
/// matrix plus a small diagonal shift relative to its largest diagonal entry. The shifted
/// factor gives an inexact step, which iterative refinement or the next iteration corrects.
fn cholesky6_regularised(m: Matrix6<f64>) -> Option<Matrix6<f64>> {
    if let Some(l) = cholesky(&m) {
        return Some(l);
    }
    let top = (0..6).map(|k| m[(k, k)]).fold(0.0f64, f64::max);
    if !(top > 0.0 && top.is_finite()) {
        return None;
    }
    let mut shift = REDUCED_SHIFT * top;
    for _ in 0..REDUCED_RETRIES {
        let mut shifted = m;
        for k in 0..6 {
            shifted[(k, k)] += shift;
        }
        if let Some(l) = cholesky(&shifted) {
            return Some(l);
        }
        shift *= 10.0;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A deterministic pseudo-random number in [−1, 1).
    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    struct Case {
        h: Vec<SMatrix<f64, 3, 3>>,
        a: Vec<SMatrix<f64, 6, 3>>,
        q: Vec<SVector<f64, 3>>,
        hss: Vec<f64>,
        b: Vec<SVector<f64, 3>>,
        b_s: f64,
        b_p: Vector6<f64>,
    }

    fn case(m: usize, seed: &mut u64) -> Case {
        let mut c = Case {
            h: vec![],
            a: vec![],
            q: vec![],
            hss: vec![],
            b: vec![],
            b_s: rnd(seed),
            b_p: Vector6::from_fn(|_, _| rnd(seed)),
        };
        for _ in 0..m {
            let g = SMatrix::<f64, 3, 3>::from_fn(|_, _| rnd(seed));
            let h = g * g.transpose() + SMatrix::<f64, 3, 3>::identity() * 0.5;
            let q = SVector::<f64, 3>::from_fn(|_, _| 0.3 * rnd(seed));
            // h_ss,i large enough that the shared scalar's Schur complement is positive.
            let hss = 2.0 + q.dot(&(h.try_inverse().unwrap() * q));
            c.h.push(h);
            c.a.push(SMatrix::from_fn(|_, _| rnd(seed)));
            c.q.push(q);
            c.hss.push(hss);
            c.b.push(SVector::from_fn(|_, _| rnd(seed)));
        }
        c
    }

    /// The block elimination's step for `c` (shared scalar), with instruction set `isa`.
    fn structured(c: &Case, isa: Isa) -> (Vec<SVector<f64, 3>>, f64, Vector6<f64>) {
        let m = c.h.len();
        let mut blocks = Blocks::<3>::default();
        for i in 0..m {
            blocks.push();
            blocks.set_a(i, &c.a[i]);
            blocks.set_block(i, &c.h[i], None, Some((&c.q[i], c.hss[i], None)));
            blocks.set_rhs(i, &c.b[i], 0.0);
        }
        let mut sums = ReducedSums::zero();
        assert!(blocks.factor(isa, true, false, &mut sums));
        let reduced = ReducedFactor::new(&sums, Some(0.0), &Vector6::zeros()).unwrap();
        let mut rhs = RhsSums::zero();
        blocks.forward(isa, true, false, &mut rhs);
        let (ds, dnu) = reduced.solve(&rhs, c.b_s, &c.b_p, true).unwrap();
        blocks.back(isa, ds, &dnu, true, false);
        ((0..m).map(|i| blocks.dx(i)).collect(), ds, dnu)
    }

    #[test]
    fn lane_elimination_solves_the_block_arrow_system_for_every_chunk_fill() {
        let mut seed = 7;
        // Two contacts already span the six equilibrium rows; up to nine fill every lane
        // count of a chunk, and three chunks.
        for m in 2..=9 {
            let c = case(m, &mut seed);
            let (dx, ds, dnu) = structured(&c, Isa::detect());
            // Every instruction set gives the same bits.
            let (dx0, ds0, dnu0) = structured(&c, Isa::baseline());
            assert_eq!(ds.to_bits(), ds0.to_bits());
            assert_eq!(dnu, dnu0);
            assert_eq!(dx, dx0);
            // And the step solves the system written out densely: H_i dx_i + q_i ds + A_iᵀ dν
            // = b_i, Σ q_iᵀ dx_i + h_ss ds = b_s, Σ A_i dx_i = b_p.
            let n = 3 * m + 1 + 6;
            let (s_at, nu_at) = (3 * m, 3 * m + 1);
            let mut k = DMatrix::<f64>::zeros(n, n);
            let mut rhs = DVector::<f64>::zeros(n);
            let mut hss_total = 0.0;
            for i in 0..m {
                let o = 3 * i;
                k.view_mut((o, o), (3, 3)).copy_from(&c.h[i]);
                k.view_mut((o, s_at), (3, 1)).copy_from(&c.q[i]);
                k.view_mut((s_at, o), (1, 3)).copy_from(&c.q[i].transpose());
                k.view_mut((o, nu_at), (3, 6))
                    .copy_from(&c.a[i].transpose());
                k.view_mut((nu_at, o), (6, 3)).copy_from(&c.a[i]);
                rhs.rows_mut(o, 3).copy_from(&c.b[i]);
                hss_total += c.hss[i];
            }
            k[(s_at, s_at)] = hss_total;
            rhs[s_at] = c.b_s;
            rhs.rows_mut(nu_at, 6).copy_from(&c.b_p);
            let mut x = DVector::<f64>::zeros(n);
            for i in 0..m {
                x.rows_mut(3 * i, 3).copy_from(&dx[i]);
            }
            x[s_at] = ds;
            x.rows_mut(nu_at, 6).copy_from(&dnu);
            let r = (&k * x - &rhs).norm() / rhs.norm();
            assert!(r < 1e-12, "M = {m}: residual {r:e}");
        }
    }
}
