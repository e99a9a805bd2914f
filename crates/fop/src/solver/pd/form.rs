//! Each objective's conic form for the primal–dual engine.
//!
//! Every objective becomes `minimise cᵀx subject to Σ A_i f_i = −w, h + M x ∈ K`. x holds the
//! forces f_i and one epigraph scalar: σ shared by all contacts (the max objectives) or u_i,
//! one per contact (the sums). Each contact owns its cones, and each involves only its own f_i
//! and scalar:
//!
//! | cone                        | slack h + M x                     | objective            |
//! |-----------------------------|-----------------------------------|----------------------|
//! | friction cone (Q³ / Q⁴)     | (μ f_z, f_x, f_y [, √σ τ])        | all                  |
//! | magnitude cone Q^{D+1}      | (σ, f) or (u, f)                  | max_force, sum_force |
//! | rotated magnitude Q^{D+2}   | (u + 1, 2f, u − 1): u ≥ ‖f‖²      | sum_squares          |
//! | linear row                  | σ − f_z                           | max_normal           |
//! | linear rows                 | max − f_z, f_z − min              | where bounded        |
//!
//! A contact's block of the KKT matrix is MᵀW⁻²M over (f, scalar); [`Form`] adds the
//! objective cone's part of it and describes the cone for the rest of the engine. The
//! friction cone's map is the contact model's (`ContactModel::soc_coords`).

use crate::lane_soc::{V, zeros};
use crate::lanes::F;

use crate::solver::objective::{MaxForce, MaxNormal, Mode, SumForce, SumSquares};

/// Columns of a block's rows for its QR factorisation: up to four forces and the scalar.
pub(crate) const QR_COLS: usize = 5;

/// An objective's cones, for contacts with `D` force components and an objective cone of
/// dimension `NO` (the engine is instantiated with `NO = obj_dim(D)`; 1, unused, when the
/// objective has no second-order cone).
pub(crate) trait Form: Mode {
    /// The epigraph scalar is shared by all contacts (max objectives); otherwise each
    /// contact has its own (sums), eliminated inside its block.
    const EPIGRAPH_SHARED: bool;
    /// Has the objective second-order cone.
    const OBJECTIVE_CONE: bool;
    /// Has the objective linear row σ − f_z ≥ 0 (max_normal).
    const OBJECTIVE_ROW: bool;

    /// Dimension of the objective cone for contacts with `d` force components (1 if none).
    fn objective_dim(d: usize) -> usize;

    /// M_obj (f, scalar): the objective cone's slack without its constant part.
    #[inline(always)]
    fn objective_map<const D: usize, const NO: usize>(_f: &V<D>, _scalar: F) -> V<NO> {
        zeros()
    }

    /// The objective cone's constant part h_obj.
    #[inline(always)]
    fn objective_h<const NO: usize>() -> [f64; NO] {
        [0.0; NO]
    }

    /// Whether h_obj is nonzero.
    const HAS_H: bool = false;

    /// M_objᵀ v: its force part and its scalar part.
    #[inline(always)]
    fn objective_pull_back<const D: usize, const NO: usize>(_v: &V<NO>) -> (V<D>, F) {
        (zeros(), F::zero())
    }

    /// Adds M_objᵀ G M_obj for a symmetric G to a block: its force part `hff`, the coupling
    /// `hfs` with the scalar and the scalar's diagonal `hss`.
    #[inline(always)]
    fn add_objective_block<const D: usize, const NO: usize>(
        _g: &[[F; NO]; NO],
        _hff: &mut [[F; D]; D],
        _hfs: &mut V<D>,
        _hss: &mut F,
    ) {
    }

    /// Row k of M_obj in a QR factorisation's columns: forces at `col_f..`, the scalar at
    /// `col_s`.
    fn objective_row<const D: usize>(_k: usize, _col_f: usize, _col_s: usize) -> [f64; QR_COLS] {
        [0.0; QR_COLS]
    }
}

/// (σ, f): ‖f‖ ≤ σ.
#[inline(always)]
fn magnitude_map<const D: usize, const NO: usize>(f: &V<D>, scalar: F) -> V<NO> {
    let mut u = zeros();
    u[0] = scalar;
    u[1..=D].copy_from_slice(f);
    u
}

#[inline(always)]
fn magnitude_pull_back<const D: usize, const NO: usize>(v: &V<NO>) -> (V<D>, F) {
    (crate::lanes::array(|k| v[1 + k]), v[0])
}

/// M_objᵀ G M_obj for the magnitude map: G's body block, its first column's body, G₀₀.
#[inline(always)]
fn magnitude_block<const D: usize, const NO: usize>(
    g: &[[F; NO]; NO],
    hff: &mut [[F; D]; D],
    hfs: &mut V<D>,
    hss: &mut F,
) {
    for a in 0..D {
        for b in 0..D {
            hff[a][b] += g[1 + a][1 + b];
        }
        hfs[a] += g[1 + a][0];
    }
    *hss += g[0][0];
}

#[inline(always)]
fn magnitude_row(k: usize, col_f: usize, col_s: usize) -> [f64; QR_COLS] {
    let mut r = [0.0; QR_COLS];
    if k == 0 {
        r[col_s] = 1.0;
    } else {
        r[col_f + k - 1] = 1.0;
    }
    r
}

impl Form for MaxForce {
    const EPIGRAPH_SHARED: bool = true;
    const OBJECTIVE_CONE: bool = true;
    const OBJECTIVE_ROW: bool = false;

    fn objective_dim(d: usize) -> usize {
        d + 1
    }

    #[inline(always)]
    fn objective_map<const D: usize, const NO: usize>(f: &V<D>, s: F) -> V<NO> {
        magnitude_map(f, s)
    }

    #[inline(always)]
    fn objective_pull_back<const D: usize, const NO: usize>(v: &V<NO>) -> (V<D>, F) {
        magnitude_pull_back(v)
    }

    #[inline(always)]
    fn add_objective_block<const D: usize, const NO: usize>(
        g: &[[F; NO]; NO],
        hff: &mut [[F; D]; D],
        hfs: &mut V<D>,
        hss: &mut F,
    ) {
        magnitude_block(g, hff, hfs, hss)
    }

    fn objective_row<const D: usize>(k: usize, col_f: usize, col_s: usize) -> [f64; QR_COLS] {
        magnitude_row(k, col_f, col_s)
    }
}

impl Form for SumForce {
    const EPIGRAPH_SHARED: bool = false;
    const OBJECTIVE_CONE: bool = true;
    const OBJECTIVE_ROW: bool = false;

    fn objective_dim(d: usize) -> usize {
        d + 1
    }

    #[inline(always)]
    fn objective_map<const D: usize, const NO: usize>(f: &V<D>, u: F) -> V<NO> {
        magnitude_map(f, u)
    }

    #[inline(always)]
    fn objective_pull_back<const D: usize, const NO: usize>(v: &V<NO>) -> (V<D>, F) {
        magnitude_pull_back(v)
    }

    #[inline(always)]
    fn add_objective_block<const D: usize, const NO: usize>(
        g: &[[F; NO]; NO],
        hff: &mut [[F; D]; D],
        hfs: &mut V<D>,
        hss: &mut F,
    ) {
        magnitude_block(g, hff, hfs, hss)
    }

    fn objective_row<const D: usize>(k: usize, col_f: usize, col_s: usize) -> [f64; QR_COLS] {
        magnitude_row(k, col_f, col_s)
    }
}

/// (u + 1, 2f, u − 1) ∈ Q ⇔ (u + 1)² ≥ 4‖f‖² + (u − 1)² ⇔ u ≥ ‖f‖².
impl Form for SumSquares {
    const EPIGRAPH_SHARED: bool = false;
    const OBJECTIVE_CONE: bool = true;
    const OBJECTIVE_ROW: bool = false;

    fn objective_dim(d: usize) -> usize {
        d + 2
    }

    #[inline(always)]
    fn objective_map<const D: usize, const NO: usize>(f: &V<D>, u: F) -> V<NO> {
        let mut v = zeros();
        v[0] = u;
        for k in 0..D {
            v[1 + k] = 2.0 * f[k];
        }
        v[1 + D] = u;
        v
    }

    const HAS_H: bool = true;

    #[inline(always)]
    fn objective_h<const NO: usize>() -> [f64; NO] {
        let mut h = [0.0; NO];
        h[0] = 1.0;
        h[NO - 1] = -1.0;
        h
    }

    #[inline(always)]
    fn objective_pull_back<const D: usize, const NO: usize>(v: &V<NO>) -> (V<D>, F) {
        (crate::lanes::array(|k| 2.0 * v[1 + k]), v[0] + v[1 + D])
    }

    #[inline(always)]
    fn add_objective_block<const D: usize, const NO: usize>(
        g: &[[F; NO]; NO],
        hff: &mut [[F; D]; D],
        hfs: &mut V<D>,
        hss: &mut F,
    ) {
        let e = 1 + D;
        for a in 0..D {
            for b in 0..D {
                hff[a][b] += 4.0 * g[1 + a][1 + b];
            }
            hfs[a] += 2.0 * (g[1 + a][0] + g[1 + a][e]);
        }
        *hss += g[0][0] + 2.0 * g[0][e] + g[e][e];
    }

    fn objective_row<const D: usize>(k: usize, col_f: usize, col_s: usize) -> [f64; QR_COLS] {
        let mut r = [0.0; QR_COLS];
        if k == 0 || k == D + 1 {
            r[col_s] = 1.0;
        } else {
            r[col_f + k - 1] = 2.0;
        }
        r
    }
}

impl Form for MaxNormal {
    const EPIGRAPH_SHARED: bool = true;
    const OBJECTIVE_CONE: bool = false;
    const OBJECTIVE_ROW: bool = true;

    fn objective_dim(_d: usize) -> usize {
        1
    }
}
