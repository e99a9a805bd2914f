//! What each objective is: its value, its degree, its epigraph scalars and its dual bound.
//!
//! The solver dispatches once on the objective per solve and runs everything else generic over
//! a [`Mode`] (`with_mode!`); the barrier terms of each objective are in `subproblem.rs`, its conic form for
//! the primal–dual engine in `pd/form.rs`.
//!
//! | objective     | value            | degree | shared scalar s ≥ …   | local scalars u_i ≥ … | dual bound from N and the dual parts |
//! |---------------|------------------|--------|-----------------------|-----------------------|--------------------------------------|
//! | `max_force`   | max_i ‖f_i‖      | 1      | ‖f_i‖                 | –                     | N / Σ dist(y_i, K_i*)                |
//! | `sum_force`   | Σ_i ‖f_i‖        | 1      | –                     | ‖f_i‖                 | N / max dist(y_i, K_i*)              |
//! | `sum_squares` | Σ_i ‖f_i‖²       | 2      | –                     | ‖f_i‖² (primal–dual)  | N² / Σ dist(y_i, K_i*)², N > 0       |
//! | `max_normal`  | max_i f_z,i      | 1      | f_z,i                 | –                     | N / Σ λ_i (normal shifts into K_i*)  |
//!
//! The degree says how a value scales with the forces: internally forces are divided by a
//! scale S, so a value in user units is the internal value times S^degree.

use crate::solver::certificate::DualParts;
use crate::solver::group::Values;
use crate::solver::subproblem::Subproblem;

/// One objective: the facts the solver needs about it and its barrier subproblem.
pub(crate) trait Mode: Subproblem {
    /// Values scale with the forces to this power.
    const DEGREE: i32;

    /// The objective at forces with these values.
    fn value(v: &Values) -> f64;

    /// The force magnitude a value stands for (its DEGREE-th root): the scale against which
    /// an equilibrium residual, a force, is judged.
    fn force_scale(value: f64) -> f64 {
        match Self::DEGREE {
            1 => value.abs(),
            2 => value.abs().sqrt(),
            d => value.abs().powf(1.0 / f64::from(d)),
        }
    }

    /// What the shared epigraph scalar bounds at these forces (max ‖f_i‖ or max f_z,i);
    /// None for objectives without one.
    fn epigraph_base(_v: &Values) -> Option<f64> {
        None
    }

    /// A cold start's shared scalar, strictly above `base`.
    fn epigraph_start(base: f64) -> f64 {
        base + 0.1 * base.abs() + 1e-3
    }

    /// The dual bound (internal units) from the numerator N = vᵀw + bound terms and the dual
    /// parts at v, and the factor that turns v into the normalised dual (the sensitivity
    /// ∂F*/∂w). (0, 0) when v proves nothing.
    fn bound(n: f64, p: &DualParts) -> (f64, f64);
}

/// N / den when both are positive, else nothing proved.
fn ratio_bound(n: f64, den: f64) -> (f64, f64) {
    if den > 0.0 && n > 0.0 {
        (n / den, 1.0 / den)
    } else {
        (0.0, 0.0)
    }
}

/// `max_force`: minimise F subject to ‖f_i‖ ≤ F (§IV).
pub(crate) struct MaxForce;

/// `max_normal`: minimise F subject to f_z,i ≤ F (§IX-A).
pub(crate) struct MaxNormal;

/// `sum_force`: minimise Σ u_i subject to ‖f_i‖ ≤ u_i (§IX-A).
pub(crate) struct SumForce;

/// `sum_squares`: minimise Σ ‖f_i‖² (§IX-A).
pub(crate) struct SumSquares;

impl Mode for MaxForce {
    const DEGREE: i32 = 1;

    fn value(v: &Values) -> f64 {
        v.max_norm
    }

    fn epigraph_base(v: &Values) -> Option<f64> {
        Some(v.max_norm)
    }

    fn epigraph_start(base: f64) -> f64 {
        1.1 * base + 1e-3
    }

    fn bound(n: f64, p: &DualParts) -> (f64, f64) {
        ratio_bound(n, p.sum_dist)
    }
}

impl Mode for MaxNormal {
    const DEGREE: i32 = 1;

    fn value(v: &Values) -> f64 {
        v.max_fz
    }

    fn epigraph_base(v: &Values) -> Option<f64> {
        Some(v.max_fz)
    }

    fn bound(n: f64, p: &DualParts) -> (f64, f64) {
        ratio_bound(n, p.sum_shift)
    }
}

impl Mode for SumForce {
    const DEGREE: i32 = 1;

    fn value(v: &Values) -> f64 {
        v.sum_norm
    }

    fn bound(n: f64, p: &DualParts) -> (f64, f64) {
        ratio_bound(n, p.max_dist)
    }
}

impl Mode for SumSquares {
    const DEGREE: i32 = 2;

    fn value(v: &Values) -> f64 {
        v.sum_sq
    }

    /// inf_{f∈K} ‖f‖² + yᵀf = −dist(y, K*)²/4; optimising the scale of v gives N²/Σdist².
    fn bound(n: f64, p: &DualParts) -> (f64, f64) {
        if n > 0.0 && p.sum_dist2 > 0.0 {
            (n * n / p.sum_dist2, 2.0 * n / p.sum_dist2)
        } else {
            (0.0, 0.0)
        }
    }
}

/// Runs `$body` with `$K` bound to the [`Mode`] of `$objective`: the solver's one dispatch
/// from the runtime objective to monomorphised code.
macro_rules! with_mode {
    ($objective:expr, $K:ident => $body:expr) => {
        match $objective {
            $crate::problem::Objective::MaxForce => {
                type $K = $crate::solver::objective::MaxForce;
                $body
            }
            $crate::problem::Objective::SumForce => {
                type $K = $crate::solver::objective::SumForce;
                $body
            }
            $crate::problem::Objective::SumSquares => {
                type $K = $crate::solver::objective::SumSquares;
                $body
            }
            $crate::problem::Objective::MaxNormal => {
                type $K = $crate::solver::objective::MaxNormal;
                $body
            }
        }
    };
}
pub(crate) use with_mode;
