//! The problem-per-lane engine: the primal–dual method of `solver/pd/` run on [`W`] problems
//! of the same shape at once, one problem per SIMD lane.
//!
//! The one-problem engine puts the contacts of one problem in the lanes; at M = 5 its second
//! chunk of four lanes holds one contact and three lanes of padding. Here chunk i holds
//! contact i of every lane's problem, so every lane does useful work, and the reduced 7×7
//! system, the residuals, the step lengths and every scalar of the method become lane
//! vectors too. The per-contact kernels are the one-problem engine's own (`Chunk`'s
//! methods, all lane by lane); what differs is what is summed across lanes (nothing: each
//! lane is a problem) and that every decision is made lane by lane. A lane whose problem
//! ends (optimal, infeasible, target met, limit) takes the next problem at the next
//! [`LaneEngine::step`], so no lane waits for the slowest.
//!
//! Every answer is certified exactly as the one-problem path's (`solver/pd/termination.rs`):
//! forces corrected onto the equilibrium and into the cones give the value, the dual
//! function of y/τ gives the bound, an infeasible answer's y is checked against every dual
//! cone. Every lane's arithmetic depends on its own problem only, so an answer does not
//! depend on the problems beside it (the tests check this bit for bit).
//!
//! One concern to a file:
//! - `kernel.rs`: the per-contact half of every walk, behind the trait the driver uses;
//! - `load.rs`: a problem's data into a lane (internal units, rows, rank check);
//! - `init.rs`: the initial point of the lanes just loaded;
//! - `step.rs`: one predictor–corrector iteration of every lane;
//! - `reduced.rs`: every lane's reduced system;
//! - `finish.rs`: stop tests, primal points, certificates and answers.
//!
//! Problems whose geometry is (nearly) rank-deficient, or whose wrench is zero, are left to
//! the one-problem path ([`Loaded::Elsewhere`]): its frame rotates null directions out, which
//! lanes do not.

mod finish;
mod init;
mod kernel;
mod load;
mod reduced;
mod step;

pub(crate) use kernel::LaneKernel;
pub(crate) use load::Loaded;

use std::marker::PhantomData;

use nalgebra::{Matrix3, Matrix6, Vector6};

use crate::lane_soc::V;
use crate::lanes::{F, Isa, Mask, W};
use crate::model::{Bounds, ContactModel};
use crate::settings::Settings;
use crate::solution::Solution;
use crate::solver::pd::{DualCone, Form, Rules};
use reduced::LaneFactor;

/// The embedding's global variables, lane by lane (see `solver/pd/vars.rs`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Globals {
    pub y: [F; 6],
    pub sigma: F,
    pub tau: F,
    pub kappa: F,
    /// The constant solve's steps of y and σ.
    pub y1: [F; 6],
    pub sigma1: F,
}

impl Default for Globals {
    fn default() -> Self {
        Self {
            y: [F::zero(); 6],
            sigma: F::zero(),
            tau: F::splat(1.0),
            kappa: F::splat(1.0),
            y1: [F::zero(); 6],
            sigma1: F::zero(),
        }
    }
}

impl Globals {
    /// Lane `l` of every variable set to its value before the initial point.
    fn reset_lane(&mut self, l: usize) {
        for r in 0..6 {
            self.y[r].0[l] = 0.0;
            self.y1[r].0[l] = 0.0;
        }
        self.sigma.0[l] = 0.0;
        self.sigma1.0[l] = 0.0;
        self.tau.0[l] = 1.0;
        self.kappa.0[l] = 1.0;
    }
}

/// What the engine keeps of the problem in one lane besides its chunks' data.
#[derive(Clone, Copy, Debug)]
struct Lane {
    /// The caller's index of the problem (None: the lane is empty).
    index: Option<usize>,
    /// Loaded (or restarted) since the last iteration: needs its initial point.
    fresh: bool,
    /// Iterations of every run of this problem, and of the current run.
    iterations: u32,
    run_iterations: u32,
    /// μ at the initial point; whether solves are refined.
    mu0: f64,
    refine: bool,
    /// Best lower bound proved in this run and the normalised dual vector that proves it.
    best_bound: f64,
    best_dual: Vector6<f64>,
    /// The step of the last iteration, taken at the next walk over the contacts.
    pending: f64,
    /// One internal force unit in user units; whether the run is the restart in the units
    /// of its forces.
    scale: f64,
    restarted: bool,
    /// Tolerances, targets and budget in this lane's internal units.
    rules: Rules,
    /// Internal rows = `pre` · user rows (torque origin at the contacts' centroid, torque
    /// rows divided by the grasp's length).
    pre: Matrix6<f64>,
    /// The problem's wrench in internal rows, before dividing by the force unit.
    w_rows: Vector6<f64>,
}

impl Default for Lane {
    fn default() -> Self {
        Self {
            index: None,
            fresh: false,
            iterations: 0,
            run_iterations: 0,
            mu0: 1.0,
            refine: false,
            best_bound: 0.0,
            best_dual: Vector6::zeros(),
            pending: 0.0,
            scale: 1.0,
            restarted: false,
            rules: Rules {
                abs_tol: 0.0,
                rel_tol: 0.0,
                upper_target: None,
                lower_target: None,
                budget: 0,
            },
            pre: Matrix6::identity(),
            w_rows: Vector6::zeros(),
        }
    }
}

/// The engine for problems of M contacts of model C (D force components) and objective K,
/// W at a time, with per-contact kernels Ch. Sized for M at construction; a
/// [`LaneEngine::step`] allocates nothing.
pub(crate) struct LaneEngine<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> {
    m: usize,
    settings: Settings,
    /// Kernel i holds contact i of every lane's problem.
    chunks: Vec<Ch>,
    /// Contact i's cone, bounds (user and internal units) and rotation (columns x, y, n) in
    /// each lane.
    cones: Vec<[C; W]>,
    bounds_user: Vec<[Bounds; W]>,
    bounds: Vec<[Bounds; W]>,
    rot: Vec<[Matrix3<f64>; W]>,
    /// The forces of each lane's primal point (internal units), by contact.
    forces: Vec<V<D>>,
    g: Globals,
    /// Every lane's wrench in internal rows and units.
    w: [F; 6],
    /// Every lane's (A Aᵀ)⁻¹ in internal rows, for the least-norm equilibrium correction.
    gram_inv: [[F; 6]; 6],
    /// This iteration's reduced factors.
    factor: LaneFactor,
    lanes: [Lane; W],
    isa: Isa,
    /// The answer handed out for a lane that ends.
    solution: Solution,
    _objective: PhantomData<K>,
}

impl<K: Form, C: LaneCone<D>, Ch: LaneKernel<K, C, D>, const D: usize> LaneEngine<K, C, Ch, D> {
    /// An engine for problems of `m` contacts, solved with `settings` (allocates all its
    /// storage).
    pub fn new(m: usize, settings: Settings) -> Self {
        let chunks = vec![Ch::empty(); m];
        let cone = C::unit_cone();
        let dims = vec![D; m];
        let unbounded = Bounds {
            max: f64::INFINITY,
            min: f64::NEG_INFINITY,
        };
        Self {
            m,
            settings,
            chunks,
            cones: vec![[cone; W]; m],
            bounds_user: vec![[unbounded; W]; m],
            bounds: vec![[unbounded; W]; m],
            rot: vec![[Matrix3::identity(); W]; m],
            forces: vec![[F::zero(); D]; m],
            g: Globals::default(),
            w: [F::zero(); 6],
            gram_inv: [[F::zero(); 6]; 6],
            factor: LaneFactor::default(),
            lanes: [Lane::default(); W],
            isa: Isa::detect(),
            solution: Solution::new(&dims),
            _objective: PhantomData,
        }
    }

    /// The first empty lane, if any.
    pub fn free_lane(&self) -> Option<usize> {
        self.lanes.iter().position(|l| l.index.is_none())
    }

    /// Whether no lane holds a problem.
    pub fn is_idle(&self) -> bool {
        self.lanes.iter().all(|l| l.index.is_none())
    }

    /// The lanes holding a problem.
    fn live(&self) -> Mask {
        let mut m = Mask::default();
        for (l, lane) in self.lanes.iter().enumerate() {
            m.set(l, lane.index.is_some());
        }
        m
    }

    /// Runs the problems in the lanes until every lane has ended, handing each answer to
    /// `done` with the caller's index.
    pub fn drain(&mut self, done: &mut dyn FnMut(usize, &Solution)) {
        while !self.is_idle() {
            self.step(done);
        }
    }
}

/// What a contact model needs beyond the kernels' [`DualCone`]: a harmless cone for empty
/// lanes.
pub(crate) trait LaneCone<const D: usize>: DualCone<D> + ContactModel<D> {
    /// A valid cone (μ = 1) for lanes that hold no problem.
    fn unit_cone() -> Self;
}

impl LaneCone<3> for crate::model::PointContact {
    fn unit_cone() -> Self {
        Self { mu: 1.0 }
    }
}

impl LaneCone<4> for crate::model::SoftContact {
    fn unit_cone() -> Self {
        Self {
            mu: 1.0,
            sigma: 1.0,
        }
    }
}
