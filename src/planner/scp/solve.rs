//! One SCP solve of a maneuver under one family, degree and regularity: the problem, the
//! warm start, rounds of the trust-region loop and dense verification (failing points join
//! the samples), and the plan with its report; and the rebuilding of a plan from its
//! coefficients without solving.

use std::time::Instant;

use super::linearize::Lin;
use super::subproblem::Stats;
use super::transcribe::{build_problem, chebyshev_samples, peak_scales, trajectory, Problem};
use super::trust_region::{add_extrema, run_scp};
use super::verify::{psi_quadrature_check, verify, worst_violation, VerifiedFigures};
use crate::device::Device;
use crate::planner::feasibility::{check_with, Precheck};
use crate::planner::{
    Limits, Maneuver, Objective, Plan, PlanError, PlanOptions, PlanStatus, Regularity, Report,
};
use crate::trajectory::{Family, Trajectory};

/// Where an SCP run starts.
#[derive(Clone, Copy)]
pub(in crate::planner) enum Warm<'a> {
    /// Zero free coefficients: the Hermite interpolants of the boundary data.
    Cold,
    /// Free coefficients of an earlier plan of the same family and degree.
    Coefficients(&'a [f64]),
    /// The part of an earlier trajectory from t0 (s) on, fitted to this problem's basis.
    Tail(&'a Trajectory, f64),
}

impl<'a> From<Option<&'a [f64]>> for Warm<'a> {
    fn from(c: Option<&'a [f64]>) -> Self {
        c.map_or(Warm::Cold, Warm::Coefficients)
    }
}

/// One SCP solve with refinement and verification; shared by [`crate::planner::plan`] and
/// the analyses. `pre` is the pre-check of `m` under `opts.regularity` (its caller's, run
/// once per plan call: [`check_with`]).
#[allow(clippy::too_many_arguments)]
pub(in crate::planner) fn solve(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    pre: &Precheck,
    peak_scale: [Option<f64>; 3],
    warm: Warm,
) -> Result<Plan, PlanError> {
    // A replan in flight takes the first verified feasible iterate (see [`replan`]).
    let polish = !matches!(warm, Warm::Tail(..));
    let start = Instant::now();
    // A replan keeps `opts.samples` (its predecessor's density in time) for the dense
    // verification's grid and solves on a fraction of them
    // (`settings.replan_sample_fraction`, at least `settings.min_replan_samples`).
    let (samples, cap) = match warm {
        Warm::Tail(traj, t0) => {
            let s = &opts.settings;
            let fewer = (opts.samples as f64 * s.replan_sample_fraction).round() as usize;
            let floor = s.min_replan_samples.min(opts.samples);
            (fewer.clamp(floor, opts.samples), Some((*traj, t0)))
        }
        _ => (opts.samples, None),
    };
    let mut problem = build_problem(dev, m, limits, opts, pre, peak_scale, samples, cap)?;
    let mut c = match warm {
        Warm::Coefficients(w) if w.len() == problem.nc && w.iter().all(|x| x.is_finite()) => {
            w.to_vec()
        }
        Warm::Tail(traj, t0) => {
            problem.grid_samples = opts.samples;
            let c0 = problem
                .fit_tail(traj, t0)
                .unwrap_or_else(|| vec![0.0; problem.nc]);
            problem.anchor = Some(c0.clone());
            c0
        }
        _ => vec![0.0; problem.nc],
    };
    // A replan's objective (the anchored change) uses neither reference below: its first
    // linearisation (with gradients, as the SCP's first iterate needs) chooses the turn of ψf
    // and starts the SCP.
    let mut first = None;
    if !polish {
        let mut extra = Vec::new();
        add_extrema(&problem, &mut extra, problem.theta3_extrema(&c));
        if let Some(mut lin) = problem.linearize(&c, true, &extra) {
            if opts.wrap_psi && opts.family.psi_by_quadrature() {
                let turns = (lin.psi_err / core::f64::consts::TAU).round();
                problem.psi_target += turns * core::f64::consts::TAU;
                lin.psi_err -= turns * core::f64::consts::TAU;
            }
            first = Some((extra, lin));
        }
    } else if let Some(l0) = problem
        .linearize(&c, false, &[])
        .and_then(|l0| standing_start(&problem, &mut c, &warm, l0))
    {
        if opts.wrap_psi && opts.family.psi_by_quadrature() {
            // ψf and ψf + 2πk are the same landing posture: aim at the one nearest to where
            // the initial trajectory lands.
            let turns = (l0.psi_err / core::f64::consts::TAU).round();
            problem.psi_target += turns * core::f64::consts::TAU;
        }
        problem.e_ref = l0.energy.max(ENERGY_FLOOR);
        problem.p_ref = match opts.objective {
            Objective::Peak => l0.peak.max(ENERGY_FLOOR),
            Objective::Energy => 1.0,
        };
    }
    let mut stats = Stats::default();
    let mut taus = chebyshev_samples(samples);
    let mut rounds = 0;
    loop {
        let run = run_scp(
            &problem,
            &mut c,
            opts.max_iterations,
            polish,
            first.take(),
            &mut stats,
        );
        let last = match run {
            Ok(lin) => lin,
            Err(st) => {
                // The constraint the last iterate violates most, at its samples and θ3 extrema;
                // none within the SCP's feasibility tolerance, where the run failed on ψ or
                // stalled (a constraint met to 1e-8 is not why).
                let worst = if st.violation > problem.settings.feas_tol {
                    let mut at: Vec<f64> = problem.samples.iter().map(|n| n.tau).collect();
                    at.extend(problem.theta3_extrema(&c));
                    trajectory(&problem, &c)
                        .ok()
                        .and_then(|traj| worst_violation(&problem, &traj, &at, true))
                } else {
                    None
                };
                let (constraint, worst) = match worst {
                    Some((kind, text)) => (Some(kind), format!(" (the worst: {text})")),
                    None => (None, String::new()),
                };
                return Err(PlanError::NotConverged {
                iterations: stats.iterations,
                violation: st.violation,
                psi_error: st.psi_error,
                constraint,
                message: format!(
                    "planner did not converge ({}) after {} iterations{}: worst normalised constraint violation \
                     {:.3e}{worst}, psi(tf) misses the target by {:.3e} deg{}",
                    st.reason,
                    stats.iterations,
                    if rounds > 0 {
                        format!(
                            " in all, over {} rounds (a round resumes from the last iterate when the dense \
                             verification finds points that violate a constraint)",
                            rounds + 1
                        )
                    } else {
                        String::new()
                    },
                    st.violation,
                    st.psi_error.to_degrees(),
                    if st.psi_error.abs() > problem.settings.psi_off && problem.regularity == Regularity::DSign {
                        ". psi is turned by the geometric phase of the path in (theta, phi, theta3) (theta3's share \
                         is small), along which D(theta, phi) keeps its sign. This family of paths did not reach \
                         the turn, which does not prove that no path does: a higher degree (up to 10) or a wider \
                         theta3 range may make it reachable"
                    } else if st.psi_error.abs() > problem.settings.psi_off {
                        ". psi is turned by the geometric phase of the path in (theta, phi, theta3) (theta3's share \
                         is small), along which D(theta, phi) must stay monotone between its end values. This family \
                         of paths did not reach the turn, which does not prove that no path does: a higher degree \
                         (up to 10), end postures whose values of D lie further apart, or a wider theta3 range may \
                         make it reachable. The fall time matters little: without speed limits, time scaling leaves \
                         the geometry of the path unchanged"
                    } else {
                        ""
                    }
                ),
                attempts: Vec::new(),
            });
            }
        };
        let traj = trajectory(&problem, &c)?;
        let v = verify(&problem, &traj)?;
        if v.failing.is_empty() || rounds >= problem.settings.refinements {
            if !v.failing.is_empty() {
                let worst = worst_violation(&problem, &traj, &v.failing, false);
                return Err(PlanError::NotConverged {
                    iterations: stats.iterations,
                    violation: f64::NAN,
                    psi_error: f64::NAN,
                    constraint: worst.as_ref().map(|w| w.0),
                    message: format!(
                        "planner converged on its samples but {} points of the dense verification grid still \
                         violate a constraint after {rounds} refinements{}",
                        v.failing.len(),
                        worst.map_or(String::new(), |w| format!(" (the worst: {})", w.1))
                    ),
                    attempts: Vec::new(),
                });
            }
            // A replan reports the SCP's last evaluation of `c` (the same values; its rows
            // include the θ3 extrema); a plan evaluates it again on the samples alone.
            let lin = if polish {
                problem
                    .linearize(&c, false, &[])
                    .expect("converged iterate is regular")
            } else {
                last
            };
            let psi_shift = match psi_quadrature_check(&problem, &traj, &lin, stats.iterations) {
                Ok(shift) => shift,
                // The SCP's coarser rule missed what the plan's resolves: the SCP resumes
                // from here on the plan's own panels (once), whose ψ(tf) is the plan's.
                Err(_)
                    if problem.family == Family::Angles
                        && problem.quad_panels() < traj.psi_panels() =>
                {
                    problem.set_quadrature(traj.psi_panels());
                    continue;
                }
                Err(e) => return Err(e),
            };
            return Ok(finish(
                &problem,
                traj,
                psi_shift,
                m,
                limits,
                opts,
                c,
                &lin,
                &stats,
                &v.report_part,
                start,
            ));
        }
        rounds += 1;
        taus.extend(v.failing.iter().take(200));
        taus.sort_by(f64::total_cmp);
        taus.dedup();
        problem.set_samples(&taus);
    }
}

/// The least energy (and peak) that the objective is normalised by; the initial path of a
/// pure turn of ψ has none.
const ENERGY_FLOOR: f64 = 1e-12;

/// The initial values `l0` of a cold plan, or, where its initial path stands still (its
/// energy below [`ENERGY_FLOOR`]: a drop at rest whose (θ, φ, θ3) ends coincide, a pure
/// turn of ψ), those of the start that [`Problem::quadratic_start`] moves `c` to: on the
/// standing path no linearisation moves ψ.
fn standing_start(problem: &Problem, c: &mut Vec<f64>, warm: &Warm, l0: Lin) -> Option<Lin> {
    if !matches!(warm, Warm::Cold) || l0.energy >= ENERGY_FLOOR || l0.psi_err == 0.0 {
        return Some(l0);
    }
    let moved = problem
        .linearize(c, true, &[])
        .and_then(|lin| problem.quadratic_start(c, &lin))
        .and_then(|start| Some((problem.linearize(&start, false, &[])?, start)));
    match moved {
        Some((lin, start)) => {
            *c = start;
            Some(lin)
        }
        None => Some(l0),
    }
}

/// ψ̈ at τ = 0 or 1 from a one-sided 5-point difference of ψ̇ along the trajectory.
pub(super) fn psi_ddot_at_end(traj: &Trajectory, at_end: bool) -> f64 {
    let h = traj.duration * 1e-4;
    let (t0, s) = if at_end {
        (traj.duration, -1.0)
    } else {
        (0.0, 1.0)
    };
    let pd = |k: f64| {
        traj.eval(t0 + s * k * h)
            .map(|p| p.psi_dot)
            .unwrap_or(f64::NAN)
    };
    s * (-25.0 * pd(0.0) + 48.0 * pd(1.0) - 36.0 * pd(2.0) + 16.0 * pd(3.0) - 3.0 * pd(4.0))
        / (12.0 * h)
}

/// `psi_shift`: a finer rule's ψ(tf) less the trajectory's (see [`psi_quadrature_check`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
    problem: &Problem,
    traj: Trajectory,
    psi_shift: f64,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    c: Vec<f64>,
    lin: &Lin,
    stats: &Stats,
    v: &VerifiedFigures,
    start: Instant,
) -> Plan {
    let p0 = traj.eval(0.0).expect("verified");
    let p1 = traj.eval(traj.duration).expect("verified");
    let mut e = p1.posture - m.end;
    e[0] += psi_shift;
    let turns = (e[0] / core::f64::consts::TAU).round();
    e[0] -= turns * core::f64::consts::TAU;
    if problem.family == Family::Sphere {
        // A tumble whose circle goes round the pole of the Euler angles ends with φ one turn
        // on: the same posture.
        e[2] -= (e[2] / core::f64::consts::TAU).round() * core::f64::consts::TAU;
    }
    let report = Report {
        status: if stats.hit_iteration_limit {
            PlanStatus::FeasibleIterationLimit
        } else if stats.first_feasible {
            PlanStatus::Feasible
        } else {
            PlanStatus::Solved
        },
        iterations: stats.iterations,
        qp_solves: stats.qp_solves,
        qp_iterations: stats.qp_iterations,
        solve_seconds: start.elapsed().as_secs_f64(),
        qp_seconds: stats.qp_seconds,
        objective: problem.objective_value(lin),
        energy: lin.energy,
        peak_speeds: v.peak,
        peak_accels: v.peak_accel,
        theta3_range: v.theta3_range,
        min_abs_d: v.min_abs_d,
        min_abs_f13_dot: v.min_abs_f13_dot,
        min_abs_cos_theta: v.min_abs_cos,
        psi_dot_ends: (p0.psi_dot, p1.psi_dot),
        psi_ddot_ends: (psi_ddot_at_end(&traj, false), psi_ddot_at_end(&traj, true)),
        end_error: [e[0], e[1], e[2], e[3]],
        psi_turns: turns as i64,
        margin_theta3: v.margin_theta3,
        margin_speed: v.margin_speed,
        margin_accel: v.margin_accel,
        margin_flat: v.margin_flat,
        samples: problem.samples.len(),
        verified_points: v.points,
        regularity: problem.regularity,
    };
    Plan {
        trajectory: traj,
        maneuver: *m,
        limits: *limits,
        options: *opts,
        report,
        coefficients: c,
    }
}

/// Rebuild a plan from its parts (device, maneuver, limits, options, free coefficients and
/// report), without solving: the trajectory is a deterministic function of them. For
/// serialisation (the Python `Plan` pickles this way).
pub fn restore(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    coefficients: Vec<f64>,
    report: Report,
) -> Result<Plan, PlanError> {
    let pre = check_with(dev, m, limits, opts.regularity, opts.family)?;
    let scales = peak_scales(limits, None);
    let problem = build_problem(dev, m, limits, opts, &pre, scales, opts.samples, None)?;
    if coefficients.len() != problem.nc || coefficients.iter().any(|c| !c.is_finite()) {
        return Err(PlanError::InvalidInput {
            what: "coefficients",
            message: format!(
                "a plan of this family and degree has {} finite coefficients, got {}",
                problem.nc,
                coefficients.len()
            ),
        });
    }
    Ok(Plan {
        trajectory: trajectory(&problem, &coefficients)?,
        maneuver: *m,
        limits: *limits,
        options: *opts,
        report,
        coefficients,
    })
}
