"""Shared paths and helpers of the binding's tests."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
"""The repository root (this file is python/tests/conftest.py)."""

PAPER_TEST_STARTS = REPO / "crates" / "experiments" / "data" / "paper_test_starts.csv"
"""The authors' 100 test starts, as the Rust `experiments::paper_test_starts` builds them in."""

GOLDEN_DIR = REPO / "crates" / "dynamics" / "tests" / "data"
"""The golden trajectories the Rust `dynamics` tests pin."""


def read_starts(path: Path = PAPER_TEST_STARTS) -> list[tuple[float, float, float, float]]:
    """The starts of a `x,y,vx,vy` CSV file (Python's `float` reads the
    shortest round-trip text exactly, as Rust's parser does)."""
    with path.open() as file:
        rows = list(csv.DictReader(file))
    return [(float(r["x"]), float(r["y"]), float(r["vx"]), float(r["vy"])) for r in rows]


@pytest.fixture(scope="session")
def paper_starts() -> list[tuple[float, float, float, float]]:
    starts = read_starts()
    assert len(starts) == 100, f"{PAPER_TEST_STARTS} holds {len(starts)} starts, expected 100"
    return starts
