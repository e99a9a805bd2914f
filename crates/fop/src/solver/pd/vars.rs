//! The engine's variables: each chunk of contacts' part of the iterate (x, s, z), its
//! scaling, its blocks of the KKT factor and its parts of this iteration's solves; and the
//! global ones.
//!
//! Contacts are stored [`W`](crate::lanes::W) to a chunk, one per lane (structure of arrays,
//! `lanes.rs`): every per-contact quantity is a lane vector [`F`], a vector of them a
//! [`V`]. Everything an iteration needs of a contact sits in its [`Chunk`], so a walk over
//! the contacts reads each chunk once. D is the number of force components (3 point,
//! 4 soft), NO the objective cone's dimension. Lanes past the last contact hold a contact
//! that touches nothing (A = 0, s = z = e) and are left out of every sum.

use nalgebra::Vector6;

use crate::lane_soc::{LaneFrame, LaneNt, V, unit, zeros};
use crate::lanes::{F, Mask};

/// One second-order cone of a chunk's contacts: the iterates, their scalings and steps.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Soc<const N: usize> {
    /// Primal slack s and dual z, both in int Q.
    pub s: V<N>,
    pub z: V<N>,
    /// Nesterov–Todd scaling of (s, z), the scaled point λ = W z = W⁻¹ s and λ's frame for
    /// step lengths.
    pub nt: LaneNt<N>,
    pub lambda: V<N>,
    pub frame: LaneFrame<N>,
    /// Residual r_z = M x + hτ − s.
    pub rz: V<N>,
    /// The cone right-hand side p of the constant solve and of the current one: the solve
    /// gives dz = W⁻²(p − M dx).
    pub p1: V<N>,
    pub p: V<N>,
    /// dz of the constant solve and of the current one.
    pub dz1: V<N>,
    pub dz: V<N>,
    /// The current step's ξ: W⁻¹ds + W dz = ξ.
    pub xi: V<N>,
    /// The predictor's scaled steps W⁻¹ds and W dz, for the corrector's second-order term.
    pub ds_aff: V<N>,
    pub dz_aff: V<N>,
    /// The step's ds.
    pub ds: V<N>,
}

impl<const N: usize> Default for Soc<N> {
    fn default() -> Self {
        Self {
            s: unit(),
            z: unit(),
            nt: LaneNt::identity(),
            lambda: unit(),
            frame: LaneFrame::identity(),
            rz: zeros(),
            p1: zeros(),
            p: zeros(),
            dz1: zeros(),
            dz: zeros(),
            xi: zeros(),
            ds_aff: zeros(),
            dz_aff: zeros(),
            ds: zeros(),
        }
    }
}

/// Which linear row of a contact: the max_normal objective row σ − f_z, then the normal-force
/// bounds max − f_z and f_z − min.
pub(crate) const ROW_OBJ: usize = 0;
pub(crate) const ROW_UPPER: usize = 1;
pub(crate) const ROW_LOWER: usize = 2;
/// Each row's coefficients of f_z and of the epigraph scalar: h + m_f f_z + m_s·scalar ≥ 0.
pub(crate) const ROW_MF: [f64; 3] = [-1.0, -1.0, 1.0];
pub(crate) const ROW_MS: [f64; 3] = [1.0, 0.0, 0.0];

/// One linear row of a chunk's contacts (a one-dimensional cone, W = √(s/z)). A lane without
/// the row keeps s = z = w = 1 and zero steps, and every term of the row is multiplied by
/// `onf`, so it takes no part in anything.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Row {
    /// Lanes that have the row, 1.0 there (0.0 elsewhere), and whether any lane has it
    /// (else it is skipped altogether).
    pub on: Mask,
    pub onf: F,
    pub any: bool,
    /// The row's constant part (zero where off).
    pub h: F,
    pub s: F,
    pub z: F,
    /// Scaling √(s/z) and scaled point √(sz).
    pub w: F,
    pub lambda: F,
    pub rz: F,
    pub p1: F,
    pub p: F,
    pub dz1: F,
    pub dz: F,
    pub xi: F,
    pub ds_aff: F,
    pub dz_aff: F,
    pub ds: F,
}

impl Default for Row {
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
            p1: F::zero(),
            p: F::zero(),
            dz1: F::zero(),
            dz: F::zero(),
            xi: F::zero(),
            ds_aff: F::zero(),
            dz_aff: F::zero(),
            ds: F::zero(),
        }
    }
}

/// A chunk's blocks of the factorised KKT matrix (see `kkt.rs`); index [a][b] of a matrix is
/// row a, column b.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Block<const D: usize> {
    /// Cholesky factor L of the force block (the local scalar eliminated), lower triangle.
    pub l: [[F; D]; D],
    /// 1 / L's diagonal.
    pub inv_diag: V<D>,
    /// Y = A L⁻ᵀ by columns: y[j][r].
    pub y: [[F; 6]; D],
    /// Shared scalar: L⁻¹ h_fσ and the block's Schur complement h_σσ − ‖L⁻¹h_fσ‖².
    pub zq: V<D>,
    pub schur: F,
    /// Local scalar: its coupling h_fu with the forces, its diagonal h_uu and 1/h_uu.
    pub hfu: V<D>,
    pub huu: F,
    pub inv_huu: F,
}

impl<const D: usize> Default for Block<D> {
    fn default() -> Self {
        let mut l = [[F::zero(); D]; D];
        for (k, row) in l.iter_mut().enumerate() {
            row[k] = F::splat(1.0);
        }
        Self {
            l,
            inv_diag: [F::splat(1.0); D],
            y: [[F::zero(); 6]; D],
            zq: zeros(),
            schur: F::zero(),
            hfu: zeros(),
            huu: F::splat(1.0),
            inv_huu: F::splat(1.0),
        }
    }
}

/// A chunk's part of one solve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockSolve<const D: usize> {
    /// The block right-hand side after the forward solve (L⁻¹ b, local scalar eliminated),
    /// and the local scalar's right-hand side b_u.
    pub rho: V<D>,
    pub bu: F,
    /// The blocks' steps.
    pub dx: V<D>,
    pub du: F,
    /// The first-row right-hand side (forces, local scalar), kept for refinement.
    pub q1: V<D>,
    pub q1u: F,
}

impl<const D: usize> Default for BlockSolve<D> {
    fn default() -> Self {
        Self {
            rho: zeros(),
            bu: F::zero(),
            dx: zeros(),
            du: F::zero(),
            q1: zeros(),
            q1u: F::zero(),
        }
    }
}

/// A solve's steps accumulated over rounds of iterative refinement.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Refined<const D: usize, const NO: usize> {
    pub dx: V<D>,
    pub du: F,
    pub dz_fric: V<D>,
    pub dz_obj: V<NO>,
    pub dz_rows: [F; 3],
}

impl<const D: usize, const NO: usize> Default for Refined<D, NO> {
    fn default() -> Self {
        Self {
            dx: zeros(),
            du: F::zero(),
            dz_fric: zeros(),
            dz_obj: zeros(),
            dz_rows: [F::zero(); 3],
        }
    }
}

/// Everything of up to W contacts with D force components and an objective cone of
/// dimension NO.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chunk<const D: usize, const NO: usize> {
    /// Lanes holding a contact (the first `n`).
    pub act: Mask,
    pub n: usize,
    /// The contact matrices in internal rows: a[r][j].
    pub a: [[F; D]; 6],
    /// The friction cone's scale by cone coordinate: u_k = sc_k·f_{SOC_ORDER[k]}.
    pub sc: V<D>,
    /// The iterate's forces and local epigraph scalars (not divided by τ).
    pub x: V<D>,
    pub xu: F,
    pub fric: Soc<D>,
    pub obj: Soc<NO>,
    pub rows: [Row; 3],
    /// Whether any lane has any row.
    pub any_row: bool,
    /// Dual residual r_x: force part and local-scalar part.
    pub rx: V<D>,
    pub rxu: F,
    pub block: Block<D>,
    /// The constant solve (the coefficient of dτ) and the current one.
    pub sol1: BlockSolve<D>,
    pub sol: BlockSolve<D>,
    /// Steps accumulated over iterative refinement.
    pub acc: Refined<D, NO>,
}

impl<const D: usize, const NO: usize> Default for Chunk<D, NO> {
    fn default() -> Self {
        Self {
            act: Mask::default(),
            n: 0,
            a: [[F::zero(); D]; 6],
            sc: [F::splat(1.0); D],
            x: zeros(),
            xu: F::zero(),
            fric: Soc::default(),
            obj: Soc::default(),
            rows: [Row::default(); 3],
            any_row: false,
            rx: zeros(),
            rxu: F::zero(),
            block: Block::default(),
            sol1: BlockSolve::default(),
            sol: BlockSolve::default(),
            acc: Refined::default(),
        }
    }
}

/// The embedding's global variables (the shared σ, y, τ, κ) and the constant solve's steps.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Globals {
    pub y: Vector6<f64>,
    pub sigma: f64,
    pub tau: f64,
    pub kappa: f64,
    /// The constant solve's steps of y and σ.
    pub y1: Vector6<f64>,
    pub sigma1: f64,
}

impl Default for Globals {
    fn default() -> Self {
        Self {
            y: Vector6::zeros(),
            sigma: 0.0,
            tau: 1.0,
            kappa: 1.0,
            y1: Vector6::zeros(),
            sigma1: 0.0,
        }
    }
}
