"""Building blocks of the low-order loop, each with its guards written once.

A system file states its law with these; the guards that make a law safe in every
arithmetic (float round-off, a fixed-point zero, an angle that winds for hours) come
with the block instead of as comments in each system:

- ``planar_heading``: the direction of a scheduled planar velocity, held on the
  exceptional set where the velocity is numerically zero;
- ``HeadingError``: the error of a measured heading against that direction, unwrapped
  by a winding counter (4.24) and a count of the measured heading's own turns, so that
  the law reads the heading only modulo 2 pi (the C takes it as a binary angle);
- ``quotient``: a division whose denominator is tested in the arithmetic it runs in;
- ``pd_track``: PD tracking of a coordinate, T = T_hat - kp xi - kd dxi;
- ``atan2_inversion``: an input a such that tan(a) = num / den, by atan2;
- ``solve_affine``: the commands that zero a residual affine in them (implicit laws).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca

from .controller import Memory
from .errors import JetgenError

TWO_PI = 2.0 * math.pi


def wrap_angle(e):
    """e mapped into [-pi, pi)."""
    return e - TWO_PI * ca.floor((e + math.pi) / TWO_PI)


def principal(angle):
    """The principal value of an angle, in [-pi, pi] (IEEE remainder by 2 pi).

    The fixed-point C reads an angle field as a binary angle, where this is free."""
    return ca.remainder(angle, TWO_PI)


def quotient(num, den, valid=True, otherwise=0.0):
    """num / den where ``valid`` holds and den > 0, else ``otherwise``.

    The denominator itself is tested, not a bound on it: in fixed point a positive
    value can round to 0, and in float one can underflow.  The discarded branch
    divides by 1, so branch-free code never divides by zero.
    """
    ok = den > 0 if valid is True else ca.logic_and(valid, den > 0)
    return ca.if_else(ok, num / ca.if_else(ok, den, 1), otherwise)


@dataclass
class PlanarHeading:
    """The direction theta of a scheduled planar velocity (vx, vy), and its speed.

    On the exceptional set |v| <= eps the direction is rounding noise: theta holds its
    last value (memory ``ptheta``) and ``singular`` is true.
    """

    theta: ca.SX
    speed: ca.SX
    singular: ca.SX
    started: ca.SX  # 0 at the first sample, then 1
    ptheta: ca.SX  # theta at the previous sample
    memory: list[Memory] = field(default_factory=list)


def planar_heading(vx, vy, eps) -> PlanarHeading:
    speed = ca.hypot(vx, vy)
    singular = speed <= eps
    started, ptheta = ca.SX.sym("started"), ca.SX.sym("ptheta")
    theta = ca.if_else(ca.logic_and(singular, started), ptheta, ca.atan2(vy, vx))
    memory = [Memory(started, ca.SX(1), integer=True), Memory(ptheta, theta)]
    return PlanarHeading(theta, speed, singular, started, ptheta, memory)


def _turn(step):
    """+1 where an angle in [-pi, pi] wrapped upwards between two samples (jumped by
    about -2 pi), -1 where it wrapped downwards, else 0."""
    return ca.if_else(step < -math.pi, 1, ca.if_else(step > math.pi, -1, 0))


@dataclass
class HeadingError:
    """e = x3 + 2 pi k - theta (Prop. 4.1), read modulo 2 pi in x3.

    ``k`` (state ``kw``) is the winding counter (4.24): crossing the negative half-axis
    of the scheduled velocity is theta jumping by -+2 pi between two samples.  The
    measured heading enters through its principal value a3 and the count n3 of its own
    turns (state ``n3``), so that x3 = a3 + 2 pi n3 up to its whole turns at start:
    the law is 2 pi-periodic in x3 (``wraps``), and the two counters together stay
    small however long the vehicle circles.  ``counter=False`` gives Remark 4.7's
    error x3 - theta, which reads x3 itself.
    """

    heading: ca.SX  # the measured heading, any real
    direction: PlanarHeading  # the reference direction theta it tracks
    counter: bool = True
    memory: list[Memory] = field(default_factory=list, init=False)
    jump: dict[str, ca.SX] = field(default_factory=dict, init=False)
    error: ca.SX = field(init=False)

    def __post_init__(self):
        theta, started = self.direction.theta, self.direction.started
        if not self.counter:
            self.error = self.heading - theta
            return
        kw, n3, pa3 = ca.SX.sym("kw"), ca.SX.sym("n3"), ca.SX.sym("pa3")
        a3 = principal(self.heading)
        # theta dropping by 2 pi lowers k (4.24); a3 dropping by 2 pi is x3 passing +pi.
        self.jump["kw"] = kw - ca.if_else(started, _turn(theta - self.direction.ptheta), 0)
        # The jump counts a3's turn since the last sample and records a3 (pa3); the error
        # adds any turn since then, which is none at a sample (the term folds away in the
        # discrete step) but keeps e continuous in x3 within a continuous simulation's flow.
        self.jump["n3"] = n3 + ca.if_else(started, _turn(a3 - pa3), 0)
        self.jump["pa3"] = a3
        self.memory = [Memory(kw, integer=True, unbounded=True),
                       Memory(n3, integer=True, unbounded=True), Memory(pa3)]
        self.error = (a3 - theta) + TWO_PI * (n3 + _turn(a3 - pa3) + kw)

    @property
    def wraps(self) -> tuple[str, ...]:
        """The measured fields the error reads modulo 2 pi."""
        if not self.counter:
            return ()
        return tuple(s.name() for s in ca.symvar(self.heading))


def pd_track(T_hat, xi, dxi, kp, kd):
    """The PD tracking law T = T_hat - kp xi - kd dxi (stable for kp, kd > 0)."""
    return T_hat - kp * xi - kd * dxi


def atan2_inversion(num, den):
    """The input a in (-pi, pi] with tan(a) = num / den and cos(a) of the sign of den: a
    steering angle from a wanted yaw rate (a = atan2(L w, v)), finite where den = 0."""
    return ca.atan2(num, den)


def solve_affine(residual: ca.SX, unknowns: ca.SX, what: str = "control law") -> ca.SX:
    """The unknowns that zero a residual affine in them (one small linear solve, by AD)."""
    A = ca.jacobian(residual, unknowns)
    if ca.depends_on(A, unknowns):
        raise JetgenError(f"{what} is not affine in the commands")
    r0 = ca.substitute(residual, unknowns, ca.DM.zeros(unknowns.numel()))
    return -ca.solve(A, r0)
