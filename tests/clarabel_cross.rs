//! Randomized cross-check against clarabel: seeded random grasps, M from 2 to 200, every
//! contact model (point, soft, mixed), every objective, with and without normal-force bounds.
//! Both solvers must agree on the status and, when optimal, on the value.

use fop::{Contact, Objective, Problem, Settings, Solver, Status};
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Copy, Debug)]
enum Model {
    Point,
    Soft,
    Mixed,
}

/// Random unit vector.
fn unit(rng: &mut ChaCha8Rng) -> [f64; 3] {
    loop {
        let v: [f64; 3] = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ];
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if (0.1..=1.0).contains(&n) {
            return [v[0] / n, v[1] / n, v[2] / n];
        }
    }
}

/// M contacts on a sphere of radius 5 cm with normals pointing roughly to the centre, a
/// random wrench of gravity scale (some grasps cannot resist it), optional normal bounds.
fn random_problem(
    rng: &mut ChaCha8Rng,
    m: usize,
    model: Model,
    obj: Objective,
    bounds: bool,
) -> Problem {
    let mut contacts = Vec::with_capacity(m);
    for i in 0..m {
        let d = unit(rng);
        let tilt = unit(rng);
        let normal = [
            -d[0] + 0.3 * tilt[0],
            -d[1] + 0.3 * tilt[1],
            -d[2] + 0.3 * tilt[2],
        ];
        let position = [0.05 * d[0], 0.05 * d[1], 0.05 * d[2]];
        let mu = rng.random_range(0.2..1.0);
        let soft = match model {
            Model::Point => false,
            Model::Soft => true,
            Model::Mixed => i % 2 == 0,
        };
        let mut c = if soft {
            Contact::soft(position, normal, mu, rng.random_range(0.002..0.02))
        } else {
            Contact::point(position, normal, mu)
        };
        if bounds {
            if rng.random_bool(0.5) {
                c.max_normal = Some(rng.random_range(5.0..60.0));
            }
            if rng.random_bool(0.3) {
                c.min_normal = Some(rng.random_range(0.0..1.0));
            }
        }
        contacts.push(c);
    }
    let f = unit(rng);
    let t = unit(rng);
    let fs = rng.random_range(1.0..20.0);
    let ts = fs * rng.random_range(0.0..0.05);
    Problem {
        contacts,
        wrench: [
            fs * f[0],
            fs * f[1],
            fs * f[2],
            ts * t[0],
            ts * t[1],
            ts * t[2],
        ],
        objective: obj,
    }
}

fn cross_check(model: Model, obj: Objective, bounds: bool, sizes: &[usize], seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut agreed = [0usize; 2];
    let mut failures = Vec::new();
    for &m in sizes {
        for rep in 0..4 {
            let p = random_problem(&mut rng, m, model, obj, bounds);
            let mut fop = Solver::new(&p, Settings::with_rel_tol(1e-7)).expect("valid problem");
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
                (s, ClarabelAnswer::Failed(c)) => {
                    eprintln!("{tag}: clarabel failed ({c:?}); fop {s:?}");
                }
                (s, c) => failures.push(format!("{tag}: fop {s:?}, clarabel {c:?}")),
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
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
