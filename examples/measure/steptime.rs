//! Times one structured Newton step and one cold solve on an M = 5 corpus problem.
//! Usage: cargo run --release --example steptime [repetitions/2000] [corpus file]
use fop::{Settings, Solver, Status};
fn main() {
    let file = std::env::args()
        .nth(2)
        .unwrap_or_else(|| "grasp-point.jsonl".into());
    let cases = fop_workspace::corpus::load(&file);
    let c = cases
        .iter()
        .find(|c| c.problem.contacts.len() == 5 && c.status() == Some("optimal"))
        .expect("an M = 5 optimal line");
    let mut s = Solver::new(&c.problem, Settings::with_rel_tol(1e-6)).expect("valid problem");
    assert_eq!(s.solve().status, Status::Optimal);
    let scale: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10);
    let n = 20_000 * scale;
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(s.structured_newton_step());
    }
    let step = t0.elapsed().as_secs_f64() / n as f64;
    let t1 = std::time::Instant::now();
    let mut steps = 0;
    let reps = 2_000 * scale;
    for _ in 0..reps {
        steps += s.solve_cold().steps.total();
    }
    let solve = t1.elapsed().as_secs_f64() / reps as f64;
    let mean_steps = steps as f64 / reps as f64;
    println!(
        "structured step {:.0} ns; cold solve {:.1} µs, {mean_steps:.1} steps, {:.0} ns/step",
        step * 1e9,
        solve * 1e6,
        solve * 1e9 / mean_steps
    );
}
