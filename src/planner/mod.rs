//! Constrained point-to-point maneuvers (paper Sec. IV) by sequential convex programming:
//! the constraints are linearised at sampled points of the trajectory and each convex
//! subproblem is a QP solved by Clarabel.
//!
//! The parts: the maneuver, limits, options and plan (this file); what a call returns
//! instead of a plan (`outcome`: the error, its condition and the fallbacks tried); the pre-check
//! (`feasibility`) and the geometric bound on the ψ turn (`reach`); the pointwise model
//! quantities and their derivatives (`point`); the QP wrapper (`qp`); the SCP itself
//! (`scp`: transcription, linearisation, subproblem, trust-region loop, verification, one
//! solve); the entry points and fallback strategy (`strategy`); the speed-limit and
//! actuator analyses (`speed`, `actuation`); and the tuning ([`PlannerSettings`]).

mod actuation;
mod feasibility;
mod outcome;
mod point;
mod qp;
mod reach;
mod refusal;
mod scp;
mod settings;
mod speed;
mod strategy;

use nalgebra::{Vector2, Vector3, Vector4};

use crate::actuators::tighter;
use crate::device::Device;
use crate::error::Error;
use crate::trajectory::{Family, Trajectory, TrajectoryPoint};

pub use actuation::{actuator_analysis, ActuatorReport};
pub use feasibility::{
    check, check_with, d_zero_phis, flat_inverse_condition, Precheck, MAX_ANGLE, MAX_DURATION,
    MIN_DURATION,
};
pub use outcome::{Attempt, Condition, PlanError, Violated};
pub use reach::{psi_reach, PsiReach};
pub use refusal::{End, Refusal, SingularLevel};
pub use scp::restore;
pub use settings::PlannerSettings;
pub use speed::{min_duration, speed_limit_analysis, DurationReport, SpeedLimitReport};
pub use strategy::{plan, plan_warm, replan};

/// Standard gravity (m/s²), for drop heights: t_f = √(2h/g).
pub const GRAVITY: f64 = 9.81;

/// A point-to-point maneuver (paper Sec. II-C, Table I): postures (ψ, θ, φ, θ3), rates
/// (θ̇, φ̇, θ̇3) and accelerations (θ̈, φ̈) at both ends of a fall of `duration` seconds.
/// ψ̇ and ψ̈ at the ends follow from eq. (7) (the '*' entries of Table I).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Maneuver {
    pub duration: f64,
    pub start: Vector4<f64>,
    pub end: Vector4<f64>,
    pub start_rates: Vector3<f64>,
    pub end_rates: Vector3<f64>,
    pub start_accels: Vector2<f64>,
    pub end_accels: Vector2<f64>,
}

impl Maneuver {
    /// A drop released from rest at `start` that lands at rest at `end` (postures
    /// (ψ, θ, φ, θ3), rad) after `duration` seconds: every boundary rate and acceleration
    /// zero. Such a plan keeps [`Regularity::DSign`] (ḟ13 = 0 at rest).
    pub fn from_rest(duration: f64, start: Vector4<f64>, end: Vector4<f64>) -> Maneuver {
        Maneuver {
            duration,
            start,
            end,
            start_rates: Vector3::zeros(),
            end_rates: Vector3::zeros(),
            start_accels: Vector2::zeros(),
            end_accels: Vector2::zeros(),
        }
    }

    /// The fall time of a drop of the centre of mass from height `h` (m).
    pub fn duration_for_drop(h: f64) -> f64 {
        (2.0 * h / GRAVITY).sqrt()
    }

    /// The drop height whose fall lasts `duration` (s).
    pub fn drop_for_duration(duration: f64) -> f64 {
        GRAVITY * duration * duration / 2.0
    }

    /// The same maneuver over `duration`, with every boundary rate scaled by T/duration and
    /// every acceleration by (T/duration)²: the exact time scaling of this driftless system.
    pub fn time_scaled(&self, duration: f64) -> Maneuver {
        let k = self.duration / duration;
        Maneuver {
            duration,
            start_rates: self.start_rates * k,
            end_rates: self.end_rates * k,
            start_accels: self.start_accels * (k * k),
            end_accels: self.end_accels * (k * k),
            ..*self
        }
    }

    /// The same boundary data over another duration.
    pub fn with_duration(&self, duration: f64) -> Maneuver {
        Maneuver { duration, ..*self }
    }

    /// Table I of the paper with the rates reversed (−0.0573 °/s, i.e. toward the target),
    /// the version that satisfies the sign condition of docs/theory.md §4.
    pub fn paper_reversed() -> Maneuver {
        let mut m = Maneuver::paper_as_printed();
        m.start_rates = -m.start_rates;
        m.end_rates = -m.end_rates;
        m
    }

    /// Table I of the paper as printed (+0.0573 °/s at both ends): it breaks the sign
    /// condition of docs/theory.md §4 and has no trajectory.
    pub fn paper_as_printed() -> Maneuver {
        let d = |x: f64| x.to_radians();
        let r = d(0.0573);
        Maneuver {
            duration: 0.8,
            start: Vector4::new(d(30.0), d(20.0), d(20.0), d(5.0)),
            end: Vector4::new(0.0, 0.0, 0.0, d(10.0)),
            start_rates: Vector3::repeat(r),
            end_rates: Vector3::repeat(r),
            start_accels: Vector2::zeros(),
            end_accels: Vector2::zeros(),
        }
    }
}

/// Limits on a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// θ3 range (rad), default (0, π/2).
    pub theta3: (f64, f64),
    /// |speed| limits (rad/s) for rotor 1, rotor 2 and the hinge; `None` = unlimited. The
    /// planner also applies the device's own ([`Limits::applied`]).
    pub speed: [Option<f64>; 3],
    /// |acceleration| limits (rad/s²) for rotor 1, rotor 2 and the hinge; `None` =
    /// unlimited. The planner also applies the device's (torque / axial inertia).
    pub accel: [Option<f64>; 3],
    /// Required distance of θ from ±π/2 (rad), default 5°.
    pub euler_margin: f64,
    /// Required |ḟ13| along the path as a fraction, default 0.25, of the smaller of its end
    /// values at the ends and of its mean rate |Δf13|/T in the middle, never more than that
    /// fraction of the mean (keeps the flat inverse of eq. 15 regular); at least
    /// [`FLAT_MARGIN_MIN`].
    pub flat_margin: f64,
}

/// The smallest [`Limits::flat_margin`]. The margin is what keeps ḟ13 away from zero between
/// the samples, where the flat inverse (eq. 15) is singular: at 0 the ḟ13 rows have no scale
/// and the planner cannot converge, and at 1e-6 the dense verification finds ḟ13 of the
/// wrong sign on the reversed Table I, which plans with every margin down to 1e-5.
pub const FLAT_MARGIN_MIN: f64 = 1e-3;

impl Default for Limits {
    fn default() -> Self {
        Limits {
            theta3: (0.0, core::f64::consts::FRAC_PI_2),
            speed: [None; 3],
            accel: [None; 3],
            euler_margin: 5f64.to_radians(),
            flat_margin: 0.25,
        }
    }
}

impl Limits {
    /// These limits with the device's actuator limits applied too: per actuator the tighter
    /// speed limit and the tighter acceleration limit (the device's from torque / axial
    /// inertia, see [`crate::actuators`]). What the planner plans with.
    pub fn applied(&self, dev: &Device) -> Limits {
        let (speed, accel) = (dev.actuators().max_speed, dev.accel_limits());
        Limits {
            speed: core::array::from_fn(|i| tighter(self.speed[i], speed[i])),
            accel: core::array::from_fn(|i| tighter(self.accel[i], accel[i])),
            ..*self
        }
    }

    /// Whether any speed or acceleration limit is set.
    pub fn any_actuator_limit(&self) -> bool {
        self.speed.iter().chain(&self.accel).any(Option::is_some)
    }

    /// The same limits with a |speed| limit on both rotors.
    pub fn with_rotor_speed(mut self, limit: f64) -> Self {
        self.speed[0] = Some(limit);
        self.speed[1] = Some(limit);
        self
    }
}

/// What the optimiser minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Objective {
    /// ∫ Σ θ̇ᵢ² dt over rotors 1, 2 and the hinge.
    Energy,
    /// The largest |speed| (normalised by its limit where one is set), as an epigraph.
    Peak,
}

impl Objective {
    /// Every objective.
    pub const ALL: [Objective; 2] = [Objective::Energy, Objective::Peak];

    /// "energy" or "peak".
    pub fn name(self) -> &'static str {
        match self {
            Objective::Energy => "energy",
            Objective::Peak => "peak",
        }
    }

    /// The objective of a name (the inverse of [`Objective::name`]).
    pub fn from_name(name: &str) -> Option<Objective> {
        Objective::ALL.into_iter().find(|o| o.name() == name)
    }
}

/// Options of the planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanOptions {
    pub family: Family,
    pub objective: Objective,
    /// Constraint samples (Chebyshev points in time, denser toward the ends); verification
    /// uses 10× as many.
    pub samples: usize,
    /// Degree of the free polynomial p_k2 (paper: 4).
    pub degree: usize,
    pub max_iterations: usize,
    /// Aim ψ at ψf + 2πk nearest to the initial trajectory's landing (the same posture).
    pub wrap_psi: bool,
    /// When the SCP does not converge, retry once with `degree + 2`.
    pub retry_degree: bool,
    /// [`Family::Sphere`]: the azimuth α ends this many extra turns around the axis (0: the
    /// shorter way from the start's azimuth to the end's). [`plan`] refuses a non-zero one
    /// with another family.
    pub windings: i32,
    /// Which singular sets the path must keep away from besides cos θ = 0 (see
    /// [`Regularity`]).
    pub regularity: Regularity,
    /// The planner's tolerances and tuning ([`PlannerSettings::default`] unless changed).
    pub settings: PlannerSettings,
}

/// Which regularity a plan keeps (docs/theory.md, "Singular sets").
///
/// cos θ = 0 (eq. 1) and D(θ, φ) = 0 (eq. 7) bind every trajectory: there the rotor speeds
/// blow up, so every plan keeps D of one sign. ḟ13 = 0 binds only the flat-output
/// coordinates: the flat inverse (eq. 15) and the paper's PD (eq. 17–18, λ3 = −ḟ13 in
/// eq. 14) divide by it. Plans in θ, φ, θ3 with ψ by quadrature never do, so they may start
/// and end at rest, where ḟ13 = 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Regularity {
    /// [`Regularity::FlatInverse`] for the flat-output family and for boundary data that
    /// meet the sign condition (ḟ13 ≠ 0 at both ends, of the sign of f13(q_f) − f13(q_0)),
    /// so that such plans can also be flown by the paper's PD; [`Regularity::DSign`]
    /// otherwise (rest ends, for example).
    Auto,
    /// ḟ13 keeps its sign with the margin `Limits::flat_margin` (D monotone along the path):
    /// the flat inverse (eq. 15) and the paper's PD are regular all along.
    FlatInverse,
    /// D keeps its sign with |D|/|A n| at least `Limits::flat_margin` times the smaller of
    /// its end values (a plan first tries `PlannerSettings::d_keep` times it); ḟ13 may
    /// vanish or change sign. Not for the flat-output family.
    DSign,
}

impl Regularity {
    /// Every regularity.
    pub const ALL: [Regularity; 3] = [Regularity::Auto, Regularity::FlatInverse, Regularity::DSign];

    /// "auto", "flat_inverse" or "d_sign".
    pub fn name(self) -> &'static str {
        match self {
            Regularity::Auto => "auto",
            Regularity::FlatInverse => "flat_inverse",
            Regularity::DSign => "d_sign",
        }
    }

    /// From [`Regularity::name`].
    pub fn from_name(name: &str) -> Option<Regularity> {
        Regularity::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// Range of [`PlanOptions::samples`].
pub const SAMPLES_RANGE: core::ops::RangeInclusive<usize> = 8..=5000;
/// Range of [`PlanOptions::degree`].
pub const DEGREE_RANGE: core::ops::RangeInclusive<usize> = 1..=10;
/// Range of [`PlanOptions::max_iterations`] (each iteration solves at least one QP).
pub const MAX_ITERATIONS_RANGE: core::ops::RangeInclusive<usize> = 1..=10_000;

impl PlanOptions {
    /// Check the ranges of `samples`, `degree`, `max_iterations` and `windings`, and the
    /// settings ([`PlannerSettings::validate`]).
    pub fn validate(&self) -> Result<(), PlanError> {
        for (what, value, range) in [
            ("samples", self.samples, SAMPLES_RANGE),
            ("degree", self.degree, DEGREE_RANGE),
            ("max_iterations", self.max_iterations, MAX_ITERATIONS_RANGE),
        ] {
            if !range.contains(&value) {
                return Err(PlanError::InvalidInput {
                    what,
                    message: format!(
                        "{what} must be in {}..={}, got {value}",
                        range.start(),
                        range.end()
                    ),
                });
            }
        }
        if !WINDINGS_RANGE.contains(&self.windings) {
            return Err(PlanError::InvalidInput {
                what: "windings",
                message: format!(
                    "windings must be in {}..={}, got {}",
                    WINDINGS_RANGE.start(),
                    WINDINGS_RANGE.end(),
                    self.windings
                ),
            });
        }
        self.settings.validate()
    }
}

/// Range of [`PlanOptions::windings`].
pub const WINDINGS_RANGE: core::ops::RangeInclusive<i32> = -3..=3;

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            family: Family::Angles,
            objective: Objective::Energy,
            samples: 100,
            degree: 4,
            max_iterations: 200,
            wrap_psi: true,
            retry_degree: true,
            windings: 0,
            regularity: Regularity::Auto,
            settings: PlannerSettings::default(),
        }
    }
}

/// How a plan's solve ended (every plan returned is verified on the dense grid).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanStatus {
    /// The SCP converged: the step and the objective's change fell below their tolerances.
    Solved,
    /// The first iterate that met every constraint was taken (replans, and plans that stop
    /// at feasibility).
    Feasible,
    /// The SCP stopped short of convergence with an iterate that meets every constraint and
    /// lands ψ within [`PlannerSettings::psi_accept`] (verified like any plan): at the
    /// iteration limit, after steps without progress, or at a point where no step improves
    /// the merit (a stationary point of the penalty at [`PlannerSettings::mu_max`], or a
    /// trust region collapsed below [`PlannerSettings::rho_min`]).
    FeasibleIterationLimit,
}

impl PlanStatus {
    /// Every status, in the order of the variants.
    pub const ALL: [PlanStatus; 3] = [
        PlanStatus::Solved,
        PlanStatus::Feasible,
        PlanStatus::FeasibleIterationLimit,
    ];

    /// `"solved"`, `"feasible"` or `"feasible_iteration_limit"` (the Python report's).
    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Feasible => "feasible",
            PlanStatus::FeasibleIterationLimit => "feasible_iteration_limit",
        }
    }

    /// The status of [`PlanStatus::name`].
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl core::fmt::Display for PlanStatus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Facts about a plan: solver statistics and the verified figures of the trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    pub status: PlanStatus,
    pub iterations: usize,
    pub qp_solves: usize,
    pub qp_iterations: usize,
    pub solve_seconds: f64,
    pub qp_seconds: f64,
    pub objective: f64,
    /// ∫ Σ θ̇ᵢ² dt (rad²/s).
    pub energy: f64,
    /// max |θ̇1|, |θ̇2|, |θ̇3| on the verification grid (rad/s).
    pub peak_speeds: [f64; 3],
    /// max |θ̈1|, |θ̈2|, |θ̈3| on the verification grid (rad/s²; central differences of the
    /// exact speeds over 1e-4 of the fall).
    pub peak_accels: [f64; 3],
    pub theta3_range: (f64, f64),
    /// Smallest |D|/|A n| and |ḟ13| on the verification grid.
    pub min_abs_d: f64,
    pub min_abs_f13_dot: f64,
    /// min |cos θ| on the verification grid.
    pub min_abs_cos_theta: f64,
    /// ψ̇ and ψ̈ at t0 and tf (rad/s, rad/s²).
    pub psi_dot_ends: (f64, f64),
    pub psi_ddot_ends: (f64, f64),
    /// Posture at tf minus the maneuver's end posture (rad; ψ modulo 2π; in the sphere
    /// family with ψ(tf) from the quadrature rule on twice the trajectory's panels).
    pub end_error: [f64; 4],
    /// Whole turns of ψ between the plan's ψ(tf) and the maneuver's ψf (0 unless
    /// `wrap_psi` chose an equivalent target).
    pub psi_turns: i64,
    /// Worst margins on the verification grid (positive = satisfied): θ3 − lo, hi − θ3,
    /// limit − |speed| per actuator (∞ where unlimited), |ḟ13| − required.
    pub margin_theta3: (f64, f64),
    pub margin_speed: [f64; 3],
    /// limit − |acceleration| per actuator (∞ where unlimited).
    pub margin_accel: [f64; 3],
    pub margin_flat: f64,
    pub samples: usize,
    pub verified_points: usize,
    /// The regularity the plan keeps (resolved: never [`Regularity::Auto`]).
    pub regularity: Regularity,
}

/// A planned maneuver: the exact trajectory and its report.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub trajectory: Trajectory,
    pub maneuver: Maneuver,
    /// The limits planned with, the device's own applied ([`Limits::applied`]). On a plan
    /// that keeps D of one sign, `flat_margin` is the D margin it kept
    /// ([`PlannerSettings::d_keep`] where it planned with it); replans keep it.
    pub limits: Limits,
    pub options: PlanOptions,
    pub report: Report,
    /// Free coefficients per channel (the decision variables), for warm starts.
    pub coefficients: Vec<f64>,
}

impl Plan {
    /// Everything at time t (exact: polynomials and quadrature).
    pub fn eval(&self, t: f64) -> Result<TrajectoryPoint, Error> {
        self.trajectory.eval(t)
    }

    pub fn duration(&self) -> f64 {
        self.trajectory.duration
    }

    /// Whether the paper's flat-output PD (eq. 17–18) can fly this plan: it divides by
    /// λ3 = −ḟ13 (eq. 14), so ḟ13 must keep away from 0 all along, which plans of
    /// [`Regularity::FlatInverse`] guarantee. A plan of [`Regularity::DSign`] (one that
    /// starts or ends at rest, for example) gets [`PlanError::Infeasible`] with condition
    /// `"lambda3"`, naming the smallest |ḟ13| of the plan and the cure: the replanning
    /// controller, whose tracker never divides by λ3.
    pub fn check_flat_pd(&self) -> Result<(), PlanError> {
        if self.report.regularity == Regularity::FlatInverse {
            return Ok(());
        }
        let at_rest: Vec<End> = [
            (End::Start, &self.maneuver.start_rates),
            (End::End, &self.maneuver.end_rates),
        ]
        .iter()
        .filter(|(_, r)| r[0] == 0.0 && r[1] == 0.0)
        .map(|(e, _)| *e)
        .collect();
        Err(PlanError::Infeasible(Box::new(Refusal::Lambda3 {
            min_abs_f13_dot: self.report.min_abs_f13_dot,
            at_rest,
        })))
    }
}
