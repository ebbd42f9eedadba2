"""C against Python: both closed loops on the same plant, the largest deviation per signal.

The tolerance table (also in the README) is enforced here and in the tests:

| variant | positions and other states | angles |
|---|---|---|
| double  | 1e-9 (round-off)           | 1e-9   |
| float   | 1e-4 m                     | 1e-4 rad |
| fixed   | 1e-3 m                     | 1e-3 rad |

A system whose scale the table does not fit declares its own (``FlatSystem.tolerances``).
Angles are compared modulo 2 pi: two headings a turn apart are the same heading.

``lockstep``: one closed loop, driven by the Python controller, with the C controller
stepped beside it on the very same measurements and references.  It measures the C
arithmetic alone, where two closed loops part for reasons of the plant's (a winch that
sticks in one run and slips in the other): the commands, states and status of the two
controllers are compared sample by sample, and the status must be identical.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import JetgenError
from .flatsys import FlatSystem
from .sil import build_sil, c_implementation, run_sil
from .sim import Run, Trajectory, add_derived_columns, angle_gap

TOLERANCES = {
    "double": {"position": 1e-9, "angle": 1e-9},
    "float": {"position": 1e-4, "angle": 1e-4},
    "fixed": {"position": 1e-3, "angle": 1e-3},
}


@dataclass
class Deviation:
    signal: str
    largest: float
    tolerance: float | None  # None: reported, not enforced

    @property
    def ok(self) -> bool:
        return self.tolerance is None or self.largest <= self.tolerance


@dataclass
class Comparison:
    system: str
    controller: str
    scenario: str
    variant: str
    deviations: list[Deviation]
    python: Trajectory
    c: Trajectory
    lockstep: bool = False

    @property
    def ok(self) -> bool:
        return all(d.ok for d in self.deviations)

    def report(self) -> str:
        how = " in lockstep" if self.lockstep else ""
        h = self.python.t[1] - self.python.t[0]
        lines = [f"{self.system}/{self.controller}/{self.scenario}: c-{self.variant} vs "
                 f"python{how}, {len(self.python.t)} samples at h = {h:g} s"]
        for d in self.deviations:
            tol = tolerance_text(d.tolerance) if d.tolerance is not None else "(not enforced)"
            mark = "ok" if d.ok else "OUTSIDE"
            lines.append(f"  {d.signal:<10} max |C - Python| = {d.largest:.3e}  tolerance {tol}"
                         f"  {mark if d.tolerance is not None else ''}".rstrip())  # fmt: skip
        return "\n".join(lines)


def fixed_scope() -> list[tuple[str, str, str]]:
    """(system, controller, scenario) wherever a system claims the fixed-point tolerance."""
    from . import systems

    return [(name, c, sc) for name in systems.names() for c, sc in systems.get(name).fixed_scope()]


def tolerance_text(tolerance: float) -> str:
    """A tolerance as compare prints it: the table's as 1e-03, a declared 1.5e-3 as 0.0015."""
    short = f"{tolerance:.0e}"
    return short if float(short) == tolerance else f"{tolerance:g}"


def tolerance_of(system: FlatSystem, signal: str, variant: str) -> float | None:
    """The tolerance a compared state is held to: the system's own (``tolerances``) where it
    declares one, else the table's for its kind; None for a signal only reported."""
    if signal not in system.compared:
        return None
    own = system.tolerances.get(variant)
    if isinstance(own, Mapping):
        own = own.get(signal)
    if own is not None:
        return float(own)
    kind = "angle" if signal in system.angles else "position"
    return TOLERANCES[variant][kind]


def compare(run: Run, variant: str, duration: float | None = None, directory=None,
            root=None, lockstep: bool = False,
            max_wall: float | None = None, progress: bool = False) -> Comparison:  # fmt: skip
    """Run the scenario with the Python and the C controller; same plant, same period
    (``lockstep``: one loop, the C controller beside the Python one, module doc).
    ``progress``: each loop's bar on stderr where it runs long."""
    system = run.system
    h = system.period
    implementation = c_implementation(variant, directory, root)
    if lockstep:
        python = run.simulate(duration, period=h, shadow=implementation, max_wall=max_wall,
                              progress=progress)  # fmt: skip
        return _deviations(run, variant, python, python.shadow, lockstep=True)
    c = run.simulate(duration, period=h, implementation=implementation, max_wall=max_wall,
                     progress=progress)  # fmt: skip
    python = _python_loop(run, duration, period=h, max_wall=max_wall, progress=progress)
    return _deviations(run, variant, python, c)


# The Python closed loops comparisons are held against, kept for the process: the double,
# float and fixed comparisons of one scenario read the same loop.  Only a system jetgen
# ships (its instance is built once and never changed in place); the key holds everything
# else the loop depends on.  A loop cut short by max_wall depends on the clock: not kept.
_PYTHON_LOOPS: dict[tuple, Trajectory] = {}


def _python_loop(run: Run, duration: float | None, **kwargs) -> Trajectory:
    from . import systems

    system = run.system
    shipped = systems.origin(system.name) == "jetgen" and systems.get(system.name) is system
    if not shipped or kwargs.get("max_wall") is not None:
        return run.simulate(duration, **kwargs)
    key = (system.name, run.controller.name, run.scenario.name, run.plant.name, duration,
           tuple(sorted(run.values.items())), tuple(sorted(run.options.items())),
           tuple(sorted((k, v) for k, v in kwargs.items() if k != "progress")))  # fmt: skip
    if key not in _PYTHON_LOOPS:
        _PYTHON_LOOPS[key] = run.simulate(duration, **kwargs)
    kept = _PYTHON_LOOPS[key]
    # a copy for the caller, who may label it or add columns (the arrays are only read)
    loop = copy.copy(kept)
    loop.columns, loop.derived = dict(kept.columns), list(kept.derived)
    loop.values, loop.groups = dict(kept.values), dict(kept.groups)
    return loop


def compare_sil(run: Run, variant: str, out=None, directory=None, root=None,
                duration: float | None = None,
                progress: bool = False) -> tuple[Comparison, Path]:  # fmt: skip
    """The SIL program (C controller, C plant) against the Python closed loop, over the
    scenario or ``duration`` seconds."""
    binary = build_sil(run.system.name, run.controller.name, variant, run.scenario.name,
                       out=out, generated=directory, root=root,
                       options=run.options, duration=duration)  # fmt: skip
    names, data, csv_path = run_sil(binary)
    python = _python_loop(run, duration, period=run.system.period, noise=False,  # the C plant:
                          progress=progress)  # no noise  # fmt: skip
    written = [n for n in python.names if n not in python.derived]
    if names != written or data.shape[0] != len(python.t):
        raise JetgenError(
            f"SIL output {csv_path} does not match the Python trajectory's columns or length"
        )
    c = Trajectory(t=data[:, 0], columns={n: data[:, i + 1] for i, n in enumerate(names[1:])},
                   system=python.system, controller=python.controller, scenario=python.scenario,
                   mode=f"sil c-{variant}")  # fmt: skip
    c = add_derived_columns(run.system, run.plant, run.scenario, c, run.values,
                            run.system.values_vector(run.values), run.controller.angle_outputs)
    return _deviations(run, variant, python, c), csv_path


def _deviations(run: Run, variant: str, python: Trajectory, c: Trajectory,
                lockstep: bool = False) -> Comparison:  # fmt: skip
    system = run.system
    deviations = []
    own = set(run.controller.state_names) | set(system.inputs) | {"status"}
    for name in python.columns:
        if lockstep and name not in own:
            continue  # the plant's columns: one run, identical by construction
        difference = python[name] - c[name]
        if name in system.angles:
            difference = angle_gap(difference)
        largest = float(np.max(np.abs(difference)))
        if lockstep:
            tolerance = 0.0 if name == "status" else None
        else:
            tolerance = tolerance_of(system, name, variant)
        deviations.append(Deviation(name, largest, tolerance))
    deviations.sort(key=lambda d: (d.tolerance is None, list(python.columns).index(d.signal)))
    return Comparison(system.name, run.controller.name, run.scenario.name, variant, deviations,
                      python, c, lockstep)  # fmt: skip
