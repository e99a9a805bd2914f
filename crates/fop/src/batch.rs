//! Solving many independent problems across threads: one solver workspace per worker,
//! reused from problem to problem, results in input order.
//!
//! Grasp planners score 10⁵–10⁷ candidate grasps; building a [`Solver`] per candidate would
//! allocate its buffers every time. Here each worker owns one solver and [`Solver::load`]s
//! the next problem into it, so after the first few problems no allocation happens beyond
//! what the caller keeps of each answer.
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

use std::sync::Mutex;

use crate::problem::{Field, Problem, SetupError};
use crate::settings::Settings;
use crate::solution::Solution;
use crate::solver::Solver;

/// Problems a worker takes at a time: large enough that handing out work costs nothing
/// next to solving, small enough to balance the load across workers.
const CHUNK: usize = 64;

/// Solves batches of independent problems, in parallel where the `parallel` feature is on.
pub struct BatchSolver {
    settings: Settings,
    #[cfg(feature = "parallel")]
    pool: Option<rayon::ThreadPool>,
    /// Idle workspaces, kept between batches so that a second batch allocates nothing.
    idle: Mutex<Vec<Workspace>>,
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
        })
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
            for (k, o) in chunk.iter_mut().enumerate() {
                let i = start + k;
                fill(i, &mut ws.problem);
                match ws.solver.load(&ws.problem) {
                    Ok(()) => write(i, Ok(ws.solver.solve_cold()), o),
                    Err(e) => write(i, Err(&e), o),
                }
            }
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
    fn take(&self) -> Workspace {
        let idle = self.idle.lock().ok().and_then(|mut v| v.pop());
        idle.unwrap_or_else(|| Workspace::new(self.settings))
    }

    /// Returns a workspace for the next chunk or batch.
    fn give(&self, ws: Workspace) {
        if let Ok(mut v) = self.idle.lock() {
            v.push(ws);
        }
    }
}

/// One worker's reused solver and problem buffer.
struct Workspace {
    solver: Solver,
    problem: Problem,
}

impl Workspace {
    fn new(settings: Settings) -> Self {
        Self {
            solver: Solver::with_settings(settings).expect("settings were validated"),
            problem: Problem::default(),
        }
    }
}
