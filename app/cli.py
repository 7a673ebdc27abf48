"""The ``qlap`` console script: one subcommand per module in :mod:`app.commands`.

Each command module has a docstring (its help), ``add_arguments(parser)`` and
``run(args) -> int``.  Heavy imports belong inside ``run`` so ``qlap --help`` stays fast.
A command raises :class:`CommandError` for bad input; it is printed as one line naming the
problem, with exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from qlap.params import Params

COMMANDS = (
    "world",
    "inspect",
    "chain",
    "run",
    "probe",
    "pairs",
    "ladder",
    "practice",
    "serve",
    "experiment",
    "report",
    "export",
    "bench",
)


class CommandError(Exception):
    """Bad input to a command: printed as ``qlap <command>: error: <message>``."""


def load_settings(db: str | None = None):
    """The app's settings from the environment, with ``--db`` moving the log (and checkpoints)
    when given; a bad environment variable is a :class:`CommandError`."""
    from app.settings import Settings, SettingsError

    try:
        settings = Settings.from_env()
    except SettingsError as error:
        raise CommandError(str(error)) from None
    return settings.with_db(db) if db else settings


def load_agent_checkpoint(path):
    """``(agent, checkpoint path)`` from an agent checkpoint (``step-<t>``, with or without
    ``.json``) or a folder of them (the latest); a missing or unreadable one is a
    :class:`CommandError`."""
    from pathlib import Path

    from qlap.agent import Agent
    from qlap.checkpoint import CheckpointError, latest_checkpoint

    path = Path(path)
    if path.is_dir():
        latest = latest_checkpoint(path)
        if latest is None:
            raise CommandError(f"no checkpoint (step-<N>.json and .npz) in {path}")
        path = latest
    try:
        return Agent.load(path), path
    except CheckpointError as error:
        raise CommandError(str(error)) from None
    except (OSError, ValueError, KeyError) as error:
        raise CommandError(f"cannot read the checkpoint {path}: {error}") from None


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    """``--set NAME=VALUE`` (repeatable): a ``qlap.params.Params`` field for this command."""
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a Params field within its range (docs/parameters.md), e.g. "
        "--set rest_ends_wait=false (repeatable)",
    )


def add_episode_end_argument(parser: argparse.ArgumentParser) -> None:
    """``--episode-end {task,moved}``: when an evaluation episode ends besides on success and
    after its steps (:attr:`app.runs.loop.RunConfig.episode_end`)."""
    from app.runs.loop import EPISODE_ENDS

    parser.add_argument(
        "--episode-end",
        choices=EPISODE_ENDS,
        default="task",
        help="evaluation episodes end on success or after their steps (task, the default), or "
        "also once the block was moved and came to rest on the table (moved: the paper's "
        "'300 timesteps or until the block was moved', one stroke per episode)",
    )


def parse_overrides(overrides: Sequence[str], base: Params | None = None) -> Params:
    """``Params`` with the ``NAME=VALUE`` overrides applied (values in JSON; text fields may
    be bare: ``action_choice=iac``); a bad name or value is a :class:`CommandError`."""
    import json

    from qlap.params import Params

    params = Params() if base is None else base
    values: dict = {}
    for item in overrides:
        name, sep, text = item.partition("=")
        if not sep:
            raise CommandError(f"--set takes NAME=VALUE, not {item!r}")
        try:
            values[name] = json.loads(text)
        except ValueError:
            values[name] = text  # bare text: right for a text field, refused for the others
    try:
        return params.with_overrides(values)
    except ValueError as error:
        raise CommandError(str(error)) from None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qlap", description="QLAP: watch a developing agent learn, live."
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f"app.commands.{name}")
        doc = (module.__doc__ or "").strip()
        sub = subparsers.add_parser(
            name,
            help=doc.splitlines()[0] if doc else None,
            description=doc,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(sub)
        sub.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except CommandError as error:
        print(f"qlap {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"qlap {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
