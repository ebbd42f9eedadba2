"""``jetgen sweep``: a campaign of closed-loop runs over parameters, initial values or options.

A campaign is the cartesian product of its grids (``c=-1:5:61``: 61 values from -1 to 5;
``psi=continuous,reference``: a list), each point with ``samples`` random draws when random
axes are given (``delta=uniform:0:3``, ``m2=normal:30:5``).  Run ``i`` draws its random
values, and the plant's measurement noise, from a generator seeded by (``seed``, ``i``), so a
campaign's results are the same whatever executes it: in this process, on a local process
pool, or on a Dask cluster, with any number of workers.

What a run reports, from its tracking error e(t) (the distance of the flat outputs from the
scenario's reference; from 0 where it has none):

- ``converged``: 1 if the run stayed finite and e either ends within ``tol`` (its largest
  value over the last tenth of the run) or is still shrinking: its largest value over each
  of the last two quarters is below 99 % of that over the quarter before (a slow but stable
  mode counts; an offset that settles, even slowly, or a sustained oscillation does not);
- ``settling_s``: the time after which e stays within max(tol, 2 % of its peak) (NaN: never);
- ``final_error``, ``max_error``, ``rms_error``; ``peak_input`` (the largest |u| of any
  input); ``status``: the status bits raised, by name; ``wall_s``; ``error``: why a run
  failed (a diverged loop is a failed run with converged 0, never a lost campaign).
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import csv
import itertools
import json
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import interrupts
from .errors import JetgenError

METRICS = ("converged", "settling_s", "final_error", "max_error", "rms_error", "peak_input",
           "status", "wall_s", "error")  # fmt: skip
DISTRIBUTIONS = ("uniform", "normal")
# A campaign's runs are listed before any is run: 10^6 of them is days of a machine's time.
MAX_RUNS = 10**6


@dataclass(frozen=True)
class Grid:
    name: str
    values: tuple

    @classmethod
    def parse(cls, text: str) -> Grid:
        """``NAME=LO:HI:N`` (N values, ends included) or ``NAME=A,B,...`` (numbers or names)."""
        name, _, spec = text.partition("=")
        if not name or not spec:
            raise JetgenError(f"--grid {text!r}: expected NAME=LO:HI:N or NAME=A,B,...")
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise JetgenError(f"--grid {text!r}: expected NAME=LO:HI:N")
            lo, hi = (_number(f"--grid {name}", p) for p in parts[:2])
            if not (parts[2].isascii() and parts[2].isdigit() and int(parts[2]) >= 1):
                raise JetgenError(f"--grid {text!r}: N must be a positive integer")
            n = int(parts[2])
            if n > MAX_RUNS:
                raise JetgenError(f"--grid {text!r}: at most {MAX_RUNS:.0e} values")
            values = tuple(float(v) for v in np.linspace(lo, hi, n)) if n > 1 else (lo,)
            return cls(name, values)
        items = [s.strip() for s in spec.split(",") if s.strip()]
        if not items:
            raise JetgenError(f"--grid {text!r}: no values")
        return cls(name, tuple(_maybe_number(s) for s in items))


@dataclass(frozen=True)
class Random:
    name: str
    distribution: str
    a: float
    b: float

    @classmethod
    def parse(cls, text: str) -> Random:
        """``NAME=uniform:LO:HI`` or ``NAME=normal:MEAN:STD``."""
        name, _, spec = text.partition("=")
        parts = spec.split(":")
        if not name or len(parts) != 3 or parts[0] not in DISTRIBUTIONS:
            raise JetgenError(f"--random {text!r}: expected NAME=uniform:LO:HI or "
                              "NAME=normal:MEAN:STD")  # fmt: skip
        a, b = (_number(f"--random {name}", p) for p in parts[1:])
        if parts[0] == "uniform" and not a <= b:
            raise JetgenError(f"--random {text!r}: LO must not exceed HI")
        if parts[0] == "normal" and not b >= 0:
            raise JetgenError(f"--random {text!r}: STD must not be negative")
        return cls(name, parts[0], a, b)

    def draw(self, rng: np.random.Generator) -> float:
        if self.distribution == "uniform":
            return float(rng.uniform(self.a, self.b))
        return float(rng.normal(self.a, self.b))


def _number(what: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise JetgenError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise JetgenError(f"{what}: {text!r} is not a finite number")
    return value


def _maybe_number(text: str):
    try:
        value = float(text)
    except ValueError:
        return text  # an option's choice, by name
    return value if math.isfinite(value) else text


@dataclass(frozen=True)
class Campaign:
    system: str  # a registered name or a system file
    controller: str | None = None
    scenario: str | None = None
    backend: str = "python"
    fixed: tuple = ()  # (name, value) pairs: --set
    grids: tuple[Grid, ...] = ()
    randoms: tuple[Random, ...] = ()
    samples: int = 1
    seed: int = 0
    duration: float | None = None
    tol: float = 1e-3
    root: str | None = None  # where a C backend's generated/ lives (None: the working directory)

    @property
    def swept(self) -> list[str]:
        return [g.name for g in self.grids] + [r.name for r in self.randoms]

    def runs(self) -> list[dict]:
        """Every run's swept values, by index (at most MAX_RUNS of them)."""
        draws = self.samples if self.randoms else 1
        size = math.prod(len(g.values) for g in self.grids) * draws
        if size > MAX_RUNS:
            raise JetgenError(f"the campaign has {size:.3g} runs; at most {MAX_RUNS:.0e} (fewer "
                              "grid points or --samples, or several campaigns)")  # fmt: skip
        points = list(itertools.product(*(g.values for g in self.grids))) or [()]
        runs = []
        for point in points:
            for _ in range(draws):
                index = len(runs)
                rng = np.random.default_rng([self.seed, index])
                values = dict(zip((g.name for g in self.grids), point, strict=True))
                values.update({r.name: r.draw(rng) for r in self.randoms})
                runs.append(values)
        return runs

    def columns(self) -> list[str]:
        return ["index", *self.swept, *METRICS]


def noise_seed(seed: int, index: int) -> int:
    """The seed of run ``index``'s measurement noise."""
    return int(np.random.SeedSequence([seed, index, 1]).generate_state(1)[0])


def tracking_error(system, traj) -> np.ndarray:
    """e(t): the distance of the flat outputs from the reference (from 0 without one)."""
    if "e" in traj.columns:
        return np.asarray(traj["e"], float)
    from .sim import flat_outputs

    return np.sqrt(np.sum(flat_outputs(system, traj, traj.values) ** 2, axis=0))


def metrics(system, traj, tol: float) -> dict:
    t = np.asarray(traj.t, float)
    e = tracking_error(system, traj)
    n = len(t)
    if not np.all(np.isfinite(e)):
        return {"converged": 0, "error": "the tracking error is not finite"}
    last_tenth = e[int(0.9 * n):] if n >= 10 else e[-1:]
    converged = float(np.max(last_tenth)) <= tol
    if not converged and n >= 8:  # too short a run has no quarters to compare: tol alone
        m2, m3, m4 = (float(np.max(e[(k * n) // 4: ((k + 1) * n) // 4])) for k in (1, 2, 3))
        converged = m3 < 0.99 * m2 and m4 < 0.99 * m3
    peak = float(np.max(e))
    band = max(tol, 0.02 * peak)
    outside = np.flatnonzero(e > band)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == n - 1:
        settling = math.nan
    else:
        settling = float(t[outside[-1] + 1])
    u = np.array([traj[name] for name in system.inputs])
    status = ""
    if "status" in traj.columns:
        from .status import names_raised

        status = "+".join(names_raised(traj["status"], system.status_bits))
    return {"converged": int(converged), "settling_s": settling, "final_error": float(e[-1]),
            "max_error": peak, "rms_error": float(np.sqrt(np.mean(e**2))),
            "peak_input": float(np.max(np.abs(u))) if u.size else 0.0, "status": status}


_SYSTEMS: dict = {}


def run_one(campaign: Campaign, index: int, values: dict) -> dict:
    """One run of the campaign: a row (it never raises)."""
    from . import systems
    from .sim import prepare

    start = time.perf_counter()
    row = {"index": index, **values, **{m: math.nan for m in METRICS}, "status": "",
           "error": ""}  # fmt: skip
    try:
        system = _SYSTEMS.get(campaign.system)
        if system is None:  # a system file is imported once per process
            system = _SYSTEMS[campaign.system] = systems.load(campaign.system)
        overrides = {**dict(campaign.fixed), **{k: _as_override(v) for k, v in values.items()}}
        run = prepare(system, campaign.controller, campaign.scenario, overrides)
        period = loop_period(campaign.backend, run)
        implementation = None
        if campaign.backend != "python":
            from .sil import c_implementation

            implementation = c_implementation(campaign.backend.removeprefix("c-"),
                                              root=campaign.root)  # fmt: skip
        traj = run.simulate(campaign.duration, period=period, implementation=implementation,
                            seed=noise_seed(campaign.seed, index))  # fmt: skip
        row.update(metrics(system, traj, campaign.tol))
    except JetgenError as exc:
        row.update({"converged": 0, "error": str(exc)})
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, never a lost campaign
        row.update({"converged": 0, "error": f"{type(exc).__name__}: {exc}"})
    row["wall_s"] = time.perf_counter() - start
    return row


def loop_period(backend: str, run) -> float | None:
    """The period a campaign's run is sampled at: the scenario's own on the python backend
    (None: continuous), the system's, as the generated C runs, on a C backend."""
    return run.scenario.period if backend == "python" else run.system.period


def _as_override(value):
    return repr(value) if isinstance(value, float) else value


@dataclass
class Result:
    campaign: Campaign
    rows: list[dict] = field(default_factory=list)
    wall_s: float = 0.0

    def failures(self) -> int:
        return sum(1 for r in self.rows if r.get("error"))

    def what(self, what: str | None = None) -> str:
        """``what`` (the SYSTEM/CONTROLLER/SCENARIO it ran), or as the campaign names them,
        which may leave the last two to the system."""
        c = self.campaign
        system = Path(c.system.split(".py:")[0]).name if ".py" in c.system else c.system
        return what or "/".join([system, c.controller or "(its controller)",
                                 c.scenario or "(its first scenario)"])  # fmt: skip

    def summary(self, what: str | None = None) -> list[str]:
        """The campaign in a few lines, headed by ``what`` it ran (``Result.what``)."""
        c = self.campaign
        n = len(self.rows)
        good = sum(int(r.get("converged", 0)) for r in self.rows)
        lines = [f"{self.what(what)} on {c.backend}: {n} runs, {good} converged, {self.failures()} "
                 f"failed, {self.wall_s:.1f} s"]
        for g in c.grids:
            if len(c.grids) == 1 and not c.randoms and all(isinstance(v, float)
                                                           for v in g.values):
                lines.append(f"  converged for {g.name} in " + (", ".join(
                    f"[{lo:g}, {hi:g}]" for lo, hi in _intervals(g.values, self.rows, g.name))
                    or "nothing"))
        for metric in ("settling_s", "final_error", "max_error", "peak_input"):
            values = np.array([r.get(metric, math.nan) for r in self.rows], float)
            values = values[np.isfinite(values)]
            if values.size:
                lines.append(f"  {metric:<12} median {np.median(values):.4g}  "
                             f"[{values.min():.4g}, {values.max():.4g}]")
        return lines


def _intervals(grid, rows, name) -> list[tuple[float, float]]:
    """The converged stretches of a 1-D grid, as (first, last) converged values."""
    by_value = {r[name]: int(r.get("converged", 0)) for r in rows}
    out, start, prev = [], None, None
    for v in grid:
        ok = by_value.get(v, 0)
        if ok and start is None:
            start = v
        if not ok and start is not None:
            out.append((start, prev))
            start = None
        prev = v
    if start is not None:
        out.append((start, prev))
    return out


def description(campaign: Campaign) -> str:
    """What a campaign is, as the file beside its CSV records it (``--resume`` compares)."""
    import dataclasses

    what = dataclasses.asdict(campaign)
    what.pop("root")  # where its C lives: not what the campaign is
    return json.dumps(what, indent=1, sort_keys=True) + "\n"


def sidecar(path: Path) -> Path:
    return path.with_name(path.name + ".campaign.json")


def read_rows(path: Path, campaign: Campaign) -> list[dict]:
    """The rows of an earlier (perhaps interrupted) run of the same campaign, one per index:
    a row whose swept values are not this campaign's run of that index is refused, a row
    cut short (an interrupted write) is left to be run again."""
    recorded = sidecar(path)
    if not recorded.exists():
        raise JetgenError(f"--resume: {recorded.name} is missing beside {path}: no telling "
                          "which campaign wrote it")  # fmt: skip
    if recorded.read_text() != description(campaign):
        raise JetgenError(f"--resume: {path} holds another campaign (see {recorded.name}); "
                          "resume with the same system, values, grids, draws and seed")
    runs = campaign.runs()
    rows: dict[int, dict] = {}
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames != campaign.columns():
            raise JetgenError(f"--resume: {path} has the columns {reader.fieldnames}, not this "
                              f"campaign's {campaign.columns()}")  # fmt: skip
        for raw in reader:
            try:
                row = {"index": int(raw["index"])}
                for name in campaign.swept:
                    row[name] = _maybe_number(raw[name])
                for name in METRICS:
                    value = raw[name]
                    row[name] = (int(value) if name == "converged" else
                                 value if name in ("status", "error") else float(value))
            except (TypeError, ValueError):
                continue  # cut short: run it again
            i = row["index"]
            if not 0 <= i < len(runs) or any(row[k] != v for k, v in runs[i].items()):
                raise JetgenError(f"--resume: row {i} of {path} is not this campaign's run {i}")
            rows[i] = row
    return list(rows.values())


def _cell(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else str(value)


def _cells(campaign: Campaign, row: dict) -> list[str]:
    """A row as the CSV writes it (run_one gives a failed run's metrics as nan)."""
    return [_cell(row[c]) for c in campaign.columns()]


def write_rows(path: Path, campaign: Campaign, rows: list[dict]) -> None:
    from .cli import _atomic_write_all

    def write(tmp):
        with open(tmp, "w", newline="") as handle:
            out = csv.writer(handle)
            out.writerow(campaign.columns())
            for row in sorted(rows, key=lambda r: r["index"]):
                out.writerow(_cells(campaign, row))

    _atomic_write_all({path: write})


def execute(campaign: Campaign, workers: int | None = None, dask: str | None = None,
            csv_path: Path | None = None, resume: bool = False,
            progress: bool = True) -> Result:  # fmt: skip
    """Run the campaign: ``workers`` processes (1: in this process; None: every core), or on
    a Dask cluster (``dask``: a scheduler's address, or "local" for a LocalCluster).  With
    ``csv_path`` each row is appended as it arrives, so that an interrupted campaign can be
    resumed (``resume``) from what it wrote; the file is rewritten in index order at the
    end."""
    runs = campaign.runs()
    done: list[dict] = []
    if resume and csv_path is not None and csv_path.exists():
        done = read_rows(csv_path, campaign)
    todo = sorted(set(range(len(runs))) - {r["index"] for r in done})
    start = time.perf_counter()
    rows = list(done)
    log = None
    if csv_path is not None:
        write_rows(csv_path, campaign, rows)  # the header, and what is already done
        sidecar(csv_path).write_text(description(campaign))
        log = open(csv_path, "a", newline="")  # noqa: SIM115 - closed in finally
    bar = _bar(len(runs), len(done), progress)
    failed = sum(1 for r in rows if r.get("error"))
    results = _results(campaign, runs, todo, workers, dask)
    try:
        for row in results:
            rows.append(row)
            if log is not None:
                csv.writer(log).writerow(_cells(campaign, row))
                log.flush()
            failed += bool(row.get("error"))
            bar.update(1)
            bar.set_postfix(failed=failed, refresh=False)
    finally:
        # Stop the workers now: a Ctrl-C here, between two rows, leaves the generator alive
        # in the interrupt's traceback, and the process may end (by SIGINT) before it goes.
        results.close()
        bar.close()
        if log is not None:
            log.close()
    if csv_path is not None:
        write_rows(csv_path, campaign, rows)
    return Result(campaign, sorted(rows, key=lambda r: r["index"]), time.perf_counter() - start)


def _bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="sweep", file=sys.stderr,
                disable=not enabled, dynamic_ncols=True)  # fmt: skip


def _results(campaign: Campaign, runs: list[dict], todo: list[int], workers: int | None,
             dask: str | None):  # fmt: skip
    if dask is not None:
        yield from _on_dask(campaign, runs, todo, workers, dask)
        return
    workers = workers or os.cpu_count() or 1
    if workers == 1 or len(todo) <= 1:
        for i in todo:
            yield run_one(campaign, i, runs[i])
        return
    # Ctrl-C reaches every process of the terminal's group.  The workers take it as nothing
    # (a handler, not SIG_IGN, which a compiler they start would keep - unless jetgen itself
    # was started with it ignored), and this process stops them with SIGTERM: each unwinds
    # its run, removing what it was building, and exits.  What has arrived is logged, and
    # --resume takes up the rest.  SIGINT is held while the workers start (all of them at
    # the first submit, by fork): a Ctrl-C then would reach a worker before its handler (a
    # traceback), or this process before it knows the worker's pid (which would outlive it).
    ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    pool = None
    try:
        with interrupts.held():
            pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=workers, mp_context=multiprocessing.get_context("fork"),
                initializer=_worker_signals, initargs=(ignored,))  # fmt: skip
            futures = [pool.submit(_run_task, campaign, todo[0], runs[todo[0]])]
        futures += [pool.submit(_run_task, campaign, i, runs[i]) for i in todo[1:]]
        for future in concurrent.futures.as_completed(futures):
            yield future.result()
    except concurrent.futures.process.BrokenProcessPool:
        _stop_workers(pool)  # the pool's own SIGTERM may have been lost (see _stop_here)
        pool.shutdown(wait=True)  # (its threads joined: none writes to a closed pipe at exit)
        raise JetgenError("a sweep worker died (killed, out of memory, or a crash in the C it "
                          "ran); the rows that arrived are kept: --resume runs the rest") from None
    except BaseException:  # Ctrl-C, or a reader that stops
        if pool is not None:
            _stop_workers(pool)
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


_STOPPING = False  # a worker told to stop: it starts no further run


def _grace(text: str | None, default: float = 2.0) -> float:
    try:
        value = float(text) if text else default
    except ValueError:
        return default
    return value if math.isfinite(value) and value > 0 else default


# s a stopped worker has to unwind its run before it exits regardless ($JETGEN_STOP_GRACE, a
# positive number of seconds; the tests lengthen it)
STOP_GRACE = _grace(os.environ.get("JETGEN_STOP_GRACE"))


def _worker_signals(sigint_ignored: bool) -> None:
    # (forked inside interrupts.held(): SIGINT has the recording handler until set here)
    signal.signal(signal.SIGINT, signal.SIG_IGN if sigint_ignored
                  else (lambda signum, frame: None))  # fmt: skip
    signal.signal(signal.SIGTERM, _stop_here)
    try:  # Linux: SIGTERM too when the sweep itself dies (SIGKILL, a lost SystemExit there)
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _stop_here(signum, frame) -> None:
    global _STOPPING
    if _STOPPING:  # a second SIGTERM (the pool's own, once broken): the first one unwinds
        return
    _STOPPING = True
    # The SystemExit may be lost: CasADi's conversions swallow an exception raised while
    # they call back into Python.  The timer ends the worker whatever becomes of it.
    timer = threading.Timer(STOP_GRACE, os._exit, args=(1,))
    timer.daemon = True
    timer.start()
    raise SystemExit(1)  # the run unwinds: its temporary files go, its compiler is killed


def _run_task(campaign: Campaign, index: int, values: dict) -> dict:
    if _STOPPING:  # a run the pool had queued before the stop
        os._exit(1)
    try:
        return run_one(campaign, index, values)
    except SystemExit:  # stopped, and unwound: the executor would send this back and wait
        os._exit(1)  # for the next run, so the worker ends here


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """SIGTERM to every worker, its grace (and a little) to unwind its run and exit, then
    SIGKILL to any still there; a second Ctrl-C meanwhile waits until they are stopped."""
    with interrupts.held():
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        deadline = time.monotonic() + STOP_GRACE + 3.0
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(1.0)


def _on_dask(campaign: Campaign, runs: list[dict], todo: list[int], workers: int | None,
             address: str):  # fmt: skip
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                               processes=True, dashboard_address=None)  # fmt: skip
        client = Client(cluster)
    else:
        try:
            client = Client(address, timeout=30)
        except OSError as exc:
            raise JetgenError(f"--dask {address}: no scheduler answers ({exc})") from None
    try:
        futures = [client.submit(run_one, campaign, i, runs[i], pure=False) for i in todo]
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def plot(result: Result, path: Path, what: str | None = None) -> None:
    """Fig. 3.8 style: converged and final error over one swept parameter, the converged
    region over two, or histograms of the metrics for a random campaign; titled by ``what``
    it ran, as the summary is."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, rows = result.campaign, result.rows
    title = f"{result.what(what)} on {c.backend}: {len(rows)} runs"
    numeric = [g for g in c.grids if all(isinstance(v, float) for v in g.values)]
    if len(c.grids) == 1 and numeric and not c.randoms:
        g = c.grids[0]
        x = [r[g.name] for r in rows]
        fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
        ax1.step(x, [r.get("converged", 0) for r in rows], where="mid")
        ax1.set_ylabel("converged")
        ax1.set_yticks([0, 1])
        final = [r.get("final_error", math.nan) for r in rows]
        ax2.semilogy(x, [f if isinstance(f, float) and f > 0 else math.nan for f in final], "o-",
                     ms=3)  # fmt: skip
        ax2.set_ylabel("final tracking error")
        ax2.set_xlabel(g.name)
    elif len(c.grids) == 2 and len(numeric) == 2 and not c.randoms:
        gx, gy = c.grids
        grid = np.zeros((len(gy.values), len(gx.values)))
        for r in rows:
            grid[gy.values.index(r[gy.name]), gx.values.index(r[gx.name])] = r.get("converged",
                                                                                   0)
        fig, ax = plt.subplots(figsize=(6, 5))
        ax.pcolormesh(gx.values, gy.values, grid, shading="nearest", cmap="Greens", vmin=0,
                      vmax=1)  # fmt: skip
        ax.set_xlabel(gx.name)
        ax.set_ylabel(gy.name)
        ax.set_title("converged (green)")
    else:
        metrics_shown = ("settling_s", "final_error", "max_error", "peak_input")
        fig, axes = plt.subplots(2, 2, figsize=(8, 6))
        for ax, metric in zip(axes.ravel(), metrics_shown, strict=True):
            values = np.array([r.get(metric, math.nan) for r in rows], float)
            values = values[np.isfinite(values)]
            ax.hist(values, bins=min(40, max(5, values.size // 5 or 5)))
            ax.set_title(metric)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
