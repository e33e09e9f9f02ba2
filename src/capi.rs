//! The C interface (feature `capi`, header `include/flatfall.h`): load a plan image, step the
//! tracker of [`crate::flight`] and the plant model, from C.
//!
//! Every function returns an `int32_t` status ([`FF_OK`] or a negative code) and writes its
//! results through out-pointers; none allocates. A plan and a controller live in storage the
//! caller owns (`ff_plan`, `ff_controller`: arrays of `uint64_t` large enough for the Rust
//! values, checked at compile time below), which the load and init functions fill and tag.
//!
//! No panic crosses the boundary, by construction: each function checks its pointers for
//! null and its storage for the tag, then calls only functions of the core that report
//! failures as `Result` (the control and plant steps, the image reader: fuzzed, see
//! `tests/plan_image.rs`). The steps are the unfused ones, so a C loop lands on the same bits
//! as the firmware and the host example.

use core::mem::{align_of, size_of};
use core::ptr;

use nalgebra::{Vector3, Vector4};

use crate::clock::SampleClock;
use crate::controller::Controller;
use crate::export::PlanImage;
use crate::flight::tracker_config;
use crate::plant::{Plant, PlantState};
use crate::trajectory::Trajectory;

/// Success.
pub const FF_OK: i32 = 0;
/// A pointer argument was null.
pub const FF_ERR_NULL: i32 = -1;
/// The bytes are not a valid plan image (see `flatfall::FormatError`).
pub const FF_ERR_FORMAT: i32 = -2;
/// The storage was not filled by `ff_plan_load` / `ff_controller_init`.
pub const FF_ERR_UNINITIALISED: i32 = -3;
/// The model refused: a singular posture, a non-finite input, a diverged step.
pub const FF_ERR_MODEL: i32 = -4;
/// `ff_controller_step` at a time that is not the flight's next sample (k × sample time, one
/// after the last step's; the first step at any sample of the flight), or past its last.
pub const FF_ERR_TIME: i32 = -5;

/// `uint64_t` words of `ff_plan` and `ff_controller` (the header's `FF_PLAN_WORDS`,
/// `FF_CONTROLLER_WORDS`).
pub const FF_PLAN_WORDS: usize = 512;
pub const FF_CONTROLLER_WORDS: usize = 768;

/// Storage for a loaded plan.
#[repr(C)]
pub struct FfPlan {
    words: [u64; FF_PLAN_WORDS],
}

/// Storage for a controller.
#[repr(C)]
pub struct FfController {
    words: [u64; FF_CONTROLLER_WORDS],
}

/// Duration, sample time and start posture of a plan.
#[repr(C)]
pub struct FfPlanInfo {
    /// T (s).
    pub duration: f64,
    /// The tracker's sample time (s).
    pub sample_time: f64,
    /// Steps of a flight: sample k at k × sample time for k < samples ([`SampleClock`]).
    pub samples: u64,
    /// The last step (s): the sample time, or less where it does not divide T.
    pub last_step: f64,
    /// The landing (s): the time after the last step.
    pub end: f64,
    /// (ψ, θ, φ, θ3) at t = 0 (rad).
    pub start: [f64; 4],
}

/// One controller command.
#[repr(C)]
pub struct FfCommand {
    /// Rotor-speed commands (θ̇1, θ̇2, θ̇3), rad/s, to hold until the next sample.
    pub rotor_speeds: [f64; 3],
    /// e = y_d − y of the flat outputs (eq. 18).
    pub flat_error: [f64; 3],
    /// Saturation scale (1 when no limit was hit).
    pub scale: f64,
    /// Bit 0 saturated, bit 1 hinge limited, bit 2 decoupling singular.
    pub flags: u32,
}

/// State of the plant model.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct FfPlantState {
    /// (ψ, θ, φ, θ3), rad.
    pub posture: [f64; 4],
    /// (θ1, θ2), rad.
    pub rotor_angles: [f64; 2],
    /// Delivered speeds (θ̇1, θ̇2, θ̇3), rad/s.
    pub speeds: [f64; 3],
}

const PLAN_TAG: u64 = u64::from_le_bytes(*b"ffplan01");
const CONTROLLER_TAG: u64 = u64::from_le_bytes(*b"ffctrl01");

/// What `ff_plan` holds: a tag, then the image.
#[repr(C)]
struct PlanSlot {
    tag: u64,
    image: PlanImage,
}

/// What `ff_controller` holds: a tag, then the tracker with its own copy of the trajectory,
/// the flight's sample times and the sample the next step is at ([`NO_SAMPLE`] before the
/// first).
#[repr(C)]
struct ControllerSlot {
    tag: u64,
    controller: Controller<Trajectory>,
    clock: SampleClock,
    next: u64,
}

/// [`ControllerSlot::next`] before the first step.
const NO_SAMPLE: u64 = u64::MAX;

/// How far (a fraction of the sample time) a step's `t` may lie from its sample: a time
/// summed step by step over hours of samples stays far inside it, a skipped or repeated
/// sample does not.
const SAMPLE_SLACK: f64 = 1e-6;

/// The sample of the flight `clock` at `t` that a step may be at: `next`, or before the first
/// step ([`NO_SAMPLE`]) the nearest; `None` when `t` is not that sample's time or is past the
/// last sample. A non-finite `t` is left to the controller (an [`FF_ERR_MODEL`]).
fn sample_at(clock: &SampleClock, next: u64, t: f64) -> Option<u64> {
    let dt = clock.step(0);
    let k = if next == NO_SAMPLE {
        libm::round(t / dt).max(0.0) as u64
    } else {
        next
    };
    let on_time = (t - clock.time(k as usize)).abs() <= SAMPLE_SLACK * dt;
    (!t.is_finite() || (on_time && k < clock.steps() as u64)).then_some(k)
}

const _: () = {
    assert!(size_of::<PlanSlot>() <= size_of::<FfPlan>());
    assert!(align_of::<PlanSlot>() <= align_of::<FfPlan>());
    assert!(size_of::<ControllerSlot>() <= size_of::<FfController>());
    assert!(align_of::<ControllerSlot>() <= align_of::<FfController>());
};

/// The image in `plan`, if `ff_plan_load` filled it.
///
/// # Safety
/// `plan` is null or points to an `ff_plan` the caller owns (filled or not).
unsafe fn plan_ref<'a>(plan: *const FfPlan) -> Result<&'a PlanImage, i32> {
    if plan.is_null() {
        return Err(FF_ERR_NULL);
    }
    let slot = plan.cast::<PlanSlot>();
    // SAFETY: `plan` is non-null and points to at least size_of::<PlanSlot>() bytes aligned
    // for it (the assertions above); its first word is read as an integer, which any bit
    // pattern is, and only a tagged slot, which `ff_plan_load` wrote whole, is read further.
    unsafe {
        if ptr::read(ptr::addr_of!((*slot).tag)) != PLAN_TAG {
            return Err(FF_ERR_UNINITIALISED);
        }
        Ok(&(*slot).image)
    }
}

/// Read a plan image of `len` bytes at `bytes` into `out`.
///
/// # Safety
/// `bytes` is null or valid for `len` bytes; `out` is null or points to an `ff_plan`.
#[no_mangle]
pub unsafe extern "C" fn ff_plan_load(bytes: *const u8, len: usize, out: *mut FfPlan) -> i32 {
    if bytes.is_null() || out.is_null() {
        return FF_ERR_NULL;
    }
    // SAFETY: the caller guarantees `bytes` is valid for `len` bytes.
    let data = unsafe { core::slice::from_raw_parts(bytes, len) };
    let image = match PlanImage::from_bytes(data) {
        Ok(image) => image,
        Err(_) => {
            // The storage no longer holds a plan: a caller that misses the status must not
            // fly the one it held before.
            // SAFETY: `out` is non-null, sized and aligned for a PlanSlot; only its tag is
            // written.
            unsafe { ptr::write(ptr::addr_of_mut!((*out.cast::<PlanSlot>()).tag), 0) };
            return FF_ERR_FORMAT;
        }
    };
    // SAFETY: `out` is non-null, sized and aligned for a PlanSlot (assertions above); the
    // write does not read the old contents.
    unsafe {
        out.cast::<PlanSlot>().write(PlanSlot {
            tag: PLAN_TAG,
            image,
        })
    };
    FF_OK
}

/// Writes into a byte buffer, keeping room for the NUL and cutting what does not fit.
struct Message<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl core::fmt::Write for Message<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let room = self.buf.len().saturating_sub(1 + self.len);
        let n = s.len().min(room);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// Why the `len` bytes at `bytes` are not a plan image, in words (what `ff_plan_load` refuses
/// with [`FF_ERR_FORMAT`]: truncated, a wrong magic or version, a checksum, a field out of
/// range, and which): written to `message` as a NUL-terminated string of at most `capacity`
/// bytes (cut to fit; 256 holds every message). Returns [`FF_OK`] with an empty message for a
/// valid image, [`FF_ERR_FORMAT`] with the reason, [`FF_ERR_NULL`] for a null pointer or a
/// `capacity` of 0.
///
/// # Safety
/// `bytes` is null or valid for `len` bytes; `message` is null or valid for `capacity` bytes.
#[no_mangle]
pub unsafe extern "C" fn ff_plan_explain(
    bytes: *const u8,
    len: usize,
    message: *mut u8,
    capacity: usize,
) -> i32 {
    if bytes.is_null() || message.is_null() || capacity == 0 {
        return FF_ERR_NULL;
    }
    // SAFETY: the caller guarantees `bytes` for `len` bytes and `message` for `capacity`.
    let (data, buf) = unsafe {
        (
            core::slice::from_raw_parts(bytes, len),
            core::slice::from_raw_parts_mut(message, capacity),
        )
    };
    let mut out = Message { buf, len: 0 };
    let status = match PlanImage::from_bytes(data) {
        Ok(_) => FF_OK,
        Err(e) => {
            // Message::write_str never fails.
            let _ = core::fmt::write(&mut out, format_args!("{e}"));
            FF_ERR_FORMAT
        }
    };
    let end = out.len;
    out.buf[end] = 0;
    status
}

/// Duration, sample time, samples and start posture of a loaded plan.
///
/// # Safety
/// `plan` is null or points to an `ff_plan`; `out` is null or points to an `ff_plan_info`.
#[no_mangle]
pub unsafe extern "C" fn ff_plan_get_info(plan: *const FfPlan, out: *mut FfPlanInfo) -> i32 {
    // SAFETY: the caller's guarantee on `plan`.
    let image = match unsafe { plan_ref(plan) } {
        Ok(image) => image,
        Err(code) => return code,
    };
    if out.is_null() {
        return FF_ERR_NULL;
    }
    let t = &image.trajectory;
    let sample_time = tracker_config(&image.limits).sample_time;
    let start = match t.eval(0.0) {
        Ok(p) => p.posture,
        Err(_) => return FF_ERR_MODEL,
    };
    let clock = SampleClock::new(0.0, t.duration, sample_time);
    let info = FfPlanInfo {
        duration: t.duration,
        sample_time,
        samples: clock.steps() as u64,
        last_step: clock.step(clock.steps().saturating_sub(1)),
        end: clock.time(clock.steps()),
        start: start.into(),
    };
    // SAFETY: `out` is non-null and points to an ff_plan_info.
    unsafe { out.write(info) };
    FF_OK
}

/// The planned posture (ψ, θ, φ, θ3) at time `t` (s; held at the ends outside [0, T]).
///
/// # Safety
/// `plan` is null or points to an `ff_plan`; `out` is null or points to 4 doubles.
#[no_mangle]
pub unsafe extern "C" fn ff_plan_posture(plan: *const FfPlan, t: f64, out: *mut f64) -> i32 {
    // SAFETY: the caller's guarantee on `plan`.
    let image = match unsafe { plan_ref(plan) } {
        Ok(image) => image,
        Err(code) => return code,
    };
    if out.is_null() {
        return FF_ERR_NULL;
    }
    match image.trajectory.eval(t) {
        Ok(p) => {
            let q: [f64; 4] = p.posture.into();
            // SAFETY: `out` is non-null and valid for 4 doubles.
            unsafe { ptr::copy_nonoverlapping(q.as_ptr(), out, 4) };
            FF_OK
        }
        Err(_) => FF_ERR_MODEL,
    }
}

/// A tracker for the loaded plan (the replanning controller between replans: PD on θ and φ
/// with the plan's hinge rate, the plan's speed limits, 1 kHz), starting at t = 0.
///
/// # Safety
/// `plan` is null or points to an `ff_plan`; `out` is null or points to an `ff_controller`.
#[no_mangle]
pub unsafe extern "C" fn ff_controller_init(plan: *const FfPlan, out: *mut FfController) -> i32 {
    // SAFETY: the caller's guarantee on `plan`.
    let image = match unsafe { plan_ref(plan) } {
        Ok(image) => image,
        Err(code) => return code,
    };
    if out.is_null() {
        return FF_ERR_NULL;
    }
    let t = image.trajectory;
    let config = tracker_config(&image.limits);
    let controller = match Controller::new(t.device, t, config, 0.0) {
        Ok(c) => c,
        Err(_) => return FF_ERR_MODEL,
    };
    // SAFETY: `out` is non-null, sized and aligned for a ControllerSlot (assertions above).
    unsafe {
        out.cast::<ControllerSlot>().write(ControllerSlot {
            tag: CONTROLLER_TAG,
            controller,
            clock: SampleClock::new(0.0, t.duration, config.sample_time),
            next: NO_SAMPLE,
        })
    };
    FF_OK
}

/// One sample at time `t` with the measured posture `measured` (4 doubles: ψ, θ, φ, θ3).
/// On an error the controller is unchanged. The tracker's integrator steps by the sample
/// time, so `t` must be the flight's next sample ([`FF_ERR_TIME`] otherwise): the first step
/// at any sample k × sample time of the flight, each next one at the sample after it, none
/// past the last (`samples` of `ff_plan_get_info`).
///
/// # Safety
/// `controller` is null or points to an `ff_controller`; `measured` is null or valid for 4
/// doubles; `out` is null or points to an `ff_command`.
#[no_mangle]
pub unsafe extern "C" fn ff_controller_step(
    controller: *mut FfController,
    t: f64,
    measured: *const f64,
    out: *mut FfCommand,
) -> i32 {
    if controller.is_null() || measured.is_null() || out.is_null() {
        return FF_ERR_NULL;
    }
    let slot = controller.cast::<ControllerSlot>();
    // SAFETY: `controller` is non-null, sized and aligned for a ControllerSlot; its first
    // word is read as an integer, and only a tagged slot (written whole by
    // `ff_controller_init`) is used as a controller. `measured` is valid for 4 doubles.
    let (slot, q) = unsafe {
        if ptr::read(ptr::addr_of!((*slot).tag)) != CONTROLLER_TAG {
            return FF_ERR_UNINITIALISED;
        }
        let mut q = [0.0; 4];
        ptr::copy_nonoverlapping(measured, q.as_mut_ptr(), 4);
        (&mut *slot, Vector4::from(q))
    };
    let Some(k) = sample_at(&slot.clock, slot.next, t) else {
        return FF_ERR_TIME;
    };
    match slot.controller.step_unfused(t, &q) {
        Ok(c) => {
            slot.next = k + 1;
            let f = c.flags;
            let command = FfCommand {
                rotor_speeds: c.rotor_speeds.into(),
                flat_error: c.flat_error.into(),
                scale: c.scale,
                flags: u32::from(f.saturated)
                    | u32::from(f.hinge_limited) << 1
                    | u32::from(f.decoupling_singular) << 2,
            };
            // SAFETY: `out` is non-null and points to an ff_command.
            unsafe { out.write(command) };
            FF_OK
        }
        Err(_) => FF_ERR_MODEL,
    }
}

/// The plant model of the plan's device (ideal actuators): one RK4 step of `dt` seconds from
/// `state` with `command` (3 doubles, rotor speeds) held, into `out` (which may be `state`).
///
/// # Safety
/// `plan` is null or points to an `ff_plan`; `state` and `out` are null or point to an
/// `ff_plant_state`; `command` is null or valid for 3 doubles.
#[no_mangle]
pub unsafe extern "C" fn ff_plant_step(
    plan: *const FfPlan,
    state: *const FfPlantState,
    command: *const f64,
    dt: f64,
    out: *mut FfPlantState,
) -> i32 {
    // SAFETY: the caller's guarantee on `plan`.
    let image = match unsafe { plan_ref(plan) } {
        Ok(image) => image,
        Err(code) => return code,
    };
    if state.is_null() || command.is_null() || out.is_null() {
        return FF_ERR_NULL;
    }
    // SAFETY: `state` points to an ff_plant_state and `command` to 3 doubles.
    let (x, u) = unsafe {
        let x = state.read();
        let mut u = [0.0; 3];
        ptr::copy_nonoverlapping(command, u.as_mut_ptr(), 3);
        (x, Vector3::from(u))
    };
    let now = PlantState {
        posture: Vector4::from(x.posture),
        rotor_angles: x.rotor_angles.into(),
        speeds: Vector3::from(x.speeds),
    };
    match Plant::new(image.trajectory.device).step_unfused(&now, &u, dt) {
        Ok(next) => {
            let next = FfPlantState {
                posture: next.posture.into(),
                rotor_angles: next.rotor_angles.into(),
                speeds: next.speeds.into(),
            };
            // SAFETY: `out` is non-null and points to an ff_plant_state.
            unsafe { out.write(next) };
            FF_OK
        }
        Err(_) => FF_ERR_MODEL,
    }
}
