"""Every registered paper's claims, in the quick form, against their tolerances; the
``papers`` command once."""

from __future__ import annotations

import json

import pytest

from mpc_cueing.cli import main
from mpc_cueing.reproduce.claims import Claim
from mpc_cueing.reproduce.registry import PAPERS, claims_of, parse_papers

#: (paper, claim text prefix) of the rows known not to hold; each must say why.
KNOWN_DIFFERENCES = {
    ("000", "Fig. 6: the roll canal is flat from 0 rad/s"),
}


def _known(c: Claim) -> bool:
    return any(c.paper == p and c.claim.startswith(prefix) for p, prefix in KNOWN_DIFFERENCES)


#: papers whose claims are checked, with their own known differences and more, in their own
#: test module (tests/test_paper002.py, tests/test_paper003.py): not run twice
OWN_TESTS = {"002", "003"}


def test_every_registered_paper_is_checked() -> None:
    assert OWN_TESTS <= set(PAPERS)


@pytest.mark.parametrize("paper", sorted(set(PAPERS) - OWN_TESTS))
def test_claims_hold_or_say_why(paper: str, tmp_path) -> None:
    rows = claims_of(paper, quick=True, figures=tmp_path)
    assert rows, f"paper {paper} returned no claims"
    for c in rows:
        assert isinstance(c, Claim) and c.paper == paper
        if _known(c):
            assert not c.holds, f"{c.claim}: listed as a known difference but it holds now"
            assert c.why.strip(), f"{c.claim}: a known difference needs a why"
        else:
            assert c.holds, (f"paper {paper}: {c.claim}: {c.value} vs {c.paper_value} "
                             f"({c.comparison}, tol {c.tolerance}) does not hold; {c.why}")
        if c.figure:
            assert (tmp_path / c.figure).stat().st_size > 0
        json.dumps(c.to_dict(), default=float)


def test_parse_papers_rejects_unknown() -> None:
    assert parse_papers("0,001") == ["000", "001"]
    with pytest.raises(ValueError, match="unknown paper '999'"):
        parse_papers("999")


def test_papers_command_writes_the_report(tmp_path, capsys) -> None:
    out = tmp_path / "rep"
    rc = main(["papers", "--quick", "--paper", "001", "--output-dir", str(out)])
    assert rc == 0
    doc = json.loads((out / "papers.json").read_text())
    rows = doc["papers"]["001"]["claims"]
    assert rows and all({"paper_value", "value", "holds", "why"} <= set(r) for r in rows)
    md = (out / "papers.md").read_text()
    assert md.count("\n| 001 |") == len(rows)
    assert "claims hold" in capsys.readouterr().err


def test_papers_command_unknown_paper_is_a_one_line_error(tmp_path, capsys) -> None:
    rc = main(["papers", "--paper", "7", "--output-dir", str(tmp_path)])
    assert rc == 2
    assert "unknown paper" in capsys.readouterr().err
