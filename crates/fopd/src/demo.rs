//! The demo: the daemon plus a simulated 1 kHz controller streaming wrenches.
//!
//! An object (a 0.5 kg, 8 cm box) held by a three-finger hand moves along a figure-eight
//! while yawing; each millisecond the controller computes the wrench the fingers must
//! balance (gravity and inertia, expressed in the object frame, where the contacts are fixed)
//! and asks the daemon for optimal contact forces. The demo reports round-trip latency,
//! Newton steps and the MCAP file.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::client::{Client, ClientOptions, WaitMode};
use crate::config::{Config, ServerMode};
use crate::server::Daemon;

/// Mass of the demo object (kg).
pub const MASS: f64 = 0.5;
/// Gravity (m/s²), world frame.
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
/// Centre of mass in the object frame (slightly below the contact plane).
pub const COM: [f64; 3] = [0.0, 0.0, -0.01];

/// The demo grasp: a three-finger hand on an 8 cm box — two opposed fingers on the ±x faces
/// and a thumb on the −y face, μ = 0.5, in the object frame.
pub fn demo_grasp() -> fop::Problem {
    let h = 0.04;
    fop::Problem {
        contacts: vec![
            fop::Contact::point([h, 0.01, 0.0], [-1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([-h, 0.01, 0.0], [1.0, 0.0, 0.0], 0.5),
            fop::Contact::point([0.0, -h, 0.0], [0.0, 1.0, 0.0], 0.5),
        ],
        wrench: wrench_at(0.0),
        objective: fop::Objective::MaxForce,
    }
}

/// The external wrench at time `t` (s) that the contacts must balance, object frame:
/// gravity minus the inertial force of the figure-eight motion, rotated by the yaw, with the
/// moment of that force about the contact origin (it acts at the centre of mass).
pub fn wrench_at(t: f64) -> [f64; 6] {
    // Figure-eight: x = A sin(ωt), y = A sin(2ωt)/2, z = B sin(ωt/2); yaw = 0.5 sin(ωt).
    let (a, b, om) = (0.15, 0.05, 2.0 * std::f64::consts::PI * 0.5);
    let acc = [
        -a * om * om * (om * t).sin(),
        -a * 2.0 * om * om * (2.0 * om * t).sin(),
        -b * om * om / 4.0 * (om * t / 2.0).sin(),
    ];
    let yaw = 0.5 * (om * t).sin();
    // Force on the object from the world, world frame: m (g − a).
    let f_world = [
        MASS * (GRAVITY[0] - acc[0]),
        MASS * (GRAVITY[1] - acc[1]),
        MASS * (GRAVITY[2] - acc[2]),
    ];
    // Rotate into the object frame: Rz(yaw)ᵀ.
    let (s, c) = yaw.sin_cos();
    let f = [
        c * f_world[0] + s * f_world[1],
        -s * f_world[0] + c * f_world[1],
        f_world[2],
    ];
    let m = [
        COM[1] * f[2] - COM[2] * f[1],
        COM[2] * f[0] - COM[0] * f[2],
        COM[0] * f[1] - COM[1] * f[0],
    ];
    [f[0], f[1], f[2], m[0], m[1], m[2]]
}

/// Demo settings.
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// How long the controller runs.
    pub seconds: f64,
    /// Control rate.
    pub rate_hz: f64,
    /// Server mode.
    pub mode: ServerMode,
    /// Where the MCAP file goes.
    pub log_dir: std::path::PathBuf,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            seconds: 3.0,
            rate_hz: 1000.0,
            mode: ServerMode::Busy,
            log_dir: std::env::temp_dir().join("fopd-demo"),
        }
    }
}

/// Percentiles of a sample (nearest rank), in the sample's unit.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Percentiles {
    /// Number of samples.
    pub n: usize,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Percentiles {
    /// Computes percentiles of `v` (sorted in place).
    pub fn of(v: &mut [f64]) -> Percentiles {
        if v.is_empty() {
            return Percentiles::default();
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Percentiles {
            n: v.len(),
            p50: q(0.50),
            p90: q(0.90),
            p99: q(0.99),
            p999: q(0.999),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// What the demo measured.
#[derive(Clone, Debug, Serialize)]
pub struct DemoReport {
    /// Requests sent by the controller.
    pub requests: usize,
    /// Requests not answered in time.
    pub lost: usize,
    /// Responses whose status was not optimal.
    pub not_optimal: usize,
    /// Round trip (µs).
    pub round_trip_us: Percentiles,
    /// Server-side solve time (µs).
    pub solve_us: Percentiles,
    /// Newton steps per solve.
    pub newton_steps: Percentiles,
    /// Largest contact force (N), over the run.
    pub f_max_peak: f64,
    /// MCAP files written.
    pub files: Vec<std::path::PathBuf>,
    /// Records logged.
    pub records: u64,
    /// Records dropped by the logger.
    pub dropped: u64,
}

/// Runs the daemon in this process and the controller against it.
pub fn run(opts: &DemoOptions) -> Result<DemoReport, String> {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let cfg = Config {
        service: format!("fopd-demo/{}-{}", std::process::id(), nonce),
        mode: opts.mode,
        log_dir: Some(opts.log_dir.clone()),
        ..Config::default()
    };
    let mut daemon = Daemon::new(cfg.clone()).map_err(|e| e.to_string())?;
    let stop = daemon.stop_handle();
    let (tx, rx) = std::sync::mpsc::channel();
    daemon.notify_ready(tx);
    let server = std::thread::Builder::new()
        .name("fopd-server".into())
        .spawn(move || daemon.run())
        .map_err(|e| e.to_string())?;
    rx.recv_timeout(Duration::from_secs(30))
        .map_err(|e| e.to_string())??;

    let result = controller(&cfg.service, opts);
    stop.stop();
    let summary = server
        .join()
        .map_err(|_| "server thread panicked".to_string())?
        .map_err(|e| e.to_string())?;
    let (mut report, _) = result?;
    if let Some(log) = summary.log {
        report.files = log.files;
        report.records = log.records;
        report.dropped = log.dropped;
    }
    Ok(report)
}

fn controller(service: &str, opts: &DemoOptions) -> Result<(DemoReport, ()), String> {
    let mut copts = ClientOptions::new(service);
    copts.wait = match opts.mode {
        ServerMode::Busy => WaitMode::Spin,
        ServerMode::Event => WaitMode::Event,
    };
    copts.timeout = Duration::from_millis(50);
    let mut client = Client::connect(copts).map_err(|e| e.to_string())?;
    client
        .register(&demo_grasp(), &fop::Settings::default())
        .map_err(|e| e.to_string())?;
    let n = (opts.seconds * opts.rate_hz).round() as usize;
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let mut rtt = Vec::with_capacity(n);
    let mut solve = Vec::with_capacity(n);
    let mut steps = Vec::with_capacity(n);
    let (mut lost, mut not_optimal, mut f_peak) = (0, 0, 0.0f64);
    let start = Instant::now();
    for k in 0..n {
        let due = start + period * k as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let w = wrench_at(k as f64 / opts.rate_hz);
        let t0 = Instant::now();
        match client.solve(w) {
            Ok(r) => {
                rtt.push(t0.elapsed().as_secs_f64() * 1e6);
                solve.push(r.solve_ns as f64 / 1e3);
                steps.push(f64::from(r.newton_steps));
                if r.status() != Some(fop::Status::Optimal) {
                    not_optimal += 1;
                }
                f_peak = f_peak.max(r.f_max);
            }
            Err(_) => lost += 1,
        }
    }
    Ok((
        DemoReport {
            requests: n,
            lost,
            not_optimal,
            round_trip_us: Percentiles::of(&mut rtt),
            solve_us: Percentiles::of(&mut solve),
            newton_steps: Percentiles::of(&mut steps),
            f_max_peak: f_peak,
            files: Vec::new(),
            records: 0,
            dropped: 0,
        },
        (),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_grasp_holds_the_object_along_the_trajectory() {
        let mut p = demo_grasp();
        let mut s = fop::Solver::new(&p, fop::Settings::default()).unwrap();
        for k in 0..200 {
            p.wrench = wrench_at(k as f64 * 0.01);
            s.set_wrench(p.wrench).unwrap();
            assert_eq!(
                s.solve().status,
                fop::Status::Optimal,
                "t = {}",
                k as f64 * 0.01
            );
        }
    }

    #[test]
    fn percentiles_nearest_rank() {
        let mut v: Vec<f64> = (1..=1000).map(f64::from).collect();
        let p = Percentiles::of(&mut v);
        assert_eq!(p.p50, 500.0);
        assert_eq!(p.p99, 990.0);
        assert_eq!(p.p999, 999.0);
        assert_eq!(p.max, 1000.0);
    }
}
