//! The Rust side of the Python benchmark (`crates/fop-py/bench/bench.py`, BENCHMARKS.md):
//! the same problem file, timed through the Rust API.
//!
//! ```sh
//! cargo run --release -p fop-py --example batch_bench -- PROBLEMS.jsonl [REPEATS] [REL_TOL]
//! ```
//!
//! Prints one JSON line per measurement:
//! - `batch`: `BatchSolver::solve_with` over all problems on all cores, each answer's value,
//!   bound, status and local forces written into preallocated vectors (what
//!   `fop.solve_arrays` does), best and median problems per second over the repeats;
//! - `single`: `Solver::new` + `solve` per problem on one thread (what `fop.solve` does),
//!   mean microseconds per problem, best and median over the repeats.

use std::time::Instant;

use fop::batch::BatchSolver;
use fop::{Settings, Solver};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: batch_bench PROBLEMS.jsonl [REPEATS] [REL_TOL]");
        std::process::exit(2);
    };
    let repeats: usize = args.get(2).map_or(5, |s| s.parse().expect("REPEATS"));
    let rel_tol: f64 = args.get(3).map_or(1e-3, |s| s.parse().expect("REL_TOL"));
    let text = std::fs::read_to_string(path).expect("read the problem file");
    let problems: Vec<fop::Problem> = fop_models::format::read_problems(&text)
        .into_iter()
        .map(|e| e.problem.expect("a valid problem").to_problem())
        .collect();
    let n = problems.len();
    let m = problems.iter().map(|p| p.contacts.len()).max().unwrap_or(0);
    let settings = Settings::with_rel_tol(rel_tol);

    let batch = BatchSolver::new(settings, None).expect("settings");
    let mut value = vec![0.0; n];
    let mut rates = Vec::new();
    for _ in 0..repeats {
        let mut lower = vec![0.0; n];
        let mut status = vec![0u8; n];
        let mut forces = vec![0.0; n * m * 3];
        let start = Instant::now();
        let mut rows: Vec<_> = value
            .iter_mut()
            .zip(lower.iter_mut())
            .zip(status.iter_mut())
            .zip(forces.chunks_mut(3 * m))
            .collect();
        batch.solve_with(
            &mut rows,
            |i, p| p.clone_from(&problems[i]),
            |_, answer, (((v, lb), st), f)| {
                let s = answer.expect("valid problems");
                **v = s.value;
                **lb = s.lower_bound;
                **st = s.status as u8;
                for (j, fj) in s.forces().enumerate() {
                    f[3 * j..3 * j + 3].copy_from_slice(&fj[..3]);
                }
            },
        );
        rates.push(n as f64 / start.elapsed().as_secs_f64());
    }
    let best = rates.iter().copied().fold(0.0, f64::max);
    println!(
        "{{\"bench\":\"batch\",\"problems\":{n},\"best_per_s\":{best:.0},\"median_per_s\":{:.0},\"sum_value\":{}}}",
        median(&mut rates),
        value.iter().filter(|v| v.is_finite()).sum::<f64>()
    );

    let mut means = Vec::new();
    for _ in 0..repeats {
        let start = Instant::now();
        let mut sink = 0.0;
        for p in &problems {
            let mut solver = Solver::new(p, settings).expect("valid problems");
            sink += solver.solve().lower_bound;
        }
        means.push(start.elapsed().as_secs_f64() * 1e6 / n as f64);
        std::hint::black_box(sink);
    }
    let best = means.iter().copied().fold(f64::INFINITY, f64::min);
    println!(
        "{{\"bench\":\"single\",\"problems\":{n},\"best_us\":{best:.3},\"median_us\":{:.3}}}",
        median(&mut means)
    );
}
