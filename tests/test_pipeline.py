"""The workspace end to end: the runner, its failure modes, and `dvc repro` on a copy of the repository."""

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import nbformat
import pytest
import yaml
from repo_tools import BIN, REPO_ROOT, copy_repo, run_tool, tool_env

def _semstruct(*args, cwd):
    return run_tool("semstruct", *args, cwd=cwd)


def _write_notebook(path: Path, sources: list[str]) -> None:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    cells = [nbformat.v4.new_code_cell(s) for s in sources]
    cells[0].metadata["tags"] = ["parameters"]
    nb.cells = cells
    path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, path)


@pytest.fixture()
def tiny_repo(tmp_path, repo_root):
    """A repository with the real params.yaml and a stand-in ch7 notebook, for runner tests."""
    shutil.copy(repo_root / "params.yaml", tmp_path / "params.yaml")
    return tmp_path


def test_failing_cell_exits_nonzero_names_cell_and_leaves_notebook(tiny_repo):
    _write_notebook(
        tiny_repo / "notebooks" / "ch7_wireframes.ipynb",
        ["output_dir = ''", "from pathlib import Path\nPath(output_dir, 'metrics.json').write_text('{}')", "raise ValueError('boom in cell two')"],
    )
    result = _semstruct("run", "ch7_wireframes", "--profile", "smoke", cwd=tiny_repo)
    assert result.returncode == 1
    assert "cell 3" in result.stderr and "ValueError: boom in cell two" in result.stderr
    out = tiny_repo / "reports" / "ch7_wireframes"
    assert (out / "ch7_wireframes.ipynb").is_file()
    assert "boom in cell two" in (out / "FAILED.txt").read_text()
    assert not (out / "metrics.json").exists() and not (out / "run.json").exists()


def test_injected_parameters_are_visible_in_the_executed_notebook(tiny_repo):
    _write_notebook(
        tiny_repo / "notebooks" / "ch7_wireframes.ipynb",
        [
            "output_dir = ''\nn_raters = 0",
            "import json\nfrom pathlib import Path\n"
            "Path(output_dir, 'metrics.json').write_text(json.dumps({'n_raters': n_raters}))\n"
            "Path(output_dir, 'claims.json').write_text('[]')",
        ],
    )
    result = _semstruct("run", "ch7_wireframes", "--profile", "smoke", cwd=tiny_repo)
    assert result.returncode == 0, result.stderr
    out = tiny_repo / "reports" / "ch7_wireframes"
    smoke = yaml.safe_load((tiny_repo / "params.yaml").read_text())["profiles"]["smoke"]["ch7_wireframes"]
    assert json.loads((out / "metrics.json").read_text()) == {"n_raters": smoke["n_raters"]}
    nb = nbformat.read(out / "ch7_wireframes.ipynb", as_version=4)
    assert nb.metadata.papermill.parameters["profile"] == "smoke"
    assert any("injected-parameters" in c.metadata.get("tags", []) for c in nb.cells)
    assert json.loads((out / "run.json").read_text())["profile"] == "smoke"


def test_bad_params_stop_before_anything_is_written(tiny_repo):
    raw = yaml.safe_load((tiny_repo / "params.yaml").read_text())
    raw["ch7_wireframes"]["iou_radius"] = -1
    (tiny_repo / "params.yaml").write_text(yaml.safe_dump(raw))
    _write_notebook(tiny_repo / "notebooks" / "ch7_wireframes.ipynb", ["output_dir = ''"])
    result = _semstruct("run", "ch7_wireframes", cwd=tiny_repo)
    assert result.returncode == 2
    assert "ch7_wireframes.iou_radius = -1: Input should be greater than 0" in result.stderr
    assert not (tiny_repo / "reports").exists()


@pytest.mark.slow
def test_second_dvc_repro_is_a_noop(smoke_repo):
    readme = (smoke_repo / "reports" / "README.md").read_text()
    assert "Profile `smoke`" in readme and "Claims reproduced" in readme
    notebook = smoke_repo / "reports" / "ch7_wireframes" / "ch7_wireframes.ipynb"
    stamp = notebook.stat().st_mtime_ns
    second = run_tool("dvc", "repro", cwd=smoke_repo)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "didn't change, skipping" in second.stdout and "Running stage" not in second.stdout
    assert notebook.stat().st_mtime_ns == stamp
    status = run_tool("dvc", "status", cwd=smoke_repo)
    assert "up to date" in status.stdout


@pytest.mark.slow
def test_dvc_metrics_and_plots_are_declared(smoke_repo):
    shown = run_tool("dvc", "metrics", "show", "--json", cwd=smoke_repo)
    assert shown.returncode == 0, shown.stderr
    assert "reports/ch7_wireframes/metrics.json" in shown.stdout and "variance_factor1" in shown.stdout
    plots = run_tool("dvc", "plots", "show", "--json", cwd=smoke_repo)
    assert plots.returncode == 0, plots.stderr
    assert "scree.csv" in plots.stdout and "alignment_corrupted.csv" in plots.stdout


def _stale_stages(repo: Path) -> set[str]:
    status = run_tool("dvc", "status", "--json", cwd=repo)
    assert status.returncode == 0, status.stdout + status.stderr
    return set(json.loads(status.stdout or "{}"))


#: A file edited in the reproduced copy → the stages `dvc status` must then list. Chapter 5 runs
#: OrientDream's text-to-3D; the plane chapters (2, 3, §7.1) share the plane methods through their
#: real-scene sections (semstruct.chapters.real_scenes), so they follow each other's packages.
EDITS = {
    "src/semstruct/methods/planarnerf/plots.py": {"ch2_uniplane", "ch3_planarnerf", "ch7_omniplane"},
    "src/semstruct/methods/cuts/plots.py": {"ch6_cuts"},
    "src/semstruct/methods/orientdream/janus.py": {"ch4_orientdream", "ch5_ea3d"},
    "src/semstruct/methods/uniplane/plots.py": {"ch2_uniplane", "ch3_planarnerf", "ch7_omniplane"},
    "src/semstruct/report/readme.py": {"report"},
    "notebooks/ch7_wireframes.ipynb": {"ch7_wireframes"},
}


@pytest.mark.slow
def test_an_edit_makes_only_the_stages_that_use_it_stale(smoke_repo):
    """One file or one profile override at a time, each restored before the next; the copy ends up to date."""
    stale = {}
    for edited in EDITS:
        path = smoke_repo / edited
        original = path.read_bytes()
        try:
            path.write_bytes(original + (b"\n" if edited.endswith(".ipynb") else b"\n# edited\n"))
            stale[edited] = _stale_stages(smoke_repo)
        finally:
            path.write_bytes(original)
    params = smoke_repo / "params.yaml"
    original = params.read_text()
    raw = yaml.safe_load(original)
    raw["profiles"]["smoke"]["ch6_cuts"]["seed"] = 1
    raw["profiles"]["paper"]["ch7_omniplane"]["seed"] = 123
    try:
        params.write_text(yaml.safe_dump(raw, sort_keys=False))
        stale["params.yaml"] = _stale_stages(smoke_repo)
    finally:
        params.write_text(original)
    assert stale == {**EDITS, "params.yaml": {"ch6_cuts", "ch7_omniplane"}}
    assert _stale_stages(smoke_repo) == set()


def _without_timing(value):
    """A metrics tree without its wall-clock leaves (they differ between any two runs)."""
    timing = ("time", "seconds", "ms_per", "_ms", "fps", "memory", "_mb")
    if isinstance(value, dict):
        return {k: _without_timing(v) for k, v in value.items() if not any(t in k.lower() for t in timing)}
    return value


@pytest.mark.slow
def test_a_dvc_repro_killed_during_a_chapter_resumes_its_training(smoke_repo, tmp_path):
    """SIGKILL to the whole `dvc repro` while §7.1 trains; the rerun loses nothing and ends as an uninterrupted run.

    The kill lands at the first checkpoint file. A small training may still finish before the
    signal arrives, so each training found then must be resumed (it had ``last.pt``) or
    loaded unchanged (it had ``final.pt``) by the rerun, never trained again.
    """
    repo = copy_repo(REPO_ROOT, tmp_path / "repo")
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["profile"] = "smoke"
    params["runtime"]["checkpoint_every_s"] = 0  # a checkpoint after every step, so the kill finds one
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    chapter = repo / "reports" / "ch7_omniplane"
    dvc = subprocess.Popen([str(BIN / "dvc"), "repro", "ch7_omniplane"], cwd=repo, env=tool_env(), start_new_session=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not list(chapter.glob("checkpoints/*/*.pt")) and dvc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(dvc.pid, signal.SIGKILL)
    dvc.wait()
    time.sleep(3)  # the orphaned kernel notices its parent is gone and exits
    found = {folder: not (folder / "final.pt").exists() for folder in chapter.glob("checkpoints/*") if list(folder.glob("*.pt"))}
    finished_at = {folder: (folder / "final.pt").stat().st_mtime_ns for folder, running in found.items() if not running}
    assert found and not (chapter / "run.json").exists() and not (chapter / "metrics.json").exists()
    rerun = run_tool("dvc", "repro", "ch7_omniplane", cwd=repo)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    for folder, running in found.items():
        assert (folder / "final.pt").is_file()  # the same training (same key), finished
        if running:
            assert not (folder / "last.pt").exists()
        else:
            assert (folder / "final.pt").stat().st_mtime_ns == finished_at[folder], f"{folder.name} was trained again"
    resumed = json.loads((chapter / "metrics.json").read_text())
    uninterrupted = json.loads((smoke_repo / "reports" / "ch7_omniplane" / "metrics.json").read_text())
    assert _without_timing(resumed) == _without_timing(uninterrupted)
