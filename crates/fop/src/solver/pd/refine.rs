//! Iterative refinement of a solve against the full KKT system, for the last iterations.
//!
//! Once μ has fallen far below its initial value the blocks' condition numbers (≈ μ₀/μ) make
//! unrefined steps lose the accuracy the last iterations need. A refined solve computes the
//! residual of `Aᵀdy − Mᵀdz = q1, A dx = q2, M dx + W²dz = p` at its steps, solves again
//! with the residual as right-hand side and adds the correction, a few rounds at most.

// Coordinates are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use crate::lane_soc::{V, axpy, dot, zeros};
use crate::lanes::{F, Mask};
use crate::solver::pd::form::Form;
use crate::solver::pd::maps::{a_times, a_tr_times, fric_map, row_map};
use crate::solver::pd::vars::Chunk;

/// Rounds of iterative refinement a solve may take.
pub(crate) const REFINE_ROUNDS: usize = 3;
/// Refinement stops once the residual is this small relative to the right-hand side.
pub(crate) const REFINE_TOL: f64 = 1e-14;

/// Sums over contacts of one refinement residual, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RefineSums {
    /// Σ (Mᵀdz)_σ (shared σ).
    pub mtdz_sigma: F,
    /// Σ A_i dx_i.
    pub adx: [F; 6],
    /// ‖q1‖² + ‖p‖² of the blocks' right-hand sides being replaced (first round).
    pub rhs2: F,
    /// ‖residual‖² of the blocks and cones.
    pub e2: F,
}

impl Default for RefineSums {
    fn default() -> Self {
        Self {
            mtdz_sigma: F::zero(),
            adx: [F::zero(); 6],
            rhs2: F::zero(),
            e2: F::zero(),
        }
    }
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// Adds the solve's steps to the accumulated ones (`first`: starts them) and replaces its
    /// right-hand sides q1, p by the residual of the full system at the current steps, in
    /// the lanes of `live` (elsewhere by zero, so that the next correction is zero there and
    /// the accumulated steps stay as they are).
    #[inline(always)]
    pub(crate) fn refine_residual<K: Form, const C: bool>(
        &mut self,
        dsigma: F,
        dy: &[F; 6],
        first: bool,
        live: Mask,
        acc: &mut RefineSums,
    ) {
        let act = self.act;
        let mask = |x: F| F::select(act, x, F::zero());
        let keep = |x: F| F::select(live, x, F::zero());
        let constant = C;
        let sol = *self.solve_ref::<C>();
        let (dzf, dzo) = if constant {
            (self.fric.dz1, self.obj.dz1)
        } else {
            (self.fric.dz, self.obj.dz)
        };
        let (mtdz_f, mtdz_s) =
            self.pull_back::<K>(&dzf, &dzo, |r| if constant { r.dz1 } else { r.dz });
        let adx = a_times(&self.a, &sol.dx);
        for r in 0..6 {
            acc.adx[r] += adx[r];
        }
        let dscalar = if K::EPIGRAPH_SHARED { dsigma } else { sol.du };
        let (pf, po) = if constant {
            (self.fric.p1, self.obj.p1)
        } else {
            (self.fric.p, self.obj.p)
        };
        if first {
            let mut r2 = dot(&sol.q1, &sol.q1, D) + sol.q1u * sol.q1u + dot(&pf, &pf, D);
            if K::OBJECTIVE_CONE {
                r2 += dot(&po, &po, NO);
            }
            for row in self.rows.iter().filter(|r| r.any) {
                let p = if constant { row.p1 } else { row.p };
                r2 += p * p * row.onf;
            }
            acc.rhs2 += mask(r2);
        }
        let aty = a_tr_times(&self.a, dy);
        let e1: V<D> = crate::lanes::array(|k| keep(sol.q1[k] - (aty[k] - mtdz_f[k])));
        let mut e = dot(&e1, &e1, D);
        let mut e1u = F::zero();
        if K::EPIGRAPH_SHARED {
            acc.mtdz_sigma += mask(mtdz_s);
        } else {
            e1u = keep(sol.q1u + mtdz_s);
            e += e1u * e1u;
        }
        let dx = sol.dx;
        let mf = fric_map(&self.sc, &dx);
        let w2f = self.fric.nt.apply2(&dzf, D);
        let ef: V<D> = crate::lanes::array(|k| keep(pf[k] - (mf[k] + w2f[k])));
        e += dot(&ef, &ef, D);
        let eo = if K::OBJECTIVE_CONE {
            let mo = K::objective_map::<D, NO>(&dx, dscalar);
            let w2o = self.obj.nt.apply2(&dzo, NO);
            let eo: V<NO> = crate::lanes::array(|k| keep(po[k] - (mo[k] + w2o[k])));
            e += dot(&eo, &eo, NO);
            eo
        } else {
            zeros()
        };
        if constant {
            self.fric.p1 = ef;
            self.obj.p1 = eo;
        } else {
            self.fric.p = ef;
            self.obj.p = eo;
        }
        for (k, row) in self.rows.iter_mut().enumerate() {
            if !row.any {
                continue;
            }
            let dz = if constant { row.dz1 } else { row.dz };
            let p = if constant { row.p1 } else { row.p };
            let er = keep((p - (row_map(k, &dx, dscalar) + row.w * row.w * dz)) * row.onf);
            e += er * er;
            if constant {
                row.p1 = er;
            } else {
                row.p = er;
            }
            if first {
                self.acc.dz_rows[k] = dz;
            } else {
                self.acc.dz_rows[k] += F::select(live, dz, F::zero());
            }
        }
        acc.e2 += mask(e);
        let s = self.solve_mut::<C>();
        s.q1 = e1;
        s.q1u = e1u;
        let one = F::splat(1.0);
        if first {
            self.acc.dx = sol.dx;
            self.acc.du = sol.du;
            self.acc.dz_fric = dzf;
            self.acc.dz_obj = dzo;
        } else {
            // Only the lanes still refining take the correction (the others' is zero, or
            // was solved from a residual they no longer use).
            let add = F::select(live, one, F::zero());
            axpy(&mut self.acc.dx, &sol.dx, add, D);
            self.acc.du += sol.du * add;
            axpy(&mut self.acc.dz_fric, &dzf, add, D);
            axpy(&mut self.acc.dz_obj, &dzo, add, NO);
        }
    }

    /// The accumulated steps become the solve's result (`C`: the constant one).
    #[inline(always)]
    pub(crate) fn take_refined<const C: bool>(&mut self) {
        let acc = self.acc;
        let constant = C;
        let s = self.solve_mut::<C>();
        s.dx = acc.dx;
        s.du = acc.du;
        if constant {
            self.fric.dz1 = acc.dz_fric;
            self.obj.dz1 = acc.dz_obj;
        } else {
            self.fric.dz = acc.dz_fric;
            self.obj.dz = acc.dz_obj;
        }
        for (k, r) in self.rows.iter_mut().enumerate() {
            if r.any {
                if constant {
                    r.dz1 = acc.dz_rows[k];
                } else {
                    r.dz = acc.dz_rows[k];
                }
            }
        }
    }
}
