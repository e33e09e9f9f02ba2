//! The planner's speed and actuator reports as Python values: the attributes of an
//! `InfeasibleError` and the dict of `speed_limit_analysis`.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::planner::{ActuatorReport, SpeedLimitReport};

fn opt3<'py>(py: Python<'py>, v: &[Option<f64>; 3]) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, v.iter().copied())
}

pub(super) fn speed_report_items<'a>(
    py: Python<'_>,
    r: &SpeedLimitReport,
) -> PyResult<Vec<(&'a str, Py<PyAny>)>> {
    Ok(vec![
        (
            "duration",
            r.duration.into_pyobject(py)?.into_any().unbind(),
        ),
        ("limits", opt3(py, &r.limits)?.into_any().unbind()),
        (
            "min_peak_speeds",
            PyTuple::new(py, r.min_peak_speeds)?.into_any().unbind(),
        ),
        (
            "min_peak_ratio",
            r.min_peak_ratio.into_pyobject(py)?.into_any().unbind(),
        ),
        (
            "min_peak_each",
            opt3(py, &r.min_peak_each)?.into_any().unbind(),
        ),
        (
            "min_duration",
            r.min_duration.into_pyobject(py)?.into_any().unbind(),
        ),
        (
            "min_drop_height",
            r.min_drop_height.into_pyobject(py)?.into_any().unbind(),
        ),
        (
            "min_duration_scaled",
            r.min_duration_scaled.into_pyobject(py)?.into_any().unbind(),
        ),
    ])
}

/// The attributes of an InfeasibleError("actuator_limits"): required vs available per
/// actuator (rad/s, rad/s²), the factor and the shortest fall (s, m), whether confirmed.
pub(super) fn actuator_report_items<'a>(
    py: Python<'_>,
    r: &ActuatorReport,
) -> PyResult<Vec<(&'a str, Py<PyAny>)>> {
    let any = |o: Bound<'_, PyAny>| o.unbind();
    Ok(vec![
        ("duration", any(r.duration.into_pyobject(py)?.into_any())),
        ("speed_limits", any(opt3(py, &r.speed_limits)?.into_any())),
        ("accel_limits", any(opt3(py, &r.accel_limits)?.into_any())),
        (
            "required_speed",
            any(PyTuple::new(py, r.required_speed)?.into_any()),
        ),
        (
            "required_accel",
            any(PyTuple::new(py, r.required_accel)?.into_any()),
        ),
        ("factor", any(r.factor.into_pyobject(py)?.into_any())),
        (
            "min_duration",
            any(r.min_duration.into_pyobject(py)?.into_any()),
        ),
        (
            "min_drop_height",
            any(r.min_drop_height.into_pyobject(py)?.into_any()),
        ),
        (
            "confirmed",
            any(r
                .confirmed
                .is_some()
                .into_pyobject(py)?
                .to_owned()
                .into_any()),
        ),
    ])
}

pub(super) fn speed_report_dict<'py>(
    py: Python<'py>,
    r: &SpeedLimitReport,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in speed_report_items(py, r)? {
        d.set_item(k, v)?;
    }
    Ok(d)
}
