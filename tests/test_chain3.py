"""Section 3.3.1: the triple integrator with a constant drift (Fig. 3.4)."""

import casadi as ca
import numpy as np
import pytest

from jetgen import systems
from jetgen.analysis import closed_loop_poles
from jetgen.controller import Scheduled
from jetgen.scheduler import Chain, JetScheduler, binomial_gains
from jetgen.sim import prepare

SYSTEM = systems.get("chain3")


def steady_error(controller, **overrides):
    run = prepare(SYSTEM, controller, "drift", overrides)
    traj = run.simulate(duration=60.0)
    tail = traj["y"][traj.t > 55.0]
    assert np.ptp(tail) < 1e-6, "not yet settled"
    return float(tail[-1]), closed_loop_poles(SYSTEM, run.controller, run.values)


def dominant(poles, n=3):
    return np.sort(poles.real)[-n:]


@pytest.mark.parametrize("controller", ["jsc", "jsc-p1"])
def test_raising_the_tracking_gain_lowers_the_error_without_moving_the_dominant_poles(controller):
    low, poles_low = steady_error(controller, q1=10.0, q2=10.0)
    high, poles_high = steady_error(controller, q1=100.0, q2=30.0)
    assert abs(high) < abs(low) / 5
    # Steady state of (3.9) / (3.10)-(3.11): chi = -c/q1 and y = 3 c / (k q1).
    assert low == pytest.approx(3.0 / 10.0, rel=1e-6)
    assert high == pytest.approx(3.0 / 100.0, rel=1e-6)
    # The three slowest poles are the scheduler's, at -k, for either tracking gain.
    assert dominant(poles_low) == pytest.approx([-1.0] * 3, abs=1e-4)
    assert dominant(poles_high) == pytest.approx([-1.0] * 3, abs=1e-4)


def test_state_feedback_reduces_the_error_only_by_moving_its_poles():
    err1, poles1 = steady_error("state-feedback", k=1.0)
    err2, poles2 = steady_error("state-feedback", k=2.0)
    assert err1 == pytest.approx(1.0, rel=1e-6)  # c / k^3
    assert err2 == pytest.approx(1.0 / 8.0, rel=1e-6)
    assert dominant(poles2) == pytest.approx([-2.0] * 3, abs=1e-4)
    # The tracking gains are not the state feedback's to use.
    err_q, _ = steady_error("state-feedback", k=1.0, q1=100.0)
    assert err_q == pytest.approx(err1)


def test_tracking_input_3_14_is_the_flat_feedforward_plus_feedback_on_x_hat():
    """v = q1(chi - dy) + q2(dchi - ddy) + ddchi equals u_hat - q (x - x_hat)."""
    p = SYSTEM.p
    sched = JetScheduler(SYSTEM.outputs, [Chain(2, 0, binomial_gains(p.k, 2))])
    sj = Scheduled(SYSTEM, sched)
    v = sched.tracking_input(sj.actual(), [[p.q1, p.q2]], sj.measured)
    x, xh = SYSTEM.x, sj.x_hat
    generic = sj.u_hat - p.q1 * (x[1] - xh[1]) - p.q2 * (x[2] - xh[2])
    args = [x, sched.state, sched.reference, p.vector(p.names())]
    f = ca.Function("d", args, [v - generic])
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert abs(float(f(*(rng.standard_normal(a.numel()) for a in args)))) < 1e-12
