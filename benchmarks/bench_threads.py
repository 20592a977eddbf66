"""One training job alone against two at once, under the thread policy and under torch's default.

Run ``python benchmarks/bench_threads.py [--window S] [--repeats R]``; prints a table and
writes ``benchmarks/results/threads.md``. Each training is the real optimisation step of a
chapter at the default profile's sizes, on random inputs of those sizes, through
:meth:`semstruct.nn.training_run.TrainingRun.step` (where the ``auto`` policy re-evaluates its
share of the cores):

* Ch. 2: one UniPlane fragment step (one generated room at 80×60, 16 cm voxels);
* Ch. 4: one step of the base diffusion model (UNet + text encoder, Eq. (4.5)), batch 32 at 16 px;
* Ch. 6: one Table 6.1 cross-entropy step of R3D-18 (RGB + flow + mask), batch 16 × 16 × 32².

Every job is a fresh process started as ``semstruct run`` starts a notebook kernel (the
environment of :func:`semstruct.core.runtime.environment`, so ``import semstruct`` installs the
policy and registers the job). For each training and scenario the jobs build their models,
take warm-up steps, and then start their timed window together (on one line from this
script); a job's rate is its steps after the first in the window over their time. The
scenarios, interleaved and repeated ``R`` times (median reported; this machine is shared, so
single runs are noisy):

* ``alone``: one job, ``runtime.threads: auto`` (alone it gets every usable core, as torch's
  default does);
* ``two, auto``: two jobs at once under the policy (each ``max(1, C // 2)`` threads);
* ``two, torch default``: two jobs at once with ``runtime.threads: 0``, the old default
  (each takes every core);
* ``alone, 1 thread``: one job at ``runtime.threads: 1``: when it beats ``alone``, processes
  outside semstruct (which the policy does not count) are loading the cores.

Target: under the policy, two jobs at once give at least the total throughput of one job
alone, less a 10 % noise margin (``dvc queue start -j 2`` must not be slower than ``-j 1``);
the script prints PASS/FAIL per training and exits 1 on any FAIL. The torch-default and 1-thread
columns are for contrast and are not judged.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TRAININGS = ("ch2_uniplane", "ch4_orientdream", "ch6_cuts")
LABELS = {
    "ch2_uniplane": "Ch. 2 UniPlane fragment step",
    "ch4_orientdream": "Ch. 4 diffusion UNet step (batch 32, 16 px)",
    "ch6_cuts": "Ch. 6 R3D-18 XE step (batch 16, 16×32², width 0.25)",
}
SCENARIOS = (("alone", "auto", 1), ("two, auto", "auto", 2), ("two, torch default", "0", 2), ("alone, 1 thread", "1", 1))
MARGIN = 0.10
WARMUP_STEPS = 1


# -- the worker: one job ---------------------------------------------------------------
def _params(chapter: str):
    from semstruct.chapters import CHAPTERS
    from semstruct.config import chapter_params, load_params_file

    raw = load_params_file(ROOT / "params.yaml")
    _, params = chapter_params(raw, chapter, "default", ROOT)
    return CHAPTERS[chapter].params_model.model_validate(params)


def _run(name: str):
    from semstruct.core.runtime import Runtime
    from semstruct.nn.training_run import TrainingRun

    # the policy was installed by `import semstruct` from the environment; keep it
    return TrainingRun(f"bench_{name}", {}, code=__name__, runtime=Runtime(device="cpu", threads=os.environ["SEMSTRUCT_THREADS"]))


def _uniplane_step():
    import torch

    from semstruct.chapters.ch2_uniplane import model_variants, uniplane_train_settings
    from semstruct.data.synth.plane_fragments import fragment_settings, make_fragment_scene
    from semstruct.methods.uniplane.loss import fragment_targets
    from semstruct.methods.uniplane.network import UniPlaneNet
    from semstruct.methods.uniplane.training import fragment_loss

    params = _params("ch2_uniplane")
    base, _ = fragment_settings(width=params.width, height=params.height, voxel_size=params.voxel_size,
                                label_cutoff=params.label_cutoff, max_fragments=1, val_b_shape=None, val_b_furniture=None)
    room = make_fragment_scene(0, np.random.default_rng((params.seed, 0)), base)
    settings = uniplane_train_settings(params, model_variants(params)["uniplane"])
    torch.manual_seed(0)
    net = UniPlaneNet(settings.config).train()
    optimizer = torch.optim.Adam(net.parameters(), lr=settings.lr)
    fragment = room.fragments[0]
    target = fragment_targets(fragment, room.scene.planes, min_voxels=settings.min_plane_voxels)
    run = _run("uniplane")

    def step() -> None:
        losses, _ = fragment_loss(net, fragment, target, settings)
        run.step(sum(losses.values()), optimizer)

    return step


def _diffusion_step():
    import torch

    from semstruct.chapters.ch4_orientdream import diffusion_train_settings, unet_config
    from semstruct.methods.orientdream.diffusion import _DenoisingLoss  # the loss module train_diffusion optimises
    from semstruct.methods.orientdream.unet import ConditionalUNet
    from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder

    params = _params("ch4_orientdream")
    settings = diffusion_train_settings(params)
    torch.manual_seed(0)
    b, size = settings.batch_size, params.image_size
    captions = [f"a red object {i}" for i in range(b)]
    text = TextEncoder(CaptionTokenizer.from_captions(captions, max_length=8), dim=params.context_dim, layers=2)
    unet = ConditionalUNet(unet_config(params))
    loss_of = _DenoisingLoss(unet, text, None, settings.noise_schedule(), True).train()
    parameters = [p for m in (unet, text) for p in m.parameters()]
    optimizer = torch.optim.Adam(parameters, lr=settings.lr)
    images = torch.rand(b, 3, size, size) * 2 - 1
    ids = text.tokenizer.encode(captions)
    gen = torch.Generator().manual_seed(0)
    run = _run("diffusion")

    def step() -> None:
        t = torch.randint(settings.timesteps, (b,), generator=gen)
        noise = torch.randn(images.shape, generator=gen)
        run.step(loss_of(images, t, noise, ids, None, None), optimizer, clip=settings.grad_clip, parameters=parameters)

    return step


def _cut_step():
    import torch

    from semstruct.methods.cuts.training import CutModel
    from semstruct.nn.losses import soft_cross_entropy

    params = _params("ch6_cuts")
    torch.manual_seed(0)
    model = CutModel(("rgb", "flow", "mask"), width=params.width).train()
    optimizer = torch.optim.SGD(model.parameters(), lr=params.lr, momentum=params.momentum)
    b, t, s = params.batch_size, 16, params.size
    batch = {"rgb": torch.rand(b, 3, t, s, s), "flow": torch.randn(b, 2, t, s, s), "labels": torch.randint(0, 80, (b, t, s, s)),
             "target": (torch.arange(b) % 2).float()}
    target = torch.stack([1 - batch["target"], batch["target"]], dim=1)
    run = _run("r3d")

    def step() -> None:
        run.step(soft_cross_entropy(model(batch).float(), target), optimizer)

    return step


BUILDERS = {"ch2_uniplane": _uniplane_step, "ch4_orientdream": _diffusion_step, "ch6_cuts": _cut_step}


def worker(trainings: list[str]) -> int:
    """Build each training, report ``ready``, then on each ``go NAME SECONDS`` line time NAME for SECONDS."""
    import torch

    steps = {name: BUILDERS[name]() for name in trainings}
    for step in steps.values():
        for _ in range(WARMUP_STEPS):
            step()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        command, name, seconds = line.split()
        step, window = steps[name], float(seconds)
        start = time.perf_counter()
        step()  # the first step of the window re-warms the caches after the other trainings
        first = time.perf_counter()
        n = 0
        while True:
            step()
            n += 1
            now = time.perf_counter()
            if now - start >= window:
                break
        print(json.dumps({"name": name, "steps": n, "seconds": now - first, "threads": torch.get_num_threads()}), flush=True)
    return 0


# -- the driver -------------------------------------------------------------------------
def _start(setting: str, n: int, trainings: list[str], jobs_dir: str) -> list[subprocess.Popen]:
    from semstruct.core.runtime import environment

    env = dict(os.environ)
    env["SEMSTRUCT_JOBS_DIR"] = os.environ["SEMSTRUCT_JOBS_DIR"] = jobs_dir  # environment() counts the jobs there
    procs = []
    for _ in range(n):
        # computed per job, as `semstruct run` does for each kernel it starts
        procs.append(subprocess.Popen(
            [sys.executable, __file__, "--worker", *trainings], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            env=env | environment("cpu", "32", setting, None),
        ))
    return procs


def _measure(setting: str, n: int, trainings: list[str], window: float, jobs_dir: str) -> dict[str, tuple[float, list[int]]]:
    """Total steps/s of ``n`` jobs at once per training, and the thread counts the jobs ended with."""
    procs = _start(setting, n, trainings, jobs_dir)
    try:
        for p in procs:
            assert json.loads(p.stdout.readline()).get("ready"), "a worker failed to start"
        results = {}
        for name in trainings:
            for p in procs:  # both jobs start their window together
                p.stdin.write(f"go {name} {window}\n")
                p.stdin.flush()
            reports = [json.loads(p.stdout.readline()) for p in procs]
            results[name] = (sum(r["steps"] / r["seconds"] for r in reports), [r["threads"] for r in reports])
        return results
    finally:
        for p in procs:
            p.stdin.close()
            p.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worker", nargs="+", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--window", type=float, default=5.0, help="seconds each timed window lasts (default 5)")
    parser.add_argument("--repeats", type=int, default=3, help="repetitions of every scenario (default 3)")
    parser.add_argument("--trainings", nargs="+", choices=TRAININGS, default=list(TRAININGS))
    args = parser.parse_args()
    if args.worker is not None:
        return worker(args.worker)

    from results_file import publish

    os.environ.pop("OMP_NUM_THREADS", None)  # the jobs' threads come from their runtime setting alone

    from semstruct.core.threads import share, usable_cores

    cores = usable_cores()
    load_before = os.getloadavg()[0]
    tic = time.perf_counter()
    rates: dict[tuple[str, str], list[float]] = {}
    threads_used: dict[tuple[str, str], list[int]] = {}
    # a private registry: jobs of other users of this machine, or a running `dvc repro`, would change the counts
    with tempfile.TemporaryDirectory(prefix="bench-threads-jobs-") as jobs_dir:
        for _ in range(args.repeats):
            for label, setting, n in SCENARIOS:
                for name, (rate, used) in _measure(setting, n, args.trainings, args.window, jobs_dir).items():
                    rates.setdefault((name, label), []).append(rate)
                    threads_used[(name, label)] = used
        os.environ.pop("SEMSTRUCT_JOBS_DIR", None)
    elapsed = time.perf_counter() - tic

    load = os.getloadavg()[0]
    lines = [
        f"{cores} usable cores, load average {load_before:.1f} before and {load:.1f} after; {elapsed:.0f} s in all. "
        f"{args.repeats} repeats of a {args.window:g} s window per scenario, interleaved; medians (min–max in brackets): "
        "on a shared machine single runs are noisy.", "",
        "| training | one alone, auto (steps/s) | two at once, auto (total steps/s) | two at once, torch default (total steps/s) "
        "| one alone, 1 thread (steps/s) | threads per job (alone / two auto / two default / 1 thread) | two auto ÷ alone | verdict |",
        "|---|---:|---:|---:|---:|---|---:|---|",
    ]
    failed = []
    for name in args.trainings:
        med = {label: float(np.median(rates[(name, label)])) for label, _, _ in SCENARIOS}
        span = {label: f"{min(rates[(name, label)]):.2f}–{max(rates[(name, label)]):.2f}" for label, _, _ in SCENARIOS}
        ratio = med["two, auto"] / med["alone"]
        verdict = "PASS" if ratio >= 1 - MARGIN else "FAIL"
        if verdict == "FAIL":
            failed.append(name)
        used = " / ".join(",".join(map(str, threads_used[(name, label)])) for label, _, _ in SCENARIOS)
        lines.append(
            f"| {LABELS[name]} | {med['alone']:.2f} ({span['alone']}) | {med['two, auto']:.2f} ({span['two, auto']}) "
            f"| {med['two, torch default']:.2f} ({span['two, torch default']}) | {med['alone, 1 thread']:.2f} ({span['alone, 1 thread']}) "
            f"| {used} | {ratio:.2f} | {verdict} |"
        )
    lines += ["", f"Target: two jobs at once under `runtime.threads: auto` give ≥ {1 - MARGIN:.2f}× the steps/s of one job "
              f"alone (a {MARGIN:.0%} margin for the noise of a shared machine); expected share per job: "
              f"{share(cores, 2)} thread(s) of {cores}. → {'FAIL: ' + ', '.join(failed) if failed else 'PASS'}"]
    publish("\n".join(lines), "threads")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
