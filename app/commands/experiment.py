"""Run the paper's experiment: transfer vs non-transfer, N agents each (§9).

Each agent runs in its own worker process (or on Ray with --backend ray), logs into the study in
the SQLite log, and checkpoints every --checkpoint-every steps.  Running the same command again
(same --name, or --resume ID) resumes every unfinished agent from its last checkpoint, so a
study survives being killed:  nohup qlap experiment --agents 6 > study.log 2>&1 &
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time

from app.cli import (
    CommandError,
    add_episode_end_argument,
    add_set_argument,
    load_settings,
    parse_overrides,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options (defaults are the paper's)."""
    parser.add_argument("--agents", type=int, default=20, help="agents per condition (20)")
    parser.add_argument("--steps", type=int, default=150_000, help="steps per phase (150000)")
    parser.add_argument(
        "--conditions",
        default="transfer,non-transfer",
        help="comma-separated, from transfer,non-transfer",
    )
    parser.add_argument(
        "--evaluate-every", type=int, default=10_000, help="steps between evaluations (10000)"
    )
    parser.add_argument("--episodes", type=int, default=100, help="episodes per evaluation (100)")
    add_episode_end_argument(parser)
    parser.add_argument("--seed", type=int, default=0, help="the study's seed (0)")
    add_set_argument(parser)
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=10_000,
        help="steps between agent checkpoints (10000)",
    )
    parser.add_argument(
        "--keep-checkpoints",
        type=int,
        default=1,
        help="agent checkpoints kept per run (1: the newest, all a resume "
        "needs; 0: all, about 60 MB each late in a run)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="agents run at once (the number of cores)",
    )
    parser.add_argument(
        "--backend",
        choices=("process", "ray"),
        default="process",
        help="local worker processes (default) or a Ray cluster",
    )
    parser.add_argument(
        "--ray-address", default=None, help="Ray cluster to join (default: start a local Ray)"
    )
    parser.add_argument(
        "--checkpoints",
        default=None,
        metavar="STORE",
        help="where agents keep their checkpoints: a folder every node sees, or a URL "
        "(s3://bucket/path, gs://..., through fsspec); default <data>/checkpoints/<db name>; "
        "a study keeps the store it was first run with",
    )
    parser.add_argument(
        "--name",
        default=None,
        help="the study's name (default from its size and seed); "
        "an existing study of this name with the same config is resumed",
    )
    parser.add_argument(
        "--resume",
        default=None,
        metavar="STUDY",
        help="resume the study with this id or name, with its own config",
    )
    parser.add_argument("--db", default=None, help="the SQLite log (default $QLAP_DB)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--json", action="store_true", help="print the outcome as JSON")


def run(args: argparse.Namespace) -> int:
    """Open (or find) the study, run it with progress bars, print where its report comes from."""
    from app.studies import experiment

    settings = load_settings(args.db)
    if args.workers < 1:
        raise CommandError("--workers must be at least 1")
    if args.keep_checkpoints < 0:
        raise CommandError("--keep-checkpoints must be at least 0")
    record = _open(args, settings)
    config = experiment.StudyConfig.from_dict(record.config)
    signal.signal(signal.SIGTERM, _interrupt)
    bars = None if args.no_progress else ProgressBars(settings.db_path, record.id, config)
    started = time.time()
    try:
        outcomes = experiment.run_study(
            record,
            settings,
            args.workers,
            args.backend,
            on_poll=bars.update if bars else (lambda: None),
            ray_address=args.ray_address,
            keep_checkpoints=args.keep_checkpoints,
            store=args.checkpoints,
        )
    except experiment.StudyError as error:
        raise CommandError(str(error)) from None
    finally:
        if bars:
            bars.close()
    _print(args, record, outcomes, time.time() - started)
    return 0 if all(o["status"] == "finished" for o in outcomes) else 1


def _open(args: argparse.Namespace, settings):
    from app.studies import experiment, study

    try:
        if args.resume is not None:
            return study.find_study(settings.db_path, args.resume)
        config = experiment.StudyConfig(
            agents=args.agents,
            steps=args.steps,
            conditions=tuple(c.strip() for c in args.conditions.split(",") if c.strip()),
            evaluate_every=args.evaluate_every,
            episodes=args.episodes,
            seed=args.seed,
            checkpoint_every=args.checkpoint_every,
            params=parse_overrides(args.overrides),
            episode_end=args.episode_end,
        )
        _check_memory(config, settings)
        return experiment.open_study(settings.db_path, config, args.name)
    except (experiment.StudyError, study.StudyNotFound) as error:
        raise CommandError(str(error)) from None


def _check_memory(config, settings) -> None:
    """Each agent must fit the memory budget of a run (``QLAP_RUN_MEMORY``), as through the
    API: a :class:`CommandError` naming the field otherwise."""
    from app.runs.memory import MemoryBudgetExceeded, check_budget
    from app.studies.study import run_config

    for condition in config.conditions:
        try:
            check_budget(run_config(config, condition, 0), settings.memory_budget)
        except MemoryBudgetExceeded as error:
            raise CommandError(str(error)) from None


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _print(args, record, outcomes: list[dict], seconds: float) -> None:
    if args.json:
        print(
            json.dumps(
                {"study_id": record.id, "name": record.name, "seconds": seconds, "runs": outcomes},
                indent=2,
            )
        )
        return
    counts = {s: sum(o["status"] == s for o in outcomes) for s in ("finished", "failed")}
    failed = (
        f", {counts['failed']} failed (their errors: GET /api/runs?study_id={record.id})"
        if counts["failed"]
        else ""
    )
    where = f" --db {args.db}" if args.db else ""
    print(
        f"study {record.id} ({record.name}): {counts['finished']}/{len(outcomes)} agents "
        f"finished{failed} in {seconds:.0f} s; report: qlap report {record.id}{where}"
    )


class ProgressBars:
    """One tqdm bar per condition, in agent steps (rate, ETA), read from the log (works for any
    backend); none when stderr is no terminal (a study's log file)."""

    def __init__(self, db_path, study_id: int, config) -> None:
        from tqdm import tqdm

        self.db_path, self.study_id = db_path, study_id
        interactive = sys.stderr.isatty()
        self.bars = {
            c: tqdm(
                total=config.agents * config.steps * (2 if c == "transfer" else 1),
                desc=f"{c:>12}",
                unit="step",
                unit_scale=True,
                position=i,
                leave=True,
                file=sys.stderr,
                disable=not interactive,
            )
            for i, c in enumerate(config.conditions)
        }

    def update(self) -> None:
        """Move each bar to the sum of its condition's logged steps."""
        from app import db

        conn = db.connect(self.db_path, readonly=True)
        try:
            rows = conn.query(
                "select condition, sum(step) as steps from runs "
                "where study_id = ? group by condition",
                [self.study_id],
            )
            for row in rows:
                bar = self.bars.get(row["condition"])
                if bar is not None:
                    bar.update(int(row["steps"] or 0) - bar.n)
        finally:
            conn.close()

    def close(self) -> None:
        """Close every bar."""
        for bar in self.bars.values():
            bar.close()
