"""Monte Carlo through Python: plan pickling, the result's figures against numpy, determinism,
executors (process pool, dask) giving the local result, exact replay of worst cases, bad
arguments, the scenario table and the CLI subcommand."""

import dataclasses
import json
import math
import multiprocessing
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import flatfall
from flatfall import cli, montecarlo
from flatfall.scenario import ScenarioError, loads

DEV = flatfall.Device.paper_laptop()
DISP = {
    "initial_error_deg": [0.3, 0.2, 0.2, 0.1],
    "mass_rel": 0.02,
    "com_m": 0.001,
    "lag_s": (0.0, 0.002),
    "sensor_noise_deg": 0.005,
}


@pytest.fixture(scope="module")
def plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


@pytest.fixture(scope="module")
def pd_result(plan):
    return flatfall.monte_carlo(DEV, plan, 12, dispersions=DISP, seed=3)


def assert_same_result(a, b):
    for k in montecarlo.RUN_KEYS:
        x, y = getattr(a, k), getattr(b, k)
        if k == "stop_reason":
            assert x == y
        else:
            assert x.dtype == y.dtype, k
            np.testing.assert_array_equal(x, y, err_msg=k)
    sa, sb = a.summary, b.summary
    for f in dataclasses.fields(sa):
        x, y = getattr(sa, f.name), getattr(sb, f.name)
        if f.name == "worst":
            assert [w.index for w in x] == [w.index for w in y]
            assert [w.final_error for w in x] == [w.final_error for w in y]
            assert [w.draw for w in x] == [w.draw for w in y]
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name
    assert a == b


# --- pickling ------------------------------------------------------------------------------


# Protocol 2 and later: Maneuver and Limits pickle by __getnewargs_ex__ (keyword arguments).
@pytest.mark.parametrize("protocol", range(2, pickle.HIGHEST_PROTOCOL + 1))
def test_plan_pickles_and_samples_bit_for_bit(plan, protocol):
    clone = pickle.loads(pickle.dumps(plan, protocol=protocol))
    assert type(clone) is flatfall.Plan and clone is not plan
    t = np.linspace(0.0, plan.duration, 1601)
    a, b = plan.sample(t), clone.sample(t)
    assert a.to_dict().keys() == b.to_dict().keys()
    for k, v in a.to_dict().items():
        assert v.tobytes() == getattr(b, k).tobytes(), k
    assert a == b
    assert clone.report == plan.report
    assert clone.device == plan.device == DEV
    assert clone.maneuver == plan.maneuver and clone.limits == plan.limits
    assert clone.coefficients.tobytes() == plan.coefficients.tobytes()
    assert plan.export() == clone.export()


def test_plans_of_other_options_pickle_too():
    m = flatfall.Maneuver.paper_reversed().time_scaled(1.2)
    lim = flatfall.Limits(theta3=(0.0, 1.6), hinge_speed=500.0)
    p = flatfall.plan(DEV, m, lim, objective="peak", samples=60, degree=5)
    q = pickle.loads(pickle.dumps(p))
    assert q.report == p.report and q.report.degree == 5
    t = np.linspace(0.0, p.duration, 301)
    assert p.sample(t).rotor_speeds.tobytes() == q.sample(t).rotor_speeds.tobytes()


def test_a_corrupted_plan_state_is_a_parameter_error(plan):
    fn, args = plan.__reduce__()
    assert fn is flatfall._core._restore_plan
    device, maneuver, limits, options, settings, coefficients, report = args
    assert settings == plan.settings
    with pytest.raises(flatfall.ParameterError, match="coefficients"):
        fn(device, maneuver, limits, options, settings, coefficients[:-1], report)
    with pytest.raises(flatfall.ParameterError, match="status"):
        fn(
            device,
            maneuver,
            limits,
            options,
            settings,
            coefficients,
            {**report, "status": "guessed"},
        )
    with pytest.raises(flatfall.ParameterError, match="energy"):
        fn(device, maneuver, limits, options, settings, coefficients, {**report, "energy": "x"})
    with pytest.raises(flatfall.ParameterError, match="family"):
        fn(device, maneuver, limits, ("splines", *options[1:]), settings, coefficients, report)
    with pytest.raises(TypeError, match="PlannerSettings"):
        fn(device, maneuver, limits, options, {"backoff": 1e-3}, coefficients, report)


# --- the result ----------------------------------------------------------------------------


def test_result_rows_and_summary_agree_with_numpy(pd_result):
    r, s = pd_result, pd_result.summary
    n = 12
    np.testing.assert_array_equal(r.index, np.arange(n))
    assert r.final_error.shape == (n, 4) and r.com_offset.shape == (n, 4, 3)
    assert r.success.dtype == np.bool_ and r.sensor_seed.dtype == np.uint64
    assert len(r.stop_reason) == n
    tol = math.radians(0.5)
    lo, hi = (0.0, math.pi / 2)
    within = (r.theta3_range[:, 0] >= lo) & (r.theta3_range[:, 1] <= hi)
    np.testing.assert_array_equal(r.theta3_within, within)
    expect = np.all(np.abs(r.final_error) <= tol, axis=1) & within & ~r.stopped
    np.testing.assert_array_equal(r.success, expect)
    assert s.runs == n and s.successes == int(expect.sum())
    assert s.success_rate == expect.mean()
    # The landing statistics are over the runs that landed (a stopped run has no landing).
    landed = r.final_error[~r.stopped]
    assert s.within_tolerance == int(np.all(np.abs(landed) <= tol, axis=1).sum())
    np.testing.assert_allclose(s.mean, landed.mean(axis=0), rtol=1e-12, atol=0)
    np.testing.assert_allclose(s.std, landed.std(axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(
        s.abs_percentiles,
        np.percentile(np.abs(landed), s.percentile_levels, axis=0),
        rtol=1e-12,
    )
    # psi wrapped to (-pi, pi]; the mass factors and lags follow the dispersions.
    assert np.all(np.abs(r.final_error[:, 0]) <= math.pi)
    assert np.all((r.lag >= 0.0) & (r.lag <= 0.002))
    assert np.all(r.mass_factor != 1.0)
    assert np.all(np.abs(np.degrees(r.initial_error)) < 6 * np.array([0.3, 0.2, 0.2, 0.1]))
    # The worst cases: failures first, then by the largest |landing error|.
    key = [(bool(r.success[i]), -np.abs(r.final_error[i]).max(), i) for i in range(n)]
    assert [w.index for w in s.worst] == [k[2] for k in sorted(key)[:5]]
    assert s.controller == "pd" and s.seed == 3 and s.dispersions == DISP


def test_the_paper_pd_leaves_the_theta3_limits(pd_result):
    # docs/theory.md §5: the PD corrects psi only through the tiny lambda3, so theta3 swings far.
    r = pd_result
    assert r.summary.successes == 0
    assert np.abs(r.theta3_range).max() > math.pi


def test_same_seed_same_result_other_seed_other_draws(plan, pd_result):
    again = flatfall.monte_carlo(DEV, plan, 12, dispersions=DISP, seed=3, threads=1)
    assert_same_result(pd_result, again)
    other = flatfall.monte_carlo(DEV, plan, 12, dispersions=DISP, seed=4)
    assert not np.array_equal(other.initial_error, pd_result.initial_error)
    # A longer study starts with the same runs.
    longer = flatfall.monte_carlo(DEV, plan, 14, dispersions=DISP, seed=3)
    np.testing.assert_array_equal(longer.final_error[:12], pd_result.final_error)


def test_no_dispersions_is_the_nominal_loop_every_time(plan):
    r = flatfall.monte_carlo(DEV, plan, 3, dispersions={})
    assert np.all(r.final_error == r.final_error[0])
    nominal = flatfall.simulate(DEV, plan).summary.final_error
    assert tuple(r.final_error[0]) == nominal
    assert np.all(r.mass_factor == 1.0) and np.all(r.lag == 0.0)


def test_a_worst_case_replays_exactly_with_simulate(plan, pd_result):
    for w in pd_result.summary.worst[:2]:
        kw = w.simulate_kwargs
        assert kw["plant"] != DEV
        run = flatfall.simulate(DEV, plan, **kw)
        assert run.summary.final_error == w.final_error
        assert run.summary.theta3_range == w.theta3_range
        assert tuple(run.summary.peak_speeds) == w.peak_speeds


def test_replanning_runs_and_replays(plan):
    disp = {"initial_error_deg": 0.3, "sensor_noise_deg": 0.002}
    r = flatfall.monte_carlo(DEV, plan, 2, dispersions=disp, controller="replan", seed=1)
    assert np.all(r.replans > 0)
    # Replanning corrects the initial error within the tolerance (theta3 may graze 90 deg).
    assert np.all(np.abs(np.degrees(r.final_error)) < 0.5)
    w = r.summary.worst[0]
    run = flatfall.simulate(DEV, plan, **w.simulate_kwargs)
    assert run.summary.final_error == w.final_error
    assert run.summary.replans == r.replans[w.index]


# --- executors -----------------------------------------------------------------------------


def test_a_process_pool_gives_the_local_result(plan, pd_result):
    # Fork: the children inherit a process whose rayon threads ran; each call starts its own
    # pool, so they must still work. Spawn: everything arrives by pickle.
    for method in ("fork", "spawn"):
        ctx = multiprocessing.get_context(method)
        with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
            r = flatfall.monte_carlo(
                DEV, plan, 12, dispersions=DISP, seed=3, executor=ex, batch_size=5, threads=1
            )
        assert_same_result(pd_result, r)


def test_any_executor_and_batch_size_give_the_local_result(plan, pd_result):
    with ThreadPoolExecutor(max_workers=3) as ex:
        for size in (1, 7, 100):
            r = flatfall.monte_carlo(
                DEV, plan, 12, dispersions=DISP, seed=3, executor=ex, batch_size=size
            )
            assert_same_result(pd_result, r)


def test_a_dask_cluster_gives_the_local_result(plan, pd_result):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = flatfall.monte_carlo(
            DEV,
            plan,
            12,
            dispersions=DISP,
            seed=3,
            executor=client.get_executor(),
            batch_size=4,
            threads=1,
        )
    assert_same_result(pd_result, r)


# --- bad arguments -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n=0), r"n \(the number of runs\) must be in \[1, 10000000\], got 0"),
        (dict(n=-3), "got -3"),
        (dict(n=2.5), "must be an integer"),
        (dict(controller="lqr"), "'pd', 'replan', 'adaptive', got 'lqr'"),
        (dict(seed=-1), r"seed must be in \[0"),
        (dict(tolerance=0.0), "tolerance must be positive, got 0.0"),
        (dict(theta3_slack=-0.1), "theta3_slack must be >= 0, got -0.1"),
        (dict(dispersions={"mass_rel": -0.01}), r"'mass_rel'.*>= 0, got -0.01"),
        (dict(dispersions={"initial_error_deg": [1, 1, -2, 1]}), r"\[2\].*got -2"),
        (dict(dispersions={"initial_error_deg": [1, 1]}), "4 numbers, got 2"),
        (dict(dispersions={"lag_s": (0.02, 0.01)}), "lo = 0.02 > hi = 0.01"),
        (dict(dispersions={"lag_s": -0.01}), "lo = -0.01"),
        (dict(dispersions={"com_m": float("nan")}), "finite"),
        (dict(dispersions={"sensor_noise": 0.1}), "unknown dispersion key 'sensor_noise'"),
        (dict(dispersions=[0.1]), "a dict, a preset name or None"),
        (dict(batch_size=0, executor=ThreadPoolExecutor(1)), "batch_size must be >= 1"),
        (dict(batch_size=0), "batch_size must be >= 1"),
        (
            dict(tolerance=5.0),
            r"tolerance = 5\.0 rad is more than half a turn and looks like degrees",
        ),
        (
            dict(theta3_slack=90.0),
            r"theta3_slack = 90\.0 rad is more than half a turn and looks like degrees.*"
            r"math\.radians\(90\.0\) = 1\.570796 rad",
        ),
        (dict(threads=0), r"threads must be in \[1, 4096\], got 0"),
        (dict(dt=-1e-3), "dt must be in"),
    ],
)
def test_bad_arguments_are_parameter_errors_with_numbers(plan, kwargs, match):
    kw = {"n": 2, **kwargs}
    n = kw.pop("n")
    with pytest.raises(flatfall.ParameterError, match=match):
        flatfall.monte_carlo(DEV, plan, n, **kw)


def test_wrong_types_are_type_errors(plan):
    with pytest.raises(TypeError, match="Device"):
        flatfall.monte_carlo("laptop", plan, 2)
    with pytest.raises(TypeError, match="Plan"):
        flatfall.monte_carlo(DEV, None, 2)
    with pytest.raises(TypeError, match="Executor"):
        flatfall.monte_carlo(DEV, plan, 2, executor=object())


def test_too_wide_mass_dispersion_is_reported_not_looped_on(plan):
    # A 1000 % mass sigma: about half of the draws per body are negative, and 1000 draws
    # of four bodies always find a valid device; the rejections are counted.
    r = flatfall.monte_carlo(DEV, plan, 2, dispersions={"mass_rel": 10.0})
    assert r.rejected.sum() > 0 and np.all(r.mass_factor > 0)
    assert r.summary.rejected_draws == r.rejected.sum()


def test_core_runner_rejects_bad_indices(plan):
    with pytest.raises(flatfall.ParameterError, match="got -1"):
        flatfall._core._monte_carlo_runs(DEV, plan, [0, -1])
    with pytest.raises(flatfall.ParameterError, match="at least one"):
        flatfall._core._monte_carlo_runs(DEV, plan, [])


# --- scenario table and CLI ----------------------------------------------------------------

SCENARIO = """
name = "mc"
[device]
preset = "paper_laptop"
[maneuver]
duration_s = 0.8
start_deg = [30.0, 20.0, 20.0, 5.0]
end_deg = [0.0, 0.0, 0.0, 10.0]
start_rates_deg_s = [-0.0573, -0.0573, -0.0573]
end_rates_deg_s = [-0.0573, -0.0573, -0.0573]
[montecarlo]
initial_error_deg = 0.2
mass_rel = 0.01
com_m = 0.0005
lag_s = [0.0, 0.0005]
sensor_noise_deg = [0.001, 0.001, 0.001, 0.002]
tolerance_deg = 1.0
theta3_slack_deg = 0.1
"""


def test_the_scenario_montecarlo_table():
    sc = loads(SCENARIO, "mc.toml")
    mc = sc.montecarlo
    assert mc.dispersions == {
        "initial_error_deg": 0.2,
        "sensor_noise_deg": [0.001, 0.001, 0.001, 0.002],
        "mass_rel": 0.01,
        "com_m": 0.0005,
        "lag_s": [0.0, 0.0005],
    }
    assert mc.tolerance == pytest.approx(math.radians(1.0))
    assert mc.theta3_slack == pytest.approx(math.radians(0.1))
    assert montecarlo.core_dispersions(mc.dispersions)["lag"] == (0.0, 0.0005)
    assert loads(SCENARIO.split("[montecarlo]")[0], "x.toml").montecarlo is None


def test_the_montecarlo_table_takes_every_dispersion_of_the_python_api():
    # Every key monte_carlo accepts, in its own units: the realistic preset and a gyro-only
    # attitude with a release estimate error, as a scenario writes them.
    disp = {**montecarlo.REALISTIC_DISPERSIONS, "attitude": "gyro", "release_error_deg": 0.3}
    assert set(disp) == set(montecarlo.DISPERSION_KEYS)

    def toml(v):
        return json.dumps(list(v) if isinstance(v, tuple) else v)

    table = "".join(f"{k} = {toml(v)}\n" for k, v in disp.items())
    sc = loads(SCENARIO.split("[montecarlo]")[0] + "[montecarlo]\n" + table, "mc.toml")
    assert montecarlo.core_dispersions(sc.montecarlo.dispersions) == (
        montecarlo.core_dispersions(disp)
    )


@pytest.mark.parametrize(
    "line, match",
    [
        ("mass_rel_pct = 1.0", r"line 12: key 'montecarlo.mass_rel_pct': unknown key"),
        ("mass_rel = -1.0", r"line 12: key 'montecarlo.mass_rel'.*>= 0, got -1.0"),
        ("lag_s = [0.01, 0.001]", r"line 12: key 'montecarlo.lag_s'.*lo <= hi"),
        ("initial_error_deg = [1.0, 2.0]", r"line 12: key 'montecarlo.initial_error_deg'"),
        ("tolerance_deg = 0.0", r"line 12: key 'montecarlo.tolerance_deg'.*\(0, 180\] deg"),
        ("tolerance_deg = 200.0", r"line 12: key 'montecarlo.tolerance_deg'.*got 200.0"),
        ("theta3_slack_deg = 400.0", r"line 12: key 'montecarlo.theta3_slack_deg'.*\[0, 180\] deg"),
        ("gyro_noise_deg_s = -0.1", r"line 12: key 'montecarlo.gyro_noise_deg_s'.*>= 0, got -0.1"),
        ("attitude = 'compass'", r"line 12: key 'montecarlo.attitude'.*'direct' or 'gyro'"),
        ("release_error_deg = true", r"line 12: key 'montecarlo.release_error_deg'.*a number"),
    ],
)
def test_bad_montecarlo_keys_name_the_key_and_line(line, match):
    head = SCENARIO.split("[montecarlo]")[0]
    with pytest.raises(ScenarioError, match=match):
        loads(head + "[montecarlo]\n" + line + "\n", "bad.toml")


def test_cli_montecarlo_writes_the_statistics_and_the_histogram(tmp_path, capsys):
    path = tmp_path / "mc.toml"
    path.write_text(SCENARIO)
    out = tmp_path / "out"
    args = ["montecarlo", str(path), "-n", "2", "--controller", "both", "--seed", "5"]
    code = cli.main([*args, "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "success" in text and "pd" in text and "replan" in text
    report = json.loads((out / "montecarlo.json").read_text())
    assert report["runs"] == 2 and report["seed"] == 5
    assert set(report["controllers"]) == {"pd", "replan"}
    for c in report["controllers"].values():
        assert c["runs"] == 2 and len(c["worst"]) == 2
        assert {"index", "final_error_deg", "draw"} <= set(c["worst"][0])
        assert len(c["worst"][0]["draw"]["com_offset_m"]) == 4
        past = c["theta3_past_limits_deg"]
        assert 0.0 <= past["p50"] <= past["p100"]
    pytest.importorskip("matplotlib")
    assert (out / "montecarlo_hist.png").stat().st_size > 10_000


def test_cli_montecarlo_bad_arguments_exit_1(tmp_path, capsys):
    path = tmp_path / "mc.toml"
    path.write_text(SCENARIO)
    assert cli.main(["montecarlo", str(path), "-n", "0", "--out", str(tmp_path)]) == 1
    assert "-n must be a positive number of runs, got 0" in capsys.readouterr().err
    path.write_text(SCENARIO + "bogus = 1\n")
    assert cli.main(["montecarlo", str(path), "-n", "1", "--out", str(tmp_path)]) == 1
    assert "montecarlo.bogus" in capsys.readouterr().err


def test_adaptive_sensor_keys_for_another_loop_are_warned_of(plan):
    disp = {"gyro_bias_deg_s": 30.0, "attitude": "gyro", "mass_rel": 0.01}
    with pytest.warns(flatfall.FlatfallWarning, match=r"gyro_bias_deg_s, attitude are for the"):
        flatfall.monte_carlo(DEV, plan, 2, dispersions=disp, controller="replan")
    # A preset serves every loop: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error", flatfall.FlatfallWarning)
        flatfall.monte_carlo(DEV, plan, 2, dispersions="realistic", controller="replan")


def test_a_plan_near_d_zero_is_warned_of_with_its_bands_share(plan):
    # Released 0.7 deg from D = 0 (|D|/|A n| = 0.013 at phi = -6 deg): the plan comes within
    # 0.0036 of it; Table I reversed keeps farther, and is not warned of.
    near = flatfall.plan(
        DEV,
        flatfall.Maneuver(
            drop_height=1.5,
            start=np.radians([25.0, 0.0, -6.0, 30.0]),
            end=np.radians([0.0, 0.0, 0.0, 15.0]),
        ),
    )
    closest = near.report.min_abs_d
    assert closest < 0.01
    with pytest.warns(flatfall.FlatfallWarning, match="singular set D = 0") as caught:
        flatfall.monte_carlo(DEV, near, 2, controller="replan")
    (note,) = [str(w.message) for w in caught if "singular set" in str(w.message)]
    assert f"|D|/|A n| = {closest:.3g}" in note
    assert "as few as 3 in 10 on one device" in note
    assert plan.report.min_abs_d >= montecarlo.NEAR_SINGULAR_D
    with warnings.catch_warnings():
        warnings.simplefilter("error", flatfall.FlatfallWarning)
        flatfall.monte_carlo(DEV, plan, 2)


def test_gather_stops_when_its_cluster_cannot_run_the_batches(monkeypatch):
    import threading

    monkeypatch.setattr(montecarlo, "WATCH_S", 0.05)
    release = threading.Event()

    def batch():
        release.wait()
        return {"index": np.arange(1)}

    with ThreadPoolExecutor(1) as pool:
        stuck = [pool.submit(batch)]
        with pytest.raises(ConnectionError, match="no worker"):
            montecarlo.gather(stuck, 1, None, lambda: "no worker left")
        release.set()
    # A batch cancelled by someone else (a scheduler that went away) is a ConnectionError.
    release.clear()
    with ThreadPoolExecutor(1) as pool:
        futures = [pool.submit(batch), pool.submit(batch)]
        futures[1].cancel()
        release.set()
        with pytest.raises(ConnectionError, match="cancelled a batch that flatfall did not"):
            montecarlo.gather(futures, 2, None)


def test_a_dask_cluster_without_workers_is_reported_after_the_grace(monkeypatch):
    class Client:
        def __init__(self):
            self.workers = {}

        def scheduler_info(self):
            return {"workers": self.workers}

    client = Client()
    watch = montecarlo.cluster_watch(client)
    assert watch is not None and montecarlo.cluster_watch(ThreadPoolExecutor(1)) is None
    assert watch() is None  # the grace starts
    monkeypatch.setattr(montecarlo, "WORKERLESS_S", 0.0)
    assert "has had no worker for 0 s" in watch()
    client.workers = {"tcp://w": {}}
    assert watch() is None
