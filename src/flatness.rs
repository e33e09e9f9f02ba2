//! Differential flatness (paper Sec. III-B): flat outputs of eq. (11), their derivatives
//! (eq. 13–14), the decoupling matrix λ1..λ4 and the inverse map of eq. (15)–(16).

use nalgebra::{Vector2, Vector3, Vector4};

use crate::device::Device;
use crate::error::{Error, Result, SingularSet};
use crate::kinematics::{InputTransform, Margins};
use crate::validate::check_finite;

/// Flat outputs y = (θ, φ, ψ − f13 θ3) and their first two time derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatJet {
    pub y: Vector3<f64>,
    pub yd: Vector3<f64>,
    pub ydd: Vector3<f64>,
}

/// A state of the prolonged system (10): posture (ψ, θ, φ, θ3), rates u = (θ̇, φ̇, θ̇3) and
/// accelerations w = (θ̈, φ̈), with the rotor speeds that realise it and its margins.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatState {
    pub posture: Vector4<f64>,
    pub rates: Vector3<f64>,
    pub accels: Vector2<f64>,
    pub rotor_speeds: Vector3<f64>,
    pub margins: Margins,
}

/// λ1..λ4 of eq. (14): ÿ3 = λ1 θ̈ + λ2 φ̈ + λ3 θ̇3 + λ4.
///
/// λ4 uses the first derivatives ḟ11, ḟ12 (docs/theory.md §3: the paper prints f̈11, f̈12; the
/// derivative of ẏ3 has ḟ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decoupling {
    pub lambda: [f64; 4],
}

impl Decoupling {
    /// From the input transformation, θ3 and (θ̇, φ̇).
    #[inline]
    pub fn new(it: &InputTransform, theta3: f64, theta_dot: f64, phi_dot: f64) -> Self {
        let (u1, u2) = (theta_dot, phi_dot);
        let f13t_dot = it.f_theta_theta[2] * u1 + it.f_theta_phi[2] * u2;
        let f13p_dot = it.f_theta_phi[2] * u1 + it.f_phi_phi[2] * u2;
        let l1 = it.f[0] - it.f_theta[2] * theta3;
        let l2 = it.f[1] - it.f_phi[2] * theta3;
        let l3 = -it.f_dot(2, u1, u2);
        let l4 = it.f_dot(0, u1, u2) * u1 + it.f_dot(1, u1, u2) * u2
            - theta3 * (f13t_dot * u1 + f13p_dot * u2);
        Decoupling {
            lambda: [l1, l2, l3, l4],
        }
    }

    /// ÿ3 for accelerations w and hinge rate θ̇3 (eq. 14).
    #[inline]
    pub fn y3_ddot(&self, accels: &Vector2<f64>, theta3_dot: f64) -> f64 {
        let l = &self.lambda;
        l[0] * accels[0] + l[1] * accels[1] + l[2] * theta3_dot + l[3]
    }

    /// θ̇3 that yields ÿ3 = `y3_ddot` (the third row of eq. 14 solved for u3); λ3 ≠ 0 needed.
    #[inline]
    pub fn theta3_dot(&self, accels: &Vector2<f64>, y3_ddot: f64) -> f64 {
        let l = &self.lambda;
        (y3_ddot - l[0] * accels[0] - l[1] * accels[1] - l[3]) / l[2]
    }
}

impl Device {
    fn checked_transform(
        &self,
        theta: f64,
        phi: f64,
        u1: f64,
        u2: f64,
    ) -> Result<(InputTransform, Margins)> {
        let it = self.input_transform(theta, phi)?;
        let margins = Margins {
            cos_theta: crate::math::cos(theta),
            d: it.d / self.an_norm(),
            f13_dot: it.f13_dot_margin(u1, u2),
        };
        crate::kinematics::check_margin(SingularSet::FlatMap, margins.f13_dot)?;
        Ok((it, margins))
    }

    /// Forward map: posture (ψ, θ, φ, θ3), rates (θ̇, φ̇, θ̇3), accelerations (θ̈, φ̈) → flat
    /// outputs and derivatives (eq. 11, 13, 14). Fails on any singular set (on ḟ13 = 0 the
    /// map is not invertible).
    pub fn to_flat(
        &self,
        posture: &Vector4<f64>,
        rates: &Vector3<f64>,
        accels: &Vector2<f64>,
    ) -> Result<FlatJet> {
        check_finite(
            "state",
            posture.iter().chain(rates.iter()).chain(accels.iter()),
        )?;
        let (it, _) = self.checked_transform(posture[1], posture[2], rates[0], rates[1])?;
        self.forward(&it, posture, rates, accels)
    }

    /// The forward map of [`Device::to_flat`] where only what its formulas need is
    /// regular (cos θ ≠ 0, D ≠ 0): eq. (11), (13), (14) do not divide by ḟ13, so it also
    /// holds where ḟ13 = 0 (at rest, say), where the map is not invertible. The flat
    /// outputs of a plan that starts or ends at rest.
    pub fn to_flat_unchecked(
        &self,
        posture: &Vector4<f64>,
        rates: &Vector3<f64>,
        accels: &Vector2<f64>,
    ) -> Result<FlatJet> {
        check_finite(
            "state",
            posture.iter().chain(rates.iter()).chain(accels.iter()),
        )?;
        let it = self.input_transform(posture[1], posture[2])?;
        self.forward(&it, posture, rates, accels)
    }

    fn forward(
        &self,
        it: &InputTransform,
        posture: &Vector4<f64>,
        rates: &Vector3<f64>,
        accels: &Vector2<f64>,
    ) -> Result<FlatJet> {
        let (psi, theta, phi, theta3) = (posture[0], posture[1], posture[2], posture[3]);
        let (u1, u2, u3) = (rates[0], rates[1], rates[2]);
        let dec = Decoupling::new(it, theta3, u1, u2);
        let y3 = psi - it.f[2] * theta3;
        let y3d = it.f[0] * u1 + it.f[1] * u2 - it.f_dot(2, u1, u2) * theta3;
        let jet = FlatJet {
            y: Vector3::new(theta, phi, y3),
            yd: Vector3::new(u1, u2, y3d),
            ydd: Vector3::new(accels[0], accels[1], dec.y3_ddot(accels, u3)),
        };
        Error::check_output(
            "flat outputs",
            [&jet.y[2], &jet.yd[2], &jet.ydd[2]],
            posture.iter().chain(rates.iter()).chain(accels.iter()),
        )?;
        Ok(jet)
    }

    /// Inverse map (eq. 15–16, and θ̇3 from the third row of eq. 14): flat outputs and two
    /// derivatives → posture, rates, accelerations and rotor speeds.
    pub fn from_flat(&self, jet: &FlatJet) -> Result<FlatState> {
        check_finite(
            "state",
            jet.y.iter().chain(jet.yd.iter()).chain(jet.ydd.iter()),
        )?;
        let (theta, phi) = (jet.y[0], jet.y[1]);
        let (u1, u2) = (jet.yd[0], jet.yd[1]);
        let (it, margins) = self.checked_transform(theta, phi, u1, u2)?;
        let f13_dot = it.f_dot(2, u1, u2);
        let theta3 = -(jet.yd[2] - it.f[0] * u1 - it.f[1] * u2) / f13_dot;
        let psi = jet.y[2] + it.f[2] * theta3;
        let accels = Vector2::new(jet.ydd[0], jet.ydd[1]);
        let u3 = Decoupling::new(&it, theta3, u1, u2).theta3_dot(&accels, jet.ydd[2]);
        let rates = Vector3::new(u1, u2, u3);
        let state = FlatState {
            posture: Vector4::new(psi, theta, phi, theta3),
            rates,
            accels,
            rotor_speeds: self.rotor_speeds_with(&it, theta, phi, &rates),
            margins,
        };
        Error::check_output(
            "state from the flat outputs",
            [&psi, &theta3, &u3]
                .into_iter()
                .chain(state.rotor_speeds.iter()),
            jet.y.iter().chain(jet.yd.iter()).chain(jet.ydd.iter()),
        )?;
        Ok(state)
    }

    /// λ1..λ4 at a state (eq. 14). Fails on cos θ = 0 or D = 0.
    pub fn decoupling(
        &self,
        theta: f64,
        phi: f64,
        theta3: f64,
        theta_dot: f64,
        phi_dot: f64,
    ) -> Result<Decoupling> {
        check_finite("state", [theta, phi, theta3, theta_dot, phi_dot].iter())?;
        let it = self.input_transform(theta, phi)?;
        let dec = Decoupling::new(&it, theta3, theta_dot, phi_dot);
        Error::check_output(
            "decoupling lambda",
            dec.lambda.iter(),
            [&theta3, &theta_dot, &phi_dot],
        )?;
        Ok(dec)
    }
}
