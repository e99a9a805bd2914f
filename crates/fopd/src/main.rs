//! `fopd`: the realtime grasp force optimization daemon.
//!
//! `fopd` (or `fopd run`) serves until SIGINT/SIGTERM with defaults or a TOML config and
//! flags; `fopd demo` runs the daemon with a simulated 1 kHz controller; `fopd client` is a
//! small load client used by the fault tests and scripts.
//!
//! Exit status of `fopd run`: 0 stopped by SIGINT/SIGTERM with every record logged; 1 could
//! not start (bad configuration, the service is already served by another daemon, the log
//! directory cannot be created) or failed; 3 served and stopped, but log records were lost
//! (the summary says how many and why); 2 bad command line.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand};
use fopd::config::{Config, ServerMode};
use fopd::demo::{self, DemoOptions, Percentiles};
use fopd::{Client, ClientOptions, WaitMode};

#[derive(Parser)]
#[command(
    name = "fopd",
    version,
    about = "Realtime grasp force optimization daemon (iceoryx2, MCAP)"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Serve requests until SIGINT/SIGTERM (the default).
    Run(Box<RunArgs>),
    /// Start the daemon and a simulated 1 kHz controller, print latency, say where the log is.
    Demo(DemoArgs),
    /// A load client: register the demo grasp and stream solves (for tests and scripts).
    Client(ClientArgs),
}

/// `[default: X]` for a help text, from `Config::default()` (the one source of defaults).
fn dflt(help: &str, value: impl std::fmt::Display) -> String {
    format!("{help} [default: {value}]")
}

fn defaults() -> Config {
    Config::default()
}

/// Options of `fopd run`. Each overrides the same key of the `--config` file, which
/// overrides the default shown.
#[derive(Args, Default, Clone)]
struct RunArgs {
    /// TOML configuration file (every key optional; see crates/fopd/fopd.sample.toml).
    #[arg(long, short)]
    config: Option<PathBuf>,
    #[arg(long, help = dflt("iceoryx2 service prefix (the service is <prefix>/rpc)", defaults().service))]
    service: Option<String>,
    #[arg(long, value_parser = parse_mode, help = dflt("Server mode: busy (spin, lowest latency) or event (sleep on iceoryx2 events)", "busy"))]
    mode: Option<ServerMode>,
    #[arg(long, help = dflt("Maximum registered clients", defaults().max_clients))]
    max_clients: Option<usize>,
    #[arg(long, help = dflt("Maximum contacts per grasp (at most 32)", defaults().max_contacts))]
    max_contacts: Option<usize>,
    #[arg(long, help = dflt("Relative tolerance for clients that send 0", defaults().rel_tol))]
    rel_tol: Option<f64>,
    #[arg(long, help = dflt("Absolute tolerance for clients that send 0", format!("{:e}", defaults().abs_tol)))]
    abs_tol: Option<f64>,
    #[arg(long, help = dflt("Newton step limit for clients that send 0", defaults().max_newton_steps))]
    max_newton_steps: Option<u32>,
    #[arg(long, help = dflt("Most Newton steps a client may ask for per solve (bounds the work of one request)", defaults().newton_step_cap))]
    newton_step_cap: Option<u32>,
    #[arg(long, help = dflt("MCAP log directory", defaults().log_dir.map_or("<off>".into(), |d| d.display().to_string())))]
    log_dir: Option<PathBuf>,
    /// Disable MCAP logging.
    #[arg(long)]
    no_log: bool,
    #[arg(long, help = dflt("Rotate MCAP files above this size (bytes)", defaults().max_file_bytes))]
    max_file_bytes: Option<u64>,
    #[arg(long, help = dflt("Finish the MCAP chunk and flush the file this often; also the retry period after a write error (ms)", defaults().flush_ms))]
    flush_ms: Option<u64>,
    #[arg(long, help = dflt("Capacity of the record queue to the MCAP writer", defaults().queue_capacity))]
    queue_capacity: Option<usize>,
    #[arg(long, help = dflt("Minimum spacing of Foxglove scene messages per session, 0 = every response (ms)", defaults().scene_period_ms))]
    scene_period_ms: Option<u64>,
    #[arg(long, help = dflt("Pin the server thread to this CPU", "not pinned"))]
    server_cpu: Option<usize>,
    #[arg(long, help = dflt("Pin the MCAP writer thread to this CPU", "not pinned"))]
    writer_cpu: Option<usize>,
    #[arg(long, value_name = "PORT", help = dflt("Serve the log's topics live over the Foxglove WebSocket protocol on this port (0 = a free port); fed by the MCAP writer, never by the server thread", "off"))]
    foxglove_ws: Option<u16>,
    #[arg(long, help = dflt("Address of the live Foxglove server (the daemon warns when it is not loopback)", defaults().foxglove_host))]
    foxglove_host: Option<String>,
    #[arg(long, help = dflt("Most viewers of the live Foxglove view at once (1..=64)", defaults().foxglove_max_viewers))]
    foxglove_max_viewers: Option<usize>,
    #[arg(long, value_name = "FILE", help = dflt("File holding the access token live viewers must present (ws://HOST:PORT/?token=TOKEN); readable by its owner only", "no token"))]
    foxglove_token_file: Option<PathBuf>,
    #[arg(long, help = dflt("Time a live viewer has to complete its handshake (ms)", defaults().foxglove_handshake_ms))]
    foxglove_handshake_ms: Option<u64>,
    #[arg(long, help = dflt("Drop a live viewer that answers no ping for this long (ms)", defaults().foxglove_idle_ms))]
    foxglove_idle_ms: Option<u64>,
    #[arg(long, value_parser = parse_mode_bits, help = dflt("Mode of new MCAP log files, octal", format!("{:o}", defaults().log_mode)))]
    log_mode: Option<u32>,
    #[arg(long, value_name = "DIR", help = dflt("iceoryx2 root directory (clients must use the same)", "/tmp/iceoryx2/"))]
    ipc_root: Option<PathBuf>,
}

#[derive(Args)]
struct DemoArgs {
    /// Seconds to run the controller.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Server mode.
    #[arg(long, value_parser = parse_mode, default_value = "busy")]
    mode: ServerMode,
    /// Where to write the MCAP file (default: <tmp>/fopd-demo).
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ClientArgs {
    /// Service prefix of the daemon.
    #[arg(long, default_value = "fopd")]
    service: String,
    /// Number of solves (0 = until killed).
    #[arg(long, default_value_t = 1000)]
    count: u64,
    /// Request rate.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Wait mode: spin, yield or event.
    #[arg(long, default_value = "event")]
    wait: String,
    /// Per-request timeout in milliseconds.
    #[arg(long, default_value_t = 200)]
    timeout_ms: u64,
    /// Keep going after errors (counts them) instead of exiting.
    #[arg(long)]
    keep_going: bool,
    /// The daemon's iceoryx2 root directory (its --ipc-root).
    #[arg(long, value_name = "DIR")]
    ipc_root: Option<PathBuf>,
}

/// An octal file mode such as `640` or `0o640`.
fn parse_mode_bits(s: &str) -> Result<u32, String> {
    let digits = s.trim_start_matches("0o");
    u32::from_str_radix(digits, 8).map_err(|_| format!("`{s}` is not an octal mode such as 640"))
}

fn parse_mode(s: &str) -> Result<ServerMode, String> {
    ServerMode::from_name(s).ok_or_else(|| format!("unknown mode {s:?} (busy or event)"))
}

fn build_config(a: &RunArgs) -> Result<Config, String> {
    let mut cfg = match &a.config {
        Some(p) => Config::from_file(p).map_err(|e| e.to_string())?,
        None => Config::default(),
    };
    if let Some(v) = &a.service {
        cfg.service = v.clone();
    }
    if let Some(v) = a.mode {
        cfg.mode = v;
    }
    if let Some(v) = a.max_clients {
        cfg.max_clients = v;
    }
    if let Some(v) = a.max_contacts {
        cfg.max_contacts = v;
    }
    if let Some(v) = a.rel_tol {
        cfg.rel_tol = v;
    }
    if let Some(v) = a.abs_tol {
        cfg.abs_tol = v;
    }
    if let Some(v) = a.max_newton_steps {
        cfg.max_newton_steps = v;
    }
    if let Some(v) = a.newton_step_cap {
        cfg.newton_step_cap = v;
    }
    if let Some(v) = a.queue_capacity {
        cfg.queue_capacity = v;
    }
    if let Some(v) = a.scene_period_ms {
        cfg.scene_period_ms = v;
    }
    if let Some(v) = &a.log_dir {
        cfg.log_dir = Some(v.clone());
    }
    if a.no_log {
        cfg.log_dir = None;
    }
    if let Some(v) = a.max_file_bytes {
        cfg.max_file_bytes = v;
    }
    if let Some(v) = a.flush_ms {
        cfg.flush_ms = v;
    }
    if a.server_cpu.is_some() {
        cfg.server_cpu = a.server_cpu;
    }
    if a.writer_cpu.is_some() {
        cfg.writer_cpu = a.writer_cpu;
    }
    if a.foxglove_ws.is_some() {
        cfg.foxglove_ws = a.foxglove_ws;
    }
    if let Some(v) = &a.foxglove_host {
        cfg.foxglove_host = v.clone();
    }
    if let Some(v) = a.foxglove_max_viewers {
        cfg.foxglove_max_viewers = v;
    }
    if let Some(v) = &a.foxglove_token_file {
        cfg.foxglove_token_file = Some(v.clone());
    }
    if let Some(v) = a.foxglove_handshake_ms {
        cfg.foxglove_handshake_ms = v;
    }
    if let Some(v) = a.foxglove_idle_ms {
        cfg.foxglove_idle_ms = v;
    }
    if let Some(v) = a.log_mode {
        cfg.log_mode = v;
    }
    if let Some(v) = &a.ipc_root {
        cfg.ipc_root = Some(v.clone());
    }
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

/// Exit status of a run that lost log records.
const EXIT_LOG_LOST: u8 = 3;

/// The warning printed when the live view is reachable beyond this machine.
fn exposure_warning(cfg: &Config) -> Option<String> {
    cfg.foxglove_ws?;
    if fopd::live::is_loopback(&cfg.foxglove_host) {
        return None;
    }
    let token = if cfg.foxglove_token_file.is_some() {
        "viewers need the access token, but it and the data travel unencrypted (no TLS)"
    } else {
        "NO access token is required (set --foxglove-token-file)"
    };
    Some(format!(
        "fopd: WARNING: the live Foxglove view listens on {}, beyond loopback: anyone who can reach this address over the network can watch every request and response; {token}. Bind 127.0.0.1 and use an SSH tunnel unless you mean this (README, Security).",
        cfg.foxglove_host
    ))
}

fn run(a: &RunArgs) -> Result<ExitCode, String> {
    let cfg = build_config(a)?;
    if let Some(w) = exposure_warning(&cfg) {
        eprintln!("{w}");
    }
    let mut daemon = fopd::Daemon::new(cfg.clone()).map_err(|e| e.to_string())?;
    let (tx, rx) = std::sync::mpsc::channel();
    daemon.notify_ready(tx);
    let live_port = daemon.live_port();
    let printer = std::thread::spawn(move || {
        if let Ok(Ok(_)) = rx.recv() {
            if cfg.foxglove_ws.is_some() {
                eprintln!(
                    "fopd: live Foxglove view on ws://{}:{}{}",
                    cfg.foxglove_host,
                    live_port.load(std::sync::atomic::Ordering::Acquire),
                    if cfg.foxglove_token_file.is_some() {
                        " (viewers add ?token=TOKEN, the token of --foxglove-token-file)"
                    } else {
                        ""
                    }
                );
            }
            eprintln!(
                "fopd: serving {} ({:?} mode), log dir {}",
                cfg.rpc_service(),
                cfg.mode,
                cfg.log_dir
                    .as_ref()
                    .map_or("<off>".to_string(), |d| d.display().to_string())
            );
        }
    });
    let summary = daemon.run().map_err(|e| e.to_string())?;
    let _ = printer.join();
    eprintln!(
        "fopd: stopped after {} requests ({} solves, {} errors, {} dead clients reaped)",
        summary.requests, summary.solves, summary.errors, summary.clients_reaped
    );
    let mut status = ExitCode::SUCCESS;
    if let Some(log) = &summary.log {
        eprintln!(
            "fopd: logged {} records, dropped {} ({} queue full, {} write errors), files: {}",
            log.records,
            log.dropped,
            log.dropped_queue_full,
            log.dropped_write_error,
            log.files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(e) = &log.first_error {
            eprintln!(
                "fopd: {} log write failures, the first: {e}",
                log.write_failures
            );
        }
        if log.dropped > 0 {
            eprintln!(
                "fopd: {} of {} log records were lost; exit status {EXIT_LOG_LOST}",
                log.dropped,
                log.dropped + log.records
            );
            status = ExitCode::from(EXIT_LOG_LOST);
        }
    }
    println!(
        "{}",
        serde_json::to_string(&summary).map_err(|e| e.to_string())?
    );
    Ok(status)
}

fn print_pct(label: &str, unit: &str, p: &Percentiles) {
    println!(
        "  {label:<22} p50 {:>8.2}  p90 {:>8.2}  p99 {:>8.2}  p99.9 {:>8.2}  max {:>8.2} {unit}",
        p.p50, p.p90, p.p99, p.p999, p.max
    );
}

fn demo_cmd(a: &DemoArgs) -> Result<(), String> {
    let mut opts = DemoOptions {
        seconds: a.seconds,
        mode: a.mode,
        ..DemoOptions::default()
    };
    if let Some(d) = &a.log_dir {
        opts.log_dir = d.clone();
    }
    if !a.json {
        println!(
            "fopd demo: daemon ({:?} mode) + simulated {} Hz controller, {:.1} s, four_finger_palm hand (fop-models) carrying a 0.5 kg box on a figure-eight",
            opts.mode, opts.rate_hz, opts.seconds
        );
    }
    let r = demo::run(&opts)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    // The same words as `fop replay`'s `solves N: STATUSES` line.
    let statuses: Vec<String> = r.statuses.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "  solves {}: {}; lost {}; peak F_max {:.2} N (the session's register and unregister are not solves)",
        r.solves,
        if statuses.is_empty() {
            "none".to_string()
        } else {
            statuses.join(", ")
        },
        r.lost,
        r.f_max_peak
    );
    print_pct("round trip", "µs", &r.round_trip_us);
    print_pct("server solve time", "µs", &r.solve_us);
    print_pct("Newton steps", "", &r.newton_steps);
    println!(
        "  MCAP: {} records (one per request: register, solves, unregister), {} dropped",
        r.records, r.dropped
    );
    for f in &r.files {
        println!("  log file: {}", f.display());
    }
    println!("  open it in Foxglove, or re-solve every request with `fop replay <file>`;");
    println!(
        "  `fop` is the command line: `cargo install --locked --path crates/fop-cli` puts it on PATH,"
    );
    println!("  or `cargo run --release -p fop-cli -- replay <file>` (then `target/release/fop`)");
    if r.lost > 0 || r.dropped > 0 {
        return Err(format!(
            "{} lost solves, {} dropped records",
            r.lost, r.dropped
        ));
    }
    Ok(())
}

fn client_cmd(a: &ClientArgs) -> Result<(), String> {
    let mut opts = ClientOptions::new(&a.service);
    opts.wait = match a.wait.as_str() {
        "spin" => WaitMode::Spin,
        "yield" => WaitMode::Yield,
        "event" => WaitMode::Event,
        other => return Err(format!("unknown wait mode {other:?}")),
    };
    opts.timeout = Duration::from_millis(a.timeout_ms);
    opts.connect_timeout = Duration::from_secs(20);
    opts.ipc_root = a.ipc_root.clone();
    let mut client = Client::connect(opts).map_err(|e| e.to_string())?;
    let grasp = demo::demo_grasp();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        match client.register(&grasp, &fop::Settings::default()) {
            Ok(_) => break,
            Err(e) if a.keep_going && Instant::now() < deadline => {
                eprintln!("fopd client: register failed ({e}), retrying");
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(e.to_string()),
        }
    }
    println!("registered session {}", client.session());
    let period = Duration::from_secs_f64(1.0 / a.rate_hz);
    let start = Instant::now();
    let (mut ok, mut failed) = (0u64, 0u64);
    let mut k = 0u64;
    while a.count == 0 || k < a.count {
        let due = start + period * k as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let t = k as f64 / a.rate_hz;
        match client.solve_at(demo::wrench_at(t), demo::pose_at(t)) {
            Ok(r) if r.status() == Some(fop::Status::Optimal) => ok += 1,
            Ok(_) => failed += 1,
            Err(e) => {
                failed += 1;
                if !a.keep_going {
                    return Err(format!("request {k}: {e}"));
                }
            }
        }
        k += 1;
    }
    println!(
        "{}",
        serde_json::json!({"ok": ok, "failed": failed, "reregistrations": client.reregistrations()})
    );
    Ok(())
}

fn main() -> ExitCode {
    // iceoryx2 warns on stderr that it uses its built-in defaults; that is intended here.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let cli = Cli::parse();
    let result = match &cli.command {
        None => run(&cli.run),
        Some(Command::Run(a)) => run(a),
        Some(Command::Demo(a)) => demo_cmd(a).map(|()| ExitCode::SUCCESS),
        Some(Command::Client(a)) => client_cmd(a).map(|()| ExitCode::SUCCESS),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("fopd: {e}");
            ExitCode::FAILURE
        }
    }
}
