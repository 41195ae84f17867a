"""``utpp replay``: entry point of :data:`utpp.cli.COMMANDS`."""

from __future__ import annotations

import argparse
import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from utpp.errors import OutputError
from utpp.sim.bag import (
    ACKERMANN,
    Drive,
    ackermann_message,
    bag_format,
    read_drive,
    ros_typestore,
    write_bag,
)
from utpp.sim.config import load_config
from utpp.sim.output import atomic_output, check_output, sanitize_label
from utpp.sim.progress import tracker
from utpp.study import replay as replaying

__all__ = ["replay", "steering_topic"]


def steering_topic(label: str) -> str:
    """The topic of a controller's steering in ``--write-bag``: ``/utpp/<label>/steering``
    (the label made a ROS name: letters, digits and ``_``)."""
    name = sanitize_label(label).replace("-", "_").replace(".", "_")
    if name[0].isdigit():
        name = f"c_{name}"
    return f"/utpp/{name}/steering"


def _steering_messages(result: replaying.Replay, store: Any) -> Iterator[tuple[str, str, int, Any]]:
    d: Drive = result.drive
    topics = [steering_topic(label) for label in result.labels]
    for j, row in enumerate(result.rows.tolist()):
        for label, topic in zip(result.labels, topics, strict=True):
            msg = ackermann_message(
                store, int(d.stamps[row]), d.frame, result.steer[label][j], result.speed[label][j]
            )
            yield topic, ACKERMANN, int(d.times[row]), msg


@contextlib.contextmanager
def _bag_output(target: Path) -> Iterator[Path]:
    """A new bag path of ``target``'s name in a hidden folder beside it, moved onto
    ``target`` on success (the ROS 2 storage file is named after the bag's folder)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield stage / target.name
        (stage / target.name).rename(target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def replay(args: argparse.Namespace) -> int:
    """Run ``utpp replay BAG EXPERIMENT``: each controller's steering on a recorded drive."""
    check_output(args.out, kind="folder", command="replay", force=args.force)
    out_bag: Path | None = args.write_bag
    storage = bag_format(args.bag) if args.bag.exists() else "ros1"
    if out_bag is not None:
        flag = "--write-bag"
        if out_bag.exists():
            raise OutputError(
                out_bag, "exists; a bag is written new (choose another path)", flag=flag
            )
        if storage == "ros1" and out_bag.suffix != ".bag":
            raise OutputError(out_bag, "the copy of a ROS 1 bag is a .bag file", flag=flag)
        target, source = out_bag.resolve(), Path(args.bag).resolve()
        if target == Path(args.out).resolve():
            raise OutputError(out_bag, f"is --out {args.out}; choose another path", flag=flag)
        if source.is_dir() and target.is_relative_to(source):
            raise OutputError(out_bag, f"is inside the bag {args.bag} it copies", flag=flag)
        try:
            check_output(out_bag, kind="file" if storage == "ros1" else "folder")
        except OutputError as exc:  # named by its own option
            raise OutputError(exc.path, exc.reason, flag=flag) from None
    config = load_config(args.config)
    drive = read_drive(
        args.bag,
        args.pose_topic,
        args.path_topic,
        speed_topic=args.speed_topic,
        command_topic=args.command_topic,
        path=args.path,
        assume_same_frame=args.assume_same_frame,
        wheelbase=float(config.vehicle["wheelbase"]),
    )
    with tracker("replay"):
        result = replaying.replay(drive, config, args.controllers)
    with atomic_output(args.out) as stage:
        replaying.write_files(stage, result, config, str(args.config))
        if out_bag is not None:
            with _bag_output(out_bag) as tmp:
                store = ros_typestore(ros1=storage == "ros1")
                write_bag(tmp, storage, _steering_messages(result, store), copy_of=args.bag)
    n = int(result.rows.size)
    span = (drive.stamps[-1] - drive.stamps[0]) / 1e9
    print(
        f"replayed {n} poses of {drive.pose_topic} ({span:g} s of stamps) "
        f"with {len(result.specs)} controllers; wrote {args.out}"
        + (f" and {out_bag}" if out_bag is not None else "")
    )
    return 0
