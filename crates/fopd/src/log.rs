//! MCAP logging of every request and response, off the hot path.
//!
//! The server thread copies each handled request/response pair into a fixed-size
//! [`Record`] and pushes it into a bounded lock-free `crossbeam` `ArrayQueue` (no allocation,
//! no lock, no I/O). A writer thread pops records, encodes them as JSON and writes them into
//! an MCAP file:
//!
//! | topic | schema (jsonschema) | content |
//! |---|---|---|
//! | `/fopd/request` | `fopd.Request` | every request, with the grasp for register requests |
//! | `/fopd/response` | `fopd.Response` | every response |
//! | `/fopd/scene` | `foxglove.SceneUpdate` | an arrow per contact force (throttled per session) |
//! | `/fopd/stats` | `fopd.Stats` | records written and dropped, at each flush and at the end |
//!
//! The writer finishes the current chunk and flushes the file every `flush_ms`, so a file cut
//! off by SIGKILL is readable up to the last flushed chunk. When a file exceeds
//! `max_file_bytes` it is finished and a new one started; the registrations of live sessions
//! are repeated at the start of the new file (`carried_over: true`) so each file replays alone.
//! If the queue is full the record is dropped and counted; the count is written to
//! `/fopd/stats`, to the file's `fopd` metadata record and returned in [`LogSummary`].

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_queue::ArrayQueue;
use serde::{Deserialize, Serialize};

use crate::config::{Config, effective_settings};
use crate::msg::{self, Code, ContactMsg, Request, Response, kind};

/// Topic of logged requests.
pub const TOPIC_REQUEST: &str = "/fopd/request";
/// Topic of logged responses.
pub const TOPIC_RESPONSE: &str = "/fopd/response";
/// Topic of the Foxglove scene.
pub const TOPIC_SCENE: &str = "/fopd/scene";
/// Topic of writer statistics.
pub const TOPIC_STATS: &str = "/fopd/stats";

/// One handled request and its response, copied by the server thread.
pub struct Record {
    /// Daemon-wide running number of the request.
    pub id: u64,
    /// Receive time, nanoseconds since the Unix epoch.
    pub t_ns: u64,
    /// Receive-to-response-sent time on the server.
    pub handle_ns: u64,
    /// iceoryx2 id of the client port.
    pub client: u128,
    /// The request (contacts only for register requests, and only if the length is valid).
    pub request: Request,
    /// The contact count as sent on the wire (may be garbage).
    pub contacts_len: u64,
    /// The response.
    pub response: Response,
}

/// State shared between the server thread (producer) and the writer thread (consumer).
pub struct LogShared {
    queue: ArrayQueue<Record>,
    pushed: AtomicU64,
    dropped: AtomicU64,
    stop: AtomicBool,
}

impl LogShared {
    /// Queues a record without blocking; counts it as dropped if the queue is full.
    pub fn push(&self, record: Record) {
        if self.queue.push(record).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        } else {
            self.pushed.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// What the writer did.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct LogSummary {
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    /// Records written (each is one request message and one response message).
    pub records: u64,
    /// Records dropped because the queue was full (should be zero).
    pub dropped: u64,
}

/// Logging failure.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// File system error.
    #[error("log file {path}: {source}")]
    Io {
        /// File or directory.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// MCAP encoding error.
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// Handle of the writer thread.
pub struct LogWriter {
    shared: Arc<LogShared>,
    thread: Option<JoinHandle<Result<LogSummary, LogError>>>,
}

impl LogWriter {
    /// Creates the log directory and the first file, and starts the writer thread.
    pub fn start(cfg: &Config, dir: &Path) -> Result<LogWriter, LogError> {
        std::fs::create_dir_all(dir).map_err(|source| LogError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let shared = Arc::new(LogShared {
            queue: ArrayQueue::new(cfg.queue_capacity),
            pushed: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let stem = format!(
            "fopd-{}-{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            std::process::id()
        );
        let mut state = WriterState::new(cfg.clone(), dir.to_path_buf(), stem, shared.clone())?;
        let writer_cpu = cfg.writer_cpu;
        let thread = std::thread::Builder::new()
            .name("fopd-mcap".into())
            .spawn(move || {
                if let Some(cpu) = writer_cpu {
                    let _ = crate::config::pin_current_thread(cpu);
                }
                state.run()
            })
            .map_err(|source| LogError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        Ok(LogWriter {
            shared,
            thread: Some(thread),
        })
    }

    /// The producer side.
    pub fn shared(&self) -> Arc<LogShared> {
        self.shared.clone()
    }

    /// The file being written now.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped()
    }

    /// Drains the queue, finishes the file and joins the thread.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        self.shared.stop.store(true, Ordering::Release);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            _ => Ok(LogSummary::default()),
        }
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A number that survives JSON: finite values are numbers, NaN and ±∞ are the strings
/// `"NaN"`, `"inf"`, `"-inf"` (JSON has no non-finite numbers; garbage requests have them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("NaN")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Num, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            N(f64),
            S(String),
        }
        match Raw::deserialize(d)? {
            Raw::N(v) => Ok(Num(v)),
            Raw::S(s) => match s.as_str() {
                "NaN" => Ok(Num(f64::NAN)),
                "inf" => Ok(Num(f64::INFINITY)),
                "-inf" => Ok(Num(f64::NEG_INFINITY)),
                _ => Err(serde::de::Error::custom(format!("bad number {s:?}"))),
            },
        }
    }
}

fn nums<const N: usize>(a: &[f64; N]) -> [Num; N] {
    a.map(Num)
}

/// Solver settings as logged (after daemon defaults were applied).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogSettings {
    /// Relative tolerance.
    pub rel_tol: Num,
    /// Absolute tolerance.
    pub abs_tol: Num,
    /// Newton step limit.
    pub max_newton_steps: u32,
    /// Warm start on.
    pub warm_start: bool,
    /// Upper target.
    pub upper_target: Option<Num>,
    /// Lower target.
    pub lower_target: Option<Num>,
}

/// A contact as logged.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogContact {
    /// Contact point.
    pub position: [Num; 3],
    /// Inward normal.
    pub normal: [Num; 3],
    /// Tangent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tangent: Option<[Num; 3]>,
    /// Friction coefficient.
    pub mu: Num,
    /// Torsion coefficient (soft contacts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torsion: Option<Num>,
    /// Normal force bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_normal: Option<Num>,
    /// Normal force bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_normal: Option<Num>,
}

impl LogContact {
    fn from_msg(c: &ContactMsg) -> Self {
        let f = c.to_contact();
        LogContact {
            position: nums(&f.position),
            normal: nums(&f.normal),
            tangent: f.tangent.as_ref().map(nums),
            mu: Num(f.mu),
            torsion: f.torsion.map(Num),
            max_normal: f.max_normal.map(Num),
            min_normal: f.min_normal.map(Num),
        }
    }

    /// Back to a library contact.
    pub fn to_contact(&self) -> fop::Contact {
        fop::Contact {
            position: self.position.map(|n| n.0),
            normal: self.normal.map(|n| n.0),
            tangent: self.tangent.map(|t| t.map(|n| n.0)),
            mu: self.mu.0,
            torsion: self.torsion.map(|n| n.0),
            max_normal: self.max_normal.map(|n| n.0),
            min_normal: self.min_normal.map(|n| n.0),
        }
    }
}

/// The grasp of a register request as logged.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogGrasp {
    /// Objective name, or `code:<n>` for an unknown code.
    pub objective: String,
    /// Effective solver settings.
    pub settings: LogSettings,
    /// Contacts (at most the wire capacity).
    pub contacts: Vec<LogContact>,
    /// The contact count the client sent (may exceed `contacts.len()` for garbage).
    pub contacts_len: u64,
}

/// A logged request (`/fopd/request`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogRequest {
    /// Daemon-wide request number; the response has the same id.
    pub id: u64,
    /// Receive time, ns since the Unix epoch.
    pub t_ns: u64,
    /// Client port id (hex).
    pub client: String,
    /// `register`, `solve`, `unregister` or `kind:<n>`.
    pub kind: String,
    /// Client sequence number.
    pub seq: u64,
    /// Session handle sent.
    pub session: u64,
    /// Wrench.
    pub wrench: [Num; 6],
    /// Grasp (register only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<LogGrasp>,
    /// True for a registration repeated at the start of a rotated file.
    #[serde(default)]
    pub carried_over: bool,
}

/// The error part of a logged response.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogErrorInfo {
    /// Field name (`mu`, `normal`, ...), if any.
    pub field: Option<String>,
    /// Contact index, if any.
    pub contact: Option<i64>,
    /// Message.
    pub message: String,
}

/// A logged response (`/fopd/response`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogResponse {
    /// Same as the request's.
    pub id: u64,
    /// Receive time of the request.
    pub t_ns: u64,
    /// Client port id (hex).
    pub client: String,
    /// Echo.
    pub seq: u64,
    /// Session handle (new one for register).
    pub session: u64,
    /// Protocol code name (`ok`, `invalid`, ...).
    pub code: String,
    /// Solver status name (`optimal`, ...), `unsolved` if not solved.
    pub status: String,
    /// Objective value.
    pub value: Num,
    /// Certified lower bound.
    pub lower_bound: Num,
    /// Largest contact force norm.
    pub f_max: Num,
    /// Dual vector.
    pub dual: [Num; 6],
    /// Newton steps.
    pub newton_steps: u32,
    /// Phase I Newton steps.
    pub phase1_steps: u32,
    /// Warm started.
    pub warm_started: bool,
    /// Solve time on the server.
    pub solve_ns: u64,
    /// Receive-to-sent time on the server.
    pub handle_ns: u64,
    /// Per-contact global force (3) and moment (3).
    pub forces: Vec<[Num; 6]>,
    /// Why a request was rejected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<LogErrorInfo>,
}

/// Name of a request kind.
pub fn kind_name(k: u32) -> String {
    match k {
        kind::REGISTER => "register".into(),
        kind::SOLVE => "solve".into(),
        kind::UNREGISTER => "unregister".into(),
        other => format!("kind:{other}"),
    }
}

/// Converts a record's request into its log form.
pub fn log_request(rec: &Record, cfg: &Config) -> LogRequest {
    let r = &rec.request;
    let grasp = (r.kind == kind::REGISTER).then(|| {
        let s = effective_settings(r, cfg);
        LogGrasp {
            objective: msg::objective_from_code(r.objective)
                .map_or_else(|| format!("code:{}", r.objective), |o| o.name().to_string()),
            settings: LogSettings {
                rel_tol: Num(s.rel_tol),
                abs_tol: Num(s.abs_tol),
                max_newton_steps: s.max_newton_steps,
                warm_start: s.warm_start,
                upper_target: s.upper_target.map(Num),
                lower_target: s.lower_target.map(Num),
            },
            contacts: r
                .contact_slice()
                .unwrap_or(&[])
                .iter()
                .map(LogContact::from_msg)
                .collect(),
            contacts_len: rec.contacts_len,
        }
    });
    LogRequest {
        id: rec.id,
        t_ns: rec.t_ns,
        client: format!("{:032x}", rec.client),
        kind: kind_name(r.kind),
        seq: r.seq,
        session: r.session,
        wrench: nums(&r.wrench),
        grasp,
        carried_over: false,
    }
}

/// Converts a record's response into its log form.
pub fn log_response(rec: &Record) -> LogResponse {
    let r = &rec.response;
    let code = r.code();
    let error = (code != Some(Code::Ok)).then(|| LogErrorInfo {
        field: r
            .error_field
            .checked_sub(1)
            .and_then(|i| msg::FIELDS.get(i as usize))
            .map(|f| f.name().to_string()),
        contact: (r.error_contact >= 0).then_some(i64::from(r.error_contact)),
        message: r.message().to_string(),
    });
    LogResponse {
        id: rec.id,
        t_ns: rec.t_ns,
        client: format!("{:032x}", rec.client),
        seq: r.seq,
        session: r.session,
        code: code.map_or_else(|| format!("code:{}", r.code), |c| c.name().to_string()),
        status: r
            .status()
            .map_or_else(|| format!("status:{}", r.status), |s| s.name().to_string()),
        value: Num(r.value),
        lower_bound: Num(r.lower_bound),
        f_max: Num(r.f_max),
        dual: nums(&r.dual),
        newton_steps: r.newton_steps,
        phase1_steps: r.phase1_steps,
        warm_started: r.warm_started != 0,
        solve_ns: r.solve_ns,
        handle_ns: rec.handle_ns,
        forces: r.force_slice().iter().map(nums).collect(),
        error,
    }
}

const NUM_SCHEMA: &str =
    r#"{"oneOf":[{"type":"number"},{"type":"string","enum":["NaN","inf","-inf"]}]}"#;

fn request_schema() -> String {
    format!(
        r#"{{"title":"fopd.Request","type":"object","properties":{{
"id":{{"type":"integer"}},"t_ns":{{"type":"integer"}},"client":{{"type":"string"}},
"kind":{{"type":"string"}},"seq":{{"type":"integer"}},"session":{{"type":"integer"}},
"wrench":{{"type":"array","items":{n}}},"carried_over":{{"type":"boolean"}},
"grasp":{{"type":"object","properties":{{"objective":{{"type":"string"}},"contacts_len":{{"type":"integer"}},
"settings":{{"type":"object","properties":{{"rel_tol":{n},"abs_tol":{n},"max_newton_steps":{{"type":"integer"}},"warm_start":{{"type":"boolean"}},"upper_target":{n},"lower_target":{n}}}}},
"contacts":{{"type":"array","items":{{"type":"object","properties":{{"position":{{"type":"array","items":{n}}},"normal":{{"type":"array","items":{n}}},"tangent":{{"type":"array","items":{n}}},"mu":{n},"torsion":{n},"max_normal":{n},"min_normal":{n}}}}}}}}}}}}}}}"#,
        n = NUM_SCHEMA
    )
}

fn response_schema() -> String {
    format!(
        r#"{{"title":"fopd.Response","type":"object","properties":{{
"id":{{"type":"integer"}},"t_ns":{{"type":"integer"}},"client":{{"type":"string"}},"seq":{{"type":"integer"}},"session":{{"type":"integer"}},
"code":{{"type":"string"}},"status":{{"type":"string"}},"value":{n},"lower_bound":{n},"f_max":{n},
"dual":{{"type":"array","items":{n}}},"newton_steps":{{"type":"integer"}},"phase1_steps":{{"type":"integer"}},
"warm_started":{{"type":"boolean"}},"solve_ns":{{"type":"integer"}},"handle_ns":{{"type":"integer"}},
"forces":{{"type":"array","items":{{"type":"array","items":{n}}}}},
"error":{{"type":"object","properties":{{"field":{{"type":["string","null"]}},"contact":{{"type":["integer","null"]}},"message":{{"type":"string"}}}}}}}}}}"#,
        n = NUM_SCHEMA
    )
}

const STATS_SCHEMA: &str = r#"{"title":"fopd.Stats","type":"object","properties":{"t_ns":{"type":"integer"},"records":{"type":"integer"},"dropped":{"type":"integer"},"file_index":{"type":"integer"}}}"#;

/// JSON Schema of `foxglove.SceneUpdate` (the parts fopd writes).
const SCENE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{
"deletions":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"type":{"type":"integer"},"id":{"type":"string"}}}},
"entities":{"type":"array","items":{"type":"object","properties":{
"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},
"frame_id":{"type":"string"},"id":{"type":"string"},
"lifetime":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},
"frame_locked":{"type":"boolean"},
"metadata":{"type":"array","items":{"type":"object","properties":{"key":{"type":"string"},"value":{"type":"string"}}}},
"arrows":{"type":"array","items":{"type":"object","properties":{
"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}},
"shaft_length":{"type":"number"},"shaft_diameter":{"type":"number"},"head_length":{"type":"number"},"head_diameter":{"type":"number"},
"color":{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}}}},
"spheres":{"type":"array"},"cubes":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

/// Quaternion (x, y, z, w) turning the x axis onto the unit vector `d`.
fn quat_x_to(d: [f64; 3]) -> [f64; 4] {
    let w = 1.0 + d[0];
    if w < 1e-9 {
        return [0.0, 0.0, 1.0, 0.0];
    }
    let q = [0.0, -d[2], d[1], w];
    let n = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [0.0, q[1] / n, q[2] / n, q[3] / n]
}

/// Arrow length per newton of contact force, in metres.
const ARROW_M_PER_N: f64 = 0.01;

fn scene_json(session: u64, t_ns: u64, contacts: &[ContactMsg], forces: &[[f64; 6]]) -> String {
    let ts = serde_json::json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000});
    let mut arrows = Vec::with_capacity(contacts.len());
    let mut spheres = Vec::with_capacity(contacts.len());
    for (c, f) in contacts.iter().zip(forces) {
        let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let p = serde_json::json!({"x": c.position[0], "y": c.position[1], "z": c.position[2]});
        spheres.push(serde_json::json!({
            "pose": {"position": p, "orientation": {"x":0.0,"y":0.0,"z":0.0,"w":1.0}},
            "size": {"x": 0.01, "y": 0.01, "z": 0.01},
            "color": {"r": 0.9, "g": 0.9, "b": 0.2, "a": 1.0}
        }));
        if !(norm.is_finite() && norm > 0.0) {
            continue;
        }
        let d = [f[0] / norm, f[1] / norm, f[2] / norm];
        let q = quat_x_to(d);
        let len = norm * ARROW_M_PER_N;
        arrows.push(serde_json::json!({
            "pose": {"position": p, "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}},
            "shaft_length": len * 0.8, "shaft_diameter": 0.004,
            "head_length": len * 0.2, "head_diameter": 0.01,
            "color": {"r": 1.0, "g": 0.3, "b": 0.1, "a": 1.0}
        }));
    }
    serde_json::json!({
        "deletions": [],
        "entities": [{
            "timestamp": ts, "frame_id": "world", "id": format!("session-{session}"),
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
            "arrows": arrows, "spheres": spheres, "cubes": [], "cylinders": [], "lines": [],
            "triangles": [], "texts": [], "models": []
        }]
    })
    .to_string()
}

struct McapFile {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    ch_request: u16,
    ch_response: u16,
    ch_scene: u16,
    ch_stats: u16,
    sequence: u32,
}

impl McapFile {
    fn create(path: PathBuf) -> Result<McapFile, LogError> {
        let file = File::create(&path).map_err(|source| LogError::Io {
            path: path.clone(),
            source,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let none = BTreeMap::new();
        let s_req = writer.add_schema("fopd.Request", "jsonschema", request_schema().as_bytes())?;
        let s_resp =
            writer.add_schema("fopd.Response", "jsonschema", response_schema().as_bytes())?;
        let s_scene = writer.add_schema(
            "foxglove.SceneUpdate",
            "jsonschema",
            SCENE_SCHEMA.as_bytes(),
        )?;
        let s_stats = writer.add_schema("fopd.Stats", "jsonschema", STATS_SCHEMA.as_bytes())?;
        let ch_request = writer.add_channel(s_req, TOPIC_REQUEST, "json", &none)?;
        let ch_response = writer.add_channel(s_resp, TOPIC_RESPONSE, "json", &none)?;
        let ch_scene = writer.add_channel(s_scene, TOPIC_SCENE, "json", &none)?;
        let ch_stats = writer.add_channel(s_stats, TOPIC_STATS, "json", &none)?;
        Ok(McapFile {
            writer,
            path,
            ch_request,
            ch_response,
            ch_scene,
            ch_stats,
            sequence: 0,
        })
    }

    fn write(&mut self, channel: u16, t_ns: u64, data: &[u8]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: t_ns,
                publish_time: t_ns,
            },
            data,
        )?;
        Ok(())
    }

    fn size(&self) -> u64 {
        std::fs::metadata(&self.path).map_or(0, |m| m.len())
    }
}

struct Session {
    register: LogRequest,
    contacts: Vec<ContactMsg>,
    last_scene_ns: u64,
}

struct WriterState {
    cfg: Config,
    dir: PathBuf,
    stem: String,
    shared: Arc<LogShared>,
    file: Option<McapFile>,
    file_index: u32,
    files: Vec<PathBuf>,
    records: u64,
    sessions: HashMap<u64, Session>,
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl WriterState {
    fn new(
        cfg: Config,
        dir: PathBuf,
        stem: String,
        shared: Arc<LogShared>,
    ) -> Result<Self, LogError> {
        let mut s = WriterState {
            cfg,
            dir,
            stem,
            shared,
            file: None,
            file_index: 0,
            files: Vec::new(),
            records: 0,
            sessions: HashMap::new(),
        };
        s.open_next()?;
        Ok(s)
    }

    fn open_next(&mut self) -> Result<(), LogError> {
        let path = self
            .dir
            .join(format!("{}-{:03}.mcap", self.stem, self.file_index));
        self.file_index += 1;
        let mut f = McapFile::create(path.clone())?;
        // Repeat live registrations so this file replays on its own.
        let t = now_ns();
        for s in self.sessions.values() {
            let mut r = s.register.clone();
            r.carried_over = true;
            let data = serde_json::to_vec(&r).expect("log request serializes");
            f.write(f.ch_request, t, &data)?;
        }
        self.files.push(path);
        self.file = Some(f);
        Ok(())
    }

    fn write_stats(&mut self) -> Result<(), LogError> {
        let t = now_ns();
        let data = serde_json::json!({
            "t_ns": t, "records": self.records, "dropped": self.shared.dropped(),
            "file_index": self.file_index - 1
        })
        .to_string();
        let f = self.file.as_mut().expect("file open");
        f.write(f.ch_stats, t, data.as_bytes())
    }

    fn finish_file(&mut self) -> Result<(), LogError> {
        self.write_stats()?;
        if let Some(mut f) = self.file.take() {
            let mut meta = BTreeMap::new();
            meta.insert("records".to_string(), self.records.to_string());
            meta.insert("dropped".to_string(), self.shared.dropped().to_string());
            f.writer.write_metadata(&mcap::records::Metadata {
                name: "fopd".to_string(),
                metadata: meta,
            })?;
            f.writer.finish()?;
        }
        Ok(())
    }

    fn write_record(&mut self, rec: &Record) -> Result<(), LogError> {
        let req = log_request(rec, &self.cfg);
        let resp = log_response(rec);
        let f = self.file.as_mut().expect("file open");
        f.write(
            f.ch_request,
            rec.t_ns,
            &serde_json::to_vec(&req).expect("serializes"),
        )?;
        f.write(
            f.ch_response,
            rec.t_ns + rec.handle_ns,
            &serde_json::to_vec(&resp).expect("serializes"),
        )?;
        self.records += 1;
        let ok = rec.response.code() == Some(Code::Ok);
        match rec.request.kind {
            kind::REGISTER if ok => {
                // The carried-over copy must name the session the daemon assigned.
                let mut register = req;
                register.session = rec.response.session;
                self.sessions.insert(
                    rec.response.session,
                    Session {
                        register,
                        contacts: rec.request.contact_slice().unwrap_or(&[]).to_vec(),
                        last_scene_ns: 0,
                    },
                );
            }
            kind::UNREGISTER => {
                self.sessions.remove(&rec.request.session);
            }
            _ => {}
        }
        if ok
            && rec.request.kind != kind::UNREGISTER
            && let Some(s) = self.sessions.get_mut(&rec.response.session)
        {
            let period = self.cfg.scene_period_ms * 1_000_000;
            if s.last_scene_ns == 0 || rec.t_ns >= s.last_scene_ns + period {
                s.last_scene_ns = rec.t_ns;
                let json = scene_json(
                    rec.response.session,
                    rec.t_ns,
                    &s.contacts,
                    rec.response.force_slice(),
                );
                f.write(f.ch_scene, rec.t_ns, json.as_bytes())?;
            }
        }
        Ok(())
    }

    fn run(&mut self) -> Result<LogSummary, LogError> {
        let flush_every = Duration::from_millis(self.cfg.flush_ms);
        let mut last_flush = Instant::now();
        loop {
            let stopping = self.shared.stop.load(Ordering::Acquire);
            let mut n = 0;
            while let Some(rec) = self.shared.queue.pop() {
                self.write_record(&rec)?;
                n += 1;
                if n >= 4096 {
                    break;
                }
            }
            if last_flush.elapsed() >= flush_every {
                last_flush = Instant::now();
                self.write_stats()?;
                let f = self.file.as_mut().expect("file open");
                f.writer.flush()?;
                if f.size() >= self.cfg.max_file_bytes {
                    self.finish_file()?;
                    self.open_next()?;
                }
            }
            if n == 0 {
                if stopping {
                    break;
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        self.finish_file()?;
        Ok(LogSummary {
            files: std::mem::take(&mut self.files),
            records: self.records,
            dropped: self.shared.dropped(),
        })
    }
}

/// Reads every message of one topic from an MCAP file, tolerating a file cut off by a crash
/// (messages up to the last complete chunk are returned, with `complete = false`).
pub fn read_topic(path: &Path, topic: &str) -> Result<(Vec<Vec<u8>>, bool), LogError> {
    let data = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    let mut complete = true;
    let stream = mcap::MessageStream::new_with_options(
        &data,
        enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic),
    )?;
    for m in stream {
        match m {
            Ok(m) => {
                if m.channel.topic == topic {
                    out.push(m.data.into_owned());
                }
            }
            Err(_) => {
                complete = false;
                break;
            }
        }
    }
    if complete && mcap::read::footer(&data).is_err() {
        complete = false;
    }
    Ok((out, complete))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn num_round_trips_non_finite() {
        for v in [1.5, f64::INFINITY, f64::NEG_INFINITY] {
            let s = serde_json::to_string(&Num(v)).unwrap();
            let back: Num = serde_json::from_str(&s).unwrap();
            assert_eq!(back.0, v);
        }
        let s = serde_json::to_string(&Num(f64::NAN)).unwrap();
        assert!(serde_json::from_str::<Num>(&s).unwrap().0.is_nan());
    }

    #[test]
    fn quaternion_rotates_x_onto_direction() {
        for d in [
            [0.0, 0.0, 1.0],
            [0.0, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.6, 0.0, 0.8],
        ] {
            let [x, y, z, w] = quat_x_to(d);
            // Rotate (1,0,0): first column of the rotation matrix.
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
    fn schemas_are_valid_json() {
        for s in [
            request_schema(),
            response_schema(),
            STATS_SCHEMA.to_string(),
            SCENE_SCHEMA.to_string(),
        ] {
            serde_json::from_str::<serde_json::Value>(&s).unwrap();
        }
    }
}
