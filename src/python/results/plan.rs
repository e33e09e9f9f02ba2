//! The planner's results: `PlanReport` (`Plan.report`), `Sample` (`Plan.sample`),
//! `CheckResult` (`check`) and `PsiReach` (`psi_reach`).

use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::{item, triple, Array, Pair, ResultClass, Triple};
use crate::planner::{Plan, Precheck, PsiReach, Report};
use crate::trajectory::Family;

result_class! {
    /// A plan's report (`Plan.report`): how the solve went and the figures of the trajectory
    /// verified on the dense grid (radians, SI units).
    struct PlanReport as "PlanReport" {
        /// How the solve ended: "solved", "feasible" (replans, plans stopped at feasibility)
        /// or "feasible_iteration_limit" (the name of the planner's PlanStatus).
        status: String,
        /// The trajectory family that planned it: "angles", "flat_outputs" or "sphere".
        family: String,
        /// Polynomial degree of the free part per channel.
        degree: usize,
        /// Extra turns of the sphere family's azimuth (0 in the other families).
        windings: i32,
        /// The regularity the plan keeps: "flat_inverse" or "d_sign".
        regularity: String,
        /// SCP iterations.
        iterations: usize,
        /// QPs solved.
        qp_solves: usize,
        /// Interior-point iterations over all QPs.
        qp_iterations: usize,
        /// Wall-clock time of the solve (s).
        solve_time: f64,
        /// Wall-clock time in the QP solver (s).
        qp_time: f64,
        /// The objective's value.
        objective: f64,
        /// ∫ Σ θ̇ᵢ² dt (rad²/s).
        energy: f64,
        /// max |θ̇1|, |θ̇2|, |θ̇3| (rad/s).
        peak_speeds: Triple,
        /// max |θ̈1|, |θ̈2|, |θ̈3| (rad/s²).
        peak_accels: Triple,
        /// (min, max) of θ3 (rad).
        theta3_range: Pair,
        /// Smallest |D|/|A n|.
        min_abs_d: f64,
        /// Smallest |ḟ13| (1/s).
        min_abs_f13_dot: f64,
        /// Smallest |cos θ|.
        min_abs_cos_theta: f64,
        /// ψ̇ at t0 and tf (rad/s).
        psi_dot_ends: Pair,
        /// ψ̈ at t0 and tf (rad/s²).
        psi_ddot_ends: Pair,
        /// Posture at tf minus the maneuver's end posture (ψ, θ, φ, θ3; rad, ψ modulo 2π).
        end_error: (f64, f64, f64, f64),
        /// Whole turns of ψ between the plan's ψ(tf) and the maneuver's ψf.
        psi_turns: i64,
        /// Worst margins of θ3 to its range: θ3 − lo, hi − θ3 (rad; positive = within).
        margin_theta3: Pair,
        /// Worst limit − |speed| per actuator (rad/s; inf where unlimited).
        margin_speed: Triple,
        /// Worst limit − |acceleration| per actuator (rad/s²; inf where unlimited).
        margin_accel: Triple,
        /// Worst margin of the kept regularity: |ḟ13| − required (1/s) on a "flat_inverse"
        /// plan, |D|/|A n| − required (no unit) on a "d_sign" plan.
        margin_flat: f64,
        /// Collocation samples of the solve.
        samples: usize,
        /// Points of the verification grid.
        verified_points: usize,
    }
}

impl PlanReport {
    /// The report of `plan`, planned in the family named `family`.
    pub(crate) fn of(plan: &Plan, family: &str) -> Self {
        let r: &Report = &plan.report;
        let o = &plan.options;
        let e = r.end_error;
        PlanReport {
            status: r.status.name().to_owned(),
            family: family.to_owned(),
            degree: o.degree,
            windings: if o.family == Family::Sphere {
                o.windings
            } else {
                0
            },
            regularity: r.regularity.name().to_owned(),
            iterations: r.iterations,
            qp_solves: r.qp_solves,
            qp_iterations: r.qp_iterations,
            solve_time: r.solve_seconds,
            qp_time: r.qp_seconds,
            objective: r.objective,
            energy: r.energy,
            peak_speeds: triple(r.peak_speeds),
            peak_accels: triple(r.peak_accels),
            theta3_range: r.theta3_range,
            min_abs_d: r.min_abs_d,
            min_abs_f13_dot: r.min_abs_f13_dot,
            min_abs_cos_theta: r.min_abs_cos_theta,
            psi_dot_ends: r.psi_dot_ends,
            psi_ddot_ends: r.psi_ddot_ends,
            end_error: (e[0], e[1], e[2], e[3]),
            psi_turns: r.psi_turns,
            margin_theta3: r.margin_theta3,
            margin_speed: triple(r.margin_speed),
            margin_accel: triple(r.margin_accel),
            margin_flat: r.margin_flat,
            samples: r.samples,
            verified_points: r.verified_points,
        }
    }
}

impl ResultClass for PlanReport {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.fields(py)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        let s = self.peak_speeds;
        Ok(format!(
            "PlanReport({}, {}, {}, iterations={}, energy={:.6}, \
             peak_speeds=({:.3}, {:.3}, {:.3}), theta3_range=({:.4}, {:.4}))",
            item(py, "status", &self.status)?,
            item(py, "family", &self.family)?,
            item(py, "regularity", &self.regularity)?,
            self.iterations,
            self.energy,
            s.0,
            s.1,
            s.2,
            self.theta3_range.0,
            self.theta3_range.1
        ))
    }
}

result_class! {
    /// A plan evaluated at N times (`Plan.sample`): numpy arrays, one row per time (rad, s).
    struct Sample as "Sample" {
        /// The times (s), shape (N,).
        t: Array,
        /// ψ, shape (N,).
        psi: Array,
        /// θ, shape (N,).
        theta: Array,
        /// φ, shape (N,).
        phi: Array,
        /// θ3, shape (N,).
        theta3: Array,
        /// ψ̇ (rad/s), shape (N,).
        psi_dot: Array,
        /// (θ̇, φ̇, θ̇3) (rad/s), shape (N, 3).
        rates: Array,
        /// (θ̇1, θ̇2, θ̇3) (rad/s), shape (N, 3).
        rotor_speeds: Array,
        /// The flat outputs y of eq. (11), shape (N, 3).
        y: Array,
        /// ẏ, shape (N, 3).
        yd: Array,
        /// ÿ, shape (N, 3).
        ydd: Array,
    }
}

/// `ClassName(n=N, name=(lo, hi), ...)` of a result of arrays: the number of rows and the
/// first and last value of each (N,) array named.
fn rows_repr(
    py: Python<'_>,
    class: &str,
    t: &Array,
    columns: &[(&str, &Array)],
) -> PyResult<String> {
    let n = t.bind(py).as_any().len()?;
    let mut parts = vec![format!("n={n}")];
    let ends = |a: &Array| -> PyResult<String> {
        let a = a.bind(py).as_any();
        if n == 0 {
            return Ok("()".into());
        }
        let first: f64 = a.get_item(0)?.extract()?;
        let last: f64 = a.get_item(n - 1)?.extract()?;
        Ok(format!("{first:.6} .. {last:.6}"))
    };
    parts.push(format!("t={}", ends(t)?));
    for (name, a) in columns {
        parts.push(format!("{name}={}", ends(a)?));
    }
    Ok(format!("{class}({})", parts.join(", ")))
}

impl ResultClass for Sample {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.fields(py)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        rows_repr(
            py,
            "Sample",
            &self.t,
            &[
                ("psi", &self.psi),
                ("theta", &self.theta),
                ("phi", &self.phi),
            ],
        )
    }
}

result_class! {
    /// The feasibility pre-check of a maneuver (`flatfall.check`): the figures at the ends.
    struct CheckResult as "CheckResult" {
        /// The regularity a plan would keep: "flat_inverse" or "d_sign".
        regularity: String,
        /// None where the paper's PD could fly such a plan, else why not.
        flat_inverse: Option<String>,
        /// D/|A n| at the start and end postures.
        d: Pair,
        /// ḟ13 at t0 and tf (1/s).
        f13_dot: Pair,
        /// f13(q_f) − f13(q_0).
        f13_change: f64,
        /// cos θ at the start and end postures.
        cos_theta: Pair,
        /// ψ̇ at t0 and tf from eq. (7) (rad/s).
        psi_dot: Pair,
    }
}

impl CheckResult {
    /// The result of a pre-check `pre`; `flat_inverse` is why the paper's PD could not fly
    /// a plan of the maneuver (None if it could).
    pub(crate) fn of(pre: &Precheck, flat_inverse: Option<String>) -> Self {
        CheckResult {
            regularity: pre.regularity.name().to_owned(),
            flat_inverse,
            d: pre.d,
            f13_dot: pre.f13_dot,
            f13_change: pre.f13_change,
            cos_theta: pre.cos_theta,
            psi_dot: pre.psi_dot,
        }
    }
}

impl ResultClass for CheckResult {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.fields(py)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "CheckResult({}, {}, {}, {})",
            item(py, "regularity", &self.regularity)?,
            item(py, "flat_inverse", &self.flat_inverse)?,
            item(py, "d", self.d)?,
            item(py, "f13_dot", self.f13_dot)?
        ))
    }
}

result_class! {
    /// Which ψ turns any admissible path of a maneuver makes (`flatfall.psi_reach`), a bound
    /// independent of the trajectory family (rad).
    struct PsiReachResult as "PsiReach" {
        /// Smallest and largest ψ(tf) − ψ(t0) over paths with D monotone, |θ| ≤ 90° −
        /// euler margin and θ3 in range; (-inf, inf) when a level circle of D can be wound
        /// around.
        turn: Pair,
        /// θ3's part of `turn`: the range of ∫ f13 dθ3.
        hinge_share: Pair,
        /// ψf − ψ0 as given (any multiple of 2π may be added to it).
        needed: f64,
        /// Distance from the nearest ψf − ψ0 + 2πk to `turn` (0 if one lies inside).
        gap: f64,
        /// The bound's allowance: the turn is unreachable when `gap` exceeds it.
        slack: f64,
        /// Whether some ψf − ψ0 + 2πk may be reachable (`gap` <= `slack`).
        reachable: bool,
        /// The |θ| every landing path reaches somewhere, or None when the turn lies outside
        /// the computed range.
        theta_needed: Option<f64>,
        /// Whether landing takes a tumble around a level circle of D.
        winds: bool,
        /// Whether the bound's grid follows the paths from end to end (not where an end lies
        /// so near D = 0 that dψ outruns it: the bound then refutes no turn).
        resolved: bool,
    }
}

impl PsiReachResult {
    /// The result of the core's bound `r`.
    pub(crate) fn of(r: &PsiReach) -> Self {
        PsiReachResult {
            turn: r.turn,
            hinge_share: r.hinge_share,
            needed: r.needed,
            gap: r.gap,
            slack: r.slack,
            reachable: r.reachable(),
            theta_needed: r.theta_needed,
            winds: r.winds,
            resolved: r.resolved,
        }
    }
}

impl ResultClass for PsiReachResult {
    fn dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.fields(py)
    }

    fn repr(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "PsiReach({}, {}, {}, {}, {})",
            item(py, "reachable", self.reachable)?,
            item(py, "turn", self.turn)?,
            item(py, "needed", self.needed)?,
            item(py, "gap", self.gap)?,
            item(py, "theta_needed", self.theta_needed)?
        ))
    }
}
