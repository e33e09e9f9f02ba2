//! Plan Table I (rates reversed) on the paper laptop and track it with the paper's PD on an
//! RK4 plant at 1 kHz — the README's Rust example.
//!
//! Run: `cargo run --release --example plan_and_track`

use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
use flatfall::replan::PlanReference;
use flatfall::{Controller, ControllerConfig, Device, Plant, PlantState};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dev = Device::paper_laptop();
    let plan = planner::plan(
        &dev,
        &Maneuver::paper_reversed(),
        &Limits::default(),
        &PlanOptions::default(),
    )?;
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
    let r = &plan.report;
    println!(
        "plan: {} in {:.1} ms, peak speeds {:.1}, {:.1}, {:.2} rad/s",
        r.status,
        r.solve_seconds * 1e3,
        r.peak_speeds[0],
        r.peak_speeds[1],
        r.peak_speeds[2]
    );
    let e = (x.posture - plan.maneuver.end).map(f64::to_degrees);
    println!(
        "PD from zero error, 1 kHz: landing error (psi, theta, phi, theta3) = ({:.2e}, {:.2e}, {:.2e}, {:.2e}) deg",
        e[0], e[1], e[2], e[3]
    );
    Ok(())
}
