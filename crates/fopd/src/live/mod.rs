//! The live Foxglove view: `fopd run --foxglove-ws PORT` serves the log's topics over the
//! Foxglove WebSocket protocol, so Foxglove (Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:PORT`) shows a running daemon.
//!
//! ## Off the realtime path
//! - The server thread never sees it: the MCAP writer thread ([`crate::log::writer`]), which
//!   already encodes every record, hands the encoded messages on.
//! - The writer never waits for it: it offers each message to a bounded queue
//!   ([`LiveFeed::offer`], `try_send`) and a full queue drops the message (counted). A thread
//!   of its own (`fopd-live`) passes each message on to every viewer's bounded queue, again
//!   dropping when full. A slow or stuck viewer therefore loses messages; solves and the MCAP
//!   log lose nothing.
//!
//! ## Safe to expose to a hostile local user
//! The view is the project's own small server ([`guard`], [`viewer`], [`protocol`]) rather
//! than the `foxglove` crate's WebSocket server: that server binds its own listener and
//! cannot be handed connections, so a guard in front of it would have left its internal port
//! open to every local user (no token, no limits), and its accept loop stops for good at the
//! first `EMFILE`. Here:
//! - the accept loop survives `EMFILE` and other transient errors, with a message and a
//!   backoff (10 ms doubling to 1 s), and accepts again as soon as descriptors are free;
//! - at most [`LiveOptions::max_viewers`] viewers are connected and at most
//!   [`MAX_PENDING`] connections are in their handshake; further connections are closed at
//!   once, so a flood of idle connections holds a bounded number of descriptors and never
//!   starves the iceoryx2 side of the daemon;
//! - a handshake must complete within [`LiveOptions::handshake_timeout`] and a viewer that
//!   answers no ping for [`LiveOptions::idle_timeout`] is dropped;
//! - with [`LiveOptions::token`] set, a viewer must present it (`ws://HOST:PORT/?token=…`, or
//!   `Authorization: Bearer …`), or gets 401;
//! - it binds to loopback unless `foxglove_host` says otherwise, and the daemon warns on
//!   stderr when it does not (see the README's security section).
//!
//! The topics are those of the log (`/fopd/request`, `/fopd/response`, `/fopd/tf`,
//! `/fopd/scene`) with the same schemas and encodings, so a layout made for a log file works
//! live.

pub mod guard;
pub mod protocol;
pub mod viewer;

use std::net::{IpAddr, TcpListener, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

pub use fop_log::file::Topic as LiveTopic;

/// Messages the writer may have queued for the live thread before it drops new ones.
pub const LIVE_QUEUE: usize = 4096;
/// Messages queued for one viewer before it drops new ones.
pub const VIEWER_QUEUE: usize = 1024;
/// Connections allowed in their handshake at once; more are closed at once.
pub const MAX_PENDING: usize = 8;

/// How the live view is served.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveOptions {
    /// Address to bind.
    pub host: String,
    /// Port (0 picks a free one).
    pub port: u16,
    /// Viewers connected at most; one more gets HTTP 503.
    pub max_viewers: usize,
    /// The access token viewers must present; `None`: anyone who can connect may view.
    pub token: Option<String>,
    /// Time a connection has to complete its WebSocket handshake.
    pub handshake_timeout: Duration,
    /// A viewer that answers no ping (and sends nothing) for this long is dropped.
    pub idle_timeout: Duration,
}

/// One encoded message for the viewers.
pub struct LiveMsg {
    /// Its topic.
    pub topic: LiveTopic,
    /// Log time.
    pub t_ns: u64,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// A live-view failure.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The listener could not start (the port is taken, the host is not local…).
    #[error("foxglove websocket server on {host}:{port}: {message}")]
    Start {
        /// Host.
        host: String,
        /// Port.
        port: u16,
        /// Why.
        message: String,
    },
}

/// The writer's side of the live view: a bounded queue that never blocks.
#[derive(Clone)]
pub struct LiveFeed {
    tx: SyncSender<Arc<LiveMsg>>,
    dropped: Arc<AtomicU64>,
}

impl LiveFeed {
    /// Queues `data` for `topic` if there is room, else drops it and counts it.
    pub fn offer(&self, topic: LiveTopic, t_ns: u64, data: Vec<u8>) {
        match self.tx.try_send(Arc::new(LiveMsg { topic, t_ns, data })) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Messages dropped so far because the live thread was behind.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Counters of the live view, for the daemon's summary.
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Connections closed at once because too many were in their handshake.
    pub refused: AtomicU64,
    /// Handshakes that failed or timed out (bad token, no subprotocol, too slow, too many
    /// viewers).
    pub rejected: AtomicU64,
    /// Viewers connected over the run.
    pub viewers: AtomicU64,
    /// Viewers dropped because they went idle or stopped reading.
    pub idle_drops: AtomicU64,
    /// Messages dropped because a viewer's queue was full.
    pub viewer_drops: AtomicU64,
    /// Accept errors (`EMFILE`, …) survived.
    pub accept_errors: AtomicU64,
}

/// State shared by the accept loop, the handshakes, the viewers and the fan-out thread.
pub struct Shared {
    /// The options.
    pub opts: LiveOptions,
    /// Set to stop every thread.
    pub stop: AtomicBool,
    /// Connections in their handshake.
    pub pending: AtomicUsize,
    /// Viewers connected (slots reserved at handshake).
    pub connected: AtomicUsize,
    /// Each viewer's queue.
    pub viewers: Mutex<Vec<(u64, SyncSender<Arc<LiveMsg>>)>>,
    /// Counters.
    pub stats: LiveStats,
    /// Distinguishes viewers.
    pub next_viewer: AtomicU64,
    /// The `sessionId` of the server info.
    pub session_id: String,
}

/// The running live view: the listener, its accept loop and the fan-out thread.
pub struct LiveView {
    feed: LiveFeed,
    port: u16,
    shared: Arc<Shared>,
    accept: Option<JoinHandle<()>>,
    fanout: Option<JoinHandle<()>>,
}

/// True if `host` names only loopback addresses (`127.0.0.0/8`, `::1`, `localhost`).
pub fn is_loopback(host: &str) -> bool {
    match (host, 0).to_socket_addrs() {
        Ok(addrs) => {
            let addrs: Vec<IpAddr> = addrs.map(|a| a.ip()).collect();
            !addrs.is_empty() && addrs.iter().all(|a| a.is_loopback())
        }
        Err(_) => false,
    }
}

impl LiveView {
    /// Binds `opts.host:opts.port` (port 0 picks a free one) and starts the accept loop and
    /// the fan-out thread.
    pub fn start(opts: LiveOptions) -> Result<LiveView, LiveError> {
        let err = |message: String| LiveError::Start {
            host: opts.host.clone(),
            port: opts.port,
            message,
        };
        let listener =
            TcpListener::bind((opts.host.as_str(), opts.port)).map_err(|e| err(e.to_string()))?;
        let port = listener
            .local_addr()
            .map_err(|e| err(e.to_string()))?
            .port();
        listener
            .set_nonblocking(true)
            .map_err(|e| err(e.to_string()))?;
        let shared = Arc::new(Shared {
            opts: opts.clone(),
            stop: AtomicBool::new(false),
            pending: AtomicUsize::new(0),
            connected: AtomicUsize::new(0),
            viewers: Mutex::new(Vec::new()),
            stats: LiveStats::default(),
            next_viewer: AtomicU64::new(0),
            session_id: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis())
                .to_string(),
        });
        let (tx, rx) = sync_channel(LIVE_QUEUE);
        let s = shared.clone();
        let fanout = std::thread::Builder::new()
            .name("fopd-live".into())
            .spawn(move || fan_out(rx, &s))
            .map_err(|e| err(e.to_string()))?;
        let s = shared.clone();
        let accept = std::thread::Builder::new()
            .name("fopd-live-accept".into())
            .spawn(move || guard::accept_loop(listener, s))
            .map_err(|e| err(e.to_string()))?;
        Ok(LiveView {
            feed: LiveFeed {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            },
            port,
            shared,
            accept: Some(accept),
            fanout: Some(fanout),
        })
    }

    /// The writer's handle.
    pub fn feed(&self) -> LiveFeed {
        self.feed.clone()
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Messages dropped before reaching a viewer (the live queue or a viewer's queue full).
    pub fn dropped(&self) -> u64 {
        self.feed.dropped() + self.shared.stats.viewer_drops.load(Ordering::Relaxed)
    }

    /// The counters.
    pub fn stats(&self) -> &LiveStats {
        &self.shared.stats
    }

    /// Stops the accept loop, the viewers and the fan-out thread (once every feed is
    /// dropped). Viewer threads are not waited for: a stuck viewer must not hold up the
    /// daemon's exit; they notice the stop within a poll period.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
        // The fan-out thread ends when every sender is gone: ours here, the writer's when
        // it ends.
        let (tx, _) = sync_channel(1);
        self.feed.tx = tx;
        if let Some(t) = self.fanout.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Passes each message to every viewer's queue, dropping it for viewers that are behind.
fn fan_out(rx: Receiver<Arc<LiveMsg>>, shared: &Shared) {
    while let Ok(m) = rx.recv() {
        let viewers = shared.viewers.lock().unwrap_or_else(|p| p.into_inner());
        for (_, tx) in viewers.iter() {
            if tx.try_send(m.clone()).is_err() {
                shared.stats.viewer_drops.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
    shared.stop.store(true, Ordering::Release);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts_are_recognised() {
        for h in ["127.0.0.1", "127.1.2.3", "::1", "localhost"] {
            assert!(is_loopback(h), "{h}");
        }
        for h in ["0.0.0.0", "::", "192.0.2.1"] {
            assert!(!is_loopback(h), "{h}");
        }
    }
}
