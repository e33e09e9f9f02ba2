//! Size the paper laptop's rotors so that every speed stays within 60 rad/s for Table I
//! (rates reversed) in 0.8 s, θ3 in (0°, 90°).
//!
//! Method: a rotor's speed is its share of the base's angular momentum divided by its axial
//! inertia (θ̇1 = −(A ω0)·x0 / J1, θ̇2 = −(A ω0)·z0 / J2), so a peak scales roughly as 1/J.
//! Starting from the paper's rotors, plan with the peak objective, then scale each rotor's
//! radius by √(peak / target) (J = m r²/2 at fixed mass) and repeat until both peaks are
//! under the target. A changes with the rotors, so the fixed point needs a few rounds.
//!
//! Run: `cargo run --release --example size_rotors`

use flatfall::planner::{self, Limits, Maneuver, Objective, PlanOptions};
use flatfall::{Body, Device};

fn device(r1: f64, r2: f64) -> Device {
    Device::new(
        Body::cuboid(0.8, [0.32, 0.22, 0.012], [0.16, 0.0, 0.0]),
        Body::cylinder(0.2, 0.12, r1, [0.16, 0.0, 0.0]),
        Body::cylinder(0.1, 0.012, r2, [0.0, 0.0, 0.0]),
        Body::cylinder(0.3, 0.22, 0.006, [0.0, -0.05, 0.0]),
    )
    .expect("valid device")
}

fn main() {
    let m = Maneuver::paper_reversed();
    let limit = 60.0;
    // Aim 5 % under the limit so that the energy-optimal plan with the limit has room.
    let target = 0.95 * limit;
    let opts = PlanOptions {
        objective: Objective::Peak,
        ..PlanOptions::default()
    };
    let (mut r1, mut r2) = (0.006, 0.06);
    for round in 1..=12 {
        let dev = device(r1, r2);
        let p = planner::plan(&dev, &m, &Limits::default(), &opts).expect("plans without limits");
        let [w1, w2, w3] = p.report.peak_speeds;
        println!(
            "round {round}: r1 = {r1:.5} m (J1 = {:.4e}), r2 = {r2:.5} m (J2 = {:.4e}): peaks {w1:.2}, {w2:.2}, {w3:.3} rad/s",
            dev.axial_inertias()[0],
            dev.axial_inertias()[1]
        );
        if w1 <= target && w2 <= target {
            let lim = Limits::default().with_rotor_speed(limit);
            let lim = Limits {
                speed: [Some(limit), Some(limit), Some(limit)],
                ..lim
            };
            let q = planner::plan(&dev, &m, &lim, &PlanOptions::default()).expect("limits hold");
            let [v1, v2, v3] = q.report.peak_speeds;
            println!(
                "energy-optimal plan under 60 rad/s on every actuator: peaks {v1:.2}, {v2:.2}, {v3:.3} rad/s, theta3 {:.2}..{:.2} deg",
                q.report.theta3_range.0.to_degrees(),
                q.report.theta3_range.1.to_degrees()
            );
            println!("sized rotors: rotor 1 radius {r1:.4} m, rotor 2 radius {r2:.4} m");
            return;
        }
        r1 *= (w1 / target).max(0.5).sqrt();
        r2 *= (w2 / target).max(0.5).sqrt();
    }
    println!("no sizing found in 12 rounds");
}
