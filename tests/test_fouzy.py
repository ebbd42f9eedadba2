"""Section 4.6: the discrete controller at 100 Hz on a realistic Fouzy III plant."""

import math

import numpy as np
import pytest

from jetgen import systems
from jetgen.measures import distance
from jetgen.sim import prepare
from jetgen.systems import fouzy

ROBOT = systems.get("unicycle")


def run(scenario, duration=None, controller=None, **overrides):
    return prepare(ROBOT, controller, scenario, overrides).simulate(duration)


def test_the_velocity_loop_is_stable_and_much_faster_than_the_scheduler():
    q = {p.name: p.default for p in fouzy.PARAMS}
    A2, B2 = fouzy.velocity_model(q)
    A = np.block([[A2, np.zeros((2, 2))], [np.eye(2), np.zeros((2, 2))]])
    B = np.vstack([B2, np.zeros((2, 2))])
    poles = np.linalg.eigvals(A - B @ fouzy.lqr_gain(q))
    assert np.all(poles.real < -5.0)  # measured: -5.5 ... -22 rad/s; Table 4.7's dominant: -0.25


def test_table_4_7_fouzy_converges_to_the_origin_at_the_dominant_rate():
    traj = run("table4.7")
    assert traj.mode.startswith("sampled h=0.01")
    pos = np.hypot(traj["x1"], traj["x2"])
    assert pos[-1] < 0.02  # measured 1.1 cm at 20 s from 2.2 m, dominant pole -0.25
    rate = math.log(pos[2000] / pos[1000]) / 10.0
    assert rate == pytest.approx(-0.25, abs=0.03)
    # The law asks more than the bounds: the controller's output stage holds its commands at
    # them (status LIMITED), and the robot respects them (within the LQR's overshoot).
    assert np.abs(traj["u1"]).max() == pytest.approx(traj.values["v_max"], abs=1e-12)
    limited = (traj["status"].astype(int) & 0x2000) != 0
    assert np.any(limited) and np.all(np.abs(traj["u1"][limited]) <= traj.values["v_max"])
    assert np.abs(traj["v"]).max() < 1.1 * traj.values["v_max"]


def test_table_4_8_switching_on_fouzy_ends_at_heading_zero():
    traj = run("table4.8")
    assert traj.controller == "jsc-switching"
    assert np.hypot(traj.final("x1"), traj.final("x2")) < 0.01
    assert math.remainder(traj.final("x3"), 2 * math.pi) == pytest.approx(0.0, abs=0.05)


def test_odometry_from_quantized_encoders_stays_close_to_the_true_pose():
    traj = run("table4.7")
    drift = np.hypot(traj["x1"] - traj["x1_odo"], traj["x2"] - traj["x2_odo"])
    assert drift.max() < 1e-4  # measured 2.8e-5 m
    assert np.any(drift > 0)  # quantized: not the true pose


def test_table_4_9_circle_tracking_residual_on_fouzy():
    """The real robot reached about 3 mm; the simulated plant without slip reaches less."""
    quiet = distance(run("table4.9"))
    noisy_traj = run("table4.9", noise_pos=1e-3, noise_head=2e-3)
    noisy = distance(noisy_traj)
    late = noisy_traj.t > 30.0
    assert quiet[late].mean() < 1e-4  # measured 2.5e-5 m
    assert quiet[late].mean() < noisy[late].mean() < 3e-3  # measured 1.0e-4 m with noise
    assert noisy[late].max() < 1e-3


def test_the_turret_torque_is_rejected_by_the_velocity_loop():
    """The integrators of the LQR loop take up the torque: at steady state on the circle
    they hold, on top of the calm run's voltages, +-tau r_w R_m / (b_w N_g K_t) on the
    wheels (the motor torque difference that balances tau), and the residual stays small."""
    tau = 0.5
    calm_traj, turret_traj = run("table4.9"), run("table4.9", tau_turret=tau)
    calm, turret = distance(calm_traj), distance(turret_traj)
    assert turret[-1000:].mean() < 1e-4
    assert calm[-1000:].mean() < 1e-4
    q = turret_traj.values
    K = fouzy.lqr_gain({p.name: p.default for p in fouzy.PARAMS})
    held = [-K[:, 2:] @ np.array([t["iv"][-1], t["iw"][-1]]) for t in (calm_traj, turret_traj)]
    extra = held[1] - held[0]
    want = tau * q["r_w"] * q["R_m"] / (q["b_w"] * q["N_g"] * q["Kt"])
    assert extra == pytest.approx([-want, want], rel=0.02)
    # and the torque is felt before it is rejected
    assert np.max(np.abs(turret[:500] - calm[:500])) > 10 * calm[-1000:].mean()


def test_noise_is_reproducible_by_seed_and_reaches_the_controller():
    def noisy(seed, **values):
        return prepare(ROBOT, None, "table4.7", values).simulate(2.0, seed=seed)

    a, b = noisy(0, noise_pos=1e-3), noisy(0, noise_pos=1e-3)
    assert np.array_equal(a["u2"], b["u2"])
    other, calm = noisy(1, noise_pos=1e-3), noisy(0)
    assert np.max(np.abs(a["u2"] - calm["u2"])) > 1e-3  # measured 0.058 rad/s
    assert np.max(np.abs(a["u2"] - other["u2"])) > 1e-3


def test_the_realistic_plant_needs_a_sampled_loop():
    from jetgen.errors import JetgenError

    with pytest.raises(JetgenError, match="give a period"):
        prepare(ROBOT, "jsc", "table4.7").simulate(1.0, period=None)
