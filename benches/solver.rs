//! Core solver benchmarks (issue 2): fop against clarabel, scaling in M, and one structured
//! Newton step against a dense factorisation of the same KKT system.
//!
//! ```text
//! cargo bench --bench solver                 # everything (~5 min on 2 shared cores)
//! cargo bench --bench solver -- m5_corpus    # one group
//! ```
//!
//! Every group reports the mean time **per problem** (a bench iteration solves one problem,
//! cycling through the set). Problems, tolerances and statuses are checked before timing:
//! every fop solve must return `Optimal` at ε_rel = 1e-6 and every clarabel solve `Solved` at
//! tol 1e-6 (presolve off).
//!
//! Groups:
//! 1. `m5_corpus`: the M = 5 optimal problems of `grasp-point.jsonl` (max_force) that both
//!    solvers certify at 1e-6 (49 of 51 at the time of writing): fop
//!    `solve_cold` on a built solver, fop setup + solve, clarabel setup + solve, clarabel
//!    `update_b` + re-solve on a built solver.
//! 2. `scaling`: fop `solve_cold`, max_force, point contacts, ε_rel = 1e-6, seeded random
//!    feasible grasps, M = 5 … 1000 (throughput = M, so time/M = 1/throughput).
//! 3. `newton_step`: one structured Newton step (assembly, block factorisations, back
//!    substitution) vs a dense faer LBLᵀ (Bunch–Kaufman) factor + solve of the (3M+7)² KKT
//!    matrix, single-threaded, matrix prebuilt.
//! 4. `objectives`: every objective × point/soft, M = 5 (corpus) and M = 100 (random):
//!    fop `solve_cold` vs clarabel setup + solve.

mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::*;
use criterion::{Bencher, BenchmarkId, Criterion, SamplingMode, Throughput};
use criterion::{criterion_group, criterion_main};
use fop::{Objective, Problem, Solver, Status};
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};

/// One bench iteration handles one item, cycling through the set (continuing across
/// criterion's calls), so the reported time is the mean time per item.
fn per_item<T>(b: &mut Bencher, items: &mut [T], mut f: impl FnMut(&mut T)) {
    let n = items.len();
    let mut next = 0;
    b.iter_custom(|iters| {
        let start = Instant::now();
        for _ in 0..iters {
            f(&mut items[next]);
            next = (next + 1) % n;
        }
        start.elapsed()
    });
}

fn fop_solvers(ps: &[Problem]) -> Vec<Solver> {
    ps.iter()
        .map(|p| {
            let mut s = Solver::new(p, fop_settings()).expect("valid problem");
            assert_eq!(s.solve_cold().status, Status::Optimal);
            s
        })
        .collect()
}

fn clarabel_solvers(ps: &[Problem]) -> Vec<(ClarabelFop, [f64; 6])> {
    ps.iter()
        .map(|p| {
            let mut c = ClarabelFop::new(p, settings(TOL));
            assert!(matches!(c.solve(), ClarabelAnswer::Optimal(_)));
            (c, p.wrench)
        })
        .collect()
}

fn bench_fop_cold(b: &mut Bencher, ps: &[Problem]) {
    let mut solvers = fop_solvers(ps);
    per_item(b, &mut solvers, |s| {
        black_box(s.solve_cold().value);
    });
}

fn bench_clarabel_fresh(b: &mut Bencher, ps: &[Problem]) {
    for p in ps {
        assert!(matches!(clarabel_check(p).0, ClarabelAnswer::Optimal(_)));
    }
    let mut items: Vec<&Problem> = ps.iter().collect();
    per_item(b, &mut items, |p| {
        let mut c = ClarabelFop::new(p, settings(TOL));
        black_box(c.solve());
    });
}

fn m5_corpus(c: &mut Criterion) {
    let ps = corpus_m5("grasp-point.jsonl");
    assert!(ps.len() >= 45, "only {} M=5 certified problems", ps.len());
    let mut g = c.benchmark_group("m5_corpus");
    g.bench_function("fop_solve_cold", |b| bench_fop_cold(b, &ps));
    g.bench_function("fop_setup_and_solve", |b| {
        let mut items: Vec<&Problem> = ps.iter().collect();
        per_item(b, &mut items, |p| {
            let mut s = Solver::new(p, fop_settings()).expect("valid problem");
            black_box(s.solve_cold().value);
        });
    });
    g.bench_function("clarabel_setup_and_solve", |b| bench_clarabel_fresh(b, &ps));
    g.bench_function("clarabel_update_b_resolve", |b| {
        let mut items = clarabel_solvers(&ps);
        per_item(b, &mut items, |(c, w)| {
            c.set_wrench(w);
            black_box(c.solve());
        });
    });
    g.finish();
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling");
    for &m in &SIZES {
        let count = if m <= 100 { 4 } else { 2 };
        let ps = feasible_grasps(1, m, false, count, false);
        g.throughput(Throughput::Elements(m as u64));
        if m >= 500 {
            g.sampling_mode(SamplingMode::Flat);
        }
        g.bench_with_input(BenchmarkId::new("fop_solve_cold", m), &ps, |b, ps| {
            bench_fop_cold(b, ps)
        });
    }
    g.finish();
}

fn newton_step(c: &mut Criterion) {
    faer::set_global_parallelism(faer::Par::Seq);
    let mut g = c.benchmark_group("newton_step");
    for &m in &SIZES {
        let p = &feasible_grasps(2, m, false, 1, false)[0];
        let mut k = dense_kkt(p, 1e-3);
        assert_eq!(k.n, 3 * m + 7);
        let err = rel_err(&dense_lblt(&k.a, &k.b), &k.step);
        assert!(
            err < 1e-6,
            "M={m}: dense and structured steps differ by {err:e}"
        );
        g.throughput(Throughput::Elements(m as u64));
        g.bench_function(BenchmarkId::new("structured", m), |b| {
            b.iter(|| assert!(k.solver.structured_newton_step()))
        });
        if m >= 100 {
            g.sampling_mode(SamplingMode::Flat);
        }
        g.bench_function(BenchmarkId::new("dense_lblt", m), |b| {
            b.iter(|| black_box(dense_lblt(&k.a, &k.b)))
        });
    }
    g.finish();
}

fn objectives(c: &mut Criterion) {
    let mut g = c.benchmark_group("objectives");
    for (m, sets) in objective_sets() {
        for (soft, base) in sets.iter() {
            for obj in Objective::ALL {
                // Keep the problems both solvers solve (all of them, in practice).
                let ps: Vec<Problem> = with_objective(base, obj)
                    .into_iter()
                    .filter(|p| {
                        fop_check(p).0 == Status::Optimal
                            && matches!(clarabel_check(p).0, ClarabelAnswer::Optimal(_))
                    })
                    .collect();
                assert!(!ps.is_empty());
                let tag = format!("{}/{}/M{m}", obj.name(), model_name(*soft));
                g.bench_with_input(BenchmarkId::new("fop_solve_cold", &tag), &ps, |b, ps| {
                    bench_fop_cold(b, ps)
                });
                g.bench_with_input(
                    BenchmarkId::new("clarabel_setup_and_solve", &tag),
                    &ps,
                    |b, ps| bench_clarabel_fresh(b, ps),
                );
            }
        }
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_millis(1500))
}

criterion_group! {
    name = benches;
    config = config();
    targets = m5_corpus, scaling, newton_step, objectives
}
criterion_main!(benches);
