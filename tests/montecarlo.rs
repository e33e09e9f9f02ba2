//! Monte Carlo studies: determinism for a seed whatever the thread count, batches that match
//! the whole, success accounting, statistics, worst-case replay and argument checks.

use std::sync::OnceLock;

use flatfall::montecarlo::{
    draw, Aggregate, ControllerKind, Dispersions, MonteCarlo, MonteCarloError, Outcome, RunRecord,
    MAX_INITIAL_ERROR_SIGMA, PERCENTILES,
};
use flatfall::planner::{self, Limits, Maneuver, Plan, PlanOptions};
use flatfall::replan::PlanReference;
use flatfall::watch::Watch;
use flatfall::{simulate, Controller, ControllerConfig, Device, Plant, PlantState, Sensor};
use flatfall::{SimOptions, Stop};
use nalgebra::Vector4;

fn plan() -> &'static Plan {
    static PLAN: OnceLock<Plan> = OnceLock::new();
    PLAN.get_or_init(|| {
        planner::plan(
            &Device::paper_laptop(),
            &Maneuver::paper_reversed(),
            &Limits::default(),
            &PlanOptions::default(),
        )
        .unwrap()
    })
}

fn deg(x: f64) -> f64 {
    x.to_radians()
}

fn dispersions() -> Dispersions {
    Dispersions {
        initial_error: [deg(0.2); 4],
        mass_rel: 0.02,
        com: 0.002,
        lag: (0.0, 0.004),
        sensor_noise: [deg(0.01); 4],
        ..Dispersions::default()
    }
}

fn study(kind: ControllerKind) -> MonteCarlo {
    MonteCarlo {
        dispersions: dispersions(),
        seed: 42,
        ..MonteCarlo::new(Device::paper_laptop(), plan().clone(), kind)
    }
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn same_seed_same_runs_on_one_or_two_threads() {
    let mc = study(ControllerKind::Pd);
    let one = in_pool(1, || mc.run(16)).unwrap();
    let two = in_pool(2, || mc.run(16)).unwrap();
    assert_eq!(one, two);
    // The runs differ from each other (the dispersions are drawn per run) …
    assert_ne!(one.records[0].draw, one.records[1].draw);
    assert_ne!(one.records[0].final_error, one.records[1].final_error);
    // … and from another seed's.
    let other = MonteCarlo { seed: 43, ..mc };
    assert_ne!(other.run_one(0).unwrap().draw, one.records[0].draw);
}

#[test]
fn replanning_runs_are_deterministic_across_thread_counts() {
    let mc = study(ControllerKind::Replan);
    let one = in_pool(1, || mc.run_indices(&[0, 1, 2])).unwrap();
    let two = in_pool(2, || mc.run_indices(&[0, 1, 2])).unwrap();
    assert_eq!(one, two);
    assert!(one.iter().all(|r| r.replans > 0));
}

#[test]
fn a_batch_of_indices_matches_the_whole_study() {
    let mc = study(ControllerKind::Pd);
    let all = mc.run(10).unwrap();
    let part = mc.run_indices(&[7, 2, 9]).unwrap();
    for r in &part {
        assert_eq!(r, &all.records[r.index as usize]);
    }
    assert_eq!(
        part.iter().map(|r| r.index).collect::<Vec<_>>(),
        vec![7, 2, 9]
    );
}

fn expected_success(r: &RunRecord, tolerance: f64) -> bool {
    r.stop.is_none() && r.theta3_within && r.final_error.iter().all(|e| e.abs() <= tolerance)
}

#[test]
fn success_needs_the_tolerance_the_theta3_limits_and_no_stop() {
    // No dispersions: the replanning loop lands the nominal plant.
    let nominal = MonteCarlo::new(
        Device::paper_laptop(),
        plan().clone(),
        ControllerKind::Replan,
    );
    let r = nominal.run_one(0).unwrap();
    assert!(r.success && r.theta3_within && r.stop.is_none(), "{r:?}");
    assert!(r.final_error.iter().all(|e| e.abs() < deg(0.1)), "{r:?}");
    assert_eq!(r.draw.mass_factor, [1.0; 4]);
    // A tolerance below its landing error: the same run fails.
    let strict = MonteCarlo {
        tolerance: 1e-9,
        ..nominal.clone()
    };
    let s = strict.run_one(0).unwrap();
    assert!(!s.success && s.theta3_within);
    assert_eq!(s.final_error, r.final_error);
    // The nominal PD leaves the θ3 limits (see below): a slack wider than its excursion and
    // a tolerance wider than its landing error make it a success, either alone does not.
    let pd = MonteCarlo {
        controller: ControllerKind::Pd,
        ..nominal.clone()
    };
    let p = pd.run_one(0).unwrap();
    assert!(!p.success && !p.theta3_within && p.stop.is_none(), "{p:?}");
    let excess = (plan().limits.theta3.0 - p.theta3_range[0])
        .max(p.theta3_range[1] - plan().limits.theta3.1);
    let wide = p.final_error.iter().fold(0.0f64, |m, e| m.max(e.abs())) * 1.01;
    let with = |theta3_slack, tolerance| MonteCarlo {
        theta3_slack,
        tolerance,
        ..pd.clone()
    };
    let s = with(excess * 1.01, pd.tolerance).run_one(0).unwrap();
    assert!(s.theta3_within && s.final_error == p.final_error);
    assert_eq!(
        s.success,
        p.final_error.iter().all(|e| e.abs() <= pd.tolerance)
    );
    assert!(!with(0.0, wide).run_one(0).unwrap().success);
    assert!(!with(excess * 0.99, wide).run_one(0).unwrap().success);
    assert!(with(excess * 1.01, wide).run_one(0).unwrap().success);

    // The paper's PD at 1 kHz turns O(T²) flat errors into large θ3 excursions through the
    // small λ3 at the slow ends (tests/closed_loop.rs, docs/theory.md §5): its runs leave the θ3
    // limits and fail whatever their landing error.
    let mc = MonteCarlo {
        controller: ControllerKind::Pd,
        dispersions: Dispersions {
            initial_error: [deg(1.0); 4],
            ..Dispersions::default()
        },
        ..nominal
    };
    let res = mc.run(8).unwrap();
    let a = &res.aggregate;
    for r in &res.records {
        assert_eq!(r.success, expected_success(r, mc.tolerance), "{r:?}");
        let (lo, hi) = mc.plan.limits.theta3;
        assert_eq!(
            r.theta3_within,
            r.theta3_range[0] >= lo && r.theta3_range[1] <= hi
        );
    }
    assert!(a.theta3_within < a.runs, "{a:?}");
    assert_eq!(
        a.successes,
        res.records.iter().filter(|r| r.success).count()
    );
    assert_eq!(
        a.stopped,
        res.records.iter().filter(|r| r.stop.is_some()).count()
    );
    assert_eq!(a.success_rate, a.successes as f64 / 8.0);
}

#[test]
fn replanning_lands_more_runs_than_the_paper_pd() {
    let disp = Dispersions {
        initial_error: [deg(0.5); 4],
        ..Dispersions::default()
    };
    let pd = MonteCarlo {
        dispersions: disp,
        ..MonteCarlo::new(Device::paper_laptop(), plan().clone(), ControllerKind::Pd)
    };
    // The replanned trajectories ride the 90° limit; the loop may pass it by ~0.02°.
    let rp = MonteCarlo {
        controller: ControllerKind::Replan,
        theta3_slack: deg(0.1),
        ..pd.clone()
    };
    let (a, b) = (pd.run(4).unwrap(), rp.run(4).unwrap());
    println!(
        "pd {}/4, replan {}/4",
        a.aggregate.successes, b.aggregate.successes
    );
    assert!(b.aggregate.successes > a.aggregate.successes);
    assert_eq!(b.aggregate.successes, 4, "{:?}", b.records);
}

#[test]
fn aggregate_statistics_by_hand() {
    let o = |index, e: [f64; 4], success, theta3_within, stopped| Outcome {
        index,
        final_error: e,
        theta3_within,
        stopped,
        success,
        rejected: index as usize,
    };
    let outcomes = [
        o(0, [0.001, -0.002, 0.0, 0.0], true, true, false),
        o(1, [0.003, 0.004, 0.0, 0.1], false, true, false),
        o(2, [-0.004, 0.0, 0.0, 0.0], true, true, false),
        o(3, [0.0, 0.0, 0.0, 0.0], false, false, true),
    ];
    let a = Aggregate::of(&outcomes, 0.0035, 3).unwrap();
    assert_eq!((a.runs, a.successes, a.success_rate), (4, 2, 0.5));
    assert_eq!((a.theta3_within, a.stopped, a.rejected_draws), (3, 1, 6));
    // |e| <= 0.0035 on every angle among the runs that landed: run 0 (run 3 stopped in
    // mid-fall: it has no landing, and its error at the stop is not one).
    assert_eq!(a.within_tolerance, 1);
    let psi = [0.001, 0.003, -0.004];
    let mean = psi.iter().sum::<f64>() / 3.0;
    let var = psi.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 2.0;
    assert!((a.mean[0] - mean).abs() < 1e-18);
    assert!((a.std[0] - var.sqrt()).abs() < 1e-15);
    // |psi error| of the landed runs sorted: 0.001, 0.003, 0.004; the 50th percentile is
    // 0.003, the 90th between 0.003 and 0.004 at 0.8.
    assert_eq!(PERCENTILES[0], 50.0);
    assert!((a.abs_percentiles[0][0] - 0.003).abs() < 1e-15);
    assert!((a.abs_percentiles[1][0] - (0.003 + 0.8 * 0.001)).abs() < 1e-15);
    assert_eq!(a.abs_percentiles[4][3], 0.1);
    // None landed: no landing statistics, NaN rather than figures of mid-air errors.
    let none = Aggregate::of(&outcomes[3..], 0.0035, 3).unwrap();
    assert!(none.mean.iter().chain(&none.std).all(|x| x.is_nan()));
    assert!(none.abs_percentiles.iter().flatten().all(|x| x.is_nan()));
    // Failures first (run 1 has the larger error), then successes by error.
    assert_eq!(a.worst, vec![1, 3, 2]);
    assert!(matches!(
        Aggregate::of(&[], 0.01, 3),
        Err(MonteCarloError::InvalidInput { .. })
    ));
}

#[test]
fn a_worst_case_replays_exactly_through_the_plain_simulator() {
    let mc = study(ControllerKind::Pd);
    let res = mc.run(12).unwrap();
    let worst = res.worst_records()[0];
    assert_eq!(worst.index, res.aggregate.worst[0]);
    // The same record from its index alone and from its stored draw.
    assert_eq!(&mc.run_one(worst.index).unwrap(), worst);
    assert_eq!(&mc.replay(worst.index, &worst.draw).unwrap(), worst);
    // And from the public simulator, built by hand from the draw's values.
    let d = &worst.draw;
    let plant = Plant::with_actuators(d.plant_device(&mc.device).unwrap(), d.actuators()).unwrap();
    let reference = PlanReference {
        trajectory: mc.plan.trajectory,
        t0: 0.0,
    };
    let mut ctrl = Controller::new(mc.device, reference, ControllerConfig::default(), 0.0).unwrap();
    let sensor = Sensor::new(Vector4::from(mc.dispersions.sensor_noise), d.sensor_seed).unwrap();
    let start = mc.plan.maneuver.start + Vector4::from(d.initial_error);
    let options = SimOptions {
        sensor: Some(sensor),
        ..SimOptions::new(0.0, mc.plan.duration())
    };
    let sim = simulate(&mut ctrl, &plant, PlantState::at_rest(start), &options).unwrap();
    let last = Vector4::from(*sim.record.posture.last().unwrap());
    assert_eq!(
        flatfall::montecarlo::landing_error(&last, &mc.plan.maneuver.end),
        worst.final_error
    );
    assert_eq!(sim.stopped.map(|Stop { t, error }| (t, error)), worst.stop);
}

#[test]
fn draws_follow_their_distributions_and_perturb_the_plant() {
    let d = Dispersions {
        initial_error: [deg(1.0), deg(2.0), 0.0, deg(0.5)],
        mass_rel: 0.05,
        com: 0.003,
        lag: (0.002, 0.01),
        sensor_noise: [0.0; 4],
        gyro_bias: 0.01,
        release_error: 0.02,
        ..Dispersions::default()
    };
    let dev = Device::paper_laptop();
    let n = 4000;
    let draws: Vec<_> = (0..n).map(|i| draw(&d, &dev, 7, i).unwrap()).collect();
    let stats = |f: &dyn Fn(&flatfall::montecarlo::Draw) -> f64| {
        let v: Vec<f64> = draws.iter().map(f).collect();
        let m = v.iter().sum::<f64>() / n as f64;
        let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64).sqrt();
        (m, s)
    };
    for (k, sigma) in d.initial_error.iter().enumerate() {
        let (m, s) = stats(&|x| x.initial_error[k]);
        assert!(
            m.abs() < 4.0 * sigma / (n as f64).sqrt() + 1e-300,
            "mean {m}"
        );
        assert!((s - sigma).abs() <= 0.05 * sigma, "std {s} vs {sigma}");
    }
    let (m, s) = stats(&|x| x.mass_factor[2]);
    assert!(
        (m - 1.0).abs() < 0.005 && (s - 0.05).abs() < 0.0025,
        "{m} {s}"
    );
    let (_, s) = stats(&|x| x.com_offset[3][1]);
    assert!((s - 0.003).abs() < 0.00015, "{s}");
    let (m, _) = stats(&|x| x.lag[1]);
    assert!((m - 0.006).abs() < 0.0002, "{m}");
    // The adaptive loop's sensor draws.
    let (_, s) = stats(&|x| x.gyro_bias[2]);
    assert!((s - 0.01).abs() < 0.0005, "{s}");
    let (_, s) = stats(&|x| x.release_error[0]);
    assert!((s - 0.02).abs() < 0.001, "{s}");
    assert!(draws
        .iter()
        .all(|x| x.lag.iter().all(|&t| (0.002..=0.01).contains(&t))));
    // Consecutive runs are not shifted copies of one stream.
    assert_ne!(draws[1].initial_error[0], draws[0].initial_error[1]);
    // The plant device carries the draw's masses and centres of mass.
    let p = draws[5].plant_device(&dev).unwrap();
    for k in 0..4 {
        let (b, nb) = (p.bodies()[k], dev.bodies()[k]);
        assert_eq!(b.mass, nb.mass * draws[5].mass_factor[k]);
        for i in 0..3 {
            assert_eq!(b.com[i], nb.com[i] + draws[5].com_offset[k][i]);
        }
    }
    assert_ne!(p.a(), dev.a());
}

#[test]
fn invalid_devices_are_rejected_and_drawn_again() {
    // With a 60 % mass sigma a body's mass factor is <= 0 about 5 % of the time: the plant
    // device of such a draw is invalid, and the run's stream draws again.
    let d = Dispersions {
        mass_rel: 0.6,
        ..Dispersions::default()
    };
    let dev = Device::paper_laptop();
    let draws: Vec<_> = (0..200).map(|i| draw(&d, &dev, 1, i).unwrap()).collect();
    let rejected: usize = draws.iter().map(|x| x.rejected).sum();
    assert!(rejected > 5, "{rejected}");
    for x in &draws {
        assert!(x.mass_factor.iter().all(|&f| f > 0.0));
        assert!(x.plant_device(&dev).is_ok());
    }
    // Deterministic, rejections included.
    assert_eq!(draws[17], draw(&d, &dev, 1, 17).unwrap());
}

#[test]
fn bad_arguments_are_typed_errors_with_their_numbers() {
    let base = MonteCarlo::new(Device::paper_laptop(), plan().clone(), ControllerKind::Pd);
    let bad = |d: Dispersions| MonteCarlo {
        dispersions: d,
        ..base.clone()
    };
    let cases = [
        (
            bad(Dispersions {
                initial_error: [0.0, -0.1, 0.0, 0.0],
                ..Dispersions::default()
            }),
            "initial_error",
            "-0.1",
        ),
        (
            bad(Dispersions {
                mass_rel: f64::NAN,
                ..Dispersions::default()
            }),
            "mass_rel",
            "NaN",
        ),
        (
            bad(Dispersions {
                lag: (0.02, 0.01),
                ..Dispersions::default()
            }),
            "lag",
            "lo = 0.02 > hi = 0.01",
        ),
        (
            bad(Dispersions {
                sensor_noise: [0.0, 0.0, 0.0, -1.0],
                ..Dispersions::default()
            }),
            "sensor_noise",
            "-1",
        ),
        (
            MonteCarlo {
                tolerance: 0.0,
                ..base.clone()
            },
            "tolerance",
            "got 0",
        ),
    ];
    for (mc, what, number) in cases {
        let e = mc.run(2).unwrap_err();
        assert_eq!(e.condition(), what);
        assert!(e.to_string().contains(number), "{e}");
    }
    let e = base.run(0).unwrap_err();
    assert_eq!(e.condition(), "n");
    let e = MonteCarlo {
        config: ControllerConfig {
            sample_time: -1.0,
            ..ControllerConfig::default()
        },
        ..base.clone()
    }
    .run(1)
    .unwrap_err();
    assert_eq!(e.condition(), "model");
    assert_eq!(
        ControllerKind::parse("replan"),
        Some(ControllerKind::Replan)
    );
    assert_eq!(ControllerKind::parse("lqr"), None);
}

#[test]
fn a_watched_study_counts_its_runs_and_stops_when_cancelled() {
    let mc = study(ControllerKind::Pd);
    let indices: Vec<u64> = (0..8).collect();
    let watch = Watch::default();
    let records = in_pool(2, || mc.run_indices_watched(&indices, &watch)).unwrap();
    assert_eq!(watch.done(), 8);
    assert_eq!(records, mc.run_indices(&indices).unwrap());
    // Cancelled before the first run: none runs, and the call says so.
    let watch = Watch::default();
    watch.cancel();
    let e = in_pool(2, || mc.run_indices_watched(&indices, &watch)).unwrap_err();
    assert!(matches!(e, MonteCarloError::Cancelled { done: 0 }), "{e}");
    assert_eq!(watch.done(), 0);
}

/// An initial-error σ so wide that draws go beyond half a turn (errors no run can start from,
/// whose replay `simulate` refuses) is refused up front, in radians and degrees; π/10 (a
/// draw beyond π is then a 10σ event) is accepted.
#[test]
fn an_initial_error_wider_than_a_tenth_of_a_turn_is_refused() {
    let at = |sigma: f64| Dispersions {
        initial_error: [0.0, sigma, 0.0, 0.0],
        ..Dispersions::default()
    };
    let e = at(1.3).validate().unwrap_err().to_string();
    assert!(
        e.contains("initial_error") && e.contains("74.5 deg") && e.contains("pi/10"),
        "{e}"
    );
    assert!(at(MAX_INITIAL_ERROR_SIGMA).validate().is_ok());
    assert!(at(MAX_INITIAL_ERROR_SIGMA * 1.01).validate().is_err());
}
