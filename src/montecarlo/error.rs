//! Why a Monte Carlo study could not run: [`MonteCarloError`], and the constructor of its
//! bad-argument case that the other parts of the study share.

use crate::error::Error;

/// Why a Monte Carlo study could not run.
#[derive(Clone, Debug, PartialEq)]
pub enum MonteCarloError {
    /// A bad argument: its name and a message with the numbers.
    InvalidInput { what: &'static str, message: String },
    /// The model rejected the plan, device or controller configuration.
    Model(Error),
    /// Every one of [`MAX_DEVICE_DRAWS`] device draws of a run was invalid.
    ///
    /// [`MAX_DEVICE_DRAWS`]: super::MAX_DEVICE_DRAWS
    Rejected {
        index: u64,
        draws: usize,
        last: Error,
    },
    /// [`Watch::cancel`] was called: the study stopped after `done` runs.
    ///
    /// [`Watch::cancel`]: crate::watch::Watch::cancel
    Cancelled { done: usize },
}

impl MonteCarloError {
    /// Short name of the failed condition.
    pub fn condition(&self) -> &str {
        match self {
            MonteCarloError::InvalidInput { what, .. } => what,
            MonteCarloError::Model(_) => "model",
            MonteCarloError::Rejected { .. } => "rejected_devices",
            MonteCarloError::Cancelled { .. } => "cancelled",
        }
    }
}

impl From<Error> for MonteCarloError {
    fn from(e: Error) -> Self {
        MonteCarloError::Model(e)
    }
}

impl core::fmt::Display for MonteCarloError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MonteCarloError::InvalidInput { message, .. } => write!(f, "{message}"),
            MonteCarloError::Model(e) => write!(f, "{e}"),
            MonteCarloError::Rejected { index, draws, last } => write!(
                f,
                "run {index}: all {draws} draws of the plant device were invalid (last: {last}); \
                 the mass or centre-of-mass dispersions are too large for this device"
            ),
            MonteCarloError::Cancelled { done } => {
                write!(f, "the study was cancelled after {done} runs")
            }
        }
    }
}

impl std::error::Error for MonteCarloError {}

pub(super) fn invalid(what: &'static str, message: String) -> MonteCarloError {
    MonteCarloError::InvalidInput { what, message }
}
