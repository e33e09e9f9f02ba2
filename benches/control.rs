//! Speed of the embedded loop, against the goals of the closed-loop issue: one controller
//! step ≤ 100 ns, one RK4 plant step ≤ 150 ns, a whole 0.8 s closed loop at 1 kHz ≤ 1 ms;
//! and of the adaptive loop's own per-sample work: the estimator's update ≤ 200 ns.
//! Each bench prints "measured vs goal" after criterion's own report.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::PostureReference;
use criterion::{criterion_group, criterion_main, Criterion};
use flatfall::estimator::{EstimatorConfig, KinematicsEstimator};
use flatfall::lag::{LagCompensator, LagConfig};
use flatfall::sensors::{PostureFilter, SensorModel, Sensors};
use flatfall::{
    Controller, ControllerConfig, Device, Error, FlatJet, Plant, PlantState, Reference,
};
use nalgebra::{Vector3, Vector4};

/// The test manoeuvre's flat jet tabulated every T/2: the controller's two reference
/// evaluations per sample become lookups, so the benches time the controller, not the
/// test reference's quadrature (a planner's plan is a cheap polynomial evaluation).
#[derive(Clone)]
struct Table {
    h: f64,
    jets: Vec<FlatJet>,
}

impl Table {
    fn new(r: &PostureReference, sample_time: f64) -> Self {
        let h = 0.5 * sample_time;
        let n = (r.t_f / h).round() as usize + 1;
        let jets = (0..=n).map(|k| r.jet(k as f64 * h).unwrap()).collect();
        Table { h, jets }
    }
}

impl Reference for Table {
    fn jet(&self, t: f64) -> flatfall::Result<FlatJet> {
        // The nearest node, rounding by truncation: a call to `round` would add its own
        // saving and restoring of the caller's registers to the time of each lookup.
        let k = t / self.h + 0.5;
        if k >= 0.0 {
            if let Some(jet) = self.jets.get(k as usize) {
                return Ok(*jet);
            }
        }
        Err(Error::InvalidParameter {
            what: "t",
            value: t,
            reason: "outside the tabulated reference",
        })
    }
}

fn show(seconds: f64) -> String {
    if seconds < 1e-6 {
        format!("{:.1} ns", seconds * 1e9)
    } else if seconds < 1e-3 {
        format!("{:.2} us", seconds * 1e6)
    } else {
        format!("{:.3} ms", seconds * 1e3)
    }
}

/// Samples criterion takes per bench (its default); they follow its warm-up calls.
const SAMPLES: usize = 100;

/// Bench `f` under criterion, then print the median time per call over criterion's samples
/// against `goal`, and the fastest sample (the least disturbed by other load on the machine).
fn timed(c: &mut Criterion, name: &str, goal: Duration, mut f: impl FnMut()) {
    let mut calls: Vec<(Duration, u64)> = Vec::new();
    c.bench_function(name, |b| {
        b.iter_custom(|n| {
            let start = Instant::now();
            for _ in 0..n {
                f();
            }
            let elapsed = start.elapsed();
            calls.push((elapsed, n));
            elapsed
        })
    });
    let mut per_call: Vec<f64> = calls[calls.len().saturating_sub(SAMPLES)..]
        .iter()
        .map(|(d, n)| d.as_secs_f64() / *n as f64)
        .collect();
    if per_call.is_empty() {
        return; // criterion ran in a mode without samples (--profile-time, --test)
    }
    per_call.sort_by(f64::total_cmp);
    let median = per_call[per_call.len() / 2];
    let verdict = if median <= goal.as_secs_f64() {
        "met"
    } else {
        "MISSED"
    };
    println!(
        "{name}: measured {} vs goal <= {} ({verdict}; median of {} samples, fastest sample {})",
        show(median),
        show(goal.as_secs_f64()),
        per_call.len(),
        show(per_call[0])
    );
}

fn benches(c: &mut Criterion) {
    let dev = Device::paper_laptop();
    let r = PostureReference::brisk(dev);
    let config = ControllerConfig::default();
    let table = Table::new(&r, config.sample_time);
    let plant = Plant::new(dev);

    // The controller steps through the test manoeuvre's samples, measured on the reference
    // (zero error), as in a run: a step uses what the previous one left (the controller's
    // state). After the last sample a new run starts from the first, with the integrator
    // states reset: one step in 800 is a run's first.
    let steps = (r.t_f / config.sample_time).round() as usize;
    let samples: Vec<(f64, Vector4<f64>)> = (0..steps)
        .map(|k| {
            let t = k as f64 * config.sample_time;
            (t, r.posture(t))
        })
        .collect();
    let mut controller = Controller::new(dev, table.clone(), config, 0.0).unwrap();
    let u0 = controller.rates();
    let mut k = 0;
    timed(c, "controller step", Duration::from_nanos(100), || {
        if k == steps {
            k = 0;
            controller.set_rates(u0);
        }
        let (t, q) = &samples[k];
        black_box(controller.step(black_box(*t), black_box(q)).unwrap());
        k += 1;
    });

    let t = 0.4;
    let x = PlantState::at_rest(r.posture(t));
    let command = r.rotor_speeds(t);
    timed(c, "RK4 plant step", Duration::from_nanos(150), || {
        black_box(
            plant
                .step(black_box(&x), black_box(&command), black_box(1e-3))
                .unwrap(),
        );
    });

    // The adaptive loop's per-sample work besides the controller: the estimator's update
    // (four Givens rotations), the sensors, the posture filter and the lead.
    let k_nominal = dev.kinematics_matrix();
    let mut estimator = KinematicsEstimator::new(&k_nominal, EstimatorConfig::default()).unwrap();
    let speeds: Vec<Vector3<f64>> = (0..steps)
        .map(|k| r.rotor_speeds(k as f64 * 1e-3))
        .collect();
    let omegas: Vec<Vector3<f64>> = speeds.iter().map(|s| -(k_nominal * s)).collect();
    let mut k = 0;
    timed(c, "estimator update", Duration::from_nanos(200), || {
        if k == steps {
            k = 0;
        }
        black_box(estimator.update(black_box(&omegas[k]), black_box(&speeds[k])));
        k += 1;
    });
    timed(c, "estimator estimate", Duration::from_micros(1), || {
        black_box(black_box(&estimator).estimate());
    });
    let model = SensorModel {
        gyro_noise: 3e-3,
        gyro_bias: [1e-3, -1e-3, 5e-4],
        speed_resolution: 0.1,
        hinge_resolution: 1e-4,
        attitude_noise: [1e-3; 3],
        hinge_noise: 1e-3,
        ..SensorModel::default()
    };
    let mut sensors = Sensors::new(model, 3).unwrap();
    let mut filter = PostureFilter::new(0.05).unwrap();
    let mut lag = LagCompensator::new(LagConfig::default(), 1e-3).unwrap();
    let bias = Vector3::zeros();
    let mut k = 0;
    timed(
        c,
        "sensors + posture filter + lag update and lead",
        Duration::from_nanos(300),
        || {
            if k == steps {
                k = 0;
            }
            let q = samples[k].1;
            let m = sensors
                .measure(&q, &omegas[k], &speeds[k], &speeds[k], &bias, 1e-3)
                .unwrap();
            let estimate = filter.update(&m, &bias, 1e-3);
            lag.observe(&m.speeds);
            let c = lag.lead(&speeds[k], &m.speeds);
            lag.sent(&c);
            black_box((estimate, c));
            k += 1;
        },
    );

    let mut controller = Controller::new(dev, table, config, 0.0).unwrap();
    let start = PlantState::at_rest(r.posture(0.0));
    timed(
        c,
        "closed loop 0.8 s at 1 kHz",
        Duration::from_millis(1),
        || {
            controller.set_rates(u0);
            let mut x = start;
            for k in 0..steps {
                let t = k as f64 * config.sample_time;
                let cmd = controller.step(t, &x.posture).unwrap();
                x = plant
                    .step(&x, &cmd.rotor_speeds, config.sample_time)
                    .unwrap();
            }
            black_box(x);
        },
    );
}

criterion_group!(control, benches);
criterion_main!(control);
