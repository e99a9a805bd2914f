//! Barrier subproblems (§IV, §VI-B, §IX): phase I and the four objectives, as per-contact
//! derivative blocks for the barrier method.
//!
//! Every subproblem is `minimise t·c(x) + φ(x) subject to Σ A_i f_i + w = 0` over the contact
//! forces f_i ∈ R^D, at most one *shared* scalar s (F for the max objectives, the phase I
//! slack) and at most one *local* scalar u_i per contact (the epigraph of ‖f_i‖ for
//! `sum_force`). φ always contains the cone barrier −log(f_iᵀPf_i) and the normal-force bound
//! barriers −log(max − f_z), −log(f_z − min); each [`Subproblem`] adds its own terms:
//!
//! | mode        | c(x)        | extra barrier per contact      | ϑ per contact      |
//! |-------------|-------------|--------------------------------|--------------------|
//! | phase I     | s           | cone and bounds shifted by s   | 2 + bounds (+1 total for s > −1) |
//! | max_force   | F           | −log(F² − ‖f_i‖²)               | 4 + bounds         |
//! | max_normal  | F           | −log(F − f_z,i)                | 3 + bounds         |
//! | sum_force   | Σ u_i       | −log(u_i² − ‖f_i‖²)             | 4 + bounds         |
//! | sum_squares | Σ ‖f_i‖²    | none                           | 2 + bounds         |
//!
//! ϑ (the barrier parameter) sums to Θ; the exact subproblem optimum is Θ/t suboptimal.
//! Hessians use ∇²(−log uᵀPu) = −2P/(uᵀPu) + 4(Pu)(Pu)ᵀ/(uᵀPu)².

use nalgebra::{SMatrix, SVector};

use crate::dense::{cholesky_regularised, first_root, forward, linear_root, log_change};
use crate::model::{Bounds, ContactModel, NORMAL};
use crate::solver::objective::{MaxForce, MaxNormal, SumForce, SumSquares};

/// Derivatives of one contact's part of t·c + φ.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockDerivs<const D: usize> {
    /// ∇_f.
    pub g: SVector<f64, D>,
    /// ∇²_ff.
    pub h: SMatrix<f64, D, D>,
    /// ∇²_fs (coupling with the shared scalar).
    pub q: SVector<f64, D>,
    /// ∂/∂s of this contact's terms.
    pub gs: f64,
    /// ∂²/∂s² of this contact's terms.
    pub hss: f64,
    /// ∂/∂u (local scalar).
    pub gu: f64,
    /// ∇²_fu.
    pub hfu: SVector<f64, D>,
    /// ∂²/∂u².
    pub huu: f64,
    /// The cone and bound part of ∇²_ff alone (filled where [`Subproblem::schur`] needs it).
    pub hc: SMatrix<f64, D, D>,
}

impl<const D: usize> BlockDerivs<D> {
    #[inline(always)]
    fn zero() -> Self {
        Self {
            g: SVector::zeros(),
            h: SMatrix::zeros(),
            q: SVector::zeros(),
            gs: 0.0,
            hss: 0.0,
            gu: 0.0,
            hfu: SVector::zeros(),
            huu: 0.0,
            hc: SMatrix::zeros(),
        }
    }
}

/// One barrier subproblem: what it adds to each contact block and to the shared scalar.
pub(crate) trait Subproblem {
    /// Has a shared scalar s (F, or the phase I slack).
    const SHARED: bool;
    /// Has a local scalar u_i per contact.
    const LOCAL: bool;
    /// Barrier parameter per contact from the objective's own terms (cone and bounds excluded).
    const THETA_OBJECTIVE: f64;
    /// Barrier parameter of the shared scalar's own terms.
    const THETA_SHARED: f64;

    /// Is (f, u, s) strictly inside this block's domain?
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        bounds: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        s: f64,
    ) -> bool;

    /// Derivatives of this block's part of t·c + φ.
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        bounds: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        s: f64,
        t: f64,
    ) -> BlockDerivs<D>;

    /// Gradient and Hessian of the shared scalar's own terms (t·s and its barriers).
    fn shared_terms(s: f64, t: f64) -> (f64, f64);

    /// The block Hessian with the local scalar u eliminated, H_ff − h_fu h_fuᵀ/h_uu. The
    /// default subtracts; modes whose local barrier makes that cancel override it.
    #[inline(always)]
    fn local_reduced<const D: usize>(
        d: &BlockDerivs<D>,
        _f: &SVector<f64, D>,
        _u: f64,
    ) -> SMatrix<f64, D, D> {
        d.h - d.hfu * d.hfu.transpose() * (1.0 / d.huu)
    }

    /// This block's contribution to the Schur complement of the shared scalar,
    /// ∂²/∂s² − qᵀH⁻¹q, computed without cancellation; None to use the plain difference.
    #[inline(always)]
    fn schur<const D: usize>(_d: &BlockDerivs<D>, _f: &SVector<f64, D>, _s: f64) -> Option<f64> {
        None
    }

    /// Longest step along (df, du, ds) that stays strictly inside this block's domain.
    #[allow(clippy::too_many_arguments)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        bounds: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        u: f64,
        du: f64,
        s: f64,
        ds: f64,
    ) -> f64;

    /// Longest step the shared scalar's own domain allows.
    fn shared_max_step(s: f64, ds: f64) -> f64;

    /// ψ(x + γdx) − ψ(x) for this block, computed from the slacks' relative changes so that
    /// it stays accurate when ψ itself is huge (large t) and the change is tiny.
    #[allow(clippy::too_many_arguments)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        bounds: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        u: f64,
        du: f64,
        s: f64,
        ds: f64,
        t: f64,
        gamma: f64,
    ) -> f64;

    /// The shared scalar's own part of ψ(x + γdx) − ψ(x).
    fn shared_value_change(s: f64, ds: f64, t: f64, gamma: f64) -> f64;

    /// Is the shared scalar inside its own domain?
    fn shared_interior(s: f64) -> bool;
}

#[inline(always)]
fn bounds_interior(b: &Bounds, fz: f64, shift: f64) -> bool {
    fz < b.max + shift && fz > b.min - shift
}

/// Adds the unshifted bound barriers to a block.
#[inline(always)]
fn add_bounds<const D: usize>(b: &Bounds, fz: f64, d: &mut BlockDerivs<D>) {
    if b.max.is_finite() {
        let m = 1.0 / (b.max - fz);
        d.g[NORMAL] += m;
        d.h[(NORMAL, NORMAL)] += m * m;
    }
    if b.min.is_finite() {
        let m = 1.0 / (fz - b.min);
        d.g[NORMAL] -= m;
        d.h[(NORMAL, NORMAL)] += m * m;
    }
}

/// Adds −log(F² − ‖f‖²) with F the shared (`SHARED`) or local scalar.
#[inline(always)]
fn epigraph<const D: usize>(
    f: &SVector<f64, D>,
    big_f: f64,
) -> (
    SVector<f64, D>,
    SMatrix<f64, D, D>,
    SVector<f64, D>,
    f64,
    f64,
) {
    let nf2 = f.norm_squared();
    let a = 2.0 / (big_f * big_f - nf2);
    let g = f * a;
    let mut h = f * f.transpose() * (a * a);
    for k in 0..D {
        h[(k, k)] += a;
    }
    let q = f * (-a * a * big_f);
    let gs = -a * big_f;
    let hss = 0.5 * a * a * (big_f * big_f + nf2);
    (g, h, q, gs, hss)
}

/// Longest step keeping the (shifted) cone and bounds strictly feasible.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn base_max_step<C: ContactModel<D>, const D: usize>(
    cone: &C,
    b: &Bounds,
    fc: &SVector<f64, D>,
    dfc: &SVector<f64, D>,
    fz: f64,
    dfz: f64,
    shift: f64,
    dshift: f64,
) -> f64 {
    let mut g = cone.max_step(fc, dfc);
    if b.max.is_finite() {
        g = g.min(linear_root(b.max - fz + shift, dshift - dfz));
    }
    if b.min.is_finite() {
        g = g.min(linear_root(fz - b.min + shift, dfz + dshift));
    }
    g
}

/// Longest step keeping F² − ‖f‖² > 0 (the Lorentz cone of the epigraph) with F > 0 (the
/// quadratic is positive in the mirror cone too; see `ContactModel::max_step`).
#[inline(always)]
fn epigraph_max_step<const D: usize>(
    f: &SVector<f64, D>,
    df: &SVector<f64, D>,
    big_f: f64,
    dbig_f: f64,
) -> f64 {
    first_root(
        big_f * big_f - f.norm_squared(),
        big_f * dbig_f - f.dot(df),
        dbig_f * dbig_f - df.norm_squared(),
    )
    .min(linear_root(big_f, dbig_f))
}

/// Change of the (shifted) cone and bound barriers along a step.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn base_change<C: ContactModel<D>, const D: usize>(
    cone: &C,
    b: &Bounds,
    fc: &SVector<f64, D>,
    dfc: &SVector<f64, D>,
    fz: f64,
    dfz: f64,
    shift: f64,
    dshift: f64,
    gamma: f64,
) -> f64 {
    let mut v = cone.barrier_change(fc, dfc, gamma);
    if b.max.is_finite() {
        v += log_change(b.max - fz + shift, dshift - dfz, 0.0, gamma);
    }
    if b.min.is_finite() {
        v += log_change(fz - b.min + shift, dfz + dshift, 0.0, gamma);
    }
    v
}

/// Change of −log(F² − ‖f‖²) along a step.
#[inline(always)]
fn epigraph_change<const D: usize>(
    f: &SVector<f64, D>,
    df: &SVector<f64, D>,
    big_f: f64,
    dbig_f: f64,
    gamma: f64,
) -> f64 {
    log_change(
        big_f * big_f - f.norm_squared(),
        2.0 * (big_f * dbig_f - f.dot(df)),
        dbig_f * dbig_f - df.norm_squared(),
        gamma,
    )
}

/// Change of ‖f‖² along a step.
#[inline(always)]
fn square_change<const D: usize>(f: &SVector<f64, D>, df: &SVector<f64, D>, gamma: f64) -> f64 {
    gamma * (2.0 * f.dot(df) + gamma * df.norm_squared())
}

/// Weight of the phase I regularisation ρ(t)·‖f_i‖², ρ = PHASE1_REG/t.
///
/// Without it the phase I barrier is unbounded below whenever internal forces exist that lie
/// in every cone but not strictly inside all of them (common with two contacts): the iterate
/// drifts to infinite squeezing without lowering s. The term bounds the drift at
/// ‖f‖ ~ sqrt(t/PHASE1_REG) and vanishes relative to the barrier as t grows, so the
/// multipliers still converge to an exact infeasibility certificate.
pub(crate) const PHASE1_REG: f64 = 1e-2;

#[inline(always)]
fn phase1_reg(t: f64) -> f64 {
    PHASE1_REG / t
}

/// The barrier terms of the infeasibility residual (`residual.rs`): each contact's cone, its
/// bounds and the force limit −log(L² − ‖f_i‖²), with L passed as the shared scalar `s`
/// (which this subproblem does not otherwise have). Its objective ½t‖Σ A_i f_i + w‖² couples
/// the contacts through A only and is handled by the residual's own Newton step.
pub(crate) struct ForceLimited;

impl Subproblem for ForceLimited {
    const SHARED: bool = false;
    const LOCAL: bool = false;
    const THETA_OBJECTIVE: f64 = 2.0;
    const THETA_SHARED: f64 = 0.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
    ) -> bool {
        cone.interior(f) && bounds_interior(b, f[NORMAL], 0.0) && f.norm_squared() < s * s
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        _t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        cone.add_barrier(f, &mut d.g, &mut d.h);
        add_bounds(b, f[NORMAL], &mut d);
        let (g, h, _, _, _) = epigraph(f, s);
        d.g += g;
        d.h += h;
        d
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        _ds: f64,
    ) -> f64 {
        base_max_step(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0)
            .min(epigraph_max_step(f, df, s, 0.0))
    }

    #[inline(always)]
    fn shared_max_step(_s: f64, _ds: f64) -> f64 {
        f64::INFINITY
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        _ds: f64,
        _t: f64,
        gamma: f64,
    ) -> f64 {
        base_change(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0, gamma)
            + epigraph_change(f, df, s, 0.0, gamma)
    }

    #[inline(always)]
    fn shared_value_change(_s: f64, _ds: f64, _t: f64, _gamma: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn shared_terms(_s: f64, _t: f64) -> (f64, f64) {
        (0.0, 0.0)
    }

    #[inline(always)]
    fn shared_interior(_s: f64) -> bool {
        true
    }
}

/// Phase I (§VI-B): minimise s subject to f_i + s e_z ∈ K_i, bounds relaxed by s, s > −1.
pub(crate) struct PhaseOne;

impl Subproblem for PhaseOne {
    const SHARED: bool = true;
    const LOCAL: bool = false;
    const THETA_OBJECTIVE: f64 = 0.0;
    const THETA_SHARED: f64 = 1.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
    ) -> bool {
        let mut fc = *f;
        fc[NORMAL] += s;
        cone.interior(&fc) && bounds_interior(b, f[NORMAL], s)
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        let mut fc = *f;
        fc[NORMAL] += s;
        cone.add_barrier(&fc, &mut d.g, &mut d.h);
        // ∂/∂s of the shifted cone barrier is its ∂/∂f_z.
        d.q = d.h.column(NORMAL).into_owned();
        d.gs = d.g[NORMAL];
        d.hss = d.h[(NORMAL, NORMAL)];
        let reg = phase1_reg(t);
        d.g += f * (2.0 * reg);
        for k in 0..D {
            d.h[(k, k)] += 2.0 * reg;
        }
        let fz = f[NORMAL];
        if b.max.is_finite() {
            // −log(max − f_z + s)
            let m = 1.0 / (b.max - fz + s);
            d.g[NORMAL] += m;
            d.gs -= m;
            d.h[(NORMAL, NORMAL)] += m * m;
            d.q[NORMAL] -= m * m;
            d.hss += m * m;
        }
        if b.min.is_finite() {
            // −log(f_z − min + s)
            let m = 1.0 / (fz - b.min + s);
            d.g[NORMAL] -= m;
            d.gs -= m;
            d.h[(NORMAL, NORMAL)] += m * m;
            d.q[NORMAL] += m * m;
            d.hss += m * m;
        }
        d
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
    ) -> f64 {
        let mut fc = *f;
        fc[NORMAL] += s;
        let mut dfc = *df;
        dfc[NORMAL] += ds;
        base_max_step(cone, b, &fc, &dfc, f[NORMAL], df[NORMAL], s, ds)
    }

    #[inline(always)]
    fn shared_max_step(s: f64, ds: f64) -> f64 {
        linear_root(s + 1.0, ds)
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
        t: f64,
        gamma: f64,
    ) -> f64 {
        let mut fc = *f;
        fc[NORMAL] += s;
        let mut dfc = *df;
        dfc[NORMAL] += ds;
        base_change(cone, b, &fc, &dfc, f[NORMAL], df[NORMAL], s, ds, gamma)
            + phase1_reg(t) * square_change(f, df, gamma)
    }

    #[inline(always)]
    fn shared_value_change(s: f64, ds: f64, t: f64, gamma: f64) -> f64 {
        t * gamma * ds + log_change(s + 1.0, ds, 0.0, gamma)
    }

    #[inline(always)]
    fn shared_terms(s: f64, t: f64) -> (f64, f64) {
        let m = 1.0 / (s + 1.0);
        (t - m, m * m)
    }

    #[inline(always)]
    fn shared_interior(s: f64) -> bool {
        s > -1.0
    }
}

impl Subproblem for MaxForce {
    const SHARED: bool = true;
    const LOCAL: bool = false;
    const THETA_OBJECTIVE: f64 = 2.0;
    const THETA_SHARED: f64 = 0.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
    ) -> bool {
        cone.interior(f) && bounds_interior(b, f[NORMAL], 0.0) && f.norm_squared() < s * s
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        _t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        cone.add_barrier(f, &mut d.g, &mut d.h);
        add_bounds(b, f[NORMAL], &mut d);
        d.hc = d.h;
        let (g, h, q, gs, hss) = epigraph(f, s);
        d.g += g;
        d.h += h;
        d.q = q;
        d.gs = gs;
        d.hss = hss;
        d
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
    ) -> f64 {
        base_max_step(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0)
            .min(epigraph_max_step(f, df, s, ds))
    }

    #[inline(always)]
    fn shared_max_step(_s: f64, _ds: f64) -> f64 {
        f64::INFINITY
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
        _t: f64,
        gamma: f64,
    ) -> f64 {
        base_change(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0, gamma)
            + epigraph_change(f, df, s, ds, gamma)
    }

    #[inline(always)]
    fn shared_value_change(_s: f64, ds: f64, t: f64, gamma: f64) -> f64 {
        t * gamma * ds
    }

    /// At an active contact F ≈ ‖f‖ and ∂²/∂F² ≈ qᵀH⁻¹q ≈ t²F², so their difference
    /// cancels catastrophically at high accuracy. With a = 2/(F² − ‖f‖²), H₀ = H_c + aI
    /// (H_c the cone and bound Hessian), φ = fᵀH₀⁻¹f and ψ = fᵀH₀⁻¹H_c f ≥ 0,
    /// Sherman–Morrison gives the same quantity as a(1 + aψ)/(1 + a²φ): no subtraction.
    #[inline(always)]
    fn schur<const D: usize>(d: &BlockDerivs<D>, f: &SVector<f64, D>, s: f64) -> Option<f64> {
        let a = 2.0 / (s * s - f.norm_squared());
        let mut h0 = d.hc;
        for k in 0..D {
            h0[(k, k)] += a;
        }
        let l = cholesky_regularised(&h0)?;
        let mut x = SMatrix::<f64, D, 1>::from(*f);
        forward(&l, &mut x);
        let mut y = SMatrix::<f64, D, 1>::from(d.hc * f);
        forward(&l, &mut y);
        let phi = x.norm_squared();
        let psi = x.dot(&y).max(0.0);
        Some(a * (1.0 + a * psi) / (1.0 + a * a * phi))
    }

    #[inline(always)]
    fn shared_terms(_s: f64, t: f64) -> (f64, f64) {
        (t, 0.0)
    }

    #[inline(always)]
    fn shared_interior(s: f64) -> bool {
        s > 0.0
    }
}

impl Subproblem for MaxNormal {
    const SHARED: bool = true;
    const LOCAL: bool = false;
    const THETA_OBJECTIVE: f64 = 1.0;
    const THETA_SHARED: f64 = 0.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
    ) -> bool {
        cone.interior(f) && bounds_interior(b, f[NORMAL], 0.0) && f[NORMAL] < s
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        _t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        cone.add_barrier(f, &mut d.g, &mut d.h);
        add_bounds(b, f[NORMAL], &mut d);
        d.hc = d.h;
        // −log(F − f_z)
        let m = 1.0 / (s - f[NORMAL]);
        d.g[NORMAL] += m;
        d.h[(NORMAL, NORMAL)] += m * m;
        d.q[NORMAL] = -m * m;
        d.gs = -m;
        d.hss = m * m;
        d
    }

    /// With m = 1/(F − f_z), ∂²/∂F² = m² and qᵀH⁻¹q = m⁴(H⁻¹)_zz nearly cancel at an active
    /// contact. With H = H_c + m² e_z e_zᵀ and ρ = (H_c⁻¹)_zz, Sherman–Morrison gives the
    /// difference as m²/(1 + m²ρ): no subtraction.
    #[inline(always)]
    fn schur<const D: usize>(d: &BlockDerivs<D>, f: &SVector<f64, D>, s: f64) -> Option<f64> {
        let m = 1.0 / (s - f[NORMAL]);
        let l = cholesky_regularised(&d.hc)?;
        let mut e = SMatrix::<f64, D, 1>::zeros();
        e[NORMAL] = 1.0;
        forward(&l, &mut e);
        let rho = e.norm_squared();
        Some(m * m / (1.0 + m * m * rho))
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
    ) -> f64 {
        base_max_step(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0)
            .min(linear_root(s - f[NORMAL], ds - df[NORMAL]))
    }

    #[inline(always)]
    fn shared_max_step(_s: f64, _ds: f64) -> f64 {
        f64::INFINITY
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        s: f64,
        ds: f64,
        _t: f64,
        gamma: f64,
    ) -> f64 {
        base_change(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0, gamma)
            + log_change(s - f[NORMAL], ds - df[NORMAL], 0.0, gamma)
    }

    #[inline(always)]
    fn shared_value_change(_s: f64, ds: f64, t: f64, gamma: f64) -> f64 {
        t * gamma * ds
    }

    #[inline(always)]
    fn shared_terms(_s: f64, t: f64) -> (f64, f64) {
        (t, 0.0)
    }

    #[inline(always)]
    fn shared_interior(_s: f64) -> bool {
        true
    }
}

impl Subproblem for SumForce {
    const SHARED: bool = false;
    const LOCAL: bool = true;
    const THETA_OBJECTIVE: f64 = 2.0;
    const THETA_SHARED: f64 = 0.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        _s: f64,
    ) -> bool {
        cone.interior(f)
            && bounds_interior(b, f[NORMAL], 0.0)
            && f.norm_squared() < u * u
            && u > 0.0
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        _s: f64,
        t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        cone.add_barrier(f, &mut d.g, &mut d.h);
        add_bounds(b, f[NORMAL], &mut d);
        d.hc = d.h;
        let (g, h, q, gu, huu) = epigraph(f, u);
        d.g += g;
        d.h += h;
        d.hfu = q;
        d.gu = gu + t;
        d.huu = huu;
        d
    }

    /// For −log(u² − ‖f‖²) the reduced Hessian has the closed form
    /// a(I − f̂f̂ᵀ) + 2/(u² + ‖f‖²)·f̂f̂ᵀ with a = 2/(u² − ‖f‖²): the subtraction
    /// (a + a²‖f‖²) − a⁴u²‖f‖²/h_uu, whose terms grow like t² near the optimum, never happens.
    #[inline(always)]
    fn local_reduced<const D: usize>(
        d: &BlockDerivs<D>,
        f: &SVector<f64, D>,
        u: f64,
    ) -> SMatrix<f64, D, D> {
        let nf2 = f.norm_squared();
        let a = 2.0 / (u * u - nf2);
        let along = 2.0 / (u * u + nf2);
        let mut h = d.hc;
        for k in 0..D {
            h[(k, k)] += a;
        }
        if nf2 > 0.0 {
            h += f * f.transpose() * ((along - a) / nf2);
        }
        h
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        u: f64,
        du: f64,
        _s: f64,
        _ds: f64,
    ) -> f64 {
        base_max_step(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0)
            .min(epigraph_max_step(f, df, u, du))
    }

    #[inline(always)]
    fn shared_max_step(_s: f64, _ds: f64) -> f64 {
        f64::INFINITY
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        u: f64,
        du: f64,
        _s: f64,
        _ds: f64,
        t: f64,
        gamma: f64,
    ) -> f64 {
        base_change(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0, gamma)
            + epigraph_change(f, df, u, du, gamma)
            + t * gamma * du
    }

    #[inline(always)]
    fn shared_value_change(_s: f64, _ds: f64, _t: f64, _gamma: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn shared_terms(_s: f64, _t: f64) -> (f64, f64) {
        (0.0, 1.0)
    }

    #[inline(always)]
    fn shared_interior(_s: f64) -> bool {
        true
    }
}

impl Subproblem for SumSquares {
    const SHARED: bool = false;
    const LOCAL: bool = false;
    const THETA_OBJECTIVE: f64 = 0.0;
    const THETA_SHARED: f64 = 0.0;

    #[inline(always)]
    fn interior<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        _s: f64,
    ) -> bool {
        cone.interior(f) && bounds_interior(b, f[NORMAL], 0.0)
    }

    #[inline(always)]
    fn block<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        _s: f64,
        t: f64,
    ) -> BlockDerivs<D> {
        let mut d = BlockDerivs::zero();
        cone.add_barrier(f, &mut d.g, &mut d.h);
        add_bounds(b, f[NORMAL], &mut d);
        d.g += f * (2.0 * t);
        for k in 0..D {
            d.h[(k, k)] += 2.0 * t;
        }
        d
    }

    #[inline(always)]
    fn max_step<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        _s: f64,
        _ds: f64,
    ) -> f64 {
        base_max_step(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0)
    }

    #[inline(always)]
    fn shared_max_step(_s: f64, _ds: f64) -> f64 {
        f64::INFINITY
    }

    #[inline(always)]
    fn value_change<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        df: &SVector<f64, D>,
        _u: f64,
        _du: f64,
        _s: f64,
        _ds: f64,
        t: f64,
        gamma: f64,
    ) -> f64 {
        base_change(cone, b, f, df, f[NORMAL], df[NORMAL], 0.0, 0.0, gamma)
            + t * square_change(f, df, gamma)
    }

    #[inline(always)]
    fn shared_value_change(_s: f64, _ds: f64, _t: f64, _gamma: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn shared_terms(_s: f64, _t: f64) -> (f64, f64) {
        (0.0, 1.0)
    }

    #[inline(always)]
    fn shared_interior(_s: f64) -> bool {
        true
    }
}
