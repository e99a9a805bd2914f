//! A contact's linear maps: M (block variables to cone coordinates) and Mᵀ (back), and its
//! contact matrix A, lane by lane.
//!
//! A contact's block variables are its forces f and its epigraph scalar (the shared σ or its
//! own u). M stacks the friction cone's map u_k = sc_k f_{SOC_ORDER[k]}, the objective cone's
//! map ([`Form::objective_map`]) and the linear rows m_f f_z + m_s·scalar.

use crate::lane_soc::{V, zeros};
use crate::lanes::F;
use crate::model::{NORMAL, SOC_ORDER};
use crate::solver::pd::form::Form;
use crate::solver::pd::vars::{Chunk, ROW_MF, ROW_MS, Row};

/// The friction cone's coordinates of forces `f` with scales `sc`.
#[inline(always)]
pub(crate) fn fric_map<const D: usize>(sc: &V<D>, f: &V<D>) -> V<D> {
    crate::lanes::array(|k| sc[k] * f[SOC_ORDER[k]])
}

/// The friction cone's map transposed: cone coordinates back to force components.
#[inline(always)]
pub(crate) fn fric_pull_back<const D: usize>(sc: &V<D>, v: &V<D>) -> V<D> {
    let mut f = zeros();
    for k in 0..D {
        f[SOC_ORDER[k]] = sc[k] * v[k];
    }
    f
}

/// Row r's map m_f f_z + m_s·scalar.
#[inline(always)]
pub(crate) fn row_map<const D: usize>(r: usize, f: &V<D>, scalar: F) -> F {
    let mut v = ROW_MF[r] * f[NORMAL];
    if ROW_MS[r] != 0.0 {
        v += ROW_MS[r] * scalar;
    }
    v
}

/// A x lane by lane, for a chunk's contact matrices `a`.
#[inline(always)]
pub(crate) fn a_times<const D: usize>(a: &[[F; D]; 6], x: &V<D>) -> [F; 6] {
    crate::lanes::array(|r| {
        let mut s = a[r][0] * x[0];
        for j in 1..D {
            s = a[r][j].mul_add(x[j], s);
        }
        s
    })
}

/// Aᵀ y lane by lane.
#[inline(always)]
pub(crate) fn a_tr_times<const D: usize>(a: &[[F; D]; 6], y: &[F; 6]) -> V<D> {
    crate::lanes::array(|j| {
        let mut s = a[0][j] * y[0];
        for r in 1..6 {
            s = a[r][j].mul_add(y[r], s);
        }
        s
    })
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// Mᵀ(v_fric, v_obj, v_rows): its force part and its scalar part; `row(r)` gives row r's
    /// value (read only for rows some lane has; multiplied by the row's `onf`).
    #[inline(always)]
    pub(crate) fn pull_back<K: Form>(
        &self,
        v_fric: &V<D>,
        v_obj: &V<NO>,
        row: impl Fn(&Row) -> F,
    ) -> (V<D>, F) {
        let mut f = fric_pull_back(&self.sc, v_fric);
        let mut s = F::zero();
        if K::OBJECTIVE_CONE {
            let (of, os) = K::objective_pull_back::<D, NO>(v_obj);
            for k in 0..D {
                f[k] += of[k];
            }
            s = os;
        }
        if self.any_row {
            for (r, row_r) in self.rows.iter().enumerate() {
                if !row_r.any {
                    continue;
                }
                let v = row(row_r) * row_r.onf;
                f[NORMAL] += ROW_MF[r] * v;
                if ROW_MS[r] != 0.0 {
                    s += ROW_MS[r] * v;
                }
            }
        }
        (f, s)
    }

    /// MᵀW⁻²p for the cones' right-hand sides of the constant solve (p1) or the current one.
    #[inline(always)]
    pub(crate) fn pull_back_scaled<K: Form>(&self, constant: bool) -> (V<D>, F) {
        let (pf, po) = if constant {
            (&self.fric.p1, &self.obj.p1)
        } else {
            (&self.fric.p, &self.obj.p)
        };
        let wf = self.fric.nt.apply_inv2(pf, D);
        let wo = if K::OBJECTIVE_CONE {
            self.obj.nt.apply_inv2(po, NO)
        } else {
            zeros()
        };
        self.pull_back::<K>(&wf, &wo, |r| {
            let p = if constant { r.p1 } else { r.p };
            p / (r.w * r.w)
        })
    }
}
