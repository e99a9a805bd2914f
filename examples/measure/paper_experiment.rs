//! Reproduces the experiment of Boyd & Wegbreit §VIII with fop-models' seeded scene generator
//! (bars, rods, boxes, barbells; hand of 4 fingers + palm, M = 5, μ = 0.5) at ε_rel = 1%, and
//! prints the tables beside the paper's figures (markdown, for `BENCHMARKS.md`).
//!
//! ```text
//! cargo run --release --example paper_experiment [-- --fops 10000 --boxes 200 --searches 100 --seed 1 --method barrier]
//! ```
//!
//! `--method barrier` (the default) is the paper's method; `--method auto` is fop's default
//! (primal–dual cold solves, barrier warm starts).
//!
//! 1. single FOPs: share infeasible, Newton steps (mean, std, min, max), time per FOP;
//! 2. worst case over a ±25% wrench box (64 vertices + centre): Newton steps per FOP cold,
//!    cold + short-circuit, warm, warm + short-circuit, for two vertex orders;
//! 3. best hand pose by hill climbing (30 FOPs) with the same four configurations;
//! 4. force closure (12 unit FOPs) cold, warm, with short-circuit.

use std::time::Instant;

use fop::family::{
    BoxOptions, ClosureOptions, SearchOptions, VertexOrder, WrenchBox, force_closure, hill_climb,
    worst_case,
};
use fop::{Contact, Method, Objective, Settings, Solver, Status};
use fop_models::{Pose, Scene, SceneGenerator, grasp_into, place_contacts};

use fop_workspace::arg;

const REL_TOL: f64 = 1e-2;

/// The method of `--method` (default: the paper's barrier method).
fn method() -> Method {
    Method::from_name(&arg("--method", "barrier".to_string()))
        .expect("--method: auto, primal-dual or barrier")
}

fn settings() -> Settings {
    Settings {
        method: method(),
        ..Settings::with_rel_tol(REL_TOL)
    }
}

/// Feasible scenes (the nominal FOP holds), for the family experiments.
fn feasible_scenes(seed: u64, count: usize) -> Vec<Scene> {
    SceneGenerator::new(seed)
        .filter(|s| {
            let mut solver = Solver::new(&s.problem(Objective::MaxForce), settings()).unwrap();
            solver.solve().status == Status::Optimal
        })
        .take(count)
        .collect()
}

fn single_fops(seed: u64, n: usize) {
    let mut steps = Vec::with_capacity(n);
    let mut infeasible = 0usize;
    let mut other = 0usize;
    let mut solve_time = 0.0;
    for scene in SceneGenerator::new(seed).take(n) {
        let problem = scene.problem(Objective::MaxForce);
        let mut solver = Solver::new(&problem, settings()).unwrap();
        let t = Instant::now();
        let sol = solver.solve_cold();
        solve_time += t.elapsed().as_secs_f64();
        match sol.status {
            Status::Optimal => {}
            s if s.is_infeasible() => infeasible += 1,
            _ => other += 1,
        }
        steps.push(f64::from(sol.steps.total()));
    }
    let mean = steps.iter().sum::<f64>() / n as f64;
    let std = (steps.iter().map(|s| (s - mean) * (s - mean)).sum::<f64>() / n as f64).sqrt();
    let min = steps.iter().copied().fold(f64::INFINITY, f64::min);
    let max = steps.iter().copied().fold(0.0, f64::max);
    println!("## 1. {n} single FOPs (seed {seed}, cold solves)\n");
    println!("| | paper | fop |");
    println!("|---|---|---|");
    println!(
        "| infeasible | ≈ 10% | {:.1}% |",
        100.0 * infeasible as f64 / n as f64
    );
    println!("| failed (limit / numerical) | – | {other} |");
    println!("| Newton steps mean | ≈ 10 | {mean:.2} |");
    println!("| std | ≈ 2 | {std:.2} |");
    println!("| min | 3 | {min} |");
    println!("| max | 16 | {max} |");
    println!(
        "| time per FOP | ≈ 400 µs (3 GHz P4) | {:.1} µs |",
        1e6 * solve_time / n as f64
    );
    println!(
        "| time per Newton step | ≈ 40 µs | {:.2} µs |\n",
        1e6 * solve_time / steps.iter().sum::<f64>()
    );
}

const CONFIGS: [(&str, bool, bool); 4] = [
    ("cold", false, false),
    ("cold + S/C", false, true),
    ("warm", true, false),
    ("warm + S/C", true, true),
];

fn wrench_boxes(scenes: &[Scene]) {
    println!(
        "## 2. Worst case over a ±25% wrench box ({} feasible scenes, 65 FOPs each)\n",
        scenes.len()
    );
    println!("Newton steps per FOP (all 65 FOPs of a box counted, centre included).\n");
    println!(
        "| | paper | fop, natural order | fop, gradient order | short-circuited (gradient) | µs per box (gradient) |"
    );
    println!("|---|---|---|---|---|---|");
    let paper = [10.6, 7.0, 4.0, 3.9];
    for (k, (name, warm, sc)) in CONFIGS.iter().enumerate() {
        let mut cells = Vec::new();
        let mut sc_share = 0.0;
        let mut time = 0.0;
        for order in [VertexOrder::Natural, VertexOrder::Gradient] {
            let mut steps = 0u64;
            let mut fops = 0usize;
            let mut short = 0usize;
            let t = Instant::now();
            for s in scenes {
                let problem = s.problem(Objective::MaxForce);
                let mut solver = Solver::new(&problem, settings()).unwrap();
                let bx = WrenchBox::around(&problem.wrench, 0.25);
                let opts = BoxOptions {
                    warm_start: *warm,
                    short_circuit: *sc,
                    order,
                    threads: 1,
                };
                let w = worst_case(&mut solver, &bx, &opts).unwrap();
                steps += w.stats.newton_steps;
                fops += w.stats.fops;
                short += w.stats.short_circuited;
            }
            if order == VertexOrder::Gradient {
                time = 1e6 * t.elapsed().as_secs_f64() / scenes.len() as f64;
                sc_share = 100.0 * short as f64 / fops as f64;
            }
            cells.push(format!("{:.2}", steps as f64 / fops as f64));
        }
        println!(
            "| {name} | {} | {} | {} | {sc_share:.0}% | {time:.0} |",
            paper[k], cells[0], cells[1]
        );
    }
    println!();
}

/// The contacts of `scene` with its hand moved by `x` = (translation, rotation vector) in
/// the hand frame; false when a finger misses the object.
fn posed_contacts(
    scene: &Scene,
    x: &[f64],
    scratch: &mut Vec<Contact>,
    out: &mut [Contact],
) -> bool {
    let delta = Pose::new([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
    let pose = scene.hand_pose.compose(&delta);
    if grasp_into(&scene.object, &scene.hand, &pose, scratch) != out.len() {
        return false;
    }
    for (o, c) in out
        .iter_mut()
        .zip(place_contacts(scratch, &scene.object_pose))
    {
        *o = c;
    }
    true
}

fn contact_search(scenes: &[Scene]) {
    println!(
        "## 3. Best hand pose by hill climbing ({} feasible scenes, 30 FOPs each)\n",
        scenes.len()
    );
    println!("Newton steps per FOP (zero-step dual rejections count as FOPs with 0 steps).\n");
    println!(
        "| | paper | fop | rejected by target | rejected with 0 steps | warm start kept | final F vs start |"
    );
    println!("|---|---|---|---|---|---|---|");
    let paper = [10.6, 9.7, 4.6, 3.0];
    let step = [0.005, 0.005, 0.005, 0.05, 0.05, 0.05];
    for (k, (name, warm, sc)) in CONFIGS.iter().enumerate() {
        let (mut steps, mut fops, mut target, mut zero) = (0u64, 0usize, 0usize, 0usize);
        let mut kept = 0usize;
        let mut gain = 0.0;
        let mut counted = 0usize;
        for s in scenes {
            let problem = s.problem(Objective::MaxForce);
            let mut solver = Solver::new(&problem, settings()).unwrap();
            let mut scratch = Vec::with_capacity(problem.contacts.len());
            let mut map = |x: &[f64], out: &mut [Contact]| posed_contacts(s, x, &mut scratch, out);
            let opts = SearchOptions {
                warm_start: *warm,
                short_circuit: *sc,
                dual_rejection: *sc,
                max_evaluations: 30,
                ..SearchOptions::default()
            };
            let r = hill_climb(&mut solver, &[0.0; 6], &step, &mut map, &opts).unwrap();
            steps += r.stats.newton_steps;
            fops += r.stats.fops;
            target += r.stats.short_circuited;
            zero += r.stats.zero_step;
            kept += r.stats.warm_started;
            let start = r.evaluations[0].value;
            if start.is_finite() && r.value.is_finite() {
                gain += r.value / start;
                counted += 1;
            }
        }
        let solved = fops - zero;
        println!(
            "| {name} | {} | {:.2} | {:.0}% | {:.0}% | {:.0}% | {:.3} |",
            paper[k],
            steps as f64 / fops as f64,
            100.0 * target as f64 / fops as f64,
            100.0 * zero as f64 / fops as f64,
            100.0 * kept as f64 / solved.max(1) as f64,
            gain / counted.max(1) as f64
        );
    }
    println!();
}

fn closure(scenes: &[Scene]) {
    println!(
        "## 4. Force closure, 12 unit FOPs ({} feasible scenes)\n",
        scenes.len()
    );
    println!("| | Newton steps per unit FOP | in closure |");
    println!("|---|---|---|");
    for (name, warm, sc) in [
        ("cold", false, false),
        ("warm", true, false),
        ("cold + S/C", false, true),
    ] {
        let (mut steps, mut fops, mut yes) = (0u64, 0usize, 0usize);
        for s in scenes {
            let problem = s.problem(Objective::MaxForce);
            let opts = ClosureOptions {
                warm_start: warm,
                short_circuit: sc,
                ..ClosureOptions::default()
            };
            let r = force_closure(&problem, settings(), &opts).unwrap();
            steps += r.stats.newton_steps;
            fops += r.stats.fops;
            yes += usize::from(r.is_closure());
        }
        println!(
            "| {name} | {:.2} | {yes} |",
            steps as f64 / fops.max(1) as f64
        );
    }
    println!();
}

fn main() {
    let seed = arg::<u64>("--seed", 1);
    let n = arg::<usize>("--fops", 10_000);
    let boxes = arg::<usize>("--boxes", 200);
    let searches = arg::<usize>("--searches", 100);
    println!(
        "# Paper experiment (§VIII), ε_rel = {REL_TOL}, seed {seed}, method {}\n",
        method().name()
    );
    single_fops(seed, n);
    let scenes = feasible_scenes(seed + 1, boxes.max(searches));
    wrench_boxes(&scenes[..boxes.min(scenes.len())]);
    contact_search(&scenes[..searches.min(scenes.len())]);
    closure(&scenes[..searches.min(scenes.len())]);
}
