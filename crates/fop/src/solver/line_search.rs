//! The barrier method's backtracking line search (§IV-C).
//!
//! From a point in equilibrium, the feasible Newton method: Armijo on t·c + φ, computed from
//! the slacks' relative changes so it stays accurate when t is large. From a point out of
//! equilibrium, the infeasible-start method: the residual norm must fall by (1 − αγ). Either
//! way the step first stops short of the nearest cone boundary.

use nalgebra::Vector6;

use crate::model::ContactModel;
use crate::solver::Solver;
use crate::solver::barrier::Direction;
use crate::solver::group::Group;
use crate::solver::subproblem::Subproblem;

/// Sufficient residual decrease α and backtracking factor β (§IV-C).
const LS_ALPHA: f64 = 0.01;
const LS_BETA: f64 = 0.5;
/// Smallest step length before the line search gives up.
const LS_MIN: f64 = 1e-14;
/// Newton decrement² below which a full step is taken without testing the decrease.
const NEWTON_FULL_STEP: f64 = 0.1;

/// Sums over contacts a residual evaluation needs.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Residual {
    pub gs: f64,
    pub af: Vector6<f64>,
    pub res2: f64,
}

impl Residual {
    pub fn zero() -> Self {
        Self {
            gs: 0.0,
            af: Vector6::zeros(),
            res2: 0.0,
        }
    }
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Residual sums at the trial point x + γ dx with multipliers `nu` and shared scalar `s`;
    /// false if the trial point leaves the domain.
    pub fn trial<K: Subproblem>(
        &self,
        gamma: f64,
        nu: &Vector6<f64>,
        s: f64,
        t: f64,
        acc: &mut Residual,
    ) -> bool {
        for i in 0..self.len() {
            let (dx, du) = self.step[i];
            let f = self.f[i] + dx * gamma;
            let u = self.u[i] + du * gamma;
            if !K::interior(&self.cones[i], &self.bounds[i], &f, u, s) {
                return false;
            }
            let d = K::block(&self.cones[i], &self.bounds[i], &f, u, s, t);
            let a = &self.a[i];
            let rf = d.g + a.transpose() * nu;
            acc.res2 += rf.norm_squared();
            if K::LOCAL {
                acc.res2 += d.gu * d.gu;
            }
            acc.gs += d.gs;
            acc.af += a * f;
        }
        true
    }

    /// Σ of the blocks' ψ(x + γdx) − ψ(x) (the step must stay inside: γ < max_step).
    pub fn value_change<K: Subproblem>(&self, gamma: f64, s: f64, ds: f64, t: f64) -> f64 {
        let mut v = 0.0;
        for i in 0..self.len() {
            let (dx, du) = &self.step[i];
            v += K::value_change(
                &self.cones[i],
                &self.bounds[i],
                &self.f[i],
                dx,
                self.u[i],
                *du,
                s,
                ds,
                t,
                gamma,
            );
        }
        v
    }

    /// Longest step along the current direction that keeps every block strictly feasible.
    pub fn max_step<K: Subproblem>(&self, s: f64, ds: f64) -> f64 {
        let mut g = f64::INFINITY;
        for i in 0..self.len() {
            let (dx, du) = &self.step[i];
            g = g.min(K::max_step(
                &self.cones[i],
                &self.bounds[i],
                &self.f[i],
                dx,
                self.u[i],
                *du,
                s,
                ds,
            ));
        }
        g
    }
}

impl Solver {
    /// Backtracking line search and step along `dir`, starting from `fraction` of the longest
    /// feasible step (or a full step if that is shorter). From a point in equilibrium
    /// (`feasible`), ν jumps to its Newton estimate. None if no step is accepted.
    pub(crate) fn line_search<K: Subproblem>(
        &mut self,
        dir: &Direction,
        r0: f64,
        feasible: bool,
        fraction: f64,
    ) -> Option<f64> {
        let (nu, s, t) = (self.it.nu, self.it.s, self.it.t);
        let Direction { dnu, ds, slope } = *dir;
        let gmax = K::shared_max_step(s, ds)
            .min(self.point.max_step::<K>(s, ds))
            .min(self.soft.max_step::<K>(s, ds));
        let mut gamma = if gmax > 1.0 { 1.0 } else { fraction * gmax };
        loop {
            let s1 = s + gamma * ds;
            let accept = if !K::shared_interior(s1) {
                false
            } else if feasible {
                // γ < γ_max keeps every block strictly inside.
                let change = self.point.value_change::<K>(gamma, s, ds, t)
                    + self.soft.value_change::<K>(gamma, s, ds, t)
                    + K::shared_value_change(s, ds, t, gamma);
                // Newton decrement λ² = −slope < 0.1: for a self-concordant t·c + φ the full
                // step is inside and decreases it.
                (-slope < NEWTON_FULL_STEP && gamma == 1.0) || change <= LS_ALPHA * gamma * slope
            } else {
                let nu1 = nu + dnu * gamma;
                let mut r = Residual::zero();
                if self.point.trial::<K>(gamma, &nu1, s1, t, &mut r)
                    && self.soft.trial::<K>(gamma, &nu1, s1, t, &mut r)
                {
                    let rs1 = if K::SHARED {
                        r.gs + K::shared_terms(s1, t).0
                    } else {
                        0.0
                    };
                    let rp1 = r.af + self.w;
                    let r1 = (r.res2 + rs1 * rs1 + rp1.norm_squared()).sqrt();
                    r1 <= (1.0 - LS_ALPHA * gamma) * r0
                } else {
                    false
                }
            };
            if accept {
                break;
            }
            gamma *= LS_BETA;
            if gamma < LS_MIN {
                return None;
            }
        }
        self.point.take_step(gamma);
        self.soft.take_step(gamma);
        self.it.s += gamma * ds;
        self.it.nu += if feasible { dnu } else { dnu * gamma };
        Some(gamma)
    }
}
