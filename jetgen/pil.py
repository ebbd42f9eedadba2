"""Firmware and processor-in-the-loop on the emulated Cortex-M0.

``build_firmware`` compiles ``firmware/robot`` (the 100 Hz loop, its HAL over
semihosting, the generated fixed-point unicycle/jsc) for QEMU's microbit board,
reports its size and the controller's stack, and refuses a controller object
that references a soft-float helper.  ``build_program`` does the same for any
system's fixed controller with a PIL program rendered for it
(``templates/pil_main.c.j2``), which takes its parameters from the host.
``PILStep`` runs either in lockstep with the Python plant: every period the
measurement goes to QEMU's standard input as the bytes of its struct, the command
comes back on its standard error with the step's exact instruction count; the
host-compiled fixed C steps on the same inputs, and the two commands must agree
bit for bit.
"""

from __future__ import annotations

import importlib.resources
import os
import re
import select
import struct
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, systems
from .buildcache import build_directory, make_directory, private_build
from .codegen import _environment, check_current, default_out, prefix_of
from .controller import identifier
from .count import ARM_FLAGS, FIRMWARE, QEMU
from .errors import JetgenError
from .sil import CStep, load

ROBOT = Path(str(importlib.resources.files("jetgen.firmware") / "robot"))
SYSTEM, CONTROLLER, VARIANT = "unicycle", "jsc", "fixed"
WARNINGS = ["-Wall", "-Wextra", "-Wconversion", "-Werror"]
ANSWER_WITHIN = 60.0  # s: the longest a period's answer may take (a step is milliseconds)
NUMBERS = re.compile(r"-?\d+( -?\d+)*")  # an answer: the outputs, the status, the count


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
    out = Path(out or build_directory("firmware") / "robot" / scenario)
    define = f"-DSCENARIO_PARAMS={prefix.upper()}_PARAMS_{identifier(scenario).upper()}"
    sources = {
        "controller": gen / f"{prefix}.c", "main": ROBOT / "main.c",
        "hal": ROBOT / "hal_pil.c", "startup": FIRMWARE / "startup.c",
        "semihost": FIRMWARE / "semihost.c",
    }  # fmt: skip
    return _cross_build(sources, [define, f"-I{FIRMWARE}", f"-I{gen}", f"-I{ROBOT}"], out,
                        "robot", prefix)  # fmt: skip


def build_program(run, root: Path | str | None, out: Path | str) -> Firmware:
    """The PIL program of ``run``'s fixed controller (any system), for QEMU's microbit,
    built in ``out``."""
    system, ctrl = run.system, run.controller
    prefix = prefix_of(system, ctrl.name, VARIANT)
    gen = default_out(system.name, ctrl.name, VARIANT, root)
    check_current(gen, ctrl, VARIANT, root)
    ffi = load(gen, prefix).ffi
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    context = {
        "prefix": prefix, "system": system.name, "controller": ctrl.name,
        "version": __version__, "params": _fields(ffi, f"{prefix}_params_t"),
        "measurements": _fields(ffi, f"{prefix}_measurement_t"),
        "outputs": _fields(ffi, f"{prefix}_output_t"),
    }  # fmt: skip
    main = out / "pil_main.c"
    main.write_text(_environment().get_template("pil_main.c.j2").render(context))
    sources = {
        "controller": gen / f"{prefix}.c", "main": main, "startup": FIRMWARE / "startup.c",
        "semihost": FIRMWARE / "semihost.c",
    }  # fmt: skip
    return _cross_build(sources, [f"-I{FIRMWARE}", f"-I{gen}"], out, "pil", prefix)


def _fields(ffi, ctype: str) -> list[str]:
    """The field names of a generated struct, in its order."""
    return [n for n, _ in ffi.typeof(ctype).fields or []]


def _cross_build(sources: dict[str, Path], flags: list[str], out: Path, name: str,
                 prefix: str) -> Firmware:  # fmt: skip
    """Compile and link ``sources`` for the M0; the controller's object may reference no
    soft-float helper."""
    make_directory(out)
    objects = []
    for what, source in sources.items():
        obj = out / f"{what}.o"
        _run(["arm-none-eabi-gcc", *ARM_FLAGS, *WARNINGS, "-fstack-usage", *flags,
              "-c", str(source), "-o", str(obj)], f"compiling {source.name}")  # fmt: skip
        objects.append(obj)
    undefined = _run(["arm-none-eabi-nm", "-u", str(out / "controller.o")], "nm").split()
    soft = sorted(s for s in undefined if s.startswith(("__aeabi_f", "__aeabi_d")))
    if soft:
        raise JetgenError(f"the controller object calls soft-float helpers: {', '.join(soft)}")
    elf = out / f"{name}.elf"
    _run(["arm-none-eabi-gcc", *ARM_FLAGS, f"-T{FIRMWARE / 'microbit.ld'}",
          *map(str, objects), "-o", str(elf)], "linking")  # fmt: skip
    size = _run(["arm-none-eabi-size", str(elf)], "size").splitlines()[1].split()
    stack = 0
    for line in (out / "controller.su").read_text().splitlines():
        if f"{prefix}_step" in line:
            stack = int(line.split("\t")[1])
    return Firmware(elf, int(size[0]), int(size[1]), int(size[2]), stack)


def _run(command: list[str], what: str) -> str:
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except OSError as exc:  # the cross tools not installed, say
        raise JetgenError(f"{what}: cannot run {command[0]} ({exc.strerror}); make setup "
                          "installs it") from None  # fmt: skip
    if result.returncode != 0:
        first = (result.stderr.strip().splitlines() or ["?"])[0]
        raise JetgenError(f"{what} failed: {first}")
    return result.stdout


@dataclass
class PILStep:
    """The firmware under QEMU as the controller of the sampled loop, checked against host C.

    ``program``: the PIL program of ``build_program``, which first checks the struct layout
    and takes the host's parameters; else the robot firmware, whose are compiled in."""

    controller: object
    h: float
    method: str
    values: dict
    elf: Path
    program: bool = False
    root: Path | str | None = None
    name: str = "pil"
    instructions: list[int] = field(default_factory=list)
    mismatches: int = 0

    def __post_init__(self):
        self.host = CStep(self.controller, self.h, self.method, self.values, VARIANT,
                          root=self.root)  # fmt: skip
        try:
            self.process = subprocess.Popen([*QEMU, "-kernel", str(self.elf)],
                                            stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                                            stdout=subprocess.DEVNULL)  # fmt: skip
        except OSError as exc:
            raise JetgenError(f"cannot run {QEMU[0]} ({exc.strerror}); make setup installs "
                              "it") from None  # fmt: skip
        self._pending = b""
        self._other: list[str] = []  # what QEMU itself wrote
        self.fields = self.host.measured_names
        self.outputs = list(self.controller.system.inputs)
        if self.program:
            try:
                self._start()
            except BaseException:
                self.close()
                raise

    def _start(self) -> None:
        ffi, p = self.host.ffi, self.host.prefix
        for what in ("params", "measurement"):  # as the program lists them: every field
            ctype = f"{p}_{what}_t"
            host = [what, ffi.sizeof(ctype), *(ffi.offsetof(ctype, n) for n in _fields(ffi, ctype))]
            words = self._line().split()
            if words != [str(v) for v in host]:
                raise JetgenError(f"the Cortex-M0 lays out {ctype} otherwise than the host "
                                  f"({' '.join(words[1:])} against "
                                  f"{' '.join(map(str, host[1:]))})")  # fmt: skip
        self._send(ffi.buffer(self.host.params)[:])
        words = self._line().split()
        if words != ["init", "0"]:
            raise JetgenError(f"init on the Cortex-M0 answered {' '.join(words)!r} where the "
                              "host's accepted the parameters")  # fmt: skip

    def _line(self) -> str:
        """The firmware's next line; the PIL program's without its "pil " tag, other lines
        (QEMU's own) kept for the error message.  Within ANSWER_WITHIN seconds: a firmware
        that faults spins in its handler and would never answer."""
        while True:
            line = self._raw_line()
            if self.program and line.startswith("pil "):
                return line[4:]
            if not self.program and NUMBERS.fullmatch(line):
                return line  # the robot firmware's lines are numbers alone
            self._other.append(line)

    def _raw_line(self) -> str:
        deadline = time.monotonic() + ANSWER_WITHIN
        fd = self.process.stderr.fileno()
        while b"\n" not in self._pending:
            left = deadline - time.monotonic()
            ready = select.select([fd], [], [], left)[0] if left > 0 else []
            if not ready:
                self.process.kill()  # hung: it would not end with its input either
                self.close()
                raise JetgenError(f"the firmware did not answer within {ANSWER_WITHIN:g} s "
                                  f"(a fault on the Cortex-M0?){self._said()}")  # fmt: skip
            chunk = os.read(fd, 4096)
            if not chunk:
                self._keep(b"")
                status = self.close()
                raise JetgenError(f"the firmware stopped (QEMU exit {status}){self._said()}")
            self._pending += chunk
        line, self._pending = self._pending.split(b"\n", 1)
        return line.decode(errors="replace").strip()

    def _send(self, data: bytes) -> None:
        try:
            self.process.stdin.write(data)
            self.process.stdin.flush()
        except BrokenPipeError:  # QEMU ended: what it said is on its stderr
            self._keep(self.process.stderr.read())
            status = self.close()
            raise JetgenError(f"the firmware stopped (QEMU exit {status}){self._said()}") \
                from None

    def _keep(self, rest: bytes) -> None:
        """What QEMU wrote that no answer took (the lines read ahead, and ``rest``), for the
        error message; the program's tagged lines are not its message."""
        text = (self._pending + rest).decode(errors="replace")
        self._pending = b""
        self._other += [line.strip() for line in text.splitlines()
                        if line.strip() and not line.startswith("pil ")]  # fmt: skip

    def _said(self) -> str:
        return f": {' / '.join(self._other[-3:])}" if self._other else ""

    def step(self, meas: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, float]:
        u, status = self.host.step(meas, ref)  # host fixed C on the same inputs
        host_raw = [int(getattr(self.host.out, n)) for n in self.outputs]
        if self.program:
            self._send(self.host.ffi.buffer(self.host.meas)[:])
        else:  # the robot's HAL reads int32 fields in the struct's order
            values = [getattr(self.host.meas, n) for n in self.fields]
            self._send(struct.pack(f"<{len(values)}i", *values))
        line = self._line()
        words = line.split()
        if len(words) != len(self.outputs) + 2 or not NUMBERS.fullmatch(line):
            self.close()
            raise JetgenError(f"the firmware answered {line!r}")
        *commands, fw_status, count = (int(w) for w in words)
        if commands != host_raw or fw_status != int(status):
            self.mismatches += 1
        self.instructions.append(count)
        return u, status

    def state(self) -> np.ndarray:
        return self.host.state()

    def close(self) -> int | None:
        """End QEMU (it ends when its input does) and close both pipes; its exit status."""
        if self.process.poll() is None:
            try:
                self.process.stdin.close()
            except OSError:  # it went away while the pipe still held a record
                pass
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for pipe in (self.process.stdin, self.process.stderr):
            try:
                pipe.close()
            except OSError:
                pass
        return self.process.returncode


def run_pil(scenario: str | None = "table4.9", duration: float | None = None,
            system: str | None = None, controller: str | None = None,
            overrides: dict | None = None, root: Path | str | None = None):  # fmt: skip
    """Lockstep PIL; returns (trajectory, PILStep, firmware: its sizes; its build is removed
    after the run).  Without ``system``: the robot firmware on one of its scenarios (its
    parameters compiled in); with one: the PIL program of that system's fixed
    ``controller``, with the scenario's parameters and ``overrides``."""
    from .sim import prepare

    if system is None:
        if controller is not None or overrides:
            raise JetgenError("the robot firmware runs unicycle/jsc with its scenario's "
                              "parameters compiled in; name a SYSTEM for another controller "
                              "or --set")  # fmt: skip
        scenario = scenario or "table4.9"
        run = prepare(systems.get(SYSTEM), CONTROLLER, scenario)
    else:
        run = prepare(systems.load(system), controller, scenario, overrides)
    # built in a directory of this run's own, removed after it: two runs at once, or two
    # systems of one name, never build in one another's files
    with private_build("pil", f"{run.system.name}-{run.controller.name}") as work:
        firmware = build_firmware(scenario, work) if system is None \
            else build_program(run, root, work)  # fmt: skip
        steps: list[PILStep] = []

        def factory(controller, h, method, values):
            steps.append(PILStep(controller, h, method, values, firmware.elf,
                                 program=system is not None, root=root))  # fmt: skip
            return steps[-1]

        try:
            traj = run.simulate(duration, period=run.system.period, implementation=factory)
        finally:
            for s in steps:
                s.close()
    return traj, steps[0], firmware
