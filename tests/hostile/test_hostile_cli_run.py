"""Hostile arguments to ``semstruct run`` and ``semstruct report``: bad roots and parameter files stop before any output."""

import pytest

from hostile import assert_refused, run_cli, tree


@pytest.fixture
def root(tmp_path, repo_root):
    """A folder with the chapter notebooks' place and a copy of the repository's params.yaml."""
    (tmp_path / "params.yaml").write_text((repo_root / "params.yaml").read_text())
    return tmp_path


@pytest.mark.parametrize("command", [["run", "ch7_wireframes"], ["report"]])
def test_missing_or_wrong_root(tmp_path, command):
    (tmp_path / "file").write_text("")
    for root in ("nowhere", "file"):
        assert_refused(run_cli(tmp_path, *command, "--root", root), "--root", root)
    assert tree(tmp_path) == ["file"]


def test_missing_params_file(root):
    assert_refused(run_cli(root, "run", "ch7_wireframes", "--params", "none.yaml"), "--params", "none.yaml", "file not found")
    assert tree(root) == ["params.yaml"]


@pytest.mark.parametrize(
    ("edit", "names"),
    [
        (lambda t: t.replace("\n  iou_radius: 0.5\n", "\n  iou_radius: .inf\n"), ["ch7_wireframes.iou_radius = inf", "finite"]),
        (lambda t: t.replace("\n  iou_radius: 0.5\n", "\n  iou_radius: 0.5\n  iou_radius: 0.25\n"), ["params.yaml", "'iou_radius' appears twice", "line"]),
        (lambda t: t.replace("\n  rankings_csv: null\n", "\n  rankings_csv: data/rank.csv\n"), ["rankings_csv", "data/rank.csv"]),
        (lambda t: "# \xe9t\xe9\n" + t, ["params.yaml", "not UTF-8", "position"]),
    ],
)
def test_bad_params_stop_before_any_output(root, edit, names):
    text = (root / "params.yaml").read_text()
    edited = edit(text)
    assert edited != text
    if "\xe9" in edited:
        (root / "params.yaml").write_bytes(edited.encode("latin-1"))
    else:
        (root / "params.yaml").write_text(edited)
    (root / "notebooks").mkdir()
    (root / "notebooks" / "ch7_wireframes.ipynb").write_text("{}")
    result = run_cli(root, "run", "ch7_wireframes", "--root", ".")
    assert_refused(result, *names)
    assert not (root / "reports").exists()


@pytest.mark.parametrize("command", [["run", "ch7_wireframes"], ["report"]])
def test_unwritable_reports_folder_is_named_before_the_run(tmp_path, command):
    (tmp_path / "reports").write_text("a file where the reports folder belongs")
    result = run_cli(tmp_path, *command, "--root", ".")
    assert_refused(result, "--root", "reports is a file, not a folder")
    assert (tmp_path / "reports").read_text().startswith("a file")
