//! flatfall: posture control of free-falling twin bodies by differential flatness.
//!
//! The model, kinematics, flatness maps, plant and controller build without `std`
//! (`--no-default-features`), use fixed-size nalgebra types and never allocate. Equation
//! numbers refer to the paper "An Approach to Posture Control of Free-Falling Twin Bodies
//! Using Differential Flatness".
#![cfg_attr(not(feature = "std"), no_std)]
// Index loops mirror the paper's component formulas.
#![allow(clippy::needless_range_loop)]

pub mod actuators;
#[cfg(feature = "capi")]
pub mod capi;
pub mod clock;
pub mod controller;
mod cpu;
pub mod device;
pub mod error;
pub mod estimator;
pub mod export;
pub mod flatness;
pub mod flight;
pub mod kinematics;
pub mod lag;
mod math;
pub mod noise;
pub mod plant;
#[cfg(feature = "python")]
mod python;
pub mod sensors;
#[cfg(feature = "std")]
pub mod sim;

pub use actuators::{ActuatorLimits, ACTUATOR_NAMES};
pub use clock::SampleClock;
pub use controller::{Command, Controller, ControllerConfig, Flags, Reference};
pub use device::{Body, Device, Shape, Slot};
pub use error::{Error, Result, SingularSet};
pub use export::{FormatError, PlanImage, PlanLimits};
pub use flatness::{Decoupling, FlatJet, FlatState};
pub use flight::{Flight, Landing};
pub use kinematics::{
    euler_rate_inverse, euler_rate_matrix, InputTransform, Margins, SINGULAR_TOLERANCE,
};
pub use noise::{Gaussian, Sensor, SplitMix64};
pub use plant::{Actuator, Momentum, Plant, PlantState};
#[cfg(feature = "std")]
pub use sim::{simulate, simulate_with, Record, SimOptions, Simulation, Stop, Summary};
pub mod sphere;
pub mod trajectory;
pub mod units;
mod validate;

#[cfg(feature = "std")]
pub mod adaptive;
#[cfg(feature = "std")]
pub mod atlas;
#[cfg(feature = "std")]
pub mod budget;
#[cfg(feature = "std")]
pub mod montecarlo;
#[cfg(feature = "std")]
pub mod planner;
#[cfg(feature = "std")]
pub mod replan;
#[cfg(feature = "std")]
pub mod watch;

pub use trajectory::{Family, Motion, Poly, Trajectory, TrajectoryPoint};
