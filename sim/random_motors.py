"""Random motor commands for driving the world without an agent (a motor babble, §8).

Each command ``(u_x, u_y)`` is drawn uniformly from [−1, 1]² and held for a number of steps
drawn uniformly from ``hold_steps`` (5..20, as the agent's ``babble_min_steps`` and
``babble_max_steps``): held commands push the block about, as the agent's early babbling does.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

DEFAULT_HOLD_STEPS = (5, 20)


def random_motors(
    rng: np.random.Generator, hold_steps: tuple[int, int] = DEFAULT_HOLD_STEPS
) -> Iterator[tuple[float, float]]:
    """An endless stream of held random commands from ``rng``."""
    low, high = hold_steps
    if not 1 <= low <= high:
        raise ValueError(f"hold_steps must satisfy 1 <= low <= high; got {hold_steps}")
    while True:
        u_x, u_y = rng.uniform(-1.0, 1.0, 2)
        command = (float(u_x), float(u_y))
        for _ in range(int(rng.integers(low, high + 1))):
            yield command
