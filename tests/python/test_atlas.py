"""The drop atlas through Python: cells against single plan calls, cells refuted by the psi
reach bound left unsolved, executors (threads, a dask cluster) giving the local result, the
Dataset, NetCDF and CSV files, grid specs and their errors, and the CLI subcommand."""

import csv
import importlib.util
import math
import pathlib
import signal
import sys
import textwrap
import time
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from interrupts import interruptible

import flatfall
from flatfall import cli
from flatfall.atlas import (
    AXES,
    LEGEND,
    STATUSES,
    AtlasResult,
    GridSpecError,
    atlas_result,
    cell_edges,
    grid_axes,
    heat_maps,
    parse_grid,
)

SCENARIO = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "drop_from_rest.toml"
DEV = flatfall.Device.paper_laptop()
TABLE = flatfall.Maneuver.paper_reversed()
# Table I reversed released at theta 10, 20, 30 deg and phi -20, 20 deg: the cells at
# phi = -20 deg lie across D = 0 from the end, the others plan in a few QPs.
TABLE_GRID = "theta=10:30:3,phi=-20:20:2"

# Sweep case 141 of the stress example under |theta| <= 70 deg (tests/planner.rs): its turns
# of psi are bounded, so release headings -70 and -20 deg are out of reach for D-monotone
# paths, while 80 deg plans.
CASE_141 = flatfall.Maneuver(
    duration=0.8122662295872565,
    start=(-0.150793088, -0.266432509, -0.052997672, 0.465485515),
    end=(-0.017752824, -0.034896572, -0.047753379, 0.995413234),
    start_rates=(-9.387121709980527e-6, 0.0014911793653635734, -0.036330245),
    end_rates=(0.02456887357866626, 0.03608500258704973, -0.048372022),
)
EULER_70 = flatfall.Limits(euler_margin=math.radians(20))
REACH = dict(regularity="flat_inverse", max_iterations=40)


@pytest.fixture(scope="module")
def table():
    return atlas_result(DEV, TABLE, grid=TABLE_GRID)


def assert_same(a: AtlasResult, b: AtlasResult):
    for k in AXES:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    cell = ("status", "qp_solves", "peak_speeds", "peak_accels", "energy", "min_abs_d")
    for k in (*cell, "shortest_fall"):
        assert getattr(a, k).dtype == getattr(b, k).dtype, k
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.condition.tolist() == b.condition.tolist()
    assert a.duration == b.duration


def cell_maneuver(template, theta, phi, psi, theta3):
    return flatfall.Maneuver(
        start=(psi, theta, phi, theta3),
        end=template.end,
        start_rates=template.start_rates,
        end_rates=template.end_rates,
        duration=template.duration,
    )


def test_cells_agree_with_single_plan_calls(table):
    assert table.shape == (3, 2, 1, 1)
    np.testing.assert_allclose(np.degrees(table.theta), [10, 20, 30])
    assert table.psi[0] == TABLE.start[0] and table.theta3[0] == TABLE.start[3]
    for idx in np.ndindex(*table.shape):
        m = cell_maneuver(TABLE, *(getattr(table, k)[i] for k, i in zip(AXES, idx)))
        try:
            p = flatfall.plan(DEV, m)
        except flatfall.InfeasibleError as e:
            assert STATUSES[table.status[idx]] == "singular"
            assert e.condition == table.condition[idx] == "input_transform"
            assert table.qp_solves[idx] == 0
            assert np.isnan(table.peak_speeds[idx]).all() and np.isnan(table.energy[idx])
            assert np.isnan(table.min_abs_d[idx])
            continue
        r = p.report
        assert STATUSES[table.status[idx]] == "planned", idx
        np.testing.assert_allclose(table.peak_speeds[idx], r.peak_speeds, rtol=1e-9)
        np.testing.assert_allclose(table.peak_accels[idx], r.peak_accels, rtol=1e-9)
        np.testing.assert_allclose(table.energy[idx], r.energy, rtol=1e-9)
        np.testing.assert_allclose(table.min_abs_d[idx], r.min_abs_d, rtol=1e-9)
        assert table.qp_solves[idx] == r.qp_solves
        assert np.isnan(table.shortest_fall[idx])
    assert table.counts() == {**dict.fromkeys(STATUSES, 0), "planned": 3, "singular": 3}
    assert table.coverage() == 0.5


def test_the_atlas_plans_its_cells_with_the_settings_given():
    # A coarser stall test (fewer SCP iterations from rest): each cell is still what a
    # single plan call with the same settings says, and the settings change the plans.
    settings = flatfall.PlannerSettings(stall_tol=1e-3, loose_stall_iterations=5)
    end = [0.0, 0.0, 0.0, math.radians(15)]
    grid = "theta=-20:20:2,phi=10:10:1,psi=25:25:1,theta3=30:30:1"
    quick = atlas_result(DEV, end, grid=grid, drop_height=1.5, settings=settings)
    full = atlas_result(DEV, end, grid=grid, drop_height=1.5)
    assert (quick.status == full.status).all() and (quick.status == 0).all()
    assert (quick.qp_solves < full.qp_solves).all(), (quick.qp_solves, full.qp_solves)
    for idx in np.ndindex(*quick.shape):
        m = flatfall.Maneuver(
            duration=math.sqrt(2 * 1.5 / 9.81),
            start=[quick.psi[idx[2]], quick.theta[idx[0]], quick.phi[idx[1]], quick.theta3[idx[3]]],
            end=end,
        )
        r = flatfall.plan(DEV, m, settings=settings).report
        np.testing.assert_allclose(quick.peak_speeds[idx], r.peak_speeds, rtol=1e-9)
        np.testing.assert_allclose(quick.energy[idx], r.energy, rtol=1e-9)
        assert quick.qp_solves[idx] == r.qp_solves


def test_cells_outside_the_psi_reach_bound_are_not_solved():
    r = atlas_result(
        DEV, CASE_141, EULER_70, grid={"psi": np.radians([-70.0, -20.0, 80.0])}, **REACH
    )
    names = [STATUSES[s] for s in r.status.ravel()]
    assert names == ["psi_unreachable", "psi_unreachable", "planned"]
    assert r.qp_solves.ravel()[:2].tolist() == [0, 0]
    assert r.qp_solves.ravel()[2] > 0
    assert r.condition.ravel()[:2].tolist() == ["psi_turn", "psi_turn"]
    # The bound and the plan call say the same (the plan call solves first, then refutes).
    far = cell_maneuver(
        CASE_141, CASE_141.start[1], CASE_141.start[2], math.radians(-20), CASE_141.start[3]
    )
    assert not flatfall.psi_reach(DEV, far, EULER_70).reachable
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(DEV, far, EULER_70, **REACH)
    assert e.value.condition == "psi_turn"


def test_executors_give_the_local_result(table):
    with ThreadPoolExecutor(max_workers=3) as ex:
        for size in (1, 4):
            seen: list[tuple[int, int]] = []
            r = atlas_result(
                DEV,
                TABLE,
                grid=TABLE_GRID,
                executor=ex,
                chunk_size=size,
                threads=1,
                progress=lambda d, n, seen=seen: seen.append((d, n)),
            )
            assert_same(table, r)
            assert seen[-1] == (6, 6)


def test_warm_starts_along_theta_are_the_same_locally_and_in_chunks():
    local = atlas_result(DEV, TABLE, grid=TABLE_GRID, warm_start="along_theta")
    with ThreadPoolExecutor(max_workers=2) as ex:
        chunked = atlas_result(
            DEV, TABLE, grid=TABLE_GRID, warm_start="along_theta", executor=ex, chunk_size=1
        )
    assert_same(local, chunked)
    # Along the line phi = 20 deg: the first cell cold, the next from its plan.
    th = local.theta
    first = flatfall.plan(DEV, cell_maneuver(TABLE, th[0], local.phi[1], *TABLE.start[::3]))
    second = flatfall.plan(
        DEV, cell_maneuver(TABLE, th[1], local.phi[1], *TABLE.start[::3]), warm_start=first
    )
    np.testing.assert_allclose(local.peak_speeds[1, 1, 0, 0], second.report.peak_speeds, rtol=1e-9)


def test_a_dask_cluster_gives_the_local_result(table, tmp_path):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        r = atlas_result(DEV, TABLE, grid=TABLE_GRID, executor=client, chunk_size=2, threads=1)
        # The CLI on the same cluster, through its scheduler's address.
        out = tmp_path / "dask"
        argv = ["-q", "atlas", str(SCENARIO), "--out", str(out), "--grid", "theta=20,phi=-20"]
        assert cli.main([*argv, "--scheduler", cluster.scheduler_address]) == cli.EXIT_OK
    assert_same(table, r)
    assert "1 singular (input_transform 1)" in (out / "summary.txt").read_text()


def test_the_dataset_and_its_files(table, tmp_path, monkeypatch):
    xr = pytest.importorskip("xarray")
    assert isinstance(flatfall.atlas(DEV, TABLE, grid="theta=20,phi=-20"), xr.Dataset)
    ds = table.to_dataset()
    assert tuple(ds["status"].dims) == AXES
    assert ds["status"].attrs["legend"] == LEGEND
    assert LEGEND.startswith("0: planned, 1: refused_precheck, 2: singular, 3: psi_unreachable")
    for a in ("rotor1", "rotor2", "hinge"):
        np.testing.assert_array_equal(
            ds[f"peak_speed_{a}"].values,
            table.peak_speeds[..., ("rotor1", "rotor2", "hinge").index(a)],
        )
    assert_same(table, AtlasResult.from_dataset(ds))
    # Both engines round-trip every array and its dtype: netCDF4 where it is installed,
    # else scipy's NetCDF 3 (no int64, no strings), which CI has.
    engines = []
    with monkeypatch.context() as m:
        for hidden in ([], ["netCDF4"]):
            for module in hidden:
                m.setitem(sys.modules, module, None)
            path = tmp_path / f"atlas_{len(hidden)}.nc"
            engine = table.write_netcdf(path)
            assert engine in ("netcdf4", "scipy")
            engines.append(engine)
            with xr.open_dataset(path, engine=engine) as back:
                assert_same(table, AtlasResult.from_dataset(back.load()))
    assert engines[-1] == "scipy"
    table.write_csv(tmp_path / "atlas.csv")
    rows = list(csv.DictReader(open(tmp_path / "atlas.csv")))
    assert len(rows) == 6
    assert [float(r["theta_deg"]) for r in rows] == [10, 10, 20, 20, 30, 30]
    assert rows[1]["status_name"] == "planned" and rows[0]["condition"] == "input_transform"
    assert float(rows[1]["peak_speed_rotor1_rad_s"]) == table.peak_speeds[0, 1, 0, 0, 0]
    assert float(rows[1]["min_abs_d"]) == table.min_abs_d[0, 1, 0, 0]
    assert math.isnan(float(rows[0]["min_abs_d"]))


def test_without_xarray_the_result_says_what_is_missing(table, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    r = flatfall.atlas(DEV, TABLE, grid="theta=20,phi=-20")
    assert isinstance(r, AtlasResult)
    with pytest.raises(ImportError, match="needs the 'xarray' package"):
        r.to_dataset()
    assert table.write_netcdf("unused.nc") is None


def test_grid_specs_are_degrees_and_fill_the_rest_from_the_release():
    g = parse_grid("theta=-30:30:7, phi=5,psi=0:0:1")
    np.testing.assert_allclose(np.degrees(g["theta"]), np.arange(-30, 31, 10))
    assert set(g) == {"theta", "phi", "psi"}
    axes = grid_axes("phi=5", (0.1, 0.2, 0.3, 0.4))
    assert axes["psi"].tolist() == [0.1] and axes["theta"].tolist() == [0.2]
    assert axes["theta3"].tolist() == [0.4] and axes["phi"][0] == math.radians(5)


@pytest.mark.parametrize(
    ("spec", "key", "match"),
    [
        ("", None, "the grid spec is empty"),
        ("theta", "theta", "is not KEY=VALUE"),
        ("tilt=3", "tilt", "unknown key 'tilt'"),
        ("theta=1,theta=2", "theta", "theta is given twice"),
        ("phi=abc", "phi", "'abc' is not a number"),
        ("phi=1_0", "phi", "'1_0' is not a number"),
        ("theta=0:30:1_0", "theta", "the count '1_0' of theta is not an integer"),
        ("phi=nan", "phi", "phi must be finite"),
        ("theta=0:30:2.5", "theta", "the count '2.5' of theta is not an integer"),
        ("theta=0:30:0", "theta", "the count of theta must be in 1..10000, got 0"),
        ("theta=30:-30:3", "theta", "LO <= HI, got 30 > -30 deg"),
        ("theta=0:30:1", "theta", "ambiguous"),
        ("theta=10:10:3", "theta", "3 values of theta all at 10 deg repeat one release posture"),
        ("psi=1:2", "psi", "a number or LO:HI:N"),
        ("theta3=1000", "theta3", "beyond \\+-360 deg"),
    ],
)
def test_bad_grid_specs_are_typed_errors_naming_the_key(spec, key, match):
    with pytest.raises(GridSpecError, match=match) as e:
        parse_grid(spec)
    assert e.value.key == key
    assert isinstance(e.value, flatfall.ParameterError)


def test_bad_arguments():
    with pytest.raises(flatfall.ParameterError, match="give duration"):
        atlas_result(DEV, (0, 0, 0, 0.2))
    with pytest.raises(
        flatfall.ParameterError, match=r"^end\[3\] = 15\.0 rad .* looks like degrees"
    ):
        atlas_result(DEV, (0, 0, 0, 15), grid="theta=0", drop_height=1.0)
    with pytest.raises(flatfall.ParameterError, match="grid's theta value"):
        atlas_result(DEV, TABLE, grid={"theta": [30.0]})
    with pytest.raises(flatfall.ParameterError, match="warm_start"):
        atlas_result(DEV, TABLE, grid="theta=20", warm_start="hot")
    with pytest.raises(TypeError, match="unexpected keyword argument 'seed'"):
        atlas_result(DEV, TABLE, grid="theta=20", seed=1)
    with pytest.raises(flatfall.ParameterError, match="has 10000000000 cells; an atlas has at"):
        atlas_result(DEV, TABLE, grid="theta=0:1:10000,phi=0:1:10000,psi=0:1:100")
    with pytest.raises(TypeError, match="executor must be"):
        atlas_result(DEV, TABLE, grid="theta=20", executor=object())
    with pytest.raises(flatfall.ParameterError, match="chunk_size must be an integer >= 1"):
        atlas_result(DEV, TABLE, grid="theta=20", chunk_size=0)
    for axis in ([0.1, -0.1], [0.2, 0.2]):
        with pytest.raises(flatfall.ParameterError, match=r"increasing without repeats.*sort it"):
            atlas_result(DEV, TABLE, grid={"phi": axis})


def test_a_cell_that_misses_psi_with_its_constraints_met_names_no_constraint():
    # A phone with a heavy flip cover, released level: the planner misses psi by degrees
    # with every constraint met to its tolerance; the cell's condition is the failure to
    # converge, not the lid range a 1.6e-8 violation at the last iterate once named.
    phone = flatfall.Device(
        flatfall.Box(0.18, (0.15, 0.07, 0.008), (0.075, 0.0, 0.0)),
        flatfall.Cylinder(0.012, 0.06, 0.003, (0.075, 0.0, 0.0)),
        flatfall.Cylinder(0.02, 0.004, 0.025, (0.075, 0.0, 0.0)),
        flatfall.Cylinder(0.15, 0.07, 0.004, (0.0, -0.015, 0.0)),
    ).with_actuators(max_speed=[3000.0, 1500.0, 50.0])
    end = (0.0, 0.0, 0.0, math.radians(15))
    cell = atlas_result(phone, end, grid="theta=0,phi=0,psi=25,theta3=30", drop_height=0.5)
    assert STATUSES[int(cell.status.ravel()[0])] == "not_converged"
    assert cell.condition.ravel()[0] == "not_converged"


@pytest.mark.parametrize("threads", [-1, 0, 2**64, 5000, True, 1.5])
def test_a_thread_count_outside_1_to_4096_is_refused_naming_it(threads):
    with pytest.raises(flatfall.ParameterError, match="threads must be"):
        atlas_result(DEV, TABLE, grid="theta=20", threads=threads)


@pytest.mark.parametrize(
    ("grid", "match"),
    [
        ({"theta": ["a", "b"]}, r"grid\['theta'\] must hold real numbers"),
        ({"theta": [1 + 2j]}, r"grid\['theta'\] must hold real numbers"),
        ({"theta": np.zeros((2, 2))}, r"one axis of values .* shape \(2, 2\)"),
        ("theta=-100:100:3", r"theta reaches -100 deg, which is no release tilt"),
        ({"theta": [0.1, math.pi / 2]}, r"theta reaches 90 deg"),
    ],
)
def test_grid_values_that_are_no_axis_or_no_tilt_are_refused(grid, match):
    with pytest.raises(flatfall.ParameterError, match=match):
        atlas_result(DEV, TABLE, grid=grid)


def test_heat_map_cells_are_centred_on_uneven_axis_values(tmp_path):
    # Edges halfway between values: 0, 10 and 40 deg own [-5, 5], [5, 25] and [25, 55].
    np.testing.assert_array_equal(cell_edges(np.array([0.0, 10.0, 40.0])), [-5, 5, 25, 55])
    np.testing.assert_array_equal(cell_edges(np.array([7.0])), [6.5, 7.5])
    result = atlas_result(DEV, TABLE, grid={"phi": np.radians([-10.0, 0.0, 25.0])})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        names = heat_maps(result, tmp_path, "uneven")
    assert all((tmp_path / n).stat().st_size > 0 for n in names)


def test_from_rest_with_a_drop_height(tmp_path):
    end = (0.0, 0.0, 0.0, math.radians(15))
    calls: list[tuple[int, int]] = []
    r = atlas_result(
        DEV,
        end,
        drop_height=1.5,
        grid="theta=-20,phi=-20:15:2,psi=25,theta3=30",
        progress=lambda d, n: calls.append((d, n)),
    )
    assert calls[-1] == (2, 2) and [d for d, _ in calls] == sorted(d for d, _ in calls)
    assert r.duration == pytest.approx(math.sqrt(2 * 1.5 / 9.81), rel=1e-15)
    assert [STATUSES[s] for s in r.status.ravel()] == ["singular", "planned"]
    m = flatfall.Maneuver(
        start=(math.radians(25), math.radians(-20), math.radians(15), math.radians(30)),
        end=end,
        drop_height=1.5,
    )
    p = flatfall.plan(DEV, m)
    np.testing.assert_allclose(r.peak_speeds[0, 1, 0, 0], p.report.peak_speeds, rtol=1e-9)
    text = r.summary("drop")
    assert "2 release postures" in text and "1 planned (50.0 % of the grid)" in text
    assert "1 singular (input_transform 1)" in text


def test_the_cli_refuses_a_bad_grid_before_making_its_out_directory(tmp_path, capsys):
    out = tmp_path / "atlas"
    argv = ["-q", "atlas", str(SCENARIO), "--out", str(out), "--grid", "theta=10:0:3"]
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    assert "theta needs LO <= HI, got 10 > 0 deg" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("command", ["atlas", "size-rotors"])
def test_the_cli_refuses_a_second_grid(tmp_path, capsys, command):
    argv = ["-q", command, str(SCENARIO), "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit) as e:  # a usage error, as argparse reports them
        cli.main([*argv, "--grid", "theta=0", "--grid", "phi=0"])
    assert e.value.code == cli.EXIT_BAD_INPUT
    assert "--grid is given twice" in capsys.readouterr().err


def test_the_cli_writes_the_files(tmp_path, capsys):
    out = tmp_path / "atlas"
    code = cli.main(
        [
            "-q",
            "atlas",
            str(SCENARIO),
            "--out",
            str(out),
            "--grid",
            "theta=-20,phi=-20:15:2",
        ]
    )
    assert code == cli.EXIT_OK
    printed = capsys.readouterr().out
    summary = (out / "summary.txt").read_text()
    assert (
        "drop_from_rest: 2 release postures" in summary and "psi 25 deg, theta3 30 deg" in summary
    )
    assert summary.split()[:4] == printed.split()[:4]
    maps = ("feasible.png", "peak_rotor_speed.png", "closest_to_singular.png", "shortest_fall.png")
    for name in ("atlas.csv", *maps):
        assert (out / name).stat().st_size > 0, name
    assert (out / "atlas.nc").exists() == (importlib.util.find_spec("xarray") is not None)
    code = cli.main(["-q", "atlas", str(SCENARIO), "--out", str(out), "--grid", "theta=1:2:x"])
    assert code == cli.EXIT_BAD_INPUT
    assert "the count 'x' of theta is not an integer" in capsys.readouterr().err


def test_the_cli_survey_keeps_the_verdicts_with_fewer_qps(tmp_path, capsys):
    import csv

    rows = {}
    for flag in ([], ["--survey"]):
        out = tmp_path / ("survey" if flag else "full")
        args = ["-q", "atlas", str(SCENARIO), "--out", str(out), "--grid", "theta=-20:20:3"]
        assert cli.main(args + flag) == cli.EXIT_OK
        with open(out / "atlas.csv", newline="") as f:
            rows[bool(flag)] = list(csv.DictReader(f))
    full, survey = rows[False], rows[True]
    assert [r["status"] for r in survey] == [r["status"] for r in full]
    planned = [i for i, r in enumerate(full) if r["status_name"] == "planned"]
    assert planned
    assert sum(int(survey[i]["qp_solves"]) for i in planned) < sum(
        int(full[i]["qp_solves"]) for i in planned
    )
    # A scenario that sets the settings itself contradicts --survey: a clear refusal.
    sc = tmp_path / "with_settings.toml"
    sc.write_text(SCENARIO.read_text() + "\n[planner.settings]\nstall_tol = 1e-4\n")
    code = cli.main(["-q", "atlas", str(sc), "--out", str(tmp_path / "x"), "--survey"])
    assert code == cli.EXIT_BAD_INPUT
    assert "[planner.settings]" in capsys.readouterr().err
    assert flatfall.PlannerSettings.survey() == flatfall.PlannerSettings(
        stall_tol=1e-3, loose_stall_iterations=5
    )


def test_ctrl_c_stops_the_atlas_within_a_cell():
    code = """
    import flatfall
    dev = flatfall.Device.paper_laptop()
    print("ready", flush=True)
    flatfall.atlas(dev, (0, 0, 0, 0.26), drop_height=1.5, grid="theta=-30:30:40,phi=0:30:40")
    """
    child = interruptible([sys.executable, "-c", textwrap.dedent(code)])
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        assert child.poll() is None, "the atlas ended before the interrupt"
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=30)
        seconds = time.perf_counter() - sent
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert "KeyboardInterrupt" in err, err
    # The call raises within the grace of 0.1 s (the cells running finish in the background).
    assert child.returncode != 0 and seconds < 1.0, (seconds, err)
