"""Rotor sizing from a drop atlas: :func:`size_rotors` finds the smallest rotors with which at
least a chosen fraction of the release postures of a grid plan within the motor limits.

Parametrisation. Each rotor keeps its shape, its mass and its length (a cylinder of the
device) and only its radius r changes, so its axial inertia is J = m r^2 / 2 (a designer
who keeps the motor and the material but picks a wider disc or rod); its transverse
inertia m (3 r^2 + L^2) / 12 changes with it, and so do the device's A and its actuator
accelerations (the motor's torque / J). The motors stay: the device's ``max_speed``,
``max_torque`` and ``max_accel`` per rotor, and the limits' rotor speeds and accelerations.

Why the search works. A rotor's speed is its share of the base's angular momentum over its
axial inertia (H = A w0 + B theta_dot = 0, eq. 5), so a larger rotor meets a speed limit
in more cells. Under a torque limit the required torque J theta_ddot hardly depends on J
(the acceleration falls as 1/J and so does torque / J): growing a rotor does not buy torque,
and a grid that a torque limit refuses stays refused at every size (the search then says
which coverage the largest rotors reach). The coverage is mostly monotone in each radius,
and the search relies on that, with one exception it looks for: a wider rotor-2 disc adds
inertia about x0 that rotor 1 must turn, so under rotor 1's speed limit a larger rotor 2 can
lose cells (a phone planned 9 of 9 cells with rotor 2 at 15 mm and 8 at 120 mm):

1. the largest allowed rotors (``max_radius``) must reach the coverage; where speed limits
   refuse cells there, one rotor at its largest with the other halved, again and again down
   to its smallest (rotor 2 first), may instead, and the first such size takes the place of
   the largest in the steps below; else :class:`SizingError`;
2. a joint bisection on one scale in log radius between ``min_radius`` and ``max_radius``
   (both rotors together) to the smallest scale that meets the coverage;
3. rotor 1 alone, then rotor 2 alone, bisected down from there with the other fixed.

Each evaluation is an atlas (the cells in parallel in the Rust core, as
:func:`flatfall.atlas` plans them) of the device with the rotors of that size, on the cells
that the sizes evaluated so far do not settle: a cell that planned with both radii no
larger is taken to plan, one that failed with both no smaller to fail (monotonicity cell by
cell). The size found is then confirmed by a full atlas, every cell planned; should it miss
the coverage (a cell against the monotonicity), the search runs again planning every cell
at every size. Each bisection stops when its bracket's J ratio is at most ``1 + rtol``: a
rotor whose J is ``rtol`` smaller missed the coverage (unless the rotor is at its
``min_radius``).
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flatfall._core import Cylinder, Device, InfeasibleError, Limits, Maneuver, ParameterError
from flatfall.atlas import AXES, PLANNER_OPTIONS, STATUSES, _template, grid_axes, run_chunk
from flatfall.montecarlo import threads_arg
from flatfall.outputs import deg

ROTORS = ("rotor1", "rotor2")

GEOMETRIC_REFUSALS = ("singular", "refused_precheck")
"""Atlas statuses that the postures at a cell's ends decide for a given device: ends on
opposite sides of D = 0, or a pre-check condition at the ends. Neither the fall nor the
motors change them, so a coverage above the share of the other cells cannot be met."""

DEFAULT_SCALE = (0.25, 4.0)
"""Default search range of each rotor's radius, as factors of the device's radius."""

Progress = Callable[[int, tuple[float, float], float], object]

DEFAULT_RTOL = 0.02
"""Default relative tolerance on each rotor's axial inertia J."""


class SizingError(InfeasibleError):
    """The largest allowed rotors do not reach the coverage: ``coverage`` is what they
    reach, ``target`` what was asked, ``max_radius`` the radii (m) tried, ``counts`` the
    cells per atlas status there."""

    condition = "coverage"

    def __init__(
        self,
        message: str,
        coverage: float,
        target: float,
        max_radius: tuple[float, float],
        counts: dict[str, int],
    ):
        super().__init__(message)
        self.coverage = coverage
        self.target = target
        self.max_radius = max_radius
        self.counts = counts


@dataclass(frozen=True)
class SizingCell:
    """One release posture (rad) and the atlas's status name (:data:`flatfall.atlas.STATUSES`)
    and condition there."""

    theta: float
    phi: float
    psi: float
    theta3: float
    status: str
    condition: str

    def to_dict(self) -> dict[str, Any]:
        return {
            **{f"{k}_deg": deg(getattr(self, k)) for k in AXES},
            "status": self.status,
            "condition": self.condition,
        }


@dataclass(frozen=True)
class RotorSize:
    """The size found for one rotor: ``radius`` (m; ``scale`` times the device's), its
    ``mass`` (kg) and ``length`` (m) as given, its axial inertia ``axial_inertia`` =
    m r^2 / 2 (kg m^2). ``at_min``: the rotor is at ``min_radius`` (it does not bind).
    ``rejected_radius``: the largest radius of this rotor's own bisection that missed the
    coverage (None when at_min), with the other rotor at its size at that step (for rotor 1:
    the joint size, no smaller than rotor 2's final one); ``binding``: the cells that plan at
    the sizes found but failed there (the cells that set this rotor's size)."""

    rotor: str
    radius: float
    scale: float
    mass: float
    length: float
    axial_inertia: float
    at_min: bool
    rejected_radius: float | None
    binding: tuple[SizingCell, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "rotor": self.rotor,
            "radius_m": self.radius,
            "scale": self.scale,
            "mass_kg": self.mass,
            "length_m": self.length,
            "axial_inertia_kg_m2": self.axial_inertia,
            "at_min": self.at_min,
            "rejected_radius_m": self.rejected_radius,
            "binding": [c.to_dict() for c in self.binding],
        }


@dataclass(frozen=True)
class SizingResult:
    """What :func:`size_rotors` found: the two rotors, the sized ``device``, the
    ``coverage`` reached there (fraction of the ``cells`` that plan) and the ``target``,
    the cells that still fail there (``failing``, with their atlas status), the number of
    atlas ``evaluations`` (calls of the atlas core, each on the cells not inferred), the
    cell plans they ran (``cells_planned``) and the wall time ``seconds``."""

    rotors: tuple[RotorSize, RotorSize]
    device: Device
    coverage: float
    target: float
    cells: int
    failing: tuple[SizingCell, ...]
    evaluations: int
    cells_planned: int
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready): angles in degrees, SI units in the key names."""
        counts: dict[str, int] = {}
        for c in self.failing:
            counts[c.status] = counts.get(c.status, 0) + 1
        return {
            "rotors": [r.to_dict() for r in self.rotors],
            "coverage": self.coverage,
            "target_coverage": self.target,
            "cells": self.cells,
            "failing_counts": counts,
            "failing": [c.to_dict() for c in self.failing],
            "evaluations": self.evaluations,
            "cells_planned": self.cells_planned,
            "seconds": self.seconds,
        }

    def table(self) -> str:
        """The sizes as a text table, then the coverage and why the other cells fail."""
        rows = [("rotor", "radius (m)", "scale", "mass (kg)", "J (kg m^2)", "binds")]
        for r in self.rotors:
            binds = "no (at min radius)" if r.at_min else f"{len(r.binding)} cell(s)"
            rows.append(
                (
                    r.rotor,
                    f"{r.radius:.5g}",
                    f"{r.scale:.4g}",
                    f"{r.mass:.4g}",
                    f"{r.axial_inertia:.4e}",
                    binds,
                )
            )
        widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
        planned = self.cells - len(self.failing)
        lines.append(
            f"coverage {100 * self.coverage:.1f} % ({planned} of {self.cells} cells; target "
            f"{100 * self.target:.1f} %), {self.evaluations} atlas evaluations "
            f"({self.cells_planned} cell plans) in {self.seconds:.1f} s"
        )
        if self.failing:
            why: dict[str, int] = {}
            for c in self.failing:
                key = c.status if c.condition in ("", c.status) else f"{c.status} ({c.condition})"
                why[key] = why.get(key, 0) + 1
            lines.append("failing: " + ", ".join(f"{n} {k}" for k, n in sorted(why.items())))
        return "\n".join(lines)


def _pair(name: str, value: Any, default: tuple[float, float]) -> tuple[float, float]:
    if value is None:
        return default
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = (value, value)
    if (
        isinstance(value, (str, bytes))
        or not isinstance(value, Sequence)
        or len(value) != 2
        or not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in value)
    ):
        raise ParameterError(
            f"{name} must be a radius (m) or a pair (rotor 1, rotor 2), got {value!r}"
        )
    out = (float(value[0]), float(value[1]))
    for rotor, v in zip(ROTORS, out):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"{name} of {rotor} must be positive and finite (m), got {v!r}")
    return out


def _rotor_cylinders(device: Device) -> tuple[Cylinder, Cylinder]:
    out = []
    for rotor in ROTORS:
        body = getattr(device, rotor)
        if not isinstance(body, Cylinder):
            raise ParameterError(
                f"size_rotors scales each rotor's radius: {rotor} must be a Cylinder, got "
                f"{type(body).__name__}"
            )
        out.append(body)
    return out[0], out[1]


def _has_rotor_limit(device: Device, limits: Limits | None) -> bool:
    dev = [device.max_speed, device.max_torque, device.max_accel]
    if any(v is not None for group in dev for v in group[:2]):
        return True
    return limits is not None and (limits.rotor_speed is not None or limits.rotor_accel is not None)


def sized_device(device: Device, radius: Sequence[float]) -> Device:
    """``device`` with rotor 1 and rotor 2 of these radii (m): same mass, length, centre of
    mass and motors."""
    r1, r2 = _rotor_cylinders(device)
    bodies = [Cylinder(c.mass, c.length, float(r), c.com) for c, r in zip((r1, r2), radius)]
    return Device(
        device.base,
        bodies[0],
        bodies[1],
        device.hinge,
        max_speed=device.max_speed,
        max_torque=device.max_torque,
        max_accel=device.max_accel,
    )


def size_rotors(
    device: Device,
    end: Maneuver | Sequence[float],
    limits: Limits | None = None,
    *,
    grid: str | Mapping[str, Any] = "theta=-30:30:7,phi=-30:30:7",
    coverage: float = 0.9,
    min_radius: float | Sequence[float] | None = None,
    max_radius: float | Sequence[float] | None = None,
    rtol: float = DEFAULT_RTOL,
    drop_height: float | None = None,
    duration: float | None = None,
    release_rates: Sequence[float] | None = None,
    threads: int | None = None,
    progress: Progress | None = None,
    **planner: Any,
) -> SizingResult:
    """The smallest rotor radii (mass and length fixed, J = m r^2 / 2) with which at least
    ``coverage`` of the atlas's cells plan within the device's motor limits and ``limits``.

    ``end``, ``grid``, ``drop_height``, ``duration``, ``release_rates``, ``threads`` and the
    planner options are those of :func:`flatfall.atlas`. ``progress(evaluations, radii,
    coverage)`` is called after each atlas evaluation (radii in m). ``min_radius`` and
    ``max_radius`` (m, one for both rotors or a pair) bound the search; default 0.25 and 4
    times the device's radii. ``rtol``: the bisections stop when a bracket's J ratio is at most
    1 + rtol. See the module docstring for the method.

    Raises :class:`ParameterError` for a coverage outside (0, 1], a bad grid (naming the key
    or value), rotors that are not cylinders, no rotor limit at all, a bad radius range or
    rtol; :class:`SizingError` when the largest rotors do not reach the coverage.
    """
    if not isinstance(device, Device):
        raise TypeError(f"device must be a flatfall.Device, got {type(device).__name__}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable, got {progress!r}")
    for k in planner:
        if k not in PLANNER_OPTIONS:
            raise TypeError(f"size_rotors() got an unexpected keyword argument {k!r}")
    if (
        isinstance(coverage, bool)
        or not isinstance(coverage, numbers.Real)
        or not (0.0 < float(coverage) <= 1.0)
    ):
        raise ParameterError(f"coverage must be a fraction in (0, 1], got {coverage!r}")
    target = float(coverage)
    if (
        isinstance(rtol, bool)
        or not isinstance(rtol, numbers.Real)
        or not (1e-6 <= float(rtol) <= 1.0)
    ):
        raise ParameterError(f"rtol must be in [1e-6, 1] (relative, on J), got {rtol!r}")
    cyl = _rotor_cylinders(device)
    given = (cyl[0].radius, cyl[1].radius)
    lo = _pair("min_radius", min_radius, tuple(DEFAULT_SCALE[0] * r for r in given))
    hi = _pair("max_radius", max_radius, tuple(DEFAULT_SCALE[1] * r for r in given))
    for rotor, a, b in zip(ROTORS, lo, hi):
        if not a < b:
            raise ParameterError(
                f"min_radius of {rotor} ({a:g} m) must be below its max_radius ({b:g} m)"
            )
    if not _has_rotor_limit(device, limits):
        raise ParameterError(
            "size_rotors needs a limit on a rotor (the device's max_speed, max_torque or "
            "max_accel, or the limits' rotor_speed or rotor_accel): without one any rotor plans"
        )
    # The grid and template checked once, before any evaluation.
    template = _template(end, duration, drop_height, release_rates)
    axes = grid_axes(grid, template.start)
    options: dict[str, Any] = {**planner, "warm_start": "cold", "threads": threads_arg(threads)}
    start = time.perf_counter()
    search = _Search(device, template, axes, limits, options, target, progress)
    try:
        return _size(search, cyl, given, lo, hi, float(rtol), start, prune=True)
    except _Unverified:
        # A cell that planned at a smaller size failed at a larger one: search again,
        # planning every cell of every size (the cells already planned are kept).
        return _size(search, cyl, given, lo, hi, float(rtol), start, prune=False)


class _Unverified(Exception):
    """The full atlas at the size found misses the coverage that pruning inferred."""


@dataclass
class _Point:
    radius: tuple[float, float]
    status: np.ndarray  # atlas codes; inferred where not evaluated
    condition: np.ndarray
    evaluated: np.ndarray  # cells planned at this size (not inferred)


class _Search:
    """Atlas evaluations at rotor sizes, each cell planned at most once per size. With
    pruning, a cell that planned at a size no larger in both radii is taken to plan, and one
    that failed at a size no smaller in both to fail (the coverage's monotonicity, cell by
    cell), and only the other cells are planned; without, every cell is."""

    def __init__(
        self,
        device: Device,
        template: Maneuver,
        axes: dict[str, np.ndarray],
        limits: Limits | None,
        options: dict[str, Any],
        target: float,
        progress: Progress | None,
    ):
        self.device, self.template, self.axes = device, template, axes
        self.limits, self.options, self.target = limits, options, target
        self.progress = progress
        self.n = int(np.prod([axes[k].size for k in AXES]))
        self.points: dict[tuple[float, float], _Point] = {}
        self.evaluations = 0
        self.planned_cells = 0

    def run(self, r: tuple[float, float], prune: bool) -> _Point:
        p = self.points.get(r)
        if p is None:
            condition = np.empty(self.n, dtype=object)
            condition[:] = ""
            p = _Point(r, np.full(self.n, -1), condition, np.zeros(self.n, dtype=bool))
            self.points[r] = p
        known = p.evaluated.copy()
        p.status[~known] = -1
        if prune:
            for q in self.points.values():
                if q.radius[0] <= r[0] and q.radius[1] <= r[1]:
                    sel = q.evaluated & (q.status == 0)
                elif q.radius[0] >= r[0] and q.radius[1] >= r[1]:
                    sel = q.evaluated & (q.status != 0)
                else:
                    continue
                sel &= ~known
                p.status[sel] = q.status[sel]
                p.condition[sel] = q.condition[sel]
                known |= sel
        todo = np.nonzero(~known)[0]
        if todo.size:
            rows = run_chunk(
                sized_device(self.device, r),
                self.template,
                self.axes,
                todo,
                self.limits,
                self.options,
            )
            p.status[rows["index"]] = rows["status"]
            p.condition[rows["index"]] = rows["condition"]
            p.evaluated[rows["index"]] = True
            self.evaluations += 1
            self.planned_cells += int(todo.size)
            if self.progress is not None:
                self.progress(self.evaluations, r, float(np.mean(p.status == 0)))
        return p

    def coverage(self, r: tuple[float, float], prune: bool) -> float:
        return float(np.mean(self.run(r, prune).status == 0))


def _with(r: tuple[float, float], k: int, x: float) -> tuple[float, float]:
    """``r`` with rotor ``k``'s radius ``x``."""
    return (x, r[1]) if k == 0 else (r[0], x)


def _smaller_top(
    search: _Search, hi: tuple[float, float], lo: tuple[float, float]
) -> tuple[float, float] | None:
    """The first size that meets the target with one rotor at its largest and the other
    halved from its largest down to its smallest (rotor 2 first), or None."""
    for k in (1, 0):
        x = hi[k]
        while x > lo[k]:
            x = max(x / 2.0, lo[k])
            r = _with(hi, k, x)
            if search.coverage(r, prune=False) >= search.target:
                return r
    return None


def _geometric_ceiling(p: _Point, n: int) -> float:
    """The share of the cells that the geometry of their ends does not refuse
    (:data:`GEOMETRIC_REFUSALS`): the most any size can plan."""
    codes = [STATUSES.index(k) for k in GEOMETRIC_REFUSALS]
    return 1.0 - float(np.isin(p.status, codes).sum()) / n


def _size(
    search: _Search,
    cyl: tuple[Cylinder, Cylinder],
    given: tuple[float, float],
    lo: tuple[float, float],
    hi: tuple[float, float],
    rtol: float,
    start: float,
    prune: bool,
) -> SizingResult:
    """Steps 1-3 of the module docstring; the size found is verified by a full atlas."""
    target = search.target

    def meets(r: tuple[float, float]) -> bool:
        return search.coverage(r, prune) >= target

    top = search.run(hi, prune=False)
    reached = float(np.mean(top.status == 0))
    speed_limited = STATUSES.index("speed_limit") in top.status
    # Cells refused for the geometry of their ends: no fall, motor or size changes that.
    ceiling = _geometric_ceiling(top, search.n)
    if reached < target and speed_limited and ceiling >= target:
        # Coverage need not grow with both radii at once: a wider rotor-2 disc adds inertia
        # about x0 that rotor 1 must turn, and rotor 1 then needs more speed (a phone planned
        # 9 of 9 cells with rotor 2 at 15 mm, 8 at 120 mm). One rotor at its largest with the
        # other halved, and halved again down to its smallest, may meet what both at their
        # largest do not; the search then runs below that size.
        found = _smaller_top(search, hi, lo)
        if found is not None:
            hi, reached = found, target
            # The sizes that missed lie where the coverage fell with a radius: none may
            # settle a cell below the new top.
            search.points = {hi: search.points[hi]}
    if reached < target:
        counts: dict[str, int] = {}
        for code in top.status:
            counts[STATUSES[code]] = counts.get(STATUSES[code], 0) + 1
        geometric = sum(counts.get(k, 0) for k in GEOMETRIC_REFUSALS)
        if ceiling < target:
            advice = (
                f"; {geometric} of them are refused for the geometry of their ends ("
                + " or ".join(k for k in GEOMETRIC_REFUSALS if counts.get(k))
                + "), which neither a longer fall nor stronger motors change: at these radii "
                f"at most {100 * ceiling:.1f} % can plan, so ask a coverage of at most that or "
                "leave those releases out of the grid"
            )
        elif speed_limited:
            advice = (
                "; nor does either rotor at its largest with the other halved down to its "
                f"smallest ({lo[0]:g} m, {lo[1]:g} m): allow larger rotors (max_radius), a "
                "longer fall, or stronger motors"
            )
        else:
            advice = "; allow larger rotors (max_radius), a longer fall, or stronger motors"
        raise SizingError(
            f"even the largest rotors (radius {hi[0]:g} m and {hi[1]:g} m, J "
            f"{cyl[0].mass * hi[0] ** 2 / 2:.3e} and {cyl[1].mass * hi[1] ** 2 / 2:.3e} "
            f"kg m^2) plan {100 * reached:.1f} % of the {search.n} cells, short of the "
            f"{100 * target:.1f} % asked (cells: "
            + ", ".join(f"{n} {k}" for k, n in counts.items())
            + ")"
            + advice,
            reached,
            target,
            hi,
            counts,
        )
    log_ratio = [math.log(b / a) for a, b in zip(lo, hi)]
    stop = math.log1p(rtol) / 2.0  # a bracket in log r whose J ratio is 1 + rtol

    def joint(t: float) -> tuple[float, float]:
        if t >= 1.0:
            return hi
        return (lo[0] * math.exp(t * log_ratio[0]), lo[1] * math.exp(t * log_ratio[1]))

    # The bisections carry the radii they evaluated: the size found is the last one that met
    # the coverage, exactly as evaluated (a radius recomputed through exp(log r) can lie an
    # ulp away, where the plan may flip).
    # 2. Both rotors on one scale t in [0, 1] (log radius).
    current = joint(0.0)
    if not meets(current):
        a, b = 0.0, 1.0
        current = hi
        while (b - a) * max(log_ratio) > stop:
            mid = 0.5 * (a + b)
            r = joint(mid)
            if meets(r):
                b, current = mid, r
            else:
                a = mid
    # 3. Each rotor alone, down from the joint size; the last size it missed at.
    rejected: list[tuple[float, float] | None] = [None, None]
    for k in range(2):
        if current[k] <= lo[k]:
            continue
        low = _with(current, k, lo[k])
        if meets(low):
            current = low
            continue
        a, b = math.log(lo[k]), math.log(current[k])
        missed = low
        while b - a > stop:
            mid = 0.5 * (a + b)
            r = _with(current, k, math.exp(mid))
            if meets(r):
                b, current = mid, r
            else:
                a, missed = mid, r
        rejected[k] = missed
    # Every cell planned at the size found: with pruning some were inferred, and a cell
    # against the monotonicity sends the search back to plan every cell. Without pruning
    # every cell of that size was planned when it met (each cell is planned once per size),
    # so this is the coverage it met.
    final = search.run(current, prune=False)
    coverage = float(np.mean(final.status == 0))
    if prune and coverage < target:
        raise _Unverified

    def cells(mask: np.ndarray, p: _Point) -> tuple[SizingCell, ...]:
        out = []
        shape = tuple(search.axes[ax].size for ax in AXES)
        for i in np.nonzero(mask)[0]:
            idx = np.unravel_index(int(i), shape)
            out.append(
                SizingCell(
                    *(float(search.axes[ax][j]) for ax, j in zip(AXES, idx)),
                    status=STATUSES[int(p.status[i])],
                    condition=str(p.condition[i]),
                )
            )
        return tuple(out)

    rotors = []
    for k, rotor in enumerate(ROTORS):
        rej = rejected[k]
        binding: tuple[SizingCell, ...] = ()
        if rej is not None:
            worse = search.run(rej, prune)
            binding = cells((final.status == 0) & (worse.status != 0), worse)
        rotors.append(
            RotorSize(
                rotor=rotor,
                radius=current[k],
                scale=current[k] / given[k],
                mass=cyl[k].mass,
                length=cyl[k].length,
                axial_inertia=cyl[k].mass * current[k] ** 2 / 2.0,
                at_min=rej is None,
                rejected_radius=None if rej is None else rej[k],
                binding=binding,
            )
        )
    return SizingResult(
        rotors=(rotors[0], rotors[1]),
        device=sized_device(search.device, current),
        coverage=coverage,
        target=target,
        cells=search.n,
        failing=cells(final.status != 0, final),
        evaluations=search.evaluations,
        cells_planned=search.planned_cells,
        seconds=time.perf_counter() - start,
    )
