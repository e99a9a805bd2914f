//! Worst case over a wrench box: the corpus `wrench-box.jsonl`, and short-circuiting and
//! warm start never changing the family's answer on generated boxes.

use fop::family::{BoxOptions, VertexOrder, WorstCase, WrenchBox, worst_case};
use fop::{Problem, Settings, Solver, Status};
use fop_workspace::corpus;

const REL: f64 = 1e-3;

fn parse_box(v: &serde_json::Value) -> WrenchBox {
    let arr = |x: &serde_json::Value| -> [f64; 6] {
        let a: Vec<f64> = x
            .as_array()
            .expect("array")
            .iter()
            .map(|e| e.as_f64().expect("number"))
            .collect();
        a.try_into().expect("6 numbers")
    };
    WrenchBox {
        lower: arr(&v["lower"]),
        upper: arr(&v["upper"]),
    }
}

fn run(problem: &Problem, bx: &WrenchBox, opts: &BoxOptions) -> WorstCase {
    let mut solver = Solver::new(problem, Settings::with_rel_tol(REL)).unwrap();
    worst_case(&mut solver, bx, opts).unwrap()
}

/// Two certified intervals for the same worst case must overlap.
fn assert_same_answer(a: &WorstCase, b: &WorstCase, tag: &str) {
    assert_eq!(a.status.is_infeasible(), b.status.is_infeasible(), "{tag}");
    if a.status == Status::Optimal && b.status == Status::Optimal {
        assert!(
            a.lower_bound <= b.value * (1.0 + 1e-9),
            "{tag}: {a:?} {b:?}"
        );
        assert!(b.lower_bound <= a.value * (1.0 + 1e-9), "{tag}");
    }
}

#[test]
fn worst_case_matches_the_corpus() {
    let cases = corpus::load("wrench-box.jsonl");
    assert!(!cases.is_empty());
    for c in &cases {
        let bx = parse_box(&c.problem_json["wrench_box"]);
        let r = c.reference["worst_case"].as_f64().expect("worst_case");
        for opts in [
            BoxOptions::default(),
            BoxOptions {
                warm_start: false,
                short_circuit: false,
                ..BoxOptions::default()
            },
        ] {
            let w = run(&c.problem, &bx, &opts);
            let tag = format!("{} {opts:?}", c.name);
            assert_eq!(w.status, Status::Optimal, "{tag}");
            let slack = 1e-9 * r;
            assert!(
                w.lower_bound <= r + slack && r <= w.value + slack,
                "{tag}: {r} not in [{}, {}]",
                w.lower_bound,
                w.value
            );
            assert!(w.value <= r * (1.0 + 2.0 * REL), "{tag}");
            // The reported vertex is a vertex of the box.
            let b = w.vertex_index.expect("vertex");
            assert_eq!(w.vertex, if b < 64 { bx.vertex(b) } else { bx.centre() });
        }
    }
}

#[test]
fn short_circuit_warm_start_order_and_threads_keep_the_answer() {
    // Generated families: every corpus grasp with boxes of several sizes around its wrench.
    let mut files = corpus::load("wrench-box.jsonl");
    files.extend(corpus::load("grasp-point.jsonl").into_iter().step_by(50));
    let mut compared = 0;
    for c in &files {
        for fraction in [0.25, 0.6] {
            let bx = WrenchBox::around(&c.problem.wrench, fraction);
            let base = run(
                &c.problem,
                &bx,
                &BoxOptions {
                    warm_start: false,
                    short_circuit: false,
                    order: VertexOrder::Natural,
                    threads: 1,
                },
            );
            if !matches!(base.status, Status::Optimal | Status::Infeasible) {
                continue;
            }
            let variants = [
                (false, VertexOrder::Natural, 1),
                (false, VertexOrder::Gradient, 1),
                (true, VertexOrder::Gray, 1),
                (true, VertexOrder::Gradient, 1),
                (true, VertexOrder::Gradient, 2),
            ];
            for (warm_start, order, threads) in variants {
                let opts = BoxOptions {
                    warm_start,
                    short_circuit: true,
                    order,
                    threads,
                };
                let w = run(&c.problem, &bx, &opts);
                assert_same_answer(&base, &w, &format!("{} ±{fraction} {opts:?}", c.name));
                if base.status == Status::Optimal {
                    // Every member is decided: none skipped when all are feasible.
                    assert_eq!(w.stats.fops, 65);
                    assert!(w.stats.short_circuited <= 64);
                }
                compared += 1;
            }
        }
    }
    assert!(compared > 100);
}
