"""The fixed-point library: each bound of issue 5 over dense sweeps against numpy."""

import math
import re

import numpy as np
import pytest

from jetgen.codegen.fixed import render_library

WRAPPERS = """
#include "tfx_fix.h"
static tfx_fix_ctx_t ctx;
int32_t w_mul(int32_t a, int32_t b, int s) { return tfx_mul(a, b, s, &ctx); }
int32_t w_div(int32_t a, int32_t b, int s) { return tfx_div(a, b, s, &ctx); }
int32_t w_add(int32_t a, int32_t b) { return tfx_add(a, b, &ctx); }
int32_t w_sin(int32_t a, int fa, int fo) { return tfx_sin(a, fa, fo, &ctx); }
int32_t w_cos(int32_t a, int fa, int fo) { return tfx_cos(a, fa, fo, &ctx); }
int32_t w_atan2(int32_t y, int32_t x, int fo) { return tfx_atan2(y, x, fo, &ctx); }
int32_t w_lin(int32_t a, int sa, int32_t b, int sb, int s)
{ return tfx_lin(a, sa, b, sb, s, &ctx); }
int32_t w_sqrt(int32_t a, int fa, int fo) { return tfx_sqrt(a, fa, fo, &ctx); }
int32_t w_floor(int32_t a, int fa, int fo) { return tfx_floor(a, fa, fo, &ctx); }
int32_t w_rnd(int32_t x, int n) { return tfx_rnd(x, n); }
int32_t w_clamp(int32_t x, int32_t limit) { return tfx_clamp(x, limit, &ctx); }
int32_t w_shl_sat(int32_t x, int n) { return tfx_shl_sat(x, n, &ctx); }
int32_t w_mulr(int32_t a, int32_t b, int s) { return tfx_mulr(a, b, s); }
int32_t w_mul16(int32_t a, int32_t b, int s) { return tfx_mul16(a, b, s); }
int32_t w_mul16_sat(int32_t a, int32_t b, int s) { return tfx_mul16_sat(a, b, s, &ctx); }
int32_t w_mul16u(int32_t a, uint32_t b, int s) { return tfx_mul16u(a, b, s); }
int32_t w_mul16u_sat(int32_t a, uint32_t b, int s) { return tfx_mul16u_sat(a, b, s, &ctx); }
int32_t w_mulc(int32_t a, int32_t c) { return tfx_mulc(a, c); }
int32_t w_sqr(int32_t a, int s) { return tfx_sqr(a, s); }
int32_t w_sqr_sat(int32_t a, int s) { return tfx_sqr_sat(a, s, &ctx); }
int32_t w_floordiv(int32_t a, uint32_t c, int s, int32_t d) { return tfx_floordiv(a, c, s, d); }
int32_t w_mulr_sat(int32_t a, int32_t b, int s) { return tfx_mulr_sat(a, b, s, &ctx); }
int32_t w_adds(int32_t a, int32_t b) { return tfx_adds(a, b, &ctx); }
int32_t w_subs(int32_t a, int32_t b) { return tfx_subs(a, b, &ctx); }
int32_t w_divr(int32_t a, int32_t b, int s, int32_t limit, int bits)
{ return tfx_divr(a, b, s, limit, bits, &ctx); }
int32_t w_sqrtr(uint32_t u, int k) { return tfx_sqrtr(u, k); }
int32_t w_atan2r(int32_t y, int32_t x) { return tfx_atan2r(y, x); }
int32_t w_polar(int32_t y, int32_t x, int32_t *mag) { return tfx_polar(y, x, mag); }
uint32_t w_turns(int32_t a, int fa) { return tfx_turns(a, fa); }
int32_t w_radians(int32_t a) { return tfx_radians(a); }
int32_t w_mulc_sat(int32_t a, int32_t c, int32_t limit) { return tfx_mulc_sat(a, c, limit, &ctx); }
int32_t w_sin32(uint32_t angle) { return tfx_sin32(angle); }
uint32_t w_sat(void) { return ctx.saturations; }
uint32_t w_divz(void) { return ctx.div_by_zero; }
uint32_t w_domain(void) { return ctx.domain; }
"""
CDEF = """
int32_t w_mul(int32_t, int32_t, int); int32_t w_div(int32_t, int32_t, int);
int32_t w_add(int32_t, int32_t); int32_t w_sin(int32_t, int, int); int32_t w_cos(int32_t, int, int);
int32_t w_atan2(int32_t, int32_t, int); int32_t w_sqrt(int32_t, int, int);
int32_t w_floor(int32_t, int, int); uint32_t w_sat(void); uint32_t w_divz(void);
int32_t w_lin(int32_t, int, int32_t, int, int);
uint32_t w_domain(void);
int32_t w_rnd(int32_t, int); int32_t w_clamp(int32_t, int32_t); int32_t w_shl_sat(int32_t, int);
int32_t w_mulr(int32_t, int32_t, int); int32_t w_mul16(int32_t, int32_t, int);
int32_t w_mul16_sat(int32_t, int32_t, int); int32_t w_mul16u(int32_t, uint32_t, int);
int32_t w_mul16u_sat(int32_t, uint32_t, int); int32_t w_mulc(int32_t, int32_t);
int32_t w_floordiv(int32_t, uint32_t, int, int32_t); int32_t w_sqr(int32_t, int);
int32_t w_sqr_sat(int32_t, int);
int32_t w_mulr_sat(int32_t, int32_t, int); int32_t w_adds(int32_t, int32_t);
int32_t w_subs(int32_t, int32_t);
int32_t w_divr(int32_t, int32_t, int, int32_t, int); int32_t w_sqrtr(uint32_t, int);
int32_t w_atan2r(int32_t, int32_t); int32_t w_polar(int32_t, int32_t, int32_t *);
uint32_t w_turns(int32_t, int); int32_t w_sin32(uint32_t);
int32_t w_radians(int32_t); int32_t w_mulc_sat(int32_t, int32_t, int32_t);
"""


# join16 and top_sat at each constant shift, as a step inlines them (their quick test of the
# top alone is made only where the shift is a constant), and at a shift known only at run time
_JOIN = "int32_t w_join16_{0}(int32_t t, int32_t r) {{ return tfx_join16(t, r, {0}, &ctx); }}\n"
_TOP = "int32_t w_top_sat_{0}(int32_t t, uint32_t l) {{ return tfx_top_sat(t, l, {0}, &ctx); }}\n"
WRAPPERS += "".join(_JOIN.format(k) for k in range(1, 16)) + "".join(
    _TOP.format(s) for s in range(17, 32)
) + """
int32_t w_join16(int32_t t, int32_t rest, int k) { return tfx_join16(t, rest, k, &ctx); }
int32_t w_top_sat(int32_t top, uint32_t low, int s) { return tfx_top_sat(top, low, s, &ctx); }
"""
CDEF += "".join(f"int32_t w_join16_{k}(int32_t, int32_t);" for k in range(1, 16)) + "".join(
    f"int32_t w_top_sat_{s}(int32_t, uint32_t);" for s in range(17, 32)
) + "int32_t w_join16(int32_t, int32_t, int); int32_t w_top_sat(int32_t, uint32_t, int);"


# undefined behaviour (an overflow, a shift out of range) aborts the run instead of passing
UBSAN = ["-fsanitize=undefined,signed-integer-overflow,shift", "-fno-sanitize-recover=all"]


@pytest.fixture(scope="module")
def fx(tmp_path_factory):
    import cffi

    work = tmp_path_factory.mktemp("fixlib")
    (work / "tfx_fix.h").write_text(render_library("tfx"))
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    ffi.set_source("_tfx", WRAPPERS, include_dirs=[str(work)],
                   extra_compile_args=["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion",
                                       "-Werror", *UBSAN],
                   extra_link_args=UBSAN)  # fmt: skip
    lib_path = ffi.compile(tmpdir=str(work))
    import importlib.util

    spec = importlib.util.spec_from_file_location("_tfx", lib_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.lib


def q(v, f):
    return int(round(v * 2**f))


def test_sin_cos_from_the_table_within_the_documented_4_7e_6_over_a_dense_sweep(fx):
    angles = np.linspace(-4 * math.pi, 4 * math.pi, 40001)
    sin_err = max(abs(fx.w_sin(q(a, 16), 16, 30) / 2**30 - math.sin(q(a, 16) / 2**16))
                  for a in angles)  # fmt: skip
    cos_err = max(abs(fx.w_cos(q(a, 16), 16, 30) / 2**30 - math.cos(q(a, 16) / 2**16))
                  for a in angles)  # fmt: skip
    # README: error 4.7e-6 (measured 4.704e-6 for both); a table, not libm
    assert 4.6e-6 < sin_err < 4.75e-6 and 4.6e-6 < cos_err < 4.75e-6


def test_atan2_by_cordic_within_the_documented_3e_5_rad_over_a_dense_sweep(fx):
    worst = 0.0
    for theta in np.linspace(-math.pi, math.pi, 7201):
        for radius in (1e-3, 0.3, 7.0, 1500.0):
            y, x = q(radius * math.sin(theta), 16), q(radius * math.cos(theta), 16)
            got = fx.w_atan2(y, x, 28) / 2**28
            want = math.atan2(y, x)
            worst = max(worst, abs(math.remainder(got - want, 2 * math.pi)))
    assert worst < 3.1e-5  # fixlib.h: "about 3e-5 rad"; measured 3.05e-5
    assert fx.w_atan2(0, 0, 28) == 0


def test_sqrt_is_exactly_rounded(fx):
    rng = np.random.default_rng(7)
    for a in [0, 1, 2, 3, 4, 65535, 65536, 2**31 - 1, *rng.integers(0, 2**31 - 1, 5000)]:
        for fa, fo in ((16, 16), (30, 15), (0, 15), (20, 24)):
            want = round(math.sqrt(int(a) * 2.0 ** (2 * fo - fa)))
            exact = math.isqrt(int(a) << (2 * fo - fa)) if 2 * fo >= fa else None
            if exact is not None:  # exact integer arithmetic decides the rounding
                n = int(a) << (2 * fo - fa)
                want = exact + (1 if n - exact * exact > exact else 0)
            if want < 2**31:
                assert fx.w_sqrt(int(a), fa, fo) == want, (a, fa, fo)
    before = fx.w_domain()
    assert fx.w_sqrt(-5, 16, 16) == 0 and fx.w_domain() == before + 1


def test_multiply_rounds_to_nearest_and_saturates(fx):
    rng = np.random.default_rng(3)
    for _ in range(5000):
        a, b = (int(v) for v in rng.integers(-(2**31), 2**31 - 1, 2))
        s = int(rng.integers(1, 40))
        exact = a * b / 2**s
        want = max(-(2**31), min(2**31 - 1, math.floor(exact + 0.5)))
        assert fx.w_mul(a, b, s) == want
    before = fx.w_sat()
    assert fx.w_mul(2**30, 2**30, 16) == 2**31 - 1 and fx.w_sat() == before + 1
    assert fx.w_add(2**31 - 1, 1) == 2**31 - 1  # saturates, never wraps
    assert fx.w_add(-(2**31), -1) == -(2**31)


def test_division_rounds_and_division_by_zero_saturates_and_counts(fx):
    rng = np.random.default_rng(5)
    for _ in range(5000):
        a = int(rng.integers(-(2**31), 2**31 - 1))
        b = int(rng.integers(-(2**20), 2**20))
        if b == 0:
            continue
        s = int(rng.integers(0, 20))
        quotient = abs(a) * 2**s / abs(b)
        magnitude = math.floor(quotient + 0.5)
        want = -magnitude if (a < 0) != (b < 0) else magnitude
        want = max(-(2**31), min(2**31 - 1, want))
        assert fx.w_div(a, b, s) == want
    before = fx.w_divz()
    assert fx.w_div(5, 0, 16) == 2**31 - 1 and fx.w_div(-5, 0, 16) == -(2**31)
    assert fx.w_div(0, 0, 16) == 0 and fx.w_divz() == before + 3


def test_aligned_sums_are_exact_then_rounded(fx):
    rng = np.random.default_rng(11)
    for _ in range(3000):
        a, b = (int(v) for v in rng.integers(-(2**31), 2**31 - 1, 2))
        sa, sb, s = (int(v) for v in rng.integers(0, 20, 3))
        exact = (a * 2**sa + b * 2**sb) / 2**s
        want = max(-(2**31), min(2**31 - 1, math.floor(exact + 0.5)))
        assert fx.w_lin(a, sa, b, sb, s) == want


def test_floor(fx):
    for v in (-2.5, -2.0, -0.25, 0.0, 0.75, 3.0, 1234.9):
        assert fx.w_floor(q(v, 16), 16, 16) == q(math.floor(v), 16)


def test_the_library_is_integer_only():
    text = render_library("x")
    assert "float" not in text and "double" not in text and "math.h" not in text
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # comments may quote real numbers
    assert not re.search(r"\b\d+\.\d*|\b\d+[eE][-+]?\d+\b", code)  # no floating literal


# -- the 32-bit helpers used where the emitter has proven the ranges ------------------------
def rounded(numerator: int, shift: int) -> int:
    """floor(numerator / 2^shift + 1/2), exactly."""
    return (numerator + (1 << (shift - 1))) >> shift if shift > 0 else numerator << -shift


def test_rounding_shift_never_overflows(fx):
    rng = np.random.default_rng(21)
    for x in [*(int(v) for v in rng.integers(-(2**31), 2**31 - 1, 3000)), 2**31 - 1, -(2**31)]:
        n = int(rng.integers(1, 32))
        assert fx.w_rnd(x, n) == rounded(x, n)


def test_32_bit_products_round_to_nearest_wherever_the_result_fits(fx):
    rng = np.random.default_rng(22)
    checked = 0
    while checked < 20000:
        a, b = (int(v) for v in rng.integers(-(2**31) + 1, 2**31 - 1, 2))
        if rng.random() < 0.3:
            b >>= int(rng.integers(0, 31))
        s = int(rng.integers(1, 63))
        want = rounded(a * b, s)
        if abs(want) < 2**31 - 1:
            assert fx.w_mulr(a, b, s) == want, (a, b, s)
            checked += 1
    while checked < 40000:  # one operand within 2^15: two 16-bit partial products
        a = int(rng.integers(-(2**31), 2**31 - 1))
        b = int(rng.integers(-(2**15), 2**15))
        s = int(rng.integers(16, 47))
        want = rounded(a * b, s)
        if abs(want) < 2**31 - 1:
            assert fx.w_mul16(a, b, s) == want, (a, b, s)
            checked += 1


def test_16_bit_factor_products_round_exactly_and_saturate_where_they_do_not_fit(fx):
    """A 16-bit parameter (signed, |b| <= 2^15) or a constant's 16 significant bits (unsigned,
    b < 2^16): two MULS, exactly rounded; below s = 16 the result can exceed int32 and then
    saturates to +-INT32_MAX, counted."""
    rng = np.random.default_rng(28)
    edges = [-(2**31), 2**31 - 1, -1, 0, 1]
    for signed, low, high, (short, long) in (
        (True, -(2**15), 2**15, (fx.w_mul16_sat, fx.w_mul16)),
        (False, 0, 2**16 - 1, (fx.w_mul16u_sat, fx.w_mul16u)),
    ):
        for k in range(20000):
            a = edges[k] if k < len(edges) else int(rng.integers(-(2**31), 2**31 - 1))
            b = (low, high)[k % 2] if k < 20 else int(rng.integers(low, high + 1))
            s = int(rng.integers(1, 47))
            exact = rounded(a * b, s)
            want = max(-(2**31) + 1, min(2**31 - 1, exact))
            before = fx.w_sat()
            if s >= 16:
                # cannot overflow: |a b| 2^-s <= 2^30 (2^31 - 2^15 for b < 2^16 at s = 16)
                assert abs(exact) <= (2**30 + 1 if signed or s > 16 else 2**31 - 2**15)
                assert long(a, b, s) == want, (signed, a, b, s)
            else:
                assert short(a, b, s) == want, (signed, a, b, s)
            assert fx.w_sat() == before + (exact != want), (signed, a, b, s)
    assert fx.w_mulc(-3, 715827882) == -2147483646  # a constant factor stays one product


def test_a_binary_angle_reads_into_radians_within_its_documented_339_units(fx):
    """a pi/4 (Q29 radians of a binary angle) from two MULS and a shift: within 339 units,
    6.3e-7 rad, over every int32 edge and a dense sweep; the bound is nearly reached at the
    ends."""
    rng = np.random.default_rng(31)
    angles = [-(2**31), -(2**31) + 1, -1, 0, 1, 2**31 - 1, 2**30, -(2**30)]
    angles += [int(a) for a in rng.integers(-(2**31), 2**31, 200000)]
    worst = max(abs(fx.w_radians(a) - a * math.pi / 4) for a in angles)
    assert worst <= 339
    assert worst > 300  # the documented figure is the real one, not a loose bound


def test_a_binary_angle_reads_into_radians_never_beyond_pi_so_the_wrap_keeps_it(fx):
    """Every binary angle, [-pi, pi), reads into [-PI, PI) with PI = round(pi 2^29): the
    heading error's wrap keeps it where it is.  (The angle -pi once read as -pi - 1.3e-6,
    which the wrap turned into +pi: the robot started on the cut, Tables 4.7 and 4.8, turned
    the other way than the Python controller.)  Checked over the 2^20 angles next to each
    end, where the error is largest, and a sweep."""
    pi29 = round(math.pi * 2**29)
    rng = np.random.default_rng(33)
    ends = [*range(-(2**31), -(2**31) + 2**20, 97), *range(2**31 - 2**20, 2**31, 89),
            -(2**31), 2**31 - 1]
    for a in ends + [int(a) for a in rng.integers(-(2**31), 2**31, 20000)]:
        assert -pi29 <= fx.w_radians(a) < pi29, a
    assert fx.w_radians(-(2**31)) > -pi29  # inside, as -pi in double (math.pi < pi)


def test_an_integer_times_a_constant_is_exact_or_saturates_counted(fx):
    """mulc_sat: a turn counter times 2 pi in its format: a c where |a| <= INT32_MAX / |c|,
    else +-INT32_MAX with the saturation counted."""
    rng = np.random.default_rng(32)
    for c in (421657428, -421657428, 843314857, 3, -(2**30)):
        limit = (2**31 - 1) // abs(c)
        for a in [-(2**31), -limit - 1, -limit, -1, 0, 1, limit, limit + 1, 2**31 - 1,
                  *(int(v) for v in rng.integers(-2 * limit - 2, 2 * limit + 3, 200))]:
            before = fx.w_sat()
            got = fx.w_mulc_sat(a, c, limit)
            if abs(a) <= limit:
                assert got == a * c and fx.w_sat() == before, (a, c)
            else:
                assert got == (2**31 - 1) * (1 if (a > 0) == (c > 0) else -1), (a, c)
                assert fx.w_sat() == before + 1, (a, c)


def test_floor_division_by_a_constant_is_exact(fx):
    """floor(a / d) from a 16-bit reciprocal and one correction, as the emitter uses it for
    floor(x c) (the wrap of an angle: d = 2 pi in x's format)."""
    rng = np.random.default_rng(29)
    for d in (421657428, 3, 65537, 2**20 + 1, 1686629713 // 7, 999_999_937):
        e = 15 - math.floor(math.log2(1 / d))
        c = round(2.0**e / d)
        if c >= 2**16:
            c, e = round(2.0 ** (e - 1) / d), e - 1
        top = min(2**31 - 1 - d, d * (2**15 - 2))
        values = [0, 1, -1, d, -d, d - 1, -d + 1, top, -top]
        values += [int(v) for v in rng.integers(-top, top + 1, 3000)]
        for a in values:
            assert fx.w_floordiv(a, c, e, d) == a // d, (a, d)


def test_squares_round_exactly_and_saturate_like_products(fx):
    rng = np.random.default_rng(30)
    values = [-(2**31), 2**31 - 1, -(2**31) + 1, 65535, -65536, 46341, -46341, 0, 1, -1]
    values += [int(v) >> int(rng.integers(0, 31)) for v in rng.integers(-(2**31), 2**31, 20000)]
    for k, a in enumerate(values):
        s = k % 62 + 1
        exact = rounded(a * a, s)
        want = min(2**31 - 1, exact)
        before = fx.w_sat()
        assert fx.w_sqr_sat(a, s) == want == fx.w_mulr_sat(a, a, s), (a, s)
        assert fx.w_sat() == before + 2 * (exact != want)
        if exact < 2**31 - 1:
            assert fx.w_sqr(a, s) == exact == fx.w_mulr(a, a, s), (a, s)


def test_32_bit_division_rounds_saturates_to_its_limit_and_counts(fx):
    rng = np.random.default_rng(23)
    for _ in range(20000):
        a = int(rng.integers(-(2**31) + 1, 2**31 - 1))
        b = int(rng.integers(-(2**31) + 1, 2**31 - 1)) >> int(rng.integers(0, 31))
        if b == 0:
            continue
        bits = int(rng.integers(8, 32))
        limit = int(rng.integers(1, 2**bits)) if bits < 31 else 2**31 - 1
        s = int(rng.integers(0, min(62, bits + 31)))
        magnitude = (abs(a) * 2**s + abs(b) // 2) // abs(b)  # round half up
        want = min(magnitude, limit)
        want = -want if (a < 0) != (b < 0) else want
        before = fx.w_sat()
        assert fx.w_divr(a, b, s, limit, bits) == want, (a, b, s, limit, bits)
        assert fx.w_sat() == before + (magnitude > limit)
    before = fx.w_divz()
    assert fx.w_divr(5, 0, 3, 1000, 10) == 1000 and fx.w_divr(-5, 0, 3, 1000, 10) == -1000
    assert fx.w_divr(0, 0, 3, 1000, 10) == 0 and fx.w_divz() == before + 3


def test_32_bit_square_root_is_exactly_rounded(fx):
    import math as m

    rng = np.random.default_rng(24)
    for _ in range(20000):
        u = int(rng.integers(0, 2**32)) >> int(rng.integers(0, 32))
        k = int(rng.integers(0, 13))
        n = u * 4**k
        r = m.isqrt(n)
        want = r + 1 if n - r * r > r else r  # nearest: sqrt(n) > r + 1/2 iff n > r^2 + r
        assert fx.w_sqrtr(u, k) == want, (u, k)


def test_cordic_atan2_in_radians_within_the_documented_1e_5_rad_over_a_dense_sweep(fx):
    worst = 0.0
    for r in (1, 37, 2**12, 2**20 + 3, 2**29, 2**31 - 2):
        for t in np.linspace(-np.pi, np.pi, 1001):
            y, x = int(round(r * np.sin(t))), int(round(r * np.cos(t)))
            if x == 0 and y == 0:
                continue
            got = fx.w_atan2r(y, x) / 2**29  # no wrap: the result stays in [-pi, pi] + error
            err = abs(got - np.arctan2(y, x))
            worst = max(worst, err if r > 2**10 else 0.0)  # tiny vectors: their own rounding
    # README: 1.0e-5 rad, below the 1e-4 asked (the reciprocal table's 9.3e-6 and y's rounding
    # 5.8e-7): 4.75e-6 measured here; the next test has the worst inputs found
    assert worst < 1.0e-5
    assert fx.w_atan2r(0, 0) == 0
    assert abs(fx.w_atan2r(0, -5) / 2**29 - np.pi) < 1e-4  # the negative x axis is +pi


def test_the_vectorings_turn_table_holds_each_pattern_of_directions_to_half_a_unit():
    """Entry m of the table the vectoring reads its angle from: turning step i the other way
    moves it by 2 atan(2^-i) (Q29, within the two entries' rounding), all steps one way is
    +-sum atan(2^-i), and each entry is within half a unit of its exact sum."""
    from jetgen.codegen.fixed import CORDIC_STEPS, cordic_turns

    table = cordic_turns()
    steps = [math.atan(2.0**-i) * 2**29 for i in range(CORDIC_STEPS)]
    assert len(table) == 2**CORDIC_STEPS
    assert abs(table[-1] - sum(steps)) <= 0.5 and abs(table[0] + sum(steps)) <= 0.5
    for m, angle in enumerate(table):
        exact = sum(a if m >> i & 1 else -a for i, a in enumerate(steps))
        assert abs(angle - exact) <= 0.5 + 1e-6, (m, angle, exact)
        for i, a in enumerate(steps):
            if not m >> i & 1:
                assert abs(table[m | 1 << i] - angle - 2 * a) <= 1.0 + 1e-6, (m, i)


def test_the_cordic_reciprocal_table_covers_the_shortest_and_the_longest_normalised_vector(fx):
    """After the normalisation a vector's length lies in [2^28, 2^29.5): the shortest (one
    component at 2^28, or 2^29 halved) and the longest (both components just below 2^29, at
    every scale that normalises onto them) index the reciprocal table's lowest and highest
    bins.  Under UBSan a read beyond the table aborts; the angle stays within its bound."""
    import cffi

    mag = cffi.FFI().new("int32_t *")
    edges = [2**28, 2**28 + 1, 2**29, 2**29 - 1, 2**30 - 1, 2**30, 2**31 - 1]
    worst = 0.0
    # an adversarial search's worst (a review): x at the low edge of a bin, the angle left
    # after the rotations near its 3.9e-3 rad
    for y, x in ((-271189014, 6140470), (-10279338, 268507200)):
        worst = max(worst, abs(fx.w_polar(y, x, mag) / 2**29 - np.arctan2(y, x)))
    assert worst > 9.7e-6
    for a in edges:
        for b in (0, 1, 2**14, a // 2, a - 1, a):
            for y, x in ((b, a), (a, b), (-b, a), (a, -b), (-a, -b), (-b, -a), (b, -a), (-a, b)):
                angle = fx.w_polar(y, x, mag)
                worst = max(worst, abs(angle / 2**29 - np.arctan2(y, x)))
                assert abs(mag[0] - np.hypot(x, y) / 2) <= 4 + 2e-6 * np.hypot(x, y), (y, x)
    assert worst < 1.0e-5


def test_polar_gives_atan2_and_half_the_magnitude_from_one_cordic(fx):
    """hypot within 8e-7 of itself (the 16-bit inverse gain: 7.4e-7; 7.44e-7 here, 7.64e-7 over
    random vectors) plus a few units of the last place; the angle is atan2r's, bit for bit."""
    import cffi

    mag = cffi.FFI().new("int32_t *")
    worst_angle = worst_magnitude = 0.0
    for r in (1, 37, 2**12, 2**20 + 3, 2**29, 2**31 - 2):
        for t in np.linspace(-np.pi, np.pi, 1001):
            y, x = int(round(r * np.sin(t))), int(round(r * np.cos(t)))
            if x == 0 and y == 0:
                continue
            angle = fx.w_polar(y, x, mag)
            assert angle == fx.w_atan2r(y, x)
            worst_angle = max(worst_angle, abs(angle / 2**29 - np.arctan2(y, x)) if r > 2**10
                              else 0.0)  # fmt: skip
            half = np.hypot(x, y) / 2
            worst_magnitude = max(worst_magnitude, (abs(mag[0] - half) - 4) / half)
    assert worst_angle < 1e-4
    assert worst_magnitude < 8e-7
    assert fx.w_polar(0, 0, mag) == 0 and mag[0] == 0


def test_binary_angles_and_the_32_bit_table_sine_within_the_documented_4_7e_6(fx):
    a = np.linspace(-40.0, 40.0, 40001)
    f = 25
    got = np.array([fx.w_sin32(fx.w_turns(q(v, f), f)) for v in a]) / 2**30
    assert np.max(np.abs(got - np.sin(a))) < 4.75e-6  # measured 4.72e-6
    for v in a[:2000]:  # exactly the rounded product with round(2^32 / (2 pi)), mod 2^32
        assert fx.w_turns(q(v, f), f) == rounded(q(v, f) * 683565276, f) % 2**32


def test_clamp_and_saturating_left_shift_count(fx):
    before = fx.w_sat()
    assert fx.w_clamp(500, 100) == 100 and fx.w_clamp(-500, 100) == -100
    assert fx.w_clamp(50, 100) == 50 and fx.w_sat() == before + 2
    assert fx.w_shl_sat(2**20, 12) == 2**31 - 1 and fx.w_shl_sat(-(2**20), 12) == -(2**31) + 1
    assert fx.w_shl_sat(3, 4) == 48 and fx.w_sat() == before + 4



def test_saturating_32_bit_product_rounds_and_counts_what_does_not_fit(fx):
    rng = np.random.default_rng(26)
    for _ in range(20000):
        a, b = (int(v) for v in rng.integers(-(2**31) + 1, 2**31 - 1, 2))
        s = int(rng.integers(1, 63))
        exact = rounded(a * b, s)
        want = max(-(2**31) + 1, min(2**31 - 1, exact))
        before = fx.w_sat()
        assert fx.w_mulr_sat(a, b, s) == want, (a, b, s)
        assert fx.w_sat() == before + (exact != want)


def test_products_next_to_the_edge_of_int32_round_and_saturate_exactly(fx):
    """Products whose rounded result lies within a few units of +-INT32_MAX, at every shift (and
    with a 16-bit factor, below 16): where random operands almost never land, and where the
    saturation bounds must be exact."""
    rng = np.random.default_rng(27)

    def saturating(product, a, b, s):  # rounded and saturated to +-INT32_MAX, counted
        exact = rounded(a * b, s)
        want = max(-(2**31) + 1, min(2**31 - 1, exact))
        before = fx.w_sat()
        assert product(a, b, s) == want, (product, a, b, s)
        assert fx.w_sat() == before + (exact != want), (product, a, b, s)
        return exact

    def near(target, b, s, spread):  # the factors a whose product with b lies near target
        centre = round(target * 2**s / b)
        return [a for a in range(centre - spread, centre + spread + 1) if -(2**31) <= a < 2**31]

    edges = (2**31 - 1, 2**31, -(2**31) + 1, -(2**31))
    for s in range(1, 63):
        for target in edges:
            for _ in range(12):
                b = int(rng.integers(2**16, 2**31 - 1)) * int(rng.choice([-1, 1]))
                for a in near(target, b, s, 2):
                    exact = saturating(fx.w_mulr_sat, a, b, s)
                    if abs(exact) < 2**31 - 1:
                        assert fx.w_mulr(a, b, s) == exact, (a, b, s)
        for a in (-(2**31), 2**31 - 1):  # the extremes, against the extremes
            for b in (-(2**31), -(2**16) - 1, -1, 1, 2**16, 2**31 - 1):
                saturating(fx.w_mulr_sat, a, b, s)
        if s > 15:
            continue
        for target in edges:  # a 16-bit factor
            for signed, low, high, short in ((True, -(2**15), 2**15, fx.w_mul16_sat),
                                             (False, 1, 2**16 - 1, fx.w_mul16u_sat)):  # fmt: skip
                for _ in range(12):
                    b = int(rng.integers(max(low, 1), high + 1)) * int(
                        rng.choice([-1, 1]) if signed else 1)  # fmt: skip
                    for a in near(target, b, s, 3):
                        saturating(short, a, b, s)


def test_a_top_joined_to_its_rounded_rest_fits_or_saturates_exactly_at_every_edge(fx):
    """t 2^k + rest, as the saturating products finish: where k is a constant, a test of t
    alone (|t| within 2^(30-k)) decides that it fits, the exact test decides beyond. Every t
    within 3 of each end of that range, of +-2^(31-k) and of the largest top that fits
    whatever the rest, with the rests that move the result most, against exact integers, at
    each constant k and at k known only at run time: the value where it fits, else
    +-INT32_MAX, counted."""
    rng = np.random.default_rng(29)

    def check(got, exact):
        want = max(-(2**31) + 1, min(2**31 - 1, exact))
        assert got == want, (got, exact)
        return exact != want

    for k in range(1, 16):  # join16: 0 <= rest <= 2^k
        constant = getattr(fx, f"w_join16_{k}")
        for centre in (-(2 ** (31 - k)), -(2 ** (30 - k)), 2 ** (30 - k), 2 ** (31 - k)):
            for t in range(centre - 3, centre + 4):
                for rest in (0, 1, 2**k - 1, 2**k):
                    for join in (constant, lambda t, rest, k=k: fx.w_join16(t, rest, k)):
                        before = fx.w_sat()
                        flagged = check(join(t, rest), t * 2**k + rest)
                        assert fx.w_sat() == before + flagged, (t, rest, k)
    for s in range(17, 32):  # top_sat: rest = round(low 2^(16-s)) < 2^17, k = 32 - s, where
        k = 32 - s  # low < 3 2^16 (what mul_top and sqr_top leave)
        lows = [0, 2 ** (s - 17) - 1, 2 ** (s - 17), 3 * 2**16 - 1,
                *(int(v) for v in rng.integers(0, 3 * 2**16, 4))]  # fmt: skip
        for centre in (-(2 ** (31 - k)), -(2 ** (30 - k)), 2 ** (30 - k),
                       2 ** (31 - k) - 2 ** (17 - k), 2 ** (31 - k)):  # fmt: skip
            for top in range(centre - 3, centre + 4):
                for low in lows:
                    rest = (low + 2 ** (s - 17)) >> (s - 16)
                    for top_sat in (getattr(fx, f"w_top_sat_{s}"),
                                    lambda top, low, s=s: fx.w_top_sat(top, low, s)):  # fmt: skip
                        before = fx.w_sat()
                        flagged = check(top_sat(top, low), top * 2**k + rest)
                        assert fx.w_sat() == before + flagged, (top, low, s)


def test_32_bit_saturating_sums_count_and_never_wrap(fx):
    rng = np.random.default_rng(27)
    values = [*(int(v) for v in rng.integers(-(2**31), 2**31 - 1, 4000)), -(2**31), 2**31 - 1, 0]
    for a, b in zip(values, values[::-1], strict=True):
        for op, exact in ((fx.w_adds, a + b), (fx.w_subs, a - b)):
            before = fx.w_sat()
            overflow = not -(2**31) <= exact < 2**31  # INT32_MIN itself is a result
            assert op(a, b) == (max(-(2**31) + 1, min(2**31 - 1, exact)) if overflow else exact)
            assert fx.w_sat() == before + overflow, (a, b)
    assert fx.w_adds(-(2**30), -(2**30)) == -(2**31) and fx.w_subs(-(2**30), 2**30) == -(2**31)


def _run_on_the_m0(tmp_path, source, optimisation, mark):
    """Build ``source`` with the library as firmware at ``optimisation``, check that its
    disassembly holds the Thumb path (``mark``), run it under QEMU and give what it wrote."""
    import subprocess

    from jetgen.count import ARM_FLAGS, FIRMWARE, QEMU

    # INT32_MIN is written as an expression a C compiler reads as int32
    source = source.replace(str(-(2**31)), "(-2147483647 - 1)")
    (tmp_path / "tfx_fix.h").write_text(render_library("tfx"))
    (tmp_path / "main.c").write_text(source)
    elf = tmp_path / "main.elf"
    flags = [f for f in ARM_FLAGS if not f.startswith("-O")]
    subprocess.run(["arm-none-eabi-gcc", *flags, optimisation, "-Wall", "-Wextra", "-Wconversion",
                    "-Werror", f"-T{FIRMWARE / 'microbit.ld'}", f"-I{FIRMWARE}", f"-I{tmp_path}",
                    str(tmp_path / "main.c"), str(FIRMWARE / "startup.c"),
                    str(FIRMWARE / "semihost.c"), "-o", str(elf)],
                   check=True, capture_output=True)  # fmt: skip
    disassembly = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], check=True,
                                 capture_output=True, text=True).stdout  # fmt: skip
    assert re.search(mark, disassembly), "the Thumb path is not in the firmware"
    ran = subprocess.run([*QEMU, "-kernel", str(elf)], capture_output=True, text=True, timeout=60)
    text = ran.stdout + ran.stderr  # semihosting text arrives on stderr
    assert ran.returncode == 0, text[:300]
    return text


# The Cortex-M0 takes its own path for these sums (the processor's overflow flag, in inline
# assembly): the same pairs, run on it under QEMU, against the exact results.
M0_SUMS = r"""
#include <stdint.h>
#include "semihost.h"
#include "tfx_fix.h"
typedef char tfx_thumb_path_check[TFX_THUMB_FLAGS == 1 ? 1 : -1]; /* the path under test */
static const int32_t A[%(n)d] = { %(a)s };
static const int32_t B[%(n)d] = { %(b)s };
static const int32_t SUM[%(n)d] = { %(sum)s };
static const int32_t DIFFERENCE[%(n)d] = { %(difference)s };
/* bit 0: the sum saturates, bit 1: the difference */
static const uint8_t SATURATED[%(n)d] = { %(saturated)s };
int main(void)
{
    static tfx_fix_ctx_t ctx;
    uint32_t k, before, wrong = 0u;
    int32_t r;
    for (k = 0u; k < %(n)du; ++k) {
        before = ctx.saturations;
        r = tfx_adds(A[k], B[k], &ctx);
        if (r != SUM[k] || ctx.saturations - before != (SATURATED[k] & 1u)) {
            sh_write("adds wrong at ");
            sh_write_u32(k);
            sh_write("\n");
            ++wrong;
        }
        before = ctx.saturations;
        r = tfx_subs(A[k], B[k], &ctx);
        if (r != DIFFERENCE[k] || ctx.saturations - before != (SATURATED[k] >> 1)) {
            sh_write("subs wrong at ");
            sh_write_u32(k);
            sh_write("\n");
            ++wrong;
        }
    }
    sh_write("wrong ");
    sh_write_u32(wrong);
    sh_write(" saturations ");
    sh_write_u32(ctx.saturations);
    sh_write("\n");
    sh_exit(0);
    return 0;
}
"""


@pytest.mark.parametrize("optimisation", ["-O2", "-O0"])
def test_saturating_sums_on_the_cortex_m0_use_the_overflow_flag_and_agree_exactly(
        tmp_path, optimisation):  # fmt: skip
    top, bottom = 2**31 - 1, -(2**31)

    def saturated(exact):  # INT32_MIN itself is a result
        return exact if bottom <= exact <= top else max(bottom + 1, min(top, exact))

    rng = np.random.default_rng(28)
    a = [int(v) for v in rng.integers(bottom, top, 3000)]
    b = [int(v) for v in rng.integers(bottom, top, 3000)]
    edges = [(top, 1), (top, 0), (bottom + 1, -1), (bottom, -1), (bottom, 1), (0, bottom),
             (-1, bottom), (-(2**30), -(2**30)), (2**30, 2**30), (top, top), (bottom, bottom),
             (-(2**30), 2**30), (top, -1), (1, top)]  # fmt: skip
    for x, y in edges:
        a += [x, y]
        b += [y, x]
    sums = [x + y for x, y in zip(a, b, strict=True)]
    differences = [x - y for x, y in zip(a, b, strict=True)]
    over = [(not bottom <= s <= top) + 2 * (not bottom <= d <= top)
            for s, d in zip(sums, differences, strict=True)]  # fmt: skip
    words = {"n": len(a), "a": ", ".join(map(str, a)), "b": ", ".join(map(str, b)),
             "sum": ", ".join(str(saturated(s)) for s in sums),
             "difference": ", ".join(str(saturated(d)) for d in differences),
             "saturated": ", ".join(map(str, over))}  # fmt: skip
    text = _run_on_the_m0(tmp_path, M0_SUMS % words, optimisation, r"\sbvc(\.n)?\s")
    expected = sum(over[k] & 1 for k in range(len(a))) + sum(over[k] >> 1 for k in range(len(a)))
    assert f"wrong 0 saturations {expected}\n" in text, text[:500]


# The division's quotient bits past the numerator's come from the carry on the M0 (inline
# assembly): quotients with the shift, limit and width as arguments, and as the constants a
# step inlines (the robot's 18-bit quotients, a crane's 26-bit reciprocals), against the
# exact ones.
M0_DIVISIONS = r"""
#include <stdint.h>
#include "semihost.h"
#include "tfx_fix.h"
typedef char tfx_thumb_path_check[TFX_THUMB_FLAGS == 1 ? 1 : -1]; /* the path under test */
static const int32_t A[%(n)d] = { %(a)s };
static const int32_t B[%(n)d] = { %(b)s };
static const int8_t S[%(n)d] = { %(s)s };
static const int8_t BITS[%(n)d] = { %(bits)s };
static const int32_t LIMIT[%(n)d] = { %(limit)s };
static const int32_t QUOTIENT[%(n)d] = { %(quotient)s };
static const int32_t ROBOT[%(n)d] = { %(robot)s };
static const int32_t RECIPROCAL[%(n)d] = { %(reciprocal)s };
static void check(uint32_t k, int32_t got, int32_t want, const char *what)
{
    if (got != want) {
        sh_write(what);
        sh_write(" wrong at ");
        sh_write_u32(k);
        sh_write("\n");
    }
}
int main(void)
{
    static tfx_fix_ctx_t ctx;
    uint32_t k;
    for (k = 0u; k < %(n)du; ++k) {
        check(k, tfx_divr(A[k], B[k], S[k], LIMIT[k], BITS[k], &ctx), QUOTIENT[k], "divr");
        check(k, tfx_divr(A[k], B[k], 12, 148079, 18, &ctx), ROBOT[k], "robot");
        check(k, tfx_divr(1, B[k], 36, 33554432, 26, &ctx), RECIPROCAL[k], "reciprocal");
    }
    sh_write("saturations ");
    sh_write_u32(ctx.saturations);
    sh_write(" divisions by zero ");
    sh_write_u32(ctx.div_by_zero);
    sh_write("\n");
    sh_exit(0);
    return 0;
}
"""


@pytest.mark.parametrize("optimisation", ["-O2", "-O0"])
def test_division_on_the_cortex_m0_takes_its_quotient_bits_from_the_carry_and_agrees_exactly(
        tmp_path, optimisation):  # fmt: skip
    def divided(a, b, s, limit):  # round half up on the magnitude, saturated and counted
        if b == 0:
            return (limit if a > 0 else -limit if a < 0 else 0), 0
        magnitude = (abs(a) * 2**s + abs(b) // 2) // abs(b)
        q = min(magnitude, limit)
        return (-q if (a < 0) != (b < 0) else q), int(magnitude > limit)

    rng = np.random.default_rng(29)
    n = 1500
    a = [int(v) for v in rng.integers(-(2**31) + 1, 2**31 - 1, n)]
    b = [int(v) >> int(k) for v, k in zip(rng.integers(-(2**31) + 1, 2**31 - 1, n),
                                          rng.integers(0, 31, n), strict=True)]  # fmt: skip
    b[:6] = [0, 1, -1, 2**31 - 1, -(2**31), 3]  # INT32_MIN: |b| = 2^31
    # small numerators over small divisors times powers of two: among their quotients the
    # ones that end within the bits, where the remainder reaches the divisor (r == d)
    small = [int(v) for v in rng.integers(-1000, 1000, 300)]
    a[6:306] = small
    b[6:306] = [x * 2 ** int(j) or 1 for x, j in zip(small[::-1], rng.integers(0, 12, 300),
                                                     strict=True)]  # fmt: skip
    bits = [int(v) for v in rng.integers(8, 32, n)]
    limit = [int(rng.integers(1, 2**w)) if w < 31 else 2**31 - 1 for w in bits]
    s = [int(rng.integers(0, min(62, w + 31))) for w in bits]
    s[:3] = [0, bits[1] + 5, bits[2] - 1]
    results = [divided(*args) for args in zip(a, b, s, limit, strict=True)]
    robot = [divided(x, y, 12, 148079) for x, y in zip(a, b, strict=True)]
    reciprocal = [divided(1, y, 36, 33554432) for y in b]
    words = {"n": n, "a": ", ".join(map(str, a)), "b": ", ".join(map(str, b)),
             "s": ", ".join(map(str, s)), "bits": ", ".join(map(str, bits)),
             "limit": ", ".join(map(str, limit)),
             "quotient": ", ".join(str(q) for q, _ in results),
             "robot": ", ".join(str(q) for q, _ in robot),
             "reciprocal": ", ".join(str(q) for q, _ in reciprocal)}  # fmt: skip
    text = _run_on_the_m0(tmp_path, M0_DIVISIONS % words, optimisation,
                          r"\sadcs\s+(r\d), \1\n")  # fmt: skip
    assert "wrong" not in text, text[:500]
    saturations = sum(c for group in (results, robot, reciprocal) for _, c in group)
    assert f"saturations {saturations} divisions by zero {3 * b.count(0)}\n" in text, text[:500]


def test_a_step_with_many_products_calls_one_function_per_product_and_shift():
    """Past PRODUCT_SITES_INLINED a product's literal shift moves into the name of the
    function called (nested calls included, mul16 left alone, anything but a literal shift
    refused), and each step's header defines exactly the ones its step calls; a step with
    fewer sites keeps the generic calls."""
    from pathlib import Path

    from jetgen.codegen.fixed import PRODUCT_SITES_INLINED, call_by_shift, product_sites

    used = set()
    line = ("v3 = p_mulr_sat(v1, p_sqr((v2 == INT32_MIN ? -INT32_MAX : v2), 20), 28, &ctx)"
            " + p_mul16(v4, v5, 20) + p_sqr_sat(v6, 31, &rctx) - p_mulr(v7, v8, 17);")  # fmt: skip
    assert product_sites([line], "p") == 4
    assert call_by_shift(line, "p", used) == (
        "v3 = p_mulr_sat_28(v1, p_sqr_20((v2 == INT32_MIN ? -INT32_MAX : v2)), &ctx)"
        " + p_mul16(v4, v5, 20) + p_sqr_sat_31(v6, &rctx) - p_mulr_17(v7, v8);")  # fmt: skip
    assert used == {("mulr_sat", 28), ("sqr", 20), ("sqr_sat", 31), ("mulr", 17)}
    other = "x = top_mulr(a, b, 3) + q_sqr(c, 2);"
    assert call_by_shift(other, "p", used) == other and product_sites([other], "p") == 0
    for wrong in ("p_mulr(a, b, s)", "p_sqr(a, -1)", "p_sqr_sat(a, 3)", "p_mulr(a, b, 1_0)"):
        with pytest.raises(ValueError, match="literal shift"):
            call_by_shift(wrong, "p", used)

    generated = Path(__file__).resolve().parents[1] / "generated"
    called = re.compile(r"\b(\w+_(?:mulr_sat|sqr_sat|mulr|sqr))(_\d+)?\(")
    kinds = set()
    for directory in sorted(generated.glob("*/*/fixed")):
        c = next(directory.glob("*[a-z].c")).read_text()
        header = next(directory.glob("*_fix.h")).read_text()
        sites = called.findall(c)
        many = len(sites) >= PRODUCT_SITES_INLINED.stop
        kinds.add(many)
        assert all(bool(shift) == many for _, shift in sites), directory
        defined = set(re.findall(r"_OUTLINED int32_t (\w+_\d+)\(", header))
        assert defined == ({name + shift for name, shift in sites} if many else set()), directory
    assert kinds == {True, False}


def test_field_values_round_trip_through_their_physical_values():
    """to_field / from_field, the conversions CStep and the firmware tools use: a binary
    angle holds an angle modulo one turn (2 pi / 2^32 per unit), a Qf field v 2^f."""
    from jetgen.codegen.fixemit import TURNS, from_field, to_field

    for angle in (0.0, 1.0, -2.5, math.pi - 1e-6, 50.0, -123.4):
        back = from_field(to_field(angle, TURNS), TURNS)
        assert math.remainder(back - angle, 2 * math.pi) == pytest.approx(0.0, abs=2e-9)
    assert from_field(to_field(math.pi / 2, TURNS), TURNS) == pytest.approx(math.pi / 2, abs=2e-9)
    for value, f in ((1.25, 16), (-3.0, 29), (1e-3, 30)):
        assert from_field(to_field(value, f), f) == pytest.approx(value, abs=2.0**-f)
