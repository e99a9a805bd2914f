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
//!
//! A member whose solve fails (step limit, numerical trouble) is retried once, cold, at a
//! looser tolerance. If that fails too, the member is still *decided* when its best iterate
//! holds the object ([`Member::holds`]): its wrench is then resisted and its optimum lies in
//! the certified interval [`lower_bound`, `value`], only wider than the tolerance asked. A
//! family is undecided only when some member ends with neither holding forces nor an
//! infeasibility certificate.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crate::{Contact, Settings, SetupError, Solution, Solver, Status};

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
    /// Whether the reported forces hold the object (equilibrium, every cone and normal bound):
    /// always for `Optimal` and the target statuses; for a solve that ended `IterationLimit`
    /// or `NumericalTrouble`, when its best iterate is feasible (checked against the contacts
    /// when the family has them, see [`evaluate_max`]). Such a member is decided — its wrench
    /// is resisted and its optimum lies in [`lower_bound`, `value`] — just not to the
    /// requested tolerance.
    ///
    /// [`lower_bound`]: Member::lower_bound
    /// [`value`]: Member::value
    pub holds: bool,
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
            holds: false,
        }
    }

    fn from_solution(
        index: usize,
        wrench: [f64; 6],
        sol: &Solution,
        keep_forces: bool,
        contacts: Option<&[Contact]>,
    ) -> Self {
        let holds = sol.status.has_feasible_forces()
            || (is_failure(sol.status)
                // The solver computes a bound only at iterates in equilibrium, and its
                // feasible Newton steps keep equilibrium: a positive bound means the best
                // iterate is a phase II (strictly feasible) point. Checked independently
                // when the contacts are known.
                && sol.value.is_finite()
                && sol.lower_bound > 0.0
                && contacts.is_none_or(|c| forces_hold(c, &wrench, sol)));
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
            holds,
        }
    }

    /// Decided by holding forces and a certified bound, but not to the tolerance.
    pub fn is_unconverged(&self) -> bool {
        self.holds && is_failure(self.status)
    }
}

fn is_failure(status: Status) -> bool {
    matches!(status, Status::IterationLimit | Status::NumericalTrouble)
}

/// Relative tolerance of [`forces_hold`] (roundoff of the solver's frame changes).
const HOLD_TOL: f64 = 1e-7;

/// Independent check that a solution's forces hold the object for `contacts` and `wrench`:
/// local and global forces agree, every cone and normal bound holds, and the contact wrenches
/// balance `wrench` (torques about the global origin), all to 1e-7 relative.
pub fn forces_hold(contacts: &[Contact], wrench: &[f64; 6], sol: &Solution) -> bool {
    if sol.num_contacts() != contacts.len() {
        return false;
    }
    let norm3 = |a: &[f64]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let mut total = [0.0; 6];
    let mut fscale = norm3(&wrench[..3]);
    let mut tscale = norm3(&wrench[3..]);
    for (i, c) in contacts.iter().enumerate() {
        let f = sol.force(i);
        let g = sol.force_global(i);
        if f.iter().chain(g.iter()).any(|x| !x.is_finite()) {
            return false;
        }
        let nn = norm3(&c.normal);
        let n = c.normal.map(|x| x / nn);
        let fmag = norm3(f);
        let tol = HOLD_TOL * fmag + f64::MIN_POSITIVE;
        let fz_global = g[0] * n[0] + g[1] * n[1] + g[2] * n[2];
        if (norm3(&g[..3]) - fmag).abs() > tol || (fz_global - f[2]).abs() > tol {
            return false;
        }
        let tors = match (c.torsion, f.get(3)) {
            (Some(gamma), Some(tau)) => c.mu * tau / gamma,
            (None, None) => 0.0,
            _ => return false,
        };
        if (f[0] * f[0] + f[1] * f[1] + tors * tors).sqrt() > c.mu * f[2] + tol {
            return false;
        }
        if c.max_normal.is_some_and(|m| f[2] > m + tol)
            || c.min_normal.is_some_and(|m| f[2] < m - tol)
        {
            return false;
        }
        let tq = crate::family::unit::cross(&c.position, &[g[0], g[1], g[2]]);
        for k in 0..3 {
            total[k] += g[k];
            total[3 + k] += tq[k] + g[3 + k];
        }
        let pn = norm3(&c.position);
        fscale = fscale.max(fmag);
        tscale = tscale.max(fmag * pn).max(norm3(&g[3..]));
    }
    let m = contacts.len().max(1) as f64;
    (0..6).all(|k| {
        let scale = if k < 3 {
            fscale
        } else {
            tscale.max(fscale * 1e-3)
        };
        (total[k] + wrench[k]).abs() <= HOLD_TOL * m * scale + f64::MIN_POSITIVE
    })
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
    /// Members decided by holding forces and a certified bound whose gap stayed above the
    /// tolerance even after the retry ([`Member::is_unconverged`]): the family's interval is
    /// certified but may be wider than the tolerance.
    pub unconverged: usize,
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
        if m.is_unconverged() {
            self.unconverged += 1;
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
        self.unconverged += o.unconverged;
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
///
/// `contacts`, when given, must be the solver's contacts: the forces of a member whose solve
/// failed are then checked against them ([`forces_hold`]) before the member counts as
/// decided; without them the solver's guarantee (a positive certified bound is only computed
/// at feasible iterates) is used.
pub fn evaluate_max(
    solver: &mut Solver,
    wrenches: &[[f64; 6]],
    order: &[usize],
    opts: &MaxOptions,
    initial_worst: f64,
    contacts: Option<&[Contact]>,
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
                solver, wrenches, order, opts, &shared, threads, contacts,
            ));
        }
    }
    let mut out = Vec::with_capacity(order.len());
    for &j in order {
        out.push(run_member(solver, j, &wrenches[j], opts, &shared, contacts));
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
    contacts: Option<&[Contact]>,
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
                    (
                        pos,
                        run_member(&mut s, j, &wrenches[j], opts, shared, contacts),
                    )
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
    contacts: Option<&[Contact]>,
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
    let m = if is_failure(status) {
        retry_looser(solver, index, wrench, opts, contacts)
    } else {
        Member::from_solution(
            index,
            *wrench,
            solver.solution(),
            opts.keep_forces,
            contacts,
        )
    };
    if (m.status == Status::Optimal || m.is_unconverged()) && m.lower_bound > 0.0 {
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
/// certified answer beats none. The steps of both attempts are counted. If the retry fails
/// too, the member keeps the better of the two attempts: the lower holding iterate, and the
/// larger of the two certified bounds (both bound the same optimum).
fn retry_looser(
    solver: &mut Solver,
    index: usize,
    wrench: &[f64; 6],
    opts: &MaxOptions,
    contacts: Option<&[Contact]>,
) -> Member {
    let first = Member::from_solution(
        index,
        *wrench,
        solver.solution(),
        opts.keep_forces,
        contacts,
    );
    let Settings {
        rel_tol, abs_tol, ..
    } = *solver.settings();
    let looser = (rel_tol * RETRY_LOOSENING).min(0.5);
    let _ = solver.set_tolerances(looser, abs_tol);
    solver.solve_cold();
    let _ = solver.set_tolerances(rel_tol, abs_tol);
    let mut m = Member::from_solution(
        index,
        *wrench,
        solver.solution(),
        opts.keep_forces,
        contacts,
    );
    let steps = m.steps + first.steps;
    if is_failure(m.status) {
        let bound = m.lower_bound.max(first.lower_bound);
        if first.holds && (!m.holds || first.value < m.value) {
            m = first;
        }
        m.lower_bound = bound;
    }
    m.steps = steps;
    m.retried = true;
    m
}

/// Factor by which a failed member's relative tolerance is loosened for its retry.
const RETRY_LOOSENING: f64 = 10.0;

/// The maximum over members: the largest `value` among those solved to optimality (or
/// decided by holding forces, [`Member::is_unconverged`]) and the largest certified
/// `lower_bound`, or +∞ if any member is infeasible.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxSummary {
    /// `Optimal` when every member was decided (the maximum lies in [`lower_bound`, `value`];
    /// wider than the tolerance if a member is unconverged); `Infeasible`/
    /// `PracticallyInfeasible` when one is infeasible (the maximum is +∞); otherwise the
    /// first failure status (`IterationLimit`, `NumericalTrouble`) of a member with neither
    /// holding forces nor a certificate: the maximum is then not certified.
    ///
    /// [`lower_bound`]: MaxSummary::lower_bound
    /// [`value`]: MaxSummary::value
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
            _ if (m.status == Status::Optimal || m.is_unconverged())
                && !s.status.is_infeasible() =>
            {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Method, Objective, Problem};

    fn grasp(soft: bool) -> Problem {
        let mk = |p: [f64; 3], n: [f64; 3]| {
            if soft {
                Contact::soft(p, n, 0.6, 0.01)
            } else {
                Contact::point(p, n, 0.6)
            }
        };
        Problem {
            contacts: vec![
                mk([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0]),
                mk([-0.05, 0.01, 0.0], [1.0, 0.0, 0.0]),
                mk([0.0, -0.05, 0.01], [0.0, 1.0, 0.0]),
            ],
            wrench: [0.3, -0.2, -9.81, 0.01, 0.02, -0.01],
            objective: Objective::MaxForce,
        }
    }

    #[test]
    fn optimal_forces_hold_and_other_wrenches_do_not() {
        for soft in [false, true] {
            let p = grasp(soft);
            let mut s = Solver::new(&p, Settings::default()).unwrap();
            let sol = s.solve();
            assert_eq!(sol.status, Status::Optimal);
            assert!(forces_hold(&p.contacts, &p.wrench, sol), "soft={soft}");
            let mut w = p.wrench;
            w[2] *= 1.01;
            assert!(!forces_hold(&p.contacts, &w, sol), "soft={soft}");
            let mut c = p.contacts.clone();
            c[0].mu = 1e-3;
            assert!(!forces_hold(&c, &p.wrench, sol), "soft={soft}");
            assert!(!forces_hold(&c[..2], &p.wrench, sol), "soft={soft}");
        }
    }

    #[test]
    fn a_failed_solve_with_feasible_iterate_is_decided() {
        // Step limits that stop each method short of 1e-10, after its iterates hold the object.
        for (method, steps) in [(Method::Barrier, 14), (Method::PrimalDual, 6)] {
            failed_solve_is_decided(method, steps);
        }
    }

    fn failed_solve_is_decided(method: Method, max_newton_steps: u32) {
        let p = grasp(false);
        let settings = Settings {
            rel_tol: 1e-10,
            max_newton_steps,
            method,
            ..Settings::default()
        };
        let mut s = Solver::new(&p, settings).unwrap();
        let sol = s.solve_cold();
        assert_eq!(
            sol.status,
            Status::IterationLimit,
            "{method:?} {:?}",
            sol.steps
        );
        let m = Member::from_solution(0, p.wrench, sol, false, Some(&p.contacts));
        assert!(m.holds && m.is_unconverged());
        let summary = summarise_max(std::slice::from_ref(&m));
        assert_eq!(summary.status, Status::Optimal);
        assert!(summary.lower_bound <= summary.value);
        // The same iterate against a wrench it does not balance is not decided.
        let mut w = p.wrench;
        w[0] += 1.0;
        let bad = Member::from_solution(0, w, sol, false, Some(&p.contacts));
        assert!(!bad.holds);
        assert_eq!(summarise_max(&[bad]).status, Status::IterationLimit);
    }
}
