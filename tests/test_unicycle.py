"""Chapter 4: the mobile robot under JSC, its variants, and DFL as the baseline."""

import numpy as np
import pytest

from jetgen import systems
from jetgen.measures import arctangent_jumps, distance, mod2pi, position
from jetgen.sim import prepare

ROBOT = systems.get("unicycle")


def run(controller, scenario, duration=None, **overrides):
    return prepare(ROBOT, controller, scenario, overrides).simulate(duration)


def test_fig_4_4_without_disturbance_jsc_and_dfl_reach_the_origin():
    jsc = run("jsc", "table4.1")
    dfl = run("dfl", "table4.1")
    assert position(jsc)[-1] < 1e-8
    assert mod2pi(jsc.final("x3")) == pytest.approx(0.0, abs=1e-6)
    # DFL's gamma reset (Remark 4.2) leaves it near, not at, the origin: measured 0.36 mm.
    assert position(dfl)[-1] < 1e-3


def test_fig_4_5_under_delta_dfl_keeps_turning_while_jsc_holds_xi_at_delta_over_kp():
    jsc = run("jsc", "table4.1", 40.0, delta=1.0)
    dfl = run("dfl", "table4.1", 40.0, delta=1.0)
    # Both positions converge.
    assert position(jsc)[-1] < 1e-5 and position(dfl)[-1] < 5e-3
    # DFL: the heading grows without bound (measured about 0.8 rad/s over 20..40 s).
    i20 = np.searchsorted(dfl.t, 20.0)
    assert dfl.final("x3") - dfl["x3"][i20] > 8.0
    # JSC: xi = x3_bar - atan2(chi2, chi1) settles at delta / kp (Prop. 4.2) until the
    # robot first enters the exceptional set |chi| < eps (then the reference is held, and
    # each exit from a hold restarts the transient of xi).
    xi = jsc["x3"] + 2 * np.pi * jsc["kw"] - jsc["ptheta"]
    first_singular = jsc.t[(jsc.t > 1.0) & (jsc["status"] == 1)][0]
    assert first_singular > 6.0  # measured: 7.3 s, with |x| about 1e-6 m
    window = (jsc.t > 3.0) & (jsc.t < first_singular)
    assert window.sum() > 100
    assert np.max(np.abs(xi[window] - 0.1)) < 5e-3


def test_fig_4_5_is_scale_invariant_once_the_singular_threshold_is_out_of_the_way():
    """Fig. 4.5's JSC (delta = 1) is homogeneous in (x, chi): an independent integration
    (DOP853, rtol 1e-11, issue 16) keeps |x| shrinking to 7e-50 at 60 s and the heading
    turning at a mean 0.35 rad/s, the imaginary part of the rotated poles.  jetgen's loop
    does the same once eps, the |chi| below which the feedforward is dropped, is 1e-300:
    what stalls the default run near 1e-7 m (and lets its heading wander) is eps = 1e-6,
    not the integration."""
    traj = run("jsc", "table4.1", 40.0, delta=1.0, eps=1e-300)
    r = position(traj)
    i8 = np.searchsorted(traj.t, 8.0)
    assert r[-1] < 1e-30  # measured 8.2e-33 at 40 s (6.9e-50 at 60 s)
    assert np.all(np.diff(np.log(r[i8::100])) < 0)  # shrinking from each second to the next
    rate = (traj.final("x3") - traj["x3"][i8]) / (traj.t[-1] - traj.t[i8])
    assert 0.32 < abs(rate) < 0.40  # measured 0.362 rad/s over 8-40 s (0.346 over 8-60 s)
    default = run("jsc", "table4.1", 20.0, delta=1.0)
    assert position(default)[-1] > 1e-8  # eps = 1e-6: held near 1e-7 m


def test_prop_4_2_heading_needs_distinct_poles_double_poles_spiral():
    """With xi = delta/kp the manifold dynamics are x' = R(xi) chi: the double poles of
    Table 4.1 split into a complex pair (-1.93 +- 0.35j at xi = 0.1), the scheduled
    velocity spirals in and the heading follows it; well separated real poles stay real
    and the heading converges as Prop. 4.2 states."""
    spiral = run("jsc", "table4.1", 8.0, delta=1.0)
    turned = abs(spiral.final("x3") - spiral["x3"][np.searchsorted(spiral.t, 4.0)])
    assert turned > 0.5  # still turning at about Im(lambda) = 0.35 rad/s
    distinct = run("jsc", "table4.1", 20.0, delta=1.0, k1=-3.0, k2=-4.0, k3=-16.0, k4=-10.0)
    tail = distinct["x3"][distinct.t > 15.0]
    assert np.ptp(tail) < 1e-3  # measured 1.5e-6: the heading converges
    # ... to theta_final + delta/kp, where the rotated slow eigenvector tilts the final
    # approach direction (measured theta_final = -0.234 rad, not 0 as Prop. 4.2 says).
    theta_final = distinct.final("ptheta") - 2 * np.pi * distinct.final("kw")
    assert mod2pi(tail[-1] - theta_final) == pytest.approx(0.1, abs=1e-3)


def test_fig_4_6_jsc_direct_unwinds_the_heading_from_50_rad_to_zero():
    traj = run(None, "table4.2")
    assert traj.controller == "jsc-direct"
    assert traj.final("x3") == pytest.approx(0.0, abs=1e-6)  # 0, not 50 mod 2 pi
    assert position(traj)[-1] < 1e-6


def test_figs_4_7_4_8_arctangent_jumps_stall_at_kp_10_and_clear_at_kp_100():
    slow = run(None, "table4.3")
    fast = run(None, "table4.4")
    assert arctangent_jumps(slow) > 50 and position(slow)[-1] > 0.05  # measured: 71 jumps, 0.602 m
    assert arctangent_jumps(fast) < 10 and position(fast)[-1] < 1e-8  # measured: 3 jumps
    assert abs(mod2pi(fast.final("x3"))) == pytest.approx(np.pi, abs=1e-6)


def test_fig_4_9_table_4_5_ends_with_heading_pi():
    traj = run(None, "table4.5")
    assert position(traj)[-1] < 1e-8
    assert abs(mod2pi(traj.final("x3"))) == pytest.approx(np.pi, abs=1e-6)


def test_prop_4_1_random_starts_end_at_heading_0_or_pi():
    rng = np.random.default_rng(41)
    finals = []
    for _ in range(8):
        x1, x2 = rng.uniform(-10, 10, 2)
        traj = run("jsc", "table4.1", 20.0, x1_0=x1, x2_0=x2, x3_0=rng.uniform(-np.pi, np.pi))
        assert position(traj)[-1] < 1e-6
        finals.append(abs(mod2pi(traj.final("x3"))))
    for f in finals:
        assert min(f, abs(f - np.pi)) < 0.05
    assert any(f < 0.05 for f in finals) and any(abs(f - np.pi) < 0.05 for f in finals)


def test_figs_4_10_4_12_switching_ends_at_heading_zero_and_dwell_time_removes_chatter():
    # x1(0) = chi1(0) = 0 puts the start on the switching surface (Conjecture 4).
    zeno = run("jsc-switching", "table4.1", 20.0, x1_0=0.0, x2_0=-4.0, x3_0=1.0, T_beta=0.0)
    dwell = run("jsc-switching", "table4.1", 20.0, x1_0=0.0, x2_0=-4.0, x3_0=1.0, T_beta=0.5)
    assert zeno.final("switches") > 1000  # measured: 19999, a switch every logic period
    assert position(zeno)[-1] > 1.0  # stuck at 4.0 m
    assert dwell.final("switches") < 20  # measured: 8
    assert mod2pi(dwell.final("x3")) == pytest.approx(0.0, abs=1e-2)
    assert position(dwell)[-1] < 1e-5
    for start in [(-10.0, 10.0, 0.0), (5.0, 5.0, 1.0), (15.0, 10.0, 2.0)]:
        traj = run("jsc-switching", "table4.1", 20.0, x1_0=start[0], x2_0=start[1],
                   x3_0=start[2])  # fmt: skip
        assert mod2pi(traj.final("x3")) == pytest.approx(0.0, abs=1e-2)


def test_fig_4_13_both_track_the_circle_without_disturbance():
    for controller in ("jsc", "dfl"):
        err = distance(run(controller, "table4.6"))
        assert err[-500:].max() < 1e-3


def test_fig_4_14_under_delta_3_jsc_tracks_the_circle_closer_than_dfl():
    jsc = distance(run("jsc", "table4.6", delta=3.0))
    dfl = distance(run("dfl", "table4.6", delta=3.0))
    jsc_res, dfl_res = jsc[-500:].mean(), dfl[-500:].mean()
    assert jsc_res < dfl_res  # measured: 0.147 m against 0.225 m
    # The residual is set by kp, not by the scheduler (practical stability).
    stiffer = distance(run("jsc", "table4.6", delta=3.0, kp=100.0))[-500:].mean()
    assert stiffer < jsc_res / 5


def test_a_start_at_rest_on_the_exceptional_set_is_handled_without_nan():
    """chi1 = chi2 = 0 at start: u1 = 0, psi dropped and status set, never NaN."""
    for controller in ("jsc", "jsc-direct", "jsc-switching"):
        for psi in ("continuous", "difference", "reference"):
            traj = run(controller, "table4.1", 5.0, psi=psi)
            assert all(np.all(np.isfinite(traj[n])) for n in traj.names)
            assert traj["status"][0] == 1 and traj["u1"][0] == 0.0
            assert position(traj)[-1] < position(traj)[0] / 10
    # Exactly at the origin with zero jets: everything stays zero and finite.
    still = run("jsc", "table4.1", 1.0, x1_0=0.0, x2_0=0.0)
    assert np.all(still["u2"] == 0.0) and np.all(still["status"] == 1)


@pytest.mark.parametrize("psi", ["continuous", "difference", "reference"])
def test_section_4_6_2_discrete_controller_at_100_hz_converges(psi):
    traj = prepare(ROBOT, "jsc", "table4.1", {"psi": psi, "wrap": "yes"}).simulate(
        20.0, period=0.01
    )
    assert position(traj)[-1] < 1e-4


def test_the_guarded_feedforward_is_the_flat_map_u2_hat_by_ad():
    """psi (4.110), written with a never-zero denominator, equals u2_hat of phi_u by AD."""
    import casadi as ca

    from jetgen.controller import Scheduled

    c = ROBOT.build_controller("jsc")
    sj = Scheduled(ROBOT, c.scheduler)
    psi = c.u_law[1] + ROBOT.p.kp * 0  # u2 at zero heading error is psi (the law, unlimited)
    args = [ROBOT.x, c.ref, c.z, ROBOT.p.vector(ROBOT.p.names()), ROBOT.h]
    f = ca.Function("f", args, [sj.u_hat[1], psi])
    rng = np.random.default_rng(2)
    names = ROBOT.p.names()
    for _ in range(20):
        x, ref, z = rng.standard_normal(3), rng.standard_normal(6), rng.standard_normal(c.z.numel())
        z[c.state_names.index("started")] = 1.0
        z[c.state_names.index("kw")] = 0.0
        values = {q.name: q.default for q in ROBOT.param_table}
        pvec = np.array([values[n] for n in names])
        # zero heading error: x3 on the scheduled direction
        chi1, chi2 = z[0], z[1]
        x[2] = np.arctan2(chi2, chi1)
        # ... and no turn of the heading counted or pending: n3 = 0, pa3 = x3's last sample
        z[c.state_names.index("n3")] = 0.0
        z[c.state_names.index("pa3")] = x[2]
        hat, got = (float(v) for v in f(x, ref, z, pvec, 0.01))
        assert got == pytest.approx(hat, rel=1e-9, abs=1e-9)


def _after_the_sample(column):
    """A memory column as the step at each sample left it (the next row's value)."""
    return np.r_[column[1:], column[-1]]


@pytest.mark.parametrize("scenario", ["table4.6", "table4.9"])
def test_the_winding_counter_is_an_unwrapping_of_the_scheduled_direction(scenario):
    """An oracle written apart from blocks.HeadingError: numpy's unwrap of atan2 along the
    recorded scheduled velocity.  (4.24): theta - 2 pi k is the continuous direction, and
    the measured heading is its principal value plus 2 pi n3, on circles that wind several
    times in both senses of the counters."""
    traj = prepare(ROBOT, "jsc", scenario, {"plant": "kinematic"}).simulate(60.0, period=0.01)
    theta = np.arctan2(traj["chi2"], traj["chi1"])
    kw, n3 = _after_the_sample(traj["kw"]), _after_the_sample(traj["n3"])
    assert np.ptp(kw) >= 3  # the test means something only if theta wraps
    continuous = np.unwrap(theta)
    assert np.max(np.abs((theta - 2 * np.pi * kw) - continuous)) < 1e-9
    x3 = traj["x3"]
    a3 = np.remainder(x3 + np.pi, 2 * np.pi) - np.pi
    assert np.ptp(n3) >= 3
    assert np.max(np.abs(a3 + 2 * np.pi * n3 - x3)) < 1e-9
