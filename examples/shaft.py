"""A shaft whose angle is a flat output and whose reference winds for hours: jetgen's angle output.

    J ddth = tau,   the reference th_ref = W t (10 rad/s: 36000 rad in an hour).

The scheduler names th among its ``angles``: it reads the error th - th_ref modulo 2 pi, so
the shaft takes the short way to its reference, and the angle and its reference are read
modulo 2 pi by the C (binary angles in fixed point, principal values given to float).  Read
whole, the fixed C's angle and reference would leave their formats at 512 rad, 4x the
scenario's 100 rad, 51 s into a run.

    jetgen generate shaft.py --variant fixed
    jetgen sil shaft.py --variant fixed --duration 3600   # within 4.5e-5 rad/s of Python
"""

import casadi as ca

from jetgen import (
    Chain,
    Controller,
    FlatSystem,
    JetScheduler,
    Param,
    Scenario,
    Scheduled,
    binomial_gains,
    controller,
)


def turning(t, p):
    return p.W * t


class Shaft(FlatSystem):
    name = "shaft"
    states = ("th", "w")
    inputs = ("tau",)
    outputs = ("th",)
    orders = (1,)
    angles = ("th",)
    ranges = {"w": (-50.0, 50.0), "dth": (-50.0, 50.0), "ddth": (-200.0, 200.0)}
    params = (Param("J", 0.01, "inertia"), Param("k", 5.0, "poles"), Param("kd", 0.5, "D gain"),
              Param("W", 10.0, "reference rate"))
    scenarios = (Scenario("turn", "from rest onto the turning reference", {"th_0": 0.5},
                          duration=10.0, reference=turning),)

    def model(self, x, u, p):
        return ca.vertcat(x[1], u[0] / p.J)

    def flat_output(self, x, p):
        return x[0]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[0, 1])

    def phi_u(self, jet, p):
        return p.J * jet[0, 2]

    @controller("jsc", "speed scheduled from the angle, a D loop on it")
    def jsc(self, p, options):
        scheduler = JetScheduler(self.outputs, [Chain(1, 0, binomial_gains(p.k, 1))],
                                 angles=("th",))
        sj = Scheduled(self, scheduler)
        u = sj.u_hat - p.kd * (self.x[1] - sj.x_hat[1])
        return Controller(self, "jsc", u, scheduler)


SYSTEM = Shaft
