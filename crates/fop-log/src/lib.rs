//! # fop-log — the fopd log, without the daemon
//!
//! Everything about an fopd MCAP log that a tool needs without running a daemon: what a
//! log holds and how it is laid out ([`record`], [`schema`], [`scene`], [`file`]), reading
//! it back while trusting nothing in it ([`read`]), re-solving it ([`replay`]) and turning
//! it into CSV, JSON Lines or a ROS 2 bag ([`export`]) without ever overwriting an input
//! ([`output`]). The daemon's own validation of a request ([`check`], on the plain request
//! fields of [`wire`]) lives here too, so that `fop replay` rejects exactly what the daemon
//! rejected. `fopd` writes logs with this crate; the `fop` command line reads them with it
//! and so needs neither iceoryx2 nor a WebSocket server.
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/fopd/request` | `fopd.Request` (JSON Schema) | every request, with the grasp for register requests |
//! | `/fopd/response` | `fopd.Response` (JSON Schema) | every response |
//! | `/fopd/tf` | `foxglove.FrameTransform` (protobuf) | world → object frame of each session (throttled) |
//! | `/fopd/scene` | `foxglove.SceneUpdate` (protobuf) | the object, its contacts and an arrow per contact force, in the object frame (throttled) |
//! | `/fopd/stats` | `fopd.Stats` (JSON Schema) | records written and dropped, and how late records reached the OS (`sync_lag_max_ns`, `synced_late`), at each chunk end (`flush_ms`) and at the end |

#![warn(missing_docs)]

pub mod check;
pub mod export;
pub mod file;
pub mod output;
pub mod read;
pub mod record;
pub mod replay;
pub mod scene;
pub mod schema;
pub mod stats;
pub mod wire;

use std::path::PathBuf;

pub use read::{FileState, LogRead, read_log, read_log_bytes, read_topic};
pub use record::{
    LogContact, LogErrorInfo, LogGrasp, LogRequest, LogResponse, LogSettings, Num, kind_name,
};

/// Topic of logged requests.
pub const TOPIC_REQUEST: &str = "/fopd/request";
/// Topic of logged responses.
pub const TOPIC_RESPONSE: &str = "/fopd/response";
/// Topic of the Foxglove scene.
pub const TOPIC_SCENE: &str = "/fopd/scene";
/// Topic of the Foxglove frame transforms (world → object of each session).
pub const TOPIC_TF: &str = "/fopd/tf";
/// Topic of writer statistics.
pub const TOPIC_STATS: &str = "/fopd/stats";

/// A failure reading or writing a log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// File system error, naming the file or directory.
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
