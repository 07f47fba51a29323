"""The package's types, as type checkers and IDEs see them: the stubs of the
Rust extension (``underwater_nav/_core.pyi``) match the built module, the
package type-checks under ``mypy --strict`` against them (it is marked
``py.typed``), and a user's code is checked with real types, not ``Any``."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytest.importorskip("mypy", reason="mypy is in requirements-ci.txt; install it to check the types")


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python -m <args>`` from ``cwd`` (outside the source tree, so that
    the installed package is the one imported and checked)."""
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def test_the_stubs_of_the_rust_extension_match_it(tmp_path: Path) -> None:
    # Every class, function, method, parameter, default and constant of the
    # compiled module is in the stub, and nothing else.
    args = ["mypy.stubtest", "--concise", "--mypy-config-file", "/dev/null", "underwater_nav"]
    if importlib.util.find_spec("stable_baselines3") is None:
        # `underwater_nav.sb3` cannot be imported without SB3 (it says so).
        allowlist = tmp_path / "allowlist.txt"
        allowlist.write_text("underwater_nav.sb3\n")
        args += ["--allowlist", str(allowlist)]
    result = run(args, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr


USER_CODE = '''
import gymnasium as gym
import numpy as np
import underwater_nav
from underwater_nav import EnvConfig, Suite, UnderwaterNavEnv, UnderwaterNavVectorEnv

env = UnderwaterNavEnv(disturbance="swirl", memory="estimate")
observation, info = env.reset(seed=0)
heading: tuple[float, float] = underwater_nav.compensator_action(observation)
observation, reward, terminated, truncated, info = env.step(np.array(heading))
config: EnvConfig = underwater_nav.make_config("swirl", memory=True)
starts: np.ndarray = config.sample_starts(0, 10)
envs = UnderwaterNavVectorEnv(10, config=config.under("current_h"))
observations, infos = envs.reset(seed=1)
steps: int = env.steps
width: int = config.obs_dim
suite = Suite.load("heldout.toml")
# The spaces are Boxes (CleanRL sizes its networks and scales its actions so).
obs_dim: int = env.observation_space.shape[0]
low: np.ndarray = envs.single_action_space.low
batch_shape: tuple[int, ...] = envs.observation_space.shape
'''

# Each line a mistake a type checker should catch, with what mypy says.
USER_MISTAKES = {
    'label: int = underwater_nav.make_config("swirl").label': "Incompatible types in assignment",
    "state: str = UnderwaterNavEnv().state": "Incompatible types in assignment",
    "underwater_nav.angle_push(0.5, 1.0)": "Missing positional argument",
    'underwater_nav.EnvConfig("swirl").under("current_h").obs_dim()': '"int" not callable',
    "underwater_nav.make_config(colour=1)": 'Unexpected keyword argument "colour"',
}


def test_the_package_and_a_users_code_type_check_with_real_types(tmp_path: Path) -> None:
    user = tmp_path / "user.py"
    user.write_text(textwrap.dedent(USER_CODE))
    mistakes = tmp_path / "mistakes.py"
    mistakes.write_text("import underwater_nav\nfrom underwater_nav import UnderwaterNavEnv\n" + "\n".join(USER_MISTAKES) + "\n")
    cache = str(tmp_path / "cache")
    package = run(["mypy", "--strict", "--cache-dir", cache, "-p", "underwater_nav"], tmp_path)
    # The package itself: no error (the second run reuses its cache).
    assert package.returncode == 0, package.stdout + package.stderr
    result = run(["mypy", "--strict", "--cache-dir", cache, "user.py", "mistakes.py"], tmp_path)
    # mypy ran (1: errors found; 2 would be a usage error).
    assert result.returncode == 1, result.stdout + result.stderr
    errors = [line for line in result.stdout.splitlines() if ": error:" in line]
    # The correct code: no error.
    assert not [line for line in errors if not line.startswith("mistakes.py:")], result.stdout
    # Every mistake found, on its own line: the types are seen, not Any.
    found = {int(re.match(r"mistakes\.py:(\d+):", line).group(1)) for line in errors}
    for number, (line, message) in enumerate(USER_MISTAKES.items(), start=3):
        assert number in found, f"mypy missed `{line}`:\n{result.stdout}"
        assert any(line.startswith(f"mistakes.py:{number}:") and message in line for line in errors), result.stdout
