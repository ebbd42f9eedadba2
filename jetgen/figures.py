"""``make figures``: the thesis's figures from the project's own runs, their gallery, and the
reproduction report.

``python -m jetgen.figures [DOCS]`` (default ``docs``) writes ``DOCS/figures/*.png`` - the
figures ``make demo`` draws, the robot's others (Figs 4.7-4.13, 4.15, 4.17-4.21), each titled
with the thesis figure it reproduces and the reference drawn where there is one, and the
campaign plots of ``jetgen/campaigns.py`` that stand for a figure - ``DOCS/README.md``, the
gallery, and ``DOCS/REPRODUCTION.md`` (jetgen/reproduction.py: every claim of chapters 3-5,
measured and judged).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import demo, reproduction, systems  # noqa: E402
from .campaigns import CAMPAIGNS  # noqa: E402
from .cli import module_entry, output_directory
from .measures import reduced_system_heading  # noqa: E402
from .plots import plot_trajectories  # noqa: E402
from .sweep import execute, plot  # noqa: E402

# (file in docs/figures, thesis figure, what it shows): from make demo's functions
DEMO = [
    ("fig3.8_robustness_linear2.png", "Fig. 3.8", "largest closed-loop pole over c, state "
     "feedback against JSC"),
    ("fig4.4_unicycle.png", "Fig. 4.4", "stabilization from (-10, 10), JSC and DFL"),
    ("fig4.5_unicycle.png", "Fig. 4.5", "the same with delta = 1: DFL keeps turning"),
    ("fig4.6_unicycle.png", "Fig. 4.6", "jsc-direct unwinds from 50 rad"),
    ("fig4.14_unicycle.png", "Fig. 4.14", "circle tracking with delta = 3, JSC and DFL"),
    ("fig5.5_overhead_crane.png", "Fig. 5.5", "crane stabilization at (1, -3)"),
    ("fig5.6_overhead_crane.png", "Fig. 5.6", "the same with 1.5 N of Coulomb friction"),
    ("fig5.7_overhead_crane.png", "Fig. 5.7", "circle tracking, no friction"),
    ("fig5.8_overhead_crane.png", "Fig. 5.8", "circle tracking, 1.5 N of friction"),
    ("fig5.9_overhead_crane_distance.png", "Fig. 5.9", "distance error (5.74) under friction"),
    ("fig5.11-5.12_overhead_crane_t2_laws.png", "Figs 5.11-5.12", "the T2 laws on Table "
     "5.3"),
    ("fig5.15_spidercrane.png", "Fig. 5.15", "SpiderCrane: the controller on at 3.5 s"),
    ("fig5.16_spidercrane.png", "Fig. 5.16", "SpiderCrane: the load held off from 1 s to 4 s"),
    ("fig5.17-5.18_spidercrane.png", "Figs 5.17-5.18", "SpiderCrane: circle, a push at 2.7 s"),
]  # fmt: skip
# every campaign of make campaigns, under the thesis figure or table it stands for
SWEPT = [(name, study.figure) for name, study in CAMPAIGNS.items()]
# drawn here from the robot's scenarios (demo draws the others)
MORE = [
    ("fig4.7-4.8_unicycle.png", "Figs 4.7-4.8", "jsc-direct from (10, 0.1, 50 rad): kp = 10 "
     "stalls in arctangent jumps, kp = 100 converges"),
    ("fig4.9_unicycle.png", "Fig. 4.9", "jsc-direct from (15, 10, 2) ends at heading -pi"),
    ("fig4.10_unicycle.png", "Fig. 4.10", "the switching controller from (15, 10, 2) (the "
     "thesis gives no start): backwards from t = 0, heading 0 at the end"),
    ("fig4.11-4.12_unicycle.png", "Figs 4.11-4.12", "switching from (0, -4, 1), on the "
     "switching surface (the thesis gives no start): T_beta = 0 chatters in place, T_beta = "
     "0.5 s converges"),
    ("fig4.13_unicycle.png", "Fig. 4.13", "circle tracking without disturbance, JSC and DFL"),
    ("fig4.15_reduced_system.png", "Fig. 4.15", "the reduced system (4.86) from x(0) = 0: "
     "the final heading by the sign of chi1(0)"),
    ("fig4.17_fouzy.png", "Fig. 4.17", "Table 4.7 on the Fouzy plant at 100 Hz, psi (4.111)"),
    ("fig4.18_fouzy.png", "Fig. 4.18", "Table 4.7 on the Fouzy plant, psi (4.112)"),
    ("fig4.19_fouzy.png", "Fig. 4.19", "Table 4.8 on the Fouzy plant: the switching "
     "controller"),
    ("fig4.20-4.21_fouzy.png", "Figs 4.20-4.21", "Table 4.9 on the Fouzy plant: the circle "
     "and the distance to it, without and with measurement noise"),
]  # fmt: skip
# what chapters 3-5 show that no figure here draws
NOT_DRAWN = ["Fig. 4.16 (a photograph of Fouzy III)",
             "Fig. 5.10 (a drawing of the crane at the singularity x2 = 0)",
             "Fig. 5.13 (the SpiderCrane set-up)",
             "Fig. 5.14 (the winches' friction measured on the rig: jetgen's winch model is "
             "chosen to match it, row 5.6-fig5.14 of REPRODUCTION.md)"]  # fmt: skip


def _named(traj, label):
    traj.controller = label
    return traj


def _robot(work: Path) -> None:
    """The robot's figures that make demo does not draw: Figs 4.7-4.13, 4.15, 4.17-4.21."""
    robot = systems.get("unicycle")

    def run(scenario, controller=None, duration=None, label=None, **values):
        traj = demo.robot_run(controller, scenario, duration, **values)
        return _named(traj, label or traj.controller)

    switch = {"x1_0": 0.0, "x2_0": -4.0, "x3_0": 1.0}
    figures = [
        ("fig4.7-4.8", [run("table4.3", label="kp = 10"), run("table4.4", label="kp = 100")],
         "Figs 4.7-4.8: jsc-direct from (10, 0.1, 50 rad)"),
        ("fig4.9", [run("table4.5")], "Fig. 4.9: jsc-direct ends at heading -pi"),
        ("fig4.10", [run("table4.5", "jsc-switching")],
         "Fig. 4.10: the switching controller from (15, 10, 2)"),
        ("fig4.11-4.12", [run("table4.1", "jsc-switching", 20.0, "T_beta = 0", T_beta=0.0,
                              **switch),
                          run("table4.1", "jsc-switching", 20.0, "T_beta = 0.5 s", T_beta=0.5,
                              **switch)],
         "Figs 4.11-4.12: switching from (0, -4, 1), without and with dwell time"),
        ("fig4.13", [run("table4.6", "jsc"), run("table4.6", "dfl")],
         "Fig. 4.13: circle tracking, no disturbance"),
    ]  # fmt: skip
    for tag, runs, title in figures:
        reference = demo._reference(robot, runs[0]) if tag == "fig4.13" else None
        plot_trajectories(runs, work / f"{tag}_unicycle.png", title, plane=robot.plane,
                          reference=reference)  # fmt: skip
    fouzy = [
        ("fig4.17", [run("table4.7", label="jsc, psi (4.111)")],
         "Fig. 4.17: Table 4.7 on the Fouzy plant, psi by (4.111)"),
        ("fig4.18", [run("table4.7", psi="reference", label="jsc, psi (4.112)")],
         "Fig. 4.18: Table 4.7 on the Fouzy plant, psi by (4.112)"),
        ("fig4.19", [run("table4.8")], "Fig. 4.19: Table 4.8 on the Fouzy plant, switching"),
    ]  # fmt: skip
    for tag, runs, title in fouzy:
        plot_trajectories(runs, work / f"{tag}_fouzy.png", title, plane=robot.plane)
    quiet = run("table4.9", label="jsc")
    noisy = run("table4.9", label="jsc, noise 1 mm / 2 mrad", noise_pos=1e-3, noise_head=2e-3)
    errors = {t.controller: demo._load_error(robot, t) for t in (quiet, noisy)}
    _circle_figure(work / "fig4.20-4.21_fouzy.png", robot, quiet, errors)
    _reduced_system(work / "fig4.15_reduced_system.png")


def _circle_figure(path, robot, traj, errors):
    """Fig. 4.20's path on the circle beside Fig. 4.21's distance to it."""
    reference = demo._reference(robot, traj)
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6))
    left.plot(reference[0], reference[1], color="0.6", linewidth=3, alpha=0.5, label="reference")
    left.plot(traj["x1"], traj["x2"], label=traj.controller)
    left.set(xlabel="x1 [m]", ylabel="x2 [m]", aspect="equal", title="Fig. 4.20: the path")
    for k, (label, e) in enumerate(errors.items()):
        right.semilogy(traj.t, np.maximum(e, 1e-9), ["-", "--"][k], label=label)
    right.set(xlabel="t [s]", ylabel="distance to the reference [m]",
              title="Fig. 4.21: the error in position")  # fmt: skip
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle("Figs 4.20-4.21: Table 4.9 on the Fouzy plant at 100 Hz")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _reduced_system(path):
    """Fig. 4.15 with Table 4.5's gains (double poles at -2 and -4)."""
    values = systems.get("unicycle").scenario("table4.5").values
    gains = tuple(values[n] for n in ("k1", "k2", "k3", "k4"))
    t = np.linspace(0.0, 6.0, 301)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for angle in np.linspace(-np.pi, np.pi, 17)[:-1] + np.pi / 32:
        c1, c2 = np.cos(angle), np.sin(angle)
        ax.plot(
            t,
            reduced_system_heading((0.0, c1, 0.0, c2), t, gains),
            "-" if c1 < 0 else "--",
            linewidth=1,
        )
    for c2 in (1.0, -1.0):
        ax.plot(t, reduced_system_heading((0.0, 0.0, 0.0, c2), t, gains), "k:", linewidth=1.5)
    ax.set(
        xlabel="t [s]",
        ylabel="x3 = atan2(chi2, chi1) [rad]",
        title="Fig. 4.15: (4.86) from x(0) = 0; chi1(0) < 0 solid, > 0 dashed, = 0 dotted",
    )
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _order(entry):
    """Thesis order: chapter, then figure number (Figs 4.7-4.8 sorts as 4.7)."""
    numbers = entry[1].split()[1].split("-")[0].split(".")
    return int(numbers[0]), int(numbers[1])


@module_entry("python -m jetgen.figures", __doc__.split("\n")[0])
def main(ap, argv: list[str] | None) -> int:
    ap.add_argument("docs", nargs="?", default="docs", help="where figures/, README.md go")
    docs = Path(ap.parse_args(argv).docs)
    figures = output_directory(docs / "figures")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for step in (demo.fig_3_8, demo.robot_figures, demo.crane_figures,
                     demo.spidercrane_figures):  # fmt: skip
            step(work)
        _robot(work)
        for name, _, _ in DEMO + MORE:
            shutil.copy(work / name, figures / name)
    swept = []
    for name, figure in SWEPT:
        what, campaign, _ = CAMPAIGNS[name]
        result = execute(campaign, workers=None, progress=False)
        plot(result, figures / f"{name}.png")
        good = sum(int(r["converged"]) for r in result.rows)
        found = [f"{good} of {len(result.rows)} runs converged", *result.summary()[1:2]]
        swept.append((f"{name}.png", figure, what, found))
    lines = ["# Figure gallery", "",
             "Written by `make figures` from the project's own runs; each figure is titled "
             "with the thesis figure it reproduces. The gallery shows; it does not judge (the "
             "verdicts, claim by claim, are in [REPRODUCTION.md](REPRODUCTION.md)): a "
             "figure that differs from the thesis's is here as it came out (Fig. 4.5's JSC "
             "heading, for one, wanders after 8 s: near 1e-7 m the singular threshold eps = "
             "1e-6 holds the reference, see tests/test_unicycle.py).", ""]  # fmt: skip
    for name, figure, what in sorted(DEMO + MORE, key=_order):
        lines += [f"## {figure}: {what}", "", f"![{figure}](figures/{name})", ""]
    lines += ["## Campaigns (`make campaigns`)", "", "Each a `jetgen sweep` campaign "
              "(jetgen/campaigns.py), run here on every core.", ""]  # fmt: skip
    for name, figure, what, found in swept:
        title = what if what.startswith(figure) else f"{what} ({figure})"
        lines += [f"### {title}", "", *(f"{line.strip()}." for line in found), "",
                  f"![{what}](figures/{name})", ""]  # fmt: skip
    lines += [
        "## Not drawn",
        "",
        "Figures of chapters 3-5 without a run of their own here:",
        "",
        *(f"- {m}" for m in NOT_DRAWN),
        "",
    ]
    (docs / "README.md").write_text("\n".join(lines))
    written = reproduction.main([str(docs / "REPRODUCTION.md")])
    print(
        f"figures: {len(DEMO) + len(MORE) + len(swept)} figures in {figures} and the gallery "
        f"{docs / 'README.md'} ({time.perf_counter() - start:.0f} s)",
        file=sys.stderr,
    )
    return written


if __name__ == "__main__":
    sys.exit(main())
