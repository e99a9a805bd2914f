//! MCAP logging of every request and response, off the hot path, and reading logs back.
//!
//! The server thread copies each handled request/response pair into a fixed-size
//! [`Record`] and pushes it into a bounded lock-free `crossbeam` `ArrayQueue` (no allocation,
//! no lock, no I/O). A writer thread ([`writer`]) pops records, encodes them and writes them
//! into an MCAP file:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/fopd/request` | `fopd.Request` (JSON Schema) | every request, with the grasp for register requests |
//! | `/fopd/response` | `fopd.Response` (JSON Schema) | every response |
//! | `/fopd/tf` | `foxglove.FrameTransform` (protobuf) | world → object frame of each session (throttled) |
//! | `/fopd/scene` | `foxglove.SceneUpdate` (protobuf) | the object, its contacts and an arrow per contact force, in the object frame (throttled) |
//! | `/fopd/stats` | `fopd.Stats` (JSON Schema) | records written and dropped, at each flush and at the end |
//!
//! The writer finishes the current chunk and flushes the file every `flush_ms`, so a file cut
//! off by SIGKILL is readable up to the last flushed chunk. When a file exceeds
//! `max_file_bytes` it is finished and a new one started; the registrations of live sessions
//! are repeated at the start of the new file (`carried_over: true`) so each file replays alone.
//! A record that cannot be logged (queue full, write error) is dropped and counted; write
//! errors are reported on stderr at once (see [`writer`]). The counts are written to
//! `/fopd/stats`, to the file's `fopd` metadata record and returned in [`LogSummary`].
//!
//! With `foxglove_ws` set, the writer also offers every encoded request, response, transform
//! and scene message to the live Foxglove view ([`crate::live`]) through a bounded queue
//! that drops when full; it never waits for it.
//!
//! Modules: [`record`] (record types and their JSON forms), [`schema`] (JSON Schemas),
//! [`foxglove`] (the scene), [`writer`] (the writer thread), [`read`] (reading and checking
//! logs, used by `fop replay`).

pub mod foxglove;
pub mod read;
pub mod record;
pub mod schema;
pub mod writer;

use std::path::PathBuf;

pub use read::{FileState, LogRead, read_log, read_topic};
pub use record::{
    LogContact, LogErrorInfo, LogGrasp, LogRequest, LogResponse, LogSettings, Num, Record,
    kind_name, log_request, log_response,
};
pub use writer::{LogShared, LogSink, LogSummary, LogWriter, Opener, file_opener};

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

/// Logging failure.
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
