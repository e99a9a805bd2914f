//! Independent checks of solver answers, written from the problem format alone (not from the
//! solver's internals): forces hold the object, certificates prove infeasibility, dual vectors
//! prove the reported lower bound.

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use fop::{Certificate, Contact, Objective, Problem, Solution, Status};

/// Dot product of 3-vectors.
pub fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product of 3-vectors.
pub fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
pub fn norm(a: &[f64]) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn unit(a: &[f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// A_iᵀv split as (y in the contact's frame-free form): the force the dual exerts along the
/// normal (y_z), the tangential part's norm, and the torsional part n̂ᵀv_τ.
///
/// With u = v_f + v_τ × p: y_z = n̂ᵀu, ‖y_t‖ = ‖u − (n̂ᵀu)n̂‖ (the tangent basis is irrelevant
/// for rotationally symmetric cones), y_τ = n̂ᵀv_τ.
pub fn dual_components(c: &Contact, v: &[f64; 6]) -> (f64, f64, f64) {
    let n = unit(&c.normal);
    let vf = [v[0], v[1], v[2]];
    let vt = [v[3], v[4], v[5]];
    let m = cross(&vt, &c.position);
    let u = [vf[0] + m[0], vf[1] + m[1], vf[2] + m[2]];
    let yz = dot(&n, &u);
    let yt = norm(&[u[0] - yz * n[0], u[1] - yz * n[1], u[2] - yz * n[2]]);
    let ytau = if c.is_soft() { dot(&n, &vt) } else { 0.0 };
    (yz, yt, ytau)
}

/// How far y = (y_t, y_z, y_τ) lies outside K*: μ‖(‖y_t‖, (γ/μ) y_τ)‖ − y_z, clipped at zero.
/// K* = {y : y_z ≥ μ‖(y_x, y_y, (γ/μ)·y_τ)‖}, the dual of ‖(f_x, f_y, μτ/γ)‖ ≤ μ f_z.
pub fn dual_cone_violation(c: &Contact, yz: f64, yt: f64, ytau: f64) -> f64 {
    let tors = match c.torsion {
        Some(g) => g / c.mu * ytau,
        None => 0.0,
    };
    (c.mu * (yt * yt + tors * tors).sqrt() - yz).max(0.0)
}

/// A scale for ‖A_iᵀv‖ used to make violations relative: ‖v‖·(1 + ‖p_i‖).
fn dual_scale(problem: &Problem, v: &[f64; 6]) -> f64 {
    let pmax = problem
        .contacts
        .iter()
        .map(|c| norm(&c.position))
        .fold(0.0, f64::max);
    norm(v) * (1.0 + pmax)
}

/// Checks an infeasibility certificate independently: y_i = A_iᵀv + (α_i − β_i)e_z in K_i* to
/// `rel` relative and N = vᵀw − Σα_i max_i + Σβ_i min_i > 0. Returns N on success.
pub fn check_certificate(problem: &Problem, cert: &Certificate, rel: f64) -> Result<f64, String> {
    let v = &cert.v;
    if v.iter().any(|x| !x.is_finite()) || norm(v) == 0.0 {
        return Err(format!(
            "certificate v = {v:?} is not a nonzero finite vector"
        ));
    }
    let scale = dual_scale(problem, v);
    let mut drive = (0..6).map(|k| v[k] * problem.wrench[k]).sum::<f64>();
    for (i, c) in problem.contacts.iter().enumerate() {
        let a = cert.upper_multipliers[i];
        let b = cert.lower_multipliers[i];
        if a < 0.0 || b < 0.0 {
            return Err(format!("contact {i}: negative bound multiplier ({a}, {b})"));
        }
        if a > 0.0 {
            let Some(max) = c.max_normal else {
                return Err(format!(
                    "contact {i}: upper multiplier {a} without max_normal"
                ));
            };
            drive -= a * max;
        }
        if b > 0.0 {
            let Some(min) = c.min_normal else {
                return Err(format!(
                    "contact {i}: lower multiplier {b} without min_normal"
                ));
            };
            drive += b * min;
        }
        let (yz, yt, ytau) = dual_components(c, v);
        let viol = dual_cone_violation(c, yz + a - b, yt, ytau);
        if viol > rel * scale {
            return Err(format!(
                "contact {i}: A_iᵀv lies outside K_i* by {viol:.3e} (scale {scale:.3e})"
            ));
        }
    }
    if drive <= 0.0 {
        return Err(format!(
            "certificate drive vᵀw − bound terms = {drive:.3e} is not positive"
        ));
    }
    Ok(drive)
}

/// The objective of local forces `f_i` (whole local vectors, torque included).
pub fn objective_value(obj: Objective, forces: &[Vec<f64>]) -> f64 {
    match obj {
        Objective::MaxForce => forces.iter().map(|f| norm(f)).fold(0.0, f64::max),
        Objective::SumForce => forces.iter().map(|f| norm(f)).sum(),
        Objective::SumSquares => forces.iter().map(|f| norm(f).powi(2)).sum(),
        Objective::MaxNormal => forces
            .iter()
            .map(|f| f[2])
            .fold(f64::NEG_INFINITY, f64::max),
    }
}

/// Checks that the reported forces hold the object: the local and global forces agree (same
/// norm, normal component = f_z), every cone and normal bound holds to `rel` relative, the
/// global forces balance the wrench to `rel` relative, and the reported value is the objective
/// of the forces. Returns the recomputed objective.
pub fn check_forces(problem: &Problem, sol: &Solution, rel: f64) -> Result<f64, String> {
    let m = problem.contacts.len();
    if sol.num_contacts() != m {
        return Err(format!("{} forces for {m} contacts", sol.num_contacts()));
    }
    let mut locals = Vec::with_capacity(m);
    let mut total = [0.0; 6];
    let mut fscale: f64 = norm(&problem.wrench[..3]);
    for (i, c) in problem.contacts.iter().enumerate() {
        let f = sol.force(i).to_vec();
        if f.iter().any(|x| !x.is_finite()) {
            return Err(format!("contact {i}: non-finite force {f:?}"));
        }
        let g = sol.force_global(i);
        let fg = [g[0], g[1], g[2]];
        let fmag = norm(&f[..3]);
        fscale = fscale.max(fmag);
        let n = unit(&c.normal);
        let tol = rel * fmag.max(1e-12) + 1e-12;
        if (norm(&fg) - fmag).abs() > tol || (dot(&fg, &n) - f[2]).abs() > tol {
            return Err(format!(
                "contact {i}: local {f:?} and global {g:?} forces disagree"
            ));
        }
        let tors = match c.torsion {
            Some(gamma) => {
                let tau = f[3];
                let tg = [g[3], g[4], g[5]];
                if norm(&[tg[0] - tau * n[0], tg[1] - tau * n[1], tg[2] - tau * n[2]]) > tol {
                    return Err(format!("contact {i}: global torque {tg:?} is not τ·n̂"));
                }
                c.mu * tau / gamma
            }
            None => 0.0,
        };
        let cone = norm(&[f[0], f[1], tors]) - c.mu * f[2];
        if cone > rel * fmag + 1e-12 {
            return Err(format!(
                "contact {i}: force {f:?} leaves its cone by {cone:.3e}"
            ));
        }
        if let Some(max) = c.max_normal
            && f[2] > max * (1.0 + rel) + 1e-12
        {
            return Err(format!(
                "contact {i}: f_z = {} above max_normal {max}",
                f[2]
            ));
        }
        if let Some(min) = c.min_normal
            && f[2] < min * (1.0 - rel) - 1e-12
        {
            return Err(format!(
                "contact {i}: f_z = {} below min_normal {min}",
                f[2]
            ));
        }
        let tq = cross(&c.position, &fg);
        for k in 0..3 {
            total[k] += fg[k];
            total[3 + k] += tq[k] + g[3 + k];
        }
        locals.push(f);
    }
    let pmax = problem
        .contacts
        .iter()
        .map(|c| norm(&c.position))
        .fold(0.0, f64::max);
    for k in 0..6 {
        let r = (total[k] + problem.wrench[k]).abs();
        let s = if k < 3 {
            fscale
        } else {
            fscale * pmax.max(1e-3)
        };
        // The same absolute slack of 1e-12 as the cone and bound checks above: with no
        // load (w = 0) the forces are numerically zero and their scale alone is no yardstick
        // (fuzz target `solver`: forces of 1e-14 N balancing to 2.5e-14).
        if r > rel * s.max(1e-9) * m as f64 + 1e-12 {
            return Err(format!(
                "equilibrium row {k} off by {r:.3e} (force scale {fscale:.3e})"
            ));
        }
    }
    let value = objective_value(problem.objective, &locals);
    if (value - sol.value).abs() > 1e-9 * value.abs().max(1e-9) + rel * value.abs() {
        return Err(format!(
            "reported value {} but the forces give {value}",
            sol.value
        ));
    }
    Ok(value)
}

/// The lower bound a dual vector v proves, recomputed from the problem (contacts without
/// normal-force bounds only; `None` otherwise). dist(y, K*) for a point cone has the closed
/// form of the projection onto a second-order cone; soft cones are handled through the
/// isotropic rescaling ỹ = (y_t, (γ/μ)y_τ, y_z), which maps K* onto a circular cone, and the
/// bound uses an upper estimate of the distance so it stays valid.
pub fn dual_bound(problem: &Problem, v: &[f64; 6]) -> Option<f64> {
    if problem
        .contacts
        .iter()
        .any(|c| c.max_normal.is_some() || c.min_normal.is_some())
    {
        return None;
    }
    let n = (0..6).map(|k| v[k] * problem.wrench[k]).sum::<f64>();
    let mut d = Vec::with_capacity(problem.contacts.len());
    for c in &problem.contacts {
        let (yz, yt, ytau) = dual_components(c, v);
        d.push(match problem.objective {
            Objective::MaxNormal => dual_cone_violation(c, yz, yt, ytau),
            _ => soc_distance_upper(c, yz, yt, ytau),
        });
    }
    let b = match problem.objective {
        Objective::MaxForce | Objective::MaxNormal => n / d.iter().sum::<f64>(),
        Objective::SumForce => n / d.iter().copied().fold(0.0, f64::max),
        Objective::SumSquares => {
            if n <= 0.0 {
                0.0
            } else {
                n * n / d.iter().map(|x| x * x).sum::<f64>()
            }
        }
    };
    Some(b)
}

/// dist(y, K*) for the second-order cone {y_z ≥ μ‖y_t‖} (closed form), or for a soft cone
/// {y_z ≥ μ‖(y_t, k·y_τ)‖}, k = γ/μ, the distance to the nearest of its boundary rays
/// (cos φ·ŷ_t/μ, sin φ/(μk), 1)·z, z ≥ 0: for each φ the best z is a closed-form
/// projection, and φ is found by a dense scan refined by golden-section search. Every
/// candidate lies in K*, so the result can only overestimate dist and the bound stays valid.
fn soc_distance_upper(c: &Contact, yz: f64, yt: f64, ytau: f64) -> f64 {
    let mu = c.mu;
    let k = c.torsion.map_or(0.0, |g| g / c.mu);
    if yz >= mu * (yt * yt + k * k * ytau * ytau).sqrt() {
        return 0.0;
    }
    if c.torsion.is_none() {
        if mu * yz <= -yt {
            return (yt * yt + yz * yz).sqrt();
        }
        return (mu * yt - yz) / (1.0 + mu * mu).sqrt();
    }
    // Distance from y to the ray through (cos φ/μ, sin φ/(μk), 1) (tangential along y_t).
    let ray = |phi: f64| -> f64 {
        let d = [phi.cos() / mu, phi.sin() / (mu * k), 1.0];
        let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let z = ((yt * d[0] + ytau * d[1] + yz * d[2]) / dd).max(0.0);
        ((yt - z * d[0]).powi(2) + (ytau - z * d[1]).powi(2) + (yz - z * d[2]).powi(2)).sqrt()
    };
    let n = 720;
    let step = std::f64::consts::TAU / n as f64;
    let mut best = (0.0, ray(0.0));
    for i in 1..n {
        let phi = -std::f64::consts::PI + i as f64 * step;
        let d = ray(phi);
        if d < best.1 {
            best = (phi, d);
        }
    }
    // Golden-section search in the bracket around the best sample.
    let (mut a, mut b) = (best.0 - step, best.0 + step);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (ray(x1), ray(x2));
    for _ in 0..80 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = ray(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = ray(x2);
        }
    }
    best.1.min(f1).min(f2)
}

/// Whether a status is one the corpus reference can be compared with.
pub fn is_certified(status: Status) -> bool {
    matches!(status, Status::Optimal | Status::Infeasible)
}

/// Checks a solve's answer independently, whatever its status: an optimal answer's forces
/// hold the object (to 1e-6 relative), its bound is below its value and within the
/// tolerance, and its dual vector proves (almost) that bound; an infeasible answer's
/// certificate passes [`check_certificate`] at 1e-9; a practically infeasible one has a
/// bound above 10⁴ times the wrench that its dual vector proves. Every other status is an
/// error.
pub fn verify_solution(
    problem: &Problem,
    sol: &Solution,
    rel_tol: f64,
    abs_tol: f64,
) -> Result<(), String> {
    match sol.status {
        Status::Optimal => {
            check_forces(problem, sol, 1e-6)?;
            if sol.lower_bound.is_nan() || sol.lower_bound > sol.value {
                return Err(format!(
                    "bound {} above value {}",
                    sol.lower_bound, sol.value
                ));
            }
            let gap = sol.value - sol.lower_bound;
            let allowed = rel_tol * sol.lower_bound.max(0.0) + abs_tol;
            if gap > allowed * (1.0 + 1e-9) {
                return Err(format!("gap {gap:e} above tolerance {allowed:e}"));
            }
            if let Some(b) = dual_bound(problem, &sol.dual)
                && b < sol.lower_bound * (1.0 - 1e-6) - 1e-9
            {
                return Err(format!(
                    "dual proves {b}, reported bound {}",
                    sol.lower_bound
                ));
            }
            Ok(())
        }
        Status::Infeasible => {
            let cert = sol
                .certificate()
                .ok_or("infeasible without a certificate")?;
            check_certificate(problem, cert, 1e-9).map(|_| ())
        }
        Status::PracticallyInfeasible => {
            // The bound must be absurd for the load (the solver's limit is 10⁶ in its own
            // normalised units; 10⁴ leaves room for the normalisation) and, where it can be
            // computed here, proved by the reported dual vector.
            let w = norm(&problem.wrench).max(1e-300);
            let force = match problem.objective {
                Objective::SumSquares => sol.lower_bound.max(0.0).sqrt(),
                _ => sol.lower_bound,
            };
            if force.is_nan() || force <= 1e4 * w {
                return Err(format!(
                    "practically infeasible with bound only {}",
                    sol.lower_bound
                ));
            }
            match dual_bound(problem, &sol.dual) {
                Some(b) if b < sol.lower_bound * (1.0 - 1e-3) => Err(format!(
                    "practically infeasible: dual proves {b}, reported bound {}",
                    sol.lower_bound
                )),
                _ => Ok(()),
            }
        }
        s => Err(format!(
            "undecided: {s:?} (value {}, bound {})",
            sol.value, sol.lower_bound
        )),
    }
}
