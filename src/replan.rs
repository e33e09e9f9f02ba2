//! Replanning controller (std): the paper's flat-output PD (eq. 17–18) tracking a plan that
//! is replanned from the measured state at a fixed rate.
//!
//! The paper's PD corrects a ψ error only through λ3 = −ḟ13 (eq. 14), which is tiny where the
//! boundary rates are small: a small initial error then swings θ3 far outside its range
//! (docs/theory.md §5). Replanning instead asks the planner for a new constrained trajectory from
//! where the device is, so θ3 and the speeds stay within the plan's limits.
//!
//! Rule: replan at t = 0, period, 2·period, … while the remaining time is at least
//! `max(min_remaining, stop_fraction · t_f)`; after that track the last plan to the end
//! (a short remaining time needs speeds that grow like 1/T_remaining, and the PD's job there
//! is only to remove what is left). Each replan starts from the measured posture, the
//! controller's integrator rates (θ̇, φ̇), the current plan's θ̇3 and (θ̈, φ̈) at that time,
//! and ends at the maneuver's end data, with θ3 kept `theta3_margin` inside its range. It is
//! [`planner::replan`]: warm-started from the current plan's tail, the smallest change of it
//! that meets the constraints and lands ψ (a few QPs), verified on the dense grid like any
//! plan. A replan that fails keeps the current plan and is counted.

use std::time::Instant;

use nalgebra::{Vector2, Vector3, Vector4};

use crate::controller::{Controller, ControllerConfig, Reference};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::flatness::FlatJet;
use crate::math::parabola_vertex;
use crate::noise::Sensor;
use crate::planner::{self, Maneuver, Plan};
use crate::plant::{Plant, PlantState};
use crate::sim::{simulate_with, SimOptions, Simulation};
use crate::trajectory::Trajectory;
use crate::validate::{non_negative, positive};

/// A trajectory that starts at time `t0` (s): the reference of the closed loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanReference {
    pub trajectory: Trajectory,
    pub t0: f64,
}

impl Reference for PlanReference {
    fn jet(&self, t: f64) -> Result<FlatJet> {
        Ok(self.trajectory.eval(t - self.t0)?.flat)
    }

    fn jet_with_hinge_rate(&self, t: f64) -> Result<(FlatJet, Option<f64>)> {
        self.trajectory.jet_with_hinge_rate(t - self.t0)
    }

    fn posture(&self, t: f64, device: &Device) -> Result<Vector4<f64>> {
        self.trajectory.posture(t - self.t0, device)
    }
}

/// When to replan.
///
/// The defaults come from the Monte Carlo study of README ("Monte Carlo": Table I reversed,
/// σ 0.5° initial errors, 1 % mass and 0.5 mm centre-of-mass mismatch, servo lags, sensor
/// noise): a replan cannot see the model error, so what decides the landing is how much
/// motion is left after the last one. Every 50 ms until 25 % of t_f was left landed 93 of
/// 100 runs within 0.5°; every 25 ms until 15 % is left, 99 (replans take about a
/// millisecond, see [`planner::replan`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplanConfig {
    /// Time between replans (s). Default 0.025.
    pub period: f64,
    /// No replans once less than `max(min_remaining, stop_fraction · t_f)` is left.
    /// Defaults 0.1 s and 0.15.
    pub min_remaining: f64,
    pub stop_fraction: f64,
    /// Replans keep θ3 this far (rad) inside the plan's θ3 range, so that the closed loop
    /// (servo lag, the held hinge rate between replans) has room before the true limits.
    /// Default 0.5°. Where the measured or final θ3 is closer to a limit, that side keeps
    /// the plan's own limit, and no side is tighter than the θ3 the current plan still
    /// reaches from the replan's time on.
    pub theta3_margin: f64,
    /// Replans may use this fraction more than the plan's speed limits (of the start's
    /// speed where the replan starts beyond them); the device's own limits stay. Default
    /// 0.1.
    pub speed_headroom: f64,
    /// SCP iterations a replan may take (at most the plan's own
    /// [`planner::PlanOptions::max_iterations`]). Default 20: a replan stops at its first
    /// feasible iterate, usually within 2–5; on a drop whose replans near rotor 1's limit
    /// took up to 60 ms each, and failed ones 1 s, the cap made the Monte Carlo 4× faster
    /// with the same landings (100 of 100 at caps 1000, 40, 20 and 10).
    pub max_iterations: usize,
}

impl Default for ReplanConfig {
    fn default() -> Self {
        ReplanConfig {
            period: 0.025,
            min_remaining: 0.1,
            stop_fraction: 0.15,
            theta3_margin: 0.5f64.to_radians(),
            speed_headroom: 0.1,
            max_iterations: 20,
        }
    }
}

/// What the replanning layer did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplanStats {
    /// Times of the successful replans (s).
    pub times: Vec<f64>,
    /// Wall-clock seconds of each successful replan.
    pub solve_seconds: Vec<f64>,
    /// Failed replans: time and reason.
    pub failures: Vec<(f64, String)>,
    /// Replans that were planned but not flown (the adaptive loop's growth test,
    /// [`crate::adaptive`]): time and reason.
    pub rejected: Vec<(f64, String)>,
}

/// A closed-loop run with replanning.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanRun {
    pub simulation: Simulation,
    pub replans: ReplanStats,
}

impl ReplanConfig {
    /// This configuration with replans at most once per sample of a controller sampled every
    /// `sample_time` (s): the period raised to it where samples lie further apart (a default
    /// period of 25 ms under a 30 ms sample time). [`ReplanConfig::validate`] refuses a period
    /// shorter than the sample time that a user set.
    pub fn sampled(self, sample_time: f64) -> Self {
        ReplanConfig {
            period: self.period.max(sample_time),
            ..self
        }
    }

    /// `options` (a plan's) with at most `max_iterations` SCP iterations.
    pub(crate) fn options(&self, options: &planner::PlanOptions) -> planner::PlanOptions {
        planner::PlanOptions {
            max_iterations: options.max_iterations.min(self.max_iterations),
            ..*options
        }
    }

    /// Every field in its domain, for a controller sampled every `sample_time` (s).
    pub fn validate(&self, sample_time: f64) -> Result<()> {
        positive("replan period", self.period)?;
        positive("replan min_remaining", self.min_remaining)?;
        if self.period < sample_time {
            return Err(Error::InvalidParameter {
                what: "replan period",
                value: self.period,
                reason:
                    "must be at least the controller's sample time (one replan per sample at most)",
            });
        }
        non_negative("replan theta3_margin", self.theta3_margin)?;
        non_negative("replan speed_headroom", self.speed_headroom)?;
        // A cap on the plan's own count (which `PlanOptions::validate` bounds): any count
        // from one up caps it.
        if self.max_iterations == 0 {
            return Err(Error::InvalidParameter {
                what: "replan max_iterations",
                value: 0.0,
                reason: "must be at least 1 (the SCP iterations a replan may take)",
            });
        }
        if !(self.stop_fraction.is_finite() && (0.0..1.0).contains(&self.stop_fraction)) {
            return Err(Error::InvalidParameter {
                what: "replan stop_fraction",
                value: self.stop_fraction,
                reason: "must be in [0, 1)",
            });
        }
        Ok(())
    }
}

/// The maneuver of a replan at `t` from `measured`: over the time left of `plan`, from the
/// measured posture, the controller's integrator rates `u` (θ̇, φ̇), and the current plan's θ̇3
/// and (θ̈, φ̈) at `t`, to `plan`'s end data. `None` if the current plan cannot be evaluated.
pub(crate) fn replan_maneuver(
    plan: &Plan,
    current: &PlanReference,
    measured: &Vector4<f64>,
    t: f64,
    u: Vector2<f64>,
) -> Option<Maneuver> {
    let here = current.trajectory.eval(t - current.t0).ok()?;
    Some(Maneuver {
        duration: plan.duration() - t,
        start: *measured,
        end: plan.maneuver.end,
        start_rates: Vector3::new(u[0], u[1], here.rates[2]),
        end_rates: plan.maneuver.end_rates,
        start_accels: here.accels,
        end_accels: plan.maneuver.end_accels,
    })
}

/// Evenly spaced times of [`Remaining::of`].
const REMAINING_TIMES: usize = 41;

/// What the current plan still does from a time on: the peak |speed| of each actuator on
/// [`REMAINING_TIMES`] evenly spaced times from there to its end, and the range of θ3 on
/// them and at the vertex of the parabola through each interior extremum and its neighbours
/// (41 samples alone missed a lid's lowest angle by 0.23°).
pub(crate) struct Remaining {
    pub(crate) peaks: [f64; 3],
    pub(crate) theta3: (f64, f64),
}

impl Remaining {
    /// The rest of `reference` from time `t` (of the flight).
    pub(crate) fn of(reference: &PlanReference, t: f64) -> Remaining {
        let trajectory = &reference.trajectory;
        let from = (t - reference.t0).clamp(0.0, trajectory.duration);
        let step = (trajectory.duration - from) / (REMAINING_TIMES - 1) as f64;
        let at = |k: usize| from + step * k as f64;
        let mut peaks = [0.0f64; 3];
        // θ3 per sample; NaN where the path cannot be evaluated.
        let mut theta3 = [f64::NAN; REMAINING_TIMES];
        for (k, slot) in theta3.iter_mut().enumerate() {
            if let Ok(p) = trajectory.eval(at(k)) {
                for (peak, speed) in peaks.iter_mut().zip(p.rotor_speeds.iter()) {
                    *peak = peak.max(speed.abs());
                }
                *slot = p.posture[3];
            }
        }
        // The sample most extreme by `better`, and the path at its parabola's vertex when
        // that is more extreme still (±∞ when no sample is a number).
        let extreme = |better: fn(f64, f64) -> bool, none: f64| {
            let samples = theta3.iter().enumerate().filter(|(_, x)| !x.is_nan());
            let Some((k, &best)) = samples.reduce(|m, x| if better(*x.1, *m.1) { x } else { m })
            else {
                return none;
            };
            (1..REMAINING_TIMES - 1)
                .contains(&k)
                .then(|| {
                    parabola_vertex(
                        [at(k - 1), at(k), at(k + 1)],
                        [theta3[k - 1], best, theta3[k + 1]],
                    )
                })
                .flatten()
                // θ3 alone: the motion, without ψ's quadrature and the flat map of `eval`.
                .and_then(|v| trajectory.motion(v).ok())
                .map_or(best, |q| {
                    if better(q.theta3, best) {
                        q.theta3
                    } else {
                        best
                    }
                })
        };
        Remaining {
            peaks,
            theta3: (
                extreme(|a, b| a < b, f64::INFINITY),
                extreme(|a, b| a > b, f64::NEG_INFINITY),
            ),
        }
    }
}

/// The limits of a replan `m` on `model`: the plan's, with θ3 kept `theta3_margin` inside
/// its range, except on a side where the measured or final θ3 lies within the margin: there
/// the plan's own limit (or that θ3, if it is beyond it). A lid measured 0.08° from its
/// limit and still closing must turn back beyond where it is, which a bound at the measured
/// θ3 refused. Nor is a side tighter than the θ3 the current plan still reaches (`left`,
/// within the plan's limits): a phone's flip cover planned to 89.91° of a 90° limit had only
/// replans kept below 89.5°, which needed 3.3 times its rotor 1 speed; each was refused as a
/// blow-up, and ψ landed 5.7° off from a 1° error on θ that the replans would have taken up.
///
/// The plan's speed limits get `speed_headroom` more, and where the replan's start rates
/// already need an actuator beyond that (H = 0 fixes the speeds, eq. 5), the limit is that
/// speed with the same headroom, so that the replan can bring it back. A plan that uses
/// 88 % of its limit, flown on a plant 5 % off the model with a 3 ms servo lag, needs 2 %
/// more than the limit to land, and every replan that could take up the error was refused
/// (ψ landed 40° and 157° off). The device's own limits ([`planner::Limits::applied`])
/// stay as they are: those are the motor's.
pub(crate) fn replan_limits(
    plan: &Plan,
    model: &Device,
    m: &Maneuver,
    replan: &ReplanConfig,
    left: &Remaining,
) -> planner::Limits {
    let (lo, hi) = plan.limits.theta3;
    let end = plan.maneuver.end[3];
    let (a, b) = (m.start[3].min(end), m.start[3].max(end));
    let margin = replan.theta3_margin.min(0.25 * (hi - lo));
    let lower = if a < lo + margin {
        lo.min(a)
    } else {
        (lo + margin).min(left.theta3.0.max(lo))
    };
    let upper = if b > hi - margin {
        hi.max(b)
    } else {
        (hi - margin).max(left.theta3.1.min(hi))
    };
    // At D = 0 the start fixes no speeds (the replan is refused there anyway).
    let needed = model
        .input_transform(m.start[1], m.start[2])
        .map_or(Vector3::zeros(), |it| {
            model.rotor_speeds_with(&it, m.start[1], m.start[2], &m.start_rates)
        });
    let mut speed = plan.limits.speed;
    for (limit, need) in speed.iter_mut().zip(needed.iter()) {
        if let Some(l) = limit {
            *l = l.max(need.abs()) * (1.0 + replan.speed_headroom);
        }
    }
    planner::Limits {
        theta3: (lower, upper),
        speed,
        ..plan.limits
    }
}

/// Simulate `plan` in closed loop on `plant` with the controller on the `model` device, from
/// `initial`, replanning per `replan`. `substeps` RK4 steps per sample, optional sensor noise.
#[allow(clippy::too_many_arguments)]
pub fn simulate_replanning(
    model: &Device,
    plan: &Plan,
    plant: &Plant,
    initial: PlantState,
    config: ControllerConfig,
    replan: &ReplanConfig,
    substeps: usize,
    sensor: Option<Sensor>,
) -> Result<ReplanRun> {
    replan.validate(config.sample_time)?;
    let tf = plan.duration();
    let stop = replan.min_remaining.max(replan.stop_fraction * tf);
    let reference = PlanReference {
        trajectory: plan.trajectory,
        t0: 0.0,
    };
    let mut controller = Controller::new(*model, reference, config, 0.0)?;
    let mut stats = ReplanStats::default();
    let mut options = plan.options;
    let mut next = 0.0;
    let half_sample = 0.5 * config.sample_time;
    let hook = |t: f64, measured: &Vector4<f64>, ctrl: &mut Controller<PlanReference>| {
        if t + half_sample < next || tf - t < stop {
            return;
        }
        next += replan.period;
        let current = *ctrl.reference();
        let Some(m) = replan_maneuver(plan, &current, measured, t, ctrl.rates()) else {
            stats
                .failures
                .push((t, "the current plan cannot be evaluated".into()));
            return;
        };
        let limits = replan_limits(plan, model, &m, replan, &Remaining::of(&current, t));
        let clock = Instant::now();
        let replanned = planner::replan(
            model,
            &m,
            &limits,
            &replan.options(&options),
            &current.trajectory,
            t - current.t0,
        );
        match replanned {
            Ok(p) => {
                stats.times.push(t);
                stats.solve_seconds.push(clock.elapsed().as_secs_f64());
                ctrl.set_reference(PlanReference {
                    trajectory: p.trajectory,
                    t0: t,
                });
                options = p.options;
            }
            Err(e) => stats.failures.push((t, e.to_string())),
        }
    };
    let options = SimOptions {
        t0: 0.0,
        duration: tf,
        substeps,
        sensor,
    };
    let simulation = simulate_with(&mut controller, plant, initial, &options, hook)?;
    Ok(ReplanRun {
        simulation,
        replans: stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuators::ActuatorLimits;
    use crate::planner::{Limits, PlanOptions};

    /// Table I reversed under speed limits 20 % above its own peaks.
    fn limited_plan() -> (Device, Plan) {
        let dev = Device::paper_laptop();
        let m = Maneuver::paper_reversed();
        let free = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
        let peaks = free.report.peak_speeds;
        let limits = Limits {
            speed: [0, 1, 2].map(|i| Some(1.2 * peaks[i])),
            ..Limits::default()
        };
        (
            dev,
            planner::plan(&dev, &m, &limits, &PlanOptions::default()).unwrap(),
        )
    }

    /// The rest of `plan` from `t` on, and the replan from its own state there.
    fn tail(plan: &Plan, t: f64) -> (Maneuver, Remaining) {
        let here = plan.trajectory.eval(t).unwrap();
        let m = Maneuver {
            duration: plan.duration() - t,
            start: here.posture,
            end: plan.maneuver.end,
            start_rates: here.rates,
            end_rates: plan.maneuver.end_rates,
            start_accels: here.accels,
            end_accels: plan.maneuver.end_accels,
        };
        let reference = PlanReference {
            trajectory: plan.trajectory,
            t0: 0.0,
        };
        (m, Remaining::of(&reference, t))
    }

    /// A replan gets the headroom over the plan's speed limits, and where its start rates
    /// need more, the headroom over that speed (H = 0, checked against the device's own
    /// speeds); the device's actuator limits are not raised.
    #[test]
    fn a_replan_may_exceed_the_plans_speed_limits_by_the_headroom() {
        let (dev, plan) = limited_plan();
        let config = ReplanConfig::default();
        let (mut m, rest) = tail(&plan, 0.3);
        let own = plan.limits.speed.map(Option::unwrap);
        let got = replan_limits(&plan, &dev, &m, &config, &rest)
            .speed
            .map(Option::unwrap);
        for i in 0..3 {
            assert!((got[i] / own[i] - 1.1).abs() < 1e-12, "{got:?} {own:?}");
        }
        // Twice the rates: rotor 1 at more than its limit already.
        m.start_rates *= 2.0;
        let it = dev.input_transform(m.start[1], m.start[2]).unwrap();
        let need = dev.rotor_speeds_with(&it, m.start[1], m.start[2], &m.start_rates);
        assert!(need[0].abs() > own[0], "{need} {own:?}");
        let got = replan_limits(&plan, &dev, &m, &config, &rest)
            .speed
            .map(Option::unwrap);
        assert!(
            (got[0] / (1.1 * need[0].abs()) - 1.0).abs() < 1e-12,
            "{got:?} {need}"
        );
        // The device's own limit, tighter, is what a replan plans with.
        let motor = 0.9 * own[0];
        let geared = dev
            .with_actuators(ActuatorLimits {
                max_speed: [Some(motor), None, None],
                ..ActuatorLimits::NONE
            })
            .unwrap();
        let applied = replan_limits(&plan, &geared, &m, &config, &rest).applied(&geared);
        assert_eq!(applied.speed[0], Some(motor));
    }

    /// A replan's θ3 range is the plan's less the margin on each side, but no tighter than
    /// the θ3 the current plan still reaches, and never wider than the plan's own limits.
    #[test]
    fn a_replans_lid_range_keeps_what_the_current_plan_reaches() {
        let (dev, plan) = limited_plan();
        let config = ReplanConfig::default();
        let t = 0.3;
        let (m, rest) = tail(&plan, t);
        let (lo, hi) = plan.limits.theta3;
        let margin = config.theta3_margin;
        // The ends of this maneuver lie farther than the margin from both limits.
        assert!(m.start[3].min(m.end[3]) > lo + margin && m.start[3].max(m.end[3]) < hi - margin);
        let range = |theta3: (f64, f64)| {
            let given = Remaining {
                peaks: [0.0; 3],
                theta3,
            };
            replan_limits(&plan, &dev, &m, &config, &given).theta3
        };
        let inside = 2.0 * margin;
        assert_eq!(
            range((lo + inside, hi - inside)),
            (lo + margin, hi - margin)
        );
        let near = 0.2 * margin;
        assert_eq!(range((lo + near, hi - near)), (lo + near, hi - near));
        assert_eq!(range((lo - near, hi + near)), (lo, hi));
        // What the plan's path reaches from t on, against a dense sampling.
        let samples = (0..=400).filter_map(|k| {
            let at = t + (plan.duration() - t) * k as f64 / 400.0;
            plan.trajectory.eval(at).ok().map(|p| p.posture[3])
        });
        let (a, b) = samples.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        // Within 0.06° of a 400-point sampling (the 41 samples alone missed the lowest θ3,
        // 0.08°, by 0.23°).
        assert!((rest.theta3.0 - a).abs() < 1e-3, "{:?} {a}", rest.theta3);
        assert!((rest.theta3.1 - b).abs() < 1e-3, "{:?} {b}", rest.theta3);
    }

    /// A replan takes at most the configuration's iterations, and never more than the plan's.
    #[test]
    fn a_replan_takes_at_most_its_iterations() {
        let config = ReplanConfig::default();
        let plan_options = PlanOptions::default();
        assert!(plan_options.max_iterations > config.max_iterations);
        assert_eq!(config.options(&plan_options).max_iterations, 20);
        let few = PlanOptions {
            max_iterations: 7,
            ..plan_options
        };
        assert_eq!(config.options(&few).max_iterations, 7);
        assert_eq!(config.options(&few).samples, few.samples);
    }
}
