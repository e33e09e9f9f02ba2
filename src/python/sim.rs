//! Binding of the closed loop: `simulate(device, plan, controller="pd" | "replan" |
//! "adaptive", ...)`.

use nalgebra::{Vector3, Vector4};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{count, finite, read_vector, rows_to_py, seed as read_seed, IntArg};
use super::device::PyDevice;
use super::errors::{core_error, parameter_error, FlatfallWarning, SimulationStoppedError};
use super::interrupt;
use super::plan::{plan_error, PyPlan};
use crate::adaptive::{simulate_adaptive, AdaptiveConfig};
use crate::controller::{Controller, ControllerConfig};
use crate::error::Error;
use crate::estimator::Identified;
use crate::montecarlo::ControllerKind;
use crate::noise::Sensor;
use crate::plant::{Actuator, Plant, PlantState};
use crate::replan::{simulate_replanning, PlanReference, ReplanConfig, ReplanStats};
use crate::sensors::{AttitudeSource, SensorModel};
use crate::sim::{simulate as run_simulation, SimOptions, Simulation};
use crate::units;

/// An initial error or sensor noise this large (rad, about 57 deg) is named in the message
/// of a run that stopped: it may have been meant in degrees.
const LARGE_ANGLE: f64 = 1.0;

fn rows<const N: usize>(v: &[[f64; N]]) -> Vec<f64> {
    v.iter().flat_map(|r| r.iter().copied()).collect()
}

fn optional3(
    py: Python<'_>,
    obj: Option<&Bound<'_, PyAny>>,
    name: &str,
) -> PyResult<Option<[f64; 3]>> {
    match obj {
        None => Ok(None),
        Some(o) => {
            if let Ok(x) = o.extract::<f64>() {
                Ok(Some([finite(py, name, x)?; 3]))
            } else {
                Ok(Some(read_vector::<3>(o, name)?))
            }
        }
    }
}

/// What the adaptive loop found, for the summary.
struct Identification {
    identified: Identified,
    k_error: f64,
    trusted_at: Option<f64>,
    time_constants: [f64; 3],
}

/// Simulate a plan in closed loop: the plant integrates eq. (6) by RK4 (`substeps` per
/// sample) under zero-order hold of the controller's rotor-speed commands, sampled every
/// `dt` seconds.
///
/// `controller="pd"` is the paper's flat-output PD (eq. 17-18, gains `kp`, `kv`) tracking the
/// plan; `"replan"` tracks with PD on theta and phi, the plan's own hinge rate, and replans
/// from the measured state every `replan_period` s while at least
/// max(`replan_min_remaining`, `replan_stop_fraction` * t_f) is left, keeping theta3
/// `replan_theta3_margin` (rad, default 0.5 deg) inside its range. `"adaptive"` replans
/// too (every 25 ms while 5 % of t_f, at least 50 ms, is left; a replan that needs more than
/// 1.5 times the speeds the current plan still needs is not flown), with the kinematics
/// K = A^-1 B identified in flight from the gyro and the encoders, the actuator lag
/// identified and led, theta3 fed back, and only the sensors' measurements: a gyro with
/// white noise `gyro_noise` (rad/s) and bias `gyro_bias` (rad/s, a number or three),
/// encoders of speed resolution `speed_resolution` (rad/s) and a hinge encoder of
/// resolution `hinge_resolution` (rad); the attitude `attitude="direct"` (measured with
/// `sensor_noise`, filtered with the gyro) or `"gyro"` (integrated from the gyro from the
/// release attitude off by `release_error`, rad, a number or three).
/// `initial_error` (rad) is added to the plan's start posture (psi, theta, phi, theta3);
/// `plant` is a Device for the plant (parameter mismatch; default the plan's device);
/// `actuator_lag` (s) first-order servo time constants and `actuator_limit` (rad/s) their
/// saturation (a number or three); `sensor_noise` (rad) the standard deviation of the
/// measured angles (a number or four) with `seed`; `speed_limits` (rad/s) limits the
/// controller's commands.
///
/// Returns a dict of numpy arrays `t` (N,), `posture` (N, 4), `rotor_speeds` (N, 3),
/// `commands` (N, 3), `flat_error` (N, 3), `momentum` (N, 3) (H of the plant device),
/// `model_momentum` (N, 3) (H of the controller's device on the plant's motion) and
/// `summary` (dict).
///
/// A run that stops early (it diverged, or reached or crossed a singular set) raises
/// `SimulationStoppedError` with the time, the cause and the records up to the stop
/// (`result`); with `partial=True` it returns those records with a `FlatfallWarning`
/// (`summary["stopped"]` holds the time and the cause). Ctrl-C is checked every 50 ms.
#[pyfunction]
#[pyo3(signature = (device, plan, *, controller="pd", dt=1e-3, initial_error=None, plant=None, kp=400.0, kv=40.0, substeps=IntArg::Small(1), actuator_lag=None, actuator_limit=None, sensor_noise=None, seed=IntArg::Small(0), speed_limits=None, hinge_rate_limit=60.0, replan_period=0.025, replan_min_remaining=0.1, replan_stop_fraction=0.15, replan_theta3_margin=None, gyro_noise=0.0, gyro_bias=None, speed_resolution=0.0, hinge_resolution=0.0, attitude="direct", release_error=None, partial=false))]
#[pyo3(
    text_signature = "(device, plan, *, controller=\"pd\", dt=1e-3, initial_error=None, plant=None, kp=400.0, kv=40.0, substeps=1, actuator_lag=None, actuator_limit=None, sensor_noise=None, seed=0, speed_limits=None, hinge_rate_limit=60.0, replan_period=0.025, replan_min_remaining=0.1, replan_stop_fraction=0.15, replan_theta3_margin=None, gyro_noise=0.0, gyro_bias=None, speed_resolution=0.0, hinge_resolution=0.0, attitude=\"direct\", release_error=None, partial=False)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    device: &PyDevice,
    plan: &PyPlan,
    controller: &str,
    dt: f64,
    initial_error: Option<&Bound<'py, PyAny>>,
    plant: Option<&PyDevice>,
    kp: f64,
    kv: f64,
    substeps: IntArg,
    actuator_lag: Option<&Bound<'py, PyAny>>,
    actuator_limit: Option<&Bound<'py, PyAny>>,
    sensor_noise: Option<&Bound<'py, PyAny>>,
    seed: IntArg,
    speed_limits: Option<&Bound<'py, PyAny>>,
    hinge_rate_limit: f64,
    replan_period: f64,
    replan_min_remaining: f64,
    replan_stop_fraction: f64,
    replan_theta3_margin: Option<f64>,
    gyro_noise: f64,
    gyro_bias: Option<&Bound<'py, PyAny>>,
    speed_resolution: f64,
    hinge_resolution: f64,
    attitude: &str,
    release_error: Option<&Bound<'py, PyAny>>,
    partial: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = ControllerKind::parse(controller).ok_or_else(|| {
        parameter_error(
            py,
            format!("controller must be 'pd', 'replan' or 'adaptive', got {controller:?}"),
        )
    })?;
    let replanning = kind != ControllerKind::Pd;
    let attitude = AttitudeSource::parse(attitude).ok_or_else(|| {
        parameter_error(
            py,
            format!("attitude must be 'direct' or 'gyro', got {attitude:?}"),
        )
    })?;
    let p = &plan.inner;
    if !replanning {
        p.check_flat_pd().map_err(|e| plan_error(py, e))?;
    }
    let duration = p.duration();
    let dt = finite(py, "dt", dt)?;
    if dt <= 0.0 || dt > duration {
        return Err(parameter_error(
            py,
            format!("dt must be in (0, duration = {duration:?}] s, got {dt:?}"),
        ));
    }
    let substeps = count(py, "substeps", &substeps)?;
    let seed = read_seed(py, "seed", &seed)?;
    for (name, v) in [
        ("kp", kp),
        ("kv", kv),
        ("hinge_rate_limit", hinge_rate_limit),
    ] {
        finite(py, name, v)?;
    }
    let err = match initial_error {
        Some(o) => read_vector::<4>(o, "initial_error")?,
        None => [0.0; 4],
    };
    if let Err(Error::LooksLikeDegrees {
        index: Some(index),
        value,
        ..
    }) = units::check_radians("initial_error", &err, units::ERROR_BOUND)
    {
        return Err(parameter_error(
            py,
            format!(
                "initial_error[{index}] = {value:?} rad is more than half a turn (an error is \
                 within [-pi, pi]) and looks like degrees: for {value:?} deg pass \
                 math.radians({value:?}) = {:.6} rad",
                value.to_radians()
            ),
        ));
    }
    let lag = optional3(py, actuator_lag, "actuator_lag")?.unwrap_or([0.0; 3]);
    let sat = optional3(py, actuator_limit, "actuator_limit")?;
    let limits = optional3(py, speed_limits, "speed_limits")?;
    let mut noise = [0.0; 4];
    let sensor = match sensor_noise {
        None => None,
        Some(o) => {
            let sigma = if let Ok(x) = o.extract::<f64>() {
                [finite(py, "sensor_noise", x)?; 4]
            } else {
                read_vector::<4>(o, "sensor_noise")?
            };
            noise = sigma;
            Some(Sensor::new(Vector4::from(sigma), seed)?)
        }
    };
    let model = device.inner;
    let plant_device = plant.map_or(model, |d| d.inner);
    let actuators = [0, 1, 2].map(|i| Actuator {
        time_constant: lag[i],
        limit: sat.map(|s| s[i]),
    });
    let plant = Plant::with_actuators(plant_device, actuators)?;
    let config = ControllerConfig {
        kp: Vector3::repeat(kp),
        kv: Vector3::repeat(kv),
        sample_time: dt,
        hinge_rate_limit,
        speed_limits: limits.map_or([None; 3], |l| l.map(Some)),
        hinge_feedforward: replanning,
    };
    let start = p.maneuver.start + Vector4::from(err);
    let initial = PlantState::at_rest(start);
    let replan_cfg = ReplanConfig {
        period: replan_period,
        min_remaining: replan_min_remaining,
        stop_fraction: replan_stop_fraction,
        theta3_margin: match replan_theta3_margin {
            Some(m) => finite(py, "replan_theta3_margin", m)?,
            None => ReplanConfig::default().theta3_margin,
        },
    };
    let sensors = SensorModel {
        gyro_noise: finite(py, "gyro_noise", gyro_noise)?,
        gyro_bias: optional3(py, gyro_bias, "gyro_bias")?.unwrap_or([0.0; 3]),
        speed_resolution: finite(py, "speed_resolution", speed_resolution)?,
        hinge_resolution: finite(py, "hinge_resolution", hinge_resolution)?,
        attitude,
        attitude_noise: [noise[0], noise[1], noise[2]],
        hinge_noise: noise[3],
        release_error: optional3(py, release_error, "release_error")?.unwrap_or([0.0; 3]),
    };
    sensors.validate()?;
    let plan_copy = p.clone();
    let work =
        move || -> crate::error::Result<(Simulation, ReplanStats, Option<Identification>)> {
            {
                if kind == ControllerKind::Adaptive {
                    simulate_adaptive(
                        &model,
                        &plan_copy,
                        &plant,
                        initial,
                        config,
                        &AdaptiveConfig {
                            replan: ReplanConfig {
                                theta3_margin: replan_cfg.theta3_margin,
                                ..AdaptiveConfig::default().replan
                            },
                            ..AdaptiveConfig::default()
                        },
                        &sensors,
                        seed,
                        substeps,
                    )
                    .map(|r| {
                        let found = Identification {
                            identified: r.identified,
                            k_error: r.k_error,
                            trusted_at: r.trusted_at,
                            time_constants: r.time_constants,
                        };
                        (r.simulation, r.replans, Some(found))
                    })
                } else if replanning {
                    simulate_replanning(
                        &model,
                        &plan_copy,
                        &plant,
                        initial,
                        config,
                        &replan_cfg,
                        substeps,
                        sensor,
                    )
                    .map(|r| (r.simulation, r.replans, None))
                } else {
                    let reference = PlanReference {
                        trajectory: plan_copy.trajectory,
                        t0: 0.0,
                    };
                    let mut ctrl = Controller::new(model, reference, config, 0.0)?;
                    let options = SimOptions {
                        t0: 0.0,
                        duration,
                        substeps,
                        sensor,
                    };
                    run_simulation(&mut ctrl, &plant, initial, &options)
                        .map(|s| (s, ReplanStats::default(), None))
                }
            }
        };
    let outcome = interrupt::run(py, "simulate", work, |_| Ok(()), None)?;
    let (sim, stats, adaptive) = outcome.map_err(|e| core_error(py, e, None))?;
    let rec = &sim.record;
    let n = rec.t.len();
    let d = PyDict::new(py);
    d.set_item("t", numpy::PyArray1::from_slice(py, &rec.t))?;
    d.set_item("posture", rows_to_py(py, Some(n), 4, rows(&rec.posture))?)?;
    d.set_item(
        "rotor_speeds",
        rows_to_py(py, Some(n), 3, rows(&rec.rotor_speeds))?,
    )?;
    d.set_item("commands", rows_to_py(py, Some(n), 3, rows(&rec.commands))?)?;
    d.set_item(
        "flat_error",
        rows_to_py(py, Some(n), 3, rows(&rec.flat_error))?,
    )?;
    d.set_item("momentum", rows_to_py(py, Some(n), 3, rows(&rec.momentum))?)?;
    d.set_item(
        "model_momentum",
        rows_to_py(py, Some(n), 3, rows(&rec.model_momentum))?,
    )?;
    let s = &sim.summary;
    let last = Vector4::from(rec.posture[n - 1]);
    let mut final_error = last - p.maneuver.end;
    final_error[0] -= (final_error[0] / core::f64::consts::TAU).round() * core::f64::consts::TAU;
    let summary = PyDict::new(py);
    summary.set_item("controller", controller)?;
    summary.set_item("t_end", s.t_end)?;
    summary.set_item(
        "final_error",
        (
            final_error[0],
            final_error[1],
            final_error[2],
            final_error[3],
        ),
    )?;
    summary.set_item("final_flat_error", s.final_flat_error)?;
    summary.set_item("peak_speeds", s.peak_speeds)?;
    summary.set_item("theta3_range", (s.theta3_range[0], s.theta3_range[1]))?;
    let (lo, hi) = p.limits.theta3;
    summary.set_item(
        "theta3_within_limits",
        s.theta3_range[0] >= lo && s.theta3_range[1] <= hi,
    )?;
    summary.set_item("time_saturated", s.time_saturated)?;
    summary.set_item("lambda3_events", s.lambda3_events)?;
    summary.set_item("peak_momentum", s.peak_momentum)?;
    summary.set_item("peak_model_momentum", s.peak_model_momentum)?;
    summary.set_item("replans", stats.times.len())?;
    summary.set_item("replan_times", stats.times.clone())?;
    summary.set_item("replan_solve_seconds", stats.solve_seconds.clone())?;
    summary.set_item(
        "replan_failures",
        stats
            .failures
            .iter()
            .map(|(t, m)| (*t, m.clone()))
            .collect::<Vec<_>>(),
    )?;
    summary.set_item(
        "replan_rejections",
        stats
            .rejected
            .iter()
            .map(|(t, m)| (*t, m.clone()))
            .collect::<Vec<_>>(),
    )?;
    if let Some(a) = &adaptive {
        let id = &a.identified;
        let k_rows =
            |k: &nalgebra::Matrix3<f64>| [0, 1, 2].map(|i| [k[(i, 0)], k[(i, 1)], k[(i, 2)]]);
        summary.set_item("identified_k", k_rows(&id.k))?;
        summary.set_item("true_k", k_rows(&plant_device.kinematics_matrix()))?;
        summary.set_item("k_error", a.k_error)?;
        summary.set_item("k_rel_std", id.k_rel_std)?;
        summary.set_item("rate_rel_std", id.rate_rel_std)?;
        summary.set_item("trusted_at", a.trusted_at)?;
        summary.set_item("gyro_bias_estimate", [id.bias[0], id.bias[1], id.bias[2]])?;
        summary.set_item("gyro_bias_std", id.bias_std)?;
        summary.set_item("time_constants", a.time_constants)?;
        summary.set_item("true_time_constants", lag)?;
    }
    summary.set_item(
        "stopped",
        sim.stopped.map(|st| (st.t, st.error.to_string())),
    )?;
    d.set_item("summary", summary)?;
    match sim.stopped {
        None => Ok(d),
        Some(stop) => {
            let angles = [("initial_error", &err), ("sensor_noise", &noise)];
            stopped(py, d, stop.t, stop.error, &angles, partial)
        }
    }
}

/// A run that stopped at `t` on `error`: `SimulationStoppedError` carrying the records `d`,
/// or (`partial`) `d` itself with a `FlatfallWarning`. Both say when and why, and name the
/// angle arguments (`angles`: name and values, rad) that were large enough to have been
/// meant in degrees.
fn stopped<'py>(
    py: Python<'py>,
    d: Bound<'py, PyDict>,
    t: f64,
    error: Error,
    angles: &[(&str, &[f64; 4])],
    partial: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let (condition, set) = match error {
        Error::Diverged { .. } => ("diverged", None),
        Error::Singular { set, .. } => ("singular", Some(set.name())),
        Error::Crossed { set, .. } => ("crossed", Some(set.name())),
        _ => ("model_error", None),
    };
    let mut hint = String::new();
    for (name, values) in angles {
        let largest = values.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        if largest >= LARGE_ANGLE {
            hint += &format!(
                " {name} reaches {largest:.3} rad ({:.1} deg): it is in radians \
                 (math.radians converts degrees).",
                largest.to_degrees()
            );
        }
    }
    let message = format!(
        "the simulation stopped at t = {t:.4} s of the plan: {error}.{hint} The records up to \
         the stop are in the exception's `result` (or pass partial=True to get them with a \
         warning)."
    );
    if partial {
        let warning = py.get_type::<FlatfallWarning>();
        PyErr::warn(py, &warning, &std::ffi::CString::new(message)?, 1)?;
        return Ok(d);
    }
    let err = SimulationStoppedError::new_err(message);
    let exc = err.value(py);
    exc.setattr("t", t)?;
    exc.setattr("condition", condition)?;
    exc.setattr("set", set)?;
    exc.setattr("cause", error.to_string())?;
    exc.setattr("result", d)?;
    Err(err)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}
