//! Every lane's reduced system: the 7×7 system of the shared scalar and the six equilibrium
//! multipliers left after the block elimination (`solver/newton.rs`), one problem per lane.
//!
//! The formed matrix S22 + s21 s21ᵀ/s11 is factored by Cholesky in every lane at once. A lane
//! whose formed matrix is not numerically positive definite, or whose pivots say it lost its
//! small directions to roundoff, gets the one-problem path's factor instead (a diagonal shift,
//! or Givens rotations of the blocks' rows), computed for that lane alone and written into it,
//! so that the solves stay one code for every lane.

// Rows and columns are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector6;

use crate::lanes::{F, Mask, W};
use crate::solver::newton::{PIVOT_RATIO_MIN, ReducedFactor, ReducedSums};
use crate::solver::pd::{DualCone, Form, LaneReduced};

use super::LaneKernel;

/// A factor L of each lane's reduced matrix (L Lᵀ = S22 + s21 s21ᵀ/s11) and the shared
/// scalar's Schur complement s11.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneFactor {
    /// L by rows (lower triangle) and 1 / L's diagonal.
    rows: [[F; 6]; 6],
    inv_diag: [F; 6],
    s11: F,
    s21: [F; 6],
    /// The lanes that have a factor.
    pub ok: Mask,
}

impl Default for LaneFactor {
    fn default() -> Self {
        Self {
            rows: [[F::zero(); 6]; 6],
            inv_diag: [F::splat(1.0); 6],
            s11: F::splat(1.0),
            s21: [F::zero(); 6],
            ok: Mask::default(),
        }
    }
}

impl LaneFactor {
    /// Factors the formed matrix of every lane in `want`; returns the factor and the lanes of
    /// `want` that need the one-problem path's factor ([`LaneFactor::fix_lane`]).
    #[inline(always)]
    pub fn formed(sums: &LaneReduced, shared: bool, want: Mask) -> (Self, Mask) {
        let s11 = if shared { sums.sigma } else { F::splat(1.0) };
        let inv_s11 = 1.0 / s11;
        let mut good = s11.gt(F::zero());
        let mut rows = [[F::zero(); 6]; 6];
        let mut inv_diag = [F::zero(); 6];
        let (mut lo, mut hi) = (F::splat(f64::INFINITY), F::zero());
        for j in 0..6 {
            let m = |r: usize, q: usize| {
                let (a, b) = if r <= q { (r, q) } else { (q, r) };
                sums.s22[a][b] + sums.s21[r] * sums.s21[q] * inv_s11
            };
            let mut d = m(j, j);
            for k in 0..j {
                d = d.sub_mul(rows[j][k], rows[j][k]);
            }
            // A NaN pivot fails too.
            good = good.and(d.gt(F::zero()));
            let d = d.sqrt();
            let inv = 1.0 / d;
            rows[j][j] = d;
            inv_diag[j] = inv;
            lo = lo.min(d);
            hi = hi.max(d);
            for i in j + 1..6 {
                let mut s = m(i, j);
                for k in 0..j {
                    s = s.sub_mul(rows[i][k], rows[j][k]);
                }
                rows[i][j] = s * inv;
            }
        }
        // Pivots spanning more than PIVOT_RATIO_MIN: the small directions are lost.
        good = good.and(lo.lt(hi * PIVOT_RATIO_MIN).not());
        let factor = Self {
            rows,
            inv_diag,
            s11,
            s21: sums.s21,
            ok: good.and(want),
        };
        (factor, good.not().and(want))
    }

    /// Lane `l`'s factor from the one-problem path: its formed matrix with a diagonal shift
    /// if that suffices, else from the rows of every block (`chunks`, one contact each). The
    /// lane is left without a factor if neither exists.
    pub fn fix_lane<K: Form, C: DualCone<D>, Ch: LaneKernel<K, C, D>, const D: usize>(
        &mut self,
        l: usize,
        sums: &LaneReduced,
        shared: bool,
        chunks: &[Ch],
    ) {
        let mut s = ReducedSums::zero();
        for r in 0..6 {
            for q in r..6 {
                let v = sums.s22[r][q].0[l];
                s.s22[(r, q)] = v;
                s.s22[(q, r)] = v;
            }
            s.s21[r] = sums.s21[r].0[l];
        }
        s.sigma = sums.sigma.0[l];
        let own = shared.then_some(0.0);
        let none = Vector6::zeros();
        let mut factor = ReducedFactor::new(&s, own, &none);
        if factor.as_ref().is_none_or(|f| f.lost_accuracy()) {
            let columns = chunks
                .iter()
                .flat_map(|ch| (0..D).map(move |j| ch.y_column(l, j)));
            factor = ReducedFactor::from_rows(&s, own, &none, columns);
        }
        let Some(f) = factor else {
            self.ok.set(l, false);
            return;
        };
        let (rows, inv, s11, s21) = f.parts();
        for i in 0..6 {
            for k in 0..6 {
                self.rows[i][k].0[l] = rows[i][k];
            }
            self.inv_diag[i].0[l] = inv[i];
            self.s21[i].0[l] = s21[i];
        }
        self.s11.0[l] = s11;
        self.ok.set(l, true);
    }

    /// Every lane's shared step dσ and multiplier step dy for a right-hand side whose block
    /// parts sum to `yrho`, `zrho`, with shared part `b_s` and equilibrium part `b_p` (as
    /// `ReducedFactor::solve`); the lanes where both are finite.
    #[inline(always)]
    pub fn solve(
        &self,
        yrho: &[F; 6],
        zrho: F,
        b_s: F,
        b_p: &[F; 6],
        shared: bool,
    ) -> (F, [F; 6], Mask) {
        let b1 = b_s - zrho;
        let k = b1 / self.s11;
        let mut x: [F; 6] = crate::lanes::array(|r| (yrho[r] - b_p[r]) - self.s21[r] * k);
        for i in 0..6 {
            let mut s = x[i];
            for k in 0..i {
                s = s.sub_mul(self.rows[i][k], x[k]);
            }
            x[i] = s * self.inv_diag[i];
        }
        for i in (0..6).rev() {
            let mut s = x[i];
            for k in i + 1..6 {
                s = s.sub_mul(self.rows[k][i], x[k]);
            }
            x[i] = s * self.inv_diag[i];
        }
        let ds = if shared {
            let mut t = b1;
            for r in 0..6 {
                t = self.s21[r].mul_add(x[r], t);
            }
            t / self.s11
        } else {
            F::zero()
        };
        let mut finite = ds.is_finite();
        for v in &x {
            finite = finite.and(v.is_finite());
        }
        (ds, x, finite)
    }
}

/// The lanes of a mask, in order.
pub(crate) fn lanes(m: Mask) -> impl Iterator<Item = usize> {
    (0..W).filter(move |&l| m.lane(l))
}
