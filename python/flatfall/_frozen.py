"""Frozen result dataclasses whose numpy arrays are read-only too.

A ``dataclass(frozen=True)`` refuses new attribute values but not writes into an array it
holds; :class:`FrozenArrays` makes every ndarray field read-only when the result is built
and again when it is unpickled (pickle restores arrays writable, and does not call
``__post_init__``), as the Rust-made results are.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np


class FrozenArrays:
    """Mixin for a frozen dataclass: its ndarray fields read-only, built or unpickled."""

    def __post_init__(self) -> None:
        self._freeze_arrays()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._freeze_arrays()

    def _freeze_arrays(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
