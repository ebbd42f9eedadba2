"""Linear analysis of an assembled closed loop: poles from the CasADi Jacobian.

The Jacobian is taken of the very graph that is simulated (and later emitted
as C): plant right-hand side and controller together, with respect to the
plant state and the scheduler state.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Iterable, Mapping

import numpy as np
from scipy.optimize import brentq

from .controller import Controller
from .flatsys import FlatSystem
from .sim import ClosedLoop


def closed_loop_matrix(
    system: FlatSystem,
    controller: Controller,
    values: Mapping[str, float],
    plant_values: Mapping[str, float] | None = None,
    at: np.ndarray | None = None,
) -> np.ndarray:
    """d(plant rhs, scheduler rate)/d(plant state, scheduler state) at ``at`` (default 0)."""
    loop = _loop(system, controller)
    n = loop.X.numel()
    point = np.zeros(n) if at is None else np.asarray(at, dtype=float)
    pc = system.values_vector({**_defaults(system), **values})
    pp = system.values_vector({**_defaults(system), **values, **(plant_values or {})})
    w = np.zeros(loop.plant.xp.numel())
    return np.asarray(loop.jac(0.0, point, pc, pp, w))


def closed_loop_poles(system, controller, values, plant_values=None, at=None) -> np.ndarray:
    """Eigenvalues of the closed-loop Jacobian, sorted by real part (largest last)."""
    poles = np.linalg.eigvals(closed_loop_matrix(system, controller, values, plant_values, at))
    return poles[np.argsort(poles.real, kind="stable")]


def largest_pole_sweep(
    system: FlatSystem,
    controller: Controller,
    name: str,
    grid: Iterable[float],
    values: Mapping[str, float],
    plant_only: bool = True,
) -> np.ndarray:
    """Largest real part of the closed-loop poles as parameter ``name`` runs over ``grid``.

    With ``plant_only`` the parameter perturbs the plant while the controller
    keeps its nominal value (the robustness question of Fig. 3.8).
    """
    result = []
    for value in grid:
        if plant_only:
            poles = closed_loop_poles(system, controller, values, {name: value})
        else:
            poles = closed_loop_poles(system, controller, {**values, name: value})
        result.append(float(np.max(poles.real)))
    return np.array(result)


def stable_interval(
    grid: np.ndarray,
    largest: np.ndarray,
    refine: Callable[[float], float] | None = None,
) -> tuple[float, float] | None:
    """The widest contiguous range of ``grid`` on which all poles are strictly stable.

    Without ``refine`` the ends are grid points inside the range; with it
    (largest real part as a function of the parameter) each end that lies
    inside the grid is located by root finding between its grid neighbours.
    """
    stable = largest < 0
    best, start = None, None
    for i, ok in enumerate(np.append(stable, False)):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            if best is None or i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    if best is None:
        return None
    lo, hi = best[0], best[1] - 1
    low, high = float(grid[lo]), float(grid[hi])
    if refine is not None:
        if lo > 0:
            low = float(brentq(refine, grid[lo - 1], grid[lo], xtol=1e-12))
        if hi < len(grid) - 1:
            high = float(brentq(refine, grid[hi], grid[hi + 1], xtol=1e-12))
    return low, high


def largest_pole(system, controller, values, name: str) -> Callable[[float], float]:
    """c -> largest real part with parameter ``name`` = c on the plant only."""

    def value(c: float) -> float:
        poles = closed_loop_poles(system, controller, values, {name: c})
        return float(np.max(poles.real))

    return value


_loops: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _loop(system: FlatSystem, controller: Controller) -> ClosedLoop:
    """The stabilization loop (no reference) of ``controller``, built once."""
    if controller not in _loops:
        _loops[controller] = ClosedLoop(system, controller, scenario=None)
    return _loops[controller]


def _defaults(system: FlatSystem) -> dict[str, float]:
    return {q.name: q.default for q in system.param_table if q.default is not None}
