//! Validation of inputs, in one place: the checks that every configuration, state and
//! command of the core runs before it computes, each a typed [`Error::InvalidParameter`]
//! naming the quantity, the value and the rule. `no_std` and allocation-free, so that the
//! control loop uses the same checks as the planner.

use crate::error::{Error, Result};

/// True if every value is finite, with one multiplication per value and no branch: 0·x is
/// ±0 for a finite x and NaN for ±∞ and NaN, so 0 times all the values is 0 exactly when all
/// are finite.
#[inline]
pub(crate) fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(0.0, |product, v| product * v) == 0.0
}

/// Every value finite: one test of all of them on the common path ([`all_finite`]), the
/// search for the first non-finite one only when there is one.
#[inline]
pub(crate) fn check_all_finite(what: &'static str, values: &[f64]) -> Result<()> {
    if all_finite(values) {
        Ok(())
    } else {
        Err(first_non_finite(what, values))
    }
}

#[cold]
#[inline(never)]
fn first_non_finite(what: &'static str, values: &[f64]) -> Error {
    let value = values.iter().copied().find(|v| !v.is_finite());
    Error::InvalidParameter {
        what,
        value: value.unwrap_or(f64::NAN),
        reason: "must be a finite number",
    }
}

/// Every value of an iterator finite (the first that is not is named).
pub(crate) fn check_finite<'a>(
    what: &'static str,
    values: impl Iterator<Item = &'a f64>,
) -> Result<()> {
    for &v in values {
        finite(what, v)?;
    }
    Ok(())
}

/// `value` finite.
pub(crate) fn finite(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            what,
            value,
            reason: "must be a finite number",
        })
    }
}

/// `value` positive and finite.
pub(crate) fn positive(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            what,
            value,
            reason: "must be positive and finite",
        })
    }
}

/// `value` finite and ≥ 0.
pub(crate) fn non_negative(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            what,
            value,
            reason: "must be finite and >= 0",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_finite_tells_finite_from_infinite_and_nan() {
        let finite = [0.0, -0.0, 1.0, -1e308, f64::MIN_POSITIVE, 5e-324];
        assert!(all_finite(&[]));
        assert!(all_finite(&finite));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..=finite.len() {
                let mut values = finite.to_vec();
                values.insert(i, bad);
                assert!(!all_finite(&values), "{bad} at {i}");
                match check_all_finite("x", &values) {
                    Err(Error::InvalidParameter {
                        what: "x", value, ..
                    }) => {
                        assert!(value.is_nan() == bad.is_nan() && !value.is_finite());
                    }
                    other => panic!("{bad} at {i}: {other:?}"),
                }
                assert!(check_finite("x", values.iter()).is_err());
            }
        }
    }

    #[test]
    fn each_rule_names_the_quantity_and_the_value() {
        assert_eq!(positive("p", 1.0), Ok(()));
        assert_eq!(non_negative("n", 0.0), Ok(()));
        assert_eq!(finite("f", -3.0), Ok(()));
        for (result, what, value, reason) in [
            (positive("p", 0.0), "p", 0.0, "must be positive and finite"),
            (
                positive("p", f64::INFINITY),
                "p",
                f64::INFINITY,
                "must be positive and finite",
            ),
            (
                non_negative("n", -1e-300),
                "n",
                -1e-300,
                "must be finite and >= 0",
            ),
            (
                finite("f", f64::NEG_INFINITY),
                "f",
                f64::NEG_INFINITY,
                "must be a finite number",
            ),
        ] {
            assert_eq!(
                result,
                Err(Error::InvalidParameter {
                    what,
                    value,
                    reason
                })
            );
        }
        assert!(matches!(
            non_negative("n", f64::NAN),
            Err(Error::InvalidParameter { what: "n", value, .. }) if value.is_nan()
        ));
    }
}
