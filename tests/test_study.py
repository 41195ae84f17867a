"""The study command end to end on a small number of runs."""

import io
import re

from utpp.cli import main


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def last_count(text: str) -> tuple[int, int]:
    """The last ``done/total`` a progress bar drew."""
    done, total = re.findall(r"(\d+)/(\d+) \[", text)[-1]
    return int(done), int(total)


VERDICT = re.compile(
    r"RMS lateral offset (larger than|smaller than|not distinguishable from) PP's "
    r"\(([+-][\d.e+-]+) mm \[([+-][\d.e+-]+), ([+-][\d.e+-]+)\]"
)


def test_study_small(tmp_path, monkeypatch):
    tty = Tty()
    monkeypatch.setattr("sys.stderr", tty)
    monkeypatch.setattr("utpp.sim.progress.DELAY", 0.0)  # the bar from the start
    assert main(["study", "--out", str(tmp_path), "--runs", "6", "--sweep-runs", "3"]) == 0
    # the bar knew the study's runs: 2 roads x (3 x 6 + 25 cells x 2 x 3)
    assert last_count(tty.getvalue()) == (336, 336)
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


def _facts(lateral, rate, alpha):
    """Per road: UTPP - PP of RMS lateral [m] and steering rate [rad/s], alpha 1 - alpha
    0.001 [m], as (mean, low, high); PP's RMS lateral 0.25 m."""

    def ci(t):
        return dict(zip(("mean", "low", "high"), t, strict=True))

    return {
        road: {"lateral": ci(lateral[i]), "rate": ci(rate[i]), "alpha": ci(alpha[i]), "pp": 0.25}
        for i, road in enumerate(("straight", "circle"))
    }


def test_the_answer_follows_the_numbers():
    from utpp.study.paper import answer_words

    worse, better, same = (0.005, 0.004, 0.006), (-0.005, -0.006, -0.004), (0.0, -0.001, 0.001)
    lower, higher = (-0.2, -0.25, -0.15), (0.2, 0.15, 0.25)
    tiny = (1e-4, -1e-4, 3e-4)
    text = answer_words(_facts([worse, worse], [lower, lower], [tiny, tiny]))
    assert "does not track better than PP" in text and "significantly larger on both roads" in text
    assert "+2.0% of PP's on the straight road" in text
    assert "smoother command" in text and "higher" not in text
    assert "raises the lateral error and lowers the steering rate on both roads" in text
    assert text.count("not distinguishable, 2% of the size") == 2
    # the opposite signs: the opposite answer
    text = answer_words(_facts([better, better], [higher, higher], [worse, worse]))
    assert "UTPP tracks better than PP on both roads" in text and "smoother" not in text
    assert "significantly higher on the straight road and the circular road" in text
    assert "lowers the lateral error and raises the steering rate" in text
    assert text.count("larger, 100% of the size") == 2
    # mixed: the answer names each road's verdict and no common effect
    text = answer_words(_facts([worse, same], [lower, same], [tiny, tiny]))
    assert "depends on the road" in text
    assert "significantly larger on the straight road" in text
    assert "not distinguishable from PP's on the circular road" in text
    assert "lower RMS steering rate on the straight road." in text
    assert "differs between the roads" in text
