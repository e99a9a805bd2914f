//! Argument checking shared by the bindings: fixed-length vectors, names of objectives and
//! methods, solver settings, and the Python form of the library's errors.
//!
//! Shapes are never adjusted: a vector of the wrong length, an array of the wrong dimension
//! or a non-real dtype raises `ValueError` naming the argument and the expected shape.

use numpy::{PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::{FormatError, SetupError};

/// Whether a numpy dtype kind holds real numbers (float, signed or unsigned integer).
pub fn real_kind(kind: u8) -> bool {
    matches!(kind, b'f' | b'i' | b'u')
}

/// Exactly `N` real numbers from a sequence or a 1-D numpy array, for argument `name`.
pub fn vector<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let expected = || format!("{name}: expected {N} real numbers (shape ({N},))");
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let kind = arr.dtype().kind();
        if !real_kind(kind) {
            return Err(PyValueError::new_err(format!(
                "{}, got an array of dtype {}",
                expected(),
                arr.dtype()
            )));
        }
        if arr.shape() != [N] {
            return Err(PyValueError::new_err(format!(
                "{}, got an array of shape {:?}",
                expected(),
                arr.shape()
            )));
        }
    } else if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(PyValueError::new_err(format!("{}, got a str", expected())));
    }
    let len = obj
        .len()
        .map_err(|_| PyValueError::new_err(format!("{}, got {}", expected(), type_name(obj))))?;
    if len != N {
        return Err(PyValueError::new_err(format!(
            "{}, got {len} elements",
            expected()
        )));
    }
    let mut out = [0.0; N];
    for (k, x) in out.iter_mut().enumerate() {
        *x = number(&obj.get_item(k)?, &format!("{name}[{k}]"))?;
    }
    Ok(out)
}

/// A real number (a Python or numpy int or float, not a bool or complex).
pub fn number(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a real number, got a bool"
        )));
    }
    obj.extract::<f64>().map_err(|_| {
        PyValueError::new_err(format!(
            "{name}: expected a real number, got {}",
            type_name(obj)
        ))
    })
}

/// An optional real number (None stays None).
pub fn opt_number(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<f64>> {
    match obj {
        None => Ok(None),
        Some(o) if o.is_none() => Ok(None),
        Some(o) => number(o, name).map(Some),
    }
}

/// The Python type name of an object, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an object".into())
}

/// An objective by its problem-format name.
pub fn objective(name: &str) -> PyResult<fop::Objective> {
    fop::Objective::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = fop::Objective::ALL.iter().map(|o| o.name()).collect();
        PyValueError::new_err(format!(
            "objective: unknown objective {name:?} (expected one of {})",
            names.join(", ")
        ))
    })
}

/// An interior-point method by name (`auto`, `primal-dual`, `barrier`).
pub fn method(name: &str) -> PyResult<fop::Method> {
    fop::Method::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "method: unknown method {name:?} (expected auto, primal-dual or barrier)"
        ))
    })
}

/// Solver settings from the keyword arguments every solve takes; rejected settings raise
/// `SetupError` (field `settings`).
pub fn settings(
    rel_tol: f64,
    abs_tol: Option<f64>,
    method_name: &str,
    max_newton_steps: u32,
) -> PyResult<fop::Settings> {
    let defaults = fop::Settings::default();
    let s = fop::Settings {
        rel_tol,
        abs_tol: abs_tol.unwrap_or(defaults.abs_tol),
        method: method(method_name)?,
        max_newton_steps,
        ..defaults
    };
    s.validate().map_err(|e| setup_error(&e))?;
    Ok(s)
}

/// `fop.SetupError` for a library setup error, with `contact`, `field` and `reason` set.
pub fn setup_error(e: &fop::SetupError) -> PyErr {
    Python::attach(|py| {
        let err = SetupError::new_err(e.to_string());
        let v = err.value(py);
        let set = || -> PyResult<()> {
            v.setattr("contact", e.contact)?;
            v.setattr("field", e.field.name())?;
            v.setattr("reason", e.reason)?;
            Ok(())
        };
        match set() {
            Ok(()) => err,
            Err(other) => other,
        }
    })
}

/// `fop.SetupError` for an argument the library never sees as a field of its own (such as
/// `force_closure`'s `origin`): `field` names the argument, `contact` is None.
pub fn named_setup_error(field: &str, reason: &str) -> PyErr {
    Python::attach(|py| {
        let err = SetupError::new_err(format!("{field}: {reason}"));
        let v = err.value(py);
        let set = || -> PyResult<()> {
            v.setattr("contact", py.None())?;
            v.setattr("field", field)?;
            v.setattr("reason", reason)?;
            Ok(())
        };
        match set() {
            Ok(()) => err,
            Err(other) => other,
        }
    })
}

/// `fop.FormatError` for a rejected problem document.
pub fn format_error(e: &fop_models::format::FormatError) -> PyErr {
    Python::attach(|py| {
        let err = FormatError::new_err(e.to_string());
        let v = err.value(py);
        let set = || -> PyResult<()> {
            v.setattr("line", e.line)?;
            v.setattr("contact", e.contact)?;
            v.setattr("field", e.field.as_str())?;
            v.setattr("reason", e.reason.as_str())?;
            Ok(())
        };
        match set() {
            Ok(()) => err,
            Err(other) => other,
        }
    })
}
