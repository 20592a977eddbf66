"""The ``semstruct`` command line.

    semstruct run <chapter> [--profile P] [--root DIR]   execute one chapter notebook
    semstruct run all [--profile P]                      every chapter, then the report
    semstruct report [--root DIR]                        render reports/README.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from semstruct.chapters import CHAPTERS
from semstruct.config import PROFILES, ParamsError


def _cmd_run(args: argparse.Namespace) -> int:
    from semstruct.report.readme import write_readme
    from semstruct.run import ChapterFailed, run_chapter

    chapters = list(CHAPTERS) if args.chapter == "all" else [args.chapter]
    for chapter in chapters:
        try:
            result = run_chapter(chapter, root=args.root, profile=args.profile, params_file=args.params)
        except (ParamsError, FileNotFoundError) as err:
            print(f"semstruct run: {err}", file=sys.stderr)
            return 2
        except ChapterFailed as err:
            print(f"semstruct run: {err}", file=sys.stderr)
            return 1
        print(f"{chapter}: {result.profile} profile, {result.seconds:.1f} s -> {result.notebook}")
    if args.chapter == "all":
        print(f"report: {write_readme(Path(args.root))}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from semstruct.report.readme import write_readme

    print(f"report: {write_readme(Path(args.root))}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="semstruct", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="execute a chapter notebook with papermill")
    run.add_argument("chapter", choices=[*CHAPTERS, "all"])
    run.add_argument("--profile", choices=PROFILES, help="override the profile of params.yaml")
    run.add_argument("--root", default=".", help="repository root (default: current directory)")
    run.add_argument("--params", default=None, help="parameter file (default: <root>/params.yaml)")
    run.set_defaults(func=_cmd_run)

    report = sub.add_parser("report", help="render reports/README.md from every chapter's claims")
    report.add_argument("--root", default=".", help="repository root (default: current directory)")
    report.set_defaults(func=_cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
