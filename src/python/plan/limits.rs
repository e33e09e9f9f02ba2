//! `flatfall.Limits`: the limits on a trajectory, their accessors and pickling.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::plan_error;
use crate::planner::Limits;
use crate::python::arrays::{optional_real, read_vector, real, Real};
use crate::python::results::item;

/// Limits on a trajectory: theta3 range (rad), |speed| limits (rad/s) for the rotors
/// (one number for both, or a pair whose entries may be None) and the hinge, the distance of theta from +-pi/2 (rad)
/// and the required |f13_dot| as a fraction (in [0.001, 1)) of its smaller end value.
#[pyclass(module = "flatfall", name = "Limits", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyLimits {
    pub(crate) inner: Limits,
}

/// A rotor limit as given: one number for both rotors, or a pair of numbers or None.
fn read_rotor_pair(r: &Bound<'_, PyAny>, what: &str) -> PyResult<[Option<f64>; 2]> {
    let py = r.py();
    if let Ok(x) = r.extract::<Real>() {
        return Ok([Some(real(py, what, x)?); 2]);
    }
    if let Ok(v) = r.extract::<Vec<Option<Real>>>() {
        if let [a, b] = v[..] {
            return Ok([
                optional_real(py, &format!("{what}[0]"), a)?,
                optional_real(py, &format!("{what}[1]"), b)?,
            ]);
        }
    }
    // Arrays, and the error that names the expected shape.
    let [a, b] = read_vector::<2>(r, what)?;
    Ok([Some(a), Some(b)])
}

/// The rotors' entries of a limit, as the getters give them.
fn rotor_pair(l: [Option<f64>; 3]) -> Option<(Option<f64>, Option<f64>)> {
    (l[0].is_some() || l[1].is_some()).then_some((l[0], l[1]))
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
        hinge_speed: Option<Real>,
        euler_margin: Option<Real>,
        flat_margin: Option<Real>,
        rotor_accel: Option<&Bound<'_, PyAny>>,
        hinge_accel: Option<Real>,
    ) -> PyResult<Self> {
        let num = |name: &str, v: Option<Real>| optional_real(py, name, v);
        let (hinge_speed, hinge_accel) = (
            num("hinge_speed", hinge_speed)?,
            num("hinge_accel", hinge_accel)?,
        );
        let (euler_margin, flat_margin) = (
            num("euler_margin", euler_margin)?,
            num("flat_margin", flat_margin)?,
        );
        let mut l = Limits::default();
        if let Some(t) = theta3 {
            let [lo, hi] = read_vector::<2>(t, "theta3")?;
            l.theta3 = (lo, hi);
        }
        if let Some(r) = rotor_speed {
            [l.speed[0], l.speed[1]] = read_rotor_pair(r, "rotor_speed")?;
        }
        l.speed[2] = hinge_speed;
        if let Some(r) = rotor_accel {
            [l.accel[0], l.accel[1]] = read_rotor_pair(r, "rotor_accel")?;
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
    /// |theta1_dot|, |theta2_dot| limits (rad/s), None where a rotor has none; None when
    /// neither has.
    #[getter]
    fn rotor_speed(&self) -> Option<(Option<f64>, Option<f64>)> {
        rotor_pair(self.inner.speed)
    }
    /// |theta3_dot| limit (rad/s), or None.
    #[getter]
    fn hinge_speed(&self) -> Option<f64> {
        self.inner.speed[2]
    }
    /// |theta1_ddot|, |theta2_ddot| limits (rad/s²), None where a rotor has none; None when
    /// neither has.
    #[getter]
    fn rotor_accel(&self) -> Option<(Option<f64>, Option<f64>)> {
        rotor_pair(self.inner.accel)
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

    /// The constructor call that makes these limits, in Python's syntax (every keyword).
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let l = &self.inner;
        let items = [
            item(py, "theta3", l.theta3)?,
            item(py, "rotor_speed", self.rotor_speed())?,
            item(py, "hinge_speed", l.speed[2])?,
            item(py, "euler_margin", l.euler_margin)?,
            item(py, "flat_margin", l.flat_margin)?,
            item(py, "rotor_accel", self.rotor_accel())?,
            item(py, "hinge_accel", l.accel[2])?,
        ];
        Ok(format!("Limits({})", items.join(", ")))
    }
}
