"""flatfall: posture control of free-falling twin bodies by differential flatness.

The model, kinematics and flatness maps live in a Rust core (``flatfall._core``); this package
re-exports them. Radians and SI units (kg, m, s) throughout.

Main names:

- :class:`Device` -- a twin-body device (base, rotor 1, rotor 2, hinged body 3) assembled from
  :class:`Box`, :class:`Cylinder` or :class:`Inertia` bodies; ``Device.paper_laptop()`` is the
  preset of docs/theory.md section 5.
- ``Device.to_flat`` / ``Device.from_flat`` -- the flat outputs of the paper's eq. (11) and the
  inverse map of eq. (15)-(16), vectorised over rows.
- :class:`Maneuver`, :class:`Limits`, :func:`plan` -> :class:`Plan` -- constrained
  point-to-point maneuvers planned by sequential convex programming (Clarabel);
  :func:`check`, :func:`speed_limit_analysis`, :func:`min_duration`, :func:`psi_reach` (which
  ψ turns any admissible path makes); :func:`replan` from a state measured in flight,
  warm-started from the current plan's tail; :class:`PlannerSettings` -- the planner's
  tolerances and tuning (``plan(..., settings=PlannerSettings(...))``).
- Typed results (frozen, with named attributes, ``to_dict()``, equality and pickling):
  :class:`PlanReport` (``Plan.report``), :class:`Sample` (``Plan.sample``),
  :class:`CheckResult` (:func:`check`), :class:`PsiReach` (:func:`psi_reach`),
  :class:`Simulation` with its :class:`SimulationSummary` and :class:`Identification`
  (:func:`simulate`), :class:`MonteCarloResult` with its :class:`MonteCarloSummary` and
  :class:`MonteCarloCase` (:func:`monte_carlo`).
- :func:`simulate` -- the closed loop: the paper's PD (eq. 17-18), replanning, or the
  adaptive loop (in-flight identification of K, lag compensation, gyro and encoders), RK4
  plant, parameter mismatch, servo lag and saturation, sensor noise.
- :func:`monte_carlo` -- landing statistics over random dispersions (initial errors, mass
  and centre-of-mass mismatch, actuator lag, sensors), PD, replanning and adaptive, in parallel
  over the cores or through any ``concurrent.futures.Executor`` (see
  :mod:`flatfall.montecarlo`).
- :func:`atlas` -- a drop atlas: one plan per release posture of a grid (theta, phi, psi,
  theta3), with per cell a typed status, the peak speeds and accelerations, the energy and
  the shortest fall meeting the actuator limits; an ``xarray.Dataset`` (see
  :mod:`flatfall.atlas`).
- :func:`size_rotors` -- the smallest rotor radii (mass and length kept) with which a chosen
  fraction of an atlas's release postures plan within the motor limits, as a
  :class:`flatfall.sizing.SizingResult` (see :mod:`flatfall.sizing`).
- :class:`FlatfallError` and its subclasses :class:`SingularityError`,
  :class:`ParameterError` (also a ``ValueError``; also for angles that look like degrees),
  :class:`InfeasibleError`, :class:`ConvergenceError`, :class:`SimulationStoppedError` (a
  closed-loop run that stopped early) and :class:`TooLargeError` (also a ``MemoryError``: a
  result that would not fit the memory budget); :class:`FlatfallWarning` (a ``UserWarning``)
  for results to be read with care.
- :func:`animate` -- a GIF of the device falling along a plan or a closed-loop run, the
  target ghosted; :func:`animate_strip` -- a few of its frames as one PNG (see
  :mod:`flatfall.animate`; the ``plot`` extra).
- Long calls (``plan``, ``simulate``, ``monte_carlo``, ``Plan.sample`` of many times) stop
  on Ctrl-C with ``KeyboardInterrupt`` within a tenth of a second; ``monte_carlo`` takes a
  ``progress(done, total)`` callback.
"""

from flatfall._core import (
    SINGULAR_TOLERANCE,
    Box,
    CheckResult,
    ConvergenceError,
    Cylinder,
    Device,
    FlatfallError,
    FlatfallWarning,
    Identification,
    Inertia,
    InfeasibleError,
    Limits,
    Maneuver,
    ParameterError,
    Plan,
    PlannerSettings,
    PlanReport,
    PsiReach,
    Sample,
    Simulation,
    SimulationStoppedError,
    SimulationSummary,
    SingularityError,
    TooLargeError,
    __version__,
    check,
    min_duration,
    plan,
    psi_reach,
    replan,
    simulate,
    speed_limit_analysis,
)
from flatfall.animate import animate, animate_strip
from flatfall.atlas import atlas
from flatfall.montecarlo import MonteCarloCase, MonteCarloResult, MonteCarloSummary, monte_carlo
from flatfall.sizing import size_rotors

__all__ = [
    "SINGULAR_TOLERANCE",
    "Box",
    "CheckResult",
    "ConvergenceError",
    "Cylinder",
    "Device",
    "FlatfallError",
    "FlatfallWarning",
    "Identification",
    "Inertia",
    "InfeasibleError",
    "Limits",
    "Maneuver",
    "MonteCarloCase",
    "MonteCarloResult",
    "MonteCarloSummary",
    "ParameterError",
    "Plan",
    "PlanReport",
    "PlannerSettings",
    "PsiReach",
    "Sample",
    "Simulation",
    "SimulationStoppedError",
    "SimulationSummary",
    "SingularityError",
    "TooLargeError",
    "__version__",
    "animate",
    "animate_strip",
    "atlas",
    "check",
    "min_duration",
    "monte_carlo",
    "plan",
    "psi_reach",
    "replan",
    "simulate",
    "size_rotors",
    "speed_limit_analysis",
]
