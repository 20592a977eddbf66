"""The runner's HTML page of an executed notebook: outputs and images embedded, no CDN script."""

import base64
import re

import nbformat

from semstruct.run import export_page

PNG = base64.b64encode(bytes.fromhex("89504e470d0a1a0a0000000d49484452000000010000000108060000001f15c4890000000d49444154789c6360000002000154a24f5d0000000049454e44ae426082")).decode()


def test_export_page_embeds_outputs_and_loads_nothing_remote(tmp_path):
    cell = nbformat.v4.new_code_cell("x", outputs=[
        nbformat.v4.new_output("display_data", data={"image/png": PNG, "text/plain": "<Figure>"}),
        nbformat.v4.new_output("stream", name="stdout", text="fit: 100%|##########| 3/3\n"),
    ])
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# Chapter $x^2$"), cell])
    nbformat.write(notebook, tmp_path / "ch.ipynb")
    page = export_page(tmp_path / "ch.ipynb").read_text()
    assert (tmp_path / "ch.html").is_file()
    assert f"data:image/png;base64,{PNG}" in page and "fit: 100%" in page and "Chapter" in page
    assert not re.search(r"<script[^>]*src=", page) and "cdnjs" not in page and "unpkg" not in page
