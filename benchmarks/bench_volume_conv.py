"""UniPlane's 3D trunk convolution: :class:`semstruct.nn.volume_conv.VolumeConv3d` against ``nn.Conv3d``.

Run ``python benchmarks/bench_volume_conv.py``. For the trunk's three layers at the default
profile's sizes (16 cm voxels: fragment volumes of about 30 × 20 × 12 voxels; 33 input
channels with the std feature, 32 in the trunk) it times forward + backward of one volume
at one thread (the forked workers' count) and at the benchmark's thread policy, median of
``REPEATS``, and checks that both give the same output. Prints a table and
writes ``benchmarks/results/volume_conv.md``.

Target: at one thread, the three shapes together (summed medians) at least ``MIN_SPEEDUP``× faster
with ``VolumeConv3d`` than with ``nn.Conv3d``, and the same output on each; the script prints
PASS/FAIL and exits with 1 on FAIL. (How much faster depends on the shape: the reference kernel
is about twice as fast on some shapes as on others of the same size.)
"""

from __future__ import annotations

import sys

import torch
from results_file import follow_thread_policy, median_seconds, publish

from semstruct.nn.volume_conv import VolumeConv3d

SHAPES = ((33, 32, (30, 19, 10)), (32, 32, (26, 30, 14)), (32, 32, (25, 25, 14)))
REPEATS = 15
MIN_SPEEDUP = 1.5


def _fwd_bwd_seconds(conv: torch.nn.Module, x: torch.Tensor) -> float:
    def once() -> None:
        conv.zero_grad()
        conv(x).square().mean().backward()

    once()  # oneDNN builds its kernels on the first call
    return median_seconds(once, REPEATS)


def main() -> int:
    policy_threads = follow_thread_policy()
    rows, same_everywhere, total = [], True, {"plain": 0.0, "fast": 0.0}
    for threads in sorted({1, policy_threads}):
        torch.set_num_threads(threads)
        for c_in, c_out, dims in SHAPES:
            torch.manual_seed(0)
            plain = torch.nn.Conv3d(c_in, c_out, 3, padding=1, bias=False)
            fast = VolumeConv3d(c_in, c_out, 3, bias=False)
            fast.load_state_dict(plain.state_dict())
            x = torch.randn(1, c_in, *dims)
            same = torch.allclose(plain(x), fast(x), atol=1e-4)
            t_plain, t_fast = _fwd_bwd_seconds(plain, x), _fwd_bwd_seconds(fast, x)
            speedup = t_plain / t_fast
            if threads == 1:
                same_everywhere &= same
                total["plain"] += t_plain
                total["fast"] += t_fast
            rows.append(f"| {threads} | {c_in}→{c_out} | {'×'.join(map(str, dims))} | {1e3 * t_plain:.1f} | {1e3 * t_fast:.1f} | {speedup:.2f}× | {same} |")
    overall = total["plain"] / total["fast"]
    ok = same_everywhere and overall >= MIN_SPEEDUP
    text = "\n".join(
        [
            "# 3D trunk convolution, one volume, forward + backward",
            "",
            "| threads | channels | voxels | nn.Conv3d (ms) | VolumeConv3d (ms) | speed-up | same output |",
            "|---:|---|---|---:|---:|---:|---|",
            *rows,
            "",
            f"{'PASS' if ok else 'FAIL'}: VolumeConv3d {overall:.2f}× nn.Conv3d over the three shapes at one thread"
            f" (target ≥ {MIN_SPEEDUP}×), same output: {same_everywhere}",
        ]
    )
    publish(text, "volume_conv")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
