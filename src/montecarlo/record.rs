//! What one run did: its [`RunRecord`], and the [`Outcome`] the statistics read from it.

use super::draw::Draw;
use super::stats::Outcome;
use crate::error::Error;

/// What one run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunRecord {
    pub index: u64,
    pub draw: Draw,
    /// Last posture − the maneuver's end posture (ψ wrapped to (−π, π]) (rad).
    pub final_error: [f64; 4],
    /// (min, max) of θ3 over the run's samples (rad).
    pub theta3_range: [f64; 2],
    /// θ3 stayed within the plan's θ3 limits widened by the study's `theta3_slack`.
    pub theta3_within: bool,
    /// max |delivered speed| per actuator (rad/s).
    pub peak_speeds: [f64; 3],
    /// Time of the last sample (s).
    pub t_end: f64,
    /// Where and why the run stopped early (the model's error), if it did.
    pub stop: Option<(f64, Error)>,
    /// Successful and failed replans (0 for the PD); replans planned but not flown.
    pub replans: usize,
    pub replan_failures: usize,
    pub replan_rejections: usize,
    /// The adaptive loop's identification: |K̂ − K| / |K| at the end and the identified
    /// time constants (s); `None` for the other loops.
    pub k_error: Option<f64>,
    pub time_constants: Option<[f64; 3]>,
    /// All |final error| ≤ tolerance, θ3 within limits, no stop.
    pub success: bool,
}

impl RunRecord {
    /// The figures [`Aggregate::of`] needs.
    ///
    /// [`Aggregate::of`]: super::Aggregate::of
    pub fn outcome(&self) -> Outcome {
        Outcome {
            index: self.index,
            final_error: self.final_error,
            theta3_within: self.theta3_within,
            stopped: self.stop.is_some(),
            success: self.success,
            rejected: self.draw.rejected,
        }
    }
}
