//! Best case over contact placements (§VII-B): hill climbing over a hand pose, where each
//! candidate pose is one FOP and only candidates better than the current best matter.
//!
//! The search is generic: a pose is a parameter vector x ∈ Rⁿ, and the caller supplies a map
//! x ↦ contacts (`FnMut(&[f64], &mut [Contact]) -> bool`, false when the pose is not a valid
//! grasp, e.g. a finger misses the object). The number and kinds of contacts must not change.
//!
//! Dual short-circuiting, two ways:
//! - zero steps: the previous solve's dual v bounds the candidate's optimum from below with
//!   no Newton step (weak duality for the new contacts, [`super::dual_bound`]);
//!   if that bound already exceeds the current best, the candidate is rejected outright;
//! - early exit: otherwise the solve runs with lower target L = current best and stops
//!   (`LowerTargetExceeded`) as soon as its own dual proves the candidate worse.
//!
//! Neither can reject a candidate that is better than the best (its optimum is below the best,
//! so no valid lower bound exceeds it); with cold starts the search path is exactly that of
//! the search without short-circuiting.

use crate::family::dual::dual_bound;
use crate::family::members::FamilyStats;
use crate::{Contact, SetupError, Solver, Status};

/// How the hill climbing runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchOptions {
    /// Warm-start each candidate's FOP from the previous one.
    pub warm_start: bool,
    /// Lower target L = current best on every candidate solve.
    pub short_circuit: bool,
    /// Zero-step rejections from the previous dual vector.
    pub dual_rejection: bool,
    /// Stop after this many candidate evaluations (the start pose counts as one).
    pub max_evaluations: usize,
    /// Multiply the step by this after a sweep over all coordinates with no improvement.
    pub shrink: f64,
    /// Stop when every step is below `min_step_fraction` times its initial value.
    pub min_step_fraction: f64,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            warm_start: true,
            short_circuit: true,
            dual_rejection: true,
            max_evaluations: 30,
            shrink: 0.5,
            min_step_fraction: 1e-3,
        }
    }
}

/// What happened to one candidate pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Better than the best: the search moved there.
    Improved,
    /// Solved to optimality (or infeasible) and not better.
    Worse,
    /// Rejected with zero Newton steps by the previous dual vector.
    RejectedZeroStep,
    /// Rejected by the lower target (`LowerTargetExceeded`).
    RejectedTarget,
    /// The pose map said the pose is not a grasp.
    InvalidPose,
    /// The solve failed (step limit, numerical trouble): treated as not better.
    Failed,
}

/// One candidate of the search.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// The pose.
    pub pose: Vec<f64>,
    /// What happened.
    pub outcome: Outcome,
    /// The solver status (Unsolved for zero-step rejections and invalid poses).
    pub status: Status,
    /// Objective value when solved to optimality, else +∞.
    pub value: f64,
    /// Newton steps spent.
    pub steps: u32,
}

/// Result of a search.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchResult {
    /// The best pose found.
    pub pose: Vec<f64>,
    /// Its optimal objective value (+∞ if no candidate was feasible).
    pub value: f64,
    /// Its certified lower bound.
    pub lower_bound: f64,
    /// Every candidate in evaluation order (the start pose first).
    pub evaluations: Vec<Evaluation>,
    /// Work counters (`fops` counts every candidate with a valid pose).
    pub stats: FamilyStats,
}

/// Minimises the solver's objective over poses by coordinate hill climbing (pattern search):
/// from the best pose x, try x ± h_k e_k for k = 0, 1, …; move to the first candidate that
/// improves; after a sweep without improvement halve (`shrink`) every h_k.
///
/// `solver` must be built for a problem with as many contacts, of the same kinds, as
/// `contacts` writes; its wrench is the wrench to resist, its tolerances apply.
pub fn hill_climb(
    solver: &mut Solver,
    start: &[f64],
    step: &[f64],
    contacts: &mut dyn FnMut(&[f64], &mut [Contact]) -> bool,
    opts: &SearchOptions,
) -> Result<SearchResult, SetupError> {
    let n = start.len();
    let m = solver.num_contacts();
    let wrench = solver.wrench();
    let objective = solver.objective();
    let mut buf: Vec<Contact> = vec![Contact::point([0.0; 3], [0.0, 0.0, 1.0], 1.0); m];
    let mut best = start.to_vec();
    let mut best_value = f64::INFINITY;
    let mut best_lb = f64::INFINITY;
    let mut h: Vec<f64> = step.to_vec();
    let mut evaluations = Vec::new();
    let mut stats = FamilyStats::default();
    // The last dual vector that proved something (optimal or lower-target solves).
    let mut last_dual: Option<[f64; 6]> = None;
    if !opts.warm_start {
        solver.reset_warm_start();
    }
    let mut candidate = start.to_vec();
    let mut k = 0usize; // next coordinate × sign to try: 2·coord + (0: +, 1: −)
    let mut sweep_improved = false;
    let mut tried_in_sweep = 0usize;
    let mut first = true;
    while evaluations.len() < opts.max_evaluations {
        if !first {
            if tried_in_sweep == 2 * n {
                if !sweep_improved {
                    for x in h.iter_mut() {
                        *x *= opts.shrink;
                    }
                    if h.iter()
                        .zip(step)
                        .all(|(a, b)| a.abs() < opts.min_step_fraction * b.abs())
                    {
                        break;
                    }
                }
                tried_in_sweep = 0;
                sweep_improved = false;
            }
            candidate.copy_from_slice(&best);
            let coord = (k / 2) % n;
            let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
            candidate[coord] += sign * h[coord];
            k = (k + 1) % (2 * n);
            tried_in_sweep += 1;
        }
        let mut eval = Evaluation {
            pose: candidate.clone(),
            outcome: Outcome::InvalidPose,
            status: Status::Unsolved,
            value: f64::INFINITY,
            steps: 0,
        };
        if !contacts(&candidate, &mut buf) {
            evaluations.push(eval);
            first = false;
            continue;
        }
        stats.fops += 1;
        let rejected = !first
            && opts.dual_rejection
            && best_value.is_finite()
            && last_dual
                .and_then(|v| dual_bound(&buf, &wrench, objective, &v))
                .is_some_and(|b| b > best_value);
        if rejected {
            eval.outcome = Outcome::RejectedZeroStep;
            stats.zero_step += 1;
            evaluations.push(eval);
            first = false;
            continue;
        }
        for (i, c) in buf.iter().enumerate() {
            solver.set_contact(i, c)?;
        }
        let lower = (opts.short_circuit && best_value.is_finite()).then_some(best_value);
        solver.set_targets(None, lower);
        let sol = if opts.warm_start {
            solver.solve()
        } else {
            solver.solve_cold()
        };
        eval.status = sol.status;
        eval.steps = sol.steps.total();
        stats.newton_steps += u64::from(eval.steps);
        if sol.warm_started {
            stats.warm_started += 1;
        }
        match sol.status {
            Status::Optimal => {
                last_dual = Some(sol.dual);
                eval.value = sol.value;
                if sol.value < best_value {
                    eval.outcome = Outcome::Improved;
                    best_value = sol.value;
                    best_lb = sol.lower_bound;
                    best.copy_from_slice(&candidate);
                    if !first {
                        sweep_improved = true;
                        // Keep trying the direction that just worked.
                        k = (k + 2 * n - 1) % (2 * n);
                        tried_in_sweep = 0;
                    }
                } else {
                    eval.outcome = Outcome::Worse;
                }
            }
            Status::LowerTargetExceeded => {
                last_dual = Some(sol.dual);
                stats.short_circuited += 1;
                eval.outcome = Outcome::RejectedTarget;
            }
            Status::Infeasible => {
                // The certificate v proves infeasibility here; near this pose it still gives
                // large bounds.
                last_dual = Some(sol.dual);
                eval.outcome = Outcome::Worse;
            }
            Status::PracticallyInfeasible => eval.outcome = Outcome::Worse,
            _ => eval.outcome = Outcome::Failed,
        }
        evaluations.push(eval);
        first = false;
    }
    solver.set_targets(None, None);
    Ok(SearchResult {
        pose: best,
        value: best_value,
        lower_bound: best_lb,
        evaluations,
        stats,
    })
}
