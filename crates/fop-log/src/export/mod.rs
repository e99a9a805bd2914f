//! Exporting what an fopd log holds: `fop replay --export csv|jsonl|ros2 OUT LOG…`.
//!
//! The export is fed by the replay ([`crate::replay::replay_files_with`]) with every logged
//! request and its logged response, in log order, so it sees exactly the intact records the
//! replay checked. It writes the **logged** values, not the replayed ones.
//!
//! An export holds every answer the solver gave: a register or solve request whose logged
//! response has code `ok` (a [`Solve`] here): one row, or one set of ROS 2 messages, each,
//! with the request's kind (`register`: the first solve of a grasp; `solve`). The summary
//! counts the two apart, as the replay report does (its *solves* are the `solve` requests).
//! Rejected requests, unregisters and the registrations a rotated file repeats
//! (`carried_over`) are not exported. Contact forces are exported only when they hold the
//! object ([`held_forces`]).
//!
//! | format | what |
//! |---|---|
//! | `csv` | one row per solve, a header of named columns ([`table`]) |
//! | `jsonl` | one JSON object per solve with the same names ([`table`]) |
//! | `ros2` | a ROS 2 MCAP bag: profile `ros2`, `ros2msg` schemas, CDR messages ([`ros2`]) |
//!
//! An export never destroys data ([`crate::output`]): [`Exporter::create`] refuses an output
//! that is one of the inputs or an existing fopd log (unless forced), writes a temporary
//! file beside it, and [`Exporter::finish`] renames that over the output only once it is
//! complete and synced. A failed or abandoned export leaves the output as it was.

pub mod ros2;
pub mod ros2_msgs;
pub mod table;

use std::path::{Path, PathBuf};

use crate::output::{OutputError, check_output};
use crate::record::{LogRequest, LogResponse};

/// What to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportFormat {
    /// Comma-separated values with a header line.
    Csv,
    /// JSON Lines.
    Jsonl,
    /// A ROS 2 MCAP bag.
    Ros2,
}

impl ExportFormat {
    /// Parses `csv`, `jsonl` or `ros2`.
    pub fn from_name(s: &str) -> Option<ExportFormat> {
        match s {
            "csv" => Some(ExportFormat::Csv),
            "jsonl" => Some(ExportFormat::Jsonl),
            "ros2" => Some(ExportFormat::Ros2),
            _ => None,
        }
    }
}

/// An export failure, naming the output file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Writing the output failed.
    #[error("export to {path}: {source}")]
    Io {
        /// Output file.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The output was refused or could not be created or moved into place.
    #[error("export: {0}")]
    Output(#[from] OutputError),
    /// Writing the MCAP bag failed.
    #[error("export to {path}: {source}")]
    Mcap {
        /// Output file.
        path: PathBuf,
        /// Cause.
        source: mcap::McapError,
    },
}

/// What an export wrote, counted as `fop replay` counts: the first solves of `register`
/// requests apart from the `solve` requests.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ExportSummary {
    /// The output file.
    pub path: PathBuf,
    /// Rows written, or answers in the bag: `registers + solves`.
    pub rows: u64,
    /// Of them, the first solves of `register` requests (`kind` `register`).
    pub registers: u64,
    /// Of them, the `solve` requests (`kind` `solve`).
    pub solves: u64,
    /// Messages written (ROS 2 bags only; 0 for tables).
    pub messages: u64,
}

/// One logged solve: the request and its `ok` response.
pub struct Solve<'a> {
    /// The request (register or solve).
    pub request: &'a LogRequest,
    /// Its logged response.
    pub response: &'a LogResponse,
}

/// The logged request/response pair as a solve, if it is one (see the module docs).
pub fn as_solve<'a>(q: &'a LogRequest, r: Option<&'a LogResponse>) -> Option<Solve<'a>> {
    let r = r?;
    let solving = matches!(q.kind.as_str(), "register" | "solve");
    (solving && !q.carried_over && r.code == "ok").then_some(Solve {
        request: q,
        response: r,
    })
}

/// The contact forces of a logged response that hold the object: all of them when the
/// logged `f_max` is finite, none otherwise (the daemon sends the solver's last iterate with
/// an infeasible answer and marks it with `f_max` = NaN).
pub fn held_forces(r: &LogResponse) -> Vec<[f64; 6]> {
    if r.f_max.0.is_finite() {
        r.forces.iter().map(|f| f.map(|n| n.0)).collect()
    } else {
        Vec::new()
    }
}

/// An export in progress.
pub enum Exporter {
    /// CSV or JSON Lines.
    Table(table::TableExport),
    /// A ROS 2 bag.
    Ros2(Box<ros2::Ros2Export>),
}

impl Exporter {
    /// Starts an export to `path` of the logs `inputs`: checks that `path` is neither one of
    /// them nor an existing fopd log (unless `force`), then creates the temporary file it
    /// writes (see the module docs).
    pub fn create(
        format: ExportFormat,
        path: &Path,
        inputs: &[PathBuf],
        force: bool,
    ) -> Result<Exporter, ExportError> {
        check_output(path, inputs, force)?;
        Ok(match format {
            ExportFormat::Csv => Exporter::Table(table::TableExport::create(path, true)?),
            ExportFormat::Jsonl => Exporter::Table(table::TableExport::create(path, false)?),
            ExportFormat::Ros2 => Exporter::Ros2(Box::new(ros2::Ros2Export::create(path)?)),
        })
    }

    /// The output file.
    pub fn path(&self) -> &Path {
        match self {
            Exporter::Table(t) => t.path(),
            Exporter::Ros2(b) => b.path(),
        }
    }

    /// Takes one logged request and its logged response (if any), in log order.
    pub fn record(&mut self, q: &LogRequest, r: Option<&LogResponse>) -> Result<(), ExportError> {
        match self {
            Exporter::Table(t) => t.record(q, r),
            Exporter::Ros2(b) => b.record(q, r),
        }
    }

    /// Writes everything out, syncs it and moves it into place.
    pub fn finish(self) -> Result<ExportSummary, ExportError> {
        match self {
            Exporter::Table(t) => t.finish(),
            Exporter::Ros2(b) => b.finish(),
        }
    }
}

fn io_error(path: &Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io {
        path: path.to_path_buf(),
        source,
    }
}
