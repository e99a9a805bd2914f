//! Newton steps of a corpus: the mean, the split by final status and phase, a per-line
//! histogram, and the lines that took the most steps.
//! Usage: cargo run --release --example step_hist -- grasp-point.jsonl [rel_tol] [shown]
use std::collections::BTreeMap;

use fop::{Settings, Solver};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("grasp-point.jsonl", String::as_str);
    let rel: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    let shown: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let mut rows = Vec::new();
    // status → (count, phase I steps, phase II steps, most steps)
    let mut by_status = BTreeMap::<&str, (usize, u32, u32, u32)>::new();
    for (i, case) in fop_workspace::corpus::load(file).iter().enumerate() {
        let mut solver = Solver::new(&case.problem, Settings::with_rel_tol(rel)).expect("setup");
        let sol = solver.solve();
        let e = by_status.entry(sol.status.name()).or_default();
        e.0 += 1;
        e.1 += sol.steps.phase1;
        e.2 += sol.steps.phase2;
        e.3 = e.3.max(sol.steps.total());
        rows.push((
            sol.steps.total(),
            sol.steps.phase1,
            i,
            case.problem.contacts.len(),
            sol.status.name(),
            case.name.clone(),
        ));
    }
    let total: u32 = rows.iter().map(|r| r.0).sum();
    println!("mean {:.3}", total as f64 / rows.len() as f64);
    for (status, (n, p1, p2, most)) in by_status {
        println!(
            "{status}: n {n} phase1 {:.2} phase2 {:.2} max {most}",
            p1 as f64 / n as f64,
            p2 as f64 / n as f64
        );
    }
    let mut hist = BTreeMap::<u32, usize>::new();
    for r in &rows {
        *hist.entry(r.0).or_default() += 1;
    }
    println!("histogram {hist:?}");
    rows.sort_by_key(|r| std::cmp::Reverse(r.0));
    for r in rows.iter().take(shown) {
        println!(
            "{:3} (I {:2}) line {:3} M {:2} {} {}",
            r.0, r.1, r.2, r.3, r.4, r.5
        );
    }
}
