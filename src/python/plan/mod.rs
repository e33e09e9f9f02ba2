//! Bindings of the planner: `Maneuver`, `Limits`, `Plan`, `plan`, `check`, `min_duration`,
//! `speed_limit_analysis`, `psi_reach` and the planner's exceptions. The solve runs with the GIL released.
//!
//! This file holds the functions and the parsing of their options; the classes, the
//! conversion of errors and reports, and the pickling of a plan are in the submodules.

mod errors;
mod limits;
mod maneuver;
mod pickle;
mod plan_class;
mod report;
mod settings;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::arrays::{count, not_a_bool, not_an_integer, real, IntArg, Real};
use super::device::PyDevice;
use super::errors::{catch_panic, internal_error, parameter_error};
use super::interrupt;
use crate::device::Device;
use crate::planner::{
    self, Limits, Maneuver, Objective, PlanError, PlanOptions, PlannerSettings, Regularity,
};
use crate::trajectory::Family;
pub(crate) use errors::plan_error;
use errors::ConvergenceError;
pub(crate) use limits::PyLimits;
pub(crate) use maneuver::PyManeuver;
use pickle::restore_plan;
pub(crate) use plan_class::PyPlan;
use report::speed_report_dict;
pub(crate) use settings::PySettings;

/// The Sphere family's extra turns of α (its range is the core's to check).
fn winding_count(py: Python<'_>, value: &IntArg) -> PyResult<i32> {
    match value {
        IntArg::Small(v) => i32::try_from(*v)
            .map_err(|_| parameter_error(py, format!("windings = {v} is out of range"))),
        IntArg::Large(text) => Err(parameter_error(
            py,
            format!("windings = {text} is out of range"),
        )),
        IntArg::Bool(b) => Err(not_a_bool(py, "windings", "an integer", *b)),
        IntArg::Other { repr, type_name } => Err(not_an_integer("windings", repr, type_name)),
    }
}

/// "'a', 'b' or 'c'" from a list of names.
fn one_of(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// A [`Family`] from its name.
fn family_of(py: Python<'_>, name: &str) -> PyResult<Family> {
    Family::from_name(name).ok_or_else(|| {
        parameter_error(
            py,
            format!(
                "family must be {}, got {name:?}",
                one_of(&Family::ALL.map(Family::name))
            ),
        )
    })
}

/// A [`Regularity`] from its name.
pub(crate) fn regularity_of(py: Python<'_>, name: &str) -> PyResult<Regularity> {
    Regularity::from_name(name).ok_or_else(|| {
        parameter_error(
            py,
            format!(
                "regularity must be {}, got {name:?}",
                one_of(&Regularity::ALL.map(Regularity::name))
            ),
        )
    })
}

/// An [`Objective`] from its name.
fn objective_of(py: Python<'_>, name: &str) -> PyResult<Objective> {
    Objective::from_name(name).ok_or_else(|| {
        parameter_error(
            py,
            format!(
                "objective must be {}, got {name:?}",
                one_of(&Objective::ALL.map(Objective::name))
            ),
        )
    })
}

/// The options of a plan call from its keywords: the names and counts checked by the core
/// (`PlanOptions::validate`), the settings' defaults when `settings` is None.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_options(
    py: Python<'_>,
    family: &str,
    objective: &str,
    samples: &IntArg,
    degree: &IntArg,
    max_iterations: &IntArg,
    windings: &IntArg,
    regularity: &str,
    settings: Option<&PySettings>,
) -> PyResult<PlanOptions> {
    let opts = PlanOptions {
        family: family_of(py, family)?,
        objective: objective_of(py, objective)?,
        samples: count(py, "samples", samples)?,
        degree: count(py, "degree", degree)?,
        max_iterations: count(py, "max_iterations", max_iterations)?,
        wrap_psi: true,
        retry_degree: true,
        windings: winding_count(py, windings)?,
        regularity: regularity_of(py, regularity)?,
        settings: settings.map_or_else(PlannerSettings::default, |s| s.inner),
    };
    opts.validate().map_err(|e| plan_error(py, e))?;
    Ok(opts)
}

/// The options of the speed-limit analyses: the given family and regularity, the energy
/// objective (the analyses set their own).
fn analysis_options(
    py: Python<'_>,
    (family, regularity): (&str, &str),
    [samples, degree, max_iterations]: [&IntArg; 3],
    settings: Option<&PySettings>,
) -> PyResult<PlanOptions> {
    plan_options(
        py,
        family,
        "energy",
        samples,
        degree,
        max_iterations,
        &IntArg::Small(0),
        regularity,
        settings,
    )
}

/// A speed analysis (`what`, [`planner::speed_limit_analysis`] or [`planner::min_duration`])
/// of `maneuver` on `device` under `limits`, through [`run_planner`].
fn run_analysis<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    opts: PlanOptions,
    analysis: fn(&Device, &Maneuver, &Limits, &PlanOptions) -> Result<T, PlanError>,
) -> PyResult<T> {
    let (dev, m, lim) = (device.inner, maneuver.inner, limits.inner);
    run_planner(py, what, move || analysis(&dev, &m, &lim, &opts))
}

/// Run a planner call with the interpreter detached and Ctrl-C checked every 50 ms
/// (`interrupt::run`), converting a panic into an internal `FlatfallError` and a planner
/// error into its Python exception.
fn run_planner<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    work: impl FnOnce() -> Result<T, PlanError> + Send + 'static,
) -> PyResult<T> {
    interrupt::run(py, what, work, |_| Ok(()), None)?.map_err(|e| plan_error(py, e))
}

/// [`run_planner`] on a device, a maneuver and optional limits (the defaults when `None`).
fn run_on<T: Send + 'static>(
    py: Python<'_>,
    what: &str,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    work: impl FnOnce(&Device, &Maneuver, &Limits) -> Result<T, PlanError> + Send + 'static,
) -> PyResult<T> {
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    run_planner(py, what, move || work(&dev, &m, &lim))
}

fn limits_of(l: Option<&PyLimits>) -> Limits {
    l.map_or_else(Limits::default, |l| l.inner)
}

/// Plan a maneuver under limits by sequential convex programming (Clarabel QPs); raises
/// InfeasibleError (with the numbers) when no trajectory exists or a speed limit cannot be met.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None, *, family="angles", objective="energy", samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200), warm_start=None, windings=IntArg::Small(0), regularity="auto", settings=None))]
#[pyo3(
    text_signature = "(device, maneuver, limits=None, *, family=\"angles\", objective=\"energy\", samples=100, degree=4, max_iterations=200, warm_start=None, windings=0, regularity=\"auto\", settings=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    family: &str,
    objective: &str,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
    warm_start: Option<&PyPlan>,
    windings: IntArg,
    regularity: &str,
    settings: Option<&PySettings>,
) -> PyResult<PyPlan> {
    let opts = plan_options(
        py,
        family,
        objective,
        &samples,
        &degree,
        &max_iterations,
        &windings,
        regularity,
        settings,
    )?;
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    let warm = warm_start.map(|p| p.inner.coefficients.clone());
    run_planner(py, "plan", move || {
        planner::plan_warm(&dev, &m, &lim, &opts, warm.as_deref())
    })
    .map(|inner| PyPlan { inner, device: dev })
}

/// Replan in flight: `maneuver` starts at time `t0` of `previous` (typically from a state
/// measured there); warm-started from the tail of `previous`, the smallest change of it that
/// meets the constraints, verified like any plan (report status "feasible"). Options
/// (family, degree, settings) are those of `previous`, and so are the limits unless
/// `limits` is given. The maneuver lasts the time left, `previous.duration - t0`.
#[pyfunction]
#[pyo3(signature = (device, maneuver, previous, t0, limits=None))]
pub(crate) fn replan(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    previous: &PyPlan,
    t0: Real,
    limits: Option<&PyLimits>,
) -> PyResult<PyPlan> {
    let t0 = real(py, "t0", t0)?;
    let lim = limits.map_or(previous.inner.limits, |l| l.inner);
    let (dev, m) = (device.inner, maneuver.inner);
    let (opts, prev) = (previous.inner.options, previous.inner.trajectory);
    run_planner(py, "replan", move || {
        planner::replan(&dev, &m, &lim, &opts, &prev, t0)
    })
    .map(|inner| PyPlan { inner, device: dev })
}

/// The feasibility pre-check only: a `CheckResult` of its figures, or InfeasibleError.
/// `regularity` and `family` as for `plan`; its `regularity` is the one a plan would keep and
/// its `flat_inverse` is None where the paper's PD could fly such a plan, else why not.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None, *, regularity="auto", family="angles"))]
pub(crate) fn check(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
    regularity: &str,
    family: &str,
) -> PyResult<super::results::CheckResult> {
    let regularity = regularity_of(py, regularity)?;
    let family = family_of(py, family)?;
    // A few evaluations of the model: run inline, without the thread of `run_planner`.
    let (dev, m, lim) = (device.inner, maneuver.inner, limits_of(limits));
    let pre = py
        .detach(|| catch_panic(|| planner::check_with(&dev, &m, &lim, regularity, family)))
        .map_err(|msg| internal_error("check", &msg))?
        .map_err(|e| plan_error(py, e))?;
    let flat = planner::flat_inverse_condition(&device.inner, &maneuver.inner)
        .err()
        .map(|e| e.to_string());
    Ok(super::results::CheckResult::of(&pre, flat))
}

/// Minimum-peak analysis: the min-max plan's peaks and the minimum duration and drop height
/// at which the speed limits hold.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits, *, family="angles", regularity="auto", samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200), settings=None))]
#[pyo3(
    text_signature = "(device, maneuver, limits, *, family=\"angles\", regularity=\"auto\", samples=100, degree=4, max_iterations=200, settings=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn speed_limit_analysis<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    family: &str,
    regularity: &str,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
    settings: Option<&PySettings>,
) -> PyResult<Bound<'py, PyDict>> {
    let counts = [&samples, &degree, &max_iterations];
    let opts = analysis_options(py, (family, regularity), counts, settings)?;
    let r = run_analysis(
        py,
        "speed_limit_analysis",
        device,
        maneuver,
        limits,
        opts,
        planner::speed_limit_analysis,
    )?;
    speed_report_dict(py, &r)
}

/// The shortest fall (and drop height) meeting the speed limits, with the plan there.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits, *, family="angles", regularity="auto", samples=IntArg::Small(100), degree=IntArg::Small(4), max_iterations=IntArg::Small(200), settings=None))]
#[pyo3(
    text_signature = "(device, maneuver, limits, *, family=\"angles\", regularity=\"auto\", samples=100, degree=4, max_iterations=200, settings=None)"
)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn min_duration<'py>(
    py: Python<'py>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: &PyLimits,
    family: &str,
    regularity: &str,
    samples: IntArg,
    degree: IntArg,
    max_iterations: IntArg,
    settings: Option<&PySettings>,
) -> PyResult<Bound<'py, PyDict>> {
    let counts = [&samples, &degree, &max_iterations];
    let opts = analysis_options(py, (family, regularity), counts, settings)?;
    let dev = device.inner;
    let r = run_analysis(
        py,
        "min_duration",
        device,
        maneuver,
        limits,
        opts,
        planner::min_duration,
    )?;
    let d = speed_report_dict(py, &r.analysis)?;
    d.set_item(
        "plan",
        PyPlan {
            inner: r.plan,
            device: dev,
        },
    )?;
    Ok(d)
}

/// Which ψ turns any admissible path of the maneuver makes (planner::psi_reach): a bound
/// independent of the trajectory family. A `PsiReach` of its figures (radians), or
/// InfeasibleError from the pre-check.
#[pyfunction]
#[pyo3(signature = (device, maneuver, limits=None))]
pub(crate) fn psi_reach(
    py: Python<'_>,
    device: &PyDevice,
    maneuver: &PyManeuver,
    limits: Option<&PyLimits>,
) -> PyResult<super::results::PsiReachResult> {
    let r = run_on(
        py,
        "psi_reach",
        device,
        maneuver,
        limits,
        planner::psi_reach,
    )?;
    Ok(super::results::PsiReachResult::of(&r))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConvergenceError", m.py().get_type::<ConvergenceError>())?;
    m.add_class::<PyManeuver>()?;
    m.add_class::<PyLimits>()?;
    m.add_class::<PyPlan>()?;
    m.add_class::<PySettings>()?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(replan, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(speed_limit_analysis, m)?)?;
    m.add_function(wrap_pyfunction!(min_duration, m)?)?;
    m.add_function(wrap_pyfunction!(psi_reach, m)?)?;
    m.add_function(wrap_pyfunction!(restore_plan, m)?)?;
    m.add_function(wrap_pyfunction!(settings::planner_vocabulary, m)?)?;
    Ok(())
}
