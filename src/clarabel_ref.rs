//! The FOP written as a generic SOCP for clarabel: the reference we cross-check and race.
//!
//! Variables x = (f_1, …, f_M, s_1, …, s_k) with f_i the local force (3 or 4 components) and s
//! the epigraph variables of the objective (one for max objectives, M for `sum_force`, none
//! for `sum_squares`). Constraints, in clarabel's form A x + z = b, z ∈ K:
//! - equilibrium Σ A_i f_i = −w (zero cone, 6 rows),
//! - friction cones (μ f_z, f_x, f_y[, μτ/γ]) ∈ SOC,
//! - objective cones (s, f_i) ∈ SOC, or s − f_z,i ≥ 0 for `max_normal`,
//! - normal bounds max − f_z ≥ 0, f_z − min ≥ 0.
//!
//! The local frames are built here from the problem format (tangent, normal × tangent,
//! normal), independently of the solver's own setup.

#![allow(clippy::needless_range_loop)] // index loops mirror the matrix formulas

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use fop::{Objective, Problem};

/// A clarabel solver holding one FOP, with the rows of b that carry −w.
pub struct ClarabelFop {
    /// The clarabel solver (problem data copied in at setup).
    pub solver: DefaultSolver<f64>,
    b: Vec<f64>,
}

/// Outcome of a clarabel solve in the terms the corpus uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClarabelAnswer {
    /// Solved (or almost solved) with this objective value.
    Optimal(f64),
    /// Primal infeasible (or almost).
    Infeasible,
    /// Anything else, with clarabel's status.
    Failed(SolverStatus),
}

/// Clarabel settings for a race or a cross-check: gap tolerances `tol`, presolve off (so
/// `update_b` is allowed), quiet.
pub fn settings(tol: f64) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol.min(1e-8))
        .max_iter(200)
        .build()
        .expect("valid clarabel settings")
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The local frame [x, y, z] of a contact: z = n̂, x = the tangent projected off n̂ (or any
/// orthogonal unit vector), y = z × x.
fn frame(normal: [f64; 3], tangent: Option<[f64; 3]>) -> [[f64; 3]; 3] {
    let z = unit(normal);
    let guess = tangent.unwrap_or(if z[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    });
    let d = guess[0] * z[0] + guess[1] * z[1] + guess[2] * z[2];
    let x = unit([
        guess[0] - d * z[0],
        guess[1] - d * z[1],
        guess[2] - d * z[2],
    ]);
    let y = cross(z, x);
    [x, y, z]
}

/// The FOP as clarabel's problem data: minimise ½xᵀPx + qᵀx subject to Ax + z = b, z ∈ K.
/// Problems with the same objective and the same contact models in the same order (and the
/// same normal bounds) have the same sparsity pattern: every entry is stored, zero or not,
/// so one problem's `a` can replace another's with `update_A`.
pub struct Socp {
    /// Objective Hessian (empty unless `sum_squares`).
    pub p: CscMatrix<f64>,
    /// Linear objective.
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint right-hand side; rows 0..6 carry −w.
    pub b: Vec<f64>,
    /// The cones of z, in row order.
    pub cones: Vec<SupportedConeT<f64>>,
}

impl Socp {
    /// The SOCP of `problem`.
    pub fn new(problem: &Problem) -> Self {
        let m = problem.contacts.len();
        let mut offset = Vec::with_capacity(m);
        let mut nf = 0;
        for c in &problem.contacts {
            offset.push(nf);
            nf += c.dim();
        }
        let ns = match problem.objective {
            Objective::MaxForce | Objective::MaxNormal => 1,
            Objective::SumForce => m,
            Objective::SumSquares => 0,
        };
        let n = nf + ns;
        let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let mut cones = Vec::new();
        let mut row = 0;
        let mut put = |r: usize, c: usize, v: f64, ri: &mut Vec<usize>, ci: &mut Vec<usize>| {
            ri.push(r);
            ci.push(c);
            vi.push(v);
        };
        // Equilibrium: rows 0..6, Σ A_i f_i = −w.
        for (i, c) in problem.contacts.iter().enumerate() {
            let r = frame(c.normal, c.tangent);
            for (k, axis) in r.iter().enumerate() {
                let tq = cross(c.position, *axis);
                for j in 0..3 {
                    put(j, offset[i] + k, axis[j], &mut ri, &mut ci);
                    put(3 + j, offset[i] + k, tq[j], &mut ri, &mut ci);
                }
            }
            if c.is_soft() {
                for j in 0..3 {
                    put(3 + j, offset[i] + 3, r[2][j], &mut ri, &mut ci);
                }
            }
        }
        b.extend(problem.wrench.iter().map(|x| -x));
        cones.push(SupportedConeT::ZeroConeT(6));
        row += 6;
        // Friction cones: z = −A x = (μ f_z, f_x, f_y[, μτ/γ]).
        for (i, c) in problem.contacts.iter().enumerate() {
            let o = offset[i];
            put(row, o + 2, -c.mu, &mut ri, &mut ci);
            put(row + 1, o, -1.0, &mut ri, &mut ci);
            put(row + 2, o + 1, -1.0, &mut ri, &mut ci);
            if let Some(g) = c.torsion {
                put(row + 3, o + 3, -c.mu / g, &mut ri, &mut ci);
            }
            b.extend(std::iter::repeat_n(0.0, c.dim()));
            cones.push(SupportedConeT::SecondOrderConeT(c.dim()));
            row += c.dim();
        }
        // Objective epigraphs.
        match problem.objective {
            Objective::MaxForce | Objective::SumForce => {
                for (i, c) in problem.contacts.iter().enumerate() {
                    let s = if problem.objective == Objective::MaxForce {
                        nf
                    } else {
                        nf + i
                    };
                    put(row, s, -1.0, &mut ri, &mut ci);
                    for k in 0..c.dim() {
                        put(row + 1 + k, offset[i] + k, -1.0, &mut ri, &mut ci);
                    }
                    b.extend(std::iter::repeat_n(0.0, c.dim() + 1));
                    cones.push(SupportedConeT::SecondOrderConeT(c.dim() + 1));
                    row += c.dim() + 1;
                }
            }
            Objective::MaxNormal => {
                for i in 0..m {
                    put(row, nf, -1.0, &mut ri, &mut ci);
                    put(row, offset[i] + 2, 1.0, &mut ri, &mut ci);
                    b.push(0.0);
                    row += 1;
                }
                cones.push(SupportedConeT::NonnegativeConeT(m));
            }
            Objective::SumSquares => {}
        }
        // Normal-force bounds.
        let mut nb = 0;
        for (i, c) in problem.contacts.iter().enumerate() {
            if let Some(max) = c.max_normal {
                put(row, offset[i] + 2, 1.0, &mut ri, &mut ci);
                b.push(max);
                row += 1;
                nb += 1;
            }
            if let Some(min) = c.min_normal {
                put(row, offset[i] + 2, -1.0, &mut ri, &mut ci);
                b.push(-min);
                row += 1;
                nb += 1;
            }
        }
        if nb > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(nb));
        }
        let a = CscMatrix::new_from_triplets(row, n, ri, ci, vi);
        let mut q = vec![0.0; n];
        let p = if problem.objective == Objective::SumSquares {
            let idx: Vec<usize> = (0..nf).collect();
            CscMatrix::new_from_triplets(n, n, idx.clone(), idx, vec![2.0; nf])
        } else {
            for qk in q.iter_mut().skip(nf) {
                *qk = 1.0;
            }
            CscMatrix::new_from_triplets(n, n, vec![], vec![], vec![])
        };
        Self { p, q, a, b, cones }
    }
}

impl ClarabelFop {
    /// Builds the SOCP for `problem` with clarabel settings `settings`.
    pub fn new(problem: &Problem, settings: DefaultSettings<f64>) -> Self {
        let Socp { p, q, a, b, cones } = Socp::new(problem);
        let solver =
            DefaultSolver::new(&p, &q, &a, &b, &cones, settings).expect("clarabel accepts the FOP");
        Self { solver, b }
    }

    /// Replaces the wrench (b's equilibrium rows) for a re-solve with clarabel's `update_b`.
    pub fn set_wrench(&mut self, wrench: &[f64; 6]) {
        for k in 0..6 {
            self.b[k] = -wrench[k];
        }
        self.solver
            .update_b(&self.b)
            .expect("update_b is allowed with presolve off");
    }

    /// Solves and classifies the outcome.
    pub fn solve(&mut self) -> ClarabelAnswer {
        self.solver.solve();
        let s = &self.solver.solution;
        match s.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => ClarabelAnswer::Optimal(s.obj_val),
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                ClarabelAnswer::Infeasible
            }
            other => ClarabelAnswer::Failed(other),
        }
    }
}
