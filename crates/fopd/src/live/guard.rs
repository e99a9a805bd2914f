//! The listener in front of the viewers: it accepts whatever the system allows, survives
//! `EMFILE`, limits how many connections it holds, and gives each connection a bounded time
//! to become a viewer.
//!
//! A connection is accepted, then closed at once if [`MAX_PENDING`](super::MAX_PENDING)
//! connections are already in their handshake; otherwise a thread of its own reads the
//! WebSocket handshake (at most 64 KiB, within the handshake timeout), checks the token and
//! the subprotocol, reserves a viewer slot and becomes that viewer ([`super::viewer`]). The
//! answers to a bad handshake are HTTP 400 (no Foxglove subprotocol), 401 (missing or wrong
//! token) and 503 (every viewer slot taken).

use std::io;
use std::net::{TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tungstenite::handshake::HandshakeError;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::{HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;

use super::{MAX_PENDING, Shared, protocol, viewer};

/// How long the accept loop waits for a connection before it looks at the stop flag.
const POLL_MS: i32 = 100;
/// The first and the longest pause after an accept error.
const BACKOFF_MIN: Duration = Duration::from_millis(10);
const BACKOFF_MAX: Duration = Duration::from_secs(1);

/// Accepts connections until the view stops (see the module docs).
pub fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    let mut backoff: Option<Duration> = None;
    while !shared.stop.load(Ordering::Acquire) {
        if !readable(&listener, POLL_MS) {
            continue;
        }
        match listener.accept() {
            Ok((stream, _)) => {
                if backoff.take().is_some() {
                    eprintln!("fopd: live view: accepting viewer connections again");
                }
                admit(stream, &shared);
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) if is_transient(&e) => {
                shared.stats.accept_errors.fetch_add(1, Ordering::Relaxed);
                let pause = match backoff {
                    None => {
                        eprintln!(
                            "fopd: live view: cannot accept a viewer connection: {e}; retrying with backoff (the daemon keeps serving)"
                        );
                        BACKOFF_MIN
                    }
                    Some(b) => (b * 2).min(BACKOFF_MAX),
                };
                backoff = Some(pause);
                std::thread::sleep(pause);
            }
            // A connection that died before it was accepted, and the like.
            Err(_) => {}
        }
    }
}

/// Out of descriptors or memory: it passes once something is closed.
fn is_transient(e: &io::Error) -> bool {
    matches!(
        e.raw_os_error(),
        Some(libc::EMFILE | libc::ENFILE | libc::ENOBUFS | libc::ENOMEM)
    )
}

/// Waits up to `ms` for a connection to accept.
fn readable(listener: &TcpListener, ms: i32) -> bool {
    let mut p = libc::pollfd {
        fd: listener.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one pollfd for a descriptor the listener owns, for the duration of the call.
    let r = unsafe { libc::poll(&mut p, 1, ms) };
    r > 0
}

/// Counts a connection in its handshake while alive.
struct Pending(Arc<Shared>);

impl Drop for Pending {
    fn drop(&mut self) {
        self.0.pending.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A reserved viewer slot, freed when dropped.
pub struct ViewerSlot(Arc<Shared>);

impl Drop for ViewerSlot {
    fn drop(&mut self) {
        self.0.connected.fetch_sub(1, Ordering::AcqRel);
    }
}

/// Reserves a viewer slot if one is free.
fn reserve(shared: &Arc<Shared>) -> Option<ViewerSlot> {
    let max = shared.opts.max_viewers;
    shared
        .connected
        .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
            (n < max).then_some(n + 1)
        })
        .ok()
        .map(|_| ViewerSlot(shared.clone()))
}

/// Takes an accepted connection into its handshake, or closes it if too many are pending.
fn admit(stream: TcpStream, shared: &Arc<Shared>) {
    let admitted = shared
        .pending
        .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
            (n < MAX_PENDING).then_some(n + 1)
        })
        .is_ok();
    if !admitted {
        shared.stats.refused.fetch_add(1, Ordering::Relaxed);
        return;
    }
    let pending = Pending(shared.clone());
    let s = shared.clone();
    let spawned = std::thread::Builder::new()
        .name("fopd-live-viewer".into())
        .stack_size(256 * 1024)
        .spawn(move || handshake(stream, s, pending));
    if spawned.is_err() {
        shared.stats.refused.fetch_add(1, Ordering::Relaxed);
    }
}

/// The token a request presents: `?token=…` in its URL, or `Authorization: Bearer …`.
fn presented_token(req: &Request) -> Option<String> {
    let from_query = req.uri().query().and_then(|q| {
        q.split('&')
            .find_map(|kv| kv.strip_prefix("token=").map(str::to_string))
    });
    from_query.or_else(|| {
        req.headers()
            .get("authorization")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(|t| t.trim().to_string())
    })
}

/// Compares without an early exit on the first different byte.
fn same_token(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn refuse(status: StatusCode, text: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(format!("fopd live view: {text}\n")));
    *r.status_mut() = status;
    r
}

/// The WebSocket settings of a viewer: viewers send a few small JSON messages, so what they
/// may send is small; what is queued for them is bounded too.
fn ws_config() -> WebSocketConfig {
    WebSocketConfig::default()
        .read_buffer_size(4096)
        .write_buffer_size(64 * 1024)
        .max_write_buffer_size(4 << 20)
        .max_message_size(Some(64 * 1024))
        .max_frame_size(Some(64 * 1024))
}

/// Runs one connection's handshake and, if it succeeds, the viewer.
fn handshake(stream: TcpStream, shared: Arc<Shared>, pending: Pending) {
    let deadline = Instant::now() + shared.opts.handshake_timeout;
    if stream.set_nonblocking(false).is_err()
        || stream
            .set_read_timeout(Some(Duration::from_millis(50)))
            .is_err()
        || stream
            .set_write_timeout(Some(shared.opts.handshake_timeout))
            .is_err()
    {
        return;
    }
    let slot: std::cell::RefCell<Option<ViewerSlot>> = std::cell::RefCell::new(None);
    let callback = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok());
        let Some(sub) = protocol::choose_subprotocol(offered) else {
            return Err(refuse(
                StatusCode::BAD_REQUEST,
                "no supported subprotocol (offer foxglove.sdk.v1 or foxglove.websocket.v1)",
            ));
        };
        if let Some(token) = &shared.opts.token
            && !presented_token(req).is_some_and(|t| same_token(&t, token))
        {
            return Err(refuse(
                StatusCode::UNAUTHORIZED,
                "missing or wrong access token (connect to ws://HOST:PORT/?token=TOKEN)",
            ));
        }
        let Some(s) = reserve(&shared) else {
            return Err(refuse(
                StatusCode::SERVICE_UNAVAILABLE,
                &format!(
                    "every viewer slot is taken (foxglove_max_viewers = {})",
                    shared.opts.max_viewers
                ),
            ));
        };
        *slot.borrow_mut() = Some(s);
        resp.headers_mut()
            .insert("Sec-WebSocket-Protocol", HeaderValue::from_static(sub));
        Ok(resp)
    };
    let mut attempt = tungstenite::accept_hdr_with_config(stream, callback, Some(ws_config()));
    let ws = loop {
        match attempt {
            Ok(ws) => break ws,
            Err(HandshakeError::Interrupted(mid))
                if Instant::now() < deadline && !shared.stop.load(Ordering::Acquire) =>
            {
                attempt = mid.handshake();
            }
            Err(_) => {
                shared.stats.rejected.fetch_add(1, Ordering::Relaxed);
                return;
            }
        }
    };
    let Some(slot) = slot.into_inner() else {
        return;
    };
    drop(pending);
    shared.stats.viewers.fetch_add(1, Ordering::Relaxed);
    viewer::run(ws, &shared, slot);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_exactly() {
        assert!(same_token("abc", "abc"));
        assert!(!same_token("abc", "abd"));
        assert!(!same_token("abc", "abcd"));
        assert!(!same_token("", "a"));
    }

    #[test]
    fn a_token_comes_from_the_query_or_the_header() {
        let req = Request::builder()
            .uri("/?x=1&token=s3cret")
            .body(())
            .unwrap();
        assert_eq!(presented_token(&req).as_deref(), Some("s3cret"));
        let req = Request::builder()
            .uri("/")
            .header("Authorization", "Bearer s3cret")
            .body(())
            .unwrap();
        assert_eq!(presented_token(&req).as_deref(), Some("s3cret"));
        let req = Request::builder().uri("/").body(()).unwrap();
        assert_eq!(presented_token(&req), None);
    }
}
