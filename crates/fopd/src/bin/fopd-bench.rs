//! `fopd-bench`: N clients at R Hz for S seconds against a real `fopd` daemon process.
//!
//! Reports lost requests, the MCAP message count against the request count, round-trip
//! percentiles, and the in-process solve time of exactly the same request sequences (each
//! client's wrench stream re-solved afterwards in this process with its own warm-started
//! solver, as the daemon does). Figures go to `docs/bench/fopd.md`.
//!
//! ```text
//! cargo build --release -p fopd
//! target/release/fopd-bench --clients 8 --rate-hz 1000 --seconds 60 --mode busy --wait event
//! ```
//!
//! `fopd-bench --worst-case` instead measures, in this process, the most work one request
//! can cause in a default daemon: cold solves of 32-contact grasps at rel_tol 1e-10 with the
//! full step cap (200), reporting Newton steps, time per solve and time per step.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clap::Parser;
use fop_log::{LogRequest, TOPIC_REQUEST, TOPIC_RESPONSE, read_topic};
use fopd::demo::{Percentiles, demo_grasp, wrench_at};
use fopd::{Client, ClientOptions, WaitMode};

#[derive(Parser)]
#[command(about = "Load test: N clients at R Hz against a fopd daemon process")]
struct Args {
    /// Number of client threads (each its own iceoryx2 node and session).
    #[arg(long, default_value_t = 8)]
    clients: usize,
    /// Request rate per client.
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Duration.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Server mode: busy or event.
    #[arg(long, default_value = "busy")]
    mode: String,
    /// Client wait mode: spin, yield or event.
    #[arg(long, default_value = "event")]
    wait: String,
    /// Log directory (default: a fresh temporary directory, removed afterwards).
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Keep the MCAP files.
    #[arg(long)]
    keep_logs: bool,
    /// Extra arguments for `fopd run` (e.g. `--server-cpu 1`).
    #[arg(long, allow_hyphen_values = true)]
    daemon_arg: Vec<String>,
    /// Per-request timeout (ms); a request not answered in time counts as lost.
    #[arg(long, default_value_t = 100)]
    timeout_ms: u64,
    /// Measure the worst-case bounded solve instead (no daemon).
    #[arg(long)]
    worst_case: bool,
}

/// The costliest solves a default daemon accepts: 32 contacts, the full step cap, the
/// tightest tolerances, cold starts, every objective, friction from generous to almost none,
/// wrenches from gravity to 1000× gravity with and without torque.
fn worst_case() {
    let cap = fopd::config::DEFAULT_NEWTON_STEP_CAP;
    let base = fopd::demo::wide_grasp(fopd::MAX_CONTACTS);
    // The tightest tolerances a register may ask for (abs_tol only has to be positive).
    let settings = fop::Settings {
        rel_tol: 1e-10,
        abs_tol: f64::MIN_POSITIVE,
        max_newton_steps: cap,
        warm_start: false,
        ..fop::Settings::default()
    };
    let (mut worst_ns, mut worst_step_ns, mut most_steps) = (0.0f64, 0.0f64, 0u32);
    println!(
        "M = {}, rel_tol 1e-10, step cap {cap}, cold solves (20 each; median and max)",
        base.contacts.len()
    );
    let mut cases = Vec::new();
    for objective in fop::Objective::ALL {
        for mu in [0.5, 0.05, 0.005] {
            for scale in [1.0, 1000.0] {
                for torque in [0.0, 2.0] {
                    cases.push((objective, mu, scale, torque));
                }
            }
        }
    }
    for (objective, mu, scale, torque) in cases {
        let mut p = base.clone();
        p.objective = objective;
        for c in &mut p.contacts {
            c.mu = mu;
        }
        for k in 0..3 {
            p.wrench[k] *= scale;
        }
        p.wrench[3] += torque * scale * 0.05;
        let mut s = fop::Solver::new(&p, settings).expect("valid grasp");
        let mut times = Vec::new();
        let (mut steps, mut status) = (0, fop::Status::Unsolved);
        for _ in 0..20 {
            let t = Instant::now();
            let sol = s.solve_cold();
            times.push(t.elapsed().as_secs_f64() * 1e9);
            steps = sol.steps.total();
            status = sol.status;
        }
        let ns = times.iter().cloned().fold(0.0, f64::max);
        let med = Percentiles::of(&mut times).p50;
        worst_ns = worst_ns.max(med);
        worst_step_ns = worst_step_ns.max(med / f64::from(steps.max(1)));
        most_steps = most_steps.max(steps);
        println!(
            "  {:<12} mu {mu:<6} wrench x{scale:<5} torque {torque:<4} {:<22} {steps:>4} steps  median {:>8.1} us  max {:>8.1} us",
            objective.name(),
            status.name(),
            med / 1e3,
            ns / 1e3
        );
    }
    println!(
        "slowest median solve {:.1} us; most steps {most_steps}; slowest median step {:.2} us, so a solve at the cap of {cap} steps costs about {:.0} us",
        worst_ns / 1e3,
        worst_step_ns / 1e3,
        worst_step_ns * f64::from(cap) / 1e3
    );
}

struct ClientResult {
    rtt_ns: Vec<f64>,
    server_solve_ns: Vec<f64>,
    steps: Vec<f64>,
    wrenches: Vec<[f64; 6]>,
    lost: u64,
    late_cycles: u64,
    sent: u64,
}

fn client_wrench(c: usize, k: usize, rate: f64) -> [f64; 6] {
    // Each client follows the demo trajectory with its own phase.
    wrench_at(k as f64 / rate + c as f64 * 0.37)
}

fn run_client(
    c: usize,
    args: &Args,
    service: &str,
    wait: WaitMode,
) -> Result<ClientResult, String> {
    let mut opts = ClientOptions::new(service);
    opts.wait = wait;
    opts.timeout = Duration::from_millis(args.timeout_ms);
    opts.connect_timeout = Duration::from_secs(30);
    let mut client = Client::connect(opts).map_err(|e| e.to_string())?;
    let mut grasp = demo_grasp();
    grasp.wrench = client_wrench(c, 0, args.rate_hz);
    client
        .register(&grasp, &fop::Settings::default())
        .map_err(|e| e.to_string())?;
    let n = (args.seconds * args.rate_hz).round() as usize;
    let mut r = ClientResult {
        rtt_ns: Vec::with_capacity(n),
        server_solve_ns: Vec::with_capacity(n),
        steps: Vec::with_capacity(n),
        wrenches: Vec::with_capacity(n),
        lost: 0,
        late_cycles: 0,
        sent: 1,
    };
    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    let start = Instant::now();
    for k in 1..=n {
        let due = start + period * k as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > period {
            r.late_cycles += 1;
        }
        let w = client_wrench(c, k, args.rate_hz);
        r.wrenches.push(w);
        r.sent += 1;
        let t0 = Instant::now();
        match client.solve(w) {
            Ok(resp) => {
                r.rtt_ns.push(t0.elapsed().as_nanos() as f64);
                r.server_solve_ns.push(resp.solve_ns as f64);
                r.steps.push(f64::from(resp.newton_steps));
            }
            Err(_) => r.lost += 1,
        }
    }
    Ok(r)
}

/// Re-solves one client's sequence in-process: register wrench, then every streamed wrench.
fn in_process(c: usize, wrenches: &[[f64; 6]], rate: f64) -> Vec<f64> {
    let mut grasp = demo_grasp();
    grasp.wrench = client_wrench(c, 0, rate);
    let mut s = fop::Solver::new(&grasp, fop::Settings::default()).expect("demo grasp");
    s.solve();
    let mut out = Vec::with_capacity(wrenches.len());
    for w in wrenches {
        s.set_wrench(*w).expect("finite wrench");
        let t = Instant::now();
        let sol = s.solve();
        out.push(t.elapsed().as_nanos() as f64);
        std::hint::black_box(sol.value);
    }
    out
}

fn us(p: &Percentiles) -> String {
    format!(
        "{:.1} / {:.1} / {:.1} / {:.1}",
        p.p50 / 1e3,
        p.p99 / 1e3,
        p.p999 / 1e3,
        p.max / 1e3
    )
}

fn main() -> Result<(), String> {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let args = Args::parse();
    if args.worst_case {
        worst_case();
        return Ok(());
    }
    let wait = match args.wait.as_str() {
        "spin" => WaitMode::Spin,
        "yield" => WaitMode::Yield,
        "event" => WaitMode::Event,
        w => return Err(format!("unknown wait mode {w}")),
    };
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let fopd = exe.with_file_name("fopd");
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let service = format!("fopd-bench/{}-{nonce}", std::process::id());
    let log_dir = args.log_dir.clone().unwrap_or_else(|| {
        std::env::temp_dir().join(format!("fopd-bench-{}-{nonce}", std::process::id()))
    });
    let daemon = Command::new(&fopd)
        .args([
            "run",
            "--service",
            &service,
            "--mode",
            &args.mode,
            "--log-dir",
        ])
        .arg(&log_dir)
        .args(["--max-clients", &(args.clients + 4).to_string()])
        .args(&args.daemon_arg)
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", fopd.display()))?;
    let pid = daemon.id() as i32;

    eprintln!(
        "fopd-bench: {} clients x {} Hz x {} s, server {} mode, clients wait by {:?}",
        args.clients, args.rate_hz, args.seconds, args.mode, wait
    );
    let results: Vec<Result<ClientResult, String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..args.clients)
            .map(|c| {
                let args = &args;
                let service = &service;
                s.spawn(move || run_client(c, args, service, wait))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|_| Err("client panicked".into())))
            .collect()
    });
    // SAFETY: plain kill(2) of our child.
    unsafe {
        libc::kill(pid, libc::SIGTERM);
    }
    let out = daemon.wait_with_output().map_err(|e| e.to_string())?;
    let summary: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("daemon summary: {e}"))?;
    let results: Vec<ClientResult> = results.into_iter().collect::<Result<_, _>>()?;

    let sent: u64 = results.iter().map(|r| r.sent).sum();
    let lost: u64 = results.iter().map(|r| r.lost).sum();
    let late: u64 = results.iter().map(|r| r.late_cycles).sum();
    let mut rtt: Vec<f64> = results
        .iter()
        .flat_map(|r| r.rtt_ns.iter().copied())
        .collect();
    let mut server: Vec<f64> = results
        .iter()
        .flat_map(|r| r.server_solve_ns.iter().copied())
        .collect();
    let mut steps: Vec<f64> = results
        .iter()
        .flat_map(|r| r.steps.iter().copied())
        .collect();
    let mut local: Vec<f64> = results
        .iter()
        .enumerate()
        .flat_map(|(c, r)| in_process(c, &r.wrenches, args.rate_hz))
        .collect();
    let (p_rtt, p_server, p_steps, p_local) = (
        Percentiles::of(&mut rtt),
        Percentiles::of(&mut server),
        Percentiles::of(&mut steps),
        Percentiles::of(&mut local),
    );

    // Count MCAP messages.
    let files: Vec<PathBuf> = summary["log"]["files"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(PathBuf::from))
                .collect()
        })
        .unwrap_or_default();
    let (mut mcap_requests, mut mcap_responses) = (0u64, 0u64);
    for f in &files {
        let (reqs, _) = read_topic(f, TOPIC_REQUEST).map_err(|e| e.to_string())?;
        mcap_requests += reqs
            .iter()
            .filter(|b| serde_json::from_slice::<LogRequest>(b).is_ok_and(|q| !q.carried_over))
            .count() as u64;
        mcap_responses += read_topic(f, TOPIC_RESPONSE)
            .map_err(|e| e.to_string())?
            .0
            .len() as u64;
    }
    let bytes: u64 = files
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let dropped = summary["log"]["dropped"].as_u64().unwrap_or(u64::MAX);

    let report = serde_json::json!({
        "clients": args.clients, "rate_hz": args.rate_hz, "seconds": args.seconds,
        "server_mode": args.mode, "client_wait": args.wait,
        "requests_sent": sent, "lost": lost, "late_cycles": late,
        "daemon_requests": summary["requests"], "mcap_requests": mcap_requests,
        "mcap_responses": mcap_responses, "mcap_files": files.len(), "mcap_bytes": bytes,
        "dropped": dropped,
        "round_trip_ns": p_rtt, "server_solve_ns": p_server, "in_process_solve_ns": p_local,
        "newton_steps": p_steps,
        "p99_round_trip_minus_in_process_us": (p_rtt.p99 - p_local.p99) / 1e3,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
    );
    eprintln!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        args.mode,
        args.wait,
        sent,
        lost,
        format_args!("{mcap_requests}/{mcap_responses}"),
        dropped,
        us(&p_rtt),
        us(&p_local),
        us(&p_server)
    );
    if !args.keep_logs {
        for f in &files {
            let _ = std::fs::remove_file(f);
        }
        let _ = std::fs::remove_dir(&log_dir);
    }
    if lost > 0 || dropped > 0 || mcap_requests != sent {
        eprintln!("fopd-bench: FAILED the zero-loss criteria");
        std::process::exit(1);
    }
    Ok(())
}
