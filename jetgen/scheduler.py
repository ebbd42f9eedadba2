"""The jet scheduler: a stable linear filter on the flat outputs (thesis (3.13), (5.69)).

Chain i of order r_i (y_i^(r_i+1) = v_i) is measured up to level p_i; the
derivatives y_i^(p_i+1), ..., y_i^(r_i) are replaced by the scheduled jets
chi_i, dchi_i, ..., chi_i^(r_i-p_i-1), the filter's state, and the top
derivative y_i^(r_i+1) by

    chi_i^(r_i-p_i) = sum_{j<=p_i}  k_ji (y_i^(j) - y_ref^(j))
                    + sum_{j>p_i}   k_ji (chi_i^(j-p_i-1) - y_ref^(j)) + y_ref^(r_i+1).

Gains follow the thesis's sign convention: the chain closes as
y^(r+1) = sum_j k_j y^(j), so its characteristic polynomial is
s^(r+1) - k_r s^r - ... - k_0 and a stable scheduler has negative k_j.
With p_i = r_i the chain has no state and the scheduler is the linear
feedback of dynamic feedback linearization (section 3.5).

An output that is an angle (a shaft, a heading) may be named in ``angles``: its error
y_i - y_ref is read modulo 2 pi (in [-pi, pi)), so that the filter takes the short way to
the reference and its step is 2 pi-periodic in y_i and in y_ref: a reference that winds
(a shaft turning for hours) is then a binary angle in fixed point, as a measured heading is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from math import comb

import casadi as ca
import numpy as np

from .errors import JetgenError
from .jets import derivative_name


def binomial_gains(k, order: int) -> list:
    """Gains k_0..k_order placing all order+1 poles of a chain at -k ((s + k)^(order+1)).

    Works for numbers and CasADi symbols alike; section 5.6.5 uses it with
    order 3: -k^4, -4k^3, -6k^2, -4k.
    """
    n = order + 1
    return [-comb(n, j) * k ** (n - j) for j in range(n)]


def gains_from_poles(poles: Sequence[complex]) -> list[float]:
    """Gains k_0..k_r whose chain has exactly the given poles (conjugate pairs together)."""
    coeffs = np.poly(np.asarray(poles, dtype=complex))  # s^n + a_{n-1} s^{n-1} + ... + a_0
    if np.max(np.abs(coeffs.imag)) > 1e-9 * max(1.0, np.max(np.abs(coeffs))):
        raise JetgenError("complex poles must come in conjugate pairs")
    a = coeffs.real[1:][::-1]  # a_0 .. a_{n-1}
    return [float(-c) for c in a]


def chain_poles(gains: Sequence[float]) -> np.ndarray:
    """Roots of s^(r+1) - k_r s^r - ... - k_0."""
    coeffs = np.concatenate(([1.0], -np.asarray(gains, dtype=float)[::-1]))
    if not np.all(np.isfinite(coeffs)):  # a parameter so large that a gain overflowed
        raise JetgenError(f"the scheduler's gains {', '.join(f'{g:g}' for g in gains)} are not "
                          "all finite: a parameter they are made of is too large")  # fmt: skip
    return np.roots(coeffs)


@dataclass(frozen=True)
class Chain:
    """One chain of the scheduler: order r, measured level p, gains k_0..k_r."""

    order: int
    level: int
    gains: Sequence

    def __post_init__(self):
        if not 0 <= self.level <= self.order:
            raise JetgenError(f"level p = {self.level} must lie in 0..r = {self.order}")
        if len(self.gains) != self.order + 1:
            raise JetgenError(
                f"a chain of order r = {self.order} takes {self.order + 1} gains k_0..k_r, "
                f"got {len(self.gains)}"
            )

    @property
    def size(self) -> int:
        """Number of scheduled jets held as filter state: r - p."""
        return self.order - self.level


class JetScheduler:
    """The filter (3.13) in tracking form (5.69) over m chains."""

    def __init__(self, outputs: Sequence[str], chains: Sequence[Chain], symbol: str = "chi",
                 angles: Sequence[str] = ()):  # fmt: skip
        if len(outputs) != len(chains):
            raise JetgenError("one scheduler chain per flat output")
        self.outputs = list(outputs)
        self.chains = list(chains)
        if isinstance(angles, str) or not all(isinstance(a, str) for a in angles):
            raise JetgenError(f"the scheduler's angles are a tuple of output names, got "
                              f"{angles!r}")  # fmt: skip
        stray = [a for a in angles if a not in self.outputs]
        if stray:
            raise JetgenError(f"the scheduler's angles {', '.join(map(repr, stray))} are no "
                              f"flat output; outputs: {', '.join(self.outputs)}")  # fmt: skip
        self.angles = tuple(angles)
        self.chi = [
            [ca.SX.sym(derivative_name(f"{symbol}{i + 1}", j)) for j in range(c.size)]
            for i, c in enumerate(self.chains)
        ]
        self.ref = [
            [ca.SX.sym(derivative_name(f"{name}_ref", j)) for j in range(c.order + 2)]
            for name, c in zip(self.outputs, self.chains, strict=True)
        ]

    # -- state and reference vectors ------------------------------------------------------
    @property
    def state(self) -> ca.SX:
        syms = [s for chain in self.chi for s in chain]
        return ca.vertcat(*syms) if syms else ca.SX(0, 1)

    @property
    def state_names(self) -> list[str]:
        return [s.name() for chain in self.chi for s in chain]

    @property
    def reference(self) -> ca.SX:
        return ca.vertcat(*(s for chain in self.ref for s in chain))

    @property
    def reference_orders(self) -> list[int]:
        """Highest reference derivative needed per output: r_i + 1."""
        return [c.order + 1 for c in self.chains]

    # -- the filter --------------------------------------------------------------------------
    def top(self, measured: Mapping[tuple[int, int], ca.SX]) -> list[ca.SX]:
        """chi_i^(r_i-p_i) of (5.69) given the measured jets y_i^(j), j <= p_i."""
        from .blocks import wrap_angle

        tops = []
        for i, c in enumerate(self.chains):
            ref = self.ref[i]
            total = ref[c.order + 1]
            for j in range(c.order + 1):
                current = measured[(i, j)] if j <= c.level else self.chi[i][j - c.level - 1]
                error = current - ref[j]
                if j == 0 and self.outputs[i] in self.angles:
                    error = wrap_angle(error)
                total = total + c.gains[j] * error
            tops.append(total)
        return tops

    @property
    def angle_references(self) -> list[str]:
        """The references y_ref of the angle outputs: the filter reads them modulo 2 pi."""
        return [self.ref[i][0].name() for i, name in enumerate(self.outputs)
                if name in self.angles]  # fmt: skip

    def rates(self, measured: Mapping[tuple[int, int], ca.SX]) -> ca.SX:
        """Time derivative of the filter state."""
        tops = self.top(measured)
        rates = []
        for i, c in enumerate(self.chains):
            rates += self.chi[i][1:] + ([tops[i]] if c.size else [])
        return ca.vertcat(*rates) if rates else ca.SX(0, 1)

    def scheduled_jet(
        self, measured: Mapping[tuple[int, int], ca.SX]
    ) -> dict[tuple[int, int], ca.SX]:
        """The jet the flat maps are evaluated on: measured below p, scheduled above."""
        tops = self.top(measured)
        values: dict[tuple[int, int], ca.SX] = {}
        for i, c in enumerate(self.chains):
            for j in range(c.level + 1):
                values[(i, j)] = measured[(i, j)]
            for j in range(c.size):
                values[(i, c.level + 1 + j)] = self.chi[i][j]
            values[(i, c.order + 1)] = tops[i]
        return values

    def tracking_input(
        self,
        actual: Mapping[tuple[int, int], ca.SX],
        q: Sequence[Sequence],
        measured: Mapping[tuple[int, int], ca.SX] | None = None,
    ) -> ca.SX:
        """v_i of (3.14): q gains pull y_i^(p_i+1..r_i) onto the scheduled jets.

        ``actual`` holds y_i^(j) for j = 0..r_i (all as functions of the state),
        ``q[i]`` the gains q_(p_i+1)i .. q_(r_i)i.  The thesis writes the
        differences as chi - y, so positive q stabilize the tracking error.
        """
        measured = actual if measured is None else measured
        tops = self.top(measured)
        v = []
        for i, c in enumerate(self.chains):
            if len(q[i]) != c.size:
                raise JetgenError(f"chain {i + 1} takes {c.size} tracking gains, got {len(q[i])}")
            total = tops[i]
            for j in range(c.size):
                total = total + q[i][j] * (self.chi[i][j] - actual[(i, c.level + 1 + j)])
            v.append(total)
        return ca.vertcat(*v)

    # -- stability of the filter -------------------------------------------------------------
    def gain_function(self, params: ca.SX) -> ca.Function:
        gains = ca.vertcat(*(ca.SX(k) for c in self.chains for k in c.gains))
        return ca.Function("scheduler_gains", [params], [gains])

    def poles(self, params: ca.SX, values: np.ndarray) -> list[np.ndarray]:
        """Poles of each chain at the numeric parameter values."""
        flat = np.asarray(self.gain_function(params)(values)).ravel()
        result, start = [], 0
        for c in self.chains:
            result.append(chain_poles(flat[start : start + c.order + 1]))
            start += c.order + 1
        return result

    def check_hurwitz(self, params: ca.SX, values: np.ndarray) -> None:
        """Refuse a scheduler whose polynomial has a pole with non-negative real part."""
        for i, poles in enumerate(self.poles(params, values)):
            if np.any(poles.real >= 0):
                listed = ", ".join(_format_pole(z) for z in poles)
                raise JetgenError(
                    f"scheduler chain {i + 1} ({self.outputs[i]}) is not Hurwitz: poles {listed}"
                )


def _format_pole(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"
