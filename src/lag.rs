//! Actuator lag, `no_std`: estimating a first-order servo's time constant from commanded and
//! measured speeds, and leading the command so that a lagging servo follows a smooth
//! reference.
//!
//! A servo with time constant τ obeys τ ṡ = c − s (s the delivered speed, c the command). The
//! command c = r + τ ṙ makes s = r exactly for a smooth reference r (s − r then obeys
//! τ (ṡ − ṙ) = −(s − r), so an initial gap decays and none is created). Held over a sample of
//! length T at the sample's midpoint, the lead leaves an error of second order in T
//! (tested). Without the lead the servo lags the reference by about τ ṙ: on a hinge that
//! flies a plan's θ̇3 of tens of rad/s, a few milliseconds of lag cost degrees of θ3.
//!
//! The time constant is identified from the samples: held at c over a sample of length T, the
//! servo moves from s_k to s_{k+1} = c + (s_k − c) e^{−T/τ}, so the decay δ = e^{−T/τ} is the
//! least-squares slope of (s_{k+1} − c) on (s_k − c), started at a prior (the configured τ)
//! with the weight of `prior_weight` samples of a 1 rad/s gap.

use nalgebra::Vector3;

use crate::error::Result;
use crate::math::{exp, ln};
use crate::validate::{non_negative, positive};

/// The lead and its time-constant estimates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LagConfig {
    /// Prior (or known) time constant per actuator (rotor 1, rotor 2, hinge) (s). Default 0.
    pub time_constants: [f64; 3],
    /// Estimate the time constants in flight (`true`, default) or use `time_constants` as
    /// they are.
    pub estimate: bool,
    /// Weight of the prior, in samples of a 1 (rad/s)² squared gap. Default 1.
    pub prior_weight: f64,
    /// Gaps |s_k − c| below this (rad/s) carry no information (encoder resolution). Default
    /// 1e-3.
    pub min_gap: f64,
}

impl Default for LagConfig {
    fn default() -> Self {
        LagConfig {
            time_constants: [0.0; 3],
            estimate: true,
            prior_weight: 1.0,
            min_gap: 1e-3,
        }
    }
}

impl LagConfig {
    /// The time constants finite and ≥ 0, the weight and gap finite and ≥ 0.
    pub fn validate(&self) -> Result<()> {
        for &tau in &self.time_constants {
            non_negative("lag time constant", tau)?;
        }
        for (what, v) in [
            ("lag prior_weight", self.prior_weight),
            ("lag min_gap", self.min_gap),
        ] {
            non_negative(what, v)?;
        }
        Ok(())
    }
}

/// Per-actuator lead with identified time constants (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LagCompensator {
    config: LagConfig,
    /// Σ g h and Σ g² per actuator (g = s_k − c, h = s_{k+1} − c), prior included.
    sgh: [f64; 3],
    sgg: [f64; 3],
    /// The last sample's measured speeds and the command then sent, and its hold time.
    last: Option<(Vector3<f64>, Vector3<f64>)>,
    sample_time: f64,
}

impl LagCompensator {
    /// A compensator for a loop sampled every `sample_time` (s).
    pub fn new(config: LagConfig, sample_time: f64) -> Result<Self> {
        config.validate()?;
        positive("sample_time", sample_time)?;
        let w = config.prior_weight;
        let decay = config.time_constants.map(|tau| {
            if tau > 0.0 {
                exp(-sample_time / tau)
            } else {
                0.0
            }
        });
        Ok(LagCompensator {
            config,
            sgh: decay.map(|d| d * w),
            sgg: [w; 3],
            last: None,
            sample_time,
        })
    }

    /// Add a sample's measured speeds (they follow the command sent at the last sample).
    #[inline]
    pub fn observe(&mut self, speeds: &Vector3<f64>) {
        if let (true, Some((s0, c))) = (self.config.estimate, self.last) {
            for i in 0..3 {
                let g = s0[i] - c[i];
                if g.abs() > self.config.min_gap && g.is_finite() && speeds[i].is_finite() {
                    self.sgh[i] += g * (speeds[i] - c[i]);
                    self.sgg[i] += g * g;
                }
            }
        }
        self.last = Some((*speeds, Vector3::zeros()));
    }

    /// Record the command sent after the last [`LagCompensator::observe`].
    #[inline]
    pub fn sent(&mut self, command: &Vector3<f64>) {
        if let Some((_, c)) = self.last.as_mut() {
            *c = *command;
        }
    }

    /// The time constants now (s): the configured ones without estimation.
    pub fn time_constants(&self) -> [f64; 3] {
        if !self.config.estimate {
            return self.config.time_constants;
        }
        [0, 1, 2].map(|i| {
            let d = self.sgh[i] / self.sgg[i];
            if d > 0.0 && d < 1.0 {
                -self.sample_time / ln(d)
            } else {
                0.0
            }
        })
    }

    /// The command that makes a servo of the current time constants follow `reference`
    /// with rate `reference_rate` (rad/s²): reference + τ ⊙ rate.
    #[inline]
    pub fn lead(&self, reference: &Vector3<f64>, reference_rate: &Vector3<f64>) -> Vector3<f64> {
        let tau = self.time_constants();
        Vector3::from_fn(|i, _| reference[i] + tau[i] * reference_rate[i])
    }
}

/// The command nearest `command` (rad/s) under which a servo of time constant `tau` (s), now
/// at `position` (rad) and turning at `speed` (rad/s), would stay within `range` if it were
/// commanded to stop after this sample of length `sample_time`: held at c over T and then at
/// 0, it travels c T + τ s in all (exact: τ ṡ = c − s, so ∫ s dt = ∫ c dt − τ Δs); from
/// outside the range it comes back to its edge. The same holds of a servo's gap to a
/// reference it otherwise follows (led, [`LagCompensator::lead`]): position, speed and
/// command then are the gaps to the reference's.
pub fn stop_within(
    command: f64,
    position: f64,
    speed: f64,
    tau: f64,
    sample_time: f64,
    range: (f64, f64),
) -> f64 {
    let coast = position + tau * speed;
    let lo = (range.0 - coast) / sample_time;
    let hi = (range.1 - coast) / sample_time;
    // An empty range (lo > hi) gives hi, toward the upper edge: no panic in flight.
    command.max(lo).min(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Servo: exact ZOH response over one sample.
    fn servo(s: f64, c: f64, tau: f64, dt: f64) -> f64 {
        c + (s - c) * (-dt / tau).exp()
    }

    #[test]
    fn identifies_the_time_constant() {
        let dt = 1e-3;
        let tau = 3e-3;
        let mut lag = LagCompensator::new(LagConfig::default(), dt).unwrap();
        let mut s = 0.0;
        for k in 0..100 {
            let c = 100.0 * (k as f64 * 0.05).sin();
            lag.observe(&Vector3::new(s, 0.0, s));
            lag.sent(&Vector3::new(c, 0.0, c));
            s = servo(s, c, tau, dt);
        }
        let est = lag.time_constants();
        assert!((est[0] / tau - 1.0).abs() < 1e-3, "{est:?}");
        assert_eq!(est[1], 0.0, "an idle actuator keeps its prior (0)");
    }

    /// The lead at the midpoints, held over each sample, tracks a smooth reference with an
    /// error falling as T²; without it the error stays about τ ṙ.
    #[test]
    fn lead_follows_the_reference_to_second_order() {
        let tau = 4e-3;
        let r = |t: f64| 50.0 * (20.0 * t).sin();
        let rd = |t: f64| 1000.0 * (20.0 * t).cos();
        let config = LagConfig {
            time_constants: [tau; 3],
            estimate: false,
            ..Default::default()
        };
        let run = |dt: f64, lead: bool| {
            let lag = LagCompensator::new(config, dt).unwrap();
            let n = (0.3 / dt).round() as usize;
            // Start on the reference: s(0) = r(0).
            let mut s = r(0.0);
            let mut worst: f64 = 0.0;
            for k in 0..n {
                let tm = (k as f64 + 0.5) * dt;
                let c = if lead {
                    lag.lead(&Vector3::repeat(r(tm)), &Vector3::repeat(rd(tm)))[0]
                } else {
                    r(tm)
                };
                s = servo(s, c, tau, dt);
                worst = worst.max((s - r((k + 1) as f64 * dt)).abs());
            }
            worst
        };
        let (e1, e2) = (run(1e-3, true), run(5e-4, true));
        let order = (e1 / e2).log2();
        assert!(order > 1.8, "order {order}: {e1:e} {e2:e}");
        assert!(run(1e-3, false) > 100.0 * e1);
    }

    /// A servo commanded the guarded speed for one sample and then stopped comes to rest
    /// exactly on the bound when the guard binds (integrated finely, an independent route
    /// from c T + τ s), and from outside on its edge; a command away from the bound is
    /// left as it is.
    #[test]
    fn the_stop_guard_brings_the_servo_to_rest_within_the_range() {
        let (tau, dt) = (3e-3, 1e-3);
        let rest_at = |position: f64, speed: f64, command: f64| {
            let (mut x, mut s) = (position, speed);
            let h = 1e-7;
            for k in 0..(0.2 / h) as usize {
                let c = if (k as f64) * h < dt { command } else { 0.0 };
                let ds = (c - s) / tau;
                x += h * (s + 0.5 * h * ds);
                s += h * ds;
            }
            x
        };
        let range = (0.0, 1.5);
        // Toward the upper bound at 2 rad/s, commanded 5 rad/s: the guard binds.
        let c = stop_within(5.0, 1.49, 2.0, tau, dt, range);
        assert!(c < 5.0);
        assert!(
            (rest_at(1.49, 2.0, c) - 1.5).abs() < 1e-6,
            "{}",
            rest_at(1.49, 2.0, c)
        );
        // Away from it: untouched.
        assert_eq!(stop_within(-5.0, 1.49, -2.0, tau, dt, range), -5.0);
        // Toward the lower bound.
        let c = stop_within(-3.0, 0.004, -1.0, tau, dt, range);
        assert!((rest_at(0.004, -1.0, c) - 0.0).abs() < 1e-6);
        // Outside (below 0), moving out: brought back to the edge.
        let c = stop_within(-1.0, -0.01, -0.5, tau, dt, range);
        assert!(rest_at(-0.01, -0.5, c).abs() < 1e-6);
    }
}
