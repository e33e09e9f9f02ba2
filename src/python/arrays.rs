//! Reading array-like arguments (validated, copied into owned buffers) and building numpy
//! outputs. Shared by every binding module.

use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArrayDyn, PyUntypedArray};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyComplex, PyList, PyTuple};

use super::errors::parameter_error;
use crate::budget::{try_reserve, MemoryBudget};

/// Batches at least this long are processed with the interpreter detached (GIL released).
pub(crate) const DETACH_THRESHOLD: usize = 256;

/// A validated argument of `width` columns: one row (a 1-D input) or `n` rows (2-D input).
pub(crate) struct Rows {
    /// `None` for a 1-D input of shape `(width,)`, `Some(n)` for shape `(n, width)`.
    pub batch: Option<usize>,
    /// Row-major values, `rows() * width` of them, all finite.
    pub data: Vec<f64>,
}

impl Rows {
    pub fn rows(&self) -> usize {
        self.batch.unwrap_or(1)
    }

    pub fn shape_str(&self, width: usize) -> String {
        match self.batch {
            None => format!("({width},)"),
            Some(n) => format!("({n}, {width})"),
        }
    }
}

fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The first `bool` in `obj` or in the lists and tuples it nests, `depth` levels down.
/// numpy turns `(0, True)` into integers, so a bool among numbers is found before it does.
fn first_bool(obj: &Bound<'_, PyAny>, depth: usize) -> Option<bool> {
    if obj.is_instance_of::<PyBool>() {
        return obj.extract().ok();
    }
    if depth == 0 {
        return None;
    }
    if let Ok(t) = obj.cast::<PyTuple>() {
        t.iter().find_map(|x| first_bool(&x, depth - 1))
    } else if let Ok(l) = obj.cast::<PyList>() {
        l.iter().find_map(|x| first_bool(&x, depth - 1))
    } else {
        None
    }
}

/// Convert `obj` to a float64 numpy array; integer and floating inputs are accepted, anything
/// else (complex, strings, objects) is a `TypeError` naming the argument, and a bool (alone
/// or among numbers in a list or tuple; Python counts it as 0 or 1) a `ParameterError`.
fn as_f64_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyArrayDyn<f64>>() {
        return Ok(a.clone());
    }
    match first_bool(obj, 2) {
        Some(b) if obj.is_instance_of::<PyBool>() => {
            return Err(not_a_bool(py, name, "a real number", b))
        }
        Some(b) => {
            return Err(parameter_error(
                py,
                format!(
                    "{name} holds a bool ({}) where a real number is meant",
                    bool_text(b)
                ),
            ))
        }
        None => {}
    }
    let np = py.import("numpy")?;
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        parameter_error(
            py,
            format!("{name}: cannot convert to a numeric array ({e})"),
        )
    })?;
    let untyped = arr.cast::<PyUntypedArray>()?;
    let kind = untyped.dtype().kind();
    if !matches!(kind, b'f' | b'i' | b'u') {
        return Err(PyTypeError::new_err(format!(
            "{name} must be an array of real numbers (float or int); got dtype {}",
            untyped.dtype()
        )));
    }
    let converted = arr.call_method1("astype", ("float64",))?;
    Ok(converted.cast_into::<PyArrayDyn<f64>>()?)
}

/// The results of a batched call take at most this many times the bytes of its input: the
/// bound [`read_rows`] checks against the memory budget before it copies an input.
const BATCH_RESULT_FACTOR: usize = 4;

/// Read `obj` as shape `(width,)` or `(n, width)`, checking that every value is finite. An
/// input whose copy and results would not fit the memory budget is a `TooLargeError`.
pub(crate) fn read_rows(obj: &Bound<'_, PyAny>, name: &str, width: usize) -> PyResult<Rows> {
    let py = obj.py();
    let arr = as_f64_array(obj, name)?;
    let shape = arr.shape().to_vec();
    let batch = match shape.as_slice() {
        [w] if *w == width => None,
        [n, w] if *w == width => Some(*n),
        _ => {
            return Err(parameter_error(
                py,
                format!(
                    "{name} must have shape ({width},) or (N, {width}); got shape {}",
                    shape_str(&shape)
                ),
            ))
        }
    };
    let values = arr.len();
    let budget = |e: crate::error::Error| match e {
        crate::error::Error::TooLarge {
            items,
            bytes,
            limit,
            ..
        } => super::errors::too_large_error(
            py,
            format!("{name} (with the results computed from it): {e}"),
            name,
            [items, bytes, limit],
        ),
        other => super::errors::core_error(py, other, None),
    };
    MemoryBudget::default()
        .check("a batch input", values, 8 * BATCH_RESULT_FACTOR)
        .map_err(budget)?;
    let mut data = Vec::new();
    try_reserve(&mut data, values, "a batch input").map_err(budget)?;
    let ro = arr.readonly();
    data.extend(ro.as_array().iter().copied());
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        let at = match batch {
            None => format!("{name}[{k}]"),
            Some(_) => format!("{name}[{}, {}]", k / width, k % width),
        };
        return Err(parameter_error(
            py,
            format!("{at} = {} is not a finite number", data[k]),
        ));
    }
    Ok(Rows { batch, data })
}

/// Read `obj` as exactly one vector of length `N`.
pub(crate) fn read_vector<const N: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
) -> PyResult<[f64; N]> {
    let rows = read_rows(obj, name, N)?;
    if rows.batch.is_some() {
        return Err(parameter_error(
            obj.py(),
            format!(
                "{name} must have shape ({N},); got shape {}",
                rows.shape_str(N)
            ),
        ));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&rows.data);
    Ok(out)
}

/// Check that the arguments are all 1-D or all 2-D with one number of rows.
/// Returns that batch size (`None` when all are 1-D).
pub(crate) fn common_batch(
    py: Python<'_>,
    args: &[(&str, &Rows, usize)],
) -> PyResult<Option<usize>> {
    let first = args[0].1.batch;
    if args.iter().all(|(_, r, _)| r.batch == first) {
        return Ok(first);
    }
    let names: Vec<&str> = args.iter().map(|(n, _, _)| *n).collect();
    let shapes: Vec<String> = args
        .iter()
        .map(|(n, r, w)| format!("{n} {}", r.shape_str(*w)))
        .collect();
    Err(parameter_error(
        py,
        format!(
            "{} must be all 1-D or all 2-D with the same number of rows; got {}",
            names.join(", "),
            shapes.join(", ")
        ),
    ))
}

/// A 3×3 matrix argument (nested sequences or an array of shape (3, 3)), every value finite.
pub(crate) fn read_matrix3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[[f64; 3]; 3]> {
    let py = obj.py();
    let arr = as_f64_array(obj, name)?;
    if arr.shape() != [3, 3] {
        return Err(parameter_error(
            py,
            format!(
                "{name} must have shape (3, 3); got shape {}",
                shape_str(arr.shape())
            ),
        ));
    }
    let ro = arr.readonly();
    let a = ro.as_array();
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = finite(py, &format!("{name}[{i}, {j}]"), a[[i, j]])?;
        }
    }
    Ok(out)
}

/// Times: a number or a 1-D array-like of numbers (int or float), every value finite. The
/// result of the call that reads them takes `bytes_per_time` per time: a request beyond the
/// memory budget (`crate::budget`) is a `TooLargeError` naming `what`, before any copy.
pub(crate) fn read_times(
    obj: &Bound<'_, PyAny>,
    name: &str,
    what: &'static str,
    bytes_per_time: usize,
) -> PyResult<Vec<f64>> {
    let py = obj.py();
    let arr = as_f64_array(obj, name)?;
    if arr.ndim() > 1 {
        return Err(parameter_error(
            py,
            format!(
                "{name} must be a number or a 1-D array; got shape {}",
                shape_str(arr.shape())
            ),
        ));
    }
    let n = arr.len();
    let too_large = |e| super::errors::core_error(py, e, None);
    MemoryBudget::default()
        .check(what, n, bytes_per_time)
        .map_err(too_large)?;
    let mut values = Vec::new();
    try_reserve(&mut values, n, what).map_err(too_large)?;
    let ro = arr.readonly();
    values.extend(ro.as_array().iter().copied());
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        finite(py, &format!("{name}[{k}]"), values[k])?;
    }
    Ok(values)
}

/// An integer argument as pyo3 extracts it: Python ints (and numpy integers) of any size are
/// accepted here and range-checked by [`count`] / [`seed`], so that an out-of-range value is a
/// `ParameterError` naming the argument rather than an `OverflowError`; so is a `bool`, which
/// Python counts as the integer 0 or 1 (`samples=True` is a mistake, not 1). Other
/// non-integers are a `TypeError` (from pyo3, with a note naming the argument).
#[derive(Clone, Debug)]
pub(crate) enum IntArg {
    Small(i64),
    /// Beyond i64: its decimal text.
    Large(String),
    Bool(bool),
    /// Not an integer (a float, a string, None): its repr and type, for the error that names
    /// the argument ([`not_an_integer`]).
    Other {
        repr: String,
        type_name: String,
    },
}

/// The TypeError for an integer argument `name` given `repr` of type `type_name`.
pub(crate) fn not_an_integer(name: &str, repr: &str, type_name: &str) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(format!(
        "{name} must be an integer, got {repr} ({type_name})"
    ))
}

impl<'a, 'py> FromPyObject<'a, 'py> for IntArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() {
            return Ok(IntArg::Bool(obj.extract()?));
        }
        match obj.extract::<i64>() {
            Ok(v) => Ok(IntArg::Small(v)),
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(obj.py()) => {
                Ok(IntArg::Large(obj.str()?.to_string()))
            }
            Err(e) if e.is_instance_of::<pyo3::exceptions::PyTypeError>(obj.py()) => {
                Ok(IntArg::Other {
                    repr: obj.repr()?.to_string(),
                    type_name: obj.get_type().name()?.to_string(),
                })
            }
            Err(e) => Err(e),
        }
    }
}

/// A real-number argument as pyo3 extracts it, keeping a `bool` apart (Python counts it as
/// 0 or 1: `PlannerSettings(feas_tol=True)` is a mistake to report, not 1.0); [`real`] reads it.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Real {
    Number(f64),
    Bool(bool),
}

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() {
            return Ok(Real::Bool(obj.extract()?));
        }
        // numpy's complex scalars subclass complex and convert to float with a warning,
        // keeping the real part.
        if obj.is_instance_of::<PyComplex>() {
            return Err(PyTypeError::new_err(format!(
                "expected a real number (float or int), got the complex {}",
                obj.repr()?
            )));
        }
        obj.extract::<f64>().map(Real::Number)
    }
}

/// The number of a [`Real`] argument `name`; a bool is a `ParameterError` naming it.
pub(crate) fn real(py: Python<'_>, name: &str, value: Real) -> PyResult<f64> {
    match value {
        Real::Number(v) => Ok(v),
        Real::Bool(b) => Err(not_a_bool(py, name, "a real number", b)),
    }
}

/// [`real`] of an optional argument (`None` stays `None`).
pub(crate) fn optional_real(
    py: Python<'_>,
    name: &str,
    value: Option<Real>,
) -> PyResult<Option<f64>> {
    value.map(|v| real(py, name, v)).transpose()
}

/// A bool as Python writes it.
fn bool_text(value: bool) -> &'static str {
    if value {
        "True"
    } else {
        "False"
    }
}

/// The error for a bool given where a number is meant.
pub(crate) fn not_a_bool(py: Python<'_>, name: &str, meant: &str, value: bool) -> PyErr {
    let text = bool_text(value);
    parameter_error(py, format!("{name} = {text} must be {meant}, not a bool"))
}

/// A non-negative count (samples, degree, iterations, substeps); its range is the core's to
/// check.
pub(crate) fn count(py: Python<'_>, name: &str, value: &IntArg) -> PyResult<usize> {
    match value {
        IntArg::Small(v) if *v >= 0 => usize::try_from(*v)
            .map_err(|_| parameter_error(py, format!("{name} = {v} is out of range"))),
        IntArg::Small(v) => Err(parameter_error(
            py,
            format!("{name} = {v} must be a non-negative integer"),
        )),
        IntArg::Large(text) => Err(parameter_error(
            py,
            format!("{name} = {text} is out of range"),
        )),
        IntArg::Bool(b) => Err(not_a_bool(py, name, "a non-negative integer", *b)),
        IntArg::Other { repr, type_name } => Err(not_an_integer(name, repr, type_name)),
    }
}

/// A seed in [0, 2^64).
pub(crate) fn seed(py: Python<'_>, name: &str, value: &IntArg) -> PyResult<u64> {
    let (parsed, text) = match value {
        IntArg::Small(v) => (u64::try_from(*v).ok(), v.to_string()),
        IntArg::Large(text) => (text.parse::<u64>().ok(), text.clone()),
        IntArg::Bool(b) => return Err(not_a_bool(py, name, "an integer in [0, 2**64)", *b)),
        IntArg::Other { repr, type_name } => return Err(not_an_integer(name, repr, type_name)),
    };
    parsed.ok_or_else(|| {
        parameter_error(
            py,
            format!("{name} = {text} must be an integer in [0, 2**64)"),
        )
    })
}

/// A finite scalar argument.
pub(crate) fn finite(py: Python<'_>, name: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(parameter_error(
            py,
            format!("{name} = {value} is not a finite number"),
        ))
    }
}

/// [`finite`] of a [`Real`] argument: a bool is a `ParameterError` naming it, like a NaN.
pub(crate) fn finite_real(py: Python<'_>, name: &str, value: Real) -> PyResult<f64> {
    finite(py, name, real(py, name, value)?)
}

/// A row-major buffer of `width` columns as a numpy array: shape `(width,)` when `batch` is
/// `None`, `(n, width)` otherwise.
pub(crate) fn rows_to_py<'py>(
    py: Python<'py>,
    batch: Option<usize>,
    width: usize,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match batch {
        None => data.into_pyarray(py).into_any(),
        Some(n) => Array2::from_shape_vec((n, width), data)
            .map_err(|e| parameter_error(py, e.to_string()))?
            .into_pyarray(py)
            .into_any(),
    })
}

/// A column of per-row scalars: a Python float when `batch` is `None`, shape `(n,)` otherwise.
pub(crate) fn column_to_py<'py>(
    py: Python<'py>,
    batch: Option<usize>,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match batch {
        None => data[0].into_pyobject(py)?.into_any(),
        Some(_) => PyArray1::from_vec(py, data).into_any(),
    })
}

/// A 3×3 nalgebra matrix as a numpy array.
pub(crate) fn matrix3_to_py<'py>(
    py: Python<'py>,
    m: &nalgebra::Matrix3<f64>,
) -> Bound<'py, PyArray2<f64>> {
    let rows: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| m[(i, j)]))
        .collect();
    Array2::from_shape_vec((3, 3), rows)
        .expect("nine values make a 3x3 array")
        .into_pyarray(py)
}

/// A 3-vector as a numpy array of shape (3,).
pub(crate) fn vector3_to_py<'py>(
    py: Python<'py>,
    v: &nalgebra::Vector3<f64>,
) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}
