//! The trust-region loop of sequential convex programming: from an iterate, solve the
//! step's QP, accept the step or shrink the trust region by the ratio of actual to predicted
//! merit reduction (with a second-order correction), raise the penalty at infeasible
//! stationary points, and stop at a converged, stalled or (for a replan) first feasible
//! iterate. The θ3 rows around the extrema of θ3 grow with the iterates.

use super::linearize::Lin;
use super::subproblem::{RowHint, Stats, Step};
use super::transcribe::{Node, Problem};

/// Add rows for θ3 around each extremum in `taus`: a cluster of times spaced
/// `settings.cluster_spacing` within ±`settings.cluster_half_width`, so that when a step
/// moves the peak (by up to the half width) it still falls between rows close enough that
/// the overshoot there stays
/// below the back-off. Times closer than half a spacing to an existing row are skipped.
pub(super) fn add_extrema(problem: &Problem, extra: &mut Vec<Node>, taus: Vec<f64>) {
    let s = &problem.settings;
    let k = (s.cluster_half_width / s.cluster_spacing).round() as i32;
    for tau in taus {
        for j in -k..=k {
            let t = tau + f64::from(j) * s.cluster_spacing;
            if t > 0.0
                && t < 1.0
                && extra
                    .iter()
                    .all(|e| (e.tau - t).abs() > 0.5 * s.cluster_spacing)
            {
                extra.push(problem.node(t, 0.0));
            }
        }
    }
}

/// Most ψ projections of a trial step ([`projected_trial`]).
const PROJECTIONS: usize = 3;

/// A second-order correction without a QP: up to [`PROJECTIONS`] Gauss–Newton steps of the
/// trial point `trial` (ψ(tf) error `err`) onto ψ(tf) = ψf along the iterate's gradient
/// ([`Problem::psi_projection`]: a chord method, each step dividing the error by a factor
/// that grows as the trial step shrinks, about 11 at a step of 0.05 on Table I reversed),
/// stopping once `ratio` (the trust-region ratio of a point's values) reaches 0.75 or the
/// error stops halving. Returns the projected point with the best ratio, `None` if none
/// could be evaluated.
fn projected_trial(
    problem: &Problem,
    lin: &Lin,
    trial: &[f64],
    mut err: f64,
    extra: &[Node],
    ratio: impl Fn(&Lin) -> f64,
) -> Option<(Vec<f64>, f64)> {
    let mut point = trial.to_vec();
    let mut best: Option<(Vec<f64>, f64)> = None;
    for _ in 0..PROJECTIONS {
        let Some((next, at)) = problem.psi_projection(&point, err, &lin.psi_jac, extra) else {
            break;
        };
        let r = ratio(&at);
        if problem.settings.trace {
            eprintln!("projection: ratio {r:.3} psi {:.3e}", at.psi_err);
        }
        let halved = at.psi_err.abs() < 0.5 * err.abs();
        (point, err) = (next, at.psi_err);
        if best.as_ref().is_none_or(|b| r > b.1) {
            best = Some((point.clone(), r));
        }
        if r >= 0.75 || !halved {
            break;
        }
    }
    best
}

/// Outcome of an SCP run that did not converge.
pub(super) struct Stalled {
    pub(super) violation: f64,
    pub(super) psi_error: f64,
    pub(super) reason: String,
}

/// Run the trust-region loop from `c` (updated in place) until it converges, stalls or (with
/// `polish` off, a replan) meets the constraints; returns the evaluation of the final `c`.
/// `first`: the θ3 extremum rows and the linearisation (with gradients) at `c`, when the
/// caller has them.
pub(super) fn run_scp(
    problem: &Problem,
    c: &mut Vec<f64>,
    max_iter: usize,
    polish: bool,
    first: Option<(Vec<Node>, Lin)>,
    stats: &mut Stats,
) -> Result<Lin, Stalled> {
    let s = &problem.settings;
    let stalled = |lin: Option<&Lin>, reason: String| Stalled {
        violation: lin.map_or(f64::NAN, Lin::violation),
        psi_error: lin.map_or(f64::NAN, |l| l.psi_err),
        reason,
    };
    let (mut extra, first) = first.map_or_else(
        || {
            let mut extra = Vec::new();
            add_extrema(problem, &mut extra, problem.theta3_extrema(c));
            let lin = problem.linearize(c, true, &extra);
            (extra, lin)
        },
        |(extra, lin)| (extra, Some(lin)),
    );
    // Feasible with ψ within `settings.psi_accept` (not `settings.psi_tol`): what a run that
    // stops short of convergence (the iteration limit, a stall, a stationary point of the
    // penalty at `settings.mu_max`, or a collapsed trust region) is accepted with.
    let near_enough =
        |lin: &Lin| lin.violation() <= s.feas_tol && lin.psi_err.abs() <= s.psi_accept;
    // Feasible with ψ on target (`settings.psi_tol`): what convergence asks.
    let on_target = |lin: &Lin| lin.violation() <= s.feas_tol && lin.psi_err.abs() <= s.psi_tol;
    // A collapsed trust region ends the run: with its iterate if that is feasible (near
    // enough is reported as reaching the iteration limit).
    let collapsed = |lin: Lin, stats: &mut Stats| {
        if on_target(&lin) {
            return Ok(lin);
        }
        if near_enough(&lin) {
            stats.hit_iteration_limit = true;
            return Ok(lin);
        }
        Err(stalled(Some(&lin), "the trust region collapsed".into()))
    };
    let Some(mut lin) = first else {
        return Err(stalled(
            None,
            "the initial trajectory touches a singular set".into(),
        ));
    };
    // Without polishing, an iterate within `settings.replan_feas_tol` of the backed-off
    // bounds at the samples (inside the true bounds) that lands ψ within
    // `settings.psi_accept` is final; the dense verification decides.
    let meets =
        |lin: &Lin| lin.violation() <= s.replan_feas_tol() && lin.psi_err.abs() <= s.psi_accept;
    // The same, or a ψ projection from it that does (the projected iterate and its values
    // replace `c` and `lin`).
    let finished = |c: &mut Vec<f64>, lin: &mut Lin, extra: &[Node], stats: &mut Stats| {
        if meets(lin) {
            stats.first_feasible = true;
            return true;
        }
        if lin.violation() > s.replan_feas_tol() || lin.psi_err.abs() > s.project_psi {
            return false;
        }
        match problem.psi_projection(c, lin.psi_err, &lin.psi_jac, extra) {
            Some((projected, at)) if meets(&at) => {
                *c = projected;
                *lin = at;
                stats.iterations += 1;
                stats.first_feasible = true;
                true
            }
            _ => false,
        }
    };
    if !polish && finished(c, &mut lin, &extra, stats) {
        return Ok(lin);
    }
    let mut rho = if polish { s.rho0 } else { s.replan_rho0 };
    let mut hint = RowHint::default();
    let mut mu = s.mu0;
    let mut lambda_psi = 0.0;
    let tol_max = if polish {
        s.qp_tol_max
    } else {
        s.replan_qp_tol
    };
    let mut qp_tol = tol_max;
    let mut slow = 0;
    let mut loose = 0;
    let mut curvature = true;
    let mut iters = 0;
    while iters < max_iter {
        iters += 1;
        stats.iterations += 1;
        let merit = problem.merit(&lin, mu);
        let Some(Step { dc, model, lambda }) = problem.step(
            &lin,
            mu,
            rho,
            if curvature { lambda_psi } else { 0.0 },
            qp_tol,
            stats,
            &mut hint,
        ) else {
            rho *= 0.25;
            if rho < s.rho_min {
                return Err(stalled(
                    Some(&lin),
                    "the QP subproblem failed repeatedly".into(),
                ));
            }
            continue;
        };
        let pred = merit - model;
        let next_tol =
            (s.qp_tol_fraction * pred / merit.abs().max(1.0)).clamp(s.qp_tol_min, tol_max);
        let step_norm = dc.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if pred < -10.0 * qp_tol.max(s.opt_tol) * merit.abs().max(1.0) && step_norm >= 1e-13 {
            if s.trace {
                eprintln!("model worse than the iterate: pred {pred:.3e} step {step_norm:.3e}");
            }
            // The QP's curvature (with λψ ∇²ψ) saw a gain that the merit's model does not:
            // not a stationary point. The run goes on with the Gauss–Newton curvature alone
            // (the second-order correction below handles ψ's curvature); without it, the step
            // is too long.
            if curvature && lambda_psi != 0.0 {
                curvature = false;
                continue;
            }
            rho = 0.25 * rho.min(step_norm);
            if rho < s.rho_min {
                return collapsed(lin, stats);
            }
            continue;
        }
        if pred <= s.opt_tol * merit.abs().max(1.0) || step_norm < 1e-13 {
            let feasible = on_target(&lin);
            if feasible {
                return Ok(lin);
            }
            if mu >= s.mu_max {
                if near_enough(&lin) {
                    stats.hit_iteration_limit = true;
                    return Ok(lin);
                }
                return Err(stalled(
                    Some(&lin),
                    "stationary point of the penalty function that violates the constraints".into(),
                ));
            }
            mu *= 10.0;
            continue;
        }
        let mut trial: Vec<f64> = c.iter().zip(&dc).map(|(a, b)| a + b).collect();
        let trial_lin = problem.linearize(&trial, false, &extra);
        let mut ratio = match &trial_lin {
            Some(t) => (merit - problem.merit(t, mu)) / pred,
            None => -1.0,
        };
        let mut lambda = lambda;
        // At a feasible iterate a trial that fails usually fails on ψ's curvature alone (the
        // Maratos effect: the linearised ψ(tf) row holds, ψ(tf) itself misses by the
        // step's square). Projections onto ψ(tf) = ψf first; the QP correction below if
        // they do not rescue the step.
        let failed_feasible = ratio < 0.1 && lin.violation() <= s.feas_tol;
        if let Some(t) = trial_lin.as_ref().filter(|_| failed_feasible) {
            if let Some((point, r)) =
                projected_trial(problem, &lin, &trial, t.psi_err, &extra, |at| {
                    (merit - problem.merit(at, mu)) / pred
                })
            {
                if r > ratio {
                    ratio = r;
                    trial = point;
                }
            }
        }
        if ratio < 0.1 {
            // Second-order correction: re-solve with the constraint values at the trial point
            // minus their linear part, which steps back onto the curved constraints.
            if let Some(t) = &trial_lin {
                let (ineq0, psi0) = (lin.ineq.clone(), lin.psi_err);
                let nc = problem.nc;
                for (l, v) in lin.ineq.iter_mut().enumerate() {
                    let g = &lin.ineq_jac[l * nc..(l + 1) * nc];
                    *v = t.ineq[l] - g.iter().zip(&dc).map(|(a, b)| a * b).sum::<f64>();
                }
                lin.psi_err =
                    t.psi_err - lin.psi_jac.iter().zip(&dc).map(|(a, b)| a * b).sum::<f64>();
                let res = problem.step(&lin, mu, rho, lambda_psi, qp_tol, stats, &mut hint);
                lin.ineq = ineq0;
                lin.psi_err = psi0;
                if let Some(Step {
                    dc: dsoc,
                    lambda: l2,
                    ..
                }) = res
                {
                    let trial2: Vec<f64> = c.iter().zip(&dsoc).map(|(a, b)| a + b).collect();
                    if let Some(t2) = problem.linearize(&trial2, false, &extra) {
                        let r2 = (merit - problem.merit(&t2, mu)) / pred;
                        if r2 >= 0.1 {
                            ratio = r2;
                            trial = trial2;
                            lambda = l2;
                        }
                    }
                }
            }
        }
        if s.trace {
            eprintln!(
                "it {iters} merit {merit:.6e} obj {:.6e} viol {:.3e} psi {:.3e} pred {pred:.3e} ratio {ratio:.3} rho {rho:.3e} step {step_norm:.3e} mu {mu:.0e}",
                problem.objective_value(&lin),
                lin.violation(),
                lin.psi_err
            );
        }
        if ratio >= 0.1 {
            qp_tol = next_tol;
            lambda_psi = lambda;
            *c = trial;
            let feasible = on_target(&lin);
            let gain = ratio * pred;
            slow = if feasible && gain <= s.stall_tol * merit.abs().max(1.0) {
                slow + 1
            } else {
                0
            };
            // Keep every extremum seen (the set only grows), so that the rows of successive
            // iterates agree and the trust-region test compares like with like.
            add_extrema(problem, &mut extra, problem.theta3_extrema(c));
            lin = problem
                .linearize(c, true, &extra)
                .expect("an accepted iterate was evaluated before");
            if !polish && finished(c, &mut lin, &extra, stats) {
                return Ok(lin);
            }
            if ratio > 0.75 && step_norm > 0.9 * rho {
                rho = (2.0 * rho).min(s.rho_max);
            }
            if slow >= s.stall_iterations && on_target(&lin) {
                return Ok(lin);
            }
            // ψ creeping toward the target with no progress otherwise: stop once it is
            // within `settings.psi_accept`, as at the iteration limit (flagged the same way).
            loose = if near_enough(&lin) && gain <= s.stall_tol * merit.abs().max(1.0) {
                loose + 1
            } else {
                0
            };
            if loose >= s.loose_stall_iterations {
                stats.hit_iteration_limit = true;
                return Ok(lin);
            }
        } else {
            rho = 0.25 * rho.min(step_norm);
            qp_tol = (0.1 * qp_tol).max(s.qp_tol_min);
            if rho < s.rho_min {
                return collapsed(lin, stats);
            }
        }
    }
    if near_enough(&lin) {
        // Feasible (ψ within `settings.psi_accept`) but not proven stationary: the plan is still
        // verified below, and the report says how it ended and its end error.
        stats.hit_iteration_limit = true;
        return Ok(lin);
    }
    // Below the default limit the stop is likely the limit's, whatever follows in the message.
    let default = super::super::PlanOptions::default().max_iterations;
    let hint = if max_iter < default {
        format!(
            "; that is below the default of {default}, and a larger max_iterations may converge"
        )
    } else {
        String::new()
    };
    Err(stalled(
        Some(&lin),
        format!("no convergence in {max_iter} iterations, the max_iterations limit{hint}"),
    ))
}

#[cfg(test)]
mod tests {
    use super::super::transcribe::test_problem;
    use super::*;
    use crate::device::Device;
    use crate::planner::{check, Limits, Maneuver, PlanOptions};

    /// The projection correction is a chord method: from a trial step along ψ's level set at
    /// a point of Table I reversed that lands ψ (its linearised ψ(tf) row holds, ψ(tf) misses
    /// by the step's square), each Gauss–Newton step along that point's ψ gradient divides
    /// the ψ(tf) error by a factor that grows as the step shrinks (the gradient's change
    /// over the step), and the point returned is the one with the best ratio.
    #[test]
    fn projections_reduce_the_psi_error_by_the_steps_order() {
        let (dev, m, limits) = (
            Device::paper_laptop(),
            Maneuver::paper_reversed(),
            Limits::default(),
        );
        let opts = PlanOptions::default();
        let pre = check(&dev, &m, &limits).unwrap();
        let problem = test_problem(&dev, &m, &limits, &opts, &pre);
        // Newton on ψ alone from the Hermite start (0.84 rad off) to a point that lands it.
        let mut c = vec![0.0; problem.nc];
        let mut lin = problem.linearize(&c, true, &[]).unwrap();
        for _ in 0..8 {
            (c, _) = problem
                .psi_projection(&c, lin.psi_err, &lin.psi_jac, &[])
                .unwrap();
            lin = problem.linearize(&c, true, &[]).unwrap();
        }
        assert!(lin.psi_err.abs() < 1e-12, "{}", lin.psi_err);
        let g = &lin.psi_jac;
        let gg: f64 = g.iter().map(|x| x * x).sum();
        let mut d: Vec<f64> = (0..problem.nc).map(|k| (k * 7 % 5) as f64 - 2.0).collect();
        let dg: f64 = d.iter().zip(g).map(|(a, b)| a * b).sum();
        d.iter_mut().zip(g).for_each(|(x, b)| *x -= dg / gg * b);
        let projected = |size: f64| {
            let scale = size / d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let trial: Vec<f64> = c.iter().zip(&d).map(|(a, x)| a + x * scale).collect();
            let at = problem.linearize(&trial, false, &[]).unwrap();
            let mut errors = vec![at.psi_err.abs()];
            let (mut point, mut err) = (trial.clone(), at.psi_err);
            for _ in 0..PROJECTIONS {
                let (next, a) = problem.psi_projection(&point, err, g, &[]).unwrap();
                (point, err) = (next, a.psi_err);
                errors.push(err.abs());
            }
            let rates: Vec<f64> = errors.windows(2).map(|w| w[1] / w[0]).collect();
            (trial, at.psi_err, point, errors, rates)
        };
        let (trial, err0, last, errors, rates) = projected(0.05);
        let (.., small) = projected(0.025);
        // The step's square: half the step, a quarter of the error.
        let quarter = projected(0.025).3[0] / errors[0];
        assert!((0.2..0.3).contains(&quarter), "{quarter}");
        // Linear convergence at a rate proportional to the step.
        for (r, q) in rates.iter().zip(&small) {
            assert!(*r < 0.2, "{rates:?}");
            assert!((1.6..2.5).contains(&(r / q)), "{rates:?} {small:?}");
        }
        // The returned point is the last one, whose ratio (here: minus its error) is best.
        let (best, r) =
            projected_trial(&problem, &lin, &trial, err0, &[], |a| -a.psi_err.abs()).unwrap();
        assert_eq!(r, -errors[PROJECTIONS]);
        assert_eq!(best, last);
    }
}
