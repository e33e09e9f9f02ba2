//! One run's draw: the per-run random stream ([`run_seed`]), the dispersion values drawn
//! from it in a fixed order ([`Draw`], [`draw`]) and the plant that a draw makes.

use core::f64::consts::TAU;

use super::dispersions::Dispersions;
use super::error::MonteCarloError;
use crate::device::{Body, Device, Shape};
use crate::error::Error;
use crate::noise::SplitMix64;
use crate::plant::Actuator;

/// At most this many device draws per run before the dispersions are reported as unusable.
pub const MAX_DEVICE_DRAWS: usize = 1000;

/// The dispersion values drawn for one run: everything needed to re-run it exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Draw {
    /// Added to the plan's start posture (ψ, θ, φ, θ3) (rad).
    pub initial_error: [f64; 4],
    /// Plant mass / nominal mass per body (base, rotor 1, rotor 2, hinge).
    pub mass_factor: [f64; 4],
    /// Plant centre of mass − nominal, per body (m, in F0).
    pub com_offset: [[f64; 3]; 4],
    /// Actuator time constants (rotor 1, rotor 2, hinge) (s).
    pub lag: [f64; 3],
    /// Seed of the run's sensor noise.
    pub sensor_seed: u64,
    /// Device draws rejected before this one.
    pub rejected: usize,
    /// The gyro's bias (rad/s) and the release estimate's error on (ψ, θ, φ) (rad), drawn
    /// after the device (the adaptive loop's sensors).
    pub gyro_bias: [f64; 3],
    pub release_error: [f64; 3],
}

impl Draw {
    /// The plant's device: the nominal bodies with this draw's masses and centres of mass,
    /// and the nominal motors' limits.
    pub fn plant_device(&self, nominal: &Device) -> Result<Device, Error> {
        let b = nominal.bodies();
        let p = |k: usize| perturb(&b[k], self.mass_factor[k], self.com_offset[k]);
        Device::new(p(0), p(1), p(2), p(3))?.with_actuators(*nominal.actuators())
    }

    /// The plant's actuators: servos with this draw's lags (saturated at the device's motor
    /// speed limits by the plant, [`crate::Plant::with_actuators`]).
    pub fn actuators(&self) -> [Actuator; 3] {
        self.lag.map(|tau| Actuator {
            time_constant: tau,
            limit: None,
        })
    }
}

fn perturb(body: &Body, factor: f64, offset: [f64; 3]) -> Body {
    let shape = match body.shape {
        Shape::Inertia { tensor } => Shape::Inertia {
            tensor: tensor.map(|row| row.map(|x| x * factor)),
        },
        other => other,
    };
    Body {
        mass: body.mass * factor,
        shape,
        com: [0, 1, 2].map(|i| body.com[i] + offset[i]),
    }
}

/// The SplitMix64 finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `index`'s random stream: a hash of (`seed`, `index`), so the streams of
/// different runs start far apart and do not overlap in practice.
pub fn run_seed(seed: u64, index: u64) -> u64 {
    mix(mix(seed ^ 0x6A09_E667_F3BC_C909).wrapping_add(mix(index.wrapping_add(1))))
}

/// Uniform and normal samples on one SplitMix64 stream.
struct Stream(SplitMix64);

impl Stream {
    fn uniform(&mut self) -> f64 {
        self.0.next_open01()
    }

    /// One N(0, 1) sample (Box–Muller, the cosine branch only: one sample per two draws,
    /// so the stream position of every later draw is fixed).
    fn normal(&mut self) -> f64 {
        let r = (-2.0 * self.uniform().ln()).sqrt();
        r * (TAU * self.uniform()).cos()
    }
}

/// Draw the dispersions of run `index` (see the module documentation for the order).
pub fn draw(
    dispersions: &Dispersions,
    nominal: &Device,
    seed: u64,
    index: u64,
) -> Result<Draw, MonteCarloError> {
    let d = dispersions;
    let mut s = Stream(SplitMix64::new(run_seed(seed, index)));
    let initial_error = d.initial_error.map(|sigma| sigma * s.normal());
    let (lo, hi) = d.lag;
    let lag = [(); 3].map(|_| lo + (hi - lo) * s.uniform());
    let sensor_seed = s.0.next_u64();
    let mut last = None;
    for rejected in 0..MAX_DEVICE_DRAWS {
        let mass_factor = [(); 4].map(|_| 1.0 + d.mass_rel * s.normal());
        let com_offset = [(); 4].map(|_| [(); 3].map(|_| d.com * s.normal()));
        let candidate = Draw {
            initial_error,
            mass_factor,
            com_offset,
            lag,
            sensor_seed,
            rejected,
            gyro_bias: [0.0; 3],
            release_error: [0.0; 3],
        };
        match candidate.plant_device(nominal) {
            Ok(_) => {
                let gyro_bias = [(); 3].map(|_| d.gyro_bias * s.normal());
                let release_error = [(); 3].map(|_| d.release_error * s.normal());
                return Ok(Draw {
                    gyro_bias,
                    release_error,
                    ..candidate
                });
            }
            Err(e) => last = Some(e),
        }
    }
    Err(MonteCarloError::Rejected {
        index,
        draws: MAX_DEVICE_DRAWS,
        last: last.expect("MAX_DEVICE_DRAWS > 0"),
    })
}
