//! Debug: Newton steps split by phase and status over a corpus.
use fop::{Settings, Solver};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let rel: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    let mut acc = std::collections::BTreeMap::<String, (usize, u32, u32, u32)>::new();
    for c in fop_workspace::corpus::load(&a[1]) {
        let mut s = Solver::new(&c.problem, Settings::with_rel_tol(rel)).unwrap();
        let sol = s.solve();
        let e = acc.entry(sol.status.name().to_string()).or_default();
        e.0 += 1;
        e.1 += sol.steps.phase1;
        e.2 += sol.steps.phase2;
        e.3 = e.3.max(sol.steps.total());
    }
    for (k, (n, p1, p2, mx)) in acc {
        println!(
            "{k}: n {n} phase1 {:.2} phase2 {:.2} max {mx}",
            p1 as f64 / n as f64,
            p2 as f64 / n as f64
        );
    }
}
