//! `fop worst-case FILE`: the worst case of each problem over its `wrench_box`
//! (`fop::family::worst_case`: centre + 64 vertices, warm start, primal short-circuit).
//!
//! One JSON line per problem: `status`, `worst_case` (null when some vertex cannot be held),
//! its certified lower end, the worst `vertex` and its number, and the work done.

use std::io::BufWriter;
use std::process::ExitCode;

use fop::family::{BoxOptions, CENTRE, WrenchBox, worst_case};
use fop_models::format::read_problems;
use serde_json::{Value, json};

use crate::common::{
    EXIT_FAILED, EXIT_INPUT, EXIT_OK, ToleranceArgs, display_name, exit, flush, read_input,
    write_line,
};

/// Arguments of `fop worst-case`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Problem file: one JSON object or JSON Lines (corpus lines too); `-` for standard input.
    pub file: String,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
    /// For problems without `wrench_box`: use the box ±FRACTION·|w_k| around the wrench.
    #[arg(long)]
    pub fraction: Option<f64>,
    /// Solve every vertex cold.
    #[arg(long)]
    pub no_warm_start: bool,
    /// Solve every vertex to optimality (no primal short-circuit).
    #[arg(long)]
    pub no_short_circuit: bool,
    /// Threads to spread the vertices over.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// Runs `fop worst-case`.
pub fn run(args: Args) -> ExitCode {
    let name = display_name(&args.file).to_string();
    let text = match read_input(&args.file) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("fop worst-case: {e}");
            return exit(EXIT_INPUT);
        }
    };
    let entries = read_problems(&text);
    if entries.is_empty() {
        eprintln!("fop worst-case: {name}: no problem in the input");
        return exit(EXIT_INPUT);
    }
    let settings = args.tolerances.settings();
    let opts = BoxOptions {
        warm_start: !args.no_warm_start,
        short_circuit: !args.no_short_circuit,
        threads: args.threads.max(1),
        ..BoxOptions::default()
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    let (mut bad_input, mut failed) = (0usize, 0usize);
    for entry in entries {
        let line = match entry.problem {
            Err(e) => {
                eprintln!("fop worst-case: {name}: {e}");
                bad_input += 1;
                json!({"line": entry.line, "status": "error", "error": e.to_string()})
            }
            Ok(file) => {
                let bx = match (&file.wrench_box, args.fraction) {
                    (Some(b), _) => Some(WrenchBox {
                        lower: b.lower,
                        upper: b.upper,
                    }),
                    (None, Some(f)) => Some(WrenchBox::around(&file.wrench, f)),
                    (None, None) => None,
                };
                let result = match bx {
                    None => Err("problem has no wrench_box (pass --fraction)".to_string()),
                    Some(bx) => fop::Solver::new(&file.to_problem(), settings)
                        .and_then(|mut s| worst_case(&mut s, &bx, &opts))
                        .map_err(|e| e.to_string()),
                };
                match result {
                    Err(e) => {
                        eprintln!("fop worst-case: {name}:{}: {e}", entry.line);
                        failed += 1;
                        json!({"name": file.name, "line": entry.line, "status": "error", "error": e})
                    }
                    Ok(w) => {
                        if !(w.status == fop::Status::Optimal || w.status.is_infeasible()) {
                            failed += 1;
                        }
                        let index = w.vertex_index.map(|b| {
                            if b == CENTRE {
                                json!("centre")
                            } else {
                                json!(b)
                            }
                        });
                        json!({
                            "name": file.name,
                            "line": entry.line,
                            "status": w.status.name(),
                            "worst_case": num(w.value),
                            "lower_bound": num(w.lower_bound),
                            "vertex": w.vertex,
                            "vertex_index": index,
                            "fops": w.stats.fops,
                            "newton_steps": w.stats.newton_steps,
                            "short_circuited": w.stats.short_circuited,
                        })
                    }
                }
            }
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
        eprintln!("fop worst-case: {failed} problem(s) could not be decided");
        exit(EXIT_FAILED)
    } else {
        exit(EXIT_OK)
    }
}
