//! Force closure (§II-F): can the grasp resist every external wrench, and how well?
//!
//! The set of resistible wrenches is a convex cone, so it is all of R⁶ exactly when it holds a
//! positively spanning set: the 12 unit wrenches ±e_k, or the 7 simplex vertices. Solving
//! those FOPs gives the verdict and, from their optima, the measure G = max_j F*(u_j): with
//! the axes, any wrench needs at most G·‖w‖₁ (F* is sublinear in w for the 1-homogeneous
//! objectives without normal-force bounds, and w = Σ (w_k)₊ e_k + (w_k)₋ (−e_k)).
//!
//! When closure fails, the failing FOP's infeasibility certificate is the v of eq. (19):
//! A_iᵀv ∈ K_i* for every contact, v ≠ 0, and every wrench with vᵀw > 0 — the unit wrench
//! that failed among them — cannot be resisted.
//!
//! The unit wrenches' torques are about a chosen origin ([`Origin`]). The corpus and the
//! CLI use the global origin; the measure depends on that choice (a torque about a far origin
//! hides a large force), so for a frame-fair figure centre the frame on the contacts.

use crate::family::members::{FamilyStats, MaxOptions, Member, evaluate_max, summarise_max};
use crate::family::unit::{UnitWrenches, contact_centroid, wrench_to_global};
use crate::{Contact, Problem, Settings, SetupError, Solver, Status};

/// About which point the unit torques are taken.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Origin {
    /// The global origin of the problem (the corpus definition of G).
    #[default]
    Global,
    /// The centroid of the contact positions.
    Centroid,
    /// A given point (global coordinates).
    Point([f64; 3]),
}

impl Origin {
    /// The point itself for these contacts.
    pub fn resolve(self, contacts: &[Contact]) -> [f64; 3] {
        match self {
            Origin::Global => [0.0; 3],
            Origin::Centroid => contact_centroid(contacts),
            Origin::Point(p) => p,
        }
    }
}

/// How a force-closure test runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosureOptions {
    /// The 12 axes (default; gives G for ‖w‖₁) or the 7 simplex vertices (fewer FOPs).
    pub wrenches: UnitWrenches,
    /// Torque origin of the unit wrenches.
    pub origin: Origin,
    /// Warm-start each unit FOP from the previous one. Default false: consecutive unit
    /// wrenches point in unrelated directions, so a warm start rarely survives (measured in
    /// `BENCHMARKS.md`).
    pub warm_start: bool,
    /// Primal short-circuit: a unit FOP stops as soon as it is provably below the current
    /// largest optimum. G and the verdict are unchanged; the unit optima other than the
    /// largest are then not computed, so the instant-force map needs this off.
    pub short_circuit: bool,
    /// Stop at the first unit wrench that cannot be resisted (default true).
    pub stop_at_failure: bool,
    /// Threads (1: sequential; see [`MaxOptions::threads`]).
    pub threads: usize,
}

impl Default for ClosureOptions {
    fn default() -> Self {
        Self {
            wrenches: UnitWrenches::Axes,
            origin: Origin::Global,
            warm_start: false,
            short_circuit: false,
            stop_at_failure: true,
            threads: 1,
        }
    }
}

/// Yes, no, or could not tell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every unit wrench is resisted: the grasp is in force closure.
    Closure,
    /// Some unit wrench cannot be resisted (see [`Closure::failure`]).
    NoClosure,
    /// A unit FOP hit its step limit or numerical trouble, and its looser retry too, without
    /// reaching forces that hold the object or an infeasibility certificate.
    Undecided,
}

/// The unit wrench a grasp cannot resist, and the proof.
#[derive(Clone, Debug, PartialEq)]
pub struct ClosureFailure {
    /// Which unit wrench of the set (e.g. 2k for +e_k, 2k+1 for −e_k with the axes).
    pub unit: usize,
    /// That wrench in the global frame (torque about the global origin).
    pub wrench: [f64; 6],
    /// The v of eq. (19), unit length, global frame: A_iᵀv ∈ K_i* for every contact and
    /// vᵀwrench > 0. `None` when the FOP was only practically infeasible (within tolerance of
    /// the boundary): no strict certificate exists then.
    pub certificate: Option<[f64; 6]>,
}

/// Result of a force-closure test.
#[derive(Clone, Debug, PartialEq)]
pub struct Closure {
    /// The verdict.
    pub verdict: Verdict,
    /// G = max_j F*(u_j): the `value` of the worst unit FOP (+∞ without closure).
    pub measure: f64,
    /// Certified lower end of G (G ∈ [measure_lower, measure] up to nothing but roundoff).
    /// The interval can be wider than the tolerance when a unit FOP stayed unconverged
    /// ([`FamilyStats::unconverged`]) and its interval reaches the top.
    pub measure_lower: f64,
    /// The torque origin used (global coordinates).
    pub origin: [f64; 3],
    /// The unit wrench set used.
    pub wrenches: UnitWrenches,
    /// One member per unit wrench, in the set's order (skipped ones have status `Unsolved`).
    pub units: Vec<Member>,
    /// The wrench that cannot be resisted, when closure fails.
    pub failure: Option<ClosureFailure>,
    /// Work done.
    pub stats: FamilyStats,
}

impl Closure {
    /// Whether the grasp is in force closure.
    pub fn is_closure(&self) -> bool {
        self.verdict == Verdict::Closure
    }
}

/// Tests force closure of `problem.contacts` with `problem.objective` (its wrench is ignored).
///
/// Errors are the solver's setup errors (bad contacts or settings). The objective should be
/// 1-homogeneous (`max_force`, `sum_force`, `max_normal`) for G to bound every wrench.
pub fn force_closure(
    problem: &Problem,
    settings: Settings,
    opts: &ClosureOptions,
) -> Result<Closure, SetupError> {
    let mut solver = Solver::new(problem, settings)?;
    force_closure_with(&mut solver, &problem.contacts, opts, false)
}

/// Like [`force_closure`] on an existing solver built for `contacts` (the solver's wrench and
/// targets are overwritten; its tolerances are used). `keep_forces` stores each unit FOP's
/// forces (for [`InstantForces`](crate::family::InstantForces)).
pub fn force_closure_with(
    solver: &mut Solver,
    contacts: &[Contact],
    opts: &ClosureOptions,
    keep_forces: bool,
) -> Result<Closure, SetupError> {
    let origin = opts.origin.resolve(contacts);
    let set = opts.wrenches;
    let wrenches: Vec<[f64; 6]> = (0..set.len())
        .map(|j| wrench_to_global(&set.wrench(j), &origin))
        .collect();
    let order: Vec<usize> = (0..set.len()).collect();
    let mopts = MaxOptions {
        warm_start: opts.warm_start,
        short_circuit: opts.short_circuit,
        stop_at_infeasible: opts.stop_at_failure,
        keep_forces,
        threads: opts.threads,
    };
    if !opts.warm_start {
        solver.reset_warm_start();
    }
    let units = evaluate_max(solver, &wrenches, &order, &mopts, 0.0, Some(contacts))?;
    let summary = summarise_max(&units);
    let mut stats = FamilyStats::default();
    for m in &units {
        stats.count(m);
    }
    let (verdict, failure) = match summary.status {
        Status::Optimal => (Verdict::Closure, None),
        Status::Infeasible | Status::PracticallyInfeasible => {
            let m = &units[summary.worst.unwrap_or(0)];
            let certificate = (m.status == Status::Infeasible).then_some(m.dual);
            (
                Verdict::NoClosure,
                Some(ClosureFailure {
                    unit: m.index,
                    wrench: m.wrench,
                    certificate,
                }),
            )
        }
        _ => (Verdict::Undecided, None),
    };
    let (measure, measure_lower) = match verdict {
        Verdict::Closure => (summary.value, summary.lower_bound),
        Verdict::NoClosure => (f64::INFINITY, f64::INFINITY),
        Verdict::Undecided => (f64::INFINITY, summary.lower_bound),
    };
    Ok(Closure {
        verdict,
        measure,
        measure_lower,
        origin,
        wrenches: set,
        units,
        failure,
        stats,
    })
}
