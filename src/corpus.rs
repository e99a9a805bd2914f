//! Reading the reference corpora (`tests/data/*.jsonl`, relative to the workspace root).

use std::path::PathBuf;

use serde_json::Value;

/// `tests/data` relative to the workspace root.
pub fn cases_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

/// The path of corpus file `name` (e.g. `"grasp-point.jsonl"`).
pub fn case_file(name: &str) -> PathBuf {
    cases_dir().join(name)
}

/// One corpus line: the problem and its reference answer.
#[derive(Clone, Debug)]
pub struct Case {
    /// The problem's `name`.
    pub name: String,
    /// The problem.
    pub problem: fop::Problem,
    /// The JSON problem object as written.
    pub problem_json: Value,
    /// The reference object.
    pub reference: Value,
}

impl Case {
    /// Reference status (`"optimal"`, `"infeasible"`), if the reference has one.
    pub fn status(&self) -> Option<&str> {
        self.reference.get("status").and_then(Value::as_str)
    }

    /// Reference optimal value, if any.
    pub fn value(&self) -> Option<f64> {
        self.reference.get("value").and_then(Value::as_f64)
    }
}

/// Reads every line of corpus file `name`.
pub fn load(name: &str) -> Vec<Case> {
    let path = case_file(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read corpus {}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, line)| {
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1));
            let problem = fop_models::format::problem_from_value(&v["problem"])
                .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1));
            Case {
                name: v["problem"]["name"].as_str().unwrap_or("").to_string(),
                problem,
                problem_json: v["problem"].clone(),
                reference: v["reference"].clone(),
            }
        })
        .collect()
}
