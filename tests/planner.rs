//! Planner: pre-check, both families, constraint verification, time scaling, speed limits,
//! a sweep of random feasible maneuvers, and the geometric bound on the turn (psi_reach).

use flatfall::planner::{
    self, Attempt, Condition, End, Limits, Maneuver, Objective, Plan, PlanError, PlanOptions,
    PlanStatus, PlannerSettings, Refusal, Regularity, Violated,
};
use flatfall::{Body, Device, Family};
use nalgebra::{Vector2, Vector3, Vector4};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// Integrate the plan's rotor speeds through eq. (6) with RK4 (independent of the planner's
/// quadrature) and return the final posture.
fn integrate_rotor_speeds(dev: &Device, plan: &Plan, steps: usize) -> Vector4<f64> {
    let t_f = plan.duration();
    let h = t_f / steps as f64;
    let speeds = |t: f64| plan.eval(t).unwrap().rotor_speeds;
    let rhs = |q: &Vector4<f64>, w: &Vector3<f64>| dev.posture_rates(q[1], q[2], w).unwrap();
    let mut q = plan.maneuver.start;
    for k in 0..steps {
        let t = k as f64 * h;
        let (w0, wm, w1) = (speeds(t), speeds(t + h / 2.0), speeds(t + h));
        let k1 = rhs(&q, &w0);
        let k2 = rhs(&(q + k1 * (h / 2.0)), &wm);
        let k3 = rhs(&(q + k2 * (h / 2.0)), &wm);
        let k4 = rhs(&(q + k3 * h), &w1);
        q += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    q
}

fn assert_verified(dev: &Device, plan: &Plan) {
    let m = &plan.maneuver;
    let (lo, hi) = plan.limits.theta3;
    for k in 0..=2000 {
        let p = plan.eval(plan.duration() * k as f64 / 2000.0).unwrap();
        assert!(
            p.posture[3] >= lo && p.posture[3] <= hi,
            "theta3 {} at k {k}",
            p.posture[3]
        );
        for i in 0..3 {
            if let Some(l) = plan.limits.speed[i] {
                assert!(
                    p.rotor_speeds[i].abs() <= l,
                    "speed {i} = {} > {l}",
                    p.rotor_speeds[i]
                );
            }
        }
    }
    let q = integrate_rotor_speeds(dev, plan, 4000);
    let mut diff = q - m.end;
    diff[0] -= (diff[0] / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    let err = diff.abs().max().to_degrees();
    assert!(
        err < 0.01,
        "integrated final posture misses by {err} deg: {q} vs {}",
        m.end
    );
}

/// The paper's PD refuses a d_sign plan as `Refusal::Lambda3` with the plan's own smallest
/// |ḟ13|; the error, for its message.
fn refused_for_the_pd(p: &Plan) -> PlanError {
    let e = p.check_flat_pd().unwrap_err();
    assert!(
        matches!(
            &e,
            PlanError::Infeasible(r) if matches!(
                r.as_ref(),
                Refusal::Lambda3 { min_abs_f13_dot, .. } if *min_abs_f13_dot == p.report.min_abs_f13_dot
            )
        ),
        "{e:?}"
    );
    e
}

#[test]
fn table_one_as_printed_breaks_only_the_flat_inverse() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_as_printed();
    // Asked to keep the flat inverse regular (for the paper's PD), it is refused at once.
    let flat = PlanOptions {
        regularity: Regularity::FlatInverse,
        ..PlanOptions::default()
    };
    let err = planner::plan(&dev, &m, &Limits::default(), &flat).unwrap_err();
    // The refusal as data: the ends whose f13_dot has the wrong sign for the change of f13.
    match &err {
        PlanError::Infeasible(r) => match r.as_ref() {
            Refusal::SignCondition {
                f13_dot,
                f13,
                wrong,
                ..
            } => {
                let change = f13.1 - f13.0;
                assert!(!wrong.is_empty());
                for end in wrong {
                    let fd = if *end == End::Start {
                        f13_dot.0
                    } else {
                        f13_dot.1
                    };
                    assert!(fd * change <= 0.0, "{r:?}");
                }
                assert_eq!(r.condition(), Condition::SignCondition);
            }
            other => panic!("expected the sign condition, got {other:?}"),
        },
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(err.condition(), "sign_condition");
    let msg = err.to_string();
    assert!(
        msg.contains("f13_dot") && msg.contains("Fix: rates"),
        "{msg}"
    );
    assert!(msg.contains("e-"), "message carries the numbers: {msg}");
    println!("{msg}");
    // By default the plan keeps D of one sign only: it exists, lands, and the paper's PD is
    // refused on it where it would divide by lambda3.
    let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
    assert_eq!(p.report.regularity, Regularity::DSign);
    assert_verified(&dev, &p);
    let e = refused_for_the_pd(&p);
    assert!(e.to_string().contains("controller='replan'"), "{e}");
}

#[test]
fn precheck_names_each_condition() {
    let dev = Device::paper_laptop();
    let lim = Limits::default();
    let base = Maneuver::paper_reversed();
    let cond = |m: Maneuver, l: Limits| {
        planner::check(&dev, &m, &l)
            .unwrap_err()
            .condition()
            .to_string()
    };
    assert_eq!(
        cond(
            Maneuver {
                duration: 0.0,
                ..base
            },
            lim
        ),
        "duration"
    );
    assert_eq!(
        cond(
            Maneuver {
                duration: f64::NAN,
                ..base
            },
            lim
        ),
        "duration"
    );
    let mut m = base;
    m.start[3] = deg(-3.0);
    assert_eq!(cond(m, lim), "theta3_range");
    let mut m = base;
    m.start[1] = deg(89.0);
    assert_eq!(cond(m, lim), "euler");
    let a = dev.an();
    let mut m = base;
    m.end[2] = (a[0] / a[1]).atan();
    assert_eq!(cond(m, lim), "input_transform");
    let mut m = base;
    m.end[2] = deg(-30.0);
    assert_eq!(cond(m, lim), "input_transform");
    let mut m = base;
    m.start_rates = Vector3::zeros();
    let flat = planner::check_with(&dev, &m, &lim, Regularity::FlatInverse, Family::Angles);
    assert_eq!(flat.unwrap_err().condition(), "flat_map");
    assert_eq!(
        planner::check(&dev, &m, &lim).unwrap().regularity,
        Regularity::DSign
    );
    // The flat-output family divides by f13_dot: no rest end, and no d_sign.
    let family = planner::check_with(&dev, &m, &lim, Regularity::Auto, Family::FlatOutputs);
    assert_eq!(family.unwrap_err().condition(), "flat_map");
    let family = planner::check_with(&dev, &base, &lim, Regularity::DSign, Family::FlatOutputs);
    assert_eq!(family.unwrap_err().condition(), "regularity");
    assert_eq!(
        cond(
            base,
            Limits {
                theta3: (1.0, 0.5),
                ..lim
            }
        ),
        "limits"
    );
    assert_eq!(cond(base, lim.with_rotor_speed(-1.0)), "limits");
    let pre = planner::check(&dev, &base, &lim).unwrap();
    assert!(pre.f13_dot.0 * pre.f13_change > 0.0 && pre.f13_dot.1 * pre.f13_change > 0.0);
}

#[test]
fn reversed_table_one_plans_and_lands() {
    let (dev, _, _, p) = table_one();
    println!("{:#?}", p.report);
    assert!(
        p.report.end_error.iter().all(|e| e.abs() < 1e-8),
        "{:?}",
        p.report.end_error
    );
    assert!(p.report.margin_theta3.0 >= 0.0 && p.report.margin_theta3.1 >= 0.0);
    assert!(p.report.margin_flat >= 0.0);
    assert_verified(&dev, &p);
    // Flat outputs of the plan agree with the forward map of its own state.
    let pt = p.eval(0.4).unwrap();
    let jet = dev.to_flat(&pt.posture, &pt.rates, &pt.accels).unwrap();
    assert!((jet.y - pt.flat.y).abs().max() < 1e-12);
}

/// The smallest margin the limits accept still plans the reversed Table I, keeps ḟ13 of one
/// sign on the dense grid and lands; a margin of 0 (once accepted, and then the ḟ13 rows had
/// no scale and the planner stopped with a trust region collapsed) is refused up front.
#[test]
fn the_smallest_flat_margin_plans_and_zero_is_refused() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let opts = PlanOptions::default();
    let smallest = Limits {
        flat_margin: planner::FLAT_MARGIN_MIN,
        ..Limits::default()
    };
    let p = planner::plan(&dev, &m, &smallest, &opts).expect("the smallest margin plans");
    assert!(p.report.margin_flat >= 0.0 && p.report.min_abs_f13_dot > 0.0);
    assert_verified(&dev, &p);
    let zero = Limits {
        flat_margin: 0.0,
        ..Limits::default()
    };
    match planner::plan(&dev, &m, &zero, &opts) {
        Err(PlanError::InvalidInput {
            what: "limits",
            message,
        }) => {
            assert!(message.contains("0 allows the singular set"), "{message}")
        }
        other => panic!("expected the limits to be refused, got {other:?}"),
    }
}

/// Every degree of p_k2 the options accept builds its basis in both families (degree 10
/// once overran the θ3 channel's coefficient store and panicked), and the angles family
/// plans the reversed Table I at the highest degree too.
#[test]
fn every_accepted_degree_builds_in_both_families() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    for family in [Family::Angles, Family::FlatOutputs] {
        for degree in planner::DEGREE_RANGE {
            let opts = PlanOptions {
                family,
                degree,
                max_iterations: 2,
                retry_degree: false,
                ..PlanOptions::default()
            };
            match planner::plan(&dev, &m, &Limits::default(), &opts) {
                Ok(p) => assert_eq!(p.options.degree, degree),
                Err(e) => assert!(
                    matches!(e, PlanError::NotConverged { .. }),
                    "{family:?} degree {degree}: {e:?}"
                ),
            }
        }
    }
    let opts = PlanOptions {
        degree: *planner::DEGREE_RANGE.end(),
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).expect("degree 10 plans");
    assert_verified(&dev, &p);
}

#[test]
fn flat_output_family_is_measured_honestly() {
    // The paper's family: either a verified plan or a typed error, never a violating plan.
    let dev = Device::paper_laptop();
    let opts = PlanOptions {
        family: Family::FlatOutputs,
        ..PlanOptions::default()
    };
    match planner::plan(&dev, &Maneuver::paper_reversed(), &Limits::default(), &opts) {
        Ok(p) => {
            println!("flat-output family solved: {:?}", p.report);
            assert_verified(&dev, &p);
        }
        Err(e) => {
            println!("flat-output family failed: {e}");
            assert!(matches!(e, PlanError::NotConverged { .. }), "{e:?}");
        }
    }
}

#[test]
fn time_scaling_divides_speeds_exactly() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let opts = PlanOptions::default();
    let a = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    let b = planner::plan(&dev, &m.time_scaled(1.6), &Limits::default(), &opts).unwrap();
    for i in 0..3 {
        let ratio = a.report.peak_speeds[i] / b.report.peak_speeds[i];
        assert!((ratio - 2.0).abs() < 1e-3, "actuator {i}: ratio {ratio}");
    }
    let pa = a.eval(0.3).unwrap();
    let pb = b.eval(0.6).unwrap();
    assert!((pa.posture - pb.posture).abs().max() < 1e-5);
}

/// The plan at a speed refusal's shortest fall, verified independently.
fn plan_at_shortest_fall(
    dev: &Device,
    m: &Maneuver,
    lim: &Limits,
    r: &planner::SpeedLimitReport,
) -> Plan {
    let at = planner::plan(
        dev,
        &m.with_duration(r.min_duration),
        lim,
        &PlanOptions::default(),
    )
    .unwrap();
    assert_verified(dev, &at);
    at
}

#[test]
fn sixty_rad_per_second_is_reported_with_min_peak_and_duration() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let lim = Limits::default().with_rotor_speed(60.0);
    let err = planner::plan(&dev, &m, &lim, &PlanOptions::default()).unwrap_err();
    let PlanError::SpeedLimit(r) = &err else {
        panic!("{err:?}")
    };
    println!("{err}");
    assert!(r.min_peak_ratio > 1.0);
    assert!(r.min_duration > m.duration);
    // The minimum duration is confirmed: a plan there meets 60 rad/s.
    let at = plan_at_shortest_fall(&dev, &m, &lim, r);
    assert!(at.report.peak_speeds[0] <= 60.0 && at.report.peak_speeds[1] <= 60.0);
    // The time-scaled figure is the exact law T·ratio.
    assert!((r.min_duration_scaled - m.duration * r.min_peak_ratio).abs() < 1e-12);
}

/// The analysis does not depend on the caller's objective: with the peak objective it once
/// ran its warm-start plan as a peak plan over no actuator, failed, and the 60 rad/s plan
/// came back as a convergence error about psi instead of the speed-limit report.
#[test]
fn a_speed_limit_is_reported_the_same_under_the_peak_objective() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let lim = Limits::default().with_rotor_speed(60.0);
    let energy = planner::speed_limit_analysis(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    let peak_opts = PlanOptions {
        objective: Objective::Peak,
        ..PlanOptions::default()
    };
    let peak = planner::speed_limit_analysis(&dev, &m, &lim, &peak_opts).unwrap();
    assert!(
        (peak.min_peak_ratio / energy.min_peak_ratio - 1.0).abs() < 1e-3,
        "{} vs {}",
        peak.min_peak_ratio,
        energy.min_peak_ratio
    );
    assert!((peak.min_duration / energy.min_duration - 1.0).abs() < 1e-3);
    match planner::plan(&dev, &m, &lim, &peak_opts) {
        Err(PlanError::SpeedLimit(r)) => assert!(r.min_peak_ratio > 60.0),
        other => panic!("expected the speed-limit report, got {other:?}"),
    }
}

/// In the paper's flat-output family the reversed Table I does not converge under 60 rad/s;
/// the speed analysis then refuses it with its figures. Its one-actuator figure for rotor 2
/// does not converge there: that figure is left out (it once failed the whole analysis, and
/// the plan's error said only that whether the limits can be met is not known).
#[test]
fn a_speed_analysis_goes_on_without_a_figure_whose_run_stops() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let lim = Limits::default().with_rotor_speed(60.0);
    let opts = PlanOptions {
        family: Family::FlatOutputs,
        ..PlanOptions::default()
    };
    match planner::plan(&dev, &m, &lim, &opts) {
        Err(PlanError::SpeedLimit(r)) => {
            assert!(r.min_peak_ratio > 1.0 && r.confirmed, "{r:?}");
            assert!(r.min_peak_each[0].is_some(), "{r:?}");
            assert!(
                r.min_duration > m.duration * r.min_peak_ratio * 0.9,
                "{r:?}"
            );
        }
        other => panic!("expected the speed-limit refusal, got {other:?}"),
    }
}

/// The minimum duration is one the planner can plan at under its own back-off from the
/// limits: for a hinge limit the plan at the exact figure once failed (trust region
/// collapsed), its samples on the peak held 0.1 % below the limit.
#[test]
fn min_duration_plans_under_a_hinge_limit() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let lim = Limits {
        speed: [None, None, Some(0.01)],
        ..Limits::default()
    };
    let r = planner::min_duration(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    assert!(r.analysis.min_peak_ratio > 1.0 && r.analysis.min_duration > m.duration);
    assert!(
        r.plan.report.peak_speeds[2] <= 0.01,
        "{:?}",
        r.plan.report.peak_speeds
    );
    assert_verified(&dev, &r.plan);
}

/// A phone with a flip cover dropped from rest under a hinge limit far below what its energy
/// plan asks: the min-max SCP from the energy plan stopped at 79× the limit, while the path of
/// the shortest fall, flown in the maneuver's own fall, peaks at 1.7× (rest to rest, a path
/// flown k times faster is k times faster everywhere). The report's smallest peak, its figure
/// per actuator and its shortest fall now agree with that scaling.
#[test]
fn a_refused_drop_from_rest_reports_a_peak_its_shortest_fall_agrees_with() {
    let dev = Device::new(
        Body::cuboid(0.16, [0.15, 0.075, 0.008], [0.075, 0.0, 0.0]),
        Body::cylinder(0.03, 0.06, 0.005, [0.09, 0.01, 0.0]),
        Body::cylinder(0.02, 0.004, 0.02, [0.03, 0.0, 0.0]),
        Body::cylinder(0.04, 0.075, 0.004, [0.0, -0.01, 0.0]),
    )
    .unwrap();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(1.5),
        Vector4::new(deg(25.0), deg(-20.0), deg(15.0), deg(30.0)),
        Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
    );
    let lim = Limits {
        speed: [None, None, Some(0.3)],
        ..Limits::default()
    };
    let Err(PlanError::SpeedLimit(r)) = planner::plan(&dev, &m, &lim, &PlanOptions::default())
    else {
        panic!("a hinge limit of 0.3 rad/s is refused");
    };
    assert!(r.planned, "{r}");
    // The shortest fall is the min-max figure lengthened by the back-off (and by 5 % steps
    // where `plan` needed them): from above by that, never below.
    let scaled = r.min_peak_ratio * m.duration;
    assert!(
        scaled <= r.min_duration && r.min_duration <= 1.01 * scaled,
        "ratio {} x {} s = {scaled} s against the shortest fall {} s",
        r.min_peak_ratio,
        m.duration,
        r.min_duration
    );
    assert!((r.min_peak_speeds[2] / 0.3 - r.min_peak_ratio).abs() < 1e-12);
    let alone = r.min_peak_each[2].unwrap();
    assert!(alone <= 1.001 * r.min_peak_speeds[2], "{r}");
    let at = plan_at_shortest_fall(&dev, &m, &lim, &r);
    assert!(at.report.peak_speeds[2] <= 0.3);
    // A limit of 1e-5 rad/s: refused with its figures, a fall beyond what a maneuver may
    // last, and the limit and the ratio written in exponent form (they were "0.000 rad/s"
    // and, for smaller limits, hundreds of digits).
    let tiny = Limits {
        speed: [None, None, Some(1e-5)],
        ..Limits::default()
    };
    let Err(PlanError::SpeedLimit(t)) = planner::plan(&dev, &m, &tiny, &PlanOptions::default())
    else {
        panic!("a hinge limit of 1e-5 rad/s is refused with its figures");
    };
    assert!(
        !t.confirmed && t.min_duration > planner::MAX_DURATION,
        "{t}"
    );
    assert!((t.min_peak_speeds[2] / 1e-5 - t.min_peak_ratio).abs() < 1e-6 * t.min_peak_ratio);
    let text = t.to_string();
    assert!(text.contains("hinge limit 1.000e-5 rad/s"), "{text}");
    assert!(
        text.contains(&format!("{:.4e}x the limit", t.min_peak_ratio)),
        "{text}"
    );
    assert!(text.len() < 400, "{} characters: {text}", text.len());
}

#[test]
fn peak_objective_lowers_the_peak() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let e = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
    let opts = PlanOptions {
        objective: Objective::Peak,
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    let peak = |r: &planner::Report| r.peak_speeds.iter().cloned().fold(0.0, f64::max);
    println!(
        "energy-optimal peak {:.1} rad/s, peak-optimal {:.1} rad/s",
        peak(&e.report),
        peak(&p.report)
    );
    assert!(peak(&p.report) <= peak(&e.report) * (1.0 + 1e-6));
    assert_verified(&dev, &p);
}

/// A small deterministic generator for the sweep.
struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// A random maneuver in the quality-bar envelope, with boundary rates chosen to satisfy the
/// sign condition (rates along −∇D or +∇D scaled to 0.001–0.05 rad/s, plus a tangential part).
fn random_maneuver(dev: &Device, rng: &mut Lcg) -> Option<Maneuver> {
    let start = Vector4::new(
        deg(rng.uniform(-40.0, 40.0)),
        deg(rng.uniform(-30.0, 30.0)),
        deg(rng.uniform(-30.0, 30.0)),
        deg(rng.uniform(2.0, 40.0)),
    );
    let end = Vector4::new(
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(5.0, 60.0)),
    );
    let duration = rng.uniform(0.5, 1.0);
    let (d0, d1) = (dev.d(start[1], start[2]), dev.d(end[1], end[2]));
    if d0 * d1 <= 0.0 {
        return None;
    }
    let dir = (d1 - d0).signum();
    let rate = |th: f64, ph: f64, rng: &mut Lcg| {
        let it = dev.input_transform(th, ph).unwrap();
        let g = nalgebra::Vector2::new(it.d_theta, it.d_phi).normalize();
        let along = g * dir;
        let tangent = nalgebra::Vector2::new(-g[1], g[0]) * rng.uniform(-0.8, 0.8);
        let v = (along + tangent).normalize() * rng.uniform(0.001, 0.05);
        Vector3::new(v[0], v[1], rng.uniform(-0.05, 0.05))
    };
    let m = Maneuver {
        duration,
        start,
        end,
        start_rates: rate(start[1], start[2], rng),
        end_rates: rate(end[1], end[2], rng),
        start_accels: nalgebra::Vector2::zeros(),
        end_accels: nalgebra::Vector2::zeros(),
    };
    Some(m)
}

fn moved_device(rng: &mut Lcg) -> Device {
    use flatfall::Body;
    let k = |rng: &mut Lcg| rng.uniform(0.8, 1.25);
    Device::new(
        Body::cuboid(
            0.8 * k(rng),
            [0.32, 0.22, 0.012],
            [0.16 * k(rng), rng.uniform(-0.01, 0.01), 0.0],
        ),
        Body::cylinder(
            0.2 * k(rng),
            0.12,
            0.006,
            [0.16 * k(rng), 0.0, rng.uniform(-0.005, 0.005)],
        ),
        Body::cylinder(
            0.1 * k(rng),
            0.012,
            0.06,
            [rng.uniform(-0.02, 0.02), 0.0, 0.0],
        ),
        Body::cylinder(0.3 * k(rng), 0.22, 0.006, [0.0, -0.05 * k(rng), 0.0]),
    )
    .unwrap()
}

/// A drop released from rest that lands at rest, in the envelope of real drops: ψ within
/// ±40°, θ and φ within ±35°, the lid at 5–60°, landing near level from 1–4 m.
fn rest_drop(rng: &mut Lcg) -> Maneuver {
    let start = Vector4::new(
        deg(rng.uniform(-40.0, 40.0)),
        deg(rng.uniform(-35.0, 35.0)),
        deg(rng.uniform(-35.0, 35.0)),
        deg(rng.uniform(5.0, 60.0)),
    );
    let end = Vector4::new(
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(-3.0, 3.0)),
        deg(rng.uniform(5.0, 60.0)),
    );
    Maneuver::from_rest(
        Maneuver::duration_for_drop(rng.uniform(1.0, 4.0)),
        start,
        end,
    )
}

/// The plan flown by the replanning controller on the exact plant from posture errors `err`:
/// the largest landing error (deg) and whether θ3 stayed in its range.
fn fly_replanning(dev: &Device, plan: &Plan, err: [f64; 4]) -> (f64, bool) {
    use flatfall::replan::{simulate_replanning, ReplanConfig};
    use flatfall::{ControllerConfig, Plant, PlantState};
    let config = ControllerConfig {
        hinge_feedforward: true,
        ..ControllerConfig::default()
    };
    let run = simulate_replanning(
        dev,
        plan,
        &Plant::new(*dev),
        PlantState::at_rest(plan.maneuver.start + Vector4::from(err.map(deg))),
        config,
        &ReplanConfig::default(),
        1,
        None,
    )
    .unwrap();
    let sim = &run.simulation;
    assert!(sim.stopped.is_none(), "{:?}", sim.stopped);
    assert!(
        run.replans.failures.is_empty(),
        "{:?}",
        run.replans.failures
    );
    let last = sim.record.posture[sim.record.posture.len() - 1];
    let mut miss = Vector4::from(last) - plan.maneuver.end;
    miss[0] -= (miss[0] / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    let (lo, hi) = plan.limits.theta3;
    let [t3_lo, t3_hi] = sim.summary.theta3_range;
    (miss.abs().max().to_degrees(), t3_lo >= lo && t3_hi <= hi)
}

/// The laptop released from rest at (25, −20, 15, 30)° from 1.5 m, landing level with the lid
/// at 15°: refused before rest ends were allowed, it plans with D of one sign, lands through
/// eq. (6), is flown by the replanning controller, and the paper's PD is refused on it.
#[test]
fn the_laptop_dropped_from_rest_plans_and_lands() {
    let dev = Device::paper_laptop();
    let m = laptop_from_rest(Maneuver::duration_for_drop(1.5));
    let lim = Limits::default();
    let p = planner::plan(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    println!("{:#?}", p.report);
    assert_eq!(p.report.regularity, Regularity::DSign);
    assert_verified(&dev, &p);
    // At rest at both ends (to the rounding of the polynomials there: 2.5e-9 rad/s of the
    // hinge at the end of this plan), and D kept on the start's side with its margin.
    for t in [0.0, p.duration()] {
        let pt = p.eval(t).unwrap();
        assert!(
            pt.rates.abs().max() < 1e-8 && pt.rotor_speeds.abs().max() < 1e-6,
            "{} {}",
            pt.rates,
            pt.rotor_speeds
        );
    }
    // The margin it kept: `settings.d_keep` (0.75) of the nearer end's |D|/|A n|, which its
    // limits record, above the requirement `flat_margin` (0.25).
    let pre = planner::check(&dev, &m, &lim).unwrap();
    let nearer = pre.d.0.abs().min(pre.d.1.abs());
    assert_eq!(p.limits.flat_margin, PlannerSettings::default().d_keep);
    assert!(
        p.report.min_abs_d >= p.limits.flat_margin * nearer
            && p.limits.flat_margin > lim.flat_margin,
        "{} < {} x {nearer}",
        p.report.min_abs_d,
        p.limits.flat_margin
    );
    assert!(p.report.margin_flat >= 0.0);
    let e = refused_for_the_pd(&p);
    assert!(
        e.to_string().contains("at the start and end it is at rest"),
        "{e}"
    );
    let (miss, in_range) = fly_replanning(&dev, &p, [1.0, -1.0, 1.0, 0.5]);
    assert!(miss < 0.1 && in_range, "closed loop lands {miss} deg off");
    // Asked for the flat inverse, the refusal says where: at the start, at rest.
    let flat = PlanOptions {
        regularity: Regularity::FlatInverse,
        ..PlanOptions::default()
    };
    let e = planner::plan(&dev, &m, &lim, &flat).unwrap_err();
    assert_eq!(e.condition(), "flat_map");
    assert!(e.to_string().contains("the start is at rest"), "{e}");
}

/// The laptop released from rest at θ −30° (ψ 25°, lid 30°), landing level from 1.5 m: with no
/// speed limit the plan keeps D at `d_keep` (0.75) of its nearer end (rotor 1 peaks above
/// 18,000 rad/s); under a 17,000 rad/s rotor limit the planner finds no such path, and the plan
/// falls back on the requirement `flat_margin`, coming closer to D = 0 than the kept one may,
/// within the limit. Each plan's limits say which it kept.
#[test]
fn a_plan_from_rest_keeps_d_where_it_can_and_the_requirement_where_not() {
    let dev = Device::paper_laptop();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(1.5),
        Vector4::new(deg(25.0), deg(-30.0), 0.0, deg(30.0)),
        Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
    );
    let free = Limits::default();
    let pre = planner::check(&dev, &m, &free).unwrap();
    let nearer = pre.d.0.abs().min(pre.d.1.abs());
    let keep = PlannerSettings::default().d_keep;
    let kept = planner::plan(&dev, &m, &free, &PlanOptions::default()).unwrap();
    assert_verified(&dev, &kept);
    assert_eq!(kept.limits.flat_margin, keep);
    assert!(
        kept.report.min_abs_d >= keep * nearer,
        "{}",
        kept.report.min_abs_d
    );
    assert!(kept.report.peak_speeds[0] > 17_000.0);
    let limited = Limits {
        speed: [Some(17_000.0), None, None],
        ..free
    };
    let p = planner::plan(&dev, &m, &limited, &PlanOptions::default()).unwrap();
    assert_verified(&dev, &p);
    assert_eq!(p.limits.flat_margin, free.flat_margin);
    assert!(p.report.peak_speeds[0] <= 17_000.0);
    let d = p.report.min_abs_d;
    assert!(
        d >= free.flat_margin * nearer && d < keep * nearer,
        "{d} of {nearer}"
    );
}

/// The laptop released level from rest with ψ turned 25° (the lid at 30°), landing level with
/// the lid at 15° after 1.5 m. With the D margin at the requirement alone (`d_keep` off),
/// the SCP reaches a point where no step improves its merit with ψ landing about 2e-5° off,
/// which is within `psi_accept` (and far inside the 0.01° landing requirement). That is a
/// plan, flagged as stopped short of convergence, not a failure (it used to be refused as
/// "did not converge" after trying every fallback). Keeping D at 0.75 of its ends (the
/// default), the same drop converges.
#[test]
fn a_level_release_turning_psi_plans_within_psi_accept() {
    let dev = Device::paper_laptop();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(1.5),
        Vector4::new(deg(25.0), 0.0, 0.0, deg(30.0)),
        Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
    );
    let kept = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
    assert_eq!(kept.report.status, PlanStatus::Solved);
    let opts = PlanOptions {
        settings: PlannerSettings {
            d_keep: 0.0,
            ..PlannerSettings::default()
        },
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    assert_eq!(p.limits.flat_margin, Limits::default().flat_margin);
    assert_eq!(p.report.status, PlanStatus::FeasibleIterationLimit);
    assert!(
        p.report.end_error[0].abs() <= opts.settings.psi_accept,
        "{:?}",
        p.report.end_error
    );
    assert_verified(&dev, &p);
    let (miss, in_range) = fly_replanning(&dev, &p, [1.0, -1.0, 1.0, 0.5]);
    assert!(miss < 0.1 && in_range, "closed loop lands {miss} deg off");
}

/// A pure turn of ψ from rest, the lid as it was: the initial path stands still, where no
/// linearisation moves ψ (its turn is the path's geometric phase, quadratic in a change of
/// it). The plan starts from the quadratic model's step instead, and lands on both sides,
/// at small and larger tilts, as the independent integration of its rotor speeds says.
#[test]
fn a_pure_turn_of_psi_plans_from_the_standing_path() {
    let dev = Device::paper_laptop();
    for (turn, tilt) in [(10.0, 5.7), (-10.0, 0.0), (10.0, -5.7), (25.0, 11.5)] {
        let q = |psi: f64| Vector4::new(deg(psi), deg(tilt), deg(tilt), deg(30.0));
        let m = Maneuver::from_rest(
            Maneuver::duration_for_drop(1.5),
            q(turn / 2.0),
            q(-turn / 2.0),
        );
        let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default())
            .unwrap_or_else(|e| panic!("turn {turn} deg at tilt {tilt} deg: {e}"));
        assert!(
            p.report.end_error[0].abs() <= PlannerSettings::default().psi_accept,
            "turn {turn} at tilt {tilt}: {:?}",
            p.report.end_error
        );
        assert!(p.report.energy > 0.0);
        assert_verified(&dev, &p);
    }
}

/// A drop from rest whose path rides the Euler bound |θ| ≤ 85° for a while: the bound holds on
/// a grid far denser than the planner's (the rows keep |θ| inside it by the back-off, and the
/// verification checks the extrema of θ between its grid points), and the report's smallest
/// |cos θ| agrees with it.
#[test]
fn a_path_along_the_euler_bound_stays_inside_it() {
    let dev = Device::new(
        Body::cuboid(0.931, [0.3, 0.2, 0.015], [0.0958, 0.0254, 0.1638]),
        Body::cylinder(0.0438, 0.1313, 0.0132, [0.1431, -0.0361, -0.0767]),
        Body::cylinder(0.0735, 0.01, 0.0575, [-0.0834, 0.1844, 0.1071]),
        Body::cylinder(0.0282, 0.22, 0.006, [-0.0153, 0.0340, -0.0736]),
    )
    .unwrap();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(0.3363),
        Vector4::new(-3.1408, 1.1391, -1.1893, 0.6276),
        Vector4::new(0.4395, 0.2966, -0.1151, 1.5196),
    );
    let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
    let bound = std::f64::consts::FRAC_PI_2 - p.limits.euler_margin;
    let n = 20_000;
    let worst = (0..=n)
        .map(|k| p.eval(p.duration() * k as f64 / n as f64).unwrap().posture[1].abs())
        .fold(0.0f64, f64::max);
    assert!(
        worst > bound - 0.2f64.to_radians(),
        "the path should ride the bound (inside its back-off): max |theta| {} deg",
        worst.to_degrees()
    );
    assert!(
        worst <= bound,
        "max |theta| {} deg beyond {} deg",
        worst.to_degrees(),
        bound.to_degrees()
    );
    assert!(p.report.min_abs_cos_theta >= bound.cos());
    assert!((p.report.min_abs_cos_theta - worst.cos()).abs() < 1e-6);
}

/// A release so near D = 0 (D/|A n| = 0.0021) that the geometric bound's grid cannot follow
/// dψ there (its 1-form has 1/D): the bound says it is not resolved and refutes no turn, with
/// no NaN in its figures, and the maneuver plans.
#[test]
fn the_reach_bound_near_d_zero_is_unresolved_not_nan() {
    let dev = Device::paper_laptop();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(2.5824),
        Vector4::new(1.990114, 0.137411, 3.021670, 0.365862),
        Vector4::new(0.337598, -0.009825, -0.088035, 0.869074),
    );
    let lim = Limits::default();
    let r = planner::psi_reach(&dev, &m, &lim).unwrap();
    assert!(!r.resolved, "{r:?}");
    assert!(r.reachable(), "{r:?}");
    assert_eq!(r.turn, (f64::NEG_INFINITY, f64::INFINITY));
    assert!(
        r.gap == 0.0 && r.theta_needed.is_none() && !r.winds,
        "{r:?}"
    );
    let p = planner::plan(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    assert_verified(&dev, &p);
}

/// A lid released closed (θ3 = 0, the bound of its range) and one landing fully open
/// (θ3 = 90°): the back-off that keeps θ3 inside its range at the samples would ask the
/// ends themselves to lie inside it, so it is taken away beside them. Both plan, verify
/// (θ3 within its true range on a dense grid) and stay at the bound only at that end.
#[test]
fn a_lid_at_the_end_of_its_range_at_release_or_landing_plans() {
    let dev = Device::paper_laptop();
    let lim = Limits::default();
    let (lo, hi) = lim.theta3;
    for (start, end) in [
        (
            Vector4::new(deg(10.0), deg(-10.0), deg(10.0), lo),
            Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
        ),
        (
            Vector4::new(deg(10.0), deg(-10.0), deg(10.0), deg(30.0)),
            Vector4::new(0.0, 0.0, 0.0, hi),
        ),
    ] {
        let m = Maneuver::from_rest(Maneuver::duration_for_drop(1.5), start, end);
        let p = planner::plan(&dev, &m, &lim, &PlanOptions::default())
            .unwrap_or_else(|e| panic!("{start} -> {end}: {e}"));
        assert_verified(&dev, &p);
        let mid = p.eval(0.5 * p.duration()).unwrap().posture[3];
        assert!(mid > lo + 1e-3 && mid < hi - 1e-3, "theta3 {mid} mid-fall");
    }
}

/// A release and a landing tilted just inside the Euler bound (0.01° from 85°, within the
/// 0.1 % back-off of the SCP's rows), with the default margin and with none: the back-off is
/// taken away beside such an end, as for θ3, so they plan (they used to run to the iteration
/// limit) and the path stays within the true bound.
#[test]
fn an_end_just_inside_the_euler_bound_plans() {
    let dev = Device::paper_laptop();
    for margin in [5.0, 0.0] {
        let lim = Limits {
            euler_margin: deg(margin),
            ..Limits::default()
        };
        let bound = std::f64::consts::FRAC_PI_2 - lim.euler_margin;
        let tilted = Vector4::new(deg(10.0), bound - deg(0.01), deg(10.0), deg(30.0));
        let level = Vector4::new(0.0, 0.0, 0.0, deg(15.0));
        for (start, end) in [(tilted, level), (level, tilted)] {
            let m = Maneuver::from_rest(Maneuver::duration_for_drop(1.5), start, end);
            let p = planner::plan(&dev, &m, &lim, &PlanOptions::default())
                .unwrap_or_else(|e| panic!("margin {margin} deg, {start} -> {end}: {e}"));
            assert_verified(&dev, &p);
            assert!(p.report.min_abs_cos_theta >= bound.cos() * (1.0 - 1e-9));
        }
    }
}

/// The shortest fall of the laptop's drop from rest under rotor limits of 2000 rad/s: the
/// analysis runs from rest (it used to stop at its energy plan, "did not converge"), and its
/// plan at that fall meets the limits.
#[test]
fn the_shortest_fall_of_a_drop_from_rest_is_found() {
    let dev = Device::paper_laptop();
    let m = laptop_from_rest(Maneuver::duration_for_drop(1.5));
    let lim = Limits {
        speed: [Some(2000.0), Some(2000.0), None],
        ..Limits::default()
    };
    let r = planner::min_duration(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    assert!(r.analysis.min_peak_ratio > 1.0, "{:?}", r.analysis);
    assert!(r.analysis.min_duration > m.duration);
    assert!(r.plan.report.peak_speeds[0] <= 2000.0 && r.plan.report.peak_speeds[1] <= 2000.0);
    assert_verified(&dev, &r.plan);
}

/// Rotor limits of 0.01 rad/s on the laptop's drop: the fall they need (about 6.6e4 s) is
/// longer than a maneuver may last, so no plan can confirm it. The refusal is still the
/// speed limit's, with the min-max plan's figures and that fall, not "did not converge".
#[test]
fn limits_that_need_a_fall_beyond_the_longest_are_refused_with_the_figure() {
    let dev = Device::paper_laptop();
    let m = Maneuver::from_rest(
        Maneuver::duration_for_drop(1.5),
        Vector4::new(deg(10.0), deg(-10.0), deg(10.0), deg(30.0)),
        Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
    );
    let lim = Limits {
        speed: [Some(0.01), Some(0.01), None],
        ..Limits::default()
    };
    let e = planner::plan(&dev, &m, &lim, &PlanOptions::default()).unwrap_err();
    let PlanError::SpeedLimit(r) = &e else {
        panic!("{e:?}");
    };
    assert!(
        !r.confirmed && r.min_duration > planner::MAX_DURATION,
        "{r:?}"
    );
    assert!((r.min_duration / (m.duration * r.min_peak_ratio) - 1.0).abs() < 0.01);
    assert!(
        e.to_string()
            .contains("longer than the 10000 s a maneuver may last"),
        "{e}"
    );
    let e = planner::min_duration(&dev, &m, &lim, &PlanOptions::default()).unwrap_err();
    assert!(matches!(e, PlanError::SpeedLimit(_)), "{e:?}");
}

/// Random drops from rest to rest on moved layouts: each one whose ends lie on one side of
/// D = 0 plans, verifies independently (RK4 through eq. 6, θ3 on a dense grid) and lands
/// from (1, −1, 1, 0.5)° of initial error within 0.1° under the replanning controller.
#[test]
fn random_rest_drops_sweep() {
    let mut rng = Lcg(20_261_218);
    let (mut planned, mut drawn) = (0, 0);
    while planned < 8 {
        drawn += 1;
        let dev = moved_device(&mut rng);
        let m = rest_drop(&mut rng);
        if planner::check(&dev, &m, &Limits::default()).is_err() {
            continue;
        }
        let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default())
            .unwrap_or_else(|e| panic!("drop {drawn} did not plan: {e}"));
        assert_verified(&dev, &p);
        let (miss, in_range) = fly_replanning(&dev, &p, [1.0, -1.0, 1.0, 0.5]);
        assert!(miss < 0.1 && in_range, "drop {drawn}: lands {miss} deg off");
        planned += 1;
    }
}

#[test]
fn random_feasible_maneuvers_sweep() {
    let mut rng = Lcg(20261212);
    let (mut tried, mut solved, mut steep) = (0, 0, 0);
    let mut failures = Vec::new();
    while tried < 40 {
        let dev = if tried % 2 == 0 {
            Device::paper_laptop()
        } else {
            moved_device(&mut rng)
        };
        let Some(m) = random_maneuver(&dev, &mut rng) else {
            continue;
        };
        if planner::check(&dev, &m, &Limits::default()).is_err() {
            continue;
        }
        tried += 1;
        let reach = planner::psi_reach(&dev, &m, &Limits::default()).unwrap();
        match planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()) {
            Ok(p) => {
                assert_verified(&dev, &p);
                assert_within_reach(&p, &reach);
                solved += 1;
            }
            Err(e) => {
                if std::env::var("FLATFALL_SWEEP_DUMP").is_ok() {
                    println!("FAILED {tried}: {:?} {:?}", dev.bodies(), m);
                }
                // The planner gives up only on turns that the bound says need a steep path.
                let tilt = reach.theta_needed.map_or(90.0, f64::to_degrees);
                assert!(
                    tilt >= 60.0,
                    "failed although a path with |theta| <= {tilt:.1} deg makes the turn: {e}"
                );
                steep += 1;
                failures.push(e.to_string())
            }
        }
    }
    println!(
        "random sweep: {solved}/{tried} feasible maneuvers planned and verified; the {steep} failures \
         need |theta| >= 60 deg (planner::psi_reach)"
    );
    for f in &failures {
        println!("  failure: {f}");
    }
    assert!(
        solved as f64 >= 0.8 * tried as f64,
        "success rate {solved}/{tried}"
    );
}

/// A plan is one of the admissible paths the geometric bound ranges over: its turn lies in
/// the bound's range, and it tilts the base at least as far as the bound says landing takes.
fn assert_within_reach(p: &Plan, reach: &planner::PsiReach) {
    let turn = p.eval(p.duration()).unwrap().posture[0] - p.maneuver.start[0];
    assert!(
        turn >= reach.turn.0 - reach.slack && turn <= reach.turn.1 + reach.slack,
        "the plan turns psi by {turn} rad, outside the bound's {:?}",
        reach.turn
    );
    let tilt = (0..=2000)
        .map(|k| p.eval(p.duration() * k as f64 / 2000.0).unwrap().posture[1].abs())
        .fold(0.0f64, f64::max);
    let needed = reach.theta_needed.expect("a planned turn is reachable");
    assert!(
        tilt >= needed - 1e-3,
        "the plan reaches |theta| = {tilt} rad, below the {needed} rad the bound says every landing path reaches"
    );
}

#[test]
fn psi_quadrature_is_accurate_to_1e12() {
    let (_, _, _, p) = table_one();
    let tr = &p.trajectory;
    // Reference: 4096 panels of 8-point Gauss–Legendre on ψ̇ from the exact polynomials.
    let panels = 4096;
    let mut psi = p.maneuver.start[0];
    let mut worst: f64 = 0.0;
    for k in 0..panels {
        let (a, b) = (k as f64 / panels as f64, (k + 1) as f64 / panels as f64);
        for (x, w) in flatfall::trajectory::gauss_legendre(a, b) {
            psi += w * tr.duration * tr.motion(x * tr.duration).unwrap().psi_dot;
        }
        if (k + 1) % 256 == 0 {
            let t = b * tr.duration;
            worst = worst.max((tr.eval(t).unwrap().posture[0] - psi).abs());
        }
    }
    println!("psi quadrature: worst difference to the 4096-panel reference {worst:.2e} rad");
    assert!(worst < 1e-12, "{worst:e}");
}

/// Table I reversed on the paper laptop with the default limits and options, and its plan.
fn table_one() -> (Device, Limits, PlanOptions, Plan) {
    let dev = Device::paper_laptop();
    let (lim, opts) = (Limits::default(), PlanOptions::default());
    let p = planner::plan(&dev, &Maneuver::paper_reversed(), &lim, &opts).unwrap();
    (dev, lim, opts, p)
}

/// The tail of Table I reversed from t0, as a maneuver starting at `offset` from the plan's
/// state there.
fn tail_of(plan: &Plan, t0: f64, offset: Vector4<f64>) -> Maneuver {
    let here = plan.eval(t0).unwrap();
    Maneuver {
        duration: plan.duration() - t0,
        start: here.posture + offset,
        start_rates: here.rates,
        start_accels: here.accels,
        ..plan.maneuver
    }
}

#[test]
fn replan_from_the_plans_own_state_is_its_tail() {
    let (dev, lim, opts, p) = table_one();
    for t0 in [0.05, 0.2, 0.5] {
        let m = tail_of(&p, t0, Vector4::zeros());
        let r = planner::replan(&dev, &m, &lim, &opts, &p.trajectory, t0).unwrap();
        // Already feasible: no QP, and the new plan is the old one from t0 on (an
        // independent route: the old plan evaluated at shifted times).
        assert_eq!(r.report.qp_solves, 0, "t0 {t0}: {:?}", r.report);
        assert_eq!(r.report.status, PlanStatus::Feasible);
        let mut worst: f64 = 0.0;
        for k in 0..=50 {
            let t = m.duration * k as f64 / 50.0;
            let (a, b) = (r.eval(t).unwrap(), p.eval(t0 + t).unwrap());
            worst = worst
                .max((a.posture - b.posture).abs().max())
                .max((a.rates - b.rates).abs().max());
        }
        assert!(worst < 1e-8, "t0 {t0}: tail differs by {worst}");
        // t0 outside the previous plan is a typed error naming it.
        for bad in [f64::NAN, -0.1, p.duration()] {
            match planner::replan(&dev, &m, &lim, &opts, &p.trajectory, bad) {
                Err(PlanError::InvalidInput { what, message }) => {
                    assert_eq!(what, "t0", "{message}")
                }
                other => panic!("t0 = {bad}: {other:?}"),
            }
        }
        // So is a maneuver that does not last the time left.
        let whole = Maneuver {
            duration: p.duration(),
            ..m
        };
        match planner::replan(&dev, &whole, &lim, &opts, &p.trajectory, t0) {
            Err(PlanError::InvalidInput { what, message }) => {
                assert_eq!(what, "duration", "{message}");
                assert!(message.contains("the time left"), "{message}");
            }
            other => panic!("a replan over the whole fall: {other:?}"),
        }
        // Same density of samples in time as the plan for the verification grid (10× it); the
        // SCP solves on `settings.replan_sample_fraction` of them.
        let s = &opts.settings;
        let dense = ((opts.samples as f64 * m.duration / p.duration()).round() as usize).max(24);
        let fewer = (dense as f64 * s.replan_sample_fraction).round() as usize;
        assert_eq!(r.report.samples, fewer.clamp(s.min_replan_samples, dense));
        assert!(r.report.verified_points >= 10 * dense + 2, "{:?}", r.report);
    }
}

#[test]
fn replan_from_a_measured_state_off_the_plan_lands() {
    let (dev, lim, opts, p) = table_one();
    for (t0, off) in [(0.05, 1.0), (0.2, 0.5), (0.5, 0.1)] {
        let offset = Vector4::new(off, -off, off, 0.5 * off).map(deg);
        let m = tail_of(&p, t0, offset);
        let r = planner::replan(&dev, &m, &lim, &opts, &p.trajectory, t0).unwrap();
        println!("t0 {t0}, {off} deg off: {:?}", r.report);
        assert_eq!(r.report.status, PlanStatus::Feasible);
        assert!(
            r.report.qp_solves <= 6,
            "a replan near the plan takes few QPs: {}",
            r.report.qp_solves
        );
        // ψ within the replan tolerance of 1e-5 rad, the other angles exact (up to the
        // rounding of the fit).
        let e = r.report.end_error;
        assert!(
            e[0].abs() <= 1e-5 && e[1..].iter().all(|x| x.abs() < 1e-9),
            "{e:?}"
        );
        assert_verified(&dev, &r);
        // Not the energy optimum (a full plan of the same maneuver), but within 2× of it
        // (1.2–1.5× here).
        let best = planner::plan(&dev, &m, &lim, &opts).unwrap().report.energy;
        println!("  energy {} vs the optimum {best}", r.report.energy);
        assert!(
            r.report.energy >= best * (1.0 - 1e-6) && r.report.energy < 2.0 * best,
            "energy {} vs the optimum {best}",
            r.report.energy
        );
    }
}

/// A plan made with the peak objective replans too: the replan's objective is the smallest
/// change of the tail, with no peak epigraph (its rows once indexed a variable the replan's
/// subproblem does not have, and the replan panicked).
#[test]
fn a_peak_plan_replans() {
    let (dev, lim, _, _) = table_one();
    let opts = PlanOptions {
        objective: Objective::Peak,
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &Maneuver::paper_reversed(), &lim, &opts).unwrap();
    let m = tail_of(&p, 0.2, Vector4::new(0.5, -0.5, 0.5, 0.25).map(deg));
    let r = planner::replan(&dev, &m, &lim, &opts, &p.trajectory, 0.2).unwrap();
    assert_eq!(r.report.status, PlanStatus::Feasible);
    assert_verified(&dev, &r);
}

/// Sweep case 123 of the stress example (the laptop): sign-feasible, but every path that
/// lands at ψf tumbles the base (the bound's tilt is where the level circles of D close up).
fn tumble_maneuver() -> Maneuver {
    Maneuver {
        duration: 0.6309668105130528,
        start: Vector4::new(-0.075321084, 0.436522082, 0.10968542, 0.437061324),
        end: Vector4::new(-0.051890903, 0.039523264, 0.048784681, 0.846235345),
        start_rates: Vector3::new(0.007445692, -0.011049236, -0.042382425),
        end_rates: Vector3::new(0.024357092, -0.041916955, -0.000275495),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    }
}

/// The paths in θ, φ miss the turn; the planner falls back on paths in the polar angle and
/// azimuth around A n (Family::Sphere), which plan it: the plan lands through eq. (6),
/// keeps θ3 in range and tilts as far as the bound says landing takes.
#[test]
fn a_tumble_is_planned_in_the_sphere_family() {
    let dev = Device::paper_laptop();
    let m = tumble_maneuver();
    let limits = Limits::default();
    let reach = planner::psi_reach(&dev, &m, &limits).unwrap();
    assert!(reach.winds, "{reach:?}");
    let p = planner::plan(&dev, &m, &limits, &PlanOptions::default()).unwrap();
    assert_eq!(p.options.family, Family::Sphere, "{:?}", p.options);
    println!("tumble: windings {}, {:?}", p.options.windings, p.report);
    assert!(
        p.report.end_error.iter().all(|e| e.abs() < 1e-8),
        "{:?}",
        p.report.end_error
    );
    assert_verified(&dev, &p);
    assert_within_reach(&p, &reach);
    // Asked for directly, each winding plans too.
    for windings in [0, 1, -1] {
        let opts = PlanOptions {
            family: Family::Sphere,
            windings,
            ..PlanOptions::default()
        };
        let q = planner::plan(&dev, &m, &limits, &opts).unwrap();
        assert_verified(&dev, &q);
    }
}

/// A replan of a sphere-family plan from its own state is its tail; from a state off the
/// plan it lands (the azimuth kept on the plan's branch across the replan, which winds).
#[test]
fn a_tumble_replans_in_flight() {
    let dev = Device::paper_laptop();
    let limits = Limits::default();
    let opts = PlanOptions {
        family: Family::Sphere,
        windings: 1,
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &tumble_maneuver(), &limits, &opts).unwrap();
    for t0 in [0.1, 0.3] {
        let m = tail_of(&p, t0, Vector4::zeros());
        let r = planner::replan(&dev, &m, &limits, &p.options, &p.trajectory, t0).unwrap();
        assert_eq!(r.report.qp_solves, 0, "t0 {t0}: {:?}", r.report);
        let mut worst: f64 = 0.0;
        for k in 0..=50 {
            let t = m.duration * k as f64 / 50.0;
            let (a, b) = (r.eval(t).unwrap(), p.eval(t0 + t).unwrap());
            worst = worst.max((a.posture - b.posture).abs().max());
        }
        assert!(worst < 1e-7, "t0 {t0}: tail differs by {worst}");
    }
    // Mid-tumble the path runs almost along a level circle of D (ḟ13 = 2e-4 1/s at 0.1 s
    // against rates of 50 rad/s), so a state 0.2° off may already break the sign condition;
    // at 0.3 s D moves fast enough.
    let off = tail_of(&p, 0.3, Vector4::new(0.2, -0.2, 0.2, 0.1).map(deg));
    let r = planner::replan(&dev, &off, &limits, &p.options, &p.trajectory, 0.3).unwrap();
    assert_verified(&dev, &r);
}

/// Sweep case 141 of the stress example (the laptop): D changes little between the ends,
/// and the tumble the turn takes needs |θ| ≥ 85.8°, past the 85° Euler bound.
fn case_141() -> Maneuver {
    Maneuver {
        duration: 0.8122662295872565,
        start: Vector4::new(-0.150793088, -0.266432509, -0.052997672, 0.465485515),
        end: Vector4::new(-0.017752824, -0.034896572, -0.047753379, 0.995413234),
        start_rates: Vector3::new(-9.387121709980527e-6, 0.0014911793653635734, -0.036330245),
        end_rates: Vector3::new(0.02456887357866626, 0.03608500258704973, -0.048372022),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    }
}

/// Under |θ| ≤ 70° the level circles of case 141 are cut by the caps and its range of turns
/// is bounded; aimed into the complement of the range, the turn is refused before any
/// fallback, with the numbers.
#[test]
fn a_turn_outside_the_range_is_infeasible() {
    let dev = Device::paper_laptop();
    let limits = Limits {
        euler_margin: 20f64.to_radians(),
        ..Limits::default()
    };
    let r = planner::psi_reach(&dev, &case_141(), &limits).unwrap();
    let width = r.turn.1 - r.turn.0;
    assert!(
        r.turn.0.is_finite() && width < std::f64::consts::TAU,
        "{r:?}"
    );
    let mut m = case_141();
    m.end[0] = m.start[0] + 0.5 * (r.turn.0 + r.turn.1) + std::f64::consts::PI;
    let far = planner::psi_reach(&dev, &m, &limits).unwrap();
    assert!(!far.reachable() && far.theta_needed.is_none(), "{far:?}");
    let e = planner::plan(&dev, &m, &limits, &monotone()).unwrap_err();
    assert_eq!(e.condition(), "psi_turn", "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("no path the paper's PD can fly turns psi by")
            && msg.contains("euler margin")
            && msg.contains("regularity 'd_sign'"),
        "{msg}"
    );
    // Paths that may turn back in D make the turn: by default the planner falls back on them.
    let p = planner::plan(&dev, &m, &limits, &PlanOptions::default()).unwrap();
    assert_eq!(p.report.regularity, Regularity::DSign);
    assert_eq!(p.options.regularity, Regularity::DSign);
    assert_verified(&dev, &p);
    // A wider Euler bound admits more paths, so a wider range.
    let wider = Limits {
        euler_margin: 15f64.to_radians(),
        ..limits
    };
    let w = planner::psi_reach(&dev, &case_141(), &wider).unwrap();
    assert!(w.turn.1 - w.turn.0 >= width, "{w:?} {r:?}");
}

/// Options that keep the flat inverse regular (ḟ13 of one sign, D monotone): the paths the
/// paper's PD can fly, the ones the ψ bound and the sphere family are about. Under the
/// default (`Regularity::Auto`) a maneuver these miss falls back to D of one sign only.
fn monotone() -> PlanOptions {
    PlanOptions {
        regularity: Regularity::FlatInverse,
        ..PlanOptions::default()
    }
}

/// The message of the `NotConverged` error that planning `m` with D monotone under the
/// default limits in 60 SCP iterations ends with (a failure to plan takes seconds with the
/// default 200).
fn message_of_a_stopped_plan(dev: &Device, m: &Maneuver) -> String {
    attempts_of_a_stopped_plan(dev, m).0
}

/// The message of [`message_of_a_stopped_plan`] and the fallbacks it tried, as data.
fn attempts_of_a_stopped_plan(dev: &Device, m: &Maneuver) -> (String, Vec<Attempt>) {
    let opts = PlanOptions {
        max_iterations: 60,
        ..monotone()
    };
    match planner::plan(dev, m, &Limits::default(), &opts) {
        Err(e @ PlanError::NotConverged { .. }) => {
            let msg = e.to_string();
            let PlanError::NotConverged { attempts, .. } = e else {
                unreachable!()
            };
            (msg, attempts)
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

/// Case 141 under the default limits: its tumble needs |θ| ≥ 85.8°, past the 85° bound
/// (the bound once admitted its level circles by the grid's allowance, and called it a
/// tumble at 83.3°); the turn lies 3° outside the range of the paths within the bound,
/// inside the bound's allowance, and the error calls it marginal with the numbers.
#[test]
fn a_turn_just_outside_the_range_is_called_marginal() {
    let dev = Device::paper_laptop();
    let m = case_141();
    let r = planner::psi_reach(&dev, &m, &Limits::default()).unwrap();
    assert!(
        r.turn.0.is_finite() && r.gap > 0.0 && r.reachable(),
        "{r:?}"
    );
    assert!(r.theta_needed.is_none(), "{r:?}");
    let wider = Limits {
        euler_margin: 4f64.to_radians(),
        ..Limits::default()
    };
    let w = planner::psi_reach(&dev, &m, &wider).unwrap();
    let tilt = w.theta_needed.expect("reachable under 86 deg").to_degrees();
    assert!(tilt > 85.0 && tilt < 86.0, "{w:?}");
    let msg = message_of_a_stopped_plan(&dev, &m);
    assert!(
        msg.contains("so it is at best marginal")
            && msg.contains(&format!(
                "lies {:.2} deg beyond that range",
                r.gap.to_degrees()
            )),
        "{msg}"
    );
}

/// Sweep case 169 of seed 7 (the laptop): landing takes a tumble (|θ| ≥ 83.5° on every
/// path) and D changes by 0.05° between the ends while the start moves it 24 times faster
/// than its mean rate. Neither family finds it in 60 iterations; the error says what landing
/// takes and which sphere-family paths (degree, windings) were tried.
#[test]
fn a_tumble_the_families_miss_is_explained() {
    let dev = Device::paper_laptop();
    let m = case_169_seed_7();
    let r = planner::psi_reach(&dev, &m, &Limits::default()).unwrap();
    assert!(r.winds, "{r:?}");
    let tilt = r.theta_needed.unwrap().to_degrees();
    let msg = message_of_a_stopped_plan(&dev, &m);
    assert!(
        msg.contains("landing takes a tumble")
            && msg.contains(&format!("{tilt:.1} deg"))
            && msg.contains("family 'sphere', as (degree, windings): (10, 0)"),
        "{msg}"
    );
}

/// Sweep case 169 of `examples/planner_stress.rs` with seed 7 (the laptop).
fn case_169_seed_7() -> Maneuver {
    Maneuver {
        duration: 0.6607042383729149,
        start: Vector4::new(
            0.24550507461234938,
            0.19258264191593238,
            -0.0022808853737727682,
            0.19599401524277263,
        ),
        end: Vector4::new(
            -0.041938619977614604,
            0.009182123611680876,
            -0.00538753982584296,
            0.6196766077991993,
        ),
        start_rates: Vector3::new(
            0.009978093894683227,
            -0.03596738850053032,
            -0.005735991621467804,
        ),
        end_rates: Vector3::new(
            -0.0017025618444237195,
            -0.003175125367317281,
            -0.006868422533911921,
        ),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    }
}

/// Case 222 of seed 7 lands only by a tumble that winds the azimuth round A n twice (ψ turns
/// by 63 rad). The windings come from the holonomy of its level circles: the planner once
/// tried one turn either way only, and failed. It plans in the sphere family, lands through
/// eq. (6) and keeps within the bound's range of turns.
#[test]
fn a_tumble_that_winds_twice_plans() {
    let (dev, m) = case_222_seed_7();
    let limits = Limits::default();
    let reach = planner::psi_reach(&dev, &m, &limits).unwrap();
    let p = planner::plan(&dev, &m, &limits, &PlanOptions::default()).unwrap();
    assert_eq!(
        (p.options.family, p.options.windings),
        (Family::Sphere, 2),
        "{:?}",
        p.options
    );
    assert_verified(&dev, &p);
    assert_within_reach(&p, &reach);
}

/// Sweep case 328 of seed 7 (a moved layout): a tumble, and the boundary rates of χ (D =
/// |A n| cos χ) are 19.5 and 10.3 times its mean rate. No χ polynomial of the sphere family
/// up to degree 10 brakes from them without turning back, so the family is not tried, and the
/// error says why with the numbers.
#[test]
fn a_tumble_whose_d_cannot_be_braked_is_not_tried_in_the_sphere_family() {
    let (dev, m) = case_328_seed_7();
    let (msg, attempts) = attempts_of_a_stopped_plan(&dev, &m);
    // The fallbacks as data: the richer degree, the bound's verdict (a tumble), and the
    // Sphere family not tried, with χ's boundary rates; the message renders them in order.
    assert!(
        matches!(attempts[0], Attempt::RicherDegree { degree: 6 }),
        "{attempts:?}"
    );
    assert!(
        matches!(&attempts[1], Attempt::PsiBound(r) if r.winds && r.theta_needed.is_some()),
        "{attempts:?}"
    );
    match attempts[2] {
        Attempt::SphereNotTried {
            floor,
            rates: (r0, r1),
        } => assert!(
            floor < 0.0 && (r0 - 19.5).abs() < 0.05 && (r1 - 10.3).abs() < 0.05,
            "{attempts:?}"
        ),
        ref other => panic!("expected the Sphere family not tried, got {other:?}"),
    }
    assert_eq!(attempts.len(), 3, "{attempts:?}");
    let rendered: Vec<String> = attempts.iter().map(ToString::to_string).collect();
    assert!(
        msg.ends_with(&format!("; {}", rendered.join("; "))),
        "{msg}"
    );
    assert!(
        msg.contains("landing takes a tumble")
            && msg.contains("were not tried: the boundary rates of chi are 19.5 and 10.3 times")
            && msg.contains("brakes from them without turning back: at best chi_dot falls to -0."),
        "{msg}"
    );
}

/// Sweep case 328 of `examples/planner_stress.rs` with seed 7.
fn case_328_seed_7() -> (Device, Maneuver) {
    let dev = moved_layout(
        [
            0.9620054170563996,
            0.2122765456545707,
            0.13076371906707437,
            0.3573689776748723,
        ],
        [
            [
                0.11359711416469205,
                0.008368645889343433,
                -0.002096841367679232,
            ],
            [
                0.13746136282253546,
                -0.0011091313138744223,
                -0.00616721216727776,
            ],
            [
                -0.00035654835578324134,
                -0.029766325702496797,
                0.003275564915978288,
            ],
            [
                -0.006285663539163391,
                -0.06973410595885791,
                -0.006163774866638172,
            ],
        ],
    );
    let m = Maneuver {
        duration: 0.9035756415874803,
        start: Vector4::new(
            0.2861541645668772,
            -0.2974942644185554,
            -0.01539526799999741,
            0.4086153254079093,
        ),
        end: Vector4::new(
            -0.046704999627686074,
            0.02071529272722539,
            -0.024177437607701736,
            0.6692311193495348,
        ),
        start_rates: Vector3::new(
            -0.0007590277590772607,
            0.012858798295256617,
            -0.032689045499268016,
        ),
        end_rates: Vector3::new(
            9.716778366110008e-5,
            0.006473781681090996,
            0.02275554070288202,
        ),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    (dev, m)
}

/// A run stopped with a constraint violated says which constraint, where and by how much.
#[test]
fn a_stopped_run_names_the_constraint_it_violates() {
    let dev = Device::paper_laptop();
    let m = Maneuver::paper_reversed();
    let opts = PlanOptions {
        max_iterations: 3,
        retry_degree: false,
        ..PlanOptions::default()
    };
    match planner::plan(&dev, &m, &Limits::default(), &opts) {
        Err(
            e @ PlanError::NotConverged {
                violation,
                constraint,
                ..
            },
        ) => {
            let msg = e.to_string();
            assert!(violation > 0.0, "{msg}");
            assert_eq!(constraint, Some(Violated::FlatMargin), "{msg}");
            assert!(
                msg.contains("(the worst: f13_dot = ")
                    && msg.contains("short of the 10 % back-off"),
                "{msg}"
            );
        }
        other => panic!("expected NotConverged with a constraint violated, got {other:?}"),
    }
}

/// A layout of the stress example (`examples/planner_stress.rs`): the paper laptop's bodies
/// (base, rotor 1, rotor 2, hinge) with the masses and centres of mass given.
fn moved_layout(mass: [f64; 4], com: [[f64; 3]; 4]) -> Device {
    use flatfall::Body;
    Device::new(
        Body::cuboid(mass[0], [0.32, 0.22, 0.012], com[0]),
        Body::cylinder(mass[1], 0.12, 0.006, com[1]),
        Body::cylinder(mass[2], 0.012, 0.06, com[2]),
        Body::cylinder(mass[3], 0.22, 0.006, com[3]),
    )
    .unwrap()
}

/// Sweep case 120 of `examples/planner_stress.rs` (seed 20261212): a moved layout whose end
/// posture lies close to D = 0, so that f13 changes by 1.3 rad/rad.
fn case_120() -> (Device, Maneuver) {
    let dev = moved_layout(
        [
            0.6603418454521046,
            0.17137721370179465,
            0.07896212951535107,
            0.2602413243502087,
        ],
        [
            [
                0.14192038820598657,
                -0.0024992741556993277,
                -0.003103165937938068,
            ],
            [
                0.17155868101617866,
                -0.0014422881486983383,
                0.008010937843694417,
            ],
            [
                -0.025377774216140733,
                0.026410064412027028,
                -0.0020446732388895075,
            ],
            [
                -0.014813183315072243,
                -0.03265503540592886,
                0.0017021922034103423,
            ],
        ],
    );
    let m = Maneuver {
        duration: 0.8703208927409923,
        start: Vector4::new(
            0.5526415247769051,
            -0.2780600504172338,
            0.31897441860244913,
            0.381183543084292,
        ),
        end: Vector4::new(
            -0.03889598288292142,
            0.028017974580519224,
            -0.04930261734540829,
            0.1881121451771568,
        ),
        start_rates: Vector3::new(
            0.012228130650837978,
            -0.04352117200677761,
            -0.004787293414754298,
        ),
        end_rates: Vector3::new(
            0.004422346259509024,
            -0.009761802196266503,
            -0.045579151568746194,
        ),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    (dev, m)
}

/// A maneuver that a fifth of the ḟ13 margin `margin` plans, as its error said: it plans
/// there and lands.
fn assert_plans_at_a_fifth_of_the_margin(dev: &Device, m: &Maneuver, margin: f64) {
    let relaxed = Limits {
        flat_margin: margin / 5.0,
        ..Limits::default()
    };
    let p = planner::plan(dev, m, &relaxed, &monotone()).expect("a fifth of the margin plans");
    assert_verified(dev, &p);
}

/// The ḟ13 margin stops case 120 (ḟ13 keeps its sign but reaches 15 % of the margin): the
/// error names it and says that a fifth of the margin plans, which it does, and lands.
#[test]
fn a_margin_that_stops_a_plan_is_named_with_one_that_plans() {
    let (dev, m) = case_120();
    let opts = monotone();
    match planner::plan(&dev, &m, &Limits::default(), &opts) {
        Err(
            e @ PlanError::NotConverged {
                constraint: Some(Violated::FlatMargin),
                ..
            },
        ) => {
            let PlanError::NotConverged { attempts, .. } = &e else {
                unreachable!()
            };
            assert!(
                attempts.iter().any(|a| matches!(
                    a,
                    Attempt::RelaxedMargin { flat_margin, relax, min_abs_f13_dot: Some(v) }
                        if *flat_margin == 0.05 && *relax == 5.0 && *v > 0.0
                )),
                "{attempts:?}"
            );
            let msg = e.to_string();
            assert!(
                msg.contains("the f13_dot margin requires")
                    && msg.contains(
                        "with Limits.flat_margin = 0.05 (a fifth) the planner finds a verified plan"
                    ),
                "{msg}"
            );
        }
        other => panic!("expected NotConverged on the f13_dot margin, got {other:?}"),
    }
    assert_plans_at_a_fifth_of_the_margin(&dev, &m, 0.25);
}

/// Case 142 of `examples/planner_stress.rs` with seed 42: a moved layout whose run meets ψf
/// but stops at the iteration limit with θ3 far out of its range.
fn case_142_seed_42() -> (Device, Maneuver) {
    let dev = moved_layout(
        [
            0.6720357314080103,
            0.21802033344865768,
            0.08888364313810573,
            0.2468964278370959,
        ],
        [
            [
                0.13078699769838803,
                -0.008836477751787357,
                -6.457820872801667e-6,
            ],
            [
                0.19460893478043412,
                0.006975792368984032,
                0.0007688801442716393,
            ],
            [
                -0.028963981203416384,
                0.02978848713185727,
                -0.006730103489721164,
            ],
            [
                0.009597467757687824,
                -0.03888243664222771,
                0.002295912223514971,
            ],
        ],
    );
    let m = Maneuver {
        duration: 0.6807696035771353,
        start: Vector4::new(
            0.09020426916592374,
            0.2000978473781737,
            -0.028038608907163167,
            0.211141109432582,
        ),
        end: Vector4::new(
            0.019761731904661257,
            0.01827240416712397,
            -0.025419078765004273,
            0.8485587297293036,
        ),
        start_rates: Vector3::new(
            -0.0018219112789015154,
            0.03902137358662446,
            -0.04191636390248359,
        ),
        end_rates: Vector3::new(
            0.006940503559406774,
            0.020749362704308248,
            -0.0124809827731409,
        ),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    (dev, m)
}

/// The ḟ13 margin can hold a run up while another constraint is the worst at its last
/// iterate: under flat_margin 0.6 case 142 of seed 42 meets ψf but stops with ḟ13 of the
/// wrong sign somewhere; the error says that a fifth of the margin (0.12) plans, which it
/// does, and lands. (Under the default margin it plans; it once stopped there with θ3 out of
/// range, before the end term of the margin was capped at the middle's.)
#[test]
fn a_margin_behind_another_constraint_is_found() {
    let (dev, m) = case_142_seed_42();
    let opts = monotone();
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    assert_verified(&dev, &p);
    let strict = Limits {
        flat_margin: 0.6,
        ..Limits::default()
    };
    match planner::plan(&dev, &m, &strict, &opts) {
        Err(
            e @ PlanError::NotConverged {
                constraint: Some(kind),
                psi_error,
                ..
            },
        ) => {
            assert_ne!(kind, Violated::FlatMargin, "{e}");
            assert!(psi_error.abs() < 1e-3, "{e}");
            let msg = e.to_string();
            assert!(
                msg.contains(
                    "with Limits.flat_margin = 0.12 (a fifth) the planner finds a verified plan"
                ),
                "{msg}"
            );
        }
        other => panic!("expected NotConverged with psi met, got {other:?}"),
    }
    assert_plans_at_a_fifth_of_the_margin(&dev, &m, 0.6);
}

/// Case 222 of `examples/planner_stress.rs` with seed 7: a moved layout whose landing takes a
/// tumble (|θ| ≥ 80.1° on every path).
fn case_222_seed_7() -> (Device, Maneuver) {
    let dev = moved_layout(
        [
            0.7625155984111172,
            0.2486341180329933,
            0.08710980812327261,
            0.3517061446968753,
        ],
        [
            [
                0.1531380620566495,
                -0.007588347747710316,
                0.003017946917376218,
            ],
            [
                0.1432908518521585,
                -0.01687849120595721,
                0.007657111034339874,
            ],
            [
                0.004160574353304275,
                -0.026380545669380924,
                -0.002906966874507066,
            ],
            [
                0.01736712442217526,
                -0.06418811624361141,
                0.0038862143290707193,
            ],
        ],
    );
    let m = Maneuver {
        duration: 0.5547511578537268,
        start: Vector4::new(
            -0.4197062719508108,
            -0.40810331871432676,
            0.029154033288550048,
            0.3754476958304903,
        ),
        end: Vector4::new(
            -0.024522634709077243,
            0.006650224300181031,
            0.02042628964661568,
            0.5638940428133314,
        ),
        start_rates: Vector3::new(
            0.011161268871910908,
            0.03109773047151957,
            0.003591091932125999,
        ),
        end_rates: Vector3::new(
            -0.00015582397218973643,
            0.038718616823289476,
            0.009022807571802419,
        ),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    (dev, m)
}

/// In the sphere family at degree 8 the SCP converges on case 222 (seed 7) to a tumble whose
/// ψ̇ 64 quadrature panels did not resolve: the planner refused that plan (its rotor speeds
/// integrated through eq. 6 would have missed ψf by 4.1°). On the sphere family's 128 panels
/// the same tumble is resolved: it plans, and lands through eq. (6). (The refusal itself is
/// tested on a path next to the pole in the planner's unit tests.)
#[test]
fn a_tumble_the_psi_quadrature_once_missed_plans_and_lands() {
    let (dev, m) = case_222_seed_7();
    let opts = PlanOptions {
        family: Family::Sphere,
        degree: 8,
        retry_degree: false,
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    assert_verified(&dev, &p);
}

/// The maxon EC 13 (13 mm, brushless, 6 W, 12 V winding) on all three actuators: no-load
/// speed 27,000 rpm and stall torque 8.47 mN m, from its data sheet.
fn ec13() -> flatfall::ActuatorLimits {
    let rpm = 27_000.0 * std::f64::consts::TAU / 60.0;
    flatfall::ActuatorLimits {
        max_speed: [Some(rpm); 3],
        max_torque: [Some(8.47e-3); 3],
        max_accel: [None; 3],
    }
}

fn laptop_from_rest(duration: f64) -> Maneuver {
    Maneuver::from_rest(
        duration,
        Vector4::new(deg(25.0), deg(-20.0), deg(15.0), deg(30.0)),
        Vector4::new(0.0, 0.0, 0.0, deg(15.0)),
    )
}

/// Peak |acceleration| per actuator on a dense grid, by central differences of the plan's
/// speeds (an independent route from the planner's stencil: another step, other points).
fn dense_peak_accels(plan: &Plan) -> [f64; 3] {
    let n = 4000;
    let t_f = plan.duration();
    let h = t_f / n as f64;
    let w = |t: f64| plan.eval(t.clamp(0.0, t_f)).unwrap().rotor_speeds;
    let mut peak = [0.0f64; 3];
    for k in 1..n {
        let t = k as f64 * h;
        let a = (w(t + 0.5 * h) - w(t - 0.5 * h)) / h;
        for i in 0..3 {
            peak[i] = peak[i].max(a[i].abs());
        }
    }
    peak
}

/// Torque limits bind: a plan under them reshapes its path so that every actuator's
/// acceleration stays within torque / J, checked on a dense grid independently.
#[test]
fn a_plan_meets_the_motors_torque_limits() {
    let dev = Device::paper_laptop().with_actuators(ec13()).unwrap();
    let lim = dev.accel_limits();
    assert!((lim[1].unwrap() - 8.47e-3 / 1.8e-4).abs() < 1e-9);
    let m = laptop_from_rest(12.0);
    let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap();
    assert_verified(&dev, &p);
    let peaks = dense_peak_accels(&p);
    for i in 0..3 {
        let l = lim[i].unwrap();
        assert!(
            peaks[i] <= l * (1.0 + 1e-6),
            "actuator {i}: {} > {l}",
            peaks[i]
        );
        assert!(
            (peaks[i] - p.report.peak_accels[i]).abs() <= 1e-3 * l,
            "{peaks:?}"
        );
    }
    // The same path without limits needs far more of rotor 2 than its motor gives.
    let free = planner::plan(
        &Device::paper_laptop(),
        &m,
        &Limits::default(),
        &PlanOptions::default(),
    )
    .unwrap();
    assert!(free.report.peak_accels[1] > lim[1].unwrap());
    assert_eq!(p.limits.accel, lim);
}

/// A drop too short for the motors is refused with what each actuator needs and has, and
/// the shortest fall found, which plans (checked here again) and meets the limits.
#[test]
fn motor_limits_refuse_with_the_shortest_fall() {
    let dev = Device::paper_laptop().with_actuators(ec13()).unwrap();
    let m = laptop_from_rest(Maneuver::duration_for_drop(1.5));
    let e = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap_err();
    assert_eq!(e.condition(), "actuator_limits");
    let PlanError::ActuatorLimits(r) = &e else {
        panic!("{e:?}")
    };
    let text = e.to_string();
    for part in [
        "rotor 2 needs",
        "it has 2827.4 rad/s (27000 rpm)",
        "8.470e-3 N m",
        "drop height",
    ] {
        assert!(text.contains(part), "{part:?} not in {text}");
    }
    assert!(r.factor > 1.0 && r.min_duration > m.duration);
    assert!(r.failed_below < r.min_duration);
    let confirmed = r.confirmed.as_ref().expect("a plan at the shortest fall");
    assert!((confirmed.duration() - r.min_duration).abs() < 1e-12);
    let again = plans_at_the_shortest_fall(&dev, &m, r);
    for i in 0..3 {
        assert!(again.report.peak_speeds[i] <= dev.actuators().max_speed[i].unwrap());
    }
    // The drop height is the fall's.
    assert!((r.min_drop_height - Maneuver::drop_for_duration(r.min_duration)).abs() < 1e-9);
}

/// Table I reversed under torque limits of 10, 10 and 50 mN m: the first run stops on an
/// acceleration row with ψf missed. The refusal says what the motors need, and the shortest
/// fall it found plans under the same limits (checked again here).
#[test]
fn table_one_under_torque_limits_is_refused_with_the_shortest_fall() {
    let dev = Device::paper_laptop()
        .with_actuators(flatfall::ActuatorLimits {
            max_torque: [Some(10e-3), Some(10e-3), Some(50e-3)],
            ..flatfall::ActuatorLimits::NONE
        })
        .unwrap();
    let m = Maneuver::paper_reversed();
    let e = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default()).unwrap_err();
    let PlanError::ActuatorLimits(r) = &e else {
        panic!("{e:?}")
    };
    assert!(r.factor > 1.0, "{r:?}");
    assert!(m.duration <= r.failed_below && r.failed_below < r.min_duration);
    plans_at_the_shortest_fall(&dev, &m, r);
}

/// `m` planned again at the shortest fall the refusal `r` reports: it plans, passes the
/// independent check, and its accelerations (on a dense grid) are within the motors'.
fn plans_at_the_shortest_fall(dev: &Device, m: &Maneuver, r: &planner::ActuatorReport) -> Plan {
    let again = planner::plan(
        dev,
        &m.with_duration(r.min_duration),
        &Limits::default(),
        &PlanOptions::default(),
    )
    .unwrap();
    assert_verified(dev, &again);
    let lim = dev.accel_limits();
    let peaks = dense_peak_accels(&again);
    for i in 0..3 {
        assert!(peaks[i] <= lim[i].unwrap() * (1.0 + 1e-6), "{peaks:?}");
    }
    again
}

#[test]
fn actuator_limits_are_validated() {
    let bad = flatfall::ActuatorLimits {
        max_torque: [Some(0.0), None, None],
        ..flatfall::ActuatorLimits::NONE
    };
    let e = Device::paper_laptop().with_actuators(bad).unwrap_err();
    assert!(e.to_string().contains("max_torque"), "{e}");
    let l = Limits {
        accel: [None, Some(f64::NAN), None],
        ..Limits::default()
    };
    let e = l.validate().unwrap_err();
    assert!(e.to_string().contains("rotor 2 acceleration limit"), "{e}");
}

/// A replan from a measured ψ many turns away (a tumble winds ψ by tens of radians) plans
/// the same posture change as from ψ modulo a turn: whole turns do not look like degrees.
#[test]
fn a_replan_far_in_psi_is_the_same_posture_change() {
    let (dev, lim, opts, p) = table_one();
    let m = tail_of(&p, 0.2, Vector4::new(0.2, -0.2, 0.2, 0.1).map(deg));
    let near = planner::replan(&dev, &m, &lim, &opts, &p.trajectory, 0.2).unwrap();
    let turns = 7.0 * std::f64::consts::TAU;
    let mut far_m = m;
    far_m.start[0] += turns;
    let far = planner::replan(&dev, &far_m, &lim, &opts, &p.trajectory, 0.2).unwrap();
    assert_eq!(far.maneuver, far_m);
    for k in 0..=20 {
        let t = far.duration() * k as f64 / 20.0;
        let (a, b) = (near.eval(t).unwrap(), far.eval(t).unwrap());
        assert!((b.posture[0] - a.posture[0] - turns).abs() < 1e-6, "t {t}");
        // (The start differs by the rounding of 7 turns, which the SCP path feels.)
        assert!((b.posture - a.posture).rows(1, 3).abs().max() < 1e-6);
    }
}

/// The pre-check refuses what no path and no fall length can change at an end: the lid on an
/// end of its range moving out of it, and an actuator speed that the boundary rates fix
/// (H = 0) beyond its limit — at once, as typed refusals with their numbers, instead of the
/// SCP's failure after seconds of fallbacks.
#[test]
fn boundary_rates_that_leave_the_range_or_break_a_speed_limit_are_refused_at_once() {
    let dev = Device::paper_laptop();
    let opts = PlanOptions::default();
    let refusal = |m: &Maneuver, lim: &Limits| match planner::plan(&dev, m, lim, &opts) {
        Err(PlanError::Infeasible(r)) => *r,
        other => panic!("expected a refusal, got {other:?}"),
    };
    let rest = Maneuver::from_rest(
        0.6,
        Vector4::new(deg(25.0), deg(10.0), deg(5.0), 0.0),
        Vector4::new(0.0, 0.0, 0.0, deg(90.0)),
    );
    // Released closed (θ3 = 0 at the range's lower end) and closing further.
    let mut closing = rest;
    closing.start_rates[2] = -0.01;
    match refusal(&closing, &Limits::default()) {
        Refusal::Theta3Leaving {
            end: End::Start,
            rate,
            ..
        } => assert_eq!(rate, -0.01),
        other => panic!("{other:?}"),
    }
    // Landing fully open (90°, the upper end) while still closing: it came from above.
    let mut from_above = rest;
    from_above.end_rates[2] = -0.01;
    let r = refusal(&from_above, &Limits::default());
    assert!(
        matches!(r, Refusal::Theta3Leaving { end: End::End, .. }),
        "{r:?}"
    );
    assert_eq!(r.condition(), Condition::Theta3Range);
    assert!(
        r.to_string().contains("arrives from outside the range"),
        "{r}"
    );
    assert!(r.to_string().contains("(theta3_dot >= 0)"), "{r}");
    // Moving into the range from its ends is fine.
    let mut inward = rest;
    inward.start_rates[2] = 0.01;
    inward.end_rates[2] = 0.01;
    assert!(planner::check(&dev, &inward, &Limits::default()).is_ok());

    // The hinge released at 2 rad/s under a 1 rad/s hinge limit.
    let mut m = Maneuver::paper_reversed();
    m.start_rates[2] = 2.0;
    let lim = Limits {
        speed: [None, None, Some(1.0)],
        ..Limits::default()
    };
    match refusal(&m, &lim) {
        Refusal::BoundarySpeed {
            end: End::Start,
            actuator: 2,
            speed,
            limit,
            ..
        } => assert_eq!((speed, limit), (2.0, 1.0)),
        other => panic!("{other:?}"),
    }
    // Rotor 1's speed at the start, by the public map from rates to rotor speeds: half of it
    // as the limit is refused with that speed, twice the larger end's is not refused.
    let m = Maneuver::paper_reversed();
    let at_start = dev
        .rotor_speeds(m.start[1], m.start[2], &m.start_rates)
        .unwrap()[0];
    let half = Limits {
        speed: [Some(0.5 * at_start.abs()), None, None],
        ..Limits::default()
    };
    match refusal(&m, &half) {
        Refusal::BoundarySpeed {
            actuator: 0, speed, ..
        } => assert!((speed - at_start).abs() <= 1e-12 * at_start.abs()),
        other => panic!("{other:?}"),
    }
    let at_end = dev.rotor_speeds(m.end[1], m.end[2], &m.end_rates).unwrap()[0];
    let twice = Limits {
        speed: [Some(2.0 * at_start.abs().max(at_end.abs())), None, None],
        ..Limits::default()
    };
    assert!(planner::check(&dev, &m, &twice).is_ok());
    // The device's own motor limit counts as a speed limit.
    let slow = dev.with_actuators(flatfall::ActuatorLimits {
        max_speed: [Some(0.5 * at_start.abs()), None, None],
        ..flatfall::ActuatorLimits::NONE
    });
    let e = planner::plan(&slow.unwrap(), &m, &Limits::default(), &opts).unwrap_err();
    assert_eq!(e.condition(), "boundary_speed", "{e}");
    // So do the speed analyses: no fall length is claimed.
    let e = planner::speed_limit_analysis(&dev, &m, &half, &opts).unwrap_err();
    assert_eq!(e.condition(), "boundary_speed", "{e}");
    let e = planner::speed_limit_analysis(&dev, &m, &Limits::default(), &opts).unwrap_err();
    assert!(
        e.to_string()
            .contains("speed_limit_analysis needs at least one speed limit"),
        "{e}"
    );
}

/// An acceleration limit holds at the ends too, where the accelerations of a plan often peak:
/// by second-order one-sided differences of the plan's own rotor speeds at t = 0 and t = T
/// (independent of the planner's stencils), the hinge stays within its 1 rad/s² and the
/// report's peak is the largest of them to 1e-4.
#[test]
fn an_acceleration_limit_holds_at_the_ends_of_the_fall() {
    let dev = Device::paper_laptop();
    let m = Maneuver {
        duration: 0.8,
        start: Vector4::new(0.3, 0.2, 0.2, deg(10.0)),
        end: Vector4::new(0.0, 0.0, 0.0, deg(10.0)),
        start_rates: Vector3::zeros(),
        end_rates: Vector3::zeros(),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    let lim = Limits {
        accel: [None, None, Some(1.0)],
        ..Limits::default()
    };
    let p = planner::plan(&dev, &m, &lim, &PlanOptions::default()).unwrap();
    let w = |t: f64| p.eval(t).unwrap().rotor_speeds[2];
    let h = 1e-5;
    let at_start = ((-3.0 * w(0.0) + 4.0 * w(h) - w(2.0 * h)) / (2.0 * h)).abs();
    let t = m.duration;
    let at_end = ((3.0 * w(t) - 4.0 * w(t - h) + w(t - 2.0 * h)) / (2.0 * h)).abs();
    let interior = (1..4000)
        .map(|k| {
            let t = m.duration * k as f64 / 4000.0;
            ((w(t + h) - w(t - h)) / (2.0 * h)).abs()
        })
        .fold(0.0f64, f64::max);
    let peak = at_start.max(at_end).max(interior);
    assert!(
        peak <= 1.0 + 1e-6,
        "hinge acceleration {peak} (ends {at_start}, {at_end})"
    );
    assert!(
        (p.report.peak_accels[2] - peak).abs() <= 1e-4 * peak,
        "report {} against {peak}",
        p.report.peak_accels[2]
    );
}

/// Case 27 of `examples/planner_stress.rs -- 100 1224 --rest`: a drop from rest whose
/// optimum the SCP's ψ(tf) on its 16 quadrature panels does not resolve (it differed from the
/// plan's 64-panel ψ by 1e-2°, and the plan was refused). The SCP resumes on the plan's own
/// panels and the plan lands where it says.
#[test]
fn a_path_the_coarse_psi_rule_misses_is_finished_on_the_plans_panels() {
    let dev = moved_layout(
        [
            0.7352997207147762,
            0.18818644165333168,
            0.07770906740040029,
            0.2269460595933511,
        ],
        [
            [
                0.15135997058013034,
                -0.011899365747666453,
                0.0016860028879223795,
            ],
            [
                0.1442362910882869,
                0.010182830514247555,
                0.0005406816059980481,
            ],
            [
                -0.022296844622890184,
                0.015390606804934273,
                0.008967313339567252,
            ],
            [
                -0.014404925422668465,
                -0.031044938054883568,
                0.0004352789194451128,
            ],
        ],
    );
    let m = Maneuver {
        duration: 0.8025095020882275,
        start: Vector4::new(
            -0.553313126136923,
            0.1715509259318051,
            -0.336783673675889,
            0.1486104484390855,
        ),
        end: Vector4::new(
            0.028278923938801603,
            0.028329644880813427,
            -0.031319632760546764,
            0.48121287966924947,
        ),
        start_rates: Vector3::zeros(),
        end_rates: Vector3::zeros(),
        start_accels: Vector2::zeros(),
        end_accels: Vector2::zeros(),
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &PlanOptions::default())
        .expect("plans on the finer panels");
    assert_verified(&dev, &p);
    assert!(
        p.report.end_error[0].abs() < 1e-5,
        "{:?}",
        p.report.end_error
    );
}
