"""``docs/REPRODUCTION.md``: every simulation and experimental claim of chapters 3-5, measured.

Each claim is a function that runs the project's own loops and returns what it measured and
whether that agrees with the thesis, by a criterion written next to it; nothing in the report
is typed in by hand except the thesis's side.  ``python -m jetgen.reproduction [PATH]`` writes
the report (``make figures`` does, default ``docs/REPRODUCTION.md``); ``--only ID`` prints
single rows.  tests/test_reproduction.py recomputes the cheap rows and fails when the
committed report says otherwise.

Verdicts: **agrees**; **differs** (the measurement contradicts the thesis's number or
statement: the evidence is in the row); **not reproducible here** (the thesis's number is a
property of the real hardware; the row shows what jetgen's model of it gives).  Three kinds
of rows: the claims of the simulations and experiments; checks of the text (a table or a
formula of the thesis against its own derivation); and checks of jetgen's numerics.
"""

from __future__ import annotations

import functools
import inspect
import math
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from . import systems
from .analysis import closed_loop_poles, largest_pole, largest_pole_sweep, stable_interval
from .cli import _jobs, module_entry
from .errors import JetgenError
from .measures import (
    arctangent_jumps,
    at,
    between,
    distance,
    last,
    manifold_poles,
    mod2pi,
    position,
    reduced_system_heading,
    rms_last_turns,
    settling,
    slow_pole,
)
from .sim import prepare, reference_path, simulate

AGREES, DIFFERS, HARDWARE, ERROR = "agrees", "differs", "not reproducible here", "error"
CLAIM, TEXT, NUMERICS = "claim", "text", "numerics"


@dataclass(frozen=True)
class Finding:
    measured: str
    verdict: str
    why: str = ""


@dataclass(frozen=True)
class Claim:
    id: str
    section: str  # the thesis's section: the report's order
    what: str  # the claim in a few words
    line: str  # where thesis.txt makes it
    scenario: str
    thesis: str  # the thesis's number or statement
    measure: Callable[[], Finding]
    cheap: bool  # recomputed by tests/test_reproduction.py
    kind: str


CLAIMS: list[Claim] = []


def claim(id, section, what, line, scenario, thesis, cheap=True, kind=CLAIM):  # noqa: A002
    def register(measure):
        CLAIMS.append(Claim(id, section, what, line, scenario, thesis, measure, cheap, kind))
        return measure

    return register


def ordered() -> list[Claim]:
    """The claims in the thesis's order (by section; within one, as written here)."""
    return sorted(CLAIMS, key=lambda c: tuple(int(n) for n in c.section.split(".")))


def judged(ok: bool, measured: str, why: str = "") -> Finding:
    return Finding(measured, AGREES if ok else DIFFERS, why)


def g(x: float, digits: int = 3, floor: float = 1e-8) -> str:
    """A measured number as the report prints it: ``digits`` significant digits, and a value
    below ``floor`` in magnitude as that bound - a residual at round-off or at the
    integrator's tolerance, whose digits would change with the machine, not with the code."""
    if abs(x) < floor:
        return f"0 (< {floor:g})"
    return f"{x:.{digits}g}"


def mm(x: float) -> str:
    return f"{1000 * x:.1f}"


def heading_end(x3: float) -> str:
    """The final heading modulo 2 pi, by its magnitude: pi and -pi are one heading, and a
    value within 1e-10 of the cut must not print as either by chance."""
    end = abs(mod2pi(x3))
    return "pi" if abs(end - math.pi) < 1e-6 else f"{g(end, 2, floor=1e-6)} rad"


def _gains() -> tuple[float, ...]:
    """Table 4.5's k1..k4 (double poles at -2 and -4), those of Fig. 4.15's reduced system."""
    values = scenario_values(ROBOT, "table4.5")
    return tuple(values[n] for n in ("k1", "k2", "k3", "k4"))


def times(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


# the hybrid loops' logic period (simulate's default)
LOGIC_TICK = inspect.signature(simulate).parameters["logic_period"].default

# -- the loops ------------------------------------------------------------------------------

LINEAR2, CHAIN3, ROBOT = "linear2", "chain3", "unicycle"
CRANE, SPIDER = "overhead-crane", "spidercrane"


def run(
    system: str, controller: str | None, scenario: str, duration: float | None = None, **values
):
    """One closed loop: the overhead crane's sampled at its 10 ms, the others as their
    scenario says (the robot's chapter 4 runs continuous, section 4.6 and SpiderCrane at
    100 Hz on their laboratory-like plants)."""
    timing = {"period": systems.get(CRANE).period} if system == CRANE else {}
    return prepare(systems.get(system), controller, scenario, values).simulate(duration, **timing)


def scenario_values(system: str, scenario: str) -> dict[str, float]:
    sysobj = systems.get(system)
    return sysobj.nominal_values() | dict(sysobj.scenario(scenario).values)


FIG45_DELTA = 1.0  # Fig. 4.5's disturbance on the rotation


@functools.cache
def _spiral(duration: float, tick: float = LOGIC_TICK):
    """Fig. 4.5's JSC (Table 4.1, delta = 1) with eps = 1e-300, so that nothing holds its
    reference near the origin: once per process, read by rows 4.3-prop4.2 and the numerics."""
    loop = prepare(systems.get(ROBOT), "jsc", "table4.1", {"delta": FIG45_DELTA, "eps": 1e-300})
    return loop.simulate(duration, logic_period=tick)


# -- chapter 3: the linear examples ---------------------------------------------------------


def _poles(controller: str, **values) -> np.ndarray:
    system = systems.get(LINEAR2)
    prepared = prepare(system, controller, "nominal", values)
    return np.sort_complex(closed_loop_poles(system, prepared.controller, prepared.values))


def _interval(controller: str, **values) -> tuple[float, float]:
    system = systems.get(LINEAR2)
    prepared = prepare(system, controller, "nominal", {"k": 1.0, **values})
    grid = np.linspace(-5.0, 30.0, 1401)  # as make demo's Fig. 3.8
    refine = largest_pole(system, prepared.controller, prepared.values, "c")
    sweep = largest_pole_sweep(system, prepared.controller, "c", grid, prepared.values)
    return stable_interval(grid, sweep, refine)


def _poles_text(poles: np.ndarray) -> str:
    return ", ".join(g(p.real, 4, floor=0) for p in poles)


@claim(
    "3.3-drift",
    "3.3",
    "raising the tracking gains rejects a drift without changing the closed-loop dynamics",
    "713-722 (Figs 3.3-3.4)",
    "chain3 (3.5) with a drift c = 1 on ddy; q1 = q2 = 10, then q1 = 100, q2 = 30",
    "JSC rejects c significantly without modifying the closed-loop dynamics",
)
def _():
    system = systems.get(CHAIN3)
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
            f"{n}: steady |y| {g(e)}, slowest poles at {g(r, 4)}" for n, (e, r) in found.items()
        ),
    )


@claim(
    "3.6-jsc-poles",
    "3.6",
    "the JSC loop's poles (3.58)",
    "1177-1179 (3.58)",
    "linear2, k = 1, kp = 5",
    "{-k, -k, 2 - kp}: exponentially stable for kp > 2",
    kind=TEXT,
)
def _():
    k, kp = 1.0, 5.0
    poles = _poles("jsc", k=k, kp=kp)
    want = np.sort_complex(np.array([-k, -k, 2 - kp], complex))
    return judged(
        np.allclose(poles, want, atol=1e-6),
        _poles_text(poles),
        "from the Jacobian of the assembled loop",
    )


@claim(
    "3.6-sf-poles",
    "3.6",
    "the static state feedback (3.59) places both poles at -k",
    "1183-1185 (3.59)",
    "linear2, k = 1",
    "u = (3 + 2k + k^2, 2 + 2k) x: poles at -k",
    kind=TEXT,
)
def _():
    from .systems.linear2 import A_NOMINAL

    k = 1.0
    gain = np.array([[3 + 2 * k + k**2, 2 + 2 * k]])
    printed = np.sort(np.linalg.eigvals(np.array(A_NOMINAL) + np.array([[0.0], [1.0]]) @ gain))
    fixed = _poles("state-feedback", k=k)
    return judged(
        np.allclose(printed, [-k, -k], atol=1e-6),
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
    "3.6-fig3.8-sf",
    "3.6",
    "the state feedback is stable only while the perturbation c is below 3",
    "1193, 1198 (Fig. 3.8)",
    "linear2 (3.60), k = 1, c swept",
    "stability is "
    "guaranteed as long as c is smaller than 3 (the upper limit; no lower one is given)",
)
def _():
    lo, hi = _interval("state-feedback")
    low = "0" if abs(lo) < 1e-9 else g(lo, 4)
    return judged(
        abs(hi - 3.0) < 1e-6,
        f"stable for c in ({low}, {g(hi, 4)})",
        "the upper limit is the thesis's; the lower one is jetgen's: the determinant is c",
    )


@claim(
    "3.6-fig3.8-jsc",
    "3.6",
    "JSC tolerates a wider interval of c, growing with kp",
    "1193, 1198 (Fig. 3.8)",
    "linear2 (3.60), k = 1, kp = 5 and 10",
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
    "JSC holds a plant beyond the state feedback's interval",
    "1193-1198 (3.60), Fig. 3.8",
    "linear2 with c = 4, kp = 10, from x = (1, 0)",
    "c = 4 is outside the state feedback's interval (c < 3) and inside JSC's at kp = 10",
)
def _():
    jsc, sf = run(LINEAR2, "jsc", "perturbed"), run(LINEAR2, "state-feedback", "perturbed")
    a, b = math.hypot(jsc.final("x1"), jsc.final("x2")), math.hypot(sf.final("x1"), sf.final("x2"))
    return judged(a < 1e-3 and b > 10, f"|x(10)|: JSC {g(a)}, state feedback {g(b)}")


# -- chapter 4: the robot -------------------------------------------------------------------


@claim(
    "4.3-prop4.1",
    "4.3",
    "Prop. 4.1: from any start the heading ends at one of four values",
    "1413-1427 (Prop. 4.1)",
    "Table 4.1's gains, 8 random starts in [-10, 10]^2 x [-pi, pi]",
    "x3 -> 0, pi or +-pi/2 (+ 2k pi); x1, x2 -> 0",
)
def _():
    rng = np.random.default_rng(41)
    ends, far = [], 0.0
    for _ in range(8):
        x1, x2 = rng.uniform(-10, 10, 2)
        traj = run(
            ROBOT, "jsc", "table4.1", 20.0, x1_0=x1, x2_0=x2, x3_0=rng.uniform(-np.pi, np.pi)
        )
        ends.append(abs(mod2pi(traj.final("x3"))))
        far = max(far, position(traj)[-1])
    limits = (0.0, math.pi / 2, math.pi)
    nearest = [min(limits, key=lambda v, e=e: abs(e - v)) for e in ends]
    off = max(abs(e - v) for e, v in zip(ends, nearest, strict=True))
    counts = {v: nearest.count(v) for v in limits}
    return judged(
        off < 0.05 and far < 1e-6,
        f"{counts[0.0]} end at 0, {counts[math.pi]} at pi, "
        f"{counts[math.pi / 2]} at +-pi/2; the farthest {g(off, floor=1e-6)} rad from "
        f"its limit; |x(20)| <= {g(far, 2)} m",
    )


@claim(
    "4.3-prop4.2",
    "4.3",
    "Prop. 4.2: under a constant delta the heading converges, to 0 or pi plus delta/kp",
    "1451, 2144-2172 (Prop. 4.2, Lemma 4.14)",
    "Table 4.1's double "
    "poles with delta = 1, kp = 10, eps = 1e-300 (no hold near the origin), 60 s",
    "x1, x2 -> 0 for kp large enough; x3 -> 0 + 2k pi + delta/kp or pi + 2k pi + delta/kp",
)
def _():
    values = scenario_values(ROBOT, "table4.1")
    k = [values[n] for n in ("k1", "k2", "k3", "k4")]
    delta, window = FIG45_DELTA, (8.0, 60.0)
    traj = _spiral(window[1])
    i0 = at(traj, window[0])
    rate = abs(traj.final("x3") - traj["x3"][i0]) / (traj.t[-1] - traj.t[i0])
    ok = rate < 1e-3 and position(traj)[-1] < 1e-6
    poles = manifold_poles(*k, delta / values["kp"])
    slow = float(abs(poles[np.argmax(poles.real)].imag))
    spins = {kp: float(np.abs(manifold_poles(*k, delta / kp).imag).min()) for kp in (10, 100, 1000)}
    distinct = dict(zip(("k1", "k2", "k3", "k4"), (-3.0, -4.0, -16.0, -10.0), strict=True))
    real = bool(np.all(manifold_poles(*distinct.values(), delta / values["kp"]).imag == 0))
    other = run(ROBOT, "jsc", "table4.1", 20.0, delta=delta, **distinct)
    moved = float(np.ptp(other["x3"][last(other, 5.0)]))
    return judged(
        ok,
        f"the heading keeps turning at {g(rate)} rad/s over {window[0]:g}-"
        f"{window[1]:g} s while |x| shrinks to {g(position(traj)[-1], 2, floor=0)} m; "
        f"the manifold's poles at xi = delta/kp are complex, the smallest |Im| "
        + ", ".join(f"{g(v)} (kp = {kp})" for kp, v in spins.items())
        + f"; the slow pair's Im at kp = {values['kp']:g}: {g(slow)} rad/s",
        f"xi = delta/kp rotates the velocity: the double poles split into complex "
        f"pairs, the velocity spirals in at their Im and the heading follows it. "
        f"With distinct real poles (k = {', '.join(f'{v:g}' for v in distinct.values())})"
        f" the manifold's poles are {'real' if real else 'complex'} and the heading "
        f"moves {g(moved)} rad over the last 5 s",
    )


@claim(
    "4.3-algorithm1",
    "4.3",
    "Algorithm 1: beta := 0 (forward) when -r1 x1 + chi1 >= 0, ending at heading 0",
    "1471-1487 (Conjecture 2, Algorithm 1)",
    "Table 4.5's start (15, 10, 2), chi(0) = 0, so c(0) = -r1 x1(0) = 30",
    "x3 -> 0 + 2k pi",
)
def _():
    values = scenario_values(ROBOT, "table4.5")
    r1 = slow_pole(values["k1"], values["k2"])
    forward = run(ROBOT, "jsc", "table4.5")  # beta = 0 at every sample: the smooth controller
    c = forward["chi1"] - r1 * forward["x1"]
    if c.min() < -1e-12:  # then Algorithm 1 would switch, and this run would not be its
        raise JetgenError(f"c = -r1 x1 + chi1 went negative ({c.min():g})")
    switching = run(ROBOT, "jsc-switching", "table4.5")
    end = heading_end(forward.final("x3"))
    return judged(
        abs(mod2pi(forward.final("x3"))) < 0.05,
        "c = -r1 x1 + chi1 stays >= 0 throughout, so Algorithm 1 keeps beta = 0: "
        f"the robot ends at heading {end}; with beta = 1 for c >= 0 (Conjecture 2's "
        f"rule, jetgen's): {heading_end(switching.final('x3'))}",
        "the final velocity is opposite to sign(c): the text's two assignments of beta are swapped",
    )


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
    "Table 4.1 with delta = 1, 40 s",
    "DFL: the robot keeps turning on itself; JSC: robust convergence to the origin",
)
def _():
    start, end = 20.0, 40.0
    runs = {
        "dfl": run(ROBOT, "dfl", "table4.1", end, delta=1.0),
        "jsc": run(ROBOT, "jsc", "table4.1", end, delta=1.0),
        "jsc, eps = 1e-300": run(ROBOT, "jsc", "table4.1", end, delta=1.0, eps=1e-300),
    }
    rate = {c: abs(t.final("x3") - t["x3"][at(t, start)]) / (end - start) for c, t in runs.items()}
    near = {c: float(position(t)[-1]) for c, t in runs.items()}
    ok = rate["dfl"] > 0.2 and rate["jsc"] < 0.1 * rate["dfl"] and near["jsc"] < 1e-5
    return judged(
        ok,
        f"heading rate over {start:g}-{end:g} s: DFL {g(rate['dfl'])}, JSC "
        f"{g(rate['jsc'])}, JSC with eps = 1e-300 {g(rate['jsc, eps = 1e-300'])} rad/s;"
        f" |x({end:g})|: DFL {g(near['dfl'])}, JSC {g(near['jsc'])}, "
        f"{g(near['jsc, eps = 1e-300'], 2, floor=0)} m",
        "both reach the origin and "
        "both keep turning: JSC's heading spirals with the rotated poles (row "
        "4.3-prop4.2), and with the default eps = 1e-6 it wanders once |chi| is held "
        "below eps",
    )


@claim(
    "4.4-fig4.6",
    "4.4",
    "jsc-direct (Remark 4.7) unwinds the heading completely",
    "1579, 1588 (Fig. 4.6)",
    "Table 4.2: x3(0) = 50 rad",
    "from 50 rad to 0 exactly",
)
def _():
    traj = run(ROBOT, None, "table4.2")
    return judged(
        abs(traj.final("x3")) < 1e-6 and position(traj)[-1] < 1e-6,
        f"x3(20) = {g(traj.final('x3'), 2, floor=1e-6)} rad, |x(20)| = "
        f"{g(position(traj)[-1], 2)} m",
    )


@claim(
    "4.4-fig4.7",
    "4.4",
    "jsc-direct: arctangent jumps can prevent x3's convergence",
    "1581, 1608 (Fig. 4.7)",
    "Table 4.3: (10, 0.1, 50 rad), kp = 10",
    "a rapid succession of jumps prevents the convergence of x3",
)
def _():
    traj = run(ROBOT, None, "table4.3")
    jumps = arctangent_jumps(traj)
    return judged(
        jumps > 50 and position(traj)[-1] > 0.01,
        f"{jumps} jumps in 20 s, |x(20)| = {g(position(traj)[-1])} m",
    )


@claim(
    "4.4-fig4.8",
    "4.4",
    "a larger kp restores convergence from the same start",
    "1581, 1624 (Fig. 4.8)",
    "Table 4.4: as Table 4.3 with kp = 100",
    "satisfactory convergence of x3",
)
def _():
    traj = run(ROBOT, None, "table4.4")
    jumps = arctangent_jumps(traj)
    ok = jumps < 10 and position(traj)[-1] < 1e-6
    return judged(
        ok,
        f"{times(jumps, 'jump', 'jumps')}, |x(20)| = "
        f"{g(position(traj)[-1], 2)} m, heading at the end {heading_end(traj.final('x3'))}",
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
    end = heading_end(traj.final("x3"))
    return judged(
        position(traj)[-1] < 1e-6 and end == "pi",
        f"heading at the end {end} "
        f"(x3(20) = {g(traj.final('x3'), 4)} rad), |x(20)| = "
        f"{g(position(traj)[-1], 2)} m",
    )


@claim(
    "4.4-fig4.10",
    "4.4",
    "the switching controller may drive backwards and ends at heading 0",
    "1601, 1658 (Fig. 4.10)",
    "jsc-switching from Table 4.5's start "
    "(15, 10, 2): the thesis gives no start for Figs 4.10-4.12",
    "backward motion (u1 < 0) from t = 0; x3 -> 0",
)
def _():
    traj = run(ROBOT, "jsc-switching", "table4.5")
    forwards = int(np.sum(traj["u1"] > 1e-9))
    first = traj.t[np.argmax(traj["switches"] > 0)] if traj.final("switches") > 0 else math.nan
    switches = int(traj.final("switches"))
    ok = forwards == 0 and abs(mod2pi(traj.final("x3"))) < 1e-2
    return judged(
        ok,
        f"u1 > 0 at {forwards} of {len(traj.t)} samples; "
        f"{times(switches, 'switch', 'switches')}, the first at t = {g(first, 2)} s; "
        f"heading at the end {heading_end(traj.final('x3'))}",
    )


def _switching(t_beta: float):
    return run(
        ROBOT, "jsc-switching", "table4.1", 20.0, x1_0=0.0, x2_0=-4.0, x3_0=1.0, T_beta=t_beta
    )


@claim(
    "4.4-fig4.11",
    "4.4",
    "without dwell time the switching controller can chatter forever",
    "1603, 1674 (Fig. 4.11)",
    "jsc-switching from (0, -4, 1), on the switching surface (jetgen's choice), T_beta = 0",
    "an infinite number of switchings, no convergence",
)
def _():
    traj = _switching(0.0)
    ticks = round(traj.t[-1] / LOGIC_TICK)
    ok = traj.final("switches") > 1000 and position(traj)[-1] > 1.0
    return judged(
        ok,
        f"{traj.final('switches'):.0f} switches in {traj.t[-1]:g} s, of {ticks} "
        f"logic ticks; |x({traj.t[-1]:g})| = {g(position(traj)[-1])} m",
    )


@claim(
    "4.4-fig4.12",
    "4.4",
    "the dwell time T_beta removes the chatter",
    "1619, 1685 (Fig. 4.12)",
    "as Fig. 4.11 with T_beta = 0.5 s",
    "the Zeno effect disappears; the robot converges to the origin",
)
def _():
    traj = _switching(0.5)
    end = abs(mod2pi(traj.final("x3")))
    ok = traj.final("switches") < 20 and position(traj)[-1] < 1e-5 and end < 1e-2
    return judged(
        ok,
        f"{traj.final('switches'):.0f} switches, |x(20)| = "
        f"{g(position(traj)[-1], 2)} m, heading at the end {g(end, 2)} rad",
    )


@claim(
    "4.4-fig4.13",
    "4.4",
    "both track the circle without disturbance, JSC's u2 smoother",
    "1637, 1653, 1706 (Fig. 4.13)",
    "Table 4.6: r = 1, 0.2 pi rad/s, from (1, 5, 0)",
    "good tracking for both; u2 smoother with JSC than with DFL",
)
def _():
    runs = {c: run(ROBOT, c, "table4.6") for c in ("jsc", "dfl")}
    tail = {c: float(distance(t)[last(t, 5.0)].max()) for c, t in runs.items()}
    # u2(0) = 0 for JSC: chi(0) = 0 is on the exceptional set and its feedforward is dropped;
    # that first step is the start, not the law, so the variation is taken from sample 1.
    variation = {c: float(np.abs(np.diff(t["u2"][1:])).sum()) for c, t in runs.items()}
    with_start = {c: float(np.abs(np.diff(t["u2"])).sum()) for c, t in runs.items()}
    ok = max(tail.values()) < 1e-3 and variation["jsc"] < variation["dfl"]
    return judged(
        ok,
        f"largest distance over the last 5 s: JSC {g(tail['jsc'], 2)} m, DFL "
        f"{g(tail['dfl'], 2)} m; total variation of u2 after its first sample: JSC "
        f"{g(variation['jsc'])}, DFL {g(variation['dfl'])} rad/s (from t = 0: "
        f"{g(with_start['jsc'])} and {g(with_start['dfl'])})",
        "the total variation "
        "after the first sample decides; JSC's u2 steps at t = 0, where chi(0) = 0 "
        "drops its feedforward",
    )


@claim(
    "4.4-fig4.14",
    "4.4",
    "under delta = 3 JSC tracks the circle better than DFL, and better with a larger kp",
    "1680, 1729 (Fig. 4.14)",
    "Table 4.6 with delta = 3",
    "JSC significantly better; the tracking error shrinks as kp grows",
)
def _():
    res = {
        name: float(distance(t := run(ROBOT, c, "table4.6", **v))[last(t, 5.0)].mean())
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
    "4.5-fig4.15",
    "4.5",
    "Fig. 4.15 and Lemma 4.11 (i): the reduced system's final "
    "heading is set by the sign of c = -r1 x1(0) + chi1(0)",
    "2018-2022, 2059-2063 ((4.86), Lemma 4.11 (i), Fig. 4.15, Lemma 4.12)",
    "(4.86) from x(0) = 0, chi(0) on the unit circle, Table 4.5's gains (double poles -2, -4)",
    "c > 0: x3 -> -pi (pi); c < 0: x3 -> 0",
)
def _():
    ends = {"+": [], "-": []}
    for angle in np.linspace(-math.pi, math.pi, 17)[:-1] + math.pi / 32:
        c1 = math.cos(angle)
        end = abs(float(reduced_system_heading((0.0, c1, 0.0, math.sin(angle)), 12.0, _gains())[0]))
        ends["+" if c1 > 0 else "-"].append(end)
    to_pi = sum(abs(e - math.pi) < 1e-3 for e in ends["+"])
    to_zero = sum(e < 1e-3 for e in ends["-"])
    ok = to_pi == len(ends["+"]) and to_zero == len(ends["-"])
    return judged(
        ok,
        f"c > 0: |x3(12)| = pi for {to_pi} of {len(ends['+'])} starts; c < 0: 0 "
        f"for {to_zero} of {len(ends['-'])}",
        "the proof's last line (4.91) has the two cases swapped",
    )


@claim(
    "4.5-lemma4.11-ii",
    "4.5",
    "Lemma 4.11 (ii): with c = 0 and x1(0) != 0 the final heading is set by the sign of chi1(0)",
    "2024-2028 (Lemma 4.11 (ii))",
    "(4.86) from x1(0) = -+1, chi1(0) = +-2 (c = 0), x2(0) = 0, chi2(0) = 0.5",
    "chi1(0) > 0: x3 -> -pi; chi1(0) < 0: x3 -> 0",
    kind=TEXT,
)
def _():
    pos = abs(float(reduced_system_heading((-1.0, 2.0, 0.0, 0.5), 12.0, _gains())[0]))
    neg = abs(float(reduced_system_heading((1.0, -2.0, 0.0, 0.5), 12.0, _gains())[0]))
    ok = abs(pos - math.pi) < 1e-3 and neg < 1e-3
    return judged(
        ok,
        f"chi1(0) > 0: |x3(12)| = {g(pos, 4, floor=1e-6)} rad; chi1(0) < 0: "
        f"{g(neg, 4, floor=1e-6)} rad",
        "(ii)'s two cases are swapped: with c = 0, "
        "chi1 = r1 x1(0) e^{r1 t} keeps the sign of chi1(0), and the robot ends "
        "heading along it: 0 for chi1(0) > 0, pi for chi1(0) < 0",
    )


# Section 4.6: the experiments, on jetgen's Fouzy plant (motors, LQR velocity loop, encoders)
PLANT = "on jetgen's Fouzy plant model (motors, LQR velocity loop, quantized encoders)"
NOISE = {"noise_pos": 1e-3, "noise_head": 2e-3}


@claim(
    "4.6-table4.7-poles",
    "4.6",
    "Table 4.7's gains set the slow poles' ratio to 4, and the robot converges at the slow rate",
    "2276 (Table 4.7)",
    "Table 4.7 at 100 Hz on the Fouzy plant",
    "r1 : r3 = 4",
)
def _():
    values = scenario_values(ROBOT, "table4.7")
    r1, r3 = slow_pole(values["k1"], values["k2"]), slow_pole(values["k3"], values["k4"])
    traj = run(ROBOT, None, "table4.7")
    pos = position(traj)
    rate = math.log(pos[at(traj, 20.0)] / pos[at(traj, 10.0)]) / 10.0
    ok = abs(r3 / r1 - 4.0) < 0.05 and abs(rate - r1) < 0.03
    return judged(
        ok,
        f"r1 = {g(r1, 4)}, r3 = {g(r3, 4)}: ratio {g(r3 / r1)}; |x| decays at "
        f"{g(rate)} 1/s over 10-20 s",
        PLANT,
    )


def _u2_noise(traj) -> float:
    """The sample-to-sample standard deviation of u2 over the run's last 5 s."""
    return float(np.std(np.diff(traj["u2"][last(traj, 5.0)])))


@claim(
    "4.6-fig4.17",
    "4.6",
    "experimental stabilization with psi (4.111): no difficulty, x3 -> 0, u2 quite noisy",
    "2278-2280, 2293 (Fig. 4.17)",
    "Table 4.7 at 100 Hz, psi by (4.111), position noise 1 mm, heading 2 mrad",
    "converges, x3 -> 0 (Lemma 4.12); u2 can get quite noisy",
)
def _():
    traj = run(ROBOT, None, "table4.7", **NOISE)
    end, pos, noise = mod2pi(traj.final("x3")), position(traj)[-1], _u2_noise(traj)
    quiet = _u2_noise(run(ROBOT, None, "table4.7"))
    # |x| decays at the slow pole -0.25 1/s (row 4.6-table4.7-poles): at 20 s it is 1 % of
    # its start, and the heading has still a tenth of a radian to go.
    ok = pos < 0.02 and abs(end) < 0.2 and noise > 10 * quiet
    return judged(
        ok,
        f"|x(20)| = {g(pos)} m, x3(20) = {g(end)} rad; sample-to-sample std of u2"
        f" over the last 5 s {g(noise)} rad/s ({g(quiet)} without the noise)",
        PLANT,
    )


@claim(
    "4.6-fig4.18",
    "4.6",
    "psi by (4.112), from the reference, leaves the trajectory and strongly reduces u2's noise",
    "2303, 2308 (Fig. 4.18)",
    "as Fig. 4.17 with psi (4.112)",
    "nearly identical behaviour; the noise strongly reduced",
)
def _():
    runs = {
        psi: run(ROBOT, None, "table4.7", psi=psi, **NOISE) for psi in ("difference", "reference")
    }
    noise = {psi: _u2_noise(t) for psi, t in runs.items()}
    apart = float(
        np.max(
            np.hypot(
                runs["difference"]["x1"] - runs["reference"]["x1"],
                runs["difference"]["x2"] - runs["reference"]["x2"],
            )
        )
    )
    start = math.hypot(runs["reference"]["x1"][0], runs["reference"]["x2"][0])
    ok = noise["reference"] < noise["difference"] / 5 and apart < 0.1 * start
    return judged(
        ok,
        f"sample-to-sample std of u2 over the last 5 s: (4.111) "
        f"{g(noise['difference'])}, (4.112) {g(noise['reference'])} rad/s; the two "
        f"paths at most {g(apart, 2)} m apart ({g(100 * apart / start, 2)} % of the start's "
        "distance; nearly identical: below 10 %)",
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
    end = abs(mod2pi(traj.final("x3")))
    limited = float(np.mean((traj["status"].astype(int) & STAGE_BITS["LIMITED"]) != 0))
    switches = int(traj.final("switches"))
    ok = position(traj)[-1] < 0.01 and end < 0.05 and switches >= 1 and limited > 0.01
    return judged(
        ok,
        f"|x(20)| = {g(position(traj)[-1])} m, heading at the end {g(end)} rad, "
        f"{times(switches, 'switch', 'switches')}; the velocity bounds hold the "
        f"commands at {g(100 * limited, 2)} % of the samples",
        PLANT,
    )


@claim(
    "4.6-fig4.20-4.21",
    "4.6",
    "experimental circle tracking: fast convergence and a very low residual",
    "2341-2345, 2365 (Figs 4.20-4.21)",
    "Table 4.9 at 100 Hz, r = 1 m, 0.1 pi rad/s",
    "fast convergence to zero with a residual error of about 3 mm",
)
def _():
    quiet = run(ROBOT, None, "table4.9")
    noisy = run(ROBOT, None, "table4.9", **NOISE)
    late = 30.0
    a, b = (float(distance(t)[between(t, late)].mean()) for t in (quiet, noisy))
    verdict = HARDWARE if max(a, b) <= 3e-3 else DIFFERS
    return Finding(
        f"mean distance over {late:g}-{quiet.t[-1]:g} s: {g(a, 2)} m without noise, "
        f"{g(b, 2)} m with {mm(NOISE['noise_pos'])} mm / {mm(NOISE['noise_head'])} "
        f"mrad of noise ({g(3e-3 / b, 2)}x below 3 mm)",
        verdict,
        PLANT + ": the "
        "robot's 3 mm are its wheels' slip and its sensors, which the model does "
        "not have; the model would differ if it tracked worse than 3 mm",
    )


@claim(
    "4.6-arm",
    "4.6",
    "floating point is too slow on the ARM without FPU; integers with "
    "table-based trigonometry run the 100 Hz loop",
    "2237, 2243-2253",
    "Table 4.7, jsc, Cortex-M0 under QEMU (exact instruction counts)",
    "the ARM is very slow in processing numbers that are not integers; the loop runs at 100 Hz",
    cheap=False,
)
def _():
    from .count import count

    with tempfile.TemporaryDirectory() as tmp:
        fixed = count(ROBOT, "jsc", "fixed", "table4.7", out=Path(tmp) / "fixed")
        single = count(ROBOT, "jsc", "float", "table4.7", out=Path(tmp) / "float")
    ratio = single.worst / fixed.worst
    period = systems.get(ROBOT).scenario("table4.7").period
    clock, cpi = 16e6, 1.5  # the micro:bit's nRF51, about 1.5 cycles an instruction

    def share(instructions):
        return f"{g(100 * instructions * cpi / clock / period, 2)} %"

    return judged(
        ratio >= 5 and fixed.worst * cpi / clock < 0.1 * period,
        f"worst step "
        f"{fixed.worst} instructions in fixed point, {single.worst} in soft-float "
        f"({g(ratio, 2)}x): {share(fixed.worst)} and {share(single.worst)} of "
        f"{period * 1000:g} ms at {clock / 1e6:g} MHz",
        "the thesis names no "
        f"processor and gives no times; the {cpi:g} cycles per instruction are an "
        "estimate. Floating point is 10x slower; on this core it would still fit",
    )


@claim(
    "4.7-inverse-gain",
    "4.7",
    "under a constant disturbance the final error is inversely proportional to the gain",
    "2382-2388 (4.7)",
    "Table 4.6 with delta = 3, kp = 10, 20, 40, 80",
    "the final error is inversely proportional to the gain",
)
def _():
    gains = (10.0, 20.0, 40.0, 80.0)
    res = [
        float(distance(t := run(ROBOT, "jsc", "table4.6", delta=3.0, kp=kp))[last(t, 5.0)].mean())
        for kp in gains
    ]
    scaled = [r * kp for r, kp in zip(res, gains, strict=True)]
    return judged(
        max(scaled) / min(scaled) < 1.25,
        "mean distance over the last 5 s times kp: "
        + ", ".join(f"{g(v)} m (kp = {kp:g})" for v, kp in zip(scaled, gains, strict=True)),
    )


# -- chapter 5: the cranes ------------------------------------------------------------------

LAWS = ("pd", "ff", "ratio", "exact", "approx")
M2_LARGE = (10.0, 100.0, 300.0)  # Table 5.3's winch and heavier ones
CONVERGED = 5e-3  # m: a load that ends within 5 mm of its reference has converged
LAW_NAME = {
    "pd": "(5.138)",
    "ff": "(5.53)",
    "ratio": "Theorem 5.3's",
    "exact": "(5.136)",
    "approx": "(5.137)",
}


@functools.cache
def _crane(controller: str, scenario: str, delta: float = 0.0, t2: str = "pd",
           m2: float | None = None):  # fmt: skip
    """One overhead-crane run, once per process: several rows read the same loops."""
    values = {"delta": delta} | ({"t2": t2} if controller == "jsc" else {})
    values |= {} if m2 is None else {"m2": m2}
    return run(CRANE, controller, scenario, **values)


def _end_mean(traj, seconds: float = 2.0) -> float:
    """The mean distance to the reference over the run's last ``seconds``."""
    return float(distance(traj)[last(traj, seconds)].mean())


@claim(
    "5.3-remark5.1",
    "5.3",
    "Remark 5.1: T2 = T2_hat (5.53) can be unsatisfactory from "
    "some starts; the PD law (5.54) gives excellent results",
    "2819-2825 (Remark 5.1)",
    "Tables 5.1-5.3 without friction, Table 5.3 with m2 = 10, 100, 300; then Table 5.2 with "
    "delta = 1.5 N, all five T2 laws",
    "(5.53) can lead to unsatisfactory behaviour; (5.54) leads to excellent results",
)
def _():
    starts = [(sc, None) for sc in ("table5.1", "table5.2", "table5.3")]
    starts += [("table5.3", m2) for m2 in M2_LARGE]
    worst = {
        law: max(_end_mean(_crane("jsc", sc, t2=law, m2=m2)) for sc, m2 in starts)
        for law in ("pd", "ff")
    }
    friction = {law: _end_mean(_crane("jsc", "table5.2", 1.5, law), 5.0) for law in LAWS}
    rank = sorted(friction, key=friction.get).index("pd") + 1
    troubled = worst["ff"] > CONVERGED
    ok = troubled and worst["pd"] < CONVERGED
    return judged(
        ok,
        f"over {len(starts)} starts without friction the load ends within "
        f"{g(worst['ff'], 2)} m with (5.53) and {g(worst['pd'], 2)} m with the PD law; "
        "under 1.5 N of friction on the circle, mean distance over the last 5 s: "
        + ", ".join(f"{LAW_NAME[law]} {g(v)} m" for law, v in friction.items()),
        f"{'a' if troubled else 'no'} start troubles (5.53); under friction the PD law "
        f"ranks {rank} of {len(LAWS)}. jetgen's PD law is T2 = T2_hat - kp xi - kd "
        "dxi with positive gains ((5.54) and (5.138) differ in kd's sign; NOTES.md)",
    )


@claim(
    "5.4-fig5.5",
    "5.4",
    "without friction JSC and DFL both stabilize the load",
    "2995-3001 (Fig. 5.5)",
    "Table 5.1: load to (1, -3)",
    "both give a good behaviour",
)
def _():
    runs = {c: _crane(c, "table5.1") for c in ("jsc", "dfl")}
    e = {c: distance(t) for c, t in runs.items()}
    at10 = {c: float(e[c][at(t, 10.0)]) for c, t in runs.items()}
    ok = all(e[c][-1] < 1e-6 and e[c][between(t, 10.0)].max() < 0.01 for c, t in runs.items())
    return judged(
        ok,
        f"|e(10)|: JSC {g(at10['jsc'])} m, DFL {g(at10['dfl'])} m; |e(20)|: "
        f"{g(e['jsc'][-1], 2)}, {g(e['dfl'][-1], 2)} m",
    )


@claim(
    "5.4-fig5.6",
    "5.4",
    "with Coulomb friction both keep an error, DFL's three times JSC's",
    "3003-3017, 3037 (Fig. 5.6)",
    "Table 5.1, delta = 1.5 N on the trolley",
    "a residual static error for both; with DFL three times larger",
)
def _():
    found = {
        name: _crane(c, "table5.1", 1.5, t2)
        for name, c, t2 in [("dfl", "dfl", "pd"), ("pd", "jsc", "pd"), ("ff", "jsc", "ff")]
    }
    tail = 2.0
    dist = {n: _end_mean(t, tail) for n, t in found.items()}
    system = systems.get(CRANE)
    ref_x1 = reference_path(system, system.scenario("table5.1"), found["pd"].values,
                            found["pd"].t)[0]  # fmt: skip
    rail = {n: float(np.mean(np.abs((t["x1"] - ref_x1)[last(t, tail)]))) for n, t in found.items()}
    by_rail, by_distance = rail["dfl"] / rail["pd"], dist["dfl"] / dist["pd"]
    ok = 2.0 < by_distance < 4.0
    return judged(
        ok,
        f"over the last {tail:g} s, DFL / JSC (5.138): {g(by_rail, 2)}x along the "
        f"rail ({g(rail['dfl'])} m against {g(rail['pd'])} m), {g(by_distance)}x in "
        f"distance ({g(dist['dfl'])} m against {g(dist['pd'])} m); JSC with (5.53): "
        f"{g(dist['ff'], 2)} m",
        f"the thesis's ratio is about the distance; along "
        f"the rail alone DFL's error is {g(by_rail, 2)}x JSC's, and the PD law (5.138) "
        "turns the trolley's error into a vertical one as large as DFL's",
    )


@claim(
    "5.4-fig5.7",
    "5.4",
    "without friction both track the circle",
    "3032-3039, 3048 (Fig. 5.7)",
    "Table 5.2: circle r = 1 about (2, -3), 0.2 pi rad/s",
    "the load converges nicely to the trajectory with both",
)
def _():
    runs = {c: _crane(c, "table5.2") for c in ("jsc", "dfl")}
    worst = {c: float(distance(t)[last(t, 10.0)].max()) for c, t in runs.items()}
    return judged(
        max(worst.values()) < 5e-3,
        f"largest distance over the last 10 s: JSC "
        f"{g(worst['jsc'], 2)} m, DFL {g(worst['dfl'], 2)} m",
    )


@claim(
    "5.4-fig5.8-5.9",
    "5.4",
    "with friction JSC tracks the circle significantly better than DFL",
    "3041, 3062-3069, 3078 (Figs 5.8-5.9)",
    "Table 5.2, delta = 1.5 N",
    "the jet-scheduling controller performs significantly better; its residual error is smaller",
)
def _():
    e = {
        name: _end_mean(_crane(c, "table5.2", 1.5, t2), 5.0)
        for name, c, t2 in [("dfl", "dfl", "pd"), ("pd", "jsc", "pd"), ("ff", "jsc", "ff")]
    }
    significant = 1.5  # "significantly": DFL's error at least 1.5x JSC's
    less = 100 * (1 - e["pd"] / e["dfl"])
    return judged(
        e["dfl"] > significant * e["pd"],
        f"mean distance over the last 5 s: JSC "
        f"(5.138) {g(e['pd'])} m, DFL {g(e['dfl'])} m ({g(less, 2)} % less); JSC with "
        f"(5.53) {g(e['ff'])} m ({g(e['dfl'] / e['ff'], 2)}x less than DFL)",
        f"with the PD law the thesis uses JSC's error is {g(less, 2)} % below DFL's; "
        f"with the law (5.53) it is {g(e['dfl'] / e['ff'], 2)}x below",
    )


@claim(
    "5.4-table5.2",
    "5.4",
    "Table 5.2's reference is the circle of radius 1 about (2, -3)",
    "3032, 3050-3060 (Table 5.2)",
    "x1ref = cos(0.2 pi t), x2ref = sin(0.2 pi t)",
    "centred at (2, -3) in the text; at the origin in the table",
    kind=TEXT,
)
def _():
    t = np.linspace(0.0, 10.0, 1001)
    printed_top = float(np.sin(0.2 * np.pi * t).max())  # the table's x2ref
    system = systems.get(CRANE)
    ref = reference_path(system, system.scenario("table5.2"), scenario_values(CRANE, "table5.2"), t)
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
    "5.5-thm5.3",
    "5.5",
    "Theorem 5.3: with a massless winch the scaled law T2 = T2_hat "
    "(L2 + L1 - l) / (L2_hat + L1_hat - l) converges exponentially",
    "3267-3282 (Theorem 5.3)",
    "Table 5.1 with m2 = 0",
    "x1 and x2 converge exponentially",
)
def _():
    traj = _crane("jsc", "table5.1", t2="ratio", m2=0.0)
    e = distance(traj)
    rate = math.log(e[at(traj, 15.0)] / e[at(traj, 10.0)]) / 5.0
    return judged(
        e[-1] < 1e-6 and rate < -1.0,
        f"|e(20)| = {g(e[-1], 2)} m, decaying at {g(rate)} 1/s over 10-15 s",
    )


@claim(
    "5.5-fig5.11",
    "5.5",
    "the law (5.137) goes unstable when m2 is large",
    "3346-3348, 3357 (Fig. 5.11)",
    "Table 5.3 (dchi2(0) = -6): m2 = 10, 100, 300, every T2 law",
    "possible to induce unboundedness of all signals with a sufficiently large m2",
)
def _():
    ends = {
        (law, m2): _end_mean(_crane("jsc", "table5.3", t2=law, m2=m2))
        for law in LAWS
        for m2 in M2_LARGE
    }
    approx = {m2: v for (law, m2), v in ends.items() if law == "approx"}
    diverged = any(not np.isfinite(v) or v > 0.1 for v in approx.values())
    converged = [law for law in LAWS if all(ends[law, m2] < CONVERGED for m2 in M2_LARGE)]
    return judged(
        diverged,
        "(5.137): "
        + ", ".join(f"|e| at the end {g(v, 2)} m at m2 = {m2:g}" for m2, v in approx.items())
        + f"; {len(converged)} of {len(LAWS)} laws end within {g(CONVERGED)} m at every "
        "m2",
        "from Table 5.3's start as the constraint makes it, which is not the "
        "thesis's: its L2(0) breaks the cable constraint (row 5.5-table5.3); see "
        "also the crane_m2_dchi2_approx campaign over m2 and dchi2(0)",
    )


@claim(
    "5.5-fig5.12",
    "5.5",
    "the PD law (5.138) converges even with m2 large",
    "3350-3352, 3374 (Fig. 5.12)",
    "Table 5.3, m2 = 10 and 100",
    "all signals converge asymptotically",
)
def _():
    e = {m2: float(distance(_crane("jsc", "table5.3", m2=m2))[-1]) for m2 in (10.0, 100.0)}
    return judged(
        all(v < 1e-6 for v in e.values()),
        ", ".join(f"m2 = {m2:g}: |e(20)| = {g(v, 2)} m" for m2, v in e.items()),
    )


@claim(
    "5.5-table5.3",
    "5.5",
    "Table 5.3's start is a crane state",
    "3359-3369 (Table 5.3)",
    "L1(0) = -0.53, L2(0) = 10.39, the load at (4, -5), l = 5",
    "L2(0) = 10.39",
    kind=TEXT,
)
def _():
    def cable(values):  # (5.16) solved for L2
        rail, l1 = values["l"], values["L1_0"]
        return rail - l1 + math.hypot(values["x1_0"] - rail + l1, values["x2_0"])

    third, first = scenario_values(CRANE, "table5.3"), scenario_values(CRANE, "table5.1")
    l2 = cable(third)
    return judged(
        abs(l2 - 10.39) < 0.01,
        f"the constraint (5.16) gives L2(0) = {g(l2, 4)} "
        f"(Table 5.1's start, L1(0) = {first['L1_0']:g}: {g(cable(first), 4)})",
        "Table 5.3 repeats Table 5.1's L2(0); jetgen starts from the constraint's value",
    )


def _spider_values() -> dict[str, float]:
    return systems.get(SPIDER).nominal_values()


SPIDER_PLANT = (
    "on jetgen's laboratory-like SpiderCrane plant (elastic pull-only cables, DC "
    "motors with inductance, winch friction, encoders, camera noise)"
)


@claim(
    "5.6-fig5.14",
    "5.6",
    "the winches' Coulomb friction",
    "3451, 3464 (Fig. 5.14)",
    "0.9 kg on one winch, +-5 V",
    "0.42 V holds the load; it moves at 0.85 V: friction about 20 %",
)
def _():
    from .cranes import winch_voltage

    values = _spider_values()
    hold = winch_voltage(-0.9 * values["g"], 0.0, SimpleNamespace(**values))
    moves = hold + values["u_stick"]
    calibrated = abs(hold - 0.42) < 0.01 and abs(moves - 0.85) < 0.01
    return Finding(
        f"the model holds 0.9 kg at {g(hold, 2)} V and breaks away at {g(moves, 2)} V",
        HARDWARE if calibrated else DIFFERS,
        "a measurement of the rig: "
        "jetgen's winch values (spidercrane.py) are chosen to match it (the row "
        "would differ if they did not)",
    )


@claim(
    "5.6-table5.5",
    "5.6",
    "Table 5.5's motor constants are consistent",
    "3563-3567 (Table 5.5)",
    "speed constant against torque constant 19.4 mNm/A",
    "Kn = 29460 deg/(V s)",
    kind=TEXT,
)
def _():
    km = _spider_values()["Km"]  # N m / A = V s / rad
    speed = math.degrees(1 / km)
    return judged(
        abs(speed - 29460) < 300,
        f"the torque constant implies {g(speed, 4)} deg/(V s), {g(29460 / speed, 3)}x less",
        "jetgen models the winches with the torque constant",
    )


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
    values = _spider_values() | scenario_values(SPIDER, "stabilize")
    band = values["u_stick"] / values["kp"]  # the break-away voltage over the PD's kp
    on, within = values["t_on"], 5e-3
    settled, dry_settled = settling(slick, on, within), settling(dry, on, within)
    ok = settled is not None and 1.0 < settled < 2.0 and dry_settled is not None
    dry_text = (
        f"does not get within {mm(within)} mm"
        if dry_settled is None
        else f"is within {mm(within)} mm after {g(dry_settled)} s"
    )
    return judged(
        ok,
        f"without winch friction and noise: within {mm(within)} mm "
        f"{g(settled)} s after the switch-on at {on:g} s; with Fig. 5.14's friction it "
        f"{dry_text} and stops {mm(dry['e'][-1])} mm off",
        f"{SPIDER_PLANT}; "
        f"{values['u_stick']:g} V of break-away friction against the PD's "
        f"{values['kp']:g} V/m is a {mm(band)} mm dead band per cable",
    )


@claim(
    "5.6-fig5.16",
    "5.6",
    "a blocked load: small voltages while held, a swift return without overshoot",
    "3598-3607, 3612 (Fig. 5.16)",
    "blocked: held 10 cm off from 1 s to 4 s",
    "the controller does not over-react; after the release the load goes back "
    "swiftly, without oscillation",
)
def _():
    values = _spider_values() | scenario_values(SPIDER, "blocked")
    t0, t1, off = values["block_t0"], values["block_t1"], values["block_x1"]
    traj = run(SPIDER, "jsc", "blocked")
    held = between(traj, t0 + 1.0, t1)  # after the load is pulled off
    u = max(float(np.abs(traj[f"u{i}"][held]).max()) for i in (1, 2, 3))
    proportional = values["kp"] * off  # what a P law on the offset would ask
    crossed = float(traj["x1"][between(traj, t1)].min())
    back = float(traj["e"][between(traj, t1 + 1.0)].max())
    ok = u < proportional / 4 and crossed > -5e-3 and back < 0.02
    return judged(
        ok,
        f"largest voltage while held {g(u, 2)} V ({g(proportional, 2)} V for a P "
        f"law on the {mm(off)} mm); after the release x1 >= {mm(crossed)} mm and "
        f"from 1 s after it |e| <= {mm(back)} mm",
        SPIDER_PLANT,
    )


@claim(
    "5.6-fig5.17-5.18",
    "5.6",
    "the circle is tracked: x1, x2 in agreement, x3 slightly off",
    "3616-3620, 3633 (Figs 5.17-5.18)",
    "circle: r = 0.1 m at 0.9 Hz, a push at 2.7 s",
    "x1, x2 in perfect agreement with the references; a slight error in x3",
)
def _():
    rms = rms_last_turns(run(SPIDER, "jsc", "circle"))
    ok = max(rms["x1"], rms["x2"]) < 5e-3 and rms["x3"] > 2 * max(rms["x1"], rms["x2"])
    return judged(
        ok,
        "RMS over the last three turns x1 / x2 / x3: "
        + " / ".join(mm(rms[n]) for n in ("x1", "x2", "x3"))
        + " mm",
        SPIDER_PLANT,
    )


@claim(
    "5.7-spider-dfl",
    "5.7",
    "JSC is more robust than DFL under heavy winch friction",
    "3624 (5.7)",
    "stabilize and circle, laboratory-like plant, with Fig. 5.14's friction",
    "JSC improves over feedback linearization",
)
def _():
    stab, circ = _spider_comparison(dry=True)
    ok = stab["dfl"] > 2 * stab["jsc"] and all(circ["dfl"][n] > 2 * circ["jsc"][n] for n in AXES)
    return judged(
        ok,
        f"mean |e| over the last second: JSC {mm(stab['jsc'])} mm, DFL "
        f"{mm(stab['dfl'])} mm; circle RMS x1/x2/x3: JSC "
        f"{'/'.join(mm(circ['jsc'][n]) for n in AXES)} mm, DFL "
        f"{'/'.join(mm(circ['dfl'][n]) for n in AXES)} mm",
        SPIDER_PLANT,
    )


AXES = ("x1", "x2", "x3")


@functools.cache
def _spider_comparison(dry: bool):
    values = {} if dry else {"u_stick": 0.0}
    stab = {
        c: float((t := run(SPIDER, c, "stabilize", **values))["e"][last(t, 1.0)].mean())
        for c in ("jsc", "dfl")
    }
    circ = {c: rms_last_turns(run(SPIDER, c, "circle", **values)) for c in ("jsc", "dfl")}
    return stab, circ


@claim(
    "5.7-spider-friction",
    "5.7",
    "JSC's advantage over DFL is largest under heavy dry friction",
    "3624 (5.7)",
    "stabilize and circle, with and without the winches' friction",
    "improves ..., especially regarding robustness when there is heavy dry "
    "friction on the ... winching mechanism",
)
def _():
    ratios = {}
    for dry in (True, False):
        stab, circ = _spider_comparison(dry)
        ratios[dry] = (
            stab["dfl"] / stab["jsc"],
            min(circ["dfl"][n] / circ["jsc"][n] for n in AXES),
        )
    grows = [ratios[True][i] > ratios[False][i] for i in (0, 1)]
    return judged(
        all(grows),
        f"DFL / JSC with friction (without): holding still "
        f"{g(ratios[True][0], 2)}x ({g(ratios[False][0], 2)}x), on the circle at least "
        f"{g(ratios[True][1], 2)}x ({g(ratios[False][1], 2)}x) per axis",
        f"{SPIDER_PLANT}. The advantage grows with the friction "
        f"{'on the circle' if grows[1] else 'nowhere'}"
        f"{' and when holding still' if grows[0] else ', not when holding still'}",
    )


# -- jetgen's numerics ----------------------------------------------------------------------


@claim(
    "4.4-fig4.5-step",
    "4.4",
    "Fig. 4.5's JSC, integrated with a quarter of the step",
    "1550-1577 (Fig. 4.5)",
    "Table 4.1, delta = 1, eps = 1e-300, 60 s: the robot's loop "
    "(hybrid: RK4 between the logic's 1 ms ticks) at 1 ms and at 0.25 ms",
    "not the "
    "thesis's: issue 16's independent DOP853 integration (rtol 1e-11) gives |x(60)| = "
    "7e-50 m and the heading turning at a mean 0.35 rad/s",
    kind=NUMERICS,
)
def _():
    found = []
    for tick in (1e-3, 2.5e-4):
        traj = _spiral(60.0, tick)
        i8 = at(traj, 8.0)
        rate = abs(traj.final("x3") - traj["x3"][i8]) / (traj.t[-1] - traj.t[i8])
        found.append((position(traj)[-1], rate))
    (r1, w1), (r4, w4) = found
    reference = (7e-50, 0.35)  # issue 16's DOP853 run, to its two digits
    same = abs(r1 / r4 - 1) < 0.01 and abs(w1 / w4 - 1) < 1e-3
    ok = same and abs(r1 / reference[0] - 1) < 0.05 and abs(w1 - reference[1]) < 0.01
    return judged(
        ok,
        f"|x(60)| = {g(r1, 3, floor=0)} m and {g(r4, 3, floor=0)} m, the heading "
        f"at {g(w1, 4)} and {g(w4, 4)} rad/s over 8-60 s",
        "scale-invariant in (x, chi): only relative accuracy matters, and RK4 at 1 ms keeps it",
    )


# -- the report ------------------------------------------------------------------------------


def _measure(index: int) -> Finding:
    try:
        return CLAIMS[index].measure()
    except Exception as err:  # noqa: BLE001 - a claim that cannot be measured is a row too
        return Finding(f"{CLAIMS[index].id}: {type(err).__name__}: {err}", ERROR)


def measure_all(workers: int | None = None, only: list[str] | None = None) -> list[Finding]:
    """The findings of ``ordered()`` (or of the ids in ``only``), on a process pool."""
    picked = [CLAIMS.index(c) for c in ordered() if not only or c.id in only]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_measure, picked))


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


HEADER = (
    "| id | claim | thesis.txt | scenario | thesis | measured | verdict | why |",
    "|---|---|---|---|---|---|---|---|",
)


def row(c: Claim, f: Finding) -> str:
    cells = [c.id, c.what, c.line, c.scenario, c.thesis, f.measured, f"**{f.verdict}**", f.why]
    return "| " + " | ".join(_cell(x) for x in cells) + " |"


NUMERICS_TEXT = """\
Continuous loops integrate plant and controller together: the smooth ones (the linear
examples) with scipy's `solve_ivp` (LSODA, rtol 1e-9, atol 1e-11); the hybrid ones (the
robot's controllers of section 4.4, with their winding counters, switching and resets) by RK4
between the logic's ticks, every 1 ms. Sampled loops (section 4.6, the cranes, SpiderCrane)
hold the input over each period and integrate the plant by fixed-step RK4 with the plant's
substeps, as the C SIL programs do.

One figure is limited by a numerical choice, and it is not the integrator: Fig. 4.5's JSC is
scale-invariant in (x, chi), and once |x| is near 1e-7 m the threshold eps = 1e-6 on |chi|,
below which the feedforward is dropped, holds the reference, and the heading then wanders.
With eps = 1e-300 the loop keeps |x| shrinking and the heading turning at the rotated poles'
rate (row 4.3-prop4.2); the row below checks that the integration step does not change it.
"""


def render(findings: list[Finding]) -> str:
    rows = list(zip(ordered(), findings, strict=True))
    claims = [f for c, f in rows if c.kind == CLAIM]
    counts = {v: sum(f.verdict == v for f in claims) for v in (AGREES, DIFFERS, HARDWARE, ERROR)}
    texts = [f for c, f in rows if c.kind == TEXT]
    lines = [
        "# The thesis reproduced",
        "",
        "Written by `make figures` (`python -m jetgen.reproduction`) from the project's own "
        "runs: one row per simulation or experimental claim of chapters 3-5, the thesis's "
        "number or statement beside the one measured here, and the verdict by the "
        "criterion in jetgen/reproduction.py. Rows on the real hardware are measured on "
        "jetgen's models of it, as their why says. The figures are in the gallery "
        "(README.md).",
        "",
        f"{len(claims)} claims: {counts[AGREES]} agree, {counts[DIFFERS]} differ, "
        f"{counts[HARDWARE]} not reproducible here (a property of the real hardware; the "
        "row shows its model)"
        + (f", {counts[ERROR]} could not be measured" if counts[ERROR] else "")
        + ". "
        f"{len(texts)} checks of the text: {sum(f.verdict == AGREES for f in texts)} "
        f"hold, {sum(f.verdict == DIFFERS for f in texts)} do not.",
    ]
    chapter = None
    for c, f in rows:
        if c.kind != CLAIM:
            continue
        if c.section.split(".")[0] != chapter:
            chapter = c.section.split(".")[0]
            lines += ["", f"## Chapter {chapter}", "", *HEADER]
        lines.append(row(c, f))
    lines += [
        "",
        "## Checks of the text",
        "",
        "The thesis's own tables and formulas against their derivation.",
        "",
        *HEADER,
        *(row(c, f) for c, f in rows if c.kind == TEXT),
        "",
        "## Numerical fidelity",
        "",
        NUMERICS_TEXT,
        *HEADER,
        *(row(c, f) for c, f in rows if c.kind == NUMERICS),
        "",
    ]
    return "\n".join(lines)


def parse(text: str) -> dict[str, list[str]]:
    """The committed report's rows by id: the cells, unescaped."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith(("| id ", "|---")):
            cells = line.strip().strip("|").replace("\\|", "\0").split("|")
            cells = [c.strip().replace("\0", "|") for c in cells]
            rows[cells[0]] = cells
    return rows


@module_entry("python -m jetgen.reproduction", __doc__.split("\n")[0])
def main(ap, argv: list[str] | None) -> int:
    ap.add_argument("path", nargs="?", default="docs/REPRODUCTION.md")
    ap.add_argument("--only", action="append", metavar="ID", help="print this row (repeatable)"
                    ", write nothing")  # fmt: skip
    ap.add_argument("--workers", type=_jobs, default=None, metavar="N")
    args = ap.parse_args(argv)
    unknown = [i for i in args.only or () if i not in {c.id for c in CLAIMS}]
    if unknown:
        raise JetgenError(f"no claim {unknown[0]!r} (the ids are the report's first column)")
    path = Path(args.path)
    if not args.only and (path.is_dir() or not path.parent.is_dir()):
        raise JetgenError(
            f"{path if path.is_dir() else path.parent} is a directory, not a file"
            if path.is_dir()
            else f"{path.parent} is not a directory"
        )
    start = time.perf_counter()
    try:
        found = measure_all(args.workers, args.only)
    except BrokenProcessPool as exc:
        raise JetgenError(f"a worker process died: {exc}") from None
    failed = [f.measured for f in found if f.verdict == ERROR]
    if args.only:
        for c, f in zip([c for c in ordered() if c.id in args.only], found, strict=True):
            print(row(c, f))
    elif not failed:  # a report with a row that could not be measured is not written
        try:
            path.write_text(render(found))
        except OSError as exc:
            raise JetgenError(f"cannot write {path}: {exc.strerror or exc}") from None
        print(f"reproduction: {len(found)} rows in {path} ({time.perf_counter() - start:.0f} s)",
              file=sys.stderr)  # fmt: skip
    for text in failed:
        print(f"reproduction: could not measure {text}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
