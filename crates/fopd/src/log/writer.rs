//! The MCAP writer thread, and what it does when the disk fails.
//!
//! ## Crash safety
//!
//! The writer takes the records the server thread queued in batches (everything there, up
//! to 4096), writes them into the open chunk, and before it sleeps or takes the next batch
//! hands them to the OS ([`LogFile::sync`]: the LZ4 block ends and the bytes go out with one
//! `write`). It sleeps 0.5 ms when the queue is empty, so a record reaches the OS about
//! 0.5 ms after its answer was sent (the time is measured: [`LogSummary::sync_lag_max_us`],
//! [`LogSummary::synced_late`]), and a SIGKILL of the daemon loses only what was answered
//! in that last moment: the reader recovers the chunk being written from its blocks. Every
//! `flush_ms` the chunk is ended (its index written) and the statistics logged.
//!
//! That needs the thread to run when it wakes. On a machine whose CPUs are all busy a normal
//! thread can wait several milliseconds for one (measured on the 2-vCPU reference VM with
//! 16 clients at 1 kHz and other builds running: 14–21 % of the records reached the OS
//! more than 1 ms after their answer, the worst 14–31 ms). So the thread asks for the
//! real-time class at `writer_rt_priority` (1 by default, the lowest): the same load then
//! had 0.2 % of the records later than 1 ms, the worst 5 ms (BENCHMARKS.md, issue 26). It
//! works in short bursts and sleeps, and takes records from a queue that never makes it
//! wait for the server thread ([`super::ring`]), so at that priority it delays normal
//! threads by a burst at most.
//!
//! What a power loss costs is the fsync thread's ([`super::fsync`]): what the OS had before
//! its last completed `fdatasync` is on disk.
//!
//! ## Failures
//!
//! A write error (a full disk, an I/O error) never stops the daemon and is never silent:
//! - the first error of an outage is printed at once on stderr with the file path and the OS
//!   error;
//! - the failed file is abandoned as it is (it stays readable up to what the OS took; a
//!   file that got no record is removed);
//! - every record that is not known to be in the file is counted as dropped: the records
//!   written since the last successful hand-over to the OS, and every record that arrives
//!   while no file works;
//! - every `flush_ms` the writer tries a new file (repeating the live registrations, as after
//!   a rotation) and says on stderr when logging works again;
//! - [`LogSummary`] (and so the daemon's final summary and exit status) says how many
//!   records were lost and why.
//!
//! `records` counts records whose hand-over to the OS succeeded. A file cut by a write error
//! can hold a few records more than counted (part of a failed write may have reached the
//! disk), but never fewer.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use fop_log::LogError;
use fop_log::check::Limits;
use fop_log::file::{LogFile, Topic};
use fop_log::record::LogRequest;
use fop_log::scene;
use fop_log::wire::{self, Code, WireContact, kind};

use super::fsync::{Fsync, FsyncSummary};
use super::record::{Record, log_request, log_response};
use super::ring::{self, Consumer, Producer};
use crate::config::Config;
use crate::live::LiveFeed;

/// Where the writer's bytes go: a file, or in tests a sink that fails like a full disk.
pub trait LogSink: Write + Seek + Send {}
impl<T: Write + Seek + Send> LogSink for T {}

/// Opens the sink for a new log file at the given path.
pub type Opener = Arc<dyn Fn(&Path) -> std::io::Result<Box<dyn LogSink>> + Send + Sync>;

/// The default opener: creates the file with mode `mode` exactly (whatever the umask; it must
/// not exist yet), takes an exclusive `flock` on it while it is being written (so
/// `fop replay` can tell a file in progress from one cut off by a crash), and buffers writes.
pub fn file_opener(mode: u32) -> Opener {
    Arc::new(move |path: &Path| {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(path)?;
        file.set_permissions(std::fs::Permissions::from_mode(mode))?;
        lock_exclusive(&file);
        Ok(Box::new(FileSink {
            file,
            buf: Vec::with_capacity(FILE_BUF),
        }) as Box<dyn LogSink>)
    })
}

/// The mode of a log directory for files of mode `file_mode`: whoever may read the files may
/// list the directory (0640 → 0750).
pub fn dir_mode(file_mode: u32) -> u32 {
    let read = file_mode & 0o044;
    0o700 | read | read >> 2
}

/// Creates the log directory (and missing parents) with [`dir_mode`]; an existing directory
/// is left as it is.
fn create_log_dir(dir: &Path, file_mode: u32) -> std::io::Result<()> {
    use std::os::unix::fs::DirBuilderExt;
    if dir.is_dir() {
        return Ok(());
    }
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(dir_mode(file_mode))
        .create(dir)?;
    // Exactly the mode, whatever the umask.
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(dir_mode(file_mode)))
}

fn lock_exclusive(file: &File) {
    use std::os::fd::AsRawFd;
    // SAFETY: flock on a file descriptor we own; failure (a file system without locks) only
    // means `fop replay` cannot tell that the file is still being written.
    unsafe {
        libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB);
    }
}

const FILE_BUF: usize = 1 << 20;

/// A buffered file that, unlike `BufWriter`, never writes on drop and discards its buffer on
/// the first error: a failed file is left exactly as the OS took it.
struct FileSink {
    file: File,
    buf: Vec<u8>,
}

impl FileSink {
    fn flush_buf(&mut self) -> std::io::Result<()> {
        let r = self.file.write_all(&self.buf);
        self.buf.clear();
        r
    }
}

impl Write for FileSink {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        if self.buf.len() + data.len() > FILE_BUF {
            self.flush_buf()?;
        }
        if data.len() >= FILE_BUF {
            self.file.write_all(data)?;
        } else {
            self.buf.extend_from_slice(data);
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.flush_buf()?;
        self.file.flush()
    }
}

impl Seek for FileSink {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.flush_buf()?;
        self.file.seek(pos)
    }
}

/// Refuses every operation after the first error, so that nothing (not even the MCAP
/// writer's `Drop`) writes into a file after it failed; counts the bytes accepted.
struct Guarded {
    inner: Box<dyn LogSink>,
    failed: bool,
    bytes: Arc<AtomicU64>,
}

impl Guarded {
    fn check<T>(&mut self, r: std::io::Result<T>) -> std::io::Result<T> {
        if r.is_err() {
            self.failed = true;
        }
        r
    }

    fn refuse(&self) -> std::io::Result<()> {
        if self.failed {
            return Err(std::io::Error::other(
                "log file abandoned after an earlier write error",
            ));
        }
        Ok(())
    }
}

impl Write for Guarded {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        self.refuse()?;
        let r = self.inner.write(data);
        let n = self.check(r)?;
        self.bytes.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.refuse()?;
        let r = self.inner.flush();
        self.check(r)
    }
}

impl Seek for Guarded {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.refuse()?;
        let r = self.inner.seek(pos);
        self.check(r)
    }
}

/// State shared between the server thread (producer) and the writer thread (consumer).
pub struct LogShared {
    dropped: AtomicU64,
    stop: AtomicBool,
}

impl LogShared {
    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The server thread's end of the record queue (there is exactly one; see [`ring`]).
pub struct LogProducer {
    ring: Producer<Record>,
    shared: Arc<LogShared>,
}

impl LogProducer {
    /// Queues a record without blocking; counts it as dropped if the queue is full.
    pub fn push(&mut self, record: Record) {
        if self.ring.push(record).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What the writer did.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct LogSummary {
    /// Files written, in order (files that failed before holding a record are removed and
    /// not listed).
    pub files: Vec<PathBuf>,
    /// Records written (each is one request message and one response message) and handed
    /// to the OS successfully.
    pub records: u64,
    /// Records lost: `dropped_queue_full + dropped_write_error` (zero in a healthy run).
    pub dropped: u64,
    /// Records dropped because the queue to the writer was full.
    pub dropped_queue_full: u64,
    /// Records lost to write errors (not known to be in any file).
    pub dropped_write_error: u64,
    /// Failed writes and failed attempts to open a new file.
    pub write_failures: u64,
    /// The first write error (file path and OS error), if any.
    pub first_error: Option<String>,
    /// Longest time from a record's answer being sent to the record being handed to the
    /// OS, in µs (what a SIGKILL of the daemon can lose).
    pub sync_lag_max_us: f64,
    /// Records handed to the OS more than [`SYNC_PROMISE_NS`] after their answer was sent.
    pub synced_late: u64,
    /// True if the writer thread ran in the real-time class (`writer_rt_priority`).
    pub writer_realtime: bool,
    /// What the fsync thread did (all zero with `fsync_ms = 0`).
    pub fsync: FsyncSummary,
}

/// The time within which the writer means to hand a record to the OS after its answer was
/// sent: 1 ms. [`LogSummary::synced_late`] counts the records it missed it for.
pub const SYNC_PROMISE_NS: u64 = 1_000_000;

/// Handle of the writer thread.
pub struct LogWriter {
    shared: Arc<LogShared>,
    producer: Option<LogProducer>,
    thread: Option<JoinHandle<LogSummary>>,
}

impl LogWriter {
    /// Creates the log directory and the first file, and starts the writer thread.
    pub fn start(cfg: &Config, dir: &Path) -> Result<LogWriter, LogError> {
        Self::start_with(cfg, dir, file_opener(cfg.log_mode))
    }

    /// Like [`start`](Self::start), opening files with `opener`.
    pub fn start_with(cfg: &Config, dir: &Path, opener: Opener) -> Result<LogWriter, LogError> {
        Self::start_full(cfg, dir, opener, None)
    }

    /// Like [`start_with`](Self::start_with), and offers every encoded message to the live
    /// Foxglove view `live` as well (without ever waiting for it; see [`crate::live`]).
    pub fn start_full(
        cfg: &Config,
        dir: &Path,
        opener: Opener,
        live: Option<LiveFeed>,
    ) -> Result<LogWriter, LogError> {
        create_log_dir(dir, cfg.log_mode).map_err(|source| LogError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let shared = Arc::new(LogShared {
            dropped: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let (producer, consumer) = ring::ring(cfg.queue_capacity);
        let stem = format!(
            "fopd-{}-{}",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            std::process::id()
        );
        let mut state = WriterState {
            cfg: cfg.clone(),
            limits: cfg.limits(),
            dir: dir.to_path_buf(),
            stem,
            shared: shared.clone(),
            queue: consumer,
            opener,
            file: None,
            file_index: 0,
            files: Vec::new(),
            records: 0,
            dropped_write: 0,
            write_failures: 0,
            first_error: None,
            failing: false,
            retry_at: Instant::now(),
            sessions: HashMap::new(),
            live,
            fsync: (cfg.fsync_ms > 0).then(|| Fsync::start(Duration::from_millis(cfg.fsync_ms))),
            unsynced: Vec::with_capacity(4096),
            sync_lag_max_ns: 0,
            synced_late: 0,
            realtime: false,
        };
        // The first file must open (a read-only directory is a setup error); a write error,
        // even into the first file, is counted and retried like any later one.
        match state.create_file() {
            Ok(f) => state.file = Some(f),
            Err((true, e)) => return Err(e),
            Err((false, e)) => state.fail(&e),
        }
        let writer_cpu = cfg.writer_cpu;
        let rt_priority = cfg.writer_rt_priority;
        let thread = std::thread::Builder::new()
            .name("fopd-mcap".into())
            .spawn(move || {
                if let Some(cpu) = writer_cpu
                    && let Err(e) = crate::config::pin_current_thread(cpu)
                {
                    eprintln!("fopd: cannot pin the MCAP writer thread to CPU {cpu}: {e}");
                }
                if rt_priority > 0 {
                    match crate::config::set_realtime_priority(rt_priority) {
                        Ok(()) => state.realtime = true,
                        Err(e) => eprintln!(
                            "fopd: cannot give the MCAP writer thread real-time priority {rt_priority} ({e}); it runs at normal priority, so on a busy machine a SIGKILL of the daemon may lose more than the last millisecond of the log (give fopd CAP_SYS_NICE or an RLIMIT_RTPRIO of {rt_priority}, or set writer_rt_priority = 0)"
                        ),
                    }
                }
                state.run()
            })
            .map_err(|source| LogError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        Ok(LogWriter {
            producer: Some(LogProducer {
                ring: producer,
                shared: shared.clone(),
            }),
            shared,
            thread: Some(thread),
        })
    }

    /// The producer side, for the server thread: the first call gets it, later ones `None`
    /// (the queue has a single producer).
    pub fn producer(&mut self) -> Option<LogProducer> {
        self.producer.take()
    }

    /// Records dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped()
    }

    /// Drains the queue, finishes the file and joins the thread.
    pub fn finish(mut self) -> LogSummary {
        self.shared.stop.store(true, Ordering::Release);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(s)) => s,
            _ => LogSummary {
                first_error: Some("the log writer thread panicked".to_string()),
                ..LogSummary::default()
            },
        }
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The file being written: the log format's [`LogFile`] over the guarded sink, and what the
/// writer knows about it.
struct McapFile {
    log: LogFile<Guarded>,
    path: PathBuf,
    /// Records written since the last successful hand-over to the OS (lost if the next one
    /// fails).
    unflushed: u64,
    /// Records in this file that the OS took.
    durable: u64,
    /// Bytes accepted by the sink (the file size, for rotation).
    bytes: Arc<AtomicU64>,
}

/// Turns a write error into one that names the file (and keeps the OS error).
fn file_error(path: &Path) -> impl FnOnce(std::io::Error) -> LogError + '_ {
    move |source| LogError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl McapFile {
    /// Opens and starts a file; the flag of an error is true if the file could not even be
    /// opened (as opposed to a failed write).
    fn create(path: PathBuf, opener: &Opener) -> Result<McapFile, (bool, LogError)> {
        let sink = opener(&path).map_err(|source| {
            (
                true,
                LogError::Io {
                    path: path.clone(),
                    source,
                },
            )
        })?;
        let bytes = Arc::new(AtomicU64::new(0));
        let log = LogFile::create(Guarded {
            inner: sink,
            failed: false,
            bytes: bytes.clone(),
        })
        .map_err(|err| (false, file_error(&path)(err)))?;
        Ok(McapFile {
            log,
            path,
            unflushed: 0,
            durable: 0,
            bytes,
        })
    }

    fn write(&mut self, topic: Topic, t_ns: u64, data: &[u8]) -> Result<(), LogError> {
        let r = self.log.write(topic, t_ns, data);
        r.map_err(file_error(&self.path))
    }

    /// Hands everything written to the OS (the chunk stays open).
    fn sync(&mut self) -> Result<(), LogError> {
        let r = self.log.sync();
        r.map_err(file_error(&self.path))?;
        self.durable += self.unflushed;
        self.unflushed = 0;
        Ok(())
    }

    /// Ends the chunk (its header and index) and hands everything to the OS.
    fn end_chunk(&mut self) -> Result<(), LogError> {
        let r = self.log.end_chunk();
        r.map_err(file_error(&self.path))?;
        self.durable += self.unflushed;
        self.unflushed = 0;
        Ok(())
    }

    fn size(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }
}

/// One encoded message of a record.
struct Encoded {
    topic: Topic,
    t_ns: u64,
    data: Vec<u8>,
}

struct Session {
    register: LogRequest,
    contacts: Vec<WireContact>,
    object_size: [f64; 3],
    pose: [f64; 7],
    last_scene_ns: u64,
}

struct WriterState {
    cfg: Config,
    limits: Limits,
    dir: PathBuf,
    stem: String,
    shared: Arc<LogShared>,
    queue: Consumer<Record>,
    opener: Opener,
    file: Option<McapFile>,
    file_index: u32,
    files: Vec<PathBuf>,
    records: u64,
    dropped_write: u64,
    write_failures: u64,
    first_error: Option<String>,
    /// True from a write error until a new file works.
    failing: bool,
    retry_at: Instant,
    sessions: HashMap<u64, Session>,
    /// The live Foxglove view, if `--foxglove-ws` is on.
    live: Option<LiveFeed>,
    /// The fsync thread, if `fsync_ms` is not 0.
    fsync: Option<Fsync>,
    /// Answer times (ns since the epoch) of the records written but not yet handed to the OS.
    unsynced: Vec<u64>,
    sync_lag_max_ns: u64,
    synced_late: u64,
    /// True if the thread runs in the real-time class (`writer_rt_priority`).
    realtime: bool,
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

impl WriterState {
    /// Opens the next file and repeats the live registrations in it. The flag of an error
    /// is true if the file could not be opened at all.
    fn create_file(&mut self) -> Result<McapFile, (bool, LogError)> {
        let path = self
            .dir
            .join(format!("{}-{:03}.mcap", self.stem, self.file_index));
        self.file_index += 1;
        let mut f = match McapFile::create(path.clone(), &self.opener) {
            Ok(f) => f,
            Err(e) => {
                let _ = std::fs::remove_file(&path);
                return Err(e);
            }
        };
        let t = now_ns();
        for s in self.sessions.values() {
            let mut r = s.register.clone();
            r.carried_over = true;
            let data = serde_json::to_vec(&r).expect("log request serializes");
            if let Err(e) = f.write(Topic::Request, t, &data) {
                drop(f);
                let _ = std::fs::remove_file(&path);
                return Err((false, e));
            }
        }
        if let Some(fs) = &self.fsync {
            fs.track(&path);
        }
        self.files.push(path);
        Ok(f)
    }

    /// Hands what was written to the OS, and measures how long after their answers.
    fn sync(&mut self) {
        let Some(f) = self.file.as_mut() else {
            return;
        };
        match f.sync() {
            Ok(()) => self.note_synced(),
            Err(e) => self.fail(&e),
        }
    }

    /// The records written so far are with the OS: their lag from answer to hand-over.
    fn note_synced(&mut self) {
        let now = now_ns();
        for &t in &self.unsynced {
            let lag = now.saturating_sub(t);
            self.sync_lag_max_ns = self.sync_lag_max_ns.max(lag);
            if lag > SYNC_PROMISE_NS {
                self.synced_late += 1;
            }
        }
        self.unsynced.clear();
    }

    fn dropped_queue_full(&self) -> u64 {
        self.shared.dropped()
    }

    fn write_stats(&mut self) -> Result<(), LogError> {
        let t = now_ns();
        let q = self.dropped_queue_full();
        let data = serde_json::json!({
            "t_ns": t, "records": self.records, "dropped": q + self.dropped_write,
            "dropped_queue_full": q, "dropped_write_error": self.dropped_write,
            "file_index": self.file_index - 1,
            "sync_lag_max_ns": self.sync_lag_max_ns, "synced_late": self.synced_late
        })
        .to_string();
        let f = self.file.as_mut().expect("file open");
        f.write(Topic::Stats, t, data.as_bytes())
    }

    /// Abandons the current file after `err`: counts what it did not make durable, reports
    /// the first error of an outage, removes the file if it holds no record.
    fn fail(&mut self, err: &LogError) {
        self.write_failures += 1;
        self.unsynced.clear();
        if let Some(f) = self.file.take() {
            self.records -= f.unflushed;
            self.dropped_write += f.unflushed;
            if f.durable == 0 {
                let path = f.path.clone();
                drop(f);
                let _ = std::fs::remove_file(&path);
                self.files.retain(|p| *p != path);
            }
        }
        if !self.failing {
            self.failing = true;
            eprintln!(
                "fopd: log write failed: {err}; serving goes on, log records are dropped and counted until a new file works (retry every {} ms)",
                self.cfg.flush_ms
            );
        }
        self.first_error.get_or_insert_with(|| err.to_string());
        self.retry_at = Instant::now() + Duration::from_millis(self.cfg.flush_ms);
    }

    /// After a failure: tries a new file once `retry_at` has passed.
    fn retry(&mut self) {
        if self.file.is_some() || Instant::now() < self.retry_at {
            return;
        }
        // A new file must take its header and the carried-over registrations before it counts
        // as working; one that fails here held no record and is removed.
        let r = self
            .create_file()
            .map_err(|(_, e)| e)
            .and_then(|mut f| match f.end_chunk() {
                Ok(()) => Ok(f),
                Err(e) => {
                    drop(f);
                    if let Some(p) = self.files.pop() {
                        let _ = std::fs::remove_file(p);
                    }
                    Err(e)
                }
            });
        match r {
            Ok(f) => {
                eprintln!(
                    "fopd: logging again, to {} ({} records lost so far)",
                    f.path.display(),
                    self.dropped_write + self.dropped_queue_full()
                );
                self.failing = false;
                self.file = Some(f);
            }
            Err(e) => {
                self.write_failures += 1;
                self.first_error.get_or_insert_with(|| e.to_string());
                self.retry_at = Instant::now() + Duration::from_millis(self.cfg.flush_ms);
            }
        }
    }

    fn finish_file(&mut self) -> Result<(), LogError> {
        self.write_stats()?;
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        let mut meta = BTreeMap::new();
        meta.insert("records".to_string(), self.records.to_string());
        let q = self.shared.dropped();
        meta.insert("dropped".to_string(), (q + self.dropped_write).to_string());
        let path = f.path.clone();
        f.log.finish(meta).map_err(file_error(&path))?;
        f.durable += f.unflushed;
        f.unflushed = 0;
        self.file = None;
        self.note_synced();
        if let Some(fs) = &self.fsync {
            fs.retire();
        }
        Ok(())
    }

    /// Keeps the per-session state (registrations for carried-over copies, contacts and pose
    /// for the scene) whether or not the record can be written.
    fn track(&mut self, rec: &Record, req: &LogRequest) {
        let ok = rec.response.code() == Some(Code::Ok);
        match rec.request.kind {
            kind::REGISTER if ok => {
                // The carried-over copy must name the session the daemon assigned.
                let mut register = req.clone();
                register.session = rec.response.session;
                let pose = self
                    .sessions
                    .get(&rec.response.session)
                    .map_or(wire::IDENTITY_POSE, |s| s.pose);
                self.sessions.insert(
                    rec.response.session,
                    Session {
                        register,
                        contacts: rec
                            .request
                            .contact_slice()
                            .unwrap_or(&[])
                            .iter()
                            .map(|c| c.wire())
                            .collect(),
                        object_size: rec.request.object_size,
                        pose,
                        last_scene_ns: 0,
                    },
                );
            }
            kind::UNREGISTER => {
                self.sessions.remove(&rec.request.session);
            }
            _ => {}
        }
        if ok
            && rec.request.flags & wire::FLAG_POSE != 0
            && let Some(s) = self.sessions.get_mut(&rec.response.session)
        {
            s.pose = scene::normalised(rec.request.pose);
        }
    }

    fn write_record(&mut self, rec: &Record) {
        if self.file.is_none() && !self.failing {
            // After a rotation the next file is opened by the first record that needs it,
            // so that no file holds nothing but statistics.
            match self.create_file() {
                Ok(f) => self.file = Some(f),
                Err((_, e)) => self.fail(&e),
            }
        }
        let req = log_request(rec, &self.limits);
        self.track(rec, &req);
        let messages = self.encode(rec, &req);
        if self.file.is_none() {
            self.dropped_write += 1;
        } else {
            match self.try_write(&messages) {
                Ok(()) => {
                    self.records += 1;
                    if let Some(f) = self.file.as_mut() {
                        f.unflushed += 1;
                    }
                    self.unsynced.push(rec.t_ns + rec.handle_ns);
                }
                Err(e) => {
                    self.dropped_write += 1;
                    self.fail(&e);
                }
            }
        }
        // The live view gets the record whatever became of the file.
        if let Some(live) = &self.live {
            for m in messages {
                live.offer(m.topic, m.t_ns, m.data);
            }
        }
    }

    /// The messages of one record: request, response, and (throttled per session) the
    /// transform and the scene.
    fn encode(&mut self, rec: &Record, req: &LogRequest) -> Vec<Encoded> {
        let resp = log_response(rec);
        let mut out = Vec::with_capacity(4);
        out.push(Encoded {
            topic: Topic::Request,
            t_ns: rec.t_ns,
            data: serde_json::to_vec(req).expect("serializes"),
        });
        out.push(Encoded {
            topic: Topic::Response,
            t_ns: rec.t_ns + rec.handle_ns,
            data: serde_json::to_vec(&resp).expect("serializes"),
        });
        let ok = rec.response.code() == Some(Code::Ok);
        if ok
            && rec.request.kind != kind::UNREGISTER
            && let Some(s) = self.sessions.get_mut(&rec.response.session)
        {
            let period = self.cfg.scene_period_ms * 1_000_000;
            if s.last_scene_ns == 0 || rec.t_ns >= s.last_scene_ns + period {
                s.last_scene_ns = rec.t_ns;
                let session = rec.response.session;
                out.push(Encoded {
                    topic: Topic::Transform,
                    t_ns: rec.t_ns,
                    data: scene::transform(session, rec.t_ns, s.pose),
                });
                out.push(Encoded {
                    topic: Topic::Scene,
                    t_ns: rec.t_ns,
                    data: scene::scene(
                        session,
                        rec.t_ns,
                        &s.contacts,
                        rec.response.force_slice(),
                        s.object_size,
                    ),
                });
            }
        }
        out
    }

    fn try_write(&mut self, messages: &[Encoded]) -> Result<(), LogError> {
        let f = self.file.as_mut().expect("file open");
        for m in messages {
            f.write(m.topic, m.t_ns, &m.data)?;
        }
        Ok(())
    }

    fn periodic(&mut self) {
        if self.file.is_none() {
            if self.failing {
                self.retry();
            }
            return;
        }
        let r = self.write_stats().and_then(|()| {
            let f = self.file.as_mut().expect("file open");
            f.end_chunk()
        });
        if let Err(e) = r {
            self.fail(&e);
            return;
        }
        self.note_synced();
        let f = self.file.as_ref().expect("file open");
        if f.size() >= self.cfg.max_file_bytes
            && let Err(e) = self.finish_file()
        {
            self.fail(&e);
        }
    }

    fn run(&mut self) -> LogSummary {
        let flush_every = Duration::from_millis(self.cfg.flush_ms);
        let mut last_flush = Instant::now();
        loop {
            let stopping = self.shared.stop.load(Ordering::Acquire);
            let mut n = 0;
            while let Some(rec) = self.queue.pop() {
                self.write_record(&rec);
                n += 1;
                if n >= 4096 {
                    break;
                }
            }
            if n > 0 {
                // Before anything else: the batch goes to the OS (see the module docs).
                self.sync();
            }
            if last_flush.elapsed() >= flush_every {
                last_flush = Instant::now();
                self.periodic();
            }
            if n == 0 {
                if stopping {
                    break;
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        if self.file.is_none() && self.failing {
            // One last try, so that a disk that recovered gets the final statistics.
            self.retry_at = Instant::now();
            self.retry();
        }
        if self.file.is_some()
            && let Err(e) = self.finish_file()
        {
            self.fail(&e);
        }
        let fsync = self.fsync.take().map(Fsync::finish).unwrap_or_default();
        let q = self.dropped_queue_full();
        LogSummary {
            files: std::mem::take(&mut self.files),
            records: self.records,
            dropped: q + self.dropped_write,
            dropped_queue_full: q,
            dropped_write_error: self.dropped_write,
            write_failures: self.write_failures,
            first_error: self.first_error.take(),
            sync_lag_max_us: self.sync_lag_max_ns as f64 / 1e3,
            synced_late: self.synced_late,
            writer_realtime: self.realtime,
            fsync,
        }
    }
}
