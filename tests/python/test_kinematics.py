"""Kinematics: fbar (eq. 6), the input transformation (eq. 7), brackets, rotor speeds."""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import reference as ref
from devices import DEVICES

EPS = np.finfo(float).eps
device = st.sampled_from(list(DEVICES.values()))
theta = st.floats(-1.45, 1.45)
phi = st.floats(-math.pi, math.pi)
# Zero or not tiny: products of subnormal rates underflow and say nothing about the model.
rate = st.one_of(st.just(0.0), st.floats(1e-6, 3.0), st.floats(-3.0, -1e-6))


def regular(dev, th, ph, margin=1e-2):
    m = dev.margins(th, ph, 1.0, 0.0)
    return abs(m["cos_theta"]) > margin and abs(m["d"]) > margin


def test_skewed_device_is_general():
    a = DEVICES["skewed"].A
    assert abs(a[0, 2]) > 1e-6 and abs(a[1, 2]) > 1e-6
    assert abs(DEVICES["skewed"].f(0.3, 0.2)[1]) > 1e-3


@given(dev=device, th=theta, ph=phi)
def test_fbar_matches_numpy(dev, th, ph):
    expected = ref.fbar(dev.A, dev.B, th, ph)
    got = dev.fbar(th, ph)
    assert got.shape == (3, 3)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())


@given(dev=device, th=theta, ph=phi)
def test_f_closed_form_matches_fbar_route(dev, th, ph):
    assume(regular(dev, th, ph))
    expected = ref.f_from_fbar(ref.fbar(dev.A, dev.B, th, ph))
    got = np.array(dev.f(th, ph))
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


@given(dev=device, th=theta, ph=phi)
def test_d_is_the_constraint_coefficient(dev, th, ph):
    a = dev.A @ dev.n
    expected = a @ ref.euler_rate_matrix(th, ph)[:, 0]
    assert dev.D(th, ph) == pytest.approx(expected, rel=1e-12, abs=1e-15)


def _fd(fun, x, h):
    return (np.asarray(fun(x + h)) - np.asarray(fun(x - h))) / (2 * h)


@given(dev=device, th=st.floats(-1.2, 1.2), ph=phi)
def test_partial_derivatives_match_finite_differences(dev, th, ph):
    assume(regular(dev, th, ph, margin=0.1))
    it = dev.input_transform(th, ph)
    np.testing.assert_allclose(it["f"], dev.f(th, ph), rtol=1e-15)
    assert it["D"] == pytest.approx(dev.D(th, ph), rel=1e-15)
    h = 1e-5
    f_t = _fd(lambda t: dev.f(t, ph), th, h)
    f_p = _fd(lambda p: dev.f(th, p), ph, h)
    scale = np.abs(it["f"]).max()
    tol = dict(rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(it["f_theta"], f_t, **tol)
    np.testing.assert_allclose(it["f_phi"], f_p, **tol)
    assert it["D_theta"] == pytest.approx(_fd(lambda t: dev.D(t, ph), th, h), rel=1e-6, abs=1e-9)
    assert it["D_phi"] == pytest.approx(_fd(lambda p: dev.D(th, p), ph, h), rel=1e-6, abs=1e-9)
    g = 1e-4
    tol2 = dict(rtol=1e-4, atol=1e-5 * scale)
    f_tt = _fd(lambda t: dev.input_transform(t, ph)["f_theta"], th, g)
    f_tp = _fd(lambda p: dev.input_transform(th, p)["f_theta"], ph, g)
    f_pt = _fd(lambda t: dev.input_transform(t, ph)["f_phi"], th, g)
    f_pp = _fd(lambda p: dev.input_transform(th, p)["f_phi"], ph, g)
    np.testing.assert_allclose(it["f_theta_theta"], f_tt, **tol2)
    np.testing.assert_allclose(it["f_theta_phi"], f_tp, **tol2)
    np.testing.assert_allclose(it["f_theta_phi"], f_pt, **tol2)
    np.testing.assert_allclose(it["f_phi_phi"], f_pp, **tol2)


@given(dev=device, th=st.floats(-1.2, 1.2), ph=phi)
def test_brackets_match_finite_differences(dev, th, ph):
    assume(regular(dev, th, ph, margin=0.1))
    h = 1e-5
    f_t = _fd(lambda t: dev.f(t, ph), th, h)
    f_p = _fd(lambda p: dev.f(th, p), ph, h)
    expected = np.array([f_t[1] - f_p[0], f_t[2], f_p[2]])
    scale = np.abs(dev.f(th, ph)).max()
    np.testing.assert_allclose(dev.brackets(th, ph), expected, rtol=1e-5, atol=1e-6 * scale)


def test_preset_is_controllable_at_table_one_postures(laptop):
    for th, ph in [(math.radians(20), math.radians(20)), (0.0, 0.0)]:
        assert max(abs(b) for b in laptop.brackets(th, ph)) > 1e-4


@given(dev=device, th=theta, ph=phi, u=st.tuples(rate, rate, rate))
def test_rotor_speeds_give_zero_momentum(dev, th, ph, u):
    assume(regular(dev, th, ph))
    r = dev.rotor_speeds(th, ph, u)
    assert r.shape == (3,)
    assert r[2] == u[2]
    psi_dot = np.dot(dev.f(th, ph), u)
    omega0 = ref.euler_rate_matrix(th, ph) @ np.array([psi_dot, u[0], u[1]])
    h = dev.A @ omega0 + dev.B @ r
    scale = np.abs(dev.A @ omega0).max() + np.abs(dev.B @ r).max() + 1e-300
    # Rounding is amplified near the singular sets: measured worst 1.15 eps / (|d| |cos theta|).
    m = dev.margins(th, ph, u[0], u[1])
    assert np.abs(h).max() <= 16 * EPS / abs(m["d"] * m["cos_theta"]) * scale
    np.testing.assert_allclose(dev.momentum(omega0, r), h, rtol=0, atol=1e-15 * scale)
    # The same speeds from the fbar route, and fbar maps them back to the Euler rates.
    fb = ref.fbar(dev.A, dev.B, th, ph)
    expected = ref.rotor_speeds(fb, u)
    np.testing.assert_allclose(r, expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max())
    q = dev.posture_rates(th, ph, r)
    np.testing.assert_allclose(q[1:3], u[:2], rtol=1e-8, atol=1e-9 * (np.abs(u).max() + 1))
    assert q[0] == pytest.approx(psi_dot, rel=1e-7, abs=1e-9 * (abs(psi_dot) + 1))
    assert q[3] == u[2]


@given(dev=device, th=theta, ph=phi, u1=rate, u2=rate)
def test_margins_are_the_normalised_quantities(dev, th, ph, u1, u2):
    m = dev.margins(th, ph, u1, u2)
    assert m["cos_theta"] == pytest.approx(math.cos(th), rel=1e-15)
    a = dev.A @ dev.n
    assert m["d"] == pytest.approx(dev.D(th, ph) / np.linalg.norm(a), rel=1e-12, abs=1e-15)
    values = {"euler": m["cos_theta"], "input_transform": m["d"], "flat_map": m["f13_dot"]}
    assert m["nearest_margin"] == min(abs(v) for v in values.values())
    assert abs(values[m["nearest"]]) == m["nearest_margin"]
    if regular(dev, th, ph) and (u1, u2) != (0.0, 0.0):
        it = dev.input_transform(th, ph)
        grad = np.array([it["f_theta"][2], it["f_phi"][2]])
        speed = np.hypot(u1, u2)
        if np.linalg.norm(grad) * speed > 0:
            cosine = grad @ [u1, u2] / (np.linalg.norm(grad) * speed)
            assert m["f13_dot"] == pytest.approx(cosine, rel=1e-9, abs=1e-12)
