//! A chunk's part of the step: its cones' scalings, the right-hand sides of the predictor and
//! the corrector, the longest step to the cone boundaries, and the update.
//!
//! With Nesterov–Todd scaling W (`soc.rs`) and λ = W z = W⁻¹ s, the linearised
//! complementarity reads W⁻¹ds + W dz = ξ: ξ = −λ for the predictor, and for the corrector
//! ξ = λ \ (−λ∘λ − (W⁻¹ds_a)∘(W dz_a) + σμe) (Mehrotra's second-order term). Eliminating ds
//! gives the cone right-hand side p = −ηr_z + Wξ of `kkt.rs` (η = 1 for the predictor,
//! 1 − σ for the corrector); after the solve, W⁻¹ds = ξ − W dz, and the longest step keeps
//! λ + α W⁻¹ds and λ + α W dz inside the cone.

// Coordinates are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use crate::lane_soc::{LaneFrame, LaneNt, V, axpy, jordan, jordan_solve, max_step_lp, min_eig};
use crate::lanes::{F, Mask};
use crate::solver::pd::form::Form;
use crate::solver::pd::vars::{Chunk, Soc};

impl<const N: usize> Soc<N> {
    /// The Nesterov–Todd scaling, λ and λ's frame; the lanes where s and z are inside.
    #[inline(always)]
    fn scale(&mut self) -> Mask {
        let (nt, ok) = LaneNt::new(&self.s, &self.z, N);
        self.nt = nt;
        self.lambda = nt.apply(&self.z, N);
        let (frame, inside) = LaneFrame::new(&self.lambda, N);
        self.frame = frame;
        ok.and(inside)
    }

    /// The predictor's ξ = −λ and p = Wξ − r_z = −s − r_z (= −(M x + hτ)).
    #[inline(always)]
    fn set_predictor_rhs(&mut self) {
        for k in 0..N {
            self.xi[k] = -self.lambda[k];
            self.p[k] = -(self.rz[k] + self.s[k]);
        }
    }

    /// The corrector's ξ and p (σμ = `sm`, residual weight η).
    #[inline(always)]
    fn set_corrector_rhs(&mut self, eta: F, sm: F) {
        let ll = jordan(&self.lambda, &self.lambda, N);
        let sd = jordan(&self.ds_aff, &self.dz_aff, N);
        let mut d: V<N> = crate::lanes::array(|k| -ll[k] - sd[k]);
        d[0] += sm;
        self.xi = jordan_solve(&self.lambda, &d, N);
        let wxi = self.nt.apply(&self.xi, N);
        for k in 0..N {
            self.p[k] = wxi[k] - self.rz[k] * eta;
        }
    }

    /// W dz, W⁻¹ds = ξ − W dz and ds for the step's dz; the longest step keeping s and z
    /// inside (`affine`: the scaled steps are kept for the corrector).
    #[inline(always)]
    fn step_length(&mut self, affine: bool) -> F {
        let wdz = self.nt.apply(&self.dz, N);
        let ds_scaled: V<N> = crate::lanes::array(|k| self.xi[k] - wdz[k]);
        if affine {
            // The predictor is never taken: only its scaled steps are needed.
            self.ds_aff = ds_scaled;
            self.dz_aff = wdz;
        } else {
            self.ds = self.nt.apply(&ds_scaled, N);
        }
        self.frame
            .max_step(&ds_scaled, N)
            .min(self.frame.max_step(&wdz, N))
    }

    #[inline(always)]
    fn update(&mut self, alpha: F, moving: Mask) {
        for k in 0..N {
            self.s[k] = F::select(moving, self.s[k] + self.ds[k] * alpha, self.s[k]);
            self.z[k] = F::select(moving, self.z[k] + self.dz[k] * alpha, self.z[k]);
        }
    }
}

impl<const D: usize, const NO: usize> Chunk<D, NO> {
    /// Every cone's scaling (see [`Soc`]); the lanes whose iterates are inside their cones
    /// (lanes without a contact hold e, which is).
    #[inline(always)]
    pub(crate) fn scale<K: Form>(&mut self) -> Mask {
        let mut ok = self.fric.scale();
        if K::OBJECTIVE_CONE {
            ok = ok.and(self.obj.scale());
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                let inside = r.s.gt(F::zero()).and(r.z.gt(F::zero()));
                ok = ok.and(inside.or(r.on.not()));
                r.w = (r.s / r.z).sqrt();
                r.lambda = (r.s * r.z).sqrt();
            }
        }
        ok
    }

    /// Every scaling the identity (for the initial point's least-squares solves).
    pub(crate) fn identity_scaling(&mut self) {
        self.fric.nt = LaneNt::identity();
        self.obj.nt = LaneNt::identity();
        for r in self.rows.iter_mut() {
            r.w = F::splat(1.0);
        }
    }

    /// The predictor's cone right-hand sides; its first-row parts are −r_x.
    #[inline(always)]
    pub(crate) fn set_predictor_rhs<K: Form>(&mut self) {
        self.fric.set_predictor_rhs();
        if K::OBJECTIVE_CONE {
            self.obj.set_predictor_rhs();
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                r.xi = -r.lambda;
                r.p = -(r.rz + r.s) * r.onf;
            }
        }
    }

    /// The corrector's cone right-hand sides (σμ = `sm`, η = 1 − σ); returns its first-row
    /// parts −ηr_x.
    #[inline(always)]
    pub(crate) fn set_corrector_rhs<K: Form>(&mut self, eta: F, sm: F) -> (V<D>, F) {
        self.fric.set_corrector_rhs(eta, sm);
        if K::OBJECTIVE_CONE {
            self.obj.set_corrector_rhs(eta, sm);
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                r.xi = (-r.lambda * r.lambda - r.ds_aff * r.dz_aff + sm) / r.lambda;
                r.p = (r.w * r.xi - eta * r.rz) * r.onf;
            }
        }
        (
            crate::lanes::array(|k| -(self.rx[k] * eta)),
            -(self.rxu * eta),
        )
    }

    /// Adds dτ times the constant solve to the current one.
    #[inline(always)]
    pub(crate) fn combine<K: Form>(&mut self, dtau: F) {
        let t = dtau;
        axpy(&mut self.sol.dx, &self.sol1.dx, t, D);
        self.sol.du = self.sol1.du.mul_add(t, self.sol.du);
        axpy(&mut self.fric.dz, &self.fric.dz1, t, D);
        if K::OBJECTIVE_CONE {
            axpy(&mut self.obj.dz, &self.obj.dz1, t, NO);
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                r.dz += r.dz1 * t;
            }
        }
    }

    /// With the full step's dz known: every cone's ds and the longest step keeping every cone
    /// inside, lane by lane (`affine`: keep the scaled steps for the corrector).
    #[inline(always)]
    pub(crate) fn step_length<K: Form>(&mut self, affine: bool) -> F {
        let mut alpha = self.fric.step_length(affine);
        if K::OBJECTIVE_CONE {
            alpha = alpha.min(self.obj.step_length(affine));
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                let wdz = r.w * r.dz;
                let ds_scaled = r.xi - wdz;
                if affine {
                    r.ds_aff = ds_scaled;
                    r.dz_aff = wdz;
                } else {
                    r.ds = r.w * ds_scaled * r.onf;
                }
                let a = max_step_lp(r.lambda, ds_scaled).min(max_step_lp(r.lambda, wdz));
                alpha = alpha.min(F::select(r.on, a, F::splat(f64::INFINITY)));
            }
        }
        alpha
    }

    /// Moves the iterate by α along the step. Lanes without a contact, or with α = 0, stay
    /// exactly as they are (their steps may be stale: a lane that has just taken a new
    /// problem in the problem-per-lane engine).
    #[inline(always)]
    pub(crate) fn update<K: Form>(&mut self, alpha: F) {
        let moving = self.act.and(alpha.gt(F::zero()));
        let a = alpha;
        for k in 0..D {
            self.x[k] = F::select(moving, self.x[k] + self.sol.dx[k] * a, self.x[k]);
        }
        self.xu = F::select(moving, self.xu + self.sol.du * a, self.xu);
        self.fric.update(a, moving);
        if K::OBJECTIVE_CONE {
            self.obj.update(a, moving);
        }
        if self.any_row {
            for r in self.rows.iter_mut().filter(|r| r.any) {
                r.s = F::select(moving, r.s + r.ds * a, r.s);
                r.z = F::select(moving, r.z + r.dz * a, r.z);
            }
        }
    }

    /// The largest −(smallest eigenvalue) of s (`primal`) or z over each lane's cones.
    #[inline(always)]
    pub(crate) fn violation<K: Form>(&self, primal: bool) -> F {
        let pick = |c: &Soc<D>| if primal { c.s } else { c.z };
        let mut v = -min_eig(&pick(&self.fric), D);
        if K::OBJECTIVE_CONE {
            let u = if primal { self.obj.s } else { self.obj.z };
            v = v.max(-min_eig(&u, NO));
        }
        for r in self.rows.iter().filter(|r| r.any) {
            let x = if primal { r.s } else { r.z };
            v = v.max(F::select(r.on, -x, F::splat(f64::NEG_INFINITY)));
        }
        v
    }

    /// Adds `shift`·e to every cone's s (`primal`) or z (lanes with a contact only).
    #[inline(always)]
    pub(crate) fn shift<K: Form>(&mut self, primal: bool, shift: F) {
        let k = F::select(self.act, shift, F::zero());
        let (f, o) = if primal {
            (&mut self.fric.s, &mut self.obj.s)
        } else {
            (&mut self.fric.z, &mut self.obj.z)
        };
        f[0] += k;
        if K::OBJECTIVE_CONE {
            o[0] += k;
        }
        for r in self.rows.iter_mut().filter(|r| r.any) {
            let add = r.onf * k;
            if primal {
                r.s += add;
            } else {
                r.z += add;
            }
        }
    }
}
