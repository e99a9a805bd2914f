//! Solver settings, validated once at setup.

use crate::problem::{Field, SetupError};

/// Tolerances, limits and early-exit targets of a solve.
///
/// A solve stops, certified, as soon as `value − lower_bound ≤ abs_tol` or
/// `value − lower_bound ≤ rel_tol · lower_bound`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Relative gap tolerance; default 1e-3. Anything in [1e-10, 0.5] is accepted.
    pub rel_tol: f64,
    /// Absolute gap tolerance in objective units (N, or N² for `sum_squares`); default 1e-9.
    pub abs_tol: f64,
    /// Newton steps allowed per solve (both phases); default 200.
    pub max_newton_steps: u32,
    /// Start each solve after the first from the previous solution; default true.
    pub warm_start: bool,
    /// Newton steps a warm start may take before falling back to a cold start; default 6.
    pub warm_start_max_steps: u32,
    /// Stop as soon as a feasible force with objective below this value is known (§VI-A U).
    pub upper_target: Option<f64>,
    /// Stop as soon as the optimum is proven above this value (§VI-A L).
    pub lower_target: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rel_tol: 1e-3,
            abs_tol: 1e-9,
            max_newton_steps: 200,
            warm_start: true,
            warm_start_max_steps: 8,
            upper_target: None,
            lower_target: None,
        }
    }
}

impl Settings {
    /// Default settings with relative tolerance `rel_tol`.
    pub fn with_rel_tol(rel_tol: f64) -> Self {
        Self {
            rel_tol,
            ..Self::default()
        }
    }

    /// Rejects settings no solve could honour.
    pub fn validate(&self) -> Result<(), SetupError> {
        let bad = |reason| Err(SetupError::global(Field::Setting, reason));
        if !(self.rel_tol.is_finite() && (1e-10..=0.5).contains(&self.rel_tol)) {
            return bad("rel_tol must lie in [1e-10, 0.5]");
        }
        if !(self.abs_tol.is_finite() && self.abs_tol > 0.0) {
            return bad("abs_tol must be positive and finite");
        }
        if self.max_newton_steps == 0 {
            return bad("max_newton_steps must be at least 1");
        }
        if matches!(self.upper_target, Some(u) if u.is_nan()) {
            return bad("upper_target must not be NaN");
        }
        if matches!(self.lower_target, Some(l) if l.is_nan()) {
            return bad("lower_target must not be NaN");
        }
        Ok(())
    }
}
