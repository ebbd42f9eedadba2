"""The documented error of the integer code ``ProvenEmitter`` writes: a running error analysis.

At one input point, every node of the emitter's graph gets its exact value (double) and a
bound on the distance of the integer code's value from it:

    e(node) = propagated(e(arguments), exact values) + own(node)

- ``own`` is the node's own error in the format the emitter chose for it: ``ROUNDING`` units
  (the widening ``ProvenEmitter._settle`` gives every interval), plus, where the library says
  so, the helper's error: the sine table (``SIN_ERROR``), the CORDIC arctangent
  (``ATAN2_ERROR``) and magnitude (``ProvenEmitter.magnitude_error``), the binary angle of a
  large argument (``TURNS_ERROR``, relative), and a constant's 16 significant bits
  (``SHORT_ERROR``, relative);
- ``propagated`` is exact interval reasoning around the point, not a linearisation: a sum adds
  its arguments' errors, a product |b| e_a + |a| e_b + e_a e_b, a quotient
  (e_a + |a/b| e_b) / (|b| - e_b), a root the largest change of sqrt over [a - e, a + e], an
  angle arcsin(|d| / r) for a perturbation d of a vector of length r.

Where a discontinuity lies within the error of its argument (a comparison closer than the
errors, a condition, sign or floor within its error of 0 or of an integer, a divisor within
its error of 0, the branch cut of atan2), the integer code may take the other side: the point
is *ill-conditioned* there and the bound is infinite.  Wherever the bound is
finite and the integer code raised no flag (saturation, division by zero, domain), the
integer result lies within it: ``tests/test_emitters.py`` checks that on random graphs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca

from .fixemit import (
    ATAN2_ERROR,
    RADIANS,
    SHORT_ERROR,
    TURNS,
    ProvenEmitter,
    sixteen_bits,
)
from .fixir import ANGLE, BOOLEAN, MAGNITUDE, POLAR, SELECT

ROUNDING = 4.0  # units of a node's format: its own rounding (as ProvenEmitter._settle widens)
SIN_ERROR = 5e-6  # the Q30 quarter-wave table, interpolated (fixlib.h: about 4.7e-6)
TURNS_ERROR = abs(683565276 - 2**32 / (2 * math.pi)) / (2**32 / (2 * math.pi))  # relative
TURN_UNIT = 2 * math.pi / 2**33  # the binary angle's own rounding, rad
RADIANS_UNITS = 339  # a binary angle read into radians, Q29 units (fixlib.h)
INF = math.inf
# Exactly rounded by the library (sums, mulr, mul16, divr, sqrtr; a whole constant of 16
# significant bits is exact in every form a product reads it in): of exact whole-number
# arguments, the exact value rounded once, where it fits (-INT32_MIN is held as INT32_MAX).
EXACTLY_ROUNDED = {ca.OP_ADD, ca.OP_SUB, ca.OP_NEG, ca.OP_FABS, ca.OP_TWICE, ca.OP_MUL, ca.OP_SQ,
                   ca.OP_DIV, ca.OP_INV, ca.OP_SQRT}  # fmt: skip

_EXACT = {
    ca.OP_ADD: lambda a: a[0] + a[1], ca.OP_SUB: lambda a: a[0] - a[1],
    ca.OP_MUL: lambda a: a[0] * a[1], ca.OP_NEG: lambda a: -a[0],
    ca.OP_TWICE: lambda a: 2 * a[0], ca.OP_SQ: lambda a: a[0] * a[0],
    ca.OP_FABS: lambda a: abs(a[0]), ca.OP_SQRT: lambda a: math.sqrt(a[0]),
    ca.OP_SIN: lambda a: math.sin(a[0]),
    ca.OP_COS: lambda a: math.cos(a[0]), ca.OP_FLOOR: lambda a: float(math.floor(a[0])),
    ca.OP_FMIN: lambda a: min(a), ca.OP_FMAX: lambda a: max(a),
    ca.OP_LT: lambda a: float(a[0] < a[1]), ca.OP_LE: lambda a: float(a[0] <= a[1]),
    ca.OP_EQ: lambda a: float(a[0] == a[1]), ca.OP_NE: lambda a: float(a[0] != a[1]),
    ca.OP_NOT: lambda a: float(a[0] == 0), ca.OP_AND: lambda a: float(a[0] != 0 and a[1] != 0),
    ca.OP_OR: lambda a: float(a[0] != 0 or a[1] != 0),
    ca.OP_SIGN: lambda a: float((a[0] > 0) - (a[0] < 0)),
    ca.OP_IF_ELSE_ZERO: lambda a: a[1] if a[0] != 0 else 0.0,
    SELECT: lambda a: a[1] if a[0] != 0 else a[2],
}  # fmt: skip


def _divide(a: float, b: float) -> float:
    if b == 0:
        return math.copysign(INF, a) if a != 0 else math.nan
    return a / b


def _sqrt_change(a: float, e: float) -> float:
    """The largest |sqrt(t) - sqrt(a)| for t in [a - e, a + e], t >= 0 (a >= 0)."""
    root = math.sqrt(a)
    return max(math.sqrt(a + e) - root, root - math.sqrt(max(a - e, 0.0)))


class ErrorBound:
    """The error bounds of one emitter's integer code (``ProvenEmitter`` after ``emit``)."""

    def __init__(self, emitter: ProvenEmitter):
        self.em = emitter
        self.graph = emitter.graph
        self.value: dict[int, float] = {}
        self.error: dict[int, float] = {}
        self.polar: dict[int, tuple[float, float, int]] = {}  # (|v|, |error|, format g)

    def at(self, inputs: Sequence[Sequence[float]]) -> dict[tuple[int, int], float]:
        """The bound of every output's error at the exact inputs ``inputs`` (the real values
        the input fields hold), in real units; infinite where the point is ill-conditioned."""
        nodes, em = self.graph.nodes, self.em
        self.value, self.error, self.polar = {}, {}, {}
        for i in sorted(self.graph.live()):  # arguments come first
            n = nodes[i]
            a = [self.value[j] for j in n.args]
            e = [self.error[j] for j in n.args]
            self.value[i], self.error[i] = self._node(i, n, a, e, inputs)
        bounds = {}
        for (k, j), i in self.graph.outputs:
            f_out = em.output_fracs[k][j]
            extra = 0.5 * 2.0**-f_out if f_out < em.f[i] else 0.0
            bounds[(k, j)] = self.error[i] + extra
        return bounds

    def _node(self, i: int, n, a: list[float], e: list[float], inputs) -> tuple[float, float]:
        em, op = self.em, n.op
        # a whole number is exact in any format (a turn counter, a sum of floors)
        own = 0.0 if i in em.integer else ROUNDING * 2.0**-em.f[i]
        if op == ca.OP_INPUT:
            k, j = n.where
            if em.input_fracs[k][j] == TURNS:  # the radians of the binary angle the field holds
                return math.remainder(inputs[k][j], 2 * math.pi), RADIANS_UNITS * 2.0**-RADIANS
            return float(inputs[k][j]), 0.0
        if op == ca.OP_CONST:  # in its own format (a product may read it otherwise: _factors)
            return n.value, abs(n.value - round(n.value * 2.0 ** em.f[i]) * 2.0 ** -em.f[i])
        if op == SELECT or op == ca.OP_IF_ELSE_ZERO:
            if self._uncertain(a[0], e[0]):
                return math.nan, INF  # the condition may go either way
            if op == SELECT:
                k = 1 if a[0] != 0 else 2
                return a[k], e[k] + own
            return (a[1], e[1] + own) if a[0] != 0 else (0.0, 0.0)
        if op == MAGNITUDE:  # hypot is continuous: neither the origin nor the cut matters
            if n.args[0] not in self.polar:  # an argument's error is unbounded
                return math.nan, INF
            r, d, g = self.polar[n.args[0]]
            return r, d + em.magnitude_error(r, g) + own
        if any(math.isinf(x) for x in e):
            return math.nan, INF
        if all(x == 0 for x in e) and op in EXACTLY_ROUNDED and all(
                float(x).is_integer() and x >= (0 if op == ca.OP_SQRT else -INF)
                for x in a) and self._short_constants(n):  # fmt: skip
            # whole-number arguments, held exactly: the helper's result is their exact value
            # rounded once (to nearest) to the node's format, or to the sum's common format
            m = min(em.f[i], em.width(*n.args)[0]) if op in (ca.OP_ADD, ca.OP_SUB) else em.f[i]
            v = _EXACT[op](a) if op in _EXACT else _divide(*((1.0, *a) if op == ca.OP_INV else a))
            if math.isfinite(v) and abs(v) * 2.0**m < 2.0**31 - 1:  # and it fits
                return v, abs(v - round(v * 2.0**m) * 2.0**-m)
        if op in (ca.OP_ADD, ca.OP_SUB, ca.OP_FMIN, ca.OP_FMAX):
            W = em.width(*n.args)[0]
            own = 0.0 if i in em.integer else ROUNDING * 2.0**-min(em.f[i], W)
            spread = e[0] + e[1] if op in (ca.OP_ADD, ca.OP_SUB) else max(e)
            return _EXACT[op](a), spread + own
        if op in (ca.OP_NEG, ca.OP_FABS):
            return _EXACT[op](a), e[0] + own
        if op == ca.OP_TWICE:
            return 2 * a[0], 2 * e[0] + own
        if op == ca.OP_MUL:
            e = self._factors(n, e)
            return a[0] * a[1], abs(a[1]) * e[0] + abs(a[0]) * e[1] + e[0] * e[1] + own
        if op == ca.OP_SQ:
            return a[0] * a[0], 2 * abs(a[0]) * e[0] + e[0] * e[0] + own
        if op in (ca.OP_DIV, ca.OP_INV):
            num, en = (a[0], e[0]) if op == ca.OP_DIV else (1.0, 0.0)
            den, ed = (a[1], e[1]) if op == ca.OP_DIV else (a[0], e[0])
            q = _divide(num, den)
            if abs(den) <= ed or not math.isfinite(q):
                return q, INF  # the divisor may be 0 in the integer code
            return q, (en + abs(q) * ed) / (abs(den) - ed) + own
        if op == ca.OP_SQRT:
            if a[0] < 0:
                return math.nan, INF
            # a negative integer argument gives 0 (and counts a domain error): within the change
            return math.sqrt(a[0]), _sqrt_change(a[0], e[0]) + own
        if op in (ca.OP_SIN, ca.OP_COS):
            if em.binary_angle(n.args[0]):  # the field's own binary angle: the table alone
                return _EXACT[op](a), SIN_ERROR + own
            angle = abs(a[0]) * TURNS_ERROR + TURN_UNIT
            return _EXACT[op](a), e[0] + angle + SIN_ERROR + own
        if op == POLAR:
            return self._vectoring(i, n, a, e)
        if op == ANGLE:
            return a[0], e[0] + ATAN2_ERROR + own
        if op == ca.OP_FLOOR:
            return self._floor(i, n, a, e)
        if op == ca.OP_REMAINDER:  # remainder(x, 2 pi) (the emitter spells no other)
            x = self.graph.nodes[n.args[0]]
            if -math.pi <= x.lo and x.hi <= math.pi:  # x itself
                return a[0], e[0] + own
            r = math.remainder(a[0], 2 * math.pi)  # through x's binary angle
            spread = e[0] + abs(a[0]) * TURNS_ERROR + TURN_UNIT + RADIANS_UNITS * 2.0**-RADIANS
            if math.pi - abs(r) <= spread:
                return r, INF  # at the cut: the integer code may give -pi instead of pi
            return r, spread + own
        if op in (ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE):
            W = em.width(*n.args)[0]
            margin = e[0] + e[1] + sum(self._alignment(j, W) for j in n.args)
            if abs(a[0] - a[1]) <= margin and margin > 0:
                return _EXACT[op](a), INF  # the integer comparison may go the other way
            return _EXACT[op](a), 0.0
        if op == ca.OP_SIGN:
            return _EXACT[op](a), INF if self._uncertain(a[0], e[0]) else 0.0
        if op in BOOLEAN:  # not, and, or: their arguments are read as != 0
            if any(self._uncertain(x, err) for x, err in zip(a, e, strict=True)):
                return _EXACT[op](a), INF
            return _EXACT[op](a), 0.0
        raise NotImplementedError(f"no error model for op {op}")

    @staticmethod
    def _uncertain(value: float, error: float) -> bool:
        """Whether a value read as a condition (!= 0) may be 0 in the integer code, or not 0
        where it is exactly: within its error of 0."""
        return math.isinf(error) or (error > 0 and abs(value) <= error)

    def _alignment(self, j: int, W: int) -> float:
        """The rounding of argument j to the common format W of a comparison: none where W
        is not coarser, or j is a whole number, or a constant exact in W."""
        node = self.graph.nodes[j]
        if self.em.f[j] <= W or (j in self.em.integer and W >= 0):
            return 0.0
        if node.op == ca.OP_CONST and (node.value * 2.0**W).is_integer():
            return 0.0
        return 0.5 * 2.0**-W

    def _short_constants(self, n) -> bool:
        """Whether every constant argument is exact in 16 significant bits, the fewest a
        product reads it in."""
        for j in n.args:
            node = self.graph.nodes[j]
            if node.op == ca.OP_CONST and node.value != 0:
                C, k = sixteen_bits(node.value)
                if C * 2.0**-k != abs(node.value):
                    return False
        return True

    def _factors(self, n, e: list[float]) -> list[float]:
        """A product reads a constant factor in the constant's format, or as its 20 (folded
        into one MULS) or 16 (two MULS) significant bits: within SHORT_ERROR of it."""
        nodes = self.graph.nodes
        return [max(err, abs(nodes[j].value) * SHORT_ERROR) if nodes[j].op == ca.OP_CONST
                else err for j, err in zip(n.args, e, strict=True)]  # fmt: skip

    def _vectoring(self, i: int, n, a, e) -> tuple[float, float]:
        """A CORDIC vectoring of (y, x), read in their common format g: the angle's
        propagated error; the magnitude's is kept for a MAGNITUDE node."""
        em = self.em
        jy, jx = n.args
        g = em.polar_format(n.args)
        ey = e[0] + (0.5 * 2.0**-g if em.f[jy] > g else 0.0)
        ex = e[1] + (0.5 * 2.0**-g if em.f[jx] > g else 0.0)
        (y, x), d = a, math.hypot(ey, ex)
        r = math.hypot(y, x)
        self.polar[i] = (r, d, g)
        if r <= d or (x < 0 and abs(y) <= ey):  # (the magnitude's error is finite there)
            return math.atan2(y, x), INF  # near the origin, or at the cut at +-pi
        return math.atan2(y, x), math.asin(d / r)

    def _floor(self, i: int, n, a, e) -> tuple[float, float]:
        """floor(v): exact away from integers.  A floor division computes floor(x_q / D) with
        D = round(2^fx / c): floor(x c') for c' = 2^fx / D, not quite floor(x c)."""
        em, v = self.em, a[0]
        division = em.floor_division(i)
        if division:
            x, _, _, D = division
            c = next(self.graph.nodes[j].value for j in self.graph.nodes[n.args[0]].args
                     if j != x)  # fmt: skip
            used = 2.0 ** em.f[x] / D
            spread = self.error[x] * used + abs(self.value[x]) * abs(used - c)
        else:
            spread = e[0]
        if spread > 0 and abs(v - round(v)) <= spread:
            return float(math.floor(v)), INF  # the integer code may be one off
        return float(math.floor(v)), 0.0
