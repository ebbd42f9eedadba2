"""SpiderCrane, the experimental 3-cable crane of section 5.6, from its geometry (Table 5.4).

Three winches at height 0 pull the ring (m0) through the cables L1, L2, L3; the load (m)
hangs L0 = 0.34 m under the ring.  The model, the flat maps (5.150)-(5.161) and the JSC of
section 5.6.5 come from ``jetgen.cranes.build``: the flat output is the load position, the
ring lies on the load's line of force, every hat quantity is by AD.  The inputs are the
winch voltages: the JSC's feed-forward is (5.165) at T_hat, and the PD of Table 5.6
(kp = 80 V/m, kd = 15 V s/m) acts on the voltage.  A cable that would have to push has its
feed-forward clamped to zero force (status PUSH); a scheduled ring above the workspace
(z_clear = 2 cm under the winches' plane) has its length references held at that height
(status WORKSPACE).  ``dfl`` is the baseline: dynamic feedback linearization with the load
cable's tension as the extension.

Table 5.5 is inconsistent and incomplete (NOTES.md).  The values used, and why:

- K_m = 19.4e-3 N m/A as given, and the back-EMF constant equal to it in SI units
  (V s/rad): a speed constant of 1 / K_m = 51.5 rad/(V s) = 2952 deg/(V s), where the
  table's 29460 is ten times too large.
- Coil resistance R = 0.86 ohm and cable per motor radian r = 15 mm / 14 (a 15 mm drum
  behind a 14:1 gear) are not given.  They are chosen so that the static law (5.162)-(5.164)
  gives Fig. 5.14's measurement: u = R r T / K_m = 0.42 V holds 0.9 kg (8.83 N).
- The time constant 6 ms (Table 5.5) is read as the electrical one, as the issue asks: it
  sets the inductance R * 6 ms = 5.2 mH, in the plant only ((5.165) inverts the static law).
  Datasheets of motors of this class list a mechanical time constant of that order and an
  electrical one of 0.2-0.3 ms: if that is what the table means, this plant lags more than
  the laboratory's.
- Friction (Fig. 5.14): 0.85 V is needed to move what 0.42 V holds, so the winch's
  break-away friction is 0.43 V's worth of force at the cable, 9.0 N; sliding friction is
  not measured and taken as 80 % of it (7.2 N).
- The motor inertias are the masses m1 = m2 = m3 = 0.54 kg on the cables (Table 5.4).

Plant ``winches`` (default), written apart from the model:

- the load and the ring in the model's coordinates (load position, ring x01, x02; the
  load cable L0 stays taut), and each winch's paid-out cable l_i as its own coordinate;
- cables that only pull: tension k_c s + c_c ds for a stretch s = |x0 - a_i| - l_i > 0,
  zero when slack (k_c = 5000 N/m, c_c = 5 N s/m: 1 mm of stretch under the working
  tension of about 5 N); the samples at which a cable is slack are counted (``slack``);
- DC motors with their inductance, the voltage limited to +-V_max = 5 V;
- Coulomb friction with stiction on each winch (Karnopp): below v_stick = 1 mm/s the
  friction holds the winch against up to the break-away force, beyond it it slides;
- encoders of 2000 counts per motor turn (a 500-line quadrature encoder; 3.4 um of cable
  per count): the controller sees the quantized lengths and their differences over the
  period, and the ring position trilaterated from them;
- the camera: the load position with Gaussian noise ``noise_pos`` (default 0.3 mm, "smaller
  than 1 mm") and its velocity with ``noise_vel`` (the tracker's filtered rate, 5 mm/s);
- the controller switched on at ``t_on`` (before: zero volts and the winches braked), a hand
  that takes the load
  to a point and holds it for ``block_t0 <= t < block_t1`` (its grip stiffening to
  2000 N/m over 0.5 s), and a push on the load at ``push_t``.

``model`` is the controller's own model (rigid cables, no friction, static motors).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..cranes import FALLING, PUSH, REACH, WORKSPACE, CraneGeometry, Winch, build
from ..errors import JetgenError
from ..flatsys import Scenario
from ..mechanics import Mechanism
from ..params import Param
from ..plant import ModelPlant, Plant

ANCHORS = ((0.0, 0.0, 0.0), (-0.36, 0.64, 0.0), (0.36, 0.64, 0.0))  # Table 5.4
WINCH = Winch(Km=19.4e-3, R=0.86, r=0.015 / 14)
K = 8.0  # Table 5.6: every scheduler pole at -k
CENTRE = (0.0, 0.41, -0.49)  # the load's working point (Fig. 5.17); the ring 0.33 m above
FREQUENCY = 0.9  # Hz, the circle of Figs 5.17-5.18
RADIUS = 0.1

PLANT_PARAMS = (
    Param("tau_e", 6e-3, "winch motor electrical time constant (Table 5.5), plant", "s",
          valid="> 0"),
    Param("V_max", 5.0, "winch voltage limit, plant", "V", valid="> 0"),
    Param("u_stick", 0.43, "winch break-away friction as a voltage (Fig. 5.14), plant", "V",
          valid=">= 0"),
    Param("slide", 0.8, "sliding friction / break-away friction, plant", "", valid="[0, 1]"),
    Param("v_stick", 1e-3, "cable speed below which a winch sticks, plant", "m/s", valid="> 0"),
    Param("k_c", 5000.0, "cable stiffness, plant", "N/m", valid="> 0"),
    Param("c_c", 5.0, "cable damping, plant", "N s/m", valid=">= 0"),
    Param("counts", 2000.0, "encoder counts per motor turn, plant", "", valid="> 0"),
    Param("noise_pos", 0.0, "camera: std of the load position noise", "m", valid=">= 0"),
    Param("noise_vel", 0.0, "camera: std of the load velocity noise", "m/s", valid=">= 0"),
    Param("t_on", 0.0, "the controller is switched on at t_on (before: 0 V), plant", "s",
          valid=">= 0"),
    Param("block_t0", 0.0, "a block holds the load from block_t0, plant", "s", valid=">= 0"),
    Param("block_t1", 0.0, "... until block_t1, plant", "s", valid=">= 0"),
    Param("block_x1", 0.0, "where the block holds the load, plant", "m"),
    Param("block_x2", 0.41, "where the block holds the load, plant", "m"),
    Param("block_x3", -0.49, "where the block holds the load, plant", "m"),
    Param("push_t", 0.0, "a push on the load at push_t, plant", "s", valid=">= 0"),
    Param("push_dt", 0.0, "... lasting push_dt, plant", "s", valid=">= 0"),
    Param("push_f1", 0.0, "the push's force along x1, plant", "N"),
    Param("push_f2", 0.0, "the push's force along x2, plant", "N"),
)  # fmt: skip


def _hold(point):
    return lambda t, p: ca.vertcat(*(c + 0 * t for c in point))


def _circle(t, p):
    w = 2 * math.pi * FREQUENCY
    return ca.vertcat(CENTRE[0] + RADIUS * ca.cos(w * t), CENTRE[1] + RADIUS * ca.sin(w * t),
                      CENTRE[2] + 0 * t)  # fmt: skip


# The load 8 cm beside its rest point under the ring, both at rest: it swings.
SWINGING = {"x1_0": 0.08, "x2_0": 0.41, "x3_0": -0.48, "x01_0": 0.0, "x02_0": 0.41}
FRICTION_AND_NOISE = {"noise_pos": 3e-4, "noise_vel": 5e-3}

GEOMETRY = CraneGeometry(
    name="spidercrane", title="SpiderCrane, the experimental 3-cable crane of 5.6 (Table 5.4)",
    q=3, secondary=ANCHORS, main=None, hanging="L0",
    params=(Param("L0", 0.34, "length of the load's cable under the ring", "m",
                  valid="> 0"), *PLANT_PARAMS),
    masses={"m": 0.49, "m0": 0.02, "m1": 0.54, "m2": 0.54, "m3": 0.54},
    defaults={"k1": -(K**4), "k2": -4 * K**3, "k3": -6 * K**2, "k4": -4 * K},
    winch=WINCH, pull_only=True,
    # The winch amplifiers' +-V_max: the controller clamps its voltages where the plant does.
    limits={"u1": "V_max", "u2": "V_max", "u3": "V_max"},
    fixed_claims=(("jsc", "stabilize"), ("jsc", "circle")),
    scenarios=(
        Scenario("stabilize", "the load swings free, the controller is on at 3.5 s (Fig. 5.15)",
                 {**SWINGING, **FRICTION_AND_NOISE, "t_on": 3.5}, duration=8.0, period=0.01,
                 reference=_hold(CENTRE)),
        Scenario("blocked", "the load held 10 cm off from 1 s to 4 s, then released (Fig. 5.16)",
                 {**SWINGING, "x1_0": 0.0, **FRICTION_AND_NOISE, "block_t0": 1.0,
                  "block_t1": 4.0, "block_x1": 0.1},
                 duration=7.0, period=0.01, reference=_hold(CENTRE)),
        Scenario("circle", "r = 0.1 m at 0.9 Hz about (0, 0.41, -0.49), a push at 2.7 s "
                 "(Figs 5.17-5.18)",
                 {"x1_0": RADIUS, "x2_0": 0.41, "x3_0": -0.49, "x01_0": RADIUS, "x02_0": 0.41,
                  **FRICTION_AND_NOISE, "push_t": 2.7, "push_dt": 0.1, "push_f1": -3.0,
                  "push_f2": 3.0}, duration=8.0, period=0.01, reference=_circle),
    ),
)  # fmt: skip


def _sat(x, limit):
    return ca.fmin(ca.fmax(x, -limit), limit)


class WinchPlant(Plant):
    """The SpiderCrane of the laboratory, as far as the thesis describes it (module doc)."""

    name = "winches"
    doc = "pull-only cables, DC motors with inductance, winch stiction, encoders, camera"
    states = ("x1", "x2", "x3", "x01", "x02", "l1", "l2", "l3",
              "dx1", "dx2", "dx3", "dx01", "dx02", "dl1", "dl2", "dl3", "i1", "i2", "i3")
    memory = ("n1", "n2", "n3", "slack")
    substeps = 20  # RK4 at 0.5 ms: the cables' and the ring's fast modes (about 900 rad/s)

    @property
    def initial_names(self):
        return tuple(self.system.states)

    # -- mechanics ---------------------------------------------------------------------------
    def _ring(self, q, p):
        off = q[0:2] - q[3:5]
        return ca.vertcat(q[3], q[4], q[2] + ca.sqrt(p.L0**2 - ca.sumsqr(off)))

    def _distances(self, q, p):
        ring = self._ring(q, p)
        return ca.vertcat(*(ca.norm_2(ring - ca.DM(a)) for a in ANCHORS))

    def _friction(self, p):
        return p.u_stick * p.Km / (p.R_a * p.r_w)  # the break-away force at the cable

    def rhs(self, xp, u, p, t):
        q, ell = xp[0:5], xp[5:8]
        dq, dell, current = xp[8:13], xp[13:16], xp[16:19]
        d = self._distances(q, p)
        dd = ca.jtimes(d, q, dq)
        stretch, rate = d - ell, dd - dell
        tension = ca.if_else(stretch > 0, ca.fmax(p.k_c * stretch + p.c_c * rate, 0), 0)
        mech = Mechanism(q, dq, p.g, vertical=2)
        mech.point_mass(p.m, q[0:3])
        mech.point_mass(p.m0, self._ring(q, p))
        for i in range(3):
            mech.pull(-tension[i], d[i])  # the tension shortens the distance to the winch
        block = ca.logic_and(t >= p.block_t0, t < p.block_t1)
        pin = ca.vertcat(p.block_x1, p.block_x2, p.block_x3)
        # A hand takes the load: its grip stiffens over 0.5 s to 2000 N/m, then holds it.
        grip = ca.fmin((t - p.block_t0) / 0.5, 1)
        held = grip * (-2000.0 * (q[0:3] - pin) - 60.0 * dq[0:3])
        pushing = ca.logic_and(t >= p.push_t, t < p.push_t + p.push_dt)
        push = ca.vertcat(p.push_f1, p.push_f2, 0)
        external = ca.if_else(block, held, 0) + ca.if_else(pushing, push, 0)
        for k in range(3):
            mech.pull(external[k], q[k])
        ddq = mech.accelerations()
        # The winches: m_i ddl = tension + motor force + friction.
        volts = ca.if_else(t >= p.t_on, _sat(u, p.V_max), 0)
        omega = -dell / p.r_w  # winding in turns the motor forwards
        motor = -p.Km * current / p.r_w  # a positive current winds the cable in
        stick_force, masses = self._friction(p), [p.m1, p.m2, p.m3]
        ddell, dcurrent = [], []
        for i in range(3):
            net = tension[i] + motor[i]
            sticking = ca.fabs(dell[i]) < p.v_stick
            held_back = -_sat(net, stick_force) - masses[i] * dell[i] / 5e-3
            sliding = -p.slide * stick_force * ca.sign(dell[i])
            free = (net + ca.if_else(sticking, held_back, sliding)) / masses[i]
            # Until the controller is switched on the winches are braked: held where they are.
            ddell.append(ca.if_else(t >= p.t_on, free, -dell[i] / 5e-3))
            inductance = p.R_a * p.tau_e
            dcurrent.append((volts[i] - p.R_a * current[i] - p.Km * omega[i]) / inductance)
        return ca.vertcat(dq, dell, ddq, *ddell, *dcurrent)

    # -- what the controller measures --------------------------------------------------------
    def sample(self, xp, mp, p):
        quantum = 2 * math.pi * p.r_w / p.counts
        counts = ca.floor(xp[5:8] / quantum)
        lengths, rates = counts * quantum, (counts - mp[0:3]) * quantum / self.system.period
        ring, dring = _trilaterate(lengths, rates)
        slack = ca.sum1(ca.if_else(self._distances(xp[0:5], p) < xp[5:8], 1, 0))
        measured = ca.vertcat(xp[0:3], ring[0:2], xp[8:11], dring[0:2])
        return measured, ca.vertcat(counts, mp[3] + ca.if_else(slack > 0, 1, 0))

    def initial_memory(self, xp0, values):
        quantum = 2 * math.pi * values["r_w"] / values["counts"]
        return np.concatenate([np.floor(np.asarray(xp0, float)[5:8] / quantum), [0.0]])

    def initial_state(self, values):
        model = np.array([values.get(f"{n}_0", 0.0) for n in self.system.states], dtype=float)
        x, ring_xy, dx, dring_xy = model[0:3], model[3:5], model[5:8], model[8:10]
        off, doff = x[0:2] - ring_xy, dx[0:2] - dring_xy
        if off @ off >= values["L0"] ** 2:
            raise JetgenError(f"spidercrane: the load starts {math.sqrt(off @ off):.3g} m beside "
                              f"the ring, its cable is L0 = {values['L0']:g} m")  # fmt: skip
        rise = math.sqrt(values["L0"] ** 2 - off @ off)
        ring = np.array([*ring_xy, x[2] + rise])
        dring = np.array([*dring_xy, dx[2] - (off @ doff) / rise])
        chords = ring - np.array(ANCHORS)
        dist = np.linalg.norm(chords, axis=1)
        rate = chords @ dring / dist
        # Cables paid out to their distance less the stretch of a static share of the weight.
        weight = (values["m"] + values["m0"]) * values["g"] / 3
        return np.concatenate([model[0:5], dist - weight / values["k_c"], model[5:10], rate,
                               np.zeros(3)])  # fmt: skip

    def noise_std(self, values):
        pos, vel = values["noise_pos"], values["noise_vel"]
        if pos == 0 and vel == 0:
            return None
        return np.array([pos, pos, pos, 0, 0, vel, vel, vel, 0, 0])


def _trilaterate(lengths, rates):
    """The ring from its three cable lengths (winches in the plane z = 0, the ring below
    it), and its velocity from their rates (the 3x3 Jacobian of the distances)."""
    a = [ca.DM(anchor) for anchor in ANCHORS]
    # |x - a_i|^2 - |x - a_1|^2 = L_i^2 - L_1^2 is linear in (x1, x2) for anchors at z = 0
    A = ca.vertcat(*(2 * (a[i][0:2] - a[0][0:2]).T for i in (1, 2)))
    b = ca.vertcat(*(lengths[0] ** 2 - lengths[i] ** 2 + ca.sumsqr(a[i]) - ca.sumsqr(a[0])
                     for i in (1, 2)))  # fmt: skip
    xy = ca.solve(A, b)
    z = -ca.sqrt(ca.fmax(lengths[0] ** 2 - ca.sumsqr(xy - a[0][0:2]), 0))
    ring = ca.vertcat(xy, z)
    J = ca.vertcat(*((ring - a[i]).T / lengths[i] for i in range(3)))
    return ring, ca.solve(J, rates)


class SpiderCrane(build(GEOMETRY)):
    __doc__ = __doc__
    status_bits = (("PUSH", PUSH), ("FALLING", FALLING), ("REACH", REACH),
                   ("WORKSPACE", WORKSPACE))
    # Measured: two float DFL loops part by 1.0e-4 m (stabilize) to 5.8e-4 m (circle without
    # friction); in lockstep its float voltages are within 4.4e-3 V (0.2 %) of Python's.
    float_lockstep = {"dfl": "at 100 Hz on this plant the DFL loop is near its stability "
                             "limit (it diverges on its own model) and amplifies round-off"}

    def make_plants(self):
        return [WinchPlant(self), ModelPlant(self, "model", "the controller's model: rigid "
                                             "cables, static motors, no friction")]  # fmt: skip


SYSTEM = SpiderCrane
