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

/// The Nesterov–Todd scaling point w̄ (det w̄ = 1) and factor η of one cone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Nt<const N: usize> {
    pub w: SVector<f64, N>,
    pub eta: f64,
}

impl<const N: usize> Nt<N> {
    /// The identity scaling (w̄ = e, η = 1).
    pub fn identity() -> Self {
        let mut w = SVector::zeros();
        w[0] = 1.0;
        Self { w, eta: 1.0 }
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
        (eta.is_finite() && w.iter().all(|x| x.is_finite())).then_some(Self { w, eta })
    }

    /// ŵ = J w̄.
    #[inline(always)]
    pub fn w_hat(&self) -> SVector<f64, N> {
        jmul(&self.w)
    }

    /// W v.
    #[inline(always)]
    pub fn apply(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.hyperbolic(v, 1.0) * self.eta
    }

    /// W⁻¹ v.
    #[inline(always)]
    pub fn apply_inv(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.hyperbolic(v, -1.0) / self.eta
    }

    /// W² v = η²(2w̄(w̄ᵀv) − Jv).
    #[inline(always)]
    pub fn apply2(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        (self.w * (2.0 * self.w.dot(v)) - jmul(v)) * (self.eta * self.eta)
    }

    /// W⁻² v = η⁻²(2ŵ(ŵᵀv) − Jv).
    #[inline(always)]
    pub fn apply_inv2(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        let wh = self.w_hat();
        (wh * (2.0 * wh.dot(v)) - jmul(v)) / (self.eta * self.eta)
    }

    /// [w̄₀, ±w̄₁ᵀ; ±w̄₁, I + w̄₁w̄₁ᵀ/(1 + w̄₀)] v with sign `sign` on the off-diagonal (the
    /// hyperbolic rotation of W for +1, of W⁻¹ for −1).
    #[inline(always)]
    fn hyperbolic(&self, v: &SVector<f64, N>, sign: f64) -> SVector<f64, N> {
        let w = &self.w;
        let mut w1v1 = 0.0;
        for k in 1..N {
            w1v1 += w[k] * v[k];
        }
        let mut out = SVector::zeros();
        out[0] = w[0] * v[0] + sign * w1v1;
        let k1 = sign * v[0] + w1v1 / (1.0 + w[0]);
        for k in 1..N {
            out[k] = v[k] + k1 * w[k];
        }
        out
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

/// The longest α with λ + α d ∈ Q, for λ ∈ int Q (+∞ if the ray stays inside). Computed
/// after the hyperbolic rotation that maps λ/√det λ to e, where the answer is
/// 1/(‖ρ₁‖ − ρ₀): exact and free of the cancellation of the plain quadratic near the
/// boundary.
#[inline(always)]
pub(crate) fn max_step<const N: usize>(lambda: &SVector<f64, N>, d: &SVector<f64, N>) -> f64 {
    let dl = det(lambda);
    if dl.is_nan() || dl <= 0.0 {
        return 0.0;
    }
    let r = dl.sqrt();
    let nt = Nt {
        w: lambda / r,
        eta: 1.0,
    };
    let rho = nt.apply_inv(d) / r;
    let reach = body_norm(&rho) - rho[0];
    if reach > 0.0 {
        1.0 / reach
    } else {
        f64::INFINITY
    }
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
            assert!((jdot(&nt.w, &nt.w) - 1.0).abs() < 1e-12, "det w̄ = 1");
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
        assert_eq!(n4.w[3], 0.0);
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
