"""Real drops from Python: released from rest, landing at rest, real motors.

The paper's PD needs ḟ13 ≠ 0 (it divides by λ3 = −ḟ13); plans in θ, φ, θ3 do not, so they
start and end at rest and are flown by the replanning controller. A device's actuators have
a maximum speed and a maximum torque (acceleration = torque / axial inertia), which the
planner meets or refuses with the numbers and the shortest fall.
"""

import math
import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest

import flatfall
from flatfall.scenario import load

SCEN = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
d = math.radians
RPM = 2 * math.pi / 60
# maxon EC 13, 6 W, 12 V winding: no-load speed 27,000 rpm, stall torque 8.47 mN m.
EC13 = {"max_speed": (27_000 * RPM,) * 3, "max_torque": (8.47e-3,) * 3}


def laptop_drop(**kw):
    """The paper laptop released from rest at (25, -20, 15, 30) deg, landing level at rest
    with the lid at 15 deg."""
    kw.setdefault("drop_height", 1.5)
    return flatfall.Maneuver(start=[d(25), d(-20), d(15), d(30)], end=[0, 0, 0, d(15)], **kw)


@pytest.fixture(scope="module")
def rest_plan(laptop):
    return flatfall.plan(laptop, laptop_drop())


def test_maneuver_rates_default_to_rest():
    m = laptop_drop()
    assert m.start_rates == (0.0, 0.0, 0.0) and m.end_rates == (0.0, 0.0, 0.0)
    assert abs(m.duration - math.sqrt(2 * 1.5 / 9.81)) < 1e-12


def test_a_drop_from_rest_plans_and_lands(laptop, rest_plan):
    r = rest_plan.report
    assert r.regularity == "d_sign"
    assert max(abs(e) for e in r.end_error) < 1e-7
    s = rest_plan.sample(np.linspace(0, rest_plan.duration, 2001))
    lo, hi = flatfall.Limits().theta3
    assert s.theta3.min() >= lo and s.theta3.max() <= hi
    # At rest at both ends: every rotor speed is zero there.
    assert np.abs(s.rotor_speeds[[0, -1]]).max() < 1e-6
    run = flatfall.simulate(
        laptop, rest_plan, controller="replan", initial_error=(d(1), d(-1), d(1), d(0.5))
    )
    assert run.summary.stopped is None
    assert max(abs(math.degrees(e)) for e in run.summary.final_error) < 0.1


def test_the_paper_pd_is_refused_on_a_rest_plan(laptop, rest_plan):
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.simulate(laptop, rest_plan, controller="pd")
    assert e.value.condition == "lambda3"
    assert "at the start and end it is at rest" in str(e.value)
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.monte_carlo(laptop, rest_plan, 2, controller="pd")
    assert "lambda3" in str(e.value)
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(laptop, laptop_drop(), regularity="flat_inverse")
    assert e.value.condition == "flat_map" and "the start is at rest" in str(e.value)


def test_actuator_limits_live_on_the_device(laptop):
    dev = laptop.with_actuators(**EC13)
    j = dev.J
    assert dev.accel_limits == pytest.approx([8.47e-3 / x for x in j])
    assert dev.max_speed == [27_000 * RPM] * 3
    assert pickle.loads(pickle.dumps(dev)) == dev and dev != laptop
    both = laptop.with_actuators(max_torque=(8.47e-3, None, None), max_accel=(100.0, 5.0, None))
    assert both.accel_limits == [100.0, 5.0, None]
    with pytest.raises(flatfall.ParameterError, match="max_torque"):
        laptop.with_actuators(max_torque=(0.0, None, None))


def test_a_plan_meets_the_motor_torques(laptop):
    dev = laptop.with_actuators(**EC13)
    p = flatfall.plan(dev, laptop_drop(drop_height=None, duration=12.0))
    lim = dev.accel_limits
    assert p.limits.rotor_accel == (lim[0], lim[1]) and p.limits.hinge_accel == lim[2]
    # Independently: central differences of the sampled speeds on a dense grid.
    t = np.linspace(0, p.duration, 8001)
    w = p.sample(t).rotor_speeds
    accel = np.abs(np.diff(w, axis=0) / np.diff(t)[:, None]).max(axis=0)
    for i in range(3):
        assert accel[i] <= lim[i] * (1 + 1e-3), (i, accel[i], lim[i])
        assert p.report.peak_accels[i] <= lim[i]


def test_motors_too_weak_are_refused_with_the_shortest_fall(laptop):
    dev = laptop.with_actuators(**EC13)
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(dev, laptop_drop())
    err = e.value
    assert err.condition == "actuator_limits"
    assert err.required_accel[1] > err.accel_limits[1]
    assert err.confirmed and err.min_duration > laptop_drop().duration
    assert err.min_drop_height == pytest.approx(9.81 * err.min_duration**2 / 2)
    for part in ("rotor 2 needs", "(27000 rpm)", "N m", "shortest fall found"):
        assert part in str(err), part
    # Confirmed: it plans there, within every limit.
    p = flatfall.plan(dev, laptop_drop(drop_height=None, duration=err.min_duration))
    assert all(a <= b for a, b in zip(p.report.peak_accels, dev.accel_limits))


def test_every_plan_status_pickles(laptop, rest_plan):
    at = rest_plan.sample(np.array([0.2]))
    tail = flatfall.Maneuver(
        start=tuple(float(getattr(at, k)[0]) for k in ("psi", "theta", "phi", "theta3")),
        end=(0, 0, 0, d(15)),
        start_rates=tuple(at.rates[0]),
        duration=rest_plan.duration - 0.2,
    )
    again = flatfall.replan(laptop, tail, rest_plan, 0.2)
    assert again.report.status == "feasible"
    for p in (rest_plan, again):
        q = pickle.loads(pickle.dumps(p))
        assert q.report.status == p.report.status
        assert q.report.regularity == p.report.regularity
        t = np.linspace(0, p.duration, 7)
        np.testing.assert_array_equal(q.sample(t).psi, p.sample(t).psi)


def test_scenarios_of_real_drops():
    sc = load(SCEN / "drop_from_rest.toml")
    assert sc.maneuver.start_rates == (0.0, 0.0, 0.0)
    desk = load(SCEN / "desk_drop.toml")
    assert desk.device.max_speed[1] == pytest.approx(2940 * RPM)
    assert desk.device.max_torque == [0.0023, 0.0553, 0.0023]
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(desk.device, desk.maneuver, desk.limits)
    assert e.value.condition == "actuator_limits" and e.value.confirmed


def test_cli_checks_a_rest_drop():
    out = subprocess.run(
        [sys.executable, "-m", "flatfall.cli", "check", str(SCEN / "drop_from_rest.toml")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert "regularity d_sign" in out.stdout and "paper's PD cannot fly it" in out.stdout


def test_mixed_ends_plan(laptop):
    # Moving at the start (Table I's reversed rates), at rest at the end, and the reverse.
    table = flatfall.Maneuver.paper_reversed()
    for start_rates, end_rates in [(table.start_rates, None), (None, table.end_rates)]:
        m = flatfall.Maneuver(
            start=table.start,
            end=table.end,
            start_rates=start_rates,
            end_rates=end_rates,
            duration=table.duration,
        )
        p = flatfall.plan(laptop, m)
        assert p.report.regularity == "d_sign"
        assert max(abs(e) for e in p.report.end_error) < 1e-7
        run = flatfall.simulate(laptop, p, controller="replan", initial_error=(d(1), 0, 0, 0))
        assert max(abs(math.degrees(e)) for e in run.summary.final_error) < 0.1


def test_cli_refuses_the_desk_drop_with_the_shortest_fall(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "flatfall.cli",
            "run",
            str(SCEN / "desk_drop.toml"),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2, out.stderr
    assert "actuator_limits" in out.stderr and "shortest fall found" in out.stderr
    assert "Traceback" not in out.stderr


def test_cli_skips_the_pd_on_a_rest_plan_and_says_why(tmp_path):
    text = (SCEN / "drop_from_rest.toml").read_text()
    path = tmp_path / "with_pd.toml"
    path.write_text(
        text.replace('controllers = ["replan", "adaptive"]', 'controllers = ["pd", "replan"]')
    )
    out = subprocess.run(
        [sys.executable, "-m", "flatfall.cli", "run", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert "note: pd not run: the paper's PD cannot fly this plan" in out.stderr
    assert "replan: final error (deg)" in out.stdout and "pd: final error" not in out.stdout
    assert "regularity                    d_sign" in out.stdout


def test_scenario_acceleration_limits():
    from flatfall.scenario import ScenarioError, loads

    base = (SCEN / "paper_reversed.toml").read_text()
    keys = "rotor_accel_rad_s2 = [500.0, 40.0]\nhinge_accel_rad_s2 = 90.0\n"
    sc = loads(base.replace("[limits]\n", "[limits]\n" + keys))
    assert sc.limits.rotor_accel == (500.0, 40.0) and sc.limits.hinge_accel == 90.0
    with pytest.raises(ScenarioError, match="max_torque_n_m"):
        loads(
            base.replace(
                '[device]\npreset = "paper_laptop"\n',
                '[device]\npreset = "paper_laptop"\n\n[device.actuators.rotor2]\n'
                'max_torque_n_m = "strong"\n',
            )
        )


def test_a_limit_on_one_rotor_survives_pickling_and_export():
    # A device speed limit on rotor 1 only: the plan's limits say so (the other rotor None),
    # and a pickled plan keeps it, in its limits and in its exported image.
    dev = flatfall.Device.paper_laptop().with_actuators(max_speed=[1e5, None, None])
    p = flatfall.plan(dev, flatfall.Maneuver.paper_reversed())
    assert p.limits.rotor_speed == (1e5, None) and p.limits.hinge_speed is None
    q = pickle.loads(pickle.dumps(p))
    assert q.limits == p.limits and q.export() == p.export()
    lim = flatfall.Limits(rotor_speed=[None, 300.0], rotor_accel=(50.0, None))
    assert lim.rotor_speed == (None, 300.0) and lim.rotor_accel == (50.0, None)
    assert pickle.loads(pickle.dumps(lim)) == lim
    assert flatfall.Limits().rotor_speed is None
    assert flatfall.Limits(rotor_speed=60).rotor_speed == (60.0, 60.0)
    with pytest.raises(flatfall.ParameterError, match="rotor_speed"):
        flatfall.Limits(rotor_speed=[1.0, 2.0, 3.0])
