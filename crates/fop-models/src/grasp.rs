//! From an object, a hand and a pose to FOP data: contacts and the external wrench.
//!
//! [`grasp`] works in the object frame (the hand pose is given relative to the object, so
//! a grasp stays fixed while the object moves); [`crate::pose::place_contacts`] maps the
//! contacts into the world. [`gravity_wrench`] and [`object_wrench`] give the external
//! wrench in the world frame for an object pose, torque about the world origin, as the
//! problem format expects.

use fop::Contact;
use nalgebra::{Matrix3, Vector3};

use crate::hand::Hand;
use crate::object::Object;
use crate::pose::Pose;

/// Standard gravity pointing down the world z axis (m/s²).
pub const EARTH_GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// The contacts of every finger of `hand` that touches `object`, with the hand at `pose`
/// in the object frame, in finger order; fingers whose line misses the object are left out.
/// Positions lie on the surface, normals are unit and point into the object, and each
/// tangent is the hand's x axis projected onto the contact plane (the y axis where x is
/// nearly normal). All in the object frame.
pub fn grasp(object: &Object, hand: &Hand, pose: &Pose) -> Vec<Contact> {
    let mut out = Vec::with_capacity(hand.fingers.len());
    grasp_into(object, hand, pose, &mut out);
    out
}

/// [`grasp`] into a caller-owned vector (cleared first); allocates nothing once `out` has
/// room for every finger. Returns the number of contacts.
pub fn grasp_into(object: &Object, hand: &Hand, pose: &Pose, out: &mut Vec<Contact>) -> usize {
    out.clear();
    for i in 0..hand.fingers.len() {
        if let Some(c) = finger_contact(object, hand, i, pose) {
            out.push(c);
        }
    }
    out.len()
}

/// The contact of finger `index` of `hand` at `pose` (object frame), or `None` if the
/// finger's line misses the object.
pub fn finger_contact(object: &Object, hand: &Hand, index: usize, pose: &Pose) -> Option<Contact> {
    let finger = hand.fingers.get(index)?;
    let origin = pose.transform_point(finger.origin);
    let direction = pose.transform_vector(finger.direction);
    let hit = object.entry(origin, direction)?;
    // `0.0 - x` rather than `-x`: no negative zeros in written files.
    let n = Vector3::from(hit.outward_normal.map(|x| 0.0 - x));
    let tangent = [pose.axis(0), pose.axis(1)].into_iter().find_map(|a| {
        let a = Vector3::from(a);
        let t = a - n * n.dot(&a);
        (t.norm() > 0.1).then(|| t.normalize())
    })?;
    Some(Contact {
        position: hit.point,
        normal: n.into(),
        tangent: Some(tangent.into()),
        mu: hand.mu,
        torsion: hand.torsion,
        max_normal: hand.max_normal,
        min_normal: None,
    })
}

/// The gravity wrench on `object` at `pose` (world frame): force m·g, torque c × m·g about
/// the world origin with c the world position of the centre of mass. `g` is the gravity
/// vector, e.g. [`EARTH_GRAVITY`].
pub fn gravity_wrench(object: &Object, pose: &Pose, g: [f64; 3]) -> [f64; 6] {
    object_wrench(object, pose, g, &Motion::default())
}

/// Rigid-body motion of an object (world frame, at the centre of mass) for inertial loads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Linear acceleration of the centre of mass (m/s²).
    pub linear_acceleration: [f64; 3],
    /// Angular velocity (rad/s).
    pub angular_velocity: [f64; 3],
    /// Angular acceleration (rad/s²).
    pub angular_acceleration: [f64; 3],
}

/// The external wrench the contacts must balance when `object` at `pose` moves with
/// `motion` under gravity `g` (d'Alembert): force m(g − a), torque about the world origin
/// c × m(g − a) − (I α + ω × I ω), with I the (approximate, see
/// [`Object::inertia_diagonal`]) inertia about the centre of mass rotated into the world.
pub fn object_wrench(object: &Object, pose: &Pose, g: [f64; 3], motion: &Motion) -> [f64; 6] {
    let c = Vector3::from(pose.transform_point(object.com));
    let f = (Vector3::from(g) - Vector3::from(motion.linear_acceleration)) * object.mass;
    let r = pose.iso.rotation.to_rotation_matrix();
    let inertia = r.matrix()
        * Matrix3::from_diagonal(&Vector3::from(object.inertia_diagonal()))
        * r.matrix().transpose();
    let w = Vector3::from(motion.angular_velocity);
    let alpha = Vector3::from(motion.angular_acceleration);
    let tau = c.cross(&f) - (inertia * alpha + w.cross(&(inertia * w)));
    [f.x, f.y, f.z, tau.x, tau.y, tau.z]
}
