"""The adaptive closed loop through Python: a plant the model gets wrong, its identification
reported in the summary, the realistic preset (equal to the core's), a Monte Carlo smoke
study, exact replay of a worst case, bad arguments and the CLI's --dispersions."""

import json
import math
import pathlib

import numpy as np
import pytest

import flatfall
from flatfall import _core, cli, montecarlo

DEV = flatfall.Device.paper_laptop()
SCEN = pathlib.Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


def heavier_lid() -> flatfall.Device:
    """The laptop with its lid 6 % heavier and its base's centre of mass 1.5 mm off."""
    mass = np.array([1.0, 1.0, 1.0, 1.06])
    com = np.zeros((4, 3))
    com[0] = (0.0015, -0.0015, 0.0)
    return _core._monte_carlo_plant(DEV, mass, com)


def landing_deg(run, plan) -> float:
    e = np.asarray(run.summary.final_error)
    return float(np.degrees(np.abs(e)).max())


def test_adaptive_identifies_and_lands_where_replanning_does_not(plan):
    truth = heavier_lid()
    kwargs = {
        "plant": truth,
        "initial_error": (0.01, -0.01, 0.01, 0.005),
        "actuator_lag": (0.002, 0.003, 0.004),
        "sensor_noise": math.radians(0.02),
        "seed": 4,
    }
    adaptive = flatfall.simulate(
        DEV,
        plan,
        controller="adaptive",
        gyro_noise=3e-3,
        gyro_bias=(1e-3, -1e-3, 5e-4),
        speed_resolution=0.1,
        hinge_resolution=math.radians(0.01),
        **kwargs,
    )
    replan = flatfall.simulate(DEV, plan, controller="replan", **kwargs)
    s = adaptive.summary.identification
    assert replan.summary.identification is None
    assert landing_deg(adaptive, plan) < 0.5
    assert landing_deg(replan, plan) > 3 * landing_deg(adaptive, plan)
    # The summary's identification, checked against the plant it was run on.
    k_true = np.asarray(s.true_k)
    k_nominal = np.linalg.solve(DEV.A, DEV.B)
    np.testing.assert_allclose(DEV.K, k_nominal, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(k_true, np.linalg.solve(truth.A, truth.B), rtol=1e-12)
    np.testing.assert_array_equal(k_true, truth.K)
    k_id = np.asarray(s.identified_k)
    err = np.linalg.norm(k_id - k_true) / np.linalg.norm(k_true)
    assert err == pytest.approx(s.k_error, rel=1e-9)
    assert err < 0.1 * np.linalg.norm(k_nominal - k_true) / np.linalg.norm(k_true)
    assert s.trusted_at is not None and 0.0 <= s.trusted_at < plan.duration
    np.testing.assert_allclose(s.time_constants, (0.002, 0.003, 0.004), rtol=0.05)
    assert s.true_time_constants == pytest.approx((0.002, 0.003, 0.004))
    bias_error = np.abs(np.asarray(s.gyro_bias_estimate) - (1e-3, -1e-3, 5e-4))
    assert np.all(bias_error <= 4 * s.gyro_bias_std), (bias_error, s.gyro_bias_std)
    summary = adaptive.summary
    assert summary.replans > 10 and isinstance(summary.replan_rejections, list)
    # H = 0 on the plant along the run; the nominal model's H is not (mismatch).
    assert summary.peak_momentum < 1e-9 < summary.peak_model_momentum
    # The dict keeps the identification's keys beside the summary's, as before the classes.
    flat = summary.to_dict()
    assert flat["k_error"] == s.k_error and "identification" not in flat


def test_gyro_attitude_lands_within_the_release_estimate(plan):
    """With the attitude integrated from the gyro, what no sensor sees -- the release
    estimate's error -- stays in the landing: the loop lands its estimate, which is off the
    truth by the rotation it started off by (a constant offset in the inertial frame: both
    turn by the same body rates)."""
    rotation = pytest.importorskip("scipy.spatial.transform").Rotation
    release = (0.004, -0.003, 0.002)
    start = np.asarray(plan.maneuver.start[:3])
    offset = rotation.from_euler("XYZ", start + release) * rotation.from_euler("XYZ", start).inv()
    run = flatfall.simulate(
        DEV,
        plan,
        controller="adaptive",
        gyro_noise=1e-5,
        attitude="gyro",
        release_error=release,
    )
    final = np.asarray(run.posture[-1][:3])
    end = np.asarray(plan.maneuver.end[:3])
    miss = rotation.from_euler("XYZ", final) * rotation.from_euler("XYZ", end).inv()
    assert miss.magnitude() == pytest.approx(offset.magnitude(), rel=0.05, abs=5e-5)
    # The same run with an exact release estimate lands.
    exact = flatfall.simulate(DEV, plan, controller="adaptive", gyro_noise=1e-5, attitude="gyro")
    assert landing_deg(exact, plan) < 0.01


def test_presets_equal_the_cores():
    for name, preset in montecarlo.PRESETS.items():
        ours = montecarlo.core_dispersions(preset)
        core = _core._dispersion_preset(name)
        assert ours.keys() == core.keys()
        for k, v in core.items():
            if isinstance(v, str):
                assert ours[k] == v, k
            else:
                np.testing.assert_allclose(ours[k], v, rtol=1e-12, err_msg=k)
    assert montecarlo.core_dispersions("realistic") == montecarlo.core_dispersions(
        montecarlo.REALISTIC_DISPERSIONS
    )


def test_monte_carlo_smoke_and_exact_replay(plan):
    r = flatfall.monte_carlo(DEV, plan, 50, dispersions="realistic", controller="adaptive", seed=11)
    s = r.summary
    assert s.success_rate >= 0.94, s
    assert np.all(np.isfinite(r.k_error)) and np.median(r.k_error) < 0.01
    assert r.time_constants.shape == (50, 3)
    np.testing.assert_allclose(r.time_constants, r.lag, atol=5e-4)
    assert s.dispersions == montecarlo.REALISTIC_DISPERSIONS
    worst = s.worst[0]
    again = flatfall.simulate(DEV, plan, **worst.simulate_kwargs)
    np.testing.assert_array_equal(
        np.asarray(again.summary.final_error), np.asarray(worst.final_error)
    )


def test_bad_arguments(plan):
    with pytest.raises(flatfall.ParameterError, match="'adaptive'"):
        flatfall.simulate(DEV, plan, controller="adaptiv")
    with pytest.raises(flatfall.ParameterError, match="attitude must be 'direct' or 'gyro'"):
        flatfall.simulate(DEV, plan, controller="adaptive", attitude="compass")
    with pytest.raises(flatfall.ParameterError, match="gyro_noise"):
        flatfall.simulate(DEV, plan, controller="adaptive", gyro_noise=-1.0)
    with pytest.raises(flatfall.ParameterError, match="unknown dispersion preset 'real'"):
        flatfall.monte_carlo(DEV, plan, 2, dispersions="real")
    with pytest.raises(flatfall.ParameterError, match="attitude"):
        flatfall.monte_carlo(DEV, plan, 2, dispersions={"attitude": "sun"})
    with pytest.raises(flatfall.ParameterError, match="gyro_bias_deg_s"):
        flatfall.monte_carlo(DEV, plan, 2, dispersions={"gyro_bias_deg_s": -0.1})
    with pytest.raises(flatfall.ParameterError, match="one of 'pd', 'replan', 'adaptive'"):
        flatfall.monte_carlo(DEV, plan, 2, controller="robust")


def test_cli_montecarlo_realistic_preset(tmp_path, capsys):
    out = tmp_path / "mc"
    code = cli.main(
        [
            "-q",
            "montecarlo",
            str(SCEN / "paper_reversed.toml"),
            "-n",
            "4",
            "--controller",
            "adaptive",
            "--dispersions",
            "realistic",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    report = json.loads((out / "montecarlo.json").read_text())
    assert report["dispersions"] == json.loads(json.dumps(montecarlo.REALISTIC_DISPERSIONS))
    assert list(report["controllers"]) == ["adaptive"]
    assert "adaptive" in capsys.readouterr().out
    assert cli.main(["montecarlo", str(SCEN / "paper_reversed.toml"), "--dispersions", "x"]) != 0
