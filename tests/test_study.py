"""The study command end to end on a small number of runs."""

import re

from utpp.cli import main

VERDICT = re.compile(
    r"RMS lateral offset (larger than|smaller than|not distinguishable from) PP's "
    r"\(([+-][\d.e+-]+) mm \[([+-][\d.e+-]+), ([+-][\d.e+-]+)\]"
)


def test_study_small(tmp_path):
    assert main(["study", "--out", str(tmp_path), "--runs", "6", "--sweep-runs", "3"]) == 0
    text = (tmp_path / "results.md").read_text()
    assert "## Answer" in text and "In words:" in text
    # every verdict is the wording its interval calls for
    verdicts = VERDICT.findall(text)
    assert len(verdicts) == 4
    for word, mean, low, high in verdicts:
        low, mean, high = float(low), float(mean), float(high)
        assert low <= mean <= high
        if low > 0:
            assert word == "larger than"
        elif high < 0:
            assert word == "smaller than"
        else:
            assert word == "not distinguishable from"
    for road in ("straight", "circle"):
        assert (tmp_path / "study" / road / "compare" / "summary.csv").exists()
        assert (tmp_path / "study" / road / "sweep" / "sweep.csv").exists()
    assert text.count("| sigma_yaw [deg]") == 2


def test_study_rejects_bad_runs(tmp_path, capsys):
    assert main(["study", "--out", str(tmp_path / "s"), "--runs", "1"]) == 2
    assert "--runs" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()
