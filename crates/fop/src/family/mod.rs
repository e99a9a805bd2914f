//! Families of FOPs (§II-F, §VII): force closure, instant forces, worst case over a wrench
//! box, contact search, trajectories — built on warm start and short-circuiting.
//!
//! Many applications solve not one FOP but many related ones. Two facts make that much
//! cheaper than solving each from scratch:
//! - *warm start* (§VII-A): neighbouring problems have neighbouring solutions, so each solve
//!   starts from the previous one ([`Solver::solve`](crate::Solver::solve) does this);
//! - *short-circuiting* (§VII-B): a family usually asks for an extremum, and a member that
//!   provably cannot change it need not be solved to optimality. For a maximum (closure
//!   measure, worst case) the upper target U = current worst stops a member once it holds
//!   forces below U (primal); for a minimum (best pose) the lower target L = current best
//!   stops it once its dual proves it above L, and a previous dual vector can even reject it
//!   with zero Newton steps.
//!
//! Every family reports the Newton steps it spent ([`FamilyStats`]), so the savings can be
//! measured (`cargo run --release --example paper_experiment`, `BENCHMARKS.md`).
//!
//! | family | entry point |
//! |---|---|
//! | force closure, measure G, eq. (19) certificate | [`force_closure`] |
//! | instant feasible forces, eq. (11) | [`InstantForces`] |
//! | worst case over a wrench box | [`worst_case`] |
//! | best case over hand poses | [`hill_climb`] |
//! | a stream of wrenches | [`trajectory()`] |
//!
//! # Example: is a grasp force closure, and what is its worst case under a disturbance?
//!
//! ```
//! use fop::family::{BoxOptions, ClosureOptions, WrenchBox, force_closure, worst_case};
//! use fop::{Contact, Objective, Problem, Settings, Solver, Status};
//!
//! // Three fingers at 120° around a 4 cm cylinder, and a palm below it.
//! let c = |p: [f64; 3], n: [f64; 3]| Contact::point(p, n, 0.5);
//! let problem = Problem {
//!     contacts: vec![
//!         c([0.04, 0.0, 0.0], [-1.0, 0.0, 0.0]),
//!         c([-0.02, 0.034641016, 0.0], [0.5, -0.866025404, 0.0]),
//!         c([-0.02, -0.034641016, 0.0], [0.5, 0.866025404, 0.0]),
//!         c([0.0, 0.0, -0.03], [0.0, 0.0, 1.0]),
//!     ],
//!     wrench: [0.0, 0.0, -4.905, 0.0, 0.0, 0.0],
//!     objective: Objective::MaxForce,
//! };
//!
//! // Force closure: every unit wrench ±e_k can be resisted; G is the largest force needed.
//! let closure = force_closure(&problem, Settings::with_rel_tol(1e-4), &ClosureOptions::default())?;
//! assert!(closure.is_closure());
//! assert!(closure.measure_lower <= closure.measure);
//!
//! // The worst case over gravity ± a disturbance: 64 box vertices, warm-started and
//! // short-circuited, with a certified bracket on the largest optimal force.
//! let bx = WrenchBox {
//!     lower: [-1.0, -1.0, -6.0, -0.02, -0.02, -0.02],
//!     upper: [1.0, 1.0, -4.0, 0.02, 0.02, 0.02],
//! };
//! let mut solver = Solver::new(&problem, Settings::with_rel_tol(1e-4))?;
//! let w = worst_case(&mut solver, &bx, &BoxOptions::default())?;
//! assert_eq!(w.status, Status::Optimal);
//! assert!(w.lower_bound <= w.value);
//! println!("worst case {:.3} N at {:?} ({} Newton steps)", w.value, w.vertex, w.stats.newton_steps);
//! # Ok::<(), fop::SetupError>(())
//! ```

pub mod closure;
pub mod dual;
pub mod instant;
pub mod members;
pub mod search;
pub mod trajectory;
pub mod unit;
pub mod wrench_box;

pub use closure::{
    Closure, ClosureFailure, ClosureOptions, Origin, Verdict, force_closure, force_closure_with,
};
pub use dual::dual_bound;
pub use instant::{InstantError, InstantForces};
pub use members::{FamilyStats, MaxOptions, MaxSummary, Member, evaluate_max, summarise_max};
pub use search::{Evaluation, Outcome, SearchOptions, SearchResult, hill_climb};
pub use trajectory::trajectory;
pub use unit::{UnitWrenches, contact_centroid, wrench_from_global, wrench_to_global};
pub use wrench_box::{BoxOptions, CENTRE, VertexOrder, WorstCase, WrenchBox, worst_case};
