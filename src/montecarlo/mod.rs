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
//!
//! [`SplitMix64`]: crate::noise::SplitMix64

mod dispersions;
mod draw;
mod error;
mod record;
mod stats;

pub use dispersions::{Dispersions, MAX_INITIAL_ERROR_SIGMA, PRESETS};
pub use draw::{draw, run_seed, Draw, MAX_DEVICE_DRAWS};
pub use error::MonteCarloError;
pub use record::RunRecord;
pub use stats::{Aggregate, Outcome, PERCENTILES};

use crate::watch::Watch;
use core::f64::consts::{PI, TAU};

use nalgebra::Vector4;
use rayon::prelude::*;

use crate::adaptive::{simulate_adaptive, AdaptiveConfig};
use crate::controller::{Controller, ControllerConfig};
use crate::device::Device;
use crate::error::Error;
use crate::noise::Sensor;
use crate::planner::Plan;
use crate::plant::{Plant, PlantState};
use crate::replan::{simulate_replanning, PlanReference, ReplanConfig};
use crate::sensors::SensorModel;
use crate::sim::{simulate, SimOptions, Simulation};
use error::invalid;

/// Default landing tolerance: 0.5° per angle (rad).
pub const DEFAULT_TOLERANCE: f64 = 0.5 * PI / 180.0;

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
    /// Every closed loop.
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::Pd,
        ControllerKind::Replan,
        ControllerKind::Adaptive,
    ];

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
        ControllerKind::ALL.into_iter().find(|c| c.name() == name)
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
    /// the finished runs, and once [`Watch::cancel`] is called no further run starts and
    /// the call returns [`MonteCarloError::Cancelled`] (within one run's time). The records
    /// are reserved up front, so a study too large for the memory is
    /// [`Error::TooLarge`] before any run.
    pub fn run_indices_watched(
        &self,
        indices: &[u64],
        watch: &Watch,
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
                    watch.finished_one();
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
