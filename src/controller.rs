//! The paper's flat-output controller (Sec. V, eq. 17–18) as a sampled-data loop.
//!
//! The controller runs the prolonged system of eq. (10): its states are u = (u1, u2) = (θ̇, φ̇),
//! integrated from w = (θ̈, φ̈). The control law at a time t, posture q = (ψ, θ, φ, θ3) and u:
//!
//! 1. y = (θ, φ, ψ − f13 θ3) (eq. 11) and ẏ = (u1, u2, f11 u1 + f12 u2 − ḟ13 θ3) (eq. 13);
//! 2. e = y_d − y, ė = ẏ_d − ẏ, v = ÿ_d + Kv ė + Kp e (eq. 18, per output);
//! 3. w1 = v1, w2 = v2, u3 = (v3 − λ1 w1 − λ2 w2 − λ4)/λ3 (eq. 17 with eq. 14);
//! 4. rotor speeds from (θ̇, φ̇, θ̇3) = (u1, u2, u3) through the input transformation (eq. 7
//!    and H = 0).
//!
//! # Sampled data
//!
//! The plant holds the rotor speeds over a sample of length T (zero-order hold). Evaluating
//! the law only at the sample instant t_k makes the loop a first-order approximation of the
//! continuous one: with the paper's gains that leaves errors of order T·(jerk of the
//! reference)/Kp, which the hinge, with its tiny authority λ3, turns into large θ3 excursions.
//! [`Controller::step`] therefore holds the law's value at the middle of the interval (the
//! explicit midpoint rule on the closed loop, second order in T), with one evaluation of the
//! law per sample, there:
//!
//! 1. at the sample (t_k, q_k, u_k), q_k measured: e_k, ė_k (eq. 11, 13, 18) and λ3 (eq. 14),
//!    which the command reports, and w_k = (v1, v2) (eq. 17–18), which needs only y1 = θ,
//!    y2 = φ and u_k;
//! 2. the state is predicted to t_m = t_k + T/2: u_m = u_k + w_k T/2 and
//!    q_m = q_k + (ψ̇, u1, u2, ũ3) T/2, ψ̇ = f11 u1 + f12 u2 + f13 ũ3 (eq. 7 at q_k), where ũ3
//!    is the hinge rate of the previous command (after its saturation scale);
//! 3. the law at (t_m, q_m, u_m) gives w_m, u3_m;
//! 4. the command realises (u_m, u3_m) at (θ_m, φ_m), and u_{k+1} = u_k + w_m T.
//!
//! Of the midpoint state only ψ_m and θ3_m need a hinge rate at t_k. The law's own, u3_k,
//! would take the decoupling (eq. 14, 17) at the sample as well, in series with the
//! midpoint's. ũ3 is the law's value at the previous midpoint t_k − T/2, so (away from the
//! switches of the λ3 policy) it differs from u3_k by O(T): q_m is still predicted to O(T²),
//! and the loop stays second order in T. A step without a previous command to go by — a new
//! controller's first, and the first after [`Controller::set_rates`] (a new run) or
//! [`Controller::set_reference`] (the last command followed another reference) — takes
//! ũ3 = u3_k from the law at the sample, λ3 policy included: that step is the explicit
//! midpoint rule with two evaluations of the law. A step that fails leaves ũ3 as it was, with
//! the rest of the state. With `hinge_feedforward` the midpoint law feeds back only θ and φ,
//! and ũ3 does not reach the command.
//!
//! # Policies
//!
//! *Decoupling near λ3 = 0 (ḟ13 → 0, eq. 14).* The hinge rate u3 = (…)/λ3 grows without
//! bound as λ3 → 0. Two rules keep it finite wherever the law gives u3 (at the midpoint, and
//! at the sample of a step without a previous command); [`Flags`] report what they did to the
//! command (the midpoint's):
//! - when the normalised margin |ḟ13|/(|∇f13| |u|) is below [`SINGULAR_TOLERANCE`] (this
//!   includes u = 0) or the quotient is not finite, the y3 channel is not controllable at this
//!   instant: u3 = 0 (the hinge is held) and `decoupling_singular` is set;
//! - otherwise, when |u3| exceeds `hinge_rate_limit`, u3 is clipped to ±`hinge_rate_limit`
//!   (sign kept) and `hinge_limited` is set.
//!
//! *Command saturation.* With `speed_limits` set, a rotor-speed command vector that exceeds a
//! limit is scaled down as a whole, θ̇r ← α θ̇r with the largest α ≤ 1 that meets every limit.
//! Because the map (θ̇, φ̇, θ̇3) → θ̇r is linear at a posture and the system is driftless, this
//! is a slowdown along the same direction of motion. `saturated` is set, the applied rates are
//! α (u_m, u3_m), and the integrator is back-calculated from what was applied (anti-windup):
//! u_{k+1} = u_k + w_m T − (1 − α) u_m.
//!
//! Leaving the regular set (cos θ = 0 or D = 0), a non-finite measurement or reference is a
//! typed [`Error`]; the controller's state is then left unchanged. Of several, the step
//! reports the first in this order: the measured posture, the reference at the sample (its
//! own error, then a non-finite value), the sample's regular set, with `hinge_feedforward`
//! on a run's first step the flat inverse there, the same three at the midpoint, then a
//! command that overflowed. A step tests all of these at once, at its end, and looks for the
//! first only when one failed.

use nalgebra::{Vector2, Vector3, Vector4};

use crate::device::Device;
use crate::error::{Error, Result};
use crate::flatness::FlatJet;
use crate::kinematics::{DTerms, SINGULAR_TOLERANCE};
use crate::math::{fma, sincos2, sincos_step2, Pair};
use crate::trajectory::Trajectory;
use crate::validate::{all_finite, check_all_finite, check_finite, positive};

/// A desired trajectory of the flat outputs: y_d, ẏ_d, ÿ_d at time t (eq. 11).
///
/// Any `Fn(f64) -> Result<FlatJet>` is a reference; a planner's plan implements the trait.
/// A sample at t evaluates the reference at t and at t + T/2 (T the sample time), so a run
/// up to t_end needs the reference on [t0, t_end + T/2].
pub trait Reference {
    /// The desired flat outputs and their first two derivatives at `t` (s).
    fn jet(&self, t: f64) -> Result<FlatJet>;

    /// [`Reference::jet`] and, where the reference knows it, its hinge rate θ̇3 at `t`.
    /// The hinge feedforward ([`ControllerConfig::hinge_feedforward`]) flies it as given;
    /// without it, the rate is recovered from the jet through the flat inverse (eq. 15–16),
    /// which divides by ḟ13 and so fails where a plan is at rest. A planned trajectory knows
    /// it; the default knows nothing.
    fn jet_with_hinge_rate(&self, t: f64) -> Result<(FlatJet, Option<f64>)> {
        Ok((self.jet(t)?, None))
    }

    /// The reference posture (ψ, θ, φ, θ3) at `t`, where the reference knows it (a planned
    /// trajectory does); otherwise the flat inverse (eq. 15–16) of its jet, which fails
    /// where ḟ13 = 0 and loses accuracy near there.
    fn posture(&self, t: f64, device: &Device) -> Result<Vector4<f64>> {
        Ok(device.from_flat(&self.jet(t)?)?.posture)
    }
}

impl<F: Fn(f64) -> Result<FlatJet>> Reference for F {
    fn jet(&self, t: f64) -> Result<FlatJet> {
        self(t)
    }
}

/// A planned trajectory is a reference: its flat outputs at t (eq. 11). Outside [0, T]
/// [`Trajectory::eval`] holds the end points.
impl Reference for Trajectory {
    fn jet(&self, t: f64) -> Result<FlatJet> {
        Ok(self.eval(t)?.flat)
    }

    fn jet_with_hinge_rate(&self, t: f64) -> Result<(FlatJet, Option<f64>)> {
        self.eval(t).map(|p| (p.flat, Some(p.rates[2])))
    }

    fn posture(&self, t: f64, _device: &Device) -> Result<Vector4<f64>> {
        Ok(self.eval(t)?.posture)
    }
}

/// A borrowed trajectory is the same reference, method for method: an embedded loop keeps
/// one plan in place and flies the plan's own hinge rate, as a tracker holding the
/// trajectory does. (A blanket impl for every `&R` would overlap the one for closures.)
impl Reference for &Trajectory {
    fn jet(&self, t: f64) -> Result<FlatJet> {
        Trajectory::jet(self, t)
    }

    fn jet_with_hinge_rate(&self, t: f64) -> Result<(FlatJet, Option<f64>)> {
        Trajectory::jet_with_hinge_rate(self, t)
    }

    fn posture(&self, t: f64, device: &Device) -> Result<Vector4<f64>> {
        Trajectory::posture(self, t, device)
    }
}

/// Gains, rate and limits of the controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Kp per flat output (eq. 18). Default 400 (paper).
    pub kp: Vector3<f64>,
    /// Kv per flat output (eq. 18). Default 40 (paper).
    pub kv: Vector3<f64>,
    /// Sample time T (s). Default 1e-3 (1 kHz).
    pub sample_time: f64,
    /// Bound on |u3| = |θ̇3| from the decoupling (rad/s), the λ3 → 0 policy. Default 60 (the
    /// paper's speed limit).
    pub hinge_rate_limit: f64,
    /// Limits on |θ̇1|, |θ̇2|, |θ̇3| commands (rad/s), `None` = unlimited. Default unlimited.
    pub speed_limits: [Option<f64>; 3],
    /// `false` (default, the paper): θ̇3 from the third row of eq. (17), which corrects the
    /// y3 error through λ3 = −ḟ13. `true`: θ̇3 is the reference's own hinge rate (from the
    /// flat inverse of the reference jet) and only y1 = θ, y2 = φ are fed back; ψ and θ3
    /// are then corrected by replanning (see `replan`), not through a small λ3.
    pub hinge_feedforward: bool,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            kp: Vector3::repeat(400.0),
            kv: Vector3::repeat(40.0),
            sample_time: 1e-3,
            hinge_rate_limit: 60.0,
            speed_limits: [None; 3],
            hinge_feedforward: false,
        }
    }
}

/// Largest gain [`ControllerConfig`] accepts. Far beyond any useful value (the paper's are
/// 40 and 400), it keeps Kp e and Kv ė from overflowing.
pub const MAX_GAIN: f64 = 1e9;

impl ControllerConfig {
    /// Check every field: gains in (0, [`MAX_GAIN`]], positive finite sample time, hinge rate
    /// limit and speed limits.
    pub fn validate(&self) -> Result<()> {
        for (what, gains) in [("kp", &self.kp), ("kv", &self.kv)] {
            for &k in gains.iter() {
                positive(what, k)?;
                if k > MAX_GAIN {
                    return Err(Error::InvalidParameter {
                        what,
                        value: k,
                        reason: "controller gain must be at most 1e9",
                    });
                }
            }
        }
        positive("sample_time", self.sample_time)?;
        positive("hinge_rate_limit", self.hinge_rate_limit)?;
        for l in self.speed_limits.iter().flatten() {
            positive("speed_limit", *l)?;
        }
        Ok(())
    }
}

/// What the controller did to a command beyond the plain control law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Flags {
    /// Rotor-speed commands were scaled down to meet `speed_limits`.
    pub saturated: bool,
    /// u3 from the decoupling exceeded `hinge_rate_limit` and was clipped.
    pub hinge_limited: bool,
    /// λ3 ≈ 0 (ḟ13 on the singular set): u3 was set to 0.
    pub decoupling_singular: bool,
}

impl Flags {
    /// True if any policy acted.
    pub fn any(&self) -> bool {
        self.saturated || self.hinge_limited || self.decoupling_singular
    }
}

/// One sample's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Rotor-speed commands (θ̇1, θ̇2, θ̇3), rad/s, to hold until the next sample.
    pub rotor_speeds: Vector3<f64>,
    /// The rates (θ̇, φ̇, θ̇3) these commands give on the controller's model.
    pub rates: Vector3<f64>,
    /// e = y_d − y (eq. 18).
    pub flat_error: Vector3<f64>,
    /// ė = ẏ_d − ẏ.
    pub flat_error_rate: Vector3<f64>,
    /// λ3 = −ḟ13 at this sample (eq. 14).
    pub lambda3: f64,
    /// Saturation scale α (1 when no limit was hit).
    pub scale: f64,
    pub flags: Flags,
}

/// The flat-output controller of eq. (17)–(18) on a model device, tracking a [`Reference`].
#[derive(Clone, Debug)]
pub struct Controller<R> {
    device: Device,
    reference: R,
    config: ControllerConfig,
    /// Prolongation states (u1, u2) = (θ̇, φ̇) (eq. 10).
    u: Vector2<f64>,
    /// The hinge rate θ̇3 of the last command (after the saturation scale), which predicts θ3
    /// over the first half of the next sample; `None` before a run's first command.
    held_hinge_rate: Option<f64>,
}

impl<R: Reference> Controller<R> {
    /// A controller on the model `device`, starting at time `t0` with its integrator states
    /// set to the reference rates (ẏ_d1, ẏ_d2)(t0).
    pub fn new(device: Device, reference: R, config: ControllerConfig, t0: f64) -> Result<Self> {
        config.validate()?;
        let jet = reference.jet(t0)?;
        check_finite("reference", jet.yd.iter())?;
        Ok(Controller {
            device,
            reference,
            config,
            u: jet.yd.xy(),
            held_hinge_rate: None,
        })
    }

    /// The model device.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Replace the model device (for example with one whose kinematics were identified in
    /// flight, [`Device::with_kinematics`]); the integrator states and the held hinge rate
    /// are kept.
    pub fn set_device(&mut self, device: Device) {
        self.device = device;
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The reference being tracked.
    pub fn reference(&self) -> &R {
        &self.reference
    }

    /// Replace the reference (for example with a new plan); the integrator states are kept.
    /// The next step predicts its midpoint as a run's first step does (see the module
    /// documentation): the last command followed the old reference's law.
    pub fn set_reference(&mut self, reference: R) {
        self.reference = reference;
        self.held_hinge_rate = None;
    }

    /// The integrator states (u1, u2) = (θ̇, φ̇) of eq. (10).
    pub fn rates(&self) -> Vector2<f64> {
        self.u
    }

    /// Set the integrator states (u1, u2), for example to start a new run: the next step is
    /// then a run's first (see the module documentation).
    pub fn set_rates(&mut self, u: Vector2<f64>) {
        self.u = u;
        self.held_hinge_rate = None;
    }

    /// One sample at time `t` with measured posture (ψ, θ, φ, θ3): the rotor-speed commands
    /// to hold until the next sample. See the module documentation for the law, the
    /// midpoint hold and the policies.
    ///
    /// On x86-64 with `std`, a CPU with FMA (and AVX2) runs a build of the step compiled for
    /// it, whose sums of products are fused multiply–adds (one rounding each instead of two):
    /// the step is bound by floating-point throughput, and this build ran about a fifth
    /// faster on the bench machine (README). Its results differ from the baseline build's by rounding (at most 1e-11 of a
    /// command's size, tested). Built for a CPU with FMA (`-C target-cpu`), the step is the
    /// fused one everywhere.
    #[inline]
    pub fn step(&mut self, t: f64, measured: &Vector4<f64>) -> Result<Command> {
        #[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
        if crate::cpu::fused() {
            // SAFETY: the CPU has every feature `step_fused` is compiled with (`cpu::fused`).
            return unsafe { self.step_fused(t, measured) };
        }
        self.step_with::<{ crate::cpu::COMPILED_FUSED }>(t, measured)
    }

    /// [`Controller::step`] with every product and sum rounded on its own, as written, on
    /// every target and CPU (the baseline build, never the fused one): with the same inputs,
    /// the same bits on any IEEE 754 machine, since the step's functions are libm's. For loops
    /// that are compared across machines: the firmware example against the host, the C
    /// interface (see [`crate::flight`]).
    #[inline]
    pub fn step_unfused(&mut self, t: f64, measured: &Vector4<f64>) -> Result<Command> {
        self.step_with::<false>(t, measured)
    }

    /// [`Controller::step`] compiled with FMA, its sums of products fused.
    #[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
    #[target_feature(enable = "avx,avx2,fma")]
    pub(crate) fn step_fused(&mut self, t: f64, measured: &Vector4<f64>) -> Result<Command> {
        self.step_with::<true>(t, measured)
    }

    /// [`Controller::step`], its sums of products fused when `F` (see [`fma`]).
    #[inline(always)]
    pub(crate) fn step_with<const F: bool>(
        &mut self,
        t: f64,
        measured: &Vector4<f64>,
    ) -> Result<Command> {
        let half = 0.5 * self.config.sample_time;
        // The reference's jets depend on t alone: evaluated first, a call into the reference
        // has few values live across it. The step's inputs are checked together, at its end.
        let ref_result = self.reference.jet_with_hinge_rate(t);
        let ref_m_result = self.reference.jet_with_hinge_rate(t + half);
        let hinge = [&ref_result, &ref_m_result].map(|r| r.as_ref().ok().and_then(|r| r.1));
        let jet_result = ref_result.map(|r| r.0);
        let jet_m_result = ref_m_result.map(|r| r.0);
        let (jet, jet_m) = match (&jet_result, &jet_m_result) {
            (Ok(jet), Ok(jet_m)) => (jet, jet_m),
            _ => self.check_inputs(measured, &jet_result, &jet_m_result, hinge)?,
        };
        let u = self.u;
        let (psi, theta, phi, theta3) = (measured[0], measured[1], measured[2], measured[3]);
        let (theta_m, phi_m) = (fma::<F, _>(u[0], half, theta), fma::<F, _>(u[1], half, phi));
        // The law for y1 = θ and y2 = φ needs neither the input transformation nor the hinge:
        // at the sample it gives the midpoint's u, at the midpoint its w.
        let [e12, ed12, w] = self.planar::<F>(jet, Pair::new(theta, phi), Pair::new(u[0], u[1]));
        let [u_m1, u_m2] = fma::<F, _>(w, Pair::from(half), Pair::new(u[0], u[1])).lanes();
        let [.., w_m] = self.planar::<F>(jet_m, Pair::new(theta_m, phi_m), Pair::new(u_m1, u_m2));
        // θ and φ at the midpoint need only u, so its sines and cosines, D, 1/D and their
        // partials are computed first: the chain to the command starts at the measurement.
        // D's terms, R and the rates of the outputs follow at the sample and at the midpoint
        // at once (the two lanes of each Pair).
        let (trig, trig_m) = sines_and_cosines::<F>(measured, &u, half);
        let both = |i: usize| Pair::new(trig[i], trig_m[i]);
        let terms2 = self
            .device
            .d_terms::<F, _>([both(0), both(1), both(2), both(3)]);
        let [terms, terms_m] = terms2.lanes();
        let regular = self.device.are_regular(both(1), &terms2);
        let rates2 = self.outputs::<F>(&terms2, Pair::new(u[0], u_m1), Pair::new(u[1], u_m2));
        // y3 and its rate and error, and v3, at the sample and the midpoint, from ψ and θ3
        // there (eq. 11, 13, 18).
        let (kp, kv) = (&self.config.kp, &self.config.kv);
        let third = |psi: Pair, theta3: Pair| {
            let (r, c) = (rates2.r, Pair::from(rates2.c));
            let e = Pair::new(jet.y[2], jet_m.y[2]) - fma::<F, _>(c * r, theta3, psi);
            let ed = Pair::new(jet.yd[2], jet_m.yd[2])
                - fma::<F, _>(-r, rates2.gu, rates2.lambda3 * theta3);
            let v = fma::<F, _>(
                Pair::from(kp[2]),
                e,
                fma::<F, _>(Pair::from(kv[2]), ed, Pair::new(jet.ydd[2], jet_m.ydd[2])),
            );
            [e, ed, v]
        };
        let [at_sample, _] = rates2.lanes();
        let w_pair = w;
        let w = w.lanes();
        // The hinge rate over the first half of the sample: the last command's, or on a
        // run's first step the law's at the sample (its flags do not reach the command),
        // which needs v3 there: the sample's lane of `third` needs only the sample's ψ, θ3.
        let (u3, first_ok) = match self.held_hinge_rate {
            Some(u3) => (u3, true),
            None => {
                let v3 = third(Pair::from(psi), Pair::from(theta3))[2].lanes()[0];
                let out = Outputs {
                    v: Vector3::new(w[0], w[1], v3),
                    ..at_sample
                };
                match self.hinge_rate::<F>(jet, hinge[0], theta3, &u, trig, &terms, &out) {
                    Ok((u3, _)) => (u3, true),
                    Err(_) => (0.0, false),
                }
            }
        };
        let theta3_m = fma::<F, _>(u3, half, theta3);
        let psi_m = fma::<F, _>(at_sample.psi_dot::<F>(u3), half, psi);
        let [e3, ed3, v3_pair] = third(Pair::new(psi, psi_m), Pair::new(theta3, theta3_m));
        let (e3, ed3, v3) = (e3.lanes()[0], ed3.lanes()[0], v3_pair.lanes());
        let [_, mid] = rates2.lanes();
        let w_m_pair = w_m;
        let w_m = w_m.lanes();
        let mid = Outputs {
            v: Vector3::new(w_m[0], w_m[1], v3[1]),
            ..mid
        };
        let u_m = Vector2::new(u_m1, u_m2);
        let (u3_m, mut flags, mid_ok) =
            match self.hinge_rate::<F>(jet_m, hinge[1], theta3_m, &u_m, trig_m, &terms_m, &mid) {
                Ok((u3_m, flags)) => (u3_m, flags, true),
                Err(_) => (0.0, Flags::default(), false),
            };
        let mut rates = Vector3::new(u_m[0], u_m[1], u3_m);
        // The rotor speeds are affine in u3 (through ψ̇ = −R (g θ̇ + a3 φ̇) − R c u3, eq. 7):
        // the rest is formed while u3 is computed.
        let speeds_0 = self.device.rotor_speeds_trig::<F>(
            mid.psi_dot::<F>(0.0),
            &trig_m,
            &Vector3::new(u_m[0], u_m[1], 0.0),
        );
        let per_psi_dot = self.device.psi_dot_rotor_speeds::<F>(&trig_m);
        let psi_dot_u3 = -mid.r * mid.c * u3_m;
        let mut speeds = Vector3::new(
            fma::<F, _>(per_psi_dot[0], psi_dot_u3, speeds_0[0]),
            fma::<F, _>(per_psi_dot[1], psi_dot_u3, speeds_0[1]),
            u3_m,
        );
        let mut scale: f64 = 1.0;
        for (s, limit) in speeds.iter().zip(self.config.speed_limits.iter()) {
            if let Some(l) = *limit {
                if s.abs() > l {
                    scale = scale.min(l / s.abs());
                }
            }
        }
        // The integrator's update needs the scale only when a limit was hit: unscaled, it
        // does not wait for the rotor speeds, and the next step's midpoint need not either.
        let sample_time = self.config.sample_time;
        let mut next_u = Vector2::new(
            fma::<F, _>(mid.v[0], sample_time, u[0]),
            fma::<F, _>(mid.v[1], sample_time, u[1]),
        );
        if scale < 1.0 {
            flags.saturated = true;
            speeds *= scale;
            rates *= scale;
            next_u -= u_m * (1.0 - scale);
        }
        // One test for every input check and the divergence check: a non-finite measurement
        // or reference value makes v at the sample or at the midpoint non-finite (v is made
        // of every component of the jet there, and at the sample of every measured angle:
        // θ3 through c R θ3, R ≠ 0), and a diverging loop (gains far too high for the sample
        // time, a plant far from the model) overflows the two rotor speeds or next_u first.
        // The scale α ∈ [0, 1] and u3 (policy or flat map) are always finite, so
        // speeds[2] = rates[2] = α u3 are, and rates[0..2] = α u_m are not finite only with
        // u_m, which then makes next_u = u + w_m T − (1 − α) u_m not finite either
        // (u_m = u + w T/2). R³ at both points covers the overflow of R's partials.
        let finite = Pair::all_finite(&[
            rates2.r2 * rates2.r,
            w_pair,
            v3_pair,
            w_m_pair,
            Pair::new(speeds[0], speeds[1]),
            Pair::new(next_u[0], next_u[1]),
        ]);
        if !(regular & finite & first_ok & mid_ok) {
            // Which check failed, in the order of the module documentation; none did if only
            // an intermediate value overflowed.
            self.check_inputs(measured, &jet_result, &jet_m_result, hinge)?;
            if !all_finite(&[speeds[0], speeds[1], next_u[0], next_u[1]]) {
                return Err(diverged(&speeds, &next_u));
            }
        }
        self.u = next_u;
        self.held_hinge_rate = Some(rates[2]);
        let [e1, e2] = e12.lanes();
        let [ed1, ed2] = ed12.lanes();
        Ok(Command {
            rotor_speeds: speeds,
            rates,
            flat_error: Vector3::new(e1, e2, e3),
            flat_error_rate: Vector3::new(ed1, ed2, ed3),
            lambda3: rates2.lambda3.lanes()[0],
            scale,
            flags,
        })
    }

    /// The checks of a step's inputs, in this order: the measured posture is finite; the
    /// reference at the sample is, and the sample is regular (cos θ ≠ 0, D ≠ 0, R³ finite);
    /// with `hinge_feedforward`, a run's first step has the reference's hinge rate there
    /// (given as `hinge`, or through the flat inverse); then the same at the midpoint.
    /// Returns the two jets.
    #[cold]
    #[inline(never)]
    fn check_inputs<'a>(
        &self,
        measured: &Vector4<f64>,
        jet: &'a Result<FlatJet>,
        jet_m: &'a Result<FlatJet>,
        hinge: [Option<f64>; 2],
    ) -> Result<(&'a FlatJet, &'a FlatJet)> {
        check_all_finite("measured posture", measured.as_slice())?;
        let jet = checked(jet)?;
        let (trig, trig_m) =
            sines_and_cosines::<false>(measured, &self.u, 0.5 * self.config.sample_time);
        self.device
            .checked_reciprocal(trig[1], &self.device.d_terms::<false, _>(trig))?;
        if self.config.hinge_feedforward && self.held_hinge_rate.is_none() && hinge[0].is_none() {
            self.device.from_flat(jet)?;
        }
        let jet_m = checked(jet_m)?;
        self.device
            .checked_reciprocal(trig_m[1], &self.device.d_terms::<false, _>(trig_m))?;
        if self.config.hinge_feedforward && hinge[1].is_none() {
            self.device.from_flat(jet_m)?;
        }
        Ok((jet, jet_m))
    }

    /// Steps 1 and 2 of the control law (eq. 11, 13, 18) for y1 = θ and y2 = φ at
    /// (θ, φ) = `angles` and (θ̇, φ̇) = `u` for the reference `jet` there: e, ė and v = w of
    /// the two outputs, one in each lane.
    #[inline(always)]
    fn planar<const F: bool>(&self, jet: &FlatJet, angles: Pair, u: Pair) -> [Pair; 3] {
        let (kp, kv) = (&self.config.kp, &self.config.kv);
        let e = Pair::new(jet.y[0], jet.y[1]) - angles;
        let ed = Pair::new(jet.yd[0], jet.yd[1]) - u;
        let v = fma::<F, _>(
            Pair::new(kp[0], kp[1]),
            e,
            fma::<F, _>(
                Pair::new(kv[0], kv[1]),
                ed,
                Pair::new(jet.ydd[0], jet.ydd[1]),
            ),
        );
        [e, ed, v]
    }

    /// The parts of steps 1 and 2 of the law (eq. 13) that need D's terms and u = (θ̇, φ̇)
    /// alone, with `terms` and `u1`, `u2` at the sample and at the midpoint (the lanes).
    ///
    /// f11 = −g R, f12 = −a3 R, f13 = −c R (docs/theory.md §2), so with Ḋ = ∇D·u:
    /// f11 θ̇ + f12 φ̇ = −R (g θ̇ + a3 φ̇) and λ3 = −ḟ13 = c Ṙ = −c Ḋ R².
    #[inline(always)]
    fn outputs<const F: bool>(&self, terms: &DTerms<Pair>, u1: Pair, u2: Pair) -> Rates<Pair> {
        let (a3, c) = (self.device.an()[2], self.device.c());
        let r = Pair::from(1.0) / terms.d;
        let r2 = r * r;
        let d_dot = fma::<F, _>(terms.d_theta, u1, terms.d_phi * u2);
        Rates {
            r,
            r2,
            gu: fma::<F, _>(terms.g, u1, Pair::from(a3) * u2),
            d_dot,
            lambda3: Pair::from(-c) * d_dot * r2,
            c,
        }
    }

    /// Step 3 of the control law (eq. 14, 17) for the hinge, with the λ3 policy: u3 at
    /// (q, u) from its [`Outputs`] `out` and D's `terms` there, `trig` = (sin θ, cos θ,
    /// sin φ, cos φ) (or the reference's own hinge rate with `hinge_feedforward`), and what
    /// the policy did.
    ///
    /// With R = 1/D (docs/theory.md §2), Ṙ = −Ḋ R² and u·∇²R·u = R² (2 R Ḋ² − D̈) along
    /// u = (θ̇, φ̇) (D̈ = u·∇²D·u):
    /// λ1 θ̈ + λ2 φ̈ = −R (g θ̈ + a3 φ̈) − c θ3 R² ∇D·(θ̈, φ̈) and
    /// λ4 = ḟ11 θ̇ + ḟ12 φ̇ − θ3 u·∇²f13·u = −Ṙ (g θ̇ + a3 φ̇) − h R θ̇ φ̇ + c θ3 u·∇²R·u,
    /// which is what [`Decoupling::new`](crate::flatness::Decoupling::new) computes from the whole transformation.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn hinge_rate<const F: bool>(
        &self,
        jet: &FlatJet,
        plan_rate: Option<f64>,
        theta3: f64,
        u: &Vector2<f64>,
        trig: [f64; 4],
        terms: &DTerms,
        out: &Outputs,
    ) -> Result<(f64, Flags)> {
        let mut flags = Flags::default();
        if self.config.hinge_feedforward {
            if let Some(rate) = plan_rate {
                return Ok((rate, flags));
            }
            // A copy made here: passed the caller's jet by address, the step keeps it in
            // memory and loads it back (a few more instructions per step).
            let jet = *jet;
            return Ok((self.device.from_flat(&jet)?.rates[2], flags));
        }
        let a3 = self.device.an()[2];
        let (u1, u2) = (u[0], u[1]);
        let (r, r2, d_dot, c) = (out.r, out.r2, out.d_dot, out.c);
        let w = out.w();
        let lambda_w = fma::<F, _>(
            -r,
            fma::<F, _>(terms.g, w[0], a3 * w[1]),
            -(c * theta3 * r2 * fma::<F, _>(terms.d_theta, w[0], terms.d_phi * w[1])),
        );
        let hessian = r2
            * fma::<F, _>(
                2.0 * r * d_dot,
                d_dot,
                -terms.d_ddot::<F>(trig[0], trig[1], u1, u2),
            );
        let lambda4 = fma::<F, _>(
            c * theta3,
            hessian,
            fma::<F, _>(d_dot * r2, out.gu, -(terms.h * r * u1 * u2)),
        );
        // 1/λ3 = −D²/(c Ḋ) needs only D and Ḋ, so it is formed alongside R rather than
        // after the numerator.
        let raw = (out.v[2] - lambda_w - lambda4) * (-(terms.d * terms.d) / (c * d_dot));
        // |ḟ13| < tol |∇f13| |u|, the normalised margin of `InputTransform::f13_dot_margin`
        // (0 at u = 0), compared in squares: ∇f13 = c R² ∇D, so it is |Ḋ| < tol |∇D| |u|.
        let grad2 = fma::<F, _>(terms.d_theta, terms.d_theta, terms.d_phi * terms.d_phi);
        let singular = d_dot * d_dot
            < SINGULAR_TOLERANCE * SINGULAR_TOLERANCE * grad2 * (u1 * u1 + u2 * u2)
            || d_dot == 0.0;
        let u3 = if singular || !raw.is_finite() {
            flags.decoupling_singular = true;
            0.0
        } else if raw.abs() > self.config.hinge_rate_limit {
            flags.hinge_limited = true;
            self.config.hinge_rate_limit.copysign(raw)
        } else {
            raw
        };
        Ok((u3, flags))
    }
}

/// (sin θ, cos θ, sin φ, cos φ) at the sample, `measured`, and at the midpoint, θ and φ
/// predicted with the rates `u` over `half` the sample. The midpoint's come first, from the
/// inline kernels; the sample's follow by angle addition, off the chain to the command.
#[inline(always)]
fn sines_and_cosines<const F: bool>(
    measured: &Vector4<f64>,
    u: &Vector2<f64>,
    half: f64,
) -> ([f64; 4], [f64; 4]) {
    let (theta, phi) = (measured[1], measured[2]);
    let (theta_m, phi_m) = (fma::<F, _>(u[0], half, theta), fma::<F, _>(u[1], half, phi));
    let trig_m = sincos2::<F>(theta_m, phi_m);
    let trig = sincos_step2::<F>(&trig_m, [theta, phi], [theta - theta_m, phi - phi_m]);
    (trig, trig_m)
}

/// A reference jet, checked to be finite.
fn checked(jet: &Result<FlatJet>) -> Result<&FlatJet> {
    let jet = jet.as_ref().map_err(|e| *e)?;
    let (y, yd, ydd) = (&jet.y, &jet.yd, &jet.ydd);
    check_all_finite(
        "reference",
        &[
            y[0], y[1], y[2], yd[0], yd[1], yd[2], ydd[0], ydd[1], ydd[2],
        ],
    )?;
    Ok(jet)
}

/// The error of a command that overflowed, naming the largest speed or integrator state.
#[cold]
fn diverged(speeds: &Vector3<f64>, next_u: &Vector2<f64>) -> Error {
    let worst = speeds.iter().chain(next_u.iter()).fold(0.0f64, |m, x| {
        if x.is_finite() {
            m.max(x.abs())
        } else {
            f64::INFINITY
        }
    });
    Error::Diverged {
        what: "controller command",
        value: worst,
        reason: "the command overflowed (gains too high for the sample time, or a plant far \
                 from the controller's model)",
    }
}

/// What steps 1 and 2 of the law (eq. 11, 13, 18) at one (t, q, u) give the hinge rate
/// and the midpoint prediction.
#[derive(Clone, Copy)]
struct Outputs {
    /// R = 1/D and R² at q.
    r: f64,
    r2: f64,
    /// g θ̇ + a3 φ̇ and Ḋ = ∇D·(θ̇, φ̇) at (q, u).
    gu: f64,
    d_dot: f64,
    /// v of eq. (18).
    v: Vector3<f64>,
    /// c = n·b3 (f13 = −c R).
    c: f64,
}

/// The part of [`Outputs`] and λ3 that [`Controller::outputs`] gives, with `T` = [`Pair`]
/// at the sample and at the midpoint.
#[derive(Clone, Copy)]
struct Rates<T> {
    r: T,
    r2: T,
    gu: T,
    d_dot: T,
    /// λ3 = −ḟ13 (eq. 14).
    lambda3: T,
    c: f64,
}

impl Rates<Pair> {
    /// The [`Outputs`] at the sample and at the midpoint, v to be set.
    #[inline(always)]
    fn lanes(&self) -> [Outputs; 2] {
        let [r, r2, gu, d_dot] = [self.r, self.r2, self.gu, self.d_dot].map(Pair::lanes);
        [0, 1].map(|i| Outputs {
            r: r[i],
            r2: r2[i],
            gu: gu[i],
            d_dot: d_dot[i],
            v: Vector3::zeros(),
            c: self.c,
        })
    }
}

impl Outputs {
    /// w = (v1, v2): (θ̈, φ̈) of eq. (17).
    #[inline]
    fn w(&self) -> Vector2<f64> {
        self.v.xy()
    }

    /// ψ̇ = f11 θ̇ + f12 φ̇ + f13 θ̇3 = −R (g θ̇ + a3 φ̇ + c θ̇3) (first row of eq. 7), for
    /// these (θ̇, φ̇) and θ̇3 = `u3`.
    #[inline]
    fn psi_dot<const F: bool>(&self, u3: f64) -> f64 {
        -self.r * fma::<F, _>(self.c, u3, self.gu)
    }
}
