//! The typed results of the bindings: frozen classes with named, documented attributes
//! (numpy arrays for per-sample arrays, tuples for fixed-size figures) in place of dicts.
//!
//! Every class is made by [`result_class!`]: keyword-only construction from its attributes,
//! read-only attributes, `to_dict()` (the dict the bindings returned before these classes,
//! JSON-ready where that one was), equality attribute by attribute (numpy arrays by
//! `numpy.array_equal`), pickling by its attributes, and a `__repr__` of its main figures.
//! The arrays of the results the bindings build are read-only ([`frozen`]).

use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::BoundObject;

/// What a result class adds to the generic methods of [`result_class!`].
pub(crate) trait ResultClass {
    /// The dict of the result (the bindings' dict before the classes).
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>>;
    /// The main figures, for `__repr__`.
    fn repr(&self, py: Python<'_>) -> PyResult<String>;
}

/// Whether two attribute values are equal: numpy arrays by `numpy.array_equal` (same
/// shape and elements, NaN equal to NaN in float arrays), everything else by `==`.
fn values_equal(a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<bool> {
    let py = a.py();
    let np = py.import("numpy")?;
    let ndarray = np.getattr("ndarray")?;
    if a.is_instance(&ndarray)? || b.is_instance(&ndarray)? {
        let floats = |x: &Bound<'_, PyAny>| -> PyResult<bool> {
            let kind: String = np
                .call_method1("asarray", (x,))?
                .getattr("dtype")?
                .getattr("kind")?
                .extract()?;
            Ok(kind == "f" || kind == "c")
        };
        let kwargs = PyDict::new(py);
        kwargs.set_item("equal_nan", floats(a)? && floats(b)?)?;
        return np
            .call_method("array_equal", (a, b), Some(&kwargs))?
            .is_truthy();
    }
    a.eq(b)
}

/// The attributes that time a run on the wall clock: what the machine measured, not what
/// the run computed, so equality passes them over (the same plan solved twice is equal).
const WALL_CLOCK: [&str; 3] = ["solve_time", "qp_time", "replan_solve_seconds"];

/// Whether two dicts of attributes (same keys, in the same order) are equal, the
/// [`WALL_CLOCK`] timings aside.
pub(crate) fn fields_equal(a: &Bound<'_, PyDict>, b: &Bound<'_, PyDict>) -> PyResult<bool> {
    for (key, x) in a.iter() {
        if WALL_CLOCK.iter().any(|w| key.eq(*w).unwrap_or(false)) {
            continue;
        }
        match b.get_item(&key)? {
            Some(y) if values_equal(&x, &y)? => {}
            _ => return Ok(false),
        }
    }
    Ok(a.len() == b.len())
}

/// A frozen result class `$name` (Python `flatfall.$py`) with the given attributes (each
/// documented by its doc comment), its keyword-only constructor, `to_dict`, `__eq__`,
/// pickling (`__getnewargs_ex__`) and `__repr__` (from [`ResultClass`]).
macro_rules! result_class {
    (
        $(#[$meta:meta])*
        struct $name:ident as $py:literal {
            $( $(#[$fmeta:meta])* $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[pyclass(frozen, get_all, module = "flatfall", name = $py)]
        pub(crate) struct $name {
            $( $(#[$fmeta])* pub(crate) $field: $ty, )*
        }

        impl $name {
            /// The attributes by name, in their order.
            fn fields<'py>(&self, py: Python<'py>) -> ::pyo3::PyResult<::pyo3::Bound<'py, ::pyo3::types::PyDict>> {
                let d = ::pyo3::types::PyDict::new(py);
                $( d.set_item(stringify!($field), &self.$field)?; )*
                Ok(d)
            }
        }

        #[pymethods]
        impl $name {
            #[new]
            #[pyo3(signature = (*, $($field),*))]
            #[allow(clippy::too_many_arguments)]
            fn new(py: Python<'_>, $($field: $ty),*) -> ::pyo3::PyResult<Self> {
                // Arrays read-only as built ones are, also when unpickled (pickle restores
                // them writable): the autoref picks `FreezeArray` for an array field and
                // `KeepAsIs` for any other.
                #[allow(unused_imports)]
                use $crate::python::results::{FreezeArray as _, KeepAsIs as _};
                $( (&$field).freeze(py)?; )*
                Ok(Self { $($field),* })
            }

            /// The result as a dict of its attributes (nested results as dicts too).
            fn to_dict<'py>(&self, py: Python<'py>) -> ::pyo3::PyResult<::pyo3::Bound<'py, ::pyo3::types::PyDict>> {
                $crate::python::results::ResultClass::dict(self, py)
            }

            fn __eq__(&self, other: &Bound<'_, PyAny>) -> PyResult<bool> {
                let py = other.py();
                match other.cast::<Self>() {
                    Ok(o) => $crate::python::results::fields_equal(&self.fields(py)?, &o.get().fields(py)?),
                    Err(_) => Ok(false),
                }
            }

            fn __getnewargs_ex__<'py>(
                &self,
                py: Python<'py>,
            ) -> ::pyo3::PyResult<(::pyo3::Bound<'py, ::pyo3::types::PyTuple>, ::pyo3::Bound<'py, ::pyo3::types::PyDict>)> {
                Ok((::pyo3::types::PyTuple::empty(py), self.fields(py)?))
            }

            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                $crate::python::results::ResultClass::repr(self, py)
            }
        }
    };
}

/// A float64 numpy array attribute (any number of dimensions).
pub(crate) type Array = Py<PyArrayDyn<f64>>;

/// A float64 numpy array made read-only, for an attribute of a frozen result.
pub(crate) fn frozen(array: Bound<'_, PyAny>) -> PyResult<Array> {
    let kwargs = PyDict::new(array.py());
    kwargs.set_item("write", false)?;
    array.call_method("setflags", (), Some(&kwargs))?;
    Ok(array.cast_into::<PyArrayDyn<f64>>()?.unbind())
}

/// [`frozen`] on an array field of a result being built (see [`result_class!`]'s `new`).
pub(crate) trait FreezeArray {
    fn freeze(&self, py: Python<'_>) -> PyResult<()>;
}

impl FreezeArray for Array {
    fn freeze(&self, py: Python<'_>) -> PyResult<()> {
        frozen(self.bind(py).clone().into_any()).map(drop)
    }
}

/// Any other field of a result being built: left as it is.
pub(crate) trait KeepAsIs {
    fn freeze(&self, _py: Python<'_>) -> PyResult<()> {
        Ok(())
    }
}

impl<T> KeepAsIs for &T {}

pub(crate) type Pair = (f64, f64);
pub(crate) type Triple = (f64, f64, f64);

pub(crate) fn triple(v: [f64; 3]) -> Triple {
    (v[0], v[1], v[2])
}

/// `name=value` for `__repr__`, with Python's repr of the value.
pub(crate) fn item<'py, T: IntoPyObject<'py>>(
    py: Python<'py>,
    name: &str,
    value: T,
) -> PyResult<String> {
    let v = value
        .into_pyobject(py)
        .map_err(Into::into)?
        .into_any()
        .into_bound();
    Ok(format!("{name}={}", v.repr()?))
}

mod plan;
mod sim;

pub(crate) use plan::{CheckResult, PlanReport, PsiReachResult, Sample};
pub(crate) use sim::{Identification, SimulationResult, SimulationSummary};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PlanReport>()?;
    m.add_class::<Sample>()?;
    m.add_class::<CheckResult>()?;
    m.add_class::<PsiReachResult>()?;
    m.add_class::<SimulationResult>()?;
    m.add_class::<SimulationSummary>()?;
    m.add_class::<Identification>()?;
    Ok(())
}
