//! The engine shared by every "maximum over a list of wrenches" family (force closure, wrench
//! box): solve the members in a given order on one solver, optionally warm-started from each
//! other, optionally short-circuited against the current worst, optionally across threads.
//!
//! Primal short-circuit (§VII-B): while looking for the largest optimum, a member only matters
//! if it can beat the current worst. With the upper target U set to the *certified lower
//! bound* of the current worst, a member stops (`UpperTargetMet`) as soon as it holds forces
//! below U, which proves F*_j < U ≤ F*_worst: it is provably not the worst. The family's
//! answer — the largest `value` over the members solved to optimality, certified by the
//! largest `lower_bound` — is therefore the same, up to the solver tolerance, as without
//! short-circuiting.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::{Settings, SetupError, Solution, Solver, Status};

/// One member FOP of a family and how its solve ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Member {
    /// Position of the member in the family's own list (e.g. the vertex number).
    pub index: usize,
    /// The wrench solved for (global frame, torque about the global origin).
    pub wrench: [f64; 6],
    /// How the solve ended; `Unsolved` when the member was skipped (family already decided).
    pub status: Status,
    /// Objective at the returned forces (+∞ when infeasible or skipped).
    pub value: f64,
    /// Certified lower bound on this member's optimum.
    pub lower_bound: f64,
    /// Dual vector (sensitivity ∂F*/∂w), or the certificate's v when infeasible.
    pub dual: [f64; 6],
    /// Newton steps this member took (0 when skipped).
    pub steps: u32,
    /// Whether the solve kept its warm start.
    pub warm_started: bool,
    /// Local contact forces, concatenated in contact order, when the family keeps them.
    pub forces: Option<Vec<f64>>,
    /// Whether the first solve failed and this is the looser-tolerance retry.
    pub retried: bool,
}

impl Member {
    fn skipped(index: usize, wrench: [f64; 6]) -> Self {
        Self {
            index,
            wrench,
            status: Status::Unsolved,
            value: f64::INFINITY,
            lower_bound: 0.0,
            dual: [0.0; 6],
            steps: 0,
            warm_started: false,
            forces: None,
            retried: false,
        }
    }

    fn from_solution(index: usize, wrench: [f64; 6], sol: &Solution, keep_forces: bool) -> Self {
        Self {
            index,
            wrench,
            status: sol.status,
            value: sol.value,
            lower_bound: sol.lower_bound,
            dual: sol.dual,
            steps: sol.steps.total(),
            warm_started: sol.warm_started,
            forces: keep_forces.then(|| sol.forces().flatten().copied().collect()),
            retried: false,
        }
    }
}

/// Work counters of a family evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FamilyStats {
    /// Member FOPs the family had to decide (solved, short-circuited or rejected with zero
    /// steps); skipped members are not counted.
    pub fops: usize,
    /// Newton steps over all members, discarded warm-start steps included.
    pub newton_steps: u64,
    /// Members stopped early by a target (`UpperTargetMet` / `LowerTargetExceeded`).
    pub short_circuited: usize,
    /// Members decided with zero Newton steps (a previous dual vector already proved them).
    pub zero_step: usize,
    /// Members whose warm start was kept.
    pub warm_started: usize,
    /// Members never looked at because the family's answer was already known.
    pub skipped: usize,
    /// Members whose solve failed and was retried with a looser tolerance.
    pub retried: usize,
}

impl FamilyStats {
    /// Mean Newton steps per decided FOP (the paper's figure of merit, §VIII).
    pub fn steps_per_fop(&self) -> f64 {
        if self.fops == 0 {
            0.0
        } else {
            self.newton_steps as f64 / self.fops as f64
        }
    }

    /// Counts one member.
    pub fn count(&mut self, m: &Member) {
        if m.status == Status::Unsolved {
            self.skipped += 1;
            return;
        }
        self.fops += 1;
        self.newton_steps += u64::from(m.steps);
        if matches!(
            m.status,
            Status::UpperTargetMet | Status::LowerTargetExceeded
        ) {
            self.short_circuited += 1;
        }
        if m.warm_started {
            self.warm_started += 1;
        }
        if m.retried {
            self.retried += 1;
        }
    }

    /// Adds another evaluation's counters.
    pub fn merge(&mut self, o: &FamilyStats) {
        self.fops += o.fops;
        self.newton_steps += o.newton_steps;
        self.short_circuited += o.short_circuited;
        self.zero_step += o.zero_step;
        self.warm_started += o.warm_started;
        self.skipped += o.skipped;
        self.retried += o.retried;
    }
}

/// How a max-family is evaluated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MaxOptions {
    /// Warm-start each member from the previous one (§VII-A); otherwise every solve is cold.
    pub warm_start: bool,
    /// Primal short-circuit against the current worst (see the module doc).
    pub short_circuit: bool,
    /// Stop looking at further members once one is infeasible (the maximum is then +∞).
    pub stop_at_infeasible: bool,
    /// Keep every member's contact forces (needed for the instant-force map).
    pub keep_forces: bool,
    /// Threads to spread the members over (1: sequential on the caller's solver). With more,
    /// each thread clones the solver and takes every `threads`-th member of the order, and the
    /// current worst is shared, so short-circuiting still works across threads.
    pub threads: usize,
}

impl Default for MaxOptions {
    fn default() -> Self {
        Self {
            warm_start: true,
            short_circuit: true,
            stop_at_infeasible: true,
            keep_forces: false,
            threads: 1,
        }
    }
}

/// State shared by the threads of one evaluation.
struct Shared {
    /// Bits of the largest certified lower bound so far (non-negative f64s order as u64s).
    worst_lb: AtomicU64,
    stop: AtomicBool,
}

/// Solves `wrenches[order[0]], wrenches[order[1]], …` and returns the members in `order`'s
/// order. `initial_worst` seeds the short-circuit target (a lower bound already known to be
/// at most the family's maximum, e.g. an interior point of a wrench box).
pub fn evaluate_max(
    solver: &mut Solver,
    wrenches: &[[f64; 6]],
    order: &[usize],
    opts: &MaxOptions,
    initial_worst: f64,
) -> Result<Vec<Member>, SetupError> {
    // Validate every wrench up front so a bad one cannot leave the family half done.
    let probe = solver.wrench();
    for w in wrenches {
        solver.set_wrench(*w)?;
    }
    solver.set_wrench(probe)?;
    let shared = Shared {
        worst_lb: AtomicU64::new(initial_worst.max(0.0).to_bits()),
        stop: AtomicBool::new(false),
    };
    let threads = opts.threads.max(1).min(order.len().max(1));
    if threads > 1 {
        #[cfg(feature = "parallel")]
        {
            return Ok(evaluate_parallel(
                solver, wrenches, order, opts, &shared, threads,
            ));
        }
    }
    let mut out = Vec::with_capacity(order.len());
    for &j in order {
        out.push(run_member(solver, j, &wrenches[j], opts, &shared));
    }
    solver.set_targets(None, None);
    Ok(out)
}

#[cfg(feature = "parallel")]
fn evaluate_parallel(
    solver: &Solver,
    wrenches: &[[f64; 6]],
    order: &[usize],
    opts: &MaxOptions,
    shared: &Shared,
    threads: usize,
) -> Vec<Member> {
    use rayon::prelude::*;
    let mut parts: Vec<Vec<(usize, Member)>> = (0..threads)
        .into_par_iter()
        .map(|t| {
            let mut s = solver.clone();
            (t..order.len())
                .step_by(threads)
                .map(|pos| {
                    let j = order[pos];
                    (pos, run_member(&mut s, j, &wrenches[j], opts, shared))
                })
                .collect()
        })
        .collect();
    let mut all: Vec<(usize, Member)> = parts.drain(..).flatten().collect();
    all.sort_by_key(|(pos, _)| *pos);
    all.into_iter().map(|(_, m)| m).collect()
}

fn run_member(
    solver: &mut Solver,
    index: usize,
    wrench: &[f64; 6],
    opts: &MaxOptions,
    shared: &Shared,
) -> Member {
    if shared.stop.load(Ordering::Relaxed) {
        return Member::skipped(index, *wrench);
    }
    // Validated in evaluate_max; cannot fail here.
    let _ = solver.set_wrench(*wrench);
    let worst = f64::from_bits(shared.worst_lb.load(Ordering::Relaxed));
    let upper = (opts.short_circuit && worst > 0.0).then_some(worst);
    solver.set_targets(upper, None);
    let warm = opts.warm_start;
    let status = if warm {
        solver.solve()
    } else {
        solver.solve_cold()
    }
    .status;
    let m = if matches!(status, Status::IterationLimit | Status::NumericalTrouble) {
        retry_looser(solver, index, wrench, opts)
    } else {
        Member::from_solution(index, *wrench, solver.solution(), opts.keep_forces)
    };
    if m.status == Status::Optimal && m.lower_bound > 0.0 {
        shared
            .worst_lb
            .fetch_max(m.lower_bound.to_bits(), Ordering::Relaxed);
    }
    if m.status.is_infeasible() && opts.stop_at_infeasible {
        shared.stop.store(true, Ordering::Relaxed);
    }
    m
}

/// A member whose solve failed (step limit, numerical trouble) is retried once, cold, with a
/// ten times looser relative tolerance: a family needs every member decided, and a looser but
/// certified answer beats none. The steps of both attempts are counted.
fn retry_looser(solver: &mut Solver, index: usize, wrench: &[f64; 6], opts: &MaxOptions) -> Member {
    let first = solver.solution().steps.total();
    let Settings {
        rel_tol, abs_tol, ..
    } = *solver.settings();
    let looser = (rel_tol * RETRY_LOOSENING).min(0.5);
    let _ = solver.set_tolerances(looser, abs_tol);
    solver.solve_cold();
    let _ = solver.set_tolerances(rel_tol, abs_tol);
    let mut m = Member::from_solution(index, *wrench, solver.solution(), opts.keep_forces);
    m.steps += first;
    m.retried = true;
    m
}

/// Factor by which a failed member's relative tolerance is loosened for its retry.
const RETRY_LOOSENING: f64 = 10.0;

/// The maximum over members: the largest `value` among those solved to optimality and the
/// largest certified `lower_bound`, or +∞ if any member is infeasible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxSummary {
    /// `Optimal` when every member was decided; `Infeasible`/`PracticallyInfeasible` when one
    /// is (the maximum is +∞); otherwise the first failure status (`IterationLimit`,
    /// `NumericalTrouble`): the maximum is then not certified.
    pub status: Status,
    /// Position (in the returned member list) of the worst member.
    pub worst: Option<usize>,
    /// Largest value (upper end of the certified interval).
    pub value: f64,
    /// Largest lower bound (lower end of the certified interval).
    pub lower_bound: f64,
}

/// Summarises members as a maximum.
pub fn summarise_max(members: &[Member]) -> MaxSummary {
    let mut s = MaxSummary {
        status: Status::Optimal,
        worst: None,
        value: 0.0,
        lower_bound: 0.0,
    };
    let mut failure = None;
    for (k, m) in members.iter().enumerate() {
        match m.status {
            Status::Infeasible | Status::PracticallyInfeasible => {
                // The first strict certificate wins; a practical one only if none is strict.
                let better = match s.status {
                    Status::Infeasible => false,
                    Status::PracticallyInfeasible => m.status == Status::Infeasible,
                    _ => true,
                };
                if better {
                    s.status = m.status;
                    s.worst = Some(k);
                }
                s.value = f64::INFINITY;
                s.lower_bound = f64::INFINITY;
            }
            Status::Optimal if !s.status.is_infeasible() => {
                if s.worst.is_none() || m.value > s.value {
                    s.value = m.value;
                    s.worst = Some(k);
                }
                s.lower_bound = s.lower_bound.max(m.lower_bound);
            }
            Status::IterationLimit | Status::NumericalTrouble if failure.is_none() => {
                failure = Some(m.status);
            }
            _ => {}
        }
    }
    if let Some(f) = failure
        && !s.status.is_infeasible()
    {
        s.status = f;
    }
    s
}
