"""Controller assembly: scheduler + flat maps + low-order law -> one CasADi Function.

The continuous controller is

    (u, dz, status) = continuous(x, ref, z, p)

with x the measured model state, ref the reference jets of the flat output,
z the scheduler state (the chi's) and p the parameters it uses.  The discrete
controller that the hardware runs at period h is

    (u, z_next, status) = step(x, ref, z, p),

with the scheduler integrated by explicit Euler (as in the thesis, (4.108)) or
by the exact zero-order hold of the linear scheduler.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .errors import JetgenError
from .scheduler import JetScheduler
from .status import STAGE_BITS

if TYPE_CHECKING:
    from .flatsys import FlatSystem

DISCRETIZATIONS = ("euler", "zoh")


def identifier(name: str) -> str:
    """A C (and CasADi) identifier from a controller or system name: jsc-p1 -> jsc_p1."""
    ident = "".join(ch if ch.isalnum() else "_" for ch in name)
    while "__" in ident:
        ident = ident.replace("__", "_")
    return ident if ident[:1].isalpha() else f"c_{ident}"


class Scheduled:
    """Flat maps on the scheduled jet (3.23): hat quantities by substitution and AD.

    ``sj(expr)`` evaluates an expression of the full jet with y^(j <= p) from
    the measurement, y^(p+1..r) from the chi's and y^(r+1) from the filter;
    ``sj.d(expr)`` does so for its total time derivative, so that for example
    dL1_hat is ``sj.d(phi_L1)``: derived, never written by hand.
    """

    def __init__(self, system: FlatSystem, scheduler: JetScheduler):
        self.system = system
        self.scheduler = scheduler
        self.measured = system.measured_jet([c.level for c in scheduler.chains])
        self.values = scheduler.scheduled_jet(self.measured)

    def __call__(self, expr: ca.SX) -> ca.SX:
        return self.system.jet.substitute(expr, self.values)

    def d(self, expr: ca.SX, times: int = 1) -> ca.SX:
        return self(self.system.jet.d(expr, times))

    @property
    def x_hat(self) -> ca.SX:
        return self(self.system.x_of_jet)

    @property
    def u_hat(self) -> ca.SX:
        return self(self.system.u_of_jet)

    def actual(self) -> dict[tuple[int, int], ca.SX]:
        """y_i^(j)(x) for j = 0..r_i: the true jet as a function of the measured state."""
        orders = [c.order for c in self.scheduler.chains]
        return self.system.measured_jet(orders)


@dataclass(frozen=True)
class Step:
    """A discrete controller step at period h."""

    function: ca.Function
    h: float
    method: str
    # For zoh: the scaled matrix norm up to which the series is exact to round-off.
    squarings: int = 0
    zoh_norm: ca.Function | None = None

    def check(self, values: np.ndarray) -> None:
        if self.zoh_norm is None:
            return
        norm = float(self.zoh_norm(values))
        if norm / 2**self.squarings > 1.0:
            raise JetgenError(
                f"zoh discretization was built for smaller scheduler gains (|A h| = {norm:.3g}); "
                "rebuild the step with the current values"
            )


@dataclass(frozen=True)
class State:
    """A continuous controller state besides the scheduler's (DFL's gamma)."""

    symbol: ca.SX
    rate: ca.SX
    default: float = 0.0


@dataclass(frozen=True)
class Memory:
    """A discrete controller state: held between samples, latched to ``next`` after each.

    ``next`` is evaluated with the post-jump values; the default holds the value.
    ``integer``: it only takes integer values (a counter, a flag); the fixed-point emitter
    multiplies it as an integer.
    """

    symbol: ca.SX
    next: ca.SX | None = None
    default: float = 0.0
    integer: bool = False
    # A count of whole turns that may grow without bound (HeadingError's counters): the
    # fixed-point C holds it in Q0, the full int32 range.
    unbounded: bool = False


class Controller:
    """A controller of a flat system as CasADi expressions.

    It is a hybrid system on the state z = (scheduler chi's, extra states,
    memory), read at every sample as

        z+     = jump(x, ref, z, p, h)          (winding counters, switching, resets)
        u, dz  = flow(x, ref, z+, p)            (the continuous controller)
        z_next = latch(z+) + h dz               (memory: its next value; states: Euler/ZOH)

    ``h`` is ``system.h``, the sampling period, a symbol until a step is built.
    Without jumps and memory this is the plain continuous controller.
    """

    def __init__(
        self,
        system: FlatSystem,
        name: str,
        output: ca.SX,
        scheduler: JetScheduler | None = None,
        *,
        measured: dict[tuple[int, int], ca.SX] | None = None,
        states: Sequence[State] = (),
        memory: Sequence[Memory] = (),
        jump: Mapping[str, ca.SX] | None = None,
        status: ca.SX | None = None,
        description: str = "",
        wraps: Sequence[str] = (),
    ):
        self.system = system
        self.name = name
        self.ident = identifier(name)
        # The structural options it was built with (set by FlatSystem.build_controller).
        self.options: dict[str, str] = {}
        self.description = description or system.controller_doc(name)
        self.scheduler = scheduler
        self.u = ca.SX(output)
        if self.u.numel() != len(system.inputs):
            raise JetgenError(
                f"{system.name}/{name}: controller gives {self.u.numel()} inputs, "
                f"the system has {len(system.inputs)}"
            )
        syms, rates, defaults = [], [], {}
        if scheduler is not None:
            if measured is None:
                measured = system.measured_jet([c.level for c in scheduler.chains])
            syms += ca.vertsplit(scheduler.state)
            rates += ca.vertsplit(scheduler.rates(measured))
            self.ref = scheduler.reference
        else:
            self.ref = ca.SX(0, 1)
        self.n_scheduler = len(syms)
        for st in states:
            syms.append(st.symbol)
            rates.append(ca.SX(st.rate))
            defaults[st.symbol.name()] = st.default
        self.n_continuous = len(syms)
        latch = list(syms)
        for mem in memory:
            syms.append(mem.symbol)
            rates.append(ca.SX(0))
            latch.append(ca.SX(mem.next) if mem.next is not None else mem.symbol)
            defaults[mem.symbol.name()] = mem.default
        self.z = ca.vertcat(*syms) if syms else ca.SX(0, 1)
        self.dz = ca.vertcat(*rates) if rates else ca.SX(0, 1)
        self.latch = ca.vertcat(*latch) if latch else ca.SX(0, 1)
        self.state_names = [s.name() for s in syms]
        self.integer_states = {m.symbol.name() for m in memory if m.integer}
        self.unbounded_states = {m.symbol.name() for m in memory if m.unbounded}
        self.reference_names = [s.name() for s in ca.vertsplit(self.ref)]
        self.defaults = defaults
        jump = dict(jump or {})
        unknown = sorted(set(jump) - set(self.state_names))
        if unknown:
            raise JetgenError(f"{system.name}/{name}: jump of unknown states {', '.join(unknown)}")
        self.jump = ca.vertcat(*(ca.SX(jump.get(n, s)) for n, s in zip(
            self.state_names, syms, strict=True))) if syms else ca.SX(0, 1)  # fmt: skip
        self.is_hybrid = bool(jump) or bool(memory)
        # Measured states and references the controller reads modulo 2 pi (its step is
        # 2 pi-periodic in them, which build_controller checks): the fixed-point C takes them
        # as binary angles.  The scheduler's angle outputs and their references are among
        # them: it reads their difference modulo 2 pi.
        if isinstance(wraps, str):
            raise JetgenError(f"{system.name}/{name}: wraps is a tuple of names, got {wraps!r}")
        angular = [n for n in self.angle_outputs if n in system.states]
        angular += scheduler.angle_references if scheduler is not None else []
        references = [r[0].name() for r in scheduler.ref] if scheduler is not None else []
        stray = sorted(set(wraps) - set(system.states) - set(references))
        if stray:
            raise JetgenError(f"{system.name}/{name}: wraps {', '.join(stray)}: neither a state "
                              "nor the reference of a flat output")  # fmt: skip
        self._declared_wraps = tuple(wraps)
        self.wraps = tuple(dict.fromkeys([*wraps, *angular]))  # settled by settle_wraps
        # The output stage: the law's commands clamped to the system's output limits, and the
        # status word (the controller's own low byte, LIMITED above it), all in the graph.
        self.u_law = self.u
        self.u, beyond = system.limit(self.u_law)
        self.u_integer, _ = system.limit(self.u_law, finite=False)  # for integer arithmetic
        own = ca.SX(status) if status is not None else ca.SX(0)
        self.status = own + STAGE_BITS["LIMITED"] * beyond if system.limits else own
        outputs = [self.u, self.dz, self.status, self.jump, self.latch]
        self.param_names = system.p.used_by(*outputs)
        self.p = system.p.vector(self.param_names)
        self._check_free_symbols(outputs)
        args, names = [system.x, self.ref, self.z, self.p], ["x", "ref", "z", "p"]
        self.continuous = ca.Function(
            f"{self.ident}_flow", [*args, system.h], [self.u, self.dz, self.status],
            [*names, "h"], ["u", "dz", "status"],
        )  # fmt: skip
        self.jump_function = ca.Function(
            f"{self.ident}_jump", [*args, system.h], [self.jump], [*names, "h"], ["z_plus"]
        )
        self.latch_function = ca.Function(
            f"{self.ident}_latch", [*args, system.h], [self.latch], [*names, "h"], ["z_latched"]
        )

    def _check_free_symbols(self, outputs) -> None:
        allowed = {
            s.name()
            for v in (self.system.x, self.ref, self.z, self.p, self.system.h)
            for s in ca.vertsplit(v)
        }
        used = {s.name() for e in outputs for s in ca.symvar(ca.vec(ca.SX(e)))}
        stray = sorted(used - allowed)
        if stray:
            raise JetgenError(
                f"{self.system.name}/{self.name}: controller depends on {', '.join(stray)}, "
                "which is neither measured, scheduled, a reference nor a parameter"
            )

    def parameter_vector(self, values: dict[str, float]) -> np.ndarray:
        return np.array([values[n] for n in self.param_names], dtype=float)

    def initial_state(self, values: dict[str, float]) -> np.ndarray:
        return np.array(
            [values.get(f"{n}_0", self.defaults.get(n, 0.0)) for n in self.state_names],
            dtype=float,
        )

    @property
    def angle_outputs(self) -> tuple[str, ...]:
        """The flat outputs its scheduler reads modulo 2 pi (``JetScheduler(angles=...)``)."""
        return self.scheduler.angles if self.scheduler is not None else ()

    def settle_wraps(self, values: Mapping[str, float], check: bool = True,
                     points: int = 64) -> None:  # fmt: skip
        """Keep in ``wraps`` the fields the law is 2 pi-periodic in: the fixed-point C reads a
        wrapped field as a binary angle, so a law that reads it otherwise (x3 - theta without
        wrap_angle) would follow Python only within [-pi, pi).  A field the scheduler's angles
        proposed (an angle output and its reference) is dropped where the law reads it whole
        (a shaft on a torsional spring: its angle stays a field of its range); one the law
        declared is refused where ``check`` (the flat maps' check, which --no-check skips).

        At ``points`` random states, references, controller states (whole numbers where the
        state is) and parameters (a runtime option at any of its choices), half near unit
        scale and the parameters near their values, half over the declared ranges (else ten
        times wider, the parameters off by their own size), the field is moved by a few
        turns; the flow, the jump and the latch must not change (within 1e-6 relative: more
        than round-off; a law that reads the angle so weakly that three turns move it less,
        1e-9 th, passes; a point where neither is finite agrees).  Two points that differ (of
        64: a law that reads the angle whole in a part of its states) make it aperiodic."""
        if not self.wraps:
            return
        declared = set(self._declared_wraps)
        args = [self.system.x, self.ref, self.z, self.p, self.system.h]
        law = ca.Function("periodic", args, [ca.vertcat(self.u, self.dz, self.status,
                                                        self.jump, self.latch)])  # fmt: skip
        kept = []
        for angle in self.wraps:
            moved = self._moved(law, angle, values, points)
            if moved is None:
                kept.append(angle)
            elif angle in declared and check:
                what, a, b, at, turns = moved
                raise JetgenError(
                    f"{self.system.name}/{self.name}: the law is not 2 pi-periodic in {angle}, "
                    f"which it wraps (a binary angle in fixed point): {what} is {a:.6g} at "
                    f"{angle} = {at:.6g} and {b:.6g} at {angle} = {at:.6g} "
                    f"{'+' if turns > 0 else '-'} {2 * abs(turns)} pi (read {angle} through "
                    "wrap_angle, principal, sin or cos, or leave it out of wraps)")
            elif angle in declared:
                kept.append(angle)  # unchecked, as the user declared it
        self.wraps = tuple(kept)

    def _moved(self, law: ca.Function, angle: str, values: Mapping[str, float], points: int):
        """None where ``law`` (the flow, the status, the jump and the latch) is 2 pi-periodic
        in ``angle`` (see ``settle_wraps``), else the first difference: (what, value, value a
        few turns away, where, turns)."""
        rng = np.random.default_rng(0)
        labels = [*self.system.inputs, *(f"the rate of {n}" for n in self.state_names),
                  "the status", *(f"{n} after the jump" for n in self.state_names),
                  *(f"{n} latched" for n in self.state_names)]  # fmt: skip
        names = [*self.system.states, *self.reference_names]
        nx, at = len(self.system.states), names.index(angle)
        nominal = self.parameter_vector(dict(values))
        choices = {o.name: len(o.choices) for o in self.system.options if o.runtime}
        options = [choices.get(n, 0) for n in self.param_names]
        integer = np.array([n in self.integer_states for n in self.state_names], dtype=bool)

        def declared(field_names):  # (lo, hi) of each declared field, else None
            found = [None if n in self.wraps else self.system.declared_range(n, self)
                     for n in field_names]  # (a wrapped angle's range bounds nothing: a
            # heading declared +-1e12 would move by round-off there, not by a turn)
            return [None if f is None else (float(f[1][0]), float(f[1][1])) for f in found]

        spans = {"xr": declared(names), "z": declared(self.state_names),
                 "p": [next((q.range for q in self.system.param_table if q.name == n), None)
                       for n in self.param_names]}  # fmt: skip

        def draw(key: str, wide: bool, center: np.ndarray | None = None) -> np.ndarray:
            """Half the points near unit scale (parameters near their values), half over
            the declared ranges (else ten times wider, parameters off by their size)."""
            n = len(spans[key])
            if key == "p":
                near = center * np.exp(0.3 * rng.standard_normal(n)) + 0.1 * rng.standard_normal(n)
                far = center + (np.abs(center) + 1) * rng.standard_normal(n)
            else:
                near, far = rng.standard_normal(n), 10 * rng.standard_normal(n)
                if key == "xr":
                    far[at] = near[at]  # the angle moved: where a few turns are exact
            if not wide:
                return near
            for k, span in enumerate(spans[key]):
                if span is not None:  # (by halves: +-1e308 is a range, its width no number)
                    lo, hi = float(span[0]) / 2, float(span[1]) / 2
                    far[k] = lo + hi + (hi - lo) * rng.uniform(-1.0, 1.0)
            return far

        found = []
        for point in range(points):
            wide = point % 2 == 1
            xr, z, p = draw("xr", wide), draw("z", wide), draw("p", wide, nominal)
            z[integer] = np.round(z[integer] if wide else 3 * z[integer])  # (within its span)
            for k, count in enumerate(options):
                if count:
                    p[k] = float(rng.integers(count))
            turns = int(rng.choice([-3, -2, -1, 1, 2, 3]))
            moved = xr.copy()
            moved[at] += 2 * math.pi * turns
            a, b = (np.asarray(law(v[:nx], v[nx:], z, p, self.system.period)).ravel()
                    for v in (xr, moved))  # fmt: skip
            with np.errstate(invalid="ignore"):
                bad = ~((np.abs(a - b) <= 1e-6 * (1 + np.abs(a)))
                        | (~np.isfinite(a) & ~np.isfinite(b)))  # fmt: skip
            if bad.any():
                k = int(np.argmax(bad))
                found.append((labels[k], a[k], b[k], xr[at], turns))
        return found[0] if len(found) >= 2 else None

    def check(self, values: dict[str, float]) -> None:
        """Refuse parameter values that make the scheduler unstable."""
        if self.scheduler is not None:
            pvec = self.system.p.vector(self.system.p.names())
            self.scheduler.check_hurwitz(pvec, self.system.values_vector(values))

    def step(self, h: float, method: str = "euler", values: dict[str, float] | None = None,
             integer: bool = False) -> Step:
        """The discrete controller at period h (Euler or exact zero-order hold).

        ``integer``: the step for integer (fixed-point) arithmetic, where every value is
        finite: the output stage leaves out its test for a non-finite command."""
        if not (h > 0 and math.isfinite(h)):
            raise JetgenError(f"sampling period h must be positive, got {h}")
        if method not in DISCRETIZATIONS:
            raise JetgenError(f"discretization {method!r}; valid: {', '.join(DISCRETIZATIONS)}")
        x, ref, z, p = self.system.x, self.ref, self.z, self.p
        hsym = self.system.h
        z_plus = ca.substitute(self.jump, hsym, ca.SX(h))
        squarings, norm_fun = 0, None
        if method == "euler" or self.n_scheduler == 0:
            advanced = self.latch + h * self.dz
        else:
            advanced, squarings, norm_fun = self._zoh(h, values)
        # Everything after the jump sees the post-jump state; h is now a number.
        u, z_next, status = (
            ca.substitute(ca.substitute(e, z, z_plus), hsym, ca.SX(h))
            for e in (self.u_integer if integer else self.u, advanced, self.status)
        )
        fun = ca.Function(
            f"{self.ident}_step",
            [x, ref, z, p],
            [u, z_next, status],
            ["x", "ref", "z", "p"],
            ["u", "z_next", "status"],
        )
        return Step(fun, h, method, squarings, norm_fun)

    def _zoh(self, h: float, values: dict[str, float] | None):
        """z_next = Phi z + Gamma b with [Phi Gamma] = expm([[A, I], [0, 0]] h).

        The scheduler is linear, dz = A(p) z + b(x, ref, p); b is held over the
        sample.  The exponential is a 16-term Taylor series after 2^s scaling,
        symbolic in p; s is chosen from the nominal values so that the scaled
        norm is at most 1/2, where the truncation error is below 1e-19.
        """
        n = self.n_scheduler
        z, dz = self.z[:n, 0], self.dz[:n, 0]
        A = ca.jacobian(dz, z)
        if ca.depends_on(A, ca.vertcat(self.system.x, self.ref, self.z)):
            raise JetgenError(f"{self.name}: scheduler is not linear; zoh needs a linear filter")
        b = ca.substitute(dz, z, ca.DM.zeros(n))
        M = ca.vertcat(ca.horzcat(A, ca.SX.eye(n)), ca.SX.zeros(n, 2 * n)) * h
        all_params = self.system.p.vector(self.system.p.names())
        norm_fun = ca.Function("zoh_norm", [all_params], [ca.norm_1(M)])
        nominal = values or self.system.nominal_values()
        norm = float(norm_fun(self.system.values_vector(nominal)))
        squarings = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
        X = M / 2**squarings
        E, term = ca.SX.eye(2 * n), ca.SX.eye(2 * n)
        for k in range(1, 17):
            term = ca.mtimes(term, X) / k
            E = E + term
        for _ in range(squarings):
            E = ca.mtimes(E, E)
        Phi, Gamma = E[:n, :n], E[:n, n:]
        scheduled = ca.mtimes(Phi, z) + ca.mtimes(Gamma, b)
        rest = self.latch[n:, 0] + h * self.dz[n:, 0]  # other states by Euler, memory latched
        return ca.vertcat(scheduled, rest), squarings, norm_fun
