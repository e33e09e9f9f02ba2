"""Frozen result dataclasses: numpy arrays read-only too, equality by value.

A ``dataclass(frozen=True)`` refuses new attribute values but not writes into an array it
holds, and its generated ``__eq__`` cannot compare arrays. :class:`FrozenResult` makes every
ndarray field read-only when the result is built and again when it is unpickled (pickle
restores arrays writable, and does not call ``__post_init__``), as the Rust-made results
are, and compares results attribute by attribute. Use it with ``eq=False`` on the dataclass.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np


def _equal(a: Any, b: Any) -> bool:
    """Whether two attribute values are equal: numpy arrays by shape and elements (NaN equal
    to NaN: a run that did not stop has stop_time NaN), anything else by ``==``."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        nan = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return bool(np.array_equal(a, b, equal_nan=nan))
    return bool(a == b)


class FrozenResult:
    """Mixin for a frozen result dataclass (declared with ``eq=False``): its ndarray fields
    read-only, built or unpickled; equal attribute by attribute; not hashable."""

    __hash__ = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        self._freeze_arrays()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._freeze_arrays()

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _equal(getattr(self, f.name), getattr(other, f.name))
            for f in fields(self)  # type: ignore[arg-type]
        )

    def _freeze_arrays(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
