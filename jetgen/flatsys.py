"""Flat systems: model, flat output, flat maps, parameters and scenarios.

A system file subclasses ``FlatSystem`` and declares, in the thesis's names,

- ``states``, ``inputs`` and the flat ``outputs`` with their orders r_i, so
  that x = phi_x(y, ..., y^(r)) and u = phi_u(y, ..., y^(r+1)) (2.10)-(2.11);
- ``model(x, u, p)``, ``flat_output(x, p)``, ``phi_x(jet, p)``, ``phi_u(jet, p)``;
- the parameter table with the thesis defaults, and the scenarios;
- its controllers, each a method decorated with ``@controller(name, doc)``.

The plant used in simulation defaults to the model; a system overrides
``plant`` (and ``plant_states``/``measure`` when the plant is written in other
coordinates) to add disturbances or an independent formulation.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from numbers import Integral, Real
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .errors import JetgenError
from .jets import Jet
from .params import Option, Param, Symbols
from .plant import ModelPlant, Plant

if TYPE_CHECKING:
    from .controller import Controller

# The names of states, inputs, parameters and controller states become C struct fields,
# cffi declarations and Q-format macros: C identifiers (no leading '_': reserved to C),
# and none of the words a C or C++ compiler reads otherwise where the header is included,
# nor a name <stdint.h> or <math.h> defines as a type or an object-like macro.
C_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
C_RESERVED = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef
    union unsigned void volatile while
    alignas alignof and and_eq asm bitand bitor bool catch char16_t char32_t char8_t class
    compl concept consteval constexpr constinit const_cast co_await co_return co_yield
    decltype delete dynamic_cast explicit export false friend mutable namespace new noexcept
    not not_eq nullptr operator or or_eq private protected public reinterpret_cast requires
    static_assert static_cast template this thread_local throw true try typeid typename using
    virtual wchar_t xor xor_eq
    int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intptr_t uintptr_t
    intmax_t uintmax_t size_t ptrdiff_t NULL errno float_t double_t
    INT8_MIN INT16_MIN INT32_MIN INT64_MIN INT8_MAX INT16_MAX INT32_MAX INT64_MAX UINT8_MAX
    UINT16_MAX UINT32_MAX UINT64_MAX INTPTR_MIN INTPTR_MAX UINTPTR_MAX INTMAX_MIN INTMAX_MAX
    UINTMAX_MAX PTRDIFF_MIN PTRDIFF_MAX SIZE_MAX
    HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL
    FP_ZERO FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT math_errhandling EDOM ERANGE
""".split())
# Columns of the trajectories (CSV) beside the states and inputs (e: where a scenario has a
# reference), and fields the generated C adds to a controller's state struct.
COLUMNS = ("t", "status", "e")
VARIANTS = ("double", "float", "fixed")  # of the generated C
C_STATE_FIELDS = ("guard", "saturations")


@dataclass(frozen=True)
class Scenario:
    """A named set-up from the thesis: parameter values, duration, reference."""

    name: str
    description: str
    values: Mapping[str, float | str] = field(default_factory=dict)
    duration: float = 10.0
    controller: str | None = None
    # The sampled Python loop's period: the system's (that of its generated C), or None for
    # a continuous loop.
    period: float | None = None
    plant: str | None = None
    # The controllers the thesis runs this scenario with (default: its controller, else all).
    controllers: tuple[str, ...] = ()
    # y_ref(t, p) as a CasADi expression of the symbol t; its jets come by AD.
    reference: Callable[[ca.SX, Symbols], ca.SX] | None = None


def scenario_controllers(system: FlatSystem, scenario: Scenario) -> list[str]:
    """The controllers a scenario is meant for, for comparisons and SIL runs."""
    if scenario.controllers:
        return list(scenario.controllers)
    if scenario.controller:
        return [scenario.controller]
    return system.controller_names()


def controller_scenarios(system: FlatSystem, controller: str) -> list[Scenario]:
    """The scenarios meant for ``controller``, in declaration order."""
    return [sc for sc in system.scenarios if controller in scenario_controllers(system, sc)]


def controller(name: str, doc: str):
    """Mark a FlatSystem method as the builder of controller ``name``."""

    def mark(method):
        method._jetgen_controller = (name, doc)
        return method

    return mark


# Whether building a controller first checks the system's flat maps against its model
# (``check_consistency``); the command line's --no-check turns it off.
CHECK_MAPS = True


@dataclass(frozen=True)
class ConsistencyReport:
    samples: int
    model_residual: float  # relative: |d/dt phi_x - f| / (1 + |d/dt phi_x|), per row
    output_residual: float
    # The worst residual: which map and row, and the jet it was found at.
    worst_map: str = ""
    worst_point: tuple[tuple[str, float], ...] = ()

    def __str__(self) -> str:
        return (
            f"{self.samples} random jets: |d/dt phi_x - f(phi_x, phi_u)| <= "
            f"{self.model_residual:.2e} (1 + |d/dt phi_x|), |psi(phi_x) - y| <= "
            f"{self.output_residual:.2e} (1 + |y|)"
        )

    def where(self) -> str:
        point = ", ".join(f"{n}={v:.4g}" for n, v in self.worst_point)
        return f"largest in {self.worst_map} at the jet ({point})"


class FlatSystem:
    name: str = ""
    title: str = ""
    states: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    orders: tuple[int, ...] = ()
    params: tuple[Param, ...] = ()
    options: tuple[Option, ...] = ()
    scenarios: tuple[Scenario, ...] = ()
    # Two state names drawn as a path in the plane by the plots (robot, crane load).
    plane: tuple[str, str] | None = None
    # States that are angles (compared with the angle tolerance), and the control period
    # of the generated C and the sampled loop.
    angles: tuple[str, ...] = ()
    period: float = 0.01
    # Named bits of the controllers' own status output, for the generated C.
    status_bits: tuple[tuple[str, int], ...] = ()
    # The states C-vs-Python comparisons hold to a tolerance (the table's, or ``tolerances``;
    # None: all states); the others are reported.
    compared_states: tuple[str, ...] | None = None
    # The physical ranges the interface holds, by field name: the flat outputs' jets
    # ("x1", "dx1", "ddx1": workspace, speeds, accelerations), other states, references
    # ("x1_ref", default: the jet's range).  The fixed-point C sizes its fields from these,
    # so that no format depends on how long a scenario runs; ``jetgen generate --range``
    # overrides them.  The scheduled jets chi take the range of the jet they schedule.  A
    # name that is no field of any controller, nor a jet, is refused when the C is generated.
    ranges: Mapping[str, tuple[float, float]] = {}
    # Where the flat maps hold, by jet name ("h2": (1, 80), "dh2": (-0.1, 1)): a map with a
    # square root or a branch may hold on part of the jet space only (a tank cannot drain
    # faster than its orifice lets it).  The consistency check draws these jets uniformly
    # from their intervals and the others from a standard normal; empty, all are normal.
    domain: Mapping[str, tuple[float, float]] = {}
    # The largest |C - Python| a comparison accepts, where the table's (double 1e-9, float
    # 1e-4, fixed 1e-3, in each state's own unit) does not fit the system's scale (a gap of
    # 10 mm, a temperature in K): by variant, one number for every compared state or a dict
    # by state, e.g. {"fixed": {"z": 1e-5, "dz": 1e-4}}; what it leaves out, the table gives.
    tolerances: Mapping[str, float | Mapping[str, float]] = {}
    # (controller, scenario) pairs where the fixed-point tolerance is claimed (and tested, and
    # run by sil --all); elsewhere fixed-point deviations are measured, not claimed.
    fixed_claims: tuple[tuple[str, str], ...] = ()
    # Controllers whose float closed loop is compared in lockstep only, with the reason: a
    # loop that amplifies float round-off past the float tolerance (SpiderCrane's DFL).
    float_lockstep: Mapping[str, str] = {}
    # Output limits, by input: the largest |u| the actuator takes.  A number makes a parameter
    # ``{u}_max`` with it as default (in the input's unit); a name uses that parameter (a
    # plant's bound the controller shares).  --set overrides either.  Every controller's step
    # clamps a command beyond its limit to it and raises LIMITED; the clamp is part of the
    # step's graph, so Python and every C variant limit alike.
    limits: Mapping[str, float | str] = {}

    @property
    def compared(self) -> tuple[str, ...]:
        return self.states if self.compared_states is None else self.compared_states

    _controller_methods: dict[str, tuple[str, str]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        found = dict(getattr(cls, "_controller_methods", {}))
        for attr, value in vars(cls).items():
            mark = getattr(value, "_jetgen_controller", None)
            if mark:
                found[mark[0]] = (attr, mark[1])
        cls._controller_methods = found

    # -- what a system file provides ------------------------------------------------
    def model(self, x: ca.SX, u: ca.SX, p: Symbols) -> ca.SX:
        raise NotImplementedError

    def flat_output(self, x: ca.SX, p: Symbols) -> ca.SX:
        raise NotImplementedError

    def phi_x(self, jet: Jet, p: Symbols) -> ca.SX:
        raise NotImplementedError

    def phi_u(self, jet: Jet, p: Symbols) -> ca.SX:
        raise NotImplementedError

    @property
    def plant_states(self) -> tuple[str, ...]:
        return self.states

    def plant(self, xp: ca.SX, u: ca.SX, p: Symbols, t: ca.SX) -> ca.SX:
        """Right-hand side of the simulated plant; the model unless overridden."""
        return self.model(xp, u, p)

    def measure(self, xp: ca.SX, p: Symbols) -> ca.SX:
        """The controller's measurement of the model state from the plant state."""
        return xp

    def make_plants(self) -> list[Plant]:
        """The plants this system can be simulated on; the first is the default."""
        return [ModelPlant(self)]

    def plants(self) -> dict[str, Plant]:
        if self._plants is None:
            self._plants = {pl.name: pl for pl in self.make_plants()}
        return self._plants

    def default_plant(self) -> Plant:
        return next(iter(self.plants().values()))

    def plant_option(self, default: str | None = None) -> Option:
        names = tuple(self.plants())
        return Option("plant", default or names[0], names, "the simulated plant")

    # -- symbols and derived maps -------------------------------------------------------
    def __init__(self):
        if len(self.orders) != len(self.outputs):
            raise JetgenError(f"{self.name}: one order r_i per flat output")
        bad = [r for r in self.orders if isinstance(r, bool) or not isinstance(r, Integral)
               or r < 0]  # fmt: skip
        if bad:
            raise JetgenError(f"{self.name}: orders are whole numbers r_i >= 0 (a flat "
                              "output's relative degree less one), got "
                              f"{tuple(self.orders)!r}")  # fmt: skip
        self.params = (*type(self).params, *self._limit_params())
        self._check_names()
        self._check_declarations()
        self.x = ca.vertcat(*(ca.SX.sym(n) for n in self.states))
        self.u = ca.vertcat(*(ca.SX.sym(n) for n in self.inputs))
        self.t = ca.SX.sym("t")
        self.h = ca.SX.sym("h")  # the sampling period, numeric once a step is built
        self.p = Symbols(self.param_table)
        self._plants: dict[str, Plant] | None = None
        self._maps_checked = False
        # Two orders above r: phi_u uses y^(r+1), and hat derivatives one more.
        self.jet = Jet(self.outputs, [r + 2 for r in self.orders])
        self._domain = self._checked_domain()
        self._check_period_and_scenarios()

    def _check_names(self) -> None:
        """Each name a C identifier that no C or C++ compiler reads otherwise, and no two
        alike: a parameter named as a state shared its fixed-point format, and one named
        th_0 was the initial value of th as well."""
        runtime = {o.name for o in self.options if o.runtime}
        declared = [("state", n) for n in self.states] + [("input", n) for n in self.inputs] \
            + [("flat output", n) for n in self.outputs] \
            + [("option" if q.name in runtime else "parameter", q.name)
               for q in self.param_table] \
            + [("option", o.name) for o in self.options if not o.runtime]  # fmt: skip
        for kind, n in declared:  # (a structural option's name is in the header's OPTIONS)
            check_c_name(self.name, kind, n)
        taken: dict[str, str] = {"plant": "option picking the simulated plant (--set plant=)"}
        for kind, n in declared:
            if kind == "flat output":  # an output is often a state; its jets are named apart
                continue
            if n in taken:
                article = "an" if taken[n][0] in "aeiou" else "a"
                which = "it" if n == "plant" else "one"
                raise JetgenError(f"{self.name}: {kind} {n!r} is also the name of {article} "
                                  f"{taken[n]}; rename {which}")  # fmt: skip
            taken[n] = kind
        for n in self.outputs:  # one that is no state is a signal of its own (drawn, named)
            if n not in self.states and (n in taken or n in COLUMNS):
                what = taken.get(n, "column of the trajectories (t, status, e)")
                article = "an" if what[0] in "aeiou" else "a"
                raise JetgenError(f"{self.name}: flat output {n!r}, no state, is also the name "
                                  f"of {article} {what}; rename one")  # fmt: skip
        for n in self.states:
            if f"{n}_0" in taken:
                raise JetgenError(f"{self.name}: {taken[n + '_0']} {n}_0 is the name of the "
                                  f"initial value of state {n}; rename it")  # fmt: skip
        for n in (*self.states, *self.inputs):
            if n in COLUMNS or any(n == f"{y}_ref" for y in self.outputs):
                raise JetgenError(f"{self.name}: state or input {n!r} is the name of a "
                                  "column of the trajectories (t, status, e, y_ref); rename "
                                  "it")  # fmt: skip

    def _check_declarations(self) -> None:
        """The parameters' defaults and ranges, the fields' ranges, the angles and the fixed
        claims: what would otherwise size a format from nothing, or claim nothing."""
        for q in self.param_table:
            if q.default is not None and (isinstance(q.default, bool)
                                          or not isinstance(q.default, Real)
                                          or not math.isfinite(q.default)):  # fmt: skip
                raise JetgenError(f"{self.name}: parameter {q.name}'s default must be a finite "
                                  f"number (or None), got {q.default!r}")  # fmt: skip
            if q.range is not None:
                interval(f"{self.name}: range of parameter {q.name}", q.range)
        if not isinstance(self.ranges, Mapping):
            raise JetgenError(f"{self.name}: ranges must be a dict of names to (lo, hi), got "
                              f"{type(self.ranges).__name__}")  # fmt: skip
        for name, bounds in self.ranges.items():
            if not isinstance(name, str):
                raise JetgenError(f"{self.name}: ranges are by field or jet name, got "
                                  f"{name!r}")  # fmt: skip
            interval(f"{self.name}: range of {name}", bounds)
        if not isinstance(self.angles, (tuple, list)):
            raise JetgenError(f"{self.name}: angles must be a tuple of state names, got "
                              f"{self.angles!r}")  # fmt: skip
        stray = [a for a in self.angles if a not in self.states]
        if stray:
            raise JetgenError(f"{self.name}: angles {', '.join(map(repr, stray))} are no "
                              f"states; states: {', '.join(self.states)}")  # fmt: skip
        self._check_tolerances()
        names = {sc.name for sc in self.scenarios}
        for claim in self.fixed_claims:
            pair = tuple(claim) if isinstance(claim, (tuple, list)) else ()
            if len(pair) != 2 or pair[0] not in self._controller_methods \
                    or pair[1] not in names:  # fmt: skip
                raise JetgenError(f"{self.name}: fixed_claims holds (controller, scenario) "
                                  f"pairs of its own; {claim!r} is none (controllers: "
                                  f"{', '.join(self._controller_methods)}; scenarios: "
                                  f"{', '.join(sorted(names))})")  # fmt: skip

    def _check_tolerances(self) -> None:
        """``tolerances``: known variants, compared states, positive finite numbers."""
        def amount(value) -> bool:
            return (isinstance(value, Real) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0)  # fmt: skip

        if not isinstance(self.tolerances, Mapping):
            raise JetgenError(f"{self.name}: tolerances must be a dict by variant (double, "
                              f"float, fixed), got {type(self.tolerances).__name__}")  # fmt: skip
        for variant, given in self.tolerances.items():
            if variant not in VARIANTS:
                raise JetgenError(f"{self.name}: tolerances are by variant ({', '.join(VARIANTS)}"
                                  f"), got {variant!r}")  # fmt: skip
            by_state = given.items() if isinstance(given, Mapping) else [(None, given)]
            for state, value in by_state:
                if isinstance(given, Mapping) and state not in self.compared:
                    raise JetgenError(f"{self.name}: tolerances[{variant!r}] names {state!r}, "
                                      "which is no compared state; compared: "
                                      f"{', '.join(self.compared)}")  # fmt: skip
                if not amount(value):
                    where = f"[{state!r}]" if isinstance(given, Mapping) else ""
                    raise JetgenError(f"{self.name}: tolerances[{variant!r}]{where} must be a "
                                      f"positive finite number, got {value!r}")  # fmt: skip

    def _check_period_and_scenarios(self) -> None:
        """The control period and each scenario's declaration, each refused in one line.

        A scenario's period is that of the sampled Python loop; the generated C steps at the
        system's period, so a scenario sampled otherwise would run its C at another rate
        than its Python loop without a word."""
        def seconds(value) -> bool:
            return (isinstance(value, Real) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0)  # fmt: skip

        if not seconds(self.period):
            raise JetgenError(f"{self.name}: period (the control period of the generated C) must "
                              f"be a positive number of seconds, got {self.period!r}")  # fmt: skip
        seen = set()
        for sc in self.scenarios:
            if not isinstance(sc, Scenario):
                raise JetgenError(f"{self.name}: scenarios must be Scenario(...) entries, got "
                                  f"{type(sc).__name__}")  # fmt: skip
            where = f"{self.name}: scenario {sc.name!r}"
            if not isinstance(sc.name, str) or not sc.name:
                raise JetgenError(f"{self.name}: a scenario's name must be a non-empty string, "
                                  f"got {sc.name!r}")  # fmt: skip
            if sc.name in seen:
                raise JetgenError(f"{where} is declared twice")
            seen.add(sc.name)
            if not seconds(sc.duration):
                raise JetgenError(f"{where}: duration must be a positive number of seconds, "
                                  f"got {sc.duration!r}")  # fmt: skip
            if sc.period is not None and not seconds(sc.period):
                raise JetgenError(f"{where}: period must be a positive number of seconds or "
                                  f"None (continuous), got {sc.period!r}")  # fmt: skip
            # as the C's loop takes a period (CStep: within 1e-12 s of the system's)
            if sc.period is not None and abs(sc.period - self.period) > 1e-12:
                # in full where %g would not read back as the same number (1/300)
                given, own = (f"{v:g}" if float(f"{v:g}") == v else repr(float(v))
                              for v in (sc.period, self.period))  # fmt: skip
                raise JetgenError(f"{where} samples at {given} s, but the generated C steps "
                                  f"at the system's period, {own} s; declare "
                                  f"period = {given} in the class, or leave the scenario's "
                                  "out (continuous)")  # fmt: skip
            if sc.duration < (sc.period or 0.0):
                raise JetgenError(f"{where}: duration {sc.duration:g} s is shorter than its "
                                  f"period {sc.period:g} s")  # fmt: skip
            if not isinstance(sc.values, Mapping):
                raise JetgenError(f"{where}: values must be a dict of names to values, got "
                                  f"{type(sc.values).__name__}")  # fmt: skip
            if isinstance(sc.controllers, str) or not isinstance(sc.controllers, Sequence):
                raise JetgenError(f"{where}: controllers must be a tuple of controller names, "
                                  f"got {sc.controllers!r}")  # fmt: skip
            named = ([sc.controller] if sc.controller is not None else []) + list(sc.controllers)
            stray = [c for c in named if c not in self._controller_methods]
            if stray:
                raise JetgenError(f"{where} names no controller of {self.name}: "
                                  f"{', '.join(map(repr, stray))}; controllers: "
                                  f"{', '.join(self._controller_methods)}")  # fmt: skip
            if sc.reference is not None and not callable(sc.reference):
                raise JetgenError(f"{where}: reference must be a function y_ref(t, p), got "
                                  f"{type(sc.reference).__name__}")  # fmt: skip

    def _checked_domain(self) -> dict[int, tuple[float, float]]:
        """The declared domain by position in the jet vector, each bound checked."""
        if not isinstance(self.domain, Mapping):
            raise JetgenError(f"{self.name}: domain must be a dict of jet names to (lo, hi), "
                              f"got {type(self.domain).__name__}")  # fmt: skip
        names = [s.name() for s in ca.vertsplit(self.jet.vector)]
        stray = [n for n in self.domain if n not in names]
        if stray:
            raise JetgenError(f"{self.name}: domain of {', '.join(map(str, stray))}, which is no "
                              f"jet; jets: {', '.join(names)}")  # fmt: skip
        domain = {}
        for name, bounds in self.domain.items():
            lo, hi = interval(f"{self.name}: domain of {name}", bounds)
            if not math.isfinite(hi - lo):  # uniform draws need the width as a float
                raise JetgenError(f"{self.name}: domain of {name} is too wide to draw from: "
                                  f"{hi:g} - ({lo:g}) overflows")  # fmt: skip
            domain[names.index(name)] = (lo, hi)
        return domain

    def _limit_params(self) -> list[Param]:
        stray = sorted(set(self.limits) - set(self.inputs))
        if stray:
            raise JetgenError(f"{self.name}: limits of {', '.join(stray)}, not an input")
        own = {q.name: q for q in type(self).params}
        made = []
        for u in self.inputs:
            bound = self.limits.get(u)
            if isinstance(bound, str):
                if bound not in own or own[bound].bounds is None or own[bound].bounds.lo < 0:
                    raise JetgenError(f"{self.name}: the limit of {u} is {bound!r}, which must "
                                      "be a parameter valid only when positive")  # fmt: skip
                continue
            if bound is None:
                continue
            bound = float(bound)
            if not (bound > 0 and math.isfinite(bound)):
                raise JetgenError(f"{self.name}: limit of {u} must be positive, got {bound}")
            if f"{u}_max" in own:
                raise JetgenError(f"{self.name}: parameter {u}_max is the limit of {u}; rename it")
            made.append(Param(f"{u}_max", bound, f"limit of |{u}|: beyond it the command is "
                              "clamped and LIMITED raised", valid="> 0",
                              range=(0.0, 2.0 * bound)))  # fmt: skip
        return made

    def limit_param(self, u: str) -> str | None:
        """The parameter bounding |u| (None: no limit)."""
        bound = self.limits.get(u)
        return None if bound is None else bound if isinstance(bound, str) else f"{u}_max"

    def limit(self, u: ca.SX, finite: bool = True) -> tuple[ca.SX, ca.SX]:
        """(u clamped to the output limits, 1 where any finite command was beyond its limit).

        A command that is not finite is a fault, not a limit: it becomes NaN (the clamp
        would hold an infinite one at the limit), so that the step's finiteness check
        answers BAD_RESULT and the safe output.  ``u - floor(u)`` is in [0, 1) for every
        finite u and NaN otherwise (CasADi folds ``u - u`` to 0, so it cannot be the test).
        ``finite=False`` leaves that test out, for integer arithmetic, where every value is
        finite."""
        out, beyond = [], []
        for i, name in enumerate(self.inputs):
            ui = u[i]
            if name in self.limits:
                m = self.p[self.limit_param(name)]
                clamped = ca.if_else(ui > m, m, ca.if_else(ui < -m, -m, ui))
                if finite:
                    frac = ui - ca.floor(ui)
                    clamped += ca.if_else(frac < 2, 0, frac)  # 0, or NaN for a non-finite u
                out.append(clamped)
                beyond.append(ca.logic_or(ui > m, ui < -m))
            else:
                out.append(ui)
        flag = beyond[0] if beyond else ca.SX(0)
        for b in beyond[1:]:
            flag = ca.logic_or(flag, b)
        return ca.vertcat(*out), flag

    @property
    def param_table(self) -> list[Param]:
        """Every numeric parameter: the table, then the runtime options as indices."""
        return [*self.params, *(o.as_param() for o in self.options if o.runtime)]

    def nominal_values(self) -> dict[str, float]:
        """The defaults of every numeric parameter; refuses when one has none."""
        missing = [q.name for q in self.param_table if q.default is None]
        if missing:
            raise JetgenError(f"{self.name}: parameter {', '.join(missing)} has no default")
        return {q.name: float(q.default) for q in self.param_table}

    @property
    def structural_options(self) -> list[Option]:
        return [o for o in self.options if not o.runtime]

    def _column(self, method: str, value: object, names: Sequence[str]) -> ca.SX:
        """What a system file's ``method`` returned, as a column with one row per name."""
        rows = f"{len(names)} row{'s' if len(names) != 1 else ''} ({', '.join(names)})"
        try:
            column = ca.SX(ca.vertcat(*value) if isinstance(value, (list, tuple)) else value)
        except Exception:  # None, a string, a dict: say what was expected
            raise JetgenError(f"{self.name}: {method} returns {type(value).__name__}, not a "
                              f"CasADi expression of {rows}") from None  # fmt: skip
        if column.shape != (len(names), 1):
            raise JetgenError(f"{self.name}: {method} returns {column.shape[0]}x{column.shape[1]}, "
                              f"expected a column of {rows}")  # fmt: skip
        return column

    @cached_property
    def f(self) -> ca.SX:
        return self._column("model", self.model(self.x, self.u, self.p), self.states)

    @cached_property
    def y(self) -> ca.SX:
        return self._column("flat_output", self.flat_output(self.x, self.p), self.outputs)

    @cached_property
    def x_of_jet(self) -> ca.SX:
        return self._column("phi_x", self.phi_x(self.jet, self.p), self.states)

    @cached_property
    def u_of_jet(self) -> ca.SX:
        return self._column("phi_u", self.phi_u(self.jet, self.p), self.inputs)

    def measured_jet(self, levels: Sequence[int]) -> dict[tuple[int, int], ca.SX]:
        """y_i^(j)(x) for j <= p_i: Lie derivatives of the flat output along the model.

        Refuses a level whose derivative would depend on the input, since that
        jet is not a function of the measured state.
        """
        values: dict[tuple[int, int], ca.SX] = {}
        for i, level in enumerate(levels):
            expr = self.y[i]
            for j in range(level + 1):
                if ca.depends_on(expr, self.u):
                    raise JetgenError(
                        f"{self.name}: {self.jet[i, j]} depends on the input; "
                        f"level p = {level} is too high for output {self.outputs[i]}"
                    )
                values[(i, j)] = expr
                expr = ca.jtimes(expr, self.x, self.f)
        return values

    def field_range(self, name: str, ctrl: Controller | None = None,
                    overrides: Mapping[str, tuple[float, float]] | None = None
                    ) -> tuple[float, float] | None:  # fmt: skip
        """The declared range of interface field ``name`` (None: not declared)."""
        found = self.declared_range(name, ctrl, overrides)
        return None if found is None else found[1]

    def declared_range(self, name: str, ctrl: Controller | None = None,
                       overrides: Mapping[str, tuple[float, float]] | None = None
                       ) -> tuple[str, tuple[float, float]] | None:  # fmt: skip
        """(the name it is declared by, the range) of interface field ``name``: its own, the
        flat output's jet for a reference (x1_ref: x1) or a scheduled jet (chi1: dx1), a
        parameter's; None where none is declared."""
        declared = {**self.ranges, **(overrides or {})}
        if name in declared:
            return name, tuple(declared[name])  # type: ignore[return-value]
        if name.endswith("_ref") and name[:-4] in declared:  # a reference of the flat output
            return name[:-4], tuple(declared[name[:-4]])  # type: ignore[return-value]
        if ctrl is not None and ctrl.scheduler is not None:  # a scheduled jet
            for i, (chain, chis) in enumerate(zip(ctrl.scheduler.chains, ctrl.scheduler.chi,
                                                  strict=True)):  # fmt: skip
                for j, chi in enumerate(chis):
                    if chi.name() == name:
                        jet = self.jet[i, chain.level + 1 + j].name()
                        return self.declared_range(jet, None, overrides)
        for q in self.param_table:
            if q.name == name and q.range is not None:
                return name, q.range
        return None

    def values_vector(self, values: Mapping[str, float]) -> np.ndarray:
        return np.array([values[q.name] for q in self.param_table], dtype=float)

    # -- controllers and scenarios --------------------------------------------------------
    @classmethod
    def fixed_scope(cls) -> list[tuple[str, str]]:
        """Where the fixed-point tolerance is claimed: (controller, scenario) pairs."""
        return list(cls.fixed_claims)

    @classmethod
    def controller_names(cls) -> list[str]:
        return list(cls._controller_methods)

    @classmethod
    def controller_doc(cls, name: str) -> str:
        return cls._controller_methods[name][1]

    def build_controller(self, name: str | None = None, options: Mapping[str, str] | None = None):
        """The Controller ``name`` (default: the first declared) with ``options``."""
        name = self.controller_names()[0] if name is None else name
        if name not in self._controller_methods:
            raise JetgenError(
                f"{self.name} has no controller {name!r}; valid: "
                + ", ".join(self.controller_names())
            )
        chosen = {o.name: o.default for o in self.structural_options}
        chosen.update(options or {})
        if CHECK_MAPS and not self._maps_checked:
            # A slip leaves a residual of the size of the terms; round-off of deep AD
            # graphs (the SpiderCrane's fourth derivatives) reaches 1e-8.
            self.check_consistency(tol=1e-6)
            self._maps_checked = True
        method = getattr(self, self._controller_methods[name][0])
        result: Controller = method(self.p, chosen)
        result.options = {o.name: chosen[o.name] for o in self.structural_options}
        self._check_controller_names(result)
        result.settle_wraps(self._check_values(name), check=CHECK_MAPS)
        return result

    def _check_values(self, controller: str) -> dict[str, float]:
        """Parameter values to check a law at: the defaults, a parameter without one from
        the first scenario of ``controller`` that gives it (else 1)."""
        given = [sc.values for sc in controller_scenarios(self, controller)]
        return {q.name: float(q.default) if q.default is not None
                else float(next((v[q.name] for v in given if q.name in v), 1.0))
                for q in self.param_table}  # fmt: skip

    def _check_controller_names(self, ctrl: Controller) -> None:
        """The controller's states (chi1, ...) and references (y_ref, dy_ref, ...) are fields
        beside the system's: C identifiers, named apart from its states, inputs, parameters
        and the initial values of the states."""
        owner = f"{self.name}/{ctrl.name}"
        taken = {n: "state" for n in self.states} | {n: "input" for n in self.inputs}
        taken |= {q.name: "parameter" for q in self.param_table}
        taken |= {f"{n}_0": f"initial value of state {n}" for n in self.states}
        taken |= {n: "trajectories' column" for n in COLUMNS}
        for n in ctrl.reference_names:
            check_c_name(owner, "reference", n)
            if n in taken:
                raise JetgenError(f"{owner}: reference {n!r} is named as the {taken[n]} {n}; "
                                  "rename one of them")  # fmt: skip
        for n in ctrl.state_names:
            check_c_name(owner, "controller state", n)
            if n in C_STATE_FIELDS or re.fullmatch(r"derived_\d+", n):
                raise JetgenError(f"{owner}: controller state {n!r} is the name of a field "
                                  "the generated C adds to the state; rename it")  # fmt: skip
            if n in taken:  # (the controller's states are mostly named by its blocks)
                raise JetgenError(f"{owner}: controller state {n!r} is named as the "
                                  f"{taken[n]} {n}; rename one of them")  # fmt: skip
            if f"{n}_0" in taken:
                raise JetgenError(f"{owner}: the {taken[n + '_0']} {n}_0 is named as the "
                                  f"initial value of controller state {n}; rename it")  # fmt: skip

    def scenario(self, name: str | None = None) -> Scenario:
        if not self.scenarios:
            raise JetgenError(f"{self.name} declares no scenario")
        if name is None:
            return self.scenarios[0]
        for s in self.scenarios:
            if s.name == name:
                return s
        valid = ", ".join(s.name for s in self.scenarios)
        raise JetgenError(f"{self.name} has no scenario {name!r}; valid: {valid}")

    # -- the check every system's tests run -------------------------------------------------
    def check_consistency(
        self,
        samples: int = 25,
        seed: int = 0,
        tol: float = 1e-9,
        values: Mapping[str, float] | None = None,
        scale: float = 1.0,
    ) -> ConsistencyReport:
        """Check on random jets that the flat maps invert the model.

        With x = phi_x(jet) and u = phi_u(jet): the total derivative of phi_x
        along the jet must equal f(x, u), and the flat output of x must be y.
        Residuals are relative to 1 + |d/dt phi_x| per row: round-off grows with the
        magnitudes on a random jet (a crane's load metres from its winches).
        """
        par = {q.name: q.default for q in self.param_table if q.default is not None}
        for sc in self.scenarios[:1]:  # a parameter without a default: the first scenario's
            par.update({k: v for k, v in sc.values.items() if k not in par and k in self.p
                        and not isinstance(v, str)})  # fmt: skip
        par.update(values or {})
        missing = [q.name for q in self.param_table if q.name not in par]
        if missing:
            raise JetgenError(f"{self.name}: the consistency check needs {', '.join(missing)}")
        pvec = self.p.vector(self.p.names())
        model_at_jet = ca.substitute(
            self.f, ca.vertcat(self.x, self.u), ca.vertcat(self.x_of_jet, self.u_of_jet)
        )
        output_at_jet = ca.substitute(self.y, self.x, self.x_of_jet)
        rates = self.jet.d(self.x_of_jet)
        model_res = (rates - model_at_jet) / (1 + ca.fabs(rates))
        output_res = (output_at_jet - self.jet.level(0)) / (1 + ca.fabs(self.jet.level(0)))
        fun = ca.Function("consistency", [self.jet.vector, pvec], [model_res, output_res])
        rng = np.random.default_rng(seed)
        pnum = np.array([par[n] for n in self.p.names()], dtype=float)
        worst_model = worst_output = 0.0
        worst, worst_map, worst_point = -1.0, "", np.zeros(0)
        maps = [f"d/dt phi_x[{n}] - f[{n}]" for n in self.states]
        maps += [f"flat_output(phi_x)[{n}] - {n}" for n in self.outputs]
        used = 0
        for _ in range(samples * 4):
            if used == samples:
                break
            point = scale * rng.standard_normal(self.jet.vector.numel())
            for k, (lo, hi) in self._domain.items():
                point[k] = rng.uniform(lo, hi)
            r_model, r_output = (np.asarray(v).ravel() for v in fun(point, pnum))
            if not (np.all(np.isfinite(r_model)) and np.all(np.isfinite(r_output))):
                continue  # a random jet may land on a singular configuration
            used += 1
            worst_model = max(worst_model, float(np.max(np.abs(r_model), initial=0.0)))
            worst_output = max(worst_output, float(np.max(np.abs(r_output), initial=0.0)))
            both = np.abs(np.concatenate([r_model, r_output]))
            if both.size and both.max() > worst:
                worst, worst_map, worst_point = float(both.max()), maps[int(both.argmax())], point
        if used < samples:
            hint = (" in the declared domain" if self._domain else
                    "; declare the domain of the jets where the maps hold")  # fmt: skip
            raise JetgenError(f"{self.name}: too many random jets hit singular "
                              f"configurations{hint}")  # fmt: skip
        names = [s.name() for s in ca.vertsplit(self.jet.vector)]
        report = ConsistencyReport(used, worst_model, worst_output, worst_map,
                                   tuple(zip(names, map(float, worst_point), strict=True)))
        if worst_model > tol or worst_output > tol:
            raise JetgenError(
                f"{self.name}: flat maps inconsistent with the model: relative residual "
                f"{worst:.3g} "
                f"> {tol:g}, {report.where()}; " + (
                    "fix phi_x/phi_u (or, where they hold on part of the jets only, declare "
                    "that domain), or skip with --no-check" if not self._domain else
                    "inside the declared domain: fix phi_x/phi_u (or skip with --no-check)")
            )
        return report


def check_c_name(owner: str, kind: str, name: object) -> None:
    """Refuse a ``name`` that cannot be a field of the generated C (``C_RESERVED``)."""
    if not isinstance(name, str) or not C_IDENTIFIER.fullmatch(name):
        raise JetgenError(f"{owner}: {kind} {name!r} is not a C identifier: a letter, then "
                          "letters, digits or '_'")  # fmt: skip
    if name in C_RESERVED:
        raise JetgenError(f"{owner}: {kind} {name!r} is a word of C or C++ (or a name "
                          "<stdint.h> or <math.h> defines); rename it")  # fmt: skip


# A fixed-point field's declared range lies below this in size, as ``generate --range``'s
# (an int32 field holds about 2.1e9 whole units); double and float take any finite range.
RANGE_BOUND = 1e9


def interval(what: str, bounds: object) -> tuple[float, float]:
    """(lo, hi) from a declared pair of finite numbers lo < hi; refused in one line (``what``
    must be ...) otherwise."""
    pair = (tuple(bounds) if isinstance(bounds, (tuple, list, np.ndarray))
            and np.shape(bounds) == (2,) else ())  # fmt: skip
    given = [b for b in pair if isinstance(b, Real) and not isinstance(b, bool)]
    lo, hi = (float(b) for b in given) if len(given) == 2 else (math.nan, math.nan)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise JetgenError(f"{what} must be two finite numbers lo < hi, got {bounds!r}")
    return lo, hi
