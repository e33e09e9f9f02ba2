//! The plant (eq. 6 under RK4, actuator lag and saturation) and the seeded sensor noise.

use flatfall::{
    euler_rate_matrix, Actuator, Device, Error, Gaussian, Plant, PlantState, Sensor, SingularSet,
};
use nalgebra::{Vector3, Vector4};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

fn start() -> PlantState {
    PlantState::at_rest(Vector4::new(deg(30.0), deg(20.0), deg(20.0), deg(5.0)))
}

/// Rotor speeds that turn the paper laptop by a fair fraction of a radian in 0.2 s.
fn command() -> Vector3<f64> {
    Vector3::new(-3000.0, 150.0, 2.0)
}

fn integrate(plant: &Plant, x0: &PlantState, cmd: &Vector3<f64>, t: f64, n: usize) -> PlantState {
    plant.advance(x0, cmd, t, n).unwrap()
}

#[test]
fn posture_rates_agree_with_device_fbar() {
    let dev = Device::paper_laptop();
    let plant = Plant::new(dev);
    for (th, ph) in [(20.0, 20.0), (-35.0, 60.0), (80.0, -120.0), (0.0, 0.0)] {
        let q = Vector4::new(0.3, deg(th), deg(ph), 0.1);
        let s = Vector3::new(-1234.0, 56.0, 7.0);
        let fast = plant.posture_rates(&q, &s).unwrap();
        let core = dev.posture_rates(deg(th), deg(ph), &s).unwrap();
        let scale = core.norm();
        assert!(
            (fast - core).norm() <= 1e-13 * scale,
            "plant {fast} vs fbar {core}"
        );
    }
}

fn order_ratios(plant: &Plant) -> Vec<f64> {
    let (x0, cmd, t) = (start(), command(), 0.2);
    let fine = integrate(plant, &x0, &cmd, t, 8192);
    let err = |n| (integrate(plant, &x0, &cmd, t, n).posture - fine.posture).norm();
    let errors: Vec<f64> = [8, 16, 32, 64].iter().map(|&n| err(n)).collect();
    assert!(errors[0] > 1e-9, "the test motion must be non-trivial");
    errors.windows(2).map(|e| e[0] / e[1]).collect()
}

#[test]
fn rk4_converges_at_order_four() {
    let dev = Device::paper_laptop();
    let motion =
        integrate(&Plant::new(dev), &start(), &command(), 0.2, 8192).posture - start().posture;
    assert!(motion.xyz().norm() > 0.3, "posture moved by {motion}");
    for plant in [
        Plant::new(dev),
        Plant::with_actuators(
            dev,
            [Actuator {
                time_constant: 0.02,
                limit: None,
            }; 3],
        )
        .unwrap(),
    ] {
        let ratios = order_ratios(&plant);
        for r in &ratios {
            assert!(
                (14.5..17.5).contains(r),
                "error ratios per halving {ratios:?}"
            );
        }
    }
}

#[test]
fn first_order_lag_and_saturation_follow_closed_forms() {
    let dev = Device::paper_laptop();
    let tau = 0.02;
    let lag = Actuator {
        time_constant: tau,
        limit: Some(50.0),
    };
    let plant = Plant::with_actuators(dev, [Actuator::IDEAL, Actuator::IDEAL, lag]).unwrap();
    let cmd = Vector3::new(0.0, 0.0, 100.0);
    let mut x = start();
    let dt = 1e-3;
    for k in 1..=100 {
        x = plant.step(&x, &cmd, dt).unwrap();
        let t = k as f64 * dt;
        // Setpoint clipped to 50 rad/s; s(t) = 50 (1 − e^{−t/τ}).
        let s = 50.0 * (1.0 - (-t / tau).exp());
        assert!(
            (x.speeds[2] - s).abs() < 1e-12,
            "t = {t}: {} vs {s}",
            x.speeds[2]
        );
        let theta3 = deg(5.0) + 50.0 * (t - tau * (1.0 - (-t / tau).exp()));
        assert!(
            (x.posture[3] - theta3).abs() < 1e-12,
            "θ3 {} vs {theta3}",
            x.posture[3]
        );
    }
    // The hinge does not move the base rotors; the ideal actuators deliver the command.
    assert_eq!(x.speeds.xy(), cmd.xy());
    assert_eq!(x.rotor_angles, nalgebra::Vector2::zeros());
    // Applied speed of a lagged actuator is its state, of an ideal one the clipped command.
    let applied = plant.applied_speeds(&x, &Vector3::new(7.0, -8.0, 100.0));
    assert_eq!(applied, Vector3::new(7.0, -8.0, x.speeds[2]));
    let ideal_limited = Plant::with_actuators(
        dev,
        [Actuator {
            time_constant: 0.0,
            limit: Some(10.0),
        }; 3],
    )
    .unwrap();
    let y = ideal_limited
        .step(&start(), &Vector3::new(-40.0, 4.0, 20.0), dt)
        .unwrap();
    assert_eq!(y.speeds, Vector3::new(-10.0, 4.0, 10.0));
    assert!((y.rotor_angles - nalgebra::Vector2::new(-10.0 * dt, 4.0 * dt)).norm() < 1e-15);
}

#[test]
fn lag_is_stable_for_time_constants_far_below_the_step() {
    let dev = Device::paper_laptop();
    let fast = Actuator {
        time_constant: 1e-6,
        limit: None,
    };
    let plant = Plant::with_actuators(dev, [fast; 3]).unwrap();
    let mut x = start();
    for _ in 0..50 {
        x = plant.step(&x, &command(), 1e-3).unwrap();
    }
    assert!((x.speeds - command()).norm() < 1e-9, "{}", x.speeds);
}

/// A lag far beyond the step: the actuator barely moves, and its travel is the closed form
/// s0 dt + (sp − s0)(dt − T(1 − e^{−dt/T})) ≈ s0 dt + (sp − s0) dt²/(2T) without the
/// cancellation of 1 − e^{−dt/T} (which at T = 1e9 s and a command of 1e12 rad/s moved the
/// lid by 1e5 rad in a step).
#[test]
fn lag_is_accurate_for_time_constants_far_above_the_step() {
    let dev = Device::paper_laptop();
    let slow = Actuator {
        time_constant: 1e9,
        limit: None,
    };
    let plant = Plant::with_actuators(dev, [Actuator::IDEAL, Actuator::IDEAL, slow]).unwrap();
    let mut x = start();
    x.speeds[2] = 3.0;
    let dt = 1e-3;
    let setpoint = 1e12;
    let y = plant
        .step(&x, &Vector3::new(0.0, 0.0, setpoint), dt)
        .unwrap();
    let travel = 3.0 * dt + (setpoint - 3.0) * dt * dt / (2.0 * 1e9);
    assert!(
        ((y.posture[3] - x.posture[3]) - travel).abs() < 1e-12,
        "lid travel {} vs {travel}",
        y.posture[3] - x.posture[3]
    );
}

/// A lid that turns by more than a radian between two samples is a diverged loop (or a step
/// far too long), as a base that does.
#[test]
fn a_lid_turning_a_radian_in_one_step_is_a_divergence() {
    let plant = Plant::new(Device::paper_laptop());
    let e = plant
        .step(&start(), &Vector3::new(0.0, 0.0, 1200.0), 1e-3)
        .unwrap_err();
    match e {
        Error::Diverged { what, value, .. } => {
            assert!(what.starts_with("lid rotation"), "{what}");
            assert!((value - 1.2).abs() < 1e-12, "{value}");
        }
        other => panic!("{other}"),
    }
    assert!(plant
        .step(&start(), &Vector3::new(0.0, 0.0, 900.0), 1e-3)
        .is_ok());
}

#[test]
fn momentum_of_the_plant_device_stays_zero() {
    let dev = Device::paper_laptop();
    let plant = Plant::new(dev);
    let mut x = start();
    for _ in 0..200 {
        x = plant.step(&x, &command(), 1e-3).unwrap();
        let h = plant.momentum(&x.posture, &x.speeds).unwrap();
        assert!(h.scale > 1e-4, "base rotates: ‖A ω0‖ = {}", h.scale);
        assert!(h.relative() < 1e-13, "‖H‖/‖A ω0‖ = {}", h.relative());
        // Independent route: ω0 from the Euler rates of eq. (1), H of eq. (5).
        let rates = dev
            .posture_rates(x.posture[1], x.posture[2], &x.speeds)
            .unwrap();
        let omega0 = euler_rate_matrix(x.posture[1], x.posture[2]) * rates.xyz();
        assert!(dev.momentum(&omega0, &x.speeds).norm() < 1e-13 * h.scale);
    }
}

#[test]
fn mismatched_device_sees_nonzero_momentum() {
    let nominal = Device::paper_laptop();
    let [base, r1, r2, hinge] = *nominal.bodies();
    let heavier = Device::new(
        flatfall::Body {
            mass: base.mass * 1.2,
            ..base
        },
        r1,
        r2,
        hinge,
    )
    .unwrap();
    let plant = Plant::new(heavier);
    let x = start();
    let own = plant.momentum(&x.posture, &command()).unwrap();
    let model = plant.momentum_of(&nominal, &x.posture, &command()).unwrap();
    assert!(own.relative() < 1e-13);
    assert!(
        model.relative() > 1e-2,
        "model H ratio {}",
        model.relative()
    );
}

#[test]
fn invalid_inputs_are_typed_errors() {
    let dev = Device::paper_laptop();
    let plant = Plant::new(dev);
    let x = start();
    assert!(matches!(
        plant.step(&x, &Vector3::new(f64::NAN, 0.0, 0.0), 1e-3),
        Err(Error::InvalidParameter { .. })
    ));
    for dt in [0.0, -1e-3, f64::INFINITY] {
        assert!(matches!(
            plant.step(&x, &command(), dt),
            Err(Error::InvalidParameter { what: "dt", .. })
        ));
    }
    let vertical = PlantState::at_rest(Vector4::new(0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0));
    assert!(matches!(
        plant.step(&vertical, &command(), 1e-3),
        Err(Error::Singular {
            set: SingularSet::Euler,
            ..
        })
    ));
    for bad in [
        Actuator {
            time_constant: -1.0,
            limit: None,
        },
        Actuator {
            time_constant: f64::NAN,
            limit: None,
        },
        Actuator {
            time_constant: 0.0,
            limit: Some(0.0),
        },
    ] {
        assert!(Plant::with_actuators(dev, [Actuator::IDEAL, bad, Actuator::IDEAL]).is_err());
    }
}

#[test]
fn gaussian_noise_is_seeded_and_standard() {
    let mut a = Gaussian::new(42);
    let mut b = Gaussian::new(42);
    let mut c = Gaussian::new(43);
    let n = 200_000;
    let (mut sum, mut sq, mut differ) = (0.0, 0.0, 0);
    for _ in 0..n {
        let (x, y, z) = (a.sample(), b.sample(), c.sample());
        assert_eq!(x.to_bits(), y.to_bits());
        differ += usize::from(x != z);
        sum += x;
        sq += x * x;
    }
    assert!(differ > n - 10);
    let mean = sum / n as f64;
    let var = sq / n as f64 - mean * mean;
    // 5 standard errors.
    assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
    assert!(
        (var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
        "variance {var}"
    );
}

#[test]
fn sensor_adds_scaled_noise() {
    let sigma = Vector4::new(1e-3, 0.0, 2e-3, 0.0);
    let mut s = Sensor::new(sigma, 7).unwrap();
    let q = start().posture;
    let mut g = Gaussian::new(7);
    for _ in 0..100 {
        let m = s.measure(&q);
        let expect = Vector4::from_fn(|i, _| q[i] + sigma[i] * g.sample());
        assert_eq!(m, expect);
        assert_eq!((m[1], m[3]), (q[1], q[3]));
    }
    assert!(Sensor::new(Vector4::new(-1.0, 0.0, 0.0, 0.0), 1).is_err());
}

/// A device's motor speed limits saturate the plant (a motor does not exceed its rated
/// speed), with or without servo models of the caller's; the tighter limit counts.
#[test]
fn a_devices_motor_limits_saturate_its_plant() {
    let dev = Device::paper_laptop()
        .with_actuators(flatfall::ActuatorLimits {
            max_speed: [Some(50.0), None, Some(1.0)],
            ..flatfall::ActuatorLimits::NONE
        })
        .unwrap();
    let cmd = Vector3::new(80.0, -300.0, -2.0);
    let x = start();
    assert_eq!(
        Plant::new(dev).applied_speeds(&x, &cmd),
        Vector3::new(50.0, -300.0, -1.0)
    );
    let servo = Actuator {
        time_constant: 0.0,
        limit: Some(20.0),
    };
    let plant = Plant::with_actuators(dev, [servo, servo, Actuator::IDEAL]).unwrap();
    assert_eq!(
        plant.applied_speeds(&x, &cmd),
        Vector3::new(20.0, -20.0, -1.0)
    );
    // Without motor limits the plant is what it was: ideal.
    let free = Plant::new(Device::paper_laptop());
    assert_eq!(free.applied_speeds(&x, &cmd), cmd);
}
