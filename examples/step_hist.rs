//! Per-line Newton steps of a corpus, worst lines first.
//! Usage: cargo run --release --example step_hist -- grasp-point.jsonl [rel_tol] [shown]
use fop::{Settings, Solver};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("grasp-point.jsonl", String::as_str);
    let rel: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    let shown: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20);
    let mut rows = Vec::new();
    for (i, case) in fop_workspace::corpus::load(file).iter().enumerate() {
        let mut solver = Solver::new(&case.problem, Settings::with_rel_tol(rel)).expect("setup");
        let sol = solver.solve();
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
    let mut hist = std::collections::BTreeMap::<u32, usize>::new();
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
