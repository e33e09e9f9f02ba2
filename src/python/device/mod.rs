//! `flatfall.Device` and the registration of the device classes (`flatfall.Box`,
//! `flatfall.Cylinder` and `flatfall.Inertia` are in `bodies`; the batched flat maps of
//! `Device.to_flat` and `Device.from_flat` in `batch`).

mod batch;
mod bodies;

use nalgebra::{Matrix3, Vector3};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyType};

use super::arrays::{
    column_to_py, common_batch, finite_real, matrix3_to_py, optional_real, read_matrix3, read_rows,
    read_vector, rows_to_py, vector3_to_py, Real,
};
use super::errors::{core_error, parameter_error};
use super::results::item;
use crate::actuators::ActuatorLimits;
use crate::device::Device;
use crate::error::Error;
use crate::kinematics::SINGULAR_TOLERANCE;
use batch::{from_flat_rows, maybe_detach, to_flat_rows, STATE_KEYS};
use bodies::{body_repr, body_to_py, extract_body, PyBox, PyCylinder, PyInertia};

/// A twin-body device: base (body 0), rotor 1 (spins about x0), rotor 2 (about z0) and the
/// hinged body 3 (about y0), with the constant matrices A and B of eq. (5).
///
/// ``Device(base, rotor1, rotor2, hinge)`` takes four bodies (Box, Cylinder or Inertia) at the
/// zero configuration, positions in F0; ``Device.paper_laptop()`` is the preset of docs/theory.md
/// section 5. Raises ParameterError on an invalid device (the message names the slot).
/// Immutable, comparable with ``==``, picklable.
#[pyclass(module = "flatfall", name = "Device", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyDevice {
    pub(crate) inner: Device,
}

#[pymethods]
impl PyDevice {
    #[new]
    #[pyo3(signature = (base, rotor1, rotor2, hinge, max_speed=None, max_torque=None, max_accel=None))]
    fn new(
        base: &Bound<'_, PyAny>,
        rotor1: &Bound<'_, PyAny>,
        rotor2: &Bound<'_, PyAny>,
        hinge: &Bound<'_, PyAny>,
        max_speed: Option<&Bound<'_, PyAny>>,
        max_torque: Option<&Bound<'_, PyAny>>,
        max_accel: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let py = base.py();
        let given = ActuatorLimits {
            max_speed: limits(py, "max_speed", max_speed)?,
            max_torque: limits(py, "max_torque", max_torque)?,
            max_accel: limits(py, "max_accel", max_accel)?,
        };
        Self::build(base, rotor1, rotor2, hinge, given)
    }

    /// The same device with these actuator limits, per (rotor 1, rotor 2, hinge), None for
    /// no limit: maximum speed (rad/s), maximum motor torque (N m) and maximum acceleration
    /// (rad/s²). The planner applies them (acceleration: the tighter of torque / J and the
    /// direct limit). Raises ParameterError on a limit that is not positive and finite.
    #[pyo3(signature = (*, max_speed=None, max_torque=None, max_accel=None))]
    fn with_actuators(
        &self,
        py: Python<'_>,
        max_speed: Option<&Bound<'_, PyAny>>,
        max_torque: Option<&Bound<'_, PyAny>>,
        max_accel: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let inner = self.inner.with_actuators(ActuatorLimits {
            max_speed: limits(py, "max_speed", max_speed)?,
            max_torque: limits(py, "max_torque", max_torque)?,
            max_accel: limits(py, "max_accel", max_accel)?,
        })?;
        Ok(PyDevice { inner })
    }

    /// The same device with its kinematics replaced by K = A⁻¹B = ``K`` (3×3; for example
    /// ``Simulation.summary["identified_k"]``, what the adaptive loop identified in flight):
    /// only K enters the kinematics (H = 0 in eq. 5 gives ω0 = −K θ̇r), so the planner and the
    /// controllers use it like any device. A stays and B = A K; the bodies, mass and actuator
    /// limits stay. Pickles with its K. ParameterError when K is not finite or singular.
    #[pyo3(name = "with_kinematics", signature = (K))]
    #[allow(non_snake_case)]
    fn with_kinematics(&self, K: &Bound<'_, PyAny>) -> PyResult<Self> {
        let m = read_matrix3(K, "K")?;
        let k = Matrix3::from_fn(|r, c| m[r][c]);
        Ok(PyDevice {
            inner: self.inner.with_kinematics(&k)?,
        })
    }

    /// Maximum |speed| per actuator (rad/s; rotor 1, rotor 2, hinge), None where unlimited.
    #[getter]
    fn max_speed(&self) -> [Option<f64>; 3] {
        self.inner.actuators().max_speed
    }

    /// Maximum |motor torque| per actuator (N m), None where unlimited.
    #[getter]
    fn max_torque(&self) -> [Option<f64>; 3] {
        self.inner.actuators().max_torque
    }

    /// Maximum |acceleration| per actuator given directly (rad/s²), None where not given.
    #[getter]
    fn max_accel(&self) -> [Option<f64>; 3] {
        self.inner.actuators().max_accel
    }

    /// The acceleration limit the planner applies per actuator (rad/s²): the tighter of
    /// max_torque / J and max_accel, None where neither is set.
    #[getter]
    fn accel_limits(&self) -> [Option<f64>; 3] {
        self.inner.accel_limits()
    }

    /// The paper's laptop with the body positions of docs/theory.md section 5.
    #[classmethod]
    fn paper_laptop(_cls: &Bound<'_, PyType>) -> Self {
        PyDevice {
            inner: Device::paper_laptop(),
        }
    }

    /// The base (body 0) as given: a Box, Cylinder or Inertia.
    #[getter]
    fn base<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        body_to_py(py, &self.inner.bodies()[0])
    }

    /// Rotor 1 (spins about x0).
    #[getter]
    fn rotor1<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        body_to_py(py, &self.inner.bodies()[1])
    }

    /// Rotor 2 (spins about z0).
    #[getter]
    fn rotor2<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        body_to_py(py, &self.inner.bodies()[2])
    }

    /// The hinged secondary body 3 (turns about y0).
    #[getter]
    fn hinge<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        body_to_py(py, &self.inner.bodies()[3])
    }

    /// A of eq. (5): the locked inertia of the whole device about its centre of mass, in F0
    /// (kg m², shape (3, 3), symmetric positive definite).
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix3_to_py(py, self.inner.a())
    }

    /// B of eq. (5): columns J1 x0, J2 z0, J3 y0 (kg m², shape (3, 3)); H = A ω0 + B θ̇r.
    #[getter(B)]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix3_to_py(py, self.inner.b())
    }

    /// K = A⁻¹B (shape (3, 3)): the only model quantity the kinematics use, ω0 = −K θ̇r
    /// (eq. 5–6); what the adaptive loop identifies in flight.
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix3_to_py(py, &self.inner.kinematics_matrix())
    }

    /// Axial inertias (J1, J2, J3) of rotor 1, rotor 2 and body 3 (kg m², shape (3,)).
    #[getter(J)]
    fn j<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector3_to_py(py, &self.inner.axial_inertias())
    }

    /// n = unit(b1 × b2), the direction in which rotors 1 and 2 carry no momentum (shape (3,)).
    #[getter]
    fn n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector3_to_py(py, self.inner.n())
    }

    /// Total mass (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }

    /// System centre of mass C* in F0 (m, shape (3,)).
    #[getter]
    fn centre_of_mass<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector3_to_py(py, &self.inner.centre_of_mass())
    }

    /// f̄(θ, φ) = −M⁻¹ A⁻¹ B of eq. (6), shape (3, 3): (ψ̇, θ̇, φ̇) = f̄ θ̇r.
    ///
    /// Raises SingularityError (set "euler") on cos θ = 0.
    fn fbar<'py>(
        &self,
        py: Python<'py>,
        theta: Real,
        phi: Real,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        Ok(matrix3_to_py(py, &self.inner.fbar(theta, phi)?))
    }

    /// (f11, f12, f13) of eq. (7) at (θ, φ): ψ̇ = f11 θ̇ + f12 φ̇ + f13 θ̇3.
    ///
    /// Raises SingularityError on cos θ = 0 ("euler") or D(θ, φ) = 0 ("input_transform").
    fn f(&self, py: Python<'_>, theta: Real, phi: Real) -> PyResult<(f64, f64, f64)> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        let f = self.inner.input_transform(theta, phi)?.f;
        Ok((f[0], f[1], f[2]))
    }

    /// The input transformation at (θ, φ) with its partial derivatives: a dict with floats
    /// ``D``, ``D_theta``, ``D_phi`` and arrays of shape (3,) (index k is f1(k+1)) ``f``,
    /// ``f_theta``, ``f_phi``, ``f_theta_theta``, ``f_theta_phi``, ``f_phi_phi``.
    ///
    /// Raises SingularityError like ``f``.
    fn input_transform<'py>(
        &self,
        py: Python<'py>,
        theta: Real,
        phi: Real,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        let it = self.inner.input_transform(theta, phi)?;
        let d = PyDict::new(py);
        d.set_item("D", it.d)?;
        d.set_item("D_theta", it.d_theta)?;
        d.set_item("D_phi", it.d_phi)?;
        d.set_item("f", PyArray1::from_slice(py, &it.f))?;
        d.set_item("f_theta", PyArray1::from_slice(py, &it.f_theta))?;
        d.set_item("f_phi", PyArray1::from_slice(py, &it.f_phi))?;
        d.set_item("f_theta_theta", PyArray1::from_slice(py, &it.f_theta_theta))?;
        d.set_item("f_theta_phi", PyArray1::from_slice(py, &it.f_theta_phi))?;
        d.set_item("f_phi_phi", PyArray1::from_slice(py, &it.f_phi_phi))?;
        Ok(d)
    }

    /// D(θ, φ) = a1 cθ cφ − a2 cθ sφ + a3 sθ with a = A n (kg m²): the coefficient of ψ̇ in the
    /// momentum constraint along n. D = 0 is the input-transformation singular set.
    #[pyo3(name = "D")]
    fn d(&self, py: Python<'_>, theta: Real, phi: Real) -> PyResult<f64> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        Ok(self.inner.d(theta, phi))
    }

    /// First components of the Lie brackets of eq. (8)-(9) at (θ, φ):
    /// ([X1, X2], [X1, X3], [X2, X3]) = (∂f12/∂θ − ∂f11/∂φ, ∂f13/∂θ, ∂f13/∂φ).
    /// The system is controllable (hence flat) where one of them is non-zero.
    fn brackets(&self, py: Python<'_>, theta: Real, phi: Real) -> PyResult<(f64, f64, f64)> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        let b = self.inner.brackets(theta, phi)?;
        Ok((b[0], b[1], b[2]))
    }

    /// Normalised distances (in [−1, 1]) of a state from the singular sets: a dict with
    /// ``cos_theta`` = cos θ, ``d`` = D/|A n|, ``f13_dot`` = ḟ13/(|∇f13| |(θ̇, φ̇)|) (0 when
    /// either factor is 0), ``nearest`` (name of the closest set) and ``nearest_margin`` (its
    /// absolute margin). A margin below SINGULAR_TOLERANCE counts as on the set.
    fn margins<'py>(
        &self,
        py: Python<'py>,
        theta: Real,
        phi: Real,
        theta_dot: Real,
        phi_dot: Real,
    ) -> PyResult<Bound<'py, PyDict>> {
        let theta = finite_real(py, "theta", theta)?;
        let phi = finite_real(py, "phi", phi)?;
        let theta_dot = finite_real(py, "theta_dot", theta_dot)?;
        let phi_dot = finite_real(py, "phi_dot", phi_dot)?;
        let m = self.inner.margins(theta, phi, theta_dot, phi_dot);
        let (set, value) = m.nearest();
        let d = PyDict::new(py);
        d.set_item("cos_theta", m.cos_theta)?;
        d.set_item("d", m.d)?;
        d.set_item("f13_dot", m.f13_dot)?;
        d.set_item("nearest", set.name())?;
        d.set_item("nearest_margin", value)?;
        Ok(d)
    }

    /// Rotor speeds (θ̇1, θ̇2, θ̇3) (rad/s, shape (3,)) that give the rates
    /// ``rates`` = (θ̇, φ̇, θ̇3) at (θ, φ) with zero angular momentum, H = A ω0 + B θ̇r = 0.
    ///
    /// Raises SingularityError like ``f``.
    fn rotor_speeds<'py>(
        &self,
        py: Python<'py>,
        theta: Real,
        phi: Real,
        rates: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        let u = Vector3::from(read_vector::<3>(rates, "rates")?);
        Ok(vector3_to_py(py, &self.inner.rotor_speeds(theta, phi, &u)?))
    }

    /// (ψ̇, θ̇, φ̇, θ̇3) (rad/s, shape (4,)) produced by the rotor speeds (θ̇1, θ̇2, θ̇3) at
    /// (θ, φ), through eq. (6): the right-hand side of the plant.
    ///
    /// Raises SingularityError (set "euler") on cos θ = 0.
    fn posture_rates<'py>(
        &self,
        py: Python<'py>,
        theta: Real,
        phi: Real,
        rotor_speeds: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (theta, phi) = (
            finite_real(py, "theta", theta)?,
            finite_real(py, "phi", phi)?,
        );
        let r = Vector3::from(read_vector::<3>(rotor_speeds, "rotor_speeds")?);
        let q = self.inner.posture_rates(theta, phi, &r)?;
        Ok(PyArray1::from_slice(py, q.as_slice()))
    }

    /// Angular momentum H = A ω0 + B θ̇r about the centre of mass, in F0 (kg m²/s, shape (3,)),
    /// for the base angular velocity ``omega0`` (in F0) and the rotor speeds.
    fn momentum<'py>(
        &self,
        py: Python<'py>,
        omega0: &Bound<'py, PyAny>,
        rotor_speeds: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = Vector3::from(read_vector::<3>(omega0, "omega0")?);
        let r = Vector3::from(read_vector::<3>(rotor_speeds, "rotor_speeds")?);
        let h = self.inner.momentum(&w, &r);
        Error::check_output("momentum", h.iter(), w.iter().chain(r.iter()))
            .map_err(|e| core_error(py, e, None))?;
        Ok(vector3_to_py(py, &h))
    }

    /// (λ1, λ2, λ3, λ4) of eq. (14): ÿ3 = λ1 θ̈ + λ2 φ̈ + λ3 θ̇3 + λ4 (λ4 with the first
    /// derivatives ḟ11, ḟ12, see docs/theory.md section 3).
    ///
    /// Raises SingularityError on cos θ = 0 or D = 0.
    fn decoupling(
        &self,
        py: Python<'_>,
        theta: Real,
        phi: Real,
        theta3: Real,
        theta_dot: Real,
        phi_dot: Real,
    ) -> PyResult<(f64, f64, f64, f64)> {
        let theta = finite_real(py, "theta", theta)?;
        let phi = finite_real(py, "phi", phi)?;
        let theta3 = finite_real(py, "theta3", theta3)?;
        let theta_dot = finite_real(py, "theta_dot", theta_dot)?;
        let phi_dot = finite_real(py, "phi_dot", phi_dot)?;
        let l = self
            .inner
            .decoupling(theta, phi, theta3, theta_dot, phi_dot)?
            .lambda;
        Ok((l[0], l[1], l[2], l[3]))
    }

    /// Forward flat map (eq. 11, 13, 14): posture (ψ, θ, φ, θ3), rates (θ̇, φ̇, θ̇3) and
    /// accelerations (θ̈, φ̈) to the flat outputs y = (θ, φ, ψ − f13 θ3) and their first two
    /// time derivatives. Returns ``(y, yd, ydd)``.
    ///
    /// Inputs of shape (4,), (3,), (2,) give outputs of shape (3,); inputs of shape (N, 4),
    /// (N, 3), (N, 2) give outputs of shape (N, 3). Raises SingularityError on any singular set
    /// (``index`` names the row), ParameterError on wrong shapes or non-finite values.
    #[allow(clippy::wrong_self_convention)] // the Python API's names
    fn to_flat<'py>(
        &self,
        py: Python<'py>,
        posture: &Bound<'py, PyAny>,
        rates: &Bound<'py, PyAny>,
        accels: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let p = read_rows(posture, "posture", 4)?;
        let r = read_rows(rates, "rates", 3)?;
        let a = read_rows(accels, "accels", 2)?;
        let batch = common_batch(
            py,
            &[("posture", &p, 4), ("rates", &r, 3), ("accels", &a, 2)],
        )?;
        let n = p.rows();
        let dev = self.inner;
        let out = maybe_detach(py, "Device.to_flat", n, || {
            to_flat_rows(&dev, n, &p.data, &r.data, &a.data)
        })?
        .map_err(|(k, e)| core_error(py, e, batch.map(|_| k)))?;
        (
            rows_to_py(py, batch, 3, out.y)?,
            rows_to_py(py, batch, 3, out.yd)?,
            rows_to_py(py, batch, 3, out.ydd)?,
        )
            .into_pyobject(py)
    }

    /// Inverse flat map (eq. 15-16; θ̇3 from the third row of eq. 14): flat outputs ``y`` and
    /// their derivatives ``yd``, ``ydd`` to the state. Returns a dict with keys ``psi``,
    /// ``theta``, ``phi``, ``theta3``, ``theta_dot``, ``phi_dot``, ``theta3_dot`` and
    /// ``rotor_speeds`` = (θ̇1, θ̇2, θ̇3).
    ///
    /// Inputs of shape (3,) give floats and a (3,) array; inputs of shape (N, 3) give arrays
    /// of shape (N,) and (N, 3). Raises SingularityError on any singular set (ḟ13 = 0 is
    /// "flat_map"), ParameterError on wrong shapes or non-finite values.
    #[allow(clippy::wrong_self_convention)] // the Python API's names
    fn from_flat<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        yd: &Bound<'py, PyAny>,
        ydd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let y = read_rows(y, "y", 3)?;
        let yd = read_rows(yd, "yd", 3)?;
        let ydd = read_rows(ydd, "ydd", 3)?;
        let batch = common_batch(py, &[("y", &y, 3), ("yd", &yd, 3), ("ydd", &ydd, 3)])?;
        let n = y.rows();
        let dev = self.inner;
        let out = maybe_detach(py, "Device.from_flat", n, || {
            from_flat_rows(&dev, n, &y.data, &yd.data, &ydd.data)
        })?
        .map_err(|(k, e)| core_error(py, e, batch.map(|_| k)))?;
        let d = PyDict::new(py);
        for (key, col) in STATE_KEYS.iter().zip(out.columns) {
            d.set_item(key, column_to_py(py, batch, col)?)?;
        }
        d.set_item("rotor_speeds", rows_to_py(py, batch, 3, out.rotor_speeds)?)?;
        Ok(d)
    }

    /// The constructor call, `.with_actuators(...)` where motor limits are set, and
    /// `.with_kinematics(K)` where K was replaced (to rounding).
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let b = self.inner.bodies();
        let mut text = format!(
            "Device(base={}, rotor1={}, rotor2={}, hinge={})",
            body_repr(&b[0]),
            body_repr(&b[1]),
            body_repr(&b[2]),
            body_repr(&b[3])
        );
        let a = self.inner.actuators();
        let limits = [
            ("max_speed", a.max_speed),
            ("max_torque", a.max_torque),
            ("max_accel", a.max_accel),
        ]
        .into_iter()
        .filter(|(_, v)| v.iter().any(Option::is_some))
        .map(|(name, v)| item(py, name, v.to_vec()))
        .collect::<PyResult<Vec<String>>>()?;
        if !limits.is_empty() {
            text += &format!(".with_actuators({})", limits.join(", "));
        }
        if self.kinematics_replaced()? {
            let k = self.inner.kinematics_matrix();
            let rows: Vec<String> = (0..3)
                .map(|r| format!("[{:?}, {:?}, {:?}]", k[(r, 0)], k[(r, 1)], k[(r, 2)]))
                .collect();
            text += &format!(".with_kinematics([{}])", rows.join(", "));
        }
        Ok(text)
    }

    /// Pickles by its bodies and actuator limits, and its B where its K was replaced
    /// ([`PyDevice::with_kinematics`]): `_restore_device` rebuilds it to the bit.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let dev = &slf.get().inner;
        let b = dev.bodies();
        let a = dev.actuators();
        let b_matrix = slf.get().kinematics_replaced()?.then(|| {
            let m = dev.b();
            core::array::from_fn::<[f64; 3], 3, _>(|r| core::array::from_fn(|c| m[(r, c)]))
        });
        let args = (
            body_to_py(py, &b[0])?,
            body_to_py(py, &b[1])?,
            body_to_py(py, &b[2])?,
            body_to_py(py, &b[3])?,
            a.max_speed,
            a.max_torque,
            a.max_accel,
            b_matrix,
        );
        let restore = py.import("flatfall._core")?.getattr("_restore_device")?;
        (restore, args).into_pyobject(py)
    }
}

impl PyDevice {
    /// Whether K was replaced ([`PyDevice::with_kinematics`]): the device differs from the one
    /// its bodies and limits make.
    fn kinematics_replaced(&self) -> PyResult<bool> {
        let b = self.inner.bodies();
        let rebuilt =
            Device::new(b[0], b[1], b[2], b[3])?.with_actuators(*self.inner.actuators())?;
        Ok(rebuilt != self.inner)
    }
}

impl PyDevice {
    /// The device of these bodies (checked and named as the arguments) with these limits.
    fn build(
        base: &Bound<'_, PyAny>,
        rotor1: &Bound<'_, PyAny>,
        rotor2: &Bound<'_, PyAny>,
        hinge: &Bound<'_, PyAny>,
        limits: ActuatorLimits,
    ) -> PyResult<Self> {
        let inner = Device::new(
            extract_body(base, "base")?,
            extract_body(rotor1, "rotor1")?,
            extract_body(rotor2, "rotor2")?,
            extract_body(hinge, "hinge")?,
        )?
        .with_actuators(limits)?;
        Ok(PyDevice { inner })
    }
}

/// One actuator-limit argument (per rotor 1, rotor 2, hinge; None for no limit) as numbers:
/// anything but three such entries, or a bool among them, a `ParameterError` naming it.
fn limits(
    py: Python<'_>,
    name: &str,
    given: Option<&Bound<'_, PyAny>>,
) -> PyResult<[Option<f64>; 3]> {
    let Some(obj) = given else {
        return Ok([None; 3]);
    };
    let entries: [Option<Real>; 3] = obj.extract().map_err(|_| {
        let shown = obj
            .repr()
            .map_or_else(|_| "?".to_owned(), |r| r.to_string());
        parameter_error(
            py,
            format!(
                "{name} must be three limits, for rotor 1, rotor 2 and the hinge (None where \
                 there is none), got {shown}"
            ),
        )
    })?;
    let mut out = [None; 3];
    for (k, v) in entries.into_iter().enumerate() {
        out[k] = optional_real(py, &format!("{name}[{k}]"), v)?;
    }
    Ok(out)
}

/// Rebuild a pickled Device: the bodies and limits, then B when the pickled device's K was
/// replaced (the target of `Device.__reduce__`).
#[pyfunction]
#[pyo3(name = "_restore_device")]
#[allow(clippy::too_many_arguments)]
fn restore_device(
    base: &Bound<'_, PyAny>,
    rotor1: &Bound<'_, PyAny>,
    rotor2: &Bound<'_, PyAny>,
    hinge: &Bound<'_, PyAny>,
    max_speed: [Option<f64>; 3],
    max_torque: [Option<f64>; 3],
    max_accel: [Option<f64>; 3],
    b: Option<[[f64; 3]; 3]>,
) -> PyResult<PyDevice> {
    let given = ActuatorLimits {
        max_speed,
        max_torque,
        max_accel,
    };
    let dev = PyDevice::build(base, rotor1, rotor2, hinge, given)?;
    match b {
        None => Ok(dev),
        Some(b) => Ok(PyDevice {
            inner: dev
                .inner
                .with_input_matrix(&Matrix3::from_fn(|r, c| b[r][c]))?,
        }),
    }
}

/// Add the device classes and constants to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBox>()?;
    m.add_class::<PyCylinder>()?;
    m.add_class::<PyInertia>()?;
    m.add_class::<PyDevice>()?;
    m.add_function(wrap_pyfunction!(restore_device, m)?)?;
    m.add("SINGULAR_TOLERANCE", SINGULAR_TOLERANCE)?;
    Ok(())
}
