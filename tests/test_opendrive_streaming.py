"""The OpenDRIVE reader's streaming parser: reads that grow over a long token, no XML tree kept,
the order of errors, and an OpenDRIVE listing that loads neither numba nor matplotlib.

Counts (reads, children held), not times: the speed figures are ``bench/opendrive_read.py``'s.
"""

from __future__ import annotations

import io
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from utpp.roads.opendrive import (
    OpenDriveError,
    OpenDriveWarning,
    read_opendrive,
    scan_opendrive,
    stream_roads,
)
from utpp.roads.opendrive.parse import CHUNK, iter_top_elements
from utpp.sim.examples import MAPS

CURVES = MAPS / "opendrive" / "esmini" / "curves.xodr"


class CountingReader(io.BytesIO):
    """A file whose reads are counted."""

    def __init__(self, data: bytes) -> None:
        super().__init__(data)
        self.reads = 0

    def read(self, size: int | None = -1) -> bytes:
        self.reads += 1
        return super().read(size)


def padded(comment: int) -> bytes:
    """curves.xodr with a comment of ``comment`` bytes before its road."""
    data = CURVES.read_bytes()
    at = data.index(b"<road")
    return data[:at] + b"<!--" + b"x" * comment + b"-->" + data[at:]


def test_a_long_comment_is_read_in_few_reads() -> None:
    # expat scans an unfinished token again at every read: at a fixed read size a 4 MiB comment
    # takes 64 reads of 64 KiB, each scanning the comment from its start (quadratic); the read
    # size grows with the unfinished token instead, so the reads are logarithmic in its length
    source = CountingReader(padded(4 * 2**20))
    kinds = [(depth, element.tag) for depth, element in iter_top_elements(source, "p.xodr")]
    assert kinds == [(0, "OpenDRIVE"), (1, "header"), (1, "road")]
    assert source.reads <= 12, source.reads
    assert 4 * 2**20 // CHUNK > 4 * 12  # the fixed read size would have needed many more


def test_a_long_comment_reads_as_without_it(tmp_path: Path) -> None:
    path = tmp_path / "padded.xodr"
    path.write_bytes(padded(3 * CHUNK + 17))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OpenDriveWarning)
        (plain,) = read_opendrive(CURVES).roads
        (road,) = read_opendrive(path).roads
    assert road == plain
    assert [r.id for r in stream_roads(path)] == ["1"]


def test_the_root_holds_only_the_children_of_one_read() -> None:
    # the XML of the roads is dropped as the reading goes: the root never holds them all
    data = CURVES.read_bytes()
    start, end = data.index(b"<road"), data.index(b"</road>") + len(b"</road>")
    road = data[start:end]
    body = b"".join(road.replace(b'id="1"', b'id="%d"' % i, 1) for i in range(200))
    source = io.BytesIO(data[:start] + body + data[end:])
    held = []
    root = None
    for depth, element in iter_top_elements(source, "many.xodr"):
        if depth == 0:
            root = element
        else:
            assert root is not None
            held.append(len(root))
    assert len(held) == 201  # the header and 200 roads
    per_read = CHUNK // len(road) + 2
    assert max(held) <= per_read < 50, (max(held), per_read)


PADDING = "<!--" + "x" * (2 * CHUNK) + "-->"  # the syntax error comes in a later read
BAD_ROAD_THEN_SYNTAX = (
    f"<OpenDRIVE><header/><road id='1' length='-1'/>{PADDING}<road id='2'></OpenDRIVE>"
)


def test_errors_keep_their_order(tmp_path: Path) -> None:
    # the whole read refuses the XML first, wherever its error is; the streaming readers
    # report a road before a syntax error later in the file
    path = tmp_path / "late.xodr"
    path.write_text(BAD_ROAD_THEN_SYNTAX)
    with pytest.raises(OpenDriveError, match="not well-formed XML: mismatched tag"):
        read_opendrive(path)
    with pytest.raises(OpenDriveError, match="road 1: attribute 'length'"):
        list(stream_roads(path))
    with pytest.raises(OpenDriveError, match="not well-formed XML: mismatched tag"):
        scan_opendrive(path)  # builds no road, so reads to the error
    path.write_text("<Other><road id='1'/></Other")
    with pytest.raises(OpenDriveError, match="not well-formed XML"):
        read_opendrive(path)


def test_an_opendrive_listing_loads_neither_numba_nor_matplotlib() -> None:
    code = (
        "import sys; from utpp.cli import main; "
        f"rc = main(['roads', {str(CURVES)!r}]); "
        "print(rc, [m for m in ('numba', 'matplotlib') if m in sys.modules], file=sys.stderr)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert "road 1 " in out.stdout
    assert out.stderr.strip().splitlines()[-1] == "0 []"
