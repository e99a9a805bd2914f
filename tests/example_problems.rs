//! The example problems in `examples/problems/` (the README's "first five minutes"): every
//! file is valid under `docs/problem-format.md`, carries a reference, and both clarabel (an
//! independent generic conic solver) and fop agree with that reference: the optimal value,
//! infeasibility, the force-closure verdict and measure G, and the worst case over a wrench
//! box.

use std::path::{Path, PathBuf};

use fop::family::{BoxOptions, ClosureOptions, UnitWrenches, WrenchBox, force_closure, worst_case};
use fop::{Problem, Settings, Solver, Status};
use fop_models::format::{ProblemFile, read_problems};
use fop_workspace::clarabel_ref::{self, ClarabelAnswer, ClarabelFop};
use serde_json::Value;

/// The files the README lists, each with the kind of reference it carries.
const EXPECTED: [(&str, &str); 6] = [
    ("two-finger-gripper.json", "optimal"),
    ("three-finger-hand.json", "optimal"),
    ("soft-contact-grasp.json", "optimal"),
    ("infeasible.json", "infeasible"),
    ("wrench-box.json", "worst_case"),
    ("closure.jsonl", "force_closure"),
];

/// fop's tolerance in these checks (the `fop` command's default).
const REL: f64 = 1e-6;
/// How far the reference may be from clarabel's answer (both at tight tolerances).
const REF_TOL: f64 = 1e-6;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/problems")
}

/// Every `(file, line, problem, reference)` of the folder.
fn entries() -> Vec<(String, usize, ProblemFile, Value)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir())
        .expect("examples/problems exists")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("json" | "jsonl")
            )
        })
        .collect();
    files.sort();
    let mut out = Vec::new();
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let docs = read_problems(&text);
        assert!(!docs.is_empty(), "{name}: no problem");
        for e in docs {
            let p = e
                .problem
                .unwrap_or_else(|err| panic!("{name}: not a valid problem: {err}"));
            p.validate()
                .unwrap_or_else(|err| panic!("{name}:{}: {err}", e.line));
            let r = e
                .reference
                .unwrap_or_else(|| panic!("{name}:{}: no reference", e.line));
            out.push((name.clone(), e.line, p, r));
        }
    }
    out
}

fn clarabel(problem: &Problem, wrench: &[f64; 6]) -> ClarabelAnswer {
    let mut c = ClarabelFop::new(problem, clarabel_ref::settings(1e-10));
    c.set_wrench(wrench);
    c.solve()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= REF_TOL * (1.0 + a.abs().max(b.abs()))
}

/// fop's certified interval `[lower, upper]` contains `v` (up to the reference's roundoff).
fn brackets(lower: f64, upper: f64, v: f64) -> bool {
    let slack = 1e-9 * (1.0 + v.abs());
    lower <= v + slack && v <= upper + slack
}

fn check_optimal(tag: &str, problem: &Problem, v: f64) {
    match clarabel(problem, &problem.wrench) {
        ClarabelAnswer::Optimal(c) => assert!(close(c, v), "{tag}: clarabel says {c}, file {v}"),
        other => panic!("{tag}: clarabel says {other:?}"),
    }
    let mut s = Solver::new(problem, Settings::with_rel_tol(REL)).unwrap();
    let sol = s.solve();
    assert_eq!(sol.status, Status::Optimal, "{tag}");
    assert!(brackets(sol.lower_bound, sol.value, v), "{tag}: {sol:?}");
}

fn check_infeasible(tag: &str, problem: &Problem) {
    assert_eq!(
        clarabel(problem, &problem.wrench),
        ClarabelAnswer::Infeasible,
        "{tag}"
    );
    let mut s = Solver::new(problem, Settings::with_rel_tol(REL)).unwrap();
    let sol = s.solve();
    assert!(sol.status.is_infeasible(), "{tag}: {:?}", sol.status);
    // The certificate v: vᵀw > 0 (its dual-cone conditions are checked by tests/corpus.rs).
    let vw: f64 = sol
        .dual
        .iter()
        .zip(&problem.wrench)
        .map(|(a, b)| a * b)
        .sum();
    assert!(vw > 0.0, "{tag}: vᵀw = {vw}");
}

fn check_closure(tag: &str, problem: &Problem, reference: &Value) {
    let fc = reference["force_closure"].as_bool().expect("force_closure");
    // Clarabel over the 12 unit wrenches ±e_k, torques about the global origin.
    let mut g = 0.0f64;
    let mut all = true;
    for w in UnitWrenches::Axes.wrenches() {
        match clarabel(problem, &w) {
            ClarabelAnswer::Optimal(v) => g = g.max(v),
            ClarabelAnswer::Infeasible => all = false,
            other => panic!("{tag}: clarabel says {other:?} for {w:?}"),
        }
    }
    assert_eq!(all, fc, "{tag}: clarabel's verdict");
    let r = force_closure(
        problem,
        Settings::with_rel_tol(REL),
        &ClosureOptions::default(),
    )
    .unwrap();
    assert_eq!(r.is_closure(), fc, "{tag}: {:?}", r.verdict);
    if fc {
        let file = reference["closure_measure"]
            .as_f64()
            .expect("closure_measure");
        assert!(close(g, file), "{tag}: clarabel G {g}, file {file}");
        assert!(brackets(r.measure_lower, r.measure, file), "{tag}: {r:?}");
    }
}

fn check_worst_case(tag: &str, p: &ProblemFile, problem: &Problem, reference: &Value) {
    let file = reference["worst_case"].as_f64().expect("worst_case");
    let b = p.wrench_box.as_ref().expect("wrench_box");
    let bx = WrenchBox {
        lower: b.lower,
        upper: b.upper,
    };
    let mut worst = 0.0f64;
    for k in 0..64 {
        match clarabel(problem, &bx.vertex(k)) {
            ClarabelAnswer::Optimal(v) => worst = worst.max(v),
            other => panic!("{tag}: clarabel says {other:?} at vertex {k}"),
        }
    }
    assert!(close(worst, file), "{tag}: clarabel {worst}, file {file}");
    let mut s = Solver::new(problem, Settings::with_rel_tol(REL)).unwrap();
    let w = worst_case(&mut s, &bx, &BoxOptions::default()).unwrap();
    assert_eq!(w.status, Status::Optimal, "{tag}");
    assert!(brackets(w.lower_bound, w.value, file), "{tag}: {w:?}");
}

#[test]
fn the_example_problems_are_all_there() {
    for (name, kind) in EXPECTED {
        let text = std::fs::read_to_string(dir().join(name))
            .unwrap_or_else(|e| panic!("examples/problems/{name}: {e}"));
        let has = read_problems(&text).iter().any(|e| {
            e.reference.as_ref().is_some_and(|r| match kind {
                "optimal" | "infeasible" => r["status"] == kind,
                other => r.get(other).is_some(),
            })
        });
        assert!(has, "examples/problems/{name}: no {kind} reference");
    }
}

#[test]
fn every_example_problem_meets_its_reference() {
    let all = entries();
    // closure.jsonl holds two problems.
    assert!(all.len() > EXPECTED.len(), "{} problems", all.len());
    for (file, line, p, reference) in &all {
        let tag = format!("{file}:{line} {}", p.name.as_deref().unwrap_or(""));
        let problem = p.to_problem();
        if reference.get("force_closure").is_some() {
            check_closure(&tag, &problem, reference);
        } else if reference.get("worst_case").is_some() {
            check_worst_case(&tag, p, &problem, reference);
        } else {
            match reference["status"].as_str() {
                Some("optimal") => {
                    check_optimal(&tag, &problem, reference["value"].as_f64().unwrap())
                }
                Some("infeasible") => check_infeasible(&tag, &problem),
                other => panic!("{tag}: unknown reference {other:?}"),
            }
        }
    }
}

/// The soft-contact example needs its soft contacts: the same grasp with point contacts
/// cannot resist the twist about the finger axis (that is `infeasible.json`).
#[test]
fn the_soft_example_is_the_infeasible_one_with_torsion() {
    let all = entries();
    let get = |f: &str| all.iter().find(|e| e.0 == f).map(|e| e.2.clone()).unwrap();
    let (soft, point) = (get("soft-contact-grasp.json"), get("infeasible.json"));
    assert_eq!(soft.wrench, point.wrench);
    for (s, p) in soft.contacts.iter().zip(&point.contacts) {
        assert_eq!((s.position, s.normal, s.mu), (p.position, p.normal, p.mu));
        assert!(s.torsion.is_some() && p.torsion.is_none());
    }
}
