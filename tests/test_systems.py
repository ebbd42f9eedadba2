"""Every system: its flat maps invert its model, and every controller and scenario runs."""

import numpy as np

from jetgen.flatsys import scenario_controllers
from jetgen.sim import prepare


def test_flat_maps_are_consistent_with_the_model(any_system):
    report = any_system.check_consistency(samples=30, seed=3)
    assert report.samples == 30
    assert report.model_residual < 1e-9 and report.output_residual < 1e-9


def test_every_controller_runs_its_scenarios_to_a_finite_state(any_system):
    for scenario in any_system.scenarios:
        for name in scenario_controllers(any_system, scenario):
            run = prepare(any_system, name, scenario.name)
            traj = run.simulate(duration=min(2.0, scenario.duration))
            assert traj.names[0] == "t"
            assert all(np.all(np.isfinite(traj[n])) for n in traj.names)
