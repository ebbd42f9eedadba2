"""make check-c's checks, in make test: every generated controller under gcc, clang and
arm-none-eabi-gcc with -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Wcast-qual -Werror, gcc
-fanalyzer, the Cortex-M0 stack of step and init within its bound, and what the Cortex-M0
object calls (a fixed build nothing, a float build nothing in double); cppcheck's MISRA
findings as the deviation record docs/MISRA.md lists them, for one controller of each kind in
every variant (all of them: make check-c, about 16 minutes on 2 cores, SpiderCrane's long fixed
steps taking cppcheck minutes)."""

import functools
import shutil
from collections import Counter
from pathlib import Path

import pytest

from jetgen import checkc

ROOT = Path(__file__).resolve().parents[1]
TARGETS = checkc.targets(ROOT)
# Every template and the fixed-point library, the robot's hybrid logic and a crane's floor.
MISRA = {f"{s}/{v}" for s in ("linear2/jsc", "unicycle/jsc-switching", "overhead-crane/jsc")
         for v in ("double", "float", "fixed")}  # fmt: skip


@functools.cache
def _checked(directory: Path, misra: bool) -> checkc.Result:
    return checkc.check_one(directory, misra=misra)


def _name(directory: Path) -> str:
    return str(directory.relative_to(ROOT / "generated"))


@pytest.mark.parametrize("directory", TARGETS, ids=[_name(d) for d in TARGETS])
def test_the_generated_c_passes_the_strict_compilers_the_analyzer_and_the_stack_bound(directory):
    name = _name(directory)
    result = _checked(directory, misra=name in MISRA)
    assert result.errors == []
    prefix = next(directory.glob("*.c")).stem
    assert set(result.stack) == {f"{prefix}_step", f"{prefix}_init"}
    assert all(0 < n <= checkc.STACK_BOUND for n in result.stack.values())
    if name in MISRA:
        assert checkc.compare_targets({name: result.misra}, ROOT / checkc.RECORD) == []


@pytest.mark.parametrize("directory", TARGETS, ids=[_name(d) for d in TARGETS])
def test_the_cortex_m0_build_calls_no_soft_float_in_fixed_point_and_no_double_in_float(directory):
    """(The object of the check above: one compilation.)  Soft-float and 64-bit helpers cost
    40-450 instructions a call on the Cortex-M0; a fixed build calls nothing at all."""
    calls = _checked(directory, misra=_name(directory) in MISRA).calls
    if directory.name == "fixed":
        assert calls == []
    elif directory.name == "float":
        assert calls and not [s for s in calls if checkc._double_helper(s) or s in checkc.LIBM]
    else:
        assert "__aeabi_dmul" in calls


def test_the_deviation_record_gives_a_reason_for_each_rule_and_adds_up():
    record = checkc.read_record(ROOT / checkc.RECORD)
    assert record and all(reason and not reason.startswith("TODO")
                          for _, reason in record.values())  # fmt: skip
    per_target = Counter()
    for line in (ROOT / checkc.RECORD).read_text().splitlines():
        m = checkc._TARGET_ROW.match(line)
        if m:
            for item in filter(None, (s.strip() for s in m.group(3).split(","))):
                rule, n = item.split(": ")
                per_target[rule] += int(n)
    assert per_target == Counter({rule: n for rule, (n, _) in record.items()})
    assert checkc.compare_record(per_target, record) == []


def test_check_c_reports_a_warning_a_new_misra_finding_and_a_stack_beyond_its_bound(tmp_path):
    """The check is not blind: a shadowed variable fails the strict compilers, a goto is a
    MISRA finding the record does not list, and a large local array exceeds the stack bound."""
    source = ROOT / "generated" / "linear2" / "jsc" / "double"
    copy = tmp_path / "linear2" / "jsc" / "double"
    shutil.copytree(source, copy)
    c = copy / "linear2_jsc_double.c"
    text = c.read_text()
    marker = "    int i;\n"
    assert marker in text
    c.write_text(text.replace(marker, marker + "    { int i = 0; (void)i; }\n", 1))
    assert any("-Werror" in e or "shadow" in e or "gcc" in e for e in checkc.check_one(copy).errors)
    c.write_text(text.replace(marker, marker + "    goto done_;\ndone_:\n", 1))
    found = checkc.check_one(copy).misra
    assert checkc.compare_targets({"linear2/jsc/double": found}, ROOT / checkc.RECORD)
    c.write_text(text.replace(marker, marker + "    volatile double big_[1024];\n"
                              "    big_[0] = 0.0;\n    (void)big_[0];\n", 1))  # fmt: skip
    assert any("stack" in e for e in checkc.check_one(copy, misra=False).errors)


def test_check_c_reports_a_fixed_build_that_calls_a_64_bit_helper_and_a_float_build_in_double(
        tmp_path):  # fmt: skip
    """A 64-bit division in fixed-point code is a call of __aeabi_ldivmod (hundreds of
    instructions on the Cortex-M0); a double constant in float code a soft-double helper."""
    for variant, addition in (
            ("fixed", "int64_t jetgen_wide_(int64_t a, int64_t b) { return a / b; }\n"),
            ("float", "double jetgen_wide_(double a, double b) { return a / b; }\n")):  # fmt: skip
        copy = tmp_path / variant
        shutil.copytree(ROOT / "generated" / "unicycle" / "jsc" / variant, copy)
        c = next(copy.glob("*.c"))
        c.write_text(c.read_text() + addition)
        errors = checkc.check_one(copy, misra=False).errors
        assert len(errors) == 1 and ("calls ['__aeabi_ldivmod']" in errors[0]
                                     if variant == "fixed" else "__aeabi_ddiv" in errors[0]), errors
