"""Software-in-the-loop: the generated C controller, through cffi, on a Python plant.

``load`` compiles a generated controller directory into a cffi extension
module (API mode) under ``build/cffi``, named and cached by the hash of its
sources and flags, so a regenerated controller is rebuilt and an unchanged
one is not; it is compiled from a copy of the bytes it was named by.  The
module links the controller's host object that make check-c compiles once by
content (``checkc.host_object``): a crane's fixed step is then compiled once a
test run, not twice.  Where that strict build fails (a compiler that warns
where ours does not), the module compiles the source itself.
``CStep`` makes it a drop-in for the CasADi controller step of
``jetgen.sim.simulate``: same loop, same plant, only the controller differs.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from .buildcache import build_directory, build_once, content_digest, make_directory
from .codegen import check_current, default_out, prefix_of
from .codegen.fixemit import TURNS, from_field, parameter_field, to_field
from .controller import Controller, identifier
from .errors import JetgenError, compiler_message
from .sim import principal_angle, principal_fields
from .status import C_BITS, FIXED_BITS, names_raised

BUILD_ROOT: Path | None = None  # where the cffi modules go; None: $JETGEN_BUILD/cffi
_STDERR_SWAP = threading.Lock()
# After the interpreter's own flags, which cffi builds with the module's wrapper (and the
# controller, where it does not link the host object): they include -g, and debug
# information doubles the build of a crane's fixed step (SpiderCrane4 DFL 4.5 s -> 2.3 s)
# for a module nothing debugs.
CFLAGS = ["-std=c99", "-O2", "-g0"]


def _snapshot(directory: Path, prefix: str, read: dict[str, bytes] | None = None):
    """The bytes of the controller's generated files, read once (or taken from ``read``, the
    files its host object was compiled from): the module is keyed by them and compiled from
    a copy of them, so a directory regenerated meanwhile cannot put another content's module
    under their key."""
    if read is None:
        try:
            read = {p.name: p.read_bytes() for p in sorted(directory.glob(f"{prefix}*"))
                    if p.is_file()}  # fmt: skip
        except OSError as exc:
            raise JetgenError(f"cannot read the generated controller in {directory} "
                              f"({exc.strerror}: {exc.filename})") from None  # fmt: skip
    files = {name: content for name, content in read.items() if name.startswith(prefix)}
    missing = [f"{prefix}{suffix}" for suffix in (".h", ".c", ".cdef")
               if f"{prefix}{suffix}" not in files]  # fmt: skip
    if missing:
        raise JetgenError(f"no generated controller in {directory} (no {missing[0]}); "
                          "run jetgen generate")  # fmt: skip
    return files


def _module_name(files: dict[str, bytes], prefix: str, linked: str = "") -> str:
    """The module's name: the hash of the files it is compiled from (every header the source
    includes among them), the flags, the interpreter and the object it links."""
    head = "\0".join([" ".join(CFLAGS), sys.version, linked]).encode()
    return f"_jetgen_{prefix}_{content_digest(head, files)[:16]}"


def load(directory: Path | str, prefix: str):
    """The cffi module of the controller generated in ``directory`` (built once)."""
    from .checkc import host_build

    directory = Path(directory)
    try:
        host = host_build(directory, directory / f"{prefix}.c")
    except OSError:  # no gcc on PATH: cffi's compiler builds it all (no directory: see below)
        host = None
    # the bytes the object is compiled from, where there is one: module and object agree
    files = _snapshot(directory, prefix, host.files if host else None)
    # the object's name holds the hash of its sources, flags and compiler
    name = _module_name(files, prefix, host.target.name if host else "")
    target = (BUILD_ROOT or build_directory("cffi")) / name
    built = sorted(target.glob(f"{name}*.so")) if target.exists() else []
    if not built:
        obj = build_once(*host)[0] if host else None
        make_directory(target.parent)
        staging = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=target.parent))
        try:
            try:
                _compile(name, files, prefix, staging, obj=obj)
            except JetgenError:
                if obj is None:
                    raise
                # an object the interpreter's compiler cannot link: compile the source too
                shutil.rmtree(staging)
                staging.mkdir()
                _compile(name, files, prefix, staging)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        try:
            os.replace(staging, target)
        except OSError:  # built concurrently by another process: use theirs
            shutil.rmtree(staging, ignore_errors=True)
        built = sorted(target.glob(f"{name}*.so"))
    spec = importlib.util.spec_from_file_location(name, built[0])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _compile(name: str, files: dict[str, bytes], prefix: str, staging: Path,
             obj: Path | None = None) -> None:  # fmt: skip
    """Build the module ``name`` in ``staging`` from the copy of ``files`` written there:
    the wrapper, linked with ``obj``, or compiled with the controller's source."""
    import cffi

    sources = (staging / "src").resolve()  # cffi's compiler runs in another directory
    sources.mkdir()
    for file, content in files.items():
        (sources / file).write_bytes(content)
    ffi = cffi.FFI()
    ffi.cdef(files[f"{prefix}.cdef"].decode())
    ffi.set_source(name, f'#include "{prefix}.h"',
                   sources=[] if obj else [str(sources / f"{prefix}.c")],
                   extra_objects=[str(obj)] if obj else [],
                   include_dirs=[str(sources)], extra_compile_args=CFLAGS,
                   libraries=["m"])  # fmt: skip
    # The compiler writes to the process's own stderr: kept in a file, for one line of it.
    # File descriptor 2 is the process's: one build at a time swaps it (a Dask worker's
    # threads may build at once).
    with _STDERR_SWAP, tempfile.TemporaryFile("w+", errors="replace") as log:
        saved = os.dup(2)
        try:
            if sys.stderr is not None:
                sys.stderr.flush()
            os.dup2(log.fileno(), 2)
            try:
                ffi.compile(tmpdir=str(staging), verbose=False)
            finally:
                os.dup2(saved, 2)
        except (cffi.VerificationError, OSError) as exc:
            log.seek(0)
            said = log.read().strip() or str(exc)
            raise JetgenError(f"building the cffi module of {prefix} failed: "
                              f"{compiler_message(said)}") from None  # fmt: skip
        finally:
            os.close(saved)


def _init_refusal(status: int) -> str:
    """Why init refused, in words: the status bits it returned and what to do."""
    names = names_raised(np.array([status]))
    text = "|".join(names) if names else f"status {status:#x}"
    if names == ["DIV_BY_ZERO"]:
        text += ": a value it derives from the parameters alone divides by zero"
    elif names == ["SATURATED"]:
        text += (": the reciprocal of a parameter that every step divides by, computed "
                 "once by init (or a value of it), is beyond its format, which is sized over "
                 "the controller's scenarios; a scenario with such values in the system's "
                 "file sizes it")
    return text


# What the fixed C reads as a measurement at the edge of its format (INPUT_RANGE): the values
# a saturating conversion gives for one beyond it.
EDGES = (-(2**31), -(2**31 - 1), 2**31 - 1)


class CStep:
    """A generated C controller as the controller step of the sampled loop.

    In fixed point a parameter its field cannot hold is refused (``_parameter``);
    ``saturate=True`` gives it the nearest value the field holds instead, for a check that
    runs the step beyond its formats on purpose."""

    def __init__(
        self,
        controller: Controller,
        h: float,
        method: str,
        values: dict[str, float],
        variant: str = "double",
        directory: Path | str | None = None,
        root: Path | str | None = None,
        saturate: bool = False,
    ):
        system = controller.system
        if abs(h - system.period) > 1e-12 or method != "euler":
            raise JetgenError(
                f"the generated C runs at h = {system.period} with euler, not h = {h} with {method}"
            )
        self.name = f"c-{variant}"
        self.prefix = prefix_of(system, controller.name, variant)
        directory = directory or default_out(system.name, controller.name, variant, root)
        check_current(directory, controller, variant, root)
        module = load(directory, self.prefix)
        self.ffi, self.lib = module.ffi, module.lib
        self.controller = controller
        p = self.prefix
        self.fixed = variant == "fixed"
        self._saturate = saturate
        self._fracs: dict[str, int] = {}
        self.params = self.ffi.new(f"{p}_params_t *")
        fields = self.ffi.typeof(f"{p}_params_t").fields or []
        self._narrow = {n for n, f in fields if f.type.cname == "int16_t"}  # fixed: int16_t
        for name in controller.param_names:
            setattr(self.params, name, self._parameter(name, values[name]))
        initial = controller.initial_state(values)
        for name, value in zip(controller.state_names, initial, strict=True):
            setattr(self.params, f"{name}_0", self._parameter(f"{name}_0", float(value)))
        self.state_c = self.ffi.new(f"{p}_state_t *")
        self.meas = self.ffi.new(f"{p}_measurement_t *")
        self.out = self.ffi.new(f"{p}_output_t *")
        self._step = getattr(self.lib, f"{p}_step")
        status = getattr(self.lib, f"{p}_init")(self.state_c, self.params)
        if status != 0:
            raise JetgenError(f"{p}_init refused the parameters ({_init_refusal(status)})"
                              f"{self._held_outside(values) if self.fixed else ''}")  # fmt: skip
        self.measured_names = list(system.states) + list(controller.reference_names)
        self._principal = principal_fields(self.measured_names, controller, variant)
        self.last_status = 0
        self.h = h
        self._steps = 0
        # fixed point: the measured fields that reached the edge of their format (INPUT_RANGE),
        # each with the time and the value it first did at
        self.edges: dict[str, tuple[float, float]] = {}
        # In double and float the measurement and the output are structs of one real type in
        # the order of their names (checked): numpy arrays over their memory write and read
        # them whole.
        self._meas_view = self._view(self.meas, self.measured_names)
        self._out_view = self._view(self.out, list(system.inputs))

    def _view(self, struct, names: list[str]) -> np.ndarray | None:
        """A numpy array over the memory of ``struct`` (a cdata pointer), where its fields are
        ``names``, one real type, packed; None for the fixed variant or any other layout."""
        if self.fixed or not names:
            return None
        fields = self.ffi.typeof(struct).item.fields
        real = fields[0][1].type.cname
        dtype = {"double": np.float64, "float": np.float32}.get(real)
        if dtype is None:
            return None
        size = np.dtype(dtype).itemsize
        packed = [(n, f.type.cname, f.offset) for n, f in fields]
        if packed != [(n, real, i * size) for i, n in enumerate(names)] \
                or self.ffi.sizeof(struct[0]) != len(names) * size:  # fmt: skip
            return None
        return np.frombuffer(self.ffi.buffer(struct), dtype=dtype)

    def _frac(self, name: str) -> int:
        frac = self._fracs.get(name)
        if frac is None:
            frac = self._fracs[name] = int(getattr(self.lib, f"{self.prefix.upper()}_Q_{name}"))
        return frac

    def _to_c(self, name: str, value: float):
        """A value for field ``name``: Q-scaled and saturated for the fixed variant."""
        if not self.fixed:
            return float(value)
        return to_field(float(value), self._frac(name), 16 if name in self._narrow else 32)

    def _parameter(self, name: str, value: float):
        """A parameter's (or an initial state's) field: in fixed point refused where the field
        cannot hold it (``fixemit.parameter_field``), unless ``saturate``."""
        if not self.fixed or self._saturate:
            return self._to_c(name, value)
        return parameter_field(name, value, self._frac(name), 16 if name in self._narrow else 32,
                               self.controller.state_names)

    def _held_outside(self, values) -> str:
        """': NAME = V is W in its field ...' for the first parameter whose fixed-point field holds
        a value outside its valid range (a gain of 1e-30 is 0 there), else ''."""
        for q in self.controller.system.param_table:
            if q.name not in self.controller.param_names or q.bounds is None:
                continue
            held = self._from_c(q.name, getattr(self.params, q.name))
            if held not in q.bounds:
                return (f": {q.name} = {values[q.name]:g} is {held:g} in its field "
                        f"(Q{self._frac(q.name)}), outside its valid range {q.bounds}")
        return ""

    def _from_c(self, name: str, value) -> float:
        return from_field(value, self._frac(name)) if self.fixed else float(value)

    def step(self, meas: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, float]:
        k, self._steps = self._steps, self._steps + 1  # this step's index, whatever it answers
        values = np.concatenate([meas, ref])
        for i in self._principal:  # as a board's driver gives them (the header says so)
            if i < values.size:  # (a wrong length is refused below)
                values[i] = principal_angle(values[i])
        if self.fixed and not np.all(np.isfinite(values)):
            # An integer field has no NaN: the wrapper answers as the float C does to a
            # non-finite measurement (BAD_MEASUREMENT, the safe zero output, no state change).
            self.last_status = C_BITS["BAD_MEASUREMENT"]
            return np.zeros(len(self.controller.system.inputs)), float(self.last_status)
        if self._meas_view is not None:
            if values.shape != self._meas_view.shape:  # (zip(strict=True) below refuses it too)
                raise ValueError(f"{values.size} measured values for the "
                                 f"{self._meas_view.size} fields of {self.prefix}")  # fmt: skip
            if self._meas_view.dtype == np.float32:
                with np.errstate(over="ignore"):  # beyond float's range is inf, as cffi gives
                    self._meas_view[:] = values
            else:
                self._meas_view[:] = values
        else:
            for name, value in zip(self.measured_names, values, strict=True):
                setattr(self.meas, name, self._to_c(name, value))
        status = self._step(self.state_c, self.params, self.meas, self.out)
        self.last_status = status
        if self.fixed and status & FIXED_BITS["INPUT_RANGE"]:
            self._note_edges(values, k * self.h)
        if self._out_view is not None:
            return self._out_view.astype(float), float(status)
        u = np.array([self._from_c(n, getattr(self.out, n))
                      for n in self.controller.system.inputs], dtype=float)  # fmt: skip
        return u, float(status)

    def _note_edges(self, values: np.ndarray, t: float) -> None:
        """The fields the C checks (``ControllerC.edge_fields``: not the binary angles, whose
        every value is an angle) that are at an edge of their format now."""
        for name, value in zip(self.measured_names, values, strict=True):
            if name not in self.edges and self._frac(name) != TURNS \
                    and getattr(self.meas, name) in EDGES:  # fmt: skip
                self.edges[name] = (t, float(value))

    def notes(self) -> list[str]:
        """What the run's status bits do not say: which measured fields reached the edge of
        their format (INPUT_RANGE names none), with the --range that widens each."""
        lines = []
        for name, (t, value) in sorted(self.edges.items(), key=lambda item: item[1][0]):
            bound = 2.0 ** (31 - self._frac(name))
            lines.append(f"INPUT_RANGE: {name} = {value:.6g} at t = {t:.2f} s is beyond its "
                         f"format's +-{bound:g}; generate --range {name}=LO:HI sizes it "
                         "(or the system's ranges)")  # fmt: skip
        if self.saturations:
            lines.append(f"SATURATED: {self.saturations} results beyond their formats, which "
                         "the declared ranges and the scenarios' runs size (generate --report "
                         "gives each field's): a scenario that runs these values sizes "
                         "them")  # fmt: skip
        return lines

    def state(self) -> np.ndarray:
        return np.array([self._from_c(n, getattr(self.state_c, n))
                         for n in self.controller.state_names], float)  # fmt: skip

    @property
    def saturations(self) -> int:
        return int(self.state_c.saturations) if self.fixed else 0


def c_implementation(variant: str, directory: Path | str | None = None,
                     root: Path | str | None = None):  # fmt: skip
    """A factory for ``simulate(implementation=...)`` running the generated ``variant``
    (from ``directory``, default ROOT/generated/SYSTEM/CONTROLLER/VARIANT)."""

    def build(controller, h, method, values):
        return CStep(controller, h, method, values, variant, directory, root)

    return build


# -- the standalone SIL test program ------------------------------------------------------
SIL_CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Werror"]


def _c_double(value: float) -> str:
    from .codegen.emit import DOUBLE

    return DOUBLE.const(float(value))


def sil_sources(system_name: str, controller: str, variant: str, scenario: str,
                substeps: int | None = None, options: dict[str, str] | None = None,
                ranges: dict | None = None,
                duration: float | None = None) -> tuple[dict[str, str], str]:  # fmt: skip
    """The SIL program's main.c and its file name, for one scenario, over its duration or
    ``duration`` seconds (``ranges``: the ``--range`` overrides the C was generated with,
    which its fields' formats follow)."""
    from . import systems
    from .codegen import _environment, describe
    from .codegen.emit import DOUBLE, emit_body
    from .sim import ClosedLoop, check_run_length, prepare, written_columns

    system = systems.get(system_name)
    run = prepare(system, controller, scenario, options)
    duration = duration or run.scenario.duration
    check_run_length(duration, system.period)  # before a program of that many steps is made
    model = describe(system, controller, variant, run.options, ranges)
    loop = ClosedLoop(system, run.controller, run.scenario, run.plant)
    substeps = substeps or run.plant.substeps
    # One RK4 substep, looped over in C: the Python loop's unrolled RK4 in the same order
    # (t advanced by the same step), in 1/substeps of the code (the cranes' 100 substeps
    # inlined were 1.6 MB of C and 27 s of -O2).  measure and reference do not depend on it.
    substep = system.period / substeps
    measure, reference, advance = loop.sampled_parts(substep, 1, native=False)

    def arrays(fun, names):
        return [[f"{n}[{j}]" for j in range(fun.nnz_in(i))] for i, n in enumerate(names)]

    functions = []
    for fun, name, args, results in [
        (measure, "measure", ["xp", "mp", "pp"], ["meas", "mp_next"]),
        (reference, "reference", ["t", "pc"], ["ref"]),
        (advance, "advance", ["t", "xp", "u", "pp", "dist"], ["xn"]),
    ]:
        outs = [[f"{r}[{j}]" for j in range(fun.nnz_out(i))] for i, r in enumerate(results)]
        body = emit_body(fun, DOUBLE, arrays(fun, args), outs)
        functions.append({"name": name, "args": args, "results": results, "body": body})
    values = run.values
    pvals = system.values_vector(values)
    xp0 = list(run.plant.initial_state(values))
    mp0 = run.plant.initial_memory(xp0, values)
    columns = ["t", *written_columns(system, run.plant, run.controller)]
    steps = int(round(duration / system.period))
    context = {
        "c": model, "status_bits": {}, "plant": run.plant.name, "scenario": scenario,
        "scenario_id": identifier(scenario), "substeps": substeps, "functions": functions,
        "substep": _c_double(substep),
        "pc": [_c_double(v) for v in pvals], "pp": [_c_double(v) for v in pvals],
        "xp0": [_c_double(v) for v in xp0], "mp0": [_c_double(v) for v in mp0],
        "nx": len(run.plant.states), "nm": len(run.plant.memory), "nmeas": len(system.states),
        "nref": len(run.controller.reference_names), "columns": columns, "steps": steps,
    }  # fmt: skip
    text = _environment().get_template("sil_main.c.j2").render(context)
    return {f"{model.prefix}_sil_{identifier(scenario)}.c": text}, model.prefix


def build_sil(system_name: str, controller: str, variant: str, scenario: str,
              out: Path | str | None = None, generated: Path | str | None = None,
              cc: str = "cc", root: Path | str | None = None,
              options: dict[str, str] | None = None,
              duration: float | None = None) -> Path:  # fmt: skip
    """Write and compile the SIL program into ``out`` ($JETGEN_BUILD/sil/.../SCENARIO, or
    SCENARIO-<duration>s for a duration of its own); return the binary."""
    import subprocess

    from . import systems
    from .codegen import built_ranges, write_directory

    run_name = scenario if duration is None else f"{scenario}-{duration:g}s"
    out = Path(out or build_directory("sil") / system_name / controller / variant / run_name)
    gen = Path(generated or default_out(system_name, controller, variant, root))
    ctrl = systems.get(system_name).build_controller(controller, options)
    check_current(gen, ctrl, variant, root)
    files, prefix = sil_sources(system_name, controller, variant, scenario, options=options,
                                ranges=built_ranges(gen, prefix_of(ctrl.system, controller,
                                                                   variant)),
                                duration=duration)  # fmt: skip
    write_directory(out, files)
    main = out / next(iter(files))
    binary = out / main.stem
    command = [cc, *SIL_CFLAGS, f"-I{gen}", str(main), str(gen / f"{prefix}.c"), "-lm",
               "-o", str(binary)]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        shutil.rmtree(out, ignore_errors=True)  # no program directory without its program
        raise JetgenError(f"compiling the SIL program failed: "
                          f"{compiler_message(result.stderr)}")  # fmt: skip
    return binary


def run_sil(binary: Path, csv_path: Path | None = None):
    """Run a SIL program; return its trajectory as (names, array)."""
    import subprocess

    csv_path = Path(csv_path or binary.with_suffix(".csv"))
    # written beside it under another name and renamed when whole: a program stopped
    # (Ctrl-C, a crash) leaves no CSV cut off in the middle of a row
    partial = csv_path.with_name(f".{csv_path.name}.part")
    try:
        result = subprocess.run([str(binary), str(partial)], capture_output=True, text=True)
        if result.returncode != 0:
            raise JetgenError(f"the SIL program failed: {result.stderr.strip()}")
        partial.replace(csv_path)
    finally:
        partial.unlink(missing_ok=True)
    with open(csv_path) as handle:
        names = handle.readline().strip().split(",")
    return names, np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2), csv_path
