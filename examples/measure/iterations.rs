//! Iterations of a cold solve per corpus, fop's primal–dual method (the default) and the
//! paper's barrier method beside clarabel, with agreement against the references.
//!
//! ```text
//! cargo run --release --example iterations [-- --tol 1e-6]
//! ```
//!
//! For each corpus line with an optimal or infeasible reference: fop `auto`, fop `barrier`
//! and clarabel (tolerances `tol`, presolve off) solve it cold; the table gives median, mean
//! and largest iteration counts over the lines each solver decided, and how many lines each
//! solver got wrong or left undecided. Iteration counts do not depend on the machine load.

use fop::{Method, Settings, Solver, Status};
use fop_workspace::arg;
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};
use fop_workspace::corpus;

/// Median, mean and maximum of a list of counts.
fn stats(v: &mut [u32]) -> (u32, f64, u32) {
    v.sort_unstable();
    let n = v.len().max(1);
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64;
    (v[v.len() / 2], mean, *v.last().unwrap_or(&0))
}

fn main() {
    let tol: f64 = arg("--tol", 1e-6);
    println!(
        "Cold solves at ε = {tol:e} (fop rel_tol, clarabel gap and feasibility tolerances).\n"
    );
    println!(
        "| corpus | lines | solver | iterations median / mean / max | optimal lines only | wrong or undecided |"
    );
    println!("|---|---:|---|---|---|---:|");
    for file in [
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
        "objectives-bounds.jsonl",
        "many-contacts.jsonl",
    ] {
        let cases: Vec<_> = corpus::load(file)
            .into_iter()
            .filter(|c| matches!(c.status(), Some("optimal") | Some("infeasible")))
            .collect();
        for method in [Method::Auto, Method::Barrier] {
            let mut it = Vec::new();
            let mut it_opt = Vec::new();
            let mut bad = 0;
            for c in &cases {
                let s = Settings {
                    method,
                    ..Settings::with_rel_tol(tol)
                };
                let mut solver = Solver::new(&c.problem, s).expect("valid problem");
                let sol = solver.solve_cold();
                let ok = match (c.status(), sol.status) {
                    (Some("optimal"), Status::Optimal) => {
                        let r = c.value().unwrap_or(f64::NAN);
                        let slack = 1e-7 * r.abs() + 1e-9;
                        sol.lower_bound <= r + slack && r <= sol.value + slack
                    }
                    (Some("infeasible"), st) => st.is_infeasible(),
                    _ => false,
                };
                if ok {
                    it.push(sol.steps.total());
                    if c.status() == Some("optimal") {
                        it_opt.push(sol.steps.total());
                    }
                } else {
                    bad += 1;
                }
            }
            let (med, mean, max) = stats(&mut it);
            let (omed, omean, omax) = stats(&mut it_opt);
            println!(
                "| {file} | {} | fop `{}` | {med} / {mean:.2} / {max} | {omed} / {omean:.2} / {omax} ({}) | {bad} |",
                cases.len(),
                method.name(),
                it_opt.len()
            );
        }
        let mut it = Vec::new();
        let mut it_opt = Vec::new();
        let mut bad = 0;
        for c in &cases {
            let mut cl = ClarabelFop::new(&c.problem, settings(tol));
            let a = cl.solve();
            let ok = match (c.status(), a) {
                (Some("optimal"), ClarabelAnswer::Optimal(v)) => {
                    let r = c.value().unwrap_or(f64::NAN);
                    (v - r).abs() <= 10.0 * tol * r.abs().max(1e-9)
                }
                (Some("infeasible"), ClarabelAnswer::Infeasible) => true,
                _ => false,
            };
            if ok {
                it.push(cl.solver.info.iterations);
                if c.status() == Some("optimal") {
                    it_opt.push(cl.solver.info.iterations);
                }
            } else {
                bad += 1;
            }
        }
        let (med, mean, max) = stats(&mut it);
        let (omed, omean, omax) = stats(&mut it_opt);
        println!(
            "| {file} | {} | clarabel | {med} / {mean:.2} / {max} | {omed} / {omean:.2} / {omax} ({}) | {bad} |",
            cases.len(),
            it_opt.len()
        );
    }
}
