//! The sensors of a real device, `no_std`: a gyro (noise, bias), encoders on the actuators
//! (speed resolution) and on the hinge (angle resolution), and the attitude a device knows —
//! integrated from the gyro from its estimate at release, or (an idealisation) measured
//! directly with noise.
//!
//! The controller of a real device sees only these measurements. As an inertial unit does,
//! the gyro reports the mean body rate over the last sample (its delta angle over the sample
//! time), and the encoders, which count angle, the mean speed over it; a speed encoder also
//! reports the instantaneous speed (what a servo's lag is identified from). The attitude
//! (ψ, θ, φ) follows from the gyro by eq. (1): (ψ̇, θ̇, φ̇) = M⁻¹(θ, φ) ω0, integrated over
//! each sample with M⁻¹ at its midpoint, with the gyro bias the estimator has found so far
//! removed ([`crate::estimator`]).

use nalgebra::{Vector3, Vector4};

use crate::error::{Error, Result};
use crate::kinematics::euler_rate_inverse;
use crate::math::round;
use crate::noise::Gaussian;
use crate::units::{check_radian, check_radians, ERROR_BOUND};
use crate::validate::{check_finite, non_negative};

/// Where the controller's attitude comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AttitudeSource {
    /// (ψ, θ, φ) measured directly, with `attitude_noise` per sample (an idealisation: no
    /// device has an attitude sensor that good in free fall). The default.
    #[default]
    Direct,
    /// Integrated from the gyro from the release estimate (the true release attitude plus
    /// `release_error`): what a device in free fall has.
    Gyro,
}

impl AttitudeSource {
    /// `"direct"` or `"gyro"`.
    pub fn name(self) -> &'static str {
        match self {
            AttitudeSource::Direct => "direct",
            AttitudeSource::Gyro => "gyro",
        }
    }

    /// From `"direct"` or `"gyro"`.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "direct" => Some(AttitudeSource::Direct),
            "gyro" => Some(AttitudeSource::Gyro),
            _ => None,
        }
    }
}

/// The sensors' specification. Angles rad, rates rad/s. The default is ideal sensors and a
/// directly measured attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorModel {
    /// Gyro white noise, 1σ per axis and sample (rad/s).
    pub gyro_noise: f64,
    /// The gyro's bias over this fall (rad/s), added to every sample.
    pub gyro_bias: [f64; 3],
    /// Speed resolution of the actuators' encoders (rad/s): a measured speed is rounded to a
    /// multiple of it. 0 = exact.
    pub speed_resolution: f64,
    /// Angle resolution of the hinge encoder (rad): the measured θ3 is rounded to a multiple
    /// of it. 0 = exact.
    pub hinge_resolution: f64,
    /// Where the attitude comes from.
    pub attitude: AttitudeSource,
    /// With [`AttitudeSource::Direct`]: 1σ noise per angle and sample on (ψ, θ, φ) (rad).
    pub attitude_noise: [f64; 3],
    /// 1σ noise per sample on the hinge encoder's θ3 (rad), before its resolution.
    pub hinge_noise: f64,
    /// With [`AttitudeSource::Gyro`]: the release estimate's error on (ψ, θ, φ) (rad),
    /// fixed for the fall.
    pub release_error: [f64; 3],
}

impl Default for SensorModel {
    fn default() -> Self {
        SensorModel {
            gyro_noise: 0.0,
            gyro_bias: [0.0; 3],
            speed_resolution: 0.0,
            hinge_resolution: 0.0,
            attitude: AttitudeSource::Direct,
            attitude_noise: [0.0; 3],
            hinge_noise: 0.0,
            release_error: [0.0; 3],
        }
    }
}

impl SensorModel {
    /// Every value finite, the noises and resolutions ≥ 0.
    pub fn validate(&self) -> Result<()> {
        let nonneg = [
            ("gyro_noise", self.gyro_noise),
            ("speed_resolution", self.speed_resolution),
            ("hinge_resolution", self.hinge_resolution),
            ("attitude_noise", self.attitude_noise[0]),
            ("attitude_noise", self.attitude_noise[1]),
            ("attitude_noise", self.attitude_noise[2]),
            ("hinge_noise", self.hinge_noise),
        ];
        for (what, v) in nonneg {
            non_negative(what, v)?;
        }
        check_finite("gyro_bias", self.gyro_bias.iter())?;
        check_finite("release_error", self.release_error.iter())?;
        // Angles of errors and resolutions: beyond half a turn they are degrees.
        check_radians("release_error", &self.release_error, ERROR_BOUND)?;
        check_radian("hinge_resolution", self.hinge_resolution, ERROR_BOUND)?;
        Ok(())
    }
}

/// What the controller sees at a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// The attitude estimate and the hinge encoder's θ3: (ψ, θ, φ, θ3) (rad).
    pub posture: Vector4<f64>,
    /// The gyro's mean body rate ω0 over the last sample (rad/s), bias and noise included.
    pub omega: Vector3<f64>,
    /// The encoders' instantaneous actuator speeds (θ̇1, θ̇2, θ̇3) (rad/s).
    pub speeds: Vector3<f64>,
    /// The encoders' mean actuator speeds over the last sample (angle counts / T) (rad/s).
    pub mean_speeds: Vector3<f64>,
}

/// The sensors of one fall: their model, their noise stream and the integrated attitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensors {
    model: SensorModel,
    noise: Gaussian,
    /// Integrated (ψ, θ, φ) and the bias-corrected gyro rate of the last sample.
    attitude: Option<(Vector3<f64>, Vector3<f64>)>,
}

fn quantize(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        round(x / step) * step
    } else {
        x
    }
}

impl Sensors {
    /// The sensors of `model`, their noise seeded by `seed`.
    pub fn new(model: SensorModel, seed: u64) -> Result<Self> {
        model.validate()?;
        Ok(Sensors {
            model,
            noise: Gaussian::new(seed),
            attitude: None,
        })
    }

    /// The model.
    pub fn model(&self) -> &SensorModel {
        &self.model
    }

    /// Measure at a sample `dt` (s) after the previous one (ignored at the first): the true
    /// posture, the mean body rate ω0 and the mean actuator speeds over the last sample, and
    /// the instantaneous actuator speeds. `bias` is the gyro bias the estimator has found so
    /// far: the integrated attitude removes it.
    pub fn measure(
        &mut self,
        posture: &Vector4<f64>,
        omega: &Vector3<f64>,
        speeds: &Vector3<f64>,
        mean_speeds: &Vector3<f64>,
        bias: &Vector3<f64>,
        dt: f64,
    ) -> Result<Measurement> {
        let m = self.model;
        let omega_m =
            Vector3::from_fn(|i, _| omega[i] + m.gyro_bias[i] + m.gyro_noise * self.noise.sample());
        let speeds_m = speeds.map(|s| quantize(s, m.speed_resolution));
        let mean_speeds_m = mean_speeds.map(|s| quantize(s, m.speed_resolution));
        let theta3 = quantize(
            posture[3] + m.hinge_noise * self.noise.sample(),
            m.hinge_resolution,
        );
        let angles = match m.attitude {
            AttitudeSource::Direct => {
                Vector3::from_fn(|i, _| posture[i] + m.attitude_noise[i] * self.noise.sample())
            }
            AttitudeSource::Gyro => {
                let rate = omega_m - bias;
                let next = match self.attitude {
                    None => posture.xyz() + Vector3::from(m.release_error),
                    Some((q, _)) => midpoint_step(&q, &rate, dt),
                };
                if !next.iter().all(|x| x.is_finite()) {
                    return Err(Error::NonFinite {
                        what: "integrated attitude",
                        input: next.iter().copied().find(|x| !x.is_finite()).unwrap_or(0.0),
                    });
                }
                self.attitude = Some((next, rate));
                next
            }
        };
        Ok(Measurement {
            posture: Vector4::new(angles[0], angles[1], angles[2], theta3),
            omega: omega_m,
            speeds: speeds_m,
            mean_speeds: mean_speeds_m,
        })
    }
}

/// (ψ, θ, φ) after a sample of length `dt` with mean body rate `omega`: eq. (1) with M⁻¹ at
/// the sample's midpoint (second order in `dt`).
fn midpoint_step(q: &Vector3<f64>, omega: &Vector3<f64>, dt: f64) -> Vector3<f64> {
    let guess = q + euler_rate_inverse(q[1], q[2]) * omega * (0.5 * dt);
    q + euler_rate_inverse(guess[1], guess[2]) * omega * dt
}

/// A complementary filter of the posture: predicted from the gyro's mean rate (its bias
/// removed) by eq. (1) and from the hinge encoder's mean speed, corrected toward the
/// measured posture with `gain` per sample. The gyro is precise over short times and the measured posture over
/// long ones: with gain α the measurement's white noise is divided by about sqrt(2/α) while
/// a constant error decays in 1/α samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PostureFilter {
    gain: f64,
    estimate: Option<Vector4<f64>>,
}

impl PostureFilter {
    /// A filter blending `gain` ∈ (0, 1] of the measurement in per sample (1 = no filter).
    pub fn new(gain: f64) -> Result<Self> {
        if !(gain.is_finite() && gain > 0.0 && gain <= 1.0) {
            return Err(Error::InvalidParameter {
                what: "posture filter gain",
                value: gain,
                reason: "must be in (0, 1]",
            });
        }
        Ok(PostureFilter {
            gain,
            estimate: None,
        })
    }

    /// The estimate after a sample `dt` (s) after the last: `m` as measured, `bias` the gyro
    /// bias found so far.
    pub fn update(&mut self, m: &Measurement, bias: &Vector3<f64>, dt: f64) -> Vector4<f64> {
        let estimate = match self.estimate {
            None => m.posture,
            Some(q) => {
                let angles = midpoint_step(&q.xyz(), &(m.omega - bias), dt);
                let predicted = Vector4::new(
                    angles[0],
                    angles[1],
                    angles[2],
                    q[3] + m.mean_speeds[2] * dt,
                );
                predicted + (m.posture - predicted) * self.gain
            }
        };
        if estimate.iter().all(|x| x.is_finite()) {
            self.estimate = Some(estimate);
            estimate
        } else {
            self.estimate = None;
            m.posture
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::euler_rate_matrix;

    /// The gyro-integrated attitude of a smooth motion converges as h² to the truth.
    #[test]
    fn integrated_attitude_is_second_order() {
        let q = |t: f64| Vector3::new(0.3 * t * t, 0.2 * (3.0 * t).sin(), -0.4 * t);
        let qd = |t: f64| Vector3::new(0.6 * t, 0.6 * (3.0 * t).cos(), -0.4);
        let model = SensorModel {
            attitude: AttitudeSource::Gyro,
            ..Default::default()
        };
        let omega = |t: f64| {
            let p = q(t);
            euler_rate_matrix(p[1], p[2]) * qd(t)
        };
        let error = |n: usize| {
            let dt = 1.0 / n as f64;
            let mut s = Sensors::new(model, 1).unwrap();
            let mut last = Vector3::zeros();
            for k in 0..=n {
                let t = k as f64 * dt;
                let p = q(t);
                // The gyro's mean rate over the last sample (Simpson's rule).
                let mean = (omega(t - dt) + omega(t - 0.5 * dt) * 4.0 + omega(t)) / 6.0;
                let posture = Vector4::new(p[0], p[1], p[2], 0.1);
                let z = Vector3::zeros();
                let m = s.measure(&posture, &mean, &z, &z, &z, dt).unwrap();
                last = m.posture.xyz() - p;
            }
            last.amax()
        };
        let (e1, e2) = (error(100), error(200));
        let order = (e1 / e2).log2();
        assert!(
            order > 1.8 && order < 2.3,
            "order {order}, errors {e1:e} {e2:e}"
        );
    }

    /// The filter cuts white attitude noise by about sqrt(2/α) and follows the motion.
    #[test]
    fn filter_cuts_the_noise_and_follows() {
        let q = |t: f64| Vector4::new(0.3 * t * t, 0.2 * (3.0 * t).sin(), -0.4 * t, 0.5 + t);
        let qd = |t: f64| Vector4::new(0.6 * t, 0.6 * (3.0 * t).cos(), -0.4, 1.0);
        let sigma = 1e-3;
        let dt = 1e-3;
        let mut noise = Gaussian::new(5);
        let mut filter = PostureFilter::new(0.05).unwrap();
        let (mut raw, mut filtered) = (0.0, 0.0);
        let n = 2000;
        let omega = |t: f64| {
            let p = q(t);
            euler_rate_matrix(p[1], p[2]) * qd(t).xyz()
        };
        for k in 0..n {
            let t = k as f64 * dt;
            let p = q(t);
            let mean = (omega(t - dt) + omega(t - 0.5 * dt) * 4.0 + omega(t)) / 6.0;
            let measured = p + Vector4::from_fn(|_, _| sigma * noise.sample());
            let m = Measurement {
                posture: measured,
                omega: mean,
                speeds: Vector3::new(0.0, 0.0, 1.0),
                mean_speeds: Vector3::new(0.0, 0.0, 1.0),
            };
            let est = filter.update(&m, &Vector3::zeros(), dt);
            if k > 200 {
                raw += (measured - p).norm_squared();
                filtered += (est - p).norm_squared();
            }
        }
        let gain = (raw / filtered).sqrt();
        assert!(gain > 4.0, "noise reduced only {gain}x");
        assert!(PostureFilter::new(0.0).is_err());
    }

    #[test]
    fn encoders_quantize_and_the_gyro_adds_its_bias() {
        let model = SensorModel {
            gyro_bias: [0.01, 0.0, -0.02],
            speed_resolution: 0.5,
            hinge_resolution: 0.001,
            ..Default::default()
        };
        let mut s = Sensors::new(model, 1).unwrap();
        let m = s
            .measure(
                &Vector4::new(0.1, 0.2, 0.3, 0.40049),
                &Vector3::new(1.0, 2.0, 3.0),
                &Vector3::new(10.2, -3.3, 0.1),
                &Vector3::new(10.2, -3.3, 0.1),
                &Vector3::zeros(),
                1e-3,
            )
            .unwrap();
        assert_eq!(m.speeds, Vector3::new(10.0, -3.5, 0.0));
        assert!((m.posture[3] - 0.4).abs() < 1e-12);
        assert_eq!(m.omega, Vector3::new(1.01, 2.0, 2.98));
        let bad = SensorModel {
            gyro_noise: -1.0,
            ..Default::default()
        };
        assert!(Sensors::new(bad, 0).is_err());
    }
}
