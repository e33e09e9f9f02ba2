//! The adaptive closed loop (std): replanning with kinematics identified in flight, actuator
//! lag compensated, real sensors.
//!
//! Replanning with the nominal model cannot land a device whose model is off by a few
//! percent, and a lagging servo does not follow the commands fed forward to it
//! ([`crate::replan`]). This loop adds, every sample:
//!
//! 1. **Measurements only** ([`crate::sensors`]): the attitude (integrated from the gyro, or
//!    measured and filtered with the gyro), the hinge encoder's θ3, the gyro's mean ω0 over
//!    the sample and the encoders' mean and instantaneous actuator speeds.
//! 2. **Identification** ([`crate::estimator`]): (ω0, θ̇r) update the estimate of
//!    K = A⁻¹B (eq. 5–6) and of the gyro bias. Once the estimate is trusted, every replan
//!    and the controller use the model [`Device::with_kinematics`] of it.
//! 3. **Lag compensation** ([`crate::lag`]): the command is led by τ̂ ⊙ ṙ, ṙ the rate of the
//!    plan's actuator speeds at the sample's midpoint, with τ̂ identified from the commanded
//!    and measured speeds.
//! 4. **θ3 feedback**: the hinge is actuated directly, so its command gets
//!    `hinge_gain` · (θ3 of the plan − θ3 predicted at the midpoint): θ3 stays on the plan
//!    between replans and after the last one; the part of the command beyond the plan's
//!    own is clipped so that θ3's offset from the plan cannot carry the lid past its limits
//!    ([`stop_within`]).
//! 5. **Verified-or-keep replans**: a replan is [`planner::replan`] (verified on the dense
//!    grid like any plan) from the measured state; it is flown only if its peak actuator
//!    speeds are at most `max_growth` times the larger of what the current plan still needs
//!    and the first plan's peak (not the motors' limits: a hinge limited to 60 rad/s on a
//!    plan that needs 2 rad/s let a replan 50 ms before landing fly a 60 rad/s loop the
//!    lagging servo could not follow; only before mid-fall may a replan use a share of the
//!    limit, all of it at release), unless it is planned on another model than the
//!    current plan (K changed by more than `model_change`): speeds planned on different
//!    models do not compare. A failed or rejected replan keeps the current plan. A replan
//!    takes at most `ReplanConfig::max_iterations` SCP iterations (20).
//!
//! # The end game
//!
//! A replan over a remaining time T_r needs speeds that grow like 1/T_r for a given error, so
//! near the end the growth test rejects the replans that would blow up, and replans stop
//! once less than `max(min_remaining, stop_fraction · t_f, settle)` is left, where
//! `settle` = `settle_lags` · τ̂_max + 10 T: what the lead and the PD need to settle on the
//! last plan.

use std::time::Instant;

use nalgebra::{Vector3, Vector4};

use crate::clock::SampleClock;
use crate::controller::{Controller, ControllerConfig};
use crate::device::Device;
use crate::error::Result;
use crate::estimator::{EstimatorConfig, Identified, KinematicsEstimator};
use crate::lag::{stop_within, LagCompensator, LagConfig};
use crate::planner::{self, Plan};
use crate::plant::{Plant, PlantState};
use crate::replan::{replan_maneuver, PlanReference, Remaining, ReplanConfig, ReplanStats};
use crate::sensors::{AttitudeSource, PostureFilter, SensorModel, Sensors};
use crate::sim::{summarise, Record, Simulation, Stop, MAX_SAMPLES, MAX_SUBSTEPS};

/// Samples of the plan ahead over which the hinge's stop guard holds θ3's offset from it.
const STOP_LOOKAHEAD: usize = 5;

/// Settings of the adaptive loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveConfig {
    /// Identification of K and the gyro bias.
    pub estimator: EstimatorConfig,
    /// Lead and time-constant identification.
    pub lag: LagConfig,
    /// Gain of the θ3 feedback (1/s). Default 20 (the paper's PD has its double pole at
    /// −20).
    pub hinge_gain: f64,
    /// When to replan. Default: every 25 ms while 5 % of t_f (at least 50 ms) is left.
    pub replan: ReplanConfig,
    /// A replan whose peak speed on an actuator exceeds this multiple of the larger of what
    /// the current plan still needs there and the first plan's peak is not flown. Default
    /// 1.5, relaxed early in the fall by max(1, 2 T_left / t_f) (3 at release); before
    /// mid-fall a share 2 T_left / t_f − 1 of the replan's speed limit, where it has one,
    /// is allowed too.
    pub max_growth: f64,
    /// Relative change of K (Frobenius) beyond which a replan is on another model than the
    /// current plan, and the growth test does not apply to it. Default 0.01.
    pub model_change: f64,
    /// Replans stop once less than this many identified lags (the largest), plus 10
    /// samples, is left. Default 1: with the lead, a replan needs no more to settle. (At 10,
    /// servo lags of 0–80 ms left too few replans on the identified model and 47 % of
    /// realistic Table I drops landed; at 2, 1 and 0 all of them did.)
    pub settle_lags: f64,
    /// Gain per sample of the posture filter ([`PostureFilter`]) on a directly measured
    /// attitude. Default 0.05 (a time constant of 20 samples).
    pub posture_gain: f64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        AdaptiveConfig {
            estimator: EstimatorConfig::default(),
            lag: LagConfig::default(),
            hinge_gain: 20.0,
            replan: ReplanConfig {
                period: 0.025,
                min_remaining: 0.05,
                stop_fraction: 0.05,
                ..ReplanConfig::default()
            },
            max_growth: 1.5,
            model_change: 0.01,
            settle_lags: 1.0,
            posture_gain: 0.05,
        }
    }
}

/// A run of the adaptive loop.
#[derive(Clone, Debug, PartialEq)]
pub struct AdaptiveRun {
    pub simulation: Simulation,
    pub replans: ReplanStats,
    /// The last estimate of K and of the gyro bias.
    pub identified: Identified,
    /// |K̂ − K_plant| / |K_plant| (Frobenius) at the end.
    pub k_error: f64,
    /// Time from which the estimate was trusted (s), if it was.
    pub trusted_at: Option<f64>,
    /// The identified time constants at the end (rotor 1, rotor 2, hinge) (s).
    pub time_constants: [f64; 3],
}

/// The actuators' travel (θ1, θ2, θ3) from `a` to `b`.
fn travel(a: &PlantState, b: &PlantState) -> Vector3<f64> {
    Vector3::new(
        b.rotor_angles[0] - a.rotor_angles[0],
        b.rotor_angles[1] - a.rotor_angles[1],
        b.posture[3] - a.posture[3],
    )
}

/// Simulate `plan` on `plant` from `initial` with the adaptive loop: the controller starts on
/// the `model` device, the sensors per `sensors` (noise seeded by `seed`), `substeps` RK4
/// steps per sample.
#[allow(clippy::too_many_arguments)]
pub fn simulate_adaptive(
    model: &Device,
    plan: &Plan,
    plant: &Plant,
    initial: PlantState,
    config: ControllerConfig,
    adaptive: &AdaptiveConfig,
    sensors: &SensorModel,
    seed: u64,
    substeps: usize,
) -> Result<AdaptiveRun> {
    adaptive.replan.validate(config.sample_time)?;
    crate::validate::non_negative("adaptive hinge_gain", adaptive.hinge_gain)?;
    crate::validate::positive("adaptive max_growth", adaptive.max_growth)?;
    crate::validate::non_negative("adaptive model_change", adaptive.model_change)?;
    crate::validate::non_negative("adaptive settle_lags", adaptive.settle_lags)?;
    let dt = config.sample_time;
    let tf = plan.duration();
    let samples = SampleClock::steps_for(tf, dt);
    if samples > MAX_SAMPLES as f64 || substeps == 0 || substeps > MAX_SUBSTEPS {
        return Err(crate::error::Error::InvalidParameter {
            what: "duration / sample_time or substeps",
            value: samples,
            reason: "a run has at most 1e6 samples and 1..=1000 substeps",
        });
    }
    let clock = SampleClock::new(0.0, tf, dt);
    let n = clock.steps();
    let config = ControllerConfig {
        hinge_feedforward: true,
        ..config
    };
    let mut controller = Controller::new(
        *model,
        PlanReference {
            trajectory: plan.trajectory,
            t0: 0.0,
        },
        config,
        0.0,
    )?;
    let mut estimator = KinematicsEstimator::new(&model.kinematics_matrix(), adaptive.estimator)?;
    let mut lag = LagCompensator::new(adaptive.lag, dt)?;
    // An attitude integrated from the gyro has no absolute reference to blend in.
    let gain = match sensors.attitude {
        AttitudeSource::Direct => adaptive.posture_gain,
        AttitudeSource::Gyro => 1.0,
    };
    let mut filter = PostureFilter::new(gain)?;
    // θ3's range, one encoder step inside (the measured θ3 is that coarse).
    let stops = (
        plan.limits.theta3.0 + sensors.hinge_resolution,
        plan.limits.theta3.1 - sensors.hinge_resolution,
    );
    let mut sensors = Sensors::new(*sensors, seed)?;
    let mut identified = estimator.estimate();
    let mut trusted_at = None;
    let mut current_model = *model;
    let mut stats = ReplanStats::default();
    let mut options = plan.options;
    let mut next_replan = 0.0;
    let mut rec = Record::default();
    let mut state = initial;
    let mut stopped = None;
    let mut peaks = [0.0f64; 2];
    let k_plant = plant.device().kinematics_matrix();
    let mut previous: Option<PlantState> = None;
    for k in 0..=n {
        let t = clock.time(k);
        // The time since the previous sample: T, or the shorter last step.
        let since = k.checked_sub(1).map_or(dt, |j| clock.step(j));
        let sample = (|| -> Result<()> {
            // The mean speeds over the last sample from the actuators' travel, and the mean
            // body rate they give (H = 0 is linear in the speeds: ω0 = −K θ̇r).
            let mean_speeds = match previous {
                Some(p) => travel(&p, &state) / since,
                None => state.speeds,
            };
            previous = Some(state);
            let omega = -(k_plant * mean_speeds);
            let mut measured = sensors.measure(
                &state.posture,
                &omega,
                &state.speeds,
                &mean_speeds,
                &identified.bias,
                since,
            )?;
            estimator.update(&measured.omega, &measured.mean_speeds);
            measured.posture = filter.update(&measured, &identified.bias, since);
            lag.observe(&measured.speeds);
            identified = estimator.estimate();
            if identified.trusted && trusted_at.is_none() {
                trusted_at = Some(t);
            }
            let tau = lag.time_constants();
            let settle =
                adaptive.settle_lags * tau.iter().fold(0.0f64, |m, &x| m.max(x)) + 10.0 * dt;
            let stop = adaptive
                .replan
                .min_remaining
                .max(adaptive.replan.stop_fraction * tf)
                .max(settle);
            if t + 0.5 * dt >= next_replan && tf - t >= stop {
                next_replan += adaptive.replan.period;
                if identified.trusted {
                    match model.with_kinematics(&identified.k) {
                        Ok(m) => {
                            current_model = m;
                            controller.set_device(m);
                        }
                        Err(e) => stats.failures.push((t, format!("identified model: {e}"))),
                    }
                }
                replan_now(
                    &current_model,
                    plan,
                    adaptive,
                    &mut controller,
                    &measured.posture,
                    t,
                    &mut options,
                    &mut stats,
                );
            }
            let cmd = controller.step(t, &measured.posture)?;
            // Lead on the plan's actuator speeds and θ3 feedback, at the sample's midpoint.
            let reference = *controller.reference();
            let at = |s: f64| reference.trajectory.eval(s - reference.t0);
            let (before, mid, after) = (at(t), at(t + 0.5 * dt), at(t + dt));
            let mut sent = cmd.rotor_speeds;
            if let (Ok(before), Ok(mid), Ok(after)) = (before, mid, after) {
                let rate = (after.rotor_speeds - before.rotor_speeds) / dt;
                sent = lag.lead(&sent, &rate);
                let theta3_mid = measured.posture[3] + 0.5 * dt * cmd.rates[2];
                sent[2] += adaptive.hinge_gain * (mid.posture[3] - theta3_mid);
                // The lid's stops: a plan may ride them within its back-off, where a tracking
                // error (θ3 released 1° off decays over 50 ms) would carry θ3 past them. The
                // led servo follows the plan, so what can carry it past is its gap to the
                // plan: θ3's offset carried to the plan's next sample, the speed gap (which
                // it travels τ times over) and the command beyond the plan's own lead.
                // The offset is held against the plan's θ3 over the next few samples, so
                // that it is taken up before the plan reaches its closest approach.
                let (mut low, mut high) = (after.posture[3], after.posture[3]);
                // θ3 alone: the motion, without ψ's quadrature and the flat map of `eval`.
                for j in 2..=STOP_LOOKAHEAD {
                    let s = t + j as f64 * dt - reference.t0;
                    if let Ok(q) = reference.trajectory.motion(s) {
                        (low, high) = (low.min(q.theta3), high.max(q.theta3));
                    }
                }
                let here = measured.posture[3];
                let planned = lag.lead(&mid.rotor_speeds, &rate)[2];
                sent[2] = planned
                    + stop_within(
                        sent[2] - planned,
                        after.posture[3] + here - before.posture[3],
                        measured.speeds[2] - before.rotor_speeds[2],
                        tau[2],
                        dt,
                        // A lid measured outside its range may stay where it is.
                        (
                            stops.0.min(here) + (after.posture[3] - low),
                            stops.1.max(here) - (high - after.posture[3]),
                        ),
                    );
            }
            lag.sent(&sent);
            let speeds = plant.applied_speeds(&state, &sent);
            let h = plant.momentum(&state.posture, &speeds)?;
            let hm = plant.momentum_of(controller.device(), &state.posture, &speeds)?;
            rec.t.push(t);
            rec.posture.push(state.posture.into());
            rec.rotor_speeds.push(speeds.into());
            rec.commands.push(sent.into());
            rec.flat_error.push(cmd.flat_error.into());
            rec.momentum.push(h.h.into());
            rec.model_momentum.push(hm.h.into());
            rec.command_detail.push(cmd);
            peaks[0] = peaks[0].max(h.relative());
            peaks[1] = peaks[1].max(hm.relative());
            if k < n {
                state = plant.advance(&state, &sent, clock.step(k), substeps)?;
            }
            Ok(())
        })();
        if let Err(error) = sample {
            if rec.t.is_empty() {
                return Err(error);
            }
            stopped = Some(Stop { t, error });
            break;
        }
    }
    let summary = summarise(&controller, &rec, peaks);
    let truth = plant.device().kinematics_matrix();
    Ok(AdaptiveRun {
        simulation: Simulation {
            record: rec,
            summary,
            stopped,
        },
        replans: stats,
        k_error: (identified.k - truth).norm() / truth.norm(),
        identified,
        trusted_at,
        time_constants: lag.time_constants(),
    })
}

/// One replan from the measured state on `model`, flown if verified and not worse.
#[allow(clippy::too_many_arguments)]
fn replan_now(
    model: &Device,
    plan: &Plan,
    adaptive: &AdaptiveConfig,
    controller: &mut Controller<PlanReference>,
    measured: &Vector4<f64>,
    t: f64,
    options: &mut planner::PlanOptions,
    stats: &mut ReplanStats,
) {
    let current = *controller.reference();
    let Some(m) = replan_maneuver(plan, &current, measured, t, controller.rates()) else {
        stats
            .failures
            .push((t, "the current plan cannot be evaluated".into()));
        return;
    };
    let rest = Remaining::of(&current, t);
    let limits = crate::replan::replan_limits(plan, model, &m, &adaptive.replan, &rest);
    let clock = Instant::now();
    match planner::replan(
        model,
        &m,
        &limits,
        &adaptive.replan.options(options),
        &current.trajectory,
        t - current.t0,
    ) {
        Ok(p) => {
            let left = rest.peaks;
            let new = p.report.peak_speeds;
            let first = plan.report.peak_speeds;
            // Against a plan of another model the speeds say nothing: a device whose rotor
            // is lighter than the model's needs more speed for the same turn.
            let k_now = model.kinematics_matrix();
            let k_plan = current.trajectory.device.kinematics_matrix();
            let same_model = (k_now - k_plan).norm() <= adaptive.model_change * k_plan.norm();
            // A replan's speeds for a given error grow like 1/T_left, which is a blow-up only
            // near the end: early in the fall the bound is relaxed by 2 T_left / t_f (twice
            // at release, none past mid-fall), and where the actuator has a speed limit, a
            // share 2 T_left / t_f − 1 of it is allowed too (all of it at release, none
            // past mid-fall): a plan that needs 50 rad/s of a 3000 rad/s rotor could not
            // take up a 1.5° release error, whose replans needed 560 rad/s.
            let share = 2.0 * (plan.duration() - t) / plan.duration();
            let early = share.max(1.0);
            let reach = limits.applied(model).speed;
            let worse = (0..3).filter(|_| same_model).find(|&i| {
                let grown = adaptive.max_growth * early * left[i].max(first[i]);
                let allowed = grown.max(reach[i].map_or(0.0, |l| (share - 1.0).max(0.0) * l));
                new[i] > allowed.max(1e-9)
            });
            if let Some(i) = worse {
                stats.rejected.push((
                    t,
                    format!(
                        "actuator {} would need {:.1} rad/s; the current plan needs {:.1} rad/s \
                         from here, the first plan {:.1} rad/s at its peak",
                        i + 1,
                        new[i],
                        left[i],
                        first[i]
                    ),
                ));
                return;
            }
            stats.times.push(t);
            stats.solve_seconds.push(clock.elapsed().as_secs_f64());
            controller.set_reference(PlanReference {
                trajectory: p.trajectory,
                t0: t,
            });
            *options = p.options;
        }
        Err(e) => stats.failures.push((t, e.to_string())),
    }
}
