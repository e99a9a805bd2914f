//! The paper's primal barrier method (§IV–§VII): phase I to a strictly feasible point or an
//! infeasibility certificate, phase II at a fixed t with certified stopping, and warm starts.
//!
//! Each Newton step assembles the barrier derivatives of every contact into the block-arrow
//! system of `newton.rs` and takes a line search step (`line_search.rs`).

use nalgebra::Vector6;

use crate::lanes::Isa;
use crate::model::ContactModel;
use crate::settings::Method;
use crate::solution::Status;
use crate::solver::certificate::{CERT_TOL, Multipliers};
use crate::solver::group::Group;
use crate::solver::newton::{Local, ReducedFactor, ReducedSums, RhsSums};
use crate::solver::objective::{Mode, SumSquares, with_mode};
use crate::solver::subproblem::{PhaseOne, Subproblem};
use crate::solver::{Solver, WarmState};

/// Relative margin by which a warm start pushes forces inside their cones.
const WARM_MARGIN: f64 = 1e-4;
/// Rounds of equilibrium correction and cone push a warm start tries for a feasible start.
const WARM_PROJECTIONS: usize = 8;
/// Smallest normal force (internal units, relative to the wrench) a warm start leaves.
const WARM_FLOOR: f64 = 1e-4;
/// With [`Method::Auto`], a warm start is tried only when the last solution, rescaled,
/// balances the new wrench to within this fraction of it (after a contact change: the
/// second limit).
const WARM_RESIDUAL_MAX: f64 = 3e-2;
const WARM_RESIDUAL_MAX_CONTACTS: f64 = 1e-3;

/// Fraction of the longest feasible step a line search starts from.
const FRACTION_TO_BOUNDARY: f64 = 0.9;
/// Phase II's fraction to the boundary: lower than phase I's, because a block cut to a tenth
/// of its slack at a large t needs many Newton steps to move back to the central path.
const PHASE2_FRACTION_TO_BOUNDARY: f64 = 0.8;
/// Fraction of the way to the cone boundary a phase I result moves towards the least-norm
/// forces before phase II.
const LEAST_NORM_PULL: f64 = 0.5;
/// Phase II's first t aims at a central point this fraction of the start value from optimal.
const PHASE2_START_GAP: f64 = 0.1;
/// Newton decrement² below which phase II counts as centred and t grows.
const CENTERED: f64 = 2.0;
/// Factor by which phase II's t grows once centred (capped at the target t).
const T_GROWTH: f64 = 30.0;
/// Phase II's t is at least the one whose central point has 1/GAP_AIM of the certified gap
/// (value − best bound), centred or not, as a primal–dual method sets its μ from the gap.
const GAP_AIM: f64 = 2.0;

/// Fraction of the target gap the central point of the final t leaves (§VI-A η).
pub(crate) const ETA: f64 = 0.8;
/// Relative violation accepted from the best phase I certificate candidate when phase I can
/// go no further (step limit, failed line search). The phase I regularisation leaves a dual
/// error that shrinks only slowly with t, so CERT_TOL may be out of reach; this is still a
/// hundredth of the 1e-9 an independent check allows.
const CERT_TOL_FINAL: f64 = 1e-11;
/// Newton decrement² below which phase I counts as centred enough to raise t while no
/// certificate candidate has appeared: a strictly feasible point needs no centring, only
/// a falling s.
const PHASE1_CENTERED: f64 = 2.0;
/// Phase I t grows by this factor whenever its Newton iteration has converged undecided.
const PHASE1_T_GROWTH: f64 = 8.0;
/// Phase I gives up deciding when its barrier gap Θ/t falls below this (internal units):
/// the problem is then within this distance of the feasibility boundary.
const PHASE1_GAP_MIN: f64 = 1e-10;
/// Initial phase I barrier parameter t, relative to Θ₁.
const PHASE1_T0: f64 = 1.0;
/// Newton decrement² below which a fixed-t subproblem counts as converged.
const DECREMENT_TOL: f64 = 1e-6;

/// Why a phase ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Outcome {
    Done(Status),
    /// Phase I found a strictly feasible point.
    Feasible,
    /// A warm start ran out of its step budget.
    WarmFailed,
}

/// A Newton direction: multiplier and shared-scalar steps (block steps live in the groups'
/// factors), and the slope of t·c + φ along it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Direction {
    pub dnu: Vector6<f64>,
    pub ds: f64,
    pub slope: f64,
}

/// The barrier Newton system at the current point, factorised block by block.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Assembled {
    pub sums: ReducedSums,
    pub rhs: RhsSums,
    /// Σ of the blocks' ∂/∂s (the shared scalar's own part excluded).
    gs: f64,
    /// Σ A_i f_i.
    af: Vector6<f64>,
    /// Σ of the blocks' squared residuals.
    res2: f64,
}

impl Assembled {
    fn zero() -> Self {
        Self {
            sums: ReducedSums::zero(),
            rhs: RhsSums::zero(),
            gs: 0.0,
            af: Vector6::zeros(),
            res2: 0.0,
        }
    }
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Barrier derivatives, residual, block factorisation and reduced-system sums at the
    /// current point. Returns false if a block Hessian is not positive definite.
    fn assemble_barrier<K: Subproblem>(
        &mut self,
        isa: Isa,
        nu: &Vector6<f64>,
        s: f64,
        t: f64,
        acc: &mut Assembled,
    ) -> bool {
        // Slices of one known length, so the indexing below needs no bounds checks.
        let n = self.len();
        let (cones, bounds, u) = (&self.cones[..n], &self.bounds[..n], &self.u[..n]);
        let (a_all, f_all) = (&self.a[..n], &self.f[..n]);
        let grad = &mut self.grad[..n];
        for i in 0..n {
            let a = &a_all[i];
            let f = &f_all[i];
            let d = K::block(&cones[i], &bounds[i], f, u[i], s, t);
            let rf = d.g + a.tr_mul(nu);
            grad[i] = (d.g, d.gu);
            acc.res2 += rf.norm_squared();
            let mut h = d.h;
            let mut local = None;
            if K::LOCAL {
                // Eliminate the local scalar inside the block: a rank-one update.
                h = K::local_reduced(&d, f, u[i]);
                local = Some(Local {
                    hfu: d.hfu,
                    huu: d.huu,
                });
                acc.res2 += d.gu * d.gu;
            }
            let shared = K::SHARED.then(|| (&d.q, d.hss, K::schur(&d, f, s)));
            self.blocks.set_block(i, &h, local, shared);
            self.blocks.set_rhs(i, &-rf, -d.gu);
            if K::SHARED {
                acc.gs += d.gs;
            }
            acc.af += a * f;
        }
        self.blocks.factor(isa, K::SHARED, K::LOCAL, &mut acc.sums) && {
            self.blocks.forward(isa, K::SHARED, K::LOCAL, &mut acc.rhs);
            true
        }
    }

    /// Σ_i ∇_f ψᵀ df_i + ∂_u ψ du_i: the slope of t·c + φ along the step (shared part excluded).
    pub(crate) fn slope<K: Subproblem>(&self) -> f64 {
        let mut s = 0.0;
        for ((dx, du), (g, gu)) in self.step.iter().zip(&self.grad) {
            s += g.dot(dx);
            if K::LOCAL {
                s += gu * du;
            }
        }
        s
    }
}

impl Solver {
    /// Assembles the Newton system at the current point: the factorised blocks, the
    /// residual norm and the equilibrium residual norm.
    pub(crate) fn assemble<K: Subproblem>(&mut self) -> Option<(Assembled, f64, f64)> {
        let mut acc = Assembled::zero();
        let (nu, s, t) = (self.it.nu, self.it.s, self.it.t);
        let isa = self.isa;
        if !self.point.assemble_barrier::<K>(isa, &nu, s, t, &mut acc)
            || !self.soft.assemble_barrier::<K>(isa, &nu, s, t, &mut acc)
        {
            return None;
        }
        let (gs, _) = K::shared_terms(s, t);
        acc.gs += gs;
        let rp = acc.af + self.w;
        let rs = if K::SHARED { acc.gs } else { 0.0 };
        let norm = (acc.res2 + rs * rs + rp.norm_squared()).sqrt();
        Some((acc, norm, rp.norm()))
    }

    /// Solves the reduced system (§V) and back-substitutes the block steps.
    pub(crate) fn direction<K: Subproblem>(&mut self, acc: &Assembled) -> Option<Direction> {
        let rp = acc.af + self.w;
        let rs = if K::SHARED { acc.gs } else { 0.0 };
        let own = K::SHARED.then(|| K::shared_terms(self.it.s, self.it.t).1);
        let reduced = ReducedFactor::new(&acc.sums, own, &self.frame.null_mask)?;
        let (ds, dnu) = reduced.solve(&acc.rhs, -rs, &-rp, K::SHARED)?;
        self.back_substitute::<K>(ds, &dnu);
        let slope = self.point.slope::<K>()
            + self.soft.slope::<K>()
            + if K::SHARED { acc.gs * ds } else { 0.0 };
        Some(Direction { dnu, ds, slope })
    }

    /// Back-substitutes every block's step from (ds, dν).
    pub(crate) fn back_substitute<K: Subproblem>(&mut self, ds: f64, dnu: &Vector6<f64>) {
        let isa = self.isa;
        self.point.blocks.back(isa, ds, dnu, K::SHARED, K::LOCAL);
        self.soft.blocks.back(isa, ds, dnu, K::SHARED, K::LOCAL);
        self.point.gather_step();
        self.soft.gather_step();
    }

    /// Equilibrium residual small enough to count as satisfied, relative to the wrench
    /// (norm one internally) and the forces' magnitude `force`.
    pub(crate) fn is_feasible(&self, rp: f64, force: f64) -> bool {
        rp <= 1e-10 * (1.0 + force.abs())
    }

    /// Θ of the objective's phase II.
    pub(crate) fn theta<K: Mode>(&self) -> f64 {
        self.point.theta(K::THETA_OBJECTIVE) + self.soft.theta(K::THETA_OBJECTIVE)
    }

    /// Phase I: from the least-norm forces to a strictly feasible point or a certificate.
    pub(crate) fn phase_one(&mut self) -> Outcome {
        let lw = self.lambda_pinv(&self.w);
        self.point.set_least_norm(&lw);
        self.soft.set_least_norm(&lw);
        let viol = self
            .point
            .phase1_violation()
            .max(self.soft.phase1_violation());
        if viol < 0.0 {
            return Outcome::Feasible;
        }
        let theta1 = self.point.theta(0.0) + self.soft.theta(0.0) + PhaseOne::THETA_SHARED;
        self.it.s = viol + 0.1 * viol.max(0.0) + 1e-2;
        self.it.nu = Vector6::zeros();
        self.it.t = PHASE1_T0 * theta1 / (1.0 + self.it.s);
        // Best certificate candidate so far: (relative dual-cone violation, v, t, s).
        let mut best: Option<(f64, Vector6<f64>, f64, f64)> = None;
        // Whether the last dual estimate drives w (n > 0): the problem looks infeasible.
        let mut drive = false;
        loop {
            if self.steps_used() >= self.settings.max_newton_steps {
                return self.phase_one_stuck(best, Status::IterationLimit);
            }
            let Some((acc, r0, rp)) = self.assemble::<PhaseOne>() else {
                return self.phase_one_stuck(best, Status::NumericalTrouble);
            };
            let feasible = self.is_feasible(rp, self.it.s);
            let Some(dir) = self.direction::<PhaseOne>(&acc) else {
                return Outcome::Done(Status::NumericalTrouble);
            };
            self.solution.steps.phase1 += 1;
            if feasible {
                // Farkas: v = ν⁺/t with the barrier's bound multipliers certifies
                // infeasibility if it lies in the dual cones (to roundoff) and drives w.
                let v = (self.it.nu + dir.dnu) / self.it.t;
                let m = Multipliers::Barrier {
                    t: self.it.t,
                    shift: self.it.s,
                };
                let parts = self.dual_parts(&v, m);
                let n = v.dot(&self.w) + parts.bound_term;
                let violation = parts.violation();
                drive = n > 0.0;
                if n > 0.0 && violation <= CERT_TOL {
                    self.write_certificate(&v, Some(m));
                    return Outcome::Done(Status::Infeasible);
                }
                if n > 0.0 && best.is_none_or(|b| violation < b.0) {
                    best = Some((violation, v, self.it.t, self.it.s));
                }
                if -dir.slope < DECREMENT_TOL && theta1 / self.it.t < PHASE1_GAP_MIN {
                    let (bound, _) = with_mode!(self.objective, K => K::bound(n, &parts));
                    self.write_certificate(&v, Some(m));
                    self.solution.lower_bound = bound * self.unit();
                    return Outcome::Done(Status::PracticallyInfeasible);
                }
            }
            if self
                .line_search::<PhaseOne>(&dir, r0, feasible, FRACTION_TO_BOUNDARY)
                .is_none()
            {
                return self.phase_one_stuck(best, Status::NumericalTrouble);
            }
            if self.it.s < 0.0 {
                return Outcome::Feasible;
            }
            // Once w is driven, centre fully before raising t: raising it at loosely centred
            // points reached numerical trouble before the certificate was exact (measured: 7
            // of 200 infeasible objectives-bounds lines left uncertified).
            let centred = if drive {
                DECREMENT_TOL
            } else {
                PHASE1_CENTERED
            };
            if -dir.slope < centred {
                self.it.t *= PHASE1_T_GROWTH;
            }
        }
    }

    /// Phase I cannot continue: report the best certificate candidate if it is within
    /// [`CERT_TOL_FINAL`], else end with `status` (uncertified).
    fn phase_one_stuck(
        &mut self,
        best: Option<(f64, Vector6<f64>, f64, f64)>,
        status: Status,
    ) -> Outcome {
        if cfg!(feature = "trace") {
            eprintln!(
                "phase I stuck ({status:?}), best candidate violation {:?}",
                best.map(|b| b.0)
            );
        }
        match best {
            Some((violation, v, t, s)) if violation <= CERT_TOL_FINAL => {
                self.write_certificate(&v, Some(Multipliers::Barrier { t, shift: s }));
                Outcome::Done(Status::Infeasible)
            }
            _ => Outcome::Done(status),
        }
    }

    /// Phase II at fixed t with certified stopping; a warm start's `warm_budget` bounds its
    /// Newton steps.
    pub(crate) fn phase_two<K: Mode>(&mut self, warm_budget: Option<u32>) -> Outcome {
        let theta = self.theta::<K>();
        let mut taken = 0u32;
        loop {
            if self.steps_used() >= self.settings.max_newton_steps {
                return Outcome::Done(Status::IterationLimit);
            }
            if warm_budget.is_some_and(|b| taken >= b) {
                return Outcome::WarmFailed;
            }
            let Some((acc, r0, rp)) = self.assemble::<K>() else {
                return Outcome::Done(Status::NumericalTrouble);
            };
            let value = self.current_value::<K>();
            let feasible = self.is_feasible(rp, K::force_scale(value));
            let Some(dir) = self.direction::<K>(&acc) else {
                return Outcome::Done(Status::NumericalTrouble);
            };
            self.solution.steps.phase2 += 1;
            taken += 1;
            let mut next_t = self.it.t;
            self.feasible_forces = feasible;
            if feasible {
                let v = (self.it.nu + dir.dnu) / self.it.t;
                let m = Multipliers::Barrier {
                    t: self.it.t,
                    shift: 0.0,
                };
                let (mut bound, k) = self.bound_at::<K>(&v, m);
                bound = bound.min(value);
                // Any dual point's bound stays valid: keep the best for an early exit.
                self.best_bound = self.best_bound.max(bound);
                if let Some(status) = self.stop_status(value, bound) {
                    self.record_optimal::<K>(value, bound, &(v * k));
                    self.record_bound_multipliers::<K>(m, k);
                    return Outcome::Done(status);
                }
                // Keep t at the value whose central point meets the target (§VI-A), as the
                // bound tells us more about the optimum.
                let t_final = theta / (ETA * self.target_gap(bound.max(value * 0.5)));
                if -dir.slope < CENTERED {
                    next_t = (next_t * T_GROWTH).min(t_final).max(next_t);
                }
                // Not in a warm start: it begins at the last solve's final t, whose central
                // point already meets the tolerance, and following the gap there only added
                // steps (measured on the wrench trajectory: 3.42 against 3.34).
                if warm_budget.is_none() {
                    let gap_t = theta * GAP_AIM / (value - self.best_bound);
                    next_t = next_t.max(gap_t.min(t_final));
                }
            }
            let g = self.line_search::<K>(&dir, r0, feasible, PHASE2_FRACTION_TO_BOUNDARY);
            if g.is_none() {
                return Outcome::Done(Status::NumericalTrouble);
            }
            if next_t > self.it.t {
                self.it.nu *= next_t / self.it.t;
                self.it.t = next_t;
            }
        }
    }

    /// Warm start (§VII-A): previous forces, corrected onto the new equilibrium, pushed inside
    /// the cones, then phase II with a step budget.
    pub(crate) fn warm_start<K: Mode>(&mut self, ws: WarmState) -> Outcome {
        let ratio = ws.scale / self.scale;
        self.point.restore(ratio);
        self.soft.restore(ratio);
        if self.settings.method == Method::Auto {
            // The last solution must nearly balance the new wrench (‖w‖ = 1 internally).
            // Measured on the §VIII families: after a wrench change alone, warm starts from
            // within 3% succeeded in 98% of the tries and beyond it in at most 84%; after a
            // contact change in at most 78% even from within 3%. A failed one costs its
            // budget on top of a cold solve, which the primal–dual method makes in 5–8
            // iterations, so beyond these limits the cold solve is cheaper.
            let r = self.point.af() + self.soft.af() + self.w;
            let limit = if self.contacts_changed {
                WARM_RESIDUAL_MAX_CONTACTS
            } else {
                WARM_RESIDUAL_MAX
            };
            if r.norm() > limit {
                return Outcome::WarmFailed;
            }
        }
        // Alternate projections onto the new equilibrium (least-norm correction) and into
        // the cones (raise f_z): usually one round; if a force still sticks out after the
        // last round, phase II starts infeasible and its Newton steps restore equilibrium.
        for _ in 0..WARM_PROJECTIONS {
            let r = self.point.af() + self.soft.af() + self.w;
            let lr = self.lambda_pinv(&r);
            self.point.correct(&lr);
            self.soft.correct(&lr);
            let moved_point = self.point.push_inside(WARM_MARGIN, WARM_FLOOR);
            let moved_soft = self.soft.push_inside(WARM_MARGIN, WARM_FLOOR);
            if !(moved_point || moved_soft) {
                break;
            }
        }
        self.init_epigraph::<K>(Some((ws.s_slack * ratio, ratio)));
        let t_scale = (self.scale / ws.scale).powi(K::DEGREE);
        // The last solve's final t: its central point already meets the tolerance.
        self.it.t = ws.t * t_scale;
        self.it.nu = self.rows_to_internal(&ws.nu_over_t_rows) * self.it.t;
        self.phase_two::<K>(Some(self.settings.warm_start_max_steps))
    }

    /// Sets the epigraph scalars strictly above the current forces. Cold: a 10% margin.
    /// Warm (`Some((s_slack, ratio))`): the last solution's slacks, rescaled, so the start is
    /// as central as the last solution was (a fresh 10% margin would cost several damped
    /// Newton steps at a large t).
    fn init_epigraph<K: Mode>(&mut self, warm: Option<(f64, f64)>) {
        self.it.s = match (self.epigraph_base::<K>(), warm) {
            (Some(base), Some((slack, _))) if slack > 0.0 => base + slack,
            (Some(base), _) => K::epigraph_start(base),
            (None, _) => 0.0,
        };
        if K::LOCAL {
            match warm {
                Some((_, ratio)) => {
                    self.point.restore_local(ratio, 0.1, 1e-3);
                    self.soft.restore_local(ratio, 0.1, 1e-3);
                }
                None => {
                    self.point.init_local(0.1, 1e-3);
                    self.soft.init_local(0.1, 1e-3);
                }
            }
        }
    }

    /// Moves a strictly feasible force part of the way towards the least-norm forces, which
    /// satisfy the same equilibrium: phase I ends anywhere inside the cones, often with forces
    /// several times the optimum, and this straight-line move (staying strictly inside)
    /// saves phase II its first, heavily damped steps.
    pub(crate) fn pull_toward_least_norm(&mut self) {
        if self.solution.steps.phase1 == 0 {
            return; // already the least-norm forces
        }
        let lw = self.lambda_pinv(&self.w);
        self.point.direct_to_least_norm(&lw);
        self.soft.direct_to_least_norm(&lw);
        let gmax = self
            .point
            .max_step::<SumSquares>(0.0, 0.0)
            .min(self.soft.max_step::<SumSquares>(0.0, 0.0));
        let gamma = (LEAST_NORM_PULL * gmax).min(1.0);
        if gamma > 0.0 {
            self.point.take_step(gamma);
            self.soft.take_step(gamma);
        }
    }

    /// Phase II starting point from a strictly feasible force: epigraph, ν = 0, initial t.
    pub(crate) fn start_phase_two<K: Mode>(&mut self) {
        self.init_epigraph::<K>(None);
        self.it.nu = Vector6::zeros();
        let p = self.current_value::<K>();
        let theta = self.theta::<K>();
        let target = self.target_gap(p).max(PHASE2_START_GAP * p);
        self.it.t = theta / (ETA * target);
    }

    /// The barrier method from cold: phase I, then phase II.
    pub(crate) fn barrier_cold<K: Mode>(&mut self) -> Status {
        match self.phase_one() {
            Outcome::Feasible => self.pull_toward_least_norm(),
            Outcome::Done(status) => return status,
            Outcome::WarmFailed => return Status::NumericalTrouble,
        }
        self.start_phase_two::<K>();
        match self.phase_two::<K>(None) {
            Outcome::Done(status) => status,
            _ => Status::NumericalTrouble,
        }
    }
}
