//! Shared helpers of the CLI integration tests: run the real `fop` binary.
#![allow(dead_code)]

pub mod log;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

/// Runs `fop ARGS` with `stdin` as standard input.
pub fn fop(args: &[&str], stdin: &[u8]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fop"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the fop binary runs");
    {
        let mut input = child.stdin.take().unwrap();
        // The binary may exit before reading everything (e.g. a usage error).
        let _ = input.write_all(stdin);
    }
    child.wait_with_output().expect("fop finishes")
}

/// The exit code (panics if killed by a signal: that would be a crash).
pub fn code(o: &Output) -> i32 {
    o.status
        .code()
        .expect("fop exited normally, not by a signal")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("stdout is UTF-8")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).expect("stderr is UTF-8")
}

/// `tests/data/NAME` in the workspace.
pub fn case_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

/// A fresh path in the temporary directory for this test.
pub fn temp_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("fop-cli-test-{}-{tag}", std::process::id()))
}
