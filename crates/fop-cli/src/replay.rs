//! `fop replay LOG.mcap…`: re-solve every request of an fopd MCAP log with the current
//! library and report differences, Newton steps and solve times. The logic lives in
//! `fop_log::replay` (which checks every request with the daemon's own validation); this
//! module only parses arguments and prints.
//!
//! Every file is checked (lengths, chunk CRCs, LZ4 checksums, data and summary section
//! CRCs) and reported as complete, in progress, cut off (with the last good record's time) or
//! corrupt (with the byte offset); only intact records are replayed.
//!
//! `--export FORMAT OUT` also writes what the log holds, one entry per answer of the solver
//! (each `solve` request and the first solve of each `register`, column `kind`):
//! `csv` or `jsonl` (a table of time, session, status, value, lower bound, steps, solve time,
//! wrench and per-contact forces; see `fop_log::export::table`) or `ros2` (a ROS 2 MCAP bag
//! with `geometry_msgs/msg/WrenchStamped`, `visualization_msgs/msg/MarkerArray` and `/tf`;
//! see `fop_log::export::ros2`). The export holds the logged values; the exit code is the
//! replay's. OUT is written to a temporary file beside it and renamed over it only when the
//! export is complete; an OUT that is one of the logs, or any existing fopd log, is refused
//! (exit 2) unless `--force` is given (`fop replay --export csv a.mcap b.mcap`, as a shell
//! expands `*.mcap`, would otherwise turn the log `a.mcap` into CSV). A failed export, or
//! one of a file that holds no intact request at all, exits 2 and leaves OUT as it was.
//!
//! Exit codes, the first that applies:
//! - 2: a file could not be read at all, or holds no fopd request, or the command line is bad;
//! - 4: a file is corrupt (replayed up to the corruption);
//! - 1: a replayed answer differs from the logged one;
//! - 3: a file is cut off or still being written (replayed up to its last intact chunk);
//! - 0: every file is complete and every answer agrees.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use fop_log::export::{ExportFormat, Exporter};
use fop_log::replay::{ReplayOptions, ReplayReport, format_report, replay_files_with};

use crate::common::non_negative_f64;

/// Arguments of `fop replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MCAP files written by fopd (rotated files of one run: oldest first).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Allowed relative difference of the objective value (finite, >= 0).
    #[arg(long, default_value_t = ReplayOptions::default().rel_tol, value_parser = non_negative_f64)]
    pub rel_tol: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write the logged solves to OUT as FORMAT: csv, jsonl or ros2 (a ROS 2 MCAP bag).
    #[arg(long, num_args = 2, value_names = ["FORMAT", "OUT"])]
    pub export: Option<Vec<String>>,
    /// Let --export replace OUT even if it is one of the logs or another fopd log.
    #[arg(long)]
    pub force: bool,
}

/// Runs `fop replay`.
pub fn run(args: Args) -> ExitCode {
    let opts = ReplayOptions {
        rel_tol: args.rel_tol,
        ..ReplayOptions::default()
    };
    let mut exporter = match args.export.as_deref() {
        None => None,
        Some([format, out]) => {
            let Some(f) = ExportFormat::from_name(format) else {
                eprintln!("fop replay: unknown export format {format:?} (csv, jsonl or ros2)");
                return ExitCode::from(2);
            };
            match Exporter::create(f, &PathBuf::from(out), &args.files, args.force) {
                Ok(x) => Some(x),
                Err(e) => {
                    eprintln!("fop replay: {e}");
                    return ExitCode::from(2);
                }
            }
        }
        Some(_) => unreachable!("clap takes exactly two values"),
    };
    let report = match replay_files_with(&args.files, &opts, exporter.as_mut()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("fop replay: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(x) = exporter {
        // An input with no intact request at all is not a log to export: keep OUT.
        if let Some(f) = report.file_states.iter().find(|f| f.requests == 0) {
            eprintln!(
                "fop replay: --export: {} holds no intact fopd request ({}); {} left as it was",
                f.path.display(),
                f.problem.as_deref().unwrap_or(f.state.describe()),
                x.path().display()
            );
            return ExitCode::from(2);
        }
        match x.finish() {
            Ok(s) => eprintln!(
                "fop replay: exported {} rows ({} register, {} solve) to {}{}",
                s.rows,
                s.registers,
                s.solves,
                s.path.display(),
                if s.messages > 0 {
                    format!(" ({} ROS 2 messages)", s.messages)
                } else {
                    String::new()
                }
            ),
            Err(e) => {
                eprintln!("fop replay: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let text = if args.json {
        match serde_json::to_string_pretty(&report) {
            Ok(s) => s + "\n",
            Err(e) => {
                eprintln!("fop replay: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        format_report(&report)
    };
    // A reader that went away (`fop replay LOG | head -3`) is not an error of the replay;
    // print! would panic on the closed pipe.
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush())
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        eprintln!("fop replay: cannot write the report: {e}");
        return ExitCode::from(2);
    }
    ExitCode::from(exit_code(&report))
}

/// The exit code of a replay that could read its files (see the module docs).
fn exit_code(r: &ReplayReport) -> u8 {
    if r.corrupt {
        4
    } else if r.mismatches > 0 {
        1
    } else if !r.complete {
        3
    } else {
        0
    }
}
