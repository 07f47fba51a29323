"""Train Stable-Baselines3 PPO on UnderwaterNav-v0, then score it against the
paper's baseline on the authors' 100 test starts.

Not run in CI (it needs PyTorch). Set up once:

    python3 -m venv .venv && . .venv/bin/activate
    pip install ./python "stable-baselines3>=2.3"      # brings torch

and run from the repository root:

    python python/examples/train_sb3_ppo.py --disturbance swirl --timesteps 300000
    python python/examples/train_sb3_ppo.py --vec-env gymnasium   # SB3's DummyVecEnv over gym.make

Two ways to hand the environment to SB3:

- ``--vec-env batch`` (default): ``underwater_nav.sb3.UnderwaterNavSB3VecEnv``,
  an SB3 ``VecEnv`` over the Rust-backed ``UnderwaterNavVectorEnv``: one call
  per step for all environments. SB3's own VecEnv API also resets an ended
  environment in the same step and hands back its last observation as
  ``infos[i]["terminal_observation"]``, with ``infos[i]["TimeLimit.truncated"]``
  telling a time limit (bootstrap) from the goal (no bootstrap): the
  simulator's same-step autoreset maps onto it one to one.
- ``--vec-env gymnasium``: ``make_vec_env("UnderwaterNav-v0")``, SB3's
  ``DummyVecEnv`` of single environments, each wrapped in ``Monitor``.

This is an example of use, not the paper's protocol (see the Rust
``cargo xtask`` for that): SB3's default PPO settings but for the number of
environments and steps per rollout.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecMonitor

import underwater_nav
from underwater_nav import UnderwaterNavEnv, baseline_action
from underwater_nav.sb3 import UnderwaterNavSB3VecEnv

REPO = Path(__file__).resolve().parents[2]
PAPER_TEST_STARTS = REPO / "crates" / "experiments" / "data" / "paper_test_starts.csv"
PAPER_GAMMA = 0.9999


def read_starts(path: Path) -> list[tuple[float, float, float, float]]:
    with path.open() as file:
        return [(float(r["x"]), float(r["y"]), float(r["vx"]), float(r["vy"])) for r in csv.DictReader(file)]


def score(act, env: UnderwaterNavEnv, starts) -> tuple[float, float, float]:
    """Mean ± population std of the discounted return (γ = 0.9999) over
    `starts`, and the share of episodes that reach the goal."""
    returns, reached = [], 0
    for start in starts:
        observation, _ = env.reset(options={"start": start})
        discounted, t = 0.0, 0
        while True:
            observation, reward, terminated, truncated, _ = env.step(act(observation))
            discounted += PAPER_GAMMA**t * reward
            t += 1
            if terminated or truncated:
                reached += terminated
                break
        returns.append(discounted)
    mean = sum(returns) / len(returns)
    std = math.sqrt(sum((r - mean) ** 2 for r in returns) / len(returns))
    return mean, std, reached / len(starts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--disturbance", default="swirl", help="a paper field's name or a TOML file")
    parser.add_argument("--memory", default="none", help='"none", "state", "estimate", "state_action"')
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--n-steps", type=int, default=256, help="steps per environment per rollout")
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vec-env", choices=["batch", "gymnasium"], default="batch")
    parser.add_argument("--save", type=Path, default=None, help="where to save the trained model (.zip)")
    args = parser.parse_args()

    env_kwargs = {"disturbance": args.disturbance, "memory": args.memory}
    if args.vec_env == "batch":
        # VecMonitor records episode returns and lengths for SB3's logs.
        venv = VecMonitor(UnderwaterNavSB3VecEnv(args.n_envs, **env_kwargs))
    else:
        venv = make_vec_env(underwater_nav.ENV_ID, n_envs=args.n_envs, seed=args.seed, env_kwargs=env_kwargs)

    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=256,
        seed=args.seed,
        device="cpu",
        verbose=1,
    )
    model.learn(total_timesteps=args.timesteps)
    if args.save is not None:
        model.save(args.save)

    starts = read_starts(PAPER_TEST_STARTS)
    env = UnderwaterNavEnv(**env_kwargs)
    ppo = score(lambda obs: model.predict(obs, deterministic=True)[0], env, starts)
    baseline = score(baseline_action, UnderwaterNavEnv(disturbance=args.disturbance), starts)
    print(f"PPO (mean actions): {ppo[0]:.3f} ± {ppo[1]:.2f}, reached {ppo[2]:.0%}")
    print(f"baseline:           {baseline[0]:.3f} ± {baseline[1]:.2f}, reached {baseline[2]:.0%}")


if __name__ == "__main__":
    main()
