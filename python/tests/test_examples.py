"""The robustness example runs, and its baseline row is the committed
Robustness table's."""

from __future__ import annotations

import csv
import subprocess
import sys

from conftest import REPO

EXAMPLE = REPO / "python" / "examples" / "robustness.py"


def test_the_robustness_example_prints_the_committed_baseline_gap():
    result = subprocess.run([sys.executable, str(EXAMPLE)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    baseline = next(line for line in lines if line.startswith("baseline (run here)"))
    with (REPO / "results" / "quick" / "robustness_fields.csv").open() as file:
        gaps = [
            float(r["behind_oracle"])
            for r in csv.DictReader(file)
            if r["method"] == "baseline" and r["actions"] == "deterministic"
        ]
    assert baseline.endswith(f"all {sum(gaps) / len(gaps):6.2f}"), baseline
    # Every committed seed of the four learned methods has its row.
    assert sum(", seed " in line for line in lines) == 20
    pushed = [line for line in lines if line.startswith("baseline in still water")]
    assert len(pushed) == 2
