"""Run a chapter notebook with papermill: ``semstruct run <chapter>``.

The runner validates ``params.yaml`` first (a bad file stops the run before anything is
written), then executes ``notebooks/<chapter>.ipynb`` with the merged parameters injected
into ``reports/<chapter>/<chapter>.ipynb``. The ``runtime`` section (device, precision,
threads) reaches the kernel as environment variables (:func:`semstruct.core.runtime.environment`),
with ``reports/<chapter>/checkpoints`` as the checkpoint store: that folder survives a rerun,
so a finished training is loaded instead of retrained and a killed one resumes. A run is complete when ``run.json`` exists
beside the notebook. A failing cell leaves the executed notebook for reading, a
``FAILED.txt`` naming the cell, and no ``run.json``/``metrics.json``/``claims.json``, so nothing
looks finished.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from semstruct import __version__
from semstruct.chapters import CHAPTERS
from semstruct.config import chapter_params, load_params_file, runtime_params
from semstruct.core.atomic import atomic_outputs
from semstruct.core.progress import terminal_env
from semstruct.core.runtime import environment

COMPLETION_FILES = ("run.json", "metrics.json", "claims.json")

# nbconvert's lab page without the scripts it loads from a CDN (require.js, MathJax, mermaid,
# the widget renderer): the page then opens with no network. Figures are embedded PNGs already.
_OFFLINE_PAGE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js -%}{%- endblock html_head_js -%}
{%- block jupyter_widgets -%}{%- endblock jupyter_widgets -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
"""
OUTPUT_SUBDIRS = ("figures", "tables", "plots")
CHECKPOINTS = "checkpoints"


class ChapterFailed(RuntimeError):
    """A cell of a chapter notebook raised; the message names the cell and the error."""


@dataclass(frozen=True)
class RunResult:
    chapter: str
    profile: str
    notebook: Path
    seconds: float


def output_dir(root: Path, chapter: str) -> Path:
    """``<root>/reports/<chapter>``: where a chapter writes everything it produces."""
    return root / "reports" / chapter


def _fresh_dir(path: Path) -> None:
    # DVC removes declared outputs before a stage runs, but a direct `semstruct run` must not
    # mix files of an earlier run (another profile, say) with this one's. The checkpoint
    # store stays: its trainings are keyed by their configuration, so none is reused wrongly.
    if path.exists():
        for child in path.iterdir():
            if child.name == CHECKPOINTS:
                continue
            if child.is_dir() and not child.is_symlink():
                shutil.rmtree(child)
            else:
                child.unlink()
    for sub in (*OUTPUT_SUBDIRS, CHECKPOINTS):
        (path / sub).mkdir(parents=True, exist_ok=True)


@contextmanager
def _environment(variables: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``variables`` set (the papermill kernel inherits it), restored afterwards."""
    saved = {name: os.environ.get(name) for name in variables}
    os.environ.update(variables)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def export_page(notebook: Path) -> Path:
    """Write an executed notebook as a self-contained HTML page beside it (``<chapter>.html``).

    nbconvert's lab template with images embedded and none of its CDN scripts, so the page
    needs no network to open.

    Parameters
    ----------
    notebook : Path
        the executed ``.ipynb``.

    Returns
    -------
    Path
        the page.
    """
    import jinja2
    import nbformat
    from nbconvert import HTMLExporter

    exporter = HTMLExporter(
        template_file="offline.html.j2", extra_loaders=[jinja2.DictLoader({"offline.html.j2": _OFFLINE_PAGE})], embed_images=True
    )
    body, _ = exporter.from_notebook_node(nbformat.read(notebook, as_version=4))
    page = notebook.with_suffix(".html")
    with atomic_outputs(page) as (partial,):
        partial.write_text(body, encoding="utf-8")
    return page


def run_chapter(
    chapter: str,
    *,
    root: str | Path = ".",
    profile: str | None = None,
    params_file: str | Path | None = None,
    progress: bool = True,
) -> RunResult:
    """Validate parameters and execute one chapter notebook.

    Parameters
    ----------
    chapter : str
        a key of :data:`semstruct.chapters.CHAPTERS`.
    root : str or Path, optional
        the repository root; the notebook runs with this as working directory.
    profile : str, optional
        overrides the ``profile`` of ``params.yaml``.
    params_file : str or Path, optional
        defaults to ``<root>/params.yaml``.
    progress : bool, optional
        show papermill's per-cell progress bar.

    Raises
    ------
    ParamsError
        the parameters are invalid (nothing is written).
    ChapterFailed
        a cell raised (the executed notebook and ``FAILED.txt`` are left).
    """
    import papermill
    from papermill.exceptions import PapermillExecutionError

    root = Path(root).resolve()
    raw = load_params_file(params_file or root / "params.yaml")
    active, params = chapter_params(raw, chapter, profile, root)
    runtime = runtime_params(raw, active, root)
    notebook_in = root / CHAPTERS[chapter].notebook
    if not notebook_in.is_file():
        raise FileNotFoundError(f"{notebook_in}: chapter notebook not found")

    # Under torchrun (`semstruct train`) every rank runs the notebook, its trainings in DDP;
    # rank 0 writes the chapter's outputs, the others a scratch copy that is removed.
    rank = int(os.environ.get("RANK", "0"))
    checkpoints = output_dir(root, chapter) / CHECKPOINTS
    out = output_dir(root, chapter) if rank == 0 else root / "reports" / ".ranks" / chapter / f"rank{rank}"
    _fresh_dir(out)
    notebook_out = out / f"{chapter}.ipynb"
    injected: dict[str, Any] = {**params, "profile": active, "output_dir": str(out.relative_to(root))}
    started = time.perf_counter()
    kernel_env = environment(
        runtime["device"], runtime["precision"], runtime["threads"], checkpoints, runtime["checkpoint_every_s"]
    )
    kernel_env |= terminal_env()  # the kernel draws its live bars on this terminal
    try:
        with _environment(kernel_env):
            papermill.execute_notebook(
                str(notebook_in),
                str(notebook_out),
                parameters=injected,
                kernel_name="python3",
                cwd=str(root),
                progress_bar=progress,
            )
    except PapermillExecutionError as err:
        message = (
            f"{chapter}: cell {err.cell_index} (execution count {err.exec_count}) failed: "
            f"{err.ename}: {err.evalue}\nexecuted notebook left for reading: {notebook_out}"
        )
        for name in COMPLETION_FILES:
            (out / name).unlink(missing_ok=True)
        (out / "FAILED.txt").write_text(message + "\n\n" + "".join(err.traceback) + "\n")
        raise ChapterFailed(message) from None
    finally:
        if rank:
            shutil.rmtree(out, ignore_errors=True)
            for folder in (out.parent, out.parent.parent):  # reports/.ranks/<chapter>, reports/.ranks
                try:
                    folder.rmdir()  # only when empty; another rank may still use it or have removed it
                except OSError:
                    pass
    seconds = time.perf_counter() - started
    if rank:
        return RunResult(chapter, active, notebook_out, seconds)
    export_page(notebook_out)
    missing = [name for name in COMPLETION_FILES[1:] if not (out / name).is_file()]
    if missing:
        raise ChapterFailed(f"{chapter}: the notebook finished without writing {', '.join(missing)} in {out}")
    record = {
        "chapter": chapter,
        "profile": active,
        "seconds": round(seconds, 2),
        "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "semstruct": __version__,
        "python": sys.version.split()[0],
        "params": params,
        "runtime": runtime,
    }
    # run.json marks the run complete, so it must never exist half-written.
    with atomic_outputs(out / "run.json") as (partial,):
        partial.write_text(json.dumps(record, indent=2) + "\n")
    return RunResult(chapter, active, notebook_out, seconds)
