//! Issue 19 failures 3, 4 and 8 through the real `fopd` binary: settings from flags and
//! from TOML are checked like the library checks them, before the daemon starts; each bad
//! one stops it with status 1 and a message naming the key, its flag and the range (never a
//! panic, never a daemon whose defaults every register then fails on).

use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let service = format!("fopd-test/settings-{}", std::process::id());
    let o = Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args(["run", "--service", &service, "--no-log"])
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code().expect("exited, not killed by a signal"),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn bad_settings_stop_the_daemon_with_the_key_and_its_range() {
    let cases: &[(&[&str], &str, &str)] = &[
        (
            &["--rel-tol", "0.9"],
            "`rel_tol` (--rel-tol)",
            "[1e-10, 0.5]",
        ),
        (&["--rel-tol", "1"], "rel_tol", "[1e-10, 0.5]"),
        (&["--rel-tol", "1e-12"], "rel_tol", "[1e-10, 0.5]"),
        (&["--rel-tol", "1e308"], "rel_tol", "[1e-10, 0.5]"),
        (&["--abs-tol", "0"], "`abs_tol` (--abs-tol)", "(0, 1e-3]"),
        (&["--abs-tol", "1e308"], "abs_tol", "(0, 1e-3]"),
        (
            &["--queue-capacity", "100000"],
            "queue_capacity",
            "16..=65536",
        ),
        (
            &["--queue-capacity", "18446744073709551615"],
            "queue_capacity",
            "16..=65536",
        ),
        (
            &["--flush-ms", "18446744073709551615"],
            "flush_ms",
            "1..=60000",
        ),
        (&["--writer-cpu", "100000"], "writer_cpu", "does not exist"),
        (&["--server-cpu", "100000"], "server_cpu", "does not exist"),
        (
            &["--max-newton-steps", "5000"],
            "max_newton_steps",
            "newton_step_cap",
        ),
        (&["--log-mode", "777"], "log_mode", "0o600"),
        (
            &["--foxglove-max-viewers", "0"],
            "foxglove_max_viewers",
            "1..=64",
        ),
    ];
    for (args, key, range) in cases {
        let (code, err) = run(args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(key) && err.contains(range), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn the_same_checks_apply_to_a_toml_file() {
    let dir = std::env::temp_dir().join(format!("fopd-settings-toml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (toml, key) in [
        ("rel_tol = 0.9\n", "rel_tol"),
        ("abs_tol = 1e308\n", "abs_tol"),
        ("log_dir = \"\"\n", "log_dir"),
        ("queue_capacity = 100000000\n", "queue_capacity"),
    ] {
        let path = dir.join("fopd.toml");
        std::fs::write(&path, toml).unwrap();
        let service = format!("fopd-test/settings-toml-{}", std::process::id());
        let o = Command::new(env!("CARGO_BIN_EXE_fopd"))
            .args(["run", "--service", &service, "--config"])
            .arg(&path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{toml}: {err}");
        assert!(err.contains(key), "{toml}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
