//! Plan Table I (rates reversed) on the paper laptop and fly it on an RK4 plant at 1 kHz — the
//! README's Rust example: the paper's PD on the model itself, then the adaptive loop on a
//! device the model gets wrong (the lid 5 % heavier, servo lags of 2–4 ms, a noisy gyro).
//!
//! Run: `cargo run --release --example plan_and_track`

use flatfall::adaptive::{simulate_adaptive, AdaptiveConfig};
use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
use flatfall::replan::PlanReference;
use flatfall::sensors::SensorModel;
use flatfall::{Actuator, Body, Controller, ControllerConfig, Device, Plant, PlantState};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dev = Device::paper_laptop();
    let plan = planner::plan(
        &dev,
        &Maneuver::paper_reversed(),
        &Limits::default(),
        &PlanOptions::default(),
    )?;
    let r = &plan.report;
    println!(
        "plan: {} in {:.1} ms, peak speeds {:.1}, {:.1}, {:.2} rad/s",
        r.status,
        r.solve_seconds * 1e3,
        r.peak_speeds[0],
        r.peak_speeds[1],
        r.peak_speeds[2]
    );

    // The paper's PD (eq. 17-18), the embedded loop: no allocation, no_std.
    let reference = PlanReference {
        trajectory: plan.trajectory,
        t0: 0.0,
    };
    let mut ctrl = Controller::new(dev, reference, ControllerConfig::default(), 0.0)?;
    let (plant, mut x) = (Plant::new(dev), PlantState::at_rest(plan.maneuver.start));
    for k in 0..800 {
        let cmd = ctrl.step(k as f64 * 1e-3, &x.posture)?;
        x = plant.step(&x, &cmd.rotor_speeds, 1e-3)?;
    }
    let e = (x.posture - plan.maneuver.end).map(f64::to_degrees);
    println!(
        "paper's PD, the model itself, zero initial error: landing error (psi, theta, phi, \
         theta3) = ({:.2e}, {:.2e}, {:.2e}, {:.2e}) deg (theta3 is corrected only through \
         lambda3 = -f13_dot, which is small near the ends)",
        e[0], e[1], e[2], e[3]
    );

    // The adaptive loop on a device the model gets wrong.
    let b = *dev.bodies();
    let lid = Body {
        mass: 1.05 * b[3].mass,
        ..b[3]
    };
    let servos = [2e-3, 3e-3, 4e-3].map(|tau| Actuator {
        time_constant: tau,
        limit: None,
    });
    let truth = Plant::with_actuators(Device::new(b[0], b[1], b[2], lid)?, servos)?;
    let sensors = SensorModel {
        gyro_noise: 3e-3,
        speed_resolution: 0.1,
        ..SensorModel::default()
    };
    let run = simulate_adaptive(
        &dev,
        &plan,
        &truth,
        PlantState::at_rest(plan.maneuver.start),
        ControllerConfig::default(),
        &AdaptiveConfig::default(),
        &sensors,
        0,
        1,
    )?;
    let last = run
        .simulation
        .record
        .posture
        .last()
        .expect("a run has samples");
    let e = (nalgebra::Vector4::from(*last) - plan.maneuver.end).map(f64::to_degrees);
    println!(
        "adaptive loop, lid 5 % heavier, lags 2-4 ms: landing error = ({:.2e}, {:.2e}, {:.2e}, \
         {:.2e}) deg; K identified to {:.1e}, lags {:.2?} ms",
        e[0],
        e[1],
        e[2],
        e[3],
        run.k_error,
        run.time_constants.map(|t| t * 1e3)
    );
    Ok(())
}
