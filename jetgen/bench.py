"""``make bench``: ns per step of each generated controller next to CasADi's own codegen.

Both implementations of the same discrete step Function are compiled into one
program with the same flags, fed the same inputs recorded from the
scenario's closed loop, and timed in alternation; the best of several
repetitions is reported, with the ratio ours / CasADi (below 1: faster).
This is a benchmark, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from . import systems
from .codegen import _environment, default_out, describe, prefix_of
from .flatsys import controller_scenarios
from .sim import prepare, record_inputs

CFLAGS = ["-std=c99", "-O2"]


def c_literal(v) -> str:
    """A number as a C literal: integers as they are (INT32_MIN spelled), reals by repr."""
    if isinstance(v, (np.integer, int)):
        return "INT32_MIN" if int(v) == -(2**31) else str(int(v))
    return repr(float(v))


def c_rows(array: np.ndarray) -> str:
    """A 2-D array as the initializer of a C array of rows (a zero row where a row is empty)."""
    if array.shape[1] == 0:
        return ", ".join("{0}" for _ in range(array.shape[0]))
    return ", ".join("{" + ", ".join(c_literal(v) for v in row) + "}" for row in array)


def casadi_codegen(step_function, name: str, real: str, work: Path) -> tuple[int, int]:
    """CasADi's own C for the very SX Function our emitter walks; (iw, w) sizes."""
    fun = ca.Function(name, step_function.sx_in(), step_function(*step_function.sx_in()))
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_real": real})
    gen.add(fun)
    gen.generate(str(work) + "/")
    return int(fun.sz_iw()), int(fun.sz_w())


def bench(system_name: str, controller: str, variant: str, scenario: str, work: Path,
          samples: int = 1000, reps: int = 30) -> tuple[float, float]:  # fmt: skip
    system = systems.get(system_name)
    run = prepare(system, controller, scenario)
    model = describe(system, controller, variant)
    ctrl = run.controller
    step = ctrl.step(system.period, "euler", run.values)
    X, Rf, Z = record_inputs(run, samples)
    n = X.shape[0]
    casadi_real = "float" if variant == "float" else "double"
    casadi_name = f"casadi_{model.prefix}"
    sz_iw, sz_w = casadi_codegen(step.function, casadi_name, casadi_real, work)
    context = {
        "c": model, "casadi_name": casadi_name, "casadi_header": f"{casadi_name}.h",
        "casadi_real": casadi_real, "casadi_work": max(int(sz_w), 1),
        "casadi_iwork": int(sz_iw), "samples": n, "reps": reps, "scenario": scenario,
        "nx": X.shape[1], "nref": Rf.shape[1], "nz": Z.shape[1], "np": len(ctrl.param_names),
        "nu": len(system.inputs), "xs": c_rows(X), "refs": c_rows(Rf), "zs": c_rows(Z),
        "ps": ", ".join(repr(float(v)) for v in ctrl.parameter_vector(run.values)) or "0.0",
    }  # fmt: skip
    main = work / "bench_main.c"
    main.write_text(_environment().get_template("bench_main.c.j2").render(context))
    gen_dir = default_out(system_name, controller, variant)
    binary = work / "bench"
    subprocess.run(["cc", *CFLAGS, f"-I{gen_dir}", f"-I{work}", str(main),
                    str(gen_dir / f"{prefix_of(system, controller, variant)}.c"),
                    str(work / f"{casadi_name}.c"), "-lm", "-o", str(binary)],
                   check=True)  # fmt: skip
    ours, theirs, _ = subprocess.run([str(binary)], check=True, capture_output=True,
                                     text=True).stdout.split()  # fmt: skip
    return float(ours), float(theirs)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    names = argv or systems.names()
    print(f"{'controller':<34} {'ours ns':>9} {'casadi ns':>10} {'ratio':>7}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            system = systems.get(name)
            for controller in system.controller_names():
                scenario = controller_scenarios(system, controller)[0].name
                for variant in ("double", "float"):
                    work = Path(tmp) / f"{name}_{controller}_{variant}"
                    work.mkdir()
                    ours, theirs = bench(name, controller, variant, scenario, work)
                    label = f"{name}/{controller}/{variant}"
                    print(f"{label:<34} {ours:9.1f} {theirs:10.1f} {ours / theirs:7.2f}",
                          flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
