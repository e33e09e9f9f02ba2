"""Scenario files: a device, a maneuver, limits, planner options and simulation runs in TOML.

Units are part of every key name: angles in degrees (``_deg``, ``_deg_s``, ``_deg_s2``),
speed limits in ``_rad_s`` (or ``_rpm``), acceleration limits in ``_rad_s2``, torques in
``_n_m``, masses in ``_kg``, lengths in ``_m``, times in ``_s``, inertia in ``_kg_m2``.
Maneuver rates and accelerations may be left out: they default to rest.

The motors go in ``[device.actuators.rotor1]``, ``.rotor2`` and ``.hinge``: ``max_speed_rad_s``
or ``max_speed_rpm``, ``max_torque_n_m``, ``max_accel_rad_s2`` (each optional) and ``motor``
(which motor, as text). The planner applies them by default. Postures are (psi, theta, phi,
theta3); rates (theta_dot, phi_dot, theta3_dot); accelerations (theta_ddot, phi_ddot).
See ``scenarios/`` for examples.

An optional ``[montecarlo]`` table sets the dispersions of ``flatfall montecarlo``: every key
of :data:`flatfall.montecarlo.DISPERSION_KEYS`, in the units and with the checks of
:func:`flatfall.monte_carlo` (``initial_error_deg``, ``mass_rel``, ``com_m``, ``lag_s``,
``sensor_noise_deg``, and for the adaptive loop ``gyro_noise_deg_s``, ``gyro_bias_deg_s``,
``speed_resolution_rad_s``, ``hinge_resolution_deg``, ``attitude``, ``release_error_deg``),
plus ``tolerance_deg`` (landing tolerance per angle, default 0.5) and ``theta3_slack_deg``
(how far theta3 may pass its limits in a successful run, default 0). Without the table,
:data:`flatfall.montecarlo.DEFAULT_DISPERSIONS` apply.

The ``[planner]`` table takes the options of :func:`flatfall.plan` (``family``,
``objective``, ``samples``, ``degree``, ``max_iterations``, ``regularity``, ``windings``),
and ``[planner.settings]`` any field of :class:`flatfall.PlannerSettings` by its name.

A malformed file raises :class:`ScenarioError`, which names the key and its line.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flatfall._core import (
    CONTROLLERS,
    EULER_MARGIN_BOUND,
    HINGE_LIMIT_BOUND,
    MAX_SIM_SAMPLES,
    POSTURE_BOUND,
    PSI_BOUND,
    Box,
    Cylinder,
    Device,
    FlatfallError,
    Inertia,
    Limits,
    Maneuver,
    ParameterError,
    PlannerSettings,
    _planner_vocabulary,
)
from flatfall.atlas import PLANNER_OPTIONS
from flatfall.montecarlo import DISPERSION_KEYS, core_dispersions


class ScenarioError(FlatfallError, ValueError):
    """A scenario file that cannot be read: the message names the key and its line."""


@dataclass
class SimulationSpec:
    """One closed-loop run of a scenario."""

    controller: str
    initial_error: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    dt: float = 1e-3


@dataclass
class MonteCarloSpec:
    """The ``[montecarlo]`` table: dispersions in the units of their key names (the
    ``dispersions`` argument of :func:`flatfall.monte_carlo`), tolerance and theta3 slack
    in radians."""

    dispersions: dict[str, Any]
    tolerance: float = math.radians(0.5)
    theta3_slack: float = 0.0


@dataclass
class Scenario:
    """Everything a scenario file describes, in radians and SI units."""

    name: str
    device: Device
    maneuver: Maneuver
    limits: Limits
    planner: dict[str, Any] = field(default_factory=dict)
    simulations: list[SimulationSpec] = field(default_factory=list)
    source: str = ""
    montecarlo: MonteCarloSpec | None = None


_TOP = {
    "name",
    "description",
    "device",
    "maneuver",
    "limits",
    "planner",
    "simulation",
    "montecarlo",
}
_MANEUVER = {
    "duration_s",
    "drop_height_m",
    "start_deg",
    "end_deg",
    "start_rates_deg_s",
    "end_rates_deg_s",
    "start_accels_deg_s2",
    "end_accels_deg_s2",
}
# The [limits] table: the scenario key of each Limits argument.
_LIMIT_KEYS = {
    "theta3": "theta3_deg",
    "rotor_speed": "rotor_speed_rad_s",
    "rotor_accel": "rotor_accel_rad_s2",
    "hinge_speed": "hinge_speed_rad_s",
    "hinge_accel": "hinge_accel_rad_s2",
    "euler_margin": "euler_margin_deg",
    "flat_margin": "flat_margin",
}
_LIMITS = set(_LIMIT_KEYS.values())
# The [planner] table: what an atlas passes to every cell, and the sphere family's windings.
_PLANNER = {*PLANNER_OPTIONS, "windings"}
# The choices and ranges flatfall.plan accepts, from the Rust core (PlanOptions::validate
# checks them there too), so that a bad value is reported with its key and line before any
# planning.
_VOCABULARY = _planner_vocabulary()
_PLANNER_CHOICES = {k: tuple(_VOCABULARY[k]) for k in ("family", "objective", "regularity")}
_PLANNER_RANGES = {k: _VOCABULARY[k] for k in ("samples", "degree", "max_iterations", "windings")}
# flatfall.simulate: at most this many samples per run (from the core).
_MAX_SAMPLES = MAX_SIM_SAMPLES
_SIMULATION = {"controllers", "initial_error_deg", "dt_s"}
# The dispersions of flatfall.monte_carlo, then what the table adds.
_MONTECARLO = {*DISPERSION_KEYS, "tolerance_deg", "theta3_slack_deg"}
_BODY = {"shape", "mass_kg", "size_m", "length_m", "radius_m", "com_m", "inertia_kg_m2"}
# The keys of each body shape beside shape, mass_kg and com_m.
_SHAPE_KEYS = {
    "box": ("size_m",),
    "cylinder": ("length_m", "radius_m"),
    "inertia": ("inertia_kg_m2",),
}
_ACTUATOR_SLOTS = ("rotor1", "rotor2", "hinge")
_ACTUATOR = {"motor", "max_speed_rad_s", "max_speed_rpm", "max_torque_n_m", "max_accel_rad_s2"}


class _Reader:
    def __init__(self, text: str, path: str):
        self.text = text
        self.path = path

    def _line(self, pos: int) -> int:
        return self.text.count("\n", 0, pos) + 1

    def _header(self, table: str) -> re.Match[str] | None:
        parts = r"[ \t]*\.[ \t]*".join(re.escape(p) for p in table.split("."))
        return re.compile(rf"^[ \t]*\[[ \t]*{parts}[ \t]*\]", re.MULTILINE).search(self.text)

    def line_of(self, key: str) -> int | None:
        """The line of `key` ("table.sub.leaf"): the leaf's assignment inside its table, else
        the header of the table that `key` names, else the first assignment of the leaf."""
        table, _, leaf = key.rpartition(".")
        assign = re.compile(rf"^[ \t]*{re.escape(leaf)}[ \t]*=", re.MULTILINE)
        next_header = re.compile(r"^[ \t]*\[", re.MULTILINE)
        if table:
            head = self._header(table)
            if head is not None:
                stop = next_header.search(self.text, head.end())
                end = stop.start() if stop else len(self.text)
                m = assign.search(self.text, head.end(), end)
                if m is not None:
                    return self._line(m.start())
        else:
            first = next_header.search(self.text)
            m = assign.search(self.text, 0, first.start() if first else len(self.text))
            if m is not None:
                return self._line(m.start())
        head = self._header(key)
        if head is not None:
            return self._line(head.start())
        m = assign.search(self.text)
        return None if m is None else self._line(m.start())

    def error(self, key: str, message: str) -> ScenarioError:
        line = self.line_of(key)
        where = f"{self.path}, line {line}" if line else self.path
        return ScenarioError(f"{where}: key '{key}': {message}")

    def table(self, data: dict, key: str, allowed: set[str], required: bool = False) -> dict:
        leaf = key.split(".")[-1]
        if required and leaf not in data:
            raise self.error(key, f"the table [{key}] is missing")
        value = data.get(leaf, {})
        if not isinstance(value, dict):
            raise self.error(key, "must be a table")
        for k in value:
            if k not in allowed:
                hint = ""
                if k.endswith("_rad") or "_rad_" in k:
                    hint = " (angles in scenario files are in degrees: use the _deg key)"
                raise self.error(
                    f"{key}.{k}",
                    f"unknown key{hint}; allowed: {', '.join(sorted(allowed))}",
                )
        return value

    def number(self, table: dict, key: str, full: str, default: Any = None) -> Any:
        if key not in table:
            if default is None:
                raise self.error(full, "is required")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(full, f"must be a number, got {v!r}")
        if not math.isfinite(v):
            raise self.error(full, f"must be finite, got {v!r}")
        return float(v)

    def vector(self, table: dict, key: str, full: str, n: int, default: Any = None) -> list[float]:
        if key not in table:
            if default is None:
                raise self.error(full, f"is required (a list of {n} numbers)")
            return list(default)
        v = table[key]
        if not isinstance(v, list) or len(v) != n:
            raise self.error(full, f"must be a list of {n} numbers, got {v!r}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.error(full, f"must hold finite numbers, got {x!r}")
            out.append(float(x))
        return out

    def matrix(self, table: dict, key: str, full: str) -> list[list[float]]:
        v = table.get(key)
        if not (isinstance(v, list) and len(v) == 3):
            raise self.error(full, f"must be a 3x3 list of lists of numbers, got {v!r}")
        return [self.vector({key: row}, key, full, 3) for row in v]

    def integer(self, table: dict, key: str, full: str, lo: int, hi: int) -> int:
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(full, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self.error(full, f"must be in {lo}..={hi}, got {v}")
        return v


def _body(r: _Reader, data: dict, slot: str):
    key = f"device.{slot}"
    if slot not in data:
        raise r.error(key, f"the table [{key}] is missing (or give device.preset)")
    t = r.table(data, key, _BODY)
    shape = t.get("shape")
    if not isinstance(shape, str) or shape not in _SHAPE_KEYS:
        raise r.error(f"{key}.shape", f"must be 'box', 'cylinder' or 'inertia', got {shape!r}")
    for k in sorted(set(t) - {"shape", "mass_kg", "com_m", *_SHAPE_KEYS[shape]}):
        other = next(name for name, keys in _SHAPE_KEYS.items() if k in keys)
        raise r.error(
            f"{key}.{k}",
            f"is a key of a {other} body, not of this {shape} "
            f"(a {shape} takes {', '.join(_SHAPE_KEYS[shape])}): remove it or change the shape",
        )
    mass = r.number(t, "mass_kg", f"{key}.mass_kg")
    com = r.vector(t, "com_m", f"{key}.com_m", 3)
    try:
        if shape == "box":
            return Box(mass, r.vector(t, "size_m", f"{key}.size_m", 3), com)
        if shape == "cylinder":
            length = r.number(t, "length_m", f"{key}.length_m")
            radius = r.number(t, "radius_m", f"{key}.radius_m")
            return Cylinder(mass, length, radius, com)
        tensor = r.matrix(t, "inertia_kg_m2", f"{key}.inertia_kg_m2")
        return Inertia(mass, tensor, com)
    except ScenarioError:
        raise
    except (FlatfallError, TypeError, ValueError) as e:
        raise r.error(key, str(e)) from e


# Each limit of an actuator table: its key, the Device.with_actuators argument, the unit as
# written in the file, what it limits, and the factor to the argument's unit.
_ACTUATOR_LIMITS = (
    ("max_speed_rad_s", "max_speed", "rad/s", "speed", 1.0),
    ("max_speed_rpm", "max_speed", "rpm", "speed", 2.0 * math.pi / 60.0),
    ("max_torque_n_m", "max_torque", "N m", "torque", 1.0),
    ("max_accel_rad_s2", "max_accel", "rad/s^2", "acceleration", 1.0),
)


def _actuators(r: _Reader, t: dict) -> dict[str, Any]:
    """The ``[device.actuators.rotor1|rotor2|hinge]`` tables as ``Device.with_actuators``
    keyword arguments (rad/s, N m, rad/s²; None where a limit is left out). A limit that is
    not a positive number is refused here, with its key, line and value as written."""
    a = r.table(t, "device.actuators", set(_ACTUATOR_SLOTS))
    limits: dict[str, list[float | None]] = {
        "max_speed": [None] * 3,
        "max_torque": [None] * 3,
        "max_accel": [None] * 3,
    }
    for i, slot in enumerate(_ACTUATOR_SLOTS):
        if slot not in a:
            continue
        key = f"device.actuators.{slot}"
        m = r.table(a, key, _ACTUATOR)
        if "max_speed_rad_s" in m and "max_speed_rpm" in m:
            raise r.error(key, "give max_speed_rad_s or max_speed_rpm, not both")
        for leaf, arg, unit, what, factor in _ACTUATOR_LIMITS:
            if leaf not in m:
                continue
            value = r.number(m, leaf, f"{key}.{leaf}")
            if not value > 0.0:
                raise r.error(
                    f"{key}.{leaf}",
                    f"{leaf} = {m[leaf]} {unit} must be positive (the largest |{what}| the "
                    f"motor allows): give the motor's rated {what}, or leave {leaf} out for no "
                    "limit",
                )
            limits[arg][i] = value * factor
        if "motor" in m and not isinstance(m["motor"], str):
            raise r.error(
                f"{key}.motor",
                f"must be a string naming the motor, got {m['motor']!r}: put the name in "
                'quotes, as in motor = "maxon EC 45 flat"',
            )
    return {k: tuple(v) for k, v in limits.items()}


def _device(r: _Reader, data: dict) -> Device:
    t = data.get("device", {})
    if not isinstance(t, dict):
        raise r.error("device", "must be a table")
    actuators = _actuators(r, t) if "actuators" in t else None
    if "preset" in t:
        extra = set(t) - {"preset", "actuators"}
        if extra:
            raise r.error("device", f"give either preset or bodies, not both ({sorted(extra)})")
        if t["preset"] != "paper_laptop":
            raise r.error("device.preset", f"unknown preset {t['preset']!r}; known: paper_laptop")
        dev = Device.paper_laptop()
    else:
        for k in t:
            if k not in {"base", "rotor1", "rotor2", "hinge", "actuators"}:
                raise r.error(
                    f"device.{k}",
                    "unknown key; allowed: preset, base, rotor1, rotor2, hinge, actuators",
                )
        if "device" not in data:
            raise r.error(
                "device", "the table [device] is missing (give preset or the four bodies)"
            )
        bodies = {slot: _body(r, t, slot) for slot in ("base", "rotor1", "rotor2", "hinge")}
        try:
            dev = Device(**bodies)
        except (FlatfallError, TypeError, ValueError) as e:
            raise r.error("device", str(e)) from e
    if actuators is None:
        return dev
    try:
        return dev.with_actuators(**actuators)
    except (FlatfallError, TypeError, ValueError) as e:
        raise r.error("device.actuators", str(e)) from e


# The core's bounds on the angles of a scenario, in the file's degrees: psi of a posture
# within two turns, theta, phi and theta3 within one; a theta3 limit within half a turn; the
# Euler margin in [0, 90). Checked here so that the error names the key as written and its
# numbers in degrees.
_PSI_BOUND_DEG = math.degrees(PSI_BOUND)
_POSTURE_BOUND_DEG = math.degrees(POSTURE_BOUND)
_THETA3_LIMIT_BOUND_DEG = math.degrees(HINGE_LIMIT_BOUND)
_EULER_MARGIN_MAX_DEG = math.degrees(EULER_MARGIN_BOUND)
_POSTURE_NAMES = ("psi", "theta", "phi", "theta3")


def _posture_deg(r: _Reader, key: str, v: list[float]) -> list[float]:
    """A posture ``maneuver.<key>`` (deg) within the core's bounds, else the error naming
    ``<key>[i]`` in degrees."""
    leaf = key.rpartition(".")[2]
    for i, x in enumerate(v):
        bound = _PSI_BOUND_DEG if i == 0 else _POSTURE_BOUND_DEG
        if abs(x) > bound:
            turns = "two turns" if i == 0 else "a turn"
            raise r.error(
                key,
                f"{leaf}[{i}] ({_POSTURE_NAMES[i]}) = {x:g} deg lies beyond +-{bound:g} deg "
                f"({turns}): give the same angle within it ({x:g} deg is "
                f"{math.remainder(x, 360.0):g} deg modulo 360)",
            )
    return v


def _radians(v: list[float]) -> tuple[float, ...]:
    """Degrees (a scenario's ``*_deg`` values) to radians."""
    return tuple(math.radians(x) for x in v)


def _maneuver(r: _Reader, data: dict) -> Maneuver:
    t = r.table(data, "maneuver", _MANEUVER, required=True)
    if ("duration_s" in t) == ("drop_height_m" in t):
        raise r.error("maneuver", "give exactly one of duration_s and drop_height_m")
    kw: dict[str, Any] = {}
    by_time = "duration_s" in t
    fall, arg = ("duration_s", "duration") if by_time else ("drop_height_m", "drop_height")
    kw[arg] = r.number(t, fall, f"maneuver.{fall}")
    if kw[arg] <= 0:
        raise r.error(f"maneuver.{fall}", f"must be positive, got {kw[arg]!r}")
    for end in ("start", "end"):
        full = f"maneuver.{end}_deg"
        kw[end] = _radians(_posture_deg(r, full, r.vector(t, f"{end}_deg", full, 4)))
    # Rates and accelerations default to rest: a drop released from rest that lands at rest.
    kw["start_rates"] = _radians(
        r.vector(t, "start_rates_deg_s", "maneuver.start_rates_deg_s", 3, [0.0, 0.0, 0.0])
    )
    kw["end_rates"] = _radians(
        r.vector(t, "end_rates_deg_s", "maneuver.end_rates_deg_s", 3, [0.0, 0.0, 0.0])
    )
    kw["start_accels"] = _radians(
        r.vector(t, "start_accels_deg_s2", "maneuver.start_accels_deg_s2", 2, [0.0, 0.0])
    )
    kw["end_accels"] = _radians(
        r.vector(t, "end_accels_deg_s2", "maneuver.end_accels_deg_s2", 2, [0.0, 0.0])
    )
    try:
        return Maneuver(**kw)
    except (FlatfallError, TypeError, ValueError) as e:
        # Every other value is checked above: what Maneuver refuses is the fall's length.
        raise r.error(f"maneuver.{fall}", str(e)) from e


def _limits(r: _Reader, data: dict) -> Limits:
    t = r.table(data, "limits", _LIMITS)
    kw: dict[str, Any] = {}
    if "theta3_deg" in t:
        lo, hi = r.vector(t, "theta3_deg", "limits.theta3_deg", 2)
        if not lo < hi:
            raise r.error(
                "limits.theta3_deg",
                f"theta3_deg = [{lo:g}, {hi:g}] deg must be [lo, hi] with lo < hi"
                + (f": swap them, [{hi:g}, {lo:g}]" if hi < lo else ""),
            )
        for i, x in enumerate((lo, hi)):
            if abs(x) > _THETA3_LIMIT_BOUND_DEG:
                raise r.error(
                    "limits.theta3_deg",
                    f"theta3_deg[{i}] = {x:g} deg lies beyond +-{_THETA3_LIMIT_BOUND_DEG:g} deg "
                    "(the lid would pass through the base): give a limit within it",
                )
        kw["theta3"] = _radians([lo, hi])
    # Numbers; a rotor limit is one for both rotors, or a pair (rotor 1, rotor 2).
    for arg in ("rotor_speed", "rotor_accel", "hinge_speed", "hinge_accel", "flat_margin"):
        key = _LIMIT_KEYS[arg]
        if key in t:
            full = f"limits.{key}"
            if arg.startswith("rotor_") and isinstance(t[key], list):
                kw[arg] = tuple(r.vector(t, key, full, 2))
            else:
                kw[arg] = r.number(t, key, full)
    if "euler_margin_deg" in t:
        margin = r.number(t, "euler_margin_deg", "limits.euler_margin_deg")
        if not 0.0 <= margin < _EULER_MARGIN_MAX_DEG:
            raise r.error(
                "limits.euler_margin_deg",
                f"euler_margin_deg = {margin:g} deg must be in [0, {_EULER_MARGIN_MAX_DEG:g}) "
                "deg (the distance of theta from +-90 deg)",
            )
        kw["euler_margin"] = math.radians(margin)
    try:
        return Limits(**kw)
    except (FlatfallError, TypeError, ValueError) as e:
        # The key of the first value that Limits refuses on its own (else the table).
        refused = [a for a in kw if not _limit_accepted(a, kw[a])]
        where = f"limits.{_LIMIT_KEYS[refused[0]]}" if refused else "limits"
        raise r.error(where, str(e)) from e


def _limit_accepted(arg: str, value: Any) -> bool:
    try:
        Limits(**{arg: value})
    except (FlatfallError, TypeError, ValueError):
        return False
    return True


def _planner(r: _Reader, data: dict) -> dict[str, Any]:
    t = r.table(data, "planner", _PLANNER)
    out: dict[str, Any] = {}
    for k, choices in _PLANNER_CHOICES.items():
        if k in t:
            if not isinstance(t[k], str):
                raise r.error(f"planner.{k}", f"must be a string, got {t[k]!r}")
            if t[k] not in choices:
                raise r.error(f"planner.{k}", f"must be one of {', '.join(choices)}; got {t[k]!r}")
            out[k] = t[k]
    for k, (lo, hi) in _PLANNER_RANGES.items():
        if k in t:
            out[k] = r.integer(t, k, f"planner.{k}", lo, hi)
    if "settings" in t:
        out["settings"] = _settings(r, t)
    return out


def _settings(r: _Reader, planner: dict) -> PlannerSettings:
    """``[planner.settings]``: any field of :class:`flatfall.PlannerSettings` by its name
    (units as the field's documentation says); the core checks the values."""
    t = r.table(planner, "planner.settings", set(PlannerSettings.fields))
    defaults = PlannerSettings().to_dict()
    for k, v in t.items():
        kind = type(defaults[k])
        if kind is bool and not isinstance(v, bool):
            raise r.error(f"planner.settings.{k}", f"must be true or false, got {v!r}")
        if kind is int and (isinstance(v, bool) or not isinstance(v, int)):
            raise r.error(f"planner.settings.{k}", f"must be an integer, got {v!r}")
        if kind is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise r.error(f"planner.settings.{k}", f"must be a number, got {v!r}")
    try:
        return PlannerSettings(
            **{k: float(v) if type(defaults[k]) is float else v for k, v in t.items()}
        )
    except FlatfallError as e:
        field = str(e).removeprefix("settings.").split(" ", 1)[0]
        key = f"planner.settings.{field}" if field in t else "planner.settings"
        raise r.error(key, str(e)) from e


def _simulations(r: _Reader, data: dict, duration: float) -> list[SimulationSpec]:
    t = r.table(data, "simulation", _SIMULATION)
    if not t:
        return []
    controllers = t.get("controllers", ["pd", "replan"])
    if not isinstance(controllers, list) or not all(c in CONTROLLERS for c in controllers):
        raise r.error(
            "simulation.controllers",
            f"must be a list of {'/'.join(repr(c) for c in CONTROLLERS)}, got {controllers!r}",
        )
    err_deg = r.vector(t, "initial_error_deg", "simulation.initial_error_deg", 4, [0.0] * 4)
    if any(abs(e) > 180.0 for e in err_deg):
        raise r.error(
            "simulation.initial_error_deg", f"must lie within [-180, 180] deg, got {err_deg}"
        )
    dt = r.number(t, "dt_s", "simulation.dt_s", 1e-3)
    if not duration / _MAX_SAMPLES <= dt <= duration:
        raise r.error(
            "simulation.dt_s",
            f"must be in [{duration / _MAX_SAMPLES:.3g}, {duration:.6g}] s (at most "
            f"{_MAX_SAMPLES} samples over the fall of {duration:.6g} s), got {dt!r}",
        )
    return [SimulationSpec(c, _radians(err_deg), dt) for c in controllers]  # type: ignore[arg-type]


def _montecarlo(r: _Reader, data: dict) -> MonteCarloSpec | None:
    if "montecarlo" not in data:
        return None
    t = r.table(data, "montecarlo", _MONTECARLO)
    # Each dispersion checked as flatfall.monte_carlo checks it (same keys, same units).
    disp = {k: v for k, v in t.items() if k in DISPERSION_KEYS}
    for k, v in disp.items():
        try:
            core_dispersions({k: v})
        except ParameterError as e:
            raise r.error(f"montecarlo.{k}", str(e).replace(f"dispersions[{k!r}]", k)) from e
    tol = r.number(t, "tolerance_deg", "montecarlo.tolerance_deg", 0.5)
    if not 0 < tol <= 180:
        raise r.error(
            "montecarlo.tolerance_deg",
            f"must be in (0, 180] deg (an error beyond half a turn is a smaller one the other "
            f"way), got {tol}",
        )
    slack = r.number(t, "theta3_slack_deg", "montecarlo.theta3_slack_deg", 0.0)
    if not 0 <= slack <= 180:
        raise r.error(
            "montecarlo.theta3_slack_deg",
            f"must be in [0, 180] deg (wider, every lid angle is within the limits), got {slack}",
        )
    return MonteCarloSpec(disp, math.radians(tol), math.radians(slack))


def loads(text: str, path: str = "<scenario>") -> Scenario:
    """Parse a scenario from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML: {e}") from e
    r = _Reader(text, path)
    for k in data:
        if k not in _TOP:
            raise r.error(k, f"unknown key; allowed: {', '.join(sorted(_TOP))}")
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise r.error("name", f"must be a string, got {name!r}")
    device = _device(r, data)
    maneuver = _maneuver(r, data)
    return Scenario(
        name=name,
        device=device,
        maneuver=maneuver,
        limits=_limits(r, data),
        planner=_planner(r, data),
        simulations=_simulations(r, data, maneuver.duration),
        source=path,
        montecarlo=_montecarlo(r, data),
    )


def load(path: str | Path) -> Scenario:
    """Read a scenario file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(f"{p}: cannot read: {e.strerror}") from e
    except UnicodeDecodeError as e:
        raise ScenarioError(
            f"{p}: not a UTF-8 text file (byte {e.start}: {e.reason}); TOML files are UTF-8"
        ) from e
    return loads(text, str(p))
