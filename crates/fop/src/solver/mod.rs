//! The solver: setup, updates, and the choice of method for each solve.
//!
//! Laid out by the method's steps, one file each:
//! - `group.rs`: the contacts of one model, their data and iterates;
//! - `newton.rs`: the O(M) Newton step (block elimination of the KKT system), shared by both
//!   methods;
//! - `objective.rs`: the facts of each objective (value, degree, epigraph, dual bound) behind
//!   the `Mode` trait, with the solver's one dispatch from [`Objective`] to generic code;
//! - `subproblem.rs`: the barrier terms of phase I and of each objective;
//! - `line_search.rs`: the barrier method's line search;
//! - `barrier.rs`: the paper's barrier method (phase I, phase II, warm start);
//! - `pd/`: the primal–dual interior-point engine for cold solves (its own module and
//!   interior-point method for cold solves;
//! - `certificate.rs`: dual bounds and infeasibility certificates;
//! - `dense_kkt.rs`: the full KKT system written out densely, for tests and benchmarks.
//!
//! Allocation contract: [`Solver::new`] allocates everything; [`Solver::solve`],
//! [`Solver::set_wrench`], [`Solver::set_contact`], [`Solver::set_mu`] and
//! [`Solver::set_targets`] allocate nothing.

mod barrier;
pub(crate) mod certificate;
mod dense_kkt;
mod gradients;
pub(crate) mod group;
mod line_search;
pub(crate) mod newton;
pub(crate) mod objective;
pub(crate) mod pd;
pub(crate) mod pd_run;
pub(crate) mod residual;
mod subproblem;
pub(crate) mod vjp;

pub use dense_kkt::NewtonSystem;

use nalgebra::{Matrix6, Vector3, Vector6};

use crate::frame::{
    Frame, RANK_TOL, RANK_TOL_ROUNDOFF, contact_matrix, contact_rotation, stricter_rank_tol,
    tangent_seed,
};
use crate::lanes::Isa;
use crate::model::{PointContact, SoftContact};
use crate::problem::{
    Contact, Field, Objective, Problem, SetupError, validate_contact, validate_wrench,
};
use crate::settings::{Method, Settings};
use crate::solution::{Solution, Status, Steps};
use barrier::Outcome;
use group::{Group, Values};
use newton::RowTriangle;
use objective::{Mode, with_mode};

/// A null-direction component of the wrench above this (relative) makes it unreachable.
const NULL_TOL: f64 = 1e-9;
/// A null direction's certificate may leave a dual cone by this much (relative to ‖v‖ = 1
/// and 1 + ‖p_i‖): roundoff only.
const NULL_CERT_TOL: f64 = 1e-12;
/// With [`Method::Auto`], the tightest `rel_tol` at which a solve is warm-started. Measured
/// along smooth wrench trajectories (`examples/measure/warm_trajectory.rs`, 46 400 solves per
/// tolerance): warm barrier solves took 3.22 / 5.56 / 8.73 / 14.11 / 16.06 Newton steps
/// against 4.64 / 5.62 / 6.51 / 7.36 / 8.19 cold primal–dual iterations at 1e-2 … 1e-6, so
/// below 1e-3 the cold solve is the cheaper one.
const AUTO_WARM_MIN_REL_TOL: f64 = 1e-3;

/// The barrier method's iterate besides the forces: multipliers ν, shared scalar s, t.
#[derive(Clone, Copy, Debug)]
struct Iterate {
    nu: Vector6<f64>,
    s: f64,
    t: f64,
}

/// What a warm start restores.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WarmState {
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
    /// Values scale with the forces to this power (the objective's degree).
    degree: i32,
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
    /// One internal force unit in user units: the wrench's norm (or the largest force bound),
    /// except after a primal–dual restart in the units of its forces (`scale_adapted`).
    scale: f64,
    /// The last solve changed `scale` for a restart; the next one starts from the usual
    /// scale again, so that a solve does not depend on the one before.
    scale_adapted: bool,
    has_min_bounds: bool,
    it: Iterate,
    /// Best lower bound proved during this solve (internal units).
    best_bound: f64,
    /// Whether the groups' forces hold the object (so a stopped solve can report their value).
    feasible_forces: bool,
    /// Whether a contact changed since the last solve (a warm start then starts from the
    /// forces of a different grasp, not only of a different wrench).
    contacts_changed: bool,
    /// The instruction set the structure-of-arrays kernels run with.
    isa: Isa,
    /// The primal–dual engine's state.
    engines: pd::Engines,
    warm: Option<WarmState>,
    solution: Solution,
}

impl Solver {
    /// Validates the problem and settings, builds frames, contact matrices and every buffer.
    pub fn new(problem: &Problem, settings: Settings) -> Result<Self, SetupError> {
        let mut solver = Self::with_settings(settings)?;
        solver.load(problem)?;
        Ok(solver)
    }

    /// A solver with no problem yet ([`Solver::load`] gives it one): a workspace to reuse
    /// across many problems, as the batch solver does.
    pub fn with_settings(settings: Settings) -> Result<Self, SetupError> {
        settings.validate()?;
        Ok(Self {
            settings,
            objective: Objective::MaxForce,
            degree: 1,
            point: Group::with_capacity(0),
            soft: Group::with_capacity(0),
            slots: Vec::new(),
            frame: Frame::new(&Vector3::zeros(), 1.0, &Matrix6::identity(), RANK_TOL),
            w_user: Vector6::zeros(),
            w: Vector6::zeros(),
            w_null: Vector6::zeros(),
            scale: 1.0,
            scale_adapted: false,
            has_min_bounds: false,
            it: Iterate {
                nu: Vector6::zeros(),
                s: 0.0,
                t: 1.0,
            },
            best_bound: 0.0,
            feasible_forces: false,
            contacts_changed: false,
            isa: Isa::detect(),
            engines: pd::Engines::default(),
            warm: None,
            solution: Solution::new(&[]),
        })
    }

    /// Replaces the whole problem (contacts, wrench, objective), reusing every buffer: once
    /// the solver has held a problem with as many contacts of each kind, loading and solving
    /// allocate nothing. The next solve is cold. On error the solver holds no problem.
    pub fn load(&mut self, problem: &Problem) -> Result<(), SetupError> {
        self.clear();
        if problem.contacts.is_empty() {
            return Err(SetupError::global(
                Field::Contacts,
                "at least one contact is required",
            ));
        }
        validate_wrench(&problem.wrench)?;
        if let Err(e) = self.push_contacts(problem) {
            self.clear();
            return Err(e);
        }
        self.solution
            .reset(problem.contacts.iter().map(Contact::dim));
        self.has_min_bounds = problem.contacts.iter().any(|c| c.min_normal.is_some());
        self.objective = problem.objective;
        self.degree = with_mode!(problem.objective, K => K::DEGREE);
        self.w_user = Vector6::from(problem.wrench);
        self.engines
            .resize(problem.objective, self.point.len(), self.soft.len());
        self.rebuild_frame();
        Ok(())
    }

    /// Checks each contact and pushes it into its group, in order; the first bad contact's
    /// error, with the contacts before it pushed (the caller clears them). Each contact's
    /// frame is computed once, for the check and the group both.
    fn push_contacts(&mut self, problem: &Problem) -> Result<(), SetupError> {
        for (i, c) in problem.contacts.iter().enumerate() {
            validate_contact(i, c)?;
            let r = contact_rotation(i, c)?;
            let p = Vector3::from(c.position);
            let nlen = Vector3::from(c.normal).norm();
            let seed = tangent_seed(&r.column(2).into_owned(), c);
            let max = c.max_normal.unwrap_or(f64::INFINITY);
            let min = c.min_normal.unwrap_or(f64::NEG_INFINITY);
            if let Some(g) = c.torsion {
                self.slots.push((true, self.soft.len()));
                self.soft.push(
                    i,
                    soft_cone(c.mu, g),
                    r,
                    p,
                    (nlen, seed),
                    contact_matrix::<4>(&r, &p),
                    max,
                    min,
                );
            } else {
                self.slots.push((false, self.point.len()));
                self.point.push(
                    i,
                    PointContact { mu: c.mu },
                    r,
                    p,
                    (nlen, seed),
                    contact_matrix::<3>(&r, &p),
                    max,
                    min,
                );
            }
        }
        Ok(())
    }

    /// Forgets the problem, keeping the buffers.
    fn clear(&mut self) {
        self.point.clear();
        self.soft.clear();
        self.slots.clear();
        self.solution.reset(std::iter::empty());
        self.warm = None;
        self.contacts_changed = false;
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
        let nlen = Vector3::from(contact.normal).norm();
        let seed = tangent_seed(&r.column(2).into_owned(), contact);
        let max = contact.max_normal.unwrap_or(f64::INFINITY);
        let min = contact.min_normal.unwrap_or(f64::NEG_INFINITY);
        let unchanged = if is_soft {
            let g = &mut self.soft;
            let cone = soft_cone(contact.mu, contact.torsion.unwrap_or(1.0));
            let same = g.cones[k] == cone && g.rot[k] == r && g.pos[k] == p;
            g.cones[k] = cone;
            g.rot[k] = r;
            g.pos[k] = p;
            g.normal_len[k] = nlen;
            g.seed[k] = seed;
            g.a_user[k] = contact_matrix::<4>(&r, &p);
            let same = same && g.bounds_user[k] == (max, min);
            g.bounds_user[k] = (max, min);
            same
        } else {
            let g = &mut self.point;
            let cone = PointContact { mu: contact.mu };
            let same = g.cones[k] == cone && g.rot[k] == r && g.pos[k] == p;
            g.cones[k] = cone;
            g.rot[k] = r;
            g.pos[k] = p;
            g.normal_len[k] = nlen;
            g.seed[k] = seed;
            g.a_user[k] = contact_matrix::<3>(&r, &p);
            let same = same && g.bounds_user[k] == (max, min);
            g.bounds_user[k] = (max, min);
            same
        };
        if unchanged {
            // Families set every contact of a candidate; the ones that did not move change
            // nothing.
            return Ok(());
        }
        self.has_min_bounds = self.point.bounds_user.iter().any(|b| b.1.is_finite())
            || self.soft.bounds_user.iter().any(|b| b.1.is_finite());
        self.contacts_changed = true;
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
        let changed = if is_soft {
            let c = self.soft.cones[k];
            // Keep γ: σ = (μ/γ)², γ = μ/sqrt(σ).
            let gamma = c.mu / c.sigma.sqrt();
            self.soft.cones[k] = soft_cone(mu, gamma);
            c.mu != mu
        } else {
            let changed = self.point.cones[k].mu != mu;
            self.point.cones[k] = PointContact { mu };
            changed
        };
        self.contacts_changed |= changed;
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

    /// Recomputes T from the current contacts, then the internal data.
    fn rebuild_frame(&mut self) {
        self.build_frame(RANK_TOL);
    }

    /// [`Solver::rebuild_frame`] with directions of singular value at most `rank_tol` of the
    /// largest taken as null.
    fn build_frame(&mut self, rank_tol: f64) {
        let n = self.slots.len() as f64;
        let c = (self.point.pos.iter().chain(self.soft.pos.iter()))
            .fold(Vector3::zeros(), |a, p| a + p)
            / n;
        let l2 = (self.point.pos.iter().chain(self.soft.pos.iter()))
            .map(|p| (p - c).norm_squared())
            .sum::<f64>()
            / n;
        let l = Frame::length_scale(&c, l2);
        self.frame = if rank_tol <= RANK_TOL_ROUNDOFF {
            let mut tri = RowTriangle::default();
            self.point.add_centred_columns(&c, l, &mut tri);
            self.soft.add_centred_columns(&c, l, &mut tri);
            Frame::from_triangle(&c, l, &tri.r, rank_tol)
        } else {
            let gram = self.point.gram_centred(&c, l) + self.soft.gram_centred(&c, l);
            Frame::new(&c, l, &gram, rank_tol)
        };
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
        self.set_scale(s);
        self.scale_adapted = false;
    }

    /// Sets the force scale `s` (one internal force unit in user units) and the internal
    /// wrench and contact data in that unit.
    fn set_scale(&mut self, s: f64) {
        let tw = self.frame.t * self.w_user;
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
        if self.slots.is_empty() {
            // No problem loaded (a fresh `with_settings` workspace, or a failed `load`).
            self.solution.status = Status::Unsolved;
            return &self.solution;
        }
        if self.scale_adapted {
            self.rescale();
        }
        self.solution.steps = Steps::default();
        self.solution.warm_started = false;
        self.best_bound = 0.0;
        self.feasible_forces = false;
        let status = self.run(warm);
        self.contacts_changed = false;
        self.finish(status);
        &self.solution
    }

    fn run(&mut self, warm: bool) -> Status {
        with_mode!(self.objective, K => self.run_mode::<K>(warm))
    }

    fn run_mode<K: Mode>(&mut self, warm: bool) -> Status {
        // Wrench outside the range of A: certificate is the null direction.
        let wn = self.w_null.norm();
        let wr = self.w.norm();
        if wn > NULL_TOL * (wn + wr) {
            if !self.null_certificate_holds(&(self.w_null / wn))
                && let Some(rank_tol) = stricter_rank_tol(self.frame.rank_tol)
            {
                // The direction is nearly null, not null: the contacts reach it, feebly. The
                // wrench's component in it proves nothing (fuzz target `solver`: two contacts
                // 0.1 mm apart with almost the same normal), so the solve keeps the direction
                // and decides the grasp as it stands.
                self.build_frame(rank_tol);
                return self.run_mode::<K>(false);
            }
            self.it.nu = self.w_null / wn;
            self.it.t = 1.0;
            self.it.s = 0.0;
            self.write_certificate(&(self.w_null / wn), None);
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
            self.solution.alpha.fill(0.0);
            self.solution.beta.fill(0.0);
            return Status::Optimal;
        }
        let method = self.settings.method;
        if warm
            && method != Method::PrimalDual
            && (method == Method::Barrier || self.settings.rel_tol >= AUTO_WARM_MIN_REL_TOL)
            && let Some(ws) = self.warm
        {
            match self.warm_start::<K>(ws) {
                // A warm start that ends in numerical trouble is discarded like one that
                // runs out of steps: the cold solve below decides (fuzz target `solver`:
                // after a solve with no load, the warm start from its zero forces failed).
                Outcome::Done(status) if status != Status::NumericalTrouble => {
                    self.solution.warm_started = true;
                    return status;
                }
                _ => {
                    self.solution.steps.discarded_warm = self.solution.steps.phase2;
                    self.solution.steps.phase2 = 0;
                }
            }
        }
        match method {
            Method::Barrier => self.barrier_cold::<K>(),
            Method::PrimalDual => self.primal_dual_engine::<K>(),
            Method::Auto => {
                let status = self.primal_dual_engine::<K>();
                if status == Status::NumericalTrouble
                    && self.steps_used() < self.settings.max_newton_steps
                {
                    // The other method decides what the primal–dual one could not (fuzz target
                    // `solver`: no load, a lower normal-force bound, the primal–dual method in
                    // numerical trouble; the barrier method's phase I and II decide them), in
                    // the force unit of the grasp as given.
                    // It starts afresh: the primal–dual bound, close to the optimum, would
                    // make the barrier method's first t as large as its last.
                    self.rescale();
                    self.best_bound = 0.0;
                    self.feasible_forces = false;
                    self.barrier_cold::<K>()
                } else {
                    status
                }
            }
        }
    }

    /// Whether v (internal rows, in the null space of the internal rows) is an exact
    /// certificate for the user's contacts: every A_iᵀv (user rows, v normalised) in the dual
    /// cone K_i* to roundoff. A direction the frame drops as null may be reached feebly by the
    /// contacts, and then A_iᵀv is small but may lie outside K_i*.
    fn null_certificate_holds(&self, v: &Vector6<f64>) -> bool {
        let vu = self.frame.t.transpose() * v;
        let norm = vu.norm();
        if !(norm > 0.0 && norm.is_finite()) {
            return false;
        }
        let vu = vu / norm;
        self.point.in_dual_cones(&vu, NULL_CERT_TOL) && self.soft.in_dual_cones(&vu, NULL_CERT_TOL)
    }

    fn steps_used(&self) -> u32 {
        self.solution.steps.total()
    }

    /// One internal objective unit in user units: scale^degree.
    fn unit(&self) -> f64 {
        self.scale.powi(self.degree)
    }

    /// Values of the current forces.
    fn values(&self) -> Values {
        let mut v = Values {
            max_fz: f64::NEG_INFINITY,
            ..Values::default()
        };
        self.point.values(&mut v);
        self.soft.values(&mut v);
        v
    }

    /// The objective at the current forces (internal units).
    fn current_value<K: Mode>(&self) -> f64 {
        K::value(&self.values())
    }

    /// What the shared epigraph scalar s bounds at the current forces; None for objectives
    /// without s.
    fn epigraph_base<K: Mode>(&self) -> Option<f64> {
        K::epigraph_base(&self.values())
    }

    /// The gap a solve must close, given a value estimate (internal units).
    fn target_gap(&self, estimate: f64) -> f64 {
        let abs = self.settings.abs_tol / self.unit();
        abs.max(self.settings.rel_tol * estimate.max(0.0))
    }

    /// How a solve with certified value and bound (internal units) stops, if it does: within
    /// tolerance, or at one of the early-exit targets.
    fn stop_status(&self, value: f64, bound: f64) -> Option<Status> {
        let unit = self.unit();
        let gap = value - bound;
        let abs = self.settings.abs_tol / unit;
        let rel = self.settings.rel_tol;
        if gap <= abs || gap <= rel * bound {
            Some(Status::Optimal)
        } else if self.settings.upper_target.is_some_and(|u| value * unit < u) {
            Some(Status::UpperTargetMet)
        } else if self.settings.lower_target.is_some_and(|l| bound * unit > l) {
            Some(Status::LowerTargetExceeded)
        } else {
            None
        }
    }

    /// Records a certified answer (internal units; `vnorm` the normalised dual) and saves
    /// the state a warm start restores.
    fn record_optimal<K: Mode>(&mut self, value: f64, bound: f64, vnorm: &Vector6<f64>) {
        let deg = K::DEGREE;
        let unit = self.unit();
        self.solution.value = value * unit;
        self.solution.lower_bound = bound * unit;
        let vu = self.frame.t.transpose() * vnorm * self.scale.powi(deg - 1);
        self.solution.dual = vu.into();
        let s_slack = self
            .epigraph_base::<K>()
            .map_or(0.0, |base| self.it.s - base);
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

    fn finish(&mut self, status: Status) {
        self.solution.status = status;
        if status != Status::Optimal {
            // Only an optimal answer's multipliers mean anything (and a zero-wrench answer's
            // are zero).
            self.solution.alpha.fill(0.0);
            self.solution.beta.fill(0.0);
        }
        let scale = self.scale;
        let value = with_mode!(self.objective, K => self.current_value::<K>()) * self.unit();
        let best = self.best_bound * self.unit();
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
                // The value of forces that hold the object bounds the optimum from above;
                // without such forces nothing is known.
                sol.value = if self.feasible_forces {
                    value
                } else {
                    f64::INFINITY
                };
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

/// The soft-contact cone of friction μ and torsion γ: σ = (μ/γ)².
pub(crate) fn soft_cone(mu: f64, gamma: f64) -> SoftContact {
    SoftContact {
        mu,
        sigma: (mu / gamma) * (mu / gamma),
    }
}
