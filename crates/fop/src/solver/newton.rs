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

use nalgebra::{Cholesky, Matrix6, SMatrix, SVector, U6, Vector6};

use crate::dense::{
    add_gram, backward, cholesky_regularised, columns_times, forward, forward_columns,
};

/// One contact's share of the factorised KKT matrix, and its part of the current solve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockFactor<const D: usize> {
    /// Cholesky factor of the block H_i (local scalar eliminated).
    pub l: SMatrix<f64, D, D>,
    /// Y = A_i L⁻ᵀ = (L⁻¹A_iᵀ)ᵀ: each column a contiguous 6-vector, so the loops over it
    /// vectorise.
    pub y: SMatrix<f64, 6, D>,
    /// L⁻¹ q_i (coupling with the shared scalar).
    pub z: SVector<f64, D>,
    /// Coupling of the forces with the local scalar, ∂²/∂f∂u.
    pub hfu: SVector<f64, D>,
    /// The local scalar's diagonal entry ∂²/∂u², and its inverse.
    pub huu: f64,
    pub inv_huu: f64,
    /// L⁻¹ b_i of the current right-hand side (local scalar eliminated).
    pub rho: SVector<f64, D>,
    /// The local scalar's right-hand side b_u.
    pub bu: f64,
    /// The solution: block step dx_i and local step du_i.
    pub dx: SVector<f64, D>,
    pub du: f64,
}

impl<const D: usize> Default for BlockFactor<D> {
    fn default() -> Self {
        Self {
            l: SMatrix::identity(),
            y: SMatrix::zeros(),
            z: SVector::zeros(),
            hfu: SVector::zeros(),
            huu: 1.0,
            inv_huu: 1.0,
            rho: SVector::zeros(),
            bu: 0.0,
            dx: SVector::zeros(),
            du: 0.0,
        }
    }
}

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

impl<const D: usize> BlockFactor<D> {
    /// Factors one block. `h` is the block matrix with any local scalar already eliminated
    /// (H_ff − h_fu h_fuᵀ/h_uu, which the caller may compute in a cancellation-free form),
    /// `local` the local scalar's terms, `q` the coupling with the shared scalar and
    /// `schur` this block's contribution h_ss,i − q_iᵀH_i⁻¹q_i to the shared Schur complement
    /// (None: computed as `hss − ‖z‖²`). Returns false if the block is not positive definite.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn factor(
        &mut self,
        h: &SMatrix<f64, D, D>,
        a: &SMatrix<f64, 6, D>,
        local: Option<Local<D>>,
        shared: Option<(&SVector<f64, D>, f64)>,
        schur: impl FnOnce() -> Option<f64>,
        sums: &mut ReducedSums,
    ) -> bool {
        let Some(l) = cholesky_regularised(h) else {
            return false;
        };
        let mut y = *a;
        forward_columns(&l, &mut y);
        add_gram(&mut sums.s22, &y);
        if let Some((q, hss)) = shared {
            let mut z = SMatrix::<f64, D, 1>::from(*q);
            forward(&l, &mut z);
            sums.s21 += columns_times(&y, &z);
            let ztz = z.norm_squared();
            sums.sigma += schur().unwrap_or(hss - ztz);
            self.z = z;
        }
        if let Some(loc) = local {
            self.hfu = loc.hfu;
            self.huu = loc.huu;
            self.inv_huu = 1.0 / loc.huu;
        }
        self.l = l;
        self.y = y;
        true
    }

    /// Takes a block factorised elsewhere: `l` its Cholesky factor (local scalar eliminated),
    /// `local` the local scalar's terms, `shared` the product L⁻¹q_i and this block's Schur
    /// complement contribution. False if `l` has a zero or non-finite diagonal.
    #[inline(always)]
    pub fn set_factor(
        &mut self,
        l: &SMatrix<f64, D, D>,
        a: &SMatrix<f64, 6, D>,
        local: Option<Local<D>>,
        shared: Option<(&SVector<f64, D>, f64)>,
        sums: &mut ReducedSums,
    ) -> bool {
        for k in 0..D {
            let d = l[(k, k)];
            if d == 0.0 || !d.is_finite() {
                return false;
            }
        }
        let mut y = *a;
        forward_columns(l, &mut y);
        add_gram(&mut sums.s22, &y);
        if let Some((z, schur)) = shared {
            sums.s21 += columns_times(&y, z);
            sums.sigma += schur;
            self.z = *z;
        }
        if let Some(loc) = local {
            self.hfu = loc.hfu;
            self.huu = loc.huu;
            self.inv_huu = 1.0 / loc.huu;
        }
        self.l = *l;
        self.y = y;
        true
    }

    /// Forward solve of this block's right-hand side (b_i, and b_u for a local scalar).
    #[inline(always)]
    pub fn forward_rhs(
        &mut self,
        b: &SVector<f64, D>,
        bu: f64,
        shared: bool,
        local: bool,
        sums: &mut RhsSums,
    ) {
        let mut r = *b;
        if local {
            r -= self.hfu * (bu * self.inv_huu);
            self.bu = bu;
        }
        let mut rho = SMatrix::<f64, D, 1>::from(r);
        forward(&self.l, &mut rho);
        sums.yrho += columns_times(&self.y, &rho);
        if shared {
            sums.zrho += self.z.dot(&rho);
        }
        self.rho = rho;
    }

    /// dx_i = L⁻ᵀ(ρ_i − z_i ds − Y_iᵀ dν), and du_i = (b_u − h_fuᵀ dx_i)/h_uu.
    #[inline(always)]
    pub fn back_substitute(&mut self, ds: f64, dnu: &Vector6<f64>, shared: bool, local: bool) {
        let mut v = self.rho - self.y.tr_mul(dnu);
        if shared {
            v -= self.z * ds;
        }
        backward(&self.l, &mut v);
        self.dx = v;
        if local {
            self.du = (self.bu - self.hfu.dot(&self.dx)) / self.huu;
        }
    }
}

/// A factor L (lower triangular) with L Lᵀ equal to the reduced 6×6 matrix.
#[derive(Clone, Debug)]
enum Factor6 {
    /// From a Cholesky factorisation of the formed matrix.
    Cholesky(Cholesky<f64, U6>),
    /// From a QR factorisation of the rows whose Gram is the matrix (L = Rᵀ).
    Rows(Matrix6<f64>),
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
const PIVOT_RATIO_MIN: f64 = 1e-6;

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
        let chol = cholesky6_regularised(m)?;
        Some(Self {
            factor: Factor6::Cholesky(chol),
            s11,
            s21: sums.s21,
        })
    }

    /// Whether the factor's pivots say the formed matrix was too ill-conditioned for its
    /// small directions to survive (then [`ReducedFactor::from_rows`] is the accurate way).
    pub fn lost_accuracy(&self) -> bool {
        let Factor6::Cholesky(c) = &self.factor else {
            return false;
        };
        let l = c.l_dirty();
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
        let mut r = Matrix6::<f64>::zeros();
        let mut add = |mut v: Vector6<f64>| {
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
        };
        for row in rows {
            add(row);
        }
        if shared_own.is_some() {
            add(sums.s21 / s11.sqrt());
        }
        for k in 0..6 {
            if null_mask[k] != 0.0 {
                let mut e = Vector6::zeros();
                e[k] = null_mask[k].sqrt();
                add(e);
            }
        }
        if (0..6).any(|k| !(r[(k, k)] > 0.0 && r[(k, k)].is_finite())) {
            return None;
        }
        Some(Self {
            factor: Factor6::Rows(r.transpose()),
            s11,
            s21: sums.s21,
        })
    }

    /// Solves (L Lᵀ) x = b.
    fn solve6(&self, b: &Vector6<f64>) -> Vector6<f64> {
        match &self.factor {
            Factor6::Cholesky(c) => c.solve(b),
            Factor6::Rows(l) => {
                let mut x = *b;
                for i in 0..6 {
                    let mut s = x[i];
                    for k in 0..i {
                        s -= l[(i, k)] * x[k];
                    }
                    x[i] = s / l[(i, i)];
                }
                for i in (0..6).rev() {
                    let mut s = x[i];
                    for k in i + 1..6 {
                        s -= l[(k, i)] * x[k];
                    }
                    x[i] = s / l[(i, i)];
                }
                x
            }
        }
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
fn cholesky6_regularised(m: Matrix6<f64>) -> Option<Cholesky<f64, U6>> {
    if let Some(c) = m.cholesky() {
        return Some(c);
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
        if let Some(c) = shifted.cholesky() {
            return Some(c);
        }
        shift *= 10.0;
    }
    None
}
