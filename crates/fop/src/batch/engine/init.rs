//! The initial point of the lanes just loaded (`solver/pd/init.rs` lane by lane): the
//! least-squares primal and dual points with identity scaling, shifted into the cones.
//!
//! The walks run over every lane, but only the new lanes take their results: the other lanes'
//! iterates stay as they are (their pending steps were taken before, and the scratch the walks
//! overwrite — scalings, factors, right-hand sides — is rebuilt by the next iteration).

use crate::lane_soc::V;
use crate::lanes::{F, Mask};
use crate::solver::pd::{Chunk, Form, LaneReduced, LaneRhs, STEP, init_forward};

use super::reduced::{LaneFactor, lanes};
use super::{LaneCone, LaneEngine};

impl<K: Form, C: LaneCone<D>, const D: usize, const NO: usize> LaneEngine<K, C, D, NO> {
    /// Sets the initial point of the lanes in `new`; returns the lanes whose least-squares
    /// systems could not be solved.
    pub(super) fn initial(&mut self, new: Mask) -> Mask {
        let isa = self.isa;
        let shared = K::EPIGRAPH_SHARED;
        for ch in self.chunks.iter_mut() {
            ch.act = new;
        }
        let mut sums = LaneReduced::zero();
        let mut singular = Mask::default();
        let chunks = &mut self.chunks;
        isa.run_fn(
            #[inline(always)]
            || {
                for ch in chunks.iter_mut() {
                    ch.identity_scaling();
                    singular = singular.or(ch.factor::<K>(&mut sums));
                }
            },
        );
        let (mut factor, redo) = LaneFactor::formed(&sums, shared, new.and(singular.not()));
        for l in lanes(redo) {
            factor.fix_lane(l, &sums, shared, &self.chunks);
        }
        let mut failed = new.and(factor.ok.not());
        for primal in [true, false] {
            let mut rhs = LaneRhs::zero();
            let chunks = &mut self.chunks;
            isa.run_fn(
                #[inline(always)]
                || {
                    for ch in chunks.iter_mut() {
                        init_forward::<K, D, NO>(ch, primal, &mut rhs);
                    }
                },
            );
            let (q1s, q2): (F, [F; 6]) = match (primal, shared) {
                (true, _) => (F::zero(), std::array::from_fn(|r| -self.w[r])),
                (false, true) => (F::splat(1.0), [F::zero(); 6]),
                (false, false) => (F::zero(), [F::zero(); 6]),
            };
            let (ds, dy, finite) = factor.solve(&rhs.yrho, rhs.zrho, rhs.shared + q1s, &q2, shared);
            failed = failed.or(new.and(finite.not()));
            let mut violation = F::splat(f64::NEG_INFINITY);
            let chunks = &mut self.chunks;
            isa.run_fn(
                #[inline(always)]
                || {
                    for ch in chunks.iter_mut() {
                        ch.back::<K, STEP>(ds, &dy);
                        take_initial::<K, D, NO>(ch, primal, new);
                        violation = violation.max(ch.violation::<K>(primal));
                    }
                },
            );
            if primal {
                self.g.sigma = F::select(new, ds, self.g.sigma);
            } else {
                for r in 0..6 {
                    self.g.y[r] = F::select(new, -dy[r], self.g.y[r]);
                }
            }
            // Shift every cone so that its smallest eigenvalue is at least one.
            let shift = violation.gt(F::splat(-1.0)).and(new);
            if shift.any(crate::lanes::W) {
                let k = F::select(shift, 1.0 + violation, F::zero());
                for ch in self.chunks.iter_mut() {
                    ch.shift::<K>(primal, k);
                }
            }
        }
        self.g.tau = F::select(new, F::splat(1.0), self.g.tau);
        self.g.kappa = F::select(new, F::splat(1.0), self.g.kappa);
        failed
    }
}

/// s = −dz and x from the primal solve, or z = −dz from the dual one, in the lanes of `new`
/// only (rows a lane's contact does not have stay at e there).
#[inline(always)]
fn take_initial<K: Form, const D: usize, const NO: usize>(
    ch: &mut Chunk<D, NO>,
    primal: bool,
    new: Mask,
) {
    let pick = |old: F, dz: F| F::select(new, -dz, old);
    let fric: V<D> = std::array::from_fn(|k| {
        let old = if primal { ch.fric.s[k] } else { ch.fric.z[k] };
        pick(old, ch.fric.dz[k])
    });
    let obj: V<NO> = std::array::from_fn(|k| {
        let old = if primal { ch.obj.s[k] } else { ch.obj.z[k] };
        pick(old, ch.obj.dz[k])
    });
    if primal {
        ch.x = std::array::from_fn(|k| F::select(new, ch.sol.dx[k], ch.x[k]));
        ch.xu = F::select(new, ch.sol.du, ch.xu);
        ch.fric.s = fric;
        if K::OBJECTIVE_CONE {
            ch.obj.s = obj;
        }
    } else {
        ch.fric.z = fric;
        if K::OBJECTIVE_CONE {
            ch.obj.z = obj;
        }
    }
    for r in ch.rows.iter_mut() {
        let old = if primal { r.s } else { r.z };
        let v = F::select(new, F::select(r.on, -r.dz, F::splat(1.0)), old);
        if primal {
            r.s = v;
        } else {
            r.z = v;
        }
    }
}
