"""Small object helpers shared by the layers above."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")


def shallow_copy(obj: T) -> T:
    """``copy.copy`` for a plain object (attributes in its ``__dict__``), without the copy protocol's cost: a
    rehearsal takes one every period."""
    c = object.__new__(type(obj))
    c.__dict__.update(obj.__dict__)
    return c
