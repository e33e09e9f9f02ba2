"""The catalogue of bad inputs (issue 6, item 1): every public entry point, every kind of bad
value. Each case asserts the exact error class and that the message names the condition and
the offending number; none may be a PanicException (a BaseException), a hang or a silent NaN.

Areas: bodies and devices, Device methods, Maneuver, Limits, planner options, the planner's
pre-check, Plan.sample, simulate (arguments and diverging runs), scenario files and the CLI.
"""

import functools
import math
import pathlib
import re
import socket
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest

import flatfall
from flatfall import (
    Box,
    ConvergenceError,
    Cylinder,
    Device,
    FlatfallError,
    FlatfallWarning,
    Inertia,
    InfeasibleError,
    Limits,
    Maneuver,
    ParameterError,
    SimulationStoppedError,
    SingularityError,
    cli,
    scenario,
)

NAN, INF = math.nan, math.inf
DEV = Device.paper_laptop()
M = Maneuver.paper_reversed()
KW = dict(start=M.start, end=M.end, start_rates=M.start_rates, end_rates=M.end_rates)
LAPTOP = dict(
    base=Box(0.8, (0.32, 0.22, 0.012), (0.16, 0, 0)),
    rotor1=Cylinder(0.2, 0.12, 0.006, (0.16, 0, 0)),
    rotor2=Cylinder(0.1, 0.012, 0.06),
    hinge=Cylinder(0.3, 0.22, 0.006, (0, -0.05, 0)),
)
U = (-0.01, 0.02, 0.003)


def text(err: BaseException) -> str:
    """The message and pyo3's notes (which name the argument of a failed conversion)."""
    return " ".join([str(err), *getattr(err, "__notes__", [])])


def expect(exc, pattern, fn, *args, **kwargs):
    with pytest.raises(BaseException) as info:
        fn(*args, **kwargs)
    err = info.value
    assert type(err).__name__ != "PanicException", f"panic: {err}"
    assert isinstance(err, exc), f"{type(err).__name__}: {err}"
    assert re.search(pattern, text(err)), text(err)
    return err


def device(**bodies):
    return Device(**{**LAPTOP, **bodies})


def d_zero_phi(dev=DEV):
    a = dev.A @ dev.n
    return math.atan2(a[0], a[1])


@functools.cache
def short_plan():
    """A quick plan for the sample / simulate cases."""
    return flatfall.plan(DEV, M)


def maneuver(**changes):
    return Maneuver(**{**KW, "duration": 0.8, **changes})


P = ParameterError
T = TypeError

# --- bodies and devices --------------------------------------------------------------------

BODIES = [
    ("box mass nan", P, r"Box\.mass = NaN is not a finite", lambda: Box(NAN, (1, 1, 1))),
    ("box mass inf", P, r"Box\.mass = inf is not a finite", lambda: Box(INF, (1, 1, 1))),
    ("box mass -inf", P, r"Box\.mass = -inf is not a finite", lambda: Box(-INF, (1, 1, 1))),
    ("box mass zero", P, r"Box\.mass = 0\.0 must be positive", lambda: Box(0, (1, 1, 1))),
    ("box mass negative", P, r"Box\.mass = -2\.5 must be positive", lambda: Box(-2.5, (1, 1, 1))),
    ("box size zero", P, r"Box\.size\[1\] = 0\.0 must be positive", lambda: Box(1, (1, 0, 1))),
    ("box size negative", P, r"Box\.size\[0\] = -0\.1 must be", lambda: Box(1, (-0.1, 1, 1))),
    ("box size nan", P, r"Box\.size\[2\] = NaN", lambda: Box(1, (1, 1, NAN))),
    ("box com inf", P, r"Box\.com\[0\] = inf", lambda: Box(1, (1, 1, 1), (INF, 0, 0))),
    ("box size shape", P, r"Box\.size must have shape \(3,\).*got shape \(2,\)", lambda: Box(1, (1, 2))),
    ("box com shape", P, r"Box\.com must have shape \(3,\); got shape \(2, 3\)", lambda: Box(1, (1, 1, 1), np.zeros((2, 3)))),
    ("box size strings", T, r"Box\.size must be an array of real numbers.*dtype <U", lambda: Box(1, ("a", "b", "c"))),
    ("box size complex", T, r"Box\.size .*complex128", lambda: Box(1, np.ones(3, complex))),
    ("box size objects", T, r"Box\.size .*dtype object", lambda: Box(1, np.array([1, None, 2], dtype=object))),
    ("box size bools", T, r"Box\.size .*dtype bool", lambda: Box(1, np.array([True, True, True]))),
    ("box mass string", T, r"while processing 'mass'", lambda: Box("heavy", (1, 1, 1))),
    ("cylinder length zero", P, r"Cylinder\.length = 0\.0 must be positive", lambda: Cylinder(1, 0, 0.1)),
    ("cylinder radius negative", P, r"Cylinder\.radius = -0\.01 must be", lambda: Cylinder(1, 0.1, -0.01)),
    ("box mass a bool", P, r"Box\.mass = True must be a real number, not a bool", lambda: Box(True, (1, 1, 1))),
    ("cylinder radius a bool", P, r"Cylinder\.radius = True must be a real number, not a bool", lambda: Cylinder(1, 0.1, True)),
    ("inertia mass a bool", P, r"Inertia\.mass = False must be a real number, not a bool", lambda: Inertia(False, np.eye(3))),
    ("device limit a bool", P, r"max_speed\[2\] = True must be a real number, not a bool", lambda: Device(DEV.base, DEV.rotor1, DEV.rotor2, DEV.hinge, max_speed=(None, None, True))),
    ("cylinder mass nan", P, r"Cylinder\.mass = NaN", lambda: Cylinder(NAN, 0.1, 0.01)),
    ("cylinder com nan", P, r"Cylinder\.com\[1\] = NaN", lambda: Cylinder(1, 0.1, 0.01, (0, NAN, 0))),
    ("inertia mass zero", P, r"Inertia\.mass = 0\.0 must be positive", lambda: Inertia(0, np.eye(3))),
    ("inertia tensor nan", P, r"Inertia\.tensor\[1, 2\] = NaN", lambda: Inertia(1, [[1, 0, 0], [0, 1, NAN], [0, 0, 1]])),
    ("inertia tensor shape", P, r"Inertia\.tensor must have shape \(3, 3\); got shape \(2, 2\)", lambda: Inertia(1, np.eye(2))),
    ("inertia tensor ragged", P, r"Inertia\.tensor: cannot convert", lambda: Inertia(1, [[1, 0, 0], [0, 1], [0]])),
    ("inertia tensor strings", T, r"Inertia\.tensor must be an array of real numbers", lambda: Inertia(1, [["a"] * 3] * 3)),
    (
        "inertia not positive definite",
        P,
        r"invalid inertia of base: tensor must be positive definite .*value -1\.0+e0",
        lambda: device(base=Inertia(0.8, np.diag([1.0, -1.0, 1.0]))),
    ),
    (
        "inertia not symmetric",
        P,
        r"invalid inertia of base: tensor must be symmetric \(value 3\.3",
        lambda: device(base=Inertia(0.8, [[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]])),
    ),
    (
        "inertia breaks the triangle inequality",
        P,
        r"invalid inertia of base: principal moments break the triangle inequality .*value -",
        lambda: device(base=Inertia(0.8, np.diag([1e-3, 1e-3, 3e-3]))),
    ),
    (
        "inertia zero trace",
        P,
        r"invalid inertia of base: trace must be positive \(value 0\.0",
        lambda: device(base=Inertia(0.8, np.zeros((3, 3)))),
    ),
    (
        "rotor1 not axisymmetric",
        P,
        r"rotor1 spins about x0 but is not axisymmetric about it \(relative asymmetry 1\.667e-1\)",
        lambda: device(rotor1=Inertia(0.2, np.diag([1e-5, 2e-5, 3e-5]), (0.16, 0, 0))),
    ),
    (
        "rotor2 box not axisymmetric",
        P,
        r"rotor2 spins about z0 but is not axisymmetric .*asymmetry \d",
        lambda: device(rotor2=Box(0.1, (0.1, 0.05, 0.01))),
    ),
    (
        "hinge tensor with a product of inertia",
        P,
        r"hinge spins about y0 but is not axisymmetric .*asymmetry \d",
        lambda: device(hinge=Inertia(0.3, [[2e-3, 0, 1e-4], [0, 1.5e-3, 0], [1e-4, 0, 2e-3]])),
    ),
    (
        "masses out of range",
        P,
        r"device = .*A, A\^-1 or B\^-1 is not finite: masses or sizes out of range",
        lambda: Device(
            Box(1e-320, (0.32, 0.22, 0.012)),
            Cylinder(1e-320, 0.12, 0.006),
            Cylinder(1e-320, 0.012, 0.06),
            Cylinder(1e-320, 0.22, 0.006),
        ),
    ),
    ("body of the wrong type", T, r"base must be a flatfall\.Box, flatfall\.Cylinder or flatfall\.Inertia; got int", lambda: Device(1, *list(LAPTOP.values())[1:])),
]  # fmt: skip

# --- Device methods ------------------------------------------------------------------------

S = SingularityError
METHODS = [
    ("f at theta = +90 deg", S, r"singular set 'euler': cos\(theta\) = 6\.123e-17", lambda: DEV.f(math.pi / 2, 0.3)),
    ("f at theta = -90 deg", S, r"singular set 'euler': cos\(theta\) = 6\.123e-17", lambda: DEV.f(-math.pi / 2, 0.3)),
    ("rotor_speeds at theta = 90 deg", S, r"'euler'", lambda: DEV.rotor_speeds(math.pi / 2, 0.0, U)),
    ("f on D = 0", S, r"singular set 'input_transform': D\(theta, phi\)/\|A n\| = .*e-1[0-9]", lambda: DEV.f(0.0, d_zero_phi())),
    (
        "from_flat on f13_dot = 0",
        S,
        r"singular set 'flat_map': f13_dot/.* = 0\.000e0",
        lambda: DEV.from_flat((0.3, 0.2, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ),
    ("fbar theta nan", P, r"theta = NaN is not a finite number", lambda: DEV.fbar(NAN, 0.0)),
    ("D phi inf", P, r"phi = inf is not a finite number", lambda: DEV.D(0.1, INF)),
    ("margins phi_dot -inf", P, r"phi_dot = -inf is not a finite", lambda: DEV.margins(0.1, 0.2, 0.0, -INF)),
    ("decoupling theta3 nan", P, r"theta3 = NaN is not a finite", lambda: DEV.decoupling(0.1, 0.2, NAN, 0.01, 0.02)),
    ("rotor_speeds rates nan", P, r"rates\[1\] = NaN is not a finite", lambda: DEV.rotor_speeds(0.1, 0.2, (0, NAN, 0))),
    ("rotor_speeds rates shape", P, r"rates must have shape \(3,\); got shape \(2, 3\)", lambda: DEV.rotor_speeds(0.1, 0.2, np.zeros((2, 3)))),
    ("posture_rates strings", T, r"rotor_speeds must be an array of real numbers", lambda: DEV.posture_rates(0.1, 0.2, ["1", "2", "3"])),
    ("momentum shape", P, r"omega0 must have shape \(3,\)", lambda: DEV.momentum((1.0, 2.0), (0, 0, 0))),
    ("f theta string", T, r"while processing 'theta'", lambda: DEV.f("0.1", 0.0)),
    ("f theta complex", T, r"complex", lambda: DEV.f(0.1j, 0.0)),
    ("f theta a bool", P, r"theta = True must be a real number, not a bool", lambda: DEV.f(True, 0.0)),
    ("posture_rates phi a bool", P, r"phi = False must be a real number, not a bool", lambda: DEV.posture_rates(0.1, False, (0, 0, 0))),
    ("decoupling theta_dot a bool", P, r"theta_dot = True must be a real number, not a bool", lambda: DEV.decoupling(0.1, 0.2, 0.3, True, 0.0)),
    ("time_scaled a bool", P, r"duration = True must be a real number, not a bool", lambda: M.time_scaled(True)),
    (
        "rotor_speeds overflow",
        P,
        r"rotor speeds is not finite for inputs as large as 1\.000e308",
        lambda: DEV.rotor_speeds(0.3, 0.2, (1e308, 1e308, 0.0)),
    ),
    (
        "momentum overflow",
        P,
        r"momentum is not finite for inputs as large as 1\.000e200",
        lambda: Device(
            Box(1e300, (0.32, 0.22, 0.012), (0.16, 0, 0)),
            Cylinder(1e300, 0.12, 0.006, (0.16, 0, 0)),
            Cylinder(1e300, 0.012, 0.06),
            Cylinder(1e300, 0.22, 0.006, (0, -0.05, 0)),
        ).momentum((1e200, 0, 0), (0, 0, 0)),
    ),
    (
        "to_flat overflow",
        P,
        r"flat outputs is not finite for inputs as large as 1\.000e300",
        lambda: DEV.to_flat((0.0, 0.1, 0.1, 1e300), (1e300, 1e300, 1e300), (1e300, 1e300)),
    ),
    (
        "from_flat overflow",
        P,
        r"state from the flat outputs is not finite for inputs as large as 1\.000e300",
        lambda: DEV.from_flat((0.1, 0.1, 1e300), (1e300, 1e-300, 1e300), (1e300, 1e300, 1e300)),
    ),
    (
        "decoupling overflow",
        P,
        r"decoupling lambda is not finite for inputs as large as 1\.000e300",
        lambda: DEV.decoupling(0.1, 0.1, 1e300, 1e300, 1e300),
    ),
    ("to_flat posture shape", P, r"posture must have shape \(4,\) or \(N, 4\); got shape \(2, 2, 4\)", lambda: DEV.to_flat(np.zeros((2, 2, 4)), U, (0, 0))),
    ("to_flat batch mismatch", P, r"all 1-D or all 2-D .*posture \(5, 4\), rates \(3,\)", lambda: DEV.to_flat(np.zeros((5, 4)), U, np.zeros((5, 2)))),
    ("to_flat objects", T, r"posture must be an array of real numbers .*dtype object", lambda: DEV.to_flat(np.array([0, 0, 0, 0], dtype=object), U, (0, 0))),
    ("to_flat complex", T, r"posture .*complex128", lambda: DEV.to_flat(np.zeros(4, complex), U, (0, 0))),
    ("to_flat strings", T, r"posture .*dtype <U", lambda: DEV.to_flat("abcd", U, (0, 0))),
    ("to_flat nan in a batch", P, r"rates\[2, 1\] = inf", lambda: DEV.to_flat(np.zeros((3, 4)), np.array([U, U, (0, INF, 0)]), np.zeros((3, 2)))),
]  # fmt: skip

# --- Maneuver and Limits -------------------------------------------------------------------

MANEUVERS = [
    ("duration a numpy complex", T, r"got the complex", lambda: maneuver(duration=np.complex128(1.0))),
    ("duration a bool", P, r"duration = True must be a real number, not a bool", lambda: maneuver(duration=True)),
    ("drop_height a bool", P, r"drop_height = False must be a real number, not a bool", lambda: Maneuver(start=M.start, end=M.end, drop_height=False)),
    ("start holds a bool", P, r"start holds a bool \(True\) where a real number is meant", lambda: maneuver(start=(0.1, 0.0, True, 0.3))),
    ("duration nan", P, r"duration = NaN is not a finite", lambda: maneuver(duration=NAN)),
    ("duration inf", P, r"duration = inf is not a finite", lambda: maneuver(duration=INF)),
    ("duration zero", P, r"duration must be positive, got 0", lambda: maneuver(duration=0.0)),
    ("duration negative", P, r"duration must be positive, got -1", lambda: maneuver(duration=-1.0)),
    ("duration too short", P, r"duration must be in \[0\.001, 10000\.0\] s, got 1e-9", lambda: maneuver(duration=1e-9)),
    ("duration too long", P, r"duration must be in \[0\.001, 10000\.0\] s, got 100000\.0", lambda: maneuver(duration=1e5)),
    ("drop height zero", P, r"drop_height must be positive, got 0", lambda: Maneuver(**KW, drop_height=0.0)),
    ("drop height nan", P, r"drop_height = NaN", lambda: Maneuver(**KW, drop_height=NAN)),
    ("drop height tiny", P, r"drop_height = 1e-320 m falls for 4\.517e-161 s, and a maneuver lasts 0\.001 to 10000\.0 s: give a height in \[4\.905e-6", lambda: Maneuver(**KW, drop_height=1e-320)),
    ("duration and drop height", P, r"give exactly one of duration or drop_height", lambda: Maneuver(**KW, duration=0.8, drop_height=1.0)),
    ("neither duration nor drop height", P, r"give exactly one of duration or drop_height", lambda: Maneuver(**KW)),
    ("start nan", P, r"start\[2\] = NaN is not a finite", lambda: maneuver(start=(0.5, 0.3, NAN, 0.1))),
    ("end_rates inf", P, r"end_rates\[0\] = inf", lambda: maneuver(end_rates=(INF, 0, 0))),
    ("start_accels -inf", P, r"start_accels\[1\] = -inf", lambda: maneuver(start_accels=(0, -INF))),
    ("start shape", P, r"start must have shape \(4,\).*got shape \(3,\)", lambda: maneuver(start=(0.5, 0.3, 0.2))),
    ("end batch", P, r"end must have shape \(4,\); got shape \(2, 4\)", lambda: maneuver(end=np.zeros((2, 4)))),
    ("end_accels shape", P, r"end_accels must have shape \(2,\).*got shape \(3,\)", lambda: maneuver(end_accels=(0, 0, 0))),
    ("start_rates strings", T, r"start_rates must be an array of real numbers", lambda: maneuver(start_rates=("a", "b", "c"))),
    ("start angle beyond 1000 rad", P, r"start\[0\] = 10000\.0 rad is beyond \+-1000\.0 rad", lambda: maneuver(start=(1e4, 0.3, 0.3, 0.1))),
    ("end angle beyond 1000 rad", P, r"end\[3\] = -1e300 rad is beyond", lambda: maneuver(end=(0, 0, 0, -1e300))),
    ("time_scaled zero", P, r"duration must be positive and finite, got 0\.0", lambda: M.time_scaled(0.0)),
    ("time_scaled nan", P, r"duration = NaN", lambda: M.time_scaled(NAN)),
    ("with_duration negative", P, r"duration must be positive and finite, got -1\.0", lambda: M.with_duration(-1.0)),
    ("with_duration too short", P, r"duration must be in .*got 1e-5", lambda: M.with_duration(1e-5)),
]  # fmt: skip

LIMITS = [
    ("hinge_speed a numpy complex", T, r"expected a real number \(float or int\), got the complex", lambda: Limits(hinge_speed=np.complex128(3 + 1j))),
    ("theta3 holds a bool", P, r"theta3 holds a bool \(True\)", lambda: Limits(theta3=(0.0, True))),
    ("rotor_speed a bool", P, r"rotor_speed = True must be a real number, not a bool", lambda: Limits(rotor_speed=True)),
    ("rotor_speed holds a bool", P, r"rotor_speed\[0\] = True must be a real number, not a bool", lambda: Limits(rotor_speed=(True, None))),
    ("hinge_speed a bool", P, r"hinge_speed = True must be a real number, not a bool", lambda: Limits(hinge_speed=True)),
    ("euler_margin a bool", P, r"euler_margin = False must be a real number, not a bool", lambda: Limits(euler_margin=False)),
    ("an actuator limit a bool", P, r"max_torque\[1\] = False must be a real number, not a bool", lambda: DEV.with_actuators(max_torque=(None, False, 1.0))),
    ("actuator limits one number", P, r"max_speed must be three limits, for rotor 1, rotor 2 and the hinge \(None where there is none\), got 100", lambda: DEV.with_actuators(max_speed=100)),
    ("actuator limits two", P, r"max_accel must be three limits.*got \[1\.0, 2\.0\]", lambda: DEV.with_actuators(max_accel=[1.0, 2.0])),
    ("theta3 lo > hi", P, r"theta3 range must be finite with lo < hi, got \(1\.0, 0\.5\)", lambda: Limits(theta3=(1.0, 0.5))),
    ("theta3 lo = hi", P, r"lo < hi, got \(0\.5, 0\.5\)", lambda: Limits(theta3=(0.5, 0.5))),
    ("theta3 nan", P, r"theta3\[0\] = NaN is not a finite", lambda: Limits(theta3=(NAN, 1.0))),
    ("theta3 inf", P, r"theta3\[1\] = inf is not a finite", lambda: Limits(theta3=(0.0, INF))),
    ("theta3 beyond 1000 rad", P, r"theta3 range must lie within \+-1000\.0 rad, got \(-2000\.0, 0\.0\)", lambda: Limits(theta3=(-2000.0, 0.0))),
    ("theta3 three numbers", P, r"theta3 must have shape \(2,\).*got shape \(3,\)", lambda: Limits(theta3=(0, 1, 2))),
    ("rotor speed zero", P, r"rotor 1 speed limit must be positive and finite, got 0\.0", lambda: Limits(rotor_speed=0.0)),
    ("rotor speed negative", P, r"rotor 1 speed limit .*got -3\.0", lambda: Limits(rotor_speed=-3.0)),
    ("rotor speed nan", P, r"rotor 1 speed limit .*got NaN", lambda: Limits(rotor_speed=NAN)),
    ("rotor speed inf", P, r"rotor 1 speed limit .*got inf", lambda: Limits(rotor_speed=INF)),
    ("rotor 2 speed negative", P, r"rotor 2 speed limit .*got -1\.0", lambda: Limits(rotor_speed=(60.0, -1.0))),
    ("rotor speed three numbers", P, r"rotor_speed must have shape \(2,\)", lambda: Limits(rotor_speed=(1, 2, 3))),
    ("rotor speed string", T, r"rotor_speed must be an array of real numbers", lambda: Limits(rotor_speed="fast")),
    ("hinge speed zero", P, r"hinge speed limit must be positive and finite, got 0\.0", lambda: Limits(hinge_speed=0.0)),
    ("euler margin negative", P, r"euler_margin must be in \[0, pi/2\), got -0\.1", lambda: Limits(euler_margin=-0.1)),
    ("euler margin pi/2", P, r"euler_margin must be in \[0, pi/2\), got 1\.5707963267948966", lambda: Limits(euler_margin=math.pi / 2)),
    ("euler margin nan", P, r"euler_margin .*got NaN", lambda: Limits(euler_margin=NAN)),
    ("flat margin one", P, r"flat_margin must be in \[0\.001, 1\), got 1\.0", lambda: Limits(flat_margin=1.0)),
    ("flat margin zero", P, r"flat_margin .*got 0\.0: .*and 0 allows the singular set", lambda: Limits(flat_margin=0.0)),
    ("flat margin one", P, r"flat_margin must be in \[0\.001, 1\), got 1\.0: .*a fraction of 1 or more leaves no path", lambda: Limits(flat_margin=1.0)),
    ("flat margin negative", P, r"flat_margin .*got -0\.5", lambda: Limits(flat_margin=-0.5)),
]  # fmt: skip

# --- planner options and the pre-check -----------------------------------------------------

PLAN_OPTIONS = [
    ("family unknown", P, r"family must be 'angles', 'flat_outputs' or 'sphere', got \"splines\"", lambda: flatfall.plan(DEV, M, family="splines")),
    ("objective unknown", P, r"objective must be 'energy' or 'peak', got \"time\"", lambda: flatfall.plan(DEV, M, objective="time")),
    ("family None", T, r"while processing 'family'", lambda: flatfall.plan(DEV, M, family=None)),
    ("samples below the range", P, r"samples must be in 8\.\.=5000, got 7", lambda: flatfall.plan(DEV, M, samples=7)),
    ("samples above the range", P, r"samples must be in 8\.\.=5000, got 5001", lambda: flatfall.plan(DEV, M, samples=5001)),
    ("samples negative", P, r"samples = -1 must be a non-negative integer", lambda: flatfall.plan(DEV, M, samples=-1)),
    ("samples huge", P, r"samples = 1000000000000000000000000000000 is out of range", lambda: flatfall.plan(DEV, M, samples=10**30)),
    ("samples float", T, r"^samples must be an integer, got 1\.5 \(float\)$", lambda: flatfall.plan(DEV, M, samples=1.5)),
    ("samples a bool", P, r"samples = True must be a non-negative integer, not a bool", lambda: flatfall.plan(DEV, M, samples=True)),
    ("a float setting a bool", P, r"settings\.feas_tol = True must be a real number, not a bool", lambda: flatfall.PlannerSettings(feas_tol=True)),
    ("a count setting a bool", P, r"settings\.stall_iterations = False must be a non-negative integer, not a bool", lambda: flatfall.PlannerSettings(stall_iterations=False)),
    ("degree zero", P, r"degree must be in 1\.\.=10, got 0", lambda: flatfall.plan(DEV, M, degree=0)),
    ("degree eleven", P, r"degree must be in 1\.\.=10, got 11", lambda: flatfall.plan(DEV, M, degree=11)),
    ("windings five", P, r"windings must be in -3\.\.=3, got 5", lambda: flatfall.plan(DEV, M, family="sphere", windings=5)),
    ("windings huge", P, r"windings = \d+ is out of range", lambda: flatfall.plan(DEV, M, windings=2**70)),
    ("max_iterations zero", P, r"max_iterations must be in 1\.\.=10000, got 0", lambda: flatfall.plan(DEV, M, max_iterations=0)),
    ("max_iterations above the range", P, r"max_iterations must be in 1\.\.=10000, got 10001", lambda: flatfall.plan(DEV, M, max_iterations=10001)),
    ("max_iterations huge", P, r"max_iterations = 100000000000000000000 is out of range", lambda: flatfall.plan(DEV, M, max_iterations=10**20)),
    ("speed_limit_analysis degree", P, r"degree must be in 1\.\.=10, got 40", lambda: flatfall.speed_limit_analysis(DEV, M, Limits(rotor_speed=60.0), degree=40)),
    ("min_duration samples", P, r"samples = -5 must be a non-negative", lambda: flatfall.min_duration(DEV, M, Limits(rotor_speed=60.0), samples=-5)),
    ("warm start of the wrong type", T, r"while processing 'warm_start'", lambda: flatfall.plan(DEV, M, warm_start="x")),
    ("device of the wrong type", T, r"while processing 'device'", lambda: flatfall.plan("laptop", M)),
    ("limits of the wrong type", T, r"while processing 'limits'", lambda: flatfall.check(DEV, M, (0, 1))),
    ("min_duration without a limit", P, r"min_duration needs at least one speed limit", lambda: flatfall.min_duration(DEV, M, Limits())),
]  # fmt: skip

X = InfeasibleError
# The last two cases bind only plans kept regular for the flat inverse (the paper's PD).
FLAT = {"regularity": "flat_inverse"}
PRECHECK = [
    ("theta +90 deg at the start", X, r"theta \(the base's pitch\) at the start is 90\.0000 deg: .* need \|theta\| <= 85\.0000 deg .* tilt the start posture back by at least 5\.0000 deg", maneuver(start=(0.5, math.pi / 2, 0.3, 0.1)), {}),
    ("theta -90 deg at the end", X, r"theta \(the base's pitch\) at the end is -90\.0000 deg", maneuver(end=(0.0, -math.pi / 2, 0.0, 0.1)), {}),
    ("end posture on D = 0", X, r"the end posture \(theta = 0\.00 deg, phi = -?\d+\.\d\d deg\) lies on the singular set D = 0 of eq\. \(7\) \(D/\|A n\| = .*e-1\d\).* D = 0 at phi = ", maneuver(end=(0.0, 0.0, d_zero_phi(), 0.1)), {}),
    ("postures on both sides of D = 0", X, r"D\(theta, phi\)/\|A n\| is 0\.4229 at the start and -.* opposite sides of the singular set D = 0 .* At the start, at theta = 20\.0 deg, D = 0 at phi = .*the start's side is D > 0", maneuver(end=(0.0, 0.0, math.radians(-30), 0.1)), {}),
    ("Table I as printed: sign condition", X, r"sign condition violated: f13_dot = -1\.4180e-6 1/s at t0 and -2\.6625e-5 1/s at tf.* Fix: rates \(theta_dot, phi_dot\) along", Maneuver.paper_as_printed(), FLAT),
    ("zero rates at the start", X, r"f13_dot = 0 at the start: the start is at rest \(theta_dot = phi_dot = 0\).* replanning controller", maneuver(start_rates=(0.0, 0.0, 0.0)), FLAT),
    ("theta3 outside its range", X, r"theta3 \(the lid's hinge angle\) at the start is 114\.5916 deg, outside the allowed range \[0\.0000, 90\.0000\] deg \(Limits\.theta3\): lower it by at least 24\.5916 deg", maneuver(start=(0.5, 0.3, 0.3, 2.0)), {}),
    ("boundary rates that overflow", P, r"flat outputs is not finite for inputs as large as 1\.000e300", maneuver(start_rates=(-1e300, -1e300, 0.0), end_rates=(-1e300, -1e300, 0.0)), {}),
]  # fmt: skip

CONDITIONS = {
    "theta +90 deg at the start": "euler",
    "theta -90 deg at the end": "euler",
    "end posture on D = 0": "input_transform",
    "postures on both sides of D = 0": "input_transform",
    "Table I as printed: sign condition": "sign_condition",
    "zero rates at the start": "flat_map",
    "theta3 outside its range": "theta3_range",
}

# --- Plan.sample and simulate ----------------------------------------------------------------


def sample(t):
    return short_plan().sample(t)


def sim(**kwargs):
    return flatfall.simulate(DEV, short_plan(), **kwargs)


SAMPLES = [
    ("t nan", P, r"t\[0\] = NaN is not a finite", lambda: sample(NAN)),
    ("t inf in an array", P, r"t\[1\] = inf is not a finite", lambda: sample([0.0, INF])),
    ("t before the start", P, r"t\[0\] = -0\.1 is outside \[0, 0\.8\]", lambda: sample(-0.1)),
    ("t after the end", P, r"t\[2\] = 0\.9 is outside \[0, 0\.8\] s", lambda: sample([0.1, 0.2, 0.9])),
    ("t past the end by more than a float32's rounding", P, r"t\[0\] = 0\.8000002 is outside", lambda: sample(0.8000002)),
    ("t two-dimensional", P, r"t must be a number or a 1-D array; got shape \(2, 2\)", lambda: sample(np.zeros((2, 2)))),
    ("t string", T, r"t must be an array of real numbers .*dtype <U", lambda: sample("0.1")),
    ("t complex", T, r"t must be an array of real numbers .*complex128", lambda: sample(np.array([0.1j]))),
    ("t bool", P, r"t = True must be a real number, not a bool", lambda: sample(True)),
    ("t a bool among numbers", P, r"t holds a bool \(True\) where a real number is meant", lambda: sample([0.1, True])),
    ("t a bool array", T, r"t must be an array of real numbers .*dtype bool", lambda: sample(np.array([True]))),
    ("t objects", T, r"t .*dtype object", lambda: sample(np.array([0.1, None], dtype=object))),
]  # fmt: skip

SIMULATE = [
    ("dt a bool", P, r"dt = True must be a real number, not a bool", lambda: sim(dt=True)),
    ("kp a bool", P, r"kp = True must be a real number, not a bool", lambda: sim(kp=True)),
    ("replan_period a bool", P, r"replan_period = False must be a real number, not a bool", lambda: sim(controller="replan", replan_period=False)),
    ("replan t0 a bool", P, r"t0 = True must be a real number, not a bool", lambda: flatfall.replan(DEV, M, short_plan(), True)),
    ("replan over the whole fall", P, r"the maneuver's duration must be the time left, 0\.5\d* s .* got 0\.8 s", lambda: flatfall.replan(DEV, M, short_plan(), 0.3)),
    ("replan_theta3_margin over the range", P, r"replan_theta3_margin = 2\.0 rad \(114\.592 deg\) must be in \[0, 0\.392699\] rad", lambda: sim(controller="replan", replan_theta3_margin=2.0)),
    ("replan_theta3_margin negative", P, r"replan_theta3_margin = -0\.1 rad", lambda: sim(controller="replan", replan_theta3_margin=-0.1)),
    ("hinge resolution in degrees", P, r"hinge_resolution = 10\.0 rad lies beyond \+-3\.1416 rad and looks like degrees", lambda: sim(hinge_resolution=10.0)),
    ("release error in degrees", P, r"release_error\[0\] = 10\.0 rad .*looks like degrees", lambda: sim(controller="adaptive", release_error=10.0)),
    ("a gyro bias for the replanning loop", P, r"gyro_bias is one of the adaptive loop's sensors, which controller='replan' does not have .*pass controller='adaptive', or leave it at the default", lambda: sim(controller="replan", gyro_bias=0.5)),
    ("gyro sensors for the pd", P, r"gyro_noise, attitude, release_error are the adaptive loop's sensors, which controller='pd' does not have", lambda: sim(gyro_noise=1e-3, attitude="gyro", release_error=0.01)),
    ("dt nan", P, r"dt = NaN is not a finite", lambda: sim(dt=NAN)),
    ("dt inf", P, r"dt = inf is not a finite", lambda: sim(dt=INF)),
    ("dt zero", P, r"dt must be in \(0, duration = 0\.8\] s, got 0\.0", lambda: sim(dt=0.0)),
    ("dt negative", P, r"dt must be in .*got -0\.001", lambda: sim(dt=-1e-3)),
    ("dt longer than the plan", P, r"dt must be in \(0, duration = 0\.8\] s, got 1\.5", lambda: sim(dt=1.5)),
    ("dt tiny: more than 1e6 samples", P, r"dt = 1e-300 s makes 8\.000e299 samples of the 0\.8 s plan, more than the 1000000 a run may have: give dt >= 8\.000e-7 s", lambda: sim(dt=1e-300)),
    ("kp zero", P, r"kp = 0\.0: must be positive and finite", lambda: sim(kp=0.0)),
    ("kp negative", P, r"kp = -400\.0: must be positive", lambda: sim(kp=-400.0)),
    ("kp nan", P, r"kp = NaN is not a finite", lambda: sim(kp=NAN)),
    ("kp absurd", P, r"kp = 1e300: controller gain must be at most 1e9", lambda: sim(kp=1e300)),
    ("kv zero", P, r"kv = 0\.0: must be positive", lambda: sim(kv=0.0)),
    ("kv absurd", P, r"kv = 1e300: controller gain must be at most 1e9", lambda: sim(kv=1e300)),
    ("hinge rate limit zero", P, r"hinge_rate_limit = 0\.0: must be positive", lambda: sim(hinge_rate_limit=0.0)),
    ("hinge rate limit nan", P, r"hinge_rate_limit = NaN", lambda: sim(hinge_rate_limit=NAN)),
    ("initial error nan", P, r"initial_error\[0\] = NaN is not a finite", lambda: sim(initial_error=(NAN, 0, 0, 0))),
    ("initial error shape", P, r"initial_error must have shape \(4,\).*got shape \(3,\)", lambda: sim(initial_error=(0, 0, 0))),
    ("initial error beyond half a turn", P, r"initial_error\[1\] = 4\.0 rad is more than half a turn", lambda: sim(initial_error=(0, 4.0, 0, 0))),
    ("initial error strings", T, r"initial_error must be an array of real numbers", lambda: sim(initial_error="oops")),
    ("actuator lag negative", P, r"actuator_lag\[0\] = -1\.0 s must be finite and >= 0", lambda: sim(actuator_lag=-1.0)),
    ("hinge lag negative", P, r"actuator_lag\[2\] = -0\.001 s must be finite and >= 0", lambda: sim(actuator_lag=(0.0, 0.0, -1e-3))),
    ("actuator lag nan", P, r"actuator_lag = NaN", lambda: sim(actuator_lag=NAN)),
    ("actuator lag shape", P, r"actuator_lag must have shape \(3,\)", lambda: sim(actuator_lag=(0.01, 0.02))),
    ("actuator lag a bool", P, r"actuator_lag = True must be a real number, not a bool", lambda: sim(actuator_lag=True)),
    ("sensor noise a bool", P, r"sensor_noise = True must be a real number, not a bool", lambda: sim(sensor_noise=True)),
    ("actuator limit zero", P, r"actuator_limit\[0\] = 0\.0 rad/s must be positive and finite", lambda: sim(actuator_limit=0.0)),
    ("actuator limit inf", P, r"actuator_limit = inf", lambda: sim(actuator_limit=INF)),
    ("sensor noise negative", P, r"sensor_noise\[0\] = -1\.0 rad must be >= 0", lambda: sim(sensor_noise=-1.0)),
    ("sensor noise nan", P, r"sensor_noise = NaN", lambda: sim(sensor_noise=NAN)),
    ("sensor noise shape", P, r"sensor_noise must have shape \(4,\)", lambda: sim(sensor_noise=(0.1, 0.1, 0.1))),
    ("seed negative", P, r"seed = -1 must be an integer in \[0, 2\*\*64\)", lambda: sim(sensor_noise=1e-3, seed=-1)),
    ("seed a string", T, r"^seed must be an integer, got '7' \(str\)$", lambda: sim(sensor_noise=1e-3, seed="7")),
    ("seed too large", P, r"seed = 18446744073709551616 must be an integer", lambda: sim(sensor_noise=1e-3, seed=2**64)),
    ("seed a bool", P, r"seed = True must be an integer in \[0, 2\*\*64\), not a bool", lambda: sim(sensor_noise=1e-3, seed=True)),
    ("speed limits zero", P, r"speed_limit = 0\.0: must be positive", lambda: sim(speed_limits=0.0)),
    ("speed limits nan", P, r"speed_limits = NaN", lambda: sim(speed_limits=NAN)),
    ("substeps zero", P, r"substeps = 0\.0: must be in 1\.\.=1000", lambda: sim(substeps=0)),
    ("substeps too many", P, r"substeps = 1001\.0: must be in 1\.\.=1000", lambda: sim(substeps=1001)),
    ("substeps negative", P, r"substeps = -1 must be a non-negative integer", lambda: sim(substeps=-1)),
    ("controller unknown", P, r"controller must be 'pd', 'replan' or 'adaptive', got \"lqr\"", lambda: sim(controller="lqr")),
    ("replan period zero", P, r"replan period = 0\.0: must be positive and finite", lambda: sim(controller="replan", replan_period=0.0)),
    ("replan period nan", P, r"replan period = NaN", lambda: sim(controller="replan", replan_period=NAN)),
    ("replan period below dt", P, r"replan period = 1e-300: must be at least the controller's sample time", lambda: sim(controller="replan", replan_period=1e-300)),
    ("replan min_remaining zero", P, r"replan min_remaining = 0\.0: must be positive", lambda: sim(controller="replan", replan_min_remaining=0.0)),
    ("replan stop_fraction one", P, r"replan stop_fraction = 1\.0: must be in \[0, 1\)", lambda: sim(controller="replan", replan_stop_fraction=1.0)),
    ("plant of the wrong type", T, r"while processing 'plant'", lambda: sim(plant="laptop")),
]  # fmt: skip


def mc(**kwargs):
    return flatfall.monte_carlo(DEV, short_plan(), kwargs.pop("n", 2), **kwargs)


MONTE_CARLO = [
    ("dt a bool", P, r"dt must be a number, got True", lambda: mc(dt=True)),
    ("n zero", P, r"n \(the number of runs\) must be in \[1, 10000000\], got 0", lambda: mc(n=0)),
    ("n huge", P, r"n \(the number of runs\) must be in \[1, 10000000\], got 10{12}", lambda: mc(n=10**12)),
    ("n a float", P, r"n \(the number of runs\) must be an integer, got 2\.5", lambda: mc(n=2.5)),
    ("seed negative", P, r"seed must be in \[0, 18446744073709551615\], got -1", lambda: mc(seed=-1)),
    ("substeps negative", P, r"substeps must be in \[1, 1000\], got -1", lambda: mc(substeps=-1)),
    ("substeps huge", P, r"substeps must be in \[1, 1000\], got 10{30}", lambda: mc(substeps=10**30)),
    ("threads huge", P, r"threads must be in \[1, 4096\], got 10{30}", lambda: mc(threads=10**30)),
    ("keep_worst negative", P, r"keep_worst must be >= 0, got -1", lambda: mc(keep_worst=-1)),
    ("dt tiny: more than 1e6 samples", P, r"dt = 1e-300 gives 8e299 samples over 0\.8 s; a run has at most 1e6", lambda: mc(dt=1e-300)),
    ("dt longer than the plan", P, r"dt must be in \(0, duration = 0\.8\] s, got 2\.0", lambda: mc(dt=2.0)),
    ("kp absurd", P, r"kp must be in \(0, 1e9\], got 1e300", lambda: mc(kp=1e300)),
    ("controller unknown", P, r"controller must be one of 'pd', 'replan', 'adaptive', got 'lqr'", lambda: mc(controller="lqr")),
    ("tolerance zero", P, r"tolerance must be positive, got 0", lambda: mc(tolerance=0.0)),
    ("dispersion nan", P, r"dispersions\['com_m'\] must be finite, got nan", lambda: mc(dispersions={"com_m": NAN})),
    ("dispersion negative", P, r"mass_rel.* must be >= 0, got -0\.1", lambda: mc(dispersions={"mass_rel": -0.1})),
    ("dispersion unknown key", P, r"mass_kg", lambda: mc(dispersions={"mass_kg": 0.1})),
    ("lag range reversed", P, r"lo <= hi, got lo = 0\.01 > hi = 0\.001", lambda: mc(dispersions={"lag_s": (0.01, 0.001)})),
    ("executor of the wrong type", T, r"executor must be a concurrent\.futures\.Executor, got str", lambda: mc(executor="pool")),
    ("plan of the wrong type", T, r"plan must be a flatfall\.Plan, got str", lambda: flatfall.monte_carlo(DEV, "plan", 2)),
]  # fmt: skip


def cases(table):
    return [pytest.param(exc, pattern, fn, id=name) for name, exc, pattern, fn in table]


@pytest.mark.parametrize(
    "exc, pattern, fn",
    cases(BODIES + METHODS + MANEUVERS + LIMITS + PLAN_OPTIONS + SAMPLES + SIMULATE + MONTE_CARLO),
)
def test_bad_input_raises_a_typed_error_naming_it(exc, pattern, fn):
    err = expect(exc, pattern, fn)
    if exc is TypeError:
        assert not isinstance(err, FlatfallError)


@pytest.mark.parametrize(
    "name, exc, pattern, m, kw", [pytest.param(*case, id=case[0]) for case in PRECHECK]
)
def test_precheck_names_the_condition_and_numbers(name, exc, pattern, m, kw):
    for fn in (flatfall.check, flatfall.plan):
        err = expect(exc, pattern, lambda fn=fn: fn(DEV, m, **kw))
        if exc is InfeasibleError:
            assert err.condition == CONDITIONS[name]
            # The figures are the maneuver's own numbers at the end they name (radians).
            fig = err.figures
            assert isinstance(fig, dict) and fig, name
            if "end" in fig:
                q = m.start if fig["end"] == "start" else m.end
                for k, i in (("theta", 1), ("phi", 2), ("theta3", 3)):
                    if k in fig:
                        assert fig[k] == q[i], (name, k)


def test_the_sign_condition_binds_only_the_flat_inverse():
    # Rest ends and Table I as printed plan by default (D of one sign); the check says which
    # regularity a plan keeps and why the paper's PD could not fly it.
    for m in (Maneuver.paper_as_printed(), maneuver(start_rates=(0.0, 0.0, 0.0))):
        pre = flatfall.check(DEV, m)
        assert pre.regularity == "d_sign"
        assert "f13_dot" in pre.flat_inverse
    assert flatfall.check(DEV, M).flat_inverse is None


def test_ints_are_numbers():
    assert Box(1, np.array([1, 2, 3]), [0, 0, 0]) == Box(1.0, (1.0, 2.0, 3.0))
    assert Inertia(2, np.eye(3, dtype=np.int64)).tensor.dtype == np.float64
    a = DEV.to_flat(np.array([0, 0, 0, 0]), np.array([1, 1, 1]), np.array([0, 0]))
    b = DEV.to_flat((0.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, 0.0))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert DEV.f(np.int32(0), 0) == DEV.f(0.0, 0.0)
    assert maneuver(duration=1, start=(0, 0, 0, 0), end=np.array([0, 0, 0, 1])).end[3] == 1.0
    assert Limits(theta3=np.array([0, 1]), rotor_speed=np.array([60, 80])).rotor_speed == (60, 80)
    np.testing.assert_array_equal(sample(np.array([0, 0])).t, [0.0, 0.0])
    assert flatfall.plan(DEV, M, samples=np.int64(40), degree=np.int8(4)).report.degree >= 4


def test_huge_rates_keep_the_flat_margin():
    # Overflow in |grad f13| |(theta_dot, phi_dot)| used to report f13_dot = 0 here.
    small = DEV.margins(0.3, 0.2, 1.0, -2.0)
    huge = DEV.margins(0.3, 0.2, 1e300, -2e300)
    assert huge["f13_dot"] == pytest.approx(small["f13_dot"], rel=1e-12)
    assert abs(huge["f13_dot"]) > 0.5


def test_an_iterate_gone_astray_is_reported_in_exponent_form():
    # Accelerations of 1e300 at the start send the iterates to |theta| ~ 1e299 deg: the
    # message gives the figure as 3.0e299, not in 300 digits.
    r = math.radians
    m = Maneuver(start=(r(25), r(-20), r(15), r(30)), end=(0, 0, 0, r(15)), drop_height=1.5,
                 start_accels=(1e300, 0.0))  # fmt: skip
    err = expect(FlatfallError, r"\|theta\| = \d\.\d{3}e\d+ deg at t = ", flatfall.plan, DEV, m)
    assert not re.search(r"\d{20}", text(err)), text(err)


def test_singular_errors_carry_the_set():
    err = expect(SingularityError, "euler", DEV.f, math.pi / 2, 0.0)
    assert err.set == "euler" and not isinstance(err, ValueError)
    err = expect(SingularityError, "input_transform", DEV.f, 0.0, d_zero_phi())
    assert err.set == "input_transform"


def test_panic_guard_turns_a_panic_into_flatfall_error():
    err = expect(FlatfallError, r"internal error in flatfall\._panic_guard_check: deliberate panic",
                 flatfall._core._panic_guard_check)  # fmt: skip
    assert type(err) is FlatfallError


# --- runs that must stop with a reason instead of returning NaN ------------------------------


def all_finite(run):
    arrays = {k: v for k, v in run.to_dict().items() if isinstance(v, np.ndarray)}
    assert arrays, "simulate returns arrays"
    bad = [k for k, v in arrays.items() if not np.isfinite(v).all()]
    assert not bad, f"non-finite arrays: {bad}"
    s = run.summary
    for key in ("final_error", "final_flat_error", "peak_speeds", "theta3_range"):
        assert np.isfinite(getattr(s, key)).all(), (key, getattr(s, key))


@pytest.mark.parametrize(
    "kwargs, reason",
    [
        pytest.param(dict(kp=1e9), r"diverged: base rotation in one plant step", id="kp 1e9"),
        pytest.param(dict(kv=1e9), r"diverged: base rotation in one plant step", id="kv 1e9"),
        pytest.param(dict(sensor_noise=1.0), r"diverged", id="sensor noise 1 rad"),
        # One sample for the whole fall: the hinge turns by radians in one step.
        pytest.param(dict(controller="replan", dt=0.8), r"diverged: lid rotation in one plant step", id="dt = the fall"),
    ],
)  # fmt: skip
def test_a_diverging_run_stops_with_a_reason_and_finite_arrays(kwargs, reason):
    with pytest.raises(SimulationStoppedError) as info:
        sim(**kwargs)
    err = info.value
    assert re.search(r"stopped at t = \d\.\d{4} s", str(err)), str(err)
    assert err.condition in ("diverged", "crossed") and re.search(reason, err.cause)
    run = err.result
    all_finite(run)
    t_stop, why = run.summary.stopped
    assert t_stop == err.t and why == err.cause
    assert re.search(reason, why), why
    assert re.search(r"-?\d\.\d{3}e-?\d+", why), why  # the offending number
    assert run.t[-1] <= t_stop < short_plan().duration
    # Asked for the partial records: the same, with a warning that says when and why.
    with pytest.warns(FlatfallWarning, match=r"stopped at t = "):
        partial = sim(partial=True, **kwargs)
    np.testing.assert_array_equal(partial.posture, run.posture)


@pytest.mark.parametrize("theta0_deg", [90.0, 95.0, -90.0])
def test_an_initial_error_that_puts_theta_at_90_deg_or_past_is_refused_naming_it(theta0_deg):
    start = short_plan().maneuver.start[1]
    error = math.radians(theta0_deg) - start
    expect(ParameterError, rf"initial_error\[1\] = .* puts the release at theta = {theta0_deg:.3f} "
           rf"deg \(the plan starts at {math.degrees(start):.3f} deg\).*below 90 deg",
           sim, controller="replan", initial_error=(0, error, 0, 0))  # fmt: skip


def test_a_lag_far_beyond_the_step_moves_the_lid_as_its_speeds_do():
    run = sim(controller="replan", actuator_lag=1e9)
    step = np.abs(np.diff(run.posture[:, 3]))
    # The lid's travel per sample is bounded by its fastest speed over that sample.
    bound = np.maximum(np.abs(run.rotor_speeds[1:, 2]), np.abs(run.rotor_speeds[:-1, 2]))
    assert (step <= bound * np.diff(run.t) * (1 + 1e-9) + 1e-15).all()


def test_absurd_sensor_noise_fails_at_the_first_sample():
    # The first measurement is off by ~1e300 rad: the command it gives overflows the momentum.
    expect(ParameterError, r"momentum is not finite for inputs as large as \d\.\d{3}e30\d",
           sim, sensor_noise=1e300)  # fmt: skip


def test_flying_a_plan_with_another_device_as_the_model_warns():
    other = device(base=Box(0.9, (0.32, 0.22, 0.012), (0.16, 0, 0)))
    plan = short_plan()
    pattern = r"device is not the device the plan was planned for: its K = A\^-1 B differs from the plan's by \d+\.\d{3} %"
    with pytest.warns(FlatfallWarning, match=pattern):
        flatfall.simulate(other, plan)
    with pytest.warns(FlatfallWarning, match=pattern):
        flatfall.monte_carlo(other, plan, 2)
    # The plan's device with other actuator limits is the same model: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        flatfall.simulate(DEV.with_actuators(max_speed=(1e4, None, None)), plan)
        flatfall.simulate(DEV, plan, plant=other)


@pytest.mark.parametrize("controller", ["pd", "replan"])
@pytest.mark.parametrize(
    "bodies",
    [
        pytest.param(dict(rotor2=Cylinder(0.1, 0.012, 0.18)), id="rotor2 radius x3"),
        pytest.param(
            dict(rotor1=Cylinder(0.2, 0.12, 0.0006, (0.16, 0, 0))), id="rotor1 radius /10"
        ),
        pytest.param(dict(base=Box(8.0, (0.32, 0.22, 0.012), (0.16, 0, 0))), id="base mass x10"),
    ],
)
def test_plant_mismatch_never_returns_nan(bodies, controller):
    # Gross mismatches: with replanning, the first two diverge; with the paper's PD they land
    # far off. Either way every number returned is finite and a stop has a reason.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlatfallWarning)
        run = sim(plant=device(**bodies), controller=controller, partial=True)
    all_finite(run)
    stopped = run.summary.stopped
    if stopped is not None:
        assert re.search(r"diverged|crossed|singular", stopped[1]), stopped


def test_a_diverging_mismatch_is_reported():
    # Rotor 2's radius x6 in the plant: the replanned commands spin the base faster than RK4
    # can follow. x3 and x4 sit at the edge: depending on the replans (a plan that moves by
    # the planner's tolerance changes them) they diverge or land far off; x5 to x10 diverge
    # with either controller.
    with pytest.raises(SimulationStoppedError) as info:
        sim(plant=device(rotor2=Cylinder(0.1, 0.012, 0.36)), controller="replan")
    assert info.value.condition == "diverged"
    run = info.value.result
    all_finite(run)
    assert run.summary.stopped is not None
    assert "diverged" in run.summary.stopped[1]


def test_planner_failures_are_typed():
    # An absurd start acceleration: the optimiser cannot converge and says so with numbers.
    err = expect(ConvergenceError, r"did not converge .*violation \d", flatfall.plan, DEV,
                 maneuver(start_accels=(1e300, 1e300)), max_iterations=5)  # fmt: skip
    assert err.iterations >= 5 and math.isfinite(err.violation) and err.constraint == "flat_sign"
    # Stopped early with a constraint violated: the error names it, its time and its value.
    err = expect(ConvergenceError, r"the worst: f13_dot = \S+ 1/s at t = 0\.\d{3} s, \d+ % of",
                 flatfall.plan, DEV, flatfall.Maneuver.paper_reversed(), max_iterations=3)  # fmt: skip
    assert err.violation > 0 and err.constraint == "flat_margin"
    assert "with Limits.flat_margin = 0.05 (a fifth)" in str(err)
    # What the planner tried after the stop, as data, each also in the message.
    names = [name for name, _ in err.attempts]
    assert names == ["richer_degree", "relaxed_margin", "d_sign"], err.attempts
    assert all(text in str(err) for _, text in err.attempts)


# --- scenario files and the CLI --------------------------------------------------------------

BASE = """\
name = "demo"

[device]
preset = "paper_laptop"

[maneuver]
duration_s = 0.8
start_deg = [30.0, 20.0, 20.0, 5.0]
end_deg = [0.0, 0.0, 0.0, 10.0]
start_rates_deg_s = [-0.0573, -0.0573, -0.0573]
end_rates_deg_s = [-0.0573, -0.0573, -0.0573]

[limits]
theta3_deg = [0.0, 90.0]

[planner]
samples = 100

[simulation]
controllers = ["pd"]
dt_s = 0.001
"""

BODIES_TOML = """\
[device.base]
shape = "box"
mass_kg = 0.8
size_m = [0.32, 0.22, 0.012]
com_m = [0.16, 0.0, 0.0]

[device.rotor1]
shape = "cylinder"
mass_kg = 0.2
length_m = 0.12
radius_m = 0.006
com_m = [0.16, 0.0, 0.0]

[device.rotor2]
shape = "cylinder"
mass_kg = 0.1
length_m = 0.012
radius_m = 0.06
com_m = [0.0, 0.0, 0.0]

[device.hinge]
shape = "cylinder"
mass_kg = 0.3
length_m = 0.22
radius_m = 0.006
com_m = [0.0, -0.05, 0.0]
"""


def with_bodies(text: str) -> str:
    return text.replace('[device]\npreset = "paper_laptop"\n', BODIES_TOML)


def sub(old: str, new: str, text: str = BASE) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def line(text: str, fragment: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if fragment in ln)


def body_line(text: str, table: str, key: str) -> int:
    head = line(text, f"[{table}]")
    lines = text.splitlines()
    return next(i for i in range(head, len(lines) + 1) if lines[i - 1].startswith(key))


BODY_TEXT = with_bodies(BASE)


def actuator(slot: str, body: str) -> str:
    """BASE with the table [device.actuators.SLOT] holding `body`."""
    return sub("[maneuver]", f"[device.actuators.{slot}]\n{body}\n\n[maneuver]")


def actuator_case(name: str, slot: str, leaf: str, value: str, pattern: str) -> tuple:
    text = actuator(slot, f"{leaf} = {value}")
    key = f"device.actuators.{slot}"
    return (name, text, f"{key}.{leaf}", body_line(text, key, leaf), pattern)


BOX_WITH_RADIUS = sub(
    "size_m = [0.32, 0.22, 0.012]", "size_m = [0.32, 0.22, 0.012]\nradius_m = 0.1", BODY_TEXT
)
ROTOR_WITH_SIZE = sub("radius_m = 0.006", "radius_m = 0.006\nsize_m = [0.1, 0.1, 0.1]", BODY_TEXT)
SCENARIOS = [
    # (id, text, key, line, message)
    ("malformed TOML", sub("[device]", "[device"), None, 3, r"not valid TOML: .*line 3"),
    ("unknown top-level key", "colour = 'red'\n" + BASE, "colour", 1, r"unknown key; allowed:"),
    ("unknown key in a table", sub("theta3_deg", "theta3_rad = [0, 1]\ntheta3_deg"), "limits.theta3_rad", line(BASE, "theta3_deg"), r"unknown key \(angles in scenario files are in degrees"),
    ("wrong type: string duration", sub("duration_s = 0.8", 'duration_s = "fast"'), "maneuver.duration_s", line(BASE, "duration_s"), r"must be a number, got 'fast'"),
    ("wrong type: bool duration", sub("duration_s = 0.8", "duration_s = true"), "maneuver.duration_s", line(BASE, "duration_s"), r"must be a number, got True"),
    ("nan duration", sub("duration_s = 0.8", "duration_s = nan"), "maneuver.duration_s", line(BASE, "duration_s"), r"must be finite, got nan"),
    ("negative duration", sub("duration_s = 0.8", "duration_s = -1.0"), "maneuver.duration_s", line(BASE, "duration_s"), r"must be positive, got -1\.0"),
    ("duration too short", sub("duration_s = 0.8", "duration_s = 1e-6"), "maneuver.duration_s", line(BASE, "duration_s"), r"duration must be in \[0\.001, 10000\.0\] s, got 1e-6"),
    ("a drop too high", sub("duration_s = 0.8", "drop_height_m = 1e12"), "maneuver.drop_height_m", line(BASE, "duration_s"), r"drop_height = 1e12 m falls for 4\.515e5 s, and a maneuver lasts 0\.001 to 10000\.0 s: give a height in \[4\.905e-6, 4\.905e8\] m"),
    ("a negative speed limit", sub("theta3_deg = [0.0, 90.0]", "theta3_deg = [0.0, 90.0]\nhinge_speed_rad_s = 3.0\nrotor_speed_rad_s = -5.0"), "limits.rotor_speed_rad_s", line(BASE, "theta3_deg") + 2, r"-5"),
    ("missing maneuver table", BASE.split("[maneuver]")[0], "maneuver", None, r"the table \[maneuver\] is missing"),
    ("missing device table", BASE.replace('[device]\npreset = "paper_laptop"\n', ""), "device", None, r"the table \[device\] is missing"),
    ("device not a table", "device = 3\n" + BASE.replace('[device]\npreset = "paper_laptop"\n', ""), "device", 1, r"must be a table"),
    ("short posture list", sub("start_deg = [30.0, 20.0, 20.0, 5.0]", "start_deg = [30.0, 20.0, 20.0]"), "maneuver.start_deg", line(BASE, "start_deg"), r"must be a list of 4 numbers, got \[30\.0, 20\.0, 20\.0\]"),
    ("string in a posture list", sub("end_deg = [0.0, 0.0, 0.0, 10.0]", 'end_deg = [0.0, "x", 0.0, 10.0]'), "maneuver.end_deg", line(BASE, "end_deg"), r"must hold finite numbers, got 'x'"),
    ("theta3 limits reversed", sub("theta3_deg = [0.0, 90.0]", "theta3_deg = [90.0, 0.0]"), "limits.theta3_deg", line(BASE, "theta3_deg"), r"theta3_deg = \[90, 0\] deg must be \[lo, hi\] with lo < hi: swap them, \[0, 90\]"),
    ("theta3 limit beyond half a turn", sub("theta3_deg = [0.0, 90.0]", "theta3_deg = [0.0, 200.0]"), "limits.theta3_deg", line(BASE, "theta3_deg"), r"theta3_deg\[1\] = 200 deg lies beyond \+-180 deg"),
    ("euler margin of 95 deg", sub("theta3_deg = [0.0, 90.0]", "euler_margin_deg = 95.0"), "limits.euler_margin_deg", line(BASE, "theta3_deg"), r"euler_margin_deg = 95 deg must be in \[0, 90\) deg"),
    ("theta3 of 3000 deg", sub("start_deg = [30.0, 20.0, 20.0, 5.0]", "start_deg = [30.0, 20.0, 20.0, 3000.0]"), "maneuver.start_deg", line(BASE, "start_deg"), r"start_deg\[3\] \(theta3\) = 3000 deg lies beyond \+-360 deg \(a turn\).*3000 deg is 120 deg modulo 360"),
    ("psi of 800 deg", sub("end_deg = [0.0, 0.0, 0.0, 10.0]", "end_deg = [800.0, 0.0, 0.0, 10.0]"), "maneuver.end_deg", line(BASE, "end_deg"), r"end_deg\[0\] \(psi\) = 800 deg lies beyond \+-720 deg \(two turns\)"),
    ("unknown preset", sub('preset = "paper_laptop"', 'preset = "laptop"'), "device.preset", line(BASE, "preset"), r"unknown preset 'laptop'"),
    ("unknown family", sub("samples = 100", 'family = "splines"'), "planner.family", line(BASE, "samples = 100"), r"must be one of angles, flat_outputs, sphere; got 'splines'"),
    ("objective not a string", sub("samples = 100", "objective = 3"), "planner.objective", line(BASE, "samples = 100"), r"must be a string, got 3"),
    ("samples out of range", sub("samples = 100", "samples = 3"), "planner.samples", line(BASE, "samples"), r"must be in 8\.\.=5000, got 3"),
    ("samples not an integer", sub("samples = 100", "samples = 50.5"), "planner.samples", line(BASE, "samples"), r"must be an integer, got 50\.5"),
    ("max_iterations out of range", sub("samples = 100", "max_iterations = 100000000"), "planner.max_iterations", line(BASE, "samples"), r"must be in 1\.\.=10000, got 100000000"),
    ("dt longer than the fall", sub("dt_s = 0.001", "dt_s = 5.0"), "simulation.dt_s", line(BASE, "dt_s"), r"must be in \[8e-07, 0\.8\] s .*got 5\.0"),
    ("dt too small", sub("dt_s = 0.001", "dt_s = 1e-300"), "simulation.dt_s", line(BASE, "dt_s"), r"got 1e-300"),
    ("initial error beyond 180 deg", sub("dt_s = 0.001", "initial_error_deg = [0.0, 400.0, 0.0, 0.0]"), "simulation.initial_error_deg", line(BASE, "dt_s"), r"must lie within \[-180, 180\] deg, got \[0\.0, 400\.0"),
    ("controllers not a list", sub('controllers = ["pd"]', 'controllers = "pd"'), "simulation.controllers", line(BASE, "controllers"), r"must be a list of 'pd'/'replan'/'adaptive', got 'pd'"),
    ("negative mass of rotor1", sub("mass_kg = 0.2", "mass_kg = -0.2", BODY_TEXT), "device.rotor1", line(BODY_TEXT, "[device.rotor1]"), r"Cylinder\.mass = -0\.2 must be positive"),
    ("misspelt body table", BODY_TEXT.replace("[device.hinge]", "[device.hinge_typo]"), "device.hinge_typo", line(BODY_TEXT, "[device.hinge]"), r"unknown key; allowed: preset, base, rotor1, rotor2, hinge"),
    ("missing body table", BODY_TEXT.split("[device.hinge]")[0] + BASE.split('preset = "paper_laptop"\n')[1], "device.hinge", None, r"the table \[device\.hinge\] is missing"),
    ("string mass of rotor2", sub("mass_kg = 0.1", 'mass_kg = "0.1"', BODY_TEXT), "device.rotor2.mass_kg", body_line(BODY_TEXT, "device.rotor2", "mass_kg"), r"must be a number, got '0\.1'"),
    ("malformed inertia tensor", sub('shape = "box"\nmass_kg = 0.8\nsize_m = [0.32, 0.22, 0.012]', 'shape = "inertia"\nmass_kg = 0.8\ninertia_kg_m2 = [[1.0, 0.0], [0.0, 1.0]]', BODY_TEXT), "device.base.inertia_kg_m2", None, r"must be a 3x3 list of lists of numbers"),
    ("inertia tensor with strings", sub('shape = "box"\nmass_kg = 0.8\nsize_m = [0.32, 0.22, 0.012]', 'shape = "inertia"\nmass_kg = 0.8\ninertia_kg_m2 = [[1.0, 0.0, 0.0], [0.0, "a", 0.0], [0.0, 0.0, 1.0]]', BODY_TEXT), "device.base.inertia_kg_m2", None, r"must hold finite numbers, got 'a'"),
    ("non-axisymmetric rotor", sub('shape = "cylinder"\nmass_kg = 0.2\nlength_m = 0.12\nradius_m = 0.006', 'shape = "box"\nmass_kg = 0.2\nsize_m = [0.12, 0.01, 0.02]', BODY_TEXT), "device", None, r"rotor1 spins about x0 but is not axisymmetric"),
    ("a cylinder key on a box", BOX_WITH_RADIUS, "device.base.radius_m", body_line(BOX_WITH_RADIUS, "device.base", "radius_m"), r"is a key of a cylinder body, not of this box \(a box takes size_m\): remove it or change the shape"),
    ("a box key on a cylinder", ROTOR_WITH_SIZE, "device.rotor1.size_m", body_line(ROTOR_WITH_SIZE, "device.rotor1", "size_m"), r"is a key of a box body, not of this cylinder \(a cylinder takes length_m, radius_m\)"),
    ("a shape that is a list", sub('shape = "box"', 'shape = ["box"]', BODY_TEXT), "device.base.shape", body_line(BODY_TEXT, "device.base", "shape"), r"must be 'box', 'cylinder' or 'inertia', got \['box'\]"),
    ("unknown shape", sub('shape = "box"', 'shape = "sphere"', BODY_TEXT), "device.base.shape", body_line(BODY_TEXT, "device.base", "shape"), r"must be 'box', 'cylinder' or 'inertia', got 'sphere'"),
    ("preset and bodies", sub("[device]\n", '[device]\nbase = 1\n'), "device", line(BASE, "[device]"), r"give either preset or bodies, not both"),
    ("unknown key in [montecarlo]", BASE + "[montecarlo]\nmass_kg = 0.1\n", "montecarlo.mass_kg", BASE.count("\n") + 2, r"unknown key; allowed:"),
    ("negative sigma in [montecarlo]", BASE + "[montecarlo]\nmass_rel = -0.1\n", "montecarlo.mass_rel", BASE.count("\n") + 2, r"must be >= 0, got -0\.1"),
    actuator_case("a negative rpm limit", "rotor1", "max_speed_rpm", "-5", r"max_speed_rpm = -5 rpm must be positive \(the largest \|speed\| the motor allows\): give the motor's rated speed, or leave max_speed_rpm out for no limit$"),
    actuator_case("a zero speed limit", "rotor2", "max_speed_rad_s", "0", r"max_speed_rad_s = 0 rad/s must be positive \(the largest \|speed\|.*leave max_speed_rad_s out for no limit$"),
    actuator_case("a negative torque limit", "hinge", "max_torque_n_m", "-0.5", r"max_torque_n_m = -0\.5 N m must be positive \(the largest \|torque\| the motor allows\): give the motor's rated torque"),
    actuator_case("a negative acceleration limit", "rotor1", "max_accel_rad_s2", "-1000", r"max_accel_rad_s2 = -1000 rad/s\^2 must be positive \(the largest \|acceleration\|"),
    actuator_case("a string speed limit", "rotor2", "max_speed_rpm", '"fast"', r"must be a number, got 'fast'"),
    actuator_case("a motor that is a number", "hinge", "motor", "5", r"must be a string naming the motor, got 5: put the name in quotes"),
    ("both speed keys of an actuator", actuator("rotor1", "max_speed_rpm = 100\nmax_speed_rad_s = 10"), "device.actuators.rotor1", line(actuator("rotor1", ""), "[device.actuators.rotor1]"), r"give max_speed_rad_s or max_speed_rpm, not both"),
    ("lag range reversed in [montecarlo]", BASE + "[montecarlo]\nlag_s = [0.01, 0.001]\n", "montecarlo.lag_s", BASE.count("\n") + 2, r"lag_s: the range needs lo <= hi, got lo = 0\.01 > hi = 0\.001"),
]  # fmt: skip


@pytest.mark.parametrize(
    "source, key, lineno, pattern", [pytest.param(*c[1:], id=c[0]) for c in SCENARIOS]
)
def test_scenario_errors_name_key_and_line(source, key, lineno, pattern):
    with pytest.raises(scenario.ScenarioError) as info:
        scenario.loads(source, "bad.toml")
    msg = str(info.value)
    assert isinstance(info.value, FlatfallError) and isinstance(info.value, ValueError)
    assert msg.startswith("bad.toml")
    if key is not None:
        assert f"key '{key}'" in msg, msg
    if lineno is not None:
        assert f"line {lineno}" in msg, msg
    if pattern is not None:
        assert re.search(pattern, msg), msg
    assert "\n" not in msg


def test_the_base_scenarios_load():
    assert scenario.loads(BASE).maneuver.duration == 0.8
    assert scenario.loads(BODY_TEXT).device == DEV


def test_scenario_angle_bounds_are_the_cores():
    # The loader checks the angles in degrees itself (to name the key as written); at its
    # bounds the core accepts them, and no scenario error speaks of radians.
    at = sub("start_deg = [30.0, 20.0, 20.0, 5.0]", "start_deg = [720.0, 20.0, 20.0, 360.0]")
    at = sub("end_deg = [0.0, 0.0, 0.0, 10.0]", "end_deg = [-720.0, -360.0, 360.0, 10.0]", at)
    m = scenario.loads(at).maneuver
    assert m.start[0] == math.radians(720.0) and m.end[1] == math.radians(-360.0)
    limits = sub(
        "theta3_deg = [0.0, 90.0]", "theta3_deg = [-180.0, 180.0]\neuler_margin_deg = 89.9"
    )
    assert scenario.loads(limits).limits.theta3 == (-math.pi, math.pi)
    for bad in (
        sub("start_deg = [30.0, 20.0, 20.0, 5.0]", "start_deg = [30.0, 20.0, 360.5, 5.0]"),
        sub("start_deg = [30.0, 20.0, 20.0, 5.0]", "start_deg = [720.5, 20.0, 20.0, 5.0]"),
        sub("theta3_deg = [0.0, 90.0]", "theta3_deg = [-180.5, 90.0]"),
        sub("theta3_deg = [0.0, 90.0]", "euler_margin_deg = 90.0"),
    ):
        with pytest.raises(scenario.ScenarioError, match=" deg") as e:
            scenario.loads(bad)
        assert "rad" not in str(e.value)


def test_scenario_ranges_match_the_core():
    # The loader checks the planner's ranges itself (to name the key and line); the core must
    # reject just outside them too.
    for key, (lo, hi) in scenario._PLANNER_RANGES.items():
        for bad in (lo - 1, hi + 1):
            with pytest.raises(ParameterError, match=key):
                flatfall.plan(DEV, M, **{key: bad})
    for key, choices in scenario._PLANNER_CHOICES.items():
        with pytest.raises(ParameterError, match=key):
            flatfall.plan(DEV, M, **{key: "no-such-" + key})
        assert all(isinstance(c, str) for c in choices)
    p = short_plan()
    with pytest.raises(ParameterError, match=r"1000002 samples .* more than the 1000000 a run"):
        flatfall.simulate(DEV, p, dt=p.duration / (scenario._MAX_SAMPLES + 2))


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(b"\xff\xfe not text", id="binary"),
        pytest.param(sub("samples = 100", "samples = 3").encode(), id="bad value"),
        pytest.param(b"[device\n", id="malformed"),
        pytest.param(sub("[device]", "[device]\nfoo = 1").encode(), id="unknown key"),
    ],
)
@pytest.mark.parametrize("command", ["check", "run"])
def test_cli_bad_file_exits_1_with_one_paragraph(tmp_path, capsys, content, command):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    args = [command, str(path)] + (["--out", str(tmp_path / "out")] if command == "run" else [])
    assert cli.main(args) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(path) in err
    assert "Traceback" not in err
    assert "\n\n" not in err.strip()


def test_cli_missing_file_and_directory(tmp_path, capsys):
    for target in (tmp_path / "nope.toml", tmp_path):
        assert cli.main(["check", str(target)]) == cli.EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert err.startswith("error: ") and "cannot read" in err


def test_cli_infeasible_exits_2(tmp_path, capsys):
    path = tmp_path / "printed.toml"
    text = BASE.replace("-0.0573", "0.0573").replace("samples = 100", 'regularity = "flat_inverse"')
    path.write_text(text)
    assert cli.main(["check", str(path)]) == cli.EXIT_INFEASIBLE
    err = capsys.readouterr().err
    assert err.startswith("infeasible (sign_condition): sign condition violated")


def test_cli_process_prints_no_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"\xff\xfe binary")
    out = subprocess.run(
        [sys.executable, "-m", "flatfall.cli", "check", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1
    assert "Traceback" not in out.stderr and "not a UTF-8 text file" in out.stderr


SCEN = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
ATLAS_ARGS = ["-q", "atlas", str(SCEN / "paper_reversed.toml"), "--grid", "theta=0"]


@pytest.mark.parametrize(
    "address, why",
    [
        ("nonsense", "it has no port"),
        ("tcp://localhost", "it has no port"),
        ("tcp://:8786", "it has no host"),
        ("tcp://localhost:http", "the port 'http' is not a number in 1..65535"),
        ("localhost:99999", "the port '99999' is not a number in 1..65535"),
        ("udp://localhost:8786", "the protocol 'udp' is not one of dask's (inproc, tcp, tls"),
        ("inproc://", "it names no scheduler of this process (inproc://ADDRESS"),
    ],
)
def test_cli_atlas_refuses_a_malformed_scheduler_address(tmp_path, capsys, address, why):
    pytest.importorskip("distributed")
    out = tmp_path / "atlas"
    assert cli.main([*ATLAS_ARGS, "--out", str(out), "--scheduler", address]) == cli.EXIT_BAD_INPUT
    err = " ".join(capsys.readouterr().err.split())
    assert err.startswith("error: --scheduler must be a dask scheduler's address, tcp://host:port")
    assert f"got {address!r}: {why}" in err and not out.exists()


def _http_server():
    """A local server that answers every connection as a web server would, not as dask."""
    srv = socket.create_server(("127.0.0.1", 0))

    def serve():
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:  # the test closed the server
                return
            with conn:
                conn.recv(1024)
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n\r\n")

    threading.Thread(target=serve, daemon=True).start()
    return srv


@pytest.mark.parametrize("server", ["none", "silent", "http"])
def test_cli_atlas_says_when_no_scheduler_answers_within_the_timeout(
    tmp_path, capsys, monkeypatch, server
):
    pytest.importorskip("distributed")
    monkeypatch.setattr(cli, "SCHEDULER_TIMEOUT_S", 2.0)
    if server == "http":
        srv = _http_server()
    else:
        srv = socket.create_server(("127.0.0.1", 0))  # listens, and accepts nothing
    port = srv.getsockname()[1]
    if server == "none":
        srv.close()  # nothing listens on the port
    address = f"tcp://127.0.0.1:{port}"
    start = time.perf_counter()
    code = cli.main([*ATLAS_ARGS, "--out", str(tmp_path), "--scheduler", address])
    assert time.perf_counter() - start < 10
    srv.close()
    err = " ".join(capsys.readouterr().err.split())
    assert code == cli.EXIT_BAD_INPUT, err
    assert err.startswith(f"error: --scheduler {address}: ")
    expect = "is not a dask scheduler" if server == "http" else "no dask scheduler answered"
    assert expect in err and "'dask scheduler' prints its address" in err
    # Nothing listening refuses the connection: said so at once, not after the timeout.
    assert ("connection refused: nothing listens on that port" in err) == (server == "none")
