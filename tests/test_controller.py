"""Controller assembly: one Function, its discrete steps, and what it refuses."""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from jetgen import systems
from jetgen.controller import Controller
from jetgen.errors import JetgenError
from jetgen.sim import prepare

LINEAR2 = systems.get("linear2")
CHAIN3 = systems.get("chain3")


def test_the_controller_takes_only_the_parameters_it_uses():
    jsc = LINEAR2.build_controller("jsc")
    assert jsc.param_names == ["k", "kp", "u_max"]  # c perturbs the plant only; u_max: its limit
    assert LINEAR2.build_controller("state-feedback").param_names == ["k", "u_max"]


@pytest.mark.parametrize("h", [0.01, 0.2, 1.5])
def test_zoh_step_is_the_exact_discretization_of_the_scheduler(h):
    run = prepare(CHAIN3, "jsc", "drift", {"k": 2.0})
    c = run.controller
    step = c.step(h, "zoh", run.values)
    # The scheduler of chain3/jsc: d(chi, dchi) = A (chi, dchi) + B (y, ref...), A from k.
    k = 2.0
    A = np.array([[0.0, 1.0], [-3 * k**2, -3 * k]])
    b = np.array([0.0, -(k**3) * 0.4])  # y = 0.4, ref = 0
    E = expm(np.block([[A, np.eye(2)], [np.zeros((2, 4))]]) * h)
    z = np.array([0.3, -0.2])
    expected = E[:2, :2] @ z + E[:2, 2:] @ b
    x = np.array([0.4, 0.1, -0.3])
    _, z_next, _ = step.function(x, np.zeros(c.ref.numel()), z, c.parameter_vector(run.values))
    assert np.asarray(z_next).ravel() == pytest.approx(expected, rel=1e-12, abs=1e-14)


def test_sampled_loop_approaches_the_continuous_loop_as_h_shrinks():
    run = prepare(LINEAR2, "jsc", "nominal")
    ref = run.simulate(duration=3.0, period=None, dt_out=0.001)
    errors = []
    for h in (0.02, 0.01, 0.005):
        traj = run.simulate(duration=3.0, period=h)
        idx = np.searchsorted(ref.t, traj.t[-1] - 1e-12)
        errors.append(abs(traj.final("x1") - ref["x1"][idx]))
    # Euler on the scheduler plus the held input: first order in h.
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.15)


def test_zoh_is_closer_to_continuous_than_euler_at_the_same_period():
    run = prepare(CHAIN3, "jsc", "nominal")
    ref = run.simulate(duration=4.0, period=None, dt_out=0.001)
    euler = run.simulate(duration=4.0, period=0.02, discretization="euler")
    zoh = run.simulate(duration=4.0, period=0.02, discretization="zoh")
    idx = np.searchsorted(ref.t, 4.0 - 1e-12)
    assert abs(zoh.final("chi1") - ref["chi1"][idx]) < abs(euler.final("chi1") - ref["chi1"][idx])


def test_a_controller_reading_something_unmeasured_is_refused():
    stray = ca.SX.sym("mystery")
    with pytest.raises(JetgenError, match="mystery"):
        Controller(LINEAR2, "jsc", LINEAR2.x[0] + stray)


def test_bad_sampling_periods_and_discretizations_are_refused():
    c = LINEAR2.build_controller("jsc")
    with pytest.raises(JetgenError, match="positive"):
        c.step(0.0)
    with pytest.raises(JetgenError, match="valid: euler, zoh"):
        c.step(0.01, "tustin")


def test_plant_values_perturb_the_plant_and_not_the_controller():
    run = prepare(LINEAR2, "state-feedback", "nominal")
    nominal = run.simulate(duration=10.0)
    perturbed = run.simulate(duration=10.0, plant_values={"c": 3.5})
    assert abs(nominal.final("x1")) < 1e-2
    assert abs(perturbed.final("x1")) > 1.0


def test_a_disturbance_hook_acts_on_the_plant_in_both_loops():
    run = prepare(CHAIN3, "jsc", "nominal")
    push = lambda t, x: np.array([0.0, 0.0, 1.0])  # noqa: E731  the drift c = 1 by hand
    for period in (None, 0.01):
        traj = run.simulate(duration=60.0, period=period, disturbance=push)
        assert traj.final("y") == pytest.approx(0.3, rel=1e-2)


def test_the_output_stage_clamps_each_command_to_its_limit_and_a_non_finite_one_is_a_fault():
    """FlatSystem.limit on both sides of the limit, at it, and for commands that are not
    finite: those become NaN (the step's finiteness check then answers BAD_RESULT), never
    held at the limit; the flag is raised exactly where a finite command was beyond it.  The
    integer arithmetic's stage, without the finiteness test, clamps alike."""
    u = ca.SX.sym("u")
    m = LINEAR2.p["u_max"]
    out, flag = LINEAR2.limit(ca.vertcat(u))
    fun = ca.Function("stage", [u, m], [out, flag])
    integer, iflag = LINEAR2.limit(ca.vertcat(u), finite=False)
    ifun = ca.Function("stage_int", [u, m], [integer, iflag])
    cases = [(-7.0, -2.0, 1), (-2.0, -2.0, 0), (-1.5, -1.5, 0), (0.0, 0.0, 0), (1.5, 1.5, 0),
             (2.0, 2.0, 0), (7.0, 2.0, 1), (1e300, 2.0, 1)]
    for value, clamped, beyond in cases:
        for f in (fun, ifun):
            got, raised = (float(v) for v in f(value, 2.0))
            assert got == clamped and raised == beyond, (value, got, raised)
    for value in (math.inf, -math.inf, math.nan):  # (BAD_RESULT replaces the status word)
        assert math.isnan(float(fun(value, 2.0)[0])), value
