"""Drop atlas: :func:`atlas` plans one maneuver per release posture of a grid and says, per
cell, whether it plans and why not, the peak speed and acceleration of each actuator, the
energy, and the shortest fall that meets the actuator limits where they refuse it.

Every cell is a plan of the Rust core (``flatfall._core._atlas_cells``, see ``src/atlas.rs``)
with the atlas's limits and planner options: the template maneuver's end posture, rates and
fall time, and the cell's release posture (theta, phi, psi, theta3). Cells run in parallel
over the cores with the GIL released. With an ``executor`` (any
:class:`concurrent.futures.Executor`, or a ``dask.distributed.Client``) the cell indices are
sent to it in chunks instead, as calls of :func:`run_chunk`; a cell's result depends on its
maneuver only (``warm_start="cold"``, the default) or on its line of theta (``"along_theta"``,
whose chunks are whole lines), so the merged result is identical to the local one.

Status codes (:data:`STATUSES`, the ``legend`` of the result's ``status``):

``planned`` (0)
    a verified plan;
``refused_precheck`` (1)
    the pre-check refused the boundary data (theta3 out of range, theta beyond the Euler
    margin, the sign condition of the flat inverse): no solve;
``singular`` (2)
    an end on D = 0 or the ends on opposite sides of it (eq. 7): no path exists;
``psi_unreachable`` (3)
    no path with D monotone turns psi as needed (the psi reach bound): not solved. Only
    for plans that keep the flat inverse without falling back (``regularity="flat_inverse"``);
``speed_limit`` (4), ``actuator_limits`` (5)
    the limits cannot be met in this fall; ``shortest_fall`` says which fall meets them;
``not_converged`` (6)
    the optimiser stopped without a verified plan (``condition`` names the constraint);
``invalid`` (7)
    the planner refused the cell's input.

Grid specs (the CLI's ``--grid``, or ``grid=`` as a string) are in degrees:
``theta=-30:30:7,phi=-30:30:7,psi=0,theta3=30``, each item ``KEY=VALUE`` with ``KEY`` one of
theta, phi, psi, theta3 and ``VALUE`` a number or ``LO:HI:N`` (N values from LO to HI,
inclusive). Keys left out take the template's release value.
"""

from __future__ import annotations

import csv
import math
import numbers
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flatfall import _core
from flatfall._core import Device, Limits, Maneuver, ParameterError
from flatfall._frozen import FrozenResult
from flatfall.montecarlo import cluster_watch, gather, threads_arg

AXES = ("theta", "phi", "psi", "theta3")
"""The grid's dimensions, in the order of the result's arrays."""

ACTUATORS = ("rotor1", "rotor2", "hinge")

STATUSES: tuple[str, ...] = tuple(_core.ATLAS_STATUSES)
"""Status names in code order: ``STATUSES[code]``."""

LEGEND = ", ".join(f"{k}: {name}" for k, name in enumerate(STATUSES))
"""The ``legend`` attribute of the result's ``status``."""

MAX_AXIS = 10_000
"""Most values of one grid axis."""

MAX_CELLS = 10_000_000
"""Most cells of one atlas (the memory budget may refuse fewer: see
:class:`flatfall.TooLargeError`)."""

DEFAULT_CHUNK = 8
"""Cells per executor chunk when ``chunk_size`` is not given (whole lines of theta under
``warm_start="along_theta"``)."""

# The (psi, theta, phi, theta3) posture index of each axis.
_POSTURE = {"psi": 0, "theta": 1, "phi": 2, "theta3": 3}
# |value| bound of each axis in a grid spec (degrees): a turn, two for psi (units.rs).
_BOUND_DEG = {"theta": 360.0, "phi": 360.0, "psi": 720.0, "theta3": 360.0}

Progress = Callable[[int, int], object]


class GridSpecError(ParameterError):
    """A grid spec that cannot be read: ``key`` and ``value`` name the bad item (as given,
    in degrees)."""

    def __init__(self, message: str, key: str | None = None, value: str | None = None):
        super().__init__(message)
        self.key = key
        self.value = value


def _spec_number(key: str, text: str, item: str) -> float:
    try:
        # Python's float reads "1_0" as 10: a spec is a list a user typed, where "_" is a slip.
        if "_" in text:
            raise ValueError(text)
        v = float(text)
    except ValueError:
        raise GridSpecError(
            f"grid spec item {item!r}: {text!r} is not a number (degrees) for {key}",
            key,
            text,
        ) from None
    if not math.isfinite(v):
        raise GridSpecError(
            f"grid spec item {item!r}: {key} must be finite, got {text!r}", key, text
        )
    if abs(v) > _BOUND_DEG[key]:
        raise GridSpecError(
            f"grid spec item {item!r}: {key} = {v:g} deg is beyond +-{_BOUND_DEG[key]:g} deg "
            "(grid specs are in degrees)",
            key,
            text,
        )
    return v


PLANNER_OPTIONS = (
    "family",
    "objective",
    "samples",
    "degree",
    "max_iterations",
    "regularity",
    "settings",
)
"""The options of :func:`flatfall.plan` an atlas passes to every cell (``settings`` a
:class:`flatfall.PlannerSettings`)."""


def parse_grid(spec: str) -> dict[str, np.ndarray]:
    """Read a grid spec in degrees (see the module docstring) into axes in radians: a dict
    from the keys given to their values. Raises :class:`GridSpecError` naming the bad key
    or value."""
    if not isinstance(spec, str):
        raise GridSpecError(f"a grid spec must be a string, got {type(spec).__name__}")
    out: dict[str, np.ndarray] = {}
    items = [s.strip() for s in spec.split(",")]
    if not spec.strip():
        raise GridSpecError("the grid spec is empty; example: theta=-30:30:7,phi=0,psi=0")
    for item in items:
        key, eq, value = (s.strip() for s in item.partition("="))
        if not eq:
            raise GridSpecError(
                f"grid spec item {item!r} is not KEY=VALUE (keys: {', '.join(AXES)})", key, None
            )
        if key not in AXES:
            raise GridSpecError(
                f"grid spec item {item!r}: unknown key {key!r}; keys: {', '.join(AXES)}",
                key,
                value,
            )
        if key in out:
            raise GridSpecError(f"grid spec: {key} is given twice", key, value)
        parts = [p.strip() for p in value.split(":")]
        if len(parts) == 1:
            deg = np.array([_spec_number(key, parts[0], item)])
        elif len(parts) == 3:
            lo, hi = (_spec_number(key, p, item) for p in parts[:2])
            try:
                if "_" in parts[2]:
                    raise ValueError(parts[2])
                n = int(parts[2])
            except ValueError:
                raise GridSpecError(
                    f"grid spec item {item!r}: the count {parts[2]!r} of {key} is not an integer",
                    key,
                    value,
                ) from None
            if not 1 <= n <= MAX_AXIS:
                raise GridSpecError(
                    f"grid spec item {item!r}: the count of {key} must be in 1..{MAX_AXIS}, "
                    f"got {n}",
                    key,
                    value,
                )
            if lo > hi:
                raise GridSpecError(
                    f"grid spec item {item!r}: {key} needs LO <= HI, got {lo:g} > {hi:g} deg",
                    key,
                    value,
                )
            if n > 1 and lo == hi:
                raise GridSpecError(
                    f"grid spec item {item!r}: {n} values of {key} all at {lo:g} deg repeat one "
                    "release posture; give a single number or LO < HI",
                    key,
                    value,
                )
            if n == 1 and lo != hi:
                raise GridSpecError(
                    f"grid spec item {item!r}: one value of {key} between {lo:g} and {hi:g} deg "
                    "is ambiguous; give a single number",
                    key,
                    value,
                )
            deg = np.linspace(lo, hi, n)
        else:
            raise GridSpecError(
                f"grid spec item {item!r}: {key}'s value must be a number or LO:HI:N (degrees)",
                key,
                value,
            )
        out[key] = np.radians(deg)
    return out


def _axis(key: str, value: Any) -> np.ndarray:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = [value]
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ParameterError(f"grid[{key!r}] must be a number or numbers (rad), got {value!r}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"grid[{key!r}] must hold real numbers (rad), got {value!r}") from None
    if a.ndim != 1:
        raise ParameterError(
            f"grid[{key!r}] must be one axis of values (rad), got an array of shape {a.shape}"
        )
    if a.size == 0 or a.size > MAX_AXIS:
        raise ParameterError(f"grid[{key!r}] must hold 1 to {MAX_AXIS} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"grid[{key!r}] must hold finite values, got {a.tolist()}")
    if np.any(np.diff(a) <= 0):
        raise ParameterError(
            f"grid[{key!r}] must be increasing without repeats (an axis of the dataset and of "
            f"the heat maps), got {a.tolist()}: sort it and drop the repeats"
        )
    return a


def grid_axes(grid: str | Mapping[str, Any], release: Sequence[float]) -> dict[str, np.ndarray]:
    """The four axes (rad) of ``grid``: a spec string in degrees (:func:`parse_grid`) or a
    dict from axis names to values in radians; axes left out take their value of
    ``release`` (psi, theta, phi, theta3)."""
    if isinstance(grid, str):
        given = parse_grid(grid)
    elif isinstance(grid, Mapping):
        for k in grid:
            if k not in AXES:
                raise ParameterError(f"unknown grid axis {k!r}; axes: {', '.join(AXES)}")
        given = {k: _axis(k, v) for k, v in grid.items()}
    else:
        raise ParameterError(
            f"grid must be a spec string (degrees) or a dict of axes (rad), got {grid!r}"
        )
    tilt = given.get("theta")
    # (Beyond a turn a value looks like degrees, which the core names as such.)
    if (
        tilt is not None
        and np.any(np.abs(tilt) >= math.pi / 2)
        and np.all(np.abs(tilt) <= math.tau)
    ):
        bad = math.degrees(float(tilt[np.argmax(np.abs(tilt))]))
        raise GridSpecError(
            f"the grid's theta reaches {bad:g} deg, which is no release tilt: theta lies within "
            "(-90, 90) deg (at +-90 deg the Euler angles are singular, and the pre-check refuses "
            "releases beyond the Euler bound, 85 deg with the default margin)",
            "theta",
            None,
        )
    return {k: given.get(k, np.array([float(release[_POSTURE[k]])])) for k in AXES}


def run_chunk(
    device: Device,
    template: Maneuver,
    axes: dict[str, np.ndarray],
    indices: np.ndarray,
    limits: Limits | None,
    options: dict[str, Any],
) -> dict[str, Any]:
    """The cells ``indices`` of an atlas (``options``: the core's keyword arguments). A
    module-level function, so that an executor can pickle a call of it."""
    return _core._atlas_cells(
        device,
        template,
        *(np.asarray(axes[k], dtype=float).tolist() for k in AXES),
        np.asarray(indices, dtype=np.int64).tolist(),
        limits,
        **options,
    )


_CELL_KEYS = (
    "status",
    "qp_solves",
    "peak_speeds",
    "peak_accels",
    "energy",
    "min_abs_d",
    "shortest_fall",
)


@dataclass(frozen=True, eq=False)
class AtlasResult(FrozenResult):
    """An atlas as numpy arrays of shape (theta, phi, psi, theta3) (``peak_speeds`` and
    ``peak_accels`` with a last axis over rotor 1, rotor 2, hinge). Axes in rad; speeds
    rad/s, accelerations rad/s^2, ``energy`` the integral of the summed squared actuator
    speeds rad^2/s, ``min_abs_d`` the least |D|/|A n| along the plan (its closest approach
    to the singular set D = 0, where the rotor speeds grow as 1/D; no unit), ``shortest_fall``
    s (NaN unless the limits refused the cell);
    ``qp_solves`` -1 where the planner ran and failed (its errors do not count QPs), 0 where
    the cell was refused without a solve."""

    theta: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    theta3: np.ndarray
    status: np.ndarray
    condition: np.ndarray
    qp_solves: np.ndarray
    peak_speeds: np.ndarray
    peak_accels: np.ndarray
    energy: np.ndarray
    min_abs_d: np.ndarray
    shortest_fall: np.ndarray
    duration: float

    @property
    def shape(self) -> tuple[int, int, int, int]:
        return (self.theta.size, self.phi.size, self.psi.size, self.theta3.size)

    def counts(self) -> dict[str, int]:
        """Cells per status name (every status, zero counts included)."""
        return {name: int(np.sum(self.status == k)) for k, name in enumerate(STATUSES)}

    def coverage(self) -> float:
        """The fraction of cells that planned."""
        return float(np.mean(self.status == 0))

    def to_dataset(self) -> Any:
        """The atlas as an ``xarray.Dataset``; ImportError naming xarray if it is missing."""
        try:
            import xarray as xr
        except ImportError as e:
            raise ImportError(
                "AtlasResult.to_dataset needs the 'xarray' package (pip install 'flatfall[atlas]')"
            ) from e
        dims = AXES
        coords = {k: (k, getattr(self, k), {"units": "rad"}) for k in AXES}
        data: dict[str, Any] = {
            "status": (
                dims,
                self.status.astype(np.int8),
                {
                    "legend": LEGEND,
                    "flag_values": np.arange(len(STATUSES), dtype=np.int8),
                    "flag_meanings": " ".join(STATUSES),
                },
            ),
            "condition": (
                dims,
                self.condition.astype(str),
                {"description": "the planner's name for what refused the cell"},
            ),
            "qp_solves": (
                dims,
                self.qp_solves,
                {"description": "QPs solved; 0 refused before any solve; -1 failed, not counted"},
            ),
            "energy": (
                dims,
                self.energy,
                {"units": "rad2 s-1", "description": "integral of the summed squared speeds"},
            ),
            "min_abs_d": (
                dims,
                self.min_abs_d,
                {"units": "1", "description": "least |D|/|A n| along the plan (D = 0: singular)"},
            ),
            "shortest_fall": (
                dims,
                self.shortest_fall,
                {"units": "s", "description": "shortest fall meeting the limits (refused cells)"},
            ),
        }
        for i, a in enumerate(ACTUATORS):
            data[f"peak_speed_{a}"] = (dims, self.peak_speeds[..., i], {"units": "rad s-1"})
            data[f"peak_accel_{a}"] = (dims, self.peak_accels[..., i], {"units": "rad s-2"})
        return xr.Dataset(data, coords=coords, attrs={"duration_s": self.duration})

    @classmethod
    def from_dataset(cls, ds: Any) -> AtlasResult:
        """The arrays of a Dataset made by :meth:`to_dataset`, also as read back from either
        NetCDF engine of :meth:`write_netcdf`."""

        def stack(prefix: str) -> np.ndarray:
            return np.stack([ds[f"{prefix}_{a}"].values for a in ACTUATORS], axis=-1)

        return cls(
            *(ds[k].values for k in AXES),
            status=ds["status"].values.astype(np.int64),
            # NetCDF 3 (scipy's engine) stores it as bytes.
            condition=np.char.decode(ds["condition"].values.astype("S")).astype(object)
            if ds["condition"].dtype.kind == "S"
            else ds["condition"].values.astype(object),
            qp_solves=ds["qp_solves"].values.astype(np.int64),
            peak_speeds=stack("peak_speed"),
            peak_accels=stack("peak_accel"),
            energy=ds["energy"].values,
            min_abs_d=ds["min_abs_d"].values,
            shortest_fall=ds["shortest_fall"].values,
            duration=float(ds.attrs["duration_s"]),
        )

    def write_csv(self, path: str | Path) -> None:
        """One row per cell: the release posture in degrees, the status code and name, the
        condition, the QP count, the peaks (rad/s, rad/s^2), energy (rad^2/s), the least
        |D|/|A n| and the shortest fall (s); numbers at full precision, NaN where not
        defined."""
        header = [
            "theta_deg",
            "phi_deg",
            "psi_deg",
            "theta3_deg",
            "status",
            "status_name",
            "condition",
            "qp_solves",
            *(f"peak_speed_{a}_rad_s" for a in ACTUATORS),
            *(f"peak_accel_{a}_rad_s2" for a in ACTUATORS),
            "energy_rad2_s",
            "min_abs_d",
            "shortest_fall_s",
        ]
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            for idx in np.ndindex(*self.shape):
                pos = [
                    float(f"{math.degrees(getattr(self, k)[i]):.12g}") for k, i in zip(AXES, idx)
                ]
                s = int(self.status[idx])
                w.writerow(
                    [
                        *pos,
                        s,
                        STATUSES[s],
                        self.condition[idx],
                        int(self.qp_solves[idx]),
                        *(repr(float(x)) for x in self.peak_speeds[idx]),
                        *(repr(float(x)) for x in self.peak_accels[idx]),
                        repr(float(self.energy[idx])),
                        repr(float(self.min_abs_d[idx])),
                        repr(float(self.shortest_fall[idx])),
                    ]
                )

    def write_netcdf(self, path: str | Path) -> str | None:
        """Write the Dataset as NetCDF with the netCDF4 engine, else scipy's; returns the
        engine used, or None (nothing written) when xarray or both engines are missing."""
        try:
            ds = self.to_dataset()
        except ImportError:
            return None
        for engine, module in (("netcdf4", "netCDF4"), ("scipy", "scipy.io")):
            try:
                __import__(module)
            except ImportError:
                continue
            if engine == "scipy":
                # NetCDF 3 has no variable-length strings: the condition as fixed-width bytes.
                ds = ds.assign(condition=ds["condition"].astype("S"))
            ds.to_netcdf(path, engine=engine)
            return engine
        return None

    def summary(self, name: str = "atlas") -> str:
        """One paragraph: the grid, the fall, the coverage and why the other cells failed,
        and the range of the figures over the planned cells."""
        n = self.status.size
        counts = self.counts()

        def axis_text(k: str) -> str:
            d = np.degrees(getattr(self, k))
            if d.size == 1:
                return f"{k} {d[0]:g} deg"
            return f"{k} {d[0]:g}..{d[-1]:g} deg ({d.size} values)"

        grid = ", ".join(axis_text(k) for k in AXES)
        planned = self.status == 0
        text = (
            f"{name}: {n} release posture{'s' if n > 1 else ''} ({grid}), "
            f"fall {self.duration:.4g} s (drop height "
            f"{0.5 * 9.81 * self.duration**2:.3g} m): {counts['planned']} planned "
            f"({100 * self.coverage():.1f} % of the grid)"
        )
        failed = [(k, c) for k, c in counts.items() if c and k != "planned"]
        if failed:
            parts = []
            for k, c in failed:
                code = STATUSES.index(k)
                conds: dict[str, int] = {}
                for x in self.condition[self.status == code]:
                    conds[str(x)] = conds.get(str(x), 0) + 1
                why = ", ".join(f"{x} {m}" for x, m in sorted(conds.items()) if x != k)
                parts.append(f"{c} {k.replace('_', ' ')}" + (f" ({why})" if why else ""))
            text += "; the others: " + "; ".join(parts)
        else:
            text += "; every cell planned"
        if planned.any():
            rotor = np.max(self.peak_speeds[planned][:, :2], axis=1)
            text += (
                f". Over the planned cells the larger rotor peak is {rotor.min():.4g} to "
                f"{rotor.max():.4g} rad/s and the energy {self.energy[planned].min():.4g} to "
                f"{self.energy[planned].max():.4g} rad^2/s; the plans come within "
                f"|D|/|A n| = {self.min_abs_d[planned].min():.3g} to "
                f"{self.min_abs_d[planned].max():.3g} of the singular set D = 0"
            )
        falls = self.shortest_fall[np.isfinite(self.shortest_fall)]
        if falls.size:
            text += (
                f"; where the limits refuse the fall, the shortest fall meeting them is "
                f"{falls.min():.4g} to {falls.max():.4g} s"
            )
        return text + "."


def _from_rows(rows: dict[str, Any], axes: dict[str, np.ndarray], duration: float) -> AtlasResult:
    shape = tuple(axes[k].size for k in AXES)
    order = np.argsort(rows["index"], kind="stable")
    if not np.array_equal(rows["index"][order], np.arange(int(np.prod(shape)))):
        raise RuntimeError("the atlas's chunks do not cover the grid once")

    def arr(key: str, width: int = 0) -> np.ndarray:
        a = np.asarray(rows[key])[order]
        return a.reshape((*shape, width) if width else shape)

    cond = np.empty(len(order), dtype=object)
    cond[:] = [rows["condition"][k] for k in order]
    return AtlasResult(
        *(axes[k] for k in AXES),
        status=arr("status"),
        condition=cond.reshape(shape),
        qp_solves=arr("qp_solves"),
        peak_speeds=arr("peak_speeds", 3),
        peak_accels=arr("peak_accels", 3),
        energy=arr("energy"),
        min_abs_d=arr("min_abs_d"),
        shortest_fall=arr("shortest_fall"),
        duration=duration,
    )


def _merge(parts: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"condition": [c for p in parts for c in p["condition"]]}
    for k in ("index", *_CELL_KEYS):
        out[k] = np.concatenate([p[k] for p in parts])
    return out


def _template(
    end: Maneuver | Sequence[float],
    duration: float | None,
    drop_height: float | None,
    release_rates: Sequence[float] | None,
) -> Maneuver:
    if duration is not None and drop_height is not None:
        raise ParameterError("give at most one of duration and drop_height")
    fall: dict[str, float] = {}
    if duration is not None:
        fall["duration"] = duration
    elif drop_height is not None:
        fall["drop_height"] = drop_height
    if isinstance(end, Maneuver):
        kw: dict[str, Any] = {
            "start": end.start,
            "end": end.end,
            "start_rates": end.start_rates if release_rates is None else release_rates,
            "end_rates": end.end_rates,
            "start_accels": end.start_accels,
            "end_accels": end.end_accels,
        }
        kw.update(fall or {"duration": end.duration})
        return Maneuver(**kw)
    if not fall:
        raise ParameterError(
            "give duration (s) or drop_height (m): the end posture alone has no fall time"
        )
    end4 = tuple(end)
    if len(end4) != 4:
        raise ParameterError(f"end must be (psi, theta, phi, theta3) (rad), got {end!r}")
    # The end checked as an end (its errors name end[i]); the cells replace the start.
    Maneuver(start=(0.0, 0.0, 0.0, 0.0), end=end4, **fall)
    return Maneuver(
        start=end4,
        end=end4,
        start_rates=(0.0, 0.0, 0.0) if release_rates is None else release_rates,
        **fall,
    )


def atlas_result(
    device: Device,
    end: Maneuver | Sequence[float],
    limits: Limits | None = None,
    *,
    grid: str | Mapping[str, Any] = "theta=-30:30:7,phi=-30:30:7",
    drop_height: float | None = None,
    duration: float | None = None,
    release_rates: Sequence[float] | None = None,
    executor: Any = None,
    chunk_size: int | None = None,
    warm_start: str = "cold",
    threads: int | None = None,
    progress: Progress | None = None,
    **planner: Any,
) -> AtlasResult:
    """:func:`atlas` as an :class:`AtlasResult` (numpy arrays), whether or not xarray is
    installed."""
    if not isinstance(device, Device):
        raise TypeError(f"device must be a flatfall.Device, got {type(device).__name__}")
    if limits is not None and not isinstance(limits, Limits):
        raise TypeError(f"limits must be a flatfall.Limits or None, got {type(limits).__name__}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable as progress(done, total), got {progress!r}")
    for k in planner:
        if k not in PLANNER_OPTIONS:
            raise TypeError(f"atlas() got an unexpected keyword argument {k!r}")
    if warm_start not in ("cold", "along_theta"):
        raise ParameterError(f"warm_start must be 'cold' or 'along_theta', got {warm_start!r}")
    template = _template(end, duration, drop_height, release_rates)
    axes = grid_axes(grid, template.start)
    shape = tuple(axes[k].size for k in AXES)
    n = math.prod(shape)
    if n > MAX_CELLS:
        raise ParameterError(
            f"the grid {' x '.join(map(str, shape))} (theta, phi, psi, theta3) has {n} cells; "
            f"an atlas has at most {MAX_CELLS}"
        )
    options: dict[str, Any] = {**planner, "warm_start": warm_start, "threads": threads_arg(threads)}
    size = DEFAULT_CHUNK if chunk_size is None else chunk_size
    if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 1:
        raise ParameterError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if warm_start == "cold":
        order = np.arange(n, dtype=np.int64)
        unit = 1
    else:
        # Whole lines of theta, each in order of theta (what the core's warm start follows).
        order = np.arange(n, dtype=np.int64).reshape(shape[0], -1).T.ravel()
        unit = shape[0]
    if executor is None:
        rows = _core._atlas_cells(
            device,
            template,
            *(axes[k].tolist() for k in AXES),
            order.tolist(),
            limits,
            progress=progress,
            **options,
        )
    else:
        watch = cluster_watch(executor)
        if not isinstance(executor, Executor) and callable(getattr(executor, "get_executor", None)):
            executor = executor.get_executor()  # a dask.distributed.Client
        if not callable(getattr(executor, "submit", None)):
            raise TypeError(
                "executor must be a concurrent.futures.Executor or a dask.distributed.Client, "
                f"got {type(executor).__name__}"
            )
        step = int(size) * unit
        futures = [
            executor.submit(run_chunk, device, template, axes, order[k : k + step], limits, options)
            for k in range(0, n, step)
        ]
        rows = _merge(gather(futures, n, progress, watch))
    return _from_rows(rows, axes, template.duration)


def atlas(
    device: Device,
    end: Maneuver | Sequence[float],
    limits: Limits | None = None,
    *,
    grid: str | Mapping[str, Any] = "theta=-30:30:7,phi=-30:30:7",
    drop_height: float | None = None,
    duration: float | None = None,
    release_rates: Sequence[float] | None = None,
    executor: Any = None,
    chunk_size: int | None = None,
    warm_start: str = "cold",
    threads: int | None = None,
    progress: Progress | None = None,
    **planner: Any,
) -> Any:
    """Plan a drop from every release posture of a grid.

    ``end``: the end posture (psi, theta, phi, theta3) (rad; landing at rest, released with
    ``release_rates``, default at rest), with ``duration`` (s) or ``drop_height`` (m:
    t = sqrt(2 h / g)); or a :class:`Maneuver` whose end posture, rates, accelerations and
    fall (unless ``duration`` or ``drop_height`` is given) every cell keeps, and whose start
    posture gives the axes left out of ``grid``. ``grid``: a spec in degrees
    (``"theta=-30:30:7,phi=-30:30:7,psi=0,theta3=30"``, see :func:`parse_grid`) or a dict
    from axis names (theta, phi, psi, theta3) to values in radians.

    Planner options (``family``, ``objective``, ``samples``, ``degree``, ``max_iterations``,
    ``regularity``, ``settings``: a :class:`flatfall.PlannerSettings`, such as
    ``PlannerSettings.survey()``) are those of :func:`flatfall.plan`: each cell's status and
    figures are those of ``flatfall.plan`` on its maneuver (``warm_start="cold"``).
    ``warm_start="along_theta"`` starts each cell from the plan of the cell before it on its line of
    theta (``flatfall.plan(..., warm_start=previous)``).

    ``executor``: a :class:`concurrent.futures.Executor` or a ``dask.distributed.Client``;
    chunks of ``chunk_size`` cells (default 8; whole lines of theta when warm-started) go to
    it as calls of :func:`run_chunk`, with the same result as locally. ``threads``: threads
    per call (default one per core). ``progress(done, total)`` is called about every 50 ms
    locally, as each chunk completes otherwise, and once at the end; Ctrl-C stops the atlas
    with ``KeyboardInterrupt``.

    Returns an ``xarray.Dataset`` (dims theta, phi, psi, theta3; ``status`` with its
    ``legend``, ``condition``, ``qp_solves``, ``peak_speed_*`` and ``peak_accel_*`` per
    actuator, ``energy``, ``shortest_fall``) when xarray is installed, else the
    :class:`AtlasResult` (whose ``to_dataset`` says that xarray is missing).
    """
    result = atlas_result(
        device,
        end,
        limits,
        grid=grid,
        drop_height=drop_height,
        duration=duration,
        release_rates=release_rates,
        executor=executor,
        chunk_size=chunk_size,
        warm_start=warm_start,
        threads=threads,
        progress=progress,
        **planner,
    )
    try:
        import xarray  # noqa: F401
    except ImportError:
        return result
    return result.to_dataset()


def cell_edges(v: np.ndarray) -> np.ndarray:
    """The edges of a heat map's cells around increasing axis values ``v`` (which may be
    unevenly spaced): halfway between neighbours and half a step beyond the ends; 1 unit
    wide for an axis of one value."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate(([2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]))


def heat_maps(result: AtlasResult, out: Path, title: str) -> list[str]:
    """Write feasible.png (status per cell), peak_rotor_speed.png (the larger rotor peak of
    planned cells), closest_to_singular.png (the least |D|/|A n| of planned cells) and
    shortest_fall.png over the two longest axes; over the other axes the figures show the
    fraction planned, the largest peak, the closest approach and the smallest fall. Returns
    the file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    sizes = [getattr(result, k).size for k in AXES]
    x_ax, y_ax = sorted(sorted(range(4), key=lambda k: -sizes[k])[:2])
    other = tuple(k for k in range(4) if k not in (x_ax, y_ax))
    x, y = (np.degrees(getattr(result, AXES[k])) for k in (x_ax, y_ax))
    single = all(sizes[k] == 1 for k in other)

    def reduce(a: np.ndarray, how: Callable[..., np.ndarray]) -> np.ndarray:
        # (x, y) after the reduction, transposed for the colour mesh's rows = y.
        with np.errstate(all="ignore"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                return how(a, axis=other).T

    xe, ye = cell_edges(x), cell_edges(y)
    names = []

    def save(fig: Any, name: str) -> None:
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)

    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    if single:
        codes = reduce(result.status.astype(float), np.max)
        colors = plt.get_cmap("tab10").colors[: len(STATUSES)]
        cmap = ListedColormap(colors)
        norm = BoundaryNorm(np.arange(len(STATUSES) + 1) - 0.5, len(STATUSES))
        im = ax.pcolormesh(xe, ye, codes, cmap=cmap, norm=norm)
        bar = fig.colorbar(im, ax=ax, ticks=range(len(STATUSES)))
        bar.ax.set_yticklabels(STATUSES)
    else:
        frac = reduce((result.status == 0).astype(float), np.mean)
        im = ax.pcolormesh(xe, ye, frac, vmin=0, vmax=1)
        fig.colorbar(im, ax=ax, label="fraction planned over " + ", ".join(AXES[k] for k in other))
    ax.set(xlabel=f"{AXES[x_ax]} (deg)", ylabel=f"{AXES[y_ax]} (deg)", title=f"{title}: feasible")
    save(fig, "feasible.png")

    rotor = np.where(result.status == 0, np.max(result.peak_speeds[..., :2], axis=-1), np.nan)
    for name, data, how, label in (
        ("peak_rotor_speed.png", rotor, np.nanmax, "larger rotor peak speed (rad/s)"),
        ("closest_to_singular.png", result.min_abs_d, np.nanmin, "least |D|/|A n| along the plan"),
        ("shortest_fall.png", result.shortest_fall, np.nanmin, "shortest fall meeting limits (s)"),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
        m = reduce(data, how)
        im = ax.pcolormesh(xe, ye, m)
        fig.colorbar(im, ax=ax, label=label)
        if not np.isfinite(m).any():
            ax.text(0.5, 0.5, "no cell has this figure", ha="center", transform=ax.transAxes)
        ax.set(xlabel=f"{AXES[x_ax]} (deg)", ylabel=f"{AXES[y_ax]} (deg)", title=title)
        save(fig, name)
    return names
