//! Replay analysis: read an fopd MCAP log (checked record by record, as `fop replay` does),
//! pair each request with its response, and summarise each session: its registers (each
//! solves the grasp once), and its solves (the `solve` requests, as the demo and `fop replay`
//! count them): how many, statuses, Newton steps, server solve time, and each contact's peak
//! force.
//!
//! ```text
//! cargo run --release -p fopd -- demo                                   # writes <tmp>/fopd-demo/*.mcap
//! cargo run --release -p fop-examples --example replay_analysis         # the newest demo log
//! cargo run --release -p fop-examples --example replay_analysis -- LOG.mcap
//! ```
//!
//! For a table to load in a notebook, `fop replay --export csv solves.csv LOG.mcap` writes
//! one row per solve; `--export ros2 bag.mcap` writes a ROS 2 bag.

use std::collections::BTreeMap;
use std::path::PathBuf;

use fop_log::{LogRequest, LogResponse, TOPIC_REQUEST, TOPIC_RESPONSE, read_log};

#[derive(Default)]
struct Session {
    registers: u64,
    solves: u64,
    statuses: BTreeMap<String, u64>,
    steps: Vec<u32>,
    solve_us: Vec<f64>,
    peak: Vec<f64>,
}

fn newest_demo_log() -> Option<PathBuf> {
    let dir = std::env::temp_dir().join("fopd-demo");
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .max_by_key(|p| std::fs::metadata(p).and_then(|m| m.modified()).ok())
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = match std::env::args().nth(1) {
        Some(p) => PathBuf::from(p),
        None => newest_demo_log()
            .ok_or("no log given and none in <tmp>/fopd-demo: run `cargo run --release -p fopd -- demo` first")?,
    };
    let read = read_log(&path, &[TOPIC_REQUEST, TOPIC_RESPONSE])?;
    println!("{}: {}", path.display(), read.state.describe());
    let requests: Vec<LogRequest> = read.messages[0]
        .iter()
        .map(|b| serde_json::from_slice(b))
        .collect::<Result<_, _>>()?;
    let responses: BTreeMap<u64, LogResponse> = read.messages[1]
        .iter()
        .map(|b| serde_json::from_slice::<LogResponse>(b).map(|r| (r.id, r)))
        .collect::<Result<_, _>>()?;

    let mut sessions: BTreeMap<u64, Session> = BTreeMap::new();
    for q in &requests {
        let Some(r) = responses.get(&q.id) else {
            continue;
        };
        // Exactly the rows that `fop replay --export` writes: the solves, and the first solve
        // of each register (counted apart, as `fop replay` counts it).
        if fop_log::export::as_solve(q, Some(r)).is_none() {
            continue;
        }
        let s = sessions.entry(r.session).or_default();
        if q.kind == "register" {
            s.registers += 1;
            continue;
        }
        s.solves += 1;
        *s.statuses.entry(r.status.clone()).or_default() += 1;
        s.steps.push(r.newton_steps);
        s.solve_us.push(r.solve_ns as f64 / 1e3);
        let forces = fop_log::export::held_forces(r);
        s.peak.resize(s.peak.len().max(forces.len()), 0.0);
        for (i, f) in forces.iter().enumerate() {
            s.peak[i] = s.peak[i].max((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt());
        }
    }
    for (id, s) in &mut sessions {
        let mut steps: Vec<f64> = s.steps.iter().map(|&n| f64::from(n)).collect();
        println!(
            "session {id}: {} register, {} solves, {:?}",
            s.registers, s.solves, s.statuses
        );
        println!(
            "  Newton steps p50 {} p99 {} max {}",
            percentile(&mut steps, 0.5),
            percentile(&mut steps, 0.99),
            percentile(&mut steps, 1.0)
        );
        println!(
            "  solve time p50 {:.1} µs p99 {:.1} µs",
            percentile(&mut s.solve_us, 0.5),
            percentile(&mut s.solve_us, 0.99)
        );
        for (i, p) in s.peak.iter().enumerate() {
            println!("  contact {i}: peak force {p:.3} N");
        }
    }
    Ok(())
}
