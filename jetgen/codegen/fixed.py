"""Integer fixed-point support: the library's tables and a host build for testing it."""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Sequence

from .. import __version__


def sin_table() -> list[int]:
    """sin over a quarter turn at 257 points, Q30, rounded to nearest."""
    return [round(math.sin(k * math.pi / 2 / 256) * 2**30) for k in range(257)]


def atan_table() -> list[str]:
    """atan(2^-i) as binary angles (2^32 = one turn), i = 0..15."""
    return [f"{round(math.atan(2.0**-i) * 2**32 / (2 * math.pi))}u" for i in range(16)]


# The 32-bit vectoring (fixlib.h.j2): CORDIC_STEPS rotations leave at most atan(2^-8) = 3.9e-3
# rad, which one product finishes: atan(y / x) ~ y / x, with 1 / x from a table on x's top
# bits.  After the normalisation and the rotations x lies in [2^28 K cos(3.9e-3), 2^29.5 K)
# (K the gain below): table entries RECIP_FIRST..RECIP_LAST of 2^RECIP_SHIFT each cover it
# with a few entries to spare (tests/test_fixlib.py sweeps the edges).  Nine rotations, not
# eight: K is then within 7.4e-7 of the 16-bit constant the magnitude is scaled by (eight:
# 8.4e-6).  Within 1.0e-5 rad (9.8e-6 the worst an adversarial search found), against 6.1e-5
# for the 15 rotations it replaces.
CORDIC_STEPS = 9
RECIP_SHIFT, RECIP_SCALE = 21, 44  # entry j: 2^44 / x at the bin [j 2^21, (j + 1) 2^21)
RECIP_FIRST, RECIP_LAST = 208, 599


def cordic_reciprocals() -> list[int]:
    """2^RECIP_SCALE / x over each bin of x, at the point that halves the largest relative
    error across it (2 / (lo + hi)): within 2^RECIP_SHIFT / (2 x) = 2.4e-3 of 1 / x there.
    Every entry is below 2^16."""
    w = 2**RECIP_SHIFT
    return [round(2**RECIP_SCALE * 2 / (j * w + (j + 1) * w))
            for j in range(RECIP_FIRST, RECIP_LAST + 1)]  # fmt: skip


def cordic_turns(steps: int = CORDIC_STEPS) -> list[int]:
    """The angle the vectoring's rotations turn by, for each pattern of their directions (bit
    i set: step i turned by atan(2^-i), else by -atan(2^-i)), in radians, Q29, the sum rounded
    once."""
    steps_rad = [math.atan(2.0**-i) for i in range(steps)]
    return [round(math.fsum(a if m >> i & 1 else -a for i, a in enumerate(steps_rad)) * 2**29)
            for m in range(2**steps)]  # fmt: skip


def cordic_gain(steps: int = CORDIC_STEPS) -> float:
    """The magnitude gain of ``steps`` CORDIC rotations: prod sqrt(1 + 4^-i)."""
    return math.prod(math.sqrt(1.0 + 4.0**-i) for i in range(steps))


# A step with this many 32x32-bit product sites has them inlined (fixlib.h.j2): measured on
# the M0, 8-9 % fewer instructions in the overhead crane's steps (55 and 37 sites), 0.5 % more
# in the robot's (7-12 sites, which GCC inlines where it pays), and in SpiderCrane's (545 and
# 938 sites) 23-24 % fewer, but its step's flash would grow from 45 KB to 100 KB (jsc) and
# from 41 KB to 156 KB (dfl).  A step with more calls one function per product and shift
# instead (call_by_shift), into which the product is inlined with its shift a constant: the
# five such steps (SpiderCrane's, the general crane's DFL) took 15-18 % fewer instructions
# than with one product function called at every site, in 2 KB less flash (jsc) to 5 KB
# more (the four-cable dfl); the overhead crane's inlined steps 3-4 % more so.
PRODUCT_SITES_INLINED = range(24, 129)
PRODUCTS = {"mulr_sat": 4, "sqr_sat": 3, "mulr": 3, "sqr": 2}  # (a, [b,] s[, ctx]): arity


@functools.cache
def _product_call(prefix: str) -> re.Pattern:
    return re.compile(rf"\b{prefix}_({'|'.join(PRODUCTS)})\(")


def product_sites(lines, prefix: str) -> int:
    """The 32x32-bit product calls PREFIX_op( in these statements."""
    call = _product_call(prefix)
    return sum(len(call.findall(line)) for line in lines)


def _arguments(text: str, start: int) -> tuple[list[str], int]:
    """The comma-separated arguments of the call whose '(' ends at ``start``, and the index
    just past its ')'."""
    depth, begin, arguments = 0, start, []
    for k in range(start, len(text)):
        if text[k] == "(":
            depth += 1
        elif text[k] == "," and depth == 0:
            arguments.append(text[begin:k].strip())
            begin = k + 1
        elif text[k] == ")":
            if depth == 0:
                arguments.append(text[begin:k].strip())
                return arguments, k + 1
            depth -= 1
    raise ValueError(f"unbalanced call in {text!r}")


def call_by_shift(line: str, prefix: str, used: set[tuple[str, int]]) -> str:
    """``line`` with each product call PREFIX_op(a, [b,] s[, ctx]) made PREFIX_op_s(a, [b,]
    [ctx]), the (op, s) pairs added to ``used``.  The emitter writes s as a decimal literal;
    anything else is refused."""
    call = _product_call(prefix)
    out, pos = [], 0
    while found := call.search(line, pos):
        op = found.group(1)
        arguments, end = _arguments(line, found.end())
        arguments = [call_by_shift(a, prefix, used) for a in arguments]
        k = len(arguments) - (2 if op.endswith("_sat") else 1)
        if len(arguments) != PRODUCTS[op] or not re.fullmatch(r"[0-9]+", arguments[k]):
            raise ValueError(f"{prefix}_{op} wants {PRODUCTS[op]} arguments with a literal "
                             f"shift: {line[found.start():end]!r}")  # fmt: skip
        shift = int(arguments.pop(k))
        used.add((op, shift))
        out.append(f"{line[pos:found.start()]}{prefix}_{op}_{shift}({', '.join(arguments)})")
        pos = end
    return "".join(out) + line[pos:]


def products_by_shift(body, prefix: str):
    """The fixed step's ``body``, its product sites (step and init), and the (product, shift)
    functions it calls, in order: past PRODUCT_SITES_INLINED each call made PREFIX_op_s
    (call_by_shift), below it the body as it is and none."""
    sites = product_sites([*body.lines, *body.init_lines], prefix)
    used: set[tuple[str, int]] = set()
    if sites >= PRODUCT_SITES_INLINED.stop:
        body = dataclasses.replace(
            body, lines=[call_by_shift(line, prefix, used) for line in body.lines],
            init_lines=[call_by_shift(line, prefix, used) for line in body.init_lines])
    return body, sites, sorted(used)


def render_library(prefix: str, products: int = 0,
                   by_shift: Sequence[tuple[str, int]] = ()) -> str:  # fmt: skip
    """The fixed-point library of one controller; ``products``: its step's product sites
    (inlined where their number is in PRODUCT_SITES_INLINED); ``by_shift``: the (product,
    shift) functions, in order, a step with more calls (call_by_shift)."""
    from . import _environment

    half_inverse_gain = round(2**17 / (2 * cordic_gain()))  # 16 bits, scaled by 2^-17
    return _environment().get_template("fixlib.h.j2").render(
        inline_products=products in PRODUCT_SITES_INLINED or bool(by_shift),
        product_sites=products, by_shift=by_shift,
        product_limit=PRODUCT_SITES_INLINED.stop - 1, p=prefix, version=__version__,
        sin_table=sin_table(), atan_table=atan_table(),
        pi_q29=round(math.pi * 2**29),
        half_inverse_gain=half_inverse_gain, cordic_steps=CORDIC_STEPS,
        inverse_gain_error=abs(half_inverse_gain * 2 * cordic_gain() / 2**17 - 1),
        residual=math.atan(2.0 ** (1 - CORDIC_STEPS)), gain=cordic_gain(),
        cordic_recip=cordic_reciprocals(), recip_first=RECIP_FIRST, recip_shift=RECIP_SHIFT,
        cordic_turns=cordic_turns(),
    )
