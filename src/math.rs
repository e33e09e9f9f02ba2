//! Scalar functions that work with and without `std` (libm underneath).

#[inline]
pub(crate) fn sin(x: f64) -> f64 {
    libm::sin(x)
}

#[inline]
pub(crate) fn cos(x: f64) -> f64 {
    libm::cos(x)
}

#[inline]
pub(crate) fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}

#[inline]
pub(crate) fn abs(x: f64) -> f64 {
    libm::fabs(x)
}

#[inline]
pub(crate) fn sincos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

#[inline]
pub(crate) fn exp(x: f64) -> f64 {
    libm::exp(x)
}

#[inline]
pub(crate) fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// Largest |δ| for which [`sincos_step`] uses angle addition.
const STEP_MAX: f64 = 0.125;
/// Below this |δ| a shorter series suffices.
const STEP_SMALL: f64 = 1.0 / 64.0;

/// sin and cos of `x` = x0 + `delta`, given s0 = sin x0 and c0 = cos x0. For |δ| ≤ 1/8 by
/// angle addition with the Taylor series of sin δ and cos δ, truncated below 3e-18 (terms to
/// δ⁹ and δ¹⁰; to δ⁷ and δ⁶ when |δ| ≤ 1/64, truncation below 1e-19), so the result is as
/// accurate as `sincos(x)` at a fraction of its cost; `sincos(x)` otherwise.
///
/// The series are evaluated in δ² and δ⁴ (Estrin's scheme) rather than by Horner's rule: the
/// integrators chain a step's result into the next δ, and the shallower evaluation shortens
/// that chain.
#[inline]
pub(crate) fn sincos_step(s0: f64, c0: f64, x: f64, delta: f64) -> (f64, f64) {
    // Taylor coefficients (−1)^k/(2k+1)! and (−1)^k/(2k)!.
    const S: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
    const C: [f64; 5] = [
        -1.0 / 2.0,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
    ];
    let a = abs(delta);
    let d2 = delta * delta;
    let d4 = d2 * d2;
    let d3 = delta * d2;
    let (sd, cd) = if a <= STEP_SMALL {
        (
            delta + d3 * ((S[0] + d2 * S[1]) + d4 * S[2]),
            1.0 + d2 * ((C[0] + d2 * C[1]) + d4 * C[2]),
        )
    } else if a <= STEP_MAX {
        (
            delta + d3 * ((S[0] + d2 * S[1]) + d4 * (S[2] + d2 * S[3])),
            1.0 + d2 * ((C[0] + d2 * C[1]) + d4 * ((C[2] + d2 * C[3]) + d4 * C[4])),
        )
    } else {
        return sincos(x);
    };
    (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Agreement within a few units of the last place of x: x = x0 + δ is itself rounded.
    #[test]
    fn sincos_step_matches_sincos() {
        let mut worst: f64 = 0.0;
        for i in -50..=50 {
            let x0 = 0.37 * i as f64;
            let (s0, c0) = sincos(x0);
            for j in -40..=40 {
                let delta = STEP_MAX * j as f64 / 40.0;
                let x = x0 + delta;
                let (s, c) = sincos_step(s0, c0, x, delta);
                let (se, ce) = sincos(x);
                let ulp = f64::EPSILON * x.abs().max(1.0);
                worst = worst.max((s - se).abs() / ulp).max((c - ce).abs() / ulp);
            }
        }
        assert!(worst < 4.0, "worst {worst} ulp");
    }
}
