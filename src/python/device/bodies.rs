//! `flatfall.Box`, `flatfall.Cylinder` and `flatfall.Inertia`: the Python bodies of a device,
//! and their conversion to and from the core's [`Body`].

use numpy::PyArray2;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::device::{Body, Shape};
use crate::python::arrays::{finite_real, matrix3_to_py, read_matrix3, read_vector, Real};
use crate::python::errors::parameter_error;

/// Python-style literal of a float (Rust's `Debug` prints the shortest round-trip form).
fn lit(x: f64) -> String {
    format!("{x:?}")
}

fn lit3(v: &[f64; 3]) -> String {
    format!("({}, {}, {})", lit(v[0]), lit(v[1]), lit(v[2]))
}

fn check_positive(py: Python<'_>, what: &str, value: Real) -> PyResult<f64> {
    let value = finite_real(py, what, value)?;
    if value <= 0.0 {
        return Err(parameter_error(
            py,
            format!("{what} = {value:?} must be positive"),
        ));
    }
    Ok(value)
}

/// A centre of mass argument (default the origin), every coordinate finite.
fn read_com(what: &str, com: Option<&Bound<'_, PyAny>>) -> PyResult<[f64; 3]> {
    match com {
        Some(c) => read_vector::<3>(c, &format!("{what}.com")),
        None => Ok([0.0; 3]),
    }
}

/// A solid box: mass (kg), edge lengths along x0, y0, z0 (m), centre of mass in F0 (m).
#[pyclass(module = "flatfall", name = "Box", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyBox {
    /// Mass (kg).
    #[pyo3(get)]
    mass: f64,
    size: [f64; 3],
    com: [f64; 3],
}

#[pymethods]
impl PyBox {
    #[new]
    #[pyo3(signature = (mass, size, com = None))]
    fn new(
        py: Python<'_>,
        mass: Real,
        size: &Bound<'_, PyAny>,
        com: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mass = check_positive(py, "Box.mass", mass)?;
        let size = read_vector::<3>(size, "Box.size")?;
        for (k, &s) in size.iter().enumerate() {
            check_positive(py, &format!("Box.size[{k}]"), Real::Number(s))?;
        }
        let com = read_com("Box", com)?;
        Ok(PyBox { mass, size, com })
    }

    /// Centre of mass in F0 (m).
    #[getter]
    fn com(&self) -> (f64, f64, f64) {
        (self.com[0], self.com[1], self.com[2])
    }

    /// Edge lengths along x0, y0, z0 (m).
    #[getter]
    fn size(&self) -> (f64, f64, f64) {
        (self.size[0], self.size[1], self.size[2])
    }

    fn __repr__(&self) -> String {
        format!(
            "Box(mass={}, size={}, com={})",
            lit(self.mass),
            lit3(&self.size),
            lit3(&self.com)
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let b = slf.get();
        (slf.get_type(), (b.mass, b.size, b.com)).into_pyobject(py)
    }
}

/// A solid cylinder: mass (kg), length and radius (m), centre of mass in F0 (m). Its axis is
/// the spin axis of the slot it is put in (x0 for rotor 1 and the base, z0 for rotor 2, y0 for
/// the hinged body 3).
#[pyclass(module = "flatfall", name = "Cylinder", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyCylinder {
    /// Mass (kg).
    #[pyo3(get)]
    mass: f64,
    /// Length along the axis (m).
    #[pyo3(get)]
    length: f64,
    /// Radius (m).
    #[pyo3(get)]
    radius: f64,
    com: [f64; 3],
}

#[pymethods]
impl PyCylinder {
    #[new]
    #[pyo3(signature = (mass, length, radius, com = None))]
    fn new(
        py: Python<'_>,
        mass: Real,
        length: Real,
        radius: Real,
        com: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mass = check_positive(py, "Cylinder.mass", mass)?;
        let length = check_positive(py, "Cylinder.length", length)?;
        let radius = check_positive(py, "Cylinder.radius", radius)?;
        let com = read_com("Cylinder", com)?;
        Ok(PyCylinder {
            mass,
            length,
            radius,
            com,
        })
    }

    /// Centre of mass in F0 (m).
    #[getter]
    fn com(&self) -> (f64, f64, f64) {
        (self.com[0], self.com[1], self.com[2])
    }

    fn __repr__(&self) -> String {
        format!(
            "Cylinder(mass={}, length={}, radius={}, com={})",
            lit(self.mass),
            lit(self.length),
            lit(self.radius),
            lit3(&self.com)
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let b = slf.get();
        (slf.get_type(), (b.mass, b.length, b.radius, b.com)).into_pyobject(py)
    }
}

/// A body given by its mass (kg), its inertia tensor about its own centre of mass in F0
/// (kg m², 3×3) and its centre of mass in F0 (m). The tensor is checked when the body is
/// assembled into a Device: symmetric, positive definite, principal moments obeying the
/// triangle inequality, and axisymmetric about the spin axis in the spinning slots.
#[pyclass(module = "flatfall", name = "Inertia", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub(crate) struct PyInertia {
    /// Mass (kg).
    #[pyo3(get)]
    mass: f64,
    tensor: [[f64; 3]; 3],
    com: [f64; 3],
}

#[pymethods]
impl PyInertia {
    #[new]
    #[pyo3(signature = (mass, tensor, com = None))]
    fn new(
        py: Python<'_>,
        mass: Real,
        tensor: &Bound<'_, PyAny>,
        com: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mass = check_positive(py, "Inertia.mass", mass)?;
        let tensor = read_matrix3(tensor, "Inertia.tensor")?;
        let com = read_com("Inertia", com)?;
        Ok(PyInertia { mass, tensor, com })
    }

    /// The inertia tensor about the body's centre of mass, in F0 (kg m²), shape (3, 3).
    #[getter]
    fn tensor<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix3_to_py(py, &nalgebra::Matrix3::from_fn(|i, j| self.tensor[i][j]))
    }

    /// Centre of mass in F0 (m).
    #[getter]
    fn com(&self) -> (f64, f64, f64) {
        (self.com[0], self.com[1], self.com[2])
    }

    fn __repr__(&self) -> String {
        let t = &self.tensor;
        format!(
            "Inertia(mass={}, tensor=({}, {}, {}), com={})",
            lit(self.mass),
            lit3(&t[0]),
            lit3(&t[1]),
            lit3(&t[2]),
            lit3(&self.com)
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let b = slf.get();
        (slf.get_type(), (b.mass, b.tensor, b.com)).into_pyobject(py)
    }
}

/// A Python body object (`Box`, `Cylinder` or `Inertia`) as a core body.
pub(super) fn extract_body(obj: &Bound<'_, PyAny>, slot: &str) -> PyResult<Body> {
    if let Ok(b) = obj.cast::<PyBox>() {
        let b = b.get();
        return Ok(Body::cuboid(b.mass, b.size, b.com));
    }
    if let Ok(c) = obj.cast::<PyCylinder>() {
        let c = c.get();
        return Ok(Body::cylinder(c.mass, c.length, c.radius, c.com));
    }
    if let Ok(i) = obj.cast::<PyInertia>() {
        let i = i.get();
        return Ok(Body::with_inertia(i.mass, i.tensor, i.com));
    }
    Err(PyTypeError::new_err(format!(
        "{slot} must be a flatfall.Box, flatfall.Cylinder or flatfall.Inertia; got {}",
        obj.get_type().name()?
    )))
}

/// A core body as a Python body object.
pub(super) fn body_to_py<'py>(py: Python<'py>, body: &Body) -> PyResult<Bound<'py, PyAny>> {
    Ok(match body.shape {
        Shape::Cuboid { size } => Bound::new(
            py,
            PyBox {
                mass: body.mass,
                size,
                com: body.com,
            },
        )?
        .into_any(),
        Shape::Cylinder { length, radius } => Bound::new(
            py,
            PyCylinder {
                mass: body.mass,
                length,
                radius,
                com: body.com,
            },
        )?
        .into_any(),
        Shape::Inertia { tensor } => Bound::new(
            py,
            PyInertia {
                mass: body.mass,
                tensor,
                com: body.com,
            },
        )?
        .into_any(),
    })
}

pub(super) fn body_repr(body: &Body) -> String {
    match body.shape {
        Shape::Cuboid { size } => PyBox {
            mass: body.mass,
            size,
            com: body.com,
        }
        .__repr__(),
        Shape::Cylinder { length, radius } => PyCylinder {
            mass: body.mass,
            length,
            radius,
            com: body.com,
        }
        .__repr__(),
        Shape::Inertia { tensor } => PyInertia {
            mass: body.mass,
            tensor,
            com: body.com,
        }
        .__repr__(),
    }
}
