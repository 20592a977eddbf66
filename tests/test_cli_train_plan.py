"""Tests of ``semstruct plan`` and ``semstruct train`` through the installed command."""

import re
import shutil

import pytest
import yaml
from repo_tools import run_tool


@pytest.fixture()
def repo(tmp_path, repo_root):
    shutil.copy(repo_root / "params.yaml", tmp_path / "params.yaml")
    return tmp_path


@pytest.mark.trains
def test_plan_times_each_probed_training_per_process_count(repo):
    result = run_tool("semstruct", "plan", "--profile", "smoke", "--steps", "2", "--nproc", "1", "2", "--root", str(repo), cwd=repo)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if "steps ×" in line]
    assert [line.split()[0] for line in lines] == [
        "ch2_uniplane", *["ch3_planarnerf"] * 3, *["ch4_orientdream"] * 3, "ch5_ea3d", "ch5_ea3d", "ch6_cuts", "ch7_omniplane",
    ]
    # the smoke profile's Ch. 3 runs: 4 runs × (5 first-frame + 9 frames × 2) iterations
    assert re.search(r"ch3_planarnerf +Tables 3.1-3.2: .*: 92 steps ×", result.stdout)
    # §7.1 at smoke: 3 networks (main, no normals, 4 queries) × 3 epochs × 3 rooms × 4 setups
    assert re.search(r"ch7_omniplane +3 query networks .*: 108 steps ×", result.stdout)
    for line in lines:
        scale = {"s": 1, "min": 60, "h": 3600}
        one, two = (float(x) * scale[unit] for x, unit in re.findall(r"proc (\d+\.\d) (s|min|h)", line))
        assert one > 0 and abs(two - one / 2) <= 0.1 + 0.05 * one, line  # ideal DDP scaling of the same step time
    assert "not probed: Ch. 4's evaluators" in result.stdout
    # Ch. 4's text-to-3D at smoke: (3 SDS scenes × sds_iterations + decoupled evaluations × NeRF steps) per prompt
    assert re.search(r"ch4_orientdream +text-to-3D: \d+ prompts × 4 methods \(SDS steps\): \d+ steps ×", result.stdout)


def test_gpu_check_needs_cuda(repo):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present: the check itself runs in make gpu-check")
    result = run_tool("semstruct", "plan", "--check", "--root", str(repo), cwd=repo)
    assert result.returncode == 2
    assert "--check (the GPU check): runtime.device resolves to 'cpu' here, not CUDA" in result.stderr


def test_train_refuses_a_device_this_machine_lacks_before_starting_processes(repo):
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["runtime"]["device"] = "cuda:3"
    (repo / "params.yaml").write_text(yaml.safe_dump(params))
    result = run_tool("semstruct", "train", "ch4_orientdream", "--nproc", "2", "--root", str(repo), cwd=repo)
    assert result.returncode == 2 and "torch.distributed.run" not in result.stdout
    assert result.stderr.startswith("semstruct train: runtime.device = 'cuda:3'")
