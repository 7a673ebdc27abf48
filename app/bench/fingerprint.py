"""The agent's behaviour in one line: DBNs, plans, actions, a hash of the motor commands.

For checking that a refactor changes nothing: ``qlap bench fingerprint --seed 3 --steps 40000``.
"""

from __future__ import annotations

import argparse
import hashlib
import json

import numpy as np

from qlap.agent import Agent
from qlap.params import Params
from sim.world import World


def fingerprint(seed: int, steps: int) -> dict:
    world = World(seed=seed)
    reading = world.reset(seed=seed)
    agent = Agent(world.variables, Params(), seed=seed)
    digest = hashlib.sha256()
    for _ in range(steps):
        command = agent.step(reading)
        digest.update(np.asarray([command[k] for k in sorted(command)], dtype=np.float64).tobytes())
        reading = world.step(command)
    structure = agent.structure()
    return {
        "seed": seed,
        "steps": steps,
        "dbns": len(structure["dbns"]),
        "plans": len(structure["plans"]),
        "actions": len(structure["actions"]),
        "motor_hash": digest.hexdigest()[:16],
        "structure_hash": hashlib.sha256(
            json.dumps(structure, sort_keys=True).encode()
        ).hexdigest()[:16],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--steps", type=int, default=40_000)
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps must be at least 1, not {args.steps}")
    print(json.dumps(fingerprint(args.seed, args.steps)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
