"""Simulated plants: the model itself, or an independent, more realistic plant.

A plant has continuous states with a right-hand side, and optionally a
sampled part (``memory``), such as odometry integrated from encoder
increments, updated at every control sample.  ``sample`` returns what the
controller measures (the model state, estimated) and the next memory.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from .flatsys import FlatSystem
    from .params import Symbols


class Plant:
    name: str = ""
    doc: str = ""
    states: tuple[str, ...] = ()
    memory: tuple[str, ...] = ()
    # RK4 substeps per control period (a stiff friction model asks for more).
    substeps: int = 10

    def __init__(self, system: FlatSystem):
        self.system = system
        self.xp = ca.vertcat(*(ca.SX.sym(n) for n in self.states))
        self.mp = ca.vertcat(*(ca.SX.sym(n) for n in self.memory)) if self.memory else ca.SX(0, 1)

    def rhs(self, xp: ca.SX, u: ca.SX, p: Symbols, t: ca.SX) -> ca.SX:
        """The plant's rates, an expression of its arguments and of what is fixed when the
        plant is built (its system, its constants), nothing a run changes: the simulation
        builds the RK4 step of a (system, plant, period) once and reuses it."""
        raise NotImplementedError

    @property
    def initial_names(self) -> tuple[str, ...]:
        """The states whose ``*_0`` parameters set the initial plant state."""
        return self.states

    def initial_state(self, values: dict[str, float]) -> np.ndarray:
        """The plant state at t = 0 from the ``*_0`` values (a plant in its own
        coordinates converts, or completes a state from its constraints)."""
        return np.array([values.get(f"{n}_0", 0.0) for n in self.states], dtype=float)

    def sample(self, xp: ca.SX, mp: ca.SX, p: Symbols) -> tuple[ca.SX, ca.SX]:
        """(measurement of the model state, next memory) at a control sample."""
        return self.measure(xp, p), mp

    def measure(self, xp: ca.SX, p: Symbols) -> ca.SX:
        return xp

    def initial_memory(self, xp0: np.ndarray, values: dict[str, float]) -> np.ndarray:
        return np.zeros(len(self.memory))

    def noise_std(self, values: dict[str, float]) -> np.ndarray | None:
        """Standard deviations of Gaussian noise on the measurement, or None."""
        return None


class ModelPlant(Plant):
    """The system's own model (with its disturbances): ``FlatSystem.plant``."""

    name = "model"
    doc = "the controller's model with its disturbance terms"

    def __init__(self, system: FlatSystem, name: str = "model", doc: str = ""):
        self.states = tuple(system.plant_states)
        self.name = name
        self.doc = doc or self.doc
        super().__init__(system)

    def rhs(self, xp, u, p, t):
        return self.system.plant(xp, u, p, t)

    def measure(self, xp, p):
        return self.system.measure(xp, p)
