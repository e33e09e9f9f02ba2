//! Dense verification of a trajectory: every constraint on a grid 10× denser than the
//! samples and at the parabolic vertices of the local extrema (of θ, θ3, the ḟ13 or D
//! margin, the speeds and the accelerations) between grid points, the
//! verified figures of the report, the points to add to the samples, the constraint a
//! trajectory violates most (in words and units), and the check that the ψ quadrature
//! resolves the path.

use super::linearize::Lin;
use super::transcribe::{accel_stencil, chebyshev_samples, Problem};
use crate::error::{Figure, Given};
use crate::math::parabola_vertex;
use crate::planner::point::{point, Order};
use crate::planner::{PlanError, Regularity, Violated};
use crate::trajectory::{Family, Motion, Trajectory};

/// The outcome of [`verify`]: the report's figures and the times to add to the samples (one
/// per run of neighbouring failures; empty when every constraint holds).
pub(super) struct Verified {
    pub(super) report_part: VerifiedFigures,
    pub(super) failing: Vec<f64>,
}

/// The verified figures of [`crate::planner::Report`] (see its fields).
pub(super) struct VerifiedFigures {
    pub(super) peak: [f64; 3],
    pub(super) peak_accel: [f64; 3],
    pub(super) theta3_range: (f64, f64),
    pub(super) min_abs_d: f64,
    pub(super) min_abs_f13_dot: f64,
    pub(super) min_abs_cos: f64,
    pub(super) margin_theta3: (f64, f64),
    pub(super) margin_speed: [f64; 3],
    pub(super) margin_accel: [f64; 3],
    pub(super) margin_flat: f64,
    pub(super) points: usize,
}

/// What the verification measures at one point.
pub(super) struct Assessed {
    pub(super) tau: f64,
    pub(super) theta: f64,
    pub(super) theta3: f64,
    pub(super) flat_margin: f64,
    pub(super) f13_dot: f64,
    pub(super) d: f64,
    pub(super) cos_theta: f64,
    pub(super) speeds: [f64; 3],
    /// |accelerations| of the actuators (rad/s², differences over [`accel_stencil`]).
    pub(super) accels: [f64; 3],
}

/// The point at τ. A replan's actuator accelerations are exact ([`exact_accels`], the
/// Angles and Sphere families): two evaluations of the trajectory fewer per point than the
/// central differences ([`actuator_accels`]) that a plan's figures keep, which differ from
/// them by the differences' truncation error (near the ends of Table I reversed up to about
/// 2e-6 of the peak acceleration, far inside the 0.1 % back-off).
pub(super) fn assess(problem: &Problem, traj: &Trajectory, tau: f64) -> Option<Assessed> {
    let p = traj.motion(tau * traj.duration).ok()?;
    let accels = if problem.anchor.is_some() && problem.family != Family::FlatOutputs {
        exact_accels(problem, traj, tau, &p)?
    } else {
        actuator_accels(traj, tau, problem.settings.accel_step)?
    };
    let kept = match problem.regularity {
        Regularity::DSign => p.margins.d,
        _ => p.f13_dot,
    };
    Some(Assessed {
        tau,
        theta: p.theta,
        theta3: p.theta3,
        flat_margin: problem.flat_sign * kept - problem.flat_required(tau),
        f13_dot: p.f13_dot,
        d: p.margins.d,
        cos_theta: p.margins.cos_theta,
        speeds: [
            p.rotor_speeds[0].abs(),
            p.rotor_speeds[1].abs(),
            p.rotor_speeds[2].abs(),
        ],
        accels,
    })
}

/// |accelerations| (rad/s²) of the three actuators at τ by the chain rule, from the motion
/// `p` there (Angles and Sphere families): the rotor speeds' gradient in the state
/// s = (θ, φ, θ3, θ̇, φ̇, θ̇3) ([`point`]) times ṡ = (θ̇, φ̇, θ̇3, θ̈, φ̈, θ̈3), with θ̈3 from
/// the θ3 channel.
pub(super) fn exact_accels(
    problem: &Problem,
    traj: &Trajectory,
    tau: f64,
    p: &Motion,
) -> Option<[f64; 3]> {
    let t = traj.duration;
    let theta3_ddot = traj.channels[2].eval(tau)[2] / (t * t);
    let (r, a) = (&p.rates, &p.accels);
    let s = [p.theta, p.phi, p.theta3, r[0], r[1], r[2]];
    let s_dot = [r[0], r[1], r[2], a[0], a[1], theta3_ddot];
    let at = point(&problem.dev, &s, Order::Gradients)?;
    Some(core::array::from_fn(|i| {
        let rate: f64 = at.g_speeds[i].iter().zip(&s_dot).map(|(g, v)| g * v).sum();
        rate.abs()
    }))
}

/// |accelerations| (rad/s²) of the three actuators at τ: differences of the exact speeds
/// over [`accel_stencil`] (central, one-sided at the ends).
pub(super) fn actuator_accels(traj: &Trajectory, tau: f64, step: f64) -> Option<[f64; 3]> {
    let (a, b) = accel_stencil(step, tau);
    let t = traj.duration;
    let wa = traj.motion(a * t).ok()?.rotor_speeds;
    let wb = traj.motion(b * t).ok()?.rotor_speeds;
    let dt = (b - a) * t;
    Some(core::array::from_fn(|i| ((wb[i] - wa[i]) / dt).abs()))
}

/// The constraint that a trajectory violates most at the times `taus` (fractions of the
/// duration), in words and units: which bound, at what time, the value and the bound. With
/// `backed_off`, a bound counts as the SCP's rows hold it (θ3 and speeds a 0.1 % back-off
/// inside their limits, ḟ13 10 % above its margin), else as the verification does. `None`
/// when nothing is violated (or no time is regular).
pub(super) fn worst_violation(
    problem: &Problem,
    traj: &Trajectory,
    taus: &[f64],
    backed_off: bool,
) -> Option<(Violated, String)> {
    let limits = &problem.limits;
    let (lo, hi) = limits.theta3;
    let range = hi - lo;
    let theta_bound = core::f64::consts::FRAC_PI_2 - limits.euler_margin;
    let (back, flat_back) = if backed_off {
        (problem.settings.backoff, problem.settings.flat_backoff)
    } else {
        (0.0, 0.0)
    };
    let deg = f64::to_degrees;
    // Past a limit, or (rows only) inside it but within its back-off.
    let side = |crossed: bool, past: &str, inside: &str| {
        if crossed {
            past.to_string()
        } else {
            format!("within the {:.1} % back-off {inside}", 100.0 * back)
        }
    };
    // (normalised excess as the rows measure it, constraint, description)
    let mut worst: Option<(f64, Violated, String)> = None;
    let mut offer = |excess: f64, kind: Violated, text: &dyn Fn() -> String| {
        if excess > 0.0 && worst.as_ref().is_none_or(|w| excess > w.0) {
            worst = Some((excess, kind, text()));
        }
    };
    for &tau in taus {
        let Some(a) = assess(problem, traj, tau) else {
            continue;
        };
        let t = tau * traj.duration;
        let (back_lo, back_hi, theta_back) = if backed_off {
            let (lo, hi) = problem.theta3_backoff(tau);
            (lo, hi, problem.theta_backoff(tau))
        } else {
            (0.0, 0.0, 0.0)
        };
        offer((lo + back_lo - a.theta3) / range, Violated::Theta3, &|| {
            format!(
                "theta3 = {} deg at t = {t:.3} s, {} the lower limit {:.3} deg (Limits.theta3)",
                Figure(deg(a.theta3), 3),
                side(a.theta3 < lo, "below", "above"),
                deg(lo)
            )
        });
        offer((a.theta3 - hi + back_hi) / range, Violated::Theta3, &|| {
            format!(
                "theta3 = {} deg at t = {t:.3} s, {} the upper limit {:.3} deg (Limits.theta3)",
                Figure(deg(a.theta3), 3),
                side(a.theta3 > hi, "above", "below"),
                deg(hi)
            )
        });
        offer(
            (a.theta.abs() - theta_bound + theta_back) / theta_bound,
            Violated::Euler,
            &|| {
                format!(
                    "|theta| = {} deg at t = {t:.3} s, {} the Euler bound {:.3} deg (90 deg less \
                     Limits.euler_margin)",
                    Figure(deg(a.theta.abs()), 3),
                    side(a.theta.abs() > theta_bound, "beyond", "inside"),
                    deg(theta_bound)
                )
            },
        );
        let need = problem.flat_required(tau);
        if problem.regularity == Regularity::DSign {
            let along = problem.flat_sign * a.d;
            offer(
                (need * (1.0 + flat_back) - along) / need,
                Violated::DMargin,
                &|| {
                    // Past the margin itself, or (rows only) short of its back-off above it.
                    let (relation, back_off) = if along <= 0.0 {
                        ("across zero from", String::new())
                    } else if along < need {
                        ("short of", String::new())
                    } else {
                        (
                            "inside the planner's back-off above",
                            format!(
                                " (the SCP's rows ask {:.0} % more, {:.4})",
                                100.0 * flat_back,
                                problem.flat_sign * need * (1.0 + flat_back)
                            ),
                        )
                    };
                    format!(
                        "D(theta, phi)/|A n| = {:.4} at t = {t:.3} s (theta = {:.2} deg), {relation} \
                         the {:.4} that Limits.flat_margin = {} asks (a fraction of its smaller end \
                         value){back_off}: the path nears the singular set D = 0 of eq. (7), where the \
                         rotor speeds diverge",
                        a.d,
                        deg(a.theta),
                        problem.flat_sign * need,
                        limits.flat_margin
                    )
                },
            );
        }
        let along = problem.flat_sign * a.f13_dot;
        let flat = if along > 0.0 {
            Violated::FlatMargin
        } else {
            Violated::FlatSign
        };
        let flat_excess = match problem.regularity {
            // Nothing is asked of ḟ13.
            Regularity::DSign => 0.0,
            _ => (need * (1.0 + flat_back) - along) / need,
        };
        offer(flat_excess, flat, &|| {
            if along <= 0.0 {
                format!(
                    "f13_dot = {:.3e} 1/s at t = {t:.3} s has the wrong sign: D(theta, phi) must stay \
                     monotone between its end values (the sign condition of the pre-check), and this \
                     path turns back",
                    a.f13_dot
                )
            } else {
                format!(
                    "f13_dot = {:.3e} 1/s at t = {t:.3} s, {:.0} % of the {:.3e} 1/s that the f13_dot \
                     margin requires there (Limits.flat_margin = {}){}",
                    a.f13_dot,
                    100.0 * along / need,
                    problem.flat_sign * need,
                    limits.flat_margin,
                    if along < need {
                        "; the sign of f13_dot holds, and a smaller flat_margin relaxes the margin"
                            .to_string()
                    } else {
                        format!(
                            ", short of the {:.0} % back-off above it",
                            100.0 * flat_back
                        )
                    }
                )
            }
        });
        for (i, name) in ["rotor 1", "rotor 2", "the hinge"].iter().enumerate() {
            if let Some(l) = limits.speed[i] {
                offer(
                    (a.speeds[i] - l * (1.0 - back)) / l,
                    Violated::Speed(i),
                    &|| {
                        format!(
                        "the speed of {name} is {} rad/s at t = {t:.3} s, {} its limit {} rad/s",
                        Figure(a.speeds[i], 3),
                        side(a.speeds[i] > l, "above", "below"),
                        Given(l)
                    )
                    },
                );
            }
            if let Some(l) = limits.accel[i] {
                offer(
                    (a.accels[i] - l * (1.0 - back)) / l,
                    Violated::Accel(i),
                    &|| {
                        format!(
                            "the acceleration of {name} is {:.4e} rad/s^2 at t = {t:.3} s, {} its limit \
                             {l:.4e} rad/s^2",
                            a.accels[i],
                            side(a.accels[i] > l, "above", "below")
                        )
                    },
                );
            }
        }
    }
    worst.map(|w| (w.1, w.2))
}

/// Check every constraint on a grid 10× denser than the samples everywhere (Chebyshev
/// points of 10× their number, or of [`Problem::grid_samples`] if larger, plus both ends),
/// and at the parabolic vertex of every local
/// extremum of θ3, the ḟ13 margin and the speeds, so that an excursion between grid points
/// is caught too.
pub(super) fn verify(problem: &Problem, traj: &Trajectory) -> Result<Verified, PlanError> {
    let n = 10 * problem.samples.len().max(problem.grid_samples).max(10);
    let (lo, hi) = problem.limits.theta3;
    let theta_bound = core::f64::consts::FRAC_PI_2 - problem.limits.euler_margin;
    let mut grid = Vec::with_capacity(n + 2);
    grid.push(0.0);
    grid.extend(chebyshev_samples(n));
    grid.push(1.0);
    let mut failing = Vec::new();
    let mut points = Vec::with_capacity(grid.len());
    for &tau in &grid {
        match assess(problem, traj, tau) {
            Some(a) => points.push(a),
            None => failing.push(tau),
        }
    }
    // Local extrema between grid points.
    let mut extra = Vec::new();
    for k in 1..points.len().saturating_sub(1) {
        let x = [points[k - 1].tau, points[k].tau, points[k + 1].tau];
        let three =
            |f: &dyn Fn(&Assessed) -> f64| [f(&points[k - 1]), f(&points[k]), f(&points[k + 1])];
        let series = [
            three(&|a| a.theta),
            three(&|a| a.theta3),
            three(&|a| a.flat_margin),
            three(&|a| a.speeds[0]),
            three(&|a| a.speeds[1]),
            three(&|a| a.speeds[2]),
            three(&|a| a.accels[0]),
            three(&|a| a.accels[1]),
            three(&|a| a.accels[2]),
        ];
        for y in series {
            let is_max = y[1] >= y[0] && y[1] >= y[2];
            let is_min = y[1] <= y[0] && y[1] <= y[2];
            if is_max || is_min {
                if let Some(v) = parabola_vertex(x, y) {
                    extra.push(v);
                }
            }
        }
    }
    for tau in extra {
        match assess(problem, traj, tau) {
            Some(a) => points.push(a),
            None => failing.push(tau),
        }
    }
    let mut f = VerifiedFigures {
        peak: [0.0; 3],
        peak_accel: [0.0; 3],
        theta3_range: (f64::INFINITY, f64::NEG_INFINITY),
        min_abs_d: f64::INFINITY,
        min_abs_f13_dot: f64::INFINITY,
        min_abs_cos: f64::INFINITY,
        margin_theta3: (f64::INFINITY, f64::INFINITY),
        margin_speed: [f64::INFINITY; 3],
        margin_accel: [f64::INFINITY; 3],
        margin_flat: f64::INFINITY,
        points: points.len(),
    };
    for a in &points {
        let t3 = a.theta3;
        f.theta3_range = (f.theta3_range.0.min(t3), f.theta3_range.1.max(t3));
        f.margin_theta3 = (
            f.margin_theta3.0.min(t3 - lo),
            f.margin_theta3.1.min(hi - t3),
        );
        f.min_abs_d = f.min_abs_d.min(a.d.abs());
        f.min_abs_f13_dot = f.min_abs_f13_dot.min(a.f13_dot.abs());
        f.min_abs_cos = f.min_abs_cos.min(a.cos_theta.abs());
        f.margin_flat = f.margin_flat.min(a.flat_margin);
        let mut bad = t3 < lo || t3 > hi || a.flat_margin < 0.0 || a.theta.abs() > theta_bound;
        for i in 0..3 {
            f.peak[i] = f.peak[i].max(a.speeds[i]);
            if let Some(l) = problem.limits.speed[i] {
                f.margin_speed[i] = f.margin_speed[i].min(l - a.speeds[i]);
                bad |= a.speeds[i] > l;
            }
            f.peak_accel[i] = f.peak_accel[i].max(a.accels[i]);
            if let Some(l) = problem.limits.accel[i] {
                f.margin_accel[i] = f.margin_accel[i].min(l - a.accels[i]);
                bad |= a.accels[i] > l;
            }
        }
        if bad {
            if problem.settings.trace {
                eprintln!(
                    "verify: tau {:.6} theta3 {:.6e} flat margin {:.3e} (required {:.3e})",
                    a.tau,
                    t3,
                    a.flat_margin,
                    problem.flat_required(a.tau)
                );
            }
            failing.push(a.tau);
        }
    }
    // One new sample per run of neighbouring failures (its middle), so that a refinement
    // adds few, informative rows. Neighbours: closer than the widest grid spacing, π/(2n).
    failing.sort_by(f64::total_cmp);
    let spacing = 2.0 / n as f64;
    let mut runs: Vec<Vec<f64>> = Vec::new();
    for tau in failing {
        match runs.last_mut() {
            Some(run) if tau - run[run.len() - 1] < spacing => run.push(tau),
            _ => runs.push(vec![tau]),
        }
    }
    let failing = runs.iter().map(|r| r[r.len() / 2]).collect();
    Ok(Verified {
        report_part: f,
        failing,
    })
}

/// Whether the plan's ψ quadrature (Gauss–Legendre on PSI_PANELS panels) resolves ψ̇ along
/// the path, by a second rule: in the Angles family the optimiser's own ψ(tf), on its own
/// panels (`settings.quad_panels`, or the plan's after a resumption), which met ψf; in the
/// Sphere family, whose optimiser uses the plan's panels, the same rule on twice as many (a
/// violent tumble near the pole of the Euler angles can outrun the panels, and its plan
/// would land elsewhere than it says).
/// Returns the second rule's ψ(tf) less the plan's where that rule is the finer (Sphere),
/// else 0; refuses the plan when they differ by more than `settings.psi_quadrature_tol`.
pub(super) fn psi_quadrature_check(
    problem: &Problem,
    traj: &Trajectory,
    lin: &Lin,
    iterations: usize,
) -> Result<f64, PlanError> {
    let n = traj.psi_panels();
    let turn = traj.psi_knots[n] - traj.psi_knots[0];
    let (other, panels, shift) = match problem.family {
        Family::FlatOutputs => return Ok(0.0),
        Family::Angles => (
            problem.psi_target + lin.psi_err - problem.psi0,
            problem.quad_panels(),
            0.0,
        ),
        Family::Sphere => {
            let fine = traj.psi_turn_on_subpanels(2)?;
            (fine, 2 * n, fine - turn)
        }
    };
    if (other - turn).abs() <= problem.settings.psi_quadrature_tol {
        return Ok(shift);
    }
    Err(PlanError::NotConverged {
        iterations,
        violation: f64::NAN,
        psi_error: other - turn,
        constraint: None,
        message: format!(
            "planner converged, but its psi quadrature does not resolve the path: psi(tf) - psi(0) \
             is {turn:.9} rad on the plan's {n} panels and {other:.9} rad on {panels}, \
             {:.3e} deg apart",
            (other - turn).to_degrees()
        ),
        attempts: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::super::transcribe::{build_problem, peak_scales, test_problem};
    use super::*;
    use crate::device::Device;
    use crate::planner::{plan, Limits, Maneuver, Plan, PlanOptions};
    use crate::sphere::SphereFrame;
    use crate::trajectory::Poly;

    /// A plan whose ψ̇ its quadrature panels do not resolve is refused with both figures: a
    /// Sphere-family path 0.02 rad off the pole of the Euler angles that winds three times
    /// (its two rules differ by more than PSI_QUADRATURE_TOL), while a gentle one passes.
    #[test]
    fn a_path_the_psi_panels_do_not_resolve_is_refused() {
        let dev = Device::paper_laptop();
        let m = Maneuver::paper_reversed();
        let limits = Limits::default();
        let opts = PlanOptions {
            family: Family::Sphere,
            ..PlanOptions::default()
        };
        let pre = crate::planner::check(&dev, &m, &limits).unwrap();
        let problem = test_problem(&dev, &m, &limits, &opts, &pre);
        let lin = problem
            .linearize(&vec![0.0; problem.nc], false, &[])
            .unwrap();
        let pole = SphereFrame::of(&dev).axis[2].acos();
        let path = |chi: [f64; 2], turns: f64| {
            Trajectory::new(
                dev,
                Family::Sphere,
                0.8,
                [
                    Poly::from_slice(&chi),
                    Poly::from_slice(&[0.2, turns * core::f64::consts::TAU]),
                    Poly::from_slice(&[0.3]),
                ],
                0.0,
            )
            .unwrap()
        };
        let gentle = path([1.40, 0.06], 1.0);
        assert!(psi_quadrature_check(&problem, &gentle, &lin, 0).is_ok());
        let violent = path([pole + 0.02, 0.001], 3.0);
        match psi_quadrature_check(&problem, &violent, &lin, 7) {
            Err(e @ PlanError::NotConverged { iterations: 7, .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("its psi quadrature does not resolve the path")
                        && msg.contains("on the plan's 128 panels")
                        && msg.contains("rad on 256"),
                    "{msg}"
                );
            }
            other => panic!("expected the refusal, got {other:?}"),
        }
    }

    /// The plan of Table I reversed, and the problem built for it under `limits`.
    fn problem_under(limits: &Limits) -> (Plan, Problem) {
        let (dev, m) = (Device::paper_laptop(), Maneuver::paper_reversed());
        let opts = PlanOptions::default();
        let plan = plan(&dev, &m, &Limits::default(), &opts).expect("Table I reversed plans");
        let pre =
            crate::planner::check(&dev, &m, &Limits::default()).expect("the pre-check passes");
        let scales = peak_scales(limits, None);
        let problem = build_problem(&dev, &m, limits, &opts, &pre, scales, opts.samples, None)
            .expect("valid problem");
        (plan, problem)
    }

    /// The largest of `f` over a grid of the plan, and its time.
    fn peak_of(plan: &Plan, taus: &[f64], f: impl Fn(f64, &Motion) -> f64) -> (f64, f64) {
        taus.iter()
            .map(|&tau| {
                let t = tau * plan.trajectory.duration;
                (f(tau, &plan.trajectory.motion(t).unwrap()), t)
            })
            .fold(
                (f64::NEG_INFINITY, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            )
    }

    #[test]
    fn worst_violation_names_the_bound_the_time_and_the_value() {
        let grid: Vec<f64> = (0..=1000).map(|k| k as f64 / 1000.0).collect();
        // The plan meets its own limits: nothing to report.
        let (plan, problem) = problem_under(&Limits::default());
        assert_eq!(
            worst_violation(&problem, &plan.trajectory, &grid, false),
            None
        );
        // θ3 limited to 80°: the worst is the plan's largest θ3 (89.9°), where it is.
        let hi = 80f64.to_radians();
        let (plan, problem) = problem_under(&Limits {
            theta3: (0.0, hi),
            ..Limits::default()
        });
        let (top, at) = peak_of(&plan, &grid, |_, p| p.theta3);
        let (kind, text) = worst_violation(&problem, &plan.trajectory, &grid, false).unwrap();
        assert_eq!(kind, Violated::Theta3);
        let want = format!(
            "theta3 = {:.3} deg at t = {at:.3} s, above the upper limit 80.000 deg",
            top.to_degrees()
        );
        assert!(text.starts_with(&want), "{text}\nwant {want}");
        // An Euler bound of 15° (the start tilts 20°): the worst |θ| is at the start.
        let (plan, problem) = problem_under(&Limits {
            euler_margin: 75f64.to_radians(),
            ..Limits::default()
        });
        let (top, at) = peak_of(&plan, &grid, |_, p| p.theta.abs());
        let (kind, text) = worst_violation(&problem, &plan.trajectory, &grid, false).unwrap();
        assert_eq!(kind, Violated::Euler);
        let want = format!(
            "|theta| = {:.3} deg at t = {at:.3} s, beyond the Euler bound 15.000 deg",
            top.to_degrees()
        );
        assert!(text.starts_with(&want), "{text}\nwant {want}");
        // Rotor 1 limited to 1000 rad/s: the worst is its peak (4696 rad/s).
        let (plan, problem) = problem_under(&Limits {
            speed: [Some(1000.0), None, None],
            ..Limits::default()
        });
        let (top, at) = peak_of(&plan, &grid, |_, p| p.rotor_speeds[0].abs());
        let (kind, text) = worst_violation(&problem, &plan.trajectory, &grid, false).unwrap();
        assert_eq!(kind, Violated::Speed(0));
        let want = format!(
            "the speed of rotor 1 is {top:.3} rad/s at t = {at:.3} s, above its limit 1000 rad/s"
        );
        assert_eq!(text, want);
        // A ḟ13 margin of 0.99 of the smaller end value and of the mean rate: where ḟ13 falls
        // shortest of it, with the fraction it reaches.
        let (plan, problem) = problem_under(&Limits {
            flat_margin: 0.99,
            ..Limits::default()
        });
        let (short, at) = peak_of(&plan, &grid, |tau, p| {
            let need = problem.flat_required(tau);
            (need - problem.flat_sign * p.f13_dot) / need
        });
        assert!(short > 0.0, "the plan keeps 0.99 of the margin: {short}");
        let (kind, text) = worst_violation(&problem, &plan.trajectory, &grid, false).unwrap();
        assert_eq!(kind, Violated::FlatMargin);
        let want = format!(
            "f13_dot = {:.3e} 1/s at t = {at:.3} s, {:.0} % of the ",
            plan.trajectory.motion(at).unwrap().f13_dot,
            100.0 * (1.0 - short)
        );
        assert!(text.starts_with(&want), "{text}\nwant {want}");
        assert!(text.contains("Limits.flat_margin = 0.99"), "{text}");
    }

    /// Under D of one sign, a D margin between what `Limits::flat_margin` asks and the 10 %
    /// more the SCP's rows ask: no violation to the verification, and to the rows a point
    /// inside the back-off, named so rather than "short of" the margin. The margin is set
    /// from the plan's own smallest ratio of D to the requirement so that the plan's worst
    /// point asks 5 % below its D.
    #[test]
    fn a_d_margin_inside_the_back_off_is_named_so() {
        let (dev, m) = (Device::paper_laptop(), Maneuver::paper_reversed());
        let opts = PlanOptions {
            regularity: Regularity::DSign,
            ..PlanOptions::default()
        };
        let plan = plan(&dev, &m, &Limits::default(), &opts).expect("plans keeping D's sign");
        let pre = crate::planner::feasibility::Precheck {
            regularity: Regularity::DSign,
            ..crate::planner::check(&dev, &m, &Limits::default()).expect("the pre-check passes")
        };
        let build = |flat_margin: f64| {
            let limits = Limits {
                flat_margin,
                ..Limits::default()
            };
            let scales = peak_scales(&limits, None);
            build_problem(&dev, &m, &limits, &opts, &pre, scales, opts.samples, None)
                .expect("valid problem")
        };
        let grid: Vec<f64> = (1..1000).map(|k| k as f64 / 1000.0).collect();
        let base_margin = Limits::default().flat_margin;
        let base = build(base_margin);
        assert_eq!(base.regularity, Regularity::DSign);
        let ratio = grid
            .iter()
            .filter_map(|&tau| {
                let a = assess(&base, &plan.trajectory, tau)?;
                Some(base.flat_sign * a.d / base.flat_required(tau))
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            ratio > 1.1,
            "the plan keeps D above the rows' back-off: {ratio}"
        );
        let problem = build(base_margin * ratio / 1.05);
        assert_eq!(
            worst_violation(&problem, &plan.trajectory, &grid, false),
            None
        );
        let (kind, text) = worst_violation(&problem, &plan.trajectory, &grid, true).unwrap();
        assert_eq!(kind, Violated::DMargin, "{text}");
        assert!(
            text.contains("inside the planner's back-off above"),
            "{text}"
        );
        assert!(text.contains("(the SCP's rows ask 10 % more,"), "{text}");
    }

    /// A replan's exact actuator accelerations (the chain rule through the rotor speeds'
    /// gradient) agree with central differences of the exact speeds: to 1e-5 of the peak
    /// acceleration with the default step that a plan's verification takes (whose truncation
    /// error near the ends reaches about 2e-6 of the peak on Table I reversed), to 1e-6 with
    /// a tenth of it (truncation error a hundredth, near rounding); along Table I
    /// reversed (Angles) and along a Sphere-family path that winds once round the axis.
    #[test]
    fn exact_accelerations_match_central_differences() {
        let (plan, problem) = problem_under(&Limits::default());
        let sphere = Trajectory::new(
            problem.dev,
            Family::Sphere,
            0.8,
            [
                Poly::from_slice(&[1.40, 0.06, -0.03]),
                Poly::from_slice(&[0.2, core::f64::consts::TAU, 0.5]),
                Poly::from_slice(&[0.3, 0.4, -0.6, 0.4]),
            ],
            0.0,
        )
        .unwrap();
        for traj in [plan.trajectory, sphere] {
            let grid: Vec<f64> = (1..200).map(|k| k as f64 / 200.0).collect();
            for (step, tol) in [
                (0.1 * problem.settings.accel_step, 1e-6),
                (problem.settings.accel_step, 1e-5),
            ] {
                let pairs: Vec<([f64; 3], [f64; 3])> = grid
                    .iter()
                    .map(|&tau| {
                        let p = traj.motion(tau * traj.duration).unwrap();
                        (
                            exact_accels(&problem, &traj, tau, &p).unwrap(),
                            actuator_accels(&traj, tau, step).unwrap(),
                        )
                    })
                    .collect();
                for i in 0..3 {
                    let peak = pairs.iter().fold(0.0f64, |m, (_, c)| m.max(c[i]));
                    assert!(peak > 0.1, "{:?} actuator {i}: peak {peak}", traj.family);
                    for (k, (exact, central)) in pairs.iter().enumerate() {
                        assert!(
                            (exact[i] - central[i]).abs() <= tol * peak,
                            "{:?} actuator {i} at tau {} (step {step}): {} vs {} (peak {peak})",
                            traj.family,
                            grid[k],
                            exact[i],
                            central[i]
                        );
                    }
                }
            }
        }
    }
}
