//! Every line of the reference corpora, at ε_rel = 1e-2, 1e-3, 1e-6 and 1e-8: the status agrees with the
//! reference; optimal answers bracket the reference (lower_bound ≤ F* ≤ value) within the
//! requested gap, with forces that hold the object and a dual vector that proves the bound when
//! recomputed independently; infeasible answers carry a certificate an independent check
//! accepts.
//!
//! With the default method (primal–dual cold solves) no line may end uncertified at any of
//! these tolerances. (The paper's barrier method, not run here, leaves a few uncertified at
//! 1e-8; an uncertified answer must still bracket the reference with its best bound.)

use fop::{Settings, Solver, Status};
use fop_workspace::check::{check_certificate, check_forces, dual_bound};
use fop_workspace::corpus;

/// Relative slack for comparing with a reference computed at 1e-10 by another solver.
const REF_SLACK: f64 = 1e-7;
/// Relative accuracy of certificate and feasibility checks.
const CHECK_REL: f64 = 1e-9;

#[derive(Default, Debug)]
struct Tally {
    optimal: usize,
    infeasible: usize,
    practically_infeasible: usize,
    uncertified: usize,
}

fn run(file: &str, rel_tol: f64) -> Tally {
    let cases = corpus::load(file);
    assert!(!cases.is_empty(), "{file} is empty");
    let mut tally = Tally::default();
    let mut failures = Vec::new();
    for case in &cases {
        let p = &case.problem;
        let mut solver = Solver::new(p, Settings::with_rel_tol(rel_tol))
            .unwrap_or_else(|e| panic!("{}: setup failed: {e}", case.name));
        let sol = solver.solve();
        let name = &case.name;
        let mut fail = |msg: String| failures.push(format!("{name}: {msg}"));
        match (case.status(), sol.status) {
            (Some("optimal"), status) => {
                let reference = case.value().expect("optimal reference has a value");
                let lo = reference * (1.0 + REF_SLACK) + 1e-9;
                let hi = reference * (1.0 - REF_SLACK) - 1e-9;
                if sol.lower_bound > lo || sol.value < hi {
                    fail(format!(
                        "{status:?}: [{}, {}] does not bracket reference {reference}",
                        sol.lower_bound, sol.value
                    ));
                    continue;
                }
                if sol.value.is_finite()
                    && let Err(e) = check_forces(p, sol, CHECK_REL * 1e3)
                {
                    fail(format!("{status:?}: {e}"));
                }
                if let Some(b) = dual_bound(p, &sol.dual) {
                    // The dual vector alone must prove (almost) the reported bound.
                    if b > lo || b < sol.lower_bound * (1.0 - 1e-6) - 1e-9 {
                        fail(format!(
                            "dual proves {b}, reported bound {}, reference {reference}",
                            sol.lower_bound
                        ));
                    }
                }
                if status == Status::Optimal {
                    tally.optimal += 1;
                    let gap = sol.value - sol.lower_bound;
                    let allowed = rel_tol * sol.lower_bound.max(0.0) + solver.settings().abs_tol;
                    if gap > allowed * (1.0 + 1e-9) {
                        fail(format!("gap {gap} above tolerance {allowed}"));
                    }
                } else if matches!(status, Status::IterationLimit | Status::NumericalTrouble) {
                    tally.uncertified += 1;
                    eprintln!(
                        "{file} {name}: {status:?} at rel {rel_tol:e}, bracket [{}, {}] around {reference} (gap {:.1e})",
                        sol.lower_bound,
                        sol.value,
                        sol.relative_gap()
                    );
                } else {
                    fail(format!("status {status:?}, reference optimal"));
                }
            }
            (Some("infeasible"), Status::Infeasible) => {
                tally.infeasible += 1;
                let cert = sol
                    .certificate()
                    .expect("infeasible solves carry a certificate");
                if let Err(e) = check_certificate(p, cert, CHECK_REL) {
                    fail(e);
                }
                if cert.v != sol.dual {
                    fail("dual differs from the certificate's v".into());
                }
            }
            (Some("infeasible"), Status::PracticallyInfeasible) => {
                tally.practically_infeasible += 1;
                let wscale = fop_workspace::check::norm(&p.wrench).max(1e-300);
                if sol.lower_bound.is_nan() || sol.lower_bound <= 1e8 * wscale {
                    fail(format!(
                        "practically infeasible with bound only {}",
                        sol.lower_bound
                    ));
                }
            }
            (r, status) => fail(format!("status {status:?}, reference {r:?}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{file} at rel {rel_tol:e}: {} of {} disagree:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    let uncertified_allowed = 0;
    assert!(
        tally.uncertified <= uncertified_allowed,
        "{file} at rel {rel_tol:e}: {} uncertified solves ({tally:?})",
        tally.uncertified
    );
    eprintln!("{file} at rel {rel_tol:e}: {tally:?}");
    tally
}

#[test]
fn grasp_point_rel_1e_2() {
    let t = run("grasp-point.jsonl", 1e-2);
    assert!(t.optimal > 0 && t.infeasible > 0, "{t:?}");
}

#[test]
fn grasp_point_rel_1e_6() {
    run("grasp-point.jsonl", 1e-6);
}

#[test]
fn grasp_point_rel_1e_8() {
    run("grasp-point.jsonl", 1e-8);
}

#[test]
fn many_contacts_rel_1e_2() {
    let t = run("many-contacts.jsonl", 1e-2);
    assert!(t.optimal > 0, "{t:?}");
}

#[test]
fn many_contacts_rel_1e_6() {
    run("many-contacts.jsonl", 1e-6);
}

#[test]
fn many_contacts_rel_1e_8() {
    run("many-contacts.jsonl", 1e-8);
}

#[test]
fn grasp_soft_rel_1e_2() {
    let t = run("grasp-soft.jsonl", 1e-2);
    assert!(t.optimal > 0 && t.infeasible > 0, "{t:?}");
}

#[test]
fn grasp_soft_rel_1e_6() {
    run("grasp-soft.jsonl", 1e-6);
}

#[test]
fn grasp_soft_rel_1e_8() {
    run("grasp-soft.jsonl", 1e-8);
}

#[test]
fn objectives_bounds_rel_1e_2() {
    let t = run("objectives-bounds.jsonl", 1e-2);
    assert!(t.optimal > 0 && t.infeasible > 0, "{t:?}");
}

#[test]
fn objectives_bounds_rel_1e_6() {
    run("objectives-bounds.jsonl", 1e-6);
}

#[test]
fn objectives_bounds_rel_1e_8() {
    run("objectives-bounds.jsonl", 1e-8);
}

#[test]
fn grasp_point_rel_1e_3() {
    run("grasp-point.jsonl", 1e-3);
}

#[test]
fn many_contacts_rel_1e_3() {
    run("many-contacts.jsonl", 1e-3);
}

#[test]
fn grasp_soft_rel_1e_3() {
    run("grasp-soft.jsonl", 1e-3);
}

#[test]
fn objectives_bounds_rel_1e_3() {
    run("objectives-bounds.jsonl", 1e-3);
}
