"""The checks of tools/smoke.py (the installed wheel's smoke test, run by ``make smoke``): each
one refuses what it is there to catch. The smoke test itself builds and installs the wheel;
these tests only exercise its checks on files made here."""

from __future__ import annotations

import importlib.util
import re
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_smoke():
    spec = importlib.util.spec_from_file_location("utpp_smoke", ROOT / "tools" / "smoke.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


smoke = _load_smoke()


def _smoke(tmp_path: Path):
    (tmp_path / "work").mkdir()
    return smoke.Smoke(tmp_path, sys.executable)


def test_shrink_sets_runs_and_steps_of_the_simulation_table_only(tmp_path):
    s = _smoke(tmp_path)
    path = tmp_path / "work" / "exp.toml"
    path.write_text(
        "# an experiment\n[road]\ntype = 'circle'\nsteps = 7\n\n"
        "[simulation]\ndt = 0.1\nsteps = 300   # a comment\nruns = 20\nseed = 0\n"
    )
    s.experiments["exp"] = path
    small = s.shrink("exp", 2, 30)
    table = tomllib.loads(small.read_text())
    assert table["simulation"] == {"dt": 0.1, "steps": 30, "runs": 2, "seed": 0}
    assert table["road"]["steps"] == 7  # another table's key of the same name is kept
    assert "# a comment" in small.read_text()
    assert tomllib.loads(path.read_text())["simulation"]["runs"] == 20  # the original is kept


def test_shrink_refuses_a_file_without_the_keys(tmp_path):
    s = _smoke(tmp_path)
    path = tmp_path / "work" / "exp.toml"
    path.write_text("[simulation]\nruns = 20\n")  # no steps
    s.experiments["exp"] = path
    with pytest.raises(smoke.StepFailed, match="could not set runs/steps"):
        s.shrink("exp", 2, 30)


def test_portable_names_each_file_holding_the_temporary_path(tmp_path):
    s = _smoke(tmp_path)
    folder = tmp_path / "work" / "results" / "compare"
    folder.mkdir(parents=True)
    (folder / "metrics.csv").write_text("run,rms\n0,1.0\n")
    s.result_folders.append(folder)
    assert "checked 1 result folders" in s.portable()
    (folder / "config.toml").write_text(f"[road]\nfile = '{tmp_path}/work/maps/a.xodr'\n")
    (folder / "sub").mkdir()
    (folder / "sub" / "blob.npz").write_bytes(b"\x00\x01" + str(tmp_path).encode() + b"\x00")
    with pytest.raises(smoke.StepFailed) as e:
        s.portable()
    message = str(e.value)
    assert "2 result files" in message
    assert "config.toml" in message and "blob.npz" in message
    assert "metrics.csv" not in message


def _wheel(path: Path, names: list[str]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for n in names:
            z.writestr(n, "x")
    return path


def _data_names() -> list[str]:
    data = ROOT / "src" / "utpp" / "data"
    return [
        "utpp/data/" + p.relative_to(data).as_posix()
        for p in data.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    ]


def test_check_wheel_wants_py_typed_and_every_data_file(tmp_path):
    s = _smoke(tmp_path)
    full = ["utpp/__init__.py", "utpp/py.typed", *_data_names()]
    s.wheel = _wheel(tmp_path / "good.whl", full)
    assert f"all {len(_data_names())} data files" in s.check_wheel()

    s.wheel = _wheel(tmp_path / "untyped.whl", [n for n in full if n != "utpp/py.typed"])
    with pytest.raises(smoke.StepFailed, match=r"lacks 1 files: utpp/py\.typed"):
        s.check_wheel()

    gone = "utpp/data/examples/curves_utpp.toml"
    s.wheel = _wheel(tmp_path / "nodata.whl", [n for n in full if n != gone])
    with pytest.raises(smoke.StepFailed, match=re.escape(gone)):
        s.check_wheel()

    s.wheel = _wheel(tmp_path / "stray.whl", [*full, "tests/test_x.py"])
    with pytest.raises(smoke.StepFailed, match="outside the package"):
        s.check_wheel()


def test_the_package_holds_py_typed_and_bundled_examples():
    assert (ROOT / "src" / "utpp" / "py.typed").is_file()
    names = [n for n in _data_names() if n.startswith("utpp/data/examples/")]
    assert any(n.endswith(".toml") for n in names)


def test_a_failed_step_is_recorded_named_and_the_next_one_runs(tmp_path, capsys):
    s = _smoke(tmp_path)

    def broken():
        raise smoke.StepFailed("metrics.csv has 3 rows, expected 2")

    assert s.step("utpp simulate x", broken) is False
    assert s.step("utpp roads", lambda: "12 road lines") is True
    out = capsys.readouterr().out
    assert "FAIL utpp simulate x: metrics.csv has 3 rows, expected 2" in out
    assert "[ok  ] utpp roads" in out
    assert [(name, ok) for name, ok, _, _ in s.results] == [
        ("utpp simulate x", False),
        ("utpp roads", True),
    ]


def test_run_names_the_command_and_its_exit_code(tmp_path):
    s = _smoke(tmp_path)
    with pytest.raises(smoke.StepFailed) as e:
        s.run([sys.executable, "-c", "import sys; print('boom', file=sys.stderr); sys.exit(3)"])
    assert "exited 3, expected 0" in str(e.value) and "boom" in str(e.value)
    done = s.run([sys.executable, "-c", "import sys; sys.exit(2)"], expect=2)
    assert done.returncode == 2
