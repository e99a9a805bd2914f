//! `fop solve FILE`: one JSON result line per problem (see `fop_models::result`).

use std::io::{BufWriter, Write};
use std::process::ExitCode;

use fop_models::format::{Entry, read_problems};
use fop_models::result::SolveRecord;

use crate::common::{
    EXIT_FAILED, EXIT_INPUT, EXIT_OK, ToleranceArgs, display_name, exit, flush, objective,
    read_input, solve_file, write_line,
};

/// Arguments of `fop solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Problem file: one JSON object or JSON Lines (corpus lines `{"problem": …}` too);
    /// `-` for standard input.
    pub file: String,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
    /// Minimise this objective instead of each problem's own
    /// (max_force, sum_force, sum_squares, max_normal).
    #[arg(long, value_parser = objective)]
    pub objective: Option<fop::Objective>,
}

/// How one document ended, for the exit code.
enum Outcome {
    Solved,
    Failed,
    BadInput(String),
}

/// Solves one document into its JSON result line.
fn solve_entry(entry: &Entry, args: &Args, settings: &fop::Settings) -> (String, Outcome) {
    match &entry.problem {
        Err(e) => {
            let record = SolveRecord::error(None, Some(entry.line), e.to_string());
            (record.to_json_line(), Outcome::BadInput(e.to_string()))
        }
        Ok(file) => {
            let r = match args.objective {
                Some(o) => {
                    let mut file = file.clone();
                    file.objective = Some(o);
                    solve_file(&file, settings, Some(entry.line))
                }
                None => solve_file(file, settings, Some(entry.line)),
            };
            let outcome = if r.status == "error" {
                Outcome::Failed
            } else {
                Outcome::Solved
            };
            (r.to_json_line(), outcome)
        }
    }
}

/// Runs `fop solve`. A malformed document gets an `error` line (and a message on stderr)
/// while the other documents are still solved; the exit code is then 2.
pub fn run(args: Args) -> ExitCode {
    let name = display_name(&args.file).to_string();
    let text = match read_input(&args.file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("fop solve: {e}");
            return exit(EXIT_INPUT);
        }
    };
    let entries = read_problems(&text);
    if entries.is_empty() {
        eprintln!("fop solve: {name}: no problem in the input");
        return exit(EXIT_INPUT);
    }
    let settings = args.tolerances.settings();
    let stdout = std::io::stdout();
    let mut out = BufWriter::with_capacity(1 << 16, stdout.lock());
    // Solve on every core, in contiguous chunks, then write the lines in input order.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = entries.len().div_ceil(threads).max(1);
    let results: Vec<Vec<(String, Outcome)>> = std::thread::scope(|scope| {
        let workers: Vec<_> = entries
            .chunks(chunk)
            .map(|part| {
                scope.spawn(|| {
                    part.iter()
                        .map(|e| solve_entry(e, &args, &settings))
                        .collect()
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().expect("solver threads do not panic"))
            .collect()
    });
    let (mut bad_input, mut failed) = (0usize, 0usize);
    for (line, outcome) in results.into_iter().flatten() {
        match outcome {
            Outcome::BadInput(e) => {
                eprintln!("fop solve: {name}: {e}");
                bad_input += 1;
            }
            Outcome::Failed => failed += 1,
            Outcome::Solved => {}
        }
        if write_line(&mut out, &line).is_err() {
            return exit(EXIT_FAILED);
        }
    }
    if flush(&mut out).is_err() {
        return exit(EXIT_FAILED);
    }
    drop(out);
    if bad_input > 0 {
        exit(EXIT_INPUT)
    } else if failed > 0 {
        let _ = std::io::stderr().write_all(
            format!("fop solve: {failed} problem(s) could not be solved (status \"error\")\n")
                .as_bytes(),
        );
        exit(EXIT_FAILED)
    } else {
        exit(EXIT_OK)
    }
}
