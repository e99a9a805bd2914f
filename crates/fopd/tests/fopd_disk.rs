//! Issue 13 failure 3: a full disk. Write errors are reported at once on stderr with the file
//! path and the OS error, the daemon keeps serving, every record that is not in a file is
//! counted, the writer retries on a new file, and the final summary and exit status say how
//! many records were lost.
//!
//! Three disks: a real 200 kB tmpfs (needs `mount`, i.e. root; skipped with a message
//! elsewhere), a simulated disk of fixed size (an injected opener whose writes fail with
//! ENOSPC past a byte budget; runs everywhere), and `/dev/full` (every write fails).

mod common;

use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::{DaemonProcess, grasp, unique};
use fop_log::{LogRequest, TOPIC_REQUEST, read_log};
use fopd::log::{LogSink, Opener};
use fopd::{Client, ClientOptions, Config, ServerMode, WaitMode};

fn client(service: &str) -> Client {
    let mut opts = ClientOptions::new(service);
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_secs(2);
    let mut c = Client::connect(opts).unwrap();
    c.register(&grasp(), &fop::Settings::default()).unwrap();
    c
}

fn wrench(k: u64) -> [f64; 6] {
    let s = k as f64 * 0.01;
    [
        0.3 * s.sin(),
        0.2 * s.cos(),
        -9.81,
        0.0,
        0.01 * s.sin(),
        0.0,
    ]
}

/// Requests (not carried over) readable from the files.
fn readable_requests(files: &[PathBuf]) -> u64 {
    let mut n = 0;
    for f in files {
        let r = read_log(f, &[TOPIC_REQUEST]).unwrap();
        n += r.messages[0]
            .iter()
            .filter(|b| {
                !serde_json::from_slice::<LogRequest>(b)
                    .unwrap()
                    .carried_over
            })
            .count() as u64;
    }
    n
}

/// A simulated disk: files are real, but all of them together may hold `capacity` bytes;
/// a write past that writes what fits and fails with ENOSPC, like a full file system.
struct Disk {
    used: AtomicU64,
    capacity: AtomicU64,
}

struct DiskFile {
    file: std::fs::File,
    disk: Arc<Disk>,
}

impl Write for DiskFile {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        let used = self.disk.used.load(Ordering::SeqCst);
        let room = self
            .disk
            .capacity
            .load(Ordering::SeqCst)
            .saturating_sub(used) as usize;
        if room == 0 && !data.is_empty() {
            return Err(std::io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = data.len().min(room);
        let n = self.file.write(&data[..n])?;
        self.disk.used.fetch_add(n as u64, Ordering::SeqCst);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for DiskFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(pos)
    }
}

fn disk_opener(disk: Arc<Disk>) -> Opener {
    Arc::new(move |path: &Path| {
        Ok(Box::new(DiskFile {
            file: std::fs::File::create(path)?,
            disk: disk.clone(),
        }) as Box<dyn LogSink>)
    })
}

#[test]
fn a_simulated_full_disk_loses_records_loudly_and_counts_them() {
    let (service, dir) = unique("simdisk");
    let disk = Arc::new(Disk {
        used: AtomicU64::new(0),
        capacity: AtomicU64::new(200_000),
    });
    let mut daemon = fopd::Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        flush_ms: 10,
        ..Config::default()
    })
    .unwrap()
    .with_log_opener(disk_opener(disk.clone()));
    let stop = daemon.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    daemon.notify_ready(tx);
    let server = std::thread::spawn(move || daemon.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();

    let mut c = client(&service);
    let mut sent = 1u64; // the register
    // Fill the disk: the daemon keeps answering every solve.
    let t = Instant::now();
    while disk.used.load(Ordering::SeqCst) < disk.capacity.load(Ordering::SeqCst) {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the disk never filled"
        );
        c.solve(wrench(sent)).expect("served while the disk fills");
        // A controller's pace, so that several flushes succeed before the disk is full.
        std::thread::sleep(Duration::from_micros(300));
        sent += 1;
    }
    for _ in 0..300 {
        c.solve(wrench(sent)).expect("served on a full disk");
        sent += 1;
    }
    // Free space: the writer tries a new file at the next flush period and logs again.
    disk.capacity.store(u64::MAX, Ordering::SeqCst);
    std::thread::sleep(Duration::from_millis(200));
    for _ in 0..200 {
        c.solve(wrench(sent))
            .expect("served after the disk recovered");
        sent += 1;
    }
    c.unregister().unwrap();
    sent += 1;
    stop.stop();
    let summary = server.join().unwrap().unwrap();
    let log = summary.log.unwrap();
    eprintln!("{log:?}");
    assert_eq!(summary.requests, sent);
    assert!(log.dropped_write_error > 0, "{log:?}");
    assert_eq!(
        log.dropped,
        log.dropped_write_error + log.dropped_queue_full
    );
    assert_eq!(
        log.records + log.dropped,
        sent,
        "every record is logged or counted"
    );
    let e = log.first_error.as_deref().unwrap();
    assert!(
        e.contains(".mcap") && e.contains("No space left on device"),
        "{e}"
    );
    assert!(
        log.files.len() >= 2,
        "the first file (with the records flushed before the failure) and a new one: {:?}",
        log.files
    );
    for f in &log.files {
        assert!(f.exists(), "{f:?} listed but missing");
    }
    // The files hold at least what the summary says, never less, and never more than sent.
    let readable = readable_requests(&log.files);
    assert!(
        readable >= log.records && readable <= sent,
        "readable {readable}, counted {}, sent {sent}",
        log.records
    );
    assert!(log.records > 0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_log_on_dev_full_counts_every_record_lost() {
    let (service, dir) = unique("devfull");
    std::fs::create_dir_all(&dir).unwrap();
    let opener: Opener = Arc::new(|_: &Path| {
        Ok(
            Box::new(std::fs::OpenOptions::new().write(true).open("/dev/full")?)
                as Box<dyn LogSink>,
        )
    });
    let mut d = fopd::Daemon::new(Config {
        service: service.clone(),
        mode: ServerMode::Event,
        log_dir: Some(dir.clone()),
        flush_ms: 20,
        ..Config::default()
    })
    .unwrap()
    .with_log_opener(opener);
    let stop = d.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    d.notify_ready(tx);
    let server = std::thread::spawn(move || d.run());
    rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
    let mut c = client(&service);
    for k in 0..100 {
        c.solve(wrench(k))
            .expect("served although nothing can be logged");
    }
    c.unregister().unwrap();
    stop.stop();
    let summary = server.join().unwrap().unwrap();
    let log = summary.log.unwrap();
    assert_eq!(summary.requests, 102);
    assert_eq!(log.records, 0, "{log:?}");
    assert_eq!(log.dropped, 102, "{log:?}");
    assert!(log.write_failures >= 1);
    assert!(log.files.is_empty(), "files without records are removed");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The real thing: the `fopd` binary logging onto a 200 kB tmpfs. The volume is part
/// filled by a filler file; once the daemon reports the write error, the filler is removed
/// so the retry on a new file succeeds.
#[test]
fn a_full_tmpfs_is_reported_at_once_counted_and_survived() {
    let (service, dir) = unique("tmpfs");
    std::fs::create_dir_all(&dir).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=200k", "tmpfs"])
        .arg(&dir)
        .output();
    match mounted {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            eprintln!(
                "SKIPPED a_full_tmpfs_is_reported_at_once_counted_and_survived: cannot mount a tmpfs here ({}); the simulated and /dev/full disks still run",
                String::from_utf8_lossy(&o.stderr).trim()
            );
            return;
        }
        Err(e) => {
            eprintln!(
                "SKIPPED a_full_tmpfs_is_reported_at_once_counted_and_survived: no mount command ({e})"
            );
            return;
        }
    }
    struct Unmount(PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(&self.0).status();
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    let _unmount = Unmount(dir.clone());
    let filler = dir.join("filler");
    std::fs::write(&filler, vec![0u8; 64 * 1024]).unwrap();
    let logs = dir.join("logs");
    let mut d = DaemonProcess::spawn(&service, &logs, &["--mode", "event", "--flush-ms", "10"]);
    let mut c = client(&service);
    let mut sent = 1u64;
    let t = Instant::now();
    let reported = loop {
        c.solve(wrench(sent)).expect("served while the disk fills");
        // A controller's pace, so that several flushes succeed before the disk is full.
        std::thread::sleep(Duration::from_micros(300));
        sent += 1;
        let lines = d.stderr_lines();
        if let Some(l) = lines.iter().find(|l| l.contains("log write failed")) {
            break l.clone();
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "no write error reported: {lines:?}"
        );
    };
    assert!(
        reported.contains(logs.to_str().unwrap()) && reported.contains("No space left on device"),
        "{reported}"
    );
    for _ in 0..200 {
        c.solve(wrench(sent)).expect("served on a full disk");
        sent += 1;
    }
    std::fs::remove_file(&filler).unwrap();
    let t = Instant::now();
    while !d.stderr_lines().iter().any(|l| l.contains("logging again")) {
        assert!(t.elapsed() < Duration::from_secs(10), "never logged again");
        c.solve(wrench(sent)).unwrap();
        sent += 1;
    }
    for _ in 0..100 {
        c.solve(wrench(sent)).unwrap();
        sent += 1;
    }
    c.unregister().unwrap();
    sent += 1;
    let (status, out) = d.signal_and_wait(libc::SIGTERM);
    assert_eq!(status.code(), Some(3), "records were lost: exit 3 ({out})");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let log = &summary["log"];
    let (records, dropped) = (
        log["records"].as_u64().unwrap(),
        log["dropped"].as_u64().unwrap(),
    );
    assert_eq!(summary["requests"].as_u64(), Some(sent));
    assert!(
        log["dropped_write_error"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert_eq!(records + dropped, sent, "{summary}");
    let lines = d.stderr_lines();
    assert!(
        lines
            .iter()
            .any(|l| l.contains(&format!("{dropped} of {sent} log records were lost"))),
        "{lines:?}"
    );
    let files: Vec<PathBuf> = log["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| PathBuf::from(f.as_str().unwrap()))
        .collect();
    let readable = readable_requests(&files);
    assert!(
        readable >= records && readable <= sent,
        "readable {readable}, {summary}"
    );
    assert!(
        readable > 0,
        "records written before the disk filled are readable"
    );
}
