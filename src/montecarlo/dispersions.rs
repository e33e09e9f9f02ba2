//! The random dispersions of a study: [`Dispersions`] (standard deviations and ranges), its
//! named presets and their validation.

use core::f64::consts::PI;

use super::error::{invalid, MonteCarloError};
use crate::sensors::AttitudeSource;

/// Standard deviations and ranges of the random dispersions. Angles in rad, lengths in m,
/// times in s. The default is no dispersion at all.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dispersions {
    /// σ of the initial posture error on (ψ, θ, φ, θ3) (rad).
    pub initial_error: [f64; 4],
    /// σ of each body's relative mass error (the plant's mass is m (1 + σ z)).
    pub mass_rel: f64,
    /// σ of each body's centre-of-mass offset, per axis (m).
    pub com: f64,
    /// Range (lo, hi) of the actuator time constants (s), uniform, drawn per actuator.
    pub lag: (f64, f64),
    /// σ of the sensor noise on (ψ, θ, φ, θ3) (rad).
    pub sensor_noise: [f64; 4],
    /// The adaptive loop's sensors ([`ControllerKind::Adaptive`]; the other loops see the
    /// posture with `sensor_noise`): σ of the gyro's noise per sample (rad/s), σ of its
    /// bias per axis, drawn per run (rad/s), the encoders' speed resolution (rad/s) and
    /// the hinge encoder's resolution (rad).
    ///
    /// [`ControllerKind::Adaptive`]: super::ControllerKind::Adaptive
    pub gyro_noise: f64,
    pub gyro_bias: f64,
    pub speed_resolution: f64,
    pub hinge_resolution: f64,
    /// Where the adaptive loop's attitude comes from; with [`AttitudeSource::Gyro`] the
    /// release estimate is off by N(0, `release_error`²) per angle (rad), drawn per run.
    pub attitude: AttitudeSource,
    pub release_error: f64,
}

fn sigma_ok(what: &'static str, v: f64) -> Result<(), MonteCarloError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(
            what,
            format!("{what}: a standard deviation must be finite and >= 0, got {v}"),
        ))
    }
}

/// Largest σ (rad) of an initial error: π/10, so that a draw beyond half a turn (an error a
/// run cannot start from) is a 10σ event.
pub const MAX_INITIAL_ERROR_SIGMA: f64 = core::f64::consts::PI / 10.0;

/// Names of the presets of [`Dispersions::preset`].
pub const PRESETS: [&str; 2] = ["default", "realistic"];

impl Dispersions {
    /// A named set of dispersions (see [`PRESETS`]):
    /// - `"default"`: 0.5° initial error per angle, 1 % mass, 0.5 mm centre of mass, lag
    ///   uniform 0–0.1 ms, 0.005° sensor noise;
    /// - `"realistic"`: 1° initial error, 5 % mass, 2 mm centre of mass, lag 0–5 ms, 0.05°
    ///   sensor noise; for the adaptive loop a gyro with 3e-3 rad/s (0.17°/s) noise per
    ///   sample and a bias of σ 0.1°/s per axis, speed encoders of 0.1 rad/s and a hinge
    ///   encoder of 0.01° resolution, the attitude measured (with the 0.05° noise).
    pub fn preset(name: &str) -> Option<Dispersions> {
        let deg = PI / 180.0;
        match name {
            "default" => Some(Dispersions {
                initial_error: [0.5 * deg; 4],
                mass_rel: 0.01,
                com: 0.0005,
                lag: (0.0, 1e-4),
                sensor_noise: [0.005 * deg; 4],
                ..Dispersions::default()
            }),
            "realistic" => Some(Dispersions {
                initial_error: [deg; 4],
                mass_rel: 0.05,
                com: 0.002,
                lag: (0.0, 0.005),
                sensor_noise: [0.05 * deg; 4],
                gyro_noise: 3e-3,
                gyro_bias: 0.1 * deg,
                speed_resolution: 0.1,
                hinge_resolution: 0.01 * deg,
                attitude: AttitudeSource::Direct,
                release_error: 0.0,
            }),
            _ => None,
        }
    }

    /// Every σ finite and ≥ 0, the initial errors' at most [`MAX_INITIAL_ERROR_SIGMA`]; the
    /// lag range finite with 0 ≤ lo ≤ hi.
    pub fn validate(&self) -> Result<(), MonteCarloError> {
        for &s in &self.initial_error {
            sigma_ok("initial_error", s)?;
            if s > MAX_INITIAL_ERROR_SIGMA {
                return Err(invalid(
                    "initial_error",
                    format!(
                        "initial_error: a standard deviation of {s} rad ({:.1} deg) draws errors \
                         beyond half a turn, which no run can start from (a replay of such a run \
                         is refused); at most pi/10 = {MAX_INITIAL_ERROR_SIGMA:.4} rad (18 deg)",
                        s.to_degrees()
                    ),
                ));
            }
        }
        sigma_ok("mass_rel", self.mass_rel)?;
        sigma_ok("com", self.com)?;
        for &s in &self.sensor_noise {
            sigma_ok("sensor_noise", s)?;
        }
        sigma_ok("gyro_noise", self.gyro_noise)?;
        sigma_ok("gyro_bias", self.gyro_bias)?;
        sigma_ok("speed_resolution", self.speed_resolution)?;
        sigma_ok("hinge_resolution", self.hinge_resolution)?;
        sigma_ok("release_error", self.release_error)?;
        let (lo, hi) = self.lag;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0) {
            return Err(invalid(
                "lag",
                format!("lag: the range must be finite with lo >= 0, got ({lo}, {hi})"),
            ));
        }
        if lo > hi {
            return Err(invalid(
                "lag",
                format!("lag: the range needs lo <= hi, got lo = {lo} > hi = {hi}"),
            ));
        }
        Ok(())
    }
}
