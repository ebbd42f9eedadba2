"""The robot firmware on the emulated Cortex-M0, in lockstep with the Python plant."""

import numpy as np

from jetgen.cli import main
from jetgen.compare import tolerance_of
from jetgen.pil import build_firmware, run_pil
from jetgen.sim import prepare


def test_firmware_builds_for_the_m0_without_soft_float(tmp_path):
    fw = build_firmware("table4.1", out=tmp_path)
    assert fw.elf.is_file()
    assert 0 < fw.text < 256 * 1024 and fw.data + fw.bss < 16 * 1024
    assert 0 < fw.stack < 2048


def test_pil_commands_are_bit_identical_to_the_host_fixed_c():
    traj, pil, _ = run_pil("table4.9", duration=4.0)
    assert len(pil.instructions) == len(traj.t) == 401
    assert pil.mismatches == 0
    # The lockstep loop is the fixed closed loop: within its tolerance of Python double.
    python = prepare(traj_system(), "jsc", "table4.9").simulate(4.0, period=0.01)
    for name in ("x1", "x2"):
        assert np.max(np.abs(traj[name] - python[name])) < tolerance_of(traj_system(), name,
                                                                         "fixed")  # fmt: skip


def test_pil_instruction_counts_repeat_exactly():
    _, first, _ = run_pil("table4.1", duration=1.0)
    _, again, _ = run_pil("table4.1", duration=1.0)
    assert first.instructions == again.instructions


def test_firmware_and_pil_commands(capsys):
    assert main(["firmware", "--scenario", "table4.1"]) == 0
    assert "no soft-float helper" in capsys.readouterr().out
    assert main(["pil", "--scenario", "table4.9", "--duration", "1"]) == 0
    assert "bit-identical to the host fixed C: yes" in capsys.readouterr().out
    assert main(["firmware", "--scenario", "nope"]) == 2


def traj_system():
    from jetgen import systems

    return systems.get("unicycle")
