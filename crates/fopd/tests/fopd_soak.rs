//! Issue 26: a soak test with faults, bounded in time. For `FOPD_SOAK_SECS` (default 180):
//! - 16 `fopd client --trace` processes at 1 kHz: 12 run throughout, 4 are SIGKILLed now
//!   and then and started again (a new client each time);
//! - one client floods: it sends its next request the moment it has an answer;
//! - the daemon (event mode, small files so that they rotate) is SIGKILLed at one third and
//!   at two thirds of the run and started again; at the end it is stopped with SIGTERM.
//!
//! Every client reports each answer (its seq and arrival time) as it gets it. At the end the
//! test reads every log file the three daemons wrote and fails if an answered request is not
//! in the log, unless it was answered in the last millisecond before a kill of the daemon (or
//! arrived after it, sent before it). It prints, per client, the answered, failed and late
//! (round trip longer than the 1 ms period) requests and how many the log holds.
//!
//! It takes minutes, so `cargo test` skips it; CI runs it (`.ci/run`):
//! `cargo test --release -p fopd --test fopd_soak -- --ignored --nocapture`.

mod common;

use std::time::{Duration, Instant};

use common::trace::{Trace, TracedClient, is_logged, logged_answers, unix_ns};
use common::{DaemonProcess, unique};

/// A client slot of the soak: its kind, and every process that ran in it.
struct Slot {
    name: String,
    running: Option<TracedClient>,
    done: Vec<Trace>,
}

/// One SIGKILL of the daemon: when, and when the next one was started.
struct Kill {
    at: u64,
    restarted: u64,
}

#[derive(Default)]
struct Counts {
    incarnations: usize,
    answered: u64,
    failed: u64,
    late: u64,
    logged: u64,
    last_ms: u64,
    lost: u64,
    /// The first few lost answers, for the failure message.
    examples: Vec<String>,
}

fn spawn_client(service: &str, flood: bool) -> TracedClient {
    let rate = if flood { "1000000" } else { "1000" };
    TracedClient::spawn(
        service,
        &["--count", "0", "--rate-hz", rate, "--timeout-ms", "200"],
        None,
    )
}

#[test]
#[ignore = "a soak of minutes; CI runs it with --ignored"]
fn sixteen_clients_a_flood_crashing_clients_and_a_twice_killed_daemon_lose_no_answer() {
    let secs: u64 = std::env::var("FOPD_SOAK_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(180);
    let (service, dir) = unique("soak");
    let daemon_args = [
        "--mode",
        "event",
        "--max-clients",
        "32",
        "--max-file-bytes",
        "67108864",
    ];
    let mut daemon = DaemonProcess::spawn(&service, &dir, &daemon_args);
    let mut slots: Vec<Slot> = (0..17)
        .map(|i| Slot {
            name: match i {
                0..12 => format!("steady-{i:02}"),
                12..16 => format!("crashing-{}", i - 12),
                _ => "flood".to_string(),
            },
            running: Some(spawn_client(&service, i == 16)),
            done: Vec::new(),
        })
        .collect();

    let start = Instant::now();
    let total = Duration::from_secs(secs);
    let daemon_kills = [total / 3, total * 2 / 3];
    let mut kills: Vec<Kill> = Vec::new();
    // Crashing client c is killed every 17 + 6c seconds (staggered), and restarted 100 ms
    // later.
    let crash_period = |c: usize| Duration::from_secs(17 + 6 * c as u64);
    let mut next_crash: Vec<Duration> = (0..4).map(crash_period).collect();
    let mut restart_at: Vec<Option<Instant>> = vec![None; 4];
    let mut next_daemon_kill = 0;
    while start.elapsed() < total {
        let now = start.elapsed();
        if next_daemon_kill < daemon_kills.len() && now >= daemon_kills[next_daemon_kill] {
            let at = unix_ns();
            let (status, _) = daemon.signal_and_wait(libc::SIGKILL);
            assert!(!status.success());
            std::thread::sleep(Duration::from_millis(300));
            let restarted = unix_ns();
            daemon = DaemonProcess::spawn(&service, &dir, &daemon_args);
            kills.push(Kill { at, restarted });
            eprintln!(
                "soak: t = {:.1} s: daemon SIGKILLed and started again",
                now.as_secs_f64()
            );
            next_daemon_kill += 1;
        }
        for c in 0..4 {
            let slot = &mut slots[12 + c];
            if now >= next_crash[c] && slot.running.is_some() {
                let trace = slot.running.take().unwrap().kill();
                slot.done.push(trace);
                restart_at[c] = Some(Instant::now() + Duration::from_millis(100));
                next_crash[c] += crash_period(c);
            }
            if restart_at[c].is_some_and(|t| Instant::now() >= t) {
                slot.running = Some(spawn_client(&service, false));
                restart_at[c] = None;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // The end: the clients go (their answers are all in), then the daemon stops cleanly.
    for slot in &mut slots {
        if let Some(c) = slot.running.take() {
            slot.done.push(c.kill());
        }
    }
    std::thread::sleep(Duration::from_millis(200));
    let (status, out) = daemon.signal_and_wait(libc::SIGTERM);
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_default();
    eprintln!(
        "soak: last daemon: exit {:?}, {} requests, log {}",
        status.code(),
        summary["requests"],
        summary["log"]
    );

    let (logged, states) = logged_answers(&dir);
    let mut total_counts = Counts::default();
    eprintln!(
        "soak: {secs} s; {:<12} {:>5} {:>9} {:>7} {:>8} {:>9} {:>8} {:>5}",
        "client", "runs", "answered", "failed", "late", "logged", "last ms", "lost"
    );
    for slot in &slots {
        let mut c = Counts {
            incarnations: slot.done.len(),
            ..Counts::default()
        };
        for t in &slot.done {
            c.failed += t.failed;
            let Some(id) = t.client else { continue };
            for &(seq, at, rtt) in &t.answers {
                c.answered += 1;
                if rtt > 1_000_000 {
                    c.late += 1;
                }
                if is_logged(&logged, id, seq) {
                    c.logged += 1;
                } else if kills
                    .iter()
                    .any(|k| at + 1_000_000 > k.at && at < k.restarted)
                {
                    c.last_ms += 1;
                } else {
                    c.lost += 1;
                    if c.examples.len() < 5 {
                        c.examples.push(format!("{} seq {seq} at {at}", slot.name));
                    }
                }
            }
        }
        eprintln!(
            "soak:       {:<12} {:>5} {:>9} {:>7} {:>8} {:>9} {:>8} {:>5}",
            slot.name, c.incarnations, c.answered, c.failed, c.late, c.logged, c.last_ms, c.lost
        );
        total_counts.incarnations += c.incarnations;
        total_counts.answered += c.answered;
        total_counts.failed += c.failed;
        total_counts.late += c.late;
        total_counts.logged += c.logged;
        total_counts.last_ms += c.last_ms;
        total_counts.lost += c.lost;
        total_counts.examples.extend(c.examples);
    }
    let t = &total_counts;
    eprintln!(
        "soak:       {:<12} {:>5} {:>9} {:>7} {:>8} {:>9} {:>8} {:>5}",
        "all", t.incarnations, t.answered, t.failed, t.late, t.logged, t.last_ms, t.lost
    );
    eprintln!(
        "soak: log completeness {:.6} ({} of {} answered requests logged; {} answered in the last millisecond before one of {} daemon kills are not); files: {states:?}",
        t.logged as f64 / t.answered.max(1) as f64,
        t.logged,
        t.answered,
        t.last_ms,
        kills.len()
    );
    let _ = std::fs::remove_dir_all(&dir);

    assert_eq!(kills.len(), 2, "the daemon was killed twice");
    assert!(status.success(), "the last daemon stops cleanly: {summary}");
    assert_eq!(
        summary["log"]["dropped"].as_u64(),
        Some(0),
        "the last daemon logged every record: {summary}"
    );
    assert!(
        t.answered >= 16 * 100 * secs,
        "the clients were served: {} answers",
        t.answered
    );
    assert_eq!(
        t.lost, 0,
        "answered requests missing from the log (not in the last millisecond before a kill), the first: {:?}",
        t.examples
    );
}
