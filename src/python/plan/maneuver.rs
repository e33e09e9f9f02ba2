//! `flatfall.Maneuver`: a point-to-point maneuver, its presets, accessors and pickling.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};

use super::plan_error;
use crate::planner::{Maneuver, MAX_DURATION, MIN_DURATION};
use crate::python::arrays::{finite_real, read_vector, Real};
use crate::python::errors::parameter_error;

/// A point-to-point maneuver: postures (psi, theta, phi, theta3), rates (theta_dot, phi_dot,
/// theta3_dot) and accelerations (theta_ddot, phi_ddot) at both ends, in radians and seconds.
/// Rates and accelerations default to rest (zero): a device dropped from rest that lands at
/// rest. Give either `duration` (s) or `drop_height` (m, of the centre of mass:
/// t_f = sqrt(2h/g)).
#[pyclass(module = "flatfall", name = "Maneuver", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyManeuver {
    pub(crate) inner: Maneuver,
}

impl PyManeuver {
    /// A maneuver that passed the core's [`Maneuver::validate`].
    fn checked(py: Python<'_>, inner: Maneuver) -> PyResult<Self> {
        inner.validate().map_err(|e| plan_error(py, e))?;
        Ok(PyManeuver { inner })
    }
}

#[pymethods]
impl PyManeuver {
    #[new]
    #[pyo3(signature = (*, start, end, start_rates=None, end_rates=None, duration=None, start_accels=None, end_accels=None, drop_height=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        start: &Bound<'_, PyAny>,
        end: &Bound<'_, PyAny>,
        start_rates: Option<&Bound<'_, PyAny>>,
        end_rates: Option<&Bound<'_, PyAny>>,
        duration: Option<Real>,
        start_accels: Option<&Bound<'_, PyAny>>,
        end_accels: Option<&Bound<'_, PyAny>>,
        drop_height: Option<Real>,
    ) -> PyResult<Self> {
        let duration = match (duration, drop_height) {
            (Some(t), None) => finite_real(py, "duration", t)?,
            (None, Some(h)) => {
                let h = finite_real(py, "drop_height", h)?;
                if h <= 0.0 {
                    return Err(parameter_error(
                        py,
                        format!("drop_height must be positive, got {h}"),
                    ));
                }
                let t = Maneuver::duration_for_drop(h);
                if !(MIN_DURATION..=MAX_DURATION).contains(&t) {
                    let (lo, hi) = (
                        Maneuver::drop_for_duration(MIN_DURATION),
                        Maneuver::drop_for_duration(MAX_DURATION),
                    );
                    return Err(parameter_error(
                        py,
                        format!(
                            "drop_height = {h:e} m falls for {t:.3e} s, and a maneuver lasts \
                             {MIN_DURATION:?} to {MAX_DURATION:?} s: give a height in \
                             [{lo:.3e}, {hi:.3e}] m"
                        ),
                    ));
                }
                t
            }
            _ => {
                return Err(parameter_error(
                    py,
                    "give exactly one of duration or drop_height",
                ));
            }
        };
        if duration <= 0.0 {
            return Err(parameter_error(
                py,
                format!("duration must be positive, got {duration}"),
            ));
        }
        let accel = |obj: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<[f64; 2]> {
            match obj {
                Some(o) => read_vector::<2>(o, name),
                None => Ok([0.0; 2]),
            }
        };
        let rate = |obj: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<[f64; 3]> {
            match obj {
                Some(o) => read_vector::<3>(o, name),
                None => Ok([0.0; 3]),
            }
        };
        PyManeuver::checked(
            py,
            Maneuver {
                duration,
                start: read_vector::<4>(start, "start")?.into(),
                end: read_vector::<4>(end, "end")?.into(),
                start_rates: rate(start_rates, "start_rates")?.into(),
                end_rates: rate(end_rates, "end_rates")?.into(),
                start_accels: accel(start_accels, "start_accels")?.into(),
                end_accels: accel(end_accels, "end_accels")?.into(),
            },
        )
    }

    /// Table I of the paper with the rates reversed (toward the target): it plans.
    #[classmethod]
    fn paper_reversed(_cls: &Bound<'_, PyType>) -> Self {
        PyManeuver {
            inner: Maneuver::paper_reversed(),
        }
    }

    /// Table I of the paper as printed: it breaks the sign condition.
    #[classmethod]
    fn paper_as_printed(_cls: &Bound<'_, PyType>) -> Self {
        PyManeuver {
            inner: Maneuver::paper_as_printed(),
        }
    }

    /// Fall time (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }
    /// Drop height of the centre of mass for this duration (m).
    #[getter]
    fn drop_height(&self) -> f64 {
        Maneuver::drop_for_duration(self.inner.duration)
    }
    /// (psi, theta, phi, theta3) at t0 (rad).
    #[getter]
    fn start(&self) -> (f64, f64, f64, f64) {
        let s = self.inner.start;
        (s[0], s[1], s[2], s[3])
    }
    /// (psi, theta, phi, theta3) at tf (rad).
    #[getter]
    fn end(&self) -> (f64, f64, f64, f64) {
        let s = self.inner.end;
        (s[0], s[1], s[2], s[3])
    }
    /// (theta_dot, phi_dot, theta3_dot) at t0 (rad/s).
    #[getter]
    fn start_rates(&self) -> (f64, f64, f64) {
        let s = self.inner.start_rates;
        (s[0], s[1], s[2])
    }
    /// (theta_dot, phi_dot, theta3_dot) at tf (rad/s).
    #[getter]
    fn end_rates(&self) -> (f64, f64, f64) {
        let s = self.inner.end_rates;
        (s[0], s[1], s[2])
    }
    /// (theta_ddot, phi_ddot) at t0 (rad/s^2).
    #[getter]
    fn start_accels(&self) -> (f64, f64) {
        (self.inner.start_accels[0], self.inner.start_accels[1])
    }
    /// (theta_ddot, phi_ddot) at tf (rad/s^2).
    #[getter]
    fn end_accels(&self) -> (f64, f64) {
        (self.inner.end_accels[0], self.inner.end_accels[1])
    }

    /// The same maneuver over `duration` with rates and accelerations time-scaled (exact for
    /// this driftless system).
    fn time_scaled(&self, py: Python<'_>, duration: Real) -> PyResult<Self> {
        let d = finite_real(py, "duration", duration)?;
        PyManeuver::checked(py, self.inner.time_scaled(d))
    }

    /// The same boundary data over another duration.
    fn with_duration(&self, py: Python<'_>, duration: Real) -> PyResult<Self> {
        let d = finite_real(py, "duration", duration)?;
        PyManeuver::checked(py, self.inner.with_duration(d))
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("start", self.start())?;
        kw.set_item("end", self.end())?;
        kw.set_item("start_rates", self.start_rates())?;
        kw.set_item("end_rates", self.end_rates())?;
        kw.set_item("duration", self.inner.duration)?;
        kw.set_item("start_accels", self.start_accels())?;
        kw.set_item("end_accels", self.end_accels())?;
        Ok((PyTuple::empty(py), kw))
    }

    fn __repr__(&self) -> String {
        let d = |x: f64| x.to_degrees();
        let m = &self.inner;
        format!(
            "Maneuver(duration={:.4} s, start=({:.3}, {:.3}, {:.3}, {:.3}) deg, end=({:.3}, {:.3}, {:.3}, {:.3}) deg)",
            m.duration,
            d(m.start[0]),
            d(m.start[1]),
            d(m.start[2]),
            d(m.start[3]),
            d(m.end[0]),
            d(m.end[1]),
            d(m.end[2]),
            d(m.end[3])
        )
    }
}
