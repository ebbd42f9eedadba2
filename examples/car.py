"""A kinematic car (bicycle model) for jetgen: the README's "Your own system", as a file.

States: the rear axle's position (x1, x2) and the heading x3; inputs: the speed u1 of the
rear axle and the steering angle u2 of the front wheels, wheelbase L:

    dx1 = u1 cos x3,   dx2 = u1 sin x3,   dx3 = u1 tan(u2) / L.

The rear axle is a flat output (as in python-control's flatsys example): x3 is the
direction of its velocity, u1 its speed, and tan(u2) = L (dy1 ddy2 - dy2 ddy1) / |dy|^3.

The controller is jet scheduling as for the robot of chapter 4: a scheduler (4.14)-(4.15)
on (x1, x2) gives the scheduled velocity chi; the car drives at |chi| in the direction of
chi, and steers so that its yaw rate is the feedforward psi minus kp times the heading
error; the steering angle comes from the yaw rate by atan2 (finite at any speed).  Below
|chi| <= eps the car stops and holds its heading reference.

Run it (from any directory, with jetgen installed):

    jetgen simulate car.py --scenario circle --plot circle.png
    jetgen generate car.py --variant fixed
    jetgen compare car.py --scenario circle --variant fixed
"""

import casadi as ca

from jetgen import (
    Chain,
    Controller,
    FlatSystem,
    HeadingError,
    JetScheduler,
    Memory,
    Param,
    Scenario,
    Scheduled,
    controller,
    planar_heading,
    quotient,
)

STOPPED = 1  # status bit: |chi| <= eps, the car stands still


def circle(t, p):
    """A circle of radius r_ref about the origin at angular rate w_ref: a flat-output path."""
    return ca.vertcat(p.r_ref * ca.cos(p.w_ref * t), p.r_ref * ca.sin(p.w_ref * t))


GAINS = {"k1": -1.0, "k2": -2.0, "k3": -1.0, "k4": -2.0, "kp": 2.0}


class Car(FlatSystem):
    name = "car"
    title = "kinematic car, bicycle model with wheelbase L, flat output the rear axle"
    states = ("x1", "x2", "x3")
    inputs = ("u1", "u2")
    # Output limits: the commands are clamped here (status LIMITED); parameters u1_max and
    # u2_max, which --set overrides.  The steering stays short of a right angle, where
    # tan(u2) is infinite; the scenarios ask at most 4.1 m/s and 1.53 rad.
    limits = {"u1": 20.0, "u2": 1.56}
    outputs = ("x1", "x2")
    orders = (1, 1)
    plane = ("x1", "x2")
    angles = ("x3",)
    status_bits = (("STOPPED", STOPPED),)
    # What the fixed-point C holds: a 200 m square, speeds and accelerations up to 16.
    ranges = {"x1": (-100.0, 100.0), "x2": (-100.0, 100.0), "dx1": (-16.0, 16.0),
              "dx2": (-16.0, 16.0), "ddx1": (-16.0, 16.0), "ddx2": (-16.0, 16.0)}
    fixed_claims = (("jsc", "parking"), ("jsc", "circle"))
    params = (
        Param("k1", -1.0, "scheduler gain on x1", "1/s^2"),
        Param("k2", -2.0, "scheduler gain on chi1", "1/s"),
        Param("k3", -1.0, "scheduler gain on x2", "1/s^2"),
        Param("k4", -2.0, "scheduler gain on chi2", "1/s"),
        Param("kp", 2.0, "heading gain", "1/s"),
        Param("eps", 1e-3, "|chi| below which the car stops", "m/s"),
        Param("L", 3.0, "wheelbase", "m"),
        Param("r_ref", 10.0, "radius of the reference circle", "m"),
        Param("w_ref", 0.1, "angular rate of the reference circle", "rad/s"),
    )
    scenarios = (
        Scenario("parking", "from (-10, 5) heading east to a stop at the origin",
                 {**GAINS, "x1_0": -10.0, "x2_0": 5.0, "x3_0": 0.0}, duration=30.0),
        Scenario("circle", "from the origin onto a circle of 10 m at 0.1 rad/s",
                 {**GAINS, "x1_0": 0.0, "x2_0": 0.0, "x3_0": 0.0}, duration=120.0,
                 reference=circle),
    )

    def model(self, x, u, p):
        return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[0] * ca.tan(u[1]) / p.L)

    def flat_output(self, x, p):
        return x[0:2]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[1, 0], ca.atan2(jet[1, 1], jet[0, 1]))

    def phi_u(self, jet, p):
        dy1, dy2, ddy1, ddy2 = jet[0, 1], jet[1, 1], jet[0, 2], jet[1, 2]
        speed = ca.hypot(dy1, dy2)
        return ca.vertcat(speed, ca.atan(p.L * (dy1 * ddy2 - dy2 * ddy1) / speed**3))

    @controller("jsc", "jet scheduling: drive along the scheduled velocity, steer by atan2")
    def jsc(self, p, options):
        sched = JetScheduler(self.outputs, [Chain(1, 0, [p.k1, p.k2]),
                                            Chain(1, 0, [p.k3, p.k4])])  # fmt: skip
        sj = Scheduled(self, sched)
        chi1, chi2 = sched.chi[0][0], sched.chi[1][0]
        heading = planar_heading(chi1, chi2, p.eps)
        error = HeadingError(self.x[2], heading)
        dchi1, dchi2 = sj.values[(0, 2)], sj.values[(1, 2)]
        psi = quotient(chi1 * dchi2 - chi2 * dchi1, heading.speed**2)  # the yaw rate of chi
        yaw_rate = psi - p.kp * error.error
        moving = ca.logic_not(heading.singular)
        u1 = ca.if_else(moving, heading.speed, 0)
        u2 = ca.if_else(moving, ca.atan2(p.L * yaw_rate, heading.speed), 0)
        memory: list[Memory] = [*heading.memory, *error.memory]
        return Controller(self, "jsc", ca.vertcat(u1, u2), sched, memory=memory,
                          jump=error.jump, status=ca.if_else(heading.singular, STOPPED, 0),
                          wraps=error.wraps)  # fmt: skip


SYSTEM = Car
