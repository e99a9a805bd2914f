//! MCAP logging under signals, crashes and rotation, and replay of real logs.

mod common;

use std::time::Duration;

use common::{DaemonProcess, TestDaemon, grasp, mcap_files, unique};
use fop_log::replay::{ReplayOptions, replay_files};
use fop_log::{LogRequest, TOPIC_REQUEST, TOPIC_RESPONSE, read_topic};
use fopd::{Client, ClientOptions, Config, ServerMode, WaitMode};

fn wrench(k: usize) -> [f64; 6] {
    let s = k as f64 * 0.003;
    [
        0.8 * s.sin(),
        0.5 * (2.0 * s).sin(),
        -9.81 + s.cos(),
        0.01 * s.cos(),
        0.0,
        0.02 * s.sin(),
    ]
}

fn stream(service: &str, n: usize) -> Client {
    let mut opts = ClientOptions::new(service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    for k in 0..n {
        c.solve(wrench(k)).unwrap();
    }
    c
}

#[test]
fn sigterm_flushes_every_record() {
    let (service, dir) = unique("sigterm");
    let mut d = DaemonProcess::spawn(&service, &dir, &["--mode", "event"]);
    let n = 300;
    let c = stream(&service, n);
    let (status, out) = d.signal_and_wait(libc::SIGTERM);
    drop(c);
    assert!(status.success(), "{status:?}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["requests"].as_u64(), Some(n as u64 + 1));
    let files = mcap_files(&dir);
    assert_eq!(files.len(), 1);
    let (reqs, complete) = read_topic(&files[0], TOPIC_REQUEST).unwrap();
    let (resps, _) = read_topic(&files[0], TOPIC_RESPONSE).unwrap();
    assert!(
        complete,
        "SIGTERM must finish the file (footer and summary)"
    );
    assert_eq!(reqs.len(), n + 1);
    assert_eq!(resps.len(), n + 1);
    let report = replay_files(&files, &ReplayOptions::default()).unwrap();
    assert_eq!(report.compared, n as u64 + 1);
    assert_eq!(report.mismatches, 0, "{:?}", report.mismatch_list);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigkill_leaves_a_file_readable_up_to_the_last_flush() {
    let (service, dir) = unique("sigkill");
    let mut d = DaemonProcess::spawn(&service, &dir, &["--mode", "event", "--flush-ms", "50"]);
    let n = 400;
    let c = stream(&service, n);
    // Wait for a few flush periods so every record is in a finished chunk.
    std::thread::sleep(Duration::from_millis(400));
    let (status, _) = d.signal_and_wait(libc::SIGKILL);
    drop(c);
    assert!(!status.success());
    let files = mcap_files(&dir);
    assert_eq!(files.len(), 1);
    let (reqs, complete) = read_topic(&files[0], TOPIC_REQUEST).unwrap();
    assert!(!complete, "a killed daemon cannot have written the footer");
    assert_eq!(
        reqs.len(),
        n + 1,
        "all records flushed before the kill are readable"
    );
    let report = replay_files(&files, &ReplayOptions::default()).unwrap();
    assert!(!report.complete);
    assert_eq!(report.mismatches, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn files_rotate_by_size_and_each_replays_alone() {
    let (service, dir) = unique("rotate");
    let d = TestDaemon::start_with(Config {
        service,
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        max_file_bytes: 16 * 1024,
        flush_ms: 5,
        scene_period_ms: 0,
        ..Config::default()
    });
    let n = 600;
    // Rotation is checked at each flush, so the solves come in bursts with pauses longer
    // than the flush period: on a loaded machine one fast burst could otherwise fit in a
    // single flush and a single file.
    let mut c = stream(&d.service, 0);
    for k in 0..n {
        c.solve(wrench(k)).unwrap();
        if k % 50 == 49 {
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    c.unregister().unwrap();
    drop(c);
    let log = d.finish().log.unwrap();
    assert_eq!(log.dropped, 0);
    // register + n solves + unregister
    assert_eq!(log.records, n as u64 + 2);
    assert!(log.files.len() >= 2, "{:?}", log.files);
    let mut total = 0;
    for (i, f) in log.files.iter().enumerate() {
        let (raw, complete) = read_topic(f, TOPIC_REQUEST).unwrap();
        assert!(complete);
        let reqs: Vec<LogRequest> = raw
            .iter()
            .map(|b| serde_json::from_slice(b).unwrap())
            .collect();
        if i > 0 {
            assert!(reqs[0].carried_over && reqs[0].kind == "register");
        }
        total += reqs.iter().filter(|q| !q.carried_over).count();
        let alone = replay_files(std::slice::from_ref(f), &ReplayOptions::default()).unwrap();
        assert_eq!(alone.unreplayable, 0, "file {i}");
        assert_eq!(alone.mismatches, 0, "file {i}: {:?}", alone.mismatch_list);
    }
    assert_eq!(total, n + 2, "every record in exactly one file");
    let all = replay_files(&log.files, &ReplayOptions::default()).unwrap();
    assert_eq!(all.compared, n as u64 + 1);
    assert_eq!(all.mismatches, 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Copies an MCAP file, letting `edit` change the JSON of chosen response messages.
fn rewrite(
    src: &std::path::Path,
    dst: &std::path::Path,
    mut edit: impl FnMut(usize, &mut serde_json::Value),
) {
    let data = std::fs::read(src).unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(dst).unwrap())).unwrap();
    let mut k = 0;
    for m in mcap::MessageStream::new(&data).unwrap() {
        let mut m = m.unwrap();
        if m.channel.topic == TOPIC_RESPONSE {
            let mut v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            edit(k, &mut v);
            m.data = serde_json::to_vec(&v).unwrap().into();
            k += 1;
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn replay_reports_value_and_status_differences() {
    let (service, dir) = unique("replay");
    let d = TestDaemon::start(&service.replace('/', "-"), ServerMode::Event);
    let n = 300;
    stream(&d.service, n).unregister().unwrap();
    let log = d.finish().log.unwrap();
    let clean = replay_files(&log.files, &ReplayOptions::default()).unwrap();
    assert_eq!(clean.requests, n as u64 + 2);
    assert_eq!(clean.compared, n as u64 + 1);
    assert_eq!(clean.mismatches, 0);
    // The register's first solve is compared, but the step statistics are of the solves.
    assert_eq!(clean.newton_steps_replayed.n, n);
    assert_eq!((clean.registers, clean.solves), (1, n as u64));

    let tampered = log.files[0].with_extension("tampered.mcap");
    rewrite(&log.files[0], &tampered, |k, v| {
        if k == 10 {
            let x = v["value"].as_f64().unwrap();
            v["value"] = serde_json::json!(x * 1.01);
        }
        if k == 20 {
            v["status"] = serde_json::json!("infeasible");
        }
        if k == 30 {
            let x = v["value"].as_f64().unwrap();
            v["value"] = serde_json::json!(x * (1.0 + 1e-4)); // within tolerance
        }
    });
    let r = replay_files(&[tampered], &ReplayOptions::default()).unwrap();
    assert_eq!(r.mismatches, 2, "{:?}", r.mismatch_list);
    assert_eq!(r.mismatch_list[0].what, "value");
    assert_eq!(r.mismatch_list[1].what, "status");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(log.files[0].parent().unwrap());
}

/// Issue 27: the demo, the replay of its log and the export count and name the same things.
/// The solves are the controller's `solve` requests, with their statuses by name; the
/// session's register (which solves the grasp once, cold) and unregister are requests but
/// not solves. (The replay counted the register as a solve, and its cold solve was the
/// "slowest solve"; the unregister's response added an `unsolved` status.)
#[test]
fn the_demo_its_replay_and_its_export_count_the_same_solves() {
    use fop_log::export::{ExportFormat, Exporter};
    use fop_log::replay::replay_files_with;

    let (_, dir) = unique("demo-counts");
    let opts = fopd::demo::DemoOptions {
        seconds: 0.3,
        mode: ServerMode::Event,
        log_dir: dir.clone(),
        ..fopd::demo::DemoOptions::default()
    };
    let demo = fopd::demo::run(&opts).unwrap();
    assert_eq!(demo.solves, 300);
    let answered: usize = demo.statuses.values().sum();
    assert_eq!(answered + demo.lost, demo.solves, "{:?}", demo.statuses);
    assert_eq!(
        demo.records, 302,
        "one record per request: register, solves, unregister"
    );

    let report = replay_files(&demo.files, &ReplayOptions::default()).unwrap();
    assert_eq!(report.mismatches, 0, "{:?}", report.mismatch_list);
    assert_eq!(report.requests, demo.records);
    let kinds: Vec<(&str, u64)> = report.kinds.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(kinds, [("register", 1), ("solve", 300), ("unregister", 1)]);
    assert_eq!(report.solves, demo.solves as u64);
    assert_eq!(report.registers, 1);
    assert_eq!(report.statuses.values().sum::<u64>(), report.solves);
    assert_eq!(report.register_statuses.values().sum::<u64>(), 1);
    assert!(
        !report.statuses.contains_key("unsolved"),
        "the unregister's response is not a solve status: {:?}",
        report.statuses
    );
    // The solve statistics are of the solves alone.
    assert_eq!(report.newton_steps_logged.n, 300);
    assert_eq!(report.solve_us_logged.n, 300);
    if demo.lost == 0 {
        // Every answer the demo saw is the one in the log: the same statuses by name, the
        // same slowest solve.
        let logged: Vec<(String, usize)> = report
            .statuses
            .iter()
            .map(|(k, v)| (k.clone(), *v as usize))
            .collect();
        let seen: Vec<(String, usize)> = demo.statuses.clone().into_iter().collect();
        assert_eq!(logged, seen);
        assert_eq!(report.solve_us_logged.max, demo.solve_us.max);
        assert_eq!(report.newton_steps_logged.max, demo.newton_steps.max);
    }

    let out = dir.join("solves.csv");
    let mut x = Exporter::create(ExportFormat::Csv, &out, &demo.files, false).unwrap();
    replay_files_with(&demo.files, &ReplayOptions::default(), Some(&mut x)).unwrap();
    let summary = x.finish().unwrap();
    assert_eq!(
        (summary.rows, summary.registers, summary.solves),
        (301, 1, 300)
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let kind = header.iter().position(|&c| c == "kind").unwrap();
    let solve_rows = text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(kind) == Some("solve"))
        .count();
    assert_eq!(solve_rows, 300);
    let _ = std::fs::remove_dir_all(&dir);
}
