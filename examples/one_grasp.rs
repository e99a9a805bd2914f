//! One grasp, start to finish: read `examples/problems/three-finger-hand.json`, solve it,
//! print each finger's force with the certified bracket, then follow a growing load with
//! warm-started re-solves.
//!
//! ```text
//! cargo run --release -p fop-examples --example one_grasp [-- examples/problems/two-finger-gripper.json]
//! ```
//!
//! The solves are warm because the example keeps to the rule of the README ("When a solve is
//! warm"): the default method `Auto` at the default `rel_tol` 1e-3 (at tighter tolerances
//! `Auto` solves cold, as a cold primal–dual solve then takes fewer Newton steps), the previous
//! solve optimal, and each new wrench within 3% of the last (the load grows 2% a step).

use fop::{Settings, Solver, Status};
use fop_models::format::read_problems;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/problems/three-finger-hand.json"
        )
        .into()
    });
    let text = std::fs::read_to_string(&path)?;
    // A file holds one problem or JSON Lines; a corpus line's reference comes along.
    let entry = read_problems(&text)
        .into_iter()
        .next()
        .ok_or("no problem in the file")?;
    let file = entry.problem?;
    let problem = file.to_problem();
    println!(
        "{}: {} contacts, wrench {:?}",
        file.name.as_deref().unwrap_or(&path),
        problem.contacts.len(),
        problem.wrench
    );

    // Setup allocates everything; solves allocate nothing. The default settings: rel_tol 1e-3,
    // method Auto, warm starts on.
    let mut solver = Solver::new(&problem, Settings::default())?;
    let sol = solver.solve().clone();
    match sol.status {
        Status::Optimal => {
            println!(
                "optimal: {} ≤ F* ≤ {} ({} Newton steps)",
                sol.lower_bound,
                sol.value,
                sol.steps.total()
            );
            for i in 0..sol.num_contacts() {
                let f = sol.force_global(i);
                let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
                println!(
                    "  contact {i}: force [{:+.3}, {:+.3}, {:+.3}] N (|f| = {n:.3} N)",
                    f[0], f[1], f[2]
                );
            }
        }
        s if s.is_infeasible() => {
            println!("infeasible: certificate v = {:?} (vᵀw > 0)", sol.dual);
            return Ok(());
        }
        s => {
            println!("not solved: {s:?}");
            return Ok(());
        }
    }
    if let Some(reference) = entry.reference {
        println!("the file's reference: {reference}");
    }

    // The load grows by 2% a step, as a control loop's wrench changes from one cycle to the
    // next: each solve starts from the previous one.
    println!("following a growing load, each solve warm-started from the last:");
    let w0 = problem.wrench;
    for k in 1..=10 {
        let scale = 1.0 + 0.02 * f64::from(k);
        solver.set_wrench(w0.map(|x| x * scale))?;
        let s = solver.solve();
        println!(
            "  load ×{scale:.2}: {:?}, F_max {:.4} N, {} steps (warm: {})",
            s.status,
            s.value,
            s.steps.total(),
            s.warm_started
        );
    }
    Ok(())
}
