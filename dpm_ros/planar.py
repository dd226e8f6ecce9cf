"""The planar state every layer passes: pose (x, y, yaw) in ``map``, body twist (vx, vy, r) in ``base_link``.

One record for the six values so the field list is written once: the simulator's observation and a
sensed measurement extend it, a driver reads it as it is, and the odometry tuples of the node and
graph layers are built from :data:`PLANAR_FIELDS`.  It iterates over its six values in this order
(``PlanarState(*state)`` copies any of them).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple


@dataclass(frozen=True)
class PlanarState:
    """x, y [m] and yaw [rad] in ``map``; vx, vy [m/s] and the yaw rate r [rad/s] in ``base_link``."""

    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    r: float

    def __iter__(self) -> Iterator[float]:
        return iter(tuple(getattr(self, k) for k in PLANAR_FIELDS))


#: the six names, in the order of messages, arrays and CSV columns
PLANAR_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(PlanarState))


def planar_values(obj: Any) -> dict[str, float]:
    """The six planar values of any object that has them, by name."""
    return {k: getattr(obj, k) for k in PLANAR_FIELDS}


def planar_tuple(name: str, module: str, before: Sequence[tuple[str, type]] = (),
                 after: Sequence[tuple[str, type]] = ()) -> Any:
    """A NamedTuple class ``name`` (of ``module``, so that it pickles) with fields ``before``, the six
    planar floats, then ``after``: the records of the node and graph layers, which are tuples."""
    cls = NamedTuple(name, [*before, *((k, float) for k in PLANAR_FIELDS), *after])  # type: ignore[misc]
    cls.__module__ = module
    return cls
