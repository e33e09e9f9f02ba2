//! Feasibility pre-check (docs/theory.md, "Singular sets"): conditions every admissible
//! trajectory needs, checked on the boundary data alone, before any optimisation. Every
//! refusal names its condition and says, in degrees and directions, what is wrong and what
//! would fix it.

use nalgebra::{Vector3, Vector4};

use crate::device::Device;
use crate::flatness::FlatJet;
use crate::kinematics::InputTransform;
use crate::units;

use super::refusal::{End, Refusal, SingularLevel};
use super::{Family, Limits, Maneuver, PlanError, Regularity, FLAT_MARGIN_MIN};

/// |cos θ| below which a posture is at the gimbal lock |θ| = 90° of the 1-2-3 Euler angles
/// (rounding of θ = ±π/2 leaves 6e-17).
pub(super) const GIMBAL_LOCK: f64 = 1e-12;

/// Figures of the pre-check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Precheck {
    /// D/|A n| at the start and end postures.
    pub d: (f64, f64),
    /// ḟ13 at t0 and tf (1/s).
    pub f13_dot: (f64, f64),
    /// f13(q_f) − f13(q_0).
    pub f13_change: f64,
    /// cos θ at the start and end postures.
    pub cos_theta: (f64, f64),
    /// ψ̇ at t0 and tf from eq. (7) (the '*' entries of Table I).
    pub psi_dot: (f64, f64),
    /// Flat outputs at both ends (eq. 11–14).
    pub flat: (FlatJet, FlatJet),
    /// The regularity the plan keeps: [`Regularity::FlatInverse`] or [`Regularity::DSign`]
    /// ([`Regularity::Auto`] resolved from the boundary data).
    pub regularity: Regularity,
}

pub use crate::trajectory::{MAX_DURATION, MIN_DURATION};
/// Largest |angle| (rad) of a boundary posture or θ3 limit. It keeps the rounding of an angle
/// (1e-13 rad at 1e3 rad) far below the planner's ψ tolerance (1e-9 rad).
pub const MAX_ANGLE: f64 = 1e3;

fn invalid(what: &'static str, message: String) -> PlanError {
    PlanError::InvalidInput { what, message }
}

fn infeasible(refusal: Refusal) -> PlanError {
    PlanError::Infeasible(Box::new(refusal))
}

impl Maneuver {
    /// Check the boundary data: a duration in [[`MIN_DURATION`], [`MAX_DURATION`]] s, finite
    /// postures, rates and accelerations, and postures within ±[`MAX_ANGLE`] rad and, short of
    /// that, within one turn ([`units::POSTURE_BOUND`]: beyond it they look like degrees). The
    /// error names the value.
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(invalid(
                "duration",
                format!(
                    "duration must be positive and finite, got {:?}",
                    self.duration
                ),
            ));
        }
        if !(MIN_DURATION..=MAX_DURATION).contains(&self.duration) {
            return Err(invalid(
                "duration",
                format!(
                    "duration must be in [{MIN_DURATION:?}, {MAX_DURATION:?}] s, got {:?}",
                    self.duration
                ),
            ));
        }
        let named = [
            ("start", self.start.as_slice()),
            ("end", self.end.as_slice()),
            ("start_rates", self.start_rates.as_slice()),
            ("end_rates", self.end_rates.as_slice()),
            ("start_accels", self.start_accels.as_slice()),
            ("end_accels", self.end_accels.as_slice()),
        ];
        for (name, values) in named {
            if let Some(k) = values.iter().position(|v| !v.is_finite()) {
                return Err(invalid(
                    "maneuver",
                    format!(
                        "boundary data must be finite, got {name}[{k}] = {:?}",
                        values[k]
                    ),
                ));
            }
        }
        for (name, values) in &named[..2] {
            if let Some(k) = values.iter().position(|v| v.abs() > MAX_ANGLE) {
                return Err(invalid(
                    "maneuver",
                    format!(
                        "{name}[{k}] = {:?} rad is beyond +-{MAX_ANGLE:?} rad, where angles lose \
                         the planner's precision: reduce it modulo 2 pi",
                        values[k]
                    ),
                ));
            }
        }
        units::check_posture("start", self.start.as_slice())?;
        units::check_posture("end", self.end.as_slice())?;
        Ok(())
    }
}

impl Limits {
    /// Check the limits: a finite θ3 range with lo < hi inside ±[`MAX_ANGLE`] rad, positive
    /// finite speed and acceleration limits, euler_margin in [0, π/2) and flat_margin in [`FLAT_MARGIN_MIN`, 1).
    pub fn validate(&self) -> Result<(), PlanError> {
        let (lo, hi) = self.theta3;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(invalid(
                "limits",
                format!("theta3 range must be finite with lo < hi, got ({lo:?}, {hi:?})"),
            ));
        }
        if lo.abs() > MAX_ANGLE || hi.abs() > MAX_ANGLE {
            return Err(invalid(
                "limits",
                format!("theta3 range must lie within +-{MAX_ANGLE:?} rad, got ({lo:?}, {hi:?})"),
            ));
        }
        units::check_radians("theta3", &[lo, hi], units::HINGE_LIMIT_BOUND)?;
        for (kind, values) in [("speed", &self.speed), ("acceleration", &self.accel)] {
            for (name, s) in crate::actuators::ACTUATOR_NAMES.iter().zip(values.iter()) {
                if let Some(l) = s {
                    if !(l.is_finite() && *l > 0.0) {
                        return Err(invalid(
                            "limits",
                            format!("{name} {kind} limit must be positive and finite, got {l:?}"),
                        ));
                    }
                }
            }
        }
        units::check_radian("euler_margin", self.euler_margin, units::EULER_MARGIN_BOUND)?;
        if !(self.euler_margin.is_finite()
            && (0.0..core::f64::consts::FRAC_PI_2).contains(&self.euler_margin))
        {
            return Err(invalid(
                "limits",
                format!(
                    "euler_margin must be in [0, pi/2), got {:?}",
                    self.euler_margin
                ),
            ));
        }
        if !(self.flat_margin.is_finite() && (FLAT_MARGIN_MIN..1.0).contains(&self.flat_margin)) {
            return Err(invalid(
                "limits",
                format!(
                    "flat_margin must be in [{FLAT_MARGIN_MIN:?}, 1), got {:?}: it is the fraction of the \
                     ends' value of f13_dot (or of D) that a path keeps, away from 0 where the flat \
                     inverse (eq. 15) is singular; a fraction of 1 or more leaves no path between \
                     the ends, and 0 allows the singular set",
                    self.flat_margin
                ),
            ));
        }
        Ok(())
    }
}

fn validate(m: &Maneuver, limits: &Limits) -> Result<(), PlanError> {
    m.validate()?;
    limits.validate()
}

/// The φ (rad, in (−π, π]) where D(θ, φ) = 0 at this θ: D = cθ (a1 cφ − a2 sφ) + a3 sθ
/// vanishes where R cos(φ + β) = −a3 tan θ, R = |(a1, a2)|, β = atan2(a2, a1). `None` when
/// the level θ does not meet the singular set.
pub fn d_zero_phis(dev: &Device, theta: f64) -> Option<[f64; 2]> {
    let a = dev.an();
    let r = a[0].hypot(a[1]);
    let x = -a[2] * theta.tan() / r;
    if !(r > 0.0 && x.abs() <= 1.0) {
        return None;
    }
    let beta = a[1].atan2(a[0]);
    let wrap = crate::trajectory::wrap_pi;
    let (p, q) = (wrap(-beta + x.acos()), wrap(-beta - x.acos()));
    Some([p.min(q), p.max(q)])
}

/// Where the singular set D = 0 lies at the level θ of `q` (see [`SingularLevel`]).
fn singular_level(dev: &Device, q: &nalgebra::Vector4<f64>) -> SingularLevel {
    let theta = q[1];
    let phis = d_zero_phis(dev, theta);
    let at = phis.map_or(0.0, |[p, r]| 0.5 * (p + r));
    SingularLevel {
        theta,
        phis,
        positive: dev.d(theta, at) > 0.0,
    }
}

/// Resolve [`Regularity::Auto`] for these boundary data and this family.
fn resolve(regularity: Regularity, family: Family, flat_ok: bool) -> Regularity {
    match regularity {
        Regularity::Auto if family == Family::FlatOutputs || flat_ok => Regularity::FlatInverse,
        Regularity::Auto => Regularity::DSign,
        other => other,
    }
}

/// The sign condition of the flat inverse (eq. 15) on the boundary data: ḟ13 ≠ 0 at both
/// ends, with the sign of f13(q_f) − f13(q_0). Needed by [`Regularity::FlatInverse`], that
/// is by the flat-output family and by the paper's PD (λ3 = −ḟ13, eq. 14); not by plans in
/// θ, φ, θ3 flown by the replanning controller.
pub fn flat_inverse_condition(dev: &Device, m: &Maneuver) -> Result<(), PlanError> {
    let it0 = dev.input_transform(m.start[1], m.start[2])?;
    let it1 = dev.input_transform(m.end[1], m.end[2])?;
    flat_condition(dev, m, &it0, &it1)
}

fn flat_condition(
    dev: &Device,
    m: &Maneuver,
    it0: &InputTransform,
    it1: &InputTransform,
) -> Result<(), PlanError> {
    let fd0 = it0.f_dot(2, m.start_rates[0], m.start_rates[1]);
    let fd1 = it1.f_dot(2, m.end_rates[0], m.end_rates[1]);
    let df13 = it1.f[2] - it0.f[2];
    let d_change = dev.d(m.end[1], m.end[2]) - dev.d(m.start[1], m.start[2]);
    // The unit direction in (θ̇, φ̇) that moves D toward its value at the other end.
    let toward = |it: &InputTransform| {
        let s = d_change.signum();
        let n = it.d_theta.hypot(it.d_phi);
        (s * it.d_theta / n, s * it.d_phi / n)
    };
    for (end, it, r) in [
        (End::Start, it0, &m.start_rates),
        (End::End, it1, &m.end_rates),
    ] {
        let mg = it.f13_dot_margin(r[0], r[1]);
        if mg.abs() < crate::kinematics::SINGULAR_TOLERANCE {
            return Err(infeasible(Refusal::FlatMap {
                end,
                rates: (r[0], r[1]),
                toward: toward(it),
            }));
        }
    }
    let want = df13.signum();
    if df13 == 0.0 || fd0.signum() != want || fd1.signum() != want {
        let wrong: Vec<End> = [(End::Start, fd0), (End::End, fd1)]
            .iter()
            .filter(|(_, f)| f.signum() != want)
            .map(|(e, _)| *e)
            .collect();
        let fix_it = if wrong.first() == Some(&End::End) {
            it1
        } else {
            it0
        };
        return Err(infeasible(Refusal::SignCondition {
            f13_dot: (fd0, fd1),
            f13: (it0.f[2], it1.f[2]),
            d: (
                dev.d(m.start[1], m.start[2]) / dev.an_norm(),
                dev.d(m.end[1], m.end[2]) / dev.an_norm(),
            ),
            wrong,
            toward: toward(fix_it),
        }));
    }
    Ok(())
}

/// [`check_with`] for [`Regularity::Auto`] and the default family.
pub fn check(dev: &Device, m: &Maneuver, limits: &Limits) -> Result<Precheck, PlanError> {
    check_with(dev, m, limits, Regularity::Auto, Family::Angles)
}

/// Each end of `m` with its posture and rates (θ̇, φ̇, θ̇3).
fn ends(m: &Maneuver) -> [(End, &Vector4<f64>, &Vector3<f64>); 2] {
    [
        (End::Start, &m.start, &m.start_rates),
        (End::End, &m.end, &m.end_rates),
    ]
}

/// The actuator speeds that the boundary rates fix at each end (H = 0: ψ̇ from eq. 7, the
/// rotor speeds from eq. 5) within the speed limits, the device's included
/// ([`Limits::applied`]): no path or fall length changes them.
fn boundary_speeds(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    transforms: [&InputTransform; 2],
) -> Result<(), PlanError> {
    let limits = limits.applied(dev);
    for ((end, q, rates), it) in ends(m).into_iter().zip(transforms) {
        let speeds = dev.rotor_speeds_with(it, q[1], q[2], rates);
        for (actuator, limit) in limits.speed.iter().enumerate() {
            if let Some(limit) = *limit {
                if speeds[actuator].abs() > limit {
                    return Err(infeasible(Refusal::BoundarySpeed {
                        end,
                        actuator,
                        speed: speeds[actuator],
                        limit,
                        rates: (rates[0], rates[1], rates[2]),
                    }));
                }
            }
        }
    }
    Ok(())
}

/// Check a maneuver before planning: valid data, regular end postures (cos θ ≠ 0, D ≠ 0),
/// θ3 inside its range and not leaving it at an end, the actuator speeds the boundary
/// rates fix within their limits, D of one sign at both ends, and — where the plan keeps
/// [`Regularity::FlatInverse`] — the sign condition of the flat inverse
/// ([`flat_inverse_condition`]). Every failure names the condition and the numbers in
/// degrees, and says what would fix it.
pub fn check_with(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    regularity: Regularity,
    family: Family,
) -> Result<Precheck, PlanError> {
    validate(m, limits)?;
    if family == Family::FlatOutputs && regularity == Regularity::DSign {
        return Err(invalid(
            "regularity",
            "the flat-output family divides by f13_dot (eq. 15) and cannot use regularity \
             'd_sign': use family 'angles'"
                .to_string(),
        ));
    }
    let (lo, hi) = limits.theta3;
    for (end, q, rates) in ends(m) {
        if q[3] < lo || q[3] > hi {
            return Err(infeasible(Refusal::Theta3Range {
                end,
                theta3: q[3],
                range: (lo, hi),
            }));
        }
        // On an end of the range, the lid must move into it: after the start, and before
        // the end (looking back in time there).
        let inward = if end == End::Start {
            rates[2]
        } else {
            -rates[2]
        };
        if (q[3] == lo && inward < 0.0) || (q[3] == hi && inward > 0.0) {
            return Err(infeasible(Refusal::Theta3Leaving {
                end,
                theta3: q[3],
                rate: rates[2],
                range: (lo, hi),
            }));
        }
        // With no margin the bound is the gimbal lock itself, where the Euler angles are
        // singular: an end there is refused by it (not by D, which vanishes with cos θ).
        let bound = core::f64::consts::FRAC_PI_2 - limits.euler_margin;
        if q[1].abs() > bound || q[1].cos().abs() < GIMBAL_LOCK {
            return Err(infeasible(Refusal::Euler {
                end,
                theta: q[1],
                bound,
            }));
        }
    }
    let d0 = dev.d(m.start[1], m.start[2]) / dev.an_norm();
    let d1 = dev.d(m.end[1], m.end[2]) / dev.an_norm();
    for (end, d, q) in [(End::Start, d0, &m.start), (End::End, d1, &m.end)] {
        if d.abs() < 1e-6 {
            return Err(infeasible(Refusal::OnSingularSet {
                end,
                theta: q[1],
                phi: q[2],
                d,
                level: singular_level(dev, q),
            }));
        }
    }
    if d0.signum() != d1.signum() {
        return Err(infeasible(Refusal::AcrossSingularSet {
            d: (d0, d1),
            start: singular_level(dev, &m.start),
            end: singular_level(dev, &m.end),
        }));
    }
    let it0 = dev.input_transform(m.start[1], m.start[2])?;
    let it1 = dev.input_transform(m.end[1], m.end[2])?;
    boundary_speeds(dev, m, limits, [&it0, &it1])?;
    let flat = flat_condition(dev, m, &it0, &it1);
    let regularity = resolve(regularity, family, flat.is_ok());
    if regularity == Regularity::FlatInverse {
        flat?;
    }
    let fd0 = it0.f_dot(2, m.start_rates[0], m.start_rates[1]);
    let fd1 = it1.f_dot(2, m.end_rates[0], m.end_rates[1]);
    // Regular under FlatInverse (checked above); under DSign only the forward map's formulas.
    let start = dev.to_flat_unchecked(&m.start, &m.start_rates, &m.start_accels)?;
    let end = dev.to_flat_unchecked(&m.end, &m.end_rates, &m.end_accels)?;
    Ok(Precheck {
        d: (d0, d1),
        f13_dot: (fd0, fd1),
        f13_change: it1.f[2] - it0.f[2],
        cos_theta: (m.start[1].cos(), m.end[1].cos()),
        psi_dot: (it0.psi_dot(&m.start_rates), it1.psi_dot(&m.end_rates)),
        flat: (start, end),
        regularity,
    })
}
