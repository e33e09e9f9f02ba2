"""The paper's figures for a planned and simulated scenario (matplotlib, PNG files).

Fig. 2: planned psi, theta, phi, theta3. Fig. 3: rotor and hinge speeds with their limits.
Figs. 4-7: closed-loop responses to initial errors, one angle each, every controller run
overlaid on the plan. A map of the singular sets over the theta-phi plane with the planned
path: the sign of D (eq. 7 fails on D = 0) and the direction of grad f13 (f13_dot = 0, the
flat-map singular set, is where the path's velocity is orthogonal to it). Monte Carlo: the
landing error per angle, one histogram per angle with every controller overlaid.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

ANGLES = ("psi", "theta", "phi", "theta3")
LABELS = (r"$\psi$", r"$\theta$", r"$\phi$", r"$\theta_3$")


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


def plan_angles(out: Path, s: dict[str, np.ndarray], title: str) -> str:
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, label in zip(ANGLES, LABELS):
        ax.plot(s["t"], np.degrees(s[name]), label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(f"Fig. 2 - planned angles ({title})")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, out / "fig2_plan_angles.png")


def plan_speeds(out: Path, s: dict[str, np.ndarray], limits, title: str) -> str:
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    names = (r"$\dot\theta_1$ (rotor 1)", r"$\dot\theta_2$ (rotor 2)", r"$\dot\theta_3$ (hinge)")
    lims = [None, None, limits.hinge_speed]
    if limits.rotor_speed is not None:
        lims[0], lims[1] = limits.rotor_speed
    for k, ax in enumerate(axes):
        ax.plot(s["t"], s["rotor_speeds"][:, k])
        if lims[k] is not None:
            for sign in (1, -1):
                ax.axhline(sign * lims[k], color="r", ls="--", lw=1)
        ax.set_ylabel(f"{names[k]}\n(rad/s)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Fig. 3 - rotor and hinge speeds ({title})")
    axes[-1].set_xlabel("t (s)")
    return _save(fig, out / "fig3_speeds.png")


def responses(out: Path, s: dict[str, np.ndarray], runs: dict[str, Any]) -> list[str]:
    files = []
    for k, (name, label) in enumerate(zip(ANGLES, LABELS)):
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(s["t"], np.degrees(s[name]), "k--", lw=1.2, label="plan")
        for ctrl, r in runs.items():
            ax.plot(r["t"], np.degrees(r["posture"][:, k]), label=ctrl)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{label} (deg)")
        ax.set_title(f"Fig. {4 + k} - response to initial errors: {label}")
        ax.grid(True, alpha=0.3)
        ax.legend()
        files.append(_save(fig, out / f"fig{4 + k}_response_{name}.png"))
    return files


def singular_map(out: Path, device, s: dict[str, np.ndarray]) -> str:
    th = np.radians(np.linspace(-85, 85, 121))
    ph = np.radians(np.linspace(-90, 90, 121))
    d = np.array([[device.D(a, b) for a in th] for b in ph])
    fig, ax = plt.subplots(figsize=(6, 5))
    ax.contourf(
        np.degrees(th),
        np.degrees(ph),
        np.sign(d),
        levels=[-1.5, 0, 1.5],
        colors=["#f4c7c3", "#c6e2c3"],
        alpha=0.8,
    )
    ax.contour(np.degrees(th), np.degrees(ph), d, levels=[0.0], colors="r", linewidths=1.5)
    # Direction of grad f13 = (c / D^2) grad D on a coarse grid.
    tq = np.radians(np.linspace(-80, 80, 15))
    pq = np.radians(np.linspace(-85, 85, 15))
    tt, pp = np.meshgrid(tq, pq)
    h = 1e-6
    gt = np.zeros_like(tt)
    gp = np.zeros_like(tt)
    for i in range(tt.shape[0]):
        for j in range(tt.shape[1]):
            a, b = tt[i, j], pp[i, j]
            try:
                gt[i, j] = (device.f(a + h, b)[2] - device.f(a - h, b)[2]) / (2 * h)
                gp[i, j] = (device.f(a, b + h)[2] - device.f(a, b - h)[2]) / (2 * h)
            except Exception:  # on D = 0 the gradient is undefined: leave the arrow out
                gt[i, j] = gp[i, j] = np.nan
    norm = np.hypot(gt, gp)
    ax.quiver(np.degrees(tt), np.degrees(pp), gt / norm, gp / norm, color="0.35", width=0.003)
    ax.plot(np.degrees(s["theta"]), np.degrees(s["phi"]), "b", lw=2, label="planned path")
    ax.plot(np.degrees(s["theta"][0]), np.degrees(s["phi"][0]), "bo", label="start")
    ax.plot(np.degrees(s["theta"][-1]), np.degrees(s["phi"][-1]), "bs", label="end")
    ax.set_xlabel(r"$\theta$ (deg)")
    ax.set_ylabel(r"$\phi$ (deg)")
    ax.set_title(
        "Singular sets: sign of D (green +, red -), D = 0 (red);\n"
        r"arrows: direction of $\nabla f_{13}$ ($\dot f_{13}$ = 0 across them)"
    )
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, out / "singular_sets.png")


def montecarlo_histogram(
    out: Path, results: dict[str, dict[str, Any]], tolerance: float, title: str
) -> str:
    """Histograms of |landing error| per angle (log-spaced bins, degrees), one panel per
    angle, the controllers' results (``flatfall.monte_carlo`` dicts) overlaid, the tolerance
    marked. Returns the file name (``montecarlo_hist.png``)."""
    errors = {c: np.abs(np.degrees(r["final_error"])) for c, r in results.items()}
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
            ok = results[c]["summary"]["successes"]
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


def write_all(
    out: Path, scenario, plan, s: dict[str, np.ndarray], runs: dict[str, Any]
) -> list[str]:
    """Write every figure for a scenario; returns the file names."""
    files = [
        plan_angles(out, s, scenario.name),
        plan_speeds(out, s, scenario.limits, scenario.name),
    ]
    if runs:
        files += responses(out, s, runs)
    files.append(singular_map(out, scenario.device, s))
    return files
