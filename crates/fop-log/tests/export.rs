//! The exports (`fop replay --export csv|jsonl|ros2`): a real log (a daemon in this process,
//! two real iceoryx2 clients: the demo hand with poses, and a soft two-finger pinch whose
//! last wrench is a twist it cannot hold), exported through the replay as `fop replay` does,
//! read back here (CSV and JSON Lines parsed, the bag with the `mcap` crate and CDR decoded)
//! and compared value for value with the log. (`fop-cli`'s `cli_replay` runs the binary on
//! logs of its own: exit codes, refusals, `--force`.)
//!
//! With `FOP_CHECK_PYTHON` set to a Python that has `rosbags`, `mcap` and
//! `mcap-ros2-support` (`.ci/run` and `scripts/export-test.sh` make one), the same files are
//! also checked by `scripts/check_export.py` with both Python ROS 2 readers.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use fop_log::export::ros2_msgs::{MarkerArray, TfMessage, WrenchStamped, decode};
use fop_log::export::{ExportFormat, Exporter};
use fop_log::replay::{ReplayOptions, replay_files_with, replay_reads_with};
use fop_log::{LogRequest, LogResponse, TOPIC_REQUEST, TOPIC_RESPONSE, read_log};
use fopd::{Client, ClientOptions, Config, Daemon, ServerMode, WaitMode};

const DEMO_SOLVES: usize = 120;
const PINCH_SOLVES: usize = 30;

fn client(service: &str) -> Client {
    let mut opts = ClientOptions::new(service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    Client::connect(opts).unwrap()
}

/// Writes the log: a daemon, the demo client and a soft pinch with normal force limits (its
/// last solve infeasible).
pub fn rich_log(dir: &Path) -> PathBuf {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let service = format!("fop-log-test/export-{}-{nonce}", std::process::id());
    let mut d = Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.to_path_buf()),
        flush_ms: 5,
        ..Config::default()
    })
    .unwrap();
    let stop = d.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    d.notify_ready(tx);
    let server = std::thread::spawn(move || d.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();

    let mut demo = client(&service);
    demo.register_with_object(
        &fopd::demo::demo_grasp(),
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )
    .unwrap();
    let mut pinch = client(&service);
    let pinch_grasp = fop::Problem {
        contacts: vec![
            fop::Contact {
                max_normal: Some(10.0),
                ..fop::Contact::soft([0.01, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.8, 0.01)
            },
            fop::Contact {
                max_normal: Some(10.0),
                ..fop::Contact::soft([-0.01, 0.0, 0.0], [1.0, 0.0, 0.0], 0.8, 0.01)
            },
        ],
        wrench: [0.0, 0.0, -0.981, 0.0, 0.0, 0.0],
        objective: fop::Objective::MaxForce,
    };
    pinch
        .register(&pinch_grasp, &fop::Settings::default())
        .unwrap();
    for k in 0..DEMO_SOLVES {
        let t = k as f64 * 1e-3;
        demo.solve_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))
            .unwrap();
        if k < PINCH_SOLVES {
            // A growing twist about the finger axis; the last one needs more torsion than
            // the fingers give at their normal force limit (γ·10 N = 0.1 N·m each).
            let twist = if k + 1 == PINCH_SOLVES {
                1.0
            } else {
                0.002 * k as f64
            };
            let w = [0.0, 0.0, -0.981, twist, 0.0, 0.0];
            let r = pinch.solve(w).unwrap();
            if k + 1 == PINCH_SOLVES {
                assert!(r.status().unwrap().is_infeasible(), "{:?}", r.status());
            }
        }
    }
    pinch.unregister().unwrap();
    demo.unregister().unwrap();
    stop.stop();
    let log = server.join().unwrap().unwrap().log.unwrap();
    assert_eq!(log.dropped, 0);
    assert_eq!(log.files.len(), 1);
    log.files[0].clone()
}

/// The logged solves (see `fop_log::export`), in log order.
fn logged_solves(path: &Path) -> Vec<(LogRequest, LogResponse)> {
    let read = read_log(path, &[TOPIC_REQUEST, TOPIC_RESPONSE]).unwrap();
    let reqs: Vec<LogRequest> = read.messages[0]
        .iter()
        .map(|b| serde_json::from_slice(b).unwrap())
        .collect();
    let resps: HashMap<u64, LogResponse> = read.messages[1]
        .iter()
        .map(|b| serde_json::from_slice::<LogResponse>(b).unwrap())
        .map(|r| (r.id, r))
        .collect();
    reqs.into_iter()
        .filter_map(|q| {
            let r = resps.get(&q.id)?.clone();
            fop_log::export::as_solve(&q, Some(&r))?;
            Some((q, r))
        })
        .collect()
}

/// Exports `log` to `out` as `fop replay --export FORMAT OUT LOG` does.
fn export(format: &str, out: &Path, log: &Path) {
    let f = ExportFormat::from_name(format).unwrap();
    let logs = [log.to_path_buf()];
    let mut x = Exporter::create(f, out, &logs, false).unwrap();
    let report = replay_files_with(&logs, &ReplayOptions::default(), Some(&mut x)).unwrap();
    assert_eq!(report.mismatches, 0, "{:?}", report.mismatch_list);
    // The same log replayed from memory (as the fuzz target `log_reader` does) gives the
    // same report, solve times aside.
    let bytes = std::fs::read(log).unwrap();
    let read = fop_log::read_log_bytes(&bytes, &[TOPIC_REQUEST, TOPIC_RESPONSE]);
    let mem = replay_reads_with(
        [Ok((log.to_path_buf(), read))],
        &ReplayOptions::default(),
        None,
    )
    .unwrap();
    let counts = |r: &fop_log::replay::ReplayReport| {
        (
            r.files.clone(),
            r.complete,
            r.corrupt,
            r.requests,
            r.compared,
            r.protocol_only,
            r.unreplayable,
            r.mismatches,
            r.statuses.clone(),
            r.newton_steps_histogram.clone(),
        )
    };
    assert_eq!(counts(&mem), counts(&report));
    let summary = x.finish().unwrap();
    assert_eq!(summary.path, out);
}

fn held(r: &LogResponse) -> Vec<[f64; 6]> {
    fop_log::export::held_forces(r)
}

fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

fn parse_cell(s: &str) -> Option<f64> {
    (!s.is_empty()).then(|| match s {
        "NaN" => f64::NAN,
        "inf" => f64::INFINITY,
        "-inf" => f64::NEG_INFINITY,
        _ => s.parse().unwrap(),
    })
}

fn check_csv(path: &Path, solves: &[(LogRequest, LogResponse)]) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), solves.len(), "one row per logged solve");
    // Columns for the largest grasp (the demo hand's five contacts).
    assert_eq!(header.len(), 19 + 6 * 5);
    for (row, (q, r)) in rows.iter().zip(solves) {
        assert_eq!(row.len(), header.len());
        assert_eq!(row[col("t_ns")].parse::<u64>().unwrap(), q.t_ns);
        assert_eq!(row[col("session")].parse::<u64>().unwrap(), r.session);
        assert_eq!(row[col("status")], r.status);
        assert_eq!(row[col("kind")], q.kind);
        assert_eq!(
            row[col("newton_steps")].parse::<u32>().unwrap(),
            r.newton_steps
        );
        for (name, v) in [
            ("value", r.value.0),
            ("lower_bound", r.lower_bound.0),
            ("f_max", r.f_max.0),
            ("wrench_fx", q.wrench[0].0),
            ("wrench_tx", q.wrench[3].0),
            ("wrench_tz", q.wrench[5].0),
        ] {
            assert!(same(parse_cell(row[col(name)]).unwrap(), v), "{name}");
        }
        for i in 0..5 {
            for (k, s) in ["fx", "fy", "fz", "mx", "my", "mz"].iter().enumerate() {
                let cell = parse_cell(row[col(&format!("c{i}_{s}"))]);
                match held(r).get(i) {
                    Some(f) => assert!(same(cell.unwrap(), f[k])),
                    None => assert_eq!(cell, None, "c{i}_{s} of a smaller grasp"),
                }
            }
        }
    }
}

fn check_jsonl(path: &Path, solves: &[(LogRequest, LogResponse)]) {
    let text = std::fs::read_to_string(path).unwrap();
    let rows: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), solves.len());
    for (row, (q, r)) in rows.iter().zip(solves) {
        assert_eq!(row["t_ns"], q.t_ns);
        assert_eq!(row["status"], r.status.as_str());
        for (i, f) in held(r).iter().enumerate() {
            assert_eq!(row[format!("c{i}_fz")].as_f64().unwrap(), f[2]);
        }
        if held(r).is_empty() {
            assert!(row.get("c0_fx").is_none());
        }
    }
}

fn check_bag(path: &Path, solves: &[(LogRequest, LogResponse)]) {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    for ch in summary.channels.values() {
        assert_eq!(ch.message_encoding, "cdr", "{}", ch.topic);
        assert!(ch.metadata.contains_key("offered_qos_profiles"));
        assert_eq!(ch.schema.as_ref().unwrap().encoding, "ros2msg");
    }
    let mut topics: HashMap<String, Vec<(u64, Vec<u8>)>> = HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    let mut count: HashMap<u64, usize> = HashMap::new();
    let mut infeasible = 0;
    for (q, r) in solves {
        let k = *count.entry(r.session).and_modify(|c| *c += 1).or_insert(0);
        let (t, data) = &topics[&format!("/fopd/session_{}/wrench", r.session)][k];
        assert_eq!(*t, q.t_ns);
        let w: WrenchStamped = decode(data).unwrap();
        assert_eq!(w.wrench.force.x, q.wrench[0].0);
        assert_eq!(w.wrench.torque.x, q.wrench[3].0);
        assert_eq!(w.header.frame_id, format!("fopd/object-{}", r.session));
        for (i, f) in held(r).iter().enumerate() {
            let topic = format!("/fopd/session_{}/contact_{i}/wrench", r.session);
            let c: WrenchStamped = decode(&topics[&topic][k].1).unwrap();
            assert_eq!(
                [c.wrench.force.x, c.wrench.force.y, c.wrench.force.z],
                [f[0], f[1], f[2]]
            );
            assert_eq!(c.wrench.torque.x, f[3]);
        }
        infeasible += usize::from(held(r).is_empty());
    }
    assert_eq!(infeasible, 1, "the pinch's last solve has no forces");
    // The infeasible solve deletes the pinch's two arrows.
    let deletes = topics["/fopd/markers"]
        .iter()
        .map(|(_, d)| decode::<MarkerArray>(d).unwrap())
        .filter(|a| a.markers.iter().all(|m| m.action == 2))
        .count();
    assert_eq!(deletes, 1);
    let tf: TfMessage = decode(&topics["/tf"][1].1).unwrap();
    assert_eq!(tf.transforms[0].header.frame_id, "world");
    assert_eq!(topics["/tf_static"].len(), 2, "one per registration");
}

#[test]
fn exports_hold_the_logged_values() {
    let dir = std::env::temp_dir().join(format!("fop-log-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let log = rich_log(&dir.join("log"));
    let solves = logged_solves(&log);
    // Two registrations, every demo solve and every pinch solve.
    assert_eq!(solves.len(), 2 + DEMO_SOLVES + PINCH_SOLVES);

    let (csv, jsonl, bag) = (
        dir.join("solves.csv"),
        dir.join("solves.jsonl"),
        dir.join("bag.mcap"),
    );
    export("csv", &csv, &log);
    export("jsonl", &jsonl, &log);
    export("ros2", &bag, &log);
    check_csv(&csv, &solves);
    check_jsonl(&jsonl, &solves);
    check_bag(&bag, &solves);

    match std::env::var_os("FOP_CHECK_PYTHON") {
        Some(py) => {
            let script =
                PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scripts/check_export.py");
            let o = std::process::Command::new(py)
                .arg(script)
                .args([&log, &bag, &csv, &jsonl])
                .output()
                .unwrap();
            eprintln!("{}", String::from_utf8_lossy(&o.stdout));
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        }
        None => eprintln!("FOP_CHECK_PYTHON not set: the Python readers are run by .ci/run"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}
