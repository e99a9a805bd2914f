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
use crate::lanes::F;
use crate::model::{Bounds, ContactModel, NORMAL};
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
    /// Cone degree ν (one per cone and linear row).
    pub degree: f64,
}

impl Default for ResidualSums {
    fn default() -> Self {
        Self {
            af: [F::zero(); 6],
            mtz_sigma: F::zero(),
            cx_local: F::zero(),
            hz: F::zero(),
            sz: F::zero(),
            degree: 0.0,
        }
    }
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
        let af = Vector6::from_fn(|r, _| acc.af[r].sum(crate::lanes::W));
        let ry = -af - w * g.tau;
        let (rx_sigma, cx) = if K::EPIGRAPH_SHARED {
            (g.tau - acc.mtz_sigma.sum(crate::lanes::W), g.sigma)
        } else {
            (0.0, acc.cx_local.sum(crate::lanes::W))
        };
        // −bᵀy = wᵀy.
        let rtau = -cx + w.dot(&g.y) - acc.hz.sum(crate::lanes::W) - g.kappa;
        let comp = acc.sz.sum(crate::lanes::W) + g.tau * g.kappa;
        Self {
            ry,
            rx_sigma,
            rtau,
            mu: comp / (acc.degree + 1.0),
            pobj: cx / g.tau,
            gap: comp / (g.tau * g.tau),
        }
    }
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// This chunk's residuals r_x, r_z and its parts of the global sums; returns A_iᵀy.
    #[inline(always)]
    pub(crate) fn residuals<K: Form>(&mut self, g: &Globals, acc: &mut ResidualSums) -> V<D> {
        let tau = F::splat(g.tau);
        let act = self.act;
        let mask = |x: F| F::select(act, x, F::zero());
        let scalar = if K::EPIGRAPH_SHARED {
            F::splat(g.sigma)
        } else {
            self.xu
        };
        let (mtz_f, mtz_s) = self.pull_back::<K>(&self.fric.z, &self.obj.z, |r| r.z);
        let m = fric_map(&self.sc, &self.x);
        let mut sz = F::zero();
        for k in 0..D {
            self.fric.rz[k] = m[k] - self.fric.s[k];
            sz += self.fric.s[k] * self.fric.z[k];
        }
        let mut hz = F::zero();
        let mut degree = 1.0;
        if K::OBJECTIVE_CONE {
            let h = K::objective_h::<NO>();
            let mo = K::objective_map::<D, NO>(&self.x, scalar);
            for k in 0..NO {
                self.obj.rz[k] = mo[k] - self.obj.s[k];
                if K::HAS_H && h[k] != 0.0 {
                    self.obj.rz[k] += h[k] * tau;
                    hz += h[k] * self.obj.z[k];
                }
                sz += self.obj.s[k] * self.obj.z[k];
            }
            degree += 1.0;
        }
        let mut rows_degree = 0.0;
        if self.any_row {
            let x = self.x;
            for (r, row) in self.rows.iter_mut().enumerate() {
                if !row.any {
                    continue;
                }
                row.rz = (row_map(r, &x, scalar) + row.h * tau - row.s) * row.onf;
                sz += row.s * row.z * row.onf;
                hz += row.h * row.z;
                rows_degree += row.onf.sum(self.n);
            }
        }
        let y: [F; 6] = std::array::from_fn(|r| F::splat(g.y[r]));
        let aty = a_tr_times(&self.a, &y);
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
        acc.degree += degree * self.n as f64 + rows_degree;
        let ax = a_times(&self.a, &self.x);
        for r in 0..6 {
            acc.af[r] += ax[r];
        }
        aty
    }

    /// Adds the dual parts at v = y/τ of this chunk's contacts (`cones`, `bounds`) to `p`
    /// (`aty` = A_iᵀy from [`Chunk::residuals`]): y_i = A_iᵀv + (α_i − β_i)e_z with the bound
    /// rows' duals α = z_upper/τ, β = z_lower/τ.
    #[inline(always)]
    pub(crate) fn dual_parts<C: ContactModel<D>>(
        &self,
        cones: &[C],
        bounds: &[Bounds],
        aty: &V<D>,
        tau: f64,
        p: &mut DualParts,
    ) {
        let it = 1.0 / tau;
        for l in 0..self.n {
            let mut y = SVector::<f64, D>::from_fn(|k, _| aty[k].0[l] * it);
            let (alpha, beta) = self.bound_duals(l, tau);
            y[NORMAL] += alpha - beta;
            let b = &bounds[l];
            if alpha > 0.0 {
                p.bound_term -= alpha * b.max;
            }
            if beta > 0.0 {
                p.bound_term += beta * b.min;
            }
            let cone = &cones[l];
            let d = cone.dual_distance(&y);
            p.sum_dist += d;
            p.max_dist = p.max_dist.max(d);
            p.sum_dist2 += d * d;
            p.sum_shift += cone.dual_normal_shift(&y);
            p.sum_norm += y.norm();
        }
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
