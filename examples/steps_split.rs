//! Newton steps of a corpus split by final status and phase.
//! Usage: cargo run --release --example steps_split -- grasp-point.jsonl [rel_tol]
use std::collections::BTreeMap;

use fop::{Settings, Solver};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("grasp-point.jsonl", String::as_str);
    let rel: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    // status → (count, phase I steps, phase II steps, most steps)
    let mut by_status = BTreeMap::<&str, (usize, u32, u32, u32)>::new();
    for case in fop_workspace::corpus::load(file) {
        let mut solver = Solver::new(&case.problem, Settings::with_rel_tol(rel)).expect("setup");
        let sol = solver.solve();
        let e = by_status.entry(sol.status.name()).or_default();
        e.0 += 1;
        e.1 += sol.steps.phase1;
        e.2 += sol.steps.phase2;
        e.3 = e.3.max(sol.steps.total());
    }
    for (status, (n, p1, p2, most)) in by_status {
        println!(
            "{status}: n {n} phase1 {:.2} phase2 {:.2} max {most}",
            p1 as f64 / n as f64,
            p2 as f64 / n as f64
        );
    }
}
