"""Monte Carlo landing statistics: :func:`monte_carlo` runs one plan in closed loop many times
with random dispersions and reports the landing-error distribution per angle, the success rate
within a tolerance and the worst cases, each with what is needed to re-run it exactly.

The runs are done by the Rust core (``flatfall._core._monte_carlo_runs``), in parallel over the
cores with the GIL released. With an ``executor`` (any :class:`concurrent.futures.Executor`:
a ``ProcessPoolExecutor`` or ``dask.distributed.Client(...).get_executor()``, both tested)
the run indices are sent to it in batches instead; each batch is a call of the
module-level function :func:`run_batch` with the pickled device, plan and options. Run ``i``
draws its dispersions from a random stream seeded by (``seed``, ``i``) alone, so the merged
result is identical to the local one, whatever the batches, workers or thread counts.

Dispersions (a dict; units are part of the key names, a missing key means no dispersion of
that kind, ``None`` means :data:`DEFAULT_DISPERSIONS`):

``initial_error_deg``
    standard deviation of the initial posture error on (psi, theta, phi, theta3), degrees:
    a number (all four) or four numbers. Added to the plan's start posture.
``mass_rel``
    standard deviation of each body's relative mass error: the plant's body k has mass
    m_k (1 + mass_rel z), z ~ N(0, 1). Shapes keep their geometry (their inertia scales with
    the mass); an ``Inertia`` tensor is scaled by the same factor. The controller keeps the
    nominal device (parameter mismatch).
``com_m``
    standard deviation of each body's centre-of-mass offset, per axis, metres.
``lag_s``
    range (lo, hi) of the actuator servo time constants, seconds, drawn uniformly per actuator
    (rotor 1, rotor 2, hinge); a number is a fixed lag.
``sensor_noise_deg``
    standard deviation of the measurement noise on (psi, theta, phi, theta3), degrees, every
    sample: a number (all four) or four numbers.

The adaptive loop (``controller="adaptive"``) sees the sensors of a real device, with these
keys as well (the other loops ignore them):

``gyro_noise_deg_s``
    standard deviation of the gyro's white noise per axis and sample, deg/s.
``gyro_bias_deg_s``
    standard deviation of the gyro's bias per axis, deg/s, drawn per run.
``speed_resolution_rad_s``
    resolution of the actuators' speed encoders, rad/s.
``hinge_resolution_deg``
    resolution of the hinge encoder, degrees.
``attitude``
    ``"direct"`` (the attitude is measured with ``sensor_noise_deg`` and filtered with the
    gyro) or ``"gyro"`` (integrated from the gyro from the release estimate).
``release_error_deg``
    with ``attitude="gyro"``: standard deviation of the release estimate's error per angle,
    degrees, drawn per run.

``dispersions`` may also name a preset of :data:`PRESETS`: ``"default"`` (the same as
``None``) or ``"realistic"`` (1 deg initial error, 5 % mass, 2 mm centre of mass, lag 0-5 ms,
0.05 deg sensor noise; a 0.17 deg/s gyro with a 0.1 deg/s bias, 0.1 rad/s speed encoders, a
0.01 deg hinge encoder).

A mass or centre-of-mass draw that makes an invalid device (a mass <= 0, say) is rejected and
drawn again from the run's stream; the count is kept (``rejected``).
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import CancelledError, Executor, Future, as_completed
from concurrent.futures import TimeoutError as FuturesTimeout
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from flatfall import _core
from flatfall._core import Device, FlatfallWarning, ParameterError, Plan
from flatfall._frozen import FrozenResult

DEFAULT_DISPERSIONS: dict[str, Any] = {
    "initial_error_deg": 0.5,
    "mass_rel": 0.01,
    "com_m": 0.0005,
    "lag_s": (0.0, 0.0001),
    "sensor_noise_deg": 0.005,
}
"""The dispersions used when ``dispersions=None`` (those of ``scenarios/paper_reversed.toml``).
The lag range is short on purpose: the replanning loop feeds the plan's hinge rate forward
(up to 22 rad/s on Table I) and a hinge servo lag tau shifts theta3 by about tau times that
rate between replans. On Table I (100 replanning runs, seed 1, the rest as here) theta3 lands
0.03 deg off at the median with lags of 0-0.1 ms, 0.15 deg (worst 0.32) with 0-0.5 ms, and
0.59 deg (worst 1.3, 42 % within 0.5 deg) with 0-2 ms; the adaptive loop, which compensates
the lag, is the one for longer lags (``REALISTIC_DISPERSIONS``)."""

REALISTIC_DISPERSIONS: dict[str, Any] = {
    "initial_error_deg": 1.0,
    "mass_rel": 0.05,
    "com_m": 0.002,
    "lag_s": (0.0, 0.005),
    "sensor_noise_deg": 0.05,
    "gyro_noise_deg_s": math.degrees(3e-3),
    "gyro_bias_deg_s": 0.1,
    "speed_resolution_rad_s": 0.1,
    "hinge_resolution_deg": 0.01,
    "attitude": "direct",
}
"""A real drop: what the adaptive loop is built for (``dispersions="realistic"``)."""

PRESETS: dict[str, dict[str, Any]] = {
    "default": DEFAULT_DISPERSIONS,
    "realistic": REALISTIC_DISPERSIONS,
}
"""Named dispersions: ``monte_carlo(..., dispersions="realistic")`` and
``flatfall montecarlo SCENARIO --dispersions realistic``. The core holds the same presets
(``flatfall._core._dispersion_preset``); a test keeps the two equal."""

DISPERSION_KEYS: dict[str, str] = {
    "initial_error_deg": "sigma of the initial posture error (psi, theta, phi, theta3), deg",
    "mass_rel": "sigma of each body's relative mass error",
    "com_m": "sigma of each body's centre-of-mass offset per axis, m",
    "lag_s": "actuator time constant range (lo, hi), s, uniform per actuator",
    "sensor_noise_deg": "sigma of the sensor noise on (psi, theta, phi, theta3), deg",
    "gyro_noise_deg_s": "sigma of the gyro's noise per axis and sample, deg/s (adaptive)",
    "gyro_bias_deg_s": "sigma of the gyro's bias per axis, deg/s, per run (adaptive)",
    "speed_resolution_rad_s": "resolution of the speed encoders, rad/s (adaptive)",
    "hinge_resolution_deg": "resolution of the hinge encoder, deg (adaptive)",
    "attitude": "'direct' (measured, filtered) or 'gyro' (integrated) (adaptive)",
    "release_error_deg": "sigma of the release attitude estimate per angle, deg (adaptive)",
}
"""The keys of a dispersions dict and what they mean."""

ADAPTIVE_DISPERSION_KEYS = tuple(k for k, text in DISPERSION_KEYS.items() if "(adaptive)" in text)
"""The keys only the adaptive loop's sensors use."""

NEAR_SINGULAR_D = 0.05
"""A plan whose least |D|/|A n| is below this is one closed loops land less often (its note,
:func:`near_singular_note`, and the warning of :func:`monte_carlo`): on random devices and
drops from rest (README, "Devices of any layout") realistic adaptive runs landed 99.2 % of
the runs of plans that kept 0.05 or more, 96 % of those within 0.02–0.05 (a heavy-lidded
laptop at 0.041: 83–90 %) and about 8 in 10 of those within 0.02 (a phone with a heavy flip
cover at 0.0045: 28–46 % from 0.8–4 m)."""

_LANDED_BY_BAND = (
    (0.02, "about 8 in 10 on average, as few as 3 in 10 on one device"),
    (0.05, "96 % on average, as few as 83 % on one device"),
)
"""What share of realistic runs landed below each band's upper edge (README's study)."""


def near_singular_note(report: _core.PlanReport) -> str | None:
    """Why a plan that comes within :data:`NEAR_SINGULAR_D` of D = 0 (eq. 7) lands less
    often in closed loop, with its band's measured share; None for a plan that keeps more."""
    if not report.min_abs_d < NEAR_SINGULAR_D:
        return None
    share = next(text for edge, text in _LANDED_BY_BAND if report.min_abs_d < edge)
    return (
        f"the plan comes within |D|/|A n| = {report.min_abs_d:.3g} of the singular set D = 0 "
        f"(eq. 7), where the rotor speeds grow as 1/D: a closed loop on a model a few percent "
        f"off lands fewer such drops (on random devices, realistic runs this close landed "
        f"{share}, against 99 % at {NEAR_SINGULAR_D:g} or more), and its misses may be tens of "
        f"degrees. "
        f"Release and landing postures farther from D = 0 (flatfall check gives D at both "
        f"ends) leave it more room"
    )


MAX_RUNS = 10_000_000
"""Most runs one call accepts (each keeps a record of a few hundred bytes; the memory budget
may refuse fewer: see :class:`flatfall.TooLargeError`)."""

Progress = Callable[[int, int], object]
"""A progress callback: called as ``progress(done, total)`` (runs finished, runs asked)."""

DEFAULT_BATCH_SIZE = 16
"""Runs per executor batch when ``batch_size`` is not given."""

# Per-run arrays of a result, in the order of the rows (run indices).
RUN_KEYS = (
    "index",
    "success",
    "final_error",
    "theta3_range",
    "theta3_within",
    "peak_speeds",
    "t_end",
    "stopped",
    "stop_time",
    "stop_reason",
    "replans",
    "replan_failures",
    "replan_rejections",
    "initial_error",
    "mass_factor",
    "com_offset",
    "lag",
    "sensor_seed",
    "rejected",
    "gyro_bias",
    "release_error",
)

ADAPTIVE_RUN_KEYS = ("k_error", "time_constants")
"""Per-run arrays of an adaptive study only: what the identification found."""

CONTROLLERS = tuple(_core.CONTROLLERS)
"""The closed loops :func:`monte_carlo` and :func:`flatfall.simulate` run."""


@dataclass(frozen=True, eq=False)
class MonteCarloCase(FrozenResult):
    """One run of a study (one of :attr:`MonteCarloSummary.worst`): its figures, its draws
    and the arguments that re-run it (radians, SI units)."""

    index: int
    """The run's index (its random stream is seeded by the study's seed and it)."""
    success: bool
    """Whether it landed within the tolerance, θ3 within its limits, without a stop."""
    final_error: tuple[float, float, float, float]
    """Last posture minus the maneuver's end posture (ψ, θ, φ, θ3)."""
    theta3_range: tuple[float, float]
    """(min, max) of θ3."""
    theta3_within: bool
    """Whether θ3 stayed within the plan's limits (widened by the study's slack)."""
    peak_speeds: tuple[float, float, float]
    """max |speed| per actuator (rad/s)."""
    stop_reason: str | None
    """Why the run stopped early, or None."""
    draw: dict[str, Any]
    """The draws: ``initial_error``, ``mass_factor``, ``com_offset``, ``lag``,
    ``sensor_seed``, ``rejected``, ``gyro_bias``, ``release_error``."""
    simulate_kwargs: dict[str, Any]
    """``flatfall.simulate(device, plan, **simulate_kwargs)`` re-runs it exactly."""

    def to_dict(self) -> dict[str, Any]:
        """The case as a dict of its attributes."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def __repr__(self) -> str:
        return (
            f"MonteCarloCase(index={self.index}, success={self.success}, "
            f"final_error={self.final_error}, stop_reason={self.stop_reason!r})"
        )


@dataclass(frozen=True, eq=False)
class MonteCarloSummary(FrozenResult):
    """The statistics of a study (:attr:`MonteCarloResult.summary`; radians)."""

    runs: int
    """Runs made."""
    successes: int
    """Runs that succeeded."""
    success_rate: float
    """``successes / runs``."""
    within_tolerance: int
    """Runs that landed with every |landing error| <= ``tolerance``."""
    theta3_within: int
    """Runs whose θ3 stayed within the limits (widened by ``theta3_slack``)."""
    stopped: int
    """Runs that stopped on an error."""
    rejected_draws: int
    """Draws of invalid devices rejected and drawn again."""
    tolerance: float
    """The landing tolerance (rad)."""
    mean: np.ndarray
    """Mean of the signed landing error per angle over the runs that landed (a run that
    stopped in mid-fall has none), shape (4,); NaN if none landed."""
    std: np.ndarray
    """Standard deviation of the landing error per angle over the runs that landed, shape
    (4,)."""
    percentile_levels: np.ndarray
    """The percentiles of ``abs_percentiles`` (50, 90, 95, 99, 100), shape (5,)."""
    abs_percentiles: np.ndarray
    """Percentiles of |landing error| per angle over the runs that landed, shape (5, 4)."""
    worst: tuple[MonteCarloCase, ...]
    """The ``keep_worst`` worst runs (failures first, then by the largest |landing error|)."""
    controller: str
    """The closed loop flown: ``"pd"``, ``"replan"`` or ``"adaptive"``."""
    seed: int
    """The study's seed."""
    theta3_slack: float
    """The widening of the θ3 limits for success (rad)."""
    dispersions: dict[str, Any]
    """The dispersions drawn from (units in the key names)."""

    def to_dict(self) -> dict[str, Any]:
        """The summary as a dict of its attributes (the worst cases as dicts)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["worst"] = [w.to_dict() for w in self.worst]
        return out

    def __repr__(self) -> str:
        return (
            f"MonteCarloSummary(controller={self.controller!r}, runs={self.runs}, "
            f"successes={self.successes}, success_rate={self.success_rate:.4g}, "
            f"stopped={self.stopped}, worst={[w.index for w in self.worst]})"
        )


@dataclass(frozen=True, eq=False)
class MonteCarloResult(FrozenResult):
    """A Monte Carlo study (:func:`monte_carlo`): numpy arrays with one row per run, in index
    order (radians, SI units), and the :class:`MonteCarloSummary`."""

    index: np.ndarray
    """Run indices, shape (n,)."""
    success: np.ndarray
    """Whether each run succeeded, shape (n,)."""
    final_error: np.ndarray
    """Landing error (ψ, θ, φ, θ3), shape (n, 4)."""
    theta3_range: np.ndarray
    """(min, max) of θ3, shape (n, 2)."""
    theta3_within: np.ndarray
    """Whether θ3 stayed within the limits, shape (n,)."""
    peak_speeds: np.ndarray
    """max |speed| per actuator (rad/s), shape (n, 3)."""
    t_end: np.ndarray
    """Final time reached (s), shape (n,)."""
    stopped: np.ndarray
    """Whether the run stopped on an error, shape (n,)."""
    stop_time: np.ndarray
    """When it stopped (s; NaN if it did not), shape (n,)."""
    stop_reason: list[str | None]
    """Why it stopped, or None, per run."""
    replans: np.ndarray
    """Successful replans, shape (n,)."""
    replan_failures: np.ndarray
    """Failed replans, shape (n,)."""
    replan_rejections: np.ndarray
    """Replans planned but not flown, shape (n,)."""
    initial_error: np.ndarray
    """Drawn initial posture error, shape (n, 4)."""
    mass_factor: np.ndarray
    """Drawn mass factor per body, shape (n, 4)."""
    com_offset: np.ndarray
    """Drawn centre-of-mass offset per body (m), shape (n, 4, 3)."""
    lag: np.ndarray
    """Drawn actuator time constants (s), shape (n, 3)."""
    sensor_seed: np.ndarray
    """Seed of each run's sensor noise, shape (n,)."""
    rejected: np.ndarray
    """Rejected draws per run, shape (n,)."""
    gyro_bias: np.ndarray
    """Drawn gyro bias (rad/s), shape (n, 3)."""
    release_error: np.ndarray
    """Drawn release attitude error, shape (n, 3)."""
    k_error: np.ndarray | None
    """Adaptive loop: |K_identified − K| / |K| at the end, shape (n,); else None."""
    time_constants: np.ndarray | None
    """Adaptive loop: the identified actuator lags (s), shape (n, 3); else None."""
    summary: MonteCarloSummary
    """The study's statistics."""

    def to_dict(self) -> dict[str, Any]:
        """The study as a dict: the per-run arrays (``k_error`` and ``time_constants`` only
        for the adaptive loop) and ``summary`` as a dict."""
        keys = _run_keys(self.summary.controller)
        out: dict[str, Any] = {k: getattr(self, k) for k in keys}
        out["summary"] = self.summary.to_dict()
        return out

    def __repr__(self) -> str:
        s = self.summary
        return (
            f"MonteCarloResult(runs={s.runs}, controller={s.controller!r}, seed={s.seed}, "
            f"success_rate={s.success_rate:.4g}, stopped={s.stopped})"
        )


def _real(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{what} must be finite, got {v}")
    return v


def _sigma(value: Any, what: str) -> float:
    v = _real(value, what)
    if v < 0:
        raise ParameterError(f"{what} is a standard deviation and must be >= 0, got {v}")
    return v


def _sigmas4(value: Any, what: str) -> tuple[float, float, float, float]:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        s = _sigma(value, what)
        return (s, s, s, s)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ParameterError(f"{what} must be a number or 4 numbers, got {value!r}")
    items = list(value)
    if len(items) != 4:
        raise ParameterError(f"{what} must be a number or 4 numbers, got {len(items)}")
    a, b, c, d = (_sigma(x, f"{what}[{k}]") for k, x in enumerate(items))
    return (a, b, c, d)


def _lag(value: Any, what: str) -> tuple[float, float]:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        lo = hi = _real(value, what)
    else:
        if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
            raise ParameterError(f"{what} must be a number or (lo, hi), got {value!r}")
        items = list(value)
        if len(items) != 2:
            raise ParameterError(f"{what} must be (lo, hi), got {len(items)} numbers")
        lo, hi = (_real(x, f"{what}[{k}]") for k, x in enumerate(items))
    if lo < 0:
        raise ParameterError(f"{what}: time constants must be >= 0, got lo = {lo}")
    if lo > hi:
        raise ParameterError(f"{what}: the range needs lo <= hi, got lo = {lo} > hi = {hi}")
    return (lo, hi)


def resolve_dispersions(dispersions: Mapping[str, Any] | str | None) -> Mapping[str, Any]:
    """The dispersions dict ``dispersions`` stands for: itself, a preset's (by name), or the
    default for ``None``."""
    if dispersions is None:
        return DEFAULT_DISPERSIONS
    if isinstance(dispersions, str):
        if dispersions not in PRESETS:
            raise ParameterError(
                f"unknown dispersion preset {dispersions!r}; known: {', '.join(PRESETS)}"
            )
        return PRESETS[dispersions]
    return dispersions


def core_dispersions(dispersions: Mapping[str, Any] | str | None) -> dict[str, Any]:
    """Validate a dispersions dict or preset name (see the module docstring) and convert it to
    the keyword arguments of the core runner, in radians and SI units. Raises ParameterError
    naming the key and the number."""
    d = resolve_dispersions(dispersions)
    if not isinstance(d, Mapping):
        raise ParameterError(
            f"dispersions must be a dict, a preset name or None, got {type(d).__name__}"
        )
    for k in d:
        if k not in DISPERSION_KEYS:
            raise ParameterError(
                f"unknown dispersion key {k!r}; known: {', '.join(sorted(DISPERSION_KEYS))}"
            )

    def name(k: str) -> str:
        return f"dispersions[{k!r}]"

    out: dict[str, Any] = {
        "initial_error": tuple(
            math.radians(s)
            for s in _sigmas4(d.get("initial_error_deg", 0.0), name("initial_error_deg"))
        ),
        "mass_rel": _sigma(d.get("mass_rel", 0.0), name("mass_rel")),
        "com": _sigma(d.get("com_m", 0.0), name("com_m")),
        "lag": _lag(d.get("lag_s", 0.0), name("lag_s")),
        "sensor_noise": tuple(
            math.radians(s)
            for s in _sigmas4(d.get("sensor_noise_deg", 0.0), name("sensor_noise_deg"))
        ),
        "gyro_noise": math.radians(
            _sigma(d.get("gyro_noise_deg_s", 0.0), name("gyro_noise_deg_s"))
        ),
        "gyro_bias": math.radians(_sigma(d.get("gyro_bias_deg_s", 0.0), name("gyro_bias_deg_s"))),
        "speed_resolution": _sigma(
            d.get("speed_resolution_rad_s", 0.0), name("speed_resolution_rad_s")
        ),
        "hinge_resolution": math.radians(
            _sigma(d.get("hinge_resolution_deg", 0.0), name("hinge_resolution_deg"))
        ),
        "attitude": _attitude(d.get("attitude", "direct"), name("attitude")),
        "release_error": math.radians(
            _sigma(d.get("release_error_deg", 0.0), name("release_error_deg"))
        ),
    }
    return out


def _attitude(value: Any, what: str) -> str:
    if value not in ("direct", "gyro"):
        raise ParameterError(f"{what} must be 'direct' or 'gyro', got {value!r}")
    return str(value)


def run_batch(
    device: Device, plan: Plan, indices: Sequence[int] | np.ndarray, options: dict[str, Any]
) -> dict[str, Any]:
    """Run the Monte Carlo runs ``indices`` of a study (``options``: the core runner's keyword
    arguments). A module-level function, so that an executor can pickle a call of it."""
    return _core._monte_carlo_runs(device, plan, np.asarray(indices, dtype=np.int64), **options)


WATCH_S = 1.0
"""How often :func:`gather` asks its executor's cluster whether the batches can still run."""

WORKERLESS_S = 30.0
"""How long a dask cluster may have no worker (workers may join late, or restart) before a
study or an atlas on it stops with a ConnectionError instead of waiting for ever."""


def cluster_watch(executor: Any) -> Callable[[], str | None] | None:
    """For a ``dask.distributed.Client`` (or its ``get_executor()``): a check that says why
    the batches cannot run (no worker for :data:`WORKERLESS_S`), else None; None for any
    other executor (its own threads or processes run the batches)."""
    client = getattr(executor, "_client", executor)
    info = getattr(client, "scheduler_info", None)
    if not callable(info) or (isinstance(executor, Executor) and client is executor):
        return None
    since: list[float | None] = [None]

    def watch() -> str | None:
        try:
            workers = len(info()["workers"])
        except Exception as e:
            return f"the dask scheduler no longer answers ({type(e).__name__}: {e})"
        if workers:
            since[0] = None
            return None
        first = since[0] = since[0] if since[0] is not None else time.monotonic()
        if time.monotonic() - first < WORKERLESS_S:
            return None
        return (
            f"the dask cluster has had no worker for {WORKERLESS_S:g} s, so the batches left "
            "cannot run: start a worker (dask worker SCHEDULER_ADDRESS) and call again"
        )

    return watch


def gather(
    futures: list[Future],
    n: int,
    progress: Progress | None,
    watch: Callable[[], str | None] | None = None,
) -> list[dict[str, Any]]:
    """The batches' results in submission order (each a dict with an ``index`` array),
    reporting progress as they complete; on any exception (Ctrl-C, an error of a batch or of
    ``progress``) the pending batches are cancelled. ``watch`` (see :func:`cluster_watch`) is
    asked every :data:`WATCH_S` while none completes: a reason it gives is a
    ConnectionError, as is a batch that the executor cancelled (its scheduler went away).
    Also used by :mod:`flatfall.atlas`."""
    try:
        done = 0
        pending = set(futures)
        while pending:
            try:
                for f in as_completed(pending, timeout=WATCH_S):
                    pending.discard(f)
                    done += len(f.result()["index"])
                    if progress is not None:
                        progress(done, n)
            except FuturesTimeout:
                why = watch() if watch is not None else None
                if why is not None:
                    raise ConnectionError(why) from None
        return [f.result() for f in futures]
    except CancelledError:
        for f in futures:
            f.cancel()
        raise ConnectionError(
            "the executor cancelled a batch that flatfall did not: its scheduler or workers "
            "went away (a dask scheduler that stopped, say)"
        ) from None
    except BaseException:
        for f in futures:
            f.cancel()
        raise


def _within_half_turn(value: float, what: str, why: str = "") -> None:
    """A ParameterError for an angle ``what`` (rad) beyond half a turn, which looks like
    degrees (``why``: what such a value would do)."""
    if value > math.pi:
        raise ParameterError(
            f"{what} = {value!r} rad is more than half a turn and looks like degrees{why}: for "
            f"{value!r} deg pass math.radians({value!r}) = {math.radians(value):.6f} rad"
        )


def _run_keys(controller: str) -> tuple[str, ...]:
    return RUN_KEYS + (ADAPTIVE_RUN_KEYS if controller == "adaptive" else ())


def _merge(parts: list[dict[str, Any]], keys: tuple[str, ...]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in keys:
        if k == "stop_reason":
            out[k] = [r for p in parts for r in p[k]]
        else:
            out[k] = np.concatenate([p[k] for p in parts])
    return out


MAX_THREADS = 4096
"""Most threads a study or an atlas runs its cells on."""


def threads_arg(threads: Any) -> int | None:
    """``threads`` of a study or an atlas: None (one per core) or an integer in [1,
    :data:`MAX_THREADS`]."""
    return None if threads is None else _int(threads, "threads", 1, MAX_THREADS)


def _int(value: Any, what: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{what} must be an integer, got {value!r}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        bound = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ParameterError(f"{what} must be {bound}, got {v}")
    return v


def monte_carlo(
    device: Device,
    plan: Plan,
    n: int,
    *,
    dispersions: Mapping[str, Any] | str | None = None,
    controller: str = "pd",
    seed: int = 0,
    tolerance: float = math.radians(0.5),
    theta3_slack: float = 0.0,
    executor: Executor | None = None,
    batch_size: int | None = None,
    dt: float = 1e-3,
    kp: float = 400.0,
    kv: float = 40.0,
    substeps: int = 1,
    keep_worst: int = 5,
    threads: int | None = None,
    progress: Progress | None = None,
) -> MonteCarloResult:
    """Run ``plan`` in closed loop ``n`` times with random dispersions.

    ``device`` is the nominal device (the plan's and the controller's model); each run's plant
    is perturbed from it. ``controller`` is ``"pd"`` (the paper's flat-output PD,
    eq. 17-18), ``"replan"`` (PD on theta and phi with replanning from the measured state, as in
    :func:`flatfall.simulate`) or ``"adaptive"`` (replanning with the kinematics identified in
    flight, actuator lag led, theta3 fed back, from the sensors' measurements only).
    ``dispersions``: a dict or a preset name (``"default"``, ``"realistic"``), see
    :mod:`flatfall.montecarlo`.

    A run succeeds when every |landing error| <= ``tolerance`` (rad, default 0.5 deg; the
    landing error is the last posture minus the maneuver's end posture, psi wrapped to
    (-pi, pi]), theta3 stayed within the plan's theta3 limits widened by ``theta3_slack``
    (rad, default 0) at every sample, and the run did not stop on an error.

    ``executor``: any :class:`concurrent.futures.Executor`; batches of ``batch_size`` run
    indices (default 16) are submitted to it as calls of :func:`run_batch`. The result is the
    same as without one, for the same ``seed``. ``threads``: threads per batch (default one
    per core of the machine that runs it; with a process pool of one worker per core, 1
    avoids oversubscription). Each call starts its own thread pool, so fork-based process
    pools work too.

    ``progress``: called as ``progress(done, total)`` with the number of finished runs, from
    the calling thread, about every 50 ms (locally) or as each batch completes (with an
    ``executor``), and once at the end with ``done == total``; an exception it raises stops
    the study and propagates. Ctrl-C stops the study within a tenth of a second and raises
    ``KeyboardInterrupt`` (locally; with an executor, the pending batches are cancelled).
    A study whose result would not fit the memory budget raises :class:`TooLargeError`
    (with the size) before any run.

    Returns a :class:`MonteCarloResult` with one row per run (in index order): ``index``
    (n,), ``success``, ``final_error`` (n, 4) rad, ``theta3_range`` (n, 2),
    ``theta3_within``, ``peak_speeds`` (n, 3) rad/s, ``t_end``, ``stopped``, ``stop_time``
    (NaN if none), ``stop_reason`` (list of str or None), ``replans``, ``replan_failures``,
    ``replan_rejections`` (replans not flown); with ``controller="adaptive"`` also
    ``k_error`` (|K_identified - K| / |K| at the end) and ``time_constants`` (n, 3) s (the
    identified lags; None for the other loops); the draws ``initial_error`` (n, 4) rad,
    ``mass_factor`` (n, 4), ``com_offset`` (n, 4, 3) m, ``lag`` (n, 3) s, ``sensor_seed``,
    ``rejected``, ``gyro_bias`` (n, 3) rad/s, ``release_error`` (n, 3) rad; and ``summary``
    (a :class:`MonteCarloSummary`): counts (``runs``, ``successes``, ``success_rate``,
    ``within_tolerance``, ``theta3_within``, ``stopped``, ``rejected_draws``), the signed
    landing error's ``mean`` and ``std`` (4,), ``abs_percentiles`` (5, 4) of |landing error|
    (over the runs that landed) at ``percentile_levels`` (50, 90, 95, 99, 100), and
    ``worst``: the ``keep_worst`` worst runs (failures first, then by the largest |landing
    error|), each a
    :class:`MonteCarloCase` with its index, figures, draws and ``simulate_kwargs`` such
    that ``flatfall.simulate(device, plan,
    **simulate_kwargs)`` re-runs it exactly.
    """
    if not isinstance(device, Device):
        raise TypeError(f"device must be a flatfall.Device, got {type(device).__name__}")
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a flatfall.Plan, got {type(plan).__name__}")
    n = _int(n, "n (the number of runs)", 1, MAX_RUNS)
    seed = _int(seed, "seed", 0, 2**64 - 1)
    keep_worst = min(_int(keep_worst, "keep_worst", 0), n)
    substeps = _int(substeps, "substeps", 1, 1000)
    if controller not in CONTROLLERS:
        raise ParameterError(
            f"controller must be one of {', '.join(map(repr, CONTROLLERS))}, got {controller!r}"
        )
    tolerance = _real(tolerance, "tolerance")
    if tolerance <= 0:
        raise ParameterError(f"tolerance must be positive, got {tolerance}")
    # An error beyond half a turn is a smaller one the other way.
    _within_half_turn(tolerance, "tolerance")
    theta3_slack = _real(theta3_slack, "theta3_slack")
    if theta3_slack < 0:
        raise ParameterError(f"theta3_slack must be >= 0, got {theta3_slack}")
    _within_half_turn(
        theta3_slack, "theta3_slack", " (beyond it every lid angle counts as within the limits)"
    )
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be callable as progress(done, total), got {progress!r}")
    _core._monte_carlo_check_size(n)
    disp = core_dispersions(dispersions)
    # (A plan of another type is refused below, by the core.)
    note = near_singular_note(plan.report) if isinstance(plan, Plan) else None
    if note is not None:
        warnings.warn(note, FlatfallWarning, stacklevel=2)
    if isinstance(dispersions, Mapping) and controller != "adaptive":
        # A preset serves every loop; a dict that sets the adaptive loop's sensors for another
        # loop asks for what that loop does not have.
        unused = [
            k
            for k in ADAPTIVE_DISPERSION_KEYS
            if k in dispersions and dispersions[k] not in (0, 0.0, None, "direct")
        ]
        if unused:
            warnings.warn(
                f"{', '.join(unused)} {'is' if len(unused) == 1 else 'are'} for the adaptive "
                f"loop's sensors, which controller={controller!r} does not have (it measures "
                f"the posture directly, with sensor_noise_deg): the runs draw "
                f"{'it' if len(unused) == 1 else 'them'} but fly without",
                FlatfallWarning,
                stacklevel=2,
            )
    options: dict[str, Any] = {
        "controller": controller,
        "seed": seed,
        "tolerance": tolerance,
        "theta3_slack": theta3_slack,
        "dt": _real(dt, "dt"),
        "kp": _real(kp, "kp"),
        "kv": _real(kv, "kv"),
        "substeps": substeps,
        "threads": threads_arg(threads),
        **disp,
    }
    size = DEFAULT_BATCH_SIZE if batch_size is None else _int(batch_size, "batch_size", 1)
    indices = np.arange(n, dtype=np.int64)
    if executor is None:
        runs = _core._monte_carlo_runs(device, plan, indices, progress=progress, **options)
        runs = {k: runs[k] for k in _run_keys(controller)}
    else:
        if not callable(getattr(executor, "submit", None)):
            raise TypeError(
                f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}"
            )
        futures = [
            executor.submit(run_batch, device, plan, indices[k : k + size], options)
            for k in range(0, n, size)
        ]
        runs = _merge(gather(futures, n, progress, cluster_watch(executor)), _run_keys(controller))
    summary = _core._monte_carlo_summary(
        runs["index"],
        runs["final_error"],
        runs["theta3_within"],
        runs["stopped"],
        runs["success"],
        runs["rejected"],
        tolerance=tolerance,
        keep_worst=keep_worst,
    )
    for value in (*runs.values(), *summary.values()):
        if isinstance(value, np.ndarray):
            value.setflags(write=False)  # the arrays of a frozen result
    row = {int(i): k for k, i in enumerate(runs["index"])}
    summary["worst"] = tuple(_case(device, runs, row[i], options) for i in summary["worst"])
    return MonteCarloResult(
        **{k: runs.get(k) for k in RUN_KEYS + ADAPTIVE_RUN_KEYS},
        summary=MonteCarloSummary(
            **summary,
            controller=controller,
            seed=seed,
            theta3_slack=theta3_slack,
            dispersions=dict(resolve_dispersions(dispersions)),
        ),
    )


def _case(device: Device, runs: dict[str, Any], k: int, options: dict[str, Any]) -> MonteCarloCase:
    """One run of a result: its figures, its draws and the arguments that re-run it."""
    sigma = tuple(options["sensor_noise"])
    draw = {
        "initial_error": tuple(float(x) for x in runs["initial_error"][k]),
        "mass_factor": tuple(float(x) for x in runs["mass_factor"][k]),
        "com_offset": [tuple(float(x) for x in r) for r in runs["com_offset"][k]],
        "lag": tuple(float(x) for x in runs["lag"][k]),
        "sensor_seed": int(runs["sensor_seed"][k]),
        "rejected": int(runs["rejected"][k]),
        "gyro_bias": tuple(float(x) for x in runs["gyro_bias"][k]),
        "release_error": tuple(float(x) for x in runs["release_error"][k]),
    }
    adaptive = (
        {
            "gyro_noise": options["gyro_noise"],
            "gyro_bias": draw["gyro_bias"],
            "speed_resolution": options["speed_resolution"],
            "hinge_resolution": options["hinge_resolution"],
            "attitude": options["attitude"],
            "release_error": draw["release_error"],
        }
        if options["controller"] == "adaptive"
        else {}
    )
    return MonteCarloCase(
        index=int(runs["index"][k]),
        success=bool(runs["success"][k]),
        final_error=tuple(float(x) for x in runs["final_error"][k]),  # type: ignore[arg-type]
        theta3_range=tuple(float(x) for x in runs["theta3_range"][k]),  # type: ignore[arg-type]
        theta3_within=bool(runs["theta3_within"][k]),
        peak_speeds=tuple(float(x) for x in runs["peak_speeds"][k]),  # type: ignore[arg-type]
        stop_reason=runs["stop_reason"][k],
        draw=draw,
        simulate_kwargs={
            "controller": options["controller"],
            "dt": options["dt"],
            "kp": options["kp"],
            "kv": options["kv"],
            "substeps": options["substeps"],
            "initial_error": draw["initial_error"],
            "plant": _core._monte_carlo_plant(
                device, runs["mass_factor"][k], runs["com_offset"][k]
            ),
            "actuator_lag": draw["lag"],
            "sensor_noise": sigma if any(s > 0 for s in sigma) else None,
            "seed": draw["sensor_seed"],
            **adaptive,
        },
    )
