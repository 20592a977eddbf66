"""The ``semstruct`` command line.

    semstruct run <chapter> [--profile P] [--root DIR]   execute one chapter notebook
    semstruct run all [--profile P]                      every chapter, then the report
    semstruct report [--root DIR]                        render reports/README.md
    semstruct synth room --out DIR [--seed S] [--frames N] [--width W] [--height H]
                                                         one generated room as a ScanNet raw export
    semstruct cuts VIDEO [--model PATH] [--out JSON] [--plot PNG] [--snap START,END]
                                                         where to cut in a video (§6.6, Fig. 6.9)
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


DEFAULT_CUT_MODEL = Path("reports/ch6_cuts/cut_model.pt")
_PLOT_SUFFIXES = (".png", ".pdf", ".svg")


def _snap_seconds(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        start, end = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START,END in seconds (e.g. 3.5,9), got {text!r}") from None
    if not 0 <= start <= end:
        raise argparse.ArgumentTypeError(f"need 0 <= START <= END, got {text!r}")
    return start, end


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text}")
    return value


def _probability(text: str) -> float:
    value = float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text}")
    return value


def _plot_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() not in _PLOT_SUFFIXES:
        raise argparse.ArgumentTypeError(f"figure file must end in {', '.join(_PLOT_SUFFIXES)}, got {text!r}")
    return path


def _cmd_cuts(args: argparse.Namespace) -> int:
    import json

    from semstruct.analysis.cut_suggestion import suggest_cuts
    from semstruct.models.cut_scoring import load_cut_models

    try:
        models = load_cut_models(args.model)
        suggestion = suggest_cuts(args.video, models, threshold=args.threshold, min_gap_s=args.min_gap, snap=args.snap)
    except (FileNotFoundError, ValueError) as err:
        print(f"semstruct cuts: {err}", file=sys.stderr)
        return 2
    result = suggestion.to_json()
    out = args.out if args.out is not None else Path(f"{Path(args.video).stem}.cuts.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    if args.plot is not None:
        from semstruct.viz.cut_plots import plot_suggestion

        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_suggestion(suggestion).savefig(args.plot, dpi=120, bbox_inches="tight")
    clip = result["candidate"]
    clip_text = "none" if clip is None else f"{clip['start_s']:.2f}-{clip['end_s']:.2f} s"
    print(
        f"{args.video}: {result['duration_s']:.2f} s at {result['fps']:g} fps; "
        f"{len(result['start_points'])} start points, {len(result['end_points'])} end points, "
        f"{len(result['avoid'])} avoid regions; candidate clip {clip_text}"
    )
    if result["snapped"] is not None:
        snapped = result["snapped"]
        print(f"selection {args.snap[0]:g}-{args.snap[1]:g} s snapped to {snapped['start_s']:.2f}-{snapped['end_s']:.2f} s")
    print(f"{result['realtime_factor']:.2f}x real time -> {out}" + (f", {args.plot}" if args.plot else ""))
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

    cuts = sub.add_parser("cuts", help="suggest where to cut a video with the trained start/end models (§6.6)")
    cuts.add_argument("video", help="video file (anything OpenCV decodes, e.g. mp4)")
    cuts.add_argument("--model", type=Path, default=DEFAULT_CUT_MODEL, help=f"cut-model file (default: {DEFAULT_CUT_MODEL})")
    cuts.add_argument("--out", type=Path, default=None, help="JSON output (default: <video stem>.cuts.json in the current directory)")
    cuts.add_argument("--plot", type=_plot_path, default=None, help="also save the Fig. 6.9 curves figure (.png, .pdf or .svg)")
    cuts.add_argument("--snap", type=_snap_seconds, default=None, metavar="START,END", help="snap this rough selection (seconds) to the nearest candidates")
    cuts.add_argument("--min-gap", type=_non_negative, default=1.0, metavar="S", help="minimum seconds between two cut points (default: 1)")
    cuts.add_argument("--threshold", type=_probability, default=0.9, metavar="T", help="minimum score of a cut point, in [0, 1] (default: 0.9)")
    cuts.set_defaults(func=_cmd_cuts)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
