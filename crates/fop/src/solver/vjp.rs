//! Vector–Jacobian products of the optimal forces (`Solver::forces_vjp`).
//!
//! # The linearisation
//! The forces are differentiated as the central point x(t, θ) of the barrier subproblem
//!
//! ```text
//!   minimise t·c(x) + φ(x)  subject to  Σ A_i f_i + w = 0
//! ```
//!
//! (`subproblem.rs`; x holds the forces and the objective's epigraph scalars) at the t whose
//! central point is [`VJP_REL_GAP`] from optimal: the interior-point solution at a tight
//! tolerance. That point is smooth in the data θ (the barrier problem is strictly convex), it
//! differs from f* by O(1/t), and on a nondegenerate grasp (strict complementarity, unique
//! forces and dual: `GradientInfo::differentiable`) so does its derivative, dx/dθ =
//! dx*/dθ + O(1/t): relative errors of about `VJP_REL_GAP` times the grasp's conditioning. Where f*
//! is not differentiable (a contact leaving its cone's boundary, optimal forces that are not
//! unique) it is the derivative of the smoothed, analytic-centre forces.
//!
//! Its stationarity r(x, ν; θ) = (t∇c + ∇φ + Aᵀν, Af + w) = 0 defines x(θ); the implicit
//! function theorem gives dℓ/dθ = −[a; b]ᵀ ∂r/∂θ with K [a; b] = [∂ℓ/∂x; 0], K the Newton
//! matrix of the subproblem, which is symmetric. So one more solve with the final factor of
//! the O(M) block elimination (`newton.rs`) gives the whole product:
//!
//! - positions: −(R_i a_i) × ν̃_τ − (R_i f_i) × b_τ;
//! - normals (with the tangent, or the default axis rule, held): through A_i(R_i) and the
//!   frame R_i(n_i), whose derivative turns local forces with the normal;
//! - μ_i, γ_i, bounds: through the cone and bound barriers' gradients;
//! - the wrench: −b.
//!
//! (ν̃ = Tᵀν and b in user rows; forces in internal units; `S` the force unit.) Getting to
//! x(t) from the certified answer takes a few Newton steps of that subproblem from the
//! answer's forces nudged inside their cones and bounds (`VjpInfo::newton_steps`).

use nalgebra::{Matrix3, SVector, Vector3, Vector6};

use crate::gradient::{ContactGradient, GradientError, Gradients};
use crate::model::{ContactModel, NORMAL};
use crate::solution::Status;
use crate::solver::Solver;
use crate::solver::barrier::ETA;
use crate::solver::group::Group;
use crate::solver::newton::{ReducedFactor, RhsSums};
use crate::solver::objective::{Mode, with_mode};
use crate::solver::subproblem::Subproblem;

/// The central point the forces are differentiated at is this far from optimal, relative
/// (the default of [`VjpOptions::rel_gap`]). Measured on the corpora: at 1e-7 the product
/// matches finite differences of its central point to about 1e-6 of the forces' scale; at
/// 1e-8 the barrier subproblem's conditioning (about t²) leaves errors of 1e-4 in both.
pub const VJP_REL_GAP: f64 = 1e-7;
/// Newton steps allowed to reach it.
const VJP_MAX_STEPS: u32 = 60;
/// Newton decrement² at which the central point counts as reached (the local norm of the
/// remaining step about 1e-7), before the polishing steps.
const VJP_DECREMENT: f64 = 1e-14;
/// Full Newton steps taken after the decrement is below [`VJP_DECREMENT`], where it is at
/// its roundoff floor while the point may still move by 1e-8 relative: one for the product
/// (its Jacobian is then good to roundoff), three for [`Solver::smoothed_forces`], whose
/// finite differences check the product and need the point to its last digits.
const VJP_POLISH: u32 = 1;
const SMOOTHED_POLISH: u32 = 3;
/// Rounds of iterative refinement of the adjoint solve.
const ADJOINT_REFINEMENTS: usize = 2;
/// Fraction of the longest step to the boundary a line search starts from.
const VJP_FRACTION: f64 = 0.9;

/// How a vector–Jacobian product is computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VjpOptions {
    /// How far from optimal (relative) the central point differentiated is: smaller is
    /// closer to f*'s own derivative, down to about 1e-7, where roundoff takes over.
    pub rel_gap: f64,
}

impl Default for VjpOptions {
    fn default() -> Self {
        Self {
            rel_gap: VJP_REL_GAP,
        }
    }
}

/// How a vector–Jacobian product was computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VjpInfo {
    /// Newton steps taken to the central point differentiated.
    pub newton_steps: u32,
    /// The barrier parameter t of that point, in user units (the subproblem is
    /// minimise t·F(f) + φ(f) with F in the objective's units).
    pub t: f64,
}

impl Solver {
    /// The vector–Jacobian product of the last answer's forces: given `cotangent` = ∂ℓ/∂f*
    /// (each contact's local force, 3 or 4 entries, packed in contact order as
    /// [`crate::Solution::force`] gives them, user units), writes ∂ℓ/∂θ for every contact's
    /// position, normal (tangent held), μ, γ and bounds and for the wrench into `out`.
    ///
    /// The last answer must be `Optimal`. The product is that of the barrier subproblem's
    /// central point at a relative gap of [`VJP_REL_GAP`], through its final Newton factor
    /// (see [`crate::gradient`] and the linearisation there); reaching that point takes a
    /// few Newton steps from the answer. Afterwards the solver's iterate is that point; its
    /// solution and warm-start state are unchanged. Allocates nothing.
    pub fn forces_vjp(
        &mut self,
        cotangent: &[f64],
        out: &mut Gradients,
    ) -> Result<VjpInfo, GradientError> {
        self.forces_vjp_with(cotangent, &VjpOptions::default(), out)
    }

    /// [`Solver::forces_vjp`] with the central point's gap chosen.
    pub fn forces_vjp_with(
        &mut self,
        cotangent: &[f64],
        options: &VjpOptions,
        out: &mut Gradients,
    ) -> Result<VjpInfo, GradientError> {
        if !(options.rel_gap > 0.0 && options.rel_gap < 1.0) {
            return Err(GradientError::NotConverged("a rel_gap outside (0, 1)"));
        }
        if self.solution.status != Status::Optimal {
            return Err(GradientError::Status(self.solution.status));
        }
        let n = *self.solution.offsets.last().unwrap_or(&0);
        if cotangent.len() != n {
            return Err(GradientError::Size("cotangent", n, cotangent.len()));
        }
        if cotangent.iter().any(|x| !x.is_finite()) {
            return Err(GradientError::NotConverged(
                "a cotangent with NaN or infinity",
            ));
        }
        out.resize(self.slots.len());
        with_mode!(self.objective, K => self.vjp_mode::<K>(cotangent, options.rel_gap, out))
    }

    /// The forces the VJP differentiates: the central point of the barrier subproblem at
    /// parameter `t` (user units, as [`VjpInfo::t`] reports it; the answer's own tolerance
    /// corresponds to about Θ/(η·gap)), reached from the last `Optimal` answer, written into
    /// `out` packed like [`crate::Solution::force`] (user units). The number of Newton steps
    /// it took. With [`Solver::forces_vjp`] this gives an exact check of the product: the
    /// finite differences of these forces at a fixed `t`.
    pub fn smoothed_forces(&mut self, t: f64, out: &mut [f64]) -> Result<u32, GradientError> {
        if self.solution.status != Status::Optimal {
            return Err(GradientError::Status(self.solution.status));
        }
        let n = *self.solution.offsets.last().unwrap_or(&0);
        if out.len() != n {
            return Err(GradientError::Size("out", n, out.len()));
        }
        if !(t > 0.0 && t.is_finite()) {
            return Err(GradientError::NotConverged(
                "a barrier parameter that is not positive",
            ));
        }
        let t_int = t * self.unit();
        let steps = with_mode!(
            self.objective,
            K => self.recentre::<K>(t_int, SMOOTHED_POLISH).map(|r| r.1)
        )?;
        let (scale, offsets) = (self.scale, &self.solution.offsets);
        self.point.write_user_forces(scale, offsets, out);
        self.soft.write_user_forces(scale, offsets, out);
        Ok(steps)
    }

    /// Newton's method on the barrier subproblem at parameter `t` (internal units) from the
    /// answer's forces nudged inside their cones and bounds, the epigraph scalars as far above
    /// them and the answer's dual: the factorised system at its central point, and the steps.
    fn recentre<K: Mode>(
        &mut self,
        t: f64,
        polish_steps: u32,
    ) -> Result<(crate::solver::barrier::Assembled, u32), GradientError> {
        let floor = 1.0 / t;
        self.point.nudge_inside(floor);
        self.soft.nudge_inside(floor);
        self.it.nu *= t / self.it.t;
        self.it.t = t;
        if let Some(base) = self.epigraph_base::<K>() {
            self.it.s = base + floor;
        }
        if K::LOCAL {
            for (u, f) in self.point.u.iter_mut().zip(&self.point.f) {
                *u = f.norm() + floor;
            }
            for (u, f) in self.soft.u.iter_mut().zip(&self.soft.f) {
                *u = f.norm() + floor;
            }
        }
        let mut steps = 0;
        let mut polish = 0;
        loop {
            let Some((acc, r0, rp)) = self.assemble::<K>() else {
                return Err(GradientError::NotConverged(
                    "the central point's factorisation",
                ));
            };
            let feasible = self.is_feasible(rp, K::force_scale(self.current_value::<K>()));
            let Some(dir) = self.direction::<K>(&acc) else {
                return Err(GradientError::NotConverged(
                    "the central point's Newton step",
                ));
            };
            let dec = -dir.slope;
            if feasible && dec <= VJP_DECREMENT {
                // The decrement is at its roundoff floor (it may even come out negative)
                // while the point still moves: `polish` more full Newton steps fix it.
                if polish >= polish_steps {
                    return Ok((acc, steps));
                }
                polish += 1;
            }
            if steps >= VJP_MAX_STEPS {
                return Err(GradientError::NotConverged(
                    "the central point (step limit)",
                ));
            }
            steps += 1;
            if self
                .line_search::<K>(&dir, r0, feasible, VJP_FRACTION)
                .is_none()
            {
                return Err(GradientError::NotConverged(
                    "the central point's line search",
                ));
            }
        }
    }

    fn vjp_mode<K: Mode>(
        &mut self,
        cotangent: &[f64],
        rel_gap: f64,
        out: &mut Gradients,
    ) -> Result<VjpInfo, GradientError> {
        let value = self.current_value::<K>();
        if value.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            // Zero forces resist a zero wrench; f*(w) is positively homogeneous there and
            // has no derivative. The product of the smoothed map is zero.
            for g in out.contacts.iter_mut() {
                *g = ContactGradient::default();
            }
            out.wrench = [0.0; 6];
            return Ok(VjpInfo {
                newton_steps: 0,
                t: 0.0,
            });
        }
        let abs = self.settings.abs_tol / self.unit();
        let gap = (rel_gap * value).max(abs.min(self.settings.rel_tol * value));
        let t = self.theta::<K>() / (ETA * gap);
        let (acc, steps) = self.recentre::<K>(t, VJP_POLISH)?;
        // The adjoint solve K [a; a_s; b] = [S·∂ℓ/∂f; 0; 0] with the final factor.
        let scale = self.scale;
        let isa = self.isa;
        let own = K::SHARED.then(|| K::shared_terms(self.it.s, self.it.t).1);
        let reduced = ReducedFactor::new(&acc.sums, own, &self.frame.null_mask)
            .ok_or(GradientError::NotConverged("the adjoint's reduced factor"))?;
        let offsets = &self.solution.offsets;
        self.point.set_cotangent(cotangent, offsets, scale);
        self.soft.set_cotangent(cotangent, offsets, scale);
        let mut rhs = RhsSums::zero();
        self.point
            .blocks
            .forward(isa, K::SHARED, K::LOCAL, &mut rhs);
        self.soft.blocks.forward(isa, K::SHARED, K::LOCAL, &mut rhs);
        let (mut a_s, mut b) = reduced
            .solve(&rhs, 0.0, &Vector6::zeros(), K::SHARED)
            .ok_or(GradientError::NotConverged("the adjoint solve"))?;
        self.back_substitute::<K>(a_s, &b);
        // Iterative refinement: at the t of a tight tolerance the system's condition number
        // is about t², and one round brings the solve back to roundoff.
        let (s, tt_) = (self.it.s, self.it.t);
        for _ in 0..ADJOINT_REFINEMENTS {
            let mut r_s = own.unwrap_or(0.0) * a_s;
            let mut r_p = Vector6::zeros();
            let offsets = &self.solution.offsets;
            self.point.adjoint_residual::<K>(
                cotangent, offsets, scale, &b, a_s, s, tt_, &mut r_s, &mut r_p,
            );
            self.soft.adjoint_residual::<K>(
                cotangent, offsets, scale, &b, a_s, s, tt_, &mut r_s, &mut r_p,
            );
            let mut rhs = RhsSums::zero();
            self.point
                .blocks
                .forward(isa, K::SHARED, K::LOCAL, &mut rhs);
            self.soft.blocks.forward(isa, K::SHARED, K::LOCAL, &mut rhs);
            let rs = if K::SHARED { -r_s } else { 0.0 };
            let Some((ds, db)) = reduced.solve(&rhs, rs, &-r_p, K::SHARED) else {
                break;
            };
            self.point.blocks.back(isa, ds, &db, K::SHARED, K::LOCAL);
            self.soft.blocks.back(isa, ds, &db, K::SHARED, K::LOCAL);
            self.point.add_block_step();
            self.soft.add_block_step();
            a_s += ds;
            b += db;
        }
        // Contract with ∂r/∂θ, in user rows.
        let tt = self.frame.t.transpose();
        let adj = Adjoint {
            nu: tt * self.it.nu,
            b: tt * b,
            scale,
        };
        self.point.write_vjp(&adj, &mut out.contacts);
        self.soft.write_vjp(&adj, &mut out.contacts);
        out.wrench = (-adj.b / scale).into();
        Ok(VjpInfo {
            newton_steps: steps,
            t: t / self.unit(),
        })
    }
}

/// The multipliers and the adjoint's equilibrium part in user rows, and the force unit.
struct Adjoint {
    nu: Vector6<f64>,
    b: Vector6<f64>,
    scale: f64,
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Moves every force the least way strictly inside its bounds and cone by `floor`
    /// (internal units): f_z into [min + floor, max − floor], then up to the cone plus
    /// `floor`, or, where the upper bound stops that, the tangential part down.
    pub fn nudge_inside(&mut self, floor: f64) {
        for i in 0..self.len() {
            let c = self.cones[i];
            let b = self.bounds[i];
            let f = &mut self.f[i];
            let (lo, hi) = (b.min + floor, b.max - floor);
            let (lo, hi) = if lo < hi {
                (lo, hi)
            } else {
                let mid = 0.5 * (b.min + b.max);
                (mid, mid)
            };
            let mut fz = f[NORMAL].max(c.tangential(f) / c.mu() + floor).max(lo);
            fz = fz.min(hi);
            f[NORMAL] = fz;
            let room = c.mu() * (fz - floor).max(0.0);
            let tan = c.tangential(f);
            if tan > room {
                let k = if tan > 0.0 { room / tan } else { 0.0 };
                for j in 0..D {
                    if j != NORMAL {
                        f[j] *= k;
                    }
                }
            }
        }
    }

    /// Writes the forces in user units, packed by `offsets` (user contact order).
    fn write_user_forces(&self, scale: f64, offsets: &[usize], out: &mut [f64]) {
        for i in 0..self.len() {
            let o = offsets[self.index[i]];
            for k in 0..D {
                out[o + k] = self.f[i][k] * scale;
            }
        }
    }

    /// Sets every block's right-hand side to `scale`·∂ℓ/∂f_i from the packed cotangent.
    fn set_cotangent(&mut self, cotangent: &[f64], offsets: &[usize], scale: f64) {
        for i in 0..self.len() {
            let o = offsets[self.index[i]];
            let c = SVector::<f64, D>::from_fn(|k, _| cotangent[o + k] * scale);
            self.blocks.set_rhs(i, &c, 0.0);
        }
    }

    /// Sets every block's right-hand side to −r_i, the adjoint system's residual rows at the
    /// current solution (a_i, a_u,i in `step`; a_s, b), and adds the shared and equilibrium
    /// rows' parts to `r_s` and `r_p`.
    #[allow(clippy::too_many_arguments)]
    fn adjoint_residual<K: Subproblem>(
        &mut self,
        cotangent: &[f64],
        offsets: &[usize],
        scale: f64,
        b: &Vector6<f64>,
        a_s: f64,
        s: f64,
        t: f64,
        r_s: &mut f64,
        r_p: &mut Vector6<f64>,
    ) {
        for i in 0..self.len() {
            let d = K::block(&self.cones[i], &self.bounds[i], &self.f[i], self.u[i], s, t);
            let (af, au) = self.step[i];
            let o = offsets[self.index[i]];
            let c = SVector::<f64, D>::from_fn(|k, _| cotangent[o + k] * scale);
            let a = &self.a[i];
            let mut rf = d.h * af + a.tr_mul(b) - c;
            let mut ru = 0.0;
            if K::LOCAL {
                rf += d.hfu * au;
                ru = d.hfu.dot(&af) + d.huu * au;
            }
            if K::SHARED {
                rf += d.q * a_s;
                *r_s += d.q.dot(&af) + d.hss * a_s;
            }
            *r_p += a * af;
            self.blocks.set_rhs(i, &-rf, -ru);
        }
    }

    /// Adds the blocks' steps to `step` (a refinement's correction).
    fn add_block_step(&mut self) {
        for i in 0..self.len() {
            self.step[i].0 += self.blocks.dx(i);
            self.step[i].1 += self.blocks.du(i);
        }
    }

    /// −aᵀ ∂r/∂θ for every contact, from the adjoint's block parts a_i (in `step`).
    fn write_vjp(&self, adj: &Adjoint, out: &mut [ContactGradient]) {
        let nu_f = Vector3::new(adj.nu[0], adj.nu[1], adj.nu[2]);
        let nu_t = Vector3::new(adj.nu[3], adj.nu[4], adj.nu[5]);
        let b_f = Vector3::new(adj.b[0], adj.b[1], adj.b[2]);
        let b_t = Vector3::new(adj.b[3], adj.b[4], adj.b[5]);
        for i in 0..self.len() {
            let a = self.step[i].0;
            let f = &self.f[i];
            let r = &self.rot[i];
            let p = &self.pos[i];
            let a3 = Vector3::new(a[0], a[1], a[2]);
            let f3 = Vector3::new(f[0], f[1], f[2]);
            let (a_tau, f_tau) = if D == 4 { (a[3], f[3]) } else { (0.0, 0.0) };
            let ra = r * a3;
            let rf = r * f3;
            let position = -(ra.cross(&nu_t) + rf.cross(&b_t));
            // ∂/∂R of νᵀA(R)a + bᵀA(R)f: ũ x₃ᵀ + x_τ v_τ e₃ᵀ for each pair.
            let u_nu = nu_f + nu_t.cross(p);
            let u_b = b_f + b_t.cross(p);
            let mut g_r = u_nu * a3.transpose() + u_b * f3.transpose();
            let tau_col = nu_t * a_tau + b_t * f_tau;
            for k in 0..3 {
                g_r[(k, 2)] += tau_col[k];
            }
            let normal = -frame_normal_gradient(r, &self.seed[i], &g_r) / self.normal_len[i];
            // The cone barrier's gradient −2Pf/c and the bound barriers' in θ.
            let cone = &self.cones[i];
            let quad = cone.quad();
            let pf = quad.component_mul(f);
            let c = pf.dot(f);
            let mu = cone.mu();
            let dgrad = |dq: &SVector<f64, D>| -> f64 {
                let dpf = dq.component_mul(f);
                let dc = dpf.dot(f);
                let g = dpf * (-2.0 / c) + pf * (2.0 * dc / (c * c));
                -a.dot(&g)
            };
            let mut dq_mu = SVector::<f64, D>::zeros();
            dq_mu[NORMAL] = 2.0 * mu;
            let mut dq_gamma = SVector::<f64, D>::zeros();
            if D == 4 {
                // σ = (μ/γ)², the fourth entry of P is −σ.
                let gamma = mu / (-quad[3]).sqrt();
                dq_mu[3] = -2.0 * mu / (gamma * gamma);
                dq_gamma[3] = 2.0 * mu * mu / (gamma * gamma * gamma);
            }
            let b = &self.bounds[i];
            let fz = f[NORMAL];
            let az = a[NORMAL];
            out[self.index[i]] = ContactGradient {
                position: position.into(),
                normal: normal.into(),
                mu: dgrad(&dq_mu),
                torsion: if D == 4 { dgrad(&dq_gamma) } else { 0.0 },
                max_normal: if b.max.is_finite() {
                    az / ((b.max - fz) * (b.max - fz) * adj.scale)
                } else {
                    0.0
                },
                min_normal: if b.min.is_finite() {
                    az / ((fz - b.min) * (fz - b.min) * adj.scale)
                } else {
                    0.0
                },
            };
        }
    }
}

/// The gradient, with respect to the normal vector n (before normalisation, up to the factor
/// 1/‖n‖ the caller applies), of a function whose gradient with respect to the frame
/// R = [x, y, n̂] is `g_r`, with x = (e − n̂(n̂·e))/‖·‖ from the seed e and y = n̂ × x. The part
/// along n̂ is removed (only the normal's direction matters).
fn frame_normal_gradient(
    r: &Matrix3<f64>,
    seed: &Vector3<f64>,
    g_r: &Matrix3<f64>,
) -> Vector3<f64> {
    let x = r.column(0).into_owned();
    let n = r.column(2).into_owned();
    let (gx, gy, gn) = (
        g_r.column(0).into_owned(),
        g_r.column(1).into_owned(),
        g_r.column(2).into_owned(),
    );
    // y = n̂ × x: dy·g_y = dn̂·(x × g_y) + dx·(g_y × n̂).
    let hx = gx + gy.cross(&n);
    // x = q/‖q‖, q = e − n̂(n̂·e): dx·h = dq·(h − x(x·h))/‖q‖.
    let ne = n.dot(seed);
    let q = seed - n * ne;
    let k = (hx - x * x.dot(&hx)) / q.norm();
    // dq = −dn̂(n̂·e) − n̂(dn̂·e).
    let g = gn + x.cross(&gy) - k * ne - seed * n.dot(&k);
    g - n * n.dot(&g)
}
