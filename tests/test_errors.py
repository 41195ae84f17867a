"""One error family (utpp.errors), the command line's handling of it, --version, and the lazy
public surface of ``utpp``."""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import pkgutil
import subprocess
import sys

import pytest

import utpp
from utpp import cli
from utpp.cli import simulation
from utpp.errors import (
    ConfigError,
    InterruptedRun,
    MapError,
    OutputError,
    ParameterError,
    UtppError,
    UtppWarning,
)
from utpp.sim.output import provenance

PYTHON = sys.executable
# optional dependencies: a module that needs a missing one is skipped
OPTIONAL = {"gymnasium", "dask", "distributed", "lanelet2", "commonroad", "playwright"}


def package_modules() -> list[object]:
    """Every module of utpp that imports here (``__main__`` modules run a program: skipped)."""
    modules = []
    for info in pkgutil.walk_packages(utpp.__path__, "utpp."):
        if info.name.rsplit(".", 1)[-1] == "__main__":
            continue
        try:
            modules.append(importlib.import_module(info.name))
        except ModuleNotFoundError as exc:
            if (exc.name or "").split(".")[0] not in OPTIONAL:
                raise
    return modules


def test_every_exception_class_of_the_package_is_a_utpp_error():
    defined = {}
    for module in package_modules():
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseException)
                and obj.__module__ == module.__name__
            ):
                defined[f"{obj.__module__}.{obj.__qualname__}"] = obj
    # the walk found the package's own classes, not nothing
    assert {"utpp.errors.ConfigError", "utpp.roads.opendrive.records.OpenDriveError"} <= set(
        defined
    )
    assert "utpp.study.sweep.SweepInterrupted" in defined
    outside = sorted(name for name, cls in defined.items() if not issubclass(cls, UtppError))
    assert outside == []


def test_family_keeps_the_builtin_bases():
    assert issubclass(ParameterError, ValueError) and issubclass(ConfigError, ValueError)
    assert issubclass(MapError, ValueError) and issubclass(InterruptedRun, RuntimeError)
    assert issubclass(UtppWarning, UserWarning)
    assert not issubclass(OutputError, ValueError)
    error = OutputError("res/a", "exists and is not a folder")
    assert str(error) == "--out res/a: exists and is not a folder" and error.reason.startswith("e")
    assert str(OutputError("f.png", "is a folder", flag="--page")) == "--page f.png: is a folder"


def test_a_refused_parameter_is_a_parameter_error():
    with pytest.raises(ParameterError, match=r"Vehicle\.wheelbase must be a finite number > 0"):
        utpp.Vehicle(wheelbase=-1.0, speed=1.0)
    with pytest.raises(ValueError, match=r"SigmaPoints\.alpha must be > 0"):
        utpp.SigmaPoints(alpha=0.0)


# --- the command line --------------------------------------------------------------------


def one_line_error(capsys) -> str:
    captured = capsys.readouterr()
    assert captured.err.endswith("\n") and captured.err.count("\n") == 1, repr(captured.err)
    assert captured.err.startswith("utpp: error: ")
    return captured.err[len("utpp: error: ") : -1]


@pytest.mark.parametrize(
    "args,expected",
    [
        (["reproduce", "--runs", "1"], "--runs = 1: must be >= 2"),
        (["baselines", "--curve-steps", "100"], "--curve-steps = 100: must be >= 101"),
        (["roads", "nope.xodr"], "nope.xodr"),
        (["sweep", "x.toml", "--param", "a=1", "--controllers", "pp"], "x.toml"),
    ],
)
def test_cli_refused_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, args, expected):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*args, *(["--out", "out"] if args[0] != "roads" else [])]) == 2
    assert expected in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


def test_cli_refused_experiment_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nspeed = -1\n")
    assert cli.main(["simulate", str(bad), "--out", str(tmp_path / "out")]) == 2
    message = one_line_error(capsys)
    assert "[vehicle] speed" in message and "-1" in message
    assert not (tmp_path / "out").exists()


def test_cli_compare_refuses_one_run(tmp_path, capsys):
    cfg = tmp_path / "exp.toml"
    cfg.write_text("[simulation]\nruns = 2\n")
    args = ["compare", str(cfg), "--controllers", "pp", "--runs", "1", "--out", "o"]
    assert cli.main(args) == 2
    assert one_line_error(capsys) == "--runs = 1: must be >= 2"


def test_cli_maps_any_utpp_error_and_lets_a_bug_through(monkeypatch, tmp_path, capsys):
    def refuses(args):
        raise ParameterError("speed must be > 0, got -1")

    monkeypatch.setattr(simulation, "reproduce", refuses)
    assert cli.main(["reproduce", "--out", str(tmp_path / "o")]) == 2
    assert one_line_error(capsys) == "speed must be > 0, got -1"

    def stopped(args):
        raise InterruptedRun("stopped after 3 of 9 cells")

    monkeypatch.setattr(simulation, "reproduce", stopped)
    assert cli.main(["reproduce", "--out", str(tmp_path / "o")]) == 130
    assert capsys.readouterr().err == "utpp: stopped after 3 of 9 cells\n"

    def bug(args):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(simulation, "reproduce", bug)
    with pytest.raises(ZeroDivisionError):
        cli.main(["reproduce", "--out", str(tmp_path / "o")])


def test_every_command_entry_point_resolves():
    names = [command.name for command in cli.COMMANDS]
    assert len(set(names)) == len(names) == 14
    for command in cli.COMMANDS:
        assert callable(cli.resolve(command.entry)), command.entry
        assert command.add_arguments.__module__ == "utpp.cli"


def test_version_is_the_package_metadata(capsys):
    expected = importlib.metadata.version("utpp")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"utpp {expected}\n"
    assert utpp.__version__ == expected == provenance()["version"]


# --- the public surface ------------------------------------------------------------------


def fresh_python(code: str) -> None:
    result = subprocess.run([PYTHON, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_import_utpp_loads_neither_numba_nor_matplotlib():
    fresh_python(
        "import sys, utpp\n"
        "assert 'numba' not in sys.modules and 'matplotlib' not in sys.modules\n"
        "assert 'numpy' not in sys.modules\n"
        "utpp.wrap_angle\n"  # one name: its module only
        "assert 'numba' not in sys.modules, 'utpp.frames needs no numba'\n"
    )


def test_cli_help_and_argument_errors_load_nothing_heavy():
    fresh_python(
        "import contextlib, io, sys\n"
        "from utpp.cli import main\n"
        "for argv in (['--help'], ['simulate', '--help'], ['compare', 'x.toml']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), "
        "contextlib.redirect_stderr(io.StringIO()):\n"
        "        try:\n"
        "            main(argv)\n"
        "        except SystemExit:\n"
        "            pass\n"
        "heavy = {'numba', 'numpy', 'matplotlib', 'scipy'} & set(sys.modules)\n"
        "assert not heavy, heavy\n"
    )


def test_every_public_name_resolves_and_is_documented():
    missing = [name for name in utpp.__all__ if name != "__version__" and not hasattr(utpp, name)]
    assert missing == []
    undocumented = [
        name
        for name in utpp.__all__
        if name != "__version__" and not (inspect.getdoc(getattr(utpp, name)) or "").strip()
    ]
    assert undocumented == []
    assert set(utpp.__all__) <= set(dir(utpp))
    for name in (
        "UtppError",
        "ParameterError",
        "Stanley",
        "MonteCarloPurePursuit",
        "ConfidencePurePursuit",
        "CurveRoad",
        "MeasurementNoise",
        "Actuator",
        "UkfParameters",
        "Tracker",
        "PurePursuit",
        "UnscentedPurePursuit",
        "compare",
    ):
        assert name in utpp.__all__, name
    assert utpp.UtppError is UtppError


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        utpp.Nope  # noqa: B018


def test_schema_command_prints_the_json_schema_of_experiment_files(tmp_path, capsys):
    import json

    from utpp.cli import main
    from utpp.sim.config import json_schema

    assert main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(json.dumps(json_schema()))
    types = [alt["properties"]["type"]["const"] for alt in printed["properties"]["road"]["anyOf"]]
    assert {"line", "circle", "opendrive", "commonroad", "lanelet2", "maneuver"} <= set(types)
    assert "pp" in printed["properties"]["controller"]["properties"]["type"]["enum"]
    out = tmp_path / "schema.json"
    assert main(["schema", "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == printed
