"""The committed generated documents are exactly what the code writes.

``docs/results.md`` with ``docs/study/`` (``utpp study --out docs``) and ``docs/baselines.md``
with ``docs/baselines/`` (``utpp baselines --out docs``) are regenerated into a temporary
folder and compared byte for byte with the committed ones: the same files, the same bytes.
A failure names the first differing file and line; regenerate with the command above and
commit the result, saying which numbers moved and why.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from utpp.cli import main, studies
from utpp.sim.progress import tracker

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _files(root: Path, document: str, folder: str) -> dict[str, Path]:
    out = {document: root / document}
    out.update(
        {p.relative_to(root).as_posix(): p for p in (root / folder).rglob("*") if p.is_file()}
    )
    return out


def first_difference(committed: Path, written: Path, document: str, folder: str) -> str | None:
    """``None`` when ``committed`` and ``written`` hold the same ``document`` and ``folder``
    byte for byte; otherwise the first difference, in words."""
    old, new = _files(committed, document, folder), _files(written, document, folder)
    for name in sorted(set(old) | set(new)):
        if name not in new:
            return f"{name}: committed, but no longer written"
        if name not in old:
            return f"{name}: written, but not committed"
        a, b = old[name].read_bytes(), new[name].read_bytes()
        if a == b:
            continue
        try:
            lines_a, lines_b = a.decode().splitlines(), b.decode().splitlines()
        except UnicodeDecodeError:
            byte = next(
                (i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y),
                min(len(a), len(b)),
            )
            return f"{name}: differs from byte {byte} (binary, {len(a)} vs {len(b)} bytes)"
        for i, (x, y) in enumerate(zip(lines_a, lines_b, strict=False), start=1):
            if x != y:
                return f"{name}, line {i}:\n  committed: {x}\n  written:   {y}"
        i = min(len(lines_a), len(lines_b)) + 1
        return f"{name}: differs from line {i} on (the line count or line endings)"
    return None


def test_first_difference_names_the_file_and_line(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root in (a, b):
        (root / "sub").mkdir(parents=True)
        (root / "doc.md").write_text("same\n", encoding="utf-8")
        (root / "sub" / "x.csv").write_text("h\n1\n2\n", encoding="utf-8")
    assert first_difference(a, b, "doc.md", "sub") is None
    (b / "sub" / "x.csv").write_text("h\n1\n3\n", encoding="utf-8")
    line3 = "sub/x.csv, line 3:\n  committed: 2\n  written:   3"
    assert first_difference(a, b, "doc.md", "sub") == line3
    (b / "sub" / "y.png").write_bytes(b"\x89PNG")
    assert first_difference(a, b, "doc.md", "sub") == line3  # the first file in name order
    (b / "sub" / "x.csv").write_text("h\n1\n2\n", encoding="utf-8")
    assert first_difference(a, b, "doc.md", "sub") == "sub/y.png: written, but not committed"
    (a / "sub" / "y.png").write_bytes(b"\x89PNH")
    assert "sub/y.png: differs from byte 3" in first_difference(a, b, "doc.md", "sub")


@pytest.mark.parametrize(
    ("command", "document", "folder"),
    [("study", "results.md", "study"), ("baselines", "baselines.md", "baselines")],
)
def test_committed_documents_are_current(tmp_path, monkeypatch, command, document, folder):
    bars = []  # the command's run tracker: the runs a study announces are the runs it does

    @contextlib.contextmanager
    def recording(*args, **kwargs):
        with tracker(*args, **kwargs) as bar:
            bars.append(bar)
            yield bar

    monkeypatch.setattr(studies, "tracker", recording)
    assert main([command, "--out", str(tmp_path), "--quiet"]) == 0
    (bar,) = bars
    assert bar.total is not None and bar.done == bar.total > 0
    difference = first_difference(DOCS, tmp_path, document, folder)
    assert difference is None, f"docs/ is not what `utpp {command} --out docs` writes: {difference}"
