"""The unstable linear system of thesis section 3.6, (3.54)-(3.60).

    dx1 = x1 + x2,   dx2 = 2 x1 + c x2 + u        (c = 1 nominal, (3.60) perturbs it)

Flat output y = x1 with r = 1; the flat maps follow from (3.55).  The
controllers are designed for the nominal model; ``c`` acts on the plant only.

- ``jsc``: scheduler (3.56) with both poles at -k, P law (3.57) on x2.
  Closed-loop poles {-k, -k, 2 - kp} (3.58).
- ``state-feedback``: the static feedback (3.59) with the sign that places
  both poles at -k, u = -(3 + 2k + k^2) x1 - (2 + 2k) x2 (NOTES.md).
"""

from __future__ import annotations

import casadi as ca

from ..controller import Controller, Scheduled
from ..flatsys import FlatSystem, Scenario, controller
from ..params import Param
from ..scheduler import Chain, JetScheduler, binomial_gains

A_NOMINAL = ((1.0, 1.0), (2.0, 1.0))


class Linear2(FlatSystem):
    name = "linear2"
    # where the fixed-point tolerance is claimed
    fixed_claims = (("jsc", "nominal"), ("jsc", "perturbed"))
    title = "unstable linear system (3.54) with the perturbation c of (3.60)"
    states = ("x1", "x2")
    inputs = ("u",)
    limits = {"u": 1e4}  # a mathematical example: a bound against runaway, no actuator
    outputs = ("y",)
    orders = (1,)
    params = (
        Param("k", 1.0, "scheduler: both poles at -k (3.56)", valid="> 0"),
        Param("kp", 5.0, "proportional gain on x2 - x2_hat (3.57)", valid="> 0"),
        Param("c", 1.0, "plant entry A_p[2,2] (3.60); 1 is the nominal model"),
    )
    scenarios = (
        Scenario("nominal", "from x = (1, 0) on the nominal plant",
                 {"x1_0": 1.0, "x2_0": 0.0}, duration=10.0),
        Scenario("perturbed", "from x = (1, 0) with c = 4, beyond the state feedback's reach",
                 {"x1_0": 1.0, "x2_0": 0.0, "c": 4.0, "kp": 10.0}, duration=10.0),
    )  # fmt: skip

    def model(self, x, u, p):
        A = ca.DM(A_NOMINAL)
        return ca.mtimes(A, x) + ca.vertcat(0, u)

    def plant(self, xp, u, p, t):
        return ca.vertcat(xp[0] + xp[1], 2 * xp[0] + p.c * xp[1] + u)

    def flat_output(self, x, p):
        # y = (0 1) C^-1 x with the controllability matrix C = (B, AB) = [[0, 1], [1, 1]].
        B = ca.DM([0, 1])
        C = ca.horzcat(B, ca.mtimes(ca.DM(A_NOMINAL), B))
        return ca.mtimes(ca.DM([[0, 1]]), ca.mtimes(ca.inv(C), x))

    def phi_x(self, jet, p):
        y, dy = jet[0, 0], jet[0, 1]
        return ca.vertcat(y, dy - y)

    def phi_u(self, jet, p):
        y, dy, ddy = jet[0, 0], jet[0, 1], jet[0, 2]
        return ddy - 2 * dy - y

    @controller("jsc", "jet scheduler (3.56), P law (3.57): poles {-k, -k, 2 - kp}")
    def jsc(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(1, 0, binomial_gains(p.k, 1))])
        sj = Scheduled(self, scheduler)
        u = sj.u_hat - p.kp * (self.x[1] - sj.x_hat[1])
        return Controller(self, "jsc", u, scheduler)

    @controller("state-feedback", "static state feedback (3.59), both poles at -k")
    def state_feedback(self, p, options):
        u = -(3 + 2 * p.k + p.k**2) * self.x[0] - (2 + 2 * p.k) * self.x[1]
        return Controller(self, "state-feedback", u)


SYSTEM = Linear2
