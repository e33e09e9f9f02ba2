//! The batched flat maps behind `Device.to_flat` and `Device.from_flat`: the per-row loops
//! over the core's maps, run detached from the interpreter for large batches.

use nalgebra::{Vector2, Vector3, Vector4};
use pyo3::prelude::*;

use crate::device::Device;
use crate::error::Error;
use crate::flatness::FlatJet;
use crate::python::arrays::DETACH_THRESHOLD;
use crate::python::errors::{catch_panic, internal_error};

/// Run `work` detached from the interpreter when the batch is large; a panic becomes an
/// internal `FlatfallError` naming the method.
pub(super) fn maybe_detach<T: Send>(
    py: Python<'_>,
    what: &str,
    n: usize,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let result = if n >= DETACH_THRESHOLD {
        py.detach(|| catch_panic(work))
    } else {
        catch_panic(work)
    };
    result.map_err(|m| internal_error(what, &m))
}

/// Flat outputs of a batch, row-major (n × 3 each).
pub(super) struct FlatRows {
    pub(super) y: Vec<f64>,
    pub(super) yd: Vec<f64>,
    pub(super) ydd: Vec<f64>,
}

pub(super) fn to_flat_rows(
    dev: &Device,
    n: usize,
    posture: &[f64],
    rates: &[f64],
    accels: &[f64],
) -> Result<FlatRows, (usize, Error)> {
    let mut out = FlatRows {
        y: Vec::with_capacity(3 * n),
        yd: Vec::with_capacity(3 * n),
        ydd: Vec::with_capacity(3 * n),
    };
    for k in 0..n {
        let q = Vector4::from_column_slice(&posture[4 * k..4 * k + 4]);
        let u = Vector3::from_column_slice(&rates[3 * k..3 * k + 3]);
        let w = Vector2::from_column_slice(&accels[2 * k..2 * k + 2]);
        let jet = dev.to_flat(&q, &u, &w).map_err(|e| (k, e))?;
        out.y.extend_from_slice(jet.y.as_slice());
        out.yd.extend_from_slice(jet.yd.as_slice());
        out.ydd.extend_from_slice(jet.ydd.as_slice());
    }
    Ok(out)
}

/// Columns of the inverse flat map of a batch.
pub(super) struct StateRows {
    pub(super) columns: [Vec<f64>; 7],
    pub(super) rotor_speeds: Vec<f64>,
}

pub(super) const STATE_KEYS: [&str; 7] = [
    "psi",
    "theta",
    "phi",
    "theta3",
    "theta_dot",
    "phi_dot",
    "theta3_dot",
];

pub(super) fn from_flat_rows(
    dev: &Device,
    n: usize,
    y: &[f64],
    yd: &[f64],
    ydd: &[f64],
) -> Result<StateRows, (usize, Error)> {
    let mut out = StateRows {
        columns: core::array::from_fn(|_| Vec::with_capacity(n)),
        rotor_speeds: Vec::with_capacity(3 * n),
    };
    for k in 0..n {
        let jet = FlatJet {
            y: Vector3::from_column_slice(&y[3 * k..3 * k + 3]),
            yd: Vector3::from_column_slice(&yd[3 * k..3 * k + 3]),
            ydd: Vector3::from_column_slice(&ydd[3 * k..3 * k + 3]),
        };
        let s = dev.from_flat(&jet).map_err(|e| (k, e))?;
        let values = [
            s.posture[0],
            s.posture[1],
            s.posture[2],
            s.posture[3],
            s.rates[0],
            s.rates[1],
            s.rates[2],
        ];
        for (col, v) in out.columns.iter_mut().zip(values) {
            col.push(v);
        }
        out.rotor_speeds
            .extend_from_slice(s.rotor_speeds.as_slice());
    }
    Ok(out)
}
