"""Lane links of an OpenDRIVE road: which lane continues as which across its lane sections,
and the lane chains that follow them (package docstring of :mod:`utpp.roads.opendrive`,
"Lanes by link")."""

from __future__ import annotations

import math
import operator
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from utpp.roads.opendrive.checks import Discontinuity, border_jump, centre_gap
from utpp.roads.opendrive.records import (
    JOIN_TOLERANCE,
    REFERENCE_LINE,
    FloatArray,
    LaneChain,
    LaneSection,
    cubic_terms,
    last_at_or_before,
)
from utpp.roads.segments import S_TOLERANCE


class LaneLinks:
    """Lane links and lane chains of :class:`~utpp.roads.opendrive.road.Road` (a base of it;
    the station check ``_stations`` is the road's)."""

    id: str
    length: float
    lane_sections: tuple[LaneSection, ...]
    _section_starts: FloatArray
    _offset_starts: FloatArray
    _offset_coefs: FloatArray
    _forward: tuple[dict[int, int], ...]
    _backward: tuple[dict[int, int], ...]

    if TYPE_CHECKING:

        def _stations(self, s: ArrayLike) -> FloatArray: ...

    def _offset_limit(self, s: float, *, before: bool) -> float:
        """Lane offset [m] at ``s``: of the record ending there if ``before``."""
        side: Literal["left", "right"] = "left" if before else "right"
        k = int(np.searchsorted(self._offset_starts, s, side=side)) - 1
        if k < 0:
            return 0.0
        return float(cubic_terms(self._offset_coefs[k], np.asarray(s - self._offset_starts[k]))[0])

    def _borders(self, j: int, s: float, *, before: bool) -> dict[int, tuple[float, float]]:
        """Inner and outer border ``t`` [m] of the lanes of section ``j`` at station ``s``
        (of the records ending at ``s`` if ``before``); lanes from one without width records
        outwards are left out."""
        section = self.lane_sections[j]
        offset = self._offset_limit(s, before=before)
        borders: dict[int, tuple[float, float]] = {}
        for lanes, sign in ((section.left, 1.0), (section.right, -1.0)):
            t = offset
            for lane in lanes:
                width = lane._width_limit(s - section.s, before=before)
                if width is None:
                    break
                borders[lane.id] = (t, t + sign * width)
                t += sign * width
        return borders

    def _link_sections(
        self,
    ) -> tuple[tuple[dict[int, int], ...], tuple[dict[int, int], ...], list[Discontinuity]]:
        """Per section start: the lane each lane continues as (forward) and came from
        (backward), by the rules of the package docstring, and the lane-border jumps."""
        forward: list[dict[int, int]] = []
        backward: list[dict[int, int]] = []
        found: list[Discontinuity] = []
        for j in range(len(self.lane_sections) - 1):
            here, there = self.lane_sections[j], self.lane_sections[j + 1]
            s = float(there.s)
            end = self._borders(j, s, before=True)
            start = self._borders(j + 1, s, before=False)

            pairs = {
                (lane.id, k)
                for lane in here.lanes
                for k in lane.successors
                if lane.id and k and there.lane(k) is not None
            }
            pairs |= {
                (i, lane.id)
                for lane in there.lanes
                for i in lane.predecessors
                if lane.id and i and here.lane(i) is not None
            }
            ahead: dict[int, int] = {}
            behind: dict[int, int] = {}
            for i in sorted({i for i, _ in pairs}):
                candidates = sorted(k for i2, k in pairs if i2 == i)
                ahead[i] = min(candidates, key=lambda k: centre_gap(end.get(i), start.get(k)))
            for k in sorted({k for _, k in pairs}):
                candidates = sorted(i for i, k2 in pairs if k2 == k)
                behind[k] = min(candidates, key=lambda i: centre_gap(end.get(i), start.get(k)))
            linked = {i for i, _ in pairs}, {k for _, k in pairs}
            for lane in here.lanes:
                i = lane.id
                if i == 0 or i in linked[0] or i in linked[1] or there.lane(i) is None:
                    continue
                # no links either way: the same id continues if both borders join
                if border_jump(end.get(i), start.get(i)) <= JOIN_TOLERANCE:
                    ahead[i] = behind[i] = i
            # the centre lane has no link either: it continues where the lane offset joins
            offset_jump = self._offset_limit(s, before=True) - self._offset_limit(s, before=False)
            if abs(offset_jump) <= JOIN_TOLERANCE:
                ahead[0] = behind[0] = 0
            followed = set(ahead.items()) | {(i, k) for k, i in behind.items()}
            for i, k in sorted(followed, key=lambda pair: (-pair[0], -pair[1])):
                size = border_jump(end.get(i), start.get(k))
                if JOIN_TOLERANCE < size < math.inf:
                    where = f"from laneSection[{j}] lane {i} to laneSection[{j + 1}] lane {k}"
                    found.append(Discontinuity(self.id, s, "lane border jump", size, where))
            forward.append(ahead)
            backward.append(behind)
        return tuple(forward), tuple(backward), found

    def lane_chain(self, lane_id: int | str, s: float = 0.0) -> LaneChain:
        """Lane ``lane_id`` of the lane section containing station ``s``, followed by links.

        The chain extends backwards through predecessors and forwards through successors
        across the road's lane sections (package docstring, "Lanes by link") and ends where
        the lane begins or ends. Lane 0 is the centre lane (the reference line shifted by the
        lane offset), which ends where the lane offset jumps by more than
        :data:`JOIN_TOLERANCE` at a lane-section start; :data:`REFERENCE_LINE` is the
        reference line itself, on the whole road.

        Parameters
        ----------
        lane_id : int or str
            Id of the lane in the lane section containing ``s``, or :data:`REFERENCE_LINE`.
        s : float
            Road station [m] where the lane is named, in ``[0, length]``.

        Returns
        -------
        LaneChain

        Raises
        ------
        ValueError
            If ``s`` is out of range or that lane section has no lane ``lane_id``.
        """
        station = float(self._stations(s))
        n = len(self.lane_sections)
        if isinstance(lane_id, str):
            return self._reference_chain(lane_id)
        lane_id = operator.index(lane_id)
        named = max(int(np.searchsorted(self._section_starts, station, side="right")) - 1, 0)
        section = self.lane_sections[named]
        if lane_id != 0 and section.lane(lane_id) is None:
            raise ValueError(
                f"road {self.id}: lane_id {lane_id} is not in laneSection[{named}] "
                f"(s = {section.s:g} m), whose lanes are {list(section.lane_ids)}"
            )
        sections = [(named, lane_id)]
        j, i = named, lane_id
        while j > 0 and (k := self._backward[j - 1].get(i)) is not None:
            j, i = j - 1, k
            sections.insert(0, (j, i))
        j, i = named, lane_id
        while j < n - 1 and (k := self._forward[j].get(i)) is not None:
            j, i = j + 1, k
            sections.append((j, i))
        first, last = sections[0][0], sections[-1][0]
        s_start = 0.0 if first == 0 else float(self._section_starts[first])
        s_end = self.length if last == n - 1 else float(self._section_starts[last + 1])
        return LaneChain(self.id, tuple(sections), s_start, s_end)

    def _reference_chain(self, name: str) -> LaneChain:
        """The chain of :data:`REFERENCE_LINE` (``name`` must be it)."""
        if name != REFERENCE_LINE:
            raise ValueError(
                f"road {self.id}: lane_id {name!r} must be an integer lane id or "
                f"{REFERENCE_LINE!r} (the reference line)"
            )
        sections = tuple((j, 0) for j in range(len(self.lane_sections)))
        return LaneChain(self.id, sections, 0.0, self.length, reference=True)

    def _as_chain(self, lane: int | str | LaneChain) -> LaneChain:
        """A chain as given (checked against this road), for :data:`REFERENCE_LINE` the
        reference line, or for an ``int`` the lane of that id in every lane section (no
        link following)."""
        if isinstance(lane, str):
            return self._reference_chain(lane)
        if isinstance(lane, LaneChain):
            last = lane.sections[-1][0]
            if lane.road_id != self.id or last >= len(self.lane_sections):
                raise ValueError(
                    f"road {self.id}: the lane chain {lane} does not belong to this road "
                    f"({len(self.lane_sections)} lane sections)"
                )
            return lane
        lane_id = operator.index(lane)
        sections = tuple((j, lane_id) for j in range(len(self.lane_sections)))
        return LaneChain(self.id, sections, 0.0, self.length)

    def _chain_sections(self, s: FloatArray, chain: LaneChain) -> NDArray[np.intp]:
        """Index of the lane section of each flat station, within the chain's sections."""
        first, last = chain.sections[0][0], chain.sections[-1][0]
        return np.clip(last_at_or_before(self._section_starts, s), first, last)

    def _chain_stations(self, s: ArrayLike, chain: LaneChain) -> FloatArray:
        """Checked road stations within the chain's range (up to S_TOLERANCE outside)."""
        s = self._stations(s)
        if chain.s_start > 0.0 or chain.s_end < self.length:
            outside = (s < chain.s_start - S_TOLERANCE) | (s > chain.s_end + S_TOLERANCE)
            if np.any(outside):
                bad = float(s.reshape(-1)[np.argmax(outside.reshape(-1))])
                raise ValueError(f"road {self.id}: s = {bad!r} m is outside {chain}")
        return s
