//! The live Foxglove view: `fopd run --foxglove-ws PORT` serves the log's topics over the
//! Foxglove WebSocket protocol (the `foxglove` crate's server), so Foxglove (Open connection →
//! Foxglove WebSocket → `ws://127.0.0.1:PORT`) shows a running daemon.
//!
//! It is off the realtime path twice over:
//! - the server thread never sees it: the MCAP writer thread ([`crate::log::writer`]), which
//!   already encodes every record, hands the encoded messages on;
//! - the writer never waits for it: it offers each message to a bounded queue
//!   ([`LiveFeed::offer`], `try_send`) and a full queue drops the message (counted in
//!   [`LiveFeed::dropped`]). A thread of its own (`fopd-live`) takes messages off that queue
//!   and logs them to the `foxglove` channels, whose server keeps a bounded, lossy backlog per
//!   viewer. A slow or stuck viewer therefore loses messages; solves and the MCAP log lose
//!   nothing.
//!
//! The topics are those of the log (`/fopd/request`, `/fopd/response`, `/fopd/tf`,
//! `/fopd/scene`) with the same schemas and encodings, so a layout made for a log file works
//! live. The server binds to loopback (`127.0.0.1`) unless `foxglove_host` says otherwise.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;

use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

use crate::log::foxglove::{scene_schema, transform_schema};
use crate::log::schema::{request_schema, response_schema};
use crate::log::{TOPIC_REQUEST, TOPIC_RESPONSE, TOPIC_SCENE, TOPIC_TF};

/// Messages the writer may have queued for the live thread before it drops new ones.
pub const LIVE_QUEUE: usize = 4096;

/// Which live topic a message is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LiveTopic {
    /// `/fopd/request` (JSON).
    Request,
    /// `/fopd/response` (JSON).
    Response,
    /// `/fopd/tf` (`foxglove.FrameTransform`).
    Transform,
    /// `/fopd/scene` (`foxglove.SceneUpdate`).
    Scene,
}

struct LiveMsg {
    topic: LiveTopic,
    t_ns: u64,
    data: Vec<u8>,
}

/// A live-view failure.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The WebSocket server could not start (the port is taken, the host is not local…).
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
    tx: SyncSender<LiveMsg>,
    dropped: Arc<AtomicU64>,
}

impl LiveFeed {
    /// Queues `data` for `topic` if there is room, else drops it and counts it.
    pub fn offer(&self, topic: LiveTopic, t_ns: u64, data: Vec<u8>) {
        match self.tx.try_send(LiveMsg { topic, t_ns, data }) {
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

/// The running live view: the WebSocket server and the thread that feeds it.
pub struct LiveView {
    feed: LiveFeed,
    port: u16,
    thread: Option<JoinHandle<()>>,
    server: Option<foxglove::WebSocketServerHandle>,
    /// The channels and the server's sink live in this context; it must outlive them.
    _context: Arc<Context>,
}

struct Channels {
    request: Arc<RawChannel>,
    response: Arc<RawChannel>,
    tf: Arc<RawChannel>,
    scene: Arc<RawChannel>,
}

fn channel(
    ctx: &Arc<Context>,
    topic: &str,
    schema: Schema,
    encoding: &str,
) -> Result<Arc<RawChannel>, String> {
    ctx.channel_builder(topic)
        .schema(schema)
        .message_encoding(encoding)
        .build_raw()
        .map_err(|e| e.to_string())
}

impl LiveView {
    /// Starts the WebSocket server on `host:port` (port 0 picks a free one) and the feeding
    /// thread.
    pub fn start(host: &str, port: u16) -> Result<LiveView, LiveError> {
        let err = |message: String| LiveError::Start {
            host: host.to_string(),
            port,
            message,
        };
        let ctx = Context::new();
        let scene = scene_schema();
        let tf = transform_schema();
        let channels = Channels {
            request: channel(
                &ctx,
                TOPIC_REQUEST,
                Schema::new("fopd.Request", "jsonschema", request_schema().into_bytes()),
                "json",
            )
            .map_err(err)?,
            response: channel(
                &ctx,
                TOPIC_RESPONSE,
                Schema::new(
                    "fopd.Response",
                    "jsonschema",
                    response_schema().into_bytes(),
                ),
                "json",
            )
            .map_err(err)?,
            tf: channel(
                &ctx,
                TOPIC_TF,
                Schema::new(tf.name, tf.encoding, tf.data),
                &tf.message_encoding,
            )
            .map_err(err)?,
            scene: channel(
                &ctx,
                TOPIC_SCENE,
                Schema::new(scene.name, scene.encoding, scene.data),
                &scene.message_encoding,
            )
            .map_err(err)?,
        };
        let server = WebSocketServer::new()
            .name("fopd")
            .context(&ctx)
            .bind(host, port)
            .start_blocking()
            .map_err(|e| err(e.to_string()))?;
        let bound = server.port();
        let (tx, rx) = sync_channel(LIVE_QUEUE);
        let thread = std::thread::Builder::new()
            .name("fopd-live".into())
            .spawn(move || feed(rx, channels))
            .map_err(|e| err(e.to_string()))?;
        Ok(LiveView {
            feed: LiveFeed {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            },
            port: bound,
            thread: Some(thread),
            server: Some(server),
            _context: ctx,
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

    /// Stops the server and the feeding thread (once every feed is dropped).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        if let Some(s) = self.server.take() {
            // Not waited for: a stuck viewer must not hold up the daemon's exit.
            s.stop().detach_all();
        }
        // The thread ends when every sender is gone: ours here, the writer's when it ends.
        let (tx, _) = sync_channel(1);
        self.feed.tx = tx;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn feed(rx: Receiver<LiveMsg>, ch: Channels) {
    while let Ok(m) = rx.recv() {
        let c = match m.topic {
            LiveTopic::Request => &ch.request,
            LiveTopic::Response => &ch.response,
            LiveTopic::Transform => &ch.tf,
            LiveTopic::Scene => &ch.scene,
        };
        c.log_with_meta(
            &m.data,
            PartialMetadata {
                log_time: Some(m.t_ns),
            },
        );
    }
}
