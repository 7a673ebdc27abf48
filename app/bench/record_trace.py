"""Record a motor-babbling trace of the table-top world for the model benchmark.

    qlap bench trace --steps 50000 --seed 0 --out out/trace.npz

The trace holds the world's variables, every reading and every babbled motor command, so
``app/bench/model.py`` and ``qlap inspect --trace`` replay it without the physics.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.commands.inspect import record_trace
from qlap.params import Params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/trace.npz"))
    args = parser.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record_trace(args.out, args.seed, args.steps, Params())
    print(f"wrote {args.steps} steps to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
