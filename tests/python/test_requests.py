"""Long, oversized and mistaken requests: Ctrl-C stops long work within a second, progress is
reported, results that would not fit the memory are refused with their size, a run that
stops early is not a normal return, and angles that look like degrees are refused."""

import math
import os
import signal
import sys
import textwrap
import time

import numpy as np
import pytest
from interrupts import interruptible

import flatfall
from flatfall import _core

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEV = flatfall.Device.paper_laptop()


@pytest.fixture(scope="module")
def plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), flatfall.Limits((0, math.pi / 2)))


SETUP = """
import math, sys, numpy as np, flatfall
dev = flatfall.Device.paper_laptop()
plan = flatfall.plan(dev, flatfall.Maneuver.paper_reversed(), flatfall.Limits((0, math.pi / 2)))
print("ready", flush=True)
"""


def interrupt(code, *, delay=0.7, argv=None):
    """Start a Python child running SETUP + code (or argv), send SIGINT `delay` s after it
    prints "ready" (or starts), and return (seconds from SIGINT to exit, returncode,
    stdout, stderr)."""
    cmd = argv or [sys.executable, "-c", SETUP + textwrap.dedent(code)]
    child = interruptible(cmd, cwd=ROOT)
    try:
        if argv is None:
            assert child.stdout.readline().strip() == "ready"
        time.sleep(delay)
        assert child.poll() is None, "the work ended before the interrupt"
        sent = time.perf_counter()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=30)
        return time.perf_counter() - sent, child.returncode, out, err
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()


@pytest.mark.parametrize(
    "code",
    [
        pytest.param("flatfall.monte_carlo(dev, plan, 1_000_000)", id="monte_carlo"),
        pytest.param(
            "flatfall.monte_carlo(dev, plan, 1_000_000, controller='replan')", id="mc replan"
        ),
        pytest.param("plan.sample(np.linspace(0, 0.8, 30_000_000))", id="Plan.sample"),
        pytest.param("flatfall.simulate(dev, plan, dt=0.8e-6, substeps=20)", id="simulate"),
    ],
)
def test_ctrl_c_stops_long_work_within_a_second(code):
    seconds, rc, _, err = interrupt(code)
    assert "KeyboardInterrupt" in err, err
    assert rc != 0 and seconds < 1.0, (seconds, err)


def test_ctrl_c_stops_the_montecarlo_command_with_status_130():
    argv = [sys.executable, "-m", "flatfall.cli", "montecarlo", "scenarios/paper_reversed.toml"]
    seconds, rc, _, err = interrupt("", delay=2.0, argv=[*argv, "-n", "1000000"])
    assert rc == 130 and "interrupted" in err and "Traceback" not in err, err
    assert seconds < 1.0
    assert "monte carlo (pd):" in err  # the progress bar had shown


def test_monte_carlo_reports_progress(plan):
    calls = []
    r = flatfall.monte_carlo(
        DEV, plan, 40, progress=lambda done, total: calls.append((done, total))
    )
    assert r.summary.runs == 40
    assert calls[-1] == (40, 40)
    assert all(total == 40 for _, total in calls)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_monte_carlo_progress_through_an_executor(plan):
    from concurrent.futures import ThreadPoolExecutor

    calls = []
    with ThreadPoolExecutor(2) as ex:
        r = flatfall.monte_carlo(
            DEV, plan, 20, executor=ex, batch_size=8, progress=lambda d, n: calls.append((d, n))
        )
    assert r.summary.runs == 20 and calls[-1] == (20, 20) and len(calls) == 3


def test_an_error_in_the_progress_callback_stops_the_study(plan):
    class Stop(Exception):
        pass

    def progress(done, total):
        raise Stop(done)

    with pytest.raises(Stop):
        flatfall.monte_carlo(DEV, plan, 5, progress=progress)
    with pytest.raises(TypeError, match="progress must be callable"):
        flatfall.monte_carlo(DEV, plan, 5, progress=3)


def test_an_oversized_sample_is_refused_with_its_size(plan):
    # A view of one number, 200 million times: no memory for the input itself.
    t = np.broadcast_to(0.1, (200_000_000,))
    with pytest.raises(flatfall.TooLargeError) as info:
        plan.sample(t)
    e = info.value
    assert isinstance(e, MemoryError) and isinstance(e, flatfall.FlatfallError)
    assert e.what == "Plan.sample" and e.items == 2e8 and e.bytes == 2e8 * 176
    assert e.bytes > e.limit > 0
    assert "200000000 items would take 35.2 GB" in str(e)
    # One that fits is evaluated.
    assert plan.sample(np.broadcast_to(0.1, (3,))).psi.shape == (3,)


def test_an_oversized_batch_is_refused_before_any_copy():
    n = 500_000_000
    rows = np.broadcast_to(np.array([0.1, 0.2, 0.3, 0.4]), (n, 4))
    with pytest.raises(flatfall.TooLargeError, match=r"posture .*2000000000 items") as info:
        DEV.to_flat(rows, np.zeros((1, 3)), np.zeros((1, 2)))
    assert info.value.what == "posture" and info.value.bytes > info.value.limit


def test_an_oversized_monte_carlo_is_refused_before_any_run(plan):
    with pytest.raises(flatfall.TooLargeError, match=r"monte_carlo: 1000000000 items would take"):
        _core._monte_carlo_check_size(10**9)
    with pytest.raises(flatfall.ParameterError, match=r"n \(the number of runs\) must be in"):
        flatfall.monte_carlo(DEV, plan, 10**11)


def test_a_run_that_stops_early_raises_with_time_cause_and_records(plan):
    # A degrees-sized initial error like the issue's: 2 rad is 115 deg (theta kept below
    # 90 deg, which a start at or past is refused up front).
    with pytest.raises(flatfall.SimulationStoppedError) as info:
        flatfall.simulate(DEV, plan, initial_error=(2, 1.2, -2, 1))
    e = info.value
    assert e.condition == "diverged" and e.set is None and 0 < e.t < plan.duration
    assert "diverged" in e.cause and f"t = {e.t:.4f} s" in str(e)
    assert "initial_error reaches 2.000 rad (114.6 deg): it is in radians" in str(e)
    assert e.result.t[-1] <= e.t and e.result.summary.stopped[0] == e.t
    with pytest.warns(flatfall.FlatfallWarning, match="stopped at t = "):
        r = flatfall.simulate(DEV, plan, initial_error=(2, 1.2, -2, 1), partial=True)
    np.testing.assert_array_equal(r.t, e.result.t)


def test_a_stopped_monte_carlo_run_is_a_failure_not_an_error(plan):
    # 18 deg, the widest initial error a Monte Carlo draws: one of these 4 runs stops.
    r = flatfall.monte_carlo(DEV, plan, 4, dispersions={"initial_error_deg": 18.0}, seed=3)
    assert r.summary.stopped >= 1
    assert not r.success[r.stopped].any()


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        pytest.param(
            lambda: flatfall.Maneuver(
                start=(30, 20, 20, 5), end=(0, 0, 0, 10), start_rates=(0, 0, 0),
                end_rates=(0, 0, 0), duration=0.8,
            ),
            r"start\[0\] = 30\.0 rad .* looks like degrees.*math\.radians\(30\.0\) = 0\.523599",
            id="maneuver in degrees",
        ),
        pytest.param(
            lambda: flatfall.Maneuver(
                start=(0.5, 0.3, 0.3, 0.1), end=(0, 0, 0, 10), start_rates=(0, 0, 0),
                end_rates=(0, 0, 0), duration=0.8,
            ),
            r"end\[3\] = 10\.0 rad lies beyond \+-6\.2832 rad \(a full turn\).*if 10\.0 is in "
            r"degrees, pass math\.radians\(10\.0\) = 0\.174533 rad",
            id="one end angle in degrees",
        ),
        pytest.param(
            lambda: flatfall.Limits(theta3=(0, 90)),
            r"theta3\[1\] = 90\.0 rad .* looks like degrees.*math\.radians\(90\.0\)",
            id="theta3 limits in degrees",
        ),
        pytest.param(
            lambda: flatfall.Limits(euler_margin=5),
            r"euler_margin = 5\.0 rad .* looks like degrees.*math\.radians\(5\.0\)",
            id="euler margin in degrees",
        ),
        pytest.param(
            lambda: flatfall.simulate(DEV, flatfall.plan(DEV, flatfall.Maneuver.paper_reversed()),
                                      initial_error=(2, -2, 30, 1)),
            r"initial_error\[2\] = 30\.0 rad is more than half a turn .* looks like degrees",
            id="initial error in degrees",
        ),
    ],
)  # fmt: skip
def test_degrees_passed_as_radians_are_refused_with_the_fix(call, pattern):
    with pytest.raises(flatfall.ParameterError, match=pattern):
        call()


def test_angles_that_are_plausible_radians_pass():
    # psi may aim a turn beyond a start within a turn; theta3 limits up to pi.
    flatfall.Maneuver(
        start=(6.0, 0.3, 0.3, 0.1),
        end=(12.0, 0, 0, 0.2),
        start_rates=(0, 0, 0),
        end_rates=(0, 0, 0),
        duration=0.8,
    )
    flatfall.Limits(theta3=(-3.1, 3.1))
