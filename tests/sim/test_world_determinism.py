"""Same seed and motors replay bit for bit; different seeds start differently (docs/design.md)."""

from __future__ import annotations

import numpy as np

from sim.world import World


def _motors(seed: int, steps: int) -> list[tuple[float, float]]:
    """Motor babble: a random command held for 5 to 20 steps (§8)."""
    rng = np.random.default_rng(seed)
    motors: list[tuple[float, float]] = []
    while len(motors) < steps:
        motors += [tuple(rng.uniform(-1.0, 1.0, 2))] * int(rng.integers(5, 21))
    return motors[:steps]


def _run(world: World, seed: int, motors) -> list[dict[str, float]]:
    return [world.reset(seed=seed)] + [world.step(m) for m in motors]


def test_same_seed_and_motors_give_identical_observations() -> None:
    motors = _motors(0, 8000)
    with World() as first, World() as second:
        a, b = _run(first, 7, motors), _run(second, 7, motors)
        assert first.blocks_replaced == second.blocks_replaced
        assert first.blocks_replaced >= 1
    assert a == b


def test_reset_with_a_seed_replays_whatever_ran_before() -> None:
    motors = _motors(1, 400)
    with World(seed=9) as world:
        first = _run(world, 4, motors)
        for m in _motors(2, 300):
            world.step(m)
        assert _run(world, 4, motors) == first


def test_constructor_seed_decides_the_first_reset() -> None:
    with World(seed=21) as a, World(seed=21) as b, World(seed=22) as c:
        assert a.reset() == b.reset()
        assert a.block_length == b.block_length
        assert c.reset() != a.reset(seed=21)


def test_different_seeds_give_different_starts() -> None:
    starts = []
    lengths = set()
    with World() as world:
        for seed in range(5):
            reading = world.reset(seed=seed)
            starts.append((reading["h_x"], reading["h_y"], reading["e_l"], reading["e_t"]))
            lengths.add(world.block_length)
    assert len(set(starts)) == 5 and len(lengths) == 5
