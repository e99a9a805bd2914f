//! Grasp scenes (object + pose + hand + hand pose + gravity) and the seeded random scene
//! generator modelled on the paper's 10⁴-FOP experiment (§VIII: bars, rods, boxes and
//! barbells of varied size, weight and centre of gravity, held by a four-fingered hand with
//! a palm, M = 5 point contacts, μ = 0.5).

use fop::{Contact, Objective, Problem};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::format::ProblemFile;
use crate::grasp::{EARTH_GRAVITY, grasp, gravity_wrench};
use crate::hand::{FINGER_SPREAD, Hand};
use crate::object::{Object, Shape};
use crate::pose::{Pose, place_contacts};

/// An object held by a hand: everything needed to state one FOP.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// A label, used as the problem name.
    pub name: String,
    /// The object.
    pub object: Object,
    /// The object's pose in the world.
    pub object_pose: Pose,
    /// The hand.
    pub hand: Hand,
    /// The hand's pose in the object frame (so the grasp moves with the object).
    pub hand_pose: Pose,
    /// Gravity (world frame, m/s²).
    pub gravity: [f64; 3],
}

impl Scene {
    /// The contacts in the world frame.
    pub fn contacts(&self) -> Vec<Contact> {
        place_contacts(
            &grasp(&self.object, &self.hand, &self.hand_pose),
            &self.object_pose,
        )
    }

    /// The gravity wrench on the object in the world frame.
    pub fn wrench(&self) -> [f64; 6] {
        gravity_wrench(&self.object, &self.object_pose, self.gravity)
    }

    /// The FOP of holding the object against gravity.
    pub fn problem(&self, objective: Objective) -> Problem {
        Problem {
            contacts: self.contacts(),
            wrench: self.wrench(),
            objective,
        }
    }

    /// The scene as a problem document (objective `max_force`, written out).
    pub fn to_file(&self) -> ProblemFile {
        ProblemFile::from_problem(Some(self.name.clone()), &self.problem(Objective::MaxForce))
    }
}

/// The object kinds of the paper's experiment.
const KINDS: [&str; 4] = ["bar", "rod", "box", "barbell"];

/// A deterministic stream of random grasp scenes: the same seed gives the same scenes on
/// every machine (ChaCha8). Every scene has all five contacts of
/// [`Hand::four_finger_palm`] on the object.
pub struct SceneGenerator {
    rng: ChaCha8Rng,
    seed: u64,
    index: u64,
    hand: Hand,
}

impl SceneGenerator {
    /// A generator for `seed` using the paper's hand ([`Hand::four_finger_palm`], μ = 0.5).
    pub fn new(seed: u64) -> Self {
        Self::with_hand(seed, Hand::four_finger_palm())
    }

    /// A generator for `seed` with another hand (its fingers must be spread along x within
    /// ±[`FINGER_SPREAD`], as the presets are).
    pub fn with_hand(seed: u64, hand: Hand) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            seed,
            index: 0,
            hand,
        }
    }

    /// The next scene.
    pub fn next_scene(&mut self) -> Scene {
        let rng = &mut self.rng;
        let kind = KINDS[rng.random_range(0..KINDS.len())];
        let mass = rng.random_range(0.1..2.0);
        let object = match kind {
            "bar" => Object::bar(
                rng.random_range(0.2..0.5),
                rng.random_range(0.02..0.05),
                mass,
            ),
            "rod" => Object::rod(
                rng.random_range(0.01..0.03),
                rng.random_range(0.2..0.5),
                mass,
            ),
            "box" => Object::box_(
                [
                    rng.random_range(0.08..0.2),
                    rng.random_range(0.04..0.12),
                    rng.random_range(0.04..0.12),
                ],
                mass,
            ),
            _ => Object::barbell(
                rng.random_range(0.01..0.02),
                rng.random_range(0.3..0.6),
                rng.random_range(0.04..0.08),
                rng.random_range(0.02..0.05),
                mass,
            ),
        };
        // Centre of gravity: anywhere in the middle 60% of the bounding box, so a barbell
        // with uneven weights or a box with its load to one side.
        let h = object.half_extents();
        let com = [
            rng.random_range(-0.3..0.3) * h[0],
            rng.random_range(-0.3..0.3) * h[1],
            rng.random_range(-0.3..0.3) * h[2],
        ];
        let object = object.with_com(com);
        let hand_pose = loop {
            let pose = random_hand_pose(rng, &object);
            if grasp(&object, &self.hand, &pose).len() == self.hand.fingers.len() {
                break pose;
            }
        };
        let object_pose = Pose::from_quaternion(
            [
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            ],
            random_unit_quaternion(rng),
        );
        let scene = Scene {
            name: format!("gen-{}-{}-{kind}", self.seed, self.index),
            object,
            object_pose,
            hand: self.hand.clone(),
            hand_pose,
            gravity: EARTH_GRAVITY,
        };
        self.index += 1;
        scene
    }
}

impl Iterator for SceneGenerator {
    type Item = Scene;

    fn next(&mut self) -> Option<Scene> {
        Some(self.next_scene())
    }
}

/// `count` scenes from `seed`.
pub fn random_scenes(seed: u64, count: usize) -> Vec<Scene> {
    SceneGenerator::new(seed).take(count).collect()
}

/// A hand pose around the object's long (x) axis: hand x along the object's x, the approach
/// direction perpendicular to it (any angle for round cross-sections, a face direction for
/// boxes), the grasp centre somewhere along the graspable length and up to 90% of the
/// cross-section's half-width off the axis, the orientation jittered by up to ±0.6 rad
/// about each axis. The spread is what makes some grasps fail: it was chosen so that about
/// 10% of the scenes are infeasible, as in the paper (seed 1, 10⁴ scenes: 10.0%). The
/// caller rejects poses where a finger misses.
fn random_hand_pose(rng: &mut ChaCha8Rng, object: &Object) -> Pose {
    use std::f64::consts::{FRAC_PI_2, TAU};
    let h = object.half_extents();
    let (roll, reach) = match object.shape {
        Shape::Box { .. } => (
            rng.random_range(0..4) as f64 * FRAC_PI_2,
            h[0] - FINGER_SPREAD,
        ),
        Shape::Barbell {
            half_length,
            disc_half_thickness,
            ..
        } => (
            rng.random_range(0.0..TAU),
            half_length - 2.0 * disc_half_thickness - FINGER_SPREAD - 0.005,
        ),
        _ => (rng.random_range(0.0..TAU), h[0] - FINGER_SPREAD),
    };
    let along = rng.random_range(-1.0..1.0) * reach.max(0.0);
    let cross = h[1].min(h[2]) * 0.9;
    let jitter = 0.6;
    let base = Pose::new([0.0; 3], [roll, 0.0, 0.0]);
    let tilt = Pose::new(
        [0.0; 3],
        [
            rng.random_range(-jitter..jitter),
            rng.random_range(-jitter..jitter),
            rng.random_range(-jitter..jitter),
        ],
    );
    let offset = Pose::from_position([
        along,
        rng.random_range(-cross..cross),
        rng.random_range(-cross..cross),
    ]);
    offset.compose(&base).compose(&tilt)
}

/// A uniformly distributed rotation: a uniform point of the unit 3-sphere by rejection
/// from the 4-cube.
fn random_unit_quaternion(rng: &mut ChaCha8Rng) -> [f64; 4] {
    loop {
        let q: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n2: f64 = q.iter().map(|x| x * x).sum();
        if n2 > 1e-4 && n2 <= 1.0 {
            let n = n2.sqrt();
            return q.map(|x| x / n);
        }
    }
}
