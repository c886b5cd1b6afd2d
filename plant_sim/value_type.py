"""``value_type``: the decorator of the small immutable records built on every control period
(a measurement, the model terms, the ECU's inputs and outputs, a decoded frame).

To the type checker they are frozen dataclasses (``dataclass_transform(frozen_default=True)``:
mypy rejects any assignment to a field). At run time they are plain slotted dataclasses with a
hash of their fields, equal in every other respect (fields, equality, hash, repr, ``replace``):
a frozen dataclass sets each field through ``object.__setattr__``, which made building these
records about a fifth of the MIL task's time and of the bench's loops. It lives in plant_sim, the
lowest layer, so that the plant's records can use it too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar, dataclass_transform

T = TypeVar("T")


@dataclass_transform(frozen_default=True)
def value_type(cls: type[T]) -> type[T]:
    return dataclass(slots=True, unsafe_hash=True)(cls)
