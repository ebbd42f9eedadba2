"""Instruction counts on the emulated Cortex-M0 are exact: they repeat to the instruction."""

import re

import pytest

from jetgen.cli import main
from jetgen.count import count


def test_the_float_build_is_counted_on_the_heading_its_header_asks_for():
    """count and bench record the measurements once; the float build reads a heading the law
    takes modulo 2 pi as its principal value (Table 4.6's robot turns past 7.8 rad), the
    others as measured, and jsc-direct, which reads the heading itself, always as measured."""
    import math

    import numpy as np

    from jetgen import systems
    from jetgen.sim import prepare, record_inputs

    run = prepare(systems.get("unicycle"), "dfl", "table4.6")
    raw, _, _ = record_inputs(run, 2001)
    principal, _, _ = record_inputs(run, 2001, "float")
    assert np.max(np.abs(raw[:, 2])) > 7.0 and np.max(np.abs(principal[:, 2])) <= math.pi
    assert np.allclose(np.remainder(raw[:, 2] - principal[:, 2] + math.pi, 2 * math.pi), math.pi)
    assert np.array_equal(raw[:, :2], principal[:, :2])
    direct = prepare(systems.get("unicycle"), "jsc-direct", "table4.2")
    assert np.array_equal(record_inputs(direct, 400)[0], record_inputs(direct, 400, "float")[0])


def test_counts_repeat_exactly_and_float_is_cheaper_than_double():
    first = count("unicycle", "jsc", "float", "table4.1", samples=60)
    again = count("unicycle", "jsc", "float", "table4.1", samples=60)
    assert first == again
    assert 0 < first.mean <= first.worst
    double = count("unicycle", "jsc", "double", "table4.1", samples=60)
    assert double.mean > first.mean  # soft-double costs more than soft-float on an M0


def test_fixed_point_counts_repeat_exactly():
    first = count("unicycle", "jsc", "fixed", "table4.1", samples=40)
    assert first == count("unicycle", "jsc", "fixed", "table4.1", samples=40)
    assert first.worst > 0 and first.casadi_worst == 0  # no CasADi fixed point to set beside


def test_two_counts_at_once_each_count_their_own_firmware(tmp_path, monkeypatch):
    """A count started while another one builds (a second test worker, a user's second shell)
    counts its own scenario: each builds in a directory of its own, and none is left.  (With
    one build directory per controller, the inner count's firmware replaced the outer one's
    before QEMU ran it, and the outer count reported the inner scenario's figures.)"""
    import subprocess

    import jetgen.count as counting

    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "build"))
    alone = count("unicycle", "dfl", "fixed", "table4.1", samples=5)
    real, inner = subprocess.run, []

    def meanwhile(command, *args, **kwargs):
        if command[0] == counting.QEMU[0] and not inner:  # the outer firmware is built
            inner.append(None)
            inner[0] = count("unicycle", "dfl", "fixed", "table4.6", samples=5)
        return real(command, *args, **kwargs)

    monkeypatch.setattr(counting.subprocess, "run", meanwhile)
    outer = count("unicycle", "dfl", "fixed", "table4.1", samples=5)
    assert inner and inner[0] != alone  # the two scenarios count differently
    assert outer == alone
    assert not any((tmp_path / "build" / "count").iterdir())


def test_a_profile_accounts_for_the_step_and_changes_no_count(tmp_path):
    """Every instruction from the call of the step to its return is attributed to a function
    (inlined helpers by name), and only the harness's call and SysTick reads are left out."""
    plain = count("linear2", "jsc", "fixed", "nominal", samples=20, out=tmp_path / "plain")
    profiled = count("linear2", "jsc", "fixed", "nominal", samples=20, out=tmp_path / "prof",
                     profile=True)  # fmt: skip
    assert (profiled.worst, profiled.mean) == (plain.worst, plain.mean) and not plain.functions
    functions = profiled.functions
    assert 0 <= plain.mean - sum(functions.values()) <= 8  # measured: 6 (bl, SysTick reads)
    assert "linear2_jsc_fixed_step" in functions and "linear2_jsc_fixed_mul_top" in functions
    assert all(name.startswith("linear2_jsc_fixed_") for name in functions)  # no harness
    assert list(functions.values()) == sorted(functions.values(), reverse=True)
    assert not (tmp_path / "prof" / "trace.log").exists()
    soft = count("linear2", "jsc", "float", "nominal", samples=5, out=tmp_path / "soft",
                 profile=True).functions  # fmt: skip
    assert "__aeabi_fmul" in soft  # a library routine the step calls is its own row


def test_count_command_reports_and_refuses_bad_input(capsys):
    assert main(["count", "linear2", "--controller", "jsc", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "instructions per step" in out and "casadi" in out
    assert main(["count", "linear2", "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["count", "linear2", "--controller", "pid"]) == 2


def test_samples_beyond_the_boards_flash_are_refused_with_the_number_that_fits(capsys):
    """The robot's double step over its whole 20 s (2001 samples of 8-byte fields) does not
    fit the micro:bit's 256 KB beside the step: a one-line error names how many do, and that
    many count (the initial values of .data are counted against the flash too)."""
    assert main(["count", "unicycle", "--variant", "double", "--samples", "2001"]) == 2
    err = capsys.readouterr().err
    fits = re.search(r"do not fit the board's flash .* give --samples (\d+) or fewer", err)
    assert fits and len(err.strip().splitlines()) == 1, err
    n = int(fits.group(1))
    assert main(["count", "unicycle", "--variant", "double", "--samples", str(n)]) == 0
    assert f"{n} samples of table4.1" in capsys.readouterr().out
    assert main(["count", "unicycle", "--variant", "double", "--samples", str(n + 1)]) == 2
    assert f"give --samples {n} or fewer" in capsys.readouterr().err


def test_a_step_across_a_systick_reload_counts_the_same(tmp_path):
    """The 24-bit down-counter reloads every 2^24 ticks; a span across it must not wrap."""
    import subprocess
    from pathlib import Path

    header = Path(__file__).resolve().parent.parent / "firmware" / "common"
    source = tmp_path / "wrap.c"
    source.write_text(
        '#include <stdio.h>\n#include "semihost.h"\n'
        "int main(void) {\n"
        "    /* 5000 instructions = 81920 ticks; empty read costs 3 ticks. */\n"
        '    printf("%u %u %u\\n", systick_instructions(100000u, 100000u - 81923u, 3u),\n'
        "           systick_instructions(1000u, (1000u - 81923u) & 0xFFFFFFu, 3u),\n"
        "           systick_instructions(0xFFFFFFu, 0u, 0u));\n"
        "    return 0;\n}\n"
    )
    binary = tmp_path / "wrap"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror",
                    f"-I{header}", str(source), "-o", str(binary)], check=True)  # fmt: skip
    inside, across, longest = map(int, subprocess.run(
        [str(binary)], capture_output=True, text=True, check=True).stdout.split())  # fmt: skip
    assert inside == across == 5000
    assert longest == round(0xFFFFFF / 16.384)  # no overflow over the longest span


# Every robot controller on every scenario it is meant for; the worst step over the first 20 s
# of the closed loop (2001 samples: the window of the tolerances, and what the firmware's flash
# holds as recorded inputs).
ROBOT = [("jsc", "table4.1"), ("jsc", "table4.6"), ("jsc", "table4.9"), ("jsc", "table4.7"),
         ("jsc-direct", "table4.1"), ("jsc-direct", "table4.3"), ("jsc-switching", "table4.1"),
         ("jsc-switching", "table4.8"), ("dfl", "table4.1"), ("dfl", "table4.6")]  # fmt: skip


# The worst step each controller may take (issue 15: measured 1025-1115, 904-912, 1171-1264
# and 776-784 on its scenarios since a memory that grows without bound (the count of switches,
# DFL's gamma) no longer leaves the others unproven; 1193-1288 and 783-790 before, with
# binary angles read into radians never beyond pi in size
# (a shift more: 2 instructions for jsc and jsc-switching); 1023-1113, 904-912, 1191-1286
# and 783-790 with the fixed step's DIV_BY_ZERO refusal (GCC's allocation
# moved: as two tests of the counts, DFL took 839); 1024-1113, 906-914, 1197-1292 and
# 783-790 before it; 1033-1122, 917-924, 1207-1301 and 785-792 before the
# division's quotient bits past the numerator's came from the carry (Thumb assembly);
# 1037-1123, 921-928, 1206-1299 and 785-792 before a guarded
# block's variables were set in its else; 1092-1184, 984-994, 1303-1399 and 875-882 before the
# saturating sums tested the processor's overflow flag; 1189-1297, 1066-1078, 1421-1541 and
# 941-948 before the
# saturating products tested the top alone where it is well inside int32, their rests and
# the vectoring's scaling were made without constants and its angle came from one table;
# DFL took 981-1017 before its gamma reset chose between -c and c instead of multiplying c
# by a sign; 1241-1349, 1115-1127, 1480-1598 and 1050-1085 before the tabled CORDIC finish,
# the sines of the binary angle and the packed parameter hash; 1266-1371, 1164-1177,
# 1515-1626 and 1082-1118 before the products kept only the top of their words).  The
# target of 1000 is reached by jsc-direct and DFL.
ROBOT_BUDGET = {"jsc": 1120, "jsc-direct": 920, "jsc-switching": 1270, "dfl": 790}


# (system, controller, scenario, samples, budget, times below float): measured 3260 and
# 2679 since the crane's T1 and T2 hold their limits' whole range (+-2000 N); 3264, 2666,
# 28844 and 44370 with the fixed step's DIV_BY_ZERO refusal; 3264 (8.45x),
# 2669 (6.94x), 28842 (7.13x) and 44369 (5.94x) before it; SpiderCrane's 34050 (6.04x) and 53715
# (4.90x) before its step called one function per product and shift; 3311 (8.33x), 2745
# (6.74x), 34327 (5.99x) and 53867 (4.89x) before the division's quotient bits past the
# numerator's came from the carry; 3508 (7.86x), 2927 (6.32x), 37569 (5.48x)
# and 59235 (4.45x) before the saturating sums tested the overflow flag; 3508, 3325
# (5.57x), 37558 and 59737 (4.41x)
# before init computed the reciprocals of the parameters every step divides by (the crane
# DFL's 1/m, 1/m01, 1/m2; SpiderCrane's jsc gained nothing from its one: GCC's allocation
# of its long step cost 11 more); 3886, 3640, 38466 and 61856 before the
# saturating products tested the top alone (not where they are left out of line, as
# SpiderCrane's: there it cost 174 more) and rounded their rests without constants; 4244,
# 3882, 42932 and 66102 before values were held in their proven formats where saturating
# bought no precision; before issue 15's shared reciprocals, inlined and cheaper products:
# 6610 (4.2x), 5813 (3.2x), 59248 (3.5x) and 102655 (2.6x).  The 10x below float is
# not reached.
CRANES = [("overhead-crane", "jsc", "table5.1", 400, 3280, 8.4),
          ("overhead-crane", "dfl", "table5.1", 400, 2680, 6.9),
          ("spidercrane", "jsc", "stabilize", 100, 28900, 7.1),
          ("spidercrane", "dfl", "stabilize", 100, 44450, 5.9)]  # fmt: skip


# Every robot row: its controller's budget, at least 10x below float, over 2001 samples.
BUDGETS = [("unicycle", controller, scenario, 2001, ROBOT_BUDGET[controller], 10)
           for controller, scenario in ROBOT] + CRANES


@pytest.mark.parametrize("system_name, controller, scenario, samples, budget, ratio", BUDGETS,
                         ids=[f"{s}-{c}-{sc}" for s, c, sc, *_ in BUDGETS])  # fmt: skip
def test_fixed_point_step_is_within_its_budget_and_below_its_float_build(
        system_name, controller, scenario, samples, budget, ratio):  # fmt: skip
    """The budget on the Cortex-M0 in the worst step, and that many times fewer instructions
    than the float build of the same step, counted in the same firmware over the same recorded
    inputs.  The robot: issue 5 set 1500; the output stage of issue 14 (the limits on u1 and
    u2 with LIMITED, and INPUT_RANGE on eight measurements) costs 105-133 instructions a step;
    issue 15's cheaper products took 25-50 off again, and its cheaper CORDIC, sines and
    parameter hash 45-70 more."""
    fixed = count(system_name, controller, "fixed", scenario, samples=samples)
    single = count(system_name, controller, "float", scenario, samples=samples)
    assert fixed.worst <= budget, fixed.worst
    assert single.worst >= ratio * fixed.worst, (single.worst, fixed.worst)
