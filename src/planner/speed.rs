//! The speed-limit analyses: the smallest limit-normalised peak a min-max plan reaches (a plan
//! without the limits), the smallest peak of each limited actuator alone, the shortest fall
//! at which the limits hold, and the plan there.

use std::fmt;

use super::actuation::{CONFIRM_TRIES, LENGTHEN};
use super::feasibility::check_with;
use super::scp::{peak_scales, solve, Warm};
use super::strategy::plan_unanalysed;
use super::{Attempt, Limits, Maneuver, Objective, Plan, PlanError, PlanOptions, MAX_DURATION};
use crate::device::Device;
use crate::error::Figure;

/// Why a speed limit cannot be met, in numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct SpeedLimitReport {
    pub duration: f64,
    pub limits: [Option<f64>; 3],
    /// Peak speeds (rad/s) of the plan that minimises the largest limit-normalised peak.
    pub min_peak_speeds: [f64; 3],
    /// That largest normalised peak (peak / limit); > 1 means infeasible.
    pub min_peak_ratio: f64,
    /// Per limited actuator: the smallest peak it alone can reach (rad/s); `None` for an
    /// unlimited one, or where that run did not converge.
    pub min_peak_each: [Option<f64>; 3],
    /// Shortest duration and drop height at which the planner meets the limits with the
    /// maneuver's own boundary rates: the duration at which the min-max peak equals the limit,
    /// lengthened by the planner's 0.1 % back-off from its limits ([`min_duration`] plans there).
    pub min_duration: f64,
    pub min_drop_height: f64,
    /// T · ratio: the exact figure with boundary rates scaled with time.
    pub min_duration_scaled: f64,
    /// Whether the last of the plans at falls near `min_duration` (before the back-off)
    /// with the maneuver's own boundary rates peaked within 1e-3 of the limits. Not when that
    /// fall is longer than a maneuver may last ([`super::MAX_DURATION`]): `min_duration` is
    /// then the min-max plan's time scaling (with the back-off); nor when six such plans did
    /// not settle on it.
    pub confirmed: bool,
    /// Whether [`super::plan`] itself (from its own start, under the limits) plans at
    /// `min_duration`: the min-max path meets the limits there, but the SCP is local, so the
    /// fall is lengthened by 5 % (at most six times) until it does; `min_duration` is the
    /// min-max figure when it never did (or when not `confirmed`, or in the error of a
    /// plan that an analysis made to look for it, which is never reported).
    pub planned: bool,
    pub(crate) min_peak_coefficients: Vec<f64>,
}

/// A min-max peak ratio below this is reported as possibly within reach of another path: the
/// min-max plan is a local optimum of the SCP.
const NEAR_ONE: f64 = 1.05;

impl fmt::Display for SpeedLimitReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names = ["rotor 1", "rotor 2", "hinge"];
        write!(
            f,
            "speed limits cannot be met in {} s: the smallest peak the planner's min-max plan \
             reaches is {}x the limit",
            Figure(self.duration, 4),
            Figure(self.min_peak_ratio, 4)
        )?;
        if self.min_peak_ratio < NEAR_ONE {
            write!(
                f,
                " (a local optimum, not a bound: so close to 1, another path may meet the limits)"
            )?;
        }
        for i in 0..3 {
            if let Some(l) = self.limits[i] {
                write!(
                    f,
                    "; {} limit {} rad/s, min-max plan peak {} rad/s",
                    names[i],
                    Figure(l, 3),
                    Figure(self.min_peak_speeds[i], 3)
                )?;
                if let Some(e) = self.min_peak_each[i] {
                    write!(f, " (alone it can reach {} rad/s)", Figure(e, 3))?;
                }
            }
        }
        if !self.confirmed && self.min_duration > MAX_DURATION {
            return write!(
                f,
                ". The limits would need a fall of about {:.4e} s (the min-max plan's time \
                 scaling), longer than the {MAX_DURATION} s a maneuver may last",
                self.min_duration
            );
        }
        if !self.confirmed {
            return write!(
                f,
                ". The limits may hold for a fall of about {} s (drop height {} m), but \
                 the plans at longer falls with the same boundary rates did not settle on it: \
                 not confirmed",
                Figure(self.min_duration, 4),
                Figure(self.min_drop_height, 3)
            );
        }
        if !self.planned {
            return write!(
                f,
                ". The min-max path meets the limits in a fall of {} s (drop height {} m) with \
                 the same boundary rates, but a plan from the planner's own start did not converge \
                 there nor at falls up to {:.0} % longer: plan a longer fall",
                Figure(self.min_duration, 4),
                Figure(self.min_drop_height, 3),
                100.0 * (LENGTHEN.powi(CONFIRM_TRIES as i32 - 1) - 1.0)
            );
        }
        write!(
            f,
            ". The limits hold for a fall of at least {} s (drop height {} m) with the same boundary rates \
             (the planner plans there)",
            Figure(self.min_duration, 4),
            Figure(self.min_drop_height, 3)
        )
    }
}

/// A solve of the analysis, `stage` at a fall of `duration` (s): a run that stops says so.
fn in_stage<T>(
    result: Result<T, PlanError>,
    stage: &'static str,
    duration: f64,
) -> Result<T, PlanError> {
    result.map_err(|mut e| {
        if let PlanError::NotConverged { attempts, .. } = &mut e {
            attempts.push(Attempt::AnalysisStage { stage, duration });
        }
        e
    })
}

/// The error for an analysis of speed limits (`what`) without any.
fn require_speed_limit(limits: &Limits, what: &str) -> Result<(), PlanError> {
    if limits.speed.iter().all(Option::is_none) {
        return Err(PlanError::InvalidInput {
            what: "limits",
            message: format!(
                "{what} needs at least one speed limit (rotor_speed or hinge_speed in the \
                 limits, or the device's actuator max_speed)"
            ),
        });
    }
    Ok(())
}

/// The limits a speed analysis plans under: the caller's and the device's speed limits
/// ([`Limits::applied`]), without acceleration (torque) limits, which
/// [`super::actuator_analysis`] takes into account.
fn speeds_only(dev: &Device, limits: &Limits) -> Limits {
    Limits {
        accel: [None; 3],
        ..limits.applied(dev)
    }
}

/// Minimum-peak analysis: the smallest achievable limit-normalised peak, the smallest peak of
/// each limited actuator, and the minimum duration at which the speed limits hold (the
/// caller's and the device's; acceleration and torque limits are left out).
pub fn speed_limit_analysis(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<SpeedLimitReport, PlanError> {
    let limits = speeds_only(dev, limits);
    require_speed_limit(&limits, "speed_limit_analysis")?;
    analyse(dev, m, &limits, opts, true)
}

/// [`speed_limit_analysis`] under `limits` that already hold the device's
/// ([`Limits::applied`]) and at least one speed limit; `confirm`: whether to look for the
/// fall at which [`super::plan`] plans ([`SpeedLimitReport::planned`]; not from within the
/// plans that look for it).
pub(super) fn analyse(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    confirm: bool,
) -> Result<SpeedLimitReport, PlanError> {
    let free = Limits {
        speed: [None; 3],
        ..*limits
    };
    let peak_opts = PlanOptions {
        objective: Objective::Peak,
        ..*opts
    };
    // The energy plan is only the min-max run's warm start: whatever objective the caller
    // chose (a peak objective with no scales would have nothing to minimise).
    let energy_opts = PlanOptions {
        objective: Objective::Energy,
        ..*opts
    };
    // The pre-check with the limits: boundary rates that already need more than a speed
    // limit are refused there (no fall length helps); the solves drop the speed limits.
    let pre = check_with(dev, m, limits, opts.regularity, opts.family)?;
    let energy = in_stage(
        solve(dev, m, &free, &energy_opts, &pre, [None; 3], Warm::Cold),
        "energy plan without the speed limits (the min-max plan's warm start)",
        m.duration,
    )?;
    let ratio_of = |p: &Plan| {
        (0..3)
            .filter_map(|i| limits.speed[i].map(|l| p.report.peak_speeds[i] / l))
            .fold(0.0f64, f64::max)
    };
    let scales = peak_scales(limits, None);
    let minmax_from = |w: &[f64]| {
        solve(
            dev,
            m,
            &free,
            &peak_opts,
            &pre,
            scales,
            Warm::Coefficients(w),
        )
    };
    let minmax = in_stage(
        minmax_from(&energy.coefficients),
        "min-max plan (the smallest peak over the limits)",
        m.duration,
    )?;
    let scaled = m.duration * ratio_of(&minmax);
    // Confirm with the maneuver's own boundary rates: iterate T ← T · ratio(T).
    // The planner keeps speeds `settings.backoff` below their limits at the samples, and
    // speeds fall as 1/T: a fall 1/(1 − `settings.backoff`) longer (rounded up a little
    // more) is one it can plan, so
    // that the figure is on the feasible side. At exactly the limit the plan there ran into
    // its own back-off whenever a sample sat on the peak (a hinge limit did).
    let backed_off = |t: f64| t * (1.0 + 1e-4) / (1.0 - opts.settings.backoff);
    let mut t = scaled.max(1e-3);
    let mut warm = minmax.coefficients.clone();
    // Confirmed when the last plan's ratio is within 1e-3 of 1; not beyond the longest
    // maneuver.
    let mut confirmed = false;
    for _ in 0..6 {
        if backed_off(t) > MAX_DURATION {
            break;
        }
        let at = m.with_duration(t);
        let p = in_stage(
            solve(
                dev,
                &at,
                &free,
                &peak_opts,
                &check_with(dev, &at, &free, opts.regularity, opts.family)?,
                scales,
                Warm::Coefficients(&warm),
            ),
            "min-max plan at a longer fall (the search for the shortest one)",
            t,
        )?;
        let r = ratio_of(&p);
        warm = p.coefficients.clone();
        // The SCP's optimum settles to a few 1e-4 (plans alternate about it): within the
        // back-off's 1e-3 the figure is confirmed; a ratio that stays away from 1 is not
        // (one that time scaling does not move, such as a boundary rate's).
        confirmed = (r - 1.0).abs() < 1e-3;
        if (r - 1.0).abs() < 1e-4 {
            break;
        }
        t *= r;
    }
    // The figure a user plans with: `plan` at that fall, from the planner's own start, must
    // find a plan too, which the min-max path there does not make sure of (the SCP is
    // local). Lengthened by 5 % until it does, at most six times.
    let min_max_fall = backed_off(t);
    let planned_fall = if confirmed && confirm {
        core::iter::successors(Some(min_max_fall), |t| Some(t * LENGTHEN))
            .take(CONFIRM_TRIES)
            .take_while(|&t| t <= MAX_DURATION)
            .find(|&t| plan_unanalysed(dev, &m.with_duration(t), limits, opts).is_ok())
    } else {
        None
    };
    let planned = planned_fall.is_some();
    let t_min = planned_fall.unwrap_or(min_max_fall);
    // The min-max SCP is local: from the energy plan it can stop far above the smallest peak
    // (a hinge limited far below what the energy plan asks of it stopped at 79× the limit,
    // where the search's last path, flown in the maneuver's fall, peaks at 1.7×). That path
    // is a second start; the report keeps the lower of the two.
    let again = (warm != minmax.coefficients).then(|| minmax_from(&warm));
    let minmax = match again {
        Some(Ok(again)) if ratio_of(&again) < ratio_of(&minmax) => again,
        _ => minmax,
    };
    let ratio = ratio_of(&minmax);
    let mut each = [None; 3];
    for (i, e) in each.iter_mut().enumerate() {
        if limits.speed[i].is_some() {
            // A figure of the refusal only: where its run stops, the analysis goes on without it.
            *e = solve(
                dev,
                m,
                &free,
                &peak_opts,
                &pre,
                peak_scales(limits, Some(i)),
                Warm::Coefficients(&minmax.coefficients),
            )
            .ok()
            .map(|one| one.report.peak_speeds[i]);
        }
    }
    Ok(SpeedLimitReport {
        duration: m.duration,
        limits: limits.speed,
        min_peak_speeds: minmax.report.peak_speeds,
        min_peak_ratio: ratio,
        min_peak_each: each,
        min_duration: t_min,
        min_drop_height: Maneuver::drop_for_duration(t_min),
        min_duration_scaled: m.duration * ratio,
        confirmed,
        planned,
        min_peak_coefficients: minmax.coefficients,
    })
}

/// The shortest fall meeting the limits (and the analysis behind it).
#[derive(Clone, Debug, PartialEq)]
pub struct DurationReport {
    pub analysis: SpeedLimitReport,
    /// The plan at the minimum duration with the maneuver's own boundary rates, verified
    /// against every speed limit.
    pub plan: Plan,
}

/// Minimum duration (and drop height) at which the speed limits hold, confirmed by planning
/// there with the maneuver's own boundary rates (speed limits only, as
/// [`speed_limit_analysis`]).
pub fn min_duration(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<DurationReport, PlanError> {
    let limits = &speeds_only(dev, limits);
    require_speed_limit(limits, "min_duration")?;
    let analysis = analyse(dev, m, limits, opts, true)?;
    if !analysis.confirmed {
        return Err(PlanError::SpeedLimit(Box::new(analysis)));
    }
    let at = m.with_duration(analysis.min_duration);
    let plan = in_stage(
        solve(
            dev,
            &at,
            limits,
            opts,
            &check_with(dev, &at, limits, opts.regularity, opts.family)?,
            peak_scales(limits, None),
            Warm::Coefficients(&analysis.min_peak_coefficients),
        ),
        "plan under the limits at the shortest fall it found",
        analysis.min_duration,
    )?;
    Ok(DurationReport { analysis, plan })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The refusal's figure is the min-max plan's, a local optimum: near 1 it says that
    /// another path may meet the limits; far above 1 it does not.
    #[test]
    fn a_ratio_near_one_is_not_called_a_bound() {
        let at = |ratio: f64| {
            SpeedLimitReport {
                duration: 0.8,
                limits: [Some(3000.0), None, None],
                min_peak_speeds: [3000.0 * ratio, 10.0, 1.0],
                min_peak_ratio: ratio,
                min_peak_each: [Some(3000.0 * ratio), None, None],
                min_duration: 0.8 * ratio,
                min_drop_height: 1.0,
                min_duration_scaled: 0.8 * ratio,
                confirmed: true,
                planned: true,
                min_peak_coefficients: Vec::new(),
            }
            .to_string()
        };
        let near = at(1.0069);
        assert!(
            near.contains("1.0069x the limit") && near.contains("local optimum"),
            "{near}"
        );
        let far = at(63.6);
        assert!(
            far.contains("63.6000x the limit") && !far.contains("local optimum"),
            "{far}"
        );
    }

    /// An unconfirmed figure says why: beyond the longest maneuver, or not settled on.
    #[test]
    fn an_unconfirmed_fall_is_not_stated_as_one_the_limits_hold_for() {
        let report = |min_duration: f64| {
            SpeedLimitReport {
                duration: 0.8,
                limits: [Some(3000.0), None, None],
                min_peak_speeds: [6000.0, 10.0, 1.0],
                min_peak_ratio: 2.0,
                min_peak_each: [Some(6000.0), None, None],
                min_duration,
                min_drop_height: Maneuver::drop_for_duration(min_duration),
                min_duration_scaled: min_duration,
                confirmed: false,
                planned: false,
                min_peak_coefficients: Vec::new(),
            }
            .to_string()
        };
        let long = report(6.6e4);
        assert!(long.contains("longer than the 10000 s"), "{long}");
        // Settled on by the min-max path, but where the planner from its own start found no
        // plan: said so, not as a fall the limits hold for.
        let min_max_only = SpeedLimitReport {
            duration: 0.8,
            limits: [Some(3000.0), None, None],
            min_peak_speeds: [6000.0, 10.0, 1.0],
            min_peak_ratio: 2.0,
            min_peak_each: [Some(6000.0), None, None],
            min_duration: 1.6,
            min_drop_height: Maneuver::drop_for_duration(1.6),
            min_duration_scaled: 1.6,
            confirmed: true,
            planned: false,
            min_peak_coefficients: Vec::new(),
        }
        .to_string();
        assert!(
            min_max_only.contains("min-max path meets the limits in a fall of 1.6000 s")
                && min_max_only.contains("up to 28 % longer")
                && !min_max_only.contains("The limits hold"),
            "{min_max_only}"
        );
        let unsettled = report(1.6);
        assert!(
            unsettled.contains("may hold for a fall of about 1.6000 s")
                && unsettled.contains("not confirmed")
                && !unsettled.contains("The limits hold"),
            "{unsettled}"
        );
    }
}
