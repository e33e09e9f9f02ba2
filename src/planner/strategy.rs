//! The planner's entry points and its fallback strategy: [`plan`], [`plan_warm`] and
//! [`replan`] run one SCP solve, and when it finds no plan the strategy explains or retries:
//! the speed-limit analysis, the geometric bound on the ψ turn, the Sphere family's tries, a
//! richer degree, the actuator analysis, a relaxed ḟ13 margin, and under
//! [`Regularity::Auto`] the same maneuver keeping only D of one sign.

use super::feasibility::{check_with, Precheck};
use super::reach::{psi_reach_checked, tumble_windings, unreachable_error};
use super::scp::{peak_scales, solve, sphere_degree, sphere_tries, Warm};
use super::speed;
use super::{
    Attempt, Condition, Limits, Maneuver, Plan, PlanError, PlanOptions, Regularity, Violated,
};
use crate::device::Device;
use crate::sphere::SphereFrame;
use crate::trajectory::{wrap_pi, Family, Trajectory};

/// [`plan`] without the actuator analysis on failure, and with the speed analysis's figure
/// unconfirmed: the confirming plans of [`crate::planner::actuator_analysis`] and
/// [`crate::planner::speed_limit_analysis`], which succeed where [`plan`] does.
pub(super) fn plan_unanalysed(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    plan_with(dev, m, limits, opts, Warm::Cold, true, false)
}

/// Plan a maneuver: pre-check, SCP, dense verification. When speed limits are set and cannot
/// be met, the error is [`PlanError::SpeedLimit`] with the minimum achievable peaks and the
/// minimum duration, never a plan that violates them.
pub fn plan(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    plan_warm(dev, m, limits, opts, None)
}

/// [`plan`] starting from the free coefficients of an earlier plan (same options).
pub fn plan_warm(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    warm: Option<&[f64]>,
) -> Result<Plan, PlanError> {
    if opts.windings != 0 && opts.family != Family::Sphere {
        return Err(PlanError::InvalidInput {
            what: "windings",
            message: format!(
                "windings = {} asks for extra turns of the sphere family's azimuth; the {} \
                 family has none and would plan as if it were 0: plan with the sphere family, \
                 or leave windings at 0 (where its paths miss the turn, the angles family falls \
                 back on the sphere family and its windings by itself)",
                opts.windings,
                opts.family.name()
            ),
        });
    }
    plan_with(dev, m, limits, opts, warm.into(), true, true)
}

/// Replan in flight: [`plan`] the maneuver `m`, which starts at time `t0` (s) of the earlier
/// trajectory `previous` (typically from a state measured there), warm-started from the part
/// of `previous` after `t0` fitted to the new basis. `m.duration` is the time left,
/// `previous.duration − t0` (an [`PlanError::InvalidInput`] otherwise). When `m` starts and ends where `previous` does at t0 and at its end,
/// the warm start already meets every constraint `previous` met.
///
/// A replan in flight needs a feasible plan now more than the optimal one later, so it
/// differs from [`plan`] in three ways: its objective is the smallest change ½‖c − c0‖² of
/// the carried-over coefficients c0 (not the energy); it stops at the first iterate that
/// meets the constraints at the samples (within half the back-off, inside the true bounds)
/// and lands ψ within 1e-5 rad (5.7e-4°; the next replan or the tracking takes up the
/// rest), which the dense verification then checks as for any plan (status `"feasible"`); its ḟ13 requirement is capped at 90 % of what `previous` has at the same
/// time, so that it never asks for more flat-map margin than its predecessor had. It keeps
/// the constraint samples' density in time: `opts.samples` × `m.duration` /
/// `previous.duration`, at least 24, for its dense verification grid (10× that count, as a
/// plan's), and solves on half of them (`settings.replan_sample_fraction`, at least
/// `settings.min_replan_samples`), its QPs to a looser tolerance
/// (`settings.replan_qp_tol`): points the fewer samples miss join them as in any refinement.
pub fn replan(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    previous: &Trajectory,
    t0: f64,
) -> Result<Plan, PlanError> {
    if !(t0.is_finite() && (0.0..previous.duration).contains(&t0)) {
        return Err(PlanError::InvalidInput {
            what: "t0",
            message: format!(
                "t0 must be a time of the previous plan, in [0, {}) s, got {t0}",
                previous.duration
            ),
        });
    }
    let left = previous.duration - t0;
    if (m.duration - left).abs() > 1e-9 * previous.duration.max(1.0) {
        return Err(PlanError::InvalidInput {
            what: "duration",
            message: format!(
                "a replan at t0 = {t0} s lands when the previous plan does: the maneuver's \
                 duration must be the time left, {left} s (the previous plan's {} s less t0), \
                 got {} s",
                previous.duration, m.duration
            ),
        });
    }
    // The same sample density in time as `previous` (the counts telescope along a chain of
    // replans, so density stays that of the first plan).
    let fraction = (m.duration / previous.duration).clamp(0.0, 1.0);
    let samples = ((opts.samples as f64 * fraction).round() as usize).clamp(
        opts.settings.min_replan_samples.min(opts.samples),
        opts.samples,
    );
    let mut opts = PlanOptions { samples, ..*opts };
    if previous.family == Family::Sphere {
        // α ends where the previous plan's does: its remaining turns from t0, counted from
        // the measured start's azimuth (see [`Problem::fit_tail`]).
        let frame = SphereFrame::of(dev);
        let alpha = |tau: f64| previous.channels[1].eval(tau)[0];
        let (_, a_start) = frame.chi_alpha(m.start[1], m.start[2]);
        let (_, a_end) = frame.chi_alpha(m.end[1], m.end[2]);
        let remaining = alpha(1.0) - alpha(t0 / previous.duration);
        let short = wrap_pi(a_end - a_start);
        opts.windings = ((remaining - short) / core::f64::consts::TAU).round() as i32;
    }
    // ψ modulo a turn: a tumble's measured ψ may have wound past the bound beyond which an
    // angle looks like degrees. Whole turns taken off the start change no constraint (the
    // replan aims at the ψf + 2πk its tail lands nearest; without `wrap_psi` the end loses
    // them too); the plan's ψ gets them back.
    let shift = (m.start[0] / core::f64::consts::TAU).round() * core::f64::consts::TAU;
    let mut shifted = *m;
    shifted.start[0] -= shift;
    if !opts.wrap_psi {
        shifted.end[0] -= shift;
    }
    let mut p = plan_with(
        dev,
        &shifted,
        limits,
        &opts,
        Warm::Tail(previous, t0),
        true,
        true,
    )?;
    if shift != 0.0 {
        if p.trajectory.family.psi_by_quadrature() {
            p.trajectory.psi_knots.iter_mut().for_each(|x| *x += shift);
        } else {
            // The flat-output family: ψ = y3 + f13 θ3 (eq. 16).
            p.trajectory.channels[2].coeffs[0] += shift;
        }
        p.maneuver = *m;
    }
    Ok(p)
}

/// [`plan_tries`], and under [`Regularity::Auto`], where it kept the flat inverse regular and
/// found no plan (the ψ turn out of reach of paths with D monotone, or no convergence), the
/// same maneuver with D of one sign only ([`Regularity::DSign`]): paths that may turn back
/// in D reach turns the monotone ones cannot, and need no tumble. The plan's options then
/// say `DSign`, so that replans of it keep it; the paper's PD cannot fly it
/// ([`Plan::check_flat_pd`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn plan_with(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    warm: Warm,
    relax_margin: bool,
    analyse: bool,
) -> Result<Plan, PlanError> {
    // The pre-check, once per plan call: every try below plans the same maneuver.
    let pre = check_with(dev, m, limits, opts.regularity, opts.family)?;
    let result = kept_d_tries(dev, m, limits, opts, &pre, warm, relax_margin, analyse);
    let fallback = opts.regularity == Regularity::Auto
        && opts.family != Family::FlatOutputs
        && !matches!(warm, Warm::Tail(..))
        && match &result {
            Err(PlanError::NotConverged { .. }) => true,
            Err(PlanError::Infeasible(r)) => r.condition() == Condition::PsiTurn,
            _ => false,
        };
    if !fallback {
        return result;
    }
    // In the Angles family, whatever the family asked for (the report says which planned);
    // windings belong to the Sphere family alone.
    let d_sign = PlanOptions {
        regularity: Regularity::DSign,
        family: Family::Angles,
        windings: 0,
        ..*opts
    };
    // What D of one sign needs, the pre-check of the regularity asked for has checked.
    let d_sign_pre = Precheck {
        regularity: Regularity::DSign,
        ..pre
    };
    match kept_d_tries(
        dev,
        m,
        limits,
        &d_sign,
        &d_sign_pre,
        Warm::Cold,
        relax_margin,
        analyse,
    ) {
        Ok(p) => Ok(p),
        Err(PlanError::NotConverged { .. }) => result.map_err(|e| noted(e, [Attempt::DSign])),
        Err(other) => Err(other),
    }
}

/// [`plan_tries`], and for a plan (not a replan in flight) that keeps D of one sign, first
/// with the D margin [`crate::planner::PlannerSettings::d_keep`] in place of
/// `limits.flat_margin` where it is the larger: a path that keeps farther from D = 0 (where
/// the rotor speeds grow as 1/D) is one a closed loop on a model a few percent off lands
/// more often. That try runs without the analyses of a failure; where it finds no plan, the
/// tries with `limits` as given decide, as without it.
#[allow(clippy::too_many_arguments)]
fn kept_d_tries(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    pre: &Precheck,
    warm: Warm,
    relax_margin: bool,
    analyse: bool,
) -> Result<Plan, PlanError> {
    let keep = opts.settings.d_keep;
    if pre.regularity == Regularity::DSign
        && keep > limits.flat_margin
        && !matches!(warm, Warm::Tail(..))
    {
        let kept = Limits {
            flat_margin: keep,
            ..*limits
        };
        if let Ok(p) = plan_tries(dev, m, &kept, opts, pre, warm, false, false) {
            return Ok(p);
        }
    }
    plan_tries(dev, m, limits, opts, pre, warm, relax_margin, analyse)
}

/// One regularity's tries: the family asked for, then the fallbacks below.
/// `relax_margin`: when the ḟ13 margin stops the plan, try it divided by
/// [`crate::planner::PlannerSettings::flat_margin_relax`] (a fifth; see the end).
/// `analyse`: when the actuator limits stop the plan, say what they would need (see
/// [`crate::planner::actuator_analysis`]), and confirm the speed analysis's shortest fall by
/// a plan there (see [`crate::planner::speed_limit_analysis`]); the analyses' own confirming
/// plans do neither.
/// The device's actuator limits apply on top of `limits` ([`Limits::applied`]). `pre`: the
/// pre-check of `m` under `opts.regularity` ([`check_with`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn plan_tries(
    dev: &Device,
    m: &Maneuver,
    limits: &Limits,
    opts: &PlanOptions,
    pre: &Precheck,
    warm: Warm,
    relax_margin: bool,
    analyse: bool,
) -> Result<Plan, PlanError> {
    let limits = &limits.applied(dev);
    let scales = peak_scales(limits, None);
    let first = solve(dev, m, limits, opts, pre, scales, warm);
    let accel_limited = limits.accel.iter().any(Option::is_some);
    // Speed limits that even the min-max plan exceeds explain a failed plan before any other
    // family is tried (on the reversed Table I under 60 rad/s those tries took 10 s and
    // could not succeed): report the min-max plan's peak and the duration at which the
    // limits hold (confirmed by a plan there with `analyse`; the analysis's own confirming
    // plans, tries whose error is not reported and replans in flight, which no one plans
    // again, leave it unconfirmed). Any other outcome of the analysis is kept for the end.
    let limited = limits.speed.iter().any(Option::is_some);
    let mut analysis = None;
    if limited && !accel_limited && matches!(first, Err(PlanError::NotConverged { .. })) {
        let confirm = analyse && !matches!(warm, Warm::Tail(..));
        match speed::analyse(dev, m, limits, opts, confirm) {
            Ok(report) if report.min_peak_ratio > 1.0 => {
                return Err(PlanError::SpeedLimit(Box::new(report)));
            }
            other => analysis = Some(other),
        }
    }
    // A plan (not a replan in flight) that missed ψf: ask the geometric bound whether any
    // admissible path makes the turn before trying a richer family.
    // The bound and the Sphere family are for paths along which D is monotone (asked only
    // of a run that missed ψ: the pre-check is not run again for every plan).
    let monotone = || pre.regularity == Regularity::FlatInverse;
    let reach = match (&first, warm) {
        (Err(PlanError::NotConverged { psi_error, .. }), Warm::Cold | Warm::Coefficients(_))
            if psi_error.abs() > opts.settings.psi_off && monotone() =>
        {
            let r = psi_reach_checked(dev, m, limits);
            if !r.reachable() {
                return Err(unreachable_error(&r, limits));
            }
            Some(r)
        }
        _ => None,
    };
    // The turn is reachable but these paths in θ, φ missed it: the paths that make it often
    // tumble (see the bound's tilt), which paths in (χ, α) follow with D monotone. Try the
    // Sphere family at the lowest degree whose χ polynomial can brake from the boundary rates
    // of D (see [`sphere_degree`]): α the shorter way round, then the windings with which a
    // tumble can land (see [`tumble_windings`]), then richer polynomials (see
    // [`sphere_tries`]; the plan's options record the family, degree and windings used).
    let sphere_tried = reach.is_some() && opts.family == Family::Angles && opts.retry_degree;
    let mut sphere_attempt = None;
    if sphere_tried {
        match sphere_degree(&SphereFrame::of(dev), m, limits, opts) {
            Ok(degree) => {
                let windings = tumble_windings(dev, m, limits);
                let tries = sphere_tries(degree, &windings, opts.settings.sphere_windings);
                for &(degree, windings) in &tries {
                    let sphere = PlanOptions {
                        family: Family::Sphere,
                        degree,
                        windings,
                        retry_degree: false,
                        ..*opts
                    };
                    if let Ok(p) = solve(dev, m, limits, &sphere, pre, scales, Warm::Cold) {
                        return Ok(p);
                    }
                }
                sphere_attempt = Some(Attempt::Sphere { tries });
            }
            Err((floor, rates)) => sphere_attempt = Some(Attempt::SphereNotTried { floor, rates }),
        }
    }
    // A richer family often finds the path that the paper's degree misses: retry once with
    // p_k2 two degrees higher before giving up (the plan's options record the degree used).
    let result = match first {
        Err(PlanError::NotConverged { .. }) if opts.retry_degree && opts.degree + 2 <= 10 => {
            let richer = PlanOptions {
                degree: opts.degree + 2,
                retry_degree: false,
                ..*opts
            };
            let again = match warm {
                Warm::Tail(..) => warm,
                _ => Warm::Cold,
            };
            solve(dev, m, limits, &richer, pre, scales, again).or_else(|_| {
                first.map_err(|e| {
                    noted(
                        e,
                        [Attempt::RicherDegree {
                            degree: richer.degree,
                        }],
                    )
                })
            })
        }
        other => other,
    };
    let result = match (result, reach) {
        (Err(e @ PlanError::NotConverged { .. }), Some(r)) => Err(noted(
            e,
            core::iter::once(Attempt::PsiBound(r)).chain(sphere_attempt),
        )),
        (other, _) => other,
    };
    // The analysis ran when the first run failed under speed limits; if it found them
    // achievable and every other try failed too, plan from its min-peak solution. If the
    // analysis failed itself, the error says so after the plan's own.
    let result = match (result, analysis) {
        (Err(PlanError::NotConverged { .. }), Some(Ok(report))) => solve(
            dev,
            m,
            limits,
            opts,
            pre,
            scales,
            Warm::Coefficients(&report.min_peak_coefficients),
        ),
        (Err(e @ PlanError::NotConverged { .. }), Some(Err(a))) => {
            Err(noted(e, [Attempt::SpeedAnalysis(Box::new(a))]))
        }
        (other, _) => other,
    };
    // Acceleration limits (the motors' torques) under which no try planned: what each
    // actuator would need, and the shortest fall that meets them all, confirmed by a plan.
    let result = match result {
        Err(PlanError::NotConverged { .. })
            if accel_limited && analyse && !matches!(warm, Warm::Tail(..)) =>
        {
            let report = crate::planner::actuation::actuator_analysis(dev, m, limits, opts)?;
            if !report.fits() {
                // The analysis plans down from a longer fall: its shortest plan, time-scaled
                // to this one, is one more start (a plan at the fall it reports would
                // otherwise be refused from the cold start that missed it).
                if let Some(shortest) = &report.confirmed {
                    if let Ok(p) = super::actuation::continued(dev, m, limits, shortest) {
                        return Ok(p);
                    }
                }
                return Err(PlanError::ActuatorLimits(Box::new(report)));
            }
            result
        }
        other => other,
    };
    // The ḟ13 margin keeps the flat inverse (eq. 15) regular; it is a choice, not physics.
    // When it is what stops a plan, say whether a fifth of it (`settings.flat_margin_relax`)
    // would do (the same planning,
    // once), so that the caller knows what to relax. It may hold a plan up while another
    // constraint is the worst at the last iterate: a run that met ψf but stopped with θ3 far
    // out of its range planned at a fifth of the margin (sweep seed 42, case 142), so a
    // stopped run that met ψf is asked the same.
    match result {
        Err(
            e @ PlanError::NotConverged {
                psi_error,
                constraint: Some(kind),
                ..
            },
        ) if relax_margin
            && (kind == Violated::FlatMargin
                || (psi_error.abs() <= opts.settings.psi_off
                    && !matches!(kind, Violated::Speed(_))))
            && limits.flat_margin / opts.settings.flat_margin_relax
                >= crate::planner::FLAT_MARGIN_MIN
            && !matches!(warm, Warm::Tail(..)) =>
        {
            let relaxed = Limits {
                flat_margin: limits.flat_margin / opts.settings.flat_margin_relax,
                ..*limits
            };
            let verdict = Attempt::RelaxedMargin {
                flat_margin: relaxed.flat_margin,
                relax: opts.settings.flat_margin_relax,
                min_abs_f13_dot: plan_tries(
                    dev,
                    m,
                    &relaxed,
                    opts,
                    pre,
                    Warm::Cold,
                    false,
                    analyse,
                )
                .ok()
                .map(|p| p.report.min_abs_f13_dot),
            };
            Err(noted(e, [verdict]))
        }
        other => other,
    }
}

/// `e` with `tried` appended to its attempts if it is a [`PlanError::NotConverged`].
pub(super) fn noted(mut e: PlanError, tried: impl IntoIterator<Item = Attempt>) -> PlanError {
    if let PlanError::NotConverged { attempts, .. } = &mut e {
        attempts.extend(tried);
    }
    e
}
