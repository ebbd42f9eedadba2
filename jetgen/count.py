"""Exact instruction counts of a generated controller on the emulated Cortex-M0.

A firmware for QEMU's ``microbit`` board (``firmware/common``: vector table,
reset handler, linker script, semihosting) steps the controller over inputs
recorded from the scenario's closed loop and reads SysTick, clocked by the
core, around each call; with ``-icount shift=10`` every instruction advances
it by 16.384 ticks, so counts are exact and repeat.  CasADi's own codegen of
the same Function is counted in the same firmware, for the ratio.

``profile=True`` also says where the instructions go: the firmware is built with debug
information and QEMU logs every instruction it executes (one per translation block); the
instructions executed from the call of the step to its return are attributed to the
innermost function they belong to, inlined helpers included (addr2line), per step.
"""

from __future__ import annotations

import collections
import importlib.resources
import math
import os
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import systems
from .bench import c_literal, c_rows, casadi_codegen
from .buildcache import private_build
from .codegen import _environment, built_ranges, check_current, default_out, describe, prefix_of
from .errors import JetgenError, compiler_message
from .sim import prepare, record_inputs

FIRMWARE = Path(str(importlib.resources.files("jetgen.firmware") / "common"))
ARM_FLAGS = ["-std=c99", "-O2", "-mcpu=cortex-m0", "-mthumb", "-mfloat-abi=soft",
             "-specs=nano.specs", "-nostartfiles"]  # fmt: skip
QEMU = ["qemu-system-arm", "-M", "microbit", "-nographic", "-monitor", "none", "-serial", "none",
        "-semihosting-config", "enable=on,target=native", "-icount", "shift=10"]  # fmt: skip


REPORT = re.compile(r"(ours|casadi) worst (\d+) total (\d+)")


@dataclass
class Counts:
    worst: int
    mean: float
    casadi_worst: int
    casadi_mean: float
    samples: int
    # with profile=True: instructions per step by (innermost, inlined) function, most first
    functions: dict[str, float] = field(default_factory=dict)


def _scaled(values: np.ndarray, fracs: list[int], bits: list[int] | None = None) -> np.ndarray:
    """Rows of values as the integers of their fields (int32, or the given widths)."""
    from .codegen.fixemit import to_field

    bits = bits or [32] * len(fracs)
    rows = np.atleast_2d(values)
    return np.array([[to_field(float(v), f, b) for v, f, b in zip(row, fracs, bits, strict=True)]
                     for row in rows], dtype=np.int64).reshape(rows.shape)  # fmt: skip


def fixed_fields(model, system, ctrl, X, Rf, Z, P):
    """Recorded measurements, references, states and parameters as the integers of the
    fixed-point step's fields (the int16_t ones for narrow parameters); a parameter its
    field cannot hold is refused (``fixemit.parameter_field``), as the SIL wrapper does."""
    from .codegen.fixemit import parameter_field

    params = np.array([parameter_field(m, float(v), model.fracs[m], 16 if m in model.narrow
                                       else 32) for m, v in zip(ctrl.param_names, P,
                                                                strict=True)], dtype=np.int64)
    return (_scaled(X, [model.fracs[m] for m in system.states]),
            _scaled(Rf, [model.fracs[m] for m in ctrl.reference_names]),
            _scaled(Z, [model.fracs[m] for m in ctrl.state_names]), params)  # fmt: skip


def count(system_name: str, controller: str, variant: str, scenario: str | None = None,
          samples: int = 400, out: Path | str | None = None, root: Path | str | None = None,
          options: dict[str, str] | None = None, profile: bool = False) -> Counts:  # fmt: skip
    """The exact counts of ``controller``'s step on ``scenario``'s first ``samples`` inputs.
    The firmware is built in ``out``; without it, in a directory of this run's own under
    build/count (``private_build``), removed afterwards."""
    if out is not None:
        return _count(system_name, controller, variant, scenario, samples, Path(out), root,
                      options, profile)  # fmt: skip
    with private_build("count", f"{system_name}-{controller}-{variant}") as work:
        return _count(system_name, controller, variant, scenario, samples, Path(work), root,
                      options, profile)  # fmt: skip


def _count(system_name: str, controller: str, variant: str, scenario: str | None,
           samples: int, out: Path, root: Path | str | None, options: dict[str, str] | None,
           profile: bool) -> Counts:  # fmt: skip
    system = systems.get(system_name)
    run = prepare(system, controller, scenario, options)
    gen = default_out(system_name, controller, variant, root)
    check_current(gen, run.controller, variant, root)
    model = describe(system, controller, variant, run.options,
                     built_ranges(gen, prefix_of(system, controller, variant)))  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    X, Rf, Z = record_inputs(run, samples, variant)
    n = X.shape[0]
    P = run.controller.parameter_vector(run.values)
    fixed = variant == "fixed"
    casadi_name, sz_iw, sz_w = "", 0, 1
    if fixed:  # the firmware reads Q-scaled integers; there is no CasADi fixed point
        ctrl = run.controller
        X, Rf, Z, P = fixed_fields(model, system, ctrl, X, Rf, Z, P)
    else:
        casadi_name = f"casadi_{model.prefix}"
        step = run.controller.step(system.period, "euler", run.values)
        sz_iw, sz_w = casadi_codegen(step.function, casadi_name, model.ctype, out)
    context = {
        "c": model, "casadi_name": casadi_name, "casadi_work": max(sz_w, 1),
        "casadi_iwork": sz_iw, "samples": n, "scenario": run.scenario.name,
        "nx": X.shape[1], "nref": Rf.shape[1], "nz": Z.shape[1],
        "np": len(run.controller.param_names), "nu": len(system.inputs),
        "xs": c_rows(X), "refs": c_rows(Rf), "zs": c_rows(Z),
        "ps": ", ".join(c_literal(v) for v in P) or "0",
    }  # fmt: skip
    main = out / "count_main.c"
    main.write_text(_environment().get_template("count_main.c.j2").render(context))
    elf = out / "count.elf"
    command = ["arm-none-eabi-gcc", *ARM_FLAGS, f"-T{FIRMWARE / 'microbit.ld'}",
               f"-I{FIRMWARE}", f"-I{gen}", f"-I{out}", str(main),
               str(gen / f"{prefix_of(system, controller, variant)}.c"),
               *([str(out / f"{casadi_name}.c")] if casadi_name else []),
               str(FIRMWARE / "startup.c"),
               str(FIRMWARE / "semihost.c"), "-lm", "-o", str(elf),
               *(["-g"] if profile else [])]  # fmt: skip
    built = subprocess.run(command, capture_output=True, text=True,
                           env={**os.environ, "LC_ALL": "C"})  # ld's messages untranslated
    if built.returncode != 0:
        over = FLASH_OVERFLOW.search(built.stderr)
        if over:  # the recorded inputs are the firmware's bulk: say how many fit
            width = 8 if model.ctype == "double" else 4
            per_sample = width * sum(max(k, 1) for k in X.shape[1:] + Rf.shape[1:] + Z.shape[1:])
            # up to 7 bytes of alignment fill after the tables can come and go with the count
            fits = n - math.ceil((int(over.group(1)) + 7) / per_sample)
            raise JetgenError(
                f"{n} samples of recorded inputs do not fit the board's flash beside the step "
                f"({over.group(1)} bytes over): " + (f"give --samples {fits} or fewer"
                if fits >= 1 else "the step itself is too large for it"))  # fmt: skip
        raise JetgenError(f"building the counting firmware failed: "
                          f"{compiler_message(built.stderr)}")  # fmt: skip
    trace = out / "trace.log"
    tracing = [*_one_instruction_per_block(), "-d", "exec,nochain", "-D", str(trace)] \
        if profile else []  # fmt: skip
    try:
        ran = subprocess.run([*QEMU, *tracing, "-kernel", str(elf)], capture_output=True,
                             text=True, timeout=600)  # fmt: skip
        text = ran.stdout + ran.stderr  # semihosting text arrives on stderr
        functions = _attribute(trace, elf, f"{model.prefix}_step", n) \
            if profile and ran.returncode == 0 else {}  # fmt: skip
    finally:
        trace.unlink(missing_ok=True)
    found = {who: (int(worst), int(total))
             for who, worst, total in REPORT.findall(text)}  # fmt: skip
    if ran.returncode != 0 or "ours" not in found:
        raise JetgenError(
            f"the counting firmware did not report (exit {ran.returncode}): {text[:200]}"
        )
    (worst, total), (cworst, ctotal) = found["ours"], found.get("casadi", (0, 0))
    return Counts(worst, total / n, cworst, ctotal / n, n, functions)


def _one_instruction_per_block() -> list[str]:
    """QEMU's switch for one instruction per translation block: -singlestep up to 8.0, an
    accelerator property from 8.1 on (where -singlestep went away)."""
    version = subprocess.run(["qemu-system-arm", "--version"], capture_output=True, text=True)
    found = re.search(r"version (\d+)\.(\d+)", version.stdout)
    if found is None:
        raise JetgenError(f"cannot tell QEMU's version from {version.stdout.strip()[:80]!r}")
    major, minor = int(found.group(1)), int(found.group(2))
    return ["-singlestep"] if (major, minor) < (8, 1) else ["-accel", "tcg,one-insn-per-tb=on"]


FLASH_OVERFLOW = re.compile(r"region `FLASH' overflowed by (\d+) bytes")
TRACED = re.compile(r"\[[0-9a-f]+/([0-9a-f]+)/[0-9a-f]+/[0-9a-f]+\] (\S+)$")


def _attribute(trace: Path, elf: Path, step: str, steps: int) -> dict[str, float]:
    """Instructions per step by innermost function, from QEMU's exec log: every instruction
    from the firmware's call of ``step`` until it is back in main."""
    executed: collections.Counter[int] = collections.Counter()
    names: dict[int, str] = {}
    inside = False
    with trace.open() as log:
        for line in log:
            hit = TRACED.search(line)
            if hit is None:
                continue
            pc, symbol = int(hit.group(1), 16), hit.group(2)
            if symbol == step:
                inside = True
            elif symbol == "main":
                inside = False
            if inside:
                executed[pc] += 1
                names[pc] = symbol
    if not executed:
        raise JetgenError(f"the profile found no instruction of {step} in QEMU's log")
    pcs = sorted(executed)
    resolved = subprocess.run(["arm-none-eabi-addr2line", "-e", str(elf), "-i", "-f", "-a"],
                              input="\n".join(hex(pc) for pc in pcs), capture_output=True,
                              text=True)  # fmt: skip
    if resolved.returncode != 0:
        raise JetgenError(f"addr2line failed: {resolved.stderr.strip()[:200]}")
    lines = resolved.stdout.splitlines()
    innermost: dict[int, str] = {}
    for i, line in enumerate(lines):
        if line.startswith("0x"):  # the function follows its address, innermost first
            innermost[int(line, 16)] = lines[i + 1]
    by_function: collections.Counter[str] = collections.Counter()
    for pc in pcs:
        name = innermost.get(pc, "??")
        by_function[names[pc] if name == "??" else name] += executed[pc]
    return {name: total / steps for name, total in by_function.most_common()}
