"""A two-link arm in a vertical plane, a torque at each joint: a model derived from its masses.

Point masses m1 at the elbow and m2 at the hand, on links l1 and l2; q1 is the upper link's
direction from the horizontal, q2 the forearm's relative to it.  ``jetgen.Mechanism`` takes
the Lagrange equations from the masses, so the file writes no equation of motion:

    M(q) ddq + b(q, dq) = (tau1, tau2).

The arm is fully actuated, so the joint angles (q1, q2) are a flat output: phi_x reads the
state from their jet, and phi_u is the inverse dynamics of the same mechanism on the jet.

The controller schedules the joint speeds from the measured angles (one chain per joint,
poles at -k), feeds the torques of the scheduled motion forward and closes a D loop on the
speeds, as the thesis's JSC does.

    jetgen simulate arm.py --scenario lift --plot lift.png
    jetgen generate arm.py --variant fixed
    jetgen compare arm.py --scenario wave --variant fixed
    jetgen count arm.py --variant fixed
"""

import casadi as ca

from jetgen import (
    Chain,
    Controller,
    FlatSystem,
    JetScheduler,
    Mechanism,
    Param,
    Scenario,
    Scheduled,
    binomial_gains,
    controller,
)


def arm(q, dq, p) -> Mechanism:
    """The two masses on their links.  ``point_mass_on_links`` keeps cos^2 + sin^2 = 1 out of
    the kinetic energy: the fixed-point step takes 0.36 of the instructions it takes with the
    masses' positions given to ``point_mass`` (1578 against 4342 on the M0)."""
    upper, forearm = (p.l1, q[0]), (p.l2, q[0] + q[1])
    mechanism = Mechanism(q, dq, p.g)
    mechanism.point_mass_on_links(p.m1, [upper])
    mechanism.point_mass_on_links(p.m2, [upper, forearm])
    return mechanism


def wave(t, p):
    """Both joints waving about the arm hanging down, the elbow at twice the rate."""
    return ca.vertcat(-ca.pi / 2 + p.a1 * ca.sin(p.w * t), p.a2 * ca.sin(2 * p.w * t))


def lift(t, p):
    """From hanging down to the upper link level and the forearm up, along a smooth ramp."""
    s = ca.fmin(t / p.T, 1)
    ramp = s * s * s * (10 - 15 * s + 6 * s * s)
    return ca.vertcat(-ca.pi / 2 + ramp * ca.pi / 2, ramp * ca.pi / 2)


HANGING = {"q1_0": -ca.pi / 2, "q2_0": 0.0, "dq1_0": 0.0, "dq2_0": 0.0}


class Arm(FlatSystem):
    name = "arm"
    title = "two-link arm in a vertical plane, a torque at each joint"
    states = ("q1", "q2", "dq1", "dq2")
    inputs = ("tau1", "tau2")
    outputs = ("q1", "q2")
    orders = (1, 1)
    period = 0.002
    limits = {"tau1": 40.0, "tau2": 20.0}
    # What the fixed-point C holds: joints within +-4 rad, speeds 20 rad/s, 200 rad/s^2.
    ranges = {"q1": (-4.0, 4.0), "q2": (-4.0, 4.0), "dq1": (-20.0, 20.0), "dq2": (-20.0, 20.0),
              "ddq1": (-200.0, 200.0), "ddq2": (-200.0, 200.0)}
    fixed_claims = (("jsc", "wave"), ("jsc", "lift"))
    params = (
        Param("m1", 1.0, "mass at the elbow", "kg", valid="> 0"),
        Param("m2", 0.5, "mass at the hand", "kg", valid="> 0"),
        Param("l1", 0.4, "upper link", "m", valid="> 0"),
        Param("l2", 0.3, "forearm", "m", valid="> 0"),
        Param("g", 9.81, "gravity", "m/s^2"),
        Param("k", 20.0, "scheduler poles at -k", "1/s", valid="> 0"),
        Param("kd", 5.0, "gain on the joint speeds' error dq - dq_hat", "N m s", valid="> 0"),
        Param("a1", 0.8, "wave amplitude of the shoulder", "rad"),
        Param("a2", 1.0, "wave amplitude of the elbow", "rad"),
        Param("w", 2.0, "wave rate", "rad/s"),
        Param("T", 1.5, "duration of the lift", "s", valid="> 0"),
    )
    scenarios = (
        Scenario("wave", "both joints waving, from 0.37 rad off the wave at rest",
                 {**HANGING, "q1_0": -1.2, "q2_0": 0.3}, duration=10.0, reference=wave),
        Scenario("lift", "from hanging down to the forearm up in T", HANGING, duration=4.0,
                 reference=lift),
    )

    def model(self, x, u, p):
        mechanism = arm(x[0:2], x[2:4], p)
        mechanism.pull(u[0], x[0]).pull(u[1], x[1])  # each torque turns its joint
        return mechanism.rhs()

    def flat_output(self, x, p):
        return x[0:2]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[1, 0], jet[0, 1], jet[1, 1])

    def phi_u(self, jet, p):
        q, dq, ddq = (ca.vertcat(jet[0, j], jet[1, j]) for j in range(3))
        return arm(q, dq, p).generalized_force(ddq)

    @controller("jsc", "jet scheduler: q measured, dq scheduled; a D loop on the joint speeds")
    def jsc(self, p, options):
        gains = binomial_gains(p.k, 1)
        scheduler = JetScheduler(self.outputs, [Chain(1, 0, gains), Chain(1, 0, gains)])
        sj = Scheduled(self, scheduler)
        u = sj.u_hat - p.kd * (self.x[2:4] - sj.x_hat[2:4])
        return Controller(self, "jsc", u, scheduler)


SYSTEM = Arm
