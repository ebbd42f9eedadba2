"""The README's "Your own system" is a test: every command of it, as written, on a copy of
examples/car.py in a fresh directory outside the repository."""

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JETGEN = [sys.executable, "-m", "jetgen"]
WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Wconversion", "-Werror"]


def _tutorial_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Your own system", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [line.split("#", 1)[0].strip() for line in block.splitlines() if line.strip()]


def test_every_command_of_the_tutorial_runs_as_written_outside_the_repository(tmp_path):
    shutil.copy(ROOT / "examples" / "car.py", tmp_path / "car.py")
    commands = _tutorial_commands()
    assert len(commands) >= 8 and all(c.startswith("jetgen ") for c in commands)
    outputs = {}
    for command in commands:
        done = subprocess.run(JETGEN + shlex.split(command)[1:], cwd=tmp_path,
                              capture_output=True, text=True)  # fmt: skip
        assert done.returncode == 0, f"{command}: {done.stderr.strip()}"
        outputs[command] = done.stdout
    assert (tmp_path / "circle.png").stat().st_size > 0
    header = (tmp_path / "circle.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "x1", "x2", "x3"] and "status" in header
    fixed = tmp_path / "generated" / "car" / "jsc" / "fixed" / "car_jsc_fixed.h"
    assert "CAR_JSC_FIXED_FINGERPRINT" in fixed.read_text()
    # The user's C keeps the contract of jetgen's own: clean under -Werror, host and M0.
    for variant in ("double", "float", "fixed"):
        directory = tmp_path / "generated" / "car" / "jsc" / variant
        extra = ["-Wdouble-promotion"] if variant == "float" else []
        for cc in (["gcc"], ["arm-none-eabi-gcc", "-mcpu=cortex-m0", "-mthumb",
                             "-mfloat-abi=soft"]):  # fmt: skip
            done = subprocess.run([*cc, *WARNINGS, *extra, "-O2", "-c",
                                   str(directory / f"car_jsc_{variant}.c"), f"-I{directory}",
                                   "-o", str(tmp_path / "car.o")],
                                  capture_output=True, text=True)  # fmt: skip
            assert done.returncode == 0, f"{cc[0]} {variant}: {done.stderr[:500]}"
    listed = outputs["jetgen list car.py"]
    assert f"from: {tmp_path / 'car.py'}" in listed
    for command, out in outputs.items():
        if command.startswith("jetgen compare"):
            assert "OUTSIDE" not in out and " ok" in out, command
        if command.startswith("jetgen count"):
            worst = int(re.search(r"jetgen\s+worst\s+(\d+)", out).group(1))
            assert 0 < worst < 3000, out
        if command.startswith("jetgen pil"):
            assert "commands bit-identical to the host fixed C: yes" in out, out
