//! Rigid poses: a position and an orientation, the way a user places a hand or an object.
//!
//! A [`Pose`] maps its local frame into the parent frame: `p_parent = R p_local + t`. It is
//! a thin, `Copy` wrapper around nalgebra's `Isometry3<f64>` with constructors that take
//! plain arrays, so callers (the daemon, the contact-search hill climber) need not build
//! nalgebra types themselves. The orientation is stored as a unit quaternion; the rotation
//! vector (axis × angle, radians) is the convenient 3-number parametrisation for search.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A rigid transform from a local frame to its parent frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// The underlying isometry (rotation, then translation).
    pub iso: Isometry3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity: local frame = parent frame.
    pub fn identity() -> Self {
        Self {
            iso: Isometry3::identity(),
        }
    }

    /// A pose from a position and a rotation vector (axis × angle in radians; zero = no
    /// rotation). Every pair of finite arrays is a valid pose, which is what a hill climber
    /// over the six numbers needs.
    pub fn new(position: [f64; 3], rotation_vector: [f64; 3]) -> Self {
        Self {
            iso: Isometry3::from_parts(
                Translation3::new(position[0], position[1], position[2]),
                UnitQuaternion::from_scaled_axis(Vector3::from(rotation_vector)),
            ),
        }
    }

    /// A pure translation.
    pub fn from_position(position: [f64; 3]) -> Self {
        Self::new(position, [0.0; 3])
    }

    /// A pose from a position and a unit quaternion `[w, x, y, z]` (normalised here).
    pub fn from_quaternion(position: [f64; 3], wxyz: [f64; 4]) -> Self {
        let q = nalgebra::Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
        Self {
            iso: Isometry3::from_parts(
                Translation3::new(position[0], position[1], position[2]),
                UnitQuaternion::from_quaternion(q),
            ),
        }
    }

    /// A pose at `position` whose local z axis points along `z_axis` and whose local x axis
    /// is `x_axis` made orthogonal to z (Gram–Schmidt); local y = z × x. Neither may be zero
    /// and they must not be parallel.
    pub fn from_axes(position: [f64; 3], x_axis: [f64; 3], z_axis: [f64; 3]) -> Self {
        let z = Vector3::from(z_axis).normalize();
        let x = (Vector3::from(x_axis) - z * z.dot(&Vector3::from(x_axis))).normalize();
        let y = z.cross(&x);
        let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
        let rot = nalgebra::Rotation3::from_matrix_unchecked(m);
        Self {
            iso: Isometry3::from_parts(
                Translation3::new(position[0], position[1], position[2]),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
        }
    }

    /// The position (origin of the local frame in the parent frame).
    pub fn position(&self) -> [f64; 3] {
        self.iso.translation.vector.into()
    }

    /// The orientation as a rotation vector (axis × angle, angle in [0, π]).
    pub fn rotation_vector(&self) -> [f64; 3] {
        self.iso.rotation.scaled_axis().into()
    }

    /// The orientation as a unit quaternion `[w, x, y, z]`.
    pub fn quaternion(&self) -> [f64; 4] {
        let q = self.iso.rotation.quaternion();
        [q.w, q.i, q.j, q.k]
    }

    /// The local axis `k` (0 = x, 1 = y, 2 = z) expressed in the parent frame.
    pub fn axis(&self, k: usize) -> [f64; 3] {
        let mut e = Vector3::zeros();
        e[k] = 1.0;
        (self.iso.rotation * e).into()
    }

    /// `self ∘ other`: first `other`, then `self` (other's parent is self's local frame).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            iso: self.iso * other.iso,
        }
    }

    /// The inverse transform (parent frame into local frame).
    pub fn inverse(&self) -> Pose {
        Pose {
            iso: self.iso.inverse(),
        }
    }

    /// Maps a point from the local frame into the parent frame.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        (self.iso * nalgebra::Point3::from(p)).coords.into()
    }

    /// Rotates a direction from the local frame into the parent frame (no translation).
    pub fn transform_vector(&self, v: [f64; 3]) -> [f64; 3] {
        (self.iso.rotation * Vector3::from(v)).into()
    }

    /// Maps a contact (position, normal, tangent) into the parent frame; the friction and
    /// bound fields are unchanged.
    pub fn transform_contact(&self, c: &fop::Contact) -> fop::Contact {
        fop::Contact {
            position: self.transform_point(c.position),
            normal: self.transform_vector(c.normal),
            tangent: c.tangent.map(|t| self.transform_vector(t)),
            ..c.clone()
        }
    }
}

/// Maps every contact of `contacts` through `pose` (e.g. from the object frame to the world).
pub fn place_contacts(contacts: &[fop::Contact], pose: &Pose) -> Vec<fop::Contact> {
    contacts.iter().map(|c| pose.transform_contact(c)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_round_trips_and_rotates() {
        let p = Pose::new([1.0, 2.0, 3.0], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let x = p.transform_vector([1.0, 0.0, 0.0]);
        assert!((x[0]).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12);
        let q = p.transform_point([1.0, 0.0, 0.0]);
        assert!((q[0] - 1.0).abs() < 1e-12 && (q[1] - 3.0).abs() < 1e-12);
        let r = p.rotation_vector();
        assert!((r[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let back = p.inverse().compose(&p);
        assert!((back.position()[0]).abs() < 1e-12);
    }

    #[test]
    fn from_axes_keeps_the_given_z() {
        let p = Pose::from_axes([0.0; 3], [1.0, 1.0, 0.0], [0.0, 0.0, 2.0]);
        let z = p.axis(2);
        assert!((z[2] - 1.0).abs() < 1e-12);
        let x = p.axis(0);
        assert!((x[0] - x[1]).abs() < 1e-12);
    }
}
