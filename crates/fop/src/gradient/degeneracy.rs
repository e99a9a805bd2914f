//! Is F* differentiable at a primal–dual pair? It is where the pair is *nondegenerate*:
//! every constraint strictly complementary (none tight with a zero multiplier), the optimal
//! forces unique and the optimal dual unique. Each is a test on the pair (f*, v, α, β, z, λ)
//! with O(M) work and two 6×6 rank decisions:
//!
//! - **strict complementarity**, contact by contact: a bound tight with α = 0, a friction cone
//!   on its boundary with z = 0 (or at its apex with z on the dual cone's boundary), a contact
//!   at the objective's maximum with λ = 0;
//! - **unique forces**: the directions the forces could move without changing any active
//!   constraint to second order (the critical directions of zero curvature: a slack contact's
//!   whole force, a force on its cone's boundary along its own ray, …) must be independent
//!   under A, i.e. no combination of them balances to zero;
//! - **unique dual**: no δv ≠ 0 may keep stationarity at every contact, i.e. A_iᵀδv must leave
//!   the span of contact i's active constraint gradients for some i (with Σ δλ_i = 0 for the
//!   max objectives, whose multipliers λ_i sum to one).
//!
//! "Tight" and "zero" are judged at `delta` (relative), the rank decisions at `delta²`, so a
//! pair from a solve at relative gap ε, whose inactive multipliers and active slacks are
//! O(ε), is judged at about sqrt(ε).

use nalgebra::{Matrix6, SMatrix, SVector, Vector6};

use crate::model::NORMAL;
use crate::problem::Objective;

/// The state of one friction cone at the pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cone {
    /// Force strictly inside, multiplier zero.
    Interior,
    /// Force on the boundary (nonzero), multiplier on the dual boundary (nonzero).
    Boundary,
    /// Zero force, multiplier strictly inside the dual cone.
    Apex,
}

/// One contact's pair, as the tests read it (D ≤ 4 entries used).
pub(crate) struct Pair {
    pub dim: usize,
    /// Local force, the cone's multiplier (force coordinates) and the objective's λ_i.
    pub f: [f64; 4],
    pub z: [f64; 4],
    pub lambda: f64,
    pub mu: f64,
    /// μ/γ for soft contacts.
    pub torsion_scale: f64,
    pub max: f64,
    pub min: f64,
    pub alpha: f64,
    pub beta: f64,
    /// The contact matrix about the contacts' centroid, torque rows over their size.
    pub a: SMatrix<f64, 6, 4>,
}

/// What the tests found.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Findings {
    pub weak: u32,
    pub forces_unique: bool,
    pub dual_unique: bool,
}

/// Accumulates the tests over the contacts.
pub(crate) struct Degeneracy {
    objective: Objective,
    /// Largest force norm, the objective's level (max ‖f_i‖ or max f_z,i), the multipliers'
    /// scale, the relative tolerance.
    force: f64,
    level: f64,
    dual: f64,
    delta: f64,
    weak: u32,
    /// Critical directions of zero curvature, mapped by A: Σ (A b)(A b)ᵀ and their count.
    free: Matrix6<f64>,
    free_count: usize,
    /// Σ A_i P_i⊥ A_iᵀ for the dual test, and the Σ δλ_i = 0 row.
    dual_gram: Matrix6<f64>,
    lambda_row: Vector6<f64>,
    /// Some contact's λ_i is not tied to δv (so Σ δλ_i = 0 constrains nothing).
    lambda_free: bool,
    local_degenerate: bool,
}

impl Degeneracy {
    pub fn new(objective: Objective, force: f64, level: f64, delta: f64) -> Self {
        Self {
            objective,
            force,
            level,
            dual: if objective == Objective::SumSquares {
                2.0 * force
            } else {
                1.0
            },
            delta,
            weak: 0,
            free: Matrix6::zeros(),
            free_count: 0,
            dual_gram: Matrix6::zeros(),
            lambda_row: Vector6::zeros(),
            lambda_free: false,
            local_degenerate: false,
        }
    }

    /// Adds one contact.
    pub fn add(&mut self, p: &Pair) {
        let d = p.dim;
        let tight = self.delta * self.force;
        let zero = self.delta * self.dual;
        let f = SVector::<f64, 4>::from(p.f);
        let z = SVector::<f64, 4>::from(p.z);
        let fnorm = f.norm();
        let fz = f[NORMAL];
        let e_z = unit(NORMAL);

        // The friction cone in second-order cone coordinates (u = Qf, s = Q⁻ᵀz).
        let scale = |k: usize| match k {
            NORMAL => p.mu,
            3 => p.torsion_scale,
            _ => 1.0,
        };
        let (mut u_rest, mut s_rest) = (0.0f64, 0.0f64);
        for k in (0..d).filter(|&k| k != NORMAL) {
            u_rest += (scale(k) * f[k]).powi(2);
            s_rest += (z[k] / scale(k)).powi(2);
        }
        let (u0, s0) = (p.mu * fz, z[NORMAL] / p.mu);
        let apex = fnorm <= tight;
        let on_boundary = u0 - u_rest.sqrt() <= self.delta * (u0 * u0 + u_rest).sqrt();
        let z_zero = z.norm() <= zero;
        let z_on_boundary = s0 - s_rest.sqrt() <= self.delta * (s0 * s0 + s_rest).sqrt();
        let cone = if apex {
            if z_zero || z_on_boundary {
                self.weak += 1;
            }
            Cone::Apex
        } else if on_boundary {
            if z_zero {
                self.weak += 1;
                Cone::Interior
            } else {
                Cone::Boundary
            }
        } else {
            Cone::Interior
        };
        let mut bound_active = false;
        for (finite, slack, mult) in [
            (p.max.is_finite(), p.max - fz, p.alpha),
            (p.min.is_finite(), fz - p.min, p.beta),
        ] {
            if finite && slack <= tight {
                if mult <= zero {
                    self.weak += 1;
                } else {
                    bound_active = true;
                }
            }
        }
        // The objective's own constraint: active (λ > 0 at the level), slack, or weak.
        let at_level = match self.objective {
            Objective::MaxForce => fnorm >= self.level - tight,
            Objective::MaxNormal => fz >= self.level - tight,
            _ => false,
        };
        let epigraph_active = at_level && p.lambda > zero;
        if at_level && p.lambda <= zero {
            self.weak += 1;
        }
        // sum_force at a zero force: ‖·‖'s subgradient q_i (‖q_i‖ = λ_i ≤ 1) is free unless
        // it reaches the unit sphere.
        let norm_apex = self.objective == Objective::SumForce && apex;
        if norm_apex && p.lambda >= 1.0 - self.delta {
            self.weak += 1;
        }

        // Unique forces: this contact's critical directions of zero curvature.
        let radial = f / fnorm.max(f64::MIN_POSITIVE);
        let mut free: [SVector<f64, 4>; 4] = [SVector::zeros(); 4];
        let mut nfree = 0;
        let mut push = |b: SVector<f64, 4>| {
            free[nfree] = b;
            nfree += 1;
        };
        let pinned = cone == Cone::Apex || self.objective == Objective::SumSquares;
        if !pinned {
            match self.objective {
                Objective::SumForce => {
                    if !bound_active {
                        push(radial);
                    }
                }
                Objective::MaxForce if epigraph_active => {}
                Objective::MaxNormal if epigraph_active => {
                    if cone == Cone::Interior {
                        for k in (0..d).filter(|&k| k != NORMAL) {
                            push(unit(k));
                        }
                    }
                }
                _ => match cone {
                    Cone::Interior => {
                        for k in (0..d).filter(|&k| !(bound_active && k == NORMAL)) {
                            push(unit(k));
                        }
                    }
                    Cone::Boundary if !bound_active => push(radial),
                    _ => {}
                },
            }
        }
        for b in &free[..nfree] {
            let ab = p.a * b;
            self.free += ab * ab.transpose();
        }
        self.free_count += nfree;

        // Unique dual: the span of the active constraint gradients (cone and bounds, then the
        // objective's own).
        let mut g = Basis::new(d);
        match cone {
            Cone::Apex => g.fill(),
            Cone::Boundary => g.add(&z),
            Cone::Interior => {}
        }
        if norm_apex {
            g.fill();
        }
        if bound_active {
            g.add(&e_z);
        }
        let local_count = g.count;
        if epigraph_active {
            let e = match self.objective {
                Objective::MaxNormal => e_z,
                _ => radial,
            };
            let pe = g.complement(&e);
            if pe.norm() <= self.delta {
                // The objective's gradient is one of the others: their multipliers trade.
                self.local_degenerate |= local_count > 0;
                self.lambda_free = true;
            } else {
                self.lambda_row += p.a * pe / pe.norm_squared();
                g.add(&e);
            }
        }
        let mut pa = p.a;
        for q in &g.vectors[..g.count] {
            let aq = p.a * q;
            pa -= aq * q.transpose();
        }
        self.dual_gram += pa * p.a.transpose();
    }

    /// The findings, given the grasp's rank (6 unless some equilibrium row is unreachable).
    pub fn finish(&self, full_rank: bool) -> Findings {
        let tol = (self.delta * self.delta).max(1e-14);
        let forces_unique = self.free_count == 0
            || (self.free_count <= 6 && rank(&self.free, tol) == self.free_count);
        let mut dg = self.dual_gram;
        if !self.lambda_free {
            let w = self.lambda_row;
            let wn = w.norm_squared();
            if wn > 0.0 {
                dg += w * w.transpose() * (dg.trace().max(f64::MIN_POSITIVE) / (6.0 * wn));
            }
        }
        let dual_unique = full_rank && !self.local_degenerate && rank(&dg, tol) == 6;
        Findings {
            weak: self.weak,
            forces_unique,
            dual_unique,
        }
    }
}

/// Unit vector e_k in R⁴.
fn unit(k: usize) -> SVector<f64, 4> {
    let mut e = SVector::zeros();
    e[k] = 1.0;
    e
}

/// An orthonormal basis of a span in R^dim (dim ≤ 4), built by Gram–Schmidt.
struct Basis {
    dim: usize,
    vectors: [SVector<f64, 4>; 4],
    count: usize,
}

impl Basis {
    fn new(dim: usize) -> Self {
        Self {
            dim,
            vectors: [SVector::zeros(); 4],
            count: 0,
        }
    }

    /// The part of v orthogonal to the span.
    fn complement(&self, v: &SVector<f64, 4>) -> SVector<f64, 4> {
        let mut r = *v;
        for q in &self.vectors[..self.count] {
            r -= q * q.dot(&r);
        }
        r
    }

    /// Adds v's direction (ignored when it is in the span already).
    fn add(&mut self, v: &SVector<f64, 4>) {
        let n = v.norm();
        if self.count == self.dim || n == 0.0 {
            return;
        }
        let r = self.complement(&(v / n));
        let rn = r.norm();
        if rn > 1e-8 {
            self.vectors[self.count] = r / rn;
            self.count += 1;
        }
    }

    /// The whole space.
    fn fill(&mut self) {
        for k in 0..self.dim {
            self.vectors[k] = unit(k);
        }
        self.count = self.dim;
    }
}

/// Numerical rank of a symmetric positive semidefinite 6×6 matrix: the pivots of a
/// diagonally pivoted Cholesky above `tol` times the largest diagonal.
pub(crate) fn rank(m: &Matrix6<f64>, tol: f64) -> usize {
    let mut a = *m;
    let top = (0..6).map(|k| a[(k, k)]).fold(0.0f64, f64::max);
    if top.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    let mut r = 0;
    let mut done = [false; 6];
    for _ in 0..6 {
        let Some(k) = (0..6)
            .filter(|&k| !done[k])
            .max_by(|&x, &y| a[(x, x)].total_cmp(&a[(y, y)]))
        else {
            break;
        };
        let piv = a[(k, k)];
        if piv.partial_cmp(&(tol * top)) != Some(std::cmp::Ordering::Greater) {
            break;
        }
        done[k] = true;
        r += 1;
        let col: Vector6<f64> = a.column(k).into_owned();
        a -= col * col.transpose() / piv;
    }
    r
}
