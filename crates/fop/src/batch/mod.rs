//! Solving many independent problems across threads, one problem per SIMD lane, results in
//! input order.
//!
//! Grasp planners score 10⁵–10⁷ candidate grasps of one hand: many problems with the same
//! number of contacts, contact model and objective. Each worker runs them through a
//! problem-per-lane engine ([`engine`]): four problems at once with AVX2, every lane doing the
//! same arithmetic on another grasp, a lane whose problem ends taking the next at once.
//! Problems of the same shape (M, contact model, objective) share an engine; mixed input is
//! grouped, and answers come back in input order. Problems the lanes do not take (mixed point
//! and soft contacts, rank-deficient geometry, a zero wrench, force bounds, `Method::Barrier`) go through a
//! reused [`Solver`], as does everything with [`BatchSolver::lanes`] off, and a problem whose
//! lane ends in numerical trouble is solved again by it (its `Auto` method then falls back to
//! the barrier method, as it does for a problem outside the lanes). After each worker
//! has seen the largest problem of each shape nothing is allocated beyond what the caller
//! keeps of each answer.
//!
//! Every answer from the lanes has the one-problem path's status and a certified bracket
//! (lower bound ≤ F* ≤ value within the tolerance); its bits depend only on its problem, not
//! on the problems beside it, nor on the number of threads.
//!
//! ```
//! use fop::batch::BatchSolver;
//! use fop::{Contact, Problem, Settings, Status};
//! let c = |p: [f64; 3], n: [f64; 3]| Contact::point(p, n, 0.5);
//! let grasp = |load: f64| Problem {
//!     contacts: vec![
//!         c([0.05, 0.0, 0.0], [-1.0, 0.0, 0.0]),
//!         c([-0.05, 0.0, 0.0], [1.0, 0.0, 0.0]),
//!         c([0.0, 0.05, 0.0], [0.0, -1.0, 0.0]),
//!     ],
//!     wrench: [0.0, 0.0, -load, 0.0, 0.0, 0.0],
//!     ..Problem::default()
//! };
//! let problems: Vec<Problem> = (1..=100).map(|k| grasp(0.1 * k as f64)).collect();
//! let batch = BatchSolver::new(Settings::default(), None).unwrap();
//! let answers = batch.solve(&problems);
//! assert_eq!(answers.len(), 100);
//! assert!(answers.iter().all(|a| a.as_ref().unwrap().status == Status::Optimal));
//! ```

mod engine;

use std::sync::Mutex;

use crate::model::{PointContact, SoftContact};
use crate::problem::{Contact, Field, Objective, Problem, SetupError};
use crate::settings::{Method, Settings};
use crate::solution::Solution;
use crate::solver::Solver;
use crate::solver::objective::{MaxForce, MaxNormal, SumForce, SumSquares};
use crate::solver::pd::Chunk;
use engine::{LaneEngine, Loaded};

/// Problems a worker takes at a time: large enough that handing out work costs nothing
/// next to solving and that the lanes rarely run short at the end of a chunk, small enough to
/// balance the load across workers.
const CHUNK: usize = 256;

/// Solves batches of independent problems, in parallel where the `parallel` feature is on.
pub struct BatchSolver {
    settings: Settings,
    #[cfg(feature = "parallel")]
    pool: Option<rayon::ThreadPool>,
    /// Idle workspaces, kept between batches so that a second batch allocates nothing.
    idle: Mutex<Vec<BatchWorker>>,
    /// Problems go through the problem-per-lane engine where it takes them.
    lanes: bool,
}

impl BatchSolver {
    /// A batch solver using `settings` for every problem (warm starts do not apply: the
    /// problems are independent). `threads`: how many workers (None: rayon's global pool,
    /// one per core).
    pub fn new(settings: Settings, threads: Option<usize>) -> Result<Self, SetupError> {
        settings.validate()?;
        let settings = Settings {
            warm_start: false,
            ..settings
        };
        #[cfg(feature = "parallel")]
        let pool = match threads {
            None => None,
            Some(0) => {
                return Err(SetupError::global(
                    Field::Setting,
                    "threads must be at least 1",
                ));
            }
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|_| {
                        SetupError::global(Field::Setting, "could not start the worker threads")
                    })?,
            ),
        };
        #[cfg(not(feature = "parallel"))]
        if threads == Some(0) {
            return Err(SetupError::global(
                Field::Setting,
                "threads must be at least 1",
            ));
        }
        Ok(Self {
            settings,
            #[cfg(feature = "parallel")]
            pool,
            idle: Mutex::new(Vec::new()),
            lanes: true,
        })
    }

    /// Whether problems go through the problem-per-lane engine (default: on). Off, every
    /// problem is solved by the one-problem path ([`Solver::solve_cold`] on a reused
    /// solver), as before the lanes: for comparisons.
    pub fn lanes(mut self, on: bool) -> Self {
        self.lanes = on;
        self
    }

    /// The settings every problem is solved with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Solves every problem; answers (or the setup error naming the bad field) in input
    /// order.
    pub fn solve(&self, problems: &[Problem]) -> Vec<Result<Solution, SetupError>> {
        let mut out: Vec<Result<Solution, SetupError>> = (0..problems.len())
            .map(|_| Err(SetupError::global(Field::Contacts, "not solved")))
            .collect();
        self.solve_with(
            &mut out,
            |i, p| p.clone_from(&problems[i]),
            |_, r, o| *o = r.cloned().map_err(Clone::clone),
        );
        out
    }

    /// The general form: `out.len()` problems, problem i written by `fill(i, buffer)` into a
    /// reused [`Problem`] (so building it need not allocate either), its answer passed to
    /// `write(i, answer, &mut out[i])` to keep what the caller needs. Nothing is allocated
    /// per problem once each worker has seen the largest problem, apart from what `fill`
    /// and `write` allocate.
    pub fn solve_with<O, F, W>(&self, out: &mut [O], fill: F, write: W)
    where
        O: Send,
        F: Fn(usize, &mut Problem) + Sync,
        W: Fn(usize, Result<&Solution, &SetupError>, &mut O) + Sync,
    {
        let run = |start: usize, chunk: &mut [O]| {
            let mut ws = self.take();
            ws.solve_with(
                chunk,
                |k, p| fill(start + k, p),
                |k, r, o| write(start + k, r, o),
            );
            self.give(ws);
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            let work = |out: &mut [O]| {
                out.par_chunks_mut(CHUNK)
                    .enumerate()
                    .for_each(|(c, chunk)| run(c * CHUNK, chunk))
            };
            match &self.pool {
                Some(pool) => pool.install(|| work(out)),
                None => work(out),
            }
        }
        #[cfg(not(feature = "parallel"))]
        for (c, chunk) in out.chunks_mut(CHUNK).enumerate() {
            run(c * CHUNK, chunk);
        }
    }
}

impl BatchSolver {
    /// An idle workspace, or a new one.
    fn take(&self) -> BatchWorker {
        let idle = self.idle.lock().ok().and_then(|mut v| v.pop());
        idle.unwrap_or_else(|| BatchWorker::with_valid(self.settings).lanes(self.lanes))
    }

    /// Returns a workspace for the next chunk or batch.
    fn give(&self, ws: BatchWorker) {
        if let Ok(mut v) = self.idle.lock() {
            v.push(ws);
        }
    }
}

/// The batch path on the calling thread: one worker's lane engines (one per shape seen),
/// reused solver and problem buffer. [`BatchSolver`] runs one per thread; a caller with
/// workers of its own (`fop solve`) keeps one in each.
pub struct BatchWorker {
    settings: Settings,
    /// Problems go through the lanes where they take them (see [`BatchSolver::lanes`]).
    lanes: bool,
    solver: Solver,
    problem: Problem,
    /// One engine per shape seen.
    engines: Vec<(Shape, Lanes)>,
    /// The problems of the current batch whose lanes ended in numerical trouble, solved
    /// again by `solver` (whose `Auto` method then falls back to the barrier method; the
    /// lanes do not).
    retry: Vec<usize>,
}

/// Lanes in numerical trouble kept without allocating in one batch (more grow the list).
const RETRY_CAPACITY: usize = 64;

/// A lane answer the one-problem path tries again: numerical trouble, not a step budget
/// spent (the one-problem path would spend the same budget again).
fn undecided(sol: &Solution) -> bool {
    sol.status == crate::solution::Status::NumericalTrouble
}

impl BatchWorker {
    /// A worker solving every problem with `settings`, cold (the problems are independent).
    pub fn new(settings: Settings) -> Result<Self, SetupError> {
        settings.validate()?;
        Ok(Self::with_valid(settings))
    }

    fn with_valid(settings: Settings) -> Self {
        let settings = Settings {
            warm_start: false,
            ..settings
        };
        Self {
            settings,
            lanes: settings.method != Method::Barrier,
            solver: Solver::with_settings(settings).expect("settings were validated"),
            problem: Problem::default(),
            engines: Vec::new(),
            retry: Vec::with_capacity(RETRY_CAPACITY),
        }
    }

    /// Whether problems go through the problem-per-lane engine (default: on, except with
    /// [`Method::Barrier`]); see [`BatchSolver::lanes`].
    pub fn lanes(mut self, on: bool) -> Self {
        self.lanes = on && self.settings.method != Method::Barrier;
        self
    }

    /// [`BatchSolver::solve_with`] on this thread: `out.len()` problems, problem i written
    /// by `fill(i, buffer)`, its answer passed to `write(i, answer, &mut out[i])`. The lanes
    /// finish problems out of order, so `write` is called in any order, once per problem.
    pub fn solve_with<O, F, W>(&mut self, out: &mut [O], mut fill: F, mut write: W)
    where
        F: FnMut(usize, &mut Problem),
        W: FnMut(usize, Result<&Solution, &SetupError>, &mut O),
    {
        let mut retry = std::mem::take(&mut self.retry);
        retry.clear();
        for i in 0..out.len() {
            fill(i, &mut self.problem);
            let taken = if self.lanes {
                let settings = self.settings;
                self.lanes_take(i, &settings, &mut |j, sol| {
                    if undecided(sol) {
                        retry.push(j);
                    } else {
                        write(j, Ok(sol), &mut out[j]);
                    }
                })
            } else {
                Ok(false)
            };
            match taken {
                Ok(true) => {}
                Ok(false) => match self.solver.load(&self.problem) {
                    Ok(()) => write(i, Ok(self.solver.solve_cold()), &mut out[i]),
                    Err(e) => write(i, Err(&e), &mut out[i]),
                },
                Err(e) => write(i, Err(&e), &mut out[i]),
            }
        }
        for (_, engine) in self.engines.iter_mut() {
            engine.drain(&mut |j, sol| {
                if undecided(sol) {
                    retry.push(j);
                } else {
                    write(j, Ok(sol), &mut out[j]);
                }
            });
        }
        // A lane in numerical trouble gets the one-problem path's answer, which is what a
        // problem outside the lanes gets.
        for &j in &retry {
            fill(j, &mut self.problem);
            match self.solver.load(&self.problem) {
                Ok(()) => write(j, Ok(self.solver.solve_cold()), &mut out[j]),
                Err(e) => write(j, Err(&e), &mut out[j]),
            }
        }
        self.retry = retry;
    }

    /// Puts the problem in the buffer, the caller's problem `index`, into a lane of its
    /// shape's engine, first running that engine until a lane is free (answers to `done`).
    /// Ok(false): the lanes do not take it (the one-problem path does); Err: bad input.
    fn lanes_take(
        &mut self,
        index: usize,
        settings: &Settings,
        done: &mut dyn FnMut(usize, &Solution),
    ) -> Result<bool, SetupError> {
        let Some(shape) = Shape::of(&self.problem) else {
            return Ok(false);
        };
        let at = match self.engines.iter().position(|(s, _)| *s == shape) {
            Some(at) => at,
            None => {
                self.engines.push((shape, Lanes::new(shape, *settings)));
                self.engines.len() - 1
            }
        };
        let engine = &mut self.engines[at].1;
        let lane = loop {
            if let Some(l) = engine.free_lane() {
                break l;
            }
            engine.step(done);
        };
        Ok(engine.load(lane, index, &self.problem)? == Loaded::Lane)
    }
}

/// What problems an engine serves: M contacts, all point or all soft, one objective.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Shape {
    m: usize,
    soft: bool,
    objective: Objective,
}

impl Shape {
    /// The problem's shape, if the lanes take problems of it (not empty, one contact model).
    fn of(p: &Problem) -> Option<Self> {
        let first = p.contacts.first()?;
        let soft = first.torsion.is_some();
        if p.contacts.iter().any(|c| c.torsion.is_some() != soft) {
            return None;
        }
        Some(Self {
            m: p.contacts.len(),
            soft,
            objective: p.objective,
        })
    }
}

/// A lane engine of each shape's type: the contact model and the objective fix the
/// dimensions of its cones.
enum Lanes {
    PointMax(LaneEngine<MaxForce, PointContact, Chunk<3, 4>, 3>),
    PointSum(LaneEngine<SumForce, PointContact, Chunk<3, 4>, 3>),
    PointSquares(LaneEngine<SumSquares, PointContact, Chunk<3, 5>, 3>),
    PointNormal(LaneEngine<MaxNormal, PointContact, Chunk<3, 1>, 3>),
    SoftMax(LaneEngine<MaxForce, SoftContact, Chunk<4, 5>, 4>),
    SoftSum(LaneEngine<SumForce, SoftContact, Chunk<4, 5>, 4>),
    SoftSquares(LaneEngine<SumSquares, SoftContact, Chunk<4, 6>, 4>),
    SoftNormal(LaneEngine<MaxNormal, SoftContact, Chunk<4, 1>, 4>),
}

/// Runs `$body` with `$e` the engine of whichever type `$lanes` holds.
macro_rules! each_engine {
    ($lanes:expr, $e:ident => $body:expr) => {
        match $lanes {
            Lanes::PointMax($e) => $body,
            Lanes::PointSum($e) => $body,
            Lanes::PointSquares($e) => $body,
            Lanes::PointNormal($e) => $body,
            Lanes::SoftMax($e) => $body,
            Lanes::SoftSum($e) => $body,
            Lanes::SoftSquares($e) => $body,
            Lanes::SoftNormal($e) => $body,
        }
    };
}

impl Lanes {
    fn new(shape: Shape, settings: Settings) -> Self {
        let m = shape.m;
        match (shape.soft, shape.objective) {
            (false, Objective::MaxForce) => Lanes::PointMax(LaneEngine::new(m, settings)),
            (false, Objective::SumForce) => Lanes::PointSum(LaneEngine::new(m, settings)),
            (false, Objective::SumSquares) => Lanes::PointSquares(LaneEngine::new(m, settings)),
            (false, Objective::MaxNormal) => Lanes::PointNormal(LaneEngine::new(m, settings)),
            (true, Objective::MaxForce) => Lanes::SoftMax(LaneEngine::new(m, settings)),
            (true, Objective::SumForce) => Lanes::SoftSum(LaneEngine::new(m, settings)),
            (true, Objective::SumSquares) => Lanes::SoftSquares(LaneEngine::new(m, settings)),
            (true, Objective::MaxNormal) => Lanes::SoftNormal(LaneEngine::new(m, settings)),
        }
    }

    fn free_lane(&self) -> Option<usize> {
        each_engine!(self, e => e.free_lane())
    }

    fn step(&mut self, done: &mut dyn FnMut(usize, &Solution)) {
        each_engine!(self, e => e.step(done))
    }

    fn drain(&mut self, done: &mut dyn FnMut(usize, &Solution)) {
        each_engine!(self, e => e.drain(done))
    }

    fn load(&mut self, lane: usize, index: usize, p: &Problem) -> Result<Loaded, SetupError> {
        match self {
            Lanes::PointMax(e) => e.load(lane, index, p, point_cone),
            Lanes::PointSum(e) => e.load(lane, index, p, point_cone),
            Lanes::PointSquares(e) => e.load(lane, index, p, point_cone),
            Lanes::PointNormal(e) => e.load(lane, index, p, point_cone),
            Lanes::SoftMax(e) => e.load(lane, index, p, soft_cone),
            Lanes::SoftSum(e) => e.load(lane, index, p, soft_cone),
            Lanes::SoftSquares(e) => e.load(lane, index, p, soft_cone),
            Lanes::SoftNormal(e) => e.load(lane, index, p, soft_cone),
        }
    }
}

fn point_cone(c: &Contact) -> PointContact {
    PointContact { mu: c.mu }
}

fn soft_cone(c: &Contact) -> SoftContact {
    crate::solver::soft_cone(c.mu, c.torsion.unwrap_or(1.0))
}
