"""Section 5.6: the experimental SpiderCrane, on its laboratory-like plant.

Measured at h = 10 ms on the ``winches`` plant (pull-only elastic cables, DC motors with
inductance, winch stiction, encoders, camera noise; assumptions in
jetgen/systems/spidercrane.py).  Errors are |load - reference|.
"""

import casadi as ca
import numpy as np
import pytest

from jetgen import systems
from jetgen.compare import compare
from jetgen.cranes import winch_voltage
from jetgen.measures import rms_last_turns, settling
from jetgen.sim import prepare, reference_jets
from jetgen.systems import spidercrane as spc

CRANE = systems.get("spidercrane")
VALUES = CRANE.nominal_values()
NO_FRICTION_NO_NOISE = {"u_stick": 0.0, "noise_pos": 0.0, "noise_vel": 0.0}


class _Values(dict):
    __getattr__ = dict.__getitem__


def _run(scenario, duration=None, **values):
    return prepare(CRANE, "jsc", scenario, values).simulate(duration)


def test_the_chosen_winch_values_reproduce_fig_5_14():
    """0.42 V holds 0.9 kg by the static law; the break-away friction is 0.43 V's force."""
    assert winch_voltage(-0.9 * 9.81, 0.0, _Values(VALUES)) == pytest.approx(0.42, abs=0.002)
    force_per_volt = VALUES["Km"] / (VALUES["R_a"] * VALUES["r_w"])
    assert VALUES["u_stick"] * force_per_volt == pytest.approx(9.05, abs=0.01)
    assert np.degrees(1 / VALUES["Km"]) == pytest.approx(2953, abs=1)  # deg/(V s), not 29460


def test_the_load_alone_is_the_flat_output_and_the_ring_is_on_its_line_of_force():
    """(5.150)-(5.152): x0 = y + L0 (ddy + g e3) / |ddy + g e3|; voltages by (5.165)."""
    assert CRANE.outputs == ("x1", "x2", "x3") and CRANE.orders == (3, 3, 3)
    assert CRANE.inputs == ("u1", "u2", "u3")
    assert CRANE.check_consistency(samples=30, seed=5).model_residual < 1e-9
    pv = CRANE.values_vector(VALUES)
    x_of_jet = ca.Function("x", [CRANE.jet.vector, CRANE.p.vector(CRANE.p.names())],
                           [CRANE.x_of_jet])  # fmt: skip
    names = [s.name() for s in ca.vertsplit(CRANE.jet.vector)]
    point = 0.3 * np.random.default_rng(4).standard_normal(len(names))
    x = np.asarray(x_of_jet(point, pv)).ravel()
    y = np.array([point[names.index(n)] for n in ("x1", "x2", "x3")])
    force = np.array([point[names.index(f"ddx{i}")] for i in (1, 2, 3)]) + [0, 0, VALUES["g"]]
    ring = y + VALUES["L0"] * force / np.linalg.norm(force)
    assert x[3:5] == pytest.approx(ring[:2], abs=1e-12)


def test_fig_5_15_without_friction_the_load_settles_in_about_1_5_s():
    """The thesis: stabilization 'of the order of 1.5 s' after switch-on at 3.5 s.  Without
    winch friction and camera noise: within 5 mm 1.57 s after switch-on (measured)."""
    traj = _run("stabilize", **NO_FRICTION_NO_NOISE)
    before = traj.t < 3.5
    # braked winches: the load swings 8 cm to either side of its rest point, at its height
    assert np.ptp(traj["x1"][before]) > 0.12 and np.ptp(traj["x3"][before]) < 0.02
    settled = settling(traj, 3.5, 5e-3)
    assert settled is not None and 1.0 < settled < 2.0
    assert traj["e"][-1] < 2e-3  # measured 1.0 mm (cable stretch, inductance)


def test_fig_5_15_with_fig_5_14_friction_and_noise_the_load_stays_centimetres_off():
    """Does not reproduce: with 0.43 V of break-away friction (9 N at each cable) the PD's
    80 V/m leaves 5 mm of dead band per cable, and the load stops 1.3 cm off."""
    traj = _run("stabilize")
    assert settling(traj, 3.5, 5e-3) is None
    assert traj["e"][-1] == pytest.approx(0.0133, abs=0.003)
    assert traj["e"][-1] < traj["e"][340] / 4  # it still catches the swinging load


def test_fig_5_16_while_blocked_the_voltages_stay_small_and_the_release_does_not_overshoot():
    traj = _run("blocked")
    held = (traj.t >= 2.0) & (traj.t < 4.0)
    u = np.vstack([traj[f"u{i}"] for i in (1, 2, 3)])
    # A proportional law on the cable lengths the reference needs, with the same 80 V/m:
    static = ca.Function("x", [CRANE.jet.vector, CRANE.p.vector(CRANE.p.names())],
                         [CRANE.cables(CRANE.x_of_jet[:5], CRANE.p)])  # fmt: skip
    names = [s.name() for s in ca.vertsplit(CRANE.jet.vector)]
    jet = np.zeros(len(names))
    for n, c in zip(("x1", "x2", "x3"), spc.CENTRE, strict=True):
        jet[names.index(n)] = c
    L_ref = np.asarray(static(jet, CRANE.values_vector(VALUES))).ravel()
    proportional = VALUES["kp"] * (np.vstack([traj[f"l{i}"] for i in (1, 2, 3)]) - L_ref[:, None])
    assert np.abs(u[:, held]).max() < 1.0  # measured 0.86 V
    assert np.abs(proportional[:, held]).max() > 3 * np.abs(u[:, held]).max()  # 3.8 V
    after = traj.t >= 4.0
    assert traj["x1"][after].min() > -5e-3  # back towards x1 = 0 without crossing it
    assert traj["e"][-1] < 0.02  # and back: 1.25 cm off at 7 s (the friction's dead band)


def test_figs_5_17_5_18_the_circle_is_tracked_in_x1_x2_and_less_well_in_x3():
    """RMS over the last three turns on the laboratory plant: 3.3 / 2.9 / 21.7 mm.  The thesis
    sees x1, x2 'in perfect agreement' and a slight x3 error that changes from turn to turn,
    and explains it by the ring working near the winches' height.  Here, on the controller's
    own model, most of the x3 error is the Euler step of the scheduler at h = 10 ms (34.8 mm;
    5.2 mm with ZOH); on the plant the winches' friction and dynamics set it (ZOH: 25.7 mm)."""
    traj = _run("circle")
    rms = rms_last_turns(traj)
    assert rms["x1"] < 5e-3 and rms["x2"] < 5e-3
    assert rms["x3"] > 4 * max(rms["x1"], rms["x2"])
    model = {d: rms_last_turns(prepare(CRANE, "jsc", "circle", {"plant": "model"}).simulate(
        discretization=d)) for d in ("euler", "zoh")}  # fmt: skip
    assert model["euler"]["x3"] > 4 * model["zoh"]["x3"]
    # the push at 2.7 s: the error jumps and is back to its level within a second
    before = traj["e"][(traj.t > 1.7) & (traj.t < 2.7)].max()
    assert traj["e"][traj.t > 2.7].max() > 2 * before
    assert traj["e"][traj.t > 3.7].max() < 1.2 * before


def test_a_slack_cable_is_reported_and_a_push_demand_is_flagged_with_a_finite_command():
    traj = _run("stabilize", 3.0, t_on=0.0, x1_0=0.0, push_t=0.5, push_dt=0.1, push_f1=10.0)
    assert traj["slack"][-1] > 0  # samples with a slack cable (measured 33)
    raised = int(np.bitwise_or.reduce(traj["status"].astype(int)))
    assert raised & spc.PUSH  # the cables would have to push (and the ring would rise
    assert raised & spc.WORKSPACE  # above the winches under a 10 N push, twice the load's weight)
    assert all(np.all(np.isfinite(traj[f"u{i}"])) for i in (1, 2, 3))
    calm = _run("stabilize", 3.0, t_on=0.0, x1_0=0.0)
    assert calm["slack"][-1] == 0 and int(calm["status"].max()) == 0


def test_where_a_cable_would_push_the_feed_forward_is_clamped_and_elsewhere_untouched():
    """Against the same crane built without the clamp, on the states of the pushed run."""
    from dataclasses import replace

    from jetgen.cranes import build

    unclamped = build(replace(spc.GEOMETRY, name="spidercrane-two-way", pull_only=False))()
    traj = _run("stabilize", 3.0, t_on=0.0, x1_0=0.0, push_t=0.5, push_dt=0.1, push_f1=10.0)
    steps = []
    for system in (CRANE, unclamped):
        ctrl = system.build_controller("jsc")
        steps.append((ctrl, ctrl.step(0.01)))
    scenario = CRANE.scenario("stabilize")
    ref_of_t = ca.Function("ref", [CRANE.t, CRANE.p.vector(CRANE.p.names())],
                           [reference_jets(CRANE, steps[0][0], scenario)])  # fmt: skip
    pv = CRANE.values_vector(VALUES)
    pushing, differ = [], []
    for k in range(len(traj.t)):  # the states of the pushed run as the points to look at
        x = np.array([traj[n][k] for n in CRANE.states])
        z = np.array([traj[n][k] for n in steps[0][0].state_names])
        ref = np.asarray(ref_of_t(traj.t[k], pv)).ravel()
        # the laws before the output limit (V_max far off): the clamp is all that differs
        law = {**VALUES, "V_max": 1e6}
        out = [step.function(x, ref, z, ctrl.parameter_vector(law)) for ctrl, step in steps]
        u = [np.asarray(o[0]).ravel() for o in out]
        pushing.append(int(out[0][2]) & 1 == 1)
        differ.append(np.max(np.abs(u[0] - u[1])) > 1e-9)
    assert 5 < sum(pushing) < len(traj.t) - 5
    assert differ == pushing


def _plant_rates(xp, values):
    plant = CRANE.plants()["winches"]
    f = ca.Function("f", [plant.xp, CRANE.u, CRANE.p.vector(CRANE.p.names()), CRANE.t],
                    [plant.rhs(plant.xp, CRANE.u, CRANE.p, CRANE.t)])  # fmt: skip
    return np.asarray(f(xp, np.zeros(3), CRANE.values_vector(values), 10.0)).ravel()


def test_in_the_plant_a_slack_cable_carries_no_force_and_a_cable_never_pushes():
    plant = CRANE.plants()["winches"]
    values = dict(VALUES, t_on=0.0)
    xp = plant.initial_state({**values, **spc.SWINGING})
    base = _plant_rates(xp, values)
    slack, slacker = xp.copy(), xp.copy()
    slack[5] += 1e-3  # cable 1 paid out 1 mm beyond the distance to the ring: slack
    slacker[5] += 5e-3
    a, b = _plant_rates(slack, values), _plant_rates(slacker, values)
    assert np.array_equal(a[8:13], b[8:13])  # the load and the ring feel no cable 1 at all
    assert np.max(np.abs(a[8:13] - base[8:13])) > 1e-3  # ... which they did when taut
    # taut but slackening faster than its damping can hold: tension zero, not negative
    fast, faster = xp.copy(), xp.copy()
    fast[13] += 10.0  # the winch pays out at 10 m/s
    faster[13] += 20.0
    a, b = _plant_rates(fast, values), _plant_rates(faster, values)
    assert np.array_equal(a[8:13], b[8:13])


def test_a_scheduled_free_fall_and_a_load_beyond_its_cable_are_flagged_not_nan():
    ctrl = CRANE.build_controller("jsc")
    step = ctrl.step(0.01)
    x = np.array([0.0, 0.41, -0.49, 0.0, 0.41, 0, 0, 0, 0, 0])
    ref = np.zeros(15)
    ref[[0, 5, 10]] = spc.CENTRE
    p = ctrl.parameter_vector(VALUES)
    calm = np.zeros(6)
    u, _, status = step.function(x, ref, calm, p)
    assert int(status) == 0
    falling = calm.copy()
    falling[4] = -9.5  # chi3: the load scheduled to fall at 0.97 g
    u, _, status = step.function(x, ref, falling, p)
    assert int(status) & 2 and np.all(np.isfinite(np.asarray(u)))
    beyond = x.copy()
    beyond[3] = 0.4  # the ring measured 0.4 m beside the load on its 0.34 m cable
    u, _, status = step.function(beyond, ref, calm, p)
    assert int(status) & 4 and np.all(np.isfinite(np.asarray(u)))


def _mean_last_second(traj):
    return float(traj["e"][traj.t >= traj.t[-1] - 1].mean())


def test_dfl_is_exact_on_its_own_model_sampled_fast_and_unstable_at_the_laboratorys_100_hz():
    """The baseline is not broken: on the controller's own model at h = 2 ms DFL tracks the
    circle within 0.43 / 0.43 / 0.94 mm RMS (measured).  At the 10 ms of the laboratory the
    same loop is unstable: without a voltage limit it runs away (measured 16 / 20 / 586 m RMS);
    the amplifiers' +-5 V, at which the controller clamps its commands (LIMITED at 17 % of
    the samples), hold it at 11 / 12 / 29 mm, where the JSC tracks 3.8 / 3.8 / 34.7 mm."""
    model = {"plant": "model"}
    fast = prepare(CRANE, "dfl", "circle", model).simulate(period=0.002)
    assert max(rms_last_turns(fast).values()) < 2e-3
    away = prepare(CRANE, "dfl", "circle", {**model, "V_max": 1e6}).simulate()
    assert max(rms_last_turns(away).values()) > 1.0
    held = rms_last_turns(prepare(CRANE, "dfl", "circle", model).simulate())
    jsc = rms_last_turns(prepare(CRANE, "jsc", "circle", model).simulate())
    assert max(jsc.values()) < 0.05
    assert held["x1"] > 2 * jsc["x1"] and held["x2"] > 2 * jsc["x2"]


def test_under_the_winch_friction_the_jsc_holds_the_load_and_dfl_does_not():
    """Section 5.7: the JSC 'improves over ... feedback linearization, especially regarding
    robustness when there is heavy dry friction on the ... winching mechanism'.  Measured on
    the laboratory-like plant at 100 Hz, with friction (without):
    - stabilize, mean |e| over the last second: JSC 13.1 mm (2.0), DFL 38.4 mm (16.2);
    - circle, RMS x1/x2/x3 over the last three turns: JSC 3.3/2.9/21.7 mm (3.6/3.5/34.1),
      DFL 43.8/40.7/76.9 mm (25.6/26.5/47.1).
    DFL is worse without friction too (elastic cables, coil inductance, encoders, 100 Hz);
    the friction then makes it worse still, while the JSC's circle does not feel it."""
    dry, slick = {}, {"u_stick": 0.0}
    runs = {(c, sc, name): prepare(CRANE, c, sc, v).simulate()
            for c in ("jsc", "dfl") for sc in ("stabilize", "circle")
            for name, v in (("dry", dry), ("slick", slick))}  # fmt: skip
    stab = {k[0::2]: _mean_last_second(r) for k, r in runs.items() if k[1] == "stabilize"}
    circle = {k[0::2]: rms_last_turns(r) for k, r in runs.items() if k[1] == "circle"}
    assert stab[("dfl", "dry")] > 2 * stab[("jsc", "dry")]
    for axis in ("x1", "x2", "x3"):
        assert circle[("dfl", "dry")][axis] > 2 * circle[("jsc", "dry")][axis]
    for axis in ("x1", "x2"):
        assert circle[("dfl", "dry")][axis] > 5 * circle[("jsc", "dry")][axis]
        assert circle[("dfl", "dry")][axis] > 1.4 * circle[("dfl", "slick")][axis]
        assert circle[("jsc", "dry")][axis] < 1.2 * circle[("jsc", "slick")][axis]


@pytest.mark.parametrize("variant, cable", [("float", 1e-6), ("fixed", 1e-4)])
def test_in_lockstep_under_friction_the_c_jsc_commands_what_python_does(variant, cable):
    """Two closed loops on the winch plant part where a winch sticks in one and slips in the
    other (a float loop ends 1e-4 m off, README).  In lockstep the C controller sees Python's
    measurements, and on the circle its voltages differ by 6.7e-6 V (float) and 8.0e-4 V
    (fixed) at most, 10 um of cable at kp = 80 V/m: under the issue's 1 mm with margin; the
    status is identical.  ``make long`` runs it for 10 minutes."""
    result = compare(prepare(CRANE, "jsc", "circle"), variant, lockstep=True)
    assert result.lockstep and result.ok  # status identical
    du = max(d.largest for d in result.deviations if d.signal in CRANE.inputs)
    assert 0 < du / VALUES["kp"] < cable


def test_a_scheduled_ring_above_the_workspace_is_flagged_and_its_lengths_held_below_it():
    """Load measured at -0.2 m, at rest, nothing scheduled: the ring would sit L0 above it, at
    +0.14 m, above the winches.  Its length references are those of the ring held z_clear
    under them: read back from the command as du/dkp = L - L_hat."""
    ctrl = CRANE.build_controller("jsc")
    step = ctrl.step(0.01)
    x = np.array([0.05, 0.4, -0.2, 0.05, 0.4, 0, 0, 0, 0, 0])
    ref = np.zeros(15)
    ref[[0, 5, 10]] = x[:3]
    held = np.array([0.05, 0.4, -VALUES["z_clear"]])
    anchors = np.array(spc.ANCHORS)
    L_hat = np.linalg.norm(held - anchors, axis=1)
    L = np.linalg.norm(np.array([0.05, 0.4, -0.2 + VALUES["L0"]]) - anchors, axis=1)
    commands = []
    for kp in (VALUES["kp"], VALUES["kp"] + 1):
        u, _, status = step.function(x, ref, np.zeros(6), ctrl.parameter_vector(
            {**VALUES, "kp": kp}))  # fmt: skip
        assert int(status) & spc.WORKSPACE and np.all(np.isfinite(np.asarray(u)))
        commands.append(np.asarray(u).ravel())
    assert commands[1] - commands[0] == pytest.approx(L - L_hat, abs=1e-9)
    x[2] = -0.49  # the working height: the ring 0.15 m under the winches, nothing flagged
    ref[10] = -0.49
    _, _, status = step.function(x, ref, np.zeros(6), ctrl.parameter_vector(VALUES))
    assert not int(status) & spc.WORKSPACE
