//! Device model, kinematics and flatness maps against independent routes.

use flatfall::{Body, Device, Error, SingularSet};
use nalgebra::{Matrix3, Vector2, Vector3, Vector4};
use proptest::prelude::*;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

#[test]
fn paper_laptop_matches_design_figures() {
    let dev = Device::paper_laptop();
    let a = dev.a();
    let expect = Matrix3::new(
        5.133e-3, -1.714e-3, 0.0, -1.714e-3, 1.4489e-2, 0.0, 0.0, 0.0, 1.9591e-2,
    );
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (a[(i, j)] - expect[(i, j)]).abs() < 1.5e-6,
                "A[{i}{j}] = {}",
                a[(i, j)]
            );
        }
    }
    let j = dev.axial_inertias();
    assert!(
        (j - Vector3::new(3.6e-6, 1.8e-4, 5.4e-6)).abs().max() < 1e-12,
        "J = {j}"
    );
    let an = dev.an();
    assert!((an[0] / an[1] - (-0.118)).abs() < 1e-3);
    let it = dev.input_transform(deg(20.0), deg(20.0)).unwrap();
    assert!(
        (it.f[0] - 2.1115).abs() < 1e-3 && it.f[1].abs() < 1e-15,
        "{:?}",
        it.f
    );
    assert!((it.f[2] - 8.751e-4).abs() < 1e-6, "{:?}", it.f);
    let it0 = dev.input_transform(0.0, 0.0).unwrap();
    assert!(
        (it0.f[0] - 8.4519).abs() < 1e-3 && (it0.f[2] - 3.15e-3).abs() < 1e-5,
        "{:?}",
        it0.f
    );
}
