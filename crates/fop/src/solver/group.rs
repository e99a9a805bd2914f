//! The contacts of one model: their data, their iterates, and the per-contact loops both
//! methods share.
//!
//! A problem holds one group per contact model (point, soft), each monomorphised over its
//! dimension D, so a problem of point contacts only runs the 3×3 loops. All storage is sized
//! at setup; nothing here allocates after [`Group::push`].

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use crate::frame::centred_contact_matrix;
use crate::model::{Bounds, ContactModel, NORMAL};
use crate::solver::newton::{Blocks, RowTriangle};

/// Objective values of the current forces.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Values {
    pub max_norm: f64,
    pub sum_norm: f64,
    pub sum_sq: f64,
    pub max_fz: f64,
}

/// The contacts of one model.
#[derive(Clone, Debug)]
pub(crate) struct Group<C, const D: usize> {
    /// Cone parameters per contact.
    pub cones: Vec<C>,
    /// Normal-force bounds in internal units.
    pub bounds: Vec<Bounds>,
    /// Normal-force bounds in user units (max, min), ±∞ when absent.
    pub bounds_user: Vec<(f64, f64)>,
    /// Contact matrices in the user frame.
    pub a_user: Vec<SMatrix<f64, 6, D>>,
    /// Contact matrices in internal rows (T·A_user, null rows zero).
    pub a: Vec<SMatrix<f64, 6, D>>,
    /// Contact rotations R_i (columns x, y, n).
    pub rot: Vec<Matrix3<f64>>,
    /// Contact positions (user frame).
    pub pos: Vec<Vector3<f64>>,
    /// Length of each contact's normal as the user gave it (gradients with respect to the
    /// normal are for that vector, `crate::gradient`).
    pub normal_len: Vec<f64>,
    /// The vector each frame's x axis is projected from (`frame::tangent_seed`).
    pub seed: Vec<Vector3<f64>>,
    /// Bound multipliers (α_i, β_i) the primal–dual engine ended with (divided by its τ,
    /// internal units), for [`crate::solver::certificate::Multipliers::Stored`].
    pub duals: Vec<(f64, f64)>,
    /// Index of each contact in the user's problem.
    pub index: Vec<usize>,
    /// Current forces (internal units).
    pub f: Vec<SVector<f64, D>>,
    /// Current local epigraph scalars.
    pub u: Vec<f64>,
    /// Forces of the last solution (internal units of that solve), for warm starts.
    pub f_prev: Vec<SVector<f64, D>>,
    /// Local epigraph slack u_i − ‖f_i‖ of the last solution, for warm starts.
    pub u_slack_prev: Vec<f64>,
    /// The contacts' blocks of the Newton system, W to a chunk.
    pub blocks: Blocks<D>,
    /// Each contact's step (dx_i, du_i), gathered from `blocks` after a back substitution.
    pub step: Vec<(SVector<f64, D>, f64)>,
    /// The barrier method's gradient of t·c + φ with respect to f_i and u_i (for the line
    /// search's slope).
    pub grad: Vec<(SVector<f64, D>, f64)>,
}

impl<C: ContactModel<D>, const D: usize> Group<C, D> {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            cones: Vec::with_capacity(n),
            bounds: Vec::with_capacity(n),
            bounds_user: Vec::with_capacity(n),
            a_user: Vec::with_capacity(n),
            a: Vec::with_capacity(n),
            rot: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            normal_len: Vec::with_capacity(n),
            seed: Vec::with_capacity(n),
            duals: Vec::with_capacity(n),
            index: Vec::with_capacity(n),
            f: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            f_prev: Vec::with_capacity(n),
            u_slack_prev: Vec::with_capacity(n),
            blocks: Blocks::default(),
            step: Vec::with_capacity(n),
            grad: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.cones.len()
    }

    /// Removes every contact, keeping the capacity.
    pub fn clear(&mut self) {
        self.cones.clear();
        self.bounds.clear();
        self.bounds_user.clear();
        self.a_user.clear();
        self.a.clear();
        self.rot.clear();
        self.pos.clear();
        self.normal_len.clear();
        self.seed.clear();
        self.duals.clear();
        self.index.clear();
        self.f.clear();
        self.u.clear();
        self.f_prev.clear();
        self.u_slack_prev.clear();
        self.blocks.clear();
        self.step.clear();
        self.grad.clear();
    }

    #[allow(clippy::too_many_arguments)]
    pub fn push(
        &mut self,
        index: usize,
        cone: C,
        rot: Matrix3<f64>,
        pos: Vector3<f64>,
        (normal_len, seed): (f64, Vector3<f64>),
        a_user: SMatrix<f64, 6, D>,
        max: f64,
        min: f64,
    ) {
        self.cones.push(cone);
        self.bounds.push(Bounds { max, min });
        self.bounds_user.push((max, min));
        self.a_user.push(a_user);
        self.a.push(a_user);
        self.rot.push(rot);
        self.pos.push(pos);
        self.normal_len.push(normal_len);
        self.seed.push(seed);
        self.duals.push((0.0, 0.0));
        self.index.push(index);
        self.f.push(SVector::zeros());
        self.u.push(0.0);
        self.f_prev.push(SVector::zeros());
        self.u_slack_prev.push(0.0);
        self.blocks.push();
        self.step.push((SVector::zeros(), 0.0));
        self.grad.push((SVector::zeros(), 0.0));
    }

    /// Σ Ã_i Ã_iᵀ of the contact matrices about `c` with torque rows divided by `l`.
    pub fn gram_centred(&self, c: &Vector3<f64>, l: f64) -> Matrix6<f64> {
        let mut g = Matrix6::zeros();
        for i in 0..self.len() {
            let a = centred_contact_matrix::<D>(&self.rot[i], &self.pos[i], c, l);
            g += a * a.transpose();
        }
        g
    }

    /// Rotates the columns of the contact matrices about `c` (torque rows divided by `l`)
    /// into `tri`: RᵀR is then [`Group::gram_centred`] without forming it.
    pub fn add_centred_columns(&self, c: &Vector3<f64>, l: f64, tri: &mut RowTriangle) {
        for i in 0..self.len() {
            let a = centred_contact_matrix::<D>(&self.rot[i], &self.pos[i], c, l);
            for j in 0..D {
                tri.add(a.column(j).into_owned());
            }
        }
    }

    /// Recomputes internal contact matrices and bounds for row transform `t`, null rows
    /// `null_mask`, force scale `scale`.
    pub fn transform(&mut self, t: &Matrix6<f64>, null_mask: &Vector6<f64>, scale: f64) {
        for i in 0..self.len() {
            let mut a = t * self.a_user[i];
            for r in 0..6 {
                if null_mask[r] != 0.0 {
                    a.row_mut(r).fill(0.0);
                }
            }
            self.a[i] = a;
            self.blocks.set_a(i, &a);
            let (max, min) = self.bounds_user[i];
            self.bounds[i] = Bounds {
                max: max / scale,
                min: min / scale,
            };
        }
    }

    /// Barrier parameter of cones and bounds plus `per_contact` for each contact.
    pub fn theta(&self, per_contact: f64) -> f64 {
        self.bounds
            .iter()
            .map(|b| 2.0 + b.theta() + per_contact)
            .sum()
    }

    /// Least-norm forces f_i = −A_iᵀ Λ⁺ w (AAᵀ = Λ is diagonal internally).
    pub fn set_least_norm(&mut self, lw: &Vector6<f64>) {
        for i in 0..self.len() {
            self.f[i] = -(self.a[i].transpose() * lw);
        }
    }

    /// Sets the step direction towards the least-norm forces −A_iᵀ Λ⁺ w (local scalars fixed).
    pub fn direct_to_least_norm(&mut self, lw: &Vector6<f64>) {
        for i in 0..self.len() {
            self.step[i] = (-(self.a[i].transpose() * lw) - self.f[i], 0.0);
        }
    }

    /// Adds the least-norm correction −A_iᵀ Λ⁺ r to the forces.
    pub fn correct(&mut self, lr: &Vector6<f64>) {
        for i in 0..self.len() {
            self.f[i] -= self.a[i].transpose() * lr;
        }
    }

    /// Σ A_i f_i.
    pub fn af(&self) -> Vector6<f64> {
        let mut s = Vector6::zeros();
        for i in 0..self.len() {
            s += self.a[i] * self.f[i];
        }
        s
    }

    /// Largest phase I infeasibility: max over contacts of the shift s that makes f + s e_z
    /// lie on the cone or a bound (negative when strictly inside everything).
    pub fn phase1_violation(&self) -> f64 {
        let mut v = f64::NEG_INFINITY;
        for i in 0..self.len() {
            let f = &self.f[i];
            let c = &self.cones[i];
            let fz = f[NORMAL];
            v = v.max(c.tangential(f) / c.mu() - fz);
            let b = &self.bounds[i];
            if b.max.is_finite() {
                v = v.max(fz - b.max);
            }
            if b.min.is_finite() {
                v = v.max(b.min - fz);
            }
        }
        v
    }

    /// Pushes forces strictly inside the cone and bounds by raising f_z (and, where an upper
    /// bound forbids that, shrinking the tangential part); returns whether anything moved.
    pub fn push_inside(&mut self, margin: f64, floor: f64) -> bool {
        let mut moved = false;
        for i in 0..self.len() {
            let c = self.cones[i];
            let b = self.bounds[i];
            let f = &mut self.f[i];
            let mut lo = c.tangential(f) / c.mu() * (1.0 + margin) + floor;
            if b.min.is_finite() {
                lo = lo.max(b.min + floor);
            }
            if f[NORMAL] < lo {
                f[NORMAL] = lo;
                moved = true;
            }
            if b.max.is_finite() && f[NORMAL] >= b.max {
                let bottom = if b.min.is_finite() { b.min } else { 0.0 };
                let fz = 0.5 * (bottom + b.max);
                let tan = c.tangential(f);
                let k = if tan > 0.0 {
                    (fz * c.mu() / ((1.0 + margin) * tan)).min(1.0)
                } else {
                    1.0
                };
                for j in 0..D {
                    if j != NORMAL {
                        f[j] *= k;
                    }
                }
                f[NORMAL] = fz;
                moved = true;
            }
        }
        moved
    }

    /// Sets u_i = (1 + margin)‖f_i‖ + floor.
    pub fn init_local(&mut self, margin: f64, floor: f64) {
        for i in 0..self.len() {
            self.u[i] = (1.0 + margin) * self.f[i].norm() + floor;
        }
    }

    /// Moves to x + γ dx along `step`.
    pub fn take_step(&mut self, gamma: f64) {
        for i in 0..self.len() {
            let (dx, du) = self.step[i];
            self.f[i] += dx * gamma;
            self.u[i] += du * gamma;
        }
    }

    /// Copies every contact's step out of the blocks after a back substitution.
    pub fn gather_step(&mut self) {
        for i in 0..self.len() {
            self.step[i] = (self.blocks.dx(i), self.blocks.du(i));
        }
    }

    /// Objective values at the current forces.
    pub fn values(&self, v: &mut Values) {
        for f in &self.f {
            let n2 = f.norm_squared();
            let n = n2.sqrt();
            v.max_norm = v.max_norm.max(n);
            v.sum_norm += n;
            v.sum_sq += n2;
            v.max_fz = v.max_fz.max(f[NORMAL]);
        }
    }

    /// Writes forces in user units (local and global) into the solution buffers.
    pub fn write_forces(
        &self,
        scale: f64,
        forces: &mut [f64],
        offsets: &[usize],
        global: &mut [[f64; 6]],
    ) {
        for i in 0..self.len() {
            let idx = self.index[i];
            let f = self.f[i] * scale;
            let o = offsets[idx];
            forces[o..o + D].copy_from_slice(f.as_slice());
            let r = &self.rot[i];
            let fg = r * Vector3::new(f[0], f[1], f[2]);
            let tau = if D == 4 { f[3] } else { 0.0 };
            let n = r.column(2) * tau;
            global[idx] = [fg[0], fg[1], fg[2], n[0], n[1], n[2]];
        }
    }

    /// Saves the current forces for a later warm start.
    pub fn save(&mut self) {
        self.f_prev.copy_from_slice(&self.f);
        for i in 0..self.len() {
            self.u_slack_prev[i] = self.u[i] - self.f[i].norm();
        }
    }

    /// Local epigraph scalars for a warm start: the current force norms plus the last
    /// solution's slacks (rescaled by `ratio`), which keeps each block near its central
    /// point; `margin`/`floor` as in [`Self::init_local`] where no usable slack was saved.
    pub fn restore_local(&mut self, ratio: f64, margin: f64, floor: f64) {
        for i in 0..self.len() {
            let n = self.f[i].norm();
            let slack = self.u_slack_prev[i] * ratio;
            self.u[i] = if slack > 0.0 {
                n + slack
            } else {
                (1.0 + margin) * n + floor
            };
        }
    }

    /// Restores the saved forces, rescaled by `ratio` (old scale / new scale).
    pub fn restore(&mut self, ratio: f64) {
        for i in 0..self.len() {
            self.f[i] = self.f_prev[i] * ratio;
        }
    }
}
