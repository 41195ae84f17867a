"""The README's Python example runs and prints what it claims."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(capsys):
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("(200, 301, 3)")
    assert 0.05 < float(out[1].split()[-1]) < 0.5


def test_readme_tracker_loop_runs(capsys, monkeypatch):
    # the loop's example file is relative to the repository root
    monkeypatch.chdir(README.parent)
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    loop = next(b for b in blocks if "Tracker.from_config" in b)
    exec(compile(loop, "README.md", "exec"), {})
    station, small = capsys.readouterr().out.split()
    assert 450.0 < float(station) < 510.0 and small == "True"
