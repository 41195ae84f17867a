"""``utpp.sim.output.write_table``: the text of the standard library's CSV writer, field by
field, whichever way a table is formatted."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from utpp.sim.output import write_table


def csv_writer_text(columns: dict[str, np.ndarray]) -> str:
    """The table as the CSV writer writes it: ``format(v, ".17g")`` of a float, ``str`` of
    anything else."""
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(list(columns))
    fields = [
        [format(v, ".17g") if isinstance(v, float) else str(v) for v in np.asarray(c).tolist()]
        for c in columns.values()
    ]
    writer.writerows(zip(*fields, strict=True))
    return buffer.getvalue()


def test_numeric_columns_are_written_as_the_csv_writer_writes_them(tmp_path):
    rng = np.random.default_rng(7)
    n = 5000  # more than one block of rows
    special = [0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, 1e300, 30.0, 0.1]
    columns = {
        "run": np.arange(n),
        "bits": rng.integers(-(2**62), 2**62, n).view(np.float64),
        "normal": rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n),
        "special": rng.choice(special, n),
        "single": rng.normal(size=n).astype(np.float32),
        "count": rng.integers(0, 2**63, n).astype(np.uint64) * np.uint64(2),
        "settled": rng.integers(0, 2, n).astype(bool),
    }
    path = tmp_path / "t.csv"
    write_table(path, columns)
    assert path.read_bytes() == csv_writer_text(columns).encode()


def test_text_columns_are_quoted_by_the_csv_writer(tmp_path):
    columns = {"label": np.array(["pp", "a,b", 'say "x"']), "value": np.array([1.5, 2.0, -0.0])}
    path = tmp_path / "t.csv"
    write_table(path, columns)
    assert path.read_bytes() == csv_writer_text(columns).encode()
    assert path.read_text(encoding="utf-8").splitlines()[2] == '"a,b",2'


def test_columns_of_unequal_lengths_are_refused(tmp_path):
    with pytest.raises(ValueError):
        write_table(tmp_path / "t.csv", {"a": np.zeros(4097), "b": np.zeros(4096)})
