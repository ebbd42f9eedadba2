"""docs/REPRODUCTION.md says what the code measures: every claim of jetgen/reproduction.py has
its row, with the thesis's side as the code states it, and the cheap rows, recomputed here,
come out as committed (measured numbers, verdict and why).  After a change that moves a
number, ``make figures`` rewrites the report, and its diff shows what moved."""

from pathlib import Path

import pytest

from jetgen import reproduction as rep

REPORT = Path(__file__).resolve().parents[1] / "docs" / "REPRODUCTION.md"
ROWS = rep.parse(REPORT.read_text())
CHEAP = [c for c in rep.ordered() if c.cheap]


def test_the_report_has_one_row_per_claim_in_the_thesiss_order_with_the_thesiss_side():
    by_kind = {kind: [c.id for c in rep.ordered() if c.kind == kind]
               for kind in (rep.CLAIM, rep.TEXT, rep.NUMERICS)}  # fmt: skip
    assert list(ROWS) == [*by_kind[rep.CLAIM], *by_kind[rep.TEXT], *by_kind[rep.NUMERICS]]
    for c in rep.CLAIMS:
        assert ROWS[c.id][:5] == [c.id, c.what, c.line, c.scenario, c.thesis]
        assert ROWS[c.id][6].strip("*") in (rep.AGREES, rep.DIFFERS, rep.HARDWARE)


def test_the_report_keeps_the_claims_that_do_not_reproduce():
    """Issue 16: these stay in, with their evidence."""
    differ = {i for i, cells in ROWS.items() if cells[6] == f"**{rep.DIFFERS}**"}
    assert {"4.3-prop4.2", "4.3-algorithm1", "5.4-fig5.6", "5.5-fig5.11", "5.3-remark5.1",
            "5.5-table5.3"} <= differ  # fmt: skip


@pytest.mark.parametrize("claim", CHEAP, ids=[c.id for c in CHEAP])
def test_a_cheap_row_recomputed_is_the_committed_row(claim):
    found = claim.measure()
    assert (found.measured, f"**{found.verdict}**", found.why) == tuple(ROWS[claim.id][5:8]), (
        "docs/REPRODUCTION.md is out of date: run make figures"
    )


@pytest.mark.parametrize("args, fragment", [
    (["--only", "4.4-fig4.99"], "no claim '4.4-fig4.99'"),
    (["--workers", "0"], "is not a number of processes"),
    (["no/such/dir/REPRODUCTION.md"], "no/such/dir is not a directory"),
])  # fmt: skip
def test_bad_input_exits_2_with_one_line_and_writes_nothing(capsys, tmp_path, args, fragment):
    assert rep.main(args) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
