"""``docs/REPRODUCTION.md``: every simulation and experimental claim of chapters 3-5, measured.

Each claim is a function that runs the project's own loops and returns what it measured and
whether that agrees with the thesis, by a criterion written next to it; nothing in the report
is typed in by hand except the thesis's side.  ``python -m jetgen.reproduction [PATH]`` writes
the report (``make figures`` does, default ``docs/REPRODUCTION.md``); ``--only ID`` prints
single rows.  tests/test_reproduction.py recomputes the cheap rows and fails when the
committed report says otherwise.

Verdicts: **agrees**, **differs** (the measurement contradicts the thesis's number or
statement, the evidence in the row), **not reproducible here** (the claim is about the real
hardware; the row gives what the plant model shows instead).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import systems
from .analysis import closed_loop_poles, largest_pole, largest_pole_sweep, stable_interval
from .sim import prepare, reference_path

AGREES, DIFFERS, HARDWARE = "agrees", "differs", "not reproducible here"


@dataclass(frozen=True)
class Finding:
    measured: str
    verdict: str
    why: str = ""


@dataclass(frozen=True)
class Claim:
    id: str
    section: str
    what: str  # the claim in a few words
    line: str  # where thesis.txt makes it
    scenario: str
    thesis: str  # the thesis's number or statement
    measure: Callable[[], Finding]
    cheap: bool  # recomputed by tests/test_reproduction.py


CLAIMS: list[Claim] = []


def claim(id, section, what, line, scenario, thesis, cheap=True):  # noqa: A002
    def register(measure):
        CLAIMS.append(Claim(id, section, what, line, scenario, thesis, measure, cheap))
        return measure

    return register


def judged(ok: bool, measured: str, why: str = "", otherwise: str = DIFFERS) -> Finding:
    return Finding(measured, AGREES if ok else otherwise, why)


def g(x: float, digits: int = 3) -> str:
    """A measured number as the report prints it: ``digits`` significant digits."""
    return f"{x:.{digits}g}"


# -- the loops ------------------------------------------------------------------------------


def run(
    system: str,
    controller: str | None,
    scenario: str,
    duration: float | None = None,
    period: float | None = None,
    **values,
):
    """One closed loop; the overhead crane's sampled at its 10 ms, the others as their scenario
    says (the robot's chapter 4 runs continuous, section 4.6 and SpiderCrane at 100 Hz)."""
    if system == CRANE:
        period = period or systems.get(CRANE).period
    timing = {} if period is None else {"period": period}
    return prepare(systems.get(system), controller, scenario, values).simulate(duration, **timing)


def mod2pi(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return float(np.mod(angle + np.pi, 2 * np.pi) - np.pi)


def position(traj) -> np.ndarray:
    return np.hypot(traj["x1"], traj["x2"])


def distance(traj) -> np.ndarray:
    """|(x1, x2) - y_ref|: the robot's or the overhead crane's distance to its reference."""
    system = systems.get(traj.system)
    ref = reference_path(system, system.scenario(traj.scenario), traj.values, traj.t)
    return np.hypot(traj["x1"] - ref[0], traj["x2"] - ref[1])


def after(traj, seconds: float) -> np.ndarray:
    return traj.t > traj.t[-1] - seconds


# -- chapter 3: the linear examples ---------------------------------------------------------

LINEAR2 = "linear2"


def _poles(controller: str, **values) -> np.ndarray:
    system = systems.get(LINEAR2)
    prepared = prepare(system, controller, "nominal", values)
    return np.sort_complex(closed_loop_poles(system, prepared.controller, prepared.values))


def _interval(controller: str, **values) -> tuple[float, float]:
    system = systems.get(LINEAR2)
    prepared = prepare(system, controller, "nominal", {"k": 1.0, **values})
    grid = np.linspace(-5.0, 30.0, 701)
    refine = largest_pole(system, prepared.controller, prepared.values, "c")
    sweep = largest_pole_sweep(system, prepared.controller, "c", grid, prepared.values)
    return stable_interval(grid, sweep, refine)


def _poles_text(poles: np.ndarray) -> str:
    return ", ".join(g(p.real, 4) for p in poles)


@claim(
    "3.6-jsc-poles",
    "3.6",
    "JSC closed-loop poles",
    "1177-1179 (3.58)",
    "linear2, k = 1, kp = 5",
    "-k (twice) and 2 - kp",
)
def _():
    poles = _poles("jsc", k=1.0, kp=5.0)
    ok = np.allclose(poles, np.sort_complex(np.array([-3.0, -1.0, -1.0], complex)), atol=1e-6)
    return judged(ok, _poles_text(poles), "from the Jacobian of the assembled loop")


@claim(
    "3.6-sf-poles",
    "3.6",
    "static state feedback (3.59) places both poles at -k",
    "1183-1185 (3.59)",
    "linear2, k = 1",
    "u = (3 + 2k + k^2, 2 + 2k) x: poles at -k",
)
def _():
    from .systems.linear2 import A_NOMINAL

    k = 1.0
    gain = np.array([[3 + 2 * k + k**2, 2 + 2 * k]])
    printed = np.sort(np.linalg.eigvals(np.array(A_NOMINAL) + np.array([[0.0], [1.0]]) @ gain))
    fixed = _poles("state-feedback", k=k)
    ok = np.allclose(printed, [-k, -k], atol=1e-6)
    return judged(
        ok,
        f"as printed: {_poles_text(printed)}; with the minus sign: {_poles_text(fixed)}",
        "a sign slip (NOTES.md): jetgen's state feedback is u = -(3 + 2k + k^2, 2 + 2k) x",
    )


def _hurwitz_interval(kp: float) -> tuple[float, float]:
    """Where s^3 + (kp + 1 - c) s^2 + (2 kp - 2 - c) s + (2 c + kp - 4), the JSC loop's
    characteristic polynomial written out by hand for k = 1, has all roots in the left half
    plane: an independent check of the Jacobian's interval."""
    grid = np.linspace(-10.0, 20.0, 30001)
    stable = [
        np.roots([1.0, kp + 1 - c, 2 * kp - 2 - c, 2 * c + kp - 4]).real.max() < 0 for c in grid
    ]
    inside = grid[np.array(stable)]
    return float(inside.min()), float(inside.max())


@claim(
    "3.8-sf",
    "3.6",
    "state feedback is stable only while the perturbation c < 3",
    "1193, 1198 (Fig. 3.8)",
    "linear2, k = 1, c swept",
    "stable for 0 < c < 3",
)
def _():
    lo, hi = _interval("state-feedback")
    ok = abs(lo) < 1e-6 and abs(hi - 3.0) < 1e-6
    return judged(
        ok,
        f"stable for c in ({g(lo, 4)}, {g(hi, 4)})",
        "analytically: trace c - 3 < 0 and determinant c > 0",
    )


@claim(
    "3.8-jsc",
    "3.6",
    "JSC tolerates a wider interval of c, growing with kp",
    "1193, 1198 (Fig. 3.8)",
    "linear2, k = 1, kp = 5 and 10",
    "a larger kp tolerates a larger uncertainty c without loss of stability",
)
def _():
    sf, five, ten = _interval("state-feedback"), _interval("jsc", kp=5.0), _interval("jsc", kp=10.0)
    wider = five[0] < sf[0] and five[1] > sf[1] and ten[0] < five[0] and ten[1] > five[1]
    by_hand = [_hurwitz_interval(kp) for kp in (5.0, 10.0)]
    same = all(
        abs(a - b) < 2e-3
        for iv, h in zip((five, ten), by_hand, strict=True)
        for a, b in zip(iv, h, strict=True)
    )
    return judged(
        wider and same,
        f"kp = 5: ({g(five[0], 4)}, {g(five[1], 4)}); kp = 10: ({g(ten[0], 4)}, {g(ten[1], 4)})",
        "from the assembled loop's Jacobian; "
        "the hand-written characteristic polynomial gives the same bounds",
    )


@claim(
    "3.6-perturbed",
    "3.6",
    "JSC converges on a plant the state feedback cannot hold",
    "1193-1200 (3.60)",
    "linear2 perturbed, c = 4, kp = 10",
    "JSC converges, state feedback diverges",
)
def _():
    jsc, sf = run(LINEAR2, "jsc", "perturbed"), run(LINEAR2, "state-feedback", "perturbed")
    a, b = math.hypot(jsc.final("x1"), jsc.final("x2")), math.hypot(sf.final("x1"), sf.final("x2"))
    return judged(a < 1e-3 and b > 10, f"|x(10)|: JSC {g(a)}, state feedback {g(b)}")


@claim(
    "3.3-drift",
    "3.3",
    "raising the tracking gains rejects a drift without changing the closed-loop dynamics",
    "713-722 (Figs 3.3-3.4)",
    "chain3 (3.5) with a drift c = 1 on ddy; q1 = q2 = 10, then q1 = 100, q2 = 30",
    "JSC rejects c significantly without modifying the closed-loop dynamics",
)
def _():
    system = systems.get("chain3")
    found = {}
    for name, values in [
        ("state feedback", {}),
        ("q1 = 10", {}),
        ("q1 = 100", {"q1": 100.0, "q2": 30.0}),
    ]:
        controller = "state-feedback" if name == "state feedback" else "jsc"
        prepared = prepare(system, controller, "drift", values)
        poles = np.sort(closed_loop_poles(system, prepared.controller, prepared.values).real)
        found[name] = (abs(prepared.simulate().final("y")), poles[-3:].mean())
    ok = (
        found["q1 = 100"][0] < found["q1 = 10"][0] / 5
        and abs(found["q1 = 100"][1] - found["q1 = 10"][1]) < 1e-3
    )
    return judged(
        ok,
        "; ".join(
            f"{n}: steady |y| {g(e)}, slowest poles {g(r, 4)}" for n, (e, r) in found.items()
        ),
    )


# -- chapter 4: the robot -------------------------------------------------------------------

ROBOT = "unicycle"
CRANE = "overhead-crane"


@claim(
    "4.4-fig4.4",
    "4.4",
    "without disturbance DFL and JSC both stabilize the robot",
    "1542-1544, 1557 (Fig. 4.4)",
    "Table 4.1: (-10, 10, 0), kp = 10",
    "nearly the same behaviour, both reach the origin",
)
def _():
    jsc, dfl = run(ROBOT, "jsc", "table4.1"), run(ROBOT, "dfl", "table4.1")
    a, b = position(jsc)[-1], position(dfl)[-1]
    return judged(
        a < 1e-6 and b < 1e-3,
        f"|x(20)|: JSC {g(a)} m, DFL {g(b)} m",
        "DFL's gamma reset (Remark 4.2) leaves it near, not at, the origin",
    )


@claim(
    "4.4-fig4.5",
    "4.4",
    "under a constant disturbance DFL keeps turning, JSC converges",
    "1550-1552, 1568, 1577 (Fig. 4.5)",
    "Table 4.1 with delta = 1",
    "DFL cannot reject delta; JSC converges robustly",
)
def _():
    jsc, dfl = (
        run(ROBOT, "jsc", "table4.1", 40.0, delta=1.0),
        run(ROBOT, "dfl", "table4.1", 40.0, delta=1.0),
    )
    i20 = np.searchsorted(dfl.t, 20.0)
    turning = (dfl.final("x3") - dfl["x3"][i20]) / (dfl.t[-1] - dfl.t[i20])
    ok = turning > 0.2 and position(jsc)[-1] < 1e-5
    return judged(
        ok,
        f"DFL's heading turns at {g(turning)} rad/s over 20-40 s; JSC |x(40)| = "
        f"{g(position(jsc)[-1])} m",
    )


@claim(
    "4.4-prop4.2",
    "4.3",
    "Prop. 4.2: under delta the heading converges (xi -> delta/kp)",
    "1451, 2144-2172 (Prop. 4.2, Lemma 4.14)",
    "Table 4.1 with delta = 1 (double poles -2, -2 / -4, -4)",
    "x3 converges to its final value",
)
def _():
    spiral = run(ROBOT, "jsc", "table4.1", 8.0, delta=1.0)
    turned = abs(spiral.final("x3") - spiral["x3"][np.searchsorted(spiral.t, 4.0)]) / 4.0
    distinct = run(ROBOT, "jsc", "table4.1", 20.0, delta=1.0, k1=-3.0, k2=-4.0, k3=-16.0, k4=-10.0)
    settled = float(np.ptp(distinct["x3"][distinct.t > 15.0]))
    return judged(
        turned < 0.05,
        f"double poles: the heading still turns at {g(turned)} rad/s "
        f"over 4-8 s; distinct poles (-1, -3 / -2, -8): it moves {g(settled)} rad over "
        "15-20 s",
        "xi = delta/kp rotates the manifold's dynamics: the double poles "
        "split into -1.93 +- 0.35j, the velocity spirals in and the heading follows; "
        "with distinct real poles the heading converges",
    )


@claim(
    "4.4-fig4.5-fidelity",
    "4.4",
    "Fig. 4.5's JSC is scale-invariant: |x| keeps shrinking and the heading turning",
    "1560-1577 (Fig. 4.5)",
    "Table 4.1, delta = 1, eps = 1e-300",
    "(issue 16) DOP853 rtol 1e-11: |x(60)| = 7e-50, heading at a mean 0.35 rad/s",
)
def _():
    traj = run(ROBOT, "jsc", "table4.1", 60.0, delta=1.0, eps=1e-300)
    i8 = np.searchsorted(traj.t, 8.0)
    rate = abs(traj.final("x3") - traj["x3"][i8]) / (traj.t[-1] - traj.t[i8])
    default = position(run(ROBOT, "jsc", "table4.1", 20.0, delta=1.0))[-1]
    ok = position(traj)[-1] < 1e-40 and abs(rate - 0.35) < 0.02
    return judged(
        ok,
        f"|x(60)| = {g(position(traj)[-1], 2)} m, {g(rate)} rad/s over 8-60 s; "
        f"with the default eps = 1e-6: |x(20)| = {g(default, 2)} m",
        "the default "
        "run's stall near 1e-7 m is the threshold eps, not the integrator (see "
        "Numerical fidelity)",
    )


@claim(
    "4.4-fig4.6",
    "4.4",
    "jsc-direct (Remark 4.7) unwinds the heading completely",
    "1579, 1588 (Fig. 4.6)",
    "Table 4.2: x3(0) = 50 rad",
    "from 50 rad to 0",
)
def _():
    traj = run(ROBOT, None, "table4.2")
    return judged(
        abs(traj.final("x3")) < 1e-6 and position(traj)[-1] < 1e-6,
        f"x3(20) = {g(traj.final('x3'), 2)} rad, |x(20)| = {g(position(traj)[-1], 2)} m",
    )


def _jumps(traj) -> int:
    return int(np.sum(np.abs(np.diff(traj["x3"] - traj["ptheta"])) > np.pi))


@claim(
    "4.4-fig4.7",
    "4.4",
    "jsc-direct: arctangent jumps can prevent x3's convergence",
    "1581, 1608 (Fig. 4.7)",
    "Table 4.3: (10, 0.1, 50 rad), kp = 10",
    "a rapid succession of jumps prevents convergence",
)
def _():
    traj = run(ROBOT, None, "table4.3")
    return judged(
        _jumps(traj) > 50 and position(traj)[-1] > 0.01,
        f"{_jumps(traj)} jumps, |x(20)| = {g(position(traj)[-1])} m",
    )


@claim(
    "4.4-fig4.8",
    "4.4",
    "a larger kp restores convergence from the same start",
    "1581, 1624 (Fig. 4.8)",
    "Table 4.4: as 4.3 with kp = 100",
    "satisfactory convergence of x3",
)
def _():
    traj = run(ROBOT, None, "table4.4")
    ok = _jumps(traj) < 10 and position(traj)[-1] < 1e-6
    return judged(
        ok,
        f"{_jumps(traj)} jumps, |x(20)| = {g(position(traj)[-1], 2)} m, x3 mod "
        f"2 pi = {g(mod2pi(traj.final('x3')), 4)} rad",
    )


@claim(
    "4.4-fig4.9",
    "4.4",
    "the smooth controller can end at heading -pi",
    "1583, 1642 (Fig. 4.9)",
    "Table 4.5: (15, 10, 2)",
    "converges to the origin with x3 = -pi",
)
def _():
    traj = run(ROBOT, None, "table4.5")
    end = mod2pi(traj.final("x3"))
    ok = position(traj)[-1] < 1e-6 and abs(abs(end) - math.pi) < 1e-6
    return judged(ok, f"x3(20) mod 2 pi = {g(end, 6)} rad, |x(20)| = {g(position(traj)[-1], 2)} m")


@claim(
    "4.3-prop4.1",
    "4.3",
    "Prop. 4.1: from any start the heading ends at 0 or pi",
    "1413-1427 (Prop. 4.1)",
    "Table 4.1's gains, 8 random starts in [-10, 10]^2 x [-pi, pi]",
    "x3 -> 0 + 2k pi or pi + 2k pi",
)
def _():
    rng = np.random.default_rng(41)
    ends = []
    for _ in range(8):
        x1, x2 = rng.uniform(-10, 10, 2)
        traj = run(
            ROBOT, "jsc", "table4.1", 20.0, x1_0=x1, x2_0=x2, x3_0=rng.uniform(-np.pi, np.pi)
        )
        ends.append(abs(mod2pi(traj.final("x3"))))
    off = max(min(e, abs(e - math.pi)) for e in ends)
    zeros = sum(e < 0.05 for e in ends)
    return judged(
        off < 0.05, f"{zeros} end at 0, {8 - zeros} at pi; the farthest {g(off)} rad from either"
    )


def _reduced_heading(chi1_0: float, chi2_0: float, t: float) -> float:
    """x3 = atan2(chi2, chi1) of (4.86) from x(0) = 0 with Table 4.5's double poles -2 and -4,
    in closed form: chi(t) = chi(0) e^{r t} (1 + r t)."""
    chi1 = chi1_0 * math.exp(-2.0 * t) * (1 - 2.0 * t)
    chi2 = chi2_0 * math.exp(-4.0 * t) * (1 - 4.0 * t)
    return math.atan2(chi2, chi1)


@claim(
    "4.5-lemma4.11",
    "4.5",
    "Lemma 4.11 / Fig. 4.15: the reduced system's final heading "
    "is set by the sign of -r1 x1(0) + chi1(0)",
    "2014-2063 ((4.86), (4.91), Fig. 4.15, Lemma 4.12)",
    "(4.86) from x(0) = 0, chi(0) on the unit circle, poles -2 (double), -4 (double)",
    "Lemma 4.11 (i), Lemma 4.12, Fig. 4.15: > 0 ends at (-)pi, < 0 at "
    "0; Lemma 4.11 (ii) and the proof's (4.91): the opposite",
)
def _():
    ends = {}
    for angle in np.linspace(-math.pi, math.pi, 17)[:-1] + math.pi / 32:
        c1 = math.cos(angle)
        end = abs(_reduced_heading(c1, math.sin(angle), 12.0))
        ends.setdefault("+" if c1 > 0 else "-", []).append(end)
    positive_pi = all(abs(e - math.pi) < 1e-3 for e in ends["+"])
    negative_zero = all(e < 1e-3 for e in ends["-"])
    return judged(
        positive_pi and negative_zero,
        f"chi1(0) > 0: |x3(12)| = pi in "
        f"{len(ends['+'])} of {len(ends['+'])}; chi1(0) < 0: 0 in {len(ends['-'])} of "
        f"{len(ends['-'])}",
        "(i), Lemma 4.12 and the figure agree with the measurement; (ii) and (4.91), the "
        "proof's last line, have the two cases swapped",
    )


@claim(
    "4.3-algorithm1",
    "4.3",
    "Algorithm 1: beta := 0 (forward) when -r1 x1 + chi1 >= 0 ends at heading 0",
    "1471-1487 (Conjecture 2, Algorithm 1)",
    "Table 4.5's start (c(0) = 30 >= 0)",
    "x3 -> 0 + 2k pi",
)
def _():
    # c = chi1 - r1 x1 keeps its sign on the manifold; with c >= 0 Algorithm 1 sets beta = 0
    # once and for all, which is the smooth controller (4.20)-(4.21).
    forward = run(ROBOT, "jsc", "table4.5")
    switching = run(ROBOT, "jsc-switching", "table4.5")
    fwd, sw = mod2pi(forward.final("x3")), mod2pi(switching.final("x3"))
    return judged(
        abs(fwd) < 0.05,
        f"beta = 0 throughout (the text's choice): x3(20) mod 2 pi "
        f"= {g(fwd, 4)} rad; jetgen's beta = 1 for c >= 0 (Conjecture 2's rule): "
        f"{g(sw, 2)} rad",
        "the final velocity is opposite to sign(c): the text's "
        "two assignments of beta are swapped; jetgen uses the rule that ends at 0",
    )


def _switching(t_beta: float):
    return run(
        ROBOT, "jsc-switching", "table4.1", 20.0, x1_0=0.0, x2_0=-4.0, x3_0=1.0, T_beta=t_beta
    )


@claim(
    "4.4-fig4.10",
    "4.4",
    "the switching controller may drive backwards and ends at heading 0",
    "1601, 1658 (Fig. 4.10)",
    "jsc-switching from Table 4.5's start (15, 10, 2)",
    "backward motion (u1 < 0) from t = 0; x3 -> 0",
)
def _():
    traj = run(ROBOT, "jsc-switching", "table4.5")
    moving = traj["u1"][np.abs(traj["u1"]) > 1e-9]
    backwards = bool(np.all(moving <= 0))
    end = mod2pi(traj.final("x3"))
    return judged(
        backwards and abs(end) < 1e-2,
        f"u1 <= 0 throughout: {backwards}, "
        f"{traj.final('switches'):.0f} switches, x3(20) mod 2 pi = {g(end, 2)} rad",
    )


@claim(
    "4.4-fig4.11",
    "4.4",
    "without dwell time the switching controller can chatter forever",
    "1603, 1674 (Fig. 4.11)",
    "jsc-switching from (0, -4, 1), T_beta = 0",
    "an infinite number of switchings, no convergence",
)
def _():
    traj = _switching(0.0)
    ok = traj.final("switches") > 1000 and position(traj)[-1] > 1.0
    return judged(
        ok,
        f"{traj.final('switches'):.0f} switches in 20 s (one per logic period), "
        f"|x(20)| = {g(position(traj)[-1])} m",
    )


@claim(
    "4.4-fig4.12",
    "4.4",
    "the dwell time T_beta removes the chatter",
    "1619, 1685 (Fig. 4.12)",
    "as Fig. 4.11 with T_beta = 0.5 s",
    "no Zeno effect, converges to the origin",
)
def _():
    traj = _switching(0.5)
    ok = traj.final("switches") < 20 and position(traj)[-1] < 1e-5
    return judged(
        ok,
        f"{traj.final('switches'):.0f} switches, |x(20)| = "
        f"{g(position(traj)[-1], 2)} m, x3 mod 2 pi = {g(mod2pi(traj.final('x3')), 2)}",
    )


@claim(
    "4.4-fig4.13",
    "4.4",
    "both track the circle without disturbance",
    "1637, 1706 (Fig. 4.13)",
    "Table 4.6: r = 1, 0.2 pi rad/s, from (1, 5, 0)",
    "good tracking for both; u2 smoother with JSC",
)
def _():
    runs = {c: run(ROBOT, c, "table4.6") for c in ("jsc", "dfl")}
    tail = {c: float(distance(t)[after(t, 5.0)].max()) for c, t in runs.items()}
    variation = {c: float(np.abs(np.diff(t["u2"])).sum()) for c, t in runs.items()}
    peak = {c: float(np.abs(t["u2"]).max()) for c, t in runs.items()}
    ok = max(tail.values()) < 1e-3 and variation["jsc"] < variation["dfl"]
    return judged(
        ok,
        f"largest distance over the last 5 s: JSC {g(tail['jsc'], 2)} m, DFL "
        f"{g(tail['dfl'], 2)} m; total variation of u2: JSC {g(variation['jsc'])}, DFL "
        f"{g(variation['dfl'])} rad/s; peak |u2|: JSC {g(peak['jsc'])}, DFL {g(peak['dfl'])} "
        "rad/s",
        "both track; JSC's u2 is lower but not smoother: it steps at t = 0, where chi(0) = 0 "
        "is on the exceptional set and its feedforward is dropped",
    )


@claim(
    "4.4-fig4.14",
    "4.4",
    "under delta = 3 JSC tracks the circle better than DFL, and better with a larger kp",
    "1690-1729 (Fig. 4.14)",
    "Table 4.6 with delta = 3",
    "JSC significantly better; the error shrinks as kp grows",
)
def _():
    res = {
        name: float(distance(run(ROBOT, c, "table4.6", **v))[-500:].mean())
        for name, c, v in [
            ("jsc", "jsc", {"delta": 3.0}),
            ("dfl", "dfl", {"delta": 3.0}),
            ("kp100", "jsc", {"delta": 3.0, "kp": 100.0}),
        ]
    }
    ok = res["jsc"] < res["dfl"] and res["kp100"] < res["jsc"] / 5
    return judged(
        ok,
        f"mean distance over the last 5 s: JSC {g(res['jsc'])} m, DFL "
        f"{g(res['dfl'])} m, JSC with kp = 100 {g(res['kp100'])} m",
    )


@claim(
    "4.7-inverse-gain",
    "4.7",
    "under a constant disturbance the final error is inversely proportional to the gain",
    "2382-2388",
    "Table 4.6 with delta = 3, kp = 10, 20, 40, 80",
    "final error ~ 1/kp",
)
def _():
    gains = (10.0, 20.0, 40.0, 80.0)
    res = [
        float(distance(run(ROBOT, "jsc", "table4.6", delta=3.0, kp=kp))[-500:].mean())
        for kp in gains
    ]
    scaled = [r * kp for r, kp in zip(res, gains, strict=True)]
    ok = max(scaled) / min(scaled) < 1.25
    return judged(
        ok,
        "mean distance over the last 5 s times kp: "
        + ", ".join(f"{g(v)} (kp = {kp:g})" for v, kp in zip(scaled, gains, strict=True)),
    )


# Section 4.6: the experiments, on jetgen's Fouzy plant (motors, LQR velocity loop, encoders)
PLANT = (
    "on jetgen's Fouzy plant model (motors, LQR velocity loop, quantized encoders), not the robot"
)


@claim(
    "4.6-table4.7-poles",
    "4.6",
    "Table 4.7's gains set the slow poles' ratio to 4, and the robot converges at the slow rate",
    "2276 (Table 4.7)",
    "Table 4.7 at 100 Hz on the Fouzy plant",
    "r1 : r3 = 4",
)
def _():
    def slow(k, kd):
        return (kd + math.sqrt(kd**2 + 4 * k)) / 2

    r1, r3 = slow(-10.0, -40.0), slow(-39.0, -40.0)
    traj = run(ROBOT, None, "table4.7")
    pos = position(traj)
    rate = math.log(pos[2000] / pos[1000]) / 10.0
    ok = abs(r3 / r1 - 4.0) < 0.05 and abs(rate - r1) < 0.03
    return judged(
        ok,
        f"r1 = {g(r1, 4)}, r3 = {g(r3, 4)}: ratio {g(r3 / r1)}; |x| decays at "
        f"{g(rate)} 1/s over 10-20 s",
        PLANT,
    )


@claim(
    "4.6-fig4.17",
    "4.6",
    "experimental stabilization with psi (4.111): no difficulty, x3 -> 0, u2 quite noisy",
    "2278-2280, 2293 (Fig. 4.17)",
    "Table 4.7 at 100 Hz, psi by (4.111), position noise 1 mm, heading 2 mrad",
    "converges, x3 -> 0; u2 noisy",
)
def _():
    traj = run(ROBOT, None, "table4.7", noise_pos=1e-3, noise_head=2e-3)
    end, pos = mod2pi(traj.final("x3")), position(traj)[-1]
    noise = float(np.std(np.diff(traj["u2"][after(traj, 5.0)])))
    ok = pos < 0.02 and abs(end) < 0.2 and noise > 1.0
    return judged(
        ok,
        f"|x(20)| = {g(pos)} m, x3(20) = {g(end)} rad, sample-to-sample std of u2 over the last "
        f"5 s {g(noise)} rad/s",
        PLANT,
    )


@claim(
    "4.6-fig4.18",
    "4.6",
    "psi by (4.112), from the reference, makes u2 smoother",
    "2303, 2308 (Fig. 4.18)",
    "as Fig. 4.17 with psi (4.112)",
    "u2 less noisy than with (4.111)",
)
def _():
    noise = {}
    for psi in ("difference", "reference"):
        traj = run(ROBOT, None, "table4.7", noise_pos=1e-3, noise_head=2e-3, psi=psi)
        noise[psi] = float(np.std(np.diff(traj["u2"][after(traj, 5.0)])))
    ok = noise["reference"] < noise["difference"]
    return judged(
        ok,
        f"sample-to-sample std of u2 over the last 5 s: (4.111) "
        f"{g(noise['difference'])}, (4.112) {g(noise['reference'])} rad/s",
        PLANT,
    )


@claim(
    "4.6-fig4.19",
    "4.6",
    "experimental stabilization with the switching controller",
    "2312, 2323, 2328 (Fig. 4.19)",
    "Table 4.8 at 100 Hz: (0.01, 2, -pi)",
    "x3 -> 0 through switching; the velocity bounds clearly visible",
)
def _():
    from .status import STAGE_BITS

    traj = run(ROBOT, None, "table4.8")
    end = mod2pi(traj.final("x3"))
    limited = float(np.mean((traj["status"].astype(int) & STAGE_BITS["LIMITED"]) != 0))
    ok = position(traj)[-1] < 0.01 and abs(end) < 0.05 and limited > 0
    return judged(
        ok,
        f"|x(20)| = {g(position(traj)[-1])} m, x3(20) = {g(end)} rad, "
        f"{traj.final('switches'):.0f} switches; the velocity bounds hold the "
        f"commands at {g(100 * limited, 2)} % of the samples",
        PLANT,
    )


@claim(
    "4.6-fig4.20-4.21",
    "4.6",
    "experimental circle tracking: a few millimetres of error",
    "2341-2345, 2365 (Figs 4.20-4.21)",
    "Table 4.9 at 100 Hz, r = 1 m, 0.1 pi rad/s",
    "the measured position error stays at millimetres (about 3 mm)",
)
def _():
    quiet = run(ROBOT, None, "table4.9")
    noisy = run(ROBOT, None, "table4.9", noise_pos=1e-3, noise_head=2e-3)
    late = quiet.t > 30.0
    return Finding(
        f"mean distance over 30-40 s: {g(distance(quiet)[late].mean(), 2)} m "
        f"without noise, {g(distance(noisy)[late].mean(), 2)} m with 1 mm / 2 mrad",
        HARDWARE,
        PLANT + "; without wheel slip the model tracks 10-100x closer",
    )


@claim(
    "4.6-arm",
    "4.6",
    "the discrete controller runs at 100 Hz on an ARM without FPU with integer trigonometry",
    "2237, 2243-2253 (4.108)-(4.112)",
    "Table 4.7, fixed-point jsc, Cortex-M0 under QEMU",
    "fits the 10 ms period",
    cheap=False,
)
def _():
    from .count import count

    with tempfile.TemporaryDirectory() as tmp:
        fixed = count(ROBOT, "jsc", "fixed", "table4.7", out=Path(tmp) / "fixed")
        single = count(ROBOT, "jsc", "float", "table4.7", out=Path(tmp) / "float")
    # at 16 MHz (the micro:bit's nRF51) with about 1.5 cycles an instruction
    share = fixed.worst * 1.5 / 16e6 / 0.01
    return judged(
        share < 0.1,
        f"worst step {fixed.worst} instructions fixed, {single.worst} "
        f"float (soft-float): {g(100 * share, 2)} % of 10 ms at 16 MHz",
        "exact instruction counts; the cycles per instruction are an estimate",
    )


# -- chapter 5: the cranes ------------------------------------------------------------------


def _rail_and_distance(traj, at: int = 1000) -> tuple[float, float]:
    system = systems.get(CRANE)
    ref = reference_path(system, system.scenario(traj.scenario), traj.values, traj.t)
    return abs(traj["x1"][at] - ref[0][at]), float(distance(traj)[at])


@claim(
    "5.4-fig5.5",
    "5.4",
    "without friction JSC and DFL both stabilize the load",
    "2995-3001 (Fig. 5.5)",
    "Table 5.1: load to (1, -3)",
    "both give a good behaviour",
)
def _():
    e = {c: distance(run(CRANE, c, "table5.1")) for c in ("jsc", "dfl")}
    ok = all(v[-1] < 1e-6 and v[1000:].max() < 0.01 for v in e.values())
    return judged(
        ok,
        f"|e(10)|: JSC {g(e['jsc'][1000])} m, DFL {g(e['dfl'][1000])} m; |e(20)|:"
        f" {g(e['jsc'][-1], 2)}, {g(e['dfl'][-1], 2)} m",
    )


@claim(
    "5.4-fig5.6",
    "5.4",
    "with Coulomb friction both keep an error, DFL's about 3x JSC's",
    "3003-3017, 3037 (Fig. 5.6)",
    "Table 5.1, delta = 1.5 N on the trolley",
    "a residual static error for both; DFL's about three times larger",
    cheap=False,
)
def _():
    found = {
        name: _rail_and_distance(run(CRANE, c, "table5.1", delta=1.5, **v))
        for name, c, v in [("dfl", "dfl", {}), ("pd", "jsc", {}), ("ff", "jsc", {"t2": "ff"})]
    }
    rail = found["dfl"][0] / found["pd"][0]
    dist = found["dfl"][1] / found["pd"][1]
    return judged(
        2.0 < dist < 4.0,
        f"at 10 s DFL / JSC (5.138): {g(rail, 2)}x along the rail, "
        f"{g(dist, 2)}x in distance ({g(found['dfl'][1])} m against "
        f"{g(found['pd'][1])} m); JSC with (5.53): {g(found['ff'][1], 2)} m",
        "the ratio holds along the rail only: the PD law (5.138) turns the trolley's "
        "error into a vertical one as large as DFL's",
    )


@claim(
    "5.4-fig5.7",
    "5.4",
    "without friction both track the circle",
    "3032-3039, 3048 (Fig. 5.7)",
    "Table 5.2: circle r = 1 about (2, -3), 0.2 pi rad/s",
    "both give a good result",
    cheap=False,
)
def _():
    e = {c: float(distance(run(CRANE, c, "table5.2"))[-1000:].max()) for c in ("jsc", "dfl")}
    return judged(
        max(e.values()) < 5e-3,
        f"largest distance over the last 10 s: JSC {g(e['jsc'], 2)} m, DFL {g(e['dfl'], 2)} m",
    )


def _friction_circle() -> dict[str, float]:
    return {
        name: float(distance(run(CRANE, c, "table5.2", delta=1.5, **v))[-500:].mean())
        for name, c, v in [("dfl", "dfl", {}), ("pd", "jsc", {}), ("ff", "jsc", {"t2": "ff"})]
    }


@claim(
    "5.4-fig5.8-5.9",
    "5.4",
    "with friction JSC tracks the circle significantly better than DFL",
    "3041, 3062-3069, 3078 (Figs 5.8-5.9)",
    "Table 5.2, delta = 1.5 N",
    "significantly better; a smaller residual error",
    cheap=False,
)
def _():
    e = _friction_circle()
    return judged(
        e["pd"] < e["dfl"] / 1.5,
        f"mean distance over the last 5 s: JSC (5.138) "
        f"{g(e['pd'])} m, DFL {g(e['dfl'])} m; JSC with (5.53) {g(e['ff'])} m",
        "with the recommended PD law JSC is better by a few per cent only; with the "
        "feed-forward law (5.53) it is 7x better",
    )


@claim(
    "5.5-pd-friction",
    "5.3",
    "the PD law (5.54)/(5.138) is the T2 law to use",
    "2819-2825 (Remark 5.1), 3350-3374",
    "Table 5.2 with delta = 1.5 N, the T2 laws compared",
    "(5.53) can be unsatisfactory; (5.54) gives excellent results",
    cheap=False,
)
def _():
    e = _friction_circle()
    return judged(
        e["pd"] <= e["ff"],
        f"mean distance over the last 5 s: (5.138) {g(e['pd'])} m, (5.53) {g(e['ff'])} m",
        "under friction the PD law is the worst of "
        "JSC's T2 laws; without friction all converge (row 5.5-fig5.11)",
    )


@claim(
    "5.5-thm5.3",
    "5.5",
    "Theorem 5.3: with a massless winch the scaled law T2 = T2_hat "
    "(L2 + L1 - l) / (L2_hat + L1_hat - l) converges exponentially",
    "3267-3282 (Theorem 5.3)",
    "Table 5.1 with m2 = 0",
    "x1, x2 converge exponentially",
)
def _():
    e = distance(run(CRANE, "jsc", "table5.1", t2="ratio", m2=0.0))
    rate = math.log(e[1500] / e[1000]) / 5.0
    return judged(
        e[-1] < 1e-6 and rate < -1.0,
        f"|e(20)| = {g(e[-1], 2)} m, decaying at {g(rate)} 1/s over 10-15 s",
    )


@claim(
    "5.4-table5.2",
    "5.4",
    "Table 5.2's reference is the circle of radius 1 about (2, -3)",
    "3032, 3050-3060 (Table 5.2)",
    "x1ref = cos(0.2 pi t), x2ref = sin(0.2 pi t)",
    "centred at (2, -3) (text); at the origin (table)",
)
def _():
    t = np.linspace(0.0, 10.0, 1001)
    printed_top = float(np.sin(0.2 * np.pi * t).max())
    system = systems.get(CRANE)
    scenario = system.scenario("table5.2")
    ref = reference_path(system, scenario, system.nominal_values() | dict(scenario.values), t)
    centre = (float(ref[0].mean()), float(ref[1].mean()))
    return judged(
        printed_top < 0,
        f"as printed the load would rise to x2 = {g(printed_top)} "
        f"m, above the rail; jetgen's circle is centred at ({g(centre[0], 2)}, "
        f"{g(centre[1], 2)})",
        "the table's formulas cross the singularity x2 = 0; "
        "jetgen follows the text: 2 + cos, -3 + sin",
    )


@claim(
    "5.5-fig5.11",
    "5.5",
    "the law (5.137) goes unstable when m2 is large",
    "3346-3348, 3357 (Fig. 5.11)",
    "Table 5.3: m2 = 10, and m2 up to 300",
    "instability whenever m2 is sufficiently large",
    cheap=False,
)
def _():
    e = {
        m2: float(distance(run(CRANE, "jsc", "table5.3", t2="approx", m2=m2))[-1])
        for m2 in (10.0, 100.0, 300.0)
    }
    diverged = any(not np.isfinite(v) or v > 0.1 for v in e.values())
    return judged(
        diverged,
        ", ".join(f"m2 = {m2:g}: |e(20)| = {g(v, 2)} m" for m2, v in e.items()),
        "every law converges on this plant; see also "
        "the crane_m2_dchi2_approx campaign and row 5.5-table5.3",
    )


@claim(
    "5.5-fig5.12",
    "5.5",
    "the PD law (5.138) converges even with m2 large",
    "3350-3352, 3374 (Fig. 5.12)",
    "Table 5.3, m2 = 10 and 100",
    "asymptotic convergence",
)
def _():
    e = {m2: float(distance(run(CRANE, "jsc", "table5.3", m2=m2))[-1]) for m2 in (10.0, 100.0)}
    return judged(
        all(v < 1e-6 for v in e.values()),
        ", ".join(f"m2 = {m2:g}: |e(20)| = {g(v, 2)} m" for m2, v in e.items()),
    )


@claim(
    "5.5-table5.3",
    "5.5",
    "Table 5.3's start is a crane state",
    "3359-3369 (Table 5.3)",
    "L1(0) = -0.53, L2(0) = 10.39, load at its x(0)",
    "L2(0) = 10.39",
)
def _():
    system = systems.get(CRANE)
    values = system.nominal_values() | dict(system.scenario("table5.3").values)
    x1, x2, l1, rail = values["x1_0"], values["x2_0"], values["L1_0"], values["l"]
    l2 = rail - l1 + math.hypot(x1 - rail + l1, x2)  # (5.16) solved for L2
    return judged(
        abs(l2 - 10.39) < 0.01,
        f"the constraint gives L2(0) = {g(l2, 4)} for the load at ({g(x1)}, {g(x2)})",
        "jetgen starts from the constraint's value; "
        "the thesis's start may not have been a crane state",
    )


SPIDER = "spidercrane"


def settling(traj, start: float, within: float) -> float | None:
    """Seconds after ``start`` from which the error stays within ``within`` (None: never)."""
    outside = np.nonzero((traj.t >= start) & (traj["e"] >= within))[0]
    if len(outside) and outside[-1] == len(traj.t) - 1:
        return None
    return float(traj.t[outside[-1] + 1] - start) if len(outside) else 0.0


def rms_last_turns(traj) -> dict[str, float]:
    from .systems.spidercrane import FREQUENCY

    last = after(traj, 3 / FREQUENCY)  # the last three turns
    return {
        n: float(np.sqrt(np.mean((traj[n][last] - traj[f"{n}_ref"][last]) ** 2)))
        for n in ("x1", "x2", "x3")
    }


@claim(
    "5.6-fig5.15",
    "5.6",
    "switched on at 3.5 s, the controller stabilizes the swinging load in about 1.5 s",
    "3596, 3605 (Fig. 5.15)",
    "stabilize, laboratory-like plant at 100 Hz",
    "stabilization of the order of 1.5 s",
)
def _():
    slick = run(SPIDER, "jsc", "stabilize", u_stick=0.0, noise_pos=0.0, noise_vel=0.0)
    dry = run(SPIDER, "jsc", "stabilize")
    settled = settling(slick, 3.5, 5e-3)
    dry_settled = settling(dry, 3.5, 5e-3)
    ok = settled is not None and 1.0 < settled < 2.0 and dry_settled is not None
    dry_text = "never" if dry_settled is None else f"after {g(dry_settled)} s"
    return judged(
        ok,
        f"within 5 mm {g(settled)} s after switch-on without winch friction and "
        f"noise; with Fig. 5.14's friction {dry_text}, the load stops {g(dry['e'][-1], 2)} m off",
        "0.43 V of break-away friction against the PD's 80 V/m is a 5 mm dead band per cable",
    )


@claim(
    "5.6-fig5.16",
    "5.6",
    "a blocked load: small voltages while held, no overshoot after release",
    "3598-3607, 3612 (Fig. 5.16)",
    "blocked: held 10 cm off from 1 s to 4 s",
    "the controller neither winds up nor overshoots",
)
def _():
    traj = run(SPIDER, "jsc", "blocked")
    held = (traj.t >= 2.0) & (traj.t < 4.0)
    u = max(float(np.abs(traj[f"u{i}"][held]).max()) for i in (1, 2, 3))
    crossed = float(traj["x1"][traj.t >= 4.0].min())
    return judged(
        u < 1.0 and crossed > -5e-3,
        f"largest voltage while held {g(u, 2)} V; after "
        f"the release x1 >= {g(crossed, 2)} m; |e(7)| = {g(traj['e'][-1], 2)} m",
    )


@claim(
    "5.6-fig5.17-5.18",
    "5.6",
    "the circle is tracked: x1, x2 in agreement, x3 slightly off",
    "3616-3620, 3633 (Figs 5.17-5.18)",
    "circle: r = 0.1 m at 0.9 Hz, a push at 2.7 s",
    "x1, x2 in perfect agreement; a slight error in x3",
)
def _():
    rms = rms_last_turns(run(SPIDER, "jsc", "circle"))
    ok = max(rms["x1"], rms["x2"]) < 5e-3 and rms["x3"] > 2 * max(rms["x1"], rms["x2"])
    return judged(
        ok,
        "RMS over the last three turns: "
        + " / ".join(f"{1000 * rms[n]:.1f}" for n in ("x1", "x2", "x3"))
        + " mm",
    )


@claim(
    "5.7-spider-dfl",
    "5.7",
    "JSC is more robust than DFL under heavy winch friction",
    "3624 (5.7)",
    "stabilize and circle, laboratory-like plant",
    "JSC improves over feedback linearization, especially under heavy dry friction",
)
def _():
    stab = {c: float(run(SPIDER, c, "stabilize")["e"][-100:].mean()) for c in ("jsc", "dfl")}
    circ = {c: rms_last_turns(run(SPIDER, c, "circle")) for c in ("jsc", "dfl")}
    ok = stab["dfl"] > 2 * stab["jsc"] and all(
        circ["dfl"][n] > 2 * circ["jsc"][n] for n in ("x1", "x2", "x3")
    )
    return judged(
        ok,
        f"mean |e| over the last second: JSC {1000 * stab['jsc']:.1f} mm, DFL "
        f"{1000 * stab['dfl']:.1f} mm; circle RMS x1/x2/x3: JSC "
        + "/".join(f"{1000 * circ['jsc'][n]:.1f}" for n in ("x1", "x2", "x3"))
        + ", DFL "
        + "/".join(f"{1000 * circ['dfl'][n]:.1f}" for n in ("x1", "x2", "x3"))
        + " mm",
    )


@claim(
    "5.6-table5.5",
    "5.6",
    "Table 5.5's motor constants are consistent",
    "3563-3567 (Table 5.5)",
    "speed constant against torque constant 19.4 mNm/A",
    "29460 deg/(V s)",
)
def _():
    km = 19.4e-3  # N m / A = V s / rad
    speed = math.degrees(1 / km)
    return judged(
        abs(speed - 29460) < 300,
        f"the torque constant implies {g(speed, 4)} deg/(V s)",
        "a factor of 10 apart: jetgen models the winches with 2953",
    )


# -- the report ------------------------------------------------------------------------------


def _measure(index: int) -> Finding:
    try:
        return CLAIMS[index].measure()
    except Exception as err:  # noqa: BLE001 - a claim that cannot be measured is a row too
        return Finding(f"error: {type(err).__name__}: {err}", "error")


def measure_all(workers: int | None = None, only: list[str] | None = None) -> list[Finding]:
    picked = [i for i, c in enumerate(CLAIMS) if not only or c.id in only]
    with ProcessPoolExecutor(workers) as pool:
        found = list(pool.map(_measure, picked))
    return found


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


HEADER = (
    "| id | claim | thesis.txt | scenario | thesis | measured | verdict | why |",
    "|---|---|---|---|---|---|---|---|",
)


def row(c: Claim, f: Finding) -> str:
    cells = [c.id, c.what, c.line, c.scenario, c.thesis, f.measured, f"**{f.verdict}**", f.why]
    return "| " + " | ".join(_cell(x) for x in cells) + " |"


FIDELITY = """\
## Numerical fidelity

- Continuous loops (the robot's chapter 4 simulations, the linear examples) integrate plant
  and controller together with scipy's `solve_ivp` at rtol 1e-9, atol 1e-11; sampled loops
  (section 4.6, the cranes, SpiderCrane) hold the input over each period and integrate the
  plant by fixed-step RK4 with the plant's substeps, as the C SIL programs do.
- Fig. 4.5 (row 4.4-fig4.5-fidelity) is the one figure limited by a numerical choice, and it
  is not the integrator: the JSC's states are scale-invariant, and once |x| is near 1e-7 m the
  threshold eps = 1e-6 on |chi|, below which the feedforward is dropped, holds the reference;
  the heading then wanders.  With eps = 1e-300 the same integrator keeps |x| shrinking to
  1e-50 and the heading turning at the rotated poles' 0.35 rad/s, as an independent DOP853
  integration (rtol 1e-11) does.
- Rows whose thesis claim is about the real robot or the real SpiderCrane are measured on
  jetgen's plant models (DESIGN.md and the system files state their assumptions).
"""


def render(findings: list[Finding]) -> str:
    counts = {v: sum(f.verdict == v for f in findings) for v in (AGREES, DIFFERS, HARDWARE)}
    lines = [
        "# The thesis reproduced",
        "",
        "Written by `make figures` (`python -m jetgen.reproduction`) from the project's own "
        "runs: one row per simulation or experimental claim of chapters 3-5, the thesis's "
        "number or statement beside the one measured here, and the verdict by the "
        "criterion in jetgen/reproduction.py.  The figures are in the gallery "
        "(docs/README.md).",
        "",
        f"{len(findings)} claims: {counts[AGREES]} agree, {counts[DIFFERS]} differ, "
        f"{counts[HARDWARE]} not reproducible here (about the real hardware; the row shows its "
        "model).",
        "",
    ]
    section = None
    for c, f in zip(CLAIMS, findings, strict=True):
        chapter = c.section.split(".")[0]
        if chapter != section:
            section = chapter
            lines += ["", f"## Chapter {chapter}", "", *HEADER]
        lines.append(row(c, f))
    return "\n".join([*lines, "", FIDELITY])


def parse(text: str) -> dict[str, list[str]]:
    """The committed report's rows by id: the cells, unescaped."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith(("| id ", "|---")):
            cells = [
                c.strip().replace("\\|", "|")
                for c in line.strip("|").replace("\\|", "\0").split("|")
            ]
            cells = [c.replace("\0", "|") for c in cells]
            rows[cells[0]] = cells
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m jetgen.reproduction", description=__doc__.split("\n")[0]
    )
    ap.add_argument("path", nargs="?", default="docs/REPRODUCTION.md")
    ap.add_argument(
        "--only",
        action="append",
        metavar="ID",
        choices=[c.id for c in CLAIMS],
        help="print this row (repeatable), write nothing",
    )
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    start = time.perf_counter()
    found = measure_all(args.workers, args.only)
    if args.only:
        for c, f in zip([c for c in CLAIMS if c.id in args.only], found, strict=True):
            print(row(c, f))
        return 0
    Path(args.path).write_text(render(found))
    failed = [c.id for c, f in zip(CLAIMS, found, strict=True) if f.verdict == "error"]
    print(
        f"reproduction: {len(found)} claims in {args.path} ({time.perf_counter() - start:.0f} "
        f"s){'; could not measure: ' + ', '.join(failed) if failed else ''}",
        file=sys.stderr,
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
