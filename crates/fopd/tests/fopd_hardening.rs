//! Issue 13: bounded work per request, one daemon per service, clean close, unknown values,
//! a log still being written. (Full disks: `fopd_disk.rs`; corrupt logs: fop-cli's
//! `cli_replay_corrupt.rs`; the Foxglove scene: `fopd_scene.rs`.)

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::{DaemonProcess, TestDaemon, grasp, unique};
use fop_log::FileState;
use fop_log::replay::{ReplayOptions, replay_files};
use fopd::msg::{self, ContactMsg, Request};
use fopd::{Client, ClientError, ClientOptions, Code, Config, ServerMode, WaitMode};

fn rejected(r: Result<&fopd::Response, ClientError>) -> (Code, String) {
    match r {
        Err(ClientError::Rejected { code, message }) => (code, message),
        Err(e) => panic!("expected a rejection, got error {e}"),
        Ok(r) => panic!("expected a rejection, got {:?}", r.code()),
    }
}

fn client(service: &str, timeout: Duration) -> Client {
    let mut opts = ClientOptions::new(service);
    opts.wait = WaitMode::Event;
    opts.timeout = timeout;
    opts.register_timeout = timeout;
    Client::connect(opts).unwrap()
}

/// Issue 13 failure 1. A greedy client first asks for 4 294 967 295 Newton steps at
/// rel_tol 1e-10 (rejected, naming the field), then keeps three sessions busy with the
/// largest work the daemon allows (32 contacts, rel_tol 1e-10, the full step cap, cold
/// solves back to back). Another client's 50 solves must still finish within 1 s, and
/// SIGTERM must stop the daemon within 100 ms plus one bounded solve.
#[test]
fn greedy_client_cannot_stall_others_and_sigterm_is_honoured() {
    greedy_client_against("event");
}

/// The same against a busy-polling daemon (which checks for signals while spinning).
#[test]
fn greedy_client_cannot_stall_a_busy_daemon_either() {
    greedy_client_against("busy");
}

fn greedy_client_against(mode: &str) {
    let (service, dir) = unique(&format!("greedy-{mode}"));
    let mut d = DaemonProcess::spawn(&service, &dir, &["--mode", mode]);

    let mut g = client(&service, Duration::from_secs(5));
    let wide = fopd::demo::wide_grasp(32);
    let absurd = fop::Settings {
        max_newton_steps: u32::MAX,
        rel_tol: 1e-10,
        ..fop::Settings::default()
    };
    let (code, m) = rejected(g.register(&wide, &absurd));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("max_newton_steps") && m.contains("200"), "{m}");
    drop(g);

    let greedy = fop::Settings {
        max_newton_steps: 200,
        rel_tol: 1e-10,
        abs_tol: f64::MIN_POSITIVE,
        warm_start: false,
        ..fop::Settings::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let max_solve_ns = Arc::new(AtomicU64::new(0));
    let max_steps = Arc::new(AtomicU64::new(0));
    let greedy_solves = Arc::new(AtomicU64::new(0));
    let threads: Vec<_> = (0..3)
        .map(|k| {
            let (service, stop, max_ns, max_steps, n) = (
                service.clone(),
                stop.clone(),
                max_solve_ns.clone(),
                max_steps.clone(),
                greedy_solves.clone(),
            );
            // The case (the demo grasp at 1e-10 never converges, so every solve
            // runs to the cap) and the largest grasp the daemon accepts.
            let wide = if k == 0 {
                fopd::demo::demo_grasp()
            } else {
                wide.clone()
            };
            std::thread::spawn(move || {
                let mut g = client(&service, Duration::from_secs(5));
                g.register(&wide, &greedy).unwrap();
                let mut i = 0u32;
                while !stop.load(Ordering::Relaxed) {
                    let mut w = wide.wrench;
                    w[0] += 0.01 * f64::from(i % 17) + 0.001 * k as f64;
                    match g.solve(w) {
                        Ok(r) => {
                            assert!(r.newton_steps <= 200, "{} steps", r.newton_steps);
                            max_ns.fetch_max(r.solve_ns, Ordering::Relaxed);
                            max_steps.fetch_max(u64::from(r.newton_steps), Ordering::Relaxed);
                            n.fetch_add(1, Ordering::Relaxed);
                        }
                        // The daemon stops under us at the end of the test.
                        Err(_) => break,
                    }
                    i += 1;
                }
            })
        })
        .collect();
    // Let the greedy sessions register and saturate the server thread.
    let t = Instant::now();
    while greedy_solves.load(Ordering::Relaxed) < 30 {
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "greedy clients never ran"
        );
        std::thread::sleep(Duration::from_millis(5));
    }

    let mut other = client(&service, Duration::from_secs(2));
    let p = grasp();
    other.register(&p, &fop::Settings::default()).unwrap();
    let start = Instant::now();
    for k in 0..50 {
        let w = [0.01 * k as f64, 0.0, -9.81, 0.0, 0.0, 0.0];
        let r = other.solve(w).expect("the other client is served");
        assert_eq!(r.status(), Some(fop::Status::Optimal));
    }
    let fifty = start.elapsed();
    let greedy_during = greedy_solves.load(Ordering::Relaxed);
    eprintln!(
        "{mode} mode: 50 solves beside 3 greedy clients: {:.1} ms; greedy solves so far {greedy_during}, slowest {:.2} ms, most steps {}",
        fifty.as_secs_f64() * 1e3,
        max_solve_ns.load(Ordering::Relaxed) as f64 / 1e6,
        max_steps.load(Ordering::Relaxed)
    );
    // The bound. Each of the 50 waits for at most one bounded solve per greedy
    // client (fair queueing), i.e. a few ms; 1 s is the property, not a tight figure.
    assert!(fifty < Duration::from_secs(1), "50 solves took {fifty:?}");
    drop(other);

    // SIGTERM while the greedy clients keep the server busy.
    let child = d.child.take().unwrap();
    let t0 = Instant::now();
    // SAFETY: kill(2) on our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let out = child.wait_with_output().unwrap();
    let latency = t0.elapsed();
    stop.store(true, Ordering::Relaxed);
    for t in threads {
        let _ = t.join();
    }
    let bounded = Duration::from_nanos(max_solve_ns.load(Ordering::Relaxed));
    eprintln!(
        "{mode} mode: SIGTERM to exit under greedy load: {:.1} ms (one bounded solve: {:.2} ms)",
        latency.as_secs_f64() * 1e3,
        bounded.as_secs_f64() * 1e3
    );
    assert!(out.status.success(), "{:?}", out.status);
    // The bound is 100 ms + one bounded solve for the server loop; the process also
    // finishes its log and exits, and this VM has 2 shared cores: allow 4× that. Before the
    // fix the daemon was still busy 3 s after SIGTERM.
    let bound = 4 * (Duration::from_millis(100) + bounded);
    assert!(
        latency < bound,
        "SIGTERM took {latency:?} (bound {bound:?})"
    );
    let lines = d.stderr_lines();
    assert!(
        !lines.iter().any(|l| l.contains("wait failed")),
        "spurious wait error on SIGTERM: {lines:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13 failure 2: a second daemon on a live service exits 1 naming the service and the
/// live daemon's pid; after the owner is SIGKILLed its leftovers are cleaned up and a new
/// daemon serves.
#[test]
fn a_second_daemon_on_a_live_service_exits_1_naming_the_owner() {
    let (service, dir) = unique("exclusive");
    let mut first = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args(["run", "--service", &service, "--mode", "event", "--log-dir"])
        .arg(dir.join("second"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("{service}/rpc")), "{err}");
    assert!(
        err.contains(&format!("pid {}", first.pid())),
        "{err} (first daemon pid {})",
        first.pid()
    );
    // The first daemon still serves, and only it: no re-registrations.
    let mut c = client(&service, Duration::from_secs(2));
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    for _ in 0..20 {
        c.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
    }
    assert_eq!(c.reregistrations(), 0);
    drop(c);

    // A dead owner's leftovers do not block a new daemon.
    let (status, _) = first.signal_and_wait(libc::SIGKILL);
    assert!(!status.success());
    let _second = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let mut c = client(&service, Duration::from_secs(2));
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    c.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13 failure 6: a client that closes cleanly frees its slot at once (8 of 8 tries,
/// with no pause, on a daemon with a single slot), whether it unregisters (Rust client drop)
/// or its port just disappears (a register on a full daemon first frees the slots of ports
/// that are gone).
#[test]
fn clean_close_frees_the_slot_at_once() {
    let (service, dir) = unique("close");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        max_clients: 1,
        log_dir: Some(dir.clone()),
        ..Config::default()
    });
    for i in 0..8 {
        let mut a = client(&d.service, Duration::from_secs(2));
        a.register(&grasp(), &fop::Settings::default()).unwrap();
        a.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
        drop(a);
        let mut b = client(&d.service, Duration::from_secs(2));
        b.register(&grasp(), &fop::Settings::default())
            .unwrap_or_else(|e| panic!("try {i}: {e}"));
        drop(b);
    }
    // The port-gone path alone: a raw register that never unregisters, then the port goes.
    {
        let mut raw = client(&d.service, Duration::from_secs(2));
        let req = Request::register(&grasp(), &fop::Settings::default()).unwrap();
        raw.register_raw(req).unwrap();
        // Forget the session on the client side so Drop sends no unregister.
        raw.forget_session_for_tests();
    }
    let mut c = client(&d.service, Duration::from_secs(2));
    c.register(&grasp(), &fop::Settings::default())
        .expect("the slot of a client whose port is gone is free at once");
    drop(c);
    let s = d.finish();
    assert!(s.clients_reaped >= 1, "{s:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13 failure 6: every unknown enum value or flag bit is a clear error response.
#[test]
fn unknown_enum_values_and_flag_bits_are_rejected() {
    let (service, dir) = unique("unknown");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        ..Config::default()
    });
    let mut c = client(&d.service, Duration::from_secs(2));
    let s = fop::Settings::default();
    let base = || Request::register(&grasp(), &fop::Settings::default()).unwrap();

    let mut r = base();
    r.contacts[1] = ContactMsg {
        model: 7,
        ..r.contacts[1]
    };
    let (code, m) = rejected(c.register_raw(r));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("contacts[1].model") && m.contains('7'), "{m}");
    assert_eq!(c.last_response().error_field, msg::FIELD_MODEL);
    assert_eq!(c.last_response().error_contact, 1);

    let mut r = base();
    r.contacts[2] = ContactMsg {
        flags: 8,
        ..r.contacts[2]
    };
    let (code, m) = rejected(c.register_raw(r));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("contacts[2].flags") && m.contains("0x8"), "{m}");
    assert_eq!(c.last_response().error_field, msg::FIELD_FLAGS);

    let mut r = base();
    r.flags = 0x10;
    let (code, m) = rejected(c.register_raw(r));
    assert_eq!(code, Code::Invalid);
    assert!(m.starts_with("flags") && m.contains("0x10"), "{m}");
    assert_eq!(c.last_response().error_contact, -1);

    let mut r = base();
    r.warm_start = 12345;
    let (code, m) = rejected(c.register_raw(r));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("warm_start") && m.contains("12345"), "{m}");

    let mut r = base();
    r.objective = 9;
    let (_, m) = rejected(c.register_raw(r));
    assert!(m.contains("objective") && m.contains('9'), "{m}");

    let mut r = base();
    r.flags = msg::FLAG_POSE;
    r.pose = [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0];
    let (_, m) = rejected(c.register_raw(r));
    assert!(m.contains("pose"), "{m}");
    assert_eq!(c.last_response().error_field, msg::FIELD_POSE);

    let mut r = base();
    r.object_size = [0.1, -1.0, 0.1];
    let (_, m) = rejected(c.register_raw(r));
    assert!(m.contains("object_size"), "{m}");

    // A valid grasp still works afterwards, and so does a solve with a pose.
    c.register(&grasp(), &s).unwrap();
    let r = c
        .solve_at(
            [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        )
        .unwrap();
    assert_eq!(r.status(), Some(fop::Status::Optimal));
    let (_, m) = rejected(c.solve_at(
        [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    assert!(m.contains("pose"), "{m}");
    drop(c);
    let log = d.finish().log.unwrap();
    // The rejections are logged with the field named.
    let (raw, _) = fop_log::read_topic(&log.files[0], fop_log::TOPIC_RESPONSE).unwrap();
    let fields: Vec<String> = raw
        .iter()
        .filter_map(|b| {
            let v: serde_json::Value = serde_json::from_slice(b).unwrap();
            v["error"]["field"].as_str().map(str::to_string)
        })
        .collect();
    for f in ["model", "flags", "settings", "pose", "object_size"] {
        assert!(fields.iter().any(|x| x == f), "{f} not in {fields:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 13 failure 6: a log still being written is reported as in progress, not cut off.
#[test]
fn a_log_being_written_is_in_progress_not_cut_off() {
    let (service, dir) = unique("inprogress");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        flush_ms: 20,
        ..Config::default()
    });
    let mut c = client(&d.service, Duration::from_secs(2));
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    for _ in 0..50 {
        c.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
    }
    std::thread::sleep(Duration::from_millis(100));
    let files = common::mcap_files(&dir);
    let live = replay_files(&files, &ReplayOptions::default()).unwrap();
    assert_eq!(live.file_states[0].state, FileState::InProgress);
    assert!(live.compared >= 40, "{}", live.compared);
    drop(c);
    let log = d.finish().log.unwrap();
    let done = replay_files(&log.files, &ReplayOptions::default()).unwrap();
    assert_eq!(done.file_states[0].state, FileState::Complete);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `fopd run --help` shows the default of every option that has one.
#[test]
fn run_help_shows_every_default() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args(["run", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    let mut options = 0;
    for line in help.lines() {
        let l = line.trim_start();
        if !l.starts_with("--") {
            continue;
        }
        let name = l.split([' ', '<']).next().unwrap();
        if matches!(name, "--no-log" | "--help") {
            continue;
        }
        options += 1;
        // The description (on the same or the next line) ends with the default.
        let rest: String = help
            .lines()
            .skip_while(|x| !x.trim_start().starts_with(name))
            .take(2)
            .collect();
        assert!(
            rest.contains("[default: "),
            "{name} shows no default: {rest}"
        );
    }
    assert!(options >= 15, "{help}");
    let c = fopd::Config::default();
    assert!(help.contains(&format!("[default: {}]", c.newton_step_cap)));
    assert!(help.contains(&format!("[default: {}]", c.max_file_bytes)));
}

/// Issue 13 failure 6: an idle event-mode daemon (asleep in its iceoryx2 wait) stops on
/// SIGTERM at once and without a spurious `wait failed: InterruptSignal`; SIGINT likewise.
#[test]
fn an_idle_event_daemon_stops_quietly_on_sigterm_and_sigint() {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        let (service, dir) = unique("quiet");
        let mut d = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
        std::thread::sleep(Duration::from_millis(300));
        let child = d.child.take().unwrap();
        let t0 = Instant::now();
        // SAFETY: kill(2) on our own child.
        unsafe {
            libc::kill(child.id() as i32, sig);
        }
        let out = child.wait_with_output().unwrap();
        let latency = t0.elapsed();
        assert!(out.status.success(), "signal {sig}: {:?}", out.status);
        // Idle, the server wakes from its wait at the signal; 100 ms is the bound
        // (with no solve in progress), doubled for process exit on a shared 2-core VM.
        assert!(
            latency < Duration::from_millis(200),
            "signal {sig}: {latency:?}"
        );
        eprintln!("idle event daemon, signal {sig}: exit after {latency:?}");
        // Let the stderr reader see the last lines.
        std::thread::sleep(Duration::from_millis(100));
        let lines = d.stderr_lines();
        assert!(
            lines.iter().any(|l| l.contains("stopped after")),
            "{lines:?}"
        );
        assert!(
            !lines.iter().any(|l| l.contains("wait failed")),
            "spurious wait error: {lines:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
