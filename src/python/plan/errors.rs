//! The planner's errors as Python exceptions: `ConvergenceError`, and [`plan_error`], which
//! raises the matching exception with the figures of the failure as its attributes.

use pyo3::create_exception;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use super::report::{actuator_report_items, refusal_figures, speed_report_items};
use crate::planner::PlanError;
use crate::python::errors::{core_error, parameter_error, FlatfallError, InfeasibleError};

create_exception!(
    flatfall,
    ConvergenceError,
    FlatfallError,
    "The planner stopped without a verified trajectory (attributes: iterations, violation, psi_error, constraint, attempts)."
);

/// Convert a planner error into the matching Python exception.
pub(crate) fn plan_error(py: Python<'_>, e: PlanError) -> PyErr {
    let message = e.to_string();
    let condition = e.condition().to_string();
    let set = |err: &PyErr, items: &[(&str, Py<PyAny>)]| -> PyResult<()> {
        let v = err.value(py);
        v.setattr("condition", condition.as_str())?;
        v.setattr("figures", py.None())?;
        for (k, x) in items {
            v.setattr(*k, x)?;
        }
        Ok(())
    };
    let attach = |err: PyErr, items: Vec<(&str, Py<PyAny>)>| match set(&err, &items) {
        Ok(()) => err,
        Err(e) => e,
    };
    match e {
        PlanError::Model(err) => core_error(py, err, None),
        PlanError::InvalidInput { .. } => parameter_error(py, message),
        PlanError::Infeasible(r) => match refusal_figures(py, &r) {
            Ok(figures) => attach(
                InfeasibleError::new_err(message),
                vec![("figures", figures.into_any().unbind())],
            ),
            Err(e) => e,
        },
        PlanError::SpeedLimit(r) => match speed_report_items(py, &r) {
            Ok(items) => attach(InfeasibleError::new_err(message), items),
            Err(e) => e,
        },
        PlanError::ActuatorLimits(r) => match actuator_report_items(py, &r) {
            Ok(items) => attach(InfeasibleError::new_err(message), items),
            Err(e) => e,
        },
        PlanError::NotConverged {
            iterations,
            violation,
            psi_error,
            constraint,
            attempts,
            ..
        } => {
            let items = (|| -> PyResult<Vec<(&str, Py<PyAny>)>> {
                Ok(vec![
                    (
                        "iterations",
                        iterations.into_pyobject(py)?.into_any().unbind(),
                    ),
                    (
                        "violation",
                        violation.into_pyobject(py)?.into_any().unbind(),
                    ),
                    (
                        "psi_error",
                        psi_error.into_pyobject(py)?.into_any().unbind(),
                    ),
                    (
                        "constraint",
                        constraint
                            .map(|c| c.name())
                            .into_pyobject(py)?
                            .into_any()
                            .unbind(),
                    ),
                    (
                        "attempts",
                        PyTuple::new(py, attempts.iter().map(|a| (a.name(), a.to_string())))?
                            .into_any()
                            .unbind(),
                    ),
                ])
            })();
            match items {
                Ok(items) => attach(ConvergenceError::new_err(message), items),
                Err(e) => e,
            }
        }
    }
}
