//! The contacts of one model, their iterates, and the per-contact half of the O(M) Newton step.
//!
//! A problem holds one group per contact model (point, soft), each monomorphised over its
//! dimension D, so a problem of point contacts only runs the 3×3 loop and nothing else. All
//! storage is sized at setup; nothing here allocates after [`Group::push`].

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::model::{ContactModel, NORMAL};
use crate::objective::{Bounds, Mode};

/// Per-contact Newton scratch: the Cholesky factor L of the (reduced) block Hessian and the
/// products L⁻¹A_iᵀ (stored transposed, as A_i L⁻ᵀ), L⁻¹q_i, L⁻¹r_i the 6×6 system is
/// built from (§V).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scratch<const D: usize> {
    pub l: SMatrix<f64, D, D>,
    /// Y = A_i L⁻ᵀ = (L⁻¹A_iᵀ)ᵀ: each column a contiguous 6-vector, so the loops over it
    /// vectorise.
    pub y: SMatrix<f64, 6, D>,
    pub z: SVector<f64, D>,
    pub rho: SVector<f64, D>,
    pub df: SVector<f64, D>,
    pub du: f64,
    pub hfu: SVector<f64, D>,
    pub huu: f64,
    pub ru: f64,
    /// Gradient of t·c + φ with respect to f_i (for the line search slope).
    pub g: SVector<f64, D>,
}

impl<const D: usize> Default for Scratch<D> {
    fn default() -> Self {
        Self {
            l: SMatrix::zeros(),
            y: SMatrix::zeros(),
            z: SVector::zeros(),
            rho: SVector::zeros(),
            df: SVector::zeros(),
            du: 0.0,
            hfu: SVector::zeros(),
            huu: 1.0,
            ru: 0.0,
            g: SVector::zeros(),
        }
    }
}

/// Sums over contacts that the reduced 7×7 system and the residual need.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Reduced {
    pub s22: Matrix6<f64>,
    pub s21: Vector6<f64>,
    pub xtrho: Vector6<f64>,
    pub ztz: f64,
    pub ztrho: f64,
    pub gs: f64,
    pub hss: f64,
    /// Σ of the blocks' Schur complements ∂²/∂s² − qᵀH⁻¹q (shared scalar).
    pub sigma: f64,
    pub af: Vector6<f64>,
    pub res2: f64,
}

impl Reduced {
    pub fn zero() -> Self {
        Self {
            s22: Matrix6::zeros(),
            s21: Vector6::zeros(),
            xtrho: Vector6::zeros(),
            ztz: 0.0,
            ztrho: 0.0,
            gs: 0.0,
            hss: 0.0,
            sigma: 0.0,
            af: Vector6::zeros(),
            res2: 0.0,
        }
    }
}

/// Sums over contacts a residual evaluation needs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Residual {
    pub gs: f64,
    pub af: Vector6<f64>,
    pub res2: f64,
}

impl Residual {
    pub fn zero() -> Self {
        Self {
            gs: 0.0,
            af: Vector6::zeros(),
            res2: 0.0,
        }
    }
}

/// Per-contact dual quantities at a dual point (v, α, β), summed.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DualParts {
    /// Σ (β_i min_i − α_i max_i).
    pub bound_term: f64,
    /// Σ dist(y_i', K_i*).
    pub sum_dist: f64,
    /// max dist(y_i', K_i*).
    pub max_dist: f64,
    /// Σ dist(y_i', K_i*)².
    pub sum_dist2: f64,
    /// Σ λ_min(y_i') (normal shift into K*).
    pub sum_shift: f64,
    /// Σ ‖y_i'‖.
    pub sum_norm: f64,
    /// Σ (α_i + β_i + y'_z,i): phase I dual terms.
    pub phase1_terms: f64,
}

/// Objective values of the current forces.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Values {
    pub max_norm: f64,
    pub sum_norm: f64,
    pub sum_sq: f64,
    pub max_fz: f64,
}

/// Lower-triangular Cholesky factor of a small SPD matrix, or None if it is not SPD.
#[inline(always)]
pub(crate) fn cholesky<const D: usize>(m: &SMatrix<f64, D, D>) -> Option<SMatrix<f64, D, D>> {
    let mut l = SMatrix::<f64, D, D>::zeros();
    for j in 0..D {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        // Also rejects NaN pivots.
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        let inv = 1.0 / d;
        for i in j + 1..D {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s * inv;
        }
    }
    Some(l)
}

/// Cholesky factor of `m`, or, when roundoff has made `m` numerically indefinite, of `m`
/// plus a diagonal shift relative to
/// its largest diagonal entry, grown until the factorisation succeeds. (A contact 1e-8 of
/// its force from the cone boundary has a barrier Hessian with condition number ≈ 1e16:
/// explicitly formed, it is indefinite to roundoff.) The shifted system
/// gives an inexact Newton step; the line search and the dual bound (valid for any ν) do
/// not depend on its exactness. None if `m` has a NaN or a non-positive diagonal.
#[inline(always)]
pub(crate) fn cholesky_regularised<const D: usize>(
    m: &SMatrix<f64, D, D>,
) -> Option<SMatrix<f64, D, D>> {
    if let Some(l) = cholesky(m) {
        return Some(l);
    }
    let mut top = 0.0f64;
    for k in 0..D {
        let d = m[(k, k)];
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        top = top.max(d);
    }
    let mut shift = CHOLESKY_SHIFT * top;
    for _ in 0..CHOLESKY_RETRIES {
        let mut shifted = *m;
        for k in 0..D {
            shifted[(k, k)] += shift;
        }
        if let Some(l) = cholesky(&shifted) {
            return Some(l);
        }
        shift *= 10.0;
    }
    None
}

/// First relative diagonal shift [`cholesky_regularised`] tries, and how many times it
/// grows it tenfold.
const CHOLESKY_SHIFT: f64 = 1e-16;
const CHOLESKY_RETRIES: usize = 8;

/// Solves L y = b in place for every column of b.
#[inline(always)]
pub(crate) fn forward<const D: usize, const C: usize>(
    l: &SMatrix<f64, D, D>,
    b: &mut SMatrix<f64, D, C>,
) {
    for c in 0..C {
        for i in 0..D {
            let mut s = b[(i, c)];
            for k in 0..i {
                s -= l[(i, k)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// Solves Y Lᵀ = B in place (Y = B L⁻ᵀ, i.e. Yᵀ = L⁻¹Bᵀ) for a 6×D matrix B. It works on
/// whole columns, which are contiguous, so the compiler vectorises it; each entry sees the
/// same operations in the same order as [`forward`] on Bᵀ.
#[inline(always)]
fn forward_columns<const D: usize>(l: &SMatrix<f64, D, D>, b: &mut SMatrix<f64, 6, D>) {
    let cols = &mut b.data.0;
    for i in 0..D {
        let mut s = cols[i];
        for k in 0..i {
            let lik = l[(i, k)];
            for r in 0..6 {
                s[r] -= lik * cols[k][r];
            }
        }
        let d = l[(i, i)];
        for r in 0..6 {
            cols[i][r] = s[r] / d;
        }
    }
}

/// Adds Y Yᵀ to `m`, column by column (contiguous, so it vectorises). Entry (i, j) is
/// Σ_k y_ik y_jk summed in k order from zero, so m stays exactly symmetric.
#[inline(always)]
fn add_gram<const D: usize>(m: &mut Matrix6<f64>, y: &SMatrix<f64, 6, D>) {
    let cols = &y.data.0;
    let out = &mut m.data.0;
    for j in 0..6 {
        let mut s = [0.0; 6];
        for col in cols {
            let c = col[j];
            for r in 0..6 {
                s[r] += col[r] * c;
            }
        }
        for r in 0..6 {
            out[j][r] += s[r];
        }
    }
}

/// Y v for a 6×D matrix Y, summed over columns in order (vectorises).
#[inline(always)]
fn columns_times<const D: usize>(y: &SMatrix<f64, 6, D>, v: &SVector<f64, D>) -> Vector6<f64> {
    let cols = &y.data.0;
    let mut s = [0.0; 6];
    for (k, col) in cols.iter().enumerate() {
        let c = v[k];
        for r in 0..6 {
            s[r] += col[r] * c;
        }
    }
    Vector6::from(s)
}

/// Solves Lᵀ x = b in place.
#[inline(always)]
fn backward<const D: usize>(l: &SMatrix<f64, D, D>, b: &mut SVector<f64, D>) {
    for i in (0..D).rev() {
        let mut s = b[i];
        for k in i + 1..D {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

/// The contacts of one model.
#[derive(Clone, Debug)]
pub(crate) struct Group<C, const D: usize> {
    /// Cone parameters per contact.
    pub cones: Vec<C>,
    /// Normal-force bounds in internal units.
    pub bounds: Vec<Bounds>,
    /// Normal-force bounds in user units (max, min), ±∞ when absent.
    pub bounds_user: Vec<(f64, f64)>,
    /// Contact matrices in the user frame.
    pub a_user: Vec<SMatrix<f64, 6, D>>,
    /// Contact matrices in internal rows (T·A_user, null rows zero).
    pub a: Vec<SMatrix<f64, 6, D>>,
    /// Contact rotations R_i (columns x, y, n).
    pub rot: Vec<Matrix3<f64>>,
    /// Contact positions (user frame).
    pub pos: Vec<Vector3<f64>>,
    /// Index of each contact in the user's problem.
    pub index: Vec<usize>,
    /// Current forces (internal units).
    pub f: Vec<SVector<f64, D>>,
    /// Current local epigraph scalars.
    pub u: Vec<f64>,
    /// Forces of the last solution (internal units of that solve), for warm starts.
    pub f_prev: Vec<SVector<f64, D>>,
    /// Local epigraph slack u_i − ‖f_i‖ of the last solution, for warm starts.
    pub u_slack_prev: Vec<f64>,
    pub scratch: Vec<Scratch<D>>,
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            cones: Vec::with_capacity(n),
            bounds: Vec::with_capacity(n),
            bounds_user: Vec::with_capacity(n),
            a_user: Vec::with_capacity(n),
            a: Vec::with_capacity(n),
            rot: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            index: Vec::with_capacity(n),
            f: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            f_prev: Vec::with_capacity(n),
            u_slack_prev: Vec::with_capacity(n),
            scratch: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.cones.len()
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        index: usize,
        cone: C,
        rot: Matrix3<f64>,
        pos: Vector3<f64>,
        a_user: SMatrix<f64, 6, D>,
        max: f64,
        min: f64,
    ) {
        self.cones.push(cone);
        self.bounds.push(Bounds { max, min });
        self.bounds_user.push((max, min));
        self.a_user.push(a_user);
        self.a.push(a_user);
        self.rot.push(rot);
        self.pos.push(pos);
        self.index.push(index);
        self.f.push(SVector::zeros());
        self.u.push(0.0);
        self.f_prev.push(SVector::zeros());
        self.u_slack_prev.push(0.0);
        self.scratch.push(Scratch::default());
    }

    /// Σ A_i A_iᵀ in user rows.
    pub fn gram_user(&self) -> Matrix6<f64> {
        self.a_user
            .iter()
            .fold(Matrix6::zeros(), |g, a| g + a * a.transpose())
    }

    /// Recomputes internal contact matrices and bounds for row transform `t`, null rows
    /// `null_mask`, force scale `scale`.
    pub fn transform(&mut self, t: &Matrix6<f64>, null_mask: &Vector6<f64>, scale: f64) {
        for i in 0..self.len() {
            let mut a = t * self.a_user[i];
            for r in 0..6 {
                if null_mask[r] != 0.0 {
                    a.row_mut(r).fill(0.0);
                }
            }
            self.a[i] = a;
            let (max, min) = self.bounds_user[i];
            self.bounds[i] = Bounds {
                max: max / scale,
                min: min / scale,
            };
        }
    }

    /// Barrier parameter of cones and bounds plus `per_contact` for each contact.
    pub fn theta(&self, per_contact: f64) -> f64 {
        self.bounds
            .iter()
            .map(|b| 2.0 + b.theta() + per_contact)
            .sum()
    }

    /// Least-norm forces f_i = −A_iᵀ Λ⁺ w (AAᵀ = Λ is diagonal internally).
    pub fn set_least_norm(&mut self, lw: &Vector6<f64>) {
        for i in 0..self.len() {
            self.f[i] = -(self.a[i].transpose() * lw);
        }
    }

    /// Sets the step direction towards the least-norm forces −A_iᵀ Λ⁺ w (local scalars fixed).
    pub fn direct_to_least_norm(&mut self, lw: &Vector6<f64>) {
        for i in 0..self.len() {
            let sc = &mut self.scratch[i];
            sc.df = -(self.a[i].transpose() * lw) - self.f[i];
            sc.du = 0.0;
        }
    }

    /// Adds the least-norm correction −A_iᵀ Λ⁺ r to the forces.
    pub fn correct(&mut self, lr: &Vector6<f64>) {
        for i in 0..self.len() {
            self.f[i] -= self.a[i].transpose() * lr;
        }
    }

    /// Σ A_i f_i.
    pub fn af(&self) -> Vector6<f64> {
        let mut s = Vector6::zeros();
        for i in 0..self.len() {
            s += self.a[i] * self.f[i];
        }
        s
    }

    /// Largest phase I infeasibility: max over contacts of the shift s that makes f + s e_z
    /// lie on the cone or a bound (negative when strictly inside everything).
    pub fn phase1_violation(&self) -> f64 {
        let mut v = f64::NEG_INFINITY;
        for i in 0..self.len() {
            let f = &self.f[i];
            let c = &self.cones[i];
            let fz = f[NORMAL];
            v = v.max(c.tangential(f) / c.mu() - fz);
            let b = &self.bounds[i];
            if b.max.is_finite() {
                v = v.max(fz - b.max);
            }
            if b.min.is_finite() {
                v = v.max(b.min - fz);
            }
        }
        v
    }

    /// Pushes forces strictly inside the cone and bounds by raising f_z (and, where an upper
    /// bound forbids that, shrinking the tangential part); returns whether anything moved.
    pub fn push_inside(&mut self, margin: f64, floor: f64) -> bool {
        let mut moved = false;
        for i in 0..self.len() {
            let c = self.cones[i];
            let b = self.bounds[i];
            let f = &mut self.f[i];
            let mut lo = c.tangential(f) / c.mu() * (1.0 + margin) + floor;
            if b.min.is_finite() {
                lo = lo.max(b.min + floor);
            }
            if f[NORMAL] < lo {
                f[NORMAL] = lo;
                moved = true;
            }
            if b.max.is_finite() && f[NORMAL] >= b.max {
                let bottom = if b.min.is_finite() { b.min } else { 0.0 };
                let fz = 0.5 * (bottom + b.max);
                let tan = c.tangential(f);
                let k = if tan > 0.0 {
                    (fz * c.mu() / ((1.0 + margin) * tan)).min(1.0)
                } else {
                    1.0
                };
                for j in 0..D {
                    if j != NORMAL {
                        f[j] *= k;
                    }
                }
                f[NORMAL] = fz;
                moved = true;
            }
        }
        moved
    }

    /// Sets u_i = (1 + margin)‖f_i‖ + floor.
    pub fn init_local(&mut self, margin: f64, floor: f64) {
        for i in 0..self.len() {
            self.u[i] = (1.0 + margin) * self.f[i].norm() + floor;
        }
    }

    /// Derivatives, residual, block factorisation and reduced-system sums at the current point.
    /// Returns false if a block Hessian is not positive definite.
    pub fn assemble<K: Mode>(
        &mut self,
        nu: &Vector6<f64>,
        s: f64,
        t: f64,
        acc: &mut Reduced,
    ) -> bool {
        // Slices of one known length, so the indexing below needs no bounds checks.
        let n = self.len();
        let (cones, bounds, u) = (&self.cones[..n], &self.bounds[..n], &self.u[..n]);
        let (a_all, f_all) = (&self.a[..n], &self.f[..n]);
        let scratch = &mut self.scratch[..n];
        for i in 0..n {
            let a = &a_all[i];
            let f = &f_all[i];
            let d = K::block(&cones[i], &bounds[i], f, u[i], s, t);
            let rf = d.g + a.tr_mul(nu);
            let sc = &mut scratch[i];
            sc.g = d.g;
            let mut h = d.h;
            let mut r = rf;
            acc.res2 += rf.norm_squared();
            if K::LOCAL {
                // Eliminate the local scalar inside the block: a rank-one update.
                let inv = 1.0 / d.huu;
                h = K::local_reduced(&d, f, u[i]);
                r -= d.hfu * (d.gu * inv);
                sc.hfu = d.hfu;
                sc.huu = d.huu;
                sc.ru = d.gu;
                acc.res2 += d.gu * d.gu;
            }
            let Some(l) = cholesky_regularised(&h) else {
                return false;
            };
            let mut y = *a;
            forward_columns(&l, &mut y);
            let mut rho = SMatrix::<f64, D, 1>::from(r);
            forward(&l, &mut rho);
            add_gram(&mut acc.s22, &y);
            acc.xtrho += columns_times(&y, &rho);
            if K::SHARED {
                let mut z = SMatrix::<f64, D, 1>::from(d.q);
                forward(&l, &mut z);
                acc.s21 += columns_times(&y, &z);
                let ztz = z.norm_squared();
                acc.ztz += ztz;
                acc.ztrho += z.dot(&rho);
                acc.gs += d.gs;
                acc.hss += d.hss;
                acc.sigma += K::schur(&d, f, s).unwrap_or(d.hss - ztz);
                sc.z = z;
            }
            acc.af += a * f;
            sc.l = l;
            sc.y = y;
            sc.rho = rho;
        }
        true
    }

    /// df_i = −L⁻ᵀ(L⁻¹r_i + L⁻¹q_i ds + L⁻¹A_iᵀ dν), and du_i from the eliminated row.
    pub fn back_substitute<K: Mode>(&mut self, ds: f64, dnu: &Vector6<f64>) {
        for sc in self.scratch.iter_mut() {
            let mut v = sc.rho + sc.y.tr_mul(dnu);
            if K::SHARED {
                v += sc.z * ds;
            }
            backward(&sc.l, &mut v);
            sc.df = -v;
            if K::LOCAL {
                sc.du = -(sc.ru + sc.hfu.dot(&sc.df)) / sc.huu;
            }
        }
    }

    /// Residual sums at the trial point x + γ dx with multipliers `nu` and shared scalar `s`;
    /// None if the trial point leaves the domain.
    pub fn trial<K: Mode>(
        &self,
        gamma: f64,
        nu: &Vector6<f64>,
        s: f64,
        t: f64,
        acc: &mut Residual,
    ) -> bool {
        for i in 0..self.len() {
            let sc = &self.scratch[i];
            let f = self.f[i] + sc.df * gamma;
            let u = self.u[i] + sc.du * gamma;
            if !K::interior(&self.cones[i], &self.bounds[i], &f, u, s) {
                return false;
            }
            let d = K::block(&self.cones[i], &self.bounds[i], &f, u, s, t);
            let a = &self.a[i];
            let rf = d.g + a.transpose() * nu;
            acc.res2 += rf.norm_squared();
            if K::LOCAL {
                acc.res2 += d.gu * d.gu;
            }
            acc.gs += d.gs;
            acc.af += a * f;
        }
        true
    }

    /// Σ_i ∇_f ψᵀ df_i + ∂_u ψ du_i: the slope of t·c + φ along the step (shared part excluded).
    pub fn slope<K: Mode>(&self) -> f64 {
        let mut s = 0.0;
        for sc in &self.scratch {
            s += sc.g.dot(&sc.df);
            if K::LOCAL {
                s += sc.ru * sc.du;
            }
        }
        s
    }

    /// Σ of the blocks' ψ(x + γdx) − ψ(x) (the step must stay inside: γ < max_step).
    pub fn value_change<K: Mode>(&self, gamma: f64, s: f64, ds: f64, t: f64) -> f64 {
        let mut v = 0.0;
        for i in 0..self.len() {
            let sc = &self.scratch[i];
            v += K::value_change(
                &self.cones[i],
                &self.bounds[i],
                &self.f[i],
                &sc.df,
                self.u[i],
                sc.du,
                s,
                ds,
                t,
                gamma,
            );
        }
        v
    }

    /// Longest step along the current direction that keeps every block strictly feasible.
    pub fn max_step<K: Mode>(&self, s: f64, ds: f64) -> f64 {
        let mut g = f64::INFINITY;
        for i in 0..self.len() {
            let sc = &self.scratch[i];
            g = g.min(K::max_step(
                &self.cones[i],
                &self.bounds[i],
                &self.f[i],
                &sc.df,
                self.u[i],
                sc.du,
                s,
                ds,
            ));
        }
        g
    }

    /// Moves to x + γ dx.
    pub fn step(&mut self, gamma: f64) {
        for i in 0..self.len() {
            let sc = &self.scratch[i];
            self.f[i] += sc.df * gamma;
            self.u[i] += sc.du * gamma;
        }
    }

    /// Dual quantities at v with bound multipliers from the barrier at parameter t (α_i =
    /// 1/(t(max − f_z + shift)), β_i = 1/(t(f_z − min + shift))). With `write`, stores
    /// α, β into the given slices (indexed by user contact).
    pub fn dual_parts(
        &self,
        v: &Vector6<f64>,
        t: f64,
        shift: f64,
        mut write: Option<(&mut [f64], &mut [f64])>,
    ) -> DualParts {
        let mut p = DualParts::default();
        for i in 0..self.len() {
            let b = &self.bounds[i];
            let fz = self.f[i][NORMAL];
            let alpha = if b.max.is_finite() {
                1.0 / (t * (b.max - fz + shift))
            } else {
                0.0
            };
            let beta = if b.min.is_finite() {
                1.0 / (t * (fz - b.min + shift))
            } else {
                0.0
            };
            if let Some((up, lo)) = write.as_mut() {
                up[self.index[i]] = alpha;
                lo[self.index[i]] = beta;
            }
            let mut y = self.a[i].transpose() * v;
            y[NORMAL] += alpha - beta;
            let c = &self.cones[i];
            let d = c.dual_distance(&y);
            if alpha > 0.0 {
                p.bound_term -= alpha * b.max;
            }
            if beta > 0.0 {
                p.bound_term += beta * b.min;
            }
            p.sum_dist += d;
            p.max_dist = p.max_dist.max(d);
            p.sum_dist2 += d * d;
            p.sum_shift += c.dual_normal_shift(&y);
            p.sum_norm += y.norm();
            p.phase1_terms += alpha + beta + y[NORMAL];
        }
        p
    }

    /// Objective values at the current forces.
    pub fn values(&self, v: &mut Values) {
        for f in &self.f {
            let n2 = f.norm_squared();
            let n = n2.sqrt();
            v.max_norm = v.max_norm.max(n);
            v.sum_norm += n;
            v.sum_sq += n2;
            v.max_fz = v.max_fz.max(f[NORMAL]);
        }
    }

    /// Largest ‖f_i‖ and f_z,i (for initialising epigraph scalars).
    pub fn max_norm_and_fz(&self) -> (f64, f64) {
        let mut m = Values {
            max_fz: f64::NEG_INFINITY,
            ..Values::default()
        };
        self.values(&mut m);
        (m.max_norm, m.max_fz)
    }

    /// Writes forces in user units (local and global) into the solution buffers.
    pub fn write_forces(
        &self,
        scale: f64,
        forces: &mut [f64],
        offsets: &[usize],
        global: &mut [[f64; 6]],
    ) {
        for i in 0..self.len() {
            let idx = self.index[i];
            let f = self.f[i] * scale;
            let o = offsets[idx];
            forces[o..o + D].copy_from_slice(f.as_slice());
            let r = &self.rot[i];
            let fg = r * Vector3::new(f[0], f[1], f[2]);
            let tau = if D == 4 { f[3] } else { 0.0 };
            let n = r.column(2) * tau;
            global[idx] = [fg[0], fg[1], fg[2], n[0], n[1], n[2]];
        }
    }

    /// Saves the current forces for a later warm start.
    pub fn save(&mut self) {
        self.f_prev.copy_from_slice(&self.f);
        for i in 0..self.len() {
            self.u_slack_prev[i] = self.u[i] - self.f[i].norm();
        }
    }

    /// Local epigraph scalars for a warm start: the current force norms plus the last
    /// solution's slacks (rescaled by `ratio`), which keeps each block near its central
    /// point; `margin`/`floor` as in [`Self::init_local`] where no usable slack was saved.
    pub fn restore_local(&mut self, ratio: f64, margin: f64, floor: f64) {
        for i in 0..self.len() {
            let n = self.f[i].norm();
            let slack = self.u_slack_prev[i] * ratio;
            self.u[i] = if slack > 0.0 {
                n + slack
            } else {
                (1.0 + margin) * n + floor
            };
        }
    }

    /// Restores the saved forces, rescaled by `ratio` (old scale / new scale).
    pub fn restore(&mut self, ratio: f64) {
        for i in 0..self.len() {
            self.f[i] = self.f_prev[i] * ratio;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The explicit friction-cone barrier Hessian 4(Pf)(Pf)ᵀ/c² − 2P/c at f, μ = 0.5.
    fn cone_hessian(f: &Vector3<f64>) -> Matrix3<f64> {
        let p = Vector3::new(-1.0, -1.0, 0.25);
        let pf = p.component_mul(f);
        let c = pf.dot(f);
        pf * pf.transpose() * (4.0 / (c * c)) - Matrix3::from_diagonal(&p) * (2.0 / c)
    }

    #[test]
    fn regularised_cholesky_factors_a_block_made_indefinite_by_roundoff() {
        // 1e-10 of the force from the cone boundary: condition number ≈ 1e20, so the
        // explicitly formed Hessian is not positive definite in double precision.
        let fz = 2.0;
        let ft = 0.5 * fz * (1.0 - 1e-10);
        let h = cone_hessian(&Vector3::new(0.6 * ft, 0.8 * ft, fz)) + Matrix3::identity();
        assert!(
            cholesky(&h).is_none(),
            "expected the plain factorisation to fail"
        );
        let l = cholesky_regularised(&h).expect("a shifted factor");
        let err = (l * l.transpose() - h).norm() / h.norm();
        assert!(err < 1e-12, "relative error {err:e}");
        assert!(l.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn regularised_cholesky_keeps_exact_factors_and_rejects_nan() {
        let h = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        assert_eq!(cholesky_regularised(&h), cholesky(&h));
        let mut bad = h;
        bad[(1, 1)] = f64::NAN;
        assert!(cholesky_regularised(&bad).is_none());
        bad[(1, 1)] = -1.0;
        assert!(cholesky_regularised(&bad).is_none());
    }
}
