"""Writing results to disk: every file of a command goes through this module.

A folder of results (:func:`atomic_output`) appears whole or not at all, a single file
(:func:`atomic_file`) is either the complete new one or the old one, and an output path that
cannot be written is reported once, here, as :class:`OutputError` (``--out PATH: reason``;
``utpp: error: ...`` and exit 2 on the command line), never as a traceback or a half-written
folder.

Staging
-------
A folder is written into a hidden *staging folder* beside it,
``.sim_<name>.<host>-<pid>-<random>`` (inside it, for an existing folder whose parent is
read-only), and its files are moved into the target with :func:`os.replace` only when
everything was written. The staging folder is removed whatever
happens (an error, ``KeyboardInterrupt``), and SIGINT is held back during the moves, so an
interrupted command leaves the target as it was (or, if the signal came during the moves,
complete).

Why beside the target rather than in the system's temporary folder: a rename is atomic only
within one file system, ``/tmp`` is often another one (a tmpfs), and a move across file
systems is a copy that can itself be cut halfway. The price: a process killed by SIGKILL (or
a power cut) cannot remove its staging folder. So every command that stages beside a target
first removes the stale ones there (:func:`remove_stale`): a staging folder or temporary file
whose name says it was made *on this host* by a process that *no longer exists*. The folder of
a live process (another command writing there at the same time) is left alone, and so is one
made on another host (a shared file system), about which a process id says nothing.

Interrupts
----------
Python raises ``KeyboardInterrupt`` between bytecodes, so a long compiled (numba) call
delays it until the call returns: long computations run in chunks that each return within
about a second. The exception travels up through the ``with`` blocks here, which remove the
staging folder, and the command line turns it into ``utpp: interrupted`` and exit 130.

Whose folder
------------
A command writes a folder only when it is missing, empty, or an earlier result of the same
command (:func:`check_result_folder`); anything else, a result folder of another command
(its ``metrics.csv`` would be replaced) or a folder of other files, is refused unless the
command is given ``--force``. A result folder is known by the files :data:`RESULT_FILES`
names (its manifest), so folders written by earlier versions are recognised too.

Early staging
-------------
:func:`claim_output` creates the staging folder at the start of a command, before its long
computation: a bad ``--out`` fails at once rather than after the simulation, and the staging
folder of a running command is visible. An :func:`atomic_output` of the same target inside
the claim writes into that staging folder.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import socket
import stat
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import utpp
from utpp.errors import OutputError, ParameterError
from utpp.sim import interrupts

if TYPE_CHECKING:  # results are written, never simulated, here
    from utpp.sim.simulate import SimulationResult

__all__ = [
    "RESULT_FILES",
    "STAGE_PREFIX",
    "OutputError",
    "atomic_file",
    "atomic_output",
    "check_output",
    "check_result_folder",
    "claim_output",
    "make_folder",
    "remove_stale",
    "result_command",
    "sanitize_label",
    "write_json",
    "write_table",
    "write_trajectories",
]

STAGE_PREFIX = ".sim_"
"""Names of staging folders start with this (hidden)."""

RESULT_FILES: Mapping[str, tuple[str, ...]] = {
    "simulate": ("summary.json", "config.toml"),
    "compare": ("comparison.json",),
    "sweep": ("sweep.json",),
    "reproduce": ("metrics.md", "straight.png", "circle.png"),
    # the folders OUT/study, OUT/baselines and OUT/regimes, by what each writes first
    "study": ("straight/compare/comparison.json",),
    "baselines": ("straight-paper/comparison.json",),
    "regimes": ("frontier-circle/sweep.json",),
    "replay": ("steering.csv", "summary.json"),
}
"""The files whose presence marks a folder as the result of a command (all of them)."""
_VIEW_SUFFIXES = (".html", ".htm", ".gif", ".mp4", ".png", ".svg", ".pdf", ".jpg", ".jpeg")
# what a one-file command (report, animate, plot-road) may replace inside a result folder:
# pages and pictures; its tables, experiment files and manifests are its data

_HOST = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]
_TEMP = re.compile(
    r"^\.(?P<stage>sim_)?.*\.(?P<host>[0-9a-f]{6})-(?P<pid>\d+)-[a-z0-9_]{8}(?P<tmp>\.tmp.*)?$",
    re.DOTALL,
)
_SHORT = 40  # bytes of the target's name kept in a temporary name
_UNSET: Any = object()
_CLAIMS: dict[Path, Path] = {}  # resolved target -> its staging folder (claim_output)


# --- diagnosis ------------------------------------------------------------------------------


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


def _too_long(path: Path, limit: int = 255) -> str:
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > limit:
            return f"name too long ({size} bytes, at most {limit}: {part[:24]}...)"
    return f"path too long ({len(os.fsencode(str(path.absolute())))} bytes)"


def _reason(exc: OSError) -> str:
    """A short reason for an OSError of the file system."""
    known = {
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.EROFS: "read-only file system",
        errno.ENOSPC: "no space left on device",
        errno.EDQUOT: "disk quota exceeded",
        errno.EEXIST: "exists and is not a folder",
        errno.ENOTDIR: "a parent is not a folder",
        errno.EISDIR: "is a folder",
        errno.ENAMETOOLONG: "name too long",
        errno.ELOOP: "too many levels of symbolic links",
    }
    if exc.errno in known:
        return known[exc.errno]
    return (exc.strerror or str(exc) or type(exc).__name__).splitlines()[0]


def _nearest(path: Path) -> tuple[Path, os.stat_result]:
    """The path or its nearest ancestor that exists, with its stat (OSError otherwise)."""
    p = path
    while True:
        try:
            return p, os.stat(p)
        except (FileNotFoundError, NotADirectoryError):
            if p.parent == p:
                raise
            p = p.parent


def _writable(folder: Path) -> bool:
    effective = os.access in os.supports_effective_ids
    return os.access(folder, os.W_OK | os.X_OK, effective_ids=effective)


def check_output(
    path: str | os.PathLike[str],
    *,
    kind: str = "folder",
    command: str | None = None,
    force: bool = False,
) -> Path:
    """Check, creating nothing, that ``path`` can be written as a folder or a file.

    Parameters
    ----------
    path : path
        The ``--out`` of a command.
    kind : {"folder", "file"}
        A folder of results (it may exist; missing parents are allowed) or one file (it may
        exist and is then replaced).
    command : str, optional
        The command writing the folder: it must then be missing, empty or an earlier result
        of that command, unless ``force`` (:func:`check_result_folder`).
    force : bool
        Write into any folder (``--force``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputError
        The path exists and is not a folder (a folder, for ``kind="file"``); a parent is a
        file; a name is too long; the folder to write in is not writable.
    """
    target = Path(path)
    try:
        found, st = _nearest(target)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise OutputError(target, _too_long(target)) from None
        raise OutputError(target, _reason(exc)) from None
    is_dir = stat.S_ISDIR(st.st_mode)
    if found == target:
        if kind == "folder" and not is_dir:
            raise OutputError(target, "exists and is not a folder")
        if kind == "file" and is_dir:
            raise OutputError(target, "is a folder, not a file")
        owner = result_command(target.parent) if kind == "file" else None
        if owner is not None and target.suffix.lower() not in _VIEW_SUFFIXES:
            raise OutputError(
                target,
                f"a file of a result folder of utpp {owner} (its data, read back by report, "
                "animate and sweep --resume); choose another file",
            )
    elif not is_dir:
        raise OutputError(target, f"{found} is a file, not a folder")
    else:
        limit = _name_max(found)
        for part in target.relative_to(found).parts:
            if len(os.fsencode(part)) > limit:
                raise OutputError(target, _too_long(target, limit))
    # The folder that gets new entries: an existing output folder (its staging folder goes
    # beside it, or inside it when the parent is read-only), the folder of a file, or the
    # nearest existing ancestor, where the missing folders are created.
    folder = found if found != target or kind == "folder" else target.resolve().parent
    if not _writable(folder):
        raise OutputError(target, f"permission denied (cannot write in {folder})")
    if command is not None and found == target:
        check_result_folder(target, command, force=force)
    return target


def result_command(folder: str | os.PathLike[str]) -> str | None:
    """The command whose result ``folder`` is, by the files of :data:`RESULT_FILES`; None
    for a folder that is none of them (or is missing)."""
    p = Path(folder)
    for command, names in RESULT_FILES.items():
        if all((p / name).is_file() for name in names):
            return command
    return None


def check_result_folder(
    folder: str | os.PathLike[str],
    command: str,
    *,
    force: bool = False,
    out: str | os.PathLike[str] | None = None,
) -> None:
    """The rule of every command that writes a folder: ``folder`` must be missing, empty
    (but for the staging entries of this module), or an earlier result of ``command``
    (:func:`result_command`); with ``force``, anything.

    Parameters
    ----------
    folder : path
    command : str
        A key of :data:`RESULT_FILES`.
    force : bool
    out : path, optional
        The ``--out`` that ``folder`` is inside of (default ``folder`` itself), named by the
        error.

    Raises
    ------
    OutputError
        ``--out PATH: a result folder of utpp compare, not of utpp simulate; ...`` or
        ``--out PATH: not empty (a.txt, b.csv) and not a result folder of utpp simulate; ...``.
    """
    p = Path(folder)
    try:
        names = sorted(e.name for e in os.scandir(p) if _TEMP.match(e.name) is None)
    except (FileNotFoundError, NotADirectoryError):
        return
    except OSError as exc:
        raise OutputError(out if out is not None else p, _reason(exc)) from None
    if not names or force:
        return
    owner = result_command(p)
    if owner == command:
        return
    force_it = "pass --force to write into it (files of the same names are replaced)"
    if owner is not None:
        reason = f"a result folder of utpp {owner}, not of utpp {command}; choose another folder"
    else:
        shown = ", ".join(names[:3]) + (f", ... {len(names)} entries" if len(names) > 3 else "")
        reason = (
            f"not empty ({shown}) and not a result folder of utpp {command}; choose a new or "
            "empty folder"
        )
    if out is None:
        raise OutputError(p, f"{reason}, or {force_it}")
    where = p.relative_to(out).as_posix() if p.is_relative_to(out) else str(p)
    raise OutputError(out, f"{where}/: {reason}, or {force_it}")


def _explain(target: Path, exc: OSError, *, kind: str = "folder") -> str:
    """The reason an operation on ``target`` failed: the path's fault if it has one."""
    try:
        check_output(target, kind=kind)
    except OutputError as found:
        return found.reason
    if exc.errno == errno.ENAMETOOLONG:
        return _too_long(target)
    return _reason(exc)


# --- stale temporaries ----------------------------------------------------------------------


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name != "posix":  # os.kill(pid, 0) would terminate the process on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # PermissionError: it exists (another user's)
        return True
    return True


def _tag() -> str:
    return f"{_HOST}-{os.getpid()}-"


def remove_stale(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the staging folders and temporary files left in ``folder`` by dead processes.

    Only entries named by this module (``.sim_*`` folders and ``.*.tmp*`` files carrying a host
    tag and a process id) made on this host by a process that no longer exists; errors are
    ignored (a stale entry is harmless). Returns what was removed.
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP.match(entry.name)
        if m is None or m["host"] != _HOST or _alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            if m["stage"] and entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            elif m["tmp"] and not entry.is_dir(follow_symlinks=False):
                os.unlink(entry.path)
            else:
                continue
            removed.append(Path(entry.path))
    return removed


# --- interrupts -----------------------------------------------------------------------------


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT back while the body runs, then deliver it (a commit is not cut halfway).

    Outside the main thread (where Python cannot set handlers) the body runs unprotected.
    """
    received: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    except ValueError:
        previous = _UNSET
    if previous is _UNSET:
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        if received and previous is not signal.SIG_IGN:
            if callable(previous):
                previous(signal.SIGINT, None)  # default_int_handler: KeyboardInterrupt
            else:
                raise KeyboardInterrupt


# --- folders --------------------------------------------------------------------------------


def _make_parents(folder: Path, target: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return the ones created (deepest last)."""
    missing = []
    p = folder
    while not p.is_dir():
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    created = []
    try:
        for p in reversed(missing):
            p.mkdir(exist_ok=True)
            created.append(p)
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(target, _explain(target, exc)) from None
    return created


def _remove_empty(folders: Sequence[Path]) -> None:
    for p in reversed(folders):
        with contextlib.suppress(OSError):
            p.rmdir()


def make_folder(
    folder: str | os.PathLike[str], *, out: str | os.PathLike[str] | None = None
) -> Path:
    """Create ``folder`` (and its parents), reporting failure as :class:`OutputError` of ``out``."""
    target = Path(folder)
    root = Path(out) if out is not None else target
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(root, _explain(root, exc)) from None
    return target


def _empty(folder: Path) -> None:
    for child in list(folder.iterdir()):
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                child.unlink()


@contextlib.contextmanager
def _staging(target: Path) -> Iterator[Path]:
    """Create a staging folder beside ``target`` (after removing stale ones); remove it at
    the end, and the parents created for it when ``target`` was not created."""
    check_output(target)
    final = target.resolve()
    home = final.parent
    created = _make_parents(home, target)
    if not _writable(home) and final.is_dir():
        home = final  # a read-only parent: stage inside the target, on the same file system
    remove_stale(home)
    short = os.fsdecode(os.fsencode(target.resolve().name or "out")[:_SHORT]) or "out"
    try:
        stage = Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{short}.{_tag()}", dir=home))
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(target, _explain(target, exc)) from None
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if not target.exists():
            _remove_empty(created)


def _commit(stage: Path, target: Path) -> None:
    """Move every file of ``stage`` into ``target`` (renames), SIGINT held back meanwhile;
    not after a SIGINT that was lost on the way (:mod:`utpp.sim.interrupts`)."""
    if interrupts.received():
        raise KeyboardInterrupt
    final = target.resolve()
    created = not final.exists()
    with _interrupts_deferred():
        try:
            final.mkdir(exist_ok=True)
            for item in sorted(stage.rglob("*")):
                dest = final / item.relative_to(stage)
                if item.is_dir():
                    dest.mkdir(exist_ok=True)
                else:
                    os.replace(item, dest)
        except OSError as exc:
            if created:  # nothing was there: leave nothing (an existing folder keeps its moves)
                shutil.rmtree(final, ignore_errors=True)
            raise OutputError(target, _explain(target, exc)) from exc


def _output_failure(exc: OSError, stage: Path) -> bool:
    """Whether an OSError raised while writing into ``stage`` is the output's fault."""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG):
        return True
    name = exc.filename
    if name is None:
        return False
    try:
        Path(os.fsdecode(name)).resolve().relative_to(stage.resolve())
    except (ValueError, OSError):
        return False
    return True


@contextlib.contextmanager
def claim_output(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """Stage the output folder of a whole command, from its start.

    Checks ``out_dir`` (:func:`check_output`), removes stale staging folders beside it and
    creates its staging folder at once; every :func:`atomic_output` of the same folder inside
    the ``with`` writes there. On leaving, the staging folder is removed: whatever was not
    committed (an error, ``KeyboardInterrupt``) is gone and ``out_dir`` is as it was.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be written.
    """
    target = Path(out_dir)
    key = target.resolve()
    if key in _CLAIMS:
        yield _CLAIMS[key]
        return
    with _staging(target) as stage:
        _CLAIMS[key] = stage
        try:
            yield stage
        finally:
            del _CLAIMS[key]


@contextlib.contextmanager
def atomic_output(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a staging folder; on success move its files into ``out_dir``.

    If the body raises, nothing is moved and ``out_dir`` is left as it was (it is created only
    on success, with any missing parents). Files are staged beside ``out_dir`` (see the module
    docstring) so the final moves are renames; inside :func:`claim_output` of the same folder,
    its staging folder is used.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be created or written (also when the body fails writing into the
        staging folder: no space, a read-only file system).
    """
    target = Path(out_dir)
    claimed = _CLAIMS.get(target.resolve())
    with contextlib.ExitStack() as stack:
        stage = claimed if claimed is not None else stack.enter_context(_staging(target))
        try:
            yield stage
            _commit(stage, target)
        except OSError as exc:
            if _output_failure(exc, stage):
                raise OutputError(target, _explain(target, exc)) from exc
            raise
        finally:
            if claimed is not None:
                _empty(stage)


@contextlib.contextmanager
def atomic_file(
    path: str | os.PathLike[str], *, out: str | os.PathLike[str] | None = None
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it over ``path``.

    The temporary name keeps the suffix (``.png`` figures keep their format) and carries the
    host tag and process id (:func:`remove_stale`). If the body raises, ``path`` is unchanged
    and the temporary file is removed.

    Parameters
    ----------
    path : path
        The file to write; its folder must exist.
    out : path, optional
        The ``--out`` the file belongs to, named in an :class:`OutputError` (default
        ``path``).

    Raises
    ------
    OutputError
        The file cannot be written.
    """
    target = Path(path)
    root = Path(out) if out is not None else target
    stem = os.fsdecode(os.fsencode(target.stem)[:_SHORT])
    tmp = target.with_name(f".{stem}.{_tag()}{secrets.token_hex(4)}.tmp{target.suffix}")
    try:
        yield tmp
        if interrupts.received():  # a SIGINT lost on the way: not committed
            raise KeyboardInterrupt
        os.replace(tmp, target)
    except OSError as exc:
        where = target.relative_to(root) if target.is_relative_to(root) else target
        why = _explain(root, exc, kind="folder" if root != target else "file")
        raise OutputError(root, why if root == target else f"cannot write {where}: {why}") from exc
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


# --- formats --------------------------------------------------------------------------------


def trajectory_table(result: SimulationResult) -> dict[str, np.ndarray]:
    """The long-format trajectory columns ``run, step, t, x, y, yaw, steer, lateral``: the
    valid rows of each kept run only (a run on an open road ends at the road's end)."""
    runs, rows = result.kept_runs, result.steps + 1
    valid = (np.arange(rows)[None, :] < result.row_counts[:, None]).ravel()
    columns = {
        "run": np.repeat(np.arange(result.first_run, result.first_run + runs), rows),
        "step": np.tile(np.arange(rows), runs),
        "t": np.tile(result.time, runs),
        "x": result.poses[..., 0].ravel(),
        "y": result.poses[..., 1].ravel(),
        "yaw": result.poses[..., 2].ravel(),
        "steer": result.steer.ravel(),
        "lateral": result.lateral.ravel(),
    }
    return {name: column[valid] for name, column in columns.items()}


_FIELD_FORMATS = {"f": "%.17g", "i": "%d", "u": "%d", "b": "%s"}
"""The ``%`` format of a CSV field by the numpy kind of its column: the text the CSV writer
wrote for it (``format(v, ".17g")`` of a float, ``str`` of an integer or a bool), none of
which the writer quotes."""
_ROW_BLOCK = 4096
"""Rows of :func:`write_table`'s numeric path formatted and written at a time, so that a
long table needs little more memory than its columns."""


def write_table(path: Path, columns: Mapping[str, Sequence[Any] | np.ndarray]) -> None:
    """Write equal-length columns as CSV; floats with 17 significant digits (round trip).

    Lines end with ``\\r\\n`` (the standard library's CSV writer's). Columns of numbers and
    bools only are formatted a row at a time by one ``%`` format, the same text as the
    writer's field by field at a third of its time.
    """
    names = list(columns)
    data = [np.asarray(columns[n]) for n in names]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(names)
        if data and all(col.ndim == 1 and col.dtype.kind in _FIELD_FORMATS for col in data):
            _write_numeric_rows(fh, data)
            return
        # format(value, ".17g") per element, in Python: numpy.char.mod does the same in C but
        # loses a SIGINT that arrives during it (the command would finish and exit 0)
        formatted = [
            [format(v, ".17g") for v in col.tolist()] if col.dtype.kind == "f" else col.astype(str)
            for col in data
        ]
        writer.writerows(zip(*formatted, strict=True))


def _write_numeric_rows(fh: Any, data: list[np.ndarray]) -> None:
    """The rows of equal-length 1-D columns of numbers or bools (:data:`_FIELD_FORMATS`),
    :data:`_ROW_BLOCK` at a time, each row by one ``%`` format in Python (a SIGINT is raised
    between two rows, as in the CSV writer's loop)."""
    n = len(data[0])
    if any(len(col) != n for col in data):
        raise ValueError(f"columns of unequal lengths {[len(col) for col in data]}")
    line = ",".join(_FIELD_FORMATS[col.dtype.kind] for col in data) + "\r\n"
    for lo in range(0, n, _ROW_BLOCK):
        rows = zip(*(col[lo : lo + _ROW_BLOCK].tolist() for col in data), strict=True)
        fh.write("".join([line % row for row in rows]))


def write_trajectories(path: Path, result: SimulationResult, fmt: str) -> Path | None:
    """Save trajectories as ``csv`` (long format) or ``npz`` (arrays); ``none`` saves nothing."""
    if fmt == "none":
        return None
    if fmt == "csv":
        target = path.with_suffix(".csv")
        write_table(target, trajectory_table(result))
        return target
    if fmt == "npz":
        target = path.with_suffix(".npz")
        np.savez_compressed(
            target,
            poses=result.poses,
            steer=result.steer,
            lateral=result.lateral,
            heading_error=result.heading_error,
            fallback=result.fallback,
            time=result.time,
            first_run=result.first_run,
            rows=result.row_counts,
        )
        return target
    raise ParameterError(f"trajectory format must be 'csv', 'npz' or 'none', got {fmt!r}")


def provenance() -> dict[str, str]:
    """What wrote a result file: ``package``, ``version``, ``python``, ``numpy``."""
    import platform

    return {
        "package": "utpp",
        "version": utpp.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write JSON with sorted keys, converting numpy scalars and arrays."""

    def default(obj: Any) -> Any:
        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
        raise TypeError(f"cannot write {type(obj).__name__} to JSON")

    path.write_text(json.dumps(data, indent=2, sort_keys=True, default=default) + "\n")


def sanitize_label(label: str) -> str:
    """A file-name-safe form of a label: runs of characters outside ``[A-Za-z0-9._-]``
    become ``_`` (``utpp:ut.alpha=1`` -> ``utpp_ut.alpha_1``)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_") or "controller"
