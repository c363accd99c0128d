"""seeds/002 reproduced: every claim row of ``paper002.claims(quick=True)`` holds, except the
known differences listed here (each with its reason in the row)."""

from __future__ import annotations

import math

import pytest

from mpc_cueing.reproduce import Claim, paper002

#: Rows that do not hold, by the start of their claim text.
KNOWN = ("m1 = 415.98 kg and x_G1^2",)


@pytest.fixture(scope="module")
def rows() -> list[Claim]:
    return paper002.claims(quick=True)


def test_every_row_holds_or_says_why(rows: list[Claim]) -> None:
    assert len(rows) >= 10
    for r in rows:
        assert r.paper == "002" and r.method
        known = r.claim.startswith(KNOWN)
        if known:
            assert not r.holds and r.why, r.claim
        else:
            assert r.holds, (r.claim, r.paper_value, r.value, r.tolerance)
            assert not r.why, r.claim
    assert sum(r.claim.startswith(KNOWN) for r in rows) == len(KNOWN)


def test_rows_are_json_ready(rows: list[Claim]) -> None:
    import json

    for r in rows:
        d = json.loads(json.dumps(r.to_dict(), default=float))
        assert d["holds"] == r.holds
        if r.comparison != "true":
            assert math.isfinite(float(d["value"]))


def test_identified_values_are_the_papers(rows: list[Claim]) -> None:
    m2 = next(r for r in rows if r.claim.startswith("identified cabin mass"))
    assert m2.paper_value == 359.32 and m2.unit == "kg"
    assert m2.details["fit"]["rail"]["r2"] > 0.99
