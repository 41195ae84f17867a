"""Road geometry: directed centre lines that a vehicle tracks."""

from utpp.roads.base import Lookahead, Road
from utpp.roads.circle import Circle
from utpp.roads.line import Line

__all__ = ["Circle", "Line", "Lookahead", "Road"]
