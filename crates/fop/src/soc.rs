//! Second-order cone algebra for the primal–dual method: Nesterov–Todd scaling, the Jordan
//! product and its inverse, and the longest step to the cone boundary.
//!
//! Q = {u = (u₀, u₁) : u₀ ≥ ‖u₁‖}, J = diag(1, −1, …, −1), det(u) = uᵀJu. Vectors are
//! `SVector<f64, N>` with the head u₀ first. A cone of smaller dimension may be embedded with
//! trailing zeros: every operation here maps zero body coordinates (with zero directions) to
//! zero, so the padding is exact.
//!
//! Nesterov–Todd scaling of s, z ∈ int Q (Vandenberghe 2010, §4.1): with s̄ = s/√det s,
//! z̄ = z/√det z, γ = √((1 + z̄ᵀs̄)/2), w̄ = (s̄ + Jz̄)/(2γ) (so det w̄ = 1) and
//! η = (det s / det z)^¼,
//!
//! ```text
//!   W   = η [ w̄₀  w̄₁ᵀ ; w̄₁  I + w̄₁w̄₁ᵀ/(1 + w̄₀) ]      W⁻¹ = η⁻¹ [ w̄₀  −w̄₁ᵀ ; −w̄₁  I + w̄₁w̄₁ᵀ/(1 + w̄₀) ]
//!   W²  = η² (2w̄w̄ᵀ − J)                             W⁻² = η⁻² (2ŵŵᵀ − J),  ŵ = Jw̄
//! ```
//!
//! and W z = W⁻¹ s = λ, the scaled point the method's complementarity is written in.
//!
//! The solver runs the lane versions of these functions (`lane_soc.rs`, W cones at once);
//! these scalar ones are their reference in the tests, and give the QR factorisation of a
//! single badly scaled block and the scalings the dense check system (`dense_kkt.rs`) writes
//! out.

// Outside the tests only the QR and the scalings' products are used.
#![cfg_attr(not(test), allow(dead_code))]
use nalgebra::SVector;

/// det(u) = u₀² − ‖u₁‖², computed as (u₀ − ‖u₁‖)(u₀ + ‖u₁‖) to keep its relative accuracy
/// near the boundary.
#[inline(always)]
pub(crate) fn det<const N: usize>(u: &SVector<f64, N>) -> f64 {
    let b = body_norm(u);
    (u[0] - b) * (u[0] + b)
}

/// ‖u₁‖.
#[inline(always)]
pub(crate) fn body_norm<const N: usize>(u: &SVector<f64, N>) -> f64 {
    let mut s = 0.0;
    for k in 1..N {
        s += u[k] * u[k];
    }
    s.sqrt()
}

/// uᵀJv.
#[cfg(test)]
pub(crate) fn jdot<const N: usize>(u: &SVector<f64, N>, v: &SVector<f64, N>) -> f64 {
    let mut s = u[0] * v[0];
    for k in 1..N {
        s -= u[k] * v[k];
    }
    s
}

/// Ju.
#[inline(always)]
pub(crate) fn jmul<const N: usize>(u: &SVector<f64, N>) -> SVector<f64, N> {
    let mut v = -u;
    v[0] = u[0];
    v
}

/// The smallest "eigenvalue" u₀ − ‖u₁‖: positive exactly in the interior.
#[inline(always)]
pub(crate) fn min_eig<const N: usize>(u: &SVector<f64, N>) -> f64 {
    u[0] - body_norm(u)
}

/// The Nesterov–Todd scaling of one cone, kept in spectral form: W̄ is the hyperbolic
/// rotation with W̄e = w̄ (w̄₀ = cosh θ, w̄₁ = sinh θ·û), which scales e± = (1, ±û)/√2 by
/// e^{±θ} and leaves the rest of the body orthogonal to û alone. Powers W^k v are computed
/// from that decomposition, so no entry of size e^{2θ} ever cancels against one of size 1
/// (at the end of a solve θ reaches 13–15: e^{4θ}, the condition number of W², is beyond
/// 1e16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Nt<const N: usize> {
    /// η = (det s / det z)^¼.
    pub eta: f64,
    /// û (zero head, unit body): the direction of w̄₁.
    pub u: SVector<f64, N>,
    /// e^θ = w̄₀ + ‖w̄₁‖ ≥ 1.
    pub ep: f64,
    /// (η^k, e^{kθ}, e^{−kθ}) for k = 1, −1, 2, −2, computed once: every product with W^k
    /// then costs two dot-product-sized passes.
    pub(crate) pow: [(f64, f64, f64); 4],
}

impl<const N: usize> Nt<N> {
    /// e = (1, 0, …).
    fn e() -> SVector<f64, N> {
        let mut e = SVector::zeros();
        e[0] = 1.0;
        e
    }

    /// The scaling with point w̄ (det w̄ = 1) and factor η.
    #[inline(always)]
    pub fn from_point(w: &SVector<f64, N>, eta: f64) -> Self {
        let b = body_norm(w);
        let mut u = SVector::zeros();
        if b > 0.0 {
            let ib = 1.0 / b;
            for k in 1..N {
                u[k] = w[k] * ib;
            }
        } else if N > 1 {
            // θ = 0: W = ηI, for which any unit body direction serves.
            u[1] = 1.0;
        }
        let ep = w[0] + b;
        let (iep, ieta) = (1.0 / ep, 1.0 / eta);
        Self {
            eta,
            u,
            ep,
            pow: [
                (eta, ep, iep),
                (ieta, iep, ep),
                (eta * eta, ep * ep, iep * iep),
                (ieta * ieta, iep * iep, ep * ep),
            ],
        }
    }

    /// The scaling of s, z ∈ int Q; None if either is not strictly inside.
    #[inline(always)]
    pub fn new(s: &SVector<f64, N>, z: &SVector<f64, N>) -> Option<Self> {
        let ds = det(s);
        let dz = det(z);
        if !(ds > 0.0 && dz > 0.0 && s[0] > 0.0 && z[0] > 0.0) {
            return None;
        }
        let (rs, rz) = (ds.sqrt(), dz.sqrt());
        let sb = s / rs;
        let zb = z / rz;
        let gamma = ((1.0 + zb.dot(&sb)) * 0.5).sqrt();
        let w = (sb + jmul(&zb)) / (2.0 * gamma);
        let eta = (rs / rz).sqrt();
        let nt = Self::from_point(&w, eta);
        (eta.is_finite() && nt.ep.is_finite() && nt.u.iter().all(|x| x.is_finite())).then_some(nt)
    }

    /// The scaling point w̄ = W̄e.
    pub fn point(&self) -> SVector<f64, N> {
        self.power_unscaled(&Self::e(), 1)
    }

    /// W^k v for k ∈ {−2, −1, 1, 2}.
    #[inline(always)]
    pub fn power(&self, v: &SVector<f64, N>, k: i32) -> SVector<f64, N> {
        let (ek, fp, fm) = self.pow[match k {
            1 => 0,
            -1 => 1,
            2 => 2,
            _ => 3,
        }];
        self.rotate(v, fp, fm) * ek
    }

    /// W̄^k v with fp = e^{kθ}, fm = e^{−kθ}: e₊ ↦ fp·e₊, e₋ ↦ fm·e₋, the body orthogonal to
    /// û fixed. (û has a zero head, so t and the update are whole-vector operations.)
    #[inline(always)]
    fn rotate(&self, v: &SVector<f64, N>, fp: f64, fm: f64) -> SVector<f64, N> {
        let t = self.u.dot(v);
        let (a, b) = (v[0] + t, v[0] - t);
        let c = 0.5 * (fp * a - fm * b) - t;
        let mut out = v + self.u * c;
        out[0] = 0.5 * (fp * a + fm * b);
        out
    }

    /// W̄^k v for any k (the scaling point is W̄e).
    fn power_unscaled(&self, v: &SVector<f64, N>, k: i32) -> SVector<f64, N> {
        let fp = self.ep.powi(k);
        self.rotate(v, fp, 1.0 / fp)
    }

    /// W v.
    #[inline(always)]
    pub fn apply(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.power(v, 1)
    }

    /// W⁻¹ v.
    #[inline(always)]
    pub fn apply_inv(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.power(v, -1)
    }

    /// W² v.
    #[inline(always)]
    pub fn apply2(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.power(v, 2)
    }

    /// W⁻² v.
    #[inline(always)]
    pub fn apply_inv2(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.power(v, -2)
    }

    /// Appends to `rows` the rows of a matrix B with BᵀB = MᵀW⁻²M, for the linear map M of
    /// which `m_row(k)` gives row k (coordinates 0…`n_real`−1 of the cone; the rest are
    /// structurally zero): B = (η⁻¹e^{−θ} e₊ᵀM; η⁻¹e^{θ} e₋ᵀM; η⁻¹ PᵀM) with P an orthonormal
    /// basis of the body orthogonal to û, each row scaled by itself, so a QR factorisation
    /// of the stacked rows keeps the accuracy that forming MᵀW⁻²M would lose.
    #[inline(always)]
    pub fn inverse_rows<const C: usize>(
        &self,
        n_real: usize,
        m_row: impl Fn(usize) -> [f64; C],
        rows: &mut RowStack<C>,
    ) {
        let inv_eta = 1.0 / self.eta;
        let r0 = m_row(0);
        // ûᵀM_body.
        let mut um = [0.0; C];
        for k in 1..n_real {
            let rk = m_row(k);
            for c in 0..C {
                um[c] += self.u[k] * rk[c];
            }
        }
        let h = std::f64::consts::FRAC_1_SQRT_2 * inv_eta;
        let (fp, fm) = (1.0 / self.ep, self.ep);
        rows.push(std::array::from_fn(|c| h * fp * (r0[c] + um[c])));
        rows.push(std::array::from_fn(|c| h * fm * (r0[c] - um[c])));
        if n_real <= 2 {
            return;
        }
        // Householder reflector H = I − 2ggᵀ/gᵀg of the body mapping û to ∓e₁; its other
        // rows are an orthonormal basis of û⊥.
        let sign = if self.u[1] > 0.0 { 1.0 } else { -1.0 };
        let mut g = self.u;
        g[1] += sign;
        let mut gg = 0.0;
        for k in 1..n_real {
            gg += g[k] * g[k];
        }
        // gᵀM_body.
        let mut gm = [0.0; C];
        for k in 1..n_real {
            let rk = m_row(k);
            for c in 0..C {
                gm[c] += g[k] * rk[c];
            }
        }
        for k in 2..n_real {
            let rk = m_row(k);
            let f = 2.0 * g[k] / gg;
            rows.push(std::array::from_fn(|c| inv_eta * (rk[c] - f * gm[c])));
        }
    }
}

/// Rows of up to 16 entries each gathered for a small QR factorisation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RowStack<const C: usize> {
    pub rows: [[f64; C]; 16],
    pub len: usize,
}

impl<const C: usize> RowStack<C> {
    pub fn new() -> Self {
        Self {
            rows: [[0.0; C]; 16],
            len: 0,
        }
    }

    #[inline(always)]
    pub fn push(&mut self, row: [f64; C]) {
        self.rows[self.len] = row;
        self.len += 1;
    }

    /// The upper-triangular R (n×n, n ≤ C, in the first n rows and columns) of a QR
    /// factorisation of the stacked rows' first n columns, with rows
    /// taken in order of decreasing norm (Householder QR is then accurate however unequal
    /// the row scales are). None if a diagonal entry of R is zero or not finite.
    #[inline(always)]
    pub fn qr_r(&mut self, n: usize) -> Option<[[f64; C]; C]> {
        let m = self.len;
        let a = &mut self.rows[..m];
        // Insertion sort by decreasing norm (m ≤ 16), each norm computed once.
        let mut norms = [0.0; 16];
        for (k, row) in a.iter().enumerate() {
            norms[k] = row[..n].iter().map(|v| v * v).sum();
        }
        for k in 1..m {
            let mut j = k;
            while j > 0 && norms[j - 1] < norms[j] {
                norms.swap(j - 1, j);
                a.swap(j - 1, j);
                j -= 1;
            }
        }
        let mut r = [[0.0; C]; C];
        for j in 0..n {
            if j >= m {
                return None;
            }
            // Householder vector for column j, rows j..m.
            let mut norm = 0.0;
            for row in a[j..].iter() {
                norm += row[j] * row[j];
            }
            let norm = norm.sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return None;
            }
            let alpha = if a[j][j] > 0.0 { -norm } else { norm };
            let v0 = a[j][j] - alpha;
            // v = (v0, a[j+1..][j]); vᵀv = 2 norm (norm − a_jj·sign) computed stably.
            let vtv = v0 * v0 + (norm * norm - a[j][j] * a[j][j]).max(0.0);
            a[j][j] = alpha;
            if vtv > 0.0 {
                for c in j + 1..n {
                    let mut d = v0 * a[j][c];
                    for row in a[j + 1..].iter() {
                        d += row[j] * row[c];
                    }
                    let f = 2.0 * d / vtv;
                    a[j][c] -= f * v0;
                    for row in a[j + 1..].iter_mut() {
                        row[c] -= f * row[j];
                    }
                }
            }
            for c in j..n {
                r[j][c] = a[j][c];
            }
        }
        Some(r)
    }
}

/// The Jordan product u ∘ v = (uᵀv, u₀v₁ + v₀u₁).
#[inline(always)]
pub(crate) fn jordan<const N: usize>(u: &SVector<f64, N>, v: &SVector<f64, N>) -> SVector<f64, N> {
    let mut out = v * u[0] + u * v[0];
    out[0] = u.dot(v);
    out
}

/// λ \ d: the u with λ ∘ u = d, for λ ∈ int Q.
#[inline(always)]
pub(crate) fn jordan_solve<const N: usize>(
    lambda: &SVector<f64, N>,
    d: &SVector<f64, N>,
) -> SVector<f64, N> {
    let l0 = lambda[0];
    let mut l1d1 = 0.0;
    for k in 1..N {
        l1d1 += lambda[k] * d[k];
    }
    let u0 = (l0 * d[0] - l1d1) / det(lambda);
    let mut out = SVector::zeros();
    out[0] = u0;
    for k in 1..N {
        out[k] = (d[k] - u0 * lambda[k]) / l0;
    }
    out
}

/// The hyperbolic rotation that maps λ/√det λ to e, for the longest step from λ along any
/// direction: after it the answer is 1/(‖ρ₁‖ − ρ₀), exact and free of the cancellation of
/// the plain quadratic near the boundary. Computed once per iteration for the four step
/// lengths (predictor and corrector, s and z) of each cone.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepFrame<const N: usize> {
    rotation: Nt<N>,
    inv_r: f64,
}

impl<const N: usize> StepFrame<N> {
    /// The frame of λ ∈ int Q; None if λ is not strictly inside.
    #[inline(always)]
    pub fn new(lambda: &SVector<f64, N>) -> Option<Self> {
        let dl = det(lambda);
        if dl.is_nan() || dl <= 0.0 || lambda[0] <= 0.0 {
            return None;
        }
        let r = dl.sqrt();
        Some(Self {
            rotation: Nt::from_point(&(lambda / r), 1.0),
            inv_r: 1.0 / r,
        })
    }

    /// The longest α with λ + α d ∈ Q (+∞ if the ray stays inside).
    #[inline(always)]
    pub fn max_step(&self, d: &SVector<f64, N>) -> f64 {
        let rho = self.rotation.apply_inv(d) * self.inv_r;
        let reach = body_norm(&rho) - rho[0];
        if reach > 0.0 {
            1.0 / reach
        } else {
            f64::INFINITY
        }
    }
}

/// The longest α with λ + α d ∈ Q, for λ ∈ int Q (+∞ if the ray stays inside; 0 if λ is
/// not inside).
#[inline(always)]
#[cfg(test)]
pub(crate) fn max_step<const N: usize>(lambda: &SVector<f64, N>, d: &SVector<f64, N>) -> f64 {
    StepFrame::new(lambda).map_or(0.0, |f| f.max_step(d))
}

/// The longest α with x + α dx ≥ 0 for x > 0 (+∞ if dx ≥ 0).
#[inline(always)]
pub(crate) fn max_step_lp(x: f64, dx: f64) -> f64 {
    if dx < 0.0 { -x / dx } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, Vector4};

    fn matrix_of<const N: usize>(
        f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
    ) -> SMatrix<f64, N, N> {
        let mut m = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let mut e = SVector::<f64, N>::zeros();
            e[j] = 1.0;
            m.set_column(j, &f(&e));
        }
        m
    }

    fn pairs() -> Vec<(Vector4<f64>, Vector4<f64>)> {
        vec![
            (
                Vector4::new(2.0, 0.3, -0.5, 1.0),
                Vector4::new(1.5, -0.2, 0.4, 0.1),
            ),
            (
                Vector4::new(1.0, 0.999, 0.0, 0.0),
                Vector4::new(3.0, 0.0, 2.0, -1.0),
            ),
            (
                Vector4::new(1e-3, 5e-4, 2e-4, 0.0),
                Vector4::new(1e3, -2e2, 1e2, 9e2),
            ),
            (
                Vector4::new(1.0, 0.0, 0.0, 0.0),
                Vector4::new(1.0, 0.0, 0.0, 0.0),
            ),
        ]
    }

    #[test]
    fn nt_scaling_maps_z_and_s_to_the_same_point() {
        for (s, z) in pairs() {
            let nt = Nt::new(&s, &z).unwrap();
            let w = nt.point();
            assert!((jdot(&w, &w) - 1.0).abs() < 1e-12, "det w̄ = 1");
            let wz = nt.apply(&z);
            let wis = nt.apply_inv(&s);
            let scale = wz.norm();
            assert!(
                (wz - wis).norm() <= 1e-12 * scale,
                "W z = W⁻¹ s: {wz} {wis}"
            );
            // λ is inside the cone.
            assert!(min_eig(&wz) > 0.0);
        }
    }

    #[test]
    fn scaling_matrices_are_consistent() {
        for (s, z) in pairs() {
            let nt = Nt::new(&s, &z).unwrap();
            let w = matrix_of(|v| nt.apply(v));
            let wi = matrix_of(|v| nt.apply_inv(v));
            let w2 = matrix_of(|v| nt.apply2(v));
            let wi2 = matrix_of(|v| nt.apply_inv2(v));
            let id = SMatrix::<f64, 4, 4>::identity();
            let tol = 1e-10 * (w.norm() * wi.norm());
            assert!((w * wi - id).norm() < tol, "W W⁻¹ = I");
            assert!((w - w.transpose()).norm() < 1e-12 * w.norm(), "W symmetric");
            assert!((w * w - w2).norm() < 1e-10 * w2.norm(), "W² formula");
            assert!((wi * wi - wi2).norm() < 1e-10 * wi2.norm(), "W⁻² formula");
            // W² maps z to s: W² z = W (W z) = W λ = s.
            assert!((nt.apply2(&z) - s).norm() < 1e-10 * s.norm());
        }
    }

    #[test]
    fn jordan_solve_inverts_the_product() {
        let l = Vector4::new(2.0, 0.5, -0.3, 1.1);
        let u = Vector4::new(-0.7, 1.2, 0.4, -2.0);
        let d = jordan(&l, &u);
        let back = jordan_solve(&l, &d);
        assert!((back - u).norm() < 1e-13);
        // e is the identity.
        let e = Vector4::new(1.0, 0.0, 0.0, 0.0);
        assert!((jordan(&e, &u) - u).norm() == 0.0);
    }

    #[test]
    fn max_step_lands_on_the_boundary() {
        let l = Vector4::new(2.0, 0.5, -0.3, 1.1);
        for d in [
            Vector4::new(-1.0, 0.3, 0.2, 0.0),
            Vector4::new(0.1, -3.0, 1.0, 2.0),
            Vector4::new(-5.0, 0.0, 0.0, 0.0),
        ] {
            let a = max_step(&l, &d);
            assert!(a.is_finite() && a > 0.0);
            let p = l + d * a;
            assert!(min_eig(&p).abs() < 1e-12 * p.norm(), "{p}");
            assert!(min_eig(&(l + d * (0.999 * a))) > 0.0);
        }
        // Moving towards the axis never leaves.
        assert_eq!(
            max_step(&l, &Vector4::new(1.0, 0.0, 0.0, 0.0)),
            f64::INFINITY
        );
        assert_eq!(max_step_lp(2.0, -4.0), 0.5);
    }

    #[test]
    fn padding_with_zeros_is_exact() {
        let s3 = SVector::<f64, 3>::new(2.0, 0.3, -0.5);
        let z3 = SVector::<f64, 3>::new(1.5, -0.2, 0.4);
        let s4 = Vector4::new(2.0, 0.3, -0.5, 0.0);
        let z4 = Vector4::new(1.5, -0.2, 0.4, 0.0);
        let n3 = Nt::new(&s3, &z3).unwrap();
        let n4 = Nt::new(&s4, &z4).unwrap();
        assert_eq!(n4.u[3], 0.0);
        let v3 = SVector::<f64, 3>::new(0.1, 0.2, 0.3);
        let v4 = Vector4::new(0.1, 0.2, 0.3, 0.0);
        let a3 = n3.apply_inv2(&v3);
        let a4 = n4.apply_inv2(&v4);
        assert_eq!(a4[3], 0.0);
        for k in 0..3 {
            assert!((a3[k] - a4[k]).abs() < 1e-15);
        }
    }
}
