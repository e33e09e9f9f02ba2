//! Scalar functions that work with and without `std` (libm underneath).

use core::ops::{Add, Div, Mul, Neg, Sub};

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
pub(crate) fn asin(x: f64) -> f64 {
    libm::asin(x)
}

#[inline]
pub(crate) fn acos(x: f64) -> f64 {
    libm::acos(x)
}

#[inline]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// sin and cos of `x`. For 2^-27·√2 ≤ |x| ≲ π/4 (libm's own bounds, on the high word of x)
/// the fdlibm kernels below run inline: the operations `libm::sincos` performs there, so the
/// same results, without a call (across which the caller must save every live float
/// register). `libm::sincos` otherwise.
#[inline]
pub(crate) fn sincos(x: f64) -> (f64, f64) {
    let high = (x.to_bits() >> 32) as u32 & 0x7fff_ffff;
    if (0x3e46_a09e..=0x3fe9_21fb).contains(&high) {
        (kernel_sin::<false, _>(x), kernel_cos::<false, _>(x))
    } else {
        libm::sincos(x)
    }
}

/// [`sincos`] of two angles: (sin a, cos a, sin b, cos b), with one branch on both being in
/// the kernels' range, where the kernels run on both angles at once (a [`Pair`]). Always
/// inlined: as a call it made the RK4 step save and restore its
/// live float registers around it. With `F` the kernels' sums of products are fused (see
/// [`fma`]): within one unit in the last place of `libm`'s results (tested in `crate::cpu`).
#[inline(always)]
pub(crate) fn sincos2<const F: bool>(a: f64, b: f64) -> [f64; 4] {
    let in_range = |x: f64| {
        let high = (x.to_bits() >> 32) as u32 & 0x7fff_ffff;
        (0x3e46_a09e..=0x3fe9_21fb).contains(&high)
    };
    if in_range(a) & in_range(b) {
        let x = Pair::new(a, b);
        let ([sa, sb], [ca, cb]) = (kernel_sin::<F, _>(x).lanes(), kernel_cos::<F, _>(x).lanes());
        [sa, ca, sb, cb]
    } else {
        let ((sa, ca), (sb, cb)) = (sincos(a), sincos(b));
        [sa, ca, sb, cb]
    }
}

// The fdlibm kernels k_sin.c and k_cos.c for a reduced argument x with no tail (y = 0), as
// ported in the libm crate; the coefficients are given by their bits, as fdlibm lists them.
//
// Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//
// Developed at SunPro, a Sun Microsystems, Inc. business.
// Permission to use, copy, modify, and distribute this
// software is freely granted, provided that this notice
// is preserved.

/// The arithmetic of the kernels (and of D's terms, `Device::d_terms`), on one value or on a
/// [`Pair`]; `From<f64>` gives a constant.
pub(crate) trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + From<f64>
{
    /// self · b + c with one rounding (a fused multiply–add). Reached only from code compiled
    /// with the `fma` target feature (see [`fma`]).
    fn fused_mul_add(self, b: Self, c: Self) -> Self;
}

impl Lanes for f64 {
    #[inline(always)]
    fn fused_mul_add(self, b: f64, c: f64) -> f64 {
        fused::scalar(self, b, c)
    }
}

/// a · b + c: fused (one rounding) when `FUSED`, else a product then a sum, as written.
/// `FUSED` is true only in code compiled with the `fma` target feature (the fused builds of
/// the controller and plant steps, see `crate::cpu`), where it is one instruction. With
/// `FUSED` false the operations are exactly those written before the fusion, so the
/// baseline builds keep their results bit for bit (the tests below compare them with
/// `sincos` and `libm`).
#[inline(always)]
pub(crate) fn fma<const FUSED: bool, T: Lanes>(a: T, b: T, c: T) -> T {
    if FUSED {
        a.fused_mul_add(b, c)
    } else {
        a * b + c
    }
}

#[cfg(target_arch = "x86_64")]
mod fused {
    use core::arch::x86_64::*;

    /// a · b + c, fused.
    #[inline(always)]
    pub(super) fn scalar(a: f64, b: f64, c: f64) -> f64 {
        // SAFETY: `fma` with FUSED = true, the only caller, runs only in functions compiled
        // with the `fma` target feature, which are called only on a CPU that has it.
        unsafe { _mm_cvtsd_f64(_mm_fmadd_sd(_mm_set_sd(a), _mm_set_sd(b), _mm_set_sd(c))) }
    }

    /// The same on both lanes.
    #[inline(always)]
    pub(super) fn packed(a: __m128d, b: __m128d, c: __m128d) -> __m128d {
        // SAFETY: as for `scalar`.
        unsafe { _mm_fmadd_pd(a, b, c) }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod fused {
    #[inline(always)]
    pub(super) fn scalar(a: f64, b: f64, c: f64) -> f64 {
        libm::fma(a, b, c)
    }

    #[inline(always)]
    pub(super) fn packed(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> [f64; 2] {
        [libm::fma(a[0], b[0], c[0]), libm::fma(a[1], b[1], c[1])]
    }
}

/// Two values with lane-wise arithmetic, each lane's operations those of `f64`, so the
/// same results bit for bit. On x86_64 the pair is one SSE2 register and each operation one
/// packed instruction (the compiler does not pack the two angles of [`sincos2`], or the
/// controller's sample and midpoint, by itself); elsewhere it is two scalars.
#[derive(Clone, Copy)]
pub(crate) struct Pair(lanes::Repr);

#[cfg(target_arch = "x86_64")]
mod lanes {
    // SAFETY (every block below): these SSE2 intrinsics only need the `sse2` target feature,
    // which every x86_64 target has (it is part of the baseline x86-64 instruction set), and
    // they have no other precondition.
    use core::arch::x86_64::*;

    pub(super) type Repr = __m128d;

    #[inline(always)]
    pub(super) fn new(a: f64, b: f64) -> Repr {
        unsafe { _mm_set_pd(b, a) }
    }

    #[inline(always)]
    pub(super) fn splat(x: f64) -> Repr {
        unsafe { _mm_set1_pd(x) }
    }

    #[inline(always)]
    pub(super) fn lanes(x: Repr) -> [f64; 2] {
        unsafe { [_mm_cvtsd_f64(x), _mm_cvtsd_f64(_mm_unpackhi_pd(x, x))] }
    }

    /// The lane-wise binary operations, one packed instruction each.
    macro_rules! packed {
        ($($name:ident => $intrinsic:ident),*) => {$(
            #[inline(always)]
            pub(super) fn $name(x: Repr, y: Repr) -> Repr {
                unsafe { $intrinsic(x, y) }
            }
        )*};
    }

    packed!(add => _mm_add_pd, sub => _mm_sub_pd, mul => _mm_mul_pd, div => _mm_div_pd);

    /// −x: the sign bits flipped, as scalar negation does.
    #[inline(always)]
    pub(super) fn neg(x: Repr) -> Repr {
        unsafe { _mm_xor_pd(x, _mm_set1_pd(-0.0)) }
    }

    /// |x|: the sign bits cleared, as `f64::abs` does.
    #[inline(always)]
    pub(super) fn abs(x: Repr) -> Repr {
        unsafe { _mm_andnot_pd(_mm_set1_pd(-0.0), x) }
    }

    /// x ≥ y in both lanes (false where either is NaN).
    #[inline(always)]
    pub(super) fn all_ge(x: Repr, y: Repr) -> bool {
        unsafe { _mm_movemask_pd(_mm_cmpge_pd(x, y)) == 3 }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod lanes {
    pub(super) type Repr = [f64; 2];

    #[inline(always)]
    pub(super) fn new(a: f64, b: f64) -> Repr {
        [a, b]
    }

    #[inline(always)]
    pub(super) fn splat(x: f64) -> Repr {
        [x, x]
    }

    #[inline(always)]
    pub(super) fn lanes(x: Repr) -> [f64; 2] {
        x
    }

    /// The lane-wise binary operations, the scalar operator on each lane.
    macro_rules! per_lane {
        ($($name:ident => $op:tt),*) => {$(
            #[inline(always)]
            pub(super) fn $name(x: Repr, y: Repr) -> Repr {
                [x[0] $op y[0], x[1] $op y[1]]
            }
        )*};
    }

    per_lane!(add => +, sub => -, mul => *, div => /);

    #[inline(always)]
    pub(super) fn neg(x: Repr) -> Repr {
        [-x[0], -x[1]]
    }

    #[inline(always)]
    pub(super) fn abs(x: Repr) -> Repr {
        [x[0].abs(), x[1].abs()]
    }

    #[inline(always)]
    pub(super) fn all_ge(x: Repr, y: Repr) -> bool {
        (x[0] >= y[0]) & (x[1] >= y[1])
    }
}

impl Pair {
    #[inline(always)]
    pub(crate) fn new(a: f64, b: f64) -> Self {
        Pair(lanes::new(a, b))
    }

    #[inline(always)]
    pub(crate) fn lanes(self) -> [f64; 2] {
        lanes::lanes(self.0)
    }

    /// |x| lane by lane.
    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        Pair(lanes::abs(self.0))
    }

    /// True if both lanes are at least `min`'s (false for NaN).
    #[inline(always)]
    pub(crate) fn all_at_least(self, min: Pair) -> bool {
        lanes::all_ge(self.0, min.0)
    }

    /// True if every lane of every value is finite: `crate::plant::all_finite` with a
    /// product per pair.
    #[inline(always)]
    pub(crate) fn all_finite(values: &[Pair]) -> bool {
        let [a, b] = values
            .iter()
            .fold(Pair::from(0.0), |product, &v| product * v)
            .lanes();
        a * b == 0.0
    }
}

impl Neg for Pair {
    type Output = Pair;
    #[inline(always)]
    fn neg(self) -> Pair {
        Pair(lanes::neg(self.0))
    }
}

impl From<f64> for Pair {
    #[inline(always)]
    fn from(x: f64) -> Self {
        Pair(lanes::splat(x))
    }
}

/// The binary operators of [`Pair`], lane by lane.
macro_rules! pair_operators {
    ($($trait:ident $name:ident),*) => {$(
        impl $trait for Pair {
            type Output = Pair;
            #[inline(always)]
            fn $name(self, o: Pair) -> Pair {
                Pair(lanes::$name(self.0, o.0))
            }
        }
    )*};
}

pair_operators!(Add add, Sub sub, Mul mul, Div div);

impl Lanes for Pair {
    #[inline(always)]
    fn fused_mul_add(self, b: Pair, c: Pair) -> Pair {
        Pair(fused::packed(self.0, b.0, c.0))
    }
}

/// sin x on [−π/4, π/4] (fdlibm `__kernel_sin` with y = 0, iy = 0).
#[inline(always)]
fn kernel_sin<const F: bool, T: Lanes>(x: T) -> T {
    let c = T::from;
    const S1: f64 = f64::from_bits(0xbfc5_5555_5555_5549);
    const S2: f64 = f64::from_bits(0x3f81_1111_1110_f8a6);
    const S3: f64 = f64::from_bits(0xbf2a_01a0_19c1_61d5);
    const S4: f64 = f64::from_bits(0x3ec7_1de3_57b1_fe7d);
    const S5: f64 = f64::from_bits(0xbe5a_e5e6_8a2b_9ceb);
    const S6: f64 = f64::from_bits(0x3de5_d93a_5acf_d57c);
    let z = x * x;
    let w = z * z;
    let r = fma::<F, _>(
        z * w,
        fma::<F, _>(z, c(S6), c(S5)),
        fma::<F, _>(z, fma::<F, _>(z, c(S4), c(S3)), c(S2)),
    );
    let v = z * x;
    fma::<F, _>(v, fma::<F, _>(z, r, c(S1)), x)
}

/// cos x on [−π/4, π/4] (fdlibm `__kernel_cos` with y = 0; its term x·y is then 0).
#[inline(always)]
fn kernel_cos<const F: bool, T: Lanes>(x: T) -> T {
    let c = T::from;
    const C1: f64 = f64::from_bits(0x3fa5_5555_5555_554c);
    const C2: f64 = f64::from_bits(0xbf56_c16c_16c1_5177);
    const C3: f64 = f64::from_bits(0x3efa_01a0_19cb_1590);
    const C4: f64 = f64::from_bits(0xbe92_7e4f_809c_52ad);
    const C5: f64 = f64::from_bits(0x3e21_ee9e_bdb4_b1c4);
    const C6: f64 = f64::from_bits(0xbda8_fae9_be88_38d4);
    let z = x * x;
    let w = z * z;
    let r = fma::<F, _>(
        w * w,
        fma::<F, _>(z, fma::<F, _>(z, c(C6), c(C5)), c(C4)),
        z * fma::<F, _>(z, fma::<F, _>(z, c(C3), c(C2)), c(C1)),
    );
    let hz = c(0.5) * z;
    let w = c(1.0) - hz;
    w + fma::<F, _>(z, r, (c(1.0) - w) - hz)
}

/// Vertex of the parabola through three samples (a local extremum between grid
/// points): its abscissa, where it lies strictly between the outer two. The planner's and
/// the replanning loop's (`std`).
#[cfg(feature = "std")]
pub(crate) fn parabola_vertex(x: [f64; 3], y: [f64; 3]) -> Option<f64> {
    let d1 = (y[1] - y[0]) / (x[1] - x[0]);
    let d2 = (y[2] - y[1]) / (x[2] - x[1]);
    let curv = (d2 - d1) / (x[2] - x[0]);
    if curv == 0.0 || !curv.is_finite() {
        return None;
    }
    let v = 0.5 * (x[0] + x[1]) - d1 / (2.0 * curv);
    (v > x[0] && v < x[2]).then_some(v)
}

#[inline]
pub(crate) fn exp(x: f64) -> f64 {
    libm::exp(x)
}

#[inline]
pub(crate) fn ln(x: f64) -> f64 {
    libm::log(x)
}

#[inline]
pub(crate) fn round(x: f64) -> f64 {
    libm::round(x)
}

/// Taylor coefficients (−1)^k/(2k+1)! and (−1)^k/(2k)! of sin δ/δ − 1 and cos δ − 1 (from
/// k = 1) for [`sincos_step`].
const STEP_SIN: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
const STEP_COS: [f64; 5] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
];

/// Largest |δ| for which [`sincos_step`] uses angle addition.
const STEP_MAX: f64 = 0.125;
/// Below this |δ| a shorter series suffices.
const STEP_SMALL: f64 = 1.0 / 64.0;
/// Below this |δ| (a sample or an RK4 stage at 1 kHz) a shorter one still.
const STEP_TINY: f64 = 1.0 / 512.0;

/// sin and cos of `x` = x0 + `delta`, given s0 = sin x0 and c0 = cos x0. For |δ| ≤ 1/8 by
/// angle addition with the Taylor series of sin δ and cos δ, truncated below 3e-18 (terms to
/// δ⁹ and δ¹⁰; to δ⁷ and δ⁶ when |δ| ≤ 1/64, truncation below 1e-19; to δ⁵ and δ⁴ when
/// |δ| ≤ 1/512, truncation below 1e-19), so the result is as accurate as `sincos(x)` at a
/// fraction of its cost; `sincos(x)` otherwise. With `F` the sums of products are fused
/// (see [`fma`]).
///
/// The series are evaluated in δ² and δ⁴ (Estrin's scheme) rather than by Horner's rule: the
/// integrators chain a step's result into the next δ, and the shallower evaluation shortens
/// that chain. Always inlined, as [`sincos2`]; where only the cosine is used, the sine's
/// operations are then dropped.
#[inline(always)]
pub(crate) fn sincos_step<const F: bool>(s0: f64, c0: f64, x: f64, delta: f64) -> (f64, f64) {
    const S: [f64; 4] = STEP_SIN;
    const C: [f64; 5] = STEP_COS;
    let f = fma::<F, f64>;
    let a = abs(delta);
    let d2 = delta * delta;
    let d4 = d2 * d2;
    let d3 = delta * d2;
    let (s01, c01) = (f(d2, S[1], S[0]), f(d2, C[1], C[0]));
    let (sd, cd) = if a <= STEP_TINY {
        (f(d3, s01, delta), f(d2, c01, 1.0))
    } else if a <= STEP_SMALL {
        (f(d3, f(d4, S[2], s01), delta), f(d2, f(d4, C[2], c01), 1.0))
    } else if a <= STEP_MAX {
        (
            f(d3, f(d4, f(d2, S[3], S[2]), s01), delta),
            f(d2, f(d4, f(d4, C[4], f(d2, C[3], C[2])), c01), 1.0),
        )
    } else {
        return libm::sincos(x);
    };
    (f(s0, cd, c0 * sd), f(c0, cd, -(s0 * sd)))
}

/// [`sincos_step`] of two angles: (sin a, cos a, sin b, cos b) at (a, b) = `x` = x0 +
/// `delta`, from `trig0` = (sin, cos, sin, cos) at x0. When both steps are at most 1/512 (a
/// sample at 1 kHz) the shortest series and the angle addition run on both at once (a
/// [`Pair`]), with the operations of [`sincos_step`] per lane (fused with it when `F`), so
/// the same results; otherwise [`sincos_step`] of each.
#[inline(always)]
pub(crate) fn sincos_step2<const F: bool>(
    trig0: &[f64; 4],
    x: [f64; 2],
    delta: [f64; 2],
) -> [f64; 4] {
    if (abs(delta[0]) <= STEP_TINY) & (abs(delta[1]) <= STEP_TINY) {
        let c = Pair::from;
        let (s0, c0) = (Pair::new(trig0[0], trig0[2]), Pair::new(trig0[1], trig0[3]));
        let delta = Pair::new(delta[0], delta[1]);
        let d2 = delta * delta;
        let d3 = delta * d2;
        let sd = fma::<F, _>(d3, fma::<F, _>(d2, c(STEP_SIN[1]), c(STEP_SIN[0])), delta);
        let cd = fma::<F, _>(d2, fma::<F, _>(d2, c(STEP_COS[1]), c(STEP_COS[0])), c(1.0));
        let ([sa, sb], [ca, cb]) = (
            fma::<F, _>(s0, cd, c0 * sd).lanes(),
            fma::<F, _>(c0, cd, -(s0 * sd)).lanes(),
        );
        [sa, ca, sb, cb]
    } else {
        let (sa, ca) = sincos_step::<F>(trig0[0], trig0[1], x[0], delta[0]);
        let (sb, cb) = sincos_step::<F>(trig0[2], trig0[3], x[1], delta[1]);
        [sa, ca, sb, cb]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inline kernels give libm's results bit for bit on their range, and the bounds of
    /// the range fall back to libm.
    #[test]
    fn sincos_matches_libm() {
        let mut x: f64 = 1e-9;
        while x < 4.0 {
            for v in [x, -x, x.next_up(), x.next_down()] {
                assert_eq!(sincos(v), libm::sincos(v), "x = {v:e}");
            }
            x *= 1.0 + 1.0 / 4096.0;
        }
        for v in [
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            1e300,
            core::f64::consts::FRAC_PI_4,
        ] {
            let (s, c) = sincos(v);
            let (ls, lc) = libm::sincos(v);
            assert!(
                s.to_bits() == ls.to_bits() && c.to_bits() == lc.to_bits(),
                "x = {v:e}"
            );
        }
    }

    /// The kernels on a pair of angles give [`sincos`] of each, bit for bit, in and out of
    /// their range.
    #[test]
    fn sincos2_matches_sincos() {
        let mut x: f64 = 1e-9;
        while x < 4.0 {
            for (a, b) in [(x, -0.7 * x), (-x, 0.3), (x.next_up(), x * 1.5), (2.0, x)] {
                let ((sa, ca), (sb, cb)) = (sincos(a), sincos(b));
                let bits = |v: [f64; 4]| v.map(f64::to_bits);
                assert_eq!(
                    bits(sincos2::<false>(a, b)),
                    bits([sa, ca, sb, cb]),
                    "{a:e}, {b:e}"
                );
            }
            x *= 1.0 + 1.0 / 1024.0;
        }
    }

    /// [`sincos_step2`] is [`sincos_step`] of each angle, bit for bit, on both of its paths.
    #[test]
    fn sincos_step2_matches_sincos_step() {
        for i in -30..=30 {
            let x0 = [0.37 * i as f64, -0.21 * i as f64 + 0.1];
            let ((sa, ca), (sb, cb)) = (sincos(x0[0]), sincos(x0[1]));
            let trig0 = [sa, ca, sb, cb];
            for j in -40..=40 {
                for k in [-3.0, 0.5, 1.0, 7.0] {
                    let d = STEP_TINY * j as f64 / 37.0;
                    let x = [x0[0] + d, x0[1] + k * d];
                    let delta = [x[0] - x0[0], x[1] - x0[1]];
                    let (sa, ca) = sincos_step::<false>(trig0[0], trig0[1], x[0], delta[0]);
                    let (sb, cb) = sincos_step::<false>(trig0[2], trig0[3], x[1], delta[1]);
                    let bits = |v: [f64; 4]| v.map(f64::to_bits);
                    assert_eq!(
                        bits(sincos_step2::<false>(&trig0, x, delta)),
                        bits([sa, ca, sb, cb]),
                        "x0 = {x0:?}, delta = {delta:?}"
                    );
                }
            }
        }
    }

    /// Pair's tests lane by lane: one non-finite value in either lane fails `all_finite`, and
    /// `all_at_least` is false where either lane is below its bound or NaN.
    #[test]
    fn pair_tests_each_lane() {
        let finite = [0.0, -0.0, 1e-310, -2.5, f64::MAX];
        let pairs: Vec<Pair> = finite.iter().map(|&x| Pair::new(x, -x)).collect();
        assert!(Pair::all_finite(&pairs));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            for lane in 0..2 {
                let mut with_bad = pairs.clone();
                with_bad[2] = if lane == 0 {
                    Pair::new(bad, 1.0)
                } else {
                    Pair::new(1.0, bad)
                };
                assert!(!Pair::all_finite(&with_bad), "{bad} in lane {lane}");
            }
        }
        let min = Pair::new(1.0, 2.0);
        assert!(Pair::new(-1.0, -2.0).abs().all_at_least(min));
        for [a, b] in [[0.5, 2.0], [1.0, 1.5], [f64::NAN, 3.0], [3.0, f64::NAN]] {
            assert!(!Pair::new(a, b).abs().all_at_least(min), "{a}, {b}");
        }
    }

    /// Agreement within a few units of the last place of x: x = x0 + δ is itself rounded.
    #[test]
    fn sincos_step_matches_sincos() {
        let mut worst: f64 = 0.0;
        for i in -50..=50 {
            let x0 = 0.37 * i as f64;
            let (s0, c0) = sincos(x0);
            // Every branch: steps of 1/320 up to 1/8, and of 1/5120 up to a little beyond
            // 1/512; δ is then taken as the rounded x minus x0.
            let coarse = (-40..=40).map(|j| STEP_MAX * j as f64 / 40.0);
            let fine = (-12..=12).map(|j| STEP_TINY * j as f64 / 10.0);
            for delta in coarse.chain(fine) {
                let x = x0 + delta;
                let delta = x - x0;
                let (s, c) = sincos_step::<false>(s0, c0, x, delta);
                let (se, ce) = sincos(x);
                let ulp = f64::EPSILON * x.abs().max(1.0);
                worst = worst.max((s - se).abs() / ulp).max((c - ce).abs() / ulp);
            }
        }
        assert!(worst < 4.0, "worst {worst} ulp");
    }
}
