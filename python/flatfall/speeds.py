"""Actuator speeds against their limits: which limits apply, the peaks in rad/s and rpm, and
the notes a report prints about them.

:func:`speed_check` is the one place that decides whether an actuator has a speed limit and
compares the peaks with it and with :data:`PLAUSIBLE_ROTOR_SPEED`; the command line and the
figures only render its :class:`SpeedCheck`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from flatfall._core import Device, Limits

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
"""Revolutions per minute in one rad/s."""

PLAUSIBLE_ROTOR_SPEED = 1000.0
"""A rotor speed (rad/s, about 9,550 rpm) beyond which a plan is unlikely to be buildable: the
small brushless motors that drive reaction wheels of this size run up to about 10,000 rpm.
A peak above it is reported with a note (it is not a constraint of the planner)."""

ACTUATORS = ("rotor 1", "rotor 2", "hinge")
"""The actuators, in the order of ``peak_speeds`` (theta1_dot, theta2_dot, theta3_dot)."""


def rpm(speed: float) -> float:
    """rad/s to revolutions per minute."""
    return speed * RPM_PER_RAD_S


@dataclass(frozen=True)
class ActuatorSpeed:
    """One actuator's peak |speed| and the bounds it is compared with (rad/s)."""

    name: str
    peak: float
    limit: float | None
    """The speed limit applied, or None when there is none."""
    plausible: float | None
    """What such an actuator plausibly reaches (a rotor without a speed limit), or None (the
    hinge, and a rotor whose limit says what its motor reaches)."""

    @property
    def peak_rpm(self) -> float:
        return rpm(self.peak)

    @property
    def over_limit(self) -> bool:
        return self.limit is not None and self.peak > self.limit

    @property
    def implausible(self) -> bool:
        return self.plausible is not None and self.peak > self.plausible

    def text(self) -> str:
        """``rotor 1 4696.0 rad/s (44,843 rpm)``."""
        return f"{self.name} {self.peak:.1f} rad/s ({self.peak_rpm:,.0f} rpm)"


@dataclass(frozen=True)
class SpeedCheck:
    """The peaks of a plan or a run against the limits that applied to it."""

    actuators: tuple[ActuatorSpeed, ...]

    @property
    def any_limit(self) -> bool:
        """Whether any actuator had a speed limit."""
        return any(a.limit is not None for a in self.actuators)

    def notes(self, what: str) -> list[str]:
        """Plain-language notes on ``what`` (e.g. "the plan"): no limit applied (with every
        peak in rad/s and rpm), a peak over its limit, a rotor beyond a plausible speed."""
        out = []
        if not self.any_limit:
            out.append(
                f"note: no actuator speed limit was applied to {what}; its peak speeds are "
                + ", ".join(a.text() for a in self.actuators)
                + " (set limits.rotor_speed_rad_s / hinge_speed_rad_s, or the device's "
                "actuators' max_speed, to bound them)."
            )
        for a in self.actuators:
            if a.over_limit:
                out.append(
                    f"note: in {what}, {a.text()} exceeds its limit of {a.limit:.1f} rad/s "
                    f"({rpm(a.limit):,.0f} rpm)."
                )
            if a.implausible:
                out.append(
                    f"note: in {what}, {a.text()} is beyond what a rotor plausibly reaches "
                    f"(about {a.plausible:.0f} rad/s, {rpm(a.plausible):,.0f} rpm): set a "
                    "rotor speed limit, give the rotor more inertia, or allow a longer fall "
                    "(flatfall min-duration)."
                )
        return out


def speed_check(limits: Limits, peaks: Sequence[float], device: Device | None = None) -> SpeedCheck:
    """Compare the peak |speeds| (rad/s; rotor 1, rotor 2, hinge) with the speed limit that
    applied to each actuator -- the tighter of ``limits`` and the device's own actuator
    limits (``Device.max_speed``) -- and, for the rotors without a limit, with
    :data:`PLAUSIBLE_ROTOR_SPEED` (a limit states what the rotor's motor reaches)."""
    rotor = limits.rotor_speed
    given = (
        None if rotor is None else rotor[0],
        None if rotor is None else rotor[1],
        limits.hinge_speed,
    )
    own = device.max_speed if device is not None else [None, None, None]
    caps = tuple(
        None if a is None and b is None else min(x for x in (a, b) if x is not None)
        for a, b in zip(given, own, strict=True)
    )
    # A rotor with a limit has a motor whose reach the user stated: it replaces the guess.
    plausible = tuple(
        None if cap is not None else guess
        for cap, guess in zip(caps, (PLAUSIBLE_ROTOR_SPEED, PLAUSIBLE_ROTOR_SPEED, None))
    )
    return SpeedCheck(
        tuple(
            ActuatorSpeed(name, float(abs(p)), cap, ok)
            for name, p, cap, ok in zip(ACTUATORS, peaks, caps, plausible, strict=True)
        )
    )
