"""``mjbench report RUN_COMPARE_SUITE_OR_TUNE_DIR [--out FILE.html]``: one self-contained HTML page
(:mod:`mjbench.io.html_report`). Also runs alone: ``python -m mjbench.io.report_cli DIR``."""

from __future__ import annotations

import argparse
import sys
import time

from mjbench.errors import MjbenchInputError

EXIT_BAD_INPUT = 2


def register_report_command(subparsers) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "report",
        help="write one self-contained HTML page of a run, compare, suite or tune folder (DIR/report.html)",
        description="Write one HTML file that needs nothing else to be viewed (no network): the metrics "
        "table(s), every figure, the events, the scenario and the clip if there is one; for a suite "
        "the leaderboard, sortable by clicking a header, and its rank rule; for a tune folder the tuned settings, "
        "the trials and the history (docs/report.md). compare, suite and tune write it by themselves.",
    )
    parser.add_argument("folder", metavar="RUN_COMPARE_SUITE_OR_TUNE_DIR",
                        help="a folder written by mjbench run (or replay), compare, suite or tune")
    parser.add_argument("--out", metavar="FILE.html", help="the page to write (default DIR/report.html)")
    parser.set_defaults(handler=command_report)
    return parser


def report_line(path, page, seconds: float) -> str:
    from mjbench.io.html_report import plural

    clip = ""
    if page.clip is not None:
        clip = ", the clip embedded" if page.clip_embedded else ", the clip linked (too big to embed)"
    return (f"wrote {path}: {page.kind} report, {path.stat().st_size / 1e6:.2f} MB, "
            f"{plural(len(page.figures), 'figure')}{clip}, in {seconds:.2f} s")


def write_report_and_say(folder, out=None) -> str:
    """Write FOLDER's page (:func:`mjbench.io.html_report.write_report`) and return the line
    that says so (what ``compare`` and ``suite`` print after their results)."""
    from mjbench.io.html_report import write_report_page

    start = time.perf_counter()
    path, page = write_report_page(folder, out)
    return report_line(path, page, time.perf_counter() - start)


def command_report(args: argparse.Namespace) -> int:
    print(write_report_and_say(args.folder, args.out))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command alone (what ``mjbench report`` does): exit 2 and one line for bad input."""
    parser = argparse.ArgumentParser(prog="mjbench")
    register_report_command(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    args = parser.parse_args(["report", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.handler(args)
    except MjbenchInputError as error:
        print(f"mjbench report: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
