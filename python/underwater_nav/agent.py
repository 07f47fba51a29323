"""Trained agents from Python: what ``cargo xtask train`` and ``cargo xtask
reproduce`` trained (a run directory, ``runs/<profile>/<job>``, or its
``checkpoint.json``) or ``cargo xtask import-authors`` imported, acting on
observations exactly as the Rust evaluation does.

>>> import underwater_nav
>>> agent = underwater_nav.Agent.load("runs/quick/ppo-swirl-seed0")  # doctest: +SKIP
>>> env = agent.make_env("current_h")                                # doctest: +SKIP
>>> observation, info = env.reset(seed=0)                            # doctest: +SKIP
>>> action = agent.act(observation)                                  # doctest: +SKIP

An agent acts in the environment it was trained in: its memory, its prior
(a controller whose heading its action corrects) and every other key are in
:attr:`Agent.env_config`, and :meth:`Agent.make_env` and
:meth:`Agent.make_vec` build that environment under any field. With a
prior, the action is the correction, not the heading flown: the
environment adds it to the controller's heading (weighed by
``residual_scale``), so step the agent's own environment with it.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from . import _core
from ._core import EVAL_NOISE_SEED, AgentError, Sampler
from .envs import UnderwaterNavEnv, check_seed
from .vector import UnderwaterNavVectorEnv


class Agent:
    """A trained agent: its policy (``ppo::ActorCritic``) and the
    environment it acts in.

    Calling it, ``agent(observations)``, is :meth:`act`, so it is a policy
    wherever this package takes one (``Suite.evaluate(agent)``,
    ``AttackerEnv(vehicle_policy=agent)``)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._agent = _core.Agent(os.fspath(path))
        self.path = os.fspath(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Agent:
        """The agent of a run directory, a checkpoint file in one (PPO's or
        robust training's) or an imported agent's file; :class:`AgentError`
        (a ``ValueError``) naming the file if it is none of these."""
        return cls(path)

    @property
    def obs_dim(self) -> int:
        """How many values it observes."""
        return self._agent.obs_dim

    @property
    def act_dim(self) -> int:
        """How many values its action holds."""
        return self._agent.act_dim

    @property
    def env_config(self) -> _core.EnvConfig:
        """The environment it was trained in (imported: acts in), with the
        field it was trained on (none for robust training, whose nature
        pushes in still water)."""
        return self._agent.env_config

    @property
    def log_std(self) -> np.ndarray:
        """The log-std of its Gaussian policy, one value per action
        component."""
        return np.asarray(self._agent.log_std, dtype=np.float32)

    def parameters(self) -> dict[str, np.ndarray]:
        """Its parameters by name, copies: ``log_std`` (``1 × act_dim``),
        ``pi.<k>.weight`` (``in × out``: a layer is ``x W + b``, tanh
        between layers, none after the last) and ``pi.<k>.bias`` (``1 ×
        out``) of the policy's mean network, ``v.<k>.…`` of the value
        network (``float32``); with observation normalisation
        ``obs_norm.mean`` and ``obs_norm.var`` (``float64``; an observation
        is normalised as ``(o - mean) / sqrt(var + 1e-8)``, clipped to ±10).
        Enough to rebuild the agent in another framework (transpose the
        weights for ``torch.nn.Linear``)."""
        return dict(self._agent.parameters())

    def act(self, observations: Any) -> np.ndarray:
        """Its mean action (the Rust evaluation's deterministic action, bit
        for bit): ``(obs_dim,)`` gives ``(act_dim,)``, ``(n, obs_dim)``
        gives ``(n, act_dim)``, ``float64``. ``ValueError`` for another
        shape or a non-finite value."""
        return self._agent.act(observations)

    __call__ = act

    def sampler(self, seed: int = EVAL_NOISE_SEED) -> Sampler:
        """A policy that samples its Gaussian, from a ChaCha8 RNG seeded
        with ``seed`` (the Rust evaluation's sampled actions use
        :data:`EVAL_NOISE_SEED`): ``sampler.act(observations)`` (or
        ``sampler(observations)``) draws a call's noise one action component at
        a time (every row's first, then every row's second, as the Rust
        evaluation does): a batch of n rows is not n calls of one row."""
        return Sampler(self._agent, check_seed(seed))

    def config(self, disturbance: Any = None) -> _core.EnvConfig:
        """Its environment (:attr:`env_config`), or with ``disturbance``
        (a name, a TOML file, a dict or a list, as ``make_config`` takes)
        the same environment under that field, domain randomisation off."""
        if disturbance is None:
            return self.env_config
        return self.env_config.under(disturbance)

    def make_env(self, disturbance: Any = None, **kwargs: Any) -> UnderwaterNavEnv:
        """An :class:`UnderwaterNavEnv` of :meth:`config` (``kwargs``:
        ``dtype``, ``stream``)."""
        return UnderwaterNavEnv(config=self.config(disturbance), **kwargs)

    def make_vec(self, num_envs: int, disturbance: Any = None, **kwargs: Any) -> UnderwaterNavVectorEnv:
        """An :class:`UnderwaterNavVectorEnv` of ``num_envs`` environments
        of :meth:`config` (``kwargs``: ``dtype``)."""
        return UnderwaterNavVectorEnv(num_envs, config=self.config(disturbance), **kwargs)

    def __copy__(self) -> Agent:
        """The agent itself: it never changes once loaded, so a copy is the
        same agent (what lets ``gym.make(..., vehicle_policy=agent)`` keep
        it in the spec)."""
        return self

    def __deepcopy__(self, memo: dict[Any, Any]) -> Agent:
        """The agent itself, as :meth:`__copy__`."""
        return self

    def __repr__(self) -> str:
        return repr(self._agent)


# The keys of an environment that say what an agent observes and what its
# action means: under others, its observations or actions mean something else.
_ACTING_KEYS = (
    "memory",
    "probes",
    "prior",
    "residual_scale",
    "clip_residual",
    "observe_memory",
    "replan_every",
    "replan_on_misfit",
)


def own_config(policy: object) -> _core.EnvConfig | None:
    """The environment a trained policy acts in: an :class:`Agent`'s
    ``env_config``, or its sampler's agent's; ``None`` for any other
    policy."""
    if isinstance(policy, Agent):
        return policy.env_config
    if isinstance(policy, Sampler):
        return policy.agent.env_config
    return None


def warn_unless_its_own(policy: object, config: _core.EnvConfig, where: str) -> None:
    """Warns (``UserWarning``) when a trained policy is to act in an
    environment that differs from its own in what it observes or what its
    action means (:data:`_ACTING_KEYS`): a memory or config given for an
    agent replaces its own whole, prior included, and the episodes then run
    without error but mean nothing."""
    own = own_config(policy)
    if own is None:
        return
    mine, given = own.to_dict(), config.to_dict()
    differ = [key for key in _ACTING_KEYS if mine.get(key) != given.get(key)]
    if differ:

        def shown(table: dict[str, Any]) -> str:
            return ", ".join(f"{key} = {table[key]!r}" if key in table else f"{key} unset" for key in differ)

        warnings.warn(
            f"{where}: the agent was trained with {shown(mine)}, but the environment given has "
            f"{shown(given)}, so its observations or actions mean something else there; leave "
            "memory and config out to run it in its own environment, or pass agent.config(field)",
            UserWarning,
            stacklevel=3,
        )


__all__ = ["EVAL_NOISE_SEED", "Agent", "AgentError", "Sampler"]
