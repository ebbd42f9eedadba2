"""The ``jetgen`` command line.

Exit codes: 0 success, 2 bad usage or bad input (one line on stderr, no
traceback), 1 a comparison outside its tolerance.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from . import flatsys, interrupts, systems
from .controller import DISCRETIZATIONS
from .entry import end_by_sigint
from .errors import JetgenError
from .params import parse_assignment, parse_number
from .sim import MAX_SAMPLES

BACKENDS = ("python", "c-double", "c-float", "c-fixed")
BACKEND_HELP = ("python: the scenario's own loop (continuous where it has no period); c-*: "
                "the generated C, sampled at the system's period")
VARIANTS = flatsys.VARIANTS
SYSTEM_HELP = "a system name (jetgen list), or a file path/to/system.py[:ClassName]"


MAX_WALL = 3600.0  # s: the default bound on one closed loop's wall time


def _seconds(text: str) -> float:
    """A positive, finite number of seconds, written in ASCII decimal."""
    try:
        value = parse_number("seconds", text)
    except JetgenError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number of seconds") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _integer(what: str, low: int, high: int | None = None):
    """An argparse type: an integer in ASCII decimal from low to high, else 'is not WHAT'."""

    def parse(text: str) -> int:
        if not (text.isascii() and text.isdigit() and low <= int(text)
                and (high is None or int(text) <= high)):  # fmt: skip
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}")
        return int(text)

    return parse


_jobs = _integer("a number of processes (1 to 1024)", 1, 1024)
_count = _integer("a positive integer", 1)
_seed = _integer("a seed (an integer >= 0)", 0)


def output_directory(path: str | Path) -> Path:
    """``path`` as an output directory, created if missing, else JetgenError (one line)."""
    from .buildcache import make_directory

    return make_directory(Path(path), "cannot use {path} as the output directory")


def module_entry(prog: str, description: str):
    """``python -m jetgen.X``'s main(argv): the decorated run(parser, argv), given a parser
    that reports bad input as JetgenError, with that error in one line and exit code 2."""

    def wrap(run):
        def main(argv: list[str] | None = None) -> int:
            try:
                return run(_Parser(prog=prog, description=description), argv)
            except JetgenError as exc:
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return 2

        main.__doc__ = run.__doc__
        return main

    return wrap


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        raise JetgenError(message)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="jetgen", description="jet-scheduling controllers for flat systems")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True
    # What every command that builds a controller or reads generated C takes.
    build = _Parser(add_help=False)
    build.add_argument("--no-check", action="store_true",
                       help="do not check the flat maps against the model when building")
    where = _Parser(add_help=False)
    where.add_argument("--root", type=Path, default=None,
                       help="where generated/SYSTEM/CONTROLLER/VARIANT lives (default: .)")

    p_list = sub.add_parser("list", help="systems, their controllers, scenarios and parameters")
    p_list.add_argument("system", nargs="?", help="show one system's parameters in full")

    p_sim = sub.add_parser("simulate", help="closed-loop simulation of a scenario",
                           parents=[build, where])
    p_sim.add_argument("system", help=SYSTEM_HELP)
    p_sim.add_argument("--controller", help="default: the scenario's, else the first")
    p_sim.add_argument("--scenario", help="default: the system's first scenario")
    p_sim.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="any parameter by its thesis name, e.g. kp=10 or x3_0=50")
    p_sim.add_argument("--backend", choices=BACKENDS, default="python",
                       help=BACKEND_HELP)
    p_sim.add_argument("--duration", type=_seconds,
                       help=f"seconds (default: the scenario's); at most {MAX_SAMPLES:.0e} "
                            "samples (periods, or output points of a continuous run)")
    p_sim.add_argument("--period", type=_seconds,
                       help="sampled loop at this period h [s] (default: the scenario's, "
                            "else continuous)")
    p_sim.add_argument("--max-wall", type=_seconds, default=MAX_WALL,
                       help=f"stop a run that takes more than this many seconds of wall time "
                            f"(default {MAX_WALL:g})")
    p_sim.add_argument("--discretization", choices=DISCRETIZATIONS, default="euler",
                       help="scheduler discretization in the sampled loop")
    p_sim.add_argument("--csv", type=Path, help="write the trajectory as CSV")
    p_sim.add_argument("--plot", type=Path, help="write a PNG figure of the trajectory")

    p_gen = sub.add_parser("generate", help="emit C for a controller (or --all)",
                           parents=[build, where])
    p_gen.add_argument("system", nargs="?", help=SYSTEM_HELP)
    p_gen.add_argument("--controller", help="default: every controller of the system")
    p_gen.add_argument("--variant", choices=VARIANTS, help="default: every variant")
    p_gen.add_argument("--out", type=Path,
                       help="default: ROOT/generated/SYSTEM/CONTROLLER/VARIANT")
    p_gen.add_argument("--all", action="store_true", help="every system, controller, variant")
    p_gen.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a build-time option that shapes the controller, e.g. t2=ff")
    p_gen.add_argument("--range", action="append", default=[], metavar="NAME=LO:HI",
                       help="fixed: the range a field holds, overriding the system's "
                            "declaration, e.g. x1=-100:100")
    p_gen.add_argument("--report", action="store_true",
                       help="fixed: print each signal's Q format, observed range and headroom")
    p_gen.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                       help="--all: processes generating side by side (default: every core)")

    p_cmp = sub.add_parser("compare", help="closed loop with the C controller vs Python",
                           parents=[build, where])
    p_cmp.add_argument("system", help=SYSTEM_HELP)
    p_cmp.add_argument("--controller")
    p_cmp.add_argument("--scenario")
    p_cmp.add_argument("--variant", choices=VARIANTS, required=True)
    p_cmp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p_cmp.add_argument("--duration", type=_seconds,
                       help=f"seconds (default: the scenario's); at most {MAX_SAMPLES:.0e} "
                            "periods")
    p_cmp.add_argument("--max-wall", type=_seconds, default=MAX_WALL,
                       help=f"stop a closed loop that takes more than this many seconds of "
                            f"wall time (default {MAX_WALL:g})")
    p_cmp.add_argument("--generated", type=Path, help="directory of the generated controller")
    p_cmp.add_argument("--lockstep", action="store_true",
                       help="one closed loop driven by Python, the C controller stepped beside "
                            "it on the same measurements: the C arithmetic alone, where two "
                            "loops would part through the plant (stick-slip); the status must "
                            "be identical, the rest is reported")

    p_sil = sub.add_parser("sil", help="build and run the SIL program, check it against Python",
                           parents=[build, where])
    p_sil.add_argument("system", nargs="?", help=SYSTEM_HELP)
    p_sil.add_argument("--controller")
    p_sil.add_argument("--scenario")
    p_sil.add_argument("--variant", choices=VARIANTS, default="double")
    p_sil.add_argument("--out", type=Path,
                       help="default: $JETGEN_BUILD/sil/SYSTEM/CONTROLLER/VARIANT/SCENARIO "
                            "(JETGEN_BUILD defaults to build; SCENARIO-<duration>s with "
                            "--duration)")
    p_sil.add_argument("--all", action="store_true",
                       help="every system x controller x variant x scenario meant for it")
    p_sil.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a build-time option the C was generated with, e.g. t2=ff")
    p_sil.add_argument("--duration", type=_seconds,
                       help=f"seconds (default: each scenario's); at most {MAX_SAMPLES:.0e} "
                            "periods")

    p_cnt = sub.add_parser("count", help="exact instructions per step on the emulated Cortex-M0",
                           parents=[build, where])
    p_cnt.add_argument("system", help=SYSTEM_HELP)
    p_cnt.add_argument("--controller")
    p_cnt.add_argument("--scenario")
    p_cnt.add_argument("--variant", choices=VARIANTS, default="float")
    p_cnt.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a build-time option the C was generated with, e.g. t2=ff")
    p_cnt.add_argument("--samples", type=_count, default=400,
                       help="closed-loop samples to step over (default 400; at most the "
                            "scenario's, and what the board's flash holds beside the step)")
    p_cnt.add_argument("--profile", action="store_true",
                       help="also where the instructions go: per step, by (inlined) function")

    p_swp = sub.add_parser("sweep", help="a campaign of runs over parameters (grids, random)",
                           parents=[build, where])
    p_swp.add_argument("system", help=SYSTEM_HELP)
    p_swp.add_argument("--controller", help="default: the scenario's, else the first")
    p_swp.add_argument("--scenario", help="default: the system's first scenario")
    p_swp.add_argument("--backend", choices=BACKENDS, default="python",
                       help=BACKEND_HELP)
    p_swp.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="a value every run shares")
    p_swp.add_argument("--grid", action="append", default=[], metavar="NAME=LO:HI:N",
                       help="N values from LO to HI (or NAME=A,B,... for a list, options by "
                            "name); several grids multiply")
    p_swp.add_argument("--random", action="append", default=[], metavar="NAME=DIST:A:B",
                       help="uniform:LO:HI or normal:MEAN:STD, --samples draws per grid point")
    p_swp.add_argument("--samples", type=_count, default=None, metavar="N",
                       help="random draws (default 100 with --random)")
    p_swp.add_argument("--seed", type=_seed, default=0,
                       help="run i draws from a generator seeded by (seed, i)")
    p_swp.add_argument("--duration", type=_seconds, help="seconds (default: the scenario's)")
    p_swp.add_argument("--tol", type=_seconds, default=1e-3, metavar="E",
                       help="converged: the tracking error ends within E, or still shrinks "
                            "(default 1e-3)")
    p_swp.add_argument("--workers", type=_jobs, default=None, metavar="N",
                       help="processes (default: every core; 1: in this process)")
    p_swp.add_argument("--dask", metavar="ADDRESS",
                       help="run on a Dask cluster: a scheduler's address, or 'local' for a "
                            "LocalCluster of --workers processes")
    p_swp.add_argument("--csv", type=Path, help="one row per run")
    p_swp.add_argument("--resume", action="store_true",
                       help="keep the runs --csv already holds; run the others")
    p_swp.add_argument("--plot", type=Path,
                       help="the converged region over the swept values, or histograms")

    p_fw = sub.add_parser("firmware", help="build the robot's Cortex-M0 firmware (fixed jsc)")
    p_fw.add_argument("--scenario", default="table4.9", help="the parameters compiled in")

    p_pil = sub.add_parser("pil", parents=[build, where],
                           help="a fixed controller on the emulated Cortex-M0 in lockstep with "
                                "the plant (default: the robot firmware)")
    p_pil.add_argument("system", nargs="?",
                       help=f"{SYSTEM_HELP}; without it, the robot's firmware (firmware/robot, "
                            "unicycle/jsc with its scenario's parameters compiled in)")
    p_pil.add_argument("--controller", help="default: the scenario's, else the first")
    p_pil.add_argument("--scenario", help="default: table4.9 for the robot firmware, else the "
                                          "system's first")
    p_pil.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="any parameter by its thesis name (with SYSTEM)")
    p_pil.add_argument("--duration", type=_seconds,
                       help=f"seconds (default: the scenario's); at most {MAX_SAMPLES:.0e} "
                            "periods")
    return parser  # fmt: skip


def _writable(path: Path) -> Path:
    """The directory a file will be written in, refused now if it cannot be."""
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise JetgenError(f"cannot write {path}: directory {directory} does not exist")
    if path.is_dir():
        raise JetgenError(f"cannot write {path}: it is a directory")
    if not os.access(directory, os.W_OK):
        raise JetgenError(f"cannot write {path}: directory {directory} is not writable")
    return directory


def _plottable(path: Path) -> None:
    """A figure's path, refused now if it cannot be written or matplotlib has no such format
    (no suffix: matplotlib's default, PNG)."""
    _writable(path)
    suffix = path.suffix.lower().removeprefix(".")
    if suffix:
        from matplotlib.backend_bases import FigureCanvasBase

        formats = FigureCanvasBase.get_supported_filetypes()
        if suffix not in formats:
            raise JetgenError(f"cannot plot to {path}: matplotlib writes "
                              f"{', '.join(sorted(formats))}, not .{suffix}")  # fmt: skip


def _outputs_writable(args) -> None:
    """--csv and --plot refused now, before a run that may be long."""
    if args.csv is not None:
        _writable(args.csv)
    if args.plot is not None:
        _plottable(args.plot)


def _atomic_write_all(writers: dict[Path, object]) -> None:
    """Write every file through a temporary one beside it; rename them only when all are
    written, so that the files appear together or not at all (each rename is atomic).  A
    file keeps the mode it had; a new one gets 0666 less the umask, as open() would give.
    (Should a rename fail after another succeeded, the error says which file.)"""
    umask = os.umask(0)
    os.umask(umask)
    staged: list[tuple[str, Path]] = []
    try:
        for path, write in writers.items():
            fd, tmp = tempfile.mkstemp(dir=_writable(path), prefix=f".{path.name}.",
                                       suffix=path.suffix)  # fmt: skip
            os.close(fd)
            staged.append((tmp, path))
            write(tmp)  # type: ignore[operator]
            mode = (os.stat(path).st_mode & 0o7777) if path.exists() else (0o666 & ~umask)
            os.chmod(tmp, mode)
        with interrupts.held():  # all of them or none, whenever Ctrl-C comes
            for tmp, path in staged:
                os.replace(tmp, path)
    except OSError as exc:
        raise JetgenError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)


def _cmd_list(args) -> int:
    names = systems.names()
    named = args.system is not None  # '' is a name too, and an unknown one
    shown = [systems.load(args.system)] if named else [systems.get(n) for n in names]
    for s in shown:
        print(f"{s.name}: {s.title}")
        print(f"  from: {systems.origin(s.name)}")
        print("  controllers:")
        for c in s.controller_names():
            print(f"    {c:<16} {s.controller_doc(c)}")
        print("  scenarios:")
        for sc in s.scenarios:
            print(f"    {sc.name:<16} {sc.description}")
        if named:
            print("  parameters (--set NAME=VALUE; also NAME_0 for every state):")
            for q in s.params:
                default = "required" if q.default is None else f"{q.default:g}"
                print(f"    {q.name:<16} {default:<10} {q.doc}")
            for o in s.options:
                when = "run time" if o.runtime else "build time"
                print(f"    {o.name:<16} {o.default:<10} {'|'.join(o.choices)} ({when}): {o.doc}")
            plants = ", ".join(f"{n} ({pl.doc})" for n, pl in s.plants().items())
            print(f"    {'plant':<16} {s.default_plant().name:<10} {plants}")
            if s.tolerances:
                from .compare import tolerance_of

                print("  tolerances, |C - Python| (its own where declared, else the table's):")
                for variant in VARIANTS:
                    held = ", ".join(f"{n} {tolerance_of(s, n, variant):g}" for n in s.compared)
                    print(f"    {variant:<16} {held}")
        else:
            params = ", ".join(
                f"{q.name}=" + ("required" if q.default is None else f"{q.default:g}")
                for q in s.params
            )
            print(f"  parameters: {params}")
    return 0


def _overrides(args) -> dict[str, str]:
    return dict(parse_assignment(a) for a in getattr(args, "set", []))


def _run_of(args):
    """The run named by SYSTEM, --controller, --scenario and --set."""
    from .sim import prepare

    return prepare(systems.load(args.system), args.controller, args.scenario, _overrides(args))


def _build_options(system, overrides: dict[str, str], command: str) -> dict[str, str]:
    """The build-time options among --set; anything else is refused with the reason."""
    from .params import resolve

    structural = {o.name for o in system.structural_options}
    stray = sorted(set(overrides) - structural)
    if stray:
        known = ", ".join(sorted(structural)) or "none"
        runtime = {q.name for q in system.param_table} | {f"{x}_0" for x in system.states}
        unknown = [n for n in stray if n not in runtime]
        if unknown:
            raise JetgenError(f"{system.name} has no option {', '.join(unknown)}; {command} "
                              f"--set takes its build-time options ({known})")  # fmt: skip
        raise JetgenError(
            f"{command} --set takes build-time options ({known}); {', '.join(stray)} "
            "is set at run time (params struct, or --set of simulate/compare)"
        )
    return resolve([], system.structural_options, overrides)[1]


def _cmd_simulate(args) -> int:
    run = _run_of(args)
    system = run.system
    if args.period is not None and not args.period > 0:
        raise JetgenError(f"--period must be positive, got {args.period}")
    period = args.period if args.period is not None else run.scenario.period
    implementation = None
    if args.backend != "python":
        from .sil import c_implementation

        implementation = c_implementation(args.backend.removeprefix("c-"), root=args.root)
        period = system.period  # the generated C runs at the system's period
    _outputs_writable(args)
    traj = run.simulate(args.duration, period=period, discretization=args.discretization,
                        implementation=implementation, max_wall=args.max_wall,
                        progress=sys.stderr.isatty())  # fmt: skip
    writers = {}
    if args.csv:
        writers[args.csv] = traj.to_csv
    if args.plot:
        from .plots import plot_trajectories

        drawn = _with_flat_outputs(system, traj)
        writers[args.plot] = lambda p: plot_trajectories([drawn], p, plane=system.plane,
                                                           by_scale=True)
    _atomic_write_all(writers)
    final = ", ".join(f"{n}={traj.final(n):.6g}" for n in traj.columns)
    print(f"{system.name}/{run.controller.name}/{run.scenario.name} ({traj.mode}), "
          f"t={traj.t[-1]:g} s: {final}")  # fmt: skip
    for line in traj.diagnostics(system):
        print(f"  {line}")
    return 0


def _with_flat_outputs(system, traj):
    """``traj`` with the flat outputs that are no states beside it (group ``outputs``), for
    its figure to draw each with its reference: a copy, the CSV keeps its columns."""
    import dataclasses

    from .sim import flat_outputs

    hidden = [n for n in system.outputs if n not in traj.columns]
    if not hidden:
        return traj
    Y = flat_outputs(system, traj, traj.values)
    columns = {**traj.columns, **{n: Y[system.outputs.index(n)] for n in hidden}}
    return dataclasses.replace(traj, columns=columns, groups={"outputs": hidden, **traj.groups})


def _cmd_generate(args) -> int:
    from .codegen import all_targets, default_out, parse_range

    if args.all:
        if args.system or args.controller or args.variant or args.out or args.set:
            raise JetgenError("--all takes no system, --controller, --variant, --out or --set")
        targets = all_targets()
        options: dict[str, str] = {}
    else:
        if not args.system:
            raise JetgenError("generate needs a SYSTEM or --all")
        system = systems.load(args.system)
        if args.controller is not None and args.controller not in system.controller_names():
            raise JetgenError(f"{system.name} has no controller {args.controller!r}; valid: "
                              + ", ".join(system.controller_names()))  # fmt: skip
        controllers = [args.controller] if args.controller else system.controller_names()
        variants = [args.variant] if args.variant else list(VARIANTS)
        targets = [(system.name, c, v) for c in controllers for v in variants]
        if "fixed" in variants:  # refused before anything is written: no partial output
            from .codegen.fixemit import check_declared_ranges
            from .flatsys import controller_scenarios

            bare = [c for c in controllers if not controller_scenarios(system, c)]
            if bare:
                raise JetgenError(f"{system.name}/{bare[0]}: no scenario to size its fixed-point "
                                  "fields from; give --variant double or float, or declare one")
            check_declared_ranges(system)
        if args.out and len(targets) > 1:
            raise JetgenError("--out needs one --controller and one --variant")
        if args.range and "fixed" not in variants:
            raise JetgenError(f"--range sizes the fixed-point C only; --variant {variants[0]} "
                              "has no fields to size")  # fmt: skip
        options = _build_options(system, _overrides(args), "generate")
    ranges = dict(parse_range(text) for text in args.range)
    jobs = [(name, controller, variant, args.out or default_out(name, controller, variant,
                                                                 args.root))
            for name, controller, variant in targets]  # fmt: skip
    workers = min(args.jobs or os.cpu_count() or 1, len(jobs))
    if args.all and workers > 1:
        # The registered systems, by name in each process; the fixed variants (which record
        # their closed loops) first, so that the long ones do not come last.
        order = sorted(range(len(jobs)), key=lambda k: jobs[k][2] != "fixed")
        pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers)
        try:
            results = pool.map(_generate_one, [(*jobs[k], options, ranges, args.report)
                                               for k in order])  # fmt: skip
            done = dict(zip(order, results, strict=True))
        except BaseException:  # Ctrl-C or a refusal: do not wait for the other targets
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()
        lines = [line for k in range(len(jobs)) for line in done[k]]
    elif args.all:
        lines = [line for job in jobs
                 for line in _generate_one((*job, options, ranges, args.report))]  # fmt: skip
    else:
        # One system's targets: every one rendered before any is written, so that a refusal
        # (a --range name no field has, a scenario the fixed point cannot record) leaves no
        # double and float C behind it.
        from .codegen import build, check_replaceable, write_directory

        built = [(out, *build(name, controller, variant, options, ranges))
                 for name, controller, variant, out in jobs]  # fmt: skip
        for out, _, _ in built:  # every place refused before any is written
            check_replaceable(out)
        lines = []
        for out, files, model in built:
            write_directory(out, files)
            lines += _generated_lines(out, model, args.report)
    for line in lines:
        print(line)
    return 0


def _generate_one(job) -> list[str]:
    """Generate one target; the lines generate prints for it."""
    from .codegen import generate

    name, controller, variant, out, options, ranges, report = job
    path, model = generate(name, controller, variant, out, with_model=True, options=options,
                           ranges=ranges)  # fmt: skip
    return _generated_lines(path, model, report)


def _generated_lines(path, model, report: bool) -> list[str]:
    """What generate prints for a target written to ``path`` (--report: its formats), and
    which of a fixed controller's fields its scenarios alone size (a run beyond them
    saturates there, hours later perhaps), with what would size them."""
    lines = [f"generated {path}"]
    rows = {row.name: row for row in model.ranges} if model.fracs else {}
    recorded = [n for n, row in rows.items() if row.basis == "recorded"
                and not (n.endswith("_0") and n[:-2] in rows)]  # (an initial value: its state's)
    inputs = {f.name for f in model.inputs}
    limit_of = dict(model.limits)
    commands = [n for n in recorded if n in inputs and n not in limit_of]
    limited = [n for n in recorded if n in inputs and n in limit_of
               and rows[limit_of[n]].basis != "declared"]  # fmt: skip
    whole = model.whole_angles
    fields = [n for n in recorded if n not in inputs and n not in whole]
    angles = [n for n in recorded if n in whole]

    def some(names: list[str]) -> str:
        more = f" and {len(names) - 8} more (--report)" if len(names) > 8 else ""
        return ", ".join(names[:8]) + more

    if recorded:
        advice = [f"{some(fields)} (declare their ranges, or --range NAME=LO:HI)"] \
            if fields else []  # fmt: skip
        advice += [f"{some(commands)} (declare a limit)"] if commands else []
        if angles:
            outputs = ", ".join(repr(n) for n in dict.fromkeys(whole[n] for n in angles))
            advice.append(f"{', '.join(angles)} (angles the scheduler reads whole: "
                          f"JetScheduler(..., angles=({outputs},)) reads them modulo 2 pi)")
        for limit in dict.fromkeys(limit_of[n] for n in limited):  # by limit, in order
            bounded = [n for n in limited if limit_of[n] == limit]
            advice.append(f"{', '.join(bounded)} (the range of {limit}, the limit, is not "
                          f"declared: Param(..., range=(LO, HI)), or --range {limit}=LO:HI)")
        from .codegen.fixemit import HEADROOM

        lines.append(f"  sized by its scenarios' runs alone (x{HEADROOM:g}), beyond which they "
                     "saturate: " + "; ".join(advice))  # fmt: skip
    if model.fracs and model.read_whole:
        lines.append(f"  {', '.join(model.read_whole)}: read whole by the law beside the "
                     "scheduler's wrap of the error (not 2 pi-periodic in it): held in its "
                     "range, not as a binary angle")  # fmt: skip
    coarse = [_coarse(row) for row in rows.values()
              if row.coarse is not None or row.computed is not None or row.thin is not None]
    if coarse:
        lines.append(f"  held coarsely by their fixed-point fields: {', '.join(coarse)}")
    if report and model.fracs:
        lines += [f"  {model.fixed_policy}",
                  f"  {'signal':<14} {'type':>8} {'format':>8} {'range held':>22} "
                  f"{'seen |v|':>10} {'basis':<9}"]  # fmt: skip
        for row in model.ranges:
            lines.append(f"  {row.name:<14} {row.ctype:>8} {row.format:>8} {row.held:>22} "
                         f"{row.seen:>10.4g} {row.basis:<9}")  # fmt: skip
        for field, frac in model.derived:
            lines.append(f"  {field:<14} {'int32_t':>8} "
                         f"{'Q' + str(31 - frac) + '.' + str(frac):>8} {'(init)':>22}")
    return lines


def _bits(n: int) -> str:
    return "no significant bit" if n == 0 else f"{n} significant bit{'s' if n > 1 else ''}"


def _coarse(row) -> str:
    """What generate says of a field held coarsely (fixemit.FieldRange): a field of the loop
    seen too small for its format (``thin``), a parameter held finely whose computed value
    is not (``computed``), or a parameter value its field rounds by more than
    fixemit.COARSE (``coarse``), each with what sizes the field and what would help."""
    from .codegen.fixemit import PARAM_FRAC, significant_bits

    if row.thin is not None:  # a value of the loop's, seen small
        why, advice = {
            "declared": (", sized by its declared range", "narrow the range"),
            "proven": (", sized by the range proven from the fields it is computed from",
                       "give it in a smaller unit"),
        }.get(row.basis, (", the finest a value seen on the scenarios takes",
                          "give it in a smaller unit"))  # fmt: skip
        return (f"{row.name} (seen up to {row.seen:.2g}: {_bits(row.thin)} in "
                f"{row.format}{why}; {advice})")  # fmt: skip
    if row.coarse is None:  # held finely, but what the step computes from it is not
        seen, f = row.computed
        return (f"{row.name} (in {row.format}, but a value computed from it, {seen:.2g}, keeps "
                f"{_bits(significant_bits(seen * 2.0**f))} in Q{31 - f}.{f}; give it in a "
                "smaller unit)")  # fmt: skip
    value, off = row.coarse
    if row.frac == PARAM_FRAC:
        why, advice = "the finest format", "; give it in a smaller unit"
    elif row.basis == "declared":
        why, advice = "sized by its declared range", "; narrow the range"
    else:
        why, advice = f"which holds its largest value, {row.seen:g}", ""
    return f"{row.name} = {value:g} ({row.format}, {why}: {100 * off:.2g} % off{advice})"


def _cmd_compare(args) -> int:
    from .compare import compare

    run = _run_of(args)
    result = compare(run, args.variant, args.duration, args.generated, root=args.root,
                     lockstep=args.lockstep, max_wall=args.max_wall,
                     progress=sys.stderr.isatty())  # fmt: skip
    print(result.report())
    for who, traj in (("python", result.python), (f"c-{args.variant}", result.c)):
        for line in traj.diagnostics(run.system):  # each loop's status bits, first times
            print(f"  {who}: {line}")
    if not result.ok:
        what = "in lockstep give different status" if args.lockstep else (
            "differ beyond the tolerance")
        print(f"jetgen: C and Python {what}", file=sys.stderr)
        why = run.system.float_lockstep.get(run.controller.name)
        if args.variant == "float" and why and not args.lockstep:
            print(f"jetgen: {run.system.name}/{run.controller.name} float is compared with "
                  f"--lockstep: {why}", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _cmd_sil(args) -> int:
    from .compare import compare_sil, tolerance_text
    from .flatsys import scenario_controllers
    from .sim import prepare

    if args.all:
        if args.system or args.controller or args.scenario or args.out or args.set:
            raise JetgenError("--all takes no system, --controller, --scenario, --out or --set")
        runs = [(name, c, sc.name, v)
                for name in systems.names() for sc in systems.get(name).scenarios
                for c in scenario_controllers(systems.get(name), sc)
                for v in ("double", "float")
                if not (v == "float" and c in systems.get(name).float_lockstep)]  # fmt: skip
        runs += [(name, c, sc, "fixed") for name in systems.names()
                 for c, sc in systems.get(name).fixed_scope()]  # fmt: skip
        options: dict[str, str] = {}
    else:
        if not args.system:
            raise JetgenError("sil needs a SYSTEM or --all")
        system = systems.load(args.system)
        scenario = system.scenario(args.scenario)
        controller = args.controller or scenario_controllers(system, scenario)[0]
        runs = [(system.name, controller, scenario.name, args.variant)]
        options = _build_options(system, _overrides(args), "sil")
    failed = 0
    for k, (name, controller, scenario, variant) in enumerate(runs, 1):
        run = prepare(systems.get(name), controller, scenario, options)
        result, csv_path = compare_sil(run, variant, out=args.out, root=args.root,
                                       duration=args.duration,
                                       progress=sys.stderr.isatty())  # fmt: skip
        worst = max((d for d in result.deviations if d.tolerance is not None),
                    key=lambda d: d.largest / d.tolerance)  # fmt: skip
        verdict = "ok" if result.ok else "OUTSIDE TOLERANCE"
        print(f"[{k}/{len(runs)}] {name}/{controller}/{scenario} c-{variant}: {csv_path}; "
              f"largest {worst.signal} {worst.largest:.2e} (tol {tolerance_text(worst.tolerance)}) "
              f"{verdict}")
        for line in result.c.diagnostics(run.system):
            print(f"  {line}")
        failed += not result.ok
    if failed:
        print(f"jetgen: {failed} SIL run(s) outside tolerance", file=sys.stderr)
        return 1
    return 0


def _cmd_count(args) -> int:
    from .count import count
    from .flatsys import scenario_controllers

    system = systems.load(args.system)
    scenario = system.scenario(args.scenario)
    controller = args.controller or scenario_controllers(system, scenario)[0]
    options = _build_options(system, _overrides(args), "count")
    c = count(system.name, controller, args.variant, scenario.name, args.samples,
              root=args.root, options=options, profile=args.profile)  # fmt: skip
    print(f"{system.name}/{controller}/{args.variant} on Cortex-M0 (QEMU microbit, "
          f"{c.samples} samples of {scenario.name}): instructions per step")
    print(f"  jetgen        worst {c.worst:7d}  mean {c.mean:9.1f}")
    if c.casadi_worst:
        print(f"  casadi        worst {c.casadi_worst:7d}  mean {c.casadi_mean:9.1f}")
        print(f"  ratio         worst {c.worst / c.casadi_worst:7.2f}  mean "
              f"{c.mean / c.casadi_mean:9.2f}")  # fmt: skip
    else:
        print("  (CasADi has no fixed-point code generation to count beside it)")
    if args.profile:
        print(f"  where a step's {sum(c.functions.values()):.1f} instructions go (mean):")
        for name, per_step in c.functions.items():
            print(f"    {per_step:9.1f}  {name}")
    return 0


def _cmd_firmware(args) -> int:
    from .pil import build_firmware

    fw = build_firmware(args.scenario)
    print(f"{fw.elf}: text {fw.text} B, data {fw.data} B, bss {fw.bss} B; "
          f"controller step stack {fw.stack} B; no soft-float helper referenced")  # fmt: skip
    return 0


def _cmd_pil(args) -> int:
    import numpy as np

    from .pil import run_pil

    if args.system is None and args.root is not None:
        raise JetgenError("--root needs a SYSTEM: the robot firmware builds from ./generated")
    traj, pil, fw = run_pil(args.scenario, args.duration, args.system, args.controller,
                            _overrides(args), args.root)  # fmt: skip
    counts = np.array(pil.instructions)
    what = f"{traj.system}/{traj.controller}/fixed"
    print(f"PIL {what} on QEMU microbit, {traj.scenario}: {len(counts)} periods")
    print(f"  commands bit-identical to the host fixed C: "
          f"{'yes' if pil.mismatches == 0 else f'NO ({pil.mismatches} periods differ)'}")
    print(f"  instructions per step: worst {counts.max()}, mean {counts.mean():.1f}")
    print(f"  firmware: text {fw.text} B, data {fw.data} B, bss {fw.bss} B, "
          f"step stack {fw.stack} B")  # fmt: skip
    return 0 if pil.mismatches == 0 else 1


def _cmd_sweep(args) -> int:
    from . import sweep

    if not args.grid and not args.random:
        raise JetgenError("sweep needs at least one --grid or --random")
    if args.samples is not None and not args.random:
        raise JetgenError("--samples counts random draws: give a --random")
    if args.resume and args.csv is None:
        raise JetgenError("--resume needs the --csv to resume from")
    grids = tuple(sweep.Grid.parse(g) for g in args.grid)
    randoms = tuple(sweep.Random.parse(r) for r in args.random)
    names = [g.name for g in grids] + [r.name for r in randoms]
    twice = sorted({n for n in names if names.count(n) > 1} | (set(names) & set(_overrides(args))))
    if twice:
        raise JetgenError(f"{', '.join(twice)}: swept twice, or swept and --set")
    spec = str(Path(args.system).resolve()) if systems.is_file_spec(args.system) else args.system
    campaign = sweep.Campaign(
        system=spec, controller=args.controller, scenario=args.scenario, backend=args.backend,
        fixed=tuple(sorted(_overrides(args).items())), grids=grids, randoms=randoms,
        samples=args.samples or 100, seed=args.seed, duration=args.duration, tol=args.tol,
        root=str(args.root.resolve()) if args.root is not None else None,
    )  # fmt: skip
    # Refuse a bad name or value now, not as a failed row in every worker: the first run's
    # values, then each grid's every value beside them; the run's length; the C it runs.
    runs = campaign.runs()
    from .params import resolve
    from .sim import check_run_length, initial_params, prepare

    _outputs_writable(args)
    system = systems.load(args.system)
    first = {k: sweep._as_override(v) for k, v in runs[0].items()}
    run = prepare(system, args.controller, args.scenario, {**dict(campaign.fixed), **first})
    # each grid's values beside the first run's: a build-time option's (few) by building its
    # controller, a number by its parameter's valid range (milliseconds for 10^5 of them)
    numeric = [*system.params, *initial_params(run.plant, run.controller)]
    runtime = [o for o in system.options if o.runtime]
    built = {o.name for o in system.structural_options} | {"plant"}
    for grid in grids:
        for value in dict.fromkeys(grid.values):
            if grid.name in built:
                prepare(system, args.controller, args.scenario,
                        {**dict(campaign.fixed), **first, grid.name: sweep._as_override(value)})
            else:
                resolve(numeric, runtime, {grid.name: sweep._as_override(value)})
    check_run_length(args.duration or run.scenario.duration,
                     sweep.loop_period(campaign.backend, run))  # fmt: skip
    if args.backend != "python":
        from .codegen import check_current, default_out

        variant = args.backend.removeprefix("c-")
        check_current(default_out(system.name, run.controller.name, variant, campaign.root),
                      run.controller, variant, campaign.root)  # fmt: skip
    try:
        result = sweep.execute(campaign, workers=args.workers, dask=args.dask,
                               csv_path=args.csv, resume=args.resume,
                               progress=sys.stderr.isatty())  # fmt: skip
    except KeyboardInterrupt:
        if args.csv is not None and args.csv.exists():
            print(f"jetgen: the rows that arrived are in {args.csv}; the same command with "
                  "--resume runs the rest", file=sys.stderr)  # fmt: skip
        raise
    what = f"{system.name}/{run.controller.name}/{run.scenario.name}"
    for line in result.summary(what):
        print(line)
    if args.plot:
        _atomic_write_all({args.plot: lambda tmp: sweep.plot(result, Path(tmp), what)})
    return 0


COMMANDS = {"list": _cmd_list, "simulate": _cmd_simulate, "generate": _cmd_generate,
            "compare": _cmd_compare, "sil": _cmd_sil, "count": _cmd_count,
            "sweep": _cmd_sweep, "firmware": _cmd_firmware, "pil": _cmd_pil}  # fmt: skip


def _stdout_is_gone() -> bool:
    """Whether standard output's reader went away (jetgen list | head).  The process's own
    stdout is then pointed at /dev/null, so that Python's flush at exit has nowhere to fail;
    a stdout replaced by a caller in-process is left alone."""
    import select

    try:  # a pipe whose reader closed polls as an error on its write end
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        gone = any(event & (select.POLLERR | select.POLLHUP) for _, event in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no descriptor: ask the stream itself
        try:
            sys.stdout.flush()
            return False
        except BrokenPipeError:
            gone = True
    if not gone:
        return False
    if sys.stdout is sys.__stdout__:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, sys.stdout.fileno())
        finally:
            os.close(null)
    return True


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _build_parser().parse_args(argv)
        flatsys.CHECK_MAPS = not getattr(args, "no_check", False)
        return COMMANDS[args.command](args)
    except JetgenError as exc:
        print(f"jetgen: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # Ctrl-C: outputs are renamed into place whole, or not at all
        print("jetgen: interrupted", file=sys.stderr)
        if argv is None:  # the program itself: end as SIGINT ends one
            end_by_sigint()
        return 130  # what a shell reports for a tool that SIGINT ended (128 + 2)
    except BrokenPipeError:
        if not _stdout_is_gone():
            raise  # another pipe (a subprocess's): a failure, not a reader that left
        return 141  # what a shell reports for a tool that SIGPIPE ended (128 + 13)
    except Exception as exc:
        where = systems.in_user_file(exc)
        if where is None:
            raise  # a bug of jetgen's own: its traceback is what a report needs
        print(f"jetgen: error: {where}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
