//! `fop check` on the shared corpora and on corpora with planted wrong references.

mod common;
use common::{case_file, code, fop, stderr, stdout, temp_path};

/// The table row of `file` in `fop check` output: (lines, agree, disagree, errors,
/// unreadable, family).
fn row(out: &str, file: &str) -> [usize; 6] {
    let line = out
        .lines()
        .find(|l| l.starts_with(file))
        .unwrap_or_else(|| panic!("no row for {file} in\n{out}"));
    let nums: Vec<usize> = line
        .split_whitespace()
        .skip(1)
        .take(6)
        .map(|x| x.parse().unwrap())
        .collect();
    nums.try_into().unwrap()
}

fn corpus_lines(name: &str) -> usize {
    std::fs::read_to_string(case_file(name))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .count()
}

#[test]
fn check_passes_on_every_fop_corpus() {
    for name in [
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
        "many-contacts.jsonl",
        "objectives-bounds.jsonl",
    ] {
        let o = fop(&["check", case_file(name).to_str().unwrap()], b"");
        let out = stdout(&o);
        assert_eq!(code(&o), 0, "{name}:\n{out}\n{}", stderr(&o));
        let n = corpus_lines(name);
        assert_eq!(row(&out, name), [n, n, 0, 0, 0, 0], "{out}");
    }
}

#[test]
fn family_references_never_disagree() {
    // Force-closure and worst-case lines go through fop::family. A family member that stops
    // undecided is an error (exit 1) and is reported, but no verdict may contradict the
    // reference.
    for name in ["closure.jsonl", "wrench-box.jsonl"] {
        let o = fop(&["check", case_file(name).to_str().unwrap()], b"");
        let out = stdout(&o);
        assert_ne!(code(&o), 2, "{out}");
        let n = corpus_lines(name);
        let [lines, agree, disagree, errors, unreadable, family] = row(&out, name);
        assert_eq!((lines, disagree, unreadable, family), (n, 0, 0, n), "{out}");
        assert_eq!(agree + errors, n);
        if errors > 0 {
            eprintln!("{name}: {errors} family error(s):\n{out}");
        }
    }
}

#[test]
fn planted_wrong_references_are_caught() {
    let text = std::fs::read_to_string(case_file("grasp-point.jsonl")).unwrap();
    let mut optimal = None;
    let mut infeasible = None;
    for l in text.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        match v["reference"]["status"].as_str() {
            Some("optimal") if optimal.is_none() => optimal = Some(v),
            Some("infeasible") if infeasible.is_none() => infeasible = Some(v),
            _ => {}
        }
    }
    let (mut opt, mut inf) = (optimal.unwrap(), infeasible.unwrap());
    let good_opt = opt.clone();
    let v = opt["reference"]["value"].as_f64().unwrap();
    opt["reference"]["value"] = serde_json::json!(v * 1.01);
    // An optimal reference on the infeasible problem.
    inf["reference"] = serde_json::json!({"status": "optimal", "value": 1.0});
    let path = temp_path("planted.jsonl");
    std::fs::write(&path, format!("{good_opt}\n{opt}\n{inf}\n")).unwrap();
    let o = fop(&["check", path.to_str().unwrap()], b"");
    let out = stdout(&o);
    assert_eq!(code(&o), 1, "{out}");
    assert_eq!(row(&out, "fop-cli-test-"), [3, 1, 2, 0, 0, 0], "{out}");
    assert!(
        out.contains(&format!("{}:2", path.display())) && out.contains("DISAGREE"),
        "{out}"
    );
    // A corpus line without a reference cannot be checked: input error.
    std::fs::write(&path, format!("{}\n", good_opt["problem"])).unwrap();
    let o = fop(&["check", path.to_str().unwrap()], b"");
    assert_eq!(code(&o), 2, "{}", stdout(&o));
    assert!(
        stderr(&o).contains("line 1: missing `reference`"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_file(&path).unwrap();
}
