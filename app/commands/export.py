"""Export a finished run's recorded scene as a viser recording (docs/dashboard.md, *Export*).

    qlap export 5 --viser                    # writes run-5.viser here
    qlap export 5 --viser --out a.viser --every 20

viser's client plays the file: serve it and open ``/viser/?playbackPath=URL`` (``qlap serve``
serves viser's client at ``/viser/``; the dashboard's download link is the same file).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from app.cli import CommandError, load_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    parser.add_argument("run", metavar="RUN", type=int, help="the run's id")
    parser.add_argument(
        "--viser", action="store_true", required=True, help="as a .viser recording (the format)"
    )
    parser.add_argument("--out", default=None, help="the file (default run-RUN.viser)")
    parser.add_argument(
        "--every", type=int, default=None, help="steps between frames (default 10: real time)"
    )
    parser.add_argument("--db", default=None, help="the SQLite log (default $QLAP_DB)")


def run(args: argparse.Namespace) -> int:
    """Write the recording; print where and how large."""
    from app import db as runlog
    from app.schema import ACTIVE_STATUSES
    from app.view.export import DEFAULT_EVERY, NothingRecorded, export_viser

    settings = load_settings(args.db)
    every = DEFAULT_EVERY if args.every is None else args.every
    if every < 1:
        raise CommandError("--every must be at least 1")
    if not settings.db_path.exists():
        raise CommandError(f"no run log at {settings.db_path}")
    database = runlog.connect(settings.db_path, readonly=True)
    try:
        row = runlog.get_run(database, args.run)
    except runlog.RunNotFound as error:
        raise CommandError(str(error)) from None
    finally:
        database.close()
    if row["status"] in ACTIVE_STATUSES:
        raise CommandError(f"run {args.run} is still going: export it once it has ended")
    try:
        data = export_viser(settings.db_path, args.run, every)
    except NothingRecorded as error:
        raise CommandError(str(error)) from None
    out = Path(args.out) if args.out else Path(f"run-{args.run}.viser")
    out.write_bytes(data)
    print(f"wrote {out} ({len(data):,} bytes, a frame every {every} steps)")
    return 0
