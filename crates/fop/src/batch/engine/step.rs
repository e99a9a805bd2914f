//! One predictor–corrector iteration of every lane's problem (`solver/pd/mod.rs`'s
//! `Engine::solve` and `Engine::iteration`, with every scalar a lane vector and every
//! decision made lane by lane).
//!
//! A step walks the contacts as the one-problem engine does: `prepare` (the last step taken,
//! residuals, dual parts, scalings, block factors, the constant and predictor forward solves),
//! one back walk for both of the predictor's back substitutions, a step walk, the corrector's
//! forward walk, its back walk and its step walk. Iterative refinement, for the lanes in their
//! last iterations, runs while any lane needs it; the other lanes' corrections are zero then,
//! so their steps are what they would be alone.

// Rows are indexed as in the formulas.
#![allow(clippy::needless_range_loop)]

use crate::lane_soc::max_step_lp;
use crate::lanes::{F, Mask, W};
use crate::solution::{Solution, Status};
use crate::solver::pd::{
    BackSums, Form, LaneGlobals, LaneReduced, LaneRhs, REFINE_FROM_MU, REFINE_ROUNDS, REFINE_TOL,
    RefineSums, ResidualSums, STEP_FRACTION, STEP_MIN,
};

use super::kernel::{LaneDualSums, Prepared};
use super::reduced::{LaneFactor, lanes};
use super::{LaneCone, LaneEngine, LaneKernel};

/// The embedding's residuals, lane by lane (`solver/pd/residuals.rs`'s `Residuals`).
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneResiduals {
    pub ry: [F; 6],
    pub rx_sigma: F,
    pub rtau: F,
    pub mu: F,
    pub pobj: F,
    pub gap: F,
}

/// [`BackSums`] of each lane.
#[derive(Clone, Copy, Debug)]
struct Totals {
    wdz2: F,
    cx_local: F,
    hz: F,
}

impl From<BackSums> for Totals {
    fn from(b: BackSums) -> Self {
        Self {
            wdz2: b.wdz2,
            cx_local: b.cx_local,
            hz: b.hz,
        }
    }
}

/// A solve's global steps: dσ, dy, the sums dτ needs, and the lanes where it is finite.
type Solved = (F, [F; 6], Totals, Mask);

impl<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> LaneEngine<K, C, Ch, D> {
    /// One iteration of every lane's problem (the lanes loaded since the last one start at
    /// their initial point); the answer of every lane that ends goes to `done` with the
    /// caller's index, and the lane is empty again.
    pub fn step(&mut self, done: &mut dyn FnMut(usize, &Solution)) {
        let isa = self.isa;
        isa.run_fn(
            #[inline(always)]
            || self.step_lanes(done),
        )
    }

    /// [`LaneEngine::step`]'s body, compiled for the kernels' instruction set (everything it
    /// calls that computes with lane vectors is `#[inline(always)]`).
    #[inline(always)]
    fn step_lanes(&mut self, done: &mut dyn FnMut(usize, &Solution)) {
        let mut fresh = Mask::default();
        for (l, lane) in self.lanes.iter().enumerate() {
            fresh.set(l, lane.index.is_some() && lane.fresh);
        }
        if fresh.any(W) {
            // The running lanes take their pending steps now: the initial point's walks
            // overwrite what those steps are made of.
            self.take_pending();
            let failed = self.initial(fresh);
            for l in lanes(fresh) {
                self.lanes[l].fresh = false;
            }
            for l in lanes(failed) {
                let out = self.outcome(l, Status::NumericalTrouble);
                self.end(l, out, done);
            }
        }
        let live = self.live();
        if !live.any(W) {
            return;
        }
        for ch in self.chunks.iter_mut() {
            ch.set_act(live);
        }
        let pre = self.prepare(live);
        let res = self.residuals(&pre.res);
        for l in lanes(live) {
            let lane = &mut self.lanes[l];
            if lane.run_iterations == 0 {
                lane.mu0 = res.mu.0[l].max(f64::MIN_POSITIVE);
            }
            lane.refine = res.mu.0[l] < REFINE_FROM_MU * lane.mu0;
        }
        let shared = K::EPIGRAPH_SHARED;
        let factorable = live.and(pre.scaled).and(pre.factored);
        let (mut factor, redo) = LaneFactor::formed(&pre.reduced, shared, factorable);
        for l in lanes(redo) {
            factor.fix_lane(l, &pre.reduced, shared, &self.chunks);
        }
        self.factor = factor;
        let running = self.certify(live, &res, &pre.dual, done);
        if !running.any(W) {
            return;
        }
        for ch in self.chunks.iter_mut() {
            ch.set_act(running);
        }
        for l in lanes(running) {
            self.lanes[l].run_iterations += 1;
            self.lanes[l].iterations += 1;
        }
        let (alpha, failed) = self.iteration(running, &pre, &res);
        let short = running.and(failed.not()).and(alpha.lt(F::splat(STEP_MIN)));
        for l in lanes(running) {
            self.lanes[l].pending = if failed.lane(l) { 0.0 } else { alpha.0[l] };
        }
        let stopped = failed.or(short);
        if stopped.any(W) {
            // The one-problem engine takes a too-short step before it stops.
            self.take_pending();
            self.stop(stopped, Status::NumericalTrouble, done);
        }
    }

    /// Moves every running lane by its pending step (and clears it).
    #[inline(always)]
    pub(super) fn take_pending(&mut self) {
        let mut alpha = F::zero();
        for (l, lane) in self.lanes.iter_mut().enumerate() {
            if lane.index.is_some() && !lane.fresh {
                alpha.0[l] = lane.pending;
            }
            lane.pending = 0.0;
        }
        if alpha == F::zero() {
            return;
        }
        let chunks = &mut self.chunks;
        let live = {
            let mut m = Mask::default();
            for l in 0..W {
                m.set(l, alpha.0[l] != 0.0);
            }
            m
        };
        {
            for ch in chunks.iter_mut() {
                ch.set_act(live);
                ch.update(alpha);
            }
        };
    }

    /// The `prepare` walk over every lane in `live`: pending steps, residuals, dual parts,
    /// scalings, block factors and the forward solves of the constant and predictor
    /// right-hand sides.
    #[inline(always)]
    fn prepare(&mut self, live: Mask) -> Prepared {
        let mut alpha = F::zero();
        for (l, lane) in self.lanes.iter_mut().enumerate() {
            alpha.0[l] = lane.pending;
            lane.pending = 0.0;
        }
        let mut acc = Prepared {
            res: ResidualSums::default(),
            dual: LaneDualSums::default(),
            reduced: LaneReduced::zero(),
            rhs1: LaneRhs::zero(),
            rhs2: LaneRhs::zero(),
            scaled: live,
            factored: live,
        };
        let lg = LaneGlobals {
            y: self.g.y,
            sigma: self.g.sigma,
            tau: self.g.tau,
        };
        let inv_tau = 1.0 / self.g.tau;
        let (chunks, cones, bounds) = (&mut self.chunks, &self.cones, &self.bounds);
        {
            for (i, ch) in chunks.iter_mut().enumerate() {
                ch.prepare(alpha, &lg, inv_tau, &cones[i], &bounds[i], &mut acc);
            }
        };
        acc
    }

    /// The embedding's global residuals of every lane.
    #[inline(always)]
    fn residuals(&self, acc: &ResidualSums) -> LaneResiduals {
        let g = &self.g;
        let ry = crate::lanes::array(|r| -acc.af[r] - self.w[r] * g.tau);
        let (rx_sigma, cx) = if K::EPIGRAPH_SHARED {
            (g.tau - acc.mtz_sigma, g.sigma)
        } else {
            (F::zero(), acc.cx_local)
        };
        let mut wy = self.w[0] * g.y[0];
        for r in 1..6 {
            wy += self.w[r] * g.y[r];
        }
        let rtau = -cx + wy - acc.hz - g.kappa;
        let comp = acc.sz + g.tau * g.kappa;
        LaneResiduals {
            ry,
            rx_sigma,
            rtau,
            mu: comp / (acc.degree + 1.0),
            pobj: cx / g.tau,
            gap: comp / (g.tau * g.tau),
        }
    }

    /// One predictor–corrector iteration of the lanes in `run` from the factors and forward
    /// solves `prepare` made: each lane's step length, and the lanes whose iteration failed
    /// (their iterates did not move).
    #[inline(always)]
    fn iteration(&mut self, run: Mask, pre: &Prepared, res: &LaneResiduals) -> (F, Mask) {
        let shared = K::EPIGRAPH_SHARED;
        let (tau, kappa) = (self.g.tau, self.g.kappa);
        let minus_w: [F; 6] = crate::lanes::array(|r| -self.w[r]);
        let shared_c = F::splat(if shared { -1.0 } else { 0.0 });
        let refine = self.refining(run);
        let ((s1, y1, c1, ok1), (s2, y2, c2, ok2)) = if refine.any(W) {
            let c = self.finish_solve::<true>(run, refine, &pre.rhs1, shared_c, &minus_w);
            let p = self.finish_solve::<false>(run, refine, &pre.rhs2, -res.rx_sigma, &res.ry);
            (c, p)
        } else {
            self.solve_pair(&pre.rhs1, &pre.rhs2, shared_c, &minus_w, res)
        };
        let mut failed = run.and(ok1.and(ok2).not());
        self.g.sigma1 = s1;
        self.g.y1 = y1;
        // dτ's denominator κ/τ − cᵀx₁ − bᵀy₁ − hᵀz₁ = κ/τ + ‖W z₁‖².
        let den = kappa / tau + c1.wdz2;
        failed = failed.or(run.and(den.gt(F::zero()).and(den.is_finite()).not()));
        let (dtau_a, dkappa_a, ok) =
            self.dtau(res, F::splat(1.0), -(tau * kappa), den, s2, &y2, &c2);
        failed = failed.or(run.and(ok.not()));
        let alpha_a = self
            .step_walk(dtau_a, true)
            .min(max_step_lp(tau, dtau_a))
            .min(max_step_lp(kappa, dkappa_a));
        failed = failed.or(run.and(alpha_a.is_nan()));
        let one_minus = 1.0 - alpha_a.min(F::splat(1.0));
        let sigma = (one_minus * one_minus * one_minus)
            .max(F::zero())
            .min(F::splat(1.0));
        // Corrector: centring σμ and the second-order term.
        let sm = sigma * res.mu;
        let eta = 1.0 - sigma;
        let mut rhs = LaneRhs::zero();
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                ch.correct(eta, sm, &mut rhs);
            }
        };
        let ry_eta: [F; 6] = crate::lanes::array(|r| res.ry[r] * eta);
        let (s3, y3, c3, ok3) =
            self.finish_solve::<false>(run, refine, &rhs, -(eta * res.rx_sigma), &ry_eta);
        failed = failed.or(run.and(ok3.not()));
        let dk = -(tau * kappa) - dtau_a * dkappa_a + sm;
        let (dtau, dkappa, ok) = self.dtau(res, eta, dk, den, s3, &y3, &c3);
        failed = failed.or(run.and(ok.not()));
        let alpha = self
            .step_walk(dtau, false)
            .min(max_step_lp(tau, dtau))
            .min(max_step_lp(kappa, dkappa));
        failed = failed.or(run.and(alpha.is_nan()));
        let alpha = (STEP_FRACTION * alpha).min(F::splat(1.0));
        let take = run.and(failed.not());
        let a = F::select(take, alpha, F::zero());
        let g = &mut self.g;
        for r in 0..6 {
            g.y[r] += (y3[r] + y1[r] * dtau) * a;
        }
        g.sigma += (s3 + s1 * dtau) * a;
        g.tau += dtau * a;
        g.kappa += dkappa * a;
        (a, failed)
    }

    /// The lanes of `run` in their last iterations, whose solves are refined.
    #[inline(always)]
    fn refining(&self, run: Mask) -> Mask {
        let mut m = Mask::default();
        for l in lanes(run) {
            m.set(l, self.lanes[l].refine);
        }
        m
    }

    /// dτ and dκ of a step whose solve gave (dσ, dy) and back sums `c`, with residual weight
    /// η and complementarity term `dk` for τκ; the lanes where both are finite.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn dtau(
        &self,
        res: &LaneResiduals,
        eta: F,
        dk: F,
        den: F,
        dsigma: F,
        dy: &[F; 6],
        c: &Totals,
    ) -> (F, F, Mask) {
        let (tau, kappa) = (self.g.tau, self.g.kappa);
        let cx = if K::EPIGRAPH_SHARED {
            dsigma
        } else {
            c.cx_local
        };
        // b = −w.
        let mut wdy = self.w[0] * dy[0];
        for r in 1..6 {
            wdy += self.w[r] * dy[r];
        }
        let bz = c.hz - wdy;
        let dtau = (-(eta * res.rtau) + cx + bz + dk / tau) / den;
        let dkappa = (dk - kappa * dtau) / tau;
        (dtau, dkappa, dtau.is_finite().and(dkappa.is_finite()))
    }

    /// The `step` walk: the current solve plus dτ times the constant one, every cone's ds and
    /// each lane's longest step keeping its cones inside.
    #[inline(always)]
    fn step_walk(&mut self, dtau: F, affine: bool) -> F {
        let mut alpha = F::splat(f64::INFINITY);
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                alpha = alpha.min(ch.step(dtau, affine));
            }
        };
        alpha
    }

    /// The constant solve and the predictor's, unrefined: both reduced solves, then one walk
    /// for both back substitutions.
    #[inline(always)]
    fn solve_pair(
        &mut self,
        rhs1: &LaneRhs,
        rhs2: &LaneRhs,
        shared_c: F,
        minus_w: &[F; 6],
        res: &LaneResiduals,
    ) -> (Solved, Solved) {
        let shared = K::EPIGRAPH_SHARED;
        let f = &self.factor;
        let (ds1, dy1, ok1) = f.solve(
            &rhs1.yrho,
            rhs1.zrho,
            rhs1.shared + shared_c,
            minus_w,
            shared,
        );
        let (ds2, dy2, ok2) = f.solve(
            &rhs2.yrho,
            rhs2.zrho,
            rhs2.shared - res.rx_sigma,
            &res.ry,
            shared,
        );
        let mut sums = (BackSums::default(), BackSums::default());
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                ch.back_pair((ds1, &dy1), (ds2, &dy2), &mut sums);
            }
        };
        (
            (ds1, dy1, sums.0.into(), ok1),
            (ds2, dy2, sums.1.into(), ok2),
        )
    }

    /// Finishes the constant solve (`C`) or the step's, whose forward sums are `rhs` and
    /// whose global parts are `q1s` and `q2`: the reduced solve, the back substitution and,
    /// for the lanes in `refine`, iterative refinement.
    #[inline(always)]
    fn finish_solve<const CT: bool>(
        &mut self,
        run: Mask,
        refine: Mask,
        rhs: &LaneRhs,
        q1s: F,
        q2: &[F; 6],
    ) -> Solved {
        let shared = K::EPIGRAPH_SHARED;
        let (mut ds, mut dy, mut ok) =
            self.factor
                .solve(&rhs.yrho, rhs.zrho, rhs.shared + q1s, q2, shared);
        let mut back_sums = BackSums::default();
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                ch.back::<CT>(ds, &dy, &mut back_sums);
            }
        };
        let refine = refine.and(run);
        if !refine.any(W) {
            return (ds, dy, back_sums.into(), ok);
        }
        let (mut q1s, mut q2) = (q1s, *q2);
        let (mut acc_s, mut acc_y) = (ds, dy);
        let mut rhs2 = F::zero();
        let mut live = refine;
        let zero = F::zero();
        for round in 0..=REFINE_ROUNDS {
            let first = round == 0;
            if first {
                rhs2 = q2[0] * q2[0];
                for r in 1..6 {
                    rhs2 += q2[r] * q2[r];
                }
                if shared {
                    rhs2 += q1s * q1s;
                }
            } else {
                acc_s += ds;
                for r in 0..6 {
                    acc_y[r] += dy[r];
                }
            }
            let mut sums = RefineSums::default();
            let chunks = &mut self.chunks;
            {
                for ch in chunks.iter_mut() {
                    ch.refine_residual::<CT>(ds, &dy, first, live, &mut sums);
                }
            };
            if first {
                rhs2 += sums.rhs2;
            }
            q1s += sums.mtdz_sigma;
            for r in 0..6 {
                q2[r] -= sums.adx[r];
            }
            let mut e2 = sums.e2;
            for r in 0..6 {
                let q = F::select(live, q2[r], zero);
                e2 += q * q;
            }
            if shared {
                let q = F::select(live, q1s, zero);
                e2 += q * q;
            }
            let stop = e2
                .is_finite()
                .not()
                .or(e2.le(rhs2 * (REFINE_TOL * REFINE_TOL)));
            if round == REFINE_ROUNDS {
                break;
            }
            live = live.and(stop.not());
            if !live.any(W) {
                break;
            }
            let mut rs = LaneRhs::zero();
            let chunks = &mut self.chunks;
            {
                for ch in chunks.iter_mut() {
                    ch.refine_forward::<CT>(&mut rs);
                }
            };
            let q1s_live = F::select(live, q1s, zero);
            let q2_live: [F; 6] = crate::lanes::array(|r| F::select(live, q2[r], zero));
            let solved =
                self.factor
                    .solve(&rs.yrho, rs.zrho, rs.shared + q1s_live, &q2_live, shared);
            (ds, dy) = (
                F::select(live, solved.0, zero),
                crate::lanes::array(|r| F::select(live, solved.1[r], zero)),
            );
            ok = ok.and(solved.2.or(live.not()));
            let mut unused = BackSums::default();
            let chunks = &mut self.chunks;
            {
                for ch in chunks.iter_mut() {
                    ch.back::<CT>(ds, &dy, &mut unused);
                }
            };
        }
        for ch in self.chunks.iter_mut() {
            ch.take_refined::<CT>();
        }
        (ds, dy) = (acc_s, acc_y);
        let mut sums = BackSums::default();
        let chunks = &mut self.chunks;
        {
            for ch in chunks.iter_mut() {
                ch.back_sums::<CT>(&mut sums);
            }
        };
        (ds, dy, sums.into(), ok)
    }
}
