//! Unit slips: angles that are almost certainly in degrees where radians are expected.
//!
//! Every angle of the API is in radians. A value far beyond the range of what it stands for
//! is taken for degrees and refused with [`Error::LooksLikeDegrees`], which says how to pass
//! it in radians. The bounds are wide enough that no meaningful value in radians is refused:
//!
//! | input | bound | why |
//! |---|---|---|
//! | θ, φ, θ3 of a posture | [`POSTURE_BOUND`] = 2π | a posture beyond a full turn is the same posture as one within it |
//! | ψ of a posture | [`PSI_BOUND`] = 4π | ψ is taken modulo a turn, and a target a turn beyond a start within a turn is meaningful |
//! | an error of a posture | [`ERROR_BOUND`] = π | an error beyond half a turn is a smaller error the other way |
//! | a θ3 limit | [`HINGE_LIMIT_BOUND`] = π | the lid would pass through the base |
//! | the Euler margin of θ | [`EULER_MARGIN_BOUND`] = π/2 | a distance of θ from ±π/2 is below π/2 |
//!
//! The planner's [`crate::planner::Maneuver::validate`] calls [`check_posture`];
//! [`crate::planner::Limits::validate`] and the simulation bindings call [`check_radians`].

use crate::error::{Error, Result};

/// Largest |angle| (rad) of θ, φ and θ3 in a boundary posture: one full turn.
pub const POSTURE_BOUND: f64 = core::f64::consts::TAU;
/// Largest |ψ| (rad) of a boundary posture: two turns.
pub const PSI_BOUND: f64 = 2.0 * core::f64::consts::TAU;
/// Largest |angle| (rad) of an error of a posture (an initial error, say): half a turn.
pub const ERROR_BOUND: f64 = core::f64::consts::PI;
/// Largest |θ3 limit| (rad): half a turn either way.
pub const HINGE_LIMIT_BOUND: f64 = core::f64::consts::PI;
/// Largest Euler margin (rad): the distance of θ from ±π/2 is below a quarter turn.
pub const EULER_MARGIN_BOUND: f64 = core::f64::consts::FRAC_PI_2;

/// A bound of this module in words: "a quarter turn", "half a turn", "a turn", "two turns".
pub fn turns(bound: f64) -> &'static str {
    let quarters = 4.0 * bound / core::f64::consts::TAU + 0.5;
    match quarters as u32 {
        1 => "a quarter turn",
        2 => "half a turn",
        4 => "a full turn",
        8 => "two turns",
        _ => "the bound",
    }
}

/// [`Error::LooksLikeDegrees`] for the first of `values` beyond ±`bound` rad; `what` names
/// the argument (the error names `what[index]`).
pub fn check_radians(what: &'static str, values: &[f64], bound: f64) -> Result<()> {
    check_radians_from(what, 0, values, bound)
}

/// A posture (ψ, θ, φ, θ3): ψ within ±[`PSI_BOUND`], the others within ±[`POSTURE_BOUND`].
pub fn check_posture(what: &'static str, posture: &[f64]) -> Result<()> {
    let (psi, rest) = posture.split_at(posture.len().min(1));
    check_radians(what, psi, PSI_BOUND)?;
    check_radians_from(what, 1, rest, POSTURE_BOUND)
}

/// [`Error::LooksLikeDegrees`] naming `what` if the single angle `value` lies beyond
/// ±`bound` rad.
pub fn check_radian(what: &'static str, value: f64, bound: f64) -> Result<()> {
    if value.abs() > bound {
        Err(Error::LooksLikeDegrees {
            what,
            index: None,
            value,
            bound,
        })
    } else {
        Ok(())
    }
}

/// [`check_radians`] on `values`, the elements `what[first..]`.
fn check_radians_from(what: &'static str, first: usize, values: &[f64], bound: f64) -> Result<()> {
    match values.iter().position(|v| v.abs() > bound) {
        None => Ok(()),
        Some(k) => Err(Error::LooksLikeDegrees {
            what,
            index: Some(first + k),
            value: values[k],
            bound,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thirty_degrees_passed_as_radians_is_refused_with_the_fix() {
        let e = check_radians("start", &[0.1, 30.0, 0.0, 0.0], POSTURE_BOUND).unwrap_err();
        assert_eq!(
            e,
            Error::LooksLikeDegrees {
                what: "start",
                index: Some(1),
                value: 30.0,
                bound: POSTURE_BOUND
            }
        );
        let text = e.to_string();
        assert!(text.contains("start[1] = 30.0 rad"), "{text}");
        assert!(text.contains("math.radians(30.0) = 0.523599 rad"), "{text}");
    }

    #[test]
    fn psi_may_reach_two_turns_the_other_angles_one() {
        assert!(check_posture("end", &[12.0, 6.2, -6.2, 0.0]).is_ok());
        let e = check_posture("end", &[0.0, 0.0, 0.0, 7.0]).unwrap_err();
        assert!(
            matches!(e, Error::LooksLikeDegrees { index: Some(3), .. }),
            "{e}"
        );
        let e = check_posture("end", &[13.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(
            matches!(e, Error::LooksLikeDegrees { index: Some(0), .. }),
            "{e}"
        );
    }

    #[test]
    fn angles_within_the_bound_pass() {
        assert!(check_radians("start", &[-6.2, 6.2, 0.0], POSTURE_BOUND).is_ok());
        assert!(check_radians("theta3", &[-3.1, 3.1], HINGE_LIMIT_BOUND).is_ok());
        assert!(check_radians("theta3", &[0.0, 3.15], HINGE_LIMIT_BOUND).is_err());
        let e = check_radian("euler_margin", 5.0, EULER_MARGIN_BOUND).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("euler_margin = 5.0 rad lies beyond"),
            "{e}"
        );
    }
}
