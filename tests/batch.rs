//! The batch solver gives, problem by problem and in input order, exactly what a fresh
//! solver gives for each problem alone (setup errors included), whatever the thread count.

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
        let batch = BatchSolver::new(settings, threads).expect("valid settings");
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
