//! Issue 19 failure 2: a local user could shut the live Foxglove view for good (idle
//! connections until `EMFILE`, after which the accept loop stopped and registrations timed
//! out), read it without authentication, and `--foxglove-host 0.0.0.0` opened it to the
//! network silently. Real daemons (the `fopd` binary, or one in this process), real TCP
//! connections, real WebSocket viewers (tungstenite), real iceoryx2 clients.

mod common;

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use common::{DaemonProcess, TestDaemon, grasp, unique};
use fopd::{Client, ClientOptions, Config, ServerMode, WaitMode};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

type Ws = WebSocket<TcpStream>;

fn client(service: &str) -> Client {
    let mut opts = ClientOptions::new(service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    opts.register_timeout = Duration::from_secs(5);
    opts.connect_timeout = Duration::from_secs(20);
    Client::connect(opts).unwrap()
}

/// Opens a viewer at `url` (`ws://127.0.0.1:PORT/…`), with extra headers; on success waits
/// for the server info and the advertisement and returns the channel ids by topic.
fn viewer(
    port: u16,
    path: &str,
    headers: &[(&'static str, &str)],
) -> Result<(Ws, Vec<(String, u64)>), tungstenite::Error> {
    let mut req = format!("ws://127.0.0.1:{port}{path}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    for (k, v) in headers {
        req.headers_mut().insert(*k, v.parse().unwrap());
    }
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let (mut ws, _) = tungstenite::client(req, stream).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        tungstenite::HandshakeError::Interrupted(_) => panic!("blocking handshake interrupted"),
    })?;
    let mut channels = Vec::new();
    let mut info = false;
    while channels.is_empty() {
        if let Message::Text(t) = ws.read()? {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            match v["op"].as_str() {
                Some("serverInfo") => info = true,
                Some("advertise") => {
                    for c in v["channels"].as_array().unwrap() {
                        channels.push((
                            c["topic"].as_str().unwrap().to_string(),
                            c["id"].as_u64().unwrap(),
                        ));
                    }
                }
                _ => {}
            }
        }
    }
    assert!(info, "the server info comes first");
    Ok((ws, channels))
}

/// Subscribes to `/fopd/response` and waits for one message on it.
fn receives_a_response(ws: &mut Ws, channels: &[(String, u64)], c: &mut Client) {
    let ch = channels
        .iter()
        .find(|(t, _)| t == "/fopd/response")
        .unwrap()
        .1;
    let sub = serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": ch}]});
    ws.send(Message::Text(sub.to_string().into())).unwrap();
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut k = 0;
    while Instant::now() < deadline {
        c.solve([0.01 * f64::from(k % 7), 0.0, -9.81, 0.0, 0.0, 0.0])
            .unwrap();
        k += 1;
        while let Ok(m) = ws.read() {
            if let Message::Binary(b) = m
                && b.len() > 13
                && b[0] == 1
                && u32::from_le_bytes(b[1..5].try_into().unwrap()) == 7
            {
                let v: serde_json::Value = serde_json::from_slice(&b[13..]).unwrap();
                assert_eq!(v["code"], "ok");
                return;
            }
        }
    }
    panic!("the viewer never received a response");
}

/// The port the daemon printed (`fopd: live Foxglove view on ws://HOST:PORT`).
fn live_port(d: &DaemonProcess) -> u16 {
    let lines = d.stderr_lines();
    let line = lines
        .iter()
        .find(|l| l.contains("live Foxglove view on ws://"))
        .expect("the daemon names the live view's address");
    let after = &line[line.find("ws://").unwrap() + 5..];
    let port: String = after[after.find(':').unwrap() + 1..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    port.parse().unwrap()
}

/// The hostile-viewer test of the issue: under a 512-descriptor limit, 1000 idle TCP
/// connections to the viewer port beside a realtime client. Every round trip is answered,
/// new clients register during the flood, and a fresh viewer still connects and receives
/// the live stream afterwards.
#[test]
fn a_thousand_idle_connections_starve_neither_clients_nor_viewers() {
    let (service, dir) = unique("live-flood");
    let mut d = DaemonProcess::spawn_limited(
        &service,
        &dir,
        &[
            "--mode",
            "event",
            "--foxglove-ws",
            "0",
            "--foxglove-handshake-ms",
            "1000",
            "--max-clients",
            "32",
        ],
        Some(512),
    );
    let port = live_port(&d);
    let mut c = client(&service);
    c.register(&grasp(), &fop::Settings::default()).unwrap();

    let addr: SocketAddr = ([127, 0, 0, 1], port).into();
    let mut idle = Vec::new();
    let (mut solves, mut connect_failures) = (0u64, 0u64);
    for k in 0..1000 {
        match TcpStream::connect_timeout(&addr, Duration::from_secs(5)) {
            Ok(s) => idle.push(s),
            Err(_) => connect_failures += 1,
        }
        // The realtime client between the connections: every round trip answered.
        if k % 10 == 0 {
            let w = [0.001 * f64::from(k), 0.0, -9.81, 0.0, 0.0, 0.0];
            let r = c.solve(w).expect("a round trip during the flood");
            assert_eq!(r.status(), Some(fop::Status::Optimal));
            solves += 1;
        }
    }
    // New clients can still register while the 1000 connections are held.
    let mut fresh: Vec<Client> = (0..8).map(|_| client(&service)).collect();
    for f in &mut fresh {
        f.register(&grasp(), &fop::Settings::default())
            .expect("a registration during the flood");
    }
    for _ in 0..200 {
        c.solve([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]).unwrap();
        solves += 1;
    }
    eprintln!(
        "{} idle connections held ({connect_failures} connects failed), {solves} round trips answered",
        idle.len()
    );

    // A fresh viewer connects and gets the live stream, with the idle connections still open:
    // once the last of them has used up its handshake time (1 s) and freed its place.
    let deadline = Instant::now() + Duration::from_secs(30);
    let (mut ws, channels) = loop {
        match viewer(port, "/", &[]) {
            Ok(v) => break v,
            Err(e) => {
                assert!(Instant::now() < deadline, "no fresh viewer got in: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    receives_a_response(&mut ws, &channels, &mut c);
    drop(ws);
    drop(idle);
    drop(fresh);
    drop(c);
    let (status, out) = d.signal_and_wait(libc::SIGTERM);
    assert!(status.success(), "{status:?}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let live = &summary["live"];
    eprintln!("live view: {live}");
    assert!(live["viewers"].as_u64().unwrap() >= 1, "{live}");
    // The flood was held off by the limits, not absorbed.
    let turned_away = live["refused"].as_u64().unwrap() + live["rejected"].as_u64().unwrap();
    assert!(turned_away >= 900, "{live}");
    assert_eq!(summary["log"]["dropped"], 0, "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn live_daemon(name: &str, tweak: impl FnOnce(&mut Config)) -> (TestDaemon, u16) {
    let (service, dir) = unique(name);
    let mut cfg = Config {
        service,
        mode: ServerMode::Event,
        log_dir: Some(dir),
        flush_ms: 20,
        foxglove_ws: Some(0),
        ..Config::default()
    };
    tweak(&mut cfg);
    let mut d = fopd::Daemon::new(cfg.clone()).unwrap();
    let port = d.live_port();
    let stop = d.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    d.notify_ready(tx);
    let thread = std::thread::spawn(move || d.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
    let port = u16::try_from(port.load(Ordering::Acquire)).unwrap();
    (
        TestDaemon {
            stop,
            thread: Some(thread),
            service: cfg.service.clone(),
            dir: cfg.log_dir.clone().unwrap(),
        },
        port,
    )
}

fn status_of(e: tungstenite::Error) -> u16 {
    match e {
        tungstenite::Error::Http(r) => r.status().as_u16(),
        other => panic!("expected an HTTP refusal, got {other}"),
    }
}

/// With a token file, a viewer without the token, or with a wrong one, gets 401; the token
/// in the URL or in an `Authorization: Bearer` header lets it in.
#[test]
fn the_view_asks_for_its_token() {
    use std::os::unix::fs::PermissionsExt;
    let token = "k3y-0f-the-l1ve-v1ew_2026";
    let file = std::env::temp_dir().join(format!("fopd-live-token-{}", std::process::id()));
    std::fs::write(&file, format!("{token}\n")).unwrap();
    std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
    let f = file.clone();
    let (d, port) = live_daemon("live-token", move |c| c.foxglove_token_file = Some(f));
    assert_eq!(status_of(viewer(port, "/", &[]).err().unwrap()), 401);
    assert_eq!(
        status_of(
            viewer(port, "/?token=k3y-0f-the-l1ve-v1ew_2025", &[])
                .err()
                .unwrap()
        ),
        401
    );
    assert_eq!(
        status_of(
            viewer(port, "/", &[("Authorization", "Bearer not-it-at-all-0000")])
                .err()
                .unwrap()
        ),
        401
    );
    let mut c = client(&d.service);
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    let (mut ws, ch) = viewer(port, &format!("/?token={token}"), &[]).unwrap();
    receives_a_response(&mut ws, &ch, &mut c);
    let bearer = format!("Bearer {token}");
    let (mut ws2, ch2) = viewer(port, "/", &[("Authorization", bearer.as_str())]).unwrap();
    receives_a_response(&mut ws2, &ch2, &mut c);
    drop((ws, ws2, c));
    let summary = d.finish();
    assert_eq!(summary.live.unwrap().rejected, 3);
    let _ = std::fs::remove_file(&file);
}

/// At most `foxglove_max_viewers` viewers; one more gets 503; a viewer that stops answering
/// pings is dropped after the idle timeout and its slot serves the next viewer. A connection
/// that never completes its handshake is closed after the handshake timeout.
#[test]
fn viewers_are_capped_and_idle_or_stalled_ones_are_dropped() {
    let (d, port) = live_daemon("live-cap", |c| {
        c.foxglove_max_viewers = 2;
        c.foxglove_idle_ms = 1000;
        c.foxglove_handshake_ms = 300;
    });
    let (a, _) = viewer(port, "/", &[]).unwrap();
    let (b, _) = viewer(port, "/", &[]).unwrap();
    assert_eq!(status_of(viewer(port, "/", &[]).err().unwrap()), 503);
    // `a` and `b` never read again, so they never answer a ping: both are dropped, and
    // a new viewer gets in.
    let deadline = Instant::now() + Duration::from_secs(30);
    let (mut c, _) = loop {
        match viewer(port, "/", &[]) {
            Ok(v) => break v,
            Err(e) => {
                assert_eq!(status_of(e), 503);
                assert!(
                    Instant::now() < deadline,
                    "the idle viewers were never dropped"
                );
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    };
    // A stalled handshake: half a request, then nothing. The daemon closes the connection.
    let mut raw = TcpStream::connect(("127.0.0.1", port)).unwrap();
    raw.write_all(b"GET / HTTP/1.1\r\nHost: x\r\n").unwrap();
    raw.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut buf = [0u8; 64];
    assert_eq!(
        raw.read(&mut buf).unwrap(),
        0,
        "the daemon closed the stalled handshake"
    );
    // The live viewer answered pings all along (tungstenite answers them while reading).
    c.get_ref()
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let until = Instant::now() + Duration::from_millis(2500);
    while Instant::now() < until {
        match c.read() {
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("a live viewer was dropped: {e}"),
        }
    }
    drop((a, b, c));
    let live = d.finish().live.unwrap();
    assert_eq!(live.idle_drops, 2, "{live:?}");
    assert!(
        live.rejected >= 2,
        "the 503s and the stalled handshake: {live:?}"
    );
}

/// `--foxglove-host 0.0.0.0` opened the stream to the network without a word.
#[test]
fn binding_beyond_loopback_warns_loudly() {
    let (service, dir) = unique("live-exposed");
    let d = DaemonProcess::spawn(
        &service,
        &dir,
        &[
            "--mode",
            "event",
            "--foxglove-ws",
            "0",
            "--foxglove-host",
            "0.0.0.0",
        ],
    );
    let lines = d.stderr_lines();
    let warning = lines
        .iter()
        .find(|l| l.contains("WARNING"))
        .unwrap_or_else(|| panic!("no warning in {lines:?}"));
    assert!(
        warning.contains("0.0.0.0") && warning.contains("beyond loopback"),
        "{warning}"
    );
    assert!(warning.contains("NO access token"), "{warning}");
    drop(d);
    let (service, dir2) = unique("live-loopback");
    let d = DaemonProcess::spawn(&service, &dir2, &["--mode", "event", "--foxglove-ws", "0"]);
    assert!(!d.stderr_lines().iter().any(|l| l.contains("WARNING")));
    drop(d);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}
