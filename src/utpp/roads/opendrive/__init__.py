"""Safe reader of ASAM OpenDRIVE (.xodr) road networks and their lane centre lines.

The reader parses with expat, refusing any DTD as :mod:`defusedxml` does (no entity expansion,
no external or network access), streaming (the XML of a road is dropped once the road is built)
and keeps the records a path tracker needs: the planView of each road (ASAM OpenDRIVE
1.8 section "Reference line", geometry records of :mod:`utpp.roads.segments`), its road links
("Road linkage"), its laneOffset records ("Lane offset") and its lane sections with the lane
widths ("Lane sections", "Lane width") and lane links ("Lane linkage"). Everything else
(elevation, objects, signals, junction definitions, road marks, user data) is ignored.

Any problem with a file (not well-formed XML, a DTD or entity, a missing or malformed required
record or attribute) raises :class:`OpenDriveError` with a one-line message naming the file, the
road, the record and the attribute, e.g.
``curves.xodr: road 1: planView geometry[2] <arc>: attribute 'curvature' missing``.
Record indices in messages count from 0 in file order.

Coordinates: x, y [m] in the file's inertial frame; the road frame has the station ``s`` [m]
along the reference line and the lateral coordinate ``t`` [m], positive to the left.

Lanes by link
-------------
A lane keeps its id only within one lane section: across sections it is renumbered where lanes
appear or end, and the ``<link>`` of each ``<lane>`` names its ``<predecessor>`` and
``<successor>`` in the neighbouring sections of the same road. A :class:`LaneChain` is one lane
followed by these links, one lane id per lane section (:meth:`Road.lane_chain`, which names the
lane by its id in the section containing a given station). Between sections ``j`` and ``j + 1``:

* a lane's ``<successor id>`` or the next lane's ``<predecessor id>`` connects the two (either
  side suffices; of several candidates, the one whose centre line is nearest at the section
  start is followed, so a split or merge continues straight on);
* a lane without any link information at that section start (it names no successor, and no
  lane of the next section names it as predecessor) continues as the lane with the same id in
  the next section only if that lane has no link information either and both borders of the
  two lanes meet within :data:`JOIN_TOLERANCE`. This is how the CARLA towns are written: their
  lanes of type ``none`` carry no ``<link>`` (220 such section starts in Town03: 198 join
  within 1 mm and continue, 22 jump by 0.1-2.9 m and end), while esmini treats an absent link
  as no connection (esmini's two_plus_one.xodr links every lane);
* otherwise the lane ends at the section start (or begins there, seen backwards), and so does
  its chain: a chain covers the road stations ``[s_start, s_end]`` of its sections only.

Lane ids given as a plain ``int`` to the evaluation methods (:meth:`Road.lane_center`,
:meth:`Road.lane_frame`, ...) mean the lane numbered so in the lane section of each station,
without following links; pass a :class:`LaneChain` to evaluate a lane that is renumbered.

Lane 0 is the centre lane, as in ASAM OpenDRIVE: the reference line shifted by the lane offset
(``t = laneOffset(s)``), with no width. It has no ``<link>`` either, so its chain continues
into the next lane section only where the lane offset does not jump there by more than
:data:`JOIN_TOLERANCE` (CARLA shifts it at some section starts, see "Discontinuities"). The
reference line itself (``t = 0``) is :data:`REFERENCE_LINE` (``"reference"``), accepted
wherever a lane id is (:meth:`Road.lane_chain`, the evaluation methods).

Validation
----------
Besides the record syntax, reading checks two things that would make the lanes wrong:

* lane widths: each ``<width>`` polynomial must stay ``>= -``:data:`JOIN_TOLERANCE` over the
  stations it covers (its minimum found analytically, at the ends of the interval or where
  the derivative of the cubic vanishes); a negative width puts the lane's outer border on the
  other side of its inner one, and :class:`OpenDriveError` names the road, lane section,
  lane, record, the station and the width there;
* the road length: the ``length`` attribute must equal the end of the planView (the sum of
  its record lengths) within :func:`length_tolerance` = max(:data:`JOIN_TOLERANCE`, 1e-6 of
  the length), else :class:`OpenDriveError` (before, a longer planView was silently cut at
  ``length``). A mismatch within the tolerance but over :data:`LENGTH_ROUNDING` = 1 um is
  reported once as a ``length mismatch`` (below) and the planView's end is used as the
  road's length, as esmini does.

Discontinuities
---------------
Reading checks the joints that make a centre line jump and reports each finding once, as an
:class:`OpenDriveWarning` (``read_opendrive(..., strict=True)`` refuses the file instead):

* planView: the end of each geometry record (at the start station of the next one) must meet
  the start of the next record within :data:`JOIN_TOLERANCE` = 1 mm in position and
  :data:`KINK_TOLERANCE_DEG` = 0.5 deg in heading;
* laneOffset: the offset at a record start must equal the preceding record's value there (0
  before the first record) within 1 mm. A jump at the start of a lane section is not reported
  by itself: CARLA shifts the lane offset there by the width of a lane it inserts next to the
  centre lane (61 times in Town03), and the lanes that continue are checked by the next rule;
* lane links: both borders of a lane and of the lane it continues as in the next lane section
  (as followed by :meth:`Road.lane_chain`) must meet within 1 mm at the section start;
* road length: a ``length`` attribute that differs from the end of the planView by more than
  :data:`LENGTH_ROUNDING` (and at most the tolerance of "Validation" above); the planView's
  end is used. Not a jump of the geometry, but strict mode refuses it too: the file's own
  length is replaced.

Gaps in the station ``s`` between planView records (more than
:data:`utpp.roads.segments.S_TOLERANCE`) remain errors (:class:`OpenDriveError`): stations in
such a gap would belong to no record.

Big maps
--------
:func:`read_opendrive` builds every road (keeping the roads, not the XML). For big maps,
:func:`stream_roads` yields the roads one at a time (the XML of each ``<road>`` dropped once
it is built) and :func:`scan_opendrive` reads only the road ids in one streaming pass and
builds the roads asked for (:class:`LazyOpenDriveNetwork`); all three use the same safe
streaming parser (:func:`utpp.roads.opendrive.parse.iter_top_elements`) and run the validation
and the discontinuity checks above on each road they build, and only on those.
"""

from utpp.roads.opendrive.checks import Discontinuity, report_discontinuities
from utpp.roads.opendrive.network import OpenDriveNetwork, follow_successors
from utpp.roads.opendrive.reader import (
    LazyOpenDriveNetwork,
    read_opendrive,
    scan_opendrive,
    stream_roads,
)
from utpp.roads.opendrive.records import (
    JOIN_TOLERANCE,
    KINK_TOLERANCE_DEG,
    LENGTH_ROUNDING,
    REFERENCE_LINE,
    GeometryRecord,
    Lane,
    LaneChain,
    LaneOffset,
    LaneSection,
    LaneWidth,
    OpenDriveError,
    OpenDriveWarning,
    RoadLink,
    RoadSummary,
    SampledLane,
    length_tolerance,
)
from utpp.roads.opendrive.road import Road
from utpp.roads.opendrive.routes import RouteLeg, RouteNetwork

__all__ = [
    "JOIN_TOLERANCE",
    "KINK_TOLERANCE_DEG",
    "LENGTH_ROUNDING",
    "REFERENCE_LINE",
    "Discontinuity",
    "GeometryRecord",
    "Lane",
    "LaneChain",
    "LaneOffset",
    "LaneSection",
    "LaneWidth",
    "LazyOpenDriveNetwork",
    "OpenDriveError",
    "OpenDriveNetwork",
    "OpenDriveWarning",
    "Road",
    "RoadLink",
    "RoadSummary",
    "RouteLeg",
    "RouteNetwork",
    "SampledLane",
    "follow_successors",
    "length_tolerance",
    "read_opendrive",
    "report_discontinuities",
    "scan_opendrive",
    "stream_roads",
]
