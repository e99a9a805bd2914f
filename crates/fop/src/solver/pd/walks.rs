//! The walks over the contacts: each visits every chunk of contacts once and does everything
//! an iteration needs of it at that point, so a contact's data is read a few times per
//! iteration, not once per operation. Every walk runs compiled for the machine's best
//! instruction set (`lanes.rs`): everything it calls is `#[inline(always)]`.
//!
//! | walk       | per chunk                                                                   |
//! |------------|-----------------------------------------------------------------------------|
//! | `prepare`  | last step's update, residuals, dual parts, scaling, block factor, forward solves of the constant and predictor right-hand sides |
//! | `back`     | back substitution of one solve (or of the constant and predictor solves together) and what dτ needs of it: cᵀdx, hᵀdz, ‖W dz‖² |
//! | `step`     | the constant solve times dτ added, ds, the longest step to the boundary     |
//! | `correct`  | the corrector's right-hand side and its forward solve                      |

use nalgebra::{SMatrix, Vector6};

use crate::lane_soc::{dot, zeros};
use crate::lanes::F;
use crate::lanes::W;
use crate::model::Bounds;
use crate::solver::certificate::DualParts;
use crate::solver::newton::{ReducedSums, RhsSums};
use crate::solver::pd::form::Form;
use crate::solver::pd::kkt::{CONSTANT, LaneReduced, LaneRhs, STEP};
use crate::solver::pd::residuals::{DualCone, LaneGlobals, ResidualSums};
use crate::solver::pd::vars::{Chunk, Globals, ROW_OBJ};

/// The problem data of one contact model, as the engine reads it.
pub(crate) struct Contacts<'a, C, const D: usize> {
    /// Cone parameters per contact.
    pub cones: &'a [C],
    /// Normal-force bounds (internal units).
    pub bounds: &'a [Bounds],
    /// Contact matrices in internal rows.
    pub a: &'a [SMatrix<f64, 6, D>],
}

/// What the `prepare` walk sums over the contacts.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PrepareSums {
    pub res: ResidualSums,
    pub dual: DualParts,
    pub reduced: LaneReduced,
    /// The forward sums of the constant and of the predictor right-hand sides.
    pub rhs1: LaneRhs,
    pub rhs2: LaneRhs,
    /// Every cone was inside and scaled; every block factored.
    pub scaled: bool,
    pub factored: bool,
}

impl PrepareSums {
    pub fn new() -> Self {
        Self {
            res: ResidualSums::default(),
            dual: DualParts::default(),
            reduced: LaneReduced::zero(),
            rhs1: LaneRhs::zero(),
            rhs2: LaneRhs::zero(),
            scaled: true,
            factored: true,
        }
    }
}

impl LaneReduced {
    /// The sums over every lane, as the reduced system reads them.
    pub fn total(&self) -> ReducedSums {
        let mut s = ReducedSums::zero();
        for r in 0..6 {
            for q in r..6 {
                let v = self.s22[r][q].sum(W);
                s.s22[(r, q)] = v;
                s.s22[(q, r)] = v;
            }
            s.s21[r] = self.s21[r].sum(W);
        }
        s.sigma = self.sigma.sum(W);
        s
    }
}

impl LaneRhs {
    /// The sums over every lane, and the shared σ's part of MᵀW⁻²p.
    pub fn total(&self) -> (RhsSums, f64) {
        let mut s = RhsSums::zero();
        for r in 0..6 {
            s.yrho[r] = self.yrho[r].sum(W);
        }
        s.zrho = self.zrho.sum(W);
        (s, self.shared.sum(W))
    }
}

/// Sums of a solve's steps dτ needs: Σ ‖W dz‖² (constant solve), cᵀdx's local part and hᵀdz.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BackSums {
    pub wdz2: F,
    pub cx_local: F,
    pub hz: F,
}

impl Default for BackSums {
    fn default() -> Self {
        Self {
            wdz2: F::zero(),
            cx_local: F::zero(),
            hz: F::zero(),
        }
    }
}

/// The `prepare` walk: moves every chunk by `alpha` along the last step (if any), then
/// residuals, dual parts, scaling, factor and the forward solves of the constant and the
/// predictor right-hand sides. A chunk whose cones left the interior or whose block is
/// singular is flagged in `acc` and the rest is not factored.
#[inline(always)]
pub(crate) fn prepare<K: Form, C: DualCone<D>, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    c: &Contacts<C, D>,
    g: &Globals,
    alpha: Option<f64>,
    acc: &mut PrepareSums,
) {
    let lg = LaneGlobals::splat(g);
    let inv_tau = F::splat(1.0 / g.tau);
    for (k, ch) in chunks.iter_mut().enumerate() {
        let first = k * W;
        if let Some(alpha) = alpha {
            ch.update::<K>(F::splat(alpha));
        }
        let aty = ch.residuals::<K>(&lg, &mut acc.res);
        let parts = ch.dual_parts(&c.cones[first..], &c.bounds[first..], &aty, inv_tau);
        acc.dual.bound_term += parts.bound_term.sum(W);
        C::add_lane_parts(&parts, ch.n, &mut acc.dual);
        if !(acc.scaled && acc.factored) {
            continue;
        }
        if !ch.scale::<K>().all(ch.n) {
            acc.scaled = false;
            continue;
        }
        if ch.factor::<K>(&mut acc.reduced).any(ch.n) {
            acc.factored = false;
            continue;
        }
        forward_constant::<K, D, NO>(ch, &mut acc.rhs1);
        ch.set_predictor_rhs::<K>();
        let q1 = crate::lanes::array(|j| -ch.rx[j]);
        let q1u = -ch.rxu;
        ch.forward::<K, STEP>(&q1, q1u, &mut acc.rhs2);
    }
}

/// The constant right-hand side (−c, b, −h): its block part is −c's local scalar (−1 for
/// the sums) and −h in the cones; a chunk with neither has nothing to solve.
#[inline(always)]
pub(crate) fn forward_constant<K: Form, const D: usize, const NO: usize>(
    ch: &mut Chunk<D, NO>,
    sums: &mut LaneRhs,
) {
    let h = K::objective_h::<NO>();
    ch.fric.p1 = zeros();
    ch.obj.p1 = crate::lanes::array(|k| F::splat(-h[k]));
    let mut any_h = false;
    for (k, r) in ch.rows.iter_mut().enumerate() {
        r.p1 = -r.h;
        any_h |= r.any && k != ROW_OBJ;
    }
    if K::EPIGRAPH_SHARED && !K::HAS_H && !any_h {
        ch.sol1.rho = zeros();
        ch.sol1.bu = F::zero();
        ch.sol1.q1 = zeros();
        ch.sol1.q1u = F::zero();
        return;
    }
    let q1u = if K::EPIGRAPH_SHARED {
        F::zero()
    } else {
        F::splat(-1.0)
    };
    ch.forward::<K, CONSTANT>(&zeros(), q1u, sums);
}

/// The `back` walk for the constant solve (`C`) or the step's, with global steps (dσ, dy),
/// adding what dτ needs of it to `acc`.
#[inline(always)]
pub(crate) fn back<K: Form, const C: bool, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    dsigma: f64,
    dy: &Vector6<f64>,
    acc: &mut BackSums,
) {
    let dy: [F; 6] = crate::lanes::array(|r| F::splat(dy[r]));
    let dsigma = F::splat(dsigma);
    for ch in chunks.iter_mut() {
        ch.back::<K, C>(dsigma, &dy);
        add_back_sums::<K, C, D, NO>(ch, acc);
    }
}

/// The `back` walk of the constant solve and the predictor's together: (dσ, dy) of each,
/// and what dτ needs of each.
#[inline(always)]
pub(crate) fn back_pair<K: Form, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    constant: (f64, &Vector6<f64>),
    step: (f64, &Vector6<f64>),
    acc: &mut (BackSums, BackSums),
) {
    let dy1: [F; 6] = crate::lanes::array(|r| F::splat(constant.1[r]));
    let dy2: [F; 6] = crate::lanes::array(|r| F::splat(step.1[r]));
    let (ds1, ds2) = (F::splat(constant.0), F::splat(step.0));
    for ch in chunks.iter_mut() {
        ch.back::<K, CONSTANT>(ds1, &dy1);
        add_back_sums::<K, CONSTANT, D, NO>(ch, &mut acc.0);
        ch.back::<K, STEP>(ds2, &dy2);
        add_back_sums::<K, STEP, D, NO>(ch, &mut acc.1);
    }
}

/// The sums dτ needs from the constant solve's (`C`) or the step's steps, for steps already
/// in place (after refinement).
#[inline(always)]
pub(crate) fn back_sums<K: Form, const C: bool, const D: usize, const NO: usize>(
    chunks: &[Chunk<D, NO>],
    acc: &mut BackSums,
) {
    for ch in chunks.iter() {
        add_back_sums::<K, C, D, NO>(ch, acc);
    }
}

/// Adds a chunk's part of the sums dτ needs: cᵀdx's local part, hᵀdz and, for the
/// constant solve, ‖W dz‖².
#[inline(always)]
pub(crate) fn add_back_sums<K: Form, const C: bool, const D: usize, const NO: usize>(
    ch: &Chunk<D, NO>,
    acc: &mut BackSums,
) {
    let h = K::objective_h::<NO>();
    let act = ch.act;
    let mask = |x: F| F::select(act, x, F::zero());
    let (dz_obj, du) = if C {
        (&ch.obj.dz1, ch.sol1.du)
    } else {
        (&ch.obj.dz, ch.sol.du)
    };
    if !K::EPIGRAPH_SHARED {
        acc.cx_local += mask(du);
    }
    let mut hz = F::zero();
    if K::HAS_H {
        for k in 0..NO {
            if h[k] != 0.0 {
                hz += h[k] * dz_obj[k];
            }
        }
    }
    if ch.any_row {
        for r in ch.rows.iter().filter(|r| r.any) {
            hz += r.h * if C { r.dz1 } else { r.dz };
        }
    }
    if K::HAS_H || ch.any_row {
        acc.hz += mask(hz);
    }
    if C {
        let w = ch.fric.nt.apply(&ch.fric.dz1, D);
        let mut q = dot(&w, &w, D);
        if K::OBJECTIVE_CONE {
            let w = ch.obj.nt.apply(&ch.obj.dz1, NO);
            q += dot(&w, &w, NO);
        }
        if ch.any_row {
            for r in ch.rows.iter().filter(|r| r.any) {
                let w = r.w * r.dz1 * r.onf;
                q += w * w;
            }
        }
        acc.wdz2 += mask(q);
    }
}

/// The `step` walk (also the predictor's): the current solve plus dτ times the constant
/// one, every cone's ds and the longest step keeping every cone inside.
#[inline(always)]
pub(crate) fn step<K: Form, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    dtau: f64,
    affine: bool,
) -> f64 {
    let mut alpha = f64::INFINITY;
    let dtau = F::splat(dtau);
    for ch in chunks.iter_mut() {
        ch.combine::<K>(dtau);
        alpha = alpha.min(ch.step_length::<K>(affine).min_of(ch.n));
    }
    alpha
}

/// The `correct` walk: the corrector's right-hand side (σμ = `sm`, η = 1 − σ) and its
/// forward solve.
#[inline(always)]
pub(crate) fn correct<K: Form, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    eta: f64,
    sm: f64,
    sums: &mut LaneRhs,
) {
    let (eta, sm) = (F::splat(eta), F::splat(sm));
    for ch in chunks.iter_mut() {
        let (q1, q1u) = ch.set_corrector_rhs::<K>(eta, sm);
        ch.forward::<K, STEP>(&q1, q1u, sums);
    }
}

/// Moves every chunk by `alpha` along the step (when the iteration ends without a
/// following `prepare`).
#[inline(always)]
pub(crate) fn update<K: Form, const D: usize, const NO: usize>(
    chunks: &mut [Chunk<D, NO>],
    alpha: f64,
) {
    for ch in chunks.iter_mut() {
        ch.update::<K>(F::splat(alpha));
    }
}
