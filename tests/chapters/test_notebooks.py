"""Static checks of the chapter notebooks as committed."""

import json

import pytest

from semstruct.chapters import CHAPTERS

NOTEBOOKS = sorted(CHAPTERS)


@pytest.mark.parametrize("chapter", NOTEBOOKS)
def test_notebook_is_committed_without_outputs_and_with_cell_ids(repo_root, chapter):
    nb = json.loads((repo_root / CHAPTERS[chapter].notebook).read_text())
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            assert not cell.get("outputs"), f"{chapter}: cell {i} has outputs"
            assert cell.get("execution_count") is None, f"{chapter}: cell {i} has an execution count"
    ids = [cell.get("id") for cell in nb["cells"]]
    assert None not in ids and len(set(ids)) == len(ids), f"{chapter}: every cell needs its own id (nbformat 4.5)"


@pytest.mark.parametrize("chapter", NOTEBOOKS)
def test_first_code_cell_is_tagged_parameters_and_lists_every_parameter(repo_root, chapter):
    nb = json.loads((repo_root / CHAPTERS[chapter].notebook).read_text())
    first = next(c for c in nb["cells"] if c["cell_type"] == "code")
    assert "parameters" in first["metadata"].get("tags", [])
    source = "".join(first["source"])
    names = set(CHAPTERS[chapter].params_model.model_fields) | {"profile", "output_dir"}
    missing = [n for n in sorted(names) if f"{n} =" not in source]
    assert not missing, f"{chapter}: parameters cell does not define {missing}"
