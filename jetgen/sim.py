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
import math
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .controller import Controller
from .errors import JetgenError
from .evaluate import Evaluator
from .flatsys import FlatSystem, Scenario
from .native import compiled
from .params import Param, resolve
from .plant import Plant
from .status import C_BITS

Disturbance = Callable[[float, np.ndarray], np.ndarray]


# The most samples one run may take (a sampled loop's periods, a continuous loop's output
# points): 10^7 is 28 hours at 10 ms, and about 1 GB of trajectory for a 12-column system.
MAX_SAMPLES = 10**7
MIN_DURATION = 1e-9  # s: below it a run shows nothing, and the integrator may not end


def check_run_length(duration: float, period: float | None, dt_out: float | None = None):
    """Refuse a run that is not positive and finite, shorter than its period, or of more
    than MAX_SAMPLES samples (periods, or output points dt_out apart, 0.01 s by default)."""
    if not (duration > 0 and math.isfinite(duration)):
        raise JetgenError(f"duration must be positive and finite, got {duration:g} s")
    if duration < MIN_DURATION:  # LSODA never ends an interval below about 1e-150 s
        raise JetgenError(f"a run of {duration:g} s is shorter than {MIN_DURATION:g} s")
    if period is not None:
        if not (period > 0 and math.isfinite(period)):
            raise JetgenError(f"--period must be positive and finite, got {period:g} s")
        if period > duration:
            raise JetgenError(f"the period {period:g} s is longer than the run ({duration:g} s)")
    samples = duration / (period if period is not None else (dt_out or 0.01))
    if samples > MAX_SAMPLES:
        raise JetgenError(f"{duration:g} s at {duration / samples:g} s a sample is {samples:.3g} "
                          f"samples; at most {MAX_SAMPLES:.0e} (a longer period or a shorter "
                          "duration)")  # fmt: skip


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
    # Columns computed from the others after the run (the model state of a plant that is
    # written in its own coordinates); a C program does not write them.
    derived: list[str] = field(default_factory=list)
    # A controller stepped in lockstep with this run's (simulate's ``shadow``), if any.
    shadow: Trajectory | None = None
    # What the controller's implementation says of the run beyond its status bits (a fixed
    # C's measured fields beyond their formats: ``CStep.notes``).
    notes: list[str] = field(default_factory=list)

    @property
    def names(self) -> list[str]:
        return ["t", *self.columns]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        return self.columns[name]

    def final(self, name: str) -> float:
        return float(self[name][-1])

    def diagnostics(self, system: FlatSystem) -> list[str]:
        """The status bits the controller raised along the run, by name, with the first time."""
        from .status import raised

        if "status" not in self.columns:
            return list(self.notes)
        return raised(self.t, self.columns["status"], system.status_bits) + self.notes

    def to_csv(self, path: str | Path) -> None:
        data = np.column_stack([self.t, *self.columns.values()])
        with open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.names)
            for row in data:
                writer.writerow([f"{v:.17g}" for v in row])


def initial_params(plant: Plant, controller: Controller) -> list[Param]:
    """x_0-style parameters for every plant and controller state."""
    return [Param(f"{n}_0", 0.0, f"initial value of {n}") for n in plant.initial_names] + [
        Param(f"{n}_0", controller.defaults.get(n, 0.0), f"initial value of {n}")
        for n in controller.state_names
    ]


def written_columns(system: FlatSystem, plant: Plant, controller: Controller) -> list[str]:
    """The columns a closed loop writes after t, in order: plant states and memory,
    controller states, inputs, status.  The Python loop, the cffi loop and the SIL program
    all write these; ``add_derived_columns`` computes the rest from them."""
    return [*plant.states, *plant.memory, *controller.state_names, *system.inputs, "status"]


def add_derived_columns(system: FlatSystem, plant: Plant, scenario: Scenario | None,
                        traj: Trajectory, values: Mapping[str, float], pp: np.ndarray,
                        angles: Sequence[str] = ()) -> Trajectory:  # fmt: skip
    """The columns computed from the written ones: the model state (of a plant in its own
    coordinates), and where the scenario has a reference, ``<output>_ref`` and ``e``, the
    distance of the flat output from it (of an output in ``angles``, the scheduler's, modulo
    2 pi: a shaft a turn from its reference is on it)."""
    traj = add_model_columns(system, plant, traj, pp)
    if scenario is None or scenario.reference is None:
        return traj
    ref = reference_path(system, scenario, values, traj.t)
    Y = flat_outputs(system, traj, values)
    for i, name in enumerate(system.outputs):
        traj.columns[f"{name}_ref"] = ref[i]
        traj.derived.append(f"{name}_ref")
    gap = Y - ref
    for i, name in enumerate(system.outputs):
        if name in angles:
            gap[i] = angle_gap(gap[i])
    traj.columns["e"] = np.sqrt(np.sum(gap**2, axis=0))
    traj.derived.append("e")
    return traj


def flat_outputs(system: FlatSystem, traj: Trajectory, values: Mapping[str, float]) -> np.ndarray:
    """The flat outputs along a run, one row per output, from its model-state columns."""
    pvec = system.p.vector(system.p.names())
    output = ca.Function("flat_output", [system.x, pvec], [system.y])
    X = np.array([traj[n] for n in system.states])
    pc = np.tile(system.values_vector(values)[:, None], (1, len(traj.t)))
    return np.asarray(output.map(len(traj.t))(X, pc))


def model_columns(system: FlatSystem, written) -> list[str]:
    """The model states a loop adds as columns: those its plant's states and memory are not
    named as (a plant in coordinates of its own)."""
    return [n for n in system.states if n not in written]


def add_model_columns(system: FlatSystem, plant: Plant, traj: Trajectory,
                      pp: np.ndarray) -> Trajectory:  # fmt: skip
    """Add the model's states (thesis names) when the plant has coordinates of its own.

    They are the plant's noise-free measurement of its state, marked ``derived``; a plant
    whose memory estimates the model state (odometry) names that memory after the model
    states and writes them itself, and one whose memory holds something else (encoder
    counts) gets them from its continuous state too.
    """
    missing = model_columns(system, traj.columns)
    if not missing:
        return traj
    pvec = system.p.vector(system.p.names())
    fun = ca.Function("model_state", [plant.xp, pvec], [plant.measure(plant.xp, system.p)])
    XP = np.array([traj[n] for n in plant.states])
    X = np.asarray(fun.map(len(traj.t))(XP, np.tile(pp[:, None], (1, len(traj.t)))))
    for i, n in enumerate(system.states):
        if n in missing:
            traj.columns[n] = X[i]
            traj.derived.append(n)
    return traj


def reference_path(system: FlatSystem, scenario: Scenario, values: Mapping[str, float],
                   t: np.ndarray) -> np.ndarray:  # fmt: skip
    """The scenario's y_ref at the times t, one row per flat output (zero without one)."""
    if scenario.reference is None:
        return np.zeros((len(system.outputs), len(t)))
    pvec = system.p.vector(system.p.names())
    fun = ca.Function("y_ref", [system.t, pvec], [ca.SX(scenario.reference(system.t, system.p))])
    return np.asarray(fun.map(len(t))(np.asarray(t)[None, :],
                                      np.tile(system.values_vector(values)[:, None], (1, len(t)))))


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


def _rk4(f, t, x, dt: float, substeps: int):
    """Fixed-step RK4 of x' = f(t, x) over dt, as a CasADi expression."""
    step = dt / substeps
    for _ in range(substeps):
        k1 = f(t, x)
        k2 = f(t + step / 2, x + step / 2 * k1)
        k3 = f(t + step / 2, x + step / 2 * k2)
        k4 = f(t + step, x + step * k3)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = t + step
    return x


# (id(system), id(plant), h, substeps, native) -> (system, plant, Function), the oldest first
_ADVANCES: dict[tuple, tuple] = {}
_ADVANCES_KEPT = 32


def _advance(system: FlatSystem, plant: Plant, h: float, substeps: int,
             native: bool = True) -> ca.Function:  # fmt: skip
    """advance(t, xp, u, pp, w): the plant's state after h with u held (RK4 with substeps).

    Its parameters are arguments, so one Function serves every run of a plant at one period:
    built once (the overhead crane's 100 substeps took 0.14-0.18 s to build unrolled, longer
    than the one-second closed loops the ``--set`` test runs a hundred of).  One substep is
    folded ``substeps`` times: the unrolled RK4's operations in its order (t advanced by the
    same step), in 1/substeps of the code, which ``native`` compiles (``jetgen.native``: the
    crane's 100 substeps a sample about ten times faster than in CasADi's virtual machine,
    bit-identical).  ``native=False`` with one substep is the SX Function itself, which the
    SIL program's emitter writes as C.  A plant's ``rhs`` is a function of its arguments and
    of what is fixed when the plant is built, as ``Plant.rhs`` documents it."""
    key = (id(system), id(plant), h, substeps, native)
    kept = _ADVANCES.get(key)
    if kept is None:  # the entry holds system and plant: their ids stay theirs while it lives
        pp, w = ca.SX.sym("pp", len(system.param_table)), ca.SX.sym("w", plant.xp.numel())
        u = ca.SX.sym("u", len(system.inputs))
        full = system.p.vector(system.p.names())
        xdot = ca.substitute(ca.SX(plant.rhs(plant.xp, u, system.p, system.t)), full, pp) + w
        f = ca.Function("plant", [system.t, plant.xp, u, pp, w], [xdot])
        step = h / substeps
        x_next = _rk4(lambda t, x: f(t, x, u, pp, w), system.t, plant.xp, step, 1)
        if substeps == 1 and not native:
            function = ca.Function("advance", [system.t, plant.xp, u, pp, w], [x_next])
        else:
            one = ca.Function("substep", [ca.vertcat(system.t, plant.xp), u, pp, w],
                              [ca.vertcat(system.t + step, x_next)])  # fmt: skip
            t, xp = ca.MX.sym("t"), ca.MX.sym("xp", plant.xp.numel())
            um, ppm, wm = (ca.MX.sym(n, v.numel()) for n, v in (("u", u), ("pp", pp), ("w", w)))
            end = one.fold(substeps)(ca.vertcat(t, xp), um, ppm, wm)
            function = ca.Function("advance", [t, xp, um, ppm, wm], [end[1:]])
            function = compiled(function) if native else function
        if len(_ADVANCES) >= _ADVANCES_KEPT:
            del _ADVANCES[next(iter(_ADVANCES))]  # the oldest
        kept = _ADVANCES[key] = (system, plant, function)
    return kept[2]


class ClosedLoop:
    """Plant + controller as CasADi Functions of (t, plant state, controller state).

    ``pc`` and ``pp`` are the full parameter vectors seen by the controller and
    by the plant; ``w`` is an additive disturbance on the plant's rates.
    """

    def __init__(
        self,
        system: FlatSystem,
        controller: Controller,
        scenario: Scenario | None,
        plant: Plant | None = None,
    ):
        s = system
        self.system, self.controller = s, controller
        self.plant = plant = plant or s.default_plant()
        n = len(s.param_table)
        self.pc, self.pp = ca.SX.sym("pc", n), ca.SX.sym("pp", n)
        self.w = ca.SX.sym("w", plant.xp.numel())
        self._full = s.p.vector(s.p.names())
        self.ref = self._controller_side(reference_jets(s, controller, scenario))
        self.pc_used = self._controller_side(controller.p)
        xp, z = plant.xp, controller.z
        self.X = ca.vertcat(xp, z)
        if not plant.memory:
            meas = self._plant_side(plant.measure(xp, s.p))
            u, dz, status = controller.continuous(meas, self.ref, z, self.pc_used, 0.0)
            xdot = self._plant_side(plant.rhs(xp, u, s.p, s.t)) + self.w
            args = [s.t, self.X, self.pc, self.pp, self.w]
            rhs = ca.vertcat(xdot, dz)
            self.rhs = ca.Function("closed_loop", args, [rhs])
            self.jac = ca.Function("closed_loop_jac", args, [ca.jacobian(rhs, self.X)])
            self.outputs = ca.Function("closed_loop_out", args, [u, status])
            self.meas = meas

    def _controller_side(self, expr) -> ca.SX:
        return ca.substitute(ca.SX(expr), self._full, self.pc)

    def _plant_side(self, expr) -> ca.SX:
        return ca.substitute(ca.SX(expr), self._full, self.pp)

    def _plant_rhs(self) -> ca.Function:
        s, plant = self.system, self.plant
        u = ca.SX.sym("u", len(s.inputs))
        xdot = self._plant_side(plant.rhs(plant.xp, u, s.p, s.t)) + self.w
        return ca.Function("plant", [s.t, plant.xp, u, self.pp, self.w], [xdot])

    def sampled_parts(self, h: float, substeps: int, native: bool = True):
        """The plant side of one control sample, as three Functions.

        measure(xp, mp, pp) -> (measurement, next memory); reference(t, pc) -> ref;
        advance(t, xp, u, pp, w) -> xp after h with u held (RK4 with substeps; compiled
        where ``native``, as ``_advance`` says).
        """
        s, plant = self.system, self.plant
        meas, mp_next = plant.sample(plant.xp, plant.mp, s.p)
        measure = ca.Function(
            "measure", [plant.xp, plant.mp, self.pp],
            [self._plant_side(meas), self._plant_side(mp_next)],
        )  # fmt: skip
        reference = ca.Function("reference", [s.t, self.pc], [self.ref])
        return measure, reference, _advance(s, plant, h, substeps, native)

    def hybrid_function(self, dt: float, substeps: int = 1):
        """Continuous flow with the controller's jumps every dt (its logic period)."""
        s, c, plant = self.system, self.controller, self.plant
        h_num = ca.SX(dt)
        z_plus = c.jump_function(self.meas, self.ref, c.z, self.pc_used, h_num)
        latched = c.latch_function(self.meas, self.ref, z_plus, self.pc_used, h_num)
        f = self._plant_rhs()

        def flow(t, X):
            xp, z = X[: plant.xp.numel(), 0], X[plant.xp.numel() :, 0]
            meas = ca.substitute(self.meas, plant.xp, xp)
            ref = ca.substitute(self.ref, s.t, t)
            u, dz, _ = c.continuous(meas, ref, z, self.pc_used, h_num)
            return ca.vertcat(f(t, xp, u, self.pp, self.w), dz)

        start = ca.vertcat(plant.xp, z_plus)
        end = _rk4(flow, s.t, start, dt, substeps)
        nx, ncont = plant.xp.numel(), c.n_continuous
        end = ca.vertcat(end[: nx + ncont, 0], latched[ncont:, 0])
        u, _, status = c.continuous(self.meas, self.ref, z_plus, self.pc_used, h_num)
        args = [s.t, self.X, self.pc, self.pp, self.w]
        return ca.Function("hybrid_period", args, [end, u, status])


class PythonStep:
    """The controller's discrete step evaluated by CasADi: the reference for every C variant."""

    name = "python"

    def __init__(self, controller: Controller, h: float, method: str, values: dict[str, float]):
        self.controller = controller
        step = controller.step(h, method, values)
        step.check(controller.system.values_vector(values))
        self.function = step.function
        self._evaluate = Evaluator(step.function)
        self.p = controller.parameter_vector(values)
        self.z = controller.initial_state(values)

    def step(self, meas: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, float]:
        """As the generated C's step: a non-finite measurement or result gives the zero
        command, the state unchanged and BAD_MEASUREMENT or BAD_RESULT."""
        zero = np.zeros(len(self.controller.system.inputs))
        if not (np.all(np.isfinite(meas)) and np.all(np.isfinite(ref))):
            return zero, float(C_BITS["BAD_MEASUREMENT"])
        u, z, st = self._evaluate(meas, ref, self.z, self.p)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(z))):
            return zero, float(C_BITS["BAD_RESULT"])
        self.z = z
        return u, float(st[0])

    def state(self) -> np.ndarray:
        return self.z


def simulate(
    system: FlatSystem,
    controller: Controller,
    values: Mapping[str, float],
    duration: float,
    scenario: Scenario | None = None,
    period: float | None = None,
    discretization: str = "euler",
    substeps: int | None = None,
    dt_out: float | None = None,
    plant: Plant | None = None,
    plant_values: Mapping[str, float] | None = None,
    disturbance: Disturbance | None = None,
    logic_period: float = 1e-3,
    seed: int = 0,
    implementation=None,
    noise: bool = True,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    shadow=None,
    max_wall: float | None = None,
    progress: bool = False,
) -> Trajectory:
    """Run the closed loop from the ``*_0`` initial values in ``values``.

    ``period=None`` is the continuous loop: solve_ivp for a smooth controller;
    for a hybrid one (counters, switching, resets) its jumps are applied every
    ``logic_period`` with the plant and controller flow integrated by RK4 in
    between.  A period h gives the sampled loop the hardware runs; a plant
    with measurement noise draws it from a generator seeded with ``seed`` (``noise=False``:
    none, as in the SIL program, whose C plant models no sensor noise).
    ``implementation`` replaces the CasADi controller step in the sampled
    loop (a generated C controller through cffi, for instance): it is built
    from (controller, h, method, values) and offers step(meas, ref) and state().
    ``shadow``, built the same way, is stepped in lockstep: it sees the very measurements
    and references the driving controller sees, and its commands, status and states are
    returned as ``traj.shadow`` (a trajectory with the same plant columns); it never acts.
    The work is bounded: at most MAX_SAMPLES samples, and ``max_wall`` seconds of wall time
    (None: no limit), else JetgenError.  ``progress``: a bar of simulated seconds on stderr
    for a run that takes more than PROGRESS_DELAY seconds.
    """
    check_run_length(duration, period, dt_out)
    with _Progress(duration, progress) as bar:
        return _closed_loop(system, controller, values, duration, scenario, period,
                            discretization, substeps, dt_out, plant, plant_values, disturbance,
                            logic_period, seed, implementation, noise, rtol, atol, shadow,
                            max_wall, bar)  # fmt: skip


PROGRESS_DELAY = 2.0  # s of wall time before a run's progress bar appears
PROGRESS_INTERVAL = 0.5  # s of wall time between its redraws at most


class _Progress:
    """Simulated seconds against the run's duration, on stderr (tqdm; nothing if disabled).
    A continuous solver steps back and forth: the bar shows the furthest time reached."""

    def __init__(self, duration: float, enabled: bool):
        self.duration, self.enabled, self.bar, self.label = duration, enabled, None, "python"

    def __enter__(self) -> _Progress:
        return self

    def at(self, t: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.duration, desc=self.label, unit="s", file=sys.stderr,
                            delay=PROGRESS_DELAY, mininterval=PROGRESS_INTERVAL,
                            dynamic_ncols=True,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:g} s "
                                       "simulated [{elapsed}<{remaining}]")  # fmt: skip
        if t > self.bar.n:
            self.bar.update(min(t, self.duration) - self.bar.n)

    def __exit__(self, kind, *_) -> None:
        if self.bar is not None:
            if kind is None:  # run to its end (the last sample shown may be a little before)
                self.bar.update(self.duration - self.bar.n)
            self.bar.close()


def _singular_command(inputs, u, t: float) -> JetgenError:
    """A command that is not finite while the loop's state still is: the law (or the flat
    maps it reads) is singular there, which names the place to look, not the plant."""
    bad = [name for name, value in zip(inputs, u, strict=True) if not np.isfinite(value)]
    return JetgenError(f"the closed loop diverged: the command {', '.join(bad)} is not finite "
                       f"at t = {t:.4g} s, where the loop's state is still finite: the law "
                       "divides by zero or leaves a function's domain there (sampled, as its C, "
                       "it raises a status and gives a safe output)")


def _closed_loop(system, controller, values, duration, scenario, period, discretization,
                 substeps, dt_out, plant, plant_values, disturbance, logic_period, seed,
                 implementation, noise, rtol, atol, shadow, max_wall, bar) -> Trajectory:
    deadline = None if max_wall is None else time.monotonic() + max_wall

    def in_time(t):
        bar.at(t)
        if deadline is not None and time.monotonic() > deadline:
            raise JetgenError(f"the run took longer than {max_wall:g} s of wall time (at "
                              f"t = {t:.4g} s of {duration:g}); raise --max-wall to go on")
    values = dict(values)
    controller.check(values)
    plant = plant or system.default_plant()
    pvals = {**values, **(plant_values or {})}
    substeps = substeps or plant.substeps
    loop = ClosedLoop(system, controller, scenario, plant)
    pc, pp = system.values_vector(values), system.values_vector(pvals)
    xp0 = plant.initial_state(values)
    z0 = controller.initial_state(values)
    nw, nz = len(plant.states), z0.size
    mp = plant.initial_memory(xp0, values)

    def w_at(t, xp):
        return np.zeros(nw) if disturbance is None else np.asarray(disturbance(t, xp), float)

    if period is None and plant.memory:
        raise JetgenError(f"plant {plant.name} is sampled (odometry); give a period")
    if period is None and not controller.is_hybrid:
        dt = dt_out or min(0.01, duration / 200)
        grid = np.linspace(0.0, duration, int(round(duration / dt)) + 1)

        loop_rhs, loop_jac, loop_outputs = map(Evaluator, (loop.rhs, loop.jac, loop.outputs))

        def rhs(t, X):
            in_time(t)
            return loop_rhs(t, X, pc, pp, w_at(t, X[:nw]))

        def jac(t, X):
            return loop_jac(t, X, pc, pp, w_at(t, X[:nw]))

        # imported here: only a continuous simulation pays for scipy.integrate's import
        from scipy.integrate import solve_ivp

        with warnings.catch_warnings(record=True) as said:  # LSODA's own words, kept for a
            warnings.simplefilter("always")                 # failure's one-line message
            sol = solve_ivp(
                rhs, (0.0, duration), np.concatenate([xp0, z0]), method="LSODA",
                t_eval=grid, rtol=rtol, atol=atol, jac=jac,
            )  # fmt: skip
        if not sol.success:
            lsoda = [str(w.message) for w in said if "lsoda" in str(w.message).lower()]
            why = f" ({lsoda[0].splitlines()[0].strip()})" if lsoda else ""
            raise JetgenError(f"integration failed: {sol.message}{why}")
        for warning in said:  # a run that succeeded: as they came, under the caller's filters
            warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                   warning.lineno)  # fmt: skip
        t, X = sol.t, sol.y.T.copy()
        X[0] = np.concatenate([xp0, z0])  # dense output at t0 is the initial state up to ulp
        U, S = [], []
        for tk, Xk in zip(t, X, strict=True):
            u, st = loop_outputs(tk, Xk, pc, pp, w_at(tk, Xk[:nw]))
            U.append(u)
            S.append(float(st[0]))
        U_arr, S_arr = np.array(U), np.array(S)
        M = np.zeros((len(t), 0))
        mode = "continuous"
    else:
        if period is None:
            dt_rec = dt_out or 0.01
            every = max(1, int(round(dt_rec / logic_period)))
            h, fun = logic_period, Evaluator(loop.hybrid_function(logic_period))
            mode = f"continuous, logic every {logic_period:g} s"
        else:
            every, h = 1, period
            measure, reference, advance = map(Evaluator, loop.sampled_parts(period, substeps))
            impl = (implementation or PythonStep)(controller, period, discretization, values)
            bar.label = getattr(impl, "name", "python")
            twin = None if shadow is None else shadow(controller, period, discretization, values)
            mode = f"sampled h={period:g} {discretization}"
            if implementation is not None:
                mode += f" {impl.name}"
            std = plant.noise_std(pvals) if noise else None
            rng = np.random.default_rng(seed)
            n_meas = len(system.states)
        steps = int(round(duration / h))
        rows = steps // every + 1
        t = np.arange(rows) * h * every
        X = np.zeros((rows, nw + nz))
        M = np.zeros((rows, len(plant.memory)))
        U_arr = np.zeros((rows, len(system.inputs)))
        S_arr = np.zeros(rows)
        if shadow is not None:
            Z_sh, U_sh, S_sh = np.zeros((rows, nz)), np.zeros_like(U_arr), np.zeros(rows)
        xp, z = xp0, z0
        if period is not None:
            # The controller's state as it holds it (a fixed-point C: its fields, quantized);
            # after each step it is read once: the next period's state and its row's.  A copy:
            # the row is written after the next step, which may change what state() returned.
            z = np.array(impl.state(), dtype=float)
        for k in range(steps + 1):
            tk = k * h
            if k % 256 == 0:
                in_time(tk)
            if period is None:
                end, u, (st,) = fun(tk, np.concatenate([xp, z]), pc, pp, w_at(tk, xp))
                xn, zn, mn = end[:nw], end[nw:], mp
            else:
                if not np.all(np.isfinite(xp)):
                    if k > 0 and not np.all(np.isfinite(u)):  # the last command made it so
                        raise _singular_command(system.inputs, np.asarray(u).ravel(), tk - h)
                    name = plant.states[int(np.argmax(~np.isfinite(xp)))]
                    raise JetgenError(f"the closed loop diverged: {name} is not finite "
                                      f"from t = {tk:.4g} s")  # fmt: skip
                meas, mn = measure(xp, mp, pp)
                if std is not None:
                    meas = meas + std * rng.standard_normal(n_meas)
                ref_k = reference(tk, pc)
                if twin is not None and k % every == 0:
                    Z_sh[k] = np.array(twin.state(), dtype=float)
                    u_sh, st_sh = twin.step(meas, ref_k)
                    U_sh[k], S_sh[k] = np.asarray(u_sh).ravel(), float(st_sh)
                u, st = impl.step(meas, ref_k)
                xn = advance(tk, xp, u, pp, w_at(tk, xp))
                zn, mn = np.array(impl.state(), dtype=float), np.asarray(mn).ravel()
            if k % every == 0:
                r = k // every
                # The plant memory as measured at t_k (odometry updated with the counts at t_k).
                X[r, :nw], X[r, nw:], M[r] = xp, z, mn
                U_arr[r], S_arr[r] = np.asarray(u).ravel(), float(st)
            xp, z, mp = xn, zn, mn
    if not np.all(np.isfinite(X)):
        row, col = np.argwhere(~np.isfinite(X))[0]
        bad_u = np.argwhere(~np.isfinite(U_arr[:row]))  # (at row: of the state's making)
        if len(bad_u):
            raise _singular_command(system.inputs, U_arr[bad_u[0][0]], float(t[bad_u[0][0]]))
        names = [*plant.states, *controller.state_names]
        raise JetgenError(f"the closed loop diverged: {names[col]} is not finite "
                          f"from t = {float(t[row]):.4g} s")  # fmt: skip
    data = np.column_stack([X[:, :nw], M, X[:, nw:], U_arr, S_arr])
    columns = {n: data[:, i] for i, n in enumerate(written_columns(system, plant, controller))}
    groups = {"states": list(system.states), "scheduler": list(controller.state_names),
              "inputs": list(system.inputs)}  # fmt: skip
    traj = Trajectory(
        t=np.asarray(t), columns=columns, system=system.name, controller=controller.name,
        scenario=scenario.name if scenario else None, mode=mode, values=values, groups=groups,
    )  # fmt: skip
    angles = controller.angle_outputs
    traj = add_derived_columns(system, plant, scenario, traj, values, pp, angles)
    if period is not None and hasattr(impl, "notes"):
        traj.notes = impl.notes()
    if shadow is not None:
        data = np.column_stack([X[:, :nw], M, Z_sh, U_sh, S_sh])
        names = written_columns(system, plant, controller)
        twin_traj = Trajectory(
            t=np.asarray(t), columns={n: data[:, i] for i, n in enumerate(names)},
            system=system.name, controller=controller.name, scenario=traj.scenario,
            mode=f"{mode}, lockstep {twin.name}", values=values, groups=groups,
        )  # fmt: skip
        traj.shadow = add_derived_columns(system, plant, scenario, twin_traj, values, pp,
                                          angles)
        if hasattr(twin, "notes"):
            traj.shadow.notes = twin.notes()
    return traj


@dataclass
class Run:
    """Everything a scenario run needs, resolved from names and overrides."""

    system: FlatSystem
    controller: Controller
    scenario: Scenario
    values: dict[str, float]
    options: dict[str, str]
    plant: Plant

    def simulate(self, duration: float | None = None, **kwargs) -> Trajectory:
        kwargs.setdefault("period", self.scenario.period)
        kwargs.setdefault("plant", self.plant)
        return simulate(
            self.system, self.controller, self.values,
            self.scenario.duration if duration is None else duration, scenario=self.scenario,
            **kwargs,
        )  # fmt: skip


def prepare(
    system: FlatSystem,
    controller: str | None = None,
    scenario: str | None = None,
    overrides: Mapping[str, object] | None = None,
) -> Run:
    """Resolve controller, scenario and parameters: defaults < scenario < overrides."""
    sc = system.scenario(scenario)
    if sc.plant is not None and sc.plant not in system.plants():
        raise JetgenError(f"{system.name}: scenario {sc.name!r} runs on plant {sc.plant!r}, which "
                          f"{system.name} does not make; plants: {', '.join(system.plants())}")
    if controller is not None:
        name = controller  # '' is a name too, and an unknown one: refused by build_controller
    else:
        name = sc.controller or system.controller_names()[0]
    # Options first: they select the graph whose initial-value names we then know.
    all_options = [*system.structural_options, system.plant_option(sc.plant)]
    option_names = {o.name for o in all_options}
    layers = [sc.values, dict(overrides or {})]
    opt_layers = [{k: v for k, v in layer.items() if k in option_names} for layer in layers]
    _, options = resolve([], all_options, *opt_layers)
    plant = system.plants()[options.pop("plant")]
    ctrl = system.build_controller(name, options)
    runtime = [o for o in system.options if o.runtime]
    numeric = list(system.params) + initial_params(plant, ctrl)
    _check_unique(system, ctrl, plant, [q.name for q in numeric] + [o.name for o in runtime])
    valid = {q.name for q in numeric} | option_names | {o.name for o in runtime}
    for layer in layers:
        for k in layer:
            if k not in valid:
                raise JetgenError(
                    f"{system.name}/{ctrl.name}: unknown parameter {k!r}; "
                    f"valid: {', '.join(sorted(valid))}"
                )
    num_layers = [{k: v for k, v in layer.items() if k not in option_names} for layer in layers]
    values, _ = resolve(numeric, runtime, *num_layers)
    return Run(system, ctrl, sc, values, options, plant)


def _check_unique(system: FlatSystem, ctrl, plant: Plant, numeric: list[str]) -> None:
    """A loop's columns and its parameters (the initial values of the plant's and the
    controller's states among them) each named once: a CSV column or a --set name that two
    things share is one of them lost."""
    written = written_columns(system, plant, ctrl)
    columns = ["t", *written, *model_columns(system, written),
               *(f"{y}_ref" for y in system.outputs), "e"]  # fmt: skip
    where = f"{system.name}/{ctrl.name} on plant {plant.name}"
    for what, names in (("column", columns), ("parameter", numeric)):
        seen: set[str] = set()
        for n in names:
            if n in seen:
                raise JetgenError(f"{where}: two {what}s are named {n!r} (the plant's states, "
                                  "the controller's, the inputs and their initial values "
                                  "are named apart); rename one")  # fmt: skip
            seen.add(n)


def record_inputs(run, samples: int, variant: str | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Measurements, reference jets and controller states along the scenario's sampled loop
    (for ``variant`` float, an angle the law reads modulo 2 pi as its principal value: what
    the float C's header asks for, and what jetgen's own loops give it)."""
    system, ctrl = run.system, run.controller
    traj = run.simulate(period=system.period)
    n = min(samples, len(traj.t))
    loop = ClosedLoop(system, ctrl, run.scenario, run.plant)
    measure, reference, _ = map(Evaluator, loop.sampled_parts(system.period, 1, native=False))
    pc = system.values_vector(run.values)
    X, Rf, Z = [], [], []
    for k in range(n):
        xp = np.array([traj[s][k] for s in run.plant.states])
        mp = np.array([traj[s][k] for s in run.plant.memory])
        X.append(measure(xp, mp, pc)[0])
        Rf.append(reference(traj.t[k], pc))
        Z.append(np.array([traj[s][k] for s in ctrl.state_names]))
    X, Rf = np.array(X), np.array(Rf).reshape(n, -1)
    for values, names in ((X, system.states), (Rf, ctrl.reference_names)):
        for i in principal_fields(names, ctrl, variant):
            values[:, i] = [principal_angle(v) for v in values[:, i]]
    return X, Rf, np.array(Z).reshape(n, -1)


def principal_fields(names: Sequence[str], controller: Controller,
                     variant: str | None) -> list[int]:  # fmt: skip
    """Which of the measured ``names`` the ``variant`` C is given as principal values: in
    float, the angles the law reads modulo 2 pi (``wraps``).  A float holds an hour of
    circling, 360 rad, to 3e-5 rad; its principal value to 1e-7 rad.  Double and fixed
    point take any angle (fixed point as a binary angle)."""
    return [i for i, n in enumerate(names) if variant == "float" and n in controller.wraps]


def angle_gap(difference: np.ndarray) -> np.ndarray:
    """Differences of angles in [-pi, pi): two headings a turn apart are the same heading."""
    return np.remainder(difference + math.pi, 2 * math.pi) - math.pi


def principal_angle(angle: float) -> float:
    """``angle`` in [-pi, pi]; a NaN or an infinity as it is (a bad measurement still)."""
    return math.remainder(angle, 2.0 * math.pi) if math.isfinite(angle) else angle
