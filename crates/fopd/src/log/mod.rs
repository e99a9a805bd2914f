//! MCAP logging of every request and response, off the hot path.
//!
//! The server thread copies each handled request/response pair into a fixed-size
//! [`Record`] and pushes it into a bounded single-producer single-consumer ring ([`ring`]:
//! no allocation, no lock, no I/O, and neither side ever waits for the other). A writer thread ([`writer`]) pops records, turns them into their log
//! form ([`record`]) and writes them into an MCAP file in the layout of `fop_log::file`
//! (topics and schemas: see the `fop_log` crate docs).
//!
//! The writer hands every batch of records it took to the OS before it takes the next one or
//! sleeps (0.5 ms when idle), so a file cut off by SIGKILL holds every record answered more
//! than about a millisecond before (the reader recovers the chunk that was being written;
//! see `fop_log::file`). It ends the chunk and logs its statistics every `flush_ms`; the
//! fsync thread ([`fsync`]) bounds what a power loss can cost (`fsync_ms`). When a file exceeds
//! `max_file_bytes` it is finished and a new one started; the registrations of live sessions
//! are repeated at the start of the new file (`carried_over: true`) so each file replays alone.
//! A record that cannot be logged (queue full, write error) is dropped and counted; write
//! errors are reported on stderr at once (see [`writer`]). The counts are written to
//! `/fopd/stats`, to the file's `fopd` metadata record and returned in [`LogSummary`].
//!
//! Log files are created with mode `log_mode` (0640 by default) and a log directory fopd
//! creates gets the matching directory mode (0750): other users cannot read what clients
//! sent (see the README's security section).
//!
//! With `foxglove_ws` set, the writer also offers every encoded request, response, transform
//! and scene message to the live Foxglove view ([`crate::live`]) through a bounded queue
//! that drops when full; it never waits for it.
//!
//! Reading, replaying and exporting logs is `fop_log`'s.

pub mod fsync;
pub mod record;
pub mod ring;
pub mod writer;

pub use fop_log::LogError;
pub use fsync::FsyncSummary;
pub use record::{Record, log_request, log_response};
pub use writer::{
    LogProducer, LogShared, LogSink, LogSummary, LogWriter, Opener, SYNC_PROMISE_NS, file_opener,
};
