//! Dual bounds from a given dual vector, for any contacts: the zero-step test of §VII-B.
//!
//! Weak duality (§III-A, eq. 16): for any v ∈ R⁶ with D(v) = Σ_i dist(A_iᵀv, K_i*) > 0,
//! F* ≥ vᵀw / D(v) for the `max_force` objective (and vᵀw / max_i dist for `sum_force`). The
//! bound needs no Newton step, so a dual vector from a *neighbouring* problem (another hand
//! pose, another wrench) can prove the new problem worse than the best found so far and reject
//! it outright. [`Solver::warm_dual_bound`](crate::Solver::warm_dual_bound) does this for a new
//! wrench on unchanged contacts; this module does it when the contacts move.
//!
//! A_iᵀv = (R_iᵀu_i, n̂_i·v_τ) with u_i = v_f + v_τ × p_i (the last entry for soft contacts
//! only), so only the split of u_i into normal and tangential parts matters and no tangent is
//! needed. Normal-force bounds are ignored (their multipliers set to zero), which keeps the
//! bound valid: it bounds a relaxation of the problem.

use crate::{Contact, Objective};

/// Distance of (x, y) ∈ R² × R, given as ‖x‖ and y, to the dual point cone
/// {y ≥ μ‖x‖} (the three cases of §III-A).
pub fn point_dual_distance(xnorm: f64, y: f64, mu: f64) -> f64 {
    if y >= mu * xnorm {
        0.0
    } else if y <= -xnorm / mu {
        (xnorm * xnorm + y * y).sqrt()
    } else {
        (mu * xnorm - y) / (1.0 + mu * mu).sqrt()
    }
}

/// An upper bound on the distance of (x, y, z) (tangential norm ‖x‖, normal y, torsion z) to
/// the soft dual cone {sqrt(‖x‖² + z²/σ) ≤ y/μ}, σ = (μ/γ)²: the best of three points of the
/// cone (the apex; the same point with y raised onto the cone; the point-cone projection of
/// (x, y) with z = 0). Any point of the cone gives a valid, if weaker, bound.
pub fn soft_dual_distance_bound(xnorm: f64, y: f64, z: f64, mu: f64, gamma: f64) -> f64 {
    let sigma = (mu / gamma) * (mu / gamma);
    let r = (xnorm * xnorm + z * z / sigma).sqrt();
    let apex = (xnorm * xnorm + y * y + z * z).sqrt();
    let lift = (mu * r - y).max(0.0);
    let d = point_dual_distance(xnorm, y, mu);
    let flat = (d * d + z * z).sqrt();
    apex.min(lift).min(flat)
}

/// Σ_i dist(A_iᵀv, K_i*) and max_i dist for contacts `contacts` (torque about the global
/// origin, as in the problem format).
pub fn dual_distances(contacts: &[Contact], v: &[f64; 6]) -> (f64, f64) {
    let vf = [v[0], v[1], v[2]];
    let vt = [v[3], v[4], v[5]];
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for c in contacts {
        let nn = c.normal.iter().map(|x| x * x).sum::<f64>().sqrt();
        let n = c.normal.map(|x| x / nn);
        let tp = super::unit::cross(&vt, &c.position);
        let u = [vf[0] + tp[0], vf[1] + tp[1], vf[2] + tp[2]];
        let y = u[0] * n[0] + u[1] * n[1] + u[2] * n[2];
        let uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
        let xnorm = (uu - y * y).max(0.0).sqrt();
        let d = match c.torsion {
            None => point_dual_distance(xnorm, y, c.mu),
            Some(g) => {
                let z = vt[0] * n[0] + vt[1] * n[1] + vt[2] * n[2];
                soft_dual_distance_bound(xnorm, y, z, c.mu, g)
            }
        };
        sum += d;
        max = max.max(d);
    }
    (sum, max)
}

/// The lower bound v proves on the optimum of (contacts, wrench, objective): vᵀw / D(v),
/// +∞ when v lies in every dual cone and vᵀw > 0 (an infeasibility certificate), 0 when v
/// proves nothing. `None` for objectives this module does not bound (`sum_squares`,
/// `max_normal`).
pub fn dual_bound(
    contacts: &[Contact],
    wrench: &[f64; 6],
    objective: Objective,
    v: &[f64; 6],
) -> Option<f64> {
    let (sum, max) = dual_distances(contacts, v);
    let den = match objective {
        Objective::MaxForce => sum,
        Objective::SumForce => max,
        _ => return None,
    };
    let n: f64 = v.iter().zip(wrench).map(|(a, b)| a * b).sum();
    if n.is_nan() || n <= 0.0 || !n.is_finite() {
        return Some(0.0);
    }
    if den > 0.0 {
        Some(n / den)
    } else {
        Some(f64::INFINITY)
    }
}
