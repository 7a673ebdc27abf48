"""Write a study's report: Figs. 3-6 (plotly HTML, and PNG where Chromium is present), the
per-agent CSV and the summary table in Markdown (§9).

    qlap report STUDY            # STUDY: the study's id or name; files go to data/reports/<name>/
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.cli import CommandError, load_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options."""
    parser.add_argument("study", metavar="STUDY", help="the study's id or name")
    parser.add_argument(
        "--out",
        default=None,
        help="folder for the files (default: reports/<name> in the data folder)",
    )
    parser.add_argument("--db", default=None, help="the SQLite log (default $QLAP_DB)")
    parser.add_argument("--no-png", action="store_true", help="HTML figures only")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    """Read the study from the log, write the files, print the summary table."""
    from app.studies import report, study

    settings = load_settings(args.db)
    db_path = settings.db_path
    try:
        record = study.find_study(db_path, args.study)
        data = study.study_data(db_path, record)
        summary = report.study_summary(record, data)
        out = Path(args.out) if args.out else settings.data_dir / "reports" / record.name
        written = report.write_report(summary, data, out, png=False if args.no_png else None)
    except (study.StudyNotFound, report.ReportError) as error:
        raise CommandError(str(error)) from None
    if args.json:
        print(json.dumps({"files": [str(p) for p in written], **summary}, indent=2))
        return 0
    print((out / "summary.md").read_text())
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
