//! The adaptive closed loop against a plant the model does not know: identification of K,
//! lag compensation, the verified-or-keep rule and a Monte Carlo smoke test.

mod common;

use flatfall::adaptive::{simulate_adaptive, AdaptiveConfig};
use flatfall::montecarlo::{landing_error, ControllerKind, Dispersions, MonteCarlo, RunRecord};
use flatfall::planner::Plan;
use flatfall::plant::{Actuator, Plant, PlantState};
use flatfall::replan::simulate_replanning;
use flatfall::sensors::SensorModel;
use flatfall::{Body, ControllerConfig, Device, Shape};

/// The paper laptop with its lid 8 % heavier and its base's centre of mass 2 mm off.
fn heavier_lid() -> Device {
    let b = *Device::paper_laptop().bodies();
    let lid = Body {
        mass: b[3].mass * 1.08,
        ..b[3]
    };
    let base = Body {
        com: [b[0].com[0] + 0.002, b[0].com[1] - 0.002, b[0].com[2]],
        ..b[0]
    };
    assert!(matches!(lid.shape, Shape::Cylinder { .. }));
    Device::new(base, b[1], b[2], lid).unwrap()
}

fn max_abs_deg(e: &[f64; 4]) -> f64 {
    e.iter().fold(0.0f64, |m, x| m.max(x.abs())).to_degrees()
}

#[test]
fn adaptive_lands_a_device_the_model_gets_wrong() {
    let (dev, plan) = common::paper_plan();
    let truth = heavier_lid();
    let lags = [2e-3, 3e-3, 4e-3];
    let actuators = lags.map(|tau| Actuator {
        time_constant: tau,
        limit: None,
    });
    let plant = Plant::with_actuators(truth, actuators).unwrap();
    let start = plan.maneuver.start + nalgebra::Vector4::new(0.01, -0.01, 0.01, 0.005);
    let initial = PlantState::at_rest(start);
    let sensors = SensorModel {
        gyro_noise: 3e-3,
        gyro_bias: [1e-3, -2e-3, 1e-3],
        speed_resolution: 0.1,
        ..SensorModel::default()
    };
    let run = simulate_adaptive(
        &dev,
        &plan,
        &plant,
        initial,
        ControllerConfig::default(),
        &AdaptiveConfig::default(),
        &sensors,
        1,
        1,
    )
    .unwrap();
    assert!(run.simulation.stopped.is_none());
    let last = nalgebra::Vector4::from(*run.simulation.record.posture.last().unwrap());
    let adaptive = max_abs_deg(&landing_error(&last, &plan.maneuver.end));
    assert!(adaptive < 0.5, "adaptive landed {adaptive}° off");
    // The identification found the plant's K (to well within the nominal's 8 % error) and
    // the lags.
    let k_nominal = dev.kinematics_matrix();
    let k_true = truth.kinematics_matrix();
    let nominal_error = (k_nominal - k_true).norm() / k_true.norm();
    assert!(
        run.k_error < 0.1 * nominal_error,
        "K error {} vs the nominal's {nominal_error}",
        run.k_error
    );
    assert!(
        run.trusted_at.is_some_and(|t| t < 0.5 * plan.duration()),
        "{:?}",
        run.trusted_at
    );
    for (est, tau) in run.time_constants.iter().zip(lags) {
        assert!((est / tau - 1.0).abs() < 0.05, "{est} vs {tau}");
    }
    assert!((run.identified.bias - nalgebra::Vector3::new(1e-3, -2e-3, 1e-3)).amax() < 3e-4);

    // Replanning with the nominal model on the same plant lands far worse.
    let nominal = simulate_replanning(
        &dev,
        &plan,
        &plant,
        initial,
        ControllerConfig {
            hinge_feedforward: true,
            ..ControllerConfig::default()
        },
        &flatfall::replan::ReplanConfig::default(),
        1,
        None,
    )
    .unwrap();
    let last = nalgebra::Vector4::from(*nominal.simulation.record.posture.last().unwrap());
    let replan = max_abs_deg(&landing_error(&last, &plan.maneuver.end));
    assert!(
        replan > 5.0 * adaptive,
        "replan {replan}° vs adaptive {adaptive}°"
    );
}

/// A replan that needs more than `max_growth` times the speeds the current plan still needs
/// is not flown: with a growth bound below 1 every replan of a perturbed start is refused,
/// and the loop flies the first plan to the end.
#[test]
fn a_worse_replan_keeps_the_current_plan() {
    let (dev, plan) = common::paper_plan();
    let plant = Plant::new(dev);
    let initial =
        PlantState::at_rest(plan.maneuver.start + nalgebra::Vector4::new(0.02, 0.0, 0.0, 0.0));
    let strict = AdaptiveConfig {
        max_growth: 0.2,
        ..AdaptiveConfig::default()
    };
    let run = simulate_adaptive(
        &dev,
        &plan,
        &plant,
        initial,
        ControllerConfig::default(),
        &strict,
        &SensorModel::default(),
        1,
        1,
    )
    .unwrap();
    assert!(run.replans.times.is_empty(), "{:?}", run.replans.times);
    assert!(
        run.replans.rejected.len() >= 20,
        "{}",
        run.replans.rejected.len()
    );
    assert!(run.replans.rejected[0].1.contains("rad/s"));
    // The default bound flies them and lands.
    let run = simulate_adaptive(
        &dev,
        &plan,
        &plant,
        initial,
        ControllerConfig::default(),
        &AdaptiveConfig::default(),
        &SensorModel::default(),
        1,
        1,
    )
    .unwrap();
    assert!(run.replans.times.len() >= 20);
    let last = nalgebra::Vector4::from(*run.simulation.record.posture.last().unwrap());
    let error = max_abs_deg(&landing_error(&last, &plan.maneuver.end));
    assert!(
        error < 0.05,
        "{error}° {:?}",
        landing_error(&last, &plan.maneuver.end)
    );
}

/// A phone (170 g, 150 × 70 × 8 mm) with a heavy flip cover (120 g plate) released from
/// rest at (−15, 20, 10, 60)° to land at (0, 5, 5, 88)° after 0.8 m: its plan opens the
/// cover to within 0.1° of its 90° stop on the way. Replans used to be kept 0.5° inside the
/// range there (the margin of `ReplanConfig::theta3_margin`), which needed 3.3 times the
/// plan's rotor 1 speed; every one was refused as a blow-up, and from a 1° error on θ ψ
/// landed 5.7° off with a perfect model. A side is now never tighter than the θ3 the current
/// plan still reaches.
#[test]
fn replans_may_reach_the_lid_angle_the_plan_reaches() {
    use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
    let (m, a, b, c) = (0.12, 0.15, 0.07, 0.004);
    let (ixx, iyy, izz) = (
        m * (b * b + c * c) / 12.0,
        m * (a * a + c * c) / 12.0,
        m * (a * a + b * b) / 12.0,
    );
    let side = 0.5 * (ixx + izz);
    let cover = Body {
        mass: m,
        shape: Shape::Inertia {
            tensor: [[side, 0.0, 0.0], [0.0, iyy, 0.0], [0.0, 0.0, side]],
        },
        com: [0.075, 0.0, 0.006],
    };
    let dev = Device::new(
        Body::cuboid(0.17, [0.15, 0.07, 0.008], [0.075, 0.0, 0.0]),
        Body::cylinder(0.015, 0.05, 0.003, [0.08, 0.02, 0.0]),
        Body::cylinder(0.012, 0.004, 0.015, [0.10, -0.015, 0.0]),
        cover,
    )
    .unwrap();
    let rad = |v: [f64; 4]| nalgebra::Vector4::from(v.map(f64::to_radians));
    let maneuver = Maneuver::from_rest(
        Maneuver::duration_for_drop(0.8),
        rad([-15.0, 20.0, 10.0, 60.0]),
        rad([0.0, 5.0, 5.0, 88.0]),
    );
    let plan = planner::plan(&dev, &maneuver, &Limits::default(), &PlanOptions::default()).unwrap();
    let (lo, hi) = plan.limits.theta3;
    let reached = plan.report.theta3_range.1;
    let margin = AdaptiveConfig::default().replan.theta3_margin;
    assert!(
        reached > hi - 0.5 * margin && reached <= hi,
        "θ3 reaches {}° of {}..{}°",
        reached.to_degrees(),
        lo.to_degrees(),
        hi.to_degrees()
    );
    let initial = PlantState::at_rest(plan.maneuver.start + rad([0.0, 1.0, 0.0, 0.0]));
    let run = simulate_adaptive(
        &dev,
        &plan,
        &Plant::new(dev),
        initial,
        ControllerConfig::default(),
        &AdaptiveConfig::default(),
        &SensorModel::default(),
        1,
        1,
    )
    .unwrap();
    assert!(
        run.replans.rejected.is_empty(),
        "{:?}",
        &run.replans.rejected[..run.replans.rejected.len().min(2)]
    );
    assert!(run.replans.times.len() >= 10, "{:?}", run.replans.times);
    let last = nalgebra::Vector4::from(*run.simulation.record.posture.last().unwrap());
    let error = landing_error(&last, &plan.maneuver.end);
    assert!(
        max_abs_deg(&error) < 0.05,
        "{:?}°",
        error.map(f64::to_degrees)
    );
    let highest = run
        .simulation
        .record
        .posture
        .iter()
        .fold(f64::NEG_INFINITY, |m, p| m.max(p[3]));
    assert!(
        highest <= hi + 1e-3_f64.to_radians(),
        "{}°",
        highest.to_degrees()
    );
}

/// 60 runs of the realistic preset on the reversed Table I: the adaptive loop lands nearly
/// all (at 1000 runs it landed every one, README), replanning with the nominal model few.
#[test]
fn monte_carlo_smoke_realistic() {
    let (dev, plan) = common::paper_plan();
    let study = |kind| {
        let mut mc = MonteCarlo::new(dev, plan.clone(), kind);
        mc.dispersions = Dispersions::preset("realistic").unwrap();
        mc.seed = 2026;
        mc.run(60).unwrap().aggregate
    };
    let adaptive = study(ControllerKind::Adaptive);
    assert!(adaptive.success_rate >= 0.95, "{adaptive:?}");
    let replan = study(ControllerKind::Replan);
    assert!(replan.success_rate <= 0.5, "{replan:?}");
}

/// The paper laptop with rotors sized for the paper's 60 rad/s (radii 50.7 mm and 83.1 mm,
/// `scenarios/sized_rotors.toml`), on Table I reversed under those limits: its plan needs
/// 2.2 rad/s of the hinge, whose limit is 60 rad/s. Run 50 of the realistic preset at seed 11
/// replanned 50 ms before landing into a loop that used the hinge's whole 60 rad/s, which its
/// 2.4 ms servo lag could not follow (θ3 to −0.37°, landing 0.46° off). The growth test bounds
/// a replan by the plans' own speeds, not by the motors' limits: the run lands, the hinge
/// within 1.5 times the plan's peak.
#[test]
fn a_replan_within_the_motors_limits_but_far_beyond_the_plans_speeds_is_not_flown() {
    use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
    let b = *Device::paper_laptop().bodies();
    let radius = |body: Body, r: f64| match body.shape {
        Shape::Cylinder { length, .. } => Body {
            shape: Shape::Cylinder { length, radius: r },
            ..body
        },
        _ => unreachable!("the paper laptop's rotors are cylinders"),
    };
    let dev = Device::new(b[0], radius(b[1], 0.0507), radius(b[2], 0.0831), b[3]).unwrap();
    let limits = Limits {
        speed: [Some(60.0); 3],
        ..Limits::default()
    };
    let plan = planner::plan(
        &dev,
        &Maneuver::paper_reversed(),
        &limits,
        &PlanOptions::default(),
    )
    .unwrap();
    let hinge_peak = plan.report.peak_speeds[2];
    assert!(hinge_peak < 3.0, "{hinge_peak}");
    let run = realistic_run(dev, plan, 11, 50);
    assert!(run.success, "{run:?}");
    assert!(
        run.peak_speeds[2] <= 1.5 * hinge_peak,
        "{:?}",
        run.peak_speeds
    );
    assert!(max_abs_deg(&run.final_error) < 0.1, "{:?}", run.final_error);
}

/// Run `index` of the realistic preset at `seed`, with the adaptive loop.
fn realistic_run(dev: Device, plan: Plan, seed: u64, index: u64) -> RunRecord {
    let mut mc = MonteCarlo::new(dev, plan, ControllerKind::Adaptive);
    mc.dispersions = Dispersions::preset("realistic").unwrap();
    mc.seed = seed;
    mc.run_one(index).unwrap()
}

/// The paper laptop's bodies (a box and three cylinders of its sizes, rotor 1 of radius
/// `rotor1_radius` in m) with these masses (kg) and centres of mass (m), as the stress sweep
/// moves them.
fn moved_laptop(mass: [f64; 4], com: [[f64; 3]; 4], rotor1_radius: f64) -> Device {
    Device::new(
        Body::cuboid(mass[0], [0.32, 0.22, 0.012], com[0]),
        Body::cylinder(mass[1], 0.12, rotor1_radius, com[1]),
        Body::cylinder(mass[2], 0.012, 0.06, com[2]),
        Body::cylinder(mass[3], 0.22, 0.006, com[3]),
    )
    .unwrap()
}

/// The plan on `dev` of a drop from rest over `duration` (s) between the postures `start`
/// and `end` (rad) under `limits`.
fn plan_from_rest(
    dev: &Device,
    duration: f64,
    start: [f64; 4],
    end: [f64; 4],
    limits: &flatfall::planner::Limits,
) -> Plan {
    use flatfall::planner::{self, Maneuver, PlanOptions};
    let m = Maneuver::from_rest(duration, start.into(), end.into());
    planner::plan(dev, &m, limits, &PlanOptions::default()).unwrap()
}

/// [`moved_laptop`] with the paper's rotor 1 and its [`plan_from_rest`] under the default
/// limits.
fn moved_laptop_plan(
    mass: [f64; 4],
    com: [[f64; 3]; 4],
    duration: f64,
    start: [f64; 4],
    end: [f64; 4],
) -> (Device, Plan) {
    let dev = moved_laptop(mass, com, 0.006);
    let plan = plan_from_rest(&dev, duration, start, end, &Default::default());
    (dev, plan)
}

/// Rotors limited to 3000 rad/s, the hinge to 60 rad/s.
fn motor_limits() -> flatfall::planner::Limits {
    flatfall::planner::Limits {
        speed: [Some(3000.0), Some(3000.0), Some(60.0)],
        ..Default::default()
    }
}

/// A moved layout released from rest whose plan swings the lid from 20° to within 0.07° of
/// its 90° stop at 22 rad/s in 70 ms (the planner's back-off): run 11 of the realistic preset
/// at seed 1 releases θ3 0.5° off, and the offset, decaying over 50 ms, carried the lid
/// 0.18° past the stop. The stop guard takes the offset up before the plan's closest
/// approach: θ3 stays within its range, and the landing stays within 0.1°.
#[test]
fn the_hinge_stop_guard_keeps_the_lid_off_its_stop() {
    let (dev, plan) = moved_laptop_plan(
        [
            0.9598241059335335,
            0.22864360639959222,
            0.08140736371621253,
            0.37315045264023317,
        ],
        [
            [0.13484650735590825, 0.007448186302317051, 0.0],
            [0.19472409212595448, 0.0, -0.0030945747193180362],
            [0.005318785623726147, 0.0, 0.0],
            [0.0, -0.05101438827856937, 0.0],
        ],
        0.8921697000014253,
        [
            -0.5930254774246876,
            -0.16684451825749472,
            -0.02365218303998774,
            0.3501052983778206,
        ],
        [
            0.02773675630069624,
            0.022454919849529964,
            0.005043260430567852,
            0.6668831167266299,
        ],
    );
    let top = plan.report.theta3_range.1;
    assert!(
        top > 89.9f64.to_radians() && top < 90f64.to_radians(),
        "{}",
        top.to_degrees()
    );
    let run = realistic_run(dev, plan, 1, 11);
    assert!(
        run.theta3_within,
        "{:?}",
        run.theta3_range.map(f64::to_degrees)
    );
    assert!(
        run.success && max_abs_deg(&run.final_error) < 0.1,
        "{run:?}"
    );
}

/// A moved layout released from rest whose replans, from a release 1° off, need 1.7–2.7
/// times the speed its plan gives rotor 1: with the growth bound of the end game at release
/// too, every one was rejected, the first plan was flown to the end and ψ landed 3.7° off
/// (run 70 of the realistic preset at seed 6). The bound is relaxed early in the fall
/// (2 T_left / t_f), so the replans fly and the run lands.
#[test]
fn a_replan_early_in_the_fall_may_need_more_than_the_end_game_allows() {
    let (dev, plan) = moved_laptop_plan(
        [
            0.673711879951236,
            0.1847524892575093,
            0.10602035959250145,
            0.31948190310633195,
        ],
        [
            [0.15738477929446285, 2.3184977503264842e-5, 0.0],
            [0.18203301708304628, 0.0, -0.0008885947797937698],
            [-0.0035073031522659358, 0.0, 0.0],
            [0.0, -0.041762735990892086, 0.0],
        ],
        0.8138208109519537,
        [
            -0.3051413638322657,
            -0.11549519021351014,
            0.4012736570775501,
            0.9036390254635378,
        ],
        [
            -0.012383305213917633,
            -0.019796159552309775,
            -0.030767363501496416,
            0.22186246677400367,
        ],
    );
    let run = realistic_run(dev, plan, 6, 70);
    assert!(run.replans >= 10, "{run:?}");
    assert!(
        run.success && max_abs_deg(&run.final_error) < 0.2,
        "{run:?}"
    );
}

/// A moved layout with a 2x rotor 1, released from rest, whose plan turns ψ by 325° with
/// rotor 1 at up to 2631 rad/s of its 3000 rad/s limit. In run 28 of the realistic preset at
/// seed 1, rotor 1's 3 ms lag leaves ψ behind, and the replans that take it up need 2 % more
/// than the limit: all were refused, and ψ landed 40° off. In run 41 the plant is lighter
/// than the model, rotor 1 runs past the limit, and every replan was refused at its start
/// (157° off). Replans get `ReplanConfig::speed_headroom` (10 %) over the plan's limits.
#[test]
fn a_replan_may_use_more_than_a_plan_near_its_speed_limit() {
    let dev = moved_laptop(
        [
            0.7134708994309733,
            0.24938315648499426,
            0.10107132792322882,
            0.2530730809661181,
        ],
        [
            [0.15546992171829696, -0.0008196084166179028, 0.0],
            [0.13272902994297464, 0.0, -0.0013770570483680766],
            [-0.0074271432659332864, 0.0, 0.0],
            [0.0, -0.062229136647672524, 0.0],
        ],
        0.011223984721743794,
    );
    let plan = plan_from_rest(
        &dev,
        0.785922101429588,
        [
            -0.5895614541243944,
            0.2816946241564674,
            0.05540263042372442,
            0.8865687722914855,
        ],
        [
            0.01874731045935633,
            -0.045583195484413454,
            -0.049454821319237154,
            0.17051717972405922,
        ],
        &motor_limits(),
    );
    let peak = plan.report.peak_speeds[0];
    assert!(peak > 2500.0 && peak <= 3000.0, "{peak}");
    for index in [28, 41] {
        let run = realistic_run(dev, plan.clone(), 1, index);
        assert!(
            run.success && max_abs_deg(&run.final_error) < 0.2,
            "run {index}: {run:?}"
        );
    }
}

/// A moved layout with a 2.4x rotor 1, released from rest, whose plan turns ψ by 7° with
/// rotor 1 at 50 rad/s of its 3000 rad/s limit. Run 21 of the realistic preset at seed 4
/// releases ψ 1.5° off; the replans that take it up need 560–620 rad/s, more than the
/// growth bound (3x at release) allows, so all were rejected and ψ landed 10.8° off.
/// Before mid-fall a replan may use a share of the speed limit (all of it at release).
#[test]
fn an_early_replan_may_use_the_limit_a_slow_plan_leaves() {
    let dev = moved_laptop(
        [
            0.800438649655895,
            0.17501971579485529,
            0.08548177912598764,
            0.29464392407741097,
        ],
        [
            [0.1867169460916442, 0.005624455843799168, 0.0],
            [0.18362088773636318, 0.0, -0.000794178759020223],
            [0.011680737210673694, 0.0, 0.0],
            [0.0, -0.052743118424037144, 0.0],
        ],
        0.014118385636789178,
    );
    let plan = plan_from_rest(
        &dev,
        0.8830448256626504,
        [
            0.12644387854333208,
            -0.03087724028335613,
            0.06158476149427246,
            0.9842984934366421,
        ],
        [
            0.006539961163709754,
            -0.0508687134228405,
            -0.03090181837179104,
            0.1464773444453193,
        ],
        &motor_limits(),
    );
    let peak = plan.report.peak_speeds[0];
    assert!(peak < 100.0, "{peak}");
    let run = realistic_run(dev, plan, 4, 21);
    assert!(
        run.success && max_abs_deg(&run.final_error) < 0.2,
        "{run:?}"
    );
}
