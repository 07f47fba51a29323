"""Type stubs of the Rust extension ``underwater_nav._core`` (``src/*.rs``).

What type checkers (mypy, pyright) and IDEs read for the compiled module;
``tests/test_typing.py`` checks them against the built module with
``mypy.stubtest``, and the package against them with ``mypy --strict``.
Observations are ``float64`` arrays, or ``float32`` where the env was made
with ``float32=True``.
"""

from typing import Any, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Agent",
    "AgentError",
    "BatchEnv",
    "ConfigError",
    "DisturbanceError",
    "EVAL_NOISE_SEED",
    "EnvConfig",
    "MAX_BUDGET",
    "MAX_ENVS",
    "MAX_HISTORY",
    "MAX_INPUT_BYTES",
    "MAX_STRENGTH",
    "NavEnv",
    "PAPER_DISTURBANCES",
    "STEP_REWARD",
    "Sampler",
    "_agent_from_json",
    "_env_config_from_json",
    "angle_push",
    "angle_pushes",
    "baseline_action",
    "baseline_actions",
    "compensator_action",
    "intercept_action",
    "intercept_path_action",
    "intercept_swirl_action",
    "intercept_swirl_turning_action",
    "nature_push",
    "nature_pushes",
    "persistent_pushes",
    "read_input",
]

EVAL_NOISE_SEED: int
MAX_BUDGET: float
MAX_ENVS: int
MAX_HISTORY: int
MAX_INPUT_BYTES: int
MAX_STRENGTH: float
PAPER_DISTURBANCES: list[str]
STEP_REWARD: float

class ConfigError(ValueError):
    """A refused environment config, with the Rust error's message."""

class DisturbanceError(ConfigError):
    """A refused disturbance field, with the Rust error's message."""

class AgentError(ValueError):
    """A trained agent that could not be read, or an action refused."""

@final
class EnvConfig:
    """A validated environment config (Rust ``dynamics::EnvConfig``)."""

    def __new__(
        cls,
        disturbance: Any = None,
        memory: Any = None,
        config: dict[str, Any] | None = None,
    ) -> EnvConfig: ...
    def under(self, disturbance: Any) -> EnvConfig: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def memory(self) -> str: ...
    @property
    def max_episode_steps(self) -> int: ...
    @property
    def goal_radius(self) -> float: ...
    @property
    def start_position_bound(self) -> float: ...
    @property
    def start_velocity_bound(self) -> float: ...
    @property
    def label(self) -> str: ...
    @property
    def step_reward(self) -> float: ...
    @property
    def randomized(self) -> bool: ...
    def disturbance_at(self, x: float, y: float) -> tuple[float, float]: ...
    def sample_starts(self, seed: int, count: int) -> NDArray[np.float64]: ...
    def to_toml(self, table: str | None = None) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def __copy__(self) -> EnvConfig: ...
    def __deepcopy__(self, _memo: Any) -> EnvConfig: ...
    def __reduce__(self) -> tuple[Any, tuple[str, str]]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...

@final
class NavEnv:
    """One environment (Rust ``dynamics::NavEnv``)."""

    def __new__(cls, config: EnvConfig, seed: int, stream: int = 0, float32: bool = False) -> NavEnv: ...
    def reset(self, seed: int | None = None) -> NDArray[Any]: ...
    def reseed(self, seed: int) -> None: ...
    def reset_to(self, start: tuple[float, float, float, float] | ArrayLike, seed: int | None = None) -> NDArray[Any]: ...
    def step(
        self,
        action: ArrayLike,
        push: ArrayLike | None = None,
        disturbance: ArrayLike | None = None,
    ) -> tuple[NDArray[Any], float, bool, bool]: ...
    @property
    def state(self) -> tuple[float, float, float, float]: ...
    @property
    def steps(self) -> int: ...
    def disturbance_at(self, x: float, y: float) -> tuple[float, float]: ...

@final
class BatchEnv:
    """A batch of environments stepped in one call (Rust ``dynamics::BatchEnv``)."""

    def __new__(cls, config: EnvConfig, n_envs: int, seed: int, float32: bool = False) -> BatchEnv: ...
    def reset(self, seed: int | None = None) -> NDArray[Any]: ...
    def reset_to(self, starts: ArrayLike, seed: int | None = None) -> NDArray[Any]: ...
    def step(
        self,
        actions: ArrayLike,
        pushes: ArrayLike | None = None,
        disturbances: ArrayLike | None = None,
    ) -> tuple[
        NDArray[Any],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        NDArray[Any] | None,
        NDArray[np.bool_] | None,
    ]: ...
    def observations(self) -> NDArray[Any]: ...
    @property
    def n_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    def episode_lengths(self) -> NDArray[np.uint32]: ...
    def episodes_finished(self) -> NDArray[np.uint64]: ...
    def steps(self) -> NDArray[np.uint32]: ...

@final
class Agent:
    """A trained agent read from a file (Rust ``ppo::ActorCritic`` and its env)."""

    def __new__(cls, path: str) -> Agent: ...
    def __reduce__(self) -> tuple[Any, tuple[str, str, str]]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def env_config(self) -> EnvConfig: ...
    @property
    def log_std(self) -> list[float]: ...
    def parameters(self) -> dict[str, NDArray[np.float32]]: ...
    def act(self, observations: ArrayLike) -> NDArray[Any]: ...
    def __call__(self, observations: ArrayLike) -> NDArray[Any]: ...

@final
class Sampler:
    """An agent's sampled actions, from its own seeded noise."""

    def __new__(cls, agent: Any, seed: Any = None) -> Sampler: ...
    def act(self, observations: ArrayLike) -> NDArray[Any]: ...
    def __call__(self, observations: ArrayLike) -> NDArray[Any]: ...
    @property
    def agent(self) -> Agent: ...

def baseline_action(x: float, y: float) -> tuple[float, float]: ...
def baseline_actions(observations: ArrayLike) -> NDArray[np.float64]: ...
def compensator_action(observation: list[float], friction: float = 0.5) -> tuple[float, float]: ...
def intercept_action(
    observation: list[float],
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: Any = None,
) -> tuple[float, float]: ...
def intercept_path_action(
    observation: list[float],
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: Any = None,
) -> tuple[float, float]: ...
def intercept_swirl_action(
    observation: list[float],
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: Any = None,
) -> tuple[float, float]: ...
def intercept_swirl_turning_action(
    observation: list[float],
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: Any = None,
) -> tuple[float, float]: ...
def nature_push(action: ArrayLike, budget: float = ...) -> tuple[float, float]: ...
def nature_pushes(actions: ArrayLike, budget: float = ...) -> NDArray[np.float64]: ...
def angle_push(angle: float, x: float, y: float, budget: float = ...) -> tuple[float, float]: ...
def angle_pushes(angles: ArrayLike, observations: ArrayLike, budget: float = ...) -> NDArray[np.float64]: ...
def persistent_pushes(
    last: ArrayLike, pushes: ArrayLike, first: ArrayLike, persistence: float
) -> NDArray[np.float64]: ...
def read_input(path: str | bytes | Any) -> bytes: ...
def _env_config_from_json(json: str, label: str) -> EnvConfig: ...
def _agent_from_json(agent: str, env: str, path: str) -> Agent: ...
