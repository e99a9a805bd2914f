//! `fop replay` and `fop gen -o` on the real binary and real logs (written by the log
//! format's own writer from real solves, `common::log`): an export never destroys data
//! (issue 19 failure 1), bad tolerances are refused (failure 8), exit codes.

mod common;

use std::path::{Path, PathBuf};

use common::{code, fop, stderr, stdout};

fn dir(tag: &str) -> PathBuf {
    let d = common::temp_path(tag);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn log(d: &Path, name: &str) -> PathBuf {
    let p = d.join(name);
    common::log::write_log(&p, 60);
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The directory's entries, sorted (to see that no temporary file is left behind).
fn entries(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_clean_log_replays_and_exports() {
    let d = dir("replay-clean");
    let a = log(&d, "a.mcap");
    let o = fop(&["replay", s(&a)], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    // The register and the unregister are requests, not solves (issue 27: the register's
    // first solve was counted, and timed, as a solve).
    let report = stdout(&o);
    assert!(
        report.contains("requests 62: register 1, solve 60, unregister 1"),
        "{report}"
    );
    assert!(report.contains("\nsolves 60: optimal 60\n"), "{report}");
    assert!(report.contains("\nregisters 1: optimal 1 "), "{report}");
    let csv = d.join("solves.csv");
    let o = fop(&["replay", "--export", "csv", s(&csv), s(&a)], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("exported 61 rows (1 register, 60 solve)"),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().count(),
        62,
        "a header, the register's row and one row per solve"
    );
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&csv).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o640, "an export holds the log's data: {mode:o}");
    assert_eq!(entries(&d), ["a.mcap", "solves.csv"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 19 failure 1: `fop replay --export csv a.mcap b.mcap` (a shell's `*.mcap`) turned
/// the log a.mcap into CSV, and an OUT equal to an input shrank the log to nothing.
#[test]
fn an_export_never_overwrites_an_input_or_a_log() {
    let d = dir("replay-refuse");
    let a = log(&d, "a.mcap");
    let b = log(&d, "b.mcap");
    let a_bytes = std::fs::read(&a).unwrap();
    let b_bytes = std::fs::read(&b).unwrap();

    // The glob case: OUT is an existing fopd log that is not among the inputs.
    let o = fop(&["replay", "--export", "csv", s(&a), s(&b)], b"");
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("is an existing fopd log") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(std::fs::read(&a).unwrap(), a_bytes, "a.mcap untouched");

    // OUT is an input, however it is spelled: the same path, a `./` detour, a hard link.
    let link = d.join("same-as-b.mcap");
    std::fs::hard_link(&b, &link).unwrap();
    let detour = d.join(".").join("b.mcap");
    for out in [&b, &detour, &link] {
        for format in ["csv", "jsonl", "ros2"] {
            let o = fop(&["replay", "--export", format, s(out), s(&b)], b"");
            assert_eq!(code(&o), 2, "{format} {}: {}", out.display(), stderr(&o));
            assert!(stderr(&o).contains("is also an input"), "{}", stderr(&o));
            assert_eq!(std::fs::read(&b).unwrap(), b_bytes, "b.mcap untouched");
        }
    }
    assert_eq!(entries(&d), ["a.mcap", "b.mcap", "same-as-b.mcap"]);

    // --force replaces a log on purpose, atomically: the result is a complete export.
    let o = fop(
        &["replay", "--force", "--export", "jsonl", s(&a), s(&b)],
        b"",
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let rows = std::fs::read_to_string(&a).unwrap();
    assert_eq!(rows.lines().count(), 61);
    assert!(rows.lines().all(|l| l.starts_with('{')));

    // Re-exporting over an earlier ROS 2 bag (an MCAP file, but not a log) needs no force.
    let bag = d.join("bag.mcap");
    for _ in 0..2 {
        let o = fop(&["replay", "--export", "ros2", s(&bag), s(&b)], b"");
        assert_eq!(code(&o), 0, "{}", stderr(&o));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// A failed export (an unreadable log) leaves the old output as it was and no temporary
/// file behind.
#[test]
fn a_failed_export_leaves_the_old_output() {
    let d = dir("replay-failed");
    let old = d.join("old.csv");
    std::fs::write(&old, "precious\n").unwrap();
    let garbage = d.join("garbage.mcap");
    std::fs::write(&garbage, b"not a log at all").unwrap();
    let missing = d.join("missing.mcap");
    for input in [&missing, &garbage] {
        let o = fop(&["replay", "--export", "csv", s(&old), s(input)], b"");
        assert_ne!(code(&o), 0, "{}", stderr(&o));
        assert_eq!(std::fs::read_to_string(&old).unwrap(), "precious\n");
    }
    assert_eq!(entries(&d), ["garbage.mcap", "old.csv"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// Issue 19 failure 8: `--rel-tol NaN` and `--rel-tol=-1` were accepted.
#[test]
fn replay_tolerances_must_be_finite_and_non_negative() {
    let d = dir("replay-tol");
    let a = log(&d, "a.mcap");
    for bad in [
        "--rel-tol=NaN",
        "--rel-tol=-1",
        "--rel-tol=inf",
        "--rel-tol=x",
    ] {
        let o = fop(&["replay", bad, s(&a)], b"");
        assert_eq!(code(&o), 2, "{bad}");
        assert!(stderr(&o).contains("--rel-tol"), "{bad}: {}", stderr(&o));
    }
    let o = fop(&["replay", "--rel-tol=0", s(&a)], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn unknown_export_format_is_a_usage_error() {
    let o = fop(
        &[
            "replay",
            "--export",
            "xls",
            "/tmp/never-written",
            "/nonexistent.mcap",
        ],
        b"",
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("unknown export format"),
        "{}",
        stderr(&o)
    );
}

/// `fop gen -o` writes atomically and refuses to replace a log.
#[test]
fn gen_output_refuses_a_log_and_replaces_other_files_whole() {
    let d = dir("gen-output");
    let a = log(&d, "a.mcap");
    let a_bytes = std::fs::read(&a).unwrap();
    let o = fop(&["gen", "--count", "3", "-o", s(&a)], b"");
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("fopd log"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&a).unwrap(), a_bytes);
    let out = d.join("scenes.jsonl");
    std::fs::write(&out, "old\n").unwrap();
    let o = fop(&["gen", "--count", "3", "-o", s(&out)], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&out).unwrap().lines().count(), 3);
    let o = fop(&["gen", "--count", "2", "--force", "-o", s(&a)], b"");
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(entries(&d), ["a.mcap", "scenes.jsonl"]);
    let _ = std::fs::remove_dir_all(&d);
}
