//! The paper's flat-output controller (eq. 17–18) in a sampled-data loop with the RK4 plant.

mod common;

use common::{deg, PostureReference};
use flatfall::{
    simulate, Actuator, Body, Command, Controller, ControllerConfig, Device, Error, FlatJet, Plant,
    PlantState, Reference, Sensor, SimOptions, Simulation, SingularSet,
};
use nalgebra::{Vector2, Vector3, Vector4};

fn run(
    reference: &PostureReference,
    plant: &Plant,
    config: ControllerConfig,
    initial: PlantState,
    options: SimOptions,
) -> Simulation {
    let mut c = Controller::new(reference.device, reference.clone(), config, options.t0).unwrap();
    simulate(&mut c, plant, initial, &options).unwrap()
}

fn at_sample_time(t: f64) -> ControllerConfig {
    ControllerConfig {
        sample_time: t,
        ..ControllerConfig::default()
    }
}

fn zero_error_run(reference: &PostureReference, sample_time: f64) -> Simulation {
    run(
        reference,
        &Plant::new(reference.device),
        at_sample_time(sample_time),
        PlantState::at_rest(reference.posture(0.0)),
        SimOptions::new(0.0, reference.t_f),
    )
}

fn final_error_deg(sim: &Simulation) -> [f64; 4] {
    sim.summary.final_error.unwrap().map(f64::to_degrees)
}

#[test]
fn test_references_are_admissible_and_consistent() {
    let dev = Device::paper_laptop();
    for r in [
        PostureReference::paper_like(dev),
        PostureReference::brisk(dev),
    ] {
        // Boundary values of the quintics.
        let (q0, qf) = (r.posture(0.0), r.posture(r.t_f));
        assert!((q0 - Vector4::new(deg(30.0), deg(20.0), deg(20.0), deg(5.0))).norm() < 1e-15);
        assert!((qf.fixed_rows::<3>(1) - Vector3::new(0.0, 0.0, deg(10.0))).norm() < 1e-12);
        assert!(r.accels(0.0).norm() < 1e-12 && r.accels(r.t_f).norm() < 1e-12);
        // docs/theory.md §4: D and ḟ13 keep one sign along an admissible trajectory.
        let (d0, f0) = r.d_and_f13_dot(0.0);
        for k in 0..=1600 {
            let t = r.t_f * k as f64 / 1600.0;
            let (d, f) = r.d_and_f13_dot(t);
            assert!(d * d0 > 0.0 && f * f0 > 0.0, "sign change at t = {t}");
            assert!(r.rates(t).xy().max() < 0.0, "θ, φ keep moving at t = {t}");
        }
        // ψ by quadrature: off-node evaluation agrees with a table ten times finer.
        let fine = PostureReference::new(dev, deg(30.0), r.theta, r.phi, r.theta3, r.t_f, 1e-4);
        for t in [0.0123, 0.4004, 0.79991] {
            assert!((r.posture(t)[0] - fine.posture(t)[0]).abs() < 1e-12);
        }
        // The flat inverse (eq. 15–16) recovers the posture from the reference jet.
        for t in [0.0, 0.2, 0.5, r.t_f] {
            let s = dev.from_flat(&r.jet(t).unwrap()).unwrap();
            let scale = 1.0 / s.margins.f13_dot.abs();
            assert!(
                (s.posture - r.posture(t)).norm() < 1e-12 * scale,
                "t = {t}: {} vs {}",
                s.posture,
                r.posture(t)
            );
        }
    }
}

#[test]
fn pd_tracks_a_feasible_reference_from_zero_error() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let sim = zero_error_run(&r, 1e-3);
    assert!(sim.stopped.is_none());
    assert_eq!(sim.record.t.len(), 801);
    let e = final_error_deg(&sim);
    // 1 kHz: ψ, θ, φ within 1e-3°; θ3 within 1e-2° (see the convergence test below).
    assert!(
        e[..3].iter().all(|x| x.abs() < 1e-3),
        "final error (deg) {e:?}"
    );
    assert!(e[3].abs() < 1e-2, "final error (deg) {e:?}");
    // No policy acted: the reference needs no clipping.
    assert!(sim.record.command_detail.iter().all(|c| !c.flags.any()));
    assert_eq!(sim.summary.lambda3_events, 0);
    assert_eq!(sim.summary.time_saturated, 0.0);
    // +0, not the −0 of an empty sum (which a report printed as "-0.0").
    assert!(sim.summary.time_saturated.is_sign_positive());
    // Flat errors stay tiny throughout.
    let worst = sim
        .record
        .flat_error
        .iter()
        .flat_map(|e| e.iter())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(worst < 5e-6, "max |e| = {worst}");
    // 4 kHz: all four angles within 1e-3°.
    let e = final_error_deg(&zero_error_run(&r, 2.5e-4));
    assert!(e.iter().all(|x| x.abs() < 1e-3), "final error (deg) {e:?}");
    // RK4 substeps change nothing visible: the plant step is already accurate.
    let mut options = SimOptions::new(0.0, r.t_f);
    options.substeps = 4;
    let sub = run(
        &r,
        &Plant::new(r.device),
        ControllerConfig::default(),
        PlantState::at_rest(r.posture(0.0)),
        options,
    );
    let (a, b) = (
        sim.summary.final_error.unwrap(),
        sub.summary.final_error.unwrap(),
    );
    assert!((Vector4::from(a) - Vector4::from(b)).norm() < 1e-9 * (1.0 + a[3].abs()));
}

#[test]
fn a_planner_trajectory_is_a_reference() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let traj = r.trajectory();
    // Same flat jets up to the trajectory's ψ quadrature (64 panels, ~5e-10 rad at t_f here;
    // the test reference's agrees with a 100 times finer table to ~2e-12).
    for t in [0.0, 0.1234, 0.4, 0.7999, r.t_f] {
        let (a, b) = (traj.jet(t).unwrap(), r.jet(t).unwrap());
        let d = (a.y - b.y).norm() + (a.yd - b.yd).norm() + (a.ydd - b.ydd).norm();
        assert!(d < 1e-9, "t = {t}: jets differ by {d:e}");
    }
    // Beyond T the trajectory holds its end point (the last sample's midpoint needs it).
    assert_eq!(traj.jet(r.t_f + 5e-4).unwrap(), traj.jet(r.t_f).unwrap());
    let mut c = Controller::new(r.device, traj, ControllerConfig::default(), 0.0).unwrap();
    let sim = simulate(
        &mut c,
        &Plant::new(r.device),
        PlantState::at_rest(r.posture(0.0)),
        &SimOptions::new(0.0, r.t_f),
    )
    .unwrap();
    let e = final_error_deg(&sim);
    assert!(
        e[..3].iter().all(|x| x.abs() < 1e-3),
        "final error (deg) {e:?}"
    );
    assert!(e[3].abs() < 1e-2, "final error (deg) {e:?}");
}

/// The sampled loop converges to the continuous one at second order in the sample time:
/// with the paper's slow ends (λ3 ≈ 3e-5 at t_f), the y3 channel amplifies O(T²) flat
/// errors into a θ3 error of degrees at 1 kHz that falls by 4 per halving of T.
#[test]
fn zero_error_tracking_converges_at_second_order_in_the_sample_time() {
    let r = PostureReference::paper_like(Device::paper_laptop());
    let errors: Vec<f64> = [1e-3, 5e-4, 2.5e-4]
        .iter()
        .map(|&t| Vector4::from(zero_error_run(&r, t).summary.final_error.unwrap()).norm())
        .collect();
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!((3.6..4.4).contains(&ratio), "errors {errors:?}");
    }
    let sim = zero_error_run(&r, 1e-3);
    let flat = Vector3::from(sim.summary.final_flat_error).norm();
    assert!(flat < 1e-5, "final flat error {flat}");
}

/// Closed form of ë + 2a ė + a² e = 0.
fn critically_damped(a: f64, e0: f64, ed0: f64, t: f64) -> f64 {
    (e0 + (a * e0 + ed0) * t) * (-a * t).exp()
}

#[test]
fn flat_error_obeys_the_designed_linear_dynamics() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let plant = Plant::new(r.device);
    let (t0, duration) = (0.3, 0.3);
    // Per-output gains: channel 2 gets (s + 10)², the others the paper's (s + 20)².
    let config = ControllerConfig {
        kp: Vector3::new(400.0, 100.0, 400.0),
        kv: Vector3::new(40.0, 20.0, 40.0),
        ..ControllerConfig::default()
    };
    let poles = [20.0, 10.0, 20.0];
    let options = SimOptions::new(t0, duration);
    let base = run(
        &r,
        &plant,
        config,
        PlantState::at_rest(r.posture(t0)),
        options,
    );
    let offset = Vector4::new(1e-5, -2e-5, 1.5e-5, 1e-4);
    let mut c = Controller::new(r.device, r.clone(), config, t0).unwrap();
    c.set_rates(c.rates() + Vector2::new(1e-4, -1e-4));
    let pert = simulate(
        &mut c,
        &plant,
        PlantState::at_rest(r.posture(t0) + offset),
        &options,
    )
    .unwrap();
    assert!(pert.stopped.is_none());
    assert!(pert.record.command_detail.iter().all(|c| !c.flags.any()));
    // The difference of the two runs is the response of the linearised loop.
    let delta = |k: usize| {
        let (p, b) = (
            &pert.record.command_detail[k],
            &base.record.command_detail[k],
        );
        (
            p.flat_error - b.flat_error,
            p.flat_error_rate - b.flat_error_rate,
        )
    };
    let (e0, ed0) = delta(0);
    assert!(
        e0.abs().min() > 1e-6 && ed0.abs().min() > 1e-6,
        "{e0} {ed0}"
    );
    for i in 0..3 {
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        for (k, t) in pert.record.t.iter().enumerate() {
            let cf = critically_damped(poles[i], e0[i], ed0[i], t - t0);
            worst = worst.max((delta(k).0[i] - cf).abs());
            peak = peak.max(cf.abs());
        }
        assert!(
            worst < 2e-3 * peak,
            "channel {i}: max deviation {worst:.3e} vs peak {peak:.3e}"
        );
    }
}

#[test]
fn nominal_plant_conserves_momentum() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let sim = zero_error_run(&r, 1e-3);
    assert!(sim.summary.peak_momentum < 1e-12);
    assert!(sim.summary.peak_model_momentum < 1e-12);
    let scale = r.device.a().norm() * 1.0;
    assert!(sim
        .record
        .momentum
        .iter()
        .all(|h| Vector3::from(*h).norm() < 1e-12 * scale));
}

fn mismatched(dev: &Device) -> Device {
    let [base, r1, r2, hinge] = *dev.bodies();
    Device::new(
        Body {
            mass: base.mass * 1.05,
            ..base
        },
        r1,
        r2,
        Body {
            com: [0.0, -0.055, 0.0],
            ..hinge
        },
    )
    .unwrap()
}

#[test]
fn parameter_mismatch_is_reported_not_hidden() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let plant = Plant::new(mismatched(&r.device));
    let sim = run(
        &r,
        &plant,
        ControllerConfig::default(),
        PlantState::at_rest(r.posture(0.0)),
        SimOptions::new(0.0, r.t_f),
    );
    let s = &sim.summary;
    // The plant conserves its own momentum; the controller's model does not describe it.
    assert!(s.peak_momentum < 1e-12);
    assert!(
        (1e-2..1.0).contains(&s.peak_model_momentum),
        "{}",
        s.peak_model_momentum
    );
    assert!(sim
        .record
        .model_momentum
        .iter()
        .skip(1)
        .any(|h| Vector3::from(*h).norm() > 0.0));
    // Reported, finite, and bounded by the hinge policy.
    let e = s.final_error.unwrap();
    assert!(e.iter().all(|x| x.is_finite()));
    assert!(Vector4::from(e).norm() > deg(1e-3), "mismatch must show");
    assert!(s.peak_speeds[2] <= 60.0);
    assert!(sim
        .record
        .posture
        .iter()
        .all(|q| q.iter().all(|x| x.is_finite())));
}

fn hinge_rate_bounded(sim: &Simulation, limit: f64) {
    for c in &sim.record.command_detail {
        assert!(c.rotor_speeds.iter().all(|x| x.is_finite()));
        assert!(c.rates[2].abs() <= limit);
        if c.flags.hinge_limited && !c.flags.saturated {
            assert!(c.rates[2].abs() == limit || c.rates[2] == 0.0);
        }
    }
}

#[test]
fn hinge_policy_clips_u3_when_lambda3_is_small() {
    let r = PostureReference::brisk(Device::paper_laptop());
    // A 0.01° ψ error: corrected only through λ3 = −ḟ13, which asks for huge hinge rates.
    let mut x0 = PlantState::at_rest(r.posture(0.0));
    x0.posture[0] += deg(0.01);
    let sim = run(
        &r,
        &Plant::new(r.device),
        ControllerConfig::default(),
        x0,
        SimOptions::new(0.0, r.t_f),
    );
    assert!(sim.stopped.is_none());
    assert!(sim.summary.lambda3_events > 0);
    hinge_rate_bounded(&sim, 60.0);
    // One sample near the end, where λ3 is small: with a huge limit the unclipped rate shows.
    let t = 0.79;
    let q = r.posture(t) + Vector4::new(deg(0.05), 0.0, 0.0, 0.0);
    let step = |limit: f64| -> Command {
        let config = ControllerConfig {
            hinge_rate_limit: limit,
            ..ControllerConfig::default()
        };
        Controller::new(r.device, r.clone(), config, t)
            .unwrap()
            .step(t, &q)
            .unwrap()
    };
    let free = step(1e9);
    let clipped = step(60.0);
    assert!(
        !free.flags.hinge_limited && free.rates[2].abs() > 60.0,
        "{free:?}"
    );
    assert!(clipped.flags.hinge_limited);
    assert_eq!(clipped.rates[2], 60.0f64.copysign(free.rates[2]));
    // θ, φ channels are untouched by the hinge policy.
    assert_eq!(clipped.rates.xy(), free.rates.xy());
}

#[test]
fn decoupling_singular_policy_holds_the_hinge() {
    let dev = Device::paper_laptop();
    let target = Vector4::new(deg(30.0), deg(20.0), deg(20.0), deg(5.0));
    let it = dev.input_transform(target[1], target[2]).unwrap();
    let y = Vector3::new(target[1], target[2], target[0] - it.f[2] * target[3]);
    // Hold a posture at rest: ẏ_d = 0, so λ3 = −ḟ13 = 0 at u = 0 and eq. (14) is singular.
    let hold = move |_t: f64| -> flatfall::Result<FlatJet> {
        Ok(FlatJet {
            y,
            yd: Vector3::zeros(),
            ydd: Vector3::zeros(),
        })
    };
    let mut c = Controller::new(dev, hold, ControllerConfig::default(), 0.0).unwrap();
    assert_eq!(c.rates(), Vector2::zeros());
    // On the target at rest: u3 = 0/0 in eq. (17); the policy holds the hinge.
    let cmd = c.step(0.0, &target).unwrap();
    assert!(cmd.flags.decoupling_singular && !cmd.flags.hinge_limited);
    assert_eq!(cmd.lambda3, 0.0);
    assert_eq!(cmd.rotor_speeds, Vector3::zeros());
    assert_eq!(c.rates(), Vector2::zeros());
    // Off the target in θ: the θ channel acts toward the target; u3 stays finite and bounded.
    let measured = target + Vector4::new(0.0, deg(-1.0), 0.0, 0.0);
    let cmd = c.step(1e-3, &measured).unwrap();
    assert!(cmd.rates[0] > 0.0 && cmd.rates[1] == 0.0);
    assert!(cmd.rotor_speeds.iter().all(|x| x.is_finite()));
    assert!(cmd.rates[2].abs() <= 60.0);
    assert!(c.rates()[0] > 0.0);
    // A closed loop from there stays finite.
    let plant = Plant::new(dev);
    let mut c = Controller::new(dev, hold, ControllerConfig::default(), 0.0).unwrap();
    let sim = simulate(
        &mut c,
        &plant,
        PlantState::at_rest(measured),
        &SimOptions::new(0.0, 0.5),
    )
    .unwrap();
    assert!(sim.stopped.is_none());
    hinge_rate_bounded(&sim, 60.0);
    assert!(sim
        .record
        .posture
        .iter()
        .all(|q| q.iter().all(|x| x.is_finite())));
}

#[test]
fn saturation_scales_commands_and_the_integrator_does_not_wind_up() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let peak = r.peak_rotor_speeds(1600);
    let limit = 0.9 * peak[0];
    let config = ControllerConfig {
        speed_limits: [Some(limit); 3],
        ..ControllerConfig::default()
    };
    let servo = Actuator {
        time_constant: 0.0,
        limit: Some(limit),
    };
    let plant = Plant::with_actuators(r.device, [servo; 3]).unwrap();
    let sim = run(
        &r,
        &plant,
        config,
        PlantState::at_rest(r.posture(0.0)),
        SimOptions::new(0.0, r.t_f),
    );
    assert!(sim.stopped.is_none());
    assert!(sim.summary.time_saturated > 0.0);
    let mut flagged = 0;
    for c in &sim.record.command_detail {
        let worst = c.rotor_speeds.abs().max();
        assert!(worst <= limit * (1.0 + 1e-12), "{worst} > {limit}");
        if c.flags.saturated {
            flagged += 1;
            assert!(c.scale < 1.0 && c.scale > 0.0);
            assert!((worst - limit).abs() < 1e-9 * limit);
        } else {
            assert_eq!(c.scale, 1.0);
        }
    }
    assert!(flagged > 10);
    // Anti-windup: the commanded rates stay near what the reference needs, and θ, φ are
    // back on the reference at the end.
    let peak_rate = (0..=800)
        .map(|k| r.rates(k as f64 * 1e-3).xy().abs().max())
        .fold(0.0, f64::max);
    for c in &sim.record.command_detail {
        assert!(c.rates.xy().abs().max() < 1.5 * peak_rate);
    }
    let e = final_error_deg(&sim);
    assert!(
        e[1].abs() < 0.1 && e[2].abs() < 0.1,
        "final error (deg) {e:?}"
    );
}

#[test]
fn sensor_noise_is_seeded_and_reproducible() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let plant = Plant::new(r.device);
    let noisy = |seed| {
        let mut options = SimOptions::new(0.0, 0.2);
        options.sensor = Some(Sensor::new(Vector4::repeat(1e-7), seed).unwrap());
        run(
            &r,
            &plant,
            ControllerConfig::default(),
            PlantState::at_rest(r.posture(0.0)),
            options,
        )
    };
    let (a, b, c) = (noisy(1), noisy(1), noisy(2));
    assert_eq!(a.record, b.record);
    assert_ne!(a.record.commands, c.record.commands);
    // The controller saw the noise from the first sample on.
    assert!(Vector3::from(a.record.flat_error[0]).norm() > 0.0);
}

#[test]
fn a_failing_run_stops_with_a_typed_error() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let inner = r.clone();
    let until = move |t: f64| -> flatfall::Result<FlatJet> {
        if t > 0.05 + 1e-9 {
            Err(Error::InvalidParameter {
                what: "t",
                value: t,
                reason: "beyond the test reference",
            })
        } else {
            inner.jet(t)
        }
    };
    let mut c = Controller::new(r.device, until, ControllerConfig::default(), 0.0).unwrap();
    let sim = simulate(
        &mut c,
        &Plant::new(r.device),
        PlantState::at_rest(r.posture(0.0)),
        &SimOptions::new(0.0, r.t_f),
    )
    .unwrap();
    // The sample at t = 0.05 also needs the reference at t + T/2: it is the one that fails.
    let stop = sim.stopped.unwrap();
    assert!((stop.t - 0.05).abs() < 1e-12, "{}", stop.t);
    assert!(matches!(
        stop.error,
        Error::InvalidParameter { what: "t", .. }
    ));
    assert_eq!(sim.record.t.len(), 50);
    assert!((sim.summary.t_end - 0.049).abs() < 1e-12);
    assert!(sim.summary.final_error.is_some());
}

#[test]
fn controller_rejects_bad_input_and_keeps_its_state() {
    let r = PostureReference::brisk(Device::paper_laptop());
    let dev = r.device;
    let mut c = Controller::new(dev, r.clone(), ControllerConfig::default(), 0.0).unwrap();
    let u = c.rates();
    let q = r.posture(0.0);
    let nan = Vector4::new(f64::NAN, q[1], q[2], q[3]);
    assert!(matches!(
        c.step(0.0, &nan),
        Err(Error::InvalidParameter { .. })
    ));
    let vertical = Vector4::new(q[0], std::f64::consts::FRAC_PI_2, q[2], q[3]);
    assert!(matches!(
        c.step(0.0, &vertical),
        Err(Error::Singular {
            set: SingularSet::Euler,
            ..
        })
    ));
    // D(θ, φ) = cos θ (a1 cos φ − a2 sin φ) = 0 at tan φ = a1/a2 (a3 = 0 for this device).
    let an = dev.an();
    let phi0 = (an[0] / an[1]).atan();
    let on_d = Vector4::new(q[0], 0.0, phi0, q[3]);
    assert!(matches!(
        c.step(0.0, &on_d),
        Err(Error::Singular {
            set: SingularSet::InputTransform,
            ..
        })
    ));
    assert_eq!(c.rates(), u);
    let fresh = Controller::new(dev, r.clone(), ControllerConfig::default(), 0.0)
        .unwrap()
        .step(0.0, &q)
        .unwrap();
    assert_eq!(c.step(0.0, &q).unwrap(), fresh);
    for bad in [
        ControllerConfig {
            sample_time: 0.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            kp: Vector3::new(400.0, -1.0, 400.0),
            ..ControllerConfig::default()
        },
        ControllerConfig {
            hinge_rate_limit: f64::INFINITY,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            speed_limits: [None, Some(f64::NAN), None],
            ..ControllerConfig::default()
        },
    ] {
        assert!(Controller::new(dev, r.clone(), bad, 0.0).is_err());
    }
}

/// The law of eq. (11)–(18) written with the public maps (the whole input transformation,
/// `Device::decoupling`): (w, u3, e, ė, λ3) at (q, u) for the reference jet there, u3 without
/// the λ3 policy.
fn law_by_public_maps(
    dev: &Device,
    config: &ControllerConfig,
    jet: &FlatJet,
    q: &Vector4<f64>,
    u: &Vector2<f64>,
) -> (Vector2<f64>, f64, Vector3<f64>, Vector3<f64>, f64) {
    let (psi, theta, phi, theta3) = (q[0], q[1], q[2], q[3]);
    let it = dev.input_transform(theta, phi).unwrap();
    let f13_dot = it.f_dot(2, u[0], u[1]);
    let y = Vector3::new(theta, phi, psi - it.f[2] * theta3);
    let yd = Vector3::new(
        u[0],
        u[1],
        it.f[0] * u[0] + it.f[1] * u[1] - f13_dot * theta3,
    );
    let (e, ed) = (jet.y - y, jet.yd - yd);
    let v = jet.ydd + config.kv.component_mul(&ed) + config.kp.component_mul(&e);
    let dec = dev.decoupling(theta, phi, theta3, u[0], u[1]).unwrap();
    let u3 = dec.theta3_dot(&v.xy(), v[2]);
    (v.xy(), u3, e, ed, dec.lambda[2])
}

/// What one sample commands and reports by the module documentation's scheme, with the public
/// maps: the law at the sample (t, q, u) for e, ė, λ3 and w; the midpoint state predicted with
/// the hinge rate `held` of the previous command, or, without one, with the law's u3 at the
/// sample; the law at the midpoint; the rotor speeds there. (rates, rotor speeds, e, ė, λ3,
/// next u).
#[allow(clippy::type_complexity)]
fn sample_by_public_maps(
    dev: &Device,
    config: &ControllerConfig,
    r: &PostureReference,
    t: f64,
    q: &Vector4<f64>,
    u: &Vector2<f64>,
    held: Option<f64>,
) -> (
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    Vector3<f64>,
    f64,
    Vector2<f64>,
) {
    let half = 0.5 * config.sample_time;
    let (w, u3, e, ed, lambda3) = law_by_public_maps(dev, config, &r.jet(t).unwrap(), q, u);
    let u3 = held.unwrap_or(u3);
    let it = dev.input_transform(q[1], q[2]).unwrap();
    let psi_dot = it.psi_dot(&Vector3::new(u[0], u[1], u3));
    let q_m = q + Vector4::new(psi_dot, u[0], u[1], u3) * half;
    let u_m = u + w * half;
    let (w_m, u3_m, ..) = law_by_public_maps(dev, config, &r.jet(t + half).unwrap(), &q_m, &u_m);
    let rates = Vector3::new(u_m[0], u_m[1], u3_m);
    let speeds = dev.rotor_speeds(q_m[1], q_m[2], &rates).unwrap();
    let next = u + w_m * config.sample_time;
    (rates, speeds, e, ed, lambda3, next)
}

#[test]
fn a_step_matches_the_law_written_with_the_public_maps() {
    let skewed = Device::new(
        Body::cuboid(0.7, [0.3, 0.2, 0.02], [0.12, 0.01, 0.004]),
        Body::cylinder(0.15, 0.1, 0.01, [0.14, -0.02, 0.01]),
        Body::cylinder(0.12, 0.015, 0.05, [-0.02, 0.03, -0.01]),
        Body::cylinder(0.25, 0.2, 0.008, [0.01, -0.06, 0.02]),
    )
    .unwrap();
    assert!(skewed.an()[2].abs() > 1e-4, "f12 must not vanish");
    let close = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(1e-12f64, |m, x| m.max(x.abs()));
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * scale)
    };
    let mut checked = [0, 0];
    for dev in [Device::paper_laptop(), skewed] {
        let r = PostureReference::brisk(dev);
        let config = ControllerConfig {
            hinge_rate_limit: 1e6,
            ..ControllerConfig::default()
        };
        for k in 1..40 {
            let t = 0.02 * k as f64;
            // Off the reference, so that every error and the decoupling terms are non-zero.
            let q = r.posture(t) + Vector4::new(1e-3, -2e-3, 1.5e-3, 4e-3);
            let u = r.rates(t).xy() + Vector2::new(0.02, -0.03);
            let mut c = Controller::new(dev, r.clone(), config, t).unwrap();
            c.set_rates(u);
            // A run's first step (no previous command), then the next sample's, which predicts
            // its midpoint with the first step's hinge rate. Both off the reference.
            let t2 = t + config.sample_time;
            let q2 = r.posture(t2) + Vector4::new(-2e-3, 1e-3, 2e-3, -3e-3);
            let first = c.step(t, &q).unwrap();
            let u2 = c.rates();
            let second = c.step(t2, &q2).unwrap();
            for (i, (cmd, t, q, u, held, next)) in [
                (first, t, q, u, None, u2),
                (second, t2, q2, u2, Some(first.rates[2]), c.rates()),
            ]
            .into_iter()
            .enumerate()
            {
                if cmd.flags.any() {
                    continue;
                }
                let (rates, speeds, e, ed, lambda3, next_u) =
                    sample_by_public_maps(&dev, &config, &r, t, &q, &u, held);
                assert!(close(cmd.rates.as_slice(), rates.as_slice()), "t = {t}");
                assert!(
                    close(cmd.rotor_speeds.as_slice(), speeds.as_slice()),
                    "t = {t}"
                );
                assert!(close(cmd.flat_error.as_slice(), e.as_slice()), "t = {t}");
                assert!(
                    close(cmd.flat_error_rate.as_slice(), ed.as_slice()),
                    "t = {t}"
                );
                assert!(close(&[cmd.lambda3], &[lambda3]), "t = {t}");
                assert!(close(next.as_slice(), next_u.as_slice()), "t = {t}");
                checked[i] += 1;
            }
            // The held hinge rate changes the command, and a new run or a new reference drops
            // it: the step is then a run's first, as a new controller's.
            let fresh = |u: Vector2<f64>| {
                let mut c = Controller::new(dev, r.clone(), config, t2).unwrap();
                c.set_rates(u);
                c.step(t2, &q2).unwrap()
            };
            assert_ne!(second, fresh(u2), "t = {t}");
            c.set_rates(u2);
            assert_eq!(c.step(t2, &q2).unwrap(), fresh(u2), "t = {t}");
            let u3 = c.rates();
            c.set_reference(r.clone());
            assert_eq!(c.rates(), u3);
            assert_eq!(c.step(t2, &q2).unwrap(), fresh(u3), "t = {t}");
        }
    }
    assert!(
        checked.iter().all(|&n| n > 60),
        "{checked:?} steps compared"
    );
}
