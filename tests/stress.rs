//! Robustness over a seeded sample of 10⁴ varied random problems (`fop_workspace::stress`:
//! every preset hand and random sphere grasps of 2–12 contacts, point, soft and mixed
//! contacts, every objective, normal-force bounds in about 30%), each solved cold at 1e-3
//! and 1e-6 with the default method: every solve is decided (no iteration limit, no
//! numerical trouble), and every answer passes the independent checks of
//! `fop_workspace::check::verify_solution` (forces that hold the object, certificates in
//! every dual cone, bounds below values and within tolerance).

use fop::{Settings, Solver, Status};
use fop_workspace::check::verify_solution;
use fop_workspace::stress;

const SEED: u64 = 11;
const COUNT: u64 = 10_000;

fn run(rel_tol: f64) {
    let mut failures = Vec::new();
    let mut infeasible = 0;
    let mut optimal = 0;
    for i in 0..COUNT {
        let p = stress::problem(SEED, i);
        let mut solver = Solver::new(&p, Settings::with_rel_tol(rel_tol)).expect("valid problem");
        let abs_tol = solver.settings().abs_tol;
        let sol = solver.solve();
        match sol.status {
            Status::Optimal => optimal += 1,
            Status::Infeasible => infeasible += 1,
            _ => {}
        }
        if let Err(e) = verify_solution(&p, sol, rel_tol, abs_tol) {
            failures.push(format!("{}: {e}", stress::name(SEED, i)));
        }
    }
    assert!(
        failures.is_empty(),
        "rel {rel_tol:e}: {} of {COUNT} failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The sample has both kinds in quantity, so neither path goes untested.
    assert!(
        optimal > COUNT / 2 && infeasible > COUNT / 10,
        "{optimal} optimal, {infeasible} infeasible"
    );
}

#[test]
fn ten_thousand_random_problems_at_1e_3_are_all_decided_and_verified() {
    run(1e-3);
}

#[test]
fn ten_thousand_random_problems_at_1e_6_are_all_decided_and_verified() {
    run(1e-6);
}

#[test]
fn the_checks_reject_answers_that_do_not_fit_the_problem() {
    let mut seen = [false; 2];
    for i in 0..200 {
        let p = stress::problem(SEED, i);
        let mut solver = Solver::new(&p, Settings::with_rel_tol(1e-6)).expect("valid problem");
        let sol = solver.solve().clone();
        assert!(verify_solution(&p, &sol, 1e-6, 1e-9).is_ok());
        // The same answer for a problem whose wrench is 10% larger is wrong.
        let mut q = p.clone();
        for w in q.wrench.iter_mut() {
            *w *= 1.1;
        }
        match sol.status {
            Status::Optimal => {
                assert!(verify_solution(&q, &sol, 1e-6, 1e-9).is_err());
                let mut low = sol.clone();
                low.value *= 0.99;
                assert!(verify_solution(&p, &low, 1e-6, 1e-9).is_err());
                seen[0] = true;
            }
            Status::Infeasible => {
                // Scaling the wrench keeps infeasibility; moving a contact breaks the proof.
                let mut moved = p.clone();
                moved.contacts[0].normal = moved.contacts[0].normal.map(|x| -x);
                if verify_solution(&moved, &sol, 1e-6, 1e-9).is_err() {
                    seen[1] = true;
                }
            }
            _ => {}
        }
    }
    assert!(seen.iter().all(|s| *s), "{seen:?}");
}

/// Found by the 10⁶-problem run (seed 2): a three-contact `sum_squares` grasp whose every
/// holding force is over 10⁸ times its load. The primal–dual KKT factors lose the accuracy
/// an exact equilibrium needs there; before, forces 4e-6 out of equilibrium were reported
/// optimal. The proved bound decides it: practically infeasible, with a checked bound.
#[test]
fn a_grasp_needing_forces_over_1e8_times_its_load_is_practically_infeasible() {
    let problem = stress::problem(2, 648_623);
    for rel_tol in [1e-3, 1e-6] {
        let mut solver = Solver::new(&problem, Settings::with_rel_tol(rel_tol)).expect("setup");
        let sol = solver.solve();
        verify_solution(&problem, sol, rel_tol, Settings::default().abs_tol)
            .unwrap_or_else(|e| panic!("rel_tol {rel_tol}: {e}"));
        assert_eq!(
            sol.status,
            Status::PracticallyInfeasible,
            "rel_tol {rel_tol}"
        );
    }
}

/// `sum_squares` grasps of 2–5 contacts whose holding forces are 5·10⁴–10⁶ times their load
/// (found in 4 × 10⁶-problem stress runs): at 1e-6 the first primal–dual run's τ falls to
/// 1e-9 and its KKT factors can no longer give forces in equilibrium, so it ends in
/// numerical trouble; the restart in the units of the proved bound's forces solves each.
/// Each must be optimal and pass the independent checks; a second cold solve on the same
/// solver must repeat the first bit for bit (the restart's scale does not carry over), and a
/// warm solve after it must pass the checks too.
#[test]
fn grasps_with_forces_far_beyond_their_load_are_solved_by_the_restart() {
    let cases = [
        (1, 466_434),
        (1, 935_817),
        (2, 49_458),
        (2, 464_136),
        (3, 349_621),
        (3, 665_949),
        (3, 962_355),
        (4, 345_234),
    ];
    for (seed, index) in cases {
        let name = stress::name(seed, index);
        let problem = stress::problem(seed, index);
        let settings = Settings::with_rel_tol(1e-6);
        let mut solver = Solver::new(&problem, settings).expect("setup");
        let first = solver.solve_cold().clone();
        verify_solution(&problem, &first, 1e-6, settings.abs_tol)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(first.status, Status::Optimal, "{name}");
        let again = solver.solve_cold();
        assert_eq!(again.steps, first.steps, "{name}");
        assert_eq!(again.value.to_bits(), first.value.to_bits(), "{name}");
        assert!(again.forces().eq(first.forces()), "{name}");
        let warm = solver.solve();
        verify_solution(&problem, warm, 1e-6, settings.abs_tol)
            .unwrap_or_else(|e| panic!("{name} warm: {e}"));
    }
}
