//! Runs the primal–dual engine (`pd/`) for a cold solve and records its answer: the
//! solution, the certificate and the state a barrier warm start continues from.

use nalgebra::Vector6;

use crate::solution::Status;
use crate::solver::barrier::ETA;
use crate::solver::certificate::Multipliers;
use crate::solver::objective::Mode;
use crate::solver::pd::{Contacts, Outcome, Problem, Rules};
use crate::solver::{NewtonSystem, Solver};

/// A primal–dual run that fails with a bound proving forces at least this many internal
/// force units (the wrench's norm) starts again with the bound's force as the unit.
pub(crate) const RESTART_FORCE_RATIO: f64 = 10.0;

/// The engine's view of the solver's problem (a macro: it borrows fields of the solver, not
/// the whole solver, so that the engine can be borrowed beside it).
macro_rules! pd_problem {
    ($s:expr) => {
        Problem {
            point: Contacts {
                cones: &$s.point.cones,
                bounds: &$s.point.bounds,
                a: &$s.point.a,
            },
            soft: Contacts {
                cones: &$s.soft.cones,
                bounds: &$s.soft.bounds,
                a: &$s.soft.a,
            },
            point_f: &mut $s.point.f,
            soft_f: &mut $s.soft.f,
            w: $s.w,
            null_mask: $s.frame.null_mask,
            lambda: $s.frame.lambda,
        }
    };
}

impl Solver {
    /// Writes out the primal–dual method's full linear system at its current iterate (call
    /// after a primal–dual solve), for the predictor's right-hand side, with the step the
    /// structured O(M) elimination computes for it:
    ///
    /// ```text
    ///   Aᵀdy − Mᵀdz = q1        (rows of x: forces, then σ)
    ///   A dx        = q2        (the 6 equilibrium rows)
    ///   M dx + W²dz = p         (the rows of every cone)
    /// ```
    ///
    /// with W² written out from the Nesterov–Todd scaling of each cone. Unknowns: per
    /// contact f_i (and a local σ_i), the shared σ (if any), y, then per contact every
    /// cone's dz. None before a primal–dual solve or if the factorisation fails. Allocates;
    /// for tests.
    pub fn primal_dual_system(&mut self) -> Option<NewtonSystem> {
        if self.slots.is_empty() {
            return None;
        }
        let objective = self.objective;
        let pb = pd_problem!(self);
        let sys = self.engines.dense_system(objective, &pb)?;
        Some(NewtonSystem {
            n: sys.n,
            matrix: sys.matrix,
            rhs: sys.rhs,
            step: sys.step,
        })
    }

    /// The primal–dual engine from cold. Status and, when certified, the answer in the
    /// solution and the groups' forces.
    pub(crate) fn primal_dual_engine<K: Mode>(&mut self) -> Status {
        let mut out = self.engine_run();
        // A grasp whose holding forces are far beyond its load leaves the embedding's τ near
        // zero and the KKT factors too inaccurate to finish; its best bound tells the size of
        // the forces, so the engine starts again once in units of that size (the problem is
        // the same; only the internal force unit changes).
        if out.status == Status::NumericalTrouble {
            let force = out.best_bound.max(0.0).powf(1.0 / K::DEGREE as f64);
            let budget_left = self.settings.max_newton_steps > self.steps_used();
            if force >= RESTART_FORCE_RATIO && force.is_finite() && budget_left {
                // The second run's answer stands alone: its bound is the one its dual proves.
                self.set_scale(self.scale * force);
                self.scale_adapted = true;
                out = self.engine_run();
            }
        }
        self.best_bound = out.best_bound;
        self.feasible_forces = out.feasible_forces;
        match out.status {
            Status::Infeasible => self.write_engine_certificate(&out.dual, out.cert_tau),
            Status::PracticallyInfeasible => {
                self.write_engine_certificate(&out.dual, out.cert_tau);
                self.solution.lower_bound = out.bound * self.unit();
            }
            Status::Optimal | Status::UpperTargetMet | Status::LowerTargetExceeded => {
                // The barrier state a warm start from this answer needs: the barrier
                // parameter whose central point meets the tolerance, ν = t·y/τ, and
                // epigraph scalars 1/t above the forces (about where that central point has
                // them).
                let t = self.theta::<K>() / (ETA * self.target_gap(out.value));
                self.it.t = t;
                self.it.nu = out.y_over_tau * t;
                self.it.s = self.epigraph_base::<K>().map_or(0.0, |b| b + 1.0 / t);
                if !K::SHARED {
                    for (u, f) in self.point.u.iter_mut().zip(&self.point.f) {
                        *u = f.norm() + 1.0 / t;
                    }
                    for (u, f) in self.soft.u.iter_mut().zip(&self.soft.f) {
                        *u = f.norm() + 1.0 / t;
                    }
                }
                self.record_optimal::<K>(out.value, out.bound, &out.dual);
                self.record_engine_bound_duals::<K>(&out);
            }
            _ => {}
        }
        out.status
    }

    /// The bound multipliers of an optimal answer (`Solution::bound_multipliers`): the last
    /// iterate's bound-row duals over τ, normalised as that iterate's dual point y/τ is (its
    /// bound is the answer's whenever the last iterate proved the best bound, as at the end
    /// of a converging run).
    fn record_engine_bound_duals<K: Mode>(&mut self, out: &Outcome) {
        let bounded = |g: &[(f64, f64)]| g.iter().any(|b| b.0.is_finite() || b.1.is_finite());
        if !(bounded(&self.point.bounds_user) || bounded(&self.soft.bounds_user)) {
            return; // no bound anywhere: the multipliers stay zero
        }
        let tau = out.tau;
        if !(tau > 0.0 && tau.is_finite()) {
            return;
        }
        for soft in [false, true] {
            let n = if soft {
                self.soft.len()
            } else {
                self.point.len()
            };
            for i in 0..n {
                let d = self.engines.bound_duals(self.objective, soft, i, tau);
                if soft {
                    self.soft.duals[i] = d;
                } else {
                    self.point.duals[i] = d;
                }
            }
        }
        let (_, k) = self.bound_at::<K>(&out.y_over_tau, Multipliers::Stored);
        self.record_bound_multipliers::<K>(Multipliers::Stored, k);
    }

    /// One cold run of the engine at the current scale; its iterations are counted.
    fn engine_run(&mut self) -> Outcome {
        let unit = self.unit();
        let s = &self.settings;
        let rules = Rules {
            abs_tol: s.abs_tol / unit,
            rel_tol: s.rel_tol,
            upper_target: s.upper_target.map(|u| u / unit),
            lower_target: s.lower_target.map(|l| l / unit),
            budget: s.max_newton_steps.saturating_sub(self.steps_used()),
        };
        let mut pb = pd_problem!(self);
        let out = self.engines.solve(self.objective, &mut pb, &rules);
        self.solution.steps.primal_dual += out.iterations;
        out
    }

    /// Stores v (internal) as the certificate in user units, with the bound multipliers of
    /// the engine's rows divided by `tau` (none when `tau` is None).
    fn write_engine_certificate(&mut self, v: &Vector6<f64>, tau: Option<f64>) {
        let vu = self.frame.t.transpose() * v;
        let norm = vu.norm();
        let k = if norm > 0.0 { 1.0 / norm } else { 1.0 };
        let cert = &mut self.solution.cert;
        cert.v = (vu * k).into();
        cert.upper_multipliers.fill(0.0);
        cert.lower_multipliers.fill(0.0);
        if let Some(tau) = tau {
            for (soft, idx) in [(false, &self.point.index), (true, &self.soft.index)] {
                for (i, &user) in idx.iter().enumerate() {
                    let (alpha, beta) = self.engines.bound_duals(self.objective, soft, i, tau);
                    // Multipliers were computed for internal bounds (user/S); in user units
                    // the same α, β appear with N scaled by 1/S, so only the common
                    // normalisation applies.
                    cert.upper_multipliers[user] = alpha * k;
                    cert.lower_multipliers[user] = beta * k;
                }
            }
        }
        self.solution.dual = cert.v;
    }
}
