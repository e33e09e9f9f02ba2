//! `flatfall.Plan`: a planned maneuver, its sampling, accessors, typed report, image export
//! and pickling by its parts.

use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use super::pickle::report_state;
use super::{PyLimits, PyManeuver, PySettings};
use crate::device::Device;
use crate::export::PlanImage;
use crate::planner::Plan;
use crate::python::arrays::{read_times, rows_to_py};
use crate::python::device::PyDevice;
use crate::python::errors::{core_error, parameter_error};
use crate::python::results::{frozen, PlanReport, Sample};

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

/// Why `Plan.sample` stopped at a time: outside the plan, or its evaluation failed there.
enum Miss {
    Outside(f64),
    Model(crate::error::Error),
}

/// Times `Plan.sample` evaluates between two checks for Ctrl-C (about 10 ms of work).
const SAMPLE_CHUNK: usize = 1 << 14;

#[pymethods]
impl PyPlan {
    /// Evaluate at time(s) `t` (s): a `Sample` of numpy arrays `t`, `psi`, `theta`, `phi`,
    /// `theta3`, `psi_dot` (N,), `rates` (N, 3) as (theta_dot, phi_dot, theta3_dot),
    /// `rotor_speeds` (N, 3) as (theta1_dot, theta2_dot, theta3_dot), `y`, `yd`, `ydd` (N, 3).
    ///
    /// Ctrl-C is checked every 16384 times (`SAMPLE_CHUNK`); a request whose result would not fit
    /// the memory budget raises `TooLargeError` (with the size) before any evaluation.
    fn sample<'py>(&self, py: Python<'py>, t: &Bound<'py, PyAny>) -> PyResult<Sample> {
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
        // Within a float32's rounding of an end (np.linspace(0, T, n, dtype=np.float32)
        // ends a little past T; 0.1 * 3 = 0.30000000000000004 on a 0.3 s plan) is the end.
        let duration = self.inner.duration();
        let slack = f64::from(f32::EPSILON) * duration;
        let plan = &self.inner;
        for (c, chunk) in times.chunks(SAMPLE_CHUNK).enumerate() {
            if c > 0 {
                py.check_signals()?;
            }
            // The evaluation runs without the interpreter: other threads go on meanwhile.
            let failed = py.detach(|| {
                for (j, &tk) in chunk.iter().enumerate() {
                    let k = c * SAMPLE_CHUNK + j;
                    if !(-slack..=duration + slack).contains(&tk) {
                        return Some((k, Miss::Outside(tk)));
                    }
                    let p = match plan.eval(tk.clamp(0.0, duration)) {
                        Ok(p) => p,
                        Err(e) => return Some((k, Miss::Model(e))),
                    };
                    for (c, v) in cols.iter_mut().zip([
                        p.posture[0],
                        p.posture[1],
                        p.posture[2],
                        p.posture[3],
                        p.psi_dot,
                    ]) {
                        c.push(v);
                    }
                    for (m, v) in mats.iter_mut().zip([
                        p.rates,
                        p.rotor_speeds,
                        p.flat.y,
                        p.flat.yd,
                        p.flat.ydd,
                    ]) {
                        m.extend_from_slice(v.as_slice());
                    }
                }
                None
            });
            match failed {
                None => {}
                Some((k, Miss::Outside(tk))) => {
                    return Err(parameter_error(
                        py,
                        format!("t[{k}] = {tk:?} is outside [0, {duration:?}] s"),
                    ))
                }
                Some((k, Miss::Model(e))) => return Err(core_error(py, e, Some(k))),
            }
        }
        let [psi, theta, phi, theta3, psi_dot] =
            cols.map(|c| frozen(PyArray1::from_vec(py, c).into_any()));
        let [rates, rotor_speeds, y, yd, ydd] =
            mats.map(|m| rows_to_py(py, Some(n), 3, m).and_then(frozen));
        Ok(Sample {
            t: frozen(PyArray1::from_vec(py, times).into_any())?,
            psi: psi?,
            theta: theta?,
            phi: phi?,
            theta3: theta3?,
            psi_dot: psi_dot?,
            rates: rates?,
            rotor_speeds: rotor_speeds?,
            y: y?,
            yd: yd?,
            ydd: ydd?,
        })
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

    /// The limits planned for (with the device's own applied); on a plan that keeps D of one
    /// sign, ``flat_margin`` is the D margin it kept (``settings.d_keep`` where it planned
    /// with it), which its replans keep.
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
    fn report(&self) -> PlanReport {
        PlanReport::of(&self.inner, self.inner.options.family.name())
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
