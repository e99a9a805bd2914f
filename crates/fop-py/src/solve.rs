//! `fop.solve`, `fop.Solver` and `fop.solve_batch`. Every solve releases the GIL.
//!
//! Batches are solved in chunks of about [`CHUNK_TARGET`] of work each; between chunks the
//! calling thread takes the GIL back and checks for signals, so Ctrl-C raises
//! `KeyboardInterrupt` within about that time (plus one chunk) even in a batch of millions,
//! with every worker thread idle again ([`in_chunks`]).

use std::cell::Cell;
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use fop::batch::BatchSolver;
use pyo3::exceptions::{PyIndexError, PyKeyboardInterrupt, PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::convert::{opt_number, settings, setup_error, type_name, vector};
use crate::solution::PySolution;
use crate::types::{PyContact, PyProblem};

/// Solves one problem from scratch and returns its `Solution` (setup and solve time in
/// `solve_time_us`, as `fop solve` reports it).
///
/// `rel_tol`: stop once value − lower_bound ≤ rel_tol·lower_bound (1e-10 … 0.5); `abs_tol`:
/// or once the gap is below this (default 1e-9, objective units, at most 1e-3); `method`: "auto",
/// "primal-dual" or "barrier"; `max_newton_steps`: iteration cap. Raises `SetupError` naming
/// the contact and field of invalid input.
#[pyfunction]
#[pyo3(signature = (problem, rel_tol=1e-3, abs_tol=None, method="auto", max_newton_steps=200))]
pub fn solve(
    py: Python<'_>,
    problem: &Bound<'_, PyProblem>,
    rel_tol: f64,
    abs_tol: Option<f64>,
    method: &str,
    max_newton_steps: u32,
) -> PyResult<PySolution> {
    let settings = settings(rel_tol, abs_tol, method, max_newton_steps)?;
    let p = &problem.get().problem;
    let answer = py.detach(|| {
        let start = Instant::now();
        let mut solver = fop::Solver::new(p, settings)?;
        solver.solve();
        let us = start.elapsed().as_secs_f64() * 1e6;
        Ok::<_, fop::SetupError>((solver.solution().clone(), us))
    });
    let (sol, us) = answer.map_err(|e| setup_error(&e))?;
    Ok(PySolution::solved(sol, p.objective, us))
}

/// A solver for one grasp that follows changes: after `set_wrench` or `set_contact` the next
/// `solve` warm-starts from the last solution when that point is usable
/// (`Solution.warm_started` says whether it was), as `fop::Solver` in Rust.
///
/// Keyword arguments as for `fop.solve`, plus `warm_start` (default True). Building the
/// solver validates the problem (`SetupError`); `solve`, `set_wrench` and `set_contact`
/// allocate nothing inside the library.
///
/// A `Solver` may be shared by several threads: its calls take turns (each waits, without
/// holding the GIL, for the one in progress), so the answers are those of some order of the
/// calls. Sharing gains nothing in speed; for parallel solves give each thread its own
/// `Solver`, or use `solve_batch`.
#[pyclass(frozen, name = "Solver", module = "fop")]
pub struct PySolver {
    solver: Mutex<fop::Solver>,
}

impl PySolver {
    /// The solver, once no other thread is using it. Waits with the GIL released, so the
    /// thread in a solve can take the GIL back to return.
    fn lock(&self, py: Python<'_>) -> MutexGuard<'_, fop::Solver> {
        loop {
            match self.solver.try_lock() {
                Ok(g) => return g,
                // A panic inside the library leaves the solver as it was: keep using it.
                Err(TryLockError::Poisoned(p)) => return p.into_inner(),
                Err(TryLockError::WouldBlock) => {
                    // Wait for the call in progress without the GIL, then try again.
                    py.detach(|| drop(self.solver.lock()));
                }
            }
        }
    }

    fn timed_solve(&self, py: Python<'_>, cold: bool) -> PySolution {
        let mut solver = self.lock(py);
        let solver = &mut *solver;
        let (sol, us) = py.detach(|| {
            let start = Instant::now();
            if cold {
                solver.solve_cold();
            } else {
                solver.solve();
            }
            let us = start.elapsed().as_secs_f64() * 1e6;
            (solver.solution().clone(), us)
        });
        PySolution::solved(sol, solver.objective(), us)
    }

    fn index(&self, py: Python<'_>, i: isize) -> PyResult<usize> {
        let m = self.lock(py).num_contacts() as isize;
        let k = if i < 0 { i + m } else { i };
        if (0..m).contains(&k) {
            Ok(k as usize)
        } else {
            Err(PyIndexError::new_err(format!(
                "contact index {i} out of range for {m} contacts"
            )))
        }
    }
}

#[pymethods]
impl PySolver {
    #[new]
    #[pyo3(signature = (problem, rel_tol=1e-3, abs_tol=None, method="auto", max_newton_steps=200, warm_start=true))]
    fn new(
        problem: &Bound<'_, PyProblem>,
        rel_tol: f64,
        abs_tol: Option<f64>,
        method: &str,
        max_newton_steps: u32,
        warm_start: bool,
    ) -> PyResult<Self> {
        let settings = fop::Settings {
            warm_start,
            ..settings(rel_tol, abs_tol, method, max_newton_steps)?
        };
        let solver =
            fop::Solver::new(&problem.get().problem, settings).map_err(|e| setup_error(&e))?;
        Ok(Self {
            solver: Mutex::new(solver),
        })
    }

    /// Solves the problem as it stands, warm-started from the previous solution when there is
    /// one (and warm_start=True). `solve_time_us` is the solve alone.
    fn solve(&self, py: Python<'_>) -> PySolution {
        self.timed_solve(py, false)
    }

    /// Solves from scratch, ignoring any previous solution.
    fn solve_cold(&self, py: Python<'_>) -> PySolution {
        self.timed_solve(py, true)
    }

    /// Replaces the external wrench (6,); the next solve warm-starts.
    fn set_wrench(&self, py: Python<'_>, wrench: &Bound<'_, PyAny>) -> PyResult<()> {
        let w = vector::<6>(wrench, "wrench")?;
        self.lock(py).set_wrench(w).map_err(|e| setup_error(&e))
    }

    /// Replaces contact `index` (negative counts from the end). A point contact stays a point
    /// contact and a soft one soft (`SetupError` otherwise).
    fn set_contact(
        &self,
        py: Python<'_>,
        index: isize,
        contact: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let i = self.index(py, index)?;
        let c = contact.cast::<PyContact>().map_err(|_| {
            PyTypeError::new_err(format!(
                "contact: expected a fop.Contact, got {}",
                type_name(contact)
            ))
        })?;
        self.lock(py)
            .set_contact(i, &c.get().0)
            .map_err(|e| setup_error(&e))
    }

    /// Changes the friction coefficient of contact `index`.
    fn set_mu(&self, py: Python<'_>, index: isize, mu: f64) -> PyResult<()> {
        let i = self.index(py, index)?;
        self.lock(py).set_mu(i, mu).map_err(|e| setup_error(&e))
    }

    /// Early-exit targets (objective units): stop once forces below `upper` are found
    /// (status "upper_target_met"), or once the optimum is proven above `lower`
    /// ("lower_target_exceeded"). None clears a target.
    #[pyo3(signature = (upper=None, lower=None))]
    fn set_targets(
        &self,
        py: Python<'_>,
        upper: Option<&Bound<'_, PyAny>>,
        lower: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let u = opt_number(upper, "upper")?;
        let l = opt_number(lower, "lower")?;
        if u.is_some_and(f64::is_nan) || l.is_some_and(f64::is_nan) {
            return Err(PyValueError::new_err("targets must not be NaN"));
        }
        self.lock(py).set_targets(u, l);
        Ok(())
    }

    /// Changes the tolerances (validated as at construction).
    #[pyo3(signature = (rel_tol, abs_tol=None))]
    fn set_tolerances(&self, py: Python<'_>, rel_tol: f64, abs_tol: Option<f64>) -> PyResult<()> {
        let abs = abs_tol.unwrap_or(fop::Settings::default().abs_tol);
        self.lock(py)
            .set_tolerances(rel_tol, abs)
            .map_err(|e| setup_error(&e))
    }

    /// Forgets the last solution, so the next solve starts cold.
    fn reset_warm_start(&self, py: Python<'_>) {
        self.lock(py).reset_warm_start();
    }

    /// The current external wrench (6,).
    #[getter]
    fn wrench<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        let w = self.lock(py).wrench();
        numpy::PyArray1::from_slice(py, &w)
    }

    /// Number of contacts.
    #[getter]
    fn num_contacts(&self, py: Python<'_>) -> usize {
        self.lock(py).num_contacts()
    }

    /// Independent equilibrium directions (6 unless the grasp geometry is degenerate).
    #[getter]
    fn rank(&self, py: Python<'_>) -> usize {
        self.lock(py).rank()
    }

    /// The objective's name.
    #[getter]
    fn objective(&self, py: Python<'_>) -> &'static str {
        self.lock(py).objective().name()
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let s = self.lock(py);
        format!(
            "Solver({} contacts, objective={:?}, wrench={:?})",
            s.num_contacts(),
            s.objective().name(),
            s.wrench()
        )
    }
}

/// Work per chunk of a batch: short enough that Ctrl-C is noticed at once, long enough that
/// the pauses between chunks cost nothing.
pub const CHUNK_TARGET: Duration = Duration::from_millis(25);

/// Runs `solve(start, end)` over `0..n` in chunks of about [`CHUNK_TARGET`] (sized from the
/// time the previous chunk took), each with the GIL released; between chunks it checks for
/// signals. A `KeyboardInterrupt` (Ctrl-C) comes out as one saying how far `what` got; the
/// solver's workers are all idle by then (each chunk returns only once its problems are done).
pub fn in_chunks(
    py: Python<'_>,
    n: usize,
    what: &str,
    mut solve: impl FnMut(usize, usize) + Send,
) -> PyResult<()> {
    let mut chunk = 256;
    let mut start = 0;
    while start < n {
        let end = (start + chunk).min(n);
        let t = Instant::now();
        py.detach(|| solve(start, end));
        let took = t.elapsed().max(Duration::from_micros(1));
        let per = took.as_secs_f64() / (end - start) as f64;
        chunk = ((CHUNK_TARGET.as_secs_f64() / per) as usize).clamp(16, 1 << 20);
        start = end;
        if start < n
            && let Err(e) = py.check_signals()
        {
            if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                let k = PyKeyboardInterrupt::new_err(format!(
                    "{what} interrupted after {start} of {n} problems"
                ));
                k.set_cause(py, Some(e));
                return Err(k);
            }
            return Err(e);
        }
    }
    Ok(())
}

/// The batch solver for these settings and thread count, kept between calls so that its
/// per-worker workspaces are reused (one entry: the last settings used).
pub fn batch_solver(settings: fop::Settings, threads: Option<usize>) -> PyResult<Arc<BatchSolver>> {
    type Cached = Option<(fop::Settings, Option<usize>, Arc<BatchSolver>)>;
    static CACHE: Mutex<Cached> = Mutex::new(None);
    let mut cache = CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((s, t, b)) = cache.as_ref()
        && *s == settings
        && *t == threads
    {
        return Ok(Arc::clone(b));
    }
    let b = Arc::new(BatchSolver::new(settings, threads).map_err(|e| setup_error(&e))?);
    *cache = Some((settings, threads, Arc::clone(&b)));
    Ok(b)
}

/// Checks a `threads` argument (None: one worker per core).
pub fn threads_arg(threads: Option<i64>) -> PyResult<Option<usize>> {
    match threads {
        None => Ok(None),
        Some(n) if n >= 1 => Ok(Some(n as usize)),
        Some(n) => Err(PyValueError::new_err(format!(
            "threads: must be at least 1 (or None for all cores), got {n}"
        ))),
    }
}

thread_local! {
    /// When the current batch member's setup began (per worker thread).
    static STARTED: Cell<Option<Instant>> = const { Cell::new(None) };
}

/// Solves independent problems across threads with the GIL released; answers in input
/// order. Each problem is solved cold, as by `fop.solve`. Ctrl-C interrupts it within about
/// 25 ms (`KeyboardInterrupt`, saying how many problems were done).
///
/// A problem the solver rejects does not stop the batch: its `Solution` has status "error"
/// and `error` names the contact and field (`fop.solve` raises `SetupError` instead).
/// `threads`: worker count (None: one per core).
#[pyfunction]
#[pyo3(signature = (problems, rel_tol=1e-3, abs_tol=None, method="auto", max_newton_steps=200, threads=None))]
pub fn solve_batch(
    py: Python<'_>,
    problems: &Bound<'_, PyAny>,
    rel_tol: f64,
    abs_tol: Option<f64>,
    method: &str,
    max_newton_steps: u32,
    threads: Option<i64>,
) -> PyResult<Vec<PySolution>> {
    let settings = settings(rel_tol, abs_tol, method, max_newton_steps)?;
    let batch = batch_solver(settings, threads_arg(threads)?)?;
    let mut items = Vec::new();
    for (i, p) in problems.try_iter()?.enumerate() {
        let p = p?;
        let b = p.cast_into::<PyProblem>().map_err(|e| {
            PyTypeError::new_err(format!(
                "problems[{i}]: expected a fop.Problem, got {}",
                type_name(e.into_inner().as_any())
            ))
        })?;
        items.push(b);
    }
    let refs: Vec<&fop::Problem> = items.iter().map(|b| &b.get().problem).collect();
    let mut out: Vec<Option<(Result<fop::Solution, String>, f64)>> =
        (0..refs.len()).map(|_| None).collect();
    in_chunks(py, refs.len(), "solve_batch", |start, end| {
        batch.solve_with(
            &mut out[start..end],
            |i, p| {
                p.clone_from(refs[start + i]);
                STARTED.set(Some(Instant::now()));
            },
            |_, answer, o| {
                let us = STARTED
                    .get()
                    .map_or(f64::NAN, |t| t.elapsed().as_secs_f64() * 1e6);
                *o = Some(match answer {
                    Ok(s) => (Ok(s.clone()), us),
                    Err(e) => (Err(e.to_string()), f64::NAN),
                });
            },
        )
    })?;
    Ok(out
        .into_iter()
        .zip(&refs)
        .map(|(o, p)| match o {
            Some((Ok(s), us)) => PySolution::solved(s, p.objective, us),
            Some((Err(e), _)) => PySolution::rejected(e, p.objective, p.contacts.len()),
            None => PySolution::rejected("not solved".into(), p.objective, p.contacts.len()),
        })
        .collect())
}
