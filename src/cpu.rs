//! Which build of the embedded loop's two steps a CPU runs.
//!
//! [`Controller::step`](crate::Controller::step) and [`Plant::step`](crate::Plant::step) are
//! bound by floating-point throughput and latency, and most of their operations are sums of
//! products. On x86-64 with `std` each is compiled twice: for the target's baseline, a
//! product then a sum as written, and with the `fma` target feature, where each such pair is
//! one fused multiply–add (one rounding instead of two). Each call takes the second where
//! [`fused`] says the CPU has FMA (and AVX, whose register state FMA uses); the two agree to
//! rounding (the tests below bound the difference). Built for a CPU with FMA (`-C
//! target-cpu`), the steps are the fused ones everywhere; without `std` and without `fma`
//! enabled, they are the baseline builds.

/// Whether the crate itself is compiled with FMA (`-C target-cpu` of a CPU with it): then the
/// steps' baseline builds are the fused ones, and there is nothing to detect.
pub(crate) const COMPILED_FUSED: bool = cfg!(all(target_arch = "x86_64", target_feature = "fma"));

/// Whether this CPU runs the fused build: it has AVX, AVX2 and FMA (the features that build
/// is compiled with). Detected on the first call, then one load.
#[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
#[inline]
pub(crate) fn fused() -> bool {
    use core::sync::atomic::{AtomicU8, Ordering};
    /// 0 before detection, then 1 (baseline) or 2 (fused).
    static LEVEL: AtomicU8 = AtomicU8::new(0);
    match LEVEL.load(Ordering::Relaxed) {
        0 => {
            let fused = detect();
            LEVEL.store(1 + u8::from(fused), Ordering::Relaxed);
            fused
        }
        level => level == 2,
    }
}

#[cfg(all(target_arch = "x86_64", feature = "std", not(target_feature = "fma")))]
#[cold]
fn detect() -> bool {
    use std::arch::is_x86_feature_detected as has;
    has!("avx") && has!("avx2") && has!("fma")
}

#[cfg(all(
    test,
    target_arch = "x86_64",
    feature = "std",
    not(target_feature = "fma")
))]
mod tests {
    use nalgebra::{Vector3, Vector4};

    use crate::math::sincos2;
    use crate::{
        Actuator, Command, Controller, ControllerConfig, Device, FlatJet, Plant, PlantState, Result,
    };

    /// A smooth reference through regular postures of the paper laptop.
    fn reference(t: f64) -> Result<FlatJet> {
        let s = |a: f64, w: f64| {
            let (sn, cs) = (w * t).sin_cos();
            (a * sn, a * w * cs, -a * w * w * sn)
        };
        let (y1, y2, y3) = (s(0.3, 2.0), s(0.2, 3.0), s(0.5, 1.5));
        Ok(FlatJet {
            y: Vector3::new(y1.0, y2.0, y3.0),
            yd: Vector3::new(y1.1, y2.1, y3.1),
            ydd: Vector3::new(y1.2, y2.2, y3.2),
        })
    }

    /// Measured postures near the reference, some far off it, a few not finite or singular.
    pub(super) fn postures() -> Vec<(f64, Vector4<f64>)> {
        let mut x = 0.123_f64;
        let mut next = || {
            x = (x * 3.7 + 0.31).fract();
            x - 0.5
        };
        (0..4000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let y = reference(t).unwrap().y;
                let spread = if k % 7 == 0 { 2.0 } else { 0.02 };
                let mut q =
                    Vector4::new(y[2], y[0], y[1], 0.7) + Vector4::from_fn(|_, _| spread * next());
                match k % 499 {
                    3 => q[1] = f64::NAN,
                    5 => q[0] = f64::INFINITY,
                    7 => q[1] = core::f64::consts::FRAC_PI_2,
                    _ => {}
                }
                (t, q)
            })
            .collect()
    }

    fn values(c: &Command) -> Vec<f64> {
        let v = [&c.rotor_speeds, &c.rates, &c.flat_error, &c.flat_error_rate];
        let mut out: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
        out.extend([c.lambda3, c.scale]);
        out
    }

    /// The fused build of the step against the baseline build, on the same inputs: the same
    /// outcome (command or error kind) and flags, and the values equal to rounding.
    #[test]
    fn fused_step_agrees_with_the_baseline_step() {
        if !super::fused() {
            eprintln!("this CPU lacks FMA: only the baseline step runs here");
            return;
        }
        let dev = Device::paper_laptop();
        let mut worst = 0.0f64;
        for config in [
            ControllerConfig::default(),
            ControllerConfig {
                speed_limits: [Some(300.0), Some(40.0), Some(5.0)],
                ..ControllerConfig::default()
            },
            ControllerConfig {
                hinge_feedforward: true,
                ..ControllerConfig::default()
            },
        ] {
            let mut base = Controller::new(dev, reference, config, 0.0).unwrap();
            let mut fused = base.clone();
            for (k, (t, q)) in postures().into_iter().enumerate() {
                if k % 800 == 0 {
                    base.set_rates(base.rates() * 0.5);
                    fused.set_rates(fused.rates() * 0.5);
                }
                let a = base.step_with::<false>(t, &q);
                // SAFETY: `fused()` is true.
                let b = unsafe { fused.step_fused(t, &q) };
                match (a, b) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(a.flags, b.flags, "step {k}");
                        let (va, vb) = (values(&a), values(&b));
                        let size = va.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                        for (x, y) in va.iter().zip(&vb) {
                            worst = worst.max((x - y).abs() / size);
                        }
                    }
                    (Err(a), Err(b)) => assert_eq!(
                        core::mem::discriminant(&a),
                        core::mem::discriminant(&b),
                        "step {k}: {a} / {b}"
                    ),
                    (a, b) => panic!("step {k}: {a:?} / {b:?}"),
                }
                let (ua, ub) = (base.rates(), fused.rates());
                assert!((ua - ub).amax() <= 1e-9 * (1.0 + ua.amax()), "step {k}");
            }
        }
        println!("largest difference of a command value: {worst:.2e} of the command's size");
        assert!(worst < 1e-11, "{worst:e}");
    }

    #[target_feature(enable = "avx,avx2,fma")]
    fn fused_sincos2(a: f64, b: f64) -> [f64; 4] {
        sincos2::<true>(a, b)
    }

    /// The fused kernels of sin and cos within one unit in the last place of libm's.
    #[test]
    fn fused_sines_and_cosines_agree_with_libm() {
        if !super::fused() {
            return;
        }
        for k in 0..20_000 {
            let a = -0.78 + 1.56 * (k as f64 * 0.618_033_988_75).fract();
            let b = 0.3 * a - 0.1;
            // SAFETY: `fused()` is true.
            let got = unsafe { fused_sincos2(a, b) };
            let (sa, ca) = libm::sincos(a);
            let (sb, cb) = libm::sincos(b);
            for (x, y) in got.iter().zip([sa, ca, sb, cb]) {
                let ulp = f64::from_bits(y.abs().to_bits() + 1) - y.abs();
                assert!((x - y).abs() <= ulp, "{a} {b}: {x:e} vs {y:e}");
            }
        }
    }

    /// The fused build of the RK4 plant step against the baseline build: the same outcome, the
    /// states equal to rounding.
    #[test]
    fn fused_plant_step_agrees_with_the_baseline_step() {
        if !super::fused() {
            return;
        }
        let dev = Device::paper_laptop();
        let lagged = Actuator {
            time_constant: 0.02,
            limit: Some(500.0),
        };
        let plants = [
            Plant::new(dev),
            Plant::with_actuators(dev, [lagged, Actuator::IDEAL, lagged]).unwrap(),
        ];
        let mut worst = 0.0f64;
        for (k, (_, q)) in postures().into_iter().enumerate() {
            let plant = &plants[k % 2];
            let mut x = PlantState::at_rest(q);
            x.speeds = Vector3::new(100.0 * q[1], -20.0, 1.0);
            let command = Vector3::new(900.0 * q[0], 40.0 * q[2], 3.0 * q[1]);
            let dt = [1e-3, 1e-2, 0.3][k % 3];
            let a = plant.step_with::<false>(&x, &command, dt);
            // SAFETY: `fused()` is true.
            let b = unsafe { plant.step_fused(&x, &command, dt) };
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    let va = a.posture.iter().chain(&a.rotor_angles).chain(&a.speeds);
                    let vb = b.posture.iter().chain(&b.rotor_angles).chain(&b.speeds);
                    for (x, y) in va.zip(vb) {
                        worst = worst.max((x - y).abs() / (1.0 + x.abs()));
                    }
                }
                (Err(a), Err(b)) => assert_eq!(
                    core::mem::discriminant(&a),
                    core::mem::discriminant(&b),
                    "step {k}: {a} / {b}"
                ),
                (a, b) => panic!("step {k}: {a:?} / {b:?}"),
            }
        }
        println!("largest difference of a state value: {worst:.2e}");
        assert!(worst < 1e-12, "{worst:e}");
    }
}
