//! The problem-per-lane engine against the one-problem path, on every line of every corpus
//! at 1e-3, 1e-6 and 1e-8: the same status; optimal answers bracket the reference within the
//! requested gap with forces that hold the object and a dual vector that proves the bound;
//! infeasible answers carry a certificate the independent check accepts. And an answer does
//! not depend on the problems beside it: a problem solved alone in the lanes, or among others
//! in any lane, gives the same bits.

use fop::batch::BatchSolver;
use fop::{Problem, Settings, SetupError, Solution, Status};
use fop_workspace::check::{check_certificate, check_forces, dual_bound, verify_solution};
use fop_workspace::{corpus, stress};

/// Relative slack for comparing with a reference computed at 1e-10 by another solver.
const REF_SLACK: f64 = 1e-7;

const CORPORA: [&str; 6] = [
    "grasp-point.jsonl",
    "grasp-soft.jsonl",
    "objectives-bounds.jsonl",
    "many-contacts.jsonl",
    "closure.jsonl",
    "wrench-box.jsonl",
];

fn solve_all(
    problems: &[Problem],
    settings: Settings,
    lanes: bool,
) -> Vec<Result<Solution, SetupError>> {
    BatchSolver::new(settings, Some(1))
        .expect("valid settings")
        .lanes(lanes)
        .solve(problems)
}

/// Every failure of the lanes on `file` at `rel_tol`, as messages.
fn corpus_failures(file: &str, rel_tol: f64) -> Vec<String> {
    let cases = corpus::load(file);
    let problems: Vec<Problem> = cases.iter().map(|c| c.problem.clone()).collect();
    let settings = Settings::with_rel_tol(rel_tol);
    let lanes = solve_all(&problems, settings, true);
    let single = solve_all(&problems, settings, false);
    let mut failures = Vec::new();
    for ((case, a), b) in cases.iter().zip(&lanes).zip(&single) {
        let name = &case.name;
        let p = &case.problem;
        let (a, b) = match (a, b) {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), Err(f)) if e == f => continue,
            (a, b) => {
                failures.push(format!(
                    "{name}: lanes {:?}, single {:?}",
                    a.as_ref().map(|s| s.status),
                    b.as_ref().map(|s| s.status)
                ));
                continue;
            }
        };
        if a.status != b.status {
            failures.push(format!(
                "{name}: lanes {:?} [{}, {}], single {:?} [{}, {}]",
                a.status, a.lower_bound, a.value, b.status, b.lower_bound, b.value
            ));
            continue;
        }
        match (case.status(), a.status) {
            (Some("optimal"), Status::Optimal) => {
                let reference = case.value().expect("optimal reference has a value");
                let lo = reference * (1.0 + REF_SLACK) + 1e-9;
                let hi = reference * (1.0 - REF_SLACK) - 1e-9;
                if a.lower_bound > lo || a.value < hi {
                    failures.push(format!(
                        "{name}: [{}, {}] does not bracket reference {reference}",
                        a.lower_bound, a.value
                    ));
                }
                if let Err(e) = verify_solution(p, a, rel_tol, settings.abs_tol) {
                    failures.push(format!("{name}: {e}"));
                }
                if let Err(e) = check_forces(p, a, 1e-6) {
                    failures.push(format!("{name}: {e}"));
                }
                if let Some(bound) = dual_bound(p, &a.dual)
                    && bound > lo
                {
                    failures.push(format!("{name}: dual proves {bound} above the reference"));
                }
            }
            (Some("infeasible"), Status::Infeasible) => {
                let cert = a
                    .certificate()
                    .expect("an infeasible answer has a certificate");
                if let Err(e) = check_certificate(p, cert, 1e-9) {
                    failures.push(format!("{name}: {e}"));
                }
            }
            (_, status) => {
                if let Err(e) = verify_solution(p, a, rel_tol, settings.abs_tol) {
                    failures.push(format!("{name}: {status:?}: {e}"));
                }
            }
        }
    }
    failures
}

#[test]
fn every_corpus_line_through_the_lanes_agrees_with_the_one_problem_path() {
    let mut failures = Vec::new();
    for file in CORPORA {
        for rel_tol in [1e-3, 1e-6, 1e-8] {
            for f in corpus_failures(file, rel_tol) {
                failures.push(format!("{file} at {rel_tol:e}: {f}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Bits of everything an answer reports.
fn bits(s: &Solution) -> Vec<u64> {
    let mut v = vec![s.status as u64, s.value.to_bits(), s.lower_bound.to_bits()];
    v.extend(s.dual.iter().map(|x| x.to_bits()));
    v.extend(s.forces().flatten().map(|x| x.to_bits()));
    v.push(s.steps.total() as u64);
    v
}

#[test]
fn an_answer_does_not_depend_on_the_problems_beside_it() {
    let problems: Vec<Problem> = (0..203).map(|i| stress::problem(3, i)).collect();
    let settings = Settings::with_rel_tol(1e-6);
    let together = solve_all(&problems, settings, true);
    // Each problem alone, and the batch shifted by one (every problem in another lane, beside
    // other problems), and on several threads.
    let shifted: Vec<Problem> = problems[1..]
        .iter()
        .chain(&problems[..1])
        .cloned()
        .collect();
    let shifted = solve_all(&shifted, settings, true);
    let threaded = BatchSolver::new(settings, Some(3))
        .unwrap()
        .solve(&problems);
    for (i, p) in problems.iter().enumerate().step_by(7) {
        let alone = solve_all(std::slice::from_ref(p), settings, true);
        let a = together[i].as_ref().unwrap();
        assert_eq!(
            bits(a),
            bits(alone[0].as_ref().unwrap()),
            "problem {i} alone"
        );
    }
    for (i, a) in together.iter().enumerate() {
        let a = a.as_ref().unwrap();
        let b = shifted[(i + problems.len() - 1) % problems.len()]
            .as_ref()
            .unwrap();
        assert_eq!(bits(a), bits(b), "problem {i} shifted");
        assert_eq!(
            bits(a),
            bits(threaded[i].as_ref().unwrap()),
            "problem {i} threaded"
        );
    }
}
