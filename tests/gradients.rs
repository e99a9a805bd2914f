//! Gradients of F* (`fop::gradient`): against central finite differences of fop's own optima
//! at 1e-10 on every corpus in `tests/data`, and against the independent reference
//! `tests/data/gradients/gradients.jsonl` (cvxpy + Clarabel at 1e-11); ∂F*/∂w against the dual vector;
//! answers of the barrier method (cold at a tight tolerance, and warm-started) as well as the
//! primal–dual engine's.

use fop::gradient::{Gradients, value_gradients};
use fop::{Method, Problem, Settings, Solver, Status};
use fop_workspace::corpus;
use fop_workspace::finite_diff::{Datum, difference};
use serde_json::Value;

/// The tolerance of every finite difference and of the solves compared with them.
const FD_TOL: f64 = 1e-10;

/// Error of a gradient entry relative to the scale of its kind ([`Datum::scale`]).
fn error(p: &Problem, d: Datum, value: f64, got: f64, want: f64) -> f64 {
    (got - want).abs() / d.scale(p, value)
}

/// What a comparison over many entries found.
#[derive(Default, Debug)]
struct Tally {
    problems: usize,
    compared: usize,
    kinks: usize,
    worst: f64,
    failures: Vec<String>,
}

impl Tally {
    #[allow(clippy::too_many_arguments)]
    fn check(
        &mut self,
        name: &str,
        p: &Problem,
        d: Datum,
        value: f64,
        got: f64,
        want: f64,
        tol: f64,
    ) {
        let e = error(p, d, value, got, want);
        self.compared += 1;
        self.worst = self.worst.max(e);
        if !matches!(
            e.partial_cmp(&tol),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        ) {
            self.failures.push(format!(
                "{name} {d:?}: gradient {got:e}, expected {want:e} (error {e:.1e} of scale)"
            ));
        }
    }

    fn assert_clean(&self, what: &str) {
        eprintln!(
            "{what}: {} problems, {} entries compared, {} kinks left out, worst error {:.2e} of scale",
            self.problems, self.compared, self.kinks, self.worst
        );
        assert!(
            self.failures.is_empty(),
            "{what}: {} of {} entries off:\n{}",
            self.failures.len(),
            self.compared,
            self.failures.join("\n")
        );
    }
}

/// The data compared for a problem: all of them for small grasps, a spread of 30 for large.
fn sample(p: &Problem) -> Vec<Datum> {
    let all = Datum::all(p);
    if all.len() <= 90 {
        return all;
    }
    let step = all.len() / 30;
    let mut s: Vec<Datum> = all.iter().copied().step_by(step).collect();
    s.extend(all.iter().rev().take(6)); // the wrench
    s
}

/// Compares the gradients of a solve of `p` with `settings` against fop's finite
/// differences at [`FD_TOL`].
fn against_differences(tally: &mut Tally, name: &str, p: &Problem, settings: Settings, tol: f64) {
    let Ok(mut solver) = Solver::new(p, settings) else {
        return;
    };
    if solver.solve().status != Status::Optimal {
        return;
    }
    let mut g = Gradients::new(p.contacts.len());
    solver
        .value_gradients(&mut g)
        .expect("optimal answers have gradients");
    assert_eq!(
        g.wrench,
        solver.solution().dual,
        "{name}: ∂F*/∂w is the dual vector"
    );
    let Some(value) = fop_workspace::finite_diff::optimum(p, Settings::with_rel_tol(FD_TOL)) else {
        return;
    };
    tally.problems += 1;
    for d in sample(p) {
        let Some(fd) = difference(p, d, value, Settings::with_rel_tol(FD_TOL)) else {
            continue; // a side left the feasible set
        };
        if fd.kink {
            tally.kinks += 1;
            continue;
        }
        tally.check(name, p, d, value, d.of(&g), fd.central, tol);
    }
}

#[test]
fn gradients_match_finite_differences_on_every_corpus() {
    let mut files: Vec<String> = std::fs::read_dir(corpus::cases_dir())
        .expect("tests/data")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".jsonl"))
        .collect();
    files.sort();
    for file in files {
        let mut tally = Tally::default();
        for (name, p) in problems(&file) {
            against_differences(&mut tally, &name, &p, Settings::with_rel_tol(FD_TOL), 3e-4);
        }
        assert!(tally.problems > 0, "{file}: no optimal problem");
        tally.assert_clean(&file);
    }
}

/// The problems of a corpus file (the reference corpora and the gradient reference).
fn problems(file: &str) -> Vec<(String, Problem)> {
    let text = std::fs::read_to_string(corpus::case_file(file)).expect("corpus");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Value = serde_json::from_str(l).expect("json");
            let p = fop_models::format::problem_from_value(&v["problem"]).expect("problem");
            (v["problem"]["name"].as_str().unwrap_or("").to_string(), p)
        })
        .collect()
}

#[test]
fn barrier_answers_have_the_same_gradients() {
    // The paper's barrier method, cold at a tight tolerance: its multipliers are the
    // central point's.
    let settings = Settings {
        method: Method::Barrier,
        ..Settings::with_rel_tol(1e-8)
    };
    for file in [
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
        "objectives-bounds.jsonl",
        "gradients/gradients.jsonl",
    ] {
        let mut tally = Tally::default();
        for (name, p) in problems(file).into_iter().step_by(4) {
            against_differences(&mut tally, &name, &p, settings, 1e-3);
        }
        tally.assert_clean(&format!("{file} (barrier at 1e-8)"));
    }
}

#[test]
fn warm_started_answers_have_gradients_within_their_tolerance() {
    // Auto at 1e-3 warm-starts the barrier method from the previous answer: follow a wrench
    // that grows by 1% per solve and compare each warm answer's gradients.
    let mut tally = Tally::default();
    let mut warm = 0;
    for (name, p) in problems("grasp-point.jsonl").into_iter().step_by(10) {
        let Ok(mut solver) = Solver::new(&p, Settings::with_rel_tol(1e-3)) else {
            continue;
        };
        if solver.solve().status != Status::Optimal {
            continue;
        }
        let mut q = p.clone();
        for k in 1..=3 {
            q.wrench = p.wrench.map(|x| x * (1.0 + 0.01 * k as f64));
            solver.set_wrench(q.wrench).unwrap();
            let sol = solver.solve();
            if sol.status != Status::Optimal || !sol.warm_started {
                continue;
            }
            warm += 1;
            let mut g = Gradients::new(q.contacts.len());
            solver.value_gradients(&mut g).unwrap();
            let Some(value) =
                fop_workspace::finite_diff::optimum(&q, Settings::with_rel_tol(FD_TOL))
            else {
                continue;
            };
            tally.problems += 1;
            for d in Datum::all(&q) {
                let Some(fd) = difference(&q, d, value, Settings::with_rel_tol(FD_TOL)) else {
                    continue;
                };
                if fd.kink {
                    tally.kinks += 1;
                    continue;
                }
                // A gap of 1e-3: the gradient is good to about that, relative.
                tally.check(&name, &q, d, value, d.of(&g), fd.central, 5e-2);
            }
        }
    }
    assert!(warm > 10, "only {warm} warm-started answers");
    tally.assert_clean("warm-started at 1e-3");
}

#[test]
fn gradients_match_the_independent_reference() {
    let text =
        std::fs::read_to_string(corpus::case_file("gradients/gradients.jsonl")).expect("reference");
    let mut tally = Tally::default();
    let mut objectives = std::collections::BTreeSet::new();
    let (mut soft, mut bounded) = (0, 0);
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let v: Value = serde_json::from_str(line).expect("json");
        let p = fop_models::format::problem_from_value(&v["problem"]).expect("problem");
        let name = v["problem"]["name"].as_str().unwrap_or("").to_string();
        let mut solver = Solver::new(&p, Settings::with_rel_tol(FD_TOL)).expect("setup");
        let sol = solver.solve().clone();
        assert_eq!(sol.status, Status::Optimal, "{name}");
        let reference = v["value"].as_f64().expect("value");
        assert!(
            (sol.value - reference).abs() <= 1e-8 * reference,
            "{name}: value {} vs {reference}",
            sol.value
        );
        // The problem-and-solution form gives the solver's gradients bit for bit.
        // The problem-and-solution form gives the solver's gradients (to the roundoff of the
        // solver's γ = μ/sqrt(σ)).
        let mut g = Gradients::new(p.contacts.len());
        let mut h = Gradients::new(p.contacts.len());
        let info = solver.value_gradients(&mut g).expect("gradients");
        assert_eq!(value_gradients(&p, &sol, &mut h).expect("gradients"), info);
        for (a, b) in g.contacts.iter().zip(&h.contacts) {
            for (x, y) in [(a.torsion, b.torsion), (a.mu, b.mu)] {
                assert!(
                    (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                    "{name}: {x} vs {y}"
                );
            }
            assert_eq!(
                (a.position, a.normal, a.max_normal, a.min_normal),
                (b.position, b.normal, b.max_normal, b.min_normal)
            );
        }
        assert_eq!(g.wrench, sol.dual, "{name}: ∂F*/∂w is the dual vector");
        tally.problems += 1;
        objectives.insert(p.objective.name());
        soft += usize::from(p.contacts.iter().any(|c| c.torsion.is_some()));
        bounded += usize::from(
            p.contacts
                .iter()
                .any(|c| c.max_normal.is_some() || c.min_normal.is_some()),
        );
        let r = &v["gradients"];
        let mut each = |d: Datum, want: &Value| match want.as_f64() {
            Some(want) => tally.check(&name, &p, d, reference, d.of(&g), want, 1e-4),
            None => tally.kinks += 1,
        };
        for i in 0..p.contacts.len() {
            for k in 0..3 {
                each(Datum::Position(i, k), &r["d_value_d_positions"][i][k]);
                each(Datum::Normal(i, k), &r["d_value_d_normals"][i][k]);
            }
            each(Datum::Mu(i), &r["d_value_d_mu"][i]);
        }
        for k in 0..6 {
            each(Datum::Wrench(k), &r["d_value_d_wrench"][k]);
        }
    }
    assert_eq!(objectives.len(), 4, "every objective: {objectives:?}");
    assert!(
        soft > 0 && bounded > 0,
        "soft contacts and bounds are covered"
    );
    tally.assert_clean("gradients.jsonl against cvxpy + Clarabel");
}

/// A deterministic cotangent for the forces of `p` (entries in [−1, 1]).
fn cotangent(p: &Problem, seed: u64) -> Vec<f64> {
    let n: usize = p.contacts.iter().map(|c| c.dim()).sum();
    let mut x = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn forces_vjp_is_the_derivative_of_the_smoothed_forces() {
    // Exact check of the product: finite differences of the central point it differentiates
    // (the barrier subproblem at the same t), on every objective, model and bound, kinks
    // included (the smoothed forces have none). At a central gap of 1e-4 that point is
    // computed to roundoff and varies on scales far above the differences' steps, so the
    // check is tight; the formulas do not depend on t.
    let settings = Settings::with_rel_tol(1e-8);
    let options = fop::gradient::VjpOptions { rel_gap: 1e-4 };
    let mut tally = Tally::default();
    let mut by_objective = std::collections::BTreeMap::new();
    let mut steps = Vec::new();
    for file in [
        "objectives-bounds.jsonl",
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
        "gradients/gradients.jsonl",
    ] {
        for (k, (name, p)) in problems(file).into_iter().enumerate().step_by(5) {
            let Ok(mut solver) = Solver::new(&p, settings) else {
                continue;
            };
            if solver.solve().status != Status::Optimal {
                continue;
            }
            if solver.rank() < 6 {
                continue; // the unreachable rows become reachable under perturbation
            }
            let c = cotangent(&p, k as u64 + 1);
            let mut g = Gradients::new(p.contacts.len());
            let vjp = solver
                .forces_vjp_with(&c, &options, &mut g)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            steps.push(vjp.newton_steps);
            let eval = |q: &Problem| {
                fop_workspace::finite_diff::weighted_smoothed_forces(q, settings, vjp.t, &c)
            };
            let force = solver
                .solution()
                .forces()
                .flatten()
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            tally.problems += 1;
            *by_objective.entry(p.objective.name()).or_insert(0) += 1;
            for d in sample(&p) {
                let Some((fd, agreement)) =
                    fop_workspace::finite_diff::richardson_adaptive(&p, d, &eval)
                else {
                    continue;
                };
                // Differences that do not settle (to 1e-4 between two steps) cannot check
                // anything; they are counted with the kinks. The rest must agree to within
                // ten times their own spread (and at most 1e-4 of the scale).
                if agreement > 1e-4 {
                    tally.kinks += 1;
                    continue;
                }
                let spread = 10.0 * agreement * fd.abs() / d.scale(&p, force);
                tally.check(&name, &p, d, force, d.of(&g), fd, spread.max(1e-6));
            }
        }
    }
    assert!(
        tally.kinks * 20 < tally.compared,
        "{} of {} differences unsettled",
        tally.kinks,
        tally.compared
    );
    steps.sort_unstable();
    eprintln!(
        "VJP Newton steps to the central point: median {} max {} ({by_objective:?})",
        steps[steps.len() / 2],
        steps[steps.len() - 1]
    );
    tally.assert_clean("forces VJP against the smoothed forces");
}

#[test]
fn forces_vjp_approximates_the_optimal_forces_derivative() {
    // Against differences of the certified optimal forces themselves (solves at 1e-10), on
    // grasps whose forces are unique and smooth (`differentiable`): the linearisation's error
    // (the central point's gap, 1e-7). Forces of a solve at a gap ε are only good to about
    // sqrt(ε) along directions the objective is flat in, so a difference counts only where
    // two steps agree to 1e-3 (the others are counted with the kinks).
    let settings = Settings::with_rel_tol(FD_TOL);
    let mut tally = Tally::default();
    let mut errors = Vec::new();
    let mut unsettled = std::collections::BTreeMap::new();
    for file in [
        "objectives-bounds.jsonl",
        "grasp-soft.jsonl",
        "gradients/gradients.jsonl",
    ] {
        for (k, (name, p)) in problems(file).into_iter().enumerate().step_by(5) {
            let Ok(mut solver) = Solver::new(&p, settings) else {
                continue;
            };
            if solver.solve().status != Status::Optimal || solver.rank() < 6 {
                continue;
            }
            let mut vg = Gradients::new(p.contacts.len());
            if !solver.value_gradients(&mut vg).unwrap().differentiable {
                continue;
            }
            let c = cotangent(&p, k as u64 + 1);
            let mut g = Gradients::new(p.contacts.len());
            solver
                .forces_vjp(&c, &mut g)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let eval = |q: &Problem| fop_workspace::finite_diff::weighted_forces(q, settings, &c);
            let force = solver
                .solution()
                .forces()
                .flatten()
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            tally.problems += 1;
            for d in sample(&p) {
                let Some((fd, agreement)) =
                    fop_workspace::finite_diff::richardson_adaptive(&p, d, &eval)
                else {
                    continue;
                };
                let e = unsettled.entry(p.objective.name()).or_insert((0, 0));
                e.1 += 1;
                if agreement > 1e-3 {
                    e.0 += 1;
                    tally.kinks += 1;
                    continue;
                }
                errors.push(error(&p, d, force, d.of(&g), fd));
                let spread = 10.0 * agreement * fd.abs() / d.scale(&p, force);
                // The product differentiates the central point at a gap of 1e-7, not the
                // optimum: it is the optimal forces' derivative only to the linearisation's
                // error, measured here (median and tail printed below, median asserted).
                tally.check(&name, &p, d, force, d.of(&g), fd, spread.max(2e-2));
            }
        }
    }
    eprintln!("unsettled (of differences) by objective: {unsettled:?}");
    // Differences of optimal forces solved at 1e-10 settle (two steps agreeing to 1e-3) on
    // about three in four entries here; at most 30 % may be left out. (A difference whose
    // solves are not all decided is not counted at all: since the primal–dual engine's
    // last-resort correction, `solver/pd/dikin.rs`, decides more of the perturbed sum_force
    // solves, where the forces are not unique, about 25 % are counted and unsettled.)
    assert!(
        tally.kinks * 10 <= 3 * (tally.kinks + tally.compared),
        "{} of {} differences unsettled",
        tally.kinks,
        tally.kinks + tally.compared
    );
    errors.sort_by(f64::total_cmp);
    eprintln!(
        "VJP against the optimal forces: median error {:.1e}, 99th percentile {:.1e}, largest {:.1e} of scale",
        errors[errors.len() / 2],
        errors[errors.len() * 99 / 100],
        errors[errors.len() - 1]
    );
    assert!(
        errors[errors.len() / 2] <= 1e-4,
        "median error {:.1e}",
        errors[errors.len() / 2]
    );
    tally.assert_clean("forces VJP against the optimal forces");
}

#[test]
fn residual_of_infeasible_grasps_has_gradients_toward_feasibility() {
    let mut tally = Tally::default();
    let mut descents = 0;
    let mut unconverged = Vec::new();
    for file in [
        "objectives-bounds.jsonl",
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
    ] {
        for (name, p) in problems(file) {
            let Ok(mut solver) = Solver::new(&p, Settings::with_rel_tol(1e-8)) else {
                continue;
            };
            if !solver.solve().status.is_infeasible() {
                continue;
            }
            let mut g = Gradients::new(p.contacts.len());
            let r = match solver
                .residual_gradients(&fop::gradient::ResidualOptions::default(), &mut g)
            {
                Ok(r) => r,
                Err(e) => {
                    unconverged.push(format!("{file} {name}: {e}"));
                    continue;
                }
            };
            assert!(
                r.value > 0.0,
                "{name}: an infeasible grasp has a positive residual"
            );
            assert!(
                g.contacts.iter().all(|c| c
                    .position
                    .iter()
                    .chain(&c.normal)
                    .all(|x| x.is_finite()))
            );
            let limit = r.force_limit;
            let eval = |q: &Problem| fop_workspace::finite_diff::residual(q, limit);
            tally.problems += 1;
            for d in sample(&p) {
                let Some(fd) =
                    fop_workspace::finite_diff::difference_of(&p, d, r.value, 1e-9, 1.0, &eval)
                else {
                    continue;
                };
                if fd.kink {
                    tally.kinks += 1;
                    continue;
                }
                // The μ, γ and bound components come from the barrier's multipliers at the
                // final central point (`residual.rs`): good to a few percent of themselves.
                let tol = match d {
                    Datum::Mu(_)
                    | Datum::Torsion(_)
                    | Datum::MaxNormal(_)
                    | Datum::MinNormal(_) => {
                        (0.1 * fd.central.abs() / d.scale(&p, r.value)).max(1e-4)
                    }
                    _ => 1e-4,
                };
                tally.check(&name, &p, d, r.value, d.of(&g), fd.central, tol);
            }
            // A small step of the positions along −∇ρ lowers ρ.
            let gn: f64 = g
                .contacts
                .iter()
                .flat_map(|c| c.position)
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt();
            if gn > 0.0 {
                let mut q = p.clone();
                let step = 1e-4 * fop_workspace::finite_diff::grasp_size(&p) / gn;
                for (c, gc) in q.contacts.iter_mut().zip(&g.contacts) {
                    for k in 0..3 {
                        c.position[k] -= step * gc.position[k];
                    }
                }
                let Some(after) = eval(&q) else {
                    unconverged.push(format!(
                        "{file} {name}: the residual after the descent step"
                    ));
                    continue;
                };
                assert!(after < r.value, "{name}: ρ {} → {after} along −∇ρ", r.value);
                descents += 1;
            }
        }
    }
    assert!(tally.problems >= 20, "{} infeasible grasps", tally.problems);
    eprintln!("{descents} descents");
    // The residual's barrier method must converge on nearly every infeasible grasp (the
    // others get an error, never a NaN).
    eprintln!(
        "{} residuals unconverged:\n{}",
        unconverged.len(),
        unconverged.join("\n")
    );
    assert!(
        unconverged.len() * 10 <= tally.problems + unconverged.len(),
        "{} of {} residuals unconverged",
        unconverged.len(),
        tally.problems + unconverged.len()
    );
    tally.assert_clean("infeasibility residual");
}
