//! The engine's linear system written out densely at its current iterate, with the step
//! the block elimination computes for it: an independent check of `kkt.rs` (in tests,
//! against a dense LU). Allocates; not for solves.
//!
//! ```text
//!   Aᵀdy − Mᵀdz = q1        (rows of x: forces, local scalars, then the shared σ)
//!   A dx        = q2        (the 6 equilibrium rows)
//!   M dx + W²dz = p         (the rows of every cone)
//! ```
//!
//! for the predictor's right-hand side, with W² written out from each cone's
//! Nesterov–Todd scaling.

use nalgebra::SVector;

use crate::lane_soc::lane;
use crate::lanes::W;
use crate::solver::pd::engine::{Engine, Problem, each_group};
use crate::solver::pd::form::Form;
use crate::solver::pd::kkt::STEP;
use crate::solver::pd::residuals::Residuals;
use crate::solver::pd::vars::{Chunk, ROW_MF, ROW_MS};
use crate::solver::pd::walks::{self, BackSums, Contacts, PrepareSums};

/// A linear system written out densely (row-major), and the structured step for it.
#[derive(Clone, Debug)]
pub(crate) struct DenseSystem {
    pub n: usize,
    pub matrix: Vec<f64>,
    pub rhs: Vec<f64>,
    pub step: Vec<f64>,
}

/// Where a contact's unknowns sit.
struct Layout {
    f: usize,
    local: Option<usize>,
    fric: usize,
    obj: Option<usize>,
    rows: [Option<usize>; 3],
}

impl<const NP: usize, const NS: usize> Engine<NP, NS> {
    /// The predictor's system at the current iterate (call after a solve); None if the
    /// iterate cannot be factored.
    pub(crate) fn dense_system<K: Form>(&mut self, pb: &Problem) -> Option<DenseSystem> {
        let mut acc = PrepareSums::new();
        let g = self.g;
        each_group!(self, pb, |v, c| walks::prepare::<K, _, _, _>(
            v, c, &g, None, &mut acc
        ));
        if !(acc.scaled && acc.factored) {
            return None;
        }
        let res = Residuals::new::<K>(&self.g, &pb.w, &acc.res);
        let reduced = self.reduced_factor::<K>(&acc.reduced.total(), pb)?;
        let (sums, bs) = acc.rhs2.total();
        let q1s = -res.rx_sigma;
        let (dsigma, dy) = reduced.solve(&sums, bs + q1s, &res.ry, K::EPIGRAPH_SHARED)?;
        let mut unused = BackSums::default();
        each_group!(self, pb, |v, _c| walks::back::<K, STEP, _, _>(
            v,
            dsigma,
            &dy,
            &mut unused
        ));
        // Layout: forces (and local scalar) of every contact, shared σ, y, then the cones.
        let (np, ns) = (pb.point.cones.len(), pb.soft.cones.len());
        let mut n = 0;
        let mut layout = Vec::new();
        for d in std::iter::repeat_n(3, np).chain(std::iter::repeat_n(4, ns)) {
            let f = n;
            n += d;
            let local = (!K::EPIGRAPH_SHARED).then(|| {
                n += 1;
                n - 1
            });
            layout.push(Layout {
                f,
                local,
                fric: 0,
                obj: None,
                rows: [None; 3],
            });
        }
        let shared_at = K::EPIGRAPH_SHARED.then(|| {
            n += 1;
            n - 1
        });
        let y_at = n;
        n += 6;
        let on = |i: usize, r: usize| {
            if i < np {
                self.point[i / W].rows[r].on.lane(i % W)
            } else {
                self.soft[(i - np) / W].rows[r].on.lane((i - np) % W)
            }
        };
        for (i, l) in layout.iter_mut().enumerate() {
            let d = if i < np { 3 } else { 4 };
            l.fric = n;
            n += d;
            if K::OBJECTIVE_CONE {
                l.obj = Some(n);
                n += K::objective_dim(d);
            }
            for r in 0..3 {
                if on(i, r) {
                    l.rows[r] = Some(n);
                    n += 1;
                }
            }
        }
        let mut sys = DenseSystem {
            n,
            matrix: vec![0.0; n * n],
            rhs: vec![0.0; n],
            step: vec![0.0; n],
        };
        write_group::<K, 3, NP>(
            &mut sys,
            &self.point,
            &pb.point,
            &layout[..np],
            shared_at,
            y_at,
        );
        write_group::<K, 4, NS>(
            &mut sys,
            &self.soft,
            &pb.soft,
            &layout[np..],
            shared_at,
            y_at,
        );
        if let Some(sc) = shared_at {
            sys.rhs[sc] = q1s;
            sys.step[sc] = dsigma;
        }
        for r in 0..6 {
            sys.rhs[y_at + r] = res.ry[r];
            sys.step[y_at + r] = dy[r];
        }
        Some(sys)
    }
}

/// Writes one model's rows of the system.
fn write_group<K: Form, const D: usize, const NO: usize>(
    sys: &mut DenseSystem,
    chunks: &[Chunk<D, NO>],
    c: &Contacts<impl Sized, D>,
    layout: &[Layout],
    shared_at: Option<usize>,
    y_at: usize,
) {
    let n = sys.n;
    for (i, l) in layout.iter().enumerate() {
        let (ch, ln) = (&chunks[i / W], i % W);
        let mut set = |r: usize, col: usize, v: f64| sys.matrix[r * n + col] += v;
        let a = &c.a[i];
        let scalar_col = l.local.or(shared_at);
        // M's entries as (cone row, x column, value).
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        for row in 0..D {
            let o = crate::model::SOC_ORDER[row];
            entries.push((l.fric + row, l.f + o, ch.sc[row].0[ln]));
        }
        if let Some(ob) = l.obj {
            for j in 0..=D {
                let mut e = [crate::lanes::F::zero(); D];
                let mut s = crate::lanes::F::zero();
                if j < D {
                    e[j] = crate::lanes::F::splat(1.0);
                } else {
                    s = crate::lanes::F::splat(1.0);
                }
                let col = K::objective_map::<D, NO>(&e, s);
                for (row, v) in col.iter().enumerate() {
                    if v.0[0] != 0.0 {
                        let cc = if j < D {
                            l.f + j
                        } else {
                            scalar_col.expect("σ")
                        };
                        entries.push((ob + row, cc, v.0[0]));
                    }
                }
            }
        }
        for r in 0..3 {
            if let Some(at) = l.rows[r] {
                entries.push((at, l.f + crate::model::NORMAL, ROW_MF[r]));
                if ROW_MS[r] != 0.0 {
                    entries.push((at, scalar_col.expect("σ"), ROW_MS[r]));
                }
            }
        }
        // Aᵀdy − Mᵀdz and A dx; M dx.
        let sol = &ch.sol;
        for j in 0..D {
            for r in 0..6 {
                set(l.f + j, y_at + r, a[(r, j)]);
                set(y_at + r, l.f + j, a[(r, j)]);
            }
        }
        for &(row, col, v) in &entries {
            set(col, row, -v);
            set(row, col, v);
        }
        // W²dz.
        let nt = ch.fric.nt.lane(ln);
        for col in 0..D {
            let mut e = SVector::<f64, D>::zeros();
            e[col] = 1.0;
            let w2 = nt.apply2(&e);
            for row in 0..D {
                set(l.fric + row, l.fric + col, w2[row]);
            }
        }
        if let Some(ob) = l.obj {
            let nt = ch.obj.nt.lane(ln);
            for col in 0..NO {
                let mut e = SVector::<f64, NO>::zeros();
                e[col] = 1.0;
                let w2 = nt.apply2(&e);
                for row in 0..NO {
                    set(ob + row, ob + col, w2[row]);
                }
            }
        }
        for r in 0..3 {
            if let Some(at) = l.rows[r] {
                let w = ch.rows[r].w.0[ln];
                set(at, at, w * w);
            }
        }
        // Right-hand sides and steps.
        let (q1, dx) = (lane(&sol.q1, ln), lane(&sol.dx, ln));
        for j in 0..D {
            sys.rhs[l.f + j] = q1[j];
            sys.step[l.f + j] = dx[j];
        }
        if let Some(sc) = l.local {
            sys.rhs[sc] = sol.q1u.0[ln];
            sys.step[sc] = sol.du.0[ln];
        }
        let (pf, dzf) = (lane(&ch.fric.p, ln), lane(&ch.fric.dz, ln));
        for k in 0..D {
            sys.rhs[l.fric + k] = pf[k];
            sys.step[l.fric + k] = dzf[k];
        }
        if let Some(ob) = l.obj {
            let (po, dzo) = (lane(&ch.obj.p, ln), lane(&ch.obj.dz, ln));
            for k in 0..NO {
                sys.rhs[ob + k] = po[k];
                sys.step[ob + k] = dzo[k];
            }
        }
        for r in 0..3 {
            if let Some(at) = l.rows[r] {
                sys.rhs[at] = ch.rows[r].p.0[ln];
                sys.step[at] = ch.rows[r].dz.0[ln];
            }
        }
    }
}
