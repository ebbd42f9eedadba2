"""Chapter 5: the overhead crane under JSC and DFL, T2 variants, singularities.

Errors are distances of the load from its reference, |e| = |(x1, x2) - y_ref|,
taken from the sampled loop (h = 10 ms) on the independent swing-angle plant.
"""

import casadi as ca
import numpy as np
import pytest

from jetgen import systems
from jetgen.sim import prepare

CRANE = systems.get("overhead-crane")
W = 0.2 * np.pi


def _run(controller, scenario, **overrides):
    run = prepare(CRANE, controller, scenario, overrides)
    return run.simulate(period=0.01)


def _errors(traj, scenario):
    if scenario == "table5.2":
        e1 = traj["x1"] - (2.0 + np.cos(W * traj.t))
        e2 = traj["x2"] - (-3.0 + np.sin(W * traj.t))
    else:
        e1, e2 = traj["x1"] - 1.0, traj["x2"] + 3.0
    return e1, e2, np.hypot(e1, e2)


def test_the_model_derived_from_masses_is_5_12_to_5_15():
    """lambda3 from (5.13), then (5.12), (5.14), (5.15) hold at random states and inputs."""
    p = CRANE.p
    f = ca.Function("f", [CRANE.x, CRANE.u, p.vector(p.names())], [CRANE.f])
    values = CRANE.nominal_values()
    pv = CRANE.values_vector(values)
    ell, m, m01, m2, g = (values[n] for n in ("l", "m", "m01", "m2", "g"))
    rng = np.random.default_rng(0)
    for _ in range(10):
        x1, x2, L1 = rng.uniform(0, 4), rng.uniform(-6, -1), rng.uniform(-1, 2)
        v = rng.normal(size=3)
        L2 = ell - L1 + np.hypot(x1 - ell + L1, x2)
        rope = L1 + L2 - ell  # (5.16) and its rate fix L2 and dL2
        dL2 = ((x1 - ell + L1) * (v[0] + v[2]) + x2 * v[1]) / rope - v[2]
        T = rng.normal(size=2) * 20
        a = np.asarray(f([x1, x2, L1, L2, *v, dL2], T, pv)).ravel()[4:]
        lam = m * (a[1] + g) / x2
        assert m * a[0] == pytest.approx(lam * (x1 - ell + L1), abs=1e-9)
        assert m01 * a[2] == pytest.approx(lam * (x1 - L2) + T[0], abs=1e-9)
        assert m2 * a[3] == pytest.approx(lam * (ell - L1 - L2) + T[1], abs=1e-9)


def test_the_swing_plant_and_the_constrained_model_agree_and_the_constraint_holds():
    """Two formulations, one physics: trolley-rope-angle vs (5.70)-(5.73) with Baumgarte."""
    swing = _run("jsc", "table5.1", delta=1.5)
    run = prepare(CRANE, "jsc", "table5.1", {"delta": 1.5, "plant": "model"})
    model = run.simulate(period=0.01)
    for n in ("x1", "x2", "L1", "L2"):
        assert np.max(np.abs(swing[n] - model[n])) < 1e-6
    assert np.max(run.plant.constraint_residual(model, run.values)) < 1e-9


def test_fig_5_5_without_friction_jsc_and_dfl_stabilize_the_load_at_1_minus_3():
    for controller in ("jsc", "dfl"):
        _, _, e = _errors(_run(controller, "table5.1"), "table5.1")
        assert e[0] == pytest.approx(np.hypot(3, 2))
        assert np.max(e[1000:]) < 0.01  # within 1 cm from 10 s on
        assert e[-1] < 1e-6


def test_fig_5_6_with_coulomb_friction_both_keep_an_error_dfl_three_times_jsc_along_the_rail():
    """delta = 1.5 N.  Along the rail (x1) DFL's error is 4.4x JSC's at 10 s: the thesis's
    'about 3x'.  In distance the PD law (5.138) adds a vertical error as large as DFL's:
    the trolley's error xi enters L2 - L2_hat one to one.  With t2 = ff it does not."""
    at10 = {}
    for name, controller, extra in [("dfl", "dfl", {}), ("pd", "jsc", {}),
                                    ("ff", "jsc", {"t2": "ff"})]:  # fmt: skip
        e1, e2, e = _errors(_run(controller, "table5.1", delta=1.5, **extra), "table5.1")
        at10[name] = (abs(e1[1000]), e[1000])
    assert all(err > 0.02 for _, err in at10.values())  # a residual error for every law
    assert at10["dfl"][0] > 3.0 * at10["pd"][0]  # measured 0.2015 / 0.0462 = 4.4
    assert at10["pd"][1] == pytest.approx(at10["dfl"][1], rel=0.1)  # 0.431 vs 0.427 m
    assert at10["ff"][1] < at10["dfl"][1] / 5  # 0.069 m


def test_figs_5_7_to_5_9_on_the_circle_with_friction_jsc_tracks_closer_than_dfl():
    residual = {}
    for name, controller, extra in [("dfl", "dfl", {}), ("pd", "jsc", {}),
                                    ("ff", "jsc", {"t2": "ff"})]:  # fmt: skip
        _, _, e = _errors(_run(controller, "table5.2", delta=1.5, **extra), "table5.2")
        residual[name] = float(np.mean(e[-500:]))  # the last 5 s
    assert residual["pd"] < residual["dfl"]  # 0.304 vs 0.314 m: a small margin
    assert residual["ff"] < residual["dfl"] / 5  # 0.045 m


def test_without_friction_the_circle_is_tracked_to_a_few_millimetres():
    for controller in ("jsc", "dfl"):
        _, _, e = _errors(_run(controller, "table5.2"), "table5.2")
        assert np.max(e[-1000:]) < 5e-3


@pytest.mark.parametrize("t2", ["pd", "ff", "ratio", "exact", "approx"])
@pytest.mark.parametrize("scenario", ["table5.1", "table5.2", "table5.3"])
def test_every_t2_law_converges_on_tables_5_1_to_5_3_without_friction(t2, scenario):
    """Figs 5.11-5.12 claim that (5.137) diverges on Table 5.3.  It does not reproduce:
    on this plant every law converges, also with m2 up to 300 and dchi2(0) = -9 (see
    the closing note); the thesis's L2(0) = 10.39 is off the constraint for L1(0) = -0.53
    (it gives 10.76), so its start may not have been a crane state."""
    _, _, e = _errors(_run("jsc", scenario, t2=t2), scenario)
    assert np.all(np.isfinite(e))
    assert np.max(e[-500:]) < (5e-3 if scenario == "table5.2" else 1e-6)


def test_table_5_3_approx_law_converges_even_with_a_heavier_winch():
    _, _, e = _errors(_run("jsc", "table5.3", t2="approx", m2=100.0), "table5.3")
    assert e[-1] < 1e-6


def test_near_the_rail_the_controller_flags_the_state_and_stays_finite():
    """x2 -> 0 (5.5.1): the flat maps use x2 = -x2_min; status LOAD_HIGH, finite forces."""
    run = prepare(CRANE, "jsc", "table5.1", {"x2_0": -0.02, "dx2_0": 0.0})
    traj = run.simulate(period=0.01, duration=0.5)
    assert int(traj["status"][0]) & 1
    assert np.all(np.isfinite(traj["T1"])) and np.all(np.isfinite(traj["T2"]))


def test_a_planned_free_fall_is_floored_smoothly_and_flagged():
    """chi2 + g -> 0 (5.5.1): a start with dchi2 = -30 m/s^3 plans free fall within 0.3 s."""
    ctrl = CRANE.build_controller("jsc")
    step = ctrl.step(0.01)
    values = prepare(CRANE, "jsc", "table5.1").values
    x = [4.0, -5.0, -0.24, 10.39, 0.0, 0.0, 0.0, 0.0]
    for chi2 in (-9.81, -20.0, -9.0):
        z = [0.0, 0.0, chi2, 0.0]  # chi1, dchi1, chi2, dchi2
        u, _, status = step.function(x, np.zeros(10), z, ctrl.parameter_vector(values))
        assert np.all(np.isfinite(np.asarray(u)))
        assert int(status) & 2
    z = [0.0, 0.0, -1.0, 0.0]
    _, _, status = step.function(x, np.zeros(10), z, ctrl.parameter_vector(values))
    assert not int(status) & 2


def test_the_smooth_floor_is_the_identity_above_its_width_and_twice_differentiable():
    from jetgen.systems.overhead_crane import smooth_floor

    z = ca.SX.sym("z")
    s = smooth_floor(z, 1.0)
    ds, dds = ca.jacobian(s, z), ca.jacobian(ca.jacobian(s, z), z)
    f = ca.Function("f", [z], [s, ds, dds])
    for at, want in [(-1.0, (0, 0, 0)), (1.0, (1, 1, 0)), (3.0, (3, 1, 0)), (-5.0, (0, 0, 0))]:
        for side in (-1e-9, 1e-9):
            assert np.asarray(f(at + side)).ravel() == pytest.approx(want, abs=1e-6)
    grid = np.linspace(-2, 2, 401)
    values = np.array([float(f(g)[0]) for g in grid])
    assert np.all(values >= 0) and np.all(np.diff(values) >= 0)
