//! The per-contact half of every walk of the problem-per-lane engine, behind one trait: a
//! kernel holds contact i of every lane's problem and does, lane by lane, what each walk needs
//! of it. The driver (`step.rs`, `init.rs`, `finish.rs`) sums what the kernels return.
//!
//! [`Chunk`] (the one-problem engine's kernels, `solver/pd/`) serves every contact model,
//! objective and bound; `point_max.rs` is a lean kernel for the most common shape (point
//! contacts, max_force, no bounds).

// Rows are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, Vector6};

use crate::lanes::{F, Mask, W};
use crate::model::{Bounds, SOC_ORDER};
use crate::solver::pd::{
    BackSums, CONSTANT, Chunk, DualCone, Form, LaneDual, LaneGlobals, LaneReduced, LaneRhs,
    ROW_LOWER, ROW_OBJ, ROW_UPPER, RefineSums, ResidualSums, STEP, add_back_sums, forward_constant,
    init_forward,
};

/// What the `prepare` walk sums over each lane's contacts.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prepared {
    pub res: ResidualSums,
    pub dual: LaneDualSums,
    pub reduced: LaneReduced,
    pub rhs1: LaneRhs,
    pub rhs2: LaneRhs,
    /// Lanes whose cones were all inside and scaled, and whose blocks all factored.
    pub scaled: Mask,
    pub factored: Mask,
}

/// Sums of the dual parts over each lane's contacts (`DualParts` lane by lane).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LaneDualSums {
    pub bound_term: F,
    pub sum_dist: F,
    pub max_dist: F,
    pub sum_dist2: F,
    pub sum_shift: F,
    pub sum_norm: F,
}

impl LaneDualSums {
    /// Adds one contact's parts.
    #[inline(always)]
    pub fn add(&mut self, p: &LaneDual) {
        self.bound_term += p.bound_term;
        self.sum_dist += p.dist;
        self.max_dist = self.max_dist.max(p.dist);
        self.sum_dist2 += p.dist2;
        self.sum_shift += p.shift;
        self.sum_norm += p.norm;
    }
}

/// A contact's bounds and cone as the primal point's clamp reads them, lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Clamp {
    /// μ, and √σ of a soft contact's torsion (zero for point contacts).
    pub mu: F,
    pub torsion: F,
    /// Lanes with an upper bound f_z ≤ max, and max; lanes with a lower bound, and min.
    pub upper: (Mask, F),
    pub lower: (Mask, F),
}

/// Contact i of W problems, one per lane, as the problem-per-lane engine drives it (all
/// methods lane by lane; `#[inline(always)]` so that the walks compile them for the
/// kernels' instruction set). K is the objective, C the contact model, D its force
/// components.
pub(crate) trait LaneKernel<K: Form, C: DualCone<D>, const D: usize>: Clone + Send {
    /// A kernel whose lanes hold no problem.
    fn empty() -> Self;

    /// Lane `l`'s contact: its matrix in internal rows, its cone, and whether it has an upper
    /// and a lower normal-force bound.
    fn set_contact(&mut self, l: usize, a: &SMatrix<f64, 6, D>, cone: &C, upper: bool, lower: bool);

    /// Lane `l`'s normal-force bounds in internal units (±∞ where none).
    fn set_bounds(&mut self, l: usize, max: f64, min: f64);

    /// Recomputes what is derived from every lane's contact (after loads).
    fn refresh(&mut self);

    /// The lanes the next walks move and sum (their problems are running).
    fn set_act(&mut self, act: Mask);

    /// The `prepare` walk's part: the pending step `alpha`, residuals, dual parts at y/τ,
    /// scalings, the block factor and the forward solves of the constant and predictor
    /// right-hand sides, added to `acc`.
    #[allow(clippy::too_many_arguments)]
    fn prepare(
        &mut self,
        alpha: F,
        g: &LaneGlobals,
        inv_tau: F,
        cones: &[C; W],
        bounds: &[Bounds; W],
        acc: &mut Prepared,
    );

    /// Back substitution of the constant solve and the predictor's, with what dτ needs.
    fn back_pair(&mut self, c: (F, &[F; 6]), s: (F, &[F; 6]), sums: &mut (BackSums, BackSums));

    /// Back substitution of the constant solve (`CT`) or the step's, with what dτ needs.
    fn back<const CT: bool>(&mut self, ds: F, dy: &[F; 6], sums: &mut BackSums);

    /// The step walk's part: the current solve plus dτ times the constant one, every cone's
    /// ds and the longest step keeping the cones inside (`affine`: the predictor's).
    fn step(&mut self, dtau: F, affine: bool) -> F;

    /// The corrector's right-hand side (σμ = `sm`, η = 1 − σ) and its forward solve.
    fn correct(&mut self, eta: F, sm: F, rhs: &mut LaneRhs);

    /// Moves the running lanes by `alpha` along the step (α = 0: exactly nothing).
    fn update(&mut self, alpha: F);

    /// Iterative refinement: the residual of the full system at the solve's steps as the new
    /// right-hand side (in the lanes of `live`; zero elsewhere), steps accumulated.
    fn refine_residual<const CT: bool>(
        &mut self,
        ds: F,
        dy: &[F; 6],
        first: bool,
        live: Mask,
        acc: &mut RefineSums,
    );

    /// The forward solve of the right-hand side [`LaneKernel::refine_residual`] left.
    fn refine_forward<const CT: bool>(&mut self, rhs: &mut LaneRhs);

    /// The accumulated steps become the solve's.
    fn take_refined<const CT: bool>(&mut self);

    /// What dτ needs of the solve's steps as they stand.
    fn back_sums<const CT: bool>(&self, sums: &mut BackSums);

    /// The initial point's factor (identity scaling) of the lanes in `act`; the singular lanes.
    fn init_factor(&mut self, sums: &mut LaneReduced) -> Mask;

    /// The forward solve of the primal (p = −h) or dual least-squares right-hand side.
    fn init_forward(&mut self, primal: bool, rhs: &mut LaneRhs);

    /// Back substitution of the least-squares solve, its point taken in the lanes of `new`:
    /// s and x (`primal`) or z. Returns −(smallest eigenvalue) of the point's cones.
    fn init_take(&mut self, primal: bool, ds: F, dy: &[F; 6], new: Mask) -> F;

    /// Adds `k`·e to every cone's s (`primal`) or z, in the lanes of `act`.
    fn init_shift(&mut self, primal: bool, k: F);

    /// The forces of the friction cone's slack s·`inv_tau`.
    fn slack_forces(&self, inv_tau: F) -> [F; D];

    /// The back substitution of a right-hand side whose blocks are zero: δ = L⁻ᵀ(−Yᵀdy − z dσ).
    fn metric_step(&self, ds: F, dy: &[F; 6]) -> [F; D];

    /// The contact matrices in internal rows, a[r][j].
    fn a(&self) -> &[[F; D]; 6];

    /// The cone and bounds for the primal point's clamp.
    fn clamp(&self) -> Clamp;

    /// Lane `l`'s bound rows' duals (α, β) divided by τ.
    fn bound_duals(&self, l: usize, tau: f64) -> (f64, f64);

    /// Lane `l`'s column j of Y = A L⁻ᵀ (for the reduced system from rows).
    fn y_column(&self, l: usize, j: usize) -> Vector6<f64>;
}

impl<K: Form, C: DualCone<D>, const D: usize, const NO: usize> LaneKernel<K, C, D>
    for Chunk<D, NO>
{
    fn empty() -> Self {
        Self {
            n: W,
            act: Mask::default(),
            ..Self::default()
        }
    }

    fn set_contact(
        &mut self,
        l: usize,
        a: &SMatrix<f64, 6, D>,
        cone: &C,
        upper: bool,
        lower: bool,
    ) {
        for r in 0..6 {
            for j in 0..D {
                self.a[r][j].0[l] = a[(r, j)];
            }
        }
        let scale = cone.soc_scale();
        for q in 0..D {
            self.sc[q].0[l] = scale[SOC_ORDER[q]];
        }
        self.rows[ROW_OBJ].on.set(l, K::OBJECTIVE_ROW);
        self.rows[ROW_OBJ].h.0[l] = 0.0;
        self.rows[ROW_UPPER].on.set(l, upper);
        self.rows[ROW_LOWER].on.set(l, lower);
    }

    fn set_bounds(&mut self, l: usize, max: f64, min: f64) {
        self.rows[ROW_UPPER].h.0[l] = if max.is_finite() { max } else { 0.0 };
        self.rows[ROW_LOWER].h.0[l] = if min.is_finite() { -min } else { 0.0 };
    }

    fn refresh(&mut self) {
        for row in self.rows.iter_mut() {
            row.onf = row.on.ones();
            row.any = row.on.any(W);
        }
        self.any_row = self.rows.iter().any(|r| r.any);
    }

    #[inline(always)]
    fn set_act(&mut self, act: Mask) {
        self.act = act;
    }

    #[inline(always)]
    fn prepare(
        &mut self,
        alpha: F,
        g: &LaneGlobals,
        inv_tau: F,
        cones: &[C; W],
        bounds: &[Bounds; W],
        acc: &mut Prepared,
    ) {
        let live = self.act;
        self.update::<K>(alpha);
        let aty = self.residuals::<K>(g, &mut acc.res);
        let parts = self.dual_parts(cones, bounds, &aty, inv_tau);
        acc.dual.add(&parts);
        acc.scaled = acc.scaled.and(self.scale::<K>());
        // Lanes whose cones left the interior are not factored (their answer is decided
        // now); the others' blocks are.
        self.act = acc.scaled;
        let singular = self.factor::<K>(&mut acc.reduced);
        acc.factored = acc.factored.and(singular.not());
        forward_constant::<K, D, NO>(self, &mut acc.rhs1);
        self.set_predictor_rhs::<K>();
        let q1 = crate::lanes::array(|j| -self.rx[j]);
        let q1u = -self.rxu;
        self.forward::<K, STEP>(&q1, q1u, &mut acc.rhs2);
        self.act = live;
    }

    #[inline(always)]
    fn back_pair(&mut self, c: (F, &[F; 6]), s: (F, &[F; 6]), sums: &mut (BackSums, BackSums)) {
        self.back::<K, CONSTANT>(c.0, c.1);
        add_back_sums::<K, CONSTANT, D, NO>(self, &mut sums.0);
        self.back::<K, STEP>(s.0, s.1);
        add_back_sums::<K, STEP, D, NO>(self, &mut sums.1);
    }

    #[inline(always)]
    fn back<const CT: bool>(&mut self, ds: F, dy: &[F; 6], sums: &mut BackSums) {
        Chunk::back::<K, CT>(self, ds, dy);
        add_back_sums::<K, CT, D, NO>(self, sums);
    }

    #[inline(always)]
    fn step(&mut self, dtau: F, affine: bool) -> F {
        self.combine::<K>(dtau);
        self.step_length::<K>(affine)
    }

    #[inline(always)]
    fn correct(&mut self, eta: F, sm: F, rhs: &mut LaneRhs) {
        let (q1, q1u) = self.set_corrector_rhs::<K>(eta, sm);
        self.forward::<K, STEP>(&q1, q1u, rhs);
    }

    #[inline(always)]
    fn update(&mut self, alpha: F) {
        Chunk::update::<K>(self, alpha);
    }

    #[inline(always)]
    fn refine_residual<const CT: bool>(
        &mut self,
        ds: F,
        dy: &[F; 6],
        first: bool,
        live: Mask,
        acc: &mut RefineSums,
    ) {
        Chunk::refine_residual::<K, CT>(self, ds, dy, first, live, acc);
    }

    #[inline(always)]
    fn refine_forward<const CT: bool>(&mut self, rhs: &mut LaneRhs) {
        let s = *self.solve_ref::<CT>();
        self.forward::<K, CT>(&s.q1, s.q1u, rhs);
    }

    #[inline(always)]
    fn take_refined<const CT: bool>(&mut self) {
        Chunk::take_refined::<CT>(self);
    }

    #[inline(always)]
    fn back_sums<const CT: bool>(&self, sums: &mut BackSums) {
        add_back_sums::<K, CT, D, NO>(self, sums);
    }

    #[inline(always)]
    fn init_factor(&mut self, sums: &mut LaneReduced) -> Mask {
        self.identity_scaling();
        self.factor::<K>(sums)
    }

    #[inline(always)]
    fn init_forward(&mut self, primal: bool, rhs: &mut LaneRhs) {
        init_forward::<K, D, NO>(self, primal, rhs);
    }

    #[inline(always)]
    fn init_take(&mut self, primal: bool, ds: F, dy: &[F; 6], new: Mask) -> F {
        Chunk::back::<K, STEP>(self, ds, dy);
        let pick = |old: F, dz: F| F::select(new, -dz, old);
        let fric: [F; D] = crate::lanes::array(|k| {
            let old = if primal {
                self.fric.s[k]
            } else {
                self.fric.z[k]
            };
            pick(old, self.fric.dz[k])
        });
        let obj: [F; NO] = crate::lanes::array(|k| {
            let old = if primal { self.obj.s[k] } else { self.obj.z[k] };
            pick(old, self.obj.dz[k])
        });
        if primal {
            self.x = crate::lanes::array(|k| F::select(new, self.sol.dx[k], self.x[k]));
            self.xu = F::select(new, self.sol.du, self.xu);
            self.fric.s = fric;
            if K::OBJECTIVE_CONE {
                self.obj.s = obj;
            }
        } else {
            self.fric.z = fric;
            if K::OBJECTIVE_CONE {
                self.obj.z = obj;
            }
        }
        // Rows a lane's contact does not have stay at e there.
        for r in self.rows.iter_mut() {
            let old = if primal { r.s } else { r.z };
            let v = F::select(new, F::select(r.on, -r.dz, F::splat(1.0)), old);
            if primal {
                r.s = v;
            } else {
                r.z = v;
            }
        }
        self.violation::<K>(primal)
    }

    #[inline(always)]
    fn init_shift(&mut self, primal: bool, k: F) {
        self.shift::<K>(primal, k);
    }

    #[inline(always)]
    fn slack_forces(&self, inv_tau: F) -> [F; D] {
        let mut f = [F::zero(); D];
        for q in 0..D {
            f[SOC_ORDER[q]] = self.fric.s[q] * inv_tau / self.sc[q];
        }
        f
    }

    #[inline(always)]
    fn metric_step(&self, ds: F, dy: &[F; 6]) -> [F; D] {
        self.block.zero_rhs_step(ds, dy, K::EPIGRAPH_SHARED)
    }

    #[inline(always)]
    fn a(&self) -> &[[F; D]; 6] {
        &self.a
    }

    #[inline(always)]
    fn clamp(&self) -> Clamp {
        let (up, lo) = (&self.rows[ROW_UPPER], &self.rows[ROW_LOWER]);
        Clamp {
            mu: self.sc[0],
            torsion: if D == 4 { self.sc[3] } else { F::zero() },
            upper: (up.on, up.h),
            lower: (lo.on, -lo.h),
        }
    }

    fn bound_duals(&self, l: usize, tau: f64) -> (f64, f64) {
        Chunk::bound_duals(self, l, tau)
    }

    fn y_column(&self, l: usize, j: usize) -> Vector6<f64> {
        Vector6::from_fn(|r, _| self.block.y[j][r].0[l])
    }
}
