"""reports/index.html: the report as a page with readable claims, thumbnails, and nothing loaded from a network."""

import json
import re

from semstruct.report.claims import Claim, write_claims, write_metrics
from semstruct.report.index_page import write_index
from semstruct.report.readme import render_readme
from semstruct.report.values import brief, effect_of, is_long


def _chapter(root):
    out = root / "reports" / "ch3_planarnerf"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "fig3_6_samples.png").write_bytes(b"png")
    nested = {"effect": {"F-score": "+0.592 [+0.424, +0.759], n=4"}, "per_method": {f"method {k}": {"fscore": {"mean_diff": 0.5919, "se": 0.0855}} for k in range(20)}}
    write_claims(out, [Claim("c1", "Table 3.3", "SS beats the baselines", {"F-score": {"PlanarRecon": 0.372, "PlanarNeRF-SS": 0.654}}, nested, True)])
    write_metrics(out, {"m": 1})
    (out / "run.json").write_text(json.dumps({"profile": "smoke", "seconds": 1.0, "finished": "2026-01-01T00:00:00+00:00"}))


def test_values_read_as_one_short_line():
    assert brief({"a": {"b": 0.123456, "c": "x"}, "d": [1, 2]}) == "a: b: 0.1235; c: x; d: 1, 2"
    assert len(brief("x" * 500)) == 110 and brief("x" * 500).endswith("…")
    assert effect_of({"effect": "+1 [0, 2]", "n": 3}) == "+1 [0, 2]" and effect_of(0.5) == 0.5
    assert is_long({"a": 1}) and not is_long(0.5)


def test_claims_table_shows_the_effect_and_hides_the_full_dict(tmp_path):
    _chapter(tmp_path)
    text = render_readme(tmp_path)
    row = next(line for line in text.splitlines() if line.startswith("| Table 3.3"))
    assert "F-score: +0.592 [+0.424, +0.759], n=4 <details><summary>all numbers</summary>" in row
    assert "PlanarRecon: 0.372; PlanarNeRF-SS: 0.654" in row
    shown = re.sub(r"<details>.*?</details>", "", row)
    assert len(shown) < 300 and "mean_diff" not in shown and "mean_diff" in row
    assert '<a href="ch3_planarnerf/figures/fig3_6_samples.png"><img src="ch3_planarnerf/figures/fig3_6_samples.png"' in text
    assert "[page](ch3_planarnerf/ch3_planarnerf.html)" in text
    assert "`RERUN_ANALYTICS=false .venv/bin/rerun reports/ch3_planarnerf/ch3_planarnerf.rrd`" in text


def test_index_page_renders_the_table_and_loads_nothing_remote(tmp_path):
    _chapter(tmp_path)
    page = write_index(tmp_path).read_text()
    assert page.startswith("<!DOCTYPE html>") and "<table>" in page and "<details><summary>all numbers</summary>" in page
    assert "<img src=\"ch3_planarnerf/figures/fig3_6_samples.png\"" in page
    assert "<script" not in page and not re.search(r"(src|href)=\"https?://", page)
