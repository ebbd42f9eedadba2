"""Property tests of the double and float emitters on random expression graphs.

Hypothesis draws expressions over three inputs with +, -, *, /, sin, cos, atan2, sqrt, hypot,
floor, fmin, sign, if_else (on a comparison and on a real value) and a comparison times a value,
and inputs over several magnitudes.  The
emitted C, compiled with the flags of the generated controllers, must give:
- double: CasADi's own evaluation of the same Function, to 1e-12 relative (it is one C
  statement per instruction: in practice bit for bit);
- float: the same algorithm evaluated instruction by instruction in IEEE single precision
  (numpy float32 for + - * / sqrt, this machine's libm float functions for the others), bit
  for bit: the emitter adds no double step and no reordering of its own.
- fixed: where the inputs lie in the ranges the formats were chosen for, the integer code
  (compiled with UBSan, so no proof of a 32-bit fit can fail silently) lies within the error
  bound of ``jetgen.codegen.fixerror`` around CasADi's value and raises no flag; anywhere in
  the input fields' formats it lies within that bound or raises a flag (saturation, division
  by zero, domain): it is never silently wrong.  Points where a discontinuity lies within
  the error (ill-conditioned: the bound is infinite) are not judged."""

import ctypes
import ctypes.util
import hashlib
import math
import os
import re
import subprocess

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from jetgen import systems
from jetgen.codegen import describe
from jetgen.codegen.emit import DOUBLE, FLOAT, emit_body
from jetgen.codegen.fixed import render_library
from jetgen.codegen.fixemit import (
    HEADROOM,
    TURNS,
    ProvenEmitter,
    frac_for,
    frac_for_bound,
    from_field,
    observed_ranges,  # fmt: skip
)
from jetgen.codegen.fixerror import ErrorBound
from jetgen.errors import JetgenError
from jetgen.flatsys import controller_scenarios
from jetgen.sil import CStep
from jetgen.sim import prepare, record_inputs
from jetgen.status import FIXED_BITS

SYMS = [ca.SX.sym(n) for n in ("a", "b", "c")]
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-fPIC", "-shared"]
LIBM = ctypes.CDLL(ctypes.util.find_library("m"))
for _name, _n in (("sinf", 1), ("cosf", 1), ("floorf", 1), ("atan2f", 2), ("hypotf", 2)):
    getattr(LIBM, _name).restype = ctypes.c_float
    getattr(LIBM, _name).argtypes = [ctypes.c_float] * _n

UNARY = {"sin": ca.sin, "cos": ca.cos, "sqrt": lambda x: ca.sqrt(ca.fabs(x)), "floor": ca.floor,
         "neg": lambda x: -x, "sign": ca.sign}  # fmt: skip
BINARY = {"+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y,
          "/": lambda x, y: x / y, "atan2": ca.atan2, "hypot": ca.hypot,
          "if_else": lambda x, y: ca.if_else(x < y, x * y, x - y),
          "switch": lambda x, y: (x < y) * 0.75 + y, "fmin": ca.fmin,
          "nonzero": lambda x, y: ca.if_else(x * y, x, -y)}  # a real value as a condition


def expressions():
    # whole numbers (a floor: a turn counter, a quadrant) are leaves too: their products take
    # the fixed-point emitter's short forms
    leaves = st.one_of(st.sampled_from(SYMS), st.sampled_from(SYMS).map(ca.floor),
                       st.sampled_from([0.5, -1.25, 3.0, 1e-3, 7.5e2, 0.3, 131071.0])
                       .map(ca.SX))  # fmt: skip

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
    ca.OP_FMIN: lambda x: x[1] if x[1] < x[0] else x[0],  # CasADi's (std::min)
    # CasADi's sign keeps NaN and -0 (numpy's gives +0 for -0)
    ca.OP_SIGN: lambda x: F32(1) if x[0] > 0 else (F32(-1) if x[0] < 0 else x[0]),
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


# make property runs many more examples (JETGEN_PROPERTY_EXAMPLES), from another seed
EXAMPLES = int(os.environ.get("JETGEN_PROPERTY_EXAMPLES", "60"))
PROPERTY = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES == 60, database=None,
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


# -- the fixed-point emitter -------------------------------------------------------------------
# a and b are measurements (the step's input 0), c a parameter (input 3): what depends on c
# alone is computed once by init, as in a controller.
UBSAN = ["-fsanitize=undefined,signed-integer-overflow,shift", "-fno-sanitize-recover=all"]
RANGES = st.lists(st.sampled_from([0.75, 4.0, 60.0, 3000.0]), min_size=3, max_size=3)


class NotTheCase(Exception):
    """A graph the fixed-point variant is not meant for."""


class FixedStep:
    """The integer code of ``expr`` for formats chosen as a controller's are: the inputs'
    from their declared ranges, every other value's from the ones seen on ``recording``."""

    def __init__(self, expr, ranges, recording: np.ndarray, tmp, narrow: bool = False):
        a, b, c = SYMS
        none = ca.SX(0, 1)
        self.fun = ca.Function("f", [ca.vertcat(a, b), none, none, c], [expr])
        if not all(np.isfinite(self.fun.instruction_constant(k))  # (refused: a test below)
                   for k in range(self.fun.n_instructions())
                   if self.fun.instruction_id(k) == ca.OP_CONST):  # fmt: skip
            raise NotTheCase("an infinite constant")
        # c as an int16_t field (a controller's integer gains are): its products take the
        # 16-bit and plain 32-bit forms
        self.bits = [32, 32, 16 if narrow else 32]
        self.fracs = [frac_for_bound(r, n - 1) for r, n in zip(ranges, self.bits, strict=True)]
        self.recording = self.quantized(recording)
        args = self.groups(self.recording.T)
        seen = np.abs(np.asarray(self.fun.call(args)[0]).ravel())
        seen = seen[np.isfinite(seen)]
        f_out = frac_for(float(np.max(seen)) if seen.size else 0.0)
        input_fracs = [self.fracs[:2], [], [], self.fracs[2:]]
        observed, least = observed_ranges(self.fun, args)
        # a value beyond 2^31 / HEADROOM on the recording has no 32-bit format to be held in
        # (a controller for such numbers is a float one): not the case under test
        if float(np.max(observed, initial=0.0)) * HEADROOM >= 2.0**31:
            raise NotTheCase("a value beyond every 32-bit format")
        self.emitter = ProvenEmitter(self.fun, "t", observed,
                                     input_fracs, [[f_out]],
                                     [self.bits[:2], [], [], self.bits[2:]],
                                     least=least)  # fmt: skip
        self.body = body = self.emitter.emit([["in[0]", "in[1]"], [], [], ["in[2]"]], [["out[0]"]])
        self.f_out, self.bound = f_out, ErrorBound(self.emitter)
        self.lib = self._compile(body, tmp)

    @staticmethod
    def groups(columns) -> list:
        columns = np.asarray(columns, float)
        return [columns[:2], np.zeros((0, columns.shape[1])), np.zeros((0, columns.shape[1])),
                columns[2:]]  # fmt: skip

    def quantized(self, points: np.ndarray) -> np.ndarray:
        """The real values the int32 fields nearest to ``points`` hold."""
        scale = 2.0 ** np.array(self.fracs, float)
        top = 2.0 ** (np.array(self.bits, float) - 1)
        return np.clip(np.round(np.asarray(points, float) * scale), -top, top - 1) / scale

    def capacity(self) -> np.ndarray:
        return 2.0 ** (np.array(self.bits, float) - 1) / 2.0 ** np.array(self.fracs, float)

    def _compile(self, body, tmp):
        derived = "".join(f"    int32_t {name};\n" for name, _ in body.derived)
        source = "\n".join([
            "#include <stdint.h>", '#include "t_fix.h"',
            f"typedef struct {{\n{derived}    int32_t unused;\n}} t_state_t;",
            "static uint32_t derive(t_state_t *s, const int32_t *in)", "{",
            "    t_fix_ctx_t ctx = {0u, 0u, 0u};", "    t_fix_ctx_t rctx = {0u, 0u, 0u};",
            "    " + body.init_declaration(),
            "    (void)s;", "    (void)in;", *("    " + line for line in body.init_lines),
            "    return ctx.saturations + ctx.div_by_zero + ctx.domain",
            "        + rctx.saturations + rctx.div_by_zero + rctx.domain;", "}",
            "void f(const int32_t *in, int32_t *out, uint32_t *flags)", "{",
            "    t_state_t state = {0};", "    t_state_t *s = &state;",
            "    t_fix_ctx_t ctx = {0u, 0u, 0u};", "    uint32_t init_flags = derive(s, in);",
            "    " + body.declaration(), *("    " + line for line in body.lines),
            "    flags[0] = init_flags + ctx.saturations + ctx.div_by_zero + ctx.domain;",
            "}", ""])  # fmt: skip
        name = hashlib.sha256(source.encode()).hexdigest()[:16]
        (tmp / "t_fix.h").write_text(render_library("t"))
        (tmp / f"{name}.c").write_text(source)
        subprocess.run(["gcc", *CFLAGS, *UBSAN, "-I", str(tmp), str(tmp / f"{name}.c"),
                        "-o", str(tmp / f"{name}.so")], check=True)  # fmt: skip
        lib = ctypes.CDLL(str(tmp / f"{name}.so"))
        lib.f.argtypes = [ctypes.POINTER(ctypes.c_int32)] * 2 + [ctypes.POINTER(ctypes.c_uint32)]
        lib.f.restype = None
        return lib

    def __call__(self, point) -> tuple[float, bool]:
        """The integer code's result at the exact inputs ``point``, and whether it raised a
        flag."""
        q = [int(np.clip(round(v * 2.0**f), -(2 ** (bits - 1)), 2 ** (bits - 1) - 1))
             for v, f, bits in zip(point, self.fracs, self.bits, strict=True)]  # fmt: skip
        inp, out, flags = (ctypes.c_int32 * 3)(*q), (ctypes.c_int32 * 1)(), (ctypes.c_uint32 * 1)()
        self.lib.f(inp, out, flags)
        return out[0] / 2.0**self.f_out, flags[0] != 0

    def judge(self, point) -> tuple[str, float, float, float]:
        """(verdict, integer result, CasADi's value, bound): verdict is ``within``, ``flagged``,
        ``outside`` (a defect), or ``ill`` / ``undefined`` (not judged)."""
        exact = float(self.fun.call(self.groups(np.asarray(point)[:, None]))[0])
        got, flagged = self(point)
        bound = self.bound.at([[point[0], point[1]], [], [], [point[2]]])[(0, 0)]
        if not np.isfinite(exact):
            return "undefined", got, exact, bound
        if not np.isfinite(bound):
            return "ill", got, exact, bound
        if flagged:
            return "flagged", got, exact, bound
        return ("within" if abs(got - exact) <= bound else "outside"), got, exact, bound


def _points(rng, scale, n) -> np.ndarray:
    """n points, each coordinate uniform in [-scale, scale] at one of three magnitudes."""
    size = np.asarray(scale, float) * rng.choice([1.0, 0.1, 1e-3], size=(n, 3))
    return rng.uniform(-1.0, 1.0, size=(n, 3)) * size


_A, _B, _C = SYMS
_SMALL = [0.75, 0.75, 0.75]


@PROPERTY
@given(expr=expressions(), ranges=RANGES, narrow=st.booleans(), seed=st.integers(0, 2**16))
# What longer runs and a review found: hypot of whole numbers (its magnitude in format -1,
# beyond its interval: an overflow); a real value as a condition and a 20-bit constant (the
# model's own slips); a value compared with itself (a tautology the compiler refuses);
# floor(x / 0.001) of a whole x (a divisor D = round(2^0 / 1000) = 0); a quotient beyond 2^18
# (saturated on its own recording); a hypot without its atan2 (an angle never read); min(0.5,
# sqrt|a|) read into a finer format, which GCC 12 folds into min(2^12 sqrt|a|, 1) (an overflow
# beyond |a| = 4.2 that the source does not have, wrapping even at -O0).
@example(expr=ca.fmin(0.5, ca.sqrt(ca.fabs(_A))), ranges=[4.0, 0.75, 0.75], narrow=False, seed=0)
# |min(0.001, b)| with b at INT32_MIN (a min passes its operand's INT32_MIN on: negated, UB);
# a condition on c alone whose select init computes, left in the step (set but not used).
@example(expr=ca.sqrt(ca.fabs(ca.fmin(0.001, _B))), ranges=_SMALL, narrow=False, seed=0)
@example(expr=BINARY["nonzero"](_A, ca.SX(750)) * BINARY["nonzero"](_C, ca.SX(750)),
         ranges=_SMALL, narrow=False, seed=0)  # fmt: skip
@example(expr=ca.hypot(ca.floor(_C), ca.floor(_C)), ranges=_SMALL, narrow=True, seed=0)
@example(expr=ca.if_else(_A * _B, _A, -_A), ranges=_SMALL, narrow=False, seed=0)
@example(expr=_A * 524289.0, ranges=_SMALL, narrow=False, seed=0)
@example(expr=BINARY["if_else"](_A + ca.floor(_A), _A + ca.floor(_A)), ranges=_SMALL,
         narrow=False, seed=0)  # fmt: skip
@example(expr=ca.floor(ca.floor(_A) / 0.001), ranges=_SMALL, narrow=False, seed=0)
@example(expr=-1.25 / _A, ranges=_SMALL, narrow=False, seed=0)
@example(expr=ca.hypot(_A, _A), ranges=_SMALL, narrow=False, seed=0)
def test_the_fixed_emitter_is_within_its_documented_error_where_the_ranges_hold_and_flags_where_not(
        expr, ranges, narrow, seed, tmp_path):  # fmt: skip
    rng = np.random.default_rng(seed)
    try:
        step = FixedStep(expr, ranges, _points(rng, ranges, 48), tmp_path, narrow)
    except NotTheCase:
        assume(False)
    fresh = step.quantized(_points(rng, ranges, 16))
    wide = step.quantized(_points(rng, step.capacity(), 16))
    edges = step.quantized(rng.choice([-1.0, 1.0], size=(4, 3)) * step.capacity())
    for kind, points in (("recorded", step.recording), ("in range", fresh),
                         ("beyond the ranges", np.vstack([wide, edges]))):  # fmt: skip
        for point in points:
            verdict, got, exact, bound = step.judge(point)
            assert verdict != "outside", (kind, str(expr), list(point), got, exact, bound)
            if kind == "recorded":  # where the ranges hold, no flag
                assert verdict != "flagged", (kind, str(expr), list(point), got, exact, bound)


def test_divisions_by_one_divisor_share_its_reciprocal_within_the_documented_error(tmp_path):
    """a / d, b / d and c / d with d = 20 + a b: one quotient loop (the reciprocal, to 26 bits)
    and three products, each result within its documented error where the recording holds,
    and flagged, never wrong, beyond it; at d = 0 (a = 4, b = -5, beyond the recording) the
    step flags the division by zero."""
    d = 20.0 + _A * _B
    expr = _A / d + _B / d + _C / d
    rng = np.random.default_rng(5)
    ranges = [4.0, 4.0, 60.0]
    step = FixedStep(expr, ranges, _points(rng, ranges, 48), tmp_path)
    assert "\n".join(step.body.lines).count("_divr(") == 1, step.body.lines
    assert len(step.emitter.reciprocals) == 1
    wide = step.quantized(_points(rng, step.capacity(), 64))
    for point in [*step.recording, *wide]:
        verdict, got, exact, bound = step.judge(point)
        assert verdict != "outside", (list(point), got, exact, bound)
        if any(np.array_equal(point, r) for r in step.recording):
            assert verdict == "within" and bound < 1e-4, (list(point), got, exact, bound)
    zero = [4.0, -5.0, 3.0]
    assert list(step.quantized(np.array([zero]))[0]) == zero  # held exactly: d is 0
    assert step(zero)[1], "a division by zero not flagged"


def test_a_shared_reciprocal_of_a_parameter_is_the_steps_and_no_floor_reads_a_product(tmp_path):
    """A divisor of the parameters alone: its reciprocal is computed by the step under the
    divisions' guard, not by init, which computes what it derives unguarded (c = 0 in a
    branch not taken must not fail it) and whose saturation is not the step's to flag.  And
    a quotient that a floor reads stays a division, exactly rounded (a product one unit low
    would turn a whole quotient's floor)."""
    rng = np.random.default_rng(6)
    ranges = [4.0, 4.0, 60.0]
    recording = _points(rng, ranges, 48)
    recording[:, 2] = np.where(np.abs(recording[:, 2]) < 1.0, 30.0, recording[:, 2])
    guarded = ca.if_else(_C > 0.5, _A / _C + _B / _C + _A * _B / _C, _A + _B)
    step = FixedStep(guarded, ranges, recording, tmp_path)
    assert len(step.emitter.reciprocals) == 1
    assert "_divr(" not in "\n".join(step.body.init_lines), step.body.init_lines
    assert "\n".join(step.body.lines).count("_divr(") == 1, step.body.lines
    got, flagged = step([1.0, 2.0, 0.0])  # the branch not taken divides by 0
    assert (got, flagged) == (3.0, False)
    for point in [*step.recording, [1.0, 2.0, 1e-3]]:  # 1 / 0.001: beyond the recording
        verdict, got, exact, bound = step.judge(point)
        assert verdict != "outside", (list(point), got, exact, bound)
    d = 20.0 + _A * _B
    floored = FixedStep(ca.floor(_A / d) + ca.floor(_C / d) + ca.floor((_A + _C) / d), ranges,
                        recording, tmp_path)  # fmt: skip
    assert not floored.emitter.reciprocals
    assert "\n".join(floored.body.lines).count("_divr(") == 3, floored.body.lines
    shared = FixedStep(_A / d + _C / d + (_A + _C) / d, ranges, recording, tmp_path)
    assert len(shared.emitter.reciprocals) == 1  # the same divisions, read by no floor


def test_a_reciprocal_of_a_parameter_every_step_divides_by_is_inits_and_its_uses_stay_guarded(
        tmp_path):  # fmt: skip
    """a / c + b, one division by the parameter c on every path: init computes 1 / c (in the
    context whose saturation or zero divisor refuses the parameters) and the step multiplies,
    within the documented error where the recording holds; c = 0 is flagged.  Beside it
    2 / c + 3 / c + 5 / c read only where a > 0: those products of the reciprocal stay in the
    step, under their guard (init, which computes unguarded, would refuse parameters for a
    branch the step does not take)."""
    rng = np.random.default_rng(7)
    ranges = [4.0, 4.0, 60.0]
    recording = _points(rng, ranges, 48)
    recording[:, 2] = np.where(np.abs(recording[:, 2]) < 1.0, 30.0, recording[:, 2])
    step = FixedStep(_A / _C + _B, ranges, recording, tmp_path)
    init, lines = "\n".join(step.body.init_lines), "\n".join(step.body.lines)
    assert step.body.init_refuses and init.count("_divr(") == 1 and "&rctx" in init, init
    assert "_divr(" not in lines, lines
    for point in step.recording:
        verdict, got, exact, bound = step.judge(point)
        assert verdict == "within", (list(point), got, exact, bound)
    assert step([1.0, 2.0, 0.0])[1], "a zero divisor not flagged by init"
    guarded = _A / _C + ca.if_else(_A > 0, _B * (2 / _C + 3 / _C + 5 / _C), 0)
    step = FixedStep(guarded, ranges, recording, tmp_path)
    init, lines = "\n".join(step.body.init_lines), "\n".join(step.body.lines)
    assert init.count("_divr(") == 1 and "_mul" not in init, init
    assert [line for line in step.body.lines if line.startswith("    ") and "_mul" in line]
    for point in step.recording:
        verdict, got, exact, bound = step.judge(point)
        assert verdict == "within", (list(point), got, exact, bound)


def test_a_sine_reads_a_binary_angle_field_as_it_is_and_an_angle_output_keeps_its_radians():
    """sin(a) b for a binary-angle field a: the table reads the field, and a is not read into
    radians where nothing else reads it; where a is also an output, its radians are still
    computed and declared (an output has no users to keep it)."""
    a, b = SYMS[0], SYMS[1]
    none = ca.SX(0, 1)
    rng = np.random.default_rng(0)
    points = np.vstack([rng.uniform(-3, 3, 200), rng.uniform(-1, 1, 200)])

    def body(outputs):
        fun = ca.Function("f", [ca.vertcat(a, b), none, none, none], outputs)
        args = [points, *(np.zeros((0, 200)),) * 3]
        observed, least = observed_ranges(fun, args)
        emitter = ProvenEmitter(fun, "t", observed, [[TURNS, 20], [], [], []],
                                [[16] * o.numel() for o in outputs], [[32, 32], [], [], []],
                                least=least)  # fmt: skip
        return emitter.emit([["in[0]", "in[1]"], [], [], []],
                            [[f"out[{k}]" for k in range(o.numel())] for o in outputs])

    alone = body([ca.sin(a) * b])
    assert "t_sin32((uint32_t)in[0])" in "\n".join(alone.lines)
    assert not any("t_radians" in line for line in alone.lines)
    both = body([ca.vertcat(ca.sin(a) * b, a)])
    text = "\n".join(both.lines)
    radians = re.search(r"(v\d+) = t_radians\(in\[0\]\);", text)
    assert radians and radians.group(1) in both.declaration(), text
    assert re.search(rf"out\[1\] = .*{radians.group(1)}", text), text


@pytest.mark.parametrize("tracked", ["a binary angle", "an atan2"])
def test_the_difference_of_two_angles_wraps_where_its_recording_never_did(tmp_path, tracked):
    """wrap_angle(a - b) of a binary-angle field a (a shaft's angle) and another angle b
    (its winding reference, a binary angle too; or an atan2 it tracks), on a recording where
    both pass pi in one sample: the difference seen is the tracking error alone.  Sized by
    it, the difference saturated where one passes first; it is a value of angles alone,
    sized by its proven interval, and wraps."""
    from jetgen.blocks import wrap_angle

    a, b = SYMS[0], SYMS[1]
    none = ca.SX(0, 1)
    other = b if tracked == "a binary angle" else ca.atan2(ca.sin(b), ca.cos(b))
    fun = ca.Function("f", [ca.vertcat(a, b), none, none, none], [3.0 * wrap_angle(a - other)])
    rng = np.random.default_rng(3)
    base = rng.uniform(-3.0, 3.0, 200)
    points = np.vstack([base + 1e-4, base])
    observed, least = observed_ranges(fun, [points, *(np.zeros((0, 200)),) * 3])
    fb = TURNS if tracked == "a binary angle" else 28
    emitter = ProvenEmitter(fun, "t", observed, [[TURNS, fb], [], [], []], [[26]],
                            [[32, 32], [], [], []], least=least)  # fmt: skip
    body = emitter.emit([["in[0]", "in[1]"], [], [], []], [["out[0]"]])
    lib = FixedStep._compile(None, body, tmp_path)

    def field(v: float, f: int) -> int:
        if f != TURNS:
            return round(v * 2.0**f)
        return int((round(v * 2.0**32 / (2 * math.pi)) + 2**31) % 2**32 - 2**31)

    for x, y in ((math.pi - 0.01, -math.pi + 0.01), (-math.pi + 0.02, math.pi - 0.01),
                 (1.0, 1.0 - 1e-4), (0.5, -2.5)):  # fmt: skip
        inp, out, flags = (ctypes.c_int32 * 3)(field(x, TURNS), field(y, fb), 0), \
            (ctypes.c_int32 * 1)(), (ctypes.c_uint32 * 1)()  # fmt: skip
        lib.f(inp, out, flags)
        exact = 3.0 * (math.remainder(x - y, 2 * math.pi))
        # each angle in radians within 339 units of Q29 (fixlib's binary angle; the CORDIC's
        # atan2 within 3e-5 rad), the output rounded
        error = 339 / 2.0**29 + (339 / 2.0**29 if tracked == "a binary angle" else 3e-5)
        bound = 3.0 * error + 2.0**-26
        assert abs(out[0] / 2.0**26 - exact) <= bound and flags[0] == 0, (x, y, out[0] / 2**26)


def test_a_sign_times_a_value_is_a_choice_of_its_constant_multiples(tmp_path):
    """if_else(a < 0, -1, 1) c (DFL's gamma reset keeps gamma's sign): no product of two
    variables, but -c or c, each computed only where chosen, and within its documented error
    everywhere."""
    sign = ca.if_else(_A < 0, -1, 1)
    rng = np.random.default_rng(7)
    for value in (_C, _B):  # a parameter (its multiples from init) and a measured value
        step = FixedStep(sign * value + 0.25 * _B, _SMALL, _points(rng, _SMALL, 48), tmp_path)
        text = "\n".join(step.body.lines)
        assert not re.search(r"_mul(r|16|r_sat|16_sat)\(", text), text
        for point in [*step.recording, *step.quantized(_points(rng, _SMALL, 64))]:
            verdict, got, exact, bound = step.judge(point)
            assert verdict == "within", (str(value), list(point), got, exact, bound)


def test_a_choice_of_factors_of_different_sizes_stays_a_product_where_the_sides_were_recorded_apart(
        tmp_path):  # fmt: skip
    """a if_else(b > 0, 100, 1) + 100 a on a recording where b > 0 only while |a| is small: a
    side 100 a sized from the product's recording would be too small for the plain 100 a it
    merges with, and saturate (a review found 93 of 200 recorded points wrong)."""
    rng = np.random.default_rng(8)
    small = np.column_stack([rng.uniform(-0.005, 0.005, 100), rng.uniform(0.1, 0.7, 100),
                             np.full(100, 0.1)])  # fmt: skip
    large = np.column_stack([rng.uniform(-0.7, 0.7, 100), rng.uniform(-0.7, -0.1, 100),
                             np.full(100, 0.1)])  # fmt: skip
    expr = _A * ca.if_else(_B > 0, 100, 1) + 100 * _A
    step = FixedStep(expr, _SMALL, np.vstack([small, large]), tmp_path)
    for point in step.recording:
        verdict, got, exact, bound = step.judge(point)
        assert verdict == "within", (list(point), got, exact, bound)


def test_a_whole_number_beside_a_fraction_keeps_the_fraction_in_atan2(tmp_path):
    """atan2(0.5, floor(c)): the CORDIC reads both in the finest format that holds both, not
    in Q0, where 0.5 would round to 0 or 1."""
    step = FixedStep(ca.atan2(0.5, ca.floor(_C)), _SMALL,
                     np.array([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]]), tmp_path)  # fmt: skip
    for c in (-0.5, 0.5):
        verdict, got, exact, bound = step.judge([0.0, 0.0, c])
        assert verdict == "within" and bound < 2e-4 and abs(got - exact) < 1e-4, (got, exact)


def test_floor_of_a_whole_number_times_a_constant_is_exact(tmp_path):
    """floor(k 0.7) for whole k is not floor(k / round(1 / 0.7)) = floor(k): a floor division
    is used only where its divisor stands for 2^fx / c."""
    step = FixedStep(ca.floor(ca.floor(_A) * 0.7), [60.0, 0.75, 0.75],
                     np.array([[k, 0.0, 0.0] for k in range(-60, 61, 7)], float), tmp_path)
    for k in (k for k in range(-60, 61) if k % 10):  # (k 0.7 a whole number: a tie)
        got, flagged = step([k + 0.5, 0.0, 0.0])
        assert got == math.floor(k * 0.7) and not flagged, (k, got)


def test_a_floor_proven_0_times_a_constant_keeps_the_constant_an_int32(tmp_path):
    """floor(0.5 + 0.1 a^2) 2 pi + b: the floor is proven 0, so the product's format is the
    finest, where 2 pi is no int32 (6746518852 in Q30): the constant is taken in a coarser
    format, as for any factor whose product would not fit (it was an internal error)."""
    rng = np.random.default_rng(1)
    step = FixedStep(ca.floor(0.5 + 0.1 * _A * _A) * (2 * math.pi) + _B, _SMALL,
                     _points(rng, _SMALL, 32), tmp_path)  # fmt: skip
    for point in step.recording:
        verdict, got, exact, bound = step.judge(point)
        assert verdict == "within", (list(point), got, exact, bound)


def test_the_fixed_emitter_refuses_a_constant_that_is_not_finite_with_a_clear_error():
    a = SYMS[0]
    fun = ca.Function("f", [ca.vertcat(a, SYMS[1]), ca.SX(0, 1), ca.SX(0, 1), SYMS[2]],
                      [ca.SX(np.inf) * a])  # fmt: skip
    with pytest.raises(JetgenError, match="a constant is inf .* no fixed-point form"):
        ProvenEmitter(fun, "t", np.ones(fun.n_instructions()), [[30, 30], [], [], [30]], [[30]])


# -- the shipped fixed-point steps against the same error model ------------------------------
# (DFL's formats are chosen on Tables 4.1 and 4.6: Table 4.7 lies beyond its ranges)
SHIPPED = [("unicycle", "jsc", "table4.9"), ("unicycle", "jsc-switching", "table4.8"),
           ("unicycle", "dfl", "table4.6"), ("unicycle", "dfl", "table4.7"),
           ("overhead-crane", "jsc", None), ("spidercrane", "jsc", None)]  # fmt: skip


@pytest.mark.parametrize("system_name, controller_name, scenario", SHIPPED,
                         ids=[f"{s}-{c}-{sc}" for s, c, sc in SHIPPED])  # fmt: skip
def test_a_shipped_fixed_step_is_within_its_documented_error_at_every_sample_of_a_scenario(
        system_name, controller_name, scenario):  # fmt: skip
    """The committed C of the controller, one step from each recorded sample of a closed loop
    (measurement, reference, controller state), against the Python step at the values the
    integer fields hold: every command and next state within the bound of fixerror, or the
    step flags it (SATURATED, DIV_BY_ZERO); on a scenario its formats were chosen on, none
    is flagged."""
    system = systems.get(system_name)
    recorded = [sc.name for sc in controller_scenarios(system, controller_name)]
    scenario = scenario or recorded[0]
    run = prepare(system, controller_name, scenario)
    ctrl = run.controller
    # (beyond its formats on purpose: a gain the field cannot hold is held saturated, on
    # both sides, as held() below reads it)
    c = CStep(ctrl, system.period, "euler", run.values, "fixed", saturate=True)
    model = ErrorBound(describe(system, controller_name, "fixed").body.emitter)
    fun = ctrl.step(system.period, "euler", integer=True).function
    X, R, Z = record_inputs(run, samples=400)

    def held(names, values):  # the real values the fields hold
        return np.array([from_field(c._to_c(n, float(v)), c._frac(n))
                         for n, v in zip(names, values, strict=True)])  # fmt: skip

    p = held(ctrl.param_names, ctrl.parameter_vector(run.values))
    flags = FIXED_BITS["SATURATED"] | FIXED_BITS["DIV_BY_ZERO"]
    verdicts = {"within": 0, "flagged": 0, "ill": 0}
    worst = 0.0
    for x, r, z in zip(X, R, Z, strict=True):
        x, r, z = held(system.states, x), held(ctrl.reference_names, r), held(ctrl.state_names, z)
        for n, v in zip(ctrl.state_names, z, strict=True):
            setattr(c.state_c, n, c._to_c(n, v))
        u_c, status = c.step(x, r)
        z_c = c.state()
        u_py, z_py, _ = (np.asarray(v).ravel() for v in fun(x, r, z, p))
        bound = model.at([x, r, z, p])
        if int(status) & flags:
            verdicts["flagged"] += 1
            continue
        got = [*u_c, *z_c]
        want = [*u_py, *z_py]
        keys = [(0, j) for j in range(len(u_c))] + [(1, j) for j in range(len(z_c))]
        if not all(np.isfinite(bound[k]) for k in keys):
            verdicts["ill"] += 1
            continue
        for key, g, w in zip(keys, got, want, strict=True):
            assert abs(g - w) <= bound[key], (key, g, w, bound[key], list(x), list(r), list(z))
            worst = max(worst, abs(g - w) / bound[key]) if bound[key] else worst
        verdicts["within"] += 1
    # the loop's samples are ordinary points: nearly all are judged; where the ranges hold,
    # none is flagged
    assert verdicts["within"] + verdicts["flagged"] >= 0.9 * len(X), verdicts
    if scenario in recorded:
        assert verdicts["flagged"] == 0, verdicts
