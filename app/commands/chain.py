"""Measure how reliable the DBNs on the way to qa(bang, 1) can be in this world.

QLAP reaches ``bang`` only through a chain of sufficiently deterministic DBNs (§3
restriction 1, §4: some context value with rel above 0.75): the hand moves; the hand, lined up
with the block, reaches its near side and the block moves away; the block, near the far edge,
starts to fall (or: is pushed 0.3 past the far edge, and then falls); the falling block hits the
floor.  This command babbles the world (the motor
babble of §8, as ``qlap inspect`` does) and measures each link with the best context and
landmarks a learner could find, placed by hand (contact at ``y_tb = −0.2``, ``x_rl > 0`` and
``x_lr < 0`` for "lined up", ``e_t < 1`` for "near the far edge"), counting the consequent
"while the cause persists" (§2).  A link whose reliability stays below 0.75 even so
cannot become a plan, whatever the agent learns.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass

import numpy as np

from app.cli import CommandError

Readings = Mapping[str, np.ndarray]
PAST_EDGE = -0.3
"""A landmark on ``e_t``: the block's far side 0.3 past the edge (its centre, 0.5 in, not yet
over it). The other way to the fall: push the block past it, then it falls."""
_PAST = "−0.3"


@dataclass(frozen=True)
class Link:
    """One DBN of the chain, measured: antecedent, context and how often the consequent
    followed (``n`` antecedent occurrences in the context, ``successes`` of them)."""

    name: str
    dbn: str
    context: str
    n: int
    successes: int

    @property
    def reliability(self) -> float:
        """``(successes + 1) / (n + 2)``, the DBN's rel (§4)."""
        return (self.successes + 1) / (self.n + 2)


def directions(x: np.ndarray, deadband: float) -> np.ndarray:
    """Direction of change per row (§1): −1, 0 or +1; the first row is 0."""
    change = np.diff(x, prepend=x[:1])
    return np.where(np.abs(change) <= deadband, 0, np.sign(change)).astype(int)


def onsets(value_holds: np.ndarray) -> np.ndarray:
    """Rows at which a value starts to hold (the event ``A→a``, §2)."""
    before = np.concatenate([[True], value_holds[:-1]])
    return np.flatnonzero(value_holds & ~before)


def followed(
    starts: np.ndarray,
    holds: np.ndarray,
    consequent: np.ndarray,
    soon: int,
    max_wait: int,
    first: int = 1,
) -> np.ndarray:
    """Per antecedent row ``t``: whether a consequent row lies in ``[t + first, e + soon]``,
    ``e`` the last row of the run of ``holds`` from ``t`` (at most ``max_wait`` rows on)."""
    hits = np.flatnonzero(consequent)
    # the end of each run of ``holds``: for each row, the last row of its run
    n = len(holds)
    run_end = np.arange(n)
    for i in range(n - 2, -1, -1):
        if holds[i] and holds[i + 1]:
            run_end[i] = run_end[i + 1]
    found = np.zeros(len(starts), dtype=bool)
    for i, t in enumerate(starts):
        end = min(int(run_end[t]) if holds[t] else t, t + max_wait) + soon
        j = np.searchsorted(hits, t + first)
        found[i] = j < len(hits) and hits[j] <= end
    return found


def chain_links(readings: Readings, deadband: Callable[[str], float], soon: int, max_wait: int):
    """The chain's links (pushing towards the far edge; falling over any edge), each with its
    best hand-placed context."""
    d = {
        name: directions(readings[name], deadband(name + "'"))
        for name in ("h_y", "e_t", "e_l", "e_r", "z_f")
    }
    y_tb, x_rl, x_lr, e_t = (readings[n] for n in ("y_tb", "x_rl", "x_lr", "e_t"))
    past = e_t < PAST_EDGE
    before_past = np.concatenate([[False], ((e_t > PAST_EDGE) & (e_t < 0.6))[:-1]])
    lined_up = np.concatenate([[False], (x_rl > 0)[:-1] & (x_lr < 0)[:-1]])
    near = {e: np.concatenate([[False], (readings[e] < 1.0)[:-1]]) for e in ("e_t", "e_l", "e_r")}
    behind = np.concatenate([[False], ((y_tb > -1.0) & (y_tb < -0.2))[:-1]])
    block_away = onsets(d["e_t"] == -1)
    falling = onsets(d["z_f"] == -1)
    bang = onsets(readings["bang"] > 0.5)

    def link(name, dbn, context, holds, mask, consequent, first=1):
        starts = onsets(holds)
        starts = starts[mask[starts]]
        hits = followed(starts, holds, _rows(consequent, len(holds)), soon, max_wait, first)
        return Link(name, dbn, context, int(len(starts)), int(hits.sum()))

    everywhere = np.ones(len(y_tb), dtype=bool)
    return [
        link(
            "hand moves",
            "u_y→(0, +∞) ⇒ h_y'→+",
            "∅",
            readings["u_y"] > 0,
            everywhere,
            onsets(d["h_y"] == 1),
            first=0,
        ),
        link(
            "hand reaches block",
            "y_tb→[−0.2, +∞) ⇒ e_t'→−",
            "x_rl > 0, x_lr < 0",
            y_tb >= -0.2,
            lined_up,
            block_away,
        ),
        link(
            "hand pushes block",
            "h_y'→+ ⇒ e_t'→−",
            "−1 < y_tb < −0.2, x_rl > 0, x_lr < 0",
            d["h_y"] == 1,
            lined_up & behind,
            block_away,
        ),
        *(
            link(
                f"block goes over the {side} edge",
                f"{edge}'→− ⇒ z_f'→−",
                f"{edge} < 1",
                d[edge] == -1,
                near[edge],
                falling,
            )
            for side, edge in (("far", "e_t"), ("left", "e_l"), ("right", "e_r"))
        ),
        link(
            "block pushed past the far edge",
            f"e_t'→− ⇒ e_t→(−∞, {_PAST})",
            f"{_PAST} < e_t < 0.6",
            d["e_t"] == -1,
            before_past,
            onsets(past),
        ),
        link(
            "block past the far edge falls",
            f"e_t→(−∞, {_PAST}) ⇒ z_f'→−",
            "∅",
            past,
            everywhere,
            falling,
        ),
        link("block hits the floor", "z_f'→− ⇒ bang→1", "∅", d["z_f"] == -1, everywhere, bang),
    ]


def _rows(onset_rows: np.ndarray, n: int) -> np.ndarray:
    mask = np.zeros(n, dtype=bool)
    mask[onset_rows] = True
    return mask


def babbled_readings(seed: int, steps: int, params) -> tuple[dict[str, np.ndarray], int]:
    """``steps`` of motor babble in the world: every variable's readings, and the falls."""
    from app.commands.inspect import world_stream

    stream = world_stream(seed, steps, params)
    _, variables = next(stream)
    names = [v.name for v in variables]
    rows = []
    for reading, _motors in stream:
        rows.append([reading[n] for n in names])
    array = np.array(rows, dtype=float)
    readings = {n: array[:, i] for i, n in enumerate(names)}
    falls = int(onsets(readings["bang"] > 0.5).size)
    return readings, falls


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=40_000, help="babbling steps (40000)")
    parser.add_argument(
        "--seeds", type=str, default="0", help="comma-separated seeds (0); one run each"
    )
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    from qlap.params import Params

    if args.steps < 100:
        raise CommandError("--steps must be at least 100")
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        raise CommandError(
            f"--seeds must be integers separated by commas: {args.seeds!r}"
        ) from None
    params = Params()
    threshold = params.deterministic_reliability
    results = []
    for seed in seeds:
        readings, falls = babbled_readings(seed, args.steps, params)
        links = chain_links(readings, params.deadband, params.soon_window, params.max_wait)
        results.append({"seed": seed, "steps": args.steps, "falls": falls, "links": links})
    if args.json:
        print(
            json.dumps(
                [
                    {
                        **r,
                        "links": [{**asdict(x), "reliability": x.reliability} for x in r["links"]],
                    }
                    for r in results
                ],
                ensure_ascii=False,
            )
        )
        return 0
    for r in results:
        print(f"seed {r['seed']}: {r['steps']} babbling steps, {r['falls']} falls")
        print(f"  {'link':30s} {'DBN':28s} {'context':38s} {'n':>5s} {'rel':>5s}")
        for x in r["links"]:
            mark = "yes" if x.reliability > threshold else "NO"
            print(
                f"  {x.name:30s} {x.dbn:28s} {x.context:38s} {x.n:5d} {x.reliability:5.2f} {mark}"
            )
    print(
        f"(a DBN is sufficiently deterministic when rel > {threshold}: 'NO' links cannot "
        "become plans)"
    )
    return 0
