"""Road geometry: directed centre lines that a vehicle tracks.

The names below load lazily (PEP 562): the roads need the compiled road kernels (numba), which
the experiment schema, reading the keys and map formats of :mod:`utpp.roads.keys` and
:mod:`utpp.roads.formats` only, does not.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from utpp.roads.base import Lookahead, Road
    from utpp.roads.circle import Circle
    from utpp.roads.line import Line

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    "Circle": "utpp.roads.circle",
    "Line": "utpp.roads.line",
    "Lookahead": "utpp.roads.base",
    "Road": "utpp.roads.base",
}

__all__ = [
    "Circle",
    "Line",
    "Lookahead",
    "Road",
]


def __getattr__(name: str) -> Any:
    """Import the public ``name`` from its module on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'utpp.roads' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    """The module's attributes, the public names not yet loaded included."""
    return sorted({*globals(), *_EXPORTS})
