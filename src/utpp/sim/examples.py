"""The experiment files and maps that ship inside the package, and ``utpp examples``.

They are package data (``utpp/data/examples`` and ``utpp/data/maps``, each map folder with its
``LICENSE`` and origin), found with :mod:`importlib.resources`, so they are there after a plain
``pip install`` as in a checkout.

:func:`write_example` copies one experiment out of the package, with every file it references
(maps with their licence and origin notes, waypoint files), and rewrites the paths of the copy
relative to it, so the copy can be edited and run from anywhere::

    utpp examples                               # one line per bundled experiment
    utpp examples curves_utpp --out exp         # exp/curves_utpp.toml and
                                                # exp/maps/opendrive/esmini/curves.xodr, ...
    utpp simulate exp/curves_utpp.toml --out results/curves
"""

from __future__ import annotations

import argparse
import re
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path, PurePosixPath

from utpp.errors import ConfigError, OutputError
from utpp.sim.output import atomic_output, check_output

__all__ = [
    "DATA",
    "EXAMPLES",
    "MAPS",
    "PACKAGE_PREFIX",
    "Example",
    "example",
    "example_files",
    "examples",
    "examples_command",
    "package_path",
    "portable_file",
    "write_example",
]

DATA = Path(str(files("utpp").joinpath("data")))
"""The package's data folder (a wheel installs it unpacked, so it is a real folder)."""
EXAMPLES = DATA / "examples"
"""The bundled experiment files (``*.toml``) and the waypoint files they use."""
MAPS = DATA / "maps"
"""The bundled maps: ``opendrive/``, ``commonroad/``, ``lanelet2/``, each with licences."""

PACKAGE_PREFIX = "utpp:"
"""``[road] file = "utpp:data/maps/..."`` names a file inside the installed ``utpp`` package
(its bundled maps and examples), whatever folder it is installed in; the configs utpp writes
(:func:`utpp.sim.config.dump_config`, result folders) name bundled files in this form, so a
written config that uses a bundled map names no folder of the machine that wrote it."""

_PACKAGE = DATA.parent


def package_path(name: str) -> Path:
    """The file that ``utpp:<path inside the package>`` (:data:`PACKAGE_PREFIX`) names."""
    return _PACKAGE / name[len(PACKAGE_PREFIX) :]


def portable_file(path: str) -> str:
    """``path`` as utpp writes it: a file inside the ``utpp`` package as
    ``utpp:<path inside the package>`` (:data:`PACKAGE_PREFIX`), any other file unchanged."""
    try:
        inside = Path(path).resolve().relative_to(_PACKAGE.resolve())
    except ValueError:
        return path
    return PACKAGE_PREFIX + inside.as_posix()


_NOTES = ("LICENSE", "README.md")
"""The files kept beside a map (its licence, its origin), in its folder or a parent below
:data:`MAPS`."""


@dataclass(frozen=True)
class Example:
    """One bundled experiment file.

    Attributes
    ----------
    name : str
        The file's stem, e.g. ``"curves_utpp"``.
    path : Path
        The file inside the package.
    description : str
        What it shows: the first line of its leading comment.
    """

    name: str
    path: Path
    description: str


def _description(path: Path) -> str:
    first = path.read_text(encoding="utf-8").splitlines()[:1]
    if not first or not first[0].startswith("#"):
        raise ConfigError(f"{path}: the first line must be a comment saying what it shows")
    return first[0].lstrip("#").strip()


def examples() -> list[Example]:
    """Every bundled experiment, sorted by name."""
    return [Example(p.stem, p, _description(p)) for p in sorted(EXAMPLES.glob("*.toml"))]


def example(name: str) -> Example:
    """The bundled experiment ``name``.

    Raises
    ------
    ConfigError
        No such example (the message lists the known ones).
    """
    known = {e.name: e for e in examples()}
    stem = name.removesuffix(".toml")
    if stem not in known:
        raise ConfigError(
            f"example {name!r}: unknown (known: {', '.join(known)}; see `utpp examples`)"
        )
    return known[stem]


def _road_file(path: Path) -> str | None:
    """The ``[road] file`` of an experiment file, as written in it."""
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    value = raw.get("road", {}).get("file")
    return value if isinstance(value, str) else None


def _destination(source: Path) -> PurePosixPath:
    """Where a bundled file goes, relative to the written experiment: ``maps/...`` for a map,
    the file's name for a file beside the experiments."""
    source = source.resolve()
    for root, prefix in ((MAPS.resolve(), PurePosixPath("maps")), (EXAMPLES.resolve(), None)):
        if source.is_relative_to(root):
            rel = PurePosixPath(source.relative_to(root).as_posix())
            return rel if prefix is None else prefix / rel
    raise ConfigError(f"{source}: a bundled example references a file outside the package data")


def example_files(name: str) -> tuple[str | None, list[tuple[Path, PurePosixPath]]]:
    """The files of example ``name`` besides the experiment itself.

    Returns
    -------
    (str or None, list of (Path, PurePosixPath))
        The ``[road] file`` of the written experiment (``None`` for a road without a file),
        and every file to copy: its place in the package and its path relative to the
        written experiment. A map comes with the ``LICENSE`` and ``README.md`` of its folder
        and of its parents up to :data:`MAPS`; a user's controller's Python file
        (``[controller] entry``) and a recorded drive ``NAME.bag`` go beside the experiment.
    """
    ex = example(name)
    value = _road_file(ex.path)
    code = _controller_file(ex.path)
    beside = [] if code is None else [(code, PurePosixPath(code.name))]
    drive = ex.path.with_suffix(".bag")  # a recorded drive of the experiment (utpp replay)
    if drive.is_file():
        beside.append((drive, PurePosixPath(drive.name)))
    if value is None:
        return None, beside
    source = (ex.path.parent / value).resolve()
    if not source.is_file():
        raise ConfigError(f"{ex.path}: [road] file = {value!r}: no such file ({source})")
    dest = _destination(source)
    out = [(source, dest)]
    if dest.parts[0] == "maps":
        folder, rel = source.parent, dest.parent
        while folder.is_relative_to(MAPS.resolve()) and folder != MAPS.resolve():
            out += [(folder / n, rel / n) for n in _NOTES if (folder / n).is_file()]
            folder, rel = folder.parent, rel.parent
    return dest.as_posix(), out + beside


def _controller_file(path: Path) -> Path | None:
    """The Python file of a user's controller (``[controller] entry = "FILE.py:Class"``),
    which lies beside the experiment in the package."""
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    entry = raw.get("controller", {}).get("entry")
    if not isinstance(entry, str) or not entry.rpartition(":")[0].endswith(".py"):
        return None
    source = path.parent / entry.rpartition(":")[0]
    if source.parent.resolve() != path.parent.resolve() or not source.is_file():
        raise ConfigError(f"{path}: [controller] entry = {entry!r}: not a file beside it")
    return source


_FILE_LINE = re.compile(r"^(?P<head>\s*file\s*=\s*)(?P<q>[\"'])(?P<value>[^\"']*)(?P=q)", re.M)


def _rewritten(path: Path, new_file: str | None) -> str:
    """The text of the experiment with its ``[road] file`` set to ``new_file`` (comments and
    layout kept)."""
    text = path.read_text(encoding="utf-8")
    if new_file is None:
        return text
    old = _road_file(path)
    road = re.search(r"^\[road\]\s*$", text, re.M)
    if road is None:
        raise ConfigError(f"{path}: no [road] table")
    end = re.search(r"^\[", text[road.end() :], re.M)
    stop = road.end() + end.start() if end else len(text)
    match = _FILE_LINE.search(text, road.end(), stop)
    if match is None or match["value"] != old:
        raise ConfigError(f"{path}: [road] file must be a one-line string in the [road] table")
    out = text[: match.start("value")] + new_file + text[match.end("value") :]
    if tomllib.loads(out).get("road", {}).get("file") != new_file:  # exactly that value
        raise ConfigError(f"{path}: cannot rewrite [road] file = {old!r}")
    return out


def write_example(name: str, out_dir: str | Path) -> list[Path]:
    """Write ``out_dir/NAME.toml`` and every file it references, beside it.

    The ``[road] file`` of the written experiment is rewritten relative to it (e.g.
    ``maps/opendrive/esmini/curves.xodr``). A file already in ``out_dir`` with the same bytes
    is left alone, so writing several examples into one folder shares their maps; everything
    appears at once or not at all (:func:`utpp.sim.output.atomic_output`).

    Returns
    -------
    list of Path
        The experiment, then the other files, in ``out_dir``.

    Raises
    ------
    ConfigError
        Unknown example.
    OutputError
        A file of the example exists in ``out_dir`` with other contents (nothing is written),
        or ``out_dir`` cannot be written.
    """

    out = check_output(Path(out_dir))
    ex = example(name)
    road_file, others = example_files(name)
    planned: list[tuple[PurePosixPath, bytes]] = [
        (PurePosixPath(f"{ex.name}.toml"), _rewritten(ex.path, road_file).encode("utf-8"))
    ]
    planned += [(dest, source.read_bytes()) for source, dest in others]
    todo = []
    for rel, data in planned:
        target = out / rel
        if target.is_dir():
            raise OutputError(out, f"{rel} is a folder, not the example's file")
        if target.exists():
            if target.read_bytes() != data:
                raise OutputError(
                    out,
                    f"{rel} exists and differs from the example's; remove it or choose another "
                    "folder",
                )
            continue
        todo.append((rel, data))
    if todo:
        with atomic_output(out) as stage:
            for rel, data in todo:
                (stage / rel).parent.mkdir(parents=True, exist_ok=True)
                (stage / rel).write_bytes(data)
    return [out / rel for rel, _ in planned]


def examples_command(args: argparse.Namespace) -> int:
    """Run ``utpp examples``; returns the exit code (errors raise, the CLI prints them)."""
    if args.name is None:
        if args.out is not None:
            raise ConfigError("--out: give the NAME of the example to write (see `utpp examples`)")
        known = examples()
        width = max(len(e.name) for e in known)
        for e in known:
            print(f"{e.name:<{width}}  {e.description}")
        return 0
    if args.out is None:
        example(args.name)  # an unknown name first
        raise ConfigError(f"example {args.name!r}: give --out DIR, the folder to write it to")
    written = write_example(args.name, args.out)
    print(f"wrote {written[0]} and {len(written) - 1} files it uses to {args.out}")
    return 0
