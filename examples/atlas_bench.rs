//! Throughput of the drop atlas on the paper laptop, released from rest and landing level
//! at rest with the lid at 15° after a 1.5 m drop: cells per second over a grid of
//! N_THETA × N_PHI release tilts (θ, φ in ±30°) at ψ ∈ {0°, 25°} and θ3 = 30°
//! (default 10 × 10 × 2 = 200 cells), seconds per cell, the 10,000-cell time at that rate,
//! and where the time goes: per status, in Clarabel's QPs (from plan reports of a sample of
//! planned cells), and with the warm start along θ instead of cold cells.
//!
//! `cargo run --release --example atlas_bench -- [N_THETA N_PHI] [--survey]`
//!
//! `--survey` plans with [`PlannerSettings::survey`] (the coarser stall test of
//! `flatfall atlas --survey`) instead of the defaults.

use std::time::Instant;

use flatfall::atlas::{Atlas, AtlasSettings, Cell, Grid, Status, WarmStart};
use flatfall::planner::{self, Maneuver, PlanStatus, PlannerSettings};
use flatfall::Device;
use nalgebra::Vector4;
use rayon::prelude::*;

fn axis(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let x = if n == 1 {
                0.0
            } else {
                -30.0 + 60.0 * k as f64 / (n - 1) as f64
            };
            x.to_radians()
        })
        .collect()
}

/// Every cell timed on its own (in parallel, as [`Atlas::run`] does).
fn timed(atlas: &Atlas) -> (f64, Vec<(Cell, f64)>) {
    let start = Instant::now();
    let cells: Vec<(Cell, f64)> = (0..atlas.grid.cells())
        .into_par_iter()
        .map(|i| {
            let t = Instant::now();
            let c = atlas.cell(i);
            (c, t.elapsed().as_secs_f64())
        })
        .collect();
    (start.elapsed().as_secs_f64(), cells)
}

fn main() {
    let survey = std::env::args().any(|a| a == "--survey");
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter(|a| a != "--survey")
        .map(|a| a.parse().expect("N_THETA N_PHI: positive integers"))
        .collect();
    let (nt, np) = match args[..] {
        [a, b] => (a, b),
        _ => (10, 10),
    };
    let end = Vector4::new(0.0, 0.0, 0.0, 15f64.to_radians());
    let duration = Maneuver::duration_for_drop(1.5);
    let grid = Grid {
        theta: axis(nt),
        phi: axis(np),
        psi: vec![0.0, 25f64.to_radians()],
        theta3: vec![30f64.to_radians()],
    };
    let mut cold = Atlas::from_rest(Device::paper_laptop(), end, duration, grid);
    if survey {
        cold.options.settings = PlannerSettings::survey();
    }
    let n = cold.grid.cells();
    let threads = rayon::current_num_threads();
    println!(
        "atlas of the paper laptop from rest: {nt} x {np} tilts (theta, phi in +-30 deg) x psi {{0, 25}} deg, \
         theta3 30 deg: {n} cells, fall {duration:.4} s (1.5 m), {threads} threads, {} settings",
        if survey { "survey" } else { "default" }
    );

    let (wall, cells) = timed(&cold);
    let cpu: f64 = cells.iter().map(|c| c.1).sum();
    println!(
        "cold: {wall:.2} s wall, {:.2} cells/s, {:.3} s per cell (wall), {:.3} s per cell on one thread \
         (sum of cell times {cpu:.1} s)",
        n as f64 / wall,
        wall / n as f64,
        cpu / n as f64,
    );
    println!(
        "10,000 cells at this rate: {:.0} s ({:.1} min) on {threads} threads; {:.0} s per core-equivalent",
        1e4 * wall / n as f64,
        1e4 * wall / n as f64 / 60.0,
        1e4 * cpu / n as f64,
    );
    println!("where the time goes (per status: cells, mean s, share of the cell time, QPs):");
    for s in Status::ALL {
        let of: Vec<&(Cell, f64)> = cells.iter().filter(|c| c.0.status == s).collect();
        if of.is_empty() {
            continue;
        }
        let t: f64 = of.iter().map(|c| c.1).sum();
        let qps: Vec<usize> = of.iter().filter_map(|c| c.0.qp_solves).collect();
        let qp_text = if qps.len() == of.len() {
            format!(
                "{:.0} QPs per cell",
                qps.iter().sum::<usize>() as f64 / qps.len() as f64
            )
        } else {
            "QPs not counted (failed runs)".to_string()
        };
        println!(
            "  {:<17} {:>4} cells  {:>7.3} s  {:>5.1} %  {qp_text}",
            s.name(),
            of.len(),
            t / of.len() as f64,
            100.0 * t / cpu
        );
    }
    // Solver share: the plan reports of up to 8 planned cells (the same plans the atlas made).
    let sample: Vec<usize> = (0..n)
        .filter(|&i| cells[i].0.status == Status::Planned)
        .step_by(5)
        .take(8)
        .collect();
    let (mut qp_s, mut solve_s, mut iters, mut statuses) = (0.0, 0.0, 0, Vec::new());
    for &i in &sample {
        let p = planner::plan(&cold.device, &cold.maneuver(i), &cold.limits, &cold.options)
            .expect("planned in the atlas");
        qp_s += p.report.qp_seconds;
        solve_s += p.report.solve_seconds;
        iters += p.report.iterations;
        statuses.push(p.report.status);
    }
    if !sample.is_empty() {
        let hit = statuses
            .iter()
            .filter(|s| **s == PlanStatus::FeasibleIterationLimit)
            .count();
        println!(
            "  of {} planned cells re-planned alone: {:.1} % of the solve time in Clarabel's QPs, \
             {:.0} SCP iterations per plan, {hit} of them ended at the iteration limit (feasible, verified)",
            sample.len(),
            100.0 * qp_s / solve_s,
            iters as f64 / sample.len() as f64,
        );
    }

    let warm = Atlas {
        settings: AtlasSettings {
            warm_start: WarmStart::AlongTheta,
        },
        ..cold.clone()
    };
    let start = Instant::now();
    let w = warm.run().expect("valid atlas").cells;
    let wall_w = start.elapsed().as_secs_f64();
    let qps = |cs: &mut dyn Iterator<Item = &Cell>| -> (usize, usize) {
        cs.filter(|c| c.status == Status::Planned)
            .fold((0, 0), |(k, q), c| (k + 1, q + c.qp_solves.unwrap_or(0)))
    };
    let (kc, qc) = qps(&mut cells.iter().map(|c| &c.0));
    let (kw, qw) = qps(&mut w.iter());
    println!(
        "warm start along theta: {wall_w:.2} s wall ({:.2} cells/s); {kw} planned ({kc} cold), \
         {:.0} QPs per planned cell ({:.0} cold)",
        n as f64 / wall_w,
        qw as f64 / kw.max(1) as f64,
        qc as f64 / kc.max(1) as f64,
    );
}
