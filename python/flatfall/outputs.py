"""The files ``flatfall run`` writes, with their units in every name.

``report.json`` uses the console's units: angles in degrees, speeds and rates in rad/s
(rotor speeds also in rpm), times in seconds, each key suffixed with its unit
(:data:`UNIT_SUFFIXES`); keys without a suffix are names, flags, counts or dimensionless
(:data:`REPORT_UNITS` says which). Degrees converted from radians are rounded to 12
significant digits (the rounding of the conversion itself, as in 29.999999999999996, is
dropped); everything else keeps full precision, and a zero is written 0.0, never -0.0.
``trajectory.csv`` keeps radians at full precision with the units in its header.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from flatfall._core import CheckResult, PlanReport, SimulationSummary
from flatfall.speeds import rpm

CSV_COLUMNS = (
    "source",
    "t_s",
    "psi_rad",
    "theta_rad",
    "phi_rad",
    "theta3_rad",
    "theta1_dot_rad_s",
    "theta2_dot_rad_s",
    "theta3_dot_rad_s",
)
"""The header of ``trajectory.csv``: the row's source (``plan`` or a controller), then time,
posture (psi, theta, phi, theta3) and actuator speeds (rotor 1, rotor 2, hinge)."""


UNIT_SUFFIXES = {
    "_deg": "angles",
    "_deg_s": "the maneuver's angular rates",
    "_rad_s": "speeds and rates",
    "_rpm": "rotor speeds",
    "_rad_s2": "accelerations",
    "_rad2_s": "energy",
    "_1_s": "rates of f13",
    "_s": "times",
    "_m": "lengths",
}
"""The unit suffixes of the keys of ``report.json`` and what they are used for."""

REPORT_UNITS = (
    "each key ends in its unit: "
    + ", ".join(f"{k} ({what})" for k, what in UNIT_SUFFIXES.items())
    + "; keys without one are names, flags, counts or dimensionless: _rel and _rel_std "
    "(relative to a reference size), d_over_abs_an (D/|A n|), cos_theta, f13_change, "
    "objective (the solver's scaled objective), identified_k and true_k (K = A^-1 B)"
)
"""The ``units`` line of ``report.json``."""

MARGIN_FLAT_KEYS = {"flat_inverse": "margin_f13_dot_1_s", "d_sign": "margin_d_over_abs_an"}
"""The key of ``PlanReport.margin_flat`` by the plan's regularity: the worst margin of what
the plan keeps away from 0 over what it must keep, f13_dot (1/s) for a flat-inverse plan,
D/|A n| (dimensionless) for a d_sign one."""


def sig12(x: float) -> float:
    """x rounded to 12 significant digits: the rounding noise of a unit conversion (as in
    29.999999999999996 deg) is dropped, the value is kept."""
    return float(f"{x:.12g}") if math.isfinite(x) else x


def deg(x: Any) -> Any:
    """Radians to degrees (a number or a nested sequence), rounded by :func:`sig12`."""
    if isinstance(x, (list, tuple, np.ndarray)):
        return [deg(v) for v in x]
    if x is None:
        return None
    return sig12(math.degrees(float(x)))


def _same(x: Any) -> Any:
    return x


def _rpm(x: Any) -> Any:
    return [rpm(float(v)) for v in x]


def _events(v: Any) -> list[dict[str, Any]]:
    return [{"t_s": t, "reason": why} for t, why in v]


# key -> (new key, conversion), for the plan's report, a run's summary and the pre-check.
_Rule = tuple[str, Callable[[Any], Any]]
_PLAN: dict[str, _Rule] = {
    "solve_time": ("solve_time_s", _same),
    "qp_time": ("qp_time_s", _same),
    "energy": ("energy_rad2_s", _same),
    "peak_speeds": ("peak_speeds_rad_s", _same),
    "peak_accels": ("peak_accels_rad_s2", _same),
    "theta3_range": ("theta3_range_deg", deg),
    "min_abs_d": ("min_abs_d_over_abs_an", _same),
    "min_abs_f13_dot": ("min_abs_f13_dot_1_s", _same),
    "psi_dot_ends": ("psi_dot_ends_rad_s", _same),
    "psi_ddot_ends": ("psi_ddot_ends_rad_s2", _same),
    "end_error": ("end_error_deg", deg),
    "margin_theta3": ("margin_theta3_deg", deg),
    "margin_speed": ("margin_speed_rad_s", _same),
    "margin_accel": ("margin_accel_rad_s2", _same),
}
_SUMMARY: dict[str, _Rule] = {
    "t_end": ("t_end_s", _same),
    "final_error": ("final_error_deg", deg),
    "final_flat_error": ("final_flat_error_deg", deg),
    "peak_speeds": ("peak_speeds_rad_s", _same),
    "theta3_range": ("theta3_range_deg", deg),
    "time_saturated": ("time_saturated_s", _same),
    "peak_momentum": ("peak_momentum_rel", _same),
    "peak_model_momentum": ("peak_model_momentum_rel", _same),
    "replan_times": ("replan_times_s", _same),
    "replan_solve_seconds": ("replan_solve_times_s", _same),
    "replan_failures": ("replan_failures", _events),
    "replan_rejections": ("replan_rejections", _events),
    "stopped": ("stopped", lambda v: None if v is None else {"t_s": v[0], "reason": v[1]}),
    # An adaptive run's identification.
    "k_error": ("k_error_rel", _same),
    "trusted_at": ("trusted_at_s", _same),
    "gyro_bias_estimate": ("gyro_bias_estimate_rad_s", _same),
    "gyro_bias_std": ("gyro_bias_std_rad_s", _same),
    "time_constants": ("time_constants_s", _same),
    "true_time_constants": ("true_time_constants_s", _same),
}
_CHECK: dict[str, _Rule] = {
    "d": ("d_over_abs_an", _same),
    "f13_dot": ("f13_dot_1_s", _same),
    "psi_dot": ("psi_dot_rad_s", _same),
}


def _convert(d: Mapping[str, Any], rules: dict[str, _Rule]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        name, f = rules.get(k, (k, _same))
        out[name] = f(v)
    return out


def plan_json(report: PlanReport) -> dict[str, Any]:
    """A plan's report (``Plan.report``) with unit-suffixed keys; rotor speeds also in rpm."""
    rules = {**_PLAN, "margin_flat": (MARGIN_FLAT_KEYS[report.regularity], _same)}
    out = _convert(report.to_dict(), rules)
    out["peak_speeds_rpm"] = _rpm(report.peak_speeds)
    return out


def summary_json(summary: SimulationSummary) -> dict[str, Any]:
    """A run's summary (``simulate(...).summary``) with unit-suffixed keys (an adaptive run's
    identification among them)."""
    out = _convert(summary.to_dict(), _SUMMARY)
    out["peak_speeds_rpm"] = _rpm(summary.peak_speeds)
    return out


def check_json(pre: CheckResult) -> dict[str, Any]:
    """The pre-check's figures (``flatfall.check``) with unit-suffixed keys."""
    return _convert(pre.to_dict(), _CHECK)


def jsonable(x: Any) -> Any:
    """Plain JSON types: numpy arrays and scalars to lists and numbers, non-finite floats to
    null or "inf"/"-inf", -0.0 to 0.0."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer)):
        return jsonable(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, float) and x == 0.0:
        return 0.0
    return x


def write_csv(path: Any, rows: list[tuple[str, np.ndarray]]) -> None:
    """``trajectory.csv``: for each (source, array of shape (N, 8): t, posture, speeds), its
    rows at full precision, under the header :data:`CSV_COLUMNS`."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(",".join(CSV_COLUMNS) + "\n")
        for label, data in rows:
            for row in data:
                f.write(label + "," + ",".join(f"{v:.17g}" for v in row) + "\n")
