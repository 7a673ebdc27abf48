"""Record a motor-babbling trace of the table-top world for the model benchmark.

    python scripts/record_trace.py --steps 50000 --seed 0 --out benchmarks/trace.npz

The trace holds the world's variables, every reading and every babbled motor command, so
``benchmarks/model_speed.py`` and ``qlap inspect --trace`` replay it without the physics.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.commands.inspect import record_trace
from qlap.params import Params


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/trace.npz"))
    args = parser.parse_args()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record_trace(args.out, args.seed, args.steps, Params())
    print(f"wrote {args.steps} steps to {args.out}")


if __name__ == "__main__":
    main()
