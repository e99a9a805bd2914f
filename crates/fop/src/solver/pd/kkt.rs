//! The KKT system of one iteration: every contact's block factor and its part of each solve,
//! a chunk of contacts at a time.
//!
//! Eliminating dz = W⁻²(p − M dx) leaves `[MᵀW⁻²M  Aᵀ; A  0]`, block-arrow with one block
//! H_i = (MᵀW⁻²M)_ii per contact over its forces and epigraph scalar. A local scalar u_i is
//! eliminated inside its block; the forces' block is factored H = L Lᵀ, Y_i = A_i L⁻ᵀ, and
//! the sums Σ Y_iY_iᵀ (and, for a shared σ, Σ Y_i L⁻¹h_fσ and the blocks' Schur complements)
//! form the 7×7 reduced system of `newton.rs`. Each right-hand side then costs one forward
//! solve per block, a 7×7 solve and one back substitution per block:
//!
//! ```text
//!   H dx + Aᵀ dy = q1 + MᵀW⁻²p,   A dx = q2,   dz = W⁻²(p − M dx)
//! ```
//!
//! While a contact's cones are well scaled its block is formed from the written-out W⁻²
//! (`LaneNt::inv2_matrix`) and factored by Cholesky. A lane whose cones' scaling has run
//! away (late iterations, contacts pinned to a boundary), or whose formed block is not
//! numerically positive definite, has its block factored by a QR factorisation of rows B
//! with BᵀB = H (`Nt::inverse_rows`), which never forms H.

// Coordinates and lanes are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use crate::lane_soc::{V, push_lane, zeros};
use crate::lanes::{F, Mask, W};
use crate::model::{NORMAL, SOC_ORDER};
use crate::soc::RowStack;
use crate::solver::pd::form::{Form, QR_COLS};
use crate::solver::pd::maps::{fric_map, row_map};
use crate::solver::pd::vars::{Block, BlockSolve, Chunk, ROW_MF, ROW_MS};

/// A cone whose scaling has e^θ up to this (condition number of W² up to 1e12) leaves its
/// block accurate when formed explicitly; beyond it the block is factored by QR.
const EXPLICIT_EP: f64 = 1e3;

/// Which solve a forward or back substitution is for, as the const parameter `CONSTANT` of
/// the kernels (so that each is compiled for its solve's storage).
pub(crate) const CONSTANT: bool = true;
pub(crate) const STEP: bool = false;

/// Sums over the contacts of the reduced system, kept lane by lane until the walk ends.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneReduced {
    /// Σ Y Yᵀ (upper triangle).
    pub s22: [[F; 6]; 6],
    /// Σ Y L⁻¹h_fσ.
    pub s21: [F; 6],
    /// Σ of the blocks' Schur complements.
    pub sigma: F,
}

impl LaneReduced {
    pub fn zero() -> Self {
        Self {
            s22: [[F::zero(); 6]; 6],
            s21: [F::zero(); 6],
            sigma: F::zero(),
        }
    }
}

/// Sums over the contacts of one right-hand side's forward solves, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneRhs {
    /// Σ Y ρ.
    pub yrho: [F; 6],
    /// Σ z ρ.
    pub zrho: F,
    /// Σ of the shared σ's part of MᵀW⁻²p.
    pub shared: F,
}

impl LaneRhs {
    pub fn zero() -> Self {
        Self {
            yrho: [F::zero(); 6],
            zrho: F::zero(),
            shared: F::zero(),
        }
    }
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// Factors this chunk's blocks at the current scaling and adds their part of the reduced
    /// system to `sums`. The lanes whose block is singular (their sums are meaningless).
    #[inline(always)]
    pub(crate) fn factor<K: Form>(&mut self, sums: &mut LaneReduced) -> Mask {
        let lim = F::splat(EXPLICIT_EP);
        let mut well = self.fric.nt.ep.le(lim);
        if K::OBJECTIVE_CONE {
            well = well.and(self.obj.nt.ep.le(lim));
        }
        let good = self.factor_formed::<K>();
        let redo = well.and(good).not().and(self.act);
        let mut singular = Mask::default();
        if redo.any(W) {
            for l in 0..W {
                if redo.lane(l) && !self.factor_rows::<K>(l) {
                    singular.set(l, true);
                }
            }
        }
        let b = &mut self.block;
        // Y = A L⁻ᵀ, column by column: y_i = (a_i − Σ_{k<i} l_ik y_k)/l_ii.
        for i in 0..D {
            let mut col: [F; 6] = crate::lanes::array(|r| self.a[r][i]);
            for k in 0..i {
                let lik = b.l[i][k];
                for r in 0..6 {
                    col[r] = col[r].sub_mul(lik, b.y[k][r]);
                }
            }
            let inv = b.inv_diag[i];
            for c in col.iter_mut() {
                *c *= inv;
            }
            b.y[i] = col;
        }
        for r in 0..6 {
            for q in r..6 {
                let mut g = b.y[0][r] * b.y[0][q];
                for j in 1..D {
                    g = b.y[j][r].mul_add(b.y[j][q], g);
                }
                sums.s22[r][q] += g;
            }
        }
        if K::EPIGRAPH_SHARED {
            for r in 0..6 {
                let mut g = b.y[0][r] * b.zq[0];
                for j in 1..D {
                    g = b.y[j][r].mul_add(b.zq[j], g);
                }
                sums.s21[r] += g;
            }
            sums.sigma += F::select(self.act, b.schur, F::zero());
        }
        singular
    }

    /// The blocks formed from the written-out scalings and factored by Cholesky; the mask
    /// of lanes where the formed block was numerically positive definite.
    #[inline(always)]
    fn factor_formed<K: Form>(&mut self) -> Mask {
        let wf = self.fric.nt.inv2_matrix(D);
        let mut hff = [[F::zero(); D]; D];
        for j in 0..D {
            for k in 0..D {
                hff[SOC_ORDER[j]][SOC_ORDER[k]] = self.sc[j] * self.sc[k] * wf[j][k];
            }
        }
        let mut hfs = zeros::<D>();
        let mut hss = F::zero();
        if K::OBJECTIVE_CONE {
            K::add_objective_block(&self.obj.nt.inv2_matrix(NO), &mut hff, &mut hfs, &mut hss);
        }
        if self.any_row {
            for (r, row) in self.rows.iter().enumerate() {
                if !row.any {
                    continue;
                }
                let k = row.onf / (row.w * row.w);
                hff[NORMAL][NORMAL] += ROW_MF[r] * ROW_MF[r] * k;
                if ROW_MS[r] != 0.0 {
                    hfs[NORMAL] += ROW_MF[r] * ROW_MS[r] * k;
                    hss += ROW_MS[r] * ROW_MS[r] * k;
                }
            }
        }
        let b = &mut self.block;
        let mut ok = Mask::all_set();
        if !K::EPIGRAPH_SHARED {
            // Eliminate the local scalar: H_ff − h_fu h_fuᵀ / h_uu.
            ok = hss.gt(F::zero());
            let inv = 1.0 / hss;
            for a in 0..D {
                let ka = hfs[a] * inv;
                for c in 0..D {
                    hff[a][c] = hff[a][c].sub_mul(ka, hfs[c]);
                }
            }
            b.hfu = hfs;
            b.huu = hss;
            b.inv_huu = inv;
        }
        // Cholesky, lane by lane (a NaN pivot fails too).
        for j in 0..D {
            let mut d = hff[j][j];
            for k in 0..j {
                d = d.sub_mul(b.l[j][k], b.l[j][k]);
            }
            ok = ok.and(d.gt(F::zero()));
            let d = d.sqrt();
            let inv = 1.0 / d;
            b.l[j][j] = d;
            b.inv_diag[j] = inv;
            for i in j + 1..D {
                let mut s = hff[i][j];
                for k in 0..j {
                    s = s.sub_mul(b.l[i][k], b.l[j][k]);
                }
                b.l[i][j] = s * inv;
            }
            for i in 0..j {
                b.l[i][j] = F::zero();
            }
        }
        if K::EPIGRAPH_SHARED {
            let mut z = hfs;
            forward_solve(&b.l, &b.inv_diag, &mut z);
            let mut zz = z[0] * z[0];
            for k in 1..D {
                zz = z[k].mul_add(z[k], zz);
            }
            b.zq = z;
            b.schur = hss - zz;
            // Roundoff can leave the Schur complement at or below zero; the rows' QR gives
            // it without the cancellation.
            ok = ok.and(b.schur.gt(F::zero()));
        }
        ok
    }

    /// Lane `l`'s block from a QR factorisation of rows B with BᵀB = H. A shared σ goes last
    /// (R's last row is then its Schur complement's square root), a local u first (R's
    /// trailing block is then the force block with u eliminated). False if singular.
    fn factor_rows<K: Form>(&mut self, l: usize) -> bool {
        let (col_f, col_s) = if K::EPIGRAPH_SHARED { (0, D) } else { (1, 0) };
        let mut rows = RowStack::<QR_COLS>::new();
        let sc = self.sc;
        self.fric.nt.inverse_rows(
            D,
            |k| {
                let mut r = [F::zero(); QR_COLS];
                r[col_f + SOC_ORDER[k]] = sc[k];
                r
            },
            &mut |r| push_lane(&mut rows, &r, l),
        );
        if K::OBJECTIVE_CONE {
            self.obj.nt.inverse_rows(
                NO,
                |k| K::objective_row::<D>(k, col_f, col_s).map(F::splat),
                &mut |r| push_lane(&mut rows, &r, l),
            );
        }
        for (r, row) in self.rows.iter().enumerate() {
            if !row.on.lane(l) {
                continue;
            }
            let k = 1.0 / row.w.0[l];
            let mut v = [0.0; QR_COLS];
            v[col_f + NORMAL] = k * ROW_MF[r];
            v[col_s] += k * ROW_MS[r];
            rows.push(v);
        }
        let Some(rr) = rows.qr_r(D + 1) else {
            return false;
        };
        let b = &mut self.block;
        for a in 0..D {
            for c in 0..D {
                b.l[a][c].0[l] = if c <= a {
                    rr[col_f + c][col_f + a]
                } else {
                    0.0
                };
            }
            let d = b.l[a][a].0[l];
            if !(d.is_finite() && d != 0.0) {
                return false;
            }
            b.inv_diag[a].0[l] = 1.0 / d;
        }
        if K::EPIGRAPH_SHARED {
            for a in 0..D {
                b.zq[a].0[l] = rr[a][D];
            }
            b.schur.0[l] = rr[D][D] * rr[D][D];
        } else {
            let r00 = rr[0][0];
            for a in 0..D {
                b.hfu[a].0[l] = r00 * rr[0][1 + a];
            }
            b.huu.0[l] = r00 * r00;
            b.inv_huu.0[l] = 1.0 / (r00 * r00);
        }
        true
    }

    /// Forward solve of the block right-hand side q1 + MᵀW⁻²p for the constant solve (`C`)
    /// or the step's, whose first-row parts are `q1` (forces) and `q1u` (local scalar); adds
    /// to `sums`.
    #[inline(always)]
    pub(crate) fn forward<K: Form, const C: bool>(
        &mut self,
        q1: &V<D>,
        q1u: F,
        sums: &mut LaneRhs,
    ) {
        let (bf, bs) = self.pull_back_scaled::<K>(C);
        let mut rho: V<D> = crate::lanes::array(|k| bf[k] + q1[k]);
        let b = &self.block;
        let mut bu = F::zero();
        if K::EPIGRAPH_SHARED {
            sums.shared += F::select(self.act, bs, F::zero());
        } else {
            bu = bs + q1u;
            let k = bu * b.inv_huu;
            for j in 0..D {
                rho[j] = rho[j].sub_mul(b.hfu[j], k);
            }
        }
        forward_solve(&b.l, &b.inv_diag, &mut rho);
        for r in 0..6 {
            let mut s = b.y[0][r] * rho[0];
            for j in 1..D {
                s = b.y[j][r].mul_add(rho[j], s);
            }
            sums.yrho[r] += s;
        }
        if K::EPIGRAPH_SHARED {
            let mut s = b.zq[0] * rho[0];
            for j in 1..D {
                s = b.zq[j].mul_add(rho[j], s);
            }
            sums.zrho += s;
        }
        let sol = self.solve_mut::<C>();
        sol.rho = rho;
        sol.bu = bu;
        sol.q1 = *q1;
        sol.q1u = q1u;
    }

    /// Back substitution of the constant solve (`C`) or the step's from the global steps
    /// (dσ, dy): the blocks' dx (and du) and every cone's dz = W⁻²(p − M dx).
    #[inline(always)]
    pub(crate) fn back<K: Form, const C: bool>(&mut self, dsigma: F, dy: &[F; 6]) {
        let b = &self.block;
        let sol = self.solve_ref::<C>();
        let mut v = sol.rho;
        for j in 0..D {
            let mut t = b.y[j][0] * dy[0];
            for r in 1..6 {
                t = b.y[j][r].mul_add(dy[r], t);
            }
            v[j] -= t;
            if K::EPIGRAPH_SHARED {
                v[j] = v[j].sub_mul(b.zq[j], dsigma);
            }
        }
        backward_solve(&b.l, &b.inv_diag, &mut v);
        let dx = v;
        let du = if K::EPIGRAPH_SHARED {
            F::zero()
        } else {
            let mut t = b.hfu[0] * dx[0];
            for j in 1..D {
                t = b.hfu[j].mul_add(dx[j], t);
            }
            (sol.bu - t) * b.inv_huu
        };
        let dscalar = if K::EPIGRAPH_SHARED { dsigma } else { du };
        let constant = C;
        let (pf, po) = if constant {
            (&self.fric.p1, &self.obj.p1)
        } else {
            (&self.fric.p, &self.obj.p)
        };
        let mdx = fric_map(&self.sc, &dx);
        let rf: V<D> = crate::lanes::array(|k| pf[k] - mdx[k]);
        let dzf = self.fric.nt.apply_inv2(&rf, D);
        let dzo = if K::OBJECTIVE_CONE {
            let m = K::objective_map::<D, NO>(&dx, dscalar);
            let ro: V<NO> = crate::lanes::array(|k| po[k] - m[k]);
            self.obj.nt.apply_inv2(&ro, NO)
        } else {
            zeros()
        };
        if constant {
            self.fric.dz1 = dzf;
            self.obj.dz1 = dzo;
        } else {
            self.fric.dz = dzf;
            self.obj.dz = dzo;
        }
        if self.any_row {
            for (r, row) in self.rows.iter_mut().enumerate() {
                if !row.any {
                    continue;
                }
                let p = if constant { row.p1 } else { row.p };
                let dz = (p - row_map(r, &dx, dscalar)) / (row.w * row.w) * row.onf;
                if constant {
                    row.dz1 = dz;
                } else {
                    row.dz = dz;
                }
            }
        }
        let sol = self.solve_mut::<C>();
        sol.dx = dx;
        sol.du = du;
    }

    /// The constant solve's part (`C`) or the step's.
    #[inline(always)]
    pub(crate) fn solve_ref<const C: bool>(&self) -> &BlockSolve<D> {
        if C { &self.sol1 } else { &self.sol }
    }

    #[inline(always)]
    pub(crate) fn solve_mut<const C: bool>(&mut self) -> &mut BlockSolve<D> {
        if C { &mut self.sol1 } else { &mut self.sol }
    }
}

impl<const D: usize> Block<D> {
    /// δ = L⁻ᵀ(−Yᵀdy − z dσ): the back substitution of a right-hand side whose blocks are
    /// zero (the equilibrium correction of a primal point).
    #[inline(always)]
    pub(crate) fn zero_rhs_step(&self, dsigma: F, dy: &[F; 6], shared: bool) -> V<D> {
        let mut v = zeros::<D>();
        for j in 0..D {
            let mut t = self.y[j][0] * dy[0];
            for r in 1..6 {
                t = self.y[j][r].mul_add(dy[r], t);
            }
            v[j] = -t;
            if shared {
                v[j] = v[j].sub_mul(self.zq[j], dsigma);
            }
        }
        backward_solve(&self.l, &self.inv_diag, &mut v);
        v
    }
}

/// Solves L x = b in place (L lower triangular with reciprocal diagonal `inv`).
#[inline(always)]
pub(crate) fn forward_solve<const D: usize>(l: &[[F; D]; D], inv: &V<D>, b: &mut V<D>) {
    for i in 0..D {
        let mut s = b[i];
        for k in 0..i {
            s = s.sub_mul(l[i][k], b[k]);
        }
        b[i] = s * inv[i];
    }
}

/// Solves Lᵀ x = b in place.
#[inline(always)]
pub(crate) fn backward_solve<const D: usize>(l: &[[F; D]; D], inv: &V<D>, b: &mut V<D>) {
    for i in (0..D).rev() {
        let mut s = b[i];
        for k in i + 1..D {
            s = s.sub_mul(l[k][i], b[k]);
        }
        b[i] = s * inv[i];
    }
}
