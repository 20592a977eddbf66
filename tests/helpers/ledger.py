"""Checks every chapter's claims ledger must pass (imported by the notebook smoke tests)."""

import json

VERDICTS = {"reproduced", "contradicted", "inconclusive"}
FIELDS = {"id", "ref", "claim", "paper", "measured", "reproduced", "verdict", "note"}
OPTIONAL = {"sizing"}  # the paper's effect against the detectable one, where the claim gives it


def check_ledger(claims: list[dict]) -> dict[str, dict]:
    """Every claim has the ledger's fields, a verdict, and a ``reproduced`` that agrees with it.

    An inconclusive claim that was tested says in ``measured`` what effect its sample could
    detect; an untested one (``reproduced`` null) says why in its note. A claim may carry ``sizing``
    (the paper's effect against the detectable one, per part). Returns the claims by id.
    """
    for c in claims:
        assert FIELDS <= set(c) <= FIELDS | OPTIONAL, f"{c.get('id')}: fields {sorted(c)}"
        assert c["verdict"] in VERDICTS, f"{c['id']}: verdict {c['verdict']!r}"
        if c["reproduced"] is None:
            assert c["verdict"] == "inconclusive" and c["note"], c["id"]
        else:
            assert c["reproduced"] is (c["verdict"] == "reproduced"), c["id"]
            if c["verdict"] == "inconclusive":
                assert "detectable" in json.dumps(c["measured"], ensure_ascii=False), c["id"]
        for part in (c.get("sizing") or {}).values():
            assert {"paper_effect", "detectable", "decidable", "units", "units_needed"} <= set(part), c["id"]
    return {c["id"]: c for c in claims}
