"""make bench's parts: the report it writes, and the NMPC it compares against (no time is
asserted: those are measurements)."""

import json
import math

import numpy as np

from jetgen import bench, nmpc


def test_the_nmpc_stabilizes_the_robot_within_its_bounds_and_no_faster_than_they_allow():
    """From Table 4.1's start (-10, 10, 0), 14.1 m away, |v| <= 0.6 m/s: at least 23.6 s."""
    result = nmpc.closed_loop([-10.0, 10.0, 0.0], duration=60.0, radius=0.01)
    assert result.failures == 0
    assert np.all(np.abs(result.u[:, 0]) <= nmpc.V_MAX + 1e-6)
    assert np.all(np.abs(result.u[:, 1]) <= nmpc.W_MAX + 1e-6)
    reached = result.time_to(0.01)
    assert math.hypot(10.0, 10.0) / nmpc.V_MAX <= reached < 60.0
    assert len(result.solve_s) == len(result.u) and min(result.solve_s) > 0


def test_the_nmpc_warm_start_is_the_last_solution_shifted_by_one_step():
    mpc = nmpc.UnicycleNMPC()
    mpc.control(np.array([-1.0, 1.0, 0.0]))
    first = mpc._w.copy()
    calls = []
    solver = mpc.solver
    mpc.solver = lambda **kw: calls.append(kw) or solver(**kw)
    mpc.solver.stats = solver.stats
    mpc.control(np.array([-0.9, 1.0, 0.0]))
    guess = calls[0]["x0"]
    n = mpc.nx
    assert np.array_equal(guess[: n - 3], first[3:n])  # states shifted, the last repeated
    assert np.array_equal(guess[n - 3: n], first[n - 3: n])
    assert np.array_equal(guess[n:-2], first[n + 2:])  # inputs shifted
    assert "lam_x0" in calls[0] and "lam_g0" in calls[0]


def test_bench_writes_the_x86_table_of_every_controller_and_variant(tmp_path):
    assert bench.main(["linear2", "--only", "x86", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    rows = {(r["controller"], r["variant"]) for r in report["x86"]}
    assert rows == {(c, v) for c in ("jsc", "state-feedback") for v in ("double", "float", "fixed")}
    for r in report["x86"]:
        assert r["ours_ns"] > 0 and r["casadi_ns"] > 0 and r["ratio"] > 0
        assert r["ours_spread"][0] <= r["ours_ns"] <= r["ours_spread"][1]
        # what the safety contract costs: a double or float step timed without it
        assert ("without_contract_ns" in r) == (r["variant"] != "fixed")
        if r["variant"] != "fixed":
            assert 0 < r["without_contract_ns"] and r["without_contract_ratio"] > 0
    assert report["machine"]["cores"] >= 1
    text = (tmp_path / "report.md").read_text()
    assert "| linear2/jsc | fixed |" in text and "## x86" in text


def test_the_step_without_its_contract_is_the_same_step_minus_the_checks():
    """The measurement build of bench: the committed step with the parameter hash and the
    finiteness checks taken out, and nothing else."""
    from jetgen import systems
    from jetgen.codegen import default_out, describe, render

    model = describe(systems.get("unicycle"), "jsc", "double")
    name = f"{model.prefix}.c"
    shipped = render(model)[name]
    assert shipped == (default_out("unicycle", "jsc", "double") / name).read_text()
    bare = render(model, contract=False)[name]
    step = bare[bare.index(f"int {model.prefix}_step("):]
    assert "_params_hash(p)" in shipped and "_params_hash(p)" not in step
    assert "BAD_MEASUREMENT" not in step and "BAD_RESULT" not in step
    body = [line for line in shipped.splitlines() if " = " in line and line.startswith("    w")]
    assert body and all(line in bare.splitlines() for line in body)
