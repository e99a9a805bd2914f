//! Issue 19 failure 6: `fop replay` disagreed with the daemon on rejected requests. A real
//! daemon (in this process, its MCAP writer on a real file) serves a real iceoryx2 client
//! that sends hostile requests: several bad fields at once (so the order of the checks
//! matters), unknown contact models, unknown flag bits, `warm_start` 12345, request flags
//! 0xFFFFFFFF, tolerances the library rejects, NaN inputs, garbage poses, unknown kinds.
//! The replay must reject each one again with the daemon's code, field and contact: zero
//! mismatches, every request compared.

use std::time::Duration;

use fop_log::replay::{ReplayOptions, replay_files};
use fopd::msg::{self, ContactMsg, Request};
use fopd::{Client, ClientError, ClientOptions, Config, Daemon, ServerMode, WaitMode};

fn grasp() -> fop::Problem {
    fop::Problem {
        contacts: vec![
            fop::Contact::point([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([0.0, 0.05, 0.0], [0.0, -1.0, 0.0], 0.5),
        ],
        wrench: [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
        objective: fop::Objective::MaxForce,
    }
}

/// A small deterministic generator, so the hostile mix is the same every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn chance(&mut self, percent: u64) -> bool {
        self.next() % 100 < percent
    }
}

/// A register request with a random subset of bad fields.
fn hostile(rng: &mut Rng) -> Box<Request> {
    let mut r = Request::register(&grasp(), &fop::Settings::default()).unwrap();
    if rng.chance(30) {
        r.flags = if rng.chance(50) { 0xFFFF_FFFF } else { 0x10 };
    }
    if rng.chance(30) {
        r.objective = 4 + (rng.next() % 100) as u32;
    }
    if rng.chance(30) {
        let i = (rng.next() % 3) as usize;
        r.contacts[i] = ContactMsg {
            model: 7,
            ..r.contacts[i]
        };
    }
    if rng.chance(20) {
        let i = (rng.next() % 3) as usize;
        r.contacts[i] = ContactMsg {
            flags: 0x8 | r.contacts[i].flags,
            ..r.contacts[i]
        };
    }
    if rng.chance(25) {
        r.warm_start = 12345;
    }
    if rng.chance(20) {
        r.max_newton_steps = 1 << 20;
    }
    if rng.chance(20) {
        r.rel_tol = [0.9, 1.0, 1e-12, 1e308, f64::NAN][(rng.next() % 5) as usize];
    }
    if rng.chance(20) {
        r.abs_tol = [1e308, -1.0, f64::INFINITY, 2e-3][(rng.next() % 4) as usize];
    }
    if rng.chance(20) {
        let i = (rng.next() % 3) as usize;
        r.contacts[i].mu = f64::NAN;
    }
    if rng.chance(15) {
        r.object_size = [0.1, -1.0, f64::NAN];
    }
    if rng.chance(15) {
        r.flags |= msg::FLAG_POSE;
        r.pose = [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0];
    }
    if rng.chance(10) {
        r.kind = 7 + (rng.next() % 1000) as u32;
    }
    r
}

#[test]
fn a_log_of_hostile_requests_replays_with_no_mismatch() {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let service = format!("fop-log-test/hostile-{}-{nonce}", std::process::id());
    let dir = std::env::temp_dir().join(format!("fop-log-hostile-{}-{nonce}", std::process::id()));
    let mut d = Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        flush_ms: 20,
        ..Config::default()
    })
    .unwrap();
    let stop = d.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    d.notify_ready(tx);
    let server = std::thread::spawn(move || d.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();

    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    opts.register_timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    let mut rng = Rng(0x5eed_1919);
    let (mut rejected, mut accepted) = (0, 0);
    let n = 300;
    for _ in 0..n {
        match c.register_raw(hostile(&mut rng)) {
            Err(ClientError::Rejected { .. }) => rejected += 1,
            Ok(_) => {
                accepted += 1;
                // A valid register: a solve with a garbage pose, and a good one.
                assert!(matches!(
                    c.solve_at([0.0, 0.0, -9.81, 0.0, 0.0, 0.0], [0.0; 7]),
                    Err(ClientError::Rejected { .. })
                ));
                c.solve([0.1, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
            }
            Err(e) => panic!("the daemon did not answer: {e}"),
        }
    }
    drop(c);
    stop.stop();
    let log = server.join().unwrap().unwrap().log.unwrap();
    assert_eq!(log.dropped, 0);
    assert!(
        rejected > 200 && accepted > 10,
        "{rejected} rejected, {accepted} accepted"
    );

    let report = replay_files(&log.files, &ReplayOptions::default()).unwrap();
    assert_eq!(
        report.mismatches, 0,
        "the replay disagrees with the daemon: {:#?}",
        report.mismatch_list
    );
    // Every request is compared, rejections included (the unregister of the client's drop,
    // if it was logged, is the only protocol-only request).
    assert_eq!(report.compared, (n + 2 * accepted) as u64);
    assert!(report.requests - report.compared <= 1, "{report:?}");
    assert_eq!(report.unreplayable, 0);
    let _ = std::fs::remove_dir_all(&dir);
}
