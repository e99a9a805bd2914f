//! Solves every line of a corpus and prints agreement and Newton-step statistics.
//! Usage: cargo run --release --example corpus_stats -- grasp-point.jsonl [rel_tol]
use fop::{Settings, Solver, Status};
use fop_workspace::corpus;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("grasp-point.jsonl");
    let rel: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    let cases = corpus::load(name);
    let mut steps = Vec::new();
    let mut bad = 0;
    let t0 = std::time::Instant::now();
    for (line, c) in cases.iter().enumerate() {
        let mut s = Solver::new(&c.problem, Settings::with_rel_tol(rel)).expect("setup");
        let sol = s.solve();
        let ok = match (c.status(), sol.status) {
            (Some("optimal"), Status::Optimal) => {
                let r = c.value().unwrap();
                let tol = 1e-9 * r.abs().max(1e-12);
                sol.lower_bound <= r + tol && r <= sol.value + tol
            }
            (Some("infeasible"), Status::Infeasible) => true,
            _ => false,
        };
        if !ok {
            bad += 1;
            println!(
                "MISMATCH line {line} {} ref {:?} {:?} got {:?} value {} bound {} steps {:?}",
                c.name,
                c.status(),
                c.value(),
                sol.status,
                sol.value,
                sol.lower_bound,
                sol.steps
            );
        }
        steps.push(sol.steps.total() as f64);
    }
    let n = steps.len() as f64;
    let mean = steps.iter().sum::<f64>() / n;
    let sd = (steps.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt();
    let min = steps.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = steps.iter().cloned().fold(0.0, f64::max);
    println!(
        "{name} rel {rel:e}: {} cases, {bad} mismatches, steps mean {mean:.2} sd {sd:.2} min {min} max {max}, {:.1} us/solve",
        cases.len(),
        t0.elapsed().as_secs_f64() * 1e6 / n
    );
}
