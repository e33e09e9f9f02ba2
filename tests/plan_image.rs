//! Plan images (`flatfall::export`): export → import gives the same trajectory, field for
//! field, so it evaluates identically; every corruption of the bytes is a typed error, never a
//! panic (property tests over arbitrary and mutated bytes); the embedded loop on an image lands
//! as the simulation driver does.

use std::sync::OnceLock;

use flatfall::export::{crc32, FormatError, Section, FORMAT_VERSION, MAGIC, PATH_NUMBER_BOUND};
use flatfall::planner::{self, Limits, Maneuver, Plan, PlanOptions};
use flatfall::{
    simulate, Body, Controller, Device, Family, Flight, PlanImage, Plant, PlantState, SimOptions,
    Trajectory,
};
use proptest::prelude::*;
use proptest::test_runner::Config as ProptestConfig;

fn plan(family: Family) -> &'static Plan {
    static PLANS: OnceLock<[Plan; 2]> = OnceLock::new();
    let plans = PLANS.get_or_init(|| {
        let dev = Device::paper_laptop();
        let m = Maneuver::paper_reversed();
        let lim = Limits::default().with_rotor_speed(5000.0);
        [Family::Angles, Family::FlatOutputs].map(|family| {
            let opts = PlanOptions {
                family,
                ..PlanOptions::default()
            };
            planner::plan(&dev, &m, &lim, &opts).unwrap()
        })
    });
    &plans[usize::from(family != Family::Angles)]
}

fn image_bytes() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| PlanImage::of_plan(plan(Family::Angles)).to_bytes())
}

/// The bytes with the checksum recomputed, as a writer that meant them would leave them.
fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
    let n = bytes.len();
    let crc = crc32(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

#[test]
fn crc32_is_zlibs() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
}

#[test]
fn export_then_import_is_the_same_trajectory() {
    for family in [Family::Angles, Family::FlatOutputs] {
        let p = plan(family);
        let image = PlanImage::of_plan(p);
        let bytes = image.to_bytes();
        assert_eq!(bytes.len(), image.encoded_len());
        assert_eq!(&bytes[..8], &MAGIC);
        let read = PlanImage::from_bytes(&bytes).unwrap();
        assert_eq!(read, image, "{family:?}");
        assert_eq!(read.limits.speed[0], Some(5000.0));
        assert_eq!(read.limits.speed[2], None);
        for k in 0..=50 {
            let t = p.duration() * f64::from(k) / 50.0;
            assert_eq!(read.trajectory.eval(t), p.trajectory.eval(t), "t {t}");
        }
        // The image is the same again when written from what was read.
        assert_eq!(read.to_bytes(), bytes);
        assert_eq!(Trajectory::from_bytes(&bytes).unwrap(), p.trajectory);
    }
}

#[test]
fn a_sphere_plan_and_a_tensor_body_round_trip() {
    // A hinge given by its inertia tensor exercises the third body record.
    let dev = Device::paper_laptop();
    let [base, r1, r2, _] = *dev.bodies();
    let hinge = Body::with_inertia(
        0.3,
        [[1.2e-3, 0.0, 0.0], [0.0, 5.4e-6, 0.0], [0.0, 0.0, 1.2e-3]],
        [0.0, -0.05, 0.0],
    );
    let dev = Device::new(base, r1, r2, hinge).unwrap();
    let m = Maneuver::paper_reversed();
    let opts = PlanOptions {
        family: Family::Sphere,
        ..PlanOptions::default()
    };
    let p = planner::plan(&dev, &m, &Limits::default(), &opts).unwrap();
    let image = PlanImage::of_plan(&p);
    let read = PlanImage::from_bytes(&image.to_bytes()).unwrap();
    assert_eq!(read, image);
    assert_eq!(read.trajectory.eval(0.4), p.trajectory.eval(0.4));
}

#[test]
fn each_corruption_is_its_own_error() {
    let good = image_bytes().to_vec();
    let n = good.len();
    let check = |bytes: &[u8], want: fn(&FormatError) -> bool| {
        let e = PlanImage::from_bytes(bytes).unwrap_err();
        assert!(want(&e), "{e:?}");
        assert!(!e.to_string().is_empty());
    };
    check(&good[..10], |e| matches!(e, FormatError::Truncated { .. }));
    let mut b = good.clone();
    b[0] = b'X';
    check(&b, |e| matches!(e, FormatError::BadMagic { .. }));
    let mut b = good.clone();
    b[8..10].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    check(&b, |e| {
        matches!(
            e,
            FormatError::UnsupportedVersion {
                found: 2,
                supported: 1
            }
        )
    });
    // A version written big-endian says so.
    let mut b = good.clone();
    b[8..10].copy_from_slice(&FORMAT_VERSION.to_be_bytes());
    let e = PlanImage::from_bytes(&b).unwrap_err();
    assert!(
        e.to_string().contains(
            "format version 256 is not supported (this build reads version 1); read \
                 little-endian as the format is, it is version 1 byte-swapped"
        ),
        "{e}"
    );
    check(&good[..n - 1], |e| {
        matches!(e, FormatError::LengthMismatch { .. })
    });
    let mut b = good.clone();
    b[100] ^= 0x10;
    check(&b, |e| matches!(e, FormatError::Checksum { .. }));
    // Resealed with a valid checksum, the contents are checked themselves.
    let mut b = good.clone();
    b[16..18].copy_from_slice(&7u16.to_le_bytes());
    check(&resealed(b), |e| {
        matches!(
            e,
            FormatError::UnexpectedSection {
                kind: 7,
                expected: Section::Device
            }
        )
    });
    let mut b = good.clone();
    b[18..20].copy_from_slice(&9u16.to_le_bytes());
    check(&resealed(b), |e| {
        matches!(e, FormatError::SectionVersion { found: 9, .. })
    });
    // The first body's mass (device payload at 24, mass at +8), NaN and negative.
    for bad in [f64::NAN, -0.8] {
        let mut b = good.clone();
        b[32..40].copy_from_slice(&bad.to_le_bytes());
        check(&resealed(b), |e| {
            matches!(e, FormatError::InvalidNumber { what: "mass", .. })
        });
    }
    // The trajectory's family code (after the device section and its header).
    let traj = 24 + 840 + 8;
    let mut b = good.clone();
    b[traj..traj + 4].copy_from_slice(&5u32.to_le_bytes());
    check(&resealed(b), |e| {
        matches!(
            e,
            FormatError::InvalidField {
                what: "family",
                value: 5,
                ..
            }
        )
    });
    // The duration, infinite, or outside the planner's range of 1 ms to 1e4 s (a flight of
    // 1e9 s would have 1e12 samples, one of 1e-9 s commands of 2e9 rad/s).
    for duration in [f64::INFINITY, 1e-9, 5e-324, 1e9, 0.999e-3, 1.001e4] {
        let mut b = good.clone();
        b[traj + 16..traj + 24].copy_from_slice(&duration.to_le_bytes());
        check(&resealed(b), |e| {
            matches!(
                e,
                FormatError::InvalidNumber {
                    what: "duration",
                    ..
                }
            )
        });
    }
    // A coefficient finite but beyond the bound (channel 0's second, after the duration), and
    // the same in ψ's last knot: the image would load and fail at its first evaluation. At the
    // bound itself it loads.
    let n_coeffs = u32::from_le_bytes(good[traj + 4..traj + 8].try_into().unwrap()) as usize;
    let psi_last = traj + 24 + 8 * (3 * n_coeffs + 64);
    for (at, what) in [(traj + 32, "channel 0"), (psi_last, "psi knots")] {
        let mut b = good.clone();
        b[at..at + 8].copy_from_slice(&(-1e300f64).to_le_bytes());
        let e = PlanImage::from_bytes(&resealed(b)).unwrap_err();
        assert!(
            matches!(e, FormatError::InvalidNumber { what: w, value, .. } if w == what && value == -1e300),
            "{e:?}"
        );
        assert!(e.to_string().contains("must be within ±1e12"), "{e}");
        let mut b = good.clone();
        b[at..at + 8].copy_from_slice(&PATH_NUMBER_BOUND.to_le_bytes());
        PlanImage::from_bytes(&resealed(b)).unwrap();
    }
    // The greatest path number of a plan is far below the bound (1.04e6 here: τ's power
    // basis of degree 16 cancels large coefficients).
    let image = PlanImage::from_bytes(&good).unwrap();
    let t = &image.trajectory;
    let largest = t
        .channels
        .iter()
        .flat_map(|c| c.coeffs)
        .chain(t.psi_knots)
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(largest < 1e-4 * PATH_NUMBER_BOUND, "{largest}");
    let mut small = [0u8; 16];
    assert!(matches!(
        image.write_to(&mut small),
        Err(FormatError::BufferTooSmall { .. })
    ));
}

/// The embedded loop on the image against the simulation driver with the same tracker: the
/// same landing up to the rounding of the fused build that the driver may run.
#[test]
fn the_flight_lands_as_the_simulation_driver() {
    let image = PlanImage::from_bytes(image_bytes()).unwrap();
    let landing = Flight::run(&image).unwrap();
    let t = &image.trajectory;
    let sim = driven(&image, 1e-3, landing.t);
    assert!(sim.stopped.is_none());
    let end = sim.record.posture.last().unwrap();
    let planned = t.eval(landing.t).unwrap().posture;
    for i in 0..4 {
        let e = end[i] - planned[i];
        assert!(
            (e - landing.error[i]).abs() < 1e-10,
            "{i}: {e:e} vs {:e}",
            landing.error[i]
        );
    }
    // Tracking from the start posture lands within a hundredth of a degree.
    assert!(
        landing.error_deg().iter().all(|e| e.abs() < 0.01),
        "{landing:?}"
    );
}

/// The simulation driver's run of an image's plan with the flight's tracker at `sample_time`
/// (s) for `duration` (s), from the plan's start at rest on the ideal plant.
fn driven(image: &PlanImage, sample_time: f64, duration: f64) -> flatfall::Simulation {
    let t = &image.trajectory;
    let config = flatfall::ControllerConfig {
        sample_time,
        ..flatfall::flight::tracker_config(&image.limits)
    };
    let mut ctrl = Controller::new(t.device, *t, config, 0.0).unwrap();
    let start = PlantState::at_rest(t.eval(0.0).unwrap().posture);
    let options = SimOptions::new(0.0, duration);
    simulate(&mut ctrl, &Plant::new(t.device), start, &options).unwrap()
}

/// A plan whose duration the 1 ms sample time does not divide (0.7996 s): the flight's last
/// step is 0.6 ms and it lands at the plan's end, as the simulation driver's run of the same
/// duration does.
#[test]
fn a_flight_lands_at_the_plans_end_where_the_sample_time_does_not_divide_it() {
    let mut m = Maneuver::paper_reversed();
    m.duration = 0.7996;
    let lim = Limits::default().with_rotor_speed(5000.0);
    let p = planner::plan(&Device::paper_laptop(), &m, &lim, &PlanOptions::default()).unwrap();
    let image = PlanImage::from_bytes(&PlanImage::of_plan(&p).to_bytes()).unwrap();
    let landing = Flight::run(&image).unwrap();
    assert_eq!((landing.samples, landing.t), (800, 0.7996));
    let t = &image.trajectory;
    let sim = driven(&image, 1e-3, 0.7996);
    let times = &sim.record.t;
    assert_eq!(times.len(), 801);
    assert_eq!((times[799], times[800]), (799.0 * 1e-3, 0.7996));
    assert_eq!(sim.summary.t_end, 0.7996);
    let end = sim.record.posture.last().unwrap();
    let planned = t.eval(0.7996).unwrap().posture;
    for i in 0..4 {
        let e = end[i] - planned[i];
        assert!(
            (e - landing.error[i]).abs() < 1e-10,
            "{i}: {e:e} vs {landing:?}"
        );
    }
    assert!(
        landing.error_deg().iter().all(|e| e.abs() < 0.01),
        "{landing:?}"
    );
    // Flown to the nearest whole sample instead (0.8 s, past the plan's end), the record
    // would end 0.4 ms late; the posture at the landing is the one that RK4 on a 0.6 ms last
    // step reaches: the same run at 0.2 ms samples (which divide 0.7996 s) agrees with it to
    // the loop's second order in the sample time.
    let fine = driven(&image, 2e-4, 0.7996);
    assert_eq!(fine.record.t.len(), 3999);
    let fine_end = fine.record.posture.last().unwrap();
    for i in 0..3 {
        let d = (fine_end[i] - end[i]).to_degrees().abs();
        assert!(
            d < 0.01,
            "{i}: {d:e} deg between the 1 ms and the 0.2 ms runs"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// Arbitrary bytes are never an image, and never a panic.
    #[test]
    fn arbitrary_bytes_are_an_error(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        prop_assert!(PlanImage::from_bytes(&bytes).is_err());
    }

    /// A good image with bytes overwritten, cut or extended: an error or (for a change that a
    /// checksum cannot see, such as none) a valid image, never a panic. Resealed, every
    /// number read is checked.
    #[test]
    fn mutated_images_never_panic(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in 0usize..16,
        reseal in any::<bool>(),
    ) {
        let mut bytes = image_bytes().to_vec();
        for (at, value) in edits {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        let n = bytes.len() - cut;
        bytes.truncate(n);
        let bytes = if reseal && n > 4 { resealed(bytes) } else { bytes };
        if let Ok(image) = PlanImage::from_bytes(&bytes) {
            let t = &image.trajectory;
            prop_assert!(t.duration.is_finite() && t.duration > 0.0);
            prop_assert!(t.channels.iter().all(|c| c.coeffs.iter().all(|x| x.is_finite())));
        }
    }
}
