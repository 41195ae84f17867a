"""The roads of one OpenDRIVE file (:class:`OpenDriveNetwork`) and the road-to-road walk
:func:`follow_successors`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from utpp.roads.opendrive.checks import Discontinuity
from utpp.roads.opendrive.road import Road


@dataclass(frozen=True)
class OpenDriveNetwork:
    """The roads read from one OpenDRIVE file.

    Parameters
    ----------
    path : pathlib.Path
        The file read.
    roads : tuple of Road
        Roads in file order, with unique ids.
    """

    path: Path
    roads: tuple[Road, ...]

    _index: dict[str, Road] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index: dict[str, Road] = {}
        for road in self.roads:
            if road.id in index:
                raise ValueError(f"duplicate road id {road.id!r}")
            index[road.id] = road
        object.__setattr__(self, "_index", index)

    @property
    def road_ids(self) -> tuple[str, ...]:
        """Road ids in file order."""
        return tuple(self._index)

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """:attr:`Road.discontinuities` of every road, in file order."""
        return tuple(d for road in self.roads for d in road.discontinuities)

    def warning_lines(self) -> list[str]:
        """One line per discontinuity: ``FILE: road ID, s = S m: KIND SIZE WHERE``."""
        return [f"{self.path.name}: {d}" for d in self.discontinuities]

    def __contains__(self, road_id: object) -> bool:
        return road_id in self._index

    def road(self, road_id: str) -> Road:
        """The road with id ``road_id``.

        Raises
        ------
        KeyError
            If there is no such road; the message lists the available ids.
        """
        try:
            return self._index[road_id]
        except KeyError:
            available = ", ".join(self._index)
            raise KeyError(
                f"road_id {road_id!r} not in {self.path.name}; available road ids: {available}"
            ) from None


def follow_successors(network: OpenDriveNetwork, road_id: str) -> list[str]:
    """Optional route helper: road ids reached by following road-to-road links.

    Starts at ``road_id`` and follows ``successor`` links of element type ``road``. A link
    entering the next road at its ``end`` contact point means that road is driven against
    its s direction, so the walk continues with that road's ``predecessor`` link. The walk
    stops at a link to a junction, a missing link, a link to a road not in the network, or a
    road already on the route (loops).

    Parameters
    ----------
    network : OpenDriveNetwork
        The network.
    road_id : str
        Id of the first road.

    Returns
    -------
    list of str
        Road ids in driving order, starting with ``road_id``.
    """
    road = network.road(road_id)
    route = [road.id]
    forward = True
    while True:
        link = road.successor if forward else road.predecessor
        if link is None or link.element_type != "road" or link.element_id not in network:
            return route
        if link.element_id in route:
            return route
        road = network.road(link.element_id)
        route.append(road.id)
        forward = link.contact_point != "end"
