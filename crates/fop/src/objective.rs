//! Barrier subproblems: phase I and the four objectives, as per-contact derivative blocks.
//!
//! Every subproblem is `minimise t·c(x) + φ(x) subject to Σ A_i f_i + w = 0` over the contact
//! forces f_i ∈ R^D, at most one *shared* scalar s (F for the max objectives, the phase I
//! slack) and at most one *local* scalar u_i per contact (the epigraph of ‖f_i‖ for
//! `sum_force`). φ always contains the cone barrier −log(f_iᵀPf_i) and the normal-force bound
//! barriers −log(max − f_z), −log(f_z − min); each [`Mode`] adds its own terms:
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

use crate::model::{ContactModel, NORMAL};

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
        }
    }
}

/// The per-contact constants a block needs besides its cone.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bounds {
    /// Upper bound on f_z (internal units), +∞ if none.
    pub max: f64,
    /// Lower bound on f_z (internal units), −∞ if none.
    pub min: f64,
}

impl Bounds {
    /// Barrier parameter contributed by the bounds.
    pub fn theta(&self) -> f64 {
        (self.max.is_finite() as u8 + self.min.is_finite() as u8) as f64
    }
}

/// Adds the cone barrier at `fc` (the possibly shifted force) to `d`.
#[inline(always)]
fn add_cone<C: ContactModel<D>, const D: usize>(
    cone: &C,
    fc: &SVector<f64, D>,
    d: &mut BlockDerivs<D>,
) {
    let p = cone.quad();
    let pf = p.component_mul(fc);
    let c = pf.dot(fc);
    let ic = 1.0 / c;
    d.g -= pf * (2.0 * ic);
    let k = 4.0 * ic * ic;
    for j in 0..D {
        for i in 0..D {
            d.h[(i, j)] += k * pf[i] * pf[j];
        }
        d.h[(j, j)] -= 2.0 * p[j] * ic;
    }
}

/// One barrier subproblem: what it adds to each contact block and to the shared scalar.
pub(crate) trait Mode {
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

    /// This block's part of t·c + φ at a point inside the domain.
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        bounds: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        s: f64,
        t: f64,
    ) -> f64;

    /// The shared scalar's own terms of t·c + φ.
    fn shared_value(s: f64, t: f64) -> f64;

    /// Gradient and Hessian of the shared scalar's own terms (t·s and its barriers).
    fn shared_terms(s: f64, t: f64) -> (f64, f64);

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

/// −log of the cone and (shifted) bound slacks.
#[inline(always)]
fn base_value<C: ContactModel<D>, const D: usize>(
    cone: &C,
    b: &Bounds,
    fc: &SVector<f64, D>,
    fz: f64,
    shift: f64,
) -> f64 {
    let mut v = -cone.cone_value(fc).ln();
    if b.max.is_finite() {
        v -= (b.max - fz + shift).ln();
    }
    if b.min.is_finite() {
        v -= (fz - b.min + shift).ln();
    }
    v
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

/// Phase I (§VI-B): minimise s subject to f_i + s e_z ∈ K_i, bounds relaxed by s, s > −1.
pub(crate) struct PhaseOne;

impl Mode for PhaseOne {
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
        add_cone(cone, &fc, &mut d);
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
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        t: f64,
    ) -> f64 {
        let mut fc = *f;
        fc[NORMAL] += s;
        base_value(cone, b, &fc, f[NORMAL], s) + phase1_reg(t) * f.norm_squared()
    }

    #[inline(always)]
    fn shared_value(s: f64, t: f64) -> f64 {
        t * s - (s + 1.0).ln()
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

/// `max_force`: minimise F subject to ‖f_i‖ ≤ F (§IV).
pub(crate) struct MaxForce;

impl Mode for MaxForce {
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
        add_cone(cone, f, &mut d);
        add_bounds(b, f[NORMAL], &mut d);
        let (g, h, q, gs, hss) = epigraph(f, s);
        d.g += g;
        d.h += h;
        d.q = q;
        d.gs = gs;
        d.hss = hss;
        d
    }

    #[inline(always)]
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        _t: f64,
    ) -> f64 {
        base_value(cone, b, f, f[NORMAL], 0.0) - (s * s - f.norm_squared()).ln()
    }

    #[inline(always)]
    fn shared_value(s: f64, t: f64) -> f64 {
        t * s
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

/// `max_normal`: minimise F subject to f_z,i ≤ F (§IX-A).
pub(crate) struct MaxNormal;

impl Mode for MaxNormal {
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
        add_cone(cone, f, &mut d);
        add_bounds(b, f[NORMAL], &mut d);
        // −log(F − f_z)
        let m = 1.0 / (s - f[NORMAL]);
        d.g[NORMAL] += m;
        d.h[(NORMAL, NORMAL)] += m * m;
        d.q[NORMAL] = -m * m;
        d.gs = -m;
        d.hss = m * m;
        d
    }

    #[inline(always)]
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        s: f64,
        _t: f64,
    ) -> f64 {
        base_value(cone, b, f, f[NORMAL], 0.0) - (s - f[NORMAL]).ln()
    }

    #[inline(always)]
    fn shared_value(s: f64, t: f64) -> f64 {
        t * s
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

/// `sum_force`: minimise Σ u_i subject to ‖f_i‖ ≤ u_i (§IX-A).
pub(crate) struct SumForce;

impl Mode for SumForce {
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
        add_cone(cone, f, &mut d);
        add_bounds(b, f[NORMAL], &mut d);
        let (g, h, q, gu, huu) = epigraph(f, u);
        d.g += g;
        d.h += h;
        d.hfu = q;
        d.gu = gu + t;
        d.huu = huu;
        d
    }

    #[inline(always)]
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        u: f64,
        _s: f64,
        t: f64,
    ) -> f64 {
        base_value(cone, b, f, f[NORMAL], 0.0) - (u * u - f.norm_squared()).ln() + t * u
    }

    #[inline(always)]
    fn shared_value(_s: f64, _t: f64) -> f64 {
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

/// `sum_squares`: minimise Σ ‖f_i‖² (§IX-A), smooth, no epigraph variables.
pub(crate) struct SumSquares;

impl Mode for SumSquares {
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
        add_cone(cone, f, &mut d);
        add_bounds(b, f[NORMAL], &mut d);
        d.g += f * (2.0 * t);
        for k in 0..D {
            d.h[(k, k)] += 2.0 * t;
        }
        d
    }

    #[inline(always)]
    fn value<C: ContactModel<D>, const D: usize>(
        cone: &C,
        b: &Bounds,
        f: &SVector<f64, D>,
        _u: f64,
        _s: f64,
        t: f64,
    ) -> f64 {
        base_value(cone, b, f, f[NORMAL], 0.0) + t * f.norm_squared()
    }

    #[inline(always)]
    fn shared_value(_s: f64, _t: f64) -> f64 {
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
