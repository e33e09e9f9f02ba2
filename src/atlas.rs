//! Drop atlas (std): which release postures a device can land from, and at what cost.
//!
//! An atlas plans one maneuver per cell of a grid of release postures (θ, φ, ψ, θ3) — every
//! other boundary datum (the end posture, the rates and accelerations at both ends, the fall
//! time) comes from one template [`Maneuver`] — and keeps per cell a typed [`Status`], the
//! planner's name for what refused it, the peak speed and acceleration of each actuator
//! (rotor 1, rotor 2, hinge), the energy ∫ Σ θ̇ᵢ² dt of the plan (the planner's objective,
//! [`crate::planner::Report::energy`], rad²/s), how close the plan comes to the singular set
//! D = 0 of eq. (7) ([`crate::planner::Report::min_abs_d`]: near it the rotor speeds grow as
//! 1/D, and a closed loop on a model a few percent off lands fewer such drops) and, where the
//! actuator limits refuse the fall, the shortest fall that meets them (the planner's own analyses:
//! [`crate::planner::speed_limit_analysis`] for speed limits alone,
//! [`crate::planner::actuator_analysis`] under torque limits).
//!
//! A cell is planned by [`crate::planner::plan`] (or [`crate::planner::plan_warm`], see
//! [`WarmStart`]) with the atlas's limits and options, so a cell's figures are those of a
//! single plan call on its maneuver. Two refusals come first, without any solve:
//!
//! - the pre-check on the boundary data ([`crate::planner::check_with`]: regular ends, θ3 in
//!   range, D of one sign at both ends, the sign condition of the flat inverse where the plan
//!   keeps it), which the plan call would also refuse before its first QP;
//! - the ψ reach bound ([`crate::planner::psi_reach`]), when the cell's plan keeps
//!   [`Regularity::FlatInverse`] without falling back on [`Regularity::DSign`] (options with
//!   `regularity` FlatInverse, or the flat-output family): a turn that no D-monotone path
//!   makes is [`Status::PsiUnreachable`] and the cell is not solved. The plan call solves
//!   first and then reaches the same verdict, `Infeasible("psi_turn")`, when its failed run
//!   misses ψf (as it must, unless it failed on another constraint first: then it says
//!   that, and the atlas the truer thing). With [`Regularity::Auto`] the plan call falls back on D of one sign,
//!   for which the bound says nothing (paths that turn back in D reach other turns), and
//!   from rest ([`Maneuver::from_rest`]) every plan keeps D of one sign only: such cells are
//!   always solved (a cell whose fallback fails too is refused as the plan call refuses it,
//!   with its first failure, which may be the bound's `psi_turn`).
//!
//! Cells run in parallel (rayon, in the caller's pool). A cell's result is a function of its
//! maneuver alone ([`WarmStart::Cold`]) or of its maneuver and its predecessor along θ
//! ([`WarmStart::AlongTheta`]), never of the thread count or the order in which the threads
//! take cells, so an atlas split into chunks anywhere (cold) or along whole lines of θ (warm)
//! gives the same result.

use crate::watch::Watch;
use core::fmt;

use nalgebra::Vector4;
use rayon::prelude::*;

use crate::budget::MemoryBudget;
use crate::device::Device;
use crate::error::Error;
use crate::planner::{
    self, check_with, psi_reach, Condition, Limits, Maneuver, Plan, PlanError, PlanOptions,
    Regularity,
};
use crate::trajectory::Family;

/// Why a cell planned or did not. The codes ([`Status::code`]) are stable: they are what the
/// Python atlas stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Status {
    /// A verified plan.
    Planned = 0,
    /// The pre-check refused the boundary data: θ3 outside its range, |θ| beyond the Euler
    /// margin, or the sign condition of the flat inverse (docs/theory.md §4).
    RefusedPrecheck,
    /// A singular set binds every path: an end on D = 0, or the ends on opposite sides of it
    /// (eq. 7), or the model met a singular state.
    Singular,
    /// No admissible path turns ψ as the cell needs (the ψ reach bound); not solved.
    PsiUnreachable,
    /// The speed limits cannot be met in this fall ([`PlanError::SpeedLimit`]).
    SpeedLimit,
    /// The actuators' speed and acceleration limits are not met in this fall
    /// ([`PlanError::ActuatorLimits`]).
    ActuatorLimits,
    /// The optimiser stopped without a verified plan.
    NotConverged,
    /// The planner refused the cell's input (a model parameter, say).
    Invalid,
}

impl Status {
    /// Every status, in code order.
    pub const ALL: [Status; 8] = [
        Status::Planned,
        Status::RefusedPrecheck,
        Status::Singular,
        Status::PsiUnreachable,
        Status::SpeedLimit,
        Status::ActuatorLimits,
        Status::NotConverged,
        Status::Invalid,
    ];

    /// The status's integer code: its place in [`Status::ALL`].
    pub fn code(self) -> u8 {
        self as u8
    }

    /// `"planned"`, `"refused_precheck"`, `"singular"`, `"psi_unreachable"`, `"speed_limit"`,
    /// `"actuator_limits"`, `"not_converged"` or `"invalid"`.
    pub fn name(self) -> &'static str {
        match self {
            Status::Planned => "planned",
            Status::RefusedPrecheck => "refused_precheck",
            Status::Singular => "singular",
            Status::PsiUnreachable => "psi_unreachable",
            Status::SpeedLimit => "speed_limit",
            Status::ActuatorLimits => "actuator_limits",
            Status::NotConverged => "not_converged",
            Status::Invalid => "invalid",
        }
    }
}

/// How a cell's SCP starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WarmStart {
    /// Every cell cold: its result is exactly that of [`crate::planner::plan`] on its
    /// maneuver, and cells run in any order.
    Cold,
    /// Along each line of θ (fixed φ, ψ, θ3) the cells run in order of θ, each from the free
    /// coefficients of the last cell before it on the line that planned
    /// ([`crate::planner::plan_warm`]); the first cell, and every cell after a line's
    /// failures only, cold. Lines run in parallel, so there is parallelism only across
    /// lines. The result is still deterministic, but a cell's plan is the one its
    /// predecessor leads to, not the cold one.
    AlongTheta,
}

/// Settings of an atlas (the planner's own are [`PlanOptions`] and [`Limits`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AtlasSettings {
    /// Default [`WarmStart::Cold`].
    pub warm_start: WarmStart,
}

impl Default for AtlasSettings {
    fn default() -> Self {
        AtlasSettings {
            warm_start: WarmStart::Cold,
        }
    }
}

/// The release postures of an atlas: the values of each axis (rad). Cells are ordered with
/// θ slowest and θ3 fastest (row-major over (θ, φ, ψ, θ3)).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub theta: Vec<f64>,
    pub phi: Vec<f64>,
    pub psi: Vec<f64>,
    pub theta3: Vec<f64>,
}

/// Names of the grid's axes, in the order of [`Grid::shape`].
pub const AXES: [&str; 4] = ["theta", "phi", "psi", "theta3"];

impl Grid {
    /// The lengths of the axes (θ, φ, ψ, θ3).
    pub fn shape(&self) -> [usize; 4] {
        [
            self.theta.len(),
            self.phi.len(),
            self.psi.len(),
            self.theta3.len(),
        ]
    }

    /// The number of cells (saturating: a shape too large for memory is refused later).
    pub fn cells(&self) -> usize {
        self.shape()
            .iter()
            .fold(1usize, |a, &n| a.saturating_mul(n))
    }

    fn axis(&self, k: usize) -> &[f64] {
        match k {
            0 => &self.theta,
            1 => &self.phi,
            2 => &self.psi,
            _ => &self.theta3,
        }
    }

    /// The grid indices (θ, φ, ψ, θ3) of cell `index`.
    pub fn unravel(&self, index: usize) -> [usize; 4] {
        let s = self.shape();
        let mut rest = index;
        let mut out = [0; 4];
        for k in (0..4).rev() {
            out[k] = rest % s[k].max(1);
            rest /= s[k].max(1);
        }
        out
    }

    /// The release posture (ψ, θ, φ, θ3) of cell `index` (rad).
    pub fn posture(&self, index: usize) -> Vector4<f64> {
        let [i, j, k, l] = self.unravel(index);
        Vector4::new(self.psi[k], self.theta[i], self.phi[j], self.theta3[l])
    }
}

/// Why an atlas could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum AtlasError {
    /// A bad argument: its name and a message with the numbers (degrees for angles).
    InvalidInput { what: &'static str, message: String },
    /// The result would not fit the memory budget ([`Error::TooLarge`]).
    Model(Error),
    /// [`Watch::cancel`] was called: the atlas stopped after `done` cells.
    Cancelled { done: usize },
}

impl fmt::Display for AtlasError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AtlasError::InvalidInput { message, .. } => write!(f, "{message}"),
            AtlasError::Model(e) => write!(f, "{e}"),
            AtlasError::Cancelled { done } => {
                write!(f, "the atlas was cancelled after {done} cells")
            }
        }
    }
}

impl std::error::Error for AtlasError {}

impl From<Error> for AtlasError {
    fn from(e: Error) -> Self {
        AtlasError::Model(e)
    }
}

fn invalid(what: &'static str, message: String) -> AtlasError {
    AtlasError::InvalidInput { what, message }
}

/// What one cell gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    pub status: Status,
    /// The planner's name for what refused the cell: the pre-check's condition
    /// (`"sign_condition"`, `"theta3_range"`, `"euler"`, `"input_transform"`, `"psi_turn"`,
    /// ...), `"speed_limit"`, `"actuator_limits"`, the constraint that a run that did not
    /// converge violates most ([`crate::planner::Violated::name`], else `"not_converged"`);
    /// `""` for a planned cell.
    pub condition: &'static str,
    /// QPs solved: the plan's count when planned, 0 when refused before any solve (the
    /// pre-check, the ψ reach bound); `None` when the planner ran and failed (its errors do
    /// not count them).
    pub qp_solves: Option<usize>,
    /// max |θ̇ᵢ| per actuator on the plan's verification grid (rad/s); NaN unless planned.
    pub peak_speeds: [f64; 3],
    /// max |θ̈ᵢ| per actuator (rad/s²); NaN unless planned.
    pub peak_accels: [f64; 3],
    /// ∫ Σ θ̇ᵢ² dt over rotor 1, rotor 2 and the hinge (rad²/s), the planner's energy; NaN
    /// unless planned.
    pub energy: f64,
    /// The least |D|/|A n| along the plan (its closest approach to D = 0, eq. 7); NaN unless
    /// planned.
    pub min_abs_d: f64,
    /// For [`Status::SpeedLimit`] and [`Status::ActuatorLimits`]: the shortest fall (s) that
    /// meets the limits, as the planner's analysis found it, at which [`planner::plan`]
    /// plans the cell (NaN when no such fall was found). NaN otherwise.
    pub shortest_fall: f64,
}

impl Cell {
    fn refused(status: Status, condition: &'static str, qp_solves: Option<usize>) -> Cell {
        Cell {
            status,
            condition,
            qp_solves,
            peak_speeds: [f64::NAN; 3],
            peak_accels: [f64::NAN; 3],
            energy: f64::NAN,
            min_abs_d: f64::NAN,
            shortest_fall: f64::NAN,
        }
    }

    fn planned(p: &Plan) -> Cell {
        Cell {
            status: Status::Planned,
            condition: "",
            qp_solves: Some(p.report.qp_solves),
            peak_speeds: p.report.peak_speeds,
            peak_accels: p.report.peak_accels,
            energy: p.report.energy,
            min_abs_d: p.report.min_abs_d,
            shortest_fall: f64::NAN,
        }
    }

    /// The cell of a planner error; `solved`: whether the SCP ran.
    fn of_error(e: &PlanError, solved: bool) -> Cell {
        let qp = if solved { None } else { Some(0) };
        match e {
            PlanError::Infeasible(r) => {
                let condition = r.condition();
                let status = match condition {
                    Condition::PsiTurn => Status::PsiUnreachable,
                    Condition::InputTransform => Status::Singular,
                    _ => Status::RefusedPrecheck,
                };
                Cell::refused(status, condition.name(), qp)
            }
            PlanError::Model(err) => {
                let status = match err {
                    Error::Singular { .. } | Error::Crossed { .. } => Status::Singular,
                    _ => Status::Invalid,
                };
                Cell::refused(status, "model", qp)
            }
            PlanError::InvalidInput { what, .. } => Cell::refused(Status::Invalid, what, qp),
            PlanError::SpeedLimit(r) => Cell {
                shortest_fall: if r.planned { r.min_duration } else { f64::NAN },
                ..Cell::refused(Status::SpeedLimit, "speed_limit", qp)
            },
            PlanError::ActuatorLimits(r) => Cell {
                shortest_fall: if r.confirmed.is_some() {
                    r.min_duration
                } else {
                    f64::NAN
                },
                ..Cell::refused(Status::ActuatorLimits, "actuator_limits", qp)
            },
            PlanError::NotConverged { constraint, .. } => Cell::refused(
                Status::NotConverged,
                constraint.map_or("not_converged", |c| c.name()),
                qp,
            ),
        }
    }
}

/// An atlas to run: a device, the template maneuver, the grid of release postures, the
/// planner's limits and options, and the atlas's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Atlas {
    pub device: Device,
    /// Every boundary datum but the start posture: the end posture, the rates and
    /// accelerations at both ends (the start's are the release's), the fall time.
    pub template: Maneuver,
    pub grid: Grid,
    pub limits: Limits,
    pub options: PlanOptions,
    pub settings: AtlasSettings,
}

/// Bytes a cell takes in a result (a generous estimate, with the Python arrays made from it).
const BYTES_PER_CELL: usize = core::mem::size_of::<Cell>() + 256;

impl Atlas {
    /// An atlas of release postures `grid` from rest (at both ends) to `end` in a fall of
    /// `duration` seconds, with default limits, options and settings.
    pub fn from_rest(device: Device, end: Vector4<f64>, duration: f64, grid: Grid) -> Atlas {
        Atlas {
            device,
            template: Maneuver::from_rest(duration, end, end),
            grid,
            limits: Limits::default(),
            options: PlanOptions::default(),
            settings: AtlasSettings::default(),
        }
    }

    /// The maneuver of cell `index`: the template with the cell's release posture.
    pub fn maneuver(&self, index: usize) -> Maneuver {
        Maneuver {
            start: self.grid.posture(index),
            ..self.template
        }
    }

    /// Check the inputs: options, limits, a non-empty grid of finite values, and every
    /// cell's maneuver valid (the error names the axis and the value in degrees).
    pub fn validate(&self) -> Result<(), AtlasError> {
        let planner = |e: PlanError| match e {
            PlanError::InvalidInput { what, message } => invalid(what, message),
            other => invalid("atlas", other.to_string()),
        };
        self.options.validate().map_err(planner)?;
        self.limits.validate().map_err(planner)?;
        self.template.validate().map_err(planner)?;
        for (k, name) in AXES.iter().enumerate() {
            let axis = self.grid.axis(k);
            if axis.is_empty() {
                return Err(invalid(
                    "grid",
                    format!("the grid's {name} axis has no values"),
                ));
            }
            if let Some(v) = axis.iter().find(|v| !v.is_finite()) {
                return Err(invalid(
                    "grid",
                    format!("the grid's {name} axis holds {v}: every value must be finite"),
                ));
            }
        }
        MemoryBudget::default().check("atlas", self.grid.cells(), BYTES_PER_CELL)?;
        // The cells' postures: each axis value once (a cell's posture is its axes' values).
        for (k, name) in AXES.iter().enumerate() {
            for &v in self.grid.axis(k) {
                let mut m = self.template;
                m.start[[1, 2, 0, 3][k]] = v;
                m.validate().map_err(|e| {
                    invalid(
                        "grid",
                        format!(
                            "the grid's {name} value {:.6} deg ({v} rad) is not a valid release posture: {e}",
                            v.to_degrees()
                        ),
                    )
                })?;
            }
        }
        Ok(())
    }

    /// Plan cell `index` cold (or from the free coefficients `warm`, see [`WarmStart`]);
    /// also returns the plan, for the next cell's warm start.
    fn plan_cell(&self, index: usize, warm: Option<&[f64]>) -> (Cell, Option<Plan>) {
        let m = self.maneuver(index);
        let pre = match check_with(
            &self.device,
            &m,
            &self.limits,
            self.options.regularity,
            self.options.family,
        ) {
            Ok(pre) => pre,
            Err(e) => return (Cell::of_error(&e, false), None),
        };
        // The plan call refuses a ψ turn by the bound only where it does not then fall back
        // on D of one sign (see the module documentation).
        let no_fallback = self.options.regularity == Regularity::FlatInverse
            || self.options.family == Family::FlatOutputs;
        if pre.regularity == Regularity::FlatInverse && no_fallback {
            match psi_reach(&self.device, &m, &self.limits) {
                Ok(r) if !r.reachable() => {
                    return (
                        Cell::refused(Status::PsiUnreachable, Condition::PsiTurn.name(), Some(0)),
                        None,
                    )
                }
                Ok(_) => {}
                Err(e) => return (Cell::of_error(&e, false), None),
            }
        }
        match planner::plan_warm(&self.device, &m, &self.limits, &self.options, warm) {
            Ok(p) => (Cell::planned(&p), Some(p)),
            Err(e) => (Cell::of_error(&e, true), None),
        }
    }

    /// Cell `index`, cold: what [`crate::planner::plan`] says of its maneuver.
    pub fn cell(&self, index: usize) -> Cell {
        self.plan_cell(index, None).0
    }

    /// The cells with the given indices, in that order, in parallel. `watch` counts the
    /// finished cells; once [`Watch::cancel`] is called no further cell starts and the
    /// call returns [`AtlasError::Cancelled`].
    ///
    /// Under [`WarmStart::AlongTheta`] the indices are taken as runs of consecutive cells
    /// of one line of θ (as [`Atlas::lines`] gives them); each run is planned in order, the
    /// first cell of a run cold, so a run that starts mid-line starts there cold.
    pub fn run_indices_watched(
        &self,
        indices: &[usize],
        watch: &Watch,
    ) -> Result<Vec<Cell>, AtlasError> {
        self.validate()?;
        let n = self.grid.cells();
        if let Some(&i) = indices.iter().find(|&&i| i >= n) {
            return Err(invalid(
                "indices",
                format!("cell index {i} is outside the grid's {n} cells"),
            ));
        }
        let mut cells = Vec::new();
        crate::budget::try_reserve(&mut cells, indices.len(), "atlas cells")?;
        let stop = || AtlasError::Cancelled { done: watch.done() };
        match self.settings.warm_start {
            WarmStart::Cold => {
                let part: Result<Vec<Cell>, AtlasError> = indices
                    .par_iter()
                    .map(|&i| {
                        if watch.cancelled() {
                            return Err(stop());
                        }
                        let c = self.cell(i);
                        watch.finished_one();
                        Ok(c)
                    })
                    .collect();
                cells.extend(part?);
            }
            WarmStart::AlongTheta => {
                let runs = self.runs_along_theta(indices);
                let part: Result<Vec<Vec<Cell>>, AtlasError> = runs
                    .par_iter()
                    .map(|run| {
                        let mut out = Vec::with_capacity(run.len());
                        let mut warm: Option<Vec<f64>> = None;
                        for &i in *run {
                            if watch.cancelled() {
                                return Err(stop());
                            }
                            let (c, p) = self.plan_cell(i, warm.as_deref());
                            if let Some(p) = p {
                                warm = Some(p.coefficients);
                            }
                            out.push(c);
                            watch.finished_one();
                        }
                        Ok(out)
                    })
                    .collect();
                cells.extend(part?.into_iter().flatten());
            }
        }
        Ok(cells)
    }

    /// `indices` cut into runs of consecutive cells of one line of θ (θ index increasing by
    /// one, the other indices fixed), in order.
    fn runs_along_theta<'a>(&self, indices: &'a [usize]) -> Vec<&'a [usize]> {
        let step = self.grid.cells() / self.grid.theta.len().max(1);
        let mut runs = Vec::new();
        let mut start = 0;
        for k in 1..=indices.len() {
            let next = k == indices.len() || {
                let (a, b) = (indices[k - 1], indices[k]);
                b != a + step
            };
            if next {
                runs.push(&indices[start..k]);
                start = k;
            }
        }
        runs
    }

    /// The cell indices line by line of θ: each line's cells in order of θ, lines in order
    /// of (φ, ψ, θ3). Chunks of whole lines of this order give the same result under either
    /// [`WarmStart`].
    pub fn lines(&self) -> Vec<usize> {
        let step = self.grid.cells() / self.grid.theta.len().max(1);
        (0..step)
            .flat_map(|line| (0..self.grid.theta.len()).map(move |i| i * step + line))
            .collect()
    }

    /// Every cell, in index order (see [`Grid`]).
    pub fn run(&self) -> Result<AtlasResult, AtlasError> {
        let order = self.lines();
        let cells = self.run_indices_watched(&order, &Watch::default())?;
        let mut by_index = vec![None; cells.len()];
        for (&i, c) in order.iter().zip(cells) {
            by_index[i] = Some(c);
        }
        Ok(AtlasResult {
            cells: by_index.into_iter().flatten().collect(),
        })
    }
}

/// The cells of an atlas, in index order (see [`Grid`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AtlasResult {
    pub cells: Vec<Cell>,
}

impl AtlasResult {
    /// How many cells have each status, in the order of [`Status::ALL`].
    pub fn counts(&self) -> [usize; 8] {
        let mut n = [0; 8];
        for c in &self.cells {
            n[c.status.code() as usize] += 1;
        }
        n
    }

    /// The fraction of cells that planned.
    pub fn coverage(&self) -> f64 {
        self.counts()[0] as f64 / self.cells.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::SingularSet;
    use crate::planner::{ActuatorReport, Violated};

    fn actuator_report(confirmed: Option<Box<Plan>>) -> PlanError {
        PlanError::ActuatorLimits(Box::new(ActuatorReport {
            duration: 0.39,
            speed_limits: [Some(2000.0), None, None],
            accel_limits: [Some(12.0), Some(47.0), None],
            axial_inertias: [1e-5, 1.8e-4, 1e-5],
            required_speed: [3000.0, 2000.0, 20.0],
            required_accel: [9e4, 3e4, 2e3],
            factor: 50.0,
            min_duration: 3.65,
            min_drop_height: Maneuver::drop_for_duration(3.65),
            failed_below: 3.56,
            confirmed,
        }))
    }

    /// The errors that need seconds of planning to meet (actuator limits) or are hard to
    /// provoke (a singular state mid-solve), mapped as the module says.
    #[test]
    fn planner_errors_map_to_their_status() {
        let plan = planner::plan(
            &Device::paper_laptop(),
            &Maneuver::paper_reversed(),
            &Limits::default(),
            &PlanOptions::default(),
        )
        .unwrap();
        let c = Cell::of_error(&actuator_report(Some(Box::new(plan))), true);
        assert_eq!(
            (c.status, c.condition),
            (Status::ActuatorLimits, "actuator_limits")
        );
        assert_eq!((c.shortest_fall, c.qp_solves), (3.65, None));
        assert!(c.peak_speeds[0].is_nan() && c.energy.is_nan());
        // No confirming plan: the analysis's last try is no shortest fall.
        let c = Cell::of_error(&actuator_report(None), true);
        assert!(c.shortest_fall.is_nan());
        let e = PlanError::NotConverged {
            iterations: 200,
            violation: 0.1,
            psi_error: 0.0,
            constraint: Some(Violated::Speed(1)),
            message: String::new(),
            attempts: Vec::new(),
        };
        let c = Cell::of_error(&e, true);
        assert_eq!(
            (c.status, c.condition),
            (Status::NotConverged, "rotor2_speed")
        );
        let singular = PlanError::Model(Error::Singular {
            set: SingularSet::Euler,
            value: 1e-12,
            tolerance: 1e-9,
        });
        assert_eq!(Cell::of_error(&singular, true).status, Status::Singular);
        let sign = PlanError::Infeasible(Box::new(crate::planner::Refusal::SignCondition {
            f13_dot: (1e-3, -1e-3),
            f13: (0.1, 0.2),
            d: (0.5, 0.4),
            wrong: vec![crate::planner::End::End],
            toward: (1.0, 0.0),
        }));
        let c = Cell::of_error(&sign, false);
        assert_eq!((c.status, c.qp_solves), (Status::RefusedPrecheck, Some(0)));
        let bad = PlanError::InvalidInput {
            what: "duration",
            message: String::new(),
        };
        let c = Cell::of_error(&bad, false);
        assert_eq!((c.status, c.condition), (Status::Invalid, "duration"));
    }
}
