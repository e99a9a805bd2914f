//! `fop.Solution` and `fop.Certificate`.
//!
//! A solution keeps the library's answer and builds numpy arrays only when an attribute is
//! read (each read returns a new array), so a solve pays nothing for arrays nobody reads.
//!
//! Forces: `forces` is (M, 3), the local (f_x, f_y, f_z) of every contact; `torques` is (M,),
//! the torque τ about the normal of each soft contact (0 for point contacts, which cannot
//! apply one). `force(i)` gives contact i's local vector as the library has it: 3 numbers, or
//! 4 for a soft contact. `forces_global` is (M, 6): the force in the global frame, then the
//! moment τ·n̂ (as `Solution::force_global` and the `forces_global` field of `fop solve`).
//! All of them are NaN unless the forces hold the object (`feasible`), as `fop solve`
//! writes `null`.

use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;

use fop_models::result::SolveRecord;

/// What a solve produced: the library's solution, or the setup error of a batch member.
/// Nearly every answer is `Solved`; boxing it would cost an allocation per solve.
#[allow(clippy::large_enum_variant)]
enum Answer {
    Solved(fop::Solution),
    /// The setup error's message (a batch does not stop at one bad problem).
    Rejected(String),
}

/// The result of a solve.
///
/// `status`: "optimal", "infeasible", "practically_infeasible", "upper_target_met",
/// "lower_target_exceeded", "iteration_limit", "numerical_trouble" (the library's names), or
/// "error" for a problem a batch could not set up (`error` says why): the `status` of
/// `fop solve` and of the daemon client too. `outcome`: its class, "optimal", "infeasible"
/// (strictly or practically) or "error", as `fop solve` prints it. `value`: objective at
/// the returned forces (inf when infeasible). `lower_bound`: certified lower bound on the
/// optimum. `dual` (6,): the dual vector v (∂F*/∂w when optimal, the certificate's v when
/// infeasible). Forces are documented on `forces`, `torques` and `forces_global`.
#[pyclass(frozen, name = "Solution", module = "fop")]
pub struct PySolution {
    answer: Answer,
    objective: fop::Objective,
    num_contacts: usize,
    solve_time_us: f64,
}

impl PySolution {
    /// A solved problem.
    pub fn solved(sol: fop::Solution, objective: fop::Objective, solve_time_us: f64) -> Self {
        Self {
            num_contacts: sol.num_contacts(),
            answer: Answer::Solved(sol),
            objective,
            solve_time_us,
        }
    }

    /// A problem rejected at setup (batches only; single solves raise `SetupError`).
    pub fn rejected(message: String, objective: fop::Objective, num_contacts: usize) -> Self {
        Self {
            answer: Answer::Rejected(message),
            objective,
            num_contacts,
            solve_time_us: f64::NAN,
        }
    }

    fn sol(&self) -> Option<&fop::Solution> {
        match &self.answer {
            Answer::Solved(s) => Some(s),
            Answer::Rejected(_) => None,
        }
    }

    /// The solution when its forces hold the object.
    fn feasible_sol(&self) -> Option<&fop::Solution> {
        self.sol().filter(|s| s.status.has_feasible_forces())
    }
}

/// An (M, k) array whose row i is `row(i)`, or all NaN.
fn rows<'py, const K: usize>(
    py: Python<'py>,
    m: usize,
    row: Option<impl Fn(usize) -> [f64; K]>,
) -> Bound<'py, PyArray2<f64>> {
    let a = match row {
        Some(f) => Array2::from_shape_fn((m, K), |(i, k)| f(i)[k]),
        None => Array2::from_elem((m, K), f64::NAN),
    };
    PyArray2::from_owned_array(py, a)
}

#[pymethods]
impl PySolution {
    /// How the solve ended (see the class docstring).
    #[getter]
    fn status(&self) -> &'static str {
        self.sol().map_or("error", |s| s.status.name())
    }

    /// The class of `status`: "optimal", "infeasible" (strictly or practically) or "error"
    /// (as `fop solve`'s `outcome`).
    #[getter]
    fn outcome(&self) -> &'static str {
        self.sol()
            .map_or("error", |s| fop_models::result::outcome(s.status))
    }

    /// Objective value at the returned forces (inf when infeasible, NaN for "error").
    #[getter]
    fn value(&self) -> f64 {
        self.sol().map_or(f64::NAN, |s| s.value)
    }

    /// Certified lower bound on the optimum: lower_bound <= F* <= value.
    #[getter]
    fn lower_bound(&self) -> f64 {
        self.sol().map_or(f64::NAN, |s| s.lower_bound)
    }

    /// Whether the forces hold the object (optimal, or a target early exit).
    #[getter]
    fn feasible(&self) -> bool {
        self.feasible_sol().is_some()
    }

    /// (M, 3): each contact's local force (f_x, f_y, f_z); NaN unless `feasible`.
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let sol = self.feasible_sol();
        rows::<3>(
            py,
            self.num_contacts,
            sol.map(|s| {
                move |i| {
                    let f = s.force(i);
                    [f[0], f[1], f[2]]
                }
            }),
        )
    }

    /// (M,): each soft contact's torque τ about its normal, 0 for point contacts; NaN unless
    /// `feasible`.
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = match self.feasible_sol() {
            Some(s) => s
                .forces()
                .map(|f| f.get(3).copied().unwrap_or(0.0))
                .collect(),
            None => vec![f64::NAN; self.num_contacts],
        };
        PyArray1::from_vec(py, v)
    }

    /// (M, 6): each contact's force in the global frame, then its moment τ·n̂ (zero for point
    /// contacts); NaN unless `feasible`.
    #[getter]
    fn forces_global<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let sol = self.feasible_sol();
        rows::<6>(
            py,
            self.num_contacts,
            sol.map(|s| move |i| *s.force_global(i)),
        )
    }

    /// Contact i's local force as the library has it: (3,) for a point contact, (4,) with the
    /// torque τ for a soft one; NaN unless `feasible`.
    fn force<'py>(&self, py: Python<'py>, i: isize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let m = self.num_contacts as isize;
        let k = if i < 0 { i + m } else { i };
        if !(0..m).contains(&k) {
            return Err(PyIndexError::new_err(format!(
                "contact index {i} out of range for {m} contacts"
            )));
        }
        let k = k as usize;
        Ok(match (self.feasible_sol(), self.sol()) {
            (Some(s), _) => PyArray1::from_slice(py, s.force(k)),
            (None, Some(s)) => PyArray1::from_vec(py, vec![f64::NAN; s.force(k).len()]),
            (None, None) => PyArray1::from_vec(py, vec![f64::NAN; 3]),
        })
    }

    /// The gradients of the optimal value F* with respect to `problem`'s data (the problem
    /// this solution answers), by the envelope theorem at the certified primal-dual pair (no
    /// further solve): a dict with `d_value_d_positions` (M, 3), `d_value_d_normals` (M, 3)
    /// (perpendicular to the normals: only their direction matters), `d_value_d_mu`,
    /// `d_value_d_torsion`, `d_value_d_max_normal`, `d_value_d_min_normal` (M,) (0 where a
    /// contact has no such datum), `d_value_d_wrench` (6,) (the dual vector) and
    /// `differentiable` (False where F* may have a kink: the gradient is then a valid
    /// one-sided combination). NaN unless the solve ended "optimal". ValueError if the
    /// problem does not fit the solution.
    fn gradients<'py>(
        &self,
        py: Python<'py>,
        problem: PyRef<'py, crate::types::PyProblem>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        crate::gradients::solution_gradients(py, self.sol(), &problem.problem)
    }

    /// (6,): the dual vector v (NaN for "error").
    #[getter]
    fn dual<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let d = self.sol().map_or([f64::NAN; 6], |s| s.dual);
        PyArray1::from_slice(py, &d)
    }

    /// The infeasibility proof, present exactly when `status == "infeasible"`.
    #[getter]
    fn certificate(&self) -> Option<PyCertificate> {
        self.sol()
            .and_then(|s| s.certificate())
            .map(|c| PyCertificate(c.clone()))
    }

    /// Newton steps and primal–dual iterations taken (0 for "error").
    #[getter]
    fn newton_steps(&self) -> u32 {
        self.sol().map_or(0, |s| s.steps.total())
    }

    /// Whether the solve started from the previous solution (and kept that start).
    #[getter]
    fn warm_started(&self) -> bool {
        self.sol().is_some_and(|s| s.warm_started)
    }

    /// Wall time in microseconds: setup and solve for `fop.solve` and batches, the solve
    /// alone for `Solver.solve`; NaN for "error".
    #[getter]
    fn solve_time_us(&self) -> f64 {
        self.solve_time_us
    }

    /// The objective that was minimised.
    #[getter]
    fn objective(&self) -> &'static str {
        self.objective.name()
    }

    /// Why a batch member could not be set up, or None.
    #[getter]
    fn error(&self) -> Option<String> {
        match &self.answer {
            Answer::Rejected(e) => Some(e.clone()),
            Answer::Solved(_) => None,
        }
    }

    /// (value − lower_bound)/lower_bound, inf if the bound is not positive.
    #[getter]
    fn relative_gap(&self) -> f64 {
        self.sol().map_or(f64::NAN, |s| s.relative_gap())
    }

    /// Number of contacts.
    #[getter]
    fn num_contacts(&self) -> usize {
        self.num_contacts
    }

    /// The `fop solve` result line of this solution (docs/problem-format.md, "Results"), with
    /// the given problem name and 1-based input line.
    #[pyo3(signature = (name=None, line=None))]
    fn to_json(&self, name: Option<String>, line: Option<usize>) -> String {
        let record = match &self.answer {
            Answer::Solved(s) => {
                SolveRecord::from_solution(name, line, self.objective, s, self.solve_time_us)
            }
            Answer::Rejected(e) => SolveRecord::error(name, line, format!("setup: {e}")),
        };
        record.to_json_line()
    }

    fn __repr__(&self) -> String {
        match &self.answer {
            Answer::Solved(s) => format!(
                "Solution(status={:?}, value={}, lower_bound={}, newton_steps={})",
                s.status.name(),
                s.value,
                s.lower_bound,
                s.steps.total()
            ),
            Answer::Rejected(e) => format!("Solution(status=\"error\", error={e:?})"),
        }
    }
}

/// Proof that no contact forces hold the object: `v` (6,), unit length, with A_iᵀv (+ the
/// normal-bound multipliers) in every dual friction cone and a positive drive vᵀw.
/// `upper_multipliers` / `lower_multipliers` (M,): α_i, β_i of the normal-force bounds.
#[pyclass(frozen, name = "Certificate", module = "fop")]
pub struct PyCertificate(pub fop::Certificate);

#[pymethods]
impl PyCertificate {
    /// v (6,), global frame, ‖v‖ = 1.
    #[getter]
    fn v<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.v)
    }

    /// α_i ≥ 0 per contact (upper normal bounds).
    #[getter]
    fn upper_multipliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.upper_multipliers)
    }

    /// β_i ≥ 0 per contact (lower normal bounds).
    #[getter]
    fn lower_multipliers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.lower_multipliers)
    }

    fn __repr__(&self) -> String {
        format!("Certificate(v={:?})", self.0.v)
    }
}
