"""A realistic plant for the robot Fouzy III (thesis section 4.6.1), independent of the model.

The kinematic controller of chapter 4 commands (u1, u2) = (v, w); the real
robot has mass and inertia, so a low-level loop makes it look kinematic:

- two DC motors with gears drive the wheels; armature inductance neglected,
  so the wheel torque is N Kt (V - N Ke omega_wheel) / R, voltage limited
  to +-V_max;
- rigid-body dynamics of the platform in forward speed v and yaw rate w, with
  the reflected rotor inertia of both wheels and viscous friction; no slip;
- a continuous LQR with integral action on (v - v_ref, w - w_ref) designed with
  scipy on the nominal parameters (the low-level microcontroller runs much
  faster than the 100 Hz loop); the commands are bounded to v_max, w_max;
- wheel encoders, quantized to ``counts`` per wheel turn; odometry integrated
  at every control sample from the count increments (midpoint rule), which is
  what the controller measures, optionally with Gaussian noise;
- the turret's viscous friction as a constant yaw torque ``tau_turret``.

Parameter values are assumptions consistent with the thesis (15 kg, 0.3 m by
0.3 m, two 23 W motors): a 24 V motor of the 20-25 W class (Kt = Ke =
23.5 mNm/A, R = 2.3 ohm, rotor 1.1e-5 kg m^2), gear and belt 19:1, wheels of
5 cm radius 0.3 m apart, 500-line encoders (x4) on the motor shafts.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..params import Param
from ..plant import Plant

PARAMS = (
    Param("m", 15.0, "Fouzy: mass", "kg", valid="> 0"),
    Param("Iz", 0.3, "Fouzy: yaw inertia about the wheel axle's centre", "kg m^2", valid="> 0"),
    Param("r_w", 0.05, "Fouzy: wheel radius", "m", valid="> 0"),
    Param("b_w", 0.3, "Fouzy: distance between the wheels", "m", valid="> 0"),
    Param("Kt", 0.0235, "Fouzy: motor torque constant (= back-EMF constant)", "N m/A", valid="> 0"),
    Param("R_m", 2.3, "Fouzy: motor armature resistance", "ohm", valid="> 0"),
    Param("N_g", 19.0, "Fouzy: gear and belt ratio", "", valid="> 0"),
    Param("J_m", 1.1e-5, "Fouzy: rotor inertia", "kg m^2", valid="> 0"),
    Param("c_v", 2.0, "Fouzy: viscous friction on forward speed", "N s/m", valid=">= 0"),
    Param("c_w", 0.2, "Fouzy: viscous friction on yaw rate", "N m s", valid=">= 0"),
    Param("V_max", 24.0, "Fouzy: motor voltage limit", "V", valid="> 0"),
    Param("v_max", 0.8, "Fouzy: bound on the forward speed (the controller's limit on u1)",
          "m/s", valid="> 0"),
    Param("w_max", 4.0, "Fouzy: bound on the yaw rate (the controller's limit on u2)", "rad/s",
          valid="> 0"),
    Param("counts", 38000.0, "Fouzy: encoder counts per wheel turn (500 lines x4 x19)", "",
          valid="> 0"),
    Param("tau_turret", 0.0, "Fouzy: constant yaw torque of the turret (the delta of 4.25)",
          "N m"),
    Param("noise_pos", 0.0, "Fouzy: std of the measured position noise", "m", valid=">= 0"),
    Param("noise_head", 0.0, "Fouzy: std of the measured heading noise", "rad", valid=">= 0"),
)  # fmt: skip


def platform_rates(v, w, volts, q):
    """(dv, dw) of the platform driven by wheel voltages (V_R, V_L); q maps parameter names.

    Written once for numbers and CasADi symbols alike: the plant integrates it,
    the LQR design linearizes it.
    """
    half = q["b_w"] / 2
    omega_r = (v + half * w) / q["r_w"]
    omega_l = (v - half * w) / q["r_w"]
    torque_r = q["N_g"] * q["Kt"] * (volts[0] - q["N_g"] * q["Kt"] * omega_r) / q["R_m"]
    torque_l = q["N_g"] * q["Kt"] * (volts[1] - q["N_g"] * q["Kt"] * omega_l) / q["R_m"]
    wheel_inertia = q["N_g"] ** 2 * q["J_m"]
    mass = q["m"] + 2 * wheel_inertia / q["r_w"] ** 2
    inertia = q["Iz"] + 2 * wheel_inertia * half**2 / q["r_w"] ** 2
    dv = ((torque_r + torque_l) / q["r_w"] - q["c_v"] * v) / mass
    dw = ((torque_r - torque_l) * half / q["r_w"] - q["c_w"] * w + q["tau_turret"]) / inertia
    return dv, dw, omega_r, omega_l


def velocity_model(q: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """A, B of d(v, w) = A (v, w) + B (V_R, V_L), linearized from ``platform_rates``."""
    vw, volts = ca.SX.sym("vw", 2), ca.SX.sym("V", 2)
    dv, dw, _, _ = platform_rates(vw[0], vw[1], volts, q)
    rates = ca.vertcat(dv, dw)
    jacobians = [ca.jacobian(rates, vw), ca.jacobian(rates, volts)]
    jac = ca.Function("velocity_jacobian", [vw, volts], jacobians)
    A, B = jac(np.zeros(2), np.zeros(2))
    return np.asarray(A), np.asarray(B)


def lqr_gain(q: dict[str, float]) -> np.ndarray:
    """LQR with integral action on x = (v - v_ref, w - w_ref, int e_v, int e_w), u = (V_R, V_L)."""
    A2, B2 = velocity_model(q)
    A = np.block([[A2, np.zeros((2, 2))], [np.eye(2), np.zeros((2, 2))]])
    B = np.vstack([B2, np.zeros((2, 2))])
    Q = np.diag([1e3, 1e2, 3e4, 3e3])  # weights: speed errors and their integrals
    R = np.eye(2)  # per volt squared
    # imported here: only a run with the Fouzy plant pays for scipy.linalg's import
    from scipy.linalg import solve_continuous_are

    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


class FouzyPlant(Plant):
    name = "fouzy"
    doc = "motors, inertia, LQR velocity loop, bounds, encoder odometry (section 4.6.1)"
    states = ("x1", "x2", "x3", "v", "w", "iv", "iw", "phiR", "phiL")
    memory = ("x1_odo", "x2_odo", "x3_odo", "nR", "nL")

    def __init__(self, system):
        super().__init__(system)
        nominal = {q.name: q.default for q in PARAMS}
        self.K = lqr_gain(nominal)  # designed once, on the nominal robot

    def rhs(self, xp, u, p, t):
        x3, v, w, iv, iw = xp[2], xp[3], xp[4], xp[5], xp[6]
        v_ref = ca.fmin(ca.fmax(u[0], -p.v_max), p.v_max)
        w_ref = ca.fmin(ca.fmax(u[1], -p.w_max), p.w_max)
        err = ca.vertcat(v - v_ref, w - w_ref, iv, iw)
        volts = -ca.mtimes(ca.DM(self.K), err)
        volts = ca.fmin(ca.fmax(volts, -p.V_max), p.V_max)
        dv, dw, omega_r, omega_l = platform_rates(v, w, volts, p)
        return ca.vertcat(
            v * ca.cos(x3), v * ca.sin(x3), w, dv, dw, v - v_ref, w - w_ref, omega_r, omega_l
        )

    def sample(self, xp, mp, p):
        quantum = 2 * math.pi / p.counts
        n_r, n_l = ca.floor(xp[7] / quantum), ca.floor(xp[8] / quantum)
        ds_r = (n_r - mp[3]) * quantum * p.r_w
        ds_l = (n_l - mp[4]) * quantum * p.r_w
        ds, dth = (ds_r + ds_l) / 2, (ds_r - ds_l) / p.b_w
        heading = mp[2] + dth / 2
        odo = ca.vertcat(mp[0] + ds * ca.cos(heading), mp[1] + ds * ca.sin(heading), mp[2] + dth)
        return odo, ca.vertcat(odo, n_r, n_l)

    def initial_memory(self, xp0, values):
        return np.array([xp0[0], xp0[1], xp0[2], 0.0, 0.0])

    def noise_std(self, values) -> np.ndarray:
        return np.array([values["noise_pos"], values["noise_pos"], values["noise_head"]])
