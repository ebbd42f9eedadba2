"""jetgen sweep: campaigns that read as the thesis's robustness claims, the same results
whatever runs them, and failures and interruptions that lose nothing."""

import contextlib
import csv
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from jetgen import sweep
from jetgen.cli import main
from jetgen.errors import JetgenError


def _linear2(**kwargs) -> sweep.Campaign:
    return sweep.Campaign(system="linear2", controller="state-feedback", scenario="nominal",
                          fixed=(("k", "1"),), **kwargs)  # fmt: skip


def _rows_without_time(rows):
    """The rows as comparable values: without the wall time, a NaN as the text nan."""
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
             for k, v in r.items() if k != "wall_s"} for r in rows]  # fmt: skip


def test_fig_3_8_the_state_feedback_holds_the_perturbed_plant_exactly_for_0_lt_c_lt_3():
    """The closed loop of (3.59) on A_p[2,2] = c has trace c - 3 and determinant c: stable
    on the open interval (0, 3), where a grid of step 0.25 finds it."""
    result = sweep.execute(_linear2(grids=(sweep.Grid.parse("c=-0.5:3.5:17"),)), workers=1,
                           progress=False)  # fmt: skip
    converged = [r["c"] for r in result.rows if r["converged"]]
    assert converged == [0.25 * k for k in range(1, 12)]
    assert result.failures() == 0
    assert "converged for c in [0.25, 2.75]" in result.summary()[1]


def test_a_slow_stable_mode_counts_as_converged_and_an_offset_that_settles_slowly_does_not():
    """Near c = 0 the state feedback's slow pole (-0.017) leaves the run far from tol, still
    shrinking to its end; DFL on Table 4.6's circle under delta = 3 keeps 0.225 m of error,
    shrinking by 1.1 % from the second quarter to the third and by 0.02 % after."""
    slow = sweep.run_one(_linear2(grids=(sweep.Grid.parse("c=0.05:0.05:1"),)), 0, {"c": 0.05})
    offset = sweep.run_one(sweep.Campaign(system="unicycle", controller="dfl",
                                          scenario="table4.6", fixed=(("delta", "3"),)),
                           0, {})  # fmt: skip
    assert slow["final_error"] > 1.0 and slow["converged"] == 1
    assert offset["final_error"] == pytest.approx(0.225, abs=0.002)
    assert offset["converged"] == 0


def test_fig_3_8_the_jsc_with_kp_5_converges_exactly_where_its_closed_loop_poles_are_stable():
    """converged is read off the run; the poles come from the closed loop's Jacobian at the
    origin: the two agree at every point of the grid (kp = 5: stable for c in (-0.5, 3.87))."""
    from jetgen import systems
    from jetgen.analysis import closed_loop_poles
    from jetgen.sim import prepare

    campaign = sweep.Campaign(system="linear2", controller="jsc", scenario="nominal",
                              fixed=(("kp", "5"),), grids=(sweep.Grid.parse("c=-1:5:31"),))
    rows = sweep.execute(campaign, workers=1, progress=False).rows
    system = systems.get("linear2")
    for row in rows:
        run = prepare(system, "jsc", "nominal", {"kp": 5.0, "c": row["c"]})
        stable = max(closed_loop_poles(system, run.controller, run.values).real) < -1e-9
        assert row["converged"] == int(stable), row
    assert {r["converged"] for r in rows} == {0, 1}


def test_a_campaign_gives_the_same_rows_in_one_process_on_a_pool_and_on_a_dask_cluster():
    campaign = _linear2(randoms=(sweep.Random.parse("c=uniform:-1:4"),), samples=6, seed=3)
    alone = sweep.execute(campaign, workers=1, progress=False).rows
    pool = sweep.execute(campaign, workers=2, progress=False).rows
    dask = sweep.execute(campaign, workers=2, dask="local", progress=False).rows
    assert _rows_without_time(alone) == _rows_without_time(pool) == _rows_without_time(dask)
    assert len({r["c"] for r in alone}) == 6  # six different draws
    other = sweep.execute(_linear2(randoms=campaign.randoms, samples=6, seed=4), workers=1,
                          progress=False).rows  # fmt: skip
    assert [r["c"] for r in other] != [r["c"] for r in alone]


def test_a_run_that_diverges_is_a_row_with_its_error_and_the_campaign_goes_on():
    result = sweep.execute(_linear2(grids=(sweep.Grid.parse("c=1,400"),)), workers=1,
                           progress=False)  # fmt: skip
    good, bad = result.rows
    assert good["converged"] == 1 and good["error"] == ""
    assert bad["converged"] == 0 and "diverged" in bad["error"]
    assert result.failures() == 1


def test_an_interrupted_campaign_resumes_from_its_csv_and_runs_only_what_is_missing(
        tmp_path, monkeypatch):  # fmt: skip
    campaign = _linear2(grids=(sweep.Grid.parse("c=0:3:7"),))
    path = tmp_path / "c.csv"
    full = sweep.execute(campaign, workers=1, csv_path=path, progress=False)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:4]) + "\n")  # the header and three rows: interrupted
    ran = []
    real = sweep.run_one
    monkeypatch.setattr(sweep, "run_one", lambda c, i, v: ran.append(i) or real(c, i, v))
    resumed = sweep.execute(campaign, workers=1, csv_path=path, resume=True, progress=False)
    assert ran == [3, 4, 5, 6]
    assert _rows_without_time(resumed.rows) == _rows_without_time(full.rows)
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["index"]) for r in rows] == list(range(7))
    assert float(rows[0]["c"]) == 0.0 and math.isnan(float(rows[0]["settling_s"]))


def _sweep_in_its_own_group(tmp_path, *args, runs=8, sigint=signal.SIG_DFL, grace=None):
    """``jetgen sweep`` as a terminal starts it: its own process group, SIGINT by default
    (or ignored, as a script's background job or nohup starts it); ``grace``: the seconds a
    stopped worker has before its timer ends it regardless."""
    command = [sys.executable, "-m", "jetgen", "sweep", "unicycle", "--grid", f"kp=1:5:{runs}",
               "--duration", "20000", "--workers", "2", *args]  # fmt: skip
    env = {**os.environ, **({"JETGEN_STOP_GRACE": str(grace)} if grace else {})}
    return subprocess.Popen(command, cwd=tmp_path, start_new_session=True, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, sigint))


def _workers_once_running(sweeping, path):
    deadline = time.monotonic() + 120
    while not (path.exists() and path.read_text()) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # the pool is up, both workers inside a run
    workers = Path(f"/proc/{sweeping.pid}/task/{sweeping.pid}/children").read_text().split()
    assert len(workers) == 2
    return [int(pid) for pid in workers]


def _signal_mask(pid: int, field: str) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(rf"^{field}:\s*([0-9a-f]+)$", status, flags=re.M).group(1), 16)


@pytest.mark.parametrize("runs", [8, 2])  # runs queued behind the two in flight, or none
def test_ctrl_c_stops_a_parallel_campaign_at_once_with_its_runs_in_flight(tmp_path, runs):
    """A terminal's Ctrl-C reaches the whole process group: the sweep says where its rows are
    and ends by SIGINT (so that a shell loop around it stops too), its workers end with it
    (runs of minutes each are not waited for, nor the grace before a worker still there is
    killed), and the CSV keeps its header for --resume.  The workers catch SIGINT rather
    than ignore it: a compiler one starts stops with it."""
    path = tmp_path / "c.csv"
    # a grace of 60 s: only a worker that ends itself when its run unwinds ends in time
    sweeping = _sweep_in_its_own_group(tmp_path, "--csv", str(path), runs=runs, grace=60)
    try:
        for pid in _workers_once_running(sweeping, path):
            sigint = 1 << (signal.SIGINT - 1)
            assert _signal_mask(pid, "SigCgt") & sigint and not _signal_mask(pid, "SigIgn") & sigint
        os.killpg(sweeping.pid, signal.SIGINT)
        asked = time.monotonic()
        _, err = sweeping.communicate(timeout=60)
        assert time.monotonic() - asked < 4.0  # each worker unwound and exited itself
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(sweeping.pid, signal.SIGKILL)
        sweeping.wait()
    assert sweeping.returncode == -signal.SIGINT, err
    assert err.strip().splitlines()[-2:] == [
        f"jetgen: the rows that arrived are in {path}; the same command with --resume runs "
        "the rest", "jetgen: interrupted"]  # fmt: skip
    assert "Traceback" not in err
    with pytest.raises(ProcessLookupError):  # no worker left in the group
        os.killpg(sweeping.pid, 0)
    assert path.read_text().splitlines()[0].startswith("index,kp,converged")


def test_a_sigterm_to_the_group_ends_every_worker_with_the_sweep(tmp_path):
    """timeout(1), a CI's cancel or systemd stop the whole group with SIGTERM: no worker may
    stay behind (blocked on the pool's pipe, holding the caller's stdout open)."""
    path = tmp_path / "c.csv"
    sweeping = _sweep_in_its_own_group(tmp_path, "--csv", str(path))
    try:
        _workers_once_running(sweeping, path)
        os.killpg(sweeping.pid, signal.SIGTERM)
        sweeping.communicate(timeout=60)  # returns once the last holder of its pipes is gone
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(sweeping.pid, signal.SIGKILL)
        sweeping.wait()
    assert sweeping.returncode == -signal.SIGTERM
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(sweeping.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail("a worker outlived the sweep")


def test_a_sweep_started_with_sigint_ignored_keeps_it_ignored_in_its_workers(tmp_path):
    """Under nohup or as a script's background job SIGINT is ignored: the workers (and the
    compilers and SIL programs they start) keep it so, and the foreground's Ctrl-C spares
    them."""
    path = tmp_path / "c.csv"
    sweeping = _sweep_in_its_own_group(tmp_path, "--csv", str(path), sigint=signal.SIG_IGN)
    try:
        for pid in _workers_once_running(sweeping, path):
            assert _signal_mask(pid, "SigIgn") & (1 << (signal.SIGINT - 1)), pid
    finally:
        os.killpg(sweeping.pid, signal.SIGKILL)
        sweeping.communicate()


def _swallowing_worker(ready):
    """A worker whose run swallows the SystemExit of its stop, as CasADi's conversions do
    when the signal lands while they call back into Python."""
    sweep._worker_signals(False)
    while True:
        try:  # (ready is set inside: the one SystemExit of the stop lands here, whenever)
            ready.set()
            while True:
                time.sleep(0.01)
        except SystemExit:
            pass


def test_a_stopped_worker_exits_even_where_its_run_swallows_the_stop():
    import multiprocessing

    context = multiprocessing.get_context("fork")
    ready = context.Event()
    worker = context.Process(target=_swallowing_worker, args=(ready,))
    worker.start()
    try:
        assert ready.wait(30)
        os.kill(worker.pid, signal.SIGTERM)
        worker.join(sweep.STOP_GRACE + 10)
        assert worker.exitcode == 1, worker.exitcode
    finally:
        if worker.is_alive():
            worker.kill()
            worker.join()


def test_a_worker_that_dies_ends_the_sweep_with_one_line_instead_of_waiting_for_it(tmp_path):
    """A worker killed (the OOM killer, a crash in the C it runs) loses its run: the sweep
    says so in one line, exit 2, and keeps what arrived for --resume."""
    path = tmp_path / "c.csv"
    sweeping = _sweep_in_its_own_group(tmp_path, "--csv", str(path))
    try:
        os.kill(_workers_once_running(sweeping, path)[0], signal.SIGKILL)
        _, err = sweeping.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(sweeping.pid, signal.SIGKILL)
        sweeping.wait()
    assert sweeping.returncode == 2 and err.strip().splitlines()[-1] == (
        "jetgen: error: a sweep worker died (killed, out of memory, or a crash in the C it "
        "ran); the rows that arrived are kept: --resume runs the rest")  # fmt: skip
    with pytest.raises(ProcessLookupError):
        os.killpg(sweeping.pid, 0)


def test_resume_refuses_another_campaign_and_reruns_a_row_cut_short(tmp_path):
    path = tmp_path / "c.csv"
    campaign = _linear2(grids=(sweep.Grid.parse("c=0:3:4"),))
    sweep.execute(campaign, workers=1, csv_path=path, progress=False)
    finer = _linear2(grids=(sweep.Grid.parse("c=0:3:7"),))
    with pytest.raises(JetgenError, match="holds another campaign"):
        sweep.execute(finer, workers=1, csv_path=path, resume=True, progress=False)
    lines = path.read_text().splitlines()
    cut = lines[:3] + [lines[2]] + [lines[3][:5]]  # a row twice, the last one cut short
    path.write_text("\n".join(cut) + "\n")
    resumed = sweep.execute(campaign, workers=1, csv_path=path, resume=True, progress=False)
    assert [r["index"] for r in resumed.rows] == [0, 1, 2, 3]
    assert len(path.read_text().splitlines()) == 5


def test_the_command_line_sweeps_writes_its_csv_and_plot_and_says_where_it_converged(
        tmp_path, capsys):  # fmt: skip
    out = tmp_path / "c.csv"
    assert main(["sweep", "linear2", "--controller", "state-feedback", "--scenario", "nominal",
                 "--set", "k=1", "--grid", "c=0:4:9", "--workers", "1", "--csv", str(out),
                 "--plot", str(tmp_path / "c.png")]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "9 runs, 5 converged, 0 failed" in text and "converged for c in [0.5, 2.5]" in text
    assert out.read_text().splitlines()[0] == ",".join(["index", "c", *sweep.METRICS])
    assert (tmp_path / "c.png").stat().st_size > 0


@pytest.mark.parametrize("args, fragment", [
    (["--grid", "c=1:2"], "expected NAME=LO:HI:N"),
    (["--grid", "c=1:2:0"], "N must be a positive integer"),
    (["--random", "c=beta:1:2"], "expected NAME=uniform:LO:HI"),
    (["--random", "c=normal:1:-2"], "STD must not be negative"),
    (["--grid", "zeta=1:2:3"], "unknown parameter 'zeta'"),
    (["--grid", "c=1:2:3", "--set", "c=1"], "c: swept twice, or swept and --set"),
    (["--grid", "c=1:2:3", "--samples", "5"], "--samples counts random draws"),
    (["--grid", "c=1:2:3", "--resume"], "--resume needs the --csv"),
    ([], "sweep needs at least one --grid or --random"),
    (["--random", "c=uniform:0:1", "--seed", "-1"], "'-1' is not a seed"),
    (["--random", "c=uniform:0:1", "--samples", "0"], "'0' is not a positive integer"),
])  # fmt: skip
def test_bad_sweep_input_exits_2_with_one_line(capsys, args, fragment):
    assert main(["sweep", "linear2", "--controller", "state-feedback", *args]) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1 and "Traceback" not in err, err
