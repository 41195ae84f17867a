"""``utpp replay``: recorded drives in ROS 1 and ROS 2 bags (sqlite3, MCAP) written with
rosbags, steered by every controller; the steering against the paper's closed form on
straight paths, and every refused input as one line with exit code 2 and nothing written."""

from __future__ import annotations

import csv
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from utpp.cli import main
from utpp.controllers.pure_pursuit import PurePursuit
from utpp.controllers.ut_pure_pursuit import UnscentedPurePursuit
from utpp.errors import ConfigError
from utpp.roads import Line
from utpp.sim import bag as bags
from utpp.sim.tracker import Tracker
from utpp.uncertainty.unscented import PoseCovariance

FORMATS = ("ros1", "sqlite3", "mcap")
WHEELBASE, SPEED, D = 1.5, 2.0, 2.0  # d_l = K_d v = 1 s * 2 m/s
N = 120
T0 = 1_700_000_000_000_000_000

EXPERIMENT = """
[road]
type = "line"
[vehicle]
wheelbase = 1.5
speed = 2.0
max_steer_deg = 60.0
[controller]
type = "pp"
lookahead_gain = 1.0
min_lookahead = 0.5
[uncertainty.vehicle]
sigma_x = 0.3
sigma_y = 0.3
sigma_yaw_deg = 10.0
[uncertainty.road]
sigma_x = 0.0
sigma_y = {road_sigma}
sigma_yaw_deg = 0.0
"""


def _name(fmt: str) -> str:
    return "drive.bag" if fmt == "ros1" else f"drive_{fmt}"


def drive_arrays(angle_deg: float, seed: int = 1):
    """Poses near the straight path through (1, 2) at ``angle_deg``, each with its own
    random positive definite covariance, 50 Hz stamps."""
    rng = np.random.default_rng(seed)
    psi = math.radians(angle_deg)
    s = np.linspace(0.0, 30.0, N)
    lateral = rng.uniform(-0.5, 0.5, N)
    x = 1.0 + s * math.cos(psi) - lateral * math.sin(psi)
    y = 2.0 + s * math.sin(psi) + lateral * math.cos(psi)
    yaw = psi + rng.uniform(-0.2, 0.2, N)
    a = rng.normal(size=(N, 3, 3)) * np.array([0.15, 0.15, 0.05])[:, None]
    cov = a @ np.swapaxes(a, 1, 2) + np.diag([1e-4, 1e-4, 1e-5])
    stamps = T0 + np.arange(N, dtype=np.int64) * 20_000_000
    path = np.array([[1.0, 2.0], [1.0 + 100 * math.cos(psi), 2.0 + 100 * math.sin(psi)]])
    return stamps, np.column_stack((x, y, yaw)), cov, path


def write(path: Path, fmt: str, angle: float = 0.0, **kwargs) -> Path:
    stamps, poses, cov, plan = drive_arrays(angle)
    store = bags.ros_typestore(ros1=fmt == "ros1")
    args = dict(path=plan)
    args.update(kwargs.pop("override", {}))
    stamps = kwargs.pop("stamps", stamps)
    cov = kwargs.pop("cov", cov)
    bags.write_bag(path, fmt, bags.drive_messages(store, stamps, poses, cov, **args, **kwargs))
    return path


@pytest.fixture(scope="module")
def bag_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bags")
    for angle in (0, 45):
        for fmt in FORMATS:
            (root / str(angle)).mkdir(exist_ok=True)
            write(root / str(angle) / _name(fmt), fmt, float(angle))
    return root


@pytest.fixture(scope="module")
def experiment(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("exp") / "line.toml"
    p.write_text(EXPERIMENT.format(road_sigma=0.0))
    return p


def run(capsys, *args: str) -> tuple[int, str]:
    code = main([str(a) for a in args] + ["--quiet"])
    return code, capsys.readouterr().err


def table(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    with (folder / "steering.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, dict[str, list]] = {}
    for r in rows:
        d = out.setdefault(r["controller"], {})
        for k, v in r.items():
            if k != "controller":
                d.setdefault(k, []).append(float(v))
    return {c: {k: np.array(v) for k, v in d.items()} for c, d in out.items()}


# --- the closed form ------------------------------------------------------------------------


def pp_closed_form(poses, psi, x0=1.0, y0=2.0, d=D, wheelbase=WHEELBASE):
    """Paper eq. 18-23 on the straight road through (x0, y0) at heading psi: the look-ahead
    point at distance d on the road, in the vehicle frame, y_e = -l cos(phi) + sqrt(d^2 -
    l^2) sin(phi) (l the vehicle's signed offset left of the road, phi = psi - yaw), and
    delta = atan(2 L y_e / d^2)."""
    x, y, yaw = poses[..., 0], poses[..., 1], poses[..., 2]
    lat = -math.sin(psi) * (x - x0) + math.cos(psi) * (y - y0)
    phi = psi - yaw
    assert np.all(np.abs(lat) < d)
    y_e = -lat * np.cos(phi) + np.sqrt(d * d - lat * lat) * np.sin(phi)
    return np.arctan(2.0 * wheelbase * y_e / (d * d))


def utpp_closed_form(poses, cov, psi, alpha, kappa=0.0):
    """Paper eq. 3-5, 38-39: the weighted mean of PP's angle over the 7 scaled sigma points
    X_0 = mu, X_0 +- sqrt(alpha^2 (3 + kappa)) S_j (S the Cholesky factor of the message's
    covariance), W_0 = 1 - 3 / (alpha^2 (3 + kappa)), W_j = 1 / (2 alpha^2 (3 + kappa))."""
    scale = alpha * alpha * (3.0 + kappa)
    s = np.linalg.cholesky(cov)  # (n, 3, 3)
    points = [poses]
    for j in range(3):
        col = math.sqrt(scale) * s[:, :, j]
        points += [poses + col, poses - col]
    w = np.array([1.0 - 3.0 / scale] + [1.0 / (2.0 * scale)] * 6)
    return sum(wi * pp_closed_form(p, psi) for wi, p in zip(w, points, strict=True))


@pytest.mark.parametrize("angle", [0, 45])
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_message_steers_as_the_closed_form(capsys, tmp_path, bag_dir, experiment, fmt, angle):
    out = tmp_path / "out"
    code, err = run(
        capsys, "replay", bag_dir / str(angle) / _name(fmt), experiment, "--pose-topic",
        "/amcl_pose", "--path-topic", "/plan", "--controllers", "pp,utpp,utpp:ut.alpha=0.5",
        "--out", out,
    )  # fmt: skip
    assert code == 0, err
    got = table(out)
    _, poses, cov, _ = drive_arrays(float(angle))
    psi = math.radians(angle)
    assert got["pp"]["steer"].size == N
    np.testing.assert_allclose(got["pp"]["steer"], pp_closed_form(poses, psi), rtol=0, atol=1e-9)
    for label, alpha in (("utpp", 1e-3), ("utpp:ut.alpha=0.5", 0.5)):
        expected = utpp_closed_form(poses, cov, psi, alpha)
        np.testing.assert_allclose(got[label]["steer"], expected, rtol=0, atol=1e-9)
    # the covariance matters: with alpha = 0.5 UTPP differs from PP by more than the tolerance
    assert np.abs(got["utpp:ut.alpha=0.5"]["steer"] - got["pp"]["steer"]).max() > 1e-3
    lat = -math.sin(psi) * (poses[:, 0] - 1.0) + math.cos(psi) * (poses[:, 1] - 2.0)
    np.testing.assert_allclose(got["pp"]["lateral"], lat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got["pp"]["t"], np.arange(N) * 0.02, rtol=0, atol=1e-12)
    assert not got["pp"]["fallback"].any()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["counts"]["pose_messages"] == N
    assert summary["storage"] == fmt
    assert {t["name"] for t in summary["topics"]} == {"/amcl_pose", "/plan"}
    assert summary["provenance"]["package"] == "utpp"
    assert (out / "steering.png").stat().st_size > 10_000


def test_the_road_covariance_still_adds(capsys, tmp_path, bag_dir) -> None:
    exp = tmp_path / "road.toml"
    exp.write_text(EXPERIMENT.format(road_sigma=0.2))
    out = tmp_path / "out"
    code, err = run(
        capsys, "replay", bag_dir / "45" / _name("mcap"), exp, "--pose-topic", "/amcl_pose",
        "--path-topic", "/plan", "--controllers", "utpp:ut.alpha=0.5", "--out", out,
    )  # fmt: skip
    assert code == 0, err
    _, poses, cov, _ = drive_arrays(45.0)
    road = PoseCovariance.from_std(0.0, 0.2, 0.0).matrix
    expected = utpp_closed_form(poses, cov + road, math.radians(45), 0.5)
    np.testing.assert_allclose(table(out)["utpp:ut.alpha=0.5"]["steer"], expected, atol=1e-9)
    without = utpp_closed_form(poses, cov, math.radians(45), 0.5)
    assert np.abs(expected - without).max() > 1e-3


def test_the_three_formats_give_the_same_table(capsys, tmp_path, bag_dir, experiment) -> None:
    for angle in (0, 45):
        texts = []
        for fmt in FORMATS:
            out = tmp_path / f"{angle}-{fmt}"
            code, err = run(
                capsys, "replay", bag_dir / str(angle) / _name(fmt), experiment, "--pose-topic",
                "/amcl_pose", "--path-topic", "/plan", "--controllers", "pp,utpp", "--out", out,
            )  # fmt: skip
            assert code == 0, err
            texts.append((out / "steering.csv").read_bytes())
        assert texts[0] == texts[1] == texts[2]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("odometry", [False, True])
def test_bytes_decoded_as_rosbags_deserializes(tmp_path, monkeypatch, fmt, odometry) -> None:
    """A chunk of messages of one layout is decoded from its bytes at once; the result is
    what rosbags' deserialization of each message gives."""
    stamps, poses, cov, plan = drive_arrays(10.0)
    speeds = np.linspace(0.3, 3.0, N) if odometry else None
    store = bags.ros_typestore(ros1=fmt == "ros1")
    bag = tmp_path / _name(fmt)
    messages = bags.drive_messages(
        store, stamps, poses, cov, path=plan, frame="world_frame", odometry_speeds=speeds
    )
    bags.write_bag(bag, fmt, messages)
    fast = bags.read_drive(bag, "/amcl_pose", "/plan")
    calls = []
    monkeypatch.setattr(bags._PoseChunks, "_fast", lambda self, raws: calls.append(1))
    slow = bags.read_drive(bag, "/amcl_pose", "/plan")
    assert calls and fast.frame == slow.frame == "world_frame"
    for name in ("stamps", "times", "poses", "covariances", "speeds", "path_index", "commands"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    np.testing.assert_allclose(fast.poses, poses, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fast.covariances, cov, rtol=0, atol=0)
    if odometry:
        np.testing.assert_allclose(fast.speeds, speeds, rtol=0, atol=0)


# --- the sequence is Tracker's ------------------------------------------------------------


@pytest.mark.parametrize("kind", ["pp", "utpp", "mc-pp"])
def test_steer_sequence_is_one_tracker_call_per_pose(kind) -> None:
    from utpp.controllers.baselines import MonteCarloPurePursuit

    pp = PurePursuit(wheelbase=1.5, lookahead_gain=1.0, min_lookahead=0.5)
    cov = PoseCovariance.from_std(0.2, 0.3, 0.05)
    controller = {
        "pp": pp,
        "utpp": UnscentedPurePursuit(pp, cov),
        "mc-pp": MonteCarloPurePursuit(pp, cov, samples=8),
    }[kind]
    _, poses, covs, _ = drive_arrays(30.0)
    road = Line(1.0, 2.0, math.radians(30))
    speeds = np.linspace(0.5, 5.0, N)
    a, b = Tracker(road, controller, seed=3), Tracker(road, controller, seed=3)
    factors = np.linalg.cholesky(covs)
    one = [
        a.steer(p, speed=float(v), covariance=c)
        for p, v, c in zip(poses, speeds, covs, strict=True)
    ]
    many = b.steer_sequence(poses, speeds, factors)
    np.testing.assert_allclose(many[:, 1], one, rtol=0, atol=1e-15)
    assert b.station == a.station
    assert np.ptp(many[:, 1]) > 0.1


# --- recorded commands, Odometry, latest paths, the copy of the bag --------------------------


@pytest.mark.parametrize("fmt", FORMATS)
def test_odometry_speed_command_and_write_bag(capsys, tmp_path, experiment, fmt) -> None:
    stamps, poses, cov, plan = drive_arrays(0.0)
    speeds = np.linspace(1.0, 6.0, N)
    commands = np.linspace(-0.2, 0.2, N)
    src = tmp_path / _name(fmt)
    store = bags.ros_typestore(ros1=fmt == "ros1")
    bags.write_bag(
        src,
        fmt,
        bags.drive_messages(
            store, stamps, poses, cov, path=plan, pose_topic="/odom",
            odometry_speeds=speeds, commands=commands,
        ),
    )  # fmt: skip
    out, copy = tmp_path / "out", tmp_path / ("copy.bag" if fmt == "ros1" else "copy")
    code, err = run(
        capsys, "replay", src, experiment, "--pose-topic", "/odom", "--path-topic", "/plan",
        "--controllers", "pp,utpp", "--command-topic", "/cmd", "--out", out, "--write-bag", copy,
    )  # fmt: skip
    assert code == 0, err
    got = table(out)
    np.testing.assert_allclose(got["pp"]["speed"], speeds, rtol=1e-15)
    # the command of message i is written after pose i, before pose i + 1: pose i's command
    recorded = got["pp"]["recorded"]
    np.testing.assert_allclose(recorded, commands.astype(np.float32), rtol=0, atol=0)
    d = np.clip(1.0 * speeds, 0.5, None)
    lat = poses[:, 1] - 2.0
    y_e = -lat * np.cos(-poses[:, 2]) + np.sqrt(d * d - lat * lat) * np.sin(-poses[:, 2])
    np.testing.assert_allclose(got["pp"]["steer"], np.arctan(2 * 1.5 * y_e / d**2), atol=1e-9)
    with AnyReader([copy]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        assert topics["/utpp/pp/steering"] == N and topics["/odom"] == N
        conns = [c for c in reader.connections if c.topic == "/utpp/utpp/steering"]
        steer = [
            reader.deserialize(raw, c.msgtype).drive.steering_angle
            for c, _, raw in reader.messages(connections=conns)
        ]
    np.testing.assert_allclose(steer, got["utpp"]["steer"].astype(np.float32), rtol=0, atol=0)


def test_latest_path_and_poses_before_the_first(capsys, tmp_path, experiment) -> None:
    stamps, poses, cov, _ = drive_arrays(0.0)
    store = bags.ros_typestore()
    first = list(bags.drive_messages(store, stamps, poses, cov))
    plans = []
    for y0, at in ((2.0, 10), (2.3, 60)):
        path = np.array([[-10.0, y0], [100.0, y0]])
        msg = next(bags.drive_messages(store, stamps[at:], poses, cov, path=path))
        plans.append((msg[0], msg[1], int(stamps[at]) - 1, msg[3]))
    src = tmp_path / "latest"
    bags.write_bag(src, "sqlite3", iter(sorted(first + plans, key=lambda m: m[2])))
    for mode, skipped in (("latest", 10), ("first", 0)):
        out = tmp_path / f"out-{mode}"
        code, err = run(
            capsys, "replay", src, experiment, "--pose-topic", "/amcl_pose", "--path-topic",
            "/plan", "--controllers", "pp", "--path", mode, "--out", out,
        )  # fmt: skip
        assert code == 0, err
        got = table(out)["pp"]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["counts"]["poses_before_first_path"] == skipped
        assert got["steer"].size == N - skipped
        y0 = np.where(np.arange(N) < 60, 2.0, 2.3) if mode == "latest" else np.full(N, 2.0)
        lat = (poses[:, 1] - y0)[skipped:]
        np.testing.assert_allclose(got["lateral"], lat, atol=1e-9)


# --- refused input ------------------------------------------------------------------------


def refused(capsys, tmp_path, *args, match: str) -> str:
    out = tmp_path / "refused"
    code, err = run(capsys, "replay", *args, "--out", out)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("utpp: error: "), err
    assert match in err, err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    return err


COMMON = ("--pose-topic", "/amcl_pose", "--path-topic", "/plan", "--controllers", "pp,utpp")


def test_a_missing_topic_lists_the_topics(capsys, tmp_path, bag_dir, experiment) -> None:
    for fmt in FORMATS:
        err = refused(
            capsys, tmp_path, bag_dir / "0" / _name(fmt), experiment, "--pose-topic", "/pose",
            "--path-topic", "/plan", "--controllers", "pp", match="--pose-topic /pose: no such",
        )  # fmt: skip
        assert "/amcl_pose (geometry_msgs/PoseWithCovarianceStamped)" in err
        assert "/plan (nav_msgs/Path)" in err


def test_a_wrong_message_type(capsys, tmp_path, bag_dir, experiment) -> None:
    refused(
        capsys, tmp_path, bag_dir / "0" / _name("mcap"), experiment, "--pose-topic", "/plan",
        "--controllers", "pp", match="--pose-topic /plan: message type nav_msgs/Path, expected",
    )  # fmt: skip
    refused(
        capsys, tmp_path, bag_dir / "0" / _name("ros1"), experiment, *COMMON, "--command-topic",
        "/amcl_pose", match="--command-topic /amcl_pose: message type",
    )  # fmt: skip


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_truncated_bag(capsys, tmp_path, bag_dir, experiment, fmt) -> None:
    src = bag_dir / "0" / _name(fmt)
    bag = tmp_path / "cut" / _name(fmt)
    bag.parent.mkdir()
    if fmt == "ros1":
        data = src.read_bytes()
        bag.write_bytes(data[: len(data) // 2])
    else:
        shutil.copytree(src, bag)
        (store,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
        data = store.read_bytes()
        store.write_bytes(data[: len(data) // 2])
    refused(capsys, tmp_path, bag, experiment, *COMMON, match="not a readable bag")


def test_a_missing_bag(capsys, tmp_path, experiment) -> None:
    refused(capsys, tmp_path, tmp_path / "none", experiment, *COMMON, match="no such bag")


def test_stamps_going_back(capsys, tmp_path, experiment) -> None:
    stamps = drive_arrays(0.0)[0].copy()
    stamps[50] = stamps[48]
    bag = write(tmp_path / "back.bag", "ros1", stamps=stamps, times=drive_arrays(0.0)[0])
    refused(
        capsys, tmp_path, bag, experiment, *COMMON,
        match=f"/amcl_pose message 50 (stamp {bags.stamp_text(int(stamps[48]))} s): stamp goes "
        f"back in time from message 49 (stamp {bags.stamp_text(int(stamps[49]))} s)",
    )  # fmt: skip


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ("nan", "covariance [5][5] = nan, expected a finite number"),
        ("asym", "covariance is not symmetric: [0][1] = 0.5 but [1][0] ="),
        ("psd", "(x, y, yaw block) is not positive semidefinite: smallest eigenvalue"),
    ],
)
def test_a_bad_covariance_names_the_message(capsys, tmp_path, experiment, change, match) -> None:
    stamps, _, cov, _ = drive_arrays(0.0)
    cov = cov.copy()
    if change == "nan":
        cov[77, 2, 2] = np.nan
    elif change == "asym":
        cov[77, 0, 1] = 0.5
    else:
        cov[77] = np.diag([1.0, -0.5, 0.1])
    bag = write(tmp_path / "cov", "mcap", cov=cov)
    err = refused(capsys, tmp_path, bag, experiment, *COMMON, match=match)
    assert f"/amcl_pose message 77 (stamp {bags.stamp_text(int(stamps[77]))} s)" in err


def test_a_path_of_one_point(capsys, tmp_path, experiment) -> None:
    bag = write(tmp_path / "short", "sqlite3", override={"path": np.array([[1.0, 2.0]])})
    refused(
        capsys, tmp_path, bag, experiment, *COMMON,
        match=f"/plan message 0 (stamp {bags.stamp_text(T0)} s): 1 point, a path needs at least 2",
    )  # fmt: skip


def test_frames_must_agree(capsys, tmp_path, bag_dir, experiment) -> None:
    stamps, poses, cov, plan = drive_arrays(0.0)
    store = bags.ros_typestore(ros1=True)
    msgs = list(bags.drive_messages(store, stamps, poses, cov, path=plan, frame="odom"))
    path_msg = next(bags.drive_messages(store, stamps, poses, cov, path=plan, frame="map"))
    bag = tmp_path / "frames.bag"
    bags.write_bag(bag, "ros1", iter([path_msg, *msgs[1:]]))
    refused(
        capsys, tmp_path, bag, experiment, *COMMON,
        match="--pose-topic /amcl_pose is in frame 'odom' but --path-topic /plan in 'map'",
    )  # fmt: skip
    code, err = run(
        capsys, "replay", bag, experiment, *COMMON, "--assume-same-frame", "--out", tmp_path / "ok"
    )
    assert code == 0, err


def test_a_quaternion_that_is_not_a_rotation(capsys, tmp_path, experiment) -> None:
    stamps, poses, cov, plan = drive_arrays(0.0)
    store = bags.ros_typestore()
    msgs = list(bags.drive_messages(store, stamps, poses, cov, path=plan))
    msgs[31][3].pose.pose.orientation.w = 2.0
    bag = tmp_path / "quat"
    bags.write_bag(bag, "mcap", iter(msgs))
    refused(capsys, tmp_path, bag, experiment, *COMMON, match="/amcl_pose message 30 (stamp")


def test_without_rosbags_the_message_names_the_extra(monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "rosbags", None)
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    with pytest.raises(ConfigError, match=r"pip install 'utpp\[ros\]'"):
        bags.read_drive(tmp_path, "/amcl_pose", "/plan")


def test_the_bundled_drive_replays_to_its_recorded_command(capsys, tmp_path) -> None:
    """``utpp examples recorded_drive``: the bag is run 0 of its experiment, so UTPP with that
    experiment steers, from every recorded pose and its covariance, the recorded command
    (stored as float32 in AckermannDriveStamped)."""
    assert main(["examples", "recorded_drive", "--out", str(tmp_path / "ex")]) == 0
    bag = tmp_path / "ex" / "recorded_drive.bag"
    assert bag.stat().st_size < 200_000
    code, err = run(
        capsys, "replay", bag, tmp_path / "ex" / "recorded_drive.toml", "--pose-topic",
        "/amcl_pose", "--path-topic", "/plan", "--command-topic", "/cmd", "--controllers",
        "pp,utpp", "--out", tmp_path / "out",
    )  # fmt: skip
    assert code == 0, err
    got = table(tmp_path / "out")
    assert got["utpp"]["steer"].size == 301
    np.testing.assert_allclose(got["utpp"]["steer"], got["utpp"]["recorded"], rtol=0, atol=1e-7)
    assert np.abs(got["pp"]["steer"] - got["pp"]["recorded"]).max() > 0.01


def test_the_writer_rule_and_an_existing_bag(capsys, tmp_path, bag_dir, experiment) -> None:
    bag = bag_dir / "0" / _name("mcap")
    out = tmp_path / "out"
    args = ("replay", bag, experiment, *COMMON, "--out", out)
    assert run(capsys, *args) == (0, "")
    assert run(capsys, *args) == (0, "")  # an earlier replay folder is replaced
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    code, err = run(capsys, "replay", bag, experiment, *COMMON, "--out", other)
    assert code == 2 and "not empty (notes.txt) and not a result folder of utpp replay" in err
    code, err = run(capsys, *args, "--write-bag", bag)
    assert code == 2 and "exists; a bag is written new" in err and err.count("\n") == 1


def test_report_shows_the_drive_on_its_path(capsys, tmp_path, bag_dir, experiment) -> None:

    from utpp.viz.report import report_data
    from utpp.viz.report.page import decode

    out = tmp_path / "out"
    code, err = run(
        capsys, "replay", bag_dir / "45" / _name("sqlite3"), experiment, *COMMON, "--out", out
    )
    assert code == 0, err
    data = report_data(out)
    assert data["kind"] == "replay" and [c["label"] for c in data["controllers"]] == ["pp", "utpp"]
    got = table(out)
    _, poses, _, _ = drive_arrays(45.0)
    for c in data["controllers"]:
        (r,) = c["runs"]
        np.testing.assert_allclose(decode(r["steer"], 1e4), got[c["label"]]["steer"], atol=1e-4)
        np.testing.assert_allclose(decode(r["x"], 1e3), poses[:, 0], atol=1e-3)
    centre = np.column_stack((decode(data["road"]["cx"], 1e3), decode(data["road"]["cy"], 1e3)))
    assert np.allclose(centre[:, 1] - 2.0, centre[:, 0] - 1.0, atol=1e-3)  # the 45 deg path
    assert abs(data["dt"] - 0.02) < 1e-12
    assert main(["report", str(out)]) == 0
    html = (out / "report.html").read_text()
    assert "utpp replay: pp, utpp" in html


def test_speed_topic_and_twist_command(capsys, tmp_path, experiment) -> None:
    """``--speed-topic`` (``std_msgs/Float64``) and a ``geometry_msgs/Twist`` command, whose
    steering is the kinematic bicycle's atan(L omega / v); each the latest before the pose
    (the command: before the next pose)."""
    stamps, poses, cov, plan = drive_arrays(0.0)
    store = bags.ros_typestore()
    t = store.types
    msgs = list(bags.drive_messages(store, stamps, poses, cov, path=plan))
    speeds = np.linspace(1.0, 4.0, N)
    omega = np.linspace(-0.5, 0.5, N)
    extra = []
    for i in range(N):
        at = int(stamps[i])
        extra.append(
            ("/speed", "std_msgs/msg/Float64", at - 1, t["std_msgs/msg/Float64"](data=speeds[i]))
        )
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=2.0 if i % 10 else 0.0, y=0.0, z=0.0),
            angular=vec(x=0.0, y=0.0, z=omega[i]),
        )
        extra.append(("/cmd_vel", "geometry_msgs/msg/Twist", at + 1, twist))
    bag = tmp_path / "twist"
    bags.write_bag(bag, "mcap", iter(sorted(msgs + extra, key=lambda m: m[2])))
    out = tmp_path / "out"
    code, err = run(
        capsys, "replay", bag, experiment, *COMMON, "--speed-topic", "/speed",
        "--command-topic", "/cmd_vel", "--out", out,
    )  # fmt: skip
    assert code == 0, err
    got = table(out)["pp"]
    np.testing.assert_array_equal(got["speed"], speeds)
    expected = np.where(np.arange(N) % 10, np.arctan(1.5 * omega / 2.0), np.nan)
    np.testing.assert_allclose(got["recorded"], expected, rtol=0, atol=1e-15)


def test_without_a_path_topic_the_experiments_road(capsys, tmp_path, bag_dir) -> None:
    exp = tmp_path / "road.toml"
    exp.write_text(
        EXPERIMENT.format(road_sigma=0.0).replace(
            'type = "line"', 'type = "line"\nintercept = 2.0', 1
        )
    )
    out = tmp_path / "out"
    code, err = run(
        capsys, "replay", bag_dir / "0" / _name("ros1"), exp, "--pose-topic", "/amcl_pose",
        "--controllers", "pp", "--out", out,
    )  # fmt: skip
    assert code == 0, err
    _, poses, _, _ = drive_arrays(0.0)
    got = table(out)["pp"]
    np.testing.assert_allclose(got["lateral"], poses[:, 1] - 2.0, atol=1e-9)  # y = 2
    np.testing.assert_allclose(got["steer"], pp_closed_form(poses, 0.0), atol=1e-9)
    assert main(["report", str(out)]) == 0
