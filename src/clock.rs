//! The sample times of a run: a controller's samples every T from the start, and the last one
//! at the run's end — the landing — also where T does not divide the duration (the last step
//! is then shorter than T).

/// A duration within this fraction of a whole number of samples is that whole number, so that
/// rounding (0.8 s / 1 ms = 800.000…01) makes no sliver of a last step.
const WHOLE: f64 = 1e-9;

/// Samples at t0 + k·T for k < [`SampleClock::steps`], and the last at t0 + duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleClock {
    t0: f64,
    dt: f64,
    duration: f64,
    steps: usize,
    /// The last step is shorter than T.
    partial: bool,
}

impl SampleClock {
    /// How many steps a run of `duration` at sample time `dt` has, as a float, to be checked
    /// against a limit before it is built: ⌈duration / dt⌉, or the whole number it is within
    /// 1e-9 of.
    pub fn steps_for(duration: f64, dt: f64) -> f64 {
        Self::count(duration, dt).0
    }

    /// The step count and whether the last step is shorter than T.
    fn count(duration: f64, dt: f64) -> (f64, bool) {
        let ratio = duration / dt;
        let whole = libm::round(ratio);
        if (ratio - whole).abs() <= WHOLE * whole.max(1.0) {
            (whole, false)
        } else {
            (libm::ceil(ratio), true)
        }
    }

    /// The clock of a run from `t0` for `duration` (finite, ≥ 0) at sample time `dt` (> 0),
    /// whose step count ([`SampleClock::steps_for`]) the caller has bounded.
    pub fn new(t0: f64, duration: f64, dt: f64) -> Self {
        let (steps, partial) = Self::count(duration, dt);
        SampleClock {
            t0,
            dt,
            duration,
            steps: steps as usize,
            partial,
        }
    }

    /// Steps from the first sample to the last (the run has `steps() + 1` samples).
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Time of sample `k` (s); `k = steps()` is the run's end.
    pub fn time(&self, k: usize) -> f64 {
        if self.partial && k >= self.steps {
            self.t0 + self.duration
        } else {
            self.t0 + k as f64 * self.dt
        }
    }

    /// Length of the step from sample `k` to sample `k + 1` (s): T, or what is left of the
    /// duration for the last step.
    pub fn step(&self, k: usize) -> f64 {
        if self.partial && k + 1 >= self.steps {
            self.duration - k as f64 * self.dt
        } else {
            self.dt
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dividing_sample_time_keeps_the_grid() {
        let c = SampleClock::new(0.0, 0.8, 1e-3);
        assert_eq!(c.steps(), 800);
        assert_eq!(c.time(800), 800.0 * 1e-3);
        assert_eq!(c.step(799), 1e-3);
    }

    #[test]
    fn the_last_sample_is_the_landing() {
        // 0.4517 s at 1 ms: 451 whole steps and one of 0.7 ms.
        let c = SampleClock::new(0.25, 0.4517, 1e-3);
        assert_eq!(c.steps(), 452);
        assert_eq!(c.time(451), 0.25 + 451.0 * 1e-3);
        assert_eq!(c.time(452), 0.25 + 0.4517);
        assert!((c.step(451) - 0.7e-3).abs() < 1e-15);
        assert_eq!(c.step(450), 1e-3);
        let total: f64 = (0..c.steps()).map(|k| c.step(k)).sum();
        assert!((total - 0.4517).abs() < 1e-12);
    }

    #[test]
    fn a_run_shorter_than_a_sample_is_one_short_step() {
        let c = SampleClock::new(0.0, 3e-4, 1e-3);
        assert_eq!(c.steps(), 1);
        assert_eq!(c.step(0), 3e-4);
        assert_eq!(c.time(1), 3e-4);
        let empty = SampleClock::new(1.0, 0.0, 1e-3);
        assert_eq!((empty.steps(), empty.time(0)), (0, 1.0));
    }
}
