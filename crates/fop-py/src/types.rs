//! `fop.Contact`, `fop.Problem` and `fop.WrenchBox`: immutable values.
//!
//! They are immutable so that what a problem holds is what gets solved: an attribute returns
//! a fresh copy (a numpy array or a list), and changing that copy cannot silently leave the
//! problem unchanged. `Problem.with_wrench` and the constructors build modified values.
//!
//! Construction checks shapes and types (`ValueError`); the values themselves (a zero normal,
//! μ ≤ 0, …) are checked by the solver's setup, which raises `SetupError` naming the contact
//! and the field. `Problem.from_json` checks everything the problem format requires and raises
//! `FormatError`.

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use fop_models::format::{ProblemFile, WrenchBox as WrenchBoxFile, read_documents};

use crate::convert::{format_error, number, opt_number, type_name, vector};

/// A contact point between hand and object.
///
/// `position` (3,): the contact point in the global frame. `normal` (3,): the surface
/// normal pointing into the object, any nonzero length. `mu`: Coulomb friction coefficient
/// (> 0). `tangent` (3,): the local x axis (projected onto the contact plane), default
/// chosen by fop. `torsion`: makes the contact soft (γ > 0, metres: |τ| ≤ γ f_z about the
/// normal). `max_normal` / `min_normal`: bounds on the normal force f_z.
#[pyclass(frozen, eq, name = "Contact", module = "fop")]
#[derive(Clone, PartialEq)]
pub struct PyContact(pub fop::Contact);

#[pymethods]
impl PyContact {
    #[new]
    #[pyo3(signature = (position, normal, mu, tangent=None, torsion=None, max_normal=None, min_normal=None))]
    fn new(
        position: &Bound<'_, PyAny>,
        normal: &Bound<'_, PyAny>,
        mu: &Bound<'_, PyAny>,
        tangent: Option<&Bound<'_, PyAny>>,
        torsion: Option<&Bound<'_, PyAny>>,
        max_normal: Option<&Bound<'_, PyAny>>,
        min_normal: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let tangent = match tangent {
            Some(t) if !t.is_none() => Some(vector::<3>(t, "tangent")?),
            _ => None,
        };
        Ok(Self(fop::Contact {
            position: vector::<3>(position, "position")?,
            normal: vector::<3>(normal, "normal")?,
            tangent,
            mu: number(mu, "mu")?,
            torsion: opt_number(torsion, "torsion")?,
            max_normal: opt_number(max_normal, "max_normal")?,
            min_normal: opt_number(min_normal, "min_normal")?,
        }))
    }

    /// The contact point (3,), global frame.
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.position)
    }

    /// The inward surface normal (3,), as given.
    #[getter]
    fn normal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.normal)
    }

    /// The local x axis (3,) as given, or None.
    #[getter]
    fn tangent<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.0.tangent.map(|t| PyArray1::from_slice(py, &t))
    }

    /// Coulomb friction coefficient.
    #[getter]
    fn mu(&self) -> f64 {
        self.0.mu
    }

    /// Torsional coefficient γ of a soft contact, or None for a point contact.
    #[getter]
    fn torsion(&self) -> Option<f64> {
        self.0.torsion
    }

    /// Upper bound on the normal force, or None.
    #[getter]
    fn max_normal(&self) -> Option<f64> {
        self.0.max_normal
    }

    /// Lower bound on the normal force, or None.
    #[getter]
    fn min_normal(&self) -> Option<f64> {
        self.0.min_normal
    }

    /// Whether the contact is soft (can apply a torque about its normal).
    #[getter]
    fn is_soft(&self) -> bool {
        self.0.is_soft()
    }

    /// Number of local force components: 3 (point) or 4 (soft: f_x, f_y, f_z, τ).
    #[getter]
    fn dim(&self) -> usize {
        self.0.dim()
    }

    fn __repr__(&self) -> String {
        let c = &self.0;
        let mut s = format!(
            "Contact(position={:?}, normal={:?}, mu={:?}",
            c.position, c.normal, c.mu
        );
        if let Some(t) = c.tangent {
            s += &format!(", tangent={t:?}");
        }
        for (name, v) in [
            ("torsion", c.torsion),
            ("max_normal", c.max_normal),
            ("min_normal", c.min_normal),
        ] {
            if let Some(v) = v {
                s += &format!(", {name}={v:?}");
            }
        }
        s + ")"
    }

    /// Pickling (multiprocessing, Ray): rebuilt from its fields.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let c = &slf.get().0;
        let args = (
            c.position.to_vec(),
            c.normal.to_vec(),
            c.mu,
            c.tangent.map(|t| t.to_vec()),
            c.torsion,
            c.max_normal,
            c.min_normal,
        );
        (slf.get_type(), args).into_pyobject(py)
    }
}

/// A box of external wrenches, `lower <= w <= upper` componentwise (6,) each.
#[pyclass(frozen, eq, name = "WrenchBox", module = "fop")]
#[derive(Clone, PartialEq)]
pub struct PyWrenchBox(pub fop::family::WrenchBox);

#[pymethods]
impl PyWrenchBox {
    #[new]
    fn new(lower: &Bound<'_, PyAny>, upper: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self(fop::family::WrenchBox {
            lower: vector::<6>(lower, "lower")?,
            upper: vector::<6>(upper, "upper")?,
        }))
    }

    /// The box ±`fraction`·|w_k| around the wrench `w` in every component (the paper's
    /// ±25%: fraction=0.25).
    #[staticmethod]
    fn around(wrench: &Bound<'_, PyAny>, fraction: f64) -> PyResult<Self> {
        let w = vector::<6>(wrench, "wrench")?;
        if !(fraction.is_finite() && fraction >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "fraction: must be finite and >= 0, got {fraction}"
            )));
        }
        Ok(Self(fop::family::WrenchBox::around(&w, fraction)))
    }

    /// Lower corner (6,).
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.lower)
    }

    /// Upper corner (6,).
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.upper)
    }

    fn __repr__(&self) -> String {
        format!(
            "WrenchBox(lower={:?}, upper={:?})",
            self.0.lower, self.0.upper
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let b = &slf.get().0;
        (slf.get_type(), (b.lower.to_vec(), b.upper.to_vec())).into_pyobject(slf.py())
    }
}

/// A grasp force optimization problem: contacts, the external wrench on the object
/// (f_x, f_y, f_z, τ_x, τ_y, τ_z; torque about the global origin) and the objective
/// (`max_force`, `sum_force`, `sum_squares` or `max_normal`). `name` and `wrench_box` are
/// carried along as in the problem format (`docs/problem-format.md`).
#[pyclass(frozen, eq, name = "Problem", module = "fop")]
#[derive(Clone, PartialEq)]
pub struct PyProblem {
    pub problem: fop::Problem,
    pub name: Option<String>,
    pub wrench_box: Option<fop::family::WrenchBox>,
}

impl PyProblem {
    /// The problem document (objective written out).
    fn to_file(&self) -> ProblemFile {
        let mut f = ProblemFile::from_problem(self.name.clone(), &self.problem);
        f.wrench_box = self.wrench_box.map(|b| WrenchBoxFile {
            lower: b.lower,
            upper: b.upper,
        });
        f
    }
}

#[pymethods]
impl PyProblem {
    #[new]
    #[pyo3(signature = (contacts, wrench, objective="max_force", name=None, wrench_box=None))]
    fn new(
        contacts: &Bound<'_, PyAny>,
        wrench: &Bound<'_, PyAny>,
        objective: &str,
        name: Option<String>,
        wrench_box: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut list = Vec::new();
        for (i, c) in contacts.try_iter()?.enumerate() {
            let c = c?;
            let contact = c.cast::<PyContact>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "contacts[{i}]: expected a fop.Contact, got {}",
                    type_name(&c)
                ))
            })?;
            list.push(contact.get().0.clone());
        }
        let wrench_box = match wrench_box {
            Some(b) if !b.is_none() => Some(wrench_box_arg(b)?),
            _ => None,
        };
        Ok(Self {
            problem: fop::Problem {
                contacts: list,
                wrench: vector::<6>(wrench, "wrench")?,
                objective: crate::convert::objective(objective)?,
            },
            name,
            wrench_box,
        })
    }

    /// Reads one problem document (docs/problem-format.md): a JSON object, or a corpus line
    /// `{"problem": {...}, "reference": {...}}`. Raises `FormatError` naming the field.
    /// `line`: the 1-based line where `text` starts in its file, so that errors name the
    /// file's line as `fop solve` does (e.g. for one line of a JSON Lines file).
    #[staticmethod]
    #[pyo3(signature = (text, line=None))]
    fn from_json(text: &str, line: Option<usize>) -> PyResult<Self> {
        let at_line = |mut e: fop_models::format::FormatError| {
            if let Some(l) = line {
                e.line = Some(l + e.line.unwrap_or(1) - 1);
            }
            format_error(&e)
        };
        let mut docs = read_documents(text);
        if docs.len() != 1 {
            return Err(PyValueError::new_err(if docs.is_empty() {
                "from_json: no problem in the text".to_string()
            } else {
                format!(
                    "from_json: expected one problem document, got {} (JSON Lines: one \
                     Problem.from_json per line)",
                    docs.len()
                )
            }));
        }
        let doc = docs.pop().expect("one document");
        let value = doc.value.map_err(at_line)?;
        let (problem, _reference) = fop_models::format::split_corpus_line(&value);
        let file = fop_models::format::problem_file_from_value(problem).map_err(at_line)?;
        Ok(Self {
            problem: file.to_problem(),
            name: file.name.clone(),
            wrench_box: file.wrench_box.as_ref().map(|b| fop::family::WrenchBox {
                lower: b.lower,
                upper: b.upper,
            }),
        })
    }

    /// The problem document as one line of JSON (numbers round-trip exactly).
    fn to_json(&self) -> String {
        self.to_file().to_json_line()
    }

    /// The contacts (a new list of `Contact`).
    #[getter]
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(
            py,
            self.problem.contacts.iter().map(|c| PyContact(c.clone())),
        )
    }

    /// The external wrench (6,).
    #[getter]
    fn wrench<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.problem.wrench)
    }

    /// The objective's name.
    #[getter]
    fn objective(&self) -> &'static str {
        self.problem.objective.name()
    }

    /// The problem's label, or None.
    #[getter]
    fn name(&self) -> Option<String> {
        self.name.clone()
    }

    /// The box of wrenches for `worst_case`, or None.
    #[getter]
    fn wrench_box(&self) -> Option<PyWrenchBox> {
        self.wrench_box.map(PyWrenchBox)
    }

    /// Number of contacts.
    #[getter]
    fn num_contacts(&self) -> usize {
        self.problem.contacts.len()
    }

    fn __len__(&self) -> usize {
        self.problem.contacts.len()
    }

    /// The same problem with another external wrench (6,).
    fn with_wrench(&self, wrench: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut p = self.clone();
        p.problem.wrench = vector::<6>(wrench, "wrench")?;
        Ok(p)
    }

    /// The same problem with another objective.
    fn with_objective(&self, objective: &str) -> PyResult<Self> {
        let mut p = self.clone();
        p.problem.objective = crate::convert::objective(objective)?;
        Ok(p)
    }

    fn __repr__(&self) -> String {
        let mut s = format!(
            "Problem({} contacts, wrench={:?}, objective={:?}",
            self.problem.contacts.len(),
            self.problem.wrench,
            self.problem.objective.name()
        );
        if let Some(n) = &self.name {
            s += &format!(", name={n:?}");
        }
        s + ")"
    }

    /// Pickling (multiprocessing, Ray): through the exact JSON form.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let from_json = slf.get_type().getattr("from_json")?;
        (from_json, (slf.get().to_json(),)).into_pyobject(py)
    }
}

/// A wrench box argument: a `WrenchBox` or a `(lower, upper)` pair.
pub fn wrench_box_arg(b: &Bound<'_, PyAny>) -> PyResult<fop::family::WrenchBox> {
    if let Ok(wb) = b.cast::<PyWrenchBox>() {
        return Ok(wb.get().0);
    }
    let pair = b
        .cast::<PyTuple>()
        .ok()
        .filter(|t| t.len() == 2)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "wrench_box: expected a fop.WrenchBox or a (lower, upper) pair, got {}",
                type_name(b)
            ))
        })?;
    Ok(fop::family::WrenchBox {
        lower: vector::<6>(&pair.get_item(0)?, "wrench_box lower")?,
        upper: vector::<6>(&pair.get_item(1)?, "wrench_box upper")?,
    })
}
