//! Helpers shared by the fopd integration tests.
#![allow(dead_code)]

pub mod trace;

use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use fopd::{Config, Daemon, RunSummary, ServerMode, StopHandle};

/// A service prefix and log dir unique to this test process and name, so tests run in parallel.
pub fn unique(name: &str) -> (String, PathBuf) {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos();
    let service = format!("fopd-test/{}-{}-{}", name, std::process::id(), nonce);
    let dir = std::env::temp_dir().join(format!(
        "fopd-test-{}-{}-{}",
        name,
        std::process::id(),
        nonce
    ));
    (service, dir)
}

/// An in-process daemon on its own thread.
pub struct TestDaemon {
    pub stop: StopHandle,
    pub thread: Option<JoinHandle<Result<RunSummary, fopd::ServerError>>>,
    pub service: String,
    pub dir: PathBuf,
}

impl TestDaemon {
    pub fn start(name: &str, mode: ServerMode) -> TestDaemon {
        let (service, dir) = unique(name);
        let cfg = Config {
            service: service.clone(),
            mode,
            log_dir: Some(dir.clone()),
            flush_ms: 100,
            ..Config::default()
        };
        Self::start_with(cfg)
    }

    pub fn start_with(cfg: Config) -> TestDaemon {
        let service = cfg.service.clone();
        let dir = cfg.log_dir.clone().unwrap_or_default();
        let mut d = Daemon::new(cfg).unwrap();
        let stop = d.stop_handle();
        let (tx, rx) = mpsc::channel();
        d.notify_ready(tx);
        let thread = std::thread::spawn(move || d.run());
        rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
        TestDaemon {
            stop,
            thread: Some(thread),
            service,
            dir,
        }
    }

    pub fn finish(mut self) -> RunSummary {
        self.stop.stop();
        self.thread.take().unwrap().join().unwrap().unwrap()
    }
}

impl Drop for TestDaemon {
    fn drop(&mut self) {
        self.stop.stop();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Two opposed fingers plus a thumb under a small box; holds gravity with mu = 0.5.
pub fn grasp() -> fop::Problem {
    fop::Problem {
        contacts: vec![
            fop::Contact::point([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([0.0, 0.05, 0.0], [0.0, -1.0, 0.0], 0.5),
        ],
        wrench: [0.0, 0.0, -9.81, 0.0, 0.0, 0.0],
        objective: fop::Objective::MaxForce,
    }
}

/// Residual of Σ_i (f_i, p_i × f_i + m_i) + w (should be ~0 for balancing forces).
pub fn balance_residual(p: &fop::Problem, forces: &[[f64; 6]], w: [f64; 6]) -> f64 {
    let mut r = w;
    for (c, f) in p.contacts.iter().zip(forces) {
        let x = c.position;
        r[0] += f[0];
        r[1] += f[1];
        r[2] += f[2];
        r[3] += x[1] * f[2] - x[2] * f[1] + f[3];
        r[4] += x[2] * f[0] - x[0] * f[2] + f[4];
        r[5] += x[0] * f[1] - x[1] * f[0] + f[5];
    }
    r.iter().map(|v| v.abs()).fold(0.0, f64::max)
}

/// All `.mcap` files in a directory, sorted.
pub fn mcap_files(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|it| {
            it.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// A daemon in its own process (the `fopd` binary), for crash and signal tests.
pub struct DaemonProcess {
    pub child: Option<std::process::Child>,
    pub service: String,
    pub dir: PathBuf,
    /// Every stderr line so far, with the time it was read.
    pub stderr: std::sync::Arc<std::sync::Mutex<Vec<(std::time::Instant, String)>>>,
}

impl DaemonProcess {
    pub fn spawn(service: &str, dir: &std::path::Path, extra: &[&str]) -> DaemonProcess {
        Self::spawn_limited(service, dir, extra, None)
    }

    /// Like [`spawn`](Self::spawn), with at most `nofile` open descriptors (RLIMIT_NOFILE,
    /// soft and hard, set in the child before it runs fopd).
    pub fn spawn_limited(
        service: &str,
        dir: &std::path::Path,
        extra: &[&str],
        nofile: Option<u64>,
    ) -> DaemonProcess {
        use std::io::BufRead;
        use std::os::unix::process::CommandExt;
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_fopd"));
        cmd.args(["run", "--service", service, "--log-dir"])
            .arg(dir)
            .args(extra)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        if let Some(n) = nofile {
            // SAFETY: setrlimit is async-signal-safe; it runs in the child between fork and
            // exec and touches nothing else.
            unsafe {
                cmd.pre_exec(move || {
                    let lim = libc::rlimit {
                        rlim_cur: n,
                        rlim_max: n,
                    };
                    if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        let mut child = cmd.spawn().expect("spawn fopd");
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = mpsc::channel();
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr)
                .lines()
                .map_while(Result::ok)
            {
                if line.contains("serving") {
                    let _ = tx.send(());
                }
                eprintln!("[fopd] {line}");
                sink.lock().unwrap().push((std::time::Instant::now(), line));
            }
        });
        rx.recv_timeout(Duration::from_secs(30))
            .expect("fopd did not start");
        DaemonProcess {
            child: Some(child),
            service: service.to_string(),
            dir: dir.to_path_buf(),
            stderr: lines,
        }
    }

    /// The stderr lines read so far.
    pub fn stderr_lines(&self) -> Vec<String> {
        self.stderr
            .lock()
            .unwrap()
            .iter()
            .map(|(_, l)| l.clone())
            .collect()
    }

    pub fn pid(&self) -> i32 {
        self.child.as_ref().unwrap().id() as i32
    }

    /// Sends a signal and waits; returns the daemon's stdout (its JSON summary).
    pub fn signal_and_wait(&mut self, sig: i32) -> (std::process::ExitStatus, String) {
        // SAFETY: plain kill(2) on our own child.
        unsafe {
            libc::kill(self.pid(), sig);
        }
        let out = self.child.take().unwrap().wait_with_output().unwrap();
        (
            out.status,
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    }
}

impl Drop for DaemonProcess {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
