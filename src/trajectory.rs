//! Trajectory families (paper Sec. IV) and the exact evaluation of a planned trajectory.
//!
//! Each channel is a polynomial in normalised time τ = t/T ∈ [0, 1]:
//! x(τ) = h(τ) + (4τ(1 − τ))^r Σ_k c_k P_k(2τ − 1), where h is the Hermite polynomial that
//! meets the boundary data (value, rate and — for r = 3 — acceleration at both ends), P_k are
//! Legendre polynomials and c_k the free coefficients. With r = 3 this is the paper's
//! y_k = p_k1 + t³(t − t_f)³ p_k2 in a better-conditioned basis. Everything here is fixed-size
//! and allocation-free, so an embedded controller can evaluate a plan.

use nalgebra::{Vector2, Vector3, Vector4};

use crate::device::Device;
use crate::error::{Error, Result};
use crate::flatness::FlatJet;
use crate::kinematics::Margins;
use crate::sphere::{SphereFrame, SpherePoint};

/// Shortest maneuver duration the planner accepts (s): below it t² underflows the basis scale.
/// A plan image's duration is read within the same range.
pub const MIN_DURATION: f64 = 1e-3;
/// Longest maneuver duration the planner accepts (s).
pub const MAX_DURATION: f64 = 1e4;

/// Highest polynomial degree a channel may have.
pub const MAX_DEGREE: usize = 16;
/// Largest number of free coefficients per channel: the θ3 channel of the angles family
/// at the highest degree of p_k2 the planner accepts (10) has 13 (its basis has contact
/// order 2, so two more than the degree-10 p_k2's 11).
pub const MAX_FREE: usize = 13;

/// A polynomial in τ, power basis, degree ≤ [`MAX_DEGREE`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poly {
    pub coeffs: [f64; MAX_DEGREE + 1],
}

impl Default for Poly {
    fn default() -> Self {
        Poly {
            coeffs: [0.0; MAX_DEGREE + 1],
        }
    }
}

impl Poly {
    /// From low-order-first coefficients (at most MAX_DEGREE + 1 of them).
    pub fn from_slice(c: &[f64]) -> Self {
        let mut p = Poly::default();
        p.coeffs[..c.len()].copy_from_slice(c);
        p
    }

    /// Value and first two τ-derivatives at τ (Horner from the highest non-zero
    /// coefficient).
    #[inline]
    pub fn eval(&self, tau: f64) -> [f64; 3] {
        let c = &self.coeffs;
        let top = c.iter().rposition(|x| *x != 0.0).unwrap_or(0);
        let (mut p, mut d1, mut d2) = (0.0, 0.0, 0.0);
        for k in (0..=top).rev() {
            d2 = d2 * tau + 2.0 * d1;
            d1 = d1 * tau + p;
            p = p * tau + c[k];
        }
        [p, d1, d2]
    }

    /// The polynomial τ ↦ p(a + b τ): a time shift and scaling (for example the tail of a
    /// trajectory from τ = a, re-expressed on its own normalised time). Horner in polynomials.
    pub fn affine(&self, a: f64, b: f64) -> Poly {
        let x = Poly::from_slice(&[a, b]);
        self.coeffs.iter().rev().fold(Poly::default(), |acc, &c| {
            let mut next = acc.mul(&x);
            next.coeffs[0] += c;
            next
        })
    }

    fn mul(&self, other: &Poly) -> Poly {
        let mut out = Poly::default();
        for (i, a) in self.coeffs.iter().enumerate() {
            if *a == 0.0 {
                continue;
            }
            for (j, b) in other.coeffs.iter().enumerate() {
                if *b != 0.0 {
                    assert!(
                        i + j <= MAX_DEGREE,
                        "polynomial degree exceeds {MAX_DEGREE}"
                    );
                    out.coeffs[i + j] += a * b;
                }
            }
        }
        out
    }

    fn scaled_add(&self, k: f64, other: &Poly) -> Poly {
        let mut out = *self;
        for (o, b) in out.coeffs.iter_mut().zip(other.coeffs.iter()) {
            *o += k * b;
        }
        out
    }
}

/// Boundary data of one channel in physical time units: value, rate, acceleration at t = 0
/// and t = T. Accelerations are ignored for channels with r = 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Boundary {
    pub start: [f64; 3],
    pub end: [f64; 3],
}

/// The polynomial basis of one channel: Hermite part and free basis functions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChannelBasis {
    /// Contact order r: value, rate (and for r = 3 acceleration) fixed at both ends.
    pub order: usize,
    pub hermite: Poly,
    pub free: [Poly; MAX_FREE],
    pub n_free: usize,
}

impl ChannelBasis {
    /// Basis with contact order `r` (3: value, rate, acceleration fixed at both ends; 2: value
    /// and rate) and `n_free` free coefficients, for boundary data over a duration `duration`.
    pub fn new(boundary: &Boundary, r: usize, n_free: usize, duration: f64) -> Self {
        assert!((2..=3).contains(&r) && n_free <= MAX_FREE && 2 * r + n_free <= MAX_DEGREE + 1);
        let t = duration;
        let (s, e) = (boundary.start, boundary.end);
        let hermite = if r == 3 {
            let h = [
                Poly::from_slice(&[1.0, 0.0, 0.0, -10.0, 15.0, -6.0]),
                Poly::from_slice(&[0.0, 1.0, 0.0, -6.0, 8.0, -3.0]),
                Poly::from_slice(&[0.0, 0.0, 0.5, -1.5, 1.5, -0.5]),
                Poly::from_slice(&[0.0, 0.0, 0.0, 10.0, -15.0, 6.0]),
                Poly::from_slice(&[0.0, 0.0, 0.0, -4.0, 7.0, -3.0]),
                Poly::from_slice(&[0.0, 0.0, 0.0, 0.5, -1.0, 0.5]),
            ];
            let w = [s[0], s[1] * t, s[2] * t * t, e[0], e[1] * t, e[2] * t * t];
            h.iter()
                .zip(w.iter())
                .fold(Poly::default(), |acc, (p, k)| acc.scaled_add(*k, p))
        } else {
            let h = [
                Poly::from_slice(&[1.0, 0.0, -3.0, 2.0]),
                Poly::from_slice(&[0.0, 1.0, -2.0, 1.0]),
                Poly::from_slice(&[0.0, 0.0, 3.0, -2.0]),
                Poly::from_slice(&[0.0, 0.0, -1.0, 1.0]),
            ];
            let w = [s[0], s[1] * t, e[0], e[1] * t];
            h.iter()
                .zip(w.iter())
                .fold(Poly::default(), |acc, (p, k)| acc.scaled_add(*k, p))
        };
        let bump1 = Poly::from_slice(&[0.0, 4.0, -4.0]);
        let mut bump = Poly::from_slice(&[1.0]);
        for _ in 0..r {
            bump = bump.mul(&bump1);
        }
        // Shifted Legendre polynomials P_k(2τ − 1).
        let x = Poly::from_slice(&[-1.0, 2.0]);
        let mut free = [Poly::default(); MAX_FREE];
        let (mut prev, mut cur) = (Poly::default(), Poly::from_slice(&[1.0]));
        for (k, slot) in free.iter_mut().enumerate().take(n_free) {
            *slot = bump.mul(&cur);
            let kf = k as f64;
            // (k + 1) P_{k+1} = (2k + 1) x P_k − k P_{k−1}.
            let next = Poly::default()
                .scaled_add((2.0 * kf + 1.0) / (kf + 1.0), &x.mul(&cur))
                .scaled_add(-kf / (kf + 1.0), &prev);
            prev = cur;
            cur = next;
        }
        ChannelBasis {
            order: r,
            hermite,
            free,
            n_free,
        }
    }

    /// The channel polynomial for free coefficients `c` (length `n_free`).
    pub fn compose(&self, c: &[f64]) -> Poly {
        self.free[..self.n_free]
            .iter()
            .zip(c.iter())
            .fold(self.hermite, |acc, (p, k)| acc.scaled_add(*k, p))
    }
}

/// Which quantities the three polynomial channels describe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// The paper's family: the flat outputs y1 = θ, y2 = φ, y3 = ψ − f13 θ3 (eq. 11), mapped
    /// back through eq. (15)–(16).
    FlatOutputs,
    /// θ, φ and θ3 themselves, ψ by quadrature of eq. (7) (docs/theory.md §5: well conditioned).
    Angles,
    /// The polar angle χ and azimuth α of v = M(θ, φ) e1 around A n (see [`crate::sphere`];
    /// D = |A n| cos χ), and θ3; θ, φ follow from (χ, α), ψ by quadrature of eq. (7). α may
    /// wind around the axis: the paths of a tumble.
    Sphere,
}

impl Family {
    /// Every family, in the order of their names' documentation.
    pub const ALL: [Family; 3] = [Family::Angles, Family::FlatOutputs, Family::Sphere];

    /// "angles", "flat_outputs" or "sphere" (Python's and the scenario files' names).
    pub fn name(self) -> &'static str {
        match self {
            Family::Angles => "angles",
            Family::FlatOutputs => "flat_outputs",
            Family::Sphere => "sphere",
        }
    }

    /// The family of a name (the inverse of [`Family::name`]).
    pub fn from_name(name: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.name() == name)
    }

    /// ψ is integrated along the trajectory (not a channel of the family).
    pub fn psi_by_quadrature(self) -> bool {
        self != Family::FlatOutputs
    }
}

/// Panels of the ψ quadrature of a Sphere-family trajectory, and the most of any family: a
/// tumble turns ψ by tens of radians, which 64 panels resolve only to 1e-3 rad.
pub const PSI_PANELS: usize = 128;
/// Panels of the ψ quadrature of an Angles-family trajectory.
pub const ANGLES_PSI_PANELS: usize = 64;
/// Steps per panel over which a sphere-family trajectory continues φ.
const PHI_STEPS: usize = 16;

/// `x` moved by a multiple of 2π into [−π, π).
pub(crate) fn wrap_pi(x: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    x - libm::floor((x + PI) / TAU) * TAU
}

const GL_NODES: [f64; 8] = [
    -0.960_289_856_497_536_3,
    -0.796_666_477_413_626_7,
    -0.525_532_409_916_329,
    -0.183_434_642_495_649_8,
    0.183_434_642_495_649_8,
    0.525_532_409_916_329,
    0.796_666_477_413_626_7,
    0.960_289_856_497_536_3,
];
const GL_WEIGHTS: [f64; 8] = [
    0.101_228_536_290_376_3,
    0.222_381_034_453_374_5,
    0.313_706_645_877_887_3,
    0.362_683_783_378_362,
    0.362_683_783_378_362,
    0.313_706_645_877_887_3,
    0.222_381_034_453_374_5,
    0.101_228_536_290_376_3,
];

/// 8-point Gauss–Legendre nodes and weights mapped to [a, b].
pub fn gauss_legendre(a: f64, b: f64) -> impl Iterator<Item = (f64, f64)> {
    let (mid, half) = ((a + b) / 2.0, (b - a) / 2.0);
    GL_NODES
        .iter()
        .zip(GL_WEIGHTS.iter())
        .map(move |(x, w)| (mid + half * x, half * w))
}

/// One evaluated point of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryPoint {
    /// (ψ, θ, φ, θ3).
    pub posture: Vector4<f64>,
    /// (θ̇, φ̇, θ̇3).
    pub rates: Vector3<f64>,
    /// (θ̈, φ̈).
    pub accels: Vector2<f64>,
    /// ψ̇.
    pub psi_dot: f64,
    /// (θ̇1, θ̇2, θ̇3).
    pub rotor_speeds: Vector3<f64>,
    /// Flat outputs and their derivatives.
    pub flat: FlatJet,
    pub margins: Margins,
}

/// The motion at one time without ψ: angles θ, φ, θ3, rates (θ̇, φ̇, θ̇3), accelerations
/// (θ̈, φ̈), ψ̇, ḟ13, rotor speeds and margins (`psi` is set where it comes for free).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub theta: f64,
    pub phi: f64,
    pub theta3: f64,
    pub rates: Vector3<f64>,
    pub accels: Vector2<f64>,
    pub psi_dot: f64,
    pub f13_dot: f64,
    pub rotor_speeds: Vector3<f64>,
    pub margins: Margins,
    pub psi: Option<f64>,
}

/// A trajectory of the twin body: three channel polynomials over a duration, exact to
/// evaluate at any t (no tables). Fixed-size, `Copy`, no heap: what an embedded controller
/// needs from a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory {
    pub device: Device,
    pub family: Family,
    pub duration: f64,
    /// Polynomials in τ: (θ, φ, θ3) for [`Family::Angles`], (y1, y2, y3) for
    /// [`Family::FlatOutputs`], (χ, α, θ3) for [`Family::Sphere`].
    pub channels: [Poly; 3],
    /// ψ at the panel knots τ = k / [`Trajectory::psi_panels`] (Angles and Sphere; unused for
    /// FlatOutputs); the knots past the last panel repeat ψ(tf).
    pub psi_knots: [f64; PSI_PANELS + 1],
    /// φ at the panel knots, continued along the trajectory in 16 steps per panel (Sphere
    /// family: the map from (χ, α) gives φ modulo 2π; unused otherwise).
    pub phi_knots: [f64; PSI_PANELS + 1],
    /// The frame of the sphere coordinates (Sphere family).
    pub frame: SphereFrame,
}

impl Trajectory {
    /// A trajectory from its channels. For the Angles family ψ(0) = `psi0` and ψ is integrated
    /// over the panels once here.
    pub fn new(
        device: Device,
        family: Family,
        duration: f64,
        channels: [Poly; 3],
        psi0: f64,
    ) -> Result<Self> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::InvalidParameter {
                what: "trajectory duration",
                value: duration,
                reason: "must be positive and finite",
            });
        }
        crate::validate::check_finite("trajectory psi0", [psi0].iter())?;
        crate::validate::check_finite(
            "trajectory channel coefficient",
            channels.iter().flat_map(|c| c.coeffs.iter()),
        )?;
        let mut traj = Trajectory {
            device,
            family,
            duration,
            channels,
            psi_knots: [psi0; PSI_PANELS + 1],
            phi_knots: [0.0; PSI_PANELS + 1],
            frame: SphereFrame::of(&device),
        };
        if family == Family::Sphere {
            // φ continued from its principal value at the start, PHI_STEPS steps per panel:
            // near cos θ = 0 it turns fast, and a step of 90° or more means the path passes
            // next to the pole itself, which is refused.
            let mut phi = traj.sphere_point(0.0).phi;
            traj.phi_knots[0] = phi;
            let steps = (PSI_PANELS * PHI_STEPS) as f64;
            for k in 0..PSI_PANELS {
                for j in 1..=PHI_STEPS {
                    let tau = (k * PHI_STEPS + j) as f64 / steps;
                    let step = wrap_pi(traj.sphere_point(tau).phi - phi);
                    if step.is_nan() || step.abs() >= 0.5 * core::f64::consts::PI {
                        return Err(Error::InvalidParameter {
                            what: "sphere trajectory",
                            value: step,
                            reason: "phi turns by 90 deg or more within 1/2048 of the trajectory: the path passes next to cos(theta) = 0",
                        });
                    }
                    phi += step;
                }
                traj.phi_knots[k + 1] = phi;
            }
        }
        if family.psi_by_quadrature() {
            let n = traj.psi_panels();
            for k in 0..n {
                let a = k as f64 / n as f64;
                let b = (k + 1) as f64 / n as f64;
                traj.psi_knots[k + 1] = traj.psi_knots[k] + traj.psi_increment(a, b)?;
            }
            let end = traj.psi_knots[n];
            traj.psi_knots[n + 1..].fill(end);
            // A duration near the smallest floats makes the rates (value / T) overflow.
            Error::check_output("trajectory psi", traj.psi_knots.iter(), [&duration])?;
        }
        Ok(traj)
    }

    /// Panels of the ψ quadrature: [`PSI_PANELS`] for the Sphere family,
    /// [`ANGLES_PSI_PANELS`] otherwise.
    pub fn psi_panels(&self) -> usize {
        match self.family {
            Family::Sphere => PSI_PANELS,
            _ => ANGLES_PSI_PANELS,
        }
    }

    fn channel_jets(&self, tau: f64) -> [[f64; 3]; 3] {
        let t = self.duration;
        let mut out = [[0.0; 3]; 3];
        for (o, ch) in out.iter_mut().zip(self.channels.iter()) {
            let [p, d1, d2] = ch.eval(tau);
            *o = [p, d1 / t, d2 / (t * t)];
        }
        out
    }

    /// The sphere point (θ, φ and partials) of the (χ, α) channels at τ (Sphere family).
    fn sphere_point(&self, tau: f64) -> SpherePoint {
        self.frame
            .point(self.channels[0].eval(tau)[0], self.channels[1].eval(tau)[0])
    }

    /// Jets (value, d/dt, d²/dt²) of θ, φ and θ3 at τ (Angles and Sphere families; for
    /// Sphere, φ's value is the principal one).
    fn angle_jets(&self, tau: f64) -> [[f64; 3]; 3] {
        let [c0, c1, c2] = self.channel_jets(tau);
        if self.family != Family::Sphere {
            return [c0, c1, c2];
        }
        let [th, ph] = self.frame.point(c0[0], c1[0]).jets(c0, c1);
        [th, ph, c2]
    }

    /// ψ̇ at τ (Angles and Sphere families), through the input transformation of eq. (7).
    fn psi_dot_at(&self, tau: f64) -> Result<f64> {
        let [th, ph, t3] = self.angle_jets(tau);
        let it = self.device.input_transform(th[0], ph[0])?;
        Ok(it.psi_dot(&Vector3::new(th[1], ph[1], t3[1])))
    }

    /// ψ(tf) − ψ(0) by the same rule on `split` sub-panels of each panel (Angles and Sphere
    /// families): against `psi_knots`, a check that the panels resolve ψ̇.
    #[cfg(feature = "std")]
    pub(crate) fn psi_turn_on_subpanels(&self, split: usize) -> Result<f64> {
        let n = (self.psi_panels() * split) as f64;
        let mut turn = 0.0;
        for k in 0..self.psi_panels() * split {
            turn += self.psi_increment(k as f64 / n, (k + 1) as f64 / n)?;
        }
        Ok(turn)
    }

    fn psi_increment(&self, a: f64, b: f64) -> Result<f64> {
        let mut sum = 0.0;
        for (x, w) in gauss_legendre(a, b) {
            sum += w * self.psi_dot_at(x)?;
        }
        Ok(sum * self.duration)
    }

    /// ψ at time t (Angles family: knot value plus Gauss–Legendre on the partial panel).
    fn psi_at(&self, tau: f64) -> Result<f64> {
        let n = self.psi_panels();
        let k = ((tau * n as f64) as usize).min(n - 1);
        let a = k as f64 / n as f64;
        Ok(self.psi_knots[k] + self.psi_increment(a, tau)?)
    }

    /// Everything but ψ and the flat outputs at time t (cheaper: no quadrature), for checking
    /// constraints along the trajectory.
    pub fn motion(&self, t: f64) -> Result<Motion> {
        crate::validate::check_finite("t", [t].iter())?;
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let [c0, c1, c2] = self.channel_jets(tau);
        crate::validate::check_finite(
            "trajectory value",
            c0.iter().chain(c1.iter()).chain(c2.iter()),
        )?;
        let (theta, phi, theta3, rates, accels, psi) = match self.family {
            Family::Sphere => {
                let [th, ph, t3] = self.angle_jets(tau);
                crate::validate::check_finite("trajectory value", th.iter().chain(ph.iter()))?;
                // φ continued from the knot at the start of τ's panel, in steps no longer
                // than those of the knots.
                let k = ((tau * PSI_PANELS as f64) as usize).min(PSI_PANELS - 1);
                let from = k as f64 / PSI_PANELS as f64;
                let n = libm::ceil((tau - from) * (PSI_PANELS * PHI_STEPS) as f64).max(1.0);
                let mut phi = self.phi_knots[k];
                for j in 1..=n as usize {
                    let x = from + (tau - from) * j as f64 / n;
                    phi += wrap_pi(self.sphere_point(x).phi - phi);
                }
                (
                    th[0],
                    phi,
                    t3[0],
                    Vector3::new(th[1], ph[1], t3[1]),
                    Vector2::new(th[2], ph[2]),
                    None,
                )
            }
            Family::Angles => (
                c0[0],
                c1[0],
                c2[0],
                Vector3::new(c0[1], c1[1], c2[1]),
                Vector2::new(c0[2], c1[2]),
                None,
            ),
            Family::FlatOutputs => {
                let st = self.device.from_flat(&FlatJet {
                    y: Vector3::new(c0[0], c1[0], c2[0]),
                    yd: Vector3::new(c0[1], c1[1], c2[1]),
                    ydd: Vector3::new(c0[2], c1[2], c2[2]),
                })?;
                let q = st.posture;
                (q[1], q[2], q[3], st.rates, st.accels, Some(q[0]))
            }
        };
        let it = self.device.input_transform(theta, phi)?;
        Ok(Motion {
            theta,
            phi,
            theta3,
            rates,
            accels,
            psi_dot: it.psi_dot(&rates),
            f13_dot: it.f_dot(2, rates[0], rates[1]),
            rotor_speeds: self.device.rotor_speeds_with(&it, theta, phi, &rates),
            margins: Margins {
                cos_theta: crate::math::cos(theta),
                d: it.d / self.device.an_norm(),
                f13_dot: it.f13_dot_margin(rates[0], rates[1]),
            },
            psi,
        })
    }

    /// ḟ13 = (∂f13/∂θ) θ̇ + (∂f13/∂φ) φ̇ at time t (eq. 7; the flat map of eq. 15 needs it of
    /// one sign, docs/theory.md §4): [`Motion::f13_dot`] without the rest of the motion. For the
    /// Angles family it takes two channels and D with its gradient (f13 = −c/D, so
    /// ∇f13 = −c ∇(1/D)); with the same errors as [`Trajectory::motion`].
    pub fn f13_dot(&self, t: f64) -> Result<f64> {
        if self.family != Family::Angles {
            return Ok(self.motion(t)?.f13_dot);
        }
        crate::validate::check_finite("t", [t].iter())?;
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let [th, th_d, _] = self.channels[0].eval(tau);
        let [ph, ph_d, _] = self.channels[1].eval(tau);
        let (th_d, ph_d) = (th_d / self.duration, ph_d / self.duration);
        crate::validate::check_finite("trajectory value", [th, ph, th_d, ph_d].iter())?;
        let (st, ct) = crate::math::sincos(th);
        let (sp, cp) = crate::math::sincos(ph);
        let terms = self.device.d_terms::<false, _>([st, ct, sp, cp]);
        let r = self.device.checked_reciprocal(ct, &terms)?;
        // ∇(1/D) = −∇D/D², so ḟ13 = c (∇D·(θ̇, φ̇))/D².
        let f13_dot = self.device.c() * r * r * (terms.d_theta * th_d + terms.d_phi * ph_d);
        if !f13_dot.is_finite() {
            return Err(self.device.reciprocal_overflow(&terms));
        }
        Ok(f13_dot)
    }

    /// Everything at time t ∈ [0, T]: posture, rates, rotor speeds, flat outputs. Fails if
    /// the trajectory is on a singular set there.
    pub fn eval(&self, t: f64) -> Result<TrajectoryPoint> {
        let m = self.motion(t)?;
        let psi = match m.psi {
            Some(psi) => psi,
            None => self.psi_at((t / self.duration).clamp(0.0, 1.0))?,
        };
        let posture = Vector4::new(psi, m.theta, m.phi, m.theta3);
        let flat = match self.family {
            // At rest ḟ13 = 0: the forward map holds there, its inverse does not.
            Family::Angles | Family::Sphere => self
                .device
                .to_flat_unchecked(&posture, &m.rates, &m.accels)?,
            Family::FlatOutputs => {
                let [c0, c1, c2] = self.channel_jets((t / self.duration).clamp(0.0, 1.0));
                FlatJet {
                    y: Vector3::new(c0[0], c1[0], c2[0]),
                    yd: Vector3::new(c0[1], c1[1], c2[1]),
                    ydd: Vector3::new(c0[2], c1[2], c2[2]),
                }
            }
        };
        Ok(TrajectoryPoint {
            posture,
            rates: m.rates,
            accels: m.accels,
            psi_dot: m.psi_dot,
            rotor_speeds: m.rotor_speeds,
            flat,
            margins: m.margins,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ḟ13 shortcut against the full motion, on both families.
    #[test]
    fn f13_dot_matches_the_motion() {
        let dev = Device::paper_laptop();
        let poly = |c: &[f64]| Poly::from_slice(c);
        for family in [Family::Angles, Family::FlatOutputs, Family::Sphere] {
            let channels = match family {
                Family::Sphere => [
                    poly(&[1.45, 0.05, -0.02]),
                    poly(&[0.3, -0.8, 0.4, 0.1]),
                    poly(&[0.3, 0.6, -0.2]),
                ],
                Family::Angles => [
                    poly(&[0.5, -0.3, 0.2, 0.1]),
                    poly(&[-0.2, 0.4, -0.1]),
                    poly(&[0.3, 0.6, -0.2]),
                ],
                Family::FlatOutputs => [
                    poly(&[0.5, -0.3, 0.2, 0.1]),
                    poly(&[-0.2, 0.4, -0.1]),
                    poly(&[0.1, -0.05, 0.02, 0.01]),
                ],
            };
            let traj = Trajectory::new(dev, family, 0.8, channels, 0.0).unwrap();
            for k in 0..=20 {
                let t = 0.04 * f64::from(k);
                let want = traj.motion(t).unwrap().f13_dot;
                let got = traj.f13_dot(t).unwrap();
                assert!(
                    (got - want).abs() <= 1e-13 * (1.0 + want.abs()),
                    "{family:?} t {t}: {got} vs {want}"
                );
            }
        }
    }

    /// A sphere-family trajectory whose azimuth winds once around the axis: θ, φ rates and
    /// accelerations against central differences of the values (φ continued along the
    /// trajectory), ψ(tf) of the 64-panel quadrature against a 4096-panel reference, and D
    /// against |A n| cos χ.
    #[test]
    fn sphere_family_rates_follow_the_values() {
        let dev = Device::paper_laptop();
        let tau = core::f64::consts::TAU;
        let channels = [
            Poly::from_slice(&[1.40, 0.06, -0.02]),
            Poly::from_slice(&[0.2, tau + 0.3, -0.3]),
            Poly::from_slice(&[0.3, 0.6, -0.2]),
        ];
        let traj = Trajectory::new(dev, Family::Sphere, 0.8, channels, 0.1).unwrap();
        let h = 1e-5;
        let mut phi_range = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 1..40 {
            let t = 0.02 * f64::from(k);
            let (a, m, b) = (
                traj.motion(t - h).unwrap(),
                traj.motion(t).unwrap(),
                traj.motion(t + h).unwrap(),
            );
            phi_range = (phi_range.0.min(m.phi), phi_range.1.max(m.phi));
            for (i, (lo, mid, hi)) in [(a.theta, m.theta, b.theta), (a.phi, m.phi, b.phi)]
                .into_iter()
                .enumerate()
            {
                let rate = (hi - lo) / (2.0 * h);
                let accel = (hi - 2.0 * mid + lo) / (h * h);
                assert!(
                    (rate - m.rates[i]).abs() < 1e-6 * (1.0 + rate.abs()),
                    "t {t} rate {i}: {rate} vs {}",
                    m.rates[i]
                );
                assert!(
                    (accel - m.accels[i]).abs() < 1e-3 * (1.0 + accel.abs()),
                    "t {t} accel {i}: {accel} vs {}",
                    m.accels[i]
                );
            }
            let chi = traj.channels[0].eval(t / 0.8)[0];
            let d = dev.d(m.theta, m.phi);
            assert!((d - dev.an_norm() * chi.cos()).abs() < 1e-15, "{d}");
        }
        // The winding shows in φ: it sweeps through 2.5 rad and more without a jump (the
        // difference quotients above would catch one).
        assert!(phi_range.1 - phi_range.0 > 2.5, "{phi_range:?}");
        let fine = 4096;
        let mut psi = 0.1;
        for k in 0..fine {
            let (a, b) = (k as f64 / fine as f64, (k + 1) as f64 / fine as f64);
            for (x, w) in gauss_legendre(a, b) {
                psi += w * 0.8 * traj.psi_dot_at(x).unwrap();
            }
        }
        let got = traj.eval(0.8).unwrap().posture[0];
        assert!((got - psi).abs() < 1e-10, "{got} vs {psi}");
    }

    /// ψ(tf) on the panels against the same rule on sub-panels: they agree on a smooth path
    /// and disagree where the panels do not resolve ψ̇ (three windings close to the pole of
    /// the Euler angles, where φ spins fast), and the finer rule is then the nearer to a
    /// 4096-panel reference.
    #[test]
    fn subpanels_show_whether_the_panels_resolve_psi() {
        let dev = Device::paper_laptop();
        let reference = |traj: &Trajectory| {
            let n = 4096;
            let mut turn = 0.0;
            for k in 0..n {
                turn += traj
                    .psi_increment(k as f64 / n as f64, (k + 1) as f64 / n as f64)
                    .unwrap();
            }
            turn
        };
        let smooth = Trajectory::new(
            dev,
            Family::Sphere,
            0.8,
            [
                Poly::from_slice(&[1.40, 0.06, -0.02]),
                Poly::from_slice(&[0.2, core::f64::consts::TAU + 0.3, -0.3]),
                Poly::from_slice(&[0.3, 0.6, -0.2]),
            ],
            0.0,
        )
        .unwrap();
        let coarse = smooth.psi_knots[PSI_PANELS] - smooth.psi_knots[0];
        let fine = smooth.psi_turn_on_subpanels(2).unwrap();
        assert!((fine - coarse).abs() < 1e-10, "{coarse} vs {fine}");
        // χ a little off the pole's polar angle, α three turns round.
        let pole = SphereFrame::of(&dev).axis[2].acos();
        let violent = Trajectory::new(
            dev,
            Family::Sphere,
            0.8,
            [
                Poly::from_slice(&[pole + 0.04, 0.001]),
                Poly::from_slice(&[0.2, 3.0 * core::f64::consts::TAU]),
                Poly::from_slice(&[0.3]),
            ],
            0.0,
        )
        .unwrap();
        let coarse = violent.psi_knots[PSI_PANELS] - violent.psi_knots[0];
        let fine = violent.psi_turn_on_subpanels(2).unwrap();
        let truth = reference(&violent);
        assert!((fine - coarse).abs() > 1e-6, "{coarse} vs {fine}");
        assert!(
            (fine - truth).abs() < (coarse - truth).abs(),
            "{coarse} {fine} {truth}"
        );
    }

    /// p(a + bτ) by composition against direct evaluation, values and both derivatives
    /// (chain rule: d/dτ = b d/dx).
    #[test]
    fn affine_composition_matches_direct_evaluation() {
        let p = Poly::from_slice(&[0.3, -1.0, 2.5, 0.7, -4.0, 1.5, 0.25, -0.125, 3.0, -2.0, 0.5]);
        let (a, b) = (0.25, 0.6);
        let q = p.affine(a, b);
        for k in 0..=20 {
            let tau = k as f64 / 20.0;
            let direct = p.eval(a + b * tau);
            let composed = q.eval(tau);
            for (d, (x, y)) in direct.iter().zip(composed).enumerate() {
                let expected = x * b.powi(d as i32);
                assert!(
                    (expected - y).abs() < 1e-12 * (1.0 + expected.abs()),
                    "{d}: {expected} vs {y}"
                );
            }
        }
    }
}
