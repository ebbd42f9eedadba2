"""The general class of cranes (Definition 5.1, Theorems 5.1-5.2, (5.62)-(5.68)) from geometry.

A ``CraneGeometry`` says what Definition 5.1 needs, for cranes whose
structure does not move (d = 0):

- the working space dimension q (2 or 3, the last axis up);
- where the h secondary cables leave the structure for the main pulley
  (a motor, or the last fixed pulley on their way), ``secondary``;
- where the main cable leaves the structure for the main pulley,
  ``main``; it runs through the main pulley down to the load;
- whether the main pulley rides a rail at height ``rail`` (c = 1, then
  h = q - 1 by (A4)), or hangs free (c = 0, h = q);
- or, for the experimental SpiderCrane of section 5.6, ``hanging``: the
  load hangs under the main pulley (the ring) on a cable of that fixed
  length, ``main`` is None and the h = q cables to the ring are the only
  ones with motors; the ring's height then follows from the load and its
  horizontal coordinates (constraint (5.139)).

Coordinates may be numbers or parameter names.  ``build`` turns it into a
FlatSystem:

- model: Lagrange equations (``jetgen.mechanics``) in minimal coordinates,
  the load x and the free coordinates of the main pulley x0, with the cable
  lengths L_i = |x0 - a_i| and L_{h+1} = |x0 - a_main| + |x - x0| as
  expressions (so no multiplier is left), the load m, the pulley m0 and
  winch inertias m_i on their cables, T_i pulling on L_i;
- flat output (Theorem 5.2): the load and, without rail, the pulley's height
  (h + d + 1 - q = 1 coordinate), orders 3 and 1 (Remark 5.3); a hanging
  load alone (5.6.4);
- flat maps: the main pulley lies on the load's line of force,
  x0 = y + mu (ddy + g e_q), with mu fixed by the rail height, by the
  pulley's flat coordinate, or by the hanging cable's length
  (mu = L0 / |ddy + g e_q|, (5.150)-(5.152)); the inputs by inverse dynamics;
- ``jsc``: scheduler (5.62) in tracking form (5.69), p = 1, the secondary
  cables by (5.68) with the NOTES.md sign, T_i = T_i_hat - kp xi_i - kd dxi_i,
  xi_i = L_i - L_i_hat; the main cable by ``t2`` as for the overhead crane:
  ``pd`` (5.138) on L_{h+1}, or ``ff`` (T_{h+1} = T_{h+1}_hat, the text's
  general rule).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import casadi as ca

from .blocks import pd_track, solve_affine
from .controller import Controller, Memory, Scheduled, State
from .errors import JetgenError
from .flatsys import FlatSystem, Scenario, controller
from .mechanics import Mechanism
from .params import Option, Param, Symbols
from .scheduler import Chain, JetScheduler

Point = Sequence[float | str]
AXES = "123"
PUSH = 1  # status: a cable would have to push; its feed-forward is clamped to just taut
FALLING = 2  # status (hanging load): the scheduled load falls faster than g / 10
REACH = 4  # status (hanging load): the load measured as far from the ring as L0 or farther
# status (hanging load): the scheduled ring rises above the workspace, z_clear under the
# lowest winch, where the cables could not hold it; its length references stay at that height
WORKSPACE = 8


@dataclass(frozen=True)
class Winch:
    """DC-motor winches driven in voltage, (5.162)-(5.165), one per motor cable.

    The torque constant K_m (N m/A) is also the back-EMF constant (SI units); r is the cable
    paid out per motor radian (pulley radius over gear ratio).  A positive voltage winds the
    cable in: T = -(K_m / (R r)) (u + K_m dL / r), T the force on the length L.  The
    inductance (electrical time constant) is the plant's, not the model's: (5.165) inverts
    the static law.
    """

    Km: float  # N m/A
    R: float  # ohm
    r: float  # m of cable per motor radian


def winch_force(u, dL, p):
    """The force on a cable length from its winch's voltage u (the static motor law)."""
    return -(p.Km / (p.R_a * p.r_w)) * (u + p.Km * dL / p.r_w)


def winch_voltage(T, dL, p):
    """(5.165): the voltage that pulls with force T at the cable rate dL."""
    return -(p.R_a * p.r_w / p.Km) * T - p.Km * dL / p.r_w


@dataclass(frozen=True)
class CraneGeometry:
    name: str
    title: str
    q: int
    secondary: tuple[Point, ...]
    main: Point | None
    rail: float | str | None = None  # rail height, None: no rail
    params: tuple[Param, ...] = ()  # geometric parameters named in the points
    scenarios: tuple[Scenario, ...] = ()
    masses: dict[str, float] = field(default_factory=dict)  # defaults of m, m0, m1..
    hanging: float | str | None = None  # fixed length of the load's cable under the ring
    defaults: dict[str, float] = field(default_factory=dict)  # other parameters' defaults
    # (controller, scenario) where the fixed-point C is claimed within its tolerance
    fixed_claims: tuple[tuple[str, str], ...] = ()
    winch: Winch | None = None  # voltage-driven winches: the inputs are their voltages
    pull_only: bool = False  # the feed-forward never asks a cable to push (status PUSH)
    # Output limits by input name (FlatSystem.limits): a bound, or the parameter holding it.
    limits: dict[str, float | str] = field(default_factory=dict)

    def __post_init__(self):
        if self.q not in (2, 3):
            raise JetgenError(f"crane {self.name}: working space dimension q is 2 or 3")
        c = 0 if self.rail is None else 1
        h = self.q - c  # (A4) with d = 0
        if self.hanging is not None and (self.main is not None or self.rail is not None):
            raise JetgenError(f"crane {self.name}: a load hanging under the ring on a fixed "
                              "cable has no main cable to a motor and no rail")  # fmt: skip
        if self.hanging is None and self.main is None:
            raise JetgenError(f"crane {self.name}: give the main cable's point or hanging=L0")
        if len(self.secondary) != h:
            raise JetgenError(
                f"crane {self.name}: q = {self.q}, c = {c} needs h = q - d - c = {h} secondary "
                f"cables to the main pulley (A4), got {len(self.secondary)}"
            )
        for point in (*self.secondary, *(() if self.main is None else (self.main,))):
            if len(point) != self.q:
                raise JetgenError(f"crane {self.name}: point {point} is not in R^{self.q}")

    @property
    def h(self) -> int:
        return len(self.secondary)

    @property
    def has_rail(self) -> bool:
        return self.rail is not None

    @property
    def motors(self) -> int:
        """The cables with a motor: the h secondary ones and the main one unless it is fixed."""
        return self.h + (self.hanging is None)


def _any(conditions):
    out = conditions[0]
    for c in conditions[1:]:
        out = ca.logic_or(out, c)
    return out


def _value(entry, p: Symbols):
    return p[entry] if isinstance(entry, str) else ca.SX(float(entry))


def _point(point: Point, p: Symbols) -> ca.SX:
    return ca.vertcat(*(_value(e, p) for e in point))


def build(geometry: CraneGeometry) -> type[FlatSystem]:
    """A FlatSystem subclass for the crane; instantiate it to use it."""
    geo = geometry
    q, h = geo.q, geo.h
    hanging = geo.hanging is not None
    n_in = geo.motors
    load = [f"x{a}" for a in AXES[:q]]
    free = [f"x0{a}" for a in AXES[: q - 1 if geo.has_rail or hanging else q]]
    coords = load + free
    out_names = tuple(load if geo.has_rail or hanging else load + [f"x0{AXES[q - 1]}"])
    masses = {"m": 2.0, "m0": 1.0, **{f"m{i + 1}": 1.0 for i in range(n_in)}, **geo.masses}
    params = (
        *geo.params,
        *(Param(n, v, "load mass" if n == "m" else "main pulley mass" if n == "m0"
                else f"inertia of motor {n[1:]} on its cable", "kg",
                valid="> 0" if n == "m" else ">= 0")
          for n, v in masses.items()),
        Param("g", 9.81, "gravity", "m/s^2", valid="> 0"),
        Param("k1", -16.0, "load scheduler gain on y (5.62)", "1/s^4"),
        Param("k2", -32.0, "load scheduler gain on dy", "1/s^3"),
        Param("k3", -24.0, "load scheduler gain on chi", "1/s^2"),
        Param("k4", -8.0, "load scheduler gain on dchi", "1/s"),
        Param("kq1", -4.0, "pulley-coordinate gain on y (5.62), second line", "1/s^2"),
        Param("kq2", -4.0, "pulley-coordinate gain on dy", "1/s"),
        Param("kp", 100.0, "cable position gain (5.68)", "N/m", valid="> 0"),
        Param("kd", 20.0, "cable velocity gain (5.68)", "N s/m", valid=">= 0"),
    )  # fmt: skip
    if hanging:
        params = tuple(p for p in params if not p.name.startswith("kq")) + (
            Param("z_clear", 0.02, "the ring kept this far below the lowest winch (workspace)",
                  "m", valid=">= 0"),)  # fmt: skip
    if geo.winch is not None:
        w = geo.winch
        params = tuple(p for p in params if p.name not in ("kp", "kd")) + (
            Param("Km", w.Km, "winch motor torque (and back-EMF) constant (5.162)", "N m/A",
                  valid="> 0"),
            Param("R_a", w.R, "winch motor coil resistance (5.162)", "ohm", valid="> 0"),
            Param("r_w", w.r, "cable per motor radian: pulley radius / gear (5.163)", "m",
                  valid="> 0"),
            Param("kp", 80.0, "cable length gain on the motor voltage (Table 5.6)", "V/m",
                  valid="> 0"),
            Param("kd", 15.0, "cable rate gain on the motor voltage (Table 5.6)", "V s/m",
                  valid=">= 0"),
        )  # fmt: skip
    volts = geo.winch is not None
    unknown = set(geo.defaults) - {p.name for p in params}
    if unknown:
        raise JetgenError(f"crane {geo.name}: defaults for unknown parameters {sorted(unknown)}")
    params = tuple(replace(p, default=geo.defaults[p.name]) if p.name in geo.defaults else p
                   for p in params)  # fmt: skip

    class Crane(FlatSystem):
        name = geo.name
        title = geo.title
        states = (*coords, *(f"d{n}" for n in coords))
        inputs = tuple(f"{'u' if volts else 'T'}{i + 1}" for i in range(n_in))
        outputs = out_names
        orders = tuple(3 if n in load else 1 for n in out_names)
        plane = (load[0], load[-1])
        scenarios = geo.scenarios
        fixed_claims = geo.fixed_claims
        limits = geo.limits
        geometry = geo
        # C against Python on the positions (load, main pulley); the rates are reported
        compared_states = tuple(coords)

        # -- geometry and mechanism ----------------------------------------------------------
        def pulley(self, qv, p) -> ca.SX:
            """The main pulley's position from the coordinates (the rail fixes its height)."""
            x0 = qv[q:]
            if geo.has_rail:
                x0 = ca.vertcat(x0, _value(geo.rail, p))
            elif hanging:  # (5.139), the ring above the load
                # A measured state with the load L0 or farther beside the ring has no ring
                # height: it is taken L0 / 100 above the load (finite, and status REACH).
                off, length = qv[: q - 1] - x0, _value(geo.hanging, p)
                rise2 = ca.fmax(length**2 - ca.sumsqr(off), (length / 100) ** 2)
                x0 = ca.vertcat(x0, qv[q - 1] + ca.sqrt(rise2))
            return x0

        def _ceiling(self, p) -> ca.SX:
            """The highest the ring may go: z_clear below the lowest winch (hanging load)."""
            return ca.mmin(ca.vertcat(*(_value(a[q - 1], p) for a in geo.secondary))) - p.z_clear

        def cables(self, qv, p, workspace: bool = False) -> ca.SX:
            """L_1..L_h to the main pulley, then the main cable through it to the load.
            ``workspace``: with a hanging load's ring held below ``_ceiling`` (the lengths
            of the nearest point the winches can hold it at; status WORKSPACE)."""
            x, x0 = qv[:q], self.pulley(qv, p)
            if workspace:
                x0 = ca.vertcat(x0[: q - 1], ca.fmin(x0[q - 1], self._ceiling(p)))
            lengths = [ca.norm_2(x0 - _point(a, p)) for a in geo.secondary]
            if not hanging:
                lengths.append(ca.norm_2(x0 - _point(geo.main, p)) + ca.norm_2(x - x0))
            return ca.vertcat(*lengths)

        def mechanism(self, x, p, forces=None) -> Mechanism:
            qv, dq = x[: len(coords)], x[len(coords) :]
            mech = Mechanism(qv, dq, p.g, vertical=q - 1)
            mech.point_mass(p.m, qv[:q])
            mech.point_mass(p.m0, self.pulley(qv, p))
            L = self.cables(qv, p)
            for i in range(n_in):
                mech.inertia(p[f"m{i + 1}"], L[i])
                if forces is not None:
                    mech.pull(forces[i], L[i])
            return mech

        def cable_rates(self, x, p) -> ca.SX:
            qv, dq = x[: len(coords)], x[len(coords) :]
            return ca.jtimes(self.cables(qv, p), qv, dq)

        def forces(self, x, u, p) -> ca.SX:
            """The forces on the cable lengths: the inputs, or the winches' under voltages u."""
            return winch_force(u, self.cable_rates(x, p), p) if volts else u

        def model(self, x, u, p):
            return self.mechanism(x, p, self.forces(x, u, p)).rhs()

        # -- flatness (Theorem 5.2) -------------------------------------------------------------
        def flat_output(self, x, p):
            return ca.vertcat(*(x[coords.index(n)] for n in out_names))

        def pulley_of_jet(self, jet, p) -> ca.SX:
            y = ca.vertcat(*(jet[i, 0] for i in range(q)))
            force = ca.vertcat(*(jet[i, 2] for i in range(q)))  # (ddy + g e_q)
            force[q - 1] = force[q - 1] + p.g
            if hanging:  # (5.150)-(5.152): the cable along the force, of length L0
                return y + _value(geo.hanging, p) * force / ca.norm_2(force)
            height = _value(geo.rail, p) if geo.has_rail else jet[q, 0]
            mu = (height - y[q - 1]) / force[q - 1]
            return y + mu * force

        def phi_x(self, jet, p):
            x0 = self.pulley_of_jet(jet, p)
            qv = ca.vertcat(*(jet[i, 0] for i in range(q)), x0[: len(free)])
            return ca.vertcat(qv, self.jet.d(qv))

        def phi_u(self, jet, p):
            """Inverse dynamics: Q = M ddq + b = B T with B = dL/dq, solved for T."""
            ddq = ca.SX.sym("ddq", len(coords))
            mech = self.mechanism(self.x, p)
            B = ca.jacobian(self.cables(self.x[: len(coords)], p), self.x[: len(coords)]).T
            Q = mech.generalized_force(ddq)
            T = ca.solve(ca.mtimes(B.T, B), ca.mtimes(B.T, Q))
            if volts:  # (5.165) at the flat trajectory's cable rates
                T = winch_voltage(T, self.cable_rates(self.x, p), p)
            x = self.phi_x(jet, p)
            ddx = self.jet.d(x[len(coords) :])
            return ca.substitute(T, ca.vertcat(self.x, ddq), ca.vertcat(x, ddx))

        def force_of_jet(self, jet, p) -> ca.SX:
            """T_hat: the cable forces of the flat trajectory (phi_u before (5.165))."""
            if not volts:
                return self.phi_u(jet, p)
            x = self.phi_x(jet, p)
            return winch_force(self.phi_u(jet, p), ca.substitute(
                self.cable_rates(self.x, p), self.x, x), p)  # fmt: skip

        # -- the jet-scheduling controller (5.62)-(5.69) ------------------------------------
        @controller("jsc", "(5.62), (5.68): PD on the motor cables (main cable by t2, if any)")
        def jsc(self, p, options):
            load_gains = [p.k1, p.k2, p.k3, p.k4]
            chains = [Chain(3, 1, load_gains) if n in load else Chain(1, 1, [p.kq1, p.kq2])
                      for n in out_names]  # fmt: skip
            sched = JetScheduler(self.outputs, chains)
            sj = Scheduled(self, sched)
            qv = self.x[: len(coords)]
            L, dL = self.cables(qv, p), self.cable_rates(self.x, p)
            if hanging:  # the length references of the ring kept in the workspace
                held = self.cables(qv, p, workspace=True)
                Lh, dLh = ca.substitute([held, ca.jtimes(held, qv, self.x[len(coords):])],
                                        [self.x], [sj.x_hat])  # fmt: skip
            else:
                Lh, dLh = ca.substitute([L, dL], [self.x], [sj.x_hat])  # on the scheduled jet
            Th = sj(self.force_of_jet(self.jet, p)) if volts else sj.u_hat
            status = ca.SX(0)
            if geo.pull_only:
                # A cable only pulls: its tension, m_i ddL_hat - T_hat (the winch's equation
                # m_i ddL = T + tension), must not be negative.  Where it would be, the
                # nearest feasible command is the one that leaves the cable just taut.
                ddLh = sj.d(self.cables(self.x_of_jet[: len(coords)], p), 2)
                m_w = ca.vertcat(*(p[f"m{i + 1}"] for i in range(n_in)))
                taut = m_w * ddLh
                status = ca.if_else(_any([Th[i] > taut[i] for i in range(n_in)]), PUSH, 0)
                Th = ca.fmin(Th, taut)
            if hanging:  # where the flat maps leave the crane's physics: flagged
                vertical = sj.values[(q - 1, 2)] + p.g
                ring_h = ca.substitute(self.pulley(qv, p), self.x, sj.x_hat)
                status = (status + ca.if_else(vertical < p.g / 10, FALLING, 0)
                          + self._reach(qv, p)
                          + ca.if_else(ring_h[q - 1] > self._ceiling(p), WORKSPACE, 0))  # fmt: skip
            if volts:  # (5.165) at the measured cable rate, as the thesis writes it: the
                # back-EMF is compensated; the PD acts on the voltage (Table 5.6), and a cable
                # longer than scheduled is wound in (a positive voltage)
                u = winch_voltage(Th, dL, p) + p.kp * (L - Lh) + p.kd * (dL - dLh)
                return Controller(self, "jsc", u, sched, status=status)
            pd = pd_track(Th, L - Lh, dL - dLh, p.kp, p.kd)
            if not hanging and options["t2"] == "ff":
                pd[h] = Th[h]  # the main cable by its feed-forward alone
            return Controller(self, "jsc", pd, sched, status=status)

        def _reach(self, qv, p) -> ca.SX:
            """Status REACH: the load measured L0 or farther beside the ring (hanging load)."""
            if not hanging:
                return ca.SX(0)
            off = qv[: q - 1] - qv[q:]
            return ca.if_else(ca.sumsqr(off) >= _value(geo.hanging, p) ** 2, REACH, 0)

        # -- dynamic feedback linearization, the baseline (5.41)-(5.43) ------------------------
        @controller("dfl", "dynamic feedback linearization on the load cable's tension")
        def dfl(self, p, options):
            """The load's acceleration is its cable's tension lambda along the cable, less g:
            m ddy = lambda n - m g e_q, n the unit vector from the load to the main pulley.
            With lambda and dlambda as controller states (the extension gamma), the measured
            jet up to y^(3) is a function of (x, gamma), and the commands u with ddlambda solve
            y^(4) = v (the scheduler with p = r), the pulley's coordinate's y^(2) = v when it
            is an output, and "the model's tension under u equals lambda": all affine in the
            unknowns, one linear solve by AD, as for the overhead crane."""
            load_gains = [p.k1, p.k2, p.k3, p.k4]
            chains = [Chain(3, 3, load_gains) if n in load else Chain(1, 1, [p.kq1, p.kq2])
                      for n in out_names]  # fmt: skip
            sched = JetScheduler(self.outputs, chains)
            x, nq = self.x, len(coords)
            qv, dq = x[:nq], x[nq:]
            u = ca.SX.sym("u", n_in)
            lam, dlam, w = ca.SX.sym("lam"), ca.SX.sym("dlam"), ca.SX.sym("ddlam")
            acc = self.model(x, u, p)[nq:]  # the model's accelerations under the commands
            rope = self.pulley(qv, p) - qv[:q]
            n = rope / ca.norm_2(rope)
            gravity = ca.SX.zeros(q)
            gravity[q - 1] = p.g
            tension = p.m * ca.dot(n, acc[:q] + gravity)  # the model's lambda under u
            ddq = ca.vertcat(lam * n / p.m - gravity, acc[q:])  # the extended model
            ext, dext = ca.vertcat(x, lam, dlam), ca.vertcat(dq, ddq, dlam, w)
            jets, top = {}, []
            for i, name in enumerate(out_names):
                k = coords.index(name)
                jets[(i, 0)], expr = x[k], x[nq + k]
                order = 4 if name in load else 2
                for j in range(1, order + 1):
                    jets[(i, j)] = expr
                    if j < order:
                        expr = ca.jtimes(expr, ext, dext)
                top.append(jets[(i, order)])
                del jets[(i, order)]
            measured = dict(jets)
            if ca.depends_on(ca.vertcat(*measured.values()), ca.vertcat(u, w)):
                raise JetgenError(f"{geo.name}/dfl: the extended state does not determine "
                                  "the measured jet")  # fmt: skip
            v = sched.top(measured)
            residual = ca.vertcat(*(top[i] - v[i] for i in range(len(out_names))),
                                  tension - lam)  # fmt: skip
            solved = solve_affine(residual, ca.vertcat(u, w), f"{geo.name}/dfl")
            # The extension starts, at the first sample, from the tension that holds the load
            # at rest where it is measured: lambda = m g / n_q, dlambda = 0.
            rest = p.m * p.g / ca.fmax(n[q - 1], 0.1)
            weight = masses["m"] * 9.81
            states = [State(lam, dlam, default=weight), State(dlam, solved[n_in])]
            started = ca.SX.sym("started")
            jump = {"lam": ca.if_else(started, lam, rest), "dlam": ca.if_else(started, dlam, 0)}
            memory = [Memory(started, ca.SX(1), integer=True)]
            return Controller(self, "dfl", solved[:n_in], sched, measured=measured,
                              states=states, memory=memory, jump=jump,
                              status=self._reach(qv, p))  # fmt: skip

    Crane.params = params
    Crane.options = () if hanging else (
        Option("t2", "pd", ("pd", "ff"), "main cable: (5.138) or T_hat"),)
    Crane.__name__ = Crane.__qualname__ = "".join(w.capitalize() for w in geo.name.split("-"))
    return Crane


# The overhead crane of section 5.2.1 described by its geometry: motor 1 at (l, 0) pulls
# the trolley along the rail at height 0, the main cable leaves motor 2 at the origin.
# Table 5.1's start is the hand-written crane's: the trolley at 5 - L1(0) = 5.24 m.  Lengths
# here are distances, so motor 1 stands at l = 6 m, beyond the trolley's whole travel; the
# dynamics do not depend on l (L1 = l - x01 only shifts).
_TABLE_5_1 = {"x1_0": 4.0, "x2_0": -5.0, "x01_0": 5.24, "dx1_0": 0.0, "dx2_0": 1.25,
              "dx01_0": -0.06, "l": 6.0}  # fmt: skip
OVERHEAD = CraneGeometry(
    name="overhead-crane-built", title="overhead crane built from its geometry (Def. 5.1)",
    q=2, secondary=(("l", 0.0),), main=(0.0, 0.0), rail=0.0,
    params=(Param("l", 5.0, "position of motor 1 on the rail", "m", valid="> 0"),),
    masses={"m0": 1.0, "m1": 0.0, "m2": 1.0}, fixed_claims=(("jsc", "table5.1"),),
    limits={"T1": 1000.0, "T2": 1000.0},  # N: as overhead-crane's
    scenarios=(
        Scenario("table5.1", "Table 5.1: stabilize the load at (1, -3) (Fig. 5.5)", _TABLE_5_1,
                 duration=20.0, period=0.01,
                 reference=lambda t, p: ca.vertcat(1.0 + 0 * t, -3.0 + 0 * t)),
        Scenario("table5.2", "Table 5.1's start on the circle of Figs 5.7-5.9", _TABLE_5_1,
                 duration=30.0, period=0.01,
                 reference=lambda t, p: ca.vertcat(2.0 + ca.cos(0.2 * ca.pi * t),
                                                   -3.0 + ca.sin(0.2 * ca.pi * t))),
    ),
)  # fmt: skip

# SpiderCrane as designed in section 5.2.1: three pylons with pulleys at height 0 on a
# circle of radius 2 m, a gibbet pulley 1 m above their centre guiding the main cable
# through the ring (the main pulley) to the load.
SPIDER_DESIGN = CraneGeometry(
    name="spidercrane4", title="SpiderCrane as designed in 5.2.1: three pylons and a gibbet",
    q=3, secondary=((2.0, 0.0, 0.0), (-1.0, 3**0.5, 0.0), (-1.0, -(3**0.5), 0.0)),
    main=(0.0, 0.0, 1.0), masses={"m": 2.0, "m0": 0.5}, fixed_claims=(("jsc", "stabilize"),),
    # N: cable forces of a 2 kg load's crane, ten times its weight
    limits={"T1": 200.0, "T2": 200.0, "T3": 200.0, "T4": 200.0},
    scenarios=(Scenario(
        "stabilize", "load from (0.5, -0.4, -3.5) to (0, 0, -3), ring at -1 m",
        {"x1_0": 0.5, "x2_0": -0.4, "x3_0": -3.5, "x01_0": 0.3, "x02_0": -0.2, "x03_0": -1.3},
        duration=15.0, reference=lambda t, p: ca.vertcat(0 * t, 0 * t, -3.0 + 0 * t, -1.0 + 0 * t),
    ),),
)  # fmt: skip
