"""The contract of the generated C, in every variant of every controller of every system.

README, "The contract": no heap, no globals; a NaN or infinite measurement is refused with
0x100, a zero command and the state unchanged; a non-finite parameter with 0x200 from
init/reset; a non-finite result with 0x400; the fixed variant counts what it saturates
(0x1000) and flags a division by zero (0x800); ``reset`` after a parameter change is a
fresh ``init`` (including the ``derived_k`` fields the fixed step reads).
"""

import math
import re
import subprocess

import numpy as np
import pytest

from jetgen import checkc, systems
from jetgen.codegen import all_targets, default_out, prefix_of
from jetgen.errors import JetgenError
from jetgen.flatsys import controller_scenarios
from jetgen.sil import CStep
from jetgen.sim import PythonStep, prepare

TARGETS = all_targets()
BAD_MEASUREMENT, BAD_PARAMS, BAD_RESULT = 0x100, 0x200, 0x400
DIV_BY_ZERO, SATURATED, LIMITED, INPUT_RANGE = 0x800, 0x1000, 0x2000, 0x4000
# Bits that say the step failed; SATURATED and LIMITED report an output that is still valid.
ERRORS = BAD_MEASUREMENT | BAD_PARAMS | BAD_RESULT | DIV_BY_ZERO | INPUT_RANGE
# What a step may call: libm's functions for double and float, nothing for fixed.
LIBM_NAMES = ("sin", "cos", "sincos", "atan2", "sqrt", "floor", "hypot", "remainder", "fmod",
              "fabs", "fmin", "fmax", "exp", "log", "pow", "tan", "atan", "asin", "acos", "ceil",
              "round", "trunc", "tanh")  # fmt: skip
LIBM = {f + s for f in LIBM_NAMES for s in ("", "f")}
ALLOCATION = {"malloc", "calloc", "realloc", "free", "alloca", "aligned_alloc"}


def _ids(targets):
    return ["/".join(t) for t in targets]


class Recorder(CStep):
    """CStep that keeps the (measurement, reference) pairs of a short closed loop."""

    inputs: list = []

    def step(self, meas, ref):
        Recorder.inputs.append((np.array(meas, float), np.array(ref, float)))
        return super().step(meas, ref)


def _c(system_name, controller_name, variant, **values):
    """A CStep of the committed C at the first scenario meant for the controller, and the
    inputs of its first closed-loop samples."""
    system = systems.get(system_name)
    scenario = controller_scenarios(system, controller_name)[0].name
    run = prepare(system, controller_name, scenario, values)
    Recorder.inputs = []

    def factory(controller, h, method, v):
        return Recorder(controller, h, method, v, variant)

    run.simulate(5 * system.period, period=system.period, implementation=factory)
    inputs = list(Recorder.inputs)
    return run, CStep(run.controller, system.period, "euler", run.values, variant), inputs


@pytest.mark.parametrize("system_name, controller_name, variant", TARGETS, ids=_ids(TARGETS))
def test_no_heap_no_globals_and_no_call_but_libm(system_name, controller_name, variant):
    obj, out = checkc.host_object(default_out(system_name, controller_name, variant))
    assert obj is not None, out
    symbols = [line.split() for line in
               subprocess.run(["nm", str(obj)], capture_output=True, text=True,
                              check=True).stdout.splitlines()]  # fmt: skip
    kinds = {s[-1]: s[-2] for s in symbols}
    data = {n for n, k in kinds.items() if k in "DdBbCGgSsV"}
    assert not data, f"data or bss symbols: {data}"
    called = {n for n, k in kinds.items() if k == "U"}
    assert not called & ALLOCATION
    assert called <= (set() if variant == "fixed" else LIBM), called - LIBM


@pytest.mark.parametrize("system_name, controller_name, variant",
                         [t for t in TARGETS if t[2] != "fixed"],
                         ids=_ids(t for t in TARGETS if t[2] != "fixed"))  # fmt: skip
def test_non_finite_inputs_get_their_status_a_zero_command_and_an_unchanged_state(
        system_name, controller_name, variant):  # fmt: skip
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    u, status = c.step(meas, ref)
    assert int(status) & ERRORS == 0 and np.all(np.isfinite(u))
    for bad in (math.nan, math.inf, -math.inf):
        for i in range(len(meas) + len(ref)):
            m, r = meas.copy(), ref.copy()
            (m if i < len(meas) else r)[i % len(meas) if i < len(meas) else i - len(meas)] = bad
            before = c.state().copy()
            u, status = c.step(m, r)
            assert int(status) == BAD_MEASUREMENT, (bad, i)
            assert np.all(u == 0.0)
            assert np.array_equal(c.state(), before)
    # A parameter: refused by reset, and a step on it never outputs a non-finite value.
    reset = getattr(c.lib, f"{c.prefix}_reset")
    name = run.controller.param_names[0]
    good = getattr(c.params, name)
    for bad in (math.nan, math.inf):
        setattr(c.params, name, bad)
        assert reset(c.state_c, c.params) == BAD_PARAMS
        u, status = c.step(meas, ref)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(c.state()))
    setattr(c.params, name, good)
    assert reset(c.state_c, c.params) == 0


FIXED = [t for t in TARGETS if t[2] == "fixed"]


@pytest.mark.parametrize("system_name, controller_name, variant", FIXED, ids=_ids(FIXED))
def test_the_fixed_wrapper_answers_a_non_finite_input_as_the_float_c_does(
        system_name, controller_name, variant):  # fmt: skip
    """An integer field has no NaN: the cffi wrapper of the fixed C gives BAD_MEASUREMENT and
    the zero command without calling the step, so the state does not move."""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    for bad in (math.nan, math.inf):
        m = meas.copy()
        m[-1] = bad
        before = c.state().copy()
        u, status = c.step(m, ref)
        assert int(status) == BAD_MEASUREMENT and np.all(u == 0.0)
        assert np.array_equal(c.state(), before)
    u, status = c.step(meas, ref)
    assert int(status) & ERRORS == 0 and np.all(np.isfinite(u))


@pytest.mark.parametrize("system_name, controller_name, variant",
                         [t for t in TARGETS if t[2] != "fixed"],
                         ids=_ids(t for t in TARGETS if t[2] != "fixed"))  # fmt: skip
def test_a_result_that_overflows_is_refused_with_bad_result(system_name, controller_name,
                                                           variant):  # fmt: skip
    """A measurement at half the largest finite value passes the input guard and overflows
    the step: BAD_RESULT, a zero command and the state unchanged."""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[-1]
    huge = float(np.finfo(np.float64 if variant == "double" else np.float32).max) / 4
    before = c.state().copy()
    u, status = c.step(np.full_like(meas, huge), ref)
    assert int(status) == BAD_RESULT, hex(int(status))
    assert np.all(u == 0.0) and np.array_equal(c.state(), before)


@pytest.mark.parametrize("system_name, controller_name, variant", TARGETS, ids=_ids(TARGETS))
def test_reset_after_a_parameter_change_is_a_fresh_init(system_name, controller_name, variant):
    run, c, inputs = _c(system_name, controller_name, variant)
    for meas, ref in inputs:
        c.step(meas, ref)
    changed = dict(run.values)
    for name in run.controller.param_names:  # every gain 20 % stiffer: still stable
        if name.startswith("k"):
            changed[name] = 1.2 * changed[name]
    assert changed != run.values
    fresh = CStep(run.controller, run.system.period, "euler", changed, variant)
    for name in run.controller.param_names:
        setattr(c.params, name, getattr(fresh.params, name))
    assert getattr(c.lib, f"{c.prefix}_reset")(c.state_c, c.params) == 0
    size = c.ffi.sizeof(c.state_c[0])
    assert bytes(c.ffi.buffer(c.state_c, size)) == bytes(fresh.ffi.buffer(fresh.state_c, size))
    for meas, ref in inputs:
        assert c.step(meas, ref)[0].tolist() == fresh.step(meas, ref)[0].tolist()


@pytest.mark.parametrize("system_name, controller_name",
                         [t[:2] for t in TARGETS if t[2] == "fixed"],
                         ids=_ids(t[:2] for t in TARGETS if t[2] == "fixed"))  # fmt: skip
def test_fixed_point_flags_saturation_counts_it_and_stays_in_range(system_name,
                                                                  controller_name):  # fmt: skip
    """Inputs far outside every format: SATURATED and counted; the flag is the step's own
    (the next in-range step does not raise it), the count is the state's (it stays)."""
    run, c, inputs = _c(system_name, controller_name, "fixed")
    meas, ref = inputs[0]
    _, status = c.step(meas * 0 + 1e9, ref * 0 + 1e9)
    assert int(status) & SATURATED and c.saturations > 0
    counted = c.saturations
    fresh = CStep(run.controller, run.system.period, "euler", run.values, "fixed")
    _, status = fresh.step(meas, ref)
    assert not int(status) & SATURATED and fresh.saturations == 0
    assert c.saturations == counted


@pytest.mark.parametrize("controller_name", ["jsc", "dfl"])
def test_the_crane_at_the_rail_divides_by_nothing_and_x2_min_0_is_refused_by_init(
        controller_name):  # fmt: skip
    """The crane's flat maps divide by min(x2, -x2_min): x2_min = 0 with the load at the
    rail's height would divide by zero.  Its valid range (>= 1 mm) makes init refuse it.
    With x2_min valid the JSC at the rail divides by nothing; DFL's decoupling matrix is
    singular there (the load's cable horizontal): DIV_BY_ZERO, no trap, and as double's
    BAD_RESULT there, the safe output with the state left as it was."""
    run, c, inputs = _c("overhead-crane", controller_name, "fixed")
    meas, ref = inputs[0]
    meas = meas.copy()
    meas[1] = 0.0
    before = c.state()
    u, status = c.step(meas, ref)
    if controller_name == "dfl":
        assert int(status) == DIV_BY_ZERO and np.all(u == 0.0)
        assert np.array_equal(c.state(), before)
        double = _c("overhead-crane", controller_name, "double")[1]
        assert int(double.step(meas, ref)[1]) & BAD_RESULT
    else:
        assert not int(status) & DIV_BY_ZERO and np.all(np.isfinite(u))
    c.params.x2_min = 0
    assert getattr(c.lib, f"{c.prefix}_reset")(c.state_c, c.params) == BAD_PARAMS


@pytest.mark.parametrize("system_name, k, message", [
    ("linear2", "k", "outside its valid range > 0"), ("chain3", "k", "outside its valid range"),
    ("unicycle", "k1", "not Hurwitz"), ("overhead-crane", "k1", "not Hurwitz")])
def test_a_scheduler_on_the_hurwitz_boundary_is_refused(system_name, k, message):
    """A pole at 0 is refused by the Python API and so by every command: by the Hurwitz
    check of the gains (the robot's and the crane's k1..), or, where a system places its
    poles at -k, by k's valid range > 0, which the generated init checks too."""
    system = systems.get(system_name)
    with pytest.raises(JetgenError, match=message):
        prepare(system, None, None, {k: 0.0}).simulate(0.1)
    from jetgen.cli import main

    assert main(["simulate", system_name, "--set", f"{k}=0", "--duration", "0.1"]) == 2


def _outside(bounds, value):
    """A value just outside a parameter's valid range (below it, or above it)."""
    if math.isfinite(bounds.lo):
        return bounds.lo - max(1.0, abs(bounds.lo)) * (0.5 if bounds.lo_open else 0.6)
    return bounds.hi + max(1.0, abs(bounds.hi))


@pytest.mark.parametrize("system_name, controller_name, variant", TARGETS, ids=_ids(TARGETS))
def test_init_refuses_each_parameter_outside_its_range_and_the_refusal_latches(
        system_name, controller_name, variant):  # fmt: skip
    """Each parameter with a valid range, set outside it: init returns BAD_PARAMS, and step
    then returns BAD_PARAMS with the zero command until an init with valid values."""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    reset = getattr(c.lib, f"{c.prefix}_reset")
    table = {q.name: q for q in run.system.param_table}
    checked = [n for n in run.controller.param_names
               if n in table and table[n].bounds is not None]  # fmt: skip
    for name in checked:
        good = getattr(c.params, name)
        setattr(c.params, name, c._to_c(name, _outside(table[name].bounds, run.values[name])))
        assert reset(c.state_c, c.params) == BAD_PARAMS, name
        u, status = c.step(meas, ref)
        assert int(status) == BAD_PARAMS and np.all(u == 0.0), name
        setattr(c.params, name, good)
        u, status = c.step(meas, ref)  # the right values again, but no init yet
        assert int(status) == BAD_PARAMS, name
        assert reset(c.state_c, c.params) == 0, name
        u, status = c.step(meas, ref)
        assert int(status) & ERRORS == 0 and np.all(np.isfinite(u)), name
    for option in run.system.options:
        if option.runtime and option.name in run.controller.param_names:
            good = getattr(c.params, option.name)
            for bad in (-1.0, float(len(option.choices)), 0.5):
                setattr(c.params, option.name, c._to_c(option.name, bad))
                assert reset(c.state_c, c.params) == BAD_PARAMS, (option.name, bad)
            setattr(c.params, option.name, good)
            assert reset(c.state_c, c.params) == 0


@pytest.mark.parametrize("system_name, controller_name, variant", TARGETS, ids=_ids(TARGETS))
def test_a_parameter_changed_after_init_is_refused_until_reset(system_name, controller_name,
                                                              variant):  # fmt: skip
    """Any parameter step reads, changed after init by the smallest step its field holds (a
    corrupted bit, or a write without reset): BAD_PARAMS and the zero command, the state
    unchanged; after reset it runs again.  (The initial values are init's alone.)"""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    reset = getattr(c.lib, f"{c.prefix}_reset")
    for name in run.controller.param_names:
        good = getattr(c.params, name)
        nudged = good + 1 if variant == "fixed" else good * (1 + 1e-6) + 1e-30
        if variant == "fixed" and name in c._narrow and good == 2**15 - 1:
            nudged = good - 1
        setattr(c.params, name, nudged)
        before = c.state().copy()
        u, status = c.step(meas, ref)
        assert int(status) == BAD_PARAMS and np.all(u == 0.0), name
        assert np.array_equal(c.state(), before), name
        setattr(c.params, name, good)
        assert reset(c.state_c, c.params) == 0


def _derived_checks(target) -> dict[str, tuple[int | None, int | None]]:
    """For each value init derives into the state, the bounds step checks it against."""
    directory = default_out(*target)
    source = (directory / f"{prefix_of(systems.get(target[0]), *target[1:])}.c").read_text()
    step = source[source.index("_step("):]
    names = sorted(set(re.findall(r"s->(derived_\d+)", step)))
    found = {}
    for name in names:
        lo = re.search(rf"s->{name} < (-?\d+)", step)
        hi = re.search(rf"s->{name} > (-?\d+)", step)
        if lo or hi:  # a value whose proofs hold for any int32 needs no check
            found[name] = (int(lo.group(1)) if lo else None, int(hi.group(1)) if hi else None)
    return found


DERIVING = [t for t in FIXED if _derived_checks(t)]


@pytest.mark.parametrize("system_name, controller_name, variant", DERIVING,
                         ids=_ids(DERIVING))  # fmt: skip
def test_a_value_init_derived_outside_the_range_step_relies_on_is_refused(
        system_name, controller_name, variant):  # fmt: skip
    """Fixed point: init derives values of the parameters alone into the state (derived_*),
    and step's proofs rely on their ranges (libFuzzer found the signed overflows a corrupted
    one caused).  One just outside its range is refused with BAD_PARAMS."""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    checks = _derived_checks((system_name, controller_name, variant))
    for name, (lo, hi) in checks.items():
        good = getattr(c.state_c, name)
        for bad in ([lo - 1] if lo is not None else []) + ([hi + 1] if hi is not None else []):
            setattr(c.state_c, name, bad)
            u, status = c.step(meas, ref)
            assert int(status) == BAD_PARAMS and np.all(u == 0.0), (name, bad)
        setattr(c.state_c, name, good)
        u, status = c.step(meas, ref)
        assert int(status) & ERRORS == 0, name


def test_the_step_checks_what_init_derived_where_its_proofs_rely_on_a_range():
    """The range checks exist where a proof relies on them (the overflows libFuzzer found
    were in overhead-crane-built/jsc, /dfl and spidercrane/jsc): those and the robot's and
    linear2's step refuse a derived value outside its range, as the test above shows."""
    pinned = {("overhead-crane-built", "jsc", "fixed"), ("overhead-crane-built", "dfl", "fixed"),
              ("spidercrane", "jsc", "fixed"), ("linear2", "jsc", "fixed"),
              ("unicycle", "jsc", "fixed")}  # fmt: skip
    assert pinned <= set(DERIVING)


def test_init_refuses_a_mass_whose_reciprocal_the_step_reads_beyond_its_format_or_zero():
    """Fixed point: the crane's DFL divides by m, m01 and m2 in every step, and init computes
    their reciprocals once (issue 15).  A hoist inertia m2 of one unit of its field (1/m2
    beyond the reciprocal's format) is refused by init with SATURATED, m2 = 0 (in its valid
    range, m2 >= 0; Python's DFL diverges there) with DIV_BY_ZERO; step then gives
    BAD_PARAMS and the zero command, also once the nominal m2 is back, until an init
    succeeds.  The SIL wrapper says why, and what sizes the format."""
    run, c, inputs = _c("overhead-crane", "dfl", "fixed")
    meas, ref = inputs[0]
    init = getattr(c.lib, f"{c.prefix}_init")
    good = c.params.m2
    for bad, refusal in ((1, SATURATED), (0, DIV_BY_ZERO)):
        c.params.m2 = bad
        assert init(c.state_c, c.params) == refusal, bad
        u, status = c.step(meas, ref)
        assert int(status) == BAD_PARAMS and np.all(u == 0.0), bad
        c.params.m2 = good  # the refusal is latched: no step before an init succeeds
        u, status = c.step(meas, ref)
        assert int(status) == BAD_PARAMS and np.all(u == 0.0), bad
    assert init(c.state_c, c.params) == 0
    u, status = c.step(meas, ref)
    assert int(status) & ERRORS == 0 and np.all(np.isfinite(u))
    with pytest.raises(JetgenError, match=r"init refused the parameters \(SATURATED: the "
                                          r"reciprocal .* a scenario with such values"):
        CStep(run.controller, run.system.period, "euler", {**run.values, "m2": 0.1}, "fixed")


def test_a_value_init_derives_for_a_branch_only_saturates_without_refusing_the_parameters():
    """The crane's JSC floors chi2 + g at a_min and derives values of a_min for that branch
    alone: a_min = 0.1 (valid, >= 0.01) saturates one of them in init, which counts it and
    accepts the parameters (only a reciprocal every step divides by refuses), and the loop
    runs on table5.1 without an error bit."""
    run, c, inputs = _c("overhead-crane", "jsc", "fixed", a_min=0.1)
    assert c.state_c.saturations > 0  # what init derived for the floored branch
    for meas, ref in inputs:
        u, status = c.step(meas, ref)
        assert int(status) & ERRORS == 0 and np.all(np.isfinite(u))


LIMITED_TARGETS = [t for t in TARGETS if systems.get(t[0]).limits]


@pytest.mark.parametrize("system_name, controller_name, variant", LIMITED_TARGETS,
                         ids=_ids(LIMITED_TARGETS))  # fmt: skip
def test_each_output_limit_clamps_the_command_and_raises_limited_as_python_does(
        system_name, controller_name, variant):  # fmt: skip
    """Each input's limit set to half the command the law asks at the first sample: the C
    command is the limit itself with LIMITED (and so is every command sharing that limit,
    SpiderCrane's V_max), the others are as the law asks, within their own limits; and the
    Python reference, the same graph, clamps alike: exactly in double, to round-off in float,
    to the LSB of the formats in fixed."""
    system = systems.get(system_name)
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    params = {n: system.limit_param(n) for n in system.inputs if n in system.limits}
    free = {**run.values, **{q: 1e9 for q in params.values()}}
    law = PythonStep(run.controller, system.period, "euler", free).step(meas, ref)[0]
    for i, name in enumerate(system.inputs):
        if name not in params or abs(law[i]) < 1e-3:
            continue  # no limit, or a command too small to halve in every format
        param, limit = params[name], 0.5 * abs(law[i])
        values = {**run.values, param: limit}
        bound = np.array([values[params[n]] if n in params else np.inf for n in system.inputs])
        expected = np.clip(law, -bound, bound)
        u, status = _fresh(run, variant, values).step(meas, ref)
        py_u, py_status = PythonStep(run.controller, system.period, "euler", values).step(
            meas, ref)  # fmt: skip
        assert int(status) & LIMITED and int(py_status) & LIMITED, name
        assert int(status) & ERRORS == 0, name
        assert np.allclose(py_u, expected, rtol=1e-12, atol=0), name
        lsb = 2.0 ** -c._frac(param) + 2.0 ** -c._frac(name) if variant == "fixed" else 0.0
        scale = float(np.max(np.abs(expected)))
        tol = {"double": 0.0, "float": 1e-6 * scale, "fixed": 2e-3 * scale + lsb}[variant]
        # The commands this limit holds are the limit; the others are the law's (bit for bit
        # in double; in float and fixed they carry the variant's own error, tested elsewhere).
        # (Those sharing it, where the law asks well beyond it: an unclaimed fixed law may be
        # off by more than the LSB.)
        held = [j for j, n in enumerate(system.inputs)
                if j == i or params.get(n) == param and abs(law[j]) > 1.5 * limit]  # fmt: skip
        assert np.all(np.abs(u[held] - expected[held]) <= tol), (name, u, expected)
        if variant == "double":
            assert np.array_equal(u, expected), (name, u, expected)


def _fresh(run, variant, values=None):
    return CStep(run.controller, run.system.period, "euler", values or run.values, variant)


@pytest.mark.parametrize("system_name, controller_name, variant", FIXED, ids=_ids(FIXED))
def test_a_measurement_beyond_its_fixed_point_format_sets_input_range(
        system_name, controller_name, variant):  # fmt: skip
    """Fixed point: a measurement beyond its field's range arrives clipped at the edge of its
    format (by the cffi wrapper, or the header's _to_q); the step says so with INPUT_RANGE,
    apart from internal saturation.  The binary angles have no edge; a value inside the
    range sets nothing."""
    run, c, inputs = _c(system_name, controller_name, variant)
    meas, ref = inputs[0]
    u, status = c.step(meas, ref)
    assert not int(status) & INPUT_RANGE
    names = c.measured_names
    edged = [k for k, n in enumerate(names) if c._frac(n) != 32]
    assert edged
    for k in edged:
        values = np.concatenate([meas, ref])
        values[k] = 2.0 ** (32 - c._frac(names[k]))  # twice the format's range
        c2 = _fresh(run, variant)
        u, status = c2.step(values[: len(meas)], values[len(meas):])
        assert int(status) & INPUT_RANGE, names[k]
        assert np.all(np.isfinite(u))
