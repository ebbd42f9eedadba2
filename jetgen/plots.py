"""Figures: trajectories as the thesis shows them, and pole sweeps (Fig. 3.8)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .sim import Trajectory  # noqa: E402

GROUP_TITLES = {"outputs": "flat outputs", "states": "states", "scheduler": "scheduled jets",
                "inputs": "inputs"}  # fmt: skip
# by_scale: a signal whose largest |value| is below a tenth of its panel's largest is drawn in a
# panel of its own scale (a drone's thrust of 5 N beside its torque of 0.008 N m drew the torque
# as a line at 0); at most three panels a group, the smallest signals sharing the last.
SCALE_STEP = 10.0
PANELS_PER_GROUP = 3


def plot_trajectories(
    runs: Sequence[Trajectory],
    path: str | Path,
    title: str | None = None,
    plane: tuple[str, str] | None = None,
    reference: Sequence[np.ndarray] | None = None,
    by_scale: bool = False,
) -> None:
    """States, scheduled jets and inputs over time; several runs overlay by label.

    A group ``outputs`` (``simulate --plot`` of a system whose flat outputs are not states:
    the PVTOL's centre of oscillation) is drawn first, each output with its reference.

    With ``by_scale`` (``simulate --plot``) a group's signals of very different sizes are
    drawn in panels of their own scales (``SCALE_STEP``); without it (the thesis's figures),
    one panel a group.

    With ``plane`` (two state names, e.g. the robot's x1, x2) the path in the
    plane is drawn on the left, as the thesis's robot and crane figures show
    it; ``reference`` adds the reference path there.  Without a plane, a state
    that is a flat output with a reference (``<name>_ref``) has it dashed beside
    it, in its colour (the first run's: the runs share a scenario).
    """
    groups = [g for g in GROUP_TITLES if any(r.groups.get(g) for r in runs)]
    panels = []  # (group, the names drawn in the panel)
    for group in groups:
        names = list(dict.fromkeys(n for r in runs for n in r.groups.get(group, [])))
        if by_scale:
            panels += [(group, part) for part in _by_scale(runs, names, _dashed(group, plane))]
        else:
            panels.append((group, names))
    rows = len(panels)
    if plane:
        fig = plt.figure(figsize=(13, 2.6 * rows + 0.4))
        grid = fig.add_gridspec(rows, 2, width_ratios=[1, 1.5])
        ax_plane = fig.add_subplot(grid[:, 0])
        axes = [fig.add_subplot(grid[i, 1]) for i in range(rows)]
        for ax in axes[1:]:
            ax.sharex(axes[0])
    else:
        fig, axes = plt.subplots(rows, 1, figsize=(8, 2.6 * rows), sharex=True)
        axes = list(np.atleast_1d(axes))
    styles = ["-", "--", ":", "-."]
    for ax, (group, names) in zip(axes, panels, strict=True):
        for k, run in enumerate(runs):
            for name in (n for n in run.groups.get(group, []) if n in names):
                label = name if len(runs) == 1 else f"{name} ({run.controller})"
                (line,) = ax.plot(run.t, run[name], styles[k % len(styles)], label=label)
                if _dashed(group, plane) and k == 0 and f"{name}_ref" in run.columns:
                    ax.plot(run.t, run[f"{name}_ref"], "--", color=line.get_color(),
                            alpha=0.6, label=f"{name}_ref")  # fmt: skip
        ax.set_ylabel(GROUP_TITLES[group])
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncol=2)
    axes[-1].set_xlabel("t [s]")
    if plane:
        a, b = plane
        if reference is None and all(f"{n}_ref" in runs[0].columns for n in plane):
            reference = [runs[0][f"{n}_ref"] for n in plane]  # the scenario's own reference
        if reference is not None:
            ax_plane.plot(reference[0], reference[1], color="0.6", linewidth=3, alpha=0.5,
                          label="reference")  # fmt: skip
        for k, run in enumerate(runs):
            ax_plane.plot(run[a], run[b], styles[k % len(styles)], label=run.controller)
            ax_plane.plot(run[a][0], run[b][0], "ko", markersize=4)
        ax_plane.plot(0.0, 0.0, "k+", markersize=10)
        ax_plane.set_xlabel(a)
        ax_plane.set_ylabel(b)
        ax_plane.set_aspect("equal", adjustable="datalim")
        ax_plane.grid(True, alpha=0.3)
        ax_plane.legend(loc="best", fontsize="small")
    first = runs[0]
    fig.suptitle(title or f"{first.system} / {' vs '.join(r.controller for r in runs)}"
                 + (f" / {first.scenario}" if first.scenario else ""))  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _dashed(group: str, plane) -> bool:
    """Whether a group's signals have their references (``<name>_ref``) dashed beside them:
    the flat outputs' always, the states' where no plane draws the reference path."""
    return group == "outputs" or (group == "states" and not plane)


def _by_scale(runs: Sequence[Trajectory], names: Sequence[str], with_ref: bool) -> list[list[str]]:
    """``names`` split into panels by their largest |value| over the runs (a state's dashed
    reference counted with it where drawn): from the largest down, a signal joins the last
    panel if it is at least 1/SCALE_STEP of that panel's largest (or is all zero, or the
    group has its PANELS_PER_GROUP), else starts one; each panel keeps the group's order."""

    def peak(name: str) -> float:
        columns = [name, f"{name}_ref"] if with_ref else [name]
        values = [np.abs(np.asarray(r[c], dtype=float)) for r in runs for c in columns
                  if c in r.columns]  # fmt: skip
        finite = np.concatenate(values) if values else np.zeros(0)
        finite = finite[np.isfinite(finite)]
        return float(finite.max()) if finite.size else 0.0

    peaks = {name: peak(name) for name in names}
    tops: list[float] = []
    panel_of = {}
    for name in sorted(names, key=lambda n: -peaks[n]):
        if not tops or (peaks[name] < tops[-1] / SCALE_STEP and peaks[name] > 0
                        and len(tops) < PANELS_PER_GROUP):  # fmt: skip
            tops.append(peaks[name])
        panel_of[name] = len(tops) - 1
    return [[n for n in names if panel_of[n] == i] for i in range(len(tops))]


def plot_curves(
    x: np.ndarray,
    curves: Mapping[str, np.ndarray],
    path: str | Path,
    xlabel: str,
    ylabel: str,
    title: str,
    log: bool = False,
) -> None:
    """Several named curves over one axis (distance errors over time, for instance)."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, (label, values) in enumerate(curves.items()):
        ax.plot(x, values, ["-", "--", ":", "-."][k % 4], label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_pole_sweep(
    grid: np.ndarray,
    curves: Mapping[str, np.ndarray],
    path: str | Path,
    xlabel: str,
    title: str,
    dashed: Sequence[str] = (),
) -> None:
    """Largest closed-loop pole against a swept parameter, with the stability line."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, values in curves.items():
        ax.plot(grid, values, "--" if label in dashed else "-", label=label)
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("max Re(lambda_i)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_axes(traj: Trajectory, names: Sequence[str], path: str | Path, title: str,
              inputs: Sequence[str] = ()) -> None:  # fmt: skip
    """One panel per coordinate, the run solid and its reference ``<name>_ref`` dashed (as
    the thesis draws its experiments), and the inputs in a last panel."""
    rows = len(names) + (1 if inputs else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(7, 1.9 * rows + 0.6), sharex=True)
    for ax, name in zip(axes, names, strict=False):
        ax.plot(traj.t, traj[name], "-", label=name)
        if f"{name}_ref" in traj.columns:
            ax.plot(traj.t, traj[f"{name}_ref"], "--", color="0.4", label="reference")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    if inputs:
        for name in inputs:
            axes[-1].plot(traj.t, traj[name], label=name)
        axes[-1].set_ylabel("inputs")
        axes[-1].grid(True, alpha=0.3)
        axes[-1].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
