//! `fop replay LOG.mcap…`: re-solve every request of an fopd MCAP log with the current
//! library and report differences, Newton steps and solve times. The logic lives in
//! `fopd::replay`; this module only parses arguments and prints.
//!
//! Every file is checked (lengths, chunk CRCs, LZ4 checksums, data and summary section
//! CRCs) and reported as complete, in progress, cut off (with the last good record's time) or
//! corrupt (with the byte offset); only intact records are replayed.
//!
//! Exit codes, the first that applies:
//! - 2: a file could not be read at all, or holds no fopd request, or the command line is bad;
//! - 4: a file is corrupt (replayed up to the corruption);
//! - 1: a replayed answer differs from the logged one;
//! - 3: a file is cut off or still being written (replayed up to its last intact chunk);
//! - 0: every file is complete and every answer agrees.

use std::path::PathBuf;
use std::process::ExitCode;

use fopd::replay::{ReplayOptions, format_report, replay_files};

/// Arguments of `fop replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MCAP files written by fopd (rotated files of one run: oldest first).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Allowed relative difference of the objective value.
    #[arg(long, default_value_t = ReplayOptions::default().rel_tol)]
    pub rel_tol: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `fop replay`.
pub fn run(args: Args) -> ExitCode {
    let opts = ReplayOptions {
        rel_tol: args.rel_tol,
        ..ReplayOptions::default()
    };
    let report = match replay_files(&args.files, &opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("fop replay: {e}");
            return ExitCode::from(2);
        }
    };
    if args.json {
        match serde_json::to_string_pretty(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("fop replay: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        print!("{}", format_report(&report));
    }
    ExitCode::from(exit_code(&report))
}

/// The exit code of a replay that could read its files (see the module docs).
fn exit_code(r: &fopd::replay::ReplayReport) -> u8 {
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
