"""Type stubs for the native module ``flatfall._core`` (Rust, PyO3).

Radians and SI units (kg, m, s) throughout. Equation numbers refer to the paper "An Approach
to Posture Control of Free-Falling Twin Bodies Using Differential Flatness".
"""

from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str
"""Version of the flatfall package."""

SINGULAR_TOLERANCE: float
"""Normalised margins (see ``Device.margins``) below this count as on a singular set."""

CONTROLLERS: list[str]
"""The closed loops of ``simulate`` and ``monte_carlo``: "pd", "replan", "adaptive"."""

MAX_SIM_SAMPLES: int
"""At most this many controller samples per closed-loop run."""
PSI_BOUND: float
"""Largest |ψ| (rad) of a boundary posture: two turns (beyond it an angle looks like degrees)."""
POSTURE_BOUND: float
"""Largest |θ|, |φ|, |θ3| (rad) of a boundary posture: one turn."""
HINGE_LIMIT_BOUND: float
"""Largest |θ3 limit| (rad): half a turn."""
EULER_MARGIN_BOUND: float
"""Euler margins (rad) lie in [0, this): a quarter turn."""

_Vec3 = Sequence[float] | npt.ArrayLike
_Mat3 = Sequence[Sequence[float]] | npt.ArrayLike
_F64Array = npt.NDArray[np.float64]

class FlatfallError(Exception):
    """Base class of every error raised by flatfall."""

class SingularityError(FlatfallError):
    """A state lies on a singular set of the model (docs/theory.md section 4).

    ``set`` names the set: ``"euler"`` (cos theta = 0, eq. 6), ``"input_transform"``
    (D(theta, phi) = 0, eq. 7) or ``"flat_map"`` (f13_dot = 0, eq. 14-15).
    """

    set: Literal["euler", "input_transform", "flat_map"]
    """Name of the singular set."""
    value: float
    """The normalised margin that fell below ``tolerance`` (may be NaN)."""
    tolerance: float
    """The threshold (``SINGULAR_TOLERANCE``)."""
    index: int | None
    """Row of a batch input where it happened; None for a single state."""

class InfeasibleError(FlatfallError):
    """No trajectory satisfies the boundary conditions and constraints. ``condition`` names
    what failed. A refusal by the pre-check carries its numbers in ``figures`` (radians, SI
    units; ``end`` is "start" or "end"): theta3_range ``end, theta3, range`` (an end outside
    the range) or ``end, theta3, rate, range`` (on an end of it, moving out); euler ``end,
    theta, bound``; boundary_speed ``end, actuator, speed, limit, rates`` (an actuator speed
    that the boundary rates fix beyond its limit); input_transform ``end, theta, phi, d,
    d_zero_phis`` (an end on D = 0) or ``d, d_zero_phis`` (the ends on opposite sides);
    flat_map ``end, rates, toward``; sign_condition ``f13_dot, f13, d, wrong, toward``;
    psi_turn ``turn, hinge_share, needed, gap, slack, theta_bound``; lambda3
    ``min_abs_f13_dot, at_rest``. The speed-limit and actuator refusals carry theirs as
    attributes (see :func:`plan`), ``figures`` None."""

    condition: str
    figures: dict[str, Any] | None

class ParameterError(FlatfallError, ValueError):
    """An invalid device parameter or input: non-positive mass or size, non-finite number,
    inertia that is not positive definite, spinning body that is not axisymmetric about its
    spin axis, wrong array shape, an angle so large that it looks like degrees. Both a
    FlatfallError and a ValueError."""

class SimulationStoppedError(FlatfallError):
    """A closed-loop run stopped before the end of the plan: it diverged, or reached or
    crossed a singular set. ``simulate(..., partial=True)`` returns the records with a
    :class:`FlatfallWarning` instead."""

    t: ClassVar[float | None]
    """Time of the stop (s)."""
    condition: ClassVar[str | None]
    """What stopped it: ``"diverged"``, ``"singular"``, ``"crossed"`` or ``"model_error"``."""
    set: ClassVar[str | None]
    """The singular set reached or crossed (``"euler"``, ``"input_transform"``,
    ``"flat_map"``), else None."""
    cause: ClassVar[str | None]
    """The core's message: the quantity and the bound it broke."""
    result: ClassVar[Simulation | None]
    """The records up to the stop: the :class:`Simulation` :func:`simulate` returns."""

class TooLargeError(FlatfallError, MemoryError):
    """A request whose result would not fit the memory budget (the smaller of 16 GB and half
    the memory available), refused before any work. Both a FlatfallError and a
    MemoryError."""

    what: ClassVar[str | None]
    """The call or argument refused (``"Plan.sample"``, ``"monte_carlo"``, or a batch
    argument such as ``"posture"``)."""
    items: ClassVar[float | None]
    """How many items (times, runs) were asked for."""
    bytes: ClassVar[float | None]
    """The estimated size of the result (bytes)."""
    limit: ClassVar[float | None]
    """The budget (bytes)."""

class FlatfallWarning(UserWarning):
    """A result to be read with care: a simulation that stopped early, returned because
    ``partial=True`` was asked."""

class Box:
    """A solid box: mass (kg), edge lengths ``size`` along x0, y0, z0 (m) and centre of mass
    ``com`` in F0 (m). Inertia about its centre diag(m(ly²+lz²), m(lx²+lz²), m(lx²+ly²))/12."""

    def __init__(self, mass: float, size: _Vec3, com: _Vec3 | None = None) -> None:
        """Raises ParameterError on a non-positive or non-finite mass or size."""
    @property
    def mass(self) -> float:
        """Mass (kg)."""
    @property
    def size(self) -> tuple[float, float, float]:
        """Edge lengths along x0, y0, z0 (m)."""
    @property
    def com(self) -> tuple[float, float, float]:
        """Centre of mass in F0 (m)."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Cylinder:
    """A solid cylinder: mass (kg), ``length`` and ``radius`` (m), centre of mass ``com`` in
    F0 (m). Its axis is the spin axis of the slot it is put in: x0 for rotor 1 and the base,
    z0 for rotor 2, y0 for the hinged body 3. Axial inertia m r²/2, transverse
    m(3r² + L²)/12."""

    def __init__(self, mass: float, length: float, radius: float, com: _Vec3 | None = None) -> None:
        """Raises ParameterError on a non-positive or non-finite mass, length or radius."""
    @property
    def mass(self) -> float:
        """Mass (kg)."""
    @property
    def length(self) -> float:
        """Length along the axis (m)."""
    @property
    def radius(self) -> float:
        """Radius (m)."""
    @property
    def com(self) -> tuple[float, float, float]:
        """Centre of mass in F0 (m)."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Inertia:
    """A body given by its mass (kg), its inertia ``tensor`` about its own centre of mass in F0
    (kg m², 3×3) and its centre of mass ``com`` in F0 (m). The tensor is checked (symmetric,
    positive definite, triangle inequality; axisymmetric about the spin axis for the spinning
    slots) when the body is assembled into a Device."""

    def __init__(self, mass: float, tensor: _Mat3, com: _Vec3 | None = None) -> None:
        """Raises ParameterError on a non-positive mass or a non-finite number."""
    @property
    def mass(self) -> float:
        """Mass (kg)."""
    @property
    def tensor(self) -> _F64Array:
        """Inertia tensor about the body's centre of mass, in F0 (kg m², shape (3, 3))."""
    @property
    def com(self) -> tuple[float, float, float]:
        """Centre of mass in F0 (m)."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

_Body = Box | Cylinder | Inertia

class _Margins(TypedDict):
    """Normalised distances from the singular sets, in [-1, 1]."""

    cos_theta: float
    d: float
    f13_dot: float
    nearest: Literal["euler", "input_transform", "flat_map"]
    nearest_margin: float

class _InputTransformDict(TypedDict):
    """The input transformation of eq. (7) with partial derivatives (index k is f1(k+1))."""

    D: float
    D_theta: float
    D_phi: float
    f: _F64Array
    f_theta: _F64Array
    f_phi: _F64Array
    f_theta_theta: _F64Array
    f_theta_phi: _F64Array
    f_phi_phi: _F64Array

class _State(TypedDict):
    """A single state returned by ``Device.from_flat`` (1-D inputs)."""

    psi: float
    theta: float
    phi: float
    theta3: float
    theta_dot: float
    phi_dot: float
    theta3_dot: float
    rotor_speeds: _F64Array

class _States(TypedDict):
    """A batch of states returned by ``Device.from_flat`` ((N, 3) inputs): (N,) arrays and an
    (N, 3) array of rotor speeds."""

    psi: _F64Array
    theta: _F64Array
    phi: _F64Array
    theta3: _F64Array
    theta_dot: _F64Array
    phi_dot: _F64Array
    theta3_dot: _F64Array
    rotor_speeds: _F64Array

class Device:
    """A twin-body device: base (body 0), rotor 1 (spins about x0), rotor 2 (about z0) and the
    hinged body 3 (about y0), with the constant matrices A and B of eq. (5).

    Immutable, comparable with ``==``, picklable.
    """

    def __init__(
        self,
        base: _Body,
        rotor1: _Body,
        rotor2: _Body,
        hinge: _Body,
        max_speed: Sequence[float | None] | None = None,
        max_torque: Sequence[float | None] | None = None,
        max_accel: Sequence[float | None] | None = None,
    ) -> None:
        """Assemble a device (eq. 3-5), optionally with actuator limits (see
        :meth:`with_actuators`). Raises ParameterError on invalid parameters (the message
        names the slot), TypeError when a body is not a Box, Cylinder or Inertia."""
    def with_kinematics(self, K: _Mat3) -> Device:
        """The same device with its kinematics replaced by K = A⁻¹B (3×3; for example the
        ``identified_k`` of an adaptive run's summary): only K enters the kinematics (H = 0 in
        eq. 5 gives ω0 = −K θ̇r). A stays and B = A K; bodies, mass and actuator limits stay.
        Pickles with its K. ParameterError when K is not finite or singular."""
    def with_actuators(
        self,
        *,
        max_speed: Sequence[float | None] | None = None,
        max_torque: Sequence[float | None] | None = None,
        max_accel: Sequence[float | None] | None = None,
    ) -> Device:
        """The same device with actuator limits per (rotor 1, rotor 2, hinge), None for no
        limit: maximum speed (rad/s), motor torque (N m), acceleration (rad/s²). The planner
        applies them (acceleration: the tighter of torque / J and the direct limit)."""
    @property
    def max_speed(self) -> list[float | None]:
        """Maximum |speed| per actuator (rad/s), None where unlimited."""
    @property
    def max_torque(self) -> list[float | None]:
        """Maximum |motor torque| per actuator (N m), None where unlimited."""
    @property
    def max_accel(self) -> list[float | None]:
        """Maximum |acceleration| per actuator given directly (rad/s²), None where not."""
    @property
    def accel_limits(self) -> list[float | None]:
        """The acceleration limit the planner applies per actuator (rad/s²)."""
    @classmethod
    def paper_laptop(cls) -> Device:
        """The paper's laptop with the body positions of docs/theory.md section 5."""
    @property
    def base(self) -> _Body:
        """The base (body 0) as given."""
    @property
    def rotor1(self) -> _Body:
        """Rotor 1 (spins about x0)."""
    @property
    def rotor2(self) -> _Body:
        """Rotor 2 (spins about z0)."""
    @property
    def hinge(self) -> _Body:
        """The hinged secondary body 3 (turns about y0)."""
    @property
    def A(self) -> _F64Array:
        """A of eq. (5): locked inertia about the system centre of mass, in F0 (kg m², (3, 3))."""
    @property
    def B(self) -> _F64Array:
        """B of eq. (5): columns J1 x0, J2 z0, J3 y0 (kg m², (3, 3))."""
    @property
    def K(self) -> _F64Array:
        """K = A⁻¹B ((3, 3)): ω0 = −K θ̇r (eq. 5-6); the adaptive loop identifies it."""
    @property
    def J(self) -> _F64Array:
        """Axial inertias (J1, J2, J3) of rotor 1, rotor 2 and body 3 (kg m², (3,))."""
    @property
    def n(self) -> _F64Array:
        """n = unit(b1 × b2): rotors 1 and 2 carry no momentum along n ((3,))."""
    @property
    def mass(self) -> float:
        """Total mass (kg)."""
    @property
    def centre_of_mass(self) -> _F64Array:
        """System centre of mass C* in F0 (m, (3,))."""
    def fbar(self, theta: float, phi: float) -> _F64Array:
        """f̄(θ, φ) = −M⁻¹ A⁻¹ B of eq. (6), shape (3, 3): (ψ̇, θ̇, φ̇) = f̄ θ̇r.

        Raises SingularityError (set "euler") on cos θ = 0."""
    def f(self, theta: float, phi: float) -> tuple[float, float, float]:
        """(f11, f12, f13) of eq. (7): ψ̇ = f11 θ̇ + f12 φ̇ + f13 θ̇3.

        Raises SingularityError on cos θ = 0 ("euler") or D = 0 ("input_transform")."""
    def input_transform(self, theta: float, phi: float) -> _InputTransformDict:
        """f11..f13 and D with partial derivatives up to second order at (θ, φ)."""
    def D(self, theta: float, phi: float) -> float:
        """D(θ, φ) = a1 cθ cφ − a2 cθ sφ + a3 sθ, a = A n (kg m²); D = 0 is the
        input-transformation singular set."""
    def brackets(self, theta: float, phi: float) -> tuple[float, float, float]:
        """First components of the Lie brackets of eq. (8)-(9):
        ([X1, X2], [X1, X3], [X2, X3]) = (∂f12/∂θ − ∂f11/∂φ, ∂f13/∂θ, ∂f13/∂φ)."""
    def margins(self, theta: float, phi: float, theta_dot: float, phi_dot: float) -> _Margins:
        """Normalised margins from the three singular sets at a state, and the nearest set."""
    def rotor_speeds(self, theta: float, phi: float, rates: _Vec3) -> _F64Array:
        """Rotor speeds (θ̇1, θ̇2, θ̇3) (rad/s, (3,)) giving rates = (θ̇, φ̇, θ̇3) at (θ, φ)
        with H = A ω0 + B θ̇r = 0."""
    def posture_rates(self, theta: float, phi: float, rotor_speeds: _Vec3) -> _F64Array:
        """(ψ̇, θ̇, φ̇, θ̇3) (rad/s, (4,)) produced by the rotor speeds through eq. (6)."""
    def momentum(self, omega0: _Vec3, rotor_speeds: _Vec3) -> _F64Array:
        """H = A ω0 + B θ̇r (kg m²/s, (3,)) for the base angular velocity ω0 in F0."""
    def decoupling(
        self, theta: float, phi: float, theta3: float, theta_dot: float, phi_dot: float
    ) -> tuple[float, float, float, float]:
        """(λ1, λ2, λ3, λ4) of eq. (14): ÿ3 = λ1 θ̈ + λ2 φ̈ + λ3 θ̇3 + λ4."""
    def to_flat(
        self, posture: npt.ArrayLike, rates: npt.ArrayLike, accels: npt.ArrayLike
    ) -> tuple[_F64Array, _F64Array, _F64Array]:
        """Forward flat map (eq. 11, 13, 14): posture (ψ, θ, φ, θ3), rates (θ̇, φ̇, θ̇3) and
        accelerations (θ̈, φ̈) to ``(y, yd, ydd)`` with y = (θ, φ, ψ − f13 θ3).

        Shapes (4,), (3,), (2,) give (3,) outputs; (N, 4), (N, 3), (N, 2) give (N, 3).
        Raises SingularityError on a singular set, ParameterError on a wrong shape or a
        non-finite value, TypeError on a non-numeric dtype."""
    def from_flat(
        self, y: npt.ArrayLike, yd: npt.ArrayLike, ydd: npt.ArrayLike
    ) -> _State | _States:
        """Inverse flat map (eq. 15-16): dict with ``psi``, ``theta``, ``phi``, ``theta3``,
        ``theta_dot``, ``phi_dot``, ``theta3_dot`` and ``rotor_speeds``.

        Shape (3,) inputs give floats and a (3,) array; (N, 3) inputs give (N,) arrays and an
        (N, 3) array. Raises like ``to_flat``."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class ConvergenceError(FlatfallError):
    """The planner stopped without a verified trajectory. ``constraint`` names the constraint
    that its last iterate violates most ("theta3", "euler", "flat_margin", "flat_sign",
    "rotor1_speed", "rotor2_speed" or "hinge_speed"; None when none is violated), and the
    message gives its time, value and bound. ``attempts``: what the planner tried after the
    stop, in order, as (name, what it found): "richer_degree", "psi_bound", "sphere",
    "sphere_not_tried", "speed_analysis", "relaxed_margin" or "d_sign"."""

    condition: str
    iterations: int
    violation: float
    psi_error: float
    constraint: str | None
    attempts: tuple[tuple[str, str], ...]

class Maneuver:
    """A point-to-point maneuver (paper Sec. II-C, Table I): postures (ψ, θ, φ, θ3) (rad),
    rates (θ̇, φ̇, θ̇3) (rad/s) and accelerations (θ̈, φ̈) (rad/s²) at both ends, over
    ``duration`` seconds or the fall from ``drop_height`` metres (t_f = √(2h/g)). Rates and
    accelerations default to rest (zero).

    Raises ParameterError unless the duration is in [1e-3, 1e4] s, every value is finite,
    ψ is within ±4π (two turns, ``PSI_BOUND``) and θ, φ, θ3 within ±2π (one turn,
    ``POSTURE_BOUND``) at both ends: beyond them an angle looks like degrees."""

    def __init__(
        self,
        *,
        start: Sequence[float],
        end: Sequence[float],
        start_rates: Sequence[float] | None = None,
        end_rates: Sequence[float] | None = None,
        duration: float | None = None,
        start_accels: Sequence[float] | None = None,
        end_accels: Sequence[float] | None = None,
        drop_height: float | None = None,
    ) -> None: ...
    @classmethod
    def paper_reversed(cls) -> Maneuver:
        """Table I with the rates reversed (toward the target): it plans."""
    @classmethod
    def paper_as_printed(cls) -> Maneuver:
        """Table I as printed: it breaks the sign condition (no plan the paper's PD flies)."""
    @property
    def duration(self) -> float:
        """Fall time (s)."""
    @property
    def drop_height(self) -> float:
        """Drop height of the centre of mass for this duration (m)."""
    @property
    def start(self) -> tuple[float, float, float, float]:
        """(ψ, θ, φ, θ3) at t0 (rad)."""
    @property
    def end(self) -> tuple[float, float, float, float]:
        """(ψ, θ, φ, θ3) at tf (rad)."""
    @property
    def start_rates(self) -> tuple[float, float, float]:
        """(θ̇, φ̇, θ̇3) at t0 (rad/s)."""
    @property
    def end_rates(self) -> tuple[float, float, float]:
        """(θ̇, φ̇, θ̇3) at tf (rad/s)."""
    @property
    def start_accels(self) -> tuple[float, float]:
        """(θ̈, φ̈) at t0 (rad/s²)."""
    @property
    def end_accels(self) -> tuple[float, float]:
        """(θ̈, φ̈) at tf (rad/s²)."""
    def time_scaled(self, duration: float) -> Maneuver:
        """The same maneuver over ``duration`` with rates and accelerations time-scaled
        (exact for this driftless system)."""
    def with_duration(self, duration: float) -> Maneuver:
        """The same boundary data over another duration."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Limits:
    """Limits on a trajectory: θ3 range (rad, default (0, π/2)), |speed| limits (rad/s) for
    the rotors (one number, or a pair whose entries may be None) and the hinge, the distance
    of θ from ±π/2 (rad, default 5°) and the required |ḟ13| as a fraction (default 0.25, at
    least 0.001) of its smaller end value at the ends (but never more than of the mean) and
    of the mean rate |Δf13|/T in the middle."""

    def __init__(
        self,
        theta3: Sequence[float] | None = None,
        rotor_speed: float | Sequence[float | None] | None = None,
        hinge_speed: float | None = None,
        euler_margin: float | None = None,
        flat_margin: float | None = None,
        rotor_accel: float | Sequence[float | None] | None = None,
        hinge_accel: float | None = None,
    ) -> None: ...
    @property
    def theta3(self) -> tuple[float, float]:
        """θ3 range (rad)."""
    @property
    def rotor_speed(self) -> tuple[float | None, float | None] | None:
        """|θ̇1|, |θ̇2| limits (rad/s), None where a rotor has none; None when neither has."""
    @property
    def hinge_speed(self) -> float | None:
        """|θ̇3| limit (rad/s) or None."""
    @property
    def rotor_accel(self) -> tuple[float | None, float | None] | None:
        """|θ̈1|, |θ̈2| limits (rad/s²), None where a rotor has none; None when neither has."""
    @property
    def hinge_accel(self) -> float | None:
        """|θ̈3| limit (rad/s²) or None."""
    @property
    def euler_margin(self) -> float:
        """Required distance of θ from ±π/2 (rad)."""
    @property
    def flat_margin(self) -> float:
        """Required |ḟ13| as a fraction of its reference values, in [0.001, 1)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class PlannerSettings:
    """The planner's tuning: tolerances, trust region, penalties, back-offs, row selection,
    quadrature and the fallback strategy's knobs. Every keyword defaults to the value the
    planner is tuned and verified with; ``plan(..., settings=PlannerSettings(...))`` uses
    them, replans keep them, and a pickled plan carries them. Changing one changes the plans.
    ParameterError names a field out of its range (``settings.<field> must be ...``)."""

    fields: ClassVar[tuple[str, ...]]
    def __init__(
        self,
        *,
        feas_tol: float = 1e-08,
        psi_tol: float = 1e-09,
        psi_accept: float = 1e-05,
        psi_off: float = 0.01,
        psi_quadrature_tol: float = 0.0001,
        backoff: float = 0.001,
        flat_backoff: float = 0.1,
        cap_fraction: float = 0.9,
        cap_floor: float = 0.001,
        opt_tol: float = 1e-08,
        stall_tol: float = 1e-06,
        stall_iterations: int = 5,
        loose_stall_iterations: int = 20,
        rho0: float = 1.0,
        replan_rho0: float = 0.05,
        rho_max: float = 8.0,
        rho_min: float = 1e-12,
        min_replan_samples: int = 24,
        replan_sample_fraction: float = 0.5,
        replan_feas_fraction: float = 0.5,
        project_psi: float = 0.01,
        qp_tol_fraction: float = 0.01,
        qp_tol_max: float = 1e-05,
        qp_tol_min: float = 1e-07,
        replan_qp_tol: float = 0.001,
        mu0: float = 100.0,
        mu_max: float = 10000000000.0,
        peak_energy_weight: float = 0.001,
        active_band: float = 0.05,
        active_dual: float = 1e-06,
        refinements: int = 6,
        quad_panels: int = 16,
        accel_step: float = 0.0001,
        cluster_half_width: float = 0.0075,
        cluster_spacing: float = 0.0025,
        flat_margin_relax: float = 5.0,
        d_keep: float = 0.75,
        sphere_windings: int = 2,
        rate_floor_reg: float = 1e-09,
        trace: bool = False,
    ) -> None: ...
    @property
    def feas_tol(self) -> float:
        """Violation of the normalised constraints at the samples below which an iterate is
        feasible."""
    @property
    def psi_tol(self) -> float:
        """|ψ(tf) − ψf| (rad) below which an iterate lands on target."""
    @property
    def psi_accept(self) -> float:
        """|ψ(tf) − ψf| (rad) accepted from an iterate that stalls or reaches the iteration limit
        while feasible, and the landing a replan in flight stops at."""
    @property
    def psi_off(self) -> float:
        """|ψ(tf) − ψf| (rad) of a failed plan beyond which the turn itself is in question: the
        error says so and the geometric bound (``psi_reach``) is consulted before other families are
        tried."""
    @property
    def psi_quadrature_tol(self) -> float:
        """Largest difference (rad) between the plan's ψ(tf) and a second quadrature rule's that a
        plan may have."""
    @property
    def backoff(self) -> float:
        """Back-off of the θ3, speed and acceleration bounds and of the Euler bound on |θ| at the
        samples, as a fraction of the range or limit, so that the trajectory between the samples
        stays inside the true bounds checked by the dense verification (θ3's is taken away
        beside an end that lies within it)."""
    @property
    def flat_backoff(self) -> float:
        """The same for the ḟ13 (or D) margin, as a fraction of the required value."""
    @property
    def cap_fraction(self) -> float:
        """A replan's ḟ13 requirement is capped at this fraction of what its predecessor has at the
        same time (net of the back-off), so that the exact tail stays feasible."""
    @property
    def cap_floor(self) -> float:
        """The cap never goes below this fraction of the usual requirement."""
    @property
    def opt_tol(self) -> float:
        """Relative predicted merit reduction below which an iterate is stationary."""
    @property
    def stall_tol(self) -> float:
        """A feasible iterate whose accepted steps gained less than this (relative merit) for
        ``stall_iterations`` steps in a row is final."""
    @property
    def stall_iterations(self) -> int:
        """See ``stall_tol``."""
    @property
    def loose_stall_iterations(self) -> int:
        """Steps in a row without progress, feasible with ψ within ``psi_accept``, after which the
        iterate is final (reported as reaching the iteration limit)."""
    @property
    def rho0(self) -> float:
        """First trust region (max norm on the free coefficients) of a cold plan."""
    @property
    def replan_rho0(self) -> float:
        """First trust region of a replan."""
    @property
    def rho_max(self) -> float:
        """Largest trust region (it doubles after a good step that reached its edge)."""
    @property
    def rho_min(self) -> float:
        """Trust region below which a run has collapsed."""
    @property
    def min_replan_samples(self) -> int:
        """Fewest constraint samples of a replan."""
    @property
    def replan_sample_fraction(self) -> float:
        """Fraction of those samples that a replan solves on; its dense verification keeps the grid
        of the full count (10× it), so a replan is checked as densely as before and a point the
        fewer samples miss joins them as in any refinement."""
    @property
    def replan_feas_fraction(self) -> float:
        """Violation of the backed-off constraints at the samples that a replan accepts, as a
        fraction of ``backoff``."""
    @property
    def project_psi(self) -> float:
        """A replan's iterate that meets the constraints with |ψ(tf) − ψf| at most this (rad) first
        tries a ψ projection (one Gauss–Newton step on ψ alone) before another QP."""
    @property
    def qp_tol_fraction(self) -> float:
        """Clarabel's tolerance for a step is this fraction of the relative merit reduction the last
        step predicted, within ``qp_tol_min``, ``qp_tol_max``, and tightened tenfold after a
        rejected step."""
    @property
    def qp_tol_max(self) -> float:
        """Loosest QP tolerance (the first step's)."""
    @property
    def qp_tol_min(self) -> float:
        """Tightest QP tolerance."""
    @property
    def replan_qp_tol(self) -> float:
        """Loosest QP tolerance of a replan (its first step's), in place of ``qp_tol_max``."""
    @property
    def mu0(self) -> float:
        """First exact-penalty weight on the constraint slacks."""
    @property
    def mu_max(self) -> float:
        """Penalty weight beyond which a stationary infeasible iterate is final (raised tenfold each
        time)."""
    @property
    def peak_energy_weight(self) -> float:
        """Weight of the normalised energy beside the normalised peak in the peak objective: a small
        term that chooses among paths of the same peak."""
    @property
    def active_band(self) -> float:
        """Rows within this normalised distance of being active enter the first QP of a step."""
    @property
    def active_dual(self) -> float:
        """Rows whose dual exceeds this in a QP enter the first QP of the next step too."""
    @property
    def refinements(self) -> int:
        """Rounds of refinement (points the dense verification finds violated added to the samples,
        then the SCP resumed) before a plan is refused."""
    @property
    def quad_panels(self) -> int:
        """Gauss–Legendre panels (8 nodes each) for ψ(tf) and the energy inside the SCP of the
        Angles and flat-output families (the Sphere family uses the trajectory's own panels); the
        plan's ψ uses the finer rule of its trajectory, and the two are compared
        (``psi_quadrature_tol``)."""
    @property
    def accel_step(self) -> float:
        """Half-width (in τ, a fraction of the fall) of the central differences that give the
        actuators' accelerations from their exact speeds."""
    @property
    def cluster_half_width(self) -> float:
        """Half-width (in τ) of the cluster of θ3 rows placed around each extremum of θ3."""
    @property
    def cluster_spacing(self) -> float:
        """Spacing (in τ) of the rows of such a cluster."""
    @property
    def flat_margin_relax(self) -> float:
        """When the ḟ13 margin stops a plan, the planner tries the margin divided by this (once)."""
    @property
    def d_keep(self) -> float:
        """The D margin a plan that keeps D of one sign (every plan from rest) tries first, as a
        fraction of the smaller |D|/|A n| of its ends; where that finds no plan, it plans with
        ``Limits.flat_margin`` (the plan's ``limits`` say which it kept). At most
        ``Limits.flat_margin`` turns it off."""
    @property
    def sphere_windings(self) -> int:
        """Windings of the Sphere family's tries beyond the shorter way round: the first this many
        non-zero windings with which a tumble can land."""
    @property
    def rate_floor_reg(self) -> float:
        """Regularisation of the coefficients in the LP that finds the Sphere family's χ rate floor
        (it bounds the solution set)."""
    @property
    def trace(self) -> bool:
        """Print each QP (size, Clarabel iterations, time, status), each SCP iteration (merit,
        objective, violation, ψ error, ratio, trust region, penalty) and each point the dense
        verification rejects to standard error."""
    @staticmethod
    def survey() -> PlannerSettings:
        """A coarser stall test for surveys of many maneuvers (an atlas, rotor sizing):
        final once 5 accepted steps in a row gain under 1e-3 of the merit each. Verified
        plans, short of the energy optimum; on 200 releases from rest of the paper laptop the
        same statuses as the defaults, about 2.7 times faster (41 QPs per planned cell
        against 94), the energy +0.04 % at the median and +30 % at worst."""
    def to_dict(self) -> dict[str, float | int | bool]:
        """Every field by name."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class PlanReport:
    """A plan's report (``Plan.report``): how the solve went and the figures of the trajectory
    verified on the dense grid (radians, SI units)."""

    def __init__(
        self,
        *,
        status: str,
        family: str,
        degree: int,
        windings: int,
        regularity: str,
        iterations: int,
        qp_solves: int,
        qp_iterations: int,
        solve_time: float,
        qp_time: float,
        objective: float,
        energy: float,
        peak_speeds: tuple[float, float, float],
        peak_accels: tuple[float, float, float],
        theta3_range: tuple[float, float],
        min_abs_d: float,
        min_abs_f13_dot: float,
        min_abs_cos_theta: float,
        psi_dot_ends: tuple[float, float],
        psi_ddot_ends: tuple[float, float],
        end_error: tuple[float, float, float, float],
        psi_turns: int,
        margin_theta3: tuple[float, float],
        margin_speed: tuple[float, float, float],
        margin_accel: tuple[float, float, float],
        margin_flat: float,
        samples: int,
        verified_points: int,
    ) -> None: ...
    @property
    def status(self) -> str:
        """How the solve ended: "solved", "feasible" (replans, plans stopped at feasibility) or
        "feasible_iteration_limit" (the name of the planner's PlanStatus)."""
    @property
    def family(self) -> str:
        """The trajectory family that planned it: "angles", "flat_outputs" or "sphere"."""
    @property
    def degree(self) -> int:
        """Polynomial degree of the free part per channel."""
    @property
    def windings(self) -> int:
        """Extra turns of the sphere family's azimuth (0 in the other families)."""
    @property
    def regularity(self) -> str:
        """The regularity the plan keeps: "flat_inverse" or "d_sign"."""
    @property
    def iterations(self) -> int:
        """SCP iterations."""
    @property
    def qp_solves(self) -> int:
        """QPs solved."""
    @property
    def qp_iterations(self) -> int:
        """Interior-point iterations over all QPs."""
    @property
    def solve_time(self) -> float:
        """Wall-clock time of the solve (s)."""
    @property
    def qp_time(self) -> float:
        """Wall-clock time in the QP solver (s)."""
    @property
    def objective(self) -> float:
        """The objective's value."""
    @property
    def energy(self) -> float:
        """∫ Σ θ̇ᵢ² dt (rad²/s)."""
    @property
    def peak_speeds(self) -> tuple[float, float, float]:
        """max |θ̇1|, |θ̇2|, |θ̇3| (rad/s)."""
    @property
    def peak_accels(self) -> tuple[float, float, float]:
        """max |θ̈1|, |θ̈2|, |θ̈3| (rad/s²)."""
    @property
    def theta3_range(self) -> tuple[float, float]:
        """(min, max) of θ3 (rad)."""
    @property
    def min_abs_d(self) -> float:
        """Smallest |D|/|A n|."""
    @property
    def min_abs_f13_dot(self) -> float:
        """Smallest |ḟ13| (1/s)."""
    @property
    def min_abs_cos_theta(self) -> float:
        """Smallest |cos θ|."""
    @property
    def psi_dot_ends(self) -> tuple[float, float]:
        """ψ̇ at t0 and tf (rad/s)."""
    @property
    def psi_ddot_ends(self) -> tuple[float, float]:
        """ψ̈ at t0 and tf (rad/s²)."""
    @property
    def end_error(self) -> tuple[float, float, float, float]:
        """Posture at tf minus the maneuver's end posture (ψ, θ, φ, θ3; rad, ψ modulo 2π)."""
    @property
    def psi_turns(self) -> int:
        """Whole turns of ψ between the plan's ψ(tf) and the maneuver's ψf."""
    @property
    def margin_theta3(self) -> tuple[float, float]:
        """Worst margins of θ3 to its range: θ3 − lo, hi − θ3 (rad; positive = within)."""
    @property
    def margin_speed(self) -> tuple[float, float, float]:
        """Worst limit − |speed| per actuator (rad/s; inf where unlimited)."""
    @property
    def margin_accel(self) -> tuple[float, float, float]:
        """Worst limit − |acceleration| per actuator (rad/s²; inf where unlimited)."""
    @property
    def margin_flat(self) -> float:
        """Worst margin of the kept regularity: |ḟ13| − required (1/s) on a ``flat_inverse``
        plan, |D|/|A n| − required (no unit) on a ``d_sign`` plan."""
    @property
    def samples(self) -> int:
        """Collocation samples of the solve."""
    @property
    def verified_points(self) -> int:
        """Points of the verification grid."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Sample:
    """A plan evaluated at N times (``Plan.sample``): numpy arrays, one row per time (rad, s)."""

    def __init__(
        self,
        *,
        t: _F64Array,
        psi: _F64Array,
        theta: _F64Array,
        phi: _F64Array,
        theta3: _F64Array,
        psi_dot: _F64Array,
        rates: _F64Array,
        rotor_speeds: _F64Array,
        y: _F64Array,
        yd: _F64Array,
        ydd: _F64Array,
    ) -> None: ...
    @property
    def t(self) -> _F64Array:
        """The times (s), shape (N,)."""
    @property
    def psi(self) -> _F64Array:
        """ψ, shape (N,)."""
    @property
    def theta(self) -> _F64Array:
        """θ, shape (N,)."""
    @property
    def phi(self) -> _F64Array:
        """φ, shape (N,)."""
    @property
    def theta3(self) -> _F64Array:
        """θ3, shape (N,)."""
    @property
    def psi_dot(self) -> _F64Array:
        """ψ̇ (rad/s), shape (N,)."""
    @property
    def rates(self) -> _F64Array:
        """(θ̇, φ̇, θ̇3) (rad/s), shape (N, 3)."""
    @property
    def rotor_speeds(self) -> _F64Array:
        """(θ̇1, θ̇2, θ̇3) (rad/s), shape (N, 3)."""
    @property
    def y(self) -> _F64Array:
        """The flat outputs y of eq. (11), shape (N, 3)."""
    @property
    def yd(self) -> _F64Array:
        """ẏ, shape (N, 3)."""
    @property
    def ydd(self) -> _F64Array:
        """ÿ, shape (N, 3)."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class CheckResult:
    """The feasibility pre-check of a maneuver (``flatfall.check``): the figures at the ends."""

    def __init__(
        self,
        *,
        regularity: str,
        flat_inverse: str | None,
        d: tuple[float, float],
        f13_dot: tuple[float, float],
        f13_change: float,
        cos_theta: tuple[float, float],
        psi_dot: tuple[float, float],
    ) -> None: ...
    @property
    def regularity(self) -> str:
        """The regularity a plan would keep: "flat_inverse" or "d_sign"."""
    @property
    def flat_inverse(self) -> str | None:
        """None where the paper's PD could fly such a plan, else why not."""
    @property
    def d(self) -> tuple[float, float]:
        """D/|A n| at the start and end postures."""
    @property
    def f13_dot(self) -> tuple[float, float]:
        """ḟ13 at t0 and tf (1/s)."""
    @property
    def f13_change(self) -> float:
        """f13(q_f) − f13(q_0)."""
    @property
    def cos_theta(self) -> tuple[float, float]:
        """cos θ at the start and end postures."""
    @property
    def psi_dot(self) -> tuple[float, float]:
        """ψ̇ at t0 and tf from eq. (7) (rad/s)."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class PsiReach:
    """Which ψ turns any admissible path of a maneuver makes (``flatfall.psi_reach``), a bound
    independent of the trajectory family (rad)."""

    def __init__(
        self,
        *,
        turn: tuple[float, float],
        hinge_share: tuple[float, float],
        needed: float,
        gap: float,
        slack: float,
        reachable: bool,
        theta_needed: float | None,
        winds: bool,
        resolved: bool,
    ) -> None: ...
    @property
    def turn(self) -> tuple[float, float]:
        """Smallest and largest ψ(tf) − ψ(t0) over paths with D monotone, |θ| ≤ 90° − euler margin
        and θ3 in range; (-inf, inf) when a level circle of D can be wound around, or when the
        bound is not ``resolved``."""
    @property
    def hinge_share(self) -> tuple[float, float]:
        """θ3's part of ``turn``: the range of ∫ f13 dθ3."""
    @property
    def needed(self) -> float:
        """ψf − ψ0 as given (any multiple of 2π may be added to it)."""
    @property
    def gap(self) -> float:
        """Distance from the nearest ψf − ψ0 + 2πk to ``turn`` (0 if one lies inside)."""
    @property
    def slack(self) -> float:
        """The bound's allowance: the turn is unreachable when ``gap`` exceeds it."""
    @property
    def reachable(self) -> bool:
        """Whether some ψf − ψ0 + 2πk may be reachable (``gap`` <= ``slack``)."""
    @property
    def theta_needed(self) -> float | None:
        """The |θ| every landing path reaches somewhere, or None when the turn lies outside the
        computed range."""
    @property
    def winds(self) -> bool:
        """Whether landing takes a tumble around a level circle of D."""
    @property
    def resolved(self) -> bool:
        """Whether the bound's grid follows the paths from end to end (not where an end lies so
        near D = 0 that dψ outruns it: the bound then refutes no turn)."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Plan:
    """A planned maneuver, exact to evaluate at any time (polynomials and quadrature).

    Pickles by its parts (device, maneuver, limits, options, free coefficients, report):
    unpickling rebuilds the same trajectory without solving, so a restored plan samples
    bit for bit like the original."""

    def sample(self, t: float | npt.ArrayLike) -> Sample:
        """Evaluate at time(s) ``t`` (s, within [0, duration]): a :class:`Sample` of (N,) angles
        and ψ̇, (N, 3) rates, rotor speeds (θ̇1, θ̇2, θ̇3) and flat outputs y, ẏ, ÿ. Ctrl-C is checked
        every 16384 times; a result beyond the memory budget (176 bytes per time) raises
        :class:`TooLargeError` before any evaluation."""
    @property
    def duration(self) -> float:
        """Fall time (s)."""
    @property
    def device(self) -> Device:
        """The device planned for."""
    @property
    def maneuver(self) -> Maneuver:
        """The maneuver planned."""
    @property
    def limits(self) -> Limits:
        """The limits planned for (with the device's own applied); on a plan that keeps D of one
        sign, ``flat_margin`` is the D margin it kept (``settings.d_keep`` where it planned
        with it), which its replans keep."""
    @property
    def settings(self) -> PlannerSettings:
        """The planner's settings the plan was made with (its replans keep them)."""
    @property
    def coefficients(self) -> _F64Array:
        """The free coefficients (decision variables), for warm starts."""
    @property
    def report(self) -> PlanReport:
        """Solver statistics (status, iterations, QPs, times) and the verified figures
        (peak speeds, θ3 range, min |D|, min |ḟ13|, ψ̇ and ψ̈ at the ends, end error,
        worst margins)."""
    def export(self) -> bytes:
        """The plan image for an embedded controller (docs/plan_format.md): the trajectory's
        channels and ψ (and φ) knots, the device and the limits, little-endian with a CRC-32;
        the no_std core reads it without allocating (``PlanImage::from_bytes``)."""
    def __reduce__(self) -> tuple[Any, ...]: ...

def plan(
    device: Device,
    maneuver: Maneuver,
    limits: Limits | None = None,
    *,
    family: Literal["angles", "flat_outputs", "sphere"] = "angles",
    objective: Literal["energy", "peak"] = "energy",
    samples: int = 100,
    degree: int = 4,
    max_iterations: int = 200,
    warm_start: Plan | None = None,
    windings: int = 0,
    regularity: Literal["auto", "flat_inverse", "d_sign"] = "auto",
    settings: PlannerSettings | None = None,
) -> Plan:
    """Plan a maneuver under limits by sequential convex programming (Clarabel QPs).
    ``family``: polynomials on θ, φ, θ3 (``"angles"``), on the flat outputs (the paper's),
    or on the polar angle χ and azimuth α of M(θ, φ) e1 around A n, and θ3 (``"sphere"``:
    D = |A n| cos χ, and α may wind ``windings`` extra turns, the paths of a tumble). With
    the default family a plan whose paths miss ψf, although the turn is reachable
    (:func:`psi_reach`), is retried in the sphere family: the shorter way round first, then
    the first ``settings.sphere_windings`` non-zero windings with which a tumble can land
    (from the holonomy of the device); the report's ``family`` and ``windings`` say which
    planned it.
    ``regularity``: ``"d_sign"`` keeps D of one sign only (plans may start and end at rest;
    the paper's PD cannot fly them), ``"flat_inverse"`` also keeps ḟ13 away from 0 (the
    paper's PD and flat family need it), ``"auto"`` the latter where the boundary data allow
    it; the report's ``regularity`` says which. The device's actuator limits apply on top of
    ``limits``; when they cannot be met, InfeasibleError("actuator_limits") carries
    ``required_speed``, ``required_accel``, ``speed_limits``, ``accel_limits``, ``factor``,
    ``min_duration``, ``min_drop_height`` and ``confirmed``.
    Raises InfeasibleError (``condition`` names it; for speed limits also
    ``min_peak_speeds``, ``min_peak_ratio``, ``min_duration``, ``min_drop_height``,
    ``confirmed`` and ``planned``: whether ``plan`` itself plans at that fall; for a
    turn that no admissible path makes ``"psi_turn"``) when no trajectory exists,
    ConvergenceError when the optimiser stops without a verified plan, ParameterError for
    ``samples`` outside 8..=5000, ``degree`` outside 1..=10, ``max_iterations`` outside
    1..=10000, ``windings`` outside -3..=3 or an unknown ``family`` / ``objective``.
    ``settings``: the planner's tuning (:class:`PlannerSettings`; its defaults when None)."""

def replan(
    device: Device,
    maneuver: Maneuver,
    previous: Plan,
    t0: float,
    limits: Limits | None = None,
) -> Plan:
    """Replan in flight: ``maneuver`` starts at time ``t0`` (s) of ``previous``, typically
    from a state measured there. Warm-started from the tail of ``previous``; returns the
    smallest change of that tail which meets the constraints and lands ψ within 1e-5 rad,
    verified on the dense grid like any plan (``report.status == "feasible"``), not the
    energy optimum. Family, degree and settings are those of ``previous``, and so are the
    limits unless ``limits`` is given. The maneuver lasts the time left,
    ``previous.duration - t0``. ParameterError for ``t0`` outside [0, previous duration)
    or another duration (naming the time left); otherwise the errors of :func:`plan`."""

def check(
    device: Device,
    maneuver: Maneuver,
    limits: Limits | None = None,
    *,
    regularity: Literal["auto", "flat_inverse", "d_sign"] = "auto",
    family: Literal["angles", "flat_outputs", "sphere"] = "angles",
) -> CheckResult:
    """The feasibility pre-check only: D at the ends, ḟ13 at the ends and the change of
    f13, cos θ, ψ̇ at the ends, the ``regularity`` a plan would keep and ``flat_inverse``
    (None, or why the paper's PD could not fly such a plan); raises InfeasibleError naming
    the condition (in degrees, with the fix)."""

def speed_limit_analysis(
    device: Device,
    maneuver: Maneuver,
    limits: Limits,
    *,
    family: Literal["angles", "flat_outputs", "sphere"] = "angles",
    regularity: Literal["auto", "flat_inverse", "d_sign"] = "auto",
    samples: int = 100,
    degree: int = 4,
    max_iterations: int = 200,
    settings: PlannerSettings | None = None,
) -> dict[str, Any]:
    """Smallest achievable peaks (together and per actuator; a one-actuator figure is None
    where its run did not converge) and the minimum duration and drop height at which the
    speed limits hold, for plans of ``family`` and ``regularity`` (as :func:`plan`)."""

def min_duration(
    device: Device,
    maneuver: Maneuver,
    limits: Limits,
    *,
    family: Literal["angles", "flat_outputs", "sphere"] = "angles",
    regularity: Literal["auto", "flat_inverse", "d_sign"] = "auto",
    samples: int = 100,
    degree: int = 4,
    max_iterations: int = 200,
    settings: PlannerSettings | None = None,
) -> dict[str, Any]:
    """``speed_limit_analysis`` plus ``plan``: the verified plan at the minimum duration
    with the maneuver's own boundary rates."""

def psi_reach(device: Device, maneuver: Maneuver, limits: Limits | None = None) -> PsiReach:
    """Which ψ turns any admissible path makes, independent of the trajectory family (rad):
    ``turn`` (lo, hi) over paths with D monotone, |θ| ≤ 90° − euler margin and θ3 in range
    ((-inf, inf) when a level circle of D can be wound around), ``hinge_share`` (θ3's part),
    ``needed`` (ψf − ψ0), ``gap`` (from the nearest ψf − ψ0 + 2πk to ``turn``), ``slack``
    (the bound's allowance), ``reachable``, ``theta_needed`` (the |θ| every landing path
    reaches, or None) and ``winds`` (landing takes a tumble around a level circle of D).
    InfeasibleError from the pre-check."""

class Simulation:
    """A closed-loop run (``flatfall.simulate``): numpy arrays, one row per sample of the controller
    (rad, rad/s, s), and the run's summary."""

    def __init__(
        self,
        *,
        t: _F64Array,
        posture: _F64Array,
        rotor_speeds: _F64Array,
        commands: _F64Array,
        flat_error: _F64Array,
        momentum: _F64Array,
        model_momentum: _F64Array,
        summary: SimulationSummary,
    ) -> None: ...
    @property
    def t(self) -> _F64Array:
        """Sample times (s), shape (N,)."""
    @property
    def posture(self) -> _F64Array:
        """Plant posture (ψ, θ, φ, θ3), shape (N, 4)."""
    @property
    def rotor_speeds(self) -> _F64Array:
        """Delivered rotor speeds (θ̇1, θ̇2, θ̇3), shape (N, 3)."""
    @property
    def commands(self) -> _F64Array:
        """Commanded rotor speeds, shape (N, 3)."""
    @property
    def flat_error(self) -> _F64Array:
        """Flat-output error y − y_ref, shape (N, 3)."""
    @property
    def momentum(self) -> _F64Array:
        """Angular momentum H of the plant's device, shape (N, 3)."""
    @property
    def model_momentum(self) -> _F64Array:
        """H of the controller's device on the plant's motion (mismatch), shape (N, 3)."""
    @property
    def summary(self) -> SimulationSummary:
        """The run's figures."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class SimulationSummary:
    """The figures of a closed-loop run (``Simulation.summary``; rad, rad/s, s)."""

    def __init__(
        self,
        *,
        controller: str,
        t_end: float,
        final_error: tuple[float, float, float, float],
        final_flat_error: list[float],
        peak_speeds: list[float],
        theta3_range: tuple[float, float],
        theta3_within_limits: bool,
        time_saturated: float,
        lambda3_events: int,
        peak_momentum: float,
        peak_model_momentum: float,
        replans: int,
        replan_times: list[float],
        replan_solve_seconds: list[float],
        replan_failures: list[tuple[float, str]],
        replan_rejections: list[tuple[float, str]],
        identification: Identification | None,
        stopped: tuple[float, str] | None,
    ) -> None: ...
    @property
    def controller(self) -> str:
        """The controller flown: "pd", "replan" or "adaptive"."""
    @property
    def t_end(self) -> float:
        """Final time reached (s)."""
    @property
    def final_error(self) -> tuple[float, float, float, float]:
        """Last posture minus the maneuver's end posture (ψ wrapped to (−π, π])."""
    @property
    def final_flat_error(self) -> list[float]:
        """Flat-output error at ``t_end``."""
    @property
    def peak_speeds(self) -> list[float]:
        """max |delivered speed| per actuator (rad/s)."""
    @property
    def theta3_range(self) -> tuple[float, float]:
        """(min, max) of θ3."""
    @property
    def theta3_within_limits(self) -> bool:
        """Whether θ3 stayed within the plan's θ3 limits."""
    @property
    def time_saturated(self) -> float:
        """Time with the commands scaled by the saturation policy (s)."""
    @property
    def lambda3_events(self) -> int:
        """Samples at which the λ3 policy acted."""
    @property
    def peak_momentum(self) -> float:
        """max ‖H‖/‖A ω0‖ with the plant's device."""
    @property
    def peak_model_momentum(self) -> float:
        """max ‖H‖/‖A ω0‖ with the controller's device on the plant's motion."""
    @property
    def replans(self) -> int:
        """Successful replans."""
    @property
    def replan_times(self) -> list[float]:
        """Times of the successful replans (s)."""
    @property
    def replan_solve_seconds(self) -> list[float]:
        """Wall-clock seconds of each successful replan."""
    @property
    def replan_failures(self) -> list[tuple[float, str]]:
        """Failed replans: (time, reason)."""
    @property
    def replan_rejections(self) -> list[tuple[float, str]]:
        """Replans planned but not flown (the adaptive loop's growth test): (time, reason)."""
    @property
    def identification(self) -> Identification | None:
        """What the adaptive loop identified (None for the other loops)."""
    @property
    def stopped(self) -> tuple[float, str] | None:
        """(time, reason) of a run that stopped early (with ``partial=True``), else None."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

class Identification:
    """What the adaptive loop identified in flight (``SimulationSummary.identification``)."""

    def __init__(
        self,
        *,
        identified_k: list[list[float]],
        true_k: list[list[float]],
        k_error: float,
        k_rel_std: list[float],
        rate_rel_std: float,
        trusted_at: float | None,
        gyro_bias_estimate: list[float],
        gyro_bias_std: float,
        time_constants: list[float],
        true_time_constants: list[float],
    ) -> None: ...
    @property
    def identified_k(self) -> list[list[float]]:
        """The identified K = A⁻¹B (rows)."""
    @property
    def true_k(self) -> list[list[float]]:
        """The plant's K (rows)."""
    @property
    def k_error(self) -> float:
        """|K_identified − K| / |K| at the end."""
    @property
    def k_rel_std(self) -> list[float]:
        """1σ of each column of K's entries, relative to the nominal column's size."""
    @property
    def rate_rel_std(self) -> float:
        """1σ of the body rates K predicts, relative to their size."""
    @property
    def trusted_at(self) -> float | None:
        """When the identification was first trusted (s), or None."""
    @property
    def gyro_bias_estimate(self) -> list[float]:
        """The gyro bias estimate (rad/s)."""
    @property
    def gyro_bias_std(self) -> float:
        """1σ of each bias component (rad/s)."""
    @property
    def time_constants(self) -> list[float]:
        """The identified actuator time constants (s)."""
    @property
    def true_time_constants(self) -> list[float]:
        """The plant's actuator time constants (s)."""
    def to_dict(self) -> dict[str, Any]:
        """The result as a dict of its attributes (nested results as dicts too)."""
    def __eq__(self, other: object) -> bool: ...
    __hash__: ClassVar[None]  # type: ignore[assignment]

def simulate(
    device: Device,
    plan: Plan,
    *,
    controller: Literal["pd", "replan", "adaptive"] = "pd",
    dt: float = 1e-3,
    initial_error: Sequence[float] | None = None,
    plant: Device | None = None,
    kp: float = 400.0,
    kv: float = 40.0,
    substeps: int = 1,
    actuator_lag: float | Sequence[float] | None = None,
    actuator_limit: float | Sequence[float] | None = None,
    sensor_noise: float | Sequence[float] | None = None,
    seed: int = 0,
    speed_limits: float | Sequence[float] | None = None,
    hinge_rate_limit: float = 60.0,
    replan_period: float | None = None,
    replan_min_remaining: float = 0.1,
    replan_stop_fraction: float = 0.15,
    replan_theta3_margin: float | None = None,
    gyro_noise: float = 0.0,
    gyro_bias: float | Sequence[float] | None = None,
    speed_resolution: float = 0.0,
    hinge_resolution: float = 0.0,
    attitude: Literal["direct", "gyro"] = "direct",
    release_error: float | Sequence[float] | None = None,
    partial: bool = False,
) -> Simulation:
    """Simulate a plan in closed loop (RK4 plant of eq. 6, zero-order hold at ``dt``). The
    samples are every ``dt`` from 0 and the last at the plan's duration, the landing: where
    ``dt`` does not divide it, the last step is shorter. The plant's motors saturate at its
    device's ``max_speed`` (and at ``actuator_limit``, the tighter), and the controller
    scales its commands to the model device's ``max_speed`` unless ``speed_limits`` is given.

    ``"adaptive"``: replanning with the kinematics K = A⁻¹B identified in flight from the
    gyro (``gyro_noise`` rad/s, ``gyro_bias`` rad/s) and the encoders (``speed_resolution``
    rad/s, ``hinge_resolution`` rad), the actuator lag identified and led, θ3 fed back; the
    attitude ``"direct"`` (measured with ``sensor_noise``, filtered with the gyro) or
    ``"gyro"`` (integrated from the release attitude off by ``release_error`` rad). Its
    summary's ``identification`` (an :class:`Identification`; None for the other loops)
    holds ``identified_k``, ``true_k``, ``k_error``, ``k_rel_std``, ``rate_rel_std``,
    ``trusted_at``, ``gyro_bias_estimate``, ``gyro_bias_std``, ``time_constants`` and
    ``true_time_constants``.

    ``"pd"``: the paper's flat-output PD (eq. 17-18). ``"replan"``: PD on θ and φ, the
    plan's hinge rate, and replanning from the measured state every ``replan_period`` s
    (default 25 ms, or every sample where ``dt`` is longer)
    while at least max(``replan_min_remaining``, ``replan_stop_fraction`` · t_f) is left,
    keeping θ3 ``replan_theta3_margin`` (rad, default 0.5°) inside its range.
    Returns a :class:`Simulation`: numpy arrays ``t``, ``posture`` (N, 4), ``rotor_speeds``,
    ``commands``, ``flat_error``, ``momentum``, ``model_momentum`` (N, 3) and a
    :class:`SimulationSummary` ``summary`` (final error per angle, peak speeds, θ3 range,
    time in saturation, λ3 events, replans).

    Every array is finite. A run that fails after its first sample (a singular set reached
    or crossed, a diverging loop: more than 1 rad of base or lid rotation in one plant step,
    or a command that overflows) ends at the last good sample and raises
    :class:`SimulationStoppedError` (time, cause, and the records up to the stop as
    ``result``); with ``partial=True`` those records are returned with a
    :class:`FlatfallWarning` and ``summary.stopped`` is ``(t, reason)``. A failure at the
    first sample raises its own error. At most 1e6 samples per run; ``kp``, ``kv`` in
    (0, 1e9]; ``initial_error`` within ±π per angle (beyond, it looks like degrees and is a
    :class:`ParameterError`); ``replan_period`` >= ``dt``. Ctrl-C is checked every 50 ms."""

# Private helpers: the target of Plan.__reduce__ and the Monte Carlo runner behind
# flatfall.monte_carlo (python/flatfall/montecarlo.py).

def _restore_device(
    base: _Body,
    rotor1: _Body,
    rotor2: _Body,
    hinge: _Body,
    max_speed: Sequence[float | None],
    max_torque: Sequence[float | None],
    max_accel: Sequence[float | None],
    b: _Mat3 | None,
) -> Device:
    """Rebuild a pickled Device: its bodies and limits, then ``b`` (B of eq. 5) when its K
    was replaced."""

def _restore_plan(
    device: Device,
    maneuver: Maneuver,
    limits: Limits,
    options: tuple[str, str, int, int, int, bool, bool, int, str],
    settings: PlannerSettings,
    coefficients: Sequence[float],
    report: dict[str, Any],
) -> Plan:
    """Rebuild a pickled Plan without solving. ``options``: (family, objective, samples,
    degree, max_iterations, wrap_psi, retry_degree, windings, regularity); ``report``: the
    report's fields."""

class _PlannerVocabulary(TypedDict):
    family: list[str]
    objective: list[str]
    regularity: list[str]
    samples: tuple[int, int]
    degree: tuple[int, int]
    max_iterations: tuple[int, int]
    windings: tuple[int, int]

def _planner_vocabulary() -> _PlannerVocabulary:
    """The names and (lo, hi) ranges of the planner's options, from the core (the scenario
    loader checks scenario files against them)."""

def _monte_carlo_runs(
    device: Device,
    plan: Plan,
    indices: Sequence[int] | npt.NDArray[np.int64],
    *,
    controller: Literal["pd", "replan", "adaptive"] = "pd",
    seed: int = 0,
    tolerance: float = ...,
    theta3_slack: float = 0.0,
    initial_error: Sequence[float] | None = None,
    mass_rel: float = 0.0,
    com: float = 0.0,
    lag: tuple[float, float] = (0.0, 0.0),
    sensor_noise: Sequence[float] | None = None,
    gyro_noise: float = 0.0,
    gyro_bias: float = 0.0,
    speed_resolution: float = 0.0,
    hinge_resolution: float = 0.0,
    attitude: Literal["direct", "gyro"] = "direct",
    release_error: float = 0.0,
    dt: float = 1e-3,
    kp: float = 400.0,
    kv: float = 40.0,
    substeps: int = 1,
    threads: int | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """The Monte Carlo runs with these indices (radians, SI units), in parallel on a thread
    pool of its own (``threads``, default one per core) with the GIL
    released: a dict of numpy arrays, one row per index (see ``flatfall.monte_carlo``).
    Every 50 ms: Ctrl-C is checked (the runs stop, KeyboardInterrupt is raised) and
    ``progress(done, total)`` is called; once more at the end. A result beyond the memory
    budget raises :class:`TooLargeError` before any run."""

def _dispersion_preset(name: str) -> dict[str, Any]:
    """The core's dispersion preset ``name`` as the keyword arguments of
    ``_monte_carlo_runs`` (radians, SI units)."""

def _monte_carlo_check_size(n: int) -> None:
    """Raise :class:`TooLargeError` if the result of ``n`` Monte Carlo runs would not fit the
    memory budget."""

def _monte_carlo_summary(
    index: Sequence[int] | npt.NDArray[np.int64],
    final_error: npt.NDArray[np.float64],
    theta3_within: Sequence[bool] | npt.NDArray[np.bool_],
    stopped: Sequence[bool] | npt.NDArray[np.bool_],
    success: Sequence[bool] | npt.NDArray[np.bool_],
    rejected: Sequence[int] | npt.NDArray[np.int64],
    *,
    tolerance: float,
    keep_worst: int = 5,
) -> dict[str, Any]:
    """Statistics of (merged) runs: counts, mean and std of the landing error, percentiles of
    its magnitude, and the indices of the worst runs."""

def _monte_carlo_plant(
    device: Device, mass_factor: Sequence[float] | npt.ArrayLike, com_offset: npt.ArrayLike
) -> Device:
    """The plant device of a draw: masses scaled by ``mass_factor`` (4), centres of mass
    moved by ``com_offset`` (4 × 3, m)."""

# The drop atlas's cell runner behind flatfall.atlas (python/flatfall/atlas.py).

ATLAS_STATUSES: list[str]
"""The atlas's status names in code order (``ATLAS_STATUSES[code]``)."""

def _atlas_cells(
    device: Device,
    template: Maneuver,
    theta: Sequence[float],
    phi: Sequence[float],
    psi: Sequence[float],
    theta3: Sequence[float],
    indices: Sequence[int],
    limits: Limits | None = None,
    *,
    family: Literal["angles", "flat_outputs", "sphere"] = "angles",
    objective: Literal["energy", "peak"] = "energy",
    samples: int = 100,
    degree: int = 4,
    max_iterations: int = 200,
    regularity: Literal["auto", "flat_inverse", "d_sign"] = "auto",
    settings: PlannerSettings | None = None,
    warm_start: Literal["cold", "along_theta"] = "cold",
    threads: int | None = None,
    progress: Callable[[int, int], object] | None = None,
) -> dict[str, Any]:
    """The atlas cells with these indices (row-major over the axes theta, phi, psi, theta3,
    rad; ``template`` gives every boundary datum but the release posture), in parallel on a
    thread pool of its own with the GIL released: a dict with ``index``, ``status`` (codes
    of ``ATLAS_STATUSES``), ``condition`` (list of str), ``qp_solves`` (-1: solved and
    failed, not counted), ``peak_speeds`` and ``peak_accels`` (n, 3), ``energy``,
    ``min_abs_d`` and ``shortest_fall``, one row per index in the order given. Every 50 ms:
    Ctrl-C is checked and ``progress(done, total)`` called; once more at the end. Under
    ``warm_start="along_theta"`` the indices are runs of consecutive cells of lines of
    theta, each run planned in order from its first cell, cold."""

def _panic_guard_check() -> None:
    """Raise FlatfallError("internal error ...") from a deliberate Rust panic: the check (used
    by the tests) that a panic inside a binding never escapes as PanicException."""
