//! A seeded stream of varied random problems for robustness runs: grasp scenes of every
//! preset hand and random sphere grasps of 2–12 contacts, with point, soft and mixed
//! contacts, every objective and, in about 30% of the problems, normal-force bounds.
//!
//! Problem `index` of `seed` is the same on every machine and does not depend on the other
//! problems, so a run can be split across threads or repeated for one index.

use fop::{Objective, Problem};
use fop_models::{Hand, SceneGenerator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::random_grasp::{Model, random_problem};

/// The preset hands a scene may use.
const HANDS: [&str; 3] = ["four_finger_palm", "three_finger_palm", "parallel_jaw"];

/// A label for a problem of the stream: `stress-<seed>-<index>`.
pub fn name(seed: u64, index: u64) -> String {
    format!("stress-{seed}-{index}")
}

/// Problem `index` of the stream `seed`.
pub fn problem(seed: u64, index: u64) -> Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index);
    let objective = Objective::ALL[rng.random_range(0..Objective::ALL.len())];
    let bounds = rng.random_bool(0.3);
    let model = match rng.random_range(0..3) {
        0 => Model::Point,
        1 => Model::Soft,
        _ => Model::Mixed,
    };
    if rng.random_bool(0.5) {
        let m = rng.random_range(2..=12);
        return random_problem(&mut rng, m, model, objective, bounds);
    }
    let hand = Hand::from_name(HANDS[rng.random_range(0..HANDS.len())]).expect("a preset hand");
    let mu = rng.random_range(0.2..1.0);
    let scene = SceneGenerator::with_hand(rng.random(), hand.with_mu(mu)).next_scene();
    let mut p = scene.problem(objective);
    for (i, c) in p.contacts.iter_mut().enumerate() {
        let soft = match model {
            Model::Point => false,
            Model::Soft => true,
            Model::Mixed => i % 2 == 0,
        };
        if soft {
            c.torsion = Some(rng.random_range(0.002..0.02));
        }
        if bounds {
            if rng.random_bool(0.5) {
                c.max_normal = Some(rng.random_range(5.0..60.0));
            }
            if rng.random_bool(0.3) {
                c.min_normal = Some(rng.random_range(0.0..1.0));
            }
        }
    }
    p
}
