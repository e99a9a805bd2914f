//! `fop solve` and `fop gen` on the real binary: result lines carry forces that really hold
//! the object, exit codes follow the outcome, the generator is deterministic.

mod common;
use common::{code, fop, stderr, stdout};
use fop_models::format::read_problems;
use serde_json::Value;

fn results(o: &std::process::Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect()
}

/// `fop solve -` with every stream piped, for tests that feed and read it concurrently.
fn spawn_solve_stdin() -> std::process::Child {
    use std::process::{Command, Stdio};
    Command::new(env!("CARGO_BIN_EXE_fop"))
        .args(["solve", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Checks a result line against its problem: fields present, and for optimal results the
/// forces satisfy equilibrium and every friction cone, and value ≥ lower_bound.
fn check_result(problem: &fop::Problem, r: &Value) {
    for k in [
        "name",
        "status",
        "value",
        "lower_bound",
        "forces",
        "forces_global",
        "dual",
        "newton_steps",
        "solve_time_us",
        "outcome",
    ] {
        assert!(r.get(k).is_some(), "missing {k} in {r}");
    }
    let status = r["status"].as_str().unwrap();
    match r["outcome"].as_str().unwrap() {
        "optimal" => {
            let value = r["value"].as_f64().unwrap();
            let lb = r["lower_bound"].as_f64().unwrap();
            assert!(lb <= value * (1.0 + 1e-12), "{r}");
            let forces = r["forces"].as_array().unwrap();
            let global = r["forces_global"].as_array().unwrap();
            assert_eq!(forces.len(), problem.contacts.len());
            let mut total = problem.wrench;
            let mut scale = problem.wrench.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for (i, c) in problem.contacts.iter().enumerate() {
                let f = arr(&forces[i]);
                assert_eq!(f.len(), c.dim());
                let tangential = (f[0] * f[0]
                    + f[1] * f[1]
                    + if c.is_soft() {
                        (c.mu * f[3] / c.torsion.unwrap()).powi(2)
                    } else {
                        0.0
                    })
                .sqrt();
                assert!(
                    tangential <= c.mu * f[2] * (1.0 + 1e-9) + 1e-12,
                    "cone {i}: {f:?}"
                );
                let g = arr(&global[i]);
                let p = c.position;
                let torque = [
                    p[1] * g[2] - p[2] * g[1],
                    p[2] * g[0] - p[0] * g[2],
                    p[0] * g[1] - p[1] * g[0],
                ];
                for k in 0..3 {
                    total[k] += g[k];
                    total[3 + k] += torque[k] + g[3 + k];
                }
                scale = scale.max(g.iter().fold(0.0f64, |m, x| m.max(x.abs())));
            }
            for (k, t) in total.iter().enumerate() {
                assert!(
                    t.abs() <= 1e-6 * scale.max(1.0),
                    "equilibrium {k}: {total:?} ({})",
                    r["name"]
                );
            }
        }
        "infeasible" => {
            assert!(
                matches!(status, "infeasible" | "practically_infeasible"),
                "{r}"
            );
            assert!(r["value"].is_null() && r["forces"].is_null(), "{r}");
            assert_eq!(arr(&r["dual"]).len(), 6);
        }
        "error" => assert!(r["error"].is_string()),
        other => panic!("unknown outcome {other}"),
    }
    if r["outcome"] == "optimal" {
        assert_eq!(status, "optimal");
    }
}

#[test]
fn generated_scenes_solve_to_forces_that_hold_the_object() {
    let generated = fop(&["gen", "--seed", "7", "--count", "200"], b"");
    assert_eq!(code(&generated), 0);
    let text = stdout(&generated);
    let problems: Vec<fop::Problem> = read_problems(&text)
        .into_iter()
        .map(|e| e.problem.unwrap().to_problem())
        .collect();
    assert_eq!(problems.len(), 200);
    let o = fop(&["solve", "-"], text.as_bytes());
    let rs = results(&o);
    assert_eq!(rs.len(), 200);
    let mut statuses = std::collections::BTreeMap::new();
    for (p, r) in problems.iter().zip(&rs) {
        check_result(p, r);
        *statuses
            .entry(r["outcome"].as_str().unwrap().to_string())
            .or_insert(0) += 1;
    }
    let errors = statuses.get("error").copied().unwrap_or(0);
    assert_eq!(
        code(&o),
        if errors > 0 { 1 } else { 0 },
        "{statuses:?} {}",
        stderr(&o)
    );
    // Both answers occur in a realistic scene set.
    assert!(
        statuses.get("optimal").copied().unwrap_or(0) > 100,
        "{statuses:?}"
    );
    assert!(
        statuses.get("infeasible").copied().unwrap_or(0) > 0,
        "{statuses:?}"
    );
}

#[test]
fn gen_is_deterministic_per_seed() {
    let a = stdout(&fop(&["gen", "--seed", "3", "--count", "20"], b""));
    let b = stdout(&fop(&["gen", "--seed", "3", "--count", "20"], b""));
    let c = stdout(&fop(&["gen", "--seed", "4", "--count", "20"], b""));
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.lines().count(), 20);
    // A prefix of a longer run is the shorter run.
    let longer = stdout(&fop(&["gen", "--seed", "3", "--count", "25"], b""));
    assert!(longer.starts_with(&a));
    let jaw = stdout(&fop(
        &[
            "gen",
            "--seed",
            "3",
            "--count",
            "5",
            "--hand",
            "parallel_jaw",
            "--mu",
            "0.8",
        ],
        b"",
    ));
    for e in read_problems(&jaw) {
        let p = e.problem.unwrap();
        assert_eq!(p.contacts.len(), 2);
        assert!(
            p.contacts
                .iter()
                .all(|c| c.mu == 0.8 && c.torsion.is_some())
        );
    }
}

#[test]
fn objective_override_and_tolerance_flags_apply() {
    let text = stdout(&fop(&["gen", "--seed", "11", "--count", "30"], b""));
    let max = results(&fop(&["solve", "-"], text.as_bytes()));
    let sum = results(&fop(
        &["solve", "-", "--objective", "sum_force"],
        text.as_bytes(),
    ));
    let tight = results(&fop(&["solve", "-", "--rel-tol", "1e-7"], text.as_bytes()));
    let mut compared = 0;
    for ((m, s), t) in max.iter().zip(&sum).zip(&tight) {
        assert_eq!(s["objective"], "sum_force");
        assert_eq!(
            m["status"], s["status"],
            "feasibility does not depend on the objective"
        );
        if m["status"] == "optimal" && s["status"] == "optimal" && t["status"] == "optimal" {
            // min Σ‖f_i‖ ≥ min max‖f_i‖ ≥ lower bound of the latter.
            assert!(
                s["value"].as_f64().unwrap() >= m["lower_bound"].as_f64().unwrap() * (1.0 - 1e-12)
            );
            let (v, lb) = (
                t["value"].as_f64().unwrap(),
                t["lower_bound"].as_f64().unwrap(),
            );
            assert!(v - lb <= 1e-7 * lb + 1e-9 * 1.0001, "gap {v} {lb}");
            compared += 1;
        }
    }
    assert!(compared > 10);
}

#[test]
fn setup_errors_exit_1_with_the_solver_message() {
    // Equal normal-force bounds pass the file format but leave the solver no interior.
    let doc = r#"{"name": "pinned", "contacts": [{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5, "max_normal": 2, "min_normal": 2}], "wrench": [1, 0, 0, 0, 0, 0]}"#;
    let o = fop(&["solve", "-"], doc.as_bytes());
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let r = &results(&o)[0];
    assert_eq!(r["status"], "error");
    assert_eq!(r["name"], "pinned");
    assert!(
        r["error"]
            .as_str()
            .unwrap()
            .contains("contacts[0].min_normal"),
        "{r}"
    );
}

#[test]
fn single_pretty_documents_and_corpus_lines_are_accepted() {
    let pretty = "{\n  \"name\": \"two fingers\",\n  \"contacts\": [\n    {\"position\": [0.05, 0, 0], \"normal\": [-1, 0, 0], \"mu\": 0.5, \"torsion\": 0.01},\n    {\"position\": [-0.05, 0, 0], \"normal\": [1, 0, 0], \"mu\": 0.5, \"torsion\": 0.01}\n  ],\n  \"wrench\": [0, 0, -9.81, 0, 0, 0]\n}\n";
    let o = fop(&["solve", "-"], pretty.as_bytes());
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let r = &results(&o)[0];
    assert_eq!(r["status"], "optimal");
    assert_eq!(r["line"], 1);
    // Each finger must carry half the weight by friction: ‖f‖ ≥ 9.81/2 / μ-ish; check ≥ 9.81/2.
    assert!(r["value"].as_f64().unwrap() >= 9.81 / 2.0);
    let corpus = std::fs::read_to_string(common::case_file("grasp-soft.jsonl")).unwrap();
    let first = corpus.lines().next().unwrap();
    let o = fop(&["solve", "-"], first.as_bytes());
    assert_ne!(code(&o), 2, "{}", stderr(&o));
}

#[test]
fn a_closed_output_pipe_is_not_a_crash() {
    use std::io::{Read, Write};
    let text = stdout(&fop(&["gen", "--seed", "1", "--count", "3000"], b""));
    let mut child = spawn_solve_stdin();
    let mut input = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(text.as_bytes());
    });
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 64];
    out.read_exact(&mut first).unwrap();
    drop(out);
    let o = child.wait_with_output().unwrap();
    writer.join().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.code().is_some(), "killed by a signal: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn results_stream_in_input_order_with_bad_lines_answered_in_place() {
    // Several batches of the pipeline, a blank line, a malformed line and a line that is
    // not UTF-8 among them.
    let text = stdout(&fop(&["gen", "--seed", "4", "--count", "1500"], b""));
    let mut input = Vec::new();
    let mut expected_lines = Vec::new();
    let mut bad = Vec::new();
    let mut line = 0;
    for (k, l) in text.lines().enumerate() {
        line += 1;
        input.extend_from_slice(l.as_bytes());
        input.push(b'\n');
        expected_lines.push(line);
        if k == 700 {
            line += 1;
            input.extend_from_slice(b"\n");
            line += 1;
            input.extend_from_slice(b"{\"contacts\": [}\n");
            expected_lines.push(line);
            bad.push(line);
            line += 1;
            input.extend_from_slice(b"{\"name\": \"\xff\"}\n");
            expected_lines.push(line);
            bad.push(line);
        }
    }
    let o = fop(&["solve", "-", "--threads", "2"], &input);
    assert_eq!(code(&o), 2, "bad lines exit 2: {}", stderr(&o));
    let rs = results(&o);
    let lines: Vec<usize> = rs
        .iter()
        .map(|r| r["line"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(
        lines, expected_lines,
        "one result per document, in input order"
    );
    for r in &rs {
        let l = r["line"].as_u64().unwrap() as usize;
        assert_eq!(r["status"] == "error", bad.contains(&l), "line {l}: {r}");
    }
    // The summary counts what was written.
    let err = stderr(&o);
    let summary = err.lines().last().unwrap();
    let optimal = rs.iter().filter(|r| r["status"] == "optimal").count();
    let infeasible = rs.iter().filter(|r| r["status"] == "infeasible").count();
    assert!(
        summary.starts_with("fop solve: 1502 problems in ")
            && summary.contains(&format!("{optimal} optimal"))
            && summary.contains(&format!("{infeasible} infeasible"))
            && summary.contains("2 bad input"),
        "{summary}"
    );
    assert!(err.contains("not UTF-8"), "{err}");
    // The same answers as a single-threaded run.
    let one = fop(&["solve", "-", "--threads", "1"], &input);
    let strip = |rs: Vec<Value>| -> Vec<Value> {
        rs.into_iter()
            .map(|mut r| {
                r.as_object_mut().unwrap().remove("solve_time_us");
                r
            })
            .collect()
    };
    assert_eq!(strip(results(&one)), strip(rs));
}

#[test]
fn each_answer_comes_out_before_the_next_problem_is_written() {
    use std::io::{BufRead, BufReader, Write};
    use std::sync::mpsc;
    use std::time::Duration;
    let text = stdout(&fop(&["gen", "--seed", "2", "--count", "3"], b""));
    let mut child = spawn_solve_stdin();
    let mut input = child.stdin.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(out).lines() {
            if tx.send(line.unwrap()).is_err() {
                return;
            }
        }
    });
    // A planner writing one problem at a time, waiting for each answer: the pipe stays open.
    for (k, problem) in text.lines().enumerate() {
        input.write_all(problem.as_bytes()).unwrap();
        input.write_all(b"\n").unwrap();
        input.flush().unwrap();
        let answer = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("an answer while the input is still open");
        let r: Value = serde_json::from_str(&answer).unwrap();
        assert_eq!(r["line"], k + 1);
    }
    drop(input);
    let o = child.wait_with_output().unwrap();
    reader.join().unwrap();
    assert_eq!(code(&o), 0, "{}", stderr(&o));
}

/// Issue 19 failure 4: `fop solve` buffered an unterminated line without limit (`yes | tr -d
/// '\n' | fop solve -` reached 3.1 GB). A 400 MB line without a newline, then a problem:
/// the long line is answered `line 1: longer than 16 MB` before it ends, the problem on
/// line 2 is solved, and the process never holds more than a fraction of the long line
/// (its peak resident size, from wait4, stays below 200 MB).
#[test]
// The child is reaped by wait4 (for its peak resident size), not by Child::wait.
#[allow(clippy::zombie_processes)]
fn a_line_over_the_limit_is_answered_and_memory_stays_bounded() {
    use std::io::{BufRead, BufReader, Write};
    let mut child = spawn_solve_stdin();
    let mut input = child.stdin.take().unwrap();
    let problem = r#"{"name": "after", "contacts": [{"position": [0.05, 0, 0], "normal": [-1, 0, 0], "mu": 0.5}, {"position": [-0.05, 0, 0], "normal": [1, 0, 0], "mu": 0.5}, {"position": [0, 0.05, 0], "normal": [0, -1, 0], "mu": 0.5}], "wrench": [0, 0, -9.81, 0, 0, 0]}"#;
    let feeder = std::thread::spawn(move || {
        let block = vec![b'x'; 1 << 20];
        for _ in 0..400 {
            if input.write_all(&block).is_err() {
                return;
            }
        }
        let _ = input.write_all(b"\n");
        let _ = input.write_all(problem.as_bytes());
        let _ = input.write_all(b"\n");
    });
    // The error record of line 1 arrives while the line is still being written.
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    let r: Value = serde_json::from_str(&first).unwrap();
    assert_eq!(r["line"], 1, "{r}");
    assert_eq!(r["status"], "error");
    assert_eq!(r["error"], "line 1: longer than 16 MB");
    let mut second = String::new();
    out.read_line(&mut second).unwrap();
    let r: Value = serde_json::from_str(&second).unwrap();
    assert_eq!(
        (r["line"].as_u64(), r["name"].as_str()),
        (Some(2), Some("after")),
        "{r}"
    );
    assert_eq!(r["status"], "optimal");
    feeder.join().unwrap();
    let mut rest = String::new();
    assert_eq!(
        out.read_line(&mut rest).unwrap(),
        0,
        "one record per line: {rest}"
    );
    // SAFETY: wait4 on our own child, with valid pointers to a status and an rusage.
    let (status, usage) = unsafe {
        let mut status = 0;
        let mut usage: libc::rusage = std::mem::zeroed();
        let pid = libc::wait4(child.id() as i32, &mut status, 0, &mut usage);
        assert_eq!(pid, child.id() as i32);
        (status, usage)
    };
    assert!(libc::WIFEXITED(status), "fop solve died by a signal");
    assert_eq!(libc::WEXITSTATUS(status), 2, "bad input exits 2");
    let peak_mb = usage.ru_maxrss / 1024;
    eprintln!("fop solve peak resident size: {peak_mb} MB for a 400 MB line");
    assert!(peak_mb < 200, "peak resident size {peak_mb} MB");
}

/// The same through a file: `fop solve FILE` whose first line is over the limit still
/// answers every later line.
#[test]
fn a_first_line_over_the_limit_makes_the_input_json_lines() {
    let dir = common::temp_path("long-first-line");
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("long.jsonl");
    let mut text = "[".repeat(17 * 1024 * 1024);
    text.push('\n');
    text.push_str(r#"{"contacts": [], "wrench": [0, 0, -1, 0, 0, 0]}"#);
    text.push('\n');
    std::fs::write(&path, text).unwrap();
    let o = fop(&["solve", path.to_str().unwrap()], b"");
    let rs = results(&o);
    assert_eq!(rs.len(), 2, "{}", stderr(&o));
    assert_eq!(rs[0]["error"], "line 1: longer than 16 MB");
    assert_eq!(rs[1]["line"], 2);
    assert!(
        rs[1]["error"].as_str().unwrap().contains("contacts"),
        "{}",
        rs[1]
    );
    assert_eq!(code(&o), 2);
    assert!(
        stderr(&o).contains("line 1: longer than 16 MB"),
        "{}",
        stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 19 failure 8: `fop solve` printed a coarse `status` ("infeasible" for a practically
/// infeasible grasp) beside `solver_status`, while Python's `Solution.status` was the fine
/// one. Now `status` is the solver's own status name, as in Python and the daemon client,
/// and the coarse class is `outcome` (`fop_models::result::outcome`, whose unit test covers
/// the practically infeasible case).
#[test]
fn status_is_the_solvers_own_name_and_outcome_the_class() {
    let names: Vec<(&str, fop::Status)> = (0u8..=7)
        .filter_map(fop::Status::from_u8)
        .map(|s| (s.name(), s))
        .collect();
    let path = common::case_file("grasp-point.jsonl");
    let o = fop(&["solve", path.to_str().unwrap()], b"");
    let rs = results(&o);
    assert_eq!(rs.len(), 300);
    for r in &rs {
        assert!(r.get("solver_status").is_none(), "{r}");
        let status = r["status"].as_str().unwrap();
        let (_, s) = names
            .iter()
            .find(|(n, _)| *n == status)
            .unwrap_or_else(|| panic!("not a solver status: {r}"));
        assert_eq!(r["outcome"], fop_models::result::outcome(*s), "{r}");
    }
    let infeasible = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/problems/infeasible.json");
    let o = fop(&["solve", infeasible.to_str().unwrap()], b"");
    let r = &results(&o)[0];
    assert_eq!(
        (r["status"].as_str(), r["outcome"].as_str()),
        (Some("infeasible"), Some("infeasible")),
        "{r}"
    );
}
