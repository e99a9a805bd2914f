//! Debug: solve line N of a corpus (a measurement tool; see `examples/one_grasp.rs` for a
//! usage example).
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cases = fop_workspace::corpus::load(&args[1]);
    let i: usize = args[2].parse().unwrap();
    let rel: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1e-2);
    let c = &cases[i];
    let mut s = fop::Solver::new(&c.problem, fop::Settings::with_rel_tol(rel)).unwrap();
    let sol = s.solve();
    println!(
        "{} ref {:?} -> {:?} value {} bound {} steps {:?}",
        c.name, c.reference, sol.status, sol.value, sol.lower_bound, sol.steps
    );
}
