"""docs/REPRODUCTION.md says what the code measures: every claim of jetgen/reproduction.py has
its row, with the thesis's side as the code states it, and the cheap rows, recomputed here,
come out as committed (measured numbers, verdict and why).  After a change that moves a
number, ``make figures`` rewrites the report, and its diff shows what moved."""

import re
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


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _unit(text: str) -> float:
    """One unit in the last digit a number is printed with: 2.9 -> 0.1, 1.2e-05 -> 1e-06."""
    mantissa, _, exponent = text.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def same_text(found: str, committed: str) -> bool:
    """Equal words, and numbers equal to within one unit of their last printed digit: a value
    near a rounding boundary (a loop through encoder quantization and stick-slip moves by 1e-9
    relative between libm or BLAS builds) may print either way, nothing more (a count, too,
    may move by one)."""
    if NUMBER.sub("#", found) != NUMBER.sub("#", committed):
        return False
    pairs = zip(NUMBER.findall(found), NUMBER.findall(committed), strict=True)
    return all(abs(float(a) - float(b)) <= 1.01 * max(_unit(a), _unit(b)) for a, b in pairs)


def test_the_comparison_allows_a_last_digit_and_nothing_else():
    assert same_text("2.9 / 3.3 mm, 1.2e-05 m", "3 / 3.3 mm, 1.3e-05 m")
    assert not same_text("2.9 mm", "3.1 mm") and not same_text("0.0108 m", "0.0118 m")
    assert not same_text("71 jumps", "71 jump") and not same_text("4 of 8", "4 of 10")


@pytest.mark.parametrize("claim", CHEAP, ids=[c.id for c in CHEAP])
def test_a_cheap_row_recomputed_is_the_committed_row(claim):
    found = claim.measure()
    measured, verdict, why = ROWS[claim.id][5:8]
    stale = "docs/REPRODUCTION.md is out of date: run make figures"
    assert f"**{found.verdict}**" == verdict, stale
    assert same_text(found.measured, measured), (found.measured, stale)
    assert same_text(found.why, why), (found.why, stale)


@pytest.mark.parametrize("args, fragment", [
    (["--only", "4.4-fig4.99"], "no claim '4.4-fig4.99'"),
    (["--workers", "0"], "is not a number of processes"),
    (["no/such/dir/REPRODUCTION.md"], "no/such/dir is not a directory"),
    (["."], "is a directory, not a file"),
])  # fmt: skip
def test_bad_input_exits_2_with_one_line_and_writes_nothing(capsys, tmp_path, args, fragment):
    assert rep.main(args) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1
