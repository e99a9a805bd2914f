//! The batch solver answers problem by problem and in input order: with the lanes off,
//! exactly what a fresh solver gives for each problem alone (setup errors included); with the
//! lanes on (the default), the same status with a certified bracket that holds the fresh
//! solver's value, and the same bits whatever the thread count.

use fop::batch::BatchSolver;
use fop::{Problem, Settings, Solver};
use fop_workspace::stress;

fn sample() -> Vec<Problem> {
    let mut ps: Vec<Problem> = (0..1500).map(|i| stress::problem(5, i)).collect();
    // Bad input in the middle: an error naming the field, in its place.
    ps[7].contacts[0].mu = -1.0;
    ps[300].wrench[2] = f64::NAN;
    ps[301].contacts.clear();
    ps
}

#[test]
fn batch_answers_equal_single_solves_in_input_order() {
    let problems = sample();
    let settings = Settings::with_rel_tol(1e-6);
    for threads in [None, Some(1), Some(2), Some(3)] {
        let batch = BatchSolver::new(settings, threads)
            .expect("valid settings")
            .lanes(false);
        let answers = batch.solve(&problems);
        assert_eq!(answers.len(), problems.len());
        for (i, (p, a)) in problems.iter().zip(&answers).enumerate() {
            match (Solver::new(p, settings), a) {
                (Ok(mut s), Ok(b)) => {
                    let single = s.solve_cold();
                    assert_eq!(single.status, b.status, "problem {i}");
                    assert_eq!(single.value.to_bits(), b.value.to_bits(), "problem {i}");
                    assert_eq!(
                        single.lower_bound.to_bits(),
                        b.lower_bound.to_bits(),
                        "problem {i}"
                    );
                    assert_eq!(single.steps, b.steps, "problem {i}");
                    assert!(single.forces().eq(b.forces()), "problem {i}");
                }
                (Err(e), Err(f)) => assert_eq!(&e, f, "problem {i}"),
                (single, batch) => panic!("problem {i}: single {single:?}, batch {batch:?}"),
            }
        }
    }
}

#[test]
fn zero_threads_is_rejected_with_the_field_named() {
    let e = BatchSolver::new(Settings::default(), Some(0))
        .err()
        .expect("an error");
    assert!(e.to_string().contains("threads"), "{e}");
}

#[test]
fn lanes_agree_with_single_solves_and_do_not_depend_on_threads() {
    let problems = sample();
    let settings = Settings::with_rel_tol(1e-6);
    let first = BatchSolver::new(settings, Some(1))
        .expect("valid settings")
        .solve(&problems);
    for threads in [None, Some(2), Some(3)] {
        let answers = BatchSolver::new(settings, threads)
            .expect("valid settings")
            .solve(&problems);
        for (i, (a, b)) in first.iter().zip(&answers).enumerate() {
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a.value.to_bits(), b.value.to_bits(), "problem {i}");
                    assert_eq!(
                        a.lower_bound.to_bits(),
                        b.lower_bound.to_bits(),
                        "problem {i}"
                    );
                    assert!(a.forces().eq(b.forces()), "problem {i}");
                }
                (Err(e), Err(f)) => assert_eq!(e, f, "problem {i}"),
                (a, b) => panic!("problem {i}: {a:?} with one thread, {b:?} with {threads:?}"),
            }
        }
    }
    for (i, (p, a)) in problems.iter().zip(&first).enumerate() {
        match (Solver::new(p, settings), a) {
            (Ok(mut s), Ok(b)) => {
                let single = s.solve_cold();
                assert_eq!(single.status, b.status, "problem {i}");
                if single.status == fop::Status::Optimal {
                    let slack = 1e-12 * single.value.abs().max(1.0);
                    assert!(b.lower_bound <= single.value + slack, "problem {i}");
                    assert!(single.lower_bound <= b.value + slack, "problem {i}");
                }
            }
            (Err(e), Err(f)) => assert_eq!(&e, f, "problem {i}"),
            (single, batch) => panic!("problem {i}: single {single:?}, batch {batch:?}"),
        }
    }
}
