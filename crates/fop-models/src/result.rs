//! The result line of a solved problem, as `fop solve` prints it.
//!
//! One JSON object per problem: `name`, `line`, `status` (`"optimal"`, `"infeasible"` or
//! `"error"`), `solver_status` (the solver's own [`fop::Status::name`]), `error` (text, for
//! errors), `objective`, `value`, `lower_bound`, `forces` (local frame, one array per
//! contact: 3 numbers, or 4 with the torque of a soft contact), `forces_global` (per contact:
//! the force in the global frame, then the moment τ·n̂, 6 numbers), `dual` (the dual vector
//! v; for infeasible problems the certificate), `newton_steps`, `solve_time_us` (setup +
//! solve). Non-finite numbers are written as `null`. Forces are `null` unless the solver
//! returned forces that hold the object.

use serde::Serialize;

/// One result line.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SolveRecord {
    /// The problem's name, if it has one.
    pub name: Option<String>,
    /// 1-based input line of the problem.
    pub line: Option<usize>,
    /// `optimal`, `infeasible` or `error`.
    pub status: &'static str,
    /// The solver's status name (more detail than `status`), absent for input errors.
    pub solver_status: Option<&'static str>,
    /// Why the problem could not be solved (input error, setup error, iteration limit, …).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The objective that was minimised.
    pub objective: Option<&'static str>,
    /// Objective value at the returned forces.
    pub value: Option<f64>,
    /// Certified lower bound on the optimum.
    pub lower_bound: Option<f64>,
    /// Local-frame contact forces.
    pub forces: Option<Vec<Vec<f64>>>,
    /// Global-frame contact force and moment per contact.
    pub forces_global: Option<Vec<[f64; 6]>>,
    /// Dual vector (sensitivity ∂F*/∂w, or the infeasibility certificate's v).
    pub dual: Option<[f64; 6]>,
    /// Newton steps taken.
    pub newton_steps: Option<u32>,
    /// Wall time of setup + solve in microseconds.
    pub solve_time_us: Option<f64>,
}

/// `Some(x)` when finite, else `None` (written as JSON `null`).
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The three statuses of the result format: `optimal` (certified within tolerance),
/// `infeasible` (strictly or practically), `error` (anything else: iteration limit,
/// numerical trouble, a target early exit the CLI never asks for).
pub fn status_class(status: fop::Status) -> &'static str {
    match status {
        fop::Status::Optimal => "optimal",
        s if s.is_infeasible() => "infeasible",
        _ => "error",
    }
}

impl SolveRecord {
    /// The record of a finished solve.
    pub fn from_solution(
        name: Option<String>,
        line: Option<usize>,
        objective: fop::Objective,
        sol: &fop::Solution,
        solve_time_us: f64,
    ) -> Self {
        let status = status_class(sol.status);
        let feasible = sol.status.has_feasible_forces();
        let error = (status == "error").then(|| {
            format!(
                "solver stopped with status {} (value {}, lower bound {})",
                sol.status.name(),
                sol.value,
                sol.lower_bound
            )
        });
        Self {
            name,
            line,
            status,
            solver_status: Some(sol.status.name()),
            error,
            objective: Some(objective.name()),
            value: finite(sol.value),
            lower_bound: finite(sol.lower_bound),
            forces: feasible.then(|| {
                sol.forces()
                    .map(|f| f.iter().map(|&x| finite(x).unwrap_or(f64::NAN)).collect())
                    .collect()
            }),
            forces_global: feasible.then(|| {
                (0..sol.num_contacts())
                    .map(|i| *sol.force_global(i))
                    .collect()
            }),
            dual: sol.dual.iter().all(|x| x.is_finite()).then_some(sol.dual),
            newton_steps: Some(sol.steps.total()),
            solve_time_us: finite(solve_time_us),
        }
    }

    /// The record of a problem that could not be solved at all (bad input, setup error).
    pub fn error(name: Option<String>, line: Option<usize>, error: String) -> Self {
        Self {
            name,
            line,
            status: "error",
            solver_status: None,
            error: Some(error),
            objective: None,
            value: None,
            lower_bound: None,
            forces: None,
            forces_global: None,
            dual: None,
            newton_steps: None,
            solve_time_us: None,
        }
    }

    /// One JSON line (no trailing newline). serde_json writes any remaining non-finite
    /// number as `null`.
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("a result record always serializes")
    }
}
