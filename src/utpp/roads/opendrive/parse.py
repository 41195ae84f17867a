"""Safe parsing of OpenDRIVE XML into the records of :mod:`utpp.roads.opendrive.records`
(:mod:`defusedxml`: no DTD, no entity expansion, no external or network access); every problem
raises :class:`~utpp.roads.opendrive.records.OpenDriveError` naming the file, road, record and
attribute."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO, Final
from xml.etree.ElementTree import TreeBuilder
from xml.parsers import expat

from defusedxml import (
    DefusedXmlException,
    DTDForbidden,
    EntitiesForbidden,
    ExternalReferenceForbidden,
)

from utpp.roads.keys import (
    HEADING,
    LENGTH,
    MAX_LENGTH,
    WHERE_FLOATS,
    Check,
    coordinate,
    curvature,
    within,
)
from utpp.roads.opendrive.checks import metres
from utpp.roads.opendrive.records import (
    LENGTH_ROUNDING,
    GeometryRecord,
    Lane,
    LaneOffset,
    LaneSection,
    LaneWidth,
    OpenDriveError,
    RoadLink,
    length_tolerance,
)
from utpp.roads.opendrive.road import Road
from utpp.roads.segments import (
    S_TOLERANCE,
    ArcSegment,
    LineSegment,
    ParamPoly3Segment,
    Poly3Segment,
    Segment,
    SpiralSegment,
)

if TYPE_CHECKING:
    from xml.etree.ElementTree import Element

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_GEOMETRY_KINDS: Final[tuple[str, ...]] = ("line", "arc", "spiral", "poly3", "paramPoly3")
_NON_SHAPE_CHILDREN: Final[frozenset[str]] = frozenset({"userData", "include", "dataQuality"})
# the shared ranges (utpp.roads.keys) of the records' attributes: stations in [0, 1e7] m,
# positions and lateral offsets within 1e7 m, curvatures within 1e3 1/m
# (a station may round to S_TOLERANCE below 0, as the planView's first s may)
_STATION: Final[Check] = within(-S_TOLERANCE, MAX_LENGTH, "m", WHERE_FLOATS)
_S_AND_A: Final[tuple[Check, Check]] = (_STATION, coordinate)
_CURVATURES: Final[tuple[Check, Check]] = (curvature, curvature)


def road_id_of(element: Element, index: int, file: str) -> str:
    road_id = element.get("id")
    if road_id is None or not road_id.strip():
        raise OpenDriveError(f"{file}: road[{index}] (no id): attribute 'id' missing")
    return road_id


def iter_road_elements(path: Path) -> Iterator[tuple[int, Element]]:
    """``(index, element)`` of each ``<road>`` child of the root, parsed safely and streaming
    (:func:`iter_top_elements`); each element is dropped once the consumer moves on."""
    name = path.name
    index = 0
    with path.open("rb") as source:
        for depth, element in iter_top_elements(source, name):
            if depth == 0:
                check_root(element, name)
            elif local_name(element.tag) == "road":
                yield index, element
                index += 1
    if index == 0:
        raise OpenDriveError(f"{name}: no <road> records")


def check_root(root: Element, name: str) -> None:
    """Refuse a root element that is not ``<OpenDRIVE>``."""
    if local_name(root.tag) != "OpenDRIVE":
        raise OpenDriveError(f"{name}: root element is <{local_name(root.tag)}>, not <OpenDRIVE>")


# bytes read per call of the XML parser; a token longer than that (a comment, an attribute value)
# makes each later call read at least as much again as the token's part seen so far
CHUNK: Final[int] = 1 << 16


def iter_top_elements(source: BinaryIO, name: str) -> Iterator[tuple[int, Element]]:
    """The root element of an XML file (``(0, root)``, when it starts: its children not read yet)
    and then each child of the root when it is complete (``(1, child)``), in file order.

    Safe: a document type declaration (DTD) is refused when it starts, so no entity can be
    declared (no entity expansion, no external or network access), as by :mod:`defusedxml`'s
    ``forbid_dtd``. Each child is removed from the root once the consumer moves on, so memory
    holds the children of one read (:data:`CHUNK` bytes) at a time. The elements carry their
    tags (a namespaced one as ``uri}name``: compare :func:`local_name`), attributes and child
    elements; text and tails are not kept (OpenDRIVE records carry their data in attributes)
    and comments and processing instructions are skipped. Errors in
    the XML are raised after the elements that precede them (:class:`OpenDriveError`).

    The file is fed in reads of :data:`CHUNK` bytes, growing to the size of a token that spans
    reads (a 50 MB comment): the expat parser scans such a token again from its start at every
    read, which at a fixed read size takes a time quadratic in the token's length.
    """
    builder = TreeBuilder()
    parser = expat.ParserCreate(None, "}")
    top: list[Element] = []
    done: list[Element] = []

    def start_root(tag: str, attributes: dict[str, str]) -> None:
        top.append(builder.start(tag, attributes))
        parser.StartElementHandler = builder.start

    def end(tag: str) -> None:
        element = builder.end(tag)
        if top and len(top[0]) and top[0][-1] is element:
            done.append(element)

    def forbid_dtd(name: str, sysid: str | None, pubid: str | None, subset: bool) -> None:
        raise DTDForbidden(name, sysid, pubid)

    def forbid_entity(name: str, *args: object) -> None:
        raise EntitiesForbidden(name, *([None] * 5))

    def forbid_external(
        context: str, base: str | None, sysid: str | None, pubid: str | None
    ) -> int:
        raise ExternalReferenceForbidden(context, base, sysid, pubid)

    parser.StartElementHandler = start_root
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = forbid_dtd
    parser.EntityDeclHandler = forbid_entity
    parser.UnparsedEntityDeclHandler = forbid_entity
    parser.ExternalEntityRefHandler = forbid_external
    fed = 0
    size = CHUNK
    reported = False
    while True:
        data = source.read(size)
        error: OpenDriveError | None = None
        try:
            parser.Parse(data, not data)
        except expat.ExpatError as exc:
            error = OpenDriveError(f"{name}: not well-formed XML: {exc}")
        except DTDForbidden:
            raise OpenDriveError(
                f"{name}: XML document type declaration (DTD) rejected: DTDs and entities are "
                "not allowed"
            ) from None
        except EntitiesForbidden as exc:
            raise OpenDriveError(f"{name}: XML entity {exc.name!r} rejected: not allowed") from None
        except DefusedXmlException as exc:
            raise OpenDriveError(f"{name}: unsafe XML rejected: {exc}") from None
        if top and not reported:
            reported = True
            yield 0, top[0]
        if done:
            for element in done:
                yield 1, element
            del top[0][: len(done)]
            done.clear()
        if error is not None:
            raise error
        if not data:
            return
        fed += len(data)
        index = parser.CurrentByteIndex
        size = max(CHUNK, fed - index if index >= 0 else fed)


def local_name(tag: str) -> str:
    """Tag name without an XML namespace."""
    return tag.rpartition("}")[2]


def children(element: Element, tag: str) -> list[Element]:
    """The children whose :func:`local_name` is ``tag`` (a name without ``}``)."""
    suffix = "}" + tag
    return [child for child in element if child.tag == tag or child.tag.endswith(suffix)]


def _child(element: Element | None, tag: str) -> Element | None:
    if element is None:
        return None
    found = children(element, tag)
    return found[0] if found else None


def _text(element: Element, attribute: str, where: str) -> str:
    value = element.get(attribute)
    if value is None:
        raise OpenDriveError(f"{where}: attribute '{attribute}' missing")
    return value


def _number(
    element: Element,
    attribute: str,
    where: str,
    *,
    positive: bool = False,
    check: Check | None = None,
) -> float:
    """A finite float attribute (``> 0`` if ``positive``) that ``check`` allows (the shared
    ranges of :mod:`utpp.roads.keys`)."""
    text = _text(element, attribute, where)
    value = float(text) if _NUMBER.fullmatch(text.strip()) else math.nan
    if positive and not (math.isfinite(value) and value > 0.0):
        raise OpenDriveError(f"{where}: attribute '{attribute}' must be a number > 0, got {text!r}")
    if not math.isfinite(value):
        raise OpenDriveError(
            f"{where}: attribute '{attribute}' must be a finite number, got {text!r}"
        )
    problem = None if check is None else check(value)
    if problem is not None:
        raise OpenDriveError(f"{where}: attribute '{attribute}' = {text!r}: {problem}")
    return value


def _integer(element: Element, attribute: str, where: str) -> int:
    text = _text(element, attribute, where)
    if not _INTEGER.fullmatch(text.strip()):
        raise OpenDriveError(f"{where}: attribute '{attribute}' must be an integer, got {text!r}")
    return int(text)


def _numbers(
    element: Element, attributes: Sequence[str], where: str, checks: Sequence[Check | None] = ()
) -> list[float]:
    """The finite float ``attributes``, the first ones checked by ``checks`` in order (as
    :func:`_number` for each, which raises for the first one refused)."""
    padded = [*checks, *([None] * (len(attributes) - len(checks)))]
    values = []
    get, match, isfinite = element.get, _NUMBER.fullmatch, math.isfinite
    for attribute, check in zip(attributes, padded, strict=True):
        text = get(attribute)
        if text is not None and match(text.strip()):
            value = float(text)
            if isfinite(value) and (check is None or check(value) is None):
                values.append(value)
                continue
        values.append(_number(element, attribute, where, check=check))  # raises its error
    return values


def parse_road(element: Element, index: int, file: str) -> Road:
    road_id = road_id_of(element, index, file)
    where = f"{file}: road {road_id}"
    length = _number(element, "length", where, positive=True, check=LENGTH)
    geometries = _parse_plan_view(element, where, length)
    declared = None
    if abs(geometries[-1].end_s - length) > LENGTH_ROUNDING:  # within length_tolerance
        declared, length = length, geometries[-1].end_s
    lane_offsets, lane_sections = _parse_lanes(element, where)
    rule = element.get("rule", "RHT")
    if rule not in ("RHT", "LHT"):
        raise OpenDriveError(
            f"{where}: attribute 'rule' must be RHT or LHT (right- or left-hand traffic), "
            f"got {rule!r}"
        )
    link = _child(element, "link")
    try:
        return Road(
            id=road_id,
            name=element.get("name", ""),
            length=length,
            declared_length=declared,
            junction=element.get("junction", "-1"),
            geometries=geometries,
            lane_offsets=lane_offsets,
            lane_sections=lane_sections,
            predecessor=_parse_link(_child(link, "predecessor"), f"{where}: link <predecessor>"),
            successor=_parse_link(_child(link, "successor"), f"{where}: link <successor>"),
            rule=rule,
        )
    except ValueError as exc:
        raise OpenDriveError(f"{where}: {exc}") from None


def _parse_link(element: Element | None, where: str) -> RoadLink | None:
    if element is None:
        return None
    return RoadLink(
        element_type=_text(element, "elementType", where),
        element_id=_text(element, "elementId", where),
        contact_point=element.get("contactPoint"),
    )


def _parse_plan_view(element: Element, where: str, length: float) -> tuple[GeometryRecord, ...]:
    plan_view = _child(element, "planView")
    if plan_view is None:
        raise OpenDriveError(f"{where}: <planView> missing")
    geometries = children(plan_view, "geometry")
    if not geometries:
        raise OpenDriveError(f"{where}: <planView> has no <geometry> records")
    records = tuple(
        _parse_geometry(geometry, f"{where}: planView geometry[{i}]")
        for i, geometry in enumerate(geometries)
    )
    _check_stations(records, length, where)
    return records


def _parse_geometry(element: Element, where: str) -> GeometryRecord:
    shapes = [child for child in element if local_name(child.tag) not in _NON_SHAPE_CHILDREN]
    if not shapes:
        raise OpenDriveError(f"{where}: no geometry type (expected one of {_GEOMETRY_KINDS})")
    kind = local_name(shapes[0].tag)
    if kind not in _GEOMETRY_KINDS:
        raise OpenDriveError(
            f"{where}: unknown geometry type <{kind}> (expected one of {_GEOMETRY_KINDS})"
        )
    if len(shapes) > 1:
        raise OpenDriveError(f"{where} <{kind}>: more than one geometry type")
    where = f"{where} <{kind}>"
    shape = shapes[0]
    s = _number(element, "s", where, check=_STATION)
    pose = _numbers(element, ("x", "y", "hdg"), where, (coordinate, coordinate, HEADING))
    length = _number(element, "length", where, positive=True, check=LENGTH)
    try:
        return GeometryRecord(s, _make_segment(kind, shape, pose, length, where))
    except ValueError as exc:
        if isinstance(exc, OpenDriveError):
            raise
        raise OpenDriveError(f"{where}: {exc}") from None


def _make_segment(
    kind: str, shape: Element, pose: list[float], length: float, where: str
) -> Segment:
    x, y, hdg = pose
    if kind == "line":
        return LineSegment(x, y, hdg, length)
    if kind == "arc":
        return ArcSegment(x, y, hdg, length, _number(shape, "curvature", where, check=curvature))
    if kind == "spiral":
        curv_start, curv_end = _numbers(shape, ("curvStart", "curvEnd"), where, _CURVATURES)
        return SpiralSegment(x, y, hdg, length, curv_start, curv_end)
    if kind == "poly3":
        return Poly3Segment(x, y, hdg, length, *_numbers(shape, "abcd", where))
    names = ("aU", "bU", "cU", "dU", "aV", "bV", "cV", "dV")
    p_range = _text(shape, "pRange", where)
    if p_range not in ParamPoly3Segment.P_RANGES:
        raise OpenDriveError(
            f"{where}: attribute 'pRange' must be one of {ParamPoly3Segment.P_RANGES}, "
            f"got {p_range!r}"
        )
    a_u, b_u, c_u, d_u, a_v, b_v, c_v, d_v = _numbers(shape, names, where)  # one per name
    return ParamPoly3Segment(
        x, y, hdg, length, a_u, b_u, c_u, d_u, a_v, b_v, c_v, d_v, p_range=p_range
    )


def _check_stations(records: tuple[GeometryRecord, ...], length: float, where: str) -> None:
    """The records must tile ``[0, length]`` in s up to S_TOLERANCE, and end at ``length``
    within :func:`length_tolerance`."""
    if abs(records[0].s) > S_TOLERANCE:
        raise OpenDriveError(
            f"{where}: planView geometry[0]: attribute 's' must be 0, got {records[0].s!r}"
        )
    for i in range(1, len(records)):
        previous, record = records[i - 1], records[i]
        gap = record.s - previous.end_s
        if record.s < previous.s or gap > S_TOLERANCE:
            raise OpenDriveError(
                f"{where}: planView geometry[{i}]: attribute 's' = {record.s!r} does not follow "
                f"geometry[{i - 1}] (s + length = {previous.end_s!r})"
            )
    end = records[-1].end_s
    tolerance = length_tolerance(length)
    if abs(length - end) > tolerance:
        longer = "exceeds" if length > end else "falls short of"
        raise OpenDriveError(
            f"{where}: attribute 'length' = {length!r} m {longer} the end of the planView at "
            f"s = {end!r} m (geometry[{len(records) - 1}] s + length) by "
            f"{abs(length - end):.6g} m; must agree within {metres(tolerance)} (max(1 mm, "
            "1e-6 of the length))"
        )


def _parse_lanes(
    element: Element, where: str
) -> tuple[tuple[LaneOffset, ...], tuple[LaneSection, ...]]:
    lanes = _child(element, "lanes")
    if lanes is None:
        raise OpenDriveError(f"{where}: <lanes> missing")
    offsets = tuple(
        LaneOffset(
            *_numbers(record, ("s", "a", "b", "c", "d"), f"{where}: laneOffset[{i}]", _S_AND_A)
        )
        for i, record in enumerate(children(lanes, "laneOffset"))
    )
    sections = children(lanes, "laneSection")
    if not sections:
        raise OpenDriveError(f"{where}: <lanes> has no <laneSection>")
    return offsets, tuple(
        _parse_section(section, f"{where}: laneSection[{j}]") for j, section in enumerate(sections)
    )


def _parse_section(element: Element, where: str) -> LaneSection:
    s = _number(element, "s", where, check=_STATION)
    left = _parse_side(element, "left", where)
    right = _parse_side(element, "right", where)
    center = _parse_side(element, "center", where)
    if len(center) > 1:
        raise OpenDriveError(f"{where}: <center> has more than one lane")
    try:
        return LaneSection(
            s=s,
            left=tuple(sorted(left, key=lambda lane: lane.id)),
            center=center[0] if center else None,
            right=tuple(sorted(right, key=lambda lane: -lane.id)),
        )
    except ValueError as exc:
        raise OpenDriveError(f"{where}: {exc}") from None


def _parse_side(section: Element, side: str, where: str) -> list[Lane]:
    container = _child(section, side)
    if container is None:
        return []
    lanes = []
    for i, element in enumerate(children(container, "lane")):
        lane_id = _integer(element, "id", f"{where}: <{side}> lane[{i}]")
        lane_where = f"{where}: <{side}> lane {lane_id}"
        sign = {"left": 1, "right": -1, "center": 0}[side]
        if (lane_id > 0) - (lane_id < 0) != sign:
            raise OpenDriveError(f"{lane_where}: attribute 'id' has the wrong sign for <{side}>")
        lane_type = element.get("type", "none") if side == "center" else None
        if lane_type is None:
            lane_type = _text(element, "type", lane_where)
        widths = tuple(
            LaneWidth(
                *_numbers(
                    record, ("sOffset", "a", "b", "c", "d"), f"{lane_where}: width[{k}]", _S_AND_A
                )
            )
            for k, record in enumerate(children(element, "width"))
        )
        link = _child(element, "link")
        links = {
            kind: tuple(
                _integer(item, "id", f"{lane_where}: link <{kind}>[{m}]")
                for m, item in enumerate(children(link, kind) if link is not None else ())
            )
            for kind in ("predecessor", "successor")
        }
        try:
            lanes.append(Lane(lane_id, lane_type, widths, links["predecessor"], links["successor"]))
        except ValueError as exc:
            raise OpenDriveError(f"{where}: {exc}") from None
    return lanes
