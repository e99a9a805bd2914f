//! A 1 kHz controller loop against fopd: register the grasp once, then every millisecond
//! send the wrench the motion needs (with the object's pose, for the Foxglove scene) without
//! blocking, and poll for the answer until it arrives or the next cycle is due; a late answer
//! is picked up in the next cycle (which then sends nothing) and that cycle counts a miss.
//! Prints round-trip percentiles (send to answer).
//!
//! ```text
//! cargo run --release -p fop-examples --example controller                      # starts its own daemon
//! cargo run --release -p fop-examples --example controller -- --service fopd    # uses a running `fopd`
//! cargo run --release -p fop-examples --example controller -- --service fopd --seconds 10
//! ```
//!
//! Without `--service` the example starts a daemon in this process (logging to
//! `<tmp>/fopd-controller-example`), so it runs with nothing else set up.
//! `examples/cpp/controller.cpp` is the same loop in C++ through the C interface
//! (`BENCHMARKS.md` compares the two side by side against one daemon).

use std::time::{Duration, Instant};

use fopd::demo::Percentiles;
use fopd::{Client, ClientOptions, Config, Daemon, ServerMode, WaitMode};

const RATE_HZ: f64 = 1000.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let given = arg("--service");
    let seconds: f64 = arg("--seconds").map_or(Ok(2.0), |s| s.parse())?;

    // Our own daemon unless one was named.
    let mut own = None;
    let service = match given {
        Some(s) => s,
        None => {
            let service = format!("fopd-controller-example/{}", std::process::id());
            let mut d = Daemon::new(Config {
                service: service.clone(),
                mode: ServerMode::Event,
                log_dir: Some(std::env::temp_dir().join("fopd-controller-example")),
                ..Config::default()
            })?;
            let stop = d.stop_handle();
            let (tx, rx) = std::sync::mpsc::channel();
            d.notify_ready(tx);
            let thread = std::thread::spawn(move || d.run());
            rx.recv_timeout(Duration::from_secs(20))??;
            own = Some((stop, thread));
            service
        }
    };

    let mut opts = ClientOptions::new(&service);
    opts.wait = WaitMode::Spin;
    opts.timeout = Duration::from_millis(20);
    let mut client = Client::connect(opts)?;
    // The demo's hand and box (fop-models): five contacts, 0.5 kg on a figure-eight.
    let first = client.register_with_object(
        &fopd::demo::demo_grasp(),
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )?;
    println!(
        "registered session {} on {service} (first solve: F_max {:.3} N)",
        first.session, first.f_max
    );

    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let cycles = (seconds * RATE_HZ).round() as u32;
    let mut rtt_us = Vec::with_capacity(cycles as usize);
    let (mut answered, mut missed, mut timeouts, mut errors, mut peak) =
        (0u32, 0u32, 0u32, 0u32, 0.0f64);
    let mut forces: Vec<[f64; 6]> = Vec::with_capacity(fopd::MAX_CONTACTS);
    let mut sent = Instant::now();
    let start = Instant::now();
    for k in 0..cycles {
        let due = start + period * k;
        let next = due + period;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        // This cycle's wrench, unless last cycle's request is still out.
        if !client.is_pending() {
            let t = f64::from(k) / RATE_HZ;
            sent = Instant::now();
            if client
                .send_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))
                .is_err()
            {
                errors += 1;
                continue;
            }
        }
        // Poll until the answer is there or the next cycle is due.
        let got = loop {
            match client.poll() {
                Ok(Some(r)) => {
                    rtt_us.push(sent.elapsed().as_secs_f64() * 1e6);
                    peak = peak.max(r.f_max);
                    forces.clear();
                    forces.extend_from_slice(r.force_slice());
                    break true;
                }
                Ok(None) if Instant::now() < next => {}
                Ok(None) => break false,
                // No answer within the timeout: dropped; the next cycle sends afresh.
                Err(fopd::ClientError::Timeout) => {
                    timeouts += 1;
                    break false;
                }
                Err(e) => return Err(e.into()),
            }
        };
        if got {
            answered += 1;
        } else {
            missed += 1;
        }
        // ... here the controller would command `forces` to the fingers ...
    }
    let elapsed = start.elapsed().as_secs_f64();
    let p = Percentiles::of(&mut rtt_us);
    println!(
        "{cycles} cycles in {elapsed:.3} s ({:.1} Hz): {answered} answers, {missed} cycles without a fresh answer ({timeouts} timeouts), {errors} errors, peak F_max {peak:.2} N",
        f64::from(cycles) / elapsed
    );
    println!(
        "round trip us: p50 {:.2} p90 {:.2} p99 {:.2} p99.9 {:.2} max {:.2} mean {:.2} (n {})",
        p.p50, p.p90, p.p99, p.p999, p.max, p.mean, p.n
    );
    println!(
        "last forces (object frame, N): {:?}",
        forces
            .iter()
            .map(|f| [f[0], f[1], f[2]])
            .collect::<Vec<_>>()
    );
    // A late unregister is not a failure of the loop: the daemon frees the slot when the
    // client's port closes.
    if let Err(e) = client.unregister() {
        eprintln!("unregister: {e}");
    }
    if let Some((stop, thread)) = own {
        stop.stop();
        if let Ok(Ok(summary)) = thread.join()
            && let Some(log) = summary.log
        {
            for f in log.files {
                println!(
                    "log: {} (try `fop replay --export csv solves.csv` on it)",
                    f.display()
                );
            }
        }
    }
    Ok(())
}
