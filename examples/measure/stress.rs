//! Robustness run over the seeded stream of `fop_workspace::stress`: every problem solved at
//! each tolerance, statuses tallied, every answer checked independently
//! (`fop_workspace::check::verify_solution`), every undecided or failing solve listed.
//! Usage: cargo run --release --example stress -- [--count 1000000] [--seed 1] [--method auto]
//! Tolerances 1e-3 and 1e-6; all cores. `--only INDEX` solves that one problem of the stream
//! and prints it as a problem file line (to study a listed case with `fop solve`).
use std::collections::BTreeMap;
use std::sync::Mutex;

use fop::{Method, Objective, Problem, Settings, Solution, Solver, Status};
use fop_workspace::check::verify_solution;
use fop_workspace::{arg, stress};

fn main() {
    let count: u64 = arg("--count", 100_000);
    let seed: u64 = arg("--seed", 1);
    let method = Method::from_name(&arg("--method", "auto".to_string())).expect("method");
    let only: u64 = arg("--only", u64::MAX);
    if only != u64::MAX {
        return solve_one(seed, only, method);
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    let tally = Mutex::new(BTreeMap::<(String, &'static str), u64>::new());
    let iters = Mutex::new(BTreeMap::<(String, u32), u64>::new());
    let bad = Mutex::new(Vec::new());
    let t0 = std::time::Instant::now();
    std::thread::scope(|s| {
        for t in 0..threads {
            let (tally, iters, bad) = (&tally, &iters, &bad);
            s.spawn(move || {
                let mut local = BTreeMap::<(String, &'static str), u64>::new();
                let mut local_it = BTreeMap::<(String, u32), u64>::new();
                let mut i = t;
                while i < count {
                    let p = stress::problem(seed, i);
                    for rel in [1e-3, 1e-6] {
                        let (sol, verdict) = solve_checked(&p, method, rel);
                        let key = format!("{rel:e}");
                        *local.entry((key.clone(), sol.status.name())).or_default() += 1;
                        *local_it.entry((key, sol.steps.total())).or_default() += 1;
                        if matches!(
                            sol.status,
                            Status::IterationLimit | Status::NumericalTrouble
                        ) || verdict.is_err()
                        {
                            bad.lock().unwrap().push(format!(
                                "{} rel {rel:e} {:?} ({}) {} value {:e} bound {:e} (force/load {:.2e}) steps {:?} M {} soft {}",
                                stress::name(seed, i),
                                sol.status,
                                verdict.err().unwrap_or_default(),
                                p.objective,
                                sol.value,
                                sol.lower_bound,
                                load_ratio(&p, sol.lower_bound),
                                sol.steps,
                                p.contacts.len(),
                                p.contacts.iter().filter(|c| c.is_soft()).count()
                            ));
                        }
                    }
                    i += threads;
                }
                let mut g = tally.lock().unwrap();
                for (k, v) in local {
                    *g.entry(k).or_default() += v;
                }
                let mut g = iters.lock().unwrap();
                for (k, v) in local_it {
                    *g.entry(k).or_default() += v;
                }
            });
        }
    });
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "stress seed {seed}, {count} problems × 2 tolerances, method {}, {secs:.1} s",
        method.name()
    );
    for ((rel, status), n) in tally.lock().unwrap().iter() {
        println!("  rel {rel}: {status:<24} {n}");
    }
    for rel in ["1e-3", "1e-6"] {
        let it = iters.lock().unwrap();
        let mut hist: Vec<(u32, u64)> = it
            .iter()
            .filter(|((r, _), _)| r == rel)
            .map(|((_, k), v)| (*k, *v))
            .collect();
        hist.sort();
        let total: u64 = hist.iter().map(|h| h.1).sum();
        let mean =
            hist.iter().map(|(k, v)| *k as f64 * *v as f64).sum::<f64>() / total.max(1) as f64;
        let mut acc = 0;
        let median = hist
            .iter()
            .find(|(_, v)| {
                acc += v;
                acc * 2 >= total
            })
            .map_or(0, |h| h.0);
        let max = hist.last().map_or(0, |h| h.0);
        println!("  rel {rel}: iterations mean {mean:.2} median {median} max {max}");
    }
    let bad = bad.lock().unwrap();
    println!(
        "  undecided or failing the independent checks: {}",
        bad.len()
    );
    for b in bad.iter().take(40) {
        println!("    {b}");
    }
}

/// A bound as a force magnitude over the wrench's norm (the square root first for
/// `sum_squares`, whose value is a squared force): how far beyond the load it puts every
/// holding force.
fn load_ratio(p: &Problem, bound: f64) -> f64 {
    let force = match p.objective {
        Objective::SumSquares => bound.max(0.0).sqrt(),
        _ => bound,
    };
    force / fop_workspace::check::norm(&p.wrench)
}

/// Solves problem `index` of stream `seed` at both tolerances and prints it as a problem
/// file line with each solve's status, value, bound and iterations.
fn solve_one(seed: u64, index: u64, method: Method) {
    let p = stress::problem(seed, index);
    let name = stress::name(seed, index);
    println!(
        "{}",
        fop_models::format::ProblemFile::from_problem(Some(name.clone()), &p).to_json_line()
    );
    for rel in [1e-3, 1e-6] {
        let (sol, verdict) = solve_checked(&p, method, rel);
        println!(
            "{name} rel {rel:e}: {} value {:e} bound {:e} (force/load {:.2e}) steps {:?} check {}",
            sol.status.name(),
            sol.value,
            sol.lower_bound,
            load_ratio(&p, sol.lower_bound),
            sol.steps,
            verdict.err().unwrap_or_else(|| "ok".to_string())
        );
    }
}

/// Solves `p` cold at `rel` with `method` and checks the answer independently.
fn solve_checked(p: &Problem, method: Method, rel: f64) -> (Solution, Result<(), String>) {
    let settings = Settings {
        method,
        ..Settings::with_rel_tol(rel)
    };
    let mut solver = Solver::new(p, settings).expect("valid problem");
    let abs_tol = solver.settings().abs_tol;
    let sol = solver.solve().clone();
    let verdict = verify_solution(p, &sol, rel, abs_tol);
    (sol, verdict)
}
