//! Binding of the closed loop: `simulate(device, plan, controller="pd" | "replan" |
//! "adaptive", ...)`.
//!
//! The keyword arguments are gathered as given ([`SimArgs`]) and parsed and checked in one
//! place into a [`SimSetup`] (the controller, the plant and its actuators, the sensors, the
//! replanning), which flies the plan on a thread of its own ([`SimSetup::run`]); the run
//! becomes a `Simulation` ([`simulation_result`], classes in `results::sim`).

use nalgebra::{Vector3, Vector4};
use pyo3::prelude::*;

use super::arrays::{
    count, finite, finite_real, optional_real, read_vector, real, rows_to_py, seed as read_seed,
    IntArg, Real,
};
use super::device::PyDevice;
use super::errors::{core_error, parameter_error, FlatfallWarning, SimulationStoppedError};
use super::interrupt;
use super::plan::{plan_error, PyPlan};
use super::results::{frozen, Array, Identification, SimulationResult, SimulationSummary};
use crate::adaptive::{simulate_adaptive, AdaptiveConfig};
use crate::clock::SampleClock;
use crate::controller::{Controller, ControllerConfig};
use crate::device::Device;
use crate::error::Error;
use crate::estimator::Identified;
use crate::montecarlo::ControllerKind;
use crate::noise::Sensor;
use crate::planner::Plan;
use crate::plant::{Actuator, Plant, PlantState};
use crate::replan::{simulate_replanning, PlanReference, ReplanConfig, ReplanStats};
use crate::sensors::{AttitudeSource, SensorModel};
use crate::sim::{simulate as run_simulation, SimOptions, Simulation, MAX_SAMPLES};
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
            if let Ok(x) = o.extract::<Real>() {
                Ok(Some([finite_real(py, name, x)?; 3]))
            } else {
                Ok(Some(read_vector::<3>(o, name)?))
            }
        }
    }
}

/// What the adaptive loop found, for the summary.
struct Found {
    identified: Identified,
    k_error: f64,
    trusted_at: Option<f64>,
    time_constants: [f64; 3],
}

/// The keyword arguments of `simulate` as Python passed them (see [`simulate`]).
struct SimArgs<'a, 'py> {
    controller: &'a str,
    dt: f64,
    initial_error: Option<&'a Bound<'py, PyAny>>,
    plant: Option<&'a PyDevice>,
    kp: f64,
    kv: f64,
    substeps: IntArg,
    actuator_lag: Option<&'a Bound<'py, PyAny>>,
    actuator_limit: Option<&'a Bound<'py, PyAny>>,
    sensor_noise: Option<&'a Bound<'py, PyAny>>,
    seed: IntArg,
    speed_limits: Option<&'a Bound<'py, PyAny>>,
    hinge_rate_limit: f64,
    replan_period: Option<f64>,
    replan_min_remaining: f64,
    replan_stop_fraction: f64,
    replan_theta3_margin: Option<f64>,
    gyro_noise: f64,
    gyro_bias: Option<&'a Bound<'py, PyAny>>,
    speed_resolution: f64,
    hinge_resolution: f64,
    attitude: &'a str,
    release_error: Option<&'a Bound<'py, PyAny>>,
}

/// The options of one closed-loop run, parsed and checked in one place
/// ([`SimSetup::parse`]): the controller, the plant with its actuators, the sensors, the
/// replanning, and where the run starts.
struct SimSetup {
    /// Which loop flies the plan.
    kind: ControllerKind,
    /// Gains, sample time, command limits (eq. 17-18).
    config: ControllerConfig,
    /// The plant: its device (the plan's, or a mismatched one) and actuators.
    plant: Plant,
    /// The plant's device.
    plant_device: Device,
    /// The actuators' servo time constants (s).
    lag: [f64; 3],
    /// The adaptive loop's sensors (gyro, encoders, attitude source).
    sensors: SensorModel,
    /// The posture sensor of the PD and replanning loops (None: exact measurements).
    sensor: Option<Sensor>,
    /// Standard deviations of the measured angles (rad).
    noise: [f64; 4],
    /// Seed of the sensors' noise.
    seed: u64,
    /// When and how the replanning loops replan.
    replan: ReplanConfig,
    /// The error added to the plan's start posture (rad).
    initial_error: [f64; 4],
    /// RK4 steps per sample.
    substeps: usize,
}

impl SimSetup {
    /// Check and convert the keyword arguments for a run of `plan` with the controller's
    /// device `model` (also the plant's unless `plant` is given).
    fn parse(py: Python<'_>, model: Device, plan: &Plan, a: &SimArgs<'_, '_>) -> PyResult<Self> {
        let kind = ControllerKind::parse(a.controller).ok_or_else(|| {
            parameter_error(
                py,
                format!(
                    "controller must be 'pd', 'replan' or 'adaptive', got {:?}",
                    a.controller
                ),
            )
        })?;
        let replanning = kind != ControllerKind::Pd;
        let attitude = AttitudeSource::parse(a.attitude).ok_or_else(|| {
            parameter_error(
                py,
                format!("attitude must be 'direct' or 'gyro', got {:?}", a.attitude),
            )
        })?;
        if !replanning {
            plan.check_flat_pd().map_err(|e| plan_error(py, e))?;
        }
        let duration = plan.duration();
        let dt = finite(py, "dt", a.dt)?;
        if dt <= 0.0 || dt > duration {
            return Err(parameter_error(
                py,
                format!("dt must be in (0, duration = {duration:?}] s, got {dt:?}"),
            ));
        }
        // The core's step limit, in the argument's terms (the core names the ratio).
        let samples = SampleClock::steps_for(duration, dt);
        if samples > MAX_SAMPLES as f64 {
            let count = if samples < 1e15 {
                format!("{samples:.0}")
            } else {
                format!("{samples:.3e}")
            };
            return Err(parameter_error(
                py,
                format!(
                    "dt = {dt:?} s makes {count} samples of the {duration:?} s plan, more than \
                     the {MAX_SAMPLES} a run may have: give dt >= {:.3e} s",
                    duration / MAX_SAMPLES as f64
                ),
            ));
        }
        let substeps = count(py, "substeps", &a.substeps)?;
        let seed = read_seed(py, "seed", &a.seed)?;
        for (name, v) in [
            ("kp", a.kp),
            ("kv", a.kv),
            ("hinge_rate_limit", a.hinge_rate_limit),
        ] {
            finite(py, name, v)?;
        }
        let initial_error = initial_error(py, a.initial_error)?;
        let theta0 = plan.maneuver.start[1] + initial_error[1];
        if theta0.abs() >= core::f64::consts::FRAC_PI_2 - EULER_CLEARANCE {
            return Err(parameter_error(
                py,
                format!(
                    "initial_error[1] = {:?} rad ({:.3} deg) puts the release at theta = {:.3} deg \
                     (the plan starts at {:.3} deg): the Euler angles are singular at |theta| = \
                     90 deg, where the loop can neither start nor pass; give an error that keeps \
                     |theta| below 90 deg",
                    initial_error[1],
                    initial_error[1].to_degrees(),
                    theta0.to_degrees(),
                    plan.maneuver.start[1].to_degrees()
                ),
            ));
        }
        let lag = optional3(py, a.actuator_lag, "actuator_lag")?.unwrap_or([0.0; 3]);
        let sat = optional3(py, a.actuator_limit, "actuator_limit")?;
        // Named as passed (the core names the actuator): rotor 1, rotor 2, hinge. Both are
        // finite (`optional3`).
        if let Some(i) = lag.iter().position(|t| *t < 0.0) {
            return Err(parameter_error(
                py,
                format!(
                    "actuator_lag[{i}] = {:?} s must be finite and >= 0 (a servo's time \
                     constant; 0 follows the command at once)",
                    lag[i]
                ),
            ));
        }
        if let Some((i, l)) = sat
            .iter()
            .flat_map(|s| s.iter().enumerate())
            .find(|(_, l)| **l <= 0.0)
        {
            return Err(parameter_error(
                py,
                format!(
                    "actuator_limit[{i}] = {l:?} rad/s must be positive and finite (a motor's \
                     largest speed; None for no limit)"
                ),
            ));
        }
        let limits = optional3(py, a.speed_limits, "speed_limits")?;
        let mut noise = [0.0; 4];
        let sensor = match a.sensor_noise {
            None => None,
            Some(o) => {
                noise = if let Ok(x) = o.extract::<Real>() {
                    [finite_real(py, "sensor_noise", x)?; 4]
                } else {
                    read_vector::<4>(o, "sensor_noise")?
                };
                if let Some(i) = noise.iter().position(|s| *s < 0.0) {
                    return Err(parameter_error(
                        py,
                        format!(
                            "sensor_noise[{i}] = {:?} rad must be >= 0 (a standard deviation \
                             per sample)",
                            noise[i]
                        ),
                    ));
                }
                Some(Sensor::new(Vector4::from(noise), seed)?)
            }
        };
        let plant_device = a.plant.map_or(model, |d| d.inner);
        let actuators = [0, 1, 2].map(|i| Actuator {
            time_constant: lag[i],
            limit: sat.map(|s| s[i]),
        });
        let plant = Plant::with_actuators(plant_device, actuators)?;
        let config = ControllerConfig {
            kp: Vector3::repeat(a.kp),
            kv: Vector3::repeat(a.kv),
            sample_time: dt,
            hinge_rate_limit: a.hinge_rate_limit,
            // The model's motors unless given: the controller scales its commands to them.
            speed_limits: limits.map_or(model.actuators().max_speed, |l| l.map(Some)),
            hinge_feedforward: replanning,
        };
        let replan = ReplanConfig {
            period: a
                .replan_period
                .unwrap_or_else(|| ReplanConfig::default().sampled(dt).period),
            min_remaining: a.replan_min_remaining,
            stop_fraction: a.replan_stop_fraction,
            theta3_margin: match a.replan_theta3_margin {
                Some(m) => theta3_margin(py, plan, finite(py, "replan_theta3_margin", m)?)?,
                None => ReplanConfig::default().theta3_margin,
            },
            ..ReplanConfig::default()
        };
        let sensors = SensorModel {
            gyro_noise: finite(py, "gyro_noise", a.gyro_noise)?,
            gyro_bias: optional3(py, a.gyro_bias, "gyro_bias")?.unwrap_or([0.0; 3]),
            speed_resolution: finite(py, "speed_resolution", a.speed_resolution)?,
            hinge_resolution: finite(py, "hinge_resolution", a.hinge_resolution)?,
            attitude,
            attitude_noise: [noise[0], noise[1], noise[2]],
            hinge_noise: noise[3],
            release_error: optional3(py, a.release_error, "release_error")?.unwrap_or([0.0; 3]),
        };
        sensors.validate()?;
        // The pd and replan controllers see the posture directly (with `sensor_noise`): the
        // gyro, the encoders and the attitude estimate are the adaptive loop's sensors, and
        // silently flying without them would look like a run that had them.
        if kind != ControllerKind::Adaptive {
            let given: Vec<&str> = [
                ("gyro_noise", sensors.gyro_noise != 0.0),
                ("gyro_bias", sensors.gyro_bias != [0.0; 3]),
                ("speed_resolution", sensors.speed_resolution != 0.0),
                ("hinge_resolution", sensors.hinge_resolution != 0.0),
                ("attitude", sensors.attitude != AttitudeSource::Direct),
                ("release_error", sensors.release_error != [0.0; 3]),
            ]
            .into_iter()
            .filter_map(|(name, set)| set.then_some(name))
            .collect();
            if !given.is_empty() {
                return Err(parameter_error(
                    py,
                    format!(
                        "{} {} the adaptive loop's sensors, which controller='{}' does not \
                         have (it measures the posture directly, with sensor_noise): pass \
                         controller='adaptive', or leave {} at {}",
                        given.join(", "),
                        if given.len() == 1 { "is one of" } else { "are" },
                        a.controller,
                        if given.len() == 1 { "it" } else { "them" },
                        if given.len() == 1 && given[0] == "attitude" {
                            "'direct'"
                        } else {
                            "the default"
                        }
                    ),
                ));
            }
        }
        Ok(SimSetup {
            kind,
            config,
            plant,
            plant_device,
            lag,
            sensors,
            sensor,
            noise,
            seed,
            replan,
            initial_error,
            substeps,
        })
    }

    /// Fly `plan` with the controller's model `model` (on a thread of its own).
    fn run(
        &self,
        model: &Device,
        plan: &Plan,
    ) -> crate::error::Result<(Simulation, ReplanStats, Option<Found>)> {
        let initial = PlantState::at_rest(plan.maneuver.start + Vector4::from(self.initial_error));
        match self.kind {
            ControllerKind::Adaptive => {
                let adaptive = AdaptiveConfig {
                    replan: ReplanConfig {
                        theta3_margin: self.replan.theta3_margin,
                        ..AdaptiveConfig::default()
                            .replan
                            .sampled(self.config.sample_time)
                    },
                    ..AdaptiveConfig::default()
                };
                simulate_adaptive(
                    model,
                    plan,
                    &self.plant,
                    initial,
                    self.config,
                    &adaptive,
                    &self.sensors,
                    self.seed,
                    self.substeps,
                )
                .map(|r| {
                    let found = Found {
                        identified: r.identified,
                        k_error: r.k_error,
                        trusted_at: r.trusted_at,
                        time_constants: r.time_constants,
                    };
                    (r.simulation, r.replans, Some(found))
                })
            }
            ControllerKind::Replan => simulate_replanning(
                model,
                plan,
                &self.plant,
                initial,
                self.config,
                &self.replan,
                self.substeps,
                self.sensor,
            )
            .map(|r| (r.simulation, r.replans, None)),
            ControllerKind::Pd => {
                let reference = PlanReference {
                    trajectory: plan.trajectory,
                    t0: 0.0,
                };
                let mut ctrl = Controller::new(*model, reference, self.config, 0.0)?;
                let options = SimOptions {
                    t0: 0.0,
                    duration: plan.duration(),
                    substeps: self.substeps,
                    sensor: self.sensor,
                };
                run_simulation(&mut ctrl, &self.plant, initial, &options)
                    .map(|s| (s, ReplanStats::default(), None))
            }
        }
    }
}

/// `replan_theta3_margin` (rad): non-negative and at most a quarter of the plan's θ3 range,
/// the most a replan keeps inside it (more would leave it no room).
fn theta3_margin(py: Python<'_>, plan: &Plan, margin: f64) -> PyResult<f64> {
    let (lo, hi) = plan.limits.theta3;
    let most = 0.25 * (hi - lo);
    if (0.0..=most).contains(&margin) {
        return Ok(margin);
    }
    Err(parameter_error(
        py,
        format!(
            "replan_theta3_margin = {margin:?} rad ({:.3} deg) must be in [0, {most:.6}] rad: a \
             replan keeps theta3 at most a quarter of the plan's theta3 range ({:.3} to {:.3} \
             deg) inside it, so that it has room to move",
            margin.to_degrees(),
            lo.to_degrees(),
            hi.to_degrees()
        ),
    ))
}

/// A `FlatfallWarning` when `model`, the device that flies `plan` as the controller's model,
/// is not the device it was planned for (K = A⁻¹B, all the kinematics take of a device,
/// differs from the plan's by more than rounding): the plan's reference then disagrees with
/// the model that flies it, a model error no replan sees.
pub(super) fn warn_if_not_planned_for(
    py: Python<'_>,
    model: &Device,
    plan: &PyPlan,
) -> PyResult<()> {
    let (k, planned) = (model.kinematics_matrix(), plan.device.kinematics_matrix());
    let off = (k - planned).norm() / planned.norm();
    if off <= 1e-9 {
        return Ok(());
    }
    let message = format!(
        "device is not the device the plan was planned for: its K = A^-1 B differs from the \
         plan's by {:.3} %, so the controller flies the plan's reference with another model. \
         To fly the plan on another plant, pass the plan's device (plan.device) and the other \
         one as plant= (simulate) or draw it with dispersions (monte_carlo)",
        100.0 * off
    );
    let warning = py.get_type::<FlatfallWarning>();
    PyErr::warn(py, &warning, &std::ffi::CString::new(message)?, 1)
}

/// How near |θ| = 90° (rad) an initial error may put the release: cos θ is then 1e-6, a
/// thousand times the plant's own test of the singular set.
const EULER_CLEARANCE: f64 = 1e-6;

/// `initial_error` (four angles, rad; zero when None), refused when one looks like degrees.
fn initial_error(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<[f64; 4]> {
    let err = match obj {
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
    Ok(err)
}

/// The `Simulation` of a run of `plan` under `setup` flown by `controller`.
fn simulation_result(
    py: Python<'_>,
    controller: &str,
    plan: &Plan,
    setup: &SimSetup,
    (sim, stats, found): &(Simulation, ReplanStats, Option<Found>),
) -> PyResult<SimulationResult> {
    let rec = &sim.record;
    let n = rec.t.len();
    let table = |width: usize, data: Vec<f64>| -> PyResult<Array> {
        frozen(rows_to_py(py, Some(n), width, data)?)
    };
    let s = &sim.summary;
    let last = Vector4::from(rec.posture[n - 1]);
    let mut e = last - plan.maneuver.end;
    e[0] -= (e[0] / core::f64::consts::TAU).round() * core::f64::consts::TAU;
    let (lo, hi) = plan.limits.theta3;
    let k_rows = |k: &nalgebra::Matrix3<f64>| [0, 1, 2].map(|i| [k[(i, 0)], k[(i, 1)], k[(i, 2)]]);
    let identification = match found {
        None => None,
        Some(a) => {
            let id = &a.identified;
            Some(Py::new(
                py,
                Identification {
                    identified_k: k_rows(&id.k),
                    true_k: k_rows(&setup.plant_device.kinematics_matrix()),
                    k_error: a.k_error,
                    k_rel_std: id.k_rel_std,
                    rate_rel_std: id.rate_rel_std,
                    trusted_at: a.trusted_at,
                    gyro_bias_estimate: [id.bias[0], id.bias[1], id.bias[2]],
                    gyro_bias_std: id.bias_std,
                    time_constants: a.time_constants,
                    true_time_constants: setup.lag,
                },
            )?)
        }
    };
    let summary = SimulationSummary {
        controller: controller.to_owned(),
        t_end: s.t_end,
        final_error: (e[0], e[1], e[2], e[3]),
        final_flat_error: s.final_flat_error,
        peak_speeds: s.peak_speeds,
        theta3_range: (s.theta3_range[0], s.theta3_range[1]),
        theta3_within_limits: s.theta3_range[0] >= lo && s.theta3_range[1] <= hi,
        time_saturated: s.time_saturated,
        lambda3_events: s.lambda3_events,
        peak_momentum: s.peak_momentum,
        peak_model_momentum: s.peak_model_momentum,
        replans: stats.times.len(),
        replan_times: stats.times.clone(),
        replan_solve_seconds: stats.solve_seconds.clone(),
        replan_failures: stats.failures.clone(),
        replan_rejections: stats.rejected.clone(),
        identification,
        stopped: sim.stopped.map(|st| (st.t, st.error.to_string())),
    };
    Ok(SimulationResult {
        t: frozen(numpy::PyArray1::from_slice(py, &rec.t).into_any())?,
        posture: table(4, rows(&rec.posture))?,
        rotor_speeds: table(3, rows(&rec.rotor_speeds))?,
        commands: table(3, rows(&rec.commands))?,
        flat_error: table(3, rows(&rec.flat_error))?,
        momentum: table(3, rows(&rec.momentum))?,
        model_momentum: table(3, rows(&rec.model_momentum))?,
        summary: Py::new(py, summary)?,
    })
}

/// Simulate a plan in closed loop: the plant integrates eq. (6) by RK4 (`substeps` per
/// sample) under zero-order hold of the controller's rotor-speed commands, sampled every
/// `dt` seconds from 0 and last at the plan's duration, the landing (a shorter last step
/// where `dt` does not divide it).
///
/// `controller="pd"` is the paper's flat-output PD (eq. 17-18, gains `kp`, `kv`) tracking the
/// plan; `"replan"` tracks with PD on theta and phi, the plan's own hinge rate, and replans
/// from the measured state every `replan_period` s (default 25 ms, or every sample where
/// `dt` is longer) while at least
/// max(`replan_min_remaining`, `replan_stop_fraction` * t_f) is left, keeping theta3
/// `replan_theta3_margin` (rad, default 0.5 deg) inside its range. `"adaptive"` replans
/// too (every 25 ms or every sample, while 5 % of t_f, at least 50 ms, is left; a replan that needs more than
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
/// Returns a `Simulation` of numpy arrays `t` (N,), `posture` (N, 4), `rotor_speeds` (N, 3),
/// `commands` (N, 3), `flat_error` (N, 3), `momentum` (N, 3) (H of the plant device),
/// `model_momentum` (N, 3) (H of the controller's device on the plant's motion) and
/// `summary` (a `SimulationSummary`).
///
/// A run that stops early (it diverged, or reached or crossed a singular set) raises
/// `SimulationStoppedError` with the time, the cause and the records up to the stop
/// (`result`); with `partial=True` it returns those records with a `FlatfallWarning`
/// (`summary.stopped` holds the time and the cause). Ctrl-C is checked every 50 ms.
#[pyfunction]
#[pyo3(signature = (device, plan, *, controller="pd", dt=Real::Number(1e-3), initial_error=None, plant=None, kp=Real::Number(400.0), kv=Real::Number(40.0), substeps=IntArg::Small(1), actuator_lag=None, actuator_limit=None, sensor_noise=None, seed=IntArg::Small(0), speed_limits=None, hinge_rate_limit=Real::Number(60.0), replan_period=None, replan_min_remaining=Real::Number(0.1), replan_stop_fraction=Real::Number(0.15), replan_theta3_margin=None, gyro_noise=Real::Number(0.0), gyro_bias=None, speed_resolution=Real::Number(0.0), hinge_resolution=Real::Number(0.0), attitude="direct", release_error=None, partial=false))]
#[pyo3(
    text_signature = "(device, plan, *, controller=\"pd\", dt=1e-3, initial_error=None, plant=None, kp=400.0, kv=40.0, substeps=1, actuator_lag=None, actuator_limit=None, sensor_noise=None, seed=0, speed_limits=None, hinge_rate_limit=60.0, replan_period=None, replan_min_remaining=0.1, replan_stop_fraction=0.15, replan_theta3_margin=None, gyro_noise=0.0, gyro_bias=None, speed_resolution=0.0, hinge_resolution=0.0, attitude=\"direct\", release_error=None, partial=False)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    device: &PyDevice,
    plan: &PyPlan,
    controller: &str,
    dt: Real,
    initial_error: Option<&Bound<'py, PyAny>>,
    plant: Option<&PyDevice>,
    kp: Real,
    kv: Real,
    substeps: IntArg,
    actuator_lag: Option<&Bound<'py, PyAny>>,
    actuator_limit: Option<&Bound<'py, PyAny>>,
    sensor_noise: Option<&Bound<'py, PyAny>>,
    seed: IntArg,
    speed_limits: Option<&Bound<'py, PyAny>>,
    hinge_rate_limit: Real,
    replan_period: Option<Real>,
    replan_min_remaining: Real,
    replan_stop_fraction: Real,
    replan_theta3_margin: Option<Real>,
    gyro_noise: Real,
    gyro_bias: Option<&Bound<'py, PyAny>>,
    speed_resolution: Real,
    hinge_resolution: Real,
    attitude: &str,
    release_error: Option<&Bound<'py, PyAny>>,
    partial: bool,
) -> PyResult<SimulationResult> {
    let args = SimArgs {
        controller,
        dt: real(py, "dt", dt)?,
        initial_error,
        plant,
        kp: real(py, "kp", kp)?,
        kv: real(py, "kv", kv)?,
        substeps,
        actuator_lag,
        actuator_limit,
        sensor_noise,
        seed,
        speed_limits,
        hinge_rate_limit: real(py, "hinge_rate_limit", hinge_rate_limit)?,
        replan_period: optional_real(py, "replan_period", replan_period)?,
        replan_min_remaining: real(py, "replan_min_remaining", replan_min_remaining)?,
        replan_stop_fraction: real(py, "replan_stop_fraction", replan_stop_fraction)?,
        replan_theta3_margin: optional_real(py, "replan_theta3_margin", replan_theta3_margin)?,
        gyro_noise: real(py, "gyro_noise", gyro_noise)?,
        gyro_bias,
        speed_resolution: real(py, "speed_resolution", speed_resolution)?,
        hinge_resolution: real(py, "hinge_resolution", hinge_resolution)?,
        attitude,
        release_error,
    };
    let setup = SimSetup::parse(py, device.inner, &plan.inner, &args)?;
    warn_if_not_planned_for(py, &device.inner, plan)?;
    let (model, plan_copy) = (device.inner, plan.inner.clone());
    let work = move || {
        setup
            .run(&model, &plan_copy)
            .map(|outcome| (setup, outcome))
    };
    let (setup, outcome) = interrupt::run(py, "simulate", work, |_| Ok(()), None)?
        .map_err(|e| core_error(py, e, None))?;
    let result = simulation_result(py, controller, &plan.inner, &setup, &outcome)?;
    match outcome.0.stopped {
        None => Ok(result),
        Some(stop) => {
            let angles = [
                ("initial_error", &setup.initial_error),
                ("sensor_noise", &setup.noise),
            ];
            stopped(py, result, stop.t, stop.error, &angles, partial)
        }
    }
}

/// A run that stopped at `t` on `error`: `SimulationStoppedError` carrying the run `d`,
/// or (`partial`) `d` itself with a `FlatfallWarning`. Both say when and why, and name the
/// angle arguments (`angles`: name and values, rad) that were large enough to have been
/// meant in degrees.
fn stopped(
    py: Python<'_>,
    d: SimulationResult,
    t: f64,
    error: Error,
    angles: &[(&str, &[f64; 4])],
    partial: bool,
) -> PyResult<SimulationResult> {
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
    exc.setattr("result", Py::new(py, d)?)?;
    Err(err)
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    Ok(())
}
