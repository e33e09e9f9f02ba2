//! The embedded loop does not allocate: a counting global allocator around `System` watches
//! ≥ 10,000 steps of controller + RK4 plant (with sensor noise, servo lag, saturation and the
//! λ3 policy all exercised), then the same loop tracking a planner `Trajectory`, then a plan
//! image read from bytes and the embedded loop (`flatfall::flight`) flown on it. Holds in
//! debug and release builds (`cargo test --test no_alloc`, `cargo test --release --test
//! no_alloc`).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{deg, PostureReference};
use flatfall::estimator::{EstimatorConfig, KinematicsEstimator};
use flatfall::lag::{LagCompensator, LagConfig};
use flatfall::sensors::{AttitudeSource, PostureFilter, SensorModel, Sensors};
use flatfall::{
    Actuator, Controller, ControllerConfig, Flight, PlanImage, PlanLimits, Plant, PlantState,
    Reference, Sensor,
};
use nalgebra::{Vector2, Vector3, Vector4};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the thread under test counts, so the test harness's own threads cannot interfere.
    static WATCHING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if WATCHING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn watched<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    WATCHING.with(|w| w.set(true));
    let out = f();
    WATCHING.with(|w| w.set(false));
    (out, ALLOCATIONS.load(Ordering::SeqCst) - before)
}

/// Steps, samples with saturation and samples with the hinge policy, over `runs` runs of the
/// whole manoeuvre from `start`.
fn episodes<R: Reference>(
    controller: &mut Controller<R>,
    plant: &Plant,
    sensor: &mut Sensor,
    start: PlantState,
    u0: Vector2<f64>,
    (per_run, runs): (usize, usize),
) -> (usize, usize, usize) {
    let dt = controller.config().sample_time;
    let (mut steps, mut saturated, mut limited) = (0usize, 0usize, 0usize);
    for _ in 0..runs {
        let mut x = start;
        controller.set_rates(u0);
        for k in 0..per_run {
            let t = k as f64 * dt;
            let cmd = controller.step(t, &sensor.measure(&x.posture)).unwrap();
            saturated += usize::from(cmd.flags.saturated);
            limited += usize::from(cmd.flags.hinge_limited);
            x = plant.step(&x, &cmd.rotor_speeds, dt).unwrap();
            steps += 1;
        }
        assert!(x.posture.iter().all(|v| v.is_finite()));
    }
    (steps, saturated, limited)
}

// One test function: the counter is global, so a second test running in parallel could add
// its own allocations to it.
#[test]
fn controller_and_plant_steps_do_not_allocate() {
    // The counter does see allocations.
    let (v, n) = watched(|| std::hint::black_box(vec![1u8; 64]));
    assert_eq!(v.len(), 64);
    assert!(n >= 1);

    let reference = PostureReference::brisk(flatfall::Device::paper_laptop());
    let dev = reference.device;
    let limit = 0.9 * reference.peak_rotor_speeds(800)[0];
    let config = ControllerConfig {
        speed_limits: [Some(limit); 3],
        ..ControllerConfig::default()
    };
    let servo = Actuator {
        time_constant: 2e-3,
        limit: Some(limit),
    };
    let plant = Plant::with_actuators(dev, [servo, servo, Actuator::IDEAL]).unwrap();
    let mut sensor = Sensor::new(Vector4::repeat(1e-7), 11).unwrap();
    // A 0.01° ψ error brings the hinge policy in, the speed limit the saturation policy.
    let start =
        PlantState::at_rest(reference.posture(0.0) + Vector4::new(deg(0.01), 0.0, 0.0, 0.0));
    let u0 = reference.rates(0.0).xy();
    let per_run = (reference.t_f / config.sample_time).round() as usize;
    let mut controller = Controller::new(dev, reference.clone(), config, 0.0).unwrap();
    let ((steps, saturated, limited), allocations) = watched(|| {
        episodes(
            &mut controller,
            &plant,
            &mut sensor,
            start,
            u0,
            (per_run, 13),
        )
    });
    assert!(steps >= 10_000, "{steps} steps");
    assert!(
        saturated > 0 && limited > 0,
        "policies exercised: {saturated}, {limited}"
    );
    assert_eq!(allocations, 0, "allocations during {steps} steps");

    // The adaptive loop's per-sample work on the same motion: sensors, estimator, posture
    // filter, lag identification and lead.
    let k_nominal = dev.kinematics_matrix();
    let mut estimator = KinematicsEstimator::new(&k_nominal, EstimatorConfig::default()).unwrap();
    let model = SensorModel {
        gyro_noise: 3e-3,
        gyro_bias: [1e-3, 0.0, -1e-3],
        speed_resolution: 0.1,
        attitude: AttitudeSource::Gyro,
        ..SensorModel::default()
    };
    let mut sensors = Sensors::new(model, 5).unwrap();
    let mut filter = PostureFilter::new(0.05).unwrap();
    let mut lag = LagCompensator::new(LagConfig::default(), 1e-3).unwrap();
    let (estimates, allocations) = watched(|| {
        let mut trusted = 0usize;
        for k in 0..10_000 {
            let t = (k % per_run) as f64 * 1e-3;
            let speeds = reference.rotor_speeds(t);
            let omega = -(k_nominal * speeds);
            let m = sensors
                .measure(
                    &reference.posture(t),
                    &omega,
                    &speeds,
                    &speeds,
                    &Vector3::zeros(),
                    1e-3,
                )
                .unwrap();
            estimator.update(&m.omega, &m.speeds);
            let id = estimator.estimate();
            trusted += usize::from(id.trusted);
            std::hint::black_box(filter.update(&m, &id.bias, 1e-3));
            lag.observe(&m.speeds);
            let c = lag.lead(&speeds, &Vector3::zeros());
            lag.sent(&c);
        }
        trusted
    });
    assert!(estimates > 0, "the estimate was trusted at some point");
    assert_eq!(
        allocations, 0,
        "allocations in the adaptive loop's sample work"
    );

    // The same loop tracking a planner trajectory (its evaluation included).
    let mut controller = Controller::new(dev, reference.trajectory(), config, 0.0).unwrap();
    let ((steps, _, _), allocations) = watched(|| {
        episodes(
            &mut controller,
            &plant,
            &mut sensor,
            start,
            u0,
            (per_run, 2),
        )
    });
    assert_eq!(
        allocations, 0,
        "allocations during {steps} steps with a Trajectory"
    );

    // A plan image read from bytes, and the embedded loop flown on it (flatfall::flight).
    let image = PlanImage {
        trajectory: reference.trajectory(),
        limits: PlanLimits {
            theta3: (0.0, 1.6),
            speed: [Some(1e4), None, None],
            euler_margin: 0.1,
            flat_margin: 0.25,
        },
    };
    let bytes = image.to_bytes();
    let (landing, allocations) = watched(|| {
        let read = PlanImage::from_bytes(&bytes).unwrap();
        Flight::run(&read).unwrap()
    });
    assert!(landing.samples >= 500, "{landing:?}");
    assert_eq!(
        allocations, 0,
        "allocations reading a plan image and flying it"
    );
}
