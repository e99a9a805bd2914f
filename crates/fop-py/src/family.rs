//! `fop.force_closure` and `fop.worst_case`: families of FOPs (`fop::family`).

use fop::family::{BoxOptions, ClosureOptions, Origin, UnitWrenches, Verdict};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::SolverError;
use crate::convert::{named_setup_error, settings, setup_error, vector};
use crate::types::{PyProblem, wrench_box_arg};

/// Whether the grasp of `problem` is in force closure (its wrench is ignored), and the
/// closure measure G: the largest optimal objective over the unit wrenches, so any wrench w
/// needs at most G·‖w‖₁ with the 12 axes (inf without closure).
///
/// `origin`: "global" (default: the unit torques are about the global origin, as in the
/// corpus), "centroid" (the contacts' centroid) or a point (3,). `wrenches`: "axes" (the 12
/// ±e_k) or "simplex" (7 vertices, fewer solves, no ‖w‖₁ meaning). `threads`: workers.
/// Returns `(is_closure, measure)`; raises `SolverError` when a unit solve stayed undecided.
#[pyfunction]
#[pyo3(signature = (problem, rel_tol=1e-3, abs_tol=None, method="auto", origin=None, wrenches="axes", threads=1))]
#[allow(clippy::too_many_arguments)]
pub fn force_closure(
    py: Python<'_>,
    problem: &Bound<'_, PyProblem>,
    rel_tol: f64,
    abs_tol: Option<f64>,
    method: &str,
    origin: Option<&Bound<'_, PyAny>>,
    wrenches: &str,
    threads: usize,
) -> PyResult<(bool, f64)> {
    let settings = settings(
        rel_tol,
        abs_tol,
        method,
        fop::Settings::default().max_newton_steps,
    )?;
    let origin = match origin {
        None => Origin::Global,
        Some(o) if o.is_none() => Origin::Global,
        Some(o) => match o.extract::<String>().ok().as_deref() {
            Some("global") => Origin::Global,
            Some("centroid") => Origin::Centroid,
            Some(other) => {
                return Err(PyValueError::new_err(format!(
                    "origin: expected \"global\", \"centroid\" or a point (3,), got {other:?}"
                )));
            }
            None => {
                let p = vector::<3>(o, "origin")?;
                if !p.iter().all(|v| v.is_finite()) {
                    return Err(named_setup_error(
                        "origin",
                        &format!("must be finite, got {p:?}"),
                    ));
                }
                Origin::Point(p)
            }
        },
    };
    let wrenches = match wrenches {
        "axes" => UnitWrenches::Axes,
        "simplex" => UnitWrenches::Simplex,
        other => {
            return Err(PyValueError::new_err(format!(
                "wrenches: expected \"axes\" or \"simplex\", got {other:?}"
            )));
        }
    };
    if threads == 0 {
        return Err(PyValueError::new_err("threads: must be at least 1"));
    }
    let opts = ClosureOptions {
        wrenches,
        origin,
        threads,
        ..ClosureOptions::default()
    };
    let p = &problem.get().problem;
    let closure = py
        .detach(|| fop::family::force_closure(p, settings, &opts))
        .map_err(|e| setup_error(&e))?;
    match closure.verdict {
        Verdict::Closure => Ok((true, closure.measure)),
        Verdict::NoClosure => Ok((false, f64::INFINITY)),
        Verdict::Undecided => Err(SolverError::new_err(format!(
            "force closure undecided: a unit solve ended without holding forces or a \
             certificate (G >= {})",
            closure.measure_lower
        ))),
    }
}

/// The worst case of a problem over a box of external wrenches (64 vertices and the centre,
/// warm-started and short-circuited): the largest optimum, certified in
/// [lower_bound, value]. `status` is "optimal", "infeasible"/"practically_infeasible" (some
/// wrench of the box cannot be held: value inf) or a failure status.
#[pyclass(frozen, name = "WorstCase", module = "fop")]
pub struct PyWorstCase(fop::family::WorstCase);

#[pymethods]
impl PyWorstCase {
    /// "optimal", "infeasible", "practically_infeasible", or a failure status.
    #[getter]
    fn status(&self) -> &'static str {
        self.0.status.name()
    }

    /// The largest optimum over the box (inf if some vertex cannot be held).
    #[getter]
    fn value(&self) -> f64 {
        self.0.value
    }

    /// Certified lower end: the worst case lies in [lower_bound, value].
    #[getter]
    fn lower_bound(&self) -> f64 {
        self.0.lower_bound
    }

    /// The worst wrench (6,) (or the one that cannot be held).
    #[getter]
    fn vertex<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.vertex)
    }

    /// Its number 0..63 (bit k set: component k at the upper corner), `fop.CENTRE` (64) for
    /// the centre, None if the family failed before any vertex.
    #[getter]
    fn vertex_index(&self) -> Option<usize> {
        self.0.vertex_index
    }

    /// FOPs solved.
    #[getter]
    fn fops(&self) -> usize {
        self.0.stats.fops
    }

    /// Newton steps over all members.
    #[getter]
    fn newton_steps(&self) -> u64 {
        self.0.stats.newton_steps
    }

    /// Members stopped early by the short-circuit.
    #[getter]
    fn short_circuited(&self) -> usize {
        self.0.stats.short_circuited
    }

    fn __repr__(&self) -> String {
        format!(
            "WorstCase(status={:?}, value={}, lower_bound={}, vertex_index={:?})",
            self.0.status.name(),
            self.0.value,
            self.0.lower_bound,
            self.0.vertex_index
        )
    }
}

/// The worst case of `problem` over `box`: a `fop.WrenchBox`, a `(lower, upper)` pair, or
/// None for the problem's own `wrench_box`. Options as `fop worst-case`: `warm_start`,
/// `short_circuit` (both default True), `threads`.
#[pyfunction]
#[pyo3(signature = (problem, r#box=None, rel_tol=1e-3, abs_tol=None, method="auto", warm_start=true, short_circuit=true, threads=1))]
#[allow(clippy::too_many_arguments)]
pub fn worst_case(
    py: Python<'_>,
    problem: &Bound<'_, PyProblem>,
    r#box: Option<&Bound<'_, PyAny>>,
    rel_tol: f64,
    abs_tol: Option<f64>,
    method: &str,
    warm_start: bool,
    short_circuit: bool,
    threads: usize,
) -> PyResult<PyWorstCase> {
    let settings = settings(
        rel_tol,
        abs_tol,
        method,
        fop::Settings::default().max_newton_steps,
    )?;
    let p = problem.get();
    let bx = match r#box {
        Some(b) if !b.is_none() => wrench_box_arg(b)?,
        _ => p.wrench_box.ok_or_else(|| {
            PyValueError::new_err("box: the problem has no wrench_box; pass box=fop.WrenchBox(...)")
        })?,
    };
    if threads == 0 {
        return Err(PyValueError::new_err("threads: must be at least 1"));
    }
    let opts = BoxOptions {
        warm_start,
        short_circuit,
        threads,
        ..BoxOptions::default()
    };
    let problem = &p.problem;
    let w = py
        .detach(|| {
            let mut solver = fop::Solver::new(problem, settings)?;
            fop::family::worst_case(&mut solver, &bx, &opts)
        })
        .map_err(|e| setup_error(&e))?;
    Ok(PyWorstCase(w))
}
