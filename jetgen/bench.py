"""``make bench``: what the generated controllers cost, measured side by side in one run.

- **x86**: ns per step of each controller (double, float, fixed) next to CasADi's own codegen
  of the same step Function (its double C for the fixed variant: there is no CasADi fixed
  point), compiled into one program with the same flags, fed the same inputs recorded from the
  scenario's closed loop and timed in alternation; the median over the repetitions, with the
  spread (lowest and highest), and the ratio ours / CasADi (below 1: faster); for double and
  float also the same step rendered without its safety contract (the parameter hash, the
  finiteness of measurement and result), timed in the same alternation: what the contract
  costs.
- **m0**: exact instruction counts on the emulated Cortex-M0 (``jetgen.count``), worst and
  mean over the recorded samples of every scenario a robot or crane controller runs, fixed
  and float, with CasADi's float C of the same step on the same firmware.
- **nmpc**: the robot's point stabilization by nonlinear MPC (``jetgen.nmpc``, CasADi and
  IPOPT): its solve time per control step against the jetgen step, and both closed loops'
  time to reach 1 cm from Table 4.1's start.
- **sil**: simulated seconds per wall second of the cffi loop with each plant and of the SIL
  program.
- **codegen_s**: ``jetgen generate --all`` from a cold recording cache and from a warm one.

``build/bench/report.md`` and ``build/bench/report.json``, with the machine it ran on.
This is a benchmark, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from . import systems
from .codegen import _environment, built_ranges, default_out, describe, prefix_of, render
from .errors import JetgenError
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


def x86(system_name: str, controller: str, variant: str, scenario: str, work: Path,
        samples: int = 1000, reps: int = 31, generated: Path | None = None) -> dict:  # fmt: skip
    """ns per step of ours (the C in ``generated``, default the committed tree) and of
    CasADi's codegen: median and spread over ``reps`` interleaved repetitions."""
    from .count import fixed_fields

    system = systems.get(system_name)
    run = prepare(system, controller, scenario)
    gen_dir = Path(generated or default_out(system_name, controller, variant))
    model = describe(system, controller, variant,
                     ranges=built_ranges(gen_dir, prefix_of(system, controller, variant)))
    ctrl = run.controller
    step = ctrl.step(system.period, "euler", run.values)
    X, Rf, Z = record_inputs(run, samples, variant)
    n = X.shape[0]
    P = ctrl.parameter_vector(run.values)
    fixed = variant == "fixed"
    casadi_real = "float" if variant == "float" else "double"
    casadi_name = f"casadi_{model.prefix}"
    sz_iw, sz_w = casadi_codegen(step.function, casadi_name, casadi_real, work)
    context = {
        "c": model, "casadi_name": casadi_name, "casadi_header": f"{casadi_name}.h",
        "casadi_real": casadi_real, "casadi_work": max(int(sz_w), 1),
        "casadi_iwork": int(sz_iw), "samples": n, "reps": reps, "scenario": scenario,
        "nx": X.shape[1], "nref": Rf.shape[1], "nz": Z.shape[1], "np": len(ctrl.param_names),
        "nu": len(system.inputs), "xs": c_rows(X), "refs": c_rows(Rf), "zs": c_rows(Z),
        "ps": ", ".join(repr(float(v)) for v in P) or "0.0", "fixed": fixed,
    }  # fmt: skip
    if fixed:
        XQ, RQ, ZQ, PQ = fixed_fields(model, system, ctrl, X, Rf, Z, P)
        context.update(xq=c_rows(XQ), rq=c_rows(RQ), zq=c_rows(ZQ),
                       pq=", ".join(c_literal(v) for v in PQ) or "0")
    # What the safety contract costs (double and float): the same step rendered without it
    # (the parameter hash, the finiteness of measurement and result), its symbols renamed,
    # timed in the same alternation as ours and CasADi's.
    bare = not fixed
    context["bare"] = bare
    main = work / "bench_main.c"
    main.write_text(_environment().get_template("bench_main.c.j2").render(context))
    source = f"{prefix_of(system, controller, variant)}.c"
    objects = [str(gen_dir / source), str(work / f"{casadi_name}.c")]
    if bare:
        where = work / "without_contract"
        where.mkdir(exist_ok=True)
        for name, text in render(model, contract=False).items():
            (where / name).write_text(text)
        renamed = [f"-D{model.prefix}_{f}=bare_{model.prefix}_{f}" for f in ("init", "reset",
                                                                             "step")]
        subprocess.run(["cc", *CFLAGS, *renamed, f"-I{where}", "-c", str(where / source),
                        "-o", str(work / "without_contract.o")], check=True)  # fmt: skip
        objects.append(str(work / "without_contract.o"))
    binary = work / "bench"
    subprocess.run(["cc", *CFLAGS, f"-I{gen_dir}", f"-I{work}", str(main), *objects, "-lm",
                    "-o", str(binary)], check=True)  # fmt: skip
    ran = subprocess.run([str(binary)], capture_output=True, text=True)
    if ran.returncode != 0:
        raise JetgenError(f"{system_name}/{controller}/{variant}: the bench program failed "
                          f"(exit {ran.returncode}): {ran.stdout.strip()[:200]}")  # fmt: skip
    lines = ran.stdout.splitlines()
    times = [tuple(float(v) for v in line.split()) for line in lines if not line.startswith("sink")]
    ours, theirs = [t[0] for t in times], [t[1] for t in times]
    ratios = [t[0] / t[1] for t in times]
    row = {"system": system_name, "controller": controller, "variant": variant,
           "scenario": scenario, "ours_ns": statistics.median(ours),
           "ours_spread": [min(ours), max(ours)], "casadi_ns": statistics.median(theirs),
           "casadi_spread": [min(theirs), max(theirs)], "casadi_variant": casadi_real,
           "ratio": statistics.median(ratios), "ratio_spread": [min(ratios), max(ratios)],
           # the fastest repetition of each: on a shared machine, the least disturbed
           "best_ratio": min(ours) / min(theirs)}  # fmt: skip
    if bare:
        row["without_contract_ns"] = statistics.median(t[2] for t in times)
        row["without_contract_ratio"] = statistics.median(t[2] / t[1] for t in times)
    return row


def x86_table(names: list[str], work: Path) -> list[dict]:
    rows = []
    for name in names:
        system = systems.get(name)
        for controller in system.controller_names():
            scenario = controller_scenarios(system, controller)[0].name
            for variant in ("double", "float", "fixed"):
                here = work / f"x86_{name}_{controller}_{variant}"
                here.mkdir(parents=True, exist_ok=True)
                row = x86(name, controller, variant, scenario, here)
                rows.append(row)
                _progress(f"x86 {name}/{controller}/{variant}: {row['ours_ns']:.1f} ns, "
                          f"CasADi {row['casadi_ns']:.1f} ns, ratio {row['ratio']:.2f}")
    return rows


# -- the Cortex-M0 ----------------------------------------------------------------------------
# The systems meant for a Cortex-M0 (the thesis's robot, crane and SpiderCrane loops); the
# built crane and the four-cable SpiderCrane are variations of them, counted by jetgen count.
M0_SYSTEMS = ("unicycle", "overhead-crane", "spidercrane")


def _m0_one(job) -> dict:
    from .count import count

    name, controller, scenario, variant, work = job
    # the robot's first 20 s (2001 samples: what tests/test_count.py counts); the cranes'
    # first 4 s (their recorded inputs fill the firmware's flash sooner)
    samples = 2001 if name == "unicycle" else 400
    c = count(name, controller, variant, scenario, samples=samples, out=work)
    return {"system": name, "controller": controller, "variant": variant, "scenario": scenario,
            "samples": c.samples, "worst": c.worst, "mean": round(c.mean, 1),
            "casadi_worst": c.casadi_worst, "casadi_mean": round(c.casadi_mean, 1)}  # fmt: skip


def m0_table(work: Path, jobs: int) -> list[dict]:
    """Every scenario each controller of M0_SYSTEMS runs, fixed and float; a fixed row's
    ``casadi_worst`` is CasADi's float C of the same step (the float row's)."""
    todo = []
    for name in M0_SYSTEMS:
        system = systems.get(name)
        for controller in system.controller_names():
            for sc in controller_scenarios(system, controller):
                for variant in ("fixed", "float"):
                    todo.append((name, controller, sc.name, variant,
                                 work / "m0" / name / controller / sc.name / variant))
    rows = []
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        for row in pool.map(_m0_one, todo):
            rows.append(row)
            _progress(f"m0 {row['system']}/{row['controller']}/{row['variant']} "
                      f"{row['scenario']}: worst {row['worst']}")
    floats = {(r["system"], r["controller"], r["scenario"]): r for r in rows
              if r["variant"] == "float"}  # fmt: skip
    for r in rows:
        f = floats[(r["system"], r["controller"], r["scenario"])]
        r["float_worst"] = f["worst"]
        r["below_float"] = round(f["worst"] / r["worst"], 2)
        if r["variant"] == "fixed":
            r["casadi_worst"], r["casadi_mean"] = f["casadi_worst"], f["casadi_mean"]
    return rows


# -- nonlinear MPC ----------------------------------------------------------------------------
def nmpc_row(jetgen_ns: float) -> dict:
    from . import nmpc

    system = systems.get("unicycle")
    run = prepare(system, "jsc", "table4.1")
    x0 = [run.values[f"x{i}_0"] for i in (1, 2, 3)]
    mpc = nmpc.closed_loop(x0, duration=120.0, radius=0.01)
    solve_ns = [s * 1e9 for s in mpc.solve_s]
    jsc = run.simulate(duration=60.0, period=system.period)
    jsc_1cm = _time_to(jsc, 0.01)
    bounded = prepare(system, "jsc", "table4.1", {"v_max": nmpc.V_MAX, "w_max": nmpc.W_MAX})
    jsc_bounded = _time_to(bounded.simulate(duration=120.0, period=system.period), 0.01)
    return {"jetgen_ns": jetgen_ns, "nmpc_median_ns": statistics.median(solve_ns),
            "nmpc_max_ns": max(solve_ns), "ratio": statistics.median(solve_ns) / jetgen_ns,
            "nmpc_steps": len(solve_ns), "nmpc_failures": mpc.failures,
            "nmpc_time_to_1cm_s": mpc.time_to(0.01), "jsc_time_to_1cm_s": jsc_1cm,
            "jsc_bounded_time_to_1cm_s": jsc_bounded, "horizon": nmpc.HORIZON, "dt": nmpc.DT}


def _time_to(traj, radius: float) -> float:
    inside = np.hypot(traj["x1"], traj["x2"]) <= radius
    return float(traj.t[np.argmax(inside)]) if inside.any() else math.inf


# -- software in the loop ---------------------------------------------------------------------
SIL_RUNS = (("unicycle", "jsc", "table4.9"), ("unicycle", "jsc", "table4.1"),
            ("overhead-crane", "jsc", "table5.1"), ("spidercrane", "jsc", None))  # fmt: skip


def sil_table(work: Path) -> list[dict]:
    from .sil import build_sil, c_implementation, run_sil

    rows = []
    for name, controller, scenario in SIL_RUNS:
        system = systems.get(name)
        scenario = scenario or controller_scenarios(system, controller)[0].name
        run = prepare(system, controller, scenario)
        period = system.period
        for backend in ("python", "c-double", "c-fixed"):
            impl = None if backend == "python" else c_implementation(backend[2:])
            run.simulate(duration=min(1.0, run.scenario.duration), period=period,
                         implementation=impl)  # (loads the module)
            start = time.perf_counter()
            traj = run.simulate(period=period, implementation=impl)
            wall = time.perf_counter() - start
            rows.append({"system": name, "controller": controller, "scenario": scenario,
                         "plant": run.plant.name, "loop": f"cffi {backend}" if impl else
                         "python (CasADi step)", "simulated_s": float(traj.t[-1]),
                         "wall_s": wall, "real_time_factor": float(traj.t[-1]) / wall})  # fmt: skip
            _progress(f"sil {name}/{controller} {scenario} {backend}: "
                      f"{rows[-1]['real_time_factor']:.0f}x real time")
        binary = build_sil(name, controller, "double", scenario,
                           out=work / "sil" / name / controller / scenario)  # fmt: skip
        start = time.perf_counter()
        run_sil(binary)
        wall = time.perf_counter() - start
        rows.append({"system": name, "controller": controller, "scenario": scenario,
                     "plant": run.plant.name, "loop": "SIL program (double)",
                     "simulated_s": run.scenario.duration, "wall_s": wall,
                     "real_time_factor": run.scenario.duration / wall})  # fmt: skip
        _progress(f"sil {name}/{controller} {scenario} program: "
                  f"{rows[-1]['real_time_factor']:.0f}x real time")
    return rows


# -- code generation --------------------------------------------------------------------------
def codegen_seconds(work: Path) -> dict:
    """``jetgen generate --all`` in a fresh process: from an empty recording cache, then
    again from the cache the first run filled."""
    env = {**os.environ, "JETGEN_BUILD": str(work / "codegen-cache")}
    out = {}
    for kind in ("cold", "warm"):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "jetgen", "generate", "--all", "--root",
                        str(work / f"codegen-{kind}")], check=True, env=env,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        out[kind] = time.perf_counter() - start
        _progress(f"codegen {kind}: {out[kind]:.1f} s")
    return out


# -- the report -------------------------------------------------------------------------------
def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cc = subprocess.run(["cc", "--version"], capture_output=True, text=True).stdout
    return {"cpu": cpu, "cores": os.cpu_count(), "system": platform.platform(),
            "python": platform.python_version(), "casadi": ca.__version__,
            "cc": cc.splitlines()[0] if cc else "?",
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}  # fmt: skip


def _progress(text: str) -> None:
    print(f"bench: {text}", file=sys.stderr, flush=True)


def markdown(report: dict) -> str:
    m = report["machine"]
    out = [f"# jetgen benchmark, {m['date']}", "",
           f"{m['cpu']}, {m['cores']} cores, {m['system']}; Python {m['python']}, CasADi "
           f"{m['casadi']}, {m['cc']}.", ""]  # fmt: skip
    if "x86" in report:
        out += ["## x86: ns per step, ours against CasADi's codegen of the same Function", "",
                "Median of interleaved repetitions, [lowest, highest]; the ratio: the median "
                "of the repetitions' ratios, and that of the fastest repetitions; CasADi in "
                "double for the fixed variant.", "",
                "The last column is the same step without its safety contract (the parameter "
                "hash, the finiteness of measurement and result), timed in the same "
                "alternation, and its ratio to CasADi: what the contract costs.", "",
                "| controller | variant | ours ns | CasADi ns | ratio | fastest / fastest "
                "| without the contract |",
                "|---|---|---|---|---|---|---|"]  # fmt: skip
        for r in report["x86"]:
            bare = (f"{r['without_contract_ns']:.1f} ns, {r['without_contract_ratio']:.2f}"
                    if "without_contract_ns" in r else "")  # fmt: skip
            out.append(f"| {r['system']}/{r['controller']} | {r['variant']} | "
                       f"{r['ours_ns']:.1f} [{r['ours_spread'][0]:.1f}, "
                       f"{r['ours_spread'][1]:.1f}] | "
                       f"{r['casadi_ns']:.1f} [{r['casadi_spread'][0]:.1f}, "
                       f"{r['casadi_spread'][1]:.1f}] | {r['ratio']:.2f} | "
                       f"{r['best_ratio']:.2f} | {bare} |")  # fmt: skip
        out.append("")
    if "m0" in report:
        out += ["## Cortex-M0: exact instructions per step (QEMU, -icount)", "",
                "Over the first samples of each closed loop (the robot's 2001, 20 s; the cranes' "
                "400); CasADi's float C of the same step in the same firmware; the last column "
                "is the float build's worst over this one's.", "",
                "| controller | scenario | variant | samples | worst | mean | CasADi float worst "
                "| float / this |", "|---|---|---|---|---|---|---|---|"]
        for r in report["m0"]:
            out.append(f"| {r['system']}/{r['controller']} | {r['scenario']} | {r['variant']} | "
                       f"{r['samples']} | {r['worst']} | {r['mean']} | {r['casadi_worst']} | "
                       f"{r['below_float']} |")  # fmt: skip
        out.append("")
    if "nmpc" in report:
        n = report["nmpc"]
        out += ["## Nonlinear MPC of the robot (CasADi + IPOPT) against the jetgen step", "",
                f"Horizon {n['horizon']} x {n['dt']} s, point stabilization from Table 4.1's "
                "start, warm-started.", "",
                "| | per control step | time to 1 cm |", "|---|---|---|",
                f"| jetgen unicycle/jsc/double (x86) | {n['jetgen_ns']:.0f} ns | "
                f"{n['jsc_time_to_1cm_s']:.2f} s (Table 4.1, unbounded) |",
                f"| same, bounded as the NMPC (|v| <= 0.6, |w| <= pi/4) | | "
                f"{n['jsc_bounded_time_to_1cm_s']:.2f} s |",
                f"| NMPC, IPOPT | median {n['nmpc_median_ns'] / 1e6:.2f} ms, max "
                f"{n['nmpc_max_ns'] / 1e6:.2f} ms | {n['nmpc_time_to_1cm_s']:.2f} s |", "",
                f"Ratio of the medians: {n['ratio']:.0f}.", ""]  # fmt: skip
    if "sil" in report:
        out += ["## Software in the loop: simulated seconds per wall second", "",
                "| controller | scenario | plant | loop | real-time factor |",
                "|---|---|---|---|---|"]  # fmt: skip
        for r in report["sil"]:
            out.append(f"| {r['system']}/{r['controller']} | {r['scenario']} | {r['plant']} | "
                       f"{r['loop']} | {r['real_time_factor']:.0f}x |")
        out.append("")
    if "codegen_s" in report:
        c = report["codegen_s"]
        out += ["## Code generation of every system", "",
                f"`jetgen generate --all`: {c['cold']:.1f} s from an empty recording cache, "
                f"{c['warm']:.1f} s from a warm one.", ""]  # fmt: skip
    return "\n".join(out)


PARTS = ("x86", "m0", "nmpc", "sil", "codegen")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m jetgen.bench", description=__doc__.split("\n")[0])
    ap.add_argument("systems", nargs="*", help="systems of the x86 table (default: all)")
    ap.add_argument("--only", action="append", choices=PARTS,
                    help="run only these parts (repeatable; default: all)")
    ap.add_argument("--out", default=str(Path("build") / "bench"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    parts = args.only or list(PARTS)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"machine": machine()}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if "x86" in parts:
            report["x86"] = x86_table(args.systems or systems.names(), work)
        if "m0" in parts:
            report["m0"] = m0_table(out, args.jobs)
        if "nmpc" in parts:
            rows = [r for r in report.get("x86", []) if (r["system"], r["controller"],
                    r["variant"]) == ("unicycle", "jsc", "double")]  # fmt: skip
            jetgen_ns = rows[0]["ours_ns"] if rows else x86(
                "unicycle", "jsc", "double", "table4.1", work / "nmpc")["ours_ns"]
            report["nmpc"] = nmpc_row(jetgen_ns)
        if "sil" in parts:
            report["sil"] = sil_table(out)
        if "codegen" in parts:
            report["codegen_s"] = codegen_seconds(work)
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    (out / "report.md").write_text(markdown(report) + "\n")
    print(markdown(report))
    print(f"\nbench: {out / 'report.md'} and {out / 'report.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
