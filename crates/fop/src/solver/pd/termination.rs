//! When the engine stops, and with what proof.
//!
//! The answer is certified exactly as the barrier method's is (`certificate.rs`): at every
//! iteration y/τ with the bound rows' duals gives a dual bound (valid for any dual point);
//! once the iterate's own gap is near the target, the forces of the friction cones' slacks
//! s/τ are corrected onto the equilibrium and into the cones, which gives a value; the solve
//! stops when the two meet the tolerance. An infeasible answer is reported only when y lies
//! in every dual cone to roundoff and drives the wrench.

use nalgebra::{SVector, Vector6};

use crate::lane_soc::lane;
use crate::lanes::{F, W};
use crate::model::{Bounds, ContactModel, NORMAL};
use crate::solution::Status;
use crate::solver::certificate::{CERT_TOL, DualParts};
use crate::solver::group::Values;
use crate::solver::newton::RhsSums;
use crate::solver::pd::dikin::{barrier_metric_correction, drop_apex_forces};
use crate::solver::pd::engine::{Engine, Problem, trace};
use crate::solver::pd::form::Form;
use crate::solver::pd::residuals::Residuals;
use crate::solver::pd::vars::Chunk;
use crate::solver::pd::walks::Contacts;

/// Corrections onto equilibrium and into the cones tried for a certified primal point.
pub(crate) const CERTIFY_ROUNDS: usize = 4;
/// Rounds of the barrier-metric correction (`dikin.rs`), tried when those fail.
pub(crate) const BARRIER_METRIC_ROUNDS: usize = 6;
/// Forces at most this fraction of the largest count as at their cone's apex (√ε: far
/// below any force a tolerance's gap can tell from zero).
pub(crate) const APEX_RATIO: f64 = 1.5e-8;
/// Relative margin by which a certified point's normal forces sit inside their cones.
pub(crate) const CERTIFY_MARGIN: f64 = 4.0 * f64::EPSILON;
/// Equilibrium residual (relative to the wrench and the forces, internal units) a certified
/// point may have: far below any tolerance's effect on the value, far above roundoff.
pub(crate) const CERTIFY_RESIDUAL: f64 = 1e-12;
/// A primal point is built only when the method's own gap is within this many target gaps
/// (or an early-exit target could be met): before that it cannot certify the tolerance.
pub(crate) const CERTIFY_GAP: f64 = 4.0;
/// Holding forces this many times the wrench (internal units: the wrench has norm one) are
/// infeasible for all practical purposes: a solve that proves every holding force at least
/// this large reports `PracticallyInfeasible` rather than an optimum.
pub(crate) const PRACTICAL_LIMIT: f64 = 1e9;
/// The same for a solve that stops without forces in exact equilibrium: from about this
/// ratio on, the KKT factors of a grasp this close to its feasibility boundary no longer give
/// them (found in 10⁶-problem stress runs). No reference answer in the corpora comes within
/// 10⁴ of it (the largest is 87 times the wrench).
pub(crate) const STOPPED_PRACTICAL_LIMIT: f64 = 1e6;

/// Tolerances, targets and the iteration budget, in the engine's units.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Rules {
    pub abs_tol: f64,
    pub rel_tol: f64,
    pub upper_target: Option<f64>,
    pub lower_target: Option<f64>,
    /// Iterations this solve may take.
    pub budget: u32,
}

impl Rules {
    /// The gap a solve must close, given a value estimate.
    pub fn target_gap(&self, estimate: f64) -> f64 {
        self.abs_tol.max(self.rel_tol * estimate.max(0.0))
    }

    /// How a solve with certified value and bound stops, if it does: within tolerance, or at
    /// one of the early-exit targets.
    pub fn stop(&self, value: f64, bound: f64) -> Option<Status> {
        let gap = value - bound;
        if gap <= self.abs_tol || gap <= self.rel_tol * bound {
            Some(Status::Optimal)
        } else if self.upper_target.is_some_and(|u| value < u) {
            Some(Status::UpperTargetMet)
        } else if self.lower_target.is_some_and(|l| bound > l) {
            Some(Status::LowerTargetExceeded)
        } else {
            None
        }
    }
}

/// How a solve ended (internal units and rows).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Outcome {
    pub status: Status,
    pub iterations: u32,
    /// The answer's value (its forces are in the problem's force buffers) and its certified
    /// lower bound; for a practically infeasible answer, the bound alone.
    pub value: f64,
    pub bound: f64,
    /// The normalised dual vector that proves the bound, or the certificate's v.
    pub dual: Vector6<f64>,
    /// Some(τ) when the certificate's bound multipliers are the rows' duals divided by τ
    /// ([`Engine::bound_duals`]); None when it has none.
    pub cert_tau: Option<f64>,
    /// The forces in the buffers hold the object.
    pub feasible_forces: bool,
    /// The best bound any iterate proved.
    pub best_bound: f64,
    /// y/τ of the last iterate.
    pub y_over_tau: Vector6<f64>,
    /// τ of the last iterate (the bound rows' duals divided by it are the multipliers that
    /// go with `y_over_tau`).
    pub tau: f64,
}

impl<const NP: usize, const NS: usize> Engine<NP, NS> {
    /// An outcome with the engine's current state and no answer.
    pub(super) fn outcome(&self, status: Status) -> Outcome {
        Outcome {
            status,
            iterations: self.iterations,
            value: f64::INFINITY,
            bound: self.best_bound,
            dual: self.best_dual,
            cert_tau: None,
            feasible_forces: false,
            best_bound: self.best_bound,
            y_over_tau: self.g.y / self.g.tau,
            tau: self.g.tau,
        }
    }

    /// Certified stops at the current iterate: an infeasibility certificate from y, or a
    /// primal point (x/τ corrected) and a dual bound (y/τ) that meet the tolerance or a
    /// target.
    pub(super) fn certify<K: Form>(
        &mut self,
        pb: &mut Problem,
        rules: &Rules,
        res: &Residuals,
        parts: &DualParts,
    ) -> Option<Outcome> {
        let (tau, kappa) = (self.g.tau, self.g.kappa);
        if !(tau > 0.0 && tau.is_finite()) {
            return None;
        }
        let v = self.g.y / tau;
        let n = v.dot(&pb.w) + parts.bound_term;
        trace!(
            "   cert n {n:.3e} violation {:.3e} |y| {:.3e}",
            parts.violation(),
            self.g.y.norm()
        );
        if n > 0.0 && parts.violation() <= CERT_TOL {
            let mut out = self.outcome(Status::Infeasible);
            out.dual = v;
            out.cert_tau = Some(tau);
            return Some(out);
        }
        let (bound, k) = K::bound(n, parts);
        if bound > self.best_bound {
            // Any dual point's bound is valid: keep the best, with the vector that proves it.
            self.best_bound = bound;
            self.best_dual = v * k;
        }
        let limit = PRACTICAL_LIMIT.powi(K::DEGREE);
        // Until the iterate's complementarity is near the target gap, the forces it gives
        // cannot be certified; near the feasibility boundary (κ > τ: the embedding heads
        // for a certificate) the forces are tried throughout, as the answer may be a huge
        // optimum rather than a certificate. (At the initial point κ = τ = 1 and nothing
        // can be certified yet.)
        let target = CERTIFY_GAP * rules.target_gap(self.best_bound);
        let worth_trying = (res.pobj - self.best_bound <= target
            && (res.gap <= target || kappa > tau))
            || self.best_bound >= limit
            || rules.upper_target.is_some_and(|u| res.pobj < u)
            || rules.lower_target.is_some_and(|l| self.best_bound > l);
        if !worth_trying {
            return None;
        }
        let value = self.primal_point::<K>(pb)?;
        let bound = self.best_bound.min(value);
        let status = rules.stop(value, bound)?;
        if bound >= limit {
            // Any holding force is astronomically large: within roundoff of the feasibility
            // boundary. The dual point is the (inexact) certificate of that.
            let mut out = self.outcome(Status::PracticallyInfeasible);
            out.dual = v;
            out.cert_tau = Some(tau);
            out.bound = bound;
            return Some(out);
        }
        let mut out = self.outcome(status);
        out.value = value;
        out.bound = bound;
        out.feasible_forces = true;
        Some(out)
    }

    /// The method cannot continue: the last (or a kept earlier) iterate's primal point decides
    /// if it certifies one and meets the tolerance with the best bound, else
    /// a stop with a dual bound beyond the practical limit is a decision (near the
    /// feasibility boundary the KKT factors lose the accuracy an exact equilibrium needs
    /// before the embedding's certificate is exact, but the bound is proved either way).
    pub(super) fn stopped<K: Form>(
        &mut self,
        pb: &mut Problem,
        rules: &Rules,
        status: Status,
    ) -> Outcome {
        let last = if self.g.tau > 0.0 {
            self.primal_point::<K>(pb)
        } else {
            None
        };
        // The last iterate's forces, or else an earlier iterate's, corrected (fuzz target
        // `solver`: with the last iterate's forces within 1e-12 of the best bound, the stop
        // was reported undecided).
        let value = match last {
            Some(value) => Some(value),
            None => self.candidate_point::<K>(pb),
        };
        if let Some(value) = value {
            if self.best_bound >= PRACTICAL_LIMIT.powi(K::DEGREE) {
                // As in `check`: every holding force is astronomically large (fuzz target
                // `solver`: nearly collinear contacts, forces of 1e17 times the wrench found
                // and 1e16 proved, reported undecided).
                let mut out = self.outcome(Status::PracticallyInfeasible);
                out.bound = self.best_bound;
                return out;
            }
            // Forces that hold the object: an answer if they meet the tolerance with the best
            // bound, else feasible forces of an undecided one.
            let bound = self.best_bound.min(value);
            let mut out = self.outcome(rules.stop(value, bound).unwrap_or(status));
            out.value = value;
            if out.status != status {
                out.bound = bound;
            }
            out.feasible_forces = true;
            return out;
        }
        if self.best_bound >= STOPPED_PRACTICAL_LIMIT.powi(K::DEGREE) {
            let mut out = self.outcome(Status::PracticallyInfeasible);
            out.bound = self.best_bound;
            return out;
        }
        self.outcome(status)
    }

    /// A primal point from the iterate, in the problem's force buffers: the forces of the
    /// friction cones' slacks s/τ (strictly inside), moved onto the equilibrium by the
    /// correction that is smallest in the current Nesterov–Todd metric (it barely moves a
    /// contact close to its cone boundary), then into the bounds and cones to roundoff. Its
    /// objective value if it holds the object.
    pub(super) fn primal_point<K: Form>(&mut self, pb: &mut Problem) -> Option<f64> {
        let k = 1.0 / self.g.tau;
        slack_forces(&self.point, &pb.point, pb.point_f, k);
        slack_forces(&self.soft, &pb.soft, pb.soft_f, k);
        // The metric correction is the better one while the KKT factor is accurate; once a
        // round leaves a larger residual than the one before, the least-norm one takes over.
        let mut metric = true;
        let mut last = f64::INFINITY;
        let mut first = f64::INFINITY;
        for round in 0..CERTIFY_ROUNDS {
            let (r, value) = clamped_point::<K>(pb);
            if round == 0 {
                first = r.norm();
            }
            trace!("   certify rp {:.3e} value {value:.9e}", r.norm());
            if certifies::<K>(&r, value) {
                return Some(value);
            }
            metric &= r.norm() < last;
            last = r.norm();
            if !(metric && self.equilibrium_correction::<K>(pb, &r)) {
                let lr = lambda_pinv(&pb.lambda, &r);
                least_norm_correction(&pb.point, pb.point_f, &lr);
                least_norm_correction(&pb.soft, pb.soft_f, &lr);
            }
        }
        // Those rounds failed (at a degenerate optimum they can diverge): keep the slacks if
        // they are the closest to equilibrium yet, for a last try when the method stops.
        if first < self.candidate.residual {
            self.candidate.residual = first;
            slack_forces(&self.point, &pb.point, &mut self.candidate.point, k);
            slack_forces(&self.soft, &pb.soft, &mut self.candidate.soft, k);
        }
        None
    }

    /// The last try of a method that stops without an answer: the kept slack forces
    /// (`candidate`) corrected in the barrier metric at the point itself (`dikin.rs`), then
    /// once more with the forces of contacts at their cones' apex set to zero. Their value if
    /// they hold the object.
    fn candidate_point<K: Form>(&mut self, pb: &mut Problem) -> Option<f64> {
        if !self.candidate.residual.is_finite() {
            return None;
        }
        for drop_apex in [false, true] {
            pb.point_f
                .copy_from_slice(&self.candidate.point[..pb.point_f.len()]);
            pb.soft_f
                .copy_from_slice(&self.candidate.soft[..pb.soft_f.len()]);
            if drop_apex {
                let largest = (pb.point_f.iter().map(|f| f.norm()))
                    .chain(pb.soft_f.iter().map(|f| f.norm()))
                    .fold(0.0, f64::max);
                drop_apex_forces(pb.point_f, largest, APEX_RATIO);
                drop_apex_forces(pb.soft_f, largest, APEX_RATIO);
            }
            if let Some(value) = self.barrier_metric_rounds::<K>(pb) {
                return Some(value);
            }
        }
        None
    }

    /// Rounds of the barrier-metric correction from the forces in the buffers, until they
    /// certify (their value), stop shrinking the residual or run out.
    fn barrier_metric_rounds<K: Form>(&self, pb: &mut Problem) -> Option<f64> {
        let mut last = f64::INFINITY;
        for _ in 0..BARRIER_METRIC_ROUNDS {
            let (r, value) = clamped_point::<K>(pb);
            trace!(
                "   certify (barrier metric) rp {:.3e} value {value:.9e}",
                r.norm()
            );
            if certifies::<K>(&r, value) {
                return Some(value);
            }
            if r.norm().is_nan() || r.norm() >= last {
                return None;
            }
            last = r.norm();
            if !barrier_metric_correction(
                &pb.point,
                pb.point_f,
                &pb.soft,
                pb.soft_f,
                &pb.null_mask,
                &r,
            ) {
                return None;
            }
        }
        None
    }

    /// Adds to the forces the correction δ with Σ A_i δ_i = −r that is smallest in the
    /// metric of the current KKT factor; false if there is none.
    fn equilibrium_correction<K: Form>(&mut self, pb: &mut Problem, r: &Vector6<f64>) -> bool {
        let Some(reduced) = self.reduced.as_ref() else {
            return false;
        };
        let Some((ds, dy)) = reduced.solve(&RhsSums::zero(), 0.0, &-r, K::EPIGRAPH_SHARED) else {
            return false;
        };
        let (point, soft) = (&self.point, &self.soft);
        self.isa.run_fn(
            #[inline(always)]
            || {
                metric_step(point, pb.point_f, ds, &dy, K::EPIGRAPH_SHARED);
                metric_step(soft, pb.soft_f, ds, &dy, K::EPIGRAPH_SHARED);
            },
        );
        true
    }
}

/// Whether forces of objective `value` with equilibrium residual `r` are a certified primal
/// point. (An infinite value, forces that overflowed, would pass any residual test.)
fn certifies<K: Form>(r: &Vector6<f64>, value: f64) -> bool {
    value.is_finite() && r.norm() <= CERTIFY_RESIDUAL * (1.0 + K::force_scale(value))
}

/// Moves the forces into their bounds and cones; their equilibrium residual and value.
fn clamped_point<K: Form>(pb: &mut Problem) -> (Vector6<f64>, f64) {
    clamp_into_cones(&pb.point, pb.point_f, CERTIFY_MARGIN);
    clamp_into_cones(&pb.soft, pb.soft_f, CERTIFY_MARGIN);
    let r = af(&pb.point, pb.point_f) + af(&pb.soft, pb.soft_f) + pb.w;
    let mut values = Values {
        max_fz: f64::NEG_INFINITY,
        ..Values::default()
    };
    add_values(pb.point_f, &mut values);
    add_values(pb.soft_f, &mut values);
    (r, K::value(&values))
}

/// Adds to the forces the back substitution of a right-hand side whose blocks are zero:
/// δ_i = L⁻ᵀ(−Y_iᵀdy − z_i dσ).
#[inline(always)]
fn metric_step<const D: usize, const NO: usize>(
    chunks: &[Chunk<D, NO>],
    f: &mut [SVector<f64, D>],
    ds: f64,
    dy: &Vector6<f64>,
    shared: bool,
) {
    let dy: [F; 6] = crate::lanes::array(|r| F::splat(dy[r]));
    let ds = F::splat(ds);
    for (k, ch) in chunks.iter().enumerate() {
        let d = ch.block.zero_rhs_step(ds, &dy, shared);
        for l in 0..ch.n {
            f[k * W + l] += lane(&d, l);
        }
    }
}

/// f_i = (friction slack s_i)·k in force components.
fn slack_forces<C: ContactModel<D>, const D: usize, const NO: usize>(
    chunks: &[Chunk<D, NO>],
    c: &Contacts<C, D>,
    f: &mut [SVector<f64, D>],
    k: f64,
) {
    for (q, ch) in chunks.iter().enumerate() {
        for l in 0..ch.n {
            let i = q * W + l;
            f[i] = c.cones[i].force_of_soc(&(lane(&ch.fric.s, l) * k));
        }
    }
}

/// Σ A_i f_i.
fn af<C, const D: usize>(c: &Contacts<C, D>, f: &[SVector<f64, D>]) -> Vector6<f64> {
    let mut s = Vector6::zeros();
    for (a, f) in c.a.iter().zip(f) {
        s += a * f;
    }
    s
}

/// Objective values of forces `f`.
fn add_values<const D: usize>(f: &[SVector<f64, D>], v: &mut Values) {
    for f in f {
        let n2 = f.norm_squared();
        let n = n2.sqrt();
        v.max_norm = v.max_norm.max(n);
        v.sum_norm += n;
        v.sum_sq += n2;
        v.max_fz = v.max_fz.max(f[NORMAL]);
    }
}

/// Λ⁺ r: pseudo-inverse of the (diagonal) internal AAᵀ.
fn lambda_pinv(lambda: &Vector6<f64>, r: &Vector6<f64>) -> Vector6<f64> {
    Vector6::from_fn(|k, _| {
        if lambda[k] > 0.0 {
            r[k] / lambda[k]
        } else {
            0.0
        }
    })
}

/// Subtracts the least-norm correction A_iᵀ Λ⁺ r from the forces.
fn least_norm_correction<C, const D: usize>(
    c: &Contacts<C, D>,
    f: &mut [SVector<f64, D>],
    lr: &Vector6<f64>,
) {
    for (a, f) in c.a.iter().zip(f.iter_mut()) {
        *f -= a.tr_mul(lr);
    }
}

/// Moves each force the least way into its bounds and cone: f_z into [min, max], then up to
/// the cone (tangential/μ), or, where the upper bound stops that, the tangential part down to
/// μ f_z; `margin` keeps roundoff from leaving the cone.
fn clamp_into_cones<C: ContactModel<D>, const D: usize>(
    c: &Contacts<C, D>,
    f: &mut [SVector<f64, D>],
    margin: f64,
) {
    for (i, f) in f.iter_mut().enumerate() {
        let cone = c.cones[i];
        let b: &Bounds = &c.bounds[i];
        let mut fz = f[NORMAL].max(cone.tangential(f) / cone.mu() * (1.0 + margin));
        if b.min.is_finite() {
            fz = fz.max(b.min);
        }
        if b.max.is_finite() {
            fz = fz.min(b.max);
        }
        f[NORMAL] = fz;
        let tan = cone.tangential(f);
        let room = cone.mu() * fz / (1.0 + margin);
        if tan > room {
            let k = if tan > 0.0 { room / tan } else { 0.0 };
            for j in 0..D {
                if j != NORMAL {
                    f[j] *= k;
                }
            }
        }
    }
}
