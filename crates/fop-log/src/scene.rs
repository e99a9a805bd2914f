//! The Foxglove scene of a session, with the protobuf schemas of the `foxglove` crate.
//!
//! Contact positions and forces are in the object frame (the frame of the registered grasp),
//! so each session has a frame `fopd/object-<session>`; `/fopd/tf` carries a
//! `foxglove.FrameTransform` world → object from the pose the controller sends with its
//! solve requests (identity while it sends none), and `/fopd/scene` a `foxglove.SceneUpdate`
//! in the object frame: the object (a translucent box of the registered `object_size`, or the
//! bounding box of the contacts), a sphere per contact and an arrow per contact force. The
//! arrows therefore move with the object.

use foxglove::Encode;
use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};

use crate::wire::WireContact;

/// Arrow length per newton of contact force, in metres.
pub const ARROW_M_PER_N: f64 = 0.01;

/// Smallest drawn extent of the contacts' bounding box (a planar grasp still gets a slab).
const MIN_BOX: f64 = 0.01;

/// The (name, encoding, data) of the schema and the message encoding of a foxglove type.
pub struct SchemaInfo {
    /// Schema name, e.g. `foxglove.SceneUpdate`.
    pub name: String,
    /// Schema encoding (`protobuf`).
    pub encoding: String,
    /// Schema data (a protobuf `FileDescriptorSet`).
    pub data: Vec<u8>,
    /// Message encoding (`protobuf`).
    pub message_encoding: String,
}

fn schema_of<T: Encode>() -> SchemaInfo {
    let s = T::get_schema().expect("foxglove messages have schemas");
    SchemaInfo {
        name: s.name,
        encoding: s.encoding,
        data: s.data.into_owned(),
        message_encoding: T::get_message_encoding(),
    }
}

/// Schema of `/fopd/scene`.
pub fn scene_schema() -> SchemaInfo {
    schema_of::<SceneUpdate>()
}

/// Schema of `/fopd/tf`.
pub fn transform_schema() -> SchemaInfo {
    schema_of::<FrameTransform>()
}

/// The frame of a session's object.
pub fn object_frame(session: u64) -> String {
    format!("fopd/object-{session}")
}

fn timestamp(t_ns: u64) -> Timestamp {
    let sec = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

fn v3(v: [f64; 3]) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn quat(q: [f64; 4]) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

/// Quaternion (x, y, z, w) turning the x axis onto the unit vector `d`.
pub fn quat_x_to(d: [f64; 3]) -> [f64; 4] {
    let w = 1.0 + d[0];
    if w < 1e-9 {
        return [0.0, 0.0, 1.0, 0.0];
    }
    let q = [0.0, -d[2], d[1], w];
    let n = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [0.0, q[1] / n, q[2] / n, q[3] / n]
}

/// `[x, y, z, qx, qy, qz, qw]` with the quaternion normalised (the daemon accepts only
/// finite poses with a non-zero quaternion).
pub fn normalised(pose: [f64; 7]) -> [f64; 7] {
    let n = (pose[3] * pose[3] + pose[4] * pose[4] + pose[5] * pose[5] + pose[6] * pose[6]).sqrt();
    if !(n.is_finite() && n > 0.0) {
        return crate::wire::IDENTITY_POSE;
    }
    [
        pose[0],
        pose[1],
        pose[2],
        pose[3] / n,
        pose[4] / n,
        pose[5] / n,
        pose[6] / n,
    ]
}

/// The transform world → object of `session` at `t_ns`, encoded.
pub fn transform(session: u64, t_ns: u64, pose: [f64; 7]) -> Vec<u8> {
    let p = normalised(pose);
    let msg = FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: "world".to_string(),
        child_frame_id: object_frame(session),
        translation: Some(v3([p[0], p[1], p[2]])),
        rotation: Some(quat([p[3], p[4], p[5], p[6]])),
    };
    encode(&msg)
}

/// Centre and extents of the drawn object: `object_size` about the frame origin if given,
/// else the bounding box of the contacts.
pub fn object_box(contacts: &[WireContact], object_size: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    if object_size.iter().any(|&v| v > 0.0) {
        return ([0.0; 3], object_size.map(|v| v.max(MIN_BOX)));
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in contacts {
        for k in 0..3 {
            if c.position[k].is_finite() {
                lo[k] = lo[k].min(c.position[k]);
                hi[k] = hi[k].max(c.position[k]);
            }
        }
    }
    if lo.iter().any(|v| !v.is_finite()) {
        return ([0.0; 3], [MIN_BOX; 3]);
    }
    let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let size = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(MIN_BOX));
    (centre, size)
}

/// The scene of `session` at `t_ns`, in the object frame, encoded.
pub fn scene(
    session: u64,
    t_ns: u64,
    contacts: &[WireContact],
    forces: &[[f64; 6]],
    object_size: [f64; 3],
) -> Vec<u8> {
    let identity = Some(quat([0.0, 0.0, 0.0, 1.0]));
    let (centre, size) = object_box(contacts, object_size);
    let mut arrows = Vec::with_capacity(contacts.len());
    let mut spheres = Vec::with_capacity(contacts.len());
    for (c, f) in contacts.iter().zip(forces) {
        let at = Some(v3(c.position));
        spheres.push(SpherePrimitive {
            pose: Some(Pose {
                position: at,
                orientation: identity,
            }),
            size: Some(v3([0.01; 3])),
            color: Some(Color {
                r: 0.9,
                g: 0.9,
                b: 0.2,
                a: 1.0,
            }),
        });
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            continue;
        }
        let len = norm * ARROW_M_PER_N;
        arrows.push(ArrowPrimitive {
            pose: Some(Pose {
                position: at,
                orientation: Some(quat(quat_x_to([f[0] / norm, f[1] / norm, f[2] / norm]))),
            }),
            shaft_length: len * 0.8,
            shaft_diameter: 0.004,
            head_length: len * 0.2,
            head_diameter: 0.01,
            color: Some(Color {
                r: 1.0,
                g: 0.3,
                b: 0.1,
                a: 1.0,
            }),
        });
    }
    let msg = SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(t_ns)),
            frame_id: object_frame(session),
            id: format!("session-{session}"),
            frame_locked: true,
            arrows,
            spheres,
            cubes: vec![CubePrimitive {
                pose: Some(Pose {
                    position: Some(v3(centre)),
                    orientation: identity,
                }),
                size: Some(v3(size)),
                color: Some(Color {
                    r: 0.3,
                    g: 0.5,
                    b: 0.9,
                    a: 0.35,
                }),
            }],
            ..SceneEntity::default()
        }],
    };
    encode(&msg)
}

fn encode<T: Encode>(msg: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    // Encoding into a growable Vec cannot run out of space.
    let _ = msg.encode(&mut buf);
    buf
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    #[test]
    fn quaternion_rotates_x_onto_direction() {
        for d in [
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.6, 0.0, 0.8],
        ] {
            let [x, y, z, w] = quat_x_to(d);
            let r = [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y + z * w),
                2.0 * (x * z - y * w),
            ];
            for k in 0..3 {
                assert!((r[k] - d[k]).abs() < 1e-12, "{d:?} -> {r:?}");
            }
        }
    }

    #[test]
    fn scene_is_in_the_object_frame_and_draws_the_object() {
        let c = WireContact {
            position: [0.04, 0.0, 0.0],
            normal: [-1.0, 0.0, 0.0],
            mu: 0.5,
            ..WireContact::default()
        };
        let bytes = scene(
            7,
            1_500_000_000,
            &[c],
            &[[0.0, 0.0, 2.0, 0.0, 0.0, 0.0]],
            [0.08; 3],
        );
        let s = SceneUpdate::decode(&bytes[..]).unwrap();
        let e = &s.entities[0];
        assert_eq!(e.frame_id, "fopd/object-7");
        assert!(e.frame_locked);
        assert_eq!(e.cubes.len(), 1);
        assert_eq!(e.cubes[0].size.unwrap().x, 0.08);
        assert_eq!(e.arrows.len(), 1);
        let t = FrameTransform::decode(&transform(7, 0, [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 2.0])[..])
            .unwrap();
        assert_eq!(t.parent_frame_id, "world");
        assert_eq!(t.child_frame_id, "fopd/object-7");
        assert_eq!(t.rotation.unwrap().w, 1.0);
        assert_eq!(t.translation.unwrap().z, 3.0);
    }

    #[test]
    fn bounding_box_of_contacts_when_no_size() {
        let at = |p| WireContact {
            position: p,
            ..WireContact::default()
        };
        let (c, s) = object_box(&[at([0.04, 0.0, 0.0]), at([-0.04, 0.02, 0.0])], [0.0; 3]);
        assert_eq!(c, [0.0, 0.01, 0.0]);
        assert_eq!(s, [0.08, 0.02, MIN_BOX]);
    }
}
