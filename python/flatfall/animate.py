"""A 3-D animation of the device falling: a GIF of a plan or of a closed-loop run, and a strip
of a few frames as one PNG.

Each frame draws the device in the inertial frame, about the system centre of mass C* (fixed in
the base frame F0, docs/theory.md §1), at the posture (ψ, θ, φ, θ3) of that time:

- the base (body 0) in its shape (box, cylinder about x0, or for an :class:`~flatfall.Inertia`
  the uniform box with the same principal moments), turned by R = Rx(ψ) Ry(θ) Rz(φ), the
  body-fixed 1-2-3 sequence of eq. (1): its body rates are M(θ, φ) (ψ̇, θ̇, φ̇);
- rotor 1 (about x0), rotor 2 (about z0) and the hinged body 3 (about y0) in their shapes,
  each turned about the axis through its own centre by its angle relative to the base: θ1, θ2
  integrated from the rotor speeds (θ1 = θ2 = 0 at the first frame), θ3 the posture's; a spin
  marker (a radius on the end face, at least an eighth of the device's size long) shows each
  angle. The marker is drawn at each frame's angle modulo a turn, so a rotor that turns more
  than half a turn between frames aliases (rotor 1 of the paper's example turns up to 79 rad
  between the default 48 frames); the frame's text gives the speeds;
- body 3 also as a massless panel hinged on its axis, reaching across the base (twice the
  distance from the hinge axis to the base's centre), lying toward the base at θ3 = 0 and
  turned by θ3 about +y0 (right-handed): the model's body 3 is a body of revolution about y0
  (every spinning body must be, §1), which would not show its angle;
- the target posture (the maneuver's end, rotors at rest) ghosted;
- the time, the height of the centre of mass in free fall from the maneuver's drop height,
  h(t) = h0 − g t²/2 = h0 (1 − (t/t_f)²), the posture in degrees and the actuator speeds.

:func:`frame_geometry` computes the geometry of every frame (a pure function, no matplotlib);
:func:`animate` writes the GIF (matplotlib's PillowWriter) and :func:`animate_strip` the PNG.
Both need the ``plot`` extra (matplotlib, pillow): ``pip install 'flatfall[plot]'``.
``flatfall.animate`` is the function (the package exports it); import this module's other
names with ``from flatfall.animate import frame_geometry``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flatfall._core import Box, Cylinder, Device, ParameterError, Plan, Simulation

DEFAULT_FRAMES = 48
"""Frames of a GIF by default."""
DEFAULT_FPS = 10.0
"""Frames per second of a GIF by default (0.1 s, a whole number of the GIF's hundredths): 48
frames play 4.8 s, the paper's 0.8 s fall 6× slowed."""
MAX_FRAMES = 600
"""The most frames a GIF may have (about 12 kB each at the default size: the paper's example
takes 569 kB for 48)."""
MAX_FPS = 50.0
"""GIF delays are whole hundredths of a second, and viewers slow down shorter ones."""
STRIP_PANELS = 4
"""Frames in a strip by default."""
SPIN_STEPS = 100_000
"""The most steps of the grid on which a plan's rotor speeds are integrated (0.2 ms apart
below a fall of 20 s)."""

SIDES = 16
"""Sides of the prism that draws a cylinder."""

_AXES = {"x": 0, "y": 1, "z": 2}
_SLOT_AXIS = {"base": "x", "rotor1": "x", "rotor2": "z", "hinge": "y"}
"""Each slot's spin axis in F0 (a Cylinder's axis is its slot's spin axis)."""


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_ROT = {"x": _rx, "y": _ry, "z": _rz}


def rotation(psi: float, theta: float, phi: float) -> np.ndarray:
    """The base's attitude R = Rx(ψ) Ry(θ) Rz(φ) (body-fixed 1-2-3, docs/theory.md §1): the
    F0 coordinates of a point times R are its inertial coordinates. Then Rᵀ Ṙ = [ω0]× with
    ω0 = M(θ, φ) (ψ̇, θ̇, φ̇), eq. (1)."""
    return _rx(psi) @ _ry(theta) @ _rz(phi)


@dataclass(frozen=True)
class Solid:
    """A polyhedron of one frame: ``vertices`` (V, 3) in inertial coordinates (m, about C*)
    and ``faces``, each a tuple of vertex indices. ``name`` is the slot (``"base"``,
    ``"rotor1"``, ``"rotor2"``, ``"hinge"``) or ``"lid_panel"``."""

    name: str
    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]

    def polygons(self) -> list[np.ndarray]:
        """Each face's vertices, (k, 3) arrays."""
        return [self.vertices[list(f)] for f in self.faces]


@dataclass(frozen=True)
class Frame:
    """The geometry of one frame.

    ``t`` (s); ``height`` of the centre of mass above the landing (m); ``posture``
    (ψ, θ, φ, θ3) (rad); ``spin`` (θ1, θ2, θ3) (rad, the bodies' angles relative to the
    base); ``speeds`` (θ̇1, θ̇2, θ̇3) (rad/s); ``solids`` (base, rotor 1, rotor 2, body 3 and
    the lid panel); ``markers``, one (2, 3) segment per spinning body (rotor 1, rotor 2,
    body 3), inertial coordinates (m)."""

    t: float
    height: float
    posture: tuple[float, float, float, float]
    spin: tuple[float, float, float]
    speeds: tuple[float, float, float]
    solids: tuple[Solid, ...]
    markers: tuple[np.ndarray, ...]

    def solid(self, name: str) -> Solid:
        """The solid of this name."""
        for s in self.solids:
            if s.name == name:
                return s
        raise KeyError(name)


# --- Shapes in F0 -------------------------------------------------------------------------


def _box(centre: np.ndarray, axes: np.ndarray, size: Sequence[float]) -> Solid:
    """A box with edges ``size`` along the columns of ``axes`` (orthonormal), in F0."""
    h = 0.5 * np.asarray(size, dtype=float)
    signs = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=float) * 2 - 1
    vertices = centre + (signs * h) @ axes.T
    # Vertex i has signs from its bits (x: 4, y: 2, z: 1); each face fixes one bit.
    faces = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
    return Solid("", vertices, faces)


def _frame_of(axis: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, u, v): the unit axis and two unit vectors with u × v = a."""
    k = _AXES[axis]
    e = np.eye(3)
    return e[k], e[(k + 1) % 3], e[(k + 2) % 3]


def _cylinder(centre: np.ndarray, axis: str, length: float, radius: float) -> Solid:
    a, u, v = _frame_of(axis)
    ang = np.linspace(0.0, 2 * math.pi, SIDES, endpoint=False)
    rim = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    vertices = np.vstack([centre - 0.5 * length * a + rim, centre + 0.5 * length * a + rim])
    n = SIDES
    sides = tuple((i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n))
    caps = (tuple(range(n)), tuple(range(n, 2 * n)))
    return Solid("", vertices, sides + caps)


def _equivalent_box(body: Any) -> tuple[np.ndarray, np.ndarray]:
    """The axes and edge lengths of the uniform box with an Inertia body's mass and principal
    moments (I_k = m (l_i² + l_j²)/12)."""
    moments, axes = np.linalg.eigh(np.asarray(body.tensor, dtype=float))
    total = moments.sum()
    sq = 6.0 * (total - 2.0 * moments) / body.mass
    return axes, np.sqrt(np.maximum(sq, 0.0))


def _body_solid(name: str, body: Any) -> tuple[Solid, float, float]:
    """The body's solid in F0 at zero angle, its extent along its slot axis and its radius
    about that axis (for the marker)."""
    centre = np.asarray(body.com, dtype=float)
    axis = _SLOT_AXIS[name]
    k = _AXES[axis]
    if isinstance(body, Cylinder):
        s = _cylinder(centre, axis, body.length, body.radius)
        return Solid(name, s.vertices, s.faces), body.length, body.radius
    if isinstance(body, Box):
        axes, size = np.eye(3), np.asarray(body.size, dtype=float)
    else:
        axes, size = _equivalent_box(body)
    s = _box(centre, axes, size)
    rel = s.vertices - centre
    along = float(np.ptp(rel[:, k]))
    across = float(np.max(np.hypot(*np.delete(rel, k, axis=1).T)))
    return Solid(name, s.vertices, s.faces), along, across


@dataclass(frozen=True)
class _Model:
    """The device's drawing in F0 at zero angles: the solids, each spinning body's end-face
    centre and marker length, and the lid panel."""

    centre_of_mass: np.ndarray
    solids: dict[str, Solid]
    ends: dict[str, tuple[np.ndarray, float]]
    panel: Solid


def _model(device: Device) -> _Model:
    bodies = {
        "base": device.base,
        "rotor1": device.rotor1,
        "rotor2": device.rotor2,
        "hinge": device.hinge,
    }
    solids, ends = {}, {}
    built = {name: _body_solid(name, b) for name, b in bodies.items()}
    every = np.vstack([s.vertices for s, _, _ in built.values()])
    size = float(np.max(np.ptp(every, axis=0)))
    for name, (solid, along, across) in built.items():
        solids[name] = solid
        if name != "base":
            a = _frame_of(_SLOT_AXIS[name])[0]
            end = np.asarray(bodies[name].com, dtype=float) + 0.5 * along * a
            ends[name] = (end, max(across, size / 8))
    # The lid panel: as wide as body 3 is long along y0, reaching from the hinge axis toward
    # the base's centre, twice as far as that centre (half the device's size when the base is
    # centred on the axis).
    hinge = np.asarray(device.hinge.com, dtype=float)
    to_base = np.asarray(device.base.com, dtype=float) - hinge
    to_base[1] = 0.0
    d = float(np.linalg.norm(to_base))
    out, reach = (to_base / d, 2 * d) if d > 1e-12 else (np.array([1.0, 0.0, 0.0]), size / 2)
    half = 0.5 * built["hinge"][1] * np.array([0.0, 1.0, 0.0])
    panel_vertices = np.array(
        [hinge - half, hinge + half, hinge + half + reach * out, hinge - half + reach * out]
    )
    panel = Solid("lid_panel", panel_vertices, ((0, 1, 2, 3),))
    return _Model(np.asarray(device.centre_of_mass, dtype=float), solids, ends, panel)


def _turn(points: np.ndarray, pivot: np.ndarray, axis: str, angle: float) -> np.ndarray:
    return pivot + (points - pivot) @ _ROT[axis](angle).T


def pose(
    device: Device,
    posture: Sequence[float],
    spin: Sequence[float] = (0.0, 0.0, 0.0),
    model: _Model | None = None,
) -> tuple[tuple[Solid, ...], tuple[np.ndarray, ...]]:
    """The solids and spin markers of ``device`` at ``posture`` (ψ, θ, φ, θ3) with rotor
    angles ``spin`` (θ1, θ2; a third entry is ignored: θ3 is the posture's), in inertial
    coordinates about C* (m): p ↦ R(ψ, θ, φ) (p − C*) for each point p of F0."""
    psi, theta, phi, theta3 = (float(x) for x in posture)
    m = model or _model(device)
    angles = {"rotor1": float(spin[0]), "rotor2": float(spin[1]), "hinge": theta3}
    r = rotation(psi, theta, phi)

    def world(p: np.ndarray) -> np.ndarray:
        return (p - m.centre_of_mass) @ r.T

    solids = []
    markers = []
    for name, s in m.solids.items():
        v = s.vertices
        if name in angles:
            axis = _SLOT_AXIS[name]
            pivot = np.asarray(getattr(device, name).com, dtype=float)
            v = _turn(v, pivot, axis, angles[name])
            end, length = m.ends[name]
            u = _frame_of(axis)[1]
            seg = np.array([end, end + length * u])
            markers.append(world(_turn(seg, pivot, axis, angles[name])))
        solids.append(Solid(name, world(v), s.faces))
    pivot = np.asarray(device.hinge.com, dtype=float)
    panel = _turn(m.panel.vertices, pivot, "y", theta3)
    solids.append(Solid("lid_panel", world(panel), m.panel.faces))
    return tuple(solids), tuple(markers)


# --- Frames of a plan or a run ------------------------------------------------------------


def _check_count(name: str, n: Any, lo: int, hi: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer):
        raise ParameterError(f"{name} must be a whole number, got {n!r}")
    if not lo <= n <= hi:
        raise ParameterError(f"{name} must be in {lo}..{hi}, got {n}")
    return int(n)


def _run_arrays(result: Simulation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, posture (N, 4) and rotor speeds (N, 3) of a :func:`flatfall.simulate` result."""
    missing = [k for k in ("t", "posture", "rotor_speeds") if not hasattr(result, k)]
    if missing:
        raise ParameterError(
            "result must be a flatfall.Simulation (what flatfall.simulate returns); it has no "
            + ", ".join(missing)
        )
    t = np.asarray(result.t, dtype=float)
    q = np.asarray(result.posture, dtype=float)
    w = np.asarray(result.rotor_speeds, dtype=float)
    if t.ndim != 1 or t.size < 2 or q.shape != (t.size, 4) or w.shape != (t.size, 3):
        raise ParameterError(
            f"result has t {t.shape}, posture {q.shape}, rotor_speeds {w.shape}; "
            "expected (N,), (N, 4), (N, 3) with N >= 2"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ParameterError("result.t must be finite and increasing")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(w))):
        raise ParameterError("result.posture and result.rotor_speeds must be finite")
    return t, q, w


def _check_run_of(plan: Plan, result: Simulation, t: np.ndarray) -> None:
    """ParameterError unless the run's times fit ``plan``: from its start (0 s) to its
    landing at ``plan.duration``, or to an earlier stop (``summary.stopped``)."""
    tf = plan.duration
    tol = 1e-9 * max(tf, 1.0)
    if abs(t[0]) > tol:
        raise ParameterError(
            f"result starts at t = {t[0]:.6g} s, and a run of this plan starts at its start, "
            "0 s: give the plan the run was simulated from"
        )
    if t[-1] > tf + tol:
        raise ParameterError(
            f"result runs to t = {t[-1]:.6g} s, past this plan's landing at {tf:.6g} s: it is "
            "a run of another, longer plan; give the plan it was simulated from"
        )
    summary = getattr(result, "summary", None)
    if summary is not None and summary.stopped is None and t[-1] < tf - tol:
        raise ParameterError(
            f"result ends at t = {t[-1]:.6g} s without a stop, and this plan lands at "
            f"{tf:.6g} s: it is a run of another, shorter plan; give the plan it was "
            "simulated from"
        )


def _integrated(t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """∫ w dt from t[0] by the trapezoidal rule, (N, k)."""
    inc = 0.5 * (w[1:] + w[:-1]) * np.diff(t)[:, None]
    return np.vstack([np.zeros((1, w.shape[1])), np.cumsum(inc, axis=0)])


def frame_geometry(
    plan: Plan, count: int = DEFAULT_FRAMES, *, result: Simulation | None = None
) -> tuple[Frame, ...]:
    """The geometry of ``count`` frames evenly spaced in time over the plan (``result=None``)
    or over a closed-loop run of it (the :class:`flatfall.Simulation` that
    :func:`flatfall.simulate` returns; a run that
    stopped early is drawn up to its stop). The plan gives the device, the drop height and
    the target. Plan frames take the posture from ``plan.sample`` at the frame times; run
    frames interpolate the run's records linearly. θ1, θ2: the trapezoidal integral of the
    rotor speeds (for a plan on a 0.2 ms grid, at most SPIN_STEPS steps; for a run on its
    own samples).

    Raises ParameterError for ``count`` outside 1..MAX_FRAMES, a malformed ``result``, or
    one whose times do not fit the plan (a run of another plan: it must start at 0 s and
    end at the plan's landing, or before it where it stopped)."""
    count = _check_count("frames", count, 1, MAX_FRAMES)
    if not isinstance(plan, Plan):
        raise ParameterError(f"plan must be a flatfall.Plan, got {type(plan).__name__}")
    device = plan.device
    tf = plan.duration
    h0 = plan.maneuver.drop_height
    if result is None:
        times = np.linspace(0.0, tf, count)
        s = plan.sample(times)
        posture = np.column_stack([s.psi, s.theta, s.phi, s.theta3])
        speeds = np.asarray(s.rotor_speeds, dtype=float)
        grid = np.linspace(0.0, tf, min(max(2, math.ceil(tf / 2e-4)), SPIN_STEPS) + 1)
        dense = plan.sample(grid).rotor_speeds[:, :2]
        spun = _integrated(grid, dense)
    else:
        t, q, w = _run_arrays(result)
        _check_run_of(plan, result, t)
        times = np.linspace(t[0], t[-1], count)
        posture = np.column_stack([np.interp(times, t, q[:, k]) for k in range(4)])
        speeds = np.column_stack([np.interp(times, t, w[:, k]) for k in range(3)])
        grid, spun = t, _integrated(t, w[:, :2])
    spin12 = np.column_stack([np.interp(times, grid, spun[:, k]) for k in range(2)])
    spin12 -= spin12[0]
    model = _model(device)
    out = []
    for i, ti in enumerate(times):
        solids, markers = pose(device, posture[i], spin12[i], model)
        out.append(
            Frame(
                t=float(ti),
                height=float(h0 * (1.0 - (ti / tf) ** 2)),
                posture=tuple(float(x) for x in posture[i]),  # type: ignore[arg-type]
                spin=(float(spin12[i, 0]), float(spin12[i, 1]), float(posture[i, 3])),
                speeds=tuple(float(x) for x in speeds[i]),  # type: ignore[arg-type]
                solids=solids,
                markers=markers,
            )
        )
    return tuple(out)


# --- Drawing ------------------------------------------------------------------------------

_COLOURS = {
    "base": "#8fb0d6",
    "rotor1": "#4d4d4d",
    "rotor2": "#707070",
    "hinge": "#b07a2a",
    "lid_panel": "#f0b860",
}
_MARKER = "#d62728"


def _matplotlib():
    """pyplot, the 3-D collection and PillowWriter, or an ImportError naming the extra."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import PIL  # noqa: F401  (PillowWriter needs it)
        from matplotlib.animation import FuncAnimation, PillowWriter
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    except ImportError as e:
        raise ImportError(
            f"flatfall.animate needs matplotlib and pillow ({e}); install them with "
            "pip install 'flatfall[plot]'"
        ) from e
    return plt, Poly3DCollection, FuncAnimation, PillowWriter


def _check_path(path: str | Path, suffix: str) -> Path:
    p = Path(path)
    if not p.parent.is_dir():
        raise ParameterError(
            f"cannot write {p}: the directory {p.parent} does not exist (create it first)"
        )
    if p.suffix.lower() != suffix:
        raise ParameterError(f"the path {str(path)!r} must be a file name ending in {suffix}")
    return p


_ALPHA = {"base": 0.55}
"""The base is see-through enough to show rotor 1 inside it."""


def _groups(s: Solid) -> dict[int, list[np.ndarray]]:
    """The solid's faces grouped by vertex count: one collection per group keeps matplotlib's
    face arrays rectangular."""
    out: dict[int, list[np.ndarray]] = {}
    for face in s.polygons():
        out.setdefault(len(face), []).append(face)
    return out


class _Scene:
    """One 3-D axes with the device's artists, updated frame by frame."""

    def __init__(self, ax, plan: Plan, first: Frame, ghost: tuple[Solid, ...], reach: float, poly):
        for set_lim in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
            set_lim(-reach, reach)
        ax.set_box_aspect((1, 1, 1))
        for name in "xyz":
            getattr(ax, f"set_{name}label")(f"{name} (m)", fontsize=7, labelpad=-10)
        ax.tick_params(labelsize=5, pad=-4)
        ax.view_init(elev=22, azim=-58)
        for s in ghost:
            for faces in _groups(s).values():
                ax.add_collection3d(
                    poly(faces, facecolor=_COLOURS[s.name], edgecolor="0.5", alpha=0.12, lw=0.3)
                )
        self.solids = {}
        for s in first.solids:
            alpha = _ALPHA.get(s.name, 0.9)
            for n, faces in _groups(s).items():
                c = poly(faces, facecolor=_COLOURS[s.name], edgecolor="0.25", lw=0.4, alpha=alpha)
                ax.add_collection3d(c)
                self.solids[s.name, n] = c
        self.markers = [ax.plot(*m.T, color=_MARKER, lw=2.0)[0] for m in first.markers]

    def update(self, f: Frame) -> list:
        for s in f.solids:
            for n, faces in _groups(s).items():
                self.solids[s.name, n].set_verts(faces)
        for line, m in zip(self.markers, f.markers):
            line.set_data_3d(*m.T)
        return [*self.solids.values(), *self.markers]


def _ghost_and_reach(plan: Plan, fr: Sequence[Frame]) -> tuple[tuple[Solid, ...], float]:
    """The target posture's solids, and the half-width of the cube that holds every frame and
    the target (m)."""
    ghost, _ = pose(plan.device, plan.maneuver.end)
    every = [s.vertices for f in fr for s in f.solids] + [s.vertices for s in ghost]
    every += [m for f in fr for m in f.markers]
    return ghost, 1.05 * float(np.max(np.abs(np.vstack(every))))


def _fixed(x: float, digits: int) -> str:
    """x to ``digits`` decimals, without a "-0"."""
    return f"{round(x, digits) + 0.0:.{digits}f}"


def _degrees(posture: Sequence[float]) -> list[str]:
    """Each angle in degrees to 0.1°."""
    return [_fixed(math.degrees(a), 1) + "°" for a in posture]


LEGEND = "base blue, rotors grey (red: spin markers), lid panel orange; ghost: the target"


def _caption(f: Frame, tf: float) -> str:
    return (
        f"t = {f.t:.3f} s of {tf:.3f} s   h = {f.height:.3f} m\n"
        f"ψ θ φ θ3 = {', '.join(_degrees(f.posture))}\n"
        f"rotors {_fixed(f.speeds[0], 0)}, {_fixed(f.speeds[1], 0)} rad/s, "
        f"hinge {_fixed(f.speeds[2], 1)} rad/s"
    )


def _source(result: Simulation | None) -> str:
    return "plan (nominal)" if result is None else "closed loop"


def animate(
    plan: Plan,
    path: str | Path,
    *,
    result: Simulation | None = None,
    frames: int = DEFAULT_FRAMES,
    fps: float = DEFAULT_FPS,
    dpi: int = 72,
) -> Path:
    """Write a GIF of the device falling along ``plan``, or along a closed-loop run of it
    (``result``, what :func:`flatfall.simulate` returns), to ``path`` (``.gif``; its directory
    must exist). ``frames`` evenly spaced in time (1..MAX_FRAMES, default 48), ``fps`` frames
    per second (in (0, 50], default 10), ``dpi`` of the 5 × 4.6 in figure (default 72:
    360 × 331 pixels). What each frame draws: see the module's docstring. Returns the path.

    Raises ParameterError on bad frames, fps, dpi, path or result; ImportError naming
    ``pip install 'flatfall[plot]'`` without matplotlib or pillow."""
    nframes = _check_count("frames", frames, 1, MAX_FRAMES)
    real = isinstance(fps, numbers.Real) and not isinstance(fps, bool)
    if not (real and math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise ParameterError(
            f"fps must be a number in (0, {MAX_FPS:g}] frames per second, got {fps!r}"
        )
    fps = float(fps)
    _check_count("dpi", dpi, 20, 600)
    out = _check_path(path, ".gif")
    fr = frame_geometry(plan, nframes, result=result)
    plt, poly, func_animation, pillow_writer = _matplotlib()
    tf = plan.duration
    fig = plt.figure(figsize=(5.0, 4.6))
    ax = fig.add_axes((0.0, 0.0, 0.86, 0.84), projection="3d")
    ghost, reach = _ghost_and_reach(plan, fr)
    scene = _Scene(ax, plan, fr[0], ghost, reach, poly)
    fig.text(0.02, 0.97, f"{_source(result)}: {LEGEND}", fontsize=6.5, va="top")
    text = fig.text(0.02, 0.92, _caption(fr[0], tf), fontsize=8, va="top", family="monospace")
    bar_ax = fig.add_axes((0.9, 0.1, 0.035, 0.7))
    h0 = plan.maneuver.drop_height
    bar = bar_ax.bar([0.0], [h0], width=1.0, color="tab:blue")[0]
    bar_ax.set_ylim(0.0, h0)
    bar_ax.set_xticks([])
    bar_ax.tick_params(labelsize=6)
    bar_ax.set_title("h (m)", fontsize=7)

    def draw(i: int) -> list:
        f = fr[i]
        text.set_text(_caption(f, tf))
        bar.set_height(f.height)
        return [*scene.update(f), text, bar]

    anim = func_animation(fig, draw, frames=nframes, blit=False)
    try:
        anim.save(out, writer=pillow_writer(fps=fps), dpi=dpi)
    finally:
        plt.close(fig)
    return out


def animate_strip(
    plan: Plan,
    path: str | Path,
    *,
    result: Simulation | None = None,
    panels: int = STRIP_PANELS,
    dpi: int = 90,
) -> Path:
    """Write ``panels`` frames (default 4, evenly spaced from the start to the end) side by
    side as one PNG to ``path`` (``.png``; its directory must exist): the same drawing as
    :func:`animate`, each panel titled with its time, height and posture. Returns the path.

    Raises like :func:`animate`."""
    n = _check_count("panels", panels, 1, 12)
    _check_count("dpi", dpi, 20, 600)
    out = _check_path(path, ".png")
    fr = frame_geometry(plan, n, result=result)
    plt, poly, _, _ = _matplotlib()
    ghost, reach = _ghost_and_reach(plan, fr)
    fig = plt.figure(figsize=(3.0 * n, 3.4))
    for i, f in enumerate(fr):
        ax = fig.add_subplot(1, n, i + 1, projection="3d")
        scene = _Scene(ax, plan, f, ghost, reach, poly)
        scene.update(f)
        psi, theta, phi, theta3 = _degrees(f.posture)
        ax.set_title(
            f"t = {f.t:.3f} s, h = {f.height:.2f} m\nψ {psi}, θ {theta}, φ {phi}, θ3 {theta3}",
            fontsize=8,
        )
    fig.suptitle(f"{_source(result)}: {LEGEND}", fontsize=9)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.82, wspace=0.0)
    try:
        fig.savefig(out, dpi=dpi)
    finally:
        plt.close(fig)
    return out
