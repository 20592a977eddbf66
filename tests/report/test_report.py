import json

import numpy as np
import pytest

from semstruct.report.claims import Claim, read_claims, write_claims, write_metrics
from semstruct.report.readme import render_readme


def test_claims_round_trip_and_numpy_values(tmp_path):
    claims = [
        Claim("a", "Fig. 7.6", "metrics disagree", "differs", np.float64(0.5), np.bool_(True), "note"),
        Claim("b", "§7.2.4", "rank 1", 0.9, [np.int64(1), 2], None),
    ]
    path = write_claims(tmp_path, claims)
    rows = json.loads(path.read_text())
    assert rows[0]["reproduced"] is True and rows[0]["measured"] == 0.5
    assert rows[1]["reproduced"] is None and rows[1]["measured"] == [1, 2]
    assert [c.id for c in read_claims(path)] == ["a", "b"]


def test_claim_ids_must_be_unique(tmp_path):
    with pytest.raises(ValueError, match="repeated: x"):
        write_claims(tmp_path, [Claim("x", "r", "c", 1, 1, True), Claim("x", "r", "c", 1, 1, True)])


def test_metrics_must_be_finite_numbers(tmp_path):
    path = write_metrics(tmp_path, {"a": np.float32(1.5), "group": {"b": 2}})
    assert json.loads(path.read_text()) == {"a": 1.5, "group": {"b": 2}}
    with pytest.raises(ValueError, match="metric group.c = nan: must be finite"):
        write_metrics(tmp_path, {"group": {"c": float("nan")}})
    with pytest.raises(ValueError, match="metric d = 'x': must be a number"):
        write_metrics(tmp_path, {"d": "x"})


def _finished_chapter(root, chapter="ch7_wireframes"):
    out = root / "reports" / chapter
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "fig7_6_example.png").write_bytes(b"png")
    write_claims(out, [Claim("c1", "Fig. 7.6", "claim one", "x", "y", True), Claim("c2", "§7.2.4", "claim | two", 0.9, 0.4, False)])
    write_metrics(out, {"m": 1})
    (out / "run.json").write_text(json.dumps({"profile": "smoke", "seconds": 12.3, "finished": "2026-01-01T00:00:00+00:00"}))
    return out


def test_readme_lists_claims_counts_and_links(tmp_path):
    _finished_chapter(tmp_path)
    text = render_readme(tmp_path)
    assert "Claims reproduced: **1 / 2**" in text
    assert "| Fig. 7.6 | claim one | x | y | yes |" in text
    assert "claim \\| two" in text and "**no**" in text
    assert "[fig7_6_example](ch7_wireframes/figures/fig7_6_example.png)" in text
    assert ".venv/bin/rerun reports/ch7_wireframes/ch7_wireframes.rrd" in text
    assert "Profile `smoke`" in text


def test_readme_marks_failed_and_missing_chapters(tmp_path):
    assert "Not run yet" in render_readme(tmp_path)
    out = tmp_path / "reports" / "ch7_wireframes"
    out.mkdir(parents=True)
    (out / "FAILED.txt").write_text("ch7_wireframes: cell 3 failed: ValueError: boom\n")
    assert "**Last run failed**: ch7_wireframes: cell 3 failed: ValueError: boom" in render_readme(tmp_path)
