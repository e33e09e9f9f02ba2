//! What a plan call returns when it returns no plan: [`PlanError`], with the typed
//! [`Condition`] a pre-check refusal names, the [`Violated`] constraint of a stopped run and
//! the fallback [`Attempt`]s made after it. Every message is rendered here, by `Display`,
//! from the data (the optimiser's own stop message aside).

use std::fmt;

use super::reach::PsiReach;
use super::refusal::Refusal;
use crate::error::Error;
use crate::planner::{ActuatorReport, SpeedLimitReport, DEGREE_RANGE};

/// A condition that no trajectory can satisfy ([`PlanError::Infeasible`]), found before or
/// instead of any optimisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Condition {
    /// θ3 at an end outside `Limits::theta3`.
    Theta3Range,
    /// |θ| at an end beyond 90° less `Limits::euler_margin` (eq. 1's Euler singularity).
    Euler,
    /// An actuator speed that the boundary rates fix at an end beyond its speed limit.
    BoundarySpeed,
    /// An end on the singular set D = 0 of eq. (7), or the ends on opposite sides of it.
    InputTransform,
    /// The flat map of eq. (11) or its inverse (eq. 15) is singular at an end.
    FlatMap,
    /// ḟ13 at the ends does not have the sign of f13(q_f) − f13(q_0) (docs/theory.md §4).
    SignCondition,
    /// No admissible path makes the ψ turn (the geometric bound, [`super::psi_reach`]).
    PsiTurn,
    /// The paper's PD cannot fly the plan: λ3 = −ḟ13 reaches 0 on it (eq. 14, 17–18).
    Lambda3,
}

impl Condition {
    /// Every condition, in the order of the pre-check.
    pub const ALL: [Condition; 8] = [
        Condition::Theta3Range,
        Condition::Euler,
        Condition::BoundarySpeed,
        Condition::InputTransform,
        Condition::FlatMap,
        Condition::SignCondition,
        Condition::PsiTurn,
        Condition::Lambda3,
    ];

    /// Short name, as Python's `InfeasibleError.condition`: "theta3_range", "euler",
    /// "boundary_speed", "input_transform", "flat_map", "sign_condition", "psi_turn" or "lambda3".
    pub fn name(&self) -> &'static str {
        match self {
            Condition::Theta3Range => "theta3_range",
            Condition::Euler => "euler",
            Condition::BoundarySpeed => "boundary_speed",
            Condition::InputTransform => "input_transform",
            Condition::FlatMap => "flat_map",
            Condition::SignCondition => "sign_condition",
            Condition::PsiTurn => "psi_turn",
            Condition::Lambda3 => "lambda3",
        }
    }

    /// The condition of a name (the inverse of [`Condition::name`]).
    pub fn parse(name: &str) -> Option<Condition> {
        Condition::ALL.into_iter().find(|c| c.name() == name)
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One fallback of the planner's strategy after a run that stopped without a plan
/// ([`PlanError::NotConverged`]), with what it found.
#[derive(Clone, Debug, PartialEq)]
pub enum Attempt {
    /// The same family two degrees higher ([`super::PlanOptions::degree`] + 2) did not plan.
    RicherDegree { degree: usize },
    /// The geometric bound on the ψ turn ([`super::psi_reach`]) found the turn reachable,
    /// but only this way (its explanation).
    PsiBound(PsiReach),
    /// Paths in (χ, α) around A n (the Sphere family) did not plan, as (degree, windings).
    Sphere { tries: Vec<(usize, i32)> },
    /// The Sphere family was not tried: the boundary rates of χ are `rates` times its mean
    /// rate, and no χ polynomial up to the highest degree brakes from them: at best χ̇
    /// falls to `floor` times the ḟ13 margin's shape.
    SphereNotTried { floor: f64, rates: (f64, f64) },
    /// The speed-limit analysis did not finish, so whether the limits can be met is unknown.
    SpeedAnalysis(Box<PlanError>),
    /// The same planning with `Limits::flat_margin` divided by `relax` (to `flat_margin`):
    /// the smallest |ḟ13| of its verified plan, or `None` when it found none.
    RelaxedMargin {
        flat_margin: f64,
        relax: f64,
        min_abs_f13_dot: Option<f64>,
    },
    /// Keeping D of one sign only ([`super::Regularity::DSign`]) did not plan either.
    DSign,
    /// The run that stopped was one of a speed analysis ([`super::speed_limit_analysis`],
    /// [`super::min_duration`]): its `stage` at a fall of `duration` (s).
    AnalysisStage { stage: &'static str, duration: f64 },
}

impl Attempt {
    /// Short name, as Python's `ConvergenceError.attempts`: "richer_degree", "psi_bound",
    /// "sphere", "sphere_not_tried", "speed_analysis", "relaxed_margin", "d_sign" or
    /// "analysis_stage".
    pub fn name(&self) -> &'static str {
        match self {
            Attempt::RicherDegree { .. } => "richer_degree",
            Attempt::PsiBound(_) => "psi_bound",
            Attempt::Sphere { .. } => "sphere",
            Attempt::SphereNotTried { .. } => "sphere_not_tried",
            Attempt::SpeedAnalysis(_) => "speed_analysis",
            Attempt::RelaxedMargin { .. } => "relaxed_margin",
            Attempt::DSign => "d_sign",
            Attempt::AnalysisStage { .. } => "analysis_stage",
        }
    }
}

impl fmt::Display for Attempt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Attempt::RicherDegree { degree } => {
                write!(f, "degree {degree} (two higher) did not plan either")
            }
            Attempt::PsiBound(r) => f.write_str(&r.explain()),
            Attempt::Sphere { tries } => write!(
                f,
                "paths in the polar angle and azimuth around A n (family 'sphere', as (degree, windings): {}) \
                 did not reach it either",
                tries
                    .iter()
                    .map(|(d, w)| format!("({d}, {w})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Attempt::SphereNotTried {
                floor,
                rates: (r0, r1),
            } => write!(
                f,
                "paths in the polar angle chi and azimuth around A n (family 'sphere', D = |A n| cos chi) \
                 were not tried: the boundary rates of chi are {r0:.1} and {r1:.1} times its mean rate over the \
                 fall, and no chi polynomial of the family up to degree {} brakes from them without turning \
                 back: at best chi_dot falls to {floor:.3} times the f13_dot margin's shape at the \
                 samples, and below 0 D is not monotone. Boundary rates of theta and phi that change D \
                 more slowly, or end values of D further apart, would help",
                DEGREE_RANGE.end(),
            ),
            Attempt::SpeedAnalysis(e) => write!(
                f,
                "the speed-limit analysis (the same maneuver without the limits, then its \
                 min-max peak) did not finish either, so whether the limits can be met is not \
                 known: {e}"
            ),
            Attempt::RelaxedMargin {
                flat_margin,
                relax,
                min_abs_f13_dot,
            } => {
                let share = if *relax == 5.0 {
                    "a fifth".to_string()
                } else {
                    format!("1/{relax} of it")
                };
                match min_abs_f13_dot {
                    Some(v) => write!(
                        f,
                        "with Limits.flat_margin = {flat_margin} ({share}) the planner finds a verified \
                         plan, whose smallest |f13_dot| is {v:.3e} 1/s"
                    ),
                    None => write!(
                        f,
                        "with Limits.flat_margin = {flat_margin} ({share}) it does not find one either"
                    ),
                }
            }
            Attempt::DSign => f.write_str(
                "keeping D of one sign only (regularity 'd_sign', paths that may turn back in D) \
                 it does not plan either",
            ),
            Attempt::AnalysisStage { stage, duration } => write!(
                f,
                "this run was the speed analysis's {stage} at a fall of {duration:.4} s: the \
                 shortest fall that meets the limits is not known"
            ),
        }
    }
}

/// Why no plan was returned.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanError {
    /// Invalid input or a singular state (from the model).
    Model(Error),
    /// Bad maneuver or limits (non-positive duration, lo ≥ hi, NaN, …).
    InvalidInput { what: &'static str, message: String },
    /// A condition that no trajectory can satisfy, checked before any optimisation: what
    /// failed, with its numbers ([`Refusal::condition`] names the condition).
    Infeasible(Box<Refusal>),
    /// The speed limits cannot be met in this duration; the report quantifies it.
    SpeedLimit(Box<SpeedLimitReport>),
    /// The actuators' speed and acceleration limits are not met in this duration: required
    /// vs available per actuator and the shortest fall that meets them.
    ActuatorLimits(Box<ActuatorReport>),
    /// The optimiser stopped without a verified plan.
    NotConverged {
        iterations: usize,
        violation: f64,
        psi_error: f64,
        /// The constraint that the last iterate (or the dense verification) violates most,
        /// when one does; the message gives its time, value and bound.
        constraint: Option<Violated>,
        /// What the optimiser's stop says (its reason, the worst constraint and where).
        message: String,
        /// What the fallback strategy tried after it, in order, and what each found.
        attempts: Vec<Attempt>,
    },
}

/// A constraint of the planner, as the one a stopped run violates most
/// ([`PlanError::NotConverged`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Violated {
    /// θ3 outside `Limits::theta3`.
    Theta3,
    /// |θ| beyond 90° less `Limits::euler_margin` (the Euler singularity, eq. 15).
    Euler,
    /// ḟ13 keeps its sign but falls short of the margin `Limits::flat_margin` asks.
    FlatMargin,
    /// ḟ13 changes sign: D(θ, φ) is not monotone (the sign condition of
    /// [`super::Regularity::FlatInverse`]).
    FlatSign,
    /// |D|/|A n| below its margin, or D of the wrong sign ([`super::Regularity::DSign`]): the path
    /// nears the singular set D = 0 of eq. (7), where the rotor speeds diverge.
    DMargin,
    /// The speed of actuator `i` (0 rotor 1, 1 rotor 2, 2 the hinge) above its limit.
    Speed(usize),
    /// The acceleration of actuator `i` above its limit.
    Accel(usize),
}

impl Violated {
    /// Short name: "theta3", "euler", "flat_margin", "flat_sign", "d_margin", "rotor1_speed",
    /// "rotor2_speed" or "hinge_speed".
    pub fn name(&self) -> &'static str {
        match self {
            Violated::Theta3 => "theta3",
            Violated::Euler => "euler",
            Violated::FlatMargin => "flat_margin",
            Violated::FlatSign => "flat_sign",
            Violated::DMargin => "d_margin",
            Violated::Speed(0) => "rotor1_speed",
            Violated::Speed(1) => "rotor2_speed",
            Violated::Speed(_) => "hinge_speed",
            Violated::Accel(0) => "rotor1_accel",
            Violated::Accel(1) => "rotor2_accel",
            Violated::Accel(_) => "hinge_accel",
        }
    }
}

impl PlanError {
    /// Short name of the failed condition.
    pub fn condition(&self) -> &str {
        match self {
            PlanError::Model(_) => "model",
            PlanError::InvalidInput { what, .. } => what,
            PlanError::Infeasible(r) => r.condition().name(),
            PlanError::SpeedLimit(_) => "speed_limit",
            PlanError::ActuatorLimits(_) => "actuator_limits",
            PlanError::NotConverged { .. } => "not_converged",
        }
    }
}

impl From<Error> for PlanError {
    fn from(e: Error) -> Self {
        PlanError::Model(e)
    }
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlanError::Model(e) => write!(f, "{e}"),
            PlanError::InvalidInput { message, .. } => write!(f, "{message}"),
            PlanError::Infeasible(r) => write!(f, "{r}"),
            PlanError::SpeedLimit(r) => write!(f, "{r}"),
            PlanError::ActuatorLimits(r) => write!(f, "{r}"),
            PlanError::NotConverged {
                message, attempts, ..
            } => {
                write!(f, "{message}")?;
                attempts.iter().try_for_each(|a| write!(f, "; {a}"))
            }
        }
    }
}

impl std::error::Error for PlanError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn condition_names_round_trip_and_are_distinct() {
        for c in Condition::ALL {
            assert_eq!(Condition::parse(c.name()), Some(c));
            assert_eq!(c.to_string(), c.name());
        }
        let mut names: Vec<&str> = Condition::ALL.iter().map(Condition::name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Condition::ALL.len());
        assert_eq!(Condition::parse("no_such_condition"), None);
    }

    #[test]
    fn a_stopped_run_renders_its_attempts_after_its_message_in_order() {
        let e = PlanError::NotConverged {
            iterations: 3,
            violation: 0.5,
            psi_error: 0.0,
            constraint: None,
            message: "planner did not converge".to_string(),
            attempts: vec![
                Attempt::RicherDegree { degree: 6 },
                Attempt::RelaxedMargin {
                    flat_margin: 0.05,
                    relax: 5.0,
                    min_abs_f13_dot: None,
                },
                Attempt::DSign,
                Attempt::AnalysisStage {
                    stage: "min-max plan",
                    duration: 0.55,
                },
            ],
        };
        assert_eq!(e.condition(), "not_converged");
        let PlanError::NotConverged { attempts, .. } = &e else {
            unreachable!()
        };
        let names: Vec<&str> = attempts.iter().map(Attempt::name).collect();
        assert_eq!(
            names,
            [
                "richer_degree",
                "relaxed_margin",
                "d_sign",
                "analysis_stage"
            ]
        );
        assert_eq!(
            e.to_string(),
            "planner did not converge; degree 6 (two higher) did not plan either; with \
             Limits.flat_margin = 0.05 (a fifth) it does not find one either; keeping D of one \
             sign only (regularity 'd_sign', paths that may turn back in D) it does not plan \
             either; this run was the speed analysis's min-max plan at a fall of 0.5500 s: the \
             shortest fall that meets the limits is not known"
        );
        // A plan's error carries an analysis that did not finish as one attempt.
        let analysis = Attempt::SpeedAnalysis(Box::new(e));
        let text = analysis.to_string();
        assert!(
            text.contains("whether the limits can be met is not known: planner did not converge"),
            "{text}"
        );
    }
}
