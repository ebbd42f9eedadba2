"""Jets of a flat output and total time derivatives along them.

A jet of a flat output y = (y_1, ..., y_m) is the collection of its time
derivatives y_i^(j), j = 0..N_i.  Along a trajectory every coordinate of the
jet is the time derivative of the one below it, so the total time derivative
of any expression e(y, dy, ..., y^(N)) is the directional derivative

    de/dt = sum_ij  de/dy_i^(j) * y_i^(j+1),

which is one forward-mode product: ``casadi.jtimes(e, lower, shifted)``.

Jet-scheduling control (thesis section 3.3.4) evaluates the flat maps on a
jet in which the unmeasured derivatives y_i^(p_i+1), y_i^(p_i+2), ... are
replaced by the scheduled jets chi_i, dchi_i, ...; ``Jet.substitute`` does that
replacement once the expression has been differentiated on the full jet.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca

from .errors import JetgenError


def derivative_name(name: str, order: int) -> str:
    """Name of the ``order``-th time derivative: y1, dy1, ddy1, dddy1, d4y1, ..."""
    if order < 0:
        raise ValueError("derivative order must be non-negative")
    if order <= 3:
        return "d" * order + name
    return f"d{order}{name}"


class Jet:
    """The jet (y_i, dy_i, ..., y_i^(N_i)), i = 1..m, of a flat output.

    ``jet[i, j]`` is the symbol of y_i^(j) (chain index i from 0).
    ``orders`` gives N_i, the highest derivative held for each component.
    """

    def __init__(self, names: Sequence[str], orders: int | Sequence[int]):
        names = list(names)
        if isinstance(orders, int):
            orders = [orders] * len(names)
        orders = list(orders)
        if len(orders) != len(names):
            raise ValueError("one order per flat output component")
        if any(n < 1 for n in orders):
            raise ValueError("a jet holds at least the first derivative")
        self.names = names
        self.orders = orders
        self._sym = [
            [ca.SX.sym(derivative_name(name, j)) for j in range(n + 1)]
            for name, n in zip(names, orders, strict=True)
        ]

    @property
    def m(self) -> int:
        """Dimension of the flat output."""
        return len(self.names)

    def __getitem__(self, index: tuple[int, int]) -> ca.SX:
        i, j = index
        if not 0 <= j <= self.orders[i]:
            raise JetgenError(
                f"jet of {self.names[i]} holds derivatives 0..{self.orders[i]}, not {j}"
            )
        return self._sym[i][j]

    def level(self, j: int) -> ca.SX:
        """The column (y_1^(j), ..., y_m^(j))."""
        return ca.vertcat(*(self[i, j] for i in range(self.m)))

    def symbols(self) -> list[ca.SX]:
        """Every symbol of the jet, chain by chain, in increasing order."""
        return [s for chain in self._sym for s in chain]

    @property
    def vector(self) -> ca.SX:
        return ca.vertcat(*self.symbols())

    def _top(self) -> ca.SX:
        return ca.vertcat(*(chain[-1] for chain in self._sym))

    def d(self, expr: ca.SX, times: int = 1) -> ca.SX:
        """Total time derivative of ``expr`` along the jet, ``times`` times.

        Refuses an expression that depends on the highest derivative held,
        since its derivative would need one more level than the jet has.
        """
        expr = ca.SX(expr)
        lower = ca.vertcat(*(s for chain in self._sym for s in chain[:-1]))
        upper = ca.vertcat(*(s for chain in self._sym for s in chain[1:]))
        top = self._top()
        for _ in range(times):
            if ca.depends_on(expr, top):
                raise JetgenError(
                    "expression depends on the highest derivative of the jet "
                    f"(orders {self.orders}); build the jet one order higher"
                )
            expr = ca.jtimes(expr, lower, upper)
        return expr

    def order_of(self, expr: ca.SX) -> list[int]:
        """Highest derivative of each component that ``expr`` depends on (-1: none)."""
        expr = ca.SX(expr)
        result = []
        for chain in self._sym:
            deps = [j for j, s in enumerate(chain) if ca.depends_on(expr, s)]
            result.append(max(deps) if deps else -1)
        return result

    def substitute(self, expr: ca.SX, values: Mapping[tuple[int, int], ca.SX]) -> ca.SX:
        """Replace jet coordinates y_i^(j) by ``values[(i, j)]`` in ``expr``."""
        keys = list(values)
        if not keys:
            return ca.SX(expr)
        old = ca.vertcat(*(self[i, j] for i, j in keys))
        new = ca.vertcat(*(ca.SX(values[k]) for k in keys))
        return ca.substitute(ca.SX(expr), old, new)
