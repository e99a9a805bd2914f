//! The linear systems of both methods written out densely, with the step the structured
//! O(M) elimination of `newton.rs` computes for them: for checking the elimination against
//! a dense factorisation, in tests and benchmarks. Allocates.

use crate::solver::objective::{Mode, with_mode};
use crate::solver::{Iterate, Solver};

/// The full Newton (KKT) system at an iterate, written out densely, and the structured step
/// the solver computes for it: for checking the O(M) elimination against a dense
/// factorisation, in tests and benchmarks.
#[derive(Clone, Debug)]
pub struct NewtonSystem {
    /// Number of unknowns: Σ D_i (+ one u_i per contact for `sum_force`) (+1 shared) + 6.
    pub n: usize,
    /// The KKT matrix [H Aᵀ; A 0], row-major n × n (internal coordinates).
    pub matrix: Vec<f64>,
    /// The right-hand side −(r_x, r_p).
    pub rhs: Vec<f64>,
    /// The structured solver's step (dx, dν) for the same system.
    pub step: Vec<f64>,
}

impl Solver {
    /// Writes out the Newton system of the current objective's phase II at the solver's current
    /// iterate (call after a successful solve) with its structured step. Allocates; not for the
    /// control loop.
    pub fn newton_system(&mut self) -> Option<NewtonSystem> {
        with_mode!(self.objective, K => self.newton_system_for::<K>())
    }

    /// One structured Newton step (assembly, block and 6×6 factorisations, back substitution)
    /// at the current iterate, without moving; returns false on numerical trouble. For timing.
    pub fn structured_newton_step(&mut self) -> bool {
        with_mode!(self.objective, K => self.structured_for::<K>())
    }

    fn structured_for<K: Mode>(&mut self) -> bool {
        match self.assemble::<K>() {
            Some((acc, _, _)) => self.direction::<K>(&acc).is_some(),
            None => false,
        }
    }

    fn newton_system_for<K: Mode>(&mut self) -> Option<NewtonSystem> {
        let (acc, _, _) = self.assemble::<K>()?;
        let dir = self.direction::<K>(&acc)?;
        let Iterate { nu, s, t } = self.it;
        // Variable layout: per contact f_i (and u_i), then s, then ν.
        let mut offs = Vec::new();
        let mut n = 0;
        for i in 0..self.slots.len() {
            let (soft, _) = self.slots[i];
            offs.push(n);
            n += if soft { 4 } else { 3 } + K::LOCAL as usize;
        }
        let s_at = n;
        n += K::SHARED as usize;
        let nu_at = n;
        n += 6;
        let mut m = vec![0.0; n * n];
        let mut rhs = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut r_s = if K::SHARED {
            K::shared_terms(s, t).0
        } else {
            0.0
        };
        let mut h_s = K::shared_terms(s, t).1;
        let mut rp = self.w;
        macro_rules! fill {
            ($g:expr, $d:literal) => {
                for k in 0..$g.len() {
                    let idx = $g.index[k];
                    let o = offs[idx];
                    let f = $g.f[k];
                    let d = K::block(&$g.cones[k], &$g.bounds[k], &f, $g.u[k], s, t);
                    let a = $g.a[k];
                    let rf = d.g + a.transpose() * nu;
                    for i in 0..$d {
                        rhs[o + i] = -rf[i];
                        step[o + i] = $g.step[k].0[i];
                        for j in 0..$d {
                            m[(o + i) * n + o + j] = d.h[(i, j)];
                        }
                        for r in 0..6 {
                            m[(o + i) * n + nu_at + r] = a[(r, i)];
                            m[(nu_at + r) * n + o + i] = a[(r, i)];
                        }
                        if K::SHARED {
                            m[(o + i) * n + s_at] = d.q[i];
                            m[s_at * n + o + i] = d.q[i];
                        }
                        if K::LOCAL {
                            m[(o + i) * n + o + $d] = d.hfu[i];
                            m[(o + $d) * n + o + i] = d.hfu[i];
                        }
                    }
                    if K::LOCAL {
                        m[(o + $d) * n + o + $d] = d.huu;
                        rhs[o + $d] = -d.gu;
                        step[o + $d] = $g.step[k].1;
                    }
                    r_s += d.gs;
                    h_s += d.hss;
                    rp += a * f;
                }
            };
        }
        fill!(self.point, 3);
        fill!(self.soft, 4);
        if K::SHARED {
            m[s_at * n + s_at] = h_s;
            rhs[s_at] = -r_s;
            step[s_at] = dir.ds;
        }
        for r in 0..6 {
            rhs[nu_at + r] = -rp[r];
            step[nu_at + r] = dir.dnu[r];
        }
        Some(NewtonSystem {
            n,
            matrix: m,
            rhs,
            step,
        })
    }
}
