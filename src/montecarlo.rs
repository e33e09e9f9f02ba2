//! Monte Carlo landing statistics (std): many closed-loop runs of one plan with random
//! dispersions, in parallel over the cores (rayon), deterministic for a seed.
//!
//! Each run `i` draws its dispersions from its own [`SplitMix64`] stream, seeded by
//! [`run_seed`]`(seed, i)`, so a run's result depends on the seed and its index only — not on
//! the number of threads, the batch it was sent in, or the other runs. The draws of a run are
//! kept in its [`RunRecord`] ([`Draw`]), so any run (a worst case, say) can be re-run exactly
//! with [`MonteCarlo::replay`], or through the Python `simulate` with the same arguments.
//!
//! # Dispersions and the order they are drawn in
//!
//! 1. the initial posture error: N(0, σᵢ²) added to the plan's start posture (ψ, θ, φ, θ3);
//! 2. the actuator lags: a time constant per actuator (rotor 1, rotor 2, hinge), uniform in
//!    [lo, hi];
//! 3. the seed of the sensor noise (N(0, σᵢ²) on each measured angle, every sample);
//! 4. the plant's device: per body (base, rotor 1, rotor 2, hinge) a mass factor
//!    1 + σ_m z and a centre-of-mass offset σ_c (z_x, z_y, z_z) (z ~ N(0, 1)). Shapes keep
//!    their geometry, so their inertia scales with the mass; an `Inertia` tensor is scaled by
//!    the mass factor. The controller keeps the nominal device (parameter mismatch). A draw
//!    that makes an invalid device (a mass factor ≤ 0, a singular A, …) is rejected and drawn
//!    again from the same stream, at most [`MAX_DEVICE_DRAWS`] times; the count is recorded.
//!
//! # What a run reports
//!
//! The landing error is the last posture of the run minus the maneuver's end posture, ψ
//! wrapped to (−π, π]. A run succeeds when every |landing error| ≤ the tolerance (default
//! 0.5°), θ3 stayed within the plan's θ3 limits at every sample (widened by
//! `theta3_slack` on both sides, default 0: strict), and the run did not stop.
//!
//! An energy-optimal plan often rides a θ3 limit (the paper's Table I touches 90°), so under
//! the strict rule a closed loop that overshoots the limit by hundredths of a degree fails;
//! `theta3_slack` says how much a study tolerates, and every record keeps its θ3 range.

use core::f64::consts::{PI, TAU};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use nalgebra::Vector4;
use rayon::prelude::*;

use crate::adaptive::{simulate_adaptive, AdaptiveConfig};
use crate::controller::{Controller, ControllerConfig};
use crate::device::{Body, Device, Shape};
use crate::error::Error;
use crate::noise::{Sensor, SplitMix64};
use crate::planner::Plan;
use crate::plant::{Actuator, Plant, PlantState};
use crate::replan::{simulate_replanning, PlanReference, ReplanConfig};
use crate::sensors::{AttitudeSource, SensorModel};
use crate::sim::{simulate, SimOptions, Simulation};

/// Default landing tolerance: 0.5° per angle (rad).
pub const DEFAULT_TOLERANCE: f64 = 0.5 * PI / 180.0;

/// At most this many device draws per run before the dispersions are reported as unusable.
pub const MAX_DEVICE_DRAWS: usize = 1000;

/// Percentile levels of the |landing error| in an [`Aggregate`] (linear interpolation
/// between order statistics, as numpy's default).
pub const PERCENTILES: [f64; 5] = [50.0, 90.0, 95.0, 99.0, 100.0];

/// Which closed loop each run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerKind {
    /// The paper's flat-output PD (eq. 17–18) tracking the plan.
    Pd,
    /// PD on θ, φ with the plan's hinge rate, replanning from the measured state
    /// ([`crate::replan`]).
    Replan,
    /// Replanning with the kinematics identified in flight, lag compensation, θ3 feedback
    /// and the sensors of [`Dispersions`] ([`crate::adaptive`]).
    Adaptive,
}

impl ControllerKind {
    /// `"pd"`, `"replan"` or `"adaptive"`.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pd => "pd",
            ControllerKind::Replan => "replan",
            ControllerKind::Adaptive => "adaptive",
        }
    }

    /// From `"pd"`, `"replan"` or `"adaptive"`.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "pd" => Some(ControllerKind::Pd),
            "replan" => Some(ControllerKind::Replan),
            "adaptive" => Some(ControllerKind::Adaptive),
            _ => None,
        }
    }
}

/// Standard deviations and ranges of the random dispersions. Angles in rad, lengths in m,
/// times in s. The default is no dispersion at all.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dispersions {
    /// σ of the initial posture error on (ψ, θ, φ, θ3) (rad).
    pub initial_error: [f64; 4],
    /// σ of each body's relative mass error (the plant's mass is m (1 + σ z)).
    pub mass_rel: f64,
    /// σ of each body's centre-of-mass offset, per axis (m).
    pub com: f64,
    /// Range (lo, hi) of the actuator time constants (s), uniform, drawn per actuator.
    pub lag: (f64, f64),
    /// σ of the sensor noise on (ψ, θ, φ, θ3) (rad).
    pub sensor_noise: [f64; 4],
    /// The adaptive loop's sensors ([`ControllerKind::Adaptive`]; the other loops see the
    /// posture with `sensor_noise`): σ of the gyro's noise per sample (rad/s), σ of its
    /// bias per axis, drawn per run (rad/s), the encoders' speed resolution (rad/s) and
    /// the hinge encoder's resolution (rad).
    pub gyro_noise: f64,
    pub gyro_bias: f64,
    pub speed_resolution: f64,
    pub hinge_resolution: f64,
    /// Where the adaptive loop's attitude comes from; with [`AttitudeSource::Gyro`] the
    /// release estimate is off by N(0, `release_error`²) per angle (rad), drawn per run.
    pub attitude: AttitudeSource,
    pub release_error: f64,
}

/// Why a Monte Carlo study could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum MonteCarloError {
    /// A bad argument: its name and a message with the numbers.
    InvalidInput { what: &'static str, message: String },
    /// The model rejected the plan, device or controller configuration.
    Model(Error),
    /// Every one of [`MAX_DEVICE_DRAWS`] device draws of a run was invalid.
    Rejected {
        index: u64,
        draws: usize,
        last: Error,
    },
    /// [`RunWatch::cancel`] was called: the study stopped after `done` runs.
    Cancelled { done: usize },
}

impl MonteCarloError {
    /// Short name of the failed condition.
    pub fn condition(&self) -> &str {
        match self {
            MonteCarloError::InvalidInput { what, .. } => what,
            MonteCarloError::Model(_) => "model",
            MonteCarloError::Rejected { .. } => "rejected_devices",
            MonteCarloError::Cancelled { .. } => "cancelled",
        }
    }
}

impl From<Error> for MonteCarloError {
    fn from(e: Error) -> Self {
        MonteCarloError::Model(e)
    }
}

impl core::fmt::Display for MonteCarloError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MonteCarloError::InvalidInput { message, .. } => write!(f, "{message}"),
            MonteCarloError::Model(e) => write!(f, "{e}"),
            MonteCarloError::Rejected { index, draws, last } => write!(
                f,
                "run {index}: all {draws} draws of the plant device were invalid (last: {last}); \
                 the mass or centre-of-mass dispersions are too large for this device"
            ),
            MonteCarloError::Cancelled { done } => {
                write!(f, "the study was cancelled after {done} runs")
            }
        }
    }
}

impl std::error::Error for MonteCarloError {}

fn invalid(what: &'static str, message: String) -> MonteCarloError {
    MonteCarloError::InvalidInput { what, message }
}

fn sigma_ok(what: &'static str, v: f64) -> Result<(), MonteCarloError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            what,
            format!("{what}: a standard deviation must be finite and >= 0, got {v}"),
        ))
    }
}

/// Names of the presets of [`Dispersions::preset`].
pub const PRESETS: [&str; 2] = ["default", "realistic"];

impl Dispersions {
    /// A named set of dispersions (see [`PRESETS`]):
    /// - `"default"`: 0.5° initial error per angle, 1 % mass, 0.5 mm centre of mass, lag
    ///   uniform 0–0.1 ms, 0.005° sensor noise;
    /// - `"realistic"`: 1° initial error, 5 % mass, 2 mm centre of mass, lag 0–5 ms, 0.05°
    ///   sensor noise; for the adaptive loop a gyro with 3e-3 rad/s (0.17°/s) noise per
    ///   sample and a bias of σ 0.1°/s per axis, speed encoders of 0.1 rad/s and a hinge
    ///   encoder of 0.01° resolution, the attitude measured (with the 0.05° noise).
    pub fn preset(name: &str) -> Option<Dispersions> {
        let deg = PI / 180.0;
        match name {
            "default" => Some(Dispersions {
                initial_error: [0.5 * deg; 4],
                mass_rel: 0.01,
                com: 0.0005,
                lag: (0.0, 1e-4),
                sensor_noise: [0.005 * deg; 4],
                ..Dispersions::default()
            }),
            "realistic" => Some(Dispersions {
                initial_error: [deg; 4],
                mass_rel: 0.05,
                com: 0.002,
                lag: (0.0, 0.005),
                sensor_noise: [0.05 * deg; 4],
                gyro_noise: 3e-3,
                gyro_bias: 0.1 * deg,
                speed_resolution: 0.1,
                hinge_resolution: 0.01 * deg,
                attitude: AttitudeSource::Direct,
                release_error: 0.0,
            }),
            _ => None,
        }
    }

    /// Every σ finite and ≥ 0; the lag range finite with 0 ≤ lo ≤ hi.
    pub fn validate(&self) -> Result<(), MonteCarloError> {
        for &s in &self.initial_error {
            sigma_ok("initial_error", s)?;
        }
        sigma_ok("mass_rel", self.mass_rel)?;
        sigma_ok("com", self.com)?;
        for &s in &self.sensor_noise {
            sigma_ok("sensor_noise", s)?;
        }
        sigma_ok("gyro_noise", self.gyro_noise)?;
        sigma_ok("gyro_bias", self.gyro_bias)?;
        sigma_ok("speed_resolution", self.speed_resolution)?;
        sigma_ok("hinge_resolution", self.hinge_resolution)?;
        sigma_ok("release_error", self.release_error)?;
        let (lo, hi) = self.lag;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0) {
            return Err(invalid(
                "lag",
                format!("lag: the range must be finite with lo >= 0, got ({lo}, {hi})"),
            ));
        }
        if lo > hi {
            return Err(invalid(
                "lag",
                format!("lag: the range needs lo <= hi, got lo = {lo} > hi = {hi}"),
            ));
        }
        Ok(())
    }
}

/// The dispersion values drawn for one run: everything needed to re-run it exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Draw {
    /// Added to the plan's start posture (ψ, θ, φ, θ3) (rad).
    pub initial_error: [f64; 4],
    /// Plant mass / nominal mass per body (base, rotor 1, rotor 2, hinge).
    pub mass_factor: [f64; 4],
    /// Plant centre of mass − nominal, per body (m, in F0).
    pub com_offset: [[f64; 3]; 4],
    /// Actuator time constants (rotor 1, rotor 2, hinge) (s).
    pub lag: [f64; 3],
    /// Seed of the run's sensor noise.
    pub sensor_seed: u64,
    /// Device draws rejected before this one.
    pub rejected: usize,
    /// The gyro's bias (rad/s) and the release estimate's error on (ψ, θ, φ) (rad), drawn
    /// after the device (the adaptive loop's sensors).
    pub gyro_bias: [f64; 3],
    pub release_error: [f64; 3],
}

impl Draw {
    /// The plant's device: the nominal bodies with this draw's masses and centres of mass.
    pub fn plant_device(&self, nominal: &Device) -> Result<Device, Error> {
        let b = nominal.bodies();
        let p = |k: usize| perturb(&b[k], self.mass_factor[k], self.com_offset[k]);
        Device::new(p(0), p(1), p(2), p(3))
    }

    /// The plant's actuators: ideal servos with this draw's lags, no saturation.
    pub fn actuators(&self) -> [Actuator; 3] {
        self.lag.map(|tau| Actuator {
            time_constant: tau,
            limit: None,
        })
    }
}

fn perturb(body: &Body, factor: f64, offset: [f64; 3]) -> Body {
    let shape = match body.shape {
        Shape::Inertia { tensor } => Shape::Inertia {
            tensor: tensor.map(|row| row.map(|x| x * factor)),
        },
        other => other,
    };
    Body {
        mass: body.mass * factor,
        shape,
        com: [0, 1, 2].map(|i| body.com[i] + offset[i]),
    }
}

/// The SplitMix64 finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `index`'s random stream: a hash of (`seed`, `index`), so the streams of
/// different runs start far apart and do not overlap in practice.
pub fn run_seed(seed: u64, index: u64) -> u64 {
    mix(mix(seed ^ 0x6A09_E667_F3BC_C909).wrapping_add(mix(index.wrapping_add(1))))
}

/// Uniform and normal samples on one SplitMix64 stream.
struct Stream(SplitMix64);

impl Stream {
    fn uniform(&mut self) -> f64 {
        self.0.next_open01()
    }

    /// One N(0, 1) sample (Box–Muller, the cosine branch only: one sample per two draws,
    /// so the stream position of every later draw is fixed).
    fn normal(&mut self) -> f64 {
        let r = (-2.0 * self.uniform().ln()).sqrt();
        r * (TAU * self.uniform()).cos()
    }
}

/// Draw the dispersions of run `index` (see the module documentation for the order).
pub fn draw(
    dispersions: &Dispersions,
    nominal: &Device,
    seed: u64,
    index: u64,
) -> Result<Draw, MonteCarloError> {
    let d = dispersions;
    let mut s = Stream(SplitMix64::new(run_seed(seed, index)));
    let initial_error = d.initial_error.map(|sigma| sigma * s.normal());
    let (lo, hi) = d.lag;
    let lag = [(); 3].map(|_| lo + (hi - lo) * s.uniform());
    let sensor_seed = s.0.next_u64();
    let mut last = None;
    for rejected in 0..MAX_DEVICE_DRAWS {
        let mass_factor = [(); 4].map(|_| 1.0 + d.mass_rel * s.normal());
        let com_offset = [(); 4].map(|_| [(); 3].map(|_| d.com * s.normal()));
        let candidate = Draw {
            initial_error,
            mass_factor,
            com_offset,
            lag,
            sensor_seed,
            rejected,
            gyro_bias: [0.0; 3],
            release_error: [0.0; 3],
        };
        match candidate.plant_device(nominal) {
            Ok(_) => {
                let gyro_bias = [(); 3].map(|_| d.gyro_bias * s.normal());
                let release_error = [(); 3].map(|_| d.release_error * s.normal());
                return Ok(Draw {
                    gyro_bias,
                    release_error,
                    ..candidate
                });
            }
            Err(e) => last = Some(e),
        }
    }
    Err(MonteCarloError::Rejected {
        index,
        draws: MAX_DEVICE_DRAWS,
        last: last.expect("MAX_DEVICE_DRAWS > 0"),
    })
}

/// What one run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub index: u64,
    pub draw: Draw,
    /// Last posture − the maneuver's end posture (ψ wrapped to (−π, π]) (rad).
    pub final_error: [f64; 4],
    /// (min, max) of θ3 over the run's samples (rad).
    pub theta3_range: [f64; 2],
    /// θ3 stayed within the plan's θ3 limits widened by the study's `theta3_slack`.
    pub theta3_within: bool,
    /// max |delivered speed| per actuator (rad/s).
    pub peak_speeds: [f64; 3],
    /// Time of the last sample (s).
    pub t_end: f64,
    /// Where and why the run stopped early (the model's error), if it did.
    pub stop: Option<(f64, Error)>,
    /// Successful and failed replans (0 for the PD); replans planned but not flown.
    pub replans: usize,
    pub replan_failures: usize,
    pub replan_rejections: usize,
    /// The adaptive loop's identification: |K̂ − K| / |K| at the end and the identified
    /// time constants (s); `None` for the other loops.
    pub k_error: Option<f64>,
    pub time_constants: Option<[f64; 3]>,
    /// All |final error| ≤ tolerance, θ3 within limits, no stop.
    pub success: bool,
}

impl RunRecord {
    /// The figures [`Aggregate::of`] needs.
    pub fn outcome(&self) -> Outcome {
        Outcome {
            index: self.index,
            final_error: self.final_error,
            theta3_within: self.theta3_within,
            stopped: self.stop.is_some(),
            success: self.success,
            rejected: self.draw.rejected,
        }
    }
}

/// The part of a [`RunRecord`] that the aggregate statistics use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub index: u64,
    pub final_error: [f64; 4],
    pub theta3_within: bool,
    pub stopped: bool,
    pub success: bool,
    pub rejected: usize,
}

/// Statistics over the runs of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Aggregate {
    pub runs: usize,
    pub successes: usize,
    /// successes / runs.
    pub success_rate: f64,
    /// Runs with every |final error| ≤ tolerance (θ3 and stops aside).
    pub within_tolerance: usize,
    /// Runs whose θ3 stayed within the plan's limits.
    pub theta3_within: usize,
    /// Runs that stopped early.
    pub stopped: usize,
    /// Device draws rejected, summed over the runs.
    pub rejected_draws: usize,
    /// Mean and standard deviation (n − 1; 0 for one run) of the signed landing error
    /// per angle (rad).
    pub mean: [f64; 4],
    pub std: [f64; 4],
    /// Percentiles of |landing error| per angle (rad), one row per level of [`PERCENTILES`].
    pub abs_percentiles: [[f64; 4]; 5],
    /// Indices of the worst runs, worst first: failures before successes, then by the
    /// largest |landing error| over the angles (NaN counts as the largest), then by index.
    pub worst: Vec<u64>,
}

/// max |landing error| over the angles, NaN counted as +∞.
fn severity(o: &Outcome) -> f64 {
    o.final_error.iter().fold(0.0f64, |m, e| {
        if e.is_nan() {
            f64::INFINITY
        } else {
            m.max(e.abs())
        }
    })
}

/// Linear interpolation between the order statistics of sorted `v` (numpy's default).
fn percentile(sorted: &[f64], level: f64) -> f64 {
    let n = sorted.len();
    let rank = level / 100.0 * (n - 1) as f64;
    let lo = rank.floor() as usize;
    let hi = rank.ceil() as usize;
    let w = rank - lo as f64;
    sorted[lo] + (sorted[hi] - sorted[lo]) * w
}

impl Aggregate {
    /// Statistics of `outcomes` (at least one) for a landing `tolerance` (rad), keeping the
    /// `keep_worst` worst indices.
    pub fn of(
        outcomes: &[Outcome],
        tolerance: f64,
        keep_worst: usize,
    ) -> Result<Aggregate, MonteCarloError> {
        let n = outcomes.len();
        if n == 0 {
            return Err(invalid("runs", "statistics need at least one run".into()));
        }
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(invalid(
                "tolerance",
                format!("tolerance must be positive and finite, got {tolerance}"),
            ));
        }
        let count = |f: &dyn Fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
        let successes = count(&|o| o.success);
        let mut mean = [0.0; 4];
        let mut std = [0.0; 4];
        let mut abs_percentiles = [[0.0; 4]; 5];
        for k in 0..4 {
            let e: Vec<f64> = outcomes.iter().map(|o| o.final_error[k]).collect();
            let m = e.iter().sum::<f64>() / n as f64;
            mean[k] = m;
            std[k] = if n > 1 {
                (e.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64).sqrt()
            } else {
                0.0
            };
            let mut a: Vec<f64> = e.iter().map(|x| x.abs()).collect();
            a.sort_by(f64::total_cmp);
            for (row, &level) in abs_percentiles.iter_mut().zip(PERCENTILES.iter()) {
                row[k] = percentile(&a, level);
            }
        }
        let mut order: Vec<&Outcome> = outcomes.iter().collect();
        order.sort_by(|a, b| {
            a.success
                .cmp(&b.success)
                .then(severity(b).total_cmp(&severity(a)))
                .then(a.index.cmp(&b.index))
        });
        Ok(Aggregate {
            runs: n,
            successes,
            success_rate: successes as f64 / n as f64,
            within_tolerance: count(&|o| o.final_error.iter().all(|e| e.abs() <= tolerance)),
            theta3_within: count(&|o| o.theta3_within),
            stopped: count(&|o| o.stopped),
            rejected_draws: outcomes.iter().map(|o| o.rejected).sum(),
            mean,
            std,
            abs_percentiles,
            worst: order.iter().take(keep_worst).map(|o| o.index).collect(),
        })
    }
}

/// A Monte Carlo study of one plan: the closed loop, the dispersions and the seed.
#[derive(Clone, Debug, PartialEq)]
pub struct MonteCarlo {
    /// The nominal device: the plan's and the controller's model.
    pub device: Device,
    pub plan: Plan,
    pub controller: ControllerKind,
    pub dispersions: Dispersions,
    pub seed: u64,
    /// Landing tolerance per angle (rad). Default [`DEFAULT_TOLERANCE`].
    pub tolerance: f64,
    /// How far (rad) θ3 may pass the plan's θ3 limits in a successful run. Default 0.
    pub theta3_slack: f64,
    /// Gains and sample time; `hinge_feedforward` is set by `controller`.
    pub config: ControllerConfig,
    /// Replanning rule (used by [`ControllerKind::Replan`]).
    pub replan: ReplanConfig,
    /// The adaptive loop's settings (used by [`ControllerKind::Adaptive`]).
    pub adaptive: AdaptiveConfig,
    /// RK4 steps per controller sample.
    pub substeps: usize,
}

impl MonteCarlo {
    /// A study with no dispersions, seed 0, the default tolerance, gains and replanning rule.
    pub fn new(device: Device, plan: Plan, controller: ControllerKind) -> Self {
        MonteCarlo {
            device,
            plan,
            controller,
            dispersions: Dispersions::default(),
            seed: 0,
            tolerance: DEFAULT_TOLERANCE,
            theta3_slack: 0.0,
            config: ControllerConfig::default(),
            replan: ReplanConfig::default(),
            adaptive: AdaptiveConfig::default(),
            substeps: 1,
        }
    }

    fn controller_config(&self) -> ControllerConfig {
        ControllerConfig {
            hinge_feedforward: self.controller != ControllerKind::Pd,
            ..self.config
        }
    }

    /// Check the arguments once, before any run.
    pub fn validate(&self) -> Result<(), MonteCarloError> {
        self.dispersions.validate()?;
        if self.controller == ControllerKind::Pd {
            if let Err(e) = self.plan.check_flat_pd() {
                return Err(invalid("lambda3", e.to_string()));
            }
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(invalid(
                "tolerance",
                format!(
                    "tolerance must be positive and finite, got {}",
                    self.tolerance
                ),
            ));
        }
        if !(self.theta3_slack.is_finite() && self.theta3_slack >= 0.0) {
            return Err(invalid(
                "theta3_slack",
                format!(
                    "theta3_slack must be finite and >= 0, got {}",
                    self.theta3_slack
                ),
            ));
        }
        if self.substeps == 0 {
            return Err(invalid("substeps", "substeps must be >= 1, got 0".into()));
        }
        let reference = PlanReference {
            trajectory: self.plan.trajectory,
            t0: 0.0,
        };
        Controller::new(self.device, reference, self.controller_config(), 0.0)?;
        Ok(())
    }

    /// The draw of run `index`.
    pub fn draw(&self, index: u64) -> Result<Draw, MonteCarloError> {
        draw(&self.dispersions, &self.device, self.seed, index)
    }

    /// Run `index`: draw its dispersions and simulate.
    pub fn run_one(&self, index: u64) -> Result<RunRecord, MonteCarloError> {
        let d = self.draw(index)?;
        self.replay(index, &d)
    }

    /// Simulate run `index` with the given draw (its own, for an exact re-run).
    pub fn replay(&self, index: u64, draw: &Draw) -> Result<RunRecord, MonteCarloError> {
        let plant = Plant::with_actuators(draw.plant_device(&self.device)?, draw.actuators())?;
        let start = self.plan.maneuver.start + Vector4::from(draw.initial_error);
        let initial = PlantState::at_rest(start);
        let sigma = Vector4::from(self.dispersions.sensor_noise);
        let sensor = if sigma.iter().all(|&s| s == 0.0) {
            None
        } else {
            Some(Sensor::new(sigma, draw.sensor_seed)?)
        };
        let config = self.controller_config();
        let tf = self.plan.duration();
        type Ident = Option<(f64, [f64; 3])>;
        let outcome: Result<(Simulation, [usize; 3], Ident), Error> = match self.controller {
            ControllerKind::Pd => {
                let reference = PlanReference {
                    trajectory: self.plan.trajectory,
                    t0: 0.0,
                };
                let mut ctrl = Controller::new(self.device, reference, config, 0.0)?;
                let options = SimOptions {
                    t0: 0.0,
                    duration: tf,
                    substeps: self.substeps,
                    sensor,
                };
                simulate(&mut ctrl, &plant, initial, &options).map(|s| (s, [0; 3], None))
            }
            ControllerKind::Replan => simulate_replanning(
                &self.device,
                &self.plan,
                &plant,
                initial,
                config,
                &self.replan,
                self.substeps,
                sensor,
            )
            .map(|r| {
                let n = [r.replans.times.len(), r.replans.failures.len(), 0];
                (r.simulation, n, None)
            }),
            ControllerKind::Adaptive => {
                let d = &self.dispersions;
                let sensors = SensorModel {
                    gyro_noise: d.gyro_noise,
                    gyro_bias: draw.gyro_bias,
                    speed_resolution: d.speed_resolution,
                    hinge_resolution: d.hinge_resolution,
                    attitude: d.attitude,
                    attitude_noise: [d.sensor_noise[0], d.sensor_noise[1], d.sensor_noise[2]],
                    hinge_noise: d.sensor_noise[3],
                    release_error: draw.release_error,
                };
                simulate_adaptive(
                    &self.device,
                    &self.plan,
                    &plant,
                    initial,
                    config,
                    &self.adaptive,
                    &sensors,
                    draw.sensor_seed,
                    self.substeps,
                )
                .map(|r| {
                    let n = [
                        r.replans.times.len(),
                        r.replans.failures.len(),
                        r.replans.rejected.len(),
                    ];
                    (r.simulation, n, Some((r.k_error, r.time_constants)))
                })
            }
        };
        let end = self.plan.maneuver.end;
        let (lo, hi) = self.plan.limits.theta3;
        let (lo, hi) = (lo - self.theta3_slack, hi + self.theta3_slack);
        let record = match outcome {
            Ok((sim, [replans, replan_failures, replan_rejections], ident)) => {
                let last = Vector4::from(*sim.record.posture.last().expect("a run has samples"));
                let s = &sim.summary;
                RunRecord {
                    index,
                    draw: *draw,
                    final_error: landing_error(&last, &end),
                    theta3_range: s.theta3_range,
                    theta3_within: s.theta3_range[0] >= lo && s.theta3_range[1] <= hi,
                    peak_speeds: s.peak_speeds,
                    t_end: s.t_end,
                    stop: sim.stopped.map(|st| (st.t, st.error)),
                    replans,
                    replan_failures,
                    replan_rejections,
                    k_error: ident.map(|i| i.0),
                    time_constants: ident.map(|i| i.1),
                    success: false,
                }
            }
            // The first sample already failed (a start on a singular set, say): a run that
            // stopped at t = 0 where it started.
            Err(error) => RunRecord {
                index,
                draw: *draw,
                final_error: landing_error(&start, &end),
                theta3_range: [start[3], start[3]],
                theta3_within: start[3] >= lo && start[3] <= hi,
                peak_speeds: [0.0; 3],
                t_end: 0.0,
                stop: Some((0.0, error)),
                replans: 0,
                replan_failures: 0,
                replan_rejections: 0,
                k_error: None,
                time_constants: None,
                success: false,
            },
        };
        let success = record.stop.is_none()
            && record.theta3_within
            && record.final_error.iter().all(|e| e.abs() <= self.tolerance);
        Ok(RunRecord { success, ..record })
    }

    /// The runs with these indices, in parallel on the current rayon pool; the records come
    /// back in the order of `indices`.
    pub fn run_indices(&self, indices: &[u64]) -> Result<Vec<RunRecord>, MonteCarloError> {
        self.validate()?;
        indices.par_iter().map(|&i| self.run_one(i)).collect()
    }

    /// [`MonteCarlo::run_indices`] that another thread can watch and stop: `watch` counts
    /// the finished runs, and once [`RunWatch::cancel`] is called no further run starts and
    /// the call returns [`MonteCarloError::Cancelled`] (within one run's time). The records
    /// are reserved up front, so a study too large for the memory is
    /// [`Error::TooLarge`] before any run.
    pub fn run_indices_watched(
        &self,
        indices: &[u64],
        watch: &RunWatch,
    ) -> Result<Vec<RunRecord>, MonteCarloError> {
        self.validate()?;
        let mut records = Vec::new();
        crate::budget::try_reserve(&mut records, indices.len(), "Monte Carlo records")?;
        // In chunks, so that the parallel part keeps no more than a chunk of results aside;
        // a run that sees the cancel flag fails the chunk at once (collect stops early).
        for chunk in indices.chunks(WATCHED_CHUNK) {
            let part: Result<Vec<RunRecord>, MonteCarloError> = chunk
                .par_iter()
                .map(|&i| {
                    if watch.cancelled() {
                        return Err(MonteCarloError::Cancelled { done: watch.done() });
                    }
                    let r = self.run_one(i);
                    watch.done.fetch_add(1, Ordering::Relaxed);
                    r
                })
                .collect();
            records.extend(part?);
        }
        Ok(records)
    }

    /// Runs 0..n and their statistics (the 5 worst indices kept).
    pub fn run(&self, n: usize) -> Result<MonteCarloResult, MonteCarloError> {
        if n == 0 {
            return Err(invalid(
                "n",
                "the number of runs must be >= 1, got 0".into(),
            ));
        }
        let indices: Vec<u64> = (0..n as u64).collect();
        let records = self.run_indices(&indices)?;
        let outcomes: Vec<Outcome> = records.iter().map(RunRecord::outcome).collect();
        let aggregate = Aggregate::of(&outcomes, self.tolerance, 5)?;
        Ok(MonteCarloResult { records, aggregate })
    }
}

/// Runs [`MonteCarlo::run_indices_watched`] runs in parallel before it moves their records
/// to the result.
const WATCHED_CHUNK: usize = 1024;

/// Progress and cancellation of [`MonteCarlo::run_indices_watched`], shared between the
/// threads that run and one that watches.
#[derive(Debug, Default)]
pub struct RunWatch {
    done: AtomicUsize,
    cancel: AtomicBool,
}

impl RunWatch {
    /// Runs finished so far.
    pub fn done(&self) -> usize {
        self.done.load(Ordering::Relaxed)
    }

    /// Start no further run.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether [`RunWatch::cancel`] was called.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

/// Last posture − end posture, ψ wrapped to (−π, π].
pub fn landing_error(last: &Vector4<f64>, end: &Vector4<f64>) -> [f64; 4] {
    let mut e = last - end;
    e[0] -= (e[0] / TAU).round() * TAU;
    if e[0] <= -PI {
        e[0] += TAU;
    }
    e.into()
}

/// The records of a study and their statistics.
#[derive(Clone, Debug, PartialEq)]
pub struct MonteCarloResult {
    pub records: Vec<RunRecord>,
    pub aggregate: Aggregate,
}

impl MonteCarloResult {
    /// The records of the worst runs, worst first.
    pub fn worst_records(&self) -> Vec<&RunRecord> {
        self.aggregate
            .worst
            .iter()
            .filter_map(|&i| self.records.iter().find(|r| r.index == i))
            .collect()
    }
}
