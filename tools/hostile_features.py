"""Hostile input on user controllers, the field's trackers, ``utpp replay`` and the bundled
examples: scripted cases, each run through :func:`utpp.cli.main` in a fresh folder.

``python tools/hostile_features.py [GROUP ...] [--list]`` runs the cases (groups: ``user``,
``trackers``, ``replay``, ``examples``) and prints one line per case: its name, the exit code,
the first line of stderr, and ``DEFECT: ...`` where the outcome breaks the rule (exit 0 with
a finite result, or exit 2 with one line ``utpp: error: ...`` and nothing written; never a
traceback, never a NaN with exit 0), ``KNOWN: ...`` for a defect of :data:`KNOWN` (found, not
fixed). The last line counts the cases, the defects and the known ones.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import sys
import tempfile
import textwrap
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from utpp.cli import main

os.environ.setdefault("MPLBACKEND", "Agg")

QUICK = "[simulation]\nruns = 3\nsteps = 20\n"
CIRCLE = textwrap.dedent(
    """\
    [road]
    type = "circle"
    center_x = 0.0
    center_y = 5.0
    radius = 5.0
    direction = "ccw"

    [vehicle]
    wheelbase = 1.0
    speed = 1.0
    model = "paper"
    """
)
GOOD = textwrap.dedent(
    """\
    import numpy as np

    class C:
        def __init__(self, config):
            self.config = config
        def reset(self, runs, road, config):
            self.road = road
        def steer(self, obs):
            {body}
    """
)


@dataclass
class Case:
    """One hostile input: files to write, the command line, what is acceptable."""

    group: str
    name: str
    argv: list[str]
    files: dict[str, str | bytes] = field(default_factory=dict)
    expect: tuple[int, ...] = (2,)  # acceptable exit codes
    out: str | None = "out"  # the output folder that must not appear on exit 2
    setup: Callable[[Path], None] | None = None
    check: Callable[[Path], str | None] | None = None  # a defect on exit 0, or None
    cwd: str = "."


CASES: list[Case] = []
KNOWN = {
    # the road object is utpp's own (a frozen dataclass refuses attribute assignment, which
    # then fails as "steer raised"), but emptying its __dict__ breaks utpp after the runs
    "steer_modifies_road": "a controller that empties road.__dict__ breaks utpp's metrics",
}


def case(*args: object, **kw: object) -> None:
    CASES.append(Case(*args, **kw))  # type: ignore[arg-type]


def finite_metrics(root: Path) -> str | None:
    """A defect if ``out/metrics.csv`` holds a NaN or inf."""
    for name in ("metrics.csv",):
        for path in root.rglob(name):
            text = path.read_text()
            if "nan" in text.lower() or "inf" in text.lower():
                return f"{path.relative_to(root)} holds a NaN or inf"
    return None


# -- user controllers ---------------------------------------------------------------------


def user_exp(body: str | None = None, extra: str = "", entry: str = "c.py:C", module: str = ""):
    files: dict[str, str | bytes] = {
        "exp.toml": CIRCLE
        + f'\n[controller]\ntype = "python"\nentry = "{entry}"\n{extra}\n'
        + QUICK
    }
    if body is not None:
        files["c.py"] = GOOD.format(body=body)
    if module:
        files["c.py"] = module
    return files


SIM = ["simulate", "exp.toml", "--out", "out"]
STEER_BODIES = {
    "zeros": ("return np.zeros(obs.pose.shape[0])", (0,)),
    "nan": ("return np.full(obs.pose.shape[0], np.nan)", (2,)),
    "inf": ("return np.full(obs.pose.shape[0], np.inf)", (2,)),
    "-inf": ("return np.full(obs.pose.shape[0], -np.inf)", (2,)),
    "huge": ("return np.full(obs.pose.shape[0], 1e300)", (0,)),
    "wrong_shape_short": ("return np.zeros(obs.pose.shape[0] - 1)", (2,)),
    "wrong_shape_long": ("return np.zeros(obs.pose.shape[0] + 1)", (2,)),
    "two_d": ("return np.zeros((obs.pose.shape[0], 1))", (2,)),
    "two_d_row": ("return np.zeros((1, obs.pose.shape[0]))", (2,)),
    "scalar": ("return 0.0", (2,)),
    "none": ("return None", (2,)),
    "list": ("return [0.0] * obs.pose.shape[0]", (0,)),
    "list_of_str": ("return ['a'] * obs.pose.shape[0]", (2,)),
    "str_numbers": ("return ['0.1'] * obs.pose.shape[0]", (0, 2)),
    "generator": ("return (0.0 for _ in range(obs.pose.shape[0]))", (2,)),
    "ints": ("return np.zeros(obs.pose.shape[0], dtype=int)", (0,)),
    "bools": ("return np.ones(obs.pose.shape[0], dtype=bool)", (0, 2)),
    "complex": ("return np.zeros(obs.pose.shape[0]) + 1j", (2,)),
    "object_array": ("return np.array([object()] * obs.pose.shape[0])", (2,)),
    "dict": ("return {'a': 1}", (2,)),
    "tuple": ("return tuple([0.0] * obs.pose.shape[0])", (0,)),
    "float32": ("return np.zeros(obs.pose.shape[0], dtype=np.float32)", (0,)),
    "masked_nan": (
        "return np.ma.masked_invalid(np.full(obs.pose.shape[0], np.nan))",
        (2,),
    ),
    "raises_value": ("raise ValueError('boom')", (2,)),
    "raises_keyerror": ("return {}['x']", (2,)),
    "raises_systemexit": ("raise SystemExit(3)", (2,)),
    "raises_at_period_5": (
        "if obs.period == 5: raise RuntimeError('late')\n        "
        "return np.zeros(obs.pose.shape[0])",
        (2,),
    ),
    "nan_at_period_7": (
        "return np.full(obs.pose.shape[0], np.nan if obs.period == 7 else 0.0)",
        (2,),
    ),
    "modifies_obs": (
        "obs.pose[:] = np.nan; obs.covariance[:] = np.nan; obs.station[:] = -1e9\n"
        "        obs.active[:] = False; obs.speed[:] = 0\n"
        "        return np.zeros(obs.pose.shape[0])",
        (0,),
    ),
    "modifies_road": (
        "self.road.__dict__.clear() if hasattr(self.road, '__dict__') else None\n"
        "        return np.zeros(obs.pose.shape[0])",
        (0, 2),
    ),
    "returns_obs_array": ("return obs.steering", (0,)),
    "memoryerror": ("raise MemoryError()", (2,)),
    "recursion": ("return self.steer(obs)", (2,)),
}
for _name, (_body, _expect) in STEER_BODIES.items():
    case("user", f"steer_{_name}", SIM, user_exp(_body), _expect, check=finite_metrics)

_MODULES = {
    "init_raises": "class C:\n    def __init__(self, c): raise ValueError('no')\n"
    "    def reset(self, r, road, c): pass\n    def steer(self, o): return 0\n",
    "reset_raises": "class C:\n    def __init__(self, c): pass\n"
    "    def reset(self, r, road, c): raise KeyError('k')\n    def steer(self, o): return 0\n",
    "init_systemexit": "class C:\n    def __init__(self, c): raise SystemExit(0)\n"
    "    def reset(self, r, road, c): pass\n    def steer(self, o): return 0\n",
    "syntax_error": "class C(:\n",
    "import_error": "import no_such_module_utpp\nclass C: pass\n",
    "raises_at_import": "raise RuntimeError('import time')\n",
    "systemexit_at_import": "raise SystemExit(1)\n",
    "missing_class": "class D:\n    def reset(self, *a): pass\n    def steer(self, o): return 0\n",
    "not_a_class": "def C(config): return None\n",
    "instance_not_class": "class _C:\n    def reset(self, *a): pass\n    def steer(self, o): pass\n"
    "C = _C()\n",
    "no_steer": "class C:\n    def __init__(self, c): pass\n    def reset(self, *a): pass\n",
    "steer_not_callable": "class C:\n    steer = 3\n    def __init__(self, c): pass\n"
    "    def reset(self, *a): pass\n",
    "init_no_arg": "import numpy as np\nclass C:\n    def __init__(self): pass\n"
    "    def reset(self, *a): pass\n    def steer(self, o): return np.zeros(3)\n",
    "reset_wrong_arity": "import numpy as np\nclass C:\n    def __init__(self, c): pass\n"
    "    def reset(self): pass\n    def steer(self, o): return np.zeros(3)\n",
    "steer_wrong_arity": "import numpy as np\nclass C:\n    def __init__(self, c): pass\n"
    "    def reset(self, *a): pass\n    def steer(self): return np.zeros(3)\n",
    "metaclass_raises": "class M(type):\n    def __call__(cls, *a): raise TypeError('meta')\n"
    "class C(metaclass=M):\n    def reset(self, *a): pass\n    def steer(self, o): pass\n",
    "binary_garbage": "\x00\x01\x02",
}
for _name, _mod in _MODULES.items():
    case("user", f"module_{_name}", SIM, user_exp(module=_mod))

for _name, _entry in {
    "bad_path": "nope.py:C",
    "no_colon": "c.py",
    "empty": "",
    "colon_only": ":",
    "empty_class": "c.py:",
    "class_with_dots": "c.py:a.b",
    "dir_as_file": "d.py:C",
    "package_missing": "no_such_pkg_utpp.mod:C",
    "package_relative": ".relmod:C",
    "stdlib_not_protocol": "os.path:join",
    "stdlib_class_not_protocol": "collections:OrderedDict",
    "escaping_folder": "../outside.py:C",
    "absolute_elsewhere": "/etc/hostname.py:C",
    "txt_file": "c.txt:C",
    "windows_drive": "C:\\\\x\\\\c.py:C",
    "newline": "c.py:C\\nD",
    "unicode_class": "c.py:Ç",
}.items():
    files = user_exp("return np.zeros(obs.pose.shape[0])", entry=_entry)
    expect: tuple[int, ...] = (2,)
    setup = None
    if _name == "dir_as_file":
        setup = lambda root: (root / "d.py").mkdir()  # noqa: E731
    if _name == "escaping_folder":
        # a file beside the experiment's folder: allowed (the user's file), it must load
        files["../outside.py"] = GOOD.format(body="return np.zeros(obs.pose.shape[0])")
        expect = (0,)
    if _name == "unicode_class":
        files["c.py"] = files["c.py"].replace("class C:", "class Ç:")  # type: ignore[union-attr]
        expect = (0,)
    case("user", f"entry_{_name}", SIM, files, expect, setup=setup)

# the same file from another working directory: the entry is relative to the experiment
case(
    "user",
    "entry_relative_from_other_cwd",
    ["simulate", "sub/exp.toml", "--out", "out"],
    {f"sub/{k}": v for k, v in user_exp("return np.zeros(obs.pose.shape[0])").items()},
    (0,),
)
case(
    "user",
    "entry_relative_run_from_inside",
    ["simulate", "exp.toml", "--out", "../out"],
    {f"sub/{k}": v for k, v in user_exp("return np.zeros(obs.pose.shape[0])").items()},
    (0,),
    out="../out",
    cwd="sub",
)
case(
    "user",
    "entry_absolute_path_toml",
    SIM,
    user_exp("return np.zeros(obs.pose.shape[0])", entry="ABS/c.py:C"),
    (0,),
)
# huge: refused by the memory check, never allocating
for _runs, _steps in ((10**6, 300), (10**5, 3000), (10**9, 10), (3, 10**9)):
    files = user_exp("return np.zeros(obs.pose.shape[0])")
    files["exp.toml"] = files["exp.toml"].replace(  # type: ignore[union-attr]
        QUICK, f"[simulation]\nruns = {_runs}\nsteps = {_steps}\n"
    )
    case("user", f"memory_{_runs}x{_steps}", SIM, files)
    case(
        "user",
        f"memory_{_runs}x{_steps}_no_trajectories",
        [*SIM, "--trajectories", "none"],
        files,
    )
    case(
        "user",
        f"memory_compare_{_runs}x{_steps}",
        ["compare", "exp.toml", "--controllers", "python,pp", "--out", "out"],
        files,
    )
# compare / sweep / report with a user controller
_ok = user_exp("return np.zeros(obs.pose.shape[0])")
case(
    "user",
    "compare_python_pp",
    ["compare", "exp.toml", "--controllers", "python,pp", "--out", "out"],
    _ok,
    (0,),
)
case(
    "user",
    "compare_python_twice",
    ["compare", "exp.toml", "--controllers", "python,python", "--out", "out"],
    _ok,
    (0, 2),
)
case(
    "user",
    "compare_python_with_override",
    ["compare", "exp.toml", "--controllers", "python:foo=1,pp", "--out", "out"],
    _ok,
    (0, 2),
)
case(
    "user",
    "compare_nan_controller",
    ["compare", "exp.toml", "--controllers", "pp,python", "--out", "out"],
    user_exp("return np.full(obs.pose.shape[0], np.nan)"),
)
case(
    "user",
    "compare_pp_type_python_without_entry",
    ["compare", "nopy.toml", "--controllers", "python", "--out", "out"],
    {"nopy.toml": CIRCLE + QUICK},
)
case(
    "user",
    "compare_spec_sets_entry",
    ["compare", "exp.toml", "--controllers", "python:controller.entry=nope.py:C", "--out", "out"],
    _ok,
)
SWEEP = [
    "sweep",
    "exp.toml",
    "--param",
    "simulation.seed=0,1",
    "--controllers",
    "python,pp",
    "--runs",
    "2",
    "--out",
    "out",
    "--workers",
    "2",
]
case("user", "sweep_local_workers", SWEEP, _ok, (0,), check=finite_metrics)
_sweep_pkg = {
    "exp.toml": CIRCLE + '\n[controller]\ntype = "python"\nentry = "mypkg_utpp_h:C"\n' + QUICK,
    "mypkg_utpp_h.py": GOOD.format(body="return np.zeros(obs.pose.shape[0])"),
}
case("user", "sweep_module_entry_only_importable_in_cwd", SWEEP, _sweep_pkg, (0, 2))


def _on_path(root: Path) -> None:
    sys.path.insert(0, str(root))  # importable here, by sys.path only: the workers?


case(
    "user",
    "sweep_module_on_sys_path_processes",
    SWEEP,
    _sweep_pkg,
    (0, 2),
    setup=_on_path,
    check=finite_metrics,
)
case(
    "user",
    "sweep_module_on_sys_path_dask",
    [*SWEEP[:-2], "--dask", "local"],
    _sweep_pkg,
    (0, 2),
    setup=_on_path,
    check=finite_metrics,
)
_later = user_exp("return np.full(obs.pose.shape[0], np.nan if self.config.get('bad') else 0.0)")
case(
    "user",
    "sweep_fails_in_second_cell",
    [
        "sweep",
        "exp.toml",
        "--param",
        "controller.bad=false,true",
        "--controllers",
        "python",
        "--runs",
        "2",
        "--out",
        "out",
        "--workers",
        "1",
    ],
    _later,
    (2,),
    out=None,
)
case("user", "sweep_nan_controller", SWEEP, user_exp("return np.full(obs.pose.shape[0], np.nan)"))
case("user", "sweep_dask_local", [*SWEEP[:-2], "--dask", "local"], _ok, (0,), check=finite_metrics)


def _sim_then_report(root: Path) -> None:
    assert main(["simulate", "exp.toml", "--out", "sim"]) == 0
    (root / "c.py").unlink()  # the controller's file is gone when the report is made


# report re-simulates the runs it shows: without the controller's file it must say so
case(
    "user",
    "report_after_file_removed",
    ["report", "sim"],
    _ok,
    (2,),
    out=None,
    setup=_sim_then_report,
)
case(
    "user",
    "report_of_simulate",
    ["report", "sim"],
    _ok,
    (0,),
    out=None,
    setup=lambda root: main(["simulate", "exp.toml", "--out", "sim"]),
)
case(
    "user",
    "report_of_compare",
    ["report", "cmp"],
    _ok,
    (0,),
    out=None,
    setup=lambda root: main(["compare", "exp.toml", "--controllers", "python,pp", "--out", "cmp"]),
)

# -- trackers -----------------------------------------------------------------------------


def tracker_exp(kind: str, keys: str, vehicle: str = "", road: str = "") -> dict[str, str | bytes]:
    text = road or CIRCLE
    if vehicle:
        text = text.replace("speed = 1.0\n", vehicle)
    return {"exp.toml": text + f'\n[controller]\ntype = "{kind}"\n{keys}\n' + QUICK}


PATH = textwrap.dedent(
    """\
    [road]
    type = "path"
    point_x = 0.0
    point_y = 0.0
    heading_deg = 0.0
    [[road.segments]]
    type = "line"
    length = 5.0
    [[road.segments]]
    type = "arc"
    length = 0.003
    curvature = {kappa}
    [[road.segments]]
    type = "line"
    length = 30.0

    [vehicle]
    wheelbase = 1.0
    speed = 1.0
    """
)
TRACKER_KEYS = {
    "rear-wheel": ["rw_heading_gain", "rw_lateral_gain"],
    "lqr": ["q_lateral", "q_lateral_rate", "q_heading", "q_heading_rate", "r_steer"],
    "mpc": ["mpc_q_lateral", "mpc_q_heading", "mpc_r_steer", "mpc_r_rate"],
}
for _kind, _keys in TRACKER_KEYS.items():
    case("trackers", f"{_kind}_default", SIM, tracker_exp(_kind, ""), (0,), check=finite_metrics)
    for _key in _keys:
        for _label, _value, _expect in (
            ("zero", "0.0", (0, 2)),
            ("negative", "-1.0", (2,)),
            ("huge", "1e300", (0, 2)),
            ("1e12", "1e12", (0, 2)),  # LQR: R / Q of 1e12 is beyond scipy's solve
            ("tiny", "1e-300", (0, 2)),
            ("nan", "nan", (2,)),
            ("inf", "inf", (2,)),
            ("string", '"1"', (2,)),
        ):
            case(
                "trackers",
                f"{_kind}_{_key}_{_label}",
                SIM,
                tracker_exp(_kind, f"{_key} = {_value}"),
                _expect,
                check=finite_metrics,
            )
    for _speed in ("0.0", "-1.0", "1e3", "1e-9"):
        case(
            "trackers",
            f"{_kind}_speed_{_speed}",
            SIM,
            tracker_exp(_kind, "", vehicle=f"speed = {_speed}\n"),
            (0, 2),
            check=finite_metrics,
        )
    for _kappa in ("999.0", "1000.0", "-1000.0", "1000.1"):
        case(
            "trackers",
            f"{_kind}_arc_curvature_{_kappa}",
            SIM,
            tracker_exp(_kind, "", road=PATH.format(kappa=_kappa)),
            (0, 2),
            check=finite_metrics,
        )
    case(
        "trackers",
        f"{_kind}_tight_circle",
        SIM,
        tracker_exp(_kind, "", road=CIRCLE.replace("radius = 5.0", "radius = 0.6")),
        (0, 2),
        check=finite_metrics,
    )
    for _dt in ("1e-9", "1e6"):
        _f = tracker_exp(_kind, "")
        _f["exp.toml"] = _f["exp.toml"].replace("steps = 20", f"steps = 20\ndt = {_dt}")  # type: ignore[union-attr]
        case("trackers", f"{_kind}_dt_{_dt}", SIM, _f, (0, 2), check=finite_metrics)
    case(
        "trackers",
        f"{_kind}_steer_limit_tiny",
        SIM,
        tracker_exp(_kind, "", vehicle="speed = 1.0\nmax_steer_deg = 1e-6\n"),
        (0, 2),
        check=finite_metrics,
    )
for _label, _value, _expect in (
    ("0", "0", (2,)),
    ("1", "1", (0,)),
    ("negative", "-3", (2,)),
    ("1e6", "1000000", (2,)),
    ("500", "500", (0,)),
    ("float", "2.5", (2,)),
    ("big_int", "18446744073709551616", (2,)),
    ("bool", "true", (2,)),
):
    case(
        "trackers",
        f"mpc_horizon_{_label}",
        SIM,
        tracker_exp("mpc", f"mpc_horizon = {_value}"),
        _expect,
        check=finite_metrics,
    )
for _value, _expect in (("0", (0, 2)), ("-5", (2,)), ("nan", (2,)), ("1e-9", (0, 2))):
    case(
        "trackers",
        f"mpc_max_steer_rate_deg_{_value}",
        SIM,
        tracker_exp("mpc", "", vehicle=f"speed = 1.0\nmax_steer_rate_deg = {_value}\n"),
        _expect,
        check=finite_metrics,
    )
case(
    "trackers",
    "mpc_all_weights_zero_but_rate",
    SIM,
    tracker_exp("mpc", "mpc_q_lateral = 0.0\nmpc_q_heading = 0.0\nmpc_r_steer = 0.0"),
    (0, 2),
    check=finite_metrics,
)
case(
    "trackers",
    "lqr_q_all_zero",
    SIM,
    tracker_exp(
        "lqr", "q_lateral = 0.0\nq_lateral_rate = 0.0\nq_heading = 0.0\nq_heading_rate = 0.0"
    ),
    (0, 2),
    check=finite_metrics,
)
case(
    "trackers",
    "lqr_ill_conditioned",
    SIM,
    tracker_exp("lqr", "q_lateral = 1e12\nr_steer = 1e-12"),
    (0, 2),
    check=finite_metrics,
)
case(
    "trackers",
    "mpc_ill_conditioned",
    SIM,
    tracker_exp("mpc", "mpc_q_lateral = 1e12\nmpc_r_rate = 1e-12"),
    (0, 2),
    check=finite_metrics,
)
for _kind in TRACKER_KEYS:
    case(
        "trackers",
        f"compare_{_kind}_with_bad_override",
        ["compare", "exp.toml", "--controllers", f"pp,{_kind}:r_steer=-1", "--out", "out"],
        tracker_exp("pp", ""),
    )
    case(
        "trackers",
        f"compare_{_kind}_ok",
        ["compare", "exp.toml", "--controllers", f"pp,{_kind}", "--out", "out"],
        tracker_exp("pp", ""),
        (0,),
        check=finite_metrics,
    )

# -- replay -------------------------------------------------------------------------------


def _drive(root: Path) -> None:
    assert main(["examples", "recorded_drive", "--out", str(root / "drive")]) == 0


REPLAY = [
    "replay",
    "drive/recorded_drive.bag",
    "drive/recorded_drive.toml",
    "--pose-topic",
    "/amcl_pose",
    "--path-topic",
    "/plan",
    "--controllers",
    "pp,utpp",
    "--out",
    "out",
]


def _bag_writer(kind: str) -> Callable[[Path], None]:
    """A setup writing ``bag`` (a ROS 2 sqlite3 folder) with hostile pose/path messages."""

    def setup(root: Path) -> None:
        _drive(root)
        write_bag(root / "bag", kind)

    return setup


def write_bag(path: Path, kind: str) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    pwc = ts.types["geometry_msgs/msg/PoseWithCovarianceStamped"]
    hdr = ts.types["std_msgs/msg/Header"]
    stamp_t = ts.types["builtin_interfaces/msg/Time"]
    pose_t = ts.types["geometry_msgs/msg/Pose"]
    pwc_inner = ts.types["geometry_msgs/msg/PoseWithCovariance"]
    point_t = ts.types["geometry_msgs/msg/Point"]
    quat_t = ts.types["geometry_msgs/msg/Quaternion"]
    path_t = ts.types["nav_msgs/msg/Path"]
    ps_t = ts.types["geometry_msgs/msg/PoseStamped"]

    def header(i: int, frame: str = "map") -> object:
        return hdr(
            stamp=stamp_t(sec=1000 + i // 10, nanosec=(i % 10) * 100_000_000), frame_id=frame
        )

    n = 20
    cov = np.zeros(36)
    cov[0], cov[7], cov[35] = 0.01, 0.01, 0.01
    poses = []
    for i in range(n):
        x, y, q = 0.1 * i, 0.0, (0.0, 0.0, 0.0, 1.0)
        c = cov.copy()
        frame = "map"
        h = header(i)
        if kind == "quat_zero":
            q = (0.0, 0.0, 0.0, 0.0)
        if kind == "cov_huge":
            c[0] = c[7] = c[35] = 1e300
        if kind == "cov_negative":
            c[7] = -0.01
        if kind == "cov_nan":
            c[35] = np.nan
        if kind == "pose_nan":
            x = np.nan
        if kind == "pose_huge":
            x = 1e300
        if kind == "frame_mismatch":
            frame = "odom"
        if kind == "duplicate_stamps":
            h = header(i // 2 * 2)
        if kind == "stamps_back":
            h = header(n - i)
        if kind == "cov_all_zero":
            c[:] = 0.0
        if kind == "yaw_huge_var":
            c[35] = 1e6
        if frame != "map":
            h = header(i, frame)
        poses.append(
            pwc(
                header=h,
                pose=pwc_inner(
                    pose=pose_t(
                        position=point_t(x=x, y=y, z=0.0),
                        orientation=quat_t(x=q[0], y=q[1], z=q[2], w=q[3]),
                    ),
                    covariance=c,
                ),
            )
        )
    if kind == "no_poses":
        poses = []
    pts = [(-5.0, 0.0), (60.0, 0.0)]
    if kind == "path_repeated_points":
        pts = [(-5.0, 0.0), (-5.0, 0.0), (10.0, 0.0), (10.0, 0.0), (60.0, 0.0)]
    if kind == "path_one_point":
        pts = [(0.0, 0.0)]
    if kind == "path_all_same":
        pts = [(1.0, 1.0)] * 10
    if kind == "path_empty":
        pts = []
    if kind == "path_nan":
        pts = [(-5.0, 0.0), (np.nan, 0.0), (60.0, 0.0)]
    if kind == "path_huge_coords":
        pts = [(-5e300, 0.0), (5e300, 0.0)]
    if kind == "path_back":
        pts = [(-5.0, 0.0), (60.0, 0.0), (-5.0, 0.0)]
    if kind == "path_zigzag_tiny":
        pts = [(0.001 * i, 0.001 * (i % 2)) for i in range(100_000)] + [(200.0, 0.0)]
    if kind == "path_million":
        pts = [(-5.0 + 1e-4 * i, 0.0) for i in range(1_000_000)]
    q1 = quat_t(x=0.0, y=0.0, z=0.0, w=1.0)
    path_frame = "map"
    path_msg = path_t(
        header=header(0, path_frame),
        poses=[
            ps_t(
                header=header(0, path_frame),
                pose=pose_t(position=point_t(x=px, y=py, z=0.0), orientation=q1),
            )
            for px, py in pts
        ],
    )
    with Writer(path, version=8) as w:
        c1 = w.add_connection("/amcl_pose", pwc.__msgtype__, typestore=ts)
        c2 = w.add_connection("/plan", path_t.__msgtype__, typestore=ts)
        w.write(c2, 999 * 10**9, ts.serialize_cdr(path_msg, path_t.__msgtype__))
        for i, msg in enumerate(poses):
            w.write(c1, 1000 * 10**9 + i * 10**8, ts.serialize_cdr(msg, pwc.__msgtype__))


BAG = [
    "replay",
    "bag",
    "drive/recorded_drive.toml",
    "--pose-topic",
    "/amcl_pose",
    "--path-topic",
    "/plan",
    "--controllers",
    "pp,utpp",
    "--out",
    "out",
]
case("replay", "bundled_ok", REPLAY, {}, (0,), setup=_drive)
for _kind, _expect in {
    "ok": (0,),
    "quat_zero": (2,),
    "cov_huge": (0, 2),
    "cov_negative": (2,),
    "cov_nan": (2,),
    "cov_all_zero": (0,),
    "yaw_huge_var": (2,),
    "pose_nan": (2,),
    "pose_huge": (2,),
    "frame_mismatch": (2,),
    "duplicate_stamps": (0, 2),
    "stamps_back": (2,),
    "no_poses": (2,),
    "path_repeated_points": (0,),
    "path_one_point": (2,),
    "path_all_same": (2,),
    "path_empty": (2,),
    "path_nan": (2,),
    "path_huge_coords": (2,),
    "path_back": (2,),
    "path_zigzag_tiny": (0, 2),
    "path_million": (0, 2),
}.items():
    case(
        "replay",
        f"bag_{_kind}",
        BAG,
        {},
        _expect,
        setup=_bag_writer(_kind),
        check=lambda root: _replay_finite(root),
    )


def _replay_finite(root: Path) -> str | None:
    text = (root / "out" / "steering.csv").read_text()
    body = "\n".join(line for line in text.splitlines()[1:])
    if "nan" in body.lower() or "inf" in body.lower():
        return "steering.csv holds a NaN or inf"
    return None


def _empty_bag_folder(root: Path) -> None:
    _drive(root)
    (root / "bag").mkdir()


def _bag_no_metadata(root: Path) -> None:
    _drive(root)
    write_bag(root / "bag", "ok")
    (root / "bag" / "metadata.yaml").unlink()


def _bag_empty_file(root: Path) -> None:
    _drive(root)
    (root / "bag").write_bytes(b"")


def _bag_truncated(root: Path) -> None:
    _drive(root)
    data = (root / "drive" / "recorded_drive.bag").read_bytes()
    (root / "bag").write_bytes(data[: len(data) // 2])


def _bag_empty_dotbag(root: Path) -> None:
    _drive(root)
    (root / "bag").mkdir()
    (root / "bag.bag").write_bytes(b"")


def _bag_garbage(root: Path) -> None:
    _drive(root)
    (root / "bag").write_bytes(os.urandom(10_000))


def _dotbag(damage: str) -> Callable[[Path], None]:
    def setup(root: Path) -> None:
        _drive(root)
        data = (root / "drive" / "recorded_drive.bag").read_bytes()
        if damage == "truncated":
            data = data[: len(data) // 2]
        elif damage == "header_only":
            data = data[:13]
        elif damage == "garbage":
            data = os.urandom(10_000)
        elif damage == "flipped":
            data = data[:5000] + bytes(b ^ 0xFF for b in data[5000:6000]) + data[6000:]
        (root / "bag.bag").write_bytes(data)

    return setup


for _damage in ("truncated", "header_only", "garbage", "flipped"):
    case(
        "replay",
        f"dotbag_{_damage}",
        [*BAG[:1], "bag.bag", *BAG[2:]],
        {},
        (2,),
        setup=_dotbag(_damage),
    )
for _name, _setup in {
    "empty_folder": _empty_bag_folder,
    "no_metadata": _bag_no_metadata,
    "empty_file": _bag_empty_file,
    "truncated_ros1": _bag_truncated,
    "garbage": _bag_garbage,
}.items():
    case("replay", f"bag_{_name}", BAG, {}, (2,), setup=_setup)
case("replay", "empty_dotbag", [*BAG[:1], "bag.bag", *BAG[2:]], {}, (2,), setup=_bag_empty_dotbag)
case(
    "replay",
    "fifo_bag",
    [*BAG[:1], "f.bag", *BAG[2:]],
    {},
    (2,),
    setup=lambda root: (_drive(root), os.mkfifo(root / "f.bag")),
)


def _existing_out(root: Path) -> None:
    _drive(root)
    (root / "out").mkdir()
    (root / "out" / "mine.txt").write_text("keep")


case("replay", "out_exists_foreign", REPLAY, {}, (2,), out=None, setup=_existing_out, check=None)
case(
    "replay",
    "out_is_a_file",
    REPLAY,
    {},
    (2,),
    out=None,
    setup=lambda root: (_drive(root), (root / "out").write_text("x")),
)
case("replay", "out_is_input_bag_folder", [*REPLAY[:-1], "drive"], {}, (2,), out=None, setup=_drive)
case(
    "replay",
    "write_bag_onto_input",
    [*REPLAY, "--write-bag", "drive/recorded_drive.bag"],
    {},
    (2,),
    setup=_drive,
)
case(
    "replay",
    "write_bag_onto_existing_file",
    [*REPLAY, "--write-bag", "x.bag"],
    {},
    (2,),
    setup=lambda root: (_drive(root), (root / "x.bag").write_text("mine")),
)
case(
    "replay", "write_bag_into_out", [*REPLAY, "--write-bag", "out/x.bag"], {}, (0, 2), setup=_drive
)
case(
    "replay",
    "write_bag_force_onto_input",
    [*REPLAY, "--write-bag", "drive/recorded_drive.bag", "--force"],
    {},
    (2,),
    setup=_drive,
)
case("replay", "write_bag_ok", [*REPLAY, "--write-bag", "copy.bag"], {}, (0,), setup=_drive)
case(
    "replay",
    "write_bag_wrong_suffix",
    [*REPLAY, "--write-bag", "copy.db3"],
    {},
    (0, 2),
    setup=_drive,
)
case(
    "replay",
    "write_bag_into_missing_dir",
    [*REPLAY, "--write-bag", "no/dir/copy.bag"],
    {},
    (0, 2),
    setup=_drive,
)
case("replay", "write_bag_same_as_out", [*REPLAY, "--write-bag", "out"], {}, (2,), setup=_drive)
case(
    "replay",
    "write_ros2_onto_input",
    [*BAG, "--write-bag", "bag"],
    {},
    (2,),
    setup=_bag_writer("ok"),
)
case(
    "replay",
    "write_ros2_same_as_out",
    [*BAG, "--write-bag", "out"],
    {},
    (2,),
    setup=_bag_writer("ok"),
)
case(
    "replay",
    "write_ros2_inside_input",
    [*BAG, "--write-bag", "bag/copy"],
    {},
    (2,),
    setup=_bag_writer("ok"),
)
case("replay", "write_ros2_ok", [*BAG, "--write-bag", "copy"], {}, (0,), setup=_bag_writer("ok"))
for _flag, _value in (
    ("--pose-topic", "/nope"),
    ("--pose-topic", "/plan"),
    ("--pose-topic", "/cmd"),
    ("--path-topic", "/amcl_pose"),
    ("--path-topic", "/nope"),
    ("--command-topic", "/plan"),
    ("--command-topic", "/amcl_pose"),
    ("--speed-topic", "/plan"),
    ("--speed-topic", "/cmd"),
    ("--controllers", ""),
    ("--controllers", "nope"),
    ("--controllers", "python"),
    ("--controllers", "mpc"),
    ("--controllers", "lqr,rear-wheel"),
    ("--controllers", "pp,pp"),
    ("--controllers", "utpp:ut.alpha=nan"),
    ("--path", "middle"),
):
    argv = list(REPLAY)
    if _flag in argv:
        argv[argv.index(_flag) + 1] = _value
    else:
        argv += [_flag, _value]
    ok = (
        (0, 2)
        if _flag == "--controllers" and _value in ("mpc", "lqr,rear-wheel", "pp,pp")
        else (2,)
    )
    if _flag == "--speed-topic" and _value == "/cmd":
        ok = (0, 2)
    case(
        "replay",
        f"flag{_flag}={_value or 'empty'}",
        argv,
        {},
        ok,
        setup=_drive,
        check=_replay_finite,
    )
case(
    "replay", "experiment_missing", [*REPLAY[:2], "nope.toml", *REPLAY[3:]], {}, (2,), setup=_drive
)
case(
    "replay",
    "experiment_is_bag",
    [*REPLAY[:2], "drive/recorded_drive.bag", *REPLAY[3:]],
    {},
    (2,),
    setup=_drive,
)
case(
    "replay",
    "no_path_topic_uses_road",
    [a for a in REPLAY if a not in ("--path-topic", "/plan")],
    {},
    (0,),
    setup=_drive,
    check=_replay_finite,
)
case(
    "replay",
    "report_of_replay",
    ["report", "out"],
    {},
    (0,),
    out=None,
    setup=lambda root: (_drive(root), main(REPLAY)),
)

# -- examples -----------------------------------------------------------------------------
for _ex in ("user_controller_pp_feedforward", "recorded_drive"):
    for _label, _out, _expect, _setup in (
        ("fresh", "x", (0,), None),
        ("nested_missing", "a/b/c", (0, 2), None),
        ("empty_string", "", (2,), None),
        ("existing_same", "x", (0, 2), "same"),
        ("existing_foreign_file", "x", (2,), "foreign"),
        ("is_a_file", "x", (2,), "file"),
        ("dev_null", "/dev/null", (2,), None),
        ("proc", "/proc/utpp_x", (2,), None),
        ("dot", ".", (0, 2), None),
        ("trailing_slash", "x/", (0,), None),
        ("readonly_parent", "ro/x", (0, 2) if os.geteuid() == 0 else (2,), "readonly"),
    ):

        def _ex_setup(root: Path, kind: str | None = _setup, ex: str = _ex) -> None:
            if kind == "same":
                assert main(["examples", ex, "--out", "x"]) == 0
            elif kind == "foreign":
                (root / "x").mkdir()
                (root / "x" / f"{ex}.toml").write_text("mine")
            elif kind == "file":
                (root / "x").write_text("mine")
            elif kind == "readonly":
                (root / "ro").mkdir()
                (root / "ro").chmod(0o500)

        out_dir = (
            None
            if _setup in ("same", "foreign", "file")
            or _out in ("", ".", "/dev/null", "/proc/utpp_x")
            else _out
        )
        case(
            "examples",
            f"{_ex}_{_label}",
            ["examples", _ex, "--out", _out],
            {},
            _expect,
            out=out_dir,
            setup=_ex_setup,
        )
case("examples", "unknown_example", ["examples", "nope", "--out", "x"], {}, (2,), out="x")
case(
    "examples",
    "path_traversal_name",
    ["examples", "../../etc/passwd", "--out", "x"],
    {},
    (2,),
    out="x",
)


# -- interrupts: SIGINT to a ``utpp`` process at a few moments ------------------------------

PYTHON = sys.executable


def _interrupt(argv: list[str], delays: tuple[float, ...], outputs: tuple[str, ...]):
    """A check sending SIGINT to ``utpp ARGV`` after each delay [s]: each output must then
    be missing or complete (the run's own rc 0 output is the reference), never half."""

    def check(root: Path) -> str | None:
        import shutil
        import subprocess
        import time

        env = {**os.environ, "MPLBACKEND": "Agg"}
        ref = subprocess.run(
            [PYTHON, "-m", "utpp.cli", *argv], cwd=root, env=env, capture_output=True, text=True
        )
        if ref.returncode != 0:
            return f"reference run failed: {ref.stderr.strip()[:200]}"
        want = {
            o: sorted(p.name for p in (root / o).iterdir())
            if (root / o).is_dir()
            else (root / o).stat().st_size
            for o in outputs
        }
        for o in outputs:
            target = root / o
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        for delay in delays:
            proc = subprocess.Popen(
                [PYTHON, "-m", "utpp.cli", *argv],
                cwd=root,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            time.sleep(delay)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=120)
            if "Traceback" in err:
                return f"SIGINT after {delay} s: a traceback: {err.strip().splitlines()[-1]}"
            present = [o for o in outputs if (root / o).exists()]
            for o in present:
                p = root / o
                got = sorted(q.name for q in p.iterdir()) if p.is_dir() else p.stat().st_size
                if got != want[o]:
                    return f"SIGINT after {delay} s (rc {proc.returncode}): {o} half-written: {got}"
            if present and len(present) != len(outputs):
                return f"SIGINT after {delay} s (rc {proc.returncode}): only {present} written"
            hidden = [q.name for q in root.iterdir() if q.name.startswith(".")]
            if hidden:
                return f"SIGINT after {delay} s: staging left behind: {hidden}"
            for o in present:
                target = root / o
                shutil.rmtree(target) if target.is_dir() else target.unlink()
        return None

    return check


_DELAYS = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
case(
    "interrupts",
    "sigint_replay_with_write_bag",
    ["examples", "recorded_drive", "--out", "drive"],
    {},
    (0,),
    out=None,
    check=_interrupt(
        [*REPLAY[:-1], "rp", "--write-bag", "copy.bag", "--quiet"], _DELAYS, ("rp", "copy.bag")
    ),
)
_sleepy = user_exp("import time; time.sleep(0.05)\n        return np.zeros(obs.pose.shape[0])")
_sleepy["exp.toml"] = _sleepy["exp.toml"].replace("steps = 20", "steps = 60")  # type: ignore[union-attr]
case(
    "interrupts",
    "sigint_simulate_sleeping_user_controller",
    ["examples", "recorded_drive", "--out", "unused"],
    _sleepy,
    (0,),
    out=None,
    check=_interrupt(["simulate", "exp.toml", "--out", "sim", "--quiet"], _DELAYS, ("sim",)),
)
case(
    "interrupts",
    "sigint_compare_sleeping_user_controller",
    ["examples", "recorded_drive", "--out", "unused"],
    _sleepy,
    (0,),
    out=None,
    check=_interrupt(
        ["compare", "exp.toml", "--controllers", "pp,python", "--out", "cmp", "--quiet"],
        _DELAYS,
        ("cmp",),
    ),
)


# -- the runner ---------------------------------------------------------------------------


HANG_SECONDS = 300


class Hung(Exception):
    """A case that ran for more than :data:`HANG_SECONDS`."""


def _hung(signum: int, frame: object) -> None:
    raise Hung


def run_case(c: Case, base: Path) -> tuple[int | str, str, str | None]:
    """Run ``c`` in a fresh folder; return the exit code, stderr's first line and a defect."""
    root = base / c.group / c.name.replace("/", "_")
    work = root / "w"
    work.mkdir(parents=True)
    for name, text in c.files.items():
        path = work / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, str):
            text = text.replace("ABS/", str(work) + "/")
            path.write_text(text, encoding="utf-8")
        else:
            path.write_bytes(text)
    old = Path.cwd()
    os.chdir(work)
    err = io.StringIO()
    rc: int | str
    try:
        if c.setup is not None:
            with (
                contextlib.redirect_stdout(io.StringIO()),
                contextlib.redirect_stderr(io.StringIO()),
            ):
                c.setup(work)
        os.chdir(work / c.cwd)
        signal.signal(signal.SIGALRM, _hung)
        signal.alarm(HANG_SECONDS)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                rc = main(c.argv)
            except Hung:
                rc = f"hung for {HANG_SECONDS} s"
            except SystemExit as exc:  # argparse: a usage line and "utpp CMD: error: ..."
                rc = f"SystemExit({exc.code})"
                lines = err.getvalue().strip().splitlines()
                if (
                    exc.code == 2
                    and lines
                    and lines[0].startswith("usage:")
                    and ": error: " in lines[-1]
                ):
                    rc = 2
                    err = io.StringIO("utpp: error: " + lines[-1].split(": error: ", 1)[1] + "\n")
            except BaseException as exc:  # a traceback is a defect
                rc = f"raised {type(exc).__name__}"
                err.write(f"{type(exc).__name__}: {exc}\n" + traceback.format_exc(limit=-3))
            finally:
                signal.alarm(0)
        text = err.getvalue()
        first = text.strip().splitlines()[0] if text.strip() else ""
        defect = None
        if rc not in c.expect:
            defect = f"exit {rc}, expected {c.expect}"
        elif rc == 2:
            lines = [ln for ln in text.splitlines() if not ln.startswith("utpp: warning")]
            if len(lines) != 1 or not lines[0].startswith("utpp: error: "):
                defect = f"not one error line: {text[:300]!r}"
            elif c.out is not None and (work / c.cwd / c.out).exists():
                defect = f"{c.out} written on exit 2"
        elif rc == 0 and c.check is not None:
            defect = c.check(work / c.cwd if c.cwd != "." else work)
        if defect is None and "Traceback" in text:
            defect = "traceback on stderr"
        if defect is None and isinstance(rc, str):
            defect = rc
        return rc, first, defect
    finally:
        os.chdir(old)
        for p in [root, *root.rglob("*")]:
            with contextlib.suppress(OSError):
                if p.is_dir():
                    p.chmod(0o700)


def main_script(argv: list[str]) -> int:
    groups = [a for a in argv if not a.startswith("-")]
    only = [a[len("--only=") :] for a in argv if a.startswith("--only=")]
    cases = [c for c in CASES if (not groups or c.group in groups)]
    if only:
        cases = [c for c in cases if any(o in c.name for o in only)]
    if "--list" in argv:
        for c in cases:
            print(c.group, c.name)
        print(f"{len(cases)} cases")
        return 0
    defects = known = 0
    records = []
    with tempfile.TemporaryDirectory(prefix="utpp-hostile-") as tmp:
        for c in cases:
            rc, first, defect = run_case(c, Path(tmp))
            if defect is not None and c.name in KNOWN:
                known += 1
                mark = f"  KNOWN: {KNOWN[c.name]} ({defect})"
            else:
                defects += defect is not None
                mark = f"  DEFECT: {defect}" if defect else ""
            print(f"{c.group:9} {c.name:55} rc={rc!s:4} {first[:150]}{mark}", flush=True)
            records.append(
                {"group": c.group, "case": c.name, "rc": str(rc), "stderr": first, "defect": defect}
            )
    print(f"{len(cases)} cases, {defects} defects, {known} known and not fixed")
    if "--json" in argv:
        Path("hostile_features.json").write_text(json.dumps(records, indent=1))
    return 1 if defects else 0


if __name__ == "__main__":
    sys.exit(main_script(sys.argv[1:]))
