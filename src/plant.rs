//! The plant: a twin body driven by rotor-speed inputs through eq. (6), integrated with a
//! fixed-step RK4 under a zero-order hold of the input.
//!
//! State: posture q = (ψ, θ, φ, θ3), rotor angles (θ1, θ2) and the speeds (θ̇1, θ̇2, θ̇3) the
//! actuators actually deliver. Dynamics (eq. 6 with H = 0, eq. 5):
//!
//! ```text
//! (ψ̇, θ̇, φ̇) = f̄(θ, φ) s = M(θ, φ)⁻¹ (−A⁻¹ B s),   θ̇3 = s3,   (θ̇1, θ̇2) = (s1, s2),
//! ```
//!
//! where s are the delivered speeds. Each actuator is a speed servo: its setpoint is the
//! command clipped to the actuator's limit, and it follows the setpoint with a first-order lag
//! τ ṡ = setpoint − s (τ = 0: s = setpoint at once). The lag is linear and independent of the
//! posture, so over a step with a held setpoint it is integrated in closed form (exact, and
//! stable for any τ/dt), and so are the rotor angles and θ3, which are integrals of s alone;
//! RK4 integrates (ψ, θ, φ) with s(t) evaluated at the stage times, which keeps RK4's order 4.
//!
//! A plant built from a [`Device`] other than the controller's models parameter mismatch: the
//! plant always conserves its own angular momentum.

use nalgebra::{Matrix3, Vector2, Vector3, Vector4};

use crate::actuators::tighter;
use crate::device::Device;
use crate::error::{Error, Result, SingularSet};
use crate::kinematics::{check_margin, euler_rate_matrix};
use crate::math::{exp, fma, sincos, sincos2, sincos_step};
use crate::validate::{all_finite, check_all_finite};

/// Largest change of ψ, θ or φ (rad) one [`Plant::step`] accepts: beyond it RK4's result is
/// meaningless and the step fails with [`Error::Diverged`]. The lid's travel in one step is
/// held to the same bound.
pub const MAX_STEP_TURN: f64 = 1.0;

/// dt/T below which a lag's travel over a step is summed by its series: there the closed
/// form's terms cancel (its truncation, (dt/T)⁴/360 of the lag term, is below 3e-15).
const SLOW_LAG: f64 = 1e-3;

/// A rotor-speed servo: first-order lag with time constant `time_constant` (s; 0 = ideal)
/// and optional saturation |speed| ≤ `limit` (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Actuator {
    pub time_constant: f64,
    pub limit: Option<f64>,
}

impl Actuator {
    /// No lag, no limit: the delivered speed is the command.
    pub const IDEAL: Actuator = Actuator {
        time_constant: 0.0,
        limit: None,
    };

    /// The servo setpoint for a command: the command clipped to ±limit.
    #[inline]
    pub fn setpoint(&self, command: f64) -> f64 {
        match self.limit {
            Some(l) => command.clamp(-l, l),
            None => command,
        }
    }

    fn validate(&self, what: &'static str) -> Result<()> {
        let tau = self.time_constant;
        if !tau.is_finite() || tau < 0.0 {
            return Err(Error::InvalidParameter {
                what,
                value: tau,
                reason: "actuator time constant must be finite and >= 0",
            });
        }
        if let Some(l) = self.limit {
            if l.is_nan() || l <= 0.0 {
                return Err(Error::InvalidParameter {
                    what,
                    value: l,
                    reason: "actuator speed limit must be positive",
                });
            }
        }
        Ok(())
    }
}

/// State of the plant. Angles in rad, speeds in rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState {
    /// Posture (ψ, θ, φ, θ3): base 1-2-3 Euler angles and hinge angle.
    pub posture: Vector4<f64>,
    /// Rotor angles (θ1, θ2).
    pub rotor_angles: Vector2<f64>,
    /// Speeds (θ̇1, θ̇2, θ̇3) the actuators deliver: the lag states. For an ideal actuator,
    /// the setpoint of the last step.
    pub speeds: Vector3<f64>,
}

impl PlantState {
    /// At `posture`, rotors at angle 0 and at rest.
    pub fn at_rest(posture: Vector4<f64>) -> Self {
        PlantState {
            posture,
            rotor_angles: Vector2::zeros(),
            speeds: Vector3::zeros(),
        }
    }

    /// At `posture` with the actuators already delivering `speeds` (rotor angles 0).
    pub fn with_speeds(posture: Vector4<f64>, speeds: Vector3<f64>) -> Self {
        PlantState {
            posture,
            rotor_angles: Vector2::zeros(),
            speeds,
        }
    }
}

/// Angular momentum H = A ω0 + B θ̇r of eq. (5) at one instant, with the scale ‖A ω0‖ it is
/// judged against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Momentum {
    /// H about C*, in F0 (kg m²/s).
    pub h: Vector3<f64>,
    /// ‖A ω0‖ (kg m²/s).
    pub scale: f64,
}

impl Momentum {
    /// ‖H‖/‖A ω0‖ (0 when the base does not rotate and H = 0).
    pub fn relative(&self) -> f64 {
        let n = self.h.norm();
        if n == 0.0 {
            0.0
        } else {
            n / self.scale
        }
    }
}

/// The twin-body plant: a device and its three actuators (rotor 1, rotor 2, hinge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    device: Device,
    dynamics: Dynamics,
}

/// What a step of a [`Plant`] reads: the actuators and the gain from the rotor speeds to ω0,
/// not the device's bodies. An embedded loop ([`crate::flight`]) keeps this alone and the
/// device once, in its plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Dynamics {
    actuators: [Actuator; 3],
    /// −A⁻¹ B: ω0 from the rotor speeds (eq. 5 with H = 0).
    omega_gain: Matrix3<f64>,
}

impl Plant {
    /// A plant with ideal actuators, saturated at the device's motor speed limits
    /// ([`Device::actuators`], where it has them).
    pub fn new(device: Device) -> Self {
        Plant {
            device,
            dynamics: Dynamics {
                actuators: Self::rated(&device, [Actuator::IDEAL; 3]),
                ..Dynamics::ideal(&device)
            },
        }
    }

    /// A plant with the given actuators for (θ̇1, θ̇2, θ̇3); a device's motor speed limit
    /// saturates its actuator too (the tighter of the two where both are set): a motor does
    /// not exceed its rated speed.
    pub fn with_actuators(device: Device, actuators: [Actuator; 3]) -> Result<Self> {
        const NAMES: [&str; 3] = ["actuator1", "actuator2", "actuator3"];
        for (a, name) in actuators.iter().zip(NAMES) {
            a.validate(name)?;
        }
        Ok(Plant {
            device,
            dynamics: Dynamics {
                actuators: Self::rated(&device, actuators),
                ..Dynamics::ideal(&device)
            },
        })
    }

    /// `actuators` with the device's motor speed limits as saturation.
    fn rated(device: &Device, actuators: [Actuator; 3]) -> [Actuator; 3] {
        let rated = device.actuators().max_speed;
        core::array::from_fn(|i| Actuator {
            limit: tighter(actuators[i].limit, rated[i]),
            ..actuators[i]
        })
    }

    /// The plant's device (its true parameters).
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The actuators of rotor 1, rotor 2 and the hinge.
    pub fn actuators(&self) -> &[Actuator; 3] {
        &self.dynamics.actuators
    }

    /// Servo setpoints for a command (clipped to the limits).
    #[inline]
    pub fn setpoints(&self, command: &Vector3<f64>) -> Vector3<f64> {
        self.dynamics.setpoints(command)
    }

    /// Speeds the actuators deliver at `state` right after `command` is applied: the setpoint
    /// for an ideal actuator, the lag state otherwise.
    pub fn applied_speeds(&self, state: &PlantState, command: &Vector3<f64>) -> Vector3<f64> {
        let sp = self.setpoints(command);
        Vector3::from_fn(|i, _| {
            if self.dynamics.actuators[i].time_constant > 0.0 {
                state.speeds[i]
            } else {
                sp[i]
            }
        })
    }

    /// (ψ̇, θ̇, φ̇, θ̇3) for delivered speeds `speeds` at posture `q` (eq. 6), via
    /// M⁻¹(θ, φ) in closed form applied to −A⁻¹ B θ̇r. Fails on cos θ = 0.
    pub fn posture_rates(&self, q: &Vector4<f64>, speeds: &Vector3<f64>) -> Result<Vector4<f64>> {
        check_all_finite("posture", q.as_slice())?;
        check_all_finite("speeds", speeds.as_slice())?;
        let (st, ct) = sincos(q[1]);
        let (sp, cp) = sincos(q[2]);
        let rates = rates_trig::<false>(
            &[st, ct, sp, cp],
            &(self.dynamics.omega_gain * speeds),
            speeds[2],
        )?;
        if !all_finite(rates.as_slice()) {
            return Err(Error::non_finite("posture rates", speeds.iter()));
        }
        Ok(rates)
    }

    /// One RK4 step of length `dt` with `command` held over the step (zero-order hold).
    /// Fails on a non-finite command, state or `dt`; when a stage reaches cos θ = 0 (a step
    /// that ends there fails on the next step) or the step jumps over it ([`Error::Crossed`]);
    /// and when ψ, θ, φ or θ3 change by more than [`MAX_STEP_TURN`] or overflow
    /// ([`Error::Diverged`], [`Error::InvalidParameter`]).
    ///
    /// On x86-64 with `std`, a CPU with FMA (and AVX2) runs a build of the step compiled for
    /// it, whose sums of products are fused multiply–adds, as
    /// [`Controller::step`](crate::Controller::step) does; its results differ from the
    /// baseline build's by rounding (tested).
    #[inline]
    pub fn step(&self, state: &PlantState, command: &Vector3<f64>, dt: f64) -> Result<PlantState> {
        #[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
        if crate::cpu::fused() {
            // SAFETY: the CPU has every feature `step_fused` is compiled with (`cpu::fused`).
            return unsafe { self.step_fused(state, command, dt) };
        }
        self.step_with::<{ crate::cpu::COMPILED_FUSED }>(state, command, dt)
    }

    /// [`Plant::step`] with every product and sum rounded on its own, on every target and
    /// CPU (the baseline build): the same bits on any IEEE 754 machine, as
    /// [`Controller::step_unfused`](crate::Controller::step_unfused).
    #[inline]
    pub fn step_unfused(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Result<PlantState> {
        self.step_with::<false>(state, command, dt)
    }

    /// [`Plant::step`] compiled with FMA, its sums of products fused.
    #[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
    #[target_feature(enable = "avx,avx2,fma")]
    pub(crate) fn step_fused(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Result<PlantState> {
        self.step_with::<true>(state, command, dt)
    }

    /// [`Plant::step`], its sums of products fused when `F` (see [`fma`]).
    #[inline(always)]
    pub(crate) fn step_with<const F: bool>(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Result<PlantState> {
        self.dynamics.step_with::<F>(state, command, dt)
    }
}

impl Dynamics {
    /// Ideal actuators on `device`.
    pub(crate) fn ideal(device: &Device) -> Self {
        Dynamics {
            actuators: [Actuator::IDEAL; 3],
            omega_gain: -(device.a_inv() * device.b()),
        }
    }

    /// Servo setpoints for a command (clipped to the limits).
    #[inline]
    fn setpoints(&self, command: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.actuators[i].setpoint(command[i]))
    }

    /// [`Plant::step_unfused`] of the plant these dynamics are of.
    #[inline]
    pub(crate) fn step_unfused(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Result<PlantState> {
        self.step_with::<false>(state, command, dt)
    }

    /// [`Plant::step`] of the plant these dynamics are of, its sums of products fused when
    /// `F` (see [`fma`]).
    #[inline(always)]
    pub(crate) fn step_with<const F: bool>(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
    ) -> Result<PlantState> {
        check_all_finite("plant command", command.as_slice())?;
        let (q, r, s) = (&state.posture, &state.rotor_angles, &state.speeds);
        check_all_finite(
            "plant state",
            &[q[0], q[1], q[2], q[3], r[0], r[1], s[0], s[1], s[2]],
        )?;
        if !dt.is_finite() || dt <= 0.0 {
            return Err(Error::InvalidParameter {
                what: "dt",
                value: dt,
                reason: "time step must be positive and finite",
            });
        }
        let setpoint = self.setpoints(command);
        // Delivered speeds at t, t + dt/2, t + dt and the rotor angle increments, in closed
        // form: s(τ) = sp + (s0 − sp) e^{−τ/T}, ∫₀^dt s = sp dt + (s0 − sp) T (1 − e^{−dt/T}).
        let mut s0 = setpoint;
        let mut s_half = setpoint;
        let mut s1 = setpoint;
        let mut travel = setpoint * dt;
        let mut lagged = false;
        for (i, act) in self.actuators.iter().enumerate() {
            let tau = act.time_constant;
            if tau > 0.0 {
                lagged = true;
                let gap = state.speeds[i] - setpoint[i];
                let decay_half = exp(-0.5 * dt / tau);
                let decay = decay_half * decay_half;
                s0[i] = state.speeds[i];
                s_half[i] = setpoint[i] + gap * decay_half;
                s1[i] = setpoint[i] + gap * decay;
                let x = dt / tau;
                if x >= SLOW_LAG {
                    travel[i] += gap * tau * (1.0 - decay);
                } else {
                    // s0 dt + (sp − s0) T (x − 1 + e^{−x}) by the series of its last factor:
                    // above, 1 − e^{−x} and then sp dt against the lag term cancel to noise
                    // (a lag of 1e9 s moved the lid by 1e5 rad in a step).
                    let tail = x * x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x / 120.0)));
                    travel[i] = state.speeds[i] * dt - gap * tau * tail;
                }
            }
        }
        // ω0 = −A⁻¹ B s at the stage times; one product when every speed is held.
        let gain = &self.omega_gain;
        let (w0, w_half, w1) = if lagged {
            (gain * s0, gain * s_half, gain * s1)
        } else {
            let w = gain * setpoint;
            (w, w, w)
        };
        let q = state.posture;
        let h = 0.5 * dt;
        let trig = sincos2::<F>(q[1], q[2]);
        let k1 = rates_trig::<F>(&trig, &w0, s0[2])?;
        let t2 = stage_trig::<F>(&trig, &q, &(k1 * h));
        let k2 = rates_trig::<F>(&t2, &w_half, s_half[2])?;
        let t3 = stage_trig::<F>(&trig, &q, &(k2 * h));
        let k3 = rates_trig::<F>(&t3, &w_half, s_half[2])?;
        let t4 = stage_trig::<F>(&trig, &q, &(k3 * dt));
        let k4 = rates_trig::<F>(&t4, &w1, s1[2])?;
        let mut posture = q + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0);
        // θ̇3 = s3 does not depend on the posture: θ3 advances by the exact travel.
        posture[3] = q[3] + travel[2];
        let next = PlantState {
            posture,
            rotor_angles: state.rotor_angles + Vector2::new(travel[0], travel[1]),
            speeds: s1,
        };
        let (qn, rn, sn) = (&next.posture, &next.rotor_angles, &next.speeds);
        check_all_finite(
            "plant state after the step",
            &[
                qn[0], qn[1], qn[2], qn[3], rn[0], rn[1], sn[0], sn[1], sn[2],
            ],
        )?;
        let turn = (posture - q).xyz().amax();
        if turn > MAX_STEP_TURN {
            return Err(Error::Diverged {
                what: "base rotation in one plant step (rad)",
                value: turn,
                reason: "RK4 cannot integrate more than 1 rad per step meaningfully: the closed \
                         loop diverged, or the step is too long (use a shorter dt or substeps)",
            });
        }
        // cos θ keeps its sign unless the step jumped over the Euler singular set.
        let (_, ct_end) = sincos_step::<F>(trig[0], trig[1], posture[1], posture[1] - q[1]);
        let ct = trig[1];
        for c in [t2[1], t3[1], t4[1], ct_end] {
            if (c > 0.0) != (ct > 0.0) {
                return Err(Error::Crossed {
                    set: SingularSet::Euler,
                    before: ct,
                    after: c,
                });
            }
        }
        if travel[2].abs() > MAX_STEP_TURN {
            return Err(Error::Diverged {
                what: "lid rotation in one plant step (rad)",
                value: travel[2].abs(),
                reason: "a loop whose hinge turns more than 1 rad between two samples no longer \
                         controls it: the closed loop diverged, or the step is too long (use a \
                         shorter dt)",
            });
        }
        Ok(next)
    }
}

impl Plant {
    /// `substeps` RK4 steps of `dt / substeps` each, with `command` held throughout.
    pub fn advance(
        &self,
        state: &PlantState,
        command: &Vector3<f64>,
        dt: f64,
        substeps: usize,
    ) -> Result<PlantState> {
        let n = substeps.max(1);
        let h = dt / n as f64;
        let mut x = *state;
        for _ in 0..n {
            x = self.step(&x, command, h)?;
        }
        Ok(x)
    }

    /// H = A ω0 + B θ̇r of `device` (eq. 5) for this plant's motion at posture `q` with
    /// delivered speeds `speeds`: ω0 = M(θ, φ)(ψ̇, θ̇, φ̇) (eq. 1) with the rates of the plant.
    ///
    /// With the plant's own device H is 0 up to rounding (the plant conserves momentum). With
    /// the controller's device it measures how far the controller's model is from the plant:
    /// it is 0 only without parameter mismatch.
    pub fn momentum_of(
        &self,
        device: &Device,
        q: &Vector4<f64>,
        speeds: &Vector3<f64>,
    ) -> Result<Momentum> {
        let rates = self.posture_rates(q, speeds)?;
        let omega0 = euler_rate_matrix(q[1], q[2]) * rates.xyz();
        let m = Momentum {
            h: device.momentum(&omega0, speeds),
            scale: (device.a() * omega0).norm(),
        };
        Error::check_output("momentum", m.h.iter().chain([&m.scale]), speeds.iter())?;
        Ok(m)
    }

    /// H of the plant's own device (eq. 5) at posture `q` with delivered speeds `speeds`.
    pub fn momentum(&self, q: &Vector4<f64>, speeds: &Vector3<f64>) -> Result<Momentum> {
        self.momentum_of(&self.device, q, speeds)
    }
}

/// (ψ̇, θ̇, φ̇, θ̇3) from ω0 = −A⁻¹ B s and (sin θ, cos θ, sin φ, cos φ) through the rows of
/// M⁻¹ in closed form, with `s3` the hinge speed; fails on cos θ = 0.
///
/// ψ̇ = p/cθ and φ̇ = ω0z − tan θ · p with p = cφ ω0x − sφ ω0y. θ̇ = sφ ω0x + cφ ω0y needs
/// only φ, so each RK4 stage knows its θ (and 1/cθ, tan θ) before its φ, and no division lies
/// on the chain φ → (sin φ, cos φ) → φ̇ that links one stage to the next.
#[inline(always)]
fn rates_trig<const F: bool>(
    &[st, ct, sp, cp]: &[f64; 4],
    w: &Vector3<f64>,
    s3: f64,
) -> Result<Vector4<f64>> {
    check_margin(SingularSet::Euler, ct)?;
    let inv_ct = 1.0 / ct;
    let p = fma::<F, _>(cp, w[0], -(sp * w[1]));
    Ok(Vector4::new(
        p * inv_ct,
        fma::<F, _>(sp, w[0], cp * w[1]),
        fma::<F, _>(-(st * inv_ct), p, w[2]),
        s3,
    ))
}

/// Sines and cosines of θ and φ at the posture q + `dq` of an RK4 stage, by angle addition
/// from `trig` = (sin θ, cos θ, sin φ, cos φ) at q.
#[inline(always)]
fn stage_trig<const F: bool>(trig: &[f64; 4], q: &Vector4<f64>, dq: &Vector4<f64>) -> [f64; 4] {
    let (st, ct) = sincos_step::<F>(trig[0], trig[1], q[1] + dq[1], dq[1]);
    let (sp, cp) = sincos_step::<F>(trig[2], trig[3], q[2] + dq[2], dq[2]);
    [st, ct, sp, cp]
}
