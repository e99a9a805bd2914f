//! `fop check CORPUS.jsonl…`: solve every corpus line and compare with its reference.
//!
//! A corpus line is `{"problem": {...}, "reference": {...}}` (`docs/problem-format.md`).
//! Agreement: reference `optimal` with value v needs status optimal and
//! lower_bound − 1e-9·|v| ≤ v ≤ value + 1e-9·|v| (the certified interval, allowing the
//! reference's roundoff); reference `infeasible` needs status infeasible. The force-closure
//! and worst-case references belong to FOP families and are checked with `fop::family`
//! ([`judge_family`]); the table counts them in a column of their own as well. The Newton
//! step and time distributions are over the single-FOP lines only.

use std::process::ExitCode;

use fop_models::format::{ProblemFile, read_problems};
use fop_models::result::SolveRecord;
use serde_json::Value;

use crate::common::{
    EXIT_FAILED, EXIT_INPUT, EXIT_OK, ToleranceArgs, exit, read_input, solve_file,
};

/// Relative slack granted to a reference value for its own roundoff.
const REFERENCE_SLACK: f64 = 1e-9;

/// Arguments of `fop check`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Corpus files (JSON Lines of `{"problem": …, "reference": …}`).
    #[arg(required = true)]
    pub files: Vec<String>,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
}

/// A reference answer.
#[derive(Clone, Debug, PartialEq)]
enum Reference {
    /// `{"status": "optimal", "value": v}`.
    Optimal(f64),
    /// `{"status": "infeasible"}`.
    Infeasible,
    /// `{"force_closure": bool, "closure_measure": G}` (G only when closure holds).
    ForceClosure { closure: bool, measure: Option<f64> },
    /// `{"worst_case": v}` over the problem's `wrench_box`.
    WorstCase(f64),
}

/// How one line came out.
#[derive(Clone, Debug, PartialEq)]
enum Verdict {
    Agree,
    Disagree(String),
    /// Could not be solved (setup error, iteration limit, numerical trouble).
    Error(String),
}

fn parse_reference(v: Option<&Value>) -> Result<Reference, String> {
    let v = v.ok_or("missing `reference` (a corpus line is {\"problem\": …, \"reference\": …})")?;
    let obj = v.as_object().ok_or("reference: must be a JSON object")?;
    let num = |k: &str| -> Result<f64, String> {
        obj.get(k)
            .and_then(Value::as_f64)
            .ok_or(format!("reference.{k}: must be a number"))
    };
    if let Some(s) = obj.get("status") {
        return match s.as_str() {
            Some("optimal") => Ok(Reference::Optimal(num("value")?)),
            Some("infeasible") => Ok(Reference::Infeasible),
            _ => Err(format!("reference.status: unknown status {s}")),
        };
    }
    if let Some(c) = obj.get("force_closure") {
        let closure = c
            .as_bool()
            .ok_or("reference.force_closure: must be true or false")?;
        let measure = if closure {
            Some(num("closure_measure")?)
        } else {
            None
        };
        return Ok(Reference::ForceClosure { closure, measure });
    }
    if obj.contains_key("worst_case") {
        return Ok(Reference::WorstCase(num("worst_case")?));
    }
    Err("reference: expected `status`, `force_closure` or `worst_case`".to_string())
}

/// Solves a line with a plain FOP reference and compares.
fn judge_fop(
    file: &ProblemFile,
    reference: &Reference,
    settings: &fop::Settings,
) -> (Verdict, SolveRecord) {
    let r = solve_file(file, settings, None);
    let verdict = match (reference, r.outcome) {
        (_, "error") => Verdict::Error(r.error.clone().unwrap_or_default()),
        (Reference::Infeasible, "infeasible") => Verdict::Agree,
        (Reference::Optimal(v), "optimal") => {
            let slack = REFERENCE_SLACK * v.abs();
            let (lo, hi) = (
                r.lower_bound.unwrap_or(f64::NAN),
                r.value.unwrap_or(f64::NAN),
            );
            if lo - slack <= *v && *v <= hi + slack {
                Verdict::Agree
            } else {
                Verdict::Disagree(format!("reference {v} outside [{lo}, {hi}]"))
            }
        }
        (Reference::Optimal(v), got) => {
            Verdict::Disagree(format!("reference optimal {v}, got {got}"))
        }
        (_, got) => Verdict::Disagree(format!(
            "reference infeasible, got {got} (value {:?})",
            r.value
        )),
    };
    (verdict, r)
}

/// Checks a family reference with `fop::family`: force closure with the 12 unit wrenches
/// about the global origin (the corpus definition of G), or the worst case over the
/// problem's `wrench_box`. Agreement: the same verdict, and the reference G or worst case
/// inside the certified interval with the same slack as [`judge_fop`].
fn judge_family(file: &ProblemFile, reference: &Reference, settings: &fop::Settings) -> Verdict {
    use fop::family::{BoxOptions, ClosureOptions, Verdict as Closure, WrenchBox};
    let problem = file.to_problem();
    let inside = |v: f64, lo: f64, hi: f64, what: &str| {
        let slack = REFERENCE_SLACK * v.abs();
        if lo - slack <= v && v <= hi + slack {
            Verdict::Agree
        } else {
            Verdict::Disagree(format!("reference {what} {v} outside [{lo}, {hi}]"))
        }
    };
    match *reference {
        Reference::ForceClosure { closure, measure } => {
            let r =
                match fop::family::force_closure(&problem, *settings, &ClosureOptions::default()) {
                    Ok(r) => r,
                    Err(e) => return Verdict::Error(format!("setup: {e}")),
                };
            match (r.verdict, closure, measure) {
                (Closure::Undecided, _, _) => Verdict::Error("force closure undecided".to_string()),
                (Closure::Closure, true, Some(g)) => {
                    inside(g, r.measure_lower, r.measure, "closure measure")
                }
                (Closure::NoClosure, false, _) => Verdict::Agree,
                (v, _, _) => {
                    Verdict::Disagree(format!("reference force_closure {closure}, got {v:?}"))
                }
            }
        }
        Reference::WorstCase(v) => {
            let Some(b) = &file.wrench_box else {
                return Verdict::Error(
                    "worst_case reference but the problem has no wrench_box".to_string(),
                );
            };
            let bx = WrenchBox {
                lower: b.lower,
                upper: b.upper,
            };
            let wc = fop::Solver::new(&problem, *settings)
                .and_then(|mut s| fop::family::worst_case(&mut s, &bx, &BoxOptions::default()));
            match wc {
                Err(e) => Verdict::Error(format!("setup: {e}")),
                Ok(w) if w.status == fop::Status::Optimal => {
                    inside(v, w.lower_bound, w.value, "worst case")
                }
                Ok(w) if w.status.is_infeasible() => {
                    Verdict::Disagree(format!("reference worst case {v}, got infeasible"))
                }
                Ok(w) => Verdict::Error(format!(
                    "worst case stopped with status {}",
                    w.status.name()
                )),
            }
        }
        _ => unreachable!("judge_family is called for family references only"),
    }
}

/// Per-file tallies and distributions.
#[derive(Default)]
struct Tally {
    lines: usize,
    agree: usize,
    disagree: usize,
    errors: usize,
    family: usize,
    unreadable: usize,
    steps: Vec<f64>,
    times_us: Vec<f64>,
}

/// Runs `fop check`.
pub fn run(args: Args) -> ExitCode {
    let settings = args.tolerances.settings();
    let mut code = EXIT_OK;
    let mut rows = Vec::new();
    for path in &args.files {
        let mut t = Tally::default();
        match read_input(path) {
            Err(e) => {
                eprintln!("fop check: {e}");
                code = EXIT_INPUT;
                continue;
            }
            Ok(text) => {
                let entries = read_problems(&text);
                if entries.is_empty() {
                    eprintln!("fop check: {path}: no corpus line in the input");
                    code = EXIT_INPUT;
                }
                for e in entries {
                    t.lines += 1;
                    let outcome = e.problem.map_err(|err| err.to_string()).and_then(|p| {
                        parse_reference(e.reference.as_ref())
                            .map(|r| (p, r))
                            .map_err(|m| format!("line {}: {m}", e.line))
                    });
                    let (file, reference) = match outcome {
                        Ok(x) => x,
                        Err(m) => {
                            eprintln!("fop check: {path}: {m}");
                            t.unreadable += 1;
                            continue;
                        }
                    };
                    let verdict = match reference {
                        Reference::Optimal(_) | Reference::Infeasible => {
                            let (v, r) = judge_fop(&file, &reference, &settings);
                            if let Some(s) = r.newton_steps {
                                t.steps.push(f64::from(s));
                            }
                            if let Some(us) = r.solve_time_us {
                                t.times_us.push(us);
                            }
                            v
                        }
                        _ => {
                            t.family += 1;
                            judge_family(&file, &reference, &settings)
                        }
                    };
                    let name = file.name.as_deref().unwrap_or("");
                    match verdict {
                        Verdict::Agree => t.agree += 1,
                        Verdict::Disagree(m) => {
                            println!("DISAGREE {path}:{} {name}: {m}", e.line);
                            t.disagree += 1;
                        }
                        Verdict::Error(m) => {
                            println!("ERROR    {path}:{} {name}: {m}", e.line);
                            t.errors += 1;
                        }
                    }
                }
            }
        }
        if t.unreadable > 0 {
            code = EXIT_INPUT;
        } else if (t.disagree > 0 || t.errors > 0) && code == EXIT_OK {
            code = EXIT_FAILED;
        }
        rows.push((path.clone(), t));
    }
    print_table(&rows, &settings);
    exit(code)
}

/// The q-quantile (nearest rank) of sorted data.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[k - 1]
}

fn print_table(rows: &[(String, Tally)], settings: &fop::Settings) {
    println!(
        "rel_tol {:e}, abs_tol {:e}; agree = status matches and reference in [lower_bound, value] (±{REFERENCE_SLACK:e}·|ref|)",
        settings.rel_tol, settings.abs_tol
    );
    println!(
        "{:<28} {:>6} {:>6} {:>8} {:>6} {:>10} {:>10} | {:>29} | {:>27}",
        "file",
        "lines",
        "agree",
        "disagree",
        "errors",
        "unreadable",
        "family*",
        "newton min/med/p99/max (mean)",
        "time us med/p99/max (mean)"
    );
    for (path, t) in rows {
        let file = std::path::Path::new(path)
            .file_name()
            .map_or(path.clone(), |f| f.to_string_lossy().into_owned());
        let mut steps = t.steps.clone();
        steps.sort_by(f64::total_cmp);
        let mut times = t.times_us.clone();
        times.sort_by(f64::total_cmp);
        let dist = |d: &[f64], w: usize, prec: usize| -> String {
            if d.is_empty() {
                return "-".to_string();
            }
            let mean = d.iter().sum::<f64>() / d.len() as f64;
            let q = |x: f64| format!("{:.*}", prec, quantile(d, x));
            let (a, b, c) = (q(0.5), q(0.99), q(1.0));
            let lead = if w == 4 {
                format!("{}/", q(0.0))
            } else {
                String::new()
            };
            format!("{lead}{a}/{b}/{c} ({mean:.1})")
        };
        println!(
            "{:<28} {:>6} {:>6} {:>8} {:>6} {:>10} {:>10} | {:>29} | {:>27}",
            file,
            t.lines,
            t.agree,
            t.disagree,
            t.errors,
            t.unreadable,
            t.family,
            dist(&steps, 4, 0),
            dist(&times, 3, 1),
        );
    }
    println!(
        "* family: lines with a force-closure or worst-case reference, checked with fop::family (counted in agree/disagree/errors, not in the Newton/time columns)"
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn references_parse() {
        let p = |s: &str| parse_reference(Some(&serde_json::from_str(s).unwrap()));
        assert_eq!(
            p(r#"{"status": "optimal", "value": 2.5}"#),
            Ok(Reference::Optimal(2.5))
        );
        assert_eq!(p(r#"{"status": "infeasible"}"#), Ok(Reference::Infeasible));
        assert_eq!(
            p(r#"{"force_closure": true, "closure_measure": 3}"#),
            Ok(Reference::ForceClosure {
                closure: true,
                measure: Some(3.0)
            })
        );
        assert_eq!(
            p(r#"{"force_closure": false}"#),
            Ok(Reference::ForceClosure {
                closure: false,
                measure: None
            })
        );
        assert_eq!(p(r#"{"worst_case": 1.5}"#), Ok(Reference::WorstCase(1.5)));
        assert!(p(r#"{"status": "maybe"}"#).is_err());
        assert!(p(r#"{"status": "optimal"}"#).is_err());
        assert!(parse_reference(None).is_err());
    }

    #[test]
    fn quantiles_use_nearest_rank() {
        let d = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&d, 0.0), 1.0);
        assert_eq!(quantile(&d, 0.5), 2.0);
        assert_eq!(quantile(&d, 1.0), 4.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
