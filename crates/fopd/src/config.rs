//! Daemon configuration: defaults, TOML file, command-line overrides.
//!
//! Every field has a default so `fopd` runs with no configuration at all; a TOML file may
//! set any subset (unknown keys are rejected so typos are not silently ignored).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::msg::MAX_CONTACTS;

/// Default of [`Config::newton_step_cap`]: the library's default step limit.
pub const DEFAULT_NEWTON_STEP_CAP: u32 = 200;
/// Largest accepted [`Config::newton_step_cap`].
pub const MAX_NEWTON_STEP_CAP: u32 = 10_000;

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
    /// Finish the current MCAP chunk and flush the file this often (crash-safety horizon).
    pub flush_ms: u64,
    /// Capacity of the lock-free record queue between the server and the writer thread.
    pub queue_capacity: usize,
    /// Minimum log-time spacing of `foxglove.SceneUpdate` messages per session (0 = every response).
    pub scene_period_ms: u64,
    /// Pin the server thread to this CPU.
    pub server_cpu: Option<usize>,
    /// Pin the MCAP writer thread to this CPU.
    pub writer_cpu: Option<usize>,
    /// Serve the log's topics live over the Foxglove WebSocket protocol on this port
    /// (0 picks a free port); off if `None`. Fed by the MCAP writer thread, so it needs
    /// logging on (see `fopd::live`).
    pub foxglove_ws: Option<u16>,
    /// Address the live Foxglove server binds to: loopback unless you mean otherwise.
    pub foxglove_host: String,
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
            queue_capacity: 16384,
            scene_period_ms: 20,
            server_cpu: None,
            writer_cpu: None,
            foxglove_ws: None,
            foxglove_host: "127.0.0.1".to_string(),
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
    #[error("config key `{key}`: {reason}")]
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

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, reason: &str| {
            Err(ConfigError::Value {
                key,
                reason: reason.to_string(),
            })
        };
        if self.service.is_empty() || self.service.len() > 200 {
            return bad("service", "must be 1..200 characters");
        }
        if self.max_clients == 0 || self.max_clients > 1024 {
            return bad("max_clients", "must be in 1..=1024");
        }
        if self.max_contacts == 0 || self.max_contacts > MAX_CONTACTS {
            return bad("max_contacts", "must be in 1..=32 (the wire capacity)");
        }
        if !(self.rel_tol.is_finite() && self.rel_tol > 0.0) {
            return bad("rel_tol", "must be positive and finite");
        }
        if !(self.abs_tol.is_finite() && self.abs_tol >= 0.0) {
            return bad("abs_tol", "must be non-negative and finite");
        }
        if self.newton_step_cap == 0 || self.newton_step_cap > MAX_NEWTON_STEP_CAP {
            return bad("newton_step_cap", "must be in 1..=10000");
        }
        if self.max_newton_steps == 0 || self.max_newton_steps > self.newton_step_cap {
            return bad(
                "max_newton_steps",
                "must be positive and at most newton_step_cap",
            );
        }
        if self.queue_capacity < 16 {
            return bad("queue_capacity", "must be at least 16");
        }
        if self.flush_ms == 0 {
            return bad("flush_ms", "must be positive");
        }
        if self.max_file_bytes < 16 * 1024 {
            return bad("max_file_bytes", "must be at least 16384");
        }
        if self.foxglove_ws.is_some() && self.log_dir.is_none() {
            return bad(
                "foxglove_ws",
                "needs logging on (the MCAP writer thread feeds the live view); set log_dir",
            );
        }
        if self.foxglove_host.is_empty() {
            return bad("foxglove_host", "must not be empty");
        }
        Ok(())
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

/// The solver settings for a register request, filling zero fields with the daemon defaults.
pub fn effective_settings(req: &crate::msg::Request, cfg: &Config) -> fop::Settings {
    let d = fop::Settings::default();
    fop::Settings {
        rel_tol: if req.rel_tol == 0.0 {
            cfg.rel_tol
        } else {
            req.rel_tol
        },
        abs_tol: if req.abs_tol == 0.0 {
            cfg.abs_tol
        } else {
            req.abs_tol
        },
        max_newton_steps: if req.max_newton_steps == 0 {
            cfg.max_newton_steps
        } else {
            req.max_newton_steps
        },
        warm_start: req.warm_start == 1,
        warm_start_max_steps: d.warm_start_max_steps,
        method: d.method,
        upper_target: (!req.upper_target.is_nan()).then_some(req.upper_target),
        lower_target: (!req.lower_target.is_nan()).then_some(req.lower_target),
    }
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
