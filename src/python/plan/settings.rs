//! `flatfall.PlannerSettings`: the planner's tuning ([`PlannerSettings`]) as a frozen Python
//! class with one keyword per field and the core's defaults, checked by the core's
//! `PlannerSettings::validate`; and `_planner_vocabulary`, the names and ranges of the
//! planner's options, which the scenario loader takes from here instead of copying them.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::plan_error;
use crate::planner::{
    Objective, PlannerSettings, Regularity, DEGREE_RANGE, MAX_ITERATIONS_RANGE, SAMPLES_RANGE,
    WINDINGS_RANGE,
};
use crate::python::arrays::{count, real, IntArg, Real};
use crate::trajectory::Family;

/// The value a Python keyword of the class takes for a field of type `$ty`.
macro_rules! arg_type {
    (f64) => {
        Real
    };
    (usize) => {
        IntArg
    };
    (bool) => {
        bool
    };
}

/// The field's value from its Python keyword.
macro_rules! from_arg {
    ($py:ident, $name:ident, f64) => {
        real($py, concat!("settings.", stringify!($name)), $name)?
    };
    ($py:ident, $name:ident, usize) => {
        count($py, concat!("settings.", stringify!($name)), &$name)?
    };
    ($py:ident, $name:ident, bool) => {
        $name
    };
}

/// The field's value as a default keyword: what `__reduce__` and `replace` pass back.
macro_rules! to_arg {
    ($v:expr, f64) => {
        Real::Number($v)
    };
    ($v:expr, usize) => {
        IntArg::Small($v as i64)
    };
    ($v:expr, bool) => {
        $v
    };
}

/// A field's value as Python writes it.
trait ReprValue {
    fn repr(&self) -> String;
}

impl ReprValue for f64 {
    fn repr(&self) -> String {
        format!("{self:?}")
    }
}

impl ReprValue for usize {
    fn repr(&self) -> String {
        self.to_string()
    }
}

impl ReprValue for bool {
    fn repr(&self) -> String {
        (if *self { "True" } else { "False" }).to_string()
    }
}

/// The class, from the list of [`PlannerSettings`]' fields: a missing or extra field does
/// not compile (the struct literal names every field).
macro_rules! settings_class {
    ($($(#[doc = $doc:literal])* $name:ident: $ty:tt),* $(,)?) => {
        /// The planner's tuning: tolerances, trust region, penalties, back-offs, row
        /// selection, quadrature and the fallback strategy's knobs. Every keyword defaults to
        /// the value the planner is tuned and verified with; `flatfall.plan(...,
        /// settings=PlannerSettings(...))` uses them, replans keep them, and a pickled plan
        /// carries them. Changing one changes the plans.
        #[pyclass(frozen, eq, name = "PlannerSettings", module = "flatfall")]
        #[derive(Clone, PartialEq)]
        pub(crate) struct PySettings {
            pub(crate) inner: PlannerSettings,
        }

        #[pymethods]
        impl PySettings {
            #[new]
            #[pyo3(signature = (*, $($name = to_arg!(PlannerSettings::default().$name, $ty)),*))]
            #[allow(clippy::too_many_arguments)]
            fn new(py: Python<'_>, $($name: arg_type!($ty)),*) -> PyResult<Self> {
                let inner = PlannerSettings {
                    $($name: from_arg!(py, $name, $ty)),*
                };
                inner.validate().map_err(|e| plan_error(py, e))?;
                Ok(PySettings { inner })
            }

            $(
                $(#[doc = $doc])*
                #[getter]
                fn $name(&self) -> $ty {
                    self.inner.$name
                }
            )*

            /// A coarser stall test for surveys of many maneuvers (an atlas, rotor sizing):
            /// final once 5 accepted steps in a row gain under 1e-3 of the merit each.
            /// Verified plans, short of the energy optimum; on 200 releases from rest of the
            /// paper laptop the same statuses as the defaults, about 2.7 times faster (41 QPs
            /// per planned cell against 94), the energy +0.04 % at the median and +30 % at
            /// worst.
            #[staticmethod]
            fn survey() -> Self {
                PySettings {
                    inner: PlannerSettings::survey(),
                }
            }

            /// The names of the fields, in order.
            #[classattr]
            fn fields(py: Python<'_>) -> PyResult<Py<PyTuple>> {
                Ok(PyTuple::new(py, [$(stringify!($name)),*])?.unbind())
            }

            /// Every field by name.
            fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                $(d.set_item(stringify!($name), self.inner.$name)?;)*
                Ok(d)
            }

            /// Pickles by its fields (as keywords of the constructor).
            fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                let cls = py.get_type::<PySettings>();
                let kwargs = self.to_dict(py)?;
                let rebuild = py
                    .import("functools")?
                    .getattr("partial")?
                    .call((cls,), Some(&kwargs))?;
                (rebuild, PyTuple::empty(py)).into_pyobject(py).map(Bound::into_any)
            }

            /// The fields that differ from the defaults, as keywords.
            fn __repr__(&self) -> String {
                let default = PlannerSettings::default();
                let mut changed: Vec<String> = Vec::new();
                $(
                    if self.inner.$name != default.$name {
                        changed.push(format!(
                            "{}={}",
                            stringify!($name),
                            ReprValue::repr(&self.inner.$name)
                        ));
                    }
                )*
                format!("PlannerSettings({})", changed.join(", "))
            }
        }
    };
}

settings_class!(
    /// Violation of the normalised constraints at the samples below which an iterate is feasible.
    feas_tol: f64,
    /// |ψ(tf) − ψf| (rad) below which an iterate lands on target.
    psi_tol: f64,
    /// |ψ(tf) − ψf| (rad) accepted from an iterate that stalls or reaches the iteration limit while
    /// feasible, and the landing a replan in flight stops at.
    psi_accept: f64,
    /// |ψ(tf) − ψf| (rad) of a failed plan beyond which the turn itself is in question: the error
    /// says so and the geometric bound (``psi_reach``) is consulted before other families are
    /// tried.
    psi_off: f64,
    /// Largest difference (rad) between the plan's ψ(tf) and a second quadrature rule's that a plan
    /// may have.
    psi_quadrature_tol: f64,
    /// Back-off of the θ3, speed and acceleration bounds and of the Euler bound on |θ| at the
    /// samples, as a fraction of the range or limit, so that the trajectory between the
    /// samples stays inside the true bounds checked by the dense verification (θ3's is taken
    /// away beside an end that lies within it).
    backoff: f64,
    /// The same for the ḟ13 (or D) margin, as a fraction of the required value.
    flat_backoff: f64,
    /// A replan's ḟ13 requirement is capped at this fraction of what its predecessor has at the
    /// same time (net of the back-off), so that the exact tail stays feasible.
    cap_fraction: f64,
    /// The cap never goes below this fraction of the usual requirement.
    cap_floor: f64,
    /// Relative predicted merit reduction below which an iterate is stationary.
    opt_tol: f64,
    /// A feasible iterate whose accepted steps gained less than this (relative merit) for
    /// ``stall_iterations`` steps in a row is final.
    stall_tol: f64,
    /// See ``stall_tol``.
    stall_iterations: usize,
    /// Steps in a row without progress, feasible with ψ within ``psi_accept``, after which the
    /// iterate is final (reported as reaching the iteration limit).
    loose_stall_iterations: usize,
    /// First trust region (max norm on the free coefficients) of a cold plan.
    rho0: f64,
    /// First trust region of a replan.
    replan_rho0: f64,
    /// Largest trust region (it doubles after a good step that reached its edge).
    rho_max: f64,
    /// Trust region below which a run has collapsed.
    rho_min: f64,
    /// Fewest constraint samples of a replan.
    min_replan_samples: usize,
    /// Fraction of those samples that a replan solves on; its dense verification keeps the grid of
    /// the full count (10× it), so a replan is checked as densely as before and a point the fewer
    /// samples miss joins them as in any refinement.
    replan_sample_fraction: f64,
    /// Violation of the backed-off constraints at the samples that a replan accepts, as a fraction
    /// of ``backoff``.
    replan_feas_fraction: f64,
    /// A replan's iterate that meets the constraints with |ψ(tf) − ψf| at most this (rad) first
    /// tries a ψ projection (one Gauss–Newton step on ψ alone) before another QP.
    project_psi: f64,
    /// Clarabel's tolerance for a step is this fraction of the relative merit reduction the last
    /// step predicted, within ``qp_tol_min``, ``qp_tol_max``, and tightened tenfold after a
    /// rejected step.
    qp_tol_fraction: f64,
    /// Loosest QP tolerance (the first step's).
    qp_tol_max: f64,
    /// Tightest QP tolerance.
    qp_tol_min: f64,
    /// Loosest QP tolerance of a replan (its first step's), in place of ``qp_tol_max``.
    replan_qp_tol: f64,
    /// First exact-penalty weight on the constraint slacks.
    mu0: f64,
    /// Penalty weight beyond which a stationary infeasible iterate is final (raised tenfold each
    /// time).
    mu_max: f64,
    /// Weight of the normalised energy beside the normalised peak in the peak objective: a small
    /// term that chooses among paths of the same peak.
    peak_energy_weight: f64,
    /// Rows within this normalised distance of being active enter the first QP of a step.
    active_band: f64,
    /// Rows whose dual exceeds this in a QP enter the first QP of the next step too.
    active_dual: f64,
    /// Rounds of refinement (points the dense verification finds violated added to the samples,
    /// then the SCP resumed) before a plan is refused.
    refinements: usize,
    /// Gauss–Legendre panels (8 nodes each) for ψ(tf) and the energy inside the SCP of the Angles
    /// and flat-output families (the Sphere family uses the trajectory's own panels); the plan's ψ
    /// uses the finer rule of its trajectory, and the two are compared (``psi_quadrature_tol``).
    quad_panels: usize,
    /// Half-width (in τ, a fraction of the fall) of the central differences that give the
    /// actuators' accelerations from their exact speeds.
    accel_step: f64,
    /// Half-width (in τ) of the cluster of θ3 rows placed around each extremum of θ3.
    cluster_half_width: f64,
    /// Spacing (in τ) of the rows of such a cluster.
    cluster_spacing: f64,
    /// When the ḟ13 margin stops a plan, the planner tries the margin divided by this (once).
    flat_margin_relax: f64,
    /// The D margin a plan that keeps D of one sign (every plan from rest) tries first, as a
    /// fraction of the smaller |D|/|A n| of its ends; where that finds no plan, it plans with
    /// ``Limits.flat_margin`` (the plan's ``limits`` say which it kept). At most
    /// ``Limits.flat_margin`` turns it off.
    d_keep: f64,
    /// Windings of the Sphere family's tries beyond the shorter way round: the first this many non-
    /// zero windings with which a tumble can land.
    sphere_windings: usize,
    /// Regularisation of the coefficients in the LP that finds the Sphere family's χ rate floor (it
    /// bounds the solution set).
    rate_floor_reg: f64,
    /// Print each QP (size, Clarabel iterations, time, status), each SCP iteration (merit,
    /// objective, violation, ψ error, ratio, trust region, penalty) and each point the dense
    /// verification rejects to standard error.
    trace: bool,
);

/// The names and ranges of the planner's options, from the core: `{"family": (...),
/// "objective": (...), "regularity": (...), "samples": (lo, hi), "degree": (lo, hi),
/// "max_iterations": (lo, hi), "windings": (lo, hi)}`.
#[pyfunction]
#[pyo3(name = "_planner_vocabulary")]
pub(crate) fn planner_vocabulary(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("family", Family::ALL.map(Family::name))?;
    d.set_item("objective", Objective::ALL.map(Objective::name))?;
    d.set_item("regularity", Regularity::ALL.map(Regularity::name))?;
    for (what, range) in [
        ("samples", SAMPLES_RANGE),
        ("degree", DEGREE_RANGE),
        ("max_iterations", MAX_ITERATIONS_RANGE),
    ] {
        d.set_item(what, (*range.start(), *range.end()))?;
    }
    d.set_item("windings", (*WINDINGS_RANGE.start(), *WINDINGS_RANGE.end()))?;
    Ok(d)
}
