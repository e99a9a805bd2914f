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

use nalgebra::{SMatrix, SVector, Vector6};

use crate::model::{ContactModel, NORMAL, SOC_ORDER};
use crate::soc::{self, Nt, RowStack, StepFrame};
use crate::solution::Status;
use crate::solver::Solver;
use crate::solver::certificate::{CERT_TOL, Multipliers};
use crate::solver::conic::{Conic, OBJ_N};
use crate::solver::group::Group;
use crate::solver::newton::{Local, ReducedFactor, ReducedSums, RhsSums};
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
/// Equilibrium residual (relative to the wrench and the value, internal units) a certified
/// point may have: far below any tolerance's effect on the value, far above roundoff.
const CERTIFY_RESIDUAL: f64 = 1e-12;
/// Holding forces this many times the wrench (internal units: the wrench has norm one) are
/// infeasible for all practical purposes: a solve that proves every holding force at least
/// this large reports `PracticallyInfeasible` rather than an optimum.
const PRACTICAL_LIMIT: f64 = 1e9;

/// One second-order cone of a contact: the iterate, its scaling and the current directions.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SocCone<const N: usize> {
    /// Primal slack s and dual z, both in int Q.
    pub s: SVector<f64, N>,
    pub z: SVector<f64, N>,
    /// Nesterov–Todd scaling of (s, z) and the scaled point λ = W z = W⁻¹ s.
    pub nt: Nt<N>,
    pub lambda: SVector<f64, N>,
    /// λ's frame for step lengths.
    pub frame: StepFrame<N>,
    /// Residual r_z = M x + hτ − s.
    pub rz: SVector<f64, N>,
    /// The current step's ξ = λ \ d_s (W dz + W⁻¹ds = ξ).
    pub xi: SVector<f64, N>,
    /// The current solve's cone right-hand side p (dz = W⁻²(p − M dx)).
    pub p: SVector<f64, N>,
    /// dz of the constant solve (the coefficient of dτ) and of the current solve.
    pub dz1: SVector<f64, N>,
    pub dz: SVector<f64, N>,
    /// The predictor's scaled steps W⁻¹ds and W dz (for the corrector's second-order term).
    pub ds_aff: SVector<f64, N>,
    pub dz_aff: SVector<f64, N>,
    /// The step's ds.
    pub ds: SVector<f64, N>,
    /// dz accumulated over iterative refinement.
    pub acc_dz: SVector<f64, N>,
}

impl<const N: usize> Default for SocCone<N> {
    fn default() -> Self {
        let e = Nt::<N>::identity().point();
        Self {
            s: e,
            z: e,
            nt: Nt::identity(),
            lambda: e,
            frame: StepFrame::new(&e).expect("e is inside"),
            rz: SVector::zeros(),
            xi: SVector::zeros(),
            p: SVector::zeros(),
            dz1: SVector::zeros(),
            dz: SVector::zeros(),
            ds_aff: SVector::zeros(),
            dz_aff: SVector::zeros(),
            ds: SVector::zeros(),
            acc_dz: SVector::zeros(),
        }
    }
}

/// One linear row (a one-dimensional cone): the same fields as [`SocCone`] with W = √(s/z).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LpRow {
    pub on: bool,
    pub s: f64,
    pub z: f64,
    pub w: f64,
    pub lambda: f64,
    pub rz: f64,
    pub xi: f64,
    pub p: f64,
    pub dz1: f64,
    pub dz: f64,
    pub ds_aff: f64,
    pub dz_aff: f64,
    pub ds: f64,
    pub acc_dz: f64,
}

impl Default for LpRow {
    fn default() -> Self {
        Self {
            on: false,
            s: 1.0,
            z: 1.0,
            w: 1.0,
            lambda: 1.0,
            rz: 0.0,
            xi: 0.0,
            p: 0.0,
            dz1: 0.0,
            dz: 0.0,
            ds_aff: 0.0,
            dz_aff: 0.0,
            ds: 0.0,
            acc_dz: 0.0,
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

/// One contact's primal–dual state: its part of x, its cones and its parts of the solves.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PdContact<const D: usize> {
    /// The iterate's forces and local epigraph scalar (unscaled by τ).
    pub xf: SVector<f64, D>,
    pub xu: f64,
    pub fric: SocCone<D>,
    pub obj: SocCone<OBJ_N>,
    pub lp: [LpRow; 3],
    /// Dual residual r_x: force part and local-scalar part.
    pub rx: SVector<f64, D>,
    pub rxu: f64,
    /// The current solve's first-row right-hand side: force part and local-σ part.
    pub q1: SVector<f64, D>,
    pub q1u: f64,
    /// The block step accumulated over iterative refinement.
    pub acc_dx: SVector<f64, D>,
    pub acc_du: f64,
    /// The constant solve's block step.
    pub x1: SVector<f64, D>,
    pub x1u: f64,
}

impl<const D: usize> Default for PdContact<D> {
    fn default() -> Self {
        Self {
            xf: SVector::zeros(),
            xu: 0.0,
            fric: SocCone::default(),
            obj: SocCone::default(),
            lp: [LpRow::default(); 3],
            rx: SVector::zeros(),
            rxu: 0.0,
            q1: SVector::zeros(),
            q1u: 0.0,
            acc_dx: SVector::zeros(),
            acc_du: 0.0,
            x1: SVector::zeros(),
            x1u: 0.0,
        }
    }
}

impl<const D: usize> PdContact<D> {
    /// The duals (α, β) of the bound rows f_z ≤ max and f_z ≥ min (zero where unbounded).
    #[inline(always)]
    pub fn bound_duals(&self) -> (f64, f64) {
        let a = if self.lp[LP_UPPER].on {
            self.lp[LP_UPPER].z
        } else {
            0.0
        };
        let b = if self.lp[LP_LOWER].on {
            self.lp[LP_LOWER].z
        } else {
            0.0
        };
        (a, b)
    }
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

/// Mᵀ(v_fric, v_obj, v_lp) for one contact with cone `cone` and linear rows `lp`: force
/// part and σ part.
#[inline(always)]
fn pull_back<K: Conic, C: ContactModel<D>, const D: usize>(
    cone: &C,
    lp: &[LpRow; 3],
    vf: &SVector<f64, D>,
    vo: &SVector<f64, OBJ_N>,
    vl: &[f64; 3],
) -> (SVector<f64, D>, f64) {
    let mut f = cone.pull_back_soc(vf);
    let mut s = 0.0;
    if K::OBJ_SOC {
        let (of, os) = K::obj_pull_back::<D>(vo);
        f += of;
        s += os;
    }
    for r in 0..3 {
        if lp[r].on {
            f[NORMAL] += LP_MF[r] * vl[r];
            s += LP_MS[r] * vl[r];
        }
    }
    (f, s)
}

/// The linear rows' values of one field (`pick`), zero where a row is off.
#[inline(always)]
fn lp_values(lp: &[LpRow; 3], pick: impl Fn(&LpRow) -> f64) -> [f64; 3] {
    std::array::from_fn(|r| if lp[r].on { pick(&lp[r]) } else { 0.0 })
}

/// The contact's epigraph scalar σ_i: the shared one or its own.
#[inline(always)]
fn sigma_of<K: Conic>(shared: f64, local: f64) -> f64 {
    if K::SHARED_EPIGRAPH { shared } else { local }
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// Which linear rows each contact has.
    pub(super) fn pd_setup<K: Conic>(&mut self) {
        for i in 0..self.len() {
            let b = self.bounds[i];
            let pd = &mut self.pd[i];
            pd.lp[LP_OBJ].on = K::OBJ_LP;
            pd.lp[LP_UPPER].on = b.max.is_finite();
            pd.lp[LP_LOWER].on = b.min.is_finite();
        }
    }

    /// h of contact i's linear rows.
    #[inline(always)]
    fn lp_h(&self, i: usize) -> [f64; 3] {
        let b = &self.bounds[i];
        [0.0, b.max, -b.min]
    }

    /// Residuals r_x (blocks), r_z (cones) and the sums the global residuals need.
    fn pd_residuals<K: Conic>(&mut self, g: &PdGlobal, acc: &mut ResidualSums) {
        let tau = g.tau;
        let n = self.len();
        let (cones, a_all, bounds) = (&self.cones[..n], &self.a[..n], &self.bounds[..n]);
        for (i, pd) in self.pd[..n].iter_mut().enumerate() {
            let lp_h = [0.0, bounds[i].max, -bounds[i].min];
            let cone = &cones[i];
            let sig = sigma_of::<K>(g.sigma, pd.xu);
            let zl = lp_values(&pd.lp, |r| r.z);
            let (mtz_f, mtz_s) = pull_back::<K, C, D>(cone, &pd.lp, &pd.fric.z, &pd.obj.z, &zl);
            let a = &a_all[i];
            pd.fric.rz = cone.soc_coords(&pd.xf) - pd.fric.s;
            acc.rz2 += pd.fric.rz.norm_squared();
            acc.sz += pd.fric.s.dot(&pd.fric.z);
            acc.degree += 1.0;
            if K::OBJ_SOC {
                let h = K::obj_h::<D>();
                pd.obj.rz = K::obj_map(&pd.xf, sig) + h * tau - pd.obj.s;
                acc.rz2 += pd.obj.rz.norm_squared();
                acc.sz += pd.obj.s.dot(&pd.obj.z);
                acc.hz += h.dot(&pd.obj.z);
                acc.degree += 1.0;
            }
            let fz = pd.xf[NORMAL];
            for (r, row) in pd.lp.iter_mut().enumerate() {
                if row.on {
                    let mx = LP_MF[r] * fz + LP_MS[r] * sig;
                    row.rz = mx + lp_h[r] * tau - row.s;
                    acc.rz2 += row.rz * row.rz;
                    acc.sz += row.s * row.z;
                    acc.hz += lp_h[r] * row.z;
                    acc.degree += 1.0;
                }
            }
            pd.rx = a.tr_mul(&g.y) - mtz_f;
            acc.rx2 += pd.rx.norm_squared();
            if K::SHARED_EPIGRAPH {
                acc.mtz_sigma += mtz_s;
            } else {
                pd.rxu = tau - mtz_s;
                acc.rx2 += pd.rxu * pd.rxu;
                acc.cx_local += pd.xu;
            }
            acc.af += a * pd.xf;
        }
    }

    /// Nesterov–Todd scalings and scaled points of every cone; false if an iterate left
    /// its cone.
    pub(super) fn pd_scale<K: Conic>(&mut self) -> bool {
        for pd in self.pd.iter_mut() {
            if !scale_cone(&mut pd.fric) || (K::OBJ_SOC && !scale_cone(&mut pd.obj)) {
                return false;
            }
            for row in pd.lp.iter_mut().filter(|r| r.on) {
                if !(row.s > 0.0 && row.z > 0.0) {
                    return false;
                }
                row.w = (row.s / row.z).sqrt();
                row.lambda = (row.s * row.z).sqrt();
            }
        }
        true
    }

    /// Sets every scaling to the identity (for the initial point's least-squares solves).
    fn pd_identity_scaling(&mut self) {
        for pd in self.pd.iter_mut() {
            pd.fric.nt = Nt::identity();
            pd.obj.nt = Nt::identity();
            for row in pd.lp.iter_mut() {
                row.w = 1.0;
            }
        }
    }

    /// Factors every block (MᵀW⁻²M)_ii from a QR factorisation of its cones' scaled rows
    /// (`Nt::inverse_rows`), never forming the block itself: R gives the block's Cholesky
    /// factor, its coupling with σ and its Schur complement directly. False if a block is
    /// singular.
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
        let n = self.len();
        let (cones, a_all, pds) = (&self.cones[..n], &self.a[..n], &self.pd[..n]);
        for (i, sc) in self.factor[..n].iter_mut().enumerate() {
            let pd = &pds[i];
            let cone = &cones[i];
            let mut rows = RowStack::<QR_COLS>::new();
            let scale = cone.soc_scale();
            pd.fric.nt.inverse_rows(
                D,
                |k| {
                    let mut r = [0.0; QR_COLS];
                    let o = SOC_ORDER[k];
                    r[col_f + o] = scale[o];
                    r
                },
                &mut rows,
            );
            if K::OBJ_SOC {
                pd.obj.nt.inverse_rows(n_obj, |k| m_obj[k], &mut rows);
            }
            for (r, row) in pd.lp.iter().enumerate() {
                if row.on {
                    let k = 1.0 / row.w;
                    let mut v = [0.0; QR_COLS];
                    v[col_f + NORMAL] = k * LP_MF[r];
                    v[col_s] += k * LP_MS[r];
                    rows.push(v);
                }
            }
            // While every cone is well scaled, the rows' Gram matrix and its Cholesky factor
            // (the same R, at a fraction of the cost) are accurate; the QR is for cones
            // whose scaling has run away (late iterations, contacts pinned to a boundary).
            let well_scaled =
                pd.fric.nt.ep <= EXPLICIT_EP && (!K::OBJ_SOC || pd.obj.nt.ep <= EXPLICIT_EP);
            let rr = match well_scaled.then(|| rows.cholesky_r(D + 1)).flatten() {
                Some(r) => r,
                None => match rows.qr_r(D + 1) {
                    Some(r) => r,
                    None => return false,
                },
            };
            let l = SMatrix::<f64, D, D>::from_fn(|a, b| rr[col_f + b][col_f + a]);
            let ok = if K::SHARED_EPIGRAPH {
                let z = SVector::<f64, D>::from_fn(|a, _| rr[a][D]);
                sc.set_factor(&l, &a_all[i], None, Some((&z, rr[D][D] * rr[D][D])), sums)
            } else {
                let r00 = rr[0][0];
                let hfu = SVector::<f64, D>::from_fn(|a, _| r00 * rr[0][1 + a]);
                let local = Local {
                    hfu,
                    huu: r00 * r00,
                };
                sc.set_factor(&l, &a_all[i], Some(local), None, sums)
            };
            if !ok {
                return false;
            }
        }
        true
    }

    /// Sets every block's first-row right-hand side q1 for `rhs` (the global parts are the
    /// caller's): −c, −ηr_x, 0 or +c; the force part of c is zero, its σ part one.
    pub(super) fn pd_set_q1<K: Conic>(&mut self, rhs: Rhs) {
        for pd in self.pd.iter_mut() {
            let (q1, q1u) = match rhs {
                Rhs::Constant => (SVector::zeros(), -1.0),
                Rhs::Step { eta } => (-pd.rx * eta, -pd.rxu * eta),
                Rhs::InitPrimal => (SVector::zeros(), 0.0),
                Rhs::InitDual => (SVector::zeros(), 1.0),
            };
            pd.q1 = q1;
            pd.q1u = if K::SHARED_EPIGRAPH { 0.0 } else { q1u };
        }
    }

    /// Forward solves of every block's right-hand side q1 + MᵀW⁻²p; returns the σ part of
    /// MᵀW⁻²p summed over contacts (for a shared σ).
    fn pd_forward<K: Conic>(&mut self, sums: &mut RhsSums) -> f64 {
        let mut shared = 0.0;
        let n = self.len();
        let (cones, pds) = (&self.cones[..n], &self.pd[..n]);
        for (i, sc) in self.factor[..n].iter_mut().enumerate() {
            let pd = &pds[i];
            // W⁻² p per cone, pulled back by Mᵀ.
            let wf = pd.fric.nt.apply_inv2(&pd.fric.p);
            let wo = if K::OBJ_SOC {
                pd.obj.nt.apply_inv2(&pd.obj.p)
            } else {
                SVector::zeros()
            };
            let wl = lp_values(&pd.lp, |r| r.p / (r.w * r.w));
            let (bf, bs) = pull_back::<K, C, D>(&cones[i], &pd.lp, &wf, &wo, &wl);
            let bf = bf + pd.q1;
            if K::SHARED_EPIGRAPH {
                shared += bs;
            }
            let bu = bs + pd.q1u;
            sc.forward_rhs(&bf, bu, K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH, sums);
        }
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
        let mut e2 = 0.0;
        let n = self.len();
        let (cones, a_all, factor) = (&self.cones[..n], &self.a[..n], &self.factor[..n]);
        for (i, pd) in self.pd[..n].iter_mut().enumerate() {
            let cone = &cones[i];
            let (dx, du) = (factor[i].dx, factor[i].du);
            let zl = lp_values(&pd.lp, |r| r.dz);
            let (mtdz_f, mtdz_s) = pull_back::<K, C, D>(cone, &pd.lp, &pd.fric.dz, &pd.obj.dz, &zl);
            let a = &a_all[i];
            acc.adx += a * dx;
            let dsig = sigma_of::<K>(dsigma, du);
            if first {
                acc.rhs2 += pd.q1.norm_squared()
                    + pd.q1u * pd.q1u
                    + pd.fric.p.norm_squared()
                    + pd.obj.p.norm_squared()
                    + pd.lp
                        .iter()
                        .filter(|r| r.on)
                        .map(|r| r.p * r.p)
                        .sum::<f64>();
            }
            let e1 = pd.q1 - (a.tr_mul(dy) - mtdz_f);
            e2 += e1.norm_squared();
            pd.q1 = e1;
            if K::SHARED_EPIGRAPH {
                acc.mtdz_sigma += mtdz_s;
            } else {
                pd.q1u += mtdz_s;
                e2 += pd.q1u * pd.q1u;
            }
            let ef = pd.fric.p - (cone.soc_coords(&dx) + pd.fric.nt.apply2(&pd.fric.dz));
            e2 += ef.norm_squared();
            pd.fric.p = ef;
            if K::OBJ_SOC {
                let eo = pd.obj.p - (K::obj_map(&dx, dsig) + pd.obj.nt.apply2(&pd.obj.dz));
                e2 += eo.norm_squared();
                pd.obj.p = eo;
            }
            for (r, row) in pd.lp.iter_mut().enumerate() {
                if row.on {
                    let mdx = LP_MF[r] * dx[NORMAL] + LP_MS[r] * dsig;
                    let e = row.p - (mdx + row.w * row.w * row.dz);
                    e2 += e * e;
                    row.p = e;
                }
            }
            if first {
                pd.acc_dx = dx;
                pd.acc_du = du;
                pd.fric.acc_dz = pd.fric.dz;
                pd.obj.acc_dz = pd.obj.dz;
                for row in pd.lp.iter_mut() {
                    row.acc_dz = row.dz;
                }
            } else {
                pd.acc_dx += dx;
                pd.acc_du += du;
                pd.fric.acc_dz += pd.fric.dz;
                pd.obj.acc_dz += pd.obj.dz;
                for row in pd.lp.iter_mut() {
                    row.acc_dz += row.dz;
                }
            }
        }
        e2
    }

    /// The accumulated steps become the solve's result.
    fn pd_take_refined(&mut self) {
        for i in 0..self.len() {
            let pd = &mut self.pd[i];
            let sc = &mut self.factor[i];
            sc.dx = pd.acc_dx;
            sc.du = pd.acc_du;
            pd.fric.dz = pd.fric.acc_dz;
            pd.obj.dz = pd.obj.acc_dz;
            for row in pd.lp.iter_mut() {
                row.dz = row.acc_dz;
            }
        }
    }

    /// Back-substitutes the block steps and every cone's dz = W⁻²(p − M dx).
    fn pd_back<K: Conic>(&mut self, dsigma: f64, dy: &Vector6<f64>) {
        for i in 0..self.len() {
            let cone = self.cones[i];
            let sc = &mut self.factor[i];
            sc.back_substitute(dsigma, dy, K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH);
            let (dx, du) = (sc.dx, sc.du);
            let pd = &mut self.pd[i];
            let dsig = sigma_of::<K>(dsigma, du);
            pd.fric.dz = pd.fric.nt.apply_inv2(&(pd.fric.p - cone.soc_coords(&dx)));
            if K::OBJ_SOC {
                pd.obj.dz = pd.obj.nt.apply_inv2(&(pd.obj.p - K::obj_map(&dx, dsig)));
            }
            for r in 0..3 {
                let row = &mut pd.lp[r];
                if row.on {
                    let mdx = LP_MF[r] * dx[NORMAL] + LP_MS[r] * dsig;
                    row.dz = (row.p - mdx) / (row.w * row.w);
                }
            }
        }
    }

    /// Sets every cone's p for a constant right-hand side (−h, or 0 for the dual initial
    /// point).
    fn pd_set_constant_p<K: Conic>(&mut self, rhs: Rhs) {
        for i in 0..self.len() {
            let lp_h = self.lp_h(i);
            let pd = &mut self.pd[i];
            match rhs {
                Rhs::Constant | Rhs::InitPrimal => {
                    pd.fric.p = SVector::zeros();
                    pd.obj.p = -K::obj_h::<D>();
                    for (row, h) in pd.lp.iter_mut().zip(lp_h) {
                        row.p = -h;
                    }
                }
                Rhs::InitDual => {
                    pd.fric.p = SVector::zeros();
                    pd.obj.p = SVector::zeros();
                    for row in pd.lp.iter_mut() {
                        row.p = 0.0;
                    }
                }
                Rhs::Step { .. } => unreachable!("step right-hand sides come from ξ"),
            }
        }
    }

    /// Sets every cone's ξ and p = −ηr_z + Wξ for a step: the predictor (`corrector` None:
    /// ξ = −λ) or the corrector (ξ = λ \ (−λ∘λ − ds_aff∘dz_aff + σμe)).
    pub(super) fn pd_set_step_p<K: Conic>(&mut self, eta: f64, corrector: Option<f64>) {
        for pd in self.pd.iter_mut() {
            set_soc_step_p(&mut pd.fric, eta, corrector);
            if K::OBJ_SOC {
                set_soc_step_p(&mut pd.obj, eta, corrector);
            }
            for row in pd.lp.iter_mut().filter(|r| r.on) {
                row.xi = match corrector {
                    None => -row.lambda,
                    Some(sm) => {
                        (-row.lambda * row.lambda - row.ds_aff * row.dz_aff + sm) / row.lambda
                    }
                };
                row.p = -eta * row.rz + row.w * row.xi;
            }
        }
    }

    /// Initial point: s = −dz of the primal least-squares solve (s = h + Mx), or z = −dz of
    /// the dual one (z = Mμ); `primal` says which. Also takes x from the primal solve.
    fn pd_take_initial(&mut self, primal: bool) {
        for i in 0..self.len() {
            let sc = self.factor[i];
            let pd = &mut self.pd[i];
            if primal {
                pd.xf = sc.dx;
                pd.xu = sc.du;
                pd.fric.s = -pd.fric.dz;
                pd.obj.s = -pd.obj.dz;
                for row in pd.lp.iter_mut() {
                    row.s = -row.dz;
                }
            } else {
                pd.fric.z = -pd.fric.dz;
                pd.obj.z = -pd.obj.dz;
                for row in pd.lp.iter_mut() {
                    row.z = -row.dz;
                }
            }
        }
    }

    /// The largest −(smallest eigenvalue) of the initial s (`primal`) or z over all cones.
    fn pd_initial_violation<K: Conic>(&self, primal: bool) -> f64 {
        let mut v = f64::NEG_INFINITY;
        for pd in &self.pd {
            let u = if primal { pd.fric.s } else { pd.fric.z };
            v = v.max(-soc::min_eig(&u));
            if K::OBJ_SOC {
                let u = if primal { pd.obj.s } else { pd.obj.z };
                v = v.max(-soc::min_eig(&u));
            }
            for row in pd.lp.iter().filter(|r| r.on) {
                v = v.max(-(if primal { row.s } else { row.z }));
            }
        }
        v
    }

    /// Adds `shift`·e to every cone's s (`primal`) or z.
    fn pd_shift<K: Conic>(&mut self, primal: bool, shift: f64) {
        for pd in self.pd.iter_mut() {
            let (f, o) = if primal {
                (&mut pd.fric.s, &mut pd.obj.s)
            } else {
                (&mut pd.fric.z, &mut pd.obj.z)
            };
            f[0] += shift;
            if K::OBJ_SOC {
                o[0] += shift;
            }
            for row in pd.lp.iter_mut().filter(|r| r.on) {
                if primal {
                    row.s += shift;
                } else {
                    row.z += shift;
                }
            }
        }
    }

    /// c, h and the cone parts of one solve's result: (cᵀdx local part, hᵀdz).
    fn pd_dot_ch<K: Conic>(&self) -> (f64, f64) {
        let mut cx = 0.0;
        let mut hz = 0.0;
        for i in 0..self.len() {
            let lp_h = self.lp_h(i);
            let pd = &self.pd[i];
            if !K::SHARED_EPIGRAPH {
                cx += self.factor[i].du;
            }
            if K::OBJ_SOC {
                hz += K::obj_h::<D>().dot(&pd.obj.dz);
            }
            for (row, h) in pd.lp.iter().zip(lp_h) {
                if row.on {
                    hz += h * row.dz;
                }
            }
        }
        (cx, hz)
    }

    /// Σ ‖W dz‖² over the cones of the current solve.
    fn pd_wdz2<K: Conic>(&self) -> f64 {
        let mut q = 0.0;
        for pd in &self.pd {
            q += pd.fric.nt.apply(&pd.fric.dz).norm_squared();
            if K::OBJ_SOC {
                q += pd.obj.nt.apply(&pd.obj.dz).norm_squared();
            }
            for row in pd.lp.iter().filter(|r| r.on) {
                q += (row.w * row.dz) * (row.w * row.dz);
            }
        }
        q
    }

    /// Saves the current solve as the constant solve (block steps and dz).
    fn pd_save_constant(&mut self) {
        for i in 0..self.len() {
            let sc = &self.factor[i];
            let pd = &mut self.pd[i];
            pd.x1 = sc.dx;
            pd.x1u = sc.du;
            pd.fric.dz1 = pd.fric.dz;
            pd.obj.dz1 = pd.obj.dz;
            for row in pd.lp.iter_mut() {
                row.dz1 = row.dz;
            }
        }
    }

    /// Adds dτ times the constant solve to the current one: the full step's dx and dz.
    fn pd_combine(&mut self, dtau: f64) {
        for i in 0..self.len() {
            let sc = &mut self.factor[i];
            let pd = &mut self.pd[i];
            sc.dx += pd.x1 * dtau;
            sc.du += pd.x1u * dtau;
            pd.fric.dz += pd.fric.dz1 * dtau;
            pd.obj.dz += pd.obj.dz1 * dtau;
            for row in pd.lp.iter_mut() {
                row.dz += row.dz1 * dtau;
            }
        }
    }

    /// With the full step's dz known: every cone's scaled steps, its ds, and the longest step
    /// keeping every cone inside (`affine`: keep the scaled steps for the corrector).
    fn pd_step_length<K: Conic>(&mut self, affine: bool) -> f64 {
        let mut alpha = f64::INFINITY;
        for pd in self.pd.iter_mut() {
            alpha = alpha.min(soc_step(&mut pd.fric, affine));
            if K::OBJ_SOC {
                alpha = alpha.min(soc_step(&mut pd.obj, affine));
            }
            for row in pd.lp.iter_mut().filter(|r| r.on) {
                alpha = alpha.min(lp_step(row, affine));
            }
        }
        alpha
    }

    /// Moves every cone and block by α along the step.
    fn pd_update(&mut self, alpha: f64) {
        for i in 0..self.len() {
            let sc = &self.factor[i];
            let pd = &mut self.pd[i];
            pd.xf += sc.dx * alpha;
            pd.xu += sc.du * alpha;
            pd.fric.s += pd.fric.ds * alpha;
            pd.fric.z += pd.fric.dz * alpha;
            pd.obj.s += pd.obj.ds * alpha;
            pd.obj.z += pd.obj.dz * alpha;
            for row in pd.lp.iter_mut().filter(|r| r.on) {
                row.s += row.ds * alpha;
                row.z += row.dz * alpha;
            }
        }
    }
}

/// ξ and p = −ηr_z + Wξ of one cone for a step (see [`Group::pd_set_step_p`]).
#[inline(always)]
fn set_soc_step_p<const N: usize>(c: &mut SocCone<N>, eta: f64, corrector: Option<f64>) {
    c.xi = match corrector {
        None => -c.lambda,
        Some(sm) => {
            let mut d = -soc::jordan(&c.lambda, &c.lambda) - soc::jordan(&c.ds_aff, &c.dz_aff);
            d[0] += sm;
            soc::jordan_solve(&c.lambda, &d)
        }
    };
    c.p = -c.rz * eta + c.nt.apply(&c.xi);
}

/// One cone's Nesterov–Todd scaling, scaled point λ and λ's step frame; false if s or z
/// has left the cone.
#[inline(always)]
fn scale_cone<const N: usize>(c: &mut SocCone<N>) -> bool {
    let Some(nt) = Nt::new(&c.s, &c.z) else {
        return false;
    };
    c.nt = nt;
    c.lambda = nt.apply(&c.z);
    let Some(frame) = StepFrame::new(&c.lambda) else {
        return false;
    };
    c.frame = frame;
    true
}

/// The scaled steps W⁻¹ds = ξ − W dz and W dz of one cone, its ds, and the longest step
/// keeping both s and z inside; the predictor's scaled steps are kept for the corrector.
#[inline(always)]
fn soc_step<const N: usize>(c: &mut SocCone<N>, affine: bool) -> f64 {
    let wdz = c.nt.apply(&c.dz);
    let ds_scaled = c.xi - wdz;
    c.ds = c.nt.apply(&ds_scaled);
    if affine {
        c.ds_aff = ds_scaled;
        c.dz_aff = wdz;
    }
    c.frame.max_step(&ds_scaled).min(c.frame.max_step(&wdz))
}

#[inline(always)]
fn lp_step(r: &mut LpRow, affine: bool) -> f64 {
    let wdz = r.w * r.dz;
    let ds_scaled = r.xi - wdz;
    r.ds = r.w * ds_scaled;
    if affine {
        r.ds_aff = ds_scaled;
        r.dz_aff = wdz;
    }
    soc::max_step_lp(r.lambda, ds_scaled).min(soc::max_step_lp(r.lambda, wdz))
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
            let rows = self
                .point
                .factor
                .iter()
                .flat_map(|f| (0..3).map(move |k| Vector6::from(f.y.column(k))))
                .chain(
                    self.soft
                        .factor
                        .iter()
                        .flat_map(|f| (0..4).map(move |k| Vector6::from(f.y.column(k)))),
                );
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
        let worth_trying = res.pobj - self.best_bound
            <= CERTIFY_GAP * self.target_gap(self.best_bound)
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
        for _ in 0..CERTIFY_ROUNDS {
            self.point.clamp_into_cones(CERTIFY_MARGIN);
            self.soft.clamp_into_cones(CERTIFY_MARGIN);
            let r = self.point.af() + self.soft.af() + self.w;
            let value = self.current_value::<K>();
            trace!("   certify rp {:.3e} value {value:.9e}", r.norm());
            if r.norm() <= CERTIFY_RESIDUAL * (1.0 + value.abs()) {
                self.feasible_forces = true;
                return Some(value);
            }
            if !self.pd_equilibrium_correction::<K>(&r) {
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
        let zero = SVector::zeros();
        let (shared, local) = (K::SHARED_EPIGRAPH, !K::SHARED_EPIGRAPH);
        for sc in self.point.factor.iter_mut() {
            sc.forward_rhs(&zero, 0.0, shared, local, &mut sums);
        }
        let zero4 = SVector::zeros();
        for sc in self.soft.factor.iter_mut() {
            sc.forward_rhs(&zero4, 0.0, shared, local, &mut sums);
        }
        let Some((ds, dy)) = reduced.solve(&sums, 0.0, &-r, shared) else {
            return false;
        };
        for (sc, f) in self.point.factor.iter_mut().zip(self.point.f.iter_mut()) {
            sc.back_substitute(ds, &dy, shared, local);
            *f += sc.dx;
        }
        for (sc, f) in self.soft.factor.iter_mut().zip(self.soft.f.iter_mut()) {
            sc.back_substitute(ds, &dy, shared, local);
            *f += sc.dx;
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
    fn pd_stopped<K: Mode>(&mut self, status: Status) -> Status {
        if self.pd.tau > 0.0 && self.pd_primal_point::<K>(self.pd.tau).is_none() {
            self.feasible_forces = false;
        }
        status
    }
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    /// The forces of the friction cones' slacks times `k` (strictly inside the cones) into
    /// `f`, and the local scalars times `k` into `u`.
    fn take_slack_forces(&mut self, k: f64) {
        for i in 0..self.len() {
            let s = self.pd[i].fric.s * k;
            self.f[i] = self.cones[i].force_of_soc(&s);
            self.u[i] = self.pd[i].xu * k;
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
