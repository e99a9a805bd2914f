//! What the subcommands share: exit codes, reading input, solver flags, solving one problem.

use std::io::{self, Read, Write};
use std::process::ExitCode;
use std::time::Instant;

use fop_models::format::ProblemFile;
use fop_models::result::SolveRecord;

/// Everything solved (infeasible is a valid answer) or agreed.
pub const EXIT_OK: u8 = 0;
/// Some problem errored, or (check) disagreed with its reference.
pub const EXIT_FAILED: u8 = 1;
/// The input could not be read or parsed.
pub const EXIT_INPUT: u8 = 2;

/// Solver tolerance flags.
#[derive(clap::Args, Debug, Clone)]
pub struct ToleranceArgs {
    /// Relative gap (value − lower_bound)/lower_bound at which a solve stops.
    #[arg(long, default_value_t = fop::Settings::default().rel_tol, value_parser = positive_f64)]
    pub rel_tol: f64,
    /// Absolute gap value − lower_bound at which a solve stops.
    #[arg(long, default_value_t = fop::Settings::default().abs_tol, value_parser = positive_f64)]
    pub abs_tol: f64,
    /// Interior-point method: auto (primal–dual for cold solves, the paper's barrier method
    /// for warm starts), primal-dual, or barrier.
    #[arg(long, default_value = "auto", value_parser = method)]
    pub method: fop::Method,
}

impl ToleranceArgs {
    /// Solver settings with these tolerances.
    pub fn settings(&self) -> fop::Settings {
        fop::Settings {
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol,
            method: self.method,
            ..fop::Settings::default()
        }
    }
}

/// clap parser for a finite positive number.
pub fn positive_f64(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(format!("must be a finite number > 0, got {s}"))
    }
}

/// clap parser for a finite number >= 0.
pub fn non_negative_f64(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("must be a finite number >= 0, got {s}"))
    }
}

/// clap parser for a method name.
pub fn method(s: &str) -> Result<fop::Method, String> {
    fop::Method::from_name(s)
        .ok_or_else(|| format!("unknown method `{s}` (expected auto, primal-dual or barrier)"))
}

/// clap parser for an objective name.
pub fn objective(s: &str) -> Result<fop::Objective, String> {
    fop::Objective::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = fop::Objective::ALL.iter().map(|o| o.name()).collect();
        format!(
            "unknown objective `{s}` (expected one of {})",
            names.join(", ")
        )
    })
}

/// The longest input the whole-file commands (`check`, `closure`, `worst-case`) read; `fop
/// solve` streams and has no total limit.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// The whole text of `path`, or of standard input for `-`, at most [`MAX_INPUT_BYTES`].
pub fn read_input(path: &str) -> Result<String, String> {
    let mut bytes = Vec::new();
    let read = if path == "-" {
        io::stdin()
            .take(MAX_INPUT_BYTES + 1)
            .read_to_end(&mut bytes)
    } else {
        std::fs::File::open(path).and_then(|f| f.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes))
    };
    read.map_err(|e| format!("{}: {e}", display_name(path)))?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(format!(
            "{}: longer than {} MB (split it, or stream it through `fop solve`)",
            display_name(path),
            MAX_INPUT_BYTES >> 20
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "{}: not UTF-8 text (invalid byte at offset {})",
            display_name(path),
            e.utf8_error().valid_up_to()
        )
    })
}

/// How to name an input in messages.
pub fn display_name(path: &str) -> &str {
    if path == "-" { "<stdin>" } else { path }
}

/// Solves one problem document and makes its result record: setup errors become an
/// `error` record naming the field; the time covers setup and solve.
pub fn solve_file(
    file: &ProblemFile,
    settings: &fop::Settings,
    line: Option<usize>,
) -> SolveRecord {
    let problem = file.to_problem();
    let start = Instant::now();
    let mut solver = match fop::Solver::new(&problem, *settings) {
        Ok(s) => s,
        Err(e) => return SolveRecord::error(file.name.clone(), line, format!("setup: {e}")),
    };
    let sol = solver.solve();
    let us = start.elapsed().as_secs_f64() * 1e6;
    SolveRecord::from_solution(file.name.clone(), line, problem.objective, sol, us)
}

/// Writes `text` and a newline; `Err` means stop writing (the reader went away or the
/// output failed; the message has been printed unless it was a closed pipe).
pub fn write_line(out: &mut impl Write, text: &str) -> Result<(), ()> {
    let r = out
        .write_all(text.as_bytes())
        .and_then(|()| out.write_all(b"\n"));
    r.map_err(|e| report_write_error(&e))
}

/// Flushes the output, like [`write_line`].
pub fn flush(out: &mut impl Write) -> Result<(), ()> {
    out.flush().map_err(|e| report_write_error(&e))
}

fn report_write_error(e: &io::Error) {
    if e.kind() != io::ErrorKind::BrokenPipe {
        eprintln!("fop: cannot write output: {e}");
    }
}

/// An exit code from one of the constants.
pub fn exit(code: u8) -> ExitCode {
    ExitCode::from(code)
}
