//! A problem's data into a lane: validation (the same errors, in the same order, as
//! `Solver::load`), contact frames, internal rows and units, the chunks' lane of every
//! contact, and the rank check that sends (nearly) rank-deficient grasps elsewhere.
//!
//! Internal rows are the user rows with the torque origin at the contacts' centroid and the
//! torque rows divided by the grasp's length (the one-problem path's frame without its
//! rotation onto the eigenvectors of AAᵀ, which only matters for null directions); internal
//! forces are user forces divided by the force unit S = ‖w‖ (or the largest lower bound).

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use crate::frame::{Frame, centred_contact_matrix, contact_rotation, skew};
use crate::model::Bounds;
use crate::problem::{Contact, Problem, SetupError, validate_contact, validate_wrench};
use crate::solver::pd::{Form, Rules};

use super::{Lane, LaneCone, LaneEngine, LaneKernel};

/// A grasp whose contact Gram matrix AAᵀ (internal rows) has a Cholesky pivot (with
/// symmetric pivoting) below this fraction of its largest diagonal entry is left to the
/// one-problem path. The one-problem path drops directions with eigenvalues below 1e-14 of
/// the largest (`frame.rs`, `RANK_TOL`²); a pivoted Cholesky's smallest pivot is within a
/// small factor of the smallest eigenvalue, so this margin of 10⁵ keeps every such grasp
/// away from the lanes, and the lanes' reduced systems well posed.
const LANE_RANK_PIVOT: f64 = 1e-9;

/// Where a problem goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Loaded {
    /// Into the lane: the next step starts it.
    Lane,
    /// To the one-problem path: (nearly) rank-deficient geometry, or a zero wrench.
    Elsewhere,
}

impl<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> LaneEngine<K, C, Ch, D> {
    /// Loads `problem` (M contacts of this engine's model and objective; `cone(i, c)` gives
    /// contact c's cone) into the empty lane `l` as the caller's problem `index`. Bad input
    /// is the error `Solver::load` gives; nothing is loaded then.
    pub fn load(
        &mut self,
        l: usize,
        index: usize,
        problem: &Problem,
        cone: impl Fn(&Contact) -> C,
    ) -> Result<Loaded, SetupError> {
        debug_assert!(self.lanes[l].index.is_none() && problem.contacts.len() == self.m);
        validate_wrench(&problem.wrench)?;
        let m = self.m;
        let mut centroid = Vector3::zeros();
        for (i, c) in problem.contacts.iter().enumerate() {
            validate_contact(i, c)?;
            self.rot[i][l] = contact_rotation(i, c)?;
            centroid += Vector3::from(c.position);
        }
        let centroid = centroid / m as f64;
        let l2 = problem
            .contacts
            .iter()
            .map(|c| (Vector3::from(c.position) - centroid).norm_squared())
            .sum::<f64>()
            / m as f64;
        let length = Frame::length_scale(&centroid, l2);
        let mut gram = Matrix6::<f64>::zeros();
        let mut bound_scale = 0.0f64;
        for (i, c) in problem.contacts.iter().enumerate() {
            let a: SMatrix<f64, 6, D> = centred_contact_matrix::<D>(
                &self.rot[i][l],
                &Vector3::from(c.position),
                &centroid,
                length,
            );
            gram += a * a.transpose();
            let cone = cone(c);
            self.chunks[i].set_contact(
                l,
                &a,
                &cone,
                c.max_normal.is_some(),
                c.min_normal.is_some(),
            );
            self.cones[i][l] = cone;
            if let Some(min) = c.min_normal {
                bound_scale = bound_scale.max(min);
            }
        }
        let Some(gram_inv) = full_rank_inverse(&gram) else {
            return Ok(Loaded::Elsewhere);
        };
        let pre = row_transform(&centroid, length);
        let w_rows = pre * Vector6::from(problem.wrench);
        let min_bounds = problem.contacts.iter().any(|c| c.min_normal.is_some());
        if w_rows.norm() == 0.0 && !min_bounds {
            // Nothing to resist: the one-problem path answers zero forces with zero dual.
            return Ok(Loaded::Elsewhere);
        }
        let mut s = w_rows.norm().max(bound_scale);
        if !(s > 0.0 && s.is_finite()) {
            s = 1.0;
        }
        for r in 0..6 {
            for q in 0..6 {
                self.gram_inv[r][q].0[l] = gram_inv[(r, q)];
            }
        }
        for (i, c) in problem.contacts.iter().enumerate() {
            self.bounds_user[i][l] = Bounds {
                max: c.max_normal.unwrap_or(f64::INFINITY),
                min: c.min_normal.unwrap_or(f64::NEG_INFINITY),
            };
        }
        self.lanes[l] = Lane {
            index: Some(index),
            pre,
            w_rows,
            ..Lane::default()
        };
        self.set_scale(l, s);
        for ch in self.chunks.iter_mut() {
            ch.refresh();
        }
        Ok(Loaded::Lane)
    }

    /// Sets lane `l`'s force unit to `s` (user units): its internal wrench, bounds, rules
    /// and budget, and marks it for a fresh start (a load, or the restart in the units of
    /// its forces).
    pub(super) fn set_scale(&mut self, l: usize, s: f64) {
        let lane = &mut self.lanes[l];
        lane.scale = s;
        for r in 0..6 {
            self.w[r].0[l] = lane.w_rows[r] / s;
        }
        for i in 0..self.m {
            let user = self.bounds_user[i][l];
            let (max, min) = (user.max / s, user.min / s);
            self.bounds[i][l] = Bounds { max, min };
            self.chunks[i].set_bounds(l, max, min);
        }
        let unit = s.powi(K::DEGREE);
        let st = &self.settings;
        lane.rules = Rules {
            abs_tol: st.abs_tol / unit,
            rel_tol: st.rel_tol,
            upper_target: st.upper_target.map(|u| u / unit),
            lower_target: st.lower_target.map(|v| v / unit),
            budget: st.max_newton_steps.saturating_sub(lane.iterations),
        };
        lane.fresh = true;
        lane.run_iterations = 0;
        lane.mu0 = 1.0;
        lane.refine = false;
        lane.best_bound = 0.0;
        lane.best_dual = Vector6::zeros();
        lane.pending = 0.0;
        self.g.reset_lane(l);
    }
}

/// The row transform P: internal rows = P · user rows, with the torque origin moved to `c`
/// and torque rows divided by `l` (`Frame::new`'s pre-transform).
fn row_transform(c: &Vector3<f64>, l: f64) -> Matrix6<f64> {
    let mut pre = Matrix6::<f64>::identity();
    let sc: Matrix3<f64> = skew(c);
    for i in 0..3 {
        for j in 0..3 {
            pre[(i + 3, j)] = -sc[(i, j)] / l;
        }
        pre[(i + 3, i + 3)] = 1.0 / l;
    }
    pre
}

/// The inverse of the Gram matrix G = AAᵀ if G is safely of full rank: a Cholesky
/// factorisation with symmetric pivoting whose every pivot is above [`LANE_RANK_PIVOT`] of
/// the largest diagonal entry.
fn full_rank_inverse(g: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    let top = (0..6).map(|k| g[(k, k)]).fold(0.0f64, f64::max);
    if !(top > 0.0 && top.is_finite()) {
        return None;
    }
    // Pivoted Cholesky on a copy, only for the pivots.
    let mut a = *g;
    let mut order = [0usize, 1, 2, 3, 4, 5];
    for k in 0..6 {
        let (mut best, mut at) = (f64::NEG_INFINITY, k);
        for (j, &o) in order.iter().enumerate().skip(k) {
            if a[(o, o)] > best {
                best = a[(o, o)];
                at = j;
            }
        }
        order.swap(k, at);
        let p = order[k];
        let d = a[(p, p)];
        if d.is_nan() || d <= LANE_RANK_PIVOT * top {
            return None;
        }
        for &i in &order[k + 1..] {
            let f = a[(i, p)] / d;
            for &j in &order[k + 1..] {
                a[(i, j)] -= f * a[(p, j)];
            }
        }
    }
    g.cholesky().map(|c| c.inverse())
}
