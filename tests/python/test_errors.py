"""Singular sets raise SingularityError with the right set; bad inputs raise clear errors."""

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import flatfall
from flatfall import SINGULAR_TOLERANCE, FlatfallError, ParameterError, SingularityError

import reference as ref
from devices import DEVICES

U = (-0.01, 0.02, 0.003)


def d_zero(dev):
    """(theta, phi) = (0, phi*) with D(0, phi*) = a1 cos(phi*) - a2 sin(phi*) = 0."""
    a = dev.A @ dev.n
    return 0.0, math.atan2(a[0], a[1])


def flat_map_rates(dev, th, ph):
    """(theta_dot, phi_dot) orthogonal to grad f13: f13_dot = 0."""
    it = dev.input_transform(th, ph)
    return it["f_phi"][2], -it["f_theta"][2]


def raises_set(name, fun, *args):
    with pytest.raises(SingularityError) as info:
        fun(*args)
    err = info.value
    assert err.set == name
    assert err.tolerance == SINGULAR_TOLERANCE
    assert abs(err.value) < SINGULAR_TOLERANCE or math.isnan(err.value)
    assert name in str(err)
    assert isinstance(err, FlatfallError) and not isinstance(err, ValueError)
    return err


@pytest.mark.parametrize("dev", DEVICES.values(), ids=DEVICES.keys())
def test_euler_set(dev):
    th, ph = math.pi / 2, 0.3
    for fun, args in [
        (dev.fbar, (th, ph)),
        (dev.f, (th, ph)),
        (dev.input_transform, (th, ph)),
        (dev.brackets, (th, ph)),
        (dev.rotor_speeds, (th, ph, U)),
        (dev.posture_rates, (th, ph, U)),
        (dev.decoupling, (th, ph, 0.1, 0.01, 0.02)),
        (dev.to_flat, ((0.0, th, ph, 0.1), U, (0.0, 0.0))),
        (dev.from_flat, ((th, ph, 0.0), (0.01, 0.02, 0.0), (0.0, 0.0, 0.0))),
    ]:
        err = raises_set("euler", fun, *args)
        assert err.index is None
    # (For the laptop D = a3 sin(theta) = 0 there too, so "nearest" may name either set.)
    assert abs(dev.margins(th, ph, 0.01, 0.02)["cos_theta"]) < SINGULAR_TOLERANCE
    raises_set("euler", dev.f, -math.pi / 2, 1.0)


@pytest.mark.parametrize("dev", DEVICES.values(), ids=DEVICES.keys())
def test_input_transform_set(dev):
    th, ph = d_zero(dev)
    assert abs(dev.D(th, ph)) < 1e-15
    # Independent check that this is where rotors 1 and 2 lose authority: det F = 0.
    fb = ref.fbar(dev.A, dev.B, th, ph)
    assert abs(np.linalg.det(fb[1:, :2])) < 1e-12 * np.abs(fb[1:, :2]).max() ** 2
    for fun, args in [
        (dev.f, (th, ph)),
        (dev.input_transform, (th, ph)),
        (dev.brackets, (th, ph)),
        (dev.rotor_speeds, (th, ph, U)),
        (dev.decoupling, (th, ph, 0.1, 0.01, 0.02)),
        (dev.to_flat, ((0.0, th, ph, 0.1), U, (0.0, 0.0))),
        (dev.from_flat, ((th, ph, 0.0), (0.01, 0.02, 0.0), (0.0, 0.0, 0.0))),
    ]:
        raises_set("input_transform", fun, *args)
    # fbar (eq. 6) is still defined there.
    assert np.isfinite(dev.fbar(th, ph)).all()
    assert dev.margins(th, ph, 0.01, 0.02)["nearest"] == "input_transform"


@pytest.mark.parametrize("dev", DEVICES.values(), ids=DEVICES.keys())
def test_flat_map_set(dev):
    th, ph = 0.3, 0.2
    for u1, u2 in [flat_map_rates(dev, th, ph), (0.0, 0.0)]:
        raises_set("flat_map", dev.to_flat, (0.1, th, ph, 0.2), (u1, u2, 0.01), (0.0, 0.0))
        raises_set("flat_map", dev.from_flat, (th, ph, 0.0), (u1, u2, 0.0), (0.1, 0.0, 0.0))
        assert dev.margins(th, ph, u1, u2)["nearest"] == "flat_map"
    # The kinematics are regular there: only the flat maps fail.
    u1, u2 = flat_map_rates(dev, th, ph)
    assert np.isfinite(dev.rotor_speeds(th, ph, (u1, u2, 0.01))).all()


def test_batch_error_names_the_row(laptop):
    n = 10
    q = np.tile([0.1, 0.3, 0.2, 0.05], (n, 1))
    u = np.tile(U, (n, 1))
    w = np.zeros((n, 2))
    q[6, 1] = math.pi / 2
    err = raises_set("euler", laptop.to_flat, q, u, w)
    assert err.index == 6
    assert "row 6" in str(err)
    u[3, :2] = 0.0
    err = raises_set("flat_map", laptop.to_flat, q, u, w)
    assert err.index == 3
    big = 1000
    y = np.tile([0.3, 0.2, 0.0], (big, 1))
    yd = np.tile([0.01, 0.02, 0.0], (big, 1))
    yd[big - 1, :2] = 0.0
    err = raises_set("flat_map", laptop.from_flat, y, yd, np.zeros((big, 3)))
    assert err.index == big - 1


def test_singularity_error_pickles_with_attributes(laptop):
    with pytest.raises(SingularityError) as info:
        laptop.f(math.pi / 2, 0.0)
    clone = pickle.loads(pickle.dumps(info.value))
    assert type(clone) is SingularityError
    assert (clone.set, clone.value, clone.tolerance, clone.index) == (
        info.value.set,
        info.value.value,
        info.value.tolerance,
        None,
    )
    assert str(clone) == str(info.value)


@pytest.mark.parametrize(
    "args, pattern",
    [
        (
            ((0.1, 0.2, 0.3), U, (0, 0)),
            r"posture must have shape \(4,\) or \(N, 4\); got shape \(3,\)",
        ),
        (
            ((0.1, 0.2, 0.3, 0.4), (1, 2), (0, 0)),
            r"rates must have shape \(3,\) or \(N, 3\); got shape \(2,\)",
        ),
        (((0.1, 0.2, 0.3, 0.4), U, np.zeros((2, 3))), r"accels .* got shape \(2, 3\)"),
        ((np.zeros((2, 2, 4)), U, (0, 0)), r"posture .* got shape \(2, 2, 4\)"),
        ((0.5, U, (0, 0)), r"posture .* got shape \(\)"),
        (
            (np.zeros((5, 4)), np.zeros((5, 3)), np.zeros((4, 2))),
            r"all 1-D or all 2-D .* accels \(4, 2\)",
        ),
        ((np.zeros((5, 4)), U, np.zeros((5, 2))), r"posture \(5, 4\), rates \(3,\)"),
        (((0.1, math.nan, 0.3, 0.4), U, (0, 0)), r"posture\[1\] = NaN is not a finite number"),
        (
            (np.zeros((3, 4)), np.array([U, U, (0, math.inf, 0)]), np.zeros((3, 2))),
            r"rates\[2, 1\] = inf",
        ),
        ((((0.1, 0.2), (0.3,)), U, (0, 0)), r"posture: cannot convert"),
    ],
)
def test_to_flat_input_errors(laptop, args, pattern):
    with pytest.raises(ParameterError, match=pattern):
        laptop.to_flat(*args)


def test_from_flat_input_errors(laptop):
    with pytest.raises(
        ParameterError,
        match=r"y must have shape \(3,\) or \(N, 3\); got \w+ \(4,\)|got shape \(4,\)",
    ):
        laptop.from_flat((0.1, 0.2, 0.3, 0.4), (0.1, 0.2, 0.3), (0.1, 0.2, 0.3))
    with pytest.raises(ParameterError, match=r"ydd\[0, 2\] = -inf"):
        laptop.from_flat(np.ones((2, 3)), np.ones((2, 3)), [[0, 0, -math.inf], [0, 0, 0]])
    with pytest.raises(ParameterError, match=r"y, yd, ydd must be all 1-D"):
        laptop.from_flat(np.ones((2, 3)), np.ones((3, 3)), np.ones((2, 3)))


@pytest.mark.parametrize(
    "bad",
    [
        ["a", "b", "c", "d"],
        np.array([1 + 1j, 0, 0, 0]),
        np.array([True, False, True, True]),
        [None, 1, 2, 3],
    ],
)
def test_non_numeric_inputs_raise_type_error(laptop, bad):
    with pytest.raises(TypeError, match="posture must be an array of real numbers"):
        laptop.to_flat(bad, U, (0, 0))


def test_scalar_argument_errors(laptop):
    with pytest.raises(ParameterError, match="theta = NaN"):
        laptop.f(math.nan, 0.0)
    with pytest.raises(ParameterError, match="phi = inf"):
        laptop.fbar(0.1, math.inf)
    with pytest.raises(ParameterError, match="phi_dot"):
        laptop.margins(0.1, 0.2, 0.0, math.nan)
    with pytest.raises(ParameterError, match=r"rates must have shape \(3,\); got shape \(2, 3\)"):
        laptop.rotor_speeds(0.1, 0.2, np.zeros((2, 3)))
    with pytest.raises(ParameterError, match=r"omega0 must have shape \(3,\)"):
        laptop.momentum((1.0, 2.0), (0.0, 0.0, 0.0))
    with pytest.raises(TypeError):
        laptop.f("0.1", 0.0)


finite_or_not = st.floats(allow_nan=True, allow_infinity=True)
huge = st.floats(-1e300, 1e300)


@given(
    q=st.lists(finite_or_not, min_size=4, max_size=4),
    u=st.lists(huge, min_size=3, max_size=3),
    w=st.lists(huge, min_size=2, max_size=2),
)
def test_arbitrary_floats_never_panic(laptop, q, u, w):
    # Any outcome but a Rust panic (pyo3 PanicException, a BaseException) is acceptable.
    for call in (
        lambda: laptop.to_flat(q, u, w),
        lambda: laptop.from_flat(q[:3], u, [*w, 0.0]),
        lambda: laptop.fbar(q[0], q[1]),
        lambda: laptop.f(q[0], q[1]),
        lambda: laptop.brackets(q[0], q[1]),
        lambda: laptop.margins(q[0], q[1], u[0], u[1]),
        lambda: laptop.rotor_speeds(q[0], q[1], u),
        lambda: laptop.decoupling(q[0], q[1], q[2], u[0], u[1]),
    ):
        try:
            call()
        except FlatfallError:
            pass


@given(
    mass=st.floats(1e-300, 1e300),
    size=st.floats(1e-150, 1e150),
    offset=st.floats(-1e150, 1e150),
)
def test_extreme_devices_never_panic(mass, size, offset):
    try:
        dev = flatfall.Device(
            base=flatfall.Box(mass, (size, size, size), (offset, 0, 0)),
            rotor1=flatfall.Cylinder(mass, size, size, (0, offset, 0)),
            rotor2=flatfall.Cylinder(mass, size, size),
            hinge=flatfall.Cylinder(mass, size, size, (0, 0, offset)),
        )
    except ParameterError:
        return
    assert np.isfinite(dev.A).all()
    try:
        dev.to_flat((0.1, 0.2, 0.3, 0.4), U, (0.0, 0.0))
    except FlatfallError:
        pass


def test_singularity_error_raised_from_python_has_the_attributes():
    err = SingularityError("planned path crosses D = 0")
    assert (err.set, err.value, err.tolerance, err.index) == (None, None, None, None)
    err.set = "input_transform"
    assert err.set == "input_transform" and SingularityError.set is None
