//! Pointwise quantities of a trajectory sample and their gradients in the sample state
//! s = (θ, φ, θ3, θ̇, φ̇, θ̇3): ψ̇ (eq. 7), rotor speeds (H = 0, eq. 5), ḟ13 and D (docs/theory.md).

use nalgebra::{Matrix3, Vector3};

use crate::device::Device;
use crate::kinematics::euler_rate_matrix_trig;

/// Index of each component of the sample state.
pub(crate) const THETA: usize = 0;
pub(crate) const PHI: usize = 1;
pub(crate) const THETA_DOT: usize = 3;
pub(crate) const PHI_DOT: usize = 4;
pub(crate) const THETA3_DOT: usize = 5;

pub(crate) type Grad = [f64; 6];

pub(crate) struct Point {
    pub psi_dot: f64,
    pub g_psi_dot: Grad,
    pub speeds: [f64; 3],
    pub g_speeds: [Grad; 3],
    /// Hessian of ψ̇ in s (row-major 6 × 6).
    pub h_psi_dot: [f64; 36],
    pub f13_dot: f64,
    pub g_f13_dot: Grad,
    /// D(θ, φ)/|A n| (eq. 7) and its gradient.
    pub d: f64,
    pub g_d: Grad,
}

/// How much of a [`Point`] to compute: the derivative fields not asked for are zero.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Order {
    /// ψ̇, the speeds and ḟ13 only.
    Values,
    /// And their gradients.
    Gradients,
    /// And the Hessian of ψ̇.
    Hessian,
}

/// ∂M/∂θ and ∂M/∂φ of eq. (1) from (sin θ, cos θ, sin φ, cos φ).
fn euler_rate_partials([st, ct, sp, cp]: [f64; 4]) -> (Matrix3<f64>, Matrix3<f64>) {
    let dt = Matrix3::new(-st * cp, 0.0, 0.0, st * sp, 0.0, 0.0, ct, 0.0, 0.0);
    let dp = Matrix3::new(-ct * sp, cp, 0.0, -ct * cp, -sp, 0.0, 0.0, 0.0, 0.0);
    (dt, dp)
}

/// Pointwise quantities at `s` up to `order`; `None` exactly on D = 0.
pub(crate) fn point(dev: &Device, s: &[f64; 6], order: Order) -> Option<Point> {
    let (th, ph) = (s[THETA], s[PHI]);
    let (u1, u2, u3) = (s[THETA_DOT], s[PHI_DOT], s[THETA3_DOT]);
    let it = dev.input_transform_unchecked(th, ph)?;
    let f = it.f;
    let psi_dot = f[0] * u1 + f[1] * u2 + f[2] * u3;
    let f13_dot = it.f_theta[2] * u1 + it.f_phi[2] * u2;
    let d = it.d / dev.an_norm();
    if order == Order::Values {
        let w = dev.rotor_speeds_trig::<false>(psi_dot, &it.sin_cos, &Vector3::new(u1, u2, u3));
        return Some(Point {
            psi_dot,
            g_psi_dot: [0.0; 6],
            h_psi_dot: [0.0; 36],
            speeds: [w[0], w[1], w[2]],
            g_speeds: [[0.0; 6]; 3],
            f13_dot,
            g_f13_dot: [0.0; 6],
            d,
            g_d: [0.0; 6],
        });
    }
    let mut g_psi_dot = [0.0; 6];
    g_psi_dot[THETA] = it.f_theta[0] * u1 + it.f_theta[1] * u2 + it.f_theta[2] * u3;
    g_psi_dot[PHI] = it.f_phi[0] * u1 + it.f_phi[1] * u2 + it.f_phi[2] * u3;
    g_psi_dot[THETA_DOT] = f[0];
    g_psi_dot[PHI_DOT] = f[1];
    g_psi_dot[THETA3_DOT] = f[2];

    let mut h_psi_dot = [0.0; 36];
    if order == Order::Hessian {
        let mut set = |i: usize, j: usize, v: f64| {
            h_psi_dot[i * 6 + j] = v;
            h_psi_dot[j * 6 + i] = v;
        };
        let dot = |a: &[f64; 3]| a[0] * u1 + a[1] * u2 + a[2] * u3;
        set(THETA, THETA, dot(&it.f_theta_theta));
        set(THETA, PHI, dot(&it.f_theta_phi));
        set(PHI, PHI, dot(&it.f_phi_phi));
        for (k, uk) in [THETA_DOT, PHI_DOT, THETA3_DOT].into_iter().enumerate() {
            set(THETA, uk, it.f_theta[k]);
            set(PHI, uk, it.f_phi[k]);
        }
    }

    // Rotor speeds w = K M (ψ̇, θ̇, φ̇) for rotors 1, 2; w3 = θ̇3.
    let k = dev.rotor_gain();
    let m = euler_rate_matrix_trig(&it.sin_cos);
    let (m_t, m_p) = euler_rate_partials(it.sin_cos);
    let v = Vector3::new(psi_dot, u1, u2);
    let km = k * m;
    let w = dev.rotor_speeds_trig::<false>(psi_dot, &it.sin_cos, &Vector3::new(u1, u2, u3));
    let e1 = Vector3::x();
    let dw = [
        k * (m_t * v) + km * e1 * g_psi_dot[THETA],
        k * (m_p * v) + km * e1 * g_psi_dot[PHI],
        Vector3::zeros(),
        km * Vector3::new(f[0], 1.0, 0.0),
        km * Vector3::new(f[1], 0.0, 1.0),
        km * Vector3::new(f[2], 0.0, 0.0),
    ];
    let mut g_speeds = [[0.0; 6]; 3];
    for (i, g) in g_speeds.iter_mut().take(2).enumerate() {
        for (j, d) in dw.iter().enumerate() {
            g[j] = d[i];
        }
    }
    g_speeds[2][THETA3_DOT] = 1.0;

    let mut g_f13_dot = [0.0; 6];
    g_f13_dot[THETA] = it.f_theta_theta[2] * u1 + it.f_theta_phi[2] * u2;
    g_f13_dot[PHI] = it.f_theta_phi[2] * u1 + it.f_phi_phi[2] * u2;
    g_f13_dot[THETA_DOT] = it.f_theta[2];
    g_f13_dot[PHI_DOT] = it.f_phi[2];
    let mut g_d = [0.0; 6];
    g_d[THETA] = it.d_theta / dev.an_norm();
    g_d[PHI] = it.d_phi / dev.an_norm();
    Some(Point {
        psi_dot,
        g_psi_dot,
        h_psi_dot,
        speeds: [w[0], w[1], u3],
        g_speeds,
        f13_dot,
        g_f13_dot,
        d,
        g_d,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_match_central_differences() {
        let dev = Device::new(
            crate::Body::cuboid(0.7, [0.3, 0.2, 0.02], [0.12, 0.01, 0.004]),
            crate::Body::cylinder(0.15, 0.1, 0.01, [0.14, -0.02, 0.01]),
            crate::Body::cylinder(0.12, 0.015, 0.05, [-0.02, 0.03, -0.01]),
            crate::Body::cylinder(0.25, 0.2, 0.008, [0.01, -0.06, 0.02]),
        )
        .unwrap();
        let s = [0.3, -0.2, 0.4, 0.7, -0.5, 1.1];
        let p = point(&dev, &s, Order::Hessian).unwrap();
        // The lower orders agree with the full point on what they compute.
        let (v, g) = (
            point(&dev, &s, Order::Values).unwrap(),
            point(&dev, &s, Order::Gradients).unwrap(),
        );
        for q in [&v, &g] {
            assert_eq!(q.psi_dot.to_bits(), p.psi_dot.to_bits());
            assert_eq!(q.f13_dot.to_bits(), p.f13_dot.to_bits());
            assert_eq!(q.d.to_bits(), p.d.to_bits());
            assert_eq!(q.speeds, p.speeds);
        }
        assert_eq!(g.g_psi_dot, p.g_psi_dot);
        assert_eq!(g.g_speeds, p.g_speeds);
        assert_eq!(g.g_f13_dot, p.g_f13_dot);
        assert_eq!(g.g_d, p.g_d);
        // D/|A n| against the device's own D (an independent evaluation).
        assert!((p.d - dev.d(s[0], s[1]) / dev.an_norm()).abs() < 1e-15);
        let h = 1e-6;
        for j in 0..6 {
            let (mut sp, mut sm) = (s, s);
            sp[j] += h;
            sm[j] -= h;
            let (a, b) = (
                point(&dev, &sp, Order::Hessian).unwrap(),
                point(&dev, &sm, Order::Hessian).unwrap(),
            );
            let fd = |x: f64, y: f64| (x - y) / (2.0 * h);
            let close = |an: f64, fd: f64| (an - fd).abs() <= 1e-6 * (1.0 + fd.abs());
            assert!(
                close(p.g_psi_dot[j], fd(a.psi_dot, b.psi_dot)),
                "psi_dot {j}"
            );
            for i in 0..6 {
                let want = fd(a.g_psi_dot[i], b.g_psi_dot[i]);
                assert!(
                    close(p.h_psi_dot[i * 6 + j], want),
                    "psi_dot hessian {i}{j}"
                );
            }
            assert!(
                close(p.g_f13_dot[j], fd(a.f13_dot, b.f13_dot)),
                "f13_dot {j}"
            );
            assert!(close(p.g_d[j], fd(a.d, b.d)), "d {j}");
            for i in 0..3 {
                let want = fd(a.speeds[i], b.speeds[i]);
                assert!(
                    close(p.g_speeds[i][j], want),
                    "speed {i} wrt {j}: {} vs {want}",
                    p.g_speeds[i][j]
                );
            }
        }
    }
}
