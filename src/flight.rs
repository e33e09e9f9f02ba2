//! The embedded loop on a plan image: the tracker that the replanning controller flies
//! between replans (`replan`: the flat-output PD of eq. 17–18 on y1 = θ and y2 = φ, with the
//! plan's own hinge rate θ̇3, `hinge_feedforward`), sampled at 1 kHz, and the plant model
//! (RK4 with ideal actuators, the plan's device) standing in for the real device, from the
//! plan's start posture.
//!
//! The firmware example runs it on a Cortex-M7, the example `fly_plan` on the build machine
//! and the C interface step by step. Each uses [`Controller::step_unfused`] and the
//! arithmetic of [`Plant::step_unfused`](crate::Plant::step_unfused): no fused multiply–add
//! on any of them, libm for every function, so from the same image bytes they land on the
//! same bits.
//!
//! An on-board replan is not part of it: the planner needs `std`, Clarabel and a heap.

use core::cell::Cell;
use core::fmt;

use nalgebra::{Vector3, Vector4};

use crate::clock::SampleClock;
use crate::controller::{Command, Controller, ControllerConfig, Reference};
use crate::device::Device;
use crate::error::Result;
use crate::export::{PlanImage, PlanLimits};
use crate::flatness::FlatJet;
use crate::plant::{Dynamics, PlantState};
use crate::trajectory::Trajectory;

/// The tracker's configuration for a plan's limits: the default gains and sample time (the
/// paper's 400, 40 and 1 kHz), the plan's speed limits as the command saturation, and the
/// plan's hinge rate fed forward.
pub fn tracker_config(limits: &PlanLimits) -> ControllerConfig {
    ControllerConfig {
        speed_limits: limits.speed,
        hinge_feedforward: true,
        ..ControllerConfig::default()
    }
}

/// Where a flight ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// Samples flown.
    pub samples: usize,
    /// Time of the landing (s): the plan's duration once every sample has been flown.
    pub t: f64,
    /// Posture at `t` minus the plan's posture there, (ψ, θ, φ, θ3) (rad).
    pub error: Vector4<f64>,
}

impl Landing {
    /// [`Landing::error`] in degrees.
    pub fn error_deg(&self) -> [f64; 4] {
        self.error.map(f64::to_degrees).into()
    }
}

/// `final_error_deg <ψ> <θ> <φ> <θ3>`: the landing error in degrees, each with 12 decimals
/// (a fixed point of 10⁻¹² degrees), formatted with integer arithmetic alone — the same text
/// for the same bits on every machine, and without the floating-point formatter, which is
/// larger than the control loop on a microcontroller. An error of 9·10⁶ degrees or more
/// prints as `overflow`.
impl fmt::Display for Landing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("final_error_deg")?;
        for x in self.error_deg() {
            let scaled = libm::round(x * 1e12);
            if scaled.abs() < 9e18 {
                // |scaled| < 9e18 < 2^63: the conversion is exact.
                let units = scaled as i64;
                let sign = if units < 0 { "-" } else { "" };
                let (whole, fraction) = (
                    units.unsigned_abs() / 10u64.pow(12),
                    units.unsigned_abs() % 10u64.pow(12),
                );
                write!(f, " {sign}{whole}.{fraction:012}")?;
            } else {
                f.write_str(" overflow")?;
            }
        }
        Ok(())
    }
}

/// The plan's jet and hinge rate at one time, as [`Reference::jet_with_hinge_rate`] gives it.
type Jet = Result<(FlatJet, Option<f64>)>;

/// The tracker's reference in a flight: the plan, whose jets at the two times a control step
/// asks for (the sample and its midpoint) [`Flight::step`] evaluates ahead of the step, in a
/// frame of its own. The plan's evaluation and the control law then do not stack their
/// frames (on a microcontroller, the bulk of the loop's stack), and the command need not
/// wait for the plan after the measurement. A time not evaluated ahead is evaluated on the
/// plan: the same values either way.
#[derive(Clone, Debug)]
struct Ahead<'a> {
    plan: &'a Trajectory,
    /// (t, the plan's jet at t) of the sample and of its midpoint, once evaluated.
    jets: [Cell<Option<(f64, Jet)>>; 2],
}

impl<'a> Ahead<'a> {
    fn new(plan: &'a Trajectory) -> Self {
        Ahead {
            plan,
            jets: [Cell::new(None), Cell::new(None)],
        }
    }

    /// The plan's posture at t = 0, with its jet there evaluated ahead for the controller's
    /// start, in a frame of its own.
    #[inline(never)]
    fn start(&self) -> Result<Vector4<f64>> {
        self.jets[0].set(Some((0.0, self.plan.jet_with_hinge_rate(0.0))));
        Ok(self.plan.eval(0.0)?.posture)
    }

    /// Evaluate the plan at `times`, for the step that asks for them.
    fn evaluate(&self, times: [f64; 2]) {
        for (slot, t) in self.jets.iter().zip(times) {
            slot.set(Some((t, self.plan.jet_with_hinge_rate(t))));
        }
    }
}

impl Reference for Ahead<'_> {
    fn jet(&self, t: f64) -> Result<FlatJet> {
        self.jet_with_hinge_rate(t).map(|(jet, _)| jet)
    }

    fn jet_with_hinge_rate(&self, t: f64) -> Jet {
        for slot in &self.jets {
            if let Some((at, jet)) = slot.get() {
                if at == t {
                    return jet;
                }
            }
        }
        self.plan.jet_with_hinge_rate(t)
    }

    fn posture(&self, t: f64, device: &Device) -> Result<Vector4<f64>> {
        self.plan.posture(t, device)
    }
}

/// A flight along a plan: the tracker and the plant, sample by sample. It borrows the plan's
/// trajectory, and of the plant keeps only what a step reads (the device is the
/// controller's, which is the plan's): about 1.6 kB.
#[derive(Clone, Debug)]
pub struct Flight<'a> {
    controller: Controller<Ahead<'a>>,
    plant: Dynamics,
    state: PlantState,
    sample: usize,
    clock: SampleClock,
}

impl<'a> Flight<'a> {
    /// A flight of the plan in `image`, sampled every sample time from the plan's start
    /// posture at rest to its end ([`SampleClock`]: a shorter last step where the sample time
    /// does not divide the plan's duration).
    pub fn new(image: &'a PlanImage) -> Result<Self> {
        let reference = Ahead::new(&image.trajectory);
        let start = reference.start()?;
        Flight::assemble(image, reference, start)
    }

    /// [`Flight::new`] from the plan's posture at t = 0, `start`, its jet there evaluated
    /// ahead: the controller's start then evaluates nothing below this frame, which holds
    /// the flight's parts on their way into it.
    #[inline(never)]
    fn assemble(image: &'a PlanImage, reference: Ahead<'a>, start: Vector4<f64>) -> Result<Self> {
        let trajectory = &image.trajectory;
        let config = tracker_config(&image.limits);
        // A duration is positive and finite, and a plan lasts seconds: the count is small.
        let clock = SampleClock::new(0.0, trajectory.duration, config.sample_time);
        // Built in one expression, so that the parts are not copied into it.
        Ok(Flight {
            controller: Controller::new(trajectory.device, reference, config, 0.0)?,
            plant: Dynamics::ideal(&trajectory.device),
            state: PlantState::at_rest(start),
            sample: 0,
            clock,
        })
    }

    /// True once every sample has been flown.
    pub fn is_done(&self) -> bool {
        self.sample >= self.clock.steps()
    }

    /// The plant's state now.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Time of the next sample (s).
    pub fn time(&self) -> f64 {
        self.clock.time(self.sample)
    }

    /// One sample: the plan at the sample time and its midpoint, the tracker's command from
    /// the plant's posture at the sample time, then the plant over one sample with that
    /// command held. On an error the flight is left as it was.
    pub fn step(&mut self) -> Result<Command> {
        self.evaluate_plan();
        // The command is returned where it was made (matched by reference, not moved out).
        let command = self.command();
        if let Ok(c) = &command {
            self.state = self.advance(&c.rotor_speeds)?;
            self.sample += 1;
        }
        command
    }

    /// The plan's jets at [`Flight::time`] and half a sample later, the two the next command
    /// asks for (`Controller::step_unfused` evaluates its reference at t and t + T/2, T the
    /// sample time, the half formed as it forms it). Not inlined, nor are
    /// [`Flight::command`] and [`Flight::advance`]: in frames of their own, the plan's, the
    /// controller's and the plant's locals do not stack, which is what a microcontroller's
    /// stack is sized for.
    #[inline(never)]
    fn evaluate_plan(&self) {
        let t = self.time();
        let half = 0.5 * self.controller.config().sample_time;
        self.controller.reference().evaluate([t, t + half]);
    }

    /// The tracker's command at [`Flight::time`].
    #[inline(never)]
    fn command(&mut self) -> Result<Command> {
        let t = self.time();
        self.controller.step_unfused(t, &self.state.posture)
    }

    /// The plant's state one sample on, with the rotor speeds `speeds` held.
    #[inline(never)]
    fn advance(&self, speeds: &Vector3<f64>) -> Result<PlantState> {
        let dt = self.clock.step(self.sample);
        self.plant.step_unfused(&self.state, speeds, dt)
    }

    /// The landing so far: the posture minus the plan's at [`Flight::time`].
    pub fn landing(&self) -> Result<Landing> {
        let t = self.time();
        let planned = self.controller.reference().plan.eval(t)?.posture;
        Ok(Landing {
            samples: self.sample,
            t,
            error: self.state.posture - planned,
        })
    }

    /// Fly the whole plan and land.
    pub fn run(image: &'a PlanImage) -> Result<Landing> {
        let mut flight = Flight::new(image)?;
        while !flight.is_done() {
            flight.step()?;
        }
        flight.landing()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use crate::trajectory::{Family, Poly};

    fn image() -> PlanImage {
        let poly = |c: &[f64]| Poly::from_slice(c);
        let channels = [
            poly(&[0.5, -0.3, 0.2, 0.1]),
            poly(&[-0.2, 0.4, -0.1]),
            poly(&[0.3, 0.6, -0.2]),
        ];
        let device = Device::paper_laptop();
        PlanImage {
            trajectory: Trajectory::new(device, Family::Angles, 0.8, channels, 0.1).unwrap(),
            limits: PlanLimits {
                theta3: (0.0, 1.6),
                speed: [None; 3],
                euler_margin: 0.1,
                flat_margin: 0.25,
            },
        }
    }

    /// A step's two jets are the ones evaluated ahead: an error planted in either is the
    /// command's error.
    #[test]
    fn a_step_takes_both_jets_from_the_evaluation_ahead() {
        let image = image();
        let mut flight = Flight::new(&image).unwrap();
        flight.step().unwrap();
        for slot in 0..2 {
            let mut f = flight.clone();
            f.evaluate_plan();
            let jets = &f.controller.reference().jets;
            let (t, jet) = jets[slot].get().unwrap();
            assert!(jet.is_ok());
            let planted = Error::InvalidParameter {
                what: "planted",
                value: slot as f64,
                reason: "test",
            };
            jets[slot].set(Some((t, Err(planted))));
            assert_eq!(f.command().unwrap_err(), planted);
        }
    }

    /// The flight is the tracker on the plan itself and the plant, bit for bit (on a plan it
    /// flies, and on the sample where it fails: this one turns faster than the tracker
    /// follows after 173 samples).
    #[test]
    fn a_flight_is_the_tracker_on_the_plan_and_the_plant() {
        let image = image();
        let t = &image.trajectory;
        let config = tracker_config(&image.limits);
        let mut flight = Flight::new(&image).unwrap();
        let mut controller = Controller::new(t.device, t, config, 0.0).unwrap();
        let plant = crate::plant::Plant::new(t.device);
        let mut state = PlantState::at_rest(t.eval(0.0).unwrap().posture);
        assert_eq!(flight.state(), &state);
        let mut k = 0;
        while !flight.is_done() {
            let time = k as f64 * config.sample_time;
            let expected = controller
                .step_unfused(time, &state.posture)
                .and_then(|command| {
                    let next =
                        plant.step_unfused(&state, &command.rotor_speeds, config.sample_time)?;
                    Ok((command, next))
                });
            match (flight.step(), expected) {
                (Ok(command), Ok((want, next))) => {
                    assert_eq!(command, want, "sample {k}");
                    state = next;
                    assert_eq!(flight.state(), &state, "sample {k}");
                    let landing = flight.landing().unwrap();
                    assert_eq!(
                        landing.error,
                        state.posture - t.eval(landing.t).unwrap().posture
                    );
                }
                (got, want) => {
                    assert_eq!(got.map(|_| ()), want.map(|_| ()), "sample {k}");
                    break;
                }
            }
            k += 1;
        }
        assert!(k >= 150, "{k} samples");
    }
}
