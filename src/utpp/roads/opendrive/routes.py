"""Routes of lanes through an OpenDRIVE network: road and junction connectivity
(:class:`RouteNetwork`) and the legs of a route (:class:`RouteLeg`)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from utpp.errors import RouteError
from utpp.roads.opendrive.network import OpenDriveNetwork
from utpp.roads.opendrive.records import LaneChain
from utpp.roads.opendrive.road import Road


@dataclass(frozen=True)
class RouteLeg:
    """One road of an OpenDRIVE route: a lane followed by its links, driven one way.

    Parameters
    ----------
    road_id : str
        The road.
    chain : LaneChain
        The lane on this road (:meth:`Road.lane_chain`), named at the road end where the
        route enters it.
    forward : bool
        True if the route drives the road in increasing ``s``.
    """

    road_id: str
    chain: LaneChain
    forward: bool

    @property
    def entry_lane(self) -> int:
        """The lane id at the road end where the route enters the road."""
        return self.chain.lane_ids[0] if self.forward else self.chain.lane_ids[-1]

    @property
    def exit_lane(self) -> int:
        """The lane id at the road end where the route leaves the road."""
        return self.chain.lane_ids[-1] if self.forward else self.chain.lane_ids[0]

    def __str__(self) -> str:
        way = "+s" if self.forward else "-s"
        return f"road {self.road_id} lane {self.entry_lane} ({way})"


class RouteNetwork:
    """Road and junction connectivity of an OpenDRIVE network, for routes of lanes.

    A road's end connects to a road named by its ``<link>`` at that end (contact point
    ``start``: the next road is driven in increasing ``s``; ``end``: decreasing), or, where
    the link names a junction, to each road of that junction (``junction`` attribute) whose
    own ``<predecessor>`` / ``<successor>`` names the road at that contact end. The lane
    continues across the joint as the lane named by the exit lane's ``<successor>`` (driving
    forward) or ``<predecessor>`` (backward) where the link is to the next road itself, or as
    the lane of the next road's entry lane section whose ``<predecessor>`` / ``<successor>``
    names the exit lane where the next road's link names this road (connecting roads of
    junctions carry these); of several, the one whose centre line is nearest to the exit
    point. Junction ``<connection>`` records are not read: the connecting roads' own links
    carry the same information in the maps of this project (CARLA, esmini).
    """

    def __init__(self, network: OpenDriveNetwork) -> None:
        self.network = network
        members: dict[str, list[Road]] = {}
        for road in network.roads:
            if road.junction != "-1":
                members.setdefault(road.junction, []).append(road)
        self._members = members

    def _road(self, road_id: str) -> Road:
        if road_id not in self.network:
            raise RouteError(
                f"{self.network.path.name}: route: no road {road_id!r}; roads: "
                + ", ".join(self.network.road_ids)
            )
        return self.network.road(road_id)

    def _next_roads(self, road: Road, forward: bool) -> list[tuple[Road, bool]]:
        """Roads reachable from the exit end of ``road``, each with its direction."""
        link = road.successor if forward else road.predecessor
        end = "end" if forward else "start"
        out: list[tuple[Road, bool]] = []
        if link is not None and link.element_type == "road" and link.element_id in self.network:
            out.append((self.network.road(link.element_id), link.contact_point != "end"))
        elif link is not None and link.element_type == "junction":
            for other in self._members.get(link.element_id, []):
                for back, fwd in ((other.predecessor, True), (other.successor, False)):
                    if (
                        back is not None
                        and back.element_type == "road"
                        and back.element_id == road.id
                        and back.contact_point in (None, end)
                    ):
                        out.append((other, fwd))
        return out

    def _entry_lanes(self, leg: RouteLeg, road: Road, nxt: Road, fwd: bool) -> list[int]:
        """Lanes of ``nxt`` (at its entry end) the exit lane of ``leg`` continues as."""
        e = leg.exit_lane
        exit_section = road.lane_sections[-1 if leg.forward else 0]
        entry_section = nxt.lane_sections[0 if fwd else -1]
        link = road.successor if leg.forward else road.predecessor
        found: set[int] = set()
        lane = exit_section.lane(e)
        direct = link is not None and link.element_type == "road" and link.element_id == nxt.id
        if lane is not None and direct:
            named = lane.successors if leg.forward else lane.predecessors
            found |= {k for k in named if k and entry_section.lane(k) is not None}
        back = nxt.predecessor if fwd else nxt.successor
        if back is not None and back.element_type == "road" and back.element_id == road.id:
            for other in entry_section.lanes:
                named = other.predecessors if fwd else other.successors
                if other.id and e in named:
                    found.add(other.id)
        if len(found) > 1:
            s_exit = road.length if leg.forward else 0.0
            x, y, _, _ = road.lane_center(np.array(s_exit), leg.chain)
            s_in = np.array(0.0 if fwd else nxt.length)

            def gap(k: int) -> float:
                xk, yk, _, _ = nxt.lane_center(s_in, k)
                return math.hypot(float(xk - x), float(yk - y))

            return sorted(found, key=lambda k: (gap(k), abs(k)))
        return sorted(found)

    def leg(self, road_id: str, lane_id: int, forward: bool) -> RouteLeg:
        """The lane ``lane_id`` of a road, named at the end where a route enters it."""
        road = self._road(road_id)
        if isinstance(lane_id, str) or lane_id == 0:
            raise RouteError(
                f"road {road_id}: a route follows a lane by its lane links; lane_id must be a "
                f"non-zero lane id, got {lane_id!r} (the centre lane and the reference line "
                "carry no links)"
            )
        section = road.lane_sections[0 if forward else -1]
        if section.lane(lane_id) is None:
            where = "first" if forward else "last"
            raise RouteError(
                f"road {road_id}: lane {lane_id} is not in the {where} lane section, where the "
                f"route enters the road driving {'+s' if forward else '-s'} (lanes: "
                f"{list(section.lane_ids)})"
            )
        chain = road.lane_chain(lane_id, 0.0 if forward else road.length)
        return RouteLeg(road.id, chain, forward)

    def successors(self, leg: RouteLeg) -> list[RouteLeg]:
        """The legs a route can continue with after ``leg`` (none if its lane ends early)."""
        road = self.network.road(leg.road_id)
        if (leg.chain.s_end < road.length) if leg.forward else (leg.chain.s_start > 0.0):
            return []
        out = []
        for nxt, fwd in self._next_roads(road, leg.forward):
            for k in self._entry_lanes(leg, road, nxt, fwd)[:1]:
                out.append(RouteLeg(nxt.id, nxt.lane_chain(k, 0.0 if fwd else nxt.length), fwd))
        return out

    def start_direction(self, road_id: str, lane_id: int, following: str | None) -> bool:
        """Whether a route starting in lane ``lane_id`` of ``road_id`` drives the road in
        increasing ``s``: the lane's direction of travel (:meth:`Road.travels_forward`: under
        right-hand traffic the lanes right of the centre, ids < 0, forward), for ``route_to``
        and an explicit route alike.

        Raises
        ------
        RouteError
            When the next road of an explicit route (``following``) is linked only to the
            end the lane drives away from: the route would drive the lane against its
            direction of travel.
        """
        road = self._road(road_id)
        if isinstance(lane_id, str) or lane_id == 0:
            return True  # refused by leg(): a route follows a lane by its links
        forward = road.travels_forward(lane_id)
        if following is not None:
            ends = [
                fwd
                for fwd in (True, False)
                if following in {r.id for r, _ in self._next_roads(road, fwd)}
            ]
            if ends == [not forward]:
                side = "right" if lane_id < 0 else "left"
                rule = "right-hand" if road.rule == "RHT" else "left-hand"
                end = "end" if ends[0] else "start"
                raise RouteError(
                    f"route: lane {lane_id} of road {road_id} is driven in "
                    f"{'+s' if forward else '-s'} ({side} of the centre line, {rule} traffic), "
                    f"but road {following} is linked to the {end} of road {road_id}: the "
                    "route would drive the lane against its direction of travel; give "
                    f"lane_id = {-lane_id} (the lane driven toward road {following}) or the "
                    "roads in driving order"
                )
        return forward

    def route(self, road_ids: Sequence[str], lane_id: int) -> tuple[RouteLeg, ...]:
        """The legs of a route through the roads ``road_ids`` in driving order, starting in
        lane ``lane_id`` of the first road.

        Raises
        ------
        RouteError
            Naming the first break: an unknown road, a road not linked to the next one
            (directly or through a junction), a lane without a lane link into the next road,
            or a lane that ends before the end of its road.
        """
        ids = [str(r) for r in road_ids]
        if not ids:
            raise RouteError("route: names no road")
        for r in ids:
            self._road(r)
        forward = self.start_direction(ids[0], lane_id, ids[1] if len(ids) > 1 else None)
        legs = [self.leg(ids[0], lane_id, forward)]
        for name in ids[1:]:
            here = legs[-1]
            road = self.network.road(here.road_id)
            if not any(nxt.id == name for nxt, _ in self._next_roads(road, here.forward)):
                end = "end" if here.forward else "start"
                raise RouteError(
                    f"route breaks after {here}: its {end} does not link to road {name} "
                    "(directly or through a junction)"
                )
            if (here.chain.s_end < road.length) if here.forward else (here.chain.s_start > 0.0):
                raise RouteError(
                    f"route breaks after {here}: the lane ends inside the road ({here.chain}), "
                    f"before it reaches road {name}"
                )
            nxt = [leg for leg in self.successors(here) if leg.road_id == name]
            if not nxt:
                raise RouteError(
                    f"route breaks after {here}: lane {here.exit_lane} has no lane link into "
                    f"road {name}"
                )
            legs.append(nxt[0])
        return tuple(legs)

    def shortest_route(self, road_id: str, lane_id: int, target: str) -> tuple[RouteLeg, ...]:
        """The shortest route (sum of the lane lengths in reference-line stations) from lane
        ``lane_id`` of ``road_id`` to any lane of road ``target`` (Dijkstra's algorithm over
        the legs, so every route found is drivable by lane links).

        Raises
        ------
        RouteError
            If ``target`` is no road or cannot be reached.
        """
        self._road(target)
        start = self.leg(str(road_id), lane_id, self.start_direction(str(road_id), lane_id, None))
        key = (start.road_id, start.forward, start.entry_lane)
        best: dict[tuple[str, bool, int], float] = {key: 0.0}
        back: dict[tuple[str, bool, int], tuple[tuple[str, bool, int], RouteLeg] | None] = {
            key: None
        }
        legs = {key: start}
        heap: list[tuple[float, int, tuple[str, bool, int]]] = [(0.0, 0, key)]
        count = 1
        while heap:
            cost, _, k = heapq.heappop(heap)
            if cost > best[k]:
                continue
            leg = legs[k]
            if leg.road_id == target and k != key:
                out = [leg]
                while (prev := back[k]) is not None:
                    k, leg = prev[0], legs[prev[0]]
                    out.append(leg)
                return tuple(reversed(out))
            if leg.road_id == target:  # the start is on the target road
                return (leg,)
            for nxt in self.successors(leg):
                nk = (nxt.road_id, nxt.forward, nxt.entry_lane)
                c = cost + leg.chain.length
                if c < best.get(nk, math.inf):
                    best[nk], back[nk], legs[nk] = c, (k, nxt), nxt
                    heapq.heappush(heap, (c, count, nk))
                    count += 1
        raise RouteError(
            f"route_to = {target!r}: road {target} cannot be reached from {start} by lane links"
        )
