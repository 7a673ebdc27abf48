"""Run the world with motor babbling and print what QLAP's model learned.

Drives ``sim.World`` (or replays a trace recorded by ``app/bench/record_trace.py``) with the
motor babble of §8 for N steps, feeding a ``qlap.model.Model`` and running its
learning step every learning period (§3–5).  Prints the landmarks of every variable
and every DBN with its context, best reliability and trial count; ``--json`` for
machine-readable output.  Several seeds (``--seeds 0,1,2,3,4``) are run one after another.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
import typing
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from app.cli import CommandError, add_set_argument, parse_overrides
from qlap.protocol import REPLACED, VariableKind


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=40_000, help="babbling steps (40000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of world and babble (0)")
    parser.add_argument(
        "--seeds",
        type=str,
        default=None,
        help="comma-separated seeds, run one after another (overrides --seed)",
    )
    parser.add_argument(
        "--trace",
        type=Path,
        default=None,
        help="replay a trace .npz from app/bench/record_trace.py instead of the world",
    )
    add_set_argument(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--top", type=int, default=40, help="DBNs listed per seed in text (40)")


def babble(rng: np.random.Generator, motors: Sequence[str], params) -> Iterator[dict[str, float]]:
    """Motor babble (§8): uniform values in [−1, 1], each held 5..20 steps.

    Each motor keeps its own hold timer, as the agent's babble does (``qlap.exploration``):
    motors changed together would make every change of ``u_x`` look like a cause of
    ``u_y``'s effects.
    """
    command = dict.fromkeys(motors, 0.0)
    until = dict.fromkeys(motors, 0)
    for t in itertools.count():
        for name in sorted(motors):
            if t >= until[name]:
                command[name] = float(rng.uniform(-1.0, 1.0))
                until[name] = t + int(
                    rng.integers(params.babble_min_steps, params.babble_max_steps + 1)
                )
        yield dict(command)


def learning_step(model, t: int) -> None:
    """The model's part of the learning step, in the agent's order (§8)."""
    model.discovery.learn_dbns(t, lambda event: False)
    model.landmark_learning.learn_landmarks(t)
    model.contexts.grow_contexts(t)


def world_stream(seed: int, steps: int, params) -> Iterator[tuple[Any, Any]]:
    """Yield the world's variables, then (reading, babble) pairs from a babbling world."""
    from sim.world import World

    world = World(seed=seed)
    try:
        reading = world.reset(seed=seed)
        yield None, world.variables
        commands = babble(np.random.default_rng([seed, 1]), world.motor_names, params)
        for _ in range(steps):
            motors = next(commands)
            yield reading, motors
            reading = world.step(motors)
    finally:
        world.close()


REPLACED_COLUMN = "_replaced"
"""The trace's extra reading column: 1.0 on a new block's first reading (``sim`` REPLACED)."""


def trace_stream(path: Path, steps: int) -> Iterator[tuple[Any, Any]]:
    """The same as :func:`world_stream`, replayed from a recorded trace."""
    variables, readings, motors, motor_names = load_trace(path)
    yield None, variables
    names = [v.name for v in variables]
    if readings.shape[1] == len(names) + 1:  # the last column: the reading's "replaced" flag
        names.append(REPLACED_COLUMN)
    for i in range(min(steps, len(motors))):
        reading = dict(zip(names, readings[i].tolist(), strict=True))
        if reading.pop(REPLACED_COLUMN, 0.0) > 0.5:
            reading[REPLACED] = 1.0
        yield reading, dict(zip(motor_names, motors[i].tolist(), strict=True))


def record_trace(path: Path, seed: int, steps: int, params) -> None:
    """Record ``steps`` babbling steps of the world: variables, readings and motor commands."""
    stream = world_stream(seed, steps, params)
    _, variables = next(stream)
    names = [v.name for v in variables]
    readings, motors = [], []
    motor_names = [v.name for v in variables if v.kind == "motor"]
    for reading, command in stream:
        readings.append([reading[n] for n in names] + [reading.get(REPLACED, 0.0)])
        motors.append([command[n] for n in motor_names])
    np.savez_compressed(
        path,
        names=np.array(names),
        kinds=np.array([v.kind for v in variables]),
        lows=np.array([v.low for v in variables]),
        highs=np.array([v.high for v in variables]),
        codes=np.array([json.dumps(list(v.values)) for v in variables]),
        replaceable=np.array([bool(getattr(v, "replaceable", False)) for v in variables]),
        readings=np.array(readings),
        motors=np.array(motors),
        motor_names=np.array(motor_names),
        seed=np.array(seed),
    )


def _kind(text: str) -> VariableKind:
    if text not in ("motor", "continuous", "nominal"):
        raise CommandError(f"the trace has a variable of unknown kind {text!r}")
    return typing.cast(VariableKind, text)


def load_trace(path: Path):
    """``(variables, readings, motors, motor_names)`` of a trace from :func:`record_trace`."""
    from qlap.protocol import VariableSpec

    with np.load(path) as data:
        replaceable = (
            data["replaceable"]
            if "replaceable" in data
            else np.zeros(len(data["names"]), dtype=bool)
        )
        variables = [
            VariableSpec(
                str(n), _kind(str(k)), float(lo), float(hi), tuple(json.loads(str(c))), bool(r)
            )
            for n, k, lo, hi, c, r in zip(
                data["names"],
                data["kinds"],
                data["lows"],
                data["highs"],
                data["codes"],
                replaceable,
                strict=True,
            )
        ]
        return (variables, data["readings"], data["motors"], [str(m) for m in data["motor_names"]])


class FallWatch:
    """Where the block starts to fall: the edge variable's value at the first step ``z_f``
    drops from the table top faster than the dead-band.

    Ground truth for the last of :func:`expectations`, read from the world's readings (the model
    does not see it).  The edge is the one the block is furthest over (smallest distance).
    """

    EDGES = ("e_l", "e_r", "e_t")

    def __init__(self) -> None:
        self.previous: float | None = None
        self.falls: list[tuple[str, float]] = []

    def see(self, reading: dict) -> None:
        z = reading.get("z_f")
        if z is None:
            return
        if (
            self.previous is not None
            and self.previous >= TABLE_TOP - FALLING  # was resting: the first falling step only
            and self.previous - z > FALLING
        ):
            edge = min(self.EDGES, key=lambda name: reading[name])
            if reading[edge] < 0.0:  # over the edge: a fall, not a tilt while pushed
                self.falls.append((edge, float(reading[edge])))
        self.previous = z


TABLE_TOP = 7.0
FALLING = 0.01  # units per step: the default direction dead-band, so z_f'→− would be seen


def run_model(stream, params, watch: FallWatch | None = None) -> tuple[object, float]:
    """Feed a stream to a fresh model with a learning step every period; (model, seconds)."""
    from qlap.model import Model

    _, variables = next(stream)
    model = Model(variables, params)
    model_seconds = 0.0
    for t, (reading, motors) in enumerate(stream, start=1):
        if watch is not None:
            watch.see(reading)
        start = time.perf_counter()
        model.sense(t, reading)
        model.act(t, motors)
        if t % params.learning_period == 0:
            learning_step(model, t)
        model_seconds += time.perf_counter() - start
    return model, model_seconds


HAND = {"u_x": "h_x'", "u_y": "h_y'"}
BLOCK_DIRECTIONS = ("e_l'", "e_r'", "e_t'")
HAND_BLOCK = ("x_rl", "x_lr", "y_tb", "x_rl'", "x_lr'", "y_tb'")


def expectations(model, falls: list[tuple[str, float]]) -> dict:
    """Four things the model should learn from babbling in the real world, checked: motor →
    hand DBNs, hand–block contact landmarks, a DBN of the block's motion with a hand–block
    context, and a landmark near where the block starts to fall off an edge."""
    motor_dbns = {}
    for motor, hand in HAND.items():
        for sign, positive in (("+", True), ("−", False)):
            found = [
                d
                for d in model.dbns.values()
                if d.antecedent.variable == motor
                and str(d.consequent) == f"{hand}→{sign}"
                and (d.antecedent.low >= 0 if positive else d.antecedent.high <= 0)
                and d.sufficiently_deterministic
                and d.brel > 0.9
            ]
            motor_dbns[f"{motor}{sign}"] = max((round(d.brel, 3) for d in found), default=None)
    marks = model.landmarks()
    contact_x = [v for n in ("x_rl", "x_lr") for v in marks.get(n, []) if abs(v) <= 0.5]
    contact_y = [v for v in marks.get("y_tb", []) if -0.5 <= v <= 2.0]
    block = [
        d
        for d in model.dbns.values()
        if d.consequent.variable in BLOCK_DIRECTIONS
        and not d.consequent.is_point
        and set(d.context) & set(HAND_BLOCK)
        and d.brel > 0.5
    ]
    fall_edges: dict[str, list[float]] = {}
    for edge, value in falls:
        fall_edges.setdefault(edge, []).append(value)
    edge_marks = {}
    for edge, values in fall_edges.items():
        start = float(np.median(values))
        near = [v for v in marks.get(edge, []) if abs(v - start) <= 1.5]
        edge_marks[edge] = {
            "falls": len(values),
            "fall_start": round(start, 3),
            "landmarks_within_1.5": [round(v, 3) for v in near],
        }
    return {
        "motor_to_hand": motor_dbns,
        "motor_to_hand_holds": all(v is not None for v in motor_dbns.values()),
        "contact_x": [round(v, 3) for v in contact_x],
        "contact_y": [round(v, 3) for v in contact_y],
        "contact_holds": bool(contact_x) and bool(contact_y),
        "block_dbns": [
            f"{d!r} brel {d.brel:.3f}" for d in sorted(block, key=lambda d: -d.brel)[:5]
        ],
        "block_dbn_holds": bool(block),
        "edges": edge_marks,
        "edge_holds": any(e["landmarks_within_1.5"] for e in edge_marks.values()),
    }


def describe(
    model, seed: int, steps: int, seconds: float, falls: Sequence[tuple[str, float]] = ()
) -> dict:
    """A JSON-ready summary of what the model learned, with :func:`expectations`."""
    dbns = sorted(model.dbns.values(), key=lambda d: (-d.brel, d.id))
    return {
        "seed": seed,
        "steps": steps,
        "model_seconds": round(seconds, 3),
        "expectations": expectations(model, list(falls)),
        "landmarks": model.landmarks(),
        "dbns": [
            {
                "id": d.id,
                "antecedent": str(d.antecedent),
                "consequent": str(d.consequent),
                "context": list(d.context),
                "best_reliability": round(d.brel, 4),
                "entropy": round(d.entropy, 4),
                "sufficiently_deterministic": d.sufficiently_deterministic,
                "trials": d.total_trials,
                "created_at": d.created_at,
            }
            for d in dbns
        ],
    }


def _print_text(summary: dict, top: int) -> None:
    print(
        f"seed {summary['seed']}: {summary['steps']} steps, model {summary['model_seconds']} s, "
        f"{len(summary['dbns'])} DBNs"
    )
    for key, value in summary["expectations"].items():
        print(f"  expect {key}: {value}")
    for name, values in summary["landmarks"].items():
        print(f"  {name:6s} {', '.join(f'{v:.3g}' for v in values) or '-'}")
    for d in summary["dbns"][:top]:
        context = ", ".join(d["context"]) or "∅"
        mark = "*" if d["sufficiently_deterministic"] else " "
        print(
            f"  {mark} brel {d['best_reliability']:.3f} n {d['trials']:5d}  "
            f"⟨{context} : {d['antecedent']} ⇒ {d['consequent']}⟩"
        )


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise CommandError("--steps must be at least 1")
    params = parse_overrides(args.overrides)
    try:
        seeds = [int(s) for s in args.seeds.split(",")] if args.seeds else [args.seed]
    except ValueError:
        raise CommandError(
            f"--seeds must be integers separated by commas: {args.seeds!r}"
        ) from None
    if args.trace is not None and not args.trace.exists():
        raise CommandError(f"no trace at {args.trace}")
    summaries = []
    for seed in seeds:
        stream = (
            trace_stream(args.trace, args.steps)
            if args.trace
            else world_stream(seed, args.steps, params)
        )
        watch = FallWatch()
        model, seconds = run_model(stream, params, watch)
        summary = describe(model, seed, args.steps, seconds, watch.falls)
        summaries.append(summary)
        if not args.json:
            _print_text(summary, args.top)
    if args.json:
        print(
            json.dumps(
                summaries if len(summaries) > 1 else summaries[0],
                default=lambda x: None if isinstance(x, float) and math.isnan(x) else x,
            )
        )
    return 0
