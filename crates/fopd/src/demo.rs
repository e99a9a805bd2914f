//! The demo: the daemon plus a simulated 1 kHz controller streaming wrenches.
//!
//! A 0.5 kg, 8 cm box (centre of mass 1 cm below its centre) is held by the
//! `four_finger_palm` hand of `fop-models` (thumb, three fingers, palm: five point contacts)
//! and carried along a figure-eight while yawing. Each millisecond the controller computes,
//! with `fop_models::object_wrench`, the wrench the contacts must balance — gravity, the
//! inertial force, and the inertial torque of the yaw motion — in the object frame (where the
//! contacts are fixed) and asks the daemon for optimal contact forces. The demo reports
//! round-trip latency, Newton steps and the MCAP file.
//!
//! It counts as `fop replay` and the exports do: the *solves* are the controller's `solve`
//! requests, with their statuses by name; the session's `register` (which solves the grasp
//! once, cold) and `unregister` are logged too but are not solves.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use fop_models::{EARTH_GRAVITY, Hand, Motion, Object, Pose};
use serde::Serialize;

use crate::client::{Client, ClientError, ClientOptions, WaitMode};
use crate::config::{Config, ServerMode};
use crate::server::Daemon;

/// The demo object: a 0.5 kg, 8 cm cube with its centre of mass 1 cm below the centre.
pub fn demo_object() -> Object {
    Object::box_([0.08, 0.08, 0.08], 0.5).with_com([0.0, 0.0, -0.01])
}

/// The demo grasp: `Hand::four_finger_palm()` at the identity pose on [`demo_object`]
/// (object frame), objective `max_force`, wrench at t = 0.
pub fn demo_grasp() -> fop::Problem {
    let contacts = fop_models::grasp(&demo_object(), &Hand::four_finger_palm(), &Pose::identity());
    fop::Problem {
        contacts,
        wrench: wrench_at(0.0),
        objective: fop::Objective::MaxForce,
    }
}

/// The external wrench at time `t` (s) that the contacts must balance, in the object frame.
///
/// World motion: position (A sin ωt, A/2 sin 2ωt, B sin ωt/2), yaw ψ = 0.5 sin ωt about z.
/// In the object frame gravity is unchanged (yaw is about the gravity axis), the linear
/// acceleration is rotated by Rz(ψ)ᵀ, and the angular velocity and acceleration are ψ̇ and
/// ψ̈ about z.
pub fn wrench_at(t: f64) -> [f64; 6] {
    let (a, b, om) = (0.15, 0.05, 2.0 * std::f64::consts::PI * 0.5);
    let acc = [
        -a * om * om * (om * t).sin(),
        -a * 2.0 * om * om * (2.0 * om * t).sin(),
        -b * om * om / 4.0 * (om * t / 2.0).sin(),
    ];
    let yaw = 0.5 * (om * t).sin();
    let yaw_rate = 0.5 * om * (om * t).cos();
    let yaw_acc = -0.5 * om * om * (om * t).sin();
    let (s, c) = yaw.sin_cos();
    let motion = Motion {
        linear_acceleration: [c * acc[0] + s * acc[1], -s * acc[0] + c * acc[1], acc[2]],
        angular_velocity: [0.0, 0.0, yaw_rate],
        angular_acceleration: [0.0, 0.0, yaw_acc],
    };
    fop_models::object_wrench(&demo_object(), &Pose::identity(), EARTH_GRAVITY, &motion)
}

/// The box's pose in the world at time `t` (s): `[x, y, z, qx, qy, qz, qw]`, the motion of
/// [`wrench_at`] (sent with each solve so the Foxglove scene moves the box).
pub fn pose_at(t: f64) -> [f64; 7] {
    let (a, b, om) = (0.15, 0.05, 2.0 * std::f64::consts::PI * 0.5);
    let yaw = 0.5 * (om * t).sin();
    let (s, c) = (0.5 * yaw).sin_cos();
    [
        a * (om * t).sin(),
        a / 2.0 * (2.0 * om * t).sin(),
        b * (om * t / 2.0).sin(),
        0.0,
        0.0,
        s,
        c,
    ]
}

/// Extents of [`demo_object`] (for the scene).
pub const DEMO_OBJECT_SIZE: [f64; 3] = [0.08, 0.08, 0.08];

/// A grasp of `m` point contacts spread over a sphere of radius 5 cm (inward normals,
/// μ = 0.5) holding 1 kg: the largest problem a default daemon accepts is `wide_grasp(32)`.
pub fn wide_grasp(m: usize) -> fop::Problem {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let contacts = (0..m)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / m as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            let d = [r * phi.cos(), r * phi.sin(), z];
            fop::Contact::point(d.map(|v| 0.05 * v), d.map(|v| -v), 0.5)
        })
        .collect();
    fop::Problem {
        contacts,
        wrench: [0.3, -0.2, -9.81, 0.01, -0.02, 0.005],
        objective: fop::Objective::MaxForce,
    }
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

pub use fop_log::stats::Percentiles;

/// What the demo measured.
#[derive(Clone, Debug, Serialize)]
pub struct DemoReport {
    /// Solve requests sent by the controller (the register and unregister apart).
    pub solves: usize,
    /// Solves answered, by status: the solver's status name (`optimal`, …), or the response
    /// code of a rejected one (`invalid`, …). With [`DemoReport::lost`] they add up to
    /// [`DemoReport::solves`]; `fop replay` reports the log's solves the same way.
    pub statuses: BTreeMap<String, usize>,
    /// Solves not answered in time (the log may still hold a late answer).
    pub lost: usize,
    /// Round trip of the answered solves (µs).
    pub round_trip_us: Percentiles,
    /// Server-side solve time of the answered solves (µs).
    pub solve_us: Percentiles,
    /// Newton steps per answered solve.
    pub newton_steps: Percentiles,
    /// Largest contact force (N), over the run.
    pub f_max_peak: f64,
    /// MCAP files written.
    pub files: Vec<std::path::PathBuf>,
    /// Records logged: one per request, the register and the unregister included.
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
        .register_with_object(&demo_grasp(), &fop::Settings::default(), DEMO_OBJECT_SIZE)
        .map_err(|e| e.to_string())?;
    let n = (opts.seconds * opts.rate_hz).round() as usize;
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let mut rtt = Vec::with_capacity(n);
    let mut solve = Vec::with_capacity(n);
    let mut steps = Vec::with_capacity(n);
    let mut statuses: BTreeMap<String, usize> = BTreeMap::new();
    let (mut lost, mut f_peak) = (0, 0.0f64);
    let start = Instant::now();
    for k in 0..n {
        let due = start + period * k as u32;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let t = k as f64 / opts.rate_hz;
        let w = wrench_at(t);
        let t0 = Instant::now();
        match client.solve_at(w, pose_at(t)) {
            Ok(r) => {
                rtt.push(t0.elapsed().as_secs_f64() * 1e6);
                solve.push(r.solve_ns as f64 / 1e3);
                steps.push(f64::from(r.newton_steps));
                let status = r.status().map_or("unknown", fop::Status::name);
                *statuses.entry(status.to_string()).or_default() += 1;
                f_peak = f_peak.max(r.f_max);
            }
            Err(ClientError::Rejected { code, .. }) => {
                *statuses.entry(code.name().to_string()).or_default() += 1;
            }
            Err(_) => lost += 1,
        }
    }
    Ok((
        DemoReport {
            solves: n,
            statuses,
            lost,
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
        assert_eq!(
            p.contacts.len(),
            5,
            "thumb, three fingers and the palm touch the box"
        );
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
