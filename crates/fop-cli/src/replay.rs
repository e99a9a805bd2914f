//! `fop replay LOG.mcap…`: re-solve every request of an fopd MCAP log with the current
//! library and report differences, Newton steps and solve times. The logic lives in
//! `fopd::replay`; this module only parses arguments and prints.
//!
//! Exit codes: 0 no mismatch, 1 mismatches found, 2 the log could not be read.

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
    if report.mismatches == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
