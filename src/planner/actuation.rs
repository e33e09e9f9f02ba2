//! What the actuators must give a maneuver, against what they have: the peak speed and
//! acceleration each actuator needs, and the shortest fall that brings every one within its
//! limits, confirmed by planning there.
//!
//! The system is driftless, so time scaling is exact: the same path flown over k·T needs
//! every speed divided by k and every acceleration by k² (boundary rates scale the same way;
//! at rest ends they stay zero). A path that needs speeds s_i and accelerations a_i against
//! limits S_i and A_i fits a fall of k·T with
//! k = max_i(s_i / S_i, √(a_i / A_i)). The path here is the energy-optimal one without
//! limits, so k·T is an upper bound on the shortest fall, which the confirming plan (with
//! the limits, at k·T) makes a fact. A plan under the limits reshapes its path to meet them,
//! so shorter falls often plan too: a bisection between T (where the plan failed) and k·T
//! narrows the shortest fall to [`BISECTIONS`] halvings of that ratio (in logarithm). Each
//! probe plans under the limits from the path of the shortest fall confirmed so far, with
//! that plan's family, degree and regularity and without the planner's fallbacks. Longer
//! falls are never harder at rest ends (time scaling), so what it reports is the shortest
//! fall the planner finds along that search, with its plan.

use std::fmt;

use super::scp::Warm;
use super::{Limits, Maneuver, Plan, PlanError, PlanOptions};
use crate::actuators::{ActuatorLimits, ACTUATOR_NAMES};
use crate::device::Device;
use crate::error::Figure;

/// How many times the confirming plan may lengthen the fall by [`LENGTHEN`] when it does
/// not plan at the scaled duration.
pub(super) const CONFIRM_TRIES: usize = 6;
/// The factor by which a failed confirming plan lengthens the fall.
pub(super) const LENGTHEN: f64 = 1.05;
/// Halvings (in log duration) of the bracket [T, k·T] once k·T is confirmed.
const BISECTIONS: usize = 7;
/// The planner keeps speeds and accelerations this fraction below their limits at its
/// samples (its back-off), so the scaled duration leaves room for it.
const BACKOFF: f64 = 1e-3;

/// Required against available, per actuator, and the shortest fall that meets the limits.
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorReport {
    /// The maneuver's fall (s).
    pub duration: f64,
    /// The limits planned against (rad/s, rad/s²; the device's and the caller's).
    pub speed_limits: [Option<f64>; 3],
    pub accel_limits: [Option<f64>; 3],
    /// Axial inertias J1, J2, J3 (kg m²): torque = J × acceleration.
    pub axial_inertias: [f64; 3],
    /// Peak speeds (rad/s) and accelerations (rad/s²) of the plan without limits.
    pub required_speed: [f64; 3],
    pub required_accel: [f64; 3],
    /// k = max(s/S, √(a/A)): how much longer a fall the limits need.
    pub factor: f64,
    /// The shortest fall found that meets every limit (s) and its drop height (m).
    pub min_duration: f64,
    pub min_drop_height: f64,
    /// The longest fall tried below it that did not plan (s): the shortest fall lies between
    /// the two (for rest ends, where longer falls are never harder).
    pub failed_below: f64,
    /// The plan there, verified against every limit; `None` if no confirming plan was
    /// found within six lengthenings by 5 % (then `min_duration` is the last tried).
    pub confirmed: Option<Box<Plan>>,
}

impl ActuatorReport {
    /// Whether the limits are already met at the maneuver's own duration.
    pub fn fits(&self) -> bool {
        self.factor <= 1.0
    }
}

impl fmt::Display for ActuatorReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "the actuators cannot fly this maneuver in {} s (drop height {} m): ",
            Figure(self.duration, 4),
            Figure(Maneuver::drop_for_duration(self.duration), 3)
        )?;
        let rpm = |w: f64| w * 60.0 / core::f64::consts::TAU;
        let mut first = true;
        for i in 0..3 {
            let (s, a) = (self.speed_limits[i], self.accel_limits[i]);
            if s.is_none() && a.is_none() {
                continue;
            }
            if !first {
                write!(f, "; ")?;
            }
            first = false;
            let j = self.axial_inertias[i];
            write!(
                f,
                "{} needs {} rad/s ({} rpm) and {:.4e} rad/s^2 ({:.3e} N m)",
                ACTUATOR_NAMES[i],
                Figure(self.required_speed[i], 1),
                Figure(rpm(self.required_speed[i]), 0),
                self.required_accel[i],
                self.required_accel[i] * j
            )?;
            write!(f, ", it has")?;
            match s {
                Some(s) => write!(f, " {} rad/s ({} rpm)", Figure(s, 1), Figure(rpm(s), 0))?,
                None => write!(f, " any speed")?,
            }
            match a {
                Some(a) => write!(f, " and {a:.4e} rad/s^2 ({:.3e} N m)", a * j)?,
                None => write!(f, " and any acceleration")?,
            }
        }
        write!(
            f,
            ". The same path meets the limits in a fall {}x as long; reshaped under the limits, ",
            Figure(self.factor.max(1.0), 3)
        )?;
        match &self.confirmed {
            Some(p) => write!(
                f,
                "the shortest fall found is {} s (drop height {} m; {} s did not plan), confirmed by a \
                 plan there (peaks {}, {}, {} rad/s; {:.3e}, {:.3e}, {:.3e} rad/s^2)",
                Figure(self.min_duration, 4),
                Figure(self.min_drop_height, 3),
                Figure(self.failed_below, 4),
                Figure(p.report.peak_speeds[0], 1),
                Figure(p.report.peak_speeds[1], 1),
                Figure(p.report.peak_speeds[2], 2),
                p.report.peak_accels[0],
                p.report.peak_accels[1],
                p.report.peak_accels[2],
            ),
            None => write!(
                f,
                "no plan was found up to {} s (drop height {} m) either",
                Figure(self.min_duration, 4),
                Figure(self.min_drop_height, 3)
            ),
        }
    }
}

/// `m` planned under `limits` (already applied) from the path of `longer`, a plan of the same
/// boundary data over a longer fall, time-scaled (at rest ends a fall's path in normalised
/// time does not depend on its length), with its family, degree and regularity and no
/// fallbacks: a continuation in the duration. One SCP run, where the full strategy (richer
/// degrees, the Sphere family, D of one sign) took Table I reversed under torque limits
/// 11–17 s per probe of the bisection, 95 s in all.
pub(super) fn continued(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    longer: &Plan,
) -> Result<Plan, PlanError> {
    let opts = PlanOptions {
        retry_degree: false,
        ..longer.options
    };
    let warm = Warm::Coefficients(&longer.coefficients);
    super::strategy::plan_with(dev, m, limits, &opts, warm, true, false)
}

/// What `m` needs of the actuators against `limits` (applied with the device's own, see
/// [`Limits::applied`]), and the shortest fall that meets them, confirmed by planning there
/// with the maneuver's own boundary data. Fails if the maneuver has no plan even without
/// limits.
pub fn actuator_analysis(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<ActuatorReport, PlanError> {
    let limits = limits.applied(dev);
    let bare = dev.with_actuators(ActuatorLimits::NONE)?;
    let free = Limits {
        speed: [None; 3],
        accel: [None; 3],
        ..limits
    };
    let unlimited = super::plan(&bare, m, &free, opts)?;
    let (s, a) = (unlimited.report.peak_speeds, unlimited.report.peak_accels);
    let mut factor: f64 = 0.0;
    for i in 0..3 {
        if let Some(l) = limits.speed[i] {
            factor = factor.max(s[i] / l);
        }
        if let Some(l) = limits.accel[i] {
            factor = factor.max((a[i] / l).sqrt());
        }
    }
    let j = dev.axial_inertias();
    let mut report = ActuatorReport {
        duration: m.duration,
        speed_limits: limits.speed,
        accel_limits: limits.accel,
        axial_inertias: [j[0], j[1], j[2]],
        required_speed: s,
        required_accel: a,
        factor,
        min_duration: m.duration,
        min_drop_height: Maneuver::drop_for_duration(m.duration),
        failed_below: m.duration,
        confirmed: None,
    };
    if report.fits() {
        return Ok(report);
    }
    // Leave the planner its back-off (speeds ∝ 1/k, accelerations ∝ 1/k²).
    let mut t = m.duration * factor * (1.0 + 1e-4) / (1.0 - BACKOFF);
    let under_limits =
        |t: f64| super::strategy::plan_unanalysed(&bare, &m.with_duration(t), &limits, opts);
    for _ in 0..CONFIRM_TRIES {
        t = t.min(super::MAX_DURATION);
        report.min_duration = t;
        if let Ok(p) = under_limits(t) {
            report.confirmed = Some(Box::new(p));
            break;
        }
        report.failed_below = t;
        if t >= super::MAX_DURATION {
            break;
        }
        t *= LENGTHEN;
    }
    if let Some(mut last) = report.confirmed.take() {
        for _ in 0..BISECTIONS {
            let mid = (report.failed_below * report.min_duration).sqrt();
            match continued(&bare, &m.with_duration(mid), &limits, &last) {
                Ok(p) => {
                    report.min_duration = mid;
                    last = Box::new(p);
                }
                Err(_) => report.failed_below = mid,
            }
        }
        report.confirmed = Some(last);
    }
    report.min_drop_height = Maneuver::drop_for_duration(report.min_duration);
    Ok(report)
}
