//! The initial point of the lanes just loaded (`solver/pd/init.rs` lane by lane): the
//! least-squares primal and dual points with identity scaling, shifted into the cones.
//!
//! The walks run over every lane, but only the new lanes take their results: the other lanes'
//! iterates stay as they are (their pending steps were taken before, and the scratch the walks
//! overwrite — scalings, factors, right-hand sides — is rebuilt by the next iteration).

use crate::lanes::{F, Mask, W};
use crate::solver::pd::{Form, LaneReduced, LaneRhs};

use super::reduced::{LaneFactor, lanes};
use super::{LaneCone, LaneEngine, LaneKernel};

impl<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> LaneEngine<K, C, Ch, D> {
    /// Sets the initial point of the lanes in `new`; returns the lanes whose least-squares
    /// systems could not be solved.
    #[inline(always)]
    pub(super) fn initial(&mut self, new: Mask) -> Mask {
        let shared = K::EPIGRAPH_SHARED;
        let mut sums = LaneReduced::zero();
        let mut singular = Mask::default();
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                ch.set_act(new);
                singular = singular.or(ch.init_factor(&mut sums));
            }
        };
        let (mut factor, redo) = LaneFactor::formed(&sums, shared, new.and(singular.not()));
        for l in lanes(redo) {
            factor.fix_lane(l, &sums, shared, &self.chunks);
        }
        let mut failed = new.and(factor.ok.not());
        for primal in [true, false] {
            let mut rhs = LaneRhs::zero();
            let chunks = &mut self.chunks;
            {
                for ch in chunks.iter_mut() {
                    ch.init_forward(primal, &mut rhs);
                }
            };
            let (q1s, q2): (F, [F; 6]) = match (primal, shared) {
                (true, _) => (F::zero(), crate::lanes::array(|r| -self.w[r])),
                (false, true) => (F::splat(1.0), [F::zero(); 6]),
                (false, false) => (F::zero(), [F::zero(); 6]),
            };
            let (ds, dy, finite) = factor.solve(&rhs.yrho, rhs.zrho, rhs.shared + q1s, &q2, shared);
            failed = failed.or(new.and(finite.not()));
            let mut violation = F::splat(f64::NEG_INFINITY);
            let chunks = &mut self.chunks;
            {
                for ch in chunks.iter_mut() {
                    violation = violation.max(ch.init_take(primal, ds, &dy, new));
                }
            };
            if primal {
                self.g.sigma = F::select(new, ds, self.g.sigma);
            } else {
                for (y, d) in self.g.y.iter_mut().zip(dy) {
                    *y = F::select(new, -d, *y);
                }
            }
            // Shift every cone so that its smallest eigenvalue is at least one.
            let shift = violation.gt(F::splat(-1.0)).and(new);
            if shift.any(W) {
                let k = F::select(shift, 1.0 + violation, F::zero());
                for ch in self.chunks.iter_mut() {
                    ch.init_shift(primal, k);
                }
            }
        }
        self.g.tau = F::select(new, F::splat(1.0), self.g.tau);
        self.g.kappa = F::select(new, F::splat(1.0), self.g.kappa);
        failed
    }
}
