"""Rotor sizing from the atlas: the size found meets the coverage and a rotor with 10 % less
axial inertia does not (checked with atlas calls of their own), the refusal when the largest
rotors fall short, bad arguments, the result's plain data and the CLI subcommand."""

import json
import math
import pathlib

import numpy as np
import pytest

import flatfall
from flatfall import cli
from flatfall.atlas import GridSpecError, atlas_result
from flatfall.sizing import SizingError, SizingResult, size_rotors, sized_device

SCENARIO = pathlib.Path(__file__).resolve().parents[2] / "scenarios" / "size_from_atlas.toml"
TABLE = flatfall.Maneuver.paper_reversed()
# The paper laptop with 6000 rad/s on rotor 1 and 300 rad/s on rotor 2 (the scenario's
# motors). On Table I reversed released at theta 10, 20, 30 deg (phi 20 deg) the paper's
# rotors plan the first two; the third needs rotor 1 at about 10,100 rad/s and rotor 2 at
# 340 rad/s without limits, so it sets both rotors' sizes.
DEV = flatfall.Device.paper_laptop().with_actuators(max_speed=[6000.0, 300.0, None])
GRID = "theta=10:30:3,phi=20"
RANGE = dict(min_radius=(0.004, 0.04), max_radius=(0.009, 0.09), rtol=0.05)


@pytest.fixture(scope="module")
def sized() -> SizingResult:
    return size_rotors(DEV, TABLE, grid=GRID, coverage=1.0, **RANGE)


def coverage(device: flatfall.Device) -> float:
    return atlas_result(device, TABLE, grid=GRID).coverage()


def test_the_size_found_meets_the_coverage_and_ten_percent_less_does_not(sized):
    radii = [r.radius for r in sized.rotors]
    assert sized.device == sized_device(DEV, radii)
    assert coverage(sized.device) == sized.coverage == 1.0
    for k, rotor in enumerate(sized.rotors):
        assert not rotor.at_min
        # J = m r^2 / 2 at the scenario's mass and length.
        assert rotor.axial_inertia == pytest.approx(rotor.mass * rotor.radius**2 / 2, rel=1e-15)
        assert rotor.axial_inertia == pytest.approx(sized.device.J[k], rel=1e-12)
        given = (DEV.rotor1, DEV.rotor2)[k]
        assert (rotor.mass, rotor.length) == (given.mass, given.length)
        assert rotor.scale == pytest.approx(rotor.radius / given.radius, rel=1e-15)
        smaller = list(radii)
        smaller[k] *= math.sqrt(0.9)  # J 10 % smaller
        assert coverage(sized_device(DEV, smaller)) < 1.0, rotor.rotor
        # The bisection's last miss lies within rtol of the size (in J).
        assert (rotor.radius / rotor.rejected_radius) ** 2 <= 1.05 + 1e-12
        assert rotor.binding and all(c.status == "speed_limit" for c in rotor.binding)
    assert sized.failing == ()
    assert sized.evaluations >= 4 and sized.cells_planned >= sized.evaluations
    assert sized.seconds > 0


def test_plain_data_and_table(sized):
    d = sized.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert [r["rotor"] for r in d["rotors"]] == ["rotor1", "rotor2"]
    assert d["rotors"][0]["radius_m"] == sized.rotors[0].radius
    assert d["coverage"] == 1.0 and d["target_coverage"] == 1.0 and d["cells"] == 3
    cell = d["rotors"][1]["binding"][0]
    assert cell["theta_deg"] == 30.0 and cell["status"] == "speed_limit"  # no rounding noise
    text = sized.table()
    assert "rotor1" in text and "coverage 100.0 % (3 of 3 cells" in text
    with pytest.raises(AttributeError):
        sized.coverage = 0.5


def test_the_largest_rotors_short_of_the_coverage_are_refused_with_the_coverage_reached():
    calls = []
    with pytest.raises(SizingError, match=r"66\.7 % of the 3 cells, short of the 100\.0 %") as e:
        size_rotors(
            DEV,
            TABLE,
            grid=GRID,
            coverage=1.0,
            min_radius=(0.003, 0.03),
            max_radius=(0.006, 0.06),
            progress=lambda *a: calls.append(a),
        )
    # The largest rotors, then (speed limits refused a cell there) rotor 2 halved to its
    # smallest with rotor 1 at its largest, and rotor 1 halved to its smallest.
    assert [c[1] for c in calls] == [(0.006, 0.06), (0.006, 0.03), (0.003, 0.06)]
    assert calls[0][2] == pytest.approx(2 / 3)
    assert "nor does either rotor at its largest with the other halved" in str(e.value)
    assert isinstance(e.value, flatfall.InfeasibleError)
    assert e.value.coverage == pytest.approx(2 / 3) and e.value.target == 1.0
    assert e.value.max_radius == (0.006, 0.06)
    assert e.value.counts == {"planned": 2, "speed_limit": 1}


def test_cells_refused_for_the_geometry_of_their_ends_set_the_ceiling_the_refusal_names():
    # From rest, the release at phi -20 deg lies across D = 0 from the level landing: no
    # rotor, fall or motor plans it, so a coverage of 1 cannot be met by any size.
    dev = flatfall.Device.paper_laptop().with_actuators(max_speed=[6000.0, 6000.0, None])
    with pytest.raises(
        SizingError, match=r"geometry of their ends \(singular\).*at most 50\.0 %"
    ) as e:
        size_rotors(
            dev,
            (0.0, 0.0, 0.0, math.radians(15)),
            grid="theta=0,phi=-20:10:2,psi=25,theta3=30",
            coverage=1.0,
            drop_height=1.5,
            max_radius=(0.012, 0.12),
        )
    assert e.value.counts == {"singular": 1, "planned": 1}
    assert "a longer fall" in str(e.value) and "allow larger rotors" not in str(e.value)


@pytest.mark.parametrize("value", [0.0, -0.1, 1.5, math.nan, "0.9", True])
def test_a_coverage_outside_0_1_is_refused_naming_it(value):
    with pytest.raises(flatfall.ParameterError, match=r"coverage must be a fraction in \(0, 1\]"):
        size_rotors(DEV, TABLE, grid=GRID, coverage=value)


def test_bad_arguments_are_typed_errors_naming_the_value():
    with pytest.raises(GridSpecError, match="unknown key 'omega'") as e:
        size_rotors(DEV, TABLE, grid="omega=1")
    assert isinstance(e.value, flatfall.ParameterError) and e.value.key == "omega"
    with pytest.raises(flatfall.ParameterError, match="unknown grid axis 'yaw'"):
        size_rotors(DEV, TABLE, grid={"yaw": [0.1]})
    with pytest.raises(
        flatfall.ParameterError, match=r"min_radius of rotor2 \(0.3 m\) must be below"
    ):
        size_rotors(DEV, TABLE, grid=GRID, min_radius=(0.001, 0.3))
    with pytest.raises(flatfall.ParameterError, match="max_radius of rotor1 must be positive"):
        size_rotors(DEV, TABLE, grid=GRID, max_radius=(-1.0, 0.1))
    with pytest.raises(flatfall.ParameterError, match=r"rtol must be in \[1e-6, 1\]"):
        size_rotors(DEV, TABLE, grid=GRID, rtol=0.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'iterations'"):
        size_rotors(DEV, TABLE, grid=GRID, iterations=3)
    with pytest.raises(TypeError, match="progress must be callable"):
        size_rotors(DEV, TABLE, grid=GRID, progress=3)
    with pytest.raises(flatfall.ParameterError, match="needs a limit on a rotor"):
        size_rotors(flatfall.Device.paper_laptop(), TABLE, grid=GRID)
    boxed = flatfall.Device(
        DEV.base, flatfall.Box(0.2, (0.12, 0.01, 0.01)), DEV.rotor2, DEV.hinge, max_speed=[1, 1, 1]
    )
    with pytest.raises(flatfall.ParameterError, match="rotor1 must be a Cylinder, got Box"):
        size_rotors(boxed, TABLE, grid=GRID)


# size-rotors on GRID at coverage 0.6, with the scenario's own radii as the smallest: 2 of the
# 3 cells plan there.
SIZE_ARGS = (
    "-q",
    "size-rotors",
    str(SCENARIO),
    "--grid",
    GRID,
    "--coverage",
    "0.6",
    "--min-radius",
    "0.006,0.06",
    "--max-radius",
    "0.012,0.12",
)


def test_the_cli_writes_sizing_json(tmp_path, capsys):
    out = tmp_path / "sizing"
    # The scenario's own radii as the smallest: 2 of the 3 cells plan there.
    code = cli.main(
        [
            *SIZE_ARGS,
            "--out",
            str(out),
        ]
    )
    assert code == cli.EXIT_OK
    data = json.loads((out / "sizing.json").read_text())
    assert data["scenario"] == "size_from_atlas" and data["grid"] == GRID
    assert [r["radius_m"] for r in data["rotors"]] == [0.006, 0.06]
    assert all(r["at_min"] for r in data["rotors"])
    assert data["coverage"] == pytest.approx(2 / 3)
    assert [c["status"] for c in data["failing"]] == ["speed_limit"]
    text = capsys.readouterr().out
    assert "no (at min radius)" in text and "failing: 1 speed_limit" in text
    code = cli.main(["-q", "size-rotors", str(SCENARIO), "--coverage", "2", "--out", str(out)])
    assert code == cli.EXIT_BAD_INPUT
    assert "coverage must be a fraction in (0, 1], got 2.0" in capsys.readouterr().err
    code = cli.main(["-q", "size-rotors", str(SCENARIO), "--max-radius", "a,b"])
    assert code == cli.EXIT_BAD_INPUT
    # The scenario's radii as the largest: short of all three cells, exit 2 with the coverage.
    argv = ["-q", "size-rotors", str(SCENARIO), "--grid", GRID, "--coverage", "1"]
    code = cli.main([*argv, "--min-radius", "0.003,0.03", "--max-radius", "0.006,0.06"])
    assert code == cli.EXIT_INFEASIBLE
    err = capsys.readouterr().err
    assert "infeasible (coverage)" in err and "plan 66.7 % of the 3 cells" in err


def test_sized_device_keeps_mass_length_com_and_motors():
    d = sized_device(DEV, (0.01, 0.05))
    assert (d.rotor1.radius, d.rotor2.radius) == (0.01, 0.05)
    assert (d.rotor1.mass, d.rotor1.length, d.rotor1.com) == (
        DEV.rotor1.mass,
        DEV.rotor1.length,
        DEV.rotor1.com,
    )
    assert d.max_speed == DEV.max_speed and d.base == DEV.base and d.hinge == DEV.hinge
    np.testing.assert_allclose(d.J[:2], [0.2 * 0.01**2 / 2, 0.1 * 0.05**2 / 2], rtol=1e-12)


def fake_atlas(planned):
    """A stand-in for the atlas core: cell i plans iff ``planned(i, r1, r2)``."""

    def run_chunk(device, template, axes, indices, limits, options):
        r1, r2 = device.rotor1.radius, device.rotor2.radius
        ok = [planned(int(i), r1, r2) for i in indices]
        return {
            "index": np.asarray(indices),
            "status": np.array([0 if p else 4 for p in ok]),
            "condition": ["" if p else "speed_limit" for p in ok],
        }

    return run_chunk


# Cell i plans iff r1 >= A[i] and r2 >= B[i] (m); the device's radii are 6 mm and 60 mm.
A = (0.005, 0.0062, 0.004, 0.02)
B = (0.05, 0.04, 0.07, 0.2)
FAKE_GRID = "theta=10:40:4"


def test_the_search_finds_a_smallest_size_of_a_threshold_model(monkeypatch):
    monkeypatch.setattr(
        flatfall.sizing, "run_chunk", fake_atlas(lambda i, r1, r2: r1 >= A[i] and r2 >= B[i])
    )
    r = size_rotors(DEV, TABLE, grid=FAKE_GRID, coverage=0.75)
    r1, r2 = (x.radius for x in r.rotors)
    met = [i for i in range(4) if r1 >= A[i] and r2 >= B[i]]
    assert len(met) >= 3 and r.coverage == len(met) / 4
    # Smallest for the cells it plans: each radius within rtol (on J) of their threshold.
    for radius, t in ((r1, A), (r2, B)):
        need = max(t[i] for i in met)
        assert need <= radius <= need * math.sqrt(1.02) * (1 + 1e-12)
    # The cheapest three cells are 0, 1 and 2 (cell 3 needs 20 mm and 200 mm).
    assert met == [0, 1, 2]
    assert [c.status for c in r.failing] == ["speed_limit"]
    # Rotor 1 is set by cell 1 (6.2 mm), rotor 2 by cell 2 (70 mm).
    assert [c.theta for c in r.rotors[0].binding] == pytest.approx([math.radians(20)])
    assert [c.theta for c in r.rotors[1].binding] == pytest.approx([math.radians(30)])
    assert r.cells_planned < r.evaluations * 4  # pruning: not every cell at every size


def test_a_rotor_2_too_large_for_rotor_1_is_found_below_the_largest(monkeypatch):
    # Cell i plans iff r1 >= A[i] and B[i] <= r2 <= 0.05 m: past 50 mm rotor 2's disc adds
    # more inertia than rotor 1 can turn within its speed limit (a phone's flip cover planned
    # 9 of 9 cells with rotor 2 at 15 mm and 8 at 120 mm). The largest rotors plan nothing;
    # rotor 2 halved (120, 60 mm: no; 30 mm: cells 1 and 3) is where the search starts.
    B2 = (0.02, 0.025, 0.04, 0.01)
    monkeypatch.setattr(
        flatfall.sizing,
        "run_chunk",
        fake_atlas(lambda i, r1, r2: r1 >= A[i] and B2[i] <= r2 <= 0.05),
    )
    r = size_rotors(DEV, TABLE, grid=FAKE_GRID, coverage=0.5, max_radius=(0.024, 0.24), rtol=0.02)
    r1, r2 = (x.radius for x in r.rotors)
    met = [i for i in range(4) if r1 >= A[i] and B2[i] <= r2 <= 0.05]
    assert r.coverage >= 0.5 and r.coverage == len(met) / 4
    # The cheapest half: cells 0 and 3 (rotor 1 at 5 mm and 20 mm; rotor 2 at 20 mm and
    # 10 mm) or cells 0 and 1; whichever, each radius within rtol (on J) of what it needs.
    for radius, t in ((r1, A), (r2, B2)):
        need = max(t[i] for i in met)
        assert need <= radius <= need * math.sqrt(1.02) * (1 + 1e-12)


def test_a_cell_against_the_monotonicity_sends_the_search_back_to_every_cell(monkeypatch):
    # Cell 3 fails for rotor 1 radii in [6, 6.6] mm only, where cell 1 puts rotor 1; it plans
    # at the smallest rotors, so pruning takes it to plan there too.
    def planned(i, r1, r2):
        if i == 3:
            return not 0.006 <= r1 <= 0.0066
        return r1 >= A[i] and r2 >= B[i]

    monkeypatch.setattr(flatfall.sizing, "run_chunk", fake_atlas(planned))
    passes = []
    size = flatfall.sizing._size

    def spy(*args, prune):
        passes.append(prune)
        return size(*args, prune=prune)

    monkeypatch.setattr(flatfall.sizing, "_size", spy)
    r = size_rotors(DEV, TABLE, grid=FAKE_GRID, coverage=1.0)
    r1, r2 = (x.radius for x in r.rotors)
    assert passes == [True, False]
    assert all(planned(i, r1, r2) for i in range(4)) and r.coverage == 1.0


def test_the_size_found_is_the_radius_evaluated_not_one_recomputed_through_its_log(monkeypatch):
    # Rotor 2 plans only at its largest radius, one whose exp(log(r)) round trip lands an ulp
    # below it: its own bisection never meets below it, and the size found must be that very
    # radius (a recomputed one misses the coverage it met).
    hi2 = next(x for x in (0.09, 0.08, 0.11, 0.13) if math.exp(math.log(x)) < x)
    monkeypatch.setattr(
        flatfall.sizing, "run_chunk", fake_atlas(lambda i, r1, r2: r1 >= 0.005 and r2 >= hi2)
    )
    r = size_rotors(
        DEV, TABLE, grid="theta=10", coverage=1.0, min_radius=(0.003, 0.03), max_radius=(0.012, hi2)
    )
    assert r.rotors[1].radius == hi2 and r.coverage == 1.0 and r.failing == ()
    assert 0.005 <= r.rotors[0].radius <= 0.005 * math.sqrt(1.02)
    # Its last miss lies within rtol (on J) below it.
    assert hi2 / math.sqrt(1.02) <= r.rotors[1].rejected_radius < hi2


def test_planner_settings_reach_every_atlas(monkeypatch):
    seen = []
    core = fake_atlas(lambda i, r1, r2: r1 >= A[i] and r2 >= B[i])

    def run_chunk(device, template, axes, indices, limits, options):
        seen.append(options.get("settings"))
        return core(device, template, axes, indices, limits, options)

    monkeypatch.setattr(flatfall.sizing, "run_chunk", run_chunk)
    settings = flatfall.PlannerSettings(backoff=0.002)
    size_rotors(DEV, TABLE, grid=FAKE_GRID, coverage=0.75, settings=settings)
    assert len(seen) >= 4 and all(s == settings for s in seen)


def test_the_cli_sizes_with_survey_settings_and_a_settings_table(tmp_path, capsys):
    argv = list(SIZE_ARGS)
    assert cli.main([*argv, "--survey", "--out", str(tmp_path / "a")]) == cli.EXIT_OK
    data = json.loads((tmp_path / "a" / "sizing.json").read_text())
    assert data["coverage"] == pytest.approx(2 / 3)
    scenario = tmp_path / "settings.toml"
    scenario.write_text(SCENARIO.read_text() + "\n[planner.settings]\nbackoff = 0.002\n")
    argv[2] = str(scenario)
    assert cli.main([*argv, "--out", str(tmp_path / "b")]) == cli.EXIT_OK
    data = json.loads((tmp_path / "b" / "sizing.json").read_text())
    assert data["coverage"] == pytest.approx(2 / 3)
