"""Property tests of the double and float emitters on random expression graphs.

Hypothesis draws expressions over three inputs with +, -, *, /, sin, cos, atan2, sqrt, hypot,
floor and if_else, and inputs over several magnitudes.  The emitted C, compiled with the flags
of the generated controllers, must give:
- double: CasADi's own evaluation of the same Function, to 1e-12 relative (it is one C
  statement per instruction: in practice bit for bit);
- float: the same algorithm evaluated instruction by instruction in IEEE single precision
  (numpy float32 for + - * / sqrt, this machine's libm float functions for the others), bit
  for bit: the emitter adds no double step and no reordering of its own.
(The fixed-point emitter is checked against its documented error on the shipped controllers:
tests/test_fixlib.py, tests/test_sil.py.)"""

import ctypes
import ctypes.util
import hashlib
import subprocess

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jetgen.codegen.emit import DOUBLE, FLOAT, emit_body

SYMS = [ca.SX.sym(n) for n in ("a", "b", "c")]
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-fPIC", "-shared"]
LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
for _name, _n in (("sinf", 1), ("cosf", 1), ("floorf", 1), ("atan2f", 2), ("hypotf", 2)):
    getattr(LIBM, _name).restype = ctypes.c_float
    getattr(LIBM, _name).argtypes = [ctypes.c_float] * _n

UNARY = {"sin": ca.sin, "cos": ca.cos, "sqrt": lambda x: ca.sqrt(ca.fabs(x)), "floor": ca.floor,
         "neg": lambda x: -x}  # fmt: skip
BINARY = {"+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y,
          "/": lambda x, y: x / y, "atan2": ca.atan2, "hypot": ca.hypot,
          "if_else": lambda x, y: ca.if_else(x < y, x * y, x - y)}  # fmt: skip


def expressions():
    leaves = st.one_of(st.sampled_from(SYMS),
                       st.sampled_from([0.5, -1.25, 3.0, 1e-3, 7.5e2]).map(ca.SX))  # fmt: skip

    def extend(children):
        unary = st.tuples(st.sampled_from(sorted(UNARY)), children).map(
            lambda t: UNARY[t[0]](t[1]))  # fmt: skip
        binary = st.tuples(st.sampled_from(sorted(BINARY)), children, children).map(
            lambda t: BINARY[t[0]](t[1], t[2]))  # fmt: skip
        return st.one_of(unary, binary)

    return st.recursive(leaves, extend, max_leaves=14).filter(
        lambda e: ca.depends_on(e, ca.vertcat(*SYMS)))  # fmt: skip


VALUES = st.lists(st.one_of(st.floats(-10, 10), st.floats(-1e4, 1e4), st.floats(-1e-3, 1e-3)),
                  min_size=3, max_size=3)  # fmt: skip


def _compile(fun: ca.Function, arith, tmp) -> ctypes.CDLL:
    body = emit_body(fun, arith, inputs=[[f"in[{i}]" for i in range(3)]], outputs=[["out[0]"]])
    t = arith.ctype
    source = (f"#include <math.h>\nvoid f(const {t} *in, {t} *out)\n{{\n"
              f"    {body.declaration(t)}\n    " + "\n    ".join(body.lines) + "\n}\n")
    # one library per source: dlopen hands back a path it has loaded before, however changed
    name = hashlib.sha256(source.encode()).hexdigest()[:16]
    (tmp / f"{name}.c").write_text(source)
    subprocess.run(["gcc", *CFLAGS, *(["-Wdouble-promotion"] if t == "float" else []),
                    str(tmp / f"{name}.c"), "-lm", "-o", str(tmp / f"{name}.so")],
                   check=True)  # fmt: skip
    lib = ctypes.CDLL(str(tmp / f"{name}.so"))
    ctype = ctypes.c_double if t == "double" else ctypes.c_float
    lib.f.argtypes = [ctypes.POINTER(ctype), ctypes.POINTER(ctype)]
    lib.f.restype = None
    return lib, ctype


def _call(lib, ctype, values) -> float:
    inp, out = (ctype * 3)(*values), (ctype * 1)()
    lib.f(inp, out)
    return float(out[0])


def _same(x: float, y: float, rel: float) -> bool:
    if np.isnan(x) or np.isnan(y):
        return bool(np.isnan(x) and np.isnan(y))
    if np.isinf(x) or np.isinf(y):
        return x == y
    return abs(x - y) <= rel * max(abs(x), abs(y), 1e-300)


F32 = np.float32
F32_OPS = {
    ca.OP_ASSIGN: lambda x: x[0], ca.OP_ADD: lambda x: x[0] + x[1],
    ca.OP_SUB: lambda x: x[0] - x[1], ca.OP_MUL: lambda x: x[0] * x[1],
    ca.OP_DIV: lambda x: x[0] / x[1], ca.OP_NEG: lambda x: -x[0],
    ca.OP_TWICE: lambda x: F32(2) * x[0], ca.OP_SQ: lambda x: x[0] * x[0],
    ca.OP_INV: lambda x: F32(1) / x[0], ca.OP_SQRT: lambda x: np.sqrt(x[0]),
    ca.OP_FABS: lambda x: np.abs(x[0]),
    ca.OP_SIN: lambda x: F32(LIBM.sinf(x[0])), ca.OP_COS: lambda x: F32(LIBM.cosf(x[0])),
    ca.OP_FLOOR: lambda x: F32(LIBM.floorf(x[0])),
    ca.OP_ATAN2: lambda x: F32(LIBM.atan2f(x[0], x[1])),
    ca.OP_HYPOT: lambda x: F32(LIBM.hypotf(x[0], x[1])),
    ca.OP_LT: lambda x: F32(x[0] < x[1]), ca.OP_LE: lambda x: F32(x[0] <= x[1]),
    ca.OP_NOT: lambda x: F32(x[0] == 0),
    ca.OP_IF_ELSE_ZERO: lambda x: x[1] if x[0] != 0 else F32(0),
}  # fmt: skip


def _float32(fun: ca.Function, values) -> float:
    """The algorithm of ``fun`` instruction by instruction in IEEE single precision."""
    work: dict[int, np.float32] = {}
    result = F32(0)
    with np.errstate(all="ignore"):
        for k in range(fun.n_instructions()):
            op, out, arg = fun.instruction_id(k), fun.instruction_output(k), \
                fun.instruction_input(k)  # fmt: skip
            if op == ca.OP_INPUT:
                v = F32(values[arg[1]])
            elif op == ca.OP_OUTPUT:
                result = work[arg[0]]
                continue
            elif op == ca.OP_CONST:
                v = F32(fun.instruction_constant(k))
            else:
                v = F32_OPS[op]([work[i] for i in arg if i >= 0])
            work[out[0]] = F32(v)
    return float(result)


PROPERTY = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])  # fmt: skip


@PROPERTY
@given(expr=expressions(), values=st.lists(VALUES, min_size=4, max_size=4))
def test_the_double_emitter_computes_what_casadi_computes(expr, values, tmp_path):
    fun = ca.Function("f", [ca.vertcat(*SYMS)], [expr])
    lib, ctype = _compile(fun, DOUBLE, tmp_path)
    for v in values:
        expected = float(fun(np.array(v)))
        got = _call(lib, ctype, v)
        assert _same(got, expected, 1e-12), (str(expr), v, got, expected)


@PROPERTY
@given(expr=expressions(), values=st.lists(VALUES, min_size=4, max_size=4))
def test_the_float_emitter_is_the_algorithm_in_single_precision(expr, values, tmp_path):
    fun = ca.Function("f", [ca.vertcat(*SYMS)], [expr])
    lib, ctype = _compile(fun, FLOAT, tmp_path)
    for v in values:
        expected = _float32(fun, v)
        got = _call(lib, ctype, v)
        assert _same(got, expected, 0.0), (str(expr), v, got, expected)


def test_the_reference_evaluations_are_not_blind():
    """A slip of one op (a + b read as a - b) changes the float32 evaluation."""
    a, b = SYMS[0], SYMS[1]
    plus = ca.Function("f", [ca.vertcat(*SYMS)], [a + b])
    minus = ca.Function("f", [ca.vertcat(*SYMS)], [a - b])
    assert _float32(plus, [1.0, 2.0, 0.0]) == 3.0 and _float32(minus, [1.0, 2.0, 0.0]) == -1.0
    with pytest.raises(KeyError):  # an op the reference does not know is not silently 0
        _float32(ca.Function("f", [ca.vertcat(*SYMS)], [ca.exp(a)]), [1.0, 0.0, 0.0])
