"""flatfall: posture control of free-falling twin bodies by differential flatness.

The model, kinematics and flatness maps live in a Rust core (``flatfall._core``); this package
re-exports them. Radians and SI units (kg, m, s) throughout.

Main names:

- :class:`Device` -- a twin-body device (base, rotor 1, rotor 2, hinged body 3) assembled from
  :class:`Box`, :class:`Cylinder` or :class:`Inertia` bodies; ``Device.paper_laptop()`` is the
  preset of DESIGN.md section 5.
- ``Device.to_flat`` / ``Device.from_flat`` -- the flat outputs of the paper's eq. (11) and the
  inverse map of eq. (15)-(16), vectorised over rows.
- :class:`FlatfallError` and its subclasses :class:`SingularityError`,
  :class:`ParameterError` (also a ``ValueError``) and :class:`InfeasibleError`.
"""

from flatfall._core import (
    SINGULAR_TOLERANCE,
    Box,
    Cylinder,
    Device,
    FlatfallError,
    Inertia,
    InfeasibleError,
    ParameterError,
    SingularityError,
    __version__,
)

__all__ = [
    "SINGULAR_TOLERANCE",
    "Box",
    "Cylinder",
    "Device",
    "FlatfallError",
    "Inertia",
    "InfeasibleError",
    "ParameterError",
    "SingularityError",
    "__version__",
]
