//! clarabel re-solves of the M = 5 max-force lines of `tests/data/grasp-point.jsonl` (the 51
//! lines with 5 contacts and an optimal reference), timed per solve for the side-by-side
//! baseline run (`scripts/bench-baselines.sh`, issue 18).
//!
//! ```text
//! cargo run --release --example clarabel_m5 -- [--rounds 100] [--mode both|update_b|update_ab]
//! ```
//!
//! clarabel 0.11 with the race settings of `fop_workspace::clarabel_ref::settings(1e-6)`
//! (gap tolerances 1e-6 absolute and relative, feasibility 1e-8, presolve off), the SOCP of
//! `clarabel_ref` (friction cones and the max-force magnitude cones). Two modes:
//!
//! - `update_b`: one solver per line, set up before timing; a sample is `update_b` (the
//!   wrench rows of b) + `solve` on that line's own solver. The same operation as
//!   `bench_report`'s "clarabel `update_b` + re-solve", timed per solve.
//! - `update_ab`: one solver for all lines, set up from the first; a sample is `update_A`
//!   (every value of A: the contact matrices and μ) + `update_b` + `solve`, i.e. new problem
//!   data per solve, as the QOCOGEN baseline does. clarabel keeps the equilibration it
//!   computed at setup for the first line.
//!
//! Each mode first solves every line once and checks the value against the reference (relative
//! error ≤ 1e-5, else it exits non-zero), then runs `--rounds` rounds over all lines, forward
//! in even rounds and backward in odd ones, timing every sample with `Instant`. Each mode
//! prints one JSON line: median, mean, p10 and p90 µs per solve over all samples, mean
//! interior-point iterations, the number of lines solved to the reference, the largest
//! relative error.

use std::hint::black_box;
use std::process::ExitCode;
use std::time::Instant;

use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus};
use fop::Problem;
use fop_workspace::arg;
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, Socp, settings};
use fop_workspace::corpus;

/// The race tolerance (fop `--rel-tol 1e-6`).
const TOL: f64 = 1e-6;
/// Largest relative error against the reference accepted as "solved to the reference".
const REF_TOL: f64 = 1e-5;

struct Line {
    name: String,
    problem: Problem,
    reference: f64,
}

/// Per-solve samples in µs → (median, mean, p10, p90).
fn stats(mut t: Vec<f64>) -> (f64, f64, f64, f64) {
    t.sort_by(f64::total_cmp);
    let n = t.len();
    let mean = t.iter().sum::<f64>() / n as f64;
    (t[n / 2], mean, t[n / 10], t[n * 9 / 10])
}

/// Checks answers against the references; (solved to the reference, largest relative
/// error, mean iterations). Prints every miss on stderr.
fn check(lines: &[Line], answers: &[(ClarabelAnswer, u32)], mode: &str) -> (usize, f64, f64) {
    let mut solved = 0;
    let mut worst = 0.0f64;
    for (l, (a, _)) in lines.iter().zip(answers) {
        let err = match a {
            ClarabelAnswer::Optimal(v) => ((v - l.reference) / l.reference).abs(),
            _ => f64::INFINITY,
        };
        worst = worst.max(err);
        if err <= REF_TOL {
            solved += 1;
        } else {
            eprintln!(
                "clarabel {mode}: {}: {a:?}, reference {}",
                l.name, l.reference
            );
        }
    }
    let iters = answers.iter().map(|&(_, i)| f64::from(i)).sum::<f64>() / answers.len() as f64;
    (solved, worst, iters)
}

fn order(round: usize, n: usize) -> impl Iterator<Item = usize> {
    (0..n).map(move |j| {
        if round.is_multiple_of(2) {
            j
        } else {
            n - 1 - j
        }
    })
}

fn answer(s: &DefaultSolver<f64>) -> ClarabelAnswer {
    match s.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            ClarabelAnswer::Optimal(s.solution.obj_val)
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            ClarabelAnswer::Infeasible
        }
        other => ClarabelAnswer::Failed(other),
    }
}

fn print(mode: &str, lines: &[Line], rounds: usize, t: Vec<f64>, checked: (usize, f64, f64)) {
    let samples = t.len();
    let (median, mean, p10, p90) = stats(t);
    let (solved, worst, iters) = checked;
    println!(
        "{{\"solver\":\"clarabel\",\"mode\":\"{mode}\",\"problems\":{},\"rounds\":{rounds},\
         \"samples\":{samples},\"median_us\":{median:.4},\"mean_us\":{mean:.4},\
         \"p10_us\":{p10:.4},\"p90_us\":{p90:.4},\"mean_iters\":{iters:.3},\
         \"solved\":{solved},\"max_rel_err\":{worst:.3e}}}",
        lines.len()
    );
}

/// One solver per line; a sample is `update_b` + `solve`.
fn update_b(lines: &[Line], rounds: usize) -> usize {
    let mut solvers: Vec<ClarabelFop> = lines
        .iter()
        .map(|l| ClarabelFop::new(&l.problem, settings(TOL)))
        .collect();
    let answers: Vec<(ClarabelAnswer, u32)> = solvers
        .iter_mut()
        .map(|c| (c.solve(), c.solver.info.iterations))
        .collect();
    let checked = check(lines, &answers, "update_b");
    let mut t = Vec::with_capacity(rounds * lines.len());
    for r in 0..rounds {
        for k in order(r, lines.len()) {
            let (c, p) = (&mut solvers[k], &lines[k].problem);
            let start = Instant::now();
            c.set_wrench(&p.wrench);
            black_box(c.solve());
            t.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    print("update_b", lines, rounds, t, checked);
    lines.len() - checked.0
}

/// One solver for every line; a sample is `update_A` + `update_b` + `solve`.
fn update_ab(lines: &[Line], rounds: usize) -> usize {
    let data: Vec<Socp> = lines.iter().map(|l| Socp::new(&l.problem)).collect();
    let d0 = &data[0];
    for (l, d) in lines.iter().zip(&data) {
        assert!(
            d.a.colptr == d0.a.colptr && d.a.rowval == d0.a.rowval && d.cones == d0.cones,
            "{}: not the first line's sparsity",
            l.name
        );
    }
    let mut s = DefaultSolver::new(&d0.p, &d0.q, &d0.a, &d0.b, &d0.cones, settings(TOL))
        .expect("clarabel accepts the FOP");
    let run = |s: &mut DefaultSolver<f64>, d: &Socp| {
        s.update_A(&d.a.nzval).expect("update_A with presolve off");
        s.update_b(&d.b).expect("update_b with presolve off");
        s.solve();
    };
    let answers: Vec<(ClarabelAnswer, u32)> = data
        .iter()
        .map(|d| {
            run(&mut s, d);
            (answer(&s), s.info.iterations)
        })
        .collect();
    let checked = check(lines, &answers, "update_ab");
    let mut t = Vec::with_capacity(rounds * lines.len());
    for r in 0..rounds {
        for k in order(r, lines.len()) {
            let start = Instant::now();
            run(&mut s, &data[k]);
            black_box(s.solution.obj_val);
            t.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    print("update_ab", lines, rounds, t, checked);
    lines.len() - checked.0
}

fn main() -> ExitCode {
    let rounds = arg::<usize>("--rounds", 100).max(1);
    let mode = arg::<String>("--mode", "both".to_string());
    // Names repeat in the corpus: NAME:LINE (its line number; the file has no blank lines),
    // as scripts/qocogen names them.
    let lines: Vec<Line> = corpus::load("grasp-point.jsonl")
        .into_iter()
        .enumerate()
        .filter(|(_, c)| c.problem.contacts.len() == 5 && c.status() == Some("optimal"))
        .map(|(i, c)| Line {
            reference: c.value().expect("an optimal reference has a value"),
            name: format!("{}:{}", c.name, i + 1),
            problem: c.problem,
        })
        .collect();
    let missed = match mode.as_str() {
        "update_b" => update_b(&lines, rounds),
        "update_ab" => update_ab(&lines, rounds),
        "both" => update_b(&lines, rounds) + update_ab(&lines, rounds),
        other => {
            eprintln!("--mode {other}: update_b, update_ab or both");
            return ExitCode::from(2);
        }
    };
    if missed > 0 {
        eprintln!("clarabel: {missed} answers differ from the reference by more than {REF_TOL:e}");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
