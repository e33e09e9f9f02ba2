//! Planner timing: Table I with the rates reversed on the paper laptop.

use criterion::{criterion_group, criterion_main, Criterion};
use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
use flatfall::replan::{simulate_replanning, ReplanConfig};
use flatfall::{ControllerConfig, Device, Plant, PlantState};
use nalgebra::Vector4;
use std::hint::black_box;
use std::time::Instant;

fn bench_planner(c: &mut Criterion) {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let lim = Limits::default();
    let opts = PlanOptions::default();
    let p = planner::plan(&dev, &m, &lim, &opts).expect("reversed Table I plans");
    let r = &p.report;
    println!(
        "plan (reversed Table I): {} SCP iterations, {} QPs, {} Clarabel iterations, {:.3} ms per QP, {} samples",
        r.iterations,
        r.qp_solves,
        r.qp_iterations,
        1e3 * r.qp_seconds / r.qp_solves as f64,
        r.samples
    );
    let mut times: Vec<f64> = (0..20)
        .map(|_| {
            let t = Instant::now();
            black_box(planner::plan(&dev, &m, &lim, &opts).unwrap());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!(
        "plan median {:.2} ms (goal <= 20 ms) over 20 solves",
        1e3 * times[10]
    );
    let mut group = c.benchmark_group("planner");
    group.sample_size(20);
    group.bench_function("plan_reversed_table_one", |b| {
        b.iter(|| planner::plan(black_box(&dev), &m, &lim, &opts).unwrap())
    });
    group.bench_function("plan_reversed_table_one_warm", |b| {
        b.iter(|| {
            planner::plan_warm(black_box(&dev), &m, &lim, &opts, Some(&p.coefficients)).unwrap()
        })
    });
    // A replan in flight at t = 0.2 s from a measured state off the plan by
    // (+0.5°, −0.5°, +0.5°, +0.25°) on (ψ, θ, φ, θ3), warm-started from the plan's tail (what
    // the replanning controller does every 25 ms), and the same from the plan's own state.
    let t = 0.2;
    let here = p.eval(t).unwrap();
    let off = Vector4::new(0.5, -0.5, 0.5, 0.25).map(f64::to_radians);
    for (label, start) in [
        ("measured state 0.5 deg off the plan", here.posture + off),
        ("the plan's own state", here.posture),
    ] {
        let tail = Maneuver {
            duration: m.duration - t,
            start,
            start_rates: here.rates,
            start_accels: here.accels,
            ..m
        };
        let one = planner::replan(&dev, &tail, &lim, &opts, &p.trajectory, t).unwrap();
        let mut replans: Vec<f64> = (0..50)
            .map(|_| {
                let c = Instant::now();
                black_box(planner::replan(&dev, &tail, &lim, &opts, &p.trajectory, t).unwrap());
                c.elapsed().as_secs_f64()
            })
            .collect();
        replans.sort_by(f64::total_cmp);
        let r = &one.report;
        println!(
            "replan at t = 0.2 s from {label}: median {:.3} ms (goal <= 0.3 ms), fastest {:.3} ms; \
             {} SCP iterations, {} QPs ({} Clarabel iterations, {:.3} ms), {} samples, {} points verified",
            1e3 * replans[25],
            1e3 * replans[0],
            r.iterations,
            r.qp_solves,
            r.qp_iterations,
            1e3 * r.qp_seconds,
            r.samples,
            r.verified_points
        );
        if start != here.posture {
            group.bench_function("replan_t0.2_measured_off_plan", |b| {
                b.iter(|| {
                    planner::replan(black_box(&dev), &tail, &lim, &opts, &p.trajectory, t).unwrap()
                })
            });
        }
    }
    // The replans of a whole closed-loop run: Table I reversed from the paper's kind of
    // initial error (+2°, −2°, +2°, +1°), replanning every 25 ms (the default period).
    let plant = Plant::new(dev);
    let config = ControllerConfig {
        hinge_feedforward: true,
        ..ControllerConfig::default()
    };
    let start =
        PlantState::at_rest(m.start + Vector4::new(2.0, -2.0, 2.0, 1.0).map(f64::to_radians));
    let mut in_loop: Vec<f64> = Vec::new();
    for _ in 0..5 {
        let run = simulate_replanning(
            &dev,
            &p,
            &plant,
            start,
            config,
            &ReplanConfig::default(),
            1,
            None,
        )
        .unwrap();
        in_loop.extend(run.replans.solve_seconds);
    }
    in_loop.sort_by(f64::total_cmp);
    println!(
        "replans in the closed loop (Table I reversed, (+2, -2, +2, +1) deg initial error, 5 runs, {} replans): \
         median {:.3} ms (goal <= 0.3 ms), slowest {:.3} ms",
        in_loop.len(),
        1e3 * in_loop[in_loop.len() / 2],
        1e3 * in_loop[in_loop.len() - 1]
    );
    group.finish();
}

criterion_group!(benches, bench_planner);
criterion_main!(benches);
