"""Shared test settings."""

from __future__ import annotations

import pytest

from utpp.sim import progress


@pytest.fixture(autouse=True)
def _no_compile_notice(monkeypatch: pytest.MonkeyPatch) -> None:
    """No compile notice on stderr: whether a test compiles depends on the tests before it
    (numba's cache), so a test's stderr would depend on the order; tests/test_progress.py
    turns it back on where it is tested."""
    monkeypatch.setattr(progress, "COMPILE_NOTICE", False)
