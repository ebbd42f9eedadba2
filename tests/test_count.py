"""Instruction counts on the emulated Cortex-M0 are exact: they repeat to the instruction."""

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


def test_count_command_reports_and_refuses_bad_input(capsys):
    assert main(["count", "linear2", "--controller", "jsc", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "instructions per step" in out and "casadi" in out
    assert main(["count", "linear2", "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["count", "linear2", "--controller", "pid"]) == 2
