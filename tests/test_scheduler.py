"""The jet scheduler (3.13) / (5.69) and its gains."""

import casadi as ca
import numpy as np
import pytest

from jetgen.errors import JetgenError
from jetgen.scheduler import (
    Chain,
    JetScheduler,
    binomial_gains,
    chain_poles,
    gains_from_poles,
)


@pytest.mark.parametrize("order", [0, 1, 3])
def test_binomial_gains_put_every_pole_at_minus_k(order):
    gains = binomial_gains(2.5, order)
    # s^(r+1) - k_r s^r - ... - k_0 must be (s + 2.5)^(r+1), coefficient by coefficient
    # (a multiple root itself is only computable to about eps^(1/multiplicity)).
    characteristic = np.concatenate(([1.0], -np.asarray(gains)[::-1]))
    assert characteristic == pytest.approx(np.poly([-2.5] * (order + 1)), rel=1e-14)
    assert np.allclose(chain_poles(gains), -2.5, atol=1e-3)


def test_section_5_6_5_filter_has_the_binomial_coefficients():
    k = 1.7
    assert binomial_gains(k, 3) == pytest.approx([-(k**4), -4 * k**3, -6 * k**2, -4 * k])


def test_gains_from_poles_round_trip():
    poles = [-1.0, -2.0 + 1.0j, -2.0 - 1.0j]
    gains = gains_from_poles(poles)
    assert sorted(chain_poles(gains), key=lambda z: (z.real, z.imag)) == pytest.approx(
        sorted(poles, key=lambda z: (z.real, z.imag))
    )
    with pytest.raises(JetgenError, match="conjugate"):
        gains_from_poles([-1.0 + 1.0j])


def test_a_scheduler_that_is_not_hurwitz_is_refused_with_its_poles():
    p = ca.SX.sym("k")
    sched = JetScheduler(["y"], [Chain(1, 0, [-(p**2), 2 * p])])  # (s - k)^2 for k > 0
    with pytest.raises(JetgenError, match=r"not Hurwitz: poles 1.5, 1.5"):
        sched.check_hurwitz(p, np.array([1.5]))
    sched_ok = JetScheduler(["y"], [Chain(1, 0, binomial_gains(p, 1))])
    sched_ok.check_hurwitz(p, np.array([1.5]))


def test_state_holds_r_minus_p_jets_per_chain():
    sched = JetScheduler(
        ["y1", "y2", "y3"],
        [Chain(3, 1, binomial_gains(1.0, 3)), Chain(1, 0, [-1.0, -2.0]), Chain(1, 1, [-1.0, -2.0])],
    )
    assert sched.state_names == ["chi1", "dchi1", "chi2"]
    assert sched.reference_orders == [4, 2, 2]


def test_tracking_form_keeps_a_reference_trajectory_exactly():
    """(5.69): on y = y_ref with chi = its jets, the scheduled top derivative is y_ref^(r+1)."""
    sched = JetScheduler(["y"], [Chain(3, 1, binomial_gains(2.0, 3))])
    t = 0.3
    ref = [np.sin(t), np.cos(t), -np.sin(t), -np.cos(t), np.sin(t)]  # y_ref = sin t
    measured = {(0, 0): ca.SX(ref[0]), (0, 1): ca.SX(ref[1])}
    top = sched.top(measured)[0]
    f = ca.Function("top", [sched.state, sched.reference], [top])
    assert float(f(ref[2:4], ref)) == pytest.approx(ref[4], abs=1e-14)
    # Off the reference the filter pulls back: a position error lowers the acceleration jet.
    measured_off = {(0, 0): ca.SX(ref[0] + 0.1), (0, 1): ca.SX(ref[1])}
    g = ca.Function("top", [sched.state, sched.reference], [sched.top(measured_off)[0]])
    assert float(g(ref[2:4], ref)) < ref[4]


def test_level_equal_to_order_is_dynamic_feedback_linearization():
    """Section 3.5: with p = r the chain has no state; chi is an algebraic feedback."""
    sched = JetScheduler(["y"], [Chain(1, 1, [-4.0, -4.0])])
    assert sched.state.numel() == 0
    y, dy = ca.SX.sym("y"), ca.SX.sym("dy")
    values = sched.scheduled_jet({(0, 0): y, (0, 1): dy})
    f = ca.Function("v", [y, dy, sched.reference], [values[(0, 2)]])
    assert float(f(1.0, 0.5, np.zeros(3))) == pytest.approx(-4.0 - 2.0)


def test_chain_arguments_are_checked():
    with pytest.raises(JetgenError, match="level p"):
        Chain(1, 2, [-1.0, -1.0])
    with pytest.raises(JetgenError, match="takes 2 gains"):
        Chain(1, 0, [-1.0])
