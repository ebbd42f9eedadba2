"""Closed-loop simulation: continuous, or sampled as the hardware runs it.

- ``continuous``: plant and continuous controller together in ``solve_ivp``.
- ``sampled``: every h the discrete controller step reads the measurement,
  its input is held (zero-order hold) and the plant is integrated over the
  sample by fixed-step RK4 with substeps, the same integrator the C SIL
  binary uses, so both can be compared to round-off.

Hooks: ``plant_values`` gives the plant other parameter values than the
controller's model (a mass mismatch, the perturbation c of (3.60));
``disturbance(t, xp)`` adds to the plant's right-hand side (held over a
sample in the sampled loop).
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from .controller import Controller
from .errors import JetgenError
from .flatsys import FlatSystem, Scenario
from .params import Param, resolve

Disturbance = Callable[[float, np.ndarray], np.ndarray]


@dataclass
class Trajectory:
    """Sampled signals of one closed-loop run, column names as in DESIGN.md."""

    t: np.ndarray
    columns: dict[str, np.ndarray]
    system: str
    controller: str
    scenario: str | None = None
    mode: str = "continuous"
    values: dict[str, float] = field(default_factory=dict)
    groups: dict[str, list[str]] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return ["t", *self.columns]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        return self.columns[name]

    def final(self, name: str) -> float:
        return float(self[name][-1])

    def to_csv(self, path: str | Path) -> None:
        data = np.column_stack([self.t, *self.columns.values()])
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.names)
            for row in data:
                writer.writerow([f"{v:.17g}" for v in row])


def initial_params(system: FlatSystem, controller: Controller) -> list[Param]:
    """x_0-style parameters for every plant and controller state."""
    return [Param(f"{n}_0", 0.0, f"initial value of {n}") for n in system.plant_states] + [
        Param(f"{n}_0", 0.0, f"initial value of {n}") for n in controller.state_names
    ]


def reference_jets(
    system: FlatSystem, controller: Controller, scenario: Scenario | None
) -> ca.SX:
    """The controller's reference input as a function of system.t (AD in t)."""
    if controller.scheduler is None:
        return ca.SX(0, 1)
    orders = controller.scheduler.reference_orders
    if scenario is None or scenario.reference is None:
        return ca.SX.zeros(sum(n + 1 for n in orders))
    y_ref = ca.SX(scenario.reference(system.t, system.p))
    if y_ref.numel() != len(orders):
        raise JetgenError(f"scenario {scenario.name}: reference has {y_ref.numel()} components")
    jets = []
    for i, n in enumerate(orders):
        expr = y_ref[i]
        for _ in range(n + 1):
            jets.append(expr)
            expr = ca.jtimes(expr, system.t, ca.SX(1))
    return ca.vertcat(*jets)


class ClosedLoop:
    """Plant + controller as CasADi Functions of (t, plant state, controller state)."""

    def __init__(self, system: FlatSystem, controller: Controller, scenario: Scenario | None):
        self.system, self.controller = system, controller
        s = system
        self.pc = ca.SX.sym("pc", len(s.params))  # the controller's parameter values
        self.pp = ca.SX.sym("pp", len(s.params))  # the plant's parameter values
        self.w = ca.SX.sym("w", s.xp.numel())  # additive disturbance on the plant
        full = s.p.vector(s.p.names())
        self.ref = ca.substitute(reference_jets(s, controller, scenario), full, self.pc)
        meas = ca.substitute(ca.SX(s.measure(s.xp, s.p)), full, self.pp)
        pc_used = ca.substitute(controller.p, full, self.pc)
        u, dz, status = controller.continuous(meas, self.ref, controller.z, pc_used)
        self.meas = meas
        xdot = ca.substitute(ca.SX(s.plant(s.xp, u, s.p, s.t)), full, self.pp) + self.w
        self.X = ca.vertcat(s.xp, controller.z)
        args = [s.t, self.X, self.pc, self.pp, self.w]
        rhs = ca.vertcat(xdot, dz)
        self.rhs = ca.Function("closed_loop", args, [rhs])
        self.jac = ca.Function("closed_loop_jac", args, [ca.jacobian(rhs, self.X)])
        self.outputs = ca.Function("closed_loop_out", args, [u, status])

    def sample_function(self, h: float, method: str, values: dict[str, float], substeps: int):
        """One sample: controller step, then RK4 over h with the input held."""
        s, c = self.system, self.controller
        step = c.step(h, method, values)
        step.check(s.values_vector(values))
        full = s.p.vector(s.p.names())
        pc_used = ca.substitute(c.p, full, self.pc)
        u, z_next, status = step.function(self.meas, self.ref, c.z, pc_used)
        u_held = ca.SX.sym("u", u.numel())
        f = ca.Function(
            "plant",
            [s.t, s.xp, u_held, self.pp, self.w],
            [ca.substitute(ca.SX(s.plant(s.xp, u_held, s.p, s.t)), full, self.pp) + self.w],
        )
        dt = h / substeps
        x, t = s.xp, s.t
        for _ in range(substeps):
            k1 = f(t, x, u_held, self.pp, self.w)
            k2 = f(t + dt / 2, x + dt / 2 * k1, u_held, self.pp, self.w)
            k3 = f(t + dt / 2, x + dt / 2 * k2, u_held, self.pp, self.w)
            k4 = f(t + dt, x + dt * k3, u_held, self.pp, self.w)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t = t + dt
        x_next = ca.substitute(x, u_held, u)
        return ca.Function(
            "sample",
            [s.t, s.xp, c.z, self.pc, self.pp, self.w],
            [u, x_next, z_next, status],
        )


def simulate(
    system: FlatSystem,
    controller: Controller,
    values: Mapping[str, float],
    duration: float,
    scenario: Scenario | None = None,
    period: float | None = None,
    discretization: str = "euler",
    substeps: int = 10,
    dt_out: float | None = None,
    plant_values: Mapping[str, float] | None = None,
    disturbance: Disturbance | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> Trajectory:
    """Run the closed loop from the ``*_0`` initial values in ``values``."""
    if not duration > 0:
        raise JetgenError(f"duration must be positive, got {duration}")
    values = dict(values)
    controller.check(values)
    pvals = {**values, **(plant_values or {})}
    loop = ClosedLoop(system, controller, scenario)
    pc, pp = system.values_vector(values), system.values_vector(pvals)
    xp0 = np.array([values.get(f"{n}_0", 0.0) for n in system.plant_states])
    z0 = controller.initial_state(values)
    nw = len(system.plant_states)

    def w_at(t, xp):
        return np.zeros(nw) if disturbance is None else np.asarray(disturbance(t, xp), float)

    if period is None:
        dt = dt_out or min(0.01, duration / 200)
        grid = np.linspace(0.0, duration, int(round(duration / dt)) + 1)

        def rhs(t, X):
            return np.asarray(loop.rhs(t, X, pc, pp, w_at(t, X[:nw]))).ravel()

        def jac(t, X):
            return np.asarray(loop.jac(t, X, pc, pp, w_at(t, X[:nw])))

        sol = solve_ivp(
            rhs, (0.0, duration), np.concatenate([xp0, z0]), method="LSODA",
            t_eval=grid, rtol=rtol, atol=atol, jac=jac,
        )  # fmt: skip
        if not sol.success:
            raise JetgenError(f"integration failed: {sol.message}")
        t, X = sol.t, sol.y.T.copy()
        X[0] = np.concatenate([xp0, z0])  # dense output at t0 is the initial state up to ulp
        U, S = [], []
        for tk, Xk in zip(t, X, strict=True):
            u, st = loop.outputs(tk, Xk, pc, pp, w_at(tk, Xk[:nw]))
            U.append(np.asarray(u).ravel())
            S.append(float(st))
        U_arr, S_arr = np.array(U), np.array(S)
        mode = "continuous"
    else:
        sample = loop.sample_function(period, discretization, values, substeps)
        steps = int(round(duration / period))
        t = np.arange(steps + 1) * period
        nz = z0.size
        X = np.zeros((steps + 1, nw + nz))
        U_arr = np.zeros((steps + 1, len(system.inputs)))
        S_arr = np.zeros(steps + 1)
        xp, z = xp0, z0
        for k in range(steps + 1):
            u, xn, zn, st = sample(t[k], xp, z, pc, pp, w_at(t[k], xp))
            X[k, :nw], X[k, nw:] = xp, z
            U_arr[k], S_arr[k] = np.asarray(u).ravel(), float(st)
            xp, z = np.asarray(xn).ravel(), np.asarray(zn).ravel()
        mode = f"sampled h={period:g} {discretization}"
    if not np.all(np.isfinite(X)):
        raise JetgenError("the closed loop diverged to a non-finite state")
    columns: dict[str, np.ndarray] = {}
    for i, n in enumerate(system.plant_states):
        columns[n] = X[:, i]
    for i, n in enumerate(controller.state_names):
        columns[n] = X[:, nw + i]
    for i, n in enumerate(system.inputs):
        columns[n] = U_arr[:, i]
    if controller.has_status:
        columns["status"] = S_arr
    return Trajectory(
        t=np.asarray(t), columns=columns, system=system.name, controller=controller.name,
        scenario=scenario.name if scenario else None, mode=mode, values=values,
        groups={
            "states": list(system.plant_states), "scheduler": list(controller.state_names),
            "inputs": list(system.inputs),
        },
    )  # fmt: skip


@dataclass
class Run:
    """Everything a scenario run needs, resolved from names and overrides."""

    system: FlatSystem
    controller: Controller
    scenario: Scenario
    values: dict[str, float]
    options: dict[str, str]

    def simulate(self, duration: float | None = None, **kwargs) -> Trajectory:
        kwargs.setdefault("period", self.scenario.period)
        return simulate(
            self.system, self.controller, self.values,
            duration or self.scenario.duration, scenario=self.scenario, **kwargs,
        )  # fmt: skip


def prepare(
    system: FlatSystem,
    controller: str | None = None,
    scenario: str | None = None,
    overrides: Mapping[str, object] | None = None,
) -> Run:
    """Resolve controller, scenario and parameters: defaults < scenario < overrides."""
    sc = system.scenario(scenario)
    name = controller or sc.controller or system.controller_names()[0]
    # Options first: they select the graph whose initial-value names we then know.
    option_names = {o.name for o in system.options}
    layers = [sc.values, dict(overrides or {})]
    opt_layers = [{k: v for k, v in layer.items() if k in option_names} for layer in layers]
    _, options = resolve([], system.options, *opt_layers)
    ctrl = system.build_controller(name, options)
    numeric = list(system.params) + initial_params(system, ctrl)
    valid = {q.name for q in numeric} | option_names
    for layer in layers:
        for k in layer:
            if k not in valid:
                raise JetgenError(
                    f"{system.name}/{ctrl.name}: unknown parameter {k!r}; "
                    f"valid: {', '.join(sorted(valid))}"
                )
    num_layers = [{k: v for k, v in layer.items() if k not in option_names} for layer in layers]
    values, _ = resolve(numeric, [], *num_layers)
    return Run(system, ctrl, sc, values, options)
