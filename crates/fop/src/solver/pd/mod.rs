//! The primal–dual interior-point engine for cold solves: the homogeneous self-dual embedding
//! with Nesterov–Todd scaling and Mehrotra's predictor–corrector (as in ECOS and CVXOPT's
//! `conelp`), on the O(M) block elimination of the FOP's KKT system.
//!
//! One concern to a file:
//! - `engine.rs`: the engine's state and the problem it reads;
//! - `form.rs`: each objective's conic form (its epigraph scalar, cones and blocks);
//! - `vars.rs`: the variables, per contact and global;
//! - `maps.rs`: a contact's linear maps M and Mᵀ;
//! - `residuals.rs`: the embedding's residuals and the dual point they give;
//! - `kkt.rs`: block factors, forward and back substitution;
//! - `step.rs`: scalings, predictor and corrector right-hand sides, step lengths, updates;
//! - `refine.rs`: iterative refinement for the last iterations;
//! - `init.rs`: the initial point;
//! - `termination.rs`: stop tests, primal points, certificates;
//! - `dikin.rs`: the barrier-metric correction of a primal point the others left uncertified;
//! - `walks.rs`: the few walks over the contacts an iteration makes;
//! - `dense_system.rs`: the linear system written out densely, for tests.
//!
//! `Engine::iteration` (below) is one predictor–corrector iteration; `Engine::solve` runs
//! them. The engine owns its state; it reads the problem through [`Problem`] and answers
//! with an [`Outcome`], writing the answer's forces into the problem's force buffers.

mod dense_system;
mod dikin;
mod engine;
mod form;
mod init;
mod kkt;
mod maps;
mod refine;
mod residuals;
mod step;
mod termination;
mod vars;
mod walks;

pub(crate) use dense_system::DenseSystem;
pub(crate) use engine::{Engine, Problem};
pub(crate) use termination::{Outcome, Rules};
pub(crate) use walks::Contacts;

// The parts the problem-per-lane engine (`crate::batch::engine`) shares with this one: its
// chunks hold one contact of four problems, and every kernel works lane by lane.
pub(crate) use form::Form;
pub(crate) use init::init_forward;
pub(crate) use kkt::{CONSTANT, LaneReduced, LaneRhs, STEP};
pub(crate) use refine::{REFINE_ROUNDS, REFINE_TOL, RefineSums};
pub(crate) use residuals::{DualCone, LaneDual, LaneGlobals, ResidualSums};
pub(crate) use termination::{
    CERTIFY_GAP, CERTIFY_MARGIN, CERTIFY_RESIDUAL, CERTIFY_ROUNDS, PRACTICAL_LIMIT,
    STOPPED_PRACTICAL_LIMIT,
};
pub(crate) use vars::{Chunk, ROW_LOWER, ROW_OBJ, ROW_UPPER};
pub(crate) use walks::{BackSums, add_back_sums, forward_constant};

use nalgebra::Vector6;

use crate::lanes::{F, Mask, W};
use crate::problem::Objective;
use crate::soc::max_step_lp;
use crate::solution::Status;
use crate::solver::newton::ReducedFactor;
use crate::solver::objective::{MaxForce, MaxNormal, SumForce, SumSquares};
use engine::{each_group, trace};
use residuals::Residuals;
use walks::PrepareSums;

/// Fraction of the longest step to the cone boundaries an iteration takes.
pub(crate) const STEP_FRACTION: f64 = 0.99;
/// A step shorter than this makes no progress: the iteration has stalled.
pub(crate) const STEP_MIN: f64 = 1e-10;
/// Solves are refined once μ has fallen below this fraction of its initial value.
pub(crate) const REFINE_FROM_MU: f64 = 1e-6;

/// The engine for each objective: max_force and sum_force (a magnitude cone of dimension
/// D + 1), sum_squares (a rotated cone, D + 2) and max_normal (no objective cone).
#[derive(Clone, Debug, Default)]
pub(crate) struct Engines {
    pub magnitude: Engine<4, 5>,
    pub squares: Engine<5, 6>,
    pub normal: Engine<1, 1>,
}

impl Engines {
    /// Sizes the engine of `objective` for `np` point and `ns` soft contacts.
    pub fn resize(&mut self, objective: Objective, np: usize, ns: usize) {
        match objective {
            Objective::MaxForce | Objective::SumForce => self.magnitude.resize(np, ns),
            Objective::SumSquares => self.squares.resize(np, ns),
            Objective::MaxNormal => self.normal.resize(np, ns),
        }
    }

    /// Solves `pb` from cold with the engine of `objective`.
    pub fn solve(&mut self, objective: Objective, pb: &mut Problem, rules: &Rules) -> Outcome {
        match objective {
            Objective::MaxForce => self.magnitude.solve::<MaxForce>(pb, rules),
            Objective::SumForce => self.magnitude.solve::<SumForce>(pb, rules),
            Objective::SumSquares => self.squares.solve::<SumSquares>(pb, rules),
            Objective::MaxNormal => self.normal.solve::<MaxNormal>(pb, rules),
        }
    }

    /// The predictor's linear system of the last solve of `objective` at its final iterate,
    /// written out densely with the structured step (for tests).
    pub fn dense_system(&mut self, objective: Objective, pb: &Problem) -> Option<DenseSystem> {
        match objective {
            Objective::MaxForce => self.magnitude.dense_system::<MaxForce>(pb),
            Objective::SumForce => self.magnitude.dense_system::<SumForce>(pb),
            Objective::SumSquares => self.squares.dense_system::<SumSquares>(pb),
            Objective::MaxNormal => self.normal.dense_system::<MaxNormal>(pb),
        }
    }

    /// The bound rows' duals (α, β) of a contact after the last solve of `objective`,
    /// divided by τ.
    pub fn bound_duals(&self, objective: Objective, soft: bool, i: usize, tau: f64) -> (f64, f64) {
        match objective {
            Objective::MaxForce | Objective::SumForce => self.magnitude.bound_duals(soft, i, tau),
            Objective::SumSquares => self.squares.bound_duals(soft, i, tau),
            Objective::MaxNormal => self.normal.bound_duals(soft, i, tau),
        }
    }
}

impl<const NP: usize, const NS: usize> Engine<NP, NS> {
    /// Solves from cold.
    pub fn solve<K: Form>(&mut self, pb: &mut Problem, rules: &Rules) -> Outcome {
        debug_assert!(
            !K::OBJECTIVE_CONE || (NP == K::objective_dim(3) && NS == K::objective_dim(4)),
            "objective cone dimensions"
        );
        self.setup::<K>(pb);
        if !self.initial::<K>(pb) {
            return self.outcome(Status::NumericalTrouble);
        }
        let isa = self.isa;
        let mut last_step = None;
        loop {
            let mut acc = PrepareSums::new();
            let g = self.g;
            isa.run_fn(
                #[inline(always)]
                || {
                    each_group!(self, pb, |v, c| walks::prepare::<K, _, _, _>(
                        v, c, &g, last_step, &mut acc
                    ))
                },
            );
            let res = Residuals::new::<K>(&self.g, &pb.w, &acc.res);
            if self.iterations == 0 {
                self.mu0 = res.mu.max(f64::MIN_POSITIVE);
            }
            self.refine = res.mu < REFINE_FROM_MU * self.mu0;
            trace!(
                "it {} tau {:.3e} kappa {:.3e} mu {:.3e} |ry| {:.3e} rtau {:.3e} best {:.9e}",
                self.iterations,
                self.g.tau,
                self.g.kappa,
                res.mu,
                res.ry.norm(),
                res.rtau,
                self.best_bound
            );
            self.reduced = None;
            if acc.scaled && acc.factored {
                self.reduced = self.reduced_factor::<K>(&acc.reduced.total(), pb);
            }
            if let Some(out) = self.certify::<K>(pb, rules, &res, &acc.dual) {
                return out;
            }
            if self.iterations >= rules.budget {
                return self.stopped::<K>(pb, rules, Status::IterationLimit);
            }
            let Some(reduced) = self.reduced.clone() else {
                trace!("   scaling or factor failed");
                return self.stopped::<K>(pb, rules, Status::NumericalTrouble);
            };
            self.iterations += 1;
            let Some(alpha) = self.iteration::<K>(pb, &reduced, &res, &acc) else {
                trace!("   iteration failed");
                return self.stopped::<K>(pb, rules, Status::NumericalTrouble);
            };
            if alpha < STEP_MIN {
                trace!("   step {alpha:e} too short");
                isa.run_fn(
                    #[inline(always)]
                    || each_group!(self, pb, |v, _c| walks::update::<K, _, _>(v, alpha)),
                );
                return self.stopped::<K>(pb, rules, Status::NumericalTrouble);
            }
            last_step = Some(alpha);
        }
    }

    /// One predictor–corrector iteration from the factorised KKT matrix and the forward
    /// solves `prepare` made: the step taken (the contacts move at the next `prepare`).
    fn iteration<K: Form>(
        &mut self,
        pb: &Problem,
        reduced: &ReducedFactor,
        res: &Residuals,
        acc: &PrepareSums,
    ) -> Option<f64> {
        let isa = self.isa;
        let (tau, kappa) = (self.g.tau, self.g.kappa);
        // The constant solve (−c, b, −h), the coefficient of dτ, and the predictor (σ = 0).
        let ((s1, y1, c1), (s2, y2, c2)) = self.solve_pair::<K>(pb, reduced, acc, res)?;
        self.g.sigma1 = s1;
        self.g.y1 = y1;
        // dτ's denominator κ/τ − cᵀx₁ − bᵀy₁ − hᵀz₁ equals κ/τ + ‖W z₁‖² for an exact solve;
        // the second form cannot cancel.
        let den = kappa / tau + c1.wdz2;
        if !(den > 0.0 && den.is_finite()) {
            return None;
        }
        let (dtau_a, dkappa_a) =
            self.dtau::<K>(&pb.w, res, 1.0, -tau * kappa, den, s2, &y2, &c2)?;
        let mut alpha_a = f64::INFINITY;
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| alpha_a =
                    alpha_a.min(walks::step::<K, _, _>(v, dtau_a, true)))
            },
        );
        let alpha_a = alpha_a
            .min(max_step_lp(tau, dtau_a))
            .min(max_step_lp(kappa, dkappa_a));
        if alpha_a.is_nan() {
            return None;
        }
        let sigma = (1.0 - alpha_a.min(1.0)).powi(3).clamp(0.0, 1.0);
        trace!("   affine step {alpha_a:.3e} sigma {sigma:.3e} dtau_a {dtau_a:.3e}");
        // Corrector: centring σμ and the second-order term.
        let sm = sigma * res.mu;
        let eta = 1.0 - sigma;
        let mut rhs = LaneRhs::zero();
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| walks::correct::<K, _, _>(
                    v, eta, sm, &mut rhs
                ))
            },
        );
        let (s3, y3, c3) =
            self.finish_solve::<K, false>(pb, reduced, &rhs, -eta * res.rx_sigma, &(res.ry * eta))?;
        let dk = -tau * kappa - dtau_a * dkappa_a + sm;
        let (dtau, dkappa) = self.dtau::<K>(&pb.w, res, eta, dk, den, s3, &y3, &c3)?;
        let mut alpha = f64::INFINITY;
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| alpha =
                    alpha.min(walks::step::<K, _, _>(v, dtau, false)))
            },
        );
        let alpha = alpha
            .min(max_step_lp(tau, dtau))
            .min(max_step_lp(kappa, dkappa));
        if alpha.is_nan() {
            return None;
        }
        let alpha = (STEP_FRACTION * alpha).min(1.0);
        trace!("   step {alpha:.3e}");
        let g = &mut self.g;
        g.y += (y3 + y1 * dtau) * alpha;
        g.sigma += (s3 + s1 * dtau) * alpha;
        g.tau += dtau * alpha;
        g.kappa += dkappa * alpha;
        Some(alpha)
    }

    /// dτ and dκ of a step whose solve gave (dσ, dy) and back sums `c`, with residual weight
    /// η and complementarity term `dk` for τκ (`w` the wrench, b = −w).
    #[allow(clippy::too_many_arguments)]
    fn dtau<K: Form>(
        &self,
        w: &Vector6<f64>,
        res: &Residuals,
        eta: f64,
        dk: f64,
        den: f64,
        dsigma: f64,
        dy: &Vector6<f64>,
        c: &Totals,
    ) -> Option<(f64, f64)> {
        let (tau, kappa) = (self.g.tau, self.g.kappa);
        let cx = if K::EPIGRAPH_SHARED {
            dsigma
        } else {
            c.cx_local
        };
        // b = −w.
        let bz = -w.dot(dy) + c.hz;
        let dtau = (-eta * res.rtau + cx + bz + dk / tau) / den;
        let dkappa = (dk - kappa * dtau) / tau;
        (dtau.is_finite() && dkappa.is_finite()).then_some((dtau, dkappa))
    }

    /// Finishes the constant solve (`CONSTANT`) or the step's, whose forward sums are `rhs` and whose global parts are `q1s`
    /// (the shared σ's row, the blocks' part excluded) and `q2`: the reduced solve, the back
    /// substitution and, in the last iterations, iterative refinement. Returns (dσ, dy) and
    /// the sums dτ needs.
    fn finish_solve<K: Form, const CONSTANT: bool>(
        &mut self,
        pb: &Problem,
        reduced: &ReducedFactor,
        rhs: &LaneRhs,
        q1s: f64,
        q2: &Vector6<f64>,
    ) -> Option<(f64, Vector6<f64>, Totals)> {
        let isa = self.isa;
        let (sums, bs) = rhs.total();
        let (mut ds, mut dy) = reduced.solve(&sums, bs + q1s, q2, K::EPIGRAPH_SHARED)?;
        let mut back_sums = BackSums::default();
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| walks::back::<K, CONSTANT, _, _>(
                    v,
                    ds,
                    &dy,
                    &mut back_sums
                ))
            },
        );
        if !self.refine {
            return Some((ds, dy, back_sums.total()));
        }
        {
            let (mut q1s, mut q2) = (q1s, *q2);
            let (mut acc_s, mut acc_y) = (ds, dy);
            let mut rhs2 = 0.0;
            for round in 0..=REFINE_ROUNDS {
                let mut r = RefineSums::default();
                let first = round == 0;
                if first {
                    rhs2 = q2.norm_squared() + if K::EPIGRAPH_SHARED { q1s * q1s } else { 0.0 };
                } else {
                    acc_s += ds;
                    acc_y += dy;
                }
                let dyl: [F; 6] = crate::lanes::array(|r| F::splat(dy[r]));
                let dsl = F::splat(ds);
                isa.run_fn(
                    #[inline(always)]
                    || {
                        each_group!(self, pb, |v, _c| {
                            for ch in v.iter_mut() {
                                ch.refine_residual::<K, CONSTANT>(
                                    dsl,
                                    &dyl,
                                    first,
                                    Mask::all_set(),
                                    &mut r,
                                );
                            }
                        })
                    },
                );
                if first {
                    rhs2 += r.rhs2.sum(W);
                }
                q1s += r.mtdz_sigma.sum(W);
                q2 -= Vector6::from_fn(|k, _| r.adx[k].sum(W));
                let e2 = r.e2.sum(W)
                    + q2.norm_squared()
                    + if K::EPIGRAPH_SHARED { q1s * q1s } else { 0.0 };
                trace!(
                    "      refine {round}: residual {:.2e} relative",
                    (e2 / rhs2).sqrt()
                );
                if round == REFINE_ROUNDS || !e2.is_finite() || e2 <= REFINE_TOL * REFINE_TOL * rhs2
                {
                    break;
                }
                let mut rs = LaneRhs::zero();
                isa.run_fn(
                    #[inline(always)]
                    || {
                        each_group!(self, pb, |v, _c| {
                            for ch in v.iter_mut() {
                                let s = *ch.solve_ref::<CONSTANT>();
                                ch.forward::<K, CONSTANT>(&s.q1, s.q1u, &mut rs);
                            }
                        })
                    },
                );
                let (sums, bs) = rs.total();
                (ds, dy) = reduced.solve(&sums, bs + q1s, &q2, K::EPIGRAPH_SHARED)?;
                let mut unused = BackSums::default();
                isa.run_fn(
                    #[inline(always)]
                    || {
                        each_group!(self, pb, |v, _c| walks::back::<K, CONSTANT, _, _>(
                            v,
                            ds,
                            &dy,
                            &mut unused
                        ))
                    },
                );
            }
            each_group!(self, pb, |v, _c| {
                for ch in v.iter_mut() {
                    ch.take_refined::<CONSTANT>();
                }
            });
            (ds, dy) = (acc_s, acc_y);
        }
        let mut sums = BackSums::default();
        isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| walks::back_sums::<K, CONSTANT, _, _>(
                    v, &mut sums
                ))
            },
        );
        Some((ds, dy, sums.total()))
    }

    /// The constant solve and the predictor's from the forward solves `prepare` made: both
    /// reduced solves, then one walk for both back substitutions (refined one after the
    /// other in the last iterations).
    #[allow(clippy::type_complexity)]
    fn solve_pair<K: Form>(
        &mut self,
        pb: &Problem,
        reduced: &ReducedFactor,
        acc: &PrepareSums,
        res: &Residuals,
    ) -> Option<((f64, Vector6<f64>, Totals), (f64, Vector6<f64>, Totals))> {
        let shared = if K::EPIGRAPH_SHARED { -1.0 } else { 0.0 };
        if self.refine {
            let c = self.finish_solve::<K, true>(pb, reduced, &acc.rhs1, shared, &-pb.w)?;
            let p =
                self.finish_solve::<K, false>(pb, reduced, &acc.rhs2, -res.rx_sigma, &res.ry)?;
            return Some((c, p));
        }
        let (sums1, bs1) = acc.rhs1.total();
        let (ds1, dy1) = reduced.solve(&sums1, bs1 + shared, &-pb.w, K::EPIGRAPH_SHARED)?;
        let (sums2, bs2) = acc.rhs2.total();
        let (ds2, dy2) = reduced.solve(&sums2, bs2 - res.rx_sigma, &res.ry, K::EPIGRAPH_SHARED)?;
        let mut sums = (BackSums::default(), BackSums::default());
        self.isa.run_fn(
            #[inline(always)]
            || {
                each_group!(self, pb, |v, _c| walks::back_pair::<K, _, _>(
                    v,
                    (ds1, &dy1),
                    (ds2, &dy2),
                    &mut sums
                ))
            },
        );
        Some(((ds1, dy1, sums.0.total()), (ds2, dy2, sums.1.total())))
    }
}

impl BackSums {
    /// The sums over every lane.
    fn total(&self) -> Totals {
        Totals {
            wdz2: self.wdz2.sum(W),
            cx_local: self.cx_local.sum(W),
            hz: self.hz.sum(W),
        }
    }
}

/// [`BackSums`] summed over the lanes.
#[derive(Clone, Copy, Debug)]
struct Totals {
    wdz2: f64,
    cx_local: f64,
    hz: f64,
}
