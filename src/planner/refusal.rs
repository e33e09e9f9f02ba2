//! What a refusal before any optimisation found ([`PlanError::Infeasible`]): a [`Refusal`]
//! holds the numbers of the failed condition (radians and SI units, as computed), and its
//! `Display` renders the message, in degrees, with what would fix it. The pre-check
//! (`feasibility`), the ψ reach bound (`reach`) and [`super::Plan::check_flat_pd`] build them.

use std::fmt;

use super::reach::PsiReach;
use super::Condition;
use crate::error::Figure;

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

/// An end of the maneuver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    Start,
    End,
}

impl End {
    /// "start" or "end".
    pub fn name(self) -> &'static str {
        match self {
            End::Start => "start",
            End::End => "end",
        }
    }
}

impl fmt::Display for End {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Where the singular set D = 0 of eq. (7) lies at one tilt θ (rad): at the two φ of
/// `phis` (rad, ordered), with D of the sign `positive` between them; or, with `phis` None,
/// nowhere, D of the sign `positive` for every φ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingularLevel {
    pub theta: f64,
    pub phis: Option<[f64; 2]>,
    pub positive: bool,
}

impl fmt::Display for SingularLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sign = if self.positive { "D > 0" } else { "D < 0" };
        match self.phis {
            Some([p, r]) => write!(
                f,
                "at theta = {:.1} deg, D = 0 at phi = {:.1} and {:.1} deg, and {sign} for phi in ({:.1}, {:.1}) deg",
                deg(self.theta),
                deg(p),
                deg(r),
                deg(p),
                deg(r)
            ),
            None => write!(
                f,
                "at theta = {:.1} deg, D keeps one sign ({sign}) for every phi",
                deg(self.theta)
            ),
        }
    }
}

/// The figures of a refused maneuver, one variant per way a condition fails.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// θ3 at `end` outside `Limits::theta3` = `range` (rad).
    Theta3Range {
        end: End,
        theta3: f64,
        range: (f64, f64),
    },
    /// θ3 at `end` on an end of `Limits::theta3` = `range` (rad) with the rate θ̇3 `rate`
    /// (rad/s) out of the range: the lid leaves it at once after the start, or arrives from
    /// outside it at the end.
    Theta3Leaving {
        end: End,
        theta3: f64,
        rate: f64,
        range: (f64, f64),
    },
    /// |θ| at `end` above `bound` = 90° less `Limits::euler_margin` (rad).
    Euler { end: End, theta: f64, bound: f64 },
    /// The boundary rates at `end` need actuator `actuator` (0 rotor 1, 1 rotor 2, 2 the
    /// hinge) at `speed` (rad/s; H = 0 fixes the rotor speeds at a posture and its rates),
    /// beyond its |speed| limit `limit` (the tighter of `Limits::speed` and the device's):
    /// no fall length changes an end.
    BoundarySpeed {
        end: End,
        actuator: usize,
        speed: f64,
        limit: f64,
        rates: (f64, f64, f64),
    },
    /// The posture (θ, φ) at `end` on D = 0: `d` is D/|A n| there.
    OnSingularSet {
        end: End,
        theta: f64,
        phi: f64,
        d: f64,
        level: SingularLevel,
    },
    /// The ends on opposite sides of D = 0: D/|A n| at the start and at the end.
    AcrossSingularSet {
        d: (f64, f64),
        start: SingularLevel,
        end: SingularLevel,
    },
    /// ḟ13 = 0 at `end`: at rest there, or its rates (θ̇, φ̇) (rad/s) along a level curve of
    /// D; `toward` is the unit direction of (θ̇, φ̇) that moves D toward its other end value.
    FlatMap {
        end: End,
        rates: (f64, f64),
        toward: (f64, f64),
    },
    /// ḟ13 (1/s) at the ends, `f13_dot`, not of the sign of the change of f13 between its end
    /// values `f13`; D/|A n| at the ends `d`; the ends whose rates are wrong, and the
    /// direction of (θ̇, φ̇) that would fix the first of them.
    SignCondition {
        f13_dot: (f64, f64),
        f13: (f64, f64),
        d: (f64, f64),
        wrong: Vec<End>,
        toward: (f64, f64),
    },
    /// No admissible path makes the turn: the bound's figures and the Euler bound (rad).
    PsiTurn { reach: PsiReach, theta_bound: f64 },
    /// The paper's PD cannot fly a d_sign plan: its smallest |ḟ13| (1/s), and the ends at rest.
    Lambda3 {
        min_abs_f13_dot: f64,
        at_rest: Vec<End>,
    },
}

impl Refusal {
    /// The condition that failed.
    pub fn condition(&self) -> Condition {
        match self {
            Refusal::Theta3Range { .. } | Refusal::Theta3Leaving { .. } => Condition::Theta3Range,
            Refusal::Euler { .. } => Condition::Euler,
            Refusal::BoundarySpeed { .. } => Condition::BoundarySpeed,
            Refusal::OnSingularSet { .. } | Refusal::AcrossSingularSet { .. } => {
                Condition::InputTransform
            }
            Refusal::FlatMap { .. } => Condition::FlatMap,
            Refusal::SignCondition { .. } => Condition::SignCondition,
            Refusal::PsiTurn { .. } => Condition::PsiTurn,
            Refusal::Lambda3 { .. } => Condition::Lambda3,
        }
    }
}

/// Why ḟ13 matters, for the flat-map and sign-condition messages.
const WHY_F13_DOT: &str =
    "the flat inverse of eq. (15) and the paper's PD (lambda3 = -f13_dot in eq. 14) \
     divide by f13_dot (the rate of f13, the hinge's gain on psi in eq. 7; \
     f13_dot = (c / D^2) D_dot, so it vanishes where D stands still)";
/// What needs no ḟ13.
const NO_F13_DOT: &str =
    "plans in theta, phi, theta3 (family 'angles', regularity 'auto' or 'd_sign') \
     need no f13_dot and may start and end at rest: fly them with the replanning \
     controller";

fn direction(t: (f64, f64)) -> String {
    format!("(theta_dot, phi_dot) along ({:+.3}, {:+.3})", t.0, t.1)
}

fn ends(list: &[End]) -> String {
    list.iter()
        .map(|e| e.name())
        .collect::<Vec<_>>()
        .join(" and ")
}

/// Degrees of an angle (rad) with four decimals, or four significant digits below 1e-3 deg
/// (an excess of 1e-7 rad is not "0.0000 deg").
fn small_deg(x: f64) -> String {
    let d = x.to_degrees();
    if d == 0.0 || d.abs() >= 1e-3 {
        format!("{d:.4}")
    } else {
        format!("{d:.3e}")
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Theta3Range {
                end,
                theta3,
                range: (lo, hi),
            } => {
                let (dir, by) = if theta3 < lo {
                    ("raise it", lo - theta3)
                } else {
                    ("lower it", theta3 - hi)
                };
                write!(
                    f,
                    "theta3 (the lid's hinge angle) at the {end} is {} deg, outside the allowed range \
                     [{:.4}, {:.4}] deg (Limits.theta3): {dir} by at least {} deg or widen the range",
                    small_deg(*theta3),
                    deg(*lo),
                    deg(*hi),
                    small_deg(by)
                )
            }
            Refusal::Theta3Leaving {
                end,
                theta3,
                rate,
                range: (lo, hi),
            } => {
                let (side, at) = if theta3 <= lo { ("lower", lo) } else { ("upper", hi) };
                let (what, fix) = match end {
                    End::Start => ("leaves the range at once", "into the range"),
                    End::End => ("arrives from outside the range", "that arrives from inside"),
                };
                // The rate of the other sign fixes it.
                let sign = if *rate < 0.0 { ">=" } else { "<=" };
                write!(
                    f,
                    "theta3 (the lid's hinge angle) at the {end} is at the {side} end of its range \
                     [{:.4}, {:.4}] deg (Limits.theta3), {:.4} deg, with theta3_dot = {:.4} deg/s: \
                     it {what}. Give a {end} rate {fix} (theta3_dot {sign} 0), move the {end} \
                     posture inside the range, or widen it",
                    deg(*lo),
                    deg(*hi),
                    deg(*at),
                    deg(*rate),
                )
            }
            Refusal::BoundarySpeed {
                end,
                actuator,
                speed,
                limit,
                rates: (t, p, t3),
            } => write!(
                f,
                "at the {end} the boundary rates (theta_dot, phi_dot, theta3_dot) = ({}, {}, {}) \
                 deg/s need {} at {} rad/s (with H = 0 the posture and its rates fix the actuator \
                 speeds), {}x its speed limit of {} rad/s: no fall length changes that. Lower the \
                 {end} rates or raise the limit",
                Figure(deg(*t), 4),
                Figure(deg(*p), 4),
                Figure(deg(*t3), 4),
                ["rotor 1", "rotor 2", "the hinge"][*actuator],
                Figure(*speed, 4),
                Figure(speed.abs() / limit, 3),
                Figure(*limit, 4),
            ),
            Refusal::Euler { end, theta, bound } if theta.abs() <= *bound => {
                write!(
                f,
                "theta (the base's pitch) at the {end} is {:.4} deg: there the 1-2-3 Euler angles of \
                 eq. (1) are singular (the gimbal lock, where psi and phi turn about one axis), \
                 and Limits.euler_margin = 0 leaves no room; tilt the {end} posture back toward \
                 theta = 0, and keep Limits.euler_margin (default 5 deg) so that the path stays \
                 clear of it",
                deg(*theta),
                )
            }
            Refusal::Euler { end, theta, bound } => {
                write!(
                    f,
                    "theta (the base's pitch) at the {end} is {:.4} deg: the 1-2-3 Euler angles of \
                     eq. (1) need |theta| <= {:.4} deg (90 deg minus Limits.euler_margin); tilt \
                     the {end} posture back by at least {} deg (toward theta = 0)",
                    deg(*theta),
                    deg(*bound),
                    small_deg(theta.abs() - bound)
                )?;
                if theta.abs() > core::f64::consts::FRAC_PI_2 {
                    // No pitch of these angles lies beyond a quarter turn: likely a slip.
                    write!(
                        f,
                        "; no posture has a pitch beyond 90 deg in these angles: angles are in \
                         radians, and if {theta:?} is in degrees, pass math.radians({theta:?}) = \
                         {:.6} rad",
                        theta.to_radians()
                    )?;
                }
                Ok(())
            }
            Refusal::OnSingularSet {
                end,
                theta,
                phi,
                d,
                level,
            } => write!(
                f,
                "the {end} posture (theta = {:.2} deg, phi = {:.2} deg) lies on the singular set D = 0 of \
                 eq. (7) (D/|A n| = {d:.3e}), where rotors 1 and 2 cannot set theta_dot and phi_dot \
                 independently and their speeds diverge; {level}. Move that posture off it (or the bodies' \
                 centres of mass, which set A)",
                deg(*theta),
                deg(*phi),
            ),
            Refusal::AcrossSingularSet {
                d: (d0, d1),
                start,
                end,
            } => write!(
                f,
                "D(theta, phi)/|A n| is {d0:.4} at the start and {d1:.4} at the end: the ends lie on \
                 opposite sides of the singular set D = 0 of eq. (7), where the rotor speeds diverge, so \
                 every path between them crosses it. At the start, {start}; at the end, {end}. Choose end \
                 postures on one side (the start's side is D {} 0)",
                if *d0 > 0.0 { ">" } else { "<" },
            ),
            Refusal::FlatMap { end, rates, toward } => {
                let how = if rates.0 == 0.0 && rates.1 == 0.0 {
                    format!("the {end} is at rest (theta_dot = phi_dot = 0)")
                } else {
                    format!(
                        "the rates at the {end} ({:.4}, {:.4}) deg/s move along a level curve of D",
                        deg(rates.0),
                        deg(rates.1)
                    )
                };
                write!(
                    f,
                    "f13_dot = 0 at the {end}: {how}, and {WHY_F13_DOT}. Either give the {end} a rate \
                     {} (so that D changes toward its value at the other end), or: {NO_F13_DOT}",
                    direction(*toward)
                )
            }
            Refusal::SignCondition {
                f13_dot: (fd0, fd1),
                f13: (f0, f1),
                d: (d0, d1),
                wrong,
                toward,
            } => write!(
                f,
                "sign condition violated: f13_dot = {fd0:.4e} 1/s at t0 and {fd1:.4e} 1/s at tf, but f13 \
                 must change by {:.4e} (from {f0:.4e} to {f1:.4e}); {WHY_F13_DOT}, so along a path they can fly \
                 f13_dot keeps one sign and D(theta, phi) is monotone between its end values \
                 (D/|A n| = {d0:.4} at the start, {d1:.4} at the end). The rates at the {} move D away \
                 from the other end. Fix: rates {} at the {}, or: {NO_F13_DOT}",
                f1 - f0,
                ends(wrong),
                direction(*toward),
                ends(wrong),
            ),
            Refusal::PsiTurn { reach: r, theta_bound } => write!(
                f,
                "no path the paper's PD can fly turns psi by {:.3} deg (modulo 360 deg): with D(theta, phi) monotone \
                 between its end values (f13_dot of one sign, what the flat inverse of eq. 15 and the PD need; \
                 docs/theory.md, \"Singular sets\"), |theta| <= {:.1} deg (the euler margin) and theta3 within its \
                 range, every path turns psi by between {:.3} and {:.3} deg (theta3's share {:.4} to {:.4} deg), \
                 which misses the nearest turn that lands at psi_f by {:.3} deg. What would fix it: paths that keep \
                 D of one sign only (regularity 'd_sign' or 'auto', flown by the replanning controller), end \
                 postures whose values of D lie further apart (the range grows with the change of D), a smaller \
                 euler margin, or a different psi_f",
                deg(r.needed),
                deg(*theta_bound),
                deg(r.turn.0),
                deg(r.turn.1),
                deg(r.hinge_share.0),
                deg(r.hinge_share.1),
                deg(r.gap)
            ),
            Refusal::Lambda3 {
                min_abs_f13_dot,
                at_rest,
            } => write!(
                f,
                "the paper's PD cannot fly this plan: it divides by lambda3 = -f13_dot (eq. 14, 17-18), \
                 and this plan keeps only D away from 0 (regularity 'd_sign'{}), so f13_dot reaches \
                 {min_abs_f13_dot:.3e} 1/s on it. Fly it with controller='replan' (its tracker does not use lambda3), \
                 or plan with regularity 'flat_inverse' and boundary rates that move D toward its \
                 other end value",
                if at_rest.is_empty() {
                    String::new()
                } else {
                    format!("; at the {} it is at rest, where lambda3 = 0", ends(at_rest))
                },
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_refusal_names_its_condition_and_its_numbers_in_degrees() {
        let theta3 = Refusal::Theta3Range {
            end: End::End,
            theta3: 95f64.to_radians(),
            range: (0.0, 90f64.to_radians()),
        };
        assert_eq!(theta3.condition(), Condition::Theta3Range);
        let text = theta3.to_string();
        assert!(
            text.contains("at the end is 95.0000 deg")
                && text.contains("[0.0000, 90.0000] deg")
                && text.contains("lower it by at least 5.0000 deg"),
            "{text}"
        );
        // A tiny excess keeps its digits.
        let just_below = Refusal::Theta3Range {
            end: End::Start,
            theta3: -1e-7,
            range: (0.0, 90f64.to_radians()),
        }
        .to_string();
        assert!(
            just_below.contains("at the start is -5.730e-6 deg")
                && just_below.contains("raise it by at least 5.730e-6 deg"),
            "{just_below}"
        );
        let lambda3 = Refusal::Lambda3 {
            min_abs_f13_dot: 0.0,
            at_rest: vec![End::Start, End::End],
        };
        assert_eq!(lambda3.condition(), Condition::Lambda3);
        assert!(lambda3
            .to_string()
            .contains("at the start and end it is at rest, where lambda3 = 0"));
        let level = SingularLevel {
            theta: 20f64.to_radians(),
            phis: None,
            positive: false,
        };
        assert_eq!(
            level.to_string(),
            "at theta = 20.0 deg, D keeps one sign (D < 0) for every phi"
        );
        let across = Refusal::AcrossSingularSet {
            d: (0.25, -0.5),
            start: level,
            end: level,
        };
        assert_eq!(across.condition(), Condition::InputTransform);
        assert!(across
            .to_string()
            .ends_with("Choose end postures on one side (the start's side is D > 0)"));
    }
}
