//! The residuals of the homogeneous embedding, and the dual point they give.
//!
//! In the conic form of `form.rs` (minimise cᵀx, A x = b with b = −w, s = h + M x ∈ K) the
//! embedding looks for x, y, z, s, τ, κ with s, z ∈ K, τ, κ ≥ 0 and
//!
//! ```text
//!   r_x = Aᵀy − Mᵀz + cτ           = 0      (dual residual)
//!   r_y = −A x + bτ                = 0      (equilibrium)
//!   r_z = M x + hτ − s             = 0      (cone rows)
//!   r_τ = −cᵀx − bᵀy − hᵀz − κ     = 0      (gap)
//! ```
//!
//! A contact's parts (r_x's block, r_z's cones) stay with the contact; the sums over contacts
//! give the global ones. The same walk evaluates the dual parts of the paper's bound at
//! v = y/τ (`certificate.rs`), which need A_iᵀy as r_x does.

// Coordinates are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SVector, Vector6};

use crate::lane_soc::V;
use crate::lanes::{F, W};
use crate::model::{Bounds, ContactModel, NORMAL, PointContact, SoftContact};
use crate::solver::certificate::DualParts;
use crate::solver::pd::form::Form;
use crate::solver::pd::maps::{a_times, a_tr_times, fric_map, row_map};
use crate::solver::pd::vars::{Chunk, Globals, ROW_LOWER, ROW_UPPER};

/// Sums over contacts of the residual evaluation, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ResidualSums {
    /// Σ A_i x_i.
    pub af: [F; 6],
    /// Σ (Mᵀz)_σ over contacts (shared σ).
    pub mtz_sigma: F,
    /// Σ u_i (cᵀx for local epigraph scalars).
    pub cx_local: F,
    /// hᵀz.
    pub hz: F,
    /// sᵀz.
    pub sz: F,
    /// Cone degree ν (one per cone and linear row), lane by lane (whole numbers, so any
    /// order of summation gives the same total).
    pub degree: F,
}

impl Default for ResidualSums {
    fn default() -> Self {
        Self {
            af: [F::zero(); 6],
            mtz_sigma: F::zero(),
            cx_local: F::zero(),
            hz: F::zero(),
            sz: F::zero(),
            degree: F::zero(),
        }
    }
}

/// The embedding's global variables as lane vectors: one problem's values in every lane
/// (the contact-per-lane engine) or one problem's per lane (the problem-per-lane engine).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneGlobals {
    pub y: [F; 6],
    pub sigma: F,
    pub tau: F,
}

impl LaneGlobals {
    /// One problem's globals in every lane.
    #[inline(always)]
    pub fn splat(g: &Globals) -> Self {
        Self {
            y: crate::lanes::array(|r| F::splat(g.y[r])),
            sigma: F::splat(g.sigma),
            tau: F::splat(g.tau),
        }
    }
}

/// One chunk's dual parts at v = y/τ, lane by lane (zero in lanes without a contact):
/// the terms whose sums make a [`DualParts`].
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LaneDual {
    /// β min − α max.
    pub bound_term: F,
    /// dist(y', K*), its square, the normal shift into K* and ‖y'‖.
    pub dist: F,
    pub dist2: F,
    pub shift: F,
    pub norm: F,
}

/// The global residuals of the embedding at the current iterate.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Residuals {
    /// r_y = −A x + bτ.
    pub ry: Vector6<f64>,
    /// σ part of r_x (shared σ).
    pub rx_sigma: f64,
    /// r_τ.
    pub rtau: f64,
    /// μ = (sᵀz + τκ)/(ν + 1).
    pub mu: f64,
    /// The primal objective cᵀx/τ.
    pub pobj: f64,
    /// The iterate's complementarity (sᵀz + τκ)/τ² in objective units: about the gap a
    /// primal point and dual bound taken from it can have.
    pub gap: f64,
}

impl Residuals {
    /// The global residuals from the contacts' sums.
    pub fn new<K: Form>(g: &Globals, w: &Vector6<f64>, acc: &ResidualSums) -> Self {
        let af = Vector6::from_fn(|r, _| acc.af[r].sum(W));
        let ry = -af - w * g.tau;
        let (rx_sigma, cx) = if K::EPIGRAPH_SHARED {
            (g.tau - acc.mtz_sigma.sum(W), g.sigma)
        } else {
            (0.0, acc.cx_local.sum(W))
        };
        // −bᵀy = wᵀy.
        let rtau = -cx + w.dot(&g.y) - acc.hz.sum(W) - g.kappa;
        let comp = acc.sz.sum(W) + g.tau * g.kappa;
        Self {
            ry,
            rx_sigma,
            rtau,
            mu: comp / (acc.degree.sum(W) + 1.0),
            pobj: cx / g.tau,
            gap: comp / (g.tau * g.tau),
        }
    }
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// This chunk's residuals r_x, r_z and its parts of the global sums; returns A_iᵀy.
    #[inline(always)]
    pub(crate) fn residuals<K: Form>(&mut self, g: &LaneGlobals, acc: &mut ResidualSums) -> V<D> {
        let tau = g.tau;
        let act = self.act;
        let mask = |x: F| F::select(act, x, F::zero());
        let scalar = if K::EPIGRAPH_SHARED { g.sigma } else { self.xu };
        let (mtz_f, mtz_s) = self.pull_back::<K>(&self.fric.z, &self.obj.z, |r| r.z);
        let m = fric_map(&self.sc, &self.x);
        let mut sz = F::zero();
        for k in 0..D {
            self.fric.rz[k] = m[k] - self.fric.s[k];
            sz = self.fric.s[k].mul_add(self.fric.z[k], sz);
        }
        let mut hz = F::zero();
        let mut degree = F::splat(1.0);
        if K::OBJECTIVE_CONE {
            let h = K::objective_h::<NO>();
            let mo = K::objective_map::<D, NO>(&self.x, scalar);
            for k in 0..NO {
                self.obj.rz[k] = mo[k] - self.obj.s[k];
                if K::HAS_H && h[k] != 0.0 {
                    self.obj.rz[k] += h[k] * tau;
                    hz += h[k] * self.obj.z[k];
                }
                sz = self.obj.s[k].mul_add(self.obj.z[k], sz);
            }
            degree += 1.0;
        }
        if self.any_row {
            let x = self.x;
            for (r, row) in self.rows.iter_mut().enumerate() {
                if !row.any {
                    continue;
                }
                row.rz = (row_map(r, &x, scalar) + row.h * tau - row.s) * row.onf;
                sz += row.s * row.z * row.onf;
                hz += row.h * row.z;
                degree += row.onf;
            }
        }
        let aty = a_tr_times(&self.a, &g.y);
        for k in 0..D {
            self.rx[k] = aty[k] - mtz_f[k];
        }
        if K::EPIGRAPH_SHARED {
            // No local scalar: its residual is zero (the chunk may have held a sum objective).
            self.rxu = F::zero();
            acc.mtz_sigma += mask(mtz_s);
        } else {
            self.rxu = tau - mtz_s;
            acc.cx_local += mask(self.xu);
        }
        acc.sz += mask(sz);
        acc.hz += mask(hz);
        acc.degree += mask(degree);
        let ax = a_times(&self.a, &self.x);
        for r in 0..6 {
            acc.af[r] += ax[r];
        }
        aty
    }

    /// The dual parts at v = y/τ of this chunk's contacts (`cones`, `bounds`; `aty` = A_iᵀy
    /// from [`Chunk::residuals`], `inv_tau` = 1/τ): y_i = A_iᵀv + (α_i − β_i)e_z with the
    /// bound rows' duals α = z_upper/τ, β = z_lower/τ.
    #[inline(always)]
    pub(crate) fn dual_parts<C: DualCone<D>>(
        &self,
        cones: &[C],
        bounds: &[Bounds],
        aty: &V<D>,
        inv_tau: F,
    ) -> LaneDual {
        let it = inv_tau;
        let mut y: V<D> = crate::lanes::array(|k| aty[k] * it);
        let mut bound_term = F::zero();
        if self.any_row {
            let (up, lo) = (&self.rows[ROW_UPPER], &self.rows[ROW_LOWER]);
            let alpha = up.z * up.onf * it;
            let beta = lo.z * lo.onf * it;
            y[NORMAL] += alpha - beta;
            // h_upper = max, h_lower = −min: −α·max + β·min.
            let term = -(alpha * up.h) - beta * lo.h;
            bound_term = F::select(self.act, term, F::zero());
        }
        let mut parts = C::lane_dual_parts(self, cones, bounds, &y);
        parts.bound_term = bound_term;
        parts
    }

    /// Lane `l`'s duals (α, β) of the bound rows f_z ≤ max and f_z ≥ min, divided by τ (zero
    /// where unbounded).
    #[inline(always)]
    pub(crate) fn bound_duals(&self, l: usize, tau: f64) -> (f64, f64) {
        if !self.any_row {
            return (0.0, 0.0);
        }
        let z = |k: usize| {
            let r = &self.rows[k];
            if r.on.lane(l) { r.z.0[l] / tau } else { 0.0 }
        };
        (z(ROW_UPPER), z(ROW_LOWER))
    }
}

/// A contact model's dual cone in the terms of the paper's bound: distance to K*, the normal
/// shift into K* and the norm, for a chunk's dual points y (lanes of the chunk's contacts).
pub(crate) trait DualCone<const D: usize>: ContactModel<D> {
    /// The dual parts of points `y` of a chunk's contacts, lane by lane (zero in lanes
    /// without a contact; `bound_term` is left zero).
    fn lane_dual_parts<const NO: usize>(
        ch: &Chunk<D, NO>,
        cones: &[Self],
        bounds: &[Bounds],
        y: &V<D>,
    ) -> LaneDual;

    /// Adds a chunk's lane parts (its first `n` lanes) to the sums `p`, in this model's
    /// order of summation.
    fn add_lane_parts(parts: &LaneDual, n: usize, p: &mut DualParts);
}

impl DualCone<3> for PointContact {
    /// The closed form of `PointContact::dual_distance` lane by lane: 0 inside K*, ‖y‖
    /// inside the polar cone, else (μ‖y_t‖ − y_z)/√(1 + μ²).
    #[inline(always)]
    fn lane_dual_parts<const NO: usize>(
        ch: &Chunk<3, NO>,
        _cones: &[Self],
        _bounds: &[Bounds],
        y: &V<3>,
    ) -> LaneDual {
        // The friction cone's scale of f_z is μ (cone coordinate 0, `SOC_ORDER`).
        let mu = ch.sc[0];
        let t2 = y[0] * y[0] + y[1] * y[1];
        let t = t2.sqrt();
        let z = y[2];
        let norm = (t2 + z * z).sqrt();
        let mt = mu * t;
        let edge = (mt - z) / (1.0 + mu * mu).sqrt();
        let inside = z.lt(mt).not();
        let polar = (mu * z).le(-t);
        let d = F::select(inside, F::zero(), F::select(polar, norm, edge));
        let shift = (mt - z).max(F::zero());
        let act = ch.act;
        let keep = |x: F| F::select(act, x, F::zero());
        LaneDual {
            bound_term: F::zero(),
            dist: keep(d),
            dist2: keep(d * d),
            shift: keep(shift),
            norm: keep(norm),
        }
    }

    /// Each sum over the chunk's lanes first (d ≥ 0, so the zeros of empty lanes leave the
    /// maximum alone).
    #[inline(always)]
    fn add_lane_parts(parts: &LaneDual, _n: usize, p: &mut DualParts) {
        p.sum_dist += parts.dist.sum(W);
        p.max_dist = p.max_dist.max(parts.dist.max_of(W));
        p.sum_dist2 += parts.dist2.sum(W);
        p.sum_shift += parts.shift.sum(W);
        p.sum_norm += parts.norm.sum(W);
    }
}

impl DualCone<4> for SoftContact {
    /// No closed form (`SoftContact::dual_distance`): contact by contact.
    #[inline(always)]
    fn lane_dual_parts<const NO: usize>(
        ch: &Chunk<4, NO>,
        cones: &[Self],
        _bounds: &[Bounds],
        y: &V<4>,
    ) -> LaneDual {
        let mut parts = LaneDual::default();
        for l in 0..W {
            if !ch.act.lane(l) {
                continue;
            }
            let y = SVector::<f64, 4>::from_fn(|k, _| y[k].0[l]);
            let cone = &cones[l];
            let d = cone.dual_distance(&y);
            parts.dist.0[l] = d;
            parts.dist2.0[l] = d * d;
            parts.shift.0[l] = cone.dual_normal_shift(&y);
            parts.norm.0[l] = y.norm();
        }
        parts
    }

    /// Lane by lane into the running sums.
    #[inline(always)]
    fn add_lane_parts(parts: &LaneDual, n: usize, p: &mut DualParts) {
        for l in 0..n {
            let d = parts.dist.0[l];
            p.sum_dist += d;
            p.max_dist = p.max_dist.max(d);
            p.sum_dist2 += parts.dist2.0[l];
            p.sum_shift += parts.shift.0[l];
            p.sum_norm += parts.norm.0[l];
        }
    }
}
