"""Progress bars: one final line in an executed notebook, a live bar on the runner's terminal."""

import io

import pytest

from semstruct.core import progress
from semstruct.core.progress import FinalLineBar, tqdm, trange


@pytest.fixture
def final_mode(monkeypatch):
    monkeypatch.setenv(progress.MODE_ENV, "final")
    monkeypatch.delenv(progress.TERMINAL_ENV, raising=False)
    progress.progress_mode.cache_clear()
    progress._terminal.cache_clear()
    yield
    progress.progress_mode.cache_clear()
    progress._terminal.cache_clear()


def test_final_mode_writes_one_line_per_loop(final_mode):
    out = io.StringIO()
    assert sum(1 for _ in tqdm(range(2000), desc="fit", file=out)) == 2000
    lines = out.getvalue().replace("\r", "\n").strip().splitlines()
    assert len(lines) == 1 and "fit" in lines[0] and "2000/2000" in lines[0] and "100%" in lines[0]


def test_final_mode_manual_updates_and_postfix(final_mode):
    out = io.StringIO()
    with tqdm(total=50, desc="train", file=out) as bar:
        for _ in range(50):
            bar.update()
            bar.set_postfix(loss=0.5)
    lines = out.getvalue().strip().splitlines()
    assert len(lines) == 1 and "50/50" in lines[0] and "loss=0.5" in lines[0]


def test_leave_false_and_disable_write_nothing(final_mode):
    out = io.StringIO()
    list(tqdm(range(10), file=out, leave=False))
    list(trange(10, file=out, disable=True))
    assert out.getvalue().strip() == ""


def test_live_bar_goes_to_the_named_terminal(final_mode, tmp_path, monkeypatch):
    terminal = tmp_path / "tty"
    terminal.touch()
    monkeypatch.setenv(progress.TERMINAL_ENV, str(terminal))
    out = io.StringIO()
    assert isinstance(bar := tqdm(total=3, desc="render", file=out, mininterval=0), FinalLineBar)
    for _ in range(3):
        bar.update()
    bar.close()
    progress._terminal().flush()
    assert "render" in terminal.read_text() and "3/3" in terminal.read_text()
    assert len(out.getvalue().strip().splitlines()) == 1


def test_mode_override_is_checked(monkeypatch):
    monkeypatch.setenv(progress.MODE_ENV, "fancy")
    progress.progress_mode.cache_clear()
    with pytest.raises(ValueError, match="SEMSTRUCT_PROGRESS='fancy'"):
        progress.progress_mode()
    monkeypatch.setenv(progress.MODE_ENV, "terminal")
    progress.progress_mode.cache_clear()
    assert progress.progress_mode() == "terminal"
    progress.progress_mode.cache_clear()


def test_a_papermill_notebook_holds_one_line_per_loop(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    papermill = pytest.importorskip("papermill")
    monkeypatch.delenv(progress.MODE_ENV, raising=False)
    monkeypatch.delenv(progress.TERMINAL_ENV, raising=False)
    source = (
        "import time\nfrom semstruct.core.progress import tqdm, trange\n"
        "for _ in tqdm(range(300), desc='outer'):\n    time.sleep(0.001)\n"
        "for _ in trange(5, desc='inner', leave=False):\n    pass\n"
        "with tqdm(total=200, desc='manual') as bar:\n    for _ in range(200):\n        bar.update(); time.sleep(0.001)\n"
    )
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source)])
    nbformat.write(notebook, tmp_path / "in.ipynb")
    papermill.execute_notebook(str(tmp_path / "in.ipynb"), str(tmp_path / "out.ipynb"), kernel_name="python3", progress_bar=False)
    outputs = nbformat.read(tmp_path / "out.ipynb", as_version=4).cells[0].outputs
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    lines = [line for line in text.replace("\r", "\n").splitlines() if line.strip()]
    assert "IProgress" not in text
    assert len(lines) == 2 and lines[0].startswith("outer: 100%") and lines[1].startswith("manual: 100%")
