"""Plan.export() and ``flatfall export``: the bytes follow docs/plan_format.md (read by an
independent reader), and the CLI writes the same image as the Python API."""

import math

import numpy as np
import pytest
from plan_image import read

import flatfall
from flatfall import cli

DEV = flatfall.Device.paper_laptop()


@pytest.fixture(scope="module")
def reversed_plan():
    return flatfall.plan(DEV, flatfall.Maneuver.paper_reversed())


def test_the_image_follows_the_documented_layout(reversed_plan):
    image = read(reversed_plan.export())
    assert image.family == "angles" and image.duration == reversed_plan.duration
    assert image.psi_knots.size == 65 and image.phi_knots.size == 0
    assert image.masses == pytest.approx((0.8, 0.2, 0.1, 0.3))
    assert image.theta3 == pytest.approx((0.0, math.pi / 2))
    assert image.speed == (math.inf, math.inf, math.inf)
    for tau in (0.0, 0.37, 1.0):
        s = reversed_plan.sample(tau * image.duration)
        theta = np.polynomial.polynomial.polyval(tau, image.channels[0])
        theta3 = np.polynomial.polynomial.polyval(tau, image.channels[2])
        assert theta == pytest.approx(s.theta[0], abs=1e-12)
        assert theta3 == pytest.approx(s.theta3[0], abs=1e-12)
    assert image.psi_knots[0] == pytest.approx(math.radians(30))
    assert image.psi_knots[-1] == pytest.approx(reversed_plan.sample(image.duration).psi[0])


def test_speed_limits_are_stored_and_none_is_infinity():
    lim = flatfall.Limits(rotor_speed=5000.0)
    p = flatfall.plan(DEV, flatfall.Maneuver.paper_reversed(), lim)
    assert read(p.export()).speed == (5000.0, 5000.0, math.inf)


def test_the_cli_writes_the_image(tmp_path, capsys):
    out = tmp_path / "sub" / "plan.bin"
    assert cli.main(["export", "scenarios/paper_reversed.toml", "--out", str(out)]) == 0
    data = out.read_bytes()
    assert read(data).family == "angles"
    assert f"{len(data)} bytes" in capsys.readouterr().out
