//! Writes the seed corpora of the fuzz targets (`fuzz/corpus/<target>/seed-*`) from real
//! inputs: the problem corpora of `tests/data`, logs written by a real daemon serving a real
//! client, and the raw requests the fopd client sends. The committed corpora are these seeds
//! plus what short fuzz runs found, minimized with `cargo fuzz cmin` (fuzz/README.md).
//!
//! `cargo run --release --example fuzz_seeds` (from the workspace root; it uses the main
//! workspace's build, not the fuzz one).

use std::path::{Path, PathBuf};
use std::time::Duration;

use fop_log::{LogRequest, TOPIC_REQUEST, TOPIC_RESPONSE, read_log};
use fopd::{Client, ClientOptions, Config, Daemon, Request, ServerMode, WaitMode};

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(format!("seed-{name}")), bytes).unwrap();
}

/// The bytes of a request as the client puts it in shared memory.
fn request_bytes(req: &Request) -> Vec<u8> {
    // SAFETY: `Request` is `repr(C)` plain numbers and arrays (layout in fopd::msg).
    unsafe {
        std::slice::from_raw_parts(
            (req as *const Request).cast::<u8>(),
            std::mem::size_of::<Request>(),
        )
    }
    .to_vec()
}

/// A real daemon and client: register the demo grasp, solves with poses, a rejected
/// request, an unregister. Returns the log as it stood after the solves (the chunk still
/// being written: what a SIGKILL leaves) and the finished log.
fn real_logs() -> (Vec<u8>, Vec<u8>) {
    let dir = std::env::temp_dir().join(format!("fop-fuzz-seeds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let service = format!("fop-fuzz-seeds/{}", std::process::id());
    let mut daemon = Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        scene_period_ms: 0,
        ..Config::default()
    })
    .unwrap();
    let stop = daemon.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    daemon.notify_ready(tx);
    let server = std::thread::spawn(move || daemon.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    c.register_with_object(
        &fopd::demo::demo_grasp(),
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )
    .unwrap();
    for k in 0..6 {
        let t = f64::from(k) * 0.01;
        c.solve_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))
            .unwrap();
    }
    let _ = c.solve([f64::NAN, 0.0, -4.9, 0.0, 0.0, 0.0]);
    std::thread::sleep(Duration::from_millis(20));
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let open = std::fs::read(&file).unwrap();
    c.unregister().unwrap();
    drop(c);
    stop.stop();
    server.join().unwrap().unwrap();
    let complete = std::fs::read(&file).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (open, complete)
}

/// The requests and responses of a log as `log_reader` lines (`q`/`r` + JSON), in id order.
fn record_lines(log: &[u8]) -> Vec<Vec<u8>> {
    let p = std::env::temp_dir().join(format!("fop-fuzz-seeds-{}.mcap", std::process::id()));
    std::fs::write(&p, log).unwrap();
    let r = read_log(&p, &[TOPIC_REQUEST, TOPIC_RESPONSE]).unwrap();
    let _ = std::fs::remove_file(&p);
    let mut lines = Vec::new();
    for (q, a) in r.messages[0].iter().zip(&r.messages[1]) {
        let _: LogRequest = serde_json::from_slice(q).unwrap();
        lines.push([b"q".as_slice(), q].concat());
        lines.push([b"r".as_slice(), a].concat());
    }
    lines
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let corpus = root.join("fuzz/corpus");

    // Problem documents: the first lines of every corpus file, and a pretty-printed one.
    for target in ["problem_reader", "c_problem_json"] {
        let dir = corpus.join(target);
        for entry in std::fs::read_dir(root.join("tests/data")).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "jsonl") {
                continue;
            }
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let text = std::fs::read_to_string(&path).unwrap();
            for (i, line) in text.lines().take(4).enumerate() {
                write(&dir, &format!("{stem}-{i}"), line.as_bytes());
            }
        }
        let p = fop_models::format::ProblemFile::from_problem(
            Some("demo".into()),
            &fopd::demo::demo_grasp(),
        );
        write(
            &dir,
            "pretty",
            serde_json::to_string_pretty(&p).unwrap().as_bytes(),
        );
    }

    // Raw requests (first byte: the daemon's contact limit selector).
    let dir = corpus.join("daemon_request");
    let grasp = fopd::demo::demo_grasp();
    let reg = Request::register(&grasp, &fop::Settings::default()).unwrap();
    write(
        &dir,
        "register",
        &[[31u8].as_slice(), &request_bytes(&reg)].concat(),
    );
    let mut soft = fop::Problem {
        contacts: grasp.contacts.clone(),
        ..grasp.clone()
    };
    soft.contacts[0].torsion = Some(0.01);
    soft.contacts[1].max_normal = Some(20.0);
    soft.contacts[2].min_normal = Some(0.5);
    soft.contacts[0].tangent = Some([0.0, 1.0, 0.0]);
    let reg = Request::register(&soft, &fop::Settings::default()).unwrap();
    write(
        &dir,
        "register-soft",
        &[[31u8].as_slice(), &request_bytes(&reg)].concat(),
    );
    write(
        &dir,
        "register-limit-2",
        &[[1u8].as_slice(), &request_bytes(&reg)].concat(),
    );
    let mut solve = Request::register(&grasp, &fop::Settings::default()).unwrap();
    let header = solve.header_only();
    *solve = header;
    solve.kind = fop_log::wire::kind::SOLVE;
    solve.session = 1 << 16;
    solve.flags = fop_log::wire::FLAG_POSE;
    solve.pose = fopd::demo::pose_at(0.1);
    write(
        &dir,
        "solve",
        &[[31u8].as_slice(), &request_bytes(&solve)].concat(),
    );
    solve.kind = fop_log::wire::kind::UNREGISTER;
    write(
        &dir,
        "unregister",
        &[[31u8].as_slice(), &request_bytes(&solve)].concat(),
    );

    // Logs of a real daemon: as a SIGKILL leaves one, and finished; raw (each export) and
    // as records.
    let (open, complete) = real_logs();
    let dir = corpus.join("log_reader");
    for (mode, name) in [(0u8, "csv"), (2, "jsonl"), (4, "ros2")] {
        write(
            &dir,
            &format!("demo-{name}"),
            &[[mode].as_slice(), &complete].concat(),
        );
    }
    write(&dir, "demo-open-chunk", &[[4u8].as_slice(), &open].concat());
    let lines = record_lines(&complete);
    let mut text = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        text.extend_from_slice(l);
        text.push(b'\n');
        if i == 5 {
            text.extend_from_slice(b"S\nC\n");
        }
    }
    write(&dir, "records", &[[1u8].as_slice(), &text].concat());
    let cut = [text.as_slice(), b"K\n"].concat();
    write(&dir, "records-killed", &[[5u8].as_slice(), &cut].concat());

    // The solver: parameter bytes from a fixed generator.
    let dir = corpus.join("solver");
    let mut x = 0x2026_0026_u64;
    for i in 0..24 {
        let bytes: Vec<u8> = (0..160)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect();
        write(&dir, &format!("random-{i:02}"), &bytes);
    }
    println!("seeds written under {}", corpus.display());
}
