//! ROS 2 bag export: an MCAP file with profile `ros2`, `ros2msg` schemas and CDR messages
//! (the `cdr` crate), which `ros2 bag`, `rosbags` and `mcap-ros2-support` read.
//!
//! Topics (`<s>` is the session handle, `<i>` the contact index):
//!
//! | topic | type | content |
//! |---|---|---|
//! | `/fopd/session_<s>/wrench` | `geometry_msgs/msg/WrenchStamped` | the request's external wrench, frame `fopd/object-<s>` (torque about its origin) |
//! | `/fopd/session_<s>/contact_<i>/wrench` | `geometry_msgs/msg/WrenchStamped` | contact i's force and moment, frame `fopd/object-<s>/contact-<i>` (at the contact point, axes of the object frame) |
//! | `/fopd/markers` | `visualization_msgs/msg/MarkerArray` | an arrow per contact force (namespace `fopd/session_<s>`, id i), from the contact point, 1 cm per newton, in the object frame |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | world → `fopd/object-<s>` from the pose the controller sent (identity until it sends one) |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage` | `fopd/object-<s>` → `fopd/object-<s>/contact-<i>` at registration (transient local) |
//!
//! Every message of a solve is stamped (header and MCAP log time) with the request's receive
//! time. A solve without forces (infeasible) writes its request wrench and deletes the arrows.
//! Channels carry the `offered_qos_profiles` that the `ros2` profile requires (reliable,
//! volatile; transient local for `/tf_static`). Chunks are zstd-compressed.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::ros2_msgs::{
    ColorRgba, Duration, Header, Marker, MarkerArray, Pose, Quaternion, TfMessage, Time, Transform,
    TransformStamped, Vector3, Wrench, WrenchStamped, encode, marker_array_schema,
    tf_message_schema, wrench_stamped_schema,
};
use super::{ExportError, ExportSummary, as_solve};
use crate::output::AtomicFile;
use crate::record::{LogRequest, LogResponse};
use crate::scene::{ARROW_M_PER_N, normalised, object_frame};

/// Type name of the wrench topics.
pub const WRENCH_STAMPED: &str = "geometry_msgs/msg/WrenchStamped";
/// Type name of `/fopd/markers`.
pub const MARKER_ARRAY: &str = "visualization_msgs/msg/MarkerArray";
/// Type name of `/tf` and `/tf_static`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// The arrow topic.
pub const TOPIC_MARKERS: &str = "/fopd/markers";

/// QoS of a recorded reliable, volatile topic, as rosbag2 stores it (YAML; durations of
/// "infinite" as rmw's defaults).
const QOS_VOLATILE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n";

/// The topic of the request wrench of session `s`.
pub fn wrench_topic(s: u64) -> String {
    format!("/fopd/session_{s}/wrench")
}

/// The topic of contact `i`'s wrench in session `s`.
pub fn contact_topic(s: u64, i: usize) -> String {
    format!("/fopd/session_{s}/contact_{i}/wrench")
}

/// The frame of contact `i` of session `s`.
pub fn contact_frame(s: u64, i: usize) -> String {
    format!("{}/contact-{i}", object_frame(s))
}

struct SessionState {
    positions: Vec<[f64; 3]>,
    /// Arrows currently drawn (so an infeasible solve deletes exactly those).
    drawn: usize,
}

/// A ROS 2 bag being written.
pub struct Ros2Export {
    path: PathBuf,
    guard: AtomicFile,
    writer: mcap::Writer<BufWriter<File>>,
    schema_wrench: u16,
    schema_markers: u16,
    schema_tf: u16,
    channels: HashMap<String, u16>,
    sequence: HashMap<u16, u32>,
    sessions: HashMap<u64, SessionState>,
    registers: u64,
    solves: u64,
    messages: u64,
}

impl Ros2Export {
    /// The output file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Creates the bag and its schemas.
    pub fn create(path: &Path) -> Result<Ros2Export, ExportError> {
        let mcap_err = |source| ExportError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let (guard, file) = AtomicFile::create(path)?;
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let schema_wrench = writer
            .add_schema(
                WRENCH_STAMPED,
                "ros2msg",
                wrench_stamped_schema().as_bytes(),
            )
            .map_err(mcap_err)?;
        let schema_markers = writer
            .add_schema(MARKER_ARRAY, "ros2msg", marker_array_schema().as_bytes())
            .map_err(mcap_err)?;
        let schema_tf = writer
            .add_schema(TF_MESSAGE, "ros2msg", tf_message_schema().as_bytes())
            .map_err(mcap_err)?;
        Ok(Ros2Export {
            path: path.to_path_buf(),
            guard,
            writer,
            schema_wrench,
            schema_markers,
            schema_tf,
            channels: HashMap::new(),
            sequence: HashMap::new(),
            sessions: HashMap::new(),
            registers: 0,
            solves: 0,
            messages: 0,
        })
    }

    fn mcap_err(&self) -> impl Fn(mcap::McapError) -> ExportError + '_ {
        move |source| ExportError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn channel(&mut self, topic: &str, schema: u16) -> Result<u16, ExportError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let qos = if topic == "/tf_static" {
            QOS_VOLATILE.replace("durability: 2", "durability: 1")
        } else {
            QOS_VOLATILE.to_string()
        };
        let meta = BTreeMap::from([("offered_qos_profiles".to_string(), qos)]);
        let id = self
            .writer
            .add_channel(schema, topic, "cdr", &meta)
            .map_err(|source| ExportError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write(
        &mut self,
        topic: &str,
        schema: u16,
        t_ns: u64,
        data: &[u8],
    ) -> Result<(), ExportError> {
        let channel = self.channel(topic, schema)?;
        let seq = self.sequence.entry(channel).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: t_ns,
            publish_time: t_ns,
        };
        let r = self.writer.write_to_known_channel(&header, data);
        r.map_err(self.mcap_err())?;
        self.messages += 1;
        Ok(())
    }

    fn tf(
        &mut self,
        topic: &str,
        t_ns: u64,
        transforms: Vec<TransformStamped>,
    ) -> Result<(), ExportError> {
        let data = encode(&TfMessage { transforms });
        self.write(topic, self.schema_tf, t_ns, &data)
    }

    /// Takes one logged request/response pair (see [`super::as_solve`]).
    pub fn record(&mut self, q: &LogRequest, r: Option<&LogResponse>) -> Result<(), ExportError> {
        if q.kind == "unregister" {
            self.sessions.remove(&q.session);
            return Ok(());
        }
        // A carried-over registration (a rotated file replayed alone) gives the session's
        // contacts, without a solve.
        if q.carried_over
            && let Some(g) = &q.grasp
        {
            self.register(q.session, q.t_ns, g, q.pose)?;
            return Ok(());
        }
        let Some(s) = as_solve(q, r) else {
            return Ok(());
        };
        let (q, r) = (s.request, s.response);
        let session = r.session;
        if q.kind == "register"
            && let Some(g) = &q.grasp
        {
            self.register(session, q.t_ns, g, q.pose)?;
        } else if let Some(pose) = q.pose {
            self.pose(session, q.t_ns, pose.map(|n| n.0))?;
        }
        self.solve(session, q, r)
    }

    fn register(
        &mut self,
        session: u64,
        t_ns: u64,
        g: &crate::record::LogGrasp,
        pose: Option<[crate::record::Num; 7]>,
    ) -> Result<(), ExportError> {
        let positions: Vec<[f64; 3]> = g.contacts.iter().map(|c| c.position.map(|n| n.0)).collect();
        let stamp = Time::from_ns(t_ns);
        let statics = positions
            .iter()
            .enumerate()
            .map(|(i, p)| TransformStamped {
                header: Header {
                    stamp,
                    frame_id: object_frame(session),
                },
                child_frame_id: contact_frame(session, i),
                transform: Transform {
                    translation: Vector3::of(*p),
                    rotation: Quaternion::IDENTITY,
                },
            })
            .collect();
        self.tf("/tf_static", t_ns, statics)?;
        self.sessions.insert(
            session,
            SessionState {
                positions,
                drawn: 0,
            },
        );
        let pose = pose.map_or(crate::wire::IDENTITY_POSE, |p| p.map(|n| n.0));
        self.pose(session, t_ns, pose)
    }

    fn pose(&mut self, session: u64, t_ns: u64, pose: [f64; 7]) -> Result<(), ExportError> {
        let p = normalised(pose);
        let t = TransformStamped {
            header: Header {
                stamp: Time::from_ns(t_ns),
                frame_id: "world".to_string(),
            },
            child_frame_id: object_frame(session),
            transform: Transform {
                translation: Vector3::of([p[0], p[1], p[2]]),
                rotation: Quaternion {
                    x: p[3],
                    y: p[4],
                    z: p[5],
                    w: p[6],
                },
            },
        };
        self.tf("/tf", t_ns, vec![t])
    }

    fn solve(&mut self, session: u64, q: &LogRequest, r: &LogResponse) -> Result<(), ExportError> {
        if q.kind == "register" {
            self.registers += 1;
        } else {
            self.solves += 1;
        }
        let t_ns = q.t_ns;
        let stamp = Time::from_ns(t_ns);
        let w = q.wrench.map(|n| n.0);
        let request = WrenchStamped {
            header: Header {
                stamp,
                frame_id: object_frame(session),
            },
            wrench: Wrench {
                force: Vector3::of([w[0], w[1], w[2]]),
                torque: Vector3::of([w[3], w[4], w[5]]),
            },
        };
        self.write(
            &wrench_topic(session),
            self.schema_wrench,
            t_ns,
            &encode(&request),
        )?;
        let forces = super::held_forces(r);
        for (i, f) in forces.iter().enumerate() {
            let m = WrenchStamped {
                header: Header {
                    stamp,
                    frame_id: contact_frame(session, i),
                },
                wrench: Wrench {
                    force: Vector3::of([f[0], f[1], f[2]]),
                    torque: Vector3::of([f[3], f[4], f[5]]),
                },
            };
            self.write(
                &contact_topic(session, i),
                self.schema_wrench,
                t_ns,
                &encode(&m),
            )?;
        }
        let (positions, drawn) = match self.sessions.get(&session) {
            Some(s) => (s.positions.clone(), s.drawn),
            None => (Vec::new(), 0),
        };
        let mut markers = Vec::with_capacity(forces.len().max(drawn));
        for (i, (p, f)) in positions.iter().zip(&forces).enumerate() {
            let end = [0, 1, 2].map(|k| p[k] + f[k] * ARROW_M_PER_N);
            markers.push(arrow(session, i, stamp, Marker::ADD, vec![*p, end]));
        }
        let shown = markers.len();
        for i in shown..drawn {
            markers.push(arrow(session, i, stamp, Marker::DELETE, Vec::new()));
        }
        if let Some(s) = self.sessions.get_mut(&session) {
            s.drawn = shown;
        }
        if !markers.is_empty() {
            let data = encode(&MarkerArray { markers });
            self.write(TOPIC_MARKERS, self.schema_markers, t_ns, &data)?;
        }
        Ok(())
    }

    /// Finishes the bag (summary, indexes), syncs it and moves it into place.
    pub fn finish(mut self) -> Result<ExportSummary, ExportError> {
        let r = self.writer.finish();
        r.map_err(self.mcap_err())?;
        let io = super::io_error(&self.path);
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        drop(file);
        self.guard.commit()?;
        Ok(ExportSummary {
            path: self.path,
            rows: self.registers + self.solves,
            registers: self.registers,
            solves: self.solves,
            messages: self.messages,
        })
    }
}

/// The arrow of contact `i` (points `[start, end]`), or its deletion.
fn arrow(session: u64, i: usize, stamp: Time, action: i32, points: Vec<[f64; 3]>) -> Marker {
    Marker {
        header: Header {
            stamp,
            frame_id: object_frame(session),
        },
        ns: format!("fopd/session_{session}"),
        id: i32::try_from(i).unwrap_or(i32::MAX),
        kind: Marker::ARROW,
        action,
        pose: Pose {
            position: Vector3::default(),
            orientation: Quaternion::IDENTITY,
        },
        // An arrow given by points: shaft diameter, head diameter, head length.
        scale: Vector3::of([0.004, 0.01, 0.01]),
        color: ColorRgba {
            r: 1.0,
            g: 0.3,
            b: 0.1,
            a: 1.0,
        },
        lifetime: Duration::default(),
        frame_locked: false,
        points: points.into_iter().map(Vector3::of).collect(),
        colors: Vec::new(),
        texture_resource: String::new(),
        texture: Default::default(),
        uv_coordinates: Vec::new(),
        text: String::new(),
        mesh_resource: String::new(),
        mesh_file: Default::default(),
        mesh_use_embedded_materials: false,
    }
}
