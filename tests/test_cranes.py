"""The Lagrange helper and the crane builder (Definition 5.1, Theorems 5.1-5.2)."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from jetgen import cranes, systems
from jetgen.errors import JetgenError
from jetgen.mechanics import Mechanism
from jetgen.sim import prepare

HAND = systems.get("overhead-crane")
BUILT = cranes.build(cranes.OVERHEAD)()
SPIDER = cranes.build(cranes.SPIDER_DESIGN)()


def _fun(system, expr, *args):
    return ca.Function("f", [*args, system.p.vector(system.p.names())], [expr])


def _pvec(system, **values):
    nominal = {q.name: q.default for q in system.param_table}
    nominal.update(values)
    return np.array([nominal[n] for n in system.p.names()], dtype=float)


def _to_hand(xb, ell=5.0):
    """Builder state (x1, x2, x01, rates) -> hand state (x1, x2, L1, L2, rates)."""
    x1, x2, x01, dx1, dx2, dx01 = xb
    rho = np.hypot(x1 - x01, x2)
    drho = ((x1 - x01) * (dx1 - dx01) + x2 * dx2) / rho
    return np.array([x1, x2, ell - x01, x01 + rho, dx1, dx2, -dx01, dx01 + drho])


def test_a_pendulum_constrained_in_cartesian_coordinates_swings_as_in_its_angle():
    """Constraint (multiplier eliminated by two differentiations) vs minimal coordinate."""
    cart = Mechanism.with_coordinates(["x", "y"], g=9.81)
    cart.point_mass(1.0, cart.q).constrain((cart.q[0] ** 2 + cart.q[1] ** 2 - 4.0) / 2)
    angle = Mechanism.with_coordinates(["th"], g=9.81)
    angle.point_mass(1.0, ca.vertcat(2 * ca.sin(angle.q[0]), -2 * ca.cos(angle.q[0])))
    fc = ca.Function("fc", [ca.vertcat(cart.q, cart.dq)], [cart.rhs(baumgarte=10.0)])
    fa = ca.Function("fa", [ca.vertcat(angle.q, angle.dq)], [angle.rhs()])
    xc, xa, dt = np.array([2 * np.sin(1.0), -2 * np.cos(1.0), 0.0, 0.0]), np.array([1.0, 0.0]), 1e-3
    residual = cart.residual()

    def rk4(f, x):
        k1 = np.asarray(f(x)).ravel()
        k2 = np.asarray(f(x + dt / 2 * k1)).ravel()
        k3 = np.asarray(f(x + dt / 2 * k2)).ravel()
        k4 = np.asarray(f(x + dt * k3)).ravel()
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    for _ in range(3000):  # 3 s
        xc, xa = rk4(fc, xc), rk4(fa, xa)
    assert xc[0] == pytest.approx(2 * np.sin(xa[0]), abs=1e-8)
    assert xc[1] == pytest.approx(-2 * np.cos(xa[0]), abs=1e-8)
    C, dC = (float(v) for v in residual(xc[:2], xc[2:]))
    assert abs(C) < 1e-10 and abs(dC) < 1e-9


def _on_links(planar: bool) -> ca.Function:
    """A cart (x) carrying a winding cable (L, direction a) with a second link (length
    0.7 + 0.1 L, relative angle b) on its end: every kind of term a planar linkage has."""
    mechanism = Mechanism.with_coordinates(["x", "L", "a", "b"], g=9.81, vertical=1)
    x, L, a, b = (mechanism.q[i] for i in range(4))
    base = ca.vertcat(x, 0.3 * x)  # the cart runs up a slope
    masses = ((1.0, [(L, a)]), (0.5, [(L, a), (0.7 + 0.1 * L, a + b)]))
    mechanism.point_mass(2.0, base)
    for mass, links in masses:
        if planar:
            mechanism.point_mass_on_links(mass, links, base)
        else:
            ends = [length * ca.vertcat(ca.cos(angle), ca.sin(angle)) for length, angle in links]
            mechanism.point_mass(mass, base + sum(ends, ca.SX.zeros(2)))
    ddq = ca.SX.sym("ddq", 4)
    return ca.Function("f", [mechanism.q, mechanism.dq, ddq],
                       [mechanism.generalized_force(ddq), mechanism.M, mechanism.rhs()])


def _arm_torques(planar: bool) -> ca.Function:
    mechanism = Mechanism.with_coordinates(["q1", "q2"], g=9.81)
    upper, forearm = (0.4, mechanism.q[0]), (0.3, mechanism.q[0] + mechanism.q[1])
    if planar:
        mechanism.point_mass_on_links(1.0, [upper]).point_mass_on_links(0.5, [upper, forearm])
    else:
        elbow = 0.4 * ca.vertcat(ca.cos(upper[1]), ca.sin(upper[1]))
        hand = elbow + 0.3 * ca.vertcat(ca.cos(forearm[1]), ca.sin(forearm[1]))
        mechanism.point_mass(1.0, elbow).point_mass(0.5, hand)
    ddq = ca.SX.sym("ddq", 2)
    return ca.Function("f", [mechanism.q, mechanism.dq, ddq],
                       [mechanism.generalized_force(ddq)])  # fmt: skip


def test_a_mass_on_links_is_the_point_mass_at_their_end_in_a_third_of_the_operations():
    """The same M(q), b(q, dq) and motion as point_mass at the end of the links, moving base
    and winding cable included; a two-link arm's torques in 59 operations instead of 177 (the
    example arm's fixed step on the M0: 1578 instructions instead of 4342)."""
    planar, point = _on_links(True), _on_links(False)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, dq, ddq = rng.normal(size=4), rng.normal(size=4), rng.normal(size=4)
        for a, b in zip(planar(q, dq, ddq), point(q, dq, ddq), strict=True):
            assert np.asarray(a) == pytest.approx(np.asarray(b), rel=1e-10, abs=1e-10)
    arm, arm_point = _arm_torques(True), _arm_torques(False)
    for _ in range(20):
        q, dq, ddq = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        assert np.asarray(arm(q, dq, ddq)) == pytest.approx(np.asarray(arm_point(q, dq, ddq)),
                                                            rel=1e-12, abs=1e-12)  # fmt: skip
    assert arm.n_instructions() < 0.4 * arm_point.n_instructions()


@pytest.mark.parametrize("links, base, message", [
    ([], (0, 0), "at least one link"),
    (iter([]), (0, 0), "at least one link"),
    ([(1.0, 0.0)], (0, 0, 0), "base of a planar linkage is"),
    ([(1.0, 0.0)], ca.DM([1, 2, 3]), "base of a planar linkage is"),
    ((1.0, 0.0), (0, 0), r"each link .* is a pair \(l, th\), got 1.0"),
    ([(1.0, 0.0, 2.0)], (0, 0), r"is a pair \(l, th\), got \(1.0, 0.0, 2.0\)"),
])  # fmt: skip
def test_a_mass_on_no_link_or_on_a_base_off_the_plane_is_refused(links, base, message):
    with pytest.raises(JetgenError, match=message):
        Mechanism.with_coordinates(["q"]).point_mass_on_links(1.0, links, base)


@pytest.mark.parametrize("base", [(0.5, 0.2), [0.5, 0.2], np.array([0.5, 0.2]),
                                  ca.DM([0.5, 0.2]), ca.DM([[0.5, 0.2]]),
                                  ca.SX([[0.5, 0.2]])])  # fmt: skip
def test_a_fixed_base_of_a_linkage_may_be_written_in_any_of_the_forms_a_vector_takes(base):
    """Numbers, a numpy or CasADi column or row: the same pendulum on links as at its end."""
    forms = []
    for planar in (True, False):
        mechanism = Mechanism.with_coordinates(["th"])
        th = mechanism.q[0]
        if planar:
            mechanism.point_mass_on_links(2.0, (link for link in [(0.7, th)]), base)
        else:
            mechanism.point_mass(2.0, ca.vertcat(0.5 + 0.7 * ca.cos(th), 0.2 + 0.7 * ca.sin(th)))
        forms.append(ca.Function("f", [mechanism.q, mechanism.dq],
                                 [mechanism.rhs(), mechanism.potential]))  # fmt: skip
    for q, dq in ((0.3, -1.2), (2.0, 0.4)):
        (rhs, potential), (rhs_end, potential_end) = forms[0](q, dq), forms[1](q, dq)
        assert np.asarray(rhs) == pytest.approx(np.asarray(rhs_end), rel=1e-12)
        assert float(potential) == pytest.approx(float(potential_end), rel=1e-12)  # its height


def _pendulum(vertical: int, planar: bool, up: int | None = None) -> ca.Function:
    """A 2 kg pendulum of 0.7 m hung at the point 0.5 m across and 0.2 m up, in a mechanism
    whose positions are (horizontal, up) for vertical = 1 and (up, horizontal) for 0."""
    mechanism = Mechanism.with_coordinates(["th"], vertical=vertical)
    th = mechanism.q[0]
    across, height = 0.5 + 0.7 * ca.cos(th), 0.2 + 0.7 * ca.sin(th)
    in_order = (lambda h, v: (v, h)) if vertical % 2 == 0 else (lambda h, v: (h, v))
    if planar:
        mechanism.point_mass_on_links(2.0, [(0.7, th)], in_order(0.5, 0.2), up=up)
    else:
        mechanism.point_mass(2.0, ca.vertcat(*in_order(across, height)))
    return ca.Function("f", [mechanism.q, mechanism.dq], [mechanism.rhs(), mechanism.potential])


@pytest.mark.parametrize("vertical", [0, 1, -1])
def test_a_linkage_base_is_read_in_the_axis_order_of_its_mechanism(vertical):
    """A user whose positions put the up axis first (vertical = 0) gives the base so too:
    the same motion and weight as point_mass at the end of the link, not the base's axes
    swapped (before, the base was (horizontal, up) whatever vertical said)."""
    planar, point = _pendulum(vertical, True), _pendulum(vertical, False)
    for q, dq in ((0.3, -1.2), (2.0, 0.4)):
        (rhs, potential), (rhs_end, potential_end) = planar(q, dq), point(q, dq)
        assert np.asarray(rhs) == pytest.approx(np.asarray(rhs_end), rel=1e-12)
        assert float(potential) == pytest.approx(float(potential_end), rel=1e-12)
    assert float(planar(0.0, 0.0)[1]) == pytest.approx(2.0 * 9.81 * 0.2)  # hung 0.2 m up


def _height_of_base(vertical, base, up=None) -> float:
    """The potential of 2 kg hung on 0.7 m from ``base``, its link level (th = 0)."""
    mechanism = Mechanism.with_coordinates(["th"], vertical=vertical)
    mechanism.point_mass_on_links(2.0, [(0.7, mechanism.q[0])], base, up=up)
    return float(ca.Function("V", [mechanism.q], [mechanism.potential])(0.0)) / (2.0 * 9.81)


def test_a_linkage_base_may_name_its_up_axis_and_a_wrong_one_is_refused():
    """up= overrides the mechanism's vertical; a plane of a 3-D mechanism (vertical 2) is
    (horizontal, up) unless up says otherwise; a numpy integer is an index too; -2, the
    first of two axes but the second of three, asks for up."""
    assert _height_of_base(2, (0.2, 0.5), up=0) == pytest.approx(0.2)
    assert _height_of_base(2, (0.2, 0.5)) == pytest.approx(0.5)
    assert _height_of_base(np.int64(0), (0.2, 0.5)) == pytest.approx(0.2)
    assert _height_of_base(np.int64(1), (0.2, 0.5), up=np.int64(-2)) == pytest.approx(0.2)
    assert _height_of_base(-2, (0.2, 0.5), up=1) == pytest.approx(0.5)
    for up in (2, 1.0, True, "up"):
        with pytest.raises(JetgenError, match=r"up axis of a planar linkage is 0 or 1 .*, got "
                           rf"up={up!r}$"):  # fmt: skip
            _height_of_base(-1, (0, 0), up=up)
    with pytest.raises(JetgenError, match="vertical = -2 is the up axis of a plane's base"):
        _height_of_base(-2, (0, 0))
    with pytest.raises(JetgenError, match=r"a mechanism's vertical is the index of its up "
                       r"axis, got 1.0"):  # fmt: skip
        _height_of_base(1.0, (0, 0))
    with pytest.raises(JetgenError, match=r"base of a planar linkage is \(up, horizontal\)"):
        _height_of_base(0, (0, 0, 0))

def test_the_built_overhead_crane_has_the_hand_described_dynamics():
    fb, fh = _fun(BUILT, BUILT.f, BUILT.x, BUILT.u), _fun(HAND, HAND.f, HAND.x, HAND.u)
    pb, ph = _pvec(BUILT), _pvec(HAND)
    rng = np.random.default_rng(1)
    for _ in range(20):
        xb = np.r_[rng.uniform(0, 4), rng.uniform(-6, -1), rng.uniform(0.5, 4.5),
                   rng.normal(size=3)]  # fmt: skip
        T = rng.normal(size=2) * 20
        ab = np.asarray(fb(xb, T, pb)).ravel()[3:]
        ah = np.asarray(fh(_to_hand(xb), T, ph)).ravel()[4:]
        assert ab[0] == pytest.approx(ah[0], abs=1e-9) and ab[1] == pytest.approx(ah[1], abs=1e-9)
        assert -ab[2] == pytest.approx(ah[2], abs=1e-9)  # trolley x01 = l - L1


def test_the_built_overhead_crane_has_the_hand_described_flat_maps_and_jsc():
    jet_b, jet_h = BUILT.jet.vector, HAND.jet.vector
    phib = _fun(BUILT, ca.vertcat(BUILT.x_of_jet, BUILT.u_of_jet), jet_b)
    phih = _fun(HAND, ca.vertcat(HAND.x_of_jet, HAND.u_of_jet), jet_h)
    cb, ch = BUILT.build_controller("jsc"), HAND.build_controller("jsc")
    pb, ph = _pvec(BUILT), _pvec(HAND)
    rng = np.random.default_rng(2)
    for _ in range(20):
        jet = 0.3 * rng.normal(size=jet_b.numel())
        jet[0], jet[6] = 2.0 + jet[0], -4.0 + jet[6]  # y1, y2 (orders 5: six entries a chain)
        b, h = np.asarray(phib(jet, pb)).ravel(), np.asarray(phih(jet, ph)).ravel()
        assert b[:2] == pytest.approx(h[:2]) and b[2] == pytest.approx(5.0 - h[2])
        assert b[-2:] == pytest.approx(h[-2:], rel=1e-9, abs=1e-9)  # T1, T2
        xb = np.r_[jet[0], jet[6], b[2], jet[1], jet[7], b[5]]
        ref, z = rng.normal(size=10), rng.normal(size=4)
        ub = cb.continuous(xb, ref, z, cb.parameter_vector(_named(BUILT, pb)), 0.01)[0]
        uh = ch.continuous(_to_hand(xb), ref, z, ch.parameter_vector(_named(HAND, ph)), 0.01)[0]
        assert np.asarray(ub).ravel() == pytest.approx(np.asarray(uh).ravel(), rel=1e-9)


def _named(system, pvec):
    return dict(zip(system.p.names(), pvec, strict=True))


def test_the_builder_refuses_a_crane_outside_definition_5_1():
    with pytest.raises(JetgenError, match="needs h = q - d - c = 2"):
        cranes.CraneGeometry("bad", "", q=3, secondary=((0, 0, 0),), main=(0, 0, 1), rail=0.0)
    with pytest.raises(JetgenError, match="q is 2 or 3"):
        cranes.CraneGeometry("bad", "", q=4, secondary=(), main=(0, 0, 0, 0))


def test_the_spidercrane_design_is_flat_and_its_jsc_stabilizes_the_load_and_the_ring():
    """Four cables, no rail: flat output (x1, x2, x3, x03), Theorem 5.2."""
    assert SPIDER.outputs == ("x1", "x2", "x3", "x03") and SPIDER.orders == (3, 3, 3, 1)
    report = SPIDER.check_consistency(values={}, scale=0.2, tol=1e-6)
    assert report.model_residual < 1e-6
    traj = prepare(SPIDER, "jsc", "stabilize").simulate(period=0.01)
    target = {"x1": 0.0, "x2": 0.0, "x3": -3.0, "x03": -1.0}
    assert abs(traj["x3"][0] + 3.5) < 1e-12
    for n, value in target.items():
        assert np.max(np.abs(traj[n][1000:] - value)) < 1e-3  # within 1 mm from 10 s on
    # The cables pull (negative force on their lengths) in the final hanging state.
    assert all(traj[f"T{i}"][-1] < 0 for i in range(1, 5))


# -- a load hanging under the ring, and a user's crane ----------------------------------------
def test_a_load_hanging_under_the_ring_has_no_main_cable_and_no_rail():
    with pytest.raises(JetgenError, match="no main cable"):
        cranes.CraneGeometry("bad", "", q=3, secondary=((0, 0, 0),) * 3, main=(0, 0, 1),
                             hanging=0.3)  # fmt: skip
    with pytest.raises(JetgenError, match="hanging=L0"):
        cranes.CraneGeometry("bad", "", q=3, secondary=((0, 0, 0),) * 3, main=None)


def test_the_readme_crane_is_all_a_user_writes(tmp_path):
    """The README's crane file, as written, through simulate, generate, compare (3 variants)."""
    import re
    import subprocess
    import sys

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = re.search(r"```python\n(# mycrane.py\n.*?)```", readme, flags=re.S).group(1)
    (tmp_path / "mycrane.py").write_text(code)
    jetgen = [sys.executable, "-m", "jetgen"]
    compares = (["compare", "mycrane.py", "--variant", v] for v in ("double", "float", "fixed"))
    for args in (["simulate", "mycrane.py"], ["generate", "mycrane.py"], *compares):
        done = subprocess.run([*jetgen, *args], cwd=tmp_path, capture_output=True, text=True)
        assert done.returncode == 0, (args, done.stderr)
    assert (tmp_path / "generated" / "mycrane" / "jsc" / "fixed").is_dir()
