//! Small dense kernels on fixed-size blocks: Cholesky factors of the 3×3/4×4 block Hessians,
//! triangular solves, and the closed-form roots that give the longest step to a cone
//! boundary (the structure-of-arrays versions of the block elimination are in `newton.rs`).
//!
//! Everything here works on nalgebra's stack-allocated `SMatrix`/`SVector` and never
//! allocates.

use nalgebra::SMatrix;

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

/// First relative diagonal shift [`cholesky_regularised`] tries, and how many times it
/// grows it tenfold.
const CHOLESKY_SHIFT: f64 = 1e-16;
const CHOLESKY_RETRIES: usize = 8;

/// Cholesky factor of `m`, or, when roundoff has made `m` numerically indefinite, of `m`
/// plus a diagonal shift relative to its largest diagonal entry, grown until the
/// factorisation succeeds. (A contact 1e-8 of its force from the cone boundary has a block
/// Hessian with condition number ≈ 1e16: explicitly formed, it is indefinite to roundoff.)
/// The shifted system gives an inexact Newton step; the line search, the dual bound (valid
/// for any multipliers) and iterative refinement do not depend on its exactness. None if
/// `m` has a NaN or a non-positive diagonal.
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

/// Smallest γ > 0 with c0 + 2bγ + aγ² = 0, given c0 > 0 (+∞ if none): where a quadratic
/// slack, positive now, first vanishes along the step.
#[inline(always)]
pub(crate) fn first_root(c0: f64, b: f64, a: f64) -> f64 {
    let disc = b * b - a * c0;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    let q = -(b + b.signum() * disc.sqrt());
    let mut best = f64::INFINITY;
    if a != 0.0 {
        let r = q / a;
        if r > 0.0 {
            best = r;
        }
    }
    if q != 0.0 {
        let r = c0 / q;
        if r > 0.0 && r < best {
            best = r;
        }
    }
    best
}

/// Smallest γ > 0 with g0 + γ g1 = 0, given g0 > 0 (+∞ if the slack never shrinks).
#[inline(always)]
pub(crate) fn linear_root(g0: f64, g1: f64) -> f64 {
    if g1 < 0.0 { -g0 / g1 } else { f64::INFINITY }
}

/// −log(slack(γ)/slack(0)) for slack(γ) = s0 + γ s1 + γ² s2, without cancellation.
#[inline(always)]
pub(crate) fn log_change(s0: f64, s1: f64, s2: f64, gamma: f64) -> f64 {
    -((gamma * (s1 + gamma * s2)) / s0).ln_1p()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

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

    #[test]
    fn the_factor_solves_the_system() {
        let h = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let l = cholesky(&h).unwrap();
        assert!((l * l.transpose() - h).norm() < 1e-14);
        let b = Vector3::new(0.3, -1.0, 2.0);
        let mut x = b;
        forward(&l, &mut x);
        assert!((l * x - b).norm() < 1e-14);
    }

    #[test]
    fn roots_find_the_first_boundary_crossing() {
        // slack(γ) = 1 − 4γ + 3γ² = (1 − γ)(1 − 3γ): first root 1/3.
        assert!((first_root(1.0, -2.0, 3.0) - 1.0 / 3.0).abs() < 1e-15);
        // Never vanishes.
        assert_eq!(first_root(1.0, 1.0, 1.0), f64::INFINITY);
        assert_eq!(linear_root(2.0, -4.0), 0.5);
        assert_eq!(linear_root(2.0, 4.0), f64::INFINITY);
        let lc = log_change(2.0, 1.0, 0.5, 0.5);
        assert!((lc + (2.625f64 / 2.0).ln()).abs() < 1e-15);
    }
}
