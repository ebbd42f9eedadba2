"""Section 3.6: the unstable linear system (3.54) under JSC and static state feedback."""

import numpy as np
import pytest

from jetgen import systems
from jetgen.analysis import (
    closed_loop_poles,
    largest_pole,
    largest_pole_sweep,
    stable_interval,
)
from jetgen.sim import prepare

SYSTEM = systems.get("linear2")


@pytest.mark.parametrize("k, kp", [(1.0, 5.0), (2.0, 7.0), (0.5, 3.0), (3.0, 1.0)])
def test_jsc_closed_loop_poles_are_minus_k_twice_and_two_minus_kp(k, kp):
    """(3.58), from the Jacobian of the assembled controller and plant."""
    run = prepare(SYSTEM, "jsc", "nominal", {"k": k, "kp": kp})
    poles = closed_loop_poles(SYSTEM, run.controller, run.values)
    expected = np.sort_complex(np.array([-k, -k, 2.0 - kp], dtype=complex))
    # The double pole at -k is computed to about sqrt(eps).
    assert np.sort_complex(poles) == pytest.approx(expected, abs=1e-6)


def test_state_feedback_places_both_poles_at_minus_k():
    """(3.59) with the sign of NOTES.md: u = -(3 + 2k + k^2, 2 + 2k) x."""
    run = prepare(SYSTEM, "state-feedback", "nominal", {"k": 1.5})
    assert closed_loop_poles(SYSTEM, run.controller, run.values) == pytest.approx(
        [-1.5, -1.5], abs=1e-6
    )


GRID = np.linspace(-5.0, 30.0, 3501)  # step 0.01


def _interval(name, **overrides):
    run = prepare(SYSTEM, name, "nominal", {"k": 1.0, **overrides})
    return stable_interval(GRID, largest_pole_sweep(SYSTEM, run.controller, "c", GRID, run.values))


def test_fig_3_8_state_feedback_is_stable_only_for_c_below_three():
    low, high = _interval("state-feedback")
    # Analytically: trace c - 3 < 0 and determinant c > 0, so 0 < c < 3.
    assert high == pytest.approx(2.99, abs=1e-9)
    assert low == pytest.approx(0.01, abs=1e-9)
    run = prepare(SYSTEM, "state-feedback", "nominal", {"k": 1.0})
    refine = largest_pole(SYSTEM, run.controller, run.values, "c")
    refined = stable_interval(GRID, largest_pole_sweep(SYSTEM, run.controller, "c", GRID,
                                                      run.values), refine)  # fmt: skip
    assert refined == pytest.approx((0.0, 3.0), abs=1e-6)


def test_fig_3_8_jsc_tolerates_a_wider_interval_growing_with_kp():
    sf = _interval("state-feedback")
    jsc5 = _interval("jsc", kp=5.0)
    jsc10 = _interval("jsc", kp=10.0)
    assert jsc5[0] < sf[0] and jsc5[1] > sf[1]
    assert jsc10[0] < jsc5[0] and jsc10[1] > jsc5[1]
    assert jsc10[1] > 8.0  # measured: stable for c in (-2.99, 8.55) at kp = 10


def test_jsc_converges_on_a_plant_the_state_feedback_cannot_hold():
    jsc = prepare(SYSTEM, "jsc", "perturbed").simulate()
    sf = prepare(SYSTEM, "state-feedback", "perturbed").simulate()
    assert np.hypot(jsc.final("x1"), jsc.final("x2")) < 1e-3
    assert np.hypot(sf.final("x1"), sf.final("x2")) > 10.0


def test_simulated_decay_matches_the_dominant_pole():
    """x1 decays like t e^{-k t} for the double pole: ratio over 2 s checks the rate."""
    run = prepare(SYSTEM, "jsc", "nominal", {"k": 1.0, "kp": 20.0})
    traj = run.simulate(duration=14.0)
    x = np.hypot(traj["x1"], traj["x2"])
    i8, i12 = np.searchsorted(traj.t, [8.0, 12.0])
    rate = np.log(x[i12] / x[i8]) / (traj.t[i12] - traj.t[i8])
    assert rate == pytest.approx(-1.0 + np.log(12 / 8) / 4, abs=0.02)
