"""The flatfall command end to end on the shipped scenarios."""

import csv
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import flatfall
from flatfall import cli
from flatfall.scenario import ScenarioError, load, loads

ROOT = pathlib.Path(__file__).resolve().parents[2]
LAPTOP = "[device]\npreset = 'paper_laptop'\n"
SCEN = ROOT / "scenarios"


def run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "flatfall.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    r = run("run", str(SCEN / "paper_reversed.toml"), "--out", str(out))
    return r, out


def test_main_demo_writes_report_csv_and_figures(demo):
    r, out = demo
    assert r.returncode == 0, r.stderr
    assert "plan status" in r.stdout and "replan: final error" in r.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["plan"]["status"] in ("solved", "feasible_iteration_limit")
    assert set(report["simulations"]) == {"pd", "replan"}
    # Units in every key, the console's degrees, and no conversion noise.
    assert report["maneuver"]["start_deg"] == [30.0, 20.0, 20.0, 5.0]
    lo, hi = report["plan"]["theta3_range_deg"]
    assert 0.0 <= lo < 1.0 and 89.0 < hi <= 90.0
    assert "theta3_range" not in report["plan"] and "peak_speeds_rpm" in report["plan"]
    pd = report["simulations"]["pd"]
    assert pd["theta3_range_deg"][1] > 2000 and not pd["theta3_within_limits"]
    # No speed limit in this scenario: the notes say so, with rpm, and flag rotor 1.
    assert any("no actuator speed limit was applied" in n and "rpm" in n for n in report["notes"])
    assert any("rotor 1" in n and "plausibly" in n for n in report["notes"])
    assert "no actuator speed limit was applied" in r.stderr
    for name in (
        "fig2_plan_angles.png",
        "fig3_speeds.png",
        "fig4_response_psi.png",
        "fig5_response_theta.png",
        "fig6_response_phi.png",
        "fig7_response_theta3.png",
        "singular_sets.png",
    ):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def test_csv_agrees_with_plan_sample(demo):
    _, out = demo
    with open(out / "trajectory.csv", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames is not None and all(
            name == "source" or name.endswith(("_s", "_rad", "_rad_s"))
            for name in reader.fieldnames
        ), reader.fieldnames
        rows = [r for r in reader if r["source"] == "plan"]
    sc = load(SCEN / "paper_reversed.toml")
    plan = flatfall.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)
    t = np.array([float(r["t_s"]) for r in rows[::97]])
    s = plan.sample(t)
    for key, col in (("psi", "psi_rad"), ("theta3", "theta3_rad")):
        got = np.array([float(r[col]) for r in rows[::97]])
        np.testing.assert_allclose(got, getattr(s, key), atol=1e-9)
    got = np.array([float(r["theta1_dot_rad_s"]) for r in rows[::97]])
    np.testing.assert_allclose(got, s.rotor_speeds[:, 0], rtol=1e-9, atol=1e-9)


def test_table_one_as_printed_explains_and_exits_2(tmp_path):
    for cmd in (("check",), ("run", "--out", str(tmp_path))):
        r = run(cmd[0], str(SCEN / "paper_as_printed.toml"), *cmd[1:])
        assert r.returncode == 2
        assert "sign condition" in r.stderr and "Traceback" not in r.stderr
    # The pre-check failed, and the singular-set map with both ends was written anyway.
    assert (tmp_path / "singular_sets.png").read_bytes()[:4] == b"\x89PNG"
    assert "singular_sets.png" in r.stderr


def test_check_passes_on_the_demo():
    r = run("check", str(SCEN / "paper_reversed.toml"))
    assert r.returncode == 0 and "pre-check passes" in r.stdout


def test_reach_says_what_landing_takes():
    r = run("reach", str(SCEN / "paper_reversed.toml"))
    assert r.returncode == 0, r.stderr
    assert "Every such path that lands at psi_f reaches |theta| >= 20.0 deg" in r.stdout
    assert "D turns back" in r.stdout


def test_reach_exits_2_on_a_turn_no_path_makes(tmp_path):
    # Sweep case 141 of the stress example under |theta| <= 70 deg, psi_f aimed opposite the
    # middle of its range of turns (94.84 to 336.26 deg).
    f = tmp_path / "far.toml"
    f.write_text(
        LAPTOP
        + "[maneuver]\nduration_s = 0.8123\n"
        + "start_deg = [-8.63981, -15.26546, -3.03654, 26.67036]\n"
        + "end_deg = [26.91019, -1.99943, -2.73607, 57.03298]\n"
        + "start_rates_deg_s = [-0.00054, 0.08544, -2.08157]\n"
        + "end_rates_deg_s = [1.40769, 2.06752, -2.77151]\n"
        + "[limits]\neuler_margin_deg = 20.0\n"
    )
    r = run("reach", str(f))
    assert r.returncode == 2, r.stderr
    assert "outside the range" in r.stdout and "turn psi by 94.836 to 336.263" in r.stdout


def test_min_duration_under_sixty_rad_per_second():
    r = run("min-duration", str(SCEN / "paper_reversed_60rads.toml"))
    assert r.returncode == 0, r.stderr
    assert "shortest fall meeting the limits" in r.stdout


def test_min_duration_of_a_device_with_torque_limits_is_the_speed_limits_alone():
    # The desk drop's motors limit torque too: the speed analysis leaves those limits out
    # (as its note says) rather than failing on them.
    r = run("min-duration", str(SCEN / "desk_drop.toml"))
    assert r.returncode == 0, r.stderr
    assert "shortest fall meeting the limits" in r.stdout and "confirmed by a plan" in r.stdout
    assert "acceleration and torque limits of rotor 1, rotor 2, hinge are not part of it" in (
        " ".join(r.stderr.split())
    )


@pytest.mark.parametrize(
    "command",
    [
        ["size-rotors", "size_from_atlas.toml", "--grid", "theta=10:30:3,phi=20"],
        ["atlas", "paper_reversed.toml", "--grid", "theta=20"],
        ["run", "paper_reversed.toml"],
        ["montecarlo", "paper_reversed.toml", "-n", "2"],
    ],
)
def test_an_out_path_that_is_a_file_is_refused_before_any_work(tmp_path, capsys, command):
    taken = tmp_path / "taken"
    taken.write_text("")
    name, scenario, *rest = command
    code = cli.main(["-q", name, str(SCEN / scenario), *rest, "--out", str(taken)])
    assert code == cli.EXIT_BAD_INPUT
    out, err = capsys.readouterr()
    assert out == ""  # before any work: each prints its results
    err = " ".join(err.split())
    assert f"--out {taken}: cannot make an output directory there (a file of that name" in err


def test_sized_rotors_meet_every_limit(tmp_path):
    r = run("run", str(SCEN / "sized_rotors.toml"), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "report.json").read_text())
    assert max(rep["plan"]["peak_speeds_rad_s"]) <= 60.0
    rp = rep["simulations"]["replan"]
    assert rp["theta3_within_limits"] and max(rp["peak_speeds_rad_s"]) <= 60.0
    assert not any("no actuator speed limit" in n for n in rep["notes"])


def test_a_plan_within_the_band_of_0_02_to_0_05_gets_its_share(tmp_path):
    # The heavy-lidded laptop released at |D|/|A n| = 0.05: its plan keeps 0.041, inside the
    # band where realistic runs land 96 % on average and 83-90 % on this device.
    scenario = tmp_path / "heavy_lid.toml"
    scenario.write_text(
        "[device.base]\nshape = 'box'\nmass_kg = 1.2\nsize_m = [0.34, 0.24, 0.015]\n"
        "com_m = [0.17, 0.0, 0.0]\n"
        "[device.rotor1]\nshape = 'cylinder'\nmass_kg = 0.25\nlength_m = 0.14\n"
        "radius_m = 0.01\ncom_m = [0.2, 0.02, 0.0]\n"
        "[device.rotor2]\nshape = 'cylinder'\nmass_kg = 0.15\nlength_m = 0.012\n"
        "radius_m = 0.07\ncom_m = [0.05, 0.0, 0.003]\n"
        "[device.hinge]\nshape = 'cylinder'\nmass_kg = 1.0\nlength_m = 0.24\n"
        "radius_m = 0.008\ncom_m = [0.0, -0.04, 0.0]\n"
        "[maneuver]\ndrop_height_m = 4.0\nstart_deg = [40.0, 30.0, -5.0, 10.0]\n"
        "end_deg = [0.0, 0.0, 0.0, 80.0]\n[simulation]\ncontrollers = ['replan']\n"
    )
    r = run("run", str(scenario), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    assert 0.02 <= rep["plan"]["min_abs_d_over_abs_an"] < flatfall.montecarlo.NEAR_SINGULAR_D
    (note,) = [n for n in rep["notes"] if "singular set D = 0" in n]
    assert "96 % on average, as few as 83 % on one device" in note


def test_a_plan_near_d_zero_gets_a_note(tmp_path, demo):
    # Released 0.7 deg from D = 0 (|D|/|A n| = 0.013 at phi = -6 deg): the plan comes within
    # 0.0036 of it, and the note says so with the figure; the demo's plan keeps farther.
    scenario = tmp_path / "near.toml"
    scenario.write_text(
        LAPTOP + "[maneuver]\ndrop_height_m = 1.5\nstart_deg = [25.0, 0.0, -6.0, 30.0]\n"
        "end_deg = [0.0, 0.0, 0.0, 15.0]\n[simulation]\ncontrollers = ['replan']\n"
    )
    r = run("run", str(scenario), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "out" / "report.json").read_text())
    closest = rep["plan"]["min_abs_d_over_abs_an"]
    assert closest < 0.01
    (note,) = [n for n in rep["notes"] if "singular set D = 0" in n]
    assert f"|D|/|A n| = {closest:.3g}" in note and note in r.stderr.replace("\n", " ")
    assert "this close landed about 8 in 10 on average, as few as 3 in 10 on one device" in note
    _, out = demo
    demo_rep = json.loads((out / "report.json").read_text())
    assert demo_rep["plan"]["min_abs_d_over_abs_an"] >= flatfall.montecarlo.NEAR_SINGULAR_D
    assert not any("singular set D = 0" in n for n in demo_rep["notes"])


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("name = 1\n", "key 'name'"),
        ("[device]\npreset = 'x'\n", "unknown preset"),
        ("[device]\npreset = 'paper_laptop'\n[maneuver]\nduration_s = 0.8\n", "start_deg"),
        (LAPTOP + "[maneuver]\nduration_s = 0.8\nstart_rad = [0,0,0,0]\n", "line 5"),
        (LAPTOP + "[maneuver]\nduration_s = 'fast'\n", "must be a number"),
        ("[device\n", "not valid TOML"),
        ("[limits]\ntheta3_deg = [90, 0]\n[device]\npreset = 'paper_laptop'\n", "maneuver"),
    ],
)
def test_malformed_scenarios_name_the_key(text, needle):
    with pytest.raises(ScenarioError) as e:
        loads(text, "bad.toml")
    assert needle in str(e.value)


def test_malformed_file_exits_1_with_one_paragraph(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[device]\npreset = 'paper_laptop'\n[maneuver]\nduration_s = -0.8\n")
    r = run("check", str(bad))
    assert r.returncode == 1 and "bad.toml" in r.stderr and "Traceback" not in r.stderr
    r = run("check", str(tmp_path / "missing.toml"))
    assert r.returncode == 1 and "cannot read" in r.stderr


@pytest.mark.parametrize("frames", ["0", "601"])
def test_run_refuses_a_bad_frame_count_before_planning(tmp_path, capsys, frames):
    out = tmp_path / "out"
    argv = ["run", str(SCEN / "paper_reversed.toml"), "--out", str(out), "--animate"]
    assert cli.main([*argv, "--frames", frames]) == cli.EXIT_BAD_INPUT
    assert f"--frames must be in 1..600, got {frames}" in capsys.readouterr().err
    assert not out.exists()  # nothing planned, simulated or written


def test_run_refuses_frames_without_animate(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", str(SCEN / "paper_reversed.toml"), "--out", str(out), "--frames", "5"]
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    assert "--frames sets the frames of --animate's GIF; give --animate too" in (
        capsys.readouterr().err
    )
    assert not out.exists()


ONE_MOTOR = f"""name = "one_motor"
{LAPTOP}[device.actuators.rotor1]
max_speed_rpm = 20000
[maneuver]
drop_height_m = 1.5
start_deg = [25.0, -20.0, 15.0, 30.0]
end_deg = [0.0, 0.0, 0.0, 15.0]
"""


def test_min_duration_meets_the_device_motor_limits_as_plan_does(tmp_path, capsys):
    path = tmp_path / "one_motor.toml"
    path.write_text(ONE_MOTOR)
    assert cli.main(["-q", "min-duration", str(path)]) == cli.EXIT_OK
    out = capsys.readouterr().out
    limit = 20000 * 2 * np.pi / 60
    assert f"rotor 1: limit {limit:.3f} rad/s" in out and "rotor 2: no speed limit" in out
    shortest = float(out.split("shortest fall meeting the limits: ")[1].split(" s")[0])
    # plan applies the motor's limit itself: a fall 2 % shorter is refused, and the planner's
    # own speed analysis puts the shortest fall where min-duration does.
    sc = load(path)
    m = sc.maneuver
    short = flatfall.Maneuver(
        start=m.start, end=m.end, duration=0.98 * shortest, start_rates=m.start_rates
    )
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(sc.device, short, sc.limits)
    assert e.value.condition == "speed_limit"
    assert e.value.min_duration == pytest.approx(shortest, rel=1e-3)
    # The Python API applies the device's limits the same way.
    r = flatfall.min_duration(sc.device, sc.maneuver, sc.limits)
    assert r["min_duration"] == pytest.approx(shortest, rel=1e-4)
    assert r["limits"][0] == pytest.approx(limit) and r["limits"][1] is None


def test_min_duration_without_any_speed_limit_names_both_places(tmp_path, capsys):
    path = tmp_path / "free.toml"
    path.write_text(ONE_MOTOR.replace("max_speed_rpm = 20000", "max_torque_n_m = 0.5"))
    assert cli.main(["-q", "min-duration", str(path)]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "needs a speed limit" in err and "[device.actuators.rotor1]" in err


def test_min_duration_with_a_motor_on_rotor_2_alone_lets_rotor_1_run_free(tmp_path, capsys):
    # Rotor 1 needs thousands of rad/s on Table I and has no limit: the shortest fall is the
    # one rotor 2's 60 rad/s motor sets, as plan says.
    text = (SCEN / "paper_reversed_60rads.toml").read_text()
    text = text.replace("rotor_speed_rad_s = 60.0\n", "").replace(
        "[maneuver]", "[device.actuators.rotor2]\nmax_speed_rad_s = 60\n[maneuver]"
    )
    path = tmp_path / "rotor2_motor.toml"
    path.write_text(text)
    assert cli.main(["-q", "min-duration", str(path)]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert "rotor 1: no speed limit" in out and "rotor 2: limit 60.000 rad/s" in out
    shortest = float(out.split("shortest fall meeting the limits: ")[1].split(" s")[0])
    sc = load(path)
    m = sc.maneuver
    short = flatfall.Maneuver(
        start=m.start,
        end=m.end,
        duration=0.98 * shortest,
        start_rates=m.start_rates,
        end_rates=m.end_rates,
    )
    with pytest.raises(flatfall.InfeasibleError) as e:
        flatfall.plan(sc.device, short, sc.limits)
    assert e.value.condition == "speed_limit"
    assert e.value.min_duration == pytest.approx(shortest, rel=1e-3)


def test_min_duration_says_when_a_one_actuator_figure_was_not_found(tmp_path, capsys):
    # In the paper's flat-output family rotor 2's one-actuator run does not converge under
    # 60 rad/s: the analysis goes on without that figure and the table says so.
    text = (SCEN / "paper_reversed_60rads.toml").read_text()
    path = tmp_path / "flat_outputs.toml"
    path.write_text(text.replace('family = "angles"', 'family = "flat_outputs"'))
    cli.main(["-q", "min-duration", str(path)])
    out = capsys.readouterr().out
    assert "rotor 2: limit 60.000 rad/s" in out, out
    assert "alone not found (that run did not converge)" in out, out


def _d_sign_demo(tmp_path):
    """The demo maneuver (whose ends allow a flat-inverse plan) with [planner] regularity =
    "d_sign" chosen."""
    text = (SCEN / "paper_reversed.toml").read_text()
    assert "[planner]\n" in text and "regularity" not in text
    path = tmp_path / "d_sign.toml"
    path.write_text(text.replace("[planner]\n", '[planner]\nregularity = "d_sign"\n'))
    return path


def test_check_says_why_the_pd_cannot_fly_a_chosen_d_sign_plan(tmp_path, capsys):
    assert cli.main(["-q", "check", str(_d_sign_demo(tmp_path))]) == cli.EXIT_OK
    out = capsys.readouterr().out
    why = out.split("the paper's PD cannot fly it: ")[1]
    assert not why.startswith("None")
    assert '[planner] regularity = "d_sign" keeps only D away from 0' in why
    assert "1.4180e-06 and 2.6625e-05 1/s" in why and '"flat_inverse"' in why


def test_run_report_checks_with_the_scenarios_regularity(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["-q", "run", str(_d_sign_demo(tmp_path)), "--out", str(out)]) == cli.EXIT_OK
    report = json.loads((out / "report.json").read_text())
    assert report["check"]["regularity"] == report["plan"]["regularity"] == "d_sign"
    assert 'regularity = "d_sign"' in report["check"]["flat_inverse"]
    assert set(report["simulations"]) == {"replan"}


@pytest.mark.parametrize("controller", ["both", "all"])
def test_montecarlo_leaves_out_the_pd_on_a_rest_plan_and_runs_the_others(
    tmp_path, capsys, controller
):
    out = tmp_path / "mc"
    args = ["montecarlo", str(SCEN / "drop_from_rest.toml"), "-n", "2", "--out", str(out)]
    assert cli.main([*args, "--controller", controller]) == cli.EXIT_OK
    captured = capsys.readouterr()
    assert "note: pd not run: the paper's PD cannot fly this plan" in captured.err
    report = json.loads((out / "montecarlo.json").read_text())
    others = ["replan"] if controller == "both" else ["replan", "adaptive"]
    assert list(report["controllers"]) == others
    assert all(report["controllers"][c]["runs"] == 2 for c in others)
    assert list(report["not_run"]) == ["pd"] and "lambda3 = -f13_dot" in report["not_run"]["pd"]
    assert captured.out.splitlines()[1].split() == others


def test_montecarlo_of_the_pd_alone_on_a_rest_plan_exits_2_saying_why(tmp_path, capsys):
    args = ["-q", "montecarlo", str(SCEN / "drop_from_rest.toml"), "-n", "2", "--controller"]
    assert cli.main([*args, "pd", "--out", str(tmp_path)]) == cli.EXIT_INFEASIBLE
    assert "infeasible (lambda3): the paper's PD cannot fly this plan" in capsys.readouterr().err
    assert not (tmp_path / "montecarlo.json").exists()


def test_montecarlo_runs_every_controller_that_can_fly_the_plan(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["-q", "montecarlo", str(SCEN / "paper_reversed.toml"), "-n", "2", "--out", str(out)]
    assert cli.main(args) == cli.EXIT_OK
    report = json.loads((out / "montecarlo.json").read_text())
    assert list(report["controllers"]) == ["pd", "replan"] and report["not_run"] == {}
