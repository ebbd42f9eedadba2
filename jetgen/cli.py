"""The ``jetgen`` command line.

Exit codes: 0 success, 2 bad usage or bad input (one line on stderr, no
traceback), 1 a comparison outside its tolerance.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from . import systems
from .controller import DISCRETIZATIONS
from .errors import JetgenError
from .params import parse_assignment

BACKENDS = ("python",)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        raise JetgenError(message)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jetgen", description="jet-scheduling controllers for flat systems")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    p_list = sub.add_parser("list", help="systems, their controllers, scenarios and parameters")
    p_list.add_argument("system", nargs="?", help="show one system's parameters in full")

    p_sim = sub.add_parser("simulate", help="closed-loop simulation of a scenario")
    p_sim.add_argument("system")
    p_sim.add_argument("--controller", help="default: the scenario's, else the first")
    p_sim.add_argument("--scenario", help="default: the system's first scenario")
    p_sim.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="any parameter by its thesis name, e.g. kp=10 or x3_0=50")
    p_sim.add_argument("--backend", choices=BACKENDS, default="python")
    p_sim.add_argument("--duration", type=float, help="seconds (default: the scenario's)")
    p_sim.add_argument("--period", type=float,
                       help="sampled loop at this period h [s] (default: the scenario's, "
                            "else continuous)")
    p_sim.add_argument("--discretization", choices=DISCRETIZATIONS, default="euler",
                       help="scheduler discretization in the sampled loop")
    p_sim.add_argument("--csv", type=Path, help="write the trajectory as CSV")
    p_sim.add_argument("--plot", type=Path, help="write a PNG figure of the trajectory")
    return parser  # fmt: skip


def _atomic_write(path: Path, write) -> None:
    """Write through a temporary file in the same directory, then rename."""
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise JetgenError(f"cannot write {path}: directory {directory} does not exist")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise JetgenError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _cmd_list(args) -> int:
    names = [args.system] if args.system else systems.names()
    for name in names:
        s = systems.get(name)
        print(f"{s.name}: {s.title}")
        print("  controllers:")
        for c in s.controller_names():
            print(f"    {c:<16} {s.controller_doc(c)}")
        print("  scenarios:")
        for sc in s.scenarios:
            print(f"    {sc.name:<16} {sc.description}")
        if args.system:
            print("  parameters (--set NAME=VALUE; also NAME_0 for every state):")
            for q in s.params:
                print(f"    {q.name:<16} {q.default:<10g} {q.doc}")
            for o in s.options:
                print(f"    {o.name:<16} {o.default:<10} {'|'.join(o.choices)}: {o.doc}")
            plants = ", ".join(f"{n} ({pl.doc})" for n, pl in s.plants().items())
            print(f"    {'plant':<16} {s.default_plant().name:<10} {plants}")
        else:
            params = ", ".join(f"{q.name}={q.default:g}" for q in s.params)
            print(f"  parameters: {params}")
    return 0


def _cmd_simulate(args) -> int:
    from .sim import prepare

    system = systems.get(args.system)
    overrides = dict(parse_assignment(a) for a in args.set)
    run = prepare(system, args.controller, args.scenario, overrides)
    if args.period is not None and not args.period > 0:
        raise JetgenError(f"--period must be positive, got {args.period}")
    period = args.period if args.period is not None else run.scenario.period
    traj = run.simulate(args.duration, period=period, discretization=args.discretization)
    if args.csv:
        _atomic_write(args.csv, traj.to_csv)
    if args.plot:
        from .plots import plot_trajectories

        _atomic_write(args.plot, lambda p: plot_trajectories([traj], p, plane=system.plane))
    final = ", ".join(f"{n}={traj.final(n):.6g}" for n in traj.columns)
    print(f"{system.name}/{run.controller.name}/{run.scenario.name} ({traj.mode}), "
          f"t={traj.t[-1]:g} s: {final}")  # fmt: skip
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _build_parser().parse_args(argv)
        if args.command == "list":
            return _cmd_list(args)
        return _cmd_simulate(args)
    except JetgenError as exc:
        print(f"jetgen: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
