//! Closed-loop simulation driver (std only): a [`Controller`] sampled at its rate, zero-order
//! hold to a [`Plant`] integrated by RK4 with optional substeps, optional sensor noise, and a
//! record of the run with a summary.

use nalgebra::Vector4;

use crate::clock::SampleClock;
use crate::controller::{Command, Controller, Reference};
use crate::error::{Error, Result};
use crate::noise::Sensor;
use crate::plant::{Plant, PlantState};

/// Most controller samples one run may have (the record keeps every one of them).
pub const MAX_SAMPLES: usize = 1_000_000;
/// Most RK4 substeps per sample.
pub const MAX_SUBSTEPS: usize = 1000;

/// How to run a simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimOptions {
    /// Start time (s); the controller should have been built for this time.
    pub t0: f64,
    /// Duration (s): the run has a controller sample every T from `t0`, T the controller's
    /// sample time, and its last sample at `t0 + duration` (a shorter last step where T does
    /// not divide the duration; [`SampleClock`]).
    pub duration: f64,
    /// RK4 steps per controller sample (≥ 1).
    pub substeps: usize,
    /// Measurement noise; `None` = the controller sees the true posture.
    pub sensor: Option<Sensor>,
}

impl SimOptions {
    /// From `t0` for `duration`, one RK4 step per sample, no noise.
    pub fn new(t0: f64, duration: f64) -> Self {
        SimOptions {
            t0,
            duration,
            substeps: 1,
            sensor: None,
        }
    }
}

/// Samples of a run, one entry per controller sample (N = samples + 1 including the start).
/// Angles rad, speeds rad/s, momentum kg m²/s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Record {
    pub t: Vec<f64>,
    /// True posture (ψ, θ, φ, θ3) at t.
    pub posture: Vec<[f64; 4]>,
    /// Speeds the plant's actuators deliver from t on (θ̇1, θ̇2, θ̇3).
    pub rotor_speeds: Vec<[f64; 3]>,
    /// Controller commands issued at t.
    pub commands: Vec<[f64; 3]>,
    /// Flat-output error e = y_d − y at t, as the controller saw it.
    pub flat_error: Vec<[f64; 3]>,
    /// H of the plant's device on the plant's motion (eq. 5): 0 up to rounding.
    pub momentum: Vec<[f64; 3]>,
    /// H of the controller's device on the plant's motion: non-zero under parameter mismatch.
    pub model_momentum: Vec<[f64; 3]>,
    /// Whole controller output at t.
    pub command_detail: Vec<Command>,
}

/// Figures of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// Final time reached (s).
    pub t_end: f64,
    /// True posture minus the reference posture (ψ, θ, φ, θ3) at `t_end` (rad): the plan's
    /// own posture for a planned reference, else the flat inverse (eq. 15–16) of the
    /// reference on the controller's device ([`Reference::posture`]); `None` if that fails.
    pub final_error: Option<[f64; 4]>,
    /// Flat-output error at `t_end`.
    pub final_flat_error: [f64; 3],
    /// max |delivered speed| per actuator (rad/s).
    pub peak_speeds: [f64; 3],
    /// (min, max) of θ3 (rad).
    pub theta3_range: [f64; 2],
    /// Time with the rotor-speed commands scaled by the saturation policy (s).
    pub time_saturated: f64,
    /// Samples at which the λ3 policy acted (`hinge_limited` or `decoupling_singular`).
    pub lambda3_events: usize,
    /// max ‖H‖/‖A ω0‖ with the plant's device.
    pub peak_momentum: f64,
    /// max ‖H‖/‖A ω0‖ with the controller's device on the plant's motion (mismatch).
    pub peak_model_momentum: f64,
}

/// Where and why a run stopped before its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    pub t: f64,
    pub error: Error,
}

/// A finished (or stopped) run.
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    pub record: Record,
    pub summary: Summary,
    /// `Some` if the controller or plant returned an error; the record ends at the last good
    /// sample.
    pub stopped: Option<Stop>,
}

/// Run `controller` against `plant` from `initial`. Errors only on invalid options or when
/// the first sample already fails; a failure later stops the run and is reported in
/// [`Simulation::stopped`].
pub fn simulate<R: Reference>(
    controller: &mut Controller<R>,
    plant: &Plant,
    initial: PlantState,
    options: &SimOptions,
) -> Result<Simulation> {
    simulate_with(controller, plant, initial, options, |_, _, _| {})
}

/// [`simulate`] with a hook called before each sample with the time, the measured posture
/// and the controller, which it may change (the replanning layer sets a new reference).
pub fn simulate_with<R: Reference, H>(
    controller: &mut Controller<R>,
    plant: &Plant,
    initial: PlantState,
    options: &SimOptions,
    mut hook: H,
) -> Result<Simulation>
where
    H: FnMut(f64, &Vector4<f64>, &mut Controller<R>),
{
    let dt = controller.config().sample_time;
    if !options.duration.is_finite() || options.duration < 0.0 || !options.t0.is_finite() {
        return Err(Error::InvalidParameter {
            what: "duration",
            value: options.duration,
            reason: "t0 and duration must be finite, duration >= 0",
        });
    }
    let samples = SampleClock::steps_for(options.duration, dt);
    if samples > MAX_SAMPLES as f64 {
        return Err(Error::InvalidParameter {
            what: "duration / sample_time",
            value: samples,
            reason: "a run has at most 1e6 samples: lengthen the sample time or shorten the run",
        });
    }
    if options.substeps == 0 || options.substeps > MAX_SUBSTEPS {
        return Err(Error::InvalidParameter {
            what: "substeps",
            value: options.substeps as f64,
            reason: "must be in 1..=1000",
        });
    }
    let clock = SampleClock::new(options.t0, options.duration, dt);
    let n = clock.steps();
    let mut sensor = options.sensor;
    let mut rec = Record::default();
    let mut state = initial;
    let mut stopped = None;
    let mut peaks = [0.0f64; 2];
    for k in 0..=n {
        let t = clock.time(k);
        let sample = (|| -> Result<()> {
            let measured = match sensor.as_mut() {
                Some(s) => s.measure(&state.posture),
                None => state.posture,
            };
            hook(t, &measured, controller);
            let cmd = controller.step(t, &measured)?;
            let speeds = plant.applied_speeds(&state, &cmd.rotor_speeds);
            let h = plant.momentum(&state.posture, &speeds)?;
            let hm = plant.momentum_of(controller.device(), &state.posture, &speeds)?;
            rec.t.push(t);
            rec.posture.push(state.posture.into());
            rec.rotor_speeds.push(speeds.into());
            rec.commands.push(cmd.rotor_speeds.into());
            rec.flat_error.push(cmd.flat_error.into());
            rec.momentum.push(h.h.into());
            rec.model_momentum.push(hm.h.into());
            rec.command_detail.push(cmd);
            peaks[0] = peaks[0].max(h.relative());
            peaks[1] = peaks[1].max(hm.relative());
            if k < n {
                state =
                    plant.advance(&state, &cmd.rotor_speeds, clock.step(k), options.substeps)?;
            }
            Ok(())
        })();
        if let Err(error) = sample {
            if rec.t.is_empty() {
                return Err(error);
            }
            stopped = Some(Stop { t, error });
            break;
        }
    }
    let summary = summarise(controller, &rec, peaks);
    Ok(Simulation {
        record: rec,
        summary,
        stopped,
    })
}

pub(crate) fn summarise<R: Reference>(
    controller: &Controller<R>,
    rec: &Record,
    [peak_momentum, peak_model_momentum]: [f64; 2],
) -> Summary {
    let last = rec.t.len() - 1;
    let t_end = rec.t[last];
    let q_end = Vector4::from(rec.posture[last]);
    let final_error = controller
        .reference()
        .posture(t_end, controller.device())
        .ok()
        .map(|posture| (q_end - posture).into());
    let mut peak_speeds = [0.0f64; 3];
    for s in &rec.rotor_speeds {
        for i in 0..3 {
            peak_speeds[i] = peak_speeds[i].max(s[i].abs());
        }
    }
    let theta3 = rec.posture.iter().map(|q| q[3]);
    let theta3_range = [
        theta3.clone().fold(f64::INFINITY, f64::min),
        theta3.fold(f64::NEG_INFINITY, f64::max),
    ];
    // Saturation at a sample holds until the next one; the final sample issues no held step.
    let time_saturated = rec
        .command_detail
        .iter()
        .zip(rec.t.windows(2))
        .filter(|(c, _)| c.flags.saturated)
        // From +0 (an empty f64 sum is −0, which prints as "-0.0").
        .fold(0.0, |sum, (_, t)| sum + (t[1] - t[0]));
    let lambda3_events = rec
        .command_detail
        .iter()
        .filter(|c| c.flags.hinge_limited || c.flags.decoupling_singular)
        .count();
    Summary {
        t_end,
        final_error,
        final_flat_error: rec.flat_error[last],
        peak_speeds,
        theta3_range,
        time_saturated,
        lambda3_events,
        peak_momentum,
        peak_model_momentum,
    }
}
