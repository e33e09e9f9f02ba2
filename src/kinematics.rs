//! Kinematics and the reduced dynamics: eq. (1), eq. (6), the input transformation of eq. (7)
//! in closed form (docs/theory.md §2), rotor speeds, and the controllability brackets of eq. (8)–(9).

use nalgebra::{Matrix3, Vector3};

use crate::device::Device;
use crate::error::{Error, Result, SingularSet};
use crate::math::{abs, cos, fma, sin, sincos, sincos2, sqrt, Lanes, Pair};

/// Normalised margins below this count as *on* a singular set.
pub const SINGULAR_TOLERANCE: f64 = 1e-9;

/// M(θ, φ) of eq. (1): ω0 = M (ψ̇, θ̇, φ̇); det M = cos θ.
pub fn euler_rate_matrix(theta: f64, phi: f64) -> Matrix3<f64> {
    let (st, ct) = sincos(theta);
    let (sp, cp) = sincos(phi);
    euler_rate_matrix_trig(&[st, ct, sp, cp])
}

/// M of eq. (1) from (sin θ, cos θ, sin φ, cos φ).
#[inline]
pub(crate) fn euler_rate_matrix_trig(&[st, ct, sp, cp]: &[f64; 4]) -> Matrix3<f64> {
    Matrix3::new(ct * cp, sp, 0.0, -ct * sp, cp, 0.0, st, 0.0, 1.0)
}

/// Distance of a state from each singular set of docs/theory.md §4, normalised to [−1, 1]:
/// `cos_theta` = cos θ; `d` = D(θ, φ)/|A n|; `f13_dot` = ḟ13/(|∇f13| |(θ̇, φ̇)|), the cosine
/// of the angle between the gradient of f13 and the (θ, φ) velocity (0 when either is zero).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margins {
    pub cos_theta: f64,
    pub d: f64,
    pub f13_dot: f64,
}

impl Margins {
    /// The singular set with the smallest margin, and that margin (absolute value).
    pub fn nearest(&self) -> (SingularSet, f64) {
        let candidates = [
            (SingularSet::Euler, abs(self.cos_theta)),
            (SingularSet::InputTransform, abs(self.d)),
            (SingularSet::FlatMap, abs(self.f13_dot)),
        ];
        candidates
            .into_iter()
            .fold(candidates[0], |best, c| if c.1 < best.1 { c } else { best })
    }

    /// An error for the first set (in the order euler, input_transform, flat_map) whose margin
    /// is below [`SINGULAR_TOLERANCE`].
    pub fn check(&self) -> Result<()> {
        check_margin(SingularSet::Euler, self.cos_theta)?;
        check_margin(SingularSet::InputTransform, self.d)?;
        check_margin(SingularSet::FlatMap, self.f13_dot)
    }
}

#[inline]
pub(crate) fn check_margin(set: SingularSet, value: f64) -> Result<()> {
    // One comparison: false for |value| < tol and for NaN.
    if abs(value) >= SINGULAR_TOLERANCE {
        Ok(())
    } else {
        Err(Error::Singular {
            set,
            value,
            tolerance: SINGULAR_TOLERANCE,
        })
    }
}

/// f11, f12, f13 of eq. (7) at (θ, φ) with their partial derivatives up to second order, and
/// D(θ, φ) with its gradient. Index k of each array is f1(k+1). It also keeps the point
/// (θ, φ) and its sines and cosines, which [`Device::rotor_speeds_with`] reuses.
///
/// Closed forms (docs/theory.md §2): f11 = −(a1 sφ + a2 cφ)/D, f12 = −a3/D, f13 = −c/D with
/// D = a1 cθ cφ − a2 cθ sφ + a3 sθ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputTransform {
    pub d: f64,
    pub d_theta: f64,
    pub d_phi: f64,
    pub f: [f64; 3],
    pub f_theta: [f64; 3],
    pub f_phi: [f64; 3],
    pub f_theta_theta: [f64; 3],
    pub f_theta_phi: [f64; 3],
    pub f_phi_phi: [f64; 3],
    /// (θ, φ) the transformation was evaluated at.
    pub theta_phi: [f64; 2],
    /// (sin θ, cos θ, sin φ, cos φ).
    pub sin_cos: [f64; 4],
}

impl InputTransform {
    /// ψ̇ = f11 θ̇ + f12 φ̇ + f13 θ̇3 (first row of eq. 7), u = (θ̇, φ̇, θ̇3).
    #[inline]
    pub fn psi_dot(&self, u: &Vector3<f64>) -> f64 {
        self.f[0] * u[0] + self.f[1] * u[1] + self.f[2] * u[2]
    }

    /// ḟ1k = ∂f1k/∂θ θ̇ + ∂f1k/∂φ φ̇.
    #[inline]
    pub fn f_dot(&self, k: usize, theta_dot: f64, phi_dot: f64) -> f64 {
        self.f_theta[k] * theta_dot + self.f_phi[k] * phi_dot
    }

    /// Normalised ḟ13 margin, see [`Margins`]. Both vectors are scaled by their largest
    /// component first, so that the cosine does not overflow for huge rates.
    pub fn f13_dot_margin(&self, theta_dot: f64, phi_dot: f64) -> f64 {
        cosine([self.f_theta[2], self.f_phi[2]], [theta_dot, phi_dot])
    }
}

/// D(θ, φ) with its gradient, and g, h, at one point: what the closed forms f11 = −g R,
/// f12 = −a3 R, f13 = −c R (R = 1/D) of [`InputTransform`] and their partials are made of,
/// for callers that need only some of them (the controller).
///
/// With `T` = [`Pair`], the terms at two points at once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DTerms<T = f64> {
    /// g(φ) = a1 sφ + a2 cφ.
    pub g: T,
    /// h(φ) = g′(φ) = a1 cφ − a2 sφ.
    pub h: T,
    pub d: T,
    pub d_theta: T,
    pub d_phi: T,
}

impl DTerms<Pair> {
    /// The terms at each of the two points.
    #[inline(always)]
    pub fn lanes(&self) -> [DTerms; 2] {
        let [g, h, d, d_theta, d_phi] =
            [self.g, self.h, self.d, self.d_theta, self.d_phi].map(Pair::lanes);
        [0, 1].map(|i| DTerms {
            g: g[i],
            h: h[i],
            d: d[i],
            d_theta: d_theta[i],
            d_phi: d_phi[i],
        })
    }
}

impl DTerms {
    /// D's second partials (∂²D/∂θ², ∂²D/∂θ∂φ, ∂²D/∂φ²) = (−D, sθ g, −cθ h) at the point
    /// with sin θ = `st`, cos θ = `ct`.
    #[inline(always)]
    fn second_partials(&self, st: f64, ct: f64) -> [f64; 3] {
        [-self.d, st * self.g, -ct * self.h]
    }

    /// u·∇²D·u for u = (θ̇, φ̇), at the point with sin θ = `st`, cos θ = `ct`; its sums of
    /// products fused when `F` (see [`fma`]).
    #[inline(always)]
    pub(crate) fn d_ddot<const F: bool>(&self, st: f64, ct: f64, u1: f64, u2: f64) -> f64 {
        let [d_tt, d_tp, d_pp] = self.second_partials(st, ct);
        fma::<F, _>(fma::<F, _>(d_tt, u1, 2.0 * d_tp * u2), u1, d_pp * u2 * u2)
    }
}

/// D(θ, φ) and R = 1/D with their partial derivatives, at one point.
#[derive(Clone, Copy, Debug)]
struct Reciprocal {
    terms: DTerms,
    /// R, ∂R/∂θ, ∂R/∂φ, ∂²R/∂θ², ∂²R/∂θ∂φ, ∂²R/∂φ².
    r: [f64; 6],
}

impl Reciprocal {
    /// R's partials from D's terms (D ≠ 0) at the point with sin θ = `st`, cos θ = `ct`.
    #[inline(always)]
    fn new(t: &DTerms, st: f64, ct: f64) -> Self {
        let (d, d_t, d_p) = (t.d, t.d_theta, t.d_phi);
        let [d_tt, d_tp, d_pp] = t.second_partials(st, ct);
        let r = 1.0 / d;
        let r2 = r * r;
        let r3 = r2 * r;
        let r_t = -d_t * r2;
        let r_p = -d_p * r2;
        let r_tt = -d_tt * r2 + 2.0 * d_t * d_t * r3;
        let r_tp = -d_tp * r2 + 2.0 * d_t * d_p * r3;
        let r_pp = -d_pp * r2 + 2.0 * d_p * d_p * r3;
        Reciprocal {
            terms: *t,
            r: [r, r_t, r_p, r_tt, r_tp, r_pp],
        }
    }

    /// True if R and its partials are finite, which is the test of f1k and all their partial
    /// derivatives being finite.
    ///
    /// At a point that passed the margin checks (D ≠ 0, |D| ≥ 1e-9 |a|) the two tests agree.
    /// f13 and its partials are −c times R and its partials, with c = n · b3 = −J3 non-zero, so
    /// they are finite exactly when R's are (J3 ≤ A_yy ≤ |A n| = |a| keeps the products from
    /// overflowing). Then every other value is a sum of products of g, h or a3 (each at most
    /// |a|) with R or one of its partials (at most about 1e9/|a|, 2e18/|a| and 8e27/|a| for the
    /// orders 0, 1, 2, since |D| ≥ 1e-9 |a| and D's partials are at most 2 |a|): at most about
    /// 2e28, never an overflow or a NaN.
    #[inline]
    fn finite(&self) -> bool {
        crate::validate::all_finite(&self.r)
    }
}

/// The cosine of the angle between two plane vectors; 0 when either is zero (or NaN).
fn cosine(a: [f64; 2], b: [f64; 2]) -> f64 {
    let sa = abs(a[0]).max(abs(a[1]));
    let sb = abs(b[0]).max(abs(b[1]));
    if !(sa > 0.0 && sb > 0.0) {
        return 0.0;
    }
    let (a0, a1, b0, b1) = (a[0] / sa, a[1] / sa, b[0] / sb, b[1] / sb);
    (a0 * b0 + a1 * b1) / (sqrt(a0 * a0 + a1 * a1) * sqrt(b0 * b0 + b1 * b1))
}

impl Device {
    /// D(θ, φ) = a · M(θ, φ) e1, the coefficient of ψ̇ in the constraint H · n = 0.
    pub fn d(&self, theta: f64, phi: f64) -> f64 {
        let a = self.an();
        let (st, ct) = (sin(theta), cos(theta));
        let (sp, cp) = (sin(phi), cos(phi));
        a[0] * ct * cp - a[1] * ct * sp + a[2] * st
    }

    /// Margins from the Euler and input-transformation sets at (θ, φ), and from the flat-map
    /// set for the (θ, φ) velocity `(theta_dot, phi_dot)`.
    pub fn margins(&self, theta: f64, phi: f64, theta_dot: f64, phi_dot: f64) -> Margins {
        let cos_theta = cos(theta);
        let d = self.d(theta, phi) / self.an_norm();
        let f13_dot = match self.input_transform_unchecked(theta, phi) {
            Some(it) => it.f13_dot_margin(theta_dot, phi_dot),
            None => 0.0,
        };
        Margins {
            cos_theta,
            d,
            f13_dot,
        }
    }

    /// f̄(θ, φ) = −M⁻¹ A⁻¹ B of eq. (6): (ψ̇, θ̇, φ̇) = f̄ θ̇r. Fails on cos θ = 0.
    pub fn fbar(&self, theta: f64, phi: f64) -> Result<Matrix3<f64>> {
        check_angles(theta, phi)?;
        check_margin(SingularSet::Euler, cos(theta))?;
        let m_inv = euler_rate_inverse(theta, phi);
        Ok(-(m_inv * self.a_inv() * self.b()))
    }

    /// The closed-form input transformation of eq. (7) at (θ, φ), with derivatives.
    /// Fails on cos θ = 0 (eq. 6 undefined) and on D = 0.
    pub fn input_transform(&self, theta: f64, phi: f64) -> Result<InputTransform> {
        check_angles(theta, phi)?;
        let (st, ct) = sincos(theta);
        let (sp, cp) = sincos(phi);
        self.input_transform_trig(theta, phi, [st, ct, sp, cp])
    }

    /// [`Device::input_transform`] with (sin θ, cos θ, sin φ, cos φ) given.
    #[inline]
    pub(crate) fn input_transform_trig(
        &self,
        theta: f64,
        phi: f64,
        trig: [f64; 4],
    ) -> Result<InputTransform> {
        let rec = self.reciprocal_trig(trig)?;
        Ok(self.transform_from(&rec, theta, phi, trig))
    }

    /// D, R = 1/D and their partials at (sin θ, cos θ, sin φ, cos φ), with the checks of
    /// [`Device::input_transform`]: those of [`Device::check_d`], and an overflow of R's
    /// partials fails.
    #[inline(always)]
    fn reciprocal_trig(&self, trig: [f64; 4]) -> Result<Reciprocal> {
        let terms = self.d_terms::<false, _>(trig);
        self.check_d(trig[1], &terms)?;
        let rec = Reciprocal::new(&terms, trig[0], trig[1]);
        // Only a device far outside any physical range (|A n| near the smallest floats) makes
        // 1/D overflow here.
        if !rec.finite() {
            return Err(self.reciprocal_overflow(&terms));
        }
        Ok(rec)
    }

    /// The checks of [`Device::input_transform`] on D's terms at a point with cos θ = `ct`,
    /// in this order: cos θ = 0, D = 0 exactly, then D = 0 within [`SINGULAR_TOLERANCE`] (the
    /// margin D/|A n|).
    #[inline(always)]
    fn check_d(&self, ct: f64, terms: &DTerms) -> Result<()> {
        if self.is_regular(ct, terms) {
            Ok(())
        } else {
            self.singular_d(ct, terms)
        }
    }

    /// True if [`Device::check_d`] passes, in two comparisons and without its division:
    /// |cos θ| ≥ [`SINGULAR_TOLERANCE`], and |D| at least the smallest value whose margin
    /// |D|/|A n| reaches the tolerance (a positive value, so D ≠ 0 as well). Both are false
    /// for NaN.
    #[inline(always)]
    pub(crate) fn is_regular(&self, ct: f64, terms: &DTerms) -> bool {
        (abs(ct) >= SINGULAR_TOLERANCE) & (abs(terms.d) >= self.d_regular())
    }

    /// [`Device::is_regular`] at two points at once: `ct` and `terms` hold them in their
    /// lanes.
    #[inline(always)]
    pub(crate) fn are_regular(&self, ct: Pair, terms: &DTerms<Pair>) -> bool {
        ct.abs().all_at_least(Pair::from(SINGULAR_TOLERANCE))
            & terms.d.abs().all_at_least(Pair::from(self.d_regular()))
    }

    /// [`Device::check_d`] test by test, for the error of a point that failed
    /// [`Device::is_regular`].
    #[cold]
    #[inline(never)]
    fn singular_d(&self, ct: f64, terms: &DTerms) -> Result<()> {
        check_margin(SingularSet::Euler, ct)?;
        if terms.d == 0.0 {
            return Err(Error::Singular {
                set: SingularSet::InputTransform,
                value: 0.0,
                tolerance: SINGULAR_TOLERANCE,
            });
        }
        check_margin(SingularSet::InputTransform, terms.d / self.an_norm())
    }

    /// R = 1/D at a point with cos θ = `ct` and D's `terms`, after the checks of
    /// [`Device::check_d`]; R³ (R's partials up to second order are R² and R³ times D's) must
    /// be finite too, which fails only for a device far outside any physical range.
    #[inline(always)]
    pub(crate) fn checked_reciprocal(&self, ct: f64, terms: &DTerms) -> Result<f64> {
        self.check_d(ct, terms)?;
        let r = 1.0 / terms.d;
        if !(r * r * r).is_finite() {
            return Err(self.reciprocal_overflow(terms));
        }
        Ok(r)
    }

    /// The error of R = 1/D or its partials overflowing at a point that passed
    /// [`Device::check_d`].
    #[cold]
    pub(crate) fn reciprocal_overflow(&self, terms: &DTerms) -> Error {
        Error::non_finite("input transformation", [&terms.d, &self.an_norm()])
    }

    /// As [`Device::input_transform`] without the singularity checks; `None` only if D = 0
    /// exactly. For callers that have checked the margins themselves.
    pub fn input_transform_unchecked(&self, theta: f64, phi: f64) -> Option<InputTransform> {
        let (st, ct) = sincos(theta);
        let (sp, cp) = sincos(phi);
        let trig = [st, ct, sp, cp];
        let terms = self.d_terms::<false, _>(trig);
        if terms.d == 0.0 {
            return None;
        }
        let rec = Reciprocal::new(&terms, st, ct);
        Some(self.transform_from(&rec, theta, phi, trig))
    }

    /// [`DTerms`] at (sin θ, cos θ, sin φ, cos φ), of one point or (with [`Pair`]s) two.
    #[inline(always)]
    pub(crate) fn d_terms<const F: bool, T: Lanes>(&self, [st, ct, sp, cp]: [T; 4]) -> DTerms<T> {
        let an = self.an();
        let a = [an[0], an[1], an[2]].map(T::from);
        // g(φ) = a1 sφ + a2 cφ, h(φ) = g'(φ) = a1 cφ − a2 sφ, g'' = −g.
        let g = fma::<F, _>(a[0], sp, a[1] * cp);
        let h = fma::<F, _>(a[0], cp, -(a[1] * sp));
        let d = fma::<F, _>(ct, h, a[2] * st);
        DTerms {
            g,
            h,
            d,
            d_theta: fma::<F, _>(-st, h, a[2] * ct),
            d_phi: -ct * g,
        }
    }

    /// The input transformation from D and R's partials at (θ, φ), `trig` its sines and cosines.
    #[inline]
    fn transform_from(
        &self,
        rec: &Reciprocal,
        theta: f64,
        phi: f64,
        trig: [f64; 4],
    ) -> InputTransform {
        let (a3, c) = (self.an()[2], self.c());
        let t = &rec.terms;
        let (g, h) = (t.g, t.h);
        let [r, r_t, r_p, r_tt, r_tp, r_pp] = rec.r;
        // f11 = −g R; f12 = −a3 R; f13 = −c R.
        let f = [-g * r, -a3 * r, -c * r];
        let f_theta = [-g * r_t, -a3 * r_t, -c * r_t];
        let f_phi = [-h * r - g * r_p, -a3 * r_p, -c * r_p];
        let f_theta_theta = [-g * r_tt, -a3 * r_tt, -c * r_tt];
        let f_theta_phi = [-h * r_t - g * r_tp, -a3 * r_tp, -c * r_tp];
        let f_phi_phi = [g * r - 2.0 * h * r_p - g * r_pp, -a3 * r_pp, -c * r_pp];
        InputTransform {
            d: t.d,
            d_theta: t.d_theta,
            d_phi: t.d_phi,
            f,
            f_theta,
            f_phi,
            f_theta_theta,
            f_theta_phi,
            f_phi_phi,
            theta_phi: [theta, phi],
            sin_cos: trig,
        }
    }

    /// Rotor speeds (θ̇1, θ̇2, θ̇3) that produce u = (θ̇, φ̇, θ̇3) at (θ, φ) with H = 0:
    /// ψ̇ from eq. (7), ω0 from eq. (1), θ̇1, θ̇2 from the x0 and z0 rows of A ω0 + B θ̇r = 0.
    pub fn rotor_speeds(&self, theta: f64, phi: f64, u: &Vector3<f64>) -> Result<Vector3<f64>> {
        crate::validate::check_finite("rates", u.iter())?;
        let it = self.input_transform(theta, phi)?;
        let w = self.rotor_speeds_with(&it, theta, phi, u);
        Error::check_output("rotor speeds", w.iter(), u.iter())?;
        Ok(w)
    }

    /// [`Device::rotor_speeds`] with a precomputed input transformation (no checks). When
    /// `it` was computed at this (θ, φ), its sines and cosines are reused.
    #[inline]
    pub fn rotor_speeds_with(
        &self,
        it: &InputTransform,
        theta: f64,
        phi: f64,
        u: &Vector3<f64>,
    ) -> Vector3<f64> {
        let trig = if it.theta_phi == [theta, phi] {
            it.sin_cos
        } else {
            sincos2::<false>(theta, phi)
        };
        self.rotor_speeds_trig::<false>(it.psi_dot(u), &trig, u)
    }

    /// [`Device::rotor_speeds_with`] from ψ̇ and (sin θ, cos θ, sin φ, cos φ): ω0 = M (ψ̇, θ̇, φ̇)
    /// (eq. 1, written out without M's zeros) and the x0, z0 rows of −B⁻¹ A ω0.
    #[inline(always)]
    pub(crate) fn rotor_speeds_trig<const F: bool>(
        &self,
        psi_dot: f64,
        &[st, ct, sp, cp]: &[f64; 4],
        u: &Vector3<f64>,
    ) -> Vector3<f64> {
        let omega0 = [
            fma::<F, _>(ct * cp, psi_dot, sp * u[0]),
            fma::<F, _>(-ct * sp, psi_dot, cp * u[0]),
            fma::<F, _>(st, psi_dot, u[1]),
        ];
        let g = self.rotor_gain();
        let row = |i: usize| {
            fma::<F, _>(
                g[(i, 2)],
                omega0[2],
                fma::<F, _>(g[(i, 0)], omega0[0], g[(i, 1)] * omega0[1]),
            )
        };
        Vector3::new(row(0), row(1), u[2])
    }

    /// ∂(θ̇1, θ̇2)/∂ψ̇ of [`Device::rotor_speeds_trig`] at (sin θ, cos θ, sin φ, cos φ): the
    /// x0 and z0 rows of −B⁻¹ A times M e1 (eq. 1).
    #[inline(always)]
    pub(crate) fn psi_dot_rotor_speeds<const F: bool>(
        &self,
        &[st, ct, sp, cp]: &[f64; 4],
    ) -> [f64; 2] {
        let m = [ct * cp, -ct * sp, st];
        let g = self.rotor_gain();
        let row = |i: usize| {
            fma::<F, _>(
                g[(i, 2)],
                m[2],
                fma::<F, _>(g[(i, 0)], m[0], g[(i, 1)] * m[1]),
            )
        };
        [row(0), row(1)]
    }

    /// (ψ̇, θ̇, φ̇, θ̇3) from the rotor speeds through eq. (6) (the plant's right-hand side).
    pub fn posture_rates(
        &self,
        theta: f64,
        phi: f64,
        rotor_speeds: &Vector3<f64>,
    ) -> Result<nalgebra::Vector4<f64>> {
        crate::validate::check_finite("rotor speeds", rotor_speeds.iter())?;
        let q = self.fbar(theta, phi)? * rotor_speeds;
        Error::check_output("posture rates", q.iter(), rotor_speeds.iter())?;
        Ok(nalgebra::Vector4::new(q[0], q[1], q[2], rotor_speeds[2]))
    }

    /// First components of the Lie brackets of eq. (8)–(9) at (θ, φ):
    /// ([X1, X2], [X1, X3], [X2, X3]) = (∂f12/∂θ − ∂f11/∂φ, ∂f13/∂θ, ∂f13/∂φ).
    /// The system is controllable (hence flat) where one of them is non-zero.
    pub fn brackets(&self, theta: f64, phi: f64) -> Result<[f64; 3]> {
        let it = self.input_transform(theta, phi)?;
        Ok([it.f_theta[1] - it.f_phi[0], it.f_theta[2], it.f_phi[2]])
    }
}

/// θ and φ must be finite (a NaN would otherwise pass for a point on a singular set).
fn check_angles(theta: f64, phi: f64) -> Result<()> {
    for (what, value) in [("theta", theta), ("phi", phi)] {
        if !value.is_finite() {
            return Err(Error::InvalidParameter {
                what,
                value,
                reason: "must be a finite number",
            });
        }
    }
    Ok(())
}

/// M(θ, φ)⁻¹ in closed form (requires cos θ ≠ 0).
pub fn euler_rate_inverse(theta: f64, phi: f64) -> Matrix3<f64> {
    let (st, ct) = (sin(theta), cos(theta));
    let (sp, cp) = (sin(phi), cos(phi));
    Matrix3::new(
        cp / ct,
        -sp / ct,
        0.0,
        sp,
        cp,
        0.0,
        -st * cp / ct,
        st * sp / ct,
        1.0,
    )
}
