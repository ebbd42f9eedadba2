"""The command line: list, simulate, --set, and one-line errors with exit code 2."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from jetgen import systems
from jetgen.cli import main
from jetgen.errors import JetgenError
from jetgen.sil import sil_sources
from jetgen.sim import prepare

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_names_every_system_controller_and_scenario(capsys):
    code, out, _ = run_cli(capsys, "list")
    assert code == 0
    for name in systems.names():
        system = systems.get(name)
        assert f"{name}: " in out
        for c in system.controller_names():
            assert c in out
        for s in system.scenarios:
            assert s.name in out


def test_simulate_writes_csv_with_the_thesis_column_names(tmp_path, capsys):
    target = tmp_path / "run.csv"
    code, out, _ = run_cli(capsys, "simulate", "linear2", "--controller", "jsc",
                           "--scenario", "nominal", "--duration", "2", "--csv", str(target),
                           "--plot", str(tmp_path / "run.png"))  # fmt: skip
    assert code == 0 and "linear2/jsc/nominal" in out
    with open(target) as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "x1", "x2", "chi1", "u", "status"]  # status: LIMITED
    assert float(rows[1][0]) == 0.0 and float(rows[1][1]) == 1.0
    assert float(rows[-1][0]) == pytest.approx(2.0)
    assert (tmp_path / "run.png").stat().st_size > 10_000


def _closed_loop_parameters(system, run):
    """Parameters the simulated loop depends on: controller's, plant's, initial values."""
    plant = run.plant
    meas, mem = plant.sample(plant.xp, plant.mp, system.p)
    rates = ca.vertcat(ca.SX(plant.rhs(plant.xp, system.u, system.p, system.t)), meas, mem)
    plant_used = system.p.used_by(rates)
    initial = [f"{n}_0" for n in (*plant.initial_names, *run.controller.state_names)]
    return sorted({*run.controller.param_names, *plant_used, *initial})


# Parameters whose effect needs a particular start to show within a second.
PROBES = {
    # The crane's singularity guards act near the rail and near free fall; the friction's
    # smoothing needs a friction.
    ("overhead-crane", "x2_min"): {"x2_0": -0.3},
    ("overhead-crane", "a_min"): {"chi2_0": -7.0},
    ("overhead-crane", "v_f"): {"delta": 1.5},
    # A dwell time matters once the switching rule asks for a second switch.
    ("unicycle", "T_beta"): {"x1_0": 0.0, "x2_0": -4.0, "x3_0": 1.0},
    # DFL's reset acts once gamma is small: start it at rest.
    ("unicycle", "gamma_min"): {"gamma_0": 0.0},
    ("unicycle", "gamma_reset"): {"gamma_0": 0.0},
    # The singular threshold matters while the scheduled velocity is small: start near 0.
    ("unicycle", "eps"): {"x1_0": 1e-3, "x2_0": 1e-3},
    # Wrapping the heading error matters once it exceeds pi: 3 + pi/4 against the first
    # scheduled direction, where the wrap turns the other way (jsc reads x3 modulo 2 pi).
    ("unicycle", "wrap"): {"x3_0": 3.0},
    # SpiderCrane's controller is switched on at 3.5 s in its first scenario: on from 0.
    **{("spidercrane", n): {"t_on": 0.0} for n in ("slide", "u_stick", "v_stick", "tau_e")},
    # ... and the voltage limit acts on a command beyond it: DFL's stay under 5 V in 1 s.
    ("spidercrane", "V_max"): {"t_on": 0.0, "V_max": 0.5},
    ("spidercrane", "t_on"): {"t_on": 0.5},
    # A block and a push act only when they happen within the second simulated.
    **{("spidercrane", n): {"block_t1": 1.0} for n in ("block_t0", "block_x1", "block_x2",
                                                        "block_x3")},  # fmt: skip
    **{("spidercrane", n): {"push_t": 0.2, "push_dt": 0.2, "push_f1": 2.0, "push_f2": 2.0}
       for n in ("push_t", "push_dt", "push_f1", "push_f2")},  # fmt: skip
    # The load hangs at most L0 = 0.34 m beside the ring: move it where 1.1 x + 0.37 fits.
    ("spidercrane", "x1_0"): {"x1_0": 0.0, "x01_0": 0.3},
    ("spidercrane", "x2_0"): {"x02_0": 0.7},
    ("spidercrane", "x02_0"): {"x2_0": 0.7},
    # An output limit acts on a command beyond it: set one the first second's commands pass.
    ("linear2", "u_max"): {"u_max": 0.5},
    ("chain3", "v_max"): {"v_max": 0.05},
    **{(s, n): {n: 5.0} for s in ("overhead-crane", "overhead-crane-built")
       for n in ("T1_max", "T2_max")},  # fmt: skip
    **{("spidercrane4", f"T{i}_max"): {f"T{i}_max": 1.0} for i in range(1, 5)},
    ("unicycle", "v_max"): {"v_max": 0.3},
    ("unicycle", "w_max"): {"w_max": 0.3},
}
# Parameters the loop reads that cannot change it, and why.
NO_EFFECT = {
    ("overhead-crane-built", "l"): "motor 1's place shifts L1 and L1_hat alike",
}


def _scenario_per_plant(system):
    """The first scenario that runs on each of the system's plants."""
    chosen = {}
    for sc in system.scenarios:
        chosen.setdefault(sc.plant or next(iter(system.plants())), sc.name)
    return list(chosen.values())


@pytest.mark.parametrize("name", systems.names())
def test_set_reaches_every_parameter_the_closed_loop_uses(name):
    system = systems.get(name)
    for scenario in _scenario_per_plant(system):
        for cname in system.controller_names():
            _check_each_parameter_has_an_effect(system, scenario, cname)


def _check_each_parameter_has_an_effect(system, scenario, cname):
    name = system.name
    base_run = prepare(system, cname, scenario)
    bases = {}  # the unchanged closed loop, once per probe
    for pname in _closed_loop_parameters(system, base_run):
        if (name, pname) in NO_EFFECT:
            continue
        probe = PROBES.get((name, pname), {})
        key = tuple(sorted(probe.items()))
        if key not in bases:
            bases[key] = prepare(system, cname, scenario, probe).simulate(duration=1.0)
        base = bases[key]
        option = next((o for o in system.options if o.name == pname), None)
        if option is not None:  # a runtime option: pick the next choice by name
            index = int(base_run.values[pname])
            choice = option.choices[(index + 1) % len(option.choices)]
            value, given = float(option.choices.index(choice)), choice
        else:
            value = base_run.values[pname] * 1.1 + 0.37  # fixed point -3.7: no default there
            table = {q.name: q for q in system.param_table}
            bounds = table[pname].bounds if pname in table else None
            if bounds is not None and value not in bounds:  # a ratio at most 1: toward 0
                value = base_run.values[pname] * 0.9
            given = str(value)
        run = prepare(system, cname, scenario, {**probe, pname: given})
        assert run.values[pname] == pytest.approx(value)
        changed = run.simulate(duration=1.0)
        difference = max(np.max(np.abs(changed[c] - base[c])) for c in base.columns)
        assert difference > 1e-9, f"{name}/{cname}/{scenario}: --set {pname} had no effect"


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["simulate", "nope"], "unknown system 'nope'; valid: chain3, linear2"),
        (["simulate", "linear2", "--controller", "pid"], "valid: jsc, state-feedback"),
        (["simulate", "linear2", "--scenario", "x"], "valid: nominal, perturbed"),
        (["simulate", "linear2", "--set", "zeta=1"], "unknown parameter 'zeta'; valid: c, chi1_0"),
        (["simulate", "linear2", "--set", "kp=fast"], "kp: 'fast' is not a number"),
        (["simulate", "linear2", "--set", "kp=nan"], "not a finite number"),
        (["simulate", "linear2", "--set", "kp"], "--set expects NAME=VALUE"),
        (["simulate", "linear2", "--set", "k=-1"], "k = -1 is outside its valid range > 0"),
        (["simulate", "unicycle", "--set", "k1=4"], "not Hurwitz"),
        (["simulate", "linear2", "--duration", "-3"], "--duration: must be positive"),
        (["simulate", "linear2", "--period", "0"], "--period: must be positive"),
        (["generate", "--all", "--jobs", "0"], "'0' is not a number of processes"),
        # a run-time parameter given where only build-time options are: the command says so
        (["generate", "linear2", "--set", "kp=2"], "generate --set takes build-time options"),
        (["count", "linear2", "--set", "kp=2"], "count --set takes build-time options (none)"),
        (["sil", "linear2", "--set", "kp=2"], "sil --set takes build-time options"),
        # another controller's scenario, with a gain beyond the fixed build's field
        (["count", "unicycle", "--controller", "jsc", "--scenario", "table4.4", "--variant",
          "fixed"], "kp = 100 does not fit its fixed-point field"),
        # The hardening issue's command lines: each refused with one line, exit 2.
        (["simulate", "linear2", "--duration", "inf"], "'inf' is not a finite number"),
        (["simulate", "linear2", "--duration", "0"], "--duration: must be positive"),
        (["simulate", "linear2", "--duration", "1e-300"], "shorter than 1e-09 s"),
        (["simulate", "linear2", "--duration", "5e-324"], "shorter than 1e-09 s"),
        (["simulate", "linear2", "--duration", "1e10"], "1e+12 samples; at most 1e+07"),
        (["simulate", "linear2", "--period", "1e-300"], "samples; at most 1e+07"),
        (["simulate", "linear2", "--period", "1e308"], "longer than the run (10 s)"),
        (["simulate", "linear2", "--set", "kp=1e308", "--duration", "1", "--max-wall", "1"],
         "longer than 1 s of wall time"),
        (["simulate", "linear2", "--set", "kp=1e150", "--duration", "1", "--max-wall", "1"],
         "longer than 1 s of wall time"),
        (["simulate", "linear2", "--set", "kp=-5"], "kp = -5 is outside its valid range > 0"),
        (["simulate", "unicycle", "--set", "eps=-1"], "eps = -1 is outside its valid range"),
        (["simulate", "overhead-crane", "--set", "l=0"], "l = 0 is outside its valid range"),
        (["simulate", "overhead-crane", "--set", "g=-9.81"], "g = -9.81 is outside its valid"),
        (["simulate", "overhead-crane", "--set", "x2_min=1.4e-45"], "valid range >= 0.001"),
        (["simulate", "linear2", "--controller", ""], "has no controller ''; valid: jsc"),
        (["simulate", "linear2", "--scenario", ""], "has no scenario ''; valid: nominal"),
        (["simulate", "linear2", "--set", "kp=\uff11\uff10"], "is not a number"),
        (["simulate", "linear2", "--set", "kp=1_0"], "kp: '1_0' is not a number"),
        (["simulate", "linear2", "--duration", "1_0"], "'1_0' is not a finite number"),
        (["compare", "linear2", "--variant", "double", "--duration", "nan"], "not a finite"),
        (["simulate", "linear2", "--csv", "/nonexistent/dir/x.csv"], "does not exist"),
        (["simulate", "linear2", "--plot", "run.txt"], "cannot plot to run.txt: matplotlib"),
        (["sweep", "linear2", "--grid", "kp=1:2:2", "--plot", "s.docx"], "not .docx"),
        (["generate", "linear2", "--set", "t2=ff"], "linear2 has no option t2; generate --set"),
        (["generate", "unicycle", "--variant", "fixed", "--range", "x1=-1e12:1e12"],
         "both within +-1e9"),
        # a gain that overflows where the scheduler's is made of it; LSODA giving up
        (["simulate", "linear2", "--controller", "jsc", "--set", "k=1e160"],
         "gains -inf, -2e+160 are not all finite"),
        (["simulate", "chain3", "--controller", "jsc", "--set", "q1=1e308"],
         "integration failed: Unexpected istate in LSODA. (lsoda: Repeated convergence"),
        # a campaign refused before its first run: its size, any value of it, its length
        (["sweep", "linear2", "--grid", "kp=1:5:100000000000"], "at most 1e+06 values"),
        (["sweep", "linear2", "--grid", "kp=1:5:1000000", "--grid", "k=1:2:1000"],
         "the campaign has 1e+09 runs; at most 1e+06"),
        (["sweep", "linear2", "--random", "kp=uniform:1:2", "--samples", "100000000000"],
         "1e+11 runs"),
        (["sweep", "linear2", "--grid", "kp=1,abc"], "parameter kp: 'abc' is not a number"),
        (["sweep", "linear2", "--grid", "kp=1,-2"], "kp = -2 is outside its valid range"),
        (["sweep", "linear2", "--grid", "kp=1:5:3", "--duration", "1e300"], "at most 1e+07"),
        (["simulate", "linear2", "--backend", "fortran"], "invalid choice"),
        (["frobnicate"], "invalid choice"),
        (["list", ""], "unknown system ''; valid: chain3"),
        # valid in Python, 0 in its fixed-point field: init's refusal names it
        (["simulate", "linear2", "--controller", "jsc", "--backend", "c-fixed", "--set",
          "k=1e-30"], "(BAD_PARAMS): k = 1e-30 is 0 in its field (Q13), outside its valid"),
        ([], "required"),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, args, fragment):
    code, out, err = run_cli(capsys, *args)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("jetgen: error: ")
    assert fragment in err
    assert "Traceback" not in err


def test_a_reader_that_stops_early_ends_the_command_quietly(monkeypatch):
    """jetgen list | head: the write that finds the pipe closed ends the command with the
    status a shell gives SIGPIPE, and no BrokenPipeError traceback."""
    read, write = os.pipe()
    os.close(read)  # the reader is gone
    pipe = open(write, "w", buffering=1)  # noqa: SIM115 - closed below (line by line, as a tty)
    monkeypatch.setattr(sys, "stdout", pipe)
    try:
        assert main(["list", "unicycle"]) == 141
    finally:
        try:
            pipe.close()
        except BrokenPipeError:
            pass


def test_a_broken_pipe_that_is_not_stdout_is_not_taken_for_a_reader_that_left(monkeypatch):
    """(jetgen pil writes to QEMU's stdin: QEMU gone is a failure to report.)"""
    import jetgen.cli as cli

    def broken(args):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setitem(cli.COMMANDS, "list", broken)
    with pytest.raises(BrokenPipeError):
        main(["list"])


def test_the_hoist_inertia_may_be_zero_as_in_theorem_5_3(capsys):
    """m2 = 0 is the case Theorem 5.3 is exact for: a valid value, not a doubtful one."""
    assert main(["simulate", "overhead-crane", "--set", "m2=0", "--duration", "1"]) == 0


def test_csv_and_plot_are_written_together_or_not_at_all_and_keep_their_mode(tmp_path,
                                                                              capsys):  # fmt: skip
    old = tmp_path / "old.csv"
    old.write_text("previous\n")
    old.chmod(0o640)
    code = main(["simulate", "linear2", "--duration", "1", "--csv", str(old), "--plot",
                 str(tmp_path / "nodir" / "p.png")])  # fmt: skip
    assert code == 2 and old.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]  # no temporary left
    plot = tmp_path / "p.png"
    assert main(["simulate", "linear2", "--duration", "1", "--csv", str(old), "--plot",
                 str(plot)]) == 0  # fmt: skip
    assert old.read_text().startswith("t,") and plot.stat().st_size > 0
    umask = os.umask(0)
    os.umask(umask)
    assert old.stat().st_mode & 0o777 == 0o640  # the mode it had
    assert plot.stat().st_mode & 0o777 == 0o666 & ~umask  # a new file: as open() gives
    capsys.readouterr()


def test_a_filesystem_that_refuses_the_write_is_one_line_and_exit_2(tmp_path, capsys,
                                                                    monkeypatch):  # fmt: skip
    import errno
    import tempfile

    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    code, _, err = run_cli(capsys, "simulate", "linear2", "--duration", "1", "--csv",
                           str(tmp_path / "x.csv"))  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "Read-only file system" in err
    assert list(tmp_path.iterdir()) == []


def test_a_failed_run_leaves_no_partial_output(tmp_path, capsys):
    target = tmp_path / "keep.csv"
    target.write_text("previous\n")
    code, _, _ = run_cli(capsys, "simulate", "linear2", "--set", "k=-1", "--csv", str(target))
    assert code == 2
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.csv"]


def test_console_script_and_module_entry_point_agree():
    script = subprocess.run([BIN / "jetgen", "list"], capture_output=True, text=True)
    module = subprocess.run([sys.executable, "-m", "jetgen", "list"], capture_output=True,
                            text=True)  # fmt: skip
    assert script.returncode == module.returncode == 0
    assert script.stdout == module.stdout
    bad = subprocess.run([BIN / "jetgen", "simulate", "linear2", "--set", "q=1"],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_the_command_line_starts_without_the_scipy_modules_only_some_runs_need():
    """scipy.integrate (the continuous loop) and scipy.linalg (the Fouzy plant's LQR) made
    `jetgen list` take 2.0-2.9 s instead of 0.8 s: they are imported where they are used, as
    scipy.optimize is (analysis.py: the demo and the reproduction alone)."""
    probe = ("import contextlib, io, sys\nfrom jetgen.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n    code = main(['list'])\n"
             "print(code, sorted(m for m in sys.modules if m.startswith(('scipy.integrate', "
             "'scipy.linalg', 'scipy.optimize'))))")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "0 []"


def test_a_scenario_missing_a_required_parameter_exits_2(capsys):
    """A parameter without default (a model the user must size) must come from the scenario."""
    import casadi as ca

    from jetgen import systems as registry
    from jetgen.controller import Controller
    from jetgen.flatsys import FlatSystem, Scenario, controller
    from jetgen.params import Param

    class Cart(FlatSystem):
        name = "testcart"
        states = ("q", "dq")
        inputs = ("f",)
        outputs = ("q",)
        orders = (1,)
        params = (Param("mass", None, "no default: every scenario must give it"),)
        scenarios = (Scenario("sized", "with a mass", {"mass": 2.0}),
                     Scenario("unsized", "forgets the mass"))  # fmt: skip

        def model(self, x, u, p):
            return ca.vertcat(x[1], u / p.mass)

        def flat_output(self, x, p):
            return x[0]

        def phi_x(self, jet, p):
            return ca.vertcat(jet[0, 0], jet[0, 1])

        def phi_u(self, jet, p):
            return p.mass * jet[0, 2]

        @controller("pd", "a PD law")
        def pd(self, p, options):
            return Controller(self, "pd", -p.mass * (self.x[0] + 2 * self.x[1]))

    registry.register(Cart)
    try:
        assert main(["simulate", "testcart", "--scenario", "sized", "--duration", "1"]) == 0
        capsys.readouterr()
        for command in (["simulate", "testcart", "--scenario", "unsized"],
                        ["compare", "testcart", "--scenario", "unsized", "--variant", "double"],
                        ["sil", "testcart", "--scenario", "unsized"]):  # fmt: skip
            assert main(command) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "mass has no default" in err
        assert main(["simulate", "testcart", "--scenario", "unsized", "--set", "mass=3",
                     "--duration", "1"]) == 0  # fmt: skip
    finally:
        registry._classes.pop("testcart", None)
        registry._instances.pop("testcart", None)


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["compare", "nope", "--variant", "double"], "unknown system"),
        (["compare", "linear2", "--variant", "quad"], "invalid choice"),
        (["compare", "linear2"], "required"),
        (["compare", "linear2", "--controller", "x", "--variant", "float"], "no controller 'x'"),
        (["sil", "nope"], "unknown system"),
        (["sil", "linear2", "--scenario", "x"], "no scenario 'x'"),
        (["sil", "linear2", "--variant", "quad"], "invalid choice"),
        (["sil"], "needs a SYSTEM or --all"),
        (["sil", "linear2", "--duration", "0"], "--duration: must be positive"),
        (["sil", "linear2", "--duration", "1e10"], "1e+12 samples; at most 1e+07"),
    ],
)
def test_bad_compare_and_sil_input_exits_2_with_one_line(capsys, args, fragment):
    code, _, err = run_cli(capsys, *args)
    assert code == 2 and err.count("\n") == 1 and fragment in err


def test_sil_runs_the_c_program_for_a_duration_of_its_own(tmp_path, capsys):
    """jetgen sil --duration: the SIL program (C controller and C plant) runs that long,
    here three times the scenario in fixed point, and is checked against Python as long;
    a duration refused leaves no program behind."""
    out = tmp_path / "sil"
    code, stdout, _ = run_cli(capsys, "sil", "linear2", "--variant", "fixed", "--duration",
                              "30", "--out", str(out))  # fmt: skip
    assert code == 0 and " ok" in stdout
    with open(next(out.glob("*.csv"))) as handle:
        rows = list(csv.reader(handle))
    assert len(rows) == 1 + 3001 and float(rows[-1][0]) == pytest.approx(30.0)
    # the program itself is bounded, whoever asks for it: not one of 10^12 steps is written
    with pytest.raises(JetgenError, match="at most 1e"):
        sil_sources("linear2", "jsc", "fixed", "nominal", duration=1e10)
    refused = tmp_path / "refused"
    code, _, err = run_cli(capsys, "sil", "linear2", "--duration", "1e10", "--out", str(refused))
    assert code == 2 and "at most 1e+07" in err and not refused.exists()


def _report_rows(capsys, *args):
    assert main(["generate", *args, "--variant", "fixed", "--report"]) == 0
    return {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()
            if line.startswith("  ") and line.split()[1] in ("int16_t", "int32_t")}  # fmt: skip


def test_fixed_point_range_report_says_why_each_field_holds_what_it_holds(tmp_path, capsys):
    rows = _report_rows(capsys, "unicycle", "--controller", "jsc", "--root", str(tmp_path))
    for name in ("x1", "x3", "dx1_ref", "chi1", "kw", "u1", "u2", "k1", "eps", "derived_0"):
        assert name in rows, name
    assert rows["k1"][1:3] == ["int16_t", "Q8.7"]  # a gain of the thesis: exact in 16 bits
    assert rows["eps"][1] == "int32_t"  # 1e-6 is not
    for name, row in rows.items():
        if row[-1] == "recorded":  # the full scale holds the largest value seen x4
            bits = int(row[2][1:].split(".")[0])
            assert 2.0**bits >= 4 * float(row[-2]) * 0.999, name
    # The car reads its heading modulo 2 pi: no field's format depends on a scenario's length.
    car = str(ROOT / "examples" / "car.py")
    rows = _report_rows(capsys, car, "--root", str(tmp_path))
    basis = {n: r[-1] for n, r in rows.items() if r[3] != "(init)"}
    assert basis["x3"] == "wraps" and rows["x3"][2] == "turns"
    assert basis["kw"] == basis["n3"] == "integer" and rows["kw"][2] == "Q31.0"
    for name in ("x1", "x2", "x1_ref", "dx1_ref", "chi1", "chi2"):
        assert basis[name] == "declared", name
    assert " ".join(rows["x1_ref"][3:5]) == "[-100, 100]"
    for name in ("ptheta", "pa3", "u1"):  # intervals prove them bounded
        assert basis[name] == "proven", name


def _csv_columns(path):
    with open(path) as handle:
        rows = list(csv.reader(handle))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def test_simulate_backend_c_double_runs_the_generated_c_and_matches_python(tmp_path, capsys):
    args = ["simulate", "unicycle", "--controller", "jsc", "--scenario", "table4.9",
            "--duration", "5"]  # fmt: skip
    assert run_cli(capsys, *args, "--csv", str(tmp_path / "py.csv"))[0] == 0
    code, out, _ = run_cli(capsys, *args, "--backend", "c-double", "--csv", str(tmp_path / "c.csv"))
    assert code == 0 and "c-double" in out
    py, c = _csv_columns(tmp_path / "py.csv"), _csv_columns(tmp_path / "c.csv")
    for name in ("x1", "x2", "x3", "u1", "u2"):
        assert np.max(np.abs(py[name] - c[name])) < 1e-9, name
    # and it is the C that ran: the float build, same loop, differs above round-off
    code, _, _ = run_cli(capsys, *args, "--backend", "c-float", "--csv", str(tmp_path / "f.csv"))
    f = _csv_columns(tmp_path / "f.csv")
    assert code == 0 and 1e-9 < np.max(np.abs(py["u2"] - f["u2"])) < 1e-3


def test_simulate_discretization_zoh_is_the_sampled_zoh_loop(tmp_path, capsys):
    args = ["simulate", "linear2", "--controller", "jsc", "--scenario", "nominal",
            "--duration", "2", "--period", "0.05"]  # fmt: skip
    for method in ("euler", "zoh"):
        code, _, _ = run_cli(capsys, *args, "--discretization", method, "--csv",
                             str(tmp_path / f"{method}.csv"))  # fmt: skip
        assert code == 0
    euler, zoh = _csv_columns(tmp_path / "euler.csv"), _csv_columns(tmp_path / "zoh.csv")
    want = prepare(systems.get("linear2"), "jsc", "nominal").simulate(
        2.0, period=0.05, discretization="zoh")
    assert np.array_equal(zoh["chi1"], want["chi1"])
    assert np.max(np.abs(zoh["chi1"] - euler["chi1"])) > 1e-3


def test_compare_lockstep_reports_the_controllers_own_signals_and_exits_0(capsys):
    code, out, _ = run_cli(capsys, "compare", "spidercrane", "--scenario", "stabilize",
                           "--variant", "fixed", "--lockstep", "--duration", "1")  # fmt: skip
    assert code == 0 and "c-fixed vs python in lockstep, 101 samples" in out
    signals = {line.split()[0] for line in out.splitlines()[1:] if line.startswith("  ")}
    assert {"u1", "u2", "u3", "status", "chi1"} <= signals and "x1" not in signals


def test_generate_refuses_fixed_point_without_a_scenario_before_writing(tmp_path, capsys):
    """A system without a scenario has nothing to size its fixed-point fields from: generate
    with every variant says so and writes nothing (no double and float left behind)."""
    from jetgen import systems as registry
    from jetgen.controller import Controller
    from jetgen.flatsys import FlatSystem, controller
    from jetgen.params import Param

    class Bare(FlatSystem):
        name = "testbare"
        states = ("q", "dq")
        inputs = ("f",)
        outputs = ("q",)
        orders = (1,)
        params = (Param("mass", 1.0, "mass", valid="> 0"),)

        def model(self, x, u, p):
            return ca.vertcat(x[1], u / p.mass)

        def flat_output(self, x, p):
            return x[0]

        def phi_x(self, jet, p):
            return ca.vertcat(jet[0, 0], jet[0, 1])

        def phi_u(self, jet, p):
            return p.mass * jet[0, 2]

        @controller("pd", "a PD law")
        def pd(self, p, options):
            return Controller(self, "pd", -p.mass * (self.x[0] + 2 * self.x[1]))

    registry.register(Bare)
    try:
        code, _, err = run_cli(capsys, "generate", "testbare", "--root", str(tmp_path))
        assert code == 2 and err.count("\n") == 1 and "no scenario to size" in err
        assert list(tmp_path.iterdir()) == []
        assert main(["generate", "testbare", "--variant", "double", "--root",
                     str(tmp_path)]) == 0  # fmt: skip
        assert (tmp_path / "generated" / "testbare" / "pd" / "double").is_dir()
    finally:
        registry._classes.pop("testbare", None)
        registry._instances.pop("testbare", None)


def test_generate_replaces_only_a_directory_jetgen_wrote(tmp_path, capsys, monkeypatch):
    """--out names a directory the C replaces whole: one jetgen wrote before (what was built
    in it goes too), an empty one, or a new one; never a file (a user's system file), a
    directory of the user's, or the current directory.  A refusal leaves all as it was."""
    monkeypatch.chdir(tmp_path)
    generate = ["generate", "linear2", "--controller", "jsc", "--variant", "double", "--out"]
    mine = tmp_path / "mine.py"
    mine.write_text("SYSTEM = None\n")
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "todo.txt").write_text("tune kp\n")
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    for out, fragment in [(mine, "mine.py exists and is not a directory"),
                          (notes, "notes holds what jetgen did not write (todo.txt)"),
                          (".", ". is the current directory"),
                          (tmp_path, "is the current directory or holds it")]:  # fmt: skip
        code, _, err = run_cli(capsys, *generate, str(out))
        assert code == 2 and err.count("\n") == 1 and fragment in err, err
        assert sorted(str(p) for p in tmp_path.rglob("*")) == before  # nothing staged is left
    assert mine.read_text() == "SYSTEM = None\n" and (notes / "todo.txt").exists()
    assert run_cli(capsys, *generate, "c")[0] == 0
    written = sorted(p.name for p in (tmp_path / "c").iterdir())
    (tmp_path / "c" / "linear2_jsc_double.o").write_bytes(b"\x7fELF")  # built beside the C
    empty = tmp_path / "empty"
    empty.mkdir()
    for out in ("c", "empty"):
        assert run_cli(capsys, *generate, out)[0] == 0
        assert sorted(p.name for p in (tmp_path / out).iterdir()) == written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "empty", "mine.py", "notes"]
    # one of jetgen's headers copied among the user's sources does not make them jetgen's
    src = tmp_path / "src"
    src.mkdir()
    (src / "main.c").write_text("int main(void) { return 0; }\n")
    header = "linear2_jsc_double.h"
    (src / header).write_bytes((tmp_path / "c" / header).read_bytes())
    code, _, err = run_cli(capsys, *generate, "src")
    assert code == 2 and "src holds what jetgen did not write (main.c)" in err
    assert (src / "main.c").exists()
    # every variant's place is refused before any variant is written
    theirs = tmp_path / "generated" / "linear2" / "jsc" / "fixed"
    theirs.mkdir(parents=True)
    (theirs / "notes.txt").write_text("")
    code, _, err = run_cli(capsys, "generate", "linear2", "--controller", "jsc")
    assert code == 2 and "fixed holds what jetgen did not write (notes.txt)" in err
    assert sorted(p.name for p in theirs.parent.iterdir()) == ["fixed"]


@pytest.mark.parametrize("command", [
    ["simulate", "unicycle", "--scenario", "table4.9", "--duration", "40"],
    ["simulate", "linear2", "--duration", "40"],  # continuous
    ["compare", "unicycle", "--scenario", "table4.9", "--variant", "fixed", "--duration", "40"],
])  # fmt: skip
def test_a_run_shows_its_simulated_seconds_on_a_terminal_and_nothing_elsewhere(
        capsys, monkeypatch, command):  # fmt: skip
    """A bar of simulated seconds on stderr, for a run longer than PROGRESS_DELAY (set to 0
    here), only where stderr is a terminal; the results are the same with it."""
    import jetgen.sim as sim

    monkeypatch.setattr(sim, "PROGRESS_DELAY", 0.0)
    monkeypatch.setattr(sim, "PROGRESS_INTERVAL", 0.0)
    code, quiet, err = run_cli(capsys, *command)
    assert code == 0 and err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, shown, err = run_cli(capsys, *command)
    assert code == 0 and shown == quiet
    bars = [line.strip() for line in err.replace("\r", "\n").splitlines() if line.strip()]
    finals = [line for line in bars if "40/40 s simulated" in line]
    loops = {line.split(":")[0] for line in finals}
    assert loops == ({"c-fixed", "python"} if command[0] == "compare" else {"python"}), bars
    between = {line.split("|")[-1].split("/")[0].strip() for line in bars} - {"0", "40"}
    assert len(between) >= 3, bars  # it moves along the run


def test_ctrl_c_during_the_renames_of_csv_and_figure_comes_after_both(tmp_path, capsys,
                                                                       monkeypatch):  # fmt: skip
    """The CSV and the figure are renamed into place together: a SIGINT that arrives
    between the two renames is held until both are done (then exit 130, no traceback)."""
    import signal

    monkeypatch.chdir(tmp_path)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    csv_path, png = tmp_path / "a.csv", tmp_path / "a.png"
    csv_path.write_text("old\n")
    png.write_bytes(b"old")
    real_replace, renames = os.replace, []

    def replace(src, dst):
        real_replace(src, dst)
        renames.append(Path(dst).name)
        if len(renames) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C between the CSV and the figure

    monkeypatch.setattr(os, "replace", replace)
    try:
        code, _, err = run_cli(capsys, "simulate", "linear2", "--duration", "1",
                               "--csv", str(csv_path), "--plot", str(png))  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, previous)
    assert code == 130 and err.strip() == "jetgen: interrupted"
    assert sorted(renames) == ["a.csv", "a.png"]
    assert csv_path.read_text() != "old\n" and png.read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.png"]


@pytest.mark.parametrize("fault", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_regeneration_stopped_between_its_renames_leaves_the_previous_c_in_place(
        tmp_path, capsys, monkeypatch, fault):  # fmt: skip
    """The previous C is moved aside before the new one takes its place: a failed rename
    (one line, exit 2) or a Ctrl-C between the two (exit 130, no traceback) puts it back, and
    nothing staged stays."""
    import jetgen.codegen as codegen

    monkeypatch.chdir(tmp_path)
    generate = ["generate", "linear2", "--controller", "jsc", "--variant", "double", "--out", "c"]
    assert run_cli(capsys, *generate)[0] == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "c").iterdir()}
    renames, real_replace = [], os.replace

    def replace(src, dst):
        renames.append(Path(src).name)
        if len(renames) == 2:  # the staged directory onto the target
            raise fault
        real_replace(src, dst)

    monkeypatch.setattr(codegen.os, "replace", replace)
    code, _, err = run_cli(capsys, *generate)
    if isinstance(fault, OSError):
        assert code == 2 and err.strip() == "jetgen: error: cannot write c: No space left on device"
    else:
        assert code == 130 and err.strip() == "jetgen: interrupted"
    assert renames[0] == "c" and renames[2].startswith(".c.old.")  # aside, refused, back
    assert {p.name: p.read_bytes() for p in (tmp_path / "c").iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]


def test_c_that_does_not_compile_is_one_line_and_leaves_no_build_behind(tmp_path, capsys,
                                                                         monkeypatch):  # fmt: skip
    """A generated C file broken after generation (its header intact, so that it reads as
    current): the cffi loop, the SIL program and the count each say so in one line (the
    compiler's first error), and leave no module staging, no program directory and no
    firmware build behind."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "build"))
    import jetgen.checkc as checkc

    assert main(["generate", "linear2", "--controller", "jsc", "--variant", "double"]) == 0
    source = tmp_path / "generated" / "linear2" / "jsc" / "double" / "linear2_jsc_double.c"
    source.write_text(source.read_text() + "\nint broken = ;\n")
    assert checkc.host_object(source.parent)[0] is None  # really broken for gcc
    capsys.readouterr()
    for command, said in [
        (["simulate", "linear2", "--controller", "jsc", "--backend", "c-double"],
         "building the cffi module of linear2_jsc_double failed: "),
        (["sil", "linear2", "--controller", "jsc", "--out", "sil"],
         "compiling the SIL program failed: "),
        (["count", "linear2", "--controller", "jsc", "--variant", "double", "--samples", "5"],
         "building the counting firmware failed: "),
    ]:  # fmt: skip
        code, _, err = run_cli(capsys, *command)
        assert code == 2 and err.count("\n") == 1 and said in err, err
        assert "error: expected expression before" in err
    assert not (tmp_path / "sil").exists()
    assert not any((tmp_path / "build" / "count").iterdir())
    assert not list((tmp_path / "build" / "cffi").glob(".*")), "a module's staging is left"


def test_a_ctrl_c_while_the_program_starts_is_one_line_and_ends_by_sigint(tmp_path):
    """The program imports CasADi and numpy first, half a second in which a Ctrl-C was a
    traceback; here the import of casadi raises the KeyboardInterrupt a Ctrl-C would, in the
    console script and in python -m jetgen alike."""
    import signal

    (tmp_path / "sitecustomize.py").write_text(
        "import sys\n\n\n"
        "class CtrlC:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'casadi':\n"
        "            raise KeyboardInterrupt\n\n\n"
        "sys.meta_path.insert(0, CtrlC())\n")  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    # what the console script runs (pyproject.toml's entry point), and python -m jetgen
    script = "import sys; from jetgen.entry import main; sys.exit(main())"
    assert 'jetgen = "jetgen.entry:main"' in (ROOT / "pyproject.toml").read_text()
    for program in ([sys.executable, "-c", script], [sys.executable, "-m", "jetgen"]):
        done = subprocess.run([*program, "list"], env=env, capture_output=True, text=True,
                              cwd=tmp_path)  # fmt: skip
        assert (done.returncode, done.stderr) == (-signal.SIGINT, "jetgen: interrupted\n"), \
            (program, done.stderr[-300:])  # fmt: skip
    # and the package itself loads what a system file asks of it when it asks
    done = subprocess.run([sys.executable, "-c", "import sys, jetgen; print('casadi' in "
                           "sys.modules, jetgen.controller.__module__, jetgen.Mechanism)"],
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, cwd=tmp_path)  # fmt: skip
    assert done.stdout == "False jetgen.flatsys <class 'jetgen.mechanics.Mechanism'>\n", done


def test_the_package_keeps_controller_the_decorator_and_its_submodules_attributes(
        monkeypatch):  # fmt: skip
    """jetgen.controller is the decorator system files import, though jetgen/controller.py
    is a submodule; a patch of it stands until it is undone; and a submodule is an attribute
    of the package after import jetgen alone, as it was while the package imported them all."""
    import importlib
    import unittest.mock

    import jetgen
    import jetgen.controller  # the submodule, bound on its package by the import
    from jetgen import flatsys

    assert jetgen.controller is flatsys.controller
    assert sys.modules["jetgen.controller"].Controller is jetgen.Controller
    with unittest.mock.patch.object(jetgen, "controller", "patched"):
        assert jetgen.controller == "patched"
    assert jetgen.controller is flatsys.controller
    monkeypatch.setattr(jetgen, "controller", "patched again")
    assert jetgen.controller == "patched again"
    monkeypatch.undo()
    assert jetgen.controller is flatsys.controller
    assert importlib.import_module("jetgen").mechanics is sys.modules["jetgen.mechanics"]
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        jetgen.no_such_name  # noqa: B018
    assert set(jetgen.__all__) <= set(dir(jetgen)) and "annotations" not in dir(jetgen)


def test_a_build_directory_that_is_a_file_is_one_line_for_every_command_that_builds(
        tmp_path, capsys, monkeypatch):  # fmt: skip
    """JETGEN_BUILD naming a file: the cffi loop, compare, the SIL program, count and pil
    each say so in one line, exit 2 (simulate and compare were a traceback, the sampled
    loop's plant warned and ran ten times slower, and the SIL program went to ./build)."""
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "linear2", "--controller", "jsc", "--variant", "fixed"]) == 0
    (tmp_path / "afile").write_text("")
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    monkeypatch.setenv("JETGEN_BUILD", "afile")
    capsys.readouterr()
    said = ("jetgen: error: the build directory afile (JETGEN_BUILD) is a file, not a "
            "directory; set JETGEN_BUILD to a directory\n")  # fmt: skip
    for command in (["simulate", "linear2", "--controller", "jsc", "--backend", "c-fixed"],
                    ["compare", "linear2", "--controller", "jsc", "--variant", "fixed"],
                    ["sil", "linear2", "--controller", "jsc", "--variant", "fixed"],
                    ["count", "linear2", "--controller", "jsc", "--variant", "fixed"],
                    ["pil", "linear2", "--controller", "jsc", "--duration", "0.1"]):  # fmt: skip
        code, _, err = run_cli(capsys, *command)
        assert (code, err) == (2, said), command
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == before


def test_a_sweep_on_the_c_runs_the_c_its_root_names(tmp_path, capsys, monkeypatch):
    """--root is where the sweep's check looks for the C and where every run takes it from
    (the runs used to look in ./generated, and failed, with exit 0)."""
    assert main(["generate", "linear2", "--controller", "state-feedback", "--variant", "double",
                 "--root", str(tmp_path / "R")]) == 0  # fmt: skip
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    capsys.readouterr()
    code, out, _ = run_cli(capsys, "sweep", "linear2", "--controller", "state-feedback",
                           "--scenario", "nominal", "--backend", "c-double", "--root", "../R",
                           "--grid", "k=1:2:2", "--workers", "1")  # fmt: skip
    assert code == 0 and "2 runs, 2 converged, 0 failed" in out, out


def test_a_sweep_says_which_controller_and_scenario_it_ran_where_none_was_named(
        capsys, tmp_path, monkeypatch):  # fmt: skip
    """In its summary and in its figure's title (which said 'linear2/ : 2 runs', and a
    user's file by its whole path)."""
    import matplotlib.figure

    titles, save = [], matplotlib.figure.Figure.savefig

    def savefig(figure, *args, **kwargs):
        titles.append(figure.get_suptitle())
        return save(figure, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    code, out, _ = run_cli(capsys, "sweep", "linear2", "--grid", "k=1:2:2", "--workers", "1",
                           "--plot", str(tmp_path / "k.png"))  # fmt: skip
    assert code == 0 and out.startswith("linear2/jsc/nominal on python: 2 runs"), out
    assert titles == ["linear2/jsc/nominal on python: 2 runs"]


@pytest.mark.parametrize("module", ["demo", "figures", "campaigns", "reproduction"])
def test_the_make_targets_entries_refuse_an_output_under_a_file_in_one_line(module, tmp_path,
                                                                            capsys):  # fmt: skip
    import importlib

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    main_of = importlib.import_module(f"jetgen.{module}").main
    assert main_of([str(blocker / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"python -m jetgen.{module}: error: ")
    assert not (blocker.parent / "out").exists()
