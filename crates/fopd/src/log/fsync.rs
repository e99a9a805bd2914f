//! The fsync thread: what a power loss can cost.
//!
//! The writer thread hands every record to the OS within about a millisecond of its answer
//! (see [`super::writer`]), so a SIGKILL of fopd loses nothing older. The OS keeps those
//! bytes in its page cache and writes them to the disk when it chooses (Linux: within about
//! 30 s by default), so a power loss or a kernel crash could cost that much. `fsync_ms`
//! bounds it: every `fsync_ms` this thread calls `fdatasync` on the file being written (and
//! once more on a file the writer has finished, and once on the directory of every new file,
//! so that the file itself survives). What the OS had when the last completed `fdatasync`
//! began is on the disk, so a power loss costs at most the records answered in the last
//! `fsync_ms` plus the time one `fdatasync` takes (if the disk honours cache flushes).
//! `fsync_ms = 0` leaves it to the OS.
//!
//! It is a thread of its own because `fdatasync` blocks as long as the disk takes
//! (milliseconds, far more on a busy disk): on the writer thread it would hold back the
//! hand-over to the OS that a SIGKILL depends on. It syncs through its own read-only
//! descriptor of the file (`fdatasync` flushes the file, whichever descriptor asks), so it
//! shares nothing with the writer but the list of files. [`FsyncSummary`] says what it cost.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

/// What the fsync thread did.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct FsyncSummary {
    /// `fdatasync` calls on log files.
    pub fsyncs: u64,
    /// Mean time of one `fdatasync`, µs.
    pub mean_us: f64,
    /// Longest `fdatasync`, µs.
    pub max_us: f64,
    /// Failed `fdatasync` calls (or files that could not be opened to sync them).
    pub errors: u64,
    /// The first failure, if any.
    pub first_error: Option<String>,
}

/// A log file and the read-only descriptor the thread syncs it through.
type Tracked = Arc<(PathBuf, File)>;

#[derive(Default)]
struct State {
    /// The file being written.
    current: Option<Tracked>,
    /// Files to sync once more (finished, or replaced by a new one).
    retired: Vec<Tracked>,
    /// Directories to sync once (they got a new file).
    dirs: Vec<PathBuf>,
    stop: bool,
    total_ns: u64,
    summary: FsyncSummary,
}

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

/// Handle of the fsync thread.
pub struct Fsync {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Fsync {
    /// Starts the thread; it syncs every `period`.
    pub fn start(period: Duration) -> Fsync {
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            wake: Condvar::new(),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("fopd-fsync".into())
            .spawn(move || run(&s, period))
            .map_err(|e| {
                eprintln!("fopd: cannot start the fsync thread: {e}; log files are not fsynced")
            })
            .ok();
        Fsync { shared, thread }
    }

    /// The writer started `path`: sync it from now on (the previous file gets one last
    /// sync) and sync its directory once. A file that cannot be opened is counted as an
    /// error.
    pub fn track(&self, path: &Path) {
        let file = File::open(path);
        let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(old) = st.current.take() {
            st.retired.push(old);
        }
        match file {
            Ok(f) => st.current = Some(Arc::new((path.to_path_buf(), f))),
            Err(e) => note_error(&mut st, path, &e),
        }
        if let Some(dir) = path.parent() {
            st.dirs.push(dir.to_path_buf());
        }
    }

    /// The writer finished the current file: sync it once more, then no more.
    pub fn retire(&self) {
        let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(old) = st.current.take() {
            st.retired.push(old);
        }
    }

    /// Syncs everything once more, stops the thread and says what it did.
    pub fn finish(mut self) -> FsyncSummary {
        self.stop();
        let st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        st.summary.clone()
    }

    fn stop(&mut self) {
        {
            let mut st = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
            st.stop = true;
        }
        self.shared.wake.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Fsync {
    fn drop(&mut self) {
        self.stop();
    }
}

fn note_error(st: &mut State, path: &Path, e: &std::io::Error) {
    st.summary.errors += 1;
    if st.summary.first_error.is_none() {
        let msg = format!("fsync {}: {e}", path.display());
        eprintln!("fopd: {msg} (logging goes on; a power loss may cost more than fsync_ms)");
        st.summary.first_error = Some(msg);
    }
}

fn run(shared: &Shared, period: Duration) {
    let mut st = shared.state.lock().unwrap_or_else(|e| e.into_inner());
    loop {
        let deadline = Instant::now() + period;
        while !st.stop {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            st = shared
                .wake
                .wait_timeout(st, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        let stopping = st.stop;
        let mut files: Vec<Tracked> = std::mem::take(&mut st.retired);
        files.extend(st.current.clone());
        let dirs = std::mem::take(&mut st.dirs);
        drop(st);
        // The lock is not held while the disk works: the writer may track a new file.
        let mut done: Vec<(u64, Option<std::io::Error>)> = Vec::with_capacity(files.len());
        for f in &files {
            let t = Instant::now();
            let r = f.1.sync_data();
            done.push((t.elapsed().as_nanos() as u64, r.err()));
        }
        let mut dir_errors = Vec::new();
        for d in &dirs {
            if let Err(e) = File::open(d).and_then(|f| f.sync_all()) {
                dir_errors.push((d.clone(), e));
            }
        }
        st = shared.state.lock().unwrap_or_else(|e| e.into_inner());
        for (f, (ns, err)) in files.iter().zip(done) {
            match err {
                None => {
                    st.summary.fsyncs += 1;
                    st.total_ns += ns;
                    st.summary.max_us = st.summary.max_us.max(ns as f64 / 1e3);
                    st.summary.mean_us = st.total_ns as f64 / 1e3 / st.summary.fsyncs as f64;
                }
                Some(e) => note_error(&mut st, &f.0, &e),
            }
        }
        for (d, e) in dir_errors {
            note_error(&mut st, &d, &e);
        }
        if stopping {
            return;
        }
    }
}
