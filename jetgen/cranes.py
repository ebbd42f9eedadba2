"""The general class of cranes (Definition 5.1, Theorems 5.1-5.2, (5.62)-(5.68)) from geometry.

A ``CraneGeometry`` says what Definition 5.1 needs, for cranes whose
structure does not move (d = 0):

- the working space dimension q (2 or 3, the last axis up);
- where the h secondary cables leave the structure for the main pulley
  (a motor, or the last fixed pulley on their way), ``secondary``;
- where the main cable leaves the structure for the main pulley,
  ``main``; it runs through the main pulley down to the load;
- whether the main pulley rides a rail at height ``rail`` (c = 1, then
  h = q - 1 by (A4)), or hangs free (c = 0, h = q).

Coordinates may be numbers or parameter names.  ``build`` turns it into a
FlatSystem:

- model: Lagrange equations (``jetgen.mechanics``) in minimal coordinates,
  the load x and the free coordinates of the main pulley x0, with the cable
  lengths L_i = |x0 - a_i| and L_{h+1} = |x0 - a_main| + |x - x0| as
  expressions (so no multiplier is left), the load m, the pulley m0 and
  winch inertias m_i on their cables, T_i pulling on L_i;
- flat output (Theorem 5.2): the load and, without rail, the pulley's height
  (h + d + 1 - q = 1 coordinate), orders 3 and 1 (Remark 5.3);
- flat maps: the main pulley lies on the load's line of force,
  x0 = y + mu (ddy + g e_q), with mu fixed by the rail height or by the
  pulley's flat coordinate; the inputs by inverse dynamics;
- ``jsc``: scheduler (5.62) in tracking form (5.69), p = 1, the secondary
  cables by (5.68) with the NOTES.md sign, T_i = T_i_hat - kp xi_i - kd dxi_i,
  xi_i = L_i - L_i_hat; the main cable by ``t2`` as for the overhead crane:
  ``pd`` (5.138) on L_{h+1}, or ``ff`` (T_{h+1} = T_{h+1}_hat, the text's
  general rule).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca

from .blocks import pd_track
from .controller import Controller, Scheduled
from .errors import JetgenError
from .flatsys import FlatSystem, Scenario, controller
from .mechanics import Mechanism
from .params import Option, Param, Symbols
from .scheduler import Chain, JetScheduler

Point = Sequence[float | str]
AXES = "123"


@dataclass(frozen=True)
class CraneGeometry:
    name: str
    title: str
    q: int
    secondary: tuple[Point, ...]
    main: Point
    rail: float | str | None = None  # rail height, None: no rail
    params: tuple[Param, ...] = ()  # geometric parameters named in the points
    scenarios: tuple[Scenario, ...] = ()
    masses: dict[str, float] = field(default_factory=dict)  # defaults of m, m0, m1..

    def __post_init__(self):
        if self.q not in (2, 3):
            raise JetgenError(f"crane {self.name}: working space dimension q is 2 or 3")
        c = 0 if self.rail is None else 1
        h = self.q - c  # (A4) with d = 0
        if len(self.secondary) != h:
            raise JetgenError(
                f"crane {self.name}: q = {self.q}, c = {c} needs h = q - d - c = {h} secondary "
                f"cables to the main pulley (A4), got {len(self.secondary)}"
            )
        for point in (*self.secondary, self.main):
            if len(point) != self.q:
                raise JetgenError(f"crane {self.name}: point {point} is not in R^{self.q}")

    @property
    def h(self) -> int:
        return len(self.secondary)

    @property
    def has_rail(self) -> bool:
        return self.rail is not None


def _value(entry, p: Symbols):
    return p[entry] if isinstance(entry, str) else ca.SX(float(entry))


def _point(point: Point, p: Symbols) -> ca.SX:
    return ca.vertcat(*(_value(e, p) for e in point))


def build(geometry: CraneGeometry) -> type[FlatSystem]:
    """A FlatSystem subclass for the crane; instantiate it to use it."""
    geo = geometry
    q, h = geo.q, geo.h
    load = [f"x{a}" for a in AXES[:q]]
    free = [f"x0{a}" for a in AXES[: q - 1 if geo.has_rail else q]]
    coords = load + free
    out_names = tuple(load if geo.has_rail else load + [f"x0{AXES[q - 1]}"])
    masses = {"m": 2.0, "m0": 1.0, **{f"m{i + 1}": 1.0 for i in range(h + 1)}, **geo.masses}
    params = (
        *geo.params,
        *(Param(n, v, "load mass" if n == "m" else "main pulley mass" if n == "m0"
                else f"inertia of motor {n[1:]} on its cable", "kg")
          for n, v in masses.items()),
        Param("g", 9.81, "gravity", "m/s^2"),
        Param("k1", -16.0, "load scheduler gain on y (5.62)", "1/s^4"),
        Param("k2", -32.0, "load scheduler gain on dy", "1/s^3"),
        Param("k3", -24.0, "load scheduler gain on chi", "1/s^2"),
        Param("k4", -8.0, "load scheduler gain on dchi", "1/s"),
        Param("kq1", -4.0, "pulley-coordinate gain on y (5.62), second line", "1/s^2"),
        Param("kq2", -4.0, "pulley-coordinate gain on dy", "1/s"),
        Param("kp", 100.0, "cable position gain (5.68)", "N/m"),
        Param("kd", 20.0, "cable velocity gain (5.68)", "N s/m"),
    )  # fmt: skip

    class Crane(FlatSystem):
        name = geo.name
        title = geo.title
        states = (*coords, *(f"d{n}" for n in coords))
        inputs = tuple(f"T{i + 1}" for i in range(h + 1))
        outputs = out_names
        orders = tuple(3 if n in load else 1 for n in out_names)
        plane = (load[0], load[-1])
        scenarios = geo.scenarios
        geometry = geo

        # -- geometry and mechanism ----------------------------------------------------------
        def pulley(self, qv, p) -> ca.SX:
            """The main pulley's position from the coordinates (the rail fixes its height)."""
            x0 = qv[q:]
            if geo.has_rail:
                x0 = ca.vertcat(x0, _value(geo.rail, p))
            return x0

        def cables(self, qv, p) -> ca.SX:
            """L_1..L_h to the main pulley, then the main cable through it to the load."""
            x, x0 = qv[:q], self.pulley(qv, p)
            lengths = [ca.norm_2(x0 - _point(a, p)) for a in geo.secondary]
            lengths.append(ca.norm_2(x0 - _point(geo.main, p)) + ca.norm_2(x - x0))
            return ca.vertcat(*lengths)

        def mechanism(self, x, p, forces=None) -> Mechanism:
            qv, dq = x[: len(coords)], x[len(coords) :]
            mech = Mechanism(qv, dq, p.g, vertical=q - 1)
            mech.point_mass(p.m, qv[:q])
            mech.point_mass(p.m0, self.pulley(qv, p))
            L = self.cables(qv, p)
            for i in range(h + 1):
                mech.inertia(p[f"m{i + 1}"], L[i])
                if forces is not None:
                    mech.pull(forces[i], L[i])
            return mech

        def model(self, x, u, p):
            return self.mechanism(x, p, u).rhs()

        # -- flatness (Theorem 5.2) -------------------------------------------------------------
        def flat_output(self, x, p):
            return ca.vertcat(*(x[coords.index(n)] for n in out_names))

        def pulley_of_jet(self, jet, p) -> ca.SX:
            y = ca.vertcat(*(jet[i, 0] for i in range(q)))
            force = ca.vertcat(*(jet[i, 2] for i in range(q)))  # (ddy + g e_q)
            force[q - 1] = force[q - 1] + p.g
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
            x = self.phi_x(jet, p)
            ddx = self.jet.d(x[len(coords) :])
            return ca.substitute(T, ca.vertcat(self.x, ddq), ca.vertcat(x, ddx))

        # -- the jet-scheduling controller (5.62)-(5.69) ------------------------------------
        @controller("jsc", "(5.62), (5.68): PD on the secondary cables, T2 by option t2")
        def jsc(self, p, options):
            load_gains = [p.k1, p.k2, p.k3, p.k4]
            chains = [Chain(3, 1, load_gains) if n in load else Chain(1, 1, [p.kq1, p.kq2])
                      for n in out_names]  # fmt: skip
            sched = JetScheduler(self.outputs, chains)
            sj = Scheduled(self, sched)
            qv, dq = self.x[: len(coords)], self.x[len(coords) :]
            L = self.cables(qv, p)
            dL = ca.jtimes(L, qv, dq)
            Lh, dLh = ca.substitute([L, dL], [self.x], [sj.x_hat])  # on the scheduled jet
            Th = sj.u_hat
            pd = pd_track(Th, L - Lh, dL - dLh, p.kp, p.kd)
            if options["t2"] == "ff":
                pd[h] = Th[h]  # the main cable by its feed-forward alone
            return Controller(self, "jsc", pd, sched)

    Crane.params = params
    Crane.options = (Option("t2", "pd", ("pd", "ff"), "main cable: (5.138) or T_hat"),)
    Crane.__name__ = Crane.__qualname__ = "".join(w.capitalize() for w in geo.name.split("-"))
    return Crane


# The overhead crane of section 5.2.1 described by its geometry: motor 1 at (l, 0) pulls
# the trolley along the rail at height 0, the main cable leaves motor 2 at the origin.
OVERHEAD = CraneGeometry(
    name="overhead-crane-built", title="overhead crane built from its geometry (Def. 5.1)",
    q=2, secondary=(("l", 0.0),), main=(0.0, 0.0), rail=0.0,
    params=(Param("l", 5.0, "position of motor 1 on the rail", "m"),),
    masses={"m0": 1.0, "m1": 0.0, "m2": 1.0},
)  # fmt: skip

# SpiderCrane as designed in section 5.2.1: three pylons with pulleys at height 0 on a
# circle of radius 2 m, a gibbet pulley 1 m above their centre guiding the main cable
# through the ring (the main pulley) to the load.
SPIDER_DESIGN = CraneGeometry(
    name="spidercrane-design", title="SpiderCrane design of 5.2.1: three pylons and a gibbet",
    q=3, secondary=((2.0, 0.0, 0.0), (-1.0, 3**0.5, 0.0), (-1.0, -(3**0.5), 0.0)),
    main=(0.0, 0.0, 1.0), masses={"m": 2.0, "m0": 0.5},
    scenarios=(Scenario(
        "stabilize", "load from (0.5, -0.4, -3.5) to (0, 0, -3), ring at -1 m",
        {"x1_0": 0.5, "x2_0": -0.4, "x3_0": -3.5, "x01_0": 0.3, "x02_0": -0.2, "x03_0": -1.3},
        duration=15.0, reference=lambda t, p: ca.vertcat(0 * t, 0 * t, -3.0 + 0 * t, -1.0 + 0 * t),
    ),),
)  # fmt: skip
