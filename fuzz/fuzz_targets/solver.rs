//! The solver on structured random grasps: 1–12 contacts around an object (point or soft,
//! with or without normal-force bounds, any objective), a wrench of gravity scale, one cold
//! solve and up to three warm-started ones with new wrenches, as a controller sends them.
//! Every solve must end with a decided status (optimal, infeasible, practically infeasible)
//! whose answer the independent checks of `src/check.rs` accept (forces hold the object,
//! the bound is proved, an infeasibility certificate is valid): never a panic, a NaN or an
//! undecided status. The input bytes are the grasp's parameters, read in a fixed order, so
//! that a mutation changes one parameter.
#![no_main]

use fop::{Contact, Objective, Problem, Settings};
use libfuzzer_sys::fuzz_target;

/// The independent checks of solver answers, the workspace's own file (included rather than
/// depended on, so that the fuzz build does not build the workspace crate's benchmark
/// dependencies).
#[path = "../../src/check.rs"]
#[allow(dead_code)]
mod check;

use check::verify_solution;

/// The input as a stream of parameters; zeros once it runs out.
struct Params<'a>(&'a [u8]);

impl Params<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    /// A number in [0, 1] from two bytes.
    fn unit(&mut self) -> f64 {
        let v = u16::from_le_bytes([self.byte(), self.byte()]);
        f64::from(v) / f64::from(u16::MAX)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// A unit vector from two angles.
    fn direction(&mut self) -> [f64; 3] {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        [r * phi.cos(), r * phi.sin(), z]
    }

    fn wrench(&mut self) -> [f64; 6] {
        let f = self.range(0.0, 30.0);
        let d = self.direction();
        let t = self.range(0.0, 1.0);
        let e = self.direction();
        [f * d[0], f * d[1], f * d[2], t * e[0], t * e[1], t * e[2]]
    }
}

fn grasp(p: &mut Params) -> (Problem, Settings, usize) {
    let head = p.byte();
    let m = 1 + usize::from(head % 12);
    let objective = Objective::ALL[usize::from(head / 12) % Objective::ALL.len()];
    let flags = p.byte();
    let rel_tol = if flags & 1 == 0 { 1e-3 } else { 1e-6 };
    let solves = 1 + usize::from((flags >> 1) % 4);
    let radius = p.range(0.01, 0.15);
    let centre = [
        p.range(-0.05, 0.05),
        p.range(-0.05, 0.05),
        p.range(-0.05, 0.05),
    ];
    let mut contacts = Vec::with_capacity(m);
    for _ in 0..m {
        let d = p.direction();
        let tilt = p.direction();
        let t = p.range(0.0, 0.6);
        let kind = p.byte();
        let position = [
            centre[0] + radius * d[0],
            centre[1] + radius * d[1],
            centre[2] + radius * d[2],
        ];
        let normal = [
            -d[0] + t * tilt[0],
            -d[1] + t * tilt[1],
            -d[2] + t * tilt[2],
        ];
        let mu = p.range(0.1, 1.2);
        let mut c = if kind & 1 != 0 {
            Contact::soft(position, normal, mu, p.range(0.001, 0.03))
        } else {
            Contact::point(position, normal, mu)
        };
        if kind & 2 != 0 {
            c.max_normal = Some(p.range(2.0, 100.0));
        }
        if kind & 4 != 0 {
            // Below every upper bound (at least 2.0): equal bounds are refused, rightly
            // (`min_normal` must be less than `max_normal`), and not what this target fuzzes.
            c.min_normal = Some(p.range(0.0, 1.5));
        }
        contacts.push(c);
    }
    let wrench = p.wrench();
    let settings = Settings {
        rel_tol,
        ..Settings::default()
    };
    (
        Problem {
            contacts,
            wrench,
            objective,
        },
        settings,
        solves,
    )
}

fn json(problem: &Problem) -> String {
    fop_models::format::ProblemFile::from_problem(None, problem).to_json_line()
}

fuzz_target!(|data: &[u8]| {
    let mut p = Params(data);
    let (mut problem, settings, solves) = grasp(&mut p);
    let first = json(&problem);
    let mut solver = match fop::Solver::new(&problem, settings) {
        Ok(s) => s,
        Err(e) => panic!("a valid grasp is refused: {e}: {first}"),
    };
    let mut wrenches = vec![problem.wrench];
    for k in 0..solves {
        if k > 0 {
            problem.wrench = p.wrench();
            wrenches.push(problem.wrench);
            solver
                .set_wrench(problem.wrench)
                .unwrap_or_else(|e| panic!("a finite wrench is refused: {e}"));
        }
        let sol = solver.solve();
        if let Err(e) = verify_solution(&problem, sol, settings.rel_tol, settings.abs_tol) {
            panic!(
                "solve {k} of {solves} (rel_tol {}, warm start {}): {e}: {:?} value {} bound {}\nproblem (first wrench): {first}\nwrenches solved in turn: {wrenches:?}",
                settings.rel_tol, settings.warm_start, sol.status, sol.value, sol.lower_bound,
            );
        }
    }
});
