"""The planner's settings from Python and scenario files, and the option vocabulary the
scenario loader takes from the core."""

import ast
import pathlib
import pickle

import numpy as np
import pytest
from tails import tail_maneuver

import flatfall
from flatfall import _core
from flatfall.scenario import ScenarioError, loads

DEV = flatfall.Device.paper_laptop()
STUB = pathlib.Path(flatfall.__file__).with_name("_core.pyi")


@pytest.fixture(scope="module")
def table_one():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


def stub_init_defaults(cls: str) -> dict[str, object]:
    tree = ast.parse(STUB.read_text())
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == cls:
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name == "__init__":
                    a = item.args
                    return {
                        arg.arg: ast.literal_eval(d)
                        for arg, d in zip(a.kwonlyargs, a.kw_defaults, strict=True)
                    }
    raise AssertionError(f"no {cls}.__init__ in the stub")


def test_stub_lists_every_field_with_the_core_default_in_order():
    defaults = flatfall.PlannerSettings().to_dict()
    stub = stub_init_defaults("PlannerSettings")
    assert list(stub) == list(defaults) == list(flatfall.PlannerSettings.fields)
    for name, value in defaults.items():
        assert stub[name] == value and type(stub[name]) is type(value), name
        assert getattr(flatfall.PlannerSettings(), name) == value


def test_settings_are_frozen_equal_by_value_and_pickle():
    s = flatfall.PlannerSettings(backoff=2e-3, refinements=3, trace=True)
    assert s == flatfall.PlannerSettings(backoff=2e-3, refinements=3, trace=True)
    assert s != flatfall.PlannerSettings()
    assert repr(s) == "PlannerSettings(backoff=0.002, refinements=3, trace=True)"
    assert repr(flatfall.PlannerSettings()) == "PlannerSettings()"
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        assert pickle.loads(pickle.dumps(s, protocol)) == s
    with pytest.raises(AttributeError):
        s.backoff = 0.5  # type: ignore[misc]


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"backoff": 0.0}, "settings.backoff must be in (0, 1), got 0"),
        ({"psi_tol": float("nan")}, "settings.psi_tol must be finite and positive, got NaN"),
        ({"refinements": -1}, "settings.refinements = -1 must be a non-negative integer"),
        ({"quad_panels": 10**30}, "settings.quad_panels = 10000000000"),
        ({"quad_panels": 5000}, "settings.quad_panels must be in 1..=4096, got 5000"),
        (
            {"qp_tol_min": 1.0},
            "settings.qp_tol_min must be at most the smaller of settings.qp_tol_max and "
            "settings.replan_qp_tol (0.00001), got 1",
        ),
        ({"rho_max": 1e-6}, "settings.rho0 must be at most settings.rho_max (0.000001), got 1"),
        ({"mu_max": 10.0}, "settings.mu0 must be at most settings.mu_max (10), got 100"),
        # A spacing this fine would give every theta3 extremum millions of rows (a plan that
        # never returns).
        ({"cluster_spacing": 1e-9}, "settings.cluster_spacing must be at least"),
        ({"cluster_spacing": 5e-324}, "a theta3 extremum gets at most 201 rows"),
    ],
)
def test_bad_settings_name_the_field_and_the_value(kwargs, text):
    with pytest.raises(flatfall.ParameterError) as e:
        flatfall.PlannerSettings(**kwargs)
    assert text in str(e.value)


def test_an_unknown_setting_is_a_type_error():
    with pytest.raises(TypeError, match="backof"):
        flatfall.PlannerSettings(backof=0.01)  # type: ignore[call-arg]


def test_settings_reach_the_planner_and_travel_with_the_plan(table_one):
    assert table_one.settings == flatfall.PlannerSettings()
    wider = flatfall.PlannerSettings(backoff=0.05)
    p = flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), settings=wider)
    assert p.settings == wider
    # A 5 % back-off of the bounds at the samples moves the plan: another optimum.
    assert not np.allclose(p.coefficients, table_one.coefficients, rtol=0, atol=1e-9)
    again = pickle.loads(pickle.dumps(p))
    assert again.settings == wider
    np.testing.assert_array_equal(again.coefficients, p.coefficients)
    t = np.linspace(0.0, p.duration, 257)
    np.testing.assert_array_equal(again.sample(t).theta3, p.sample(t).theta3)


def test_a_replan_keeps_the_settings_of_its_plan():
    settings = flatfall.PlannerSettings(min_replan_samples=30, replan_qp_tol=5e-4)
    p = flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), settings=settings)
    t0 = 0.2
    r = flatfall.replan(DEV, tail_maneuver(p, t0), p, t0)
    assert r.settings == settings
    assert pickle.loads(pickle.dumps(r)).settings == settings


def test_the_analyses_take_settings_too():
    limits = flatfall.Limits(rotor_speed=(3000.0, 3000.0))
    m = flatfall.Maneuver.paper_reversed()
    with pytest.raises(TypeError, match="PlannerSettings"):
        flatfall.speed_limit_analysis(DEV, m, limits, settings="tight")  # type: ignore[arg-type]
    r = flatfall.speed_limit_analysis(DEV, m, limits, settings=flatfall.PlannerSettings())
    assert r["min_peak_ratio"] > 0


def test_option_names_and_ranges_come_from_the_core():
    v = _core._planner_vocabulary()
    assert v["family"] == ["angles", "flat_outputs", "sphere"]
    assert v["objective"] == ["energy", "peak"]
    assert v["regularity"] == ["auto", "flat_inverse", "d_sign"]
    assert v["samples"] == (8, 5000) and v["degree"] == (1, 10)
    assert v["max_iterations"] == (1, 10000) and v["windings"] == (-3, 3)
    with pytest.raises(flatfall.ParameterError, match="'angles', 'flat_outputs' or 'sphere'"):
        flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), family="spline")
    # The plan call refuses what the scenario loader refuses, at the same bound.
    lo, hi = v["samples"]
    with pytest.raises(flatfall.ParameterError, match=f"{lo}..={hi}"):
        flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), samples=hi + 1)


SCENARIO = """
name = "settings"
[device]
preset = "paper_laptop"
[maneuver]
duration_s = 0.8
start_deg = [30, 20, 20, 5]
end_deg = [0, 0, 0, 10]
start_rates_deg_s = [-0.0573, -0.0573, -0.0573]
end_rates_deg_s = [-0.0573, -0.0573, -0.0573]
[planner]
family = "sphere"
windings = 1
{settings}
"""


def test_a_scenario_sets_the_planner_settings():
    sc = loads(
        SCENARIO.format(
            settings="[planner.settings]\nbackoff = 0.002\nrefinements = 4\ntrace = false"
        )
    )
    assert sc.planner["family"] == "sphere" and sc.planner["windings"] == 1
    assert sc.planner["settings"] == flatfall.PlannerSettings(backoff=0.002, refinements=4)


@pytest.mark.parametrize(
    "settings, key, text",
    [
        ("backof = 0.002", "planner.settings.backof", "unknown key"),
        ("refinements = 1.5", "planner.settings.refinements", "must be an integer"),
        ("trace = 1", "planner.settings.trace", "must be true or false"),
        ("backoff = 'big'", "planner.settings.backoff", "must be a number"),
        ("backoff = 2", "planner.settings.backoff", "must be in (0, 1), got 2"),
    ],
)
def test_a_bad_scenario_setting_names_its_key_and_line(settings, key, text):
    source = SCENARIO.format(settings="[planner.settings]\n" + settings)
    line = source.splitlines().index(settings) + 1
    with pytest.raises(ScenarioError) as e:
        loads(source, "s.toml")
    msg = str(e.value)
    assert f"s.toml, line {line}: key '{key}'" in msg and text in msg, msg


def test_a_scenario_windings_outside_the_core_range_is_refused():
    with pytest.raises(ScenarioError, match=r"planner.windings': must be in -3..=3, got 4"):
        loads(SCENARIO.format(settings="").replace("windings = 1", "windings = 4"))
