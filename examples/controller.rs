//! A 1 kHz controller loop against fopd: register the grasp once, then every millisecond
//! send the wrench the motion needs (with the object's pose, for the Foxglove scene) and pick
//! up the answer without ever blocking; a cycle whose answer is late keeps the previous
//! forces and counts a miss.
//!
//! ```text
//! cargo run --release --example controller                      # starts its own daemon
//! cargo run --release --example controller -- --service fopd    # uses a running `fopd`
//! ```
//!
//! Without `--service` the example starts a daemon in this process (logging to
//! `<tmp>/fopd-controller-example`), so it runs with nothing else set up.

use std::time::{Duration, Instant};

use fopd::{Client, ClientOptions, Config, Daemon, ServerMode, WaitMode};

const RATE_HZ: f64 = 1000.0;
const SECONDS: f64 = 2.0;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let given = args
        .iter()
        .position(|a| a == "--service")
        .and_then(|i| args.get(i + 1).cloned());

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
    opts.wait = WaitMode::Event;
    opts.timeout = Duration::from_millis(20);
    let mut client = Client::connect(opts)?;
    // The demo's hand and box (fop-models): five contacts, 0.5 kg on a figure-eight.
    client.register_with_object(
        &fopd::demo::demo_grasp(),
        &fop::Settings::default(),
        fopd::demo::DEMO_OBJECT_SIZE,
    )?;
    println!("registered session {} on {service}", client.session());

    let period = Duration::from_secs_f64(1.0 / RATE_HZ);
    let cycles = (SECONDS * RATE_HZ) as u32;
    let start = Instant::now();
    let (mut answered, mut missed, mut timeouts, mut peak) = (0u32, 0u32, 0u32, 0.0f64);
    let mut forces: Vec<[f64; 6]> = Vec::new();
    for k in 0..cycles {
        // Wait for the cycle's start.
        let due = start + period * k;
        while Instant::now() < due {
            std::hint::spin_loop();
        }
        // The answer to last cycle's request, if it is there.
        if client.is_pending() {
            match client.poll() {
                Ok(Some(r)) => {
                    answered += 1;
                    peak = peak.max(r.f_max);
                    forces.clear();
                    forces.extend_from_slice(r.force_slice());
                }
                Ok(None) => missed += 1,
                // No answer within the timeout: dropped; the next cycle sends afresh.
                Err(fopd::ClientError::Timeout) => {
                    missed += 1;
                    timeouts += 1;
                }
                Err(e) => return Err(e.into()),
            }
        }
        // This cycle's wrench, if the previous request is done (else keep the old forces).
        if !client.is_pending() {
            let t = f64::from(k) / RATE_HZ;
            client.send_at(fopd::demo::wrench_at(t), fopd::demo::pose_at(t))?;
        }
        // ... here the controller would command `forces` to the fingers ...
    }
    println!(
        "{cycles} cycles in {:.2} s: {answered} answers, {missed} cycles without a fresh answer ({timeouts} timeouts), peak F_max {peak:.2} N",
        start.elapsed().as_secs_f64()
    );
    println!(
        "last forces (object frame, N): {:?}",
        forces
            .iter()
            .map(|f| [f[0], f[1], f[2]])
            .collect::<Vec<_>>()
    );
    client.unregister()?;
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
