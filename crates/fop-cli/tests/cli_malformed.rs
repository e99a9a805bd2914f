//! Malformed input: every bad document exits with code 2 and a message naming the field
//! (and the line and contact where there is one), never a panic.

mod common;
use common::{code, fop, stderr, stdout};

/// A valid contact to build documents from.
const C: &str = r#"{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5}"#;
const W: &str = r#"[0, 0, -9.81, 0, 0, 0]"#;

fn doc(contacts: &str, rest: &str) -> String {
    format!(r#"{{"contacts": [{contacts}], "wrench": {W}{rest}}}"#)
}

fn contact(fields: &str) -> String {
    format!(r#"{{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5{fields}}}"#)
}

/// (document, text the error message must contain).
fn cases() -> Vec<(String, &'static str)> {
    let c2 = |f: &str| format!("{C}, {}", contact(f));
    vec![
        (
            format!(r#"{{"contacts": [], "wrench": {W}}}"#),
            "contacts: must have at least one contact",
        ),
        (format!(r#"{{"wrench": {W}}}"#), "contacts: missing"),
        (
            format!(r#"{{"contacts": 3, "wrench": {W}}}"#),
            "contacts: must be an array",
        ),
        (doc("7", ""), "contacts[0]: must be a JSON object"),
        (
            doc(r#"{"normal": [1, 0, 0], "mu": 0.5}"#, ""),
            "contacts[0].position: missing",
        ),
        (
            doc(
                r#"{"position": [0, 0], "normal": [1, 0, 0], "mu": 0.5}"#,
                "",
            ),
            "contacts[0].position: must have 3 numbers, got 2",
        ),
        (
            doc(
                r#"{"position": [0, "a", 0], "normal": [1, 0, 0], "mu": 0.5}"#,
                "",
            ),
            "contacts[0].position[1]: must be a number",
        ),
        (
            doc(r#"{"position": [0, 0, 0], "mu": 0.5}"#, ""),
            "contacts[0].normal: missing",
        ),
        (
            doc(
                &format!("{C}, {{\"position\": [0,0,0], \"normal\": [0, 0, 0], \"mu\": 0.5}}"),
                "",
            ),
            "contacts[1].normal: must not be zero",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, null], "mu": 0.5}"#,
                "",
            ),
            "contacts[0].normal[2]: must be a finite number, got null",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1e999, 0, 0], "mu": 0.5}"#,
                "",
            ),
            "contacts[0].normal[0]: number out of range",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 0.5, "normal": [0, 1, 0]}"#,
                "",
            ),
            "contacts[0].normal: duplicate key",
        ),
        (
            doc(r#"{"position": [0, 0, 0], "normal": [1, 0, 0]}"#, ""),
            "contacts[0].mu: missing",
        ),
        (doc(&c2(", \"mu\": 0"), ""), "contacts[1].mu: duplicate key"),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 0}"#,
                "",
            ),
            "contacts[0].mu: must be positive, got 0",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": -0.5}"#,
                "",
            ),
            "contacts[0].mu: must be positive, got -0.5",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": "high"}"#,
                "",
            ),
            "contacts[0].mu: must be a number, got a string",
        ),
        (
            doc(
                r#"{"position": [0, 0, 0], "normal": [1, 0, 0], "mu": 1e400}"#,
                "",
            ),
            "contacts[0].mu: number out of range",
        ),
        (
            doc(&c2(", \"torsion\": 0"), ""),
            "contacts[1].torsion: must be positive, got 0",
        ),
        (
            doc(&contact(", \"torsion\": -0.01"), ""),
            "contacts[0].torsion: must be positive",
        ),
        (
            doc(&contact(", \"max_normal\": 2, \"min_normal\": 3"), ""),
            "contacts[0].min_normal: 3 is greater than max_normal = 2",
        ),
        (
            doc(&contact(", \"max_normal\": -1"), ""),
            "contacts[0].max_normal: must be positive",
        ),
        (
            doc(&contact(", \"min_normal\": -1"), ""),
            "contacts[0].min_normal: must not be negative",
        ),
        (
            doc(&contact(", \"tangent\": [-2, 0, 0]"), ""),
            "contacts[0].tangent: must not be parallel to the normal",
        ),
        (
            doc(&contact(", \"tangent\": [0, 0, 0]"), ""),
            "contacts[0].tangent: must not be zero",
        ),
        (
            doc(&contact(", \"tangent\": [0, 1, 0, 0]"), ""),
            "contacts[0].tangent: must have 3 numbers, got 4",
        ),
        (
            doc(&contact(", \"muu\": 0.5"), ""),
            "contacts[0].muu: unknown field",
        ),
        (format!(r#"{{"contacts": [{C}]}}"#), "wrench: missing"),
        (
            format!(r#"{{"contacts": [{C}], "wrench": [0, 0, 1, 0, 0]}}"#),
            "wrench: must have 6 numbers, got 5",
        ),
        (
            format!(r#"{{"contacts": [{C}], "wrench": [0, 0, 1, null, 0, 0]}}"#),
            "wrench[3]: must be a finite number, got null",
        ),
        (
            format!(r#"{{"contacts": [{C}], "wrench": "down"}}"#),
            "wrench: must be an array of 6 numbers",
        ),
        (
            doc(C, r#", "objective": "min_force""#),
            "objective: unknown objective \"min_force\"",
        ),
        (doc(C, r#", "objective": 3"#), "objective: must be a string"),
        (
            doc(C, r#", "frobnicate": true"#),
            "frobnicate: unknown field",
        ),
        (doc(C, r#", "name": 5"#), "name: must be a string"),
        (
            doc(
                C,
                r#", "wrench_box": {"lower": [0,0,0,0,0,0], "upper": [1,1,-1,1,1,1]}"#,
            ),
            "wrench_box.upper[2]: -1 is below lower[2] = 0",
        ),
        (
            doc(C, r#", "wrench_box": {"lower": [0,0,0,0,0,0]}"#),
            "wrench_box.upper: missing",
        ),
        (
            r#"{"contacts": [{"position": [0, 0"#.to_string(),
            "contacts[0].position",
        ),
        (
            r#"[1, 2, 3]"#.to_string(),
            "must be a JSON object, got an array",
        ),
        (r#"{"contacts": [} "#.to_string(), "invalid JSON"),
    ]
}

#[test]
fn every_malformed_document_exits_2_naming_the_field() {
    let cases = cases();
    assert!(cases.len() >= 25);
    for (doc, expected) in &cases {
        let o = fop(&["solve", "-"], doc.as_bytes());
        let err = stderr(&o);
        assert_eq!(code(&o), 2, "document {doc}\nstderr: {err}");
        assert!(
            err.contains(expected),
            "document {doc}\nexpected `{expected}` in: {err}"
        );
        assert!(err.contains("line 1"), "no line in: {err}");
        assert!(!err.contains("panicked"), "{err}");
        // The result line says the same.
        let line: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
        assert_eq!(line["status"], "error");
        assert!(line["error"].as_str().unwrap().contains(expected));
    }
}

#[test]
fn a_bad_line_is_named_and_the_others_are_still_solved() {
    let good = doc(C, "");
    let bad = doc(
        &format!("{C}, {C}, {}", contact(", \"mu\": -1"))
            .replace(r#""mu": 0.5, "mu": -1"#, r#""mu": -1"#),
        "",
    );
    let text = format!("{good}\n\n{bad}\n{good}\n");
    let o = fop(&["solve", "-"], text.as_bytes());
    assert_eq!(code(&o), 2);
    let err = stderr(&o);
    assert!(
        err.contains("line 3: contacts[2].mu: must be positive, got -1"),
        "{err}"
    );
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["status"], "error");
    assert_eq!(lines[2]["line"], 4);
    assert_ne!(lines[2]["status"], "error");
}

#[test]
fn a_pretty_printed_error_names_its_line() {
    let text = "{\n  \"contacts\": [\n    {\"position\": [0, 0, 0], \"normal\": [1, 0, 0], \"mu\": 1e999}\n  ],\n  \"wrench\": [0, 0, 0, 0, 0, 0]\n}\n";
    let o = fop(&["solve", "-"], text.as_bytes());
    assert_eq!(code(&o), 2);
    let err = stderr(&o);
    assert!(
        err.contains("line 3: contacts[0].mu: number out of range"),
        "{err}"
    );
}

#[test]
fn unreadable_inputs_exit_2() {
    let o = fop(&["solve", "-"], b"");
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("no problem"));
    let o = fop(&["solve", "-"], b"{\"contacts\": \xff\xfe}");
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("not UTF-8"));
    let o = fop(&["solve", "/nonexistent/fop/problems.jsonl"], b"");
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("/nonexistent/fop/problems.jsonl"));
    let o = fop(&["check", "/nonexistent/fop/corpus.jsonl"], b"");
    assert_eq!(code(&o), 2);
    // Deep nesting hits serde_json's recursion limit, not the stack.
    let deep = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
    let o = fop(&["solve", "-"], deep.as_bytes());
    assert_eq!(code(&o), 2);
    assert!(stderr(&o).contains("recursion limit"), "{}", stderr(&o));
}

#[test]
fn bad_flags_exit_2() {
    for args in [
        &["solve", "-", "--rel-tol", "-1"][..],
        &["solve", "-", "--rel-tol", "nan"],
        &["solve", "-", "--objective", "min_force"],
        &["gen", "--count", "x"],
        &["gen", "--hand", "tentacle"],
        &["frobnicate"],
    ] {
        let o = fop(args, b"");
        assert_eq!(code(&o), 2, "{args:?}: {}", stderr(&o));
    }
}

/// Issue 27: the exit codes are in `--help` (of the command and of each subcommand), with the
/// code a bad value gets (2, as the README's table says), not only in the README.
#[test]
fn help_documents_the_exit_codes() {
    for args in [
        &["--help"][..],
        &["solve", "--help"],
        &["check", "--help"],
        &["replay", "--help"],
    ] {
        let o = fop(args, b"");
        assert_eq!(code(&o), 0, "{args:?}");
        let help = stdout(&o);
        assert!(help.contains("Exit codes:"), "{args:?}: {help}");
        for line in ["  0  ", "  1  ", "  2  ", "  3  replay", "  4  replay"] {
            assert!(help.contains(line), "{args:?}: no `{line}` in {help}");
        }
        assert!(help.contains("a zero normal"), "{args:?}: {help}");
    }
}
