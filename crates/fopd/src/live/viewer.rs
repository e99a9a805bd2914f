//! One connected viewer: its subscriptions, its queue, its liveness.
//!
//! The socket is non-blocking. The viewer's thread waits up to [`POLL`] for queued
//! messages, writes those of the channels the viewer subscribed to, reads whatever the viewer
//! sent (subscribe, unsubscribe, pongs), pings it every third of the idle timeout, and drops
//! it once it has heard nothing for the idle timeout (a stuck viewer that stops reading also
//! stops answering pings). Messages that do not fit in the viewer's queue or its write
//! buffer are dropped and counted; nothing here ever waits on the viewer.

use std::io;
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{RecvTimeoutError, sync_channel};
use std::time::{Duration, Instant};

use tungstenite::{Message, WebSocket};

use super::guard::ViewerSlot;
use super::protocol::{self, ClientOp};
use super::{LiveMsg, Shared, VIEWER_QUEUE};

/// The longest a viewer's thread waits before it looks at its socket and the stop flag.
pub const POLL: Duration = Duration::from_millis(20);

fn would_block(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if io.kind() == io::ErrorKind::WouldBlock)
}

/// Serves one viewer until it leaves, fails, goes idle or the view stops.
pub fn run(mut ws: WebSocket<TcpStream>, shared: &Arc<Shared>, slot: ViewerSlot) {
    let _slot = slot;
    let id = shared.next_viewer.fetch_add(1, Ordering::Relaxed);
    let (tx, rx) = sync_channel::<Arc<LiveMsg>>(VIEWER_QUEUE);
    if ws.get_ref().set_nonblocking(true).is_err() {
        return;
    }
    let greeting = [
        protocol::server_info(&shared.session_id),
        protocol::advertise(),
    ];
    for text in greeting {
        if let Err(e) = ws.write(Message::Text(text.into()))
            && !would_block(&e)
        {
            return;
        }
    }
    shared
        .viewers
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .push((id, tx));
    let idle = shared.opts.idle_timeout;
    let ping_every = idle / 3;
    let mut subscriptions: Vec<(u32, u64)> = Vec::new();
    let mut last_heard = Instant::now();
    let mut last_ping = Instant::now();
    loop {
        if shared.stop.load(Ordering::Acquire) {
            let _ = ws.close(None);
            let _ = ws.flush();
            break;
        }
        let mut next = match rx.recv_timeout(POLL) {
            Ok(m) => Some(m),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let mut failed = false;
        while let Some(m) = next {
            if deliver(&mut ws, &subscriptions, &m, shared).is_err() {
                failed = true;
                break;
            }
            next = rx.try_recv().ok();
        }
        if failed {
            break;
        }
        if let Err(e) = ws.flush()
            && !would_block(&e)
        {
            break;
        }
        match read_all(&mut ws, &mut subscriptions) {
            Ok(true) => last_heard = Instant::now(),
            Ok(false) => {}
            Err(()) => break,
        }
        if last_ping.elapsed() >= ping_every {
            last_ping = Instant::now();
            if let Err(e) = ws.write(Message::Ping(Vec::new().into()))
                && !would_block(&e)
            {
                break;
            }
        }
        if last_heard.elapsed() > idle {
            shared.stats.idle_drops.fetch_add(1, Ordering::Relaxed);
            break;
        }
    }
    shared
        .viewers
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .retain(|(v, _)| *v != id);
}

/// Writes `m` for every subscription to its channel; a full write buffer drops it.
fn deliver(
    ws: &mut WebSocket<TcpStream>,
    subscriptions: &[(u32, u64)],
    m: &LiveMsg,
    shared: &Shared,
) -> Result<(), ()> {
    let Some(channel) = protocol::channel_id(m.topic) else {
        return Ok(());
    };
    for &(sub, _) in subscriptions.iter().filter(|(_, c)| *c == channel) {
        let frame = protocol::message_data(sub, m.t_ns, &m.data);
        match ws.write(Message::Binary(frame.into())) {
            Ok(()) => {}
            Err(tungstenite::Error::WriteBufferFull(_)) => {
                shared.stats.viewer_drops.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) if would_block(&e) => {}
            Err(_) => return Err(()),
        }
    }
    Ok(())
}

/// Messages read from a viewer per round, so one that floods the daemon with messages
/// cannot keep its thread from its other work.
const READS_PER_ROUND: usize = 64;

/// Reads what the viewer sent (at most [`READS_PER_ROUND`] messages); `Ok(true)` if it sent
/// anything.
fn read_all(
    ws: &mut WebSocket<TcpStream>,
    subscriptions: &mut Vec<(u32, u64)>,
) -> Result<bool, ()> {
    let mut heard = false;
    for _ in 0..READS_PER_ROUND {
        match ws.read() {
            Ok(Message::Text(t)) => {
                heard = true;
                match protocol::parse_client(t.as_str()) {
                    ClientOp::Subscribe(subs) => {
                        for (id, channel) in subs {
                            let known = protocol::LIVE_TOPICS.len() as u64;
                            if (1..=known).contains(&channel)
                                && !subscriptions.iter().any(|(s, _)| *s == id)
                                && subscriptions.len() < 64
                            {
                                subscriptions.push((id, channel));
                            }
                        }
                    }
                    ClientOp::Unsubscribe(ids) => subscriptions.retain(|(s, _)| !ids.contains(s)),
                    ClientOp::Other => {}
                }
            }
            Ok(Message::Close(_)) => return Err(()),
            Ok(_) => heard = true,
            Err(e) if would_block(&e) => return Ok(heard),
            Err(_) => return Err(()),
        }
    }
    Ok(heard)
}
