//! When a lane's problem stops, with what proof, and its answer in user units
//! (`solver/pd/termination.rs` and `solver/pd_run.rs` lane by lane).
//!
//! At every iteration y/τ gives each lane a dual bound. Lanes whose gap nears the target (or
//! that must stop) get a primal point: the forces of their friction slacks s/τ, corrected
//! onto the equilibrium and into the cones, computed for those lanes together. A lane is
//! infeasible only when y lies in every dual cone to roundoff and drives the wrench.

// Rows and lanes are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Vector3, Vector6};

use crate::lanes::{F, Mask, W};
use crate::model::NORMAL;
use crate::solution::{Solution, Status, Steps};
use crate::solver::certificate::{CERT_TOL, DualParts};
use crate::solver::group::Values;
use crate::solver::pd::{
    CERTIFY_GAP, CERTIFY_MARGIN, CERTIFY_RESIDUAL, CERTIFY_ROUNDS, Form, PRACTICAL_LIMIT,
    STOPPED_PRACTICAL_LIMIT,
};
use crate::solver::pd_run::RESTART_FORCE_RATIO;

use super::kernel::LaneDualSums;
use super::reduced::lanes;
use super::step::LaneResiduals;
use super::{LaneCone, LaneEngine, LaneKernel};

/// How a lane's run ended (internal units and rows; `solver/pd/termination.rs`'s `Outcome`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Stop {
    pub status: Status,
    /// The answer's value (its forces are the lane's primal point) and its certified lower
    /// bound; for a practically infeasible answer, the bound alone.
    pub value: f64,
    pub bound: f64,
    /// The normalised dual vector that proves the bound, or the certificate's v.
    pub dual: Vector6<f64>,
    /// Some(τ) when the certificate's bound multipliers are the rows' duals divided by τ.
    pub cert_tau: Option<f64>,
    /// The primal point holds the object.
    pub feasible: bool,
}

/// What the certification of a lane leaves to do once the primal points are known.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Then {
    /// Ended: the answer is out.
    Ended,
    /// Iterate on.
    Run,
    /// Certify with the primal point, then go on as `after` says if that does not decide.
    Certify { after: Option<Status> },
    /// Stop with this status (and the primal point's value if it holds the object).
    Stopped(Status),
}

impl<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> LaneEngine<K, C, Ch, D> {
    /// A stop of lane `l` with its current best bound and no answer.
    pub(super) fn outcome(&self, l: usize, status: Status) -> Stop {
        let lane = &self.lanes[l];
        Stop {
            status,
            value: f64::INFINITY,
            bound: lane.best_bound,
            dual: lane.best_dual,
            cert_tau: None,
            feasible: false,
        }
    }

    /// Certified stops of every lane in `live` at the current iterate, and stops for lanes out
    /// of budget or whose factorisation failed; ended lanes' answers go to `done`. Returns the
    /// lanes that iterate on.
    #[inline(always)]
    pub(super) fn certify(
        &mut self,
        live: Mask,
        res: &LaneResiduals,
        dual: &LaneDualSums,
        done: &mut dyn FnMut(usize, &crate::solution::Solution),
    ) -> Mask {
        let limit = PRACTICAL_LIMIT.powi(K::DEGREE);
        let mut then = [Then::Ended; W];
        let mut point = Mask::default();
        for l in lanes(live) {
            let (tau, kappa) = (self.g.tau.0[l], self.g.kappa.0[l]);
            let lane = &self.lanes[l];
            let out_of_budget = lane.run_iterations >= lane.rules.budget;
            let unfactored = !self.factor.ok.lane(l);
            let after = if out_of_budget {
                Some(Status::IterationLimit)
            } else if unfactored {
                Some(Status::NumericalTrouble)
            } else {
                None
            };
            let mut worth = false;
            if tau > 0.0 && tau.is_finite() {
                let v = Vector6::from_fn(|r, _| self.g.y[r].0[l] / tau);
                let w = Vector6::from_fn(|r, _| self.w[r].0[l]);
                let parts = DualParts {
                    bound_term: dual.bound_term.0[l],
                    sum_dist: dual.sum_dist.0[l],
                    max_dist: dual.max_dist.0[l],
                    sum_dist2: dual.sum_dist2.0[l],
                    sum_shift: dual.sum_shift.0[l],
                    sum_norm: dual.sum_norm.0[l],
                    phase1_terms: 0.0,
                };
                let n = v.dot(&w) + parts.bound_term;
                if n > 0.0 && parts.violation() <= CERT_TOL {
                    let mut out = self.outcome(l, Status::Infeasible);
                    out.dual = v;
                    out.cert_tau = Some(tau);
                    self.end(l, out, done);
                    continue;
                }
                let (bound, k) = K::bound(n, &parts);
                let lane = &mut self.lanes[l];
                if bound > lane.best_bound {
                    // Any dual point's bound is valid: keep the best, with its vector.
                    lane.best_bound = bound;
                    lane.best_dual = v * k;
                }
                let rules = &lane.rules;
                let target = CERTIFY_GAP * rules.target_gap(lane.best_bound);
                let (pobj, gap) = (res.pobj.0[l], res.gap.0[l]);
                worth = (pobj - lane.best_bound <= target && (gap <= target || kappa > tau))
                    || lane.best_bound >= limit
                    || rules.upper_target.is_some_and(|u| pobj < u)
                    || rules.lower_target.is_some_and(|lo| lane.best_bound > lo);
            }
            then[l] = if worth {
                Then::Certify { after }
            } else if let Some(status) = after {
                Then::Stopped(status)
            } else {
                Then::Run
            };
            if then[l] != Then::Run && tau > 0.0 && tau.is_finite() {
                point.set(l, true);
            }
        }
        let (holds, value) = if point.any(W) {
            self.primal_point(point)
        } else {
            (Mask::default(), F::splat(f64::INFINITY))
        };
        let mut running = Mask::default();
        for l in lanes(live) {
            let value = holds.lane(l).then_some(value.0[l]);
            match then[l] {
                Then::Ended => {}
                Then::Run => running.set(l, true),
                Then::Stopped(status) => self.stopped(l, status, value, done),
                Then::Certify { after } => {
                    let lane = &self.lanes[l];
                    let decided = value.and_then(|value| {
                        let bound = lane.best_bound.min(value);
                        lane.rules.stop(value, bound).map(|s| (s, value, bound))
                    });
                    if let Some((status, value, bound)) = decided {
                        let tau = self.g.tau.0[l];
                        let out = if bound >= limit {
                            // Any holding force is astronomically large: the dual point is
                            // the (inexact) certificate of that.
                            let mut out = self.outcome(l, Status::PracticallyInfeasible);
                            out.dual = Vector6::from_fn(|r, _| self.g.y[r].0[l] / tau);
                            out.cert_tau = Some(tau);
                            out.bound = bound;
                            out
                        } else {
                            let mut out = self.outcome(l, status);
                            out.value = value;
                            out.bound = bound;
                            out.feasible = true;
                            out
                        };
                        self.end(l, out, done);
                    } else if let Some(status) = after {
                        self.stopped(l, status, value, done);
                    } else {
                        running.set(l, true);
                    }
                }
            }
        }
        running
    }

    /// Stops the lanes in `mask` with `status` after the iterate they have reached.
    #[inline(always)]
    pub(super) fn stop(
        &mut self,
        mask: Mask,
        status: Status,
        done: &mut dyn FnMut(usize, &Solution),
    ) {
        let mut point = Mask::default();
        for l in lanes(mask) {
            point.set(l, self.g.tau.0[l] > 0.0);
        }
        let (holds, value) = self.primal_point(point);
        for l in lanes(mask) {
            let v = holds.lane(l).then_some(value.0[l]);
            self.stopped(l, status, v, done);
        }
    }

    /// Lane `l` cannot continue: its primal point's `value` if that holds the object, else a
    /// stop with a dual bound beyond the practical limit is a decision.
    fn stopped(
        &mut self,
        l: usize,
        status: Status,
        value: Option<f64>,
        done: &mut dyn FnMut(usize, &Solution),
    ) {
        let best = self.lanes[l].best_bound;
        let out = if value.is_none() && best >= STOPPED_PRACTICAL_LIMIT.powi(K::DEGREE) {
            let mut out = self.outcome(l, Status::PracticallyInfeasible);
            out.bound = best;
            out
        } else {
            let mut out = self.outcome(l, status);
            if let Some(value) = value {
                out.value = value;
                out.feasible = true;
            }
            out
        };
        self.end(l, out, done);
    }

    /// Lane `l`'s run has ended with `out`: a run in numerical trouble whose bound proves
    /// forces far beyond the internal unit starts again once in the units of those forces
    /// (`solver/pd_run.rs`); otherwise the answer goes to `done` and the lane is empty.
    pub(super) fn end(&mut self, l: usize, out: Stop, done: &mut dyn FnMut(usize, &Solution)) {
        let lane = &self.lanes[l];
        if out.status == Status::NumericalTrouble && !lane.restarted {
            let force = lane.best_bound.max(0.0).powf(1.0 / K::DEGREE as f64);
            let budget_left = self.settings.max_newton_steps > lane.iterations;
            if force >= RESTART_FORCE_RATIO && force.is_finite() && budget_left {
                let s = lane.scale * force;
                self.set_scale(l, s);
                self.lanes[l].restarted = true;
                return;
            }
        }
        self.write_answer(l, &out);
        let index = self.lanes[l].index.take();
        if let Some(index) = index {
            done(index, &self.solution);
        }
    }

    /// Lane `l`'s answer in user units into `self.solution`.
    fn write_answer(&mut self, l: usize, out: &Stop) {
        let lane = &self.lanes[l];
        let deg = K::DEGREE;
        let unit = lane.scale.powi(deg);
        let pre_t = lane.pre.transpose();
        let sol = &mut self.solution;
        sol.status = out.status;
        sol.steps = Steps {
            primal_dual: lane.iterations,
            ..Steps::default()
        };
        sol.warm_started = false;
        sol.cert.v = [0.0; 6];
        sol.cert.upper_multipliers.fill(0.0);
        sol.cert.lower_multipliers.fill(0.0);
        let user_dual =
            |v: &Vector6<f64>| -> [f64; 6] { (pre_t * v * lane.scale.powi(deg - 1)).into() };
        match out.status {
            Status::Infeasible | Status::PracticallyInfeasible => {
                let vu = pre_t * out.dual;
                let norm = vu.norm();
                let k = if norm > 0.0 { 1.0 / norm } else { 1.0 };
                sol.cert.v = (vu * k).into();
                if let Some(tau) = out.cert_tau {
                    for (i, ch) in self.chunks.iter().enumerate() {
                        let (alpha, beta) = ch.bound_duals(l, tau);
                        sol.cert.upper_multipliers[i] = alpha * k;
                        sol.cert.lower_multipliers[i] = beta * k;
                    }
                }
                sol.dual = sol.cert.v;
                sol.value = f64::INFINITY;
                sol.lower_bound = if out.status == Status::Infeasible {
                    f64::INFINITY
                } else {
                    out.bound * unit
                };
                sol.forces.fill(0.0);
                for g in sol.global.iter_mut() {
                    *g = [0.0; 6];
                }
                return;
            }
            Status::Optimal | Status::UpperTargetMet | Status::LowerTargetExceeded => {
                sol.value = out.value * unit;
                sol.lower_bound = out.bound * unit;
                sol.dual = user_dual(&out.dual);
            }
            _ => {
                sol.value = if out.feasible {
                    out.value * unit
                } else {
                    f64::INFINITY
                };
                sol.lower_bound = lane.best_bound * unit;
                sol.dual = user_dual(&lane.best_dual);
            }
        }
        let scale = lane.scale;
        for i in 0..self.m {
            let f: [f64; D] = crate::lanes::array(|j| {
                if out.feasible {
                    self.forces[i][j].0[l] * scale
                } else {
                    0.0
                }
            });
            let o = sol.offsets[i];
            sol.forces[o..o + D].copy_from_slice(&f);
            let r = &self.rot[i][l];
            let fg = r * Vector3::new(f[0], f[1], f[2]);
            let tau = if D == 4 { f[3] } else { 0.0 };
            let n = r.column(2) * tau;
            sol.global[i] = [fg[0], fg[1], fg[2], n[0], n[1], n[2]];
        }
    }

    /// A primal point of every lane in `want`, in `self.forces`: the forces of the friction
    /// slacks s/τ, moved onto the equilibrium by the correction smallest in the current
    /// Nesterov–Todd metric (or, once that stops helping, the least-norm one), then into the
    /// bounds and cones. The lanes whose point holds the object, and its objective value.
    #[inline(always)]
    pub(super) fn primal_point(&mut self, want: Mask) -> (Mask, F) {
        let k = 1.0 / self.g.tau;
        for (ch, f) in self.chunks.iter().zip(self.forces.iter_mut()) {
            let s = ch.slack_forces(k);
            for j in 0..D {
                f[j] = F::select(want, s[j], f[j]);
            }
        }
        let mut metric = want;
        let mut last = F::splat(f64::INFINITY);
        let mut active = want;
        let mut holds = Mask::default();
        let mut value = F::splat(f64::INFINITY);
        let shared = K::EPIGRAPH_SHARED;
        for _ in 0..CERTIFY_ROUNDS {
            let (r, values) = self.clamp_and_residual(active);
            let mut now = F::zero();
            let mut small = Mask::default();
            let mut rn = F::zero();
            for l in lanes(active) {
                let v = Values {
                    max_norm: values[0].0[l],
                    sum_norm: values[1].0[l],
                    sum_sq: values[2].0[l],
                    max_fz: values[3].0[l],
                };
                let val = K::value(&v);
                now.0[l] = val;
                let norm = Vector6::from_fn(|q, _| r[q].0[l]).norm();
                rn.0[l] = norm;
                small.set(l, norm <= CERTIFY_RESIDUAL * (1.0 + K::force_scale(val)));
            }
            let newly = active.and(small);
            holds = holds.or(newly);
            value = F::select(newly, now, value);
            active = active.and(small.not());
            if !active.any(W) {
                break;
            }
            metric = metric.and(rn.lt(last));
            last = rn;
            let minus_r: [F; 6] = crate::lanes::array(|q| -r[q]);
            let (ds, dy, finite) =
                self.factor
                    .solve(&[F::zero(); 6], F::zero(), F::zero(), &minus_r, shared);
            let by_metric = active.and(metric).and(self.factor.ok).and(finite);
            let least = active.and(by_metric.not());
            let lr: [F; 6] = crate::lanes::array(|a| {
                let mut s = self.gram_inv[a][0] * r[0];
                for b in 1..6 {
                    s = self.gram_inv[a][b].mul_add(r[b], s);
                }
                s
            });
            for (ch, f) in self.chunks.iter().zip(self.forces.iter_mut()) {
                if by_metric.any(W) {
                    let d = ch.metric_step(ds, &dy);
                    for j in 0..D {
                        f[j] += F::select(by_metric, d[j], F::zero());
                    }
                }
                if least.any(W) {
                    let a = ch.a();
                    for j in 0..D {
                        let mut t = a[0][j] * lr[0];
                        for q in 1..6 {
                            t = a[q][j].mul_add(lr[q], t);
                        }
                        f[j] -= F::select(least, t, F::zero());
                    }
                }
            }
        }
        (holds, value)
    }

    /// Moves the forces of the lanes in `active` the least way into their bounds and cones
    /// (`solver/pd/termination.rs`'s `clamp_into_cones`); returns every lane's equilibrium
    /// residual Σ A_i f_i + w and the objective values (max ‖f‖, Σ ‖f‖, Σ ‖f‖², max f_z).
    #[inline(always)]
    fn clamp_and_residual(&mut self, active: Mask) -> ([F; 6], [F; 4]) {
        let mut r = self.w;
        let mut max_norm = F::zero();
        let mut sum_norm = F::zero();
        let mut sum_sq = F::zero();
        let mut max_fz = F::splat(f64::NEG_INFINITY);
        let up_margin = 1.0 + CERTIFY_MARGIN;
        for (ch, f) in self.chunks.iter().zip(self.forces.iter_mut()) {
            let cl = ch.clamp();
            let mu = cl.mu;
            let tangential = |f: &[F; D]| {
                let mut t = f[0] * f[0] + f[1] * f[1];
                if D == 4 {
                    let st = cl.torsion * f[3];
                    t += st * st;
                }
                t.sqrt()
            };
            let tan = tangential(f);
            let mut fz = f[NORMAL].max(tan / mu * up_margin);
            fz = F::select(cl.lower.0, fz.max(cl.lower.1), fz);
            fz = F::select(cl.upper.0, fz.min(cl.upper.1), fz);
            let mut g = *f;
            g[NORMAL] = fz;
            let room = mu * fz / up_margin;
            let over = tan.gt(room);
            let k = F::select(tan.gt(F::zero()), room / tan, F::zero());
            for j in 0..D {
                if j != NORMAL {
                    g[j] = F::select(over, g[j] * k, g[j]);
                }
            }
            for j in 0..D {
                f[j] = F::select(active, g[j], f[j]);
            }
            let mut n2 = f[0] * f[0];
            for j in 1..D {
                n2 = f[j].mul_add(f[j], n2);
            }
            let n = n2.sqrt();
            max_norm = max_norm.max(n);
            sum_norm += n;
            sum_sq += n2;
            max_fz = max_fz.max(f[NORMAL]);
            let a = ch.a();
            for q in 0..6 {
                let mut s = a[q][0] * f[0];
                for j in 1..D {
                    s = a[q][j].mul_add(f[j], s);
                }
                r[q] += s;
            }
        }
        (r, [max_norm, sum_norm, sum_sq, max_fz])
    }
}
