//! Replanning vs the paper's PD on Table I (rates reversed) with the paper's kind of initial
//! errors.

mod common;

use flatfall::replan::{simulate_replanning, PlanReference, ReplanConfig};
use flatfall::{simulate, Controller, ControllerConfig, Plant, PlantState, SimOptions};
use nalgebra::Vector4;

fn deg(v: [f64; 4]) -> Vector4<f64> {
    Vector4::from(v.map(f64::to_radians))
}

#[test]
fn replanning_lands_where_the_paper_pd_cannot() {
    let (dev, plan) = common::paper_plan();
    let plant = Plant::new(dev);
    let err = deg([2.0, -2.0, 2.0, 1.0]);
    let start = PlantState::at_rest(plan.maneuver.start + err);
    let end = plan.maneuver.end;

    // The paper's PD on the original plan.
    let reference = PlanReference {
        trajectory: plan.trajectory,
        t0: 0.0,
    };
    let mut pd = Controller::new(dev, reference, ControllerConfig::default(), 0.0).unwrap();
    let run = simulate(
        &mut pd,
        &plant,
        start,
        &SimOptions::new(0.0, plan.duration()),
    )
    .unwrap();
    let s = &run.summary;
    let q = Vector4::from(*run.record.posture.last().unwrap());
    println!(
        "paper PD: final error {:?} deg, theta3 range {:.1}..{:.1} deg, peak speeds {:?}, stopped {:?}",
        (q - end).map(f64::to_degrees).as_slice(),
        s.theta3_range[0].to_degrees(),
        s.theta3_range[1].to_degrees(),
        s.peak_speeds,
        run.stopped
    );

    // The paper's PD corrects ψ through λ3 = −ḟ13 and takes θ3 far outside its range.
    assert!(
        s.theta3_range[1] > std::f64::consts::FRAC_PI_2,
        "PD theta3 range {:?}",
        s.theta3_range
    );

    // Replanning.
    let config = ControllerConfig {
        hinge_feedforward: true,
        ..ControllerConfig::default()
    };
    let r = simulate_replanning(
        &dev,
        &plan,
        &plant,
        start,
        config,
        &ReplanConfig::default(),
        1,
        None,
    )
    .unwrap();
    let s = &r.simulation.summary;
    let q = Vector4::from(*r.simulation.record.posture.last().unwrap());
    let mut e = q - end;
    e[0] -= (e[0] / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    println!(
        "replanning: final error {:?} deg, theta3 range {:.3}..{:.3} deg, peak speeds {:?}, {} replans ({} failed), solve {:?} s",
        e.map(f64::to_degrees).as_slice(),
        s.theta3_range[0].to_degrees(),
        s.theta3_range[1].to_degrees(),
        s.peak_speeds,
        r.replans.times.len(),
        r.replans.failures.len(),
        r.replans.solve_seconds
    );
    for f in &r.replans.failures {
        println!("  replan failure at {:.3}: {}", f.0, f.1);
    }
    assert!(r.simulation.stopped.is_none());
    assert!(e.abs().max().to_degrees() < 0.1, "final error {e}");
    assert!(s.theta3_range[0] >= 0.0 && s.theta3_range[1] <= std::f64::consts::FRAC_PI_2);
}

/// From zero initial error on Table I reversed: the paper's PD (θ3 through λ3 = −ḟ13, which
/// is 1e-6–1e-2 1/s along this plan) cannot hold θ3, while the replanning controller's
/// tracker (PD on θ, φ and the plan's own hinge rate) follows the plan without any replan:
/// θ, φ within 1e-4° at 1 kHz, every angle within 1e-3° at 2 kHz, errors falling as T².
#[test]
fn zero_error_on_table_one_paper_pd_vs_hinge_feedforward() {
    let (dev, plan) = common::paper_plan();
    let run = |hinge_feedforward: bool, sample_time: f64| {
        let config = ControllerConfig {
            hinge_feedforward,
            sample_time,
            ..ControllerConfig::default()
        };
        let reference = PlanReference {
            trajectory: plan.trajectory,
            t0: 0.0,
        };
        let mut c = Controller::new(dev, reference, config, 0.0).unwrap();
        let sim = simulate(
            &mut c,
            &Plant::new(dev),
            PlantState::at_rest(plan.maneuver.start),
            &SimOptions::new(0.0, plan.duration()),
        )
        .unwrap();
        let q = Vector4::from(*sim.record.posture.last().unwrap());
        (q - plan.maneuver.end).map(f64::to_degrees)
    };
    let pd = run(false, 1e-3);
    let ff1 = run(true, 1e-3);
    let ff2 = run(true, 5e-4);
    println!("zero error, final error (deg): paper PD 1 kHz {pd:?}; feed-forward 1 kHz {ff1:?}, 2 kHz {ff2:?}");
    assert!(pd[3].abs() > 1.0, "the paper PD's theta3 {pd:?}");
    assert!(ff1[1].abs() < 1e-4 && ff1[2].abs() < 1e-4, "{ff1:?}");
    assert!(ff1.abs().max() < 2e-3, "{ff1:?}");
    assert!(ff2.abs().max() < 1e-3, "{ff2:?}");
    // Second order in T: halving the sample time divides the ψ and θ3 errors by about 4.
    for k in [0, 3] {
        let ratio = ff1[k].abs() / ff2[k].abs();
        assert!((3.0..5.5).contains(&ratio), "angle {k}: ratio {ratio}");
    }
}
