//! Grasp models and problem files for fop.
//!
//! - [`object`], [`hand`], [`pose`], [`grasp`](mod@grasp): build FOPs the way users think of them —
//!   an object with mass and centre of mass, a hand placed by a pose, and the contacts
//!   (points, inward normals, frames) and gravity wrench that result:
//!   ```
//!   use fop_models::{Hand, Object, Pose, grasp, gravity_wrench, EARTH_GRAVITY};
//!   let rod = Object::rod(0.02, 0.3, 0.5);
//!   let hand = Hand::four_finger_palm();
//!   // The hand 5 cm along the rod, approaching from a tilted direction; the rod lying
//!   // level in the world.
//!   let hand_pose = Pose::new([0.05, 0.0, 0.0], [0.3, 0.0, 0.0]);
//!   let contacts = grasp(&rod, &hand, &hand_pose);
//!   assert_eq!(contacts.len(), 5);
//!   let wrench = gravity_wrench(&rod, &Pose::identity(), EARTH_GRAVITY);
//!   let problem = fop::Problem { contacts, wrench, objective: fop::Objective::MaxForce };
//!   let mut solver = fop::Solver::new(&problem, fop::Settings::default()).unwrap();
//!   assert_eq!(solver.solve().status, fop::Status::Optimal);
//!   ```
//! - [`scene`]: scenes and the seeded random scene generator (the paper's 10⁴-FOP set).
//! - [`format`](mod@format): serde types and validation for `docs/problem-format.md`.
//! - [`result`]: the result line `fop solve` prints for a solved problem.

#![warn(missing_docs)]

pub mod format;
pub mod grasp;
pub mod hand;
mod json;
pub mod object;
pub mod pose;
pub mod result;
pub mod scene;
mod typed;

pub use grasp::{
    EARTH_GRAVITY, Motion, finger_contact, grasp, grasp_into, gravity_wrench, object_wrench,
};
pub use hand::{Finger, Hand};
pub use object::{Hit, Object, Shape};
pub use pose::{Pose, place_contacts};
pub use scene::{Scene, SceneGenerator, random_scenes};
