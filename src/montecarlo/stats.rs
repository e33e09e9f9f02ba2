//! Statistics over the runs of a study: [`Outcome`] (the figures of one run that they use)
//! and [`Aggregate`] (success counts, mean and spread, percentiles, the worst runs).

use super::error::{invalid, MonteCarloError};

/// Percentile levels of the |landing error| in an [`Aggregate`] (linear interpolation
/// between order statistics, as numpy's default).
pub const PERCENTILES: [f64; 5] = [50.0, 90.0, 95.0, 99.0, 100.0];

/// The part of a [`RunRecord`] that the aggregate statistics use.
///
/// [`RunRecord`]: super::RunRecord
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    pub index: u64,
    pub final_error: [f64; 4],
    pub theta3_within: bool,
    pub stopped: bool,
    pub success: bool,
    pub rejected: usize,
}

/// Statistics over the runs of a study.
#[derive(Clone, Debug, PartialEq)]
pub struct Aggregate {
    pub runs: usize,
    pub successes: usize,
    /// successes / runs.
    pub success_rate: f64,
    /// Runs that landed with every |landing error| ≤ tolerance (θ3 aside).
    pub within_tolerance: usize,
    /// Runs whose θ3 stayed within the plan's limits.
    pub theta3_within: usize,
    /// Runs that stopped early.
    pub stopped: usize,
    /// Device draws rejected, summed over the runs.
    pub rejected_draws: usize,
    /// Mean and standard deviation (n − 1; 0 for one run) of the signed landing error
    /// per angle (rad), over the runs that landed: a run that stopped in mid-fall has no
    /// landing (its error at the stop is in its record). NaN when none landed.
    pub mean: [f64; 4],
    pub std: [f64; 4],
    /// Percentiles of |landing error| per angle (rad) over the runs that landed, one row per
    /// level of [`PERCENTILES`]; NaN when none landed.
    pub abs_percentiles: [[f64; 4]; 5],
    /// Indices of the worst runs, worst first: failures before successes, then by the
    /// largest |landing error| over the angles (NaN counts as the largest), then by index.
    pub worst: Vec<u64>,
}

/// max |landing error| over the angles, NaN counted as +∞.
fn severity(o: &Outcome) -> f64 {
    o.final_error.iter().fold(0.0f64, |m, e| {
        if e.is_nan() {
            f64::INFINITY
        } else {
            m.max(e.abs())
        }
    })
}

/// Linear interpolation between the order statistics of sorted `v` (numpy's default).
fn percentile(sorted: &[f64], level: f64) -> f64 {
    let n = sorted.len();
    let rank = level / 100.0 * (n - 1) as f64;
    let lo = rank.floor() as usize;
    let hi = rank.ceil() as usize;
    let w = rank - lo as f64;
    sorted[lo] + (sorted[hi] - sorted[lo]) * w
}

impl Aggregate {
    /// Statistics of `outcomes` (at least one) for a landing `tolerance` (rad), keeping the
    /// `keep_worst` worst indices.
    pub fn of(
        outcomes: &[Outcome],
        tolerance: f64,
        keep_worst: usize,
    ) -> Result<Aggregate, MonteCarloError> {
        let n = outcomes.len();
        if n == 0 {
            return Err(invalid("runs", "statistics need at least one run".into()));
        }
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(invalid(
                "tolerance",
                format!("tolerance must be positive and finite, got {tolerance}"),
            ));
        }
        let count = |f: &dyn Fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
        let successes = count(&|o| o.success);
        let landed: Vec<&Outcome> = outcomes.iter().filter(|o| !o.stopped).collect();
        let l = landed.len();
        let mut mean = [f64::NAN; 4];
        let mut std = [f64::NAN; 4];
        let mut abs_percentiles = [[f64::NAN; 4]; 5];
        for k in (0..4).filter(|_| l > 0) {
            let e: Vec<f64> = landed.iter().map(|o| o.final_error[k]).collect();
            let m = e.iter().sum::<f64>() / l as f64;
            mean[k] = m;
            std[k] = if l > 1 {
                (e.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (l - 1) as f64).sqrt()
            } else {
                0.0
            };
            let mut a: Vec<f64> = e.iter().map(|x| x.abs()).collect();
            a.sort_by(f64::total_cmp);
            for (row, &level) in abs_percentiles.iter_mut().zip(PERCENTILES.iter()) {
                row[k] = percentile(&a, level);
            }
        }
        let mut order: Vec<&Outcome> = outcomes.iter().collect();
        order.sort_by(|a, b| {
            a.success
                .cmp(&b.success)
                .then(severity(b).total_cmp(&severity(a)))
                .then(a.index.cmp(&b.index))
        });
        Ok(Aggregate {
            runs: n,
            successes,
            success_rate: successes as f64 / n as f64,
            within_tolerance: count(&|o| {
                !o.stopped && o.final_error.iter().all(|e| e.abs() <= tolerance)
            }),
            theta3_within: count(&|o| o.theta3_within),
            stopped: count(&|o| o.stopped),
            rejected_draws: outcomes.iter().map(|o| o.rejected).sum(),
            mean,
            std,
            abs_percentiles,
            worst: order.iter().take(keep_worst).map(|o| o.index).collect(),
        })
    }
}
