import os
from pathlib import Path

# `make test` runs the suite in two pytest-xdist workers: each is one job of one thread (torch reads
# OMP_NUM_THREADS at import, and the notebooks a worker runs inherit it), so together they fill two
# cores without oversubscribing them. A positive OMP_NUM_THREADS the caller set (make test-kernels) stays.
if os.environ.get("PYTEST_XDIST_WORKER") and not os.environ.get("OMP_NUM_THREADS", "").strip().isdigit():
    os.environ["OMP_NUM_THREADS"] = "1"

import pytest
import yaml
from repo_tools import REPO_ROOT, copy_repo, run_tool


# Session fixtures that take a minute or more to build and serve more than one test module.
SHARED_SESSION_FIXTURES = ("smoke_repo", "overfit")


def _uses_module_fixture(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    return info is not None and any(defs and defs[-1].scope == "module" for defs in info.name2fixturedefs.values())


def pytest_collection_modifyitems(config, items):
    """The xdist groups of ``--dist loadgroup``: every test of a shared session fixture (the smoke pipeline,
    the memorised segmenter) on one worker, which builds it once, and so the tests of a module with a
    module-scoped fixture (the trained networks of several modules); every other test goes on its own."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        names = getattr(item, "fixturenames", ())
        group = next((f for f in SHARED_SESSION_FIXTURES if f in names), None)
        if group is None and _uses_module_fixture(item):
            group = item.nodeid.split("::")[0]
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))


def pytest_report_header(config):
    """The torch kernel set and thread count: trained values differ between them (see `make test-kernels`)."""
    import torch

    forced = os.environ.get("ATEN_CPU_CAPABILITY")
    return f"torch {torch.__version__}: {torch.backends.cpu.get_cpu_capability()} kernels" + (
        f" (ATEN_CPU_CAPABILITY={forced})" if forced else " (this CPU's own)"
    ) + f", {torch.get_num_threads()} threads"


@pytest.fixture(scope="session", autouse=True)
def private_job_registry(tmp_path_factory):
    """The session's semstruct jobs (notebook kernels, CLI runs) count one another, not the user's other jobs."""
    os.environ["SEMSTRUCT_JOBS_DIR"] = str(tmp_path_factory.mktemp("jobs"))
    yield
    os.environ.pop("SEMSTRUCT_JOBS_DIR", None)


@pytest.fixture(autouse=True)
def no_thread_policy_left_behind():
    """A test that runs a CLI command in-process (which installs a thread policy) leaves none to the next test."""
    import torch

    from semstruct.core import threads

    n = torch.get_num_threads()
    yield
    if threads.installed() is not None:
        threads.uninstall()
        torch.set_num_threads(n)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture
def one_torch_thread():
    """Small tensors: a second intra-op thread only adds contention on the shared 2-core machine."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def smoke_repo(tmp_path_factory) -> Path:
    """A copy of the repository after `dvc repro` in the smoke profile: every chapter and the report, once per session."""
    repo = copy_repo(REPO_ROOT, tmp_path_factory.mktemp("smoke") / "repo")
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["profile"] = "smoke"
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    result = run_tool("dvc", "repro", cwd=repo)
    assert result.returncode == 0, result.stdout + result.stderr
    return repo
