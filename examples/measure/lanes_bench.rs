//! Throughput of `BatchSolver` on random grasps, through the lanes and through the
//! one-problem path side by side (the issue-24 measurement; BENCHMARKS.md).
//!
//! The grasps are `fop.solve_arrays`'s benchmark grasps: M point contacts on a sphere of
//! radius 5 cm with inward normals, μ uniform in [0.3, 1), wrench forces N(0, 5²) and torques
//! N(0, 0.1²), seeded. Problems are filled into a reused `Problem` from flat arrays and the
//! answers' status, value and bound written to flat arrays, as `solve_arrays` does.
//!
//!     cargo run --release --example lanes_bench -- [count] [M] [rel_tol] [threads] [rounds] [mode]
//!
//! mode: `both` (default: alternating rounds, one line each), `lanes` or `single` (one run,
//! for callgrind: `valgrind --tool=callgrind target/release/examples/lanes_bench 4000 5 1e-3 1 1 lanes`).
use std::time::Instant;

use fop::batch::BatchSolver;
use fop::{Contact, Objective, Problem, Settings, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Flat arrays of `n` grasps of `m` contacts: positions and normals (n·m·3), μ (n·m),
/// wrenches (n·6).
struct Grasps {
    m: usize,
    pos: Vec<f64>,
    nor: Vec<f64>,
    mu: Vec<f64>,
    w: Vec<f64>,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box–Muller.
    let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn grasps(n: usize, m: usize, seed: u64) -> Grasps {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = Grasps {
        m,
        pos: vec![],
        nor: vec![],
        mu: vec![],
        w: vec![],
    };
    for _ in 0..n {
        for _ in 0..m {
            let d = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
            let k = 1.0 / (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            for x in d {
                g.pos.push(0.05 * x * k);
                g.nor.push(-x * k);
            }
            g.mu.push(rng.random_range(0.3..1.0));
        }
        for k in 0..6 {
            let s = if k < 3 { 5.0 } else { 0.1 };
            g.w.push(s * normal(&mut rng));
        }
    }
    g
}

#[derive(Clone, Copy, Default)]
struct Row {
    status: u8,
    value: f64,
    lower: f64,
}

fn run(batch: &BatchSolver, g: &Grasps, out: &mut [Row]) -> f64 {
    let m = g.m;
    let t = Instant::now();
    batch.solve_with(
        out,
        |i, p: &mut Problem| {
            p.contacts
                .resize(m, Contact::point([0.0; 3], [0.0, 0.0, 1.0], 1.0));
            for (j, c) in p.contacts.iter_mut().enumerate() {
                let k = i * m + j;
                c.position.copy_from_slice(&g.pos[3 * k..3 * k + 3]);
                c.normal.copy_from_slice(&g.nor[3 * k..3 * k + 3]);
                c.mu = g.mu[k];
            }
            p.wrench.copy_from_slice(&g.w[6 * i..6 * i + 6]);
            p.objective = Objective::MaxForce;
        },
        |_, r, o| {
            if let Ok(s) = r {
                *o = Row {
                    status: s.status as u8,
                    value: s.value,
                    lower: s.lower_bound,
                };
            }
        },
    );
    out.len() as f64 / t.elapsed().as_secs_f64()
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let n: usize = arg(1, "100000").parse().unwrap();
    let m: usize = arg(2, "5").parse().unwrap();
    let tol: f64 = arg(3, "1e-3").parse().unwrap();
    let threads: usize = arg(4, "2").parse().unwrap();
    let rounds: usize = arg(5, "3").parse().unwrap();
    let mode = arg(6, "both");
    let g = grasps(n, m, 1);
    let settings = Settings::with_rel_tol(tol);
    let lanes = BatchSolver::new(settings, Some(threads)).unwrap();
    let single = BatchSolver::new(settings, Some(threads))
        .unwrap()
        .lanes(false);
    let mut a_out = vec![Row::default(); n];
    let mut b_out = vec![Row::default(); n];
    for round in 0..rounds {
        let (ra, rb) = match mode.as_str() {
            "lanes" => (run(&lanes, &g, &mut a_out), f64::NAN),
            "single" => (f64::NAN, run(&single, &g, &mut b_out)),
            _ => (run(&lanes, &g, &mut a_out), run(&single, &g, &mut b_out)),
        };
        println!(
            "round {round}: n {n} M {m} tol {tol:e} threads {threads}: lanes {:.0}/s single {:.0}/s ratio {:.2}",
            ra,
            rb,
            ra / rb
        );
    }
    if mode == "both" {
        let mut differ = 0;
        let mut opt = 0;
        for (x, y) in a_out.iter().zip(&b_out) {
            differ += (x.status != y.status) as usize;
            opt += (x.status == Status::Optimal as u8) as usize;
            if x.status == Status::Optimal as u8 && y.status == x.status {
                assert!(x.lower <= y.value * (1.0 + 1e-9) && y.lower <= x.value * (1.0 + 1e-9));
            }
        }
        println!("optimal {opt} of {n}; status differs in {differ}");
    }
}
