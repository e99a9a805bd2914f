//! Faults: garbage requests, a SIGKILLed client, a restarted daemon.

mod common;

use std::time::{Duration, Instant};

use common::{DaemonProcess, TestDaemon, grasp, unique};
use fopd::msg::{self, ContactMsg, Request};
use fopd::{Client, ClientError, ClientOptions, Code, Config, ServerMode, WaitMode};

fn rejected(r: Result<&fopd::Response, ClientError>) -> (Code, String) {
    match r {
        Err(ClientError::Rejected { code, message }) => (code, message),
        Err(e) => panic!("expected a rejection, got error {e}"),
        Ok(r) => panic!("expected a rejection, got {:?}", r.code()),
    }
}

#[test]
fn garbage_requests_get_error_responses_and_the_daemon_keeps_serving() {
    let (service, dir) = unique("garbage");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        max_contacts: 8,
        log_dir: Some(dir),
        ..Config::default()
    });
    let mut opts = ClientOptions::new(&d.service);
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    let s = fop::Settings::default();

    // NaN position.
    let mut p = grasp();
    p.contacts[1].position[2] = f64::NAN;
    let (code, m) = rejected(c.register(&p, &s));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("contacts[1]") && m.contains("position"), "{m}");

    // Zero normal.
    let mut p = grasp();
    p.contacts[0].normal = [0.0; 3];
    let (code, m) = rejected(c.register(&p, &s));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("normal"), "{m}");
    assert_eq!(c.last_response().error_contact, 0);
    assert_eq!(
        c.last_response().error_field,
        msg::field_code(fop::Field::Normal)
    );

    // More contacts than the daemon's limit (8), and a length field beyond the capacity.
    let mut p = grasp();
    while p.contacts.len() < 12 {
        p.contacts.push(p.contacts[0].clone());
    }
    let (code, m) = rejected(c.register(&p, &s));
    assert_eq!(code, Code::TooManyContacts);
    assert!(m.contains("12"), "{m}");
    let (code, _) = rejected(c.register_with_corrupt_length(&grasp(), 1_000_000));
    assert_eq!(code, Code::TooManyContacts);

    // Unknown kind and unknown objective code.
    let mut raw = Request::register(&grasp(), &s).unwrap();
    raw.kind = 77;
    assert_eq!(rejected(c.register_raw(raw)).0, Code::BadKind);
    let mut raw = Request::register(&grasp(), &s).unwrap();
    raw.objective = 9;
    assert_eq!(rejected(c.register_raw(raw)).0, Code::Invalid);
    // Negative friction in a raw contact.
    let mut raw = Request::register(&grasp(), &s).unwrap();
    raw.contacts[2] = ContactMsg {
        mu: -1.0,
        ..raw.contacts[2]
    };
    let (code, m) = rejected(c.register_raw(raw));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("contacts[2]") && m.contains("mu"), "{m}");

    // A valid grasp, then a NaN wrench, then valid solves again.
    c.register(&grasp(), &s).unwrap();
    let (code, m) = rejected(c.solve([f64::NAN, 0.0, -9.81, 0.0, 0.0, 0.0]));
    assert_eq!(code, Code::Invalid);
    assert!(m.contains("wrench"), "{m}");
    let (code, _) = rejected(c.solve([f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(code, Code::Invalid);
    let r = c.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(r.status(), Some(fop::Status::Optimal));

    let summary = d.finish();
    assert!(summary.errors >= 9, "{summary:?}");
    assert_eq!(summary.log.unwrap().dropped, 0);
}

#[test]
// The victim is SIGKILLed and waited for below; a failed assertion before that leaves it to
// the test harness.
#[allow(clippy::zombie_processes)]
fn sigkilled_client_does_not_disturb_others_and_is_reaped() {
    let (service, dir) = unique("sigkill-client");
    let mut daemon = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let mut victim = std::process::Command::new(env!("CARGO_BIN_EXE_fopd"))
        .args([
            "client",
            "--service",
            &service,
            "--count",
            "0",
            "--rate-hz",
            "2000",
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::BufRead;
        let out = victim.stdout.take().unwrap();
        let mut line = String::new();
        std::io::BufReader::new(out).read_line(&mut line).unwrap();
        assert!(line.contains("registered"), "{line}");
    }

    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    let p = grasp();
    c.register(&p, &fop::Settings::default()).unwrap();
    let mut reference = fop::Solver::new(&p, fop::Settings::default()).unwrap();
    let start = Instant::now();
    let mut killed = false;
    let mut n = 0;
    while start.elapsed() < Duration::from_millis(1500) {
        if !killed && start.elapsed() > Duration::from_millis(300) {
            victim.kill().unwrap(); // SIGKILL, possibly mid-request
            victim.wait().unwrap();
            killed = true;
        }
        let w = [0.1 * (n as f64 * 0.01).sin(), 0.0, -9.81, 0.0, 0.0, 0.0];
        reference.set_wrench(w).unwrap();
        let expect = reference.solve().value;
        let r = c.solve(w).expect("the surviving client is served");
        assert!((r.value - expect).abs() <= 2e-3 * expect);
        n += 1;
    }
    assert!(killed);
    drop(c);
    // Give the janitor (500 ms period) time to clean the dead node and the server to reap.
    std::thread::sleep(Duration::from_millis(800));
    let (status, out) = daemon.signal_and_wait(libc::SIGTERM);
    assert!(status.success(), "{status:?}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(
        summary["clients_reaped"].as_u64().unwrap() >= 1,
        "{summary}"
    );
    assert_eq!(summary["log"]["dropped"].as_u64(), Some(0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn daemon_restarted_under_a_running_client_is_reconnected() {
    let (service, dir) = unique("restart");
    let mut daemon = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let mut opts = ClientOptions::new(&service);
    opts.timeout = Duration::from_millis(300);
    let mut c = Client::connect(opts).unwrap();
    let p = grasp();
    c.register(&p, &fop::Settings::default()).unwrap();
    let w = [0.2, -0.1, -9.81, 0.0, 0.01, 0.0];
    let before = c.solve(w).unwrap().value;

    let (status, _) = daemon.signal_and_wait(libc::SIGTERM);
    assert!(status.success());
    // While the daemon is down, calls fail fast or time out; they never hang.
    assert!(c.solve(w).is_err());

    let _daemon2 = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let deadline = Instant::now() + Duration::from_secs(15);
    let after = loop {
        match c.solve(w) {
            Ok(r) => break r.value,
            Err(e) => {
                assert!(Instant::now() < deadline, "never reconnected: {e}");
                std::thread::sleep(Duration::from_millis(20));
            }
        }
    };
    assert!(c.reregistrations() >= 1);
    assert!(
        (after - before).abs() <= 2e-3 * before,
        "{before} vs {after}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
