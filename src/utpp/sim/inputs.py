"""The files an experiment reads, and the copies a result folder keeps of them.

A result folder of ``utpp simulate``, ``compare`` or ``sweep`` must stay readable when it is
moved to another machine without the experiment's inputs: ``utpp report`` and ``utpp
animate`` re-simulate its runs from its experiment files. So the folder keeps a copy of the
road file it ran on (an OpenDRIVE, CommonRoad or Lanelet2 map, a waypoint or manoeuvre CSV)
in ``DIR/road/``, and the experiment files it writes name that copy relative to themselves,
with its digest::

    [road]
    type = "opendrive"
    file = "road/curves.xodr"
    sha256 = "4f1c..."

A user's controller given by its Python file (``[controller] entry = "FILE.py:Class"``) is
copied the same way, into ``DIR/controller/``, and named relative to the experiment file
(``entry = "controller/mine.py:Mine"``).

A road file of the package itself (a bundled map, :mod:`utpp.sim.examples`) is not copied:
it is named ``utpp:data/maps/...`` with its digest, which resolves wherever utpp is
installed. No absolute path of the machine is written. Reading such a file checks the digest
(:func:`utpp.sim.config.parse_config`): a map changed since the result was written is
refused, not silently run on.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

from utpp.errors import ConfigError
from utpp.sim.examples import portable_file

__all__ = ["CONTROLLER_FOLDER", "ROAD_FOLDER", "FolderInputs", "file_problem", "file_sha256"]

ROAD_FOLDER = "road"
"""The folder of a result folder that holds the copies of its road files."""
CONTROLLER_FOLDER = "controller"
"""The folder of a result folder that holds the copies of its users' controller files."""

_DIGESTS: dict[tuple[str, int, int], str] = {}

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def file_problem(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` cannot be read as an input file, or None for a regular file.

    Checked before the file is opened: a folder, a named pipe (reading it waits for a writer),
    a device (``/dev/zero`` never ends) or a socket is named for what it is, e.g. ``"a folder,
    not a regular file"``; a missing file is ``"no such file"``, a symbolic link to nothing
    ``"a symbolic link to a missing file (TARGET)"``.
    """
    p = Path(path)
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        if p.is_symlink():
            return f"a symbolic link to a missing file ({os.readlink(p)})"
        return "no such file"
    except NotADirectoryError:
        return "no such file (a parent is not a folder)"
    except OSError as exc:
        return str(exc.strerror or exc)
    if stat.S_ISREG(mode):
        return None
    what = next((name for test, name in _KINDS if test(mode)), "a special file")
    return f"{what}, not a regular file"


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, as 64 lowercase hex digits.

    Kept per process for a file of the same path, size and modification time (a sweep parses
    its config once per cell).
    """
    p = Path(path).resolve()
    st = p.stat()
    key = (str(p), st.st_size, st.st_mtime_ns)
    digest = _DIGESTS.get(key)
    if digest is None:
        h = hashlib.sha256()
        with p.open("rb") as fh:
            while chunk := fh.read(1 << 20):
                h.update(chunk)
        digest = _DIGESTS[key] = h.hexdigest()
    return digest


class FolderInputs:
    """The road files one result folder keeps a copy of, and its portable experiment files.

    Every experiment written through :meth:`portable` gets its ``[road] file`` replaced by
    ``road/<name>`` (the copy, relative to the folder) and ``[road] sha256`` set; :meth:`write`
    then copies the files into the staging folder. Two different files of the same name
    (rare: controllers of one comparison share their road) are told apart by a prefix of
    their digest.
    """

    def __init__(self) -> None:
        self._copies: dict[str, tuple[Path, str]] = {}  # name in road/ -> (source, sha256)
        self._code: dict[str, tuple[Path, str]] = {}  # name in controller/ -> (source, sha256)

    def _name(self, source: Path, digest: str, copies: dict[str, tuple[Path, str]]) -> str:
        for name, (_, known) in copies.items():
            if known == digest:
                return name
        name = source.name
        if name in copies:
            name = f"{digest[:12]}_{name}"
        copies[name] = (source, digest)
        return name

    def _portable_entry(self, raw: dict[str, Any]) -> None:
        """A user's controller file (``[controller] entry = "/abs/FILE.py:Class"``) named
        by its copy in ``controller/``; a ``package.module`` entry is left as it is."""
        table = raw.get("controller", {})
        entry = table.get("entry")
        if not isinstance(entry, str):
            return
        where, _, name = entry.rpartition(":")
        if not where.endswith(".py") or not Path(where).is_absolute():
            return
        source = Path(where)
        copy = self._name(source, file_sha256(source), self._code)
        table["entry"] = f"{PurePosixPath(CONTROLLER_FOLDER, copy)}:{name}"

    def portable(self, config: Any) -> dict[str, Any]:
        """``config.to_dict()`` with its road file replaced by the folder's copy.

        Parameters
        ----------
        config : ExperimentConfig
            A validated experiment (its ``[road] file``, if any, absolute).

        Returns
        -------
        dict
            The nested tables; ``road.file`` is ``road/<name>`` relative to the result
            folder, ``road.sha256`` the digest of the file. A road without a file is
            returned unchanged.
        """
        raw = config.to_dict()
        self._portable_entry(raw)
        road: Mapping[str, Any] = raw["road"]
        if "file" not in road:
            return raw
        source = Path(road["file"])
        digest = file_sha256(source)
        bundled = portable_file(str(source))
        if bundled != str(source):  # a map of the package: named, not copied
            raw["road"] = {**road, "file": bundled, "sha256": digest}
            return raw
        name = self._name(source, digest, self._copies)
        raw["road"] = {**road, "file": str(PurePosixPath(ROAD_FOLDER, name)), "sha256": digest}
        return raw

    def toml(self, config: Any) -> str:
        """:meth:`portable` as TOML text: an experiment file of the result folder's top level
        (the road file's path is relative to it)."""
        import tomli_w

        return tomli_w.dumps(self.portable(config))

    def write(self, stage: str | Path) -> list[Path]:
        """Copy every road file named so far into ``stage/road/``, every controller file into
        ``stage/controller/``; returns the copies.

        The copy must hold the recorded bytes: a file changed between reading the experiment
        and this copy is refused (:class:`~utpp.errors.ConfigError`).
        """

        out = []
        for folder, key, copies in (
            (ROAD_FOLDER, "[road] file", self._copies),
            (CONTROLLER_FOLDER, "[controller] entry", self._code),
        ):
            for name, (source, digest) in sorted(copies.items()):
                target = Path(stage) / folder / name
                target.parent.mkdir(exist_ok=True)
                shutil.copyfile(source, target)
                if file_sha256(target) != digest:
                    raise ConfigError(
                        f"{key} = {str(source)!r}: changed while the experiment ran "
                        f"(sha256 {digest} when read)"
                    )
                out.append(target)
        return out
