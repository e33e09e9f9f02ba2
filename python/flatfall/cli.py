"""The flatfall command: check, plan, simulate and plot a scenario file.

    flatfall run SCENARIO.toml --out DIR     plan, simulate, write report.json,
        [--animate [--frames N]]             trajectory.csv and the figures (with
                                             --animate, animation.gif and a strip)
    flatfall check SCENARIO.toml [--out DIR] the feasibility pre-check only (with --out,
                                             the singular-set map)
    flatfall min-duration SCENARIO.toml      the shortest fall meeting the speed limits
    flatfall reach SCENARIO.toml             which psi turns any admissible path makes, and
                                             the tilt that landing at psi_f takes
    flatfall export SCENARIO.toml --out F    plan and write the plan image (bytes) that the
                                             firmware example and the C interface read
    flatfall montecarlo SCENARIO.toml -n N   landing statistics over random dispersions,
        [--controller pd|replan|adaptive|both|all] [--dispersions realistic]
                                             PD vs replanning; writes montecarlo.json (the
        [--seed S] [--out DIR]               statistics and worst cases) and a histogram
    flatfall atlas SCENARIO.toml --out DIR   plan the drop from every release posture of a
        [--grid SPEC] [--scheduler ADDRESS]  grid; writes atlas.nc, atlas.csv, heat maps
                                             and summary.txt
    flatfall size-rotors SCENARIO.toml       the smallest rotor radii with which a fraction
        [--grid SPEC] [--coverage F]         of the grid's release postures plan within the
        [--min-radius R] [--max-radius R]    motor limits; writes sizing.json, prints a
        [--out DIR]                          table

Global options: --version, --quiet (no progress or notes), --verbose (stage timings, and
the traceback of an internal error). The exit status is one of EXIT_CODES (printed by
--help); the reason of a failure is printed as one paragraph on stderr.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import socket
import sys
import textwrap
import threading
import time
import warnings
from collections.abc import Callable, Collection
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import numpy as np

from flatfall import _core
from flatfall._core import FlatfallWarning, ParameterError, PlannerSettings, TooLargeError
from flatfall.animate import DEFAULT_FPS, DEFAULT_FRAMES, MAX_FRAMES, animate, animate_strip
from flatfall.atlas import atlas_result, grid_axes, heat_maps
from flatfall.montecarlo import (
    DEFAULT_DISPERSIONS,
    MAX_RUNS,
    PRESETS,
    MonteCarloResult,
    monte_carlo,
    near_singular_note,
)
from flatfall.outputs import (
    REPORT_UNITS,
    check_json,
    deg,
    jsonable,
    plan_json,
    sig12,
    summary_json,
    write_csv,
)
from flatfall.scenario import MonteCarloSpec, Scenario, ScenarioError, load
from flatfall.sizing import size_rotors
from flatfall.speeds import speed_check

T = TypeVar("T")

EXIT_OK, EXIT_BAD_INPUT, EXIT_INFEASIBLE, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED = 130

EXIT_CODES = {
    EXIT_OK: "success (for reach: the turn is reachable)",
    EXIT_BAD_INPUT: "bad input: an unreadable or malformed scenario file, bad arguments, "
    "an angle that looks like degrees, a request too large for the memory",
    EXIT_INFEASIBLE: "infeasible: the pre-check or the planner finds no trajectory, the "
    "planner does not converge, or (reach) no admissible path makes the turn",
    EXIT_INTERNAL: "internal error (a bug in flatfall; --verbose shows the traceback)",
    EXIT_INTERRUPTED: "interrupted by Ctrl-C",
}
"""Exit status of the command and what it means."""


class Console:
    """What the command prints besides its results: notes and progress (not with --quiet),
    stage timings and tracebacks (with --verbose)."""

    def __init__(self, quiet: bool = False, verbose: bool = False):
        self.quiet = quiet
        self.verbose = verbose

    def note(self, text: str) -> None:
        if not self.quiet:
            _say(text)

    def detail(self, text: str) -> None:
        if self.verbose and not self.quiet:
            _say(text)


_console = Console()


def _say(text: str) -> None:
    print(textwrap.fill(text, width=100), file=sys.stderr)


class ProgressBar:
    """A progress bar on stderr for counted work, called as ``bar(done, total)`` (the
    ``progress`` callback of :func:`flatfall.monte_carlo`). It appears once the work has
    taken a second; on a terminal it redraws one line (done, percent, elapsed and remaining
    time), elsewhere it prints a line then, at every tenth of the work and every 10 s.
    Silent with --quiet."""

    WIDTH = 30

    def __init__(self, label: str):
        self.label = label
        self.start = time.perf_counter()
        self.shown = False
        self.tenth = 0
        self.printed = 0.0  # when the last line was printed (not on a terminal)
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        elapsed = time.perf_counter() - self.start
        if _console.quiet or elapsed < 1.0 or total <= 0:
            return
        frac = min(done / total, 1.0)
        left = elapsed * (1 - frac) / frac if frac > 0 else math.inf
        eta = f", ~{left:.0f} s left" if math.isfinite(left) and done < total else ""
        text = f"{self.label}: {done}/{total} ({100 * frac:.0f} %), {elapsed:.1f} s{eta}"
        if self.tty:
            bar = "#" * round(self.WIDTH * frac)
            print(f"\r[{bar:<{self.WIDTH}}] {text}   ", end="", file=sys.stderr, flush=True)
            self.shown = True
        elif not self.printed or int(10 * frac) > self.tenth or elapsed > self.printed + 10:
            self.tenth = int(10 * frac)
            self.printed = elapsed
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.shown:
            print(file=sys.stderr)
            self.shown = False


def _with_progress(label: str, fn: Callable[[], T]) -> T:
    """Run fn; if it takes longer than a second, print a progress line until it ends, then
    how it ended: done, failed (its error follows) or interrupted (not with --quiet)."""
    if _console.quiet:
        return fn()
    done = threading.Event()
    start = time.perf_counter()
    outcome = "failed"  # until fn returns

    def ticker() -> None:
        if done.wait(1.0):
            return
        if sys.stderr.isatty():
            while not done.wait(0.5):
                elapsed = time.perf_counter() - start
                print(f"\r{label} ... {elapsed:5.1f} s", end="", file=sys.stderr, flush=True)
            print(file=sys.stderr)
        else:
            print(f"{label} ...", file=sys.stderr, flush=True)
            done.wait()
        how = "done in" if outcome == "done" else f"{outcome} after"
        print(f"{label}: {how} {time.perf_counter() - start:.1f} s", file=sys.stderr)

    th = threading.Thread(target=ticker, daemon=True)
    th.start()
    try:
        result = fn()
        outcome = "done"
        return result
    except KeyboardInterrupt:
        outcome = "interrupted"
        raise
    finally:
        done.set()
        th.join()


def _deg(x: float) -> float:
    return math.degrees(x)


def _plan(sc: Scenario) -> _core.Plan:
    start = time.perf_counter()
    plan = _with_progress(
        "planning", lambda: _core.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)
    )
    _console.detail(f"planned in {time.perf_counter() - start:.3f} s")
    return plan


def _precheck(sc: Scenario) -> _core.CheckResult:
    """The pre-check of the scenario's maneuver with its own [planner] regularity and family,
    as its plan is made."""
    opts = {k: v for k, v in sc.planner.items() if k in ("regularity", "family")}
    return _core.check(sc.device, sc.maneuver, sc.limits, **opts)


def _f13_text(pre: _core.CheckResult) -> str:
    return (
        f"f13_dot = {pre.f13_dot[0]:.4e} and {pre.f13_dot[1]:.4e} 1/s share the sign of the "
        f"change of f13 ({pre.f13_change:.4e})"
    )


def _pd_cannot_fly(pre: _core.CheckResult) -> str | None:
    """Why the paper's PD cannot fly the plan the pre-check foresees, None where it can.
    check gives no reason when the ends would allow a flat-inverse plan: then it is the
    scenario's [planner] regularity = "d_sign" that keeps only D away from 0."""
    if pre.regularity == "flat_inverse":
        return None
    return pre.flat_inverse or (
        '[planner] regularity = "d_sign" keeps only D away from 0, not f13_dot (which the '
        f"paper's PD divides by), although the ends would allow it ({_f13_text(pre)}); leave "
        'regularity out or set it to "flat_inverse" to fly the plan with the paper\'s PD'
    )


def _check_text(sc: Scenario, pre: _core.CheckResult) -> str:
    why = _pd_cannot_fly(pre)
    if why is None:
        flat = f"{_f13_text(pre)}, so the paper's PD can fly the plan"
    else:
        flat = (
            "the plan keeps D of one sign (regularity d_sign) and is flown by the replanning "
            f"controller; the paper's PD cannot fly it: {why}"
        )
    return (
        f"{sc.name}: the pre-check passes. D/|A n| = {pre.d[0]:.4f} at the start and "
        f"{pre.d[1]:.4f} at the end (one sign); {flat}; cos(theta) = "
        f"{pre.cos_theta[0]:.4f}, {pre.cos_theta[1]:.4f}; psi_dot at the ends (eq. 7) = "
        f"{pre.psi_dot[0]:.4e}, {pre.psi_dot[1]:.4e} rad/s."
    )


def _singular_map_anyway(sc: Scenario, out: Path | None) -> None:
    """Write the singular-set map with both ends of the maneuver (no path) to ``out``: what
    a failed pre-check leaves to look at."""
    if out is None:
        return
    try:
        from flatfall import figures as fig
    except ImportError as e:
        _console.note(f"figure skipped: {e} (pip install 'flatfall[plot]' for matplotlib)")
        return
    _out_dir(out)
    name = fig.singular_map(out, sc.device, sc.maneuver)
    _console.note(f"wrote {out / name} (the singular sets and both ends of the maneuver)")


def _out_dir(out: Path) -> Path:
    """Create the output directory ``out`` (before any work) or say why it cannot be."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        why = "a file of that name exists" if out.exists() else (e.strerror or str(e))
        raise ParameterError(
            f"--out {out}: cannot make an output directory there ({why}); give the path of a "
            "directory that exists or can be created"
        ) from None
    return out


def _checked(sc: Scenario, out: Path | None) -> _core.CheckResult:
    """The pre-check (:func:`_precheck`), its text printed; on failure, the singular-set map
    is written to ``out`` before the error propagates."""
    try:
        pre = _precheck(sc)
    except _core.InfeasibleError:
        _singular_map_anyway(sc, out)
        raise
    print(_check_text(sc, pre))
    return pre


def cmd_check(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    out = Path(args.out) if args.out else None
    _checked(sc, out)
    if out is not None:
        _singular_map_anyway(sc, out)
    return EXIT_OK


_ACTUATORS = ("rotor 1", "rotor 2", "hinge")


def cmd_min_duration(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    given = (*(sc.limits.rotor_speed or (None, None)), sc.limits.hinge_speed)
    if all(v is None for v in (*given, *sc.device.max_speed)):
        raise ScenarioError(
            f"{sc.source}: key 'limits': min-duration needs a speed limit: rotor_speed_rad_s or "
            "hinge_speed_rad_s in [limits], or max_speed_rad_s / max_speed_rpm in "
            "[device.actuators.rotor1], .rotor2 or .hinge"
        )
    opts = {
        k: v
        for k, v in sc.planner.items()
        if k in ("family", "regularity", "samples", "degree", "max_iterations", "settings")
    }
    r = _with_progress(
        "minimum duration",
        lambda: _core.min_duration(sc.device, sc.maneuver, sc.limits, **opts),
    )
    print(
        f"{sc.name}: at {sc.maneuver.duration:.4f} s the min-max plan's peak is "
        f"{r['min_peak_ratio']:.4f} x the limit"
    )
    for i, name in enumerate(_ACTUATORS):
        lim = r["limits"][i]  # the scenario's limits with the device's applied
        if lim is not None:
            alone = r["min_peak_each"][i]
            print(
                f"  {name}: limit {lim:.3f} rad/s, min-max plan peak {r['min_peak_speeds'][i]:.3f}"
                " rad/s, alone "
                + (
                    "not found (that run did not converge)"
                    if alone is None
                    else f"{alone:.3f} rad/s"
                )
            )
        else:
            print(
                f"  {name}: no speed limit, min-max plan peak {r['min_peak_speeds'][i]:.3f} rad/s"
            )
    print(
        f"shortest fall meeting the limits: {r['min_duration']:.4f} s "
        f"(drop height {r['min_drop_height']:.3f} m); exact time scaling gives "
        f"{r['min_duration_scaled']:.4f} s with the boundary rates scaled too"
    )
    p = r["plan"].report
    print(
        f"confirmed by a plan at {r['min_duration']:.4f} s: peaks "
        f"{p.peak_speeds[0]:.3f}, {p.peak_speeds[1]:.3f}, {p.peak_speeds[2]:.3f} rad/s"
    )
    accel = [
        sc.device.accel_limits,
        [*(sc.limits.rotor_accel or (None, None)), sc.limits.hinge_accel],
    ]
    limited = [n for i, n in enumerate(_ACTUATORS) if any(a[i] is not None for a in accel)]
    if limited:
        _console.note(
            f"note: min-duration meets the speed limits only; the acceleration and torque limits "
            f"of {', '.join(limited)} are not part of it (flatfall run plans with them)"
        )
    return EXIT_OK


def _reach_text(sc: Scenario) -> tuple[bool, str]:
    r = _core.psi_reach(sc.device, sc.maneuver, sc.limits)
    lo, hi = r.turn
    if not r.resolved:
        span = (
            "any turn as far as the bound can tell (an end lies so near D = 0 that the bound's "
            "grid cannot follow the turn there)"
        )
    elif math.isinf(lo):
        span = (
            "any turn (a level circle of D lies wholly within the Euler bound and can be wound "
            "around)"
        )
    else:
        span = f"{_deg(lo):.3f} to {_deg(hi):.3f} deg"
    text = (
        f"{sc.name}: psi_f - psi_0 = {_deg(r.needed):.3f} deg (modulo 360); admissible paths "
        f"(D monotone, |theta| within the Euler bound, theta3 in range) turn psi by {span}; "
        f"theta3's share {_deg(r.hinge_share[0]):.4f} to {_deg(r.hinge_share[1]):.4f} deg."
    )
    if r.theta_needed is not None:
        how = " and go round a level circle of D (a tumble)" if r.winds else ""
        text += (
            f" Every such path that lands at psi_f reaches |theta| >= "
            f"{_deg(r.theta_needed):.1f} deg{how}."
        )
    elif r.resolved:
        text += (
            f" The nearest turn that lands at psi_f lies {_deg(r.gap):.3f} deg outside the "
            f"range (the bound's allowance is {_deg(r.slack):.3f} deg)."
        )
    text += (
        " Paths along which D turns back (regularity d_sign, as every drop from rest plans)"
        " are not bounded by this."
    )
    return r.reachable, text


def cmd_reach(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    ok, text = _reach_text(sc)
    print(text)
    return EXIT_OK if ok else EXIT_INFEASIBLE


def _table(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _pd_refusal(sc: Scenario, plan: _core.Plan) -> _core.InfeasibleError | None:
    """The simulator's own typed refusal of the paper's PD on `plan` (it divides by
    lambda3 = -f13_dot, which a plan of regularity d_sign lets reach 0), None where the PD
    can fly it."""
    if plan.report.regularity == "flat_inverse":
        return None
    try:
        _core.simulate(sc.device, plan, controller="pd")
    except _core.InfeasibleError as e:
        return e
    return None


def _simulate(sc: Scenario, plan: _core.Plan, spec: Any) -> _core.Simulation:
    """One closed-loop run of the scenario; a run that stops early is kept (partial records)
    and its stop is printed as a note."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FlatfallWarning)
        r = _with_progress(
            f"simulating ({spec.controller})",
            lambda: _core.simulate(
                sc.device,
                plan,
                controller=spec.controller,
                dt=spec.dt,
                initial_error=spec.initial_error,
                partial=True,
            ),
        )
    for w in caught:
        _console.note(f"note: {spec.controller}: {w.message}")
    _console.detail(f"simulated {spec.controller}: {len(r.t)} samples")
    return r


def _run_report(
    sc: Scenario,
    pre: _core.CheckResult,
    plan: _core.Plan,
    runs: dict[str, _core.Simulation],
) -> dict[str, Any]:
    """report.json: every key with its unit (see flatfall.outputs)."""
    m = sc.maneuver
    return {
        "units": REPORT_UNITS,
        "scenario": sc.name,
        "source": sc.source,
        "maneuver": {
            "duration_s": m.duration,
            "drop_height_m": sig12(m.drop_height),
            "start_deg": deg(m.start),
            "end_deg": deg(m.end),
            "start_rates_deg_s": deg(m.start_rates),
            "end_rates_deg_s": deg(m.end_rates),
        },
        "limits": {
            "theta3_deg": deg(sc.limits.theta3),
            "rotor_speed_rad_s": sc.limits.rotor_speed,
            "hinge_speed_rad_s": sc.limits.hinge_speed,
        },
        "check": {**check_json(pre), "flat_inverse": _pd_cannot_fly(pre)},
        "plan": plan_json(plan.report),
        "simulations": {name: summary_json(r.summary) for name, r in runs.items()},
    }


def _speed_notes(
    sc: Scenario, rep: _core.PlanReport, runs: dict[str, _core.Simulation]
) -> list[str]:
    """Notes on the plan's and the runs' peak speeds (flatfall.speeds.speed_check)."""
    notes = speed_check(sc.limits, rep.peak_speeds, sc.device).notes("the plan")
    for name, r in runs.items():
        check = speed_check(sc.limits, r.summary.peak_speeds, sc.device)
        notes += [n for n in check.notes(f"the {name} run") if "no actuator" not in n]
    return notes


def _singular_notes(rep: _core.PlanReport) -> list[str]:
    """A note when the plan comes close to the singular set D = 0 (eq. 7)."""
    note = near_singular_note(rep)
    return [] if note is None else [f"note: {note}; flatfall montecarlo says how this one fares"]


def _range_notes(sc: Scenario, runs: dict[str, _core.Simulation]) -> list[str]:
    """Notes on the runs whose theta3 left its limits (the figures clip them)."""
    lo, hi = (math.degrees(x) for x in sc.limits.theta3)
    notes = []
    for name, r in runs.items():
        a, b = (math.degrees(x) for x in r.summary.theta3_range)
        if a < lo or b > hi:
            notes.append(
                f"note: the {name} run takes theta3 over {a:,.1f} .. {b:,.1f} deg, beyond its "
                f"limits {lo:g} .. {hi:g} deg (Fig. 7 shows it clipped)."
            )
    return notes


def _animation(out: Path, plan: _core.Plan, frames: int) -> list[str]:
    """--animate: the GIF of the plan and its 4-frame strip (flatfall.animate), or a note
    when matplotlib or pillow is missing."""
    try:
        gif = _with_progress(
            "animation", lambda: animate(plan, out / "animation.gif", frames=frames)
        )
        strip = animate_strip(plan, out / "animation_strip.png")
    except ImportError as e:
        _console.note(f"animation skipped: {e}")
        return []
    return [gif.name, strip.name]


def cmd_run(args: argparse.Namespace) -> int:
    if args.frames is not None and not args.animate:
        raise ParameterError("--frames sets the frames of --animate's GIF; give --animate too")
    frames = DEFAULT_FRAMES if args.frames is None else args.frames
    if not 1 <= frames <= MAX_FRAMES:
        raise ParameterError(f"--frames must be in 1..{MAX_FRAMES}, got {frames}")
    sc = load(args.scenario)
    out = _out_dir(Path(args.out))
    pre = _checked(sc, out)
    plan = _plan(sc)
    rep = plan.report
    n = round(plan.duration / 1e-3) + 1
    t = np.linspace(0.0, plan.duration, n)
    s = plan.sample(t)
    runs = {}
    refusal = _pd_refusal(sc, plan) if any(r.controller == "pd" for r in sc.simulations) else None
    for spec in sc.simulations:
        if spec.controller == "pd" and refusal is not None:
            _console.note(f"note: pd not run: {refusal}")
            continue
        runs[spec.controller] = _simulate(sc, plan, spec)
    # trajectory.csv: the plan, then each run, sampled at their own times.
    rows = [
        (
            "plan",
            np.column_stack([t, s.psi, s.theta, s.phi, s.theta3, s.rotor_speeds]),
        )
    ]
    for name, r in runs.items():
        rows.append((name, np.column_stack([r.t, r.posture, r.rotor_speeds])))
    write_csv(out / "trajectory.csv", rows)
    report = _run_report(sc, pre, plan, runs)
    report["notes"] = _speed_notes(sc, rep, runs) + _singular_notes(rep) + _range_notes(sc, runs)
    (out / "report.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    figures: list[str] = []
    try:
        from flatfall import figures as fig
    except ImportError as e:
        _console.note(f"figures skipped: {e} (pip install 'flatfall[plot]' for matplotlib)")
    else:
        figures = _with_progress("figures", lambda: fig.write_all(out, sc, plan, s, runs))
    if args.animate:
        figures += _animation(out, plan, frames)
    table = [("quantity", "value")]
    table.append(
        (
            "plan status",
            f"{rep.status} ({rep.iterations} SCP iterations, "
            f"{rep.qp_solves} QPs, {rep.solve_time * 1e3:.1f} ms)",
        )
    )
    table.append(("peak speeds (rad/s)", ", ".join(f"{v:.3f}" for v in rep.peak_speeds)))
    table.append(("peak accelerations (rad/s^2)", ", ".join(f"{v:.4g}" for v in rep.peak_accels)))
    table.append(("regularity", rep.regularity))
    table.append(
        (
            "theta3 range (deg)",
            f"{_deg(rep.theta3_range[0]):.3f} .. {_deg(rep.theta3_range[1]):.3f}",
        )
    )
    table.append(("plan end error (deg)", ", ".join(f"{_deg(v):.2e}" for v in rep.end_error)))
    for name, r in runs.items():
        sm = r.summary
        table.append(
            (f"{name}: final error (deg)", ", ".join(f"{_deg(v):.3g}" for v in sm.final_error))
        )
        table.append(
            (
                f"{name}: theta3 range (deg)",
                f"{_deg(sm.theta3_range[0]):.2f} .. {_deg(sm.theta3_range[1]):.2f}",
            )
        )
        table.append(
            (f"{name}: peak speeds (rad/s)", ", ".join(f"{v:.1f}" for v in sm.peak_speeds))
        )
        found = sm.identification
        if found is not None:
            trusted = found.trusted_at
            table.append(
                (
                    f"{name}: identified K",
                    f"|K - K_true|/|K_true| = {found.k_error:.2e}, trusted from "
                    + ("never" if trusted is None else f"t = {trusted:.3f} s"),
                )
            )
            table.append(
                (
                    f"{name}: servo lags (ms)",
                    ", ".join(f"{1e3 * v:.3g}" for v in found.time_constants),
                )
            )
    print(_table(table))
    for note in report["notes"]:
        _console.note(note)
    print(
        f"wrote {out / 'report.json'}, {out / 'trajectory.csv'}"
        + "".join(f", {out / f}" for f in figures)
    )
    return EXIT_OK


def _deg_list(v: Any) -> list[float]:
    return [_deg(float(x)) for x in v]


def _theta3_excess_deg(r: MonteCarloResult, limits: tuple[float, float]) -> np.ndarray:
    """How far theta3 went past its limits in each run (deg; 0 when within)."""
    lo, hi = limits
    e = np.maximum(lo - r.theta3_range[:, 0], r.theta3_range[:, 1] - hi)
    return np.degrees(np.maximum(e, 0.0))


def _mc_json(r: MonteCarloResult, seconds: float, limits: tuple[float, float]) -> dict[str, Any]:
    s = r.summary
    excess = _theta3_excess_deg(r, limits)
    worst = []
    for w in s.worst:
        d = w.draw
        worst.append(
            {
                "index": w.index,
                "success": w.success,
                "final_error_deg": _deg_list(w.final_error),
                "theta3_range_deg": _deg_list(w.theta3_range),
                "theta3_within": w.theta3_within,
                "peak_speeds_rad_s": list(w.peak_speeds),
                "stop_reason": w.stop_reason,
                "draw": {
                    "initial_error_deg": _deg_list(d["initial_error"]),
                    "mass_factor": list(d["mass_factor"]),
                    "com_offset_m": [list(c) for c in d["com_offset"]],
                    "lag_s": list(d["lag"]),
                    "sensor_seed": d["sensor_seed"],
                    "rejected": d["rejected"],
                },
            }
        )
    levels = [int(x) for x in s.percentile_levels]
    return {
        "runs": s.runs,
        "successes": s.successes,
        "success_rate": s.success_rate,
        "within_tolerance": s.within_tolerance,
        "theta3_within": s.theta3_within,
        "stopped": s.stopped,
        "rejected_draws": s.rejected_draws,
        "runtime_s": seconds,
        "landing_error_deg": {
            "mean": _deg_list(s.mean),
            "std": _deg_list(s.std),
            **{f"abs_p{lv}": _deg_list(row) for lv, row in zip(levels, s.abs_percentiles)},
        },
        "theta3_past_limits_deg": {
            f"p{q}": float(np.percentile(excess, q)) for q in (50, 90, 95, 99, 100)
        },
        "worst": worst,
    }


def cmd_montecarlo(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    if not 1 <= args.n <= MAX_RUNS:
        raise ScenarioError(
            f"-n must be a positive number of runs, got {args.n} (at most {MAX_RUNS})"
        )
    if not 0 <= args.seed < 2**64:
        raise ScenarioError(f"--seed must be in [0, 2**64), got {args.seed}")
    controllers = {
        "both": ["pd", "replan"],
        "all": ["pd", "replan", "adaptive"],
    }.get(args.controller, [args.controller])
    spec = sc.montecarlo or MonteCarloSpec(dict(DEFAULT_DISPERSIONS))
    if args.dispersions is not None:
        if args.dispersions not in PRESETS:
            raise ScenarioError(
                f"--dispersions must name a preset ({', '.join(PRESETS)}), got {args.dispersions!r}"
            )
        spec = replace(spec, dispersions=dict(PRESETS[args.dispersions]))
    out = _out_dir(Path(args.out) if args.out else Path("out") / f"{sc.name}-montecarlo")
    plan = _plan(sc)
    not_run: dict[str, str] = {}
    refusal = _pd_refusal(sc, plan) if "pd" in controllers else None
    if refusal is not None:
        if controllers == ["pd"]:
            raise refusal
        # As run does: the other controllers fly the plan, the PD is left out and says why.
        not_run["pd"] = str(refusal)
        _console.note(f"note: pd not run: {refusal}")
        controllers.remove("pd")
    # Every controller's results are kept to the end: refuse what would not fit, up front.
    _core._monte_carlo_check_size(args.n * len(controllers))
    results: dict[str, MonteCarloResult] = {}
    seconds: dict[str, float] = {}
    for c in controllers:
        start = time.perf_counter()
        bar = ProgressBar(f"monte carlo ({c})")
        try:
            results[c] = monte_carlo(
                sc.device,
                plan,
                args.n,
                dispersions=spec.dispersions,
                controller=c,
                seed=args.seed,
                tolerance=spec.tolerance,
                theta3_slack=spec.theta3_slack,
                progress=bar,
            )
        finally:
            bar.close()
        seconds[c] = time.perf_counter() - start
        _console.detail(f"monte carlo ({c}): {args.n} runs in {seconds[c]:.1f} s")
    disp = ", ".join(f"{k} = {v}" for k, v in spec.dispersions.items()) or "none"
    print(
        f"{sc.name}: {args.n} runs per controller, seed {args.seed}; dispersions: {disp}; "
        f"success = every |landing error| <= {_deg(spec.tolerance):g} deg, theta3 within "
        f"its limits (slack {_deg(spec.theta3_slack):g} deg) and no stop"
    )
    table = [("", *controllers)]

    def row(label: str, f: Callable[[MonteCarloResult], str]) -> None:
        table.append((label, *(f(results[c]) for c in controllers)))

    row(
        "success",
        lambda r: f"{r.summary.successes}/{r.summary.runs} ({100 * r.summary.success_rate:.1f} %)",
    )
    row("|error| <= tolerance", lambda r: str(r.summary.within_tolerance))
    row("theta3 within limits", lambda r: str(r.summary.theta3_within))
    row("stopped", lambda r: str(r.summary.stopped))
    names = ("psi", "theta", "phi", "theta3")
    for k, name in enumerate(names):
        row(
            f"{name} error mean +- std (deg)",
            lambda r, k=k: f"{_deg(r.summary.mean[k]):+.3g} +- {_deg(r.summary.std[k]):.3g}",
        )
        row(
            f"{name} |error| p50/p95/max (deg)",
            lambda r, k=k: "/".join(
                f"{_deg(r.summary.abs_percentiles[i][k]):.3g}" for i in (0, 2, 4)
            ),
        )
    row(
        "theta3 past limits p50/p95/max (deg)",
        lambda r: "/".join(
            f"{np.percentile(_theta3_excess_deg(r, plan.limits.theta3), q):.3g}"
            for q in (50, 95, 100)
        ),
    )
    table.append(("runtime (s)", *(f"{seconds[c]:.1f}" for c in controllers)))
    print(_table(table))
    report = {
        "scenario": sc.name,
        "source": sc.source,
        "runs": args.n,
        "seed": args.seed,
        "dispersions": spec.dispersions,
        "tolerance_deg": _deg(spec.tolerance),
        "theta3_slack_deg": _deg(spec.theta3_slack),
        "controllers": {
            c: _mc_json(results[c], seconds[c], plan.limits.theta3) for c in controllers
        },
        "not_run": not_run,
    }
    (out / "montecarlo.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    written = [str(out / "montecarlo.json")]
    try:
        from flatfall import figures as fig
    except ImportError as e:
        _console.note(f"figure skipped: {e} (pip install 'flatfall[plot]' for matplotlib)")
    else:
        name = fig.montecarlo_histogram(out, results, spec.tolerance, sc.name)
        written.append(str(out / name))
    print("wrote " + ", ".join(written))
    return EXIT_OK


def _survey(planner: dict[str, Any], survey: bool) -> dict[str, Any]:
    """The scenario's planner options, with PlannerSettings.survey() under --survey (which a
    [planner.settings] table would contradict)."""
    if not survey:
        return planner
    if "settings" in planner:
        raise ParameterError(
            "--survey sets the planner's settings, and the scenario has a [planner.settings] "
            "table: drop one of them"
        )
    return {**planner, "settings": PlannerSettings.survey()}


SCHEDULER_TIMEOUT_S = 30.0
"""How long atlas --scheduler waits for the scheduler to answer (dask's default connect
timeout)."""


def _check_scheduler_address(text: str, schemes: Collection[str]) -> None:
    """--scheduler: a dask scheduler's address, tcp://host:port (or another of dask's
    ``schemes`` with host:port, or inproc:// for a scheduler of this process; a bare
    host:port is tcp, as dask takes it); ParameterError naming the address and the expected
    form otherwise."""
    scheme, sep, location = text.partition("://")
    if not sep:
        scheme, location = "tcp", text
    host, colon, port = location.rpartition(":")
    if scheme == "inproc" and scheme in schemes:
        if location:
            return
        why = "it names no scheduler of this process (inproc://ADDRESS, its Scheduler.address)"
    elif scheme not in schemes:
        why = f"the protocol {scheme!r} is not one of dask's ({', '.join(sorted(schemes))})"
    elif not colon or not port:
        why = "it has no port"
    elif not host:
        why = "it has no host"
    elif not port.isdigit() or not 1 <= int(port) <= 65535:
        why = f"the port {port!r} is not a number in 1..65535"
    else:
        return
    raise ParameterError(
        f"--scheduler must be a dask scheduler's address, tcp://host:port (the address "
        f"'dask scheduler' prints), got {text!r}: {why}"
    )


def _dask_client(address: str) -> Any:
    """A dask.distributed Client of the scheduler at ``address`` (checked first);
    ConnectionError naming it when no scheduler answers within SCHEDULER_TIMEOUT_S. The
    Client is made on a thread of its own: dask's connect timeout does not cover a server
    that accepts the connection and never answers, and a thread still waiting on one is left
    behind (a daemon)."""
    try:
        from distributed import Client
        from distributed.comm.registry import backends
    except ImportError as e:
        raise ParameterError(
            f"--scheduler needs dask.distributed (pip install 'dask[distributed]'): {e}"
        ) from e
    _check_scheduler_address(address, backends)
    fix = "start one ('dask scheduler' prints its address) or check the host and port"
    scheme, sep, location = address.partition("://")
    if not sep or scheme == "tcp":
        # A port nothing listens on refuses at once, where dask would retry until its timeout.
        host, _, port = (location if sep else address).rpartition(":")
        try:
            socket.create_connection((host.strip("[]"), int(port)), SCHEDULER_TIMEOUT_S).close()
        except ConnectionRefusedError as e:
            raise ConnectionError(
                f"--scheduler {address}: no dask scheduler answered (connection refused: "
                f"nothing listens on that port); {fix}"
            ) from e
        except OSError:
            pass  # unreachable or slow: dask's own attempt says so, within the timeout
    made: dict[str, Any] = {}

    def connect() -> None:
        try:
            made["client"] = Client(address, timeout=SCHEDULER_TIMEOUT_S)
        except Exception as e:  # whatever dask raised, given back to the caller below
            made["error"] = e

    th = threading.Thread(target=connect, daemon=True)
    th.start()
    th.join(SCHEDULER_TIMEOUT_S)
    if th.is_alive():
        raise ConnectionError(
            f"--scheduler {address}: no dask scheduler answered within "
            f"{SCHEDULER_TIMEOUT_S:g} s; {fix}"
        )
    e = made.get("error")
    if isinstance(e, OSError):
        raise ConnectionError(
            f"--scheduler {address}: no dask scheduler answered ({e}); {fix}"
        ) from e
    if e is not None:
        raise ConnectionError(
            f"--scheduler {address}: what answered there is not a dask scheduler "
            f"({type(e).__name__}: {e}); {fix}"
        ) from e
    return made["client"]


def cmd_atlas(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    grid_axes(args.grid, sc.maneuver.start)  # a bad grid is refused before any of the rest
    client = None if args.scheduler is None else _dask_client(args.scheduler)
    out = Path(args.out)
    bar = ProgressBar("atlas")
    start = time.perf_counter()
    try:
        _out_dir(out)
        result = atlas_result(
            sc.device,
            sc.maneuver,
            sc.limits,
            grid=args.grid,
            executor=client,
            progress=bar,
            **_survey(sc.planner, args.survey),
        )
    finally:
        bar.close()
        if client is not None:
            client.close()
    seconds = time.perf_counter() - start
    _console.detail(f"atlas: {result.status.size} cells in {seconds:.1f} s")
    text = result.summary(sc.name)
    print(textwrap.fill(text, width=100))
    (out / "summary.txt").write_text(text + "\n")
    written = [str(out / "summary.txt")]
    result.write_csv(out / "atlas.csv")
    written.append(str(out / "atlas.csv"))
    engine = result.write_netcdf(out / "atlas.nc")
    if engine is None:
        _console.note(
            "atlas.nc skipped: it needs xarray and netCDF4 or scipy (pip install 'flatfall[atlas]')"
        )
    else:
        written.append(str(out / "atlas.nc"))
    try:
        names = heat_maps(result, out, sc.name)
    except ImportError as e:
        _console.note(f"figures skipped: {e} (pip install 'flatfall[plot]' for matplotlib)")
    else:
        written.extend(str(out / n) for n in names)
    print("wrote " + ", ".join(written))
    return EXIT_OK


def _radii(text: str | None, option: str) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ParameterError(f"{option} must be R or R1,R2 in m, got {text!r}") from None
    if len(values) == 1:
        values *= 2
    if len(values) != 2:
        raise ParameterError(f"{option} must be R or R1,R2 in m, got {text!r}")
    return (values[0], values[1])


def cmd_size_rotors(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    out = _out_dir(Path(args.out) if args.out else Path("out") / f"{sc.name}-sizing")
    _console.note(f"sizing the rotors of {sc.name} on the grid {args.grid}")
    result = size_rotors(
        sc.device,
        sc.maneuver,
        sc.limits,
        grid=args.grid,
        coverage=args.coverage,
        min_radius=_radii(args.min_radius, "--min-radius"),
        max_radius=_radii(args.max_radius, "--max-radius"),
        progress=lambda n, r, c: _console.note(
            f"atlas {n}: radii {r[0]:.5g} m, {r[1]:.5g} m: coverage {100 * c:.1f} %"
        ),
        **_survey(sc.planner, args.survey),
    )
    print(result.table())
    data = {"scenario": sc.name, "grid": args.grid, **result.to_dict()}
    (out / "sizing.json").write_text(json.dumps(jsonable(data), indent=2) + "\n")
    print(f"wrote {out / 'sizing.json'}")
    return EXIT_OK


def cmd_export(args: argparse.Namespace) -> int:
    sc = load(args.scenario)
    image = _plan(sc).export()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(image)
    print(f"wrote {out}: plan image of {sc.name}, {len(image)} bytes (docs/plan_format.md)")
    return EXIT_OK


class _Parser(argparse.ArgumentParser):
    """argparse with bad arguments exiting with EXIT_BAD_INPUT (argparse's own is 2, which
    flatfall gives to infeasible maneuvers)."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


class _Once(argparse.Action):
    """An option that may be given once: a second one is an error, not a silent replacement
    of the first (two --grid specs do not merge)."""

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[no-untyped-def]
        if getattr(namespace, f"_{self.dest}_given", False):
            parser.error(
                f"{option_string} is given twice; give one (its items separated by commas)"
            )
        setattr(namespace, f"_{self.dest}_given", True)
        setattr(namespace, self.dest, values)


def _exit_codes_text() -> str:
    return "exit status:\n" + "\n".join(
        textwrap.fill(
            f"{code:>3}  {text}", width=90, initial_indent="  ", subsequent_indent=" " * 7
        )
        for code, text in EXIT_CODES.items()
    )


SCENARIO_HELP = (
    "a scenario file (TOML; units in the key names: angles in _deg, speeds in _rad_s, "
    "times in _s; see README 'Scenario files' and scenarios/)"
)

COMMANDS: dict[str, tuple[str, str, str]] = {
    "run": (
        "check, plan, simulate and plot a scenario",
        "Run the pre-check, plan the maneuver, simulate each controller of the scenario's "
        "[simulation] table from its initial error, and write report.json (every key with "
        "its unit), trajectory.csv (radians, full precision) and the figures (Fig. 2-7 and "
        "the singular-set map) into --out. When the pre-check fails, the singular-set map "
        "with both ends is still written. Notes on stderr name speeds beyond a plausible "
        "rotor speed, or say that no speed limit was applied.",
        "example: flatfall run scenarios/paper_reversed.toml --out out/paper_reversed",
    ),
    "check": (
        "the feasibility pre-check only",
        "Check the boundary data before any optimisation: regular end postures, theta3 in "
        "its range, and the sign condition on f13_dot at both ends. With --out, also write "
        "the singular-set map with both ends marked (also when the check fails).",
        "example: flatfall check scenarios/paper_as_printed.toml --out out/printed",
    ),
    "min-duration": (
        "the shortest fall meeting the speed limits",
        "Find the shortest fall (and drop height) at which a plan meets the speed limits, "
        "confirmed by a plan there: per actuator the tighter of [limits] rotor_speed_rad_s / "
        "hinge_speed_rad_s and the device's [device.actuators.*] max_speed, as run plans with "
        "them. Needs at least one speed limit (acceleration and torque limits are not part of "
        "it).",
        "example: flatfall min-duration scenarios/paper_reversed_60rads.toml",
    ),
    "reach": (
        "which psi turns any admissible path makes",
        "Bound the turns of psi that any admissible path makes (D monotone, |theta| within "
        "the Euler bound, theta3 in range), independent of the trajectory family, and the "
        "tilt that landing at psi_f takes. Exits 2 when no admissible path makes the turn.",
        "example: flatfall reach scenarios/paper_reversed.toml",
    ),
    "montecarlo": (
        "landing statistics over random dispersions",
        "Run the plan in closed loop N times per controller with the dispersions of the "
        "scenario's [montecarlo] table (or the defaults), print the success rate and the "
        "landing-error statistics per angle, and write montecarlo.json (with the worst "
        "cases) and montecarlo_hist.png. On a plan the paper's PD cannot fly (regularity "
        "d_sign), the PD is left out with a note saying why (kept under not_run in "
        "montecarlo.json) and the other controllers run; with pd alone it exits 2. A "
        "progress bar shows on stderr after a second; Ctrl-C stops the runs at once.",
        "example: flatfall montecarlo scenarios/paper_reversed.toml -n 1000 --seed 7",
    ),
    "atlas": (
        "plan the drop from every release posture of a grid",
        "Plan the scenario's maneuver from every release posture (theta, phi, psi, theta3) of "
        "--grid, keeping its end posture, rates, fall and limits, and write atlas.nc "
        "(NetCDF, with xarray), atlas.csv (one row per cell), feasible.png, "
        "peak_rotor_speed.png, closest_to_singular.png, shortest_fall.png and summary.txt "
        "(the grid's coverage and "
        "why the other cells failed, also printed). Cells run in parallel over the cores, or "
        "on a dask cluster with --scheduler.",
        "example: flatfall atlas scenarios/drop_from_rest.toml --out out/atlas "
        "--grid theta=-30:30:7,phi=-30:30:7,psi=25,theta3=30",
    ),
    "size-rotors": (
        "the smallest rotors that plan a fraction of the atlas's release postures",
        "Scale each rotor's radius (mass and length kept, J = m r^2 / 2, the motors kept) "
        "to the smallest with which at least --coverage of the release postures of --grid "
        "plan within the scenario's motor and [limits] limits: both rotors together by "
        "bisection, then each alone; every evaluation is an atlas of the cells not known "
        "from other sizes, and the size found is confirmed by a full atlas. Prints the sizes, "
        "the coverage, the failing cells' statuses, the atlas evaluations and the time, and "
        "writes sizing.json. Exits 2 when even --max-radius does not reach the coverage, "
        "saying the coverage it reaches.",
        "example: flatfall size-rotors scenarios/size_from_atlas.toml --coverage 0.9 "
        "--grid theta=-20:20:3,phi=-20:20:3",
    ),
    "export": (
        "plan and write the plan image for a microcontroller",
        "Plan the scenario's maneuver and write its plan image (the binary format of "
        "docs/plan_format.md) to --out, for the embedded tracker.",
        "example: flatfall export scenarios/paper_reversed.toml --out out/paper_reversed.plan",
    ),
}
"""Each subcommand's one-line help, description and example."""


def _global_options(p: argparse.ArgumentParser, default: Any) -> None:
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=default,
        help="print results and errors only: no progress bar, no notes",
    )
    p.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        default=default,
        help="also print stage timings, and the traceback of an internal error",
    )


def build_parser() -> argparse.ArgumentParser:
    """The command line: one subcommand per task, each with its description, options and
    the exit codes."""
    epilog = _exit_codes_text()
    parser = _Parser(
        prog="flatfall",
        description=textwrap.fill(
            "Plan, check, simulate and plot posture maneuvers of a free-falling twin body "
            "(base, hinged lid, two rotors) by differential flatness, from a scenario file.",
            width=90,
        ),
        epilog=epilog + "\n\nRun 'flatfall COMMAND --help' for a command's options.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_package_version()}")
    _global_options(parser, False)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # The global options also after the command; SUPPRESS keeps a value given before it.
    common = argparse.ArgumentParser(add_help=False)
    _global_options(common, argparse.SUPPRESS)
    parsers = {}
    for name, (summary, description, example) in COMMANDS.items():
        p = sub.add_parser(
            name,
            help=summary,
            description=textwrap.fill(description, width=90),
            epilog=example + "\n\n" + epilog,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=[common],
        )
        p.add_argument("scenario", metavar="SCENARIO.toml", help=SCENARIO_HELP)
        parsers[name] = p
    parsers["run"].add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if missing)"
    )
    parsers["run"].add_argument(
        "--animate",
        action="store_true",
        help="also write animation.gif (the device falling along the plan, the target "
        "ghosted, time and height shown) and animation_strip.png (4 frames); needs "
        "matplotlib and pillow",
    )
    parsers["run"].add_argument(
        "--frames",
        type=int,
        default=None,
        metavar="N",
        help=f"with --animate: frames of animation.gif, 1..{MAX_FRAMES} (default "
        f"{DEFAULT_FRAMES}, shown at {DEFAULT_FPS:g} per second)",
    )
    parsers["check"].add_argument(
        "--out", metavar="DIR", help="also write the singular-set map (singular_sets.png) here"
    )
    p = parsers["montecarlo"]
    p.add_argument(
        "-n", type=int, default=100, metavar="N", help="runs per controller (default 100)"
    )
    p.add_argument(
        "--controller",
        choices=("pd", "replan", "adaptive", "both", "all"),
        default="both",
        help="the paper's PD, PD with replanning, the adaptive loop (identification, lag "
        "compensation, real sensors), both = pd and replan (default), all three",
    )
    p.add_argument(
        "--dispersions",
        metavar="PRESET",
        help="use a named set of dispersions instead of the scenario's [montecarlo] table: "
        + ", ".join(PRESETS),
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        metavar="S",
        help="seed of the dispersions, in [0, 2**64) (default 0); run i depends on (S, i) only",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default out/NAME-montecarlo)")
    p = parsers["atlas"]
    p.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if missing)"
    )
    p.add_argument(
        "--grid",
        action=_Once,
        default="theta=-30:30:7,phi=-30:30:7",
        metavar="SPEC",
        help="release postures in degrees, KEY=VALUE items with KEY in theta, phi, psi, "
        "theta3 and VALUE a number or LO:HI:N (default theta=-30:30:7,phi=-30:30:7; keys "
        "left out take the scenario's start posture)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a dask.distributed scheduler (tcp://host:port) to run the cells on; one that "
        f"does not answer within {SCHEDULER_TIMEOUT_S:g} s is an error",
    )
    p = parsers["size-rotors"]
    for name in ("atlas", "size-rotors"):
        parsers[name].add_argument(
            "--survey",
            action="store_true",
            help="plan each cell with PlannerSettings.survey(): a coarser stall test, the same "
            "verdicts on the releases measured, several times faster, plans short of the energy "
            "optimum",
        )
    p.add_argument(
        "--grid",
        action=_Once,
        default="theta=-30:30:7,phi=-30:30:7",
        metavar="SPEC",
        help="release postures in degrees, as for atlas (default theta=-30:30:7,phi=-30:30:7)",
    )
    p.add_argument(
        "--coverage",
        type=float,
        default=0.9,
        metavar="F",
        help="fraction of the cells that must plan, in (0, 1] (default 0.9)",
    )
    p.add_argument(
        "--min-radius",
        metavar="R",
        help="smallest radius (m) tried, R or R1,R2 (default 0.25 x the scenario's)",
    )
    p.add_argument(
        "--max-radius",
        metavar="R",
        help="largest radius (m) allowed, R or R1,R2 (default 4 x the scenario's)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default out/NAME-sizing)")
    parsers["export"].add_argument(
        "--out", required=True, metavar="FILE", help="output file (plan image, docs/plan_format.md)"
    )
    for name, fn in (
        ("run", cmd_run),
        ("check", cmd_check),
        ("min-duration", cmd_min_duration),
        ("reach", cmd_reach),
        ("montecarlo", cmd_montecarlo),
        ("atlas", cmd_atlas),
        ("size-rotors", cmd_size_rotors),
        ("export", cmd_export),
    ):
        parsers[name].set_defaults(fn=fn)
    return parser


def _package_version() -> str:
    """The installed distribution's version (package metadata), else the extension's."""
    try:
        return importlib.metadata.version("flatfall")
    except importlib.metadata.PackageNotFoundError:
        return _core.__version__


def main(argv: list[str] | None = None) -> int:
    global _console
    args = build_parser().parse_args(argv)
    _console = Console(quiet=args.quiet, verbose=args.verbose)
    try:
        return args.fn(args)
    except KeyboardInterrupt:
        _say("interrupted (Ctrl-C)")
        return EXIT_INTERRUPTED
    except (ScenarioError, ParameterError, TooLargeError) as e:
        _say(f"error: {e}")
        return EXIT_BAD_INPUT
    except _core.InfeasibleError as e:
        _say(f"infeasible ({getattr(e, 'condition', 'infeasible')}): {e}")
        return EXIT_INFEASIBLE
    except _core.FlatfallError as e:
        _say(f"failed: {type(e).__name__}: {e}")
        return EXIT_INFEASIBLE
    except OSError as e:
        _say(f"error: {e}")
        return EXIT_BAD_INPUT
    except Exception as e:
        # The last line: a one-paragraph message, never a traceback (--verbose or
        # FLATFALL_DEBUG=1 shows it).
        if _console.verbose or os.environ.get("FLATFALL_DEBUG"):
            raise
        _say(
            f"internal error: {type(e).__name__}: {e}. This is a bug in flatfall; "
            "--verbose shows the traceback."
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
