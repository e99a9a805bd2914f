//! Daemon configuration: defaults, TOML file, command-line overrides.
//!
//! Every field has a default so `fopd` runs with no configuration at all; a TOML file may
//! set any subset (unknown keys are rejected so typos are not silently ignored).
//!
//! [`Config::validate`] checks every key, however it was set (default, TOML or flag), before
//! the daemon starts: the solver defaults with the library's own `fop::Settings::validate`
//! (so a default every register would inherit cannot be one the solver rejects), everything
//! else against an explicit range. A bad value stops the daemon with a message naming the
//! key, its flag and the range.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::msg::MAX_CONTACTS;

/// Default of [`Config::newton_step_cap`]: the library's default step limit.
pub const DEFAULT_NEWTON_STEP_CAP: u32 = 200;
/// Largest accepted [`Config::newton_step_cap`].
pub const MAX_NEWTON_STEP_CAP: u32 = 10_000;
/// Largest accepted [`Config::queue_capacity`]: each entry holds a request and a response
/// (about 5.6 KiB), so this is about 360 MiB of queue.
pub const MAX_QUEUE_CAPACITY: usize = 65_536;
/// Largest accepted [`Config::flush_ms`] and retry period: a minute.
pub const MAX_FLUSH_MS: u64 = 60_000;
/// Largest accepted [`Config::max_file_bytes`]: 64 GiB.
pub const MAX_FILE_BYTES: u64 = 64 << 30;
/// Longest accepted path (`log_dir`, `ipc_root`, `foxglove_token_file`), in bytes.
pub const MAX_PATH_BYTES: usize = 4096;
/// Longest iceoryx2 root path, in bytes (iceoryx2's path capacity, with room for its own
/// file names below it).
pub const MAX_IPC_ROOT_BYTES: usize = 128;
/// Default of [`Config::log_mode`]: the owner reads and writes, the group reads.
pub const DEFAULT_LOG_MODE: u32 = 0o640;

/// How the server thread waits for requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ServerMode {
    /// Spin on the request queue: lowest latency, one core fully used.
    #[default]
    Busy,
    /// Sleep on an iceoryx2 event that clients trigger after each request: no spinning.
    Event,
}

impl ServerMode {
    /// Wire code sent back in every response.
    pub fn code(self) -> u32 {
        match self {
            ServerMode::Busy => 0,
            ServerMode::Event => 1,
        }
    }

    /// Parses `busy` / `event`.
    pub fn from_name(s: &str) -> Option<ServerMode> {
        match s {
            "busy" => Some(ServerMode::Busy),
            "event" => Some(ServerMode::Event),
            _ => None,
        }
    }
}

/// All daemon settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// iceoryx2 service name prefix; the request-response service is `<service>/rpc`.
    pub service: String,
    /// Server wait mode.
    pub mode: ServerMode,
    /// Maximum number of simultaneously registered clients.
    pub max_clients: usize,
    /// Maximum contacts per grasp (at most the wire capacity, 32).
    pub max_contacts: usize,
    /// Default relative tolerance for clients that send 0.
    pub rel_tol: f64,
    /// Default absolute tolerance for clients that send 0.
    pub abs_tol: f64,
    /// Default Newton step limit for clients that send 0.
    pub max_newton_steps: u32,
    /// Most Newton steps a client may ask for per solve; a register asking for more is
    /// rejected. This bounds the work of one request (see `fopd::server`).
    pub newton_step_cap: u32,
    /// Directory for MCAP logs; logging is off if `None`.
    pub log_dir: Option<PathBuf>,
    /// Rotate the MCAP file when it exceeds this many bytes (checked at each flush).
    pub max_file_bytes: u64,
    /// End the current MCAP chunk (write its index) and log the writer statistics this
    /// often; also the retry period after a write error. Records reach the OS within about
    /// a millisecond whatever this is (see `fopd::log::writer`).
    pub flush_ms: u64,
    /// `fdatasync` the log file this often, on a thread of its own (0 = never: the OS
    /// writes its cache back when it chooses). A power loss costs at most the records
    /// answered in the last `fsync_ms` plus one `fdatasync` (see `fopd::log::fsync`).
    pub fsync_ms: u64,
    /// Capacity of the lock-free record queue between the server and the writer thread.
    pub queue_capacity: usize,
    /// Minimum log-time spacing of `foxglove.SceneUpdate` messages per session (0 = every response).
    pub scene_period_ms: u64,
    /// Pin the server thread to this CPU.
    pub server_cpu: Option<usize>,
    /// Pin the MCAP writer thread to this CPU.
    pub writer_cpu: Option<usize>,
    /// Run the MCAP writer thread in the `SCHED_FIFO` real-time class at this priority
    /// (1..=99; 0 = normal scheduling). It then runs as soon as it wakes, so records reach
    /// the OS within about a millisecond of their answer even when every CPU is busy. At
    /// the lowest priority, 1 (the default), it is ahead of normal threads only: it works in
    /// short bursts and sleeps, and never waits for the server thread. Needs `CAP_SYS_NICE`
    /// or `RLIMIT_RTPRIO`; without them fopd says so once and runs the writer normally.
    pub writer_rt_priority: u8,
    /// Serve the log's topics live over the Foxglove WebSocket protocol on this port
    /// (0 picks a free port); off if `None`. Fed by the MCAP writer thread, so it needs
    /// logging on (see `fopd::live`).
    pub foxglove_ws: Option<u16>,
    /// Address the live Foxglove server binds to: loopback unless you mean otherwise (the
    /// daemon warns on stderr when it is not loopback).
    pub foxglove_host: String,
    /// Most viewers connected to the live view at once (1..=64); one more gets HTTP 503.
    pub foxglove_max_viewers: usize,
    /// A file holding the access token viewers must present (`ws://HOST:PORT/?token=…`):
    /// 16 to 256 characters of `A-Z a-z 0-9 . _ ~ -`, the file readable by its owner only.
    /// Without it, anyone who can connect to the port may view.
    pub foxglove_token_file: Option<PathBuf>,
    /// Time a viewer connection has to complete its handshake, in ms (100..=60000).
    pub foxglove_handshake_ms: u64,
    /// A viewer that answers no ping for this long is dropped, in ms (1000..=3600000).
    pub foxglove_idle_ms: u64,
    /// Mode of new log files (an octal number, e.g. `0o640` in TOML, `640` as a flag): the
    /// owner must read and write them, nobody may execute them. A log directory fopd creates
    /// gets the matching directory mode (0750 for 0640).
    pub log_mode: u32,
    /// The iceoryx2 root directory (default: iceoryx2's own, `/tmp/iceoryx2/`); clients must
    /// use the same. fopd refuses one owned by another non-root user or writable by group or
    /// others (see `fopd::access`).
    pub ipc_root: Option<PathBuf>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            service: "fopd".to_string(),
            mode: ServerMode::Busy,
            max_clients: 16,
            max_contacts: MAX_CONTACTS,
            rel_tol: fop::Settings::default().rel_tol,
            abs_tol: fop::Settings::default().abs_tol,
            max_newton_steps: fop::Settings::default().max_newton_steps,
            newton_step_cap: DEFAULT_NEWTON_STEP_CAP,
            log_dir: Some(PathBuf::from("fopd-logs")),
            max_file_bytes: 512 * 1024 * 1024,
            flush_ms: 500,
            fsync_ms: 1000,
            queue_capacity: 16384,
            scene_period_ms: 20,
            server_cpu: None,
            writer_cpu: None,
            writer_rt_priority: 1,
            foxglove_ws: None,
            foxglove_host: "127.0.0.1".to_string(),
            foxglove_max_viewers: 4,
            foxglove_token_file: None,
            foxglove_handshake_ms: 5000,
            foxglove_idle_ms: 30_000,
            log_mode: DEFAULT_LOG_MODE,
            ipc_root: None,
        }
    }
}

/// A configuration problem, naming the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// File.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The file is not valid TOML for [`Config`].
    #[error("invalid config {path}: {message}")]
    Parse {
        /// File.
        path: PathBuf,
        /// Parser message (names the key).
        message: String,
    },
    /// A value is out of range.
    #[error("config key `{key}` (--{}): {reason}", key.replace('_', "-"))]
    Value {
        /// Key.
        key: &'static str,
        /// Why.
        reason: String,
    },
}

impl Config {
    /// Reads a TOML file; missing keys keep their defaults.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let cfg: Config = toml::from_str(&text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every key (see the module docs).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, reason: String| Err(ConfigError::Value { key, reason });
        if self.service.is_empty() || self.service.len() > 200 {
            return bad("service", "must be 1..=200 characters".into());
        }
        if self.max_clients == 0 || self.max_clients > 1024 {
            return bad(
                "max_clients",
                format!("must be in 1..=1024, got {}", self.max_clients),
            );
        }
        if self.max_contacts == 0 || self.max_contacts > MAX_CONTACTS {
            return bad(
                "max_contacts",
                format!(
                    "must be in 1..=32 (the wire capacity), got {}",
                    self.max_contacts
                ),
            );
        }
        // The defaults every register that sends 0 inherits: the library's own check.
        let defaults = fop::Settings {
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol,
            max_newton_steps: self.max_newton_steps,
            ..fop::Settings::default()
        };
        if let Err(e) = defaults.validate() {
            let key = ["rel_tol", "abs_tol", "max_newton_steps"]
                .into_iter()
                .find(|k| e.reason.starts_with(k))
                .unwrap_or("rel_tol");
            return bad(key, format!("{} (the library's range)", e.reason));
        }
        if self.newton_step_cap == 0 || self.newton_step_cap > MAX_NEWTON_STEP_CAP {
            return bad(
                "newton_step_cap",
                format!("must be in 1..=10000, got {}", self.newton_step_cap),
            );
        }
        if self.max_newton_steps > self.newton_step_cap {
            return bad(
                "max_newton_steps",
                format!(
                    "must be in 1..=newton_step_cap ({}), got {}",
                    self.newton_step_cap, self.max_newton_steps
                ),
            );
        }
        if !(16..=MAX_QUEUE_CAPACITY).contains(&self.queue_capacity) {
            return bad(
                "queue_capacity",
                format!(
                    "must be in 16..={MAX_QUEUE_CAPACITY} (about 5.6 KiB per entry), got {}",
                    self.queue_capacity
                ),
            );
        }
        if !(1..=MAX_FLUSH_MS).contains(&self.flush_ms) {
            return bad(
                "flush_ms",
                format!("must be in 1..={MAX_FLUSH_MS}, got {}", self.flush_ms),
            );
        }
        if self.writer_rt_priority > 99 {
            return bad(
                "writer_rt_priority",
                format!(
                    "must be in 0..=99 (0 = normal scheduling), got {}",
                    self.writer_rt_priority
                ),
            );
        }
        if self.fsync_ms > MAX_FLUSH_MS {
            return bad(
                "fsync_ms",
                format!(
                    "must be in 0..={MAX_FLUSH_MS} (0 = never), got {}",
                    self.fsync_ms
                ),
            );
        }
        if !(16 * 1024..=MAX_FILE_BYTES).contains(&self.max_file_bytes) {
            return bad(
                "max_file_bytes",
                format!(
                    "must be in 16384..={MAX_FILE_BYTES}, got {}",
                    self.max_file_bytes
                ),
            );
        }
        if self.scene_period_ms > MAX_FLUSH_MS {
            return bad(
                "scene_period_ms",
                format!(
                    "must be in 0..={MAX_FLUSH_MS}, got {}",
                    self.scene_period_ms
                ),
            );
        }
        let cpus = configured_cpus();
        for (key, cpu) in [
            ("server_cpu", self.server_cpu),
            ("writer_cpu", self.writer_cpu),
        ] {
            if let Some(c) = cpu
                && c >= cpus
            {
                return bad(
                    key,
                    format!(
                        "CPU {c} does not exist (this machine has CPUs 0..={})",
                        cpus - 1
                    ),
                );
            }
        }
        if let Some(dir) = &self.log_dir {
            check_path("log_dir", dir, MAX_PATH_BYTES).map_err(|reason| ConfigError::Value {
                key: "log_dir",
                reason: format!("{reason} (to turn logging off, leave it out or use --no-log)"),
            })?;
        }
        if self.log_mode & 0o600 != 0o600 || self.log_mode & !0o666 != 0 {
            return bad(
                "log_mode",
                format!(
                    "must include owner read and write (0o600) and no bits beyond 0o666, got {:#o}",
                    self.log_mode
                ),
            );
        }
        if let Some(root) = &self.ipc_root {
            check_path("ipc_root", root, MAX_IPC_ROOT_BYTES).map_err(|reason| {
                ConfigError::Value {
                    key: "ipc_root",
                    reason,
                }
            })?;
            if !root.is_absolute() {
                return bad(
                    "ipc_root",
                    format!("must be an absolute path, got {}", root.display()),
                );
            }
        }
        if self.foxglove_ws.is_some() && self.log_dir.is_none() {
            return bad(
                "foxglove_ws",
                "needs logging on (the MCAP writer thread feeds the live view); set log_dir".into(),
            );
        }
        if self.foxglove_host.is_empty() || self.foxglove_host.len() > 255 {
            return bad("foxglove_host", "must be 1..=255 characters".into());
        }
        if !(1..=64).contains(&self.foxglove_max_viewers) {
            return bad(
                "foxglove_max_viewers",
                format!("must be in 1..=64, got {}", self.foxglove_max_viewers),
            );
        }
        if !(100..=60_000).contains(&self.foxglove_handshake_ms) {
            return bad(
                "foxglove_handshake_ms",
                format!("must be in 100..=60000, got {}", self.foxglove_handshake_ms),
            );
        }
        if !(1000..=3_600_000).contains(&self.foxglove_idle_ms) {
            return bad(
                "foxglove_idle_ms",
                format!("must be in 1000..=3600000, got {}", self.foxglove_idle_ms),
            );
        }
        if let Some(f) = &self.foxglove_token_file {
            check_path("foxglove_token_file", f, MAX_PATH_BYTES).map_err(|reason| {
                ConfigError::Value {
                    key: "foxglove_token_file",
                    reason,
                }
            })?;
        }
        Ok(())
    }

    /// The limits requests are checked against (`fop_log::check`).
    pub fn limits(&self) -> fop_log::check::Limits {
        fop_log::check::Limits {
            max_contacts: self.max_contacts,
            newton_step_cap: self.newton_step_cap,
            rel_tol: self.rel_tol,
            abs_tol: self.abs_tol,
            max_newton_steps: self.max_newton_steps,
        }
    }

    /// The live view's options (reads and checks the token file), if `foxglove_ws` is on.
    pub fn live_options(&self) -> Result<Option<crate::live::LiveOptions>, ConfigError> {
        let Some(port) = self.foxglove_ws else {
            return Ok(None);
        };
        let token = match &self.foxglove_token_file {
            Some(path) => Some(read_token(path)?),
            None => None,
        };
        Ok(Some(crate::live::LiveOptions {
            host: self.foxglove_host.clone(),
            port,
            max_viewers: self.foxglove_max_viewers,
            token,
            handshake_timeout: std::time::Duration::from_millis(self.foxglove_handshake_ms),
            idle_timeout: std::time::Duration::from_millis(self.foxglove_idle_ms),
        }))
    }

    /// Name of the request-response service.
    pub fn rpc_service(&self) -> String {
        rpc_service_name(&self.service)
    }
}

/// `<prefix>/rpc`.
pub fn rpc_service_name(prefix: &str) -> String {
    format!("{prefix}/rpc")
}

/// `<prefix>/wake`: clients notify it after each request; an event-mode server sleeps on it.
pub fn wake_service_name(prefix: &str) -> String {
    format!("{prefix}/wake")
}

/// `<prefix>/client/<id>`: the server notifies it after each response to a client that asked.
pub fn client_event_name(prefix: &str, client_id: u128) -> String {
    format!("{prefix}/client/{client_id:032x}")
}

/// A path key: not empty, no NUL byte, at most `max` bytes.
fn check_path(key: &str, p: &Path, max: usize) -> Result<(), String> {
    use std::os::unix::ffi::OsStrExt;
    let b = p.as_os_str().as_bytes();
    if b.is_empty() {
        return Err(format!("{key}: must not be empty"));
    }
    if b.contains(&0) {
        return Err(format!("{key}: must not contain a NUL byte"));
    }
    if b.len() > max {
        return Err(format!(
            "{key}: must be at most {max} bytes, got {}",
            b.len()
        ));
    }
    Ok(())
}

/// The CPUs the system has (configured, online or not).
pub fn configured_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
    let set_size = 8 * std::mem::size_of::<libc::cpu_set_t>();
    usize::try_from(n).map_or(1, |n| n.clamp(1, set_size))
}

/// Reads the live view's access token: the file must be readable by its owner only and hold
/// 16..=256 characters of `A-Z a-z 0-9 . _ ~ -` (surrounding white space is ignored).
pub fn read_token(path: &Path) -> Result<String, ConfigError> {
    use std::os::unix::fs::PermissionsExt;
    let bad = |reason: String| ConfigError::Value {
        key: "foxglove_token_file",
        reason: format!("{}: {reason}", path.display()),
    };
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if meta.permissions().mode() & 0o077 != 0 {
        return Err(bad(format!(
            "is accessible to group or others (mode {:#o}); chmod 600 it",
            meta.permissions().mode() & 0o777
        )));
    }
    if meta.len() > 4096 {
        return Err(bad("is longer than 4096 bytes".into()));
    }
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let token = text.trim();
    let ok_char = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '~' | '-');
    if !(16..=256).contains(&token.len()) || !token.chars().all(ok_char) {
        return Err(bad(
            "must hold one token of 16 to 256 characters of A-Z a-z 0-9 . _ ~ -".into(),
        ));
    }
    Ok(token.to_string())
}

/// Pins the calling thread to `cpu` (Linux `sched_setaffinity`).
pub fn pin_current_thread(cpu: usize) -> std::io::Result<()> {
    // SAFETY: cpu_set_t is plain data; CPU_SET bounds-checks against the set size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if cpu >= 8 * std::mem::size_of::<libc::cpu_set_t>() {
            return Err(std::io::Error::from(std::io::ErrorKind::InvalidInput));
        }
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Puts the calling thread in the `SCHED_FIFO` real-time class at `priority` (1..=99): it
/// then runs as soon as it wakes, ahead of every normal thread. Needs `CAP_SYS_NICE` or an
/// `RLIMIT_RTPRIO` of at least `priority`; the error says which is missing.
pub fn set_realtime_priority(priority: u8) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: sched_setscheduler on the calling thread (pid 0) with a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_toml_is_the_default() {
        let c: Config = toml::from_str("").unwrap();
        assert_eq!(c, Config::default());
        c.validate().unwrap();
    }

    #[test]
    fn partial_toml_overrides_and_unknown_keys_fail() {
        let c: Config = toml::from_str("mode = \"event\"\nmax_clients = 4\n").unwrap();
        assert_eq!(c.mode, ServerMode::Event);
        assert_eq!(c.max_clients, 4);
        assert!(toml::from_str::<Config>("max_clint = 4").is_err());
    }

    #[test]
    fn the_sample_config_shows_every_default() {
        let text = include_str!("../fopd.sample.toml");
        let c: Config = toml::from_str(text).unwrap();
        assert_eq!(c, Config::default());
        // Every key is in the sample (the optional CPU pins as comments).
        let all = toml::to_string(&Config {
            server_cpu: Some(0),
            writer_cpu: Some(0),
            foxglove_ws: Some(8765),
            foxglove_token_file: Some("/x".into()),
            ipc_root: Some("/x".into()),
            ..Config::default()
        })
        .unwrap();
        for line in all.lines() {
            let key = line.split(" = ").next().unwrap();
            assert!(
                text.lines()
                    .any(|l| l.trim_start_matches("# ").starts_with(&format!("{key} = "))),
                "key {key} missing from fopd.sample.toml"
            );
        }
    }

    #[test]
    fn the_step_budget_is_capped() {
        let c = Config {
            max_newton_steps: 300,
            ..Config::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("max_newton_steps"), "{e}");
        let c = Config {
            newton_step_cap: 0,
            ..Config::default()
        };
        assert!(c.validate().is_err());
    }

    fn rejected(c: Config) -> String {
        c.validate().unwrap_err().to_string()
    }

    /// Issue 19 failure 3: the daemon started with defaults every register then failed on.
    #[test]
    fn solver_defaults_pass_the_librarys_own_check() {
        for rel_tol in [0.9, 1.0, 1e-12, 1e308, 0.0, f64::NAN] {
            let e = rejected(Config {
                rel_tol,
                ..Config::default()
            });
            assert!(e.contains("`rel_tol`") && e.contains("[1e-10, 0.5]"), "{e}");
        }
        for abs_tol in [0.0, 1e308, -1.0, f64::INFINITY] {
            let e = rejected(Config {
                abs_tol,
                ..Config::default()
            });
            assert!(
                e.contains("`abs_tol` (--abs-tol)") && e.contains("1e-3"),
                "{e}"
            );
        }
        let e = rejected(Config {
            max_newton_steps: 0,
            ..Config::default()
        });
        assert!(e.contains("max_newton_steps"), "{e}");
        // The same values from TOML.
        let c: Config = toml::from_str("rel_tol = 0.9").unwrap();
        assert!(c.validate().is_err());
    }

    /// Issue 19 failure 4: sizes without a bound.
    #[test]
    fn sizes_and_periods_are_bounded() {
        for q in [100_000, 100_000_000, usize::MAX, 15] {
            let e = rejected(Config {
                queue_capacity: q,
                ..Config::default()
            });
            assert!(
                e.contains("queue_capacity") && e.contains("16..=65536"),
                "{e}"
            );
        }
        for f in [0, u64::MAX, MAX_FLUSH_MS + 1] {
            let e = rejected(Config {
                flush_ms: f,
                ..Config::default()
            });
            assert!(e.contains("flush_ms") && e.contains("1..=60000"), "{e}");
        }
        for f in [u64::MAX, MAX_FLUSH_MS + 1] {
            let e = rejected(Config {
                fsync_ms: f,
                ..Config::default()
            });
            assert!(e.contains("fsync_ms") && e.contains("0..=60000"), "{e}");
        }
        Config {
            fsync_ms: 0,
            ..Config::default()
        }
        .validate()
        .expect("fsync_ms = 0 turns the fsync thread off");
        let e = rejected(Config {
            writer_rt_priority: 100,
            ..Config::default()
        });
        assert!(
            e.contains("writer_rt_priority") && e.contains("0..=99"),
            "{e}"
        );
        let e = rejected(Config {
            max_file_bytes: u64::MAX,
            ..Config::default()
        });
        assert!(e.contains("max_file_bytes"), "{e}");
        let e = rejected(Config {
            scene_period_ms: u64::MAX,
            ..Config::default()
        });
        assert!(e.contains("scene_period_ms"), "{e}");
        for v in [0, 65, usize::MAX] {
            let e = rejected(Config {
                foxglove_max_viewers: v,
                ..Config::default()
            });
            assert!(e.contains("foxglove_max_viewers"), "{e}");
        }
    }

    /// Issue 19 failure 8: `writer_cpu` was ignored silently, `log_dir = ""` logged into the
    /// current directory.
    #[test]
    fn cpus_and_paths_are_checked() {
        let cpus = configured_cpus();
        for key in ["server_cpu", "writer_cpu"] {
            let mut c = Config::default();
            let bad = Some(cpus + 7);
            if key == "server_cpu" {
                c.server_cpu = bad;
            } else {
                c.writer_cpu = bad;
            }
            let e = rejected(c);
            assert!(e.contains(key) && e.contains("does not exist"), "{e}");
        }
        let c: Config = toml::from_str("log_dir = \"\"").unwrap();
        let e = rejected(c);
        assert!(e.contains("log_dir") && e.contains("empty"), "{e}");
        let e = rejected(Config {
            ipc_root: Some("relative/dir".into()),
            ..Config::default()
        });
        assert!(e.contains("ipc_root") && e.contains("absolute"), "{e}");
        for mode in [0o400, 0o755, 0o4640, 0o200] {
            let e = rejected(Config {
                log_mode: mode,
                ..Config::default()
            });
            assert!(e.contains("log_mode"), "{e}");
        }
        let c: Config = toml::from_str("log_mode = 0o600").unwrap();
        assert_eq!(c.log_mode, 0o600);
        c.validate().unwrap();
    }

    #[test]
    fn the_token_file_must_be_private_and_well_formed() {
        use std::os::unix::fs::PermissionsExt;
        let path = std::env::temp_dir().join(format!("fopd-token-test-{}", std::process::id()));
        std::fs::write(&path, "0123456789abcdef-token\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = read_token(&path).unwrap_err().to_string();
        assert!(e.contains("chmod 600"), "{e}");
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(read_token(&path).unwrap(), "0123456789abcdef-token");
        std::fs::write(&path, "short").unwrap();
        assert!(read_token(&path).is_err());
        std::fs::write(&path, "has spaces in the middle of it").unwrap();
        assert!(read_token(&path).is_err());
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn out_of_range_values_name_the_key() {
        let c = Config {
            max_contacts: 33,
            ..Config::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("max_contacts"), "{e}");
    }
}
