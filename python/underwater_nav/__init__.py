"""The underwater navigation environment of *Robust Deep Reinforcement
Learning for Underwater Navigation with Unknown Disturbances* (Parras &
Zazo, ICASSP 2021) for Gymnasium, stepped by the Rust simulator of this
repository (the ``dynamics`` and ``disturbances`` crates).

>>> import gymnasium as gym
>>> import underwater_nav  # registers UnderwaterNav-v0
>>> env = gym.make("UnderwaterNav-v0", disturbance="swirl", memory="estimate")
>>> observation, info = env.reset(seed=0)
>>> observation.shape
(6,)
>>> envs = gym.make_vec("UnderwaterNav-v0", num_envs=1000, disturbance="swirl")
>>> observations, infos = envs.reset(seed=0)
>>> observations.shape
(1000, 4)

- :class:`UnderwaterNavEnv`: the ``gymnasium.Env`` (Rust ``NavEnv``).
- :class:`UnderwaterNavVectorEnv`: the ``gymnasium.vector.VectorEnv`` (Rust
  ``BatchEnv``), autoreset mode ``SAME_STEP`` (``NEXT_STEP`` on request).
- :func:`make_config`: a validated Rust ``EnvConfig`` from Python values.
- :func:`paper_test_starts`, :func:`evaluate_starts`,
  :func:`discounted_returns`: a policy scored on the paper's 100 test starts
  as the Rust evaluation scores it.
- :class:`ConfigError`, :class:`DisturbanceError`: what a refused config
  raises (both ``ValueError``), with the Rust error's message.
- :func:`baseline_action`: the paper's baseline policy.
- :func:`compensator_action`: the compensating controller (with
  ``memory="estimate"``), the reference the held-out suite's learned agents
  are measured against.
- :func:`intercept_action`: the intercepting controller (with
  ``memory="estimate"``), which replans the quickest constant heading as if
  the estimate were a uniform field.
- :func:`intercept_path_action`: the same controller on a field fitted to
  the last three measured disturbances along the path (with
  ``memory={"history": 3}``).
- :func:`intercept_swirl_action`: the same, planning under a swirl
  identified from those measurements where one fits: the nearest the
  oracle of anything that does not know the field.
- :func:`intercept_swirl_turning_action`: the same with plans under the
  swirl that turn as well (steering at a constant angle to the goal's
  bearing where that arrives sooner).
- An adversary acts through ``step(action, push=...)`` (added to the field)
  or ``step(action, disturbance=...)`` (in its place), and ``pushes=`` /
  ``disturbances=`` of the vector env; :func:`nature_push`,
  :func:`nature_pushes`, :func:`angle_push` and :func:`angle_pushes` turn a player's action into
  a push as the Rust trainers do, and :class:`PersistentPushes` applies
  nature's persistence; :class:`AttackerEnv` is the attacker's
  side as a Gymnasium env (its action an angle, +1 a step), to train an
  attacker against any vehicle policy.
- :class:`Agent` (``underwater_nav.agent``): a trained agent read from
  its run directory, checkpoint or imported file, acting as the Rust
  evaluation does (mean actions; :meth:`Agent.sampler` for sampled ones),
  in its own environment (:meth:`Agent.make_env`, under any field).
- :class:`Suite` (``underwater_nav.suite``): a held-out field suite
  (``configs/heldout.toml``), a policy scored on every field from its
  starts as the Rust robustness measurement does, and the committed
  results (the oracle's) to measure it against.
"""

from gymnasium.envs.registration import register, registry

from ._core import (
    MAX_HISTORY,
    PAPER_DISTURBANCES,
    PAPER_GAMMA,
    STEP_REWARD,
    ConfigError,
    DisturbanceError,
    EnvConfig,
    paper_test_starts,
)
from .adversary import NATURE_BUDGET, PersistentPushes, angle_push, angle_pushes, nature_push, nature_pushes
from .agent import EVAL_NOISE_SEED, Agent, AgentError, Sampler
from .attack import AttackerEnv
from .baseline import (
    baseline_action,
    baseline_actions,
    compensator_action,
    intercept_action,
    intercept_path_action,
    intercept_swirl_action,
    intercept_swirl_turning_action,
)
from .envs import UnderwaterNavEnv, make_config
from .suite import Outcomes, Suite, discounted_returns, evaluate_starts
from .vector import UnderwaterNavVectorEnv

ENV_ID = "UnderwaterNav-v0"
"""The Gymnasium id under which the environment is registered."""

ATTACKER_ENV_ID = "UnderwaterNavAttacker-v0"
"""The Gymnasium id of :class:`AttackerEnv` (``gym.make(ATTACKER_ENV_ID,
vehicle_policy=...)``)."""

if ATTACKER_ENV_ID not in registry:
    register(id=ATTACKER_ENV_ID, entry_point="underwater_nav.attack:AttackerEnv", nondeterministic=False)

if ENV_ID not in registry:
    # No `max_episode_steps`: the simulator truncates by itself (config key
    # `max_episode_steps`, 101 by default), and a TimeLimit wrapper could
    # report `truncated` on the step that also terminates.
    register(
        id=ENV_ID,
        entry_point="underwater_nav.envs:UnderwaterNavEnv",
        vector_entry_point="underwater_nav.vector:UnderwaterNavVectorEnv",
        nondeterministic=False,
    )

__all__ = [
    "ATTACKER_ENV_ID",
    "Agent",
    "AgentError",
    "AttackerEnv",
    "ENV_ID",
    "EVAL_NOISE_SEED",
    "MAX_HISTORY",
    "NATURE_BUDGET",
    "Outcomes",
    "PAPER_DISTURBANCES",
    "PAPER_GAMMA",
    "PersistentPushes",
    "STEP_REWARD",
    "Sampler",
    "Suite",
    "ConfigError",
    "DisturbanceError",
    "EnvConfig",
    "UnderwaterNavEnv",
    "UnderwaterNavVectorEnv",
    "angle_push",
    "angle_pushes",
    "baseline_action",
    "baseline_actions",
    "compensator_action",
    "discounted_returns",
    "evaluate_starts",
    "intercept_action",
    "intercept_path_action",
    "intercept_swirl_action",
    "intercept_swirl_turning_action",
    "make_config",
    "nature_push",
    "nature_pushes",
    "paper_test_starts",
]
