"""The committed gallery (make figures): every figure it shows is committed, every committed
figure is shown, and each is the one jetgen/figures.py draws; and what a run's figure draws."""

import re
from pathlib import Path

import numpy as np

from jetgen import figures
from jetgen.campaigns import CAMPAIGNS

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_the_gallery_shows_exactly_the_committed_figures_each_under_its_thesis_figure():
    text = (DOCS / "README.md").read_text()
    shown = re.findall(r"!\[[^\]]*\]\(figures/([^)]+)\)", text)
    committed = sorted(p.name for p in (DOCS / "figures").glob("*.png"))
    assert sorted(shown) == committed
    drawn = [name for name, _, _ in figures.DEMO + figures.MORE]
    drawn += [f"{n}.png" for n, _ in figures.SWEPT]
    assert sorted(drawn) == committed
    for name, figure, _ in figures.DEMO + figures.MORE:
        assert f"## {figure}: " in text and (DOCS / "figures" / name).stat().st_size > 10_000
    assert "## Not drawn" in text
    assert sorted(n for n, _ in figures.SWEPT) == sorted(CAMPAIGNS)  # every campaign is shown


def test_a_flat_output_without_a_plane_is_drawn_with_its_reference_dashed(tmp_path, monkeypatch):
    """simulate --plot of a system without a plane (a pendulum's angle, a tank's level): the
    state that has a reference column gets it dashed in its colour; the others none."""
    from jetgen import plots
    from jetgen.sim import Trajectory

    t = np.linspace(0.0, 1.0, 11)
    run = Trajectory(t, {"th": t**2, "w": 2 * t, "th_ref": t, "tau": -t}, "pendulum", "jsc",
                     "swingup", groups={"states": ["th", "w"], "inputs": ["tau"]})  # fmt: skip
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    plots.plot_trajectories([run], tmp_path / "run.png")
    states = figures[0].axes[0]
    lines = {line.get_label(): line for line in states.get_lines()}
    assert set(lines) == {"th", "th_ref", "w"}
    assert np.array_equal(lines["th_ref"].get_ydata(), t)
    assert lines["th_ref"].get_linestyle() == "--"
    assert lines["th_ref"].get_color() == lines["th"].get_color()
    assert (tmp_path / "run.png").stat().st_size > 0


def test_signals_of_very_different_sizes_get_panels_of_their_own_scale(tmp_path, monkeypatch):
    """A planar drone's thrust (about 5 N) beside its torque (below 0.01 N m) drew the torque
    as a line at 0: with by_scale (simulate --plot) a signal below a tenth of its panel's
    largest starts a panel of its own, a state's reference counts with it, a signal that is
    all zero joins the last panel, a group takes three panels at most; the thesis's figures
    keep one panel a group."""
    from jetgen import plots
    from jetgen.sim import Trajectory

    t = np.linspace(0.0, 1.0, 11)
    columns = {"x": 0.05 * t, "x_ref": 3 + 0 * t, "th": 0.1 * np.sin(t), "dth": 0.02 * t,
               "f": 0 * t, "T": 5 + t, "tau": 0.008 * t, "a": 1e-3 * t, "b": 1e-5 * t,
               "c": 1e-7 * t}  # fmt: skip
    run = Trajectory(t, columns, "drone", "jsc", "circle",
                     groups={"states": ["x", "th", "dth", "f"],
                             "inputs": ["T", "tau", "a", "b", "c"]})  # fmt: skip
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)

    def panels():
        figure = figures.pop()
        return [sorted(line.get_label() for line in ax.get_lines()) for ax in figure.axes]

    plots.plot_trajectories([run], tmp_path / "run.png", by_scale=True)
    assert panels() == [["x", "x_ref"], ["dth", "f", "th"], ["T"], ["a", "tau"], ["b", "c"]]
    plots.plot_trajectories([run], tmp_path / "run.png")
    assert panels() == [["dth", "f", "th", "x", "x_ref"], ["T", "a", "b", "c", "tau"]]
    # a run that diverged (its values not finite from some time on) and a second run that is
    # larger: the largest finite value of either sizes a signal; the runs share the panels
    diverged = Trajectory(t, {**columns, "tau": np.where(t > 0.5, np.nan, 0.008 * t),
                              "T": np.full_like(t, np.inf)}, "drone", "pd", "circle",
                          groups=run.groups)  # fmt: skip
    larger = Trajectory(t, {**columns, "th": 3 * np.sin(t)}, "drone", "lqr", "circle",
                        groups=run.groups)  # fmt: skip
    plots.plot_trajectories([diverged, larger], tmp_path / "run.png", by_scale=True)
    assert panels() == [["th (lqr)", "th (pd)", "x (lqr)", "x (pd)", "x_ref"],
                        ["dth (lqr)", "dth (pd)", "f (lqr)", "f (pd)"], ["T (lqr)", "T (pd)"],
                        ["a (lqr)", "a (pd)", "tau (lqr)", "tau (pd)"],
                        ["b (lqr)", "b (pd)", "c (lqr)", "c (pd)"]]  # fmt: skip


def test_simulate_plots_by_scale_with_the_flat_outputs_that_are_no_states(capsys, tmp_path,
                                                                          monkeypatch):  # fmt: skip
    """linear2's flat output y is no state (nor the PVTOL's centre of oscillation): its figure
    draws y, with its reference where the scenario has one, in a first panel (neither was
    drawn: the dashed references are the states'); the CSV keeps its columns."""
    from jetgen import plots, systems
    from jetgen.cli import main
    from jetgen.sim import Trajectory, flat_outputs

    asked = []
    monkeypatch.setattr(plots, "plot_trajectories", lambda *a, **k: asked.append((a, k)))
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "linear2", "--duration", "1", "--plot", "run.png", "--csv",
                 "run.csv"]) == 0  # fmt: skip
    (runs, _), kwargs = asked[0]
    drawn = runs[0]
    assert kwargs["by_scale"] is True and drawn.groups["outputs"] == ["y"]
    system = systems.get("linear2")
    assert np.array_equal(drawn["y"], flat_outputs(system, drawn, drawn.values)[0])
    assert "y" not in (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    monkeypatch.undo()
    t = np.linspace(0.0, 1.0, 11)
    run = Trajectory(t, {"y1": t, "y1_ref": 0 * t + 1, "x": 2 * t, "u": -t}, "pvtol", "jsc",
                     "hover", groups={"outputs": ["y1"], "states": ["x"], "inputs": ["u"]})
    figures = []
    monkeypatch.setattr(plots.plt, "close", figures.append)
    plots.plot_trajectories([run], tmp_path / "run.png", by_scale=True)
    first = figures[0].axes[0]
    assert first.get_ylabel() == "flat outputs"
    assert sorted(line.get_label() for line in first.get_lines()) == ["y1", "y1_ref"]
