//! Bindings of the planner: `Maneuver`, `Limits`, `Plan`, `plan`, `check`, `min_duration`,
//! `speed_limit_analysis`, `psi_reach` and the planner's exceptions. The solve runs with the GIL released.

use numpy::{IntoPyArray, PyArray1};
use pyo3::create_exception;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use super::arrays::{count, finite, read_times, read_vector, rows_to_py, IntArg};
use super::device::PyDevice;
use super::errors::{
    catch_panic, core_error, internal_error, parameter_error, FlatfallError, InfeasibleError,
};
use super::interrupt;
use crate::device::Device;
use crate::export::PlanImage;
use crate::planner::{
    self, ActuatorReport, Limits, Maneuver, Objective, Plan, PlanError, PlanOptions, Regularity,
    Report, SpeedLimitReport,
};
use crate::trajectory::Family;

create_exception!(
    flatfall,
    ConvergenceError,
    FlatfallError,
    "The planner stopped without a verified trajectory (attributes: iterations, violation, psi_error)."
);

/// Convert a planner error into the matching Python exception.
pub(crate) fn plan_error(py: Python<'_>, e: PlanError) -> PyErr {
    let message = e.to_string();
    let condition = e.condition().to_string();
    let set = |err: &PyErr, items: &[(&str, Py<PyAny>)]| -> PyResult<()> {
        let v = err.value(py);
        v.setattr("condition", condition.as_str())?;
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
        PlanError::Infeasible { .. } => attach(InfeasibleError::new_err(message), vec![]),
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
                ])
            })();
            match items {
                Ok(items) => attach(ConvergenceError::new_err(message), items),
                Err(e) => e,
            }
        }
    }
}

fn opt3<'py>(py: Python<'py>, v: &[Option<f64>; 3]) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, v.iter().copied())
}

fn speed_report_items<'a>(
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
fn actuator_report_items<'a>(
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

fn speed_report_dict<'py>(py: Python<'py>, r: &SpeedLimitReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in speed_report_items(py, r)? {
        d.set_item(k, v)?;
    }
    Ok(d)
}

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
        duration: Option<f64>,
        start_accels: Option<&Bound<'_, PyAny>>,
        end_accels: Option<&Bound<'_, PyAny>>,
        drop_height: Option<f64>,
    ) -> PyResult<Self> {
        let duration = match (duration, drop_height) {
            (Some(t), None) => finite(py, "duration", t)?,
            (None, Some(h)) => {
                let h = finite(py, "drop_height", h)?;
                if h <= 0.0 {
                    return Err(parameter_error(
                        py,
                        format!("drop_height must be positive, got {h}"),
                    ));
                }
                Maneuver::duration_for_drop(h)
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
    fn time_scaled(&self, py: Python<'_>, duration: f64) -> PyResult<Self> {
        let d = finite(py, "duration", duration)?;
        PyManeuver::checked(py, self.inner.time_scaled(d))
    }

    /// The same boundary data over another duration.
    fn with_duration(&self, py: Python<'_>, duration: f64) -> PyResult<Self> {
        let d = finite(py, "duration", duration)?;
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

/// Limits on a trajectory: theta3 range (rad), |speed| limits (rad/s) for the rotors
/// (one number for both, or a pair) and the hinge, the distance of theta from +-pi/2 (rad)
/// and the required |f13_dot| as a fraction (in [0.001, 1)) of its smaller end value.
#[pyclass(module = "flatfall", name = "Limits", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyLimits {
    pub(crate) inner: Limits,
}

#[pymethods]
impl PyLimits {
    #[new]
    #[pyo3(signature = (theta3=None, rotor_speed=None, hinge_speed=None, euler_margin=None, flat_margin=None, rotor_accel=None, hinge_accel=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        theta3: Option<&Bound<'_, PyAny>>,
        rotor_speed: Option<&Bound<'_, PyAny>>,
        hinge_speed: Option<f64>,
        euler_margin: Option<f64>,
        flat_margin: Option<f64>,
        rotor_accel: Option<&Bound<'_, PyAny>>,
        hinge_accel: Option<f64>,
    ) -> PyResult<Self> {
        let mut l = Limits::default();
        if let Some(t) = theta3 {
            let [lo, hi] = read_vector::<2>(t, "theta3")?;
            l.theta3 = (lo, hi);
        }
        if let Some(r) = rotor_speed {
            if let Ok(x) = r.extract::<f64>() {
                l.speed[0] = Some(x);
                l.speed[1] = Some(x);
            } else {
                let [a, b] = read_vector::<2>(r, "rotor_speed")?;
                l.speed[0] = Some(a);
                l.speed[1] = Some(b);
            }
        }
        l.speed[2] = hinge_speed;
        if let Some(r) = rotor_accel {
            if let Ok(x) = r.extract::<f64>() {
                l.accel[0] = Some(x);
                l.accel[1] = Some(x);
            } else {
                let [a, b] = read_vector::<2>(r, "rotor_accel")?;
                l.accel[0] = Some(a);
                l.accel[1] = Some(b);
            }
        }
        l.accel[2] = hinge_accel;
        if let Some(e) = euler_margin {
            l.euler_margin = e;
        }
        if let Some(f) = flat_margin {
            l.flat_margin = f;
        }
        l.validate().map_err(|e| plan_error(py, e))?;
        Ok(PyLimits { inner: l })
    }

    /// theta3 range (rad).
    #[getter]
    fn theta3(&self) -> (f64, f64) {
        self.inner.theta3
    }
    /// |theta1_dot|, |theta2_dot| limits (rad/s), or None.
    #[getter]
    fn rotor_speed(&self) -> Option<(f64, f64)> {
        match (self.inner.speed[0], self.inner.speed[1]) {
            (Some(a), Some(b)) => Some((a, b)),
            _ => None,
        }
    }
    /// |theta3_dot| limit (rad/s), or None.
    #[getter]
    fn hinge_speed(&self) -> Option<f64> {
        self.inner.speed[2]
    }
    /// |theta1_ddot|, |theta2_ddot| limits (rad/s²), or None.
    #[getter]
    fn rotor_accel(&self) -> Option<(f64, f64)> {
        match (self.inner.accel[0], self.inner.accel[1]) {
            (Some(a), Some(b)) => Some((a, b)),
            _ => None,
        }
    }
    /// |theta3_ddot| limit (rad/s²), or None.
    #[getter]
    fn hinge_accel(&self) -> Option<f64> {
        self.inner.accel[2]
    }
    /// Required distance of theta from +-pi/2 (rad).
    #[getter]
    fn euler_margin(&self) -> f64 {
        self.inner.euler_margin
    }
    /// Required |f13_dot| as a fraction of its reference values, in [0.001, 1).
    #[getter]
    fn flat_margin(&self) -> f64 {
        self.inner.flat_margin
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("theta3", self.inner.theta3)?;
        kw.set_item("rotor_speed", self.rotor_speed())?;
        kw.set_item("hinge_speed", self.inner.speed[2])?;
        kw.set_item("euler_margin", self.inner.euler_margin)?;
        kw.set_item("flat_margin", self.inner.flat_margin)?;
        kw.set_item("rotor_accel", self.rotor_accel())?;
        kw.set_item("hinge_accel", self.inner.accel[2])?;
        Ok((PyTuple::empty(py), kw))
    }

    fn __repr__(&self) -> String {
        format!(
            "Limits(theta3={:?}, rotor_speed={:?}, hinge_speed={:?})",
            self.inner.theta3,
            self.rotor_speed(),
            self.inner.speed[2]
        )
    }
}

/// A planned maneuver: exact to evaluate at any time (polynomials and quadrature).
/// Pickles by its parts (device, maneuver, limits, options, free coefficients and report);
/// unpickling rebuilds the same trajectory without solving.
#[pyclass(module = "flatfall", name = "Plan", frozen)]
pub(crate) struct PyPlan {
    pub(crate) inner: Plan,
    /// The device it was planned for.
    pub(crate) device: Device,
}

/// Bytes of `Plan.sample`'s result per time: five columns and five (N, 3) arrays of f64,
/// and the times (read and returned).
const SAMPLE_BYTES: usize = (5 + 5 * 3 + 2) * 8;

/// Times `Plan.sample` evaluates between two checks for Ctrl-C (about 10 ms of work).
const SAMPLE_CHUNK: usize = 1 << 14;

#[pymethods]
impl PyPlan {
    /// Evaluate at time(s) `t` (s): dict with `t`, `psi`, `theta`, `phi`, `theta3`, `psi_dot`
    /// (N,), `rates` (N, 3) as (theta_dot, phi_dot, theta3_dot), `rotor_speeds` (N, 3) as
    /// (theta1_dot, theta2_dot, theta3_dot), `y`, `yd`, `ydd` (N, 3).
    ///
    /// Ctrl-C is checked every [`SAMPLE_CHUNK`] times; a request whose result would not fit
    /// the memory budget raises `TooLargeError` (with the size) before any evaluation.
    fn sample<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        let times = read_times(t, "t", "Plan.sample", SAMPLE_BYTES)?;
        let n = times.len();
        let mut cols: [Vec<f64>; 5] = Default::default();
        let mut mats: [Vec<f64>; 5] = Default::default();
        let reserve = |v: &mut Vec<f64>, items: usize| {
            crate::budget::try_reserve(v, items, "Plan.sample").map_err(|e| core_error(py, e, None))
        };
        for c in cols.iter_mut() {
            reserve(c, n)?;
        }
        for m in mats.iter_mut() {
            reserve(m, 3 * n)?;
        }
        for (k, &tk) in times.iter().enumerate() {
            if k > 0 && k % SAMPLE_CHUNK == 0 {
                py.check_signals()?;
            }
            if tk < 0.0 || tk > self.inner.duration() {
                return Err(parameter_error(
                    py,
                    format!(
                        "t[{k}] = {tk:?} is outside [0, {:?}]",
                        self.inner.duration()
                    ),
                ));
            }
            let p = self
                .inner
                .eval(tk)
                .map_err(|e| core_error(py, e, Some(k)))?;
            for (c, v) in cols.iter_mut().zip([
                p.posture[0],
                p.posture[1],
                p.posture[2],
                p.posture[3],
                p.psi_dot,
            ]) {
                c.push(v);
            }
            for (m, v) in
                mats.iter_mut()
                    .zip([p.rates, p.rotor_speeds, p.flat.y, p.flat.yd, p.flat.ydd])
            {
                m.extend_from_slice(v.as_slice());
            }
        }
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, times))?;
        for (name, c) in ["psi", "theta", "phi", "theta3", "psi_dot"]
            .iter()
            .zip(cols)
        {
            d.set_item(*name, PyArray1::from_vec(py, c))?;
        }
        for (name, m) in ["rates", "rotor_speeds", "y", "yd", "ydd"].iter().zip(mats) {
            d.set_item(*name, rows_to_py(py, Some(n), 3, m)?)?;
        }
        Ok(d)
    }

    /// Fall time (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// The device planned for.
    #[getter]
    fn device(&self) -> PyDevice {
        PyDevice { inner: self.device }
    }

    /// The maneuver planned.
    #[getter]
    fn maneuver(&self) -> PyManeuver {
        PyManeuver {
            inner: self.inner.maneuver,
        }
    }

    /// The limits planned for.
    #[getter]
    fn limits(&self) -> PyLimits {
        PyLimits {
            inner: self.inner.limits,
        }
    }

    /// The free coefficients (for warm starts).
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.coefficients.clone().into_pyarray(py)
    }

    /// The plan image for an embedded controller (`docs/plan_format.md`): the trajectory's
    /// channels and psi (and phi) knots, the device and the limits, little-endian with a
    /// CRC-32; read without allocating by the no_std core (`PlanImage::from_bytes`).
    fn export<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &PlanImage::of_plan(&self.inner).to_bytes())
    }

    /// Solver statistics and the verified figures of the trajectory.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.inner.report;
        let d = PyDict::new(py);
        d.set_item("status", r.status)?;
        d.set_item("family", family_name(self.inner.options.family))?;
        d.set_item("degree", self.inner.options.degree)?;
        d.set_item("windings", self.inner.options.windings)?;
        d.set_item("regularity", r.regularity.name())?;
        d.set_item("iterations", r.iterations)?;
        d.set_item("qp_solves", r.qp_solves)?;
        d.set_item("qp_iterations", r.qp_iterations)?;
        d.set_item("solve_time", r.solve_seconds)?;
        d.set_item("qp_time", r.qp_seconds)?;
        d.set_item("objective", r.objective)?;
        d.set_item("energy", r.energy)?;
        d.set_item("peak_speeds", PyTuple::new(py, r.peak_speeds)?)?;
        d.set_item("peak_accels", PyTuple::new(py, r.peak_accels)?)?;
        d.set_item("theta3_range", r.theta3_range)?;
        d.set_item("min_abs_d", r.min_abs_d)?;
        d.set_item("min_abs_f13_dot", r.min_abs_f13_dot)?;
        d.set_item("min_abs_cos_theta", r.min_abs_cos_theta)?;
        d.set_item("psi_dot_ends", r.psi_dot_ends)?;
        d.set_item("psi_ddot_ends", r.psi_ddot_ends)?;
        d.set_item("end_error", PyTuple::new(py, r.end_error)?)?;
        d.set_item("psi_turns", r.psi_turns)?;
        d.set_item("margin_theta3", r.margin_theta3)?;
        d.set_item("margin_speed", PyTuple::new(py, r.margin_speed)?)?;
        d.set_item("margin_accel", PyTuple::new(py, r.margin_accel)?)?;
        d.set_item("margin_flat", r.margin_flat)?;
        d.set_item("samples", r.samples)?;
        d.set_item("verified_points", r.verified_points)?;
        Ok(d)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let p = slf.get();
        let o = &p.inner.options;
        let options = (
            family_name(o.family),
            objective_name(o.objective),
            o.samples,
            o.degree,
            o.max_iterations,
            o.wrap_psi,
            o.retry_degree,
            o.windings,
            o.regularity.name(),
        );
        let restore = py.import("flatfall._core")?.getattr("_restore_plan")?;
        let args = (
            p.device(),
            PyManeuver {
                inner: p.inner.maneuver,
            },
            PyLimits {
                inner: p.inner.limits,
            },
            options,
            p.inner.coefficients.clone(),
            report_state(py, &p.inner.report)?,
        );
        (restore, args).into_pyobject(py)
    }

    fn __repr__(&self) -> String {
        let r = &self.inner.report;
        format!(
            "Plan(duration={:.4} s, status={}, peak_speeds=({:.1}, {:.1}, {:.3}) rad/s)",
            self.inner.duration(),
            r.status,
            r.peak_speeds[0],
            r.peak_speeds[1],
            r.peak_speeds[2]
        )
    }
}

/// The report's fields by their Rust names, for pickling.
fn report_state<'py>(py: Python<'py>, r: &Report) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("status", r.status)?;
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
    let status = match status.as_str() {
        "solved" => "solved",
        "feasible" => "feasible",
        "feasible_iteration_limit" => "feasible_iteration_limit",
        other => {
            return Err(parameter_error(
                py,
                format!("plan state: unknown status {other:?}"),
            ))
        }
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
        windings: winding_count(py, &windings)?,
        regularity: regularity_of(py, &regularity)?,
        ..self::options(py, &family, &objective, &samples, &degree, &max_iterations)?
    };
    opts.validate().map_err(|e| plan_error(py, e))?;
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

/// The Sphere family's extra turns of α (its range is the core's to check).
fn winding_count(py: Python<'_>, value: &IntArg) -> PyResult<i32> {
    match value {
        IntArg::Small(v) => i32::try_from(*v)
            .map_err(|_| parameter_error(py, format!("windings = {v} is out of range"))),
        IntArg::Large(text) => Err(parameter_error(
            py,
            format!("windings = {text} is out of range"),
        )),
    }
}

/// A [`Family`] from its name.
fn family_of(py: Python<'_>, name: &str) -> PyResult<Family> {
    match name {
        "angles" => Ok(Family::Angles),
        "flat_outputs" => Ok(Family::FlatOutputs),
        "sphere" => Ok(Family::Sphere),
        other => Err(parameter_error(
            py,
            format!("family must be 'angles', 'flat_outputs' or 'sphere', got {other:?}"),
        )),
    }
}

/// A [`Regularity`] from its name.
fn regularity_of(py: Python<'_>, name: &str) -> PyResult<Regularity> {
    Regularity::from_name(name).ok_or_else(|| {
        parameter_error(
            py,
            format!("regularity must be 'auto', 'flat_inverse' or 'd_sign', got {name:?}"),
        )
    })
}

fn objective_name(o: Objective) -> &'static str {
    match o {
        Objective::Energy => "energy",
        Objective::Peak => "peak",
    }
}

fn family_name(f: Family) -> &'static str {
    match f {
        Family::Angles => "angles",
        Family::FlatOutputs => "flat_outputs",
        Family::Sphere => "sphere",
    }
}

fn options(
    py: Python<'_>,
    family: &str,
    objective: &str,
    samples: &IntArg,
    degree: &IntArg,
    max_iterations: &IntArg,
) -> PyResult<PlanOptions> {
    let family = family_of(py, family)?;
    let objective = match objective {
        "energy" => Objective::Energy,
        "peak" => Objective::Peak,
        other => {
            return Err(parameter_error(
                py,
                format!("objective must be 'energy' or 'peak', got {other:?}"),
            ))
        }
    };
    let opts = PlanOptions {
        family,
        objective,
        samples: count(py, "samples", samples)?,
        degree: count(py, "degree", degree)?,
        max_iterations: count(py, "max_iterations", max_iterations)?,
        wrap_psi: true,
        retry_degree: true,
        windings: 0,
        regularity: Regularity::Auto,
        ..PlanOptions::default()
    };
    opts.validate().map_err(|e| plan_error(py, e))?;
    Ok(opts)
}

/// Run a planner call with the interpreter detached and Ctrl-C checked every 50 ms
/// (`interrupt::run`), converting a panic into an internal `FlatfallError` and a planner
/// error into its Python exception.
fn run_planner<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    work: impl FnOnce() -> Result<T, PlanError> + Send + 'static,
) -> PyResult<T> {
    interrupt::run(py, what, work, |_| Ok(()), None)?.map_err(|e| plan_error(py, e))
}

/// [`run_planner`] on a device, a maneuver and optional limits (the defaults when `None`).
fn run_on<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    work: impl FnOnce(&Device, &Maneuver, &Limits) -> Result<T, PlanError> + Send + 'static,
) -> PyResult<T> {
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    run_planner(py, what, move || work(&dev, &m, &lim))
}

fn limits_of(l: Option<&PyLimits>) -> Limits {
    l.map_or_else(Limits::default, |l| l.inner)
}

/// Plan a maneuver under limits by sequential convex programming (Clarabel QPs); raises
/// InfeasibleError (with the numbers) when no trajectory exists or a speed limit cannot be met.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None, *, family="angles", objective="energy", samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200), warm_start=None, windings=IntArg::Small(0), regularity="auto"))]
#[pyo3(
    text_signature = "(device, maneuver, limits=None, *, family=\"angles\", objective=\"energy\", samples=100, degree=4, max_iterations=200, warm_start=None, windings=0, regularity=\"auto\")"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    family: &str,
    objective: &str,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
    warm_start: Option<&PyPlan>,
    windings: IntArg,
    regularity: &str,
) -> PyResult<PyPlan> {
    let opts = PlanOptions {
        windings: winding_count(py, &windings)?,
        regularity: regularity_of(py, regularity)?,
        ..options(py, family, objective, &samples, &degree, &max_iterations)?
    };
    opts.validate().map_err(|e| plan_error(py, e))?;
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    let warm = warm_start.map(|p| p.inner.coefficients.clone());
    run_planner(py, "plan", move || {
        planner::plan_warm(&dev, &m, &lim, &opts, warm.as_deref())
    })
    .map(|inner| PyPlan { inner, device: dev })
}

/// Replan in flight: `maneuver` starts at time `t0` of `previous` (typically from a state
/// measured there); warm-started from the tail of `previous`, the smallest change of it that
/// meets the constraints, verified like any plan (report status "feasible"). Options
/// (family, degree) are those of `previous`.
#[pyfunction]
#[pyo3(signature = (device, maneuver, previous, t0, limits=None))]
pub(crate) fn replan(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    previous: &PyPlan,
    t0: f64,
    limits: Option<&PyLimits>,
) -> PyResult<PyPlan> {
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    let (opts, prev) = (previous.inner.options, previous.inner.trajectory);
    run_planner(py, "replan", move || {
        planner::replan(&dev, &m, &lim, &opts, &prev, t0)
    })
    .map(|inner| PyPlan { inner, device: dev })
}

/// The feasibility pre-check only: dict of its figures, or InfeasibleError. `regularity`
/// and `family` as for `plan`; the dict's "regularity" is the one a plan would keep and
/// "flat_inverse" is None where the paper's PD could fly such a plan, else why not.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None, *, regularity="auto", family="angles"))]
pub(crate) fn check<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    regularity: &str,
    family: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let regularity = regularity_of(py, regularity)?;
    let family = family_of(py, family)?;
    // A few evaluations of the model: run inline, without the thread of `run_planner`.
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    let pre = py
        .detach(|| catch_panic(|| planner::check_with(&dev, &m, &lim, regularity, family)))
        .map_err(|msg| internal_error("check", &msg))?
        .map_err(|e| plan_error(py, e))?;
    let flat = planner::flat_inverse_condition(&device.inner, &maneuver.inner)
        .err()
        .map(|e| e.to_string());
    let d = PyDict::new(py);
    d.set_item("regularity", pre.regularity.name())?;
    d.set_item("flat_inverse", flat)?;
    d.set_item("d", pre.d)?;
    d.set_item("f13_dot", pre.f13_dot)?;
    d.set_item("f13_change", pre.f13_change)?;
    d.set_item("cos_theta", pre.cos_theta)?;
    d.set_item("psi_dot", pre.psi_dot)?;
    Ok(d)
}

/// Minimum-peak analysis: smallest achievable peaks and the minimum duration and drop height
/// at which the speed limits hold.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits, *, samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200)))]
#[pyo3(text_signature = "(device, maneuver, limits, *, samples=100, degree=4, max_iterations=200)")]
pub(crate) fn speed_limit_analysis<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options(py, "angles", "energy", &samples, &degree, &max_iterations)?;
    let (dev, m, lim) = (device.inner, maneuver.inner, limits.inner);
    let r = run_planner(py, "speed_limit_analysis", move || {
        planner::speed_limit_analysis(&dev, &m, &lim, &opts)
    })?;
    speed_report_dict(py, &r)
}

/// The shortest fall (and drop height) meeting the speed limits, with the plan there.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits, *, samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200)))]
#[pyo3(text_signature = "(device, maneuver, limits, *, samples=100, degree=4, max_iterations=200)")]
pub(crate) fn min_duration<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options(py, "angles", "energy", &samples, &degree, &max_iterations)?;
    let (dev, m, lim) = (device.inner, maneuver.inner, limits.inner);
    let r = run_planner(py, "min_duration", move || {
        planner::min_duration(&dev, &m, &lim, &opts)
    })?;
    let d = speed_report_dict(py, &r.analysis)?;
    d.set_item(
        "plan",
        PyPlan {
            inner: r.plan,
            device: dev,
        },
    )?;
    Ok(d)
}

/// Which ψ turns any admissible path of the maneuver makes (planner::psi_reach): a bound
/// independent of the trajectory family. Dict of its figures (radians), or InfeasibleError
/// from the pre-check.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None))]
pub(crate) fn psi_reach<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
) -> PyResult<Bound<'py, PyDict>> {
    let r = run_on(
        py,
        "psi_reach",
        device,
        maneuver,
        limits,
        planner::psi_reach,
    )?;
    let d = PyDict::new(py);
    d.set_item("turn", r.turn)?;
    d.set_item("hinge_share", r.hinge_share)?;
    d.set_item("needed", r.needed)?;
    d.set_item("gap", r.gap)?;
    d.set_item("slack", r.slack)?;
    d.set_item("reachable", r.reachable())?;
    d.set_item("theta_needed", r.theta_needed)?;
    d.set_item("winds", r.winds)?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConvergenceError", m.py().get_type::<ConvergenceError>())?;
    m.add_class::<PyManeuver>()?;
    m.add_class::<PyLimits>()?;
    m.add_class::<PyPlan>()?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(replan, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(speed_limit_analysis, m)?)?;
    m.add_function(wrap_pyfunction!(min_duration, m)?)?;
    m.add_function(wrap_pyfunction!(psi_reach, m)?)?;
    m.add_function(wrap_pyfunction!(restore_plan, m)?)?;
    Ok(())
}
