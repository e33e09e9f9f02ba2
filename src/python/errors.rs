//! The exception hierarchy of `flatfall` and the conversion of core errors into it.
//!
//! ```text
//! Exception
//! └── FlatfallError
//!     ├── SingularityError        (attributes: set, value, tolerance, index)
//!     ├── InfeasibleError         (the planner: no trajectory meets the constraints)
//!     ├── ParameterError          (also a ValueError: invalid device parameter or input,
//!     │                            an angle that looks like degrees)
//!     ├── SimulationStoppedError  (a closed-loop run stopped early; attributes: t,
//!     │                            condition, set, cause, result)
//!     └── TooLargeError           (also a MemoryError: a result that would not fit the
//!                                  memory budget; attributes: what, items, bytes, limit)
//! UserWarning
//! └── FlatfallWarning             (a result to be read with care: a partial simulation)
//! ```
//!
//! `FlatfallError` itself is raised, through [`catch_panic`], for an internal error (a Rust
//! panic) inside a binding.
//!
//! Sibling binding modules (planner, simulator) raise these through `From<flatfall::Error>`
//! (`?` on a core `Result`), [`parameter_error`], [`singularity_error`] and
//! [`InfeasibleError::new_err`].

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyMemoryError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

use crate::error::{Error, SingularSet};
use crate::kinematics::SINGULAR_TOLERANCE;

create_exception!(
    flatfall,
    FlatfallError,
    PyException,
    "Base class of every error raised by flatfall."
);
create_exception!(
    flatfall,
    SingularityError,
    FlatfallError,
    "A state lies on a singular set of the model (docs/theory.md section 4).\n\n\
     Attributes: ``set`` names the set (``\"euler\"``: cos(theta) = 0; ``\"input_transform\"``: \
     D(theta, phi) = 0; ``\"flat_map\"``: f13_dot = 0), ``value`` is the normalised margin that \
     fell below ``tolerance``, ``index`` is the row of a batch input (None for a single state)."
);
create_exception!(
    flatfall,
    InfeasibleError,
    FlatfallError,
    "No trajectory satisfies the boundary conditions and constraints."
);

create_exception!(
    flatfall,
    SimulationStoppedError,
    FlatfallError,
    "A closed-loop run stopped before the end of the plan (it diverged, or reached or crossed \
     a singular set).\n\n\
     Attributes: ``t`` the time of the stop (s), ``condition`` what stopped it (``\"diverged\"``, \
     ``\"singular\"``, ``\"crossed\"``, ...), ``set`` the singular set's name or None, ``cause`` \
     the core's message, ``result`` the records up to the stop (a ``Simulation``, as \
     ``simulate`` returns). ``simulate(..., partial=True)`` returns that ``Simulation`` with a \
     FlatfallWarning instead."
);
create_exception!(
    flatfall,
    FlatfallWarning,
    PyUserWarning,
    "A result to be read with care (a simulation that stopped early, returned because \
     partial=True was asked)."
);

const TOO_LARGE_ERROR_DOC: &str = "A request whose result would not fit the memory budget \
(flatfall.budget: the smaller of a fixed cap and half the available memory), refused before \
any work. Attributes: ``what``, ``items``, ``bytes`` (the estimate) and ``limit`` (bytes). Both \
a FlatfallError and a MemoryError.";

static TOO_LARGE_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// A class `name` with two bases, `FlatfallError` and `other` (`create_exception!` takes a
/// single base, so the class is made by calling `type`).
fn two_base_type(
    py: Python<'_>,
    name: &str,
    other: Bound<'_, PyType>,
    doc: &str,
) -> PyResult<Py<PyType>> {
    let bases = PyTuple::new(py, [py.get_type::<FlatfallError>(), other])?;
    let namespace = PyDict::new(py);
    namespace.set_item("__module__", "flatfall")?;
    namespace.set_item("__doc__", doc)?;
    let cls = py.get_type::<PyType>().call1((name, bases, namespace))?;
    Ok(cls.cast_into::<PyType>()?.unbind())
}

/// `flatfall.TooLargeError`, a subclass of both `FlatfallError` and `MemoryError`.
pub(crate) fn too_large_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    TOO_LARGE_ERROR
        .get_or_try_init(py, || {
            let cls = two_base_type(
                py,
                "TooLargeError",
                py.get_type::<PyMemoryError>(),
                TOO_LARGE_ERROR_DOC,
            )?;
            for attr in ["what", "items", "bytes", "limit"] {
                cls.bind(py).setattr(attr, py.None())?;
            }
            Ok(cls)
        })
        .map(|t| t.bind(py))
}

/// A `flatfall.TooLargeError` with its message and figures.
pub(crate) fn too_large_error(
    py: Python<'_>,
    message: String,
    what: &str,
    numbers: [f64; 3],
) -> PyErr {
    let make = || -> PyResult<PyErr> {
        let err = PyErr::from_type(too_large_error_type(py)?.clone(), message);
        let exc = err.value(py);
        exc.setattr("what", what)?;
        for (name, v) in ["items", "bytes", "limit"].iter().zip(numbers) {
            exc.setattr(*name, v)?;
        }
        Ok(err)
    };
    make().unwrap_or_else(|e| e)
}

const PARAMETER_ERROR_DOC: &str = "An invalid device parameter or input (non-positive mass or \
size, non-finite number, inertia that is not positive definite, spinning body that is not \
axisymmetric, wrong array shape, ...). Both a FlatfallError and a ValueError.";

static PARAMETER_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `flatfall.ParameterError`, a subclass of both `FlatfallError` and `ValueError`.
/// `create_exception!` takes a single base, so the class is made by calling `type`.
pub(crate) fn parameter_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    PARAMETER_ERROR
        .get_or_try_init(py, || {
            two_base_type(
                py,
                "ParameterError",
                py.get_type::<PyValueError>(),
                PARAMETER_ERROR_DOC,
            )
        })
        .map(|t| t.bind(py))
}

/// A `flatfall.ParameterError` with the given message.
pub(crate) fn parameter_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    match parameter_error_type(py) {
        Ok(ty) => PyErr::from_type(ty.clone(), message.into()),
        Err(e) => e,
    }
}

/// A `flatfall.SingularityError` carrying the set, margin, tolerance and batch row.
pub(crate) fn singularity_error(
    py: Python<'_>,
    message: String,
    set: SingularSet,
    value: f64,
    tolerance: f64,
    index: Option<usize>,
) -> PyErr {
    let err = SingularityError::new_err(message);
    let exc = err.value(py);
    let set_attrs = || -> PyResult<()> {
        exc.setattr("set", set.name())?;
        exc.setattr("value", value)?;
        exc.setattr("tolerance", tolerance)?;
        exc.setattr("index", index)?;
        Ok(())
    };
    match set_attrs() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// Convert a core error, naming the batch row it came from (if any).
pub(crate) fn core_error(py: Python<'_>, error: Error, index: Option<usize>) -> PyErr {
    let message = match index {
        Some(i) => format!("row {i}: {error}"),
        None => error.to_string(),
    };
    match error {
        Error::Singular {
            set,
            value,
            tolerance,
        } => singularity_error(py, message, set, value, tolerance, index),
        Error::Crossed { set, after, .. } => {
            singularity_error(py, message, set, after, SINGULAR_TOLERANCE, index)
        }
        Error::InvalidParameter { .. }
        | Error::InvalidInertia { .. }
        | Error::NotAxisymmetric { .. }
        | Error::SingularA { .. }
        | Error::NonFinite { .. }
        | Error::LooksLikeDegrees { .. } => parameter_error(py, message),
        Error::Diverged { .. } => FlatfallError::new_err(message),
        Error::TooLarge {
            what,
            items,
            bytes,
            limit,
        } => too_large_error(py, message, what, [items, bytes, limit]),
    }
}

/// The last line of defence at the binding boundary: run `work` (the Rust call of a binding,
/// typically inside `py.detach`) and turn a panic into `Err` with the panic's message, so that
/// the binding raises [`internal_error`] instead of letting pyo3 raise `PanicException` (a
/// `BaseException`). A panic is a bug in flatfall; the core itself returns typed errors.
pub(crate) fn catch_panic<T>(work: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).map_err(|payload| {
        if let Some(s) = payload.downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = payload.downcast_ref::<String>() {
            s.clone()
        } else {
            "a panic without a message".to_string()
        }
    })
}

/// A `FlatfallError` for a panic caught by [`catch_panic`] in the binding `what`.
pub(crate) fn internal_error(what: &str, message: &str) -> PyErr {
    FlatfallError::new_err(format!(
        "internal error in flatfall.{what}: {message} (a bug in flatfall; please report it with \
         the inputs that caused it)"
    ))
}

/// Check the guard on a deliberate panic; the tests call it as `flatfall._core._panic_guard_check`.
#[pyfunction]
fn _panic_guard_check(py: Python<'_>) -> PyResult<()> {
    py.detach(|| catch_panic(|| -> () { panic!("deliberate panic to test the guard") }))
        .map_err(|m| internal_error("_panic_guard_check", &m))
}

impl From<Error> for PyErr {
    fn from(error: Error) -> PyErr {
        Python::attach(|py| core_error(py, error, None))
    }
}

/// Add the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("FlatfallError", py.get_type::<FlatfallError>())?;
    let singularity = py.get_type::<SingularityError>();
    // Class-level defaults, so that instances raised from Python code have the attributes too.
    for attr in ["set", "value", "tolerance", "index"] {
        singularity.setattr(attr, py.None())?;
    }
    m.add("SingularityError", singularity)?;
    m.add("InfeasibleError", py.get_type::<InfeasibleError>())?;
    m.add("ParameterError", parameter_error_type(py)?)?;
    let stopped = py.get_type::<SimulationStoppedError>();
    for attr in ["t", "condition", "set", "cause", "result"] {
        stopped.setattr(attr, py.None())?;
    }
    m.add("SimulationStoppedError", stopped)?;
    m.add("TooLargeError", too_large_error_type(py)?)?;
    m.add("FlatfallWarning", py.get_type::<FlatfallWarning>())?;
    m.add_function(wrap_pyfunction!(_panic_guard_check, m)?)?;
    Ok(())
}
