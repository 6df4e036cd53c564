"""``trustcbf-highway report`` and ``verdict``: the report and verdicts of run folders."""

from __future__ import annotations

import argparse

from trustcbf_highway.errors import (
    BenchmarkError,
)


def _cmd_report(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.reports import load_and_report

    if not args.dir.is_dir():
        raise BenchmarkError(f"no such directory: {str(args.dir)!r}")
    if args.tables:
        from trustcbf_highway.analysis.headline import write_headline_tables

        path = write_headline_tables(args.dir)
        print(path.read_text().rstrip())
        print(f"\ntables: {path}")
        return 0
    path = load_and_report(args.dir, title=args.title, plots=not args.no_plots)
    print(f"report: {path}")
    return 0


def _cmd_verdict(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.verdict import check_against, verdict_markdown, write_verdict

    check_against(args.against)
    for d in args.dirs:
        if not d.is_dir():
            raise BenchmarkError(f"no such directory: {str(d)!r}")
    table, md_path, csv_path = write_verdict(args.dirs, args.against, args.out)
    print("\n".join(verdict_markdown(table)).rstrip())
    print(f"\nverdict: {md_path}\nrows: {csv_path}")
    return 0
