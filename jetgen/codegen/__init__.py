"""C export: one description of a controller, rendered into every artifact.

``describe`` gathers everything the templates need from the controller's
discrete step (its CasADi Function at the system's period h): names of the
parameters, states, measurements and inputs, the emitted body, the workspace
size taken from the Function, and the scenarios' parameter values.
``generate`` renders the artifacts into ``generated/SYSTEM/CONTROLLER/VARIANT``,
replacing the directory atomically so a failure leaves the old one intact.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.resources
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path

import casadi as ca
import jinja2
import numpy as np

from .. import __version__, interrupts, systems
from ..controller import Controller, identifier
from ..errors import JetgenError
from ..flatsys import RANGE_BOUND, FlatSystem, controller_scenarios
from ..sim import prepare
from ..status import C_BITS, FIXED_BITS, STAGE_BITS
from .emit import DOUBLE, FLOAT, Arith, Body, emit_body

FIXED = Arith("int32_t", "")
VARIANTS = {"double": DOUBLE, "float": FLOAT, "fixed": FIXED}



@dataclass
class Field:
    name: str
    doc: str = ""


@dataclass
class ControllerC:
    """Everything the templates render, for one controller in one variant."""

    system: str
    controller: str
    variant: str
    prefix: str
    arith: Arith
    h: float
    method: str
    description: str
    params: list[Field]
    initials: list[Field]
    states: list[Field]
    measurements: list[Field]
    inputs: list[Field]
    body: Body
    own_status: list[tuple[str, int]]
    scenarios: dict[str, dict[str, float]] = field(default_factory=dict)
    fracs: dict[str, int] = field(default_factory=dict)  # fixed: Q format of every field
    fixed_policy: str = ""
    ranges: list = field(default_factory=list)  # fixed: the range report (FieldRange rows)
    narrow: set[str] = field(default_factory=set)  # fixed: parameters held as int16_t
    version: str = __version__
    options: dict[str, str] = field(default_factory=dict)  # build-time options it was built with
    fingerprint: str = ""
    range_overrides: dict = field(default_factory=dict)  # fixed: generate --range
    valid: dict = field(default_factory=dict)  # parameter name -> params.Valid
    choices: dict[str, int] = field(default_factory=dict)  # runtime option -> its choices
    # (input, the parameter bounding its magnitude) for each limited input
    limits: list[tuple[str, str]] = field(default_factory=list)
    wraps: tuple[str, ...] = ()  # measured angles the law reads modulo 2 pi
    # flat outputs that are angles (and their references) which the scheduler reads whole
    whole_angles: dict[str, str] = field(default_factory=dict)  # field -> its output
    # angle outputs the scheduler wraps that the law reads whole elsewhere (not binary angles)
    read_whole: tuple[str, ...] = ()

    @property
    def param_checks(self) -> list[str]:
        """The C conditions init requires of the parameters: each in its valid range, each
        runtime option's index one of its choices (comparisons are false for a NaN)."""
        checks = []
        for f in self.params:
            bounds = self.valid.get(f.name)
            if bounds is not None:
                for op, value in (((">" if bounds.lo_open else ">="), bounds.lo),
                                  (("<" if bounds.hi_open else "<="), bounds.hi)):  # fmt: skip
                    if math.isfinite(value):
                        checks.append(self._compare(f.name, op, value))
            if f.name in self.choices:
                checks.append(" || ".join(self._compare(f.name, "==", float(k))
                                          for k in range(self.choices[f.name])))  # fmt: skip
        return checks

    def _compare(self, name: str, op: str, value: float) -> str:
        """p->name OP value, in the field's own arithmetic: Q-scaled integers for fixed point,
        the bound rounded inwards so that no value outside the range passes."""
        if not self.fracs:
            return f"p->{name} {op} {self.const(value)}"
        bits = 16 if name in self.narrow else 32
        scaled = value * 2.0 ** self.fracs[name]
        q = {">": math.floor, ">=": math.ceil, "<": math.ceil, "<=": math.floor,
             "==": round}[op](scaled)  # fmt: skip
        if op == "==" and q != scaled:
            return "0"  # a choice the format cannot hold exactly: never taken
        top = 2 ** (bits - 1) - 1
        q = max(-top, min(top, q))
        return f"p->{name} {op} {q}"

    @property
    def edge_fields(self) -> list[str]:
        """Fixed point: the measurements whose format has an edge (not the binary angles)."""
        from .fixemit import TURNS

        return [f.name for f in self.measurements if self.fracs and self.fracs[f.name] != TURNS]

    @property
    def ranges_text(self) -> str:
        return ranges_text(self.range_overrides)

    @property
    def options_text(self) -> str:
        return options_text(self.options)

    @property
    def derived(self) -> list[tuple[str, int]]:
        """Fixed point: state fields that init computes from the parameters (name, format)."""
        return list(getattr(self.body, "derived", []))

    @property
    def derived_bounds(self) -> list[tuple[str, int, int]]:
        """Fixed point: the integer range step relies on for each derived field."""
        return list(getattr(self.body, "derived_bounds", []))

    def type_of(self, name: str) -> str:
        """The C type of field ``name``."""
        return "int16_t" if name in self.narrow else self.arith.ctype

    @property
    def ctype(self) -> str:
        return self.arith.ctype

    @property
    def all_params(self) -> list[Field]:
        return self.params + self.initials

    def const(self, value: float) -> str:
        return self.arith.const(value)

    def literal(self, name: str, value: float) -> str:
        """A field's value as a C literal: Q-scaled for fixed point."""
        if self.fracs:
            from .fixemit import _q

            return _q(value, self.fracs[name], 16 if name in self.narrow else 32)
        return self.arith.const(value)


def prefix_of(system: FlatSystem, controller: str, variant: str) -> str:
    return identifier(f"{system.name}_{controller}_{variant}")


def options_text(options: dict[str, str]) -> str:
    """Build-time options as the command line spells them: 't2=ff psi=...' ('' for none)."""
    return " ".join(f"{k}={v}" for k, v in sorted(options.items()))


def fingerprint(ctrl: Controller, variant: str, ranges: dict | None = None,
                function: ca.Function | None = None) -> str:
    """What the generated C was built from: the step Function, the options, the system's
    declarations (``declarations``), the fields it reads modulo 2 pi (binary angles in
    fixed point: decided beside the step, by ``Controller.settle_wraps``), the --range
    overrides, jetgen's version.

    The same controller built the same way gives the same fingerprint in every process, so
    a consumer of generated C can tell whether it is current without generating it again.
    (The fixed formats sized from the scenarios' closed loops are not in it: telling those
    would mean running the loops.)
    """
    function = function or ctrl.step(ctrl.system.period, "euler",
                                      integer=variant == "fixed").function
    text = "\0".join([function.serialize(), json.dumps(ctrl.options, sort_keys=True),
                      declarations(ctrl.system), json.dumps(list(ctrl.wraps)),
                      json.dumps(sorted((ranges or {}).items())), variant,
                      __version__])  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def declarations(system: FlatSystem) -> str:
    """What a system declares beside its maps that the generated C is written from: its
    parameters (defaults, ranges, valid values), the ranges, angles and limits of its fields,
    its status bits, its period and its scenarios' values, as text that is the same in every
    process (numbers as floats, whatever numpy prints; sets and dicts in order).  An edited
    range or default makes the C stale, as an edited map does (a default every scenario
    overrides too: the fingerprint errs on the side of regenerating)."""
    params = [(q.name, _plain(q.default), _plain(q.range), q.valid) for q in system.param_table]
    scenarios = [(sc.name, _plain(dict(sc.values)), _plain(sc.duration), _plain(sc.period),
                  sc.controller, list(sc.controllers)) for sc in system.scenarios]  # fmt: skip
    return json.dumps([params, _plain(dict(system.ranges)), sorted(system.angles),
                       _plain(dict(system.limits)), _plain(list(system.status_bits)),
                       _plain(system.period), scenarios])  # fmt: skip


def _plain(value):
    """``value`` in JSON's terms: a number as the hex of its float (numpy's or Python's
    alike), a mapping as its items sorted by name, a sequence as a list."""
    if isinstance(value, Mapping):
        return sorted((str(k), _plain(v)) for k, v in value.items())
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (set, frozenset)):
        return sorted((_plain(v) for v in value), key=json.dumps)
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, Real):
        return float(value).hex()
    return value if value is None or isinstance(value, str) else repr(value)


def ranges_text(ranges: dict) -> str:
    return " ".join(f"{n}={lo:.17g}:{hi:.17g}" for n, (lo, hi) in sorted(ranges.items()))


def parse_range(text: str) -> tuple[str, tuple[float, float]]:
    """NAME=LO:HI as generate --range and the header's RANGES spell it."""
    name, sep, span = text.partition("=")
    lo, colon, hi = span.partition(":")
    try:
        bounds = (float(lo), float(hi))
    except ValueError:
        bounds = None
    if not sep or not colon or bounds is None or not bounds[0] < bounds[1] \
            or not all(abs(b) < RANGE_BOUND for b in bounds):
        raise JetgenError(f"--range expects NAME=LO:HI with LO < HI, both within +-1e9, "
                          f"got {text!r}")  # fmt: skip
    return name.strip(), bounds


def parse_ranges(text: str) -> dict[str, tuple[float, float]]:
    return dict(parse_range(item) for item in text.split())


_RANGES = re.compile(r'#define \w+_RANGES "([^"]*)"')
_FINGERPRINT = re.compile(r'#define \w+_FINGERPRINT "([0-9a-f]+)"')
_OPTIONS = re.compile(r'#define \w+_OPTIONS "([^"]*)"')


def built_ranges(directory: Path | str, prefix: str) -> dict[str, tuple[float, float]] | None:
    """The ``--range`` overrides the C in ``directory`` was generated with (its header's
    _RANGES), None where there is no such header: what a program built beside that C (the
    SIL program, the counting and bench firmware) must size its fields by."""
    try:
        found = _RANGES.search((Path(directory) / f"{prefix}.h").read_text())
    except OSError:
        return None
    return parse_ranges(found.group(1)) if found else None


def check_current(directory: Path | str, ctrl: Controller, variant: str, root=None) -> None:
    """Refuse generated C in ``directory`` that was not built from ``ctrl`` as it is now."""
    from .. import systems

    system = ctrl.system
    prefix = prefix_of(system, ctrl.name, variant)
    header = Path(directory) / f"{prefix}.h"
    spec = systems.command_name(system.name)
    refresh = f"jetgen generate {spec} --controller {ctrl.name} --variant {variant}"
    if ctrl.options:
        refresh += "".join(f" --set {k}={v}" for k, v in sorted(ctrl.options.items()))
    if root is not None and Path(root) != Path("."):
        refresh += f" --root {root}"
    try:
        text = header.read_text()
    except OSError:
        others = sorted(h.name for h in Path(directory).glob("*.h")
                        if not h.name.endswith(("_fix.h", "_scenarios.h")))  # fmt: skip
        holds = f" (it holds {', '.join(others)}, not {prefix}.h)" if others else ""
        raise JetgenError(f"no generated {variant} C of {system.name}/{ctrl.name} in "
                          f"{directory}{holds}; run {refresh}") from None  # fmt: skip
    found = _FINGERPRINT.search(text)
    built_with = _OPTIONS.search(text)
    ranges = _RANGES.search(text)
    overrides = parse_ranges(ranges.group(1)) if ranges else None
    if found and found.group(1) == fingerprint(ctrl, variant, overrides):
        return
    wanted = options_text(ctrl.options)
    if built_with is not None and built_with.group(1) != wanted:
        reason = (f"it was built with options '{built_with.group(1) or 'the defaults'}', "
                  f"this run asks for '{wanted or 'the defaults'}'")  # fmt: skip
    else:
        reason = ("the controller changed since it was generated (its maps, or what the "
                  "system declares: parameters, ranges, scenarios)")  # fmt: skip
    raise JetgenError(f"the C in {directory} is stale: {reason}; refresh it: {refresh}")


def describe(system: FlatSystem, controller: str, variant: str,
             options: dict[str, str] | None = None,
             ranges: dict | None = None) -> ControllerC:  # fmt: skip
    if variant not in VARIANTS:
        raise JetgenError(f"unknown variant {variant!r}; valid: {', '.join(VARIANTS)}")
    ctrl: Controller = system.build_controller(controller, options)
    arith = VARIANTS[variant]
    step = ctrl.step(system.period, "euler", integer=variant == "fixed")
    docs = {q.name: q.doc for q in system.param_table}
    params = [Field(n, docs.get(n, "")) for n in ctrl.param_names]
    initials = [Field(f"{n}_0", f"initial value of {n}") for n in ctrl.state_names]
    states = [Field(n) for n in ctrl.state_names]
    read_modulo = {  # how a board gives an angle the law reads modulo 2 pi
        "double": "measured, any angle: read modulo 2 pi",
        "float": "measured, read modulo 2 pi: give it in [-pi, pi] (a float holds 360 rad "
                 "to 3e-5 rad only)",
        "fixed": "measured, any angle: a binary angle",
    }
    measurements = [Field(n, read_modulo[variant] if n in ctrl.wraps else "measured")
                    for n in system.states] + [
        Field(n, "reference jet" + (read_modulo[variant].removeprefix("measured")
                                    if n in ctrl.wraps else ""))
        for n in ctrl.reference_names
    ]  # fmt: skip
    inputs = [Field(n) for n in system.inputs]
    c_inputs = [
        [f"m->{n}" for n in system.states],
        [f"m->{n}" for n in ctrl.reference_names],
        [f"s->{n}" for n in ctrl.state_names],
        [f"p->{n}" for n in ctrl.param_names],
    ]
    c_outputs = [
        [f"u_[{i}]" for i in range(len(system.inputs))],
        [f"z_[{i}]" for i in range(len(ctrl.state_names))],
        ["st_[0]"],
    ]
    fracs, policy, report, narrow = {}, "", [], set()
    if variant == "fixed":
        from .fixemit import fixed_body

        body, fracs, report, policy, narrow = fixed_body(
            system, ctrl, step.function, c_inputs, c_outputs,
            prefix_of(system, controller, variant), overrides=ranges,
        )
    else:
        body = emit_body(step.function, arith, inputs=c_inputs, outputs=c_outputs)
    scenarios = {}
    wanted = [f.name for f in params + initials]
    # Only the controller's own scenarios: one may set initial values of another's states.
    for sc in controller_scenarios(system, controller):
        run = prepare(system, controller, sc.name, ctrl.options)
        scenarios[identifier(sc.name)] = {n: run.values[n] for n in wanted}
        if variant == "fixed":  # the header's initializer, refused where a field cannot hold
            from .fixemit import parameter_field  # it (a --range narrower than the scenario)

            for n in wanted:
                try:
                    parameter_field(n, run.values[n], fracs[n], 16 if n in narrow else 32,
                                    ctrl.state_names)
                except JetgenError as refused:
                    raise JetgenError(f"{system.name}/{controller}, scenario {sc.name}: "
                                      f"{refused}") from None
    return ControllerC(
        system=system.name, controller=controller, variant=variant,
        prefix=prefix_of(system, controller, variant), arith=arith, h=system.period,
        method="euler", description=ctrl.description, params=params, initials=initials,
        states=states, measurements=measurements, inputs=inputs, body=body,
        own_status=list(system.status_bits), scenarios=scenarios, fracs=fracs,
        fixed_policy=policy, ranges=report, narrow=narrow, options=dict(ctrl.options),
        fingerprint=fingerprint(ctrl, variant, ranges, step.function),
        range_overrides=dict(ranges or {}),
        valid={q.name: q.bounds for q in system.param_table if q.bounds is not None},
        choices={o.name: len(o.choices) for o in system.options if o.runtime},
        limits=[(u, system.limit_param(u)) for u in system.inputs if u in system.limits],
        wraps=tuple(ctrl.wraps),
        whole_angles=_whole_angles(system, ctrl),
        read_whole=tuple(n for n in ctrl.angle_outputs
                         if n in system.states and n not in ctrl.wraps),
    )  # fmt: skip


def _whole_angles(system: FlatSystem, ctrl: Controller) -> dict[str, str]:
    """Each field of an angle output (its state and its reference) that the law reads whole,
    by the output: a reference that winds leaves its fixed-point format there."""
    if ctrl.scheduler is None:
        return {}
    found = {}
    for name, ref in zip(ctrl.scheduler.outputs, ctrl.scheduler.ref, strict=True):
        if name in system.angles and name not in ctrl.angle_outputs:
            for field_name in (name, ref[0].name()):
                if field_name not in ctrl.wraps:
                    found[field_name] = name
    return found


@functools.cache
def _environment() -> jinja2.Environment:
    """One environment for the process: it keeps every template compiled (compiling them
    for each controller took a tenth of make generate)."""
    root = importlib.resources.files("jetgen.templates")
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(root)),
        autoescape=False,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )


ARTIFACTS = {
    "controller.h.j2": "{prefix}.h",
    "controller.c.j2": "{prefix}.c",
    "scenarios.h.j2": "{prefix}_scenarios.h",
    "cdef.h.j2": "{prefix}.cdef",
}


def render(model: ControllerC, contract: bool = True) -> dict[str, str]:
    """The files of one controller.  ``contract=False`` leaves out the double and float step's
    safety contract (the parameter hash, the finiteness of measurement and result): a
    measurement build for ``jetgen bench``, never written to generated/."""
    env = _environment()
    fixed = model.variant == "fixed"
    if fixed:
        from .fixed import products_by_shift

        body, sites, by_shift = products_by_shift(model.body, model.prefix)
        model = dataclasses.replace(model, body=body)
    # the low byte is the controller's
    bits = {**C_BITS, **FIXED_BITS, **STAGE_BITS} if fixed else {**C_BITS, **STAGE_BITS}
    context = {"c": model, "status_bits": bits, "contract": contract}
    artifacts = {("controller_fixed.c.j2" if fixed and t == "controller.c.j2" else t): n
                 for t, n in ARTIFACTS.items()}  # fmt: skip
    files = {
        name.format(prefix=model.prefix): env.get_template(template).render(context)
        for template, name in artifacts.items()
    }
    if fixed:
        from .fixed import render_library

        files[f"{model.prefix}_fix.h"] = render_library(model.prefix, sites, by_shift)
    return files


def default_out(system: str, controller: str, variant: str, root: Path | str | None = None) -> Path:
    """Where ``generate`` writes and every consumer looks: ROOT/generated/SYSTEM/CONTROLLER/VARIANT
    (ROOT: the current directory)."""
    return Path(root or ".") / "generated" / system / controller / variant


_WRITTEN_BY_JETGEN = "generated by jetgen"


def _written_by_jetgen(path: Path) -> bool:
    """Whether ``path`` is a file jetgen wrote: its opening comment says so."""
    try:
        with open(path, "rb") as handle:
            opening = handle.read(512)
    except OSError:
        return False
    return _WRITTEN_BY_JETGEN in " ".join(opening.decode("utf-8", "replace").lower().split())


def check_replaceable(target: Path | str) -> None:
    """Refuse a ``target`` whose replacement would take what jetgen did not write: a file,
    the current directory (or one holding it), or a directory holding anything but files
    jetgen wrote and what was built from them (a file of the same stem: the SIL program and
    its CSV beside its main.c, an object beside its C)."""
    shown, target = Path(target), Path(os.path.abspath(target))
    if not target.exists():
        return
    if not target.is_dir():
        raise JetgenError(f"{shown} exists and is not a directory; name a directory for the output")
    if Path.cwd().resolve().is_relative_to(target.resolve()):
        raise JetgenError(f"{shown} is the current directory or holds it; name a subdirectory")
    try:
        entries = sorted(target.iterdir())
    except OSError as exc:
        raise JetgenError(f"cannot read {shown}: {exc.strerror or exc}") from None
    ours = {e.name.split(".")[0] for e in entries if e.is_file() and _written_by_jetgen(e)}
    foreign = [e for e in entries if not (e.is_file() and e.name.split(".")[0] in ours)]
    if foreign:
        names = ", ".join(e.name for e in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise JetgenError(f"{shown} holds what jetgen did not write ({names}); "
                          "name a new or empty directory, or one jetgen wrote")  # fmt: skip


def write_directory(target: Path, files: dict[str, str]) -> None:
    """Replace ``target`` by a directory holding exactly ``files``, all or nothing.  Only a
    directory jetgen wrote before (or an empty one) is replaced (``check_replaceable``)."""
    check_replaceable(target)
    shown = Path(target)
    target = Path(os.path.abspath(target))  # '.' and 'a/..' have no name to stage beside
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    except OSError as exc:
        raise JetgenError(f"cannot write {shown}: {exc.strerror or exc}") from None
    old = None
    try:
        for name, text in files.items():
            (staging / name).write_text(text)
        os.chmod(staging, 0o755)
        with interrupts.held():  # Ctrl-C comes before the two renames, or after them
            if target.exists():  # moved aside (onto an empty directory of its own), removed
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
                os.replace(target, old)
            os.replace(staging, target)
    except BaseException as exc:  # an OSError, or an interrupt where it cannot be held
        if old is not None and not target.exists():
            os.replace(old, target)  # the previous output stays where it was
        if isinstance(exc, OSError):
            raise JetgenError(f"cannot write {shown}: {exc.strerror or exc}") from None
        raise
    finally:
        for leftover in (staging, old):
            if leftover is not None and leftover.exists():
                shutil.rmtree(leftover, ignore_errors=True)


def build(system: str, controller: str, variant: str, options: dict[str, str] | None = None,
          ranges: dict | None = None) -> tuple[dict[str, str], ControllerC]:  # fmt: skip
    """The files of one controller and what they were rendered from, nothing written."""
    sys_obj = systems.get(system)
    if controller not in sys_obj.controller_names():
        raise JetgenError(
            f"{system} has no controller {controller!r}; valid: "
            + ", ".join(sys_obj.controller_names())
        )
    if ranges and variant != "fixed":
        ranges = None  # the field ranges shape the fixed-point C only
    model = describe(sys_obj, controller, variant, options, ranges)
    return render(model), model


def generate(system: str, controller: str, variant: str, out: Path | str | None = None,
             with_model: bool = False, options: dict[str, str] | None = None,
             ranges: dict | None = None):  # fmt: skip
    files, model = build(system, controller, variant, options, ranges)
    target = Path(out) if out is not None else default_out(system, controller, variant)
    write_directory(target, files)
    return (target, model) if with_model else target


def all_targets() -> list[tuple[str, str, str]]:
    """Every system x controller x C variant that ``generate --all`` writes."""
    return [
        (s, c, v)
        for s in systems.names()
        for c in systems.get(s).controller_names()
        for v in VARIANTS
    ]
