"""``make demo``: the thesis's figures that the current pipeline reproduces.

Run as ``python -m jetgen.demo [OUTDIR]`` (default ``out/demo``); prints what
it measures and writes one PNG per figure plus the trajectories as CSV.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from . import systems
from .analysis import closed_loop_poles, largest_pole, largest_pole_sweep, stable_interval
from .cli import module_entry, output_directory
from .controller import identifier
from .plots import plot_axes, plot_curves, plot_pole_sweep, plot_trajectories
from .sim import prepare, reference_path


def _say(text: str) -> None:
    print(text, flush=True)


def fig_3_8(out: Path) -> None:
    """Robustness of JSC vs static state feedback on the perturbed system (3.60)."""
    system = systems.get("linear2")
    grid = np.linspace(-5.0, 30.0, 1401)
    curves, intervals = {}, {}
    for label, name, kp in [("state feedback", "state-feedback", None),
                            ("JSC kp=5", "jsc", 5.0), ("JSC kp=10", "jsc", 10.0)]:  # fmt: skip
        overrides = {"k": 1.0} | ({"kp": kp} if kp is not None else {})
        run = prepare(system, name, "nominal", overrides)
        curves[label] = largest_pole_sweep(system, run.controller, "c", grid, run.values)
        refine = largest_pole(system, run.controller, run.values, "c")
        intervals[label] = stable_interval(grid, curves[label], refine)
    path = out / "fig3.8_robustness_linear2.png"
    plot_pole_sweep(grid, curves, path, "c", "Fig. 3.8: largest closed-loop pole, k = 1",
                    dashed=["state feedback"])  # fmt: skip
    for label, iv in intervals.items():
        _say(f"  {label:<15} stable for c in ({iv[0]:.4f}, {iv[1]:.4f})")
    _say(f"  wrote {path}")


def linear2_perturbed(out: Path) -> None:
    system = systems.get("linear2")
    runs = []
    for name in ("jsc", "state-feedback"):
        run = prepare(system, name, "perturbed")
        traj = run.simulate(period=None)
        traj.to_csv(out / f"linear2_{name}_perturbed.csv")
        runs.append(traj)
        _say(f"  {name:<15} c = {run.values['c']:g}: |x(10)| = "
             f"{np.hypot(traj.final('x1'), traj.final('x2')):.3g}")  # fmt: skip
    path = out / "linear2_perturbed.png"
    title = "linear2, c = 4: JSC (kp = 10) converges, state feedback diverges"
    plot_trajectories(runs, path, title)
    _say(f"  wrote {path}")


def chain3_drift(out: Path) -> None:
    system = systems.get("chain3")
    runs = []
    for name, overrides in [("state-feedback", {}), ("jsc", {}), ("jsc", {"q1": 100, "q2": 30})]:
        run = prepare(system, name, "drift", overrides)
        traj = run.simulate()
        poles = closed_loop_poles(system, run.controller, run.values)
        slowest = poles[-3:].real.mean()
        runs.append(traj)
        _say(f"  {name:<15} q1={run.values['q1']:<5g} steady y = {traj.final('y'):.4f}, "
             f"slowest poles at {slowest:.4f}")  # fmt: skip
    path = out / "chain3_drift.png"
    plot_trajectories(runs, path, "chain3 with drift c = 1: steady error vs tracking gain")
    _say(f"  wrote {path}")


def robot_run(controller, scenario, duration=None, **overrides):
    """A robot run to plot: the scheduled velocity (and DFL's gamma), not the logic's memory."""
    traj = prepare(systems.get("unicycle"), controller, scenario, overrides).simulate(duration)
    traj.groups["scheduler"] = [n for n in traj.groups["scheduler"]
                                if n in ("chi1", "chi2", "gamma")]  # fmt: skip
    return traj


def _robot_runs(scenario, controllers, **overrides):
    return systems.get("unicycle"), [robot_run(c, scenario, **overrides) for c in controllers]


def _reference(system, traj):
    """The scenario's reference path at the trajectory's samples (rows y1_ref, y2_ref)."""
    return reference_path(system, system.scenario(traj.scenario), traj.values, traj.t)


def robot_figures(out: Path) -> None:
    """Figs. 4.4, 4.5, 4.6, 4.14 and the 100 Hz experiment of Table 4.9."""
    figures = [
        ("fig4.4", "table4.1", ("jsc", "dfl"), {}, "Fig. 4.4: stabilization, no disturbance"),
        ("fig4.5", "table4.1", ("jsc", "dfl"), {"delta": 1.0},
         "Fig. 4.5: delta = 1, DFL keeps turning"),
        ("fig4.6", "table4.2", ("jsc-direct",), {}, "Fig. 4.6: jsc-direct unwinds from 50 rad"),
        ("fig4.14", "table4.6", ("jsc", "dfl"), {"delta": 3.0},
         "Fig. 4.14: circle tracking with delta = 3"),
        ("table4.9_fouzy", "table4.9", ("jsc",), {},
         "Table 4.9: circle on the Fouzy plant at 100 Hz"),
    ]  # fmt: skip
    for tag, scenario, controllers, overrides, title in figures:
        system, runs = _robot_runs(scenario, controllers, **overrides)
        reference = _reference(system, runs[0]) if scenario in ("table4.6", "table4.9") else None
        path = out / f"{tag}_unicycle.png"
        plot_trajectories(runs, path, title, plane=system.plane, reference=reference)
        for traj in runs:
            traj.to_csv(out / f"{tag}_unicycle_{traj.controller}.csv")
            if reference is not None:
                err = np.hypot(traj["x1"] - reference[0], traj["x2"] - reference[1])
                tail = err[traj.t > traj.t[-1] - 10.0].mean()
                _say(f"  {tag:<15} {traj.controller:<11} residual distance {tail:.3g} m")
            else:
                _say(f"  {tag:<15} {traj.controller:<11} |x(T)| = "
                     f"{np.hypot(traj.final('x1'), traj.final('x2')):.3g} m, "
                     f"x3(T) = {traj.final('x3'):.4g} rad")  # fmt: skip
        _say(f"  wrote {path}")


def _load_error(system, traj):
    ref = _reference(system, traj)
    return np.hypot(traj["x1"] - ref[0], traj["x2"] - ref[1])


def crane_figures(out: Path) -> None:
    """Figs 5.5-5.9 (JSC against DFL, Coulomb friction) and the T2 laws on Tables 5.1-5.3."""
    system = systems.get("overhead-crane")
    figures = [
        ("fig5.5", "table5.1", {}, "Fig. 5.5: stabilization at (1, -3), no friction"),
        ("fig5.6", "table5.1", {"delta": 1.5}, "Fig. 5.6: delta = 1.5 N on the trolley"),
        ("fig5.7", "table5.2", {}, "Fig. 5.7: circle tracking, no friction"),
        ("fig5.8", "table5.2", {"delta": 1.5}, "Fig. 5.8: circle tracking, delta = 1.5 N"),
    ]
    for tag, scenario, overrides, title in figures:
        runs = [prepare(system, c, scenario, overrides).simulate(period=system.period)
                for c in ("jsc", "dfl")]  # fmt: skip
        reference = _reference(system, runs[0]) if scenario == "table5.2" else None
        for traj in runs:
            traj.groups["states"] = ["x1", "x2", "L1", "L2"]
            traj.groups["scheduler"] = [n for n in traj.groups["scheduler"] if "chi" in n]
            traj.to_csv(out / f"{tag}_crane_{traj.controller}.csv")
        path = out / f"{tag}_overhead_crane.png"
        plot_trajectories(runs, path, title, plane=system.plane, reference=reference)
        errors = {t.controller: _load_error(system, t) for t in runs}
        for name, e in errors.items():
            _say(f"  {tag:<7} {name:<4} |e|(10 s) = {e[1000]:.4g} m, mean |e| over the last "
                 f"5 s = {e[-500:].mean():.4g} m")  # fmt: skip
        if tag == "fig5.8":
            path9 = out / "fig5.9_overhead_crane_distance.png"
            plot_curves(runs[0].t, errors, path9, "t [s]", "distance to the reference [m]",
                        "Fig. 5.9: distance error (5.74), delta = 1.5 N", log=True)  # fmt: skip
            _say(f"  wrote {path9}")
        _say(f"  wrote {path}")
    _say("  T2 laws (jsc, t1=simple), |e| at the end / largest |e| after 5 s:")
    curves = {}
    for scenario in ("table5.1", "table5.2", "table5.3"):
        for t2 in ("pd", "ff", "ratio", "exact", "approx"):
            traj = prepare(system, "jsc", scenario, {"t2": t2}).simulate(period=system.period)
            e = _load_error(system, traj)
            if scenario == "table5.3":
                curves[f"t2={t2}"] = e
            _say(f"    {scenario} t2={t2:<7} {e[-1]:.2e} m / {e[500:].max():.2e} m")
    path = out / "fig5.11-5.12_overhead_crane_t2_laws.png"
    plot_curves(traj.t, curves, path, "t [s]", "distance to (1, -3) [m]",
                "Table 5.3 (m2 = 10): every T2 law converges here", log=True)  # fmt: skip
    _say(f"  wrote {path}")


def spidercrane_figures(out: Path) -> None:
    """Figs 5.15-5.18 on the laboratory-like plant: per axis, with the reference dashed."""
    system = systems.get("spidercrane")
    figures = [
        ("fig5.15", "stabilize", "Fig. 5.15: the load swings, the controller is on at 3.5 s"),
        ("fig5.16", "blocked", "Fig. 5.16: the load held 10 cm off from 1 s to 4 s"),
        ("fig5.17-5.18", "circle", "Figs 5.17-5.18: circle at 0.9 Hz, a push at 2.7 s"),
    ]
    for tag, scenario, title in figures:
        traj = prepare(system, "jsc", scenario).simulate()
        traj.to_csv(out / f"{tag}_spidercrane.csv")
        path = out / f"{tag}_spidercrane.png"
        plot_axes(traj, ("x1", "x2", "x3"), path, title, inputs=("u1", "u2", "u3"))
        e = traj["e"]
        _say(
            f"  {tag:<13} |e| at the end {e[-1]:.3g} m, largest |e| in the last second "
            f"{e[traj.t > traj.t[-1] - 1].max():.3g} m, slack samples {traj['slack'][-1]:.0f}"
        )
        _say(f"  wrote {path}")


def c_export(out: Path) -> None:
    """Generate the C of every controller, run SIL programs, overlay C on Python."""
    from .codegen import all_targets, generate
    from .compare import compare_sil, tolerance_text

    targets = all_targets()
    for name, controller, variant in targets:
        generate(name, controller, variant, out / "generated" / name / controller / variant)
    _say(f"  generated {len(targets)} controllers into {out / 'generated'}")
    cases = [("linear2", "jsc", "perturbed"), ("chain3", "jsc", "drift"),
             ("unicycle", "jsc", "table4.1"), ("unicycle", "jsc", "table4.9"),
             ("overhead-crane", "jsc", "table5.1")]  # fmt: skip
    for name, controller, scenario in cases:
        system = systems.get(name)
        run = prepare(system, controller, scenario)
        overlays = []
        for variant in ("double", "float"):
            result, csv_path = compare_sil(run, variant, out=out / "sil" / name / variant)
            worst = max((d for d in result.deviations if d.tolerance is not None),
                        key=lambda d: d.largest)  # fmt: skip
            _say(f"  SIL {name}/{controller}/{scenario} c-{variant}: largest deviation "
                 f"{worst.signal} {worst.largest:.2e} (tolerance "
                 f"{tolerance_text(worst.tolerance)}) "
                 f"{'ok' if result.ok else 'OUTSIDE'}")  # fmt: skip
            result.c.controller = f"{controller} c-{variant}"
            result.c.groups = {"states": list(system.states), "inputs": list(system.inputs)}
            overlays.append(result.c)
        python = result.python
        python.controller = f"{controller} python"
        python.groups = {"states": list(system.states), "inputs": list(system.inputs)}
        path = out / f"sil_{name}_{identifier(scenario)}.png"
        plot_trajectories([python, *overlays], path,
                          f"{name}/{controller}/{scenario}: SIL programs over Python",
                          plane=system.plane)  # fmt: skip
        _say(f"  wrote {path}")


@module_entry("python -m jetgen.demo", __doc__.split("\n")[0])
def main(ap, argv: list[str] | None) -> int:
    ap.add_argument("out", nargs="?", default="out/demo", help="output directory")
    out = output_directory(ap.parse_args(argv).out)
    steps = [
        ("Fig. 3.8 robustness sweep (linear2)", fig_3_8),
        ("linear2 on the perturbed plant", linear2_perturbed),
        ("chain3 with a constant drift", chain3_drift),
        ("mobile robot, chapter 4", robot_figures),
        ("overhead crane, chapter 5", crane_figures),
        ("SpiderCrane, section 5.6", spidercrane_figures),
        ("C export and SIL programs", c_export),
    ]
    for k, (title, fn) in enumerate(steps, 1):
        start = time.perf_counter()
        _say(f"[{k}/{len(steps)}] {title}")
        fn(out)
        _say(f"  ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
