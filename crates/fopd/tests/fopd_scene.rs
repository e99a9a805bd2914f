//! Issue 13 failure 7: the Foxglove scene. Forces are drawn in the object's frame, a
//! `foxglove.FrameTransform` world → object follows the pose the controller sends, and the
//! object itself is drawn; the schemas are the `foxglove` crate's.

mod common;

use std::time::Duration;

use common::{TestDaemon, unique};
use fop_log::{TOPIC_SCENE, TOPIC_TF};
use fopd::{Client, ClientOptions, Config, ServerMode, WaitMode};
use foxglove::Decode;
use foxglove::messages::{FrameTransform, SceneUpdate};

#[test]
fn the_scene_moves_with_the_object_and_draws_it() {
    let (service, dir) = unique("scene");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        scene_period_ms: 0,
        ..Config::default()
    });
    let mut opts = ClientOptions::new(&d.service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    let grasp = fopd::demo::demo_grasp();
    c.register_with_object(
        &grasp,
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )
    .unwrap();
    let session = c.session();
    let n = 50;
    for k in 0..n {
        let t = k as f64 * 0.02;
        c.solve_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))
            .unwrap();
    }
    drop(c);
    let log = d.finish().log.unwrap();
    let data = std::fs::read(&log.files[0]).unwrap();

    let frame = format!("fopd/object-{session}");
    let (mut transforms, mut scenes) = (Vec::new(), Vec::new());
    for m in mcap::MessageStream::new(&data).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        if m.channel.topic == TOPIC_TF {
            assert_eq!(schema.name, "foxglove.FrameTransform");
            assert_eq!(schema.encoding, "protobuf");
            assert_eq!(m.channel.message_encoding, "protobuf");
            transforms.push(FrameTransform::decode(&m.data[..]).unwrap());
        } else if m.channel.topic == TOPIC_SCENE {
            assert_eq!(schema.name, "foxglove.SceneUpdate");
            scenes.push(SceneUpdate::decode(&m.data[..]).unwrap());
        }
    }
    // The register's scene (identity pose) and one per solve.
    assert_eq!(transforms.len(), n + 1);
    assert_eq!(scenes.len(), n + 1);
    for (k, tf) in transforms[1..].iter().enumerate() {
        let p = fopd::demo::pose_at(k as f64 * 0.02);
        assert_eq!(tf.parent_frame_id, "world");
        assert_eq!(tf.child_frame_id, frame);
        let tr = tf.translation.unwrap();
        assert!((tr.x - p[0]).abs() < 1e-12 && (tr.y - p[1]).abs() < 1e-12);
        let q = tf.rotation.unwrap();
        assert!((q.z - p[5]).abs() < 1e-12 && (q.w - p[6]).abs() < 1e-12);
    }
    // The box moves in the world: the transforms differ.
    let xs: Vec<f64> = transforms
        .iter()
        .map(|t| t.translation.unwrap().x)
        .collect();
    let spread =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.1, "the box travels along x: {xs:?}");
    for s in &scenes {
        let e = &s.entities[0];
        assert_eq!(e.frame_id, frame, "forces are in the object frame");
        assert!(e.frame_locked);
        assert_eq!(e.cubes.len(), 1, "the object is drawn");
        let size = e.cubes[0].size.unwrap();
        assert_eq!([size.x, size.y, size.z], fopd::demo::DEMO_OBJECT_SIZE);
        assert_eq!(e.spheres.len(), grasp.contacts.len());
        assert!(!e.arrows.is_empty());
        // Arrows start at the contacts, which are fixed in the object frame.
        for a in &e.arrows {
            let p = a.pose.unwrap().position.unwrap();
            assert!(
                grasp
                    .contacts
                    .iter()
                    .any(|c| (c.position[0] - p.x).abs() < 1e-12
                        && (c.position[1] - p.y).abs() < 1e-12
                        && (c.position[2] - p.z).abs() < 1e-12)
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
