"""The typed results: frozen classes with named attributes, ``to_dict()`` giving the dicts the
bindings returned before them (the keys the JSON writers read), equality and pickling; their
figures checked against the device's own maps."""

import dataclasses
import json
import math
import pickle

import numpy as np
import pytest

import flatfall
from flatfall import montecarlo
from flatfall.atlas import atlas_result

DEV = flatfall.Device.paper_laptop()

# The keys of the dicts the bindings returned before the classes, in their order.
REPORT_KEYS = [
    "status", "family", "degree", "windings", "regularity", "iterations", "qp_solves",
    "qp_iterations", "solve_time", "qp_time", "objective", "energy", "peak_speeds",
    "peak_accels", "theta3_range", "min_abs_d", "min_abs_f13_dot", "min_abs_cos_theta",
    "psi_dot_ends", "psi_ddot_ends", "end_error", "psi_turns", "margin_theta3", "margin_speed",
    "margin_accel", "margin_flat", "samples", "verified_points",
]  # fmt: skip
SAMPLE_KEYS = [
    "t",
    "psi",
    "theta",
    "phi",
    "theta3",
    "psi_dot",
    "rates",
    "rotor_speeds",
    "y",
    "yd",
    "ydd",
]
CHECK_KEYS = ["regularity", "flat_inverse", "d", "f13_dot", "f13_change", "cos_theta", "psi_dot"]
REACH_KEYS = [
    "turn",
    "hinge_share",
    "needed",
    "gap",
    "slack",
    "reachable",
    "theta_needed",
    "winds",
    "resolved",
]
SIM_KEYS = [
    "t",
    "posture",
    "rotor_speeds",
    "commands",
    "flat_error",
    "momentum",
    "model_momentum",
    "summary",
]
SUMMARY_KEYS = [
    "controller", "t_end", "final_error", "final_flat_error", "peak_speeds", "theta3_range",
    "theta3_within_limits", "time_saturated", "lambda3_events", "peak_momentum",
    "peak_model_momentum", "replans", "replan_times", "replan_solve_seconds", "replan_failures",
    "replan_rejections", "stopped",
]  # fmt: skip


@pytest.fixture(scope="module")
def plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


@pytest.fixture(scope="module")
def results(plan):
    m = plan.maneuver
    return {
        "report": plan.report,
        "sample": plan.sample(np.linspace(0.0, plan.duration, 41)),
        "check": flatfall.check(DEV, m),
        "reach": flatfall.psi_reach(DEV, m),
        "simulation": flatfall.simulate(DEV, plan, initial_error=(0.01, 0.0, 0.0, 0.0)),
    }


KEYS = {
    "report": REPORT_KEYS,
    "sample": SAMPLE_KEYS,
    "check": CHECK_KEYS,
    "reach": REACH_KEYS,
    "simulation": SIM_KEYS,
}


@pytest.mark.parametrize("which", list(KEYS))
def test_to_dict_has_the_former_keys_and_the_attributes(results, which):
    r = results[which]
    d = r.to_dict()
    assert list(d) == KEYS[which]
    for k, v in d.items():
        attr = getattr(r, k)
        if k == "summary":
            assert v == attr.to_dict() and isinstance(v, dict)
        elif isinstance(v, np.ndarray):
            assert attr is v or np.array_equal(attr, v)
        else:
            assert attr == v, k


@pytest.mark.parametrize("which", list(KEYS))
def test_results_are_frozen_unhashable_and_pickle_equal(results, which):
    r = results[which]
    with pytest.raises(AttributeError):
        setattr(r, KEYS[which][0], None)
    with pytest.raises(TypeError):
        hash(r)
    arrays = [v for v in r.to_dict().values() if isinstance(v, np.ndarray)]
    assert all(not a.flags.writeable for a in arrays)
    for a in arrays:
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 0.0
    for protocol in range(2, pickle.HIGHEST_PROTOCOL + 1):
        back = pickle.loads(pickle.dumps(r, protocol=protocol))
        assert type(back) is type(r) and back is not r and back == r
        # Pickle restores arrays writable: the result freezes them again.
        back_arrays = [v for v in back.to_dict().values() if isinstance(v, np.ndarray)]
        assert len(back_arrays) == len(arrays)
        assert all(not a.flags.writeable for a in back_arrays)
    assert r != object() and repr(r).startswith(type(r).__name__ + "(")


def test_python_made_results_keep_their_arrays_read_only_and_compare_through_pickling(plan):
    mc = flatfall.monte_carlo(DEV, plan, 2, seed=3, controller="replan")
    atlas = atlas_result(DEV, (0.0, 0.0, 0.0, 0.26), grid="theta=0:10:2", drop_height=1.5)
    for r in (mc, mc.summary, atlas):
        for back in (r, pickle.loads(pickle.dumps(r))):
            assert back == r
            arrays = [v for v in vars(back).values() if isinstance(v, np.ndarray)]
            assert arrays, type(r)
            for a in arrays:
                with pytest.raises(ValueError, match="read-only"):
                    a.flat[0] = 0.0


CHANGE = {
    "report": ("energy", lambda v: v + 1.0),
    "sample": ("psi", lambda v: v + 1e-12),
    "check": ("flat_inverse", lambda v: "another reason"),
    "reach": ("needed", lambda v: v + 1.0),
    "simulation": ("posture", lambda v: v + 1e-12),
}


@pytest.mark.parametrize("which", list(KEYS))
def test_a_changed_attribute_breaks_equality(results, which):
    r = results[which]
    fields = r.to_dict()
    if which == "simulation":
        fields["summary"] = r.summary
    key, change = CHANGE[which]
    same = type(r)(**fields)
    fields[key] = change(fields[key])
    other = type(r)(**fields)
    assert same == r and other != r and r != other
    with pytest.raises(TypeError, match=key):
        type(r)(**{**fields, key: object()})


def test_wall_clock_timings_do_not_enter_equality():
    # The same plan twice, the same replanning run twice: equal, though each solve took its
    # own time; a changed figure still breaks equality.
    m = flatfall.Maneuver.paper_reversed()
    a, b = flatfall.plan(DEV, m), flatfall.plan(DEV, m)
    fields = a.report.to_dict()
    timed = flatfall.PlanReport(**{**fields, "solve_time": fields["solve_time"] + 1.0})
    assert a.report == b.report == timed
    assert flatfall.PlanReport(**{**fields, "energy": fields["energy"] * 2}) != a.report
    runs = [flatfall.simulate(DEV, a, controller="replan") for _ in range(2)]
    assert runs[0] == runs[1] and runs[0].summary == runs[1].summary


def test_the_planner_results_are_json_ready(results):
    for which in ("report", "check", "reach"):
        d = results[which].to_dict()
        assert json.loads(json.dumps(d)) == json.loads(json.dumps(d))
    summary = results["simulation"].summary.to_dict()
    assert list(summary) == SUMMARY_KEYS
    json.dumps(summary)


def test_plan_status_is_the_planner_status_name(plan):
    assert plan.report.status in ("solved", "feasible", "feasible_iteration_limit")
    assert plan.report.family == "angles" and plan.report.regularity == "flat_inverse"


def test_sample_columns_agree_with_the_device_kinematics(plan, results):
    """The (N, 3) rotor speeds are those the device's eq. (7) map gives for the sampled
    posture and rates, row by row: the attributes are not mixed up."""
    s = results["sample"]
    assert s.t.shape == s.psi.shape == (41,) and s.rates.shape == s.y.shape == (41, 3)
    for k in range(0, 41, 5):
        speeds = DEV.rotor_speeds(s.theta[k], s.phi[k], s.rates[k])
        np.testing.assert_allclose(s.rotor_speeds[k], speeds, rtol=1e-9, atol=1e-9)
    dense = plan.sample(np.linspace(0.0, plan.duration, 4001))
    peaks = np.abs(dense.rotor_speeds).max(axis=0)
    np.testing.assert_allclose(peaks, plan.report.peak_speeds, rtol=1e-3)


def test_simulation_summary_agrees_with_its_records(plan, results):
    r = results["simulation"]
    s = r.summary
    assert s.controller == "pd" and s.identification is None and s.stopped is None
    e = r.posture[-1] - np.asarray(plan.maneuver.end)
    e[0] = math.remainder(e[0], 2 * math.pi)
    np.testing.assert_allclose(s.final_error, e, atol=1e-12)
    np.testing.assert_allclose(s.peak_speeds, np.abs(r.rotor_speeds).max(axis=0), rtol=1e-12)
    assert s.theta3_range == (r.posture[:, 3].min(), r.posture[:, 3].max())
    assert s.t_end == pytest.approx(r.t[-1])


def test_a_stopped_run_carries_a_simulation(plan):
    with pytest.raises(flatfall.SimulationStoppedError) as info:
        flatfall.simulate(DEV, plan, kp=1e9)
    run = info.value.result
    assert isinstance(run, flatfall.Simulation)
    assert run.summary.stopped[0] == info.value.t and run.t[-1] <= info.value.t


def test_monte_carlo_result_is_a_frozen_dataclass(plan):
    r = flatfall.monte_carlo(DEV, plan, 3, seed=2)
    assert isinstance(r.summary, flatfall.MonteCarloSummary)
    assert all(isinstance(w, flatfall.MonteCarloCase) for w in r.summary.worst)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.summary = None  # type: ignore[misc]
    assert not r.final_error.flags.writeable and not r.summary.mean.flags.writeable
    with pytest.raises(TypeError):
        hash(r)
    d = r.to_dict()
    assert list(d) == [*montecarlo.RUN_KEYS, "summary"]  # no adaptive keys for "pd"
    assert r.k_error is None and r.time_constants is None
    assert d["summary"]["worst"][0] == r.summary.worst[0].to_dict()
    assert d["summary"]["worst"][0]["index"] == r.summary.worst[0].index
    back = pickle.loads(pickle.dumps(r))
    assert back == r and back is not r
    changed = dataclasses.replace(r, final_error=r.final_error + 1.0)
    assert changed != r
    assert repr(r).startswith("MonteCarloResult(runs=3, controller='pd'")


def test_float32_times_reach_the_landing(plan):
    # np.linspace in float32 ends a rounding past T (0.800000011920929 for 0.8 s): that is the
    # landing, not a time after it; a millisecond past it is still refused.
    t = np.linspace(0.0, plan.duration, 5, dtype=np.float32)
    assert float(t[-1]) > plan.duration
    s = plan.sample(t)
    assert s.psi[-1] == plan.sample([plan.duration]).psi[0]
    with pytest.raises(flatfall.ParameterError, match=r"t\[0\] = 0\.801 is outside"):
        plan.sample([plan.duration + 1e-3])
