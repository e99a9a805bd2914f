//! Issue 26: nothing answered is lost when the daemon dies. A client streams 2000 solves at
//! 1 kHz (`fopd client --count 2000`, traced), and the daemon is SIGKILLed the moment the
//! client has its last answer. The log must then hold every request answered more than
//! 1 ms before the kill, and `fop replay` (its library) must read and replay it: at most 2
//! answered requests missing, in each of 3 rounds (before the crash-safe log: about 400, the
//! unflushed chunk).

mod common;

use std::sync::{Arc, Mutex};

use common::trace::{TracedClient, is_logged, logged_answers, unix_ns};
use common::{DaemonProcess, mcap_files, unique};
use fop_log::replay::{ReplayOptions, replay_files};

/// The most answers the kill may take with it: those of its last millisecond.
const MAX_MISSING: usize = 2;

#[test]
fn a_daemon_sigkilled_after_the_last_answer_has_logged_all_but_the_last_millisecond() {
    for round in 1..=3 {
        let (service, dir) = unique(&format!("crash-{round}"));
        let mut daemon = DaemonProcess::spawn(&service, &dir, &[]);
        let pid = daemon.pid();
        let killed_at = Arc::new(Mutex::new(0u64));
        let k = killed_at.clone();
        // The kill runs on the thread that reads the client's lines, the moment its final
        // line (written right after its last answer) arrives.
        let mut client = TracedClient::spawn(
            &service,
            &["--count", "2000", "--rate-hz", "1000"],
            Some(Box::new(move || {
                *k.lock().unwrap() = unix_ns();
                // SAFETY: kill(2) of our own child.
                unsafe {
                    libc::kill(pid, libc::SIGKILL);
                }
            })),
        );
        let trace = client.wait();
        let (status, _) = daemon.signal_and_wait(libc::SIGKILL);
        assert!(!status.success());
        let kill = *killed_at.lock().unwrap();
        assert!(
            kill > 0,
            "round {round}: the client never finished: {trace:?}"
        );
        let id = trace.client.expect("the client printed its port id");
        let summary = trace.summary.as_ref().unwrap();
        assert_eq!(summary["ok"], 2000, "round {round}: {summary}");
        assert_eq!(trace.answers.len(), 2001, "the register and 2000 solves");

        let (logged, states) = logged_answers(&dir);
        let missing: Vec<(u64, f64)> = trace
            .answers
            .iter()
            .filter(|&&(seq, _, _)| !is_logged(&logged, id, seq))
            .map(|&(seq, at, _)| (seq, (kill as f64 - at as f64) / 1e6))
            .collect();
        let files = mcap_files(&dir);
        let report = replay_files(&files, &ReplayOptions::default()).unwrap();
        eprintln!(
            "round {round}: {} answered, {} missing from the log {:?} (seq, ms before the kill), files {states:?}; fop replay: {} requests, {} compared, {} mismatches",
            trace.answers.len(),
            missing.len(),
            missing,
            report.requests,
            report.compared,
            report.mismatches
        );
        for &(seq, ms) in &missing {
            assert!(
                ms <= 1.0,
                "round {round}: request {seq}, answered {ms:.3} ms before the kill, is not in the log"
            );
        }
        assert!(missing.len() <= MAX_MISSING, "round {round}: {missing:?}");
        assert_eq!(report.mismatches, 0, "{:?}", report.mismatch_list);
        assert!(
            report.compared as usize >= trace.answers.len() - missing.len(),
            "fop replay re-solves every logged answer"
        );
        assert!(
            !report.complete,
            "a killed daemon cannot have finished its file"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
