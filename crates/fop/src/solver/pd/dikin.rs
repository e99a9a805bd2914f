//! The last correction a primal point gets before the engine gives up on certifying it:
//! onto the equilibrium by the step that is smallest in the metric of the cone and bound
//! barriers at the point itself.
//!
//! The engine's own corrections (`termination.rs`) use the KKT factor's metric, or none. Both
//! can fail at a degenerate optimum: when some contacts sit at their cones' apex and one
//! equilibrium direction is reachable only through them, the least-norm correction moves
//! those contacts out of their cones, putting them back undoes it, and each round leaves a
//! larger residual than the last; by then the KKT factor has lost the accuracy for the metric
//! one. The barrier metric (the inverse of the barriers' Hessian, G = ffᵀ − (c/2)P⁻¹ for the
//! cone fᵀPf ≥ 0, then each active bound by Sherman–Morrison) scales each contact's share
//! to its room in the cone: a correction of unit barrier norm stays inside (Dikin's
//! ellipsoid). Its small directions are solved from the rows A_i L_i (L Lᵀ = G) by Givens
//! rotations, never from the formed 6×6 matrix, whose condition number here passes 1e16.

use nalgebra::{SMatrix, SVector, Vector6};

use crate::model::{Bounds, ContactModel, NORMAL, PointContact, SoftContact};
use crate::solver::newton::RowTriangle;
use crate::solver::pd::walks::Contacts;

/// G = H⁻¹ for the barrier −log(fᵀPf) − Σ log(bound slacks) at f (f inside its cone and
/// bounds, or on their boundary: G is then singular in the blocked directions).
fn barrier_metric<C: ContactModel<D>, const D: usize>(
    cone: &C,
    bounds: &Bounds,
    f: &SVector<f64, D>,
) -> SMatrix<f64, D, D> {
    let p = cone.quad();
    let c = cone.cone_value(f).max(0.0);
    let mut g = f * f.transpose();
    for k in 0..D {
        g[(k, k)] -= 0.5 * c / p[k];
    }
    // A bound's barrier −log(slack) adds e_z e_zᵀ/slack² to H.
    for slack in [f[NORMAL] - bounds.min, bounds.max - f[NORMAL]] {
        if slack.is_finite() {
            let ge: SVector<f64, D> = g.column(NORMAL).into_owned();
            let denom = slack.max(0.0).powi(2) + ge[NORMAL];
            if denom > 0.0 {
                g -= ge * ge.transpose() / denom;
            }
        }
    }
    g
}

/// A lower-triangular L with L Lᵀ = G for a positive semidefinite G (columns of vanishing
/// pivots are left zero).
fn psd_factor<const D: usize>(g: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    let mut l = SMatrix::<f64, D, D>::zeros();
    let scale = g.diagonal().iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    for j in 0..D {
        let mut d = g[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        // A vanishing (or NaN) pivot: the column stays zero.
        if d.is_nan() || d <= 1e-15 * scale {
            continue;
        }
        let dj = d.sqrt();
        l[(j, j)] = dj;
        for i in j + 1..D {
            let mut s = g[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / dj;
        }
    }
    l
}

/// Adds the rows A_i L_i of every contact to `tri`.
fn add_rows<C: ContactModel<D>, const D: usize>(
    c: &Contacts<C, D>,
    f: &[SVector<f64, D>],
    tri: &mut RowTriangle,
) {
    for (i, f) in f.iter().enumerate() {
        let l = psd_factor(&barrier_metric(&c.cones[i], &c.bounds[i], f));
        let y = c.a[i] * l;
        for k in 0..D {
            tri.add(y.column(k).into_owned());
        }
    }
}

/// Contact i's share δ_i = G_i A_iᵀ y of the correction.
fn share<C: ContactModel<D>, const D: usize>(
    c: &Contacts<C, D>,
    i: usize,
    f: &SVector<f64, D>,
    y: &Vector6<f64>,
) -> SVector<f64, D> {
    barrier_metric(&c.cones[i], &c.bounds[i], f) * c.a[i].tr_mul(y)
}

/// Adds Σ A_i δ_i to `rho`.
fn add_share_wrench<C: ContactModel<D>, const D: usize>(
    c: &Contacts<C, D>,
    f: &[SVector<f64, D>],
    y: &Vector6<f64>,
    rho: &mut Vector6<f64>,
) {
    for (i, f) in f.iter().enumerate() {
        *rho += c.a[i] * share(c, i, f, y);
    }
}

/// Adds each contact's share δ_i to its force.
fn add_shares<C: ContactModel<D>, const D: usize>(
    c: &Contacts<C, D>,
    f: &mut [SVector<f64, D>],
    y: &Vector6<f64>,
) {
    for (i, f) in f.iter_mut().enumerate() {
        *f += share(c, i, f, y);
    }
}

/// Pivots of the metric's triangle at most this fraction of the largest are taken as zero:
/// directions only apex contacts reach, once their forces are set to zero (ε·10²: the
/// triangle's roundoff, far below the smallest pivot of a reachable direction).
const MIN_PIVOT: f64 = 1e-14;

/// Refinement steps of the correction's multiplier y.
const REFINE_STEPS: usize = 2;

/// Moves the forces of both contact models by the correction δ with Σ A_i δ_i = −r that is
/// smallest in the barrier metric at the current forces; false if the metric's triangle is
/// singular in a direction the residual needs.
pub(super) fn barrier_metric_correction(
    point: &Contacts<PointContact, 3>,
    point_f: &mut [SVector<f64, 3>],
    soft: &Contacts<SoftContact, 4>,
    soft_f: &mut [SVector<f64, 4>],
    null_mask: &Vector6<f64>,
    r: &Vector6<f64>,
) -> bool {
    let mut tri = RowTriangle::default();
    add_rows(point, point_f, &mut tri);
    add_rows(soft, soft_f, &mut tri);
    tri.add_null_rows(null_mask);
    let Some(mut y) = tri.solve(&-r, MIN_PIVOT) else {
        return false;
    };
    // The triangle's normal equations lose accuracy in the small directions (Σ A_i δ_i
    // misses −r there); refinement steps restore it (the corrected semi-normal equations).
    for _ in 0..REFINE_STEPS {
        let mut rho = *r;
        add_share_wrench(point, point_f, &y, &mut rho);
        add_share_wrench(soft, soft_f, &y, &mut rho);
        match tri.solve(&-rho, MIN_PIVOT) {
            Some(dy) => y += dy,
            None => return false,
        }
    }
    add_shares(point, point_f, &y);
    add_shares(soft, soft_f, &y);
    true
}

/// Sets to zero the forces of magnitude at most `ratio` times the largest: contacts at
/// their cone's apex at the optimum, whose room in the cone shrinks with the iterate's gap,
/// so that a direction only they reach asks ever larger corrections of them.
pub(super) fn drop_apex_forces<const D: usize>(
    f: &mut [SVector<f64, D>],
    largest: f64,
    ratio: f64,
) {
    for f in f.iter_mut() {
        if f.norm() <= ratio * largest {
            *f = SVector::zeros();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// G is the inverse of the cone barrier's Hessian (no bounds), for both contact models.
    #[test]
    fn the_metric_inverts_the_barrier_hessian() {
        let none = Bounds {
            max: f64::INFINITY,
            min: f64::NEG_INFINITY,
        };
        let point = PointContact { mu: 0.7 };
        let f = SVector::<f64, 3>::new(0.2, -0.1, 0.9);
        let (mut grad, mut h) = (SVector::zeros(), SMatrix::zeros());
        point.add_barrier(&f, &mut grad, &mut h);
        let e = (h * barrier_metric(&point, &none, &f) - SMatrix::<f64, 3, 3>::identity()).norm();
        assert!(e < 1e-12, "point: |HG - I| = {e:e}");

        let soft = SoftContact {
            mu: 0.5,
            sigma: 2500.0,
        };
        let f = SVector::<f64, 4>::new(0.1, 0.05, 0.8, 0.002);
        let (mut grad, mut h) = (SVector::zeros(), SMatrix::zeros());
        soft.add_barrier(&f, &mut grad, &mut h);
        let e = (h * barrier_metric(&soft, &none, &f) - SMatrix::<f64, 4, 4>::identity()).norm();
        assert!(e < 1e-10, "soft: |HG - I| = {e:e}");
    }

    /// With a bound, G inverts the Hessian of the cone and bound barriers together; a bound
    /// met exactly blocks the normal direction.
    #[test]
    fn a_bound_adds_its_barrier_and_blocks_when_met() {
        let point = PointContact { mu: 0.7 };
        let f = SVector::<f64, 3>::new(0.2, -0.1, 0.9);
        let b = Bounds { max: 1.5, min: 0.5 };
        let (mut grad, mut h) = (SVector::zeros(), SMatrix::zeros());
        point.add_barrier(&f, &mut grad, &mut h);
        h[(NORMAL, NORMAL)] += 1.0 / (0.9f64 - 0.5).powi(2) + 1.0 / (1.5f64 - 0.9).powi(2);
        let e = (h * barrier_metric(&point, &b, &f) - SMatrix::<f64, 3, 3>::identity()).norm();
        assert!(e < 1e-12, "|HG - I| = {e:e}");

        let at_min = Bounds { max: 1.5, min: 0.9 };
        let g = barrier_metric(&point, &at_min, &f);
        assert!(g.column(NORMAL).norm() < 1e-15 * g.norm(), "{g}");
        let l = psd_factor(&g);
        assert!((l * l.transpose() - g).norm() < 1e-14 * g.norm());
    }
}
