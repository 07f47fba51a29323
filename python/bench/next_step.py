"""The vector env's step under next-step autoreset against same-step, in
alternating runs (medians of 3): `python python/bench/next_step.py` with the
package installed, from outside `python/`. The README's autoreset section
quotes it."""

from __future__ import annotations

import time

import numpy as np

from underwater_nav import UnderwaterNavVectorEnv


def per_step(n: int, mode: str, limit: int, steps: int) -> float:
    """Seconds a step of `n` environments heading along +x under the swirl
    (every episode runs to the time limit `limit`), after 20 warm-up steps."""
    envs = UnderwaterNavVectorEnv(n, "swirl", config={"max_episode_steps": limit}, autoreset_mode=mode)
    envs.reset(seed=0)
    actions = np.zeros((n, 2), dtype=np.float32)
    actions[:, 0] = 1.0
    for _ in range(20):
        envs.step(actions)
    start = time.perf_counter()
    for _ in range(steps):
        envs.step(actions)
    return (time.perf_counter() - start) / steps


def main() -> None:
    for n, limit, steps in ((16, 101, 20000), (10000, 101, 400), (10000, 3, 400)):
        times: dict[str, list[float]] = {"SameStep": [], "NextStep": []}
        for _ in range(3):
            for mode in times:
                times[mode].append(per_step(n, mode, limit, steps))
        same, following = (sorted(times[mode])[1] * 1e6 for mode in ("SameStep", "NextStep"))
        print(f"N={n} limit={limit}: same-step {same:.1f} us, next-step {following:.1f} us (medians of 3 alternating)")


if __name__ == "__main__":
    main()
