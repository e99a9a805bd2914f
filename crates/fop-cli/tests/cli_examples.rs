//! The README's "first five minutes": the `fop` commands on `examples/problems/` work and
//! give the answers the files state.

mod common;
use std::path::PathBuf;

use common::{code, fop, stderr, stdout};

fn problems_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../examples/problems")
}

fn problem(name: &str) -> String {
    problems_dir().join(name).to_str().unwrap().to_string()
}

fn every_problem_file() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(problems_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("json" | "jsonl")
            )
        })
        .map(|p| p.to_str().unwrap().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn check_agrees_with_every_example_reference() {
    let files = every_problem_file();
    assert!(files.len() >= 6, "{files:?}");
    let mut args = vec!["check"];
    args.extend(files.iter().map(String::as_str));
    let o = fop(&args, b"");
    assert_eq!(code(&o), 0, "{}\n{}", stdout(&o), stderr(&o));
    for f in &files {
        let name = std::path::Path::new(f)
            .file_name()
            .unwrap()
            .to_str()
            .unwrap();
        let row = stdout(&o)
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row for {name}"))
            .to_string();
        let cols: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cols[1], cols[2], "{name}: not every line agrees: {row}");
    }
}

fn solve_one(name: &str) -> serde_json::Value {
    let o = fop(&["solve", &problem(name)], b"");
    assert_eq!(code(&o), 0, "{name}: {}", stderr(&o));
    serde_json::from_str(stdout(&o).lines().next().unwrap()).unwrap()
}

#[test]
fn solve_gives_the_stated_status() {
    for (name, status) in [
        ("two-finger-gripper.json", "optimal"),
        ("three-finger-hand.json", "optimal"),
        ("soft-contact-grasp.json", "optimal"),
        ("infeasible.json", "infeasible"),
    ] {
        let r = solve_one(name);
        assert_eq!(r["status"], status, "{name}: {r}");
        if status == "optimal" {
            assert_eq!(
                r["forces"].as_array().unwrap().len(),
                r["forces_global"].as_array().unwrap().len()
            );
        }
    }
    // The soft contacts carry a torque about their normals: four numbers per contact.
    let soft = solve_one("soft-contact-grasp.json");
    assert!(
        soft["forces"]
            .as_array()
            .unwrap()
            .iter()
            .all(|f| f.as_array().unwrap().len() == 4)
    );
}

#[test]
fn closure_and_worst_case_on_the_examples() {
    let o = fop(&["closure", &problem("closure.jsonl")], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["force_closure"], true);
    assert_eq!(lines[1]["force_closure"], false);
    assert!(lines[1]["failure"]["certificate"].is_array());

    let o = fop(&["worst-case", &problem("wrench-box.json")], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let w: serde_json::Value = serde_json::from_str(stdout(&o).lines().next().unwrap()).unwrap();
    assert_eq!(w["status"], "optimal");
    assert!(w["worst_case"].as_f64().unwrap() > 0.0);
}
