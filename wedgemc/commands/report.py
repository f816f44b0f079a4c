"""``wedgemc report``: (re)build the figures and ``report/index.html`` of a study folder."""

from __future__ import annotations

import argparse
import json

from wedgemc.commands import EXIT_OK

__all__ = ["report_command"]


def report_command(args: argparse.Namespace) -> int:
    """Build the report of ``args.output_dir`` and print where it is (or its JSON object)."""
    from wedgemc.report.build import build_report

    result = build_report(args.output_dir)
    if args.json:
        print(json.dumps(result.to_dict()))
    elif not args.quiet:
        print(f"report      {result.index}")
        print(f"figures     {len(result.figures)}: " + ", ".join(p.name for p in result.figures))
        for note in result.notes:
            print(f"note        {note}")
    return EXIT_OK
