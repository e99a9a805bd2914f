//! Issue 19 failure 2, the accept loop itself: the `foxglove` server's loop ended at the
//! first `EMFILE`, and the port stayed closed for the rest of the daemon's life. Here the
//! process really runs out of descriptors while a viewer is waiting to be accepted; once
//! descriptors are free again, that viewer is accepted and served. (A test binary of its
//! own: it exhausts its process's descriptors.)

use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use fopd::live::{LiveOptions, LiveView};
use tungstenite::client::IntoClientRequest;

#[test]
fn the_view_accepts_again_after_emfile() {
    // A small descriptor budget, so exhausting it is quick.
    let lim = libc::rlimit {
        rlim_cur: 256,
        rlim_max: 256,
    };
    // SAFETY: setrlimit on this process with a valid rlimit.
    assert_eq!(unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) }, 0);
    let view = LiveView::start(LiveOptions {
        host: "127.0.0.1".into(),
        port: 0,
        max_viewers: 4,
        token: None,
        handshake_timeout: Duration::from_secs(5),
        idle_timeout: Duration::from_secs(30),
    })
    .unwrap();
    let port = view.port();

    // Use up every descriptor but one, connect with that one, then take the last ones: the
    // view's accept of that connection now fails with EMFILE.
    let mut hog = Vec::new();
    while let Ok(f) = std::fs::File::open("/dev/null") {
        hog.push(f);
    }
    hog.pop();
    let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
    while let Ok(f) = std::fs::File::open("/dev/null") {
        hog.push(f);
    }
    let deadline = Instant::now() + Duration::from_secs(20);
    while view.stats().accept_errors.load(Ordering::Relaxed) == 0 {
        assert!(Instant::now() < deadline, "the view never hit EMFILE");
        std::thread::sleep(Duration::from_millis(10));
    }
    // Descriptors free again: the waiting viewer is accepted and completes its handshake.
    hog.truncate(hog.len().saturating_sub(32));
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut req = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::client(req, stream).expect("accepted after EMFILE");
    let first = ws.read().unwrap();
    assert!(first.to_text().unwrap().contains("serverInfo"), "{first}");
    drop(hog);
    drop(ws);
    assert!(view.stats().accept_errors.load(Ordering::Relaxed) >= 1);
    view.stop();
}
