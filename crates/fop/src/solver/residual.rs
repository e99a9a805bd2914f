//! The infeasibility residual: how far a grasp is from holding its object, with a gradient
//! that points toward holding it (`Solver::residual_gradients`).
//!
//! # The measure
//! ```text
//!   ρ(θ) = min ‖P (Σ A_i f_i + w)‖  over forces in their cones and bounds with ‖f_i‖ ≤ L
//! ```
//! the least wrench residual the contacts can reach under a force limit L, in newtons: P
//! takes torques about the contacts' centroid c and divides them by the grasp's size ℓ (the
//! RMS distance of the contacts from c), P r = (r_f, (r_τ − c × r_f)/ℓ), so force and torque
//! residuals weigh alike whatever the frame. ρ = 0 exactly when forces of at most L hold the
//! object; an infeasible grasp has ρ > 0 for every L, and ρ falls as contacts move toward a
//! grasp that holds. It is the distance from −w to the set of wrenches the contacts can
//! apply, which is what a planner starting from an infeasible grasp needs to descend.
//!
//! # Computing it
//! A barrier method on the strictly convex problem min ½t‖P r‖² + φ(f), φ the cone, bound
//! and force-limit barriers (`subproblem::ForceLimited`): it needs no phase I (any force
//! inside its cone and under the limit will do) and its Newton system is the FOP's
//! block-arrow one with ν = t·r and a −I/t block: the same O(M) elimination with 1/t added
//! to the reduced 6×6 matrix. t grows until the central point's gap Θ/t is 1e-9 of ½ρ².
//!
//! # Its gradient
//! The envelope theorem at that central point, as for F* (`crate::gradient`), with the
//! dual v = PᵀP r (user units) in place of the FOP's dual and the barriers' multipliers for
//! the cones and bounds; P's own dependence on the positions (c and ℓ) adds
//! (q × r_f)/(Mℓ) − ‖q‖²(p_i − c)/(Mℓ²) to each position's gradient of ½ρ², q = (P r)_τ.
//! Everything is then divided by ρ.
//!
//! The position, normal and wrench components depend on the central point's forces and
//! residual only and match central finite differences of ρ to 1e-4 of their scale on the
//! corpora's infeasible grasps (`tests/gradients.rs`). The μ, γ and normal-bound components
//! read the barrier's multipliers, which the final centring (stopped at a decrement scaled
//! with t, where the arithmetic still resolves it) leaves good to a few percent of their size
//! on the hardest grasps: enough for the descent direction, not for a second derivative.

use nalgebra::{Vector3, Vector6};

use crate::frame::Frame;
use crate::gradient::{ContactGradient, GradientError, Gradients};
use crate::model::{ContactModel, NORMAL};
use crate::solver::Solver;
use crate::solver::group::Group;
use crate::solver::newton::{ReducedFactor, RhsSums};
use crate::solver::subproblem::{ForceLimited, Subproblem};

/// Newton steps the residual may take.
const MAX_STEPS: u32 = 300;
/// Newton decrement² below which a centring counts as done, while t still grows and at the
/// last t.
const CENTRED: f64 = 1e-3;
const CENTRED_FINAL: f64 = 1e-10;
/// Full Newton steps after the final centring (as for the forces' central point, `vjp.rs`).
const POLISH_STEPS: u32 = 2;
/// Factor by which t grows after a centring.
const T_GROWTH: f64 = 50.0;
/// The final central point is this far from optimal relative to ½ρ² (its gradient is then
/// good to about as much, relative).
const REL_GAP: f64 = 1e-9;
/// Residuals below this many internal force units (the wrench's norm) count as zero: forces
/// within the limit hold the object.
const ZERO_RESIDUAL: f64 = 1e-9;
/// The default force limit in internal force units: ten times the wrench's norm (or the
/// largest lower bound on a normal force, whichever is larger).
const DEFAULT_LIMIT: f64 = 10.0;
const LS_ALPHA: f64 = 0.01;
const LS_BETA: f64 = 0.5;

/// How the residual is computed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResidualOptions {
    /// The force limit L on every ‖f_i‖ (N). Default: ten times the larger of the wrench's
    /// norm ‖P w‖ and the largest `min_normal`.
    pub force_limit: Option<f64>,
}

/// The residual ρ and how it was computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Residual {
    /// ρ (N): 0 when forces within the limit hold the object.
    pub value: f64,
    /// The force limit L used (N).
    pub force_limit: f64,
    /// Newton steps taken.
    pub newton_steps: u32,
}

impl Solver {
    /// The least wrench residual ρ the contacts can reach with forces of at most L, and its
    /// gradient with respect to every contact's position, normal, μ, γ and bounds and the
    /// wrench, written into `out` (see [`crate::gradient`]). For a grasp that cannot hold its
    /// object (an infeasible answer) ρ > 0 for any L and −∇ρ points toward grasps that hold;
    /// when forces within L do hold it ρ = 0 and the gradient is zero. Needs no solve
    /// before; leaves the solution and the warm-start state as they were.
    pub fn residual_gradients(
        &mut self,
        options: &ResidualOptions,
        out: &mut Gradients,
    ) -> Result<Residual, GradientError> {
        if self.slots.is_empty() {
            return Err(GradientError::Size("contacts", 1, 0));
        }
        if self.scale_adapted {
            self.rescale();
        }
        let scale = self.scale;
        let limit = match options.force_limit {
            Some(l) if l.is_finite() && l > 0.0 => l / scale,
            Some(_) => {
                return Err(GradientError::Setup(crate::SetupError {
                    contact: None,
                    field: crate::Field::Setting,
                    reason: "force_limit must be positive and finite",
                }));
            }
            None => DEFAULT_LIMIT,
        };
        out.resize(self.slots.len());
        if !(self.point.start_under_limit(limit) && self.soft.start_under_limit(limit)) {
            return Err(GradientError::Setup(crate::SetupError {
                contact: None,
                field: crate::Field::Setting,
                reason: "force_limit leaves no room above a contact's min_normal",
            }));
        }
        let theta = self.point.theta(ForceLimited::THETA_OBJECTIVE)
            + self.soft.theta(ForceLimited::THETA_OBJECTIVE);
        let null2 = self.w_null.norm_squared();
        let mut r = self.point.af() + self.soft.af() + self.w;
        let mut t = theta / (0.5 * (r.norm_squared() + null2)).max(1e-30);
        self.it.s = limit;
        let mut steps = 0;
        let mut polish = 0;
        loop {
            self.it.t = t;
            self.it.nu = r * t;
            let Some((acc, _, _)) = self.assemble::<ForceLimited>() else {
                return Err(GradientError::NotConverged("the residual's factorisation"));
            };
            let mut sums = acc.sums;
            for k in 0..6 {
                if self.frame.null_mask[k] == 0.0 {
                    sums.s22[(k, k)] += 1.0 / t;
                }
            }
            let reduced = ReducedFactor::new(&sums, None, &self.frame.null_mask)
                .ok_or(GradientError::NotConverged("the residual's reduced factor"))?;
            let acc_rhs: RhsSums = acc.rhs;
            let (_, w) = reduced
                .solve(&acc_rhs, 0.0, &Vector6::zeros(), false)
                .ok_or(GradientError::NotConverged("the residual's Newton step"))?;
            self.back_substitute::<ForceLimited>(0.0, &w);
            // λ² = −∇ψᵀdx, ∇ψ = ∇φ + tAᵀr and A dx = w/t.
            let slope =
                self.point.slope::<ForceLimited>() + self.soft.slope::<ForceLimited>() + r.dot(&w);
            let value = 0.5 * (r.norm_squared() + null2);
            let done_t = theta / t <= REL_GAP * value || value <= 0.5 * ZERO_RESIDUAL.powi(2);
            // At the last t the decrement² λ² (≈ t × the point's suboptimality in ½‖r‖²)
            // has a roundoff floor that grows with t: ask for a suboptimality of 1e-3 of the
            // gap instead of an absolute λ² the arithmetic may never reach.
            let final_floor = CENTRED_FINAL.max(1e-3 * REL_GAP * t * value);
            let centred = -slope <= if done_t { final_floor } else { CENTRED };
            if centred {
                if !done_t {
                    t *= T_GROWTH;
                    continue;
                }
                // The decrement is at its roundoff floor; full steps fix the point itself.
                if polish >= POLISH_STEPS {
                    break;
                }
                polish += 1;
            }
            if steps >= MAX_STEPS {
                return Err(GradientError::NotConverged("the residual (step limit)"));
            }
            steps += 1;
            // Backtracking on ψ = ½t‖r‖² + φ along the step.
            let s = self.it.s;
            let gmax = self
                .point
                .max_step::<ForceLimited>(s, 0.0)
                .min(self.soft.max_step::<ForceLimited>(s, 0.0));
            let mut gamma = if gmax > 1.0 { 1.0 } else { 0.99 * gmax };
            let aw2 = w.norm_squared() / t;
            // A polishing step (decrement at its roundoff floor) is taken in full: the value's
            // change is then roundoff too and cannot pass a sufficient-decrease test.
            if !centred {
                loop {
                    let change = self.point.value_change::<ForceLimited>(gamma, s, 0.0, t)
                        + self.soft.value_change::<ForceLimited>(gamma, s, 0.0, t)
                        + gamma * r.dot(&w)
                        + 0.5 * gamma * gamma * aw2;
                    if change <= LS_ALPHA * gamma * slope {
                        break;
                    }
                    gamma *= LS_BETA;
                    if gamma < 1e-14 {
                        break;
                    }
                }
            }
            if gamma < 1e-14 {
                // No decrease to be had along the Newton step: the point is centred to the
                // precision its value can be computed at (a nearly flat ψ far below the
                // tolerance), unless the decrement says otherwise.
                if -slope > CENTRED {
                    return Err(GradientError::NotConverged("the residual's line search"));
                }
                if done_t {
                    break;
                }
                t *= T_GROWTH;
                continue;
            }
            self.point.take_step(gamma);
            self.soft.take_step(gamma);
            r = self.point.af() + self.soft.af() + self.w;
        }
        let rho_int = (r.norm_squared() + null2).sqrt();
        if rho_int <= ZERO_RESIDUAL {
            for g in out.contacts.iter_mut() {
                *g = ContactGradient::default();
            }
            out.wrench = [0.0; 6];
            return Ok(Residual {
                value: 0.0,
                force_limit: limit * scale,
                newton_steps: steps,
            });
        }
        self.write_residual_gradients(out, steps, limit)
    }

    /// The envelope gradient of ρ at the central point the groups hold.
    fn write_residual_gradients(
        &self,
        out: &mut Gradients,
        steps: u32,
        limit: f64,
    ) -> Result<Residual, GradientError> {
        let s = self.scale;
        let m = self.slots.len() as f64;
        // The residual in user units, and P's centre and size (as the solver's frame has them).
        let mut r = Vector6::from(self.wrench());
        let mut centre = Vector3::zeros();
        self.point.add_user_wrench(s, &mut r, &mut centre);
        self.soft.add_user_wrench(s, &mut r, &mut centre);
        centre /= m;
        let l2 = (self.point.pos.iter().chain(self.soft.pos.iter()))
            .map(|p| (p - centre).norm_squared())
            .sum::<f64>()
            / m;
        let size = Frame::length_scale(&centre, l2);
        let size_moves = (l2.sqrt() - size).abs() <= f64::EPSILON * size;
        let rf = Vector3::new(r[0], r[1], r[2]);
        let rt = Vector3::new(r[3], r[4], r[5]);
        let q = (rt - centre.cross(&rf)) / size;
        let rho = (rf.norm_squared() + q.norm_squared()).sqrt();
        let qf = rf + centre.cross(&q) / size;
        let v = Vector6::new(qf[0], qf[1], qf[2], q[0] / size, q[1] / size, q[2] / size);
        // ∂(½ρ²)/∂p_i from P itself: the centre and, unless the contacts coincide, the size.
        let dc = q.cross(&rf) / (size * m);
        let dl = if size_moves {
            -q.norm_squared() / (size * size * m)
        } else {
            0.0
        };
        let ctx = ResidualContext {
            v,
            dc,
            dl,
            centre,
            scale: s,
            t: self.it.t,
        };
        self.point.write_residual(&ctx, rho, &mut out.contacts);
        self.soft.write_residual(&ctx, rho, &mut out.contacts);
        out.wrench = (v / rho).into();
        Ok(Residual {
            value: rho,
            force_limit: limit * s,
            newton_steps: steps,
        })
    }
}

/// What every contact's residual gradient reads.
struct ResidualContext {
    /// The dual PᵀPr (user units).
    v: Vector6<f64>,
    /// ∂(½ρ²)/∂c per contact and the coefficient of (p_i − c) from ∂ℓ.
    dc: Vector3<f64>,
    dl: f64,
    centre: Vector3<f64>,
    scale: f64,
    t: f64,
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Starts every force on its normal, inside its bounds and under the limit (internal
    /// units); false if some contact's lower bound leaves no room under the limit.
    fn start_under_limit(&mut self, limit: f64) -> bool {
        for i in 0..self.len() {
            let b = self.bounds[i];
            let lo = b.min.max(0.0);
            let hi = b.max.min(0.9 * limit);
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                return false;
            }
            self.f[i] = nalgebra::SVector::zeros();
            self.f[i][NORMAL] = 0.5 * (lo + hi);
        }
        true
    }

    /// Adds Σ A_i f_i (user units, forces times `scale`) to `r` and the positions to `centre`.
    fn add_user_wrench(&self, scale: f64, r: &mut Vector6<f64>, centre: &mut Vector3<f64>) {
        for i in 0..self.len() {
            *r += self.a_user[i] * (self.f[i] * scale);
            *centre += self.pos[i];
        }
    }

    /// Each contact's gradient of ρ (that of ½ρ² over ρ).
    fn write_residual(&self, ctx: &ResidualContext, rho: f64, out: &mut [ContactGradient]) {
        let vf = Vector3::new(ctx.v[0], ctx.v[1], ctx.v[2]);
        let vt = Vector3::new(ctx.v[3], ctx.v[4], ctx.v[5]);
        let (s, t) = (ctx.scale, ctx.t);
        for i in 0..self.len() {
            let f = self.f[i];
            let fu = f * s;
            let r = &self.rot[i];
            let p = &self.pos[i];
            let n = r.column(2).into_owned();
            let g = r * Vector3::new(fu[0], fu[1], fu[2]);
            let moment = if D == 4 { n * fu[3] } else { Vector3::zeros() };
            let u = vf + vt.cross(p);
            let h = g.cross(&u) + moment.cross(&vt);
            let position = g.cross(&vt) + ctx.dc + (p - ctx.centre) * ctx.dl;
            let normal = h.cross(&n) / self.normal_len[i];
            // (1/t)∂φ/∂θ in internal units, times S² (½ρ² = S²·½‖r‖²), per user unit of θ.
            let cone = &self.cones[i];
            let quad = cone.quad();
            let c = quad.component_mul(&f).dot(&f);
            let mu = cone.mu();
            let fz = f[NORMAL];
            let (dc_mu, dc_gamma) = if D == 4 {
                let gamma = mu / (-quad[3]).sqrt();
                let tau2 = f[3] * f[3];
                (
                    2.0 * mu * fz * fz - 2.0 * mu * tau2 / (gamma * gamma),
                    2.0 * mu * mu * tau2 / (gamma * gamma * gamma),
                )
            } else {
                (2.0 * mu * fz * fz, 0.0)
            };
            let b = &self.bounds[i];
            let k = s * s / t;
            out[self.index[i]] = ContactGradient {
                position: (position / rho).into(),
                normal: (normal / rho).into(),
                mu: -k * dc_mu / c / rho,
                torsion: if D == 4 { -k * dc_gamma / c / rho } else { 0.0 },
                max_normal: if b.max.is_finite() {
                    -(s / t) / (b.max - fz) / rho
                } else {
                    0.0
                },
                min_normal: if b.min.is_finite() {
                    (s / t) / (fz - b.min) / rho
                } else {
                    0.0
                },
            };
        }
    }
}
