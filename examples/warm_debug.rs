//! Debug: warm start on corpus line N.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cases = fop_workspace::corpus::load(&args[1]);
    for c in cases.iter().take(10) {
        let mut s = fop::Solver::new(&c.problem, fop::Settings::with_rel_tol(1e-3)).unwrap();
        let st = s.solve().status;
        let mut w = c.problem.wrench;
        w[2] *= 1.01;
        s.set_wrench(w).unwrap();
        let sol = s.solve();
        println!(
            "{:?} -> {:?} warm {} steps {:?}",
            st, sol.status, sol.warm_started, sol.steps
        );
    }
}
