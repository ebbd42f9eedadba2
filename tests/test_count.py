"""Instruction counts on the emulated Cortex-M0 are exact: they repeat to the instruction."""

import pytest

from jetgen.cli import main
from jetgen.count import count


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


def test_a_profile_accounts_for_the_step_and_changes_no_count(tmp_path):
    """Every instruction from the call of the step to its return is attributed to a function
    (inlined helpers by name), and only the harness's call and SysTick reads are left out."""
    plain = count("linear2", "jsc", "fixed", "nominal", samples=20, out=tmp_path / "plain")
    profiled = count("linear2", "jsc", "fixed", "nominal", samples=20, out=tmp_path / "prof",
                     profile=True)  # fmt: skip
    assert (profiled.worst, profiled.mean) == (plain.worst, plain.mean) and not plain.functions
    functions = profiled.functions
    assert 0 <= plain.mean - sum(functions.values()) <= 8  # measured: 6 (bl, SysTick reads)
    assert "linear2_jsc_fixed_step" in functions and "linear2_jsc_fixed_mul_words" in functions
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


@pytest.mark.parametrize("controller, scenario", ROBOT)
def test_fixed_point_robot_step_is_within_1650_instructions_and_10x_below_float(
    controller, scenario
):
    """The budget on the Cortex-M0: at most 1650 instructions in the worst step, and at least
    10x fewer than the float build of the same controller, counted in the same firmware over
    the same recorded inputs.  Issue 5 set 1500; the output stage of issue 14 (the limits on
    u1 and u2 with LIMITED, and INPUT_RANGE on eight measurements) costs 105-133 instructions
    a step, which takes jsc-switching to 1515 (table4.1) and 1626 (table4.8), every other
    robot controller staying within 1375.  Issue 15's 1000 is still ahead."""
    fixed = count("unicycle", controller, "fixed", scenario, samples=2001)
    single = count("unicycle", controller, "float", scenario, samples=2001)
    assert fixed.worst <= 1650
    assert single.worst >= 10 * fixed.worst, (single.worst, fixed.worst)
