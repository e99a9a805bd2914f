//! Issue 19 failure 7: access control. A daemon refuses iceoryx2 directories another user
//! could tamper with, a client of another user is told that it has a permission problem
//! and whose daemon it is, and logs are not readable by everyone. (The tests that need a
//! second user — `chown`, a client with another uid — run when the tests run as root, as in
//! CI containers, and say that they are skipped otherwise.)

mod common;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use common::{TestDaemon, grasp, unique};
use fopd::{Client, ClientOptions, Config, ServerMode, WaitMode};

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

fn is_root() -> bool {
    euid() == 0
}

fn fresh_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fopd-access-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `fopd run` with `--ipc-root root`: exit status and stderr.
fn run_daemon(root: &std::path::Path) -> (i32, String) {
    let (service, dir) = unique("access");
    let o = Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args([
            "run",
            "--service",
            &service,
            "--no-log",
            "--mode",
            "event",
            "--ipc-root",
        ])
        .arg(root)
        .output()
        .unwrap();
    let _ = std::fs::remove_dir_all(dir);
    (
        o.status.code().expect("exited, not killed"),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A root directory someone else made first (the `/tmp` race), or one anyone may write
/// into, is refused before anything is created in it.
#[test]
fn a_tamperable_iceoryx2_directory_is_refused() {
    let root = fresh_dir("writable");
    std::fs::create_dir_all(root.join("services")).unwrap();
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
    let (code, err) = run_daemon(&root);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("writable by group or others"), "{err}");
    assert!(!root.join("nodes").exists(), "nothing was created in it");
    std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(
        root.join("services"),
        std::fs::Permissions::from_mode(0o777),
    )
    .unwrap();
    let (code, err) = run_daemon(&root);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("services") && err.contains("writable"),
        "{err}"
    );

    if !is_root() {
        eprintln!("skipped the other-owner case: it needs root (chown)");
        let _ = std::fs::remove_dir_all(&root);
        return;
    }
    std::fs::set_permissions(
        root.join("services"),
        std::fs::Permissions::from_mode(0o750),
    )
    .unwrap();
    // The attacker's directory: owned by another, unprivileged user, mode 0755.
    std::os::unix::fs::chown(&root, Some(12345), Some(12345)).unwrap();
    let (code, err) = run_daemon(&root);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("belongs to uid 12345"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

/// A client of another uid got "create node: InternalError". Now it is told that this is a
/// permission problem, and which uid owns the daemon.
#[test]
fn a_client_of_another_user_hears_it_is_a_permission_problem() {
    if !is_root() {
        eprintln!("skipped: running a client as another user needs root");
        return;
    }
    let root = fresh_dir("other-user");
    let (service, dir) = unique("access-client");
    let d = TestDaemon::start_with(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: None,
        ipc_root: Some(root.clone()),
        ..Config::default()
    });
    // The daemon's own user gets served, through the same ipc_root.
    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Event;
    opts.ipc_root = Some(root.clone());
    let mut c = Client::connect(opts).unwrap();
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    drop(c);
    // nobody (65534) is refused, with a message that says why.
    let o = Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args([
            "client",
            "--service",
            &service,
            "--count",
            "1",
            "--ipc-root",
        ])
        .arg(&root)
        .uid(65534)
        .gid(65534)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("permission denied"), "{err}");
    assert!(
        err.contains("belongs to uid 0") && err.contains("uid 65534"),
        "{err}"
    );
    drop(d);
    let _ = std::fs::remove_dir_all(&root);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Logs were created 0644 in a 0755 directory: readable by any user.
#[test]
fn logs_are_readable_by_owner_and_group_only() {
    for (mode, file, dirmode) in [(None, 0o640, 0o750), (Some(0o600), 0o600, 0o700)] {
        let (service, dir) = unique("access-logs");
        let mut cfg = Config {
            service,
            mode: ServerMode::Event,
            log_dir: Some(dir.join("logs")),
            ..Config::default()
        };
        if let Some(m) = mode {
            cfg.log_mode = m;
        }
        let d = TestDaemon::start_with(cfg);
        let mut opts = ClientOptions::new(&d.service);
        opts.wait = WaitMode::Event;
        opts.timeout = Duration::from_secs(2);
        let mut c = Client::connect(opts).unwrap();
        c.register(&grasp(), &fop::Settings::default()).unwrap();
        drop(c);
        let log = d.finish().log.unwrap();
        let m = std::fs::metadata(&log.files[0]).unwrap();
        assert_eq!(m.permissions().mode() & 0o777, file, "{mode:?}");
        assert_eq!(m.uid(), euid());
        let dm = std::fs::metadata(dir.join("logs")).unwrap();
        assert_eq!(dm.permissions().mode() & 0o777, dirmode, "{mode:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
