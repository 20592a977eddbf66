"""The ``semstruct`` command line.

    semstruct run <chapter> [--profile P] [--root DIR]   execute one chapter notebook
    semstruct run all [--profile P]                      every chapter, then the report
    semstruct report [--root DIR]                        render reports/README.md and reports/index.html
    semstruct train <chapter> [--nproc N] [--profile P] [--torchrun-args "..."]
                                                         a chapter under torchrun: its trainings
                                                         in DDP, checkpoints for the next run
    semstruct plan [--profile P] [--nproc N] [--steps K] [--check]
                                                         time and memory of the profile's trainings
    semstruct synth room --out DIR [--seed S] [--frames N] [--width W] [--height H]
                                                         one generated room as a ScanNet raw export
    semstruct cuts VIDEO [--model PATH] [--out JSON] [--plot PNG] [--snap START,END] [--force]
                                                         where to cut in a video (§6.6, Fig. 6.9)
    semstruct planes SCENE [--format F] [--method M] [--frames START:STOP:STEP] [--track] [--out DIR]
                                                         planes of a real RGB-D sequence (Ch. 2, 3, §7.1)

Threads: every command that computes (``cuts``, ``planes``, ``plan`` and the
notebook kernels ``run`` and ``train`` start) counts as one semstruct job and, under
``runtime.threads: auto`` (``SEMSTRUCT_THREADS`` for the tools), uses ``max(1, C // N)``
torch threads with N jobs running on C usable cores (:mod:`semstruct.core.threads`).

Every input and output path and every value is checked before the work starts; outputs
are written under temporary names and renamed at the end, so a failed command leaves
nothing behind. ``synth room --out`` must be a new or empty folder. ``cuts`` refuses to
overwrite an existing ``--out`` or ``--plot`` file unless given ``--force``. A bad
argument exits 2 with one line naming it and its value; ``semstruct --debug ...`` shows
the traceback instead.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path

from semstruct.chapters import CHAPTERS
from semstruct.cli_paths import UsageError, distinct_paths, input_dir, input_file, output_dir, output_file, writable_dir
from semstruct.config import PROFILES, ParamsError


def _cmd_run(args: argparse.Namespace) -> int:
    from semstruct.report.index_page import write_index
    from semstruct.report.readme import write_readme
    from semstruct.run import ChapterFailed, run_chapter

    root = input_dir("--root", args.root)
    if args.params is not None:
        input_file("--params", args.params)
    writable_dir("--root", args.root, root / "reports")
    chapters = list(CHAPTERS) if args.chapter == "all" else [args.chapter]
    for chapter in chapters:
        try:
            result = run_chapter(chapter, root=args.root, profile=args.profile, params_file=args.params)
        except ChapterFailed as err:
            print(f"semstruct run: {err}", file=sys.stderr)
            return 1
        print(f"{chapter}: {result.profile} profile, {result.seconds:.1f} s -> {result.notebook}")
    if args.chapter == "all":
        print(f"report: {write_readme(Path(args.root))}, {write_index(Path(args.root))}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import shlex
    import subprocess

    from semstruct.config import chapter_params, load_params_file, runtime_params

    root = input_dir("--root", args.root)
    writable_dir("--root", args.root, root / "reports")
    raw = load_params_file(root / "params.yaml")
    active, _ = chapter_params(raw, args.chapter, args.profile, root)
    runtime_params(raw, active, root)  # a device this machine lacks stops here, before any process starts
    torchrun = shlex.split(args.torchrun_args or "")
    command = [sys.executable, "-m", "torch.distributed.run", f"--nproc-per-node={args.nproc}", *torchrun,
               "-m", "semstruct.cli", "run", args.chapter, "--root", str(root), "--profile", active]
    print("semstruct train:", shlex.join(command), flush=True)
    return subprocess.call(command)


def _cmd_plan(args: argparse.Namespace) -> int:
    import os

    from semstruct.chapters.plan import NOT_PROBED, PROBED, probe_trainings
    from semstruct.config import chapter_params, load_params_file, runtime_params
    from semstruct.core.runtime import Runtime, environment
    from semstruct.core.threads import entry_setting

    root = input_dir("--root", args.root)
    raw = load_params_file(root / "params.yaml")
    profile = args.profile or raw.get("profile", "default")
    values = runtime_params(raw, profile, root)
    if args.check and not values["device"].startswith("cuda"):
        raise UsageError("--check", "(the GPU check)", f"runtime.device resolves to {values['device']!r} here, not CUDA")
    runtime = Runtime(device=values["device"], precision=values["precision"], threads=entry_setting(values["threads"]))
    os.environ.update(environment(runtime.device, runtime.precision, runtime.threads, None))
    os.environ.pop("SEMSTRUCT_CHECKPOINTS", None)
    runtime.apply_threads(register=True)
    print(f"profile {profile}: {runtime.device}, precision {runtime.precision}, {args.steps} steps per training")
    total = {n: 0.0 for n in args.nproc}
    for chapter, probe in PROBED.items():
        _, params = chapter_params(raw, chapter, profile, root)
        model = CHAPTERS[chapter].params_model.model_validate(params)
        for p in probe_trainings(chapter, model, runtime, steps=args.steps, check=args.check):
            estimates = ", ".join(f"{n} proc {_duration(p.estimate_s(n))}" for n in args.nproc)
            print(f"  {chapter:16s} {p.training}: {p.steps} steps × {p.seconds_per_step * 1e3:.0f} ms "
                  f"= {estimates}; peak {p.peak_memory_mb:.0f} MiB on {p.device}")
            for n in args.nproc:
                total[n] += p.estimate_s(n)
    print("  total (probed trainings): " + ", ".join(f"{n} proc {_duration(s)}" for n, s in total.items()))
    print(f"  not probed: {NOT_PROBED}")
    if args.check:
        print("gpu check passed: finite, falling losses; parameters on", runtime.device)
    return 0


def _duration(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


def _cmd_report(args: argparse.Namespace) -> int:
    from semstruct.report.index_page import write_index
    from semstruct.report.readme import write_readme

    root = input_dir("--root", args.root)
    writable_dir("--root", args.root, root / "reports")
    print(f"report: {write_readme(root)}, {write_index(root)}")
    return 0


def _integer(text: str, minimum: int, kind: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a {kind} integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be a {kind} integer, got {text!r}")
    return value


def _positive(text: str) -> int:
    return _integer(text, 1, "positive")


def _at_least_two(text: str) -> int:
    return _integer(text, 2, "at least 2")


def _seed(text: str) -> int:
    return _integer(text, 0, "non-negative")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _cmd_synth_room(args: argparse.Namespace) -> int:
    from semstruct.core.atomic import atomic_outputs
    from semstruct.data.synth.room_export import export_room

    out = output_dir("--out", args.out)
    with atomic_outputs(out) as (partial,):
        export_room(partial, seed=args.seed, n_frames=args.frames, width=args.width, height=args.height)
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
    if not (math.isfinite(end) and 0 <= start <= end):
        raise argparse.ArgumentTypeError(f"need finite 0 <= START <= END, got {text!r}")
    return start, end


def _non_negative(text: str) -> float:
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text!r}")
    return value


def _probability(text: str) -> float:
    value = _finite(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text!r}")
    return value


def _plot_path(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() not in _PLOT_SUFFIXES:
        raise argparse.ArgumentTypeError(f"figure file must end in {', '.join(_PLOT_SUFFIXES)}, got {text!r}")
    return path


def _cmd_cuts(args: argparse.Namespace) -> int:
    import json

    from semstruct.core.atomic import atomic_outputs
    from semstruct.methods.cuts.scoring import load_cut_models
    from semstruct.methods.cuts.suggestion import suggest_cuts

    video = input_file("VIDEO", args.video)
    model = input_file("--model", args.model)
    out = output_file("--out", args.out if args.out is not None else f"{video.stem}.cuts.json", force=args.force)
    plot = None if args.plot is None else output_file("--plot", args.plot, force=args.force)
    distinct_paths({"VIDEO": video, "--model": model, "--out": out, "--plot": plot})

    models = load_cut_models(model)
    suggestion = suggest_cuts(video, models, threshold=args.threshold, min_gap_s=args.min_gap, snap=args.snap)
    result = suggestion.to_json()
    with atomic_outputs(*filter(None, (out, plot))) as partial:
        partial[0].write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
        if plot is not None:
            from semstruct.methods.cuts.plots import plot_suggestion

            plot_suggestion(suggestion).savefig(partial[1], dpi=120, bbox_inches="tight")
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


DEFAULT_PLANES_OUT = "planes_out"


def _cmd_planes(args: argparse.Namespace) -> int:
    from semstruct.chapters.real_scenes import (
        LEARNED_WEIGHTS, NO_ANNOTATION_NOTE, RealSceneSettings, annotation_metrics, depth_agreement, find_planarrecon_annotation,
        learned_weights, load_scene, parse_frames, run_method,
    )
    from semstruct.chapters.real_scene_outputs import trajectory_errors, write_plane_outputs
    from semstruct.data.formats.rgbd_scene import detect_format, read_rgbd_scene

    folder = input_dir("SCENE", args.scene)
    out = output_dir("--out", args.out)
    if args.track and args.method != "planarnerf-ss":
        raise UsageError("--track", args.method, "only planarnerf-ss tracks camera poses")
    if args.method in LEARNED_WEIGHTS:
        weights = learned_weights(args.method, args.root)
        if args.method == "ominiplane":
            from semstruct.methods.ominiplane.artifacts import load_query_net

            load_query_net(weights)  # an unreadable model file fails before the work starts
    layout = detect_format(folder) if args.format == "auto" else args.format
    scene_check = read_rgbd_scene(folder, layout)
    parse_frames(args.frames, len(scene_check.frame_ids))
    if getattr(scene_check, "poses", None) is None:
        raise UsageError("SCENE", args.scene, "has no camera poses (TUM without groundtruth.txt); the methods need them")
    gt_dir = find_planarrecon_annotation(folder)
    if gt_dir is not None:
        from semstruct.data.formats.planarrecon_gt import read_planarrecon_annotation

        read_planarrecon_annotation(gt_dir)  # a malformed annotation fails before the work starts
    settings = RealSceneSettings(width=args.width)
    scene = load_scene(folder, layout, args.frames, settings=settings)
    print(f"{folder}: {layout}, {len(scene.frame_ids)} frames at {scene.views.frames[0].depth.shape[1]}x{scene.views.frames[0].depth.shape[0]}; {args.method}", file=sys.stderr)
    mesh = run_method(args.method, scene, settings, track=args.track, progress=True, root=args.root)
    metrics = depth_agreement(mesh, scene, settings) | trajectory_errors(mesh, scene)
    if gt_dir is not None:
        metrics |= annotation_metrics(mesh, gt_dir)
    write_plane_outputs(out, scene, mesh, metrics)
    print(
        f"{args.method}: {int(metrics['planes'])} planes, depth F-score {metrics['fscore']:.3f} at {settings.threshold * 100:g} cm, "
        f"planar share {metrics['planar_share']:.2f}, {metrics['seconds_per_frame']:.2f} s/frame"
        + (f", ATE {metrics['ate_rmse_m']:.3f} m ({metrics['ate_rmse_aligned_m']:.3f} m aligned)" if "ate_rmse_m" in metrics else "")
    )
    if gt_dir is not None:
        print(
            f"against PlanarRecon's ground truth in {gt_dir} ({int(metrics['gt_planes'])} planes, {int(metrics['gt_vertices'])} vertices, "
            f"each taking its nearest predicted vertex's label): VOI {metrics['voi']:.3f}, RI {metrics['ri']:.3f}, SC {metrics['sc']:.3f}"
        )
    else:
        print(NO_ANNOTATION_NOTE)
    if mesh.note:
        print(mesh.note)
    print(f"-> {out}/planes.ply, planes.json, metrics.json, planes.rrd")
    return 0


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: the command, the argument, the problem."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="semstruct", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="execute a chapter notebook with papermill")
    run.add_argument("chapter", choices=[*CHAPTERS, "all"])
    run.add_argument("--profile", choices=PROFILES, help="override the profile of params.yaml")
    run.add_argument("--root", default=".", help="repository root (default: current directory)")
    run.add_argument("--params", default=None, help="parameter file (default: <root>/params.yaml)")
    run.set_defaults(func=_cmd_run)

    train = sub.add_parser("train", help="run a chapter under torchrun: DDP trainings whose checkpoints the next run loads")
    train.add_argument("chapter", choices=list(CHAPTERS))
    train.add_argument("--nproc", type=_positive, default=1, help="processes on this node (GPUs, or CPU processes with gloo)")
    train.add_argument("--profile", choices=PROFILES, help="override the profile of params.yaml")
    train.add_argument("--root", default=".", help="repository root (default: current directory)")
    train.add_argument("--torchrun-args", default=None, metavar="ARGS",
                       help='more torchrun arguments, e.g. "--nnodes 2 --node-rank 0 --rdzv-endpoint HOST:PORT"')
    train.set_defaults(func=_cmd_train)

    plan = sub.add_parser("plan", help="time a few steps of each probed training at a profile's sizes")
    plan.add_argument("--profile", choices=PROFILES, help="the profile to size (default: params.yaml's)")
    plan.add_argument("--nproc", type=_positive, nargs="+", default=[1], help="process counts to estimate for (DDP)")
    plan.add_argument("--steps", type=_at_least_two, default=4, help="timed steps per training (the first is warm-up)")
    plan.add_argument("--check", action="store_true", help="the GPU check: needs CUDA; losses must be finite and fall")
    plan.add_argument("--root", default=".", help="repository root (default: current directory)")
    plan.set_defaults(func=_cmd_plan)

    report = sub.add_parser("report", help="render reports/README.md from every chapter's claims")
    report.add_argument("--root", default=".", help="repository root (default: current directory)")
    report.set_defaults(func=_cmd_report)

    synth = sub.add_parser("synth", help="generate data in real formats")
    kinds = synth.add_subparsers(dest="kind", required=True)
    room = kinds.add_parser("room", help="a procedural room as a ScanNet raw export with its GT plane mesh")
    room.add_argument("--out", required=True, help="scene folder to create (new, or an empty folder)")
    room.add_argument("--seed", type=_seed, default=0)
    room.add_argument("--frames", type=_positive, default=100)
    room.add_argument("--width", type=_positive, default=640)
    room.add_argument("--height", type=_positive, default=480)
    room.set_defaults(func=_cmd_synth_room)

    cuts = sub.add_parser("cuts", help="suggest where to cut a video with the trained start/end models (§6.6)")
    cuts.add_argument("video", help="video file (anything OpenCV decodes, e.g. mp4)")
    cuts.add_argument("--model", default=DEFAULT_CUT_MODEL, help=f"cut-model file (default: {DEFAULT_CUT_MODEL})")
    cuts.add_argument("--out", default=None, help="JSON output (default: <video stem>.cuts.json in the current directory)")
    cuts.add_argument("--plot", type=_plot_path, default=None, help="also save the Fig. 6.9 curves figure (.png, .pdf or .svg)")
    cuts.add_argument("--snap", type=_snap_seconds, default=None, metavar="START,END", help="snap this rough selection (seconds) to the nearest candidates")
    cuts.add_argument("--min-gap", type=_non_negative, default=1.0, metavar="S", help="minimum seconds between two cut points (default: 1)")
    cuts.add_argument("--threshold", type=_probability, default=0.9, metavar="T", help="minimum score of a cut point, in [0, 1] (default: 0.9)")
    cuts.add_argument("--force", action="store_true", help="overwrite existing --out and --plot files")
    cuts.set_defaults(func=_cmd_cuts)

    from semstruct.chapters.plane_methods import METHODS as PLANE_METHODS
    from semstruct.data.formats.rgbd_scene import FORMATS as SCENE_FORMATS

    planes = sub.add_parser("planes", help="planes of a real RGB-D sequence: planes.ply/json, metrics.json, planes.rrd")
    planes.add_argument("scene", help="scene folder (ScanNet export, Replica, Neural RGB-D, TUM RGB-D or 7-Scenes layout)")
    planes.add_argument("--format", choices=("auto", *SCENE_FORMATS), default="auto", help="layout of SCENE (default: detected)")
    planes.add_argument("--method", choices=PLANE_METHODS, default="planarnerf-ss", help="plane method (default: planarnerf-ss, needs no labels)")
    planes.add_argument("--frames", default=None, metavar="START:STOP:STEP", help="slice of the scene's frames (default: all)")
    planes.add_argument("--track", action="store_true", help="planarnerf-ss: track the camera after the first frame; ATE against the scene's poses")
    planes.add_argument("--width", type=_positive, default=160, help="working image width in pixels (default: 160)")
    planes.add_argument("--root", default=".", help="repository root holding the chapters' trained networks (default: current directory)")
    planes.add_argument("--out", default=DEFAULT_PLANES_OUT, help=f"output folder, new or empty (default: {DEFAULT_PLANES_OUT})")
    planes.set_defaults(func=_cmd_planes)
    return parser


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Option strings of ``parser`` and its subcommands that take a value."""
    options: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                options |= _value_options(child)
        elif action.option_strings and action.nargs != 0:
            options.update(action.option_strings)
    return options


def _attach_negative_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """``--snap -1,3`` as ``--snap=-1,3``: argparse would read a value like ``-1,3`` as an option."""
    options = _value_options(parser)
    joined: list[str] = []
    for token in argv:
        if joined and joined[-1] in options and _NEGATIVE_VALUE.match(token):
            joined[-1] = f"{joined[-1]}={token}"
        else:
            joined.append(token)
    return joined


_COMPUTING = ("cuts", "planes")
"""The commands that compute in this process (``run`` and ``train`` start kernels that follow the policy themselves; ``plan`` reads params.yaml's)."""


def _follow_thread_policy() -> None:
    """Register this command as a semstruct job and use its share of the cores (``SEMSTRUCT_THREADS``, default ``auto``; a set ``OMP_NUM_THREADS`` fixes it)."""
    import os

    from semstruct.core.threads import entry_setting, install

    value = os.environ.get("SEMSTRUCT_THREADS") or "auto"
    try:
        install(entry_setting(value), register=True)
    except ValueError as err:
        raise UsageError("SEMSTRUCT_THREADS", value, str(err)) from None


def main(argv: list[str] | None = None) -> int:
    """Run one command; a user error is printed as one line and exits 2 (``--debug``: its traceback)."""
    parser = build_parser()
    args = parser.parse_args(_attach_negative_values(parser, sys.argv[1:] if argv is None else argv))
    try:
        if args.command in _COMPUTING:
            _follow_thread_policy()
        return args.func(args)
    except (UsageError, ParamsError, OSError, ValueError) as err:
        if args.debug:
            raise
        command = " ".join(filter(None, ("semstruct", args.command, getattr(args, "kind", None))))
        print(f"{command}: {' '.join(str(err).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
