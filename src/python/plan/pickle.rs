//! Pickling a `flatfall.Plan` by its parts: the report's fields by their Rust names
//! (`report_state`) and back, and `_restore_plan`, which rebuilds the plan from its parts
//! without solving.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{plan_error, plan_options, regularity_of, PyLimits, PyManeuver, PyPlan, PySettings};
use crate::planner::{self, PlanOptions, PlanStatus, Report};
use crate::python::arrays::IntArg;
use crate::python::device::PyDevice;
use crate::python::errors::parameter_error;

/// The report's fields by their Rust names, for pickling.
pub(super) fn report_state<'py>(py: Python<'py>, r: &Report) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("status", r.status.name())?;
    d.set_item("regularity", r.regularity.name())?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("qp_solves", r.qp_solves)?;
    d.set_item("qp_iterations", r.qp_iterations)?;
    d.set_item("solve_seconds", r.solve_seconds)?;
    d.set_item("qp_seconds", r.qp_seconds)?;
    d.set_item("objective", r.objective)?;
    d.set_item("energy", r.energy)?;
    d.set_item("peak_speeds", r.peak_speeds)?;
    d.set_item("peak_accels", r.peak_accels)?;
    d.set_item("theta3_range", r.theta3_range)?;
    d.set_item("min_abs_d", r.min_abs_d)?;
    d.set_item("min_abs_f13_dot", r.min_abs_f13_dot)?;
    d.set_item("min_abs_cos_theta", r.min_abs_cos_theta)?;
    d.set_item("psi_dot_ends", r.psi_dot_ends)?;
    d.set_item("psi_ddot_ends", r.psi_ddot_ends)?;
    d.set_item("end_error", r.end_error)?;
    d.set_item("psi_turns", r.psi_turns)?;
    d.set_item("margin_theta3", r.margin_theta3)?;
    d.set_item("margin_speed", r.margin_speed)?;
    d.set_item("margin_accel", r.margin_accel)?;
    d.set_item("margin_flat", r.margin_flat)?;
    d.set_item("samples", r.samples)?;
    d.set_item("verified_points", r.verified_points)?;
    Ok(d)
}

fn state_item<'py, T: FromPyObjectOwned<'py>>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T> {
    let py = d.py();
    let v = d
        .get_item(key)?
        .ok_or_else(|| parameter_error(py, format!("plan state: report field {key:?} missing")))?;
    v.extract::<T>().map_err(|e| {
        let e: PyErr = e.into();
        parameter_error(
            py,
            format!("plan state: report field {key:?} has the wrong type ({e})"),
        )
    })
}

fn report_from_state(d: &Bound<'_, PyDict>) -> PyResult<Report> {
    let py = d.py();
    let status: String = state_item(d, "status")?;
    let Some(status) = PlanStatus::parse(&status) else {
        return Err(parameter_error(
            py,
            format!("plan state: unknown status {status:?}"),
        ));
    };
    Ok(Report {
        status,
        iterations: state_item(d, "iterations")?,
        qp_solves: state_item(d, "qp_solves")?,
        qp_iterations: state_item(d, "qp_iterations")?,
        solve_seconds: state_item(d, "solve_seconds")?,
        qp_seconds: state_item(d, "qp_seconds")?,
        objective: state_item(d, "objective")?,
        energy: state_item(d, "energy")?,
        peak_speeds: state_item(d, "peak_speeds")?,
        peak_accels: state_item(d, "peak_accels")?,
        theta3_range: state_item(d, "theta3_range")?,
        min_abs_d: state_item(d, "min_abs_d")?,
        min_abs_f13_dot: state_item(d, "min_abs_f13_dot")?,
        min_abs_cos_theta: state_item(d, "min_abs_cos_theta")?,
        psi_dot_ends: state_item(d, "psi_dot_ends")?,
        psi_ddot_ends: state_item(d, "psi_ddot_ends")?,
        end_error: state_item(d, "end_error")?,
        psi_turns: state_item(d, "psi_turns")?,
        margin_theta3: state_item(d, "margin_theta3")?,
        margin_speed: state_item(d, "margin_speed")?,
        margin_accel: state_item(d, "margin_accel")?,
        margin_flat: state_item(d, "margin_flat")?,
        samples: state_item(d, "samples")?,
        verified_points: state_item(d, "verified_points")?,
        regularity: regularity_of(py, &state_item::<String>(d, "regularity")?)?,
    })
}

/// Rebuild a pickled Plan from its parts without solving (the target of `Plan.__reduce__`).
#[pyfunction]
#[pyo3(name = "_restore_plan")]
#[allow(clippy::too_many_arguments)]
pub(crate) fn restore_plan(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    options: (
        String,
        String,
        IntArg,
        IntArg,
        IntArg,
        bool,
        bool,
        IntArg,
        String,
    ),
    settings: &PySettings,
    coefficients: Vec<f64>,
    report: &Bound<'_, PyDict>,
) -> PyResult<PyPlan> {
    let (
        family,
        objective,
        samples,
        degree,
        max_iterations,
        wrap_psi,
        retry_degree,
        windings,
        regularity,
    ) = options;
    let opts = PlanOptions {
        wrap_psi,
        retry_degree,
        ..plan_options(
            py,
            &family,
            &objective,
            &samples,
            &degree,
            &max_iterations,
            &windings,
            &regularity,
            Some(settings),
        )?
    };
    let report = report_from_state(report)?;
    let dev = device.inner;
    planner::restore(
        &dev,
        &maneuver.inner,
        &limits.inner,
        &opts,
        coefficients,
        report,
    )
    .map(|inner| PyPlan { inner, device: dev })
    .map_err(|e| plan_error(py, e))
}
