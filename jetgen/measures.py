"""Measurements on closed-loop runs, one definition each: the reproduction report
(jetgen/reproduction.py), the figures and the tests read a run through these.

Windows are in time, not in samples, so that they mean the same at any sample period.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from . import systems
from .sim import Trajectory, reference_path


def mod2pi(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return float(np.mod(angle + np.pi, 2 * np.pi) - np.pi)


def position(traj: Trajectory) -> np.ndarray:
    """|(x1, x2)|: the robot's distance from the origin."""
    return np.hypot(traj["x1"], traj["x2"])


def distance(traj: Trajectory) -> np.ndarray:
    """|(x1, x2) - y_ref|: the robot's or the overhead crane's distance to its scenario's
    reference (the origin where it has none)."""
    system = systems.get(traj.system)
    ref = reference_path(system, system.scenario(traj.scenario), traj.values, traj.t)
    return np.hypot(traj["x1"] - ref[0], traj["x2"] - ref[1])


def last(traj: Trajectory, seconds: float) -> np.ndarray:
    """The samples of the run's last ``seconds`` (a mask)."""
    return traj.t >= traj.t[-1] - seconds - 1e-9


def between(traj: Trajectory, start: float, stop: float = math.inf) -> np.ndarray:
    """The samples with start <= t < stop (a mask)."""
    return (traj.t >= start - 1e-9) & (traj.t < stop - 1e-9)


def at(traj: Trajectory, t: float) -> int:
    """The index of the first sample at or after t (the last sample for a t past the end)."""
    return min(int(np.searchsorted(traj.t, t - 1e-9)), len(traj.t) - 1)


def arctangent_jumps(traj: Trajectory) -> int:
    """How often the robot's heading error x3 - theta jumped by more than pi between two
    samples: the succession of jumps along the arctangent's cut of Figs 4.7-4.8."""
    return int(np.sum(np.abs(np.diff(traj["x3"] - traj["ptheta"])) > np.pi))


def settling(traj: Trajectory, start: float, within: float) -> float | None:
    """Seconds after ``start`` from which the error column e stays within ``within``
    (None: it does not by the end of the run)."""
    outside = np.nonzero((traj.t >= start - 1e-9) & (traj["e"] >= within))[0]
    if len(outside) and outside[-1] == len(traj.t) - 1:
        return None
    return float(traj.t[outside[-1] + 1] - start) if len(outside) else 0.0


def rms_last_turns(traj: Trajectory, turns: int = 3) -> dict[str, float]:
    """SpiderCrane's RMS error per axis over the circle's last ``turns`` turns."""
    from .systems.spidercrane import FREQUENCY

    window = last(traj, turns / FREQUENCY)
    return {n: float(np.sqrt(np.mean((traj[n][window] - traj[f"{n}_ref"][window]) ** 2)))
            for n in ("x1", "x2", "x3")}  # fmt: skip


def reduced_system_heading(start, t, k) -> np.ndarray:
    """x3 = atan2(chi2, chi1) along the reduced system (4.86), from ``start`` = (x1, chi1,
    x2, chi2) at t = 0, with the gains ``k`` = (k1, k2, k3, k4), by its matrix exponential."""
    k1, k2, k3, k4 = k
    one = np.array([[0.0, 1.0], [k1, k2]])
    two = np.array([[0.0, 1.0], [k3, k4]])
    x1, chi1, x2, chi2 = start
    first = np.array([expm(one * s) @ [x1, chi1] for s in np.atleast_1d(t)])
    second = np.array([expm(two * s) @ [x2, chi2] for s in np.atleast_1d(t)])
    return np.arctan2(second[:, 1], first[:, 1])


def slow_pole(k: float, kd: float) -> float:
    """The slower root of s^2 - kd s - k (a chain dchi = k x + kd chi of the robot)."""
    return (kd + math.sqrt(kd**2 + 4 * k)) / 2


def manifold_poles(k1: float, k2: float, k3: float, k4: float, xi: float) -> np.ndarray:
    """The robot's dynamics on the manifold with the heading error held at xi (Prop. 4.2):
    the velocity is the scheduled chi rotated by xi, d(x1, x2) = R(xi) chi, and each chain
    d chi_i = k x_i + kd chi_i.  Complex poles: the velocity spirals, the heading turns."""
    c, s = math.cos(xi), math.sin(xi)
    a = np.array([[0.0, 0.0, c, -s], [0.0, 0.0, s, c], [k1, 0.0, k2, 0.0], [0.0, k3, 0.0, k4]])
    return np.sort_complex(np.linalg.eigvals(a))
