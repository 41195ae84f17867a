"""Road geometry: directed centre lines that a vehicle tracks.

The names below load lazily (PEP 562): the roads need the compiled road kernels (numba), which
the experiment schema, reading the keys and map formats of :mod:`utpp.roads.keys` and
:mod:`utpp.roads.formats` only, does not.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from utpp import lazy_exports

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


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
