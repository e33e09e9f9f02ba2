//! `flatfall.Plan`: a planned maneuver, its sampling, accessors, report dict, image export
//! and pickling by its parts.

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

use super::pickle::report_state;
use super::{PyLimits, PyManeuver, PySettings};
use crate::device::Device;
use crate::export::PlanImage;
use crate::planner::Plan;
use crate::python::arrays::{read_times, rows_to_py};
use crate::python::device::PyDevice;
use crate::python::errors::{core_error, parameter_error};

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

    /// The planner's settings the plan was made with (its replans keep them).
    #[getter]
    fn settings(&self) -> PySettings {
        PySettings {
            inner: self.inner.options.settings,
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
        d.set_item("status", r.status.name())?;
        d.set_item("family", self.inner.options.family.name())?;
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
            o.family.name(),
            o.objective.name(),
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
            PySettings { inner: o.settings },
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
