//! Contact frames and the internal (scaled, rotated) coordinates the solver works in.
//!
//! Internally the equilibrium rows are transformed by a fixed 6×6 matrix T: the torque origin
//! moves to the contacts' centroid c, torque rows are divided by the grasp's length scale L,
//! and the rows are rotated onto the eigenvectors of AAᵀ, so that AAᵀ is diagonal and any
//! null directions (two-point grasps, collinear contacts) are explicit zero rows. Forces are
//! divided by a force scale S. None of this changes the problem: v_user = Tᵀ v_internal.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVD, SymmetricEigen, Vector3, Vector6};

use crate::problem::{Contact, Field, SetupError};

/// Relative singular value below which a direction of AAᵀ counts as a null direction.
pub(crate) const RANK_TOL: f64 = 1e-7;
/// The rank tolerance of a grasp whose near-null directions (singular values between this and
/// [`RANK_TOL`] of the largest) are kept: such a direction is dropped only when the wrench's
/// component in it comes with an exact certificate of infeasibility, else the solve keeps it
/// (`Solver::run_mode`). A few times the eigensolver's roundoff (about 1e-16 of the largest
/// eigenvalue): directions below it are null to working precision.
pub(crate) const RANK_TOL_STRICT: f64 = 3e-8;

/// The rank tolerance of a frame built from the singular values of the contact matrix itself
/// ([`Frame::from_triangle`]) rather than the eigenvalues of its Gram matrix, which resolves
/// singular values down to roundoff of the largest (about 1e-16) instead of its square root:
/// nearly coincident contacts have directions with singular values of 1e-9 of the largest,
/// which the Gram matrix cannot tell from null.
pub(crate) const RANK_TOL_ROUNDOFF: f64 = 1e-14;

/// The rank tolerance to retry with when a null direction's certificate fails at
/// `rank_tol`: [`RANK_TOL`], then [`RANK_TOL_STRICT`], then [`RANK_TOL_ROUNDOFF`]; after
/// that, none.
pub(crate) fn stricter_rank_tol(rank_tol: f64) -> Option<f64> {
    if rank_tol > RANK_TOL_STRICT {
        Some(RANK_TOL_STRICT)
    } else if rank_tol > RANK_TOL_ROUNDOFF {
        Some(RANK_TOL_ROUNDOFF)
    } else {
        None
    }
}

/// The contact's rotation R = [x, y = n × x, n] (columns) from normal and optional tangent.
pub(crate) fn contact_rotation(i: usize, c: &Contact) -> Result<Matrix3<f64>, SetupError> {
    let n = Vector3::from(c.normal);
    let n = n / n.norm();
    let e = tangent_seed(&n, c);
    let proj = e - n * n.dot(&e);
    let pn = proj.norm();
    if c.tangent.is_some() && (e.norm() == 0.0 || pn <= 1e-9 * e.norm()) {
        return Err(SetupError::contact(
            i,
            Field::Tangent,
            "must not be zero or parallel to the normal",
        ));
    }
    let x = proj / pn;
    let y = n.cross(&x);
    Ok(Matrix3::from_columns(&[x, y, n]))
}

/// The vector the frame's x axis is the projection of (onto the plane orthogonal to the unit
/// normal `n`): the contact's tangent if given, else the coordinate axis least aligned with
/// n (deterministic; the first of equals). Kept for derivatives of the frame.
pub(crate) fn tangent_seed(n: &Vector3<f64>, c: &Contact) -> Vector3<f64> {
    match c.tangent {
        Some(t) => Vector3::from(t),
        None => {
            let k = (0..3)
                .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
                .unwrap_or(0);
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            e
        }
    }
}

/// Skew-symmetric [p]× with [p]× v = p × v.
pub(crate) fn skew(p: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -p[2], p[1], p[2], 0.0, -p[0], -p[1], p[0], 0.0)
}

/// User-frame contact matrix columns: [R; [p]×R] and, for soft contacts, (0; n̂).
pub(crate) fn contact_matrix<const D: usize>(
    r: &Matrix3<f64>,
    p: &Vector3<f64>,
) -> SMatrix<f64, 6, D> {
    let mut a = SMatrix::<f64, 6, D>::zeros();
    let pr = skew(p) * r;
    for j in 0..3 {
        for i in 0..3 {
            a[(i, j)] = r[(i, j)];
            a[(i + 3, j)] = pr[(i, j)];
        }
    }
    if D == 4 {
        for i in 0..3 {
            a[(i + 3, 3)] = r[(i, 2)];
        }
    }
    a
}

/// The contact matrix about `c` with torque rows divided by `l`: [R; [p − c]×R / L] and, for
/// soft contacts, (0; n̂/L). Equal to the pre-transform of T applied to [`contact_matrix`],
/// without its cancellation.
pub(crate) fn centred_contact_matrix<const D: usize>(
    r: &Matrix3<f64>,
    p: &Vector3<f64>,
    c: &Vector3<f64>,
    l: f64,
) -> SMatrix<f64, 6, D> {
    let mut a = contact_matrix::<D>(r, &(p - c));
    for i in 3..6 {
        for j in 0..D {
            a[(i, j)] /= l;
        }
    }
    a
}

/// The internal coordinates of one grasp geometry.
#[derive(Clone, Debug)]
pub(crate) struct Frame {
    /// Row transform: internal rows = T · user rows.
    pub t: Matrix6<f64>,
    /// T⁻ᵀ: maps a dual vector written in user rows (Tᵀv) back to internal rows.
    pub t_inv_transpose: Matrix6<f64>,
    /// Eigenvalues of the internal AAᵀ (diagonal), zero on null directions.
    pub lambda: Vector6<f64>,
    /// 1 on null directions, 0 elsewhere (added to the reduced Newton matrix).
    pub null_mask: Vector6<f64>,
    /// Number of independent equilibrium rows.
    pub rank: usize,
    /// The rank tolerance the frame was built with ([`RANK_TOL`] or [`RANK_TOL_STRICT`]).
    pub rank_tol: f64,
}

impl Frame {
    /// The grasp's length scale L from the contacts' centroid `c` and their mean squared
    /// distance from it `l2_mean` (1 when the contacts coincide).
    pub fn length_scale(c: &Vector3<f64>, l2_mean: f64) -> f64 {
        let scale = 1.0 + c.norm();
        if l2_mean.sqrt() > 1e-12 * scale {
            l2_mean.sqrt()
        } else {
            1.0
        }
    }

    /// Builds T from the contacts' centroid `c`, the length scale `l` and the Gram matrix
    /// Σ Ã_i Ã_iᵀ of the contact matrices taken about c with torque rows divided by L
    /// ([`centred_contact_matrix`]). (Forming the Gram about the global origin first and
    /// transforming it afterwards would cancel: a null direction's eigenvalue, exactly zero,
    /// then comes out at 1e-14 of the largest for contacts 5 cm from the origin and 5 mm
    /// apart, and the grasp is taken for full rank.)
    /// Directions whose singular value is at most `rank_tol` of the largest are null.
    pub fn new(c: &Vector3<f64>, l: f64, gram: &Matrix6<f64>, rank_tol: f64) -> Self {
        let gram = (gram + gram.transpose()) * 0.5;
        let eig = SymmetricEigen::new(gram);
        Self::from_eigen(c, l, &eig.eigenvalues, &eig.eigenvectors, rank_tol)
    }

    /// [`Frame::new`] from an upper triangle R with RᵀR = Σ Ã_i Ã_iᵀ
    /// (Givens rotations of the columns of the centred contact matrices): the eigenvalues are
    /// the squares of R's singular values, computed without forming the Gram matrix, so that
    /// singular values down to roundoff of the largest keep their accuracy. The eigenvectors
    /// are R's right singular vectors.
    pub fn from_triangle(c: &Vector3<f64>, l: f64, r: &Matrix6<f64>, rank_tol: f64) -> Self {
        let svd = SVD::new(*r, false, true);
        let v_t = svd.v_t.unwrap_or_else(Matrix6::identity);
        let eigenvalues = svd.singular_values.map(|s| s * s);
        Self::from_eigen(c, l, &eigenvalues, &v_t.transpose(), rank_tol)
    }

    /// The frame from the Gram matrix's eigenvalues and (column) eigenvectors.
    fn from_eigen(
        c: &Vector3<f64>,
        l: f64,
        eigenvalues: &Vector6<f64>,
        eigenvectors: &Matrix6<f64>,
        rank_tol: f64,
    ) -> Self {
        // Shift torque origin to c, then divide torque rows by L.
        let mut pre = Matrix6::<f64>::identity();
        let sc = skew(c);
        for i in 0..3 {
            for j in 0..3 {
                pre[(i + 3, j)] = -sc[(i, j)] / l;
            }
            pre[(i + 3, i + 3)] = 1.0 / l;
        }
        let mut order = [0usize, 1, 2, 3, 4, 5];
        order.sort_by(|&a, &b| eigenvalues[b].total_cmp(&eigenvalues[a]));
        let top = eigenvalues[order[0]].max(0.0);
        let mut u = Matrix6::<f64>::zeros();
        let mut lambda = Vector6::zeros();
        let mut null_mask = Vector6::zeros();
        let mut rank = 0;
        for (k, &o) in order.iter().enumerate() {
            u.set_column(k, &eigenvectors.column(o));
            let ev = eigenvalues[o];
            if top > 0.0 && ev > rank_tol * rank_tol * top {
                lambda[k] = ev;
                rank += 1;
            } else {
                null_mask[k] = 1.0;
            }
        }
        let t = u.transpose() * pre;
        // T = Uᵀ·P with U orthogonal and P unit lower block-triangular (scaled): invertible.
        let t_inv_transpose = t
            .try_inverse()
            .map_or_else(Matrix6::identity, |inv| inv.transpose());
        Self {
            t,
            t_inv_transpose,
            lambda,
            null_mask,
            rank,
            rank_tol,
        }
    }
}
