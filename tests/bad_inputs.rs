//! The catalogue of bad inputs at the Rust API (issue 6, item 1): each entry point with each
//! kind of bad value returns the typed error that names the condition, with the offending
//! number in its message — no panic, no hang, no silent NaN.

mod common;

use common::PostureReference;
use flatfall::planner::{
    self, Limits, Maneuver, PlanError, PlanOptions, Regularity, MAX_ANGLE, MAX_DURATION,
    MIN_DURATION,
};
use flatfall::replan::{simulate_replanning, ReplanConfig};
use flatfall::{
    simulate, Body, Controller, ControllerConfig, Device, Error, Family, FlatJet, Plant,
    PlantState, Poly, Sensor, SimOptions, SingularSet, Trajectory,
};
use nalgebra::{Vector2, Vector3, Vector4};

const NAN: f64 = f64::NAN;
const INF: f64 = f64::INFINITY;

fn laptop_bodies() -> [Body; 4] {
    *Device::paper_laptop().bodies()
}

fn with_body(slot: usize, body: Body) -> flatfall::Result<Device> {
    let mut b = laptop_bodies();
    b[slot] = body;
    Device::new(b[0], b[1], b[2], b[3])
}

/// The error and its message, which must contain every fragment.
fn says(err: impl std::fmt::Display, fragments: &[&str]) {
    let msg = err.to_string();
    for f in fragments {
        assert!(msg.contains(f), "{msg:?} lacks {f:?}");
    }
}

#[test]
fn device_parameters() {
    let slots = ["base", "rotor1", "rotor2", "hinge"];
    for (slot, name) in slots.iter().enumerate() {
        let b = laptop_bodies()[slot];
        for (mass, shown) in [
            (NAN, "NaN"),
            (INF, "inf"),
            (-INF, "-inf"),
            (0.0, "0.0"),
            (-1.5, "-1.5"),
        ] {
            let e = with_body(slot, Body { mass, ..b }).unwrap_err();
            assert!(matches!(e, Error::InvalidParameter { .. }), "{e:?}");
            says(e, &[&format!("{name}.mass = {shown}")]);
        }
        let e = with_body(
            slot,
            Body {
                com: [0.0, NAN, 0.0],
                ..b
            },
        )
        .unwrap_err();
        says(e, &[&format!("{name}.com = NaN"), "finite"]);
    }
    for size in [[0.0, 0.2, 0.01], [0.3, -0.2, 0.01], [0.3, 0.2, NAN]] {
        let e = with_body(0, Body::cuboid(0.8, size, [0.16, 0.0, 0.0])).unwrap_err();
        says(e, &["base.size = "]);
    }
    let e = with_body(2, Body::cylinder(0.1, 0.012, 0.0, [0.0; 3])).unwrap_err();
    says(e, &["rotor2.size = 0.0", "must be positive"]);
    let e = with_body(3, Body::cylinder(0.3, -0.22, 0.006, [0.0; 3])).unwrap_err();
    says(e, &["hinge.size = -0.22"]);
    // Masses so small that A⁻¹ overflows.
    let tiny = |b: Body| Body { mass: 1e-320, ..b };
    let b = laptop_bodies();
    let e = Device::new(tiny(b[0]), tiny(b[1]), tiny(b[2]), tiny(b[3])).unwrap_err();
    says(e, &["device", "not finite", "out of range"]);
    // Masses of 1e-160 kg: A and B are usable, and so are n and D (J1 J2 underflows, and
    // n once came out NaN from it). D scales with the masses, its margin does not.
    let small = |b: Body| Body {
        mass: b.mass * 1e-160,
        ..b
    };
    let dev = Device::new(small(b[0]), small(b[1]), small(b[2]), small(b[3])).unwrap();
    let lap = Device::paper_laptop();
    assert_eq!(dev.n(), lap.n());
    let (d, d_lap) = (dev.d(0.1, 0.2), lap.d(0.1, 0.2));
    assert!(d.is_finite() && d != 0.0);
    assert!(
        (d / dev.an_norm() - d_lap / lap.an_norm()).abs() < 1e-12,
        "{d} {} {d_lap} {}",
        dev.an_norm(),
        lap.an_norm()
    );
}

#[test]
fn inertia_tensors() {
    let diag = |a: f64, b: f64, c: f64| [[a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]];
    let base = |t: [[f64; 3]; 3]| with_body(0, Body::with_inertia(0.8, t, [0.16, 0.0, 0.0]));
    let cases: [([[f64; 3]; 3], &str); 5] = [
        (diag(1e-3, -1e-3, 1e-3), "positive definite"),
        (diag(1e-3, 1e-3, 3e-3), "triangle inequality"),
        (diag(0.0, 0.0, 0.0), "trace must be positive"),
        (
            [[1e-3, 1e-4, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]],
            "symmetric",
        ),
        (diag(1e-3, NAN, 1e-3), "base.inertia = NaN"),
    ];
    for (t, what) in cases {
        let e = base(t).unwrap_err();
        assert!(
            matches!(
                e,
                Error::InvalidInertia { body: "base", .. } | Error::InvalidParameter { .. }
            ),
            "{e:?}"
        );
        says(e, &[what]);
    }
    let e = base(diag(1e-3, -1e-3, 1e-3)).unwrap_err();
    says(e, &["value -1.000000e-3"]);
}

#[test]
fn spinning_bodies_must_be_axisymmetric() {
    // Rotor 1 spins about x0, rotor 2 about z0, the hinge about y0.
    let cases = [
        (
            1,
            "rotor1",
            "x0",
            Body::cuboid(0.2, [0.12, 0.01, 0.02], [0.16, 0.0, 0.0]),
        ),
        (
            2,
            "rotor2",
            "z0",
            Body::cuboid(0.1, [0.1, 0.05, 0.01], [0.0; 3]),
        ),
        (
            3,
            "hinge",
            "y0",
            Body::with_inertia(
                0.3,
                [[2e-3, 0.0, 1e-4], [0.0, 1.5e-3, 0.0], [1e-4, 0.0, 2e-3]],
                [0.0, -0.05, 0.0],
            ),
        ),
    ];
    for (slot, name, axis, body) in cases {
        let e = with_body(slot, body).unwrap_err();
        let Error::NotAxisymmetric {
            body: b,
            axis: a,
            asymmetry,
        } = e
        else {
            panic!("{e:?}")
        };
        assert_eq!((b, a), (name, axis));
        assert!(asymmetry > 1e-9);
        says(e, &[name, axis, "not axisymmetric", "relative asymmetry"]);
    }
    // The base does not spin: a box is fine there.
    assert!(with_body(0, Body::cuboid(0.8, [0.32, 0.22, 0.012], [0.16, 0.0, 0.0])).is_ok());
}

fn singular(e: Error) -> SingularSet {
    match e {
        Error::Singular { set, .. } => set,
        other => panic!("expected a singular set, got {other:?}"),
    }
}

#[test]
fn kinematics_and_flat_maps() {
    let dev = Device::paper_laptop();
    let half_pi = std::f64::consts::FRAC_PI_2;
    for th in [half_pi, -half_pi] {
        assert_eq!(
            singular(dev.input_transform(th, 0.3).unwrap_err()),
            SingularSet::Euler
        );
        assert_eq!(singular(dev.fbar(th, 0.3).unwrap_err()), SingularSet::Euler);
        says(dev.fbar(th, 0.3).unwrap_err(), &["cos(theta) = 6.123e-17"]);
    }
    let a = dev.an();
    let phi0 = a[0].atan2(a[1]);
    assert_eq!(
        singular(dev.input_transform(0.0, phi0).unwrap_err()),
        SingularSet::InputTransform
    );
    let flat = FlatJet {
        y: Vector3::new(0.3, 0.2, 0.0),
        yd: Vector3::zeros(),
        ydd: Vector3::zeros(),
    };
    assert_eq!(
        singular(dev.from_flat(&flat).unwrap_err()),
        SingularSet::FlatMap
    );
    // Non-finite states.
    let q = Vector4::new(0.1, 0.3, NAN, 0.2);
    let e = dev
        .to_flat(&q, &Vector3::new(0.01, 0.02, 0.0), &Vector2::zeros())
        .unwrap_err();
    says(e, &["state = NaN", "finite"]);
    let e = dev.decoupling(0.3, 0.2, INF, 0.01, 0.02).unwrap_err();
    says(e, &["state = inf"]);
    // Finite inputs whose results overflow: a typed error, not an inf.
    let e = dev
        .rotor_speeds(0.3, 0.2, &Vector3::new(1e308, 1e308, 0.0))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                what: "rotor speeds",
                ..
            }
        ),
        "{e:?}"
    );
    says(e, &["1.000e308"]);
    let e = dev
        .to_flat(
            &Vector4::new(0.0, 0.1, 0.1, 1e300),
            &Vector3::repeat(1e300),
            &Vector2::repeat(1e300),
        )
        .unwrap_err();
    says(e, &["flat outputs is not finite", "1.000e300"]);
    let huge = FlatJet {
        y: Vector3::new(0.1, 0.1, 1e300),
        yd: Vector3::new(1e300, 1e-300, 1e300),
        ydd: Vector3::repeat(1e300),
    };
    says(dev.from_flat(&huge).unwrap_err(), &["state from the flat"]);
    says(
        dev.decoupling(0.1, 0.1, 1e300, 1e300, 1e300).unwrap_err(),
        &["decoupling lambda is not finite"],
    );
    // Huge but finite rates: the ḟ13 margin is scale-invariant (it used to overflow to 0).
    let small = dev.margins(0.3, 0.2, 1.0, -2.0).f13_dot;
    let big = dev.margins(0.3, 0.2, 1e300, -2e300).f13_dot;
    assert!((small - big).abs() <= 1e-12 * small.abs() && small.abs() > 0.5);
}

#[test]
fn trajectories() {
    let dev = Device::paper_laptop();
    let ch = [Poly::from_slice(&[0.3, -0.3]), Poly::from_slice(&[0.2]), {
        Poly::from_slice(&[0.1, 0.05])
    }];
    for t in [0.0, -1.0, NAN, INF] {
        let e = Trajectory::new(dev, Family::Angles, t, ch, 0.0).unwrap_err();
        says(e, &["trajectory duration", "positive and finite"]);
    }
    let mut bad = ch;
    bad[1].coeffs[3] = NAN;
    says(
        Trajectory::new(dev, Family::Angles, 0.8, bad, 0.0).unwrap_err(),
        &["trajectory channel coefficient = NaN"],
    );
    let tr = Trajectory::new(dev, Family::Angles, 0.8, ch, 0.0).unwrap();
    for t in [NAN, INF, -INF] {
        let e = tr.eval(t).unwrap_err();
        assert!(
            matches!(e, Error::InvalidParameter { what: "t", .. }),
            "{e:?}"
        );
    }
    assert!(tr.eval(0.4).unwrap().posture.iter().all(|x| x.is_finite()));
}

/// One number of a maneuver's boundary data.
type Field = fn(&mut Maneuver) -> &mut f64;

fn condition(r: Result<planner::Precheck, PlanError>) -> (String, String) {
    let e = r.unwrap_err();
    (e.condition().to_string(), e.to_string())
}

#[test]
fn maneuvers_and_limits() {
    let dev = Device::paper_laptop();
    let lim = Limits::default();
    let m = Maneuver::paper_reversed();
    let check = |m: &Maneuver, l: &Limits| condition(planner::check(&dev, m, l));
    for (d, shown) in [
        (0.0, "0.0"),
        (-1.0, "-1.0"),
        (NAN, "NaN"),
        (INF, "inf"),
        (MIN_DURATION / 2.0, "0.0005"),
        (MAX_DURATION * 2.0, "20000.0"),
    ] {
        let (c, msg) = check(&m.with_duration(d), &lim);
        assert_eq!(c, "duration");
        says(msg, &[shown]);
    }
    let fields: [(&str, Field); 6] = [
        ("start[2]", |m| &mut m.start[2]),
        ("end[0]", |m| &mut m.end[0]),
        ("start_rates[1]", |m| &mut m.start_rates[1]),
        ("end_rates[2]", |m| &mut m.end_rates[2]),
        ("start_accels[0]", |m| &mut m.start_accels[0]),
        ("end_accels[1]", |m| &mut m.end_accels[1]),
    ];
    for (name, field) in fields {
        for (v, shown) in [(NAN, "NaN"), (-INF, "-inf")] {
            let mut bad = m;
            *field(&mut bad) = v;
            let (c, msg) = check(&bad, &lim);
            assert_eq!(c, "maneuver");
            says(msg, &[&format!("{name} = {shown}")]);
        }
    }
    let mut far = m;
    far.start[0] = 2.0 * MAX_ANGLE;
    let (c, msg) = check(&far, &lim);
    assert_eq!(c, "maneuver");
    says(msg, &["start[0] = 2000.0 rad is beyond"]);
    // Degrees passed as radians: a posture beyond a turn, a theta3 limit beyond half a turn.
    let mut degrees = m;
    degrees.start[1] = 20.0;
    let (c, msg) = check(&degrees, &lim);
    assert_eq!(c, "model");
    says(
        msg,
        &[
            "start[1] = 20.0 rad",
            "looks like degrees",
            "math.radians(20.0)",
        ],
    );
    let (c, msg) = check(
        &m,
        &Limits {
            theta3: (0.0, 90.0),
            ..lim
        },
    );
    assert_eq!(c, "model");
    says(msg, &["theta3[1] = 90.0 rad", "looks like degrees"]);
    // Just past half a turn a limit is as likely meant in radians: the message says what the
    // bound is and offers the conversion without calling the value degrees.
    let (c, msg) = check(
        &m,
        &Limits {
            theta3: (0.0, 3.2),
            ..lim
        },
    );
    assert_eq!(c, "model");
    says(
        &msg,
        &[
            "theta3[1] = 3.2 rad lies beyond +-3.1416 rad (half a turn)",
            "if 3.2 is in degrees, pass math.radians(3.2) = 0.055851 rad",
        ],
    );
    assert!(!msg.contains("looks like degrees"), "{msg}");
    for (theta3, shown) in [
        ((1.0, 0.5), "(1.0, 0.5)"),
        ((0.5, 0.5), "(0.5, 0.5)"),
        ((NAN, 1.0), "(NaN, 1.0)"),
        ((-2.0 * MAX_ANGLE, 1.0), "(-2000.0, 1.0)"),
    ] {
        let (c, msg) = check(&m, &Limits { theta3, ..lim });
        assert_eq!(c, "limits");
        says(msg, &[shown]);
    }
    for (speed, shown) in [(0.0, "0.0"), (-3.0, "-3.0"), (NAN, "NaN"), (INF, "inf")] {
        let (c, msg) = check(&m, &lim.with_rotor_speed(speed));
        assert_eq!(c, "limits");
        says(msg, &["rotor 1 speed limit", shown]);
    }
    let (c, msg) = check(
        &m,
        &Limits {
            euler_margin: std::f64::consts::FRAC_PI_2,
            ..lim
        },
    );
    assert_eq!(c, "limits");
    says(msg, &["euler_margin", "1.5707963267948966"]);
    for (flat_margin, shown) in [(-0.5, "-0.5"), (0.0, "0.0"), (1e-4, "0.0001"), (1.0, "1.0")] {
        let (c, msg) = check(&m, &Limits { flat_margin, ..lim });
        assert_eq!(c, "limits");
        says(
            msg,
            &["flat_margin must be in [0.001, 1)", &format!("got {shown}")],
        );
    }
}

#[test]
fn singular_and_infeasible_boundary_data() {
    let dev = Device::paper_laptop();
    let lim = Limits::default();
    let m = Maneuver::paper_reversed();
    let check = |m: &Maneuver| condition(planner::check(&dev, m, &lim));
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut up = m;
    up.start[1] = half_pi;
    let (c, msg) = check(&up);
    assert_eq!(c, "euler");
    says(
        &msg,
        &[
            "theta (the base's pitch) at the start is 90.0000 deg",
            "tilt the start posture back by at least 5.0000 deg",
        ],
    );
    assert!(!msg.contains("math.radians"), "{msg}");
    // A pitch of 6 rad (344 deg) is within a turn, so not refused as degrees, but no pitch
    // of these angles lies beyond 90 deg: the refusal offers the conversion.
    let mut six = m;
    six.start[1] = 6.0;
    let (c, msg) = check(&six);
    assert_eq!(c, "euler");
    says(
        &msg,
        &[
            "at the start is 343.7747 deg",
            "if 6.0 is in degrees, pass math.radians(6.0) = 0.104720 rad",
        ],
    );
    let mut down = m;
    down.end[1] = -half_pi;
    assert_eq!(check(&down).0, "euler");
    // Without a margin the bound is the gimbal lock itself: still refused by it, not by D
    // (which vanishes with cos theta there).
    let no_margin = Limits {
        euler_margin: 0.0,
        ..lim
    };
    for q in [&up, &down] {
        let (c, msg) = condition(planner::check(&dev, q, &no_margin));
        assert_eq!(c, "euler", "{msg}");
        says(
            msg,
            &["gimbal lock", "Limits.euler_margin = 0 leaves no room"],
        );
    }
    let a = dev.an();
    let mut on_d = m;
    on_d.end[2] = a[0].atan2(a[1]);
    let (c, msg) = check(&on_d);
    assert_eq!(c, "input_transform");
    says(
        msg,
        &[
            "the end posture (theta = 0.00 deg, phi = ",
            "D = 0",
            "at phi = ",
        ],
    );
    // Opposite sides of D = 0: where the set lies at each end's theta, and the start's side.
    let mut across = m;
    across.end[2] = on_d.end[2] + 0.3;
    let (c, msg) = check(&across);
    assert_eq!(c, "input_transform");
    says(
        msg,
        &[
            "opposite sides",
            "At the start, at theta = 20.0 deg, D = 0 at phi = ",
            "the start's side is D > 0",
        ],
    );
    // The sign condition binds the flat inverse and the paper's PD only.
    let flat = |m: &Maneuver| {
        condition(planner::check_with(
            &dev,
            m,
            &lim,
            Regularity::FlatInverse,
            Family::Angles,
        ))
    };
    let (c, msg) = flat(&Maneuver::paper_as_printed());
    assert_eq!(c, "sign_condition");
    says(
        msg,
        &[
            "-1.4180e-6",
            "-2.6625e-5",
            "Fix: rates (theta_dot, phi_dot) along (",
            "replanning",
        ],
    );
    let pre = planner::check(&dev, &Maneuver::paper_as_printed(), &lim).unwrap();
    assert_eq!(pre.regularity, Regularity::DSign);
    let mut still = m;
    still.start_rates = Vector3::zeros();
    let (c, msg) = flat(&still);
    assert_eq!(c, "flat_map");
    says(
        msg,
        &["f13_dot = 0 at the start: the start is at rest", "lambda3"],
    );
    assert_eq!(
        planner::check(&dev, &still, &lim).unwrap().regularity,
        Regularity::DSign
    );
    let mut out = m;
    out.start[3] = 2.0;
    let (c, msg) = check(&out);
    assert_eq!(c, "theta3_range");
    says(msg, &["114.5916 deg", "lower it by at least 24.5916 deg"]);
    // Rates so large that the flat outputs overflow: a typed model error.
    let mut fast = m;
    fast.start_rates = Vector3::new(-1e300, -1e300, 0.0);
    fast.end_rates = fast.start_rates;
    let e = planner::check(&dev, &fast, &lim).unwrap_err();
    assert!(
        matches!(e, PlanError::Model(Error::NonFinite { .. })),
        "{e:?}"
    );
}

#[test]
fn planner_options() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let base = PlanOptions::default();
    let cases = [
        (PlanOptions { samples: 7, ..base }, "samples", "got 7"),
        (
            PlanOptions {
                samples: 5001,
                ..base
            },
            "samples",
            "got 5001",
        ),
        (PlanOptions { degree: 0, ..base }, "degree", "got 0"),
        (PlanOptions { degree: 11, ..base }, "degree", "got 11"),
        (
            PlanOptions {
                max_iterations: 0,
                ..base
            },
            "max_iterations",
            "got 0",
        ),
        (
            PlanOptions {
                max_iterations: usize::MAX,
                ..base
            },
            "max_iterations",
            "got 18446744073709551615",
        ),
    ];
    for (opts, what, shown) in cases {
        let e = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap_err();
        assert_eq!(e.condition(), what);
        says(e, &[shown]);
        assert!(opts.validate().is_err());
    }
    let e = planner::min_duration(&dev, &m, &Limits::default(), &base).unwrap_err();
    says(e, &["needs at least one speed limit"]);
}

#[test]
fn controller_configuration() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let base = ControllerConfig::default();
    let cases = [
        (
            ControllerConfig {
                kp: Vector3::new(400.0, 0.0, 400.0),
                ..base
            },
            "kp = 0.0",
        ),
        (
            ControllerConfig {
                kv: Vector3::new(-40.0, 40.0, 40.0),
                ..base
            },
            "kv = -40.0",
        ),
        (
            ControllerConfig {
                kp: Vector3::repeat(1e300),
                ..base
            },
            "kp = 1e300",
        ),
        (
            ControllerConfig {
                kv: Vector3::repeat(NAN),
                ..base
            },
            "kv = NaN",
        ),
        (
            ControllerConfig {
                sample_time: -1e-3,
                ..base
            },
            "sample_time = -0.001",
        ),
        (
            ControllerConfig {
                hinge_rate_limit: 0.0,
                ..base
            },
            "hinge_rate_limit = 0.0",
        ),
        (
            ControllerConfig {
                speed_limits: [Some(60.0), Some(-1.0), None],
                ..base
            },
            "speed_limit = -1.0",
        ),
    ];
    for (config, shown) in cases {
        let e = Controller::new(r.device, r.clone(), config, 0.0).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { .. }), "{e:?}");
        says(e, &[shown]);
    }
}

#[test]
fn plant_steps() {
    let dev = Device::paper_laptop();
    let plant = Plant::new(dev);
    let q = Vector4::new(0.5, 0.3, 0.3, 0.1);
    let bad_state = PlantState::at_rest(Vector4::new(0.5, NAN, 0.3, 0.1));
    says(
        plant.step(&bad_state, &Vector3::zeros(), 1e-3).unwrap_err(),
        &["plant state = NaN"],
    );
    let mut bad_speeds = PlantState::at_rest(q);
    bad_speeds.speeds[1] = INF;
    says(
        plant
            .step(&bad_speeds, &Vector3::zeros(), 1e-3)
            .unwrap_err(),
        &["plant state = inf"],
    );
    // A step that turns the base by more than a radian.
    let fast = Vector3::new(-3000.0, 150.0, 2.0) * 100.0;
    let e = plant
        .step(&PlantState::at_rest(q), &fast, 1e-2)
        .unwrap_err();
    let Error::Diverged { value, .. } = e else {
        panic!("{e:?}")
    };
    assert!(value > 1.0);
    says(e, &["diverged", "base rotation in one plant step"]);
    // A step that jumps over cos θ = 0: θ at 83° and rotor speeds that turn the base about
    // y0 only (ω0 = (0, 400, 0) rad/s, so θ̇ = 400 rad/s, ψ̇ = φ̇ = 0 at φ = 0) for 1 ms.
    let near = PlantState::at_rest(Vector4::new(0.0, 1.45, 0.0, 0.1));
    let up = dev.rotor_gain() * Vector3::new(0.0, 400.0, 0.0);
    let e = plant.step(&near, &up, 1e-3).unwrap_err();
    assert!(
        matches!(
            e,
            Error::Crossed {
                set: SingularSet::Euler,
                ..
            }
        ),
        "{e:?}"
    );
    says(
        e,
        &[
            "crossed the singular set 'euler'",
            "cos(theta) went from 1.205e-1",
        ],
    );
    // A quarter of the rotors' rate stays below 90°: fine (without the hinge's share of
    // `up`, 2.7e5 rad/s, which turns the lid by 268 rad in the step: a divergence).
    let quarter = Vector3::new(up[0], up[1], 0.0) * 0.25;
    assert!(plant.step(&near, &quarter, 1e-3).is_ok());
    let lid = plant.step(&near, &(up * 0.25), 1e-3).unwrap_err();
    says(lid, &["diverged", "lid rotation in one plant step"]);
}

#[test]
fn simulations() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let plant = Plant::new(r.device);
    let start = PlantState::at_rest(r.posture(0.0));
    let config = ControllerConfig::default();
    let controller = || Controller::new(r.device, r.clone(), config, 0.0).unwrap();
    // dt = 1e-300 would have looped for ever.
    let tiny = ControllerConfig {
        sample_time: 1e-300,
        ..config
    };
    let mut c = Controller::new(r.device, r.clone(), tiny, 0.0).unwrap();
    let e = simulate(&mut c, &plant, start, &SimOptions::new(0.0, r.t_f)).unwrap_err();
    says(e, &["duration / sample_time", "at most 1e6 samples"]);
    for (options, shown) in [
        (SimOptions::new(0.0, NAN), "duration = NaN"),
        (SimOptions::new(0.0, -1.0), "duration = -1.0"),
        (
            SimOptions {
                substeps: 0,
                ..SimOptions::new(0.0, r.t_f)
            },
            "substeps = 0.0",
        ),
    ] {
        says(
            simulate(&mut controller(), &plant, start, &options).unwrap_err(),
            &[shown],
        );
    }
    // Gains far too high for the sample time: the run stops with a reason, every recorded
    // number finite.
    let wild = ControllerConfig {
        kp: Vector3::repeat(1e9),
        ..config
    };
    let mut c = Controller::new(r.device, r.clone(), wild, 0.0).unwrap();
    let sim = simulate(&mut c, &plant, start, &SimOptions::new(0.0, r.t_f)).unwrap();
    let stop = sim.stopped.expect("a diverging run stops");
    assert!(
        matches!(
            stop.error,
            Error::Diverged { .. } | Error::Crossed { .. } | Error::NonFinite { .. }
        ),
        "{:?}",
        stop.error
    );
    assert!(stop.t < r.t_f);
    let rec = &sim.record;
    let finite = rec
        .posture
        .iter()
        .flatten()
        .chain(rec.rotor_speeds.iter().flatten())
        .chain(rec.commands.iter().flatten())
        .chain(rec.flat_error.iter().flatten())
        .chain(rec.momentum.iter().flatten())
        .chain(rec.model_momentum.iter().flatten())
        .all(|x| x.is_finite());
    assert!(finite, "a stopped run records only finite numbers");
    // Sensors.
    for sigma in [NAN, -1.0] {
        let e = Sensor::new(Vector4::new(0.0, sigma, 0.0, 0.0), 1).unwrap_err();
        says(e, &["sensor sigma"]);
    }
}

#[test]
fn replanning_configuration() {
    let (dev, plan) = common::paper_plan();
    let plant = Plant::new(dev);
    let start = PlantState::at_rest(plan.maneuver.start);
    let config = ControllerConfig {
        hinge_feedforward: true,
        ..ControllerConfig::default()
    };
    let base = ReplanConfig::default();
    for (replan, shown) in [
        (
            ReplanConfig {
                period: 0.0,
                ..base
            },
            "replan period = 0.0",
        ),
        (
            ReplanConfig {
                period: 1e-6,
                ..base
            },
            "at least the controller's sample time",
        ),
        (
            ReplanConfig {
                min_remaining: NAN,
                ..base
            },
            "replan min_remaining = NaN",
        ),
        (
            ReplanConfig {
                stop_fraction: 1.0,
                ..base
            },
            "replan stop_fraction = 1.0",
        ),
        (
            ReplanConfig {
                speed_headroom: -0.1,
                ..base
            },
            "replan speed_headroom = -0.1",
        ),
        (
            ReplanConfig {
                max_iterations: 0,
                ..base
            },
            "replan max_iterations = 0",
        ),
    ] {
        let e =
            simulate_replanning(&dev, &plan, &plant, start, config, &replan, 1, None).unwrap_err();
        says(e, &[shown]);
    }
}
