"""The nonholonomic mobile robot Fouzy III, thesis chapter 4.

Model (4.2)-(4.4): dx1 = u1 cos x3, dx2 = u1 sin x3, dx3 = u2 (+ delta on the
plant, (4.25)).  Flat output y = (x1, x2), r = (1, 1); flat maps (4.6)-(4.8)
with x3 = atan2(dy2, dy1) (the thesis's arctan(dy1, dy2)).

Controllers, all with the scheduler (4.14)-(4.15) in tracking form (4.30)-(4.31):

- ``jsc``: Proposition 4.1, heading x3_bar = x3 + 2 k pi with the winding
  counter k of (4.24);
- ``jsc-direct``: Remark 4.7, x3 itself, no counter;
- ``jsc-switching``: (4.26)-(4.27) with Algorithm 1 and dwell time T_beta;
- ``dfl``: dynamic feedback linearization (4.11)-(4.13) on the same gains,
  built as the scheduler with p = r (section 3.5), gamma reset when small
  (Remark 4.2).

Options: ``psi`` selects the feedforward of u2, (4.110) ``continuous`` (by AD:
it is u2_hat), (4.111) ``difference`` of consecutive samples, (4.112)
``reference``; ``wrap=yes`` bounds the heading error to [-pi, pi) as the
hardware implementation of section 4.6.2 does.

Discrete logic, derived rather than transcribed:

- (4.24) counts crossings of the negative chi1 half-axis: chi2 going from
  >= 0 to < 0 there lowers k (atan2 jumps by -2 pi), the other way raises
  it.  Sampled, that is a jump of the heading reference by more than pi
  between two samples, which is how it is counted; the tangential case
  (4.24, third line) needs no rule of its own once time is sampled.
- Algorithm 1's two assignments of beta are swapped with respect to
  Conjecture 2.  On the manifold, x1 follows dx1 = chi1 with the chain's
  poles; with the fast pole r_f, c = chi1 - r_f x1 decays with the slow pole
  and keeps its sign, and the final velocity direction is opposite to
  sign(c).  Ending at heading 0 therefore needs backward motion (beta = 1)
  when c >= 0: Conjecture 2's rule, used here.  For the double poles of the
  thesis's tables r_f = r_1.
"""

from __future__ import annotations

import math

import casadi as ca

from ..blocks import HeadingError, planar_heading, quotient, wrap_angle
from ..controller import Controller, Memory, Scheduled, State
from ..flatsys import FlatSystem, Scenario, controller
from ..params import Option, Param, select
from ..plant import ModelPlant
from ..scheduler import Chain, JetScheduler
from . import fouzy

SINGULAR = 1  # status bit: the scheduled velocity vanished, feedforward psi dropped
DWELL_MAX = 1000.0  # s: where the switching controller's dwell timer stops


def circle(t, p):
    return ca.vertcat(p.r_ref * ca.cos(p.w_ref * t), p.r_ref * ca.sin(p.w_ref * t))


# Section 4.6.2: heading error bounded to [-pi, pi), psi by (4.111), kp = 2, fast poles at -40.
EXPERIMENT = {"wrap": "yes", "psi": "difference", "kp": 2.0, "k2": -40.0, "k4": -40.0}

# The kinematic model's actuators are unbounded; near the singularity the thesis's runs ask
# up to 22 m/s and 5000 rad/s (Table 4.4), which these bounds leave untouched.
KINEMATIC = {"v_max": 100.0, "w_max": 1e4}

TABLE_4_1 = {**KINEMATIC, "x1_0": -10.0, "x2_0": 10.0, "x3_0": 0.0, "kp": 10.0,
             "k1": -4.0, "k2": -4.0, "k3": -16.0, "k4": -8.0}  # fmt: skip


class Unicycle(FlatSystem):
    name = "unicycle"
    # Where the fixed-point tolerance is claimed; switching and DFL flip discrete decisions
    # or divide near their singularity under quantization: measured, not claimed.  Table
    # 4.7 starts on the heading's cut (x3 = -pi), which the fixed C reads as -pi since its
    # binary angles read into radians never beyond pi in size.
    fixed_claims = (("jsc", "table4.1"), ("jsc", "table4.6"), ("jsc", "table4.7"),
                    ("jsc", "table4.9"))
    title = "nonholonomic mobile robot Fouzy III (4.2)-(4.4), disturbance delta (4.25)"
    states = ("x1", "x2", "x3")
    inputs = ("u1", "u2")
    # Fouzy III's speed bounds, which its plant enforces too; the thesis's simulations of the
    # kinematic model (Tables 4.1-4.6) have none and set them far off (KINEMATIC).
    limits = {"u1": "v_max", "u2": "w_max"}
    outputs = ("x1", "x2")
    orders = (1, 1)
    plane = ("x1", "x2")
    angles = ("x3",)
    status_bits = (("SINGULAR", 1),)
    # What the fixed-point fields hold: a 200 m square, scheduled and reference speeds and
    # accelerations up to 64 (the thesis's simulations start 14 m away with fast poles), and
    # for jsc-direct, which reads the heading itself, +-64 rad.  The other controllers read
    # the heading modulo 2 pi, as a binary angle.
    ranges = {"x1": (-32.0, 32.0), "x2": (-32.0, 32.0), "dx1": (-32.0, 32.0),
              "dx2": (-32.0, 32.0), "ddx1": (-32.0, 32.0), "ddx2": (-32.0, 32.0),
              "x3": (-64.0, 64.0)}  # fmt: skip
    params = (
        Param("k1", -4.0, "scheduler gain on x1 (4.14)", "1/s^2"),
        Param("k2", -4.0, "scheduler gain on chi1 (4.14)", "1/s"),
        Param("k3", -16.0, "scheduler gain on x2 (4.15)", "1/s^2"),
        Param("k4", -8.0, "scheduler gain on chi2 (4.15)", "1/s"),
        Param("kp", 10.0, "heading gain of (4.17)", "1/s", valid="> 0"),
        Param("delta", 0.0, "constant disturbance on the rotation (4.25), plant only", "rad/s"),
        Param("T_beta", 0.5, "dwell time of Algorithm 1 (0: Conjecture 2's rule)", "s",
              valid=">= 0"),
        Param("eps", 1e-6, "|chi| below which the feedforward psi is dropped", "m/s", valid="> 0"),
        Param("gamma_min", 1e-4, "DFL: |gamma| below which gamma is reset (Remark 4.2)", "m/s",
              valid="> 0"),
        Param("gamma_reset", 1e-3, "DFL: value gamma is reset to, sign kept", "m/s", valid="> 0"),
        Param("r_ref", 1.0, "radius of the reference circle (Table 4.6)", "m", valid="> 0"),
        Param("w_ref", 0.2 * math.pi, "angular rate of the reference circle", "rad/s"),
        *fouzy.PARAMS,
    )
    options = (
        Option("psi", "continuous", ("continuous", "difference", "reference"),
               "feedforward of u2: (4.110), (4.111) or (4.112)", runtime=True),
        Option("wrap", "no", ("no", "yes"), "heading error bounded to [-pi, pi) (4.6.2)",
               runtime=True),
    )  # fmt: skip
    scenarios = (
        Scenario("table4.1", "stabilization from (-10, 10), Fig. 4.4 (delta = 1: Fig. 4.5)",
                 TABLE_4_1, duration=20.0),
        Scenario("table4.2", "jsc-direct unwinds from x3(0) = 50 rad, Fig. 4.6",
                 {**TABLE_4_1, "x3_0": 50.0}, duration=20.0, controller="jsc-direct"),
        Scenario("table4.3", "jsc-direct, x(0) = (10, 0.1, 50), kp = 10: jumps, Fig. 4.7",
                 {**TABLE_4_1, "x1_0": 10.0, "x2_0": 0.1, "x3_0": 50.0}, duration=20.0,
                 controller="jsc-direct"),
        Scenario("table4.4", "as table4.3 with kp = 100: converges, Fig. 4.8",
                 {**TABLE_4_1, "x1_0": 10.0, "x2_0": 0.1, "x3_0": 50.0, "kp": 100.0},
                 duration=20.0, controller="jsc-direct"),
        Scenario("table4.5", "jsc-direct from (15, 10, 2): ends at heading -pi, Fig. 4.9",
                 {**TABLE_4_1, "x1_0": 15.0, "x2_0": 10.0, "x3_0": 2.0}, duration=20.0,
                 controller="jsc-direct"),
        Scenario("table4.6", "circle tracking from (1, 5), Fig. 4.13 (delta = 3: Fig. 4.14)",
                 {**KINEMATIC, "x1_0": 1.0, "x2_0": 5.0, "x3_0": 0.0, "kp": 10.0, "k1": -6.0,
                  "k2": -6.0, "k3": -6.0, "k4": -6.0}, duration=30.0, reference=circle,
                 controllers=("jsc", "dfl")),
        # Section 4.6: the experiments, on the realistic plant at 100 Hz.
        Scenario("table4.7", "Fouzy at 100 Hz: stabilization from (-1, 2, -pi), Fig. 4.17",
                 {**EXPERIMENT, "x1_0": -1.0, "x2_0": 2.0, "x3_0": -math.pi, "k1": -10.0,
                  "k3": -39.0}, duration=20.0, period=0.01, plant="fouzy", controller="jsc"),
        Scenario("table4.8", "Fouzy at 100 Hz: switching from (0.01, 2, -pi), Fig. 4.19",
                 {**EXPERIMENT, "x1_0": 0.01, "x2_0": 2.0, "x3_0": -math.pi, "k1": -10.0,
                  "k3": -39.0}, duration=20.0, period=0.01, plant="fouzy",
                 controller="jsc-switching"),
        Scenario("table4.9", "Fouzy at 100 Hz: circle r = 1 at 0.1 pi rad/s, Figs. 4.20-4.21",
                 {**EXPERIMENT, "x1_0": 0.5, "x2_0": 1.0, "x3_0": -math.pi / 2, "k1": -39.0,
                  "k3": -39.0, "psi": "reference", "w_ref": 0.1 * math.pi}, duration=40.0,
                 period=0.01, plant="fouzy", reference=circle, controller="jsc"),
    )  # fmt: skip

    # -- model and flat maps ---------------------------------------------------------------
    def model(self, x, u, p):
        return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])

    def plant(self, xp, u, p, t):
        return ca.vertcat(u[0] * ca.cos(xp[2]), u[0] * ca.sin(xp[2]), u[1] + p.delta)

    def make_plants(self):
        return [ModelPlant(self, "kinematic", "the kinematic model (4.25), delta on x3"),
                fouzy.FouzyPlant(self)]  # fmt: skip

    def flat_output(self, x, p):
        return x[0:2]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[1, 0], ca.atan2(jet[1, 1], jet[0, 1]))

    def phi_u(self, jet, p):
        dy1, dy2, ddy1, ddy2 = jet[0, 1], jet[1, 1], jet[0, 2], jet[1, 2]
        return ca.vertcat(ca.sqrt(dy1**2 + dy2**2), (dy1 * ddy2 - dy2 * ddy1) / (dy1**2 + dy2**2))

    # -- the jet-scheduling controllers ------------------------------------------------------
    def _scheduler(self, p, level: int = 0) -> JetScheduler:
        return JetScheduler(self.outputs, [Chain(1, level, [p.k1, p.k2]),
                                           Chain(1, level, [p.k3, p.k4])])  # fmt: skip

    def _jsc(self, name, p, options, counter: bool, switching: bool) -> Controller:
        sched = self._scheduler(p)
        sj = Scheduled(self, sched)
        chi1, chi2 = sched.chi[0][0], sched.chi[1][0]
        x1, x3 = self.x[0], self.x[2]
        # Heading reference atan2(chi2, chi1) (4.21), held on the exceptional set |chi| <= eps
        # (status SINGULAR); |chi| is u1 of (4.20).
        aim = planar_heading(chi1, chi2, p.eps)
        speed, singular, started = aim.speed, aim.singular, aim.started
        memory, jump = list(aim.memory), {}
        # Previous sample of the scheduled velocity, for (4.111).
        pchi1, pchi2 = ca.SX.sym("pchi1"), ca.SX.sym("pchi2")
        memory += [Memory(pchi1, chi1), Memory(pchi2, chi2)]

        # The feedforward of u2, chosen at run time (one generated controller serves all).
        # Every division tests its own denominator (``quotient``).
        ref = sched.ref
        d1, d2, dd1, dd2 = ref[0][1], ref[1][1], ref[0][2], ref[1][2]
        r2 = speed**2
        dchi1, dchi2 = sj.values[(0, 2)], sj.values[(1, 2)]  # the filter's chi' (4.14)-(4.15)
        psi_raw = select(p.psi, self.options[0], {
            # (4.110): u2_hat of the flat map (4.8) on the scheduled jet; a test checks it
            # against the AD of phi_u.
            "continuous": quotient(chi1 * dchi2 - chi2 * dchi1, r2),
            "difference": quotient(pchi1 * chi2 - pchi2 * chi1, self.h * r2, started),  # (4.111)
            "reference": quotient(dd2 * d1 - dd1 * d2, d1**2 + d2**2,
                                  d1**2 + d2**2 > p.eps**2),  # (4.112)
        })  # fmt: skip
        psi = ca.if_else(singular, 0, psi_raw)

        # (4.24) and the measured heading's own turns: x3 is read modulo 2 pi.
        tracking = HeadingError(x3, aim, counter=counter)
        memory += tracking.memory
        jump.update(tracking.jump)
        error = tracking.error

        direction = 1
        if switching:
            beta, tb, nsw = ca.SX.sym("beta"), ca.SX.sym("tb"), ca.SX.sym("switches")
            k1, k2 = p.k1, p.k2
            fast = (k2 - ca.sqrt(ca.fmax(k2**2 + 4 * k1, 0))) / 2  # fast pole of chain 1
            want = ca.if_else(chi1 - fast * x1 >= 0, 1, 0)
            # No decision on the exceptional set: the sign of c is rounding noise there.
            allowed = ca.logic_and(tb > p.T_beta, ca.logic_not(singular))
            beta_plus = ca.if_else(allowed, want, beta)
            switched = beta_plus != beta
            jump["beta"] = beta_plus
            jump["tb"] = ca.if_else(switched, 0, tb)
            jump["switches"] = nsw + switched
            # The dwell timer stops at DWELL_MAX: beyond any T_beta it changes nothing, and a
            # bounded timer keeps its resolution however long the robot runs.
            memory += [Memory(beta, integer=True),
                       Memory(tb, ca.fmin(tb + self.h, DWELL_MAX), default=DWELL_MAX),
                       Memory(nsw, integer=True, unbounded=True)]  # fmt: skip
            direction = 1 - 2 * beta
            error = error + math.pi * beta

        error = ca.if_else(p.wrap == 1, wrap_angle(error), error)
        u1 = direction * speed  # (4.20) / (4.26)
        u2 = psi - p.kp * error  # (4.21) / (4.27)
        status = ca.if_else(singular, SINGULAR, 0)
        return Controller(self, name, ca.vertcat(u1, u2), sched, memory=memory, jump=jump,
                          status=status, wraps=tracking.wraps)  # fmt: skip

    @controller("jsc", "Prop. 4.1: heading x3 + 2 k pi with the winding counter (4.24)")
    def jsc(self, p, options):
        return self._jsc("jsc", p, options, counter=True, switching=False)

    @controller("jsc-direct", "Remark 4.7: heading x3 itself, no counter")
    def jsc_direct(self, p, options):
        return self._jsc("jsc-direct", p, options, counter=False, switching=False)

    @controller("jsc-switching", "(4.26)-(4.27), Algorithm 1 with dwell time T_beta")
    def jsc_switching(self, p, options):
        return self._jsc("jsc-switching", p, options, counter=True, switching=True)

    @controller("dfl", "dynamic feedback linearization (4.11)-(4.13), gamma reset (Remark 4.2)")
    def dfl(self, p, options):
        # Section 3.5: DFL is the scheduler with p = r; its jet y' is (gamma cos x3, gamma sin x3).
        sched = self._scheduler(p, level=1)
        x1, x2, x3 = self.x[0], self.x[1], self.x[2]
        gamma = ca.SX.sym("gamma")
        measured = {(0, 0): x1, (0, 1): gamma * ca.cos(x3),
                    (1, 0): x2, (1, 1): gamma * ca.sin(x3)}  # fmt: skip
        w1, w2 = sched.top(measured)
        u1 = gamma  # (4.12)
        u2 = (w2 * ca.cos(x3) - w1 * ca.sin(x3)) / gamma  # (4.13)
        small = ca.fabs(gamma) < p.gamma_min
        sign = ca.if_else(gamma < 0, -1, 1)
        reset = ca.if_else(small, sign * p.gamma_reset, gamma)
        # gamma = u1 starts at 1 m/s: from rest (gamma = 0) DFL is singular at once.
        state = State(gamma, w1 * ca.cos(x3) + w2 * ca.sin(x3), default=1.0)  # (4.11)
        return Controller(self, "dfl", ca.vertcat(u1, u2), sched, measured=measured,
                          states=[state], jump={"gamma": reset}, wraps=("x3",))  # fmt: skip


SYSTEM = Unicycle
