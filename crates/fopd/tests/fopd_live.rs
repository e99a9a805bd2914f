//! The live Foxglove view (`--foxglove-ws`): a real WebSocket client (tungstenite, speaking
//! the Foxglove WebSocket protocol) subscribes to the daemon's topics and receives the scene
//! of a real iceoryx2 client's grasp; a second viewer subscribes to everything and then never
//! reads, and solves go on at full speed with every record in the MCAP log.

mod common;

use std::collections::HashMap;
use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use common::unique;
use fopd::{Client, ClientOptions, Config, Daemon, ServerMode, WaitMode};
use foxglove::Decode;
use foxglove::messages::{FrameTransform, SceneUpdate};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

type Ws = WebSocket<TcpStream>;

/// Opens a Foxglove WebSocket connection and returns it with the advertised channels
/// (topic → channel id). A `tiny_buffer` connection has a 4 KiB receive buffer, so a viewer
/// that stops reading is stuck after a few messages.
fn connect(port: u16, tiny_buffer: bool) -> (Ws, HashMap<String, u64>) {
    let mut req = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    if tiny_buffer {
        use std::os::fd::AsRawFd;
        let size: libc::c_int = 4096;
        // SAFETY: setsockopt on a socket we own, with a pointer to a live c_int.
        let r = unsafe {
            libc::setsockopt(
                stream.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RCVBUF,
                (&size as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        assert_eq!(r, 0);
    }
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let (mut ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some("foxglove.sdk.v1")
    );
    let mut channels = HashMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while channels.len() < 4 && Instant::now() < deadline {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().unwrap() {
                    channels.insert(
                        c["topic"].as_str().unwrap().to_string(),
                        c["id"].as_u64().unwrap(),
                    );
                }
            }
        }
    }
    (ws, channels)
}

fn subscribe(ws: &mut Ws, subs: &[(u32, u64)]) {
    let subscriptions: Vec<serde_json::Value> = subs
        .iter()
        .map(|(id, ch)| serde_json::json!({"id": id, "channelId": ch}))
        .collect();
    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(msg.to_string().into())).unwrap();
}

/// The next message data (opcode 1) of subscription `sub`: (log time, payload).
fn next_message(ws: &mut Ws, sub: u32, deadline: Instant) -> Option<(u64, Vec<u8>)> {
    while Instant::now() < deadline {
        if let Message::Binary(b) = ws.read().ok()?
            && b.len() >= 13
            && b[0] == 1
            && u32::from_le_bytes(b[1..5].try_into().unwrap()) == sub
        {
            let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
            return Some((t, b[13..].to_vec()));
        }
    }
    None
}

#[test]
fn a_viewer_gets_the_scene_and_a_stuck_viewer_slows_nothing() {
    let (service, dir) = unique("live");
    let mut d = Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        flush_ms: 50,
        scene_period_ms: 0,
        foxglove_ws: Some(0),
        ..Config::default()
    })
    .unwrap();
    let stop = d.stop_handle();
    let live_port = d.live_port();
    let (tx, rx) = std::sync::mpsc::channel();
    d.notify_ready(tx);
    let server = std::thread::spawn(move || d.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
    let port = u16::try_from(live_port.load(Ordering::Acquire)).unwrap();
    assert_ne!(port, 0);

    // The stuck viewer: subscribes to every topic, then never reads again.
    let (mut stuck, channels) = connect(port, true);
    for topic in ["/fopd/request", "/fopd/response", "/fopd/tf", "/fopd/scene"] {
        assert!(
            channels.contains_key(topic),
            "{topic} not advertised: {channels:?}"
        );
    }
    let all: Vec<(u32, u64)> = channels
        .values()
        .enumerate()
        .map(|(i, c)| (i as u32 + 1, *c))
        .collect();
    subscribe(&mut stuck, &all);

    // The live viewer: the scene and the transforms.
    let (mut viewer, ch) = connect(port, false);
    subscribe(&mut viewer, &[(1, ch["/fopd/scene"]), (2, ch["/fopd/tf"])]);
    std::thread::sleep(Duration::from_millis(200)); // let the subscriptions arrive

    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    let grasp = fopd::demo::demo_grasp();
    c.register_with_object(
        &grasp,
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )
    .unwrap();
    let session = c.session();

    let (t_scene, scene) = next_message(&mut viewer, 1, Instant::now() + Duration::from_secs(10))
        .expect("the viewer receives a scene");
    let s = SceneUpdate::decode(&scene[..]).unwrap();
    let e = &s.entities[0];
    assert_eq!(e.frame_id, format!("fopd/object-{session}"));
    assert_eq!(e.arrows.len(), grasp.contacts.len());
    assert_eq!(e.spheres.len(), grasp.contacts.len());

    // Solves beside the stuck viewer: each answered, the log complete.
    let solves = 10_000;
    let start = Instant::now();
    let mut worst = Duration::ZERO;
    for k in 0..solves {
        let t = k as f64 * 1e-3;
        let t0 = Instant::now();
        let r = c
            .solve_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))
            .unwrap();
        assert_eq!(r.status(), Some(fop::Status::Optimal));
        worst = worst.max(t0.elapsed());
    }
    let elapsed = start.elapsed();
    eprintln!("{solves} solves beside a stuck viewer in {elapsed:?}, slowest round trip {worst:?}");

    // The live viewer still gets scenes and transforms, later ones, with poses.
    let mut moved = false;
    let deadline = Instant::now() + Duration::from_secs(10);
    while let Some((t, data)) = next_message(&mut viewer, 2, deadline) {
        let tf = FrameTransform::decode(&data[..]).unwrap();
        assert_eq!(tf.parent_frame_id, "world");
        if t > t_scene && tf.translation.unwrap().x != 0.0 {
            moved = true;
            break;
        }
    }
    assert!(moved, "no later transform with a pose reached the viewer");

    c.unregister().unwrap();
    stop.stop();
    let summary = server.join().unwrap().unwrap();
    let log = summary.log.unwrap();
    assert_eq!(log.dropped, 0, "the MCAP log lost records: {log:?}");
    // register + solves + unregister, every one in the file.
    assert_eq!(log.records, solves as u64 + 2);
    let live = summary.live.unwrap();
    assert_eq!(live.port, port);
    eprintln!(
        "live view dropped {} messages (the stuck viewer's share is dropped by the server)",
        live.dropped
    );
    drop(stuck);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn live_view_needs_logging_and_binds_loopback_by_default() {
    assert_eq!(Config::default().foxglove_host, "127.0.0.1");
    let e = Daemon::new(Config {
        log_dir: None,
        foxglove_ws: Some(0),
        ..Config::default()
    })
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("foxglove_ws"), "{e}");
}
