"""docs/REPRODUCTION.md says what the code measures: every claim of jetgen/reproduction.py has
its row, with the thesis's side as the code states it, and the cheap rows, recomputed here,
come out as committed (measured numbers and verdict).  After a change that moves a number,
``make figures`` rewrites the report, and the diff shows what moved."""

import pytest

from jetgen import reproduction

REPORT = reproduction.Path(__file__).resolve().parents[1] / "docs" / "REPRODUCTION.md"
ROWS = reproduction.parse(REPORT.read_text())
CHEAP = [c for c in reproduction.CLAIMS if c.cheap]


def test_the_report_has_one_row_per_claim_in_the_codes_order_with_the_thesiss_side():
    assert list(ROWS) == [c.id for c in reproduction.CLAIMS]
    for c in reproduction.CLAIMS:
        assert ROWS[c.id][:5] == [c.id, c.what, c.line, c.scenario, c.thesis]
        assert ROWS[c.id][6].strip("*") in (reproduction.AGREES, reproduction.DIFFERS,
                                            reproduction.HARDWARE)  # fmt: skip


def test_the_report_keeps_the_claims_that_do_not_reproduce():
    """Issue 16: these stay in with their evidence."""
    differ = {i for i, cells in ROWS.items() if cells[6] == f"**{reproduction.DIFFERS}**"}
    assert {"4.4-prop4.2", "4.3-algorithm1", "5.4-fig5.6", "5.5-fig5.11", "5.5-pd-friction",
            "5.5-table5.3"} <= differ  # fmt: skip


@pytest.mark.parametrize("claim", CHEAP, ids=[c.id for c in CHEAP])
def test_a_cheap_row_recomputed_is_the_committed_row(claim):
    found = claim.measure()
    cells = ROWS[claim.id]
    assert (found.measured, f"**{found.verdict}**", found.why) == tuple(cells[5:8]), (
        "docs/REPRODUCTION.md is out of date: run make figures"
    )
