"""The paper's figures for a planned and simulated scenario (matplotlib, PNG files).

Fig. 2: planned psi, theta, phi, theta3 with the theta3 range and the Euler bound on theta.
Fig. 3: rotor and hinge speeds with their limits (or a note that none was set, and the
plausible rotor speed when a peak passes it). Figs. 4-7: closed-loop responses to initial
errors, one angle each, every controller run overlaid on the plan; the axes show the
physical range of the angle (theta3 within its limits, |theta| below 90 deg, psi and phi
within a turn) around the plan, and a run that leaves it is drawn clipped, marked where it
leaves, and named in a note. A map of where the rotors can steer (the sign of D of eq. 7
over the theta-phi plane, its zero curve, the direction in which f13 grows) with the planned
path and both ends. Monte Carlo: the landing error per angle, one histogram per angle with
every controller overlaid.

Each ``*_figure`` function returns the matplotlib Figure (the tests inspect its Axes); the
functions without the suffix save it as PNG in a directory and return the file name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from flatfall._core import Sample, Simulation
from flatfall.montecarlo import MonteCarloResult
from flatfall.speeds import rpm, speed_check

ANGLES = ("psi", "theta", "phi", "theta3")
LABELS = (r"$\psi$", r"$\theta$", r"$\phi$", r"$\theta_3$")
CONTROLLERS = {
    "pd": "pd: the paper's flat-output PD (eq. 17-18)",
    "replan": "replan: PD with replanning in flight",
}
LIMIT_STYLE = {"color": "tab:purple", "ls": "-.", "lw": 1.3}
BAND_COLOR = "#e3f1e3"
CLIP_MARK = {"marker": "X", "ms": 9, "mec": "k", "ls": "none"}


def _save(fig: Figure, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def _theta3_band(ax, limits, label: bool = True) -> None:
    lo, hi = np.degrees(limits.theta3)
    ax.axhspan(lo, hi, color=BAND_COLOR, zorder=0, label=rf"$\theta_3$ range {lo:g} to {hi:g} deg")
    ax.axhline(lo, **LIMIT_STYLE, label=r"$\theta_3$ limits" if label else None)
    ax.axhline(hi, **LIMIT_STYLE)


def plan_angles_figure(s: Sample, limits, title: str) -> Figure:
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    _theta3_band(ax, limits)
    bound = 90.0 - math.degrees(limits.euler_margin)
    if np.max(np.abs(np.degrees(s.theta))) > bound - 20.0:
        ax.axhline(bound, color="0.4", ls=":", lw=1.0, label=rf"$|\theta|$ bound {bound:g} deg")
        ax.axhline(-bound, color="0.4", ls=":", lw=1.0)
    for name, label in zip(ANGLES, LABELS):
        ax.plot(s.t, np.degrees(getattr(s, name)), label=label)
    span = np.degrees(np.concatenate([getattr(s, a) for a in ANGLES]))
    lo, hi = np.degrees(limits.theta3)
    ax.set_ylim(min(span.min(), lo) - 10, max(span.max(), hi) + 10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(f"Fig. 2 - planned posture ({title})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", ncol=2)
    return fig


def plan_angles(out: Path, s: Sample, limits, title: str) -> str:
    return _save(plan_angles_figure(s, limits, title), out / "fig2_plan_angles.png")


def plan_speeds_figure(s: Sample, limits, title: str, device=None) -> Figure:
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7), sharex=True)
    names = (r"$\dot\theta_1$ (rotor 1)", r"$\dot\theta_2$ (rotor 2)", r"$\dot\theta_3$ (hinge)")
    speeds = s.rotor_speeds
    check = speed_check(limits, np.max(np.abs(speeds), axis=0), device)
    for k, (ax, a) in enumerate(zip(axes, check.actuators)):
        ax.plot(s.t, speeds[:, k], label=f"plan (peak {a.peak:.1f} rad/s, {a.peak_rpm:,.0f} rpm)")
        if a.limit is not None:
            ax.axhline(a.limit, **LIMIT_STYLE, label=f"limit +-{a.limit:g} rad/s")
            ax.axhline(-a.limit, **LIMIT_STYLE)
        else:
            ax.text(
                0.01,
                0.04,
                "no speed limit set",
                transform=ax.transAxes,
                fontsize=8,
                color="0.3",
            )
        if a.implausible:
            p = a.plausible
            ax.axhline(
                p,
                color="tab:orange",
                ls=":",
                lw=1.2,
                label=f"plausible rotor speed {p:.0f} rad/s ({rpm(p):,.0f} rpm)",
            )
            ax.axhline(-p, color="tab:orange", ls=":", lw=1.2)
        ax.set_ylabel(f"{names[k]}\n(rad/s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"Fig. 3 - planned rotor and hinge speeds ({title})")
    axes[-1].set_xlabel("t (s)")
    return fig


def plan_speeds(out: Path, s: Sample, limits, title: str, device=None) -> str:
    return _save(plan_speeds_figure(s, limits, title, device), out / "fig3_speeds.png")


def physical_range(k: int, limits) -> tuple[float, float]:
    """The range (deg) angle k can take in a meaningful run: theta3 within its limits, theta
    within +-90 deg (eq. 1 fails at cos(theta) = 0), psi and phi within a turn."""
    if k == 3:
        lo, hi = np.degrees(limits.theta3)
        return float(lo), float(hi)
    if k == 1:
        return -90.0, 90.0
    return -360.0, 360.0


def view_range(
    plan: np.ndarray, runs: Sequence[np.ndarray], physical: tuple[float, float]
) -> tuple[float, float]:
    """The y range (deg) of a response figure: the plan and the parts of the runs within the
    physical range, padded; a run beyond it does not stretch the axes."""
    lo, hi = physical
    inside = [plan] + [np.clip(r, lo, hi) for r in runs]
    every = np.concatenate(inside)
    a, b = float(every.min()), float(every.max())
    pad = max(0.08 * (b - a), 1.0)
    return a - pad, b + pad


def responses_figure(
    k: int, s: Sample, runs: dict[str, Simulation], limits, initial_error=None
) -> Figure:
    """Fig. 4 + k: angle k of the plan and of each run (deg). A run that leaves the view
    (see :func:`view_range`) is clipped there, marked with an X where it leaves, and named
    in a note with its extreme value."""
    name, label = ANGLES[k], LABELS[k]
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    plan = np.degrees(getattr(s, name))
    series = {c: np.degrees(r.posture[:, k]) for c, r in runs.items()}
    lo, hi = view_range(plan, list(series.values()), physical_range(k, limits))
    if k == 3:
        _theta3_band(ax, limits)
        lo = min(lo, float(np.degrees(limits.theta3[0])) - 5.0)
        hi = max(hi, float(np.degrees(limits.theta3[1])) + 5.0)
    ax.plot(s.t, plan, "k--", lw=1.2, label="plan (the reference)")
    notes = []
    for c, y in series.items():
        t = runs[c].t
        (line,) = ax.plot(t, y, label=CONTROLLERS.get(c, c))
        outside = np.flatnonzero((y < lo) | (y > hi))
        if outside.size:
            i = int(outside[0])
            edge = hi if y[i] > hi else lo
            far = float(y[np.argmax(np.abs(y - 0.5 * (lo + hi)))])
            ax.plot(t[i], edge, color=line.get_color(), clip_on=False, zorder=5, **CLIP_MARK)
            notes.append(
                f"{c} leaves the range shown at t = {t[i]:.3f} s (X) and reaches "
                f"{far:,.0f} deg: clipped"
            )
        stop = runs[c].summary.stopped
        if stop is not None:
            ax.plot(t[-1], np.clip(y[-1], lo, hi), color=line.get_color(), marker="o", ms=8,
                    clip_on=False, zorder=5)  # fmt: skip
            notes.append(f"{c} stopped at t = {stop[0]:.3f} s (o): {stop[1][:60]}")
    ax.set_ylim(lo, hi)
    if notes:
        ax.text(
            0.01,
            0.98,
            "\n".join(notes),
            transform=ax.transAxes,
            va="top",
            fontsize=8,
            bbox={"boxstyle": "round", "fc": "#fff4d6", "ec": "tab:orange"},
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{label} (deg)")
    err = ""
    if initial_error is not None:
        err = " (" + ", ".join(f"{math.degrees(e):g}" for e in initial_error) + ") deg"
    ax.set_title(f"Fig. {4 + k} - {label}: closed-loop response to initial errors{err}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    return fig


def responses(
    out: Path, s: Sample, runs: dict[str, Simulation], limits, initial_error=None
) -> list[str]:
    return [
        _save(
            responses_figure(k, s, runs, limits, initial_error),
            out / f"fig{4 + k}_response_{name}.png",
        )
        for k, name in enumerate(ANGLES)
    ]


def singular_map_figure(device, maneuver, s: Sample | None = None) -> Figure:
    """Where the rotors can steer theta and phi: the sign of D(theta, phi) (eq. 7 fails on
    D = 0), the direction in which f13 grows (the flat map of eq. 14-15 fails where the
    path's velocity is orthogonal to it), the planned path if any, and both ends."""
    th = np.radians(np.linspace(-85, 85, 121))
    ph = np.radians(np.linspace(-90, 90, 121))
    d = np.array([[device.D(a, b) for a in th] for b in ph])
    fig, ax = plt.subplots(figsize=(7, 6))
    pos, neg = "#cfe3f5", "#f9d9b5"
    ax.contourf(
        np.degrees(th), np.degrees(ph), np.sign(d), levels=[-1.5, 0, 1.5], colors=[neg, pos]
    )
    ax.contour(np.degrees(th), np.degrees(ph), d, levels=[0.0], colors="k", linewidths=2.2)
    tq = np.radians(np.linspace(-80, 80, 13))
    pq = np.radians(np.linspace(-85, 85, 13))
    tt, pp = np.meshgrid(tq, pq)
    h = 1e-6
    gt = np.full_like(tt, np.nan)
    gp = np.full_like(tt, np.nan)
    for i in range(tt.shape[0]):
        for j in range(tt.shape[1]):
            a, b = tt[i, j], pp[i, j]
            try:
                gt[i, j] = (device.f(a + h, b)[2] - device.f(a - h, b)[2]) / (2 * h)
                gp[i, j] = (device.f(a, b + h)[2] - device.f(a, b - h)[2]) / (2 * h)
            except Exception:  # on D = 0 the gradient is undefined: leave the arrow out
                pass
    norm = np.hypot(gt, gp)
    ax.quiver(np.degrees(tt), np.degrees(pp), gt / norm, gp / norm, color="0.45", width=0.0025)
    ends = [(maneuver.start, "start", "tab:green", "o"), (maneuver.end, "end", "tab:red", "s")]
    if s is not None:
        ax.plot(np.degrees(s.theta), np.degrees(s.phi), color="tab:blue", lw=2.2)
    rates = {"start": maneuver.start_rates, "end": maneuver.end_rates}
    for q, what, color, marker in ends:
        x, y = math.degrees(q[1]), math.degrees(q[2])
        u, v = rates[what][0], rates[what][1]
        if math.hypot(u, v) > 0:
            k = 12.0 / math.hypot(u, v)
            ax.annotate(
                "",
                (x + k * u, y + k * v),
                xytext=(x, y),
                arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2.5},
                zorder=6,
            )
        ax.plot(x, y, marker=marker, color=color, ms=10, mec="k")
        ax.annotate(
            f"{what} ({x:.0f}, {y:.0f}) deg",
            (x, y),
            xytext=(10, -18),
            textcoords="offset points",
            fontsize=9,
            fontweight="bold",
            bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8},
        )
    handles = [
        Patch(color=pos, label="D > 0"),
        Patch(color=neg, label="D < 0"),
        Line2D([], [], color="k", lw=2.2, label="D = 0: rotors cannot steer (eq. 7)"),
        Line2D(
            [],
            [],
            color="0.45",
            marker=r"$\rightarrow$",
            ls="none",
            ms=12,
            label="direction in which f13 grows",
        ),
        Line2D(
            [],
            [],
            color="tab:green",
            marker="o",
            mec="k",
            ls="none",
            label=r"start, and its direction of ($\dot\theta$, $\dot\phi$)",
        ),
        Line2D(
            [],
            [],
            color="tab:red",
            marker="s",
            mec="k",
            ls="none",
            label=r"end, and its direction of ($\dot\theta$, $\dot\phi$)",
        ),
    ]
    if s is not None:
        handles.insert(4, Line2D([], [], color="tab:blue", lw=2.2, label="planned path"))
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel(r"$\theta$ (deg)")
    ax.set_ylabel(r"$\phi$ (deg)")
    ax.set_title(
        "Where the rotors can steer the posture\n"
        "paths keep one sign of D; those the paper's PD flies cross the arrows one way"
    )
    return fig


def singular_map(out: Path, device, maneuver, s: Sample | None = None) -> str:
    return _save(singular_map_figure(device, maneuver, s), out / "singular_sets.png")


def montecarlo_histogram(
    out: Path, results: dict[str, MonteCarloResult], tolerance: float, title: str
) -> str:
    """Histograms of |landing error| per angle (log-spaced bins, degrees), one panel per
    angle, the controllers' results (``flatfall.monte_carlo``) overlaid, the tolerance
    marked. Returns the file name (``montecarlo_hist.png``)."""
    errors = {c: np.abs(np.degrees(r.final_error)) for c, r in results.items()}
    every = np.concatenate([e.ravel() for e in errors.values()])
    floor = 1e-9
    finite = every[np.isfinite(every) & (every > floor)]
    lo = max(floor, finite.min() / 1.5) if finite.size else 1e-6
    hi = max(finite.max() * 1.5, 10 * lo) if finite.size else 1.0
    bins = np.geomspace(lo, hi, 41)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    tol = np.degrees(tolerance)
    for k, (ax, label) in enumerate(zip(axes.ravel(), LABELS)):
        for c, e in errors.items():
            n = len(e)
            ok = results[c].summary.successes
            ax.hist(
                np.clip(e[:, k], lo, hi),
                bins=bins,
                alpha=0.55,
                label=f"{c} ({ok}/{n} succeed)",
            )
        ax.axvline(tol, color="r", ls="--", lw=1.2, label=f"tolerance {tol:g} deg")
        ax.set_xscale("log")
        ax.set_xlabel(f"|landing error| of {label} (deg)")
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"Monte Carlo landing errors ({title})")
    return _save(fig, out / "montecarlo_hist.png")


def write_all(out: Path, scenario, plan, s: Sample, runs: dict[str, Simulation]) -> list[str]:
    """Write every figure for a scenario; returns the file names."""
    files = [
        plan_angles(out, s, scenario.limits, scenario.name),
        plan_speeds(out, s, scenario.limits, scenario.name, scenario.device),
    ]
    if runs:
        errors = {spec.initial_error for spec in scenario.simulations}
        initial = next(iter(errors)) if len(errors) == 1 else None
        files += responses(out, s, runs, scenario.limits, initial)
    files.append(singular_map(out, scenario.device, scenario.maneuver, s))
    return files
