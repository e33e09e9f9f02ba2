//! Landing statistics of the three closed loops side by side: the paper's PD, replanning with
//! the nominal model, and the adaptive loop (identification, lag compensation, real sensors).
//!
//! ```text
//! cargo run --release --example landing_study -- [--runs N] [--seed S]
//!     [--maneuver table1|rest] [--preset NAME] [--controllers pd,replan,adaptive]
//! ```
//!
//! Presets (σ unless a range): `default` (0.5°, 1 % mass, 0.5 mm, lag 0–0.1 ms, 0.005°),
//! `realistic` (1°, 5 % mass, 2 mm, lag 0–5 ms, 0.05° noise; the adaptive loop's gyro
//! 3e-3 rad/s noise and 0.1°/s bias, encoders 0.1 rad/s, hinge 0.01°), `lag10` (realistic
//! with lag 0–10 ms), `mass10` (realistic with 10 % mass), `gyro` (realistic with the
//! attitude integrated from the gyro from a release estimate off by 0.2° per angle).
//! Success = every |landing error| ≤ 0.5° and θ3 within its limits.

use std::time::Instant;

use flatfall::montecarlo::{ControllerKind, Dispersions, MonteCarlo};
use flatfall::planner::{self, Limits, Maneuver, PlanOptions};
use flatfall::sensors::AttitudeSource;
use flatfall::Device;
use nalgebra::Vector4;

fn preset(name: &str) -> Option<Dispersions> {
    let deg = 1f64.to_radians();
    let realistic = Dispersions::preset("realistic")?;
    Some(match name {
        "lag10" => Dispersions {
            lag: (0.0, 0.010),
            ..realistic
        },
        "mass10" => Dispersions {
            mass_rel: 0.10,
            ..realistic
        },
        "gyro" => Dispersions {
            attitude: AttitudeSource::Gyro,
            release_error: 0.2 * deg,
            ..realistic
        },
        other => return Dispersions::preset(other),
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let runs: usize = value("--runs").map_or(100, |v| v.parse().expect("--runs N"));
    let seed: u64 = value("--seed").map_or(1, |v| v.parse().expect("--seed S"));
    let maneuver_name = value("--maneuver").unwrap_or_else(|| "table1".into());
    let preset_name = value("--preset").unwrap_or_else(|| "realistic".into());
    let controllers = value("--controllers").unwrap_or_else(|| "pd,replan,adaptive".into());
    let mut dispersions = preset(&preset_name).expect("unknown --preset");
    // Overrides of single dispersions, for finding where a loop breaks.
    let deg = 1f64.to_radians();
    if let Some(v) = value("--lag-ms") {
        let hi: f64 = v.parse().expect("--lag-ms HI");
        dispersions.lag = (0.0, hi * 1e-3);
    }
    if let Some(v) = value("--mass") {
        dispersions.mass_rel = v.parse().expect("--mass SIGMA");
    }
    if let Some(v) = value("--com-mm") {
        dispersions.com = v.parse::<f64>().expect("--com-mm SIGMA") * 1e-3;
    }
    if let Some(v) = value("--noise-deg") {
        dispersions.sensor_noise = [v.parse::<f64>().expect("--noise-deg SIGMA") * deg; 4];
    }
    if let Some(v) = value("--initial-deg") {
        dispersions.initial_error = [v.parse::<f64>().expect("--initial-deg SIGMA") * deg; 4];
    }
    if let Some(v) = value("--gyro-noise") {
        dispersions.gyro_noise = v.parse().expect("--gyro-noise SIGMA");
    }
    let device = Device::paper_laptop();
    let (maneuver, limits, slack) = match maneuver_name.as_str() {
        "table1" => (Maneuver::paper_reversed(), Limits::default(), 0.0),
        "rest" => (
            Maneuver::from_rest(
                (2.0 * 1.5 / 9.81f64).sqrt(),
                Vector4::new(25.0, -20.0, 15.0, 30.0) * deg,
                Vector4::new(0.0, 0.0, 0.0, 15.0) * deg,
            ),
            Limits {
                theta3: (0.0, 90.0 * deg),
                ..Limits::default()
            },
            0.1 * deg,
        ),
        other => panic!("unknown --maneuver {other}"),
    };
    let plan = planner::plan(&device, &maneuver, &limits, &PlanOptions::default())
        .expect("the maneuver plans");
    println!(
        "{maneuver_name}, preset {preset_name}, {runs} runs, seed {seed}, duration {:.3} s",
        plan.duration()
    );
    println!(
        "{:<9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "loop", "success", "p50 |e|", "p99 |e|", "max |e|", "K err", "seconds"
    );
    for name in controllers.split(',') {
        let kind = ControllerKind::parse(name).expect("pd, replan or adaptive");
        let mut study = MonteCarlo::new(device, plan.clone(), kind);
        study.dispersions = dispersions;
        study.seed = seed;
        study.theta3_slack = slack;
        let clock = Instant::now();
        match study.run(runs) {
            Ok(r) => {
                let a = &r.aggregate;
                let worst = |row: usize| {
                    a.abs_percentiles[row]
                        .iter()
                        .fold(0.0f64, |m, &x| m.max(x))
                        .to_degrees()
                };
                let k_errors: Vec<f64> = r.records.iter().filter_map(|x| x.k_error).collect();
                let k = if k_errors.is_empty() {
                    "-".to_string()
                } else {
                    let mut s = k_errors.clone();
                    s.sort_by(f64::total_cmp);
                    format!("{:.1e}", s[s.len() / 2])
                };
                println!(
                    "{:<9} {:>7.1}% {:>8.3}° {:>8.3}° {:>8.3}° {:>9} {:>8.1}",
                    name,
                    100.0 * a.success_rate,
                    worst(0),
                    worst(3),
                    worst(4),
                    k,
                    clock.elapsed().as_secs_f64()
                );
                if args.iter().any(|a| a == "--worst") {
                    for w in r.worst_records().iter().take(5) {
                        println!(
                            "    run {} error {:?} deg theta3 {:?} stop {:?} replans {} failed {} rejected {} tau {:?} true {:?} K {:?}",
                            w.index,
                            w.final_error.map(|e| (e.to_degrees() * 1e3).round() / 1e3),
                            w.theta3_range.map(|e| (e.to_degrees() * 100.0).round() / 100.0),
                            w.stop.as_ref().map(|s| format!("{} at {:.3}", s.1, s.0)),
                            w.replans,
                            w.replan_failures,
                            w.replan_rejections,
                            w.time_constants,
                            w.draw.lag,
                            w.k_error,
                        );
                    }
                }
            }
            Err(e) => println!("{name:<9} failed: {e}"),
        }
    }
}
