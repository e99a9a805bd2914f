//! Trajectory mode: a stream of wrenches on one grasp (the object moves, accelerates, is
//! pushed), each solved warm-started from the previous solution (§VII-A). Consecutive
//! wrenches are close, so the previous forces, corrected onto the new equilibrium, are
//! usually a few Newton steps from the new optimum.

use crate::family::members::FamilyStats;
use crate::{SetupError, Solution, Solver, Status};

/// Solves `solver`'s problem for each wrench of `wrenches` in turn, warm-started (if the
/// solver's settings allow), and hands each solution to `on_solution(k, &solution)`.
/// Stops at the first invalid wrench with its setup error; the solutions before it were
/// delivered.
pub fn trajectory<I, F>(
    solver: &mut Solver,
    wrenches: I,
    mut on_solution: F,
) -> Result<FamilyStats, SetupError>
where
    I: IntoIterator<Item = [f64; 6]>,
    F: FnMut(usize, &Solution),
{
    let mut stats = FamilyStats::default();
    solver.set_targets(None, None);
    for (k, w) in wrenches.into_iter().enumerate() {
        solver.set_wrench(w)?;
        let sol = solver.solve();
        stats.fops += 1;
        stats.newton_steps += u64::from(sol.steps.total());
        if sol.warm_started {
            stats.warm_started += 1;
        }
        if sol.status == Status::Unsolved {
            stats.skipped += 1;
        }
        on_solution(k, sol);
    }
    Ok(stats)
}
