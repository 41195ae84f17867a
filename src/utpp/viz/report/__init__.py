"""Interactive HTML reports of result folders (``utpp report``) and the replay data they
and ``utpp animate`` draw: see :mod:`utpp.viz.report.page` and :mod:`utpp.viz.report.replay`."""

from utpp.viz.report.page import folder_kind, report_data, write_report
from utpp.viz.report.replay import ReportError, lookahead_targets, replay_controller, road_outline

__all__ = [
    "ReportError",
    "folder_kind",
    "lookahead_targets",
    "replay_controller",
    "report_data",
    "road_outline",
    "write_report",
]
