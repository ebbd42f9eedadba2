"""The robot firmware and processor-in-the-loop on the emulated Cortex-M0.

``build_firmware`` compiles ``firmware/robot`` (the 100 Hz loop, its HAL over
semihosting, the generated fixed-point unicycle/jsc) for QEMU's microbit board,
reports its size and the controller's stack, and refuses a controller object
that references a soft-float helper.  ``PILStep`` runs that firmware in lockstep
with the Python plant: every period the measurement goes to QEMU's standard
input as int32 fields, the command comes back on its standard error with the
step's exact instruction count; the host-compiled fixed C steps on the same
inputs, and the two commands must agree bit for bit.
"""

from __future__ import annotations

import importlib.resources
import re
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import systems
from .codegen import default_out, prefix_of
from .controller import identifier
from .count import ARM_FLAGS, FIRMWARE, QEMU
from .errors import JetgenError
from .sil import CStep

ROBOT = Path(str(importlib.resources.files("jetgen.firmware") / "robot"))
SYSTEM, CONTROLLER, VARIANT = "unicycle", "jsc", "fixed"
WARNINGS = ["-Wall", "-Wextra", "-Wconversion", "-Werror"]


@dataclass
class Firmware:
    elf: Path
    text: int
    data: int
    bss: int
    stack: int  # bytes of the controller's step (-fstack-usage)


def build_firmware(scenario: str = "table4.9", out: Path | str | None = None) -> Firmware:
    system = systems.get(SYSTEM)
    system.scenario(scenario)  # refuses an unknown name
    prefix = prefix_of(system, CONTROLLER, VARIANT)
    gen = default_out(SYSTEM, CONTROLLER, VARIANT)
    if not (gen / f"{prefix}.c").exists():
        raise JetgenError(f"no generated controller in {gen}; run jetgen generate")
    out = Path(out or Path("build") / "firmware" / "robot" / scenario)
    out.mkdir(parents=True, exist_ok=True)
    define = f"-DSCENARIO_PARAMS={prefix.upper()}_PARAMS_{identifier(scenario).upper()}"
    includes = [f"-I{FIRMWARE}", f"-I{gen}", f"-I{ROBOT}"]
    sources = {
        "controller": gen / f"{prefix}.c", "main": ROBOT / "main.c",
        "hal": ROBOT / "hal_pil.c", "startup": FIRMWARE / "startup.c",
        "semihost": FIRMWARE / "semihost.c",
    }  # fmt: skip
    objects = []
    for name, source in sources.items():
        obj = out / f"{name}.o"
        _run(["arm-none-eabi-gcc", *ARM_FLAGS, *WARNINGS, "-fstack-usage", define, *includes,
              "-c", str(source), "-o", str(obj)], f"compiling {source.name}")  # fmt: skip
        objects.append(obj)
    undefined = _run(["arm-none-eabi-nm", "-u", str(out / "controller.o")], "nm").split()
    soft = sorted(s for s in undefined if s.startswith(("__aeabi_f", "__aeabi_d")))
    if soft:
        raise JetgenError(f"the controller object calls soft-float helpers: {', '.join(soft)}")
    elf = out / "robot.elf"
    _run(["arm-none-eabi-gcc", *ARM_FLAGS, f"-T{FIRMWARE / 'microbit.ld'}",
          *map(str, objects), "-o", str(elf)], "linking")  # fmt: skip
    size = _run(["arm-none-eabi-size", str(elf)], "size").splitlines()[1].split()
    stack = 0
    for line in (out / "controller.su").read_text().splitlines():
        if f"{prefix}_step" in line:
            stack = int(line.split("\t")[1])
    return Firmware(elf, int(size[0]), int(size[1]), int(size[2]), stack)


def _run(command: list[str], what: str) -> str:
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        first = (result.stderr.strip().splitlines() or ["?"])[0]
        raise JetgenError(f"{what} failed: {first}")
    return result.stdout


LINE = re.compile(r"^(-?\d+) (-?\d+) (-?\d+) (\d+)$")


@dataclass
class PILStep:
    """The firmware under QEMU as the controller of the sampled loop, checked against host C."""

    controller: object
    h: float
    method: str
    values: dict
    elf: Path
    name: str = "pil"
    instructions: list[int] = field(default_factory=list)
    mismatches: int = 0

    def __post_init__(self):
        self.host = CStep(self.controller, self.h, self.method, self.values, VARIANT)
        self.process = subprocess.Popen([*QEMU, "-kernel", str(self.elf)],
                                        stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                                        stdout=subprocess.DEVNULL)  # fmt: skip
        self.fields = self.host.measured_names

    def step(self, meas: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, float]:
        u, status = self.host.step(meas, ref)  # host fixed C on the same inputs
        host_raw = [int(getattr(self.host.out, n)) for n in self.controller.system.inputs]
        values = [getattr(self.host.meas, n) for n in self.fields]
        self.process.stdin.write(struct.pack(f"<{len(values)}i", *values))
        self.process.stdin.flush()
        line = self.process.stderr.readline().decode().strip()
        match = LINE.match(line)
        if not match:
            self.close()
            raise JetgenError(f"the firmware answered {line!r}")
        u1, u2, fw_status, count = (int(g) for g in match.groups())
        if [u1, u2] != host_raw or fw_status != int(status):
            self.mismatches += 1
        self.instructions.append(count)
        return u, status

    def state(self) -> np.ndarray:
        return self.host.state()

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.stdin.close()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()


def run_pil(scenario: str = "table4.9", duration: float | None = None):
    """Lockstep PIL of the robot scenario; returns (trajectory, PILStep, firmware)."""
    from .sim import prepare

    firmware = build_firmware(scenario)
    run = prepare(systems.get(SYSTEM), CONTROLLER, scenario)
    steps: list[PILStep] = []

    def factory(controller, h, method, values):
        steps.append(PILStep(controller, h, method, values, firmware.elf))
        return steps[-1]

    try:
        traj = run.simulate(duration, period=run.system.period, implementation=factory)
    finally:
        for s in steps:
            s.close()
    return traj, steps[0], firmware
