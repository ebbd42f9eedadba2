"""The triple integrator of thesis section 3.3.1, (3.5)-(3.11), with the drift of Fig. 3.4.

    y''' = v + c            (c: the unmodelled constant drift on the second derivative)

State (y, dy, ddy); flat output y with r = 2.  Controllers:

- ``state-feedback``: (3.6) v = k2 ddy + k1 dy + k0 y, poles all at -k.
- ``jsc``: (3.9) schedules dy and ddy (p = 0) with the same filter, and
  tracks them with q1, q2 (3.7).
- ``jsc-p1``: (3.10)-(3.11) schedules only ddy (p = 1), tracked with q1.

The scheduler gains k0, k1, k2 are the state feedback's, placed with all poles
at -k, so JSC and state feedback share their dominant dynamics.  With the
drift, the steady error of the state feedback is c / k^3; the JSC's shrinks as
1/q1 while the poles from k stay where they are.
"""

from __future__ import annotations

import casadi as ca

from ..controller import Controller, Scheduled
from ..flatsys import FlatSystem, Scenario, controller
from ..params import Param
from ..scheduler import Chain, JetScheduler, binomial_gains


class Chain3(FlatSystem):
    name = "chain3"
    # where the fixed-point tolerance is claimed
    fixed_claims = (("jsc", "drift"), ("jsc-p1", "drift"))
    title = "triple integrator (3.5) with a constant drift c (Fig. 3.4)"
    states = ("y", "dy", "ddy")
    inputs = ("v",)
    limits = {"v": 1e4}  # a mathematical example: a bound against runaway, no actuator
    outputs = ("y",)
    orders = (2,)
    params = (
        Param("k", 1.0, "scheduler / state feedback: all three poles at -k", valid="> 0"),
        Param("q1", 10.0, "tracking gain on chi - dy (3.7), or chi - ddy (3.10)", valid="> 0"),
        Param("q2", 10.0, "tracking gain on dchi - ddy (3.7)", valid="> 0"),
        Param("c", 0.0, "constant drift on the second derivative (Fig. 3.4)"),
    )
    scenarios = (
        Scenario("drift", "from rest at the origin, a drift c = 1 pushes y off", {"c": 1.0},
                 duration=30.0),
        Scenario("nominal", "from y = 1 at rest without drift", {"y_0": 1.0}, duration=20.0),
    )  # fmt: skip

    def model(self, x, u, p):
        return ca.vertcat(x[1], x[2], u)

    def plant(self, xp, u, p, t):
        return ca.vertcat(xp[1], xp[2], u + p.c)

    def flat_output(self, x, p):
        return x[0]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[0, 1], jet[0, 2])

    def phi_u(self, jet, p):
        return jet[0, 3]

    def _gains(self, p):
        return binomial_gains(p.k, 2)  # k0 = -k^3, k1 = -3k^2, k2 = -3k

    @controller("jsc", "(3.9): schedule dy and ddy (p = 0), track with q1, q2")
    def jsc(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(2, 0, self._gains(p))])
        sj = Scheduled(self, scheduler)
        v = scheduler.tracking_input(sj.actual(), [[p.q1, p.q2]], sj.measured)
        return Controller(self, "jsc", v, scheduler)

    @controller("jsc-p1", "(3.10)-(3.11): schedule ddy only (p = 1), track with q1")
    def jsc_p1(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(2, 1, self._gains(p))])
        sj = Scheduled(self, scheduler)
        v = scheduler.tracking_input(sj.actual(), [[p.q1]], sj.measured)
        return Controller(self, "jsc-p1", v, scheduler)

    @controller("state-feedback", "(3.6): v = k2 ddy + k1 dy + k0 y, poles at -k")
    def state_feedback(self, p, options):
        k0, k1, k2 = self._gains(p)
        v = k2 * self.x[2] + k1 * self.x[1] + k0 * self.x[0]
        return Controller(self, "state-feedback", v)


SYSTEM = Chain3
