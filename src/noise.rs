//! Seeded, deterministic measurement noise without `std`: a SplitMix64 generator, Gaussian
//! samples by the Box–Muller transform, and a posture sensor that adds them.

use core::f64::consts::TAU;

use nalgebra::Vector4;

use crate::error::Result;
use crate::math::{ln, sincos, sqrt};
use crate::validate::non_negative;

/// SplitMix64 (Steele, Lea, Flood 2014): 64-bit state, full period 2⁶⁴.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// Next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: 53 random bits.
    #[inline]
    pub fn next_open01(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Standard normal samples (Box–Muller on [`SplitMix64`]); the second value of each pair is
/// kept for the next call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    rng: SplitMix64,
    spare: Option<f64>,
}

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Gaussian {
            rng: SplitMix64::new(seed),
            spare: None,
        }
    }

    /// One N(0, 1) sample.
    pub fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = sqrt(-2.0 * ln(self.rng.next_open01()));
        let (s, c) = sincos(TAU * self.rng.next_open01());
        self.spare = Some(r * s);
        r * c
    }
}

/// A posture sensor with independent Gaussian noise of standard deviation `sigma` (rad) on
/// (ψ, θ, φ, θ3). The same seed gives the same noise sequence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    sigma: Vector4<f64>,
    noise: Gaussian,
}

impl Sensor {
    pub fn new(sigma: Vector4<f64>, seed: u64) -> Result<Self> {
        for &s in sigma.iter() {
            non_negative("sensor sigma", s)?;
        }
        Ok(Sensor {
            sigma,
            noise: Gaussian::new(seed),
        })
    }

    /// Standard deviations on (ψ, θ, φ, θ3).
    pub fn sigma(&self) -> &Vector4<f64> {
        &self.sigma
    }

    /// A measurement of `posture`.
    pub fn measure(&mut self, posture: &Vector4<f64>) -> Vector4<f64> {
        Vector4::from_fn(|i, _| posture[i] + self.sigma[i] * self.noise.sample())
    }
}
