//! Runs the primal–dual engine (`pd/`) for a cold solve and records its answer: the
//! solution, the certificate and the state a barrier warm start continues from.

use nalgebra::Vector6;

use crate::solution::Status;
use crate::solver::Solver;
use crate::solver::barrier::ETA;
use crate::solver::objective::Mode;
use crate::solver::pd::{Contacts, Problem, Rules};

impl Solver {
    /// The primal–dual engine from cold. Status and, when certified, the answer in the
    /// solution and the groups' forces.
    pub(crate) fn primal_dual_engine<K: Mode>(&mut self) -> Status {
        let unit = self.unit();
        let s = &self.settings;
        let rules = Rules {
            abs_tol: s.abs_tol / unit,
            rel_tol: s.rel_tol,
            upper_target: s.upper_target.map(|u| u / unit),
            lower_target: s.lower_target.map(|l| l / unit),
            budget: s.max_newton_steps.saturating_sub(self.steps_used()),
        };
        let mut pb = Problem {
            point: Contacts {
                cones: &self.point.cones,
                bounds: &self.point.bounds,
                a: &self.point.a,
            },
            soft: Contacts {
                cones: &self.soft.cones,
                bounds: &self.soft.bounds,
                a: &self.soft.a,
            },
            point_f: &mut self.point.f,
            soft_f: &mut self.soft.f,
            w: self.w,
            null_mask: self.frame.null_mask,
            lambda: self.frame.lambda,
        };
        let out = self.engines.solve(self.objective, &mut pb, &rules);
        self.solution.steps.primal_dual += out.iterations;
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
            }
            _ => {}
        }
        out.status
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
