"""The ``semstruct`` command line.

    semstruct run <chapter> [--profile P] [--root DIR]   execute one chapter notebook
    semstruct run all [--profile P]                      every chapter, then the report
    semstruct report [--root DIR]                        render reports/README.md
    semstruct synth room --out DIR [--seed S] [--frames N] [--width W] [--height H]
                                                         one generated room as a ScanNet raw export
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


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _cmd_synth_room(args: argparse.Namespace) -> int:
    from semstruct.synth.room_export import export_room

    try:
        out = export_room(args.out, seed=args.seed, n_frames=args.frames, width=args.width, height=args.height)
    except (FileExistsError, ValueError) as err:
        print(f"semstruct synth room: {err}", file=sys.stderr)
        return 2
    print(f"room written to {out} ({args.frames} frames, {args.width}x{args.height}, seed {args.seed})")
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

    synth = sub.add_parser("synth", help="generate data in real formats")
    kinds = synth.add_subparsers(dest="kind", required=True)
    room = kinds.add_parser("room", help="a procedural room as a ScanNet raw export with its GT plane mesh")
    room.add_argument("--out", required=True, help="scene folder to create")
    room.add_argument("--seed", type=int, default=0)
    room.add_argument("--frames", type=_positive, default=100)
    room.add_argument("--width", type=_positive, default=640)
    room.add_argument("--height", type=_positive, default=480)
    room.set_defaults(func=_cmd_synth_room)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
