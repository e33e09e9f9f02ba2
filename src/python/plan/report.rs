//! The planner's speed and actuator reports and its refusals as Python values: the
//! attributes of an `InfeasibleError` and the dict of `speed_limit_analysis`.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::actuators::ACTUATOR_NAMES;
use crate::planner::{ActuatorReport, End, Refusal, SpeedLimitReport};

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
        (
            "confirmed",
            r.confirmed
                .into_pyobject(py)?
                .to_owned()
                .into_any()
                .unbind(),
        ),
        (
            "planned",
            r.planned.into_pyobject(py)?.to_owned().into_any().unbind(),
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

fn ends(list: &[End]) -> Vec<&'static str> {
    list.iter().map(|e| e.name()).collect()
}

/// The `figures` of an InfeasibleError from the pre-check: the refusal's numbers by name
/// (radians, SI units; `end` is "start" or "end"), as pydantic-core's `ctx`.
pub(super) fn refusal_figures<'py>(py: Python<'py>, r: &Refusal) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match r {
        Refusal::Theta3Range { end, theta3, range } => {
            d.set_item("end", end.name())?;
            d.set_item("theta3", theta3)?;
            d.set_item("range", range)?;
        }
        Refusal::Theta3Leaving {
            end,
            theta3,
            rate,
            range,
        } => {
            d.set_item("end", end.name())?;
            d.set_item("theta3", theta3)?;
            d.set_item("rate", rate)?;
            d.set_item("range", range)?;
        }
        Refusal::BoundarySpeed {
            end,
            actuator,
            speed,
            limit,
            rates,
        } => {
            d.set_item("end", end.name())?;
            d.set_item("actuator", ACTUATOR_NAMES[*actuator])?;
            d.set_item("speed", speed)?;
            d.set_item("limit", limit)?;
            d.set_item("rates", rates)?;
        }
        Refusal::Euler { end, theta, bound } => {
            d.set_item("end", end.name())?;
            d.set_item("theta", theta)?;
            d.set_item("bound", bound)?;
        }
        Refusal::OnSingularSet {
            end,
            theta,
            phi,
            d: value,
            level,
        } => {
            d.set_item("end", end.name())?;
            d.set_item("theta", theta)?;
            d.set_item("phi", phi)?;
            d.set_item("d", value)?;
            d.set_item("d_zero_phis", level.phis)?;
        }
        Refusal::AcrossSingularSet {
            d: value,
            start,
            end,
        } => {
            d.set_item("d", value)?;
            d.set_item("d_zero_phis", (start.phis, end.phis))?;
        }
        Refusal::FlatMap { end, rates, toward } => {
            d.set_item("end", end.name())?;
            d.set_item("rates", rates)?;
            d.set_item("toward", toward)?;
        }
        Refusal::SignCondition {
            f13_dot,
            f13,
            d: value,
            wrong,
            toward,
        } => {
            d.set_item("f13_dot", f13_dot)?;
            d.set_item("f13", f13)?;
            d.set_item("d", value)?;
            d.set_item("wrong", ends(wrong))?;
            d.set_item("toward", toward)?;
        }
        Refusal::PsiTurn { reach, theta_bound } => {
            d.set_item("turn", reach.turn)?;
            d.set_item("hinge_share", reach.hinge_share)?;
            d.set_item("needed", reach.needed)?;
            d.set_item("gap", reach.gap)?;
            d.set_item("slack", reach.slack)?;
            d.set_item("theta_bound", theta_bound)?;
        }
        Refusal::Lambda3 {
            min_abs_f13_dot,
            at_rest,
        } => {
            d.set_item("min_abs_f13_dot", min_abs_f13_dot)?;
            d.set_item("at_rest", ends(at_rest))?;
        }
    }
    Ok(d)
}
