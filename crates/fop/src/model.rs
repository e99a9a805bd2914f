//! Contact models: the friction cone of one contact, its barrier and its dual cone.
//!
//! Both models are ellipsoidal cones K = {f : fᵀPf ≥ 0, f_z ≥ 0} with P = diag(p) and
//! p_z = μ² the only positive entry, so one barrier −log(fᵀPf) (parameter 2) serves both:
//! ∇ = −2Pf/c and ∇² = −2P/c + 4(Pf)(Pf)ᵀ/c² with c = fᵀPf. They differ in dimension and in
//! the distance to the dual cone, which is closed-form only for the circular (point) cone.

use nalgebra::{SMatrix, SVector};

use crate::dense::{first_root, linear_root, log_change};

/// Index of the normal component f_z in every local force vector.
pub const NORMAL: usize = 2;

/// Where each second-order-cone coordinate of a friction cone comes from: the cone is
/// {u : u₀ ≥ ‖(u₁, …)‖} with u = (μ f_z, f_x, f_y, √σ τ), so coordinate k is force
/// component `SOC_ORDER[k]` times its scale.
pub(crate) const SOC_ORDER: [usize; 4] = [NORMAL, 0, 1, 3];

/// The separable force constraints of one contact (§IX-B): bounds on its normal force, in
/// the solver's internal units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Bounds {
    /// Upper bound on f_z, +∞ if none.
    pub max: f64,
    /// Lower bound on f_z, −∞ if none.
    pub min: f64,
}

impl Bounds {
    /// Barrier parameter contributed by the bounds (one per finite bound).
    pub fn theta(&self) -> f64 {
        (self.max.is_finite() as u8 + self.min.is_finite() as u8) as f64
    }
}

/// A friction-cone model with `D` local force components (D = 3 point, D = 4 soft).
pub trait ContactModel<const D: usize>: Copy + Send + Sync + 'static {
    /// Diagonal of P: the cone is {f : Σ p_k f_k² ≥ 0, f_z ≥ 0}.
    fn quad(&self) -> SVector<f64, D>;

    /// Friction coefficient μ.
    fn mu(&self) -> f64;

    /// sqrt(Σ_{k≠z} w_k f_k²): the quantity the cone bounds by μ f_z.
    fn tangential(&self, f: &SVector<f64, D>) -> f64;

    /// Distance from y to the dual cone K* (or an upper bound on it: any point of K* gives a
    /// valid, if weaker, dual bound).
    fn dual_distance(&self, y: &SVector<f64, D>) -> f64;

    /// Dual-cone tangential measure: y ∈ K* ⇔ `dual_tangential(y)` ≤ y_z/μ.
    fn dual_tangential(&self, y: &SVector<f64, D>) -> f64;

    /// The Euclidean projection Π_{K*}(y) of y onto the dual cone (for the soft model, the
    /// point [`ContactModel::dual_distance`] measures to, on the cone's boundary). By Moreau's
    /// decomposition y = Π_{K*}(y) + Π_{−K}(y) with the two parts orthogonal: at an optimum of
    /// a norm objective it is the friction cone's multiplier (`crate::gradient`).
    fn dual_projection(&self, y: &SVector<f64, D>) -> SVector<f64, D>;

    /// The smallest λ ≥ 0 with y + λe_z ∈ K*.
    fn dual_normal_shift(&self, y: &SVector<f64, D>) -> f64 {
        (self.mu() * self.dual_tangential(y) - y[NORMAL]).max(0.0)
    }

    /// Strictly inside the cone.
    #[inline(always)]
    fn interior(&self, f: &SVector<f64, D>) -> bool {
        f[NORMAL] > 0.0 && self.cone_value(f) > 0.0
    }

    /// c(f) = fᵀPf = μ²f_z² − (tangential)², positive inside.
    #[inline(always)]
    fn cone_value(&self, f: &SVector<f64, D>) -> f64 {
        self.quad().component_mul(f).dot(f)
    }

    /// Adds the cone barrier −log(fᵀPf) at `f` to a gradient and a Hessian:
    /// ∇ = −2Pf/c, ∇² = −2P/c + 4(Pf)(Pf)ᵀ/c².
    #[inline(always)]
    fn add_barrier(
        &self,
        f: &SVector<f64, D>,
        g: &mut SVector<f64, D>,
        h: &mut SMatrix<f64, D, D>,
    ) {
        let p = self.quad();
        let pf = p.component_mul(f);
        let c = pf.dot(f);
        let ic = 1.0 / c;
        *g -= pf * (2.0 * ic);
        let k = 4.0 * ic * ic;
        for j in 0..D {
            for i in 0..D {
                h[(i, j)] += k * pf[i] * pf[j];
            }
            h[(j, j)] -= 2.0 * p[j] * ic;
        }
    }

    /// Longest γ with f + γ·df strictly inside the cone, for f inside (+∞ if unbounded): the
    /// first root of the quadratic fᵀPf along the step, and no further than f_z = 0. (fᵀPf
    /// is also positive in the cone's mirror image f_z < 0; a step through the apex itself,
    /// where the quadratic has a double root that roundoff may turn into none, would
    /// otherwise land there: fuzz target `solver`, a warm barrier solve of contacts with no
    /// tangential force that answered with a normal force of −3.8e-4.)
    #[inline(always)]
    fn max_step(&self, f: &SVector<f64, D>, df: &SVector<f64, D>) -> f64 {
        let p = self.quad();
        let pf = p.component_mul(f);
        let g = first_root(pf.dot(f), pf.dot(df), p.component_mul(df).dot(df));
        g.min(linear_root(f[NORMAL], df[NORMAL]))
    }

    /// Change of the cone barrier −log(fᵀPf) from f to f + γ·df, without cancellation.
    #[inline(always)]
    fn barrier_change(&self, f: &SVector<f64, D>, df: &SVector<f64, D>, gamma: f64) -> f64 {
        let p = self.quad();
        let pf = p.component_mul(f);
        log_change(
            pf.dot(f),
            2.0 * pf.dot(df),
            p.component_mul(df).dot(df),
            gamma,
        )
    }

    /// Scale of each force component in the cone's second-order-cone coordinates
    /// (1, 1, μ, √σ): with `u_k = scale[o]·f[o]`, `o = SOC_ORDER[k]`, the cone is u₀ ≥ ‖u₁..‖.
    fn soc_scale(&self) -> SVector<f64, D>;

    /// The cone's second-order-cone coordinates u = Q f of a force.
    #[inline(always)]
    fn soc_coords(&self, f: &SVector<f64, D>) -> SVector<f64, D> {
        let sc = self.soc_scale();
        SVector::from_fn(|k, _| sc[SOC_ORDER[k]] * f[SOC_ORDER[k]])
    }

    /// The force whose cone coordinates are u: Q⁻¹u.
    #[inline(always)]
    fn force_of_soc(&self, u: &SVector<f64, D>) -> SVector<f64, D> {
        let sc = self.soc_scale();
        let mut f = SVector::zeros();
        for k in 0..D {
            f[SOC_ORDER[k]] = u[k] / sc[SOC_ORDER[k]];
        }
        f
    }

    /// Qᵀu: a cone-coordinate vector pulled back to force components (for a dual point u of
    /// the second-order cone, Qᵀu lies in the friction cone's dual K*).
    #[inline(always)]
    fn pull_back_soc(&self, u: &SVector<f64, D>) -> SVector<f64, D> {
        let sc = self.soc_scale();
        let mut f = SVector::zeros();
        for k in 0..D {
            f[SOC_ORDER[k]] = sc[SOC_ORDER[k]] * u[k];
        }
        f
    }
}

/// Point contact with Coulomb friction: ‖(f_x, f_y)‖ ≤ μ f_z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointContact {
    /// Friction coefficient.
    pub mu: f64,
}

impl ContactModel<3> for PointContact {
    #[inline(always)]
    fn quad(&self) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(-1.0, -1.0, self.mu * self.mu)
    }

    #[inline(always)]
    fn mu(&self) -> f64 {
        self.mu
    }

    #[inline(always)]
    fn tangential(&self, f: &SVector<f64, 3>) -> f64 {
        (f[0] * f[0] + f[1] * f[1]).sqrt()
    }

    /// Closed form (§III): 0 inside K*, ‖y‖ inside the polar −K, else the distance to the
    /// boundary ray, (μ‖y_t‖ − y_z)/sqrt(1 + μ²).
    #[inline(always)]
    fn dual_distance(&self, y: &SVector<f64, 3>) -> f64 {
        let x = (y[0] * y[0] + y[1] * y[1]).sqrt();
        let z = y[2];
        let mu = self.mu;
        if z >= mu * x {
            0.0
        } else if mu * z <= -x {
            (x * x + z * z).sqrt()
        } else {
            (mu * x - z) / (1.0 + mu * mu).sqrt()
        }
    }

    #[inline(always)]
    fn dual_tangential(&self, y: &SVector<f64, 3>) -> f64 {
        (y[0] * y[0] + y[1] * y[1]).sqrt()
    }

    /// Closed form: y inside K*, 0 inside the polar −K, else the projection onto the
    /// boundary ray (ŷ_t, μ)/sqrt(1 + μ²) through y's tangential direction.
    fn dual_projection(&self, y: &SVector<f64, 3>) -> SVector<f64, 3> {
        let x = (y[0] * y[0] + y[1] * y[1]).sqrt();
        let z = y[2];
        let mu = self.mu;
        if z >= mu * x {
            *y
        } else if mu * z <= -x {
            SVector::zeros()
        } else {
            // (y·d) d with d = (ŷ_t, μ)/sqrt(1 + μ²); x > 0 here.
            let k = (x + mu * z) / (1.0 + mu * mu);
            SVector::<f64, 3>::new(k * y[0] / x, k * y[1] / x, k * mu)
        }
    }

    #[inline(always)]
    fn soc_scale(&self) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(1.0, 1.0, self.mu)
    }
}

/// Soft contact, elliptic model (§IX-C): sqrt(f_x² + f_y² + σ τ²) ≤ μ f_z with σ = (μ/γ)².
/// The local vector is (f_x, f_y, f_z, τ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftContact {
    /// Friction coefficient.
    pub mu: f64,
    /// Torsion weight σ = (μ/γ)².
    pub sigma: f64,
}

impl ContactModel<4> for SoftContact {
    #[inline(always)]
    fn quad(&self) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(-1.0, -1.0, self.mu * self.mu, -self.sigma)
    }

    #[inline(always)]
    fn mu(&self) -> f64 {
        self.mu
    }

    #[inline(always)]
    fn tangential(&self, f: &SVector<f64, 4>) -> f64 {
        (f[0] * f[0] + f[1] * f[1] + self.sigma * f[3] * f[3]).sqrt()
    }

    /// The distance to [`SoftContact::dual_projection`]'s point, which lies in K*, so the
    /// result is never too small.
    fn dual_distance(&self, y: &SVector<f64, 4>) -> f64 {
        (y - self.dual_projection(y)).norm()
    }

    /// Euclidean projection onto K* = {sqrt(y₁² + y₂² + y₄²/σ) ≤ y_z/μ} by a safeguarded
    /// Newton iteration on the KKT multiplier (the residual is strictly decreasing in it),
    /// the point nudged onto K* (its normal component recomputed from the others).
    fn dual_projection(&self, y: &SVector<f64, 4>) -> SVector<f64, 4> {
        let mu = self.mu;
        let w4 = 1.0 / self.sigma; // weight of y₄² in the dual cone
        let t2 = y[0] * y[0] + y[1] * y[1] + w4 * y[3] * y[3];
        let z = y[2];
        if z >= mu * t2.sqrt() {
            return *y;
        }
        // Polar cone −K: sqrt(y₁² + y₂² + σy₄²) ≤ −μ y_z.
        if -mu * z >= (y[0] * y[0] + y[1] * y[1] + self.sigma * y[3] * y[3]).sqrt() {
            return SVector::zeros();
        }
        // Boundary point z(ρ): z_k = y_k/(1 + ρ μ² w_k), z_z = y_z/(1 − ρ); find ρ ≥ 0 with
        // F(ρ) = (1 − ρ) μ sqrt(Σ w_k z_k²·(1+ρμ²w_k)²/(1+ρμ²w_k)²…) − y_z = 0, written as
        // F(ρ) = (1 − ρ)·μ·sqrt(Σ w_k y_k²/(1 + ρ μ² w_k)²) − y_z, decreasing in ρ.
        let m2 = mu * mu;
        let ws = [1.0, 1.0, w4];
        let ys = [y[0], y[1], y[3]];
        let eval = |rho: f64| -> (f64, f64) {
            let mut s = 0.0;
            let mut ds = 0.0;
            for k in 0..3 {
                let den = 1.0 + rho * m2 * ws[k];
                let term = ws[k] * ys[k] * ys[k] / (den * den);
                s += term;
                ds += -2.0 * term * m2 * ws[k] / den;
            }
            let r = s.sqrt();
            let f = (1.0 - rho) * mu * r - z;
            let df = -mu * r + (1.0 - rho) * mu * ds / (2.0 * r.max(f64::MIN_POSITIVE));
            (f, df)
        };
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        while eval(hi).0 > 0.0 && hi < 1e300 {
            lo = hi;
            hi *= 4.0;
        }
        // Start from the root for equal weights (exact when σ = 1, as for a point contact):
        // (1 − ρ)μr = z(1 + ρμ²) with r the weighted tangential norm.
        let r0 = t2.sqrt();
        let guess = (mu * r0 - z) / (mu * r0 + m2 * z);
        let mut rho = if guess > lo && guess < hi {
            guess
        } else {
            0.5 * (lo + hi)
        };
        for _ in 0..100 {
            let (f, df) = eval(rho);
            if f > 0.0 {
                lo = rho;
            } else {
                hi = rho;
            }
            let newton = f / df;
            // Converged: the Newton correction is at roundoff (checked before the bracket
            // safeguard, which would otherwise bisect away from the root).
            if newton.abs() <= 1e-15 * rho.max(1.0) {
                rho -= newton;
                break;
            }
            let mut next = rho - newton;
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - rho).abs() <= 1e-15 * rho.max(1.0) || hi - lo <= 1e-15 * hi {
                rho = next;
                break;
            }
            rho = next;
        }
        let mut p = SVector::<f64, 4>::zeros();
        for (k, idx) in [0usize, 1, 3].into_iter().enumerate() {
            p[idx] = ys[k] / (1.0 + rho * m2 * ws[k]);
        }
        let tp = (p[0] * p[0] + p[1] * p[1] + w4 * p[3] * p[3]).sqrt();
        // Put the point exactly on (or inside) the dual cone: z_z = μ·sqrt(…).
        p[2] = mu * tp;
        p
    }

    #[inline(always)]
    fn dual_tangential(&self, y: &SVector<f64, 4>) -> f64 {
        (y[0] * y[0] + y[1] * y[1] + y[3] * y[3] / self.sigma).sqrt()
    }

    #[inline(always)]
    fn soc_scale(&self) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(1.0, 1.0, self.mu, self.sigma.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force distance to K*: zero inside, else the minimum over a dense sample of the
    /// boundary rays.
    fn brute_soft(c: &SoftContact, y: &SVector<f64, 4>) -> f64 {
        let w4 = 1.0 / c.sigma;
        if y[2] >= c.mu * (y[0] * y[0] + y[1] * y[1] + w4 * y[3] * y[3]).sqrt() {
            return 0.0; // inside K*
        }
        let mut best = y.norm(); // distance to the apex
        let n = 200;
        for a in 0..n {
            for b in 0..n / 2 {
                let th = a as f64 / n as f64 * std::f64::consts::TAU;
                let ph =
                    b as f64 / (n / 2) as f64 * std::f64::consts::PI - std::f64::consts::FRAC_PI_2;
                // Unit direction on the dual boundary: tangential (cos th cos ph, sin th cos ph, sin ph/ sqrt(w4))
                let d = SVector::<f64, 4>::new(
                    th.cos() * ph.cos(),
                    th.sin() * ph.cos(),
                    c.mu,
                    ph.sin() / w4.sqrt(),
                );
                let d = d / d.norm();
                let s = y.dot(&d).max(0.0);
                best = best.min((y - d * s).norm());
            }
        }
        best
    }

    #[test]
    fn soft_dual_distance_matches_brute_force_and_is_never_smaller() {
        let c = SoftContact {
            mu: 0.6,
            sigma: (0.6f64 / 0.02).powi(2),
        };
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..50 {
            let y = SVector::<f64, 4>::new(rnd(), rnd(), rnd(), rnd() * 0.05);
            let d = c.dual_distance(&y);
            let b = brute_soft(&c, &y);
            assert!(d <= b + 1e-9, "d {d} brute {b}");
            assert!(d >= b - 2e-2 * (1.0 + b), "d {d} brute {b}");
        }
    }

    #[test]
    fn point_dual_distance_is_the_soft_one_without_torsion() {
        let p = PointContact { mu: 0.7 };
        let s = SoftContact {
            mu: 0.7,
            sigma: 1.0,
        };
        for y in [
            [0.3, -0.2, 0.1],
            [1.0, 0.0, -3.0],
            [0.0, 0.1, 1.0],
            [2.0, 1.0, 0.5],
        ] {
            let yp = SVector::<f64, 3>::from(y);
            let ys = SVector::<f64, 4>::new(y[0], y[1], y[2], 0.0);
            assert!((p.dual_distance(&yp) - s.dual_distance(&ys)).abs() < 1e-12);
        }
    }
}
