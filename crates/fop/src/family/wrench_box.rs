//! Worst case over a box of external wrenches (§VII-B).
//!
//! F* is convex in w (the FOP is a conic program whose right-hand side is w), so its maximum
//! over the box {lower ≤ w ≤ upper} is attained at one of the 64 vertices. The family solves
//! the centre (a lower bound on the worst, and the dual gradient ∂F*/∂w) and the 64 vertices,
//! warm-starting each from the previous and short-circuiting each against the current worst
//! (see [`members`](crate::family::members)).
//!
//! Order matters to short-circuiting: the sooner the worst vertex is solved, the more of the
//! others stop early. The centre's dual v = ∂F*/∂w predicts F*(w) ≈ F*(c) + vᵀ(w − c), so
//! [`VertexOrder::Gradient`] solves the vertices in decreasing predicted value.

use crate::family::members::{FamilyStats, MaxOptions, Member, evaluate_max, summarise_max};
use crate::{Field, SetupError, Solver, Status};

/// An axis-aligned box of external wrenches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchBox {
    /// Lower corner.
    pub lower: [f64; 6],
    /// Upper corner (componentwise ≥ lower).
    pub upper: [f64; 6],
}

impl WrenchBox {
    /// The box ±`fraction`·|w_k| around `w` in every component (the paper's ±25%: 0.25).
    pub fn around(w: &[f64; 6], fraction: f64) -> Self {
        let mut lower = [0.0; 6];
        let mut upper = [0.0; 6];
        for k in 0..6 {
            let d = fraction * w[k].abs();
            lower[k] = w[k] - d;
            upper[k] = w[k] + d;
        }
        Self { lower, upper }
    }

    /// Rejects non-finite corners and lower > upper.
    pub fn validate(&self) -> Result<(), SetupError> {
        for k in 0..6 {
            if !(self.lower[k].is_finite() && self.upper[k].is_finite()) {
                return Err(SetupError {
                    contact: None,
                    field: Field::Wrench,
                    reason: "wrench_box corners must be finite",
                });
            }
            if self.lower[k] > self.upper[k] {
                return Err(SetupError {
                    contact: None,
                    field: Field::Wrench,
                    reason: "wrench_box lower must not exceed upper",
                });
            }
        }
        Ok(())
    }

    /// Vertex `b` (0..64): component k is `upper[k]` when bit k of `b` is set, else `lower[k]`.
    pub fn vertex(&self, b: usize) -> [f64; 6] {
        let mut w = [0.0; 6];
        for (k, x) in w.iter_mut().enumerate() {
            *x = if (b >> k) & 1 == 1 {
                self.upper[k]
            } else {
                self.lower[k]
            };
        }
        w
    }

    /// The centre (lower + upper)/2.
    pub fn centre(&self) -> [f64; 6] {
        let mut c = [0.0; 6];
        for (k, x) in c.iter_mut().enumerate() {
            *x = 0.5 * (self.lower[k] + self.upper[k]);
        }
        c
    }
}

/// The order in which the 64 vertices are solved after the centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum VertexOrder {
    /// 0, 1, …, 63 (binary counting).
    Natural,
    /// Gray code: consecutive vertices differ in one component (gentle warm starts).
    Gray,
    /// Decreasing F*(c) + vᵀ(w − c) from the centre's dual v (worst first: best for
    /// short-circuiting).
    #[default]
    Gradient,
}

/// How the wrench-box family runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxOptions {
    /// Warm-start each FOP from the previous one (§VII-A).
    pub warm_start: bool,
    /// Primal short-circuit against the current worst.
    pub short_circuit: bool,
    /// Vertex order.
    pub order: VertexOrder,
    /// Threads (1: sequential on the given solver).
    pub threads: usize,
}

impl Default for BoxOptions {
    fn default() -> Self {
        Self {
            warm_start: true,
            short_circuit: true,
            order: VertexOrder::Gradient,
            threads: 1,
        }
    }
}

/// Result of a worst-case analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct WorstCase {
    /// `Optimal` (the worst case is certified), `Infeasible`/`PracticallyInfeasible` (some
    /// vertex cannot be held: the worst case is +∞), or a failure status.
    pub status: Status,
    /// Largest optimal `max_force` (objective) over the vertices (+∞ if one is infeasible).
    pub value: f64,
    /// Certified lower end: the true worst case lies in [lower_bound, value].
    pub lower_bound: f64,
    /// The worst vertex (or the infeasible one).
    pub vertex: [f64; 6],
    /// Its number (see [`WrenchBox::vertex`]); `None` if the family failed before any vertex.
    pub vertex_index: Option<usize>,
    /// Members in solve order: the centre first (index 64), then the vertices.
    pub members: Vec<Member>,
    /// Work done (65 FOPs unless an infeasible vertex stopped the family).
    pub stats: FamilyStats,
}

/// Index used for the centre in [`WorstCase::members`].
pub const CENTRE: usize = 64;

/// Worst case of the solver's problem over `bx`. The solver's wrench and targets are
/// overwritten; its settings (tolerances, warm-start budget) apply to every member.
pub fn worst_case(
    solver: &mut Solver,
    bx: &WrenchBox,
    opts: &BoxOptions,
) -> Result<WorstCase, SetupError> {
    bx.validate()?;
    let mut wrenches: Vec<[f64; 6]> = (0..64).map(|b| bx.vertex(b)).collect();
    wrenches.push(bx.centre());
    if !opts.warm_start {
        solver.reset_warm_start();
    }
    let mopts = MaxOptions {
        warm_start: opts.warm_start,
        short_circuit: opts.short_circuit,
        stop_at_infeasible: opts.short_circuit,
        keep_forces: false,
        threads: 1,
    };
    // The centre: solved fully (no target yet), it seeds warm starts, the order and U.
    let mut members = evaluate_max(solver, &wrenches, &[CENTRE], &mopts, 0.0, None)?;
    let centre = &members[0];
    let mut order: Vec<usize> = match opts.order {
        VertexOrder::Natural => (0..64).collect(),
        VertexOrder::Gray => (0..64).map(|i| i ^ (i >> 1)).collect(),
        VertexOrder::Gradient => (0..64).collect(),
    };
    if opts.order == VertexOrder::Gradient {
        let v = centre.dual;
        let predicted = |b: usize| -> f64 { (0..6).map(|k| v[k] * wrenches[b][k]).sum() };
        order.sort_by(|&a, &b| predicted(b).total_cmp(&predicted(a)));
    }
    let seed = if centre.status == Status::Optimal || centre.is_unconverged() {
        centre.lower_bound
    } else {
        0.0
    };
    let centre_infeasible = centre.status.is_infeasible();
    let rest = if centre_infeasible && opts.short_circuit {
        // The worst case is already +∞.
        order
            .iter()
            .map(|&b| Member {
                index: b,
                wrench: wrenches[b],
                status: Status::Unsolved,
                value: f64::INFINITY,
                lower_bound: 0.0,
                dual: [0.0; 6],
                steps: 0,
                warm_started: false,
                forces: None,
                retried: false,
                holds: false,
            })
            .collect()
    } else {
        let mopts = MaxOptions {
            threads: opts.threads,
            ..mopts
        };
        evaluate_max(solver, &wrenches, &order, &mopts, seed, None)?
    };
    members.extend(rest);
    let summary = summarise_max(&members);
    let mut stats = FamilyStats::default();
    for m in &members {
        stats.count(m);
    }
    let worst = summary.worst.map(|k| &members[k]);
    Ok(WorstCase {
        status: summary.status,
        value: summary.value,
        lower_bound: summary.lower_bound,
        vertex: worst.map_or(bx.centre(), |m| m.wrench),
        vertex_index: worst.map(|m| m.index),
        members,
        stats,
    })
}
