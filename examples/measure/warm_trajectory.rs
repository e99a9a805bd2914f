//! Warm start along smooth wrench trajectories: Newton steps per solve, warm vs cold.
//!
//! For every feasible problem of `grasp-point.jsonl`, the wrench follows
//! w(k) = w₀ ∘ (1 + 0.2 sin(2πk/200 + φ_j)) (a smooth 5% … 20% oscillation per component) for
//! 200 steps; each step is solved warm (from the previous solution) and, for comparison, cold.
//! Usage: cargo run --release --example warm_trajectory [rel_tol]
use fop::{Settings, Solver, Status};
use fop_workspace::corpus;

fn main() {
    let rel: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-2);
    let mut warm_steps = Vec::new();
    let mut cold_steps = Vec::new();
    let mut fallbacks = 0usize;
    let mut disagreements = 0usize;
    for case in corpus::load("grasp-point.jsonl") {
        if case.status() != Some("optimal") {
            continue;
        }
        let budget: u32 = std::env::var("WMAX")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(8);
        let mut warm = Solver::new(
            &case.problem,
            Settings {
                warm_start_max_steps: budget,
                ..Settings::with_rel_tol(rel)
            },
        )
        .unwrap();
        let mut cold = Solver::new(&case.problem, Settings::with_rel_tol(rel)).unwrap();
        warm.solve();
        for k in 1..=200 {
            let mut w = case.problem.wrench;
            for (j, x) in w.iter_mut().enumerate() {
                *x *= 1.0 + 0.2 * (std::f64::consts::TAU * k as f64 / 200.0 + j as f64).sin();
            }
            warm.set_wrench(w).unwrap();
            cold.set_wrench(w).unwrap();
            let (ws, wv, fell) = {
                let s = warm.solve();
                (s.status, s.value, s.steps.discarded_warm > 0)
            };
            let (cs, cv, csteps) = {
                let s = cold.solve_cold();
                (s.status, s.value, s.steps.total())
            };
            if ws != cs || (ws == Status::Optimal && (wv - cv).abs() > 2.0 * rel * cv) {
                disagreements += 1;
            }
            fallbacks += fell as usize;
            warm_steps.push(warm.solution().steps.total() as f64);
            cold_steps.push(csteps as f64);
        }
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
        (
            m,
            sd,
            v.iter().cloned().fold(f64::INFINITY, f64::min),
            v.iter().cloned().fold(0.0, f64::max),
        )
    };
    let (wm, wsd, wmin, wmax) = stats(&warm_steps);
    let (cm, csd, cmin, cmax) = stats(&cold_steps);
    println!("rel_tol {rel:e}, {} solves", warm_steps.len());
    println!(
        "warm: Newton steps mean {wm:.2} sd {wsd:.2} min {wmin} max {wmax}; fallbacks to cold {fallbacks}"
    );
    println!("cold: Newton steps mean {cm:.2} sd {csd:.2} min {cmin} max {cmax}");
    println!("status/value disagreements warm vs cold: {disagreements}");
    let mut hist = [0usize; 12];
    for &w in &warm_steps {
        hist[(w as usize).min(11)] += 1;
    }
    println!("warm steps histogram (0..10, 11+): {hist:?}");
}
