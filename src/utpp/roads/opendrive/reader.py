"""Reading OpenDRIVE files: the whole file (:func:`read_opendrive`), one road at a time
(:func:`stream_roads`), or the road ids with the roads built when asked for
(:func:`scan_opendrive`, :class:`LazyOpenDriveNetwork`)."""

from __future__ import annotations

import os
import warnings
from collections.abc import Collection, Iterator, Sequence
from pathlib import Path

from utpp.roads.opendrive.checks import Discontinuity
from utpp.roads.opendrive.network import OpenDriveNetwork
from utpp.roads.opendrive.parse import (
    check_root,
    iter_road_elements,
    iter_top_elements,
    local_name,
    parse_road,
    road_id_of,
)
from utpp.roads.opendrive.records import OpenDriveError, OpenDriveWarning
from utpp.roads.opendrive.road import Road


def read_opendrive(
    path: str | os.PathLike[str], *, strict: bool = False, warn: bool = True
) -> OpenDriveNetwork:
    """Read an ASAM OpenDRIVE file.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.
    strict : bool
        Refuse a file with discontinuities (package docstring, "Discontinuities"): planView
        gaps over :data:`JOIN_TOLERANCE` = 1 mm or kinks over :data:`KINK_TOLERANCE_DEG` =
        0.5 deg, laneOffset jumps over 1 mm (except at lane-section starts), lane-border jumps
        over 1 mm between linked lanes of consecutive lane sections, and road lengths that
        differ from the end of their planView by more than :data:`LENGTH_ROUNDING` = 1 um.
    warn : bool
        Without ``strict``, issue one :class:`OpenDriveWarning` per discontinuity (the
        message is :meth:`OpenDriveNetwork.warning_lines`); they are always available as
        :attr:`OpenDriveNetwork.discontinuities`.

    Returns
    -------
    OpenDriveNetwork

    Raises
    ------
    OpenDriveError
        If the file is not well-formed XML, has a DTD or entities, is not an OpenDRIVE
        document or misses or malforms a record or attribute that is read, has a negative
        lane width or a road length that disagrees with its planView (package docstring,
        "Validation"); with ``strict``, also if it has a discontinuity (the message names the
        first one and the count).
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    name = path.name
    # streaming, keeping the roads and not the XML; an error of the records is raised once the
    # XML has been read to its end, so an XML error anywhere in the file comes first
    roads: list[Road] = []
    seen: set[str] = set()
    problem: OpenDriveError | None = None
    index = 0
    with path.open("rb") as source:
        for depth, element in iter_top_elements(source, name):
            if problem is not None:
                continue
            try:
                if depth == 0:
                    check_root(element, name)
                elif local_name(element.tag) == "road":
                    road = parse_road(element, index, name)
                    index += 1
                    if road.id in seen:
                        raise OpenDriveError(f"{name}: road {road.id}: duplicate road id")
                    seen.add(road.id)
                    roads.append(road)
            except OpenDriveError as exc:
                problem = exc
    if problem is not None:
        raise problem
    if not roads:
        raise OpenDriveError(f"{name}: no <road> records")
    network = OpenDriveNetwork(path, tuple(roads))
    lines = network.warning_lines()
    if strict and lines:
        more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
        raise OpenDriveError(f"{lines[0]}{more}; refused by strict mode")
    if warn:
        for line in lines:
            warnings.warn(line, OpenDriveWarning, stacklevel=2)
    return network


# -- streaming reader (big maps) ------------------------------------------------------------


def stream_roads(path: str | os.PathLike[str]) -> Iterator[Road]:
    """The roads of an OpenDRIVE file in file order, parsed one ``<road>`` at a time.

    The file is read with the safe streaming parser
    (:func:`~utpp.roads.opendrive.parse.iter_top_elements`: no DTD, no entities, no external
    access) and each ``<road>`` element is dropped once its
    :class:`Road` is built, so memory stays that of one road (plus the caller's). Each road is
    validated as by :func:`read_opendrive`, which raises the same :class:`OpenDriveError`;
    discontinuities are not reported here (see :attr:`Road.discontinuities`). As the file is
    not parsed first, a road error is raised before a syntax error later in the file.
    """
    path = Path(path)
    seen: set[str] = set()
    for index, element in iter_road_elements(path):
        road = parse_road(element, index, path.name)
        if road.id in seen:
            raise OpenDriveError(f"{path.name}: road {road.id}: duplicate road id")
        seen.add(road.id)
        yield road


class LazyOpenDriveNetwork:
    """The road ids of one OpenDRIVE file, with each :class:`Road` built when first asked for.

    Made by :func:`scan_opendrive`. It answers as :class:`OpenDriveNetwork` does
    (:attr:`road_ids`, ``in``, :meth:`road`), but only the roads built so far
    (:attr:`built_ids`) are parsed, validated and checked for discontinuities: those of a road
    are checked (``strict`` refuses it, ``warn`` issues its warnings) when it is built, and
    :attr:`discontinuities` and :meth:`warning_lines` cover the built roads only. Building a
    road not built during the scan reads the file again (streaming) up to that road.
    """

    def __init__(
        self, path: Path, road_ids: tuple[str, ...], *, strict: bool = False, warn: bool = True
    ) -> None:
        self.path = path
        self._ids = road_ids
        self._index = {road_id: i for i, road_id in enumerate(road_ids)}
        self._built: dict[str, Road] = {}
        self._strict = strict
        self._warn = warn

    @property
    def road_ids(self) -> tuple[str, ...]:
        """Road ids in file order."""
        return self._ids

    @property
    def built_ids(self) -> tuple[str, ...]:
        """Ids of the roads built so far, in file order."""
        return tuple(i for i in self._ids if i in self._built)

    @property
    def roads(self) -> tuple[Road, ...]:
        """Every road in file order (builds the roads not built yet)."""
        missing = [i for i in self._ids if i not in self._built]
        if missing:
            self._build(set(missing))
        return tuple(self._built[i] for i in self._ids)

    @property
    def discontinuities(self) -> tuple[Discontinuity, ...]:
        """:attr:`Road.discontinuities` of the built roads, in file order."""
        return tuple(d for i in self.built_ids for d in self._built[i].discontinuities)

    def warning_lines(self) -> list[str]:
        """One line per discontinuity of the built roads, as
        :meth:`OpenDriveNetwork.warning_lines`."""
        return [f"{self.path.name}: {d}" for d in self.discontinuities]

    def __contains__(self, road_id: object) -> bool:
        return road_id in self._index

    def road(self, road_id: str) -> Road:
        """The road with id ``road_id``, built (and kept) on first use.

        Raises
        ------
        KeyError
            If there is no such road; the message lists the available ids.
        OpenDriveError
            If the road is malformed, or with ``strict`` has a discontinuity.
        """
        if road_id not in self._index:
            available = ", ".join(self._ids)
            raise KeyError(
                f"road_id {road_id!r} not in {self.path.name}; available road ids: {available}"
            )
        if road_id not in self._built:
            self._build({road_id})
        return self._built[road_id]

    def _build(self, wanted: set[str]) -> None:
        found: list[Road] = []
        for index, element in iter_road_elements(self.path):
            road_id = road_id_of(element, index, self.path.name)
            if road_id in wanted:
                found.append(parse_road(element, index, self.path.name))
                wanted.discard(road_id)
                if not wanted:
                    break
        self._add(found)

    def _add(self, roads: Sequence[Road]) -> None:
        """Check the new roads (strict, warn) and keep them."""
        lines = [f"{self.path.name}: {d}" for road in roads for d in road.discontinuities]
        if self._strict and lines:
            more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
            raise OpenDriveError(f"{lines[0]}{more}; refused by strict mode")
        for road in roads:
            self._built[road.id] = road
        if self._warn:
            for line in lines:
                warnings.warn(line, OpenDriveWarning, stacklevel=4)


def scan_opendrive(
    path: str | os.PathLike[str],
    build: Collection[str] = (),
    *,
    first: bool = False,
    strict: bool = False,
    warn: bool = True,
) -> LazyOpenDriveNetwork:
    """Read the road ids of an OpenDRIVE file in one streaming pass, building only some roads.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xodr`` file.
    build : collection of str
        Ids of the roads to build during the pass (ids not in the file are ignored).
    first : bool
        Also build the first road of the file.
    strict, warn : bool
        As for :func:`read_opendrive`, for each road when it is built.

    Returns
    -------
    LazyOpenDriveNetwork

    Raises
    ------
    OpenDriveError
        As :func:`read_opendrive` for the file (syntax, DTD or entities, root element, no
        roads, a road without id, duplicate ids) and for the roads built; the other roads are
        not validated.
    OSError
        If the file cannot be read.
    """
    path = Path(path)
    name = path.name
    wanted = set(build)
    ids: list[str] = []
    seen: set[str] = set()
    built: list[Road] = []
    for index, element in iter_road_elements(path):
        road_id = road_id_of(element, index, name)
        if road_id in seen:
            raise OpenDriveError(f"{name}: road {road_id}: duplicate road id")
        seen.add(road_id)
        ids.append(road_id)
        if road_id in wanted or (first and index == 0):
            built.append(parse_road(element, index, name))
    network = LazyOpenDriveNetwork(path, tuple(ids), strict=strict, warn=warn)
    network._add(built)
    return network
