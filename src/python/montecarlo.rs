//! Binding of the Monte Carlo runner (`crate::montecarlo`): the private functions behind
//! `flatfall.monte_carlo` (python/flatfall/montecarlo.py), which parses the dispersions and
//! sends batches of run indices either here directly or through a
//! `concurrent.futures.Executor`.
//!
//! - `_monte_carlo_runs(device, plan, indices, ...)`: the runs with these indices, in
//!   parallel on a rayon pool of `threads` threads (default: one per core) with the
//!   interpreter detached; a dict of numpy arrays, one row per run.
//! - `_monte_carlo_summary(index, final_error, ...)`: the statistics of merged runs.
//! - `_monte_carlo_plant(device, mass_factor, com_offset)`: the plant device of a draw.

use nalgebra::Vector3;
use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{finite, read_rows, read_vector, rows_to_py};
use super::device::PyDevice;
use super::errors::{core_error, parameter_error};
use super::interrupt;
use super::plan::{plan_error, PyPlan};
use crate::adaptive::AdaptiveConfig;
use crate::budget::MemoryBudget;
use crate::controller::ControllerConfig;
use crate::montecarlo::{
    Aggregate, ControllerKind, Dispersions, Draw, MonteCarlo, MonteCarloError, Outcome, RunRecord,
    PERCENTILES,
};
use crate::replan::ReplanConfig;
use crate::sensors::AttitudeSource;
use crate::watch::Watch;
use std::sync::Arc;

fn mc_error(py: Python<'_>, e: MonteCarloError) -> PyErr {
    match e {
        MonteCarloError::Model(err) => core_error(py, err, None),
        other => parameter_error(py, other.to_string()),
    }
}

fn flat<const N: usize>(rows: impl Iterator<Item = [f64; N]>) -> Vec<f64> {
    rows.flat_map(|r| r.into_iter()).collect()
}

/// The runs with the given indices of a Monte Carlo study (radians, SI units). Returns a
/// dict of numpy arrays with one row per index, in the order given. Every 50 ms the call
/// checks for Ctrl-C (and stops the runs) and calls `progress(done, total)` if given; once
/// more at the end. A study too large for the memory budget is a `TooLargeError` first.
#[pyfunction]
#[pyo3(name = "_monte_carlo_runs")]
#[pyo3(signature = (device, plan, indices, *, controller="pd", seed=0, tolerance=crate::montecarlo::DEFAULT_TOLERANCE, theta3_slack=0.0, initial_error=None, mass_rel=0.0, com=0.0, lag=(0.0, 0.0), sensor_noise=None, gyro_noise=0.0, gyro_bias=0.0, speed_resolution=0.0, hinge_resolution=0.0, attitude="direct", release_error=0.0, dt=1e-3, kp=400.0, kv=40.0, substeps=1, threads=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn runs<'py>(
    py: Python<'py>,
    device: &PyDevice,
    plan: &PyPlan,
    indices: Vec<i64>,
    controller: &str,
    seed: u64,
    tolerance: f64,
    theta3_slack: f64,
    initial_error: Option<&Bound<'py, PyAny>>,
    mass_rel: f64,
    com: f64,
    lag: (f64, f64),
    sensor_noise: Option<&Bound<'py, PyAny>>,
    gyro_noise: f64,
    gyro_bias: f64,
    speed_resolution: f64,
    hinge_resolution: f64,
    attitude: &str,
    release_error: f64,
    dt: f64,
    kp: f64,
    kv: f64,
    substeps: usize,
    threads: Option<usize>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = ControllerKind::parse(controller).ok_or_else(|| {
        parameter_error(
            py,
            format!("controller must be 'pd', 'replan' or 'adaptive', got {controller:?}"),
        )
    })?;
    let attitude = AttitudeSource::parse(attitude).ok_or_else(|| {
        parameter_error(
            py,
            format!("attitude must be 'direct' or 'gyro', got {attitude:?}"),
        )
    })?;
    if kind == ControllerKind::Pd {
        plan.inner.check_flat_pd().map_err(|e| plan_error(py, e))?;
    }
    super::sim::warn_if_not_planned_for(py, &device.inner, plan)?;
    if indices.is_empty() {
        return Err(parameter_error(py, "indices must hold at least one run"));
    }
    let indices: Vec<u64> = indices
        .iter()
        .map(|&i| {
            u64::try_from(i)
                .map_err(|_| parameter_error(py, format!("run indices must be >= 0, got {i}")))
        })
        .collect::<PyResult<_>>()?;
    let duration = plan.inner.duration();
    let dt = finite(py, "dt", dt)?;
    if dt <= 0.0 || dt > duration {
        return Err(parameter_error(
            py,
            format!("dt must be in (0, duration = {duration:?}] s, got {dt:?}"),
        ));
    }
    // Every run would fail on this (sim::simulate): say it once, up front.
    let samples = crate::clock::SampleClock::steps_for(duration, dt);
    if samples > crate::sim::MAX_SAMPLES as f64 {
        return Err(parameter_error(
            py,
            format!(
                "dt = {dt:?} gives {samples:e} samples over {duration:?} s; a run has at most 1e6"
            ),
        ));
    }
    if substeps == 0 || substeps > 1000 {
        return Err(parameter_error(
            py,
            format!("substeps must be in 1..=1000, got {substeps}"),
        ));
    }
    for (name, v) in [("kp", kp), ("kv", kv)] {
        let v = finite(py, name, v)?;
        if v <= 0.0 || v > 1e9 {
            return Err(parameter_error(
                py,
                format!("{name} must be in (0, 1e9], got {v:?}"),
            ));
        }
    }
    let four = |o: Option<&Bound<'py, PyAny>>, name: &str| -> PyResult<[f64; 4]> {
        match o {
            None => Ok([0.0; 4]),
            Some(o) => read_vector::<4>(o, name),
        }
    };
    let mc = MonteCarlo {
        dispersions: Dispersions {
            initial_error: four(initial_error, "initial_error")?,
            mass_rel,
            com,
            lag,
            sensor_noise: four(sensor_noise, "sensor_noise")?,
            gyro_noise,
            gyro_bias,
            speed_resolution,
            hinge_resolution,
            attitude,
            release_error,
        },
        seed,
        tolerance,
        theta3_slack,
        config: ControllerConfig {
            kp: Vector3::repeat(kp),
            kv: Vector3::repeat(kv),
            sample_time: dt,
            // The controller scales its commands to the device's motors.
            speed_limits: device.inner.actuators().max_speed,
            ..ControllerConfig::default()
        },
        replan: ReplanConfig::default().sampled(dt),
        adaptive: AdaptiveConfig {
            replan: AdaptiveConfig::default().replan.sampled(dt),
            ..AdaptiveConfig::default()
        },
        substeps,
        ..MonteCarlo::new(device.inner, plan.inner.clone(), kind)
    };
    if threads == Some(0) {
        return Err(parameter_error(py, "threads must be >= 1 (or None), got 0"));
    }
    // A pool of this call's own, not rayon's global one: its threads exist in this process
    // even when it was forked from one whose global pool had started (a fork-based
    // ProcessPoolExecutor after a local run would otherwise wait on threads that are gone).
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| parameter_error(py, format!("cannot start {threads} threads: {e}")))?;
    let total = indices.len();
    check_size(py, total)?;
    let watch = Arc::new(Watch::default());
    let worker = Arc::clone(&watch);
    let report = |done: usize| -> PyResult<()> {
        progress.map_or(Ok(()), |f| f.call1((done, total)).map(drop))
    };
    let records = interrupt::run(
        py,
        "monte_carlo",
        move || pool.install(|| mc.run_indices_watched(&indices, &worker)),
        |_| report(watch.done()),
        Some(&|| watch.cancel()),
    )?
    .map_err(|e| mc_error(py, e))?;
    report(total)?;
    records_to_py(py, &records)
}

/// Bytes a run takes in a study's result: its record, the numpy rows made from it, the
/// copies `_monte_carlo_summary` works on and the run index (a generous estimate).
fn bytes_per_run() -> usize {
    std::mem::size_of::<RunRecord>() + 512
}

/// `TooLargeError` if the result of `n` runs would not fit the memory budget.
fn check_size(py: Python<'_>, n: usize) -> PyResult<()> {
    MemoryBudget::default()
        .check("monte_carlo", n, bytes_per_run())
        .map_err(|e| core_error(py, e, None))
}

/// Refuse, before any work, a study of `n` runs whose result would not fit the memory budget
/// (`TooLargeError` with the size); `flatfall.monte_carlo` calls it first.
#[pyfunction]
#[pyo3(name = "_monte_carlo_check_size")]
pub(crate) fn check_size_py(py: Python<'_>, n: usize) -> PyResult<()> {
    check_size(py, n)
}

fn records_to_py<'py>(py: Python<'py>, recs: &[RunRecord]) -> PyResult<Bound<'py, PyDict>> {
    let n = Some(recs.len());
    let d = PyDict::new(py);
    let ints = |f: &dyn Fn(&RunRecord) -> i64| -> Vec<i64> { recs.iter().map(f).collect() };
    let bools = |f: &dyn Fn(&RunRecord) -> bool| -> Vec<bool> { recs.iter().map(f).collect() };
    d.set_item("index", PyArray1::from_vec(py, ints(&|r| r.index as i64)))?;
    d.set_item("success", PyArray1::from_vec(py, bools(&|r| r.success)))?;
    d.set_item(
        "final_error",
        rows_to_py(py, n, 4, flat(recs.iter().map(|r| r.final_error)))?,
    )?;
    d.set_item(
        "theta3_range",
        rows_to_py(py, n, 2, flat(recs.iter().map(|r| r.theta3_range)))?,
    )?;
    d.set_item(
        "theta3_within",
        PyArray1::from_vec(py, bools(&|r| r.theta3_within)),
    )?;
    d.set_item(
        "peak_speeds",
        rows_to_py(py, n, 3, flat(recs.iter().map(|r| r.peak_speeds)))?,
    )?;
    let t_end: Vec<f64> = recs.iter().map(|r| r.t_end).collect();
    d.set_item("t_end", PyArray1::from_vec(py, t_end))?;
    d.set_item(
        "stopped",
        PyArray1::from_vec(py, bools(&|r| r.stop.is_some())),
    )?;
    let stop_time: Vec<f64> = recs
        .iter()
        .map(|r| r.stop.map_or(f64::NAN, |s| s.0))
        .collect();
    d.set_item("stop_time", PyArray1::from_vec(py, stop_time))?;
    let reasons: Vec<Option<String>> = recs
        .iter()
        .map(|r| r.stop.map(|s| s.1.to_string()))
        .collect();
    d.set_item("stop_reason", reasons)?;
    d.set_item(
        "replans",
        PyArray1::from_vec(py, ints(&|r| r.replans as i64)),
    )?;
    d.set_item(
        "replan_failures",
        PyArray1::from_vec(py, ints(&|r| r.replan_failures as i64)),
    )?;
    d.set_item(
        "replan_rejections",
        PyArray1::from_vec(py, ints(&|r| r.replan_rejections as i64)),
    )?;
    // The adaptive loop's identification (absent for the other loops: no placeholder NaNs).
    let identified: Option<Vec<(f64, [f64; 3])>> = recs
        .iter()
        .map(|r| r.k_error.zip(r.time_constants))
        .collect();
    if let Some(found) = identified {
        let k_error: Vec<f64> = found.iter().map(|f| f.0).collect();
        d.set_item("k_error", PyArray1::from_vec(py, k_error))?;
        d.set_item(
            "time_constants",
            rows_to_py(py, n, 3, flat(found.iter().map(|f| f.1)))?,
        )?;
    }
    d.set_item(
        "gyro_bias",
        rows_to_py(py, n, 3, flat(recs.iter().map(|r| r.draw.gyro_bias)))?,
    )?;
    d.set_item(
        "release_error",
        rows_to_py(py, n, 3, flat(recs.iter().map(|r| r.draw.release_error)))?,
    )?;
    d.set_item(
        "initial_error",
        rows_to_py(py, n, 4, flat(recs.iter().map(|r| r.draw.initial_error)))?,
    )?;
    d.set_item(
        "mass_factor",
        rows_to_py(py, n, 4, flat(recs.iter().map(|r| r.draw.mass_factor)))?,
    )?;
    let com = rows_to_py(
        py,
        n,
        12,
        flat(
            recs.iter()
                .map(|r| <[f64; 12]>::try_from(r.draw.com_offset.as_flattened()).unwrap()),
        ),
    )?;
    d.set_item(
        "com_offset",
        com.call_method1("reshape", (recs.len(), 4, 3))?,
    )?;
    d.set_item(
        "lag",
        rows_to_py(py, n, 3, flat(recs.iter().map(|r| r.draw.lag)))?,
    )?;
    let seeds: Vec<u64> = recs.iter().map(|r| r.draw.sensor_seed).collect();
    d.set_item("sensor_seed", PyArray1::from_vec(py, seeds))?;
    d.set_item(
        "rejected",
        PyArray1::from_vec(py, ints(&|r| r.draw.rejected as i64)),
    )?;
    Ok(d)
}

/// Statistics of runs (possibly merged from several batches): success counts, the mean,
/// standard deviation and percentiles of the landing error per angle, and the indices of
/// the `keep_worst` worst runs.
#[pyfunction]
#[pyo3(name = "_monte_carlo_summary")]
#[pyo3(signature = (index, final_error, theta3_within, stopped, success, rejected, *, tolerance, keep_worst=5))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn summary<'py>(
    py: Python<'py>,
    index: Vec<i64>,
    final_error: PyReadonlyArray2<'py, f64>,
    theta3_within: Vec<bool>,
    stopped: Vec<bool>,
    success: Vec<bool>,
    rejected: Vec<i64>,
    tolerance: f64,
    keep_worst: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let n = index.len();
    let e = final_error.as_array();
    if e.shape() != [n, 4] {
        return Err(parameter_error(
            py,
            format!("final_error must have shape ({n}, 4), got {:?}", e.shape()),
        ));
    }
    for (name, len) in [
        ("theta3_within", theta3_within.len()),
        ("stopped", stopped.len()),
        ("success", success.len()),
        ("rejected", rejected.len()),
    ] {
        if len != n {
            return Err(parameter_error(
                py,
                format!("{name} must have {n} entries, got {len}"),
            ));
        }
    }
    if let Some(k) = (0..n).find(|&k| index[k] < 0 || rejected[k] < 0) {
        return Err(parameter_error(
            py,
            format!(
                "index and rejected must be >= 0, got {} and {} at row {k}",
                index[k], rejected[k]
            ),
        ));
    }
    let outcomes: Vec<Outcome> = (0..n)
        .map(|k| Outcome {
            index: index[k] as u64,
            final_error: [e[[k, 0]], e[[k, 1]], e[[k, 2]], e[[k, 3]]],
            theta3_within: theta3_within[k],
            stopped: stopped[k],
            success: success[k],
            rejected: rejected[k] as usize,
        })
        .collect();
    let a = Aggregate::of(&outcomes, tolerance, keep_worst).map_err(|e| mc_error(py, e))?;
    let d = PyDict::new(py);
    d.set_item("runs", a.runs)?;
    d.set_item("successes", a.successes)?;
    d.set_item("success_rate", a.success_rate)?;
    d.set_item("within_tolerance", a.within_tolerance)?;
    d.set_item("theta3_within", a.theta3_within)?;
    d.set_item("stopped", a.stopped)?;
    d.set_item("rejected_draws", a.rejected_draws)?;
    d.set_item("tolerance", tolerance)?;
    d.set_item("mean", PyArray1::from_slice(py, &a.mean))?;
    d.set_item("std", PyArray1::from_slice(py, &a.std))?;
    d.set_item("percentile_levels", PyArray1::from_slice(py, &PERCENTILES))?;
    d.set_item(
        "abs_percentiles",
        rows_to_py(
            py,
            Some(PERCENTILES.len()),
            4,
            flat(a.abs_percentiles.into_iter()),
        )?,
    )?;
    let worst: Vec<i64> = a.worst.iter().map(|&i| i as i64).collect();
    d.set_item("worst", worst)?;
    Ok(d)
}

/// The plant device of a draw: the device's bodies with masses scaled by `mass_factor` (4)
/// and centres of mass moved by `com_offset` (4 x 3, m).
#[pyfunction]
#[pyo3(name = "_monte_carlo_plant")]
pub(crate) fn plant(
    py: Python<'_>,
    device: &PyDevice,
    mass_factor: &Bound<'_, PyAny>,
    com_offset: &Bound<'_, PyAny>,
) -> PyResult<PyDevice> {
    let mass_factor = read_vector::<4>(mass_factor, "mass_factor")?;
    let rows = read_rows(com_offset, "com_offset", 3)?;
    if rows.batch != Some(4) {
        return Err(parameter_error(
            py,
            format!(
                "com_offset must have shape (4, 3), got {}",
                rows.shape_str(3)
            ),
        ));
    }
    let mut com_offset = [[0.0; 3]; 4];
    for (k, row) in com_offset.iter_mut().enumerate() {
        row.copy_from_slice(&rows.data[3 * k..3 * k + 3]);
    }
    let draw = Draw {
        initial_error: [0.0; 4],
        mass_factor,
        com_offset,
        lag: [0.0; 3],
        sensor_seed: 0,
        rejected: 0,
        gyro_bias: [0.0; 3],
        release_error: [0.0; 3],
    };
    let inner = draw.plant_device(&device.inner)?;
    Ok(PyDevice { inner })
}

/// The core's dispersion preset `name` as the keyword arguments of `_monte_carlo_runs`
/// (radians, SI), for the test that keeps `flatfall.montecarlo.PRESETS` equal to it.
#[pyfunction]
#[pyo3(name = "_dispersion_preset")]
pub(crate) fn preset<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = Dispersions::preset(name).ok_or_else(|| {
        parameter_error(
            py,
            format!(
                "unknown dispersion preset {name:?}; known: {}",
                crate::montecarlo::PRESETS.join(", ")
            ),
        )
    })?;
    let out = PyDict::new(py);
    out.set_item("initial_error", d.initial_error)?;
    out.set_item("mass_rel", d.mass_rel)?;
    out.set_item("com", d.com)?;
    out.set_item("lag", d.lag)?;
    out.set_item("sensor_noise", d.sensor_noise)?;
    out.set_item("gyro_noise", d.gyro_noise)?;
    out.set_item("gyro_bias", d.gyro_bias)?;
    out.set_item("speed_resolution", d.speed_resolution)?;
    out.set_item("hinge_resolution", d.hinge_resolution)?;
    out.set_item("attitude", d.attitude.name())?;
    out.set_item("release_error", d.release_error)?;
    Ok(out)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(preset, m)?)?;
    m.add(
        "CONTROLLERS",
        crate::montecarlo::ControllerKind::ALL.map(crate::montecarlo::ControllerKind::name),
    )?;
    m.add("MAX_SIM_SAMPLES", crate::sim::MAX_SAMPLES)?;
    m.add_function(wrap_pyfunction!(runs, m)?)?;
    m.add_function(wrap_pyfunction!(summary, m)?)?;
    m.add_function(wrap_pyfunction!(plant, m)?)?;
    m.add_function(wrap_pyfunction!(check_size_py, m)?)?;
    Ok(())
}
