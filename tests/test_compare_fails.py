"""The C-vs-Python comparison fails when the C is wrong.

The fingerprint refuses C generated from another law, so these tests build C that passes it
and still is wrong, as hand-edited or mis-copied C would be: the source of one law under the
header of another, or a wrong parameter value.  compare and compare_sil report it not-ok with
the offending signals, and ``jetgen compare`` exits 1.
"""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from jetgen import systems
from jetgen.cli import main
from jetgen.codegen import default_out, generate
from jetgen.compare import _deviations, compare, compare_sil
from jetgen.sil import CStep
from jetgen.sim import Trajectory, prepare

ROOT = Path(__file__).resolve().parents[1]
CAR = ROOT / "examples" / "car.py"


def outside(result) -> set[str]:
    return {d.signal for d in result.deviations if not d.ok}


@pytest.fixture(scope="module")
def wrong_law(tmp_path_factory):
    """The car's C under a header that claims another law: its steering gain times 0.9."""
    base = tmp_path_factory.mktemp("wrong_law")
    changed = base / "car.py"
    changed.write_text(CAR.read_text().replace("p.L * yaw_rate", "0.9 * p.L * yaw_rate"))
    system = systems.load(str(CAR))
    actual = base / "actual"
    generate(system.name, "jsc", "double", actual)
    system = systems.load(str(changed))  # what the Python side now runs
    claimed = default_out(system.name, "jsc", "double", base)
    generate(system.name, "jsc", "double", claimed)
    shutil.copy(actual / "car_jsc_double.c", claimed / "car_jsc_double.c")
    return changed, base


def test_compare_and_the_sil_program_report_c_of_another_law_outside_the_tolerance(wrong_law):
    changed, root = wrong_law
    run = prepare(systems.load(str(changed)), "jsc", "circle")
    result = compare(run, "double", 20.0, root=root)
    assert not result.ok and {"x1", "x2", "x3"} <= outside(result)
    result, _ = compare_sil(run, "double", out=root / "sil", root=root)
    assert not result.ok and {"x1", "x2", "x3"} <= outside(result)


def test_jetgen_compare_exits_1_naming_the_signals_outside(wrong_law, capsys):
    changed, root = wrong_law
    code = main(["compare", str(changed), "--scenario", "circle", "--variant", "double",
                 "--duration", "20", "--root", str(root)])  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 1 and "differ beyond the tolerance" in err
    flagged = {line.split()[0] for line in out.splitlines() if line.endswith("OUTSIDE")}
    assert {"x1", "x2", "x3"} <= flagged


def test_in_lockstep_c_of_another_law_gives_other_commands_on_the_same_measurements(wrong_law,
                                                                                   tmp_path):
    """Lockstep compares the controllers, not the plants: one run, so the plant's columns are
    left out, and the C of another law commands otherwise on the very same measurements."""
    changed, root = wrong_law
    run = prepare(systems.load(str(changed)), "jsc", "circle")
    result = compare(run, "double", 20.0, root=root, lockstep=True)
    compared = {d.signal: d.largest for d in result.deviations}
    assert set(run.system.inputs) <= set(compared) and not set(run.system.states) & set(compared)
    assert max(compared[n] for n in run.system.inputs) > 1e-3
    car = systems.load(str(CAR))
    generate(car.name, "jsc", "double", default_out(car.name, "jsc", "double", tmp_path))
    same = compare(prepare(car, "jsc", "circle"), "double", 20.0, root=tmp_path,
                   lockstep=True)  # the C of the very law: bit-identical commands
    assert all(d.largest == 0 for d in same.deviations)


def test_a_wrong_parameter_in_the_c_is_reported_with_the_heading_among_the_signals(tmp_path):
    """The robot's kp 20 % off in the C: the heading (an angle, enforced modulo 2 pi) and the
    position leave the tolerance, through the cffi loop and through the SIL program."""
    robot = systems.get("unicycle")
    run = prepare(robot, "jsc", "table4.1")
    committed = default_out("unicycle", "jsc", "double", ROOT)

    def wrong_kp(controller, h, method, values):
        return CStep(controller, h, method, {**values, "kp": 1.2 * values["kp"]}, "double",
                     committed)  # fmt: skip

    python = run.simulate(period=robot.period)
    c = run.simulate(period=robot.period, implementation=wrong_kp)
    result = _deviations(run, "double", python, c)
    assert not result.ok and {"x1", "x2", "x3"} <= outside(result)
    # the SIL program reads the scenario's initializer: kp = 10 there becomes 12
    copy = default_out("unicycle", "jsc", "double", tmp_path)
    shutil.copytree(committed, copy)
    scenarios = copy / "unicycle_jsc_double_scenarios.h"
    text = scenarios.read_text()
    assert "    10.0, /* kp */" in text
    scenarios.write_text(text.replace("    10.0, /* kp */", "    12.0, /* kp */"))
    result, _ = compare_sil(run, "double", out=tmp_path / "sil", root=tmp_path)
    assert not result.ok and {"x1", "x2", "x3"} <= outside(result)


def test_headings_a_turn_apart_are_the_same_and_a_milliradian_is_not():
    robot = systems.get("unicycle")
    run = prepare(robot, "jsc", "table4.1")
    t = np.arange(5) * 0.01
    base = {n: np.zeros(5) for n in robot.states}

    def trajectory(x3):
        return Trajectory(t=t, columns={**base, "x3": x3}, system="unicycle", controller="jsc")

    python = trajectory(np.linspace(0.0, 1.0, 5))
    turned = trajectory(python["x3"] + 2 * math.pi * np.array([0, 1, -3, 7, 2]))
    assert _deviations(run, "fixed", python, turned).ok
    off = trajectory(python["x3"] + 2 * math.pi + np.array([0, 0, 2e-3, 0, 0]))
    result = _deviations(run, "fixed", python, off)
    assert outside(result) == {"x3"}
    assert next(d for d in result.deviations if d.signal == "x3").largest == pytest.approx(2e-3)


@pytest.mark.parametrize("variant, position, angle", [
    ("double", 1e-9, 1e-9), ("float", 1e-4, 1e-4), ("fixed", 1e-3, 1e-3)])  # fmt: skip
def test_each_tolerance_holds_at_its_documented_value(variant, position, angle):
    """Just inside the documented tolerance is ok, 1.5 times it is not, for a position and a
    heading alike (a looser check, or an angle left unenforced, fails here)."""
    robot = systems.get("unicycle")
    run = prepare(robot, "jsc", "table4.1")
    t = np.arange(3) * 0.01
    python = Trajectory(t=t, columns={n: np.zeros(3) for n in robot.states}, system="unicycle",
                        controller="jsc")  # fmt: skip
    for signal, tolerance in (("x1", position), ("x3", angle)):
        for factor, ok in ((0.9, True), (1.5, False)):
            shifted = {**python.columns, signal: np.array([0.0, factor * tolerance, 0.0])}
            c = Trajectory(t=t, columns=shifted, system="unicycle", controller="jsc")
            result = _deviations(run, variant, python, c)
            assert result.ok is ok, (variant, signal, factor)
            if not ok:
                assert outside(result) == {signal}
