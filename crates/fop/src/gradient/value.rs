//! ∂F*/∂θ by the envelope theorem, contact by contact (see the module documentation of
//! [`crate::gradient`] for the formulas).

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::frame::{Frame, centred_contact_matrix, contact_rotation};
use crate::gradient::degeneracy::{Degeneracy, Pair, rank};
use crate::gradient::{ContactGradient, GradientError, GradientInfo, Gradients};
use crate::model::{ContactModel, NORMAL, PointContact, SoftContact};
use crate::problem::{Objective, Problem};
use crate::solution::{Solution, Status};

/// One contact's data and its part of a primal–dual pair, user units: what the envelope
/// formulas read.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ContactPair<'a> {
    pub pos: Vector3<f64>,
    /// Rotation [x, y, n̂] of the contact's frame (the local forces' frame).
    pub rot: Matrix3<f64>,
    /// Length of the normal as given.
    pub normal_len: f64,
    pub mu: f64,
    pub torsion: Option<f64>,
    /// Normal-force bounds, ±∞ when absent.
    pub max: f64,
    pub min: f64,
    /// Local force (3 or 4 entries).
    pub force: &'a [f64],
    /// Bound multipliers.
    pub alpha: f64,
    pub beta: f64,
}

/// What the envelope formulas give for one contact, with the cone multiplier.
struct Terms {
    grad: ContactGradient,
    /// This contact's part of the objective's multiplier λ_i (dist(y_i, K_i*) for the norm
    /// objectives, the normal shift for `max_normal`, 0 for `sum_squares`).
    lambda: f64,
    /// The friction cone's multiplier z_i (force coordinates, D entries).
    z: [f64; 4],
}

/// The envelope terms of one contact at dual v (user frame).
fn terms(objective: Objective, v: &Vector6<f64>, c: &ContactPair<'_>) -> Terms {
    let vf = Vector3::new(v[0], v[1], v[2]);
    let vt = Vector3::new(v[3], v[4], v[5]);
    let n = c.rot.column(2).into_owned();
    let u = vf + vt.cross(&c.pos);
    let ul = c.rot.transpose() * u;
    let f = c.force;
    let g = c.rot * Vector3::new(f[0], f[1], f[2]);
    let bound = c.alpha - c.beta;
    let mut out = Terms {
        grad: ContactGradient::default(),
        lambda: 0.0,
        z: [0.0; 4],
    };
    let (dmu, dgamma, moment) = match c.torsion {
        None => {
            let cone = PointContact { mu: c.mu };
            let y = SVector::<f64, 3>::new(ul[0], ul[1], ul[2] + bound);
            let (z, lambda) = multiplier(objective, &cone, &y);
            out.lambda = lambda;
            out.z[..3].copy_from_slice(z.as_slice());
            (-(z[NORMAL] * f[NORMAL]) / c.mu, 0.0, Vector3::zeros())
        }
        Some(gamma) => {
            let cone = SoftContact {
                mu: c.mu,
                sigma: (c.mu / gamma) * (c.mu / gamma),
            };
            let y = SVector::<f64, 4>::new(ul[0], ul[1], ul[2] + bound, n.dot(&vt));
            let (z, lambda) = multiplier(objective, &cone, &y);
            out.lambda = lambda;
            out.z.copy_from_slice(z.as_slice());
            let tau = f[3];
            (
                -(z[NORMAL] * f[NORMAL] + z[3] * tau) / c.mu,
                z[3] * tau / gamma,
                n * tau,
            )
        }
    };
    let h = g.cross(&u) + moment.cross(&vt);
    out.grad = ContactGradient {
        position: g.cross(&vt).into(),
        normal: (h.cross(&n) / c.normal_len).into(),
        mu: dmu,
        torsion: dgamma,
        max_normal: if c.max.is_finite() { -c.alpha } else { 0.0 },
        min_normal: if c.min.is_finite() { c.beta } else { 0.0 },
    };
    out
}

/// The friction cone's multiplier z at dual y, and the objective's multiplier λ of the
/// contact: Π_{K*}(y) and dist(y, K*) for the norm objectives, y + λe_z with λ the smallest
/// shift into K* for `max_normal`.
fn multiplier<C: ContactModel<D>, const D: usize>(
    objective: Objective,
    cone: &C,
    y: &SVector<f64, D>,
) -> (SVector<f64, D>, f64) {
    match objective {
        Objective::MaxNormal => {
            let shift = cone.dual_normal_shift(y);
            let mut z = *y;
            z[NORMAL] += shift;
            (z, shift)
        }
        _ => {
            let z = cone.dual_projection(y);
            (z, (y - z).norm())
        }
    }
}

/// The envelope gradients of F* for the `m` contacts `pair(i)` at dual `v`, written with
/// `write(i, gradient)`, and whether F* is differentiable there (`degeneracy.rs`);
/// `rel_gap` is the solve's relative gap (its tolerance).
pub(crate) fn envelope<'a>(
    objective: Objective,
    v: &Vector6<f64>,
    m: usize,
    rel_gap: f64,
    pair: impl Fn(usize) -> ContactPair<'a>,
    mut write: impl FnMut(usize, &ContactGradient),
) -> GradientInfo {
    let mut force: f64 = 0.0;
    let mut level = f64::NEG_INFINITY;
    let mut centre = Vector3::zeros();
    for i in 0..m {
        let c = pair(i);
        let n = c.force.iter().map(|x| x * x).sum::<f64>().sqrt();
        force = force.max(n);
        level = level.max(match objective {
            Objective::MaxNormal => c.force[NORMAL],
            _ => n,
        });
        centre += c.pos;
    }
    centre /= m as f64;
    let l2 = (0..m)
        .map(|i| (pair(i).pos - centre).norm_squared())
        .sum::<f64>()
        / m as f64;
    let size = Frame::length_scale(&centre, l2);
    let delta = (10.0 * rel_gap.max(1e-14).sqrt()).min(0.1);
    let mut test = Degeneracy::new(objective, force, level, delta);
    let mut gram = Matrix6::zeros();
    for i in 0..m {
        let c = pair(i);
        let t = terms(objective, v, &c);
        let d = c.force.len();
        let mut a = SMatrix::<f64, 6, 4>::zeros();
        if d == 4 {
            a.copy_from(&centred_contact_matrix::<4>(&c.rot, &c.pos, &centre, size));
        } else {
            a.fixed_view_mut::<6, 3>(0, 0)
                .copy_from(&centred_contact_matrix::<3>(&c.rot, &c.pos, &centre, size));
        }
        gram += a * a.transpose();
        let mut f = [0.0; 4];
        f[..d].copy_from_slice(c.force);
        test.add(&Pair {
            dim: d,
            f,
            z: t.z,
            lambda: t.lambda,
            mu: c.mu,
            torsion_scale: c.torsion.map_or(1.0, |g| c.mu / g),
            max: c.max,
            min: c.min,
            alpha: c.alpha,
            beta: c.beta,
            a,
        });
        write(i, &t.grad);
    }
    let full_rank = rank(&gram, 1e-14) == 6;
    let found = test.finish(full_rank);
    // Zero forces: F* = 0 at a wrench of zero, the apex of a positively homogeneous F*(w).
    let weak = found.weak + u32::from(force == 0.0);
    GradientInfo {
        differentiable: weak == 0 && found.forces_unique && found.dual_unique,
        weak_constraints: weak,
        forces_unique: found.forces_unique,
        dual_unique: found.dual_unique,
    }
}

/// ∂F*/∂θ of an optimal `solution` of `problem` (the solve's own problem: its forces,
/// [`Solution::dual`] and [`Solution::bound_multipliers`]), written into `out` (sized to the
/// problem's contacts; allocates nothing when it already is). `out.wrench` is the dual
/// vector. Errors: the solve was not `Optimal`, or the solution does not fit the problem.
///
/// The same as [`Solver::value_gradients`](crate::Solver::value_gradients), for a solution
/// kept apart from its solver (batches). Answers of the problem-per-lane batch engine
/// (`fop::batch`) do not record bound multipliers yet: for them the `max_normal` and
/// `min_normal` gradients read zero, and so do the multipliers' parts of the μ gradients
/// of bounded contacts (problems without bounds are unaffected).
pub fn value_gradients(
    problem: &Problem,
    solution: &Solution,
    out: &mut Gradients,
) -> Result<GradientInfo, GradientError> {
    if solution.status != Status::Optimal {
        return Err(GradientError::Status(solution.status));
    }
    let m = problem.contacts.len();
    if solution.num_contacts() != m {
        return Err(GradientError::Size(
            "solution contacts",
            m,
            solution.num_contacts(),
        ));
    }
    // Frames are recomputed (as the solver built them) before any output is written.
    for (i, c) in problem.contacts.iter().enumerate() {
        if solution.force(i).len() != c.dim() {
            return Err(GradientError::Size(
                "contact force",
                c.dim(),
                solution.force(i).len(),
            ));
        }
        contact_rotation(i, c).map_err(GradientError::Setup)?;
    }
    out.resize(m);
    let (alpha, beta) = solution.bound_multipliers();
    let v = Vector6::from(solution.dual);
    let info = envelope(
        problem.objective,
        &v,
        m,
        solution.relative_gap(),
        |i| {
            let c = &problem.contacts[i];
            ContactPair {
                pos: Vector3::from(c.position),
                rot: contact_rotation(i, c).unwrap_or_else(|_| Matrix3::identity()),
                normal_len: Vector3::from(c.normal).norm(),
                mu: c.mu,
                torsion: c.torsion,
                max: c.max_normal.unwrap_or(f64::INFINITY),
                min: c.min_normal.unwrap_or(f64::NEG_INFINITY),
                force: solution.force(i),
                alpha: alpha[i],
                beta: beta[i],
            }
        },
        |i, g| out.contacts[i] = *g,
    );
    out.wrench = solution.dual;
    Ok(info)
}

/// An optimal answer given as plain data (array interfaces, answers stored apart from any
/// [`Solution`]): what [`value_gradients_of`] reads.
#[derive(Clone, Copy, Debug)]
pub struct AnswerData<'a> {
    /// The local forces, packed in contact order (3 entries per point contact, 4 per soft).
    pub forces: &'a [f64],
    /// The dual vector ([`Solution::dual`]).
    pub dual: [f64; 6],
    /// The bound multipliers ([`Solution::bound_multipliers`]), one per contact, or empty
    /// when no contact has a normal-force bound (then all zero).
    pub max_multipliers: &'a [f64],
    /// The lower-bound multipliers, as `max_multipliers`.
    pub min_multipliers: &'a [f64],
    /// The solve's relative gap ([`Solution::relative_gap`]): the scale the kink tests
    /// judge at.
    pub relative_gap: f64,
}

/// [`value_gradients`] for an optimal answer given as [`AnswerData`] (status not checked:
/// the caller passes optimal answers only). Allocates nothing once `out` is sized.
/// Errors: sizes that do not fit the problem, or a contact the solver would reject.
pub fn value_gradients_of(
    problem: &Problem,
    answer: &AnswerData<'_>,
    out: &mut Gradients,
) -> Result<GradientInfo, GradientError> {
    let m = problem.contacts.len();
    let dims: usize = problem.contacts.iter().map(|c| c.dim()).sum();
    if answer.forces.len() != dims {
        return Err(GradientError::Size("forces", dims, answer.forces.len()));
    }
    for (what, b) in [
        ("max_multipliers", answer.max_multipliers),
        ("min_multipliers", answer.min_multipliers),
    ] {
        if !b.is_empty() && b.len() != m {
            return Err(GradientError::Size(what, m, b.len()));
        }
    }
    for (i, c) in problem.contacts.iter().enumerate() {
        contact_rotation(i, c).map_err(GradientError::Setup)?;
    }
    // Offsets: i·d when every contact has dimension d, else a prefix sum (mixed models).
    let d0 = problem.contacts.first().map_or(3, |c| c.dim());
    let uniform = problem.contacts.iter().all(|c| c.dim() == d0);
    let offset = |i: usize| {
        if uniform {
            i * d0
        } else {
            problem.contacts[..i].iter().map(|c| c.dim()).sum()
        }
    };
    let bound = |b: &[f64], i: usize| if b.is_empty() { 0.0 } else { b[i] };
    out.resize(m);
    let v = Vector6::from(answer.dual);
    let info = envelope(
        problem.objective,
        &v,
        m,
        answer.relative_gap,
        |i| {
            let c = &problem.contacts[i];
            let o = offset(i);
            ContactPair {
                pos: Vector3::from(c.position),
                rot: contact_rotation(i, c).unwrap_or_else(|_| Matrix3::identity()),
                normal_len: Vector3::from(c.normal).norm(),
                mu: c.mu,
                torsion: c.torsion,
                max: c.max_normal.unwrap_or(f64::INFINITY),
                min: c.min_normal.unwrap_or(f64::NEG_INFINITY),
                force: &answer.forces[o..o + c.dim()],
                alpha: bound(answer.max_multipliers, i),
                beta: bound(answer.min_multipliers, i),
            }
        },
        |i, g| out.contacts[i] = *g,
    );
    out.wrench = answer.dual;
    Ok(info)
}
