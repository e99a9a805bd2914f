//! Reproducible solver benchmark report (issue 2): prints markdown tables of fop against
//! clarabel (ε_rel = tol = 1e-6, clarabel presolve off), fop's scaling in M, and one structured
//! Newton step against dense faer factorisations of the same KKT system, with the issue's
//! targets marked met / not met. The same problem sets as `cargo bench --bench solver`.
//!
//! ```text
//! cargo run --release --example bench_report [-- --batches 7 --batch-ms 100]
//! ```
//!
//! Each figure is the median over `--batches` batches of the mean time per problem within a
//! batch (a batch repeats the whole problem set for at least `--batch-ms`), timed with
//! `std::time::Instant`; the median keeps the figures stable on a shared, noisy machine.

#[path = "../../benches/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::*;
use fop::{Objective, Problem, Solver, Status};
use fop_workspace::arg;
use fop_workspace::clarabel_ref::{ClarabelAnswer, ClarabelFop, settings};

struct Timer {
    batches: usize,
    batch: Duration,
}

impl Timer {
    /// Median over batches of the time per call of `f`, in seconds; `f` handles `items`
    /// problems per call.
    fn per_item(&self, items: usize, mut f: impl FnMut()) -> f64 {
        // Warm up and calibrate the batch length.
        let start = Instant::now();
        let mut calls = 0u32;
        while calls == 0 || start.elapsed() < self.batch / 2 {
            f();
            calls += 1;
        }
        let per_call = start.elapsed() / calls;
        let reps = (self.batch.as_secs_f64() / per_call.as_secs_f64()).ceil() as usize;
        let reps = reps.max(1);
        let mut samples: Vec<f64> = (0..self.batches)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..reps {
                    f();
                }
                t.elapsed().as_secs_f64() / (reps * items) as f64
            })
            .collect();
        samples.sort_by(f64::total_cmp);
        samples[samples.len() / 2]
    }
}

fn us(s: f64) -> String {
    if s >= 1e-2 {
        format!("{:.1} ms", s * 1e3)
    } else if s >= 1e-4 {
        format!("{:.0} µs", s * 1e6)
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

fn mean(xs: impl Iterator<Item = u32>) -> f64 {
    let v: Vec<u32> = xs.collect();
    v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64
}

/// Mean fop cold-solve time per problem (built solvers) and mean Newton steps.
fn fop_cold(t: &Timer, ps: &[Problem]) -> (f64, f64) {
    let mut solvers: Vec<Solver> = ps
        .iter()
        .map(|p| Solver::new(p, fop_settings()).expect("valid problem"))
        .collect();
    let steps = mean(solvers.iter_mut().map(|s| {
        let sol = s.solve_cold();
        assert_eq!(sol.status, Status::Optimal);
        sol.steps.total()
    }));
    let time = t.per_item(ps.len(), || {
        for s in solvers.iter_mut() {
            black_box(s.solve_cold().value);
        }
    });
    (time, steps)
}

/// Mean clarabel setup + solve time per problem and mean interior-point iterations.
fn clarabel_fresh(t: &Timer, ps: &[Problem]) -> (f64, f64) {
    let iters = mean(ps.iter().map(|p| {
        let (a, it) = clarabel_check(p);
        assert!(matches!(a, ClarabelAnswer::Optimal(_)), "clarabel: {a:?}");
        it
    }));
    let time = t.per_item(ps.len(), || {
        for p in ps {
            let mut c = ClarabelFop::new(p, settings(TOL));
            black_box(c.solve());
        }
    });
    (time, iters)
}

fn verdict(ok: bool) -> &'static str {
    if ok { "**met**" } else { "**not met**" }
}

fn main() {
    faer::set_global_parallelism(faer::Par::Seq);
    let t = Timer {
        batches: arg::<u64>("--batches", 7) as usize,
        batch: Duration::from_millis(arg::<u64>("--batch-ms", 100)),
    };
    let mut verdicts = Vec::new();

    // 1. M = 5 corpus, max_force, point contacts.
    let named = corpus_m5_named("grasp-point.jsonl");
    let (ps, dropped) = split_certified(&named);
    let (fop_t, fop_steps) = fop_cold(&t, &ps);
    // Every M = 5 optimal line, including those fop leaves uncertified at 1e-6.
    let mut all: Vec<Solver> = named
        .iter()
        .map(|(_, p)| Solver::new(p, fop_settings()).expect("valid problem"))
        .collect();
    let all_steps = mean(all.iter_mut().map(|s| s.solve_cold().steps.total()));
    let all_t = t.per_item(all.len(), || {
        for s in all.iter_mut() {
            black_box(s.solve_cold().value);
        }
    });
    let fop_setup_t = t.per_item(ps.len(), || {
        for p in &ps {
            let mut s = Solver::new(p, fop_settings()).expect("valid problem");
            black_box(s.solve_cold().value);
        }
    });
    let (cl_t, cl_iters) = clarabel_fresh(&t, &ps);
    let mut cls: Vec<ClarabelFop> = ps
        .iter()
        .map(|p| ClarabelFop::new(p, settings(TOL)))
        .collect();
    let cl_upd_t = t.per_item(ps.len(), || {
        for (c, p) in cls.iter_mut().zip(&ps) {
            c.set_wrench(&p.wrench);
            black_box(c.solve());
        }
    });
    println!(
        "## 1. M = 5 cold solves, grasp-point.jsonl (max_force, ε = 1e-6)\n\n{} of the {} M = 5 \
         lines with an optimal reference are certified by both solvers and timed; left out:\n",
        ps.len(),
        named.len()
    );
    for d in &dropped {
        println!("- {d}");
    }
    println!();
    println!("| solver | time / problem | Newton steps / IP iterations (mean) |");
    println!("|---|---:|---:|");
    println!(
        "| fop `solve_cold` (solver built) | {} | {fop_steps:.1} |",
        us(fop_t)
    );
    println!(
        "| fop `Solver::new` + `solve_cold` | {} | {fop_steps:.1} |",
        us(fop_setup_t)
    );
    println!(
        "| fop `solve_cold`, all {} lines incl. uncertified | {} | {all_steps:.1} |",
        named.len(),
        us(all_t)
    );
    println!("| clarabel setup + solve | {} | {cl_iters:.1} |", us(cl_t));
    println!(
        "| clarabel `update_b` + re-solve | {} | {cl_iters:.1} |",
        us(cl_upd_t)
    );
    println!();
    println!("| speed-up (clarabel time / fop time) | ratio |");
    println!("|---|---:|");
    println!(
        "| clarabel setup + solve / fop `solve_cold` | {:.1}× |",
        cl_t / fop_t
    );
    println!(
        "| clarabel `update_b` re-solve / fop `solve_cold` | {:.1}× |",
        cl_upd_t / fop_t
    );
    println!(
        "| clarabel setup + solve / fop setup + solve | {:.1}× |",
        cl_t / fop_setup_t
    );
    println!();
    verdicts.push(format!(
        "- fop ≥ 50× faster than clarabel at M = 5, point, max_force, cold 1e-6: {:.1}× vs \
         clarabel setup + solve, {:.1}× vs `update_b` re-solve → {} / {}",
        cl_t / fop_t,
        cl_upd_t / fop_t,
        verdict(cl_t / fop_t >= 50.0),
        verdict(cl_upd_t / fop_t >= 50.0)
    ));

    // 2. Scaling.
    println!(
        "## 2. Scaling: fop `solve_cold`, max_force, point contacts, ε = 1e-6, random grasps\n"
    );
    println!(
        "| M | problems | fop time / solve | Newton steps | time / M | time/M ÷ time/M at M=5 | \
         clarabel setup + solve | speed-up |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut per_m = Vec::new();
    for &m in &SIZES {
        let count = if m <= 100 { 4 } else { 2 };
        let ps = feasible_grasps(1, m, false, count, true);
        let (ft, steps) = fop_cold(&t, &ps);
        let (ct, _) = clarabel_fresh(&t, &ps);
        let tm = ft / m as f64;
        per_m.push(tm);
        println!(
            "| {m} | {count} | {} | {steps:.1} | {:.2} µs | {:.2} | {} | {:.1}× |",
            us(ft),
            tm * 1e6,
            tm / per_m[0],
            us(ct),
            ct / ft
        );
    }
    println!();
    let (lo, hi) = per_m
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    verdicts.push(format!(
        "- time/M flat within 2× from M = 5 to 1000: max/min = {:.2} (M=5 {:.2} µs, M=1000 \
         {:.2} µs) → {}",
        hi / lo,
        per_m[0] * 1e6,
        per_m[per_m.len() - 1] * 1e6,
        verdict(hi / lo <= 2.0)
    ));

    // 3. Newton step.
    println!(
        "## 3. One Newton step: structured O(M) vs dense faer factor + solve of the (3M+7)² KKT \
         system (single thread)\n"
    );
    println!(
        "| M | n = 3M+7 | structured step | structured / M | dense LBLᵀ | dense LU | \
         LBLᵀ / structured | ‖Δ_LBLᵀ − Δ‖/‖Δ‖ |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &m in &SIZES {
        let p = &feasible_grasps(2, m, false, 1, false)[0];
        let mut k = dense_kkt(p, 1e-3);
        let err = rel_err(&dense_lblt(&k.a, &k.b), &k.step);
        let st = t.per_item(1, || assert!(k.solver.structured_newton_step()));
        let few = Timer {
            batches: if m >= 500 { 3 } else { t.batches },
            batch: t.batch,
        };
        let lb = few.per_item(1, || {
            black_box(dense_lblt(&k.a, &k.b));
        });
        let lu = few.per_item(1, || {
            black_box(dense_lu(&k.a, &k.b));
        });
        println!(
            "| {m} | {} | {} | {:.0} ns | {} | {} | {:.0}× | {err:.1e} |",
            k.n,
            us(st),
            st / m as f64 * 1e9,
            us(lb),
            us(lu),
            lb / st
        );
    }
    println!();

    // 4. Objectives × contact models.
    println!(
        "## 4. Objectives × contact model: fop `solve_cold` vs clarabel setup + solve (ε = 1e-6)\n"
    );
    println!(
        "M = 5: the M = 5 optimal problems of grasp-point.jsonl / grasp-soft.jsonl with the \
         objective replaced; M = 100: {RANDOM_PER_SET} seeded random grasps per model.\n"
    );
    println!(
        "| objective | contacts | M | problems | fop time | fop Newton steps | clarabel time | \
         clarabel iterations | speed-up |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut worst_m5 = (f64::INFINITY, String::new());
    for (m, sets) in objective_sets() {
        for (soft, base) in sets.iter() {
            for obj in Objective::ALL {
                let all = with_objective(base, obj);
                let ps: Vec<Problem> = all
                    .iter()
                    .filter(|p| {
                        fop_check(p).0 == Status::Optimal
                            && matches!(clarabel_check(p).0, ClarabelAnswer::Optimal(_))
                    })
                    .cloned()
                    .collect();
                let dropped = all.len() - ps.len();
                let (ft, fs) = fop_cold(&t, &ps);
                let (ct, ci) = clarabel_fresh(&t, &ps);
                let note = if dropped > 0 {
                    format!(" ({dropped} dropped)")
                } else {
                    String::new()
                };
                println!(
                    "| {} | {} | {m} | {}{note} | {} | {fs:.1} | {} | {ci:.1} | {:.1}× |",
                    obj.name(),
                    model_name(*soft),
                    ps.len(),
                    us(ft),
                    us(ct),
                    ct / ft
                );
                let is_headline = obj == Objective::MaxForce && !*soft;
                if m == 5 && !is_headline && ct / ft < worst_m5.0 {
                    worst_m5 = (ct / ft, format!("{} / {}", obj.name(), model_name(*soft)));
                }
            }
        }
    }
    println!();
    verdicts.push(format!(
        "- ≥ 30× for the other objectives (and soft contacts) at M = 5 vs clarabel setup + \
         solve: worst {:.1}× ({}) → {}",
        worst_m5.0,
        worst_m5.1,
        verdict(worst_m5.0 >= 30.0)
    ));

    println!("## Targets\n");
    for v in verdicts {
        println!("{v}");
    }
}
