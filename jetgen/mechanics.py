"""Lagrange equations of point masses on generalized coordinates, with holonomic constraints.

A mechanism is described by what the thesis's Theorem 5.1 starts from:

- point masses with their positions as expressions of the coordinates q
  (gravity acts along ``-e_vertical``), and inertias on coordinate
  expressions (a winch of equivalent mass m_i on a cable length L_i);
- generalized forces: a force F pulling on a coordinate expression c(q)
  contributes F * grad c to Q (a motor torque on its cable, a friction);
- holonomic constraints C(q) = 0 with multipliers lambda.

The equations are

    M(q) ddq + b(q, dq) = Q + J(q)^T lambda,        J = dC/dq,

with b the Coriolis, centrifugal and gravity terms.  The multipliers are
eliminated as the thesis does for lambda3 (5.17): differentiating C = 0
twice, J ddq + dJ dq = 0, gives

    (J M^-1 J^T) lambda = -dJ dq - J M^-1 (Q - b).

For simulation the constraint drift is held by Baumgarte stabilization,
which asks J ddq + dJ dq = -2 alpha dC - alpha^2 C instead; ``residual``
reports |C| and |dC| along a trajectory.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca

from .errors import JetgenError


@dataclass
class Mechanism:
    """Coordinates q with velocities dq; add masses, forces and constraints, then solve."""

    q: ca.SX
    dq: ca.SX
    g: ca.SX | float = 9.81
    vertical: int = -1  # index of the upward axis in the positions given to point_mass
    kinetic: ca.SX = field(default_factory=lambda: ca.SX(0))
    potential: ca.SX = field(default_factory=lambda: ca.SX(0))
    forces: ca.SX | None = None
    constraints: list[ca.SX] = field(default_factory=list)

    def __post_init__(self):
        if self.q.numel() != self.dq.numel():
            raise JetgenError("one velocity per generalized coordinate")
        if self.forces is None:
            self.forces = ca.SX.zeros(self.q.numel())

    @classmethod
    def with_coordinates(cls, names: Sequence[str], g=9.81, vertical: int = -1) -> Mechanism:
        q = ca.vertcat(*(ca.SX.sym(n) for n in names))
        dq = ca.vertcat(*(ca.SX.sym("d" + n) for n in names))
        return cls(q, dq, g, vertical)

    # -- description --------------------------------------------------------------------------
    def velocity(self, expr) -> ca.SX:
        """Time derivative of an expression of q."""
        return ca.jtimes(ca.SX(expr), self.q, self.dq)

    def point_mass(self, m, position) -> Mechanism:
        """A mass m at ``position(q)``: kinetic m |d position|^2 / 2, weight m g."""
        position = ca.SX(position)
        v = self.velocity(position)
        self.kinetic = self.kinetic + m * ca.dot(v, v) / 2
        self.potential = self.potential + m * self.g * position[self.vertical]
        return self

    def point_mass_on_links(self, m, links, base=(0, 0), up: int | None = None) -> Mechanism:
        """A mass m at ``base + sum_k l_k (cos th_k, sin th_k)`` in a vertical plane.

        ``links`` is a sequence of (l_k, th_k), th_k the direction of link k from the
        horizontal toward up; ``base`` (a moving cart, say), every l_k (a cable that winds)
        and every th_k are expressions of q.  ``base`` is a point of the plane in the axis
        order of the positions ``point_mass`` takes: its up axis is ``up``, by default the
        mechanism's ``vertical`` where that names one of two axes (0 or 1, or -1), else 1
        (a plane of a three-dimensional mechanism is then given as (horizontal, up)).
        It is the mass ``point_mass`` would add at that position, with the kinetic energy
        written as the identity cos^2 + sin^2 = 1 leaves it, which CasADi's expansion of
        |d position|^2 does not find: with
        e_k = (cos th_k, sin th_k) and r_k = l_k e_k,

            dr_j . dr_k = (dl_j dl_k + l_j l_k dth_j dth_k) cos(th_j - th_k)
                          + (dl_j l_k dth_k - l_j dth_j dl_k) sin(th_j - th_k),

        and |v|^2 = |d base|^2 + 2 d base . sum_k dr_k + sum_jk dr_j . dr_k.  A two-link arm's
        torques M(q) ddq + b(q, dq) from it take a third of the operations (and its fixed-point
        step on a Cortex-M0 0.36 of the instructions: examples/arm.py) that they take from
        ``point_mass``.
        """
        links = list(links)
        if len(links) == 0:
            raise JetgenError("a point mass on links needs at least one link (l, th)")
        for link in links:
            if not (isinstance(link, (tuple, list)) and len(link) == 2):
                raise JetgenError("each link of a point mass on links is a pair (l, th), "
                                  f"got {link!r}")  # fmt: skip
        up = self._plane_up(up)
        order = "(up, horizontal)" if up == 0 else "(horizontal, up)"
        base = ca.vertcat(*(ca.SX(c) for c in base)) if isinstance(base, (tuple, list)) \
            else ca.vec(ca.SX(base))  # fmt: skip
        if base.numel() != 2:
            raise JetgenError(f"the base of a planar linkage is {order}")
        base = ca.vertcat(base[1 - up], base[up])  # (horizontal, up) from here on
        # (l, th, dl, dth) of each link
        rods = [(ca.SX(length), ca.SX(angle), self.velocity(length), self.velocity(angle))
                for length, angle in links]  # fmt: skip
        d_base = self.velocity(base)
        d_links = ca.SX.zeros(2)
        v2 = ca.dot(d_base, d_base)
        for j, (lj, thj, dlj, dthj) in enumerate(rods):
            c, s = ca.cos(thj), ca.sin(thj)
            d_links += ca.vertcat(dlj * c - lj * dthj * s, dlj * s + lj * dthj * c)
            v2 += dlj**2 + (lj * dthj) ** 2
            for lk, thk, dlk, dthk in rods[j + 1:]:
                relative = thj - thk
                v2 += 2 * ((dlj * dlk + lj * lk * dthj * dthk) * ca.cos(relative)
                           + (dlj * lk * dthk - lj * dthj * dlk) * ca.sin(relative))  # fmt: skip
        v2 += 2 * ca.dot(d_base, d_links)
        height = base[1] + sum(length * ca.sin(angle) for length, angle, _, _ in rods)
        self.kinetic = self.kinetic + m * v2 / 2
        self.potential = self.potential + m * self.g * height
        return self

    def _plane_up(self, up) -> int:
        """The index (0 or 1) of the up axis in a linkage's base: ``up`` where given (0, 1,
        -2 or -1), else from ``vertical``: 0 for 0, 1 for 1 and -1 (the last of two axes,
        and a plane of three given as (horizontal, up)), 1 for an axis of three (2 or -3).
        vertical = -2 is the first of two axes but the second of three: it asks for up."""
        def whole(value) -> int | None:
            if isinstance(value, bool):
                return None
            try:
                return operator.index(value)  # int, numpy integers
            except TypeError:
                return None

        if up is not None:
            index = whole(up)
            if index is None or index not in (-2, -1, 0, 1):
                raise JetgenError("the up axis of a planar linkage is 0 or 1 (or -2, -1), "
                                  f"got up={up!r}")  # fmt: skip
            return index % 2
        vertical = whole(self.vertical)
        if vertical is None:
            raise JetgenError(f"a mechanism's vertical is the index of its up axis, got "
                              f"{self.vertical!r}")  # fmt: skip
        if vertical == -2:
            raise JetgenError("vertical = -2 is the up axis of a plane's base (0) or of three "
                              "axes (1): give point_mass_on_links up=0 or up=1")  # fmt: skip
        return 0 if vertical == 0 else 1

    def inertia(self, m, coordinate) -> Mechanism:
        """An equivalent mass m moving with ``coordinate(q)`` (a winch on its cable), no weight."""
        v = self.velocity(coordinate)
        self.kinetic = self.kinetic + m * v**2 / 2
        return self

    def pull(self, force, coordinate) -> Mechanism:
        """A force doing work ``force * d coordinate``: its generalized force is force * grad."""
        self.forces = self.forces + force * ca.gradient(ca.SX(coordinate), self.q)
        return self

    def constrain(self, constraint) -> Mechanism:
        self.constraints.append(ca.SX(constraint))
        return self

    # -- equations ------------------------------------------------------------------------------
    @property
    def C(self) -> ca.SX:
        return ca.vertcat(*self.constraints) if self.constraints else ca.SX(0, 1)

    @property
    def J(self) -> ca.SX:
        return ca.jacobian(self.C, self.q)

    @property
    def M(self) -> ca.SX:
        return ca.hessian(self.kinetic, self.dq)[0]

    @property
    def b(self) -> ca.SX:
        """d/dt dT/d(dq) - M ddq - dT/dq + dV/dq: everything of the Lagrange equations but M ddq."""
        p = ca.gradient(self.kinetic, self.dq)
        dp_dq = ca.jtimes(p, self.q, self.dq)
        return dp_dq - ca.gradient(self.kinetic, self.q) + ca.gradient(self.potential, self.q)

    def multipliers(self, forces=None, baumgarte: float = 0.0) -> ca.SX:
        """lambda from the twice differentiated constraints (with Baumgarte rate alpha)."""
        if not self.constraints:
            return ca.SX(0, 1)
        Q = self.forces if forces is None else ca.SX(forces)
        M, J = self.M, self.J
        Minv_J = ca.solve(M, J.T)
        Minv_f = ca.solve(M, Q - self.b)
        dC = ca.mtimes(J, self.dq)
        drift = ca.jtimes(dC, self.q, self.dq)  # dJ dq
        target = -drift
        if not (isinstance(baumgarte, (int, float)) and baumgarte == 0):
            target = target - 2 * baumgarte * dC - baumgarte**2 * self.C
        return ca.solve(ca.mtimes(J, Minv_J), target - ca.mtimes(J, Minv_f))

    def accelerations(self, forces=None, baumgarte: float = 0.0) -> ca.SX:
        """ddq with the multipliers eliminated."""
        Q = self.forces if forces is None else ca.SX(forces)
        total = Q - self.b
        if self.constraints:
            total = total + ca.mtimes(self.J.T, self.multipliers(Q, baumgarte))
        return ca.solve(self.M, total)

    def rhs(self, baumgarte: float = 0.0) -> ca.SX:
        """First-order form d(q, dq)/dt."""
        return ca.vertcat(self.dq, self.accelerations(baumgarte=baumgarte))

    def generalized_force(self, ddq, lam=None) -> ca.SX:
        """Inverse dynamics: the Q that produces ddq with multipliers lam."""
        Q = ca.mtimes(self.M, ca.SX(ddq)) + self.b
        if self.constraints:
            Q = Q - ca.mtimes(self.J.T, ca.SX(lam))
        return Q

    def residual(self, *params: ca.SX) -> ca.Function:
        """(q, dq, *params) -> (C, dC/dt): how far a state is from the constraint manifold."""
        return ca.Function("constraint_residual", [self.q, self.dq, *params],
                           [self.C, ca.mtimes(self.J, self.dq)])  # fmt: skip
