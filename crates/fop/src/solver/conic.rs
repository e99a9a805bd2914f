//! The conic form of each objective, for the primal–dual method.
//!
//! Every objective becomes `minimise cᵀx subject to Σ A_i f_i = −w, h + M x ∈ K`, where x
//! holds the forces f_i and one epigraph scalar σ (shared by all contacts for the max
//! objectives, one per contact for the sums) and c picks the epigraph scalars. Each contact
//! owns its cones, all of which involve only its own f_i and σ:
//!
//! | cone                         | slack h + M x                         | objective          |
//! |------------------------------|---------------------------------------|--------------------|
//! | friction cone (Q³ / Q⁴)      | (μ f_z, f_x, f_y [, √σ τ])            | all                |
//! | magnitude cone Q^{D+1}       | (σ, f)                                | max_force, sum_force |
//! | rotated magnitude Q^{D+2}    | (σ + 1, 2f, σ − 1), i.e. σ ≥ ‖f‖²      | sum_squares        |
//! | linear row                   | σ − f_z                               | max_normal         |
//! | linear rows                  | max − f_z, f_z − min                  | where bounded      |
//!
//! The friction cone's map is the contact model's (`ContactModel::soc_coords`); the
//! objective's second-order cone is described here. It is stored in a fixed 6-vector,
//! (head, f_0 … f_{D−1}, extra, zeros), whose unused coordinates stay exactly zero.

use nalgebra::SVector;

use crate::lane_soc::{V, zeros};
use crate::lanes::F;
use crate::solver::objective::{MaxForce, MaxNormal, SumForce, SumSquares};

/// Dimension of the stored objective cone: head, up to four force components, one extra.
pub(crate) const OBJ_N: usize = 6;

/// An objective's cones.
pub(crate) trait Conic {
    /// The epigraph scalar σ is shared by all contacts (max objectives); otherwise each
    /// contact has its own (sums).
    const SHARED_EPIGRAPH: bool;
    /// Has the objective second-order cone.
    const OBJ_SOC: bool;
    /// Has the objective linear row σ − f_z ≥ 0 (max_normal).
    const OBJ_LP: bool;

    /// Coordinates of the objective cone that are in use for contacts with `d` force
    /// components (the rest of the stored 6-vector stays zero).
    fn obj_dim(_d: usize) -> usize {
        0
    }

    /// M_obj (f, σ): the objective cone's slack without its constant part.
    #[inline(always)]
    fn obj_map<const D: usize>(_f: &SVector<f64, D>, _sigma: f64) -> SVector<f64, OBJ_N> {
        SVector::zeros()
    }

    /// The objective cone's constant part h_obj, for contacts with D force components.
    #[inline(always)]
    fn obj_h<const D: usize>() -> SVector<f64, OBJ_N> {
        SVector::zeros()
    }

    /// [`Conic::obj_map`] lane by lane.
    #[inline(always)]
    fn obj_map_lanes<const D: usize>(_f: &V<D>, _sigma: F) -> V<OBJ_N> {
        zeros()
    }

    /// M_objᵀ v lane by lane, split into its force part and its σ part.
    #[inline(always)]
    fn obj_pull_back_lanes<const D: usize>(_v: &V<OBJ_N>) -> (V<D>, F) {
        (zeros(), F::zero())
    }
}

/// (σ, f): ‖f‖ ≤ σ.
#[inline(always)]
fn magnitude_map<const D: usize>(f: &SVector<f64, D>, sigma: f64) -> SVector<f64, OBJ_N> {
    let mut u = SVector::zeros();
    u[0] = sigma;
    for k in 0..D {
        u[1 + k] = f[k];
    }
    u
}

#[inline(always)]
fn magnitude_map_lanes<const D: usize>(f: &V<D>, sigma: F) -> V<OBJ_N> {
    let mut u = zeros();
    u[0] = sigma;
    u[1..=D].copy_from_slice(f);
    u
}

#[inline(always)]
fn magnitude_pull_back_lanes<const D: usize>(v: &V<OBJ_N>) -> (V<D>, F) {
    (std::array::from_fn(|k| v[1 + k]), v[0])
}

impl Conic for MaxForce {
    const SHARED_EPIGRAPH: bool = true;
    const OBJ_SOC: bool = true;
    const OBJ_LP: bool = false;

    fn obj_dim(d: usize) -> usize {
        d + 1
    }

    #[inline(always)]
    fn obj_map<const D: usize>(f: &SVector<f64, D>, sigma: f64) -> SVector<f64, OBJ_N> {
        magnitude_map(f, sigma)
    }

    #[inline(always)]
    fn obj_map_lanes<const D: usize>(f: &V<D>, sigma: F) -> V<OBJ_N> {
        magnitude_map_lanes(f, sigma)
    }

    #[inline(always)]
    fn obj_pull_back_lanes<const D: usize>(v: &V<OBJ_N>) -> (V<D>, F) {
        magnitude_pull_back_lanes(v)
    }
}

impl Conic for SumForce {
    const SHARED_EPIGRAPH: bool = false;
    const OBJ_SOC: bool = true;
    const OBJ_LP: bool = false;

    fn obj_dim(d: usize) -> usize {
        d + 1
    }

    #[inline(always)]
    fn obj_map<const D: usize>(f: &SVector<f64, D>, sigma: f64) -> SVector<f64, OBJ_N> {
        magnitude_map(f, sigma)
    }

    #[inline(always)]
    fn obj_map_lanes<const D: usize>(f: &V<D>, sigma: F) -> V<OBJ_N> {
        magnitude_map_lanes(f, sigma)
    }

    #[inline(always)]
    fn obj_pull_back_lanes<const D: usize>(v: &V<OBJ_N>) -> (V<D>, F) {
        magnitude_pull_back_lanes(v)
    }
}

/// (σ + 1, 2f, σ − 1) ∈ Q ⇔ (σ + 1)² ≥ 4‖f‖² + (σ − 1)² ⇔ σ ≥ ‖f‖².
impl Conic for SumSquares {
    const SHARED_EPIGRAPH: bool = false;
    const OBJ_SOC: bool = true;
    const OBJ_LP: bool = false;

    fn obj_dim(d: usize) -> usize {
        d + 2
    }

    #[inline(always)]
    fn obj_map<const D: usize>(f: &SVector<f64, D>, sigma: f64) -> SVector<f64, OBJ_N> {
        let mut u = SVector::zeros();
        u[0] = sigma;
        for k in 0..D {
            u[1 + k] = 2.0 * f[k];
        }
        u[1 + D] = sigma;
        u
    }

    #[inline(always)]
    fn obj_h<const D: usize>() -> SVector<f64, OBJ_N> {
        let mut h = SVector::zeros();
        h[0] = 1.0;
        h[1 + D] = -1.0;
        h
    }

    #[inline(always)]
    fn obj_map_lanes<const D: usize>(f: &V<D>, sigma: F) -> V<OBJ_N> {
        let mut u = zeros();
        u[0] = sigma;
        for k in 0..D {
            u[1 + k] = 2.0 * f[k];
        }
        u[1 + D] = sigma;
        u
    }

    #[inline(always)]
    fn obj_pull_back_lanes<const D: usize>(v: &V<OBJ_N>) -> (V<D>, F) {
        (std::array::from_fn(|k| 2.0 * v[1 + k]), v[0] + v[1 + D])
    }
}

impl Conic for MaxNormal {
    const SHARED_EPIGRAPH: bool = true;
    const OBJ_SOC: bool = false;
    const OBJ_LP: bool = true;
}
