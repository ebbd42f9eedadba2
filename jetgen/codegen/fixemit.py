"""Integer-only C from a CasADi SX algorithm: Q formats from recorded ranges and intervals.

Range analysis: the step Function's algorithm is interpreted in numpy over
inputs recorded from every scenario the controller is meant for; each value's
observed magnitude times ``HEADROOM`` gives its format (the largest fraction f
whose int32 range holds it).  ``uniform`` instead gives every value Q16.16,
the fallback, emitted with 64-bit saturating operations (``emit_fixed``).

With ``ranges`` the step is emitted by ``ProvenEmitter`` on the graph of
``fixir`` (common subexpressions merged, every branch computed only when it is
taken): interval arithmetic from the inputs' ranges (every field by its format: a
measurement is not clipped while it fits, since the proofs hold for all of
them) proves which sums, products and shifts fit in 32 bits.  Those are emitted as
plain 32-bit code; a value whose proven range exceeds its observed format
saturates there, with a counted 32-bit check.  Nothing calls a 64-bit helper:
on the Cortex-M0 each costs 40 to 450 instructions.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
import os
import re
import sys
import tempfile
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..buildcache import build_directory
from ..errors import JetgenError
from ..flatsys import RANGE_BOUND
from .emit import op_name
from .fixir import ALWAYS, ANGLE, BOOLEAN, MAGNITUDE, POLAR, PRIVATE_NAMES, SELECT

HEADROOM = 4.0  # two bits of margin above the largest magnitude seen
MAX_FRAC = 30
# A parameter whose values Q30 holds coarsely (by more than COARSE: a magnet constant of
# 1e-8 keeps 4 bits there) takes a finer format, down to this: 14 bits of 1e-8 in Q40.
PARAM_FRAC = 40
# A value seen only below one unit of the finest format has no magnitude (0, or round-off).
NOISE_FLOOR = 2.0**-MAX_FRAC
# A field's value seen above this is no double round-off of a zero: the generate line names
# it where its format holds it coarsely (a command of 3e-10 lost in Q8.23 included).  Values
# inside the step are named from NOISE_FLOOR up: below, they are round-off of terms that
# cancel (SpiderCrane's 1.3e-13) or as harmless as the robot's eps^2 of 1e-12.
ROUND_OFF = 1e-14
# The format of a field that holds an angle as a binary angle: round(x 2^32 / (2 pi)) modulo
# 2^32, read as int32 (one turn has 32 fraction bits).  Wrapping is free, so the field
# never saturates however far the angle winds.
TURNS = 32
RADIANS = 29  # the format a binary angle is read into: [-pi, pi] in Q29


def _np_ops():
    with_zero = {"divide": "ignore", "invalid": "ignore", "over": "ignore"}
    return with_zero, {
        ca.OP_ASSIGN: lambda x: x[0],
        ca.OP_ADD: lambda x: x[0] + x[1],
        ca.OP_SUB: lambda x: x[0] - x[1],
        ca.OP_MUL: lambda x: x[0] * x[1],
        ca.OP_DIV: lambda x: x[0] / x[1],
        ca.OP_NEG: lambda x: -x[0],
        ca.OP_TWICE: lambda x: 2 * x[0],
        ca.OP_SQ: lambda x: x[0] * x[0],
        ca.OP_INV: lambda x: 1 / x[0],
        ca.OP_SQRT: lambda x: np.sqrt(x[0]),
        ca.OP_SIN: lambda x: np.sin(x[0]),
        ca.OP_COS: lambda x: np.cos(x[0]),
        ca.OP_FLOOR: lambda x: np.floor(x[0]),
        ca.OP_FABS: lambda x: np.abs(x[0]),
        ca.OP_ATAN2: lambda x: np.arctan2(x[0], x[1]),
        ca.OP_HYPOT: lambda x: np.hypot(x[0], x[1]),
        ca.OP_FMIN: lambda x: np.fmin(x[0], x[1]),
        ca.OP_FMAX: lambda x: np.fmax(x[0], x[1]),
        ca.OP_LT: lambda x: (x[0] < x[1]).astype(float),
        ca.OP_LE: lambda x: (x[0] <= x[1]).astype(float),
        ca.OP_EQ: lambda x: (x[0] == x[1]).astype(float),
        ca.OP_NE: lambda x: (x[0] != x[1]).astype(float),
        ca.OP_NOT: lambda x: (x[0] == 0).astype(float),
        ca.OP_AND: lambda x: ((x[0] != 0) & (x[1] != 0)).astype(float),
        ca.OP_OR: lambda x: ((x[0] != 0) | (x[1] != 0)).astype(float),
        ca.OP_SIGN: lambda x: np.sign(x[0]),
        ca.OP_IF_ELSE_ZERO: lambda x: np.where(x[0] != 0, x[1], 0.0),
        ca.OP_REMAINDER: lambda x: x[0] - x[1] * np.rint(x[0] / x[1]),  # IEEE: half to even
    }


def observed_ranges(fun: ca.Function,
                    inputs: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Largest |value| of every instruction's output over samples (columns of ``inputs``),
    and the least nonzero |value| (0 where it was always 0).

    Non-finite values, which only occur in branches that an if_else discards, are
    left out; they saturate in the integer code.
    """
    errstate, ops = _np_ops()
    n = inputs[0].shape[1] if inputs and inputs[0].ndim == 2 else 1
    work: dict[int, np.ndarray] = {}
    largest = np.zeros(fun.n_instructions())
    smallest = np.zeros(fun.n_instructions())
    with np.errstate(**errstate):
        for k in range(fun.n_instructions()):
            op = fun.instruction_id(k)
            out, arg = fun.instruction_output(k), fun.instruction_input(k)
            if op == ca.OP_INPUT:
                value = np.broadcast_to(np.asarray(inputs[arg[0]][arg[1]], float), (n,))
            elif op == ca.OP_OUTPUT:
                continue
            elif op == ca.OP_CONST:
                value = np.full(n, fun.instruction_constant(k))
            elif op in ops:
                value = ops[op]([work[i] for i in arg])
            else:
                raise JetgenError(f"{fun.name()}: {op_name(op)} has no fixed-point spelling yet")
            work[out[0]] = value
            finite = value[np.isfinite(value)]
            largest[k] = float(np.max(np.abs(finite))) if finite.size else 0.0
            nonzero = np.abs(finite[finite != 0])
            smallest[k] = float(np.min(nonzero)) if nonzero.size else 0.0
    return largest, smallest


def frac_for(magnitude: float, width: int = 32, finest: int = MAX_FRAC) -> int:
    """The largest fraction f <= finest such that magnitude * HEADROOM fits in a signed
    width-bit Q-f."""
    if magnitude <= 0:
        return finest
    bits = math.ceil(math.log2(magnitude * HEADROOM))  # integer bits needed
    return max(0, min(finest, width - 1 - bits))


def exact_in(values: np.ndarray, f: int) -> bool:
    """Whether every value is a multiple of 2^-f (to 2^-20 of itself)."""
    q = np.asarray(values, float) * 2.0**f
    return bool(np.all(np.abs(np.round(q) - q) <= np.abs(q) * 2.0**-20))


@dataclass
class FixedBody:
    lines: list[str]
    variables: list[str]
    input_fracs: dict[tuple[int, int], int] = field(default_factory=dict)
    output_fracs: dict[tuple[int, int], int] = field(default_factory=dict)
    ops: dict[str, int] = field(default_factory=dict)
    # values of the parameters alone, computed by init into state fields (name, format)
    derived: list[tuple[str, int]] = field(default_factory=list)
    # the integer range step relies on for each of them (name, lo, hi): checked by step, so
    # that no corrupted value, even one that matches the guard's hash, breaks a proof
    derived_bounds: list[tuple[str, int, int]] = field(default_factory=list)
    init_lines: list[str] = field(default_factory=list)
    init_variables: list[str] = field(default_factory=list)
    # whether init computes a reciprocal the step divided by (in the context ``rctx``, whose
    # saturation refuses the parameters; see ProvenEmitter.hoisted)
    init_refuses: bool = False
    # the emitter, whose graph and formats fixerror.ErrorBound reads (None for uniform Q16.16)
    emitter: ProvenEmitter | None = field(default=None, repr=False, compare=False)

    def init_declaration(self, ctype: str = "int32_t") -> str:
        return "\n    ".join(f"{ctype} {v};" for v in self.init_variables)

    def declaration(self, ctype: str = "int32_t") -> str:
        """One declaration a line (a list of declarators reads as a comma: MISRA 12.3)."""
        return "\n    ".join(f"{ctype} {v};" for v in self.variables)

    @property
    def work(self) -> int:
        return len(self.variables)


def quantize(value: float, f: int, bits: int = 32) -> int:
    """round(value 2^f), saturated to a signed bits-wide field."""
    return max(-(2 ** (bits - 1)), min(2 ** (bits - 1) - 1, round(value * 2**f)))


def to_field(value: float, f: int, bits: int = 32) -> int:
    """A physical value as the integer its field holds: a binary angle (f = TURNS), wrapped
    to int32; else round(value 2^f), saturated."""
    if f == TURNS:
        turn = round(math.remainder(value, 2 * math.pi) / (2 * math.pi) * 2.0**32)
        return (turn + 2**31) % 2**32 - 2**31
    return quantize(value, f, bits)


def parameter_field(name: str, value: float, f: int, bits: int = 32,
                    states: Collection[str] = ()) -> int:
    """A parameter's (or an initial state's) field integer, refused where the field cannot
    hold the value: saturated, it would be another controller (a gain of 300 run as 256)
    with no status to say so.  A measurement saturates instead, and the step says
    INPUT_RANGE.  The refusal names the --range that sizes the field: an initial value's
    (NAME_0 for NAME in ``states``, the controller's states) is its state's."""
    state = name.removesuffix("_0")
    widen = state if state in states else name
    if f == TURNS:
        return to_field(value, f, bits)
    held = 2.0 ** (bits - 1 - f)
    scaled = float(value) * 2.0**f
    if abs(scaled) <= 2.0 ** (bits - 1):  # (False for a NaN; an inf goes on to the refusal)
        q = to_field(value, f, bits)
        if abs(scaled - q) <= 1.0:
            return q
    raise JetgenError(
        f"{name} = {float(value):g} does not fit its fixed-point field "
        f"(int{bits}_t Q{bits - 1 - f}.{f}: |{name}| < {held:g}); generate the fixed C with "
        f"--range {widen}=LO:HI holding it")  # fmt: skip


def from_field(q: float, f: int) -> float:
    """The physical value of a field's integer (a binary angle: in [-pi, pi))."""
    return q * (2 * math.pi / 2.0**32) if f == TURNS else q / 2.0**f


def _q(value: float, f: int, bits: int = 32) -> str:
    """The C literal of a field's Q number."""
    q = quantize(value, f, bits)
    return "INT32_MIN" if q == -(2**31) else str(q)


def sixteen_bits(c: float) -> tuple[int, int]:
    """|c| as C 2^-e with 2^15 <= C <= 2^16 - 1 (c != 0): a constant's 16 significant bits."""
    e = 15 - math.floor(math.log2(abs(c)))
    C = round(abs(c) * 2.0**e)
    if C >= 2**16:
        C, e = round(abs(c) * 2.0 ** (e - 1)), e - 1
    return C, e


def emit_fixed(
    fun: ca.Function,
    fracs: Sequence[int],
    p: str,
    inputs: Sequence[Sequence[str]],
    outputs: Sequence[Sequence[str]],
    output_fracs: Sequence[Sequence[int]],
    input_fracs: Sequence[Sequence[int]],
) -> FixedBody:
    """Integer statements computing ``fun`` with the format fracs[k] for instruction k.

    Inputs arrive in ``input_fracs`` (the struct fields' formats) and are converted to
    the formats chosen for them; outputs are converted to ``output_fracs``.
    """
    lines: list[str] = []
    used: set[int] = set()
    fmt: dict[int, int] = {}  # work slot -> current format
    ops: dict[str, int] = {}
    ctx = "&ctx"

    def var(i: int) -> str:
        used.add(i)
        return f"w{i}"

    def conv(expr: str, f_from: int, f_to: int) -> str:
        return expr if f_from == f_to else f"{p}_shift({expr}, {f_from - f_to}, {ctx})"

    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        out, arg = fun.instruction_output(k), fun.instruction_input(k)
        fo = fracs[k]
        if op == ca.OP_INPUT:
            f_in = input_fracs[arg[0]][arg[1]]
            lines.append(f"{var(out[0])} = {conv(inputs[arg[0]][arg[1]], f_in, fo)};")
            fmt[out[0]] = fo
            continue
        if op == ca.OP_OUTPUT:
            f_out = output_fracs[out[0]][out[1]]
            lines.append(f"{outputs[out[0]][out[1]]} = {conv(var(arg[0]), fmt[arg[0]], f_out)};")
            continue
        if op == ca.OP_CONST:
            lines.append(f"{var(out[0])} = {_q(fun.instruction_constant(k), fo)};")
            fmt[out[0]] = fo
            continue
        a = [var(i) for i in arg]
        fa = [fmt[i] for i in arg]
        name = op_name(op)
        ops[name] = ops.get(name, 0) + 1
        one = _q(1.0, fo)
        if op == ca.OP_ADD:
            F = max(fa)
            expr = f"{p}_lin({a[0]}, {F - fa[0]}, {a[1]}, {F - fa[1]}, {F - fo}, {ctx})"
        elif op == ca.OP_SUB:  # negate in 64 bits: -INT32_MIN does not fit in 32
            F = max(fa)
            expr = (f"{p}_shift((int64_t){a[0]} * ((int64_t)1 << {F - fa[0]}) - "
                    f"(int64_t){a[1]} * ((int64_t)1 << {F - fa[1]}), {F - fo}, {ctx})")
        elif op == ca.OP_ASSIGN:
            expr = conv(a[0], fa[0], fo)
        elif op == ca.OP_NEG:
            expr = f"{p}_shift(-(int64_t){a[0]}, {fa[0] - fo}, {ctx})"
        elif op == ca.OP_TWICE:
            expr = f"{p}_shift((int64_t){a[0]} * 2, {fa[0] - fo}, {ctx})"
        elif op == ca.OP_MUL:
            expr = f"{p}_mul({a[0]}, {a[1]}, {fa[0] + fa[1] - fo}, {ctx})"
        elif op == ca.OP_SQ:
            expr = f"{p}_mul({a[0]}, {a[0]}, {2 * fa[0] - fo}, {ctx})"
        elif op in (ca.OP_DIV, ca.OP_INV):
            num, f_num = (a[0], fa[0]) if op == ca.OP_DIV else ("1", 0)
            den, f_den = (a[1], fa[1]) if op == ca.OP_DIV else (a[0], fa[0])
            s = fo - f_num + f_den
            if s < 0:
                expr = f"{p}_shift({p}_div({num}, {den}, 0, {ctx}), {-s}, {ctx})"
            elif s > 32:
                raise JetgenError(f"{fun.name()}: a quotient needs a {s}-bit pre-shift")
            else:
                expr = f"{p}_div({num}, {den}, {s}, {ctx})"
        elif op in (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_FMIN, ca.OP_FMAX):
            F = max(fa)
            x = f"((int64_t){a[0]} * ((int64_t)1 << {F - fa[0]}))"
            y = f"((int64_t){a[1]} * ((int64_t)1 << {F - fa[1]}))"
            if op in (ca.OP_FMIN, ca.OP_FMAX):
                pick = "<" if op == ca.OP_FMIN else ">"
                expr = f"{p}_shift({x} {pick} {y} ? {x} : {y}, {F - fo}, {ctx})"
            else:
                rel = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}[op]
                expr = f"({x} {rel} {y}) ? {one} : 0"
        elif op == ca.OP_NOT:
            expr = f"({a[0]} == 0) ? {one} : 0"
        elif op == ca.OP_AND:
            expr = f"({a[0]} != 0 && {a[1]} != 0) ? {one} : 0"
        elif op == ca.OP_OR:
            expr = f"({a[0]} != 0 || {a[1]} != 0) ? {one} : 0"
        elif op == ca.OP_IF_ELSE_ZERO:
            expr = f"({a[0]} != 0) ? {conv(a[1], fa[1], fo)} : 0"
        elif op == ca.OP_FABS:
            wide = f"({a[0]} < 0 ? -(int64_t){a[0]} : (int64_t){a[0]})"
            expr = f"{p}_shift({wide}, {fa[0] - fo}, {ctx})"
        elif op == ca.OP_SIGN:
            expr = f"({a[0]} > 0) ? {one} : (({a[0]} < 0) ? -{one} : 0)"
        elif op == ca.OP_SQRT:
            expr = f"{p}_sqrt({a[0]}, {fa[0]}, {fo}, {ctx})"
        elif op in (ca.OP_SIN, ca.OP_COS):
            fn = "sin" if op == ca.OP_SIN else "cos"
            expr = f"{p}_{fn}({a[0]}, {fa[0]}, {fo}, {ctx})"
        elif op == ca.OP_ATAN2:
            F = max(fa)
            y = f"(int64_t){a[0]} * ((int64_t)1 << {F - fa[0]})"
            x = f"(int64_t){a[1]} * ((int64_t)1 << {F - fa[1]})"
            expr = f"{p}_atan2({y}, {x}, {fo}, {ctx})"
        elif op == ca.OP_HYPOT:
            expr = f"{p}_hypot({a[0]}, {fa[0]}, {a[1]}, {fa[1]}, {fo}, {ctx})"
        elif op == ca.OP_FLOOR:
            expr = f"{p}_floor({a[0]}, {fa[0]}, {fo}, {ctx})"
        else:
            raise JetgenError(f"{fun.name()}: {name} has no fixed-point spelling yet")
        lines.append(f"{var(out[0])} = {expr};")
        fmt[out[0]] = fo
    return FixedBody(lines, [f"w{i}" for i in sorted(used)], ops=ops)


@dataclass
class FieldRange:
    """One row of the range report: a field, its format and why it holds what it holds."""

    name: str
    frac: int
    bits: int
    seen: float  # the largest |value| recorded on the scenarios
    basis: str  # declared | proven | wraps | integer | values | recorded
    bounds: tuple[float, float] | None = None
    # A parameter's value (default or a scenario's) its field holds least well: (value, the
    # field's relative rounding of it), where that exceeds COARSE; else None.
    coarse: tuple[float, float] | None = None
    # A parameter held finer than Q30: the value computed from it that its own format holds
    # coarsest, (largest |value|, format), where that keeps fewer than 1 / COARSE units.
    computed: tuple[float, int] | None = None
    # A measurement, reference, command or memory whose largest |value| seen keeps fewer than
    # 1 / COARSE units of its format (a command of 1e-7 m^3/s in Q30: 7 bits): those bits.
    thin: int | None = None

    @property
    def ctype(self) -> str:
        return f"int{self.bits}_t"

    @property
    def format(self) -> str:
        if self.frac == TURNS:
            return "turns"
        return f"Q{self.bits - 1 - self.frac}.{self.frac}"

    @property
    def held(self) -> str:
        """The range the field holds."""
        if self.basis == "wraps":
            return "any angle (wraps)"
        if self.bounds is not None and self.basis in ("declared", "proven"):
            return f"[{self.bounds[0]:.4g}, {self.bounds[1]:.4g}]"
        full = 2.0 ** (self.bits - 1 - self.frac)
        return f"+-{full:.6g}"


def check_declared_ranges(system, fields: Sequence[str] = ()) -> None:
    """Each name of the system's ``ranges`` is a field of some controller (a measured state,
    a reference, a parameter, a controller's state) or a jet of the flat output: a misspelt
    one would leave its field to the ranges a scenario happens to reach.  ``fields``: names
    known to be fields already (the controller being generated); the other controllers are
    built only for a name still unknown."""
    jets = [s.name() for s in ca.vertsplit(system.jet.vector)]
    known = set(fields) | set(jets) | set(system.states) | {q.name for q in system.param_table}
    stray = [n for n in system.ranges if n not in known and not (
        n.endswith("_ref") and n[:-4] in jets)]  # fmt: skip
    for name in system.controller_names():
        if not stray:
            return
        other = system.build_controller(name)
        names = {*other.state_names, *other.reference_names, *other.param_names}
        stray = [n for n in stray if n not in names]
    if stray:
        raise JetgenError(f"{system.name}: ranges of {', '.join(stray)}: neither a field of a "
                          f"controller nor a jet of the flat output ({', '.join(jets)}; the "
                          f"states {', '.join(system.states)})")


# What makes phi_x give a state only up to a branch or a period (the heading atan2(dy2, dy1)
# of a robot whose real heading winds on): such a row bounds the principal value, not the state.
_BRANCHED = {ca.OP_ATAN2, ca.OP_ATAN, ca.OP_ASIN, ca.OP_ACOS, ca.OP_REMAINDER, ca.OP_FMOD}


def states_of_declared_jets(system, overrides, mags) -> dict[str, tuple[float, float]]:
    """The states x = phi_x(jet) bounded by interval arithmetic where every jet and parameter
    phi_x reads for them has a declared range (a pendulum's rate from its angle's declared
    derivative): a state of the real system is phi_x of its flat output's jets, which the
    declaration bounds.  Left out: an angle (``angles``), a row through an inverse
    trigonometric function or a remainder (it gives the state up to a branch), a row interval
    arithmetic cannot follow, an interval unbounded or beyond 2^20, and one that the
    scenarios' recorded magnitude ``mags`` exceeds (a bound the run itself disproves)."""
    from . import fixir

    rows = ca.vertsplit(system.x_of_jet)
    found = {}
    for n, expr in zip(system.states, rows, strict=True):
        symbols = ca.symvar(expr)
        ranges = [system.field_range(s.name(), None, overrides) for s in symbols]
        if n in system.angles or not symbols or any(r is None for r in ranges):
            continue
        try:
            graph = fixir.from_function(
                ca.Function("phi_x_row", [ca.vertcat(*symbols)], [expr]))
            if any(graph.nodes[i].op in _BRANCHED for i in graph.live()):
                continue

            def declared(node, ranges=ranges):
                return tuple(map(float, ranges[node.where[1]]))

            fixir.assign_intervals(graph, declared, lambda node: (-math.inf, math.inf),
                                   lambda i, node: None)  # fmt: skip
        except JetgenError:  # an operation the fixed-point analysis has no rule for
            continue
        (_, i), = graph.outputs
        lo, hi = graph.nodes[i].lo, graph.nodes[i].hi
        if not (math.isfinite(lo) and math.isfinite(hi) and max(-lo, hi) <= 2.0**20):
            continue
        if mags.get(n, 0.0) > max(-lo, hi) * (1 + 1e-9):
            continue
        found[n] = (lo, hi)
    return found


def check_range_bounds(system, ctrl, names, overrides) -> None:
    """Every declared range a field takes is within what an int32 field holds (+-1e9; double
    and float hold more): said before the closed loops are recorded, which can take long."""
    exempt = {*ctrl.wraps, *ctrl.unbounded_states}  # binary angles and whole numbers
    for key in ("x", "ref", "z", "p"):
        for n in names[key]:
            found = None if n in exempt else system.declared_range(n, ctrl, overrides)
            if found is None:
                continue
            by, (lo, hi) = found[0], (float(found[1][0]), float(found[1][1]))
            if max(-lo, hi) >= RANGE_BOUND:
                field = "" if by == n else f" (field {n})"
                raise JetgenError(f"{system.name}: the range of {by}{field}, ({lo:g}, {hi:g}), "
                                  "is more than a fixed-point field holds, which is within "
                                  f"+-1e9 (generate --range {by}=LO:HI overrides it)")  # fmt: skip


def field_bases(system, ctrl, fun: ca.Function, names, mags, overrides):
    """Why each field holds what it holds, and the interval where that is known.

    - ``wraps``: a measured angle the step reads modulo 2 pi: a binary angle;
    - ``integer``: a counter or flag: whole numbers, Q0;
    - ``declared``: the system's declared range (or --range);
    - ``proven``: a measured state that phi_x gives from jets (and parameters) whose ranges
      are declared, in the interval interval arithmetic gives it; a memory whose next value
      stays in an interval that interval arithmetic proves invariant from the other fields'
      ranges, or an output proven bounded;
    - else ``recorded`` (seen on the scenarios, with headroom), ``values`` for parameters.
    """
    from . import fixir

    basis: dict[str, str] = {}
    held: dict[str, tuple[float, float]] = {}
    for n in ctrl.wraps:
        basis[n] = "wraps"
    for n in ctrl.unbounded_states:
        basis[n] = "integer"
    for key in ("x", "ref", "z", "p"):
        for n in names[key]:
            if n in basis:
                continue
            found = system.declared_range(n, ctrl, overrides)
            if found is not None:
                basis[n], held[n] = "declared", (float(found[1][0]), float(found[1][1]))
    for n, r in states_of_declared_jets(system, overrides, mags).items():
        if n in names["x"] and n not in basis:
            basis[n], held[n] = "proven", r
    jets = [s.name() for s in ca.vertsplit(system.jet.vector)]
    fields = [*(n for k in names.values() for n in k), *jets]
    check_declared_ranges(system, fields)
    valid = [*fields, *system.ranges]
    for n in overrides:
        if n not in valid:
            raise JetgenError(f"--range {n}: neither a field of {system.name}/{ctrl.name} nor "
                              f"a jet of its flat output; valid: {', '.join(dict.fromkeys(valid))}")

    def capacity(n: str) -> tuple[float, float]:
        if basis.get(n) == "wraps":
            return -math.pi, math.pi
        if basis.get(n) == "integer":
            return -(2.0**31), 2.0**31
        if n in held:
            return held[n]
        cap = 2.0 ** (31 - frac_for(mags.get(n, 0.0)))
        return -cap, cap

    graph = fixir.from_function(fun)
    order = [names[k] for k in ("x", "ref", "z", "p")]
    candidate = {n: (-max(mags.get(n, 0.0), 1e-9), max(mags.get(n, 0.0), 1e-9))
                 for n in names["z"] if n not in basis}  # fmt: skip

    def intervals():
        def input_range(node):
            n = order[node.where[0]][node.where[1]]
            return candidate.get(n, capacity(n))

        def unbounded(node):  # a quotient that may divide by zero saturates to its format
            return (-2.0**31, 2.0**31)

        fixir.assign_intervals(graph, input_range, unbounded, lambda i, node: None)
        return {(k, j): (graph.nodes[i].lo, graph.nodes[i].hi) for (k, j), i in graph.outputs}

    # Widen the candidates to their hull until they are invariant.  One that still grows
    # after WIDENINGS widenings (a counter: n + 1 from any interval) is not provably bounded:
    # it is recorded, and the others are tried again without it (it left them unproven all).
    widened = dict.fromkeys(candidate, 0)
    for _ in range((WIDENINGS + 1) * (len(candidate) + 1) + 1):  # a widening or a drop a round
        if not candidate:
            break
        out = intervals()
        grown = False
        for j, n in enumerate(names["z"]):
            if n not in candidate:
                continue
            lo, hi = out[(1, j)]
            c_lo, c_hi = candidate[n]
            if not (math.isfinite(lo) and math.isfinite(hi)) or max(-lo, hi) > 2.0**20:
                del candidate[n]  # not provably bounded: recorded
                grown = True
            elif lo < c_lo or hi > c_hi:
                if widened[n] >= WIDENINGS:  # still growing: not provably bounded
                    del candidate[n]
                else:
                    candidate[n] = (min(lo, c_lo), max(hi, c_hi))
                    widened[n] += 1
                grown = True
        if not grown:
            for n, r in candidate.items():
                basis[n], held[n] = "proven", r
            break
    out = intervals()
    for j, n in enumerate(system.inputs):
        lo, hi = out[(0, j)]
        limit, largest = system.limit_param(n), 2.0**20
        if basis.get(limit) == "declared":  # clamped to +-its limit, whose range is declared
            bound = max(-held[limit][0], held[limit][1])  # (within +-1e9: check_range_bounds)
            lo, hi, largest = max(lo, -bound), min(hi, bound), max(largest, bound)
        if math.isfinite(lo) and math.isfinite(hi) and max(-lo, hi) <= largest:
            basis[n], held[n] = "proven", (lo, hi)
    return basis, held


RECORDINGS: Path | None = None  # where the recordings are kept; None: $JETGEN_BUILD/ranges


def _file_digest(path: Path) -> str:
    data = path.read_bytes()
    return hashlib.sha256(f"{path.name}\0{len(data)}\0".encode() + data).hexdigest()


@functools.cache
def _code_digest() -> str:
    """jetgen's own modules, once a process."""
    files = sorted(Path(__file__).resolve().parents[1].rglob("*.py"))
    return hashlib.sha256("".join(_file_digest(f) for f in files).encode()).hexdigest()


def _source_digest(run) -> str | None:
    """A digest of all the code a recording depends on: jetgen's modules and the file of the
    system's class.  None (nothing cached) for a system registered at run time, which a
    test may change in place, or where that file cannot be read."""
    from .. import systems

    try:
        where = systems.origin(run.system.name)
    except KeyError:
        return None
    if where != "jetgen" and not where.endswith(".py"):
        return None
    try:
        h = hashlib.sha256(_code_digest().encode())
        system_file = Path(inspect.getsourcefile(type(run.system)) or "")
        h.update(_file_digest(system_file).encode())  # read each time: its user edits it
    except (OSError, TypeError):
        return None
    import scipy

    values = sorted((k, repr(v)) for k, v in run.values.items())
    plant = (type(run.plant).__module__, type(run.plant).__qualname__)  # its values: in values
    h.update(repr((run.system.name, run.controller.name, sorted(run.options.items()),
                   run.scenario.name, values, plant, ca.__version__, np.__version__,
                   scipy.__version__, sys.version)).encode())  # fmt: skip
    return h.hexdigest()[:24]


def _recorded(run, record):
    """The inputs ``record()`` records along a scenario's closed loop, kept in RECORDINGS
    ($JETGEN_BUILD/ranges) by a digest of everything they depend on: make generate, the
    regeneration test and every test that describes a fixed controller simulate each loop
    once."""
    key = _source_digest(run)
    path = (RECORDINGS or build_directory("ranges")) / f"{key}.npz" if key else None
    if path is not None and path.exists():
        try:
            # the file opened here: np.load leaves its own open where it raises
            with open(path, "rb") as f, np.load(f) as data:
                return data["X"], data["R"], data["Z"]
        except Exception:  # noqa: BLE001 - truncated, empty or foreign: recorded again
            pass
    X, R, Z = record()
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz")
            with os.fdopen(fd, "wb") as f:
                np.savez(f, X=X, R=R, Z=Z)
            os.replace(tmp, path)
        except OSError:
            pass  # a read-only build directory: nothing cached
    return X, R, Z


def fixed_body(system, ctrl, fun: ca.Function, c_inputs, c_outputs, prefix: str,
               policy: str = "ranges", overrides=None):  # fmt: skip
    """Formats and integer statements of a controller step.

    ``ranges``: the inputs recorded along every scenario the controller is meant for
    (its sampled closed loops) are run through the algorithm; ``uniform``: Q16.16.
    Returns (body, field formats, report rows, policy description).
    """
    from ..flatsys import controller_scenarios
    from ..sim import prepare, principal_angle, record_inputs

    names = {
        "x": list(system.states), "ref": list(ctrl.reference_names),
        "z": list(ctrl.state_names), "p": list(ctrl.param_names),
    }  # fmt: skip
    if policy == "ranges":
        check_range_bounds(system, ctrl, names, overrides or {})
    columns = {"x": [], "ref": [], "z": [], "p": []}
    scenarios = [sc.name for sc in controller_scenarios(system, ctrl.name)]
    if not scenarios:
        raise JetgenError(f"{system.name}/{ctrl.name}: no scenario to record ranges on")
    for name in scenarios:
        run = prepare(system, ctrl.name, name, ctrl.options)
        X, R, Z = _recorded(run, lambda run=run: record_inputs(run, samples=10**9))
        columns["x"].append(X)
        columns["ref"].append(R)
        columns["z"].append(Z)
        columns["p"].append(np.tile(ctrl.parameter_vector(run.values), (X.shape[0], 1)))
    data = {k: np.vstack(v).T for k, v in columns.items()}  # one column per sample
    # A field the law reads modulo 2 pi is a binary angle, which the step reads in [-pi, pi):
    # the step's values are recorded as the C computes them (a shaft on a spring reads its
    # angle whole and its winding reference modulo 2 pi: their difference, recorded from the
    # reference read whole, was the tracking error, and saturated in the C).
    for key in ("x", "ref"):
        for i, n in enumerate(names[key]):
            if n in ctrl.wraps:
                data[key][i] = [principal_angle(v) for v in data[key][i]]
    args = [data["x"], data["ref"], data["z"], data["p"]]
    u, z_next, _ = (np.asarray(v) for v in fun(*args))

    def magnitude(rows: np.ndarray, i: int) -> float:
        values = rows[i][np.isfinite(rows[i])] if rows.size else np.zeros(0)
        return float(np.max(np.abs(values))) if values.size else 0.0

    mags: dict[str, float] = {}
    for key in ("x", "ref", "p"):
        for i, n in enumerate(names[key]):
            mags[n] = magnitude(data[key], i)
    for i, n in enumerate(names["z"]):
        mags[n] = max(magnitude(data["z"], i), magnitude(z_next, i))
    for i, n in enumerate(system.inputs):
        mags[n] = magnitude(u, i)
    for option in system.options:
        if option.runtime and option.name in mags:  # every choice must be representable
            mags[option.name] = max(mags[option.name], len(option.choices) - 1.0)
    for n in ctrl.state_names:
        mags[f"{n}_0"] = mags[n]
    narrow: set[str] = set()
    params = {n: data["p"][i] for i, n in enumerate(names["p"])}  # each one's analysed values
    # The field whose format a field shares: a state's initial value, its state's.
    owner = {n: n[:-2] if n.endswith("_0") and n[:-2] in ctrl.state_names else n for n in mags}
    basis: dict[str, str] = {}
    held: dict[str, tuple[float, float]] = {}
    if policy == "uniform":
        fracs = {n: 16 for n in mags}
        description = "uniform Q16.16"
    elif policy == "ranges":
        basis, held = field_bases(system, ctrl, fun, names, mags, overrides or {})
        fracs = {}
        for n, m in mags.items():
            kind = basis.get(owner[n], "recorded")
            if kind == "wraps":
                fracs[n] = TURNS
                continue
            if kind == "integer":
                fracs[n] = 0
                continue
            if kind in ("declared", "proven"):
                bound = max(abs(held[owner[n]][0]), abs(held[owner[n]][1]))
                sized = functools.partial(frac_for_bound, bound)
            else:
                sized = functools.partial(frac_for, m)
            fracs[n] = sized(finest=MAX_FRAC)
            if n in params and coarsest(params[n], fracs[n]):  # a small value, held finer
                fracs[n] = _not_turns(sized(finest=PARAM_FRAC))
        # A parameter is an int16_t field where every analysed value is exact in 16 bits (the
        # thesis's gains are integers): its products then take two MULS instead of four.
        for i, n in enumerate(names["p"]):
            if basis.get(n) == "declared":
                continue
            f16 = frac_for(mags[n], 16)
            if exact_in(data["p"][i], f16):
                fracs[n] = f16
                narrow.add(n)
        declared = sorted(n for n, b in basis.items() if b == "declared")
        description = ("field formats from the declared ranges of "
                       f"{', '.join(declared) or 'no field'}, binary angles, whole turns and "
                       "intervals proven from them; the rest from the ranges seen on "
                       f"{', '.join(scenarios)} (headroom x{HEADROOM:g})")  # fmt: skip
    else:
        raise JetgenError(f"unknown fixed-point policy {policy!r}; valid: ranges, uniform")
    input_fracs = [[fracs[n] for n in names[k]] for k in ("x", "ref", "z", "p")]
    output_fracs = [[fracs[n] for n in system.inputs], [fracs[n] for n in names["z"]], [0]]
    if policy == "uniform":
        instr = [16] * fun.n_instructions()
        body = emit_fixed(fun, instr, prefix, c_inputs, c_outputs, output_fracs, input_fracs)
    else:
        widths = [[16 if n in narrow else 32 for n in names[k]] for k in ("x", "ref", "z", "p")]
        integers = {(2, j) for j, n in enumerate(names["z"]) if n in ctrl.integer_states}
        largest, least = observed_ranges(fun, args)
        emitter = ProvenEmitter(fun, prefix, largest, input_fracs, output_fracs, widths,
                                integers, least)  # fmt: skip
        body = emitter.emit(c_inputs, c_outputs)
    report = []
    fine = {j: n for j, n in enumerate(names["p"]) if MAX_FRAC <= fracs[n] != TURNS}
    computed = computed_coarsely(body.emitter, fine) if fine and policy == "ranges" else {}
    for n, f in fracs.items():
        kind = basis.get(owner[n], "values" if n in names["p"] else "recorded")
        seen = mags.get(n, 0.0)
        thin = None
        if n not in params and owner[n] == n and kind not in ("integer", "wraps") \
                and policy == "ranges" and ROUND_OFF <= seen and seen * 2.0**f * COARSE < 1:
            thin = significant_bits(seen * 2.0**f)  # fmt: skip
        report.append(FieldRange(n, f, 16 if n in narrow else 32, seen, kind, held.get(owner[n]),
                                 coarsest(params[n], f) if n in params else None,
                                 computed.get(n), thin))  # fmt: skip
    return body, fracs, report, description, narrow


def significant_bits(units: float) -> int:
    """The bits a value of ``units`` units of its format keeps (0 below one unit)."""
    return math.floor(math.log2(units)) + 1 if units >= 1 else 0


def _not_turns(f: int) -> int:
    """A format finer than Q30, as a parameter takes: TURNS (32) names binary angles, so a
    field that would be Q-1.32 is Q0.31."""
    return 31 if f == TURNS else f


def computed_coarsely(emitter, fine: Mapping[int, str]) -> dict[str, tuple[float, int]]:
    """For each parameter held finer than Q30 (``fine``: its index in the step's parameters),
    the value computed from it that its format holds coarsest, (largest |value| seen, its
    format), where that is fewer than 1 / COARSE units: the step's values are sized from the
    scenarios at Q30 at most, so a product as small as the parameter (a sqrt(h) of 3e-8)
    keeps what the parameter's own field kept in Q30."""
    nodes, origin = emitter.graph.nodes, {}
    worst: dict[str, tuple[float, int]] = {}
    for i in emitter.graph.order():
        node = nodes[i]
        if node.op == ca.OP_INPUT:
            here = {fine[node.where[1]]} if node.where[0] == PARAMS and node.where[1] in fine \
                else set()  # fmt: skip
        else:
            here = set().union(*(origin.get(a, set()) for a in node.args))
        origin[i] = here
        f = emitter.f.get(i)
        if not here or node.op in BOOLEAN or node.op in (ca.OP_INPUT, ca.OP_CONST) \
                or f is None or f == TURNS or i in emitter.integer:  # fmt: skip
            continue
        if node.k < 0:  # a node the emitter made (a vectoring): no observed range of its own
            continue
        seen = float(emitter.observed[node.k])
        if NOISE_FLOOR <= seen and seen * 2.0**f * COARSE < 1:
            for n in here:
                if n not in worst or seen * 2.0**f < worst[n][0] * 2.0 ** worst[n][1]:
                    worst[n] = (seen, f)
    return worst


COARSE = 1e-3  # a parameter value its field rounds by more than this (relative) is named


def coarsest(values: np.ndarray, f: int) -> tuple[float, float] | None:
    """The value its field of format f rounds worst, relative to itself, and by how much,
    where that is more than COARSE: a small quantity in SI units (a magnet constant of
    1e-8 N m^2/A^2 keeps 4 significant bits in Q30), which the fixed C would take for
    another.  Binary angles and zero are exact enough."""
    if f == TURNS:
        return None
    worst = None
    for v in np.unique(np.asarray(values, float)):
        if v == 0 or not math.isfinite(v):
            continue
        off = abs(quantize(v, f) / 2.0**f - v) / abs(v)
        if off > COARSE and (worst is None or off > worst[1]):
            worst = (float(v), off)
    return worst


# -- formats from proven ranges: 32-bit code -------------------------------------------------
LIMIT = 2**31 - 1
# A variable, a field or a literal: what a shift into a finer format may multiply in place
_SIMPLE = re.compile(r"\(*(?:[A-Za-z_]\w*(?:\[\d+\])?(?:->\w+)*|-?\d+)\)*")
SLACK = 8  # integer units kept free above a proven bound: the rounding of the node itself
DIV_BITS = 18  # quotient bits of a division (its format keeps this many, not 31)
RECIP_BITS = 26  # bits of a reciprocal that several divisions share
WIDENINGS = 11  # widenings of a memory's interval before it counts as not bounded
SHARED_DIVISIONS = 3  # divisions of one divisor (under one guard) that share its reciprocal
DISCONTINUOUS = BOOLEAN | {ca.OP_FLOOR, ca.OP_SIGN}  # users that read a value's exact side
SQRT_BITS = 20  # result bits a square root aims for (16 + k iterations)
ATAN2_ERROR = 1e-4  # CORDIC error bound, rad: widens atan2's interval
MAGNITUDE_RELATIVE = 2e-6  # the CORDIC magnitude's relative error (and 4 units of its format)
PARAMS = 3  # the step Function's input of parameters
EXPENSIVE = {ca.OP_MUL, ca.OP_SQ, ca.OP_DIV, ca.OP_INV, ca.OP_SQRT, ca.OP_SIN, ca.OP_COS, POLAR}
CONST_BITS = 20  # a constant factor folded into one MULS keeps at least this many bits
SHORT_ERROR = 2.0**-19  # a constant factor may be rounded to 16 bits within this (relative)
ATAN2_BOUND = math.ceil((math.pi + ATAN2_ERROR) * 2**29)  # |atan2r| in its Q29


def _domain(helper: str, s: int, lo: int, hi: int) -> int:
    """The shift ``s`` of a library helper call, refused outside the helper's documented
    domain: a call outside it is undefined behaviour in C (a shift by 32 or more, or the
    negation of INT32_MIN), so it must never be emitted."""
    if not lo <= s <= hi:
        raise JetgenError(f"fixed point: internal error, {helper} called with s = {s} "
                          f"outside its domain {lo}..{hi}")  # fmt: skip
    return s


def frac_for_bound(magnitude: float, bits: int = 31, finest: int = MAX_FRAC) -> int:
    """The largest f <= finest with magnitude * 2^f + SLACK < 2^bits (at least 0)."""
    if magnitude <= 0:
        return finest
    f = finest
    while f > 0 and magnitude * 2.0**f + SLACK > 2.0**bits - 1:
        f -= 1
    return f


class ProvenEmitter:
    """Integer statements on formats chosen from interval bounds (``fixir``).

    A value's format is the finer of its observed range's (with headroom) and its
    proven range's, or the proven range's where that loses no precision its arguments
    have (``_no_finer_than_arguments``); sums, products and shifts proven to fit are
    plain 32-bit code, the others saturate with a counted check.  The inputs are
    bounded by their fields' formats.
    """

    def __init__(self, fun: ca.Function, p: str, observed: np.ndarray,
                 input_fracs: Sequence[Sequence[int]], output_fracs: Sequence[Sequence[int]],
                 widths: Sequence[Sequence[int]] | None = None,
                 integers: set[tuple[int, int]] = frozenset(),
                 least: np.ndarray | None = None):  # fmt: skip
        from . import fixir

        self.widths = widths or [[32] * len(row) for row in input_fracs]
        self.angles = {(i, j) for i, row in enumerate(input_fracs)
                       for j, f in enumerate(row) if f == TURNS}  # fmt: skip
        self.p, self.ctx = p, "&ctx"
        self.observed = observed
        self.input_fracs, self.output_fracs = input_fracs, output_fracs
        self.graph = fixir.from_function(fun)
        for i in self.graph.live():
            node = self.graph.nodes[i]
            if node.op == ca.OP_CONST and not math.isfinite(node.value):
                raise JetgenError(f"{fun.name()}: a constant is {node.value} (a division by "
                                  "zero in the model?): it has no fixed-point form")  # fmt: skip
        fixir.assign_guards(self.graph)
        self.reciprocals: set[int] = set()
        if least is not None:
            self._share_reciprocals(least)
        self.integer = fixir.integer_valued(self.graph, integers)
        self.of_angles = self._of_angles()
        self.f: dict[int, int] = {}
        self.ops: dict[str, int] = {}
        self.saturating: set[int] = set()  # nodes whose proven range exceeds their format
        self.cap: dict[int, int] = {}
        fixir.assign_intervals(self.graph, self._input_range, self._unbounded, self._settle)
        # A value every user reads in a coarser format is computed in that format (one
        # rounding instead of two, and a cheaper product); then the analysis runs again.
        cap = self._demand()
        if cap:
            self.cap, self.f, self.saturating = cap, {}, set()
            fixir.assign_intervals(self.graph, self._input_range, self._unbounded, self._settle)

    def _of_angles(self) -> set[int]:
        """The nodes computed from angles alone (binary-angle fields, arctangents) and
        constants: their values are sized by interval arithmetic, not by the scenarios.  An
        angle minus another (a shaft's and its winding reference's; a measured heading and
        the atan2 it tracks) is the tracking error on a recording where both pass pi in one
        sample, and 2 pi off it where one passes first: sized by the recording, it saturated
        there instead of wrapping."""
        from . import fixir

        # an arctangent is in [-pi, pi] whatever its arguments (not POLAR, the vectoring whose
        # MAGNITUDE is no angle)
        return fixir.computed_from(self.graph, lambda n: n.op in (ca.OP_ATAN2, ANGLE) or (
            n.op == ca.OP_INPUT and n.where in self.angles))

    def _share_reciprocals(self, least: np.ndarray) -> None:
        """Divisions by one divisor, SHARED_DIVISIONS or more under one guard, become products
        with its reciprocal, computed once to RECIP_BITS bits: on the Cortex-M0 a quotient
        loop of DIV_BITS bits costs about 130 instructions, a 32x32 product 30 to 45.  So
        does a single division by a divisor of the parameters alone that the step divides by
        on every path: init computes that reciprocal.  A division is left alone
        - where the reciprocal's format would cost its quotient bits: where |a| / |d| on the
          recording reaches beyond 2^(RECIP_BITS - DIV_BITS) times the largest |a / d|
          (``least``: each instruction's least nonzero |value| recorded);
        - where a floor, a comparison or a condition reads it: the product is within its
          error of the quotient but not exactly rounded, and a whole quotient one unit low
          turns a floor or a comparison.
        A reciprocal of the parameters alone is computed by init where the step computes it
        on every path (see ``hoisted``)."""
        from . import fixir

        nodes = self.graph.nodes
        room = 2.0 ** (RECIP_BITS - DIV_BITS)

        def read_as_condition(u: int) -> bool:
            return any(nodes[w].op in DISCONTINUOUS or (
                nodes[w].op in (SELECT, ca.OP_IF_ELSE_ZERO) and nodes[w].args[0] == u)
                for w in nodes[u].users)  # fmt: skip

        by_guard: dict[int, dict] = {}
        for u in sorted(self.graph.live()):
            n = nodes[u]
            if n.op != ca.OP_DIV or n.args[0] == n.args[1]:
                continue
            a, d = (nodes[j] for j in n.args)
            if min(a.k, d.k, n.k) < 0 or least[d.k] <= 0 or self.observed[n.k] <= 0:
                continue
            if self.observed[a.k] / least[d.k] > room * self.observed[n.k]:
                continue
            if read_as_condition(u):
                continue
            by_guard.setdefault(n.args[1], {}).setdefault(n.guard, []).append(u)
        # A divisor of the parameters alone that the step divides by on every path: init
        # computes its reciprocal (see ``hoisted``), and one division of the step's is enough
        # to share it (a quotient of the parameters alone is init's already).
        invariant = self.invariant()
        divisions = {}
        for d, groups in sorted(by_guard.items()):
            by_init = d in invariant and any(u not in invariant for u in groups.get(ALWAYS, []))
            users = sorted(u for same in groups.values() for u in same
                           if len(same) >= SHARED_DIVISIONS or (by_init and u not in invariant))
            if users:
                divisions[d] = users
        if not divisions:
            return
        # each reciprocal's observed range, appended to the instructions'
        recorded = {d: len(self.observed) + j for j, d in enumerate(divisions)}
        self.observed = np.append(self.observed, [1.0 / least[nodes[d].k] for d in divisions])
        self.graph, self.reciprocals = fixir.share_reciprocals(self.graph, divisions, recorded)
        fixir.assign_guards(self.graph)

    # -- formats -----------------------------------------------------------------------------
    def _input_range(self, node) -> tuple[float, float]:
        i, j = node.where
        if (i, j) in self.angles:  # read into radians, [-pi, pi)
            return -math.pi, math.pi
        capacity = 2.0 ** (self.widths[i][j] - 1 - self.input_fracs[i][j])  # INT32_MIN too
        return -capacity, capacity

    def _unbounded(self, node) -> tuple[float, float]:
        m = self.observed[node.k] * HEADROOM
        m = m if m >= NOISE_FLOOR else 1.0  # seen only as 0 (or round-off): unit range
        return -m, m

    def _settle(self, i: int, node) -> None:
        """The format of node i: the finer of the observed range's (with headroom) and the
        proven range's, or the proven range's where that costs no precision the arguments
        have.  Where the proven range exceeds the format, the node saturates."""
        if node.op == ca.OP_INPUT:
            f = self.input_fracs[node.where[0]][node.where[1]]
            self.f[i] = RADIANS if f == TURNS else f
            return
        if node.op in BOOLEAN or node.op == ca.OP_FLOOR:
            self.f[i] = 0  # exactly 0 or 1; a floor is an integer
            return
        if node.op == POLAR:  # its value is the angle in Q29; the magnitude is beside it
            self.f[i] = 29
            node.lo, node.hi = -ATAN2_BOUND / 2.0**29, ATAN2_BOUND / 2.0**29
            return
        m = node.magnitude
        if node.op == ANGLE:
            m += ATAN2_ERROR
        if node.op == MAGNITUDE:  # the vectoring's own error (fixlib: 4 units, 2e-6 relative)
            m += self.magnitude_error(m, self.polar_format(self.graph.nodes[node.args[0]].args))
            node.hi = m
        bits = {ca.OP_DIV: DIV_BITS, ca.OP_INV: DIV_BITS, ca.OP_SQRT: SQRT_BITS}.get(node.op, 31)
        if i in self.reciprocals:
            bits = RECIP_BITS
        while bits < 31 and self.observed[node.k] * HEADROOM > 2.0**bits - 1 - SLACK:
            bits += 1  # a quotient seen beyond 2^bits / HEADROOM keeps its integer bits (Q0)
        proven = frac_for_bound(m, bits)
        if node.op == ca.OP_CONST or i in self.of_angles:
            f = proven
        else:
            seen = max(self.observed[node.k], self.least_nonzero(i))
            # A value seen only below one unit of the finest format (0, or double round-off:
            # a term the scenarios never excite) has no magnitude to size it from; in integer
            # code it is the round-off of its operands, which the finest format would flag as
            # saturation.  Its proven range sizes it.
            f = proven if seen < NOISE_FLOOR else max(
                proven, min(frac_for(seen), frac_for_bound(seen * HEADROOM, bits)))
        if node.op == ca.OP_SQRT:
            # The digit-by-digit root computes at most 12 bits beyond its argument's half
            # format (root: 2 fo - fa <= 25): a finer format, as a root seen only at 0
            # would get, is not one it can deliver.
            f = min(f, (self.f[node.args[0]] + 25) // 2)
        if i in self.integer and proven < f:
            # An integer is exact in any format: where its proven range exceeds the one seen, it
            # is held in the proven one (a turn counter in Q0) instead of saturating early.
            f = proven
        f = min(f, self.cap.get(i, f))
        err = self._own_rounding(node, f)
        capacity = (2.0**bits - 1 - SLACK) / 2.0**f
        if (m + err) > capacity and i not in self.cap and self._no_finer_than_arguments(
                i, node, proven):
            held, room = self._own_rounding(node, proven), (2.0**bits - 1 - SLACK) / 2.0**proven
            if m + held <= room:  # held in its proven format instead of saturating into the seen
                f, err, capacity = proven, held, room
        if (m + err) > capacity:
            # saturated values reach the limit itself; a saturating sum may be INT32_MIN
            top = 2.0**bits if node.op in (ca.OP_ADD, ca.OP_SUB) else 2.0**bits - 1
            capacity = top / 2.0**f
            self.saturating.add(i)
            lo, hi = max(node.lo - err, -capacity), min(node.hi + err, capacity)
        else:
            lo, hi = node.lo - err, node.hi + err
        self.f[i] = f
        node.lo, node.hi = lo, hi

    WIDENED = {ca.OP_MUL, ca.OP_SQ, ca.OP_ADD, ca.OP_SUB, ca.OP_NEG, ca.OP_TWICE, ca.OP_FMIN,
               ca.OP_FMAX}  # nodes that may be held in their proven format

    def _no_finer_than_arguments(self, i: int, node, proven: int) -> bool:
        """Whether node i, whose proven range exceeds its observed format, may be held in the
        proven format instead (no saturation check): where that format rounds it no coarser
        than its least precise argument already is, so that the check would buy no
        precision.  Constants, whole numbers and parameters are exact and do not count.  A
        sum compares formats (absolute units); a product significant bits, on the observed
        magnitudes (|a b| 2^f against |a| 2^fa).  Measured on the M0: the overhead crane's
        steps take 8 % (jsc) and 6 % (dfl) fewer instructions, SpiderCrane's 10 % and 6 %,
        every deviation within a few percent of what it was; the robot's steps do not
        change.  Counting a parameter as inexact (a gain times a tracking error held in
        the proven format) would save the robot's jsc 9-23 instructions and its dfl 120,
        and turns the jsc's heading by pi near the origin on Table 4.1."""
        nodes = self.graph.nodes
        if node.op not in self.WIDENED:
            return False
        inexact = [j for j in node.args if nodes[j].op != ca.OP_CONST and j not in self.integer
                   and not (nodes[j].op == ca.OP_INPUT and nodes[j].where[0] == PARAMS)]
        if not inexact:
            return False
        if node.op in (ca.OP_MUL, ca.OP_SQ):
            def bits(j: int, f: int) -> float:
                return math.log2(max(self.observed[nodes[j].k], 1e-300)) + f

            mine, theirs = bits(i, proven), [bits(j, self.f[j]) for j in inexact]
        else:
            mine, theirs = proven, [self.f[j] for j in inexact]
        return mine >= min(theirs)

    def _own_rounding(self, node, f: int) -> float:
        """A node's own rounding in format f, in real units (4 units; a sum's, min and max's
        in the common format W its operands are rounded to first, where that is coarser)."""
        if node.op in (ca.OP_ADD, ca.OP_SUB, ca.OP_FMIN, ca.OP_FMAX):
            f = min(f, self.width(*node.args)[0])
        return 4.0 / 2.0**f

    def least_nonzero(self, i: int) -> float:
        """The least |value| node i takes when it is not 0, where that is known: 1 for an
        integer whose proven range reaches it, |c| for an integer times a constant c.  A
        format sized from runs where the value stayed 0 must still hold it."""
        node = self.graph.nodes[i]
        if i in self.integer and node.magnitude >= 1:
            return 1.0
        if node.op == ca.OP_MUL:
            consts = [self.graph.nodes[j] for j in node.args
                      if self.graph.nodes[j].op == ca.OP_CONST]  # fmt: skip
            others = [j for j in node.args if self.graph.nodes[j].op != ca.OP_CONST]
            if len(consts) == 1 and len(others) == 1 and others[0] in self.integer \
                    and self.graph.nodes[others[0]].magnitude >= 1:
                return abs(consts[0].value)
        return 0.0

    ALIGNED = {ca.OP_ADD, ca.OP_SUB, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_FMIN,
               ca.OP_FMAX}  # users that read their arguments in a common format W
    COARSENED = {ca.OP_MUL, ca.OP_SQ, ca.OP_ADD, ca.OP_SUB, ca.OP_NEG, ca.OP_TWICE, SELECT,
                 ca.OP_IF_ELSE_ZERO}  # nodes computed in any format they are asked for

    def _demand(self) -> dict[int, int]:
        """For each node, the finest format its users read it in, where that is coarser than
        its own."""
        nodes, outputs = self.graph.nodes, {}
        for (k, j), i in self.graph.outputs:
            outputs[i] = max(outputs.get(i, 0), self.output_fracs[k][j])
        cap = {}
        for i in self.graph.live():
            node = nodes[i]
            if node.op not in self.COARSENED:
                continue
            wanted = [outputs[i]] if i in outputs else []
            for u in node.users:
                user = nodes[u]
                if user.op in self.ALIGNED:
                    wanted.append(self.width(*user.args)[0])
                elif user.op in (SELECT, ca.OP_IF_ELSE_ZERO) and user.args[0] != i:
                    wanted.append(self.f[u])
                else:
                    wanted.append(self.f[i])
            need = max(wanted, default=self.f[i])
            if 0 <= need < self.f[i]:
                cap[i] = need
        return cap

    def bound(self, i: int) -> int:
        """The proven largest |q| of node i."""
        return self.bound_in(i, self.f[i])

    def may_be_int32_min(self, i: int) -> bool:
        """Whether node i's integer may be INT32_MIN, which has no negation: an input field
        may hold it, and a min, max or select passes it on with a bound that reads
        INT32_MAX."""
        return self.bound(i) >= LIMIT

    def bound_in(self, i: int, f: int) -> int:
        """The proven largest |q| of node i's value in format f."""
        return math.ceil(self.graph.nodes[i].magnitude * 2.0**f)

    # -- conversions ---------------------------------------------------------------------
    def conv(self, expr: str, f_from: int, f_to: int, bound: int) -> str:
        """expr (|value| <= bound, format f_from) in format f_to, rounded; proven to fit."""
        if f_from == f_to:
            return expr
        if f_from > f_to:
            n = f_from - f_to
            if n >= 32:
                return "0"
            if bound + 2 ** (n - 1) <= LIMIT:
                return f"((({expr}) + {2 ** (n - 1)}) >> {n})"
            return f"{self.p}_rnd({expr}, {_domain('rnd', n, 1, 31)})"
        n = f_to - f_from
        if bound * 2**n > LIMIT:  # the proven range exceeds the format: saturate
            return self.shl_sat(expr, n)
        if _SIMPLE.fullmatch(expr) or n > 30:
            return f"(({expr}) * {2**n})"
        # a computed value: through the helper, where a compiler cannot distribute the factor
        # into the expression (see {p}_shl)
        return f"{self.p}_shl({expr}, {n})"

    def shl_sat(self, expr: str, n: int) -> str:
        """expr 2^n, saturated: the helper shifts by 0..30, so a longer shift (a magnitude in
        a format below 0 read into a fine one) is two of them."""
        if n > 30:
            expr, n = self.shl_sat(expr, 30), n - 30
        return f"{self.p}_shl_sat({expr}, {_domain('shl_sat', n, 0, 30)}, {self.ctx})"

    def width(self, i: int, j: int) -> tuple[int, int]:
        """The highest format W <= both arguments' in which each of them fits, and the bound
        of their sum there (it may exceed int32: the sum then saturates)."""
        fa, fb = self.f[i], self.f[j]
        ba, bb = self.bound(i), self.bound(j)
        W = max(fa, fb)
        while True:  # an operand left in its own format is an int32 (INT32_MIN included)
            sa = ba * 2.0 ** (W - fa) + (1 if W < fa else 0)
            sb = bb * 2.0 ** (W - fb) + (1 if W < fb else 0)
            if (W <= fa or sa <= LIMIT) and (W <= fb or sb <= LIMIT):
                return W, math.ceil(sa + sb)
            W -= 1

    def fits_in(self, args, f: int) -> bool:
        """Whether the operands, rounded to format f, and their sum or difference fit."""
        return sum(self.bound_in(j, f) + 1 for j in args) <= LIMIT

    def aligned(self, i: int, j: int) -> tuple[str, str, int, int]:
        """Two arguments in their common format W: (a, b, W, bound of a +- b)."""
        W, b = self.width(i, j)
        x = self.conv(self.var(i), self.f[i], W, self.bound(i))
        y = self.conv(self.var(j), self.f[j], W, self.bound(j))
        return x, y, W, b

    def var(self, i: int) -> str:
        node = self.graph.nodes[i]
        if node.op == ca.OP_CONST:  # constants are literals, not variables
            q = _q(node.value, self.f[i])
            return f"({q})" if q.startswith("-") else q
        return f"v{i}"

    # -- statements ----------------------------------------------------------------------
    def expression(self, i: int) -> str:
        node = self.graph.nodes[i]
        op, args, fo, p = node.op, node.args, self.f[i], self.p
        name = PRIVATE_NAMES.get(op) or op_name(op)
        if op not in (ca.OP_INPUT, ca.OP_CONST):
            self.ops[name] = self.ops.get(name, 0) + 1
        if op == ca.OP_INPUT:
            k, j = node.where
            if (k, j) in self.angles:
                return f"{p}_radians({self.inputs[k][j]})"
            return self.inputs[k][j]
        if op == ca.OP_CONST:
            return _q(node.value, fo)
        if op == ca.OP_REMAINDER:
            return self.principal(node, fo)
        a = [self.var(j) for j in args]
        fa = [self.f[j] for j in args]
        ba = [self.bound(j) for j in args]
        if op in (ca.OP_ADD, ca.OP_SUB):
            x, y, W, b = self.aligned(args[0], args[1])
            if b > LIMIT and fo < W and self.fits_in(args, fo):
                # The result's coarser format holds the sum: the operands are rounded to it
                # first, and the sum needs no check (nor can it saturate where its own
                # format would not).
                x, y = (self.conv(self.var(j), self.f[j], fo, self.bound(j)) for j in args)
                return f"{x} {'+' if op == ca.OP_ADD else '-'} {y}"
            if b > LIMIT:  # 32-bit saturating sum
                name = "adds" if op == ca.OP_ADD else "subs"
                return self.conv(f"{p}_{name}({x}, {y}, {self.ctx})", W, fo, 2**31)
            sign = "+" if op == ca.OP_ADD else "-"
            return self.conv(f"{x} {sign} {y}", W, fo, b)
        if op == ca.OP_NEG:
            if self.may_be_int32_min(args[0]):
                return self.conv(f"({a[0]} == INT32_MIN ? INT32_MAX : -{a[0]})", fa[0], fo, LIMIT)
            return self.conv(f"-{a[0]}", fa[0], fo, ba[0])
        if op == ca.OP_TWICE:  # 2 q 2^-f is q in format f - 1
            return self.conv(a[0], fa[0] - 1, fo, ba[0]) if fa[0] >= 1 else \
                self.conv(f"{a[0]} * 2", fa[0], fo, 2 * ba[0])
        if op in (ca.OP_MUL, ca.OP_SQ):
            j0, j1 = (args[0], args[0]) if op == ca.OP_SQ else args
            return self.product(j0, j1, fo)
        if op in (ca.OP_DIV, ca.OP_INV):
            return self.quotient(node, i, fo)
        if op in (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE):
            rel = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}[op]
            versus = self.against_constant(args, rel)
            if versus:
                return versus
            x, y, _, _ = self.aligned(args[0], args[1])
            return f"{x} {rel} {y}"
        if op in (ca.OP_FMIN, ca.OP_FMAX):
            x, y, W, b = self.aligned(args[0], args[1])
            pick = "<" if op == ca.OP_FMIN else ">"
            expr = f"(({x}) {pick} ({y}) ? ({x}) : ({y}))"
            return self.conv(expr, W, fo, min(b, self.bound_in(i, W)))
        if op == ca.OP_NOT:
            return f"{a[0]} == 0"
        if op == ca.OP_AND:
            return f"{a[0]} != 0 && {a[1]} != 0"
        if op == ca.OP_OR:
            return f"{a[0]} != 0 || {a[1]} != 0"
        if op == ca.OP_IF_ELSE_ZERO:
            return f"{a[0]} != 0 ? {self.conv(a[1], fa[1], fo, ba[1])} : 0"
        if op == SELECT:
            yes, no = (self.conv(a[k], fa[k], fo, ba[k]) for k in (1, 2))
            return f"{a[0]} != 0 ? {yes} : {no}"
        if op == ca.OP_FABS:
            if self.may_be_int32_min(args[0]):
                wide = f"({a[0]} == INT32_MIN ? INT32_MAX : ({a[0]} < 0 ? -{a[0]} : {a[0]}))"
                return self.conv(wide, fa[0], fo, LIMIT)
            return self.conv(f"({a[0]} < 0 ? -{a[0]} : {a[0]})", fa[0], fo, ba[0])
        if op == ca.OP_SIGN:
            one = 2**fo
            return f"{a[0]} > 0 ? {one} : ({a[0]} < 0 ? -{one} : 0)"
        if op == ca.OP_FLOOR:  # its format is 0: an arithmetic shift is the floor
            division = self.floor_division(i)
            if division:
                x, c, s, d = division
                return f"{p}_floordiv({self.var(x)}, {c}u, {s}, {d})"
            return f"({a[0]} >> {fa[0]})" if fa[0] > 0 else a[0]
        if op == ca.OP_SQRT:
            return self.root(args[0], fo)
        if op in (ca.OP_SIN, ca.OP_COS):
            if self.binary_angle(args[0]):
                k, j = self.graph.nodes[args[0]].where
                turns = f"(uint32_t){self.inputs[k][j]}"
            else:
                turns = f"{p}_turns({a[0]}, {fa[0]})"
            if op == ca.OP_COS:
                turns = f"{turns} + 0x40000000u"
            return self.conv(f"{p}_sin32({turns})", 30, fo, 2**30)
        if op == POLAR:  # atan2 alone is the same CORDIC without the magnitude's product
            y, x, _ = self.polar_arguments(args)
            if self.has_magnitude(i):
                return f"{p}_polar({y}, {x}, &{self.var(i)}m)"
            return f"{p}_atan2r({y}, {x})"
        if op == ANGLE:
            return self.conv(a[0], 29, fo, ATAN2_BOUND)
        if op == MAGNITUDE:  # half the magnitude, in the polar arguments' common format
            y, x = (self.graph.nodes[j] for j in self.graph.nodes[args[0]].args)
            g = self.polar_format(self.graph.nodes[args[0]].args)
            r = math.hypot(y.magnitude, x.magnitude) * (1 + MAGNITUDE_RELATIVE)
            bound = math.ceil(r * 2.0 ** (g - 1)) + 8
            return self.conv(f"{a[0]}m", g - 1, fo, bound)
        raise JetgenError(f"fixed point: {name} has no fixed-point spelling yet")

    def binary_angle(self, j: int) -> bool:
        """Whether node j is a field that holds a binary angle: a sine or cosine of it reads
        the field as it is, not through its radians and back (a 64-bit product on the M0)."""
        node = self.graph.nodes[j]
        return node.op == ca.OP_INPUT and node.where in self.angles

    def principal(self, node, fo: int) -> str:
        """remainder(x, 2 pi): x itself where its interval lies in [-pi, pi] (a binary angle
        read into radians does), else x through its binary angle, which wraps for free."""
        j, c = node.args
        if abs(self.graph.nodes[c].value - 2 * math.pi) > 1e-15:
            raise JetgenError("fixed point: remainder is spelled for angles (by 2 pi) only")
        x = self.graph.nodes[j]
        if -math.pi <= x.lo and x.hi <= math.pi:
            return self.conv(self.var(j), self.f[j], fo, self.bound(j))
        turns = f"(int32_t){self.p}_turns({self.var(j)}, {self.f[j]})"
        return self.conv(f"{self.p}_radians({turns})", RADIANS, fo, ATAN2_BOUND)

    def against_constant(self, args, rel: str) -> str | None:
        """A comparison with a constant that is exact in the other side's format, done in
        that format (no alignment of either side)."""
        nodes = self.graph.nodes
        for side, (j, k) in enumerate((args, args[::-1])):
            if nodes[k].op != ca.OP_CONST or nodes[j].op == ca.OP_CONST:
                continue
            q = nodes[k].value * 2.0 ** self.f[j]
            if q != round(q) or abs(q) > LIMIT:
                continue
            flipped = {"<": ">", "<=": ">="}.get(rel, rel) if side else rel
            return f"{self.var(j)} {flipped} {int(q) if q >= 0 else f'({int(q)})'}"
        return None

    def floor_division(self, i: int) -> tuple[int, int, int, int] | None:
        """floor(x c) for a constant c > 0 whose product feeds nothing else, as a division of
        x by D = round(2^fx / c): (x, 16-bit c, its shift s, D), where the bounds allow and D
        is within 2^-CONST_BITS of 2^fx / c (relative), as a folded constant factor is."""
        nodes = self.graph.nodes
        m = nodes[nodes[i].args[0]]
        if m.op != ca.OP_MUL or nodes[i].args[0] in self.graph.outputs_of or len(m.users) != 1:
            return None
        consts = [j for j in m.args if nodes[j].op == ca.OP_CONST]
        if len(consts) != 1 or nodes[consts[0]].value <= 0:
            return None
        c = nodes[consts[0]].value
        x = m.args[0] if m.args[1] == consts[0] else m.args[1]
        C, e = sixteen_bits(c)
        s, D, bx = self.f[x] + e, round(2.0 ** self.f[x] / c), self.bound(x)
        if D < 1 or abs(D - 2.0 ** self.f[x] / c) > D * 2.0**-CONST_BITS:
            return None  # D would not stand for 2^fx / c: floor(x c) is a product and a floor
        n_max = bx / D + 1
        if not 16 <= s <= 46 or n_max >= 2**15 or bx + D > LIMIT or (n_max + 1) * D > LIMIT:
            return None
        return x, C, s, D

    def magnitude_only(self, i: int) -> bool:
        """A vectoring whose angle nothing reads (a hypot without its atan2): the call is a
        statement for the magnitude it writes."""
        users = self.graph.nodes[i].users
        return self.graph.nodes[i].op == POLAR and all(
            self.graph.nodes[u].op == MAGNITUDE for u in users) and i not in self.graph.outputs_of

    def has_magnitude(self, i: int) -> bool:
        return any(self.graph.nodes[u].op == MAGNITUDE for u in self.graph.nodes[i].users)

    def polar_format(self, args) -> int:
        """The common format g in which a CORDIC vectoring reads y and x: never coarser than
        the coarser of theirs, and finer where both still fit."""
        jy, jx = args
        nodes = self.graph.nodes
        fits = min(frac_for_bound(nodes[jy].magnitude), frac_for_bound(nodes[jx].magnitude))
        return max(min(self.f[jy], self.f[jx]), fits)

    def magnitude_error(self, r: float, g: int) -> float:
        """The CORDIC magnitude's own error (fixlib: 4 units of its half-scale format g, and
        2e-6 relative), for a magnitude r read from arguments in format g."""
        return r * MAGNITUDE_RELATIVE + 8.0 * 2.0**-g

    def polar_arguments(self, args) -> tuple[str, str, int]:
        """y and x of a CORDIC vectoring in their common format g: never coarser than the
        coarser of theirs, and finer where both still fit, so that whole numbers (Q0) and a
        fraction beside them keep their bits."""
        (jy, jx), g = args, self.polar_format(args)
        y = self.conv(self.var(jy), self.f[jy], g, self.bound(jy))
        x = self.conv(self.var(jx), self.f[jx], g, self.bound(jx))
        if self.may_be_int32_min(jy) and self.f[jy] == g:  # both are negated: no INT32_MIN
            y = f"({y} == INT32_MIN ? -INT32_MAX : {y})"
        if self.may_be_int32_min(jx) and self.f[jx] == g:
            x = f"({x} == INT32_MIN ? -INT32_MAX : {x})"
        return y, x, g

    def product(self, i: int, j: int, fo: int) -> str:
        """round(a b) in format fo, by the cheapest form the bounds allow: one MULS where the
        integer product fits; two (mul16) where a factor has 16 bits (a 16-bit parameter,
        or a constant's 16 significant bits); else four (mulr, saturating if unproven)."""
        p, nodes = self.p, self.graph.nodes
        if nodes[i].op == ca.OP_CONST:
            i, j = j, i
        constant = nodes[j].op == ca.OP_CONST and nodes[i].op != ca.OP_CONST
        if constant:
            folded = self.constant_product(i, nodes[j].value, fo)
            if folded:
                return folded
        a, b = self.var(i), self.var(j)
        ba, bb = self.bound(i), self.bound(j)
        s = self.f[i] + self.f[j] - fo
        if ba * bb + (2 ** (s - 1) if s > 0 else 0) <= LIMIT:
            if s > 0:
                return f"((({a} * {b}) + {2 ** (s - 1)}) >> {s})"
            return self.conv(f"({a} * {b})", 0, -s, ba * bb)
        if s < 1:  # a format finer than both factors': the product at s = 1, shifted up
            inner = self.f[i] + self.f[j] - 1
            product = f"{p}_mulr_sat({a}, {b}, 1, {self.ctx})" if a != b else \
                f"{p}_sqr_sat({a}, 1, {self.ctx})"
            return self.conv(product, inner, fo, LIMIT)
        fits = ba * bb / 2**s + 2 <= LIMIT
        if bb > ba:
            a, b, ba, bb = b, a, bb, ba
        if bb <= 2**15 and s <= 46:  # |a b 2^-s| <= 2^30 for s >= 16: it cannot overflow
            if s >= 16:
                return f"{p}_mul16({a}, {b}, {_domain('mul16', s, 16, 46)})"
            return f"{p}_mul16_sat({a}, {b}, {_domain('mul16_sat', s, 1, 15)}, {self.ctx})"
        if constant:
            short = self.short_constant(i, nodes[j].value, fo)
            if short:
                return short
        if s > 62:
            return "0"
        s = _domain("mulr", s, 1, 62)
        if i == j:  # a square: three 16x16 products
            return f"{p}_sqr({a}, {s})" if fits else f"{p}_sqr_sat({a}, {s}, {self.ctx})"
        return f"{p}_mulr({a}, {b}, {s})" if fits else f"{p}_mulr_sat({a}, {b}, {s}, {self.ctx})"

    def constant_product(self, i: int, c: float, fo: int) -> str | None:
        """q_a 2^-fa times c as q_a C 2^-fo with C = round(c 2^(fo - fa)): one MULS, when C
        keeps CONST_BITS significant bits and q_a C is proven to fit (in a coarser format
        first, then shifted up, where it would not fit in fo).  An integer-valued a is
        taken as the integer itself (format 0, exactly), which leaves C its bits."""
        fa, ba, a = self.f[i], self.bound(i), self.var(i)
        if i in self.integer and fa > 0:
            fa, ba, a = 0, math.ceil(self.graph.nodes[i].magnitude), f"({a} >> {fa})"
        if i in self.integer and fa == 0:
            # An integer (a turn counter) times a constant: exact where |a| <= INT32_MAX / |C|,
            # saturated beyond; one MULS and two comparisons however wide a's proven range.
            C = round(c * 2.0**fo)
            if LIMIT >= abs(C) >= 2**CONST_BITS and ba * abs(C) > LIMIT:
                limit = LIMIT // abs(C)
                return f"{self.p}_mulc_sat({a}, {C if C >= 0 else f'({C})'}, {limit}, {self.ctx})"
        f = fo
        # max(ba, 1): the constant itself is an int32 literal, also where a is proven 0 (a
        # floor of a value its format saturates, seen only at 0)
        while f > fa - 31 and max(ba, 1) * abs(round(c * 2.0 ** (f - fa))) > LIMIT:
            f -= 1
        C = round(c * 2.0 ** (f - fa))
        if abs(C) < 2**CONST_BITS or max(ba, 1) * abs(C) > LIMIT:
            return None
        _domain("mulc", abs(C), 0, LIMIT)  # the constant is an int32 literal
        expr = f"{self.p}_mulc({a}, {C if C >= 0 else f'({C})'})"
        return self.conv(expr, f, fo, ba * abs(C))

    def short_constant(self, i: int, c: float, fo: int) -> str | None:
        """a times c with |c| as C 2^-e, 2^15 <= C < 2^16, where that is within SHORT_ERROR
        of c (relative): two MULS (mul16u) instead of four."""
        if c == 0:
            return None
        C, e = sixteen_bits(c)
        if abs(C * 2.0**-e - abs(c)) > SHORT_ERROR * abs(c):
            return None
        s = self.f[i] + e - fo
        if not 1 <= s <= 46:
            return None
        p, a = self.p, self.var(i)
        # From s = 16 on the product always fits (|a C 2^-16| <= 2^31 - 2^15): no check.
        expr = f"{p}_mul16u({a}, {C}u, {_domain('mul16u', s, 16, 46)})" if s >= 16 else \
            f"{p}_mul16u_sat({a}, {C}u, {_domain('mul16u_sat', s, 1, 15)}, {self.ctx})"
        return expr if c > 0 else f"(-{expr})"  # never INT32_MIN: |result| <= INT32_MAX

    def quotient(self, node, i: int, fo: int) -> str:
        p = self.p
        if node.op == ca.OP_DIV:
            num, den = node.args
            a, fa, ba = self.var(num), self.f[num], self.bound(num)
        else:
            den = node.args[0]
            a, fa, ba = "1", 0, 1
        d, fd = self.var(den), self.f[den]
        s = fo - fa + fd
        if s < 0:  # the numerator has more fraction than the quotient needs
            a, fa, s = self.conv(a, fa, fa + s, ba), fa + s, 0
        limit = self.bound(i) - 4  # the node's interval was widened by 4 LSB
        bits = max(1, limit.bit_length())
        if s - bits > 31:
            raise JetgenError("fixed point: a quotient needs a pre-shift beyond 31 bits")
        return f"{p}_divr({a}, {d}, {s}, {limit}, {bits}, {self.ctx})"

    def root(self, j: int, fo: int) -> str:
        """round(sqrt(u 2^-fa) 2^fo) = round(sqrt(u 4^k)) with 2 fo - fa = 2 k."""
        p, node = self.p, self.graph.nodes[j]
        u, fa = self.var(j), self.f[j]
        e = 2 * fo - fa
        if node.lo < 0:
            u = f"({u} < 0 ? (ctx.domain++, 0u) : (uint32_t){u})"
        else:
            u = f"(uint32_t){u}"
        if e < 0:
            n = -e
            u = f"(({u} + {2 ** (n - 1)}u) >> {n})"
            return f"{p}_sqrtr({u}, 0)"
        if e % 2:  # uint32 has room for one more bit: |u| < 2^31
            u, e = f"({u} << 1)", e - 1
        if e // 2 > 12:
            raise JetgenError("fixed point: internal error, a square root needs > 28 iterations")
        return f"{p}_sqrtr({u}, {e // 2})"

    def invariant(self) -> set[int]:
        """The live nodes of the parameters alone (and constants)."""
        from . import fixir

        return fixir.computed_from(self.graph,
                                   lambda n: n.op == ca.OP_INPUT and n.where[0] == PARAMS)

    def hoisted(self) -> tuple[list[int], set[int]]:
        """Nodes of the parameters alone (and constants) that the step reads, where computing
        them costs a product, a quotient, a root or a CORDIC: init computes them once.  And
        those of them and of what init computes for them that are a shared reciprocal or
        computed from one (``of_reciprocal``).

        A value init derives that saturates is counted once in ``saturations`` and init
        accepts it, as the step did not compute it.  A shared reciprocal of the parameters is
        init's only where the step computed it in every step (unguarded), and so is what is
        computed from one: there a zero divisor or a saturation was the step's DIV_BY_ZERO or
        SATURATED in every step, and init refuses those parameters instead (an init that
        accepted them would make every step silently wrong).  A reciprocal or a value of one
        under a guard stays in the step: init computes unguarded, and would refuse
        parameters for a branch the step never takes."""
        nodes, live = self.graph.nodes, self.graph.live()
        invariant = self.invariant()
        costly: set[int] = set()
        stepped: set[int] = set()  # a reciprocal, or a value of one, that the step computes
        of_reciprocal: set[int] = set()  # one that init computes
        for i in sorted(invariant):
            n = nodes[i]
            if any(a in stepped for a in n.args):
                stepped.add(i)
            elif i in self.reciprocals or any(a in of_reciprocal for a in n.args):
                (of_reciprocal if n.guard == ALWAYS else stepped).add(i)
            if i not in stepped and (n.op in EXPENSIVE or any(a in costly for a in n.args)):
                costly.add(i)
        read = set(self.graph.outputs_of)  # what the step reads: arguments and conditions
        for i in live - invariant:
            read |= set(nodes[i].args) | {lit[0] for term in nodes[i].guard for lit in term}
        return sorted(i for i in costly & read), of_reciprocal

    def emit(self, inputs: Sequence[Sequence[str]], outputs: Sequence[Sequence[str]]) -> FixedBody:
        self.inputs = inputs
        nodes = self.graph.nodes
        order = self.graph.order()
        # constants are literals; a product that a floor division takes over is not computed
        absorbed = {nodes[i].args[0] for i in order
                    if nodes[i].op == ca.OP_FLOOR and self.floor_division(i)}
        hoisted, of_reciprocal = self.hoisted()
        derived = {i: f"derived_{k}" for k, i in enumerate(hoisted)}
        step = self._reached([i for _, i in self.graph.outputs], stop=set(hoisted))
        # and a binary angle that only sines and cosines read (not an output itself) is not
        # read into radians
        results = {i for _, i in self.graph.outputs}
        absorbed |= {i for i in step if self.binary_angle(i) and i not in results and all(
            nodes[u].op in (ca.OP_SIN, ca.OP_COS) for u in nodes[i].users if u in step)}
        init = self._reached(hoisted, stop=set(), conditions=False)  # all of it, unguarded
        init_order = [i for i in sorted(init) if nodes[i].op != ca.OP_CONST and i not in absorbed]
        # vectorings whose angle nothing reads: a statement, no variable
        unread = {i for i in self.graph.live() if self.magnitude_only(i)} - set(derived)
        init_lines = []
        for i in init_order:  # a reciprocal's saturations in their own context: init refuses them
            self.ctx = "&rctx" if i in of_reciprocal else "&ctx"
            value = self.expression(i)
            init_lines.append(f"(void){value};" if i in unread else f"{self.var(i)} = {value};")
        self.ctx = "&ctx"
        refuses = any(i in of_reciprocal for i in init_order)
        init_lines += [f"s->{derived[i]} = {self.var(i)};" for i in hoisted]
        init_variables = [self.var(i) for i in init_order if i not in unread]
        init_variables += [self.var(i) + "m" for i in init_order
                           if nodes[i].op == POLAR and self.has_magnitude(i)]  # fmt: skip
        lines: list[str] = []
        current, block = ALWAYS, []  # the guard being written, and what its block assigns
        order = [i for i in order
                 if nodes[i].op != ca.OP_CONST and i not in absorbed and i in step]  # fmt: skip

        def magnitude(i: int) -> bool:  # a vectoring that writes its magnitude to var(i) + m
            return nodes[i].op == POLAR and self.has_magnitude(i) and i not in derived

        def written(i: int) -> list[str]:
            return ([] if i in unread else [self.var(i)]) + \
                ([self.var(i) + "m"] if magnitude(i) else [])  # fmt: skip

        def close() -> None:
            """Ends a guarded block.  Where the guard is false, its variables are set to 0
            (no path reads them: each reader sits under a guard that implies this one, but
            the compilers cannot see that).  Set there rather than initialised at their
            declaration: cppcheck then follows no known value of each through every later
            block (on the robot's steps its ValueFlow took 2 to 3 times as long)."""
            if current != ALWAYS:
                lines.extend(["} else {", *(f"    {v} = 0;" for v in block), "}"] if block
                             else ["}"])  # fmt: skip

        for i in order:
            node = self.graph.nodes[i]
            if node.guard != current:
                close()
                if node.guard != ALWAYS:
                    lines.append(f"if ({self.condition(node.guard)}) {{")
                current, block = node.guard, []
            indent = "    " if current != ALWAYS else ""
            value = f"s->{derived[i]}" if i in derived else self.expression(i)
            if i in unread:
                lines.append(f"{indent}(void){value};")  # the angle is not read (MISRA 17.7)
            else:
                lines.append(f"{indent}{self.var(i)} = {value};")
            if current != ALWAYS:
                block += written(i)
        close()
        for (k, j), i in self.graph.outputs:
            f_out = self.output_fracs[k][j]
            lines.append(f"{outputs[k][j]} = {self.output(i, f_out)};")
        variables = [self.var(i) for i in order if i not in unread]
        variables += [self.var(i) + "m" for i in order if magnitude(i)]
        bounds = []
        for i in hoisted:
            scale = 2.0 ** self.f[i]
            lo, hi = math.floor(nodes[i].lo * scale), math.ceil(nodes[i].hi * scale)
            bounds.append((derived[i], max(lo, -LIMIT), min(hi, LIMIT)))
        return FixedBody(lines, variables, ops=self.ops,
                         derived=[(derived[i], self.f[i]) for i in hoisted],
                         derived_bounds=bounds, init_lines=init_lines, init_refuses=refuses,
                         init_variables=init_variables, emitter=self)  # fmt: skip

    def _reached(self, roots: Sequence[int], stop: set[int], conditions: bool = True) -> set[int]:
        """The nodes roots need (arguments and guard conditions), not looking past stop."""
        seen: set[int] = set()
        stack = list(roots)
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            if i in stop:
                continue
            n = self.graph.nodes[i]
            stack.extend(n.args)
            if conditions and n.op != ca.OP_CONST:  # a literal is no statement: no guard
                stack.extend(lit[0] for term in n.guard for lit in term)
        return seen

    def output(self, i: int, f_out: int) -> str:
        fo, b = self.f[i], self.bound(i)
        if f_out > fo and b * 2 ** (f_out - fo) > LIMIT:
            return self.shl_sat(self.var(i), f_out - fo)
        return self.conv(self.var(i), fo, f_out, b)

    def condition(self, guard) -> str:
        terms = []
        for term in sorted(guard, key=lambda t: sorted(t)):
            lits = [f"{self.var(n)} {'!=' if truth else '=='} 0" for n, truth in sorted(term)]
            terms.append(" && ".join(lits) if len(lits) > 0 else "1")
        return " || ".join(f"({t})" if len(guard) > 1 and "&&" in t else t for t in terms)

