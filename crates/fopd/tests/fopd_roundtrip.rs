//! Real iceoryx2 round trips against an in-process daemon, and the MCAP log read back.

mod common;

use common::{TestDaemon, balance_residual, grasp, mcap_files};
use fop_log::{LogRequest, LogResponse, TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, read_topic};
use fopd::{Client, ClientOptions, Code, ServerMode, WaitMode};

fn wrench_at(k: usize) -> [f64; 6] {
    let s = k as f64 * 0.01;
    [
        0.5 * s.sin(),
        0.3 * s.cos(),
        -9.81,
        0.02 * s.sin(),
        0.0,
        0.01 * s.cos(),
    ]
}

fn round_trip(mode: ServerMode, wait: WaitMode, name: &str) {
    let d = TestDaemon::start(name, mode);
    let mut opts = ClientOptions::new(&d.service);
    opts.wait = wait;
    opts.timeout = std::time::Duration::from_secs(2);
    let mut client = Client::connect(opts).unwrap();
    let problem = grasp();
    let settings = fop::Settings::default();
    let reg = client.register(&problem, &settings).unwrap();
    assert_eq!(reg.code(), Some(Code::Ok));
    assert_eq!(reg.server_mode, mode.code());

    // The same sequence solved in-process must give the same certified answers.
    let mut local = fop::Solver::new(&problem, settings).unwrap();
    local.solve();
    let n = 200;
    for k in 0..n {
        let w = wrench_at(k);
        local.set_wrench(w).unwrap();
        let expect = local.solve().clone();
        let r = client.solve(w).unwrap();
        assert_eq!(r.status(), Some(expect.status), "request {k}");
        assert_eq!(r.status(), Some(fop::Status::Optimal));
        assert!((r.value - expect.value).abs() <= 1e-9 * expect.value.abs().max(1.0));
        assert!(r.lower_bound <= r.value);
        assert!(r.value - r.lower_bound <= 1e-3 * r.value + 1e-9);
        assert_eq!(r.force_slice().len(), 3);
        assert!(balance_residual(&problem, r.force_slice(), w) < 1e-6);
        assert!(
            (r.f_max - r.value).abs() <= 1e-6 * r.value.max(1.0),
            "max_force objective"
        );
        assert_eq!(r.newton_steps, expect.steps.total());
    }

    // Non-blocking pair.
    client.send(wrench_at(7)).unwrap();
    assert!(
        client.send(wrench_at(8)).is_err(),
        "second send while pending"
    );
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(2);
    let value = loop {
        if let Some(r) = client.poll().unwrap() {
            break r.value;
        }
        assert!(std::time::Instant::now() < deadline, "poll never completed");
    };
    let mut fresh = fop::Solver::new(&problem, settings).unwrap();
    fresh.set_wrench(wrench_at(7)).unwrap();
    let cold = fresh.solve_cold().value;
    assert!((value - cold).abs() <= 2e-3 * cold);

    client.unregister().unwrap();
    drop(client);
    let summary = d.finish();
    // register, n solves, the non-blocking solve, unregister
    assert_eq!(summary.requests, n as u64 + 3);
    let log = summary.log.unwrap();
    assert_eq!(log.dropped, 0);
    assert_eq!(log.records, n as u64 + 3);

    // Read the MCAP file back.
    let files = mcap_files(log.files[0].parent().unwrap());
    assert_eq!(files, log.files);
    let (reqs, complete) = read_topic(&files[0], TOPIC_REQUEST).unwrap();
    assert!(complete);
    let (resps, _) = read_topic(&files[0], TOPIC_RESPONSE).unwrap();
    let (scenes, _) = read_topic(&files[0], TOPIC_SCENE).unwrap();
    assert_eq!(reqs.len(), n + 3);
    assert_eq!(resps.len(), n + 3);
    assert!(!scenes.is_empty());
    let reqs: Vec<LogRequest> = reqs
        .iter()
        .map(|b| serde_json::from_slice(b).unwrap())
        .collect();
    let resps: Vec<LogResponse> = resps
        .iter()
        .map(|b| serde_json::from_slice(b).unwrap())
        .collect();
    assert_eq!(reqs[0].kind, "register");
    let g = reqs[0].grasp.as_ref().unwrap();
    assert_eq!(g.contacts.len(), 3);
    assert_eq!(g.contacts[1].to_contact(), problem.contacts[1]);
    assert_eq!(reqs[n + 2].kind, "unregister");
    for (q, r) in reqs[..n + 2].iter().zip(&resps) {
        assert_eq!(q.id, r.id);
        assert_eq!(r.code, "ok");
        assert_eq!(r.status, "optimal");
        assert_eq!(r.forces.len(), 3);
    }
    for (k, q) in reqs[1..=n].iter().enumerate() {
        assert_eq!(q.kind, "solve");
        assert_eq!(q.wrench.map(|x| x.0), wrench_at(k));
    }
    use foxglove::Decode;
    let scene = foxglove::messages::SceneUpdate::decode(&scenes[0][..]).unwrap();
    assert_eq!(scene.entities[0].arrows.len(), 3);
    let _ = std::fs::remove_dir_all(d_dir(&log.files[0]));
}

fn d_dir(p: &std::path::Path) -> std::path::PathBuf {
    p.parent().unwrap().to_path_buf()
}

#[test]
fn busy_server_spin_client() {
    round_trip(ServerMode::Busy, WaitMode::Spin, "busy");
}

#[test]
fn event_server_event_client() {
    round_trip(ServerMode::Event, WaitMode::Event, "event");
}
