import json
from dataclasses import asdict

import numpy as np
import pytest

from semstruct.report.claims import Claim, read_claims, write_claims, write_metrics
from semstruct.report.readme import render_readme
from semstruct.stats import paired, two_rates


def test_claims_round_trip_and_numpy_values(tmp_path):
    claims = [
        Claim("a", "Fig. 7.6", "metrics disagree", "differs", np.float64(0.5), np.bool_(True), "note"),
        Claim("b", "§7.2.4", "rank 1", 0.9, [np.int64(1), 2], None),
    ]
    path = write_claims(tmp_path, claims)
    rows = json.loads(path.read_text())
    assert rows[0]["reproduced"] is True and rows[0]["measured"] == 0.5
    assert rows[1]["reproduced"] is None and rows[1]["measured"] == [1, 2]
    back = read_claims(path)
    assert [c.id for c in back] == ["a", "b"]
    assert [c.verdict for c in back] == ["reproduced", "inconclusive"] and rows[0]["verdict"] == "reproduced"


def test_verdict_and_reproduced_cannot_disagree():
    with pytest.raises(ValueError, match="claim x: reproduced=True disagrees with verdict 'contradicted'"):
        Claim("x", "r", "c", 1, 1, True, verdict="contradicted")
    with pytest.raises(ValueError, match="claim x: reproduced=False disagrees with verdict 'reproduced'"):
        Claim("x", "r", "c", 1, 1, False, verdict="reproduced")
    with pytest.raises(ValueError, match="claim x: reproduced=False needs verdict='contradicted' or 'inconclusive'"):
        Claim("x", "r", "c", 1, 1, False)
    with pytest.raises(ValueError, match="untested claim .* has verdict 'inconclusive'"):
        Claim("x", "r", "c", 1, 1, None, verdict="contradicted")
    with pytest.raises(ValueError, match="verdict must be one of reproduced, contradicted, inconclusive, got 'yes'"):
        Claim("x", "r", "c", 1, 1, True, verdict="yes")
    assert Claim("x", "r", "c", 1, 1, False, verdict="inconclusive").verdict == "inconclusive"


def test_claim_constructors_derive_verdict_and_measured():
    up = paired([1.8, 2.0, 2.2], [0.0, 0.0, 0.0], "higher")
    down = paired([1.8, 2.0, 2.2], [0.0, 0.0, 0.0], "lower")
    one = paired([1.0], [0.0], "higher")
    c = Claim.from_comparison("a", "r", "c", 1, up, "note")
    assert (c.verdict, c.reproduced, c.measured) == ("reproduced", True, up.text())
    c = Claim.from_comparison("b", "r", "c", 1, {"A": up, "B": down})
    assert (c.verdict, c.reproduced) == ("contradicted", False) and c.measured == {"A": up.text(), "B": down.text()}
    c = Claim.from_comparison("c", "r", "c", 1, {"A": up, "B": one}, context={"rooms": 3})
    assert (c.verdict, c.reproduced) == ("inconclusive", False) and c.measured["rooms"] == 3
    assert "detectable |effect| > inf" in c.measured["effect"]["B"]
    assert Claim.from_comparison("d", "r", "c", 1, two_rates(10, 10, 0, 10, "higher")).verdict == "reproduced"
    c = Claim.from_property("e", "r", "c", 1, 0.5, False, "exact property of a fixed input")
    assert (c.verdict, c.reproduced) == ("contradicted", False)
    with pytest.raises(ValueError, match="needs a note"):
        Claim.from_property("e", "r", "c", 1, 0.5, True, "")
    c = Claim.untested("f", "r", "c", 1, "no data", "no corrupted pool")
    assert (c.verdict, c.reproduced) == ("inconclusive", None)


def test_a_claim_over_trainings_is_decided_only_where_every_training_decides_it_alike():
    up = paired([1.8, 2.0, 2.2], [0.0, 0.0, 0.0], "higher")
    down = paired([1.8, 2.0, 2.2], [0.0, 0.0, 0.0], "lower")
    one = paired([1.0], [0.0], "higher")
    c = Claim.from_trainings("a", "r", "c", 1, {"seed 0": up, "seed 1": up}, "note", context={"rooms": 3})
    assert (c.verdict, c.reproduced) == ("reproduced", True)
    assert c.measured == {"effect": {"seed 0": up.text(), "seed 1": up.text()}, "rooms": 3}
    # each training's parts combine as in from_comparison: seed 1 is contradicted by its part B
    c = Claim.from_trainings("b", "r", "c", 1, {"seed 0": {"A": down}, "seed 1": {"A": up, "B": down}})
    assert (c.verdict, c.reproduced) == ("contradicted", False) and c.measured["seed 1"] == {"A": up.text(), "B": down.text()}
    for trainings in ({"seed 0": up, "seed 1": one}, {"seed 0": up, "seed 1": down}):
        assert Claim.from_trainings("c", "r", "c", 1, trainings).verdict == "inconclusive"
    with pytest.raises(ValueError, match="claim d: no trainings to decide on"):
        Claim.from_trainings("d", "r", "c", 1, {})


def test_a_claim_over_trainings_sizes_each_training_against_the_paper_effect():
    small = paired([0.1, -0.1, 0.2, 0.0], 0.0, "higher")
    tight = paired([0.3, 0.31, 0.29], 0.0, "higher")
    c = Claim.from_trainings("s", "r", "c", 1, {"seed 0": {"set A": small, "set B": tight}, "seed 1": {"set A": tight, "set B": tight}},
                             paper_effect={"set A": 0.5, "set B": 0.3})
    assert set(c.sizing) == {"seed 0 set A", "seed 0 set B", "seed 1 set A", "seed 1 set B"}
    assert c.sizing["seed 0 set A"] == Claim.from_comparison("x", "r", "c", 1, {"set A": small}, paper_effect={"set A": 0.5}).sizing["set A"]
    one = Claim.from_trainings("t", "r", "c", 1, {"seed 0": small}, paper_effect=0.05)
    assert set(one.sizing) == {"seed 0"} and one.sizing["seed 0"]["units"] == 4
    assert Claim.from_trainings("u", "r", "c", 1, {"seed 0": small}).sizing is None


def test_read_claims_derives_verdict_of_an_old_ledger(tmp_path):
    old = [{"id": i, "ref": "r", "claim": "c", "paper": 1, "measured": 1, "reproduced": r, "note": ""} for i, r in (("a", True), ("b", False), ("c", None))]
    (tmp_path / "claims.json").write_text(json.dumps(old))
    back = read_claims(tmp_path / "claims.json")
    assert [(c.reproduced, c.verdict) for c in back] == [(True, "reproduced"), (False, "inconclusive"), (None, "inconclusive")]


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
    write_claims(out, [Claim("c1", "Fig. 7.6", "claim one", "x", "y", True), Claim("c2", "§7.2.4", "claim | two", 0.9, 0.4, False, verdict="contradicted"),
                       Claim("c3", "§7.2.5", "claim three", 1, 2, False, verdict="inconclusive")])
    write_metrics(out, {"m": 1})
    (out / "run.json").write_text(json.dumps({"profile": "smoke", "seconds": 12.3, "finished": "2026-01-01T00:00:00+00:00"}))
    return out


def test_readme_lists_claims_counts_and_links(tmp_path):
    _finished_chapter(tmp_path)
    text = render_readme(tmp_path)
    assert "Claims reproduced: **1 / 3**" in text
    assert "verdicts: 1 reproduced · 1 contradicted · 1 inconclusive" in text
    assert "| ref | claim | paper | measured | verdict | note |" in text
    assert "| Fig. 7.6 | claim one | x | y | reproduced |" in text
    assert "claim \\| two" in text and "| **contradicted** |" in text and "| inconclusive |" in text
    assert "[fig7_6_example](ch7_wireframes/figures/fig7_6_example.png)" in text
    assert ".venv/bin/rerun reports/ch7_wireframes/ch7_wireframes.rrd" in text
    assert "Profile `smoke`" in text


def test_readme_marks_failed_and_missing_chapters(tmp_path):
    assert "Not run yet" in render_readme(tmp_path)
    out = tmp_path / "reports" / "ch7_wireframes"
    out.mkdir(parents=True)
    (out / "FAILED.txt").write_text("ch7_wireframes: cell 3 failed: ValueError: boom\n")
    assert "**Last run failed**: ch7_wireframes: cell 3 failed: ValueError: boom" in render_readme(tmp_path)


def test_sizing_says_whether_the_paper_effect_was_detectable():
    from semstruct.report.readme import claims_table

    small = paired([0.1, -0.1, 0.2, 0.0], 0.0, "higher")
    c = Claim.from_comparison("s", "Table 9.9", "x beats y", "0.05", small, "note", paper_effect=0.05)
    size = c.sizing[""]
    assert size["decidable"] is False and size["detectable"] == pytest.approx(small.margin, abs=1e-4)
    assert size["units_needed"] == small.units_for(0.05) and size["units"] == 4
    assert "about" in claims_table([c]) and "would decide it" in claims_table([c])
    parts = {"set A": small, "set B": paired([0.3, 0.31, 0.29], 0.0, "higher")}
    c2 = Claim.from_comparison("p", "r", "c", "p", parts, "n", paper_effect={"set A": 0.5, "set B": 0.3})
    assert c2.sizing["set A"]["decidable"] is True and c2.verdict == "inconclusive"
    with pytest.raises(ValueError, match="paper_effect names parts that are not compared: set C"):
        Claim.from_comparison("p", "r", "c", "p", parts, "n", paper_effect={"set C": 0.1})
    # the ledger round-trips the sizing
    assert Claim(**json.loads(json.dumps(asdict(c2)))).sizing == c2.sizing


def test_overview_adds_up_times_and_verdicts_against_the_budgets(tmp_path):
    from semstruct.chapters import CHAPTERS

    _finished_chapter(tmp_path)  # ch7_wireframes, smoke, 12.3 s
    out = tmp_path / "reports" / "ch7_omniplane"
    out.mkdir(parents=True)
    write_claims(out, [Claim("d1", "§7.1", "x", 1, 2, True)])
    slow = CHAPTERS["ch7_omniplane"].budget_seconds["smoke"] + 1
    (out / "run.json").write_text(json.dumps({"profile": "smoke", "seconds": slow, "finished": "2026-01-01T00:00:00+00:00"}))
    text = render_readme(tmp_path)
    assert "| ch7_wireframes | smoke | 12 | 60 | yes | 1 | 1 | 1 |" in text
    assert f"| ch7_omniplane | smoke | {slow:.0f} | 60 | **no** | 1 | 0 | 0 |" in text
    assert "| ch2_uniplane | not run |" in text
    assert "| **all** | | | | | **2** | **1** | **1** |" in text
    assert f"smoke: 2 chapters in {(12.3 + slow) / 60:.1f} min (budget 10 min: within)" in text


def test_a_comparison_without_spread_is_not_called_decidable():
    flat = paired([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], "higher")
    c = Claim.from_comparison("z", "r", "c", "p", flat, "n", paper_effect=0.1)
    assert c.verdict == "inconclusive" and c.sizing[""]["decidable"] is False and c.sizing[""]["units_needed"] is None
