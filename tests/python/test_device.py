"""Device assembly, the paper-laptop preset, validation, equality, repr and pickling."""

import copy
import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import flatfall
from flatfall import Box, Cylinder, Device, Inertia, ParameterError

import reference as ref

# docs/theory.md section 5 ("paper laptop").
PRESET_A = np.array(
    [[5.133e-3, -1.714e-3, 0.0], [-1.714e-3, 1.4489e-2, 0.0], [0.0, 0.0, 1.9591e-2]]
)
PRESET_J = np.array([3.6e-6, 1.8e-4, 5.4e-6])


def laptop_bodies():
    return dict(
        base=Box(0.8, (0.32, 0.22, 0.012), (0.16, 0.0, 0.0)),
        rotor1=Cylinder(0.2, 0.12, 0.006, (0.16, 0.0, 0.0)),
        rotor2=Cylinder(0.1, 0.012, 0.06, (0.0, 0.0, 0.0)),
        hinge=Cylinder(0.3, 0.22, 0.006, (0.0, -0.05, 0.0)),
    )


def test_preset_a_matches_design_figures(laptop):
    # docs/theory.md prints four significant figures: agree to half a unit in the last place.
    np.testing.assert_allclose(laptop.A, PRESET_A, rtol=0, atol=1.5e-6)
    assert laptop.A.shape == (3, 3)
    assert laptop.A.dtype == np.float64


def test_preset_b_matches_design_figures(laptop):
    j1, j2, j3 = PRESET_J
    expected = np.array([[j1, 0, 0], [0, 0, j3], [0, j2, 0]])
    np.testing.assert_allclose(laptop.B, expected, rtol=1e-12, atol=0)
    np.testing.assert_allclose(laptop.J, PRESET_J, rtol=1e-12)


def test_preset_scalars_match_design_figures(laptop):
    an = laptop.A @ laptop.n
    assert an[0] / an[1] == pytest.approx(-0.118, abs=1e-3)
    f = laptop.f(math.radians(20), math.radians(20))
    assert f[0] == pytest.approx(2.1115, abs=1e-4)
    assert f[1] == pytest.approx(0.0, abs=1e-15)
    assert f[2] == pytest.approx(8.751e-4, abs=1e-7)
    f0 = laptop.f(0.0, 0.0)
    assert f0[0] == pytest.approx(8.4519, abs=1e-4)
    assert f0[2] == pytest.approx(3.15e-3, abs=1e-6)


def test_preset_equals_explicit_bodies(laptop):
    dev = Device(**laptop_bodies())
    assert dev == laptop
    assert laptop.mass == pytest.approx(1.4, rel=1e-15)
    np.testing.assert_allclose(laptop.centre_of_mass, [0.16 / 1.4, -0.015 / 1.4, 0.0], rtol=1e-14)
    np.testing.assert_allclose(laptop.n, [0.0, -1.0, 0.0], atol=1e-15)


def test_hand_computed_two_point_case():
    # Base and rotor 1 carry all the mass (the other bodies are a millionth of it), placed on
    # the x0 axis 1 m apart: A gains the point-mass term m1 m2/(m1 + m2) d^2 about y0 and z0.
    tiny = 1e-6
    m0, m1 = 2.0, 1.0
    dev = Device(
        base=Box(m0, (0.3, 0.2, 0.1), (0.0, 0.0, 0.0)),
        rotor1=Cylinder(m1, 0.4, 0.05, (1.0, 0.0, 0.0)),
        rotor2=Cylinder(tiny, 0.01, 0.01, (0.0, 0.0, 0.0)),
        hinge=Cylinder(tiny, 0.01, 0.01, (0.0, 0.0, 0.0)),
    )
    reduced = m0 * m1 / (m0 + m1)
    i0 = np.diag([0.2**2 + 0.1**2, 0.3**2 + 0.1**2, 0.3**2 + 0.2**2]) * m0 / 12
    i1 = np.diag([0.05**2 / 2, (3 * 0.05**2 + 0.4**2) / 12, (3 * 0.05**2 + 0.4**2) / 12]) * m1
    expected = i0 + i1 + np.diag([0.0, reduced, reduced])
    # The tiny bodies change A by about 1e-6 * (0.01^2 + (2/3)^2).
    np.testing.assert_allclose(dev.A, expected, rtol=0, atol=1e-6)
    assert dev.J[0] == pytest.approx(m1 * 0.05**2 / 2, rel=1e-14)
    assert dev.centre_of_mass[0] == pytest.approx(1.0 / 3.0, rel=1e-5)


positive = st.floats(0.05, 2.0)
length = st.floats(0.005, 0.5)
coord = st.floats(-0.3, 0.3)
com = st.tuples(coord, coord, coord)


@given(
    masses=st.tuples(positive, positive, positive, positive),
    size=st.tuples(length, length, length),
    cyl=st.lists(st.tuples(length, length), min_size=3, max_size=3),
    coms=st.tuples(com, com, com, com),
)
def test_assembly_matches_numpy_reference(masses, size, cyl, coms):
    base = Box(masses[0], size, coms[0])
    cylinders = [Cylinder(masses[k + 1], cyl[k][0], cyl[k][1], coms[k + 1]) for k in range(3)]
    dev = Device(base, *cylinders)
    axes = [ref.SLOT_AXIS[s] for s in ("rotor1", "rotor2", "hinge")]
    bodies = [(masses[0], ref.box_inertia(masses[0], size), coms[0])] + [
        (masses[k + 1], ref.cylinder_inertia(masses[k + 1], *cyl[k], axes[k]), coms[k + 1])
        for k in range(3)
    ]
    a, b, total, centre = ref.assemble(bodies)
    scale = np.abs(a).max()
    np.testing.assert_allclose(dev.A, a, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(dev.B, b, rtol=1e-14, atol=0)
    assert dev.mass == pytest.approx(total, rel=1e-14)
    np.testing.assert_allclose(dev.centre_of_mass, centre, rtol=0, atol=1e-14)


def test_inertia_bodies_reproduce_shapes(laptop):
    bodies = laptop_bodies()
    as_inertia = {
        "base": Inertia(0.8, ref.box_inertia(0.8, (0.32, 0.22, 0.012)), (0.16, 0.0, 0.0)),
        "rotor1": Inertia(0.2, ref.cylinder_inertia(0.2, 0.12, 0.006, 0), (0.16, 0.0, 0.0)),
        "rotor2": Inertia(0.1, ref.cylinder_inertia(0.1, 0.012, 0.06, 2), (0.0, 0.0, 0.0)),
        "hinge": Inertia(0.3, ref.cylinder_inertia(0.3, 0.22, 0.006, 1), (0.0, -0.05, 0.0)),
    }
    for slot in bodies:
        mixed = dict(bodies, **{slot: as_inertia[slot]})
        np.testing.assert_allclose(Device(**mixed).A, laptop.A, rtol=1e-14, atol=1e-18)
    dev = Device(**as_inertia)
    np.testing.assert_allclose(dev.A, laptop.A, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(dev.B, laptop.B, rtol=1e-14, atol=0)
    assert isinstance(dev.hinge, Inertia)
    np.testing.assert_array_equal(dev.hinge.tensor, as_inertia["hinge"].tensor)


def test_body_accessors(laptop):
    assert laptop.base == Box(0.8, (0.32, 0.22, 0.012), (0.16, 0.0, 0.0))
    assert laptop.rotor2 == Cylinder(0.1, 0.012, 0.06, (0.0, 0.0, 0.0))
    hinge = laptop.hinge
    assert (hinge.mass, hinge.length, hinge.radius, hinge.com) == (0.3, 0.22, 0.006, (0, -0.05, 0))
    assert laptop.base.size == (0.32, 0.22, 0.012)
    assert Box(1.0, (1, 2, 3)).com == (0.0, 0.0, 0.0)
    assert Box(1.0, (1, 2, 3)) != Box(1.0, (1, 2, 3.5))


def test_accessor_arrays_are_copies(laptop):
    a = laptop.A
    a[0, 0] = 99.0
    assert laptop.A[0, 0] != 99.0


def _replace(slot, body):
    return dict(laptop_bodies(), **{slot: body})


INVALID_DEVICES = {
    "rotor1 box not axisymmetric about x0": _replace(
        "rotor1", Box(0.2, (0.12, 0.01, 0.02), (0.16, 0, 0))
    ),
    "rotor2 inertia tilted": _replace(
        "rotor2", Inertia(0.1, [[1e-4, 1e-5, 0], [1e-5, 1e-4, 0], [0, 0, 1.8e-4]])
    ),
    "hinge inertia not axisymmetric about y0": _replace(
        "hinge", Inertia(0.3, np.diag([1e-3, 5.4e-6, 1.002e-3]))
    ),
    "tensor not symmetric": _replace(
        "base", Inertia(0.8, [[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 2e-3]])
    ),
    "tensor not positive definite": _replace("base", Inertia(0.8, np.diag([1e-3, -1e-3, 1e-3]))),
    "triangle inequality": _replace("base", Inertia(0.8, np.diag([1e-3, 1e-3, 3e-3]))),
}


@pytest.mark.parametrize("bodies", INVALID_DEVICES.values(), ids=INVALID_DEVICES.keys())
def test_invalid_devices_raise_parameter_error(bodies):
    with pytest.raises(ParameterError) as info:
        Device(**bodies)
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, flatfall.FlatfallError)


def test_invalid_device_message_names_the_slot():
    with pytest.raises(ParameterError, match="rotor1"):
        Device(**INVALID_DEVICES["rotor1 box not axisymmetric about x0"])
    with pytest.raises(ParameterError, match="hinge"):
        Device(**INVALID_DEVICES["hinge inertia not axisymmetric about y0"])


@pytest.mark.parametrize(
    "make",
    [
        lambda: Box(0.0, (1, 1, 1)),
        lambda: Box(-1.0, (1, 1, 1)),
        lambda: Box(1.0, (1, 0, 1)),
        lambda: Box(1.0, (1, 1, 1), (0, math.nan, 0)),
        lambda: Box(math.inf, (1, 1, 1)),
        lambda: Cylinder(1.0, -0.1, 0.1),
        lambda: Cylinder(1.0, 0.1, 0.0),
        lambda: Cylinder(math.nan, 0.1, 0.1),
        lambda: Inertia(1.0, np.full((3, 3), math.inf)),
        lambda: Inertia(0.0, np.eye(3)),
    ],
)
def test_invalid_bodies_raise_parameter_error(make):
    with pytest.raises(ParameterError):
        make()


@pytest.mark.parametrize(
    "bad", [lambda: Box(1.0, (1, 1)), lambda: Inertia(1.0, np.eye(2)), lambda: Box(1.0, "abc")]
)
def test_malformed_body_arguments_raise(bad):
    with pytest.raises((TypeError, ValueError)):
        bad()


def test_wrong_body_type_raises_type_error():
    with pytest.raises(TypeError, match="hinge"):
        Device(**_replace("hinge", (0.3, 0.22, 0.006)))


def test_pickle_round_trip(laptop):
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        clone = pickle.loads(pickle.dumps(laptop, protocol=protocol))
        assert clone == laptop
        assert type(clone) is Device
        np.testing.assert_array_equal(clone.A, laptop.A)
    dev = Device(**_replace("rotor2", Inertia(0.1, np.diag([1e-4, 1e-4, 1.8e-4]))))
    assert pickle.loads(pickle.dumps(dev)) == dev
    assert copy.deepcopy(dev) == dev
    for body in (*laptop_bodies().values(), Inertia(1.0, np.eye(3), (1, 2, 3))):
        assert pickle.loads(pickle.dumps(body)) == body


def test_repr_evaluates_back(laptop):
    namespace = {"Device": Device, "Box": Box, "Cylinder": Cylinder, "Inertia": Inertia}
    assert eval(repr(laptop), namespace) == laptop
    body = Inertia(1.0, np.diag([1.0, 2.0, 2.5]), (0.1, 0.2, 0.3))
    assert eval(repr(body), namespace) == body
    assert repr(laptop).startswith("Device(base=Box(mass=0.8, size=(0.32, 0.22, 0.012)")
    # Motor limits are part of the device: its repr keeps them (it used to drop them).
    motors = laptop.with_actuators(max_speed=[6000.0, None, 100.0], max_torque=[None, 0.01, None])
    again = eval(repr(motors), namespace)
    assert again == motors and again.max_speed == [6000.0, None, 100.0]
    assert ".with_actuators(" not in repr(laptop)
    limits = [
        flatfall.Limits(rotor_speed=(1.0, None), hinge_accel=3.0, euler_margin=0.1),
        flatfall.Limits(theta3=(-0.5, 2.0), rotor_accel=5.0, flat_margin=1e-3),
        flatfall.Limits(),
    ]
    for lim in limits:
        assert "Some(" not in repr(lim)
        assert eval(repr(lim), {"Limits": flatfall.Limits}) == lim


def test_exception_hierarchy():
    assert issubclass(flatfall.SingularityError, flatfall.FlatfallError)
    assert issubclass(flatfall.InfeasibleError, flatfall.FlatfallError)
    assert issubclass(flatfall.ParameterError, flatfall.FlatfallError)
    assert issubclass(flatfall.ParameterError, ValueError)
    assert not issubclass(flatfall.SingularityError, ValueError)
    for cls in (flatfall.FlatfallError, flatfall.SingularityError, flatfall.ParameterError):
        assert cls.__module__ == "flatfall"


def test_every_public_name_has_a_docstring():
    missing = []
    for name in flatfall.__all__:
        obj = getattr(flatfall, name)
        if isinstance(obj, (str, float)):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if isinstance(obj, type) and not issubclass(obj, BaseException):
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if not (getattr(member, "__doc__", None) or "").strip():
                    missing.append(f"{name}.{attr}")
    assert missing == []


def test_a_device_given_as_k_plans_pickles_and_reprs(laptop):
    k0 = laptop.K
    k = k0 * (1.0 + 0.05 * np.sin(np.arange(9.0)).reshape(3, 3))
    model = laptop.with_kinematics(k)
    np.testing.assert_allclose(model.K, k, rtol=1e-13, atol=1e-13 * np.abs(k).max())
    np.testing.assert_array_equal(model.A, laptop.A)
    assert model != laptop and model.mass == laptop.mass
    # H = A w0 + B rates = 0 with w0 = -K rates (eq. 5).
    rates = np.array([150.0, -60.0, 2.0])
    h = model.A @ (-model.K @ rates) + model.B @ rates
    assert np.abs(h).max() <= 1e-12 * np.abs(model.B @ rates).max()
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        clone = pickle.loads(pickle.dumps(model, protocol=protocol))
        assert clone == model
        np.testing.assert_array_equal(clone.B, model.B)
    assert pickle.loads(pickle.dumps(laptop)) == laptop
    namespace = {"Device": Device, "Box": Box, "Cylinder": Cylinder, "Inertia": Inertia}
    again = eval(repr(model), namespace)
    np.testing.assert_allclose(again.K, model.K, rtol=1e-14, atol=1e-14 * np.abs(k).max())
    assert ".with_kinematics(" not in repr(laptop)
    # The planner takes it like any device.
    p = flatfall.plan(model, flatfall.Maneuver.paper_reversed())
    assert p.device == model and pickle.loads(pickle.dumps(p)).device == model


def test_a_singular_or_malformed_k_is_refused(laptop):
    k = laptop.K.copy()
    k[:, 2] = 2.0 * k[:, 0]
    with pytest.raises(flatfall.ParameterError, match="invertible"):
        laptop.with_kinematics(k)
    # Invertible, but with the rotors' momenta against their axes (negative inertias).
    with pytest.raises(flatfall.ParameterError, match=r"rotor 1's axial inertia.*positive"):
        laptop.with_kinematics(-laptop.K)
    k = laptop.K.copy()
    k[1, 2] = np.nan
    with pytest.raises(flatfall.ParameterError, match=r"K\[1, 2\]"):
        laptop.with_kinematics(k)
    with pytest.raises(flatfall.ParameterError, match=r"shape \(3, 3\)"):
        laptop.with_kinematics(np.eye(2))
    # Invertibility does not depend on K's size (det K of 1e200 * I overflowed and was read
    # as zero); a K beyond 1e+-100 is refused as such.
    np.testing.assert_allclose(laptop.with_kinematics(1e50 * laptop.K).K, 1e50 * laptop.K)
    for scale in (1e200, 1e-200):
        with pytest.raises(flatfall.ParameterError, match=r"largest \|entry\| of K .* 1e100"):
            laptop.with_kinematics(scale * np.eye(3))
