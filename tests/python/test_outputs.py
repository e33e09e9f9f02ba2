"""Outputs that explain themselves: the figures draw the limits and mark what they clip, the
files carry their units, the speed notes, and the command line's help, version and exit
codes."""

import json
import math
import pathlib
import re
import subprocess
import sys
import time

import matplotlib.colors as mcolors
import numpy as np
import pytest

import flatfall
from flatfall import cli, figures, outputs
from flatfall.scenario import load
from flatfall.speeds import PLAUSIBLE_ROTOR_SPEED, rpm, speed_check

SCEN = pathlib.Path(__file__).resolve().parents[2] / "scenarios"


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "flatfall.cli", *args], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def demo():
    """The main demo planned and simulated: the paper's PD swings theta3 to ~2756 deg."""
    sc = load(SCEN / "paper_reversed.toml")
    plan = flatfall.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)
    s = plan.sample(np.linspace(0.0, plan.duration, 401))
    runs = {}
    for spec in sc.simulations:
        runs[spec.controller] = flatfall.simulate(
            sc.device, plan, controller=spec.controller, initial_error=spec.initial_error
        )
    return sc, plan, s, runs


def hlines(ax):
    """The y of every horizontal line drawn across the axes (axhline)."""
    ys = []
    for line in ax.get_lines():
        x, y = line.get_xdata(), line.get_ydata()
        if len(y) == 2 and y[0] == y[1] and list(x) == [0, 1]:
            ys.append(float(y[0]))
    return ys


def texts(fig):
    return " ".join(t.get_text() for ax in fig.axes for t in ax.texts)


def legend_labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_fig2_draws_the_theta3_range(demo):
    sc, _, s, _ = demo
    fig = figures.plan_angles_figure(s, sc.limits, sc.name)
    ax = fig.axes[0]
    assert {0.0, 90.0} <= set(hlines(ax))
    assert any("range 0 to 90 deg" in lab for lab in legend_labels(ax))
    assert len(ax.patches) >= 1  # the band


def test_fig3_says_no_limit_was_set_and_marks_the_implausible_rotor(demo):
    sc, _, s, _ = demo
    fig = figures.plan_speeds_figure(s, sc.limits, sc.name)
    assert texts(fig).count("no speed limit set") == 3
    rotor1 = fig.axes[0]
    assert PLAUSIBLE_ROTOR_SPEED in hlines(rotor1)
    assert any("rpm" in lab for lab in legend_labels(rotor1))


def test_fig3_draws_the_speed_limits_when_set():
    sc = load(SCEN / "sized_rotors.toml")
    plan = flatfall.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)
    s = plan.sample(np.linspace(0.0, plan.duration, 201))
    fig = figures.plan_speeds_figure(s, sc.limits, sc.name)
    for ax in fig.axes:
        assert {60.0, -60.0} <= set(hlines(ax))
    assert "no speed limit set" not in texts(fig)


def test_fig7_clips_the_paper_pd_and_says_so(demo):
    sc, _, s, runs = demo
    fig = figures.responses_figure(3, s, runs, sc.limits, sc.simulations[0].initial_error)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    # The axes show theta3's range, not the PD's 2756 deg.
    assert -15 < lo < 0 and 90 < hi < 110
    assert {0.0, 90.0} <= set(hlines(ax))
    note = texts(fig)
    assert "pd leaves the range shown" in note and "clipped" in note and "2,756 deg" in note
    assert "replan" not in note  # the replanned run stays within
    assert any("paper's flat-output PD" in lab for lab in legend_labels(ax))
    assert "(2, -2, 2, 1) deg" in ax.get_title()


def test_responses_within_range_have_no_note(demo):
    sc, _, s, runs = demo
    fig = figures.responses_figure(1, s, runs, sc.limits)
    assert texts(fig) == ""
    assert {"plan (the reference)"} <= set(legend_labels(fig.axes[0]))


def test_a_stopped_run_is_marked(demo):
    sc, plan, s, _ = demo
    with pytest.warns(flatfall.FlatfallWarning):
        r = flatfall.simulate(sc.device, plan, kp=1e9, partial=True)
    fig = figures.responses_figure(0, s, {"pd": r}, sc.limits)
    assert "pd stopped at t = " in texts(fig)


def test_singular_map_is_legible_and_marks_both_ends(demo):
    sc, _, s, _ = demo
    for samples in (s, None):  # with the planned path, and without (a failed pre-check)
        fig = figures.singular_map_figure(sc.device, sc.maneuver, samples)
        ax = fig.axes[0]
        labels = legend_labels(ax)
        assert {"D > 0", "D < 0"} <= set(labels)
        assert any(lab.startswith("D = 0") for lab in labels)
        assert ("planned path" in labels) == (samples is not None)
        handles = ax.get_legend().legend_handles
        colours = {
            lab: mcolors.to_hex(h.get_facecolor() if lab.startswith("D ") and "=" not in lab
                                else h.get_color())
            for lab, h in zip(labels, handles)
            if lab.startswith("D")
        }  # fmt: skip
        assert len(set(colours.values())) == 3, colours
        title = ax.get_title()
        assert "nabla" not in title and "f_{13}" not in title
        notes = " ".join(t.get_text() for t in ax.texts)
        assert "start (20, 20) deg" in notes and "end (0, 0) deg" in notes


def test_speed_check_is_the_one_place_for_limits_and_peaks():
    none = speed_check(flatfall.Limits(), (4696.0, 122.8, 22.0))
    assert not none.any_limit
    (first, implausible) = none.notes("the plan")
    assert "no actuator speed limit was applied" in first
    assert "4696.0 rad/s (44,843 rpm)" in first and "hinge 22.0 rad/s (210 rpm)" in first
    assert "rotor 1" in implausible and "plausibly" in implausible
    capped = speed_check(flatfall.Limits(rotor_speed=60.0, hinge_speed=10.0), (50, 70, 5))
    assert capped.any_limit
    assert [a.over_limit for a in capped.actuators] == [False, True, False]
    assert [n for n in capped.notes("x") if "exceeds its limit of 60.0 rad/s" in n]
    assert math.isclose(rpm(2 * math.pi), 60.0)
    # The device's own actuator limits apply too: the tighter one counts.
    dev = flatfall.Device.paper_laptop().with_actuators(max_speed=[100.0, None, 5.0])
    both = speed_check(flatfall.Limits(hinge_speed=10.0), (50, 70, 7), dev)
    assert both.any_limit and [a.limit for a in both.actuators] == [100.0, None, 5.0]
    assert [a.over_limit for a in both.actuators] == [False, False, True]
    # A rotor's limit says what its motor reaches: no guess about plausible speeds for it.
    fast = speed_check(
        flatfall.Limits(), (1943.0, 1500.0, 7), dev.with_actuators(max_speed=[3141.6, None, None])
    )
    assert [a.plausible for a in fast.actuators] == [None, 1000.0, None], fast
    assert [n for n in fast.notes("x") if "plausibly" in n and "rotor 2" in n]
    assert not [n for n in fast.notes("x") if "plausibly" in n and "rotor 1" in n]


def test_degrees_in_files_are_rounded_for_reading_only(laptop):
    assert outputs.deg(math.radians(30)) == 30.0
    assert outputs.deg([math.radians(20), None]) == [20.0, None]
    assert outputs.sig12(0.1 + 0.2) == 0.3
    real = flatfall.plan(laptop, flatfall.Maneuver.paper_reversed()).report
    report = flatfall.PlanReport(
        **{**real.to_dict(), "theta3_range": (0.0, math.pi / 2), "peak_speeds": (10.0, 0, 0)}
    )
    plan = outputs.plan_json(report)
    assert plan["theta3_range_deg"] == [0.0, 90.0]
    assert plan["peak_speeds_rad_s"] == (10.0, 0, 0)
    assert plan["peak_speeds_rpm"] == [rpm(10.0), 0.0, 0.0]
    assert "theta3_range" not in plan and plan["status"] == real.status


# Keys of report.json without a unit suffix: names, flags, counts and dimensionless figures
# (outputs.REPORT_UNITS lists the dimensionless ones).
UNITLESS = {
    *("units", "scenario", "source", "notes", "maneuver", "limits", "check", "plan"),
    *("simulations", "pd", "replan", "adaptive", "regularity", "flat_inverse", "status"),
    *("family", "degree", "windings", "iterations", "qp_solves", "qp_iterations", "objective"),
    *("samples", "verified_points", "psi_turns", "controller", "theta3_within_limits"),
    *("lambda3_events", "replans", "replan_failures", "replan_rejections", "stopped", "reason"),
    *("d_over_abs_an", "f13_change", "cos_theta", "min_abs_cos_theta", "identified_k", "true_k"),
}
DIMENSIONLESS_SUFFIXES = ("_rel", "_rel_std", "_d_over_abs_an")


def unitless_keys(x, path=""):
    """The keys of a JSON document that name no unit."""
    if isinstance(x, list):
        return [k for v in x for k in unitless_keys(v, path)]
    if not isinstance(x, dict):
        return []
    bad = []
    for k, v in x.items():
        named = k.endswith((*outputs.UNIT_SUFFIXES, *DIMENSIONLESS_SUFFIXES))
        if not (named or k in UNITLESS):
            bad.append(path + k)
        bad += unitless_keys(v, f"{path}{k}.")
    return bad


@pytest.mark.parametrize(
    "name, regularity", [("paper_reversed", "flat_inverse"), ("drop_from_rest", "d_sign")]
)
def test_report_json_names_every_unit_and_agrees_with_the_objects(tmp_path, name, regularity):
    path = SCEN / f"{name}.toml"
    assert cli.main(["-q", "run", str(path), "--out", str(tmp_path)]) == cli.EXIT_OK
    text = (tmp_path / "report.json").read_text()
    report = json.loads(text)
    assert unitless_keys(report) == []
    assert report["units"] == outputs.REPORT_UNITS and "_rad_s2 (accelerations)" in text
    assert not re.search(r"-0\.0[,\]\s]", text), "a zero written as -0.0"
    sc = load(path)
    plan = flatfall.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)
    rep, got = plan.report, report["plan"]
    assert rep.regularity == got["regularity"] == regularity
    assert got["peak_accels_rad_s2"] == list(rep.peak_accels)
    assert got["margin_accel_rad_s2"] == ["inf"] * 3 and list(rep.margin_accel) == [math.inf] * 3
    margin = {"flat_inverse": "margin_f13_dot_1_s", "d_sign": "margin_d_over_abs_an"}
    assert got[margin[regularity]] == rep.margin_flat and "margin_flat" not in got
    assert got["min_abs_d_over_abs_an"] == rep.min_abs_d
    for spec in sc.simulations:
        if spec.controller == "pd" and regularity == "d_sign":
            continue
        kw = {"dt": spec.dt, "initial_error": spec.initial_error, "partial": True}
        s = flatfall.simulate(sc.device, plan, controller=spec.controller, **kw).summary
        run_json = report["simulations"][spec.controller]
        assert run_json["final_flat_error_deg"] == outputs.deg(s.final_flat_error)
        assert run_json["time_saturated_s"] == s.time_saturated
        assert run_json["peak_momentum_rel"] == s.peak_momentum
        assert [e["t_s"] for e in run_json["replan_rejections"]] == [
            t for t, _ in s.replan_rejections
        ]
        found = s.identification
        if found is not None:
            assert run_json["trusted_at_s"] == found.trusted_at
            assert run_json["time_constants_s"] == list(found.time_constants)
            assert run_json["k_error_rel"] == found.k_error
            assert run_json["gyro_bias_std_rad_s"] == found.gyro_bias_std
    assert set(report["simulations"]) == {s.controller for s in sc.simulations} - (
        {"pd"} if regularity == "d_sign" else set()
    )


def test_json_writes_zero_as_zero():
    assert json.dumps(outputs.jsonable({"a": -0.0, "b": [np.float64(-0.0)]})) == (
        '{"a": 0.0, "b": [0.0]}'
    )


# --- the command line --------------------------------------------------------------------------

OPTIONS = {
    "run": ["--out", "SCENARIO.toml"],
    "check": ["--out", "SCENARIO.toml"],
    "min-duration": ["SCENARIO.toml"],
    "reach": ["SCENARIO.toml"],
    "montecarlo": ["-n N", "--controller", "--seed", "--out", "SCENARIO.toml"],
    "export": ["--out FILE", "SCENARIO.toml"],
}


def help_of(capsys, *argv):
    with pytest.raises(SystemExit) as e:
        cli.main([*argv, "--help"])
    assert e.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", sorted(OPTIONS))
def test_help_of_every_subcommand_lists_its_options_and_exit_codes(capsys, command):
    text = help_of(capsys, command)
    for option in [*OPTIONS[command], "--quiet", "--verbose"]:
        assert option in text, (command, option)
    assert "example: flatfall " + command in text
    for code in cli.EXIT_CODES:
        assert f"{code:>3}  " in text
    assert "``" not in text


def test_top_level_help_lists_commands_and_exit_codes(capsys):
    text = help_of(capsys)
    for command in OPTIONS:
        assert command in text
    assert "exit status:" in text and "130  interrupted" in text and "``" not in text


def test_version_comes_from_the_package_metadata(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"flatfall {flatfall.__version__}"


def test_exit_codes_are_as_documented(tmp_path):
    ok = SCEN / "paper_reversed.toml"
    assert run("check", str(ok)).returncode == cli.EXIT_OK
    # argparse's own status for bad arguments would be 2, the infeasible one.
    for argv in (("check",), ("run", str(ok)), ("montecarlo", str(ok), "-n", "x"), ("nope",)):
        r = run(*argv)
        assert r.returncode == cli.EXIT_BAD_INPUT, (argv, r.stderr)
    r = run("montecarlo", str(ok), "-n", str(10**12))
    assert r.returncode == cli.EXIT_BAD_INPUT and "-n must be" in r.stderr
    absurd = tmp_path / "absurd.toml"
    absurd.write_text(ok.read_text().replace("theta3_deg = [0.0, 90.0]", "theta3_deg = [0, 9e9]"))
    assert run("check", str(absurd)).returncode == cli.EXIT_BAD_INPUT
    assert run("check", str(SCEN / "paper_as_printed.toml")).returncode == cli.EXIT_INFEASIBLE


def test_quiet_prints_no_notes(tmp_path):
    r = run("run", str(SCEN / "paper_reversed.toml"), "--out", str(tmp_path), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "note:" not in r.stderr and "plan status" in r.stdout
    assert (tmp_path / "report.json").is_file()


def test_progress_bar_counts_and_stays_quiet_when_asked(capsys, monkeypatch):
    # A console of its own: a cli.main(["-q", ...]) of an earlier test leaves a quiet one.
    monkeypatch.setattr(cli, "_console", cli.Console())
    times = iter([0.0, 2.0, 4.0, 6.0])
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(times))
    bar = cli.ProgressBar("work")
    bar(5, 10)
    bar(10, 10)
    err = capsys.readouterr().err
    assert "work: 5/10 (50 %), 2.0 s, ~2 s left" in err and "work: 10/10 (100 %)" in err
    monkeypatch.setattr(cli, "_console", cli.Console(quiet=True))
    bar(10, 10)
    assert capsys.readouterr().err == ""


def _slow(outcome):
    """A task past the progress line's first second that ends in `outcome`."""

    def fn():
        time.sleep(1.2)
        if outcome == "failed":
            raise flatfall.ConvergenceError("no convergence")
        if outcome == "interrupted":
            raise KeyboardInterrupt
        return 42

    return fn


@pytest.mark.parametrize(
    "outcome, line",
    [
        ("done", "work: done in 1."),
        ("failed", "work: failed after 1."),
        ("interrupted", "work: interrupted after 1."),
    ],
)
def test_the_progress_line_says_how_the_work_ended(capsys, monkeypatch, outcome, line):
    monkeypatch.setattr(cli, "_console", cli.Console())
    if outcome == "done":
        assert cli._with_progress("work", _slow(outcome)) == 42
    else:
        with pytest.raises((flatfall.ConvergenceError, KeyboardInterrupt)):
            cli._with_progress("work", _slow(outcome))
    err = capsys.readouterr().err
    assert err.startswith("work ...\n") and line in err
    assert ("done" in err) == (outcome == "done")
