"""Fuzzing every public Python entry point with hypothesis (issue 6, item 2).

Each call with arbitrary arguments must either return values that are all finite or raise a
FlatfallError, TypeError or ValueError with a message. A pyo3 PanicException (a BaseException,
so `except Exception` would miss it), an OverflowError or any other exception fails the test.

Example counts follow the hypothesis profile of conftest.py (FLATFALL_HYPOTHESIS=default, ci
or stress): each test asks for a share of the profile's max_examples, smaller for the ones
that plan or simulate. The long local run is documented in README.md.
"""

import contextlib
import io
import math
import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import flatfall
from flatfall import Box, Cylinder, Device, FlatfallError, Inertia, Limits, Maneuver, cli, scenario

from devices import DEVICES

ROOT = pathlib.Path(__file__).resolve().parents[2]
ALLOWED = (FlatfallError, TypeError, ValueError)
LAPTOP = Device.paper_laptop()
# Unlimited actuators have an infinite speed margin in a plan's report (documented).
INFINITE_OK = {"margin_speed", "margin_accel"}


def examples(share: float):
    """`share` of the loaded profile's max_examples (at least 5)."""
    n = max(5, round(settings.default.max_examples * share))
    return settings(max_examples=n, suppress_health_check=[HealthCheck.too_slow])


RESULTS = (
    flatfall.PlanReport,
    flatfall.Sample,
    flatfall.CheckResult,
    flatfall.PsiReach,
    flatfall.Simulation,
    flatfall.MonteCarloResult,
)
"""The typed results, checked through their dicts."""


def assert_finite(value, key=None):
    if isinstance(value, (bool, int, str, type(None))):
        return
    if isinstance(value, float):
        assert math.isfinite(value) or key in INFINITE_OK, (key, value)
    elif isinstance(value, np.ndarray):
        assert value.dtype.kind in "fiub", (key, value.dtype)
        assert np.isfinite(value).all() or key in INFINITE_OK, (key, value)
    elif isinstance(value, dict):
        for k, v in value.items():
            assert_finite(v, k)
    elif isinstance(value, (tuple, list)):
        for v in value:
            assert_finite(v, key)
    elif isinstance(value, RESULTS):
        assert_finite(value.to_dict(), key)
    elif isinstance(value, flatfall.Plan):
        assert_finite(value.report)
        assert_finite(value.sample(np.linspace(0.0, value.duration, 9)))
        assert_finite(value.coefficients)
    elif isinstance(value, (Device, Maneuver, Limits, Box, Cylinder, Inertia)):
        assert_finite(repr(value))
    else:
        raise AssertionError(f"unexpected result type {type(value).__name__} for {key}")


def outcome(fn, *args, **kwargs):
    """Call fn: a finite result, or an allowed error with a message; anything else fails."""
    try:
        result = fn(*args, **kwargs)
    except BaseException as err:  # PanicException derives from BaseException
        if type(err).__name__ == "PanicException":
            pytest.fail(f"Rust panic crossed the boundary: {err!r}")
        if not isinstance(err, ALLOWED) or isinstance(err, OverflowError):
            raise
        assert str(err).strip(), f"{type(err).__name__} without a message"
        return None
    assert_finite(result)
    return result


# --- strategies --------------------------------------------------------------------------------

NAN, INF = math.nan, math.inf
SPECIAL = [0.0, -0.0, NAN, INF, -INF, 5e-324, 1e-300, 1e300, -1e300, 1.7e308]
special = st.sampled_from(SPECIAL)
floats = st.one_of(st.floats(-2.0, 2.0), st.floats(-1e6, 1e6), st.floats(allow_nan=True), special)
ints = st.one_of(st.integers(-3, 3), st.integers(-(2**70), 2**70))
scalars = st.one_of(floats, ints, st.booleans())
dtypes = st.sampled_from(["float64", "float32", "int64", "int8", "complex128", "bool", "U3", "O"])


@st.composite
def arrays(draw, width=None):
    dtype = np.dtype(draw(dtypes))
    shape = draw(
        st.one_of(
            st.just((width,)) if width else hnp.array_shapes(max_dims=1, max_side=5),
            hnp.array_shapes(min_dims=0, max_dims=3, max_side=5),
        )
    )
    if dtype.kind == "O":
        return np.array([*draw(st.lists(scalars, min_size=1, max_size=4)), None], dtype=object)
    if dtype.kind == "U":
        return np.full(shape, draw(st.text(max_size=3)), dtype=dtype)
    if dtype.kind == "f":
        width = 32 if dtype == np.float32 else 64
        return draw(hnp.arrays(dtype, shape, elements=st.floats(width=width, allow_nan=True)))
    return draw(hnp.arrays(dtype, shape))


junk = st.one_of(
    scalars,
    st.none(),
    st.text(max_size=5),
    st.complex_numbers(allow_nan=True),
    st.lists(floats, max_size=6),
    arrays(),
)


def vector(n: int):
    """Mostly a sequence of n numbers (some wild), sometimes anything."""
    return st.one_of(
        st.lists(floats, min_size=n, max_size=n).map(tuple),
        st.lists(st.floats(-1.0, 1.0), min_size=n, max_size=n),
        arrays(n),
        junk,
    )


def plausible(lo, hi):
    return st.one_of(st.floats(lo, hi), st.floats(lo, hi), st.floats(lo, hi), scalars)


@st.composite
def bodies(draw):
    com = draw(st.one_of(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3), vector(3)))
    kind = draw(st.sampled_from(["box", "cylinder", "inertia", "junk"]))
    mass = draw(plausible(1e-3, 2.0))
    if kind == "box":
        size = draw(st.one_of(st.lists(st.floats(1e-3, 0.5), min_size=3, max_size=3), vector(3)))
        return outcome(Box, mass, size, com)
    if kind == "cylinder":
        return outcome(Cylinder, mass, draw(plausible(1e-3, 0.5)), draw(plausible(1e-3, 0.1)), com)
    if kind == "inertia":
        d = draw(st.lists(st.floats(1e-6, 1e-2), min_size=3, max_size=3))
        off = draw(st.floats(-1e-4, 1e-4))
        tensor = draw(
            st.one_of(
                st.just([[d[0], off, 0.0], [off, d[1], 0.0], [0.0, 0.0, d[2]]]),
                st.just(np.diag(d)),
                arrays(),
                junk,
            )
        )
        return outcome(Inertia, mass, tensor, com)
    return draw(junk)


def device_of(parts):
    return outcome(Device, *parts)


devices = st.one_of(
    st.sampled_from(list(DEVICES.values())),
    st.lists(bodies(), min_size=4, max_size=4).map(device_of).filter(lambda d: d is not None),
)


# --- bodies, devices, device methods ------------------------------------------------------------


@examples(1.0)
@given(parts=st.lists(st.one_of(bodies(), junk), min_size=4, max_size=4))
def test_bodies_and_devices(parts):
    dev = outcome(Device, *parts)
    if dev is not None:
        assert_finite([dev.A, dev.B, dev.J, dev.n, dev.mass, dev.centre_of_mass])
        assert np.all(np.linalg.eigvalsh(dev.A) > 0)


@examples(1.0)
@given(
    dev=devices,
    theta=st.one_of(floats, junk),
    phi=st.one_of(floats, junk),
    th_dot=st.one_of(floats, junk),
    ph_dot=st.one_of(floats, junk),
    v3=vector(3),
    w3=vector(3),
)
def test_device_methods(dev, theta, phi, th_dot, ph_dot, v3, w3):
    outcome(dev.fbar, theta, phi)
    outcome(dev.f, theta, phi)
    outcome(dev.input_transform, theta, phi)
    outcome(dev.D, theta, phi)
    outcome(dev.brackets, theta, phi)
    m = outcome(dev.margins, theta, phi, th_dot, ph_dot)
    if m is not None:
        assert all(abs(m[k]) <= 1 + 1e-12 for k in ("cos_theta", "d", "f13_dot"))
    outcome(dev.rotor_speeds, theta, phi, v3)
    outcome(dev.posture_rates, theta, phi, v3)
    outcome(dev.momentum, v3, w3)
    outcome(dev.decoupling, theta, phi, th_dot, ph_dot, phi)


@st.composite
def batches(draw, widths):
    """Arguments for a vectorised map: matching batches, mismatched ones or junk."""
    mode = draw(st.sampled_from(["one", "batch", "mixed", "junk"]))
    if mode == "junk":
        return [draw(st.one_of(junk, arrays())) for _ in widths]
    n = draw(st.integers(0, 6))
    out = []
    for w in widths:
        rows = n if mode == "batch" else draw(st.sampled_from([None, n, n + 1]))
        shape = (w,) if rows is None or mode == "one" else (rows, w)
        out.append(draw(hnp.arrays(np.float64, shape, elements=floats)))
    return out


@examples(0.5)
@given(dev=devices, fwd=batches((4, 3, 2)), inv=batches((3, 3, 3)))
def test_flat_maps(dev, fwd, inv):
    jet = outcome(dev.to_flat, *fwd)
    outcome(dev.from_flat, *inv)
    if jet is not None:
        outcome(dev.from_flat, *jet)


# --- maneuvers, limits, the planner -------------------------------------------------------------

M = Maneuver.paper_reversed()


@st.composite
def maneuver_kwargs(draw):
    kw = {}
    for key, n, default in [
        ("start", 4, M.start),
        ("end", 4, M.end),
        ("start_rates", 3, M.start_rates),
        ("end_rates", 3, M.end_rates),
        ("start_accels", 2, None),
        ("end_accels", 2, None),
    ]:
        choice = draw(st.sampled_from(["default", "default", "fuzz", "omit"]))
        if choice == "fuzz":
            kw[key] = draw(vector(n))
        elif choice == "default" and default is not None:
            kw[key] = default
        elif choice == "omit" and default is not None and draw(st.booleans()):
            kw[key] = default
    which = draw(st.sampled_from(["duration", "drop_height", "both", "neither"]))
    if which in ("duration", "both"):
        kw["duration"] = draw(st.one_of(st.floats(0.3, 1.5), scalars, junk))
    if which in ("drop_height", "both"):
        kw["drop_height"] = draw(st.one_of(st.floats(0.5, 5.0), scalars))
    return kw


@st.composite
def limits_kwargs(draw):
    kw = {}
    if draw(st.booleans()):
        kw["theta3"] = draw(st.one_of(st.just((0.0, math.pi / 2)), vector(2)))
    if draw(st.booleans()):
        kw["rotor_speed"] = draw(st.one_of(st.floats(10.0, 1e5), vector(2), scalars))
    if draw(st.booleans()):
        kw["hinge_speed"] = draw(st.one_of(st.floats(1.0, 100.0), scalars))
    if draw(st.booleans()):
        kw["euler_margin"] = draw(st.one_of(st.floats(0.0, 1.5), scalars))
    if draw(st.booleans()):
        kw["flat_margin"] = draw(st.one_of(st.floats(0.0, 0.99), scalars))
    return kw


@examples(0.5)
@given(mkw=maneuver_kwargs(), lkw=limits_kwargs(), dev=devices, scale=st.one_of(floats, junk))
def test_maneuvers_limits_and_check(mkw, lkw, dev, scale):
    m = outcome(Maneuver, **mkw)
    lim = outcome(Limits, **lkw)
    if m is not None:
        assert_finite([m.duration, m.start, m.end, m.start_rates, m.end_rates, m.drop_height])
        outcome(m.time_scaled, scale)
        outcome(m.with_duration, scale)
        outcome(flatfall.check, dev, m, lim)
        outcome(flatfall.check, dev, m)


@st.composite
def feasible(draw, dev):
    """A maneuver whose boundary rates satisfy the sign condition (docs/theory.md section 4), so
    that it reaches the optimiser."""
    r = math.radians
    s = [draw(st.floats(r(lo), r(hi))) for lo, hi in [(-40, 40), (-30, 30), (-30, 30), (2, 40)]]
    e = [draw(st.floats(r(-3), r(3))) for _ in range(3)] + [draw(st.floats(r(5), r(60)))]
    direction = math.copysign(1.0, dev.D(e[1], e[2]) - dev.D(s[1], s[2]))

    def rate(th, ph):
        it = dev.input_transform(th, ph)
        g = np.array([it["D_theta"], it["D_phi"]])
        g /= np.linalg.norm(g)
        v = g * direction + np.array([-g[1], g[0]]) * draw(st.floats(-0.8, 0.8))
        v *= draw(st.floats(0.001, 0.05)) / np.linalg.norm(v)
        return (float(v[0]), float(v[1]), draw(st.floats(-0.05, 0.05)))

    try:
        rates = rate(s[1], s[2]), rate(e[1], e[2])
    except FlatfallError:
        return M
    return Maneuver(
        duration=draw(st.floats(0.5, 1.0)),
        start=s,
        end=e,
        start_rates=rates[0],
        end_rates=rates[1],
    )


# Valid options (cheap: few samples and iterations) three times in four, otherwise options
# with values out of range or of the wrong type (never a valid but slow value).
valid_options = st.fixed_dictionaries(
    {
        "family": st.sampled_from(["angles", "angles", "flat_outputs", "sphere"]),
        "objective": st.sampled_from(["energy", "peak"]),
        "samples": st.integers(8, 40),
        "degree": st.integers(1, 5),
        "max_iterations": st.one_of(st.integers(1, 6), st.integers(20, 60)),
        "windings": st.integers(-1, 1),
    }
)
samples = st.one_of(st.integers(8, 30), st.sampled_from([-1, 0, 7, 5001, 10**30, 1.5, "40"]))
degrees = st.one_of(st.integers(1, 5), st.sampled_from([-1, 0, 11, 2**64, 2.0, None]))
iterations = st.one_of(st.integers(1, 6), st.sampled_from([-5, 0, 10_001, 10**40, 3.5]))
wild_options = st.fixed_dictionaries(
    {
        "family": st.one_of(
            st.sampled_from(["angles", "flat_outputs", "sphere"]), st.text(max_size=6), junk
        ),
        "objective": st.one_of(st.sampled_from(["energy", "peak"]), st.text(max_size=6), junk),
        "samples": samples,
        "degree": degrees,
        "max_iterations": iterations,
        "windings": st.one_of(st.integers(-1, 1), st.sampled_from([-4, 4, 2**40, 1.0, "1", None])),
    }
)
options = st.one_of(valid_options, valid_options, valid_options, wild_options)


@examples(0.15)
@given(
    data=st.data(),
    dev=st.sampled_from(list(DEVICES.values())),
    lkw=st.one_of(st.just({}), st.just({"rotor_speed": 1e4}), limits_kwargs()),
    kw=options,
)
def test_plan(data, dev, lkw, kw):
    wild = maneuver_kwargs().map(lambda kw: outcome(Maneuver, **kw))
    m = data.draw(st.one_of(feasible(dev), feasible(dev), wild))
    lim = outcome(Limits, **lkw)
    if m is None or lim is None:
        return
    p = outcome(flatfall.plan, dev, m, lim, **kw)
    if p is not None:
        assert p.maneuver == m
        # The limits given, but for the D margin a plan keeping D of one sign may have kept:
        # settings.d_keep where it planned with it.
        kept = p.limits.flat_margin
        if kept != lim.flat_margin:
            assert p.report.regularity == "d_sign" and kept == p.settings.d_keep > lim.flat_margin
        assert repr(p.limits) == repr(lim).replace(
            f"flat_margin={lim.flat_margin!r}", f"flat_margin={kept!r}"
        )
        # theta, phi and theta3 land by construction; psi within the planner's tolerance, which
        # a run stopped short of convergence takes as PlannerSettings.psi_accept (1e-5 rad).
        psi_error, *others = p.report.end_error
        assert max(abs(x) for x in others) < 1e-6, p.report
        assert abs(psi_error) < (1e-6 if p.report.status == "solved" else 1.1e-5), p.report
        outcome(flatfall.plan, dev, m, lim, max_iterations=2, warm_start=p)


@examples(0.05)
@given(
    rotor=st.one_of(st.floats(10.0, 5000.0), scalars),
    hinge=st.one_of(st.none(), st.floats(1.0, 50.0)),
    n=samples,
    degree=degrees,
    its=iterations,
)
def test_speed_limit_analysis_and_min_duration(rotor, hinge, n, degree, its):
    lim = outcome(Limits, rotor_speed=rotor, hinge_speed=hinge)
    if lim is None:
        return
    kw = dict(samples=n, degree=degree, max_iterations=its)
    outcome(flatfall.speed_limit_analysis, LAPTOP, M, lim, **kw)
    outcome(flatfall.min_duration, LAPTOP, M, lim, **kw)


# --- plans: sampling and simulation -------------------------------------------------------------

_PLANS = {}


def short_plan():
    """Table I reversed, time-scaled to 0.1 s (the speeds scale up by 8): a short run."""
    if "short" not in _PLANS:
        _PLANS["short"] = flatfall.plan(LAPTOP, M.time_scaled(0.1))
    return _PLANS["short"]


times = st.one_of(
    st.floats(0.0, 0.1),
    st.lists(st.floats(0.0, 0.1), max_size=6),
    hnp.arrays(np.float64, hnp.array_shapes(max_dims=1, max_side=6), elements=st.floats(0.0, 0.1)),
    junk,
    arrays(),
)


@examples(1.0)
@given(t=times)
def test_plan_sample(t):
    out = outcome(short_plan().sample, t)
    if out is not None:
        n = len(out.t)
        assert out.rates.shape == (n, 3) and out.psi.shape == (n,)


def maybe(strategy):
    return st.one_of(st.none(), strategy)


valid_simulate_kwargs = st.fixed_dictionaries(
    {
        "controller": st.sampled_from(["pd", "pd", "replan"]),
        "dt": st.floats(1e-3, 1e-2),
        "initial_error": st.lists(st.floats(-0.05, 0.05), min_size=4, max_size=4),
    },
    optional={
        "plant": st.sampled_from(list(DEVICES.values())),
        "kp": st.one_of(st.floats(1.0, 2000.0), st.floats(1.0, 1e9)),
        "kv": st.one_of(st.floats(1.0, 200.0), st.floats(1.0, 1e9)),
        "substeps": st.integers(1, 3),
        "actuator_lag": maybe(st.floats(0.0, 0.02)),
        "actuator_limit": maybe(st.floats(10.0, 1e5)),
        "sensor_noise": maybe(st.one_of(st.floats(0.0, 0.01), st.floats(0.0, 1e300))),
        "seed": st.integers(0, 2**64 - 1),
        "speed_limits": maybe(st.floats(10.0, 1e5)),
        "hinge_rate_limit": st.floats(1.0, 100.0),
        "replan_period": st.floats(0.02, 0.1),
        "replan_min_remaining": st.floats(0.01, 0.1),
        "replan_stop_fraction": st.floats(0.0, 0.99),
    },
)
wild_simulate_kwargs = st.fixed_dictionaries(
    {},
    optional={
        "controller": st.one_of(st.sampled_from(["pd", "replan"]), st.text(max_size=6), junk),
        "dt": st.one_of(st.floats(1e-3, 1e-2), st.sampled_from([0, -1e-3, NAN, INF, 1e-300, 1.0])),
        "initial_error": vector(4),
        "plant": st.one_of(st.sampled_from(list(DEVICES.values())), junk),
        "kp": scalars,
        "kv": scalars,
        "substeps": st.one_of(st.integers(1, 3), st.sampled_from([0, -1, 1001, 10**30, 1.5])),
        "actuator_lag": maybe(st.one_of(scalars, vector(3))),
        "actuator_limit": maybe(st.one_of(scalars, vector(3))),
        "sensor_noise": maybe(st.one_of(scalars, vector(4))),
        "seed": st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([-1, 2**64, 1.5])),
        "speed_limits": maybe(st.one_of(scalars, vector(3))),
        "hinge_rate_limit": scalars,
        "replan_period": scalars,
        "replan_min_remaining": scalars,
        "replan_stop_fraction": scalars,
    },
)
simulate_kwargs = st.one_of(valid_simulate_kwargs, valid_simulate_kwargs, wild_simulate_kwargs)


@examples(0.25)
@given(kw=simulate_kwargs)
def test_simulate(kw):
    run = outcome(flatfall.simulate, LAPTOP, short_plan(), **kw)
    if run is not None:
        n = len(run.t)
        assert n >= 1 and run.posture.shape == (n, 4)
        stopped = run.summary.stopped
        if stopped is not None:
            assert stopped[1] and run.t[-1] <= stopped[0]


dispersions = st.one_of(
    st.none(),
    st.fixed_dictionaries(
        {},
        optional={
            "initial_error_deg": st.one_of(st.floats(0.0, 2.0), vector(4), scalars),
            "mass_rel": st.one_of(st.floats(0.0, 0.05), scalars),
            "com_m": st.one_of(st.floats(0.0, 0.002), scalars),
            "lag_s": st.one_of(st.floats(0.0, 1e-3), vector(2), scalars),
            "sensor_noise_deg": st.one_of(st.floats(0.0, 0.01), vector(4), scalars),
        },
    ),
    st.dictionaries(st.text(max_size=8), scalars, max_size=2),
    junk,
)
valid_mc_kwargs = st.fixed_dictionaries(
    {"dispersions": dispersions},
    optional={
        "controller": st.sampled_from(["pd", "pd", "replan"]),
        "seed": st.integers(0, 2**64 - 1),
        "tolerance": st.floats(1e-4, 0.1),
        "theta3_slack": st.floats(0.0, 0.1),
        "dt": st.floats(1e-3, 1e-2),
        "kp": st.floats(1.0, 2000.0),
        "kv": st.floats(1.0, 200.0),
        "substeps": st.integers(1, 2),
        "keep_worst": st.integers(0, 4),
        "threads": st.integers(1, 2),
    },
)
wild_mc_kwargs = st.fixed_dictionaries(
    {},
    optional={
        "dispersions": dispersions,
        "controller": st.one_of(st.text(max_size=6), junk),
        "seed": st.one_of(ints, junk),
        "tolerance": scalars,
        "theta3_slack": scalars,
        "dt": st.one_of(scalars, st.sampled_from([1e-300, 0.0])),
        "kp": scalars,
        "kv": scalars,
        "substeps": st.one_of(ints, junk),
        "keep_worst": st.one_of(ints, junk),
        "threads": st.one_of(ints, junk),
        "batch_size": st.one_of(ints, junk),
    },
)


@examples(0.1)
@given(n=st.integers(1, 3), kw=st.one_of(valid_mc_kwargs, valid_mc_kwargs, wild_mc_kwargs))
def test_monte_carlo(n, kw):
    # Documented non-finite fields: stop_time is NaN for a run that did not stop.
    try:
        res = flatfall.monte_carlo(LAPTOP, short_plan(), n, **kw)
    except BaseException as err:
        if type(err).__name__ == "PanicException":
            pytest.fail(f"Rust panic crossed the boundary: {err!r}")
        if not isinstance(err, ALLOWED) or isinstance(err, OverflowError):
            raise
        assert str(err).strip()
        return
    stopped = np.asarray(res.stopped)
    assert np.isfinite(res.stop_time[stopped]).all()
    assert np.isnan(res.stop_time[~stopped]).all()
    assert_finite({k: v for k, v in res.to_dict().items() if k not in ("stop_time", "summary")})
    assert 0.0 <= res.summary.success_rate <= 1.0


# --- scenario files and the CLI -----------------------------------------------------------------

SCENARIO = (ROOT / "scenarios" / "paper_reversed.toml").read_text(encoding="utf-8")
LINES = SCENARIO.splitlines()
toml_values = st.one_of(
    st.sampled_from(
        ["nan", "inf", "-inf", "0", "-1", "1e400", "true", '"x"', "[]", "[1, 2]", "{}",
         "[[1, 2, 3], [4]]", "1e-300", "99999999999999999999", '"angles"', '"peak"']
    ),
    st.floats(allow_nan=False).map(repr),
    st.integers().map(str),
)  # fmt: skip


@st.composite
def mutated_scenarios(draw):
    lines = list(LINES)
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["value", "delete", "duplicate", "garble", "key"]))
        if action == "value" and "=" in lines[k]:
            lines[k] = lines[k].split("=")[0] + "= " + draw(toml_values)
        elif action == "delete":
            del lines[k]
        elif action == "duplicate":
            lines.insert(k, lines[k])
        elif action == "garble":
            lines[k] = lines[k][: draw(st.integers(0, len(lines[k])))]
        elif action == "key":
            lines.insert(k, draw(st.sampled_from(["foo = 1", "[extra]", "theta3_rad = [0, 1]"])))
        if not lines:
            break
    return "\n".join(lines) + "\n"


@examples(1.0)
@given(text=st.one_of(mutated_scenarios(), st.text(max_size=60)))
def test_scenario_loads(text):
    try:
        sc = scenario.loads(text, "fuzz.toml")
    except scenario.ScenarioError as err:
        msg = str(err)
        assert msg.startswith("fuzz.toml") and "\n" not in msg.strip()
        return
    assert isinstance(sc.device, Device) and isinstance(sc.maneuver, Maneuver)
    assert_finite([sc.maneuver.duration, sc.maneuver.start, sc.limits.theta3])


@examples(0.1)
@given(text=mutated_scenarios())
def test_cli_check_never_prints_a_traceback(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("fuzz") / "s.toml"
    path.write_text(text)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["check", str(path)])
    assert code in (cli.EXIT_OK, cli.EXIT_BAD_INPUT, cli.EXIT_INFEASIBLE), err.getvalue()
    assert "Traceback" not in err.getvalue() and "internal error" not in err.getvalue()
