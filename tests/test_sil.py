"""Software-in-the-loop: the generated C against the Python controller, in the same loop."""

import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from jetgen import systems
from jetgen.codegen import generate
from jetgen.compare import TOLERANCES, compare, compare_sil, fixed_scope
from jetgen.controller import Controller, Scheduled
from jetgen.errors import JetgenError
from jetgen.flatsys import FlatSystem, Scenario, controller, scenario_controllers
from jetgen.params import Param
from jetgen.scheduler import Chain, JetScheduler, binomial_gains
from jetgen.sil import CStep, c_implementation
from jetgen.sim import PythonStep, prepare


def _matrix():
    cases = []
    for name in systems.names():
        system = systems.get(name)
        for sc in system.scenarios:
            for c in scenario_controllers(system, sc):
                for v in ("double", "float"):
                    cases.append(pytest.param(name, c, sc.name, v, id=f"{name}-{c}-{sc.name}-{v}"))
    return cases


@pytest.mark.parametrize("system, controller_name, scenario, variant", _matrix())
def test_c_controller_matches_python_on_every_scenario(system, controller_name, scenario,
                                                       variant):  # fmt: skip
    run = prepare(systems.get(system), controller_name, scenario)
    if variant == "float" and controller_name in run.system.float_lockstep:
        # The loop amplifies round-off (the system says why): the controllers in lockstep,
        # status identical, voltages within 1 % of the largest.
        result = compare(run, variant, lockstep=True)
        assert result.ok, result.report()
        du = max(d.largest for d in result.deviations if d.signal in run.system.inputs)
        largest = max(np.abs(result.python[n]).max() for n in run.system.inputs)
        assert 0 < du < 0.01 * largest, result.report()
        return
    result = compare(run, variant)
    assert result.ok, result.report()
    if variant == "double":  # the same algorithm, op by op: round-off at most
        for d in result.deviations:
            if d.tolerance is not None:
                assert d.largest <= 1e-12, result.report()


def _one_scenario_per_controller():
    seen = {}
    for name in systems.names():
        system = systems.get(name)
        for sc in system.scenarios:
            for c in scenario_controllers(system, sc):
                seen.setdefault((name, c), sc.name)
    # A float loop compared in lockstep only (float_lockstep) has no SIL claim in float: the
    # SIL program's C plant cannot run in lockstep with the Python one.
    return [pytest.param(s, c, sc, v, id=f"{s}-{c}-{sc}-{v}")
            for (s, c), sc in seen.items() for v in ("double", "float")
            if not (v == "float" and c in systems.get(s).float_lockstep)]  # fmt: skip


@pytest.mark.parametrize("system, controller_name, scenario, variant",
                         _one_scenario_per_controller())  # fmt: skip
def test_sil_program_reproduces_the_python_trajectory(system, controller_name, scenario,
                                                      variant, tmp_path):  # fmt: skip
    run = prepare(systems.get(system), controller_name, scenario)
    result, csv_path = compare_sil(run, variant, out=tmp_path / "sil")
    assert csv_path.is_file()
    assert result.ok, result.report()


def _c_robot(values=None):
    run = prepare(systems.get("unicycle"), "jsc", "table4.1", values or {})
    return run, CStep(run.controller, 0.01, "euler", run.values, "double")


def _robot_steps(module, steps: int):
    """``steps`` steps of a cffi module of unicycle/jsc/double from init with Table 4.1's
    parameters, at the measurement (-10, 10, 0.5): ((statuses, output bytes, state bytes),
    u1), after asserting that init succeeds."""
    _, robot = _c_robot()  # Table 4.1's parameters, as the closed loop sets them
    ffi, lib, p = module.ffi, module.lib, "unicycle_jsc_double"
    params, state = ffi.new(f"{p}_params_t *"), ffi.new(f"{p}_state_t *")
    meas, out = ffi.new(f"{p}_measurement_t *"), ffi.new(f"{p}_output_t *")
    ffi.buffer(params)[:] = bytes(robot.ffi.buffer(robot.params))
    assert lib.unicycle_jsc_double_init(state, params) == 0
    meas.x1, meas.x2, meas.x3 = -10.0, 10.0, 0.5
    statuses = [lib.unicycle_jsc_double_step(state, params, meas, out) for _ in range(steps)]
    return (statuses, bytes(ffi.buffer(out)), bytes(ffi.buffer(state))), out.u1


def test_the_cffi_module_links_check_c_s_object_and_compiles_the_source_where_that_fails(
        tmp_path, monkeypatch):
    """sil.load links the host object that make check-c compiles once by content, so a
    controller is compiled once a run, not twice; a source the strict build refuses (an
    unused function under -Werror), or any without gcc, still loads, compiled by cffi itself,
    and steps alike; a module once built is loaded without building anything."""
    import shutil
    import subprocess

    from jetgen import checkc, sil

    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "build"))  # built here, not taken
    generated = Path(__file__).resolve().parents[1] / "generated" / "unicycle" / "jsc" / "double"
    copy = tmp_path / "double"
    shutil.copytree(generated, copy)
    c = copy / "unicycle_jsc_double.c"
    c.write_text(c.read_text() + "static int unicycle_jsc_double_unused(void) { return 0; }\n")
    assert checkc.host_object(generated)[0] is not None and checkc.host_object(copy)[0] is None

    def built(module):
        objects = sorted(Path(module.__file__).parent.rglob("*.o"))
        wrapper = [o for o in objects if o.stem == module.__name__]
        symbols = subprocess.run(["nm", str(*wrapper)], capture_output=True, text=True).stdout
        assert re.search(r"\bU unicycle_jsc_double_step\b", symbols)  # the wrapper calls it
        return len(objects)

    linked, compiled = (sil.load(d, "unicycle_jsc_double") for d in (generated, copy))
    assert (built(linked), built(compiled)) == (1, 2)

    def unbuilt(*args):
        raise AssertionError(f"built again: {args[0]}")

    # a module once built is taken as it is: no strict build run again, not even a failing one
    with monkeypatch.context() as patched:
        patched.setattr("jetgen.buildcache.build_once", unbuilt)
        again = [sil.load(d, "unicycle_jsc_double").__name__ for d in (generated, copy)]
    assert again == [linked.__name__, compiled.__name__]

    def no_gcc(*args):
        raise FileNotFoundError(2, "No such file or directory", "gcc")

    monkeypatch.setattr(sil, "BUILD_ROOT", tmp_path / "build" / "cffi-without-gcc")
    monkeypatch.setattr("jetgen.checkc.host_build", no_gcc)
    without_gcc = sil.load(generated, "unicycle_jsc_double")
    assert built(without_gcc) == 2
    outputs = []
    for module in (linked, compiled, without_gcc):
        stepped, u1 = _robot_steps(module, 5)
        assert all(status < 0x100 for status in stepped[0]) and u1 != 0.0  # no refusal
        outputs.append(stepped)
    assert outputs[0] == outputs[1] == outputs[2]


def test_a_module_compiled_from_its_source_builds_under_a_relative_build_root(tmp_path,
                                                                             monkeypatch):
    """JETGEN_BUILD's default, build, is relative: the fallback that compiles the source with
    cffi (where the strict host object does not compile) gave cffi a relative path, which
    its compiler, run in another directory, did not find ('cc1: fatal error: build/cffi/...
    No such file or directory' in place of the module)."""
    import shutil

    from jetgen import sil

    generated = Path(__file__).resolve().parents[1] / "generated" / "unicycle" / "jsc" / "double"
    copy = tmp_path / "double"
    shutil.copytree(generated, copy)
    c = copy / "unicycle_jsc_double.c"
    c.write_text(c.read_text() + "static int unicycle_jsc_double_unused(void) { return 0; }\n")
    with monkeypatch.context() as there:
        there.chdir(tmp_path)
        there.setenv("JETGEN_BUILD", "build")
        module = sil.load(copy, "unicycle_jsc_double")
        assert Path(module.__file__).resolve().is_relative_to(tmp_path / "build" / "cffi")
    assert _robot_steps(module, 3)[1] != 0.0


def test_a_directory_regenerated_while_its_module_builds_cannot_change_what_is_built(
        tmp_path, monkeypatch):
    """The module is compiled from the bytes its name was hashed from and its object was
    compiled from: a header rewritten after they were read, as a regeneration would, changes
    neither the module built under that name nor how it steps."""
    import shutil

    from jetgen import checkc, sil

    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "build"))
    generated = Path(__file__).resolve().parents[1] / "generated" / "unicycle" / "jsc" / "double"
    copy = tmp_path / "double"
    shutil.copytree(generated, copy)
    header = copy / "unicycle_jsc_double.h"
    host_build = checkc.host_build

    planned = []

    def regenerated_meanwhile(*args, **kwargs):
        planned.append(host_build(*args, **kwargs))  # the files read, hashed, to be compiled
        header.write_text("#error regenerated after the module was named\n")
        return planned[-1]

    with monkeypatch.context() as patched:
        patched.setattr(checkc, "host_build", regenerated_meanwhile)
        racing = sil.load(copy, "unicycle_jsc_double")
    assert len(planned) == 1  # the object's build was planned (gcc is there): the race ran
    monkeypatch.setattr(sil, "BUILD_ROOT", tmp_path / "build" / "cffi-plain")
    plain = sil.load(generated, "unicycle_jsc_double")
    assert racing.__name__ == plain.__name__  # named by the bytes it was built from
    outputs = [_robot_steps(module, 3)[0] for module in (racing, plain)]
    assert outputs[0] == outputs[1] and outputs[0][1] != bytes(len(outputs[0][1]))


def test_without_gcc_the_module_is_named_by_every_byte_of_the_controller_s_files(
        tmp_path, monkeypatch):
    """Where no host object names the module (no gcc), its own key must change with any byte
    of the files it is compiled from, a header of the library as much as the step; a file
    that cannot be read is refused in one line."""
    import shutil

    from jetgen import sil

    generated = Path(__file__).resolve().parents[1] / "generated" / "unicycle" / "jsc" / "fixed"
    copy = tmp_path / "fixed"
    shutil.copytree(generated, copy)
    prefix = "unicycle_jsc_fixed"
    names = {sil._module_name(sil._snapshot(copy, prefix), prefix)}
    for file in (f"{prefix}.c", f"{prefix}_fix.h"):
        path = copy / file
        path.write_bytes(path.read_bytes().replace(b"generated by", b"Generated by", 1))
        names.add(sil._module_name(sil._snapshot(copy, prefix), prefix))
    assert len(names) == 3
    read_bytes = Path.read_bytes

    def unreadable(path):
        if path.name == f"{prefix}_fix.h":
            raise PermissionError(13, "Permission denied", str(path))
        return read_bytes(path)

    monkeypatch.setattr(Path, "read_bytes", unreadable)
    with pytest.raises(JetgenError, match=r"cannot read .* \(Permission denied: .*_fix\.h\)$"):
        sil._snapshot(copy, prefix)


def test_c_step_refuses_a_nan_measurement_with_a_safe_output_and_unchanged_state():
    run, c = _c_robot()
    c.step(np.array([-10.0, 10.0, 0.0]), np.zeros(6))
    before = c.state().copy()
    u, status = c.step(np.array([math.nan, 10.0, 0.0]), np.zeros(6))
    assert int(status) == 0x100 and np.all(u == 0.0)
    assert np.array_equal(c.state(), before)
    u, status = c.step(np.array([-10.0, math.inf, 0.0]), np.zeros(6))
    assert int(status) == 0x100 and np.all(u == 0.0)


def test_float_is_given_the_heading_modulo_2_pi_so_lap_57_steers_as_the_first():
    """The law reads x3 modulo 2 pi (``wraps``), and a float holds 358 rad - 57 turns, an hour
    on Table 4.9's circle - to 3e-5 rad only: the float controller is given the heading's
    principal value, so that after 57 turns it commands, bit for bit, what it commands on its
    first lap (the counters winding as the heading passes pi on the way)."""
    run = prepare(systems.get("unicycle"), "jsc", "table4.9")
    make = c_implementation("float")
    first, later = (make(run.controller, run.system.period, "euler", run.values)
                    for _ in range(2))  # fmt: skip
    radius, rate = 1.0, 0.5
    for k in range(1500):
        wt = rate * 0.01 * k
        c, s = math.cos(wt), math.sin(wt)
        ref = np.array([radius * c, -radius * rate * s, -radius * rate**2 * c,
                        radius * s, radius * rate * c, -radius * rate**2 * s])  # fmt: skip
        meas = np.array([ref[0] + 0.02, ref[3] - 0.01, wt + math.pi / 2 + 0.05])
        u_first, st_first = first.step(meas, ref)
        u_later, st_later = later.step(meas + [0.0, 0.0, 114 * math.pi], ref)
        assert u_first.tobytes() == u_later.tobytes() and st_first == st_later, k
    assert abs(first.state()[run.controller.state_names.index("n3")]) >= 1  # it wound


def test_c_init_refuses_non_finite_parameters_and_step_never_outputs_them():
    run, c = _c_robot()
    c.params.kp = math.inf
    assert getattr(c.lib, f"{c.prefix}_reset")(c.state_c, c.params) == 0x200
    before = c.state().copy()
    u, status = c.step(np.array([-10.0, 10.0, 0.5]), np.zeros(6))
    assert int(status) == 0x200 and np.all(u == 0.0)  # latched BAD_PARAMS, safe output
    assert np.array_equal(c.state(), before)


def test_c_step_on_the_exceptional_set_reports_singular_and_stays_finite():
    run, c = _c_robot({"x1_0": 0.0, "x2_0": 0.0})
    for _ in range(3):
        u, status = c.step(np.zeros(3), np.zeros(6))
        assert int(status) == 1 and np.all(np.isfinite(u))


# -- a system that exists only in this test suite --------------------------------------------
class Pendulum(FlatSystem):
    """A damped pendulum on a cart-free pivot: dth = om, dom = -g/l sin th - b om + u."""

    name = "testpendulum"
    title = "test-only pendulum"
    states = ("th", "om")
    inputs = ("u",)
    outputs = ("th",)
    orders = (1,)
    angles = ("th",)
    params = (Param("k", 2.0), Param("kp", 20.0), Param("g_l", 9.81), Param("b", 0.3))
    scenarios = (Scenario("swing", "from 1 rad", {"th_0": 1.0}, duration=5.0),)

    def model(self, x, u, p):
        return ca.vertcat(x[1], -p.g_l * ca.sin(x[0]) - p.b * x[1] + u)

    def flat_output(self, x, p):
        return x[0]

    def phi_x(self, jet, p):
        return ca.vertcat(jet[0, 0], jet[0, 1])

    def phi_u(self, jet, p):
        return jet[0, 2] + p.g_l * ca.sin(jet[0, 0]) + p.b * jet[0, 1]

    @controller("jsc", "JSC with a P law on om")
    def jsc(self, p, options):
        sched = JetScheduler(self.outputs, [Chain(1, 0, binomial_gains(p.k, 1))])
        sj = Scheduled(self, sched)
        return Controller(self, "jsc", sj.u_hat - p.kp * (self.x[1] - sj.x_hat[1]), sched)


def test_a_system_file_is_all_it_takes_to_generate_compare_and_sil(tmp_path, monkeypatch):
    from jetgen import systems as registry

    registry.register(Pendulum)
    try:
        system = registry.get("testpendulum")
        system.check_consistency()
        run = prepare(system, "jsc", "swing")
        for variant in ("double", "float"):
            directory = generate("testpendulum", "jsc", variant, tmp_path / variant)
            result = compare(run, variant, directory=directory)
            assert result.ok, result.report()
            sil, _ = compare_sil(run, variant, out=tmp_path / f"sil-{variant}",
                                 directory=directory)  # fmt: skip
            assert sil.ok, sil.report()
        assert abs(run.simulate(period=0.01).final("th")) < 1e-3
    finally:
        registry._classes.pop("testpendulum", None)
        registry._instances.pop("testpendulum", None)


def test_the_float_sil_program_gives_the_heading_modulo_2_pi_as_the_cffi_loop_does(tmp_path):
    """The SIL program's plant integrates the heading unwrapped: started 57 turns up, its
    float controller steers as from the first lap (given 358 rad as a float, its deviation
    from Python grew 140-fold: 7.1e-5 m against 4.9e-7 m)."""
    from jetgen import systems as registry
    from jetgen.systems.unicycle import TABLE_4_1, Unicycle

    class Robot57(Unicycle):
        name = "testrobot57"
        scenarios = tuple(Scenario(name, "Table 4.1 from another heading",
                                   {**TABLE_4_1, "x3_0": x3_0}, duration=10.0)
                          for name, x3_0 in (("lap1", 0.3), ("lap57", 0.3 + 114 * math.pi)))
        fixed_claims = ()

    registry.register(Robot57)
    try:
        directory = generate("testrobot57", "jsc", "float", tmp_path / "float")
        largest = {}
        for name in ("lap1", "lap57"):
            run = prepare(registry.get("testrobot57"), "jsc", name)
            result, _ = compare_sil(run, "float", out=tmp_path / name, directory=directory)
            assert result.ok, result.report()
            largest[name] = max(d.largest for d in result.deviations if d.tolerance is not None)
        assert largest["lap57"] <= 2 * largest["lap1"], largest
    finally:
        registry._classes.pop("testrobot57", None)
        registry._instances.pop("testrobot57", None)


def test_a_sil_program_that_stops_midway_leaves_no_csv_cut_off_in_a_row(tmp_path):
    """The program writes its CSV under another name, renamed when it ends well: stopped
    (Ctrl-C, a crash: here an exit after half a row) it leaves neither file behind."""
    from jetgen.sil import run_sil

    program = tmp_path / "sil"
    for body, ok in (("printf 't,x\\n0,1\\n0.01,' > \"$1\"; exit 3", False),
                     ("printf 't,x\\n0,1\\n0.01,2\\n' > \"$1\"", True)):
        program.write_text(f"#!/bin/sh\n{body}\n")
        program.chmod(0o755)
        if ok:
            names, data, path = run_sil(program)
            assert names == ["t", "x"] and data.tolist() == [[0.0, 1.0], [0.01, 2.0]]
            assert path.read_text().endswith("0.01,2\n")
        else:
            with pytest.raises(JetgenError, match="the SIL program failed"):
                run_sil(program)
        assert sorted(p.name for p in tmp_path.iterdir()) == (["sil", "sil.csv"] if ok
                                                              else ["sil"])  # fmt: skip


def _documented_tolerances(text: str) -> dict[str, dict[str, float]]:
    """The | variant | positions | angles | table of a Markdown text, as numbers."""
    rows = re.findall(r"^\|\s*(double|float|fixed)\s*\|\s*([0-9.e-]+)[^|]*\|\s*([0-9.e-]+)",
                      text, flags=re.M)  # fmt: skip
    return {v: {"position": float(pos), "angle": float(ang)} for v, pos, ang in rows}


def test_the_enforced_tolerances_are_the_ones_the_readme_and_compare_document():
    import jetgen.compare

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert _documented_tolerances(readme) == TOLERANCES
    assert _documented_tolerances(jetgen.compare.__doc__) == TOLERANCES
    # and what is enforced is what the table says: one unit above fails, at it passes
    from jetgen.compare import Deviation

    for kinds in TOLERANCES.values():
        for tol in kinds.values():
            assert Deviation("x", tol, tol).ok and not Deviation("x", tol * 1.01, tol).ok


# -- fixed point ---------------------------------------------------------------------------
@pytest.mark.parametrize("system, controller_name, scenario", fixed_scope())
def test_fixed_point_closed_loop_is_within_1_mm_and_1e_3_rad(system, controller_name, scenario):
    run = prepare(systems.get(system), controller_name, scenario)
    result = compare(run, "fixed")
    assert result.ok, result.report()


@pytest.mark.parametrize("controller_name, scenario",
                         [("jsc", "table4.7"), ("jsc-switching", "table4.8")])
def test_a_robot_started_on_the_heading_cut_turns_in_fixed_point_as_in_python(
        controller_name, scenario):  # fmt: skip
    """Tables 4.7 and 4.8 start at x3 = -pi, on the cut of the heading error's wrap: the
    first command turns at the limit, and the fixed C must turn the same way (it once read
    -pi as -pi - 1.3e-6, which the wrap made +pi: u2 = -4 where Python gives +4)."""
    run = prepare(systems.get("unicycle"), controller_name, scenario)
    python = run.simulate(0.03, period=run.system.period, shadow=c_implementation("fixed"))
    u2, c_u2 = python["u2"][0], python.shadow["u2"][0]
    assert abs(u2) == run.values["w_max"]  # the cut's full turn, at the limit
    assert c_u2 == pytest.approx(u2, abs=1e-3)


def _one_per_system(scope):
    seen = {}
    for system, controller_name, scenario in scope:
        seen.setdefault(system, (system, controller_name, scenario))
    return list(seen.values())


@pytest.mark.parametrize("system, controller_name, scenario",
                         [*_one_per_system(fixed_scope()), ("unicycle", "jsc", "table4.9")])
def test_fixed_point_sil_program_matches_python(system, controller_name, scenario, tmp_path):
    run = prepare(systems.get(system), controller_name, scenario)
    result, _ = compare_sil(run, "fixed", out=tmp_path / "sil")
    assert result.ok, result.report()


def test_outside_the_analysed_range_fixed_point_saturates_counts_and_flags():
    """x1 in Q6.25 holds 64 m; a start 200 m away saturates instead of wrapping."""
    run = prepare(systems.get("unicycle"), "jsc", "table4.1", {"x1_0": -200.0})
    c = CStep(run.controller, 0.01, "euler", run.values, "fixed")
    u, status = c.step(np.array([-200.0, 10.0, 0.0]), np.zeros(6))
    assert int(status) & 0x1000  # SATURATED
    assert c.saturations > 0
    assert np.all(np.isfinite(u))
    # Saturated, not wrapped: the measured x1 reads as the most negative value, so the
    # scheduler still pushes towards +x1.
    for _ in range(20):
        u, status = c.step(np.array([-200.0, 10.0, 0.0]), np.zeros(6))
    assert c.state()[0] > 0  # chi1, the scheduled velocity along x1, points to the origin
    inside = CStep(run.controller, 0.01, "euler", run.values, "fixed")
    _, status = inside.step(np.array([-10.0, 10.0, 0.0]), np.zeros(6))
    assert not int(status) & 0x1000 and inside.saturations == 0


def test_the_comparisons_of_one_run_share_its_python_loop_and_a_changed_parameter_does_not():
    """compare() keeps the Python closed loop for the process: the float comparison of a run
    reads the loop the double one simulated; the same scenario with another gain is a loop of
    its own; a caller's label on one comparison's loop does not reach the next."""
    from jetgen import compare as cmp

    system = systems.get("linear2")
    run = prepare(system, "jsc", "nominal")
    first = compare(run, "double")
    first.python.controller = "labelled by a caller"
    second = compare(run, "float")
    assert second.python.controller != "labelled by a caller"
    assert second.python.columns["x1"] is first.python.columns["x1"]  # one loop, read twice
    other = compare(prepare(system, "jsc", "nominal", {"k": 2.0}), "double")
    assert not np.array_equal(other.python.columns["x1"], first.python.columns["x1"])
    assert other.ok and first.ok and second.ok
    fresh = run.simulate(period=system.period)
    assert np.array_equal(fresh.columns["x1"], second.python.columns["x1"])
    assert len(cmp._PYTHON_LOOPS) >= 2


def test_a_c_loop_logs_the_state_the_c_holds_from_its_first_row():
    """The loop reads the C's state once a period, after its step: that read is the next
    row's state and the next period's.  The first row is read from the C as well: in fixed
    point the quantized initial state (the crane's lam_0 = -3.924 is not on its field's
    grid).  Every row is the state before that row's step: the same as a Python controller's
    stepped in lockstep on the same measurements (in double, to round-off)."""
    run = prepare(systems.get("overhead-crane"), "dfl", "table5.1")
    h, impl, names = run.system.period, c_implementation("fixed"), run.controller.state_names
    traj = run.simulate(duration=3 * h, period=h, implementation=impl)
    held = impl(run.controller, h, "euler", run.values)
    assert [traj[n][0] for n in names] == list(held.state())
    assert list(held.state()) != list(run.controller.initial_state(run.values))
    double = run.simulate(duration=0.5, period=h, implementation=c_implementation("double"),
                          shadow=PythonStep)  # fmt: skip
    for n in names:
        scale = 1 + np.max(np.abs(double[n]))
        assert np.max(np.abs(double[n] - double.shadow[n])) <= 1e-12 * scale, n


@pytest.mark.parametrize("variant", ["double", "float"])
def test_a_real_wrapper_writes_the_measurement_whole_as_its_fields_would(variant):
    """The double and float wrappers write the measurement and read the command through one
    array over each struct; the struct then holds what a field at a time would, the command
    is the same, and a measurement of the wrong length is refused as before."""
    run = prepare(systems.get("unicycle"), "jsc", "table4.9")
    make = c_implementation(variant)
    whole, fields = (make(run.controller, run.system.period, "euler", run.values)
                     for _ in range(2))  # fmt: skip
    assert whole._meas_view is not None and whole._out_view is not None
    fields._meas_view = fields._out_view = None  # the field-by-field path
    rng = np.random.default_rng(3)
    n_x, n_ref = len(run.system.states), len(run.controller.reference_names)
    for _ in range(20):
        meas, ref = rng.normal(size=n_x) * 3, rng.normal(size=n_ref)
        meas[rng.integers(n_x)] = rng.choice([1e300, -0.0, 1e-320])
        (u_whole, st_whole), (u_fields, st_fields) = whole.step(meas, ref), fields.step(meas, ref)
        assert bytes(whole.ffi.buffer(whole.meas)) == bytes(fields.ffi.buffer(fields.meas))
        assert u_whole.tobytes() == u_fields.tobytes() and st_whole == st_fields
    with pytest.raises(ValueError):
        whole.step(np.array([1.0]), np.zeros(0))
