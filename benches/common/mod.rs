//! Problem sets shared by the criterion benchmark (`benches/solver.rs`) and the reproducible
//! report (`examples/measure/bench_report.rs`): the M = 5 corpus problems, seeded random feasible
//! grasps, and the dense KKT system of a solved problem.
#![allow(dead_code)]

use faer::Mat;
use faer::linalg::solvers::Solve;
use fop::{Objective, Problem, Settings, Solver, Status};
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};
use fop_workspace::corpus;
use fop_workspace::random_grasp::{random_unit, sphere_contact};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The race tolerance: fop ε_rel and clarabel gap tolerances.
pub const TOL: f64 = 1e-6;

/// Sizes of the scaling and Newton-step benchmarks.
pub const SIZES: [usize; 8] = [5, 10, 20, 50, 100, 200, 500, 1000];

/// Random problems per (model, M) in the objective comparison at M = 100.
pub const RANDOM_PER_SET: usize = 4;

/// fop settings of every benchmark: ε_rel = 1e-6, the method of a `--method NAME` argument
/// (default `auto`), defaults otherwise.
pub fn fop_settings() -> Settings {
    Settings {
        method: method(),
        ..Settings::with_rel_tol(TOL)
    }
}

/// The method of a `--method NAME` argument, `auto` without one.
pub fn method() -> fop::Method {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == "--method")
        .and_then(|i| args.get(i + 1))
        .map(|m| fop::Method::from_name(m).expect("--method: auto, primal-dual or barrier"))
        .unwrap_or_default()
}

/// Cold-solves `p` with fop at 1e-6; the status and Newton steps.
pub fn fop_check(p: &Problem) -> (Status, u32) {
    let mut s = Solver::new(p, fop_settings()).expect("valid problem");
    let sol = s.solve_cold();
    (sol.status, sol.steps.total())
}

/// Solves `p` with a fresh clarabel at 1e-6; the answer and interior-point iterations.
pub fn clarabel_check(p: &Problem) -> (ClarabelAnswer, u32) {
    let mut c = ClarabelFop::new(p, settings(TOL));
    let a = c.solve();
    (a, c.solver.info.iterations)
}

/// The M = 5 lines of corpus `file` whose reference is optimal, with their names.
pub fn corpus_m5_named(file: &str) -> Vec<(String, Problem)> {
    corpus::load(file)
        .into_iter()
        .filter(|c| c.problem.contacts.len() == 5 && c.status() == Some("optimal"))
        .map(|c| (c.name, c.problem))
        .collect()
}

/// The problems both fop (1e-6) and clarabel (1e-6) solve to optimality, and a description of
/// the others (`name: fop status, clarabel answer`).
pub fn split_certified(named: &[(String, Problem)]) -> (Vec<Problem>, Vec<String>) {
    let mut kept = Vec::new();
    let mut dropped = Vec::new();
    for (name, p) in named {
        let (fs, steps) = fop_check(p);
        let (ca, _) = clarabel_check(p);
        if fs == Status::Optimal && matches!(ca, ClarabelAnswer::Optimal(_)) {
            kept.push(p.clone());
        } else {
            dropped.push(format!(
                "{name}: fop {fs:?} after {steps} steps, clarabel {ca:?}"
            ));
        }
    }
    (kept, dropped)
}

/// The M = 5 optimal lines of corpus `file` that both solvers certify at 1e-6.
pub fn corpus_m5(file: &str) -> Vec<Problem> {
    split_certified(&corpus_m5_named(file)).0
}

/// Every M = 5 optimal line of corpus `file`, certified or not.
pub fn corpus_all_m5(file: &str) -> Vec<Problem> {
    corpus_m5_named(file).into_iter().map(|(_, p)| p).collect()
}

/// Problems of one contact model: (soft, problems).
pub type ModelSet = (bool, Vec<Problem>);

/// The objective comparison's problem sets: for M = 5 the M = 5 optimal corpus lines
/// (point: grasp-point, soft: grasp-soft), for M = 100 seeded random grasps; each set as
/// (M, [(soft, problems)]).
pub fn objective_sets() -> [(usize, [ModelSet; 2]); 2] {
    [
        (
            5,
            [
                (false, corpus_all_m5("grasp-point.jsonl")),
                (true, corpus_all_m5("grasp-soft.jsonl")),
            ],
        ),
        (
            100,
            [
                (false, feasible_grasps(3, 100, false, RANDOM_PER_SET, true)),
                (true, feasible_grasps(3, 100, true, RANDOM_PER_SET, true)),
            ],
        ),
    ]
}

/// The same problems with objective `obj`.
pub fn with_objective(ps: &[Problem], obj: Objective) -> Vec<Problem> {
    ps.iter()
        .map(|p| Problem {
            objective: obj,
            ..p.clone()
        })
        .collect()
}

/// M contacts on a sphere of radius 5 cm centred at the origin, normals pointing to the
/// centre tilted by up to ~17°, μ ∈ [0.5, 1] (soft: γ ∈ [2, 20] mm), and a gravity-like
/// wrench: 2–20 N mostly along −z, applied 0–1 cm off the centre.
pub fn random_grasp(rng: &mut ChaCha8Rng, m: usize, soft: bool, obj: Objective) -> Problem {
    let contacts = (0..m)
        .map(|_| sphere_contact(rng, 0.5..1.0, soft))
        .collect();
    let weight = rng.random_range(2.0..20.0);
    let dir = random_unit(rng);
    let f = [0.2 * dir[0] * weight, 0.2 * dir[1] * weight, -weight];
    let off = random_unit(rng);
    let r = rng.random_range(0.0..0.01);
    let c = [r * off[0], r * off[1], r * off[2]];
    let tq = [
        c[1] * f[2] - c[2] * f[1],
        c[2] * f[0] - c[0] * f[2],
        c[0] * f[1] - c[1] * f[0],
    ];
    Problem {
        contacts,
        wrench: [f[0], f[1], f[2], tq[0], tq[1], tq[2]],
        objective: obj,
    }
}

/// `count` seeded random grasps of M contacts that fop solves to `Optimal` at 1e-6 for every
/// objective (infeasible draws are skipped), and — if `with_clarabel` — that clarabel solves
/// too. Returned with objective `max_force`.
pub fn feasible_grasps(
    seed: u64,
    m: usize,
    soft: bool,
    count: usize,
    with_clarabel: bool,
) -> Vec<Problem> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ((m as u64) << 8) ^ (u64::from(soft) << 40));
    let mut out = Vec::with_capacity(count);
    let mut draws = 0;
    while out.len() < count {
        draws += 1;
        assert!(draws < 100 * count, "too many infeasible draws at M={m}");
        let p = random_grasp(&mut rng, m, soft, Objective::MaxForce);
        let ok = Objective::ALL.iter().all(|&obj| {
            let q = Problem {
                objective: obj,
                ..p.clone()
            };
            fop_check(&q).0 == Status::Optimal
                && (!with_clarabel || matches!(clarabel_check(&q).0, ClarabelAnswer::Optimal(_)))
        });
        if ok {
            out.push(p);
        }
    }
    out
}

/// The dense KKT system [H Aᵀ; A 0] of `p` at the iterate of a solve to `rel` (max_force
/// point contacts: n = 3M + 7), with the structured step and a solver left at that iterate.
pub struct DenseKkt {
    pub n: usize,
    pub a: Mat<f64>,
    pub b: Mat<f64>,
    pub step: Vec<f64>,
    pub solver: Solver,
}

pub fn dense_kkt(p: &Problem, rel: f64) -> DenseKkt {
    let mut solver = Solver::new(p, Settings::with_rel_tol(rel)).expect("valid problem");
    assert!(solver.solve_cold().status.has_feasible_forces());
    let sys = solver.newton_system().expect("newton system");
    let n = sys.n;
    DenseKkt {
        n,
        a: Mat::from_fn(n, n, |i, j| sys.matrix[i * n + j]),
        b: Mat::from_fn(n, 1, |i, _| sys.rhs[i]),
        step: sys.step,
        solver,
    }
}

/// Dense Bunch–Kaufman LBLᵀ factorisation and solve (faer), the symmetric-indefinite LDLᵀ.
pub fn dense_lblt(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    a.lblt(faer::Side::Lower).solve(b)
}

/// Dense LU with partial pivoting, factor and solve (faer).
pub fn dense_lu(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    a.partial_piv_lu().solve(b)
}

/// ‖x − step‖ / ‖step‖.
pub fn rel_err(x: &Mat<f64>, step: &[f64]) -> f64 {
    let norm = step.iter().map(|s| s * s).sum::<f64>().sqrt();
    let err = step
        .iter()
        .enumerate()
        .map(|(i, s)| (x[(i, 0)] - s).powi(2))
        .sum::<f64>()
        .sqrt();
    err / norm.max(1e-300)
}

pub fn model_name(soft: bool) -> &'static str {
    if soft { "soft" } else { "point" }
}
