"""Long closed loops (``make long``): what ``make test`` checks on a scenario's length, run
for minutes, with the figures written to out/long/report.md.

- SpiderCrane's circle with the fixed-point JSC for 10 minutes (issue 13), on the
  laboratory-like plant:
  - in lockstep (one loop driven by Python, the C controller beside it on the same
    measurements): the largest command difference, as the cable length the PD would need to
    produce it (|du| / kp), against 1 mm; the status identical;
  - two closed loops, C against Python, without the winches' friction: the largest load
    position deviation against 1 mm;
  - the same with friction, reported: stick-slip decides at each sample whether a winch
    moves, and two loops whose commands differ by round-off part (float parts as well).

- An hour on a circle in fixed point and float (issue 12: no format may depend on how long a
  run lasts): the robot's jsc on Table 4.9 and the example car's (examples/car.py, its C
  generated into out/long), C against Python closed loops on the same plant, held to the
  tolerance table (fixed point 1e-3, float 1e-4, in m and rad); and the example shaft's
  (examples/shaft.py), an angle output whose reference winds 36000 rad in the hour.

- The car's hour on the emulated Cortex-M0 (``jetgen pil``): its fixed C on the board, in
  lockstep with the plant, every command bit-identical to the host's fixed C, and the exact
  worst step over the hour.

Usage: python tools/long.py [--minutes M] [--hours H]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from jetgen import systems
from jetgen.codegen import generate
from jetgen.compare import compare
from jetgen.errors import JetgenError
from jetgen.sim import prepare

OUT = Path("out/long")

def _largest(result, names):
    return max(d.largest for d in result.deviations if d.signal in names)

def spidercrane_circle(minutes: float) -> list[str]:
    crane = systems.get("spidercrane")
    kp = crane.nominal_values()["kp"]
    load = ("x1", "x2", "x3")
    seconds = 60.0 * minutes
    rows = []

    def run(label, values, variant, lockstep):
        start = time.perf_counter()
        result = compare(prepare(crane, "jsc", "circle", values), variant, seconds,
                         lockstep=lockstep)  # fmt: skip
        wall = time.perf_counter() - start
        if lockstep:
            du = _largest(result, crane.inputs)
            ok = result.ok and du / kp <= 1e-3
            figure = f"largest du {du:.3g} V = {1e3 * du / kp:.3g} mm of cable at kp; status equal"
        else:
            dx = _largest(result, load)
            ok = dx <= 1e-3
            figure = f"largest load deviation {1e3 * dx:.3g} mm"
        line = (f"| spidercrane/jsc/circle {seconds:g} s | {label} | c-{variant} | {figure} | "
                f"{'ok' if ok else 'OUTSIDE'} | {wall:.0f} s |")  # fmt: skip
        print(line, flush=True)
        return line, ok

    cases = [
        ("lockstep, friction and noise", {}, "fixed", True),
        ("lockstep, friction and noise", {}, "float", True),
        ("closed loops, no friction", {"u_stick": 0.0}, "fixed", False),
        ("closed loops, no friction", {"u_stick": 0.0}, "float", False),
        ("closed loops, friction (reported)", {}, "fixed", False),
        ("closed loops, friction (reported)", {}, "float", False),
    ]
    failed = False
    for label, values, variant, lockstep in cases:
        line, ok = run(label, values, variant, lockstep)
        rows.append(line)
        failed |= not ok and "reported" not in label
    return rows, failed

def _generated_here(system, controller: str, variant: str) -> Path | None:
    """The root of the C a run reads: a user's file has its C generated under OUT (None:
    jetgen's own systems, whose C is the committed generated/)."""
    if systems.origin(system.name) == "jetgen":
        return None
    root = OUT / "root"
    generate(system.name, controller, variant,
             out=root / "generated" / system.name / controller / variant)  # fmt: skip
    return root


def hour_on_a_circle(hours: float) -> tuple[list[str], bool]:
    seconds = 3600.0 * hours
    car = Path(__file__).resolve().parents[1] / "examples" / "car.py"
    cases = [("unicycle", "jsc", "table4.9", variant) for variant in ("fixed", "float")]
    cases += [(str(car), "jsc", "circle", variant) for variant in ("fixed", "float")]
    shaft = car.with_name("shaft.py")  # an angle output: its reference winds for the hour
    cases += [(str(shaft), "jsc", "turn", variant) for variant in ("fixed", "float")]
    rows, failed = [], False
    for spec, controller, scenario, variant in cases:
        system = systems.load(spec)
        root = _generated_here(system, controller, variant)
        start = time.perf_counter()
        result = compare(prepare(system, controller, scenario), variant, seconds, root=root)
        wall = time.perf_counter() - start
        held = [d for d in result.deviations if d.tolerance is not None]
        figure = ", ".join(f"{d.signal} {d.largest:.2g}" for d in held)
        c_status, py_status = result.c.columns.get("status"), result.python.columns.get("status")
        same = c_status is None or bool((c_status == py_status).all())
        figure += "; status " + ("identical" if same else "differs")
        line = (f"| {system.name}/{controller}/{scenario} {seconds:g} s | closed loops | "
                f"c-{variant} | largest {figure} | {'ok' if result.ok else 'OUTSIDE'} | "
                f"{wall:.0f} s |")  # fmt: skip
        print(line, flush=True)
        rows.append(line)
        failed |= not result.ok
    return rows, failed


def hour_on_the_board(hours: float) -> tuple[list[str], bool]:
    from jetgen.pil import run_pil

    seconds = 3600.0 * hours
    car = str(Path(__file__).resolve().parents[1] / "examples" / "car.py")
    root = _generated_here(systems.load(car), "jsc", "fixed")
    start = time.perf_counter()
    traj, pil, _ = run_pil("circle", seconds, car, "jsc", None, root)
    wall = time.perf_counter() - start
    counts = pil.instructions
    ok = pil.mismatches == 0 and len(counts) == len(traj.t)
    figure = (f"{len(counts)} periods, commands bit-identical to the host's: "
              f"{'yes' if pil.mismatches == 0 else f'{pil.mismatches} differ'}; worst step "
              f"{max(counts)} instructions, mean {sum(counts) / len(counts):.1f}")  # fmt: skip
    line = (f"| car/jsc/circle {seconds:g} s | PIL, Cortex-M0 under QEMU | c-fixed | {figure} | "
            f"{'ok' if ok else 'DIFFERS'} | {wall:.0f} s |")  # fmt: skip
    print(line, flush=True)
    return [line], not ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="SpiderCrane's circle")
    parser.add_argument("--hours", type=float, default=1.0, help="the robot's and the car's")
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    header = ["| run | loop | variant | figure | verdict | wall |", "|---|---|---|---|---|---|"]
    rows, failed = spidercrane_circle(args.minutes)
    for part in (hour_on_a_circle, hour_on_the_board):
        more, failed_too = part(args.hours)
        rows += more
        failed |= failed_too
    report = OUT / "report.md"
    report.write_text("# make long\n\n" + "\n".join(header + rows) + "\n")
    print(f"wrote {report}")
    return 1 if failed else 0

if __name__ == "__main__":
    try:
        sys.exit(main())
    except JetgenError as error:
        print(f"long: {error}", file=sys.stderr)
        sys.exit(2)
