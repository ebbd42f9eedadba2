"""C statements from a CasADi SX Function's algorithm, in double or float arithmetic.

The algorithm of an SXFunction is a straight-line program over a work vector
w; every instruction becomes one C statement in the variant's arithmetic.
The emitter never goes through double in the float variant: constants carry
an ``f`` suffix and every libm call is the float one, so the result compiles
clean with -Wdouble-promotion.  Comparisons and logic yield exactly 0 or 1
through an explicit cast of the C truth value (branchless; -Wconversion accepts it).

``if_else`` arrives as OP_IF_ELSE_ZERO (c ? x : 0): the unselected value may
be non-finite (a guarded division), and the conditional never reads it into
the result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import JetgenError


@dataclass(frozen=True)
class Arith:
    """The spelling of one C arithmetic: type, literal suffix, libm names."""

    ctype: str
    suffix: str  # "" for double, "f" for float

    def const(self, value: float) -> str:
        if math.isnan(value):
            raise JetgenError("the controller graph contains a NaN constant")
        if math.isinf(value):
            huge = "HUGE_VALF" if self.suffix else "HUGE_VAL"
            return huge if value > 0 else f"(-{huge})"
        if self.suffix:
            text = np.format_float_scientific(np.float32(value), unique=True, trim="0")
        else:
            text = repr(float(value))
            if "." not in text and "e" not in text and "inf" not in text:
                text += ".0"
        return f"{text}{self.suffix}" if self.suffix else text

    def fn(self, name: str) -> str:
        return f"{name}{self.suffix}"

    @property
    def zero(self) -> str:
        return self.const(0.0)

    @property
    def one(self) -> str:
        return self.const(1.0)


DOUBLE = Arith("double", "")
FLOAT = Arith("float", "f")


def _unary(fn: str):
    return lambda a, x: f"{a.fn(fn)}({x[0]})"


def _binary(fn: str):
    return lambda a, x: f"{a.fn(fn)}({x[0]}, {x[1]})"


def _cond(expr: str):
    # The 0/1 truth value as a selection of constants, not a cast of the int (MISRA 10.5):
    # the same instructions, and clean under -Wconversion.
    return lambda a, x: f"({expr.format(*x)}) ? {a.one} : {a.zero}"


_OPS = {
    ca.OP_ASSIGN: lambda a, x: x[0],
    ca.OP_ADD: lambda a, x: f"{x[0]} + {x[1]}",
    ca.OP_SUB: lambda a, x: f"{x[0]} - {x[1]}",
    ca.OP_MUL: lambda a, x: f"{x[0]} * {x[1]}",
    ca.OP_DIV: lambda a, x: f"{x[0]} / {x[1]}",
    ca.OP_NEG: lambda a, x: f"-{x[0]}",
    ca.OP_TWICE: lambda a, x: f"{a.const(2.0)} * {x[0]}",
    ca.OP_SQ: lambda a, x: f"{x[0]} * {x[0]}",
    ca.OP_INV: lambda a, x: f"{a.one} / {x[0]}",
    ca.OP_SQRT: _unary("sqrt"),
    ca.OP_EXP: _unary("exp"),
    ca.OP_LOG: _unary("log"),
    ca.OP_SIN: _unary("sin"),
    ca.OP_COS: _unary("cos"),
    ca.OP_TAN: _unary("tan"),
    ca.OP_ASIN: _unary("asin"),
    ca.OP_ACOS: _unary("acos"),
    ca.OP_ATAN: _unary("atan"),
    ca.OP_SINH: _unary("sinh"),
    ca.OP_COSH: _unary("cosh"),
    ca.OP_TANH: _unary("tanh"),
    ca.OP_FLOOR: _unary("floor"),
    ca.OP_CEIL: _unary("ceil"),
    ca.OP_FABS: _unary("fabs"),
    ca.OP_ATAN2: _binary("atan2"),
    ca.OP_POW: _binary("pow"),
    ca.OP_CONSTPOW: _binary("pow"),
    ca.OP_FMOD: _binary("fmod"),
    ca.OP_REMAINDER: _binary("remainder"),
    # as CasADi's (std::min, std::max): fmin(0, -0) is 0 and a NaN first argument stays NaN,
    # where libm's fmin gives -0 and drops the NaN
    ca.OP_FMIN: lambda a, x: f"({x[1]} < {x[0]}) ? {x[1]} : {x[0]}",
    ca.OP_FMAX: lambda a, x: f"({x[0]} < {x[1]}) ? {x[1]} : {x[0]}",
    ca.OP_COPYSIGN: _binary("copysign"),
    ca.OP_HYPOT: _binary("hypot"),
    ca.OP_LT: _cond("{0} < {1}"),
    ca.OP_LE: _cond("{0} <= {1}"),
    ca.OP_EQ: _cond("{0} == {1}"),
    ca.OP_NE: _cond("{0} != {1}"),
    ca.OP_NOT: lambda a, x: f"({x[0]} == {a.zero}) ? {a.one} : {a.zero}",
    ca.OP_AND: lambda a, x: f"({x[0]} != {a.zero} && {x[1]} != {a.zero}) ? {a.one} : {a.zero}",
    ca.OP_OR: lambda a, x: f"({x[0]} != {a.zero} || {x[1]} != {a.zero}) ? {a.one} : {a.zero}",
    # as CasADi's: a NaN stays NaN (a zero would hide it from the finiteness check), -0 stays
    ca.OP_SIGN: lambda a, x: (
        f"({x[0]} > {a.zero}) ? {a.one} : (({x[0]} < {a.zero}) ? -{a.one} : {x[0]})"
    ),
    ca.OP_IF_ELSE_ZERO: lambda a, x: f"({x[0]} != {a.zero}) ? {x[1]} : {a.zero}",
}

_OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}


def op_name(op: int) -> str:
    return _OP_NAMES.get(op, str(op))


@dataclass(frozen=True)
class Body:
    """The statements of one function body, its work variables and their number."""

    lines: list[str]
    work: int
    ops: dict[str, int]
    variables: list[str]

    def declaration(self, ctype: str) -> str:
        """The work variables, one declaration each (locals: the compiler keeps them in
        registers, which an indexed work array would hinder; one a line: MISRA 12.3)."""
        return "\n    ".join(f"{ctype} {v};" for v in self.variables)


def emit_body(
    fun: ca.Function,
    arith: Arith,
    inputs: Sequence[Sequence[str]],
    outputs: Sequence[Sequence[str]],
    work: str = "w",
) -> Body:
    """Statements computing ``fun``: input nonzero j of argument i is read from the C
    expression ``inputs[i][j]``, output nonzero j of result i is stored to ``outputs[i][j]``.
    """
    if not fun.is_a("SXFunction"):
        raise JetgenError(f"{fun.name()}: only SX functions can be emitted")
    for i, names in enumerate(inputs):
        if len(names) != fun.nnz_in(i):
            raise JetgenError(f"{fun.name()}: input {i} has {fun.nnz_in(i)} entries")
    for i, names in enumerate(outputs):
        if len(names) != fun.nnz_out(i):
            raise JetgenError(f"{fun.name()}: output {i} has {fun.nnz_out(i)} entries")
    lines: list[str] = []
    ops: dict[str, int] = {}
    used: set[int] = set()

    def var(i: int) -> str:
        used.add(i)
        return f"{work}{i}"

    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        out = fun.instruction_output(k)
        arg = fun.instruction_input(k)
        if op == ca.OP_INPUT:
            lines.append(f"{var(out[0])} = {inputs[arg[0]][arg[1]]};")
        elif op == ca.OP_OUTPUT:
            lines.append(f"{outputs[out[0]][out[1]]} = {var(arg[0])};")
        elif op == ca.OP_CONST:
            lines.append(f"{var(out[0])} = {arith.const(fun.instruction_constant(k))};")
        elif op in _OPS:
            args = [var(i) for i in arg]
            lines.append(f"{var(out[0])} = {_OPS[op](arith, args)};")
            ops[op_name(op)] = ops.get(op_name(op), 0) + 1
        else:
            raise JetgenError(f"{fun.name()}: operation {op_name(op)} has no C spelling yet")
    return Body(lines, int(fun.sz_w()), ops, [f"{work}{i}" for i in sorted(used)])
