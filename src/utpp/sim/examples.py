"""The experiment files and maps that ship inside the package.

They are package data (``utpp/data/examples`` and ``utpp/data/maps``, each map folder with its
``LICENSE`` and origin), found with :mod:`importlib.resources`, so they are there after a plain
``pip install`` as in a checkout.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["DATA", "EXAMPLES", "MAPS"]

DATA = Path(str(files("utpp").joinpath("data")))
"""The package's data folder (a wheel installs it unpacked, so it is a real folder)."""
EXAMPLES = DATA / "examples"
"""The bundled experiment files (``*.toml``) and the waypoint files they use."""
MAPS = DATA / "maps"
"""The bundled maps: ``opendrive/``, ``commonroad/``, ``lanelet2/``, each with licences."""
