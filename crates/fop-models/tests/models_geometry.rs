//! Property tests of the grasp geometry: contacts from any hand at any pose lie on the
//! object's surface where the finger first touches it, with unit normals pointing into the
//! object and orthonormal frames; wrenches are consistent with poses.

use fop_models::{
    EARTH_GRAVITY, Hand, Motion, Object, Pose, Scene, SceneGenerator, grasp, gravity_wrench,
    object_wrench, place_contacts,
};
use proptest::prelude::*;

fn object() -> impl Strategy<Value = Object> {
    let com = prop::array::uniform3(-0.3f64..0.3);
    (
        0usize..5,
        0.01f64..0.3,
        0.01f64..0.3,
        0.01f64..0.3,
        0.05f64..3.0,
        com,
    )
        .prop_map(|(kind, a, b, c, mass, com)| {
            let o = match kind {
                0 => Object::box_([a, b, c], mass),
                1 => Object::bar(a + 0.2, b.min(0.05), mass),
                2 => Object::cylinder(b / 2.0, a + 0.05, mass),
                3 => Object::sphere(a / 2.0, mass),
                _ => Object::barbell(
                    c.min(0.1) / 4.0,
                    a + 0.2,
                    b.min(0.1) / 2.0 + 0.03,
                    c.min(0.05),
                    mass,
                ),
            };
            let h = o.half_extents();
            o.with_com([com[0] * h[0], com[1] * h[1], com[2] * h[2]])
        })
}

fn hand() -> impl Strategy<Value = Hand> {
    prop_oneof![
        Just(Hand::four_finger_palm()),
        Just(Hand::three_finger_palm()),
        Just(Hand::parallel_jaw()),
    ]
}

fn pose(reach: f64) -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(-reach..reach),
        prop::array::uniform3(-3.2f64..3.2),
    )
        .prop_map(|(p, r)| Pose::new(p, r))
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn along(p: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]
}

/// Step used to probe either side of the surface: far above roundoff (1e-17 m here), far
/// below any feature size, so only a contact within 1e-9 m of an edge could fool it.
const EPS: f64 = 1e-9;

proptest! {
    #[test]
    fn contacts_lie_on_the_surface_with_inward_unit_normals(
        object in object(), hand in hand(), frac in prop::array::uniform3(-1.2f64..1.2), rot in prop::array::uniform3(-3.2f64..3.2)
    ) {
        let h = object.half_extents();
        let pose = Pose::new([frac[0] * h[0], frac[1] * h[1], frac[2] * h[2]], rot);
        let contacts = grasp(&object, &hand, &pose);
        prop_assert!(contacts.len() <= hand.fingers.len());
        for c in &contacts {
            let n = c.normal;
            let t = c.tangent.expect("grasp sets a tangent");
            prop_assert!((norm(n) - 1.0).abs() < 1e-12, "normal {n:?}");
            prop_assert!((norm(t) - 1.0).abs() < 1e-12, "tangent {t:?}");
            prop_assert!(dot(n, t).abs() < 1e-12);
            prop_assert_eq!(c.mu, hand.mu);
            prop_assert_eq!(c.torsion, hand.torsion);
            let p = c.position;
            prop_assert!(object.signed_distance(p).abs() < 1e-12, "off surface: {}", object.signed_distance(p));
            prop_assert!(object.signed_distance(along(p, n, EPS)) < 0.0, "normal does not point inside");
            prop_assert!(object.signed_distance(along(p, n, -EPS)) > 0.0, "normal does not point outside behind");
        }
        // Each contact is where its finger's line first enters the object.
        for (i, f) in hand.fingers.iter().enumerate() {
            let Some(c) = fop_models::finger_contact(&object, &hand, i, &pose) else { continue };
            let o = pose.transform_point(f.origin);
            let d = pose.transform_vector(f.direction);
            let d = d.map(|x| x / norm(d));
            let rel = [c.position[0] - o[0], c.position[1] - o[1], c.position[2] - o[2]];
            let off_line = along(rel, d, -dot(rel, d));
            prop_assert!(norm(off_line) < 1e-12, "contact off the finger's line");
            prop_assert!(dot(c.normal, d) >= -1e-12, "finger pulls instead of pushes");
            prop_assert!(object.signed_distance(along(c.position, d, -EPS)) > 0.0, "not the first touch");
        }
    }

    #[test]
    fn a_hand_centred_in_the_object_touches_with_its_central_fingers(
        object in object(), rot in prop::array::uniform3(-3.2f64..3.2)
    ) {
        // Thumb, middle finger and palm close along lines through the hand origin: if that
        // is inside the object they must touch it.
        let hand = Hand::four_finger_palm();
        let pose = Pose::new([0.0; 3], rot);
        for i in [0, 2, 4] {
            prop_assert!(fop_models::finger_contact(&object, &hand, i, &pose).is_some(), "finger {i} missed");
        }
    }

    #[test]
    fn gravity_wrench_is_weight_at_the_centre_of_mass(object in object(), pose in pose(1.0)) {
        let w = gravity_wrench(&object, &pose, EARTH_GRAVITY);
        let c = pose.transform_point(object.com);
        let f = EARTH_GRAVITY.map(|g| g * object.mass);
        let tau = [c[1] * f[2] - c[2] * f[1], c[2] * f[0] - c[0] * f[2], c[0] * f[1] - c[1] * f[0]];
        for k in 0..3 {
            prop_assert!((w[k] - f[k]).abs() <= 1e-12 * object.mass * 9.81);
            prop_assert!((w[3 + k] - tau[k]).abs() <= 1e-12 * (1.0 + norm(c)) * object.mass * 9.81);
        }
        // Free fall needs no contact force; the same acceleration upwards doubles it.
        let fall = Motion { linear_acceleration: EARTH_GRAVITY, ..Motion::default() };
        prop_assert!(object_wrench(&object, &pose, EARTH_GRAVITY, &fall).iter().all(|x| x.abs() < 1e-12));
        let up = Motion { linear_acceleration: EARTH_GRAVITY.map(|g| -g), ..Motion::default() };
        let w2 = object_wrench(&object, &pose, EARTH_GRAVITY, &up);
        for k in 0..6 {
            prop_assert!((w2[k] - 2.0 * w[k]).abs() <= 1e-9 * (1.0 + w[k].abs()));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The FOP does not depend on the frame it is written in: the generated scene in the world
    /// frame and the same grasp in the object frame (gravity rotated into it) have the same
    /// optimum, within both certified intervals. This ties grasp, place_contacts and
    /// gravity_wrench together.
    #[test]
    fn the_optimum_does_not_depend_on_the_frame(seed in 0u64..1_000_000) {
        let scene: Scene = SceneGenerator::new(seed).next_scene();
        let world = scene.problem(fop::Objective::MaxForce);
        let local_contacts = grasp(&scene.object, &scene.hand, &scene.hand_pose);
        prop_assert_eq!(&place_contacts(&local_contacts, &scene.object_pose), &world.contacts);
        let g_local = scene.object_pose.inverse().transform_vector(scene.gravity);
        let local = fop::Problem {
            contacts: local_contacts,
            wrench: gravity_wrench(&scene.object, &Pose::identity(), g_local),
            objective: fop::Objective::MaxForce,
        };
        let settings = fop::Settings::with_rel_tol(1e-6);
        let mut a = fop::Solver::new(&world, settings).unwrap();
        let mut b = fop::Solver::new(&local, settings).unwrap();
        let (sa, sb) = (a.solve().clone(), b.solve().clone());
        if sa.status == fop::Status::Optimal && sb.status == fop::Status::Optimal {
            let tol = 1e-9 * sa.value.abs().max(1e-9);
            prop_assert!(sa.lower_bound <= sb.value + tol && sb.lower_bound <= sa.value + tol,
                "world [{}, {}] vs object frame [{}, {}]", sa.lower_bound, sa.value, sb.lower_bound, sb.value);
        } else if sa.status.is_infeasible() || sb.status.is_infeasible() {
            // Both infeasible, unless one is at the solver's decision boundary (reported, not hidden).
            prop_assert!(sa.status.is_infeasible() && sb.status.is_infeasible(), "{:?} vs {:?}", sa.status, sb.status);
        }
    }
}
