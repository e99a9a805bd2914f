//! The primal–dual interior-point method for cold solves: the homogeneous self-dual
//! embedding with Nesterov–Todd scaling and Mehrotra's predictor–corrector (as in ECOS and
//! CVXOPT's `conelp`), on the same O(M) block elimination as the barrier method.
//!
//! In the conic form of `conic.rs` (minimise cᵀx, A x = b with b = −w, s = h + M x ∈ K) the
//! embedding looks for x, y, z, s, τ, κ with s, z ∈ K, τ, κ ≥ 0 and
//!
//! ```text
//!   r_x = Aᵀy − Mᵀz + cτ           = 0      (dual residual)
//!   r_y = −A x + bτ                = 0      (equilibrium)
//!   r_z = M x + hτ − s             = 0      (cone rows)
//!   r_τ = −cᵀx − bᵀy − hᵀz − κ     = 0      (gap)
//! ```
//!
//! Its solutions are either optimal (τ > 0: x/τ, y/τ solve the problem and its dual) or a
//! Farkas certificate (κ > 0 and bᵀy + hᵀz < 0: the grasp cannot hold the object). Each
//! iteration factors the KKT matrix once: eliminating dz = W⁻²(p − M dx) leaves
//! `[MᵀW⁻²M  Aᵀ; A  0]`, block-arrow with blocks (MᵀW⁻²M)_ii per contact, which `newton.rs`
//! eliminates in O(M). Three right-hand sides reuse the factors: the constant one (for dτ),
//! the affine (predictor) one and the combined (corrector) one.
//!
//! The answer is certified exactly as the barrier method's is (`certificate.rs`): at each
//! iteration the forces x/τ are corrected onto the equilibrium and into the cones, which
//! gives a value; y/τ with the bound rows' duals gives a dual bound; the solve stops when
//! the two meet the tolerance. An infeasible answer is reported only when y lies in every
//! dual cone to roundoff and drives the wrench.

// Coordinates and lanes are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SVector, Vector6};

use crate::lane_soc::{
    LaneFrame, LaneGram, LaneNt, V, add, axpy, dot, jordan, jordan_solve, lane, max_step_lp,
    min_eig, push_lane, scale, sub, unit, zeros,
};
use crate::lanes::{F, Mask, W};
use crate::model::{ContactModel, NORMAL, SOC_ORDER};
use crate::soc::{self, Nt, RowStack};
use crate::solution::Status;
use crate::solver::Solver;
use crate::solver::certificate::{CERT_TOL, Multipliers};
use crate::solver::conic::{Conic, OBJ_N};
use crate::solver::group::Group;
use crate::solver::newton::{ReducedFactor, ReducedSums, RhsSums};
use crate::solver::objective::Mode;

/// Per-iteration diagnostics on stderr, compiled in only with the `trace` feature
/// (`cargo run --features fop/trace …`).
macro_rules! trace {
    ($($arg:tt)*) => {
        if cfg!(feature = "trace") {
            eprintln!($($arg)*);
        }
    };
}

/// Columns of a contact's QR factorisation: up to four force components and σ.
const QR_COLS: usize = 5;
/// A cone whose scaling has e^θ up to this (condition number of W² up to 1e12) leaves its
/// block accurate when formed explicitly; beyond it the block is factored by QR.
const EXPLICIT_EP: f64 = 1e3;

/// Fraction of the longest step to the cone boundaries an iteration takes.
const STEP_FRACTION: f64 = 0.99;
/// A step shorter than this makes no progress: the iteration has stalled.
const STEP_MIN: f64 = 1e-10;
/// Corrections onto equilibrium and into the cones tried for a certified primal point.
const CERTIFY_ROUNDS: usize = 4;
/// Relative margin by which a certified point's normal forces sit inside their cones.
const CERTIFY_MARGIN: f64 = 4.0 * f64::EPSILON;
/// Equilibrium residual (relative to the wrench and the forces, internal units) a certified
/// point may have: far below any tolerance's effect on the value, far above roundoff.
const CERTIFY_RESIDUAL: f64 = 1e-12;
/// Holding forces this many times the wrench (internal units: the wrench has norm one) are
/// infeasible for all practical purposes: a solve that proves every holding force at least
/// this large reports `PracticallyInfeasible` rather than an optimum.
const PRACTICAL_LIMIT: f64 = 1e9;
/// The same for a solve that stops without forces in exact equilibrium: from about this
/// ratio on, the KKT factors of a grasp this close to its feasibility boundary no longer give
/// them (found in 10⁶-problem stress runs). No reference answer in the corpora comes within
/// 10⁴ of it (the largest is 87 times the wrench).
const STOPPED_PRACTICAL_LIMIT: f64 = 1e6;

/// The second-order cones of one kind of W contacts (one per lane): the iterates, their
/// scalings and the current directions.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneCone<const N: usize> {
    /// Primal slack s and dual z, both in int Q.
    pub s: V<N>,
    pub z: V<N>,
    /// Nesterov–Todd scaling of (s, z) and the scaled point λ = W z = W⁻¹ s.
    pub nt: LaneNt<N>,
    pub lambda: V<N>,
    /// λ's frame for step lengths.
    pub frame: LaneFrame<N>,
    /// Residual r_z = M x + hτ − s.
    pub rz: V<N>,
    /// The current step's ξ = λ \ d_s (W dz + W⁻¹ds = ξ).
    pub xi: V<N>,
    /// The current solve's cone right-hand side p (dz = W⁻²(p − M dx)).
    pub p: V<N>,
    /// dz of the constant solve (the coefficient of dτ) and of the current solve.
    pub dz1: V<N>,
    pub dz: V<N>,
    /// The predictor's scaled steps W⁻¹ds and W dz (for the corrector's second-order term).
    pub ds_aff: V<N>,
    pub dz_aff: V<N>,
    /// The step's ds.
    pub ds: V<N>,
    /// dz accumulated over iterative refinement.
    pub acc_dz: V<N>,
}

impl<const N: usize> Default for LaneCone<N> {
    fn default() -> Self {
        Self {
            s: unit(),
            z: unit(),
            nt: LaneNt::identity(),
            lambda: unit(),
            frame: LaneFrame::identity(),
            rz: zeros(),
            xi: zeros(),
            p: zeros(),
            dz1: zeros(),
            dz: zeros(),
            ds_aff: zeros(),
            dz_aff: zeros(),
            ds: zeros(),
            acc_dz: zeros(),
        }
    }
}

/// One linear row (a one-dimensional cone, W = √(s/z)) of W contacts. A lane without the
/// row keeps s = z = w = 1 and zero steps, and every term of the row is multiplied by
/// `onf`, so it takes no part in anything.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneRow {
    /// Lanes that have the row, and 1.0 there (0.0 elsewhere); whether any lane has it
    /// (else it is skipped altogether).
    pub on: Mask,
    pub onf: F,
    pub any: bool,
    /// The row's constant h (zero where off).
    pub h: F,
    pub s: F,
    pub z: F,
    pub w: F,
    pub lambda: F,
    pub rz: F,
    pub xi: F,
    pub p: F,
    pub dz1: F,
    pub dz: F,
    pub ds_aff: F,
    pub dz_aff: F,
    pub ds: F,
    pub acc_dz: F,
}

impl Default for LaneRow {
    fn default() -> Self {
        let one = F::splat(1.0);
        Self {
            on: Mask::default(),
            onf: F::zero(),
            any: false,
            h: F::zero(),
            s: one,
            z: one,
            w: one,
            lambda: one,
            rz: F::zero(),
            xi: F::zero(),
            p: F::zero(),
            dz1: F::zero(),
            dz: F::zero(),
            ds_aff: F::zero(),
            dz_aff: F::zero(),
            ds: F::zero(),
            acc_dz: F::zero(),
        }
    }
}

/// The linear rows of a contact: the max_normal objective row σ − f_z, then the normal-force
/// bounds max − f_z and f_z − min.
const LP_OBJ: usize = 0;
const LP_UPPER: usize = 1;
const LP_LOWER: usize = 2;
/// Coefficients of f_z and σ in each linear row's slack.
pub(super) const LP_MF: [f64; 3] = [-1.0, -1.0, 1.0];
pub(super) const LP_MS: [f64; 3] = [1.0, 0.0, 0.0];

/// The primal–dual state of W contacts (one per lane, in the order of the group, aligned
/// with the blocks' chunks): their part of x, their cones and their parts of the solves.
/// Lanes past the last contact (`act` off) stay at the initial point of a contact that
/// touches nothing; every sum over contacts leaves them out.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PdChunk<const D: usize> {
    /// Lanes holding a contact (the first `n`).
    pub act: Mask,
    pub n: usize,
    /// The friction cone's scale by cone coordinate: u_k = sc_k·f_{SOC_ORDER[k]}.
    pub sc: V<D>,
    /// The iterate's forces and local epigraph scalar (unscaled by τ).
    pub xf: V<D>,
    pub xu: F,
    pub fric: LaneCone<D>,
    pub obj: LaneCone<OBJ_N>,
    pub lp: [LaneRow; 3],
    /// Dual residual r_x: force part and local-scalar part.
    pub rx: V<D>,
    pub rxu: F,
    /// The current solve's first-row right-hand side: force part and local-σ part.
    pub q1: V<D>,
    pub q1u: F,
    /// The current solve's block steps.
    pub dx: V<D>,
    pub du: F,
    /// The block step accumulated over iterative refinement.
    pub acc_dx: V<D>,
    pub acc_du: F,
    /// The constant solve's block step.
    pub x1: V<D>,
    pub x1u: F,
}

impl<const D: usize> Default for PdChunk<D> {
    fn default() -> Self {
        Self {
            act: Mask::default(),
            n: 0,
            sc: [F::splat(1.0); D],
            xf: zeros(),
            xu: F::zero(),
            fric: LaneCone::default(),
            obj: LaneCone::default(),
            lp: [LaneRow::default(); 3],
            rx: zeros(),
            rxu: F::zero(),
            q1: zeros(),
            q1u: F::zero(),
            dx: zeros(),
            du: F::zero(),
            acc_dx: zeros(),
            acc_du: F::zero(),
            x1: zeros(),
            x1u: F::zero(),
        }
    }
}

/// One cone of one contact as the dense system of `dense_kkt.rs` reads it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConeView<const N: usize> {
    pub nt: Nt<N>,
    pub p: SVector<f64, N>,
    pub dz: SVector<f64, N>,
}

/// One linear row of one contact, for `dense_kkt.rs`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RowView {
    pub on: bool,
    pub w: f64,
    pub p: f64,
    pub dz: f64,
}

/// One contact's primal–dual solve as the dense system of `dense_kkt.rs` reads it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PdView<const D: usize> {
    pub q1: SVector<f64, D>,
    pub q1u: f64,
    pub dx: SVector<f64, D>,
    pub du: f64,
    pub fric: ConeView<D>,
    pub obj: ConeView<OBJ_N>,
    pub lp: [RowView; 3],
}

/// The embedding's global variables (x's shared σ, y, τ, κ) and their steps.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PdGlobal {
    pub y: Vector6<f64>,
    pub sigma: f64,
    pub tau: f64,
    pub kappa: f64,
    /// The constant solve's steps of y and σ.
    pub y1: Vector6<f64>,
    pub sigma1: f64,
    /// μ at the initial point.
    pub mu0: f64,
    /// The normalised dual vector of the best bound so far.
    pub best_dual: Vector6<f64>,
    /// Whether solves are refined (late iterations).
    pub refine: bool,
    /// The current step.
    pub dy: Vector6<f64>,
    pub dsigma: f64,
    pub dtau: f64,
    pub dkappa: f64,
}

impl PdGlobal {
    pub fn new() -> Self {
        Self {
            y: Vector6::zeros(),
            sigma: 0.0,
            tau: 1.0,
            kappa: 1.0,
            y1: Vector6::zeros(),
            sigma1: 0.0,
            mu0: 1.0,
            best_dual: Vector6::zeros(),
            refine: false,
            dy: Vector6::zeros(),
            dsigma: 0.0,
            dtau: 0.0,
            dkappa: 0.0,
        }
    }
}

/// Sums over contacts of the residual evaluation.
#[derive(Clone, Copy, Debug, Default)]
struct ResidualSums {
    /// Σ A_i x_i.
    af: Vector6<f64>,
    /// Σ (Mᵀz)_σ over contacts (shared σ).
    mtz_sigma: f64,
    /// Σ u_i (cᵀx for local epigraph scalars).
    cx_local: f64,
    /// hᵀz.
    hz: f64,
    /// sᵀz.
    sz: f64,
    /// ‖r_x‖², ‖r_z‖² over the blocks.
    rx2: f64,
    rz2: f64,
    /// Cone degree Σ (one per cone and linear row).
    degree: f64,
}

/// Sums over contacts of one refinement residual.
#[derive(Clone, Copy, Debug, Default)]
struct RefineSums {
    /// Σ (Mᵀdz)_σ (shared σ).
    mtdz_sigma: f64,
    /// Σ A_i dx_i.
    adx: Vector6<f64>,
    /// ‖q1‖² + ‖p‖² of the right-hand side being replaced.
    rhs2: f64,
}

/// Rounds of iterative refinement a solve may take.
const REFINE_ROUNDS: usize = 3;
/// Solves are refined once μ has fallen below this fraction of its initial value: from there
/// on the blocks' condition numbers (≈ μ₀/μ) make unrefined steps lose the accuracy the
/// last iterations need.
const REFINE_FROM_MU: f64 = 1e-6;
/// A primal point is built only when the method's own gap is within this many target gaps
/// (or an early-exit target could be met): before that it cannot certify the tolerance.
const CERTIFY_GAP: f64 = 4.0;
/// Refinement stops once the residual is this small relative to the right-hand side.
const REFINE_TOL: f64 = 1e-14;

/// Which right-hand side a solve uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Rhs {
    /// (−c, b, −h): the coefficient of dτ.
    Constant,
    /// (−ηr_x, ηr_y, −ηr_z + Wξ) with ξ given per cone in `p` already.
    Step { eta: f64 },
    /// Initial point, primal: (0, b, −h) with W = I.
    InitPrimal,
    /// Initial point, dual: (c, 0, 0) with W = I.
    InitDual,
}

/// The friction cone's coordinates of forces `f` with scales `sc` (`ContactModel::soc_coords`
/// lane by lane).
#[inline(always)]
fn soc_coords<const D: usize>(sc: &V<D>, f: &V<D>) -> V<D> {
    std::array::from_fn(|k| sc[k] * f[SOC_ORDER[k]])
}

/// Mᵀ(v_fric, v_obj, v_lp) for the contacts of one chunk: force part and σ part. Each
/// linear row's value is multiplied by its `onf`.
#[inline(always)]
fn pull_back<K: Conic, const D: usize>(
    ch: &PdChunk<D>,
    vf: &V<D>,
    vo: &V<OBJ_N>,
    vl: [F; 3],
) -> (V<D>, F) {
    let mut f = zeros::<D>();
    for k in 0..D {
        f[SOC_ORDER[k]] = ch.sc[k] * vf[k];
    }
    let mut s = F::zero();
    if K::OBJ_SOC {
        let (of, os) = K::obj_pull_back_lanes::<D>(vo);
        f = add(&f, &of, D);
        s = os;
    }
    for r in 0..3 {
        if !ch.lp[r].any {
            continue;
        }
        let v = vl[r] * ch.lp[r].onf;
        f[NORMAL] += LP_MF[r] * v;
        if LP_MS[r] != 0.0 {
            s += LP_MS[r] * v;
        }
    }
    (f, s)
}

/// The objective cone's constant part h_obj as lane vectors.
#[inline(always)]
fn obj_h_lanes<K: Conic, const D: usize>() -> V<OBJ_N> {
    let h = K::obj_h::<D>();
    std::array::from_fn(|k| F::splat(h[k]))
}

/// The contact's epigraph scalar σ_i: the shared one or its own.
#[inline(always)]
fn sigma_of<K: Conic>(shared: f64, local: F) -> F {
    if K::SHARED_EPIGRAPH {
        F::splat(shared)
    } else {
        local
    }
}

/// ξ and p = −ηr_z + Wξ of one kind of cone for a step (see [`Group::pd_set_step_p`]).
#[inline(always)]
fn set_soc_step_p<const N: usize>(c: &mut LaneCone<N>, n: usize, eta: f64, corrector: Option<f64>) {
    c.xi = match corrector {
        None => scale(&c.lambda, F::splat(-1.0), n),
        Some(sm) => {
            let mut d = sub(
                &scale(&jordan(&c.lambda, &c.lambda, n), F::splat(-1.0), n),
                &jordan(&c.ds_aff, &c.dz_aff, n),
                n,
            );
            d[0] += sm;
            jordan_solve(&c.lambda, &d, n)
        }
    };
    c.p = add(&scale(&c.rz, F::splat(-eta), n), &c.nt.apply(&c.xi, n), n);
}

/// One kind of cone's Nesterov–Todd scalings, scaled points λ and their step frames; the
/// lanes where s and z are inside.
#[inline(always)]
fn scale_cone<const N: usize>(c: &mut LaneCone<N>, n: usize) -> Mask {
    let (nt, ok) = LaneNt::new(&c.s, &c.z, n);
    c.nt = nt;
    c.lambda = nt.apply(&c.z, n);
    let (frame, inside) = LaneFrame::new(&c.lambda, n);
    c.frame = frame;
    ok.and(inside)
}

/// The scaled steps W⁻¹ds = ξ − W dz and W dz of one kind of cone, its ds, and the longest
/// step keeping both s and z inside; the predictor's scaled steps are kept for the
/// corrector.
#[inline(always)]
fn soc_step<const N: usize>(c: &mut LaneCone<N>, n: usize, affine: bool) -> F {
    let wdz = c.nt.apply(&c.dz, n);
    let ds_scaled = sub(&c.xi, &wdz, n);
    c.ds = c.nt.apply(&ds_scaled, n);
    let alpha = c
        .frame
        .max_step(&ds_scaled, n)
        .min(c.frame.max_step(&wdz, n));
    if affine {
        c.ds_aff = ds_scaled;
        c.dz_aff = wdz;
    }
    alpha
}

/// [`soc_step`] for a linear row; +∞ where the row is off.
#[inline(always)]
fn lp_step(r: &mut LaneRow, affine: bool) -> F {
    let wdz = r.w * r.dz;
    let ds_scaled = r.xi - wdz;
    r.ds = r.w * ds_scaled * r.onf;
    if affine {
        r.ds_aff = ds_scaled;
        r.dz_aff = wdz;
    }
    let alpha = max_step_lp(r.lambda, ds_scaled).min(max_step_lp(r.lambda, wdz));
    F::select(r.on, alpha, F::splat(f64::INFINITY))
}

/// Passes to `sink` the rows of B_i with B_iᵀB_i = (MᵀW⁻²M)_ii for the contacts of a chunk
/// (columns: forces from `col_f`, σ at `col_s`): the friction cone's, the objective cone's
/// (its map `m_obj`, `n_obj` coordinates), then the linear rows any lane has.
#[inline(always)]
fn block_rows<K: Conic, const D: usize>(
    ch: &PdChunk<D>,
    m_obj: &[[f64; QR_COLS]; OBJ_N],
    n_obj: usize,
    col_f: usize,
    col_s: usize,
    mut sink: impl FnMut([F; QR_COLS]),
) {
    ch.fric.nt.inverse_rows(
        D,
        |k| {
            let mut r = [F::zero(); QR_COLS];
            r[col_f + SOC_ORDER[k]] = ch.sc[k];
            r
        },
        &mut sink,
    );
    if K::OBJ_SOC {
        ch.obj
            .nt
            .inverse_rows(n_obj, |k| m_obj[k].map(F::splat), &mut sink);
    }
    for (r, row) in ch.lp.iter().enumerate() {
        if row.any {
            let k = row.onf / row.w;
            let mut v = [F::zero(); QR_COLS];
            v[col_f + NORMAL] = k * LP_MF[r];
            v[col_s] += k * LP_MS[r];
            sink(v);
        }
    }
}

/// (A x)_r summed over the active lanes of a chunk, for a contact-matrix chunk `a`.
#[inline(always)]
fn a_times<const D: usize>(a: &[[F; D]; 6], x: &V<D>, n: usize, out: &mut Vector6<f64>) {
    for r in 0..6 {
        let mut s = a[r][0] * x[0];
        for j in 1..D {
            s += a[r][j] * x[j];
        }
        out[r] += s.sum(n);
    }
}

/// Aᵀ y lane by lane.
#[inline(always)]
fn a_tr_times<const D: usize>(a: &[[F; D]; 6], y: &Vector6<f64>) -> V<D> {
    std::array::from_fn(|j| {
        let mut s = a[0][j] * y[0];
        for r in 1..6 {
            s += a[r][j] * y[r];
        }
        s
    })
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Copies the contacts' cone scales and linear rows into the chunks (they may have
    /// changed since the last solve).
    pub(super) fn pd_setup<K: Conic>(&mut self) {
        for (c, ch) in self.pd.iter_mut().enumerate() {
            for l in 0..W {
                let i = c * W + l;
                let Some(cone) = self.cones.get(i) else {
                    for row in ch.lp.iter_mut() {
                        row.on.set(l, false);
                    }
                    continue;
                };
                let scale = cone.soc_scale();
                for k in 0..D {
                    ch.sc[k].0[l] = scale[SOC_ORDER[k]];
                }
                let b = self.bounds[i];
                let mut on = [false; 3];
                on[LP_OBJ] = K::OBJ_LP;
                on[LP_UPPER] = b.max.is_finite();
                on[LP_LOWER] = b.min.is_finite();
                let mut h = [0.0; 3];
                h[LP_UPPER] = b.max;
                h[LP_LOWER] = -b.min;
                for r in 0..3 {
                    ch.lp[r].on.set(l, on[r]);
                    ch.lp[r].h.0[l] = if on[r] { h[r] } else { 0.0 };
                }
            }
            for row in ch.lp.iter_mut() {
                row.onf = row.on.ones();
                row.any = row.on.any(W);
            }
        }
    }

    /// Residuals r_x (blocks), r_z (cones) and the sums the global residuals need.
    fn pd_residuals<K: Conic>(&mut self, g: &PdGlobal, acc: &mut ResidualSums) {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let (pds, blocks) = (&mut self.pd, &self.blocks.chunks);
        isa.run_fn(
            #[inline(always)]
            || {
                let tau = g.tau;
                for (ch, bc) in pds.iter_mut().zip(blocks) {
                    let n = ch.n;
                    let sig = sigma_of::<K>(g.sigma, ch.xu);
                    let zl = [ch.lp[0].z, ch.lp[1].z, ch.lp[2].z];
                    let (mtz_f, mtz_s) = pull_back::<K, D>(ch, &ch.fric.z, &ch.obj.z, zl);
                    ch.fric.rz = sub(&soc_coords(&ch.sc, &ch.xf), &ch.fric.s, D);
                    let mut rz2 = dot(&ch.fric.rz, &ch.fric.rz, D);
                    let mut sz = dot(&ch.fric.s, &ch.fric.z, D);
                    let mut hz = F::zero();
                    let mut degree = n as f64;
                    if K::OBJ_SOC {
                        let h = obj_h_lanes::<K, D>();
                        ch.obj.rz = sub(
                            &add(
                                &K::obj_map_lanes(&ch.xf, sig),
                                &scale(&h, F::splat(tau), no),
                                no,
                            ),
                            &ch.obj.s,
                            no,
                        );
                        rz2 += dot(&ch.obj.rz, &ch.obj.rz, no);
                        sz += dot(&ch.obj.s, &ch.obj.z, no);
                        hz += dot(&h, &ch.obj.z, no);
                        degree += n as f64;
                    }
                    let fz = ch.xf[NORMAL];
                    for (r, row) in ch.lp.iter_mut().enumerate().filter(|(_, r)| r.any) {
                        let mx = LP_MF[r] * fz + LP_MS[r] * sig;
                        row.rz = (mx + row.h * tau - row.s) * row.onf;
                        rz2 += row.rz * row.rz;
                        sz += row.s * row.z * row.onf;
                        hz += row.h * row.z;
                        degree += row.onf.sum(n);
                    }
                    ch.rx = sub(&a_tr_times(&bc.a, &g.y), &mtz_f, D);
                    let mut rx2 = dot(&ch.rx, &ch.rx, D);
                    if K::SHARED_EPIGRAPH {
                        acc.mtz_sigma += mtz_s.sum(n);
                    } else {
                        ch.rxu = tau - mtz_s;
                        rx2 += ch.rxu * ch.rxu;
                        acc.cx_local += ch.xu.sum(n);
                    }
                    acc.rz2 += rz2.sum(n);
                    acc.sz += sz.sum(n);
                    acc.hz += hz.sum(n);
                    acc.rx2 += rx2.sum(n);
                    acc.degree += degree;
                    a_times(&bc.a, &ch.xf, n, &mut acc.af);
                }
            },
        )
    }

    /// Nesterov–Todd scalings and scaled points of every cone; false if an iterate left
    /// its cone.
    pub(super) fn pd_scale<K: Conic>(&mut self) -> bool {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let pds = &mut self.pd;
        isa.run_fn(
            #[inline(always)]
            || {
                for ch in pds.iter_mut() {
                    let mut ok = scale_cone(&mut ch.fric, D);
                    if K::OBJ_SOC {
                        ok = ok.and(scale_cone(&mut ch.obj, no));
                    }
                    for row in ch.lp.iter_mut().filter(|r| r.any) {
                        let inside = row.s.gt(F::zero()).and(row.z.gt(F::zero()));
                        ok = ok.and(inside.or(row.on.not()));
                        row.w = (row.s / row.z).sqrt();
                        row.lambda = (row.s * row.z).sqrt();
                    }
                    if !ok.all(ch.n) {
                        return false;
                    }
                }
                true
            },
        )
    }

    /// Sets every scaling to the identity (for the initial point's least-squares solves).
    fn pd_identity_scaling(&mut self) {
        for ch in self.pd.iter_mut() {
            ch.fric.nt = LaneNt::identity();
            ch.obj.nt = LaneNt::identity();
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                row.w = F::splat(1.0);
            }
        }
    }

    /// Factors every block (MᵀW⁻²M)_ii from its cones' scaled rows (`LaneNt::inverse_rows`),
    /// never forming the block itself: the rows' R gives the block's Cholesky factor, its
    /// coupling with σ and its Schur complement directly. R comes from the rows' Gram
    /// matrix while the cones are well scaled, and from a QR factorisation of the rows
    /// (lane by lane) where they are not. False if a block is singular.
    fn pd_factor<K: Conic>(&mut self, sums: &mut ReducedSums) -> bool {
        // Columns: a shared σ goes last (R's last row is then the Schur complement's square
        // root); a local σ goes first (R's trailing block is then the block with σ
        // eliminated).
        let (col_f, col_s) = if K::SHARED_EPIGRAPH { (0, D) } else { (1, 0) };
        let n_obj = K::obj_dim(D);
        // The objective cone's map, column by column.
        let mut m_obj = [[0.0; QR_COLS]; OBJ_N];
        if K::OBJ_SOC {
            for j in 0..=D {
                let (f, sig) = if j < D {
                    let mut e = SVector::<f64, D>::zeros();
                    e[j] = 1.0;
                    (e, 0.0)
                } else {
                    (SVector::zeros(), 1.0)
                };
                let col = K::obj_map(&f, sig);
                let c = if j < D { col_f + j } else { col_s };
                for (k, row) in m_obj.iter_mut().enumerate() {
                    row[c] = col[k];
                }
            }
        }
        let isa = self.isa;
        let (pds, blocks) = (&self.pd, &mut self.blocks.chunks);
        let ok = isa.run_fn(
            #[inline(always)]
            || {
                for (ch, bc) in pds.iter().zip(blocks.iter_mut()) {
                    let n = ch.n;
                    let mut gram = LaneGram::<QR_COLS>::new(D + 1);
                    block_rows::<K, D>(
                        ch,
                        &m_obj,
                        n_obj,
                        col_f,
                        col_s,
                        #[inline(always)]
                        |r| gram.add(&r),
                    );
                    // While every cone is well scaled, the rows' Gram matrix and its Cholesky
                    // factor (the same R, at a fraction of the cost) are accurate; the QR is
                    // for cones whose scaling has run away (late iterations, contacts pinned
                    // to a boundary).
                    let mut well = ch.fric.nt.ep.le(F::splat(EXPLICIT_EP));
                    if K::OBJ_SOC {
                        well = well.and(ch.obj.nt.ep.le(F::splat(EXPLICIT_EP)));
                    }
                    let (mut rr, good) = gram.cholesky_r();
                    let redo = well.and(good).not().and(ch.act);
                    if redo.any(n) {
                        for l in 0..n {
                            if !redo.lane(l) {
                                continue;
                            }
                            let mut rows = RowStack::<QR_COLS>::new();
                            block_rows::<K, D>(ch, &m_obj, n_obj, col_f, col_s, |r| {
                                push_lane(&mut rows, &r, l)
                            });
                            let Some(r) = rows.qr_r(D + 1) else {
                                return false;
                            };
                            for (dst, src) in rr.iter_mut().zip(r) {
                                for (d, s) in dst.iter_mut().zip(src) {
                                    d.0[l] = s;
                                }
                            }
                        }
                    }
                    let mut bad = Mask::default();
                    for k in 0..D {
                        let d = rr[col_f + k][col_f + k];
                        bad = bad.or(d.is_finite().and(d.gt(F::zero()).or(d.lt(F::zero()))).not());
                    }
                    if bad.and(ch.act).any(n) {
                        return false;
                    }
                    for a in 0..D {
                        for b in 0..D {
                            bc.l[a][b] = if b <= a {
                                rr[col_f + b][col_f + a]
                            } else {
                                F::zero()
                            };
                        }
                    }
                    if K::SHARED_EPIGRAPH {
                        for a in 0..D {
                            bc.z[a] = rr[a][D];
                        }
                        bc.hss = rr[D][D] * rr[D][D];
                        bc.schur_given = Mask::all_set();
                    } else {
                        let r00 = rr[0][0];
                        for a in 0..D {
                            bc.hfu[a] = r00 * rr[0][1 + a];
                        }
                        bc.huu = r00 * r00;
                    }
                }
                true
            },
        );
        if !ok {
            return false;
        }
        self.blocks
            .finish_factors(isa, K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH, sums);
        true
    }

    /// Sets every block's first-row right-hand side q1 for `rhs` (the global parts are the
    /// caller's): −c, −ηr_x, 0 or +c; the force part of c is zero, its σ part one.
    pub(super) fn pd_set_q1<K: Conic>(&mut self, rhs: Rhs) {
        for ch in self.pd.iter_mut() {
            let (q1, q1u) = match rhs {
                Rhs::Constant => (zeros(), F::splat(-1.0)),
                Rhs::Step { eta } => (scale(&ch.rx, F::splat(-eta), D), ch.rxu * -eta),
                Rhs::InitPrimal => (zeros(), F::zero()),
                Rhs::InitDual => (zeros(), F::splat(1.0)),
            };
            ch.q1 = q1;
            ch.q1u = if K::SHARED_EPIGRAPH { F::zero() } else { q1u };
        }
    }

    /// Forward solves of every block's right-hand side q1 + MᵀW⁻²p; returns the σ part of
    /// MᵀW⁻²p summed over contacts (for a shared σ).
    fn pd_forward<K: Conic>(&mut self, sums: &mut RhsSums) -> f64 {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let (pds, blocks) = (&self.pd, &mut self.blocks.chunks);
        let shared = isa.run_fn(
            #[inline(always)]
            || {
                let mut shared = 0.0;
                for (ch, bc) in pds.iter().zip(blocks.iter_mut()) {
                    // W⁻² p per cone, pulled back by Mᵀ.
                    let wf = ch.fric.nt.apply_inv2(&ch.fric.p, D);
                    let wo = if K::OBJ_SOC {
                        ch.obj.nt.apply_inv2(&ch.obj.p, no)
                    } else {
                        zeros()
                    };
                    let wl = ch.lp.map(|r| r.p / (r.w * r.w));
                    let (bf, bs) = pull_back::<K, D>(ch, &wf, &wo, wl);
                    bc.rho = add(&bf, &ch.q1, D);
                    if K::SHARED_EPIGRAPH {
                        shared += bs.sum(ch.n);
                    }
                    bc.bu = bs + ch.q1u;
                }
                shared
            },
        );
        self.blocks
            .forward(isa, K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH, sums);
        shared
    }

    /// One round of iterative refinement: adds the current solve's steps (dx, dz and the
    /// global dσ, dy) to the accumulated ones (`first`: starts them), and replaces the
    /// right-hand sides q1, p by the residual of the full system
    /// `Aᵀdy − Mᵀdz = q1, A dx = q2, M dx + W² dz = p` at the current steps. Returns the
    /// squared residual norm of the blocks and cones, and adds to `acc` the σ part of Mᵀdz
    /// (shared σ) and Σ A_i dx_i.
    fn pd_refine<K: Conic>(
        &mut self,
        dsigma: f64,
        dy: &Vector6<f64>,
        first: bool,
        acc: &mut RefineSums,
    ) -> f64 {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let (pds, blocks) = (&mut self.pd, &self.blocks.chunks);
        isa.run_fn(
            #[inline(always)]
            || {
                let mut e2 = 0.0;
                for (ch, bc) in pds.iter_mut().zip(blocks) {
                    let n = ch.n;
                    let (dx, du) = (ch.dx, ch.du);
                    let zl = [ch.lp[0].dz, ch.lp[1].dz, ch.lp[2].dz];
                    let (mtdz_f, mtdz_s) = pull_back::<K, D>(ch, &ch.fric.dz, &ch.obj.dz, zl);
                    a_times(&bc.a, &dx, n, &mut acc.adx);
                    let dsig = sigma_of::<K>(dsigma, du);
                    if first {
                        let mut r2 = dot(&ch.q1, &ch.q1, D)
                            + ch.q1u * ch.q1u
                            + dot(&ch.fric.p, &ch.fric.p, D)
                            + dot(&ch.obj.p, &ch.obj.p, no);
                        for row in ch.lp.iter().filter(|r| r.any) {
                            r2 += row.p * row.p * row.onf;
                        }
                        acc.rhs2 += r2.sum(n);
                    }
                    let e1 = sub(&ch.q1, &sub(&a_tr_times(&bc.a, dy), &mtdz_f, D), D);
                    let mut e = dot(&e1, &e1, D);
                    ch.q1 = e1;
                    if K::SHARED_EPIGRAPH {
                        acc.mtdz_sigma += mtdz_s.sum(n);
                    } else {
                        ch.q1u += mtdz_s;
                        e += ch.q1u * ch.q1u;
                    }
                    let ef = sub(
                        &ch.fric.p,
                        &add(
                            &soc_coords(&ch.sc, &dx),
                            &ch.fric.nt.apply2(&ch.fric.dz, D),
                            D,
                        ),
                        D,
                    );
                    e += dot(&ef, &ef, D);
                    ch.fric.p = ef;
                    if K::OBJ_SOC {
                        let eo = sub(
                            &ch.obj.p,
                            &add(
                                &K::obj_map_lanes(&dx, dsig),
                                &ch.obj.nt.apply2(&ch.obj.dz, no),
                                no,
                            ),
                            no,
                        );
                        e += dot(&eo, &eo, no);
                        ch.obj.p = eo;
                    }
                    for (r, row) in ch.lp.iter_mut().enumerate().filter(|(_, r)| r.any) {
                        let mdx = LP_MF[r] * dx[NORMAL] + LP_MS[r] * dsig;
                        let er = (row.p - (mdx + row.w * row.w * row.dz)) * row.onf;
                        e += er * er;
                        row.p = er;
                    }
                    e2 += e.sum(n);
                    if first {
                        ch.acc_dx = dx;
                        ch.acc_du = du;
                        ch.fric.acc_dz = ch.fric.dz;
                        ch.obj.acc_dz = ch.obj.dz;
                        for row in ch.lp.iter_mut().filter(|r| r.any) {
                            row.acc_dz = row.dz;
                        }
                    } else {
                        ch.acc_dx = add(&ch.acc_dx, &dx, D);
                        ch.acc_du += du;
                        ch.fric.acc_dz = add(&ch.fric.acc_dz, &ch.fric.dz, D);
                        ch.obj.acc_dz = add(&ch.obj.acc_dz, &ch.obj.dz, no);
                        for row in ch.lp.iter_mut().filter(|r| r.any) {
                            row.acc_dz += row.dz;
                        }
                    }
                }
                e2
            },
        )
    }

    /// The accumulated steps become the solve's result.
    fn pd_take_refined(&mut self) {
        for ch in self.pd.iter_mut() {
            ch.dx = ch.acc_dx;
            ch.du = ch.acc_du;
            ch.fric.dz = ch.fric.acc_dz;
            ch.obj.dz = ch.obj.acc_dz;
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                row.dz = row.acc_dz;
            }
        }
    }

    /// Back-substitutes the block steps and every cone's dz = W⁻²(p − M dx).
    fn pd_back<K: Conic>(&mut self, dsigma: f64, dy: &Vector6<f64>) {
        let no = K::obj_dim(D);
        let isa = self.isa;
        self.blocks
            .back(isa, dsigma, dy, K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH);
        let (pds, blocks) = (&mut self.pd, &self.blocks.chunks);
        isa.run_fn(
            #[inline(always)]
            || {
                for (ch, bc) in pds.iter_mut().zip(blocks) {
                    ch.dx = bc.dx;
                    ch.du = bc.du;
                    let dsig = sigma_of::<K>(dsigma, ch.du);
                    ch.fric.dz = ch
                        .fric
                        .nt
                        .apply_inv2(&sub(&ch.fric.p, &soc_coords(&ch.sc, &ch.dx), D), D);
                    if K::OBJ_SOC {
                        ch.obj.dz = ch
                            .obj
                            .nt
                            .apply_inv2(&sub(&ch.obj.p, &K::obj_map_lanes(&ch.dx, dsig), no), no);
                    }
                    let fz = ch.dx[NORMAL];
                    for (r, row) in ch.lp.iter_mut().enumerate().filter(|(_, r)| r.any) {
                        let mdx = LP_MF[r] * fz + LP_MS[r] * dsig;
                        row.dz = (row.p - mdx) / (row.w * row.w) * row.onf;
                    }
                }
            },
        )
    }

    /// Sets every cone's p for a constant right-hand side (−h, or 0 for the dual initial
    /// point).
    fn pd_set_constant_p<K: Conic>(&mut self, rhs: Rhs) {
        for ch in self.pd.iter_mut() {
            match rhs {
                Rhs::Constant | Rhs::InitPrimal => {
                    ch.fric.p = zeros();
                    ch.obj.p = scale(&obj_h_lanes::<K, D>(), F::splat(-1.0), OBJ_N);
                    for row in ch.lp.iter_mut().filter(|r| r.any) {
                        row.p = -row.h;
                    }
                }
                Rhs::InitDual => {
                    ch.fric.p = zeros();
                    ch.obj.p = zeros();
                    for row in ch.lp.iter_mut().filter(|r| r.any) {
                        row.p = F::zero();
                    }
                }
                Rhs::Step { .. } => unreachable!("step right-hand sides come from ξ"),
            }
        }
    }

    /// Sets every cone's ξ and p = −ηr_z + Wξ for a step: the predictor (`corrector` None:
    /// ξ = −λ) or the corrector (ξ = λ \ (−λ∘λ − ds_aff∘dz_aff + σμe)).
    pub(super) fn pd_set_step_p<K: Conic>(&mut self, eta: f64, corrector: Option<f64>) {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let pds = &mut self.pd;
        isa.run_fn(
            #[inline(always)]
            || {
                for ch in pds.iter_mut() {
                    set_soc_step_p(&mut ch.fric, D, eta, corrector);
                    if K::OBJ_SOC {
                        set_soc_step_p(&mut ch.obj, no, eta, corrector);
                    }
                    for row in ch.lp.iter_mut().filter(|r| r.any) {
                        row.xi = match corrector {
                            None => -row.lambda,
                            Some(sm) => {
                                (-row.lambda * row.lambda - row.ds_aff * row.dz_aff + sm)
                                    / row.lambda
                            }
                        };
                        row.p = (-eta * row.rz + row.w * row.xi) * row.onf;
                    }
                }
            },
        )
    }

    /// Initial point: s = −dz of the primal least-squares solve (s = h + Mx), or z = −dz of
    /// the dual one (z = Mμ); `primal` says which. Also takes x from the primal solve. Lanes
    /// without a contact, and rows a contact does not have, stay at e.
    fn pd_take_initial(&mut self, primal: bool) {
        let one = F::splat(1.0);
        for ch in self.pd.iter_mut() {
            let act = ch.act;
            let pick = |v: F, e: F| F::select(act, v, e);
            let e_or = |dz: &[F]| -> [F; OBJ_N] {
                std::array::from_fn(|k| {
                    let e = if k == 0 { one } else { F::zero() };
                    dz.get(k).map_or(e, |&d| pick(-d, e))
                })
            };
            let fric: [F; OBJ_N] = e_or(&ch.fric.dz);
            let obj = e_or(&ch.obj.dz);
            let fric: V<D> = std::array::from_fn(|k| fric[k]);
            if primal {
                ch.xf = std::array::from_fn(|k| pick(ch.dx[k], F::zero()));
                ch.xu = pick(ch.du, F::zero());
                ch.fric.s = fric;
                ch.obj.s = obj;
            } else {
                ch.fric.z = fric;
                ch.obj.z = obj;
            }
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                let v = F::select(row.on.and(act), -row.dz, one);
                if primal {
                    row.s = v;
                } else {
                    row.z = v;
                }
            }
        }
    }

    /// The largest −(smallest eigenvalue) of the initial s (`primal`) or z over all cones.
    fn pd_initial_violation<K: Conic>(&self, primal: bool) -> f64 {
        let no = K::obj_dim(D);
        let mut v = f64::NEG_INFINITY;
        for ch in &self.pd {
            let n = ch.n;
            let u = if primal { ch.fric.s } else { ch.fric.z };
            let mut worst = -min_eig(&u, D);
            if K::OBJ_SOC {
                let u = if primal { ch.obj.s } else { ch.obj.z };
                worst = worst.max(-min_eig(&u, no));
            }
            for row in ch.lp.iter().filter(|r| r.any) {
                let x = if primal { row.s } else { row.z };
                worst = worst.max(F::select(row.on, -x, F::splat(f64::NEG_INFINITY)));
            }
            v = v.max(worst.max_of(n));
        }
        v
    }

    /// Adds `shift`·e to every cone's s (`primal`) or z.
    fn pd_shift<K: Conic>(&mut self, primal: bool, shift: f64) {
        for ch in self.pd.iter_mut() {
            let (f, o) = if primal {
                (&mut ch.fric.s, &mut ch.obj.s)
            } else {
                (&mut ch.fric.z, &mut ch.obj.z)
            };
            f[0] += shift;
            if K::OBJ_SOC {
                o[0] += shift;
            }
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                let add = row.onf * shift;
                if primal {
                    row.s += add;
                } else {
                    row.z += add;
                }
            }
        }
    }

    /// c, h and the cone parts of one solve's result: (cᵀdx local part, hᵀdz).
    fn pd_dot_ch<K: Conic>(&self) -> (f64, f64) {
        let no = K::obj_dim(D);
        let mut cx = 0.0;
        let mut hz = 0.0;
        let h = obj_h_lanes::<K, D>();
        for ch in &self.pd {
            let n = ch.n;
            if !K::SHARED_EPIGRAPH {
                cx += ch.du.sum(n);
            }
            let mut t = F::zero();
            if K::OBJ_SOC {
                t = dot(&h, &ch.obj.dz, no);
            }
            for row in ch.lp.iter().filter(|r| r.any) {
                t += row.h * row.dz;
            }
            hz += t.sum(n);
        }
        (cx, hz)
    }

    /// Σ ‖W dz‖² over the cones of the current solve.
    fn pd_wdz2<K: Conic>(&self) -> f64 {
        let no = K::obj_dim(D);
        let isa = self.isa;
        isa.run_fn(
            #[inline(always)]
            || {
                let mut q = 0.0;
                for ch in &self.pd {
                    let w = ch.fric.nt.apply(&ch.fric.dz, D);
                    let mut t = dot(&w, &w, D);
                    if K::OBJ_SOC {
                        let w = ch.obj.nt.apply(&ch.obj.dz, no);
                        t += dot(&w, &w, no);
                    }
                    for row in ch.lp.iter().filter(|r| r.any) {
                        let w = row.w * row.dz;
                        t += w * w;
                    }
                    q += t.sum(ch.n);
                }
                q
            },
        )
    }

    /// Saves the current solve as the constant solve (block steps and dz).
    fn pd_save_constant(&mut self) {
        for ch in self.pd.iter_mut() {
            ch.x1 = ch.dx;
            ch.x1u = ch.du;
            ch.fric.dz1 = ch.fric.dz;
            ch.obj.dz1 = ch.obj.dz;
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                row.dz1 = row.dz;
            }
        }
    }

    /// Adds dτ times the constant solve to the current one: the full step's dx and dz.
    fn pd_combine(&mut self, dtau: f64) {
        let no = OBJ_N;
        let k = F::splat(dtau);
        for ch in self.pd.iter_mut() {
            axpy(&mut ch.dx, &ch.x1, k, D);
            ch.du += ch.x1u * k;
            axpy(&mut ch.fric.dz, &ch.fric.dz1, k, D);
            axpy(&mut ch.obj.dz, &ch.obj.dz1, k, no);
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                row.dz += row.dz1 * k;
            }
        }
    }

    /// With the full step's dz known: every cone's scaled steps, its ds, and the longest step
    /// keeping every cone inside (`affine`: keep the scaled steps for the corrector).
    fn pd_step_length<K: Conic>(&mut self, affine: bool) -> f64 {
        let no = K::obj_dim(D);
        let isa = self.isa;
        let pds = &mut self.pd;
        isa.run_fn(
            #[inline(always)]
            || {
                let mut alpha = f64::INFINITY;
                for ch in pds.iter_mut() {
                    let mut a = soc_step(&mut ch.fric, D, affine);
                    if K::OBJ_SOC {
                        a = a.min(soc_step(&mut ch.obj, no, affine));
                    }
                    for row in ch.lp.iter_mut().filter(|r| r.any) {
                        a = a.min(lp_step(row, affine));
                    }
                    alpha = alpha.min(a.min_of(ch.n));
                }
                alpha
            },
        )
    }

    /// Moves every cone and block by α along the step (lanes without a contact stay).
    fn pd_update(&mut self, alpha: f64) {
        let no = OBJ_N;
        for ch in self.pd.iter_mut() {
            let a = F::select(ch.act, F::splat(alpha), F::zero());
            axpy(&mut ch.xf, &ch.dx, a, D);
            ch.xu += ch.du * a;
            axpy(&mut ch.fric.s, &ch.fric.ds, a, D);
            axpy(&mut ch.fric.z, &ch.fric.dz, a, D);
            axpy(&mut ch.obj.s, &ch.obj.ds, a, no);
            axpy(&mut ch.obj.z, &ch.obj.dz, a, no);
            for row in ch.lp.iter_mut().filter(|r| r.any) {
                row.s += row.ds * a;
                row.z += row.dz * a;
            }
        }
    }

    /// Contact `i`'s primal–dual solve, as the dense system of `dense_kkt.rs` reads it.
    pub(super) fn pd_view(&self, i: usize) -> PdView<D> {
        let (ch, l) = (&self.pd[i / W], i % W);
        let cone = |c: &LaneCone<D>| ConeView {
            nt: c.nt.lane(l),
            p: lane(&c.p, l),
            dz: lane(&c.dz, l),
        };
        let obj = &ch.obj;
        PdView {
            q1: lane(&ch.q1, l),
            q1u: ch.q1u.0[l],
            dx: lane(&ch.dx, l),
            du: ch.du.0[l],
            fric: cone(&ch.fric),
            obj: ConeView {
                nt: obj.nt.lane(l),
                p: lane(&obj.p, l),
                dz: lane(&obj.dz, l),
            },
            lp: ch.lp.map(|r| RowView {
                on: r.on.lane(l),
                w: r.w.0[l],
                p: r.p.0[l],
                dz: r.dz.0[l],
            }),
        }
    }

    /// Contact `i`'s duals (α, β) of the bound rows f_z ≤ max and f_z ≥ min (zero where
    /// unbounded).
    #[inline(always)]
    pub(super) fn pd_bound_duals(&self, i: usize) -> (f64, f64) {
        let (ch, l) = (&self.pd[i / W], i % W);
        let z = |r: &LaneRow| if r.on.lane(l) { r.z.0[l] } else { 0.0 };
        (z(&ch.lp[LP_UPPER]), z(&ch.lp[LP_LOWER]))
    }
}

/// The global residuals of the embedding at the current iterate.
#[derive(Clone, Copy, Debug)]
pub(super) struct Residuals {
    /// r_y = −A x + bτ.
    pub ry: Vector6<f64>,
    /// σ part of r_x (shared σ).
    pub rx_sigma: f64,
    /// r_τ.
    rtau: f64,
    /// μ = (sᵀz + τκ)/(ν + 1).
    mu: f64,
    /// The primal objective cᵀx/τ.
    pobj: f64,
    /// The iterate's complementarity (sᵀz + τκ)/τ² in objective units: about the gap a
    /// primal point and dual bound taken from it can have.
    gap: f64,
}

impl Solver {
    /// The primal–dual method from cold. Status and, when certified, the answer in the
    /// solution and the groups' forces.
    pub(crate) fn primal_dual<K: Mode>(&mut self) -> Status {
        // Nothing of an earlier solve may leak into this one.
        self.pd = PdGlobal::new();
        self.pd_last = None;
        self.point.pd_setup::<K>();
        self.soft.pd_setup::<K>();
        if !self.pd_initial::<K>() {
            return Status::NumericalTrouble;
        }
        let mut first = true;
        loop {
            let res = self.pd_residuals::<K>();
            if first {
                self.pd.mu0 = res.mu.max(f64::MIN_POSITIVE);
                first = false;
            }
            self.pd.refine = res.mu < REFINE_FROM_MU * self.pd.mu0;
            trace!(
                "it {} tau {:.3e} kappa {:.3e} mu {:.3e} |ry| {:.3e} rtau {:.3e} best {:.9e}",
                self.solution.steps.primal_dual,
                self.pd.tau,
                self.pd.kappa,
                res.mu,
                res.ry.norm(),
                res.rtau,
                self.best_bound
            );
            if let Some(status) = self.pd_certify::<K>(&res) {
                return status;
            }
            if self.steps_used() >= self.settings.max_newton_steps {
                return self.pd_stopped::<K>(Status::IterationLimit);
            }
            if !(self.point.pd_scale::<K>() && self.soft.pd_scale::<K>()) {
                trace!("   scaling failed");
                return self.pd_stopped::<K>(Status::NumericalTrouble);
            }
            let Some(reduced) = self.pd_factor::<K>() else {
                trace!("   factor failed");
                return self.pd_stopped::<K>(Status::NumericalTrouble);
            };
            self.solution.steps.primal_dual += 1;
            let Some(alpha) = self.pd_iteration::<K>(&reduced, &res) else {
                trace!("   iteration failed");
                return self.pd_stopped::<K>(Status::NumericalTrouble);
            };
            if alpha < STEP_MIN {
                trace!("   step {alpha:e} too short");
                return self.pd_stopped::<K>(Status::NumericalTrouble);
            }
        }
    }

    /// One predictor–corrector iteration from the factorised KKT matrix; the step taken.
    fn pd_iteration<K: Mode>(&mut self, reduced: &ReducedFactor, res: &Residuals) -> Option<f64> {
        let (tau, kappa) = (self.pd.tau, self.pd.kappa);
        // The constant solve: the coefficient of dτ, and the denominator of dτ.
        self.point.pd_set_constant_p::<K>(Rhs::Constant);
        self.soft.pd_set_constant_p::<K>(Rhs::Constant);
        let (s1, y1) = self.pd_solve::<K>(Rhs::Constant, reduced, res)?;
        self.point.pd_save_constant();
        self.soft.pd_save_constant();
        self.pd.sigma1 = s1;
        self.pd.y1 = y1;
        // dτ's denominator κ/τ − cᵀx₁ − bᵀy₁ − hᵀz₁ equals κ/τ + ‖W z₁‖² for an exact solve;
        // the second form cannot cancel (the first loses everything when x/τ is huge, near
        // the feasibility boundary).
        let den = kappa / tau + self.point.pd_wdz2::<K>() + self.soft.pd_wdz2::<K>();
        if !(den > 0.0 && den.is_finite()) {
            return None;
        }
        // Predictor: σ = 0.
        self.point.pd_set_step_p::<K>(1.0, None);
        self.soft.pd_set_step_p::<K>(1.0, None);
        let (dtau_a, dkappa_a, alpha_a) =
            self.pd_direction::<K>(reduced, res, 1.0, -tau * kappa, den, true)?;
        let sigma = (1.0 - alpha_a.min(1.0)).powi(3).clamp(0.0, 1.0);
        trace!("   affine step {alpha_a:.3e} sigma {sigma:.3e} dtau_a {dtau_a:.3e}");
        let sm = sigma * res.mu;
        // Corrector: centring σμ and the second-order term.
        self.point.pd_set_step_p::<K>(1.0 - sigma, Some(sm));
        self.soft.pd_set_step_p::<K>(1.0 - sigma, Some(sm));
        let dk = -tau * kappa - dtau_a * dkappa_a + sm;
        let (_, _, alpha_max) =
            self.pd_direction::<K>(reduced, res, 1.0 - sigma, dk, den, false)?;
        let alpha = (STEP_FRACTION * alpha_max).min(1.0);
        trace!("   step {alpha:.3e}");
        self.point.pd_update(alpha);
        self.soft.pd_update(alpha);
        let g = &mut self.pd;
        g.y += g.dy * alpha;
        g.sigma += g.dsigma * alpha;
        g.tau += g.dtau * alpha;
        g.kappa += g.dkappa * alpha;
        Some(alpha)
    }

    /// Solves for one step direction whose cone right-hand sides are set, with
    /// complementarity term `dk` for τκ: dτ, dκ and the longest step to the boundary.
    fn pd_direction<K: Mode>(
        &mut self,
        reduced: &ReducedFactor,
        res: &Residuals,
        eta: f64,
        dk: f64,
        den: f64,
        affine: bool,
    ) -> Option<(f64, f64, f64)> {
        let (tau, kappa) = (self.pd.tau, self.pd.kappa);
        let (s2, y2) = self.pd_solve::<K>(Rhs::Step { eta }, reduced, res)?;
        let (cx2, bz2) = self.pd_dots::<K>(s2, &y2);
        let dtau = (-eta * res.rtau + cx2 + bz2 + dk / tau) / den;
        let dkappa = (dk - kappa * dtau) / tau;
        if !(dtau.is_finite() && dkappa.is_finite()) {
            return None;
        }
        self.point.pd_combine(dtau);
        self.soft.pd_combine(dtau);
        let g = &mut self.pd;
        g.dsigma = s2 + dtau * g.sigma1;
        g.dy = y2 + g.y1 * dtau;
        g.dtau = dtau;
        g.dkappa = dkappa;
        let alpha = self
            .point
            .pd_step_length::<K>(affine)
            .min(self.soft.pd_step_length::<K>(affine))
            .min(soc::max_step_lp(tau, dtau))
            .min(soc::max_step_lp(kappa, dkappa));
        (!alpha.is_nan()).then_some((dtau, dkappa, alpha))
    }

    /// cᵀdx + bᵀdy + hᵀdz of the current solve (dσ, dy given).
    fn pd_dots<K: Mode>(&self, dsigma: f64, dy: &Vector6<f64>) -> (f64, f64) {
        let (cp, hp) = self.point.pd_dot_ch::<K>();
        let (cs, hs) = self.soft.pd_dot_ch::<K>();
        let cx = if K::SHARED_EPIGRAPH { dsigma } else { cp + cs };
        // b = −w.
        (cx, -self.w.dot(dy) + hp + hs)
    }

    /// One solve with the factorised KKT matrix, refined iteratively against the full
    /// system: dσ, dy (block steps and dz in the groups). The cones' p must be set.
    fn pd_solve<K: Mode>(
        &mut self,
        rhs: Rhs,
        reduced: &ReducedFactor,
        res: &Residuals,
    ) -> Option<(f64, Vector6<f64>)> {
        self.point.pd_set_q1::<K>(rhs);
        self.soft.pd_set_q1::<K>(rhs);
        let (mut q1s, mut q2) = match rhs {
            Rhs::Constant => (-1.0, -self.w),
            Rhs::Step { eta } => (-eta * res.rx_sigma, res.ry * eta),
            Rhs::InitPrimal => (0.0, -self.w),
            Rhs::InitDual => (1.0, Vector6::zeros()),
        };
        let (mut ds, mut dy) = self.pd_solve_once::<K>(reduced, q1s, &q2)?;
        if !self.pd.refine {
            return Some((ds, dy));
        }
        let (mut acc_s, mut acc_y) = (ds, dy);
        let mut rhs2 = 0.0;
        for round in 0..=REFINE_ROUNDS {
            let mut sums = RefineSums::default();
            if round == 0 {
                rhs2 = q2.norm_squared() + if K::SHARED_EPIGRAPH { q1s * q1s } else { 0.0 };
            }
            let e2 = self.point.pd_refine::<K>(ds, &dy, round == 0, &mut sums)
                + self.soft.pd_refine::<K>(ds, &dy, round == 0, &mut sums);
            if round == 0 {
                rhs2 += sums.rhs2;
            } else {
                acc_s += ds;
                acc_y += dy;
            }
            q1s += sums.mtdz_sigma;
            q2 -= sums.adx;
            let e2 = e2 + q2.norm_squared() + if K::SHARED_EPIGRAPH { q1s * q1s } else { 0.0 };
            trace!(
                "      refine {round}: residual {:.2e} relative",
                (e2 / rhs2).sqrt()
            );
            if round == REFINE_ROUNDS || !e2.is_finite() || e2 <= REFINE_TOL * REFINE_TOL * rhs2 {
                break;
            }
            (ds, dy) = self.pd_solve_once::<K>(reduced, q1s, &q2)?;
        }
        self.point.pd_take_refined();
        self.soft.pd_take_refined();
        Some((acc_s, acc_y))
    }

    /// One unrefined solve for first-row right-hand sides q1 (blocks) and `q1s` (shared σ),
    /// equilibrium part `q2` and the cones' p.
    pub(super) fn pd_solve_once<K: Mode>(
        &mut self,
        reduced: &ReducedFactor,
        q1s: f64,
        q2: &Vector6<f64>,
    ) -> Option<(f64, Vector6<f64>)> {
        let mut sums = RhsSums::zero();
        let bs = self.point.pd_forward::<K>(&mut sums) + self.soft.pd_forward::<K>(&mut sums);
        let (ds, dy) = reduced.solve(&sums, bs + q1s, q2, K::SHARED_EPIGRAPH)?;
        self.point.pd_back::<K>(ds, &dy);
        self.soft.pd_back::<K>(ds, &dy);
        Some((ds, dy))
    }

    /// Factors the KKT matrix at the current scaling.
    pub(super) fn pd_factor<K: Mode>(&mut self) -> Option<ReducedFactor> {
        let mut sums = ReducedSums::zero();
        if !(self.point.pd_factor::<K>(&mut sums) && self.soft.pd_factor::<K>(&mut sums)) {
            trace!("   block failed");
            return None;
        }
        let own = K::SHARED_EPIGRAPH.then_some(0.0);
        let mask = self.frame.null_mask;
        let mut reduced = ReducedFactor::new(&sums, own, &mask);
        if reduced.as_ref().is_none_or(|r| r.lost_accuracy()) {
            // Near the end of a solve one equilibrium direction may be reachable only
            // through contacts pinned against their cones: the formed 6×6 matrix then has
            // condition number beyond 1e16, and only its rows keep that direction.
            trace!("   reduced system from rows");
            let (p, q) = (&self.point.blocks, &self.soft.blocks);
            let rows = (0..self.point.len())
                .flat_map(|i| (0..3).map(move |k| p.y_column(i, k)))
                .chain((0..self.soft.len()).flat_map(|i| (0..4).map(move |k| q.y_column(i, k))));
            reduced = ReducedFactor::from_rows(&sums, own, &mask, rows);
        }
        self.pd_last = reduced;
        if self.pd_last.is_none() {
            trace!("   reduced system failed: sigma {:e}", sums.sigma);
        }
        self.pd_last.clone()
    }

    /// The embedding's residuals (block and cone parts stored in the groups).
    pub(super) fn pd_residuals<K: Mode>(&mut self) -> Residuals {
        let g = self.pd;
        let mut acc = ResidualSums::default();
        self.point.pd_residuals::<K>(&g, &mut acc);
        self.soft.pd_residuals::<K>(&g, &mut acc);
        let ry = -acc.af - self.w * g.tau;
        let (rx_sigma, cx) = if K::SHARED_EPIGRAPH {
            (g.tau - acc.mtz_sigma, g.sigma)
        } else {
            (0.0, acc.cx_local)
        };
        // −bᵀy = wᵀy.
        let rtau = -cx + self.w.dot(&g.y) - acc.hz - g.kappa;
        let mu = (acc.sz + g.tau * g.kappa) / (acc.degree + 1.0);
        trace!(
            "   |rx| {:.3e} |rz| {:.3e} rx_sigma {:.3e} cx/tau {:.9e}",
            acc.rx2.sqrt(),
            acc.rz2.sqrt(),
            rx_sigma,
            cx / g.tau
        );
        Residuals {
            ry,
            rx_sigma,
            rtau,
            mu,
            pobj: cx / g.tau,
            gap: (acc.sz + g.tau * g.kappa) / (g.tau * g.tau),
        }
    }

    /// The initial point: least-squares primal and dual points with identity scaling, shifted
    /// into the cones (as ECOS), τ = κ = 1.
    fn pd_initial<K: Mode>(&mut self) -> bool {
        self.point.pd_identity_scaling();
        self.soft.pd_identity_scaling();
        let Some(reduced) = self.pd_factor::<K>() else {
            return false;
        };
        let none = Residuals {
            ry: Vector6::zeros(),
            rx_sigma: 0.0,
            rtau: 0.0,
            mu: 0.0,
            pobj: 0.0,
            gap: 0.0,
        };
        for (rhs, primal) in [(Rhs::InitPrimal, true), (Rhs::InitDual, false)] {
            self.point.pd_set_constant_p::<K>(rhs);
            self.soft.pd_set_constant_p::<K>(rhs);
            let Some((ds, dy)) = self.pd_solve::<K>(rhs, &reduced, &none) else {
                return false;
            };
            self.point.pd_take_initial(primal);
            self.soft.pd_take_initial(primal);
            if primal {
                self.pd.sigma = ds;
            } else {
                self.pd.y = -dy;
            }
            let v = self
                .point
                .pd_initial_violation::<K>(primal)
                .max(self.soft.pd_initial_violation::<K>(primal));
            // Shift every cone so that its smallest eigenvalue is at least one (ECOS shifts
            // only points outside the cones; one exactly on a boundary then blocks the
            // first step).
            if v > -1.0 {
                self.point.pd_shift::<K>(primal, 1.0 + v);
                self.soft.pd_shift::<K>(primal, 1.0 + v);
            }
        }
        self.pd.tau = 1.0;
        self.pd.kappa = 1.0;
        true
    }

    /// Certified stops at the current iterate: an infeasibility certificate from y, or a
    /// primal point (x/τ corrected) and a dual bound (y/τ) that meet the tolerance or a target.
    fn pd_certify<K: Mode>(&mut self, res: &Residuals) -> Option<Status> {
        let g = self.pd;
        if !(g.tau > 0.0 && g.tau.is_finite()) {
            return None;
        }
        let v = g.y / g.tau;
        let m = Multipliers::PrimalDual { tau: g.tau };
        let parts = self.dual_parts(&v, m);
        let n = v.dot(&self.w) + parts.bound_term;
        trace!(
            "   cert n {n:.3e} violation {:.3e} |y| {:.3e}",
            parts.violation(),
            g.y.norm()
        );
        if n > 0.0 && parts.violation() <= CERT_TOL {
            self.write_certificate(&v, Some(m));
            return Some(Status::Infeasible);
        }
        let (bound, k) = K::bound(n, &parts);
        if bound > self.best_bound {
            // Any dual point's bound is valid: keep the best, with the vector that proves it.
            self.best_bound = bound;
            self.pd.best_dual = v * k;
        }
        let unit = self.unit();
        // Until the iterate's complementarity is near the target gap, the forces it gives
        // cannot be certified (its σ/τ may even lie below the optimum, the iterate being
        // infeasible): trying would only cost a correction. Near the feasibility boundary
        // (κ ≥ τ: the embedding heads for a certificate) the forces are tried throughout,
        // as the answer may be a huge optimum rather than a certificate.
        let target = CERTIFY_GAP * self.target_gap(self.best_bound);
        let worth_trying = (res.pobj - self.best_bound <= target
            && (res.gap <= target || g.kappa >= g.tau))
            || self.best_bound >= PRACTICAL_LIMIT.powi(K::DEGREE)
            || self
                .settings
                .upper_target
                .is_some_and(|u| res.pobj * unit < u)
            || self
                .settings
                .lower_target
                .is_some_and(|l| self.best_bound * unit > l);
        if !worth_trying {
            return None;
        }
        let value = self.pd_primal_point::<K>(g.tau)?;
        let bound = self.best_bound.min(value);
        let status = self.stop_status(value, bound)?;
        if bound >= PRACTICAL_LIMIT.powi(K::DEGREE) {
            // Any holding force is astronomically large: within roundoff of the feasibility
            // boundary. The dual point is the (inexact) certificate of that.
            self.write_certificate(&v, Some(m));
            self.solution.lower_bound = bound * self.unit();
            return Some(Status::PracticallyInfeasible);
        }
        let best_dual = self.pd.best_dual;
        self.pd_record::<K>(value, bound, &best_dual);
        Some(status)
    }

    /// A primal point from the iterate, in the groups' `f` (and `u`): the forces of the
    /// friction cones' slacks s/τ (strictly inside), moved onto the equilibrium by the
    /// correction that is smallest in the last iteration's Nesterov–Todd metric (it barely
    /// moves a contact close to its cone boundary), then into the bounds and cones to
    /// roundoff. Its objective value if it holds the object.
    fn pd_primal_point<K: Mode>(&mut self, tau: f64) -> Option<f64> {
        self.point.take_slack_forces(1.0 / tau);
        self.soft.take_slack_forces(1.0 / tau);
        // The metric correction is the better one while the KKT factor is accurate; once a
        // round leaves a larger residual than the one before (a factor ruined by the scales
        // of a grasp near its feasibility boundary), the least-norm correction takes over.
        let mut metric = true;
        let mut last = f64::INFINITY;
        for _ in 0..CERTIFY_ROUNDS {
            self.point.clamp_into_cones(CERTIFY_MARGIN);
            self.soft.clamp_into_cones(CERTIFY_MARGIN);
            let r = self.point.af() + self.soft.af() + self.w;
            let value = self.current_value::<K>();
            trace!("   certify rp {:.3e} value {value:.9e}", r.norm());
            if r.norm() <= CERTIFY_RESIDUAL * (1.0 + K::force_scale(value)) {
                self.feasible_forces = true;
                return Some(value);
            }
            metric &= r.norm() < last;
            last = r.norm();
            if !(metric && self.pd_equilibrium_correction::<K>(&r)) {
                let lr = self.lambda_pinv(&r);
                self.point.correct(&lr);
                self.soft.correct(&lr);
            }
        }
        self.feasible_forces = false;
        None
    }

    /// Adds to the groups' forces the correction δ with Σ A_i δ_i = −r that is smallest in
    /// the metric of the last factorised KKT matrix; false if there is none yet.
    fn pd_equilibrium_correction<K: Mode>(&mut self, r: &Vector6<f64>) -> bool {
        let Some(reduced) = self.pd_last.as_ref() else {
            return false;
        };
        let mut sums = RhsSums::zero();
        let (shared, local) = (K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH);
        let isa = self.isa;
        for i in 0..self.point.len() {
            self.point.blocks.set_rhs(i, &SVector::zeros(), 0.0);
        }
        for i in 0..self.soft.len() {
            self.soft.blocks.set_rhs(i, &SVector::zeros(), 0.0);
        }
        self.point.blocks.forward(isa, shared, local, &mut sums);
        self.soft.blocks.forward(isa, shared, local, &mut sums);
        let Some((ds, dy)) = reduced.solve(&sums, 0.0, &-r, shared) else {
            return false;
        };
        self.point.blocks.back(isa, ds, &dy, shared, local);
        self.soft.blocks.back(isa, ds, &dy, shared, local);
        for i in 0..self.point.len() {
            self.point.f[i] += self.point.blocks.dx(i);
        }
        for i in 0..self.soft.len() {
            self.soft.f[i] += self.soft.blocks.dx(i);
        }
        true
    }

    /// Records a certified answer and the barrier state a warm start from it needs: the
    /// barrier parameter whose central point meets the tolerance, ν = t·v, and epigraph
    /// scalars 1/t above the forces (about where that central point has them).
    fn pd_record<K: Mode>(&mut self, value: f64, bound: f64, vnorm: &Vector6<f64>) {
        let t = self.theta::<K>() / (crate::solver::barrier::ETA * self.target_gap(value));
        self.it.t = t;
        self.it.nu = self.pd.y / self.pd.tau * t;
        self.it.s = self.epigraph_base::<K>().map_or(0.0, |b| b + 1.0 / t);
        if !K::SHARED_EPIGRAPH {
            self.point.set_local_slack(1.0 / t);
            self.soft.set_local_slack(1.0 / t);
        }
        self.record_optimal::<K>(value, bound, vnorm);
    }

    /// The method cannot continue: report the last certified primal point if any.
    /// A stop with a dual bound beyond the practical limit is a decision, not a failure:
    /// near the feasibility boundary the KKT factors lose the accuracy an exact equilibrium
    /// needs before the embedding's certificate is exact, but the bound is proved either way.
    fn pd_stopped<K: Mode>(&mut self, status: Status) -> Status {
        if self.pd.tau > 0.0 && self.pd_primal_point::<K>(self.pd.tau).is_none() {
            self.feasible_forces = false;
        }
        if !self.feasible_forces && self.best_bound >= STOPPED_PRACTICAL_LIMIT.powi(K::DEGREE) {
            let v = self.pd.best_dual;
            self.write_certificate(&v, None);
            self.solution.lower_bound = self.best_bound * self.unit();
            return Status::PracticallyInfeasible;
        }
        status
    }
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// The forces of the friction cones' slacks times `k` (strictly inside the cones) into
    /// `f`, and the local scalars times `k` into `u`.
    fn take_slack_forces(&mut self, k: f64) {
        for i in 0..self.len() {
            let (ch, l) = (&self.pd[i / W], i % W);
            let s = lane(&ch.fric.s, l) * k;
            self.f[i] = self.cones[i].force_of_soc(&s);
            self.u[i] = ch.xu.0[l] * k;
        }
    }

    /// Moves each force the least way into its bounds and cone: f_z into [min, max], then
    /// up to the cone (tangential/μ), or, where the upper bound stops that, the tangential
    /// part down to μ f_z; `margin` keeps roundoff from leaving the cone.
    fn clamp_into_cones(&mut self, margin: f64) {
        for i in 0..self.len() {
            let c = self.cones[i];
            let b = self.bounds[i];
            let f = &mut self.f[i];
            let mut fz = f[NORMAL].max(c.tangential(f) / c.mu() * (1.0 + margin));
            if b.min.is_finite() {
                fz = fz.max(b.min);
            }
            if b.max.is_finite() {
                fz = fz.min(b.max);
            }
            f[NORMAL] = fz;
            let tan = c.tangential(f);
            let room = c.mu() * fz / (1.0 + margin);
            if tan > room {
                let k = if tan > 0.0 { room / tan } else { 0.0 };
                for j in 0..D {
                    if j != NORMAL {
                        f[j] *= k;
                    }
                }
            }
        }
    }

    /// Local epigraph scalars `slack` above the force norms.
    fn set_local_slack(&mut self, slack: f64) {
        for i in 0..self.len() {
            self.u[i] = self.f[i].norm() + slack;
        }
    }
}
