//! The result line of a solved problem, as `fop solve` prints it.
//!
//! One JSON object per problem: `name`, `line`, `status` (the solver's status,
//! [`fop::Status::name`]: `"optimal"`, `"infeasible"`, `"practically_infeasible"`,
//! `"iteration_limit"`, …, or `"error"` when there was no solve), `outcome` (the class the
//! exit code and the summary use: `"optimal"`, `"infeasible"` for strictly and practically
//! infeasible, `"error"` for everything else), `error` (text, for errors), `objective`,
//! `value`, `lower_bound`, `forces` (local frame, one array per contact: 3 numbers, or 4 with
//! the torque of a soft contact), `forces_global` (per contact: the force in the global
//! frame, then the moment τ·n̂, 6 numbers), `dual` (the dual vector v; for infeasible
//! problems the certificate), `newton_steps`, `solve_time_us` (setup + solve; a batch's mean in a batch). Non-finite
//! numbers are written as `null`. Forces are `null` unless the solver returned forces that
//! hold the object.
//!
//! `status` is the name the Python package (`Solution.status`, `solve_arrays`' `status`) and
//! the daemon client (`DaemonResult.status`) use too, so one grasp reads the same everywhere;
//! they also have `outcome`.

use serde::Serialize;

/// One result line.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SolveRecord {
    /// The problem's name, if it has one.
    pub name: Option<String>,
    /// 1-based input line of the problem.
    pub line: Option<usize>,
    /// The solver's status name, or `error` when the problem was not solved.
    pub status: &'static str,
    /// `optimal`, `infeasible` or `error` ([`outcome`]).
    pub outcome: &'static str,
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

/// The three outcomes of the result format: `optimal` (certified within tolerance),
/// `infeasible` (strictly or practically), `error` (anything else: iteration limit,
/// numerical trouble, a target early exit the CLI never asks for).
pub fn outcome(status: fop::Status) -> &'static str {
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
        let outcome = outcome(sol.status);
        let feasible = sol.status.has_feasible_forces();
        let error = (outcome == "error").then(|| {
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
            status: sol.status.name(),
            outcome,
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
            outcome: "error",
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn practically_infeasible_is_an_infeasible_outcome_with_its_own_status() {
        assert_eq!(outcome(fop::Status::PracticallyInfeasible), "infeasible");
        assert_eq!(outcome(fop::Status::Infeasible), "infeasible");
        assert_eq!(outcome(fop::Status::Optimal), "optimal");
        for s in [
            fop::Status::IterationLimit,
            fop::Status::NumericalTrouble,
            fop::Status::UpperTargetMet,
            fop::Status::Unsolved,
        ] {
            assert_eq!(outcome(s), "error");
        }
        let e = SolveRecord::error(None, Some(3), "bad".into());
        assert_eq!((e.status, e.outcome), ("error", "error"));
    }
}
