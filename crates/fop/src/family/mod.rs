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
//! | a stream of wrenches | [`trajectory`] |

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
