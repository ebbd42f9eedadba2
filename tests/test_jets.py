"""The jet algebra: total derivatives along a jet, by forward-mode AD."""

import casadi as ca
import numpy as np
import pytest

from jetgen.errors import JetgenError
from jetgen.jets import Jet, derivative_name


def evaluate(expr, jet, values):
    return float(ca.Function("f", [jet.vector], [expr])(values))


def test_names_follow_the_d_prefix_convention():
    assert [derivative_name("x1", j) for j in range(5)] == ["x1", "dx1", "ddx1", "dddx1", "d4x1"]


def test_total_derivative_is_the_chain_rule_along_the_jet():
    jet = Jet(["y1", "y2"], 3)
    y1, dy1, ddy1 = jet[0, 0], jet[0, 1], jet[0, 2]
    y2, dy2 = jet[1, 0], jet[1, 1]
    expr = ca.atan2(dy2, dy1) + y1 * y2**2
    expected = (dy1 * jet[1, 2] - dy2 * ddy1) / (dy1**2 + dy2**2) + dy1 * y2**2 + 2 * y1 * y2 * dy2
    rng = np.random.default_rng(1)
    for _ in range(10):
        point = rng.standard_normal(jet.vector.numel())
        assert evaluate(jet.d(expr), jet, point) == pytest.approx(
            evaluate(expected, jet, point), rel=1e-12, abs=1e-12
        )


def test_repeated_derivative_of_a_polynomial_shifts_the_jet():
    jet = Jet(["y"], 4)
    y = jet[0, 0]
    # d^2/dt^2 (y^3) = 6 y dy^2 + 3 y^2 ddy
    second = jet.d(y**3, times=2)
    expected = 6 * y * jet[0, 1] ** 2 + 3 * y**2 * jet[0, 2]
    point = np.array([0.7, -1.3, 0.4, 2.0, 5.0])
    assert evaluate(second, jet, point) == pytest.approx(evaluate(expected, jet, point))


def test_a_derivative_beyond_the_jet_is_refused():
    jet = Jet(["y"], 2)
    with pytest.raises(JetgenError, match="one order higher"):
        jet.d(jet[0, 2])


def test_substitution_replaces_unmeasured_derivatives_by_scheduled_jets():
    jet = Jet(["y"], 3)
    chi, dchi = ca.SX.sym("chi"), ca.SX.sym("dchi")
    expr = jet[0, 0] + jet[0, 1] * jet[0, 2]
    scheduled = jet.substitute(expr, {(0, 1): chi, (0, 2): dchi})
    assert not ca.depends_on(scheduled, ca.vertcat(jet[0, 1], jet[0, 2]))
    assert ca.depends_on(scheduled, ca.vertcat(chi, dchi))


def test_order_of_reports_the_highest_derivative_used():
    jet = Jet(["a", "b"], 3)
    assert jet.order_of(jet[0, 2] + jet[1, 0]) == [2, 0]
    assert jet.order_of(ca.SX(1.0)) == [-1, -1]
