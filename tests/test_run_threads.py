"""A notebook kernel started by ``semstruct run`` follows ``runtime.threads`` (semstruct.core.threads)."""

import json
import shutil
import subprocess
import sys

import nbformat
import pytest
import yaml

from semstruct.core import threads
from semstruct.run import run_chapter

# The kernel reports what it runs with: its torch threads, the jobs it counts (itself among
# them) and the OpenMP pool size it started with.
_PROBE = """
import json, os
import semstruct  # the first import installs the policy from SEMSTRUCT_THREADS
import torch
from semstruct.core import threads
from semstruct.core.runtime import current
current()
live = sorted(threads.JobRegistry().live())
out = os.path.join(output_dir, "")
report = {"threads": torch.get_num_threads(), "live": live, "pid": os.getpid(), "omp": os.environ.get("OMP_NUM_THREADS"),
          "cores": threads.usable_cores(), "setting": threads.installed().setting}
json.dump(report, open(out + "metrics.json", "w"))
json.dump([], open(out + "claims.json", "w"))
"""


@pytest.fixture
def probe_root(tmp_path, repo_root, monkeypatch):
    """A repository root whose ch7_wireframes notebook is the probe above, with a private job registry."""
    monkeypatch.setenv(threads.JOBS_DIR_ENV, str(tmp_path / "jobs"))
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)  # else `auto` yields to it
    root = tmp_path / "repo"
    (root / "notebooks").mkdir(parents=True)
    shutil.copy(repo_root / "params.yaml", root / "params.yaml")
    parameters = nbformat.v4.new_code_cell('output_dir = "reports/ch7_wireframes"')
    parameters.metadata["tags"] = ["parameters"]
    notebook = nbformat.v4.new_notebook(cells=[parameters, nbformat.v4.new_code_cell(_PROBE)])
    notebook.metadata.update(kernelspec={"name": "python3", "display_name": "Python 3", "language": "python"},
                             language_info={"name": "python"})
    nbformat.write(notebook, root / "notebooks" / "ch7_wireframes.ipynb")
    return root


def _set_threads(root, value):
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["runtime"]["threads"] = value
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))


def test_a_kernel_of_semstruct_run_takes_its_share_beside_another_job(probe_root):
    other = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        threads.JobRegistry().register(other.pid)  # a job already running
        run_chapter("ch7_wireframes", root=probe_root, progress=False)
    finally:
        other.stdin.close()
        other.wait()
    report = json.loads((probe_root / "reports" / "ch7_wireframes" / "metrics.json").read_text())
    assert report["setting"] == "auto"
    assert report["live"] == sorted([other.pid, report["pid"]])  # the kernel registered itself as the second job
    assert report["threads"] == threads.share(report["cores"], 2)
    assert report["omp"] == str(threads.share(report["cores"], 2))
    assert threads.JobRegistry().live() == set()  # the kernel unregistered when it ended


def test_a_fixed_thread_count_reaches_the_kernel(probe_root):
    _set_threads(probe_root, 3)
    run_chapter("ch7_wireframes", root=probe_root, progress=False)
    report = json.loads((probe_root / "reports" / "ch7_wireframes" / "metrics.json").read_text())
    assert (report["setting"], report["threads"], report["omp"]) == (3, 3, "3")
