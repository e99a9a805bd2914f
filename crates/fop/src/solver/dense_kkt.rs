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

/// Positions of one contact's unknowns in the dense primal–dual system.
struct PdLayout {
    /// First force component.
    f: usize,
    /// Local σ (sum objectives), if any.
    sigma: Option<usize>,
    /// First coordinate of each cone: friction, objective, then the linear rows that are on.
    fric: usize,
    obj: Option<usize>,
    lp: [Option<usize>; 3],
}

impl Solver {
    /// Writes out the primal–dual method's full linear system at its current iterate (call
    /// after a primal–dual solve), for the predictor's right-hand side, with the step the
    /// structured O(M) elimination computes for it:
    ///
    /// ```text
    ///   Aᵀdy − Mᵀdz = q1        (rows of x: forces, then σ)
    ///   A dx        = q2        (the 6 equilibrium rows)
    ///   M dx + W²dz = p         (the rows of every cone)
    /// ```
    ///
    /// with W² written out from the Nesterov–Todd scaling of each cone. Unknowns: per
    /// contact f_i (and a local σ_i), the shared σ (if any), y, then per contact every
    /// cone's dz. None before a primal–dual solve or if the factorisation fails. Allocates;
    /// for tests.
    pub fn primal_dual_system(&mut self) -> Option<NewtonSystem> {
        with_mode!(self.objective, K => self.primal_dual_system_for::<K>())
    }

    fn primal_dual_system_for<K: Mode>(&mut self) -> Option<NewtonSystem> {
        use crate::solver::primal_dual::{LP_MF, LP_MS, Rhs};
        self.point.pd_setup::<K>();
        self.soft.pd_setup::<K>();
        let res = self.pd_residuals::<K>();
        if !(self.point.pd_scale::<K>() && self.soft.pd_scale::<K>()) {
            return None;
        }
        let reduced = self.pd_factor::<K>()?;
        let rhs = Rhs::Step { eta: 1.0 };
        self.point.pd_set_q1::<K>(rhs);
        self.soft.pd_set_q1::<K>(rhs);
        self.point.pd_set_step_p::<K>(1.0, None);
        self.soft.pd_set_step_p::<K>(1.0, None);
        let q1s = -res.rx_sigma;
        let q2 = res.ry;
        let (dsigma, dy) = self.pd_solve_once::<K>(&reduced, q1s, &q2)?;
        let n_obj = K::obj_dim(0);
        // Layout: forces (and local σ) of every contact, shared σ, y, cones.
        let m = self.slots.len();
        let mut layout = Vec::with_capacity(m);
        let mut n = 0;
        for &(soft, _) in &self.slots {
            let d = if soft { 4 } else { 3 };
            let f = n;
            n += d;
            let sigma = (!K::SHARED_EPIGRAPH).then(|| {
                n += 1;
                n - 1
            });
            layout.push(PdLayout {
                f,
                sigma,
                fric: 0,
                obj: None,
                lp: [None; 3],
            });
        }
        let shared_at = K::SHARED_EPIGRAPH.then(|| {
            n += 1;
            n - 1
        });
        let y_at = n;
        n += 6;
        for (i, &(soft, k)) in self.slots.iter().enumerate() {
            let d = if soft { 4 } else { 3 };
            let on = if soft {
                self.soft.pd_view(k).lp.map(|r| r.on)
            } else {
                self.point.pd_view(k).lp.map(|r| r.on)
            };
            let l = &mut layout[i];
            l.fric = n;
            n += d;
            if K::OBJ_SOC {
                l.obj = Some(n);
                n += n_obj + d;
            }
            for (slot, on) in l.lp.iter_mut().zip(on) {
                if on {
                    *slot = Some(n);
                    n += 1;
                }
            }
        }
        let mut mat = vec![0.0; n * n];
        let mut rhs_v = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut set = |r: usize, c: usize, v: f64| mat[r * n + c] += v;
        // Writes one group's rows; `$d` its force dimension.
        macro_rules! group {
            ($g:expr, $d:literal, $soft:expr) => {
                for k in 0..$g.len() {
                    let Some(i) = self.slots.iter().position(|&s| s == ($soft, k)) else {
                        continue;
                    };
                    let l = &layout[i];
                    let pd = $g.pd_view(k);
                    let a = &$g.a[k];
                    let cone = &$g.cones[k];
                    let sig_col = l.sigma.or(shared_at);
                    // M's entries as (cone row, x column, value).
                    let mut entries: Vec<(usize, usize, f64)> = Vec::new();
                    let scale = crate::model::ContactModel::soc_scale(cone);
                    for row in 0..$d {
                        let o = crate::model::SOC_ORDER[row];
                        entries.push((l.fric + row, l.f + o, scale[o]));
                    }
                    if let Some(ob) = l.obj {
                        for j in 0..=$d {
                            let (f, sg) = if j < $d {
                                let mut e = nalgebra::SVector::<f64, $d>::zeros();
                                e[j] = 1.0;
                                (e, 0.0)
                            } else {
                                (nalgebra::SVector::<f64, $d>::zeros(), 1.0)
                            };
                            let col = K::obj_map(&f, sg);
                            for row in 0..(n_obj + $d) {
                                if col[row] != 0.0 {
                                    let c = if j < $d {
                                        l.f + j
                                    } else {
                                        sig_col.expect("σ")
                                    };
                                    entries.push((ob + row, c, col[row]));
                                }
                            }
                        }
                    }
                    for r in 0..3 {
                        if let Some(at) = l.lp[r] {
                            entries.push((at, l.f + crate::model::NORMAL, LP_MF[r]));
                            if LP_MS[r] != 0.0 {
                                entries.push((at, sig_col.expect("σ"), LP_MS[r]));
                            }
                        }
                    }
                    // (I) Aᵀdy − Mᵀdz and (II) A dx; (III) M dx.
                    for j in 0..$d {
                        for r in 0..6 {
                            set(l.f + j, y_at + r, a[(r, j)]);
                            set(y_at + r, l.f + j, a[(r, j)]);
                        }
                        rhs_v[l.f + j] = pd.q1[j];
                        step[l.f + j] = pd.dx[j];
                    }
                    if let Some(sc) = l.sigma {
                        rhs_v[sc] = pd.q1u;
                        step[sc] = pd.du;
                    }
                    for &(row, col, v) in &entries {
                        set(col, row, -v);
                        set(row, col, v);
                    }
                    // (III) W²dz, and the cones' right-hand sides and steps.
                    let w2f = |v: &nalgebra::SVector<f64, $d>| pd.fric.nt.apply2(v);
                    for c in 0..$d {
                        let mut e = nalgebra::SVector::<f64, $d>::zeros();
                        e[c] = 1.0;
                        let col = w2f(&e);
                        for row in 0..$d {
                            set(l.fric + row, l.fric + c, col[row]);
                        }
                        rhs_v[l.fric + c] = pd.fric.p[c];
                        step[l.fric + c] = pd.fric.dz[c];
                    }
                    if let Some(ob) = l.obj {
                        let nr = n_obj + $d;
                        for c in 0..nr {
                            let mut e = nalgebra::SVector::<f64, 6>::zeros();
                            e[c] = 1.0;
                            let col = pd.obj.nt.apply2(&e);
                            for row in 0..nr {
                                set(ob + row, ob + c, col[row]);
                            }
                            rhs_v[ob + c] = pd.obj.p[c];
                            step[ob + c] = pd.obj.dz[c];
                        }
                    }
                    for r in 0..3 {
                        if let Some(at) = l.lp[r] {
                            let row = &pd.lp[r];
                            set(at, at, row.w * row.w);
                            rhs_v[at] = row.p;
                            step[at] = row.dz;
                        }
                    }
                }
            };
        }
        group!(self.point, 3, false);
        group!(self.soft, 4, true);
        if let Some(sc) = shared_at {
            rhs_v[sc] = q1s;
            step[sc] = dsigma;
        }
        for r in 0..6 {
            rhs_v[y_at + r] = q2[r];
            step[y_at + r] = dy[r];
        }
        Some(NewtonSystem {
            n,
            matrix: mat,
            rhs: rhs_v,
            step,
        })
    }
}
