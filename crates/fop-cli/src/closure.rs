//! `fop closure FILE`: force closure and the closure measure G of each problem's contacts
//! (`fop::family::force_closure`; the problem's wrench is ignored).
//!
//! One JSON line per problem: `force_closure`, `closure_measure` (G, null without closure),
//! its certified lower end, the work done, and without closure the unit wrench that cannot be
//! resisted with its eq. (19) certificate v.

use std::io::BufWriter;
use std::process::ExitCode;

use fop::family::{ClosureOptions, Origin, UnitWrenches, Verdict, force_closure};
use fop_models::format::read_problems;
use serde_json::{Value, json};

use crate::common::{
    EXIT_FAILED, EXIT_INPUT, EXIT_OK, ToleranceArgs, display_name, exit, flush, read_input,
    write_line,
};

/// Arguments of `fop closure`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Problem file: one JSON object or JSON Lines (corpus lines too); `-` for standard input.
    pub file: String,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
    /// Use the 7 simplex unit wrenches instead of the 12 axes ±e_k.
    #[arg(long)]
    pub simplex: bool,
    /// Take unit torques about the contacts' centroid instead of the global origin.
    #[arg(long)]
    pub centroid: bool,
    /// Threads to spread the unit FOPs over.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Runs `fop closure`.
pub fn run(args: Args) -> ExitCode {
    let name = display_name(&args.file).to_string();
    let text = match read_input(&args.file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("fop closure: {e}");
            return exit(EXIT_INPUT);
        }
    };
    let entries = read_problems(&text);
    if entries.is_empty() {
        eprintln!("fop closure: {name}: no problem in the input");
        return exit(EXIT_INPUT);
    }
    let settings = args.tolerances.settings();
    let opts = ClosureOptions {
        wrenches: if args.simplex {
            UnitWrenches::Simplex
        } else {
            UnitWrenches::Axes
        },
        origin: if args.centroid {
            Origin::Centroid
        } else {
            Origin::Global
        },
        threads: args.threads.max(1),
        ..ClosureOptions::default()
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    let (mut bad_input, mut failed) = (0usize, 0usize);
    for entry in entries {
        let line = match entry.problem {
            Err(e) => {
                eprintln!("fop closure: {name}: {e}");
                bad_input += 1;
                json!({"line": entry.line, "status": "error", "error": e.to_string()})
            }
            Ok(file) => match force_closure(&file.to_problem(), settings, &opts) {
                Err(e) => {
                    eprintln!("fop closure: {name}:{}: {e}", entry.line);
                    failed += 1;
                    json!({"name": file.name, "line": entry.line, "status": "error", "error": e.to_string()})
                }
                Ok(r) => {
                    if r.verdict == Verdict::Undecided {
                        failed += 1;
                    }
                    let verdict = match r.verdict {
                        Verdict::Closure => json!(true),
                        Verdict::NoClosure => json!(false),
                        Verdict::Undecided => Value::Null,
                    };
                    let failure = r.failure.as_ref().map(|f| {
                        json!({
                            "unit": f.unit,
                            "wrench": f.wrench,
                            "certificate": f.certificate,
                        })
                    });
                    json!({
                        "name": file.name,
                        "line": entry.line,
                        "force_closure": verdict,
                        "closure_measure": num(r.measure),
                        "closure_measure_lower": num(r.measure_lower),
                        "origin": r.origin,
                        "unit_wrenches": r.wrenches.len(),
                        "fops": r.stats.fops,
                        "newton_steps": r.stats.newton_steps,
                        "failure": failure,
                    })
                }
            },
        };
        if write_line(&mut out, &line.to_string()).is_err() {
            return exit(EXIT_FAILED);
        }
    }
    if flush(&mut out).is_err() {
        return exit(EXIT_FAILED);
    }
    if bad_input > 0 {
        exit(EXIT_INPUT)
    } else if failed > 0 {
        eprintln!("fop closure: {failed} problem(s) could not be decided");
        exit(EXIT_FAILED)
    } else {
        exit(EXIT_OK)
    }
}
