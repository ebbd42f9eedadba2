"""Integer-only C from a CasADi SX algorithm: Q formats from recorded ranges.

Range analysis: the step Function's algorithm is interpreted in numpy over
inputs recorded from every scenario the controller is meant for; each
instruction's output gets the largest fraction f whose int32 range holds
its observed magnitude times ``HEADROOM``.  Values that never leave zero get
f = 30.  ``uniform`` instead gives every value Q16.16, the fallback.

Then every instruction becomes one statement on int32 values of known
formats, calling the rounding, saturating library of ``fixlib.h.j2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import JetgenError
from .emit import op_name

HEADROOM = 4.0  # two bits of margin above the largest magnitude seen
MAX_FRAC = 30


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
    }


def observed_ranges(fun: ca.Function, inputs: Sequence[np.ndarray]) -> np.ndarray:
    """Largest |value| of every instruction's output over samples (columns of ``inputs``).

    Non-finite values, which only occur in branches that an if_else discards, are
    left out; they saturate in the integer code.
    """
    errstate, ops = _np_ops()
    n = inputs[0].shape[1] if inputs and inputs[0].ndim == 2 else 1
    work: dict[int, np.ndarray] = {}
    largest = np.zeros(fun.n_instructions())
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
    return largest


def frac_for(magnitude: float) -> int:
    """The largest fraction f such that magnitude * HEADROOM fits in int32 Q-f."""
    if magnitude <= 0:
        return MAX_FRAC
    bits = math.ceil(math.log2(magnitude * HEADROOM))  # integer bits needed
    return max(0, min(MAX_FRAC, 31 - bits))


@dataclass
class FixedBody:
    lines: list[str]
    variables: list[str]
    input_fracs: dict[tuple[int, int], int] = field(default_factory=dict)
    output_fracs: dict[tuple[int, int], int] = field(default_factory=dict)
    ops: dict[str, int] = field(default_factory=dict)

    def declaration(self, ctype: str = "int32_t") -> str:
        return f"{ctype} {', '.join(self.variables)};" if self.variables else ""

    @property
    def work(self) -> int:
        return len(self.variables)


def _q(value: float, f: int) -> str:
    q = round(value * 2**f)
    q = max(-(2**31), min(2**31 - 1, q))
    return "INT32_MIN" if q == -(2**31) else str(q)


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
        elif op == ca.OP_FLOOR:
            expr = f"{p}_floor({a[0]}, {fa[0]}, {fo}, {ctx})"
        else:
            raise JetgenError(f"{fun.name()}: {name} has no fixed-point spelling yet")
        lines.append(f"{var(out[0])} = {expr};")
        fmt[out[0]] = fo
    return FixedBody(lines, [f"w{i}" for i in sorted(used)], ops=ops)


def fixed_body(system, ctrl, fun: ca.Function, c_inputs, c_outputs, prefix: str,
               policy: str = "ranges"):  # fmt: skip
    """Formats and integer statements of a controller step.

    ``ranges``: the inputs recorded along every scenario the controller is meant for
    (its sampled closed loops) are run through the algorithm; ``uniform``: Q16.16.
    Returns (body, field formats, report rows, policy description).
    """
    from ..flatsys import controller_scenarios
    from ..sim import prepare, record_inputs

    columns = {"x": [], "ref": [], "z": [], "p": []}
    scenarios = [sc.name for sc in controller_scenarios(system, ctrl.name)]
    if not scenarios:
        raise JetgenError(f"{system.name}/{ctrl.name}: no scenario to record ranges on")
    for name in scenarios:
        run = prepare(system, ctrl.name, name)
        X, R, Z = record_inputs(run, samples=10**9)
        columns["x"].append(X)
        columns["ref"].append(R)
        columns["z"].append(Z)
        columns["p"].append(np.tile(ctrl.parameter_vector(run.values), (X.shape[0], 1)))
    data = {k: np.vstack(v).T for k, v in columns.items()}  # one column per sample
    args = [data["x"], data["ref"], data["z"], data["p"]]
    u, z_next, _ = (np.asarray(v) for v in fun(*args))
    names = {
        "x": list(system.states), "ref": list(ctrl.reference_names),
        "z": list(ctrl.state_names), "p": list(ctrl.param_names),
    }  # fmt: skip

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
    if policy == "uniform":
        fracs = {n: 16 for n in mags}
        instr = [16] * fun.n_instructions()
        description = "uniform Q16.16"
    elif policy == "ranges":
        fracs = {n: frac_for(m) for n, m in mags.items()}
        instr = [frac_for(m) for m in observed_ranges(fun, args)]
        description = (f"per-value formats from the ranges seen on {', '.join(scenarios)}, "
                       f"headroom x{HEADROOM:g}")  # fmt: skip
    else:
        raise JetgenError(f"unknown fixed-point policy {policy!r}; valid: ranges, uniform")
    for n in ctrl.state_names:
        fracs[f"{n}_0"] = fracs[n]
    input_fracs = [[fracs[n] for n in names[k]] for k in ("x", "ref", "z", "p")]
    output_fracs = [[fracs[n] for n in system.inputs], [fracs[n] for n in names["z"]], [0]]
    body = emit_fixed(fun, instr, prefix, c_inputs, c_outputs, output_fracs, input_fracs)
    report = [(n, mags.get(n, 0.0), f) for n, f in fracs.items()]
    return body, fracs, report, description
