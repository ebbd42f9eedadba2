"""The overhead crane, thesis sections 5.2-5.5.

Model (5.12)-(5.16), derived by ``jetgen.mechanics`` rather than typed in:
load m at (x1, x2), trolley and its motor's inertia m0 + m1 moving with L1
(trolley at x01 = l - L1, (5.1)), the hoist winch's inertia m2 on L2, the
cable constraint (5.16) with multiplier lambda3, the motor forces T1, T2 on
L1, L2.  The state is (x1, x2, L1, L2) and their rates; lambda3 is eliminated
by differentiating (5.16) twice (5.17).

Flat output y = (x1, x2), r = (3, 3).  Flat maps (5.28)-(5.31): lambda3 from
the load's vertical equation, L1 where the cable direction meets the rail,
L2 from the constraint, T1, T2 by inverse dynamics of the same mechanism;
every rate and every hat quantity (dL1_hat, ddL1_hat, L2_hat, lambda_hat,
T1_hat, T2_hat) comes from the jet module by AD.

Controllers:

- ``jsc``: scheduler (5.55) with p = 1 in tracking form (5.69).  T1 by
  (5.57) with the NOTES.md sign, T1 = T1_hat - kp xi - kd dxi, xi = L1 - L1_hat,
  with (``t1=compensated``) or without (``t1=simple``, Remark 5.2, the
  thesis's simulations) the coupling term.  T2 by ``t2``: ``pd`` (5.138),
  ``ff`` (5.53), ``ratio`` (Theorem 5.3's law, exact for m2 = 0), ``exact``
  (5.136), ``approx`` (5.137).  The ``exact`` law needs the measured ddL2,
  which the thesis takes from an accelerometer; sampled, that reading would
  depend on the command being computed.  Here ddL2 comes from the model,
  which makes (5.136) the law that sets the model's lambda3 to lambda_hat.
- ``dfl``: dynamic feedback linearization (5.41)-(5.43), built as the
  scheduler with p = r (section 3.5) on the extension gamma = (lambda3,
  dlambda3): the measured jet up to y^(3) is a function of (x, gamma), and
  (T1, T2, ddlambda3) solve y^(4) = v together with "the plant's lambda3
  equals gamma1", all affine in the unknowns.

Laws that contain the true lambda3 (compensated T1, exact T2, DFL's T2) are
implicit: lambda3 depends on T1 and T2.  Since it is affine in them, the
commands come from one small linear solve, derived by AD, not by hand.

Singularities (5.5.1): the flat maps divide by x2 and by chi2 + g.  The
controller evaluates them with x2 limited to x2 <= -x2_min (status bit
LOAD_HIGH when that bites) and with chi2 + g kept above a_min by a C^2
smooth floor that is the identity for chi2 + g >= 2 a_min (status bit
WEIGHTLESS when it is active), so no command is ever infinite.

Plants: ``swing`` (default) is written independently, in trolley position
s, rope length rho between trolley and load and swing angle theta, with no
constraint at all; ``model`` is the controller's constrained model
integrated with Baumgarte stabilization.  Both take the Coulomb friction of
(5.72), -delta sgn(dL1), smoothed as delta * v / sqrt(v^2 + v_f^2) with
v_f = 1e-4 m/s: below v_f the friction is viscous, so a "static" error
creeps at a rate bounded by v_f; the tests measure errors at fixed times.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..blocks import pd_track, solve_affine
from ..controller import Controller, Memory, Scheduled, State
from ..errors import JetgenError
from ..flatsys import FlatSystem, Scenario, controller
from ..mechanics import Mechanism
from ..params import Option, Param
from ..plant import ModelPlant, Plant
from ..scheduler import Chain, JetScheduler

LOAD_HIGH = 1  # status: the load came up to x2 > -x2_min, the flat maps use -x2_min
WEIGHTLESS = 2  # status: chi2 + g was floored at a_min (planned free fall)

G = 9.81


def smooth_floor(z, c):
    """A C^2 ramp: 0 below -c, z above c, a piecewise quartic in between (s'' a bump)."""
    inner = 3 / (4 * c) * ((z + c) ** 2 / 2 - (z**4 - c**4) / (12 * c**2) - c * (z + c) / 3)
    return ca.if_else(z >= c, z, ca.if_else(z <= -c, 0, inner))


def coulomb(dL1, p):
    """The trolley's friction -delta sgn(dL1) of (5.72), viscous below v_f."""
    return -p.delta * dL1 / ca.sqrt(dL1**2 + p.v_f**2)


def _model_of_swing() -> ca.Function:
    """(s, rho, theta and rates; l) -> (x1, x2, L1, L2 and rates): the load hangs at rho
    from the trolley at s; L1 runs from motor 1 at l, L2 from motor 2 at 0 over the trolley."""
    xp, ell = ca.SX.sym("xp", 6), ca.SX.sym("l")
    s, rho, theta = ca.vertsplit(xp[:3])
    q = ca.vertcat(s + rho * ca.sin(theta), -rho * ca.cos(theta), ell - s, s + rho)
    return ca.Function("model_of_swing", [xp, ell], [ca.vertcat(q, ca.jtimes(q, xp[:3], xp[3:]))])


MODEL_OF_SWING = _model_of_swing()


def circle(t, p):
    w = 0.2 * np.pi
    return ca.vertcat(2.0 + ca.cos(w * t), -3.0 + ca.sin(w * t))


def hold(point):
    def reference(t, p):
        return ca.vertcat(point[0] + 0 * t, point[1] + 0 * t)

    return reference


GAINS = {"k1": -16.0, "k2": -32.0, "k3": -24.0, "k4": -8.0, "kp": 100.0, "kd": 20.0}
TABLE_5_1 = {"x1_0": 4.0, "x2_0": -5.0, "L1_0": -0.24, "dx1_0": 0.0, "dx2_0": 1.25,
             "dL1_0": 0.06, "l": 5.0, "m": 2.0, "m01": 1.0, "m2": 1.0, **GAINS}  # fmt: skip
TABLE_5_3 = {**TABLE_5_1, "L1_0": -0.53, "dx2_0": 1.26, "dL1_0": 0.07, "dchi2_0": -6.0,
             "m2": 10.0}  # fmt: skip


class OverheadCrane(FlatSystem):
    name = "overhead-crane"
    # where the fixed-point tolerance is claimed
    fixed_claims = (("jsc", "table5.1"), ("jsc", "table5.2"), ("jsc", "table5.3"),
                    ("dfl", "table5.1"), ("dfl", "table5.2"))
    title = "overhead crane (5.12)-(5.16), Coulomb friction on the trolley (5.72)"
    states = ("x1", "x2", "L1", "L2", "dx1", "dx2", "dL1", "dL2")
    inputs = ("T1", "T2")
    # N: a laboratory crane's motors (the thesis's scenarios ask at most 156 and 439 N)
    limits = {"T1": 1000.0, "T2": 1000.0}
    outputs = ("x1", "x2")
    orders = (3, 3)
    plane = ("x1", "x2")
    compared_states = ("x1", "x2", "L1", "L2")
    status_bits = (("LOAD_HIGH", LOAD_HIGH), ("WEIGHTLESS", WEIGHTLESS))
    params = (
        Param("l", 5.0, "distance of the trolley's motor from the origin (5.1)", "m", valid="> 0"),
        Param("m", 2.0, "load mass", "kg", valid="> 0"),
        Param("m01", 1.0, "trolley mass plus motor 1 inertia, m0 + m1", "kg", valid="> 0"),
        Param("m2", 1.0, "hoist motor inertia on L2", "kg", valid=">= 0"),
        Param("g", G, "gravity", "m/s^2", valid="> 0"),
        Param("k1", -16.0, "scheduler gain k_i1 on y_i (5.55)", "1/s^4"),
        Param("k2", -32.0, "scheduler gain k_i2 on dy_i", "1/s^3"),
        Param("k3", -24.0, "scheduler gain k_i3 on chi_i", "1/s^2"),
        Param("k4", -8.0, "scheduler gain k_i4 on dchi_i", "1/s"),
        Param("kp", 100.0, "cable position gain of (5.57)-(5.58)", "N/m", valid="> 0"),
        Param("kd", 20.0, "cable velocity gain of (5.57)-(5.58)", "N s/m", valid=">= 0"),
        Param("delta", 0.0, "Coulomb friction on the trolley (5.72), plant only", "N",
              valid=">= 0"),
        Param("v_f", 1e-4, "velocity below which the plant's friction is viscous", "m/s",
              valid="> 0"),
        Param("baumgarte", 20.0, "constraint stabilization rate of the model plant", "1/s",
              valid=">= 0"),
        Param("x2_min", 0.1, "flat maps use x2 <= -x2_min (5.5.1)", "m", valid=">= 0.001"),
        Param("a_min", 1.0, "chi2 + g is floored smoothly at a_min (5.5.1)", "m/s^2",
              valid=">= 0.01"),
    )
    options = (
        Option("t1", "simple", ("simple", "compensated"),
               "T1 without (Remark 5.2, (5.59)) or with the coupling term of (5.57)"),
        Option("t2", "pd", ("pd", "ff", "ratio", "exact", "approx"),
               "T2: (5.138), (5.53), Theorem 5.3, (5.136), (5.137)"),
    )  # fmt: skip
    scenarios = (
        Scenario("table5.1", "stabilize the load at (1, -3), Figs 5.5 (delta = 1.5: Fig. 5.6)",
                 TABLE_5_1, duration=20.0, reference=hold((1.0, -3.0)),
                 controllers=("jsc", "dfl")),
        Scenario("table5.2", "circle of radius 1 about (2, -3) at 0.2 pi rad/s, Figs 5.7-5.9",
                 TABLE_5_1, duration=30.0, reference=circle,
                 controllers=("jsc", "dfl")),
        Scenario("table5.3", "m2 = 10, dchi2(0) = -6: (5.137) diverges, (5.138) converges",
                 TABLE_5_3, duration=20.0, reference=hold((1.0, -3.0)),
                 controller="jsc"),
    )  # fmt: skip

    # -- the mechanism ------------------------------------------------------------------------
    def mechanism(self, x, p, forces=None) -> Mechanism:
        """(5.5)-(5.16) from masses and the cable constraint; ``forces`` pull on L1, L2."""
        q, dq = x[:4], x[4:]
        x1, x2, L1, L2 = ca.vertsplit(q)
        mech = Mechanism(q, dq, p.g, vertical=1)
        mech.point_mass(p.m, ca.vertcat(x1, x2))
        mech.inertia(p.m01, L1)  # trolley at l - L1 on the rail (no height change) + motor 1
        mech.inertia(p.m2, L2)
        mech.constrain(((x1 - p.l + L1) ** 2 + x2**2 - (L1 + L2 - p.l) ** 2) / 2)  # (5.16)
        if forces is not None:
            mech.pull(forces[0], L1).pull(forces[1], L2)
        return mech

    def model(self, x, u, p):
        return self.mechanism(x, p, u).rhs()

    def lam(self, x, u, p) -> ca.SX:
        """lambda3 of the model at state x under inputs u (5.17), affine in u."""
        return self.mechanism(x, p, u).multipliers()[0]

    def plant(self, xp, u, p, t):
        forces = ca.vertcat(u[0] + coulomb(xp[6], p), u[1])
        return self.mechanism(xp, p, forces).rhs(baumgarte=p.baumgarte)

    def make_plants(self):
        return [SwingPlant(self), ConstrainedPlant(self)]

    # -- flatness (5.28)-(5.31) ---------------------------------------------------------------
    def flat_output(self, x, p):
        return x[0:2]

    def lam_of_jet(self, jet, p) -> ca.SX:
        return p.m * (jet[1, 2] + p.g) / jet[1, 0]  # (5.28)

    def positions_of_jet(self, jet, p) -> ca.SX:
        y1, y2 = jet[0, 0], jet[1, 0]
        L1 = p.m * jet[0, 2] / self.lam_of_jet(jet, p) + p.l - y1  # (5.29)
        L2 = p.l - L1 + ca.sqrt((y1 - p.l + L1) ** 2 + y2**2)  # (5.30)
        return ca.vertcat(y1, y2, L1, L2)

    def phi_x(self, jet, p):
        q = self.positions_of_jet(jet, p)
        return ca.vertcat(q, self.jet.d(q))

    def phi_u(self, jet, p):
        """Inverse dynamics on the flat trajectory: T1, T2 pull on L1, L2 with unit weight."""
        ddq, lam = ca.SX.sym("ddq", 4), ca.SX.sym("lam3")
        Q = self.mechanism(self.x, p).generalized_force(ddq, lam)[2:4]
        x = self.phi_x(jet, p)
        return ca.substitute(Q, ca.vertcat(self.x, ddq, lam),
                             ca.vertcat(x, self.jet.d(x[4:]), self.lam_of_jet(jet, p)))

    # -- controllers ----------------------------------------------------------------------------
    def _scheduler(self, p, level: int) -> JetScheduler:
        gains = [p.k1, p.k2, p.k3, p.k4]
        return JetScheduler(self.outputs, [Chain(3, level, gains), Chain(3, level, gains)])

    def _guarded(self, sj: Scheduled, p) -> ca.SX:
        """Limit x2 and floor chi2 + g in the jet the flat maps see; return the status."""
        values = sj.values
        y2 = values[(1, 0)]
        values[(1, 0)] = ca.fmin(y2, -p.x2_min)
        # chi2 and its two derivatives, through the smooth floor by the chain rule.
        chi = [values[(1, j)] for j in (2, 3, 4)]
        a = p.a_min
        z = ca.SX.sym("z")
        floor = a + smooth_floor(z - a, a) - p.g
        d1 = ca.jacobian(floor, z)
        d2 = ca.jacobian(d1, z)
        at = [ca.substitute(e, z, chi[0] + p.g) for e in (floor, d1, d2)]
        values[(1, 2)] = at[0]
        values[(1, 3)] = at[1] * chi[1]
        values[(1, 4)] = at[2] * chi[1] ** 2 + at[1] * chi[2]
        high = ca.if_else(y2 > -p.x2_min, LOAD_HIGH, 0)
        weightless = ca.if_else(chi[0] + p.g < 2 * a, WEIGHTLESS, 0)
        return high + weightless

    @controller("jsc", "(5.55), (5.57) and the T2 law of option t2 (default (5.138))")
    def jsc(self, p, options):
        sched = self._scheduler(p, level=1)
        sj = Scheduled(self, sched)
        status = self._guarded(sj, p)
        x = self.x
        x1, L1, L2, dL1, dL2 = x[0], x[2], x[3], x[6], x[7]
        xh = sj.x_hat
        L1h, L2h, dL1h, dL2h = xh[2], xh[3], xh[6], xh[7]
        T1h, T2h = ca.vertsplit(sj.u_hat)
        lamh = sj(self.lam_of_jet(self.jet, p))
        T = ca.SX.sym("T", 2)
        lam = self.lam(x, T, p)  # the model's lambda3 under the commands being solved for
        T1 = pd_track(T1h, L1 - L1h, dL1 - dL1h, p.kp, p.kd)  # (5.59)
        if options["t1"] == "compensated":
            T1 = T1 - lam * (x1 - L2) + lamh * (x1 - L2h)  # (5.57)
        rope, rope_h = L1 + L2 - p.l, L1h + L2h - p.l
        ddL2h = sj.d(self.positions_of_jet(self.jet, p)[3], 2)
        residual2 = {
            "pd": T[1] - pd_track(T2h, L2 - L2h, dL2 - dL2h, p.kp, p.kd),  # (5.138)
            "ff": T[1] - T2h,  # (5.53)
            "ratio": T[1] - T2h * rope / rope_h,  # Theorem 5.3 (m2 = 0)
            "exact": lam - lamh,  # (5.136) with the model's ddL2
            "approx": T[1] - ((T2h - p.m2 * ddL2h) * rope / rope_h + p.m2 * ddL2h),  # (5.137)
        }[options["t2"]]
        u = solve_affine(ca.vertcat(T[0] - T1, residual2), T)
        return Controller(self, "jsc", u, sched, status=status)

    @controller("dfl", "dynamic feedback linearization (5.41)-(5.43) as the scheduler p = r")
    def dfl(self, p, options):
        sched = self._scheduler(p, level=3)
        x = self.x
        lam, dlam = ca.SX.sym("lam"), ca.SX.sym("dlam")
        T, w2 = ca.SX.sym("T", 2), ca.SX.sym("ddlam")
        mech = self.mechanism(x, p, T)
        # Accelerations of the extended model: lambda3 is the state lam, not eliminated.
        ddq = ca.solve(mech.M, mech.forces - mech.b + mech.J.T * lam)
        ext, dext = ca.vertcat(x, lam, dlam), ca.vertcat(x[4:], ddq, dlam, w2)
        jets = {}
        for i in range(2):
            expr = x[4 + i]
            jets[(i, 0)], jets[(i, 1)] = x[i], expr
            for j in (2, 3, 4):
                expr = ca.jtimes(expr, ext, dext)
                jets[(i, j)] = expr
        measured = {k: v for k, v in jets.items() if k[1] <= 3}
        if ca.depends_on(ca.vertcat(*measured.values()), ca.vertcat(T, w2)):
            raise JetgenError("overhead-crane/dfl: the extended state does not determine y^(3)")
        v = sched.top(measured)
        residual = ca.vertcat(jets[(0, 4)] - v[0], jets[(1, 4)] - v[1], self.lam(x, T, p) - lam)
        solved = solve_affine(residual, ca.vertcat(T, w2))
        u, ddlam = solved[:2], solved[2]
        # The extension starts, at the first sample, from the static cable force: lambda3 =
        # m g / x2 (the load hanging at rest), dlambda3 = 0.  Given started_0 = 1, lam_0 and
        # dlam_0 are used as they are (default: the rest value of the tables' start).
        states = [State(lam, dlam, default=2.0 * G / -5.0), State(dlam, ddlam)]
        started = ca.SX.sym("started")
        rest = p.m * p.g / ca.fmin(x[1], -p.x2_min)
        jump = {"lam": ca.if_else(started, lam, rest), "dlam": ca.if_else(started, dlam, 0)}
        memory = [Memory(started, ca.SX(1), integer=True)]
        status = ca.if_else(x[1] > -p.x2_min, LOAD_HIGH, 0)
        return Controller(self, "dfl", u, sched, measured=measured, states=states,
                          memory=memory, jump=jump, status=status)  # fmt: skip


class _FromModelState:
    """Initial plant state from the model's x1, x2, L1 and rates; L2, dL2 from (5.16)."""

    initial_names = ("x1", "x2", "L1", "dx1", "dx2", "dL1")

    def swing_state(self, values) -> np.ndarray:
        """(s, rho, theta, ds, drho, dtheta) of the trolley-rope-angle coordinates."""
        x1, x2, L1 = values.get("x1_0", 0.0), values.get("x2_0", 0.0), values.get("L1_0", 0.0)
        dx1, dx2, dL1 = (values.get(n, 0.0) for n in ("dx1_0", "dx2_0", "dL1_0"))
        s, ds = values["l"] - L1, -dL1
        rx, ry, drx, dry = x1 - s, x2, dx1 - ds, dx2
        rho = float(np.hypot(rx, ry))
        if rho <= 0:
            raise JetgenError("overhead-crane: the load starts at the trolley")
        theta = float(np.arctan2(rx, -ry))
        drho = (rx * drx + ry * dry) / rho
        dtheta = (-ry * drx + rx * dry) / rho**2
        return np.array([s, rho, theta, ds, drho, dtheta])


class SwingPlant(_FromModelState, Plant):
    """The crane in trolley position s, rope length rho and swing angle theta: no constraint."""

    name = "swing"
    doc = "independent plant in trolley position, rope length and swing angle, friction (5.72)"
    states = ("s", "rho", "theta", "ds", "drho", "dtheta")
    substeps = 100

    def mechanism(self, xp, p, forces) -> Mechanism:
        q, dq = xp[:3], xp[3:]
        mech = Mechanism(q, dq, p.g, vertical=1)
        x1, x2, L1, L2 = ca.vertsplit(MODEL_OF_SWING(xp, p.l)[:4])
        mech.point_mass(p.m, ca.vertcat(x1, x2))
        mech.point_mass(p.m01, ca.vertcat(q[0], 0))  # trolley at s, with motor 1's inertia
        mech.inertia(p.m2, L2)
        mech.pull(forces[0] + coulomb(mech.velocity(L1), p), L1).pull(forces[1], L2)
        return mech

    def rhs(self, xp, u, p, t):
        return self.mechanism(xp, p, u).rhs()

    def measure(self, xp, p):
        return MODEL_OF_SWING(xp, p.l)

    def initial_state(self, values):
        return self.swing_state(values)


class ConstrainedPlant(_FromModelState, ModelPlant):
    """The controller's own constrained model with friction, Baumgarte-stabilized."""

    substeps = 100

    def __init__(self, system):
        super().__init__(system, "model", "the constrained model (5.70)-(5.73), Baumgarte")

    def initial_state(self, values):
        return np.asarray(MODEL_OF_SWING(self.swing_state(values), values["l"])).ravel()

    def constraint_residual(self, traj, values) -> np.ndarray:
        """|C| of (5.16) along a trajectory of this plant."""
        s = self.system
        pvec = s.p.vector(s.p.names())
        fun = s.mechanism(s.x, s.p).residual(pvec).map(len(traj.t))
        X = np.array([traj[n] for n in s.states])
        C, _ = fun(X[:4], X[4:], np.tile(s.values_vector(values)[:, None], (1, len(traj.t))))
        return np.abs(np.asarray(C)).ravel()


SYSTEM = OverheadCrane
