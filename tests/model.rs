#![allow(clippy::needless_range_loop)]
//! Device model, kinematics and flatness maps against independent routes.

use flatfall::{Body, Device, Error, SingularSet};
use nalgebra::{Matrix3, Vector2, Vector3, Vector4};
use proptest::prelude::*;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

#[test]
fn paper_laptop_matches_design_figures() {
    let dev = Device::paper_laptop();
    let a = dev.a();
    let expect = Matrix3::new(
        5.133e-3, -1.714e-3, 0.0, -1.714e-3, 1.4489e-2, 0.0, 0.0, 0.0, 1.9591e-2,
    );
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (a[(i, j)] - expect[(i, j)]).abs() < 1.5e-6,
                "A[{i}{j}] = {}",
                a[(i, j)]
            );
        }
    }
    let j = dev.axial_inertias();
    assert!(
        (j - Vector3::new(3.6e-6, 1.8e-4, 5.4e-6)).abs().max() < 1e-12,
        "J = {j}"
    );
    let an = dev.an();
    assert!((an[0] / an[1] - (-0.118)).abs() < 1e-3);
    let it = dev.input_transform(deg(20.0), deg(20.0)).unwrap();
    assert!(
        (it.f[0] - 2.1115).abs() < 1e-3 && it.f[1].abs() < 1e-15,
        "{:?}",
        it.f
    );
    assert!((it.f[2] - 8.751e-4).abs() < 1e-6, "{:?}", it.f);
    let it0 = dev.input_transform(0.0, 0.0).unwrap();
    assert!(
        (it0.f[0] - 8.4519).abs() < 1e-3 && (it0.f[2] - 3.15e-3).abs() < 1e-5,
        "{:?}",
        it0.f
    );
}

/// Two bodies that carry mass away from C* (rotors placed at C*): A by hand.
#[test]
fn hand_computed_two_body_case() {
    // Base 1 kg box 0.2 × 0.1 × 0.05 at (0.1, 0, 0); hinge 0.5 kg cylinder L 0.3, r 0.01 at
    // (−0.2, 0, 0): C* = 0. Rotors: 0.01 kg cylinders at the origin.
    let dev = Device::new(
        Body::cuboid(1.0, [0.2, 0.1, 0.05], [0.1, 0.0, 0.0]),
        Body::cylinder(0.01, 0.02, 0.01, [0.0, 0.0, 0.0]),
        Body::cylinder(0.01, 0.01, 0.02, [0.0, 0.0, 0.0]),
        Body::cylinder(0.5, 0.3, 0.01, [-0.2, 0.0, 0.0]),
    )
    .unwrap();
    assert!(dev.centre_of_mass().norm() < 1e-15);
    let base = [
        (0.1f64.powi(2) + 0.05f64.powi(2)) / 12.0,
        (0.2f64.powi(2) + 0.05f64.powi(2)) / 12.0,
        (0.2f64.powi(2) + 0.1f64.powi(2)) / 12.0,
    ];
    // rotor 1 axis x: axial m r²/2, transverse m(3r² + L²)/12.
    let r1 = [
        0.01 * 1e-4 / 2.0,
        0.01 * (3e-4 + 4e-4) / 12.0,
        0.01 * (3e-4 + 4e-4) / 12.0,
    ];
    // rotor 2 axis z.
    let r2 = [
        0.01 * (3.0 * 4e-4 + 1e-4) / 12.0,
        0.01 * (3.0 * 4e-4 + 1e-4) / 12.0,
        0.01 * 4e-4 / 2.0,
    ];
    // hinge axis y.
    let h = [
        0.5 * (3e-4 + 0.09) / 12.0,
        0.5 * 1e-4 / 2.0,
        0.5 * (3e-4 + 0.09) / 12.0,
    ];
    // Parallel-axis terms: 1 kg at 0.1 m and 0.5 kg at 0.2 m along x → (0, 0.03, 0.03).
    let shift = [0.0, 0.01 + 0.02, 0.01 + 0.02];
    for k in 0..3 {
        let want = base[k] + r1[k] + r2[k] + h[k] + shift[k];
        assert!(
            (dev.a()[(k, k)] - want).abs() < 1e-15,
            "A[{k}{k}] {} vs {want}",
            dev.a()[(k, k)]
        );
    }
    assert!(dev.a().off_diagonal_abs_max() < 1e-18);
    let b = dev.b();
    assert_eq!((b[(0, 0)], b[(2, 1)], b[(1, 2)]), (r1[0], r2[2], h[1]));
    // A diagonal: a = A n = −A_yy y0, so f11 = −a2 cφ/D with D = −a2 cθ (−sφ)... at φ = 0,
    // D = a1 cθ = 0: this layout is singular at level postures (docs/theory.md §5).
    assert!(matches!(
        dev.input_transform(0.0, 0.0),
        Err(Error::Singular {
            set: SingularSet::InputTransform,
            ..
        })
    ));
}

trait OffDiag {
    fn off_diagonal_abs_max(&self) -> f64;
}
impl OffDiag for Matrix3<f64> {
    fn off_diagonal_abs_max(&self) -> f64 {
        let mut m: f64 = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                if i != j {
                    m = m.max(self[(i, j)].abs());
                }
            }
        }
        m
    }
}

/// f11, f12, f13 from the f̄ matrix route: solve rows 2–3 of eq. (6) for θ̇1, θ̇2.
fn f_from_fbar(dev: &Device, theta: f64, phi: f64) -> [f64; 3] {
    let fb = dev.fbar(theta, phi).unwrap();
    let f = nalgebra::Matrix2::new(fb[(1, 0)], fb[(1, 1)], fb[(2, 0)], fb[(2, 1)]);
    let finv = f.try_inverse().unwrap();
    let row = nalgebra::RowVector2::new(fb[(0, 0)], fb[(0, 1)]) * finv;
    let f13 = fb[(0, 2)] - (row * Vector2::new(fb[(1, 2)], fb[(2, 2)]))[0];
    [row[0], row[1], f13]
}

fn skewed_device() -> Device {
    // Centres of mass off the axes so that every a_k and f12 is non-zero.
    Device::new(
        Body::cuboid(0.7, [0.3, 0.2, 0.02], [0.12, 0.01, 0.004]),
        Body::cylinder(0.15, 0.1, 0.01, [0.14, -0.02, 0.01]),
        Body::cylinder(0.12, 0.015, 0.05, [-0.02, 0.03, -0.01]),
        Body::cylinder(0.25, 0.2, 0.008, [0.01, -0.06, 0.02]),
    )
    .unwrap()
}

#[test]
fn closed_form_matches_fbar_route() {
    let mut worst: f64 = 0.0;
    for dev in [Device::paper_laptop(), skewed_device()] {
        for i in -8..=8 {
            for j in -8..=8 {
                let (t, p) = (deg(7.0 * i as f64), deg(9.0 * j as f64));
                let Ok(it) = dev.input_transform(t, p) else {
                    continue;
                };
                if (it.d / dev.an_norm()).abs() < 1e-3 {
                    continue;
                }
                let fr = f_from_fbar(&dev, t, p);
                for (fk, rk) in it.f.iter().zip(fr.iter()) {
                    let scale = rk.abs().max(1e-3);
                    worst = worst.max((fk - rk).abs() / scale);
                }
            }
        }
    }
    println!("closed form vs fbar route: max relative error {worst:.2e}");
    assert!(worst < 1e-10, "worst relative error {worst}");
    let it = skewed_device().input_transform(0.1, 0.2).unwrap();
    assert!(
        it.f[1].abs() > 1e-3,
        "skewed device exercises f12: {:?}",
        it.f
    );
}

#[test]
fn analytic_derivatives_match_finite_differences() {
    let dev = skewed_device();
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    for &(t, p) in &[(0.1, 0.2), (-0.4, 0.5), (0.6, -0.3), (0.3, 0.9)] {
        let it = dev.input_transform(t, p).unwrap();
        let at = |dt: f64, dp: f64| dev.input_transform(t + dt, p + dp).unwrap();
        let (tp, tm, pp, pm) = (at(h, 0.0), at(-h, 0.0), at(0.0, h), at(0.0, -h));
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-2 * it.f[2].abs().max(1e-6));
        for k in 0..3 {
            let checks = [
                (it.f_theta[k], (tp.f[k] - tm.f[k]) / (2.0 * h)),
                (it.f_phi[k], (pp.f[k] - pm.f[k]) / (2.0 * h)),
                (
                    it.f_theta_theta[k],
                    (tp.f_theta[k] - tm.f_theta[k]) / (2.0 * h),
                ),
                (
                    it.f_theta_phi[k],
                    (pp.f_theta[k] - pm.f_theta[k]) / (2.0 * h),
                ),
                (it.f_theta_phi[k], (tp.f_phi[k] - tm.f_phi[k]) / (2.0 * h)),
                (it.f_phi_phi[k], (pp.f_phi[k] - pm.f_phi[k]) / (2.0 * h)),
            ];
            for (a, fd) in checks {
                if fd.abs() > 1e-12 {
                    worst = worst.max(rel(a, fd));
                }
            }
        }
        assert!(rel(it.d_theta, (tp.d - tm.d) / (2.0 * h)) < 1e-8);
        assert!(rel(it.d_phi, (pp.d - pm.d) / (2.0 * h)) < 1e-8);
    }
    println!("analytic vs central differences: max relative error {worst:.2e}");
    assert!(worst < 1e-7, "worst {worst}");
}

#[test]
fn rotor_speeds_keep_momentum_zero_and_agree_with_fbar() {
    for dev in [Device::paper_laptop(), skewed_device()] {
        let (t, p) = (0.3, 0.4);
        let u = Vector3::new(-0.7, 0.4, 1.3);
        let wr = dev.rotor_speeds(t, p, &u).unwrap();
        let it = dev.input_transform(t, p).unwrap();
        let omega0 = flatfall::euler_rate_matrix(t, p) * Vector3::new(it.psi_dot(&u), u[0], u[1]);
        let h = dev.momentum(&omega0, &wr);
        assert!(h.norm() < 1e-12 * (dev.a() * omega0).norm(), "H = {h}");
        // Through eq. (6) the rotor speeds give back the rates.
        let q = dev.posture_rates(t, p, &wr).unwrap();
        let back = Vector4::new(it.psi_dot(&u), u[0], u[1], u[2]);
        assert!(
            (q - back).abs().max() < 1e-10 * back.abs().max(),
            "{q} vs {back}"
        );
    }
}

#[test]
fn lambda4_matches_finite_difference_of_y3_dot() {
    // Along θ(t), φ(t), θ3(t) smooth: ÿ3 from eq. (14) vs a central difference of ẏ3.
    let dev = skewed_device();
    let traj = |t: f64| {
        let th = 0.3 - 0.2 * t + 0.1 * t * t;
        let ph = 0.2 + 0.3 * t - 0.05 * t * t * t;
        let t3 = 0.1 + 0.4 * t * t;
        let rates = Vector3::new(-0.2 + 0.2 * t, 0.3 - 0.15 * t * t, 0.8 * t);
        let acc = Vector2::new(0.2, -0.3 * t);
        (Vector4::new(0.0, th, ph, t3), rates, acc)
    };
    let h = 1e-5;
    for &t in &[0.1, 0.35, 0.7] {
        let (q, r, a) = traj(t);
        let jet = dev.to_flat(&q, &r, &a).unwrap();
        let (qp, rp, ap) = traj(t + h);
        let (qm, rm, am) = traj(t - h);
        let fd = (dev.to_flat(&qp, &rp, &ap).unwrap().yd[2]
            - dev.to_flat(&qm, &rm, &am).unwrap().yd[2])
            / (2.0 * h);
        let rel = (jet.ydd[2] - fd).abs() / fd.abs();
        assert!(
            rel < 1e-7,
            "t = {t}: ydd3 {} vs fd {fd} ({rel:.1e})",
            jet.ydd[2]
        );
    }
}

#[test]
fn singular_sets_raise_typed_errors() {
    let dev = Device::paper_laptop();
    let set_of = |e: Error| match e {
        Error::Singular { set, .. } => set,
        other => panic!("not a singularity: {other}"),
    };
    let half_pi = core::f64::consts::FRAC_PI_2;
    assert_eq!(
        set_of(dev.fbar(half_pi, 0.1).unwrap_err()),
        SingularSet::Euler
    );
    let q = Vector4::new(0.0, half_pi, 0.1, 0.1);
    let r = Vector3::new(0.1, 0.1, 0.1);
    assert_eq!(
        set_of(dev.to_flat(&q, &r, &Vector2::zeros()).unwrap_err()),
        SingularSet::Euler
    );
    // D = 0: tan φ = a1/a2 at θ = 0.
    let a = dev.an();
    let phi0 = (a[0] / a[1]).atan();
    assert!(dev.d(0.0, phi0).abs() < 1e-18);
    assert_eq!(
        set_of(dev.input_transform(0.0, phi0).unwrap_err()),
        SingularSet::InputTransform
    );
    let q = Vector4::new(0.0, 0.0, phi0, 0.1);
    assert_eq!(
        set_of(dev.to_flat(&q, &r, &Vector2::zeros()).unwrap_err()),
        SingularSet::InputTransform
    );
    // ḟ13 = 0: at rest, and along a level set of D.
    let q = Vector4::new(0.0, 0.3, 0.3, 0.1);
    let err = dev
        .to_flat(&q, &Vector3::zeros(), &Vector2::zeros())
        .unwrap_err();
    assert_eq!(set_of(err), SingularSet::FlatMap);
    let it = dev.input_transform(0.3, 0.3).unwrap();
    let tangent = Vector3::new(-it.d_phi, it.d_theta, 0.2);
    assert_eq!(
        set_of(dev.to_flat(&q, &tangent, &Vector2::zeros()).unwrap_err()),
        SingularSet::FlatMap
    );
    let jet = flatfall::FlatJet {
        y: Vector3::new(0.3, 0.3, 0.0),
        yd: tangent,
        ydd: Vector3::zeros(),
    };
    assert_eq!(
        set_of(dev.from_flat(&jet).unwrap_err()),
        SingularSet::FlatMap
    );
    // Margins name the nearest set.
    let m = dev.margins(0.0, phi0 + 1e-6, 0.1, 0.1);
    assert_eq!(m.nearest().0, SingularSet::InputTransform);
}

#[test]
fn invalid_devices_are_rejected() {
    let ok = Device::paper_laptop();
    let [b0, b1, b2, b3] = *ok.bodies();
    let bad = |r: flatfall::Result<Device>, needle: &str| {
        let e = r.unwrap_err();
        assert!(e.to_string().contains(needle), "{e} lacks {needle}");
    };
    bad(
        Device::new(Body { mass: -0.1, ..b0 }, b1, b2, b3),
        "base.mass",
    );
    bad(
        Device::new(b0, Body { mass: 0.0, ..b1 }, b2, b3),
        "rotor1.mass",
    );
    bad(
        Device::new(
            b0,
            b1,
            Body {
                mass: f64::NAN,
                ..b2
            },
            b3,
        ),
        "rotor2.mass",
    );
    bad(
        Device::new(
            b0,
            b1,
            b2,
            Body {
                com: [0.0, f64::INFINITY, 0.0],
                ..b3
            },
        ),
        "hinge.com",
    );
    bad(
        Device::new(Body::cuboid(0.8, [0.3, 0.0, 0.01], [0.0; 3]), b1, b2, b3),
        "base.size",
    );
    bad(
        Device::new(b0, Body::cylinder(0.2, 0.1, -0.01, [0.0; 3]), b2, b3),
        "rotor1.size",
    );
    // A rotor 1 that is not axisymmetric about x0.
    let lopsided = Body::with_inertia(
        0.2,
        [[1e-4, 0.0, 0.0], [0.0, 2e-4, 0.0], [0.0, 0.0, 2.5e-4]],
        [0.0; 3],
    );
    bad(Device::new(b0, lopsided, b2, b3), "not axisymmetric");
    let indefinite = Body::with_inertia(
        0.8,
        [[1e-3, 0.0, 0.0], [0.0, -1e-3, 0.0], [0.0, 0.0, 1e-3]],
        [0.0; 3],
    );
    bad(Device::new(indefinite, b1, b2, b3), "positive definite");
    let impossible = Body::with_inertia(
        0.8,
        [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 3e-3]],
        [0.0; 3],
    );
    bad(Device::new(impossible, b1, b2, b3), "triangle");
    let asym = Body::with_inertia(
        0.8,
        [[1e-3, 1e-4, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]],
        [0.0; 3],
    );
    bad(Device::new(asym, b1, b2, b3), "symmetric");
    // A given as a tensor equal to the shape formula gives the same device.
    let tensor = Body::with_inertia(
        0.3,
        [
            [
                0.3 * (3.0 * 0.006f64.powi(2) + 0.22f64.powi(2)) / 12.0,
                0.0,
                0.0,
            ],
            [0.0, 0.3 * 0.006f64.powi(2) / 2.0, 0.0],
            [
                0.0,
                0.0,
                0.3 * (3.0 * 0.006f64.powi(2) + 0.22f64.powi(2)) / 12.0,
            ],
        ],
        b3.com,
    );
    let same = Device::new(b0, b1, b2, tensor).unwrap();
    assert!((same.a() - ok.a()).abs().max() < 1e-15);
}

fn regular_state() -> impl Strategy<Value = (Vector4<f64>, Vector3<f64>, Vector2<f64>)> {
    (
        (-3.0f64..3.0, -1.2f64..1.2, -1.4f64..1.4, -1.5f64..1.5),
        (-2.0f64..2.0, -2.0f64..2.0, -3.0f64..3.0),
        (-5.0f64..5.0, -5.0f64..5.0),
    )
        .prop_map(|(q, r, a)| {
            (
                Vector4::new(q.0, q.1, q.2, q.3),
                Vector3::new(r.0, r.1, r.2),
                Vector2::new(a.0, a.1),
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn inverse_after_forward_is_identity((q, r, a) in regular_state(), skew in any::<bool>()) {
        let dev = if skew { skewed_device() } else { Device::paper_laptop() };
        let m = dev.margins(q[1], q[2], r[0], r[1]);
        prop_assume!(m.cos_theta.abs() > 0.05 && m.d.abs() > 0.05 && m.f13_dot.abs() > 0.05);
        let jet = dev.to_flat(&q, &r, &a).unwrap();
        let back = dev.from_flat(&jet).unwrap();
        prop_assert!((back.posture - q).abs().max() < 1e-9, "{} vs {}", back.posture, q);
        prop_assert!((back.rates - r).abs().max() < 1e-8, "{} vs {}", back.rates, r);
        prop_assert!((back.accels - a).abs().max() < 1e-12);
        // Forward after inverse on the same jet.
        let again = dev.to_flat(&back.posture, &back.rates, &back.accels).unwrap();
        let scale = 1.0 + jet.yd.abs().max() + jet.ydd.abs().max();
        prop_assert!((again.y - jet.y).abs().max() < 1e-12 * (1.0 + jet.y.abs().max()));
        prop_assert!((again.yd - jet.yd).abs().max() < 1e-12 * scale);
        prop_assert!((again.ydd - jet.ydd).abs().max() < 1e-10 * scale);
    }
}

/// A device given by K (B = A K, B's columns along no axis): n is the unit normal of B's
/// first two columns, and the closed forms still agree with the f̄ route (eq. 7).
#[test]
fn a_model_given_by_k_has_the_normal_of_its_own_b() {
    let lap = Device::paper_laptop();
    let k = lap.kinematics_matrix()
        * Matrix3::new(1.05, 0.02, -0.03, 0.01, 0.97, 0.04, -0.02, 0.03, 1.02);
    let dev = lap.with_kinematics(&k).unwrap();
    let (b, n) = (dev.b(), dev.n());
    assert!((n.norm() - 1.0).abs() < 1e-15);
    assert!(n.dot(&b.column(0)).abs() < 1e-12 * b.column(0).norm());
    assert!(n.dot(&b.column(1)).abs() < 1e-12 * b.column(1).norm());
    for (theta, phi) in [(0.3, -0.2), (-0.5, 0.7)] {
        let f = dev.input_transform(theta, phi).unwrap().f;
        let want = f_from_fbar(&dev, theta, phi);
        for i in 0..3 {
            assert!(
                (f[i] - want[i]).abs() < 1e-9 * (1.0 + want[i].abs()),
                "{f:?} {want:?}"
            );
        }
    }
}
