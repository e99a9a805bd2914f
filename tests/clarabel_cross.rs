//! Randomized cross-check against clarabel: seeded random grasps, M from 2 to 200, every
//! contact model (point, soft, mixed), every objective, with and without normal-force bounds.
//! Both solvers must agree on the status and, when optimal, on the value.

use fop::{Objective, Settings, Solver, Status};
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};
use fop_workspace::random_grasp::{Model, random_problem};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn cross_check(model: Model, obj: Objective, bounds: bool, sizes: &[usize], seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut agreed = [0usize; 2];
    let mut failures = Vec::new();
    let mut uncertified = 0usize;
    for &m in sizes {
        for rep in 0..4 {
            let p = random_problem(&mut rng, m, model, obj, bounds);
            let mut fop = Solver::new(&p, Settings::with_rel_tol(1e-6)).expect("valid problem");
            let ours = fop.solve().clone();
            let theirs = ClarabelFop::new(&p, settings(1e-9)).solve();
            let tag = format!("{model:?} {obj} bounds={bounds} M={m} rep={rep}");
            match (ours.status, theirs) {
                (Status::Optimal, ClarabelAnswer::Optimal(v)) => {
                    let tol = 1e-6 * v.abs().max(1e-6);
                    if ours.lower_bound > v + tol || ours.value < v - tol {
                        failures.push(format!(
                            "{tag}: fop [{}, {}], clarabel {v}",
                            ours.lower_bound, ours.value
                        ));
                    }
                    agreed[0] += 1;
                }
                (Status::Infeasible, ClarabelAnswer::Infeasible) => agreed[1] += 1,
                (Status::PracticallyInfeasible, ClarabelAnswer::Infeasible) => agreed[1] += 1,
                (Status::IterationLimit | Status::NumericalTrouble, ClarabelAnswer::Optimal(v))
                    if ours.lower_bound <= v * (1.0 + 1e-6) && v <= ours.value * (1.0 + 1e-6) =>
                {
                    // Uncertified to 1e-6 but still a valid bracket: reported, and limited.
                    uncertified += 1;
                    eprintln!(
                        "{tag}: fop {:?} brackets clarabel {v} with [{}, {}]",
                        ours.status, ours.lower_bound, ours.value
                    );
                }
                (s, ClarabelAnswer::Failed(c)) => {
                    eprintln!("{tag}: clarabel failed ({c:?}); fop {s:?}");
                }
                (s, c) => failures.push(format!("{tag}: fop {s:?}, clarabel {c:?}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        uncertified * 10 <= sizes.len() * 4,
        "{model:?} {obj} bounds={bounds}: {uncertified} uncertified solves"
    );
    assert!(
        agreed[0] > 0,
        "{model:?} {obj} bounds={bounds}: no optimal problem generated"
    );
    eprintln!(
        "{model:?} {obj} bounds={bounds}: {} optimal, {} infeasible agree",
        agreed[0], agreed[1]
    );
}

const SIZES_POINT: [usize; 8] = [2, 3, 5, 10, 20, 50, 100, 200];
const SIZES_OTHER: [usize; 7] = [2, 3, 5, 10, 20, 50, 100];

#[test]
fn point_max_force_m2_to_200() {
    cross_check(Model::Point, Objective::MaxForce, false, &SIZES_POINT, 1);
}

#[test]
fn every_model_objective_and_bounds() {
    let mut seed = 100;
    for model in [Model::Point, Model::Soft, Model::Mixed] {
        for obj in Objective::ALL {
            for bounds in [false, true] {
                seed += 1;
                cross_check(model, obj, bounds, &SIZES_OTHER, seed);
            }
        }
    }
}
