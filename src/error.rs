//! Typed errors. Every variant names the condition and carries the numbers that broke it.

use core::fmt;

/// The singular sets of the model (docs/theory.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingularSet {
    /// cos θ = 0: the 1-2-3 Euler rates of eq. (1) are undefined, eq. (6) fails.
    Euler,
    /// D(θ, φ) = 0: the input transformation of eq. (7) fails (rotors 1, 2 cannot set θ̇, φ̇).
    InputTransform,
    /// ḟ13 = 0: the flat inverse, eq. (15), and the decoupling matrix, eq. (14), fail.
    FlatMap,
}

impl SingularSet {
    /// Short name used across the API (`"euler"`, `"input_transform"`, `"flat_map"`).
    pub fn name(self) -> &'static str {
        match self {
            SingularSet::Euler => "euler",
            SingularSet::InputTransform => "input_transform",
            SingularSet::FlatMap => "flat_map",
        }
    }

    fn quantity(self) -> &'static str {
        match self {
            SingularSet::Euler => "cos(theta)",
            SingularSet::InputTransform => "D(theta, phi)/|A n|",
            SingularSet::FlatMap => "f13_dot/(|grad f13| |(theta_dot, phi_dot)|)",
        }
    }
}

/// A figure in a message: fixed-point with `.1` decimals from 10^-`.1` to 1e6 in magnitude
/// (and 0), in exponent form beyond (an iterate gone astray reaches 1e300, which fixed-point
/// writes out in 300 digits; a limit of 1e-5 rad/s written to 3 decimals is "0.000").
#[cfg(feature = "std")]
pub(crate) struct Figure(pub(crate) f64, pub(crate) usize);

#[cfg(feature = "std")]
impl core::fmt::Display for Figure {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let tiny = 10f64.powi(-(self.1 as i32));
        if self.0 == 0.0 || (tiny..1e6).contains(&self.0.abs()) {
            write!(f, "{:.*}", self.1, self.0)
        } else {
            write!(f, "{:.*e}", self.1, self.0)
        }
    }
}

/// A number as given, in a message: Rust's shortest decimal (`0.3`, `1000`) from 1e-4 to
/// 1e15 in magnitude (and 0), in exponent form beyond (written out, a limit of 1e-300 rad/s
/// is 300 digits).
#[cfg(feature = "std")]
pub(crate) struct Given(pub(crate) f64);

#[cfg(feature = "std")]
impl core::fmt::Display for Given {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0 == 0.0 || (1e-4..1e15).contains(&self.0.abs()) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Errors of the model, kinematics and flatness maps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Error {
    /// The state lies on a singular set: `value` is the normalised margin (see
    /// [`crate::Margins`]), `tolerance` the threshold it fell below.
    Singular {
        set: SingularSet,
        value: f64,
        tolerance: f64,
    },
    /// A parameter is out of its domain (non-positive mass or size, NaN, infinity, …).
    InvalidParameter {
        what: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A body's inertia tensor is not symmetric positive definite, or breaks the triangle
    /// inequality of principal moments.
    InvalidInertia {
        body: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// A spinning body is not axisymmetric about its spin axis: its inertia would make the
    /// equations depend on θ1..θ3 and the structure of eq. (6) would be lost.
    NotAxisymmetric {
        body: &'static str,
        axis: &'static str,
        asymmetry: f64,
    },
    /// The assembled matrix A of eq. (5) is not positive definite (it must be, for a real body).
    SingularA { min_pivot: f64 },
    /// A result came out infinite or NaN from finite inputs: the inputs are so large (or
    /// small) that the computation overflowed. `input` is the largest input magnitude.
    NonFinite { what: &'static str, input: f64 },
    /// A motion crossed a singular set between two evaluations (a step jumped over it): the
    /// signed margin went from `before` to `after` (docs/theory.md §4: never cross one silently).
    Crossed {
        set: SingularSet,
        before: f64,
        after: f64,
    },
    /// A simulated quantity left the range in which the integration means anything (the
    /// closed loop diverged, or the step is too coarse for it); `reason` says which bound.
    Diverged {
        what: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// An angle is so large for what it stands for that it is almost certainly in degrees:
    /// `what[index] = value` rad (`what` for a single angle, `index` None) lies beyond
    /// ±`bound` rad (see [`crate::units`]).
    LooksLikeDegrees {
        what: &'static str,
        index: Option<usize>,
        value: f64,
        bound: f64,
    },
    /// A request whose result would not fit the memory budget ([`crate::budget`]): `items`
    /// of `what` would take `bytes`, more than `limit` bytes. Refused before any work.
    TooLarge {
        what: &'static str,
        items: f64,
        bytes: f64,
        limit: f64,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::Singular {
                set,
                value,
                tolerance,
            } => write!(
                f,
                "singular set '{}': {} = {:.3e} is within {:.1e} of zero",
                set.name(),
                set.quantity(),
                value,
                tolerance
            ),
            Error::InvalidParameter {
                what,
                value,
                reason,
            } => write!(f, "invalid parameter {what} = {value:?}: {reason}"),
            Error::InvalidInertia {
                body,
                value,
                reason,
            } => write!(f, "invalid inertia of {body}: {reason} (value {value:.6e})"),
            Error::NotAxisymmetric {
                body,
                axis,
                asymmetry,
            } => write!(
                f,
                "{body} spins about {axis} but is not axisymmetric about it (relative asymmetry {asymmetry:.3e})"
            ),
            Error::SingularA { min_pivot } => write!(
                f,
                "matrix A of eq. (5) is singular or not positive definite (smallest pivot {min_pivot:.3e})"
            ),
            Error::NonFinite { what, input } => write!(
                f,
                "{what} is not finite for inputs as large as {input:.3e}: they are out of the range \
                 the model can represent"
            ),
            Error::Crossed { set, before, after } => write!(
                f,
                "crossed the singular set '{}' within one step: {} went from {:.3e} to {:.3e} \
                 (reduce the step, or keep the motion away from the set)",
                set.name(),
                set.quantity(),
                before,
                after
            ),
            Error::Diverged {
                what,
                value,
                reason,
            } => write!(f, "diverged: {what} = {value:.3e}: {reason}"),
            Error::LooksLikeDegrees {
                what,
                index,
                value,
                bound,
            } => {
                match index {
                    Some(i) => write!(f, "{what}[{i}]")?,
                    None => write!(f, "{what}")?,
                }
                // Just past the bound a value is as likely a slip in radians as degrees: say
                // what the bound is and offer the conversion, without calling it degrees.
                if value.abs() > 2.0 * bound {
                    write!(
                        f,
                        " = {value:?} rad lies beyond +-{bound:.4} rad and looks like degrees: \
                         angles are in radians; for {value:?} deg pass math.radians({value:?}) \
                         = {:.6} rad",
                        value.to_radians()
                    )
                } else {
                    write!(
                        f,
                        " = {value:?} rad lies beyond +-{bound:.4} rad ({}), more than it can \
                         mean: angles are in radians; if {value:?} is in degrees, pass \
                         math.radians({value:?}) = {:.6} rad",
                        crate::units::turns(bound),
                        value.to_radians()
                    )
                }
            }
            Error::TooLarge {
                what,
                items,
                bytes,
                limit,
            } => write!(
                f,
                "{what}: {items:.0} items would take {} of memory, more than the limit of {} \
                 (flatfall's memory budget): split the request into smaller parts",
                Bytes(bytes),
                Bytes(limit)
            ),
        }
    }
}

/// A byte count in the unit that reads best (B, kB, MB, GB, TB; powers of 1000).
struct Bytes(f64);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let units = ["B", "kB", "MB", "GB", "TB"];
        let mut v = self.0;
        let mut k = 0;
        while v >= 1000.0 && k + 1 < units.len() {
            v /= 1000.0;
            k += 1;
        }
        if k == 0 {
            write!(f, "{v:.0} B")
        } else {
            write!(f, "{v:.1} {}", units[k])
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for Error {}

impl Error {
    /// A [`Error::NonFinite`] if any of `values` is not finite, naming `what` and the largest
    /// magnitude among `inputs`.
    pub(crate) fn check_output<'a>(
        what: &'static str,
        values: impl IntoIterator<Item = &'a f64>,
        inputs: impl IntoIterator<Item = &'a f64>,
    ) -> Result<()> {
        if values.into_iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        Err(Error::non_finite(what, inputs))
    }

    /// The [`Error::NonFinite`] of [`Error::check_output`], for callers that have tested the
    /// values themselves.
    #[cold]
    pub(crate) fn non_finite<'a>(
        what: &'static str,
        inputs: impl IntoIterator<Item = &'a f64>,
    ) -> Error {
        let input = inputs
            .into_iter()
            .fold(0.0f64, |m, v| m.max(crate::math::abs(*v)));
        Error::NonFinite { what, input }
    }
}

/// Result alias for this crate's core.
pub type Result<T> = core::result::Result<T, Error>;

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::{Figure, Given};

    /// Fixed-point where it shows the figure, exponent form where fixed-point would print
    /// zeros or hundreds of digits.
    #[test]
    fn figures_keep_their_digits_at_any_size() {
        let cases = [
            (Figure(0.3, 3).to_string(), "0.300"),
            (Figure(0.0, 3).to_string(), "0.000"),
            (Figure(-12.5, 1).to_string(), "-12.5"),
            (Figure(1e-5, 3).to_string(), "1.000e-5"),
            (Figure(2.5e6, 1).to_string(), "2.5e6"),
            (Figure(1e300, 2).to_string(), "1.00e300"),
            (Given(0.3).to_string(), "0.3"),
            (Given(1000.0).to_string(), "1000"),
            (Given(1e-300).to_string(), "1e-300"),
            (Given(0.0).to_string(), "0"),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
    }
}
