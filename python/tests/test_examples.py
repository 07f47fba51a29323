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


def test_the_robustness_example_runs_a_trained_agent_as_committed():
    fixture = REPO / "python" / "tests" / "fixtures" / "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0.json"
    result = subprocess.run(
        [sys.executable, str(EXAMPLE), "--agent", str(fixture)], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    run_here = next(line for line in lines if line.startswith(f"{fixture.stem} (run here)"))
    committed = next(line for line in lines if line.startswith("turning residual (promoted), seed 0"))
    # The agent run from Python scores as its committed result, family for family.
    assert run_here.split(maxsplit=2)[-1].split("swirl", 1)[1] == committed.split("swirl", 1)[1], (run_here, committed)
