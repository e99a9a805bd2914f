//! The O(M) block elimination (§V) gives the same Newton step as a dense LU of the full
//! KKT system, for every objective, point and soft contacts.

use faer::Mat;
use faer::linalg::solvers::Solve;
use fop::{Method, Objective, Settings, Solver};
use fop_workspace::corpus;

fn check(problem: &fop::Problem) -> usize {
    // A moderate accuracy keeps t, and so the KKT condition number, where a dense LU is
    // itself accurate to 1e-10.
    let settings = Settings {
        method: Method::Barrier,
        ..Settings::with_rel_tol(0.2)
    };
    let mut solver = Solver::new(problem, settings).expect("setup");
    if !solver.solve().status.has_feasible_forces() || solver.rank() < 6 {
        return 0;
    }
    let sys = solver.newton_system().expect("newton system");
    let n = sys.n;
    let a = Mat::<f64>::from_fn(n, n, |i, j| sys.matrix[i * n + j]);
    let b = Mat::<f64>::from_fn(n, 1, |i, _| sys.rhs[i]);
    let x = a.partial_piv_lu().solve(&b);
    let norm = (0..n).map(|i| x[(i, 0)] * x[(i, 0)]).sum::<f64>().sqrt();
    let err = (0..n)
        .map(|i| (x[(i, 0)] - sys.step[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        err <= 1e-10 * norm.max(1e-300),
        "structured step differs from dense: |err| {err:e}, |step| {norm:e}"
    );
    1
}

#[test]
fn structured_step_matches_dense_lu_on_point_corpus() {
    let checked: usize = corpus::load("grasp-point.jsonl")
        .iter()
        .take(60)
        .map(|c| check(&c.problem))
        .sum();
    assert!(checked > 30, "only {checked} problems checked");
}

#[test]
fn structured_step_matches_dense_lu_for_every_objective_and_soft_contacts() {
    let mut checked = 0;
    for c in corpus::load("objectives-bounds.jsonl").iter().take(80) {
        checked += check(&c.problem);
    }
    for c in corpus::load("grasp-soft.jsonl").iter().take(40) {
        for obj in Objective::ALL {
            let mut p = c.problem.clone();
            p.objective = obj;
            checked += check(&p);
        }
    }
    assert!(checked > 50, "only {checked} problems checked");
}
