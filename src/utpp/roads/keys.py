"""Experiment-file keys: the declaration of one key (its type, default and check), the
checks that keys share, and a key's JSON Schema.

It lives in :mod:`utpp.roads`, the lowest layer whose objects declare experiment-file keys
(the map formats of :mod:`utpp.roads.formats`); the controllers (:mod:`utpp.controllers.registry`)
and the schema of :mod:`utpp.sim.config` use the same class and checks.

Every section of the experiment schema (:mod:`utpp.sim.config`) is a mapping of key names
to :class:`Key`; a controller declares the ``[controller]`` and ``[ut]`` keys it reads with
the same class, next to its own definition (:mod:`utpp.controllers.registry`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "CURVATURE_REASON",
    "HEADING",
    "LENGTH",
    "MAX_COORDINATE",
    "MAX_CURVATURE",
    "MAX_HEADING",
    "MAX_LENGTH",
    "MAX_SPEED",
    "MAX_VARIANCES",
    "PERIOD",
    "SPEED",
    "STATION",
    "WHERE_FLOATS",
    "Check",
    "Key",
    "at_least",
    "coordinate",
    "covariance_problem",
    "curvature",
    "first_outside",
    "key_schema",
    "non_negative",
    "object_schema",
    "one_of",
    "positive",
    "with_schema",
    "within",
]

Check = Callable[[Any], str | None]
"""A key's check: None when the value is allowed, else what it must be (``"must be > 0"``)."""


@dataclass(frozen=True)
class Key:
    """One key of an experiment-file section.

    Attributes
    ----------
    kind : type
        ``float`` (any finite TOML number), ``int``, ``bool`` or ``str``.
    default : object
        The value of an absent key; None: the key is optional and absent from the resolved
        section when not given.
    check : callable, optional
        :data:`Check` of the value (after the type check). The checks of this module carry
        the JSON Schema keywords they enforce as ``check.schema`` (``{"minimum": 0}``), which
        the exported schema (:func:`utpp.sim.config.json_schema`) takes over.
    also : tuple of str
        Strings accepted besides values of ``kind`` (``int`` keys only).
    """

    kind: type
    default: Any = None
    check: Check | None = None
    also: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in (float, int, bool, str):
            raise ValueError(f"Key.kind must be float, int, bool or str, got {self.kind!r}")
        if self.also and self.kind is not int:
            raise ValueError(f"Key.also is for int keys only, got kind {self.kind.__name__}")


def positive(v: float) -> str | None:
    """Check: ``v > 0``."""
    return None if v > 0 else "must be > 0"


def non_negative(v: float) -> str | None:
    """Check: ``v >= 0``."""
    return None if v >= 0 else "must be >= 0"


def at_least(low: int) -> Check:
    """Check: ``v >= low``."""
    return with_schema(lambda v: None if v >= low else f"must be >= {low}", minimum=low)


def one_of(*choices: str) -> Check:
    """Check: ``v`` is one of ``choices``."""
    return with_schema(
        lambda v: None if v in choices else "must be one of " + ", ".join(map(repr, choices)),
        enum=list(choices),
    )


def within(low: float, high: float, unit: str, reason: str, *, open_low: bool = False) -> Check:
    """Check: ``low <= v <= high`` (``low < v`` if ``open_low``); the message names the
    bounds, the unit and why."""
    bracket = "(" if open_low else "["

    def check(v: float) -> str | None:
        if (v > low if open_low else v >= low) and v <= high:
            return None
        bounds = f"{bracket}{low:g}, {high:g}]" + (f" {unit}" if unit else "")
        return f"must be in {bounds} ({reason})"

    limits = {"exclusiveMinimum" if open_low else "minimum": low, "maximum": high}
    return with_schema(check, **limits)


def with_schema(check: Check, **schema: Any) -> Check:
    """``check`` with the JSON Schema keywords it enforces attached as ``check.schema``
    (``with_schema(lambda v: ..., minimum=0)``); returns ``check``."""
    check.schema = schema  # type: ignore[attr-defined]  # an attribute set on a function
    return check


positive.schema = {"exclusiveMinimum": 0}  # type: ignore[attr-defined]  # on a function
non_negative.schema = {"minimum": 0}  # type: ignore[attr-defined]  # on a function


MAX_COORDINATE = 1e7
"""Largest ``|x|``, ``|y|`` [m] of a position in an experiment file or a map."""
MAX_LENGTH = 1e7
"""Largest length or positional standard deviation [m] in an experiment file."""
WHERE_FLOATS = "at 1e7 m float64 resolves 2e-9 m, the accuracy the road projection needs"


def _coordinate(v: float) -> str | None:
    if abs(v) <= MAX_COORDINATE:
        return None
    return f"must be in [-{MAX_COORDINATE:g}, {MAX_COORDINATE:g}] m (a continent; {WHERE_FLOATS})"


coordinate: Check = with_schema(_coordinate, minimum=-MAX_COORDINATE, maximum=MAX_COORDINATE)
"""Check: a position [m], ``|v| <= MAX_COORDINATE`` (NaN is refused too)."""
LENGTH: Check = within(0.0, MAX_LENGTH, "m", WHERE_FLOATS, open_low=True)
"""Check: a length [m] in ``(0, 1e7]``."""
STATION: Check = within(0.0, MAX_LENGTH, "m", WHERE_FLOATS)
"""Check: a station along a road [m] in ``[0, 1e7]``."""
MAX_SPEED = 1e3
"""Largest speed [m/s] (about three times the land speed record)."""
SPEED: Check = within(
    0.0, MAX_SPEED, "m/s", "about three times the land speed record", open_low=True
)
"""Check: a speed [m/s] in ``(0, 1000]``."""
PERIOD: Check = within(
    1e-6, 10.0, "s", "a control period from 1 us, where steering rates stay finite, to 10 s"
)
"""Check: a control period [s] in ``[1e-6, 10]``."""
MAX_VARIANCES = (MAX_LENGTH**2, MAX_LENGTH**2, (2.0 * math.pi) ** 2)
"""Largest variances of a pose covariance: ``MAX_LENGTH^2`` [m^2] in x and y, one turn
squared [rad^2] in yaw."""
MAX_HEADING = 1e4
"""Largest ``|heading|`` [rad] of a map record's start (1,600 turns): a record's heading is
its start heading plus ``curvature * s``, which float64 resolves to 2e-12 rad there (at 1e300
rad every bend of the record rounded away)."""
HEADING: Check = within(
    -MAX_HEADING, MAX_HEADING, "rad", "float64 resolves 2e-12 rad there, the bends of a record"
)
"""Check: a heading [rad] in ``[-1e4, 1e4]``."""
MAX_CURVATURE = 1e3
"""Largest ``|curvature|`` [1/m] of a road (a radius of 1 mm, far below any vehicle's): the
compiled road table (:mod:`utpp.roads.table`) follows a curve within 1e-12 m with pieces of at
least 1e-6 m, which stops resolving bends near 1e5 1/m; the real maps bend by at most 0.4 1/m."""
CURVATURE_REASON = "a radius of at least 1 mm; the road table stops resolving bends near 1e5 1/m"


def _curvature(v: float) -> str | None:
    if abs(v) <= MAX_CURVATURE:
        return None
    return f"must be in [-{MAX_CURVATURE:g}, {MAX_CURVATURE:g}] 1/m ({CURVATURE_REASON})"


curvature: Check = with_schema(_curvature, minimum=-MAX_CURVATURE, maximum=MAX_CURVATURE)
"""Check: a curvature [1/m], ``|v| <= MAX_CURVATURE`` (NaN is refused too)."""


def first_outside(values: Any, check: Check) -> tuple[int, float, str] | None:
    """The first of ``values`` (any shape, flattened in C order) that ``check`` refuses, as
    ``(flat index, value, what it must be)``; None when all pass. Vectorized for the
    coordinate checks (one comparison per array), element by element for any other check."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    if check is coordinate:
        bad = ~(np.abs(flat) <= MAX_COORDINATE)
        if not bad.any():
            return None
        i = int(np.argmax(bad))
    else:
        i = next((k for k, v in enumerate(flat.tolist()) if check(v) is not None), -1)
        if i < 0:
            return None
    value = float(flat[i])
    return i, value, check(value) or ""


def covariance_problem(matrix: Any) -> str | None:
    """What a finite pose covariance ``(3, 3)`` [m^2, m^2, rad^2] must be when a variance
    exceeds :data:`MAX_VARIANCES` (``"variance [0][0] = 1e+300 must be <= 1e+14 m^2 ..."``),
    else None."""
    diag = np.diagonal(np.asarray(matrix, dtype=np.float64))
    for i, (variance, limit) in enumerate(zip(diag.tolist(), MAX_VARIANCES, strict=True)):
        if not variance <= limit:
            return (
                f"variance [{i}][{i}] = {variance:g} must be <= {limit:g} "
                f"{'rad^2' if i == 2 else 'm^2'} (standard deviations of at most "
                f"{MAX_LENGTH:g} m in x, y and one turn in yaw)"
            )
    return None


_JSON_TYPES = {float: "number", int: "integer", bool: "boolean", str: "string"}


def key_schema(key: Key) -> dict[str, Any]:
    """One key as JSON Schema: its JSON type, its default (when it has one) and the keywords
    its check declares (``check.schema``: bounds, choices; a check without them is not
    exported)."""
    out: dict[str, Any] = {"type": _JSON_TYPES[key.kind]}
    out.update(getattr(key.check, "schema", {}))
    if key.also:
        out = {"anyOf": [out, {"enum": list(key.also)}]}
    if key.default is not None:
        out["default"] = key.default
    return out


def object_schema(
    keys: Mapping[str, Key],
    required: Sequence[str] = (),
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A table of ``keys`` as a JSON Schema object (no other keys allowed), with the
    ``required`` ones and ``extra`` properties given as JSON Schema."""
    properties = {name: key_schema(key) for name, key in keys.items()}
    properties.update(extra or {})
    out: dict[str, Any] = {
        "type": "object",
        "properties": properties,
        "additionalProperties": False,
    }
    if required:
        out["required"] = list(required)
    return out
