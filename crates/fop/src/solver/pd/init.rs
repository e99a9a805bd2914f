//! The initial point: least-squares primal and dual points with identity scaling, shifted
//! into the cones (as ECOS), τ = κ = 1.
//!
//! With W = I the KKT system's solutions are the least-squares points: the primal one
//! (q1 = 0, q2 = b, p = −h) gives x and s = h + M x = −dz, the dual one (q1 = c, q2 = 0,
//! p = 0) gives y = −dy and z = M x = −dz. Every cone is then shifted so that its smallest
//! eigenvalue is at least one.

use nalgebra::Vector6;

use crate::lane_soc::{V, zeros};
use crate::lanes::F;
use crate::solver::pd::engine::{Engine, Problem, each_group};
use crate::solver::pd::form::Form;
use crate::solver::pd::kkt::{LaneReduced, LaneRhs, STEP};
use crate::solver::pd::vars::Chunk;

impl<const NP: usize, const NS: usize> Engine<NP, NS> {
    /// Sets the initial point; false if its least-squares systems cannot be solved.
    pub(super) fn initial<K: Form>(&mut self, pb: &mut Problem) -> bool {
        let isa = self.isa;
        let mut sums = LaneReduced::zero();
        let mut ok = true;
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| ok &=
                    identity_factor::<K, _, _>(v, &mut sums))
            },
        );
        if !ok {
            return false;
        }
        let Some(reduced) = self.reduced_factor::<K>(&sums.total(), pb) else {
            return false;
        };
        for primal in [true, false] {
            let mut rhs = LaneRhs::zero();
            isa.run_fn(
                #[inline(always)]
                || {
                    each_group!(self, pb, |v, _c| {
                        for ch in v.iter_mut() {
                            init_forward::<K, _, _>(ch, primal, &mut rhs);
                        }
                    })
                },
            );
            let (rhs, bs) = rhs.total();
            let (q1s, q2) = match (primal, K::EPIGRAPH_SHARED) {
                (true, _) => (0.0, -pb.w),
                (false, true) => (1.0, Vector6::zeros()),
                (false, false) => (0.0, Vector6::zeros()),
            };
            let Some((ds, dy)) = reduced.solve(&rhs, bs + q1s, &q2, K::EPIGRAPH_SHARED) else {
                return false;
            };
            let dyl: [F; 6] = crate::lanes::array(|r| F::splat(dy[r]));
            let dsl = F::splat(ds);
            let mut violation = f64::NEG_INFINITY;
            isa.run_fn(
                #[inline(always)]
                || {
                    each_group!(self, pb, |v, _c| {
                        for ch in v.iter_mut() {
                            ch.back::<K, STEP>(dsl, &dyl);
                            take_initial::<K, _, _>(ch, primal);
                            violation = violation.max(ch.violation::<K>(primal).max_of(ch.n));
                        }
                    })
                },
            );
            if primal {
                self.g.sigma = ds;
            } else {
                self.g.y = -dy;
            }
            // Shift every cone so that its smallest eigenvalue is at least one (ECOS shifts
            // only points outside the cones; one exactly on a boundary then blocks the
            // first step).
            if violation > -1.0 {
                each_group!(self, pb, |v, _c| {
                    for ch in v.iter_mut() {
                        ch.shift::<K>(primal, F::splat(1.0 + violation));
                    }
                });
            }
        }
        self.g.tau = 1.0;
        self.g.kappa = 1.0;
        true
    }
}

/// Factors every block with W = I; false if one is singular.
#[inline(always)]
pub(crate) fn identity_factor<K: Form, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    sums: &mut LaneReduced,
) -> bool {
    for ch in chunks.iter_mut() {
        ch.identity_scaling();
        if ch.factor::<K>(sums).any(ch.n) {
            return false;
        }
    }
    true
}

/// Sets a chunk's cone right-hand sides for the primal (p = −h) or dual (p = 0)
/// least-squares solve and solves forward.
#[inline(always)]
pub(crate) fn init_forward<K: Form, const D: usize, const NO: usize>(
    ch: &mut Chunk<D, NO>,
    primal: bool,
    rhs: &mut LaneRhs,
) {
    let h = K::objective_h::<NO>();
    ch.fric.p = zeros();
    ch.obj.p = crate::lanes::array(|k| F::splat(if primal { -h[k] } else { 0.0 }));
    for r in ch.rows.iter_mut() {
        r.p = if primal { -r.h } else { F::zero() };
    }
    // The dual solve's c: one for a local scalar (the shared one's is global).
    let q1u = F::splat(if !primal && !K::EPIGRAPH_SHARED {
        1.0
    } else {
        0.0
    });
    ch.forward::<K, STEP>(&zeros(), q1u, rhs);
}

/// s = −dz and x from the primal solve, or z = −dz from the dual one; lanes without a
/// contact, and rows a contact does not have, stay at e.
#[inline(always)]
fn take_initial<K: Form, const D: usize, const NO: usize>(ch: &mut Chunk<D, NO>, primal: bool) {
    let act = ch.act;
    let pick = |dz: F, e: f64| F::select(act, -dz, F::splat(e));
    let fric: V<D> = crate::lanes::array(|k| pick(ch.fric.dz[k], if k == 0 { 1.0 } else { 0.0 }));
    let obj: V<NO> = crate::lanes::array(|k| pick(ch.obj.dz[k], if k == 0 { 1.0 } else { 0.0 }));
    if primal {
        ch.x = crate::lanes::array(|k| F::select(act, ch.sol.dx[k], F::zero()));
        ch.xu = F::select(act, ch.sol.du, F::zero());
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
    for r in ch.rows.iter_mut().filter(|r| r.any) {
        let v = F::select(r.on.and(act), -r.dz, F::splat(1.0));
        if primal {
            r.s = v;
        } else {
            r.z = v;
        }
    }
}
