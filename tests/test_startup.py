"""Start-up: what the command line and the package import before they need it, how the
program exits, and where numba's compile cache goes.

``utpp --help`` and an experiment file that ``utpp simulate`` refuses (exit 2, one line on
stderr) import neither numba nor scipy nor matplotlib (bench/startup.py times them); the names
of the lazy packages resolve; where neither the package's folders nor the user's cache folder
can be written, numba caches in a private temporary folder.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import utpp
from utpp.sim.config import parse_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import result_metrics, simulate

PYTHON = sys.executable
SRC = Path(utpp.__file__).resolve().parents[1]
HEAVY = ("numba", "scipy", "matplotlib")
CIRCLE = (EXAMPLES / "paper_circle_utpp.toml").read_text(encoding="utf-8")


def run_python(code: str, *args: str, env: dict[str, str] | None = None, **kwargs):
    return subprocess.run(
        [PYTHON, "-c", code, *args],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONPATH": str(SRC), **(env or {})},
        **kwargs,
    )


# --- what is imported ------------------------------------------------------------------------

# one process runs every command line of argv (JSON) with utpp.cli.main, as the console script
# does, and reports each exit code, stderr and the heavy modules imported so far
PROBE = f"""
import contextlib, io, json, sys
from utpp.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    out.append([code, err.getvalue(), [m for m in {HEAVY!r} if m in sys.modules]])
print(json.dumps(out))
"""

REFUSED = {  # file text -> what the one-line message says
    CIRCLE.replace("radius = 5.0", "radius = -5.0"): "[road] radius = -5.0: must be in (0,",
    CIRCLE.replace("radius = 5.0", 'radius = "five"'): "[road] radius = 'five': must be a number",
    CIRCLE.replace("[vehicle]", "[vehicle]\nweelbase = 1.0"): "[vehicle] weelbase: unknown key",
    CIRCLE.replace('type = "utpp"', 'type = "utp"'): "[controller] type = 'utp': must be one",
    CIRCLE.replace("alpha = 0.001", "alpha = 0.0"): "[ut] alpha = 0.0: must be in [0.0001,",
    CIRCLE.replace("[simulation]", "[simulaton]"): "[simulaton]: unknown section",
    CIRCLE + "\n[noise\n": "not valid TOML",
    '[road]\ntype = "opendrive"\nfile = "missing.xodr"\n': "[road] file = 'missing.xodr': no",
    '[road]\ntype = "opendrive"\nfile = "a.xodr"\nroute = []\n': "[road] route = []: must be",
    '[road]\ntype = "path"\n[[road.segments]]\ntype = "arc"\nlength = 1.0\n': "curvature: miss",
}


def test_help_and_refused_files_import_neither_numba_nor_scipy_nor_matplotlib(tmp_path):
    commands = [["--help"], ["simulate", "--help"], ["schema"]]
    for i, text in enumerate(REFUSED):
        path = tmp_path / f"refused_{i}.toml"
        path.write_text(text, encoding="utf-8")
        commands.append(["simulate", str(path), "--out", str(tmp_path / f"out_{i}")])
    done = run_python(PROBE, json.dumps(commands), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout)
    for (code, err, heavy), argv in zip(results[:3], commands, strict=False):
        assert code == 0 and err == "" and heavy == [], argv
    for (code, err, heavy), expected in zip(results[3:], REFUSED.values(), strict=True):
        assert code == 2, err
        assert err.count("\n") == 1 and err.startswith("utpp: error: "), err
        assert expected in err
        assert heavy == [], f"{expected!r} imported {heavy}"
    assert not any(tmp_path.glob("out_*")), "a refused file writes nothing"


def test_an_accepted_file_is_checked_by_the_same_light_modules():
    # reading and checking the paper's circle, dumping it and the JSON Schema: all without numba
    code = (
        "import sys\n"
        "from utpp.sim.config import dump_config, json_schema, load_config\n"
        f"config = load_config({str(EXAMPLES / 'paper_circle_utpp.toml')!r})\n"
        "dump_config(config); json_schema()\n"
        "from utpp.controllers import registry\n"
        "assert registry.controller_types() == ('pp', 'utpp', 'mc-pp', 'ci-pp', 'stanley', "
        "'rear-wheel', 'lqr', 'mpc', 'python')\n"
        "assert 'alpha' in registry.section_keys('ut')\n"
        f"print([m for m in {HEAVY!r} + ('utpp.controllers.pure_pursuit',) if m in sys.modules])"
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_a_simulate_of_the_circle_imports_no_map_reader_and_no_slow_scipy_module(tmp_path):
    # bench/startup.py's warm run: the paper's circle, one run, --trajectories none
    text = CIRCLE.replace("runs = 20", "runs = 1")
    assert text != CIRCLE
    (tmp_path / "circle.toml").write_text(text, encoding="utf-8")
    unneeded = (
        "utpp.roads.curve", "utpp.roads.opendrive", "utpp.roads.files", "utpp.sim.maneuver",
        "utpp.controllers.baselines", "scipy.special", "scipy.stats", "scipy.interpolate",
        "tqdm",
    )  # fmt: skip
    code = (
        "import sys\n"
        "from utpp.cli import main\n"
        "assert main(['simulate', 'circle.toml', '--out', 'out', '--trajectories', 'none']) == 0\n"
        f"print([m for m in {unneeded!r} if m in sys.modules])\n"
    )
    done = run_python(code, cwd=tmp_path, env={"MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "[]"
    assert (tmp_path / "out" / "simulation.png").is_file()


@pytest.mark.parametrize(
    "package", ["utpp", "utpp.controllers", "utpp.roads", "utpp.uncertainty", "utpp.vehicles"]
)
def test_every_name_of_a_lazy_package_resolves(package):
    module = importlib.import_module(package)
    assert set(module.__all__) <= set(dir(module))
    for name in module.__all__:
        assert getattr(module, name) is not None, name
    with pytest.raises(AttributeError, match="has no attribute 'nothing'"):
        module.nothing  # noqa: B018 - the lookup is the test


def test_the_compiled_subpackages_are_those_the_cache_check_knows():
    # _numba_cache_fallback checks the __pycache__ of these folders: every module that compiles
    # with numba's cache must be in one of them (a BatchKernel compiles with the cache)
    package = SRC / "utpp"
    cached = re.compile(r"njit\((\*\*KERNEL|[^)]*cache=True)|BatchKernel\(")
    compiled = {
        path.parent.relative_to(package).as_posix()
        for path in package.rglob("*.py")
        if cached.search(path.read_text(encoding="utf-8"))
    }
    assert compiled == {Path(sub).as_posix() for sub in utpp._COMPILED}


def test_a_declared_controller_must_declare_its_declared_keys():
    # in a fresh process, where "pp" is still a declaration: a class of that entry point with
    # other keys is refused, the declared one then imported and registered
    code = (
        "import sys\n"
        "from utpp.controllers import registry\n"
        "from utpp.errors import ConfigError\n"
        "members = {'type': 'pp', 'keys': {'controller': {}}, 'from_experiment': None,\n"
        "           'pack': None, '__module__': 'utpp.controllers.pure_pursuit'}\n"
        "try:\n"
        "    registry.register(type('PurePursuit', (), members))\n"
        "except ConfigError as exc:\n"
        "    print(exc)\n"
        "assert 'utpp.controllers.pure_pursuit' not in sys.modules\n"
        "from utpp.controllers.pure_pursuit import PurePursuit\n"
        "assert registry.controller_class('pp') is PurePursuit\n"
        "try:\n"
        "    registry.declare('elsewhere', {}, 'nowhere')\n"
        "except ConfigError as exc:\n"
        "    print(exc)\n"
        "assert 'elsewhere' not in registry.controller_types()\n"
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "'PurePursuit'.keys: not the keys of its declaration "
        "'utpp.controllers.pure_pursuit:PurePursuit' (declare them once, utpp.controllers.keys)",
        "declare('elsewhere'): entry point 'nowhere' must be 'module:Class'",
    ]


# --- the exit --------------------------------------------------------------------------------


def test_the_program_freezes_the_collector_before_it_exits_and_a_caller_does_not():
    code = (
        "import gc, sys\n"
        "from utpp.cli import main\n"
        "assert main(['schema']) == 0 and gc.get_freeze_count() == 0\n"
        "sys.argv = ['utpp', 'schema']\n"
        "assert main() == 0 and gc.get_freeze_count() > 0\n"
    )
    done = run_python(code)
    assert done.returncode == 0, done.stderr


# --- numba's compile cache -------------------------------------------------------------------

TINY = """
import json, os
from utpp.sim.config import parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import result_metrics, simulate
config = parse_config({"road": {"type": "circle"}, "simulation": {"steps": 20, "runs": 3}})
metrics = result_metrics(simulate(**build_experiment(config).simulate_kwargs()))
print(json.dumps([os.environ.get("NUMBA_CACHE_DIR"), metrics.rms_lateral.tolist()]))
"""


def tiny_rms() -> list[float]:
    config = parse_config({"road": {"type": "circle"}, "simulation": {"steps": 20, "runs": 3}})
    metrics = result_metrics(simulate(**build_experiment(config).simulate_kwargs()))
    return metrics.rms_lateral.tolist()


def read_only_copy(tmp_path: Path) -> Path:
    """A copy of the package whose folders hold no ``__pycache__`` and cannot make one:
    read-only for a user, and, for root (whom permissions do not stop), a file of that name
    is in the way of os.makedirs."""
    site = tmp_path / "site"
    shutil.copytree(
        SRC / "utpp", site / "utpp", ignore=shutil.ignore_patterns("__pycache__", "data")
    )
    for folder in [site / "utpp", *(p for p in (site / "utpp").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("", encoding="utf-8")
    for folder in sorted((p for p in site.rglob("*") if p.is_dir()), reverse=True):
        folder.chmod(0o555)
    return site


def writable_again(site: Path) -> None:
    for folder in [site, *(p for p in site.rglob("*") if p.is_dir())]:
        folder.chmod(0o755)


def numba_subfolder(cache: Path, folder: Path) -> Path:
    """Where numba caches the functions of the modules in ``folder`` inside a
    ``NUMBA_CACHE_DIR`` (its ``_CacheLocator.get_suitable_cache_subpath``)."""
    digest = hashlib.sha1(str(folder).encode()).hexdigest()
    return cache / f"{folder.name}_{digest}"


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="a user id names the private folder")
@pytest.mark.parametrize("given", [None, "unwritable"])
def test_numba_caches_in_a_private_temporary_folder_when_nothing_else_is_writable(tmp_path, given):
    expected = tiny_rms()  # also fills the package's own cache, copied below
    site = read_only_copy(tmp_path)
    nowhere = tmp_path / "not-a-folder"
    nowhere.write_text("", encoding="utf-8")  # no folder can be made below a file
    temp = tmp_path / "tmp"
    temp.mkdir()
    private = temp / f"utpp-numba-cache-{os.getuid()}"
    # the kernels as compiled for the package here, where numba looks for the copy's (their
    # stamps are the sources' contents, the same), so that the child loads rather than compiles
    private.mkdir(mode=0o700)
    for cached in (SRC / "utpp").rglob("__pycache__/*.nb[ic]"):
        folder = site / cached.parent.parent.relative_to(SRC)
        target = numba_subfolder(private, folder)
        target.mkdir(exist_ok=True)
        shutil.copy2(cached, target / cached.name)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(
        PYTHONPATH=str(site),
        PYTHONDONTWRITEBYTECODE="1",
        HOME=str(nowhere),
        XDG_CACHE_HOME=str(nowhere / "cache"),
        TMPDIR=str(temp),
        NUMBA_DEBUG_CACHE="1",
    )
    if given is not None:
        env["NUMBA_CACHE_DIR"] = str(nowhere / "numba")
    try:
        done = subprocess.run(
            [PYTHON, "-c", TINY], capture_output=True, text=True, timeout=900, env=env
        )
    finally:
        writable_again(site)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    folder, rms = json.loads(lines[-1])
    assert folder == str(private)
    assert rms == expected
    used = [line for line in lines if line.startswith("[cache]")]
    assert used and all(str(private) in line for line in used)
    assert stat.S_IMODE(private.stat().st_mode) == 0o700


def test_numba_finds_its_own_folder_when_the_package_is_read_only(tmp_path):
    # the user's cache folder can be written: numba falls back to it by itself, utpp leaves
    # NUMBA_CACHE_DIR alone
    site = read_only_copy(tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(site), XDG_CACHE_HOME=str(tmp_path / "cache"))
    try:
        done = subprocess.run(
            [PYTHON, "-c", "import os, utpp; print(os.environ.get('NUMBA_CACHE_DIR'))"],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
    finally:
        writable_again(site)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "None"


def test_the_private_folder_is_one_no_one_else_can_write(tmp_path, monkeypatch):
    if not hasattr(os, "getuid"):
        pytest.skip("a user id names the private folder")
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    name = tmp_path / f"utpp-numba-cache-{os.getuid()}"
    assert utpp._private_temp_folder() == str(name)
    assert stat.S_IMODE(name.stat().st_mode) == 0o700
    assert utpp._private_temp_folder() == str(name)  # reused
    name.chmod(0o777)  # others may write: not reused
    other = utpp._private_temp_folder()
    assert other is not None and other != str(name) and Path(other).parent == tmp_path
    name.rmdir()
    name.symlink_to(tmp_path)  # a link: not followed
    again = utpp._private_temp_folder()
    assert again is not None and again not in (str(name), other)
