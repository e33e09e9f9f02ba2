//! Binding of the drop atlas (`crate::atlas`): the private function behind `flatfall.atlas`
//! (python/flatfall/atlas.py), which parses the grid and sends chunks of cell indices either
//! here directly or through a `concurrent.futures.Executor`.
//!
//! - `_atlas_cells(device, template, theta, phi, psi, theta3, indices, ...)`: the cells with
//!   these indices, in parallel on a rayon pool of `threads` threads (default: one per core)
//!   with the interpreter detached; a dict of numpy arrays, one row per cell.
//! - `ATLAS_STATUSES`: the status names in code order.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Arc;

use super::arrays::{rows_to_py, IntArg};
use super::device::PyDevice;
use super::errors::{core_error, parameter_error};
use super::interrupt;
use super::plan::{plan_options, PyLimits, PyManeuver, PySettings};
use crate::atlas::{Atlas, AtlasError, AtlasSettings, Cell, Grid, Status, WarmStart};
use crate::watch::Watch;

fn atlas_error(py: Python<'_>, e: AtlasError) -> PyErr {
    match e {
        AtlasError::Model(err) => core_error(py, err, None),
        other => parameter_error(py, other.to_string()),
    }
}

fn choice<T: Copy>(py: Python<'_>, what: &str, name: &str, table: &[(&str, T)]) -> PyResult<T> {
    table
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let names: Vec<String> = table.iter().map(|(n, _)| format!("'{n}'")).collect();
            parameter_error(
                py,
                format!("{what} must be one of {}, got {name:?}", names.join(", ")),
            )
        })
}

/// The cells with the given indices of an atlas (radians, SI units): `template` gives every
/// boundary datum but the release posture, which cell `i` takes from the axes (row-major over
/// (theta, phi, psi, theta3)). Returns a dict of numpy arrays with one row per index, in the
/// order given: `index`, `status` (codes of `ATLAS_STATUSES`), `condition` (list of str),
/// `qp_solves` (-1: the planner ran and failed, its error does not count them),
/// `peak_speeds` and `peak_accels` (n, 3), `energy`, `min_abs_d`, `shortest_fall`. Every
/// 50 ms the call checks for Ctrl-C (and stops the cells) and calls `progress(done, total)`
/// if given; once more at the end.
#[pyfunction]
#[pyo3(name = "_atlas_cells")]
#[pyo3(signature = (device, template, theta, phi, psi, theta3, indices, limits=None, *, family="angles", objective="energy", samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200), regularity="auto", settings=None, warm_start="cold", threads=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn cells<'py>(
    py: Python<'py>,
    device: &PyDevice,
    template: &PyManeuver,
    theta: Vec<f64>,
    phi: Vec<f64>,
    psi: Vec<f64>,
    theta3: Vec<f64>,
    indices: Vec<i64>,
    limits: Option<&PyLimits>,
    family: &str,
    objective: &str,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
    regularity: &str,
    settings: Option<&PySettings>,
    warm_start: &str,
    threads: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = plan_options(
        py,
        family,
        objective,
        &samples,
        &degree,
        &max_iterations,
        &IntArg::Small(0),
        regularity,
        settings,
    )?;
    let warm_start = choice(
        py,
        "warm_start",
        warm_start,
        &[
            ("cold", WarmStart::Cold),
            ("along_theta", WarmStart::AlongTheta),
        ],
    )?;
    let atlas = Atlas {
        device: device.inner,
        template: template.inner,
        grid: Grid {
            theta,
            phi,
            psi,
            theta3,
        },
        limits: limits.map_or_else(Default::default, |l| l.inner),
        options,
        settings: AtlasSettings { warm_start },
    };
    atlas.validate().map_err(|e| atlas_error(py, e))?;
    if indices.is_empty() {
        return Err(parameter_error(py, "indices must hold at least one cell"));
    }
    let indices: Vec<usize> = indices
        .iter()
        .map(|&i| {
            usize::try_from(i)
                .map_err(|_| parameter_error(py, format!("cell indices must be >= 0, got {i}")))
        })
        .collect::<PyResult<_>>()?;
    if threads == Some(0) {
        return Err(parameter_error(py, "threads must be >= 1 (or None), got 0"));
    }
    // A pool of this call's own (see the Monte Carlo binding: fork-based process pools).
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| parameter_error(py, format!("cannot start {threads} threads: {e}")))?;
    let total = indices.len();
    let watch = Arc::new(Watch::default());
    let worker = Arc::clone(&watch);
    let report = |done: usize| -> PyResult<()> {
        progress.map_or(Ok(()), |f| f.call1((done, total)).map(drop))
    };
    let order = indices.clone();
    let cells = interrupt::run(
        py,
        "atlas",
        move || pool.install(|| atlas.run_indices_watched(&order, &worker)),
        |_| report(watch.done()),
        Some(&|| watch.cancel()),
    )?
    .map_err(|e| atlas_error(py, e))?;
    report(total)?;
    cells_to_py(py, &indices, &cells)
}

fn cells_to_py<'py>(
    py: Python<'py>,
    indices: &[usize],
    cells: &[Cell],
) -> PyResult<Bound<'py, PyDict>> {
    let n = Some(cells.len());
    let d = PyDict::new(py);
    let index: Vec<i64> = indices.iter().map(|&i| i as i64).collect();
    d.set_item("index", PyArray1::from_vec(py, index))?;
    let status: Vec<i64> = cells.iter().map(|c| i64::from(c.status.code())).collect();
    d.set_item("status", PyArray1::from_vec(py, status))?;
    let condition: Vec<&str> = cells.iter().map(|c| c.condition).collect();
    d.set_item("condition", condition)?;
    let qp: Vec<i64> = cells
        .iter()
        .map(|c| c.qp_solves.map_or(-1, |q| q as i64))
        .collect();
    d.set_item("qp_solves", PyArray1::from_vec(py, qp))?;
    let rows = |f: &dyn Fn(&Cell) -> [f64; 3]| -> Vec<f64> { cells.iter().flat_map(f).collect() };
    d.set_item(
        "peak_speeds",
        rows_to_py(py, n, 3, rows(&|c| c.peak_speeds))?,
    )?;
    d.set_item(
        "peak_accels",
        rows_to_py(py, n, 3, rows(&|c| c.peak_accels))?,
    )?;
    let energy: Vec<f64> = cells.iter().map(|c| c.energy).collect();
    d.set_item("energy", PyArray1::from_vec(py, energy))?;
    let min_abs_d: Vec<f64> = cells.iter().map(|c| c.min_abs_d).collect();
    d.set_item("min_abs_d", PyArray1::from_vec(py, min_abs_d))?;
    let fall: Vec<f64> = cells.iter().map(|c| c.shortest_fall).collect();
    d.set_item("shortest_fall", PyArray1::from_vec(py, fall))?;
    Ok(d)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(cells, m)?)?;
    let names: Vec<&str> = Status::ALL.iter().map(|s| s.name()).collect();
    m.add("ATLAS_STATUSES", names)?;
    Ok(())
}
