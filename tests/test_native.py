"""The sampled loop's plant runs as compiled C, bit-identical to CasADi's virtual machine."""

import casadi as ca
import numpy as np
import pytest

from jetgen import native, sim, systems
from jetgen.evaluate import Evaluator


def _unrolled(system, plant, h, substeps):
    """The plant's advance as it was built before it was folded: every RK4 substep inlined
    into one SX Function, evaluated by CasADi's virtual machine."""
    pp, w = ca.SX.sym("pp", len(system.param_table)), ca.SX.sym("w", plant.xp.numel())
    u = ca.SX.sym("u", len(system.inputs))
    full = system.p.vector(system.p.names())
    xdot = ca.substitute(ca.SX(plant.rhs(plant.xp, u, system.p, system.t)), full, pp) + w
    f = ca.Function("plant", [system.t, plant.xp, u, pp, w], [xdot])
    x_next = sim._rk4(lambda t, x: f(t, x, u, pp, w), system.t, plant.xp, h, substeps)
    return ca.Function("advance", [system.t, plant.xp, u, pp, w], [x_next])


@pytest.mark.parametrize("name", ["overhead-crane", "spidercrane", "unicycle"])
def test_the_compiled_advance_is_bit_identical_to_the_unrolled_rk4_in_the_virtual_machine(name):
    system = systems.get(name)
    plant = system.default_plant()
    h, substeps = system.period, plant.substeps
    advance = sim._advance(system, plant, h, substeps)
    assert advance.class_name() == "External"  # compiled, not the virtual machine
    fast, slow = Evaluator(advance), Evaluator(_unrolled(system, plant, h, substeps))
    run = sim.prepare(system)  # the default scenario: its values, and states along its loop
    pp = system.values_vector(run.values)
    traj = run.simulate(period=h, duration=1.0)
    rng = np.random.default_rng(5)
    for k in range(0, len(traj.t), 5):
        xp = np.array([traj[s][k] for s in plant.states])
        u = np.array([traj[s][k] for s in system.inputs])
        w = 1e-3 * rng.standard_normal(plant.xp.numel())
        expected = slow(traj.t[k], xp, u, pp, w)
        assert np.all(np.isfinite(expected))
        assert np.array_equal(fast(traj.t[k], xp, u, pp, w), expected)


@pytest.fixture
def build(tmp_path, monkeypatch):
    """A build directory of the test's own."""
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path))
    return tmp_path / "native"


def test_a_library_is_built_once_and_loaded_by_later_calls(build):
    x = ca.SX.sym("x", 2)
    f = ca.Function("twice", [x], [ca.sin(x) * 2])
    first = native.compiled(f)
    (library,) = build.glob("twice-*.so")
    built = library.stat().st_mtime_ns
    again = native.compiled(f)
    assert library.stat().st_mtime_ns == built
    assert list(build.iterdir()) == [library]
    for g in (first, again):
        assert g.class_name() == "External"
        assert np.array_equal(np.asarray(g([0.5, -1.0])).ravel(), 2 * np.sin([0.5, -1.0]))


def test_another_compiler_builds_a_library_of_its_own(build, monkeypatch):
    x = ca.SX.sym("x")
    f = ca.Function("half", [x], [x / 2])
    for cc in ("gcc", "clang"):
        monkeypatch.setenv("CC", cc)
        assert native.compiled(f).class_name() == "External"
    assert len(list(build.glob("half-*.so"))) == 2


def test_without_a_c_compiler_the_function_itself_is_evaluated(build, monkeypatch):
    monkeypatch.setattr(native.shutil, "which", lambda _: None)
    x = ca.SX.sym("x")
    f = ca.Function("square", [x], [x * x])
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        assert native.compiled(f) is f
    assert not build.exists()


def test_a_failing_build_leaves_no_library_and_falls_back(build, monkeypatch):
    monkeypatch.setattr(native, "CFLAGS", [*native.CFLAGS, "-no-such-flag-for-any-compiler"])
    x = ca.SX.sym("x")
    f = ca.Function("cube", [x], [x * x * x])
    with pytest.warns(RuntimeWarning, match="failed"):
        assert native.compiled(f) is f
    assert list(build.iterdir()) == []


def test_a_build_directory_it_cannot_make_falls_back_and_a_file_as_the_root_is_one_line(
        build, monkeypatch, tmp_path):  # fmt: skip
    """A read-only build directory makes the loop slower, never stops it (as before the
    build directories said in one line why they cannot be made); a build root that is a
    file is a set-up to correct, and says so."""
    from pathlib import Path

    from jetgen.errors import JetgenError

    real = Path.mkdir

    def read_only(path, *args, **kwargs):
        if path.name == "native":
            raise PermissionError(13, "Permission denied", str(path))
        return real(path, *args, **kwargs)

    x = ca.SX.sym("x")
    f = ca.Function("halved", [x], [x / 2])
    with monkeypatch.context() as patched:
        patched.setattr(Path, "mkdir", read_only)
        with pytest.warns(RuntimeWarning, match="cannot make the build directory .*native: "
                                                "Permission denied"):  # fmt: skip
            assert native.compiled(f) is f
    (tmp_path / "afile").write_text("")
    monkeypatch.setenv("JETGEN_BUILD", str(tmp_path / "afile"))
    with pytest.raises(JetgenError, match="is a file, not a directory"):
        native.compiled(f)


def test_a_library_that_does_not_load_is_removed_and_built_again(build):
    x = ca.SX.sym("x")
    f = ca.Function("negated", [x], [-x])
    native.compiled(f)
    (library,) = build.glob("negated-*.so")
    library.write_bytes(b"")  # what another host's build or a cut-off copy leaves
    with pytest.warns(RuntimeWarning, match="does not load"):
        assert native.compiled(f) is f
    assert not library.exists()
    assert native.compiled(f).class_name() == "External" and library.is_file()
