"""Fixed controllers on the emulated Cortex-M0, in lockstep with the Python plant: the robot
firmware, and the PIL program of any system's controller (a user's own among them)."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from jetgen.cli import main
from jetgen.compare import tolerance_of
from jetgen.errors import JetgenError
from jetgen.pil import PILStep, build_firmware, run_pil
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


# -- any system's fixed controller: the PIL program ------------------------------------------
CAR = Path(__file__).resolve().parents[1] / "examples" / "car.py"


@pytest.fixture(scope="module")
def car_root(tmp_path_factory):
    """examples/car.py with its fixed C generated beside it, as a user would have it."""
    root = tmp_path_factory.mktemp("car")
    shutil.copy(CAR, root / "car.py")
    assert main(["generate", str(root / "car.py"), "--variant", "fixed", "--root", str(root)]) == 0
    return root


def test_a_users_own_system_runs_on_the_m0_in_lockstep_bit_identical_to_the_host_c(car_root):
    """The car of examples/car.py: the PIL program takes the host's parameters (a gain the
    scenario does not set among them), and every command is the host fixed C's, bit for bit;
    the counts repeat exactly."""
    car = str(car_root / "car.py")
    traj, pil, program = run_pil("parking", 1.5, car, None, {"kp": 2.5}, car_root)
    assert len(pil.instructions) == len(traj.t) == 151 and pil.mismatches == 0
    assert 0 < min(pil.instructions) and max(pil.instructions) < 2000
    assert 0 < program.stack < 1024 and program.text < 256 * 1024
    _, again, _ = run_pil("parking", 1.5, car, None, {"kp": 2.5}, car_root)
    assert again.instructions == pil.instructions


def test_pil_finds_a_firmware_that_computes_otherwise_than_the_host(car_root, monkeypatch):
    """The check can fail: the firmware is given other parameters than the host steps with
    (kp 2.5 against 2), and the periods where the commands part are counted."""
    real = PILStep._start

    def other_gain(self):
        wanted = self.host.params.kp
        self.host.params.kp = self.host._parameter("kp", 2.5)
        real(self)  # the firmware takes kp = 2.5 ...
        self.host.params.kp = wanted  # ... the host steps with 2

    monkeypatch.setattr(PILStep, "_start", other_gain)
    _, pil, _ = run_pil("parking", 1.0, str(car_root / "car.py"), None, None, car_root)
    assert pil.mismatches > 50


def test_two_systems_of_one_name_run_at_once_each_on_its_own_program(car_root, tmp_path,
                                                                     monkeypatch):  # fmt: skip
    """Another user's car (the same name, x1 held in another format) runs while this one's
    program is built: each run builds in a directory of its own, and each firmware is bit for
    bit its own host C.  (With one build directory per system name, the second car's program
    replaced the first's before QEMU started it: every command differed.)"""
    other = tmp_path / "other"
    other.mkdir()
    source = (car_root / "car.py").read_text()
    wider = source.replace('"x1": (-100.0, 100.0)', '"x1": (-1000.0, 1000.0)')
    assert wider != source
    (other / "car.py").write_text(wider)
    assert main(["generate", str(other / "car.py"), "--variant", "fixed", "--root",
                 str(other)]) == 0  # fmt: skip
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "build"))
    real, inner = PILStep.__post_init__, []

    def meanwhile(self):
        if not inner:  # the first program is built, its QEMU not yet started
            inner.append(None)
            inner[0] = run_pil("parking", 0.5, str(other / "car.py"), None, None, other)[1]
        real(self)

    monkeypatch.setattr(PILStep, "__post_init__", meanwhile)
    _, outer, _ = run_pil("parking", 0.5, str(car_root / "car.py"), None, None, car_root)
    assert inner[0].mismatches == 0 and outer.mismatches == 0
    assert len(outer.instructions) == 51
    assert not any((tmp_path / "build" / "pil").iterdir())


def test_a_struct_laid_out_otherwise_on_the_m0_is_refused(car_root, monkeypatch):
    real = PILStep._line
    calls = []

    def shifted(self):
        line = real(self)
        calls.append(line)
        return line + " 0" if line.startswith("measurement") else line

    monkeypatch.setattr(PILStep, "_line", shifted)
    with pytest.raises(JetgenError, match="lays out car_jsc_fixed_measurement_t otherwise"):
        run_pil("parking", 1.0, str(car_root / "car.py"), None, None, car_root)
    assert calls[0].startswith("params ")


def test_pil_of_a_users_system_from_the_command_line(capsys, car_root):
    car = str(car_root / "car.py")
    assert main(["pil", car, "--root", str(car_root), "--scenario", "circle", "--duration",
                 "1"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "PIL car/jsc/fixed on QEMU microbit, circle: 101 periods" in out
    assert "bit-identical to the host fixed C: yes" in out
    # the robot firmware compiles its parameters in: no --set, no other controller
    for args in (["--set", "kp=3"], ["--controller", "dfl"], ["--root", str(car_root)]):
        assert main(["pil", *args]) == 2
        assert "SYSTEM" in capsys.readouterr().err


def _fake_qemu(tmp_path, body: str) -> list[str]:
    script = tmp_path / "qemu"
    script.write_text("#!/bin/sh\n" + body + "\n")
    script.chmod(0o755)
    return [str(script)]


def test_what_qemu_itself_writes_beside_the_program_is_not_read_as_its_answer(
        car_root, tmp_path, monkeypatch):  # fmt: skip
    """QEMU's own warnings share the stream with the program's semihosting output; the
    program tags its lines and the others are passed over."""
    import jetgen.pil

    real = " ".join(jetgen.pil.QEMU)
    monkeypatch.setattr(jetgen.pil, "QEMU", _fake_qemu(
        tmp_path, f'echo "qemu: warning: host does not support a feature" >&2\nexec {real} "$@"'))
    _, pil, _ = run_pil("parking", 0.5, str(car_root / "car.py"), None, None, car_root)
    assert pil.mismatches == 0 and len(pil.instructions) == 51


@pytest.mark.parametrize("body, message", [
    ("echo 'qemu: could not load kernel' >&2\nexit 1",
     r"the firmware stopped \(QEMU exit 1\): qemu: could not load kernel"),
    ("sleep 30", r"did not answer within 0.5 s \(a fault on the Cortex-M0\?\)"),
])  # fmt: skip
def test_a_firmware_that_stops_or_never_answers_is_one_line(car_root, tmp_path, monkeypatch,
                                                            body, message):  # fmt: skip
    import jetgen.pil

    monkeypatch.setattr(jetgen.pil, "QEMU", _fake_qemu(tmp_path, body))
    monkeypatch.setattr(jetgen.pil, "ANSWER_WITHIN", 0.5)
    with pytest.raises(JetgenError, match=message):
        run_pil("parking", 0.5, str(car_root / "car.py"), None, None, car_root)


def test_a_missing_emulator_is_one_line(car_root, monkeypatch, capsys):
    import jetgen.pil

    monkeypatch.setattr(jetgen.pil, "QEMU", ["/nonexistent/qemu-system-arm"])
    assert main(["pil", str(car_root / "car.py"), "--root", str(car_root), "--duration",
                 "0.5"]) == 2  # fmt: skip
    assert capsys.readouterr().err.startswith(
        "jetgen: error: cannot run /nonexistent/qemu-system-arm (No such file or directory)")


def _layout_lines(car_root) -> str:
    """The two layout lines the car's PIL program writes, as the host expects them."""
    from jetgen.sil import load

    prefix = "car_jsc_fixed"
    ffi = load(car_root / "generated" / "car" / "jsc" / "fixed", prefix).ffi
    lines = []
    for what in ("params", "measurement"):
        ctype = f"{prefix}_{what}_t"
        offsets = [ffi.offsetof(ctype, n) for n, _ in ffi.typeof(ctype).fields]
        lines.append(" ".join(map(str, ["pil", what, ffi.sizeof(ctype), *offsets])))
    return "\\n".join(lines) + "\\n"


@pytest.mark.parametrize("case, said", [
    ("its last words without a newline", "qemu: could not load kernel"),
    ("read ahead before the host's write found the pipe closed", "qemu: fatal: Lockup"),
])  # fmt: skip
def test_what_qemu_said_last_is_in_the_message_however_it_ended(
        car_root, tmp_path, monkeypatch, case, said):  # fmt: skip
    import jetgen.pil

    if case.startswith("its last words"):
        body = "printf 'qemu: could not load kernel' >&2\nexit 1"
    else:  # the layout as expected, its input closed, then a fault, all in one write
        body = f"exec 0<&-\nprintf '{_layout_lines(car_root)}qemu: fatal: Lockup\\n' >&2\nexit 3"
    monkeypatch.setattr(jetgen.pil, "QEMU", _fake_qemu(tmp_path, body))
    with pytest.raises(JetgenError, match="the firmware stopped") as stopped:
        run_pil("parking", 0.5, str(car_root / "car.py"), None, None, car_root)
    assert said in str(stopped.value)


def test_the_robot_firmware_too_passes_over_what_qemu_itself_writes(tmp_path, monkeypatch):
    import jetgen.pil

    real = " ".join(jetgen.pil.QEMU)
    monkeypatch.setattr(jetgen.pil, "QEMU", _fake_qemu(
        tmp_path, f'echo "qemu: warning: host does not support a feature" >&2\nexec {real} "$@"'))
    traj, pil, _ = run_pil("table4.9", duration=0.5)
    assert pil.mismatches == 0 and len(pil.instructions) == len(traj.t) == 51
