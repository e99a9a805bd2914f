//! # fop — certified grasp force optimization
//!
//! Solves the force optimization problem (FOP) of Boyd & Wegbreit, "Fast computation of
//! optimal contact forces" (IEEE T-RO 2007): given M contacts with friction cones and an
//! external wrench w, find contact forces f_i with Σ A_i f_i + w = 0, f_i ∈ K_i, minimising
//! max_i ‖f_i‖ (or Σ‖f_i‖, Σ‖f_i‖², max_i f_z,i), with a custom primal barrier method whose
//! Newton step costs O(M).
//!
//! Every answer is certified:
//! - `Optimal`: `lower_bound ≤ F* ≤ value` with `value − lower_bound` within tolerance; the
//!   bound comes from a dual vector v (`Solution::dual`, also ∂F*/∂w).
//! - `Infeasible`: a [`Certificate`] v with A_iᵀv (+ bound multipliers) in every dual cone K_i*
//!   and a positive drive vᵀw, which no contact forces can overcome.
//!
//! ## Duals and why the bounds hold
//! With y_i = A_iᵀv + (α_i − β_i)e_z (α_i, β_i ≥ 0 multiply the normal-force bounds
//! f_z ≤ max_i, f_z ≥ min_i) and N = vᵀw − Σα_i max_i + Σβ_i min_i, weak duality of the
//! Lagrangian obj(f) + vᵀ(Af + w) gives, for *any* v, α, β:
//!
//! | objective     | lower bound                          | inner infimum used                                 |
//! |---------------|--------------------------------------|----------------------------------------------------|
//! | `max_force`   | N / Σ_i dist(y_i, K_i*)              | inf_{f∈K} max‖f_i‖ + Σy_iᵀf_i = 0 iff Σ dist ≤ 1     |
//! | `sum_force`   | N / max_i dist(y_i, K_i*)            | inf_{f∈K} ‖f‖ + yᵀf = 0 iff dist(y, K*) ≤ 1          |
//! | `sum_squares` | N² / Σ_i dist(y_i, K_i*)² (N > 0)    | inf_{f∈K} ‖f‖² + yᵀf = −dist(y, K*)²/4, optimised scale |
//! | `max_normal`  | N / Σ_i λ_i, λ_i = min{λ ≥ 0 : y_i + λe_z ∈ K_i*} | the multipliers of f_z,i ≤ F sum to 1   |
//!
//! (dist(y, K*) = max{−yᵀf : f ∈ K, ‖f‖ ≤ 1}.) The solver evaluates these at v = ν/t, α and β
//! from the barrier; at the central point of parameter t the gap is at most Θ/t. For soft
//! contacts dist has no closed form; any point of K* gives an upper bound on the distance and
//! hence a valid (slightly weaker) bound, and the solver computes a near-exact projection.
//!
//! Infeasibility (Farkas): y_i ∈ K_i* for all i and N > 0 together contradict any feasible f,
//! since 0 = vᵀ(Af + w) ≥ Σ(y_i − (α_i − β_i)e_z)ᵀf_i + vᵀw ≥ N.
//!
//! ## Allocation
//! [`Solver::new`] allocates all storage. `solve`, `set_wrench`, `set_contact`, `set_mu` and
//! `set_targets` never allocate.

#![warn(missing_docs)]

pub mod batch;
mod dense;
pub mod family;
mod frame;
pub mod gradient;
mod lane_soc;
mod lanes;
pub mod model;
pub mod problem;
pub mod settings;
mod soc;
pub mod solution;
mod solver;

pub use model::{ContactModel, PointContact, SoftContact};
pub use problem::{Contact, Field, Objective, Problem, SetupError};
pub use settings::{Method, Settings};
pub use solution::{Certificate, Solution, Status, Steps};
pub use solver::NewtonSystem;
/// # Example: solve, then follow a changing wrench with warm starts
///
/// ```
/// use fop::{Contact, Objective, Problem, Settings, Solver, Status};
///
/// // A two-finger pinch with a thumb under a 0.5 kg part (torques about the origin).
/// let problem = Problem {
///     contacts: vec![
///         Contact::point([0.04, 0.01, 0.0], [-1.0, 0.0, 0.0], 0.5),
///         Contact::point([-0.04, 0.01, 0.0], [1.0, 0.0, 0.0], 0.5),
///         Contact::point([0.0, -0.04, 0.0], [0.0, 1.0, 0.0], 0.5),
///     ],
///     wrench: [0.0, 0.0, -4.905, 0.0, 0.0, 0.0],
///     objective: Objective::MaxForce,
/// };
/// let mut solver = Solver::new(&problem, Settings::with_rel_tol(1e-6))?; // allocates
/// let sol = solver.solve(); // allocates nothing
/// assert_eq!(sol.status, Status::Optimal);
/// assert!(sol.lower_bound <= sol.value && sol.value - sol.lower_bound <= 1e-6 * sol.value);
///
/// // The next wrench is close to the last one: the solve starts from the last answer when
/// // that point is usable (`warm_started` says whether it was).
/// solver.set_wrench([0.0, 0.0, -5.0, 0.0, 0.0, 0.0])?;
/// let warm = solver.solve();
/// assert_eq!(warm.status, Status::Optimal);
/// println!("{} Newton steps, warm start: {}", warm.steps.total(), warm.warm_started);
/// # Ok::<(), fop::SetupError>(())
/// ```
pub use solver::Solver;
