//! What the hardware gives each actuator: rotor 1, rotor 2 and the hinge motor.
//!
//! A motor has a maximum speed and a maximum torque. Under H = 0 (eq. 3–5) the torque on
//! actuator i is J_i (θ̈_i + e_i·ω̇0), J_i its axial inertia; the base's angular acceleration
//! is smaller than the rotors' by the ratio of their inertias (J1/A_xx ≈ 1e-3 on the paper's
//! laptop), so the torque limit is taken as the acceleration limit θ̈_i ≤ τ_i / J_i. An
//! acceleration limit may also be given directly; the tighter of the two applies.

use crate::error::{Error, Result};

/// The names of the three actuators, in the order of every per-actuator array.
pub const ACTUATOR_NAMES: [&str; 3] = ["rotor 1", "rotor 2", "hinge"];

/// Per-actuator limits of the hardware (rotor 1, rotor 2, hinge); `None` = not limited.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ActuatorLimits {
    /// Maximum |speed| (rad/s) relative to the base.
    pub max_speed: [Option<f64>; 3],
    /// Maximum |torque| of the motor (N m).
    pub max_torque: [Option<f64>; 3],
    /// Maximum |acceleration| (rad/s²), where it is known directly.
    pub max_accel: [Option<f64>; 3],
}

impl ActuatorLimits {
    /// No limit on any actuator.
    pub const NONE: ActuatorLimits = ActuatorLimits {
        max_speed: [None; 3],
        max_torque: [None; 3],
        max_accel: [None; 3],
    };

    /// Whether any limit is set.
    pub fn any(&self) -> bool {
        [self.max_speed, self.max_torque, self.max_accel]
            .iter()
            .flatten()
            .any(Option::is_some)
    }

    /// Every limit that is set must be positive and finite.
    pub fn validate(&self) -> Result<()> {
        let groups: [(&'static str, &[Option<f64>; 3]); 3] = [
            ("actuator max_speed", &self.max_speed),
            ("actuator max_torque", &self.max_torque),
            ("actuator max_accel", &self.max_accel),
        ];
        for (what, values) in groups {
            for v in values.iter().flatten() {
                if !(v.is_finite() && *v > 0.0) {
                    return Err(Error::InvalidParameter {
                        what,
                        value: *v,
                        reason: "must be positive and finite (leave it out for no limit)",
                    });
                }
            }
        }
        Ok(())
    }

    /// The acceleration limits (rad/s²) with axial inertias `j` (kg m²): the tighter of
    /// τ_i / J_i and the direct limit.
    pub fn accel_limits(&self, j: [f64; 3]) -> [Option<f64>; 3] {
        core::array::from_fn(|i| tighter(self.max_torque[i].map(|t| t / j[i]), self.max_accel[i]))
    }
}

/// The tighter of two optional limits: the smaller where both are set, else the one that is
/// (`None` = unlimited).
pub fn tighter(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_and_direct_limits_combine_to_the_tighter() {
        let a = ActuatorLimits {
            max_torque: [Some(0.01), None, Some(2.0)],
            max_accel: [Some(1e4), Some(50.0), None],
            ..ActuatorLimits::NONE
        };
        let lim = a.accel_limits([1e-6, 1e-4, 0.5]);
        assert_eq!(lim, [Some(1e4), Some(50.0), Some(4.0)]);
        assert!(a.any() && !ActuatorLimits::NONE.any());
        assert!(a.validate().is_ok());
        let bad = ActuatorLimits {
            max_speed: [None, Some(-1.0), None],
            ..ActuatorLimits::NONE
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("max_speed"));
    }
}
