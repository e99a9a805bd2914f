//! Inputs the fuzz targets of `fuzz/` found, kept as regression tests (issue 26): each is the
//! input as the target saw it, checked the way the target checks it.

use fop_workspace::check::verify_solution;

/// Solves `json` (a problem document) cold with `rel_tol` and checks the answer as the fuzz
/// target `solver` does.
fn solve_and_verify(json: &str, rel_tol: f64) {
    let file = fop_models::format::read_problem_line(1, json)
        .problem
        .expect("the problem reads");
    let problem = file.to_problem();
    let settings = fop::Settings {
        rel_tol,
        ..fop::Settings::default()
    };
    let mut solver = fop::Solver::new(&problem, settings).expect("a valid grasp");
    let sol = solver.solve();
    verify_solution(&problem, sol, settings.rel_tol, settings.abs_tol)
        .unwrap_or_else(|e| panic!("{e}: {:?} value {}", sol.status, sol.value));
}

/// `solver`, found in its first minute: no load at all (w = 0), `sum_squares`, 11 contacts.
/// The solver answers optimal with forces of about 1e-14 N (value 7e-27) that balance to
/// 2.5e-14; the independent check measured that against the forces' own scale and called it
/// unbalanced. It now allows the same absolute 1e-12 as its cone and bound checks.
#[test]
fn no_load_sum_squares_forces_of_1e_14_are_balanced() {
    solve_and_verify(
        include_str!("data/fuzz/solver-no-load-sum-squares.json"),
        1e-3,
    );
}

/// Solves `json` cold, then warm-started for each of `wrenches`, checking every answer.
fn solve_warm_and_verify(json: &str, rel_tol: f64, wrenches: &[[f64; 6]]) {
    let file = fop_models::format::read_problem_line(1, json)
        .problem
        .expect("the problem reads");
    let mut problem = file.to_problem();
    let settings = fop::Settings {
        rel_tol,
        ..fop::Settings::default()
    };
    let mut solver = fop::Solver::new(&problem, settings).expect("a valid grasp");
    for (k, w) in std::iter::once(problem.wrench)
        .chain(wrenches.iter().copied())
        .enumerate()
    {
        problem.wrench = w;
        solver.set_wrench(w).unwrap();
        let sol = solver.solve();
        verify_solution(&problem, sol, settings.rel_tol, settings.abs_tol).unwrap_or_else(|e| {
            panic!(
                "solve {k}: {e}: {:?} value {} bound {}",
                sol.status, sol.value, sol.lower_bound
            )
        });
    }
}

/// `solver`: no load, `max_force`, 6 contacts, solved twice: the cold solve is optimal, the
/// warm-started one (same zero wrench) ended in numerical trouble.
#[test]
fn a_warm_start_after_a_solve_with_no_load_is_decided() {
    let zero = [0.0, 0.0, -0.0, 0.0, 0.0, -0.0];
    solve_warm_and_verify(
        include_str!("data/fuzz/solver-no-load-warm-max-force.json"),
        1e-3,
        &[zero],
    );
}

/// `daemon_request`: a register a client could send, valid to the daemon's checks, with
/// friction coefficients of 1.8e-304 and 2.1e-314 and a lower target of 1.4e-309. The
/// solver's forces overflowed (7e298, then inf), the infinite value passed the residual
/// test of its certification, and the answer claimed holding forces (`lower_target_exceeded`)
/// that were inf and NaN; the daemon sent them. Forces an answer claims must hold the
/// object, and so be finite.
#[test]
fn forces_an_early_exit_claims_are_finite_and_hold_the_object() {
    let json = include_str!("data/fuzz/daemon-register-tiny-mu-lower-target.json");
    let problem = fop_models::format::read_problem_line(1, json)
        .problem
        .expect("the problem reads")
        .to_problem();
    let settings = fop::Settings {
        lower_target: Some(1.390671161567e-309),
        ..fop::Settings::default()
    };
    let mut solver = fop::Solver::new(&problem, settings).expect("the daemon accepts it");
    let sol = solver.solve();
    if sol.status.has_feasible_forces() {
        assert!(
            sol.value.is_finite(),
            "{:?} value {}",
            sol.status,
            sol.value
        );
        fop_workspace::check::check_forces(&problem, sol, 1e-6)
            .unwrap_or_else(|e| panic!("{:?}: {e}", sol.status));
    }
}

/// `solver`, found in the issue-26 campaign (2026-12-22, at 14:22 UTC, 351 executions into
/// the solver's run): no load (w = 0), `sum_force`, `rel_tol` 1e-6, 10 contacts of which 8
/// are the same point contact (same position, normal and friction), and a lower normal-force
/// bound on another. The primal–dual method ends in `NumericalTrouble` (value inf, bound 1.73),
/// an undecided status. The campaign's second run found more of the family: coincident
/// contacts are not needed (4 distinct contacts, the third input here), and `max_force` and a
/// warm start to an almost zero wrench end the same way; all have no load or almost none and a
/// lower bound. `Method::Auto` now hands such a solve to the barrier method, which decides them.
#[test]
fn no_load_sum_force_with_eight_coincident_contacts_is_decided() {
    solve_and_verify(
        include_str!("data/fuzz/solver-eight-coincident-contacts-no-load-sum-force.json"),
        1e-6,
    );
    solve_and_verify(
        include_str!("data/fuzz/solver-coincident-contacts-no-load-sum-force-2.json"),
        1e-6,
    );
    solve_and_verify(
        include_str!("data/fuzz/solver-four-contacts-no-load-sum-force.json"),
        1e-6,
    );
}

/// `solver`, found in the issue-26 campaign's second run (2026-12-22, 14:25–14:38 UTC,
/// twice in 147163 executions): a pure torque that no grasp of these two contacts (0.1 mm
/// apart, almost the same normal) can hold. The frame took a direction the contacts reach
/// feebly (singular value below 1e-7 of the largest) for null, and answered `Infeasible` with
/// that direction as the certificate; but A_iᵀv, small, lay outside K_i* of contact 0 by 7.6e-9
/// (cold, `rel_tol` 1e-6) and by 7.0e-8 (the third solve of a warm-started sequence, 1e-3).
/// The null direction is now a certificate only when it passes the exact test; else the solve
/// keeps the direction and the engine proves infeasibility.
#[test]
fn an_infeasible_pure_torque_has_a_certificate_the_check_accepts() {
    solve_and_verify(
        include_str!("data/fuzz/solver-infeasible-certificate-outside-dual-cone.json"),
        1e-6,
    );
    let zero = [0.0, 0.0, -0.0, 0.0, 0.0, -0.0];
    solve_warm_and_verify(
        include_str!("data/fuzz/solver-infeasible-certificate-outside-dual-cone-warm.json"),
        1e-3,
        &[
            zero,
            [
                -0.0,
                -0.0,
                -0.0,
                0.566594887517014,
                0.0,
                -0.8123030709977771,
            ],
        ],
    );
}

/// `solver`, found by CI's 30-second run on 2026-12-24 (2842 executions in), after the two
/// fixes above: the same family (no load, a lower normal-force bound on contact 0, nine
/// coincident point contacts), `sum_force`, 11 contacts, `rel_tol` 1e-3. At the optimum
/// (clarabel: 0.38335488509) contacts 0 and 1 push against each other and the nine sit at
/// their cones' apex, and the torque about the line through contacts 0 and 1 is reachable
/// only through those nine. The primal point's corrections onto the equilibrium diverged
/// (the least-norm one moves the nine out of their cones, putting them back undoes it) and
/// every solve ended undecided. The barrier-metric correction (`solver/pd/dikin.rs`) now
/// certifies it.
#[test]
fn no_load_with_a_lower_bound_and_coincident_contacts_is_decided() {
    solve_and_verify(
        include_str!("data/fuzz/solver-no-load-min-bound-eight-coincident-sum-force.json"),
        1e-3,
    );
    solve_and_verify(
        include_str!("data/fuzz/solver-no-load-min-bound-eight-coincident-sum-force.json"),
        1e-6,
    );
}

/// `solver`, found in the 2026-12-24 campaign's second session (the first after 7657
/// executions on the fix above, two more within 33 k executions of `-fork=1
/// -ignore_crashes=1`): the same family, cold at `rel_tol` 1e-3: no load, a lower bound on
/// one contact, coincident point contacts; a soft contact among the point ones and
/// `max_normal` (first), `max_force` (second), `sum_force` (third). Each ended
/// `IterationLimit` or `NumericalTrouble` (value inf, bound 0), undecided. In the first the
/// corrections left an equilibrium residual of 3.4e-12 (the test allows 2e-12), and the
/// barrier-metric correction blew up on the direction only the zeroed apex contacts reach.
/// Its triangle now takes vanishing pivots as zero.
#[test]
fn no_load_lower_bound_coincident_contacts_more_of_the_family_are_decided() {
    for file in [
        include_str!("data/fuzz/solver-no-load-min-bound-coincident-mixed-max-normal.json"),
        include_str!("data/fuzz/solver-no-load-min-bound-coincident-max-force-2.json"),
        include_str!("data/fuzz/solver-no-load-min-bound-coincident-sum-force-3.json"),
    ] {
        solve_and_verify(file, 1e-3);
    }
}

/// `solver`, found in the same second session's fork run (on the commit before the one
/// above; 1 of its 58 crashes still fails after it, the other 57 are the family above):
/// six nearly coincident contacts (five soft, 0.07 mm from the point one, normals alike to
/// 1e-5) with lower bounds, a pure force, `sum_force`, `rel_tol` 1e-3. The solve answered
/// `Infeasible` with a certificate outside contact 0's dual cone by 2.4e-8 in user rows
/// (the independent check allows 1e-9): the frame took a direction of singular value 2e-8
/// of the largest for null (below what the Gram matrix resolves), and the wrench's
/// component in it for proof. The frame now resolves such directions from the contact
/// matrix itself before it calls one null.
#[test]
fn an_infeasible_certificate_of_nearly_coincident_contacts_holds_in_user_rows() {
    solve_and_verify(
        include_str!("data/fuzz/solver-infeasible-nearly-coincident-soft-certificate.json"),
        1e-3,
    );
}

/// `solver`: 18 of the 19 crashes of a 15-minute fork run (899 395 executions) on commit
/// `1300a61`, each line the input's name, `rel_tol`, the wrenches solved in turn (the first
/// is the problem's own) up to the one that failed, and the problem. Two families:
/// - 13 answered `Infeasible` with the wrench's component in a direction of nearly
///   coincident contacts as proof, outside a dual cone by 1e-9 to 3e-8 in user rows. The
///   direction's singular value (1e-9 to 3e-8 of the largest) lies below what the frame's
///   Gram matrix resolves; the frame now computes singular values from the contact matrix
///   itself (Givens rotations, then the SVD of the triangle) before it calls a direction
///   null, and the solve keeps directions it resolves.
/// - 5 ended undecided (`IterationLimit`, `NumericalTrouble`) because the primal–dual
///   engine, stopping, did not decide with its last iterate's forces even when their value
///   was within 1e-12 of the best bound (and `Auto` then handed the grasp to a barrier solve
///   that ran out of steps).
#[test]
fn the_solver_campaign_on_1300a61_is_decided_and_certified() {
    solve_cases(include_str!("data/fuzz/solver-campaign-1300a61.jsonl"));
}

/// `solver`: the 19th crash of that run, a cold solve at `rel_tol` 1e-6 (five nearly
/// coincident soft contacts with both normal-force bounds, `max_force`). The primal–dual
/// engine proves the bound 57.161785 but ends in numerical trouble without forces; the
/// barrier solve `Auto` then runs finds forces of value 57.161792 (within 1.2e-7 of that
/// bound) but proves only 57.0796 itself and runs out of steps. The two together decide it;
/// joining them needs the bound multipliers that go with the engine's best dual vector.
#[test]
#[ignore = "open (issue 26): the primal-dual bound and the barrier forces are not joined"]
fn a_cold_solve_whose_bound_and_forces_come_from_two_methods_is_decided() {
    solve_cases(include_str!(
        "data/fuzz/solver-cold-1e-6-barrier-forces-pd-bound.jsonl"
    ));
}

/// `solver`: the 24 crashes of a 20-minute run (`-fork=1 -ignore_crashes=1`, 903 556
/// executions) on commit `586523c` and one of a shorter run before it, less the 5 still
/// open (below):
/// - 18 (at `rel_tol` 1e-6) were nearly collinear contacts whose holding forces are 10¹⁷
///   times the wrench: the primal–dual engine stopped with such forces and a bound of 10¹⁶,
///   and reported the solve undecided. A stop with a bound beyond the practical limit is now
///   `PracticallyInfeasible`, as it is for a run that ends normally;
/// - 2 were warm barrier solves of coincident contacts without tangential force that answered
///   `Optimal` with a normal force of −3.8e-4 (in the cone's mirror image, where the cone's
///   quadratic is positive too): the barrier's step now stops at f_z = 0 as well (and an
///   epigraph's at F = 0).
#[test]
fn the_solver_campaign_on_586523c_is_decided_and_certified() {
    solve_cases(include_str!("data/fuzz/solver-campaign-586523c.jsonl"));
}

/// `solver`: the 5 inputs of that run still open: nearly coincident contacts, most with lower
/// normal-force bounds, at `rel_tol` 1e-6 (and one at 1e-3). The primal–dual engine ends in
/// numerical trouble and the barrier solve after it runs out of steps or fails too.
#[test]
#[ignore = "open (issue 26): coincident contacts with lower bounds left undecided"]
fn coincident_contacts_with_lower_bounds_are_decided() {
    solve_cases(include_str!(
        "data/fuzz/solver-open-coincident-lower-bounds.jsonl"
    ));
}

/// Each line of `cases` (input name, `rel_tol`, wrenches solved in turn, problem) solved and
/// checked as the fuzz target `solver` does.
fn solve_cases(cases: &str) {
    for line in cases.lines() {
        let case: serde_json::Value = serde_json::from_str(line).expect("a case line");
        let name = case["input"].as_str().expect("input");
        let rel_tol = case["rel_tol"].as_f64().expect("rel_tol");
        let wrenches: Vec<[f64; 6]> = case["wrenches"]
            .as_array()
            .expect("wrenches")
            .iter()
            .map(|w| std::array::from_fn(|k| w[k].as_f64().expect("a wrench component")))
            .collect();
        let problem = case["problem"].as_str().expect("problem");
        let result = std::panic::catch_unwind(|| {
            solve_warm_and_verify(problem, rel_tol, &wrenches[1..]);
        });
        assert!(result.is_ok(), "{name} (rel_tol {rel_tol}) fails");
    }
}
