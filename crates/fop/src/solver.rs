//! The solver: setup, phase I, fixed-t barrier phase II, warm start, certified stopping.
//!
//! Allocation contract: [`Solver::new`] allocates everything; [`Solver::solve`],
//! [`Solver::set_wrench`], [`Solver::set_contact`], [`Solver::set_mu`] and
//! [`Solver::set_targets`] allocate nothing.

use nalgebra::{Matrix6, Vector3, Vector6};

use crate::frame::{Frame, contact_matrix, contact_rotation};
use crate::group::{DualParts, Group, Reduced, Residual, Values};
use crate::model::{PointContact, SoftContact};
use crate::objective::{MaxForce, MaxNormal, Mode, PhaseOne, SumForce, SumSquares};
use crate::problem::{
    Contact, Field, Objective, Problem, SetupError, validate_contact, validate_wrench,
};
use crate::settings::Settings;
use crate::solution::{Solution, Status, Steps};

/// Relative margin by which a warm start pushes forces inside their cones.
const WARM_MARGIN: f64 = 1e-4;
/// Rounds of equilibrium correction and cone push a warm start tries for a feasible start.
const WARM_PROJECTIONS: usize = 8;
/// Smallest normal force (internal units, relative to the wrench) a warm start leaves.
const WARM_FLOOR: f64 = 1e-4;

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
const ETA: f64 = 0.8;
/// Line search: sufficient residual decrease α and backtracking factor β (§IV-C).
const LS_ALPHA: f64 = 0.01;
const LS_BETA: f64 = 0.5;
/// Smallest step length before the line search gives up.
const LS_MIN: f64 = 1e-14;
/// A null-direction component of the wrench above this (relative) makes it unreachable.
const NULL_TOL: f64 = 1e-9;
/// Relative violation of dual-cone membership accepted in a certificate (roundoff only).
const CERT_TOL: f64 = 1e-12;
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
/// Newton decrement² below which a full step is taken without testing the decrease.
const NEWTON_FULL_STEP: f64 = 0.1;
/// Newton decrement² below which a fixed-t subproblem counts as converged.
const DECREMENT_TOL: f64 = 1e-6;

/// Why a phase ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    Done(Status),
    /// Phase I found a strictly feasible point.
    Feasible,
    /// A warm start ran out of its step budget.
    WarmFailed,
}

/// Iterate state not held by the groups.
#[derive(Clone, Copy, Debug)]
struct Iterate {
    nu: Vector6<f64>,
    s: f64,
    t: f64,
}

/// A Newton direction: multiplier and shared-scalar steps (block steps live in the groups),
/// and the slope of t·c + φ along it.
#[derive(Clone, Copy, Debug)]
struct Direction {
    dnu: Vector6<f64>,
    ds: f64,
    slope: f64,
}

/// What a warm start restores.
#[derive(Clone, Copy, Debug)]
struct WarmState {
    scale: f64,
    /// Shared epigraph slack of the last solution: s − max‖f_i‖ (max_force) or
    /// s − max f_z,i (max_normal), internal units of that solve.
    s_slack: f64,
    t: f64,
    /// Normalised dual vector of the last solve in user rows (Tᵀv, internal scale), so it
    /// survives a change of frame when a contact moves.
    v_rows: Vector6<f64>,
    /// ν/t of the last solve's final iterate, in user rows like `v_rows`.
    nu_over_t_rows: Vector6<f64>,
}

/// The grasp force optimizer for one grasp: build once, then solve, update and re-solve.
///
/// ```
/// use fop::{Contact, Problem, Objective, Settings, Solver, Status};
/// let c = |p: [f64; 3], n: [f64; 3]| Contact::point(p, n, 0.5);
/// let problem = Problem {
///     contacts: vec![
///         c([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0]),
///         c([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0]),
///         c([0.0, 0.05, 0.0], [0.0, -1.0, 0.0]),
///         c([0.0, -0.05, 0.0], [0.0, 1.0, 0.0]),
///     ],
///     wrench: [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
///     objective: Objective::MaxForce,
/// };
/// let mut solver = Solver::new(&problem, Settings::default()).unwrap();
/// let sol = solver.solve();
/// assert_eq!(sol.status, Status::Optimal);
/// assert!(sol.lower_bound <= sol.value && sol.value <= sol.lower_bound * 1.001);
/// ```
#[derive(Clone, Debug)]
pub struct Solver {
    settings: Settings,
    objective: Objective,
    point: Group<PointContact, 3>,
    soft: Group<SoftContact, 4>,
    /// Where each user contact lives: (is_soft, index in its group).
    slots: Vec<(bool, usize)>,
    frame: Frame,
    w_user: Vector6<f64>,
    /// Internal wrench T w / S with null components removed.
    w: Vector6<f64>,
    /// Null-direction part of T w / S (nonzero ⇒ the wrench is out of range).
    w_null: Vector6<f64>,
    scale: f64,
    has_min_bounds: bool,
    it: Iterate,
    /// Best lower bound proved during this solve (internal units).
    best_bound: f64,
    warm: Option<WarmState>,
    solution: Solution,
}

impl Solver {
    /// Validates the problem and settings, builds frames, contact matrices and every buffer.
    pub fn new(problem: &Problem, settings: Settings) -> Result<Self, SetupError> {
        settings.validate()?;
        if problem.contacts.is_empty() {
            return Err(SetupError::global(
                Field::Contacts,
                "at least one contact is required",
            ));
        }
        validate_wrench(&problem.wrench)?;
        let n_soft = problem.contacts.iter().filter(|c| c.is_soft()).count();
        let mut point = Group::with_capacity(problem.contacts.len() - n_soft);
        let mut soft = Group::with_capacity(n_soft);
        let mut slots = Vec::with_capacity(problem.contacts.len());
        let mut dims = Vec::with_capacity(problem.contacts.len());
        for (i, c) in problem.contacts.iter().enumerate() {
            validate_contact(i, c)?;
            let r = contact_rotation(i, c)?;
            let p = Vector3::from(c.position);
            let max = c.max_normal.unwrap_or(f64::INFINITY);
            let min = c.min_normal.unwrap_or(f64::NEG_INFINITY);
            if let Some(g) = c.torsion {
                slots.push((true, soft.len()));
                soft.push(
                    i,
                    soft_cone(c.mu, g),
                    r,
                    p,
                    contact_matrix::<4>(&r, &p),
                    max,
                    min,
                );
            } else {
                slots.push((false, point.len()));
                point.push(
                    i,
                    PointContact { mu: c.mu },
                    r,
                    p,
                    contact_matrix::<3>(&r, &p),
                    max,
                    min,
                );
            }
            dims.push(c.dim());
        }
        let has_min_bounds = problem.contacts.iter().any(|c| c.min_normal.is_some());
        let mut solver = Self {
            settings,
            objective: problem.objective,
            point,
            soft,
            slots,
            frame: Frame::new(&Vector3::zeros(), 0.0, &Matrix6::identity()),
            w_user: Vector6::from(problem.wrench),
            w: Vector6::zeros(),
            w_null: Vector6::zeros(),
            scale: 1.0,
            has_min_bounds,
            it: Iterate {
                nu: Vector6::zeros(),
                s: 0.0,
                t: 1.0,
            },
            best_bound: 0.0,
            warm: None,
            solution: Solution::new(&dims),
        };
        solver.rebuild_frame();
        Ok(solver)
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The objective being minimised.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// Number of contacts.
    pub fn num_contacts(&self) -> usize {
        self.slots.len()
    }

    /// Number of independent equilibrium directions (6 unless the geometry is degenerate).
    pub fn rank(&self) -> usize {
        self.frame.rank
    }

    /// The current external wrench.
    pub fn wrench(&self) -> [f64; 6] {
        self.w_user.into()
    }

    /// The last solution.
    pub fn solution(&self) -> &Solution {
        &self.solution
    }

    /// Replaces the external wrench; the next solve warm-starts from the last solution.
    pub fn set_wrench(&mut self, wrench: [f64; 6]) -> Result<(), SetupError> {
        validate_wrench(&wrench)?;
        self.w_user = Vector6::from(wrench);
        self.rescale();
        Ok(())
    }

    /// Replaces contact `index` (same kind: point stays point, soft stays soft).
    pub fn set_contact(&mut self, index: usize, contact: &Contact) -> Result<(), SetupError> {
        let Some(&(is_soft, k)) = self.slots.get(index) else {
            return Err(SetupError::global(
                Field::Contacts,
                "contact index out of range",
            ));
        };
        validate_contact(index, contact)?;
        if contact.is_soft() != is_soft {
            return Err(SetupError::contact(
                index,
                Field::Torsion,
                "cannot change a contact between point and soft after setup",
            ));
        }
        let r = contact_rotation(index, contact)?;
        let p = Vector3::from(contact.position);
        let max = contact.max_normal.unwrap_or(f64::INFINITY);
        let min = contact.min_normal.unwrap_or(f64::NEG_INFINITY);
        if is_soft {
            let g = &mut self.soft;
            g.cones[k] = soft_cone(contact.mu, contact.torsion.unwrap_or(1.0));
            g.rot[k] = r;
            g.pos[k] = p;
            g.a_user[k] = contact_matrix::<4>(&r, &p);
            g.bounds_user[k] = (max, min);
        } else {
            let g = &mut self.point;
            g.cones[k] = PointContact { mu: contact.mu };
            g.rot[k] = r;
            g.pos[k] = p;
            g.a_user[k] = contact_matrix::<3>(&r, &p);
            g.bounds_user[k] = (max, min);
        }
        self.has_min_bounds = self.point.bounds_user.iter().any(|b| b.1.is_finite())
            || self.soft.bounds_user.iter().any(|b| b.1.is_finite());
        self.rebuild_frame();
        Ok(())
    }

    /// Changes the friction coefficient of contact `index`.
    pub fn set_mu(&mut self, index: usize, mu: f64) -> Result<(), SetupError> {
        let Some(&(is_soft, k)) = self.slots.get(index) else {
            return Err(SetupError::global(
                Field::Contacts,
                "contact index out of range",
            ));
        };
        if !(mu.is_finite() && mu > 0.0) {
            return Err(SetupError::contact(
                index,
                Field::Mu,
                "must be positive and finite",
            ));
        }
        if is_soft {
            let c = self.soft.cones[k];
            // Keep γ: σ = (μ/γ)², γ = μ/sqrt(σ).
            let gamma = c.mu / c.sigma.sqrt();
            self.soft.cones[k] = soft_cone(mu, gamma);
        } else {
            self.point.cones[k] = PointContact { mu };
        }
        Ok(())
    }

    /// Sets the early-exit targets U (upper) and L (lower) of §VI-A, in objective units.
    pub fn set_targets(&mut self, upper: Option<f64>, lower: Option<f64>) {
        self.settings.upper_target = upper.filter(|u| !u.is_nan());
        self.settings.lower_target = lower.filter(|l| !l.is_nan());
    }

    /// Changes the tolerances (validated as in [`Settings::validate`]).
    pub fn set_tolerances(&mut self, rel_tol: f64, abs_tol: f64) -> Result<(), SetupError> {
        let s = Settings {
            rel_tol,
            abs_tol,
            ..self.settings
        };
        s.validate()?;
        self.settings = s;
        Ok(())
    }

    /// Forgets the last solution, so the next solve starts cold.
    pub fn reset_warm_start(&mut self) {
        self.warm = None;
    }

    /// Dual bound the last solution's dual vector proves for the current wrench and contacts,
    /// without any Newton step (for dual short-circuiting over families of problems). None
    /// before a successful solve or when the wrench has a component the contacts cannot reach.
    pub fn warm_dual_bound(&mut self) -> Option<f64> {
        let warm = self.warm?;
        if !self.w_null.iter().all(|x| *x == 0.0) {
            return None;
        }
        let v = self.rows_to_internal(&warm.v_rows);
        let parts = self.dual_parts(&v, f64::INFINITY, 0.0);
        let n = v.dot(&self.w) + parts.bound_term;
        let (b, _) = self.bound_from(n, &parts);
        Some(b * self.scale.powi(self.degree()))
    }

    fn degree(&self) -> i32 {
        if self.objective == Objective::SumSquares {
            2
        } else {
            1
        }
    }

    /// Recomputes T from the current contacts, then the internal data.
    fn rebuild_frame(&mut self) {
        let n = self.slots.len() as f64;
        let c = (self.point.pos.iter().chain(self.soft.pos.iter()))
            .fold(Vector3::zeros(), |a, p| a + p)
            / n;
        let l2 = (self.point.pos.iter().chain(self.soft.pos.iter()))
            .map(|p| (p - c).norm_squared())
            .sum::<f64>()
            / n;
        let gram = self.point.gram_user() + self.soft.gram_user();
        self.frame = Frame::new(&c, l2, &gram);
        self.rescale();
    }

    /// Recomputes the force scale, internal wrench and internal contact data.
    fn rescale(&mut self) {
        let tw = self.frame.t * self.w_user;
        let mut bound_scale: f64 = 0.0;
        for b in self
            .point
            .bounds_user
            .iter()
            .chain(self.soft.bounds_user.iter())
        {
            if b.1.is_finite() {
                bound_scale = bound_scale.max(b.1);
            }
        }
        let mut s = tw.norm().max(bound_scale);
        if !(s > 0.0 && s.is_finite()) {
            s = 1.0;
        }
        self.scale = s;
        let mut w = tw / s;
        let mut wn = Vector6::zeros();
        for k in 0..6 {
            if self.frame.null_mask[k] != 0.0 {
                wn[k] = w[k];
                w[k] = 0.0;
            }
        }
        self.w = w;
        self.w_null = wn;
        self.point
            .transform(&self.frame.t, &self.frame.null_mask, s);
        self.soft.transform(&self.frame.t, &self.frame.null_mask, s);
    }

    /// Solves the problem as it stands, warm-started from the previous solution when there is
    /// one (and `settings.warm_start`), else cold.
    pub fn solve(&mut self) -> &Solution {
        let warm = self.settings.warm_start;
        self.solve_inner(warm)
    }

    /// Solves from scratch, ignoring any previous solution.
    pub fn solve_cold(&mut self) -> &Solution {
        self.solve_inner(false)
    }

    fn solve_inner(&mut self, warm: bool) -> &Solution {
        self.solution.steps = Steps::default();
        self.solution.warm_started = false;
        self.best_bound = 0.0;
        let status = self.run(warm);
        self.finish(status);
        &self.solution
    }

    fn run(&mut self, warm: bool) -> Status {
        // Wrench outside the range of A: certificate is the null direction.
        let wn = self.w_null.norm();
        let wr = self.w.norm();
        if wn > NULL_TOL * (wn + wr) {
            self.it.nu = self.w_null / wn;
            self.it.t = 1.0;
            self.it.s = 0.0;
            self.write_certificate(&(self.w_null / wn), 1.0, 0.0, true);
            return Status::Infeasible;
        }
        if wr == 0.0 && !self.has_min_bounds {
            // Nothing to resist: zero forces are optimal, the zero dual proves it.
            for f in self.point.f.iter_mut() {
                f.fill(0.0);
            }
            for f in self.soft.f.iter_mut() {
                f.fill(0.0);
            }
            self.it.nu = Vector6::zeros();
            self.it.t = 1.0;
            self.solution.value = 0.0;
            self.solution.lower_bound = 0.0;
            self.solution.dual = [0.0; 6];
            return Status::Optimal;
        }
        if warm && let Some(ws) = self.warm {
            match self.warm_start(ws) {
                Outcome::Done(status) => {
                    self.solution.warm_started = true;
                    return status;
                }
                _ => {
                    self.solution.steps.discarded_warm = self.solution.steps.phase2;
                    self.solution.steps.phase2 = 0;
                }
            }
        }
        match self.phase_one() {
            Outcome::Feasible => self.pull_toward_least_norm(),
            Outcome::Done(status) => return status,
            Outcome::WarmFailed => return Status::NumericalTrouble,
        }
        self.start_phase_two();
        match self.phase_two_dispatch(None) {
            Outcome::Done(status) => status,
            _ => Status::NumericalTrouble,
        }
    }

    fn phase_two_dispatch(&mut self, warm_budget: Option<u32>) -> Outcome {
        match self.objective {
            Objective::MaxForce => self.phase_two::<MaxForce>(warm_budget),
            Objective::SumForce => self.phase_two::<SumForce>(warm_budget),
            Objective::SumSquares => self.phase_two::<SumSquares>(warm_budget),
            Objective::MaxNormal => self.phase_two::<MaxNormal>(warm_budget),
        }
    }

    fn steps_used(&self) -> u32 {
        self.solution.steps.total()
    }

    /// Θ of the current objective's phase II.
    fn theta(&self) -> f64 {
        let per = match self.objective {
            Objective::MaxForce => MaxForce::THETA_OBJECTIVE,
            Objective::SumForce => SumForce::THETA_OBJECTIVE,
            Objective::SumSquares => SumSquares::THETA_OBJECTIVE,
            Objective::MaxNormal => MaxNormal::THETA_OBJECTIVE,
        };
        self.point.theta(per) + self.soft.theta(per)
    }

    /// What the shared epigraph scalar s bounds at the current forces: max ‖f_i‖
    /// (`max_force`) or max f_z,i (`max_normal`); None for objectives without s.
    fn epigraph_base(&self) -> Option<f64> {
        match self.objective {
            Objective::MaxForce | Objective::MaxNormal => {
                let (pn, pz) = self.point.max_norm_and_fz();
                let (sn, sz) = self.soft.max_norm_and_fz();
                Some(if self.objective == Objective::MaxForce {
                    pn.max(sn)
                } else {
                    pz.max(sz)
                })
            }
            _ => None,
        }
    }

    /// Sets the epigraph scalars strictly above the current forces. Cold: a 10% margin.
    /// Warm (`Some((s_slack, ratio))`): the last solution's slacks, rescaled, so the start is
    /// as central as the last solution was (a fresh 10% margin would cost several damped
    /// Newton steps at a large t).
    fn init_epigraph(&mut self, warm: Option<(f64, f64)>) {
        self.it.s = match (self.epigraph_base(), warm) {
            (Some(base), Some((slack, _))) if slack > 0.0 => base + slack,
            (Some(base), _) if self.objective == Objective::MaxForce => 1.1 * base + 1e-3,
            (Some(base), _) => base + 0.1 * base.abs() + 1e-3,
            (None, _) => 0.0,
        };
        if self.objective == Objective::SumForce {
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
    fn pull_toward_least_norm(&mut self) {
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
            self.point.step(gamma);
            self.soft.step(gamma);
        }
    }

    /// Phase II starting point from a strictly feasible force: epigraph, ν = 0, initial t.
    fn start_phase_two(&mut self) {
        self.init_epigraph(None);
        self.it.nu = Vector6::zeros();
        let p = self.current_value();
        let theta = self.theta();
        let target = self.target_gap(p).max(PHASE2_START_GAP * p);
        self.it.t = theta / (ETA * target);
    }

    /// The gap a solve must close, given a value estimate (internal units).
    fn target_gap(&self, estimate: f64) -> f64 {
        let abs = self.settings.abs_tol / self.scale.powi(self.degree());
        abs.max(self.settings.rel_tol * estimate.max(0.0))
    }

    fn current_value(&self) -> f64 {
        let mut v = Values {
            max_fz: f64::NEG_INFINITY,
            ..Values::default()
        };
        self.point.values(&mut v);
        self.soft.values(&mut v);
        match self.objective {
            Objective::MaxForce => v.max_norm,
            Objective::SumForce => v.sum_norm,
            Objective::SumSquares => v.sum_sq,
            Objective::MaxNormal => v.max_fz,
        }
    }

    fn dual_parts(&self, v: &Vector6<f64>, t: f64, shift: f64) -> DualParts {
        let a = self.point.dual_parts(v, t, shift, None);
        let b = self.soft.dual_parts(v, t, shift, None);
        DualParts {
            bound_term: a.bound_term + b.bound_term,
            sum_dist: a.sum_dist + b.sum_dist,
            max_dist: a.max_dist.max(b.max_dist),
            sum_dist2: a.sum_dist2 + b.sum_dist2,
            sum_shift: a.sum_shift + b.sum_shift,
            sum_norm: a.sum_norm + b.sum_norm,
            phase1_terms: a.phase1_terms + b.phase1_terms,
        }
    }

    /// The objective's dual bound (internal units) from numerator N and the dual parts, and
    /// the factor that turns v into the normalised dual (sensitivity).
    fn bound_from(&self, n: f64, p: &DualParts) -> (f64, f64) {
        let den = match self.objective {
            Objective::MaxForce => p.sum_dist,
            Objective::SumForce => p.max_dist,
            Objective::MaxNormal => p.sum_shift,
            Objective::SumSquares => {
                return if n > 0.0 && p.sum_dist2 > 0.0 {
                    (n * n / p.sum_dist2, 2.0 * n / p.sum_dist2)
                } else {
                    (0.0, 0.0)
                };
            }
        };
        if den > 0.0 && n > 0.0 {
            (n / den, 1.0 / den)
        } else {
            (0.0, 0.0)
        }
    }

    /// Assembles the Newton system at the current point: the sums, the residual norm and the
    /// equilibrium residual norm.
    fn assemble<K: Mode>(&mut self) -> Option<(Reduced, f64, f64)> {
        let mut acc = Reduced::zero();
        let Iterate { nu, s, t } = self.it;
        if !self.point.assemble::<K>(&nu, s, t, &mut acc)
            || !self.soft.assemble::<K>(&nu, s, t, &mut acc)
        {
            return None;
        }
        let (gs, hss) = K::shared_terms(s, t);
        acc.gs += gs;
        acc.hss += hss;
        let rp = acc.af + self.w;
        let rs = if K::SHARED { acc.gs } else { 0.0 };
        let norm = (acc.res2 + rs * rs + rp.norm_squared()).sqrt();
        Some((acc, norm, rp.norm()))
    }

    /// Solves the reduced 6×6 system (§V) and back-substitutes the block steps.
    fn direction<K: Mode>(&mut self, acc: &Reduced) -> Option<Direction> {
        let rp = acc.af + self.w;
        let rs = if K::SHARED { acc.gs } else { 0.0 };
        // Schur complement of the shared scalar: its own terms plus the blocks' (each
        // computed stably where the mode knows how). Positive in exact arithmetic.
        let s11 = if K::SHARED {
            K::shared_terms(self.it.s, self.it.t).1 + acc.sigma
        } else {
            1.0
        };
        if s11.is_nan() || s11 <= 0.0 {
            return None;
        }
        let b1 = -rs + acc.ztrho;
        let mut m = acc.s22 + acc.s21 * acc.s21.transpose() / s11;
        for k in 0..6 {
            m[(k, k)] += self.frame.null_mask[k];
        }
        let rhs = (rp - acc.xtrho) - acc.s21 * (b1 / s11);
        let chol = m.cholesky()?;
        let dnu = chol.solve(&rhs);
        let ds = if K::SHARED {
            (b1 + acc.s21.dot(&dnu)) / s11
        } else {
            0.0
        };
        if !(ds.is_finite() && dnu.iter().all(|x| x.is_finite())) {
            return None;
        }
        self.point.back_substitute::<K>(ds, &dnu);
        self.soft.back_substitute::<K>(ds, &dnu);
        let slope = self.point.slope::<K>()
            + self.soft.slope::<K>()
            + if K::SHARED { acc.gs * ds } else { 0.0 };
        Some(Direction { dnu, ds, slope })
    }

    /// Backtracking line search and step. From a point satisfying equilibrium, the feasible
    /// Newton method: Armijo on t·c + φ, and ν jumps to its Newton estimate. Otherwise the
    /// infeasible-start method of §IV-C: the residual norm must fall by (1 − αγ).
    fn line_search<K: Mode>(
        &mut self,
        dir: &Direction,
        r0: f64,
        feasible: bool,
        fraction: f64,
    ) -> Option<f64> {
        let Iterate { nu, s, t } = self.it;
        let Direction { dnu, ds, slope } = *dir;
        // Fraction to the boundary: never aim past 99% of the longest feasible step.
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
        self.point.step(gamma);
        self.soft.step(gamma);
        self.it.s += gamma * ds;
        self.it.nu += if feasible { dnu } else { dnu * gamma };
        Some(gamma)
    }

    /// Equilibrium residual small enough to count as satisfied.
    fn is_feasible(&self, rp: f64, value: f64) -> bool {
        rp <= 1e-10 * (1.0 + value.abs())
    }

    /// Phase I: from the least-norm forces to a strictly feasible point or a certificate.
    fn phase_one(&mut self) -> Outcome {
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
                let parts = self.dual_parts(&v, self.it.t, self.it.s);
                let n = v.dot(&self.w) + parts.bound_term;
                let violation = parts.sum_dist / parts.sum_norm.max(f64::MIN_POSITIVE);
                drive = n > 0.0;
                if n > 0.0 && violation <= CERT_TOL {
                    self.write_certificate(&v, self.it.t, self.it.s, false);
                    return Outcome::Done(Status::Infeasible);
                }
                if n > 0.0 && best.is_none_or(|b| violation < b.0) {
                    best = Some((violation, v, self.it.t, self.it.s));
                }
                if -dir.slope < DECREMENT_TOL && theta1 / self.it.t < PHASE1_GAP_MIN {
                    let (bound, _) = self.bound_from(n, &parts);
                    self.write_certificate(&v, self.it.t, self.it.s, false);
                    self.solution.lower_bound = bound * self.scale.powi(self.degree());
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
        match best {
            Some((violation, v, t, s)) if violation <= CERT_TOL_FINAL => {
                self.write_certificate(&v, t, s, false);
                Outcome::Done(Status::Infeasible)
            }
            _ => Outcome::Done(status),
        }
    }

    /// Phase II at fixed t with certified stopping; a warm start's `warm_budget` bounds its
    /// Newton steps.
    fn phase_two<K: Mode>(&mut self, warm_budget: Option<u32>) -> Outcome {
        let theta = self.theta();
        let mut taken = 0u32;
        let deg = self.degree();
        let unit = self.scale.powi(deg);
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
            let value = self.current_value();
            let feasible = self.is_feasible(rp, value);
            let Some(dir) = self.direction::<K>(&acc) else {
                return Outcome::Done(Status::NumericalTrouble);
            };
            self.solution.steps.phase2 += 1;
            taken += 1;
            let mut next_t = self.it.t;
            if feasible {
                let v = (self.it.nu + dir.dnu) / self.it.t;
                let parts = self.dual_parts(&v, self.it.t, 0.0);
                let n = v.dot(&self.w) + parts.bound_term;
                let (mut bound, k) = self.bound_from(n, &parts);
                bound = bound.min(value);
                let gap = value - bound;
                // Any dual point's bound stays valid: keep the best for an early exit.
                self.best_bound = self.best_bound.max(bound);
                let abs = self.settings.abs_tol / unit;
                let rel = self.settings.rel_tol;
                let mut status = None;
                if gap <= abs || gap <= rel * bound {
                    status = Some(Status::Optimal);
                } else if self.settings.upper_target.is_some_and(|u| value * unit < u) {
                    status = Some(Status::UpperTargetMet);
                } else if self.settings.lower_target.is_some_and(|l| bound * unit > l) {
                    status = Some(Status::LowerTargetExceeded);
                }
                if let Some(status) = status {
                    self.record_optimal(value, bound, &(v * k));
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

    fn record_optimal(&mut self, value: f64, bound: f64, vnorm: &Vector6<f64>) {
        let deg = self.degree();
        let unit = self.scale.powi(deg);
        self.solution.value = value * unit;
        self.solution.lower_bound = bound * unit;
        let vu = self.frame.t.transpose() * vnorm * self.scale.powi(deg - 1);
        self.solution.dual = vu.into();
        let s_slack = self.epigraph_base().map_or(0.0, |base| self.it.s - base);
        self.warm = Some(WarmState {
            scale: self.scale,
            s_slack,
            t: self.it.t,
            v_rows: self.frame.t.transpose() * vnorm,
            nu_over_t_rows: self.frame.t.transpose() * (self.it.nu / self.it.t),
        });
        self.point.save();
        self.soft.save();
    }

    /// Warm start (§VII-A): previous forces, corrected onto the new equilibrium, pushed inside
    /// the cones, then phase II with a step budget.
    fn warm_start(&mut self, ws: WarmState) -> Outcome {
        let ratio = ws.scale / self.scale;
        self.point.restore(ratio);
        self.soft.restore(ratio);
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
        self.init_epigraph(Some((ws.s_slack * ratio, ratio)));
        let deg = self.degree();
        let t_scale = (self.scale / ws.scale).powi(deg);
        // The last solve's final t: its central point already meets the tolerance.
        self.it.t = ws.t * t_scale;
        self.it.nu = self.rows_to_internal(&ws.nu_over_t_rows) * self.it.t;
        self.phase_two_dispatch(Some(self.settings.warm_start_max_steps))
    }

    /// A dual vector stored in user rows, in the current internal rows (null directions,
    /// where no contact acts, zeroed).
    fn rows_to_internal(&self, rows: &Vector6<f64>) -> Vector6<f64> {
        let mut v = self.frame.t_inv_transpose * rows;
        for k in 0..6 {
            if self.frame.null_mask[k] != 0.0 {
                v[k] = 0.0;
            }
        }
        v
    }

    /// Λ⁺ r: pseudo-inverse of the (diagonal) internal AAᵀ.
    fn lambda_pinv(&self, r: &Vector6<f64>) -> Vector6<f64> {
        let mut out = Vector6::zeros();
        for k in 0..6 {
            if self.frame.lambda[k] > 0.0 {
                out[k] = r[k] / self.frame.lambda[k];
            }
        }
        out
    }

    /// Stores v (internal) and the bound multipliers as the certificate in user units.
    fn write_certificate(&mut self, v: &Vector6<f64>, t: f64, shift: f64, null_direction: bool) {
        let vu = self.frame.t.transpose() * v;
        let norm = vu.norm();
        let k = if norm > 0.0 { 1.0 / norm } else { 1.0 };
        let cert = &mut self.solution.cert;
        cert.v = (vu * k).into();
        cert.upper_multipliers.fill(0.0);
        cert.lower_multipliers.fill(0.0);
        if !null_direction {
            let (up, lo) = (&mut cert.upper_multipliers, &mut cert.lower_multipliers);
            self.point
                .dual_parts(v, t, shift, Some((&mut up[..], &mut lo[..])));
            self.soft
                .dual_parts(v, t, shift, Some((&mut up[..], &mut lo[..])));
            // Multipliers were computed for internal bounds (user/S); in user units the same
            // α, β appear with N scaled by 1/S, so only the common normalisation applies.
            for x in up.iter_mut().chain(lo.iter_mut()) {
                *x *= k;
            }
        }
        self.solution.dual = cert.v;
    }

    fn finish(&mut self, status: Status) {
        self.solution.status = status;
        let scale = self.scale;
        let value = self.current_value() * scale.powi(self.degree());
        let best = self.best_bound * scale.powi(self.degree());
        let sol = &mut self.solution;
        match status {
            Status::Infeasible | Status::PracticallyInfeasible => {
                sol.value = f64::INFINITY;
                if status == Status::Infeasible {
                    sol.lower_bound = f64::INFINITY;
                }
                // No forces hold the object; report zeros rather than a meaningless iterate.
                sol.forces.fill(0.0);
                for g in sol.global.iter_mut() {
                    *g = [0.0; 6];
                }
                self.warm = None;
                return;
            }
            Status::IterationLimit | Status::NumericalTrouble => {
                sol.value = value;
                // Still certified: the best bound any iterate proved (the forces are feasible
                // whenever phase II was reached), just not within the requested gap.
                sol.lower_bound = best;
                self.warm = None;
            }
            _ => {}
        }
        let sol = &mut self.solution;
        self.point
            .write_forces(scale, &mut sol.forces, &sol.offsets, &mut sol.global);
        self.soft
            .write_forces(scale, &mut sol.forces, &sol.offsets, &mut sol.global);
    }
}

fn soft_cone(mu: f64, gamma: f64) -> SoftContact {
    SoftContact {
        mu,
        sigma: (mu / gamma) * (mu / gamma),
    }
}

/// The full Newton (KKT) system at an iterate, written out densely, and the structured step
/// the solver computes for it: for checking the O(M) elimination against a dense
/// factorisation, in tests and benchmarks.
#[derive(Clone, Debug)]
pub struct NewtonSystem {
    /// Number of unknowns: Σ D_i (+ one u_i per contact for `sum_force`) (+1 shared) + 6.
    pub n: usize,
    /// The KKT matrix [H Aᵀ; A 0], row-major n × n (internal coordinates).
    pub matrix: Vec<f64>,
    /// The right-hand side −(r_x, r_p).
    pub rhs: Vec<f64>,
    /// The structured solver's step (dx, dν) for the same system.
    pub step: Vec<f64>,
}

impl Solver {
    /// Writes out the Newton system of the current objective's phase II at the solver's current
    /// iterate (call after a successful solve) with its structured step. Allocates; not for the
    /// control loop.
    pub fn newton_system(&mut self) -> Option<NewtonSystem> {
        match self.objective {
            Objective::MaxForce => self.newton_system_for::<MaxForce>(),
            Objective::SumForce => self.newton_system_for::<SumForce>(),
            Objective::SumSquares => self.newton_system_for::<SumSquares>(),
            Objective::MaxNormal => self.newton_system_for::<MaxNormal>(),
        }
    }

    /// One structured Newton step (assembly, block and 6×6 factorisations, back substitution)
    /// at the current iterate, without moving; returns false on numerical trouble. For timing.
    pub fn structured_newton_step(&mut self) -> bool {
        match self.objective {
            Objective::MaxForce => self.structured_for::<MaxForce>(),
            Objective::SumForce => self.structured_for::<SumForce>(),
            Objective::SumSquares => self.structured_for::<SumSquares>(),
            Objective::MaxNormal => self.structured_for::<MaxNormal>(),
        }
    }

    fn structured_for<K: Mode>(&mut self) -> bool {
        match self.assemble::<K>() {
            Some((acc, _, _)) => self.direction::<K>(&acc).is_some(),
            None => false,
        }
    }

    fn newton_system_for<K: Mode>(&mut self) -> Option<NewtonSystem> {
        let (acc, _, _) = self.assemble::<K>()?;
        let dir = self.direction::<K>(&acc)?;
        let Iterate { nu, s, t } = self.it;
        // Variable layout: per contact f_i (and u_i), then s, then ν.
        let mut offs = Vec::new();
        let mut n = 0;
        for i in 0..self.slots.len() {
            let (soft, _) = self.slots[i];
            offs.push(n);
            n += if soft { 4 } else { 3 } + K::LOCAL as usize;
        }
        let s_at = n;
        n += K::SHARED as usize;
        let nu_at = n;
        n += 6;
        let mut m = vec![0.0; n * n];
        let mut rhs = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut r_s = if K::SHARED {
            K::shared_terms(s, t).0
        } else {
            0.0
        };
        let mut h_s = K::shared_terms(s, t).1;
        let mut rp = self.w;
        macro_rules! fill {
            ($g:expr, $d:literal) => {
                for k in 0..$g.len() {
                    let idx = $g.index[k];
                    let o = offs[idx];
                    let f = $g.f[k];
                    let d = K::block(&$g.cones[k], &$g.bounds[k], &f, $g.u[k], s, t);
                    let a = $g.a[k];
                    let rf = d.g + a.transpose() * nu;
                    for i in 0..$d {
                        rhs[o + i] = -rf[i];
                        step[o + i] = $g.scratch[k].df[i];
                        for j in 0..$d {
                            m[(o + i) * n + o + j] = d.h[(i, j)];
                        }
                        for r in 0..6 {
                            m[(o + i) * n + nu_at + r] = a[(r, i)];
                            m[(nu_at + r) * n + o + i] = a[(r, i)];
                        }
                        if K::SHARED {
                            m[(o + i) * n + s_at] = d.q[i];
                            m[s_at * n + o + i] = d.q[i];
                        }
                        if K::LOCAL {
                            m[(o + i) * n + o + $d] = d.hfu[i];
                            m[(o + $d) * n + o + i] = d.hfu[i];
                        }
                    }
                    if K::LOCAL {
                        m[(o + $d) * n + o + $d] = d.huu;
                        rhs[o + $d] = -d.gu;
                        step[o + $d] = $g.scratch[k].du;
                    }
                    r_s += d.gs;
                    h_s += d.hss;
                    rp += a * f;
                }
            };
        }
        fill!(self.point, 3);
        fill!(self.soft, 4);
        if K::SHARED {
            m[s_at * n + s_at] = h_s;
            rhs[s_at] = -r_s;
            step[s_at] = dir.ds;
        }
        for r in 0..6 {
            rhs[nu_at + r] = -rp[r];
            step[nu_at + r] = dir.dnu[r];
        }
        Some(NewtonSystem {
            n,
            matrix: m,
            rhs,
            step,
        })
    }
}
