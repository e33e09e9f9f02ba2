"""The 3-D animation: the drawn attitude against eq. (1) and an independent rotation, the
rotor angles against a quadrature of the speeds, the GIF's frames, bad inputs and the
command's --animate."""

import importlib.util
import itertools
import math
import pathlib
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

import flatfall
from flatfall import cli
from flatfall.animate import MAX_FRAMES, frame_geometry, pose, rotation
from flatfall.scenario import load

SCEN = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
HAVE_PLOT = all(importlib.util.find_spec(m) for m in ("matplotlib", "PIL"))
needs_plot = pytest.mark.skipif(not HAVE_PLOT, reason="needs matplotlib and pillow")


@pytest.fixture(scope="module")
def paper():
    sc = load(SCEN / "paper_reversed.toml")
    return sc, flatfall.plan(sc.device, sc.maneuver, sc.limits, **sc.planner)


def euler_rate_matrix(theta, phi):
    """M(θ, φ) of eq. (1) as docs/theory.md §1 writes it."""
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    return np.array([[ct * cp, sp, 0.0], [-ct * sp, cp, 0.0], [st, 0.0, 1.0]])


def test_drawn_attitude_has_the_body_rates_of_eq_1(paper):
    """Rᵀ Ṙ by central differences along the plan is [ω0]× with ω0 = M (ψ̇, θ̇, φ̇), and that
    ω0 with the plan's rotor speeds has zero momentum (eq. 5, the core's Device.momentum)."""
    sc, plan = paper
    h = 1e-5  # psi is a quadrature (errors ~1e-12 rad): a smaller step amplifies them
    for t in np.linspace(0.05, plan.duration - 0.05, 7):
        s = plan.sample(np.array([t - h, t, t + h]))
        r = [rotation(s.psi[i], s.theta[i], s.phi[i]) for i in range(3)]
        w = r[1].T @ (r[2] - r[0]) / (2 * h)
        np.testing.assert_allclose(w, -w.T, atol=1e-6 * np.abs(w).max())
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        rates = np.array([s.psi_dot[1], s.rates[1, 0], s.rates[1, 1]])
        expected = euler_rate_matrix(s.theta[1], s.phi[1]) @ rates
        np.testing.assert_allclose(omega, expected, atol=1e-6 * np.abs(expected).max())
        speeds = s.rotor_speeds[1]
        momentum = sc.device.momentum(omega, speeds)
        assert np.linalg.norm(momentum) < 1e-6 * np.linalg.norm(sc.device.B @ speeds)


def test_rotation_is_the_body_fixed_1_2_3_sequence():
    rng = np.random.default_rng(3)
    for psi, theta, phi in rng.uniform(-3, 3, (20, 3)):
        expected = Rotation.from_euler("XYZ", [psi, theta, phi]).as_matrix()
        np.testing.assert_allclose(rotation(psi, theta, phi), expected, atol=1e-14)


def test_base_corners_follow_the_plan(paper):
    """The base's drawn corners at each frame are its box's corners about C*, turned by an
    independent rotation (scipy, intrinsic x-y-z) of the plan's posture at the frame time."""
    sc, plan = paper
    frames = frame_geometry(plan, 7)
    times = np.linspace(0.0, plan.duration, 7)
    s = plan.sample(times)
    base = sc.device.base
    com = np.asarray(sc.device.centre_of_mass)
    corners = np.array(
        [
            np.asarray(base.com) + 0.5 * np.asarray(signs) * np.asarray(base.size)
            for signs in itertools.product((-1, 1), repeat=3)
        ]
    )
    assert len(frames) == 7
    for i, f in enumerate(frames):
        assert f.t == pytest.approx(times[i], abs=1e-15)
        rot = Rotation.from_euler("XYZ", [s.psi[i], s.theta[i], s.phi[i]])
        np.testing.assert_allclose(f.solid("base").vertices, rot.apply(corners - com), atol=1e-12)
        # The lid panel turns by theta3 about y0 from the base's side (+x0 for this preset).
        v = f.solid("lid_panel").vertices
        far = rot.inv().apply(v[2] - v[1])
        assert abs(far[1]) < 1e-12
        assert math.atan2(-far[2], far[0]) == pytest.approx(s.theta3[i], abs=1e-12)
    # The ends: the maneuver's postures.
    np.testing.assert_allclose(frames[0].posture, plan.maneuver.start, atol=1e-9)
    np.testing.assert_allclose(frames[-1].posture, plan.maneuver.end, atol=1e-7)


def test_rotor_markers_turn_by_the_integrated_speeds(paper):
    """Rotor 2's marker (on its +z0 face, from +x0 at t = 0) points at θ2 = ∫ θ̇2 dt, and
    both rotor angles match an adaptive quadrature of the plan's speeds."""
    sc, plan = paper
    f = frame_geometry(plan, 5)
    for k in (0, 1):
        for fr in f[1:]:
            exact, _ = quad(lambda t, k=k: plan.sample(t).rotor_speeds[0, k], 0.0, fr.t, limit=400)
            assert fr.spin[k] == pytest.approx(exact, abs=1e-3 + 1e-7 * abs(exact))
    for fr in f:
        rot = Rotation.from_euler("XYZ", fr.posture[:3])
        m = rot.inv().apply(fr.markers[1][1] - fr.markers[1][0])
        assert abs(m[2]) < 1e-12
        d = math.atan2(m[1], m[0]) - fr.spin[1]
        assert abs(math.remainder(d, 2 * math.pi)) < 1e-9
    # Every spinning body turns about its own centre: that centre stays where the posture puts it.
    for fr in f:
        rot = Rotation.from_euler("XYZ", fr.posture[:3])
        centre = fr.solid("rotor2").vertices.mean(axis=0)
        expected = rot.apply(np.asarray(sc.device.rotor2.com) - sc.device.centre_of_mass)
        np.testing.assert_allclose(centre, expected, atol=1e-12)


def box_tensor(mass, size):
    lx, ly, lz = size
    return mass / 12 * np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2])


def test_inertia_bodies_are_drawn_as_their_equivalent_boxes():
    """An Inertia body is drawn as the uniform box of its mass and principal moments: given a
    box's own tensor (turned about z0 for the base, so the box's axes are not F0's), it
    draws that box."""
    a = 0.4
    turn = Rotation.from_euler("z", a).as_matrix()
    size = (0.3, 0.2, 0.02)
    base = flatfall.Inertia(0.8, turn @ box_tensor(0.8, size) @ turn.T, com=(0.1, 0.0, 0.0))
    rod = flatfall.Cylinder(0.2, 0.1, 0.01, com=(0.1, 0.0, 0.0))
    lid = flatfall.Inertia(0.3, box_tensor(0.3, (0.02, 0.2, 0.02)), com=(0.0, -0.04, 0.0))
    disc = flatfall.Cylinder(0.1, 0.01, 0.05)
    device = flatfall.Device(base, rod, disc, lid)
    solids, _ = pose(device, (0.0, 0.0, 0.0, 0.0))
    com = np.asarray(device.centre_of_mass)
    corners = (
        np.array(
            [
                np.array([0.1, 0.0, 0.0]) + turn @ (0.5 * np.asarray(signs) * size)
                for signs in itertools.product((-1, 1), repeat=3)
            ]
        )
        - com
    )

    def rows(v):
        return v[np.lexsort(np.round(v, 9).T)]

    np.testing.assert_allclose(rows(solids[0].vertices), rows(corners), atol=1e-9)
    # Rotor 2 (a Cylinder about z0): its rim lies at its radius from its axis.
    v = solids[2].vertices + com
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), 0.05, atol=1e-12)
    np.testing.assert_allclose(np.abs(v[:, 2]), 0.005, atol=1e-12)


def test_height_is_free_fall_from_the_drop_height(paper):
    _, plan = paper
    f = frame_geometry(plan, 9)
    h0 = plan.maneuver.drop_height
    assert f[0].height == pytest.approx(h0) and abs(f[-1].height) < 1e-12
    for fr in f:
        assert fr.height == pytest.approx(h0 - 9.81 * fr.t**2 / 2, rel=1e-9, abs=1e-12)


def test_frames_of_a_closed_loop_run(paper):
    sc, plan = paper
    r = flatfall.simulate(sc.device, plan, controller="pd", initial_error=[0.01, 0, 0, 0])
    f = frame_geometry(plan, 6, result=r)
    assert len(f) == 6 and f[0].t == r.t[0] and f[-1].t == pytest.approx(r.t[-1])
    np.testing.assert_allclose(f[-1].posture, r.posture[-1], atol=1e-12)
    mid = 0.5 * plan.duration
    g = [x for x in frame_geometry(plan, 3, result=r)][1]
    assert g.t == pytest.approx(mid)
    np.testing.assert_allclose(
        g.posture, [np.interp(mid, r.t, r.posture[:, k]) for k in range(4)], atol=1e-12
    )
    solids, _ = pose(sc.device, g.posture, g.spin)
    np.testing.assert_allclose(g.solid("base").vertices, solids[0].vertices, atol=0)


@needs_plot
def test_gif_has_the_frames_asked(paper, tmp_path):
    from PIL import Image

    _, plan = paper
    out = flatfall.animate(plan, tmp_path / "a.gif", frames=5, fps=10, dpi=40)
    assert out == tmp_path / "a.gif"
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 5
        assert im.info["duration"] == 100
    strip = flatfall.animate_strip(plan, tmp_path / "s.png", dpi=30)
    with Image.open(strip) as im:
        assert im.format == "PNG" and im.size == (4 * 3 * 30, round(3.4 * 30))


@needs_plot
@pytest.mark.parametrize("fps", [np.float32(5.0), np.int32(5), 5])
def test_fps_may_be_any_real_number(paper, tmp_path, fps):
    from PIL import Image

    _, plan = paper
    out = flatfall.animate(plan, tmp_path / "a.gif", frames=2, fps=fps, dpi=20)
    with Image.open(out) as im:
        assert im.n_frames == 2 and im.info["duration"] == 200


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"frames": 0}, "frames must be in 1..600, got 0"),
        ({"frames": 2.5}, "frames must be a whole number, got 2.5"),
        ({"frames": MAX_FRAMES + 1}, "frames must be in 1..600"),
        ({"fps": -1.0}, r"fps must be a number in \(0, 50\] frames per second, got -1.0"),
        ({"fps": math.nan}, "fps must be a number"),
        ({"fps": True}, "fps must be a number"),
        ({"path": "missing/a.gif"}, "the directory .*missing does not exist"),
        ({"path": "a.png"}, r"the path '.*a\.png' must be a file name ending in \.gif"),
        ({"result": SimpleNamespace(t=[0.0, 0.1])}, "it has no posture, rotor_speeds"),
        (
            {
                "result": SimpleNamespace(
                    t=[0.0, 0.1], posture=np.zeros((2, 4)), rotor_speeds=[[0.0] * 3]
                )
            },
            r"rotor_speeds \(1, 3\); expected",
        ),
        ({"dpi": 0}, "dpi must be in 20..600, got 0"),
    ],
)
def test_bad_inputs_are_parameter_errors(paper, tmp_path, kwargs, message):
    _, plan = paper
    path = tmp_path / kwargs.pop("path", "a.gif")
    with pytest.raises(flatfall.ParameterError, match=message):
        flatfall.animate(plan, path, **kwargs)
    assert not path.exists()


def test_without_matplotlib_the_error_names_the_extra(paper, tmp_path, monkeypatch):
    _, plan = paper
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    for fn, name in ((flatfall.animate, "a.gif"), (flatfall.animate_strip, "s.png")):
        with pytest.raises(ImportError, match=r"pip install 'flatfall\[plot\]'"):
            fn(plan, tmp_path / name)


def test_strip_needs_an_existing_directory(paper, tmp_path):
    _, plan = paper
    with pytest.raises(flatfall.ParameterError, match="does not exist"):
        flatfall.animate_strip(plan, tmp_path / "no" / "s.png")
    with pytest.raises(flatfall.ParameterError, match=r"panels must be in 1\.\.12, got 0"):
        flatfall.animate_strip(plan, tmp_path / "s.png", panels=0)


@needs_plot
def test_run_animate_writes_the_gif(tmp_path, capsys):
    from PIL import Image

    text = (SCEN / "paper_reversed.toml").read_text()
    # Plan only (no [simulation] or [montecarlo] table): the run writes its files quickly.
    scenario = tmp_path / "plan_only.toml"
    scenario.write_text(text.split("[simulation]")[0])
    out = tmp_path / "out"
    code = cli.main(["run", str(scenario), "--out", str(out), "--animate", "--frames", "3"])
    assert code == 0
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == 3
    assert (out / "animation_strip.png").read_bytes()[:4] == b"\x89PNG"
    assert "animation.gif" in capsys.readouterr().out


def test_a_run_of_another_plan_is_refused_naming_both_durations(paper):
    sc, plan = paper
    m = plan.maneuver
    assert plan.duration == 0.8
    for duration, message in (
        (1.6, r"result runs to t = 1\.6 s, past this plan's landing at 0\.8 s: it is a run of "
         r"another, longer plan"),
        (0.6, r"result ends at t = 0\.6 s without a stop, and this plan lands at 0\.8 s: it is "
         r"a run of another, shorter plan"),
    ):  # fmt: skip
        other = flatfall.plan(sc.device, m.time_scaled(duration), sc.limits, **sc.planner)
        run = flatfall.simulate(sc.device, other, controller="replan")
        with pytest.raises(flatfall.ParameterError, match=message):
            frame_geometry(plan, 4, result=run)
        # Its own plan draws it, down to the ground.
        assert frame_geometry(other, 4, result=run)[-1].height == pytest.approx(0.0, abs=1e-12)
    late = SimpleNamespace(t=[0.1, 0.2], posture=np.zeros((2, 4)), rotor_speeds=np.zeros((2, 3)))
    with pytest.raises(flatfall.ParameterError, match=r"result starts at t = 0\.1 s"):
        frame_geometry(plan, 4, result=late)


@needs_plot
def test_animate_refuses_a_run_of_a_longer_plan_before_drawing(paper, tmp_path):
    sc, plan = paper
    longer = flatfall.plan(sc.device, plan.maneuver.time_scaled(1.3), sc.limits, **sc.planner)
    run = flatfall.simulate(sc.device, longer, controller="replan")
    for draw, name in ((flatfall.animate, "a.gif"), (flatfall.animate_strip, "a.png")):
        with pytest.raises(flatfall.ParameterError, match="another, longer plan"):
            draw(plan, tmp_path / name, result=run)
        assert not (tmp_path / name).exists()


def test_a_stopped_run_of_the_plan_is_drawn_to_its_stop(paper):
    sc, plan = paper
    with pytest.warns(flatfall.FlatfallWarning, match="stopped at t = "):
        run = flatfall.simulate(sc.device, plan, controller="pd", kp=1e9, partial=True)
    assert run.summary.stopped is not None and run.t[-1] < plan.duration
    f = frame_geometry(plan, 3, result=run)
    assert f[-1].t == pytest.approx(run.t[-1]) and f[-1].height > 0.0
