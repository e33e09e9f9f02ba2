//! Sequential convex programming over the free coefficients of a trajectory family.
//!
//! At each iterate the objective is Gauss–Newton-linearised and every constraint is
//! linearised at the samples ([`linearize`]); the QP (trust region on the coefficients, one
//! ℓ∞ slack per constraint group with an exact penalty) is assembled by constraint
//! generation and solved by Clarabel ([`subproblem`]); the step is accepted or the trust
//! region shrinks by the ratio of actual to predicted merit reduction ([`trust_region`]).
//! After convergence every constraint is verified on a grid 10× denser than the samples
//! ([`verify`]); points that fail are added to the samples and the iteration resumes
//! ([`mod@solve`]). The problem itself — bases, samples, margins, warm starts — is set up by
//! [`transcribe`]; the Sphere family's degree and tries are chosen by [`sphere`].
//!
//! Data flows one way: transcribe → linearize → subproblem → trust_region → verify → solve;
//! the planner's strategy and analyses (`planner::strategy`, `planner::speed`) call
//! [`solve()`] only. The tuning constants are the fields of
//! [`crate::planner::PlannerSettings`], which every part reads from the problem or the options.

mod linearize;
mod solve;
mod sphere;
mod subproblem;
mod transcribe;
mod trust_region;
mod verify;

pub use solve::restore;
pub(super) use solve::{solve, Warm};
pub(super) use sphere::{sphere_degree, sphere_tries};
pub(super) use transcribe::peak_scales;
