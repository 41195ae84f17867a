"""Recorded drives: the poses, covariances, paths, speeds and commands of a ROS bag.

A *bag* is a ROS 2 bag folder (sqlite3 or MCAP storage) or a ROS 1 ``.bag`` file, read with
the `rosbags <https://pypi.org/project/rosbags/>`_ library (pure Python, no ROS
installation; the optional extra ``utpp[ros]``). :func:`read_drive` reads, in one pass over
the bag in its time order, what an open-loop replay needs (:mod:`utpp.study.replay`):

- the **pose topic**, ``geometry_msgs/PoseWithCovarianceStamped`` (AMCL,
  robot_localization) or ``nav_msgs/Odometry``: the header stamp, the position ``x, y``,
  the yaw of the orientation quaternion (its norm checked) and the ``x, y, yaw`` block
  (rows and columns 0, 1, 5) of the row-major 6x6 covariance [m^2, m^2, rad^2];
- the **path topic**, ``nav_msgs/Path``: its points ``x, y`` [m] (the first message, or with
  ``path="latest"`` each message, the latest before each pose);
- the **speed** [m/s]: the twist of an ``Odometry`` pose topic (``hypot`` of its linear
  ``x, y``), else the latest message of ``speed_topic`` (``Odometry``,
  ``geometry_msgs/TwistStamped``, ``std_msgs/Float64`` or ``Float32``) before each pose,
  else none (the experiment's ``[vehicle] speed``);
- the **recorded command** [rad] of each pose, the latest message of ``command_topic``
  before the next pose message (the command the vehicle applied from that pose on; for the
  last pose, the last command): ``ackermann_msgs/AckermannDriveStamped``
  (``drive.steering_angle``) or ``geometry_msgs/Twist`` (the kinematic bicycle's
  ``atan(L omega / v)``, NaN at ``v = 0``).

"Before" is the bag's order of reception; the table's times are the pose messages' header
stamps. Memory: the bag is streamed, and what is kept is a few numbers per pose message
(the replay's table), the paths used and the bag's topic list.

Bad input is one :class:`BagError` line naming the topic, the message's index and its stamp:
a bag that is damaged or truncated, a topic that is not in it (the topics that are), a
message type that is not one of the above, pose stamps that go back in time, a quaternion
whose norm is not 1, a covariance that is not finite, not symmetric or not positive
semidefinite, a path with fewer than two distinct points, a pose and a path in different
frames (unless ``assume_same_frame``).
"""

from __future__ import annotations

import math
import shutil
import sqlite3
import struct
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from utpp.errors import ConfigError
from utpp.roads.curve import Polyline, PolylineError
from utpp.roads.keys import MAX_COORDINATE, MAX_LENGTH, MAX_VARIANCES
from utpp.roads.table import MAX_PIECES
from utpp.sim.inputs import file_problem

__all__ = [
    "ACKERMANN",
    "COMMAND_TYPES",
    "PATH_TYPES",
    "POSE_TYPES",
    "ROSBAGS_MISSING",
    "SPEED_TYPES",
    "BagError",
    "BagTopic",
    "Drive",
    "ackermann_message",
    "bag_format",
    "drive_messages",
    "read_drive",
    "ros_typestore",
    "stamp_text",
    "write_bag",
]

ROSBAGS_MISSING = (
    "reading and writing ROS bags needs the rosbags library: pip install 'utpp[ros]' "
    "(or pip install rosbags)"
)

POSE_TYPES = ("geometry_msgs/msg/PoseWithCovarianceStamped", "nav_msgs/msg/Odometry")
PATH_TYPES = ("nav_msgs/msg/Path",)
SPEED_TYPES = (
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/TwistStamped",
    "std_msgs/msg/Float64",
    "std_msgs/msg/Float32",
)
COMMAND_TYPES = ("ackermann_msgs/msg/AckermannDriveStamped", "geometry_msgs/msg/Twist")
ACKERMANN = "ackermann_msgs/msg/AckermannDriveStamped"

_ACKERMANN_MSGS = {
    "ackermann_msgs/msg/AckermannDrive": (
        "float32 steering_angle\nfloat32 steering_angle_velocity\nfloat32 speed\n"
        "float32 acceleration\nfloat32 jerk\n"
    ),
    ACKERMANN: "std_msgs/Header header\nackermann_msgs/AckermannDrive drive\n",
}
"""The ackermann_msgs definitions (ros-drivers/ackermann_msgs), which no typestore of
rosbags has."""

QUATERNION_TOLERANCE = 1e-3
"""Largest ``| |q| - 1 |`` of an orientation quaternion."""
SYMMETRY_TOLERANCE = 1e-9
"""Largest ``|C_ij - C_ji|`` relative to the largest variance of a covariance block."""
PSD_TOLERANCE = 1e-12
"""Smallest eigenvalue allowed, relative to the largest variance: ``>= -1e-12 max C_ii``."""
_BLOCK = np.array([0, 1, 5])  # x, y, yaw of the 6x6 (x, y, z, roll, pitch, yaw)
_CHUNK = 8192


class BagError(ConfigError):
    """A bag, a topic or a message that cannot be replayed (one line; exit code 2)."""


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: its name, message type (``pkg/msg/Name``) and message count."""

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True, eq=False)
class Drive:
    """What :func:`read_drive` keeps of a bag: one row per pose message, in bag order.

    Attributes
    ----------
    bag : Path
    storage : str
        ``"ros1"``, ``"sqlite3"`` or ``"mcap"``.
    topics : tuple of BagTopic
        Every topic of the bag.
    pose_topic, path_topic, speed_topic, command_topic : str or None
    pose_type, command_type : str or None
    frame : str
        The pose messages' ``frame_id``.
    stamps : ndarray of int64, shape (n,)
        Header stamps [ns].
    times : ndarray of int64, shape (n,)
        Bag reception times [ns].
    poses : ndarray, shape (n, 3)
        ``x, y, yaw`` [m, m, rad].
    covariances : ndarray, shape (n, 3, 3)
        ``x, y, yaw`` covariance blocks [m^2, m^2, rad^2].
    speeds : ndarray, shape (n,)
        Speed [m/s]; NaN where the bag gives none (before the first speed message, or with
        no speed source at all).
    path_index : ndarray of int64, shape (n,)
        The path of each pose (an index of :attr:`paths`); -1 before the first path.
    paths : tuple of ndarray
        The paths ``(m, 2)`` [m] used, in bag order.
    path_stamps : tuple of int
        Their header stamps [ns].
    commands : ndarray, shape (n,)
        Recorded steering [rad]: the latest command before the next pose message; NaN where
        there is none (or without a command topic).
    path_messages : int
        Path messages in the bag (all of them, used or not).
    """

    bag: Path
    storage: str
    topics: tuple[BagTopic, ...]
    pose_topic: str
    path_topic: str | None
    speed_topic: str | None
    command_topic: str | None
    pose_type: str
    command_type: str | None
    frame: str
    stamps: NDArray[np.int64]
    times: NDArray[np.int64]
    poses: NDArray[np.float64]
    covariances: NDArray[np.float64]
    speeds: NDArray[np.float64]
    path_index: NDArray[np.int64]
    paths: tuple[NDArray[np.float64], ...]
    path_stamps: tuple[int, ...]
    commands: NDArray[np.float64]
    path_messages: int

    def __len__(self) -> int:
        return int(self.stamps.shape[0])


def stamp_text(stamp: int) -> str:
    """A stamp [ns] as ``sec.nanosec`` seconds, e.g. ``1700000000.020000000``."""
    sec, nsec = divmod(int(stamp), 1_000_000_000)
    return f"{sec}.{nsec:09d}"


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError:
        raise ConfigError(ROSBAGS_MISSING) from None
    return rosbags


def ros_typestore(ros1: bool = False) -> Any:
    """The rosbags typestore of ROS 1 Noetic or ROS 2 Humble with ``ackermann_msgs``."""
    _rosbags()
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    _add_ackermann(store, get_types_from_msg)
    return store


def _add_ackermann(store: Any, parse: Callable[[str, str], Any]) -> None:
    for name, text in _ACKERMANN_MSGS.items():
        if name not in store.fielddefs:
            store.register(parse(text, name))


def bag_format(path: Path) -> str:
    """``"ros1"`` for a ``.bag`` file, ``"sqlite3"`` or ``"mcap"`` for a ROS 2 bag folder
    (by its ``metadata.yaml``, else its files)."""
    if path.suffix == ".bag":
        return "ros1"
    meta = path / "metadata.yaml"
    if meta.is_file():
        text = meta.read_text(errors="replace")
        for plugin in ("mcap", "sqlite3"):
            if f"storage_identifier: {plugin}" in text:
                return plugin
    return "mcap" if any(path.glob("*.mcap")) else "sqlite3"


def _damaged(bag: Path, exc: BaseException) -> BagError:
    what = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return BagError(f"{bag}: not a readable bag (damaged or truncated?): {what}")


def _reader_errors() -> tuple[type[BaseException], ...]:
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    return (
        AnyReaderError,
        Reader1Error,
        Reader2Error,
        SerdeError,
        sqlite3.Error,
        struct.error,
        EOFError,
        KeyError,
        IndexError,
        ValueError,
        UnicodeDecodeError,
        OSError,
        *_optional_errors(),
    )


def _optional_errors() -> tuple[type[BaseException], ...]:
    out: list[type[BaseException]] = []
    try:
        import apsw

        out.append(apsw.Error)
    except ImportError:  # rosbags reads sqlite3 bags with apsw when it is there
        pass
    return tuple(out)


def _topic(
    topics: Mapping[str, BagTopic], name: str, flag: str, allowed: Sequence[str]
) -> BagTopic:
    if name not in topics:
        have = ", ".join(f"{t.name} ({t.msgtype.replace('/msg/', '/')})" for t in topics.values())
        raise BagError(f"{flag} {name}: no such topic in the bag; its topics: {have or 'none'}")
    topic = topics[name]
    if topic.msgtype not in allowed:
        shown = " or ".join(a.replace("/msg/", "/") for a in allowed)
        raise BagError(
            f"{flag} {name}: message type {topic.msgtype.replace('/msg/', '/')}, expected {shown}"
        )
    return topic


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


_FULL = (0, 1, 5)  # the 6x6 index of each row of the x, y, yaw block, for messages


MAX_PATH_POINTS = MAX_PIECES + 1
"""The most points of a path message: one road-table piece per stretch between two points
(:data:`utpp.roads.table.MAX_PIECES`)."""


def _path_points(topic: str, i: int, msg: Any) -> NDArray[np.float64]:
    stamp = _stamp(msg.header)
    if len(msg.poses) > MAX_PATH_POINTS:  # before converting them: 600,000 points take 10 s
        raise BagError(
            f"{topic} message {i} (stamp {stamp_text(stamp)} s): {len(msg.poses):,} points, "
            f"expected at most {MAX_PATH_POINTS:,} (one road-table piece per stretch between "
            "two points); thin the path out"
        )
    pts = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses], dtype=float)
    pts = pts.reshape(-1, 2)
    where = f"{topic} message {i} (stamp {stamp_text(stamp)} s)"
    if not np.all(np.abs(pts) <= MAX_COORDINATE):
        k = int(np.argmax(~np.all(np.abs(pts) <= MAX_COORDINATE, axis=1)))
        raise BagError(
            f"{where}: point {k} = {pts[k].tolist()}: expected finite coordinates within "
            f"{MAX_COORDINATE:g} m"
        )
    try:
        Polyline(pts)
    except PolylineError as exc:
        if len(pts) < 2:
            raise BagError(
                f"{where}: {len(pts)} point{'s' if len(pts) != 1 else ''}, a path needs at least 2"
            ) from None
        at = "" if exc.index is None else f"point {exc.index}: "
        raise BagError(f"{where}: {at}{exc.reason}") from None
    return pts


def _speed_of(msg: Any, msgtype: str) -> float:
    if msgtype == "nav_msgs/msg/Odometry":
        lin = msg.twist.twist.linear
        return math.hypot(lin.x, lin.y)
    if msgtype == "geometry_msgs/msg/TwistStamped":
        return math.hypot(msg.twist.linear.x, msg.twist.linear.y)
    return abs(float(msg.data))


def _command_of(msg: Any, msgtype: str, wheelbase: float) -> float:
    if msgtype == ACKERMANN:
        return float(msg.drive.steering_angle)
    v, omega = float(msg.linear.x), float(msg.angular.z)
    return math.atan(wheelbase * omega / v) if v != 0.0 else math.nan


def read_drive(
    bag: str | Path,
    pose_topic: str,
    path_topic: str | None,
    *,
    speed_topic: str | None = None,
    command_topic: str | None = None,
    path: str = "first",
    assume_same_frame: bool = False,
    wheelbase: float = 1.0,
) -> Drive:
    """Read a recorded drive from a bag (module docstring).

    Parameters
    ----------
    bag : path
        A ROS 2 bag folder or a ROS 1 ``.bag`` file.
    pose_topic : str
        ``PoseWithCovarianceStamped`` or ``Odometry``.
    path_topic : str or None
        ``nav_msgs/Path``; None: no path (the experiment's road).
    speed_topic : str, optional
        Read when the pose topic is not ``Odometry``.
    command_topic : str, optional
        ``AckermannDriveStamped`` or ``Twist``.
    path : {"first", "latest"}
        The first path message for every pose, or the latest before each pose.
    assume_same_frame : bool
        Accept pose and path messages of different ``frame_id``.
    wheelbase : float
        ``L`` [m] of a ``Twist`` command's steering.

    Raises
    ------
    BagError
        One line (module docstring); a missing rosbags is a ConfigError naming the extra.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    p = Path(bag)
    if path not in ("first", "latest"):
        raise BagError(f"--path {path!r}: expected 'first' or 'latest'")
    if not p.exists():
        raise BagError(f"{p}: no such bag (a ROS 2 bag folder or a ROS 1 .bag file)")
    problem = None if p.is_dir() else file_problem(p)
    if problem is not None:  # a named pipe or a device would be read forever
        raise BagError(f"{p}: {problem}, expected a ROS 2 bag folder or a ROS 1 .bag file")
    if p.is_dir() and not (p / "metadata.yaml").is_file():
        # rosbags: "Expected metadata file 'bag' does not exist."
        raise BagError(
            f"{p}: a folder without metadata.yaml, expected a ROS 2 bag folder (metadata.yaml "
            "and its .db3 or .mcap files) or a ROS 1 .bag file"
        )
    storage = bag_format(p) if p.is_dir() or p.suffix == ".bag" else "ros1"
    errors = _reader_errors()
    try:
        reader = AnyReader([p], default_typestore=ros_typestore(ros1=storage == "ros1"))
        with reader:
            return _read(
                reader, p, storage, pose_topic, path_topic, speed_topic, command_topic, path,
                assume_same_frame, wheelbase,
            )  # fmt: skip
    except BagError:
        raise
    except errors as exc:
        raise _damaged(p, exc) from None


def _read(
    reader: Any,
    bag: Path,
    storage: str,
    pose_topic: str,
    path_topic: str | None,
    speed_topic: str | None,
    command_topic: str | None,
    path_mode: str,
    assume_same_frame: bool,
    wheelbase: float,
) -> Drive:
    from rosbags.highlevel import AnyReader

    assert isinstance(reader, AnyReader)
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for c in reader.connections:
        counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        types.setdefault(c.topic, c.msgtype)
    topics = {t: BagTopic(t, types[t], counts[t]) for t in sorted(counts)}
    pose = _topic(topics, pose_topic, "--pose-topic", POSE_TYPES)
    odometry = pose.msgtype == "nav_msgs/msg/Odometry"
    path_t = None if path_topic is None else _topic(topics, path_topic, "--path-topic", PATH_TYPES)
    speed_t = None
    if speed_topic is not None and not odometry:
        speed_t = _topic(topics, speed_topic, "--speed-topic", SPEED_TYPES)
    command_t = None
    if command_topic is not None:
        command_t = _topic(topics, command_topic, "--command-topic", COMMAND_TYPES)
    wanted = {t.name for t in (pose, path_t, speed_t, command_t) if t is not None}
    connections = [c for c in reader.connections if c.topic in wanted]
    deserialize: Callable[[Any, str], Any] = reader.deserialize
    poses = _PoseChunks(pose_topic, pose.msgtype, storage == "ros1", deserialize)
    raws: list[bytes] = []
    times: list[int] = []
    holds: list[tuple[float, float, float]] = []
    paths: list[NDArray[np.float64]] = []
    path_stamps: list[int] = []
    path_frame: str | None = None
    speed = math.nan
    command = math.nan
    current = -1.0
    n_path = 0
    hold = (speed, command, current)
    for conn, t, raw in reader.messages(connections=connections):
        topic = conn.topic
        if topic == pose_topic:
            raws.append(raw)
            times.append(t)
            holds.append(hold)
            if len(raws) == _CHUNK:
                poses.add(raws, times, holds)
                raws, times, holds = [], [], []
            continue
        if path_t is not None and topic == path_topic:
            n_path += 1
            if path_mode == "first" and paths:
                continue
            msg = deserialize(raw, path_t.msgtype)
            pts = _path_points(path_topic, n_path - 1, msg)
            if paths and np.array_equal(pts, paths[-1]) and msg.header.frame_id == path_frame:
                continue  # a republished plan
            if path_frame is not None and msg.header.frame_id != path_frame:
                raise BagError(
                    f"{path_topic} message {n_path - 1} (stamp {stamp_text(_stamp(msg.header))}"
                    f" s): frame_id {msg.header.frame_id!r}, message 0 has {path_frame!r}"
                )
            path_frame = msg.header.frame_id
            paths.append(pts)
            path_stamps.append(_stamp(msg.header))
            current = float(len(paths) - 1)
        elif speed_t is not None and topic == speed_topic:
            speed = _speed_of(deserialize(raw, speed_t.msgtype), speed_t.msgtype)
        elif command_t is not None and topic == command_topic:
            command = _command_of(deserialize(raw, command_t.msgtype), command_t.msgtype, wheelbase)
        hold = (speed, command, current)
    if raws:
        poses.add(raws, times, holds)
    if poses.n == 0:
        raise BagError(f"--pose-topic {pose_topic}: no message in the bag")
    if path_t is not None and not paths:
        raise BagError(f"--path-topic {path_topic}: no message in the bag")
    frame = poses.frame
    assert frame is not None
    if path_frame is not None and path_frame != frame and not assume_same_frame:
        raise BagError(
            f"--pose-topic {pose_topic} is in frame {frame!r} but --path-topic {path_topic} in "
            f"{path_frame!r}: transform one into the other, or pass --assume-same-frame"
        )
    table = np.concatenate(poses.rows)
    held = np.concatenate(poses.held)
    index = held[:, 2].astype(np.int64)
    if path_mode == "first":  # every pose, earlier ones too, follows the first path
        index[:] = 0
    return Drive(
        bag=bag,
        storage=storage,
        topics=tuple(topics.values()),
        pose_topic=pose_topic,
        path_topic=path_topic,
        speed_topic=pose_topic if odometry else speed_topic,
        command_topic=command_topic,
        pose_type=pose.msgtype,
        command_type=None if command_t is None else command_t.msgtype,
        frame=frame,
        stamps=np.concatenate(poses.stamps),
        times=np.concatenate(poses.times),
        poses=np.ascontiguousarray(table[:, :3]),
        covariances=np.concatenate(poses.covariances),
        speeds=np.ascontiguousarray(table[:, 3]) if odometry else held[:, 0].copy(),
        path_index=index,
        paths=tuple(paths),
        path_stamps=tuple(path_stamps),
        commands=np.append(held[1:, 1], command),  # in force until the next pose
        path_messages=n_path,
    )


class _PoseChunks:
    """The pose messages of a bag, decoded and checked a chunk at a time.

    A chunk whose messages all have the same layout (the same length, hence the same
    ``frame_id`` length: the usual case) is decoded from the serialized bytes at once,
    little-endian CDR (ROS 2) or ROS 1, as rosbags would deserialize it (the tests compare
    the two); any other chunk message by message with rosbags."""

    def __init__(
        self, topic: str, msgtype: str, ros1: bool, deserialize: Callable[[Any, str], Any]
    ) -> None:
        self.topic = topic
        self.msgtype = msgtype
        self.odometry = msgtype == "nav_msgs/msg/Odometry"
        self.ros1 = ros1
        self.deserialize = deserialize
        self.width = 43 + (42 if self.odometry else 0)  # pose 7, cov 36, (twist 6, cov 36)
        self.frame: str | None = None
        self.last: int | None = None
        self.n = 0
        self.stamps: list[NDArray[np.int64]] = []
        self.times: list[NDArray[np.int64]] = []
        self.rows: list[NDArray[np.float64]] = []
        self.covariances: list[NDArray[np.float64]] = []
        self.held: list[NDArray[np.float64]] = []

    def _fast(
        self, raws: list[bytes]
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], list[str]] | None:
        size = len(raws[0])
        if size < 16 or any(len(r) != size for r in raws):
            return None
        b = np.frombuffer(b"".join(raws), dtype=np.uint8).reshape(len(raws), size)
        if not self.ros1 and not (np.all(b[:, 0] == 0) and np.all(b[:, 1] == 1)):
            return None  # not little-endian CDR

        def u32(col: NDArray[np.uint8]) -> NDArray[np.int64]:
            return np.ascontiguousarray(col).view("<u4").reshape(-1).astype(np.int64)

        sec = u32(b[:, 4:8])
        if not self.ros1:
            sec = np.where(sec >= 2**31, sec - 2**32, sec)  # int32 in ROS 2
        nsec = u32(b[:, 8:12])
        n_frame = int(b[0, 12:16].view("<u4")[0])
        p = 16 + n_frame
        if p > size or not np.all(u32(b[:, 12:16]) == n_frame):
            return None
        frame_bytes = b[:, 16 : 16 + n_frame]
        if self.odometry:
            if not self.ros1:
                p = 4 + -(-(p - 4) // 4) * 4
            if p + 4 > size:
                return None
            n_child = int(b[0, p : p + 4].view("<u4")[0])
            if not np.all(u32(b[:, p : p + 4]) == n_child):
                return None
            p += 4 + n_child
        if not self.ros1:
            p = 4 + -(-(p - 4) // 8) * 8
        if p + 8 * self.width != size:
            return None
        values = np.ascontiguousarray(b[:, p:]).view("<f8").reshape(len(raws), self.width)
        same = np.all(frame_bytes == frame_bytes[0], axis=1)
        first = bytes(frame_bytes[0])
        name = first[:-1] if not self.ros1 else first
        frames = [name.decode("utf-8", "replace")] * len(raws)
        if not same.all():
            k = int(np.argmin(same))
            other = bytes(frame_bytes[k])
            frames[k] = (other[:-1] if not self.ros1 else other).decode("utf-8", "replace")
            frames[k + 1 :] = frames[k : k + 1] * (len(raws) - k - 1)
        return sec * 1_000_000_000 + nsec, values, frames

    def _slow(self, raws: list[bytes]) -> tuple[NDArray[np.int64], NDArray[np.float64], list[str]]:
        values = np.empty((len(raws), self.width))
        stamps = np.empty(len(raws), dtype=np.int64)
        frames: list[str] = []
        for k, raw in enumerate(raws):
            msg = self.deserialize(raw, self.msgtype)
            stamps[k] = _stamp(msg.header)
            frames.append(msg.header.frame_id)
            pose = msg.pose.pose
            row = values[k]
            row[0:3] = (pose.position.x, pose.position.y, pose.position.z)
            o = pose.orientation
            row[3:7] = (o.x, o.y, o.z, o.w)
            row[7:43] = msg.pose.covariance
            if self.odometry:
                tw = msg.twist.twist
                row[43:49] = (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x,
                              tw.angular.y, tw.angular.z)  # fmt: skip
                row[49:85] = msg.twist.covariance
        return stamps, values, frames

    def add(self, raws: list[bytes], times: list[int], holds: Sequence[tuple[float, ...]]) -> None:
        """Decode and check a chunk of pose messages (a bad one stops the reading)."""
        decoded = self._fast(raws)
        stamps, values, frames = decoded if decoded is not None else self._slow(raws)
        first = self.n
        topic = self.topic
        if self.frame is None:
            self.frame = frames[0]
        problems: list[tuple[int, str]] = []
        prev = np.concatenate(([stamps[0] if self.last is None else self.last], stamps[:-1]))
        back = np.flatnonzero(stamps < prev)
        if back.size:
            k = int(back[0])
            problems.append((k, f"stamp goes back in time from message {first + k - 1} "
                                f"(stamp {stamp_text(int(prev[k]))} s)"))  # fmt: skip
        k = next((j for j, f in enumerate(frames) if f != self.frame), -1)
        if k >= 0:
            problems.append((k, f"frame_id {frames[k]!r}, message 0 has {self.frame!r}"))
        quat = values[:, 3:7]
        norm = np.sqrt(np.einsum("ij,ij->i", quat, quat))
        bad_q = ~(np.abs(norm - 1.0) <= QUATERNION_TOLERANCE)
        if bad_q.any():
            k = int(np.argmax(bad_q))
            x, y, z, w = quat[k].tolist()
            problems.append((k, f"orientation quaternion (x, y, z, w) = ({x:g}, {y:g}, {z:g}, "
                                f"{w:g}) has norm {norm[k]:.9g}, expected 1 (within "
                                f"{QUATERNION_TOLERANCE:g})"))  # fmt: skip
        pos_ok = np.all(np.abs(values[:, :2]) <= MAX_COORDINATE, axis=1)
        if not pos_ok.all():
            k = int(np.argmin(pos_ok))
            where = f"position (x, y) = ({float(values[k, 0])!r}, {float(values[k, 1])!r})"
            problems.append((k, f"{where}, expected coordinates within {MAX_COORDINATE:g} m"))
        cov = values[:, 7:43].reshape(-1, 6, 6)[:, _BLOCK][:, :, _BLOCK]
        problem = _covariance_problem(cov)
        if problem is not None:
            problems.append(problem)
        if self.odometry:
            speed = np.hypot(values[:, 43], values[:, 44])
            ok = np.isfinite(speed)
            if not ok.all():
                k = int(np.argmin(ok))
                vx, vy = float(values[k, 43]), float(values[k, 44])
                problems.append((k, f"twist linear (x, y) = ({vx!r}, {vy!r}), expected finite"))
        else:
            speed = np.full(len(raws), math.nan)
        if problems:
            k, what = min(problems, key=lambda p: p[0])
            raise BagError(
                f"{topic} message {first + k} (stamp {stamp_text(int(stamps[k]))} s): {what}"
            )
        x, y, z, w = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
        # yaw of the z-y-x Euler angles; both arguments scale with |q|^2 (no normalization)
        yaw = np.arctan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)
        self.rows.append(np.column_stack((values[:, 0], values[:, 1], yaw, speed)))
        self.covariances.append(np.ascontiguousarray(cov))
        self.stamps.append(stamps)
        self.times.append(np.asarray(times, dtype=np.int64))
        self.held.append(np.asarray(holds, dtype=np.float64).reshape(-1, 3))
        self.last = int(stamps[-1])
        self.n += len(raws)


def _covariance_problem(cov: NDArray[np.float64]) -> tuple[int, str] | None:
    """The first block ``(m, 3, 3)`` that is not finite, not symmetric or not positive
    semidefinite, and what it is; None when all are."""
    finite = np.isfinite(cov).all(axis=(1, 2))
    if not finite.all():
        k = int(np.argmin(finite))
        bad = np.argwhere(~np.isfinite(cov[k]))[0]
        return k, (
            f"covariance [{_FULL[bad[0]]}][{_FULL[bad[1]]}] = {float(cov[k][tuple(bad)])!r}, "
            "expected a finite number"
        )
    diag = np.diagonal(cov, axis1=1, axis2=2)
    large = diag > np.asarray(MAX_VARIANCES)  # the range of utpp.Tracker and the config
    if large.any():
        k, c = (int(a) for a in np.argwhere(large)[0])
        unit = "rad^2" if c == 2 else "m^2"
        return k, (
            f"covariance [{_FULL[c]}][{_FULL[c]}] = {float(diag[k, c]):g}, expected a variance "
            f"<= {MAX_VARIANCES[c]:g} {unit} (standard deviations of at most {MAX_LENGTH:g} m "
            "in x, y and one turn in yaw)"
        )
    scale = np.maximum(np.abs(np.diagonal(cov, axis1=1, axis2=2)).max(axis=1), 1e-300)
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max(axis=(1, 2))
    bad_sym = asym > SYMMETRY_TOLERANCE * scale
    if bad_sym.any():
        k = int(np.argmax(bad_sym))
        i, j = np.unravel_index(np.argmax(np.abs(cov[k] - cov[k].T)), (3, 3))
        return k, (
            f"covariance is not symmetric: [{_FULL[i]}][{_FULL[j]}] = {float(cov[k, i, j])!r} "
            f"but [{_FULL[j]}][{_FULL[i]}] = {float(cov[k, j, i])!r} (of the row-major 6x6 "
            "matrix)"
        )
    # positive semidefinite within the tolerance <=> C + tol * scale * I positive definite
    shifted = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    shifted = shifted + (2.0 * PSD_TOLERANCE * scale)[:, None, None] * np.eye(3)
    try:
        np.linalg.cholesky(shifted)
        return None
    except np.linalg.LinAlgError:
        pass
    low = np.linalg.eigvalsh(cov)[:, 0]
    bad_psd = low < -PSD_TOLERANCE * scale
    if not bad_psd.any():
        return None
    k = int(np.argmax(bad_psd))
    return k, (
        f"covariance (x, y, yaw block) is not positive semidefinite: smallest eigenvalue "
        f"{low[k]:.6g}, expected >= 0"
    )


# --- writing --------------------------------------------------------------------------------


def _header(store: Any, stamp: int, frame: str, ros1: bool) -> Any:
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    sec, nsec = divmod(int(stamp), 1_000_000_000)
    if ros1:
        return Header(seq=0, stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)
    return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)


def ackermann_message(store: Any, stamp: int, frame: str, steer: float, speed: float) -> Any:
    """An ``AckermannDriveStamped`` of ``steer`` [rad] and ``speed`` [m/s]."""
    ros1 = "seq" in store.types["std_msgs/msg/Header"].__dataclass_fields__
    Drive_ = store.types["ackermann_msgs/msg/AckermannDrive"]
    return store.types[ACKERMANN](
        header=_header(store, stamp, frame, ros1),
        drive=Drive_(
            steering_angle=float(steer),
            steering_angle_velocity=0.0,
            speed=float(speed),
            acceleration=0.0,
            jerk=0.0,
        ),
    )


def drive_messages(
    store: Any,
    stamps: NDArray[np.int64],
    poses: NDArray[np.float64],
    covariances: NDArray[np.float64],
    *,
    frame: str = "map",
    pose_topic: str = "/amcl_pose",
    path: NDArray[np.float64] | None = None,
    path_topic: str = "/plan",
    odometry_speeds: NDArray[np.float64] | None = None,
    commands: NDArray[np.float64] | None = None,
    command_topic: str = "/cmd",
    times: NDArray[np.int64] | None = None,
) -> Iterator[tuple[str, str, int, Any]]:
    """The messages of a recorded drive, for :func:`write_bag`: the path first (at the first
    stamp), then per pose its ``PoseWithCovarianceStamped`` (or, with ``odometry_speeds``
    [m/s], an ``Odometry`` moving at that speed along its yaw) with the ``x, y, yaw``
    covariance ``(n, 3, 3)`` in its 6x6 matrix, and the command ``AckermannDriveStamped``
    [rad] when given; each at its header stamp [ns] (or at ``times`` [ns] in the bag)."""
    at = stamps if times is None else times
    ros1 = "seq" in store.types["std_msgs/msg/Header"].__dataclass_fields__
    t = store.types
    Point, Quat = t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"]
    Pose, Vec = t["geometry_msgs/msg/Pose"], t["geometry_msgs/msg/Vector3"]

    def pose_of(x: float, y: float, yaw: float) -> Any:
        return Pose(
            position=Point(x=float(x), y=float(y), z=0.0),
            orientation=Quat(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)),
        )

    if path is not None:
        PoseStamped = t["geometry_msgs/msg/PoseStamped"]
        points = [
            PoseStamped(header=_header(store, int(stamps[0]), frame, ros1), pose=pose_of(x, y, 0.0))
            for x, y in np.asarray(path, dtype=float)
        ]
        msg = t["nav_msgs/msg/Path"](
            header=_header(store, int(stamps[0]), frame, ros1), poses=points
        )
        yield path_topic, "nav_msgs/msg/Path", int(stamps[0]), msg
    pwc = t["geometry_msgs/msg/PoseWithCovariance"]
    for i in range(len(stamps)):
        stamp = int(stamps[i])
        full = np.zeros((6, 6))
        full[np.ix_(_BLOCK, _BLOCK)] = covariances[i]
        body = pwc(pose=pose_of(*poses[i]), covariance=full.ravel())
        header = _header(store, stamp, frame, ros1)
        if odometry_speeds is None:
            msgtype = "geometry_msgs/msg/PoseWithCovarianceStamped"
            msg = t[msgtype](header=header, pose=body)
        else:
            msgtype = "nav_msgs/msg/Odometry"
            twist = t["geometry_msgs/msg/Twist"](
                linear=Vec(x=float(odometry_speeds[i]), y=0.0, z=0.0),
                angular=Vec(x=0.0, y=0.0, z=0.0),
            )
            tw = t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36))
            msg = t[msgtype](header=header, child_frame_id="base_link", pose=body, twist=tw)
        yield pose_topic, msgtype, int(at[i]), msg
        if commands is not None:
            yield (
                command_topic,
                ACKERMANN,
                int(at[i]),
                ackermann_message(store, stamp, "base_link", float(commands[i]), 0.0),
            )


class _BagWriter:
    """A rosbags writer of any of the three formats, raw or typed messages."""

    def __init__(self, path: Path, storage: str, store: Any) -> None:
        self.storage = storage
        self.store = store
        if storage == "ros1":
            from rosbags.rosbag1 import Writer as Writer1

            self.writer: Any = Writer1(path)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            self.writer = Writer2(path, version=9, storage_plugin=plugin)
        self.connections: dict[str, Any] = {}

    def __enter__(self) -> _BagWriter:
        self.writer.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.writer.close()

    def topic(self, name: str, msgtype: str) -> Any:
        if name not in self.connections:
            self.connections[name] = self.writer.add_connection(name, msgtype, typestore=self.store)
        return self.connections[name]

    def raw(self, name: str, msgtype: str, time: int, data: bytes | memoryview) -> None:
        self.writer.write(self.topic(name, msgtype), int(time), data)

    def message(self, name: str, msgtype: str, time: int, msg: Any) -> None:
        if self.storage == "ros1":
            data = self.store.serialize_ros1(msg, msgtype)
        else:
            data = self.store.serialize_cdr(msg, msgtype)
        self.raw(name, msgtype, time, data)


def write_bag(
    path: str | Path,
    storage: str,
    messages: Iterator[tuple[str, str, int, Any]],
    *,
    copy_of: str | Path | None = None,
) -> None:
    """Write a new bag of ``storage`` (``"ros1"``, ``"sqlite3"``, ``"mcap"``) at ``path``
    (which must not exist) from ``(topic, msgtype, time [ns], message)`` items built with
    :func:`ros_typestore` (or its ``ackermann_message``), merged by time with every message
    of the bag ``copy_of`` (of the same storage's ROS version) when given.

    Raises
    ------
    BagError
        ``copy_of`` cannot be read; ConfigError without rosbags.
    """
    _rosbags()
    target = Path(path)
    ros1 = storage == "ros1"
    store = ros_typestore(ros1=ros1)
    if copy_of is None:
        with _BagWriter(target, storage, store) as w:
            for topic, msgtype, time, msg in messages:
                w.message(topic, msgtype, time, msg)
        return
    from rosbags.highlevel import AnyReader

    source = Path(copy_of)
    try:
        with AnyReader([source], default_typestore=store) as reader:
            for name, text in _ACKERMANN_MSGS.items():
                if name not in reader.typestore.fielddefs:
                    from rosbags.typesys import get_types_from_msg

                    reader.typestore.register(get_types_from_msg(text, name))
            w = _BagWriter(target, storage, reader.typestore)
            with w:
                pending = next(messages, None)
                for conn, t, raw in reader.messages():
                    while pending is not None and pending[2] <= t:
                        w.message(*pending)
                        pending = next(messages, None)
                    w.raw(conn.topic, conn.msgtype, t, raw)
                while pending is not None:
                    w.message(*pending)
                    pending = next(messages, None)
    except BagError:
        raise
    except _reader_errors() as exc:
        if target.exists():
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        raise _damaged(source, exc) from None
