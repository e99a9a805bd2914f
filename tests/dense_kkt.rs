//! The O(M) block elimination (§V) gives the same step as a dense LU of the full linear
//! system, for both methods, every objective, point and soft contacts: the barrier method's
//! Newton system [H Aᵀ; A 0], and the primal–dual method's system in (dx, dy, dz) with the
//! Nesterov–Todd W² of every cone written out.

use faer::Mat;
use faer::linalg::solvers::Solve;
use fop::{Method, Objective, Settings, Solver};
use fop_workspace::corpus;

/// Solves `problem` with `method` at a moderate accuracy (which keeps the conditioning where
/// a dense LU is itself accurate to 1e-10), writes out the method's linear system at the
/// final iterate and compares the structured step with a dense LU solve. 1 if checked.
fn check_method(problem: &fop::Problem, method: Method) -> usize {
    let settings = Settings {
        method,
        ..Settings::with_rel_tol(0.2)
    };
    let mut solver = Solver::new(problem, settings).expect("setup");
    if !solver.solve().status.has_feasible_forces() || solver.rank() < 6 {
        return 0;
    }
    let sys = match method {
        Method::Barrier => solver.newton_system(),
        _ => solver.primal_dual_system(),
    }
    .expect("linear system");
    let n = sys.n;
    let a = Mat::<f64>::from_fn(n, n, |i, j| sys.matrix[i * n + j]);
    let b = Mat::<f64>::from_fn(n, 1, |i, _| sys.rhs[i]);
    let x = a.partial_piv_lu().solve(&b);
    let norm = (0..n).map(|i| x[(i, 0)] * x[(i, 0)]).sum::<f64>().sqrt();
    let err = (0..n)
        .map(|i| (x[(i, 0)] - sys.step[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    // The structured step solves the written-out system to roundoff: its residual is tiny
    // relative to the system's scale (a backward-stability check that does not depend on
    // the conditioning), and it agrees with the dense solution.
    let mut res2 = 0.0;
    let mut scale2 = 0.0;
    for i in 0..n {
        let mut r = -sys.rhs[i];
        let mut row = 0.0f64;
        for j in 0..n {
            r += sys.matrix[i * n + j] * sys.step[j];
            row = row.max((sys.matrix[i * n + j] * sys.step[j]).abs());
        }
        res2 += r * r;
        scale2 += row * row + sys.rhs[i] * sys.rhs[i];
    }
    let residual = (res2 / scale2.max(1e-300)).sqrt();
    assert!(
        residual <= 1e-9,
        "{method:?}: structured step leaves relative residual {residual:e}"
    );
    let agree = match method {
        Method::Barrier => 1e-10,
        // The primal–dual system at its final iterate has condition numbers near 1e8 (cone
        // scalings far from the identity), so a residual at 1e-11 moves the solution by
        // up to 1e-4 of its norm; the residual above is the exact check.
        _ => 1e-4,
    };
    assert!(
        err <= agree * norm.max(1e-300),
        "{method:?}: structured step differs from dense: |err| {err:e}, |step| {norm:e}"
    );
    1
}

fn check(problem: &fop::Problem) -> usize {
    check_method(problem, Method::Barrier)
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

#[test]
fn primal_dual_step_matches_dense_lu_for_every_objective_and_soft_contacts() {
    let mut checked = 0;
    for c in corpus::load("grasp-point.jsonl").iter().take(40) {
        checked += check_method(&c.problem, Method::PrimalDual);
    }
    for c in corpus::load("objectives-bounds.jsonl").iter().take(80) {
        checked += check_method(&c.problem, Method::PrimalDual);
    }
    for c in corpus::load("grasp-soft.jsonl").iter().take(40) {
        for obj in Objective::ALL {
            let mut p = c.problem.clone();
            p.objective = obj;
            checked += check_method(&p, Method::PrimalDual);
        }
    }
    assert!(checked > 80, "only {checked} problems checked");
}
